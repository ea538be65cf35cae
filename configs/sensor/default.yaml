# The rendered camera (camera_mode="rendered"): an ArUco 4x4 marker on a plate at the flange, rendered by
# PyBullet's TinyRenderer from the true camera (view and projection exactly from K, R, t) and detected with
# cv2.aruco.ArucoDetector. Only a window around the predicted marker position is rendered.
roi_min_px: 96             # smallest rendered window side [px]
roi_max_px: 480            # largest rendered window side [px]
roi_scale: 1.15            # window side = roi_scale x plate size in the image + 2 roi_margin_px
roi_margin_px: 8.0         # (TinyRenderer costs ~1.2 us per window pixel: the window is most of a tick)
full_frame_reacquire: true # render a full 1440x1080 frame when the window loses the marker
reacquire_period_frames: 15  # ... at most every this many frames (0.5 s) while lost; the ticks between render
                             # the window where the marker was last seen
reacquire_backoff_max: 8    # each full frame that finds nothing doubles the wait, up to this factor (4 s)
corner_refinement: contour # none | subpix | contour | apriltag (contour: ~0.05 px centre error)
min_distance_to_border_px: 3
min_side_ratio: 0.4        # reject near edge-on views (shortest / longest side of the detected quadrilateral)
marker_id: 0
correct_face_offset: true  # report the flange point r, not the printed face 2 mm in front of it
# the correction needs the plate's pose; at grazing views IPPE's two poses (true and mirrored) reproject
# almost equally well and the mirrored one moves the point ~2x the correction the wrong way (~4 px)
pose_from_kinematics: true # choose the pose implying the episode's fixed camera rotation, with the flange
                           # orientation from the robot's kinematics (seeded by two views >= pose_min_turn_deg apart)
pose_ratio_min: 5.0        # until then the image decides only if the other pose reprojects this many times worse
pose_tolerance_deg: 10.0   # consistency tolerance on the held rotation [deg]
pose_min_turn_deg: 2.0     # [deg]
max_ambiguous_shift_px: 0.5  # undecided and the two corrections differ by more: not measured (feature not visible)
near_m: 0.05
far_m: 10.0
faults:                    # what the controller does not model; all drawn from the env's np_random
  pixel_noise_std_px: 0.0  # Gaussian noise on the measured centre and corners [px]
  latency_frames: 0        # the measurement delivered is this many control ticks old
  dropout_prob: 0.0        # probability per tick that a dropout streak starts
  dropout_streak_frames: [1, 1]   # streak length range [ticks]
  radial_k: [0.0, 0.0, 0.0]       # Brown-Conrady radial distortion k1..k3 (normalised image coordinates)
  tangential_p: [0.0, 0.0]
