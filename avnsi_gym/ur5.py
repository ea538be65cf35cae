"""Published UR5 (CB3, "series 3") kinematics and limits, and a pure-numpy DH model.

Standard Denavit-Hartenberg convention, ``T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``,
figures from Universal Robots' CB3 manual (table "UR5 serie 3"). The joint angle ``q_i`` *is*
the DH ``theta_i`` (no offsets), so the URDF in ``envs/assets/ur5`` and :func:`fk_dh` agree
exactly. Used by the URDF writer and by tests; the env itself reads kinematics from PyBullet.
"""

from __future__ import annotations

import numpy as np

N_JOINTS = 6
#: DH link offsets d_i [m]
DH_D_M = np.array([0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823])
#: DH link lengths a_i [m]
DH_A_M = np.array([0.0, -0.425, -0.39225, 0.0, 0.0, 0.0])
#: DH twists alpha_i [rad]
DH_ALPHA_RAD = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])

JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
LINK_NAMES = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link")
#: joint position range [rad] (every joint +-2 pi)
JOINT_LIMIT_RAD = 2.0 * np.pi
#: rated joint speed [rad/s] (180 deg/s on every joint)
MAX_JOINT_SPEED_RAD_S = np.pi
#: rated joint torque [N m]: base, shoulder, elbow 150; wrists 28
MAX_JOINT_EFFORT_NM = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
#: link masses [kg], shoulder .. wrist 3
LINK_MASS_KG = np.array([3.7, 8.393, 2.33, 1.219, 1.219, 0.1879])


def dh_transform(theta: float | np.ndarray, d: float, a: float, alpha: float) -> np.ndarray:
    """Homogeneous transform of one standard-DH link: (4, 4), or (..., 4, 4) for an array of angles."""
    theta = np.asarray(theta, dtype=float)
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    T = np.zeros(theta.shape + (4, 4))
    T[..., 0, 0], T[..., 0, 1], T[..., 0, 2], T[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    T[..., 1, 0], T[..., 1, 1], T[..., 1, 2], T[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    T[..., 2, 1], T[..., 2, 2], T[..., 2, 3] = sa, ca, d
    T[..., 3, 3] = 1.0
    return T


def fk_dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """Frames 0..6 of the DH chain in the base frame (frame 6 is the flange).

    ``q`` is (6,) or a batch (..., 6); each frame is then (4, 4) or (..., 4, 4).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (N_JOINTS,):
        raise ValueError(f"q must have {N_JOINTS} joint angles in its last axis, got shape {q.shape}")
    frames = [np.zeros(q.shape[:-1] + (4, 4)) + np.eye(4)]
    for i in range(N_JOINTS):
        frames.append(frames[-1] @ dh_transform(q[..., i], DH_D_M[i], DH_A_M[i], DH_ALPHA_RAD[i]))
    return frames


def fk_dh(q: np.ndarray) -> np.ndarray:
    """Flange origin (the marker point r) in the base frame [m]: (3,), or (..., 3) for a batch of q."""
    return fk_dh_frames(q)[-1][..., :3, 3].copy()


def position_jacobian_dh(q: np.ndarray, frames: list[np.ndarray] | None = None) -> np.ndarray:
    """3x6 geometric position Jacobian of the flange origin [m/rad]; (..., 3, 6) for a batch of q.

    ``frames``: ``fk_dh_frames(q)`` if the caller has them already.
    """
    frames = fk_dh_frames(q) if frames is None else frames
    p = frames[-1][..., :3, 3]
    jac = np.zeros(p.shape[:-1] + (3, N_JOINTS))
    for i in range(N_JOINTS):
        jac[..., :, i] = np.cross(frames[i][..., :3, 2], p - frames[i][..., :3, 3])
    return jac
