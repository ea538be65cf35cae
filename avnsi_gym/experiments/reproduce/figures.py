"""The figures of ``reproduce``: camera 0's trajectories and the statistics over the cameras."""

from __future__ import annotations

from pathlib import Path

from avnsi_gym.experiments import plots
from avnsi_gym.experiments.reproduce.episode import EpisodeResult
from avnsi_gym.experiments.reproduce.plan import (
    ABLATION_WINDOW_S,
    ADAPTIVE,
    NO_ADAPTATION,
    NO_INPUT,
    TASK1,
    TASK2,
    JobKey,
)
from avnsi_gym.experiments.reproduce.results import FigureInfo, ReproduceResults
from avnsi_gym.experiments.rollout import Trajectory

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


def _task1_figures(runs: dict[JobKey, EpisodeResult], results: ReproduceResults, out: Path) -> dict[str, Path]:
    adaptive = runs[(TASK1, ADAPTIVE, 0)].trajectory
    fixed = runs[(TASK1, NO_ADAPTATION, 0)].trajectory
    sim_mode = results.sim_mode
    width_px, height_px = results.setup.task1.episode.image_size_px
    per_camera = results.task1.per_camera
    window_s = results.durations_s.task1_stats_window_s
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
    return {
        "task1_error_intent": plots.error_and_intent(
            adaptive, out / "task1_error_intent.png", f"Task 1 ({sim_mode}, camera 0): image error and human intent"
        ),
        "task1_image_trajectory": plots.image_trajectory(
            adaptive,
            out / "task1_image_trajectory.png",
            width_px,
            height_px,
            f"Task 1 ({sim_mode}, camera 0): feature in the image",
        ),
        "task1_ablation": plots.ablation(adaptive, fixed, out / "task1_ablation.png", window_s=ABLATION_WINDOW_S),
        "task1_settling": plots.settling_distribution(
            settling,
            out / "task1_settling.png",
            f"Task 1 ({sim_mode}): settling over {len(per_camera)} random cameras (first {window_s:g} s)",
            window_s=window_s,
        ),
    }


def _task2_figures(runs: dict[JobKey, EpisodeResult], results: ReproduceResults, out: Path) -> dict[str, Path]:
    trajectories: dict[str, Trajectory] = {
        "with adaptation": runs[(TASK2, ADAPTIVE, 0)].trajectory,
        "without adaptation": runs[(TASK2, NO_ADAPTATION, 0)].trajectory,
        "with adaptation, no human input": runs[(TASK2, NO_INPUT, 0)].trajectory,
    }
    adaptive, without_input = trajectories["with adaptation"], trajectories["with adaptation, no human input"]
    sim_mode = results.sim_mode
    setup = results.setup.task2.episode
    width_px, height_px = setup.image_size_px
    return {
        "task2_error_intent": plots.error_and_intent(
            adaptive, out / "task2_error_intent.png", f"Task 2 ({sim_mode}, camera 0): image error and human intent"
        ),
        "task2_image_trajectory": plots.circle_tracking(
            adaptive,
            out / "task2_image_trajectory.png",
            width_px,
            height_px,
            f"Task 2 ({sim_mode}, camera 0): feature and desired circle",
            t0_s=setup.circle.circle_t0_s,
        ),
        "task2_joint_angles": plots.joint_angles(
            adaptive,
            out / "task2_joint_angles.png",
            f"Task 2 ({sim_mode}, camera 0): joint angles",
            reference=without_input,
        ),
        "task2_error_comparison": plots.tracking_error_comparison(
            trajectories,
            out / "task2_error_comparison.png",
            f"Task 2 ({sim_mode}, camera 0): |e| of three runs",
            lap_start_s=results.task2.lag.first_lap_end_s,
        ),
    }


def _sensitivity_figure(results: ReproduceResults, out: Path) -> Path:
    return plots.gain_sensitivity(
        [row.to_json() for row in results.sensitivity.L_z],
        out / "sensitivity_L_z.png",
        f"Sensitivity to $L_z$ ({results.sim_mode}, {results.cameras} cameras; medians, IQR bars)",
        paper_convergence_s=results.paper.task1_convergence_s,
        no_adapt_rms_px=results.task2.tracking.rms_no_adapt_px,
        exact_model_lag_px=results.task2.lag.exact_model_lag_px,
    )


def draw_figures(runs: dict[JobKey, EpisodeResult], results: ReproduceResults, out: Path) -> dict[str, FigureInfo]:
    """Write every figure into ``out``; return name -> file, number of axes and title."""
    files = {
        **_task1_figures(runs, results, out),
        **_task2_figures(runs, results, out),
        "sensitivity_L_z": _sensitivity_figure(results, out),
    }
    return {name: FigureInfo(file=p.name, axes=plots.figure_axes(p), title=FIGURES[name]) for name, p in files.items()}
