"""Regressors and parameter vectors of the paper's depth and image-Jacobian models.

All in *normalised image coordinates* ``x_bar = (x - c) / s`` (c the image centre in px,
s = ``image_scale_px``), so the parameters come from the normalised projection matrix
``P_bar = A P`` with ``A = [[1/s, 0, -cx/s], [0, 1/s, -cy/s], [0, 0, 1]]``.

- depth (eq. paraDepth): ``z x_dot = Y_z(x_dot, r) theta_z`` with ``Y_z = x_dot [r^T 1]``,
  ``theta_z = P_bar[2, :]`` (n_z = 4, metres and unitless rotation entries);
- image Jacobian (eq. kinematic3): ``J_s(x) r_dot = Y_k(r_dot, x) theta_k`` with
  ``J_s = P_bar[0:2, 0:3] - x P_bar[2, 0:3]``.
  * n_k = 15 (paper Table I): ``theta_k = [fx R1 + s R2, fy R2, u0 R3, v0 R3, R3]`` with the
    normalised intrinsics, ``Y_k = [[r_dot, 0, r_dot, 0, -x1 r_dot], [0, r_dot, 0, r_dot, -x2 r_dot]]``;
  * n_k = 9 (minimal): ``theta_k = rows of P_bar[:, 0:3]``,
    ``Y_k = [[r_dot, 0, -x1 r_dot], [0, r_dot, -x2 r_dot]]``.
"""

from __future__ import annotations

import numpy as np

N_Z = 4
VALID_N_K = (9, 15)


def check_n_k(n_k: int) -> int:
    if n_k not in VALID_N_K:
        raise ValueError(f"n_k must be one of {VALID_N_K} (15: the paper's Table I, 9: minimal), got {n_k!r}")
    return n_k


def Y_z(x_dot: np.ndarray, r: np.ndarray) -> np.ndarray:
    """2x4 depth regressor ``x_dot [r^T 1]``."""
    phi = np.empty(4)
    phi[:3] = r
    phi[3] = 1.0
    return np.outer(x_dot, phi)


def Y_k(r_dot: np.ndarray, x: np.ndarray, n_k: int = 15) -> np.ndarray:
    """2 x n_k image-Jacobian regressor at feature ``x`` (normalised) and Cartesian velocity ``r_dot``."""
    y = np.zeros((2, n_k))
    if n_k == 15:
        y[0, 0:3] = r_dot
        y[1, 3:6] = r_dot
        y[0, 6:9] = r_dot
        y[1, 9:12] = r_dot
        y[0, 12:15] = -x[0] * r_dot
        y[1, 12:15] = -x[1] * r_dot
    elif n_k == 9:
        y[0, 0:3] = r_dot
        y[1, 3:6] = r_dot
        y[0, 6:9] = -x[0] * r_dot
        y[1, 6:9] = -x[1] * r_dot
    else:
        check_n_k(n_k)
    return y


def Y_k_T_e(r_dot: np.ndarray, x: np.ndarray, e: np.ndarray, n_k: int = 15) -> np.ndarray:
    """``Y_k(r_dot, x)^T e`` without building ``Y_k`` (the adaptation law's product; n_k entries).

    Every 3-block of ``Y_k`` is a multiple of ``r_dot``, so the product is ``outer(c, r_dot)`` with
    ``c = [e1, e2, e1, e2, -x.e]`` (n_k = 15) or ``[e1, e2, -x.e]`` (n_k = 9).
    """
    e0, e1 = float(e[0]), float(e[1])
    xe = -(float(x[0]) * e0 + float(x[1]) * e1)
    if n_k == 15:
        c = (e0, e1, e0, e1, xe)
    elif n_k == 9:
        c = (e0, e1, xe)
    else:
        check_n_k(n_k)
    return np.multiply.outer(c, r_dot).reshape(n_k)


def image_jacobian(theta_k: np.ndarray, x: np.ndarray, n_k: int = 15) -> np.ndarray:
    """2x3 depth-independent interaction matrix ``J_s(x)`` built from ``theta_k``."""
    # J_s = M(x) theta_k.reshape(n_k / 3, 3): each row a combination of 3-blocks of theta_k
    x0, x1 = float(x[0]), float(x[1])
    if n_k == 15:
        M = ((1.0, 0.0, 1.0, 0.0, -x0), (0.0, 1.0, 0.0, 1.0, -x1))
    elif n_k == 9:
        M = ((1.0, 0.0, -x0), (0.0, 1.0, -x1))
    else:
        check_n_k(n_k)
    return np.dot(M, np.reshape(theta_k, (n_k // 3, 3)))


def depth(theta_z: np.ndarray, r: np.ndarray) -> float:
    """Depth ``z = theta_z . [r; 1]`` [m]."""
    return float(theta_z[0] * r[0] + theta_z[1] * r[1] + theta_z[2] * r[2] + theta_z[3])


def normalising_matrix(center_px: np.ndarray, scale_px: float) -> np.ndarray:
    """``A`` with ``[x_bar; 1] = A [x; 1]``."""
    s = float(scale_px)
    return np.array([[1 / s, 0.0, -center_px[0] / s], [0.0, 1 / s, -center_px[1] / s], [0.0, 0.0, 1.0]])


def theta_z_true(P_bar: np.ndarray) -> np.ndarray:
    """True depth parameters: the third row of the (normalised) projection matrix."""
    return np.array(P_bar[2, :], dtype=float)


def theta_k_true(K_bar: np.ndarray, R: np.ndarray, n_k: int = 15) -> np.ndarray:
    """True image-Jacobian parameters from normalised intrinsics ``K_bar = A K`` and rotation ``R``."""
    if n_k == 9:
        return (K_bar @ R).reshape(9)
    check_n_k(n_k)
    fx, s, u0 = K_bar[0]
    fy, v0 = K_bar[1, 1], K_bar[1, 2]
    r1, r2, r3 = R
    return np.concatenate((fx * r1 + s * r2, fy * r2, u0 * r3, v0 * r3, r3))


def theta_k_15_to_9(theta_k15: np.ndarray) -> np.ndarray:
    """Map 15 parameters onto the 9 that the regressor actually sees (block sums)."""
    t = theta_k15
    return np.concatenate((t[0:3] + t[6:9], t[3:6] + t[9:12], t[12:15]))
