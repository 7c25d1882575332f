# The G1 of g1.yaml standing low: knees bent 1.2 rad, the hips and ankles
# chosen as `hyon robot` chooses them (soles flat, the CoM over the centre of
# the feet). Its CoM stands 0.617 m above the soles, 0.081 m lower than with
# g1.yaml's 0.3 rad, so omega = sqrt(g / h) rises from 3.75 to 3.99 rad/s
# and with it the push the ankles alone can stop, m omega d: 11.31 N s fore
# and aft (d = 0.085 m, CoM to toe or heel) against 10.63 N s, 19.41 N s
# sideways against 18.24 N s. Pushed at the pelvis for 0.1 s with both feet
# down, with g1.yaml's balancer gains, it recovers 12.5 N s forward, 13.0 N s
# backward and 18.0 N s sideways (12.75, 13.0, 18.0 with an ideal servo),
# where g1.yaml recovers 11.5, 11.5 and 16.0 (docs/actuators.md, "Pushes the
# G1 recovers").
base_scenario: g1.yaml
robot:
  initial_posture:
    left_hip_pitch_joint: -0.6074
    left_knee_joint: 1.2
    left_ankle_pitch_joint: -0.5926
    right_hip_pitch_joint: -0.6074
    right_knee_joint: 1.2
    right_ankle_pitch_joint: -0.5926
