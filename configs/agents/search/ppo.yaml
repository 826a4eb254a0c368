# PPO search space for python -m smc_gym.tune_agent --algo ppo (around configs/agents/ppo.yaml, whose values
# are all inside it: the study's trial 0). What limits PPO's tracking accuracy on case1, and is searched:
# the exploration noise (log_std_init: at -1 the torque noise is 0.37 * 200 = 74 N m std), the discount per
# decision (gamma) and how long a decision is held (action_repeat), the network size, the learning rate and
# the update (n_steps, batch_size, n_epochs, gae_lambda, clip_range), and reward normalization.
description: "PPO on case1: exploration noise, horizon, decision period, network, update"
algo: ppo
params:
  policy_kwargs.log_std_init: {type: uniform, low: -4.0, high: 0.0}
  hyperparams.learning_rate: {type: loguniform, low: 5.0e-5, high: 3.0e-3}
  hyperparams.gamma: {type: categorical, choices: [0.9, 0.95, 0.98, 0.99]}
  action_repeat: {type: categorical, choices: [5, 10, 20]}
  policy_kwargs.net_arch: {type: categorical, choices: [[64, 64], [128, 128], [256, 256]]}
  hyperparams.n_steps: {type: categorical, choices: [128, 256, 512]}   # decisions per env per rollout (8 envs)
  hyperparams.batch_size: {type: categorical, choices: [128, 256, 512]}
  hyperparams.n_epochs: {type: categorical, choices: [5, 10, 20]}
  hyperparams.gae_lambda: {type: categorical, choices: [0.8, 0.9, 0.95, 0.98]}
  hyperparams.clip_range: {type: categorical, choices: [0.1, 0.2, 0.3]}
  normalize_reward: {type: categorical, choices: [true, false]}
