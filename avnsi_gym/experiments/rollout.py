"""Roll out one episode with an operator and record what the paper's figures need."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from avnsi_gym.operators import Operator

RECORDED = (
    "t_s",
    "x_px",
    "x_d_px",
    "task_error_px",
    "d",
    "u",
    "q",
    "depth_true_m",
    "depth_hat_m",
    "lyapunov_V",
    "null_space_leak",
    "sigma_min_J",
    "saturated",
    "feature_visible",
    "min_clearance_m",
    "cost",
)


@dataclass
class Trajectory:
    """Per-tick arrays of one episode (index 0 = after reset), its return and its number of steps."""

    data: dict[str, np.ndarray] = field(default_factory=dict)
    total_reward: float = 0.0
    steps: int = 0

    def __getitem__(self, key: str) -> np.ndarray:
        return self.data[key]


def rollout(
    env: Any,
    operator: Operator,
    seed: int | None,
    max_steps: int | None = None,
    progress: Any = None,
    record: Sequence[str] = RECORDED,
    on_step: Callable[[int, dict[str, Any]], None] | None = None,
) -> Trajectory:
    """Run ``operator`` on ``env`` from ``reset(seed=seed)`` until the episode ends, ``max_steps`` or the operator
    asks to stop (``operator.quit_requested``, e.g. the keyboard's quit key).

    ``record`` names the ``info`` keys kept per tick; ``on_step(step, info)`` is called after the reset (step 0) and
    after every step (a video frame, real-time pacing); ``progress`` (a tqdm bar) is advanced by one per step.
    """
    obs, info = env.reset(seed=seed)
    operator.reset(seed)
    rows = {k: [info[k]] for k in record}
    if on_step is not None:
        on_step(0, info)
    total = 0.0
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(operator.act(obs, info))
        total += reward
        steps += 1
        for k in record:
            rows[k].append(info[k])
        if progress is not None:
            progress.update(1)
        if on_step is not None:
            on_step(steps, info)
        if terminated or truncated or getattr(operator, "quit_requested", False):
            break
        if max_steps is not None and steps >= max_steps:
            break
    return Trajectory({k: np.asarray(v) for k, v in rows.items()}, total, steps)


def settling_time_s(t_s: np.ndarray, error_px: np.ndarray, threshold_px: float) -> float | None:
    """First time after which the error stays below ``threshold_px`` until the end; None if never."""
    above = np.flatnonzero(np.asarray(error_px) >= threshold_px)
    if above.size == 0:
        return float(t_s[0])
    if above[-1] == len(error_px) - 1:
        return None
    return float(t_s[above[-1] + 1])
