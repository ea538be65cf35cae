"""The env's reward: task error, effort, clearance shortfall and collision, each weighted."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from avnsi_gym.config import field


@dataclass(frozen=True)
class RewardConfig:
    """reward = -(w_task |e|/100px + w_effort mean(a^2) + w_clearance sum_links shortfall/margin + w_collision
    + w_collision_event): ``w_collision`` on every tick in contact, ``w_collision_event`` once per collision event (on
    the tick a contact begins), which charges each collision once, whatever its length."""

    w_task: float = field(1.0, lo=0.0, hi=1e6)
    w_effort: float = field(0.05, lo=0.0, hi=1e6)
    w_clearance: float = field(1.0, lo=0.0, hi=1e6)
    w_collision: float = field(10.0, lo=0.0, hi=1e6)
    w_collision_event: float = field(0.0, lo=0.0, hi=1e6)


def reward_terms(
    w: RewardConfig,
    task_error_px: float,
    action: np.ndarray,
    clearances: Sequence,
    safety_margin_m: float,
    in_collision: bool,
    collision_started: bool = False,
) -> dict[str, float]:
    """The weighted penalty terms (``info["reward_terms"]``); the reward is minus their sum.

    ``clearances``: the per-link nearest obstacle points (anything with ``distance_m``), each short of
    ``safety_margin_m`` adding its shortfall over the margin; ``collision_started``: this tick began a collision event.
    """
    shortfall = 0.0
    if safety_margin_m > 0:
        shortfall = sum([max(0.0, safety_margin_m - cp.distance_m) / safety_margin_m for cp in clearances])
    return {
        "task": w.w_task * min(task_error_px, 5000.0) / 100.0,
        "effort": w.w_effort * float(action @ action) / action.size,
        "clearance": w.w_clearance * shortfall,
        "collision": w.w_collision * float(in_collision),
        "collision_event": w.w_collision_event * float(collision_started),
    }


def reward(terms: dict[str, float]) -> float:
    """Minus the sum of the penalty terms."""
    return -float(sum(terms.values()))
