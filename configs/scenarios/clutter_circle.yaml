name: clutter_circle
description: >
  The paper's Task 2 (the image target runs a circle, NullSpaceTrack-v0) with four or five boxes and
  cylinders drawn at each reset just above the elbow and the forearm, where they sweep while the arm
  tracks the circle: static clutter that the task's own motion runs into and that reshaping the arm
  (the elbow lowered, the forearm turned) can clear. The splits' regions are disjoint: held-out over the
  elbow (x > -0.22 m), train farther out over the forearm (x < -0.23 m), both to the robot's left
  (y > 0.13 m), where the circle carries the arm; straight above the start posture (|y| < 0.12 m) no layout
  keeps the 0.15 m start clearance, and to the right (y < -0.13 m) `none` collides in 1 of 30.
split: train
tasks: [circle]
clutter:
  train: {count: [4, 5], region_low_m: [-0.40, 0.13, 0.55], region_high_m: [-0.23, 0.35, 0.70], size_m: [0.04, 0.07]}
  heldout: {count: [4, 5], region_low_m: [-0.22, 0.13, 0.55], region_high_m: [0.08, 0.35, 0.70], size_m: [0.04, 0.07]}
  min_start_clearance_m: 0.15
