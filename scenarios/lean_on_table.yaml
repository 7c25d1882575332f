# The shipped humanoid stands 10 s with its right hand resting on a table in
# front of it, the hand carrying 20 % of the weight (robot.contacts[2].face,
# docs/scenarios.md "Contacts on a scene face"). The arm reaches forward
# (shoulder flexed 1.0 rad, elbow straight, wrist 0.9 rad): the hand's
# points lie 0.43 m in front of the feet's centre, on a table top at
# 0.8256 m. The arm does not reach 0.65 m at a 0.82 m top: stretched with the
# torso upright, the wrist level within 6 degrees, it is the nearest.
base_scenario: stand.yaml
duration: 10.0
# The report's force figures over the last 8 s.
report: {settle_time: 2.0}
robot:
  initial_posture:
    r_shoulder_flexion: -1.0
    r_shoulder_adduction: 0.0
    r_elbow: 0.0
    r_wrist_flexion: 0.9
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
    # The hand box's lower corners, the front two lowered 8 mm onto the level
    # top (the hand is pitched 5.7 degrees).
    - name: right_hand
      body: r_hand
      points:
        - {name: back_outer, p_BS: [-0.04, -0.015, -0.16]}
        - {name: back_inner, p_BS: [-0.04, 0.015, -0.16]}
        - {name: front_outer, p_BS: [0.0392, -0.015, -0.16795]}
        - {name: front_inner, p_BS: [0.0392, 0.015, -0.16795]}
      face: {box: table, side: "+z", share: 0.2}
scene:
  boxes:
    - {name: table, size: [0.4, 0.6, 0.8256], center: [0.537, -0.2, 0.4128]}
