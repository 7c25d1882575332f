# The shipped humanoid leans past its feet onto lean_on_table.yaml's table:
# its CoM 5 cm in front of the toes (the feet's front points), the right hand
# on the table top carrying 20 % of the weight. The feet alone could not hold
# it there; the CoP clamp holds the desired CoP in the static support region
# of the feet and the hand (docs/contacts.md, "The support region in the CoP
# clamp"), which with the hand's share reaches well past the toes.
#
# The table is lean_on_table.yaml's (near edge 0.65 m in front of that
# file's feet, top 0.82 m up) and so is the bow (torso flexed 1.0 rad). Here
# the legs tilt forward instead of back (ankles flexed 0.2935 rad, knees
# 0.3332, hips 0.0397, the feet level), which moves the feet 0.087 m back
# from lean_on_table.yaml's; the arm is re-aimed (shoulder flexed 1.4027 rad,
# elbow 1.485, wrist 0.95, the hand pitched 54 degrees) so that the hand's
# points lie level on the same spot of the top, 0.65 m in front of the toes.
# In that posture the CoM is 5.0 cm in front of the toes, and the balancer's
# target is there too: the feet's centre moved 0.16 m forward
# (controller.balancer.target_offset; the toes are 0.11 m in front of the
# feet's centre).
base_scenario: lean_on_table.yaml
duration: 10.0
robot:
  initial_posture:
    l_hip_flexion: -0.0397
    l_knee: 0.3332
    l_ankle_flexion: -0.2935
    r_hip_flexion: -0.0397
    r_knee: 0.3332
    r_ankle_flexion: -0.2935
    r_shoulder_flexion: -1.4027
    r_elbow: -1.485
  # The hand's points leveled for this posture's hand (pitched 54 degrees),
  # not lean_on_table.yaml's.
  contacts:
    - name: left_foot
      body: l_foot
      points:
        - {name: front_outer, p_BS: [0.15, 0.05, -0.08]}
        - {name: front_inner, p_BS: [0.15, -0.05, -0.08]}
        - {name: back_outer, p_BS: [-0.07, 0.05, -0.08]}
        - {name: back_inner, p_BS: [-0.07, -0.05, -0.08]}
    - name: right_foot
      body: r_foot
      points:
        - {name: front_outer, p_BS: [0.15, -0.05, -0.08]}
        - {name: front_inner, p_BS: [0.15, 0.05, -0.08]}
        - {name: back_outer, p_BS: [-0.07, -0.05, -0.08]}
        - {name: back_inner, p_BS: [-0.07, 0.05, -0.08]}
    - name: right_hand
      body: r_hand
      points:
        - {name: back_outer, p_BS: [-0.04, -0.015, -0.16]}
        - {name: back_inner, p_BS: [-0.04, 0.015, -0.16]}
        - {name: front_outer, p_BS: [-0.01199, -0.015, -0.19816]}
        - {name: front_inner, p_BS: [-0.01199, 0.015, -0.19816]}
      face: {box: table, side: "+z", share: 0.2}
controller:
  balancer: {kp: 50.0, kd: 10.0, target_offset: [0.16, 0.0]}
plot:
  axis: x
  base_angle: pitch
  hip_joints: [l_ankle_flexion, r_ankle_flexion]
