# A table 0.43 m in front of the feet's centre, its top at 0.8256 m (nearer
# than lean_on_table.yaml's, which the hand reaches only with the torso
# bowed), the right arm starting from hanging down: the reach
# (controller.reach, docs/contacts.md) brings the hand's points onto the
# table top, switches the hand's contact on at arrival and ramps its 20 %
# share in.
base_scenario: stand.yaml
duration: 6.0
# The force figures once the share has ramped in (arrival near 2.0 s).
report: {settle_time: 3.0}
robot:
  initial_posture:
    r_shoulder_flexion: 0.0
    r_shoulder_adduction: 0.0
    r_elbow: -0.8
    r_wrist_flexion: 0.9
  joint_groups:
    # The posture springs pull the arm back toward hanging: soft, so that
    # the reach's spring holds the hand within its tolerance.
    arms: {posture_stiffness: 2.0}
  # The hand's points leveled for the posture the reach brings the arm to
  # (shoulder -0.54, elbow -0.77, wrist 0.88 rad: the hand pitched 22
  # degrees), not lean_on_table.yaml's.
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
        - {name: front_outer, p_BS: [0.0261, -0.015, -0.19031]}
        - {name: front_inner, p_BS: [0.0261, 0.015, -0.19031]}
      face: {box: table, side: "+z", share: 0.2}
controller:
  reach:
    enabled: true
    contact: right_hand
    point: [0.419, -0.2, 0.827]
    tolerance: 0.015
    speed_tolerance: 0.05
    stiffness: 1500.0
    damping: 100.0
    max_force: 150.0
    clearance: 0.3
    start: 0.5
scene:
  boxes:
    - {name: table, size: [0.4, 0.6, 0.8256], center: [0.537, -0.2, 0.4128]}
