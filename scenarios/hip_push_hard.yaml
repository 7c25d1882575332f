# hip_push.yaml's push made hard: 150 N for 0.2 s (the same 30 N s), with
# the paper's norm-minimal allocation (eqs 22-24). The desired CoP runs to
# the edge of the support, where that allocation asks the right foot's outer
# corners to pull; the foot lifts, lands, and the robot still recovers
# (docs/results.md compares the push-only "feasible" allocation).
base_scenario: hip_push.yaml
controller:
  allocation: pseudo_inverse
pushes:
  - body: pelvis
    p_BQ: [0.0, 0.0, 0.0]
    force: [0.0, 150.0, 0.0]
    start: 1.0
    duration: 0.2
