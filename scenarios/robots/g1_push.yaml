# The standing G1 pushed sideways at the pelvis for 0.1 s (0.5 s into the
# run): an impulse of 12 N s, 0.66 of its capture-point bound
# m omega d = 18.24 N s (hyon/commands/recovery_map.py), and it recovers. It also
# recovers 15 N s and falls at 20 N s.
base_scenario: g1.yaml
duration: 3.0
pushes:
  - {body: pelvis, p_BQ: [0.0, 0.0, 0.0], force: [0.0, 120.0, 0.0], start: 0.5, duration: 0.1}
