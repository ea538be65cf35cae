"""Null-space push directions: for every obstacle a link sees, the intent that moves the link straight away from it
without disturbing the image task (opt-in observation keys for a learned operator; pure numpy, no sim query).

For a link point ``p`` with the outward unit normal ``n`` (from the obstacle toward the link), the direction is
``u = (J_p N)^+_lambda n`` -- the damped least-squares intent whose null-space motion moves ``p`` along ``n`` as
well as the null space allows (``J_p`` the point's 3x6 position Jacobian, ``N`` the image task's null-space projector
at the flange point, ``lambda`` = :data:`PUSH_DAMPING_M`). It is what the ``repulsive`` field sums (with a speed it
chooses from the distance); a learned operator given these directions chooses the weights itself. Each is scaled by
``2 lambda`` (``u`` is then at most 1 in norm: a damped inverse's gain is at most ``1 / (2 lambda)``), so the keys
are unitless and stay in [-1, 1] without normalisation statistics.

Keys (:data:`PUSH_KEYS`), each 1-D:

* ``link_push_direction`` (6 x 6): per moving link, the direction away from its nearest obstacle point within the
  env's clearance query radius (``env.clearances``, what ``link_obstacle_*`` observe); zeros for a link with none.
* ``part_push_direction`` (k x 6): per observed nearest part (``observe_parts``' order: nearest first), the direction
  that moves the arm capsule nearest the part away from it, at that capsule's axis point closest to the part's axis;
  zeros beyond the observed parts.
* ``part_approach_speed_m_s`` (k): how fast each observed part's nearest point moves toward the arm along that
  normal (negative: away), clipped to the observation's speed bound.

With look-ahead times ``ahead_s`` (A of them; off by default), per observed part and time ``tau`` the part's capsule is
extrapolated at its centre's present velocity (the posture held), as the ``repulsive`` field's look-ahead does:

* ``part_ahead_push_direction`` (k x A x 6): the direction away from the extrapolated part, at the nearest arm capsule;
* ``part_ahead_distance_m`` (k x A): the capsules' distance then [m] (clipped to the parts' radius).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avnsi_gym.control.linalg import jacobian_terms
from avnsi_gym.envs.observation import OBS_SPEED_BOUND_M_S
from avnsi_gym.envs.parts import NearestParts, nearest_arm_capsules
from avnsi_gym.robot import ur5
from avnsi_gym.robot.capsules import CAPSULE_LINK, CAPSULE_RADIUS_M, posture_capsules

#: damping of the inverse [m]: the repulsive field's default ``pinv_damping_m``
PUSH_DAMPING_M = 0.02
#: the keys this observation adds
PUSH_KEYS = ("link_push_direction", "part_push_direction", "part_approach_speed_m_s")
#: the keys look-ahead times add
AHEAD_KEYS = ("part_ahead_push_direction", "part_ahead_distance_m")
#: the longest look-ahead time [s]
AHEAD_MAX_S = 10.0
#: the keys that hold 6-vector push directions (what a PushWeightPolicy weighs)
DIRECTION_KEYS = ("link_push_direction", "part_push_direction", "part_ahead_push_direction")


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` over the last axis (3-vectors), without its axis handling (a fifth of its time here)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def joint_axes(capsules: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint axes (6, 3) and origins (6, 3) [m] from a posture's capsules (:func:`posture_capsules`): link i's
    housing runs along joint i's axis, centred on its origin, where link i's tube starts."""
    housing, tube = capsules[0::2], capsules[1::2]
    axis = housing[:, 1] - housing[:, 0]
    return axis / np.linalg.norm(axis, axis=1, keepdims=True), tube[:, 0]


def link_point_jacobians(
    q_rad: np.ndarray, links: np.ndarray, points_m: np.ndarray, capsules: np.ndarray | None = None
) -> np.ndarray:
    """Position Jacobians (m, 3, 6) [m/rad] of points ``points_m`` (m, 3) fixed to the DH links ``links`` (m,)
    (0 = shoulder: moved by joint 0 only, ..., 5 = wrist 3) at ``q_rad``: column ``j <= link`` is
    ``z_j x (p - o_j)`` (joint j's axis and origin), the columns of the joints after the link are zero.
    ``capsules``: ``posture_capsules(q_rad)`` if the caller has them already."""
    z, o = joint_axes(posture_capsules(np.asarray(q_rad, dtype=float)) if capsules is None else capsules)
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    cols = _cross(np.broadcast_to(z, (len(points), *z.shape)), points[:, None, :] - o[None, :, :])  # (m, 6, 3)
    cols *= (np.arange(ur5.N_JOINTS)[None, :] <= np.asarray(links)[:, None])[..., None]
    return cols.transpose(0, 2, 1)


def null_space_pushes(
    J_points: np.ndarray, N: np.ndarray, normals: np.ndarray, damping_m: float = PUSH_DAMPING_M
) -> np.ndarray:
    """``(J N)^+_lambda n`` for each point Jacobian (m, 3, 6) and unit normal (m, 3): (m, 6) [rad/m], with the damped
    inverse ``A^T (A A^T + lambda^2 I)^-1`` of :func:`avnsi_gym.control.linalg.damped_pinv`."""
    A = J_points @ N  # (m, 3, 6)
    M = A @ A.transpose(0, 2, 1) + damping_m**2 * np.eye(3)
    y = np.linalg.solve(M, np.asarray(normals, dtype=float)[..., None])  # (m, 3, 1)
    return (A.transpose(0, 2, 1) @ y)[..., 0]


class PushDirections:
    """The push directions of one tick, and their spaces.

    Args:
        count: k, the observed parts (``observe_parts``); 0: links only.
        radius_m: the parts' observation radius (``observe_parts_radius_m``) [m].
        ahead_s: look-ahead times [s] (each in (0, :data:`AHEAD_MAX_S`]) for :data:`AHEAD_KEYS`; empty: none
            (needs ``count``).
        parts: the parts' search to use (one with ``count`` and ``radius_m``, e.g. the env's own, which then searches
            once per tick for its parts keys and these); None: a new one.
    """

    def __init__(self, count: int, radius_m: float, ahead_s: Sequence[float] = (), parts: NearestParts | None = None):
        self.count = int(count)
        self.radius_m = float(radius_m)
        try:
            self.ahead_s = tuple(float(t) for t in ahead_s)
        except (TypeError, ValueError):
            raise ValueError(f"ahead_s must be a list of times in seconds, got {ahead_s!r}") from None
        if any(not (0.0 < t <= AHEAD_MAX_S) for t in self.ahead_s):
            raise ValueError(
                f"ahead_s: every look-ahead time must be in (0, {AHEAD_MAX_S:g}] s, got {list(self.ahead_s)}"
            )
        if self.ahead_s and not self.count:
            raise ValueError("ahead_s needs observed parts (observe_parts > 0)")
        if parts is not None and (parts.count, parts.radius_m) != (self.count, self.radius_m):
            raise ValueError(f"parts: a search of {parts.count} parts within {parts.radius_m} m, these directions "
                             f"observe {self.count} within {self.radius_m} m")  # fmt: skip
        #: the parts' search (shareable with a caller that computes the parts keys as well)
        self.parts = (parts or NearestParts(count, radius_m)) if count else None

    def space(self) -> dict[str, spaces.Box]:
        """The spaces of :data:`PUSH_KEYS` (float32, bounded)."""
        k, n, f = self.count, ur5.N_JOINTS, np.float32
        v = OBS_SPEED_BOUND_M_S
        out = {
            "link_push_direction": spaces.Box(-1.0, 1.0, (n * n,), f),
            "part_push_direction": spaces.Box(-1.0, 1.0, (n * k,), f),
            "part_approach_speed_m_s": spaces.Box(-v, v, (k,), f),
        }
        if self.ahead_s:
            a, R = len(self.ahead_s), self.radius_m
            out["part_ahead_push_direction"] = spaces.Box(-1.0, 1.0, (n * k * a,), f)
            out["part_ahead_distance_m"] = spaces.Box(-R, R, (k * a,), f)
        return out

    def __call__(self, env: Any) -> dict[str, np.ndarray]:
        """The keys for the unwrapped avnsi-gym env ``env`` at its present tick."""
        env, n, k = env.unwrapped, ur5.N_JOINTS, self.count
        world, q = env.world, np.asarray(env.world.q_view, dtype=float)
        segs = posture_capsules(q)
        # one Jacobian per push (its row of the output: links, then parts, then look-ahead), after the feature
        # point's (the flange); each block: DH links, points on them, unit normals, output rows
        blocks = [(np.array([n - 1]), segs[-1, 1][None], np.zeros((0, 3)), np.zeros(0, int))]
        near = [cp for cp in env.clearances if cp.obstacle >= 0 and cp.normal is not None]
        if near:
            li = np.array([world.link_ids.index(cp.link) for cp in near])
            blocks.append((li, np.array([cp.point_on_link_m for cp in near]), np.array([cp.normal for cp in near]), li))
        approach = np.zeros(k, np.float32)
        ahead_d = np.full(k * len(self.ahead_s), self.radius_m, np.float32)
        parts = env.scene.watched if self.parts is not None else ()
        if parts:
            geo = self.parts.geometry(parts, env.t_s, q)
            if len(geo.order):
                meet = geo.gap_m <= 1e-9  # the axes meet: no direction
                normal = (geo.on_arm_m - geo.on_part_m) / np.where(meet, 1.0, geo.gap_m)[:, None]
                keep = ~meet
                blocks.append((CAPSULE_LINK[geo.arm_capsule[keep]], geo.on_arm_m[keep], normal[keep],
                               n + np.flatnonzero(keep)))  # fmt: skip
                # the normal points from the part to the arm; the nearest surface point's velocity along it
                for j in np.flatnonzero(keep).tolist():
                    approach[j] = float(np.dot(geo.velocity_m_s[j], normal[j]))
                if self.ahead_s:
                    velocity = np.array([parts[i].velocity(env.t_s) for i in geo.order.tolist()])  # the centres'
                    ahead_d = self._ahead(segs, geo, velocity, blocks)
        links, points, normals, rows = (np.concatenate(b) for b in zip(*blocks, strict=True))
        out = np.zeros((n + k * (1 + len(self.ahead_s)), n), np.float32)
        if len(rows):
            J = link_point_jacobians(q, links, points, segs)
            N = jacobian_terms(J[0], 0.0, 0.0).N
            u = null_space_pushes(J[1:], N, normals) * (2.0 * PUSH_DAMPING_M)
            out[rows] = np.clip(u, -1.0, 1.0)  # within by construction, clipped against rounding
        np.clip(approach, -OBS_SPEED_BOUND_M_S, OBS_SPEED_BOUND_M_S, out=approach)
        keys = {
            "link_push_direction": out[:n].reshape(-1),
            "part_push_direction": out[n : n + k].reshape(-1),
            "part_approach_speed_m_s": approach,
        }
        if self.ahead_s:
            keys["part_ahead_push_direction"] = out[n + k :].reshape(-1)
            keys["part_ahead_distance_m"] = np.clip(ahead_d, -self.radius_m, self.radius_m).astype(np.float32)
        return keys

    def _ahead(self, segs, geo, velocity, blocks) -> np.ndarray:
        """The look-ahead pushes of the observed parts (``geo``'s capsules moving at ``velocity``): a block appended
        to ``blocks`` (rows after the parts' own, part j and time a at ``n + k + j A + a``); returns the distances
        (k A), the radius where there is no part."""
        n, k, A = ur5.N_JOINTS, self.count, len(self.ahead_s)
        tau = np.asarray(self.ahead_s)
        c = (geo.centre_m[:, None, :] + velocity[:, None, :] * tau[None, :, None]).reshape(-1, 3)  # (m A, 3)
        arm, on_arm, on_part, gap = nearest_arm_capsules(segs, c, np.repeat(geo.half_m, A, axis=0))
        out = np.full(k * A, self.radius_m, np.float32)
        out[: len(gap)] = gap - CAPSULE_RADIUS_M[arm] - np.repeat(geo.radius_m, A)
        keep = gap > 1e-9
        normal = (on_arm[keep] - on_part[keep]) / gap[keep][:, None]
        blocks.append((CAPSULE_LINK[arm[keep]], on_arm[keep], normal, n + k + np.flatnonzero(keep)))
        return out


class PushDirectionObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Adds :data:`PUSH_KEYS` (and with ``ahead_s``, :data:`AHEAD_KEYS`) to an avnsi-gym env's Dict observation (its
    parts: the env's ``observe_parts``)."""

    def __init__(self, env: gym.Env, ahead_s: Sequence[float] = ()):
        gym.utils.RecordConstructorArgs.__init__(self, ahead_s=list(ahead_s))
        gym.ObservationWrapper.__init__(self, env)
        base = env.unwrapped
        if not isinstance(env.observation_space, spaces.Dict) or "q" not in env.observation_space.spaces:
            raise ValueError("PushDirectionObservation needs the env's state observation (observation_mode='state')")
        self.push = PushDirections(base.observe_parts, base.observe_parts_radius_m, ahead_s, base.nearest_parts)
        self.observation_space = spaces.Dict({**env.observation_space.spaces, **self.push.space()})

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {**observation, **self.push(self.env)}


def direction_slices(obs_space: spaces.Dict) -> list[tuple[int, int]]:
    """Where the push directions lie in ``spaces.flatten(obs_space, obs)``: per direction key present, (offset,
    number of 6-vectors); ValueError if there are none."""
    out, offset = [], 0
    for key, sub in obs_space.spaces.items():
        size = spaces.flatdim(sub)
        if key in DIRECTION_KEYS and size:
            out.append((offset, size // ur5.N_JOINTS))
        offset += size
    if not out:
        raise ValueError(f"the observation has no push directions (keys {', '.join(PUSH_KEYS[:2])})")
    return out


#: per push, the raw observation values the shared push profile of a ``PushWeightPolicy`` reads: the distance to what
#: is pushed away from [m], its approach speed [m/s] (0 for a link's nearest obstacle point) and 1 for a part's push
PROFILE_FEATURES = ("distance_m", "approach_speed_m_s", "is_part")
#: :func:`profile_index`'s entries for the constants 0 and 1 (not observation values)
PROFILE_ZERO, PROFILE_ONE = -1, -2


def profile_index(obs_space: spaces.Dict) -> list[list[int]]:
    """Per push direction, in :func:`direction_slices`' order, where its :data:`PROFILE_FEATURES` lie in
    ``spaces.flatten(obs_space, obs)`` (:data:`PROFILE_ZERO` / :data:`PROFILE_ONE` for a constant): a link's push
    reads ``link_obstacle_distance_m``, a part's ``part_distance_m`` and ``part_approach_speed_m_s``. ValueError if a
    key it needs is missing."""
    if AHEAD_KEYS[0] in obs_space.spaces:
        raise ValueError("the push profile does not take look-ahead push directions (ahead_s)")
    offsets, offset = {}, 0
    for key, sub in obs_space.spaces.items():
        offsets[key] = offset
        offset += spaces.flatdim(sub)
    rows: list[list[int]] = []
    for key, sub in obs_space.spaces.items():  # direction_slices' order
        count = spaces.flatdim(sub) // ur5.N_JOINTS if key in PUSH_KEYS[:2] else 0
        if not count:
            continue
        needs = ("link_obstacle_distance_m",) if key == "link_push_direction" else ("part_distance_m", PUSH_KEYS[2])
        missing = [k for k in needs if k not in offsets]
        if missing:
            raise ValueError(f"the push profile of {key!r} needs the observation key(s) {', '.join(missing)}")
        for i in range(count):
            if key == "link_push_direction":
                rows.append([offsets[needs[0]] + i, PROFILE_ZERO, PROFILE_ZERO])
            else:
                rows.append([offsets[needs[0]] + i, offsets[needs[1]] + i, PROFILE_ONE])
    if not rows:
        raise ValueError(f"the observation has no push directions (keys {', '.join(PUSH_KEYS[:2])})")
    return rows
