# The shipped humanoid stands on its right foot and its right hand, the hand
# pressing down on the top of a rail at its right, with its CoM 2 cm outside
# the stance foot's polygon, toward the rail (docs/contacts.md, "The support
# region in the CoP clamp").
#
# The rail is a long thin box (1.5 m along x, 5 cm square) at hip height: its
# top at 0.8098 m, the hip joints' height over the soles in stand.yaml's
# posture. The shipped arm reaches it abducted sideways, the elbow bent as in
# stand.yaml: shoulder adduction -1.0 rad, elbow -0.3 rad, the wrist turned
# back by as much (flexion 0.3, adduction 1.0, its limit) so that the hand's lower
# corners lie level on the top, 0.70 m to the right of the right foot's
# centre. (The arm hanging ends 0.2 m lower; a straight elbow makes the arm a
# strut, whose force along it the joint torques do not set.) The legs lean
# the pelvis toward the rail (hip adduction 0.2616 rad, the ankles turned
# back by as much, the feet level): in that posture the CoM is 2 cm outside
# the right foot's outer edge already, and the balancer's target is there
# from the start (controller.balancer.target_offset: the right foot's centre
# moved 7 cm toward the rail; its points span 10 cm across), so the robot
# starts at rest on the feet and the hand, outside the feet's polygon.
#
# Phases (single_support.yaml's pattern): at 1 s the left foot's corners
# become inactive and its leg is lifted by its position servos in 1 s; the
# robot then stands on the right foot and the hand for 8 s. The hand carries
# 10 % of the weight: with that share, the CoM 2 cm outside the foot puts the
# foot's CoP at its centre (0.9 y_f + 0.1 y_hand = y_CoM).
base_scenario: stand.yaml
duration: 10.0
report: {settle_time: 3.0}
robot:
  initial_posture:
    l_hip_adduction: 0.2616
    r_hip_adduction: 0.2616
    l_ankle_inversion: -0.2616
    r_ankle_inversion: -0.2616
    r_shoulder_flexion: 0.0
    r_shoulder_adduction: -1.0
    r_elbow: -0.3
    r_wrist_flexion: 0.3
    r_wrist_adduction: 1.0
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
    # The hand box's lower corners, level in this posture.
    - name: right_hand
      body: r_hand
      points:
        - {name: back_outer, p_BS: [-0.04, -0.015, -0.16]}
        - {name: back_inner, p_BS: [-0.04, 0.015, -0.16]}
        - {name: front_outer, p_BS: [0.04, -0.015, -0.16]}
        - {name: front_inner, p_BS: [0.04, 0.015, -0.16]}
      face: {box: rail, side: "+z", share: 0.1}
scene:
  boxes:
    - {name: rail, size: [1.5, 0.05, 0.05], center: [0.0, -0.6116, 0.7848]}
controller:
  balancer: {kp: 50.0, kd: 10.0, target_offset: [0.0, -0.07]}
  support_schedule:
    - start: 0.0
      com_target: [right_foot]
    - start: 1.0
      active_contacts: [right_foot, right_hand]
      held_joints: {l_hip_rotation: 0.0, l_hip_adduction: 0.2616, l_hip_flexion: -0.45,
                    l_knee: 0.9, l_ankle_rotation: 0.0, l_ankle_flexion: -0.45,
                    l_ankle_inversion: -0.2616}
      ramp: 1.0
plot:
  axis: y
