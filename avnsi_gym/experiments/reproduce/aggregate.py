"""Statistics over the cameras: from the episodes' results to :class:`ReproduceResults` (without figures). The
``_task1_*`` and ``_task2_*`` helpers each return a part of the keyword arguments of :class:`Task1Stats` or
:class:`Task2Stats`; an L_z row repeats two of those parts with the prefixes ``task1_`` and ``task2_``."""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from avnsi_gym.config import load_config
from avnsi_gym.control import ControllerConfig
from avnsi_gym.experiments.reproduce.episode import Runs
from avnsi_gym.experiments.reproduce.plan import (
    ADAPTIVE,
    FEEDFORWARD,
    NO_ADAPTATION,
    NO_INPUT,
    SENSITIVITY_L_Z_FACTORS,
    TASK1,
    TASK2,
    l_z_variant,
)
from avnsi_gym.experiments.reproduce.results import (
    AdaptiveTask1Summary,
    Durations,
    LzSensitivityRow,
    ReproduceResults,
    Setup,
    Task1Camera0,
    Task1CameraRow,
    Task1Stats,
    Task1Summary,
    Task2Camera0,
    Task2CameraRow,
    Task2Stats,
    Task2Summary,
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

#: keyword arguments of a statistics dataclass, part of them
Part = dict[str, Any]


def _summaries(runs: Runs, task: str, variant: str, seeds: list[int]) -> list:
    return [runs[(task, variant, seed)].summary for seed in seeds]


def _max_abs_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest |a - b| over the ticks both runs have (per column for 2-D arrays)."""
    n = min(len(a), len(b))
    return np.max(np.abs(a[:n] - b[:n]), axis=0)


def _settling_times(runs: list[Task1Summary], suffix: str = "") -> Part:
    """Median and IQR of the times to 5 px and 1 px (``suffix`` "_no_adapt" for the runs without adaptation)."""
    t5_median, t5_iqr = quantiles_none_as_inf([r.t5_s for r in runs])
    t1_median, t1_iqr = quantiles_none_as_inf([r.t1_s for r in runs])
    return {
        f"t5_median{suffix}_s": t5_median,
        f"t5_iqr{suffix}_s": t5_iqr,
        f"t1_median{suffix}_s": t1_median,
        f"t1_iqr{suffix}_s": t1_iqr,
    }


def _adapt_faster(adaptive: list[Task1Summary], fixed: list[Task1Summary]) -> list[bool]:
    """Per camera: does the adaptive run reach 5 px sooner than the one without adaptation (never = +inf)?"""
    return [time_or_inf(a.t5_s) < time_or_inf(n.t5_s) for a, n in zip(adaptive, fixed, strict=True)]


def _task1_settling(adaptive: list[Task1Summary], fixed: list[Task1Summary]) -> Part:
    """The settling times with adaptation and the fraction of cameras where adaptation is faster."""
    return {**_settling_times(adaptive), "adapt_faster_fraction": float(np.mean(_adapt_faster(adaptive, fixed)))}


def _task1_convergence(adaptive: list[Task1Summary], fixed: list[Task1Summary], runs: Runs, seeds: list[int]) -> Part:
    e0 = median_or_none([r.initial_error_px for r in adaptive])
    k_p = runs[(TASK1, ADAPTIVE, 0)].setup.K_p
    return {
        **_task1_settling(adaptive, fixed),
        **_settling_times(fixed, "_no_adapt"),
        "t5_median_ci_s": median_ci([r.t5_s for r in adaptive]),
        "adapt_faster_count": int(np.sum(_adapt_faster(adaptive, fixed))),
        "not_settled_5px": sum(r.t5_s is None for r in adaptive),
        "not_settled_5px_no_adapt": sum(r.t5_s is None for r in fixed),
        "not_settled_1px": sum(r.t1_s is None for r in adaptive),
        "not_settled_1px_no_adapt": sum(r.t1_s is None for r in fixed),
        "initial_error_median_px": e0,
        "K_p": k_p,
        # exact-model reference: |e| = e0 exp(-K_p t) reaches 5 px at ln(e0 / 5) / K_p
        "exact_model_t5_s": float(np.log(e0 / 5.0) / k_p) if e0 and e0 > 5.0 else 0.0,
        "exact_model_t1_s": float(np.log(e0 / 1.0) / k_p) if e0 and e0 > 1.0 else 0.0,
        "camera_distance_median_m": median_or_none([runs[(TASK1, ADAPTIVE, i)].setup.camera_distance_m for i in seeds]),
    }


def _task1_interaction(adaptive: list[AdaptiveTask1Summary]) -> Part:
    max_errors = [r.max_error_during_input_px for r in adaptive]
    offsets = {
        label: [r.marker_offset_error_px[label] for r in adaptive] for label in adaptive[0].marker_offset_error_px
    }
    return {
        "max_error_during_input_px": max_or_none(max_errors),
        "median_max_error_during_input_px": median_or_none(max_errors),
        "max_error_during_input_cameras": sum(v is not None for v in max_errors),
        "marker_offset_error_median_px": {k: median_or_none(v) for k, v in offsets.items()},
        "marker_offset_error_max_px": {k: max_or_none(v) for k, v in offsets.items()},
        "max_null_space_leak_m_s": max_or_none([r.max_null_space_leak_m_s for r in adaptive]),
        "saturated_cameras": sum(r.saturated_steps > 0 for r in adaptive),
    }


def _task1_depth(adaptive: list[AdaptiveTask1Summary]) -> Part:
    started_low = [r.depth_hat_initial_m < r.depth_true_initial_m for r in adaptive]
    approaches = [
        abs(r.depth_hat_final_m - r.depth_true_final_m) < abs(r.depth_hat_initial_m - r.depth_true_initial_m)
        for r in adaptive
    ]
    raises = [r.adapt_raises_depth_when_error_falls_fraction for r in adaptive]
    until_t1 = [r.adapt_depth_change_until_t1_m for r in adaptive]
    return {
        "adapt_raises_depth_when_error_falls_fraction_min": min((v for v in raises if v is not None), default=None),
        "adapt_depth_change_until_t1_median_m": median_or_none(until_t1),
        "adapt_depth_change_until_t1_min_m": min(until_t1),
        "adapt_depth_change_after_t1_max_m": max_or_none([r.adapt_depth_change_after_t1_m for r in adaptive]),
        "depth_hat_approaches_truth_fraction": float(np.mean(approaches)),
        "depth_hat_approaches_truth_if_started_low_fraction": fraction_where(approaches, started_low),
        "depth_hat_approaches_truth_if_started_high_fraction": fraction_where(approaches, [not v for v in started_low]),
        "depth_hat_started_low_fraction": float(np.mean(started_low)),
    }


def _task1_row(seed: int, adaptive: Task1Summary, fixed: Task1Summary) -> Task1CameraRow:
    """Camera ``seed``'s row: the adaptive run's fields of the same name and the settling times without."""
    return Task1CameraRow(
        seed=seed,
        t5_no_adapt_s=fixed.t5_s,
        t1_no_adapt_s=fixed.t1_s,
        **{f.name: getattr(adaptive, f.name) for f in fields(Task1CameraRow) if hasattr(adaptive, f.name)},
    )


def task1_stats(runs: Runs, seeds: list[int]) -> Task1Stats:
    """Task 1 and its ablation over the cameras ``seeds``."""
    adaptive = _summaries(runs, TASK1, ADAPTIVE, seeds)
    fixed = _summaries(runs, TASK1, NO_ADAPTATION, seeds)
    with_input, without_input = runs[(TASK1, ADAPTIVE, 0)], runs[(TASK1, NO_INPUT, 0)]
    effect_px = float(_max_abs_difference(with_input.error_px, without_input.error_px))
    return Task1Stats(
        **_task1_convergence(adaptive, fixed, runs, seeds),
        **_task1_interaction(adaptive),
        **_task1_depth(adaptive),
        seed0=Task1Camera0(adaptive[0], fixed[0], without_input.summary, effect_px),
        per_camera=tuple(_task1_row(i, a, b) for i, a, b in zip(seeds, adaptive, fixed, strict=True)),
    )


def _task2_tracking(adaptive: list[Task2Summary], fixed: list[Task2Summary]) -> Part:
    """RMS (median, IQR, CI of the median) and max after the first lap, the depth ratio and the fraction of cameras
    where adaptation lowers the RMS."""
    rms = [r.rms_after_first_lap_px for r in adaptive]
    lower = [a.rms_after_first_lap_px < n.rms_after_first_lap_px for a, n in zip(adaptive, fixed, strict=True)]
    return {
        "rms_px": median_or_none(rms),
        "rms_iqr_px": quantiles_none_as_inf(rms)[1],
        "rms_median_ci_px": median_ci(rms),
        "max_px": max_or_none([r.max_after_first_lap_px for r in adaptive]),
        "depth_ratio_median": median_or_none([r.depth_ratio_after_first_lap for r in adaptive]),
        "adapt_lower_rms_fraction": float(np.mean(lower)),
    }


def _task2_lag(adaptive: list[Task2Summary], fixed: list[Task2Summary], runs: Runs) -> Part:
    setup = runs[(TASK2, ADAPTIVE, 0)].setup
    speed = 2 * np.pi * setup.circle_radius_px / setup.circle_period_s
    rms_fixed = [r.rms_after_first_lap_px for r in fixed]
    inverse_ratios = [1.0 / r.depth_ratio_after_first_lap if r.depth_ratio_after_first_lap else None for r in adaptive]
    return {
        "rms_no_adapt_px": median_or_none(rms_fixed),
        "rms_iqr_no_adapt_px": quantiles_none_as_inf(rms_fixed)[1],
        "max_no_adapt_px": max_or_none([r.max_after_first_lap_px for r in fixed]),
        "rms_during_input_px": median_or_none([r.rms_after_first_lap_input_px for r in adaptive]),
        "rms_without_input_px": median_or_none([r.rms_after_first_lap_no_input_px for r in adaptive]),
        "max_null_space_leak_m_s": max_or_none([r.max_null_space_leak_m_s for r in adaptive]),
        "first_lap_end_s": setup.circle_t0_s + setup.circle_period_s,
        "K_p": setup.K_p,
        "c_d": setup.c_d,
        "target_speed_px_s": float(speed),
        "exact_model_lag_px": float(speed / setup.K_p),
        "depth_ratio_median_no_adapt": median_or_none([r.depth_ratio_after_first_lap for r in fixed]),
        "rms_vs_inverse_depth_ratio_corr": pearson_or_none(
            [r.rms_after_first_lap_px for r in adaptive], inverse_ratios
        ),
    }


def _input_effect_px(runs: Runs, seed: int) -> float:
    """Largest |e| difference between camera ``seed``'s adaptive Task 2 runs with and without human input."""
    return float(_max_abs_difference(runs[(TASK2, ADAPTIVE, seed)].error_px, runs[(TASK2, NO_INPUT, seed)].error_px))


def _task2_input_effect(runs: Runs, adaptive: list[Task2Summary], no_input_seeds: list[int]) -> Part:
    without = _summaries(runs, TASK2, NO_INPUT, no_input_seeds)
    effects = [_input_effect_px(runs, i) for i in no_input_seeds]
    contact = [adaptive[i].contact_steps + z.contact_steps > 0 for i, z in zip(no_input_seeds, without, strict=True)]
    worst = int(np.argmax(effects))
    return {
        "rms_no_input_px": median_or_none([r.rms_after_first_lap_px for r in without]),
        "max_no_input_px": max_or_none([r.max_after_first_lap_px for r in without]),
        "rms_no_input_same_cameras_px": median_or_none([adaptive[i].rms_after_first_lap_px for i in no_input_seeds]),
        "no_input_cameras": len(no_input_seeds),
        "input_effect_max_px": float(np.max(effects)),
        "input_effect_median_px": float(np.median(effects)),
        "input_effect_worst_camera": no_input_seeds[worst],
        "input_effect_worst_contact_steps": adaptive[no_input_seeds[worst]].contact_steps,
        "input_effect_worst_contact_steps_no_input": without[worst].contact_steps,
        "input_effect_max_without_contact_px": max_or_none([e for e, c in zip(effects, contact, strict=True) if not c]),
        "cameras_with_contact": int(np.sum(contact)),
        "contact_cameras_adaptive": sum(r.contact_steps > 0 for r in adaptive),
        "cost_steps_median": median_or_none([r.cost_steps for r in adaptive]),
        "cost_steps_no_input_median": median_or_none([r.cost_steps for r in without]),
    }


def _task2_row(runs: Runs, seed: int, adaptive: Task2Summary, fixed: Task2Summary) -> Task2CameraRow:
    without = runs[(TASK2, NO_INPUT, seed)].summary if (TASK2, NO_INPUT, seed) in runs else None
    return Task2CameraRow(
        seed=seed,
        rms_px=adaptive.rms_after_first_lap_px,
        rms_no_adapt_px=fixed.rms_after_first_lap_px,
        max_px=adaptive.max_after_first_lap_px,
        max_no_adapt_px=fixed.max_after_first_lap_px,
        contact_steps=adaptive.contact_steps,
        contact_steps_no_input=None if without is None else without.contact_steps,
        rms_no_input_px=None if without is None else without.rms_after_first_lap_px,
        input_effect_max_px=None if without is None else _input_effect_px(runs, seed),
    )


def task2_stats(runs: Runs, seeds: list[int]) -> Task2Stats:
    """Task 2 over the cameras ``seeds`` (the no-input comparison over those that have that run)."""
    adaptive = _summaries(runs, TASK2, ADAPTIVE, seeds)
    fixed = _summaries(runs, TASK2, NO_ADAPTATION, seeds)
    no_input_seeds = [i for i in seeds if (TASK2, NO_INPUT, i) in runs]
    with_input, without = runs[(TASK2, ADAPTIVE, 0)], runs[(TASK2, NO_INPUT, 0)]
    deviation = tuple(_max_abs_difference(with_input.trajectory["q"], without.trajectory["q"]).tolist())
    feedforward = [r.rms_after_first_lap_px for r in _summaries(runs, TASK2, FEEDFORWARD, seeds)]
    return Task2Stats(
        **_task2_tracking(adaptive, fixed),
        rms_feedforward_px=median_or_none(feedforward),
        rms_iqr_feedforward_px=quantiles_none_as_inf(feedforward)[1],
        rms_median_ci_feedforward_px=median_ci(feedforward),
        **_task2_lag(adaptive, fixed, runs),
        **_task2_input_effect(runs, adaptive, no_input_seeds),
        seed0=Task2Camera0(adaptive[0], fixed[0], without.summary, deviation),
        per_camera=tuple(_task2_row(runs, i, a, b) for i, a, b in zip(seeds, adaptive, fixed, strict=True)),
    )


def _l_z_row(runs: Runs, seeds: list[int], factor: float) -> LzSensitivityRow:
    """The row of one L_z factor: factor 1 is the main adaptive runs, compared with the same runs without."""
    task1_l_z, task2_l_z = (factor * runs[(task, ADAPTIVE, 0)].setup.L_z for task in (TASK1, TASK2))
    task1 = _summaries(runs, TASK1, ADAPTIVE if factor == 1.0 else l_z_variant(task1_l_z), seeds)
    task2 = _summaries(runs, TASK2, ADAPTIVE if factor == 1.0 else l_z_variant(task2_l_z), seeds)
    return LzSensitivityRow(
        factor=factor,
        task1_L_z=task1_l_z,
        task2_L_z=task2_l_z,
        **{f"task1_{k}": v for k, v in _task1_settling(task1, _summaries(runs, TASK1, NO_ADAPTATION, seeds)).items()},
        **{f"task2_{k}": v for k, v in _task2_tracking(task2, _summaries(runs, TASK2, NO_ADAPTATION, seeds)).items()},
    )


def aggregate(runs: Runs, cameras: int, sim_mode: str, quick: bool, durations: Durations) -> ReproduceResults:
    """Every statistic of the run over cameras ``0 .. cameras-1`` (no figures, no run info yet)."""
    seeds = list(range(cameras))
    paper_literal_L = float(load_config(ControllerConfig, "controller", "paper_literal").L_z)
    factors = sorted((1.0, *SENSITIVITY_L_Z_FACTORS))
    return ReproduceResults(
        sim_mode=sim_mode,
        cameras=cameras,
        seeds=tuple(seeds),
        quick=quick,
        durations_s=durations,
        setup=Setup(runs[(TASK1, ADAPTIVE, 0)].setup, runs[(TASK2, ADAPTIVE, 0)].setup, paper_literal_L),
        task1=task1_stats(runs, seeds),
        task2=task2_stats(runs, seeds),
        sensitivity={"L_z": tuple(_l_z_row(runs, seeds, factor) for factor in factors)},
    )
