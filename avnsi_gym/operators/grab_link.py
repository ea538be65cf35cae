"""``grab_link``: the paper's "grab a joint of the virtual arm and move it in Cartesian space".

The operator holds one moving link (index 0..5 of the UR5's moving links, shoulder .. wrist 3) at a
point fixed in that link (by default the link frame's origin, i.e. the point on the link's own joint
axis that :meth:`BulletWorld.link_positions_m` reports) and pulls it with a Cartesian velocity
``v`` [m/s]. The intent is ``d = J_l^+ v`` with ``J_l`` the 3xN position Jacobian of that point (only
the joints up to the link have non-zero columns) and ``J_l^+`` its damped pseudo-inverse; the env
then applies ``d`` only through the null-space projector of the image task, so the link follows the
pull as far as the task allows while the feature stays on target.

Because the env projects ``d`` through ``N``, the link moves at ``J_l N J_l^+ v / c_d`` (plus the task term's
correction), which need not point along ``v``: for a link and direction the image task nearly pins
(e.g. the forearm sideways) the motion can even be opposite. ``mode="projected"`` uses instead the
task-priority solution ``d = (J_l N)^+ v``, whose link velocity ``J_l N d`` is the orthogonal projection
of ``v`` onto what the null space can do, so it never opposes ``v``; its ``d`` is in general non-zero on
every joint (``N`` mixes them). The default ``mode="pinv"`` is the human's intent as the paper defines it.

The Jacobian comes from PyBullet (``calculateJacobian`` on the env's world); the rest is pure numpy
(:func:`cartesian_to_action`, with the helpers of ``avnsi_gym.control.linalg``).
A link frame origin lies on the link's own joint axis,
so it does not depend on that joint; the origins of links 0 and 1 lie on the base axis and cannot move at
all (zero Jacobian, zero action): grab an offset point there with ``local_position_m``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from avnsi_gym.control.linalg import damped_pinv, jacobian_terms, saturate
from avnsi_gym.operators.base import register_operator
from avnsi_gym.robot import ur5


def cartesian_to_action(
    J: np.ndarray,
    velocity_m_s: np.ndarray,
    d_max_rad_s: float,
    damping: float = 0.01,
    n_active: int | None = None,
    projector: np.ndarray | None = None,
) -> np.ndarray:
    """Action (units of ``d_max_rad_s``) that moves the point with position Jacobian ``J`` [m/rad] at ``velocity_m_s``.

    Columns from ``n_active`` on are zeroed first (joints beyond the grabbed link cannot move it). With a
    null-space ``projector`` N the solution is ``(J N)^+ v`` instead of ``J^+ v``. The result is scaled as
    a whole so that ``max |action| <= 1``.
    """
    J = np.array(J, dtype=float)
    if n_active is not None:
        J[:, n_active:] = 0.0
    if projector is not None:
        J = J @ np.asarray(projector, dtype=float)
    d = damped_pinv(J, damping) @ np.asarray(velocity_m_s, dtype=float)
    return saturate(d / d_max_rad_s, 1.0)[0]


MODES = ("pinv", "projected")


@register_operator("grab_link")
class GrabLinkOperator:
    """Pull link ``link`` at ``velocity_m_s`` [m/s] (world frame) from ``start_s`` until ``end_s`` [s].

    Args:
        env: the avnsi_gym env (its unwrapped env supplies the world, ``d_max_rad_s``).
        link: index 0..5 of the moving link (0 shoulder, 1 upper arm, 2 forearm, 3..5 wrists 1..3).
        velocity_m_s: Cartesian velocity of the grabbed point [m/s], world frame.
        local_position_m: grabbed point in the link frame [m] (default: the link frame origin).
        damping: damping of the pseudo-inverse [m/rad].
        start_s, end_s: the pull is active for ``start_s <= info["t_s"] < end_s`` (``end_s=None``: forever).
        mode: ``"pinv"`` (``d = J_l^+ v``, zero past the link) or ``"projected"`` (``d = (J_l N)^+ v``).
    """

    def __init__(
        self,
        env: Any,
        link: int = 3,
        velocity_m_s: Sequence[float] = (0.0, 0.0, 0.05),
        local_position_m: Sequence[float] = (0.0, 0.0, 0.0),
        damping: float = 0.01,
        start_s: float = 0.0,
        end_s: float | None = None,
        mode: str = "pinv",
    ):
        base = env.unwrapped
        if isinstance(link, bool) or not isinstance(link, (int, np.integer)) or not 0 <= link < ur5.N_JOINTS:
            raise ValueError(f"link must be an integer in 0..{ur5.N_JOINTS - 1}, got {link!r}")
        v = np.asarray(velocity_m_s, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"velocity_m_s must be 3 finite numbers [m/s], got {velocity_m_s!r}")
        p = np.asarray(local_position_m, dtype=float)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"local_position_m must be 3 finite numbers [m], got {local_position_m!r}")
        if not np.isfinite(damping) or damping < 0:
            raise ValueError(f"damping must be >= 0 [m/rad], got {damping!r}")
        if end_s is not None and end_s <= start_s:
            raise ValueError(f"end_s ({end_s}) must be after start_s ({start_s})")
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; available: {', '.join(MODES)}")
        self.mode = mode
        self.env = base
        self.link = int(link)
        self.velocity_m_s = v
        self.local_position_m = p
        self.damping = float(damping)
        self.start_s = float(start_s)
        self.end_s = None if end_s is None else float(end_s)
        self.d_max_rad_s = float(base.d_max_rad_s)

    def reset(self, seed: int | None = None) -> None:
        pass

    def active(self, t_s: float) -> bool:
        return t_s >= self.start_s and (self.end_s is None or t_s < self.end_s)

    def link_jacobian(self) -> np.ndarray:
        """3x6 position Jacobian [m/rad] of the grabbed point at the world's current q (from PyBullet)."""
        world = self.env.world
        link_id = world.link_ids[self.link]
        state = world.client.getLinkState(world.robot_id, link_id, computeForwardKinematics=True)
        R_link = np.asarray(world.client.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        return world.link_point_jacobian(link_id, np.asarray(state[4]) + R_link @ self.local_position_m)

    def act(self, obs, info) -> np.ndarray:
        # the env applies this action during the tick that starts at info["t_s"]
        if not self.active(float(info["t_s"])):
            return np.zeros(ur5.N_JOINTS, dtype=np.float32)
        N = jacobian_terms(self.env.world.marker_jacobian(), 0.0, 0.0).N if self.mode == "projected" else None
        a = cartesian_to_action(
            self.link_jacobian(), self.velocity_m_s, self.d_max_rad_s, self.damping, self.link + 1, projector=N
        )
        return np.clip(a, -1.0, 1.0).astype(np.float32)
