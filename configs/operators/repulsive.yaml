# The potential-field baseline surrogate operator ("repulsive").
# For each moving link within influence_m of an obstacle: a Cartesian push away from the obstacle's
# closest point, speed push_speed_m_s * ((influence_m - distance) / influence_m)^2, mapped to d through
# the task-priority inverse (J_link N)^+ (so the push never fights the image task), summed over links.
# The pull back toward the nominal posture fades in as the pushes fade out; the intent is low-pass filtered.
# Moving obstacles are also extrapolated at their present velocity up to anticipation_s ahead: a link the obstacle
# approaches is pushed away from its nearest predicted position (same profile, anticipation_* gains); a receding or
# static obstacle adds nothing.
influence_m: 0.25            # distance at which a link starts to be pushed [m] (<= the env's query radius)
push_speed_m_s: 0.4          # Cartesian push at contact [m/s]
pinv_damping_m: 0.02         # damping of the link Jacobian's pseudo-inverse [m/rad]
nominal: converged           # "converged": the posture when |e| first drops below nominal_error_px; "start": q at reset
nominal_error_px: 5.0
nominal_gain_1_s: 0.5        # d = gain (q_nominal - q) when nothing is near [1/s]; 0 = no pull-back
self_influence_m: 0.08       # links three or more apart push each other away within this [m]; 0 = off
filter_tau_s: 0.2            # first-order filter on the intent [s]; 0 = off
anticipation_s: 3.0          # look-ahead for moving obstacles [s]; 0 = off (the static field alone)
anticipation_samples: 6      # predicted positions, evenly in (0, anticipation_s]
anticipation_influence_m: 0.3  # distance to a predicted position at which a link starts to be pushed [m]
anticipation_push_speed_m_s: 0.6  # push at predicted contact [m/s]
