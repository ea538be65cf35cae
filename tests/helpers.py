"""Shared helpers of the test suite."""

import math
import warnings

import numpy as np
import yaml

from avnsi_gym.robot.ur5 import fk_dh
from avnsi_gym.sensing.camera import CameraConfig, sample_camera

Q_START = np.array([0.0, -1.2, 1.5, -1.9, -np.pi / 2, 0.0])
TARGET_M = np.array([-0.45, 0.35, 0.45])


def random_camera(rng):
    return sample_camera(rng, CameraConfig(), TARGET_M, fk_dh(Q_START))


def push_joints_2_and_3_after_convergence(env, seed=0, settle_steps=180, push_steps=240):
    """Converge with d = 0, then apply the paper's d = [0, .3, -.3, 0, 0, 0] rad/s.

    Returns (largest joint change [rad], worst image error during the push [px]).
    """
    obs, info = env.reset(seed=seed)
    for _ in range(settle_steps):
        obs, _, _, _, info = env.step(np.zeros(6))
    q_before = info["q"]
    a = np.array([0.0, 0.3, -0.3, 0.0, 0.0, 0.0]) / env.unwrapped.d_max_rad_s
    worst = 0.0
    for _ in range(push_steps):
        obs, _, _, _, info = env.step(a)
        worst = max(worst, info["task_error_px"])
    return float(np.max(np.abs(info["q"] - q_before))), worst


def finite_everywhere(value) -> bool:
    """No NaN or inf anywhere in a (nested) dict / list / tuple of numbers and float arrays."""
    if isinstance(value, dict):
        return all(finite_everywhere(v) for v in value.values())
    if isinstance(value, (list, tuple)):
        return all(finite_everywhere(v) for v in value)
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        return bool(np.all(np.isfinite(value)))
    if isinstance(value, (float, np.floating)):
        return math.isfinite(float(value))
    return True


def rss_mb() -> float:
    """This process's resident memory (VmRSS) [MB]."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS in /proc/self/status")


def write_yaml(folder, data, name="config.yaml"):
    """``data`` dumped as YAML to ``folder / name``; returns the path."""
    path = folder / name
    path.write_text(yaml.safe_dump(data))
    return path


def check_env_both_ways(env) -> None:
    """gymnasium's and SB3's env checkers on the unwrapped env, with no SB3 warning about the observation."""
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    gym_check_env(env.unwrapped, skip_render_check=True)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env.unwrapped, warn=True)
    assert not [str(w.message) for w in caught if "observation" in str(w.message)]  # every key is 1-D


def load_tool(name: str):
    """``tools/<name>.py`` imported as a module (the tools are scripts, not a package)."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "tools" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
