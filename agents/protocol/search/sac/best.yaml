# sac hyperparameters searched by smc_gym.tune_agent (Optuna TPE + MedianPruner; study 'sac@case1').
# trial budget 204800 control periods, 4 evaluations, training seed 0; objective: best evaluation's validation mean RMSE [deg]
# trials: 11 (7 complete, 4 pruned)
# command: python -m smc_gym.tune_agent --algo sac --config sac --trials 12 --timesteps 204800 --evaluations 4 --seed 0 --out DIR --timeout 1500 --quiet  (+12 trials, 1 jobs, local)
# best:  trial 8, 6.4208 deg at the trial budget
# start: trial 0 (the starting config), 141.4616 deg (complete)
#   python -m smc_gym.train --algo sac --config best.yaml   # full budget: n_timesteps below
algo: sac
residual: null
beta: 1.0
include_base_action: true
observation: full
scenario: case1
train_split: train
eval_split: validation
track: cap-200
train_horizon: 1.0
action_repeat: 5
train_time_shifts: 1
n_timesteps: 819200
n_envs: 4
seed: 0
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
  - 128
  - 128
  activation_fn: relu
  log_std_init: null
  ortho_init: null
hyperparams:
  learning_rate: 0.0021576947460590404
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.01749859198032349
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  ent_coef: auto_0.1
  target_entropy: auto
  target_update_interval: 1
description: 'SAC from scratch on the protocol''s train split; a = clip(beta a_rl)
  at the cap-200 track: torques up to 200 N m [hyperparameters searched by smc_gym.tune_agent]'
