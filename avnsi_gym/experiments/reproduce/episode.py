"""Running one ``reproduce`` job: the environment, the log of the depth estimate and the episode's summary."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from avnsi_gym.experiments.reproduce.plan import (
    ADAPTIVE,
    NO_ADAPTATION,
    NO_INPUT,
    STATS_WINDOW_S,
    TASK1,
    TASK_ENVS,
    Job,
    JobKey,
)
from avnsi_gym.experiments.reproduce.results import (
    AdaptiveTask1Summary,
    Task1Summary,
    Task2Summary,
    TaskSetup,
    TrackSetup,
)
from avnsi_gym.experiments.rollout import Trajectory, rollout, settling_time_s
from avnsi_gym.operators import make_operator
from avnsi_gym.robot import ur5

#: unmodelled marker offsets for the hardware-error estimate [m]
MARKER_OFFSETS_M = (0.05, 0.10)
#: |d| above this counts as human input [rad/s]
ACTIVE_EPS = 1e-9


@dataclass(frozen=True)
class EpisodeResult:
    """What a worker returns for one job."""

    summary: Task1Summary | Task2Summary
    setup: TaskSetup
    error_px: np.ndarray  #: |e| per tick (index 0 = after reset)
    trajectory: Trajectory | None  #: the whole recording if ``job.keep``


#: the results of a run's jobs, by job key
Runs = dict[JobKey, EpisodeResult]


def _input_active(traj: Trajectory) -> np.ndarray:
    return np.linalg.norm(traj["d"], axis=1) > ACTIVE_EPS


def _marker_offset_error_at_tick(q: np.ndarray, d: np.ndarray, camera: Any, k_p: float, c_d: float) -> list[float]:
    """The steady error [px] of each offset length along each flange axis, for one tick's q and d."""
    frames = ur5.fk_dh_frames(q)
    J = ur5.position_jacobian_dh(q)
    J_w = np.stack([frames[i][:3, 2] for i in range(ur5.N_JOINTS)], axis=1)
    w = J_w @ ((np.eye(ur5.N_JOINTS) - np.linalg.pinv(J) @ J) @ d / c_d)
    R6, r = frames[-1][:3, :3], frames[-1][:3, 3]
    errors = []
    for length in MARKER_OFFSETS_M:
        for axis in range(3):
            o = length * R6[:, axis]
            J_s = camera.P[:2, :3] - np.outer(camera.project(r + o), camera.P[2, :3])
            errors.append(float(np.linalg.norm(J_s @ np.cross(w, o)) / float(camera.depth(r + o)) / k_p))
    return errors


def marker_offset_error_px(traj: Trajectory, camera: Any, k_p: float, c_d: float) -> dict[str, float]:
    """First-order estimate of the steady error an unmodelled marker offset would cause during the input.

    The null-space term keeps the flange origin still but turns the flange; a marker ``o`` away from it
    then moves at ``w x (R o)`` (``w`` the flange's angular velocity under ``u_N = N d / c_d``), and the
    proportional task term holds it at ``|x_dot| / K_p`` behind. Max over the ticks with ``|d| > 0`` and
    over offsets along the flange's x, y and z axes, per offset length (DH model = the sim's kinematics).
    """
    labels = [f"{length * 100:.0f}cm" for length in MARKER_OFFSETS_M]
    out = dict.fromkeys(labels, 0.0)
    for k in np.flatnonzero(_input_active(traj)):
        # d[k] is applied during the tick that starts at q[k-1]
        errors = _marker_offset_error_at_tick(traj["q"][k - 1], traj["d"][k], camera, k_p, c_d)
        for i, label in enumerate(labels):
            out[label] = max([out[label], *errors[3 * i : 3 * i + 3]])
    return out


def _summary_fields(traj: Trajectory, safety: dict[str, Any]) -> dict[str, Any]:
    """The :class:`EpisodeSummary` fields of an episode (``safety``: the env's ``episode_safety()``)."""
    err, z_hat = traj["task_error_px"], traj["depth_hat_m"]
    return dict(
        initial_error_px=float(err[0]),
        depth_hat_initial_m=float(z_hat[0]),
        depth_hat_final_m=float(z_hat[-1]),
        depth_true_final_m=float(traj["depth_true_m"][-1]),
        episode_s=float(traj["t_s"][-1]),
        max_null_space_leak_m_s=float(traj["null_space_leak"].max()),
        saturated_steps=int(traj["saturated"].sum()),
        cost_steps=int(np.asarray(traj["cost"]).sum()),
        min_clearance_m=float(np.min(traj["min_clearance_m"])),
        **{key: int(safety[key]) for key in ("collision_count", "contact_steps", "self_collision_steps")},
    )


def task1_summary(traj: Trajectory, safety: dict[str, Any]) -> Task1Summary:
    """Summary of a Task 1 episode (settling times on the first ``STATS_WINDOW_S``)."""
    t, err = traj["t_s"], traj["task_error_px"]
    window = t <= STATS_WINDOW_S + 1e-9
    active = _input_active(traj)
    return Task1Summary(
        **_summary_fields(traj, safety),
        t5_s=settling_time_s(t[window], err[window], 5.0),
        t1_s=settling_time_s(t[window], err[window], 1.0),
        final_error_px=float(err[-1]),
        max_error_during_input_px=float(err[active].max()) if active.any() else None,
        input_s=float(active.sum() / len(t) * t[-1]) if len(t) > 1 else 0.0,
        depth_true_initial_m=float(traj["depth_true_m"][0]),
    )


def adaptive_task1_summary(
    summary: Task1Summary, traj: Trajectory, depth_steps_m: np.ndarray, marker_offsets_px: dict[str, float]
) -> AdaptiveTask1Summary:
    """``summary`` with what the adaptation did to z_hat (``depth_steps_m``: per tick, see :func:`_run_logged`) and
    the marker offset estimate (:func:`marker_offset_error_px`)."""
    t, err = traj["t_s"], traj["task_error_px"]
    t1_index = int(np.searchsorted(t, summary.t1_s)) if summary.t1_s is not None else len(t) - 1
    falling = err[1 : t1_index + 1] < err[:t1_index]  # tick k: |e_k| < |e_{k-1}|
    steps = depth_steps_m[:t1_index]
    # the law's z_hat' ~ -(x_dot . e) > 0 while the error falls: does the adaptation only raise z_hat?
    raises = float(np.mean(steps[falling] >= -1e-12)) if falling.any() else None
    return AdaptiveTask1Summary(
        **vars(summary),
        adapt_raises_depth_when_error_falls_fraction=raises,
        adapt_depth_change_until_t1_m=float(steps.sum()),
        adapt_depth_change_after_t1_m=float(np.abs(depth_steps_m[t1_index:]).sum()),
        marker_offset_error_px=marker_offsets_px,
    )


def task2_summary(traj: Trajectory, safety: dict[str, Any], lap_end_s: float) -> Task2Summary:
    """Summary of a Task 2 episode; the first lap ends at ``lap_end_s``."""
    t, err = traj["t_s"], traj["task_error_px"]
    after = t > lap_end_s
    active = _input_active(traj)

    def rms(mask):
        return float(np.sqrt(np.mean(err[mask] ** 2))) if mask.any() else None

    ratio = float(np.mean(traj["depth_hat_m"][after] / traj["depth_true_m"][after])) if after.any() else None
    return Task2Summary(
        **_summary_fields(traj, safety),
        t5_s=settling_time_s(t, err, 5.0),
        rms_after_first_lap_px=rms(after),
        max_after_first_lap_px=float(err[after].max()) if after.any() else None,
        rms_after_first_lap_input_px=rms(after & active),
        rms_after_first_lap_no_input_px=rms(after & ~active),
        depth_ratio_after_first_lap=ratio,
    )


def _task_setup(base: Any, task: str, operator: str) -> TaskSetup:
    cfg, controller, camera = base.config, base.controller_config, base.true_camera
    setup = TaskSetup(
        *TASK_ENVS[task],
        operator=operator,
        image_size_px=(camera.width_px, camera.height_px),
        control_hz=cfg.control_hz,
        K_p=float(np.mean(controller.K_p)),
        c_d=float(controller.c_d),
        L_z=float(controller.L_z),
        L_k=float(controller.L_k),
        camera_distance_m=float(np.linalg.norm(camera.position_m - np.asarray(cfg.target_point_m))),
        fx_px=float(camera.K[0, 0]),
    )
    if task == TASK1:
        return setup
    circle = ("circle_t0_s", "circle_period_s", "circle_radius_px")
    return TrackSetup(**vars(setup), **{key: float(getattr(cfg, key)) for key in circle})


def _run_logged(env: Any, job: Job, operator: str) -> tuple[Trajectory, np.ndarray]:
    """The episode's recording and, per tick k >= 1, the change of z_hat the adaptation itself caused:
    (theta_k - theta_{k-1}) . [r_{k-1}; 1] with theta the depth parameters theta_z_hat and r the feature point
    (z_hat also changes because r moves at fixed theta; that part is not the adaptation)."""
    base, theta, r = env.unwrapped, [], []

    def log(_step: int, _info: dict[str, Any]) -> None:  # after the reset and after every step
        theta.append(np.array(base.controller.theta_z_hat, dtype=float))
        r.append(np.array(base.feature_position_m(), dtype=float))

    traj = rollout(env, make_operator(operator, env), job.seed, max_steps=job.max_steps, on_step=log)
    phi = np.hstack([np.asarray(r), np.ones((len(r), 1))])
    return traj, np.einsum("ij,ij->i", np.diff(np.asarray(theta), axis=0), phi[:-1])


def run_job(job: Job) -> EpisodeResult:
    """Run one episode and summarise it (keeping the trajectory if ``job.keep``). Top level: picklable."""
    env_id, scenario = TASK_ENVS[job.task]
    kwargs: dict[str, Any] = {"scenario": scenario, "sim_mode": job.sim_mode}
    if job.variant == NO_ADAPTATION:
        kwargs["adaptation"] = False
    if job.controller_overrides:
        kwargs["controller_overrides"] = job.controller_overrides
    env, operator = gym.make(env_id, **kwargs), "none" if job.variant == NO_INPUT else "paper"
    try:
        traj, depth_steps_m = _run_logged(env, job, operator)
        base = env.unwrapped
        setup, safety = _task_setup(base, job.task, operator), base.episode_safety()
        if job.task != TASK1:
            summary = task2_summary(traj, safety, base.config.circle_t0_s + base.config.circle_period_s)
        elif job.variant == ADAPTIVE:
            offsets = marker_offset_error_px(traj, base.true_camera, setup.K_p, setup.c_d)
            summary = adaptive_task1_summary(task1_summary(traj, safety), traj, depth_steps_m, offsets)
        else:
            summary = task1_summary(traj, safety)
    finally:
        env.close()
    return EpisodeResult(summary, setup, traj["task_error_px"], traj if job.keep else None)
