"""Sensor faults: latency, dropout streaks, noise and lens distortion, all from a seeded Generator."""

import cv2
import numpy as np
import pytest

from avnsi_gym.config import ConfigError, load_config
from avnsi_gym.sensing.faults import FaultConfig, FaultInjector, distort_points

K = np.array([[1750.0, 0.0, 731.0], [0.0, 1740.0, 529.0], [0.0, 0.0, 1.0]])


def _feed(inj, n, seen=lambda k: True):
    out = []
    for k in range(n):
        x = np.array([float(k), 2.0 * k]) if seen(k) else None
        corners = None if x is None else np.tile(x, (4, 1))
        out.append(inj.apply(x, corners, K))
    return out


def _runs(flags):
    runs, n = [], 0
    for f in flags:
        if f:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    if n:
        runs.append(n)
    return runs


def test_latency_delays_by_exactly_the_configured_frames():
    inj = FaultInjector(FaultConfig(latency_frames=3), np.random.default_rng(0))
    out = _feed(inj, 12)
    assert out[:3] == [None, None, None]
    for k in range(3, 12):
        assert out[k].capture_tick == k - 3
        np.testing.assert_array_equal(out[k].x_px, [k - 3.0, 2.0 * (k - 3)])
    inj.reset()
    assert _feed(inj, 1) == [None]  # the FIFO is emptied by reset


@pytest.mark.parametrize("p, streak", [(0.05, [4, 4]), (0.02, [2, 9])])
def test_dropout_streaks_behave_as_configured(p, streak):
    n = 40000
    inj = FaultInjector(FaultConfig(dropout_prob=p, dropout_streak_frames=streak), np.random.default_rng(7))
    out = _feed(inj, n)
    dropped = np.array([m.dropped for m in out])
    assert all(m.x_px is None for m in out if m.dropped) and all(m.x_px is not None for m in out if not m.dropped)
    runs = _runs(dropped)
    lo, hi = streak
    mean_len = (lo + hi) / 2.0
    expected = p * mean_len / ((1.0 - p) + p * mean_len)  # renewal: good frame w.p. 1-p, else a streak
    assert dropped.mean() == pytest.approx(expected, rel=0.1)
    assert min(runs) >= lo
    if lo == hi:  # back-to-back streaks merge, so a run is a whole number of streaks
        assert all(r % lo == 0 for r in runs) and np.mean(np.array(runs) == lo) > 0.7
    else:
        assert np.mean(np.array(runs) <= hi) > 0.9
    # the same seed gives the same streaks, whether or not the marker was visible
    inj2 = FaultInjector(FaultConfig(dropout_prob=p, dropout_streak_frames=streak), np.random.default_rng(7))
    out2 = _feed(inj2, n, seen=lambda k: k % 3 != 0)
    assert [m.dropped for m in out2] == list(dropped)


def test_no_faults_by_default_and_always_dropped_at_p1():
    out = _feed(FaultInjector(FaultConfig(), np.random.default_rng(0)), 50)
    assert all(not m.dropped and m.x_px is not None for m in out)
    np.testing.assert_array_equal(out[10].x_px, [10.0, 20.0])
    out = _feed(FaultInjector(FaultConfig(dropout_prob=1.0), np.random.default_rng(0)), 50)
    assert all(m.dropped for m in out)


def test_pixel_noise_has_the_configured_spread_and_is_seeded():
    cfg = FaultConfig(pixel_noise_std_px=0.7)
    a = _feed(FaultInjector(cfg, np.random.default_rng(3)), 4000)
    b = _feed(FaultInjector(cfg, np.random.default_rng(3)), 4000)
    err = np.array([m.x_px - [k, 2.0 * k] for k, m in enumerate(a)])
    assert err.std() == pytest.approx(0.7, rel=0.05) and abs(err.mean()) < 0.05
    np.testing.assert_array_equal(a[123].x_px, b[123].x_px)


def test_radial_distortion_moves_points_radially_as_the_model_says():
    k1, k2 = 0.12, -0.03
    pts = np.array([[731.0, 529.0], [1300.0, 529.0], [731.0, 1000.0], [100.0, 80.0], [1400.0, 1050.0]])
    d = distort_points(pts, K, [k1, k2, 0.0])
    np.testing.assert_allclose(d[0], pts[0], atol=1e-9)  # the principal point does not move
    xn = np.linalg.solve(K, np.column_stack((pts, np.ones(len(pts)))).T).T[:, :2]
    xd = np.linalg.solve(K, np.column_stack((d, np.ones(len(d)))).T).T[:, :2]
    r2 = (xn**2).sum(axis=1)
    np.testing.assert_allclose(xd, xn * (1 + k1 * r2 + k2 * r2**2)[:, None], atol=1e-12)  # along the ray
    assert np.all(np.linalg.norm(xd[1:], axis=1) > np.linalg.norm(xn[1:], axis=1))  # k1 > 0 (pincushion): outward
    inward = distort_points(pts, K, [-0.12, 0.0, 0.0])
    assert np.all(np.linalg.norm(inward[1:] - K[:2, 2], axis=1) < np.linalg.norm(pts[1:] - K[:2, 2], axis=1))
    # the same as OpenCV's model (k1, k2, p1, p2, k3)
    radial, tang = [0.12, -0.03, 0.01], [0.002, -0.001]
    obj = np.column_stack((xn, np.ones(len(xn))))
    ref, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), K, np.array([*radial[:2], *tang, radial[2]]))
    np.testing.assert_allclose(distort_points(pts, K, radial, tang), ref.reshape(-1, 2), atol=1e-6)


def test_distortion_is_applied_to_the_measurement():
    cfg = FaultConfig(radial_k=[0.2, 0.0, 0.0])
    x = np.array([1300.0, 900.0])
    m = FaultInjector(cfg, np.random.default_rng(0)).apply(x, np.tile(x, (4, 1)), K)
    np.testing.assert_allclose(m.x_px, distort_points(x, K, cfg.radial_k))
    np.testing.assert_allclose(m.corners_px, np.tile(m.x_px, (4, 1)))


def test_fault_config_is_validated():
    assert load_config(FaultConfig, "faults", {"latency_frames": 2}).latency_frames == 2
    with pytest.raises(ConfigError, match="dropout_streak_frames"):
        load_config(FaultConfig, "faults", {"dropout_streak_frames": [5, 2]})
    with pytest.raises(ConfigError, match="dropout_prob"):
        load_config(FaultConfig, "faults", {"dropout_prob": 1.5})
    with pytest.raises(ConfigError, match="unknown key"):
        load_config(FaultConfig, "faults", {"latency": 2})
