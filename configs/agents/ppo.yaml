# Pure PPO on case1 (no base policy). Shipped as agents/ppo/.
#   python -m smc_gym.train --algo ppo
description: "PPO from scratch on case1; a = clip(beta a_rl): torques up to beta * tau_max = 100 N m"
algo: ppo
residual: null
beta: 0.1                   # pure RL: a = clip(beta a_rl), torque range +-100 N m (tau_max is 1000 N m)
scenario: case1
train_horizon: 3.0          # [s] training episodes of 3,000 steps (evaluation: the full 10 s scenario)
action_repeat: 1
n_timesteps: 400000
n_envs: 8
seed: 0
normalize: true
normalize_reward: true      # PPO's value targets on a unit scale (training only)
eval_freq: 50000
eval_scenarios: [case1]
eval_horizon: null
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: tanh
  log_std_init: -1.0
hyperparams:
  learning_rate: 3.0e-4
  n_steps: 1000
  batch_size: 500
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
