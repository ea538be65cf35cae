"""The evaluation's figures: collision rate with CIs, per-episode distributions of clearance and task error, and with
the shield axis the per-shield comparison (collision rate, intervention and stop time, the task's cost)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from avnsi_gym.experiments.evaluate.grid import FIXED_SPLIT, SPLIT_PREFIX, Unit
from avnsi_gym.experiments.evaluate.log import FILES
from avnsi_gym.experiments.evaluate.summary import (
    ALL_METRICS,
    ORACLE,
    Cells,
    MetricSummary,
    SummaryRow,
    metric_values,
)
from avnsi_gym.experiments.io import atomic_savefig
from avnsi_gym.experiments.stats import CI_LEVEL

_COLORS = [f"C{i}" for i in range(10)]
_DPI = 120
#: a group of boxes on the x axis: its tick label and one list of values per series
Distribution = tuple[str, list[list[float]]]
#: one bar or box of a group: (operator, shield); the shield None in a grid without the shield axis
Series = tuple[str, str | None]
#: the figures' keys in ``FILES`` (the shield figure only with the shield axis)
FIGURE_KEYS = ("collision_rate_figure", "min_clearance_figure", "task_error_figure", "shield_figure")
#: the panels of the shield figure: summary metric names
SHIELD_PANELS = (
    "collision_rate",
    "shield_intervention_s",
    "protective_stop_s",
    "convergence_rate",
    "first_convergence_s",
    "task_error_rms_near_person_px",
)


def _label(scenario: str, split: str) -> str:
    return scenario if split == FIXED_SPLIT or scenario.startswith(SPLIT_PREFIX) else f"{scenario}\n({split})"


def _series_label(series: Series) -> str:
    op, shield = series
    return op if shield is None else f"{op}, {shield}"


def _x(j: int, i: int, width: float) -> float:
    """Where series ``i``'s bar or box of group ``j`` sits (``width``: one series' share of a group)."""
    return j - 0.4 + width * (i + 0.5)


def _axes(n_groups: int, series: list[Series], scale: float) -> tuple[Any, Any, float]:
    """A figure as wide as ``n_groups`` groups of the series' bars or boxes need, its axes, one series' width."""
    from matplotlib.figure import Figure

    width_in = max(5.0, scale * n_groups * max(1, len(series)) / 2 + 2)
    fig = Figure(figsize=(width_in, 4), constrained_layout=True)
    return fig, fig.add_subplot(), 0.8 / len(series)


def _save(fig: Any, ax: Any, path: Path, ticks: list[str], ylabel: str, title: str) -> Path:
    ax.set_xticks(range(len(ticks)), ticks, fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return atomic_savefig(fig, path, dpi=_DPI)


def _short(y: float) -> str:
    """A bar's annotation: two significant digits, whole numbers from 100 on."""
    return f"{y:.0f}" if abs(y) >= 100 else f"{y:.2g}"


def _bars(
    ax: Any,
    xs: list[float],
    stats: list[MetricSummary],
    width: float,
    color: str,
    label: str | None,
    fmt: str | None = None,
) -> None:
    """Bars of the summaries with their intervals, each annotated with its value (one without a value is left
    out)."""
    shown = [(x, s) for x, s in zip(xs, stats, strict=True) if s.mean is not None]
    if not shown:
        ax.bar([], [], width, color=color, label=label)
        return
    xs_, ys = [x for x, _ in shown], [s.mean for _, s in shown]
    cis = [s.ci or (s.mean, s.mean) for _, s in shown]
    err = [[y - lo for y, (lo, _) in zip(ys, cis, strict=True)], [hi - y for y, (_, hi) in zip(ys, cis, strict=True)]]
    ax.bar(xs_, ys, width, yerr=err, capsize=3, color=color, label=label)
    for x, y in zip(xs_, ys, strict=True):
        text = _short(y) if fmt is None else f"{y:{fmt}}"
        ax.annotate(text, (x, y), xytext=(0, 2), textcoords="offset points", ha="center", fontsize=7)


def collision_rate_figure(path: Path, rows: Sequence[SummaryRow], series: list[Series]) -> Path:
    """Bars of the collision rate with Wilson intervals, per scenario (and group) and series."""
    cols = list(dict.fromkeys((r.scenario, r.split) for r in rows))
    fig, ax, width = _axes(len(cols), series, 1.4)
    rate = {(r.operator, r.shield, r.scenario, r.split): r.metrics["collision_rate"] for r in rows}
    for i, s in enumerate(series):
        xs = [_x(j, i, width) for j in range(len(cols))]
        _bars(ax, xs, [rate[(*s, *c)] for c in cols], width, _COLORS[i % 10], _series_label(s), ".2f")
    ax.set_ylim(0, 1.05)
    ylabel = "collision rate (episodes with a collision)"
    return _save(fig, ax, path, [_label(*c) for c in cols], ylabel, f"collision rate, {CI_LEVEL:.0%} Wilson interval")


def distribution_figure(path: Path, ylabel: str, title: str, groups: list[Distribution], series: list[Series]) -> Path:
    """Box plots with the episodes as jittered dots, per group and series."""
    fig, ax, width = _axes(len(groups), series, 1.2)
    rng = np.random.default_rng(0)
    for j, (_, per_series) in enumerate(groups):
        for i, vals in enumerate(per_series):
            if not vals:
                continue
            x = _x(j, i, width)
            bp = ax.boxplot([vals], positions=[x], widths=width * 0.8, patch_artist=True, showfliers=False)
            for patch in bp["boxes"]:
                patch.set(facecolor=_COLORS[i % 10], alpha=0.35)
            ax.scatter(x + rng.uniform(-0.25, 0.25, len(vals)) * width, vals, s=8, color=_COLORS[i % 10], zorder=3)
    for i, s in enumerate(series):
        ax.scatter([], [], color=_COLORS[i % 10], label=_series_label(s))
    return _save(fig, ax, path, [g[0] for g in groups], ylabel, title)


def _oracle_line(ax: Any, oracle: SummaryRow | None, first: bool) -> None:
    """The oracle's collision rate (shield-independent, one per scenario column) as a dashed line."""
    rate = oracle.metrics["collision_rate"].mean if oracle is not None else None
    if rate is not None:
        ax.axhline(rate, color="k", ls="--", lw=1.0, label="oracle" if first else None)


def shield_figure(path: Path, rows: Sequence[SummaryRow], operators: list[str], shields: list[str]) -> Path:
    """Grouped bars per scenario column (a row of panels each) and metric (:data:`SHIELD_PANELS`, a panel each):
    one group per operator, one bar per shield, with the rate's Wilson interval or the mean's bootstrap CI; the
    oracle's collision rate as a dashed line. A bar without a value (no episode converged, nobody came near) is
    left out."""
    from matplotlib.figure import Figure

    cols = list(dict.fromkeys((r.scenario, r.split) for r in rows))
    by = {(r.operator, r.shield, r.scenario, r.split): r for r in rows}
    width = 0.8 / len(shields)
    fig = Figure(figsize=(2.7 * len(SHIELD_PANELS), 2.4 * len(cols) + 0.6), constrained_layout=True)
    axes = fig.subplots(len(cols), len(SHIELD_PANELS), squeeze=False)
    for r, col in enumerate(cols):
        for c, name in enumerate(SHIELD_PANELS):
            ax = axes[r][c]
            for i, shield in enumerate(shields):
                xs = [_x(j, i, width) for j in range(len(operators))]
                stats = [by[(op, shield, *col)].metrics[name] for op in operators]
                _bars(ax, xs, stats, width, _COLORS[i % 10], shield if (r, c) == (0, 0) else None)
            if ALL_METRICS[name].rate:
                ax.set_ylim(0, 1.05)
            if name == "collision_rate":
                _oracle_line(ax, by.get((ORACLE, None, *col)), first=r == 0)
            ax.set_xticks(range(len(operators)), operators, fontsize=8)
            ax.set_xlim(-0.5, len(operators) - 0.5)
            ax.grid(axis="y", alpha=0.3)
            ax.set_title(f"{ALL_METRICS[name].label}\n{_label(*col)}".replace("\n(", " ("), fontsize=8)
    ncols = len(shields) + any(r.operator == ORACLE and r.metrics["collision_rate"].mean is not None for r in rows)
    fig.legend(loc="outside upper center", ncols=ncols, fontsize=8, title="shield", title_fontsize=8)
    return atomic_savefig(fig, path, dpi=_DPI)


def _values(cells: Cells, s: Series, units: list[Unit], metric: str) -> list[float]:
    return metric_values([r for u in units for r in cells.get((*s, *u.key), [])], metric)


def _per_unit(cells: Cells, series: list[Series], units: list[Unit], metric: str) -> list[Distribution]:
    return [(_label(u.label, u.split), [_values(cells, s, [u], metric) for s in series]) for u in units]


def write_figures(
    out: Path,
    rows: Sequence[SummaryRow],
    cells: Cells,
    operators: list[str],
    units: list[Unit],
    shields: list[str] | None = None,
) -> list[str]:
    """Write the figures into ``out`` (their names: ``FILES``; the shield figure with ``shields`` only); return the
    keys of those written."""
    series: list[Series] = [(op, shield) for op in operators for shield in shields or [None]]
    collision_rate_figure(out / FILES["collision_rate_figure"], rows, series)
    clearance = _per_unit(cells, series, units, "min_clearance_m")
    ylabel, title = "min clearance per episode [m]", "clearance distributions"
    distribution_figure(out / FILES["min_clearance_figure"], ylabel, title, clearance, series)
    pooled = ("all scenarios", [_values(cells, s, units, "task_error_rms_px") for s in series])
    errors = [pooled, *_per_unit(cells, series, units, "task_error_rms_px")]
    ylabel, title = "task error RMS per episode [px]", "task error by operator"
    distribution_figure(out / FILES["task_error_figure"], ylabel, title, errors, series)
    if shields is None:
        return list(FIGURE_KEYS[:3])
    shield_figure(out / FILES["shield_figure"], rows, operators, shields)
    return list(FIGURE_KEYS)
