# Quiet standing for 10 s on both feet: the shipped 34-joint humanoid under
# the balancer, the CoP clamp, the norm-minimal allocation and eq (25).
duration: 10.0
plant_config:
  time_step: 0.001
  contact_model: point
  discrete_contact_approximation: sap
robot:
  model: ../models/hyon_humanoid/hyon_humanoid.urdf
  floating_base: pelvis
  contacts:
    - name: left_foot
      body: l_foot
      points:
        - {name: front_outer, p_BS: [0.15, 0.05, -0.08]}
        - {name: front_inner, p_BS: [0.15, -0.05, -0.08]}
        - {name: back_outer, p_BS: [-0.07, 0.05, -0.08]}
        - {name: back_inner, p_BS: [-0.07, -0.05, -0.08]}
    - name: right_foot
      body: r_foot
      points:
        - {name: front_outer, p_BS: [0.15, -0.05, -0.08]}
        - {name: front_inner, p_BS: [0.15, 0.05, -0.08]}
        - {name: back_outer, p_BS: [-0.07, -0.05, -0.08]}
        - {name: back_inner, p_BS: [-0.07, 0.05, -0.08]}
  initial_posture:
    l_hip_flexion: -0.1071
    l_knee: 0.30
    l_ankle_flexion: -0.1929
    r_hip_flexion: -0.1071
    r_knee: 0.30
    r_ankle_flexion: -0.1929
    l_shoulder_adduction: 0.15
    r_shoulder_adduction: -0.15
    l_elbow: -0.3
    r_elbow: -0.3
  joint_groups:
    legs:
      joints: [l_hip_rotation, l_hip_adduction, l_hip_flexion, l_knee, l_ankle_rotation,
               l_ankle_flexion, l_ankle_inversion, r_hip_rotation, r_hip_adduction,
               r_hip_flexion, r_knee, r_ankle_rotation, r_ankle_flexion, r_ankle_inversion]
      damping: 2.0
      posture_stiffness: 100.0
      actuator: {piston_area: 4.0e-4, moment_arm: 0.035, valve_flow: 1.2e-4,
                 viscous_friction: 0.2}
    torso:
      joints: [torso_rotation, torso_adduction, torso_flexion]
      damping: 10.0
      posture_stiffness: 100.0
      actuator: {piston_area: 3.0e-4, moment_arm: 0.030, valve_flow: 8.0e-5,
                 viscous_friction: 0.2}
    arms:
      joints: [l_shoulder_flexion, l_shoulder_adduction, l_shoulder_rotation, l_elbow,
               r_shoulder_flexion, r_shoulder_adduction, r_shoulder_rotation, r_elbow]
      damping: 1.0
      posture_stiffness: 20.0
      actuator: {piston_area: 2.0e-4, moment_arm: 0.025, valve_flow: 5.0e-5,
                 viscous_friction: 0.1}
    wrists_and_neck:
      joints: [l_wrist_rotation, l_wrist_flexion, l_wrist_adduction,
               r_wrist_rotation, r_wrist_flexion, r_wrist_adduction,
               neck_rotation, neck_adduction, neck_flexion]
      damping: 0.2
      posture_stiffness: 5.0
      actuator: {piston_area: 0.6e-4, moment_arm: 0.020, valve_flow: 1.5e-5,
                 viscous_friction: 0.02}
controller:
  period: 0.001
  balancer: {kp: 50.0, kd: 10.0}
  cop_margin: 0.01
  allocation: feasible
  # Hydraulic torque loops; stall torques come from the supply pressure and
  # each joint group's cylinder (docs/actuators.md).
  torque_servo: {bandwidth_hz: 50.0, delay_ticks: 1, supply_pressure: 21.0e6,
                 sensor_noise: 0.1}
plot:
  axis: y
  base_angle: roll
  torso_joints: [torso_flexion, torso_adduction]
  hip_joints: [l_hip_adduction, r_hip_adduction]
