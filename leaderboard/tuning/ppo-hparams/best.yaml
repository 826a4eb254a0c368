# ppo hyperparameters searched by smc_gym.tune_agent (Optuna TPE + MedianPruner; study 'ppo@case1').
# trial budget 2000000 control periods, 8 evaluations, training seed 0; objective: best evaluation's case1 mean RMSE [deg]
# trials: 26 (12 complete, 13 pruned); wall time 2053 s
# command: python -m smc_gym.tune_agent --algo ppo --trials 200 --timesteps 2000000 --evaluations 8 --seed 0 --timeout 3840 --out leaderboard/tuning/ppo-hparams --no-progress  (+200 trials, 1 jobs, local)
# best:  trial 21, 2.4666 deg at the trial budget
# start: trial 0 (the starting config), 7.5179 deg (complete)
#   python -m smc_gym.train --algo ppo --config best.yaml   # full budget: n_timesteps below
algo: ppo
residual: null
beta: 0.2
include_base_action: true
observation: full
scenario: case1
train_horizon: 1.0
action_repeat: 20
train_time_shifts: 8
n_timesteps: 20000000
n_envs: 8
seed: 0
normalize: true
normalize_reward: true
reward_clip: 1000.0
clip_obs: 10.0
eval_freq: 200000
eval_scenarios:
- case1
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
description: 'PPO from scratch on case1; a = clip(beta a_rl): torques up to beta *
  tau_max = 200 N m [hyperparameters searched by smc_gym.tune_agent]'
