# The paper's 40 s session (Fig. 6) with the paper's own settings, as its
# section 3 ran it: K_PC = 50 and K_DC = 3 per unit mass, no posture springs,
# joint damping on the torso only (10 N m s/rad), the task level at 500 Hz.
# The plant still steps at 1 ms. Run it with
#   --scenario-text '{controller: {allocation: pseudo_inverse}}'
# for the paper's allocation as well (docs/results.md).
base_scenario: paper_session.yaml
controller:
  period: 0.002
  balancer: {kp: 50.0, kd: 3.0}
robot:
  joint_groups:
    legs: {damping: 0.0, posture_stiffness: 0.0}
    torso: {damping: 10.0, posture_stiffness: 0.0}
    arms: {damping: 0.0, posture_stiffness: 0.0}
    wrists_and_neck: {damping: 0.0, posture_stiffness: 0.0}
