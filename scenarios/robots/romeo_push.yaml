# The standing Romeo pushed sideways at its base for 0.1 s (0.5 s into the
# run): an impulse of 15 N s, 0.63 of its capture-point bound
# m omega d = 23.69 N s (hyon/commands/recovery_map.py), and it recovers. It also
# recovers 20 N s and falls at 25 N s.
base_scenario: romeo.yaml
duration: 3.0
pushes:
  - {body: base_link, p_BQ: [0.0, 0.0, 0.0], force: [0.0, 150.0, 0.0], start: 0.5, duration: 0.1}
