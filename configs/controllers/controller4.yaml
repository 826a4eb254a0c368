# Controller 4 of Zhang et al. (2022): linear surface (Eq. 56) + the double-power reaching law of
# ref. [36] (Eq. 57, no k3 term) + the paper's adaptive law; torque Eq. (57).
name: controller4
description: "Controller 4 [36]: linear surface (Eq. 56) + double-power reaching law (Eq. 57)"
surface:
  kind: linear                   # Eq. (56)
  c1: 1.0
reaching:
  kind: double_power             # Eq. (57)
  k1: 2.0
  b1: 1.5
  k2: 2.0
  b2: 0.5
adaptive:
  p1: 0.008
  p2: 0.008
  p3: 0.008
  m1: 0.01
  m2: 0.01
  m3: 0.01
boundary_layer: 0.0
