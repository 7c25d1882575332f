# uneven_ground.yaml with the step under the left foot's front corners only:
# both heel corners hang 2 cm above the ground, the desired load on them
# tips the foot heel-down about the front corners until the heel lands
# (the paper's Fig. 9 (a)), and the foot rests on both levels.
base_scenario: uneven_ground.yaml
ground:
  steps:
    - {center: [0.15, 0.15, 0.01], size: [0.3, 0.2, 0.02]}
