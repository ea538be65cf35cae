"""The control law alone (pure numpy): regressors, Lyapunov identity, projector, guards."""

import subprocess
import sys

import numpy as np
import pytest

from avnsi_gym.control import AdaptiveVisionController, ControllerConfig, jacobian_terms, pinv_2x3, saturate
from avnsi_gym.control import regressors as reg
from avnsi_gym.robot.ur5 import fk_dh, position_jacobian_dh
from avnsi_gym.sensing.camera import CameraConfig, sample_initial_estimates
from tests.helpers import Q_START, random_camera

SCALE = 1000.0


def _true_js_bar(cam, x_bar):
    Pb = cam.normalised_P(SCALE)
    return Pb[0:2, 0:3] - np.outer(x_bar, Pb[2, 0:3])


@pytest.mark.parametrize("n_k", [15, 9])
def test_regressor_identities_100_cameras(rng, n_k):
    worst_z = worst_k = 0.0
    for _ in range(100):
        cam = random_camera(rng)
        r = fk_dh(Q_START) + rng.uniform(-0.2, 0.2, 3)
        r_dot = rng.normal(size=3)
        x_bar = (cam.project(r) - cam.center_px) / SCALE
        z = cam.depth(r)
        # image velocity by central differences of the true projection (independent of J_s)
        h = 1e-6
        x_dot_bar = (cam.project(r + h * r_dot) - cam.project(r - h * r_dot)) / (2 * h) / SCALE
        Js = _true_js_bar(cam, x_bar)
        np.testing.assert_allclose(z * x_dot_bar, Js @ r_dot, rtol=1e-6)  # the camera model itself
        lhs_z = reg.Y_z(x_dot_bar, r) @ cam.theta_z(SCALE)
        lhs_k = reg.Y_k(r_dot, x_bar, n_k) @ cam.theta_k(SCALE, n_k)
        ref_z = reg.depth(cam.theta_z(SCALE), r) * x_dot_bar
        ref_k = Js @ r_dot
        worst_z = max(worst_z, np.linalg.norm(lhs_z - ref_z) / np.linalg.norm(ref_z))
        worst_k = max(worst_k, np.linalg.norm(lhs_k - ref_k) / np.linalg.norm(ref_k))
        assert abs(reg.depth(cam.theta_z(SCALE), r) - z) < 1e-12 * z
        np.testing.assert_allclose(reg.image_jacobian(cam.theta_k(SCALE, n_k), x_bar, n_k), Js, atol=1e-12)
    assert worst_z <= 1e-9
    assert worst_k <= 1e-9


def test_fifteen_parameters_map_onto_nine(rng):
    cam = random_camera(rng)
    np.testing.assert_allclose(reg.theta_k_15_to_9(cam.theta_k(SCALE, 15)), cam.theta_k(SCALE, 9), atol=1e-12)


def test_lyapunov_derivative_identity_at_random_states(rng):
    """V_dot = -e^T K_p e in continuous time, with the true plant responding to u_T."""
    cfg = ControllerConfig(K_p=[2.0, 3.0], saturate=False, damping_max_m=0.0)
    for _ in range(50):
        cam = random_camera(rng)
        q = Q_START + rng.uniform(-0.3, 0.3, 6)
        r = fk_dh(q)
        J = position_jacobian_dh(q)
        ctl = AdaptiveVisionController(cfg, 1 / 30, cam.center_px)
        tz, tk = sample_initial_estimates(rng, cam, CameraConfig(), SCALE, cfg.n_k)
        ctl.reset(tz, tk)
        x_d = cam.project(r) + rng.uniform(-300, 300, 2)
        ctl.observe(cam.project(r), r, x_d)
        out = ctl.command(J, np.zeros(6))
        r_dot = J @ out.u
        x_bar = ctl.normalise(cam.project(r))
        x_bar_dot = _true_js_bar(cam, x_bar) @ r_dot / cam.depth(r)
        e = ctl.error_bar
        tz_dot, tk_dot = ctl.adaptation_rates(x_bar, r, x_bar_dot, r_dot, e, ctl.depth_hat_m)
        dz = ctl.theta_z_hat - cam.theta_z(SCALE)
        dk = ctl.theta_k_hat - cam.theta_k(SCALE)
        V_dot = e @ x_bar_dot + dk @ (tk_dot / ctl.L_k) + dz @ (tz_dot / ctl.L_z)
        expected = -e @ (np.asarray(cfg.K_p) * e)
        assert V_dot == pytest.approx(expected, rel=1e-8, abs=1e-14)


def test_nine_parameter_form_gives_identical_trajectory(rng):
    cam = random_camera(rng)
    runs = {}
    for n_k in (15, 9):
        ctl = AdaptiveVisionController(ControllerConfig(n_k=n_k), 1 / 30, cam.center_px)
        local = np.random.default_rng(7)
        tz, tk15 = sample_initial_estimates(local, cam, CameraConfig(), SCALE, 15)
        ctl.reset(tz, tk15 if n_k == 15 else reg.theta_k_15_to_9(tk15))
        q = Q_START.copy()
        xs = []
        x_d = np.array([720.0, 540.0])
        for _ in range(120):
            r = fk_dh(q)
            ctl.observe(cam.project(r), r, x_d)
            q = q + ctl.dt_s * ctl.command(position_jacobian_dh(q), np.zeros(6)).u
            xs.append(cam.project(fk_dh(q)))
        runs[n_k] = np.array(xs)
    np.testing.assert_allclose(runs[9], runs[15], atol=1e-7)


def test_null_space_projector_properties(rng):
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        J = position_jacobian_dh(q)
        jt = jacobian_terms(J, 0.04, 0.04)
        np.testing.assert_allclose(jt.N @ jt.N, jt.N, atol=1e-12)
        np.testing.assert_allclose(J @ jt.N, 0.0, atol=1e-12)
        np.testing.assert_allclose(jt.N, jt.N.T, atol=1e-12)
        assert jt.sigma_min == pytest.approx(np.linalg.svd(J, compute_uv=False)[-1], rel=1e-7, abs=1e-9)
        if jt.damping == 0.0:
            np.testing.assert_allclose(J @ jt.J_pinv, np.eye(3), atol=1e-10)


def test_damped_pseudo_inverse_at_upright_singularity():
    q = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])  # rank 1
    J = position_jacobian_dh(q)
    jt = jacobian_terms(J, 0.04, 0.04)
    assert jt.sigma_min < 1e-9
    assert jt.damping == pytest.approx(0.04)
    assert np.all(np.isfinite(jt.J_pinv)) and np.linalg.norm(jt.J_pinv) < 1.0 / 0.04
    np.testing.assert_allclose(J @ jt.N, 0.0, atol=1e-12)


def test_pinv_2x3_matches_numpy(rng):
    for _ in range(20):
        A = rng.normal(size=(2, 3))
        P, s = pinv_2x3(A, 0.0)
        np.testing.assert_allclose(P, np.linalg.pinv(A), atol=1e-10)
        assert s == pytest.approx(np.linalg.svd(A, compute_uv=False)[-1], rel=1e-8)


def test_saturation_keeps_direction():
    u = np.array([5.0, -1.0, 0.5, 0.0, 2.0, -4.0])
    us, sat, scale = saturate(u, np.pi)
    assert sat and np.max(np.abs(us)) == pytest.approx(np.pi)
    np.testing.assert_allclose(us / np.linalg.norm(us), u / np.linalg.norm(u))
    u2, sat2, _ = saturate(u * 0.1, np.pi)
    assert not sat2 and np.array_equal(u2, u * 0.1)


def _controller_at(cam, rng, **cfg):
    ctl = AdaptiveVisionController(ControllerConfig(**cfg), 1 / 30, cam.center_px)
    tz, tk = sample_initial_estimates(rng, cam, CameraConfig(), SCALE, 15)
    ctl.reset(tz, tk)
    return ctl


@pytest.mark.parametrize("factor", [0.05, -1.0])
def test_depth_projection_keeps_z_hat_above_z_min(rng, factor):
    cam = random_camera(rng)
    r = fk_dh(Q_START)
    ctl = AdaptiveVisionController(ControllerConfig(z_min_m=0.2), 1 / 30, cam.center_px)
    ctl.reset(cam.theta_z(SCALE) * factor, cam.theta_k(SCALE))
    ctl.observe(cam.project(r), r, np.array([720.0, 540.0]))
    assert ctl.depth_hat_m >= 0.2 - 1e-12
    out = ctl.command(position_jacobian_dh(Q_START), np.zeros(6))
    assert np.all(np.isfinite(out.u)) and np.max(np.abs(out.u)) <= np.pi + 1e-12


def test_adaptation_frozen_while_feature_not_measured(rng):
    cam = random_camera(rng)
    ctl = _controller_at(cam, rng)
    q = Q_START.copy()
    x_d = np.array([720.0, 540.0])
    for k in range(40):
        r = fk_dh(q)
        seen = not (10 <= k < 25)
        tz, tk = ctl.theta_z_hat.copy(), ctl.theta_k_hat.copy()
        adapted = ctl.observe(cam.project(r), r, x_d, measured=seen)
        if 10 <= k <= 25:  # blind, and the first tick after (its secant would span the gap)
            assert not adapted
            assert np.array_equal(tz, ctl.theta_z_hat) and np.array_equal(tk, ctl.theta_k_hat)
        q = q + ctl.dt_s * ctl.command(position_jacobian_dh(q), np.zeros(6)).u
    assert ctl.observe(cam.project(fk_dh(q)), fk_dh(q), x_d)  # adapts again once seen twice


def test_windup_guard_freezes_under_persistent_saturation(rng):
    """An unreachable target keeps the command saturated: adaptation stops after windup_saturation_s."""
    cam = random_camera(rng)
    ctl = _controller_at(cam, rng, windup_saturation_s=0.5, max_joint_speed_rad_s=0.05)
    q = Q_START.copy()
    x_d = np.array([-5000.0, -5000.0])  # far outside the image
    reasons = []
    for _ in range(60):
        r = fk_dh(q)
        ctl.observe(cam.project(r), r, x_d)
        reasons.append(ctl.frozen_reason)
        q = q + ctl.dt_s * ctl.command(position_jacobian_dh(q), np.zeros(6)).u
    assert "persistent saturation" in reasons
    frozen_at = reasons.index("persistent saturation")
    assert 14 <= frozen_at <= 17  # 0.5 s at 30 Hz, plus the first tick
    tz = ctl.theta_z_hat.copy()
    r = fk_dh(q)
    ctl.observe(cam.project(r), r, x_d)
    assert np.array_equal(tz, ctl.theta_z_hat)


def test_bad_controller_input():
    with pytest.raises(ValueError, match="n_k"):
        AdaptiveVisionController(ControllerConfig(n_k=10), 1 / 30, np.zeros(2))
    with pytest.raises(ValueError, match="dt_s"):
        AdaptiveVisionController(ControllerConfig(), 0.0, np.zeros(2))
    ctl = AdaptiveVisionController(ControllerConfig(), 1 / 30, np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        ctl.reset(np.full(4, np.nan), np.ones(15))


def test_control_and_camera_do_not_import_pybullet():
    code = (
        "import sys, avnsi_gym.control, avnsi_gym.sensing.camera, avnsi_gym.envs.tasks; "
        "assert 'pybullet' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_closed_form_3x3_pieces_match_numpy(rng):
    from avnsi_gym.control.linalg import inv_sym3, min_eigenvalue_sym3

    for _ in range(200):
        A = rng.normal(size=(3, 6)) * rng.uniform(0.01, 2.0)
        M = A @ A.T
        assert min_eigenvalue_sym3(M) == pytest.approx(np.linalg.eigvalsh(M)[0], rel=1e-7, abs=1e-12)
        np.testing.assert_allclose(inv_sym3(M) @ M, np.eye(3), atol=1e-8)
    assert min_eigenvalue_sym3(np.diag([2.0, 2.0, 2.0])) == pytest.approx(2.0)


def test_jacobian_terms_fast_path_equals_eigen_path(rng):
    """The closed form (away from singularities) and the eigen-decomposition give the same terms."""
    from avnsi_gym.control import linalg

    for _ in range(50):
        J = position_jacobian_dh(rng.uniform(-np.pi, np.pi, 6))
        fast = jacobian_terms(J, 0.04, 0.04)
        if fast.damping > 0:
            continue
        # force the general path: a 3x3 check on a padded copy would change J, so call eigh directly
        w, U = np.linalg.eigh(J @ J.T)
        np.testing.assert_allclose(fast.J_pinv, J.T @ (U / w) @ U.T, atol=1e-9)
        np.testing.assert_allclose(fast.N, np.eye(6) - J.T @ (U / w) @ U.T @ J, atol=1e-9)
        assert fast.sigma_min == pytest.approx(np.sqrt(w[0]), rel=1e-7)
        assert linalg.damping_factor(fast.sigma_min, 0.04, 0.04) == 0.0


@pytest.mark.parametrize("n_k", [15, 9])
def test_blockwise_regressor_product_equals_Y_k_transpose(rng, n_k):
    """The adaptation law's Y_k^T e, formed block by block, equals the regressor matrix's product."""
    for _ in range(50):
        r_dot, x, e = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2)
        np.testing.assert_allclose(reg.Y_k_T_e(r_dot, x, e, n_k), reg.Y_k(r_dot, x, n_k).T @ e, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="n_k"):
        reg.Y_k_T_e(r_dot, x, e, 12)


def test_pinv_2x3_apply_equals_pinv_times_vector(rng):
    from avnsi_gym.control.linalg import pinv_2x3_apply

    for thr in (0.0, 0.02, 5.0):  # 5.0 damps every draw
        for _ in range(50):
            A, w = rng.normal(size=(2, 3)) * rng.uniform(0.01, 2.0), tuple(rng.normal(size=2))
            P, s = pinv_2x3(A, thr)
            v, s2 = pinv_2x3_apply(A, w, thr)
            np.testing.assert_allclose(v, P @ np.array(w), rtol=1e-10, atol=1e-12)
            assert s2 == pytest.approx(s, rel=1e-12, abs=1e-15)
    v, s = pinv_2x3_apply(np.zeros((2, 3)), (1.0, 1.0), 0.0)  # rank 0, undamped: no motion rather than inf
    assert np.all(v == 0.0) and s == 0.0


def test_jacobian_terms_without_projector_gives_the_same_null_space_motion(rng):
    """``with_projector=False`` skips N only where ``d - J^+ J d`` is exactly ``N d``."""
    for _ in range(50):
        J = position_jacobian_dh(rng.uniform(-np.pi, np.pi, 6))
        d = rng.normal(size=6)
        full = jacobian_terms(J, 0.04, 0.04)
        lean = jacobian_terms(J, 0.04, 0.04, with_projector=False)
        np.testing.assert_array_equal(lean.J_pinv, full.J_pinv)
        if lean.N is None:
            assert full.damping == 0.0
            np.testing.assert_allclose(d - lean.J_pinv @ (J @ d), full.N @ d, atol=1e-12)
        else:  # damped: the exact projector is still returned
            np.testing.assert_array_equal(lean.N, full.N)


def _track_circle(cam, ctl, seconds=60.0, radius_px=100.0, period_s=30.0):
    """Pure-numpy closed loop q_{k+1} = q_k + dt u_k on a circle through the start's image point; returns the
    image error [px] per tick."""
    from avnsi_gym.envs.tasks import CircleTask

    q = Q_START.copy()
    x0 = cam.project(fk_dh(q))
    task = CircleTask((x0[0] - radius_px, x0[1]), radius_px, period_s, 0.0)
    errors = []
    for k in range(int(seconds / ctl.dt_s)):
        t = k * ctl.dt_s
        r = fk_dh(q)
        x_d = task.target(t)
        ctl.observe(cam.project(r), r, x_d)
        errors.append(float(np.linalg.norm(cam.project(r) - x_d)))
        out = ctl.command(position_jacobian_dh(q), np.zeros(6), task.target_velocity(t, ctl.dt_s))
        q = q + ctl.dt_s * out.u
    return np.array(errors)


def test_feedforward_removes_the_tracking_lag_with_exact_estimates(rng):
    """Exact estimates, no adaptation: the proportional law lags by |x_d_dot| / K_p (2 pi 100 px / 30 s / 5 =
    4.19 px); with the feed-forward the lag is gone up to the projection's curvature over one tick."""
    cam = random_camera(rng)
    lag = {}
    for ff in (False, True):
        ctl = AdaptiveVisionController(
            ControllerConfig(K_p=[5.0, 5.0], adaptation=False, feedforward=ff), 1 / 30, cam.center_px
        )
        ctl.reset(cam.theta_z(SCALE), cam.theta_k(SCALE))
        lag[ff] = np.sqrt(np.mean(_track_circle(cam, ctl)[900:] ** 2))  # after the first lap
    assert lag[False] == pytest.approx(2 * np.pi * 100 / 30 / 5, rel=0.05)
    assert lag[True] < 0.02 * lag[False]


def test_feedforward_with_adaptation_tracks_better_and_keeps_the_estimates_bounded(rng):
    cam = random_camera(rng)
    rms = {}
    for ff in (False, True):
        ctl = _controller_at(cam, np.random.default_rng(3), K_p=[5.0, 5.0], feedforward=ff)
        err = _track_circle(cam, ctl)
        rms[ff] = np.sqrt(np.mean(err[900:] ** 2))
        assert np.all(np.isfinite(ctl.theta_k_hat)) and ctl.depth_hat_m > 0
    assert rms[True] < 0.5 * rms[False]


def test_feedforward_is_ignored_when_off_and_for_a_fixed_target(rng):
    cam = random_camera(rng)
    r = fk_dh(Q_START)
    outs = []
    for ff, v in ((False, np.array([30.0, -20.0])), (True, None), (True, np.zeros(2)), (False, None)):
        ctl = _controller_at(cam, np.random.default_rng(4), feedforward=ff)
        ctl.observe(cam.project(r), r, np.array([720.0, 540.0]))
        outs.append(ctl.command(position_jacobian_dh(Q_START), np.zeros(6), v).u)
    for u in outs[1:]:
        np.testing.assert_array_equal(u, outs[0])
