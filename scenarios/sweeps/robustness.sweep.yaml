# Each fault of the scenario options, one at a time, on 10 s of quiet
# standing and on the hip push of hip_push.yaml: every run should keep its
# balance.
scenario: ../hip_push.yaml
seed: 0
duration: 10.0
axes:
  - name: pushes
    key: pushes
    values: ["[]", "[{body: pelvis, force: [0, 60, 0], start: 1.0, duration: 0.5}]"]
  - name: fault
    values: ["{controller: {model_error: {mass_scale: 1.2}}}",
             "{controller: {model_error: {mass_scale: 0.8}}}",
             "{controller: {torque_servo: {delay_ticks: 3}}}",
             "{controller: {state_noise: {position: 1.0e-3, velocity: 1.0e-2}}}",
             "{ground: {friction: 0.5}}",
             "{controller: {torque_servo: {bandwidth_hz: 25.0}}}"]
template: |
  ${fault}
