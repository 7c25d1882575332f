# The shipped humanoid stands 10 s with its right hand resting on a table in
# front of it, the hand carrying 20 % of the weight (robot.contacts[2].face,
# docs/scenarios.md "Contacts on a scene face"). The table's near edge is
# 0.65 m in front of the feet's centre, its top 0.82 m up. With the torso
# upright the arm does not reach that far down and out; here the robot bows:
# the torso flexed 1.0 rad, the legs tilted back a little (hips -0.136,
# knees 0.286, ankles -0.15, the feet level), the arm forward and bent
# (shoulder flexed 1.41 rad, elbow 1.45, wrist 0.95). The hand is pitched
# 52 degrees, its heel on the top and its fingers raised; its four points lie
# level on the top 0.67-0.72 m in front of the feet's centre, 2 cm past the
# edge. The CoM of that posture is 84 mm in front of the feet's centre
# (26 mm behind the toes), and the balancer's target is there too
# (controller.balancer.target_offset): the feet alone can hold it there, and
# with the hand's share the feet's CoP sits 69 mm behind their centre.
base_scenario: stand.yaml
duration: 10.0
# The report's force figures over the last 8 s.
report: {settle_time: 2.0}
robot:
  initial_posture:
    l_hip_flexion: -0.136
    l_knee: 0.286
    l_ankle_flexion: -0.15
    r_hip_flexion: -0.136
    r_knee: 0.286
    r_ankle_flexion: -0.15
    torso_flexion: 1.0
    r_shoulder_flexion: -1.41
    r_shoulder_adduction: 0.0
    r_elbow: -1.45
    r_wrist_flexion: 0.95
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
    # The hand box's back lower corners, and its front ones lowered 63 mm
    # onto the level top (the hand is pitched 52 degrees).
    - name: right_hand
      body: r_hand
      points:
        - {name: back_outer, p_BS: [-0.04, -0.015, -0.16]}
        - {name: back_inner, p_BS: [-0.04, 0.015, -0.16]}
        - {name: front_outer, p_BS: [-0.00987, -0.015, -0.19876]}
        - {name: front_inner, p_BS: [-0.00987, 0.015, -0.19876]}
      face: {box: table, side: "+z", share: 0.2}
controller:
  balancer: {kp: 50.0, kd: 10.0, target_offset: [0.0841, 0.0]}
scene:
  boxes:
    - {name: table, size: [0.4, 0.6, 0.82], center: [0.8834, -0.2, 0.41]}
