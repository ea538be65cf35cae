"""Small linear-algebra pieces of the control law: damped pseudo-inverses, the null-space
projector and speed saturation. Pure numpy."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class JacobianTerms(NamedTuple):
    J_pinv: np.ndarray  #: n x m damped pseudo-inverse [rad/m]
    N: np.ndarray  #: n x n null-space projector I - J^+ J (undamped, an exact projector)
    sigma_min: float  #: smallest singular value of J [m/rad]
    damping: float  #: damping lambda used [m/rad]; 0 away from singularities


def damping_factor(sigma_min: float, sigma_threshold: float, lambda_max: float) -> float:
    """Nakamura-style variable damping: 0 above the threshold, rising to ``lambda_max`` at sigma = 0."""
    if sigma_min >= sigma_threshold or lambda_max <= 0.0:
        return 0.0
    ratio = sigma_min / sigma_threshold
    return lambda_max * math.sqrt(1.0 - ratio * ratio)


def damped_pinv(J: np.ndarray, damping: float) -> np.ndarray:
    """Damped least-squares pseudo-inverse ``J^T (J J^T + damping^2 I)^-1`` (``damping`` in J's units).

    With ``damping = 0`` it is the Moore-Penrose pseudo-inverse (via SVD, so a rank-deficient J is fine).
    """
    J = np.asarray(J, dtype=float)
    if damping <= 0.0:
        return np.linalg.pinv(J)
    m = J.shape[0]
    return J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(m), np.eye(m))


def min_eigenvalue_sym3(M: np.ndarray) -> float:
    """Smallest eigenvalue of a symmetric 3x3 matrix, closed form (trigonometric; Smith 1961)."""
    (a, d, e), (_, b, f), (_, _, c) = np.asarray(M, dtype=float).tolist()
    return _min_eigenvalue_sym3(a, b, c, d, e, f)


def _min_eigenvalue_sym3(a: float, b: float, c: float, d: float, e: float, f: float) -> float:
    """:func:`min_eigenvalue_sym3` of ``[[a, d, e], [d, b, f], [e, f, c]]`` on Python floats."""
    q = (a + b + c) / 3.0
    p1 = d * d + e * e + f * f
    p2 = (a - q) ** 2 + (b - q) ** 2 + (c - q) ** 2 + 2.0 * p1
    if p2 <= 1e-300:
        return q
    p = math.sqrt(p2 / 6.0)
    a, b, c = (a - q) / p, (b - q) / p, (c - q) / p
    d, e, f = d / p, e / p, f / p
    r = 0.5 * (a * (b * c - f * f) - d * (d * c - f * e) + e * (d * f - b * e))
    phi = math.acos(max(-1.0, min(1.0, r))) / 3.0
    return q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)


def inv_sym3(M: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive-definite 3x3 matrix by its adjugate (exact for 3x3)."""
    (a, d, e), (_, b, f), (_, _, c) = np.asarray(M, dtype=float).tolist()
    return np.array(_inv_sym3(a, b, c, d, e, f))


def _inv_sym3(a: float, b: float, c: float, d: float, e: float, f: float) -> tuple[tuple[float, ...], ...]:
    """:func:`inv_sym3` of ``[[a, d, e], [d, b, f], [e, f, c]]`` on Python floats (rows as tuples)."""
    A, B, C = b * c - f * f, a * c - e * e, a * b - d * d
    D, E, F = e * f - d * c, d * f - e * b, d * e - a * f
    s = 1.0 / (a * A + d * D + e * E)
    return ((A * s, D * s, E * s), (D * s, B * s, F * s), (E * s, F * s, C * s))


def jacobian_terms(
    J: np.ndarray, sigma_threshold: float, lambda_max: float, rank_tol: float = 1e-10, with_projector: bool = True
) -> JacobianTerms:
    """Damped pseudo-inverse ``J^T (J J^T + lambda^2 I)^-1``, projector ``N = I - J^+ J`` and sigma_min(J).

    ``N`` projects onto the orthogonal complement of J's row space, so ``J N = 0`` to rounding
    even where the damped inverse is used for the task term. ``with_projector=False`` lets the
    closed-form 3x6 path skip forming ``N`` (it is then ``None``, and ``N d = d - J^+ (J d)`` exactly,
    since ``J^+`` is undamped there); the eigen path always returns it.
    """
    JJt = J @ J.T
    if JJt.shape == (3, 3):  # the 3x6 task: closed form, unless near a singularity
        (a, d, e), (_, b, f), (_, _, c) = JJt.tolist()
        lam_min = _min_eigenvalue_sym3(a, b, c, d, e, f)
        sigma_min = math.sqrt(max(lam_min, 0.0))
        if sigma_min >= sigma_threshold and lam_min > rank_tol * (a + b + c):
            J_pinv = J.T @ _inv_sym3(a, b, c, d, e, f)
            N = np.eye(J.shape[1]) - J_pinv @ J if with_projector else None
            return JacobianTerms(J_pinv, N, sigma_min, 0.0)
    w, U = np.linalg.eigh(JJt)  # ascending eigenvalues = sigma^2
    w = np.maximum(w, 0.0)
    sigma_min = float(np.sqrt(w[0]))
    lam = damping_factor(sigma_min, sigma_threshold, lambda_max)
    JtU = J.T @ U
    J_pinv = (JtU / (w + lam * lam)) @ U.T
    keep = w > rank_tol * max(w[-1], 1e-300)
    V = JtU[:, keep] / np.sqrt(w[keep])  # orthonormal basis of the row space
    N = np.eye(J.shape[1]) - V @ V.T
    return JacobianTerms(J_pinv, N, sigma_min, float(lam))


def _damped_gram_2x3(
    r0: list[float], r1: list[float], sigma_threshold: float
) -> tuple[tuple[float, float, float, float] | None, float]:
    """For a 2x3 matrix with rows ``r0, r1``: ``Js Js^T + lambda^2 I = [[a, b], [b, c]]`` as ``(a, b, c, det)``
    (None if singular) and sigma_min(Js); lambda rises below ``sigma_threshold``."""
    a = r0[0] * r0[0] + r0[1] * r0[1] + r0[2] * r0[2]
    b = r0[0] * r1[0] + r0[1] * r1[1] + r0[2] * r1[2]
    c = r1[0] * r1[0] + r1[1] * r1[1] + r1[2] * r1[2]
    tr, det = a + c, a * c - b * b
    disc = math.sqrt(max(tr * tr / 4.0 - det, 0.0))
    sigma_min = math.sqrt(max(tr / 2.0 - disc, 0.0))
    lam2 = damping_factor(sigma_min, sigma_threshold, sigma_threshold) ** 2
    a += lam2
    c += lam2
    det = a * c - b * b
    return ((a, b, c, det) if det > 0.0 else None), sigma_min


def pinv_2x3(Js: np.ndarray, sigma_threshold: float) -> tuple[np.ndarray, float]:
    """Pseudo-inverse of a 2x3 matrix by a closed-form 2x2 inverse, damped below ``sigma_threshold``.

    Returns ``(Js^+, sigma_min(Js))``.
    """
    gram, sigma_min = _damped_gram_2x3(*np.asarray(Js, dtype=float).tolist(), sigma_threshold)
    if gram is None:
        return np.zeros((3, 2)), sigma_min
    a, b, c, det = gram
    return Js.T @ (np.array(((c, -b), (-b, a))) / det), sigma_min


def pinv_2x3_apply(Js: np.ndarray, w: tuple[float, float], sigma_threshold: float) -> tuple[np.ndarray, float]:
    """``(pinv_2x3(Js, sigma_threshold)[0] @ w, sigma_min(Js))`` without forming the 3x2 inverse."""
    r0, r1 = Js.tolist()
    gram, sigma_min = _damped_gram_2x3(r0, r1, sigma_threshold)
    if gram is None:
        return np.zeros(3), sigma_min
    a, b, c, det = gram
    w0, w1 = w
    v0, v1 = (c * w0 - b * w1) / det, (a * w1 - b * w0) / det
    return np.array((v0 * r0[0] + v1 * r1[0], v0 * r0[1] + v1 * r1[1], v0 * r0[2] + v1 * r1[2])), sigma_min


def saturate(u: np.ndarray, limit: float) -> tuple[np.ndarray, bool, float]:
    """Scale the whole command so that max |u_i| <= limit (its direction is kept).

    Returns ``(u_sat, saturated, scale)``.
    """
    peak = float(np.abs(u).max())
    if peak <= limit:
        return u, False, 1.0
    scale = limit / peak
    return u * scale, True, scale
