# Fig. 7: while the robot balances, a hand pushes the right hand forward,
# 20 N for 1 s. The arm's torques are almost only gravity compensation, so
# it yields with almost no resistance; the balancer keeps the CoM in place.
base_scenario: stand.yaml
duration: 4.0
pushes:
  - body: r_hand
    p_BQ: [0.0, 0.0, -0.06]   # the palm
    force: [20.0, 0.0, 0.0]
    start: 1.0
    duration: 1.0
plot:
  axis: x
  base_angle: pitch
  torso_joints: [torso_flexion]
  hip_joints: [r_shoulder_flexion, r_elbow]
