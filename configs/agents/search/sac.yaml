# SAC search space for python -m smc_gym.tune_agent --algo sac (around configs/agents/sac.yaml, whose values
# are all inside it: the study's trial 0): learning rate, discount per decision, decision period, network,
# batch, target smoothing, the initial entropy coefficient and the update ratio.
description: "SAC on case1: learning rate, horizon, decision period, network, entropy, update ratio"
algo: sac
params:
  hyperparams.learning_rate: {type: loguniform, low: 5.0e-5, high: 3.0e-3}
  hyperparams.gamma: {type: categorical, choices: [0.9, 0.95, 0.98, 0.99]}
  action_repeat: {type: categorical, choices: [5, 10, 20]}
  policy_kwargs.net_arch: {type: categorical, choices: [[64, 64], [128, 128], [256, 256]]}
  hyperparams.batch_size: {type: categorical, choices: [128, 256, 512]}
  hyperparams.tau: {type: loguniform, low: 1.0e-3, high: 5.0e-2}
  hyperparams.ent_coef: {type: categorical, choices: [auto, auto_0.1, auto_0.01]}
  hyperparams.gradient_steps: {type: categorical, choices: [1, 2, 4]}
