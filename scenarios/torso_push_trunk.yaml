# torso_push.yaml's push with the trunk-orientation term on the torso
# (systems/trunk_orientation.py) in place of the torso joints' posture
# springs: the moment that turns the torso back reaches the base through the
# contact wrench (the CoP moves, the yaw row of the allocation) and the
# torso through its lumbar joints.
base_scenario: torso_push.yaml
robot:
  joint_groups:
    torso:
      posture_stiffness: 0.0
controller:
  trunk: {enabled: true, body: torso, kp: 100.0, kd: 20.0}
