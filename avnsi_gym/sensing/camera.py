"""The true pinhole camera of the simulation and the sampling of uncalibrated set-ups.

Convention (OpenCV): camera frame x right, y down, z forward (the viewing direction), so the
depth ``z`` of a visible point is positive. ``X_c = R X_w + t``, ``[x; 1] ~ K X_c`` with
``K = [[fx, s, u0], [0, fy, v0], [0, 0, 1]]`` (K[2, 2] = 1), ``P = K [R | t]``. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from avnsi_gym.config import ConfigError, field
from avnsi_gym.control import regressors as reg


class PinholeCamera:
    """True pinhole camera: intrinsics ``K`` [px], rotation ``R`` (world to camera), ``t`` [m]."""

    def __init__(self, K: np.ndarray, R: np.ndarray, t: np.ndarray, width_px: int = 1440, height_px: int = 1080):
        K = np.array(K, dtype=float)
        R = np.array(R, dtype=float)
        t = np.array(t, dtype=float).reshape(3)
        if K.shape != (3, 3) or abs(K[2, 2] - 1.0) > 1e-12 or np.any(K[2, :2] != 0) or K[1, 0] != 0:
            raise ValueError(f"K must be upper-triangular 3x3 with K[2,2] = 1, got {K.tolist()}")
        if R.shape != (3, 3) or not np.allclose(R @ R.T, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ValueError("R must be a 3x3 rotation matrix")
        if width_px <= 0 or height_px <= 0:
            raise ValueError("image size must be positive")
        self.K, self.R, self.t = K, R, t
        self.width_px, self.height_px = int(width_px), int(height_px)

    @property
    def P(self) -> np.ndarray:
        """3x4 projection matrix ``K [R | t]``."""
        return self.K @ np.hstack((self.R, self.t[:, None]))

    @property
    def center_px(self) -> np.ndarray:
        """Image centre c used by the normalisation (not the principal point, which is unknown)."""
        return np.array([self.width_px / 2.0, self.height_px / 2.0])

    @property
    def position_m(self) -> np.ndarray:
        """Optical centre in the world frame."""
        return -self.R.T @ self.t

    def depth(self, points_world: np.ndarray) -> np.ndarray:
        """Depth z [m] of points (N, 3) or (3,) along the optical axis."""
        p = np.asarray(points_world, dtype=float)
        return p @ self.R[2] + self.t[2]

    def project(self, points_world: np.ndarray) -> np.ndarray:
        """Pixel coordinates [px] of points (N, 3) -> (N, 2), or (3,) -> (2,)."""
        p = np.asarray(points_world, dtype=float)
        pc = p @ self.R.T + self.t
        uvw = pc @ self.K.T
        return uvw[..., :2] / uvw[..., 2:3]

    def in_image(self, x_px: np.ndarray, margin_px: float = 0.0) -> bool:
        x = np.asarray(x_px, dtype=float)
        return bool(margin_px <= x[0] <= self.width_px - margin_px and margin_px <= x[1] <= self.height_px - margin_px)

    # -- parameters seen by the controller (normalised image coordinates) --------------
    def normalised_K(self, scale_px: float) -> np.ndarray:
        return reg.normalising_matrix(self.center_px, scale_px) @ self.K

    def normalised_P(self, scale_px: float) -> np.ndarray:
        return reg.normalising_matrix(self.center_px, scale_px) @ self.P

    def theta_z(self, scale_px: float = 1000.0) -> np.ndarray:
        return reg.theta_z_true(self.normalised_P(scale_px))

    def theta_k(self, scale_px: float = 1000.0, n_k: int = 15) -> np.ndarray:
        return reg.theta_k_true(self.normalised_K(scale_px), self.R, n_k)

    def __repr__(self) -> str:
        return (
            f"PinholeCamera(fx={self.K[0, 0]:.1f}, fy={self.K[1, 1]:.1f}, u0={self.K[0, 2]:.1f}, "
            f"v0={self.K[1, 2]:.1f}, position_m={np.round(self.position_m, 3).tolist()})"
        )


@dataclass(frozen=True)
class CameraConfig:
    """How uncalibrated cameras and the controller's initial estimates are drawn."""

    width_px: int = field(1440, lo=16, hi=10000)
    height_px: int = field(1080, lo=16, hi=10000)
    #: focal length fx range [px]
    fx_px: list[float] = field([1650.0, 1850.0], lo=50.0, hi=1e5, length=2)
    #: relative spread of fy around fx [-]
    fy_rel_spread: float = field(0.02, lo=0.0, hi=0.5)
    #: skew range [px]
    skew_px: list[float] = field([0.0, 0.0], lo=-100.0, hi=100.0, length=2)
    #: principal point offset from the image centre, per axis, range [px]
    principal_offset_px: list[float] = field([-20.0, 20.0], lo=-1000.0, hi=1000.0, length=2)
    #: distance from the look-at point to the optical centre [m]
    distance_m: list[float] = field([1.8, 2.0], lo=0.2, hi=20.0, length=2)
    #: elevation of the optical centre above the look-at point [deg]
    elevation_deg: list[float] = field([25.0, 55.0], lo=-89.0, hi=89.0, length=2)
    #: angle between the viewing ray and the start-to-target segment [deg] (90 = side view)
    view_angle_deg: list[float] = field([65.0, 115.0], lo=0.0, hi=180.0, length=2)
    #: direction in the image from the target to where the start appears [deg]; 36.7 = lower right
    start_image_direction_deg: list[float] = field([30.0, 45.0], lo=-180.0, hi=180.0, length=2)
    #: each initial estimate entry is the true value times (1 +- U[a, b]) with a random sign
    initial_estimate_error: list[float] = field([0.2, 0.5], lo=0.0, hi=0.95, length=2)
    #: keep start and target at least this far inside the image border [px]
    image_margin_px: float = field(40.0, lo=0.0, hi=1000.0)

    def validate(self) -> None:
        for key in (
            "fx_px",
            "skew_px",
            "principal_offset_px",
            "distance_m",
            "elevation_deg",
            "view_angle_deg",
            "start_image_direction_deg",
            "initial_estimate_error",
        ):
            lo, hi = getattr(self, key)
            if lo > hi:
                raise ConfigError(f"key '{key}' must be a range [lo, hi] with lo <= hi, got {[lo, hi]}")


def look_at_rotation(
    position_m: np.ndarray, target_m: np.ndarray, toward_image_m: np.ndarray, image_direction_rad: float
) -> np.ndarray:
    """World-to-camera rotation looking from ``position_m`` at ``target_m``, rolled so that the
    offset ``toward_image_m`` (a world vector) appears in the image along ``image_direction_rad``
    (0 = right, +pi/2 = down)."""
    zc = np.asarray(target_m, float) - np.asarray(position_m, float)
    zc /= np.linalg.norm(zc)
    a = np.asarray(toward_image_m, float)
    a = a - (a @ zc) * zc
    na = np.linalg.norm(a)
    if na < 1e-9:
        raise ValueError("the offset must not lie along the viewing ray")
    a /= na
    b = np.cross(zc, a)
    c, s = np.cos(image_direction_rad), np.sin(image_direction_rad)
    xc = c * a - s * b
    yc = s * a + c * b
    return np.stack((xc, yc, zc))


def sample_camera(
    rng: np.random.Generator, config: CameraConfig, target_m: np.ndarray, start_m: np.ndarray, max_tries: int = 200
) -> PinholeCamera:
    """Draw an uncalibrated camera that looks at ``target_m`` and sees ``start_m`` lower right.

    The optical centre lies ``distance_m`` from the target, ``elevation_deg`` above it, with the
    viewing ray at ``view_angle_deg`` to the start-target segment; the roll puts the start in the
    image direction ``start_image_direction_deg``. Every draw comes from ``rng``.
    """
    target_m = np.asarray(target_m, float)
    start_m = np.asarray(start_m, float)
    seg = start_m - target_m
    if np.linalg.norm(seg) < 1e-6:
        raise ValueError("start and target points coincide")
    seg_u = seg / np.linalg.norm(seg)
    for _ in range(max_tries):
        elev = np.deg2rad(rng.uniform(*config.elevation_deg))
        azim = rng.uniform(-np.pi, np.pi)
        w = np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
        view_angle = np.degrees(np.arccos(np.clip(-w @ seg_u, -1.0, 1.0)))
        lo, hi = config.view_angle_deg
        if not lo <= view_angle <= hi:
            continue
        dist = rng.uniform(*config.distance_m)
        position = target_m + dist * w
        R = look_at_rotation(position, target_m, seg, np.deg2rad(rng.uniform(*config.start_image_direction_deg)))
        fx = rng.uniform(*config.fx_px)
        fy = fx * (1.0 + rng.uniform(-config.fy_rel_spread, config.fy_rel_spread))
        skew = rng.uniform(*config.skew_px)
        u0 = config.width_px / 2.0 + rng.uniform(*config.principal_offset_px)
        v0 = config.height_px / 2.0 + rng.uniform(*config.principal_offset_px)
        K = np.array([[fx, skew, u0], [0.0, fy, v0], [0.0, 0.0, 1.0]])
        cam = PinholeCamera(K, R, -R @ position, config.width_px, config.height_px)
        if cam.depth(start_m) > 0 and cam.in_image(cam.project(start_m), config.image_margin_px):
            return cam
    raise RuntimeError(
        f"could not draw a camera that sees the start point in {max_tries} tries; widen the camera config ranges"
    )


def perturb(rng: np.random.Generator, theta: np.ndarray, error_range: tuple[float, float] | list[float]) -> np.ndarray:
    """Each entry times (1 + sign * U[a, b]) with a random sign: the uncalibrated initial estimate."""
    theta = np.asarray(theta, float)
    mag = rng.uniform(error_range[0], error_range[1], size=theta.shape)
    sign = rng.choice(np.array([-1.0, 1.0]), size=theta.shape)
    return theta * (1.0 + sign * mag)


def sample_initial_estimates(
    rng: np.random.Generator, camera: PinholeCamera, config: CameraConfig, scale_px: float, n_k: int
) -> tuple[np.ndarray, np.ndarray]:
    """Initial ``(theta_z_hat, theta_k_hat)`` for the controller, drawn around the true camera."""
    tz = perturb(rng, camera.theta_z(scale_px), config.initial_estimate_error)
    tk = perturb(rng, camera.theta_k(scale_px, n_k), config.initial_estimate_error)
    return tz, tk
