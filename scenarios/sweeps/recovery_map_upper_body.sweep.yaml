# recovery_map.sweep.yaml with the upper-body strategy off and on, in one sweep
# (systems/upper_body.py): where D.9 would cut the horizontal force, the torso
# turns within the lean budget (0.3 rad, 2 rad/s, braked at 20 rad/s^2 before
# it would overrun) so the CoM still gets it; the trunk-orientation term on the
# torso (soft gains) brings it back (docs/sweeps.md). The map draws one curve
# per value of `upper_body` and tables the change of "true" against "false".
scenario: ../hip_push.yaml
seed: 0
duration: 3.0        # 2.4 s after the push: a push that is not recovered has fallen by then
axes:
  - name: upper_body      # a variant: the strategy and its trunk term off, then on
    values: ["false", "true"]
  - name: direction_deg   # 0 = forward (+x), 90 = left (+y)
    values: [0, 45, 90, 135, 180, 225, 270, 315]
search:
  name: impulse_Ns        # |F| * 0.1 s
  lo: 0.0
  hi: 100.0
  tolerance: 0.5
derived:
  push_s: 0.1
  force_x: impulse_Ns / push_s * cos(radians(direction_deg))
  force_y: impulse_Ns / push_s * sin(radians(direction_deg))
template: |
  controller:
    trunk: {enabled: ${upper_body}, body: torso, kp: 10.0, kd: 5.0}
    upper_body: {enabled: ${upper_body}, max_lean: 0.3, max_rate: 2.0, max_decel: 20.0}
  pushes:
    - body: pelvis
      p_BQ: [0.0, 0.0, 0.0]
      force: [${force_x}, ${force_y}, 0.0]
      start: 0.5
      duration: ${push_s}
