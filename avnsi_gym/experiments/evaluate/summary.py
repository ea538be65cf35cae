"""The summary: per operator x scenario (and group, pooled) rates with Wilson intervals and means with bootstrap CIs,
an ``oracle`` row per scenario from the bound's labels: typed rows, summary.csv, .md."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from avnsi_gym.experiments.evaluate.arguments import Settings
from avnsi_gym.experiments.evaluate.grid import SPLIT_PREFIX, TRACK_ENV_ID, Groups, Job, Unit, UnitKey
from avnsi_gym.experiments.evaluate.log import EpisodeLog, csv_text, format_value, typed_row
from avnsi_gym.experiments.stats import CI_LEVEL, CI_RESAMPLES, bootstrap_ci, wilson_ci

#: the summary row of the oracle bound (``avnsi-gym bound``) beside the operators' rows
ORACLE = "oracle"


class Metric(NamedTuple):
    """A summary metric: the episodes.csv column, the per-episode transform, its label with unit; a ``rate`` (of
    0/1 outcomes: Wilson interval, ``k/n``) or a mean (bootstrap CI); ``where`` selects the episodes it is over."""

    column: str
    transform: Callable[[Any], float]
    label: str
    rate: bool = False
    where: Callable[[Mapping[str, Any]], bool] | None = None
    #: a mean over only the episodes that have a value (e.g. those that converged): summary.csv also gives its ``_n``
    counted: bool = False


def _avoidable(row: Mapping[str, Any]) -> bool:
    return row.get("avoidable") is True


#: summary metric name -> :class:`Metric`. Columns an env version does not write (e.g. ``unsafe_contact`` before
#: power and force limiting) give an empty cell.
METRICS: dict[str, Metric] = {
    "collision_rate": Metric("collision_count", lambda v: float(v > 0), "collision rate", rate=True),
    "avoidable_collision_rate": Metric(
        "collision_count", lambda v: float(v > 0), "collision rate on avoidable episodes", rate=True, where=_avoidable
    ),
    "unsafe_contact_rate": Metric("unsafe_contact", lambda v: float(bool(v)), "unsafe-contact rate", rate=True),
    "min_clearance_m": Metric("min_clearance_m", float, "min clearance [m]"),
    "time_below_margin_s": Metric("time_below_margin_s", float, "time below margin [s]"),
    "ssm_violation_time_s": Metric("ssm_violation_time_s", float, "SSM violation time [s]"),
    "max_pfl_speed_ratio": Metric("max_pfl_speed_ratio", float, "max PFL speed ratio"),
    "task_error_rms_px": Metric("task_error_rms_px", float, "task error RMS [px]"),
    "task_error_rms_after_convergence_px": Metric(
        "task_error_rms_after_convergence_px", float, "task error RMS after first convergence [px]", counted=True
    ),
    "effort": Metric("effort_rad", float, "intent effort [rad]"),
    "joint_travel_rad": Metric("joint_travel_rad", float, "joint travel [rad]"),
    "episode_return": Metric("episode_return", float, "return"),
}
#: the metrics a grid with the shield axis adds (``run_evaluation(shields=...)``): the shield's intervention and
#: protective-stop times, and the vision task's cost -- whether and when the task error first fell below 5 px, and
#: the task error while a person is near (separation below the safety config's ``near_person_m``, 0.5 m by default).
#: The collision and unsafe-contact rates are :data:`METRICS`'.
SHIELD_METRICS: dict[str, Metric] = {
    "shield_intervention_s": Metric("shield_intervention_s", float, "shield intervention [s]"),
    "protective_stop_s": Metric("protective_stop_s", float, "protective stop [s]"),
    "convergence_rate": Metric("converged", lambda v: float(bool(v)), "convergence rate (< 5 px)", rate=True),
    "first_convergence_s": Metric("first_convergence_s", float, "time to first convergence [s]", counted=True),
    "near_person_s": Metric("near_person_s", float, "time with a person near [s]"),
    "task_error_rms_near_person_px": Metric(
        "task_error_rms_near_person_px", float, "task error RMS, person near [px]", counted=True
    ),
}
#: every metric by name: :data:`METRICS`, then :data:`SHIELD_METRICS`
ALL_METRICS: dict[str, Metric] = {**METRICS, **SHIELD_METRICS}
RATES = tuple(name for name, m in METRICS.items() if m.rate)
_ID_FIELDS = ("operator", "scenario", "split", "env")
SHIELD_FIELD = "shield"

#: (operator, shield, scenario label, split) -> that cell's episodes.csv rows (typed), in episode order; the shield
#: None in a grid without the shield axis
Cells = dict[tuple[str, str | None, str, str], list[dict[str, Any]]]
#: unit key -> the bound's label of each of its episodes (None: not in the cache), in episode order
OracleLabels = Mapping[UnitKey, Sequence[Mapping[str, Any] | None]]


@dataclass(frozen=True)
class MetricSummary:
    """One metric over a cell's episodes: the mean (a rate: the fraction), its interval (None without a finite
    value) and the number of episodes it is over."""

    mean: float | None
    ci: tuple[float, float] | None
    n: int = 0


@dataclass(frozen=True)
class SummaryRow:
    """One row of the summary: an operator (or the oracle) on a scenario (or a pooled ``split:S`` group).

    A row of a grid with the shield axis holds the :data:`SHIELD_METRICS` too and has a ``shield`` field (None for
    the oracle's row, which does not depend on a shield); a row of a grid without it has neither."""

    operator: str
    scenario: str
    split: str
    env: str  #: the env ID; a group whose scenarios run in several envs lists them, comma-separated
    episodes: int
    metrics: Mapping[str, MetricSummary]  #: by the names of :data:`ALL_METRICS`, in that order
    shield: str | None = None  #: the env's safety shield (None: no shield axis, or the oracle)

    @property
    def shield_axis(self) -> bool:
        """Whether the row is of a grid with the shield axis (it holds the shield's metrics)."""
        return any(name in self.metrics for name in SHIELD_METRICS)

    def as_dict(self) -> dict[str, Any]:
        """The JSON form (``run_evaluation``'s ``rows``): ``metric`` -> mean, ``metric_ci`` -> [lo, hi] or None and
        ``metric_n`` -> the number of episodes it is over; ``shield`` after ``operator`` with the shield axis."""
        ids = {k: getattr(self, k) for k in _ID_FIELDS}
        if self.shield_axis:
            ids = {"operator": self.operator, SHIELD_FIELD: self.shield, **ids}
        out: dict[str, Any] = {**ids, "episodes": self.episodes}
        for name, m in self.metrics.items():
            out.update({name: m.mean, f"{name}_ci": list(m.ci) if m.ci is not None else None, f"{name}_n": m.n})
        return out

    @classmethod
    def from_dict(cls, row: Mapping[str, Any]) -> SummaryRow:
        """The inverse of :meth:`as_dict`."""
        names = [*METRICS, *(name for name in SHIELD_METRICS if name in row)]
        metrics = {
            name: MetricSummary(row.get(name), _pair(row.get(f"{name}_ci")), int(row.get(f"{name}_n") or 0))
            for name in names
        }
        return cls(*(row[k] for k in _ID_FIELDS), int(row["episodes"]), metrics, row.get(SHIELD_FIELD))


def _pair(ci: Sequence[float] | None) -> tuple[float, float] | None:
    return (ci[0], ci[1]) if ci is not None else None


def metric_values(rows: Iterable[Mapping[str, Any]], metric: str) -> list[float]:
    """The finite per-episode values of ``metric`` over the rows it selects (a rate: 1.0 for an episode with the
    event); a row without the column (or an empty cell) gives none."""
    m = ALL_METRICS[metric]
    selected = (r for r in rows if m.where is None or m.where(r))
    values = (m.transform(v) for r in selected if (v := r.get(m.column)) is not None and not isinstance(v, str))
    return [v for v in values if math.isfinite(v)]


def rate_summary(k: int, n: int) -> MetricSummary:
    """``k`` events in ``n`` episodes: the fraction and its Wilson score interval."""
    return MetricSummary(k / n if n else None, _pair(wilson_ci(k, n)), n)


def metric_summary(name: str, values: Sequence[float]) -> MetricSummary:
    """A rate's fraction and Wilson interval, or a mean and its bootstrap CI."""
    if ALL_METRICS[name].rate:
        return rate_summary(int(round(sum(values))), len(values))
    return MetricSummary(float(np.mean(values)) if values else None, _pair(bootstrap_ci(values)), len(values))


def summary_row(
    operator: str,
    scenario: str,
    split: str,
    env: str,
    rows: list[dict[str, Any]],
    names: Iterable[str] = METRICS,
    shield: str | None = None,
) -> SummaryRow:
    """Every metric of ``names`` over ``rows`` (rates with Wilson intervals, means with bootstrap CIs)."""
    metrics = {name: metric_summary(name, metric_values(rows, name)) for name in names}
    return SummaryRow(operator, scenario, split, env, len(rows), metrics, shield)


def oracle_row(
    scenario: str, split: str, env: str, labels: Sequence[Mapping[str, Any] | None], names: Iterable[str] = METRICS
) -> SummaryRow:
    """The oracle's row: its collision rate is the episodes `none` collides in that no path avoids, over the
    assessed labelled episodes (``episodes``: the labelled ones); its other metrics (of ``names``) are empty."""
    known = [lab for lab in labels if lab is not None]
    assessed = [lab for lab in known if lab["avoidable"] is not None]
    metrics = {name: MetricSummary(None, None) for name in names}
    metrics["collision_rate"] = rate_summary(sum(not lab["avoidable"] for lab in assessed), len(assessed))
    return SummaryRow(ORACLE, scenario, split, env, len(known), metrics)


def collect_cells(log: EpisodeLog, jobs: Iterable[Job]) -> Cells:
    """The logged rows of ``jobs`` (the current grid: not the folder's other episodes) by cell, in job order."""
    cells: Cells = {}
    for job in jobs:
        if job.key in log.rows:
            cells.setdefault((job.operator, job.shield, *job.unit.key), []).append(typed_row(log.rows[job.key]))
    return cells


def summarise(
    cells: Cells,
    operators: list[str],
    units: list[Unit],
    groups: Groups,
    oracle: OracleLabels | None = None,
    shields: Sequence[str] | None = None,
) -> list[SummaryRow]:
    """Per operator (and shield, with the shield axis): a row per unit, then a pooled row per scenario group; then
    the same for the oracle, once (from ``oracle``'s labels; pooled rows pool the counts)."""
    by_key = {u.key: u for u in units}
    pooled_envs = {name: ",".join(sorted({by_key[m].env_id for m in members})) for name, members in groups.items()}
    names = list(METRICS if shields is None else ALL_METRICS)
    rows = []
    for op in operators:
        for shield in shields or [None]:
            for u in units:
                cell = cells.get((op, shield, *u.key), [])
                rows.append(summary_row(op, u.label, u.split, u.env_id, cell, names, shield))
            for name, members in groups.items():
                pooled = [r for m in members for r in cells.get((op, shield, *m), [])]
                split = name[len(SPLIT_PREFIX) :]
                rows.append(summary_row(op, name, split, pooled_envs[name], pooled, names, shield))
    oracle = oracle or {}
    for u in units:
        rows.append(oracle_row(u.label, u.split, u.env_id, oracle.get(u.key, []), names))
    for name, members in groups.items():
        pooled_labels = [lab for m in members for lab in oracle.get(m, [])]
        rows.append(oracle_row(name, name[len(SPLIT_PREFIX) :], pooled_envs[name], pooled_labels, names))
    return rows


def _with_n(name: str) -> bool:
    m = ALL_METRICS[name]
    return m.rate or m.counted


def _csv_columns(name: str) -> tuple[str, ...]:
    return (name, f"{name}_ci_lo", f"{name}_ci_hi", *((f"{name}_n",) if _with_n(name) else ()))


def summary_csv(rows: Sequence[SummaryRow]) -> str:
    """``summary.csv``: ids (with the shield axis: ``shield`` after ``operator``, empty for the oracle), episodes,
    then per metric its mean, CI low and CI high (a rate or a mean over some of the episodes also its ``_n``)."""
    names = list(rows[0].metrics) if rows else list(METRICS)
    axis = bool(rows) and rows[0].shield_axis
    ids = ["operator", *([SHIELD_FIELD] if axis else []), *_ID_FIELDS[1:]]
    lines = [[*ids, "episodes", *(c for m in names for c in _csv_columns(m))]]
    for r in rows:
        stats = []
        for m in names:
            s = r.metrics[m]
            stats += [s.mean, *(s.ci or (None, None)), *((s.n,) if _with_n(m) else ())]
        shield = [format_value(r.shield)] if axis else []
        lines.append([r.operator, *shield, r.scenario, r.split, r.env, str(r.episodes), *map(format_value, stats)])
    return csv_text(lines)


def _cell(s: MetricSummary, rate: bool = False, digits: int = 3) -> str:
    if s.mean is None:
        return "n/a"
    if rate:  # fixed decimals: an interval [0.000, 0.071] reads as one
        ci = "" if s.ci is None else f" [{s.ci[0]:.3f}, {s.ci[1]:.3f}]"
        return f"{s.mean:.3f}{ci} ({int(round(s.mean * s.n))}/{s.n})"
    ci = "" if s.ci is None else f" [{s.ci[0]:.{digits}g}, {s.ci[1]:.{digits}g}]"
    return f"{s.mean:.{digits}g}{ci}"


def format_table(rows: Sequence[SummaryRow | Mapping[str, Any]], metrics: Sequence[str] | None = None) -> str:
    """The summary rows (typed, or their :meth:`SummaryRow.as_dict` form) as a Markdown table (rates: fraction
    [Wilson interval] (k/n); means: mean [bootstrap CI])."""
    typed = [row if isinstance(row, SummaryRow) else SummaryRow.from_dict(row) for row in rows]
    axis = bool(typed) and typed[0].shield_axis
    metrics = list(metrics or (typed[0].metrics if typed else METRICS))
    head = ["operator", *(["shield"] if axis else []), "scenario", "split", "episodes"]
    head += [ALL_METRICS[m].label for m in metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in typed:
        cells = (_cell(r.metrics[m], ALL_METRICS[m].rate) for m in metrics)
        shield = [r.shield or "-"] if axis else []
        vals = [r.operator, *shield, f"`{r.scenario}`", r.split, str(r.episodes), *cells]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines)


def labels_note(oracle: OracleLabels, cache: str | None) -> str:
    """How many of the grid's episodes have an oracle label (and how many of those the search could not assess)."""
    labels = [lab for per_unit in oracle.values() for lab in per_unit]
    known = [lab for lab in labels if lab is not None]
    unassessed = sum(lab["avoidable"] is None for lab in known)
    where = f" in the cache `{cache}`" if cache else ""
    return (
        f"Oracle labels (`avnsi-gym bound`){where}: {len(known)} of {len(labels)} episodes labelled"
        + (f", {unassessed} not assessed (`none`'s first contact before the search's start)" if unassessed else "")
        + (" (`evaluate --bound` computes the missing ones)" if len(known) < len(labels) else "")
        + ". The `oracle` row's collision rate: episodes `none` collides in that no null-space path at the intent's "
        "speed limit avoids, over the assessed labelled episodes; `collision rate on avoidable episodes`: an "
        "operator's collision rate over the episodes labelled avoidable (its regret against the oracle).\n"
    )


def shield_note() -> str:
    """What the shield axis' columns mean (``summary.md``)."""
    from avnsi_gym.config import load_config
    from avnsi_gym.safety.monitor import SafetyConfig

    near_m = load_config(SafetyConfig, "safety").near_person_m
    return (
        "Shields (`safety_shield` of the env; the same episodes under each): `shield intervention`, time the shield "
        "scaled the command (s < 1); `protective stop`, time it stopped the arm (s = 0, SSM below its static floor). "
        "The vision task's cost: `convergence rate`, episodes whose image error fell below 5 px; `time to first "
        "convergence`, over those; `time with a person near` and `task error RMS, person near`, over the ticks whose "
        f"separation from the nearest body part of a person is below {near_m:g} m (`near_person_m`, "
        "configs/safety/default.yaml), the RMS a mean over the episodes with such ticks (summary.csv's `_n`: over how "
        "many). The `oracle` row does not depend on a shield (its labels replay `none` without one): it is given "
        "once, shield `-`.\n"
    )


def summary_md(
    rows: Sequence[SummaryRow],
    run: Settings,
    groups: Groups,
    oracle: OracleLabels | None = None,
    cache: str | None = None,
) -> str:
    """``summary.md``: how the table was made, then the table."""
    pools = [f"`{n}` pools: {', '.join(f'`{m[0]}`' for m in ms) or 'none'}.\n" for n, ms in groups.items()]
    rates = "; ".join(f"`{METRICS[m].label}`" for m in RATES)
    lines = [
        "# Evaluation summary\n",
        f"env `{run.env_id}` (scenarios whose tasks name only `circle`: `{TRACK_ENV_ID}`), sim_mode "
        f"`{run.sim_mode}`, seed {run.seed}, {run.episodes} episodes per operator and scenario"
        + (f", episodes cut at {run.max_steps} ticks" if run.max_steps else "")
        + ". Episode i of scenario s is reset with SeedSequence([seed, crc32(s), i]): every operator meets the "
        "same layouts and cameras.\n",
        *pools,
        f"Rates ({rates}; the oracle's collision rate): fraction of the episodes [{CI_LEVEL:.0%} Wilson score "
        "interval] (k/n episodes); a pooled row pools the counts. Collision rate: episodes with at least one "
        "collision (collision_count > 0); unsafe-contact rate: episodes with a contact faster than the body "
        "region's ISO/TS 15066 permissible contact speed (max PFL speed ratio > 1). Every other cell: mean over "
        f"the episodes [{CI_LEVEL:.0%} bootstrap CI of the mean, BCa, {CI_RESAMPLES} resamples, fixed seed]; "
        "`task error RMS after first convergence` (from the first tick below 5 px on) over the episodes that "
        "converged (summary.csv's `_n`).\n",
        labels_note(oracle or {}, cache),
        *([shield_note()] if rows and rows[0].shield_axis else []),
        format_table(rows),
    ]
    return "\n".join(lines) + "\n"
