# rl-baselines3-zoo hyperparameters for TwoLinkTracking-v0, TD3: the settings of configs/agents/td3.yaml
# (the RL campaign's: protocol train episodes, the cap-200 track's 200 N m, 819,200 control periods) in
# rl-zoo3's format. rl-zoo3 selects its best model by its own evaluation (episode return on a copy of the
# training env, i.e. on train episodes), not on the validation split as `python -m smc_gym.train` does.
# Train and watch:
#   python -m rl_zoo3.train --algo td3 --env TwoLinkTracking-v0 --gym-packages smc_gym \
#       --conf-file configs/rl_zoo3/td3.yml -f logs/ --eval-freq 10000 --num-threads 1
#   python -m rl_zoo3.enjoy --algo td3 --env TwoLinkTracking-v0 --gym-packages smc_gym -f logs/ \
#       --load-best --no-render -n 10000     # --load-best: after at least one evaluation (--eval-freq)
TwoLinkTracking-v0:
  env_kwargs:
    scenario: case1               # the protocol's base: its dynamics and disturbance
    horizon: 1.0                  # [s] training episodes of 1,000 control periods
    tau_max: [200.0, 200.0]       # [N m] the cap-200 track's limit on both joints
  env_wrapper:
    - smc_gym.rl.episodes.TrainEpisodes: {seed: 0}   # every reset a protocol train episode (seeded per env)
    - smc_gym.rl.residual.ResidualWrapper: {beta: 1.0, action_repeat: 10}   # a = clip(a_rl): up to 200 N m, held 10 ms
    - gymnasium.wrappers.ClipReward: {min_reward: -1000.0}
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_envs: 4
  n_timesteps: 81920             # decisions (819,200 control periods)
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"
  learning_rate: !!float 1e-3
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.95
  train_freq: 1
  gradient_steps: 4
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  noise_type: normal
  noise_std: 0.1
