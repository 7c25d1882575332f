# Stand on the left foot (P4, P7): after 0.5 s of standing, the CoM target
# moves over the left foot in 2 s of double support; then the right foot's
# corners become inactive and the right leg, taken out of the contact task,
# is lifted by its local position servos in 1 s; the robot then stands on one
# foot for 5 s.
base_scenario: stand.yaml
duration: 9.5
controller:
  support_schedule:
    - start: 0.0
    - start: 0.5
      com_target: [left_foot]
      ramp: 2.0
    - start: 3.0
      active_contacts: [left_foot]
      held_joints: {r_hip_rotation: 0.0, r_hip_adduction: 0.0, r_hip_flexion: -0.45,
                    r_knee: 0.9, r_ankle_rotation: 0.0, r_ankle_flexion: -0.45,
                    r_ankle_inversion: 0.0}
      ramp: 1.0
