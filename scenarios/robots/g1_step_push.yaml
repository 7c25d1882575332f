# The standing G1 pushed forward at the pelvis for 0.1 s (0.5 s into the
# run): 13.8 N s, 1.2 times its stepping-off forward limit (it recovers
# 11.5 N s and falls at 11.5625 N s without a step, bisected with single
# runs, docs/sweeps.md). With the capture-point step one foot swings forward
# and the robot stands; without it the robot falls. The G1's feet stand
# 0.24 m apart: the swing foot lands at least 0.2 m from the stance foot.
# Its feet are smaller than the shipped humanoid's: the step triggers at the
# support polygon itself (margin 0; with the default -0.03 m a 12.75 N s
# push fell).
base_scenario: g1.yaml
duration: 3.5
controller:
  stepping:
    enabled: true
    margin: 0.0
    clearance: 0.2
    stance_stiffness: 300.0
    stance_damping: 60.0
    # Its leg and foot are lighter: softer swing springs, and dampers that
    # turn its foot (0.0004 kg m^2 about the ankle roll) within the tick.
    stiffness: 1200.0
    damping: 40.0
pushes:
  - {body: pelvis, p_BQ: [0.0, 0.0, 0.0], force: [138.0, 0.0, 0.0], start: 0.5, duration: 0.1}
