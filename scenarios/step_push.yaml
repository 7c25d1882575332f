# A forward push the feet alone cannot hold: 53 N s at the pelvis in 0.1 s
# (1.54 times the CoP-only bound m omega d; the standing limit is 41 N s,
# docs/sweeps.md). With the capture-point step (controller.stepping, its
# defaults) one foot swings forward and lands where the capture point will
# be; without it the robot falls.
base_scenario: stand.yaml
duration: 4.0
controller:
  stepping:
    enabled: true
pushes:
  - body: pelvis
    p_BQ: [0.0, 0.0, 0.0]
    force: [530.0, 0.0, 0.0]
    start: 0.5
    duration: 0.1
