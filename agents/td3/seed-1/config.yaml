# resolved config of agent 'td3'; load with smc_gym.rl.load_agent_config
algo: td3
residual: null
beta: 1.0
include_base_action: true
observation: full
scenario: case1
train_split: train
eval_split: validation
track: cap-200
train_horizon: 1.0
action_repeat: 10
train_time_shifts: 1
n_timesteps: 819200
n_envs: 4
seed: 1
normalize: true
normalize_reward: false
reward_clip: 1000.0
clip_obs: 10.0
eval_freq: 102400
eval_scenarios: []
eval_horizon: null
best_by: first
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 64
  - 64
  activation_fn: relu
  log_std_init: null
  ortho_init: null
hyperparams:
  learning_rate: 0.001
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.95
  train_freq: 1
  gradient_steps: 4
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  action_noise_sigma: 0.1
description: 'TD3 from scratch on the protocol''s train split; a = clip(beta a_rl)
  at the cap-200 track: torques up to 200 N m'
