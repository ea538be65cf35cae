"""The UR5's capsule model: each moving link as two capsules that contain the URDF's collision cylinders.

The joint housing (:data:`avnsi_gym.robot.ur5.LINK_HOUSING_M`: radius, length along the joint axis) and the tube
between the link's joint origin and the next (:data:`~avnsi_gym.robot.ur5.LINK_TUBE_RADIUS_M`). A capsule contains
its cylinder, so the model's clearance is never larger than the simulator's. Pure numpy.
"""

from __future__ import annotations

import numpy as np

from avnsi_gym.robot import ur5

#: per arm capsule (12: housing then tube, shoulder .. wrist 3): the link index and the radius [m]
CAPSULE_LINK = np.repeat(np.arange(ur5.N_JOINTS), 2)
CAPSULE_RADIUS_M = np.array([[h[0], t] for h, t in zip(ur5.LINK_HOUSING_M, ur5.LINK_TUBE_RADIUS_M, strict=True)])
CAPSULE_RADIUS_M = CAPSULE_RADIUS_M.reshape(-1)
_HOUSING_HALF_M = np.array([h[1] / 2.0 for h in ur5.LINK_HOUSING_M])


def _dh_fixed() -> np.ndarray:
    """Per DH link, its transform without the joint's rotation: ``Tz(d_i) Tx(a_i) Rx(alpha_i)`` (6, 4, 4)."""
    ca, sa = np.cos(ur5.DH_ALPHA_RAD), np.sin(ur5.DH_ALPHA_RAD)
    t = np.zeros((ur5.N_JOINTS, 4, 4))
    t[:, 0, 0], t[:, 0, 3], t[:, 1, 1], t[:, 1, 2] = 1.0, ur5.DH_A_M, ca, -sa
    t[:, 2, 1], t[:, 2, 2], t[:, 2, 3], t[:, 3, 3] = sa, ca, ur5.DH_D_M, 1.0
    return t


_DH_FIXED = _dh_fixed()
_RZ_TEMPLATE = np.zeros((ur5.N_JOINTS, 4, 4))
_RZ_TEMPLATE[:, 2, 2] = _RZ_TEMPLATE[:, 3, 3] = 1.0
_EYE4 = np.eye(4)
#: capsule pairs on links three or more apart (the env's self-collision rule)
SELF_CAPSULE_PAIRS = np.array(
    [(a, b) for a in range(12) for b in range(12) if CAPSULE_LINK[b] - CAPSULE_LINK[a] >= 3], dtype=int
)


def arm_capsules(q: np.ndarray) -> np.ndarray:
    """End points (N, 12, 2, 3) [m] of the arm's capsule axes for a batch of postures ``q`` (N, 6) (radii:
    :data:`CAPSULE_RADIUS_M`). Link i's housing is centred on frame i-1's origin along its z axis (joint i's
    axis); its tube runs from that origin to frame i's."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    fr = ur5.fk_dh_frames(q)
    segs = []
    for i in range(ur5.N_JOINTS):
        o, z = fr[i][:, :3, 3], fr[i][:, :3, 2]
        segs.append(np.stack([o - _HOUSING_HALF_M[i] * z, o + _HOUSING_HALF_M[i] * z], 1))
        segs.append(np.stack([o, fr[i + 1][:, :3, 3]], 1))
    return np.stack(segs, 1)


def posture_capsules(q: np.ndarray) -> np.ndarray:
    """:func:`arm_capsules` of one posture ``q`` (6,): (12, 2, 3) [m], in few array operations (every tick): each DH
    link is ``Rz(q_i)`` times its constant ``Tz(d_i) Tx(a_i) Rx(alpha_i)``."""
    ct, st = np.cos(q), np.sin(q)
    rz = _RZ_TEMPLATE.copy()
    rz[:, 0, 0] = rz[:, 1, 1] = ct
    rz[:, 1, 0] = st
    rz[:, 0, 1] = -st
    dh = rz @ _DH_FIXED
    frames = np.empty((ur5.N_JOINTS + 1, 4, 4))
    frames[0] = _EYE4
    for i in range(ur5.N_JOINTS):
        np.matmul(frames[i], dh[i], out=frames[i + 1])
    origin, hz = frames[:, :3, 3], _HOUSING_HALF_M[:, None] * frames[:-1, :3, 2]
    out = np.empty((ur5.N_JOINTS, 2, 2, 3))
    out[:, 0, 0], out[:, 0, 1] = origin[:-1] - hz, origin[:-1] + hz
    out[:, 1, 0], out[:, 1, 1] = origin[:-1], origin[1:]
    return out.reshape(2 * ur5.N_JOINTS, 2, 3)


def dot3(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The dot products over the last axis (3) of broadcast arrays, summed in index order as ``(x * y).sum(-1)``
    does; on large arrays without numpy's reduction over a length-3 axis, which costs several times as much there
    (on small ones the reduction's two calls cost less than the five of the sum)."""
    if x.size < DOT3_SMALL and y.size < DOT3_SMALL:
        return (x * y).sum(-1)
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


#: arrays below this many elements take numpy's reduction in :func:`dot3`
DOT3_SMALL = 3000


def segment_closest_points(
    p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The closest points of segments [p1, q1] and [p2, q2] (arrays of points, last axis 3, broadcast) [m]: the
    point on the first and the point on the second.

    The closest-point computation of Ericson, *Real-Time Collision Detection* (Morgan Kaufmann, 2005), 5.1.9,
    vectorised; degenerate segments (points) are handled.
    """
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a, e = dot3(d1, d1), dot3(d2, d2)
    b, c, f = dot3(d1, d2), dot3(d1, r), dot3(d2, r)
    eps = 1e-12
    mx, mn = np.maximum, np.minimum
    a_eps, e_eps = mx(a, eps), mx(e, eps)
    denom = a * e - b * b
    s = np.where(denom > eps, mn(mx((b * f - c * e) / mx(denom, eps), 0.0), 1.0), 0.0)
    t = (b * s + f) / e_eps
    s_at_0 = mn(mx(-c / a_eps, 0.0), 1.0)  # where t is clamped to 0 (or the second segment is a point)
    s = np.where(t < 0.0, s_at_0, s)
    s = np.where(t > 1.0, mn(mx((b - c) / a_eps, 0.0), 1.0), s)
    t = mn(mx(t, 0.0), 1.0)
    point2, point1 = e <= eps, a <= eps
    s = np.where(point2, s_at_0, s)  # the second segment is a point
    t = np.where(point2, 0.0, t)
    s = np.where(point1, 0.0, s)  # the first is a point
    t = np.where(point1 & ~point2, mn(mx(f / e_eps, 0.0), 1.0), t)
    return p1 + s[..., None] * d1, p2 + t[..., None] * d2
