name: clutter_circle
description: >
  The paper's Task 2 (the image target runs a circle, NullSpaceTrack-v0) with four or five boxes and
  cylinders drawn at each reset above the bench, where the forearm and the wrist sweep while the arm
  tracks the circle (the static clutter of a cell that the task's own motion runs into). The splits'
  regions are disjoint: train nearer the base (x > -0.24 m), held-out further out (x < -0.25 m).
split: train
tasks: [circle]
clutter:
  train: {count: [4, 5], region_low_m: [-0.24, 0.00, 0.62], region_high_m: [0.06, 0.30, 0.75], size_m: [0.04, 0.07]}
  heldout: {count: [4, 5], region_low_m: [-0.55, 0.15, 0.62], region_high_m: [-0.25, 0.45, 0.80], size_m: [0.04, 0.07]}
  min_start_clearance_m: 0.15
