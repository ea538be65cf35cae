# avnsi_gym/NullSpaceTrack-v0 -- the paper's Task 2: the circle of Table I,
# x = 720 + 100 cos(pi/15 (t - t0)), y = 540 + 100 sin(pi/15 (t - t0)) px, K_p = 5, c_d = 0.5.
task: circle
target_px: [720.0, 540.0]     # circle centre [px]
circle_radius_px: 100.0
circle_period_s: 30.0         # 2 pi / (pi / 15)
circle_t0_s: 3.0              # the target rests at the circle's start until t0 (first convergence)
controller: task2
control_hz: 30.0
d_max_rad_s: 0.5
q_start_rad: [0.0, -1.2, 1.5, -1.9, -1.5707963267948966, 0.0]   # start pose: marker lower right, tool down
# camera_mode="rendered": the wrist flipped so the marker plate on the flange faces the cameras above the bench
rendered_q_start_rad: [0.0, -1.2, 1.5, -1.9, 1.5707963267948966, 0.0]
target_point_m: [-0.45, 0.35, 0.45]
clearance_query_radius_m: 0.3
reward:
  w_task: 1.0
  w_effort: 0.05
  w_clearance: 1.0
  w_collision: 10.0
  w_collision_event: 0.0  # once per collision event, on the tick a contact begins
