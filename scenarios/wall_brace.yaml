# The shipped humanoid with its left hand braced on a wall at its left, at
# shoulder height (robot.contacts[2].face, docs/scenarios.md "Contacts on a
# scene face"), pushed at the pelvis toward the wall: 70 N s over 0.1 s. The
# arm is raised sideways (shoulder 1.5 rad), the elbow bent 0.6 rad forward
# in the horizontal plane and the wrist turned back so the hand's fingertip
# face is flat on the wall: its four corners lie 0.816 m to the left of the
# pelvis, 1.21-1.24 m up (the shoulder is at 1.26 m). The wall's face is
# where the contact spheres rest. The hand's share is free: the allocator's
# least-norm forces give it what the wrench asks, a few newtons standing,
# about 100 N against the wall during the push.
# Measured (docs/contacts.md, "Bracing on a wall"): it recovers this push,
# upright with the CoM within 5 mm of the feet's centre 2 s after it; with
# the hand's contact off (the same scene and posture, the hand left out of
# the active contacts) it falls. Bisected with 3 s runs to 1 N s, it
# recovers 83.6 N s toward the wall with the hand on, 64.8 N s off.
base_scenario: stand.yaml
duration: 3.0
report: {settle_time: 2.6}
robot:
  initial_posture:
    l_shoulder_adduction: 1.5
    l_elbow: -0.6
    l_wrist_flexion: 0.6
    l_wrist_adduction: 0.0708
    # The hips shifted 13 mm away from the wall (both legs leaning 0.0173 rad,
    # the feet kept flat), so that the CoM starts over the feet's centre
    # sideways with the arm raised (10.8 mm toward the wall otherwise).
    l_hip_adduction: 0.0173
    r_hip_adduction: 0.0173
    l_ankle_inversion: -0.0173
    r_ankle_inversion: -0.0173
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
    # The hand box's fingertip corners, flat on the wall in this posture.
    - name: left_hand
      body: l_hand
      points:
        - {name: back_outer, p_BS: [-0.04, 0.015, -0.16]}
        - {name: back_inner, p_BS: [-0.04, -0.015, -0.16]}
        - {name: front_outer, p_BS: [0.04, 0.015, -0.16]}
        - {name: front_inner, p_BS: [0.04, -0.015, -0.16]}
      face: {box: wall, side: "-y", friction: 0.6}
scene:
  boxes:
    - {name: wall, size: [2.0, 0.2, 2.4], center: [0.0, 0.9212, 1.2], friction: 0.6}
pushes:
  - {body: pelvis, p_BQ: [0.0, 0.0, 0.0], force: [0.0, 700.0, 0.0], start: 0.5, duration: 0.1}
