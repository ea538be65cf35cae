name: sweep_vertical
description: >
  Training data for learned operators: a forearm (capsule, ISO/TS 15066 region lower_arm) sweeps vertically
  through the arm's workspace between 6 s and 20 s, along a path drawn at each reset: from above down to the bench
  (train) or from the bench up (held-out). moving_human's splits sweep across (left to right, right to left); these
  directions are disjoint from both, so a recipe may train on both of this scenario's splits and still meet
  moving_human's held-out sweeps unseen.
split: train
# outside the split:train / split:heldout groups (it is not part of the benchmark); with 20 episodes per split and
# seed 0 `none` collides in 12/20 of each and `repulsive` in 9/20 of each
in_splits: false
sweep:
  radius_m: 0.045
  length_m: 0.25
  start_low_m: [-0.7, -0.2, 1.1]        # train path: from above ...
  start_high_m: [-0.1, 0.5, 1.3]
  end_low_m: [-0.7, -0.2, -0.1]         # ... down to the bench
  end_high_m: [-0.1, 0.5, 0.1]
  window_s: [6.0, 20.0]
  heldout:                              # held-out path: from the bench up
    start_low_m: [-0.7, -0.2, -0.1]
    start_high_m: [-0.1, 0.5, 0.1]
    end_low_m: [-0.7, -0.2, 1.1]
    end_high_m: [-0.1, 0.5, 1.3]
    window_s: [6.0, 20.0]
