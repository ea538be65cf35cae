"""The evaluation's figures: collision rate with CIs, and per-episode distributions of clearance and task error."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from avnsi_gym.experiments.evaluate.files import FILES
from avnsi_gym.experiments.evaluate.grid import FIXED_SPLIT, SPLIT_PREFIX, Unit
from avnsi_gym.experiments.evaluate.summary import Cells, SummaryRow, metric_values
from avnsi_gym.experiments.io import atomic_savefig
from avnsi_gym.experiments.stats import CI_LEVEL

_COLORS = [f"C{i}" for i in range(10)]
_DPI = 120
#: a group of boxes on the x axis: its tick label and one list of values per operator
Distribution = tuple[str, list[list[float]]]


def _label(scenario: str, split: str) -> str:
    return scenario if split == FIXED_SPLIT or scenario.startswith(SPLIT_PREFIX) else f"{scenario}\n({split})"


def _x(j: int, i: int, width: float) -> float:
    """Where operator ``i``'s bar or box of group ``j`` sits (``width``: one operator's share of a group)."""
    return j - 0.4 + width * (i + 0.5)


def collision_rate_figure(path: Path, rows: Sequence[SummaryRow], operators: list[str]) -> Path:
    """Bars of the collision rate with CIs, per scenario (and group) and operator."""
    from matplotlib.figure import Figure

    cols = list(dict.fromkeys((r.scenario, r.split) for r in rows))
    fig = Figure(figsize=(max(5.0, 1.4 * len(cols) * max(1, len(operators)) / 2 + 2), 4), constrained_layout=True)
    ax = fig.add_subplot()
    width = 0.8 / len(operators)
    for i, op in enumerate(operators):
        xs, ys, err = [], [], [[], []]
        for j, c in enumerate(cols):
            s = next(r for r in rows if r.operator == op and (r.scenario, r.split) == c).metrics["collision_rate"]
            if s.mean is None:
                continue
            lo, hi = s.ci
            xs.append(_x(j, i, width))
            ys.append(s.mean)
            err[0].append(s.mean - lo)
            err[1].append(hi - s.mean)
        ax.bar(xs, ys, width, yerr=err, capsize=3, color=_COLORS[i % 10], label=op)
        for x, y in zip(xs, ys, strict=True):
            ax.annotate(f"{y:.2f}", (x, y), xytext=(0, 2), textcoords="offset points", ha="center", fontsize=7)
    ax.set_xticks(range(len(cols)), [_label(*c) for c in cols], fontsize=8)
    ax.set_ylabel("collision rate (episodes with a collision)")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"collision rate, {CI_LEVEL:.0%} bootstrap CI")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return atomic_savefig(fig, path, dpi=_DPI)


def distribution_figure(path: Path, ylabel: str, title: str, groups: list[Distribution], operators: list[str]) -> Path:
    """Box plots with the episodes as jittered dots, per group and operator."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(5.0, 1.2 * len(groups) * max(1, len(operators)) / 2 + 2), 4), constrained_layout=True)
    ax = fig.add_subplot()
    width = 0.8 / len(operators)
    rng = np.random.default_rng(0)
    for j, (_, per_op) in enumerate(groups):
        for i, vals in enumerate(per_op):
            if not vals:
                continue
            x = _x(j, i, width)
            bp = ax.boxplot([vals], positions=[x], widths=width * 0.8, patch_artist=True, showfliers=False)
            for patch in bp["boxes"]:
                patch.set_facecolor(_COLORS[i % 10])
                patch.set_alpha(0.35)
            ax.scatter(x + rng.uniform(-0.25, 0.25, len(vals)) * width, vals, s=8, color=_COLORS[i % 10], zorder=3)
    for i, op in enumerate(operators):
        ax.scatter([], [], color=_COLORS[i % 10], label=op)
    ax.set_xticks(range(len(groups)), [g[0] for g in groups], fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return atomic_savefig(fig, path, dpi=_DPI)


def _per_unit(cells: Cells, operators: list[str], units: list[Unit], metric: str) -> list[Distribution]:
    return [
        (_label(u.label, u.split), [metric_values(cells.get((op, u.label, u.split), []), metric) for op in operators])
        for u in units
    ]


def _all_units(cells: Cells, operators: list[str], units: list[Unit], metric: str) -> Distribution:
    pooled = [[r for u in units for r in cells.get((op, u.label, u.split), [])] for op in operators]
    return ("all scenarios", [metric_values(rows, metric) for rows in pooled])


def write_figures(
    out: Path, rows: Sequence[SummaryRow], cells: Cells, operators: list[str], units: list[Unit]
) -> dict[str, str]:
    """Write the three figures into ``out``; returns ``FILES`` key -> path."""
    clearance = _per_unit(cells, operators, units, "min_clearance_m")
    errors = [
        _all_units(cells, operators, units, "task_error_rms_px"),
        *_per_unit(cells, operators, units, "task_error_rms_px"),
    ]
    paths = {
        "collision_rate_figure": collision_rate_figure(out / FILES["collision_rate_figure"], rows, operators),
        "min_clearance_figure": distribution_figure(
            out / FILES["min_clearance_figure"],
            "min clearance per episode [m]",
            "clearance distributions",
            clearance,
            operators,
        ),
        "task_error_figure": distribution_figure(
            out / FILES["task_error_figure"],
            "task error RMS per episode [px]",
            "task error by operator",
            errors,
            operators,
        ),
    }
    return {k: str(v) for k, v in paths.items()}
