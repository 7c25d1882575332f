# The shipped humanoid leans past its feet onto lean_on_table.yaml's table:
# its CoM 5 cm in front of the toes (the feet's front points), the right hand
# on the table top carrying 20 % of the weight. The feet alone could not hold
# it there; the CoP clamp holds the desired CoP in the static support region
# of the feet and the hand (docs/contacts.md, "The support region in the CoP
# clamp"), which with the hand's share reaches about 10 cm past the toes.
#
# The table is lean_on_table.yaml's, top at 0.8256 m: the shipped arm does not
# reach a 0.82 m top 0.65 m in front of the feet with the torso upright (see
# that file). Here the robot leans instead: the legs tilt forward (ankles
# flexed 0.48 rad, knees 0.40, hips 0.087, the feet level), which moves the
# feet 0.17 m back under the pelvis; the arm is lean_on_table.yaml's with the
# shoulder flexed 1.08 rad and the wrist 0.98 rad so that the hand's points
# lie level on the same top, 0.51 m in front of the toes. In that posture the
# CoM is 5.0 cm in front of the toes, and the balancer's target is there too:
# the feet's centre moved 0.16 m forward (controller.balancer.target_offset;
# the toes are 0.11 m in front of the feet's centre).
base_scenario: lean_on_table.yaml
duration: 10.0
robot:
  initial_posture:
    l_hip_flexion: 0.0867
    l_knee: 0.3953
    l_ankle_flexion: -0.4819
    r_hip_flexion: 0.0867
    r_knee: 0.3953
    r_ankle_flexion: -0.4819
    r_shoulder_flexion: -1.0812
    r_shoulder_adduction: 0.0
    r_elbow: 0.0
    r_wrist_flexion: 0.9812
controller:
  balancer: {kp: 50.0, kd: 10.0, target_offset: [0.16, 0.0]}
plot:
  axis: x
  base_angle: pitch
  hip_joints: [l_ankle_flexion, r_ankle_flexion]
