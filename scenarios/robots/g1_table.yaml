# The Unitree G1 (g1.yaml) standing 10 s with its right hand resting on a
# table in front of it, the hand carrying 10 % of the weight
# (robot.contacts[2].face, docs/scenarios.md "Contacts on a scene face").
# The forearm points forward, the elbow bent 0.4 rad down, the wrist rolled
# 90 deg and yawed 0.4 rad so the back of the hand lies flat on the top:
# its four points 0.23-0.27 m in front of the pelvis, on a top 0.7825 m up.
# The rubber hand has no collision geometry of its own, so its points are
# given: the corners of the flat back of its mesh (3 cm by 4.5 cm).
base_scenario: g1.yaml
duration: 10.0
# The report's force figures over the last 8 s.
report: {settle_time: 2.0}
controller:
  allocation: feasible    # a face contact needs the push-only allocation
robot:
  initial_posture:
    right_elbow_joint: 0.4
    right_wrist_roll_joint: 1.5708
    right_wrist_yaw_joint: 0.4001
  contacts:
    - {name: left_foot, body: left_ankle_roll_link}    # points: its collision spheres
    - {name: right_foot, body: right_ankle_roll_link}
    - name: right_hand
      body: right_rubber_hand
      points:
        - {name: back_outer, p_BS: [0.005, -0.0186, 0.014]}
        - {name: back_inner, p_BS: [0.005, -0.0186, -0.014]}
        - {name: front_outer, p_BS: [0.05, -0.0186, 0.014]}
        - {name: front_inner, p_BS: [0.05, -0.0186, -0.014]}
      face: {box: table, side: "+z", share: 0.1}
scene:
  boxes:
    - {name: table, size: [0.4, 0.6, 0.7825], center: [0.35, -0.15, 0.39125]}
