# Pure PPO on case1 (no base policy). Shipped as agents/ppo/seed-<k>/ (default seed: agents/ppo/default_seed.txt).
#   python -m smc_gym.train --algo ppo --seeds 0,1,2
# Hyperparameters: trial 21 of the Optuna study leaderboard/tuning/ppo-hparams/ (search space
# configs/agents/search/ppo.yaml; 2M control periods per trial, training seed 0): 2.47 deg case1 mean RMSE at
# 2M control periods, against 7.52 deg for the previous hyperparameters at the same budget and seed.
description: "PPO from scratch on case1; a = clip(beta a_rl): torques up to beta * tau_max = 200 N m"
algo: ppo
residual: null
beta: 0.2                   # pure RL: a = clip(beta a_rl), +-200 N m (tau_max is 1000 N m; case1 needs up to 166 N m)
observation: full           # the feedforward needs q_d, dq_d, ddq_d
scenario: case1
train_horizon: 1.0          # [s] training episodes of 1,000 steps (evaluation: the full 10 s scenario) ...
train_time_shifts: 8        # ... env i starting the reference i/8 of its period later: the 8 envs cover the cycle
action_repeat: 20           # training only: the action is held 20 control periods (20 ms); deployed: every 1 ms
n_timesteps: 8000000        # control periods (400,000 PPO decisions over 8 envs): 4x the search's trial budget
n_envs: 8
seed: 0
normalize: true             # VecNormalize on observations, saved as normalization.json and used when deployed
normalize_reward: true      # PPO's value targets on a unit scale (training only)
reward_clip: 1000.0         # training only: the env's failure reward (up to -6e5 in one step) clipped to -1000
eval_freq: 200000           # control periods between evaluations (deployed agent, full 10 s case1)
eval_scenarios: [case1]
eval_horizon: null
policy: MlpPolicy
policy_kwargs:
  net_arch: [128, 128]
  activation_fn: tanh
  log_std_init: -1.1369080234829132  # exploration noise: std 0.32, i.e. 64 N m of torque (searched)
hyperparams:
  learning_rate: 5.662033057802246e-4
  n_steps: 128              # decisions per env per rollout (1,024 per update)
  batch_size: 256
  n_epochs: 5
  gamma: 0.95               # per 20 ms decision: a horizon of about 0.4 s
  gae_lambda: 0.98
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
