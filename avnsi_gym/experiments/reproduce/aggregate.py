"""Statistics over the cameras: from the episodes' results to :class:`ReproduceResults` (without figures)."""

from __future__ import annotations

import numpy as np

from avnsi_gym.config import load_config
from avnsi_gym.control import ControllerConfig
from avnsi_gym.experiments.reproduce.episode import EpisodeResult
from avnsi_gym.experiments.reproduce.plan import (
    ADAPTIVE,
    NO_ADAPTATION,
    NO_INPUT,
    SENSITIVITY_L_Z_FACTORS,
    TASK1,
    TASK1_ID,
    TASK1_SCENARIO,
    TASK2,
    TASK2_ID,
    TASK2_SCENARIO,
    JobKey,
    l_z_variant,
)
from avnsi_gym.experiments.reproduce.results import (
    Durations,
    EpisodeSetup,
    LzSensitivityRow,
    PaperClaims,
    ReproduceResults,
    Sensitivity,
    Setup,
    Task1Camera0,
    Task1CameraRow,
    Task1Convergence,
    Task1Depth,
    Task1Interaction,
    Task1Stats,
    Task1Summary,
    Task2Camera0,
    Task2CameraRow,
    Task2InputEffect,
    Task2Lag,
    Task2Stats,
    Task2Summary,
    Task2Tracking,
    TaskSetup,
)
from avnsi_gym.experiments.stats import (
    fraction_where,
    max_or_none,
    median_ci,
    median_or_none,
    pearson_or_none,
    quantiles_none_as_inf,
    time_or_inf,
)

#: what the paper states (quoted beside our numbers in report.md)
PAPER = PaperClaims(
    task1_convergence_s=1.6,
    task1_steady_error_bound_px=27.0,
    control_hz=30.0,
    ablation="convergence without adaptation is slower",
    depth="the depth estimate is updated, becomes closer to the actual value, and adaptation stops when the "
    "position error reaches zero",
    task2="the error comes mainly from the periodic path following and is independent of the human input",
    task2_joints="joints 2 to 4 moved in response to the operator",
)

Runs = dict[JobKey, EpisodeResult]


def _summaries(runs: Runs, task: str, variant: str, seeds: list[int]) -> list:
    return [runs[(task, variant, seed)].summary for seed in seeds]


def _adapt_faster(adaptive: list[Task1Summary], fixed: list[Task1Summary]) -> list[bool]:
    """Per camera: does the adaptive run reach 5 px sooner than the one without adaptation (never = +inf)?"""
    return [time_or_inf(a.t5_s) < time_or_inf(n.t5_s) for a, n in zip(adaptive, fixed, strict=True)]


def _adapt_lower_rms(adaptive: list[Task2Summary], fixed: list[Task2Summary]) -> list[bool]:
    """Per camera: is the Task 2 RMS after the first lap lower with adaptation?"""
    return [a.rms_after_first_lap_px < n.rms_after_first_lap_px for a, n in zip(adaptive, fixed, strict=True)]


def _max_abs_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest |a - b| over the ticks both runs have (per column for 2-D arrays)."""
    n = min(len(a), len(b))
    return np.max(np.abs(a[:n] - b[:n]), axis=0)


# -- Task 1 ------------------------------------------------------------------------------------------------------


def _task1_convergence(
    adaptive: list[Task1Summary], fixed: list[Task1Summary], k_p: float, camera_distances_m: list[float]
) -> Task1Convergence:
    t5_median, t5_iqr = quantiles_none_as_inf([r.t5_s for r in adaptive])
    t1_median, t1_iqr = quantiles_none_as_inf([r.t1_s for r in adaptive])
    t5_median_fixed, t5_iqr_fixed = quantiles_none_as_inf([r.t5_s for r in fixed])
    t1_median_fixed, t1_iqr_fixed = quantiles_none_as_inf([r.t1_s for r in fixed])
    faster = _adapt_faster(adaptive, fixed)
    e0 = median_or_none([r.initial_error_px for r in adaptive])
    return Task1Convergence(
        t5_median_s=t5_median,
        t5_iqr_s=t5_iqr,
        t5_median_ci_s=median_ci([r.t5_s for r in adaptive]),
        t1_median_s=t1_median,
        t1_iqr_s=t1_iqr,
        t5_median_no_adapt_s=t5_median_fixed,
        t5_iqr_no_adapt_s=t5_iqr_fixed,
        t1_median_no_adapt_s=t1_median_fixed,
        t1_iqr_no_adapt_s=t1_iqr_fixed,
        not_settled_5px=sum(r.t5_s is None for r in adaptive),
        not_settled_5px_no_adapt=sum(r.t5_s is None for r in fixed),
        not_settled_1px=sum(r.t1_s is None for r in adaptive),
        not_settled_1px_no_adapt=sum(r.t1_s is None for r in fixed),
        adapt_faster_fraction=float(np.mean(faster)),
        adapt_faster_count=int(np.sum(faster)),
        initial_error_median_px=e0,
        K_p=k_p,
        # exact-model reference: |e| = e0 exp(-K_p t) reaches 5 px at ln(e0 / 5) / K_p
        exact_model_t5_s=float(np.log(e0 / 5.0) / k_p) if e0 and e0 > 5.0 else 0.0,
        exact_model_t1_s=float(np.log(e0 / 1.0) / k_p) if e0 and e0 > 1.0 else 0.0,
        camera_distance_median_m=median_or_none(camera_distances_m),
    )


def _task1_interaction(adaptive: list[Task1Summary]) -> Task1Interaction:
    max_errors = [r.max_error_during_input_px for r in adaptive]
    labels = list(adaptive[0].marker_offset_error_px)
    offsets = {label: [r.marker_offset_error_px[label] for r in adaptive] for label in labels}
    return Task1Interaction(
        max_error_during_input_px=max_or_none(max_errors),
        median_max_error_during_input_px=median_or_none(max_errors),
        max_error_during_input_cameras=sum(v is not None for v in max_errors),
        marker_offset_error_median_px={k: median_or_none(v) for k, v in offsets.items()},
        marker_offset_error_max_px={k: max_or_none(v) for k, v in offsets.items()},
        max_null_space_leak_m_s=max_or_none([r.safety.max_null_space_leak_m_s for r in adaptive]),
        saturated_cameras=sum(r.safety.saturated_steps > 0 for r in adaptive),
    )


def _task1_depth(adaptive: list[Task1Summary]) -> Task1Depth:
    depth = [r.depth_adaptation for r in adaptive]
    started_low = [r.depth_hat_initial_m < r.depth_true_initial_m for r in adaptive]
    approaches = [
        abs(r.depth_hat_final_m - r.depth_true_final_m) < abs(r.depth_hat_initial_m - r.depth_true_initial_m)
        for r in adaptive
    ]
    raises = [d.adapt_raises_depth_when_error_falls_fraction for d in depth]
    return Task1Depth(
        adapt_raises_depth_when_error_falls_fraction_min=min((v for v in raises if v is not None), default=None),
        adapt_depth_change_until_t1_median_m=median_or_none([d.adapt_depth_change_until_t1_m for d in depth]),
        adapt_depth_change_until_t1_min_m=min(d.adapt_depth_change_until_t1_m for d in depth),
        adapt_depth_change_after_t1_max_m=max_or_none([d.adapt_depth_change_after_t1_m for d in depth]),
        depth_hat_approaches_truth_fraction=float(np.mean(approaches)),
        depth_hat_approaches_truth_if_started_low_fraction=fraction_where(approaches, started_low),
        depth_hat_approaches_truth_if_started_high_fraction=fraction_where(approaches, [not v for v in started_low]),
        depth_hat_started_low_fraction=float(np.mean(started_low)),
    )


def _task1_row(seed: int, adaptive: Task1Summary, fixed: Task1Summary) -> Task1CameraRow:
    return Task1CameraRow(
        seed=seed,
        t5_s=adaptive.t5_s,
        t1_s=adaptive.t1_s,
        t5_no_adapt_s=fixed.t5_s,
        t1_no_adapt_s=fixed.t1_s,
        initial_error_px=adaptive.initial_error_px,
        max_error_during_input_px=adaptive.max_error_during_input_px,
        depth_hat_initial_m=adaptive.depth_hat_initial_m,
        depth_hat_final_m=adaptive.depth_hat_final_m,
        depth_true_final_m=adaptive.depth_true_final_m,
    )


def task1_stats(runs: Runs, seeds: list[int]) -> Task1Stats:
    """Task 1 and its ablation over the cameras ``seeds``."""
    adaptive = _summaries(runs, TASK1, ADAPTIVE, seeds)
    fixed = _summaries(runs, TASK1, NO_ADAPTATION, seeds)
    distances = [runs[(TASK1, ADAPTIVE, i)].setup.camera_distance_m for i in seeds]
    k_p = runs[(TASK1, ADAPTIVE, 0)].setup.K_p
    with_input, without_input = runs[(TASK1, ADAPTIVE, 0)], runs[(TASK1, NO_INPUT, 0)]
    camera0 = Task1Camera0(
        adaptive=adaptive[0],
        no_adaptation=fixed[0],
        no_input=without_input.summary,
        input_effect_max_px=float(_max_abs_difference(with_input.error_px, without_input.error_px)),
    )
    return Task1Stats(
        convergence=_task1_convergence(adaptive, fixed, k_p, distances),
        interaction=_task1_interaction(adaptive),
        depth=_task1_depth(adaptive),
        seed0=camera0,
        per_camera=tuple(_task1_row(i, a, b) for i, a, b in zip(seeds, adaptive, fixed, strict=True)),
    )


# -- Task 2 ------------------------------------------------------------------------------------------------------


def _task2_tracking(adaptive: list[Task2Summary], fixed: list[Task2Summary]) -> Task2Tracking:
    rms = [r.rms_after_first_lap_px for r in adaptive]
    rms_fixed = [r.rms_after_first_lap_px for r in fixed]
    return Task2Tracking(
        rms_px=median_or_none(rms),
        rms_no_adapt_px=median_or_none(rms_fixed),
        max_px=max_or_none([r.max_after_first_lap_px for r in adaptive]),
        max_no_adapt_px=max_or_none([r.max_after_first_lap_px for r in fixed]),
        rms_iqr_px=quantiles_none_as_inf(rms)[1],
        rms_median_ci_px=median_ci(rms),
        rms_iqr_no_adapt_px=quantiles_none_as_inf(rms_fixed)[1],
        rms_during_input_px=median_or_none([r.rms_after_first_lap_input_px for r in adaptive]),
        rms_without_input_px=median_or_none([r.rms_after_first_lap_no_input_px for r in adaptive]),
        adapt_lower_rms_fraction=float(np.mean(_adapt_lower_rms(adaptive, fixed))),
        max_null_space_leak_m_s=max_or_none([r.safety.max_null_space_leak_m_s for r in adaptive]),
    )


def _task2_lag(adaptive: list[Task2Summary], fixed: list[Task2Summary], setup: EpisodeSetup) -> Task2Lag:
    circle = setup.circle
    speed = 2 * np.pi * circle.circle_radius_px / circle.circle_period_s
    rms = [r.rms_after_first_lap_px for r in adaptive]
    ratios = [r.depth_ratio_after_first_lap for r in adaptive]
    inverse_ratios = [1.0 / v if v else None for v in ratios]  # z / z_hat
    return Task2Lag(
        first_lap_end_s=circle.circle_t0_s + circle.circle_period_s,
        K_p=setup.K_p,
        c_d=setup.c_d,
        target_speed_px_s=float(speed),
        exact_model_lag_px=float(speed / setup.K_p),
        depth_ratio_median=median_or_none(ratios),
        depth_ratio_median_no_adapt=median_or_none([r.depth_ratio_after_first_lap for r in fixed]),
        rms_vs_inverse_depth_ratio_corr=pearson_or_none(rms, inverse_ratios),
    )


def _task2_input_effect(runs: Runs, seeds: list[int], no_input_seeds: list[int]) -> Task2InputEffect:
    adaptive = _summaries(runs, TASK2, ADAPTIVE, seeds)
    without = _summaries(runs, TASK2, NO_INPUT, no_input_seeds)
    effects = [_input_effect_px(runs, i) for i in no_input_seeds]
    contact = [
        adaptive[i].safety.contact_steps + z.safety.contact_steps > 0
        for i, z in zip(no_input_seeds, without, strict=True)
    ]
    worst = int(np.argmax(effects))
    return Task2InputEffect(
        rms_no_input_px=median_or_none([r.rms_after_first_lap_px for r in without]),
        max_no_input_px=max_or_none([r.max_after_first_lap_px for r in without]),
        rms_no_input_same_cameras_px=median_or_none([adaptive[i].rms_after_first_lap_px for i in no_input_seeds]),
        no_input_cameras=len(no_input_seeds),
        input_effect_max_px=float(np.max(effects)),
        input_effect_median_px=float(np.median(effects)),
        input_effect_worst_camera=no_input_seeds[worst],
        input_effect_worst_contact_steps=adaptive[no_input_seeds[worst]].safety.contact_steps,
        input_effect_worst_contact_steps_no_input=without[worst].safety.contact_steps,
        input_effect_max_without_contact_px=max_or_none([e for e, c in zip(effects, contact, strict=True) if not c]),
        cameras_with_contact=int(np.sum(contact)),
        contact_cameras_adaptive=sum(r.safety.contact_steps > 0 for r in adaptive),
        cost_steps_median=median_or_none([r.safety.cost_steps for r in adaptive]),
        cost_steps_no_input_median=median_or_none([r.safety.cost_steps for r in without]),
    )


def _input_effect_px(runs: Runs, seed: int) -> float:
    """Largest |e| difference between camera ``seed``'s adaptive Task 2 runs with and without human input."""
    with_input, without = runs[(TASK2, ADAPTIVE, seed)].error_px, runs[(TASK2, NO_INPUT, seed)].error_px
    return float(_max_abs_difference(with_input, without))


def _task2_row(runs: Runs, seed: int, adaptive: Task2Summary, fixed: Task2Summary) -> Task2CameraRow:
    without = runs[(TASK2, NO_INPUT, seed)].summary if (TASK2, NO_INPUT, seed) in runs else None
    return Task2CameraRow(
        seed=seed,
        rms_px=adaptive.rms_after_first_lap_px,
        rms_no_adapt_px=fixed.rms_after_first_lap_px,
        max_px=adaptive.max_after_first_lap_px,
        max_no_adapt_px=fixed.max_after_first_lap_px,
        contact_steps=adaptive.safety.contact_steps,
        contact_steps_no_input=None if without is None else without.safety.contact_steps,
        rms_no_input_px=None if without is None else without.rms_after_first_lap_px,
        input_effect_max_px=None if without is None else _input_effect_px(runs, seed),
    )


def task2_stats(runs: Runs, seeds: list[int]) -> Task2Stats:
    """Task 2 over the cameras ``seeds`` (the no-input comparison over those that have that run)."""
    adaptive = _summaries(runs, TASK2, ADAPTIVE, seeds)
    fixed = _summaries(runs, TASK2, NO_ADAPTATION, seeds)
    no_input_seeds = [i for i in seeds if (TASK2, NO_INPUT, i) in runs]
    with_input, without = runs[(TASK2, ADAPTIVE, 0)], runs[(TASK2, NO_INPUT, 0)]
    joint_deviation = _max_abs_difference(with_input.trajectory["q"], without.trajectory["q"])
    camera0 = Task2Camera0(
        adaptive=adaptive[0],
        no_adaptation=fixed[0],
        no_input=without.summary,
        joint_deviation_from_no_input_rad=tuple(joint_deviation.tolist()),
    )
    return Task2Stats(
        tracking=_task2_tracking(adaptive, fixed),
        lag=_task2_lag(adaptive, fixed, with_input.setup),
        input_effect=_task2_input_effect(runs, seeds, no_input_seeds),
        seed0=camera0,
        per_camera=tuple(_task2_row(runs, i, a, b) for i, a, b in zip(seeds, adaptive, fixed, strict=True)),
    )


# -- sensitivity and the whole run -------------------------------------------------------------------------------


def _l_z_row(runs: Runs, seeds: list[int], factor: float, task1_l_z: float, task2_l_z: float) -> LzSensitivityRow:
    """The row of one L_z factor: factor 1 is the main adaptive runs, compared with the same runs without."""
    task1_variant = ADAPTIVE if factor == 1.0 else l_z_variant(factor * task1_l_z)
    task2_variant = ADAPTIVE if factor == 1.0 else l_z_variant(factor * task2_l_z)
    task1 = _summaries(runs, TASK1, task1_variant, seeds)
    task2 = _summaries(runs, TASK2, task2_variant, seeds)
    t5_median, t5_iqr = quantiles_none_as_inf([r.t5_s for r in task1])
    t1_median, t1_iqr = quantiles_none_as_inf([r.t1_s for r in task1])
    rms = [r.rms_after_first_lap_px for r in task2]
    return LzSensitivityRow(
        factor=factor,
        task1_L_z=factor * task1_l_z,
        task2_L_z=factor * task2_l_z,
        task1_t5_median_s=t5_median,
        task1_t5_iqr_s=t5_iqr,
        task1_t1_median_s=t1_median,
        task1_t1_iqr_s=t1_iqr,
        task1_adapt_faster_fraction=float(np.mean(_adapt_faster(task1, _summaries(runs, TASK1, NO_ADAPTATION, seeds)))),
        task2_rms_px=median_or_none(rms),
        task2_rms_iqr_px=quantiles_none_as_inf(rms)[1],
        task2_rms_median_ci_px=median_ci(rms),
        task2_max_px=max_or_none([r.max_after_first_lap_px for r in task2]),
        task2_depth_ratio_median=median_or_none([r.depth_ratio_after_first_lap for r in task2]),
        task2_adapt_lower_rms_fraction=float(
            np.mean(_adapt_lower_rms(task2, _summaries(runs, TASK2, NO_ADAPTATION, seeds)))
        ),
    )


def l_z_sensitivity(runs: Runs, seeds: list[int]) -> tuple[LzSensitivityRow, ...]:
    """One row per L_z factor (1 = the main runs, ascending): Task 1 settling and Task 2 lag on the same cameras."""
    task1_l_z = runs[(TASK1, ADAPTIVE, 0)].setup.L_z
    task2_l_z = runs[(TASK2, ADAPTIVE, 0)].setup.L_z
    return tuple(_l_z_row(runs, seeds, f, task1_l_z, task2_l_z) for f in sorted((1.0, *SENSITIVITY_L_Z_FACTORS)))


def aggregate(runs: Runs, cameras: int, sim_mode: str, quick: bool, durations: Durations) -> ReproduceResults:
    """Every statistic of the run over cameras ``0 .. cameras-1`` (no figures, no run info yet)."""
    seeds = list(range(cameras))
    setup = Setup(
        task1=TaskSetup(TASK1_ID, TASK1_SCENARIO, "paper", runs[(TASK1, ADAPTIVE, 0)].setup),
        task2=TaskSetup(TASK2_ID, TASK2_SCENARIO, "paper", runs[(TASK2, ADAPTIVE, 0)].setup),
        paper_literal_L=float(load_config(ControllerConfig, "controller", "paper_literal").L_z),
    )
    return ReproduceResults(
        sim_mode=sim_mode,
        cameras=cameras,
        seeds=tuple(seeds),
        quick=quick,
        durations_s=durations,
        setup=setup,
        paper=PAPER,
        task1=task1_stats(runs, seeds),
        task2=task2_stats(runs, seeds),
        sensitivity=Sensitivity(L_z=l_z_sensitivity(runs, seeds)),
    )
