"""``run_bound``: the labels of every episode of a grid, from the cache or searched in parallel; bound.json / .csv."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from avnsi_gym.experiments.bound.cache import LabelCache, key_of, label_identity
from avnsi_gym.experiments.bound.search import TOLERANCE_M, BoundSettings, check_step, label_episode
from avnsi_gym.experiments.evaluate.arguments import check_int
from avnsi_gym.experiments.evaluate.grid import DEFAULT_ENV_ID, SPLIT_PREFIX, Groups, Unit, episode_seed
from avnsi_gym.experiments.evaluate.grid import resolve_scenarios as resolve_units
from avnsi_gym.experiments.evaluate.log import csv_text, format_value
from avnsi_gym.experiments.executor import execute
from avnsi_gym.experiments.io import atomic_write_json, atomic_write_text

FILES = {"json": "bound.json", "csv": "bound.csv"}
#: bound.csv: the episode's identity, then its label
CSV_COLUMNS = (
    "scenario",
    "split",
    "env",
    "episode",
    "seed",
    "none_collided",
    "first_contact_s",
    "assessed",
    "avoidable",
    "geometry",
    "oracle_margin_m",
    "path_clearance_m",
    "path_sim_clearance_m",
    "r_drift_m",
    "moving_r",
    "speed_limit_rad_s",
    "time_s",
    "cached",
)


@dataclass(frozen=True)
class BoundJob:
    """One episode to label (picklable: runs in a worker process or a Ray task)."""

    unit: Unit
    episode: int
    seed: int
    settings: BoundSettings

    @property
    def identity(self) -> dict[str, Any]:
        """What the episode's label depends on (:func:`label_identity`): its cache key is :func:`key_of` this."""
        return label_identity(self.unit, self.seed, self.settings)


def run_bound_job(job: BoundJob) -> dict[str, Any]:
    """Search one episode; return its label. Top level: picklable for process pools and Ray."""
    import gymnasium as gym

    import avnsi_gym  # noqa: F401 - registers the env IDs

    u = job.unit
    env = gym.make(u.env_id, scenario=u.source, scenario_split=u.scenario_split, sim_mode="kinematic")
    try:
        return label_episode(env, job.seed, job.settings)
    finally:
        env.close()


def grid_jobs(units: Sequence[Unit], episodes: int, seed: int, settings: BoundSettings) -> list[BoundJob]:
    """Every episode of ``units``, seeded exactly as ``evaluate`` seeds them (so the labels line up)."""
    return [BoundJob(u, i, episode_seed(seed, u.seed_key, i), settings) for u in units for i in range(episodes)]


def check_grid_arguments(episodes: Any, seed: Any, workers: Any) -> None:
    """ValueError naming a bad episode count, seed or worker count (as ``evaluate`` checks them)."""
    check_int("episodes", episodes)
    check_int("seed", seed, minimum=0)
    check_int("workers", workers)


def cached_labels(jobs: Sequence[BoundJob], cache: LabelCache) -> dict[int, dict[str, Any]]:
    """The labels of ``jobs`` found in ``cache``, by the job's position in ``jobs``."""
    found = {}
    for n, job in enumerate(jobs):
        identity = job.identity
        label = cache.get(key_of(identity), identity)
        if label is not None:
            found[n] = label
    return found


def compute_labels(
    jobs: Sequence[BoundJob],
    cache: LabelCache,
    *,
    workers: int = 1,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
) -> tuple[dict[int, dict[str, Any]], set[int]]:
    """Every job's label: from the cache, else searched (``workers`` processes or Ray tasks) and cached as each
    finishes. Returns the labels by the job's position and the positions found in the cache; RuntimeError naming
    the episodes that failed (the others are cached, so a rerun only searches those)."""
    from tqdm import tqdm

    labels = cached_labels(jobs, cache)
    hits = set(labels)
    todo = [(n, job) for n, job in enumerate(jobs) if n not in hits]
    bar = tqdm(total=len(jobs), initial=len(hits), desc="bound", unit="episode", disable=not progress, smoothing=0)

    def on_result(pair: tuple[int, BoundJob], label: dict[str, Any]) -> None:
        n, job = pair
        identity = job.identity
        cache.put(key_of(identity), identity, label)
        labels[n] = label
        bar.update(1)
        bar.set_postfix_str(f"{job.unit.label} #{job.episode}", refresh=False)

    try:
        where = {"workers": workers, "backend": backend, "ray_address": address}
        failures = execute(_run_indexed, todo, on_result=on_result, **where)
    finally:
        bar.close()
    if failures:
        listed = "; ".join(
            f"scenario {j.unit.label!r} ({j.unit.split}), episode {j.episode}, seed {j.seed}: {msg}"
            for (_, j), msg in failures[:5]
        )
        more = f" (and {len(failures) - 5} more)" if len(failures) > 5 else ""
        n = f"{len(failures)} of {len(todo)}"
        raise RuntimeError(f"{n} bound searches failed, the others are cached: {listed}{more}")
    return labels, hits


def _run_indexed(pair: tuple[int, BoundJob]) -> dict[str, Any]:
    """:func:`run_bound_job` of a (position, job) pair (top level: picklable)."""
    return run_bound_job(pair[1])


def label_row(job: BoundJob, label: dict[str, Any], cached: bool) -> dict[str, Any]:
    """A bound.csv / bound.json row: the episode's identity, its label and whether it came from the cache."""
    u = job.unit
    row = {"scenario": u.label, "split": u.split, "env": u.env_id, "episode": job.episode, "seed": job.seed}
    return {**row, **label, "cached": cached}


def unit_summary(name: str, split: str, rows: Sequence[dict[str, Any]], pooled: bool = False) -> dict[str, Any]:
    """One scenario's (or, ``pooled``, a group's) counts: episodes, none's collisions, the assessed ones, those the
    oracle avoids; the episodes without a path (a group's as ``scenario#episode``)."""

    def ids(selected: list[dict[str, Any]]) -> list[Any]:
        return [f"{r['scenario']}#{r['episode']}" if pooled else r["episode"] for r in selected]

    collided = [r for r in rows if r["none_collided"]]
    assessed = [r for r in collided if r["assessed"]]
    avoided = [r for r in assessed if r["avoidable"]]
    blocked = [r for r in assessed if not r["avoidable"]]
    far = [r for r in blocked if r["oracle_margin_m"] is None or r["oracle_margin_m"] < -TOLERANCE_M]
    times = [r["time_s"] for r in rows]
    return {
        "scenario": name,
        "split": split,
        "episodes": len(rows),
        "none_collides": len(collided),
        "not_assessed": len(collided) - len(assessed),
        "assessed": len(assessed),
        "oracle_avoids": len(avoided),
        "avoidable_fraction": len(avoided) / len(assessed) if assessed else None,
        "no_path": ids(blocked),
        "no_path_within_tolerance": ids(far),
        "seconds_per_episode": sum(times) / len(times) if times else None,
    }


def summaries(units: Sequence[Unit], groups: Groups, rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per unit, then per ``split:S`` group (pooled), its :func:`unit_summary`."""
    out = [unit_summary(u.label, u.split, [r for r in rows if (r["scenario"], r["split"]) == u.key]) for u in units]
    for name, members in groups.items():
        pooled = [r for r in rows if (r["scenario"], r["split"]) in members]
        out.append(unit_summary(name, name[len(SPLIT_PREFIX) :], pooled, pooled=True))
    return out


def format_summary(s: dict[str, Any]) -> str:
    """One line: episodes, none's collisions, how many the search assessed and how many the oracle avoids."""
    line = (
        f"{s['scenario']} ({s['split']}): {s['episodes']} episodes, `none` collides in {s['none_collides']}, "
        f"{s['assessed']} assessed" + (f" ({s['not_assessed']} touch before start_s)" if s["not_assessed"] else "")
    )
    if s["assessed"]:
        blocked, far = s["no_path"], s["no_path_within_tolerance"]
        if s["scenario"].startswith(SPLIT_PREFIX):  # a group: how many (bound.json lists them)
            blocked, far = len(blocked), len(far)
        line += (
            f"; the oracle avoids {s['oracle_avoids']} of {s['assessed']} ({s['avoidable_fraction']:.2f}), no path "
            f"in {blocked} (even with {TOLERANCE_M} m of overlap: {far})"
        )
    spe = s["seconds_per_episode"]
    return line + (f"; {spe:.1f} s per episode" if spe is not None else "")


def bound_csv(rows: Sequence[dict[str, Any]]) -> str:
    """``bound.csv``: one row per episode (:data:`CSV_COLUMNS`)."""
    return csv_text([list(CSV_COLUMNS), *([format_value(r.get(c)) for c in CSV_COLUMNS] for r in rows)])


def check_start(units: Sequence[Unit], settings: BoundSettings) -> None:
    """ValueError if ``start_s`` leaves less than one planning step of an env's episode, or if the steps are not
    whole multiples of the env's control tick (the default samples)."""
    import contextlib

    import gymnasium as gym

    for env_id in sorted({u.env_id for u in units}):
        with contextlib.closing(gym.make(env_id)) as env:
            duration_s = env.spec.max_episode_steps * float(env.unwrapped.dt_s)
            if settings.sample_s is None:
                check_step(settings.step_s, float(env.unwrapped.dt_s), "the env's control tick")
        if settings.start_s + settings.step_s > duration_s:
            raise ValueError(
                f"start_s ({settings.start_s} s) leaves less than one planning step ({settings.step_s} s) of the "
                f"{duration_s:.0f} s episodes of {env_id}"
            )


def run_bound(
    scenarios: Sequence[str],
    episodes: int,
    seed: int,
    *,
    env_id: str = DEFAULT_ENV_ID,
    settings: BoundSettings | None = None,
    workers: int = 1,
    out_dir: str | Path | None = None,
    cache_dir: str | Path | None = None,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Label every episode of ``scenarios`` x ``episodes`` (resolved and seeded as ``evaluate`` does them): from the
    cache, else searched with ``workers`` processes and cached. Writes ``bound.json`` and ``bound.csv`` into
    ``out_dir`` (if given); returns the bound.json content. ValueError on a bad argument before any search."""
    tic = time.perf_counter()
    import avnsi_gym  # noqa: F401 - registers the env IDs

    settings = settings or BoundSettings()
    check_grid_arguments(episodes, seed, workers)
    units, groups = resolve_units(scenarios, env_id)
    check_start(units, settings)
    jobs = grid_jobs(units, episodes, seed, settings)
    cache = LabelCache(cache_dir)
    labels, hits = compute_labels(jobs, cache, workers=workers, backend=backend, address=address, progress=progress)
    rows = [label_row(job, labels[n], n in hits) for n, job in enumerate(jobs)]
    result = {
        "env_id": env_id,
        "scenarios": list(dict.fromkeys(scenarios)),
        "episodes": episodes,
        "seed": seed,
        "settings": settings.identity(),
        "cache": {
            "folder": str(cache.folder),
            "hits": len(hits),
            "misses": len(jobs) - len(hits),
            "corrupt": len(cache.corrupt),
        },
        "summary": summaries(units, groups, rows),
        "labels": rows,
        "wall_time_s": time.perf_counter() - tic,
    }
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        atomic_write_json(out / FILES["json"], result)
        atomic_write_text(out / FILES["csv"], bound_csv(rows))
        result["files"] = {k: str(out / name) for k, name in FILES.items()}
    return result
