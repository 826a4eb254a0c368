"""Reinforcement learning on TwoLinkTracking-v0: training and hyperparameter search (the deployed agents are
the policy family :mod:`smc_gym.policies.agents`, which needs neither this package nor torch).

- :mod:`smc_gym.rl.algorithms`: :data:`ALGORITHMS`, the one table of RL algorithms (ppo, sac, td3)
- :mod:`smc_gym.rl.config`: configs/agents/*.yaml -> :class:`AgentConfig` (frozen, validated)
- :mod:`smc_gym.rl.residual`: :class:`ResidualWrapper` (a make_policy policy as the base of residual RL) and
  :class:`TrainingWrapper` (the training aids for your own SB3 script; also ``smc_gym.TrainingWrapper``)
- :mod:`smc_gym.rl.export`: ``python -m smc_gym.rl.export SRC DEST`` (an SB3 run folder -> a seed folder)
- :mod:`smc_gym.rl.train`: ``python -m smc_gym.train`` (one seed, or ``--seeds 0,1,2`` in parallel)
- :mod:`smc_gym.rl.search`: hyperparameter search spaces and trials (``smc-gym tune-agent``)
- deployment, in :mod:`smc_gym.policies`: :mod:`~smc_gym.policies.observation` (the RL policy's input and the
  residual action, training and deploy alike), :mod:`~smc_gym.policies.actor` (the actor as safetensors + a
  numpy forward pass), :mod:`~smc_gym.policies.agents` (agent folders, :class:`AgentPolicy`, :func:`load_agent`)

Training (one line; hyperparameters in configs/agents/<agent>.yaml, flags override them)::

    python -m smc_gym.train --algo sac --residual proposed     # -> agents/residual-sac/seed-0/
    python -m smc_gym.train --algo sac --seeds 0,1,2           # -> agents/sac/seed-{0,1,2}/, in parallel
    python -m smc_gym.train --algo td3                         # -> agents/td3/seed-0/
    python -m smc_gym.train --algo sac --scenario case2 --seed 3 --timesteps 50000 --out runs/sac-case2

Using a trained agent (SB3 predict contract; the residual agents run their base internally)::

    import gymnasium as gym, smc_gym
    from smc_gym.policies import make_policy
    env = gym.make("TwoLinkTracking-v0", scenario="light-arm")
    agent = make_policy("residual-sac", env)         # the default seed (agents/residual-sac/default_seed.txt)
    agent = make_policy("residual-sac", env, seed=1) # training seed 1; agent.train_seed == 1
    # or smc_gym.policies.agents.load_agent("agents/residual-sac/seed-1", env)
    action, state = agent.predict(obs, state, episode_start, deterministic=True)

Design notes:

- Actions: pure RL acts through a zero base, a = clip(beta a_rl) (tau_max is 1000 N m; the arm needs
  tens to ~170 N m); residual RL adds to the base, a = clip(a_base + beta a_rl).
- Training aids, declared in the config and never part of the deployed agent: shorter episodes
  (``train_horizon``), time-shifted references across the training envs (``train_time_shifts``), the
  RL action held ``action_repeat`` control periods, rewards clipped at ``-reward_clip``. The deployed
  agent acts on the standard env at every 1 ms control period and is evaluated on the full scenarios.
- Observations are normalized with VecNormalize statistics that are frozen into the agent
  (normalization.json), so training-time and deployed inputs are computed by the same function.
- Deploying reads only JSON and safetensors: no pickle runs, and a model.zip or vecnormalize.pkl in the
  folder (kept for continued training) is never opened.
- Reproducibility: the same config and seed give the same model on CPU (one torch thread,
  ``torch.use_deterministic_algorithms(True)``, seeded envs and action spaces); tested on tiny runs and
  checked on the full residual-sac run. SB3 and torch do not promise bit-equality across versions,
  platforms, or thread counts.

Importing this package is cheap (torch and stable-baselines3 load only when an agent is trained; deploying
never imports them).
"""
from .algorithms import ALGORITHMS, AlgoSpec, PPOParams, SACParams, TD3Params
from .config import AgentConfig, PolicyKwargs, load_agent_config
from .residual import ResidualWrapper, TrainingWrapper

__all__ = ["ALGORITHMS", "AgentConfig", "AlgoSpec", "PPOParams", "PolicyKwargs", "ResidualWrapper", "SACParams",
           "TD3Params", "TrainingWrapper", "load_agent_config"]
