"""Figures of the paper's results, from recorded trajectories (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from avnsi_gym.experiments.io import atomic_savefig  # noqa: E402
from avnsi_gym.experiments.rollout import Trajectory  # noqa: E402

JOINT_LABELS = [f"joint {i}" for i in range(1, 7)]
#: |d| above this counts as human input [rad/s]
INPUT_ACTIVE_EPS = 1e-9
#: the image frame is drawn with this margin around it [px]
IMAGE_MARGIN_PX = 20
GRID_ALPHA = 0.3


def _save(fig, path: Path) -> Path:
    """Save atomically as PNG with the number of top-level axes in its metadata (see :func:`figure_axes`)."""
    out = atomic_savefig(fig, path, dpi=150, metadata={"Axes": str(len(fig.axes))})
    plt.close(fig)
    return out


def figure_axes(path: Path) -> int:
    """Number of top-level axes of a figure written by this module (read back from the PNG)."""
    from PIL import Image

    with Image.open(path) as img:
        return int(img.info["Axes"])


def error_and_intent(traj: Trajectory, path: Path, title: str) -> Path:
    """Top: image error in x and y vs time; bottom: the human intent on each joint vs time."""
    t = traj["t_s"]
    e = traj["x_px"] - traj["x_d_px"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True, constrained_layout=True)
    _shade_input(ax1, traj)
    ax1.plot(t, e[:, 0], label="$e_x$")
    ax1.plot(t, e[:, 1], label="$e_y$")
    ax1.set_ylabel("image error [px]")
    ax1.set_title(title)
    ax1.legend(loc="upper right")
    ax1.grid(alpha=GRID_ALPHA)
    inset = ax1.inset_axes([0.33, 0.18, 0.38, 0.42])
    tail = t > 3.0
    inset.plot(t[tail], e[tail, 0])
    inset.plot(t[tail], e[tail, 1])
    inset.set_title("after 3 s [px]", fontsize=8)
    inset.tick_params(labelsize=7)
    for j in range(traj["d"].shape[1]):
        ax2.plot(t, traj["d"][:, j], label=JOINT_LABELS[j])
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("human intent $d$ [rad/s]")
    ax2.legend(ncol=3, fontsize=8, loc="upper right")
    ax2.grid(alpha=GRID_ALPHA)
    return _save(fig, path)


def image_trajectory(
    traj: Trajectory, path: Path, width_px: int, height_px: int, title: str, desired: np.ndarray | None = None
) -> Path:
    """The feature's path in the image frame, with start and target marked (image y down)."""
    x = traj["x_px"]
    fig, ax = plt.subplots(figsize=(6.4, 5.2), constrained_layout=True)
    _image_border(ax, width_px, height_px)
    if desired is not None:
        ax.plot(desired[:, 0], desired[:, 1], "--", color="tab:green", label="desired path")
    ax.plot(x[:, 0], x[:, 1], color="tab:blue", label="end-effector feature")
    ax.plot(*x[0], "o", color="tab:blue", label="start")
    xd = traj["x_d_px"][-1]
    ax.plot(*xd, "+", color="tab:red", ms=14, mew=2, label="target")
    _image_axes(ax, width_px, height_px, title)
    return _save(fig, path)


def _image_border(ax, width_px: int, height_px: int) -> None:
    """The image's border."""
    ax.add_patch(plt.Rectangle((0, 0), width_px, height_px, fill=False, lw=1.5, color="k"))


def _image_axes(ax, width_px: int, height_px: int, title: str, title_fontsize: float | None = None) -> None:
    """Image coordinates (y down, equal aspect, a margin around the frame), labels, title and legend."""
    ax.set_xlim(-IMAGE_MARGIN_PX, width_px + IMAGE_MARGIN_PX)
    ax.set_ylim(height_px + IMAGE_MARGIN_PX, -IMAGE_MARGIN_PX)
    ax.set_aspect("equal")
    ax.set_xlabel("u [px]")
    ax.set_ylabel("v [px]")
    ax.set_title(title, **({} if title_fontsize is None else {"fontsize": title_fontsize}))
    ax.legend(loc="upper left", fontsize=8)


def ablation(adaptive: Trajectory, fixed: Trajectory, path: Path, window_s: float = 6.5) -> Path:
    """Left: |e| during the first ``window_s`` with and without adaptation; right: depth estimate vs truth."""
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for traj, label in ((fixed, "without adaptation ($L_z = L_k = 0$)"), (adaptive, "with adaptation")):
        m = traj["t_s"] <= window_s
        ax1.plot(traj["t_s"][m], traj["task_error_px"][m], label=label)
    ax1.axhline(5.0, color="0.5", ls=":", lw=1, label="5 px")
    ax1.set_yscale("log")
    ax1.set_xlabel("time [s]")
    ax1.set_ylabel("|image error| [px]")
    ax1.set_title(f"convergence, first {window_s} s")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=GRID_ALPHA, which="both")
    ax2.plot(adaptive["t_s"], adaptive["depth_true_m"], label="true depth $z$")
    ax2.plot(adaptive["t_s"], adaptive["depth_hat_m"], label=r"estimated depth $\hat z$")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel("depth [m]")
    ax2.set_title("depth, whole Task 1 run")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=GRID_ALPHA)
    return _save(fig, path)


def _input_active(traj: Trajectory) -> np.ndarray:
    """Per tick: is the human input on?"""
    return np.linalg.norm(traj["d"], axis=1) > INPUT_ACTIVE_EPS


def _shade_input(ax, traj: Trajectory, label: str = "human input active") -> None:
    """Shade every contiguous stretch of time with |d| > 0 (one legend entry)."""
    active = _input_active(traj)
    t = traj["t_s"]
    edges = np.flatnonzero(np.diff(np.concatenate([[0], active.astype(int), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(t[a], t[b - 1], color="0.9", zorder=0, label=label if k == 0 else None)


def joint_angles(traj: Trajectory, path: Path, title: str, reference: Trajectory | None = None) -> Path:
    """The six joint angles vs time, one panel per joint (the paper's "Joint motions in task 2").

    ``reference`` (e.g. the same episode without human input) is drawn dashed for comparison.
    """
    t = traj["t_s"]
    q = traj["q"]
    fig, axes = plt.subplots(2, 3, figsize=(10, 5.2), sharex=True, constrained_layout=True)
    for j, ax in enumerate(axes.flat):
        _shade_input(ax, traj)
        if reference is not None:
            ax.plot(reference["t_s"], reference["q"][:, j], "--", color="0.4", lw=1, label="without human input")
        ax.plot(t, q[:, j], color=f"C{j}", label="with human input")
        ax.set_title(JOINT_LABELS[j])
        ax.set_ylabel(f"$q_{j + 1}$ [rad]")
        ax.grid(alpha=GRID_ALPHA)
        if j >= 3:
            ax.set_xlabel("time [s]")
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.suptitle(title)
    return _save(fig, path)


def tracking_error_comparison(
    runs: dict[str, Trajectory], path: Path, title: str, lap_start_s: float | None = None
) -> Path:
    """Top: |e| vs time of several runs of one task (e.g. adaptive / no adaptation / no human input);
    bottom: how far each other run's |e| is from the first run's, on a log scale [px]."""
    labels = list(runs)
    base = runs[labels[0]]
    styles = ["-", "-", "--", ":"]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True, constrained_layout=True)
    _shade_input(ax1, base)
    _shade_input(ax2, base)
    for i, (label, traj) in enumerate(runs.items()):
        ls = styles[i % len(styles)]
        ax1.plot(traj["t_s"], traj["task_error_px"], ls, color=f"C{i}", label=label, lw=1.2)
        if i > 0:
            n = min(len(traj["t_s"]), len(base["t_s"]))
            diff = np.abs(traj["task_error_px"][:n] - base["task_error_px"][:n])
            ax2.plot(traj["t_s"][:n], np.where(diff > 1e-7, diff, np.nan), ls, color=f"C{i}")
    for ax in (ax1, ax2):
        if lap_start_s is not None:
            ax.axvline(lap_start_s, color="k", ls=":", lw=1, label="end of first lap")
        ax.set_yscale("log")
        ax.grid(alpha=GRID_ALPHA, which="both")
    ax1.set_ylabel("|image error| [px]")
    ax1.set_title(title)
    ax1.legend(fontsize=7, loc="lower right")
    ax2.set_xlabel("time [s]")
    ax2.set_ylabel(f"| |e| − |e| {labels[0]} | [px]", fontsize=8)
    return _save(fig, path)


def circle_tracking(traj: Trajectory, path: Path, width_px: int, height_px: int, title: str, t0_s: float) -> Path:
    """Left: the feature's path in the image with the desired path (``x_d_px`` of every tick), start marked;
    right: the error vector ``x - x_d`` after ``t0_s`` (a path-following lag traces a small closed curve)."""
    x, xd, t = traj["x_px"], traj["x_d_px"], traj["t_s"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    _image_border(ax1, width_px, height_px)
    ax1.plot(x[:, 0], x[:, 1], color="tab:blue", lw=1.2, label="end-effector feature")
    ax1.plot(xd[:, 0], xd[:, 1], "--", color="tab:red", lw=1.2, label="desired path")
    ax1.plot(*x[0], "o", color="tab:blue", label="start")
    _image_axes(ax1, width_px, height_px, title, title_fontsize=10)
    m = t > t0_s
    e = x[m] - xd[m]
    active = _input_active(traj)[m]
    ax2.plot(e[:, 0], e[:, 1], color="tab:blue", lw=1, label="x − x_d")
    if active.any():
        ax2.plot(e[active, 0], e[active, 1], ".", color="tab:orange", ms=2, label="while human input active")
    ax2.plot(0, 0, "+", color="tab:red", ms=12, mew=2, label="zero error")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.set_xlabel("$e_u$ [px]")
    ax2.set_ylabel("$e_v$ [px]")
    ax2.invert_yaxis()
    ax2.set_title(f"tracking error after t = {t0_s:g} s", fontsize=10)
    ax2.legend(fontsize=8, loc="upper right")
    ax2.grid(alpha=GRID_ALPHA)
    return _save(fig, path)


def settling_distribution(
    times_s: dict[str, dict[str, list[float | None]]], path: Path, title: str, window_s: float | None = None
) -> Path:
    """One panel per threshold: box plot and the individual cameras of the settling time, one box per variant.

    ``times_s`` maps threshold label -> variant label -> one time per camera (None: did not settle); cameras
    that did not settle are drawn at ``window_s`` as crosses.
    """
    fig, axes = plt.subplots(1, len(times_s), figsize=(4.2 * len(times_s), 3.8), constrained_layout=True, squeeze=False)
    for ax, (thr_label, variants) in zip(axes.flat, times_s.items(), strict=False):
        for i, values in enumerate(variants.values()):
            v = np.array([np.nan if x is None else x for x in values], dtype=float)
            ok = np.isfinite(v)
            if ok.any():
                ax.boxplot(v[ok], positions=[i], widths=0.5, showfliers=False)
            jitter = (np.arange(len(v)) % 7 - 3) * 0.04
            ax.plot(i + jitter[ok], v[ok], ".", color=f"C{i}", alpha=0.7)
            if window_s is not None and (~ok).any():
                ax.plot(i + jitter[~ok], np.full((~ok).sum(), window_s), "x", color=f"C{i}", label="did not settle")
        ax.set_xticks(range(len(variants)), list(variants), fontsize=8)
        ax.set_ylabel(f"time to {thr_label} [s]")
        ax.set_title(f"{thr_label}, {len(next(iter(variants.values())))} cameras")
        ax.grid(alpha=GRID_ALPHA, axis="y")
    fig.suptitle(title)
    return _save(fig, path)


def _median_iqr_errorbar(ax, x, med, iqr, **kw) -> None:
    """Medians with IQR bars; points whose median or quartile is missing (did not settle) are left out."""
    ok = [i for i, (m, q) in enumerate(zip(med, iqr, strict=True)) if m is not None and None not in q]
    if not ok:
        return
    xs = np.array([x[i] for i in ok], dtype=float)
    m = np.array([med[i] for i in ok], dtype=float)
    lo = m - np.array([iqr[i][0] for i in ok], dtype=float)
    hi = np.array([iqr[i][1] for i in ok], dtype=float) - m
    ax.errorbar(xs, m, yerr=np.vstack([lo, hi]), marker="o", capsize=4, **kw)


def _gain_axis(ax, x, ylabel: str, title: str) -> None:
    """A log L_z axis labelled at the values run (plain numbers), with labels, legend and grid."""
    from matplotlib.ticker import NullLocator

    ax.set_xscale("log")
    ax.xaxis.set_minor_locator(NullLocator())
    ticks = sorted(set(float(v) for v in x))
    ax.set_xticks(ticks, [f"{v:g}" for v in ticks])
    ax.set_xlim(ticks[0] / 1.25, ticks[-1] * 1.25)
    ax.set_xlabel("depth adaptation gain $L_z$ (normalised units)")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=GRID_ALPHA)


def gain_sensitivity(
    rows: list[dict],
    path: Path,
    title: str,
    paper_convergence_s: float,
    no_adapt_rms_px: float | None,
    exact_model_lag_px: float,
) -> Path:
    """Left: Task 1 time to 5 px and 1 px vs L_z; right: Task 2 RMS lag vs L_z (medians over cameras, IQR bars).

    ``rows`` are ``results["sensitivity"]["L_z"]`` of :func:`avnsi_gym.experiments.reproduce.run_reproduce`.
    """
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.5, 3.9), constrained_layout=True)
    x1 = [r["task1_L_z"] for r in rows]
    _median_iqr_errorbar(
        ax1, x1, [r["task1_t5_median_s"] for r in rows], [r["task1_t5_iqr_s"] for r in rows], label="|e| < 5 px"
    )
    _median_iqr_errorbar(
        ax1, x1, [r["task1_t1_median_s"] for r in rows], [r["task1_t1_iqr_s"] for r in rows], label="|e| < 1 px"
    )
    ax1.axhline(paper_convergence_s, color="k", ls=":", label=f"paper: converged in {paper_convergence_s:g} s")
    _gain_axis(ax1, x1, "Task 1 settling time [s]", "Task 1: time to settle")
    x2 = [r["task2_L_z"] for r in rows]
    _median_iqr_errorbar(
        ax2,
        x2,
        [r["task2_rms_px"] for r in rows],
        [r["task2_rms_iqr_px"] for r in rows],
        label="with adaptation",
        color="C2",
    )
    if no_adapt_rms_px is not None:
        ax2.axhline(no_adapt_rms_px, color="C3", ls="--", label="without adaptation")
    ax2.axhline(exact_model_lag_px, color="k", ls=":", label="exact model: $v/K_p$")
    _gain_axis(ax2, x2, "Task 2 RMS |e| after the first lap [px]", "Task 2: path-following lag")
    fig.suptitle(title)
    return _save(fig, path)
