"""Faults of a real camera pipeline that the controller does not model: pixel noise, latency, dropout
streaks and lens distortion. Every random draw comes from an explicit ``numpy.random.Generator``.

Order per captured frame (see :class:`FaultInjector.apply`): the detected points are distorted (the
lens), then noised (the detector), then the frame may be lost (dropout), then it enters a FIFO that
delays it by ``latency_frames`` ticks. Distortion is applied to the detected points (point-wise), not
by warping the rendered image: for the corners that is exact, for the centre it ignores that the
distorted diagonals no longer meet exactly at the distorted centre (second order in the distortion).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from avnsi_gym.config import ConfigError, field


@dataclass(frozen=True)
class FaultConfig:
    """Sensor faults; the defaults inject none."""

    #: standard deviation of i.i.d. Gaussian noise on each measured pixel coordinate [px]
    pixel_noise_std_px: float = field(0.0, lo=0.0, hi=100.0)
    #: a measurement is delivered this many control ticks after its frame was captured [frames]
    latency_frames: int = field(0, lo=0, hi=300)
    #: per frame not already in a dropout streak, the probability that a streak starts [-]
    dropout_prob: float = field(0.0, lo=0.0, hi=1.0)
    #: length of a streak, drawn uniformly from [lo, hi] (inclusive, the starting frame counted) [frames]
    dropout_streak_frames: list[int] = field([1, 1], lo=1, hi=10000, length=2)
    #: Brown-Conrady radial coefficients k1, k2, k3 of the true lens [-]
    radial_k: list[float] = field([0.0, 0.0, 0.0], lo=-10.0, hi=10.0, length=3)
    #: tangential coefficients p1, p2 of the true lens [-]
    tangential_p: list[float] = field([0.0, 0.0], lo=-1.0, hi=1.0, length=2)

    def validate(self) -> None:
        lo, hi = self.dropout_streak_frames
        if lo > hi:
            raise ConfigError(f"key 'dropout_streak_frames' must be a range [lo, hi] with lo <= hi, got {[lo, hi]}")

    @property
    def has_distortion(self) -> bool:
        return any(v != 0.0 for v in (*self.radial_k, *self.tangential_p))


def distort_points(points_px: np.ndarray, K: np.ndarray, radial_k, tangential_p=(0.0, 0.0)) -> np.ndarray:
    """Brown-Conrady distortion of ideal pinhole pixels (N, 2) or (2,) with intrinsics ``K``.

    With ``(x, y)`` the normalised coordinates ``K^-1 [u, v, 1]`` and ``r^2 = x^2 + y^2``:
    ``x_d = x (1 + k1 r^2 + k2 r^4 + k3 r^6) + 2 p1 x y + p2 (r^2 + 2 x^2)``,
    ``y_d = y (1 + k1 r^2 + k2 r^4 + k3 r^6) + p1 (r^2 + 2 y^2) + 2 p2 x y`` (OpenCV's model), back to
    pixels with ``K``. Without tangential terms a point moves along the ray from the principal point.
    """
    K = np.asarray(K, dtype=float)
    p = np.asarray(points_px, dtype=float)
    flat = p.reshape(-1, 2)
    hom = np.column_stack((flat, np.ones(len(flat))))
    xy = np.linalg.solve(K, hom.T).T[:, :2]
    x, y = xy[:, 0], xy[:, 1]
    r2 = x * x + y * y
    k1, k2, k3 = (float(v) for v in radial_k)
    p1, p2 = (float(v) for v in tangential_p)
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    out = np.column_stack((xd, yd, np.ones(len(flat)))) @ K.T
    return out[:, :2].reshape(p.shape)


@dataclass
class Measurement:
    """What a captured frame yields (full-sensor pixels); ``None`` fields when nothing was measured."""

    x_px: np.ndarray | None
    corners_px: np.ndarray | None
    capture_tick: int
    dropped: bool = False


class FaultInjector:
    """Applies a :class:`FaultConfig` frame by frame; all randomness from ``rng``."""

    def __init__(self, config: FaultConfig | None = None, rng: np.random.Generator | None = None):
        self.config = FaultConfig() if config is None else config
        self.rng = np.random.default_rng() if rng is None else rng
        self.reset()

    def reset(self, rng: np.random.Generator | None = None) -> None:
        if rng is not None:
            self.rng = rng
        self._streak_left = 0
        self._tick = 0
        self._fifo: deque[Measurement] = deque()

    def dropped(self) -> bool:
        """Advance the dropout process by one frame; whether this frame is lost."""
        cfg = self.config
        if self._streak_left == 0 and cfg.dropout_prob > 0.0 and self.rng.random() < cfg.dropout_prob:
            lo, hi = cfg.dropout_streak_frames
            self._streak_left = int(self.rng.integers(lo, hi + 1))
        if self._streak_left > 0:
            self._streak_left -= 1
            return True
        return False

    def corrupt(self, points_px: np.ndarray, K: np.ndarray) -> np.ndarray:
        """Distortion of the true lens, then pixel noise."""
        cfg = self.config
        p = np.asarray(points_px, dtype=float)
        if cfg.has_distortion:
            p = distort_points(p, K, cfg.radial_k, cfg.tangential_p)
        if cfg.pixel_noise_std_px > 0.0:
            p = p + self.rng.normal(0.0, cfg.pixel_noise_std_px, size=p.shape)
        return p

    def apply(self, x_px: np.ndarray | None, corners_px: np.ndarray | None, K: np.ndarray) -> Measurement | None:
        """Feed this tick's detection (or ``None``); return the measurement delivered this tick.

        Returns ``None`` while the FIFO still fills (the first ``latency_frames`` ticks after a reset),
        otherwise the :class:`Measurement` captured ``latency_frames`` ticks ago (its ``x_px`` is ``None``
        if that frame had no detection or was dropped). The dropout process and the noise draw advance
        every tick, whether or not the marker was seen, so a seed gives the same fault sequence regardless
        of what was visible.
        """
        drop = self.dropped()
        if x_px is not None:
            pts = np.vstack((np.reshape(x_px, (1, 2)), np.reshape(corners_px, (4, 2))))
            pts = self.corrupt(pts, K)
            x_out, c_out = pts[0], pts[1:]
        else:
            if self.config.pixel_noise_std_px > 0.0:
                self.rng.normal(0.0, 1.0, size=(5, 2))  # keep the stream aligned
            x_out = c_out = None
        if drop:
            x_out = c_out = None
        self._fifo.append(Measurement(x_out, c_out, self._tick, dropped=drop))
        self._tick += 1
        if len(self._fifo) > self.config.latency_frames:
            return self._fifo.popleft()
        return None
