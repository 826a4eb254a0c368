# Derived from case1 (see its comments); what differs is marked.
name: mismatch
description: "case1 with the controllers nominal model 20% light: masses and inertias (all of p1..p5) x 0.8"
arm: heavy
nominal_scale: 0.8   # nominal p = 0.8 x plant p: masses and inertias 20% off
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
