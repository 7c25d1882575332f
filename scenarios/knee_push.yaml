# Fig. 8: in the upright posture (knees almost straight), a forward push at
# the left knee. The knee follows, the body moves up and down, and the
# balancer keeps the CoM over the support centre.
base_scenario: stand.yaml
duration: 5.0
robot:
  initial_posture:
    # Legs nearly straight, leaning so the CoM is above the support centre.
    l_hip_flexion: 0.031
    l_knee: 0.05
    l_ankle_flexion: -0.081
    r_hip_flexion: 0.031
    r_knee: 0.05
    r_ankle_flexion: -0.081
  joint_groups:
    legs:
      # Weaker than stand.yaml's 100 N m/rad, so the knee can follow.
      posture_stiffness: 20.0
pushes:
  - body: l_shank
    p_BQ: [0.0, 0.0, 0.0]   # the knee joint
    force: [20.0, 0.0, 0.0]
    start: 1.0
    duration: 1.0
plot:
  axis: x
  base_angle: pitch
  torso_joints: [torso_flexion]
  hip_joints: [l_hip_flexion, l_knee, l_ankle_flexion]
