# resolved config of agent 'residual-sac'; load with smc_gym.rl.load_agent_config
algo: sac
residual: proposed
beta: 0.05
include_base_action: false
observation: errors
scenario: case1
train_split: train
eval_split: validation
track: cap-200
train_horizon: 3.0
action_repeat: 10
train_time_shifts: 1
n_timesteps: 819200
n_envs: 1
seed: 3
normalize: true
normalize_reward: false
reward_clip: null
clip_obs: 10.0
eval_freq: 102400
eval_scenarios: []
eval_horizon: null
best_by: mean_relative
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
  activation_fn: relu
  log_std_init: null
  ortho_init: null
hyperparams:
  learning_rate: 0.0003
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.95
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto_0.01
  target_entropy: auto
  target_update_interval: 1
description: 'SAC residual on proposed: a = clip(a_proposed + beta a_rl), a pure feedback
  on (e, e_dot), trained on the protocol''s train split at the cap-200 track'
