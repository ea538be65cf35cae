"""``run_evaluation``: check the arguments, plan the grid, run the missing episodes, write the summary."""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from avnsi_gym.experiments.evaluate.arguments import check_and_merge_arguments, evaluation_arguments
from avnsi_gym.experiments.evaluate.episode import run_job
from avnsi_gym.experiments.evaluate.figures import write_figures
from avnsi_gym.experiments.evaluate.files import DEFAULT_OUT_DIR, FILES
from avnsi_gym.experiments.evaluate.grid import (
    DEFAULT_ENV_ID,
    SIM_MODES,
    TRACK_ENV_ID,
    Groups,
    Job,
    Unit,
    check_operator_construction,
    check_operators,
    make_jobs,
    resolve_scenarios,
)
from avnsi_gym.experiments.evaluate.log import EpisodeLog, folder_lock
from avnsi_gym.experiments.evaluate.summary import Cells, SummaryRow, collect_cells, summarise, summary_csv, summary_md
from avnsi_gym.experiments.executor import BACKENDS, execute, import_ray
from avnsi_gym.experiments.io import atomic_write_json, atomic_write_text

#: files listed in the result besides the figures
_TABLE_FILES = ("episodes", "summary_csv", "summary_md", "arguments")


def _positive_int(name: str, v: Any, allow_none: bool = False) -> None:
    if v is None and allow_none:
        return
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"{name} must be a positive integer{' or None' if allow_none else ''}, got {v!r}")


def _check_arguments(
    env_id: str,
    episodes: Any,
    seed: Any,
    workers: Any,
    sim_mode: str,
    backend: str,
    address: str | None,
    max_steps: Any,
) -> None:
    """ValueError on a bad scalar argument or an unregistered env (before anything is built)."""
    import gymnasium as gym

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; available: {', '.join(BACKENDS)}")
    if sim_mode not in SIM_MODES:
        raise ValueError(f"unknown sim_mode {sim_mode!r}; available: {', '.join(SIM_MODES)}")
    _positive_int("episodes", episodes)
    _positive_int("workers", workers)
    _positive_int("max_steps", max_steps, allow_none=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if address is not None and backend != "ray":
        raise ValueError('address is for backend="ray"')
    try:
        gym.spec(env_id)
    except Exception:  # gymnasium raises its own error types
        raise ValueError(f"unknown env {env_id!r}; avnsi-gym registers {DEFAULT_ENV_ID}, {TRACK_ENV_ID}") from None


def _run_episodes(
    log: EpisodeLog,
    todo: list[Job],
    total: int,
    workers: int,
    backend: str,
    address: str | None,
    progress: bool,
    max_steps: int | None,
) -> None:
    """Run ``todo`` (longest first), appending each row to ``log``; RuntimeError naming the episodes that failed."""
    import gymnasium as gym
    from tqdm import tqdm

    todo.sort(key=lambda j: -(max_steps or gym.spec(j.env_id).max_episode_steps or 0))  # better balance
    bar = tqdm(
        total=total, initial=total - len(todo), desc="evaluation", unit="episode", disable=not progress, smoothing=0.1
    )

    def on_result(_job: Job, row: dict[str, Any]) -> None:
        log.append(row)
        bar.update(1)
        bar.set_postfix_str(f"{row['operator']} / {row['scenario']} #{row['episode']}", refresh=False)

    try:
        failures = (
            execute(run_job, todo, workers=workers, on_result=on_result, backend=backend, ray_address=address)
            if todo
            else []
        )
    finally:
        bar.close()
        log.close()
    if failures:
        listed = "; ".join(f"{j.describe()}: {msg}" for j, msg in failures[:5])
        more = f" (and {len(failures) - 5} more)" if len(failures) > 5 else ""
        raise RuntimeError(
            f"{len(failures)} of {len(todo)} episodes failed, the others are in {log.path}: {listed}{more}"
        )


def _write_summary(
    out: Path,
    rows: list[SummaryRow],
    cells: Cells,
    args: dict[str, Any],
    groups: Groups,
    operators: list[str],
    units: list[Unit],
) -> dict[str, str]:
    """Write summary.csv, summary.md and the figures; returns every file of the folder by ``FILES`` key."""
    atomic_write_text(out / FILES["summary_csv"], summary_csv(rows))
    atomic_write_text(out / FILES["summary_md"], summary_md(rows, args, groups))
    files = {k: str(out / FILES[k]) for k in FILES if k in _TABLE_FILES}
    files.update(write_figures(out, rows, cells, operators, units))
    return files


def run_evaluation(
    env_id: str,
    operators: Sequence[str],
    scenarios: Sequence[str],
    episodes: int,
    seed: int,
    workers: int = 1,
    sim_mode: str = "kinematic",
    out_dir: str | Path = DEFAULT_OUT_DIR,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    operator_kwargs: dict[str, dict] | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes of every operator on every scenario; write and return the summary (see the
    package doc).

    ``operator_kwargs`` maps an operator name to its keyword arguments, e.g. ``{"repulsive": {"overrides": ...}}``.
    ``max_steps`` cuts every episode after that many ticks (None: the env's full episode). Returns
    ``{"rows": [...], "files": {...}, "groups", "episodes_run", "episodes_skipped", "dropped_partial_line",
    "wall_time_s"}`` (``rows``: :meth:`SummaryRow.as_dict` of each row); raises ValueError on a bad argument before
    any episode runs, RuntimeError naming the episodes that failed.
    """
    start = time.perf_counter()
    import avnsi_gym  # noqa: F401 - registers the env IDs

    _check_arguments(env_id, episodes, seed, workers, sim_mode, backend, address, max_steps)
    ops, op_kwargs = check_operators(operators, operator_kwargs)
    units, groups = resolve_scenarios(scenarios, env_id)
    if backend == "ray":
        import_ray()
    check_operator_construction(ops, op_kwargs, {u.env_id for u in units})
    seed, episodes = int(seed), int(episodes)
    jobs = make_jobs(ops, op_kwargs, units, episodes, seed, sim_mode, max_steps)
    args = evaluation_arguments(env_id, seed, sim_mode, max_steps, ops, op_kwargs, scenarios, units, episodes)

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        log = EpisodeLog(out / FILES["episodes"])
        stored = check_and_merge_arguments(out / FILES["arguments"], args, log.has_rows())
        log.load()
        atomic_write_json(out / FILES["arguments"], stored)
        todo = [j for j in jobs if j.key not in log.rows]
        _run_episodes(log, todo, len(jobs), workers, backend, address, progress, max_steps)
        log.rewrite_sorted()
        cells = collect_cells(log, jobs)
        rows = summarise(cells, ops, units, groups)
        files = _write_summary(out, rows, cells, args, groups, ops, units)
    return {
        "rows": [r.as_dict() for r in rows],
        "files": files,
        "groups": {k: [list(m) for m in v] for k, v in groups.items()},
        "episodes_run": len(todo),
        "episodes_skipped": len(jobs) - len(todo),
        "dropped_partial_line": log.dropped_partial_line,
        "wall_time_s": time.perf_counter() - start,
    }
