# A leftward push at the torso (the chest, 0.2 m above the lumbar joints),
# as in the paper's Fig. 5: the upper body bends away, the robot yields and
# recovers.
base_scenario: stand.yaml
duration: 6.0
pushes:
  - body: torso
    p_BQ: [0.0, 0.0, 0.2]
    force: [0.0, 40.0, 0.0]
    start: 1.0
    duration: 0.5
