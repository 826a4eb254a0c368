"""Register the shipped RL agents with :func:`smc_gym.policies.make_policy`.

``make_policy("ppo" | "sac" | "residual-sac", env)`` loads agents/<name>/ (see
:data:`smc_gym.rl.deploy.AGENTS_DIR`) as an :class:`~smc_gym.rl.deploy.AgentPolicy`; a missing
model.zip raises :class:`~smc_gym.policies.PolicyUnavailable`. Importing this module registers them
(idempotent); torch and stable-baselines3 are imported only when an agent is built.
"""
from __future__ import annotations

from functools import partial
from typing import Any

from ..policies import register_policy

#: agent names registered with make_policy (folders under agents/)
AGENT_NAMES = ("ppo", "sac", "residual-sac")


def _factory(name: str, env: Any, **overrides: Any):
    from .deploy import AGENTS_DIR, load_agent

    return load_agent(AGENTS_DIR / name, env, name=name, **overrides)


def register_agents() -> None:
    """(Re-)register every agent in :data:`AGENT_NAMES`."""
    for name in AGENT_NAMES:
        register_policy(name, partial(_factory, name), overwrite=True)


register_agents()

__all__ = ["AGENT_NAMES", "register_agents"]
