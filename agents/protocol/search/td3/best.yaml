# td3 hyperparameters searched by smc_gym.tune_agent (Optuna TPE + MedianPruner; study 'td3@case1').
# trial budget 204800 control periods, 4 evaluations, training seed 0; objective: best evaluation's validation mean RMSE [deg]
# trials: 5 (5 complete, 0 pruned)
# command: python -m smc_gym.tune_agent --algo td3 --config td3 --trials 12 --timesteps 204800 --evaluations 4 --seed 0 --out DIR --timeout 2000 --quiet  (+12 trials, 1 jobs, local)
# best:  trial 3, 18.6720 deg at the trial budget
# start: trial 0 (the starting config), 1000.0000 deg (complete)
#   python -m smc_gym.train --algo td3 --config best.yaml   # full budget: n_timesteps below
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
action_repeat: 20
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
  - 256
  - 256
  activation_fn: relu
  log_std_init: null
  ortho_init: null
hyperparams:
  learning_rate: 0.002382850689956796
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
  policy_delay: 2
  target_policy_noise: 0.09592016483661264
  target_noise_clip: 0.5
  action_noise_sigma: 0.4941869190296131
description: 'TD3 from scratch on the protocol''s train split; a = clip(beta a_rl)
  at the cap-200 track: torques up to 200 N m [hyperparameters searched by smc_gym.tune_agent]'
