# Effort tracks (smc_gym.tracks; docs/tracks.md says why these numbers): each is one actuator limit applied to
# every policy (the env clips at tau_max; a trained agent's action scale is set to it) and budgets per run and
# joint on the peak torque [N m], the torque's chattering rate (total variation per second) [N m/s] and its
# energy (integral of tau^2 dt) [N^2 m^2 s], checked on every scenario listed. PROVISIONAL numbers.
tracks:
  - name: cap-200
    description: "200 N m: the RL agents' trained cap (beta 0.2 x 1000 N m) and the light-arm budgets"
    tau_max: 200.0
    budgets: {max_torque_Nm: 200.0, chattering_rate_Nm_s: 10000.0, control_effort_N2m2s: 300000.0}
    scenarios: [case1, case2, initial-conditions, light-arm, mismatch, randomized]
  - name: paper-1000
    description: "1000 N m: the env's default limit, the one the paper's controllers ran under"
    tau_max: 1000.0
    budgets: {max_torque_Nm: 1000.0, chattering_rate_Nm_s: 20000.0, control_effort_N2m2s: 500000.0}
    scenarios: [case1, case2, initial-conditions, light-arm, mismatch, randomized]
