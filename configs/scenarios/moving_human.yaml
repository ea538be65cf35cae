name: moving_human
description: >
  A forearm (capsule, ISO/TS 15066 region lower_arm) sweeps through the workspace along a path
  drawn at each reset, between 6 s and 20 s. The splits are disjoint in direction: train sweeps
  from the robot's left (y > 0.75) to its right (y < -0.75), held-out from right to left.
split: train
# kept for continuity, outside the split:train / split:heldout groups (whose earlier figures it would change);
# calibrated too: `none` collides in 33 of 50 held-out episodes and the oracle avoids 28 of those
# (avnsi-gym bound --scenarios moving_human@heldout --episodes 50)
in_splits: false
sweep:
  radius_m: 0.045
  length_m: 0.25
  start_low_m: [-0.7, 0.75, 0.35]       # train path: left to right
  start_high_m: [-0.1, 0.95, 0.7]
  end_low_m: [-0.7, -0.95, 0.35]
  end_high_m: [-0.1, -0.75, 0.7]
  window_s: [6.0, 20.0]
  heldout:                              # held-out path: right to left
    start_low_m: [-0.7, -0.95, 0.35]
    start_high_m: [-0.1, -0.75, 0.7]
    end_low_m: [-0.7, 0.75, 0.35]
    end_high_m: [-0.1, 0.95, 0.7]
    window_s: [6.0, 20.0]
