"""One episode's oracle label: replay `none`, and if it collides, search a null-space path against the true future."""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from functools import partial
from typing import Any

import numpy as np

from avnsi_gym.operators import make_operator
from avnsi_gym.operators.planning import MovingRGraph, NullSpacePlan, oracle_tracks, plan_null_space_path

#: margins tried, largest first [m]; a path at >= 0 makes the episode avoidable, the negative ones say how far
MARGINS_M = (0.06, 0.04, 0.02, 0.0, -0.01, -0.02, -0.05, -0.1)
#: the summary also counts the episodes without a path even at -TOLERANCE_M: the capsule model's conservatism [m]
TOLERANCE_M = 0.02


@dataclass(frozen=True)
class BoundSettings:
    """What a label depends on besides the episode: where the search starts, the speed limit and the search sizes.

    ``speed_factor``: the speed limit is ``speed_factor * d_max / c_d`` (default sqrt(6): every motion an operator
    can command, see the package doc). The search is the planner's (:func:`plan_null_space_path`): ``n_directions``
    flange axes, steps of ``step_s``, obstacle samples every ``sample_s``, ``margins_m`` largest first.
    ``sample_s`` None (default): at the env's control ticks, the only times its collision rule looks at, so no
    clearance is kept for the obstacles' motion between samples (a given ``sample_s`` keeps it: half the largest
    distance an obstacle moves between two samples). ``exact_geometry``: when the capsule model finds no path at
    margin >= 0 that the env's geometry finds clear at every tick, search once more at margin 0 with the
    simulator's own link geometry (:class:`SimClearance`) wherever the capsules overlap.
    """

    start_s: float = 2.5
    speed_factor: float = math.sqrt(6.0)
    sample_s: float | None = None
    step_s: float = 0.5
    n_directions: int = 1500
    margins_m: tuple[float, ...] = MARGINS_M
    exact_geometry: bool = True

    def __post_init__(self) -> None:
        for name in ("start_s", "speed_factor", "sample_s", "step_s"):
            v = getattr(self, name)
            if name == "sample_s" and v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        if self.start_s < 0:
            raise ValueError(f"start_s must be >= 0 s, got {self.start_s}")
        if self.speed_factor <= 0 or self.step_s <= 0 or (self.sample_s is not None and self.sample_s <= 0):
            raise ValueError(
                f"speed_factor, step_s and sample_s must be positive, got {self.speed_factor}, {self.step_s}, "
                f"{self.sample_s}"
            )
        if self.sample_s is not None:
            check_step(self.step_s, self.sample_s, "sample_s")
        if not isinstance(self.exact_geometry, bool):
            raise ValueError(f"exact_geometry must be true or false, got {self.exact_geometry!r}")
        if isinstance(self.n_directions, bool) or not isinstance(self.n_directions, int) or self.n_directions < 1:
            raise ValueError(f"n_directions must be a positive integer, got {self.n_directions!r}")
        margins = tuple(float(m) for m in self.margins_m)
        if not margins or any(b >= a for a, b in zip(margins, margins[1:], strict=False)):
            raise ValueError(f"margins_m must be a non-empty, strictly decreasing list, got {self.margins_m!r}")
        object.__setattr__(self, "margins_m", margins)

    def identity(self) -> dict[str, Any]:
        """The settings as plain JSON values (part of the cache key)."""
        return {**asdict(self), "margins_m": list(self.margins_m)}


def check_step(step_s: float, sample_s: float, what: str) -> int:
    """Obstacle samples per planning step; ValueError unless ``step_s`` is a whole multiple of ``sample_s``."""
    per = step_s / sample_s
    if per < 1 - 1e-9 or abs(per - round(per)) > 1e-9:
        raise ValueError(f"step_s ({step_s} s) must be a whole multiple of {what} ({sample_s} s)")
    return int(round(per))


@dataclass
class Replay:
    """`none`'s episode, per tick after each step: time [s], q [rad], flange point r [m], whether in collision;
    the episode safety summary."""

    t_s: np.ndarray
    q_rad: np.ndarray
    r_m: np.ndarray
    in_collision: np.ndarray
    summary: dict[str, Any]

    @property
    def first_contact_s(self) -> float | None:
        """The time of `none`'s first tick in collision (None: it never collides)."""
        hits = np.flatnonzero(self.in_collision)
        return float(self.t_s[hits[0]]) if hits.size else None


def replay_none(env: Any, seed: int) -> Replay:
    """Run the `none` operator (d = 0) for one episode of ``env`` from ``reset(seed=seed)``."""
    u = env.unwrapped
    op = make_operator("none", env)
    obs, info = env.reset(seed=seed)
    op.reset(seed)
    t, q, r, coll = [], [], [], []
    while True:
        obs, _, terminated, truncated, info = env.step(op.act(obs, info))
        t.append(info["t_s"])
        q.append(np.asarray(info["q"], dtype=float))
        r.append(u.world.marker_position_m())
        coll.append(bool(info["in_collision"]))
        if terminated or truncated:
            break
    return Replay(np.asarray(t, float), np.asarray(q), np.asarray(r), np.asarray(coll, bool), u.episode_safety())


def speed_limit_rad_s(env: Any, settings: BoundSettings) -> float:
    """``speed_factor * d_max / c_d`` of ``env`` [rad/s]."""
    u = env.unwrapped
    return settings.speed_factor * float(u.d_max_rad_s) / float(u.controller_config.c_d)


class SimClearance:
    """The env's own clearance rule (``min_clearance_m``: PyBullet's closest points of the moving links) of postures
    to one obstacle at the oracle's sample times ``ts`` [s] -- an :data:`~avnsi_gym.operators.planning.ExactClearance`
    for :func:`plan_null_space_path` -- and of a whole plan to every obstacle at the env's ticks. It poses the env's
    world (robot and scripted obstacles), so use it only on an env whose episode is over."""

    def __init__(self, env: Any, ts: np.ndarray, radius_m: float = 0.3):
        u = env.unwrapped
        self.world, self.scene, self.ts, self.radius_m = u.world, u.scene, np.asarray(ts, float), float(radius_m)
        # the raw query (the hot loop: no SurfacePair objects), moving links only, as BulletWorld.closest_hits
        self._closest = partial(u.world.client.getClosestPoints, u.world.robot_id, distance=self.radius_m)
        self._links = frozenset(u.world.link_ids)

    def _min_clearance_m(self, q_rad: np.ndarray, bodies: list[int] | None = None) -> float:
        self.world.set_q(q_rad)
        links, worst = self._links, self.radius_m
        for body in self.world.obstacle_ids if bodies is None else bodies:
            for pt in self._closest(body):
                if pt[3] in links and pt[8] < worst:
                    worst = pt[8]
        return worst

    def __call__(self, track: int, q_rad: np.ndarray, sample: np.ndarray) -> np.ndarray:
        body = [self.scene.obstacles[track].body_id]
        out = np.empty(len(q_rad))
        for s in np.unique(sample):
            self.scene.move_obstacles(float(self.ts[s]))
            for i in np.flatnonzero(sample == s):
                out[i] = self._min_clearance_m(q_rad[i], body)
        return out

    def along(self, plan: NullSpacePlan, ticks_s: np.ndarray) -> float:
        """The least clearance [m] of ``plan`` (its joint-space interpolation) to every obstacle at ``ticks_s``."""
        worst = self.radius_m
        for t in ticks_s:
            self.scene.move_obstacles(float(t))
            worst = min(worst, self._min_clearance_m(plan.reference(float(t))[0]))
        return worst


def _search(env: Any, rec: Replay, settings: BoundSettings) -> dict[str, Any]:
    """The any-start path search from `none`'s flange point at ``start_s`` to the episode's end; a path found is
    checked at every tick with the env's own geometry."""
    k0 = int(np.searchsorted(rec.t_s, settings.start_s - 1e-9))
    if k0 >= len(rec.t_s) or rec.t_s[-1] - rec.t_s[k0] < settings.step_s:
        raise ValueError(
            f"start_s ({settings.start_s} s) leaves less than one planning step ({settings.step_s} s) before the "
            f"episode ends at {rec.t_s[-1]:.2f} s"
        )
    t0 = float(rec.t_s[k0])
    ticks = settings.sample_s is None  # sampled at the env's ticks: the only times its collision rule looks at
    sample_s = float(env.unwrapped.dt_s) if ticks else settings.sample_s
    if ticks:
        check_step(settings.step_s, sample_s, "the env's control tick")
    ts = t0 + np.arange(int(math.floor((rec.t_s[-1] - t0) / sample_s + 1e-9)) + 1) * sample_s
    tracks = oracle_tracks(env.unwrapped.obstacles, ts)
    search = {
        "v_max_rad_s": speed_limit_rad_s(env, settings), "step_s": settings.step_s,
        "n_directions": settings.n_directions, "from_any_sample": True, "motion_slack": not ticks,
    }  # fmt: skip
    boundaries = t0 + settings.step_s * np.arange((len(ts) - 1) // int(round(settings.step_s / sample_s)) + 1)
    task = env.unwrapped.task
    moving_r = any(np.any(task.target(float(t)) != task.target(t0)) for t in boundaries)
    if moving_r:  # the image target moves (Task 2's circle): r(t) of `none` at every step boundary
        r_at = np.stack([np.interp(boundaries, rec.t_s, rec.r_m[:, i]) for i in range(3)], 1)
        graph = MovingRGraph(rec.q_rad[k0], r_at, tracks, sample_s, v_max_rad_s=search["v_max_rad_s"],
                             step_s=settings.step_s, n_directions=settings.n_directions)  # fmt: skip
        plan_with = partial(graph.plan, t0, from_any_sample=True, motion_slack=not ticks)
    else:
        plan_with = partial(plan_null_space_path, rec.q_rad[k0], rec.r_m[k0], t0, tracks, sample_s, **search)
    plan = plan_with(margins_m=settings.margins_m)
    sim = SimClearance(env, ts)
    checked = rec.t_s[k0:]
    path, geometry = (plan, "capsule") if plan is not None and plan.margin_m >= 0.0 else (None, None)
    sim_clearance = None if path is None else sim.along(path, checked)
    if settings.exact_geometry and (sim_clearance is None or sim_clearance < 0.0):
        exact = plan_with(margins_m=(0.0,), exact_clearance_m=sim)
        if exact is not None:
            path, geometry, sim_clearance = exact, "pybullet", sim.along(exact, checked)
    return {
        "avoidable": sim_clearance is not None and sim_clearance >= 0.0,
        "geometry": geometry,
        "oracle_margin_m": None if plan is None else float(plan.margin_m),
        "path_clearance_m": None if plan is None else float(plan.info["path_clearance_m"]),
        "path_sim_clearance_m": sim_clearance,
        "r_drift_m": float(np.linalg.norm(rec.r_m[k0:] - rec.r_m[k0], axis=1).max()),
        "moving_r": moving_r,
    }


def label_episode(env: Any, seed: int, settings: BoundSettings) -> dict[str, Any]:
    """The oracle label of the episode of ``env`` reset with ``seed`` (see the package doc for the fields)."""
    tic = time.perf_counter()
    rec = replay_none(env, seed)
    first = rec.first_contact_s
    label: dict[str, Any] = {
        "none_collided": bool(rec.summary["collided"]),
        "first_contact_s": first,
        "assessed": True,
        "avoidable": True,
        "geometry": None,
        "oracle_margin_m": None,
        "path_clearance_m": None,
        "path_sim_clearance_m": None,
        "r_drift_m": None,
        "moving_r": None,
        "speed_limit_rad_s": speed_limit_rad_s(env, settings),
    }
    if label["none_collided"] and first is not None and first < settings.start_s:
        label.update(assessed=False, avoidable=None)  # the image task has not converged yet: not the search's case
    elif label["none_collided"]:
        label.update(_search(env, rec, settings))
    label["time_s"] = time.perf_counter() - tic
    return label
