"""Reinforcement learning on TwoLinkTracking-v0: training CLI, residual wrapper, SB3 glue, agents.

- :mod:`smc_gym.rl.config`: configs/agents/*.yaml -> :class:`AgentConfig` (frozen, validated)
- :mod:`smc_gym.rl.residual`: :class:`ResidualWrapper` (a make_policy policy as the base of residual RL)
- :mod:`smc_gym.rl.deploy`: :class:`AgentPolicy`, :func:`load_agent` (trained agents, predict contract)
- :mod:`smc_gym.rl.train`: ``python -m smc_gym.train``
- :mod:`smc_gym.rl.agents`: registers ``ppo``, ``sac``, ``residual-sac`` with make_policy

Importing this package is cheap (torch and stable-baselines3 load only when an agent is trained or loaded).
"""
from .config import AgentConfig, PolicyKwargs, PPOParams, SACParams, load_agent_config
from .residual import ResidualWrapper

__all__ = ["AgentConfig", "PolicyKwargs", "PPOParams", "SACParams", "load_agent_config", "ResidualWrapper",
           "load_agent", "AgentPolicy"]


def __getattr__(name):
    if name in ("load_agent", "AgentPolicy"):
        from . import deploy

        return getattr(deploy, name)
    raise AttributeError(name)
