"""Regenerate every result of the paper's experiment section in simulation (``avnsi-gym reproduce``).

What runs (camera ``i`` is drawn from reset seed ``i``, ``i = 0 .. cameras-1``; camera 0 gives the figures):

* Task 1 (``NullSpaceReach-v0``, scenario ``paper_task1_coworker``, the ``paper`` operator), adaptive: the
  whole episode (40 s; ``quick``: until 1 s after the operator's input ends) for **every** camera, so the
  max error while the human input is active is taken over all cameras.
* Task 1 without adaptation (``adaptation=False``): the first ``STATS_WINDOW_S`` (10 s) for every camera.
  Times to ``|e| < 5 px`` and ``< 1 px`` (``episodes.settling_time_s``) are computed on the first
  ``STATS_WINDOW_S`` of *both* variants, so they are comparable ("settled and stayed below through 10 s").
* Task 1 adaptive with the ``none`` operator for camera 0 (what the human input changes).
* Task 2 (``NullSpaceTrack-v0``, scenario ``paper_task2_toolbox``, ``paper`` operator), adaptive and
  without adaptation, the whole episode (70 s; ``quick``: one lap plus ``QUICK_TASK2_EXTRA_S``) for every
  camera; RMS and max error after the first lap (``t > circle_t0_s + circle_period_s``). Adaptive with the
  ``none`` operator on the first ``NO_INPUT_CAMERAS`` (10) cameras, to measure what the human input changes.
* Sensitivity to the depth adaptation gain: Task 1 (first ``STATS_WINDOW_S``) and Task 2 (whole episode),
  adaptive with the ``paper`` operator, on every camera, with ``L_z`` scaled by each of
  ``SENSITIVITY_L_Z_FACTORS`` (the paper's ``L_z`` has no unit, so the value the runs use is a calibration,
  not a figure of the paper: this shows what it decides).

Episodes run in parallel processes (one per core). Outputs in ``out_dir``: PNG figures, ``results.json``
and ``report.md`` (every number in it is computed here; the paper's statements are quoted beside them).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from avnsi_gym.config import load_config
from avnsi_gym.control import ControllerConfig
from avnsi_gym.experiments import plots
from avnsi_gym.experiments.executor import default_workers, execute
from avnsi_gym.experiments.io import atomic_write_json, atomic_write_text
from avnsi_gym.experiments.rollout import Trajectory, rollout, settling_time_s
from avnsi_gym.experiments.stats import bootstrap_ci
from avnsi_gym.operators import make_operator
from avnsi_gym.operators.scripted import load_paper_profiles
from avnsi_gym.robot import ur5

TASK1_ID = "avnsi_gym/NullSpaceReach-v0"
TASK2_ID = "avnsi_gym/NullSpaceTrack-v0"
TASK1_SCENARIO = "paper_task1_coworker"
TASK2_SCENARIO = "paper_task2_toolbox"
SIM_MODES = ("kinematic", "dynamic")
#: Task 1 settling times are computed on the first this-many seconds of each run [s]
STATS_WINDOW_S = 10.0
#: the paper's ablation figure shows the first 6.5 s [s]
ABLATION_WINDOW_S = 6.5
QUICK_CAMERAS = 3
#: Task 2 runs without human input (for "independent of the human input") on the first this-many cameras
NO_INPUT_CAMERAS = 10
#: quick Task 1 runs end this long after the operator's last input [s]
QUICK_TASK1_AFTER_INPUT_S = 1.0
#: quick Task 2 runs end this long after the first lap [s]
QUICK_TASK2_EXTRA_S = 6.0
#: unmodelled marker offsets for the hardware-error estimate [m]
MARKER_OFFSETS_M = (0.05, 0.10)
#: the depth adaptation gain L_z is scaled by these factors for the sensitivity runs (1 = the main runs)
SENSITIVITY_L_Z_FACTORS = (0.5, 2.0)
ACTIVE_EPS = 1e-9

#: what the paper states (quoted beside our numbers in report.md)
PAPER = {
    "task1_convergence_s": 1.6,
    "task1_steady_error_bound_px": 27.0,
    "control_hz": 30.0,
    "ablation": "convergence without adaptation is slower",
    "depth": "the depth estimate is updated, becomes closer to the actual value, and adaptation stops when the "
    "position error reaches zero",
    "task2": "the error comes mainly from the periodic path following and is independent of the human input",
    "task2_joints": "joints 2 to 4 moved in response to the operator",
}


@dataclass(frozen=True)
class Job:
    """One episode to run (in a worker process)."""

    task: str  #: "task1" or "task2"
    #: "adaptive", "no_adaptation", "no_input" (adaptive, operator none) or "L_z=<value>" (adaptive, that L_z)
    variant: str
    seed: int
    sim_mode: str
    max_steps: int
    keep: bool  #: return the whole trajectory (for figures)
    L_z: float | None = None  #: override of the controller preset's L_z (normalised units, x I4)

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.task, self.variant, self.seed)


class _EstimateLog(gym.Wrapper):
    """Records the depth parameters theta_z_hat and the feature point r after reset and after every step."""

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self.theta_z, self.r = [], []
        self._snap()
        return out

    def step(self, action):
        out = self.env.step(action)
        self._snap()
        return out

    def _snap(self) -> None:
        base = self.env.unwrapped
        self.theta_z.append(np.array(base.controller.theta_z_hat, dtype=float))
        self.r.append(np.array(base.feature_position_m(), dtype=float))


def _adaptation_depth_steps(log: _EstimateLog) -> np.ndarray:
    """Per tick k >= 1, the change of z_hat caused by the adaptation itself: (theta_k - theta_{k-1}) . [r_{k-1}; 1].

    (z_hat also changes because r moves at fixed theta; that part is not the adaptation.)
    """
    th = np.asarray(log.theta_z)
    phi = np.hstack([np.asarray(log.r), np.ones((len(log.r), 1))])
    return np.einsum("ij,ij->i", th[1:] - th[:-1], phi[:-1])


def _marker_offset_error_px(traj: Trajectory, camera: Any, k_p: float, c_d: float) -> dict[str, float]:
    """First-order estimate of the steady error an unmodelled marker offset would cause during the input.

    The null-space term keeps the flange origin still but turns the flange; a marker ``o`` away from it
    then moves at ``w x (R o)`` (``w`` the flange's angular velocity under ``u_N = N d / c_d``), and the
    proportional task term holds it at ``|x_dot| / K_p`` behind. Max over the ticks with ``|d| > 0`` and
    over offsets along the flange's x, y and z axes, per offset length (DH model = the sim's kinematics).
    """
    d_all = traj["d"]
    active = np.flatnonzero(np.linalg.norm(d_all, axis=1) > ACTIVE_EPS)
    out = {f"{o * 100:.0f}cm": 0.0 for o in MARKER_OFFSETS_M}
    P = camera.P
    for k in active:
        q = traj["q"][k - 1]  # d[k] is applied during the tick that starts at q[k-1]
        frames = ur5.fk_dh_frames(q)
        J = ur5.position_jacobian_dh(q)
        J_w = np.stack([frames[i][:3, 2] for i in range(ur5.N_JOINTS)], axis=1)
        u_n = (np.eye(ur5.N_JOINTS) - np.linalg.pinv(J) @ J) @ d_all[k] / c_d
        w = J_w @ u_n
        R6, r = frames[-1][:3, :3], frames[-1][:3, 3]
        for length in MARKER_OFFSETS_M:
            for axis in range(3):
                o = length * R6[:, axis]
                p = r + o
                z = float(camera.depth(p))
                x = camera.project(p)
                J_s = P[:2, :3] - np.outer(x, P[2, :3])
                e_ss = float(np.linalg.norm(J_s @ np.cross(w, o)) / z / k_p)
                key = f"{length * 100:.0f}cm"
                out[key] = max(out[key], e_ss)
    return out


def _task1_summary(traj: Trajectory, dz_adapt: np.ndarray | None = None) -> dict[str, Any]:
    t, err = traj["t_s"], traj["task_error_px"]
    win = t <= STATS_WINDOW_S + 1e-9
    active = np.linalg.norm(traj["d"], axis=1) > ACTIVE_EPS
    z_hat, z = traj["depth_hat_m"], traj["depth_true_m"]
    t1 = settling_time_s(t[win], err[win], 1.0)
    i1 = int(np.searchsorted(t, t1)) if t1 is not None else len(t) - 1
    depth = {}
    if dz_adapt is not None:
        falling = err[1 : i1 + 1] < err[:i1]  # tick k: |e_k| < |e_{k-1}|
        steps = dz_adapt[:i1]
        depth = {
            # the law's z_hat' ~ -(x_dot . e) > 0 while the error falls: does the adaptation only raise z_hat?
            "adapt_raises_depth_when_error_falls_fraction": float(np.mean(steps[falling] >= -1e-12))
            if falling.any()
            else None,
            "adapt_depth_change_until_t1_m": float(steps.sum()),
            "adapt_depth_change_after_t1_m": float(np.abs(dz_adapt[i1:]).sum()),
        }
    return {
        "initial_error_px": float(err[0]),
        "t5_s": settling_time_s(t[win], err[win], 5.0),
        "t1_s": t1,
        "final_error_px": float(err[-1]),
        "max_error_during_input_px": float(err[active].max()) if active.any() else None,
        "input_s": float(active.sum() / len(t) * t[-1]) if len(t) > 1 else 0.0,
        "depth_true_initial_m": float(z[0]),
        "depth_true_final_m": float(z[-1]),
        "depth_hat_initial_m": float(z_hat[0]),
        "depth_hat_final_m": float(z_hat[-1]),
        **depth,
        "max_null_space_leak_m_s": float(traj["null_space_leak"].max()),
        "saturated_steps": int(traj["saturated"].sum()),
        "cost_steps": int(np.asarray(traj["cost"]).sum()),
        "min_clearance_m": float(np.min(traj["min_clearance_m"])),
        "episode_s": float(t[-1]),
    }


def _task2_summary(traj: Trajectory, lap_start_s: float) -> dict[str, Any]:
    t, err = traj["t_s"], traj["task_error_px"]
    after = t > lap_start_s
    active = np.linalg.norm(traj["d"], axis=1) > ACTIVE_EPS

    def rms(mask):
        return float(np.sqrt(np.mean(err[mask] ** 2))) if mask.any() else None

    return {
        "initial_error_px": float(err[0]),
        "t5_s": settling_time_s(t, err, 5.0),
        "rms_after_first_lap_px": rms(after),
        "max_after_first_lap_px": float(err[after].max()) if after.any() else None,
        "rms_after_first_lap_input_px": rms(after & active),
        "rms_after_first_lap_no_input_px": rms(after & ~active),
        "max_null_space_leak_m_s": float(traj["null_space_leak"].max()),
        "saturated_steps": int(traj["saturated"].sum()),
        "cost_steps": int(np.asarray(traj["cost"]).sum()),
        "min_clearance_m": float(np.min(traj["min_clearance_m"])),
        # the lag of a proportional loop scales with z / z_hat: z_hat multiplies the command
        "depth_ratio_after_first_lap": float(np.mean(traj["depth_hat_m"][after] / traj["depth_true_m"][after]))
        if after.any()
        else None,
        "depth_hat_initial_m": float(traj["depth_hat_m"][0]),
        "depth_hat_final_m": float(traj["depth_hat_m"][-1]),
        "depth_true_final_m": float(traj["depth_true_m"][-1]),
        "episode_s": float(t[-1]),
    }


def _run_job(job: Job) -> dict[str, Any]:
    """Run one episode; return its summary (and the trajectory if ``job.keep``). Top level: picklable."""
    env_id, scenario = (TASK1_ID, TASK1_SCENARIO) if job.task == "task1" else (TASK2_ID, TASK2_SCENARIO)
    kwargs: dict[str, Any] = {"scenario": scenario, "sim_mode": job.sim_mode}
    if job.variant == "no_adaptation":
        kwargs["adaptation"] = False
    if job.L_z is not None:
        kwargs["controller_overrides"] = {"L_z": job.L_z}
    env = _EstimateLog(gym.make(env_id, **kwargs))
    try:
        operator = make_operator("none" if job.variant == "no_input" else "paper", env)
        traj = rollout(env, operator, job.seed, max_steps=job.max_steps)
        base = env.unwrapped
        cfg, ccfg, cam = base.config, base.controller_config, base.true_camera
        meta = {
            "image_size_px": [cam.width_px, cam.height_px],
            "control_hz": cfg.control_hz,
            "K_p": float(np.mean(ccfg.K_p)),
            "c_d": float(ccfg.c_d),
            "L_z": float(ccfg.L_z),
            "L_k": float(ccfg.L_k),
            "camera_distance_m": float(np.linalg.norm(cam.position_m - np.asarray(cfg.target_point_m))),
            "fx_px": float(cam.K[0, 0]),
        }
        if job.task == "task1":
            summary = _task1_summary(traj, _adaptation_depth_steps(env) if job.variant == "adaptive" else None)
            if job.variant == "adaptive":
                summary["marker_offset_error_px"] = _marker_offset_error_px(traj, cam, meta["K_p"], meta["c_d"])
        else:
            meta["circle_t0_s"] = float(cfg.circle_t0_s)
            meta["circle_period_s"] = float(cfg.circle_period_s)
            meta["circle_radius_px"] = float(cfg.circle_radius_px)
            summary = _task2_summary(traj, cfg.circle_t0_s + cfg.circle_period_s)
        safety = base.episode_safety()
        summary["collision_count"] = int(safety["collision_count"])
        summary["contact_steps"] = int(safety["contact_steps"])
        summary["self_collision_steps"] = int(safety["self_collision_steps"])
    finally:
        env.close()
    return {
        "job": job,
        "summary": summary,
        "meta": meta,
        "steps": len(traj["t_s"]) - 1,
        "error_px": traj["task_error_px"],
        "q": traj["q"] if job.keep else None,
        "traj": traj.data if job.keep else None,
    }


# -- statistics ------------------------------------------------------------------------------------------------


def _as_time(v: float | None) -> float:
    return math.inf if v is None else float(v)


def _quantiles(values: list[float | None]) -> tuple[float | None, list[float | None]]:
    """Median and [25 %, 75 %] of times where None (did not settle) counts as +inf; inf -> None."""
    a = np.sort(np.array([_as_time(v) for v in values], dtype=float))
    if a.size == 0:
        return None, [None, None]
    out = []
    for p in (0.5, 0.25, 0.75):
        pos = p * (a.size - 1)
        lo, hi = int(math.floor(pos)), int(math.ceil(pos))
        frac = pos - lo
        if not math.isfinite(a[lo]) or (frac > 0 and not math.isfinite(a[hi])):
            out.append(None)
        else:
            out.append(float(a[lo] + frac * (a[hi] - a[lo])) if frac > 0 else float(a[lo]))
    return out[0], [out[1], out[2]]


def _median_ci(values: list[float | None]) -> list[float] | None:
    """95 % bootstrap CI of the median over the cameras (None if any value is missing: a run that never settled)."""
    if not values or any(v is None for v in values):
        return None
    return bootstrap_ci(values, statistic=np.median)


def _median(values: list[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def _fraction_where(flags: list[bool], where: list[bool]) -> float | None:
    sel = [f for f, w in zip(flags, where, strict=True) if w]
    return float(np.mean(sel)) if sel else None


def _corr(rms: list[float | None], ratio: list[float | None]) -> float | None:
    """Pearson correlation of RMS with z / z_hat over the cameras where both exist (None if < 3)."""
    pairs = [(a, 1.0 / b) for a, b in zip(rms, ratio, strict=True) if a is not None and b]
    if len(pairs) < 3:
        return None
    x, y = np.array(pairs).T
    if np.std(x) == 0 or np.std(y) == 0:
        return None
    return float(np.corrcoef(x, y)[0, 1])


def _adapt_faster(adaptive: list[dict[str, Any]], fixed: list[dict[str, Any]]) -> list[bool]:
    """Per camera: does the adaptive run reach 5 px sooner than the one without adaptation (never = +inf)?"""
    return [_as_time(a["t5_s"]) < _as_time(n["t5_s"]) for a, n in zip(adaptive, fixed, strict=True)]


def _adapt_lower_rms(adaptive: list[dict[str, Any]], fixed: list[dict[str, Any]]) -> list[bool]:
    """Per camera: is the Task 2 RMS after the first lap lower with adaptation?"""
    return [a["rms_after_first_lap_px"] < n["rms_after_first_lap_px"] for a, n in zip(adaptive, fixed, strict=True)]


def _max(values: list[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.max(v)) if v else None


# -- the run ---------------------------------------------------------------------------------------------------


def _plan(cameras: int, sim_mode: str, quick: bool) -> tuple[list[Job], dict[str, Any]]:
    t1cfg = load_config(_env_config_cls(), "env", "reach")
    t2cfg = load_config(_env_config_cls(), "env", "track")
    t1_full = gym.spec(TASK1_ID).max_episode_steps
    t2_full = gym.spec(TASK2_ID).max_episode_steps
    lap_start = t2cfg.circle_t0_s + t2cfg.circle_period_s
    if quick:
        input_end = max(s.end_s for s in load_paper_profiles()["task1"])
        t1_steps = min(t1_full, int(round((input_end + QUICK_TASK1_AFTER_INPUT_S) * t1cfg.control_hz)))
        t2_steps = min(t2_full, int(round((lap_start + QUICK_TASK2_EXTRA_S) * t2cfg.control_hz)))
    else:
        t1_steps, t2_steps = t1_full, t2_full
    stats_steps = min(t1_steps, int(round(STATS_WINDOW_S * t1cfg.control_hz)))
    L_z1 = load_config(ControllerConfig, "controller", t1cfg.controller).L_z
    L_z2 = load_config(ControllerConfig, "controller", t2cfg.controller).L_z
    jobs = []
    for seed in range(cameras):
        keep = seed == 0
        jobs += [
            Job("task1", "adaptive", seed, sim_mode, t1_steps, keep),
            Job("task1", "no_adaptation", seed, sim_mode, stats_steps, keep),
            Job("task2", "adaptive", seed, sim_mode, t2_steps, keep),
            Job("task2", "no_adaptation", seed, sim_mode, t2_steps, keep),
        ]
        if seed < NO_INPUT_CAMERAS:
            jobs.append(Job("task2", "no_input", seed, sim_mode, t2_steps, keep))
        for f in SENSITIVITY_L_Z_FACTORS:
            jobs += [
                Job("task1", _l_z_variant(f * L_z1), seed, sim_mode, stats_steps, False, f * L_z1),
                Job("task2", _l_z_variant(f * L_z2), seed, sim_mode, t2_steps, False, f * L_z2),
            ]
    jobs.append(Job("task1", "no_input", 0, sim_mode, t1_steps, True))
    durations = {
        "task1_adaptive_s": t1_steps / t1cfg.control_hz,
        "task1_no_adaptation_s": stats_steps / t1cfg.control_hz,
        "task1_stats_window_s": stats_steps / t1cfg.control_hz,
        "task2_s": t2_steps / t2cfg.control_hz,
        "task2_first_lap_end_s": lap_start,
    }
    return jobs, durations


def _l_z_variant(L_z: float) -> str:
    return f"L_z={L_z:g}"


def _env_config_cls():
    from avnsi_gym.envs.null_space_env import EnvConfig

    return EnvConfig


def _execute(jobs: list[Job], workers: int, progress: bool) -> dict[tuple[str, str, int], dict[str, Any]]:
    results: dict[tuple[str, str, int], dict[str, Any]] = {}
    desc = f"reproduce: {len(jobs)} episodes"
    with tqdm(total=sum(j.max_steps for j in jobs), desc=desc, unit="tick", disable=not progress) as bar:

        def on_result(job: Job, result: dict[str, Any]) -> None:
            results[job.key] = result
            bar.update(job.max_steps)

        order = sorted(jobs, key=lambda j: -j.max_steps)  # longest first: better balance
        failures = execute(_run_job, order, workers=workers, on_result=on_result)
    if failures:
        raise RuntimeError("; ".join(f"{job.task} {job.variant} camera {job.seed}: {msg}" for job, msg in failures))
    return results


def run_reproduce(
    out_dir: str | Path,
    cameras: int = 30,
    sim_mode: str = "kinematic",
    quick: bool = False,
    progress: bool = True,
    workers: int | None = None,
) -> dict[str, Any]:
    """Run Task 1, the ablation and Task 2 over ``cameras`` random uncalibrated cameras (seeds 0..N-1).

    ``quick``: at most ``QUICK_CAMERAS`` cameras and shortened episodes (Task 1 until just after the
    operator's input, Task 2 one lap plus a few seconds). ``workers``: processes (default: one per core;
    1 runs everything in this process). Writes PNG figures, ``results.json`` and ``report.md`` into
    ``out_dir`` and returns the results.
    """
    if sim_mode not in SIM_MODES:
        raise ValueError(f"unknown sim_mode {sim_mode!r}; available: {', '.join(SIM_MODES)}")
    if isinstance(cameras, bool) or not isinstance(cameras, (int, np.integer)) or cameras < 1:
        raise ValueError(f"cameras must be a positive integer, got {cameras!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be a positive integer or None, got {workers!r}")
    start = time.perf_counter()
    cameras = int(min(cameras, QUICK_CAMERAS) if quick else cameras)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs, durations = _plan(cameras, sim_mode, quick)
    workers = min(workers or default_workers(), len(jobs))
    runs = _execute(jobs, workers, progress)
    sim_s = time.perf_counter() - start

    results = _aggregate(runs, cameras, sim_mode, quick, durations)
    figures = _figures(runs, results, out)
    results["figures"] = figures
    results["workers"] = workers
    results["episodes"] = len(jobs)
    results["ticks"] = int(sum(r["steps"] for r in runs.values()))
    results["simulation_wall_time_s"] = sim_s
    results["wall_time_s"] = time.perf_counter() - start
    atomic_write_json(out / "results.json", results)
    atomic_write_text(out / "report.md", render_report(results))
    return results


def _aggregate(
    runs: dict[tuple[str, str, int], dict[str, Any]],
    cameras: int,
    sim_mode: str,
    quick: bool,
    durations: dict[str, float],
) -> dict[str, Any]:
    seeds = list(range(cameras))

    def s(task, variant, seed):
        return runs[(task, variant, seed)]["summary"]

    t1a = [s("task1", "adaptive", i) for i in seeds]
    t1n = [s("task1", "no_adaptation", i) for i in seeds]
    t2a = [s("task2", "adaptive", i) for i in seeds]
    t2n = [s("task2", "no_adaptation", i) for i in seeds]
    z_seeds = [i for i in seeds if ("task2", "no_input", i) in runs]
    t2z = [s("task2", "no_input", i) for i in z_seeds]
    meta1 = runs[("task1", "adaptive", 0)]["meta"]
    meta2 = runs[("task2", "adaptive", 0)]["meta"]

    t5_med, t5_iqr = _quantiles([r["t5_s"] for r in t1a])
    t1_med, t1_iqr = _quantiles([r["t1_s"] for r in t1a])
    t5n_med, t5n_iqr = _quantiles([r["t5_s"] for r in t1n])
    t1n_med, t1n_iqr = _quantiles([r["t1_s"] for r in t1n])
    faster = _adapt_faster(t1a, t1n)
    e0 = _median([r["initial_error_px"] for r in t1a])
    k_p1 = meta1["K_p"]
    # exact-model reference: |e| = e0 exp(-K_p t) reaches 5 px at ln(e0 / 5) / K_p
    ideal_t5 = float(np.log(e0 / 5.0) / k_p1) if e0 and e0 > 5.0 else 0.0
    ideal_t1 = float(np.log(e0 / 1.0) / k_p1) if e0 and e0 > 1.0 else 0.0
    offsets = {key: [r["marker_offset_error_px"][key] for r in t1a] for key in t1a[0]["marker_offset_error_px"]}
    ad0, ni0 = runs[("task1", "adaptive", 0)], runs[("task1", "no_input", 0)]
    n = min(len(ad0["error_px"]), len(ni0["error_px"]))
    task1_input_effect = float(np.max(np.abs(ad0["error_px"][:n] - ni0["error_px"][:n])))
    low = [r["depth_hat_initial_m"] < r["depth_true_initial_m"] for r in t1a]
    approach = [
        abs(r["depth_hat_final_m"] - r["depth_true_final_m"])
        < abs(r["depth_hat_initial_m"] - r["depth_true_initial_m"])
        for r in t1a
    ]

    task1 = {
        "t5_median_s": t5_med,
        "t5_iqr_s": t5_iqr,
        "t5_median_ci_s": _median_ci([r["t5_s"] for r in t1a]),
        "t1_median_s": t1_med,
        "t1_iqr_s": t1_iqr,
        "t5_median_no_adapt_s": t5n_med,
        "t5_iqr_no_adapt_s": t5n_iqr,
        "t1_median_no_adapt_s": t1n_med,
        "t1_iqr_no_adapt_s": t1n_iqr,
        "not_settled_5px": sum(r["t5_s"] is None for r in t1a),
        "not_settled_5px_no_adapt": sum(r["t5_s"] is None for r in t1n),
        "not_settled_1px": sum(r["t1_s"] is None for r in t1a),
        "not_settled_1px_no_adapt": sum(r["t1_s"] is None for r in t1n),
        "adapt_faster_fraction": float(np.mean(faster)),
        "adapt_faster_count": int(np.sum(faster)),
        "max_error_during_input_px": _max([r["max_error_during_input_px"] for r in t1a]),
        "median_max_error_during_input_px": _median([r["max_error_during_input_px"] for r in t1a]),
        "max_error_during_input_cameras": sum(r["max_error_during_input_px"] is not None for r in t1a),
        "initial_error_median_px": e0,
        "K_p": k_p1,
        "exact_model_t5_s": ideal_t5,
        "exact_model_t1_s": ideal_t1,
        "marker_offset_error_median_px": {k: _median(v) for k, v in offsets.items()},
        "marker_offset_error_max_px": {k: _max(v) for k, v in offsets.items()},
        "max_null_space_leak_m_s": _max([r["max_null_space_leak_m_s"] for r in t1a]),
        "saturated_cameras": sum(r["saturated_steps"] > 0 for r in t1a),
        "adapt_raises_depth_when_error_falls_fraction_min": min(
            (
                r["adapt_raises_depth_when_error_falls_fraction"]
                for r in t1a
                if r.get("adapt_raises_depth_when_error_falls_fraction") is not None
            ),
            default=None,
        ),
        "adapt_depth_change_until_t1_median_m": _median([r["adapt_depth_change_until_t1_m"] for r in t1a]),
        "adapt_depth_change_until_t1_min_m": min(r["adapt_depth_change_until_t1_m"] for r in t1a),
        "depth_hat_approaches_truth_fraction": float(np.mean(approach)),
        "depth_hat_approaches_truth_if_started_low_fraction": _fraction_where(approach, low),
        "depth_hat_approaches_truth_if_started_high_fraction": _fraction_where(approach, [not v for v in low]),
        "depth_hat_started_low_fraction": float(np.mean(low)),
        "adapt_depth_change_after_t1_max_m": _max([r["adapt_depth_change_after_t1_m"] for r in t1a]),
        "camera_distance_median_m": _median(
            [runs[("task1", "adaptive", i)]["meta"]["camera_distance_m"] for i in seeds]
        ),
        "seed0": {
            "adaptive": t1a[0],
            "no_adaptation": t1n[0],
            "no_input": ni0["summary"],
            "input_effect_max_px": task1_input_effect,
        },
        "per_camera": [
            {
                "seed": i,
                "t5_s": a["t5_s"],
                "t1_s": a["t1_s"],
                "t5_no_adapt_s": b["t5_s"],
                "t1_no_adapt_s": b["t1_s"],
                "initial_error_px": a["initial_error_px"],
                "max_error_during_input_px": a["max_error_during_input_px"],
                "depth_hat_initial_m": a["depth_hat_initial_m"],
                "depth_hat_final_m": a["depth_hat_final_m"],
                "depth_true_final_m": a["depth_true_final_m"],
            }
            for i, a, b in zip(seeds, t1a, t1n, strict=True)
        ],
    }

    # Task 2: what the human input changes, camera by camera (adaptive with the paper input vs none)
    effects = []
    for i in z_seeds:
        a, z = runs[("task2", "adaptive", i)]["error_px"], runs[("task2", "no_input", i)]["error_px"]
        m = min(len(a), len(z))
        effects.append(float(np.max(np.abs(a[:m] - z[:m]))))
    contact = [t2a[i]["contact_steps"] + no_in["contact_steps"] > 0 for i, no_in in zip(z_seeds, t2z, strict=True)]
    worst = int(np.argmax(effects))
    no_input = dict(zip(z_seeds, t2z, strict=True))
    effect_of = dict(zip(z_seeds, effects, strict=True))
    lap = meta2["circle_t0_s"] + meta2["circle_period_s"]
    speed = 2 * np.pi * meta2["circle_radius_px"] / meta2["circle_period_s"]
    q_a, q_z = runs[("task2", "adaptive", 0)]["q"], runs[("task2", "no_input", 0)]["q"]
    m = min(len(q_a), len(q_z))
    joint_dev = np.max(np.abs(q_a[:m] - q_z[:m]), axis=0)
    task2 = {
        "rms_px": _median([r["rms_after_first_lap_px"] for r in t2a]),
        "rms_no_adapt_px": _median([r["rms_after_first_lap_px"] for r in t2n]),
        "rms_no_input_px": _median([r["rms_after_first_lap_px"] for r in t2z]),
        "max_px": _max([r["max_after_first_lap_px"] for r in t2a]),
        "max_no_adapt_px": _max([r["max_after_first_lap_px"] for r in t2n]),
        "max_no_input_px": _max([r["max_after_first_lap_px"] for r in t2z]),
        "rms_iqr_px": _quantiles([r["rms_after_first_lap_px"] for r in t2a])[1],
        "rms_median_ci_px": _median_ci([r["rms_after_first_lap_px"] for r in t2a]),
        "rms_iqr_no_adapt_px": _quantiles([r["rms_after_first_lap_px"] for r in t2n])[1],
        "rms_during_input_px": _median([r["rms_after_first_lap_input_px"] for r in t2a]),
        "rms_without_input_px": _median([r["rms_after_first_lap_no_input_px"] for r in t2a]),
        "rms_no_input_same_cameras_px": _median([t2a[i]["rms_after_first_lap_px"] for i in z_seeds]),
        "adapt_lower_rms_fraction": float(np.mean(_adapt_lower_rms(t2a, t2n))),
        "no_input_cameras": len(z_seeds),
        "input_effect_max_px": float(np.max(effects)),
        "input_effect_median_px": float(np.median(effects)),
        "input_effect_worst_camera": z_seeds[worst],
        "input_effect_worst_contact_steps": t2a[z_seeds[worst]]["contact_steps"],
        "input_effect_worst_contact_steps_no_input": t2z[worst]["contact_steps"],
        "input_effect_max_without_contact_px": _max([e for e, c in zip(effects, contact, strict=True) if not c]),
        "cameras_with_contact": int(np.sum(contact)),
        "contact_cameras_adaptive": sum(r["contact_steps"] > 0 for r in t2a),
        "first_lap_end_s": lap,
        "K_p": meta2["K_p"],
        "c_d": meta2["c_d"],
        "target_speed_px_s": float(speed),
        "exact_model_lag_px": float(speed / meta2["K_p"]),
        "depth_ratio_median": _median([r["depth_ratio_after_first_lap"] for r in t2a]),
        "depth_ratio_median_no_adapt": _median([r["depth_ratio_after_first_lap"] for r in t2n]),
        "rms_vs_inverse_depth_ratio_corr": _corr(
            [r["rms_after_first_lap_px"] for r in t2a], [r["depth_ratio_after_first_lap"] for r in t2a]
        ),
        "max_null_space_leak_m_s": _max([r["max_null_space_leak_m_s"] for r in t2a]),
        "cost_steps_median": _median([r["cost_steps"] for r in t2a]),
        "cost_steps_no_input_median": _median([r["cost_steps"] for r in t2z]),
        "seed0": {
            "adaptive": t2a[0],
            "no_adaptation": t2n[0],
            "no_input": t2z[0],
            "joint_deviation_from_no_input_rad": joint_dev.tolist(),
        },
        "per_camera": [
            {
                "seed": i,
                "rms_px": a["rms_after_first_lap_px"],
                "rms_no_adapt_px": b["rms_after_first_lap_px"],
                "max_px": a["max_after_first_lap_px"],
                "max_no_adapt_px": b["max_after_first_lap_px"],
                "contact_steps": a["contact_steps"],
                "contact_steps_no_input": no_input.get(i, {}).get("contact_steps"),
                "rms_no_input_px": no_input.get(i, {}).get("rms_after_first_lap_px"),
                "input_effect_max_px": effect_of.get(i),
            }
            for i, a, b in zip(seeds, t2a, t2n, strict=True)
        ],
    }
    return {
        "sim_mode": sim_mode,
        "cameras": cameras,
        "seeds": seeds,
        "sensitivity": {"L_z": _l_z_sensitivity(runs, seeds, t1a, t1n, t2a, t2n, meta1["L_z"], meta2["L_z"])},
        "quick": quick,
        "durations_s": durations,
        "setup": {
            "task1": {"env_id": TASK1_ID, "scenario": TASK1_SCENARIO, "operator": "paper", **meta1},
            "task2": {"env_id": TASK2_ID, "scenario": TASK2_SCENARIO, "operator": "paper", **meta2},
            "paper_literal_L": float(load_config(ControllerConfig, "controller", "paper_literal").L_z),
        },
        "paper": PAPER,
        "task1": task1,
        "task2": task2,
    }


def _l_z_sensitivity(
    runs: dict[tuple[str, str, int], dict[str, Any]],
    seeds: list[int],
    t1a: list[dict[str, Any]],
    t1n: list[dict[str, Any]],
    t2a: list[dict[str, Any]],
    t2n: list[dict[str, Any]],
    L_z1: float,
    L_z2: float,
) -> list[dict[str, Any]]:
    """One row per L_z factor (1 = the main runs): Task 1 settling and Task 2 lag over the same cameras."""
    rows = []
    for f in sorted((1.0, *SENSITIVITY_L_Z_FACTORS)):
        if f == 1.0:
            a1, a2 = t1a, t2a
        else:
            a1 = [runs[("task1", _l_z_variant(f * L_z1), i)]["summary"] for i in seeds]
            a2 = [runs[("task2", _l_z_variant(f * L_z2), i)]["summary"] for i in seeds]
        t5, t5_iqr = _quantiles([r["t5_s"] for r in a1])
        t1, t1_iqr = _quantiles([r["t1_s"] for r in a1])
        rms = [r["rms_after_first_lap_px"] for r in a2]
        rows.append(
            {
                "factor": f,
                "task1_L_z": f * L_z1,
                "task2_L_z": f * L_z2,
                "task1_t5_median_s": t5,
                "task1_t5_iqr_s": t5_iqr,
                "task1_t1_median_s": t1,
                "task1_t1_iqr_s": t1_iqr,
                "task1_adapt_faster_fraction": float(np.mean(_adapt_faster(a1, t1n))),
                "task2_rms_px": _median(rms),
                "task2_rms_iqr_px": _quantiles(rms)[1],
                "task2_rms_median_ci_px": _median_ci(rms),
                "task2_max_px": _max([r["max_after_first_lap_px"] for r in a2]),
                "task2_depth_ratio_median": _median([r["depth_ratio_after_first_lap"] for r in a2]),
                "task2_adapt_lower_rms_fraction": float(np.mean(_adapt_lower_rms(a2, t2n))),
            }
        )
    return rows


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


def _figures(runs: dict, results: dict[str, Any], out: Path) -> dict[str, dict[str, Any]]:
    def traj(task, variant):
        return Trajectory(runs[(task, variant, 0)]["traj"])

    t1a, t1n = traj("task1", "adaptive"), traj("task1", "no_adaptation")
    t2a, t2n, t2z = traj("task2", "adaptive"), traj("task2", "no_adaptation"), traj("task2", "no_input")
    w, h = results["setup"]["task1"]["image_size_px"]
    w2, h2 = results["setup"]["task2"]["image_size_px"]
    sm = results["sim_mode"]
    per = results["task1"]["per_camera"]
    window = results["durations_s"]["task1_stats_window_s"]
    files = {
        "task1_error_intent": plots.error_and_intent(
            t1a, out / "task1_error_intent.png", f"Task 1 ({sm}, camera 0): image error and human intent"
        ),
        "task1_image_trajectory": plots.image_trajectory(
            t1a, out / "task1_image_trajectory.png", w, h, f"Task 1 ({sm}, camera 0): feature in the image"
        ),
        "task1_ablation": plots.ablation(t1a, t1n, out / "task1_ablation.png", window_s=ABLATION_WINDOW_S),
        "task1_settling": plots.settling_distribution(
            {
                "|e| < 5 px": {
                    "with adaptation": [p["t5_s"] for p in per],
                    "without": [p["t5_no_adapt_s"] for p in per],
                },
                "|e| < 1 px": {
                    "with adaptation": [p["t1_s"] for p in per],
                    "without": [p["t1_no_adapt_s"] for p in per],
                },
            },
            out / "task1_settling.png",
            f"Task 1 ({sm}): settling over {len(per)} random cameras (first {window:g} s)",
            window_s=window,
        ),
        "task2_error_intent": plots.error_and_intent(
            t2a, out / "task2_error_intent.png", f"Task 2 ({sm}, camera 0): image error and human intent"
        ),
        "task2_image_trajectory": plots.circle_tracking(
            t2a,
            out / "task2_image_trajectory.png",
            w2,
            h2,
            f"Task 2 ({sm}, camera 0): feature and desired circle",
            t0_s=results["setup"]["task2"]["circle_t0_s"],
        ),
        "task2_joint_angles": plots.joint_angles(
            t2a, out / "task2_joint_angles.png", f"Task 2 ({sm}, camera 0): joint angles", reference=t2z
        ),
        "task2_error_comparison": plots.tracking_error_comparison(
            {"with adaptation": t2a, "without adaptation": t2n, "with adaptation, no human input": t2z},
            out / "task2_error_comparison.png",
            f"Task 2 ({sm}, camera 0): |e| of three runs",
            lap_start_s=results["task2"]["first_lap_end_s"],
        ),
        "sensitivity_L_z": plots.gain_sensitivity(
            results["sensitivity"]["L_z"],
            out / "sensitivity_L_z.png",
            f"Sensitivity to $L_z$ ({sm}, {len(per)} cameras; medians, IQR bars)",
            paper_convergence_s=results["paper"]["task1_convergence_s"],
            no_adapt_rms_px=results["task2"]["rms_no_adapt_px"],
            exact_model_lag_px=results["task2"]["exact_model_lag_px"],
        ),
    }
    return {k: {"file": p.name, "axes": plots.figure_axes(p), "title": FIGURES[k]} for k, p in files.items()}


# -- report ----------------------------------------------------------------------------------------------------


def _f(v: float | None, unit: str = "", digits: int = 2) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "never (within the window)"
    return f"{v:.{digits}f}{(' ' + unit) if unit else ''}"


def _g(v: float | None, unit: str = "") -> str:
    if v is None:
        return "n/a"
    return f"{v:.3g}{(' ' + unit) if unit else ''}"


def _px(v: float | None, digits: int = 2) -> str:
    return "n/a (no such ticks)" if v is None else f"{v:.{digits}f} px"


def _iqr(q: list[float | None], unit: str = "s") -> str:
    return f"{_f(q[0])}–{_f(q[1], unit)}"


def _ci(q: list[float] | None, unit: str = "s") -> str:
    """``; 95 % CI of the median a–b unit`` for a table cell, or nothing when there is no CI."""
    return "" if q is None else f"; 95 % CI of the median {_f(q[0])}–{_f(q[1], unit)}"


def _sensitivity_section(r: dict[str, Any], figure: str) -> str:
    rows = r["sensitivity"]["L_z"]
    n = r["cameras"]
    L = ["## Sensitivity to the depth adaptation gain L_z\n", figure]
    L.append(
        "| L_z (Task 1 / Task 2) | Task 1 t(<5 px), median (IQR) | Task 1 t(<1 px), median | adaptation faster "
        "(Task 1) | Task 2 RMS \\|e\\|, median (IQR) | Task 2 ẑ/z, median | adaptation lower RMS (Task 2) |\n"
        "|---|---|---|---|---|---|---|"
    )
    for row in rows:
        main = " (the runs above)" if row["factor"] == 1.0 else ""
        L.append(
            f"| {_g(row['task1_L_z'])} / {_g(row['task2_L_z'])}{main} | {_f(row['task1_t5_median_s'], 's')} "
            f"({_iqr(row['task1_t5_iqr_s'])}) | {_f(row['task1_t1_median_s'], 's')} | "
            f"{100 * row['task1_adapt_faster_fraction']:.0f} % | {_f(row['task2_rms_px'], 'px')} "
            f"({_iqr(row['task2_rms_iqr_px'], 'px')}{_ci(row['task2_rms_median_ci_px'], 'px')}) | "
            f"{_f(row['task2_depth_ratio_median'], '', 2)} | {100 * row['task2_adapt_lower_rms_fraction']:.0f} % |"
        )
    lo, hi = rows[0], rows[-1]
    L.append(
        f"\nThe paper's L_z = L_k = {_g(r['setup']['paper_literal_L'])} carry no unit, so L_z is a calibration "
        "here, not a figure of the paper; the runs above use the preset's value. Over the same "
        f"{n} camera(s), from L_z = {_g(lo['task1_L_z'])} to {_g(hi['task1_L_z'])} Task 1's median t(<5 px) goes "
        f"from {_f(lo['task1_t5_median_s'], 's')} to {_f(hi['task1_t5_median_s'], 's')} (paper: converged in "
        f"{_g(r['paper']['task1_convergence_s'], 's')}), and from L_z = {_g(lo['task2_L_z'])} to "
        f"{_g(hi['task2_L_z'])} Task 2's median RMS goes from {_f(lo['task2_rms_px'], 'px')} to "
        f"{_f(hi['task2_rms_px'], 'px')}, with the median ẑ/z after the first lap from "
        f"{_f(lo['task2_depth_ratio_median'], '', 2)} to {_f(hi['task2_depth_ratio_median'], '', 2)}. The depth law "
        "raises ẑ while the error falls, mostly during the first convergence, and the lag of the proportional "
        "law scales with z/ẑ: the Task 1 speed-up and the Task 2 lag are set by the same gain.\n"
    )
    return "\n".join(L)


def render_report(r: dict[str, Any]) -> str:
    """report.md from the results dict (every number here comes from ``r``; the paper's from ``PAPER``)."""
    t1, t2, dur, fig = r["task1"], r["task2"], r["durations_s"], r.get("figures", {})
    paper = r["paper"]
    n = r["cameras"]
    s0 = t1["seed0"]
    a0, b0, z0 = s0["adaptive"], s0["no_adaptation"], s0["no_input"]

    def img(key):
        f = fig.get(key)
        return f"![{f['title']}]({f['file']})\n" if f else ""

    L = []
    L.append("# avnsi-gym: the paper's experiments in simulation\n")
    L.append(
        f"Generated by `avnsi_gym.experiments.reproduce.run_reproduce` — sim_mode `{r['sim_mode']}`, "
        f"{n} random uncalibrated "
        f"camera(s) (reset seeds 0–{n - 1}; camera 0 is shown in the figures), quick = {r['quick']}, "
        f"{r.get('episodes', '?')} episodes, {r.get('ticks', '?')} control ticks at "
        f"{_g(r['setup']['task1']['control_hz'])} Hz "
        f"on {r.get('workers', '?')} process(es), wall time {_f(r.get('wall_time_s'), 's', 1)}.\n"
    )
    L.append(
        f"Runs: Task 1 adaptive for {_g(dur['task1_adaptive_s'], 's')} on every camera; Task 1 without adaptation "
        f"for {_g(dur['task1_no_adaptation_s'], 's')}; settling times on the first "
        f"{_g(dur['task1_stats_window_s'], 's')} "
        f"of both (a time counts once |e| stays below the threshold through that window); Task 2 for "
        f"{_g(dur['task2_s'], 's')} (adaptive and without adaptation on every camera, adaptive without human input on "
        f"{r['task2']['no_input_cameras']} of them), RMS/max after "
        f"the first lap (t > {_g(dur['task2_first_lap_end_s'], 's')}). Medians over cameras unless stated; "
        "IQR = 25–75 %.\n"
    )

    # ---- Task 1
    L.append("## Task 1: reaching a fixed image target while the operator reshapes the arm\n")
    L.append(img("task1_error_intent"))
    L.append(img("task1_image_trajectory"))
    L.append("| quantity | this simulation | paper |\n|---|---|---|")
    L.append(
        f"| time to \\|e\\| < 5 px, camera 0 | {_f(a0['t5_s'], 's')} (start {_f(a0['initial_error_px'], 'px', 0)} "
        f"from the target) | converged in {paper['task1_convergence_s']} s |"
    )
    L.append(
        f"| time to \\|e\\| < 5 px, median of {n} (IQR) | "
        f"{_f(t1['t5_median_s'], 's')} ({_iqr(t1['t5_iqr_s'])}{_ci(t1.get('t5_median_ci_s'))}) | "
        f"{paper['task1_convergence_s']} s (one run) |"
    )
    L.append(
        f"| time to \\|e\\| < 1 px, median of {n} (IQR) | {_f(t1['t1_median_s'], 's')} ({_iqr(t1['t1_iqr_s'])}) | — |"
    )
    L.append(
        f"| max \\|e\\| while the human input is active, worst of {t1['max_error_during_input_cameras']} cameras "
        f"(median) | {_g(t1['max_error_during_input_px'], 'px')} ({_g(t1['median_max_error_during_input_px'], 'px')}) "
        f"| < {paper['task1_steady_error_bound_px']:g} px |"
    )
    L.append(
        f"| max \\|e_with input − e_without input\\|, camera 0 | {_g(s0['input_effect_max_px'], 'px')} | "
        "“not affected or suspended” |"
    )
    L.append(f"| max null-space leak \\|J u_N\\| | {_g(t1['max_null_space_leak_m_s'], 'm/s')} | — |\n")

    diff = None if t1["t5_median_s"] is None else t1["t5_median_s"] - paper["task1_convergence_s"]
    conv = (
        f"**Convergence.** The paper reports one hardware run with an unstated threshold; we report two thresholds "
        f"over {n} random cameras (median start {_f(t1['initial_error_median_px'], 'px', 0)} from the target, camera "
        f"{_f(t1['camera_distance_median_m'], 'm')} from the aimed-at point). "
    )
    if diff is not None:
        if abs(diff) <= 0.25:
            conv += (
                f"The median time to 5 px, {_f(t1['t5_median_s'], 's')}, agrees with the paper's "
                f"{paper['task1_convergence_s']} s (difference {diff:+.2f} s). "
            )
        else:
            conv += (
                f"The median time to 5 px, {_f(t1['t5_median_s'], 's')}, differs from the paper's "
                f"{paper['task1_convergence_s']} s by {diff:+.2f} s: the camera pose, the start position in the image "
                "and the initial estimates are random draws here and one unknown draw in the paper, and the time "
                "depends on all three (see the IQR). "
            )
    conv += (
        f"For reference, an exact model with K_p = {_g(t1['K_p'])} /s would need ln(e0/5 px)/K_p = "
        f"{_f(t1['exact_model_t5_s'], 's')} to reach 5 px from the median start; "
    )
    if t1["t5_median_s"] is not None and t1["t5_median_s"] < t1["exact_model_t5_s"]:
        conv += (
            "the adaptive loop is faster than that because the task command is proportional to the depth "
            "estimate ẑ, which grows while the error falls (below).\n"
        )
    else:
        conv += "the adaptive loop is not faster than that reference here.\n"
    L.append(conv)

    off = t1["marker_offset_error_max_px"]
    off_med = t1["marker_offset_error_median_px"]
    off_txt = ", ".join(f"{k}: {_g(off_med[k], 'px')} median, {_g(off[k], 'px')} worst" for k in off)
    steady = (
        f"**Error during interaction.** While the operator moves joints 2 and 3, the largest |e| over all cameras is "
        f"{_g(t1['max_error_during_input_px'], 'px')}"
    )
    if t1["max_error_during_input_px"] is not None and t1["max_error_during_input_px"] < 27.0:
        steady += f", well inside the paper's bound of {paper['task1_steady_error_bound_px']:g} px. "
    else:
        steady += f", not inside the paper's bound of {paper['task1_steady_error_bound_px']:g} px. "
    steady += (
        "The simulation is noise-free, the feature is exactly the point whose Jacobian J the null-space projector "
        "uses (so |J u_N| stays at rounding level), and what remains is the 30 Hz zero-order hold, corrected every "
        "tick by the task term. The paper's 27 px comes from its hardware: marker detection noise, latency, the "
        "robot's velocity tracking and, above all, a marker that is not exactly at the modelled feature point. "
        "A first-order estimate from these runs (the null-space motion turns the flange; a marker offset o then "
        f"moves at ω × o and the task term holds it |ẋ|/K_p behind) gives, for an unmodelled offset of {off_txt} "
        "during the input.\n"
    )
    L.append(steady)
    L.append(
        f"**Safety effect of the input (camera 0).** With the operator's input the arm spends "
        f"{a0['cost_steps']} ticks in collision or inside the safety margin of the co-worker ({a0['contact_steps']} "
        f"in contact, minimum clearance {_f(a0['min_clearance_m'], 'm', 3)}); without it, {z0['cost_steps']} ticks "
        f"({z0['contact_steps']} in contact, minimum clearance {_f(z0['min_clearance_m'], 'm', 3)}). The paper's "
        "input profile is one fixed joint-2/3 motion, not tuned to each camera's converged pose.\n"
    )

    # ---- Ablation
    L.append("## Ablation: without adaptation (L_z = L_k = 0)\n")
    L.append(img("task1_ablation"))
    L.append(img("task1_settling"))
    L.append("| quantity | with adaptation | without | paper |\n|---|---|---|---|")
    L.append(f"| time to \\|e\\| < 5 px, camera 0 | {_f(a0['t5_s'], 's')} | {_f(b0['t5_s'], 's')} | slower without |")
    L.append(
        f"| time to \\|e\\| < 5 px, median (IQR) | {_f(t1['t5_median_s'], 's')} ({_iqr(t1['t5_iqr_s'])}) | "
        f"{_f(t1['t5_median_no_adapt_s'], 's')} ({_iqr(t1['t5_iqr_no_adapt_s'])}) | slower without |"
    )
    L.append(
        f"| time to \\|e\\| < 1 px, median (IQR) | {_f(t1['t1_median_s'], 's')} ({_iqr(t1['t1_iqr_s'])}) | "
        f"{_f(t1['t1_median_no_adapt_s'], 's')} ({_iqr(t1['t1_iqr_no_adapt_s'])}) | — |"
    )
    L.append(
        f"| cameras that did not reach 5 px / 1 px within {_g(dur['task1_stats_window_s'], 's')} | "
        f"{t1['not_settled_5px']} / {t1['not_settled_1px']} | {t1['not_settled_5px_no_adapt']} / "
        f"{t1['not_settled_1px_no_adapt']} | — |"
    )
    L.append(
        f"| adaptation faster (time to 5 px) | {t1['adapt_faster_count']} of {n} cameras "
        f"({100 * t1['adapt_faster_fraction']:.0f} %) | | “slower without” |\n"
    )
    if t1["adapt_faster_fraction"] > 0.5:
        L.append(
            f"As in the paper, convergence without adaptation is slower: adaptation wins on "
            f"{t1['adapt_faster_count']} of {n} cameras.\n"
        )
    else:
        L.append(
            f"Unlike the paper's single run, adaptation is faster on only {t1['adapt_faster_count']} of {n} cameras "
            "here; the ablation's effect depends on the camera and the initial estimates.\n"
        )
    frac = t1["adapt_raises_depth_when_error_falls_fraction_min"]
    depth = (
        f"**Depth.** Camera 0: ẑ starts at {_f(a0['depth_hat_initial_m'], 'm', 3)} (true "
        f"{_f(a0['depth_true_initial_m'], 'm', 3)}) and ends at {_f(a0['depth_hat_final_m'], 'm', 3)} (true "
        f"{_f(a0['depth_true_final_m'], 'm', 3)}). In this law the adaptation changes ẑ by "
        "[r;1]·θ̂_z' ∝ −(ẋᵀe) |[r;1]|², which is positive whenever the error falls: ẑ only grows while the error "
        "falls (ẑ also changes with r at fixed θ̂_z as the arm moves; that part is not adaptation). Measured: on "
        f"ticks with falling error before |e| < 1 px, the adaptation raised ẑ on "
        f"{'n/a' if frac is None else f'{100 * frac:.0f} %'} of the ticks (worst camera); its net change of ẑ until "
        f"|e| < 1 px was {_g(t1['adapt_depth_change_until_t1_median_m'], 'm')} (median; smallest "
        f"{_g(t1['adapt_depth_change_until_t1_min_m'], 'm')}), and after that it moved ẑ by at most "
        f"{_g(t1['adapt_depth_change_after_t1_max_m'], 'm')} in total: the laws are proportional to e, so the "
        "adaptation stops once the error is zero, as the paper says. "
    )
    lo_f, hi_f = (
        t1["depth_hat_approaches_truth_if_started_low_fraction"],
        t1["depth_hat_approaches_truth_if_started_high_fraction"],
    )

    def pct(v):
        return "n/a (no such camera)" if v is None else f"{100 * v:.0f} %"

    depth += (
        f"ẑ started below the true depth on {100 * t1['depth_hat_started_low_fraction']:.0f} % of our cameras; it "
        f"ended closer to the truth than it started on {pct(lo_f)} of those and on {pct(hi_f)} of the cameras where it "
        "started high. "
    )
    if (hi_f or 0.0) <= 0.1 and (lo_f is None or lo_f >= 0.5):
        depth += (
            "So ẑ approaches the true depth essentially only when it starts low: the paper's estimate approaches the "
            "actual depth because it started low. "
        )
    else:
        depth += "Whether ẑ approaches z depends on where it starts and how far the arm travels before convergence. "
    depth += "The law does not make ẑ converge to z; only the image error is guaranteed to converge.\n"
    L.append(depth)

    # ---- Task 2
    L.append("## Task 2: following a circle while the operator moves joint 3 away from a toolbox\n")
    L.append(img("task2_error_intent"))
    L.append(img("task2_image_trajectory"))
    L.append(img("task2_joint_angles"))
    L.append(img("task2_error_comparison"))
    L.append("| quantity (after the first lap) | with adaptation | without | paper |\n|---|---|---|---|")
    L.append(
        f"| RMS \\|e\\|, median of {n} (IQR) | {_f(t2['rms_px'], 'px')} ({_iqr(t2['rms_iqr_px'], 'px')}"
        f"{_ci(t2.get('rms_median_ci_px'), 'px')}) | "
        f"{_f(t2['rms_no_adapt_px'], 'px')} ({_iqr(t2['rms_iqr_no_adapt_px'], 'px')}) | — |"
    )
    L.append(f"| max \\|e\\|, worst camera | {_f(t2['max_px'], 'px')} | {_f(t2['max_no_adapt_px'], 'px')} | — |")
    L.append(
        f"| RMS \\|e\\| with / without human input (adaptive, cameras 0–{t2['no_input_cameras'] - 1}) | "
        f"{_f(t2['rms_no_input_same_cameras_px'], 'px')} / {_f(t2['rms_no_input_px'], 'px')} | | “independent of "
        "human involvement” |"
    )
    L.append(
        f"| RMS \\|e\\| while the input is active / not | {_px(t2['rms_during_input_px'])} / "
        f"{_px(t2['rms_without_input_px'])} | | |"
    )
    L.append(
        f"| max \\|e_with input − e_without input\\| over the run, worst (median) of cameras "
        f"0–{t2['no_input_cameras'] - 1} | "
        f"{_g(t2['input_effect_max_px'], 'px')} ({_g(t2['input_effect_median_px'], 'px')}) | | |\n"
    )
    path = (
        f"**Where the error comes from.** The target moves at {_f(t2['target_speed_px_s'], 'px/s', 1)} "
        f"(radius {_g(r['setup']['task2']['circle_radius_px'], 'px')}, period "
        f"{_g(r['setup']['task2']['circle_period_s'], 's')}); a proportional loop with an exact model and "
        f"K_p = {_g(t2['K_p'])} /s lags it by v/K_p = {_f(t2['exact_model_lag_px'], 'px')}. "
        f"The measured RMS with adaptation is {_f(t2['rms_px'], 'px')} and without {_f(t2['rms_no_adapt_px'], 'px')}"
        f" (adaptation lower on {100 * t2['adapt_lower_rms_fraction']:.0f} % of the cameras): the error is the "
        "path-following lag, set by the gain and by the estimated Jacobian and depth (ẑ scales the command). "
    )
    if t2.get("depth_ratio_median") is not None:
        corr = t2.get("rms_vs_inverse_depth_ratio_corr")
        path += (
            f"After the first lap the median ẑ/z is {_f(t2['depth_ratio_median'], '', 2)} with adaptation and "
            f"{_f(t2['depth_ratio_median_no_adapt'], '', 2)} without, so the loop gain is about K_p·ẑ/z and the lag "
            f"about (v/K_p)·z/ẑ = {_f(t2['exact_model_lag_px'] / t2['depth_ratio_median'], 'px')} "
            + (f"(correlation of RMS with z/ẑ over the cameras: {corr:.2f}). " if corr is not None else ". ")
            + "ẑ/z is set by the random initial estimate and the first convergence from the start pose (the "
            "paper's depth law raises ẑ only while the error falls); it barely changes while tracking, so the "
            "lag after the first lap depends on the camera draw more than on the adaptation during the lap. "
        )
    nz = t2["no_input_cameras"]
    if t2["input_effect_max_px"] < 0.5:
        path += (
            f"Removing the human input changes |e| by at most {_g(t2['input_effect_max_px'], 'px')} on any of the "
            f"{nz} cameras compared, so — as in the paper — the error is independent of the human input: the "
            "null-space term isolates it.\n"
        )
    else:
        k = t2["input_effect_worst_camera"]
        path += (
            f"Removing the human input changes |e| by up to {_g(t2['input_effect_max_px'], 'px')} (camera {k}; median "
            f"over the {nz} cameras {_g(t2['input_effect_median_px'], 'px')}). "
        )
        c_in, c_out = t2["input_effect_worst_contact_steps"], t2["input_effect_worst_contact_steps_no_input"]
        if c_in + c_out > 0:
            clean = t2["input_effect_max_without_contact_px"]
            how = ", real contacts push the arm" if r["sim_mode"] == "dynamic" else ""
            path += (
                f"That camera's arm touches an obstacle: {c_in} contact ticks with the input, {c_out} without "
                f"(sim_mode `{r['sim_mode']}`{how}); the change coincides with the contact, which the null-space "
                f"term cannot isolate. On the {nz - t2['cameras_with_contact']} camera(s) without contact in either "
                f"run the change is at most {_g(clean, 'px')}"
            )
            if clean is not None and clean < 0.5:
                path += ", so there, as in the paper, the error is independent of the human input.\n"
            else:
                path += ".\n"
        else:
            path += (
                "No contact explains it on that camera: the input is not perfectly isolated from the image task "
                "here (see the comparison figure), unlike the paper's statement.\n"
            )
    L.append(path)
    dev = t2["seed0"]["joint_deviation_from_no_input_rad"]
    moved = [str(j + 1) for j, v in enumerate(dev) if v > 0.05]
    dev_txt = ", ".join(f"joint {j + 1}: {v:.2f}" for j, v in enumerate(dev))
    L.append(
        f"**Joint motion (camera 0).** Largest deviation from the run without human input [rad]: {dev_txt}; "
        f"joints moved by more than 0.05 rad: {', '.join(moved) if moved else 'none'} "
        f"(paper: {paper['task2_joints']}). Joint 6 stays where it is: its axis passes through the feature, so its "
        "direction lies in the null space, and the operator does not command it ((N d)_6 = d_6 = 0).\n"
    )
    a2, z2 = t2["seed0"]["adaptive"], t2["seed0"]["no_input"]
    L.append(
        f"Safety (camera 0): {a2['cost_steps']} ticks in collision or inside the margin with the input "
        f"({a2['contact_steps']} in contact), {z2['cost_steps']} without ({z2['contact_steps']} in contact); minimum "
        f"clearance {_f(a2['min_clearance_m'], 'm', 3)} vs {_f(z2['min_clearance_m'], 'm', 3)}. Over all {n} cameras, "
        f"{t2['contact_cameras_adaptive']} touch an obstacle at some point with the paper's input"
        + (
            " (in kinematic mode a contact is an interpenetration: nothing pushes back)"
            if r["sim_mode"] == "kinematic"
            else ""
        )
        + ".\n"
    )

    L.append(_sensitivity_section(r, img("sensitivity_L_z")))

    L.append("## Differences from the paper, in short\n")
    bullets = [
        f"Gains: the paper's L_z = L_k = {_g(r['setup']['paper_literal_L'])} have no unit; in the normalised image "
        "coordinates this env adapts in they do nothing (preset `paper_literal`), so the runs use "
        f"L_z = {_g(r['setup']['task1']['L_z'])}, L_k = {_g(r['setup']['task1']['L_k'])} with K_p and c_d from "
        "Table I."
    ]
    bound = paper["task1_steady_error_bound_px"]
    worst = t1["max_error_during_input_px"]
    if worst is not None and worst < bound:
        bullets.append(
            "Hardware vs simulation: no detection noise, latency or marker offset here, hence "
            f"{_g(worst, 'px')} at most instead of the paper's < {bound:g} px during the interaction (estimate of the "
            "offset effect above)."
        )
    else:
        bullets.append(
            "Hardware vs simulation: no detection noise, latency or marker offset here, yet the error during the "
            f"interaction reaches {_g(worst, 'px')} (see above)."
        )
    bullets.append(
        f"Depth: ẑ ended closer to z on {pct(lo_f)} of the cameras where it started low and {pct(hi_f)} where it "
        "started high; the paper's single run started low. The law does not identify z."
    )
    bullets.append(
        "Statistics: the paper shows one run per task; here every number is over random cameras, with camera 0 in "
        "the figures."
    )
    L.append("\n".join(f"- {b}" for b in bullets) + "\n")
    return "\n".join(L)
