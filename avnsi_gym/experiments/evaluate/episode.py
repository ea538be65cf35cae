"""One episode of the grid, in a worker process, a Ray task or this process."""

from __future__ import annotations

from typing import Any

from avnsi_gym.experiments.evaluate.grid import Job

#: keys of run_episode's result that are not part of the episode summary
RUN_META = ("env", "scenario", "operator", "sim_mode", "seed")


def run_job(job: Job) -> dict[str, Any]:
    """Run one episode; return its episodes.csv row. Top level: picklable for process pools and Ray."""
    from avnsi_gym.experiments.run import run_episode

    env_kwargs = {"scenario_split": job.scenario_split} if job.scenario_split is not None else None
    result = run_episode(
        job.env_id,
        scenario=job.source,
        operator=job.operator,
        operator_kwargs=job.operator_kwargs,
        sim_mode=job.sim_mode,
        seed=job.seed,
        max_steps=job.max_steps,
        env_kwargs=env_kwargs,
    )
    row: dict[str, Any] = {
        "operator": job.operator,
        "scenario": job.scenario,
        "split": job.split,
        "episode": job.episode,
        "seed": job.seed,
        "env": job.env_id,
    }
    for k, v in result.items():
        if k not in RUN_META:
            row[k] = v
    return row
