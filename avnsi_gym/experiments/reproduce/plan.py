"""What ``reproduce`` runs: the tasks, the constants of the experiment and the list of episodes (jobs)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym

from avnsi_gym.config import load_config
from avnsi_gym.control import ControllerConfig
from avnsi_gym.experiments.reproduce.results import Durations
from avnsi_gym.operators.scripted import load_paper_profiles

TASK1 = "task1"
TASK2 = "task2"
#: task -> (environment id, scenario)
TASK_ENVS = {
    TASK1: ("avnsi_gym/NullSpaceReach-v0", "paper_task1_coworker"),
    TASK2: ("avnsi_gym/NullSpaceTrack-v0", "paper_task2_toolbox"),
}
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
#: the depth adaptation gain L_z is scaled by these factors for the sensitivity runs (1 = the main runs)
SENSITIVITY_L_Z_FACTORS = (0.5, 2.0)

ADAPTIVE = "adaptive"
NO_ADAPTATION = "no_adaptation"
#: adaptive, with the ``none`` operator
NO_INPUT = "no_input"
#: adaptive, with the tracking feed-forward (``controller: {feedforward: true}``; beyond the paper)
FEEDFORWARD = "feedforward"

#: (task, variant, seed): how a job and its result are looked up
JobKey = tuple[str, str, int]


@dataclass(frozen=True)
class Job:
    """One episode to run (in a worker process)."""

    task: str  #: TASK1 or TASK2
    #: ADAPTIVE, NO_ADAPTATION, NO_INPUT (adaptive, operator none) or "L_z=<value>" (adaptive, that L_z)
    variant: str
    seed: int
    sim_mode: str
    max_steps: int
    keep: bool  #: return the whole trajectory (for figures)
    L_z: float | None = None  #: override of the controller preset's L_z (normalised units, x I4)

    @property
    def controller_overrides(self) -> dict[str, object]:
        """What this job changes in the task's controller preset."""
        overrides: dict[str, object] = {} if self.L_z is None else {"L_z": self.L_z}
        return overrides | ({"feedforward": True} if self.variant == FEEDFORWARD else {})

    @property
    def key(self) -> JobKey:
        return (self.task, self.variant, self.seed)


def l_z_variant(L_z: float) -> str:
    """The variant name of a sensitivity run with depth adaptation gain ``L_z``."""
    return f"L_z={L_z:g}"


def _episode_steps(task1_config, task2_config, quick: bool) -> tuple[int, int, int]:
    """Ticks of the Task 1 runs, of the Task 1 statistics window and of the Task 2 runs."""
    task1_steps = gym.spec(TASK_ENVS[TASK1][0]).max_episode_steps
    task2_steps = gym.spec(TASK_ENVS[TASK2][0]).max_episode_steps
    if quick:
        input_end_s = max(s.end_s for s in load_paper_profiles()["task1"])
        lap_end_s = task2_config.circle_t0_s + task2_config.circle_period_s
        task1_steps = min(task1_steps, int(round((input_end_s + QUICK_TASK1_AFTER_INPUT_S) * task1_config.control_hz)))
        task2_steps = min(task2_steps, int(round((lap_end_s + QUICK_TASK2_EXTRA_S) * task2_config.control_hz)))
    stats_steps = min(task1_steps, int(round(STATS_WINDOW_S * task1_config.control_hz)))
    return task1_steps, stats_steps, task2_steps


def _camera_jobs(seed: int, sim_mode: str, steps: tuple[int, int, int], l_z: tuple[float, float]) -> list[Job]:
    """The episodes of one camera: main runs, no-input run (first cameras) and the L_z sensitivity runs."""
    task1_steps, stats_steps, task2_steps = steps
    keep = seed == 0
    jobs = [
        Job(TASK1, ADAPTIVE, seed, sim_mode, task1_steps, keep),
        Job(TASK1, NO_ADAPTATION, seed, sim_mode, stats_steps, keep),
        Job(TASK2, ADAPTIVE, seed, sim_mode, task2_steps, keep),
        Job(TASK2, NO_ADAPTATION, seed, sim_mode, task2_steps, keep),
        Job(TASK2, FEEDFORWARD, seed, sim_mode, task2_steps, False),
    ]
    if seed < NO_INPUT_CAMERAS:
        jobs.append(Job(TASK2, NO_INPUT, seed, sim_mode, task2_steps, keep))
    for factor in SENSITIVITY_L_Z_FACTORS:
        task1_l_z, task2_l_z = factor * l_z[0], factor * l_z[1]
        jobs += [
            Job(TASK1, l_z_variant(task1_l_z), seed, sim_mode, stats_steps, False, task1_l_z),
            Job(TASK2, l_z_variant(task2_l_z), seed, sim_mode, task2_steps, False, task2_l_z),
        ]
    return jobs


def plan(cameras: int, sim_mode: str, quick: bool) -> tuple[list[Job], Durations]:
    """Every episode of a run over cameras ``0 .. cameras-1`` (see the package docstring) and the episodes' lengths."""
    from avnsi_gym.envs.null_space_env import EnvConfig  # lazily: PyBullet only when a run is planned

    task1_config, task2_config = load_config(EnvConfig, "env", "reach"), load_config(EnvConfig, "env", "track")
    steps = _episode_steps(task1_config, task2_config, quick)
    task1_steps, stats_steps, task2_steps = steps
    l_z = tuple(load_config(ControllerConfig, "controller", c.controller).L_z for c in (task1_config, task2_config))
    jobs = [job for seed in range(cameras) for job in _camera_jobs(seed, sim_mode, steps, l_z)]
    jobs.append(Job(TASK1, NO_INPUT, 0, sim_mode, task1_steps, True))
    durations = Durations(
        task1_adaptive_s=task1_steps / task1_config.control_hz,
        task1_no_adaptation_s=stats_steps / task1_config.control_hz,
        task1_stats_window_s=stats_steps / task1_config.control_hz,
        task2_s=task2_steps / task2_config.control_hz,
        task2_first_lap_end_s=task2_config.circle_t0_s + task2_config.circle_period_s,
    )
    return jobs, durations
