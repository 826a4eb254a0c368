# resolved config of agent 'ppo'; load with smc_gym.rl.load_agent_config
algo: ppo
residual: null
beta: 1.0
include_base_action: true
observation: full
scenario: case1
train_split: train
eval_split: validation
track: cap-200
train_horizon: 1.0
action_repeat: 20
train_time_shifts: 1
n_timesteps: 819200
n_envs: 8
seed: 0
normalize: true
normalize_reward: true
reward_clip: 1000.0
clip_obs: 10.0
eval_freq: 102400
eval_scenarios: []
eval_horizon: null
best_by: first
policy: MlpPolicy
policy_kwargs:
  net_arch:
  - 128
  - 128
  activation_fn: tanh
  log_std_init: -1.1369080234829132
  ortho_init: null
hyperparams:
  learning_rate: 0.0005662033057802246
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  gamma: 0.95
  gae_lambda: 0.98
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: null
description: 'PPO from scratch on the protocol''s train split; a = clip(beta a_rl)
  at the cap-200 track: torques up to 200 N m'
