"""Reinforcement learning on TwoLinkTracking-v0: training CLI, residual wrapper, SB3 glue, agents.

- :mod:`smc_gym.rl.config`: configs/agents/*.yaml -> :class:`AgentConfig` (frozen, validated)
- :mod:`smc_gym.rl.residual`: :class:`ResidualWrapper` (a make_policy policy as the base of residual RL)
- :mod:`smc_gym.rl.deploy`: :class:`AgentPolicy`, :func:`load_agent` (trained agents, predict contract)
- :mod:`smc_gym.rl.train`: ``python -m smc_gym.train``
- :mod:`smc_gym.rl.agents`: registers ``ppo``, ``sac``, ``residual-sac`` with make_policy

Training (one line; hyperparameters in configs/agents/<agent>.yaml, flags override them)::

    python -m smc_gym.train --algo sac --residual proposed     # -> agents/residual-sac/
    python -m smc_gym.train --algo sac                         # -> agents/sac/
    python -m smc_gym.train --algo ppo                         # -> agents/ppo/
    python -m smc_gym.train --algo sac --scenario case2 --seed 3 --timesteps 50000 --out runs/sac-case2

Using a trained agent (SB3 predict contract; the residual agents run their base internally)::

    import gymnasium as gym, smc_gym
    from smc_gym.policies import make_policy
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm")
    agent = make_policy("residual-sac", env)         # or smc_gym.rl.load_agent("path/to/folder", env)
    action, state = agent.predict(obs, state, episode_start, deterministic=True)

Design notes:

- Actions: pure RL acts through a zero base, a = clip(beta a_rl) (tau_max is 1000 N m; the arm needs
  tens to ~170 N m); residual RL adds to the base, a = clip(a_base + beta a_rl).
- Training aids, declared in the config and never part of the deployed agent: shorter episodes
  (``train_horizon``), time-shifted references across the training envs (``train_time_shifts``), the
  RL action held ``action_repeat`` control periods, rewards clipped at ``-reward_clip``. The deployed
  agent acts on the standard env at every 1 ms control period and is evaluated on the full scenarios.
- Observations are normalized with VecNormalize statistics that are frozen into the agent
  (vecnormalize.pkl), so training-time and deployed inputs are computed by the same function.
- Reproducibility: the same config and seed give the same model on CPU (one torch thread,
  ``torch.use_deterministic_algorithms(True)``, seeded envs and action spaces); tested on tiny runs and
  checked on the full residual-sac run. SB3 and torch do not promise bit-equality across versions,
  platforms, or thread counts.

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
