# A sustained leftward push at the pelvis that drives the desired CoP over
# the left foot, near the edge of the support polygon: there the paper's
# norm-minimal rule asks the right foot's outer corners to pull, which the
# ground cannot do. Compare `controller: {allocation: pseudo_inverse}`.
base_scenario: stand.yaml
duration: 5.0
pushes:
  - body: pelvis
    p_BQ: [0.0, 0.0, 0.0]
    force: [0.0, 80.0, 0.0]
    start: 1.0
    duration: 3.0
