# The planning surrogate operator ("planner"): a null-space path around moving obstacles, on top of `repulsive`.
# When an obstacle starts moving (or changes velocity) while the image target is fixed, it extrapolates the obstacle at
# its present velocity over horizon_s and plans a path on the self-motion manifold {q : fk(q) = r} that keeps the arm
# the largest margin from it (margins_m, tried in order), at joint speeds up to speed_fraction x the env's intent limit
# (avnsi_gym/operators/planning.py); the intent tracks that path. Otherwise (no moving obstacle, a moving target, no feasible
# path, the plan run out) the intent is the `fallback` potential field's.
fallback: repulsive         # configs/operators/<fallback>.yaml: the potential field used when there is no plan
horizon_s: 15.0             # planning horizon [s]
horizon_travel_m: 3.0       # ... shorter when the fastest moving obstacle would travel this far sooner [m]
sample_s: 0.25              # obstacle sample spacing within a step [s]
step_s: 0.5                 # planning step [s]: waypoints this far apart
n_directions: 1500          # flange-axis samples of the self-motion manifold (x up to 8 IK branches)
speed_fraction: 1.0         # planned joint speed limit: this x d_max_rad_s / c_d [-]
margins_m: [0.12, 0.09, 0.06, 0.04, 0.02, 0.0]   # clearance margins tried, largest first [m] (arm capsule model)
track_gain_1_s: 2.0         # intent = c_d (q_dot_ref + gain (q_ref - q)) [1/s]
goal_weight: 2.0            # the path ends near the field's nominal posture: weight of that L1 distance [-]
self_margin_m: 0.01         # manifold samples with links three apart closer than this are dropped [m]
replan_velocity_change_m_s: 0.05  # a new plan when a moving obstacle's velocity changed by more than this [m/s]
replan_min_interval_s: 0.5  # ... and at least this long after the last plan (a hand's velocity changes every tick) [s]
replan_deviation_rad: null  # ... or when a joint (1-5) is this far off the plan (e.g. a learner drove it, in DAgger) [rad]; null: never
