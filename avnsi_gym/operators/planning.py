"""Null-space path planning around moving obstacles: pure numpy/scipy, no PyBullet.

While the image task holds the flange point r, the arm can only move along the self-motion manifold
``{q : fk(q) = r}`` (3-dim: the flange axis direction, 2 dims, and the rotation about it, which moves
nothing but wrist 3). :func:`plan_null_space_path` samples that manifold with the closed-form UR5 IK
(:func:`avnsi_gym.robot.ur5.ik_axis` over a Fibonacci sphere of flange axes, every branch), and searches a
time-expanded graph over the samples for a path from the present posture that keeps every link at least a
margin away from obstacles whose motion over the horizon is given (e.g. extrapolated at their present
velocity), moving no joint faster than a speed limit. Margins are tried largest first; among the paths
at the largest feasible margin it returns the one of least joint travel, ending near a goal posture.

**Arm model** (:mod:`avnsi_gym.robot.capsules`). Each moving link is two capsules that contain the URDF's cylinders
(:data:`avnsi_gym.robot.ur5.LINK_HOUSING_M`, :data:`~avnsi_gym.robot.ur5.LINK_TUBE_RADIUS_M`): the joint housing
(its axis segment, of the housing's length) and the tube between the link's joint origin and the next.
A capsule contains its cylinder, so the model's clearance is never larger than PyBullet's (it is smaller
by at most a housing radius, near a housing's end). Obstacles are capsules too (a sphere is a capsule of
zero length). Samples whose links three or more apart come closer than ``self_margin_m``, or whose
links below the shoulder reach under the bench top (z = 0), are dropped.

**Time graph.** Time is cut into steps of ``step_s``; a sample is *free* in a step when its clearance at
every obstacle sample time inside the step (every ``sample_s``), less half the largest distance an obstacle
moves between two samples, is at least the margin; the arm may move
from sample i to j in one step when both are free in it and no joint differs by more than
``v_max_rad_s * step_s`` (Chebyshev distance on the wrapped angles, joint 6 ignored). The plan's
waypoints are the samples at the step boundaries, joined linearly in joint space.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from avnsi_gym.robot import ur5
from avnsi_gym.robot.capsules import (
    CAPSULE_RADIUS_M,
    SELF_CAPSULE_PAIRS,
    arm_capsules,
    dot3,
    segment_closest_points,
)

#: capsule pairs measured at a time by :func:`capsule_clearance_m`
_PAIR_BLOCK = 16384

#: the capsule model's clearance is at most this far below PyBullet's [m]: a capsule is its cylinder with
#: hemispherical caps of the same radius, the largest a housing's 0.06 m
CAPSULE_EXCESS_M = float(CAPSULE_RADIUS_M.max())

#: the moving-r search links each sample to this many nearest samples of the next step boundary (within reach)
MOVING_R_NEIGHBOURS = 32

#: ``(track, q_rad, sample) -> clearance_m``: the true clearance [m] (m,) of the postures ``q_rad`` (m, 6) to the
#: obstacle of ``tracks[track]`` at its sample times ``sample`` (m,) (indices into the tracks' S samples)
ExactClearance = Callable[[int, np.ndarray, np.ndarray], np.ndarray]


def wrap_rad(x: np.ndarray) -> np.ndarray:
    """Angles wrapped into [-pi, pi)."""
    return (np.asarray(x) + np.pi) % ur5.TWO_PI - np.pi


def segment_distance(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distance between segments [p1, q1] and [p2, q2] (arrays of points, last axis 3, broadcast) [m], between
    their closest points (:func:`avnsi_gym.robot.capsules.segment_closest_points`)."""
    c1, c2 = segment_closest_points(p1, q1, p2, q2)
    return np.linalg.norm(c1 - c2, axis=-1)


@dataclass(frozen=True)
class ArmBounds:
    """What :func:`capsule_clearance_m` culls with on the arm's side, per arm capsule k (arrays contiguous, (N, 3)
    unless said): the axis start and vector, the axis midpoint, its squared norm (N,), and the longest half-axis
    over the postures [m]. One search computes them once for all its obstacles and samples."""

    ends: np.ndarray  #: (N, 12, 2, 3), the capsules' axis ends
    start: tuple[np.ndarray, ...]
    axis: tuple[np.ndarray, ...]
    middle: tuple[np.ndarray, ...]
    middle_sq: tuple[np.ndarray, ...]
    half_max_m: tuple[float, ...]

    @classmethod
    def of(cls, segs: np.ndarray) -> ArmBounds:
        p0, seg = segs[:, :, 0], segs[:, :, 1] - segs[:, :, 0]
        mid, half = p0 + 0.5 * seg, 0.5 * np.sqrt(np.einsum("nkj,nkj->nk", seg, seg))
        ks = range(segs.shape[1])
        middle = tuple(np.ascontiguousarray(mid[:, k]) for k in ks)
        return cls(
            segs,
            tuple(np.ascontiguousarray(p0[:, k]) for k in ks),
            tuple(np.ascontiguousarray(seg[:, k]) for k in ks),
            middle,
            tuple(np.einsum("nj,nj->n", m, m) for m in middle),
            tuple(float(half[:, k].max()) for k in ks),
        )


def capsule_clearance_m(
    segs: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    radius_m: float,
    cap_m: float | None = None,
    arm: ArmBounds | None = None,
) -> np.ndarray:
    """Per posture and obstacle sample, the arm's clearance [m] to a capsule obstacle (axis a-b, radius).

    ``segs``: (N, 12, 2, 3) from :func:`arm_capsules`; ``a``, ``b``: (S, 3) obstacle axis ends at S sample
    times. Returns (N, S): the minimum over the 12 arm capsules of the surface distance (negative: overlap).
    With ``cap_m``, clearances above it may be reported as ``cap_m``: only the capsule pairs whose bounding
    spheres come within ``cap_m`` are measured exactly (most of a long horizon is far from most of the arm).
    ``arm``: :class:`ArmBounds` of ``segs`` computed before (else here).
    """
    if cap_m is None:
        d = segment_distance(segs[:, None, :, 0], segs[:, None, :, 1], a[None, :, None], b[None, :, None])
        return (d - CAPSULE_RADIUS_M - radius_m).min(axis=2)
    arm = ArmBounds.of(segs) if arm is None else arm
    n, n_s = segs.shape[0], a.shape[0]
    m_obs, h_obs = 0.5 * (a + b), 0.5 * np.linalg.norm(b - a, axis=-1)
    out = np.full((n, n_s), float(cap_m))
    sq_obs = np.einsum("sj,sj->s", m_obs, m_obs)
    for k in range(segs.shape[1]):
        # first the capsule's bounding sphere against each obstacle sample's, as one matrix product:
        # |m_arm - m_obs|^2 = |m_arm|^2 + |m_obs|^2 - 2 m_arm . m_obs, cut at the sum of both half-axes, both radii and
        # the cap (with 1e-6 m to spare for the expansion's rounding); most pairs end here
        r_k, p0_k, seg_k = float(CAPSULE_RADIUS_M[k]), arm.start[k], arm.axis[k]
        reach = arm.half_max_m[k] + r_k + h_obs + radius_m + cap_m + 1e-6  # (S,)
        d2 = arm.middle_sq[k][:, None] + sq_obs[None] - 2.0 * (arm.middle[k] @ m_obs.T)
        cand_n, cand_s = np.nonzero(d2 < reach[None] ** 2)
        # then, block by block (arrays that stay in cache cost a third of whole ones), a lower bound on the surface
        # distance of the pairs left: the distance from the obstacle's axis midpoint to the capsule's axis, less half
        # the obstacle's axis and both radii; the pairs below the cap are measured exactly
        for i0 in range(0, cand_n.size, _PAIR_BLOCK):
            bn, bs = cand_n[i0 : i0 + _PAIR_BLOCK], cand_s[i0 : i0 + _PAIR_BLOCK]
            rel, sg = m_obs[bs] - p0_k[bn], seg_k[bn]
            along = np.clip(dot3(rel, sg) / np.maximum(dot3(sg, sg), 1e-18), 0.0, 1.0)
            lower = np.linalg.norm(rel - along[:, None] * sg, axis=-1) - h_obs[bs] - r_k - radius_m
            near = lower < cap_m
            if near.any():
                nn, ss = bn[near], bs[near]
                ends = arm.ends[nn, k]
                d = segment_distance(ends[:, 0], ends[:, 1], a[ss], b[ss]) - r_k - radius_m
                np.minimum.at(out, (nn, ss), np.minimum(d, cap_m))
    return out


def self_clearance_m(segs: np.ndarray) -> np.ndarray:
    """(N,) smallest surface distance [m] between arm capsules on links three or more apart."""
    i, j = SELF_CAPSULE_PAIRS[:, 0], SELF_CAPSULE_PAIRS[:, 1]
    d = segment_distance(segs[:, i, 0], segs[:, i, 1], segs[:, j, 0], segs[:, j, 1])
    return (d - CAPSULE_RADIUS_M[i] - CAPSULE_RADIUS_M[j]).min(axis=1)


@dataclass(frozen=True)
class CapsuleTrack:
    """An obstacle over the planning horizon: its axis ends ``a_m``, ``b_m`` (S, 3) at the sample times, radius."""

    a_m: np.ndarray
    b_m: np.ndarray
    radius_m: float

    @classmethod
    def extrapolated(
        cls, position_m: np.ndarray, velocity_m_s: np.ndarray, half_axis_m: np.ndarray, radius_m: float, t_s: np.ndarray
    ) -> CapsuleTrack:
        """Moving at constant velocity: centre ``position_m + velocity_m_s t`` at the times ``t_s`` (S,) from now;
        axis ends at the centre +- ``half_axis_m`` (zero for a sphere)."""
        t = np.asarray(t_s, float)[:, None]
        c = np.asarray(position_m, float)[None] + t * np.asarray(velocity_m_s, float)[None]
        h = np.asarray(half_axis_m, float)[None]
        return cls(c - h, c + h, float(radius_m))


def oracle_tracks(obstacles: Sequence[Any], ts: np.ndarray) -> list[CapsuleTrack]:
    """Every obstacle's true bounding capsule (``capsule_m(t)``: exact for turning parts too) at the times ``ts``:
    the true future, for privileged operators and bounds (a person's surrogate never reads it)."""
    tracks = []
    for o in obstacles:
        poses = [o.capsule_m(float(t)) for t in ts] if o.moving else [o.capsule_m(float(ts[0]))] * len(ts)
        centre = np.array([c for c, _, _ in poses], dtype=float)
        half = np.array([h for _, h, _ in poses], dtype=float)
        tracks.append(CapsuleTrack(centre - half, centre + half, float(poses[0][2])))
    return tracks


@dataclass
class NullSpacePlan:
    """Joint-space waypoints ``q_rad`` (K, 6) at absolute times ``t_s`` (K,), joined linearly."""

    t_s: np.ndarray
    q_rad: np.ndarray
    margin_m: float  #: the clearance margin the search met (arm capsule model)
    info: dict[str, Any]

    def reference(self, t_s: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(q_ref, q_dot_ref, done)`` at time ``t_s``: the linear interpolation and its slope [rad/s]; after the
        last waypoint, that waypoint, zero and True."""
        ts = self.t_s
        if t_s >= ts[-1]:
            return self.q_rad[-1].copy(), np.zeros(ur5.N_JOINTS), True
        k = max(int(np.searchsorted(ts, t_s, side="right")) - 1, 0)
        dt = ts[k + 1] - ts[k]
        v = (self.q_rad[k + 1] - self.q_rad[k]) / dt
        return self.q_rad[k] + (t_s - ts[k]) * v, v, False


def self_motion_samples(
    r_m: np.ndarray, q_now: np.ndarray, n_directions: int, self_margin_m: float = 0.01
) -> np.ndarray:
    """Postures with flange origin ``r_m``: row 0 is ``q_now`` (wrapped), then the IK solutions for ``n_directions``
    flange axes (every branch) with joint 6 set to ``q_now``'s, without self-collision (capsule model, links three
    or more apart at least ``self_margin_m`` apart) and above the bench top (links 2..6). Angles in [-pi, pi)."""
    q_now = np.asarray(q_now, dtype=float)
    Q = ur5.ik_axis(np.asarray(r_m, float), ur5.fibonacci_sphere(n_directions))
    Q = Q[np.linalg.norm(ur5.fk_dh(Q) - np.asarray(r_m)[None], axis=1) < 1e-6]
    Q[:, 5] = wrap_rad(q_now[5])
    segs = arm_capsules(Q)
    low = (segs[:, 2:, :, 2].min(axis=2) - CAPSULE_RADIUS_M[2:]).min(axis=1)
    keep = (self_clearance_m(segs) > self_margin_m) & (low > 0.0)
    return np.concatenate([wrap_rad(q_now)[None], Q[keep]], 0)


def plan_null_space_path(
    q_now: np.ndarray,
    r_m: np.ndarray,
    t_now_s: float,
    tracks: list[CapsuleTrack],
    sample_s: float,
    *,
    v_max_rad_s: float,
    step_s: float = 0.5,
    n_directions: int = 1500,
    margins_m: tuple[float, ...] = (0.12, 0.09, 0.06, 0.04, 0.02, 0.0),
    q_goal: np.ndarray | None = None,
    goal_weight: float = 2.0,
    self_margin_m: float = 0.01,
    from_any_sample: bool = False,
    exact_clearance_m: ExactClearance | None = None,
    motion_slack: bool = True,
) -> NullSpacePlan | None:
    """The path of least joint travel that keeps the largest feasible margin from the obstacle ``tracks``.

    ``tracks`` hold the obstacles at the times ``t_now_s + k sample_s`` (k = 0 .. S-1, the same S for every
    track); the horizon is (S-1) ``sample_s``. The path starts at ``q_now`` and, among the feasible end points,
    ends at the one minimising travel + ``goal_weight`` x the L1 distance to ``q_goal`` (default ``q_now``).
    Returns None when no path exists even at the smallest margin (the arm cannot keep clear over the horizon).
    ``from_any_sample``: the path may start at any manifold sample (not only ``q_now``): whether *some* posture
    of r at ``t_now_s`` leads to a path (for bounds on what any operator can do, whatever it did before).
    ``exact_clearance_m``: the true clearance of postures to one track (:data:`ExactClearance`, e.g. the
    simulator's own link geometry); it replaces the capsule model's wherever that is below the smallest margin
    plus the motion slack (the only entries that can block a path at that margin) but within
    :data:`CAPSULE_EXCESS_M` of it. ``motion_slack``: False
    when the sample times are the only ones that count (an oracle sampling at the env's ticks, where the env checks
    for collision): no clearance is kept for the obstacles' motion between samples.
    """
    tic = time.perf_counter()
    q_now = np.asarray(q_now, dtype=float)
    per, n_steps = _check_tracks(tracks, sample_s, step_s)
    Q = self_motion_samples(r_m, q_now, n_directions, self_margin_m)
    cap_m = max(margins_m) + 0.05
    exact = None if exact_clearance_m is None else (exact_clearance_m, Q, min(margins_m))
    step_clear = _step_clearances(arm_capsules(Q), tracks, per, n_steps, cap_m, exact, motion_slack)
    graph = _StepGraph.within_reach(Q, v_max_rad_s * step_s)
    found = _search(graph, step_clear, margins_m, from_any_sample)
    if found is None:
        return None
    margin, free, history = found
    goal = q_now if q_goal is None else np.asarray(q_goal, dtype=float)
    j = int(np.argmin(history[-1] + goal_weight * np.abs(wrap_rad(Q[:, :5] - goal[None, :5])).sum(1)))
    path = graph.backtrack(j, free, history)
    q_ref = [q_now.copy() if path[0] == 0 else Q[path[0]].copy()]
    for i, k in zip(path, path[1:], strict=False):
        dq = wrap_rad(Q[k] - Q[i])
        dq[5] = 0.0
        q_ref.append(q_ref[-1] + dq)
    info = {
        "samples": int(len(Q)),
        "margin_m": float(margin),
        "path_clearance_m": float(min(step_clear[p, k] for k, p in enumerate(path[:-1]))),
        "plan_s": time.perf_counter() - tic,
    }
    return NullSpacePlan(t_now_s + step_s * np.arange(len(q_ref)), np.array(q_ref), float(margin), info)


def _check_tracks(tracks: list[CapsuleTrack], sample_s: float, step_s: float) -> tuple[int, int]:
    """Obstacle samples per planning step and the number of steps; ValueError on tracks that do not fit."""
    if not tracks:
        raise ValueError("plan_null_space_path needs at least one obstacle track")
    n_samples = tracks[0].a_m.shape[0]
    if any(tr.a_m.shape != (n_samples, 3) or tr.b_m.shape != (n_samples, 3) for tr in tracks):
        raise ValueError("every track needs (S, 3) axis ends for the same S sample times")
    per = int(round(step_s / sample_s))
    if per < 1 or abs(per * sample_s - step_s) > 1e-9:
        raise ValueError(f"step_s ({step_s} s) must be a whole multiple of sample_s ({sample_s} s)")
    n_steps = (n_samples - 1) // per
    if n_steps < 1:
        raise ValueError("the tracks are shorter than one planning step")
    return per, n_steps


def _step_clearances(
    segs: np.ndarray,
    tracks: list[CapsuleTrack],
    per: int,
    n_steps: int,
    cap_m: float,
    exact: tuple[ExactClearance, np.ndarray, float] | None = None,
    motion_slack: bool = True,
) -> np.ndarray:
    """(n, n_steps): each sample's least clearance to every track over each step, less the motion slack [m]
    (clearances above ``cap_m`` need not be exact). ``motion_slack``: False when the samples are the only times that
    count (the env's own ticks).

    ``exact``: (the true clearance, the samples' postures, the smallest margin). The capsule model's clearances
    mark the (sample, step) pairs that are blocked for sure: below the margin by more than :data:`CAPSULE_EXCESS_M`
    somewhere in the step. For the pairs left, every capsule clearance between that bound and the margin plus the
    slack is replaced by the true one."""
    slack = 0.0
    if motion_slack:  # between two samples an obstacle moves at most half its sample spacing closer to any point
        slack = max(0.5 * float(np.linalg.norm(np.diff(0.5 * (t.a_m + t.b_m), axis=0), axis=1).max()) for t in tracks)
    arm = ArmBounds.of(segs)  # the arm's side of the culling, once for every track and chunk
    shape = (len(segs), tracks[0].a_m.shape[0])

    def per_step(C: np.ndarray) -> np.ndarray:
        return np.stack([C[:, k * per : (k + 1) * per + 1].min(axis=1) for k in range(n_steps)], 1) - slack

    if exact is None:  # one track's clearances at a time
        return per_step(_least_over_tracks(_track_clearances(segs, tracks, cap_m, arm), shape))
    by_track = list(_track_clearances(segs, tracks, cap_m, arm))  # kept: the true clearance refines them in place
    measure, Q, margin_m = exact
    open_step = per_step(_least_over_tracks(by_track, shape)) >= margin_m - CAPSULE_EXCESS_M
    wanted = np.zeros(shape, dtype=bool)  # the samples of the steps not blocked for sure (a boundary is in two)
    for k in range(n_steps):
        wanted[:, k * per : (k + 1) * per + 1] |= open_step[:, k : k + 1]
    lo, hi = margin_m - CAPSULE_EXCESS_M, margin_m + slack
    for index, (clear, poses, _) in enumerate(by_track):
        # a pose held over several samples is wanted if one of them is
        rows, cols = np.nonzero((clear >= lo) & (clear < hi) & np.logical_or.reduceat(wanted, poses, axis=1))
        if rows.size:
            clear[rows, cols] = measure(index, Q[rows], poses[cols])
    return per_step(_least_over_tracks(by_track, shape))


def _track_clearances(
    segs: np.ndarray, tracks: list[CapsuleTrack], cap_m: float, arm: ArmBounds
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Per track, the capsule model's clearance [m] of each sample to each of the track's distinct poses (above
    ``cap_m`` not exact): (n, P) clearances, the P poses' first sample indices, and each sample's pose index (S,)."""
    n = len(segs)
    chunk = max(1, 200_000 // max(n, 1))
    for tr in tracks:
        # an obstacle that holds still between samples (a person between moves) is measured once per pose
        new_pose = np.r_[True, np.any(tr.a_m[1:] != tr.a_m[:-1], axis=1) | np.any(tr.b_m[1:] != tr.b_m[:-1], axis=1)]
        poses, pose_of = np.flatnonzero(new_pose), np.cumsum(new_pose) - 1
        clear = np.empty((n, len(poses)))
        for s0 in range(0, len(poses), chunk):
            sl = poses[s0 : s0 + chunk]
            clear[:, s0 : s0 + len(sl)] = capsule_clearance_m(segs, tr.a_m[sl], tr.b_m[sl], tr.radius_m, cap_m, arm)
        yield clear, poses, pose_of


def _least_over_tracks(
    by_track: Iterable[tuple[np.ndarray, np.ndarray, np.ndarray]], shape: tuple[int, int]
) -> np.ndarray:
    """(n, S): each sample's least clearance over the tracks of :func:`_track_clearances` at each sample time [m]."""
    C = np.full(shape, np.inf)
    for clear, _, pose_of in by_track:
        np.minimum(C, clear[:, pose_of], out=C)
    return C


@dataclass(frozen=True)
class _StepGraph:
    """Moves between manifold samples within one step's reach (both directions) and staying put, sorted by
    destination, with their joint travel [rad]."""

    src: np.ndarray
    dst: np.ndarray
    travel: np.ndarray
    starts: np.ndarray  #: first edge of each destination
    heads: np.ndarray  #: the destination of each run of edges

    @classmethod
    def within_reach(cls, Q: np.ndarray, reach_rad: float) -> _StepGraph:
        n = len(Q)
        tree = cKDTree(np.mod(Q[:, :5], ur5.TWO_PI), boxsize=ur5.TWO_PI)
        pairs = tree.query_pairs(reach_rad, p=np.inf, output_type="ndarray").reshape(-1, 2)
        src = np.concatenate([pairs[:, 0], pairs[:, 1], np.arange(n)])
        dst = np.concatenate([pairs[:, 1], pairs[:, 0], np.arange(n)])
        order = np.argsort(dst, kind="stable")
        src, dst = src[order], dst[order]
        travel = np.abs(wrap_rad(Q[src, :5] - Q[dst, :5])).sum(1)
        starts = np.flatnonzero(np.r_[True, dst[1:] != dst[:-1]])
        return cls(src, dst, travel, starts, dst[starts])

    def relax(self, cost: np.ndarray, free_k: np.ndarray) -> np.ndarray:
        """Least travel to each sample after one more step in which ``free_k`` samples are free."""
        cand = np.where(free_k[self.src], cost[self.src] + self.travel, np.inf)
        new = np.full(len(cost), np.inf)
        new[self.heads] = np.minimum.reduceat(cand, self.starts)
        new[~free_k] = np.inf
        return new

    def backtrack(self, j: int, free: np.ndarray, history: list[np.ndarray]) -> list[int]:
        """The samples of the cheapest path ending at ``j``: back through the steps, the cheapest predecessor
        free in step k-1."""
        path = [j]
        for k in range(len(history) - 1, 0, -1):
            lo, hi = np.searchsorted(self.dst, j), np.searchsorted(self.dst, j, side="right")
            cands = self.src[lo:hi]
            j = int(cands[np.argmin(np.where(free[cands, k - 1], history[k - 1][cands] + self.travel[lo:hi], np.inf))])
            path.append(j)
        path.reverse()
        return path


def _search(
    graph: _StepGraph, step_clear: np.ndarray, margins_m: tuple[float, ...], from_any_sample: bool
) -> tuple[float, np.ndarray, list[np.ndarray]] | None:
    """The largest margin with a path through every step: (margin, free samples per step, cost per step)."""
    n, n_steps = step_clear.shape
    for margin in margins_m:
        free = step_clear >= margin
        cost = np.zeros(n) if from_any_sample else np.r_[0.0, np.full(n - 1, np.inf)]
        history = [cost]
        for k in range(n_steps):
            cost = graph.relax(cost, free[:, k])
            history.append(cost)
            if not np.isfinite(cost).any():
                break
        if np.isfinite(cost).any():
            return margin, free, history
    return None


class MovingRGraph:
    """The time-layered graph over the self-motion manifolds of a moving flange point, built once (samples and
    moves) and searched at any margins, with the capsule model or a true clearance.

    Each step boundary k has its own manifold samples (the IK of r_k over ``n_directions`` flange axes; boundary 0
    also ``q_now``). A sample is free at boundary k when it keeps the margin over the steps on both sides of it
    (the rule of the fixed-r graph, where a move in a step needs both ends free in the step). The arm may go from
    sample i at k to j at k + 1 when the part of the move that is not the task's own, ``q_j - q_i - J^+(q_i)
    (r_{k+1} - r_k)`` (J the flange's position Jacobian: the move d = 0 makes, to first order), moves no joint but 6
    by more than ``v_max_rad_s * step_s``, among j the :data:`MOVING_R_NEIGHBOURS` samples nearest to where d = 0
    leads (a sparser graph than the fixed-r search's, which links every pair within reach: a fast dodge may be
    missed); its cost is that part's L1 norm (the intent it takes). With r held (all ``r_m`` equal) this is the
    fixed-r search with per-boundary samples.
    """

    def __init__(
        self,
        q_now: np.ndarray,
        r_m: np.ndarray,
        tracks: list[CapsuleTrack],
        sample_s: float,
        *,
        v_max_rad_s: float,
        step_s: float = 0.5,
        n_directions: int = 1500,
        self_margin_m: float = 0.01,
    ):
        tic = time.perf_counter()
        q_now = np.asarray(q_now, dtype=float)
        r_m = np.asarray(r_m, dtype=float)
        self.per, self.n_steps = _check_tracks(tracks, sample_s, step_s)
        if r_m.shape != (self.n_steps + 1, 3) or not np.isfinite(r_m).all():
            raise ValueError(f"r_m must be finite, ({self.n_steps + 1}, 3) (one r per step boundary), got {r_m.shape}")
        self.tracks, self.step_s = tracks, float(step_s)
        self.layers = []
        for k in range(self.n_steps + 1):
            Q = self_motion_samples(r_m[k], q_now, n_directions, self_margin_m)
            self.layers.append(Q if k == 0 else Q[1:])
        reach = v_max_rad_s * step_s
        self.edges = [_layer_edges(self.layers[k], self.layers[k + 1], r_m[k + 1] - r_m[k], reach)
                      for k in range(self.n_steps)]  # fmt: skip
        self.build_s = time.perf_counter() - tic

    def clearances(
        self, cap_m: float, motion_slack: bool = True, exact: tuple[ExactClearance, float] | None = None
    ) -> list[np.ndarray]:
        """Per boundary, each sample's clearance over the steps on both sides [m] (``exact``: the true clearance and
        the margin it decides, as in :func:`_step_clearances`)."""
        per, n_steps, out = self.per, self.n_steps, []
        for k, Q in enumerate(self.layers):
            lo, hi = max(k - 1, 0) * per, min(k + 1, n_steps) * per  # the ticks of the steps on both sides
            window = [CapsuleTrack(t.a_m[lo : hi + 1], t.b_m[lo : hi + 1], t.radius_m) for t in self.tracks]
            ex = None if exact is None else (lambda i, q, s, lo=lo: exact[0](i, q, s + lo), Q, exact[1])
            out.append(_step_clearances(arm_capsules(Q), window, hi - lo, 1, cap_m, ex, motion_slack)[:, 0])
        return out

    def plan(
        self,
        t_now_s: float,
        margins_m: tuple[float, ...],
        *,
        from_any_sample: bool = False,
        motion_slack: bool = True,
        exact_clearance_m: ExactClearance | None = None,
    ) -> NullSpacePlan | None:
        """The path of least cost at the largest feasible margin of ``margins_m`` (None: none), from ``q_now``
        (or, ``from_any_sample``, any sample) at ``t_now_s``."""
        tic = time.perf_counter()
        exact = None if exact_clearance_m is None else (exact_clearance_m, min(margins_m))
        clears = self.clearances(max(margins_m) + 0.05, motion_slack, exact)
        layers, edges = self.layers, self.edges
        for margin in margins_m:
            free = [c >= margin for c in clears]
            cost = np.where(free[0], 0.0, np.inf)
            if not from_any_sample:  # only from q_now (row 0)
                cost[1:] = np.inf
            history = [cost]
            for k, (src, dst, travel) in enumerate(edges):
                nxt = np.full(len(layers[k + 1]), np.inf)
                ok = free[k][src] & free[k + 1][dst]
                np.minimum.at(nxt, dst[ok], cost[src[ok]] + travel[ok])
                cost = nxt
                history.append(cost)
                if not np.isfinite(cost).any():
                    break
            if np.isfinite(cost).any():
                break
        else:
            return None
        path = [int(np.argmin(cost))]
        for k in range(self.n_steps - 1, -1, -1):
            src, dst, travel = edges[k]
            into = (dst == path[-1]) & free[k][src]
            total = history[k][src[into]] + travel[into]
            path.append(int(src[into][np.argmin(total)]))
        path.reverse()
        q_ref = [layers[0][path[0]].copy()]
        for k in range(1, self.n_steps + 1):
            dq = wrap_rad(layers[k][path[k]] - layers[k - 1][path[k - 1]])
            dq[5] = 0.0
            q_ref.append(q_ref[-1] + dq)
        info = {
            "samples": int(sum(len(Q) for Q in layers)),
            "margin_m": float(margin),
            "path_clearance_m": float(min(clears[k][p] for k, p in enumerate(path))),
            "plan_s": self.build_s + time.perf_counter() - tic,
        }
        return NullSpacePlan(t_now_s + self.step_s * np.arange(self.n_steps + 1), np.array(q_ref), float(margin), info)


def _layer_edges(
    Q0: np.ndarray, Q1: np.ndarray, dr_m: np.ndarray, reach_rad: float, neighbours: int = MOVING_R_NEIGHBOURS
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The moves from samples ``Q0`` to the ``neighbours`` nearest of ``Q1`` whose part beyond the task's own
    first-order move ``J^+ dr`` stays within ``reach_rad`` on every joint but 6: (src, dst, that part's L1 norm
    [rad])."""
    frames = ur5.fk_dh_frames(Q0)
    J = ur5.position_jacobian_dh(Q0, frames)
    JJt = J @ J.transpose(0, 2, 1) + 1e-9 * np.eye(3)  # a touch of damping at singular postures
    task = np.einsum("nji,nj->ni", J, np.linalg.solve(JJt, np.broadcast_to(dr_m, (len(Q0), 3))[..., None])[..., 0])
    pred = np.mod(Q0[:, :5] + task[:, :5], ur5.TWO_PI)
    tree = cKDTree(np.mod(Q1[:, :5], ur5.TWO_PI), boxsize=ur5.TWO_PI)
    k = min(neighbours, len(Q1))
    dist, idx = tree.query(pred, k=k, p=np.inf, distance_upper_bound=reach_rad)
    dist, idx = dist.reshape(len(Q0), k), idx.reshape(len(Q0), k)
    src, col = np.nonzero(np.isfinite(dist))
    dst = idx[src, col]
    travel = np.abs(wrap_rad(Q1[dst, :5] - Q0[src, :5] - task[src, :5])).sum(1)
    return src.astype(np.int32), dst.astype(np.int32), travel
