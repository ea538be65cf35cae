"""The figures of ``reproduce``: camera 0's trajectories and the statistics over the cameras."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from functools import partial
from pathlib import Path

from avnsi_gym.experiments import plots
from avnsi_gym.experiments.reproduce.episode import Runs
from avnsi_gym.experiments.reproduce.plan import ABLATION_WINDOW_S, ADAPTIVE, NO_ADAPTATION, NO_INPUT, TASK1, TASK2
from avnsi_gym.experiments.reproduce.results import FigureInfo, ReproduceResults

#: figure name (= file stem) -> title in results.json and report.md
FIGURES = {
    "task1_error_intent": "Task 1: image error (top) and human intent (bottom)",
    "task1_image_trajectory": "Task 1: end-effector feature in the image",
    "task1_ablation": "Ablation: convergence with and without adaptation, and depth",
    "task1_settling": "Task 1 over all cameras: time to 5 px and 1 px",
    "task2_error_intent": "Task 2: image error (top) and human intent (bottom)",
    "task2_image_trajectory": "Task 2: end-effector feature against the desired circle",
    "task2_joint_angles": "Task 2: joint angles",
    "task2_error_comparison": "Task 2: |e| with adaptation, without, and without human input",
    "sensitivity_L_z": "Sensitivity to the depth adaptation gain L_z: Task 1 settling and Task 2 lag",
}


def _error_and_image_figures(
    runs: Runs, results: ReproduceResults, out: Path, task: str, in_image: Callable[..., Path], image_title: str
) -> dict[str, Path]:
    """Camera 0's adaptive run of ``task``: its error and intent, and its feature in the image (``in_image``)."""
    trajectory = runs[(task, ADAPTIVE, 0)].trajectory
    label = f"Task {task[-1]} ({results.sim_mode}, camera 0)"
    width_px, height_px = getattr(results.setup, task).image_size_px
    return {
        f"{task}_error_intent": plots.error_and_intent(
            trajectory, out / f"{task}_error_intent.png", f"{label}: image error and human intent"
        ),
        f"{task}_image_trajectory": in_image(
            trajectory, out / f"{task}_image_trajectory.png", width_px, height_px, f"{label}: {image_title}"
        ),
    }


def _task1_figures(runs: Runs, results: ReproduceResults, out: Path) -> dict[str, Path]:
    per_camera, window_s = results.task1.per_camera, results.durations_s.task1_stats_window_s
    settling = {
        "|e| < 5 px": {
            "with adaptation": [p.t5_s for p in per_camera],
            "without": [p.t5_no_adapt_s for p in per_camera],
        },
        "|e| < 1 px": {
            "with adaptation": [p.t1_s for p in per_camera],
            "without": [p.t1_no_adapt_s for p in per_camera],
        },
    }
    fixed = runs[(TASK1, NO_ADAPTATION, 0)].trajectory
    return {
        **_error_and_image_figures(runs, results, out, TASK1, plots.image_trajectory, "feature in the image"),
        "task1_ablation": plots.ablation(
            runs[(TASK1, ADAPTIVE, 0)].trajectory, fixed, out / "task1_ablation.png", window_s=ABLATION_WINDOW_S
        ),
        "task1_settling": plots.settling_distribution(
            settling,
            out / "task1_settling.png",
            f"Task 1 ({results.sim_mode}): settling over {len(per_camera)} random cameras (first {window_s:g} s)",
            window_s=window_s,
        ),
    }


def _task2_figures(runs: Runs, results: ReproduceResults, out: Path) -> dict[str, Path]:
    runs_by_label = {
        "with adaptation": runs[(TASK2, ADAPTIVE, 0)].trajectory,
        "without adaptation": runs[(TASK2, NO_ADAPTATION, 0)].trajectory,
        "with adaptation, no human input": runs[(TASK2, NO_INPUT, 0)].trajectory,
    }
    label = f"Task 2 ({results.sim_mode}, camera 0)"
    in_image = partial(plots.circle_tracking, t0_s=results.setup.task2.circle_t0_s)
    return {
        **_error_and_image_figures(runs, results, out, TASK2, in_image, "feature and desired circle"),
        "task2_joint_angles": plots.joint_angles(
            runs_by_label["with adaptation"],
            out / "task2_joint_angles.png",
            f"{label}: joint angles",
            reference=runs_by_label["with adaptation, no human input"],
        ),
        "task2_error_comparison": plots.tracking_error_comparison(
            runs_by_label,
            out / "task2_error_comparison.png",
            f"{label}: |e| of three runs",
            lap_start_s=results.task2.first_lap_end_s,
        ),
    }


def draw_figures(runs: Runs, results: ReproduceResults, out: Path) -> dict[str, FigureInfo]:
    """Write every figure into ``out``; return name -> file, number of axes and title."""
    files = {
        **_task1_figures(runs, results, out),
        **_task2_figures(runs, results, out),
        "sensitivity_L_z": plots.gain_sensitivity(
            [asdict(row) for row in results.sensitivity["L_z"]],
            out / "sensitivity_L_z.png",
            f"Sensitivity to $L_z$ ({results.sim_mode}, {results.cameras} cameras; medians, IQR bars)",
            paper_convergence_s=results.paper.task1_convergence_s,
            no_adapt_rms_px=results.task2.rms_no_adapt_px,
            exact_model_lag_px=results.task2.exact_model_lag_px,
        ),
    }
    return {name: FigureInfo(file=p.name, axes=plots.figure_axes(p), title=FIGURES[name]) for name, p in files.items()}
