# Pure SAC on case1 (no base policy). Shipped as agents/sac/.
#   python -m smc_gym.train --algo sac
description: "SAC from scratch on case1; a = clip(beta a_rl): torques up to beta * tau_max = 100 N m"
algo: sac
residual: null
beta: 0.1                   # pure RL: a = clip(beta a_rl), torque range +-100 N m (tau_max is 1000 N m)
scenario: case1
train_horizon: 3.0          # [s] training episodes of 3,000 steps (evaluation: the full 10 s scenario)
action_repeat: 1
n_timesteps: 100000
n_envs: 1
seed: 0
normalize: true
normalize_reward: false
eval_freq: 10000
eval_scenarios: [case1]
eval_horizon: null
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: relu
hyperparams:
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.01
