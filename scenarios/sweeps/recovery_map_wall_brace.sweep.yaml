# The push-recovery map of wall_brace.yaml (the left hand braced on a wall at
# the robot's left) with the hand's contact on and off, in one sweep: off is
# the same scene and posture, the hand resting on the wall, with its contact
# left out of the controller's active contacts from the start (a support
# phase of the feet alone), so the allocator gives it no force. The pelvis is
# pushed for 0.1 s at 0.5 s in 8 directions (90 deg: toward the wall) and the
# impulse bisected to 1 N s; the map draws a curve per value of `contacts`
# and tables the change of the hand on against the feet alone
# (docs/contacts.md, "Bracing on a wall").
scenario: ../wall_brace.yaml
seed: 0
duration: 3.0        # 2.4 s after the push: a push that is not recovered has fallen by then
axes:
  - name: contacts        # a variant: the active contacts, the hand's off, then on
    values: ["[left_foot, right_foot]", "[left_foot, right_foot, left_hand]"]
  - name: direction_deg   # 0 = forward (+x), 90 = left (+y), toward the wall
    values: [0, 45, 90, 135, 180, 225, 270, 315]
search:
  name: impulse_Ns        # |F| * 0.1 s
  lo: 0.0
  hi: 250.0
  tolerance: 1.0
derived:
  push_s: 0.1
  force_x: impulse_Ns / push_s * cos(radians(direction_deg))
  force_y: impulse_Ns / push_s * sin(radians(direction_deg))
template: |
  controller:
    support_schedule: [{start: 0.0, active_contacts: ${contacts}}]
  pushes:
    - body: pelvis
      p_BQ: [0.0, 0.0, 0.0]
      force: [${force_x}, ${force_y}, 0.0]
      start: 0.5
      duration: ${push_s}
