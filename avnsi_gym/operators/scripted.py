"""Scripted operators: ``none`` (d = 0) and ``paper`` (the human input of the paper's experiments)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from avnsi_gym.config import ConfigError, build_config, field, preset_path, read_yaml
from avnsi_gym.operators.base import register_operator


@register_operator("none")
class NoneOperator:
    """No human input: d = 0."""

    def __init__(self, env: Any = None):
        pass

    def reset(self, seed: int | None = None) -> None:
        pass

    def act(self, obs, info) -> np.ndarray:
        return np.zeros(6, dtype=np.float32)


@dataclass(frozen=True)
class IntentSegment:
    """``d_rad_s`` held from ``start_s`` to ``end_s``, ramped in and out with a raised cosine."""

    start_s: float = field(0.0, lo=0.0, hi=1e6)
    end_s: float = field(1.0, lo=0.0, hi=1e6)
    ramp_s: float = field(1.0, lo=0.0, hi=1e6)
    d_rad_s: list[float] = field([0.0] * 6, lo=-100.0, hi=100.0, length=6)

    def validate(self) -> None:
        if self.end_s <= self.start_s:
            raise ConfigError("key 'end_s' must be after 'start_s'")
        if 2 * self.ramp_s > self.end_s - self.start_s:
            raise ConfigError("key 'ramp_s' must be at most half the segment")

    def weight(self, t_s: float) -> float:
        if t_s <= self.start_s or t_s >= self.end_s:
            return 0.0
        if self.ramp_s <= 0:
            return 1.0
        rise = min(t_s - self.start_s, self.end_s - t_s) / self.ramp_s
        return 1.0 if rise >= 1.0 else 0.5 - 0.5 * np.cos(np.pi * rise)


def intent_profile(t_s: float, segments: list[IntentSegment]) -> np.ndarray:
    """Sum of the segments' intents at time t [rad/s]."""
    d = np.zeros(6)
    for seg in segments:
        w = seg.weight(t_s)
        if w:
            d += w * np.asarray(seg.d_rad_s)
    return d


def load_paper_profiles(source: str | None = None) -> dict[str, list[IntentSegment]]:
    path = preset_path("operators", "paper") if source is None else source
    data = read_yaml(path)
    if not isinstance(data, dict) or set(data) - {"task1", "task2"}:
        raise ConfigError(f"{path}: top level must have only the keys 'task1' and 'task2'")
    out = {}
    for key, segs in data.items():
        if not isinstance(segs, list):
            raise ConfigError(f"{path}: key '{key}' must be a list of segments")
        out[key] = [build_config(IntentSegment, s, str(path), prefix=f"{key}[{i}].") for i, s in enumerate(segs)]
    return out


@register_operator("paper")
class PaperOperator:
    """The paper's human input: Task 1 (joints 2 and 3 from t ~ 6 s, back by ~ 30 s) on the setpoint
    task, Task 2 (joint 3 from t ~ 15.8 s, back by ~ 57 s) on the circle task.

    Profiles live in ``configs/operators/paper.yaml``; ``profile`` picks one explicitly.
    """

    def __init__(self, env: Any, profile: str | None = None, config: str | None = None):
        base = env.unwrapped
        self.d_max_rad_s = float(base.d_max_rad_s)
        profiles = load_paper_profiles(config)
        if profile is None:
            profile = "task1" if base.config.task == "setpoint" else "task2"
        if profile not in profiles:
            raise ValueError(f"unknown paper profile {profile!r}; available: {', '.join(profiles)}")
        self.profile = profile
        self.segments = profiles[profile]
        peak = max((np.max(np.abs(s.d_rad_s)) for s in self.segments), default=0.0)
        if peak > self.d_max_rad_s + 1e-12:
            raise ValueError(
                f"paper profile {profile!r} asks for {peak} rad/s, above the env's d_max_rad_s = {self.d_max_rad_s}"
            )

    def reset(self, seed: int | None = None) -> None:
        pass

    def intent_rad_s(self, t_s: float) -> np.ndarray:
        return intent_profile(t_s, self.segments)

    def act(self, obs, info) -> np.ndarray:
        # the env applies this action during the tick that starts at info["t_s"]
        return (self.intent_rad_s(float(info["t_s"])) / self.d_max_rad_s).astype(np.float32)
