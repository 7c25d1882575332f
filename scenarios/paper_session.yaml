# The paper's Fig. 6: one 40 s session of quiet standing with the hip push
# of hip_push.yaml near t = 18.5 s and the torso push of torso_push.yaml
# near t = 36 s.
base_scenario: stand.yaml
duration: 40.0
pushes:
  - body: pelvis
    p_BQ: [0.0, 0.0, 0.0]
    force: [0.0, 60.0, 0.0]
    start: 18.5
    duration: 0.5
  - body: torso
    p_BQ: [0.0, 0.0, 0.2]
    force: [0.0, 40.0, 0.0]
    start: 36.0
    duration: 0.5
