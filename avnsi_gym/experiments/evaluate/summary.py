"""The summary: per operator x scenario (and group, pooled) means with bootstrap CIs: typed rows, summary.csv, .md."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from avnsi_gym.experiments.evaluate.arguments import Settings
from avnsi_gym.experiments.evaluate.grid import SPLIT_PREFIX, TRACK_ENV_ID, Groups, Job, Unit
from avnsi_gym.experiments.evaluate.log import EpisodeLog, csv_text, format_value, typed_row
from avnsi_gym.experiments.stats import CI_LEVEL, CI_RESAMPLES, bootstrap_ci

#: summary metric -> (episodes.csv column, per-episode transform, label with unit)
METRICS: dict[str, tuple[str, Callable[[Any], float], str]] = {
    "collision_rate": ("collision_count", lambda v: float(v > 0), "collision rate"),
    "min_clearance_m": ("min_clearance_m", float, "min clearance [m]"),
    "time_below_margin_s": ("time_below_margin_s", float, "time below margin [s]"),
    "ssm_violation_time_s": ("ssm_violation_time_s", float, "SSM violation time [s]"),
    "task_error_rms_px": ("task_error_rms_px", float, "task error RMS [px]"),
    "effort": ("effort_rad", float, "intent effort [rad]"),
    "joint_travel_rad": ("joint_travel_rad", float, "joint travel [rad]"),
}
_ID_FIELDS = ("operator", "scenario", "split", "env")

#: (operator, scenario label, split) -> that cell's episodes.csv rows (typed), in episode order
Cells = dict[tuple[str, str, str], list[dict[str, Any]]]


@dataclass(frozen=True)
class MetricSummary:
    """One metric over a cell's episodes: the mean and its bootstrap CI (None without a finite value)."""

    mean: float | None
    ci: tuple[float, float] | None


@dataclass(frozen=True)
class SummaryRow:
    """One row of the summary: an operator on a scenario (or a pooled ``split:S`` group)."""

    operator: str
    scenario: str
    split: str
    env: str  #: the env ID; a group whose scenarios run in several envs lists them, comma-separated
    episodes: int
    metrics: Mapping[str, MetricSummary]  #: by the names of :data:`METRICS`, in that order

    def as_dict(self) -> dict[str, Any]:
        """The JSON form (``run_evaluation``'s ``rows``): ``metric`` -> mean and ``metric_ci`` -> [lo, hi] or None."""
        out: dict[str, Any] = {**{k: getattr(self, k) for k in _ID_FIELDS}, "episodes": self.episodes}
        for name, m in self.metrics.items():
            out.update({name: m.mean, f"{name}_ci": list(m.ci) if m.ci is not None else None})
        return out

    @classmethod
    def from_dict(cls, row: Mapping[str, Any]) -> SummaryRow:
        """The inverse of :meth:`as_dict`."""
        metrics = {name: MetricSummary(row[name], _pair(row[f"{name}_ci"])) for name in METRICS}
        return cls(*(row[k] for k in _ID_FIELDS), int(row["episodes"]), metrics)


def _pair(ci: Sequence[float] | None) -> tuple[float, float] | None:
    return (ci[0], ci[1]) if ci is not None else None


def metric_values(rows: Iterable[Mapping[str, Any]], metric: str) -> list[float]:
    """The finite per-episode values of ``metric`` (a collision rate: 1.0 for an episode with a collision)."""
    column, transform, _ = METRICS[metric]
    values = (transform(v) for r in rows if (v := r.get(column)) is not None and not isinstance(v, str))
    return [v for v in values if math.isfinite(v)]


def summary_row(operator: str, scenario: str, split: str, env: str, rows: list[dict[str, Any]]) -> SummaryRow:
    """Means and bootstrap CIs of every metric over ``rows``."""
    values = {name: metric_values(rows, name) for name in METRICS}
    metrics = {n: MetricSummary(float(np.mean(v)) if v else None, _pair(bootstrap_ci(v))) for n, v in values.items()}
    return SummaryRow(operator, scenario, split, env, len(rows), metrics)


def collect_cells(log: EpisodeLog, jobs: Iterable[Job]) -> Cells:
    """The logged rows of ``jobs`` (the current grid: not the folder's other episodes) by cell, in job order."""
    cells: Cells = {}
    for job in jobs:
        if job.key in log.rows:
            cells.setdefault((job.operator, *job.unit.key), []).append(typed_row(log.rows[job.key]))
    return cells


def summarise(cells: Cells, operators: list[str], units: list[Unit], groups: Groups) -> list[SummaryRow]:
    """Per operator: a row per unit, then a pooled row per scenario group."""
    by_key = {u.key: u for u in units}
    rows = []
    for op in operators:
        for u in units:
            rows.append(summary_row(op, u.label, u.split, u.env_id, cells.get((op, *u.key), [])))
        for name, members in groups.items():
            pooled = [r for m in members for r in cells.get((op, *m), [])]
            envs = ",".join(sorted({by_key[m].env_id for m in members}))
            rows.append(summary_row(op, name, name[len(SPLIT_PREFIX) :], envs, pooled))
    return rows


def summary_csv(rows: Sequence[SummaryRow]) -> str:
    """``summary.csv``: ids, episodes, then per metric its mean, CI low and CI high."""
    lines = [[*_ID_FIELDS, "episodes", *(c for m in METRICS for c in (m, f"{m}_ci_lo", f"{m}_ci_hi"))]]
    for r in rows:
        stats = [v for m in METRICS for v in (r.metrics[m].mean, *(r.metrics[m].ci or (None, None)))]
        lines.append([r.operator, r.scenario, r.split, r.env, str(r.episodes), *map(format_value, stats)])
    return csv_text(lines)


def _cell(s: MetricSummary, digits: int = 3) -> str:
    if s.mean is None:
        return "n/a"
    ci = "" if s.ci is None else f" [{s.ci[0]:.{digits}g}, {s.ci[1]:.{digits}g}]"
    return f"{s.mean:.{digits}g}{ci}"


def format_table(rows: Sequence[SummaryRow | Mapping[str, Any]], metrics: Sequence[str] | None = None) -> str:
    """The summary rows (typed, or their :meth:`SummaryRow.as_dict` form) as a Markdown table (value [95 % CI])."""
    metrics = list(metrics or METRICS)
    head = ["operator", "scenario", "split", "episodes", *(METRICS[m][2] for m in metrics)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in rows:
        r = row if isinstance(row, SummaryRow) else SummaryRow.from_dict(row)
        vals = [r.operator, f"`{r.scenario}`", r.split, str(r.episodes), *(_cell(r.metrics[m]) for m in metrics)]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines)


def summary_md(rows: Sequence[SummaryRow], run: Settings, groups: Groups) -> str:
    """``summary.md``: how the table was made, then the table."""
    pools = [f"`{n}` pools: {', '.join(f'`{m[0]}`' for m in ms) or 'none'}.\n" for n, ms in groups.items()]
    lines = [
        "# Evaluation summary\n",
        f"env `{run.env_id}` (scenarios whose tasks name only `circle`: `{TRACK_ENV_ID}`), sim_mode "
        f"`{run.sim_mode}`, seed {run.seed}, {run.episodes} episodes per operator and scenario"
        + (f", episodes cut at {run.max_steps} ticks" if run.max_steps else "")
        + ". Episode i of scenario s is reset with SeedSequence([seed, crc32(s), i]): every operator meets the "
        "same layouts and cameras.\n",
        *pools,
        f"Each cell: mean over the episodes [{CI_LEVEL:.0%} bootstrap CI of the mean, BCa, {CI_RESAMPLES} resamples, "
        "fixed seed]. Collision rate: fraction of episodes with at least one collision (collision_count > 0).\n",
        format_table(rows),
    ]
    return "\n".join(lines) + "\n"
