"""Typed results of ``reproduce``, from one episode's summary to the whole run: each field name is its results.json
key and results.json is :func:`dataclasses.asdict` of :class:`ReproduceResults`. "no_adapt": the runs without
adaptation; "no_input": adaptive with the ``none`` operator; "after the first lap": t > circle_t0_s + circle_period_s;
None: no such tick or camera, or a time never reached."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Generic, TypeVar

#: [25 %, 75 %] quantiles (None: a time never reached)
Quartiles = tuple[float | None, float | None]


@dataclass(frozen=True)
class EpisodeSummary:
    """What every episode's summary has: start and end depths, length, controller and contact counters."""

    initial_error_px: float
    depth_hat_initial_m: float
    depth_hat_final_m: float
    depth_true_final_m: float
    episode_s: float
    max_null_space_leak_m_s: float
    saturated_steps: int
    cost_steps: int  #: ticks in collision or inside the safety margin
    min_clearance_m: float
    collision_count: int
    contact_steps: int
    self_collision_steps: int


@dataclass(frozen=True)
class Task1Summary(EpisodeSummary):
    """One Task 1 episode; settling times are on the statistics window (None: did not settle)."""

    t5_s: float | None
    t1_s: float | None
    final_error_px: float
    max_error_during_input_px: float | None  #: None: the run has no tick with human input
    input_s: float
    depth_true_initial_m: float


@dataclass(frozen=True)
class AdaptiveTask1Summary(Task1Summary):
    """A Task 1 episode adaptive with the paper's operator: what the adaptation did to z_hat until t1 (when
    |e| < 1 px for good) and after, and the steady error an unmodelled marker offset would cause."""

    #: on ticks where |e| fell before t1, the fraction where the adaptation raised z_hat (None: no such tick)
    adapt_raises_depth_when_error_falls_fraction: float | None
    adapt_depth_change_until_t1_m: float  #: net change
    adapt_depth_change_after_t1_m: float  #: total |change|
    marker_offset_error_px: dict[str, float]  #: offset length label ("5cm") -> estimated steady error


@dataclass(frozen=True)
class Task2Summary(EpisodeSummary):
    """One Task 2 episode."""

    t5_s: float | None
    rms_after_first_lap_px: float | None
    max_after_first_lap_px: float | None
    rms_after_first_lap_input_px: float | None
    rms_after_first_lap_no_input_px: float | None
    #: mean z_hat / z after the first lap (the lag of a proportional loop scales with z / z_hat)
    depth_ratio_after_first_lap: float | None


#: the summary type of one task's episodes
Summary = TypeVar("Summary", bound=EpisodeSummary)


@dataclass(frozen=True)
class TaskSetup:
    """The environment, scenario, operator, camera, rate and controller gains an episode ran with."""

    env_id: str
    scenario: str
    operator: str
    image_size_px: tuple[int, int]
    control_hz: float
    K_p: float  #: mean of the diagonal [1/s]
    c_d: float
    L_z: float
    L_k: float
    camera_distance_m: float  #: from the camera to the aimed-at target point
    fx_px: float


@dataclass(frozen=True)
class TrackSetup(TaskSetup):
    """Task 2's setup, with its desired circle in the image."""

    circle_t0_s: float
    circle_period_s: float
    circle_radius_px: float


@dataclass(frozen=True)
class Camera0Runs(Generic[Summary]):
    """Camera 0's runs of a task (the figures'): adaptive, without adaptation and adaptive without human input."""

    adaptive: Summary
    no_adaptation: Summary
    no_input: Summary


@dataclass(frozen=True)
class Task1Camera0(Camera0Runs[Task1Summary]):
    """Camera 0's Task 1 runs (the adaptive one an :class:`AdaptiveTask1Summary`) and the largest |e| difference
    the human input makes."""

    input_effect_max_px: float


@dataclass(frozen=True)
class Task1CameraRow:
    """One camera's Task 1 numbers."""

    seed: int
    t5_s: float | None
    t1_s: float | None
    t5_no_adapt_s: float | None
    t1_no_adapt_s: float | None
    initial_error_px: float
    max_error_during_input_px: float | None
    depth_hat_initial_m: float
    depth_hat_final_m: float
    depth_true_final_m: float


@dataclass(frozen=True)
class Task1Stats:
    """Task 1 and its ablation over the cameras (``task1`` of results.json)."""

    # settling, with and without adaptation, and the exact-model reference from the median start error
    t5_median_s: float | None
    t5_iqr_s: Quartiles
    t5_median_ci_s: list[float] | None
    t1_median_s: float | None
    t1_iqr_s: Quartiles
    adapt_faster_fraction: float
    adapt_faster_count: int
    t5_median_no_adapt_s: float | None
    t5_iqr_no_adapt_s: Quartiles
    t1_median_no_adapt_s: float | None
    t1_iqr_no_adapt_s: Quartiles
    not_settled_5px: int
    not_settled_5px_no_adapt: int
    not_settled_1px: int
    not_settled_1px_no_adapt: int
    initial_error_median_px: float | None
    K_p: float
    exact_model_t5_s: float  #: ln(e0 / 5 px) / K_p
    exact_model_t1_s: float  #: ln(e0 / 1 px) / K_p
    camera_distance_median_m: float | None
    # the error while the human input is active, and what an unmodelled marker offset would add
    max_error_during_input_px: float | None
    median_max_error_during_input_px: float | None
    max_error_during_input_cameras: int
    marker_offset_error_median_px: dict[str, float | None]
    marker_offset_error_max_px: dict[str, float | None]
    max_null_space_leak_m_s: float | None
    saturated_cameras: int
    # what the depth adaptation did (adaptive runs)
    adapt_raises_depth_when_error_falls_fraction_min: float | None
    adapt_depth_change_until_t1_median_m: float | None
    adapt_depth_change_until_t1_min_m: float
    adapt_depth_change_after_t1_max_m: float | None
    depth_hat_approaches_truth_fraction: float
    depth_hat_approaches_truth_if_started_low_fraction: float | None
    depth_hat_approaches_truth_if_started_high_fraction: float | None
    depth_hat_started_low_fraction: float
    seed0: Task1Camera0
    per_camera: tuple[Task1CameraRow, ...]


@dataclass(frozen=True)
class Task2Camera0(Camera0Runs[Task2Summary]):
    """Camera 0's Task 2 runs and how far each joint moved from the run without input [rad]."""

    joint_deviation_from_no_input_rad: tuple[float, ...]


@dataclass(frozen=True)
class Task2CameraRow:
    """One camera's Task 2 numbers (the no-input ones None beyond the cameras that have that run)."""

    seed: int
    rms_px: float | None
    rms_no_adapt_px: float | None
    max_px: float | None
    max_no_adapt_px: float | None
    contact_steps: int
    contact_steps_no_input: int | None
    rms_no_input_px: float | None
    input_effect_max_px: float | None


@dataclass(frozen=True)
class Task2Stats:
    """Task 2 over the cameras (``task2`` of results.json); errors are after the first lap."""

    # tracking with and without adaptation (medians over the cameras)
    rms_px: float | None
    rms_iqr_px: Quartiles
    rms_median_ci_px: list[float] | None
    max_px: float | None
    depth_ratio_median: float | None
    adapt_lower_rms_fraction: float
    rms_no_adapt_px: float | None
    rms_iqr_no_adapt_px: Quartiles
    max_no_adapt_px: float | None
    rms_during_input_px: float | None
    rms_without_input_px: float | None
    # with the tracking feed-forward (an extension beyond the paper)
    rms_feedforward_px: float | None
    rms_iqr_feedforward_px: Quartiles
    rms_median_ci_feedforward_px: list[float] | None
    max_null_space_leak_m_s: float | None
    # the exact-model lag and the depth ratio that scales it
    first_lap_end_s: float
    K_p: float
    c_d: float
    target_speed_px_s: float
    exact_model_lag_px: float  #: v / K_p
    depth_ratio_median_no_adapt: float | None
    rms_vs_inverse_depth_ratio_corr: float | None
    # what the human input changes (adaptive with the paper's input vs the none operator)
    rms_no_input_px: float | None
    max_no_input_px: float | None
    rms_no_input_same_cameras_px: float | None  #: with the input, over the cameras that have a no-input run
    no_input_cameras: int
    input_effect_max_px: float
    input_effect_median_px: float
    input_effect_worst_camera: int
    input_effect_worst_contact_steps: int
    input_effect_worst_contact_steps_no_input: int
    input_effect_max_without_contact_px: float | None
    cameras_with_contact: int  #: of the cameras compared, those in contact in either run
    contact_cameras_adaptive: int  #: of all cameras, those in contact with the input
    cost_steps_median: float | None
    cost_steps_no_input_median: float | None
    seed0: Task2Camera0
    per_camera: tuple[Task2CameraRow, ...]


@dataclass(frozen=True)
class LzSensitivityRow:
    """Task 1 settling and Task 2 lag over the cameras with L_z scaled by ``factor`` (1 = the main runs); the
    ``task1_`` and ``task2_`` keys are those of :class:`Task1Stats` and :class:`Task2Stats` for these runs."""

    factor: float
    task1_L_z: float
    task2_L_z: float
    task1_t5_median_s: float | None
    task1_t5_iqr_s: Quartiles
    task1_t1_median_s: float | None
    task1_t1_iqr_s: Quartiles
    task1_adapt_faster_fraction: float
    task2_rms_px: float | None
    task2_rms_iqr_px: Quartiles
    task2_rms_median_ci_px: list[float] | None
    task2_max_px: float | None
    task2_depth_ratio_median: float | None
    task2_adapt_lower_rms_fraction: float


@dataclass(frozen=True)
class Durations:
    """How long the runs are [s] (``durations_s`` of results.json)."""

    task1_adaptive_s: float
    task1_no_adaptation_s: float
    task1_stats_window_s: float
    task2_s: float
    task2_first_lap_end_s: float


@dataclass(frozen=True)
class Setup:
    """Both tasks' setups (camera 0's adaptive runs) and the paper's literal (unit-less) L_z = L_k."""

    task1: TaskSetup
    task2: TrackSetup
    paper_literal_L: float


@dataclass(frozen=True)
class PaperClaims:
    """What the paper states (quoted beside our numbers in report.md)."""

    task1_convergence_s: float = 1.6
    task1_steady_error_bound_px: float = 27.0
    control_hz: float = 30.0
    ablation: str = "convergence without adaptation is slower"
    depth: str = (
        "the depth estimate is updated, becomes closer to the actual value, and adaptation stops when the position "
        "error reaches zero"
    )
    task2: str = "the error comes mainly from the periodic path following and is independent of the human input"
    task2_joints: str = "joints 2 to 4 moved in response to the operator"


@dataclass(frozen=True)
class FigureInfo:
    """One written figure: file name (in the output folder), number of axes and title."""

    file: str
    axes: int
    title: str


@dataclass(frozen=True)
class ReproduceResults:
    """Everything ``reproduce`` computes. The figures and the run's processes, episodes, control ticks and wall times
    [s] are set once the figures are drawn and the run is timed."""

    sim_mode: str
    cameras: int
    seeds: tuple[int, ...]
    quick: bool
    durations_s: Durations
    setup: Setup
    task1: Task1Stats
    task2: Task2Stats
    sensitivity: dict[str, tuple[LzSensitivityRow, ...]]  #: gain ("L_z") -> its sensitivity rows, factors ascending
    paper: PaperClaims = PaperClaims()
    figures: dict[str, FigureInfo] = field(default_factory=dict)
    workers: int | None = None
    episodes: int | None = None
    ticks: int | None = None
    simulation_wall_time_s: float | None = None
    wall_time_s: float | None = None
