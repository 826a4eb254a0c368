# Residual SAC on top of the paper's controller ("proposed") on the light arm, where the paper's gains
# leave joint 2 with an error of several degrees. Shipped as agents/residual-sac/.
#   python -m smc_gym.train --algo sac --residual proposed
description: "SAC residual on proposed: a = clip(a_proposed + beta a_rl), trained on light-arm"
algo: sac
residual: proposed          # base policy (make_policy name); its v_hat state lives inside the wrapper
beta: 0.05                  # residual torque up to beta * tau_max = 50 N m per joint
include_base_action: true   # observation = 14 env values + the base's normalized action
scenario: light-arm
train_horizon: 3.0          # [s] training episodes of 3,000 steps (evaluation: the full 10 s scenario)
action_repeat: 1            # the residual acts at every 1 ms control period, as deployed
n_timesteps: 100000         # control periods
n_envs: 1
seed: 0
normalize: true             # VecNormalize on observations, saved as vecnormalize.pkl and used when deployed
normalize_reward: false
eval_freq: 10000            # control periods between evaluations
eval_scenarios: [light-arm, case1]   # the first picks the best model; case1 is watched (<= 10% worse allowed)
eval_horizon: null          # full scenario horizon (10 s)
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: relu
hyperparams:
  learning_rate: 3.0e-4
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
