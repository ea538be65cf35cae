"""``run_reproduce``: plan the episodes, run them in parallel, aggregate, draw, write results.json and report.md."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from avnsi_gym.experiments.executor import default_workers, execute
from avnsi_gym.experiments.io import atomic_write_json, atomic_write_text, jsonable, remove_stale_temporaries
from avnsi_gym.experiments.reproduce.aggregate import aggregate
from avnsi_gym.experiments.reproduce.episode import EpisodeResult, Runs, run_job
from avnsi_gym.experiments.reproduce.figures import draw_figures
from avnsi_gym.experiments.reproduce.plan import QUICK_CAMERAS, Job, plan
from avnsi_gym.experiments.reproduce.report import render_report
from avnsi_gym.registration import SIM_MODES


def _check_arguments(cameras: Any, sim_mode: str, workers: Any) -> None:
    if sim_mode not in SIM_MODES:
        raise ValueError(f"unknown sim_mode {sim_mode!r}; available: {', '.join(SIM_MODES)}")
    if isinstance(cameras, bool) or not isinstance(cameras, (int, np.integer)) or cameras < 1:
        raise ValueError(f"cameras must be a positive integer, got {cameras!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")


def execute_jobs(jobs: list[Job], workers: int, progress: bool) -> Runs:
    """Run every job (longest first, on ``workers`` processes); raise if any failed."""
    results: Runs = {}
    desc = f"reproduce: {len(jobs)} episodes"
    with tqdm(total=sum(j.max_steps for j in jobs), desc=desc, unit="tick", disable=not progress) as bar:

        def on_result(job: Job, result: EpisodeResult) -> None:
            results[job.key] = result
            bar.update(job.max_steps)

        order = sorted(jobs, key=lambda j: -j.max_steps)  # longest first: better balance
        failures = execute(run_job, order, workers=workers, on_result=on_result)
    if failures:
        raise RuntimeError("; ".join(f"{job.task} {job.variant} camera {job.seed}: {msg}" for job, msg in failures))
    return results


def run_reproduce(
    out_dir: str | Path,
    cameras: int = 30,
    sim_mode: str = "kinematic",
    quick: bool = False,
    progress: bool = True,
    workers: int | None = None,
) -> dict[str, Any]:
    """Run Task 1, the ablation and Task 2 over ``cameras`` random uncalibrated cameras (seeds 0..N-1).

    ``quick``: at most ``QUICK_CAMERAS`` cameras and shortened episodes (Task 1 until just after the
    operator's input, Task 2 one lap plus a few seconds). ``workers``: processes (default: one per core;
    1 runs everything in this process). Writes PNG figures, ``results.json`` and ``report.md`` into
    ``out_dir`` and returns the content of results.json.
    """
    _check_arguments(cameras, sim_mode, workers)
    start = time.perf_counter()
    cameras = int(min(cameras, QUICK_CAMERAS) if quick else cameras)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)
    jobs, durations = plan(cameras, sim_mode, quick)
    workers = min(workers or default_workers(), len(jobs))
    runs = execute_jobs(jobs, workers, progress)
    simulation_s = time.perf_counter() - start
    results = aggregate(runs, cameras, sim_mode, quick, durations)
    figures = draw_figures(runs, results, out)
    ticks = int(sum(len(r.error_px) - 1 for r in runs.values()))
    results = dataclasses.replace(
        results,
        figures=figures,
        workers=workers,
        episodes=len(jobs),
        ticks=ticks,
        simulation_wall_time_s=simulation_s,
        wall_time_s=time.perf_counter() - start,
    )
    as_json = jsonable(dataclasses.asdict(results))
    atomic_write_json(out / "results.json", as_json)
    atomic_write_text(out / "report.md", render_report(results))
    return as_json
