# The evaluation protocol (issue 21): which episodes training and tuning may use (train), which
# checkpoint selection and the choice among tuned candidates may use (validation), and which only the
# leaderboard runs (test). Loaded by smc_gym.protocol; recorded (sha256 and content) in provenance.json.
#
# An episode is (reference seed s, start index j): the reference family is families[s mod 6] (in the
# order below), its parameters drawn from default_rng([s, 0]) within the ranges below (a list is a fixed
# value, {low, high} a uniform draw per joint, integers where both ends are, {choices} one of them), the family's own `seed`
# field is s; the start state (q0 = q_d(0) + e0, dq0 = dq_d(0) + de0) and the plant factor come from
# default_rng([s, 1 + j]). The splits' seed ranges are disjoint, so no two splits share an episode.
base: case1          # every episode is this scenario (10 s, heavy arm, the paper's disturbance) with ...
families:            # ... the reference below (ranges inside each family's declared field ranges)
  sine:
    amplitude: {low: 0.3, high: 1.2}          # [rad]
    omega: {low: 1.0, high: 4.0}              # [rad/s]
    phase: {low: -3.141592653589793, high: 3.141592653589793}   # [rad]
    offset: {low: -0.5, high: 0.5}            # [rad]
  multisine:
    amplitude: {low: 0.3, high: 1.0}          # [rad] sum of the component amplitudes per joint
    components: {low: 3, high: 8}
    band: {low: [0.05, 0.4], high: [0.3, 0.8]}    # [Hz] band [low, high] (low <= 0.3 < 0.4 <= high)
    offset: {low: -0.5, high: 0.5}            # [rad]
  waypoints:
    amplitude: {low: 0.4, high: 1.0}          # [rad] waypoints within offset +- amplitude
    offset: {low: -0.3, high: 0.3}            # [rad]
    waypoints: {low: 5, high: 8}
    duration: {low: 1.0, high: 2.5}           # [s] each move
    dwell: {low: 0.2, high: 1.0}              # [s] at each waypoint
  chirp:
    amplitude: {low: 0.3, high: 0.8}          # [rad]
    band: {low: [0.05, 0.5], high: [0.2, 1.0]}    # [Hz] start, end frequency
    duration: {low: 5.0, high: 10.0}          # [s] sweep time
    phase: {low: -3.141592653589793, high: 3.141592653589793}   # [rad]
    offset: {low: -0.3, high: 0.3}            # [rad]
  circle:              # ISO 9283-style path tests on the heavy arm (l1 = 1 m, l2 = 0.8 m)
    center: {low: [0.8, -0.4], high: [1.1, 0.4]}   # [m] |c| in [0.8, 1.17] ...
    radius: {low: 0.15, high: 0.3}            # [m] ... so the path stays 0.5-1.47 m from the base
    speed: {low: 0.2, high: 0.8}              # [m/s] several path speeds
    elbow: {choices: [-1, 1]}                 # both elbow branches
    link_lengths: [1.0, 0.8]                  # [m] the heavy preset's
  figure-eight:
    center: {low: [0.8, -0.4], high: [1.1, 0.4]}
    radius: {low: 0.15, high: 0.3}
    speed: {low: 0.2, high: 0.8}
    elbow: {choices: [-1, 1]}
    link_lengths: [1.0, 0.8]
start:
  q_error: [-0.3, 0.3]      # [rad] q0 - q_d(0), uniform per joint (case1 starts 0.2 rad off: 11.5 deg)
  dq_error: [-0.5, 0.5]     # [rad/s] dq0 - dq_d(0), uniform per joint
plant: {dist: loguniform, low: 0.7, high: 1.4}   # one factor on the base plant's p1..p5 (the nominal model stays)
splits:
  train: {seeds: [0, 1000000]}                                       # open: any seed, any start index
  validation: {seeds: [1000000, 2000000], references: 18, starts: 2}  # the first 18 seeds x 2 starts
  test: {seeds: [2000000, 3000000], references: 18, starts: 2}        # fixed: 36 episodes, leaderboard only
