# Derived from case1 (see its comments); what differs is marked.
name: case2
description: "Paper Case 2: case1 plus Gaussian measurement noise on q (1e-3 rad) and dq (1e-2 rad/s)"
arm: heavy
dt: 0.001          # [s] control period, zero-order hold
horizon: 10.0      # [s] 10,000 steps
substeps: 1
integrator: rk4
reference: {kind: sine, amplitude: [1.0, 1.0], omega: [3.0, 3.0], phase: [0.0, 1.5707963267948966], offset: [0.0, 0.0]}
disturbance: {kind: paper, bias: [1.0, 1.0], amplitude: [2.0, 2.0], frequency: [1.0, 1.0]}
noise: {sigma_q: [0.001, 0.001], sigma_dq: [0.01, 0.01]}   # DESIGN.md section 2
tau_max: [1000.0, 1000.0]   # [N m]
q0: [0.2, 0.8]     # [rad]
dq0: [0.0, 0.0]    # [rad/s]
max_joint_speed: 50.0
