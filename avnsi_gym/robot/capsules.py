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
