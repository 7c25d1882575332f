# A foot losing its contact, unannounced: the left foot stands on a 2 cm
# platform (the left leg bent to reach it, as in uneven_ground.yaml) that
# drops away to the floor at t = 2 s. No contact is sensed: the controller
# keeps distributing the load over all eight preset corners, the left leg
# yields down until its sole finds the floor, and balance holds.
base_scenario: stand.yaml
duration: 6.0
robot:
  initial_posture:
    l_hip_flexion: -0.23506
    l_knee: 0.55483
    l_ankle_flexion: -0.31977
ground:
  trapdoors:
    - {top_center: [0.04, 0.1, 0.02], size: [0.4, 0.2, 0.02], drop_time: 2.0, depth: 0.02}
