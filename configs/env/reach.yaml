# avnsi_gym/NullSpaceReach-v0 -- the paper's Task 1: fixed image target (720, 540) px.
task: setpoint
target_px: [720.0, 540.0]
controller: default          # configs/controller/default.yaml (Table I Task 1 gains)
control_hz: 30.0             # control frequency [Hz] (paper: 30 Hz)
d_max_rad_s: 0.5             # action 1.0 = this human intent per joint [rad/s]
q_start_rad: [0.0, -1.2, 1.5, -1.9, -1.5707963267948966, 0.0]   # start pose: marker lower right, tool down
# camera_mode="rendered": the wrist flipped so the marker plate on the flange faces the cameras above the bench
rendered_q_start_rad: [0.0, -1.2, 1.5, -1.9, 1.5707963267948966, 0.0]
target_point_m: [-0.45, 0.35, 0.45]   # the camera is aimed at this reachable point
clearance_query_radius_m: 0.3         # obstacle vectors/distances are clipped at this radius [m]
reward:
  w_task: 1.0        # per 100 px of image error
  w_effort: 0.05     # per unit of mean squared action
  w_clearance: 1.0   # per link, fraction of the margin that is violated
  w_collision: 10.0  # per step in contact
  w_collision_event: 0.0  # once per collision event, on the tick a contact begins
