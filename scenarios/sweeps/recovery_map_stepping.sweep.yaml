# recovery_map.sweep.yaml with the capture-point step off and on, in one sweep
# (controller.stepping, its defaults): the same pushes in the same 8
# directions, bisected the same way; the map draws one curve per value of
# `stepping` and tables the change of "true" against "false" (docs/sweeps.md).
scenario: ../hip_push.yaml
seed: 0
duration: 3.0        # 2.4 s after the push: a push that is not recovered has fallen by then
axes:
  - name: stepping        # a variant: the step off, then on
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
    stepping: {enabled: ${stepping}}
  pushes:
    - body: pelvis
      p_BQ: [0.0, 0.0, 0.0]
      force: [${force_x}, ${force_y}, 0.0]
      start: 0.5
      duration: ${push_s}
