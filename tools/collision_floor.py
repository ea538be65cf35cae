"""Lower bound on the collision rate any null-space operator can reach on a moving-obstacle scenario.

The image task holds the flange point r(t); the operator's intent d only moves the arm in the 3-dim null space of
the task Jacobian, so (up to the controller's null-space leak) r(t) is the same for every operator, and the `none`
operator (d = 0) reveals it. This tool replays `none` on every episode of ``--scenario`` at ``--split`` (reset seeds
from ``avnsi_gym.experiments.evaluate.episode_seed``, exactly as ``avnsi-gym evaluate --scenarios split:S --episodes
N --seed SEED`` draws them) and, for each tick where `none` is in collision, searches the postures q with fk(q) =
r(t) for one that is collision-free against the obstacles at their pose of that tick. An episode with a tick where
no such posture exists is in collision for *every* operator: the number k of those episodes over N is a floor on the
scenario's collision rate.

**Collision rule.** A posture is free when its minimum signed distance over the six moving links (shoulder ..
wrist 3) to the episode's obstacles is >= 0 -- the env's own rule (``in_collision = min_clearance_m < 0``), with the
same PyBullet geometry (a separate ``BulletWorld``).

**Search per tick** (colliding ticks deepest `none` penetration first; the episode stops at its first blocked tick):

1. analytic UR5 IK (up to 8 branches) for each tool-axis direction of a 2000-point Fibonacci sphere, plus 1000
   uniformly random q projected onto fk(q) = r by damped Newton (kept if |error| < 1e-3 m); ordered by a cheap key
   (largest minimum distance of the DH frame origins and link midpoints to the obstacle's axis segment first) and
   scanned with PyBullet for the first free one;
2. the same IK over an 8000-point sphere;
3. from the overall best and the 20 best postures of stage 2: gradient ascent of the minimum clearance projected
   into the null space of the position Jacobian and re-projected onto fk(q) = r (80 iterations at most).

A tick with no free posture after all three is *blocked*. The search is not a proof of non-existence; for capsule
and sphere obstacles each blocked tick also reports ``r_to_obstacle_m``, the signed distance from r to the
obstacle's surface: r is the centre of the flange face of wrist 3's collision cylinder, so a negative value means
every posture keeping r penetrates (a geometric certificate). The bound is per tick: it ignores joint speed limits
and continuity between ticks, so it is a lower bound, not an achievable rate.

**Pooling.** The table's ``split:heldout`` row pools the randomised scenarios' episodes (``moving_human`` and
``clutter``). `none` never collides on the held-out clutter, so the pooled floor is k / (N + N_clutter), e.g.
4 / (50 + 50) = 0.04; this tool prints k / N for the scenario it searched.

    python tools/collision_floor.py --scenario moving_human --split heldout --episodes 50 --seed 0 --out floor.json

``--episode-index I ...`` searches only those episodes. The random Newton samples of episode i come from
``numpy.random.default_rng([--search-seed, i])``, so a subset gives the same per-episode results as the full run.
Prints one line per colliding episode and a summary; with ``--out``, writes everything as JSON (atomically).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
from tqdm import tqdm  # noqa: E402

import avnsi_gym  # noqa: E402,F401  (registers the env IDs)
from avnsi_gym.experiments.evaluate import DEFAULT_ENV_ID, SPLIT_PREFIX, episode_seed, resolve_scenarios  # noqa: E402
from avnsi_gym.experiments.io import atomic_write_json  # noqa: E402
from avnsi_gym.operators import make_operator  # noqa: E402
from avnsi_gym.robot import ur5  # noqa: E402
from avnsi_gym.robot.ur5 import fibonacci_sphere, ik_axis  # noqa: E402,F401  (re-exported for the tests)
from avnsi_gym.sim import BulletWorld  # noqa: E402

LINKS = ("shoulder", "upper_arm", "forearm", "wrist1", "wrist2", "wrist3")
#: PyBullet closest-point query radius [m]; a link with nothing closer reports this distance
QUERY_RADIUS_M = 0.3
#: search sizes: stage-1 sphere, stage-2 sphere, random Newton samples, refinement starts
GRID, DENSE_GRID, N_RANDOM, N_REFINE = 2000, 8000, 1000, 20
SEARCH_SEED = 12345


# -- projection onto fk(q) = r (the closed-form IK and the batched FK are avnsi_gym.robot.ur5's) ---------------------


def newton_project(q: np.ndarray, r: np.ndarray, iters: int = 40, lam: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Damped-Newton projection of each row of ``q`` (N, 6) onto fk(q) = ``r``.

    Minimum-norm steps ``J^T (J J^T + lam I)^-1 e`` in a 0.5 rad trust region. Returns the projected q and the
    remaining position error |fk(q) - r| (N,) [m]; rows that did not converge keep a large error.
    """
    q = np.array(q, dtype=float)
    eye = lam * np.eye(3)[None]
    for _ in range(iters):
        frames = ur5.fk_dh_frames(q)
        p, J = frames[-1][:, :3, 3], ur5.position_jacobian_dh(q, frames)
        e = r[None, :] - p
        Jt = J.transpose(0, 2, 1)
        step = (Jt @ np.linalg.solve(J @ Jt + eye, e[:, :, None]))[:, :, 0]
        nrm = np.linalg.norm(step, axis=1, keepdims=True)
        step *= np.minimum(1.0, 0.5 / np.maximum(nrm, 1e-12))  # trust region 0.5 rad
        q += step
    return q, np.linalg.norm(ur5.fk_dh(q) - r[None, :], axis=1)


def ordering_key(Q: np.ndarray, segments: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Cheap clearance proxy (N,): minimum distance of the DH frame origins 1..6 and their midpoints to the obstacle
    axis segments ``(a, b)``. Postures are scanned largest first."""
    frames = ur5.fk_dh_frames(Q)
    P = np.stack([frames[i][:, :3, 3] for i in range(1, 7)], 1)
    P = np.concatenate([P, 0.5 * (P[:, 1:] + P[:, :-1])], 1)  # (N, 11, 3)
    best = np.full(Q.shape[0], np.inf)
    for a, b in segments:
        ab = b - a
        den = float(ab @ ab)
        s = np.clip(((P - a) @ ab) / den, 0.0, 1.0) if den > 0 else np.zeros(P.shape[:2])
        best = np.minimum(best, np.linalg.norm(P - (a + s[..., None] * ab), axis=2).min(1))
    return best


# -- PyBullet clearance of postures ------------------------------------------------------------------------------


class PostureChecker:
    """A separate ``BulletWorld`` holding one episode's obstacles; the env's link clearances of postures q."""

    def __init__(self, radius_m: float = QUERY_RADIUS_M):
        self.world = BulletWorld()
        self.radius_m = radius_m
        self.bodies: list[int] = []
        self.specs: list[Any] = []
        self._link_index = {link: i for i, link in enumerate(self.world.link_ids)}
        # the query BulletWorld.closest_points makes, bound once (BulletClient builds a partial per attribute access)
        # and without building SurfacePair arrays: this is the hot loop
        self._closest = self.world.client.getClosestPoints

    def set_obstacles(self, specs: list[Any]) -> None:
        """Replace the obstacles by those of ``specs`` (scenario ``ObstacleSpec`` objects)."""
        self.world.clear_obstacles()
        self.specs = list(specs)
        self.bodies = [self.world.add_obstacle_spec(s) for s in self.specs]

    def place(self, positions_m: np.ndarray, orientations_xyzw: np.ndarray | None = None) -> None:
        """Move obstacle i to ``positions_m[i]``, turned to ``orientations_xyzw[i]`` if given (a co-worker's
        segments turn as they move; without it the orientation is unchanged)."""
        if orientations_xyzw is None:
            for body, p in zip(self.bodies, positions_m, strict=True):
                self.world.move_obstacle(body, p)
            return
        for body, p, orn in zip(self.bodies, positions_m, orientations_xyzw, strict=True):
            self.world.set_obstacle_pose(body, p, orn, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def segments(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """Axis segment of each obstacle at its current pose (capsule, cylinder: along its z-axis; else its centre)."""
        out = []
        for body, spec in zip(self.bodies, self.specs, strict=True):
            pos, orn = self.world.client.getBasePositionAndOrientation(body)
            pos = np.asarray(pos)
            half = 0.5 * spec.length_m if spec.shape in ("capsule", "cylinder") else 0.0
            axis = np.asarray(self.world.client.getMatrixFromQuaternion(orn)).reshape(3, 3)[:, 2]
            out.append((pos - half * axis, pos + half * axis))
        return out

    def clearance(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        """Minimum signed distance of the six moving links at ``q`` and the per-link minima (6,) [m]; a link with no
        obstacle within the query radius reports the radius."""
        self.world.set_q(q)
        per = np.full(ur5.N_JOINTS, self.radius_m)
        robot, index = self.world.robot_id, self._link_index
        for body in self.bodies:
            for pt in self._closest(robot, body, self.radius_m):
                i = index.get(pt[3])
                if i is not None and pt[8] < per[i]:
                    per[i] = pt[8]
        return float(per.min()), per

    def first_free(self, Q: np.ndarray) -> tuple[int, np.ndarray]:
        """Scan the rows of ``Q`` in order: (index of the first free posture or -1, the minimum distances scanned)."""
        ds = np.empty(len(Q))
        for k, q in enumerate(Q):
            ds[k] = self.clearance(q)[0]
            if ds[k] >= 0.0:
                return k, ds[: k + 1]
        return -1, ds

    def refine(
        self, q: np.ndarray, r: np.ndarray, iters: int = 80, stop_at_zero: bool = True
    ) -> tuple[float, np.ndarray]:
        """Raise the minimum clearance of ``q`` while keeping fk(q) = ``r``; returns the best (distance, q) seen.

        The ascent direction is the soft-min-weighted (5 mm temperature, points within 2 cm of the minimum) sum of
        ``n^T J_p`` over the closest points (n from the obstacle toward the link, J_p the point's Jacobian),
        projected into the null space of the flange position Jacobian; each step is re-projected onto r by 8 Newton
        iterations and accepted if it keeps |fk - r| < 1e-4 m and increases the clearance (backtracking line search,
        step 0.05 rad growing x1.5 to 0.2 after a success, halved to 1e-3 on failure).
        """
        world = self.world
        q = np.array(q, dtype=float)
        best_d, _ = self.clearance(q)
        best_q = q.copy()
        step = 0.05
        for _ in range(iters):
            world.set_q(q)
            pts = world.closest_points(self.radius_m, self.bodies)
            if not pts:
                return self.radius_m, q
            dmin = min(p.distance_m for p in pts)
            g = np.zeros(ur5.N_JOINTS)
            for p in pts:
                if p.distance_m < dmin + 0.02:
                    w = math.exp(-(p.distance_m - dmin) / 0.005)
                    g += w * (p.normal @ world.link_point_jacobian(p.link, p.point_on_link_m))
            J = ur5.position_jacobian_dh(q)
            g = (np.eye(ur5.N_JOINTS) - np.linalg.pinv(J) @ J) @ g
            gn = float(np.linalg.norm(g))
            if gn < 1e-9:
                break
            improved = False
            while step > 1e-3:
                qn, err = newton_project((q + step * g / gn)[None], r, iters=8)
                qn = qn[0]
                dn, _ = self.clearance(qn)
                if err[0] < 1e-4 and dn > dmin:
                    q, improved = qn, True
                    step = min(step * 1.5, 0.2)
                    break
                step *= 0.5
            if not improved:
                break
            if dn > best_d:
                best_d, best_q = dn, q.copy()
            if stop_at_zero and best_d >= 0.0:
                break
        return best_d, best_q

    def close(self) -> None:
        self.world.close()


def r_to_obstacles_m(r: np.ndarray, checker: PostureChecker) -> float | None:
    """Signed distance from ``r`` to the nearest capsule or sphere obstacle surface (negative: r inside); None if the
    episode has no such obstacle."""
    out = None
    for (a, b), spec in zip(checker.segments(), checker.specs, strict=True):
        if spec.shape not in ("capsule", "sphere"):
            continue
        ab = b - a
        den = float(ab @ ab)
        s = min(max(float((r - a) @ ab) / den, 0.0), 1.0) if den > 0 else 0.0
        d = float(np.linalg.norm(r - (a + s * ab))) - spec.radius_m
        out = d if out is None else min(out, d)
    return out


def search_tick(
    checker: PostureChecker,
    r: np.ndarray,
    rng: np.random.Generator,
    *,
    grid: int = GRID,
    dense_grid: int = DENSE_GRID,
    n_random: int = N_RANDOM,
    n_refine: int = N_REFINE,
) -> dict[str, Any]:
    """Search a free posture with flange point ``r`` against the checker's obstacles as placed now.

    Returns ``free``, ``best_d`` (clearance of the free posture found, or the best one seen), ``n`` (postures
    checked), ``stage`` (``grid``, ``dense``, ``refine`` or ``exhausted``) and ``q``; a blocked tick adds
    ``per_link``, ``blocked`` (links in penetration) and ``r_err`` of its best posture. ``dense_grid = 0`` skips
    stage 2.
    """
    segments = checker.segments()
    n_checked = 0
    best_d, best_q = -np.inf, None
    top = np.empty((0, ur5.N_JOINTS))
    stages = [("grid", grid)] + ([("dense", dense_grid)] if dense_grid > 0 else [])
    for stage, m in stages:
        Q = ik_axis(r, fibonacci_sphere(m))
        if stage == "grid" and n_random > 0:
            Qr, err = newton_project(rng.uniform(-np.pi, np.pi, (n_random, ur5.N_JOINTS)), r)
            Q = np.concatenate([Q, Qr[err < 1e-3]], 0)
        Q = Q[np.argsort(-ordering_key(Q, segments))]
        idx, ds = checker.first_free(Q)
        n_checked += len(ds)
        if idx >= 0:
            return {"free": True, "best_d": float(ds[idx]), "n": n_checked, "stage": stage, "q": Q[idx].tolist()}
        j = int(np.argmax(ds))
        if ds[j] > best_d:
            best_d, best_q = float(ds[j]), Q[j]
        top = Q[np.argsort(-ds)[:n_refine]]
    for q in [best_q, *top]:  # refinement from the overall best and the best n_refine of the last stage
        d, qb = checker.refine(q, r)
        n_checked += 1
        if d > best_d:
            best_d, best_q = float(d), qb
        if d >= 0.0:
            return {"free": True, "best_d": float(d), "n": n_checked, "stage": "refine", "q": qb.tolist()}
    _, per = checker.clearance(best_q)
    r_err = float(np.linalg.norm(ur5.fk_dh(best_q) - r))
    return {
        "free": False,
        "best_d": best_d,
        "n": n_checked,
        "stage": "exhausted",
        "q": np.asarray(best_q).tolist(),
        "per_link": per.tolist(),
        "blocked": [LINKS[i] for i in range(ur5.N_JOINTS) if per[i] < 0.0],
        "r_err": r_err,
    }


# -- episodes -------------------------------------------------------------------------------------------------------


def replay_none(env: gym.Env, seed: int) -> dict[str, Any]:
    """Run the `none` operator for one episode; per tick (after each step) t, q, r, obstacle poses, the env's
    minimum clearance and collision flag, plus the obstacle specs and the episode safety summary."""
    u = env.unwrapped
    op = make_operator("none", env)
    obs, info = env.reset(seed=seed)
    op.reset(seed)
    bodies = [o.body_id for o in u.obstacles]
    get_pose = u.world.client.getBasePositionAndOrientation
    t, q, r, pos, orn, clr, coll = [], [], [], [], [], [], []
    while True:
        obs, _, terminated, truncated, info = env.step(op.act(obs, info))
        t.append(info["t_s"])
        q.append(np.asarray(info["q"], dtype=float))
        r.append(u.world.marker_position_m())
        poses = [get_pose(b) for b in bodies]
        pos.append([p for p, _ in poses])
        orn.append([o for _, o in poses])
        clr.append(info["min_clearance_m"])
        coll.append(info["in_collision"])
        if terminated or truncated:
            break
    return {
        "t": np.asarray(t),
        "q": np.asarray(q),
        "r": np.asarray(r),
        "obs_pos": np.asarray(pos, dtype=float).reshape(len(t), len(bodies), 3),
        "obs_orn": np.asarray(orn, dtype=float).reshape(len(t), len(bodies), 4),
        "clr": np.asarray(clr),
        "coll": np.asarray(coll, dtype=bool),
        "specs": [o.spec for o in u.obstacles],
        "summary": u.episode_safety(),
    }


def floor_episode(checker: PostureChecker, rec: dict[str, Any], rng: np.random.Generator, **search_kw) -> dict:
    """Search the colliding ticks of one `none` replay, deepest penetration first, up to the first blocked tick."""
    ticks = np.flatnonzero(rec["coll"])
    ticks = ticks[np.argsort(rec["clr"][ticks], kind="stable")]
    res: dict[str, Any] = {"n_coll_ticks": int(len(ticks)), "unavoidable": False, "ticks_checked": 0}
    if len(ticks) == 0:
        return res
    checker.set_obstacles(rec["specs"])
    worst = np.inf
    for k in ticks:
        checker.place(rec["obs_pos"][k], rec["obs_orn"][k])
        s = search_tick(checker, rec["r"][k], rng, **search_kw)
        res["ticks_checked"] += 1
        if not s["free"]:
            res.update(
                unavoidable=True,
                tick=int(k),
                t_s=float(rec["t"][k]),
                none_d=float(rec["clr"][k]),
                r=rec["r"][k].tolist(),
                obs_pos=rec["obs_pos"][k].tolist(),
                r_to_obstacle_m=r_to_obstacles_m(rec["r"][k], checker),
                **{key: s[key] for key in ("best_d", "per_link", "blocked", "n", "r_err")},
            )
            return res
        worst = min(worst, s["best_d"])
    res["worst_free_best_d"] = float(worst)  # smallest clearance of the first free posture found, over the ticks
    return res


def episode_parser(description: str) -> argparse.ArgumentParser:
    """The episode selection both floor tools take: scenario, split, episodes, seed, episode indices, output."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--scenario", default="moving_human", help="a randomised shipped scenario")
    p.add_argument("--split", default="heldout", choices=("train", "heldout"))
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--seed", type=int, default=0, help="the evaluation seed (episode_seed(seed, scenario, i))")
    p.add_argument("--episode-index", type=int, nargs="+", default=None, metavar="I", help="search only these")
    p.add_argument("--out", type=Path, default=None, help="write the results here as JSON (atomically)")
    return p


def selected_episodes(p: argparse.ArgumentParser, args: argparse.Namespace) -> tuple[Any, list[int]]:
    """The evaluation unit of ``--scenario`` in ``--split`` and the episode indices to search (errors via ``p``)."""
    if args.episodes < 1 or args.seed < 0:
        p.error("--episodes must be positive and --seed non-negative")
    units, _ = resolve_scenarios([SPLIT_PREFIX + args.split], DEFAULT_ENV_ID)
    unit = next((u for u in units if u.label == args.scenario), None)
    if unit is None:
        p.error(f"{args.scenario!r} is not in split:{args.split}; randomised scenarios: {[u.label for u in units]}")
    indices = sorted(set(args.episode_index)) if args.episode_index else list(range(args.episodes))
    bad = [i for i in indices if not 0 <= i < args.episodes]
    if bad:
        p.error(f"--episode-index out of range 0..{args.episodes - 1}: {bad}")
    return unit, indices


def write_result(result: dict[str, Any], out: Path | None) -> None:
    """Write ``result`` as JSON to ``out`` atomically (if given) and say so."""
    if out is not None:
        atomic_write_json(out, result)
        print(f"wrote {out}")


def main(argv: list[str] | None = None) -> int:
    p = episode_parser(__doc__.splitlines()[0])
    p.add_argument("--search-seed", type=int, default=SEARCH_SEED, help="seed of the random Newton samples")
    args = p.parse_args(argv)
    unit, indices = selected_episodes(p, args)

    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    env = gym.make(unit.env_id, scenario=unit.source, scenario_split=unit.scenario_split, sim_mode="kinematic")
    checker = PostureChecker()
    episodes: dict[str, dict] = {}
    try:
        for i in tqdm(indices, desc=f"{unit.label} ({unit.split})", unit="episode", file=sys.stderr):
            seed = episode_seed(args.seed, unit.seed_key, i)
            t1 = time.perf_counter()
            rec = replay_none(env, seed)
            res = {
                "episode": i,
                "seed": seed,
                "none_collided": bool(rec["summary"]["collided"]),
                "none_min_clearance_m": rec["summary"]["min_clearance_m"],
            }
            res.update(floor_episode(checker, rec, np.random.default_rng([args.search_seed, i])))
            res["time_s"] = time.perf_counter() - t1
            episodes[str(i)] = res
            if res["n_coll_ticks"]:
                line = f"episode {i:3d} seed {seed:10d}: {res['n_coll_ticks']:3d} colliding ticks, "
                if res["unavoidable"]:
                    line += (
                        f"UNAVOIDABLE at tick {res['tick']} (t {res['t_s']:.2f} s, none {res['none_d']:+.4f} m, "
                        f"best {res['best_d']:+.4f} m, blocked {','.join(res['blocked'])}, "
                        f"r to obstacle {res['r_to_obstacle_m']:+.4f} m)"
                    )
                else:
                    line += f"all free (worst first-free clearance {res['worst_free_best_d']:.4f} m)"
                tqdm.write(f"{line} [{res['time_s']:.1f} s]", file=sys.stdout)
    finally:
        checker.close()
        env.close()
    unavoidable = [int(k) for k, v in episodes.items() if v["unavoidable"]]
    colliding = [int(k) for k, v in episodes.items() if v["n_coll_ticks"]]
    n = len(indices)
    wall = time.perf_counter() - t0
    result = {
        "scenario": unit.label,
        "split": unit.split,
        "env_id": unit.env_id,
        "seed": args.seed,
        "search_seed": args.search_seed,
        "episodes": args.episodes,
        "episode_indices": indices,
        "search": {
            "grid": GRID,
            "dense_grid": DENSE_GRID,
            "n_random": N_RANDOM,
            "n_refine": N_REFINE,
            "query_radius_m": QUERY_RADIUS_M,
        },
        "none_colliding": colliding,
        "unavoidable": unavoidable,
        "k": len(unavoidable),
        "n": n,
        "floor": len(unavoidable) / n,
        "results": episodes,
        "wall_time_s": wall,
        "machine": {"cpu_count": os.cpu_count(), "loadavg_1min_start": load0, "loadavg_1min_end": os.getloadavg()[0]},
    }
    print(
        f"{unit.label} ({unit.split}): `none` collides in {len(colliding)} of {n} episodes; "
        f"unavoidable for every operator: {len(unavoidable)} of {n} = {len(unavoidable) / n:.3f} "
        f"(episodes {unavoidable}); {wall:.0f} s"
    )
    write_result(result, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
