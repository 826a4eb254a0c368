# Effort tracks (smc_gym.tracks; docs/tracks.md has the measurements and the rule): each is one actuator limit
# applied to every policy (the env clips at tau_max; a trained agent's action scale is set to it) and budgets
# per run and joint on the peak torque [N m], the torque's chattering rate (total variation per second)
# [N m/s] and its energy (integral of tau^2 dt) [N^2 m^2 s], checked on every scenario listed.
# Budgets: the envelope of the seven default controllers under the track's limit over the six scenarios,
# rounded up (to 1,000 N m/s and 10,000 N^2 m^2 s); the peak budget is the limit.
tracks:
  - name: cap-200
    description: "200 N m on both joints: the limit the RL campaign trains every agent under (pure RL a = clip(a_rl), beta 1), near the light-arm peaks of the default controllers (95-244 N m)"
    tau_max: 200.0
    # measured (docs/tracks.md): defaults under 200 N m reach 14,861 N m/s (super-twisting, case2) and
    # 393,335 N^2 m^2 s (pid, initial-conditions)
    budgets: {max_torque_Nm: 200.0, chattering_rate_Nm_s: 15000.0, control_effort_N2m2s: 400000.0}
    scenarios: [case1, case2, initial-conditions, light-arm, mismatch, randomized]
  - name: paper-1000
    description: "1000 N m on both joints: the env's default limit, under which the main tables run (the paper states none)"
    tau_max: 1000.0
    # measured (docs/tracks.md): defaults under 1000 N m reach 15,329 N m/s (super-twisting, case2) and
    # 482,210 N^2 m^2 s (pid, randomized)
    budgets: {max_torque_Nm: 1000.0, chattering_rate_Nm_s: 16000.0, control_effort_N2m2s: 490000.0}
    scenarios: [case1, case2, initial-conditions, light-arm, mismatch, randomized]
