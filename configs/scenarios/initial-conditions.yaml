# Derived from case1 (see its comments); what differs is marked.
name: initial-conditions
description: "Fig. 7 study: case1 from initial positions of different size (C1, C2, C3 and more)"
arm: heavy
dt: 0.001          # [s] control period, zero-order hold
horizon: 10.0      # [s] 10,000 steps
substeps: 1
integrator: rk4
reference: {kind: sine, amplitude: [1.0, 1.0], omega: [3.0, 3.0], phase: [0.0, 1.5707963267948966], offset: [0.0, 0.0]}
disturbance: {kind: paper, bias: [1.0, 1.0], amplitude: [2.0, 2.0], frequency: [1.0, 1.0]}
noise: {sigma_q: [0.0, 0.0], sigma_dq: [0.0, 0.0]}
tau_max: [1000.0, 1000.0]   # [N m]
q0: [0.2, 0.8]     # [rad]
dq0: [0.0, 0.0]    # [rad/s]
max_joint_speed: 50.0
# q0 of every run of the study [rad]; q_d(0) = [0, 1], so the initial errors are about 0.2, 0.5, 1.0 and 1.5 rad
initial_conditions:
  - [0.2, 0.8]
  - [0.5, 0.5]
  - [-1.0, 2.0]
  - [1.5, -0.5]
