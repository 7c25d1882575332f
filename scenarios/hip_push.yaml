# A leftward push at the hip (the pelvis), as in the paper's Fig. 4: the
# robot yields, the desired CoP moves toward the left foot, and it recovers.
# 60 N for 0.5 s keeps the desired CoP where the norm-minimal allocation
# needs no corner to pull (docs/results.md).
base_scenario: stand.yaml
duration: 6.0
pushes:
  - body: pelvis
    p_BQ: [0.0, 0.0, 0.0]
    force: [0.0, 60.0, 0.0]
    start: 1.0
    duration: 0.5
