"""camera_mode="rendered": the env measures the feature by rendering and detecting the ArUco plate."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import avnsi_gym  # noqa: F401  (registers the IDs)


def test_check_env_with_rendered_camera(make_env):
    env = make_env(camera_mode="rendered")
    gym_check_env(env.unwrapped, skip_render_check=True)


def test_task1_converges_in_rendered_mode_with_1px_noise(make_env):
    env = make_env(camera_mode="rendered", sensor={"faults": {"pixel_noise_std_px": 1.0}})
    obs, info = env.reset(seed=0)
    true_err, det_err = [], []
    for _ in range(120):  # 4 s
        obs, _, _, _, info = env.step(np.zeros(6))
        assert info["feature_visible"]
        true_err.append(np.linalg.norm(info["x_true_px"] - info["x_d_px"]))
        det_err.append(np.linalg.norm(info["x_px"] - info["x_true_px"]))
    assert max(true_err[-30:]) < 5.0  # the true feature, not only the measurement, is on target
    assert 0.3 < np.median(det_err) < 3.0  # the noise is there, at about its configured size


def test_occluded_marker_is_not_visible_estimates_hold_then_converge_again(make_env):
    """A box between camera and marker for 30 ticks: no wrong detection, adaptation frozen, recovery after."""
    env = make_env(camera_mode="rendered")
    obs, info = env.reset(seed=0)
    for _ in range(20):  # still far from the target: the estimates are adapting
        obs, _, _, _, info = env.step(np.zeros(6))
    base = env.unwrapped
    r = base.feature_position_m()
    cam_pos = base.true_camera.position_m
    blocker = base.world.add_box_obstacle(r + 0.4 * (cam_pos - r), (0.15, 0.15, 0.15))
    tz, tk = base.controller.theta_z_hat.copy(), base.controller.theta_k_hat.copy()
    for _ in range(30):
        obs, _, _, _, info = env.step(np.zeros(6))
        assert not info["feature_visible"]
        assert info["adaptation_frozen"] == "feature not measured"
        assert np.all(np.isfinite(info["x_px"]))
    np.testing.assert_array_equal(base.controller.theta_z_hat, tz)
    np.testing.assert_array_equal(base.controller.theta_k_hat, tk)
    summary = base.episode_safety()  # hidden, not gone: "not detected" is not "left the image"
    assert summary["marker_left_image"] is False and summary["feature_lost_s"] == pytest.approx(1.0)
    base.world.client.removeBody(blocker)
    base.world.obstacle_ids.remove(blocker)
    for _ in range(150):
        obs, _, _, _, info = env.step(np.zeros(6))
    assert info["feature_visible"]
    assert np.linalg.norm(info["x_true_px"] - info["x_d_px"]) < 5.0


def test_a_lost_marker_is_searched_where_it_was_with_backed_off_full_frames(make_env):
    """While blocked: the window stays where the marker was last seen every tick, full frames come at
    0, 15, 45, 105 ... lost ticks (doubling, capped), and the marker is found again in that window."""
    env = make_env(camera_mode="rendered")
    env.reset(seed=0)
    for _ in range(90):  # converged
        _, _, _, _, info = env.step(np.zeros(6))
    base = env.unwrapped
    last = np.array(base.sensor_info["printed_centre_px"])
    r = base.feature_position_m()
    blocker = base.world.add_box_obstacle(r + 0.4 * (base.true_camera.position_m - r), (0.15, 0.15, 0.15))
    full = []
    for k in range(120):
        _, _, _, _, info = env.step(np.zeros(6))
        si = base.sensor_info
        assert not info["feature_visible"] and not si["detected"]
        windows = [w for w in si["rois"] if w[2] < base.true_camera.width_px]
        assert len(windows) == 1  # the window around the last detection, every lost tick
        x0, y0, w, h = windows[0]
        assert x0 <= last[0] <= x0 + w and y0 <= last[1] <= y0 + h
        if si["full_frame"]:
            full.append(k)
    assert full == [0, 15, 45, 105]
    base.world.client.removeBody(blocker)
    base.world.obstacle_ids.remove(blocker)
    env.step(np.zeros(6))
    assert base.sensor_info["detected"] and not base.sensor_info["full_frame"]  # found in the window


def test_rgb_array_views(make_env):
    env = make_env(camera_mode="rendered", render_mode="rgb_array", render_view="both")
    env.reset(seed=1)
    env.step(np.zeros(6))
    img = env.render()
    assert img.dtype == np.uint8 and img.shape[0] == 360 and img.shape[1] > 480


def _paper_task1_errors(make_env, ticks, sensor=None):
    from avnsi_gym.operators import make_operator

    env = make_env(camera_mode="rendered", sensor=sensor)
    obs, info = env.reset(seed=0)
    op = make_operator("paper", env)
    errs = []
    for _ in range(ticks):
        obs, _, _, _, info = env.step(op.act(obs, info))
        if info["feature_visible"]:
            errs.append((np.linalg.norm(info["x_px"] - info["x_true_px"]), info["marker_facing_cos"]))
    return np.array(errs)


def test_paper_input_grazing_views_keep_the_face_offset_correction_right(make_env):
    """Regression: the paper's null-space input turns the plate to grazing views (facing cosine
    ~0.1-0.2 near t = 7.5 s). There IPPE's best pose was often the mirror image, and the correction from
    the printed centre to r (2 mm behind it) went the wrong way: 3.8 px errors. The plate's orientation from
    the kinematics now picks the pose; undecidable frames would be dropped, not measured wrong."""
    errs = _paper_task1_errors(make_env, 240)
    grazing = errs[errs[:, 1] < 0.2]
    assert len(grazing) >= 10  # the episode reaches the views that failed
    assert np.max(errs[:, 0]) <= 1.5 and np.median(errs[:, 0]) <= 0.5
    # the image-only choice of the pose (the previous behaviour) on the same ticks: the cause
    old = _paper_task1_errors(make_env, 240, sensor={"pose_from_kinematics": False, "pose_ratio_min": 1.0})
    assert np.max(old[:, 0]) > 3.0
