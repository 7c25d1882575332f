# The standing Romeo pushed sideways at its base for 0.1 s (0.5 s into the
# run): an impulse of PUSH N s, PUSH_RATIO of its capture-point bound
# m omega d (hyon/recovery_map.py), and it recovers.
base_scenario: romeo.yaml
duration: 3.0
pushes:
  - {body: base_link, p_BQ: [0.0, 0.0, 0.0], force: [0.0, 130.0, 0.0], start: 0.5, duration: 0.1}
