# Appendix C, uneven ground: the left foot stands on a 2 cm step with a
# notch cut out under its back inner corner. Three of its preset corners
# rest on the step; the fourth hangs 2 cm above the ground. The controller
# knows nothing of this and still distributes the load over all eight
# corners (docs/results.md).
base_scenario: stand.yaml
duration: 6.0
robot:
  initial_posture:
    # The left leg bent so its sole is 2 cm higher, level, at the same x.
    l_hip_flexion: -0.23506
    l_knee: 0.55483
    l_ankle_flexion: -0.31977
ground:
  steps:
    # Under the left foot's front corners (world x 0.117, y 0.05 and 0.15).
    - {center: [0.15, 0.15, 0.01], size: [0.3, 0.3, 0.02]}
    # Under its back outer corner (x -0.103, y 0.15) but not the inner (y 0.05).
    - {center: [-0.1, 0.2, 0.01], size: [0.2, 0.2, 0.02]}
