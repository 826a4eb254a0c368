# Pure TD3 on case1 (no base policy), set up like configs/agents/sac.yaml (same env and training aids; a
# third of its budget, what one session's two cores allowed for three seeds); TD3's own settings are SB3's
# defaults except the discount and the update ratio.
#   python -m smc_gym.train --algo td3 --seeds 0,1,2   # -> agents/td3/seed-0..2/
description: "TD3 from scratch on case1; a = clip(beta a_rl): torques up to beta * tau_max = 200 N m"
algo: td3
residual: null
beta: 0.2                   # pure RL: a = clip(beta a_rl), +-200 N m (tau_max is 1000 N m; case1 needs up to 166 N m)
observation: full           # the feedforward needs q_d, dq_d, ddq_d
scenario: case1
train_horizon: 1.0          # [s] training episodes of 1,000 steps (evaluation: the full 10 s scenario) ...
train_time_shifts: 4        # ... env i starting the reference i/4 of its period later: the 4 envs cover the cycle
action_repeat: 10           # training only: the action is held 10 control periods (10 ms); deployed: every 1 ms
n_timesteps: 1000000        # control periods (100,000 TD3 decisions): a third of sac's, for compute
n_envs: 4
seed: 0
normalize: true             # VecNormalize on observations, saved as normalization.json and used when deployed
normalize_reward: false
reward_clip: 1000.0         # training only: the env's failure reward (up to -6e5 in one step) clipped to -1000
eval_freq: 30000            # control periods between evaluations (deployed agent, full 10 s case1)
eval_scenarios: [case1]
eval_horizon: null
policy: MlpPolicy
policy_kwargs:
  net_arch: [64, 64]
  activation_fn: relu
hyperparams:
  learning_rate: 1.0e-3     # SB3's TD3 default
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.95               # per 10 ms decision: a horizon of about 0.2 s
  train_freq: 1             # every vector step (4 decisions) ...
  gradient_steps: 4         # ... 4 gradient steps: one per decision
  policy_delay: 2           # the actor and the targets update every 2nd critic update
  target_policy_noise: 0.2  # target policy smoothing (normalized action units)
  target_noise_clip: 0.5
  action_noise_sigma: 0.1   # Gaussian exploration noise on the normalized action
