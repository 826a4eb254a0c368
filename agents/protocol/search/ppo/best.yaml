# ppo hyperparameters searched by smc_gym.tune_agent (Optuna TPE + MedianPruner; study 'ppo@case1').
# trial budget 204800 control periods, 4 evaluations, training seed 0; objective: best evaluation's validation mean RMSE [deg]
# trials: 12 (9 complete, 3 pruned)
# command: python -m smc_gym.tune_agent --algo ppo --config ppo --trials 12 --timesteps 204800 --evaluations 4 --seed 0 --out DIR --timeout 1200 --quiet  (+12 trials, 1 jobs, local)
# best:  trial 11, 137.8249 deg at the trial budget
# start: trial 0 (the starting config), 142.5596 deg (complete)
#   python -m smc_gym.train --algo ppo --config best.yaml   # full budget: n_timesteps below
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
  activation_fn: tanh
  log_std_init: -2.980653076027629
  ortho_init: null
hyperparams:
  learning_rate: 0.000171815716690711
  n_steps: 128
  batch_size: 256
  n_epochs: 20
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  target_kl: null
description: 'PPO from scratch on the protocol''s train split; a = clip(beta a_rl)
  at the cap-200 track: torques up to 200 N m [hyperparameters searched by smc_gym.tune_agent]'
