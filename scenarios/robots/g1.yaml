# The Unitree G1 (29 joints, 33.3 kg) exactly as example-robot-data 6.0.0
# installs it (pip install 'hyon[robots]'), standing 5 s on both feet. Its
# soles are four collision spheres each, so the contact points come from the
# model. A sideways push: g1_push.yaml.
duration: 5.0
robot:
  model: package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf
  packages:
    example-robot-data: dist://example-robot-data/cmeel.prefix/share/example-robot-data
  floating_base: pelvis
  contacts:
    - {name: left_foot, body: left_ankle_roll_link}    # points: its collision spheres
    - {name: right_foot, body: right_ankle_roll_link}
  # Knees bent 0.3 rad, the hips and ankles chosen by `hyon robot` so the
  # soles stay flat and the CoM is over the centre of the feet.
  initial_posture:
    left_hip_pitch_joint: -0.1309
    left_knee_joint: 0.3
    left_ankle_pitch_joint: -0.1691
    right_hip_pitch_joint: -0.1309
    right_knee_joint: 0.3
    right_ankle_pitch_joint: -0.1691
  joint_groups:
    legs:
      joints: [left_hip_pitch_joint, left_hip_roll_joint, left_hip_yaw_joint, left_knee_joint,
               left_ankle_pitch_joint, right_hip_pitch_joint, right_hip_roll_joint,
               right_hip_yaw_joint, right_knee_joint, right_ankle_pitch_joint]
      damping: 1.0
      posture_stiffness: 30.0
    legs_light:
      # The ankle rolls turn a 0.4 g m^2 foot: the 1 ms tick carries at most
      # 0.387 N m s/rad of damping on it (over it the unloaded foot chatters
      # and, with a fast servo, hops: docs/actuators.md), as `hyon robot` writes.
      joints: [left_ankle_roll_joint, right_ankle_roll_joint]
      damping: 0.387
      posture_stiffness: 30.0
    torso:
      joints: [waist_yaw_joint, waist_roll_joint, waist_pitch_joint]
      damping: 2.0
      posture_stiffness: 30.0
    arms:
      joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint,
               left_elbow_joint, left_wrist_roll_joint, left_wrist_pitch_joint,
               left_wrist_yaw_joint, right_shoulder_pitch_joint, right_shoulder_roll_joint,
               right_shoulder_yaw_joint, right_elbow_joint, right_wrist_roll_joint,
               right_wrist_pitch_joint, right_wrist_yaw_joint]
      damping: 0.2
      posture_stiffness: 5.0
controller:
  # Its feet reach 0.085 m fore and aft of the CoM: the ankles alone stop
  # about m omega d = 10.6 N s there. Fore and aft the balancer's gains are
  # twenty times the paper's: K_D = 200 1/s asks for the CoP at the toe or
  # the heel (0.08 m off) from 6 mm/s of CoM speed, where kd = 10 asks for it
  # from 112 mm/s, and K_P = 1000 1/s^2 keeps the CoM's return to the target
  # at a time constant of 0.2 s (kp = 50 with that damping: 4 s). Sideways,
  # where the stance is wide, such damping tilts the feet (7.4 deg on a
  # 10 N s push with kd = 96 on both axes): there the gains stay the paper's.
  # Pushed at the pelvis, 0.1 s, both feet down, it recovers 11.5 N s forward
  # and backward and 16.5 sideways, where the paper's gains on both axes and
  # a 0.01 m CoP margin recover 10.75, 10.75 and 16.25 (docs/actuators.md,
  # "Pushes the G1 recovers").
  balancer: {kp: 50.0, kd: 10.0, kp_scale: [20.0, 1.0], kd_scale: [20.0, 1.0]}
  cop_margin: 0.005
plot:
  axis: y
  base_angle: roll
  torso_joints: [waist_roll_joint]
  hip_joints: [left_hip_roll_joint, right_hip_roll_joint]
