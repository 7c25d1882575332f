# Aldebaran's Romeo (31 joints driven, 40.5 kg) exactly as example-robot-data
# 6.0.0 installs it (pip install 'hyon[robots]'), standing 5 s on both feet
# under the controller's defaults. A sideways push: romeo_push.yaml.
duration: 5.0
robot:
  model: package://example-robot-data/robots/romeo_description/urdf/romeo.urdf
  packages:
    example-robot-data: dist://example-robot-data/cmeel.prefix/share/example-robot-data
  floating_base: base_link      # massless, welded to "body": the model's free root
  # The hands' 24 joints move links without mass or inertia, which Drake
  # cannot simulate; the balance does not use them.
  welds: ["LHand", "RHand", "?Finger*", "?Thumb*"]
  # The soles are collision meshes: the corners are read off
  # meshes/V1/collision/LAnkleRoll.dae (its flat bottom, 5 mm in from its
  # outline), in the frames of the sole bodies the model puts on the ground.
  contacts:
    - name: left_foot
      body: l_sole
      points:
        - {name: front_outer, p_BS: [0.115, 0.06, 0.0]}
        - {name: front_inner, p_BS: [0.115, -0.045, 0.0]}
        - {name: back_outer, p_BS: [-0.07, 0.06, 0.0]}
        - {name: back_inner, p_BS: [-0.07, -0.045, 0.0]}
    - name: right_foot
      body: r_sole
      points:
        - {name: front_outer, p_BS: [0.115, -0.06, 0.0]}
        - {name: front_inner, p_BS: [0.115, 0.045, 0.0]}
        - {name: back_outer, p_BS: [-0.07, -0.06, 0.0]}
        - {name: back_inner, p_BS: [-0.07, 0.045, 0.0]}
  # Knees bent 0.3 rad, the hips and ankles chosen by `hyon robot` (with
  # these points) so the soles stay flat and the CoM is over their centre.
  initial_posture:
    LHipPitch: -0.1585
    LKneePitch: 0.3
    LAnklePitch: -0.1415
    RHipPitch: -0.1585
    RKneePitch: 0.3
    RAnklePitch: -0.1415
  joint_groups:
    legs:
      joints: [LHipYaw, LHipRoll, LHipPitch, LKneePitch, LAnklePitch, LAnkleRoll,
               RHipYaw, RHipRoll, RHipPitch, RKneePitch, RAnklePitch, RAnkleRoll]
      damping: 1.0
      posture_stiffness: 30.0
    torso:
      joints: [TrunkYaw]
      damping: 2.0
      posture_stiffness: 30.0
    arms:
      joints: [LShoulderPitch, LShoulderYaw, LElbowRoll, LElbowYaw, LWristYaw, LWristPitch,
               RShoulderPitch, RShoulderYaw, RElbowRoll, RElbowYaw, RWristYaw, RWristPitch]
      damping: 0.2
      posture_stiffness: 5.0
    arms_light:
      # The wrist rolls turn 0.2 g m^2 hands: the 1 ms tick carries at most
      # 0.197 N m s/rad of damping on them (docs/actuators.md), as `hyon robot` writes.
      joints: [LWristRoll, RWristRoll]
      damping: 0.197
      posture_stiffness: 5.0
    head:
      joints: [NeckYaw, NeckPitch, HeadPitch, HeadRoll]
      damping: 0.1
      posture_stiffness: 2.0
plot:
  axis: y
  base_angle: roll
  torso_joints: [TrunkYaw]
  hip_joints: [LHipRoll, RHipRoll]
