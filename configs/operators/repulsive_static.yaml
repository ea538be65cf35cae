# "repulsive" without the look-ahead for moving obstacles (anticipation_s: 0): the static potential field
# alone, as the operator was before the anticipation existed. The shipped residual PPO agent was trained on
# top of this base (agents/residual_ppo/agent.json: residual_base_config), so it loads it to act as trained.
# See repulsive.yaml for what each key means.
influence_m: 0.25            # distance at which a link starts to be pushed [m] (<= the env's query radius)
push_speed_m_s: 0.4          # Cartesian push at contact [m/s]
pinv_damping_m: 0.02         # damping of the link Jacobian's pseudo-inverse [m/rad]
nominal: converged           # "converged": the posture when |e| first drops below nominal_error_px; "start": q at reset
nominal_error_px: 5.0
nominal_gain_1_s: 0.5        # d = gain (q_nominal - q) when nothing is near [1/s]; 0 = no pull-back
self_influence_m: 0.08       # links three or more apart push each other away within this [m]; 0 = off
filter_tau_s: 0.2            # first-order filter on the intent [s]; 0 = off
anticipation_s: 0.0          # no look-ahead
