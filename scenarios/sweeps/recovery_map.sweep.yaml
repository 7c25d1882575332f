# The push-recovery map: the pelvis is pushed for 0.1 s in 8 directions, and
# for each direction the impulse is bisected for the largest one the robot
# recovers from (does not fall within the run). `hyon recovery-map` plots the
# result against the capture-point bound m omega d (docs/sweeps.md).
scenario: ../hip_push.yaml
seed: 0
duration: 3.0        # 2.4 s after the push: a push that is not recovered has fallen by then
axes:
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
  pushes:
    - body: pelvis
      p_BQ: [0.0, 0.0, 0.0]
      force: [${force_x}, ${force_y}, 0.0]
      start: 0.5
      duration: ${push_s}
