# TD3 search space for python -m smc_gym.tune_agent --algo td3 (around configs/agents/td3.yaml, whose values
# are all inside it: the study's trial 0): learning rate, discount per decision, decision period, network,
# batch, exploration and target-smoothing noise, update ratio.
description: "TD3 on case1: learning rate, horizon, decision period, network, noise, update ratio"
algo: td3
params:
  hyperparams.learning_rate: {type: loguniform, low: 5.0e-5, high: 3.0e-3}
  hyperparams.gamma: {type: categorical, choices: [0.9, 0.95, 0.98, 0.99]}
  action_repeat: {type: categorical, choices: [5, 10, 20]}
  policy_kwargs.net_arch: {type: categorical, choices: [[64, 64], [128, 128], [256, 256]]}
  hyperparams.batch_size: {type: categorical, choices: [128, 256, 512]}
  hyperparams.action_noise_sigma: {type: uniform, low: 0.0, high: 0.5}
  hyperparams.target_policy_noise: {type: uniform, low: 0.05, high: 0.5}
  hyperparams.gradient_steps: {type: categorical, choices: [1, 2, 4]}
