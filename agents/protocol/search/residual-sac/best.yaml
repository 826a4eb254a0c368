# sac hyperparameters searched by smc_gym.tune_agent (Optuna TPE + MedianPruner; study 'sac@case1').
# trial budget 204800 control periods, 4 evaluations, training seed 0; objective: best evaluation's validation mean RMSE [deg]
# trials: 5 (5 complete, 0 pruned)
# command: python -m smc_gym.tune_agent --algo sac --config residual-sac --trials 12 --timesteps 204800 --evaluations 4 --seed 0 --out DIR --timeout 4200 --quiet  (+12 trials, 1 jobs, local)
# best:  trial 1, 0.8574 deg at the trial budget
# start: trial 0 (the starting config), 0.9544 deg (complete)
#   python -m smc_gym.train --algo sac --config best.yaml   # full budget: n_timesteps below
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
action_repeat: 20
train_time_shifts: 1
n_timesteps: 819200
n_envs: 1
seed: 0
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
  learning_rate: 0.00047298070313598375
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 512
  tau: 0.0013203471492592726
  gamma: 0.9
  train_freq: 1
  gradient_steps: 4
  ent_coef: auto_0.01
  target_entropy: auto
  target_update_interval: 1
description: 'SAC residual on proposed: a = clip(a_proposed + beta a_rl), a pure feedback
  on (e, e_dot), trained on the protocol''s train split at the cap-200 track [hyperparameters
  searched by smc_gym.tune_agent]'
