"""The opt-in observation of the nearest parts (``observe_parts=k``): the k parts of people and scripted objects
nearest the arm within a radius, nearest first, padded to a fixed size (pure numpy, no sim query).

A part is every part of a person (a co-worker's segment, a scripted hand; moving or still, as its body region
matters) and every scripted object (a moving obstacle without a body region). Static objects are not: the per-link
clearance keys observe them already, and they do not move toward the arm. Loose obstacles are not either: their pose
is the dynamic sim's, not a script's (:attr:`avnsi_gym.scene.layout.Scene.watched`).

Geometry: the arm is its capsule model (:func:`avnsi_gym.robot.capsules.arm_capsules`, the model that contains the
URDF's cylinders, so its distance is never larger than the sim's), a part its true bounding capsule
(``ObstacleInstance.capsule_m``). A part's distance is the smallest surface distance between its capsule and one of
the arm's twelve (negative: they overlap). Its nearest point is the point of its surface on the line between the two
axes' closest points, toward the arm (the arm's axis point itself when that lies inside the part), and its velocity
is that material point's, exact (``ObstacleInstance.point_velocity_m_s``). Positions are relative to the robot
base, whose frame is the world's (the base stands at the origin, unrotated).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from avnsi_gym.envs.observation import OBS_SPEED_BOUND_M_S
from avnsi_gym.robot import ur5
from avnsi_gym.robot.capsules import CAPSULE_RADIUS_M, posture_capsules, segment_closest_points
from avnsi_gym.scene.scenarios import BODY_REGIONS, ObstacleInstance

#: the one-hot region of a part: the ISO/TS 15066 Annex A body regions, then "not a person" (a scripted object)
PART_REGIONS = (*BODY_REGIONS, "not_a_person")
#: default radius within which parts are observed [m]
DEFAULT_PARTS_RADIUS_M = 1.5
MAX_OBSERVED_PARTS = 64
MAX_PARTS_RADIUS_M = 10.0
#: a part's capsule radius is clipped to this: above any obstacle spec's bounding radius (a box's half extents are
#: at most 5 m each) [m]
PART_RADIUS_BOUND_M = 10.0
#: no point of the arm's capsule axes is farther from the base: every frame origin lies within the DH offsets' and
#: lengths' sum, a housing's axis within half its length of one [m]
ARM_AXIS_EXTENT_M = (
    float(np.abs(ur5.DH_A_M).sum() + np.abs(ur5.DH_D_M).sum()) + max(h[1] for h in ur5.LINK_HOUSING_M) / 2
)
#: the keys this observation adds, each 1-D (per part, part after part)
PART_KEYS = ("part_position_m", "part_velocity_m_s", "part_radius_m", "part_region", "part_distance_m", "part_mask")


def nearest_arm_capsules(
    segs: np.ndarray, centre_m: np.ndarray, half_m: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each part capsule axis ``centre_m`` +- ``half_m`` (P, 3), the arm capsule of ``segs`` (12, 2, 3) whose
    surface is nearest it: its index (P,), the closest points on the arm's and on the part's axes (P, 3) [m], and
    their distance (P,) [m] (the part's radius not subtracted)."""
    on_arm, on_part = segment_closest_points(
        segs[:, 0], segs[:, 1], (centre_m - half_m)[:, None], (centre_m + half_m)[:, None]
    )
    gap_vec = on_arm - on_part  # (P, 12, 3): from the part's axis to the arm's
    gap = np.sqrt((gap_vec * gap_vec).sum(-1))
    arm = (gap - CAPSULE_RADIUS_M).argmin(axis=1)
    rows = np.arange(len(centre_m))
    return arm, on_arm[rows, arm], on_part[rows, arm], gap[rows, arm]


@dataclass(frozen=True)
class NearestGeometry:
    """The observed parts of one tick (:meth:`NearestParts.geometry`), nearest first: per part its index in the
    candidates, distance [m], nearest surface point [m], that point's velocity [m/s] and radius [m]; its capsule axis
    (centre, half-axis) [m]; and the arm capsule nearest it, with the closest points on the two axes and their
    distance [m]."""

    order: np.ndarray
    distance_m: np.ndarray
    point_m: np.ndarray
    velocity_m_s: np.ndarray
    radius_m: np.ndarray
    centre_m: np.ndarray
    half_m: np.ndarray
    arm_capsule: np.ndarray
    on_arm_m: np.ndarray
    on_part_m: np.ndarray
    gap_m: np.ndarray


def check_observe_parts(count: Any, radius_m: Any, observation_mode: str) -> tuple[int, float]:
    """``observe_parts`` and ``observe_parts_radius_m`` (None: :data:`DEFAULT_PARTS_RADIUS_M`) as validated values;
    ValueError naming the keyword for anything else, or for a radius or parts in an observation without state."""
    if isinstance(count, bool) or not isinstance(count, numbers.Integral) or not 0 <= count <= MAX_OBSERVED_PARTS:
        raise ValueError(f"observe_parts must be an integer in [0, {MAX_OBSERVED_PARTS}] (0: off), got {count!r}")
    if radius_m is None:
        radius_m = DEFAULT_PARTS_RADIUS_M
    elif count == 0:
        raise ValueError("observe_parts_radius_m configures observe_parts > 0; it has no effect with observe_parts=0")
    if (
        isinstance(radius_m, bool)
        or not isinstance(radius_m, numbers.Real)
        or not math.isfinite(radius_m)
        or not 0.0 < radius_m <= MAX_PARTS_RADIUS_M
    ):
        raise ValueError(f"observe_parts_radius_m must be a number in (0, {MAX_PARTS_RADIUS_M:g}] m, got {radius_m!r}")
    if count and observation_mode == "pixels":
        raise ValueError("observe_parts adds state keys; it has no effect on observation_mode='pixels'")
    return int(count), float(radius_m)


class NearestParts:
    """The nearest parts' observation of one tick, and its spaces.

    Args:
        count: k, how many parts are observed (the keys' fixed size).
        radius_m: parts farther than this from the arm are not observed [m].
    """

    def __init__(self, count: int, radius_m: float):
        self.count = count
        self.radius_m = radius_m
        self.position_bound_m = ARM_AXIS_EXTENT_M + float(CAPSULE_RADIUS_M.max()) + radius_m
        self._regions: tuple[Sequence[ObstacleInstance] | None, np.ndarray] = (None, np.zeros(0, int))
        self.forget()

    def forget(self) -> None:
        """Drop the kept :meth:`geometry` result (a new episode)."""
        self._last: tuple[Any, float, np.ndarray, NearestGeometry] | None = None

    def space(self) -> dict[str, spaces.Box]:
        """The spaces of :data:`PART_KEYS` (float32, bounded)."""
        k, n, f = self.count, len(PART_REGIONS), np.float32
        p, v, R = self.position_bound_m, OBS_SPEED_BOUND_M_S, self.radius_m
        return {
            "part_position_m": spaces.Box(-p, p, (3 * k,), f),
            "part_velocity_m_s": spaces.Box(-v, v, (3 * k,), f),
            "part_radius_m": spaces.Box(0.0, PART_RADIUS_BOUND_M, (k,), f),
            "part_region": spaces.Box(0.0, 1.0, (n * k,), f),
            "part_distance_m": spaces.Box(-R, R, (k,), f),
            "part_mask": spaces.Box(0.0, 1.0, (k,), f),
        }

    def region_index(self, parts: Sequence[ObstacleInstance]) -> np.ndarray:
        """Per part, its index in :data:`PART_REGIONS` (rebuilt when the scene has rebuilt its parts)."""
        if self._regions[0] is not parts:
            last = len(PART_REGIONS) - 1
            index = [PART_REGIONS.index(o.body_part.region) if o.body_part is not None else last for o in parts]
            self._regions = (parts, np.array(index, dtype=int))
        return self._regions[1]

    def nearest(
        self, parts: Sequence[ObstacleInstance], t_s: float, q_rad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The observed parts at ``t_s`` with the arm at ``q_rad``: their indices in ``parts`` (nearest first, ties in
        ``parts``' order; at most k, none beyond the radius), and per one its distance [m], nearest point [m] and
        capsule radius [m] (:meth:`geometry`'s first four fields)."""
        g = self.geometry(parts, t_s, q_rad)
        return g.order, g.distance_m, g.point_m, g.radius_m

    def geometry(self, parts: Sequence[ObstacleInstance], t_s: float, q_rad: np.ndarray) -> NearestGeometry:
        """:meth:`nearest` with the arm's side of each observed part's distance (:class:`NearestGeometry`). The last
        result is kept and returned again for the same parts (the same list), time and posture, so the parts keys and
        the push directions of one tick search once."""
        last = self._last
        if last is None or last[0] is not parts or last[1] != t_s or not np.array_equal(last[2], q_rad):
            last = self._last = (parts, t_s, np.array(q_rad, dtype=float), self._search(parts, t_s, q_rad))
        return last[3]

    def _search(self, parts: Sequence[ObstacleInstance], t_s: float, q_rad: np.ndarray) -> NearestGeometry:
        caps = [o.capsule_m(t_s) for o in parts]
        centre, half = np.array([c[0] for c in caps]), np.array([c[1] for c in caps])
        radii = np.array([c[2] for c in caps])
        arm, on_arm, on_part, gap = nearest_arm_capsules(posture_capsules(q_rad), centre, half)
        dist = gap - CAPSULE_RADIUS_M[arm] - radii
        d, R = dist.tolist(), self.radius_m
        order = np.array([i for i in np.argsort(dist, kind="stable").tolist() if d[i] <= R][: self.count], dtype=int)
        r, g = radii[order], gap[order]
        step = np.minimum(r, g) / np.maximum(g, 1e-12)  # 0 where the axes meet: the axis point
        point = on_part[order] + step[:, None] * (on_arm[order] - on_part[order])
        velocity = np.zeros((len(order), 3))
        for j, (i, p) in enumerate(zip(order.tolist(), point, strict=True)):
            velocity[j] = parts[i].point_velocity_m_s(t_s, p)
        o = order
        return NearestGeometry(o, dist[o], point, velocity, r, centre[o], half[o], arm[o], on_arm[o], on_part[o], g)

    def __call__(self, parts: Sequence[ObstacleInstance], t_s: float, q_rad: np.ndarray) -> dict[str, np.ndarray]:
        """The keys of :data:`PART_KEYS` for the candidate ``parts`` (the scene's watched obstacles) at ``t_s`` with
        the arm at ``q_rad``; rows beyond the observed parts are zeros, with mask 0."""
        k, n = self.count, len(PART_REGIONS)
        position, velocity = np.zeros((k, 3), np.float32), np.zeros((k, 3), np.float32)
        radius, distance, mask = np.zeros(k, np.float32), np.zeros(k, np.float32), np.zeros(k, np.float32)
        region = np.zeros((k, n), np.float32)
        if parts:
            g = self.geometry(parts, t_s, q_rad)
            m = len(g.order)
            if m:
                velocity[:m], position[:m], radius[:m] = g.velocity_m_s, g.point_m, g.radius_m
                distance[:m], mask[:m] = g.distance_m, 1.0
                region[np.arange(m), self.region_index(parts)[g.order]] = 1.0
                b, v, R = self.position_bound_m, OBS_SPEED_BOUND_M_S, self.radius_m
                np.minimum(np.maximum(velocity, -v, out=velocity), v, out=velocity)
                np.maximum(distance, -R, out=distance)  # a deep overlap (never beyond R: the selection's)
                # within their bounds by construction (position_bound_m, the specs' sizes), clipped against rounding
                np.minimum(np.maximum(position, -b, out=position), b, out=position)
                np.minimum(radius, PART_RADIUS_BOUND_M, out=radius)
        return {
            "part_position_m": position.reshape(-1),
            "part_velocity_m_s": velocity.reshape(-1),
            "part_radius_m": radius,
            "part_region": region.reshape(-1),
            "part_distance_m": distance,
            "part_mask": mask,
        }
