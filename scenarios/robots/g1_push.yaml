# The standing G1 pushed sideways at the pelvis for 0.1 s (0.5 s into the
# run): an impulse of PUSH N s, PUSH_RATIO of its capture-point bound
# m omega d (hyon/recovery_map.py), and it recovers.
base_scenario: g1.yaml
duration: 3.0
pushes:
  - {body: pelvis, p_BQ: [0.0, 0.0, 0.0], force: [0.0, 100.0, 0.0], start: 0.5, duration: 0.1}
