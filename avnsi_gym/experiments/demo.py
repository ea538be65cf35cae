"""The paper's Task 1 demo: the scripted operator of the first experiment, plus the ablation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from avnsi_gym.experiments import plots
from avnsi_gym.experiments.io import atomic_write_json, remove_stale_temporaries
from avnsi_gym.experiments.rollout import Trajectory, rollout, settling_time_s
from avnsi_gym.operators import make_operator

ENV_ID = "avnsi_gym/NullSpaceReach-v0"


def _summary(traj: Trajectory) -> dict[str, Any]:
    t, err = traj["t_s"], traj["task_error_px"]
    active = np.linalg.norm(traj["d"], axis=1) > 1e-9
    return {
        "initial_error_px": float(err[0]),
        "t_below_5px_s": settling_time_s(t, err, 5.0),
        "t_below_1px_s": settling_time_s(t, err, 1.0),
        "final_error_px": float(err[-1]),
        "max_error_during_input_px": float(err[active].max()) if active.any() else None,
        "max_null_space_leak_m_s": float(traj["null_space_leak"].max()),
        "saturated_steps": int(traj["saturated"].sum()),
        "min_sigma_J_m": float(traj["sigma_min_J"].min()),
        "depth_true_final_m": float(traj["depth_true_m"][-1]),
        "depth_hat_initial_m": float(traj["depth_hat_m"][0]),
        "depth_hat_final_m": float(traj["depth_hat_m"][-1]),
        "lyapunov_V_initial": float(traj["lyapunov_V"][0]),
        "lyapunov_V_final": float(traj["lyapunov_V"][-1]),
        "episode_s": float(t[-1]),
    }


def run_demo(
    out_dir: str | Path = "demo_out", seed: int = 0, duration_s: float | None = None, progress: bool = True
) -> dict[str, Any]:
    """Run Task 1 with the ``paper`` operator (adaptive) and the ablation on the same camera.

    Writes ``metrics.json``, ``task1_error_intent.png``, ``task1_image_trajectory.png`` and
    ``task1_ablation.png`` into ``out_dir``; returns the metrics.
    """
    if duration_s is not None and not 0 < duration_s < float("inf"):
        raise ValueError(f"--duration must be positive seconds, got {duration_s}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)
    runs: dict[str, Trajectory] = {}
    env_info: dict[str, Any] = {}
    max_steps = None
    for label, adaptation in (("adaptive", True), ("no_adaptation", False)):
        env = gym.make(ENV_ID, adaptation=adaptation)
        try:
            steps = env.spec.max_episode_steps
            if duration_s is not None:
                hz = env.unwrapped.config.control_hz
                max_steps = max(1, int(round(duration_s * hz)))
                if max_steps > steps:
                    longest = steps / hz
                    raise ValueError(f"--duration must be at most {longest:g} s (the Task 1 episode), got {duration_s}")
                steps = max_steps
            with tqdm(total=steps, desc=f"Task 1 ({label})", unit="tick", disable=not progress, leave=False) as bar:
                runs[label] = rollout(env, make_operator("paper", env), seed, max_steps=max_steps, progress=bar)
            if label == "adaptive":
                cam = env.unwrapped.true_camera
                env_info = {
                    "camera_K": cam.K,
                    "camera_position_m": cam.position_m,
                    "image_size_px": [cam.width_px, cam.height_px],
                    "controller": env.unwrapped.controller_config.__dict__,
                }
        finally:
            env.close()
    ad, ab = runs["adaptive"], runs["no_adaptation"]
    w, h = env_info["image_size_px"]
    figures = {
        "error_intent": plots.error_and_intent(
            ad, out / "task1_error_intent.png", "Task 1: image error (top) and human intent (bottom)"
        ),
        "image_trajectory": plots.image_trajectory(
            ad, out / "task1_image_trajectory.png", w, h, "Task 1: end-effector feature in the image"
        ),
        "ablation": plots.ablation(ad, ab, out / "task1_ablation.png"),
    }
    metrics = {
        "env_id": ENV_ID,
        "seed": seed,
        "operator": "paper",
        "adaptive": _summary(ad),
        "no_adaptation": _summary(ab),
        "setup": env_info,
        "figures": {k: v.name for k, v in figures.items()},
    }
    atomic_write_json(out / "metrics.json", metrics)
    return metrics
