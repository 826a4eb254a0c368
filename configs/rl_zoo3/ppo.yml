# rl-baselines3-zoo hyperparameters for TwoLinkTracking-v0, PPO: the settings of configs/agents/ppo.yaml
# (the RL campaign's: protocol train episodes, the cap-200 track's 200 N m, 819,200 control periods) in
# rl-zoo3's format. rl-zoo3 selects its best model by its own evaluation (episode return on a copy of the
# training env, i.e. on train episodes), not on the validation split as `python -m smc_gym.train` does.
# Train and watch:
#   python -m rl_zoo3.train --algo ppo --env TwoLinkTracking-v0 --gym-packages smc_gym \
#       --conf-file configs/rl_zoo3/ppo.yml -f logs/ --eval-freq 10000 --num-threads 1
#   python -m rl_zoo3.enjoy --algo ppo --env TwoLinkTracking-v0 --gym-packages smc_gym -f logs/ \
#       --load-best --no-render -n 10000     # --load-best: after at least one evaluation (--eval-freq)
# Without normalized rewards and clipped failure rewards PPO's value loss explodes on this env: keep both.
TwoLinkTracking-v0:
  env_kwargs:
    scenario: case1               # the protocol's base: its dynamics and disturbance
    horizon: 1.0                  # [s] training episodes of 1,000 control periods
    tau_max: [200.0, 200.0]       # [N m] the cap-200 track's limit on both joints
  env_wrapper:
    - smc_gym.rl.episodes.TrainEpisodes: {seed: 0}   # every reset a protocol train episode (seeded per env)
    - smc_gym.rl.residual.ResidualWrapper: {beta: 1.0, action_repeat: 20}   # a = clip(a_rl): up to 200 N m, held 20 ms
    - gymnasium.wrappers.ClipReward: {min_reward: -1000.0}
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_envs: 8
  n_timesteps: 40960             # decisions (819,200 control periods)
  policy: MlpPolicy
  policy_kwargs: "dict(net_arch=[128, 128], activation_fn=nn.Tanh, log_std_init=-1.1369080234829132)"
  learning_rate: !!float 5.662033057802246e-4
  n_steps: 128                    # decisions per env per rollout (1,024 per update)
  batch_size: 256
  n_epochs: 5
  gamma: 0.95
  gae_lambda: 0.98
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
