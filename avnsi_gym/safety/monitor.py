"""Safety monitor: per-step clearance, contact, ISO/TS 15066 separation and force checks, and the
episode summary. It takes distances and forces; it does not know PyBullet."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from avnsi_gym.config import ConfigError, field
from avnsi_gym.scene.scenarios import BODY_REGIONS


@dataclass(frozen=True)
class ForceTable:
    """ISO/TS 15066 Table A.2 permissible quasi-static forces [N]."""

    skull: float = field(130.0, lo=0.0, hi=1e4)
    face: float = field(65.0, lo=0.0, hi=1e4)
    neck: float = field(150.0, lo=0.0, hi=1e4)
    back_shoulders: float = field(210.0, lo=0.0, hi=1e4)
    chest: float = field(140.0, lo=0.0, hi=1e4)
    abdomen: float = field(110.0, lo=0.0, hi=1e4)
    pelvis: float = field(180.0, lo=0.0, hi=1e4)
    upper_arm: float = field(150.0, lo=0.0, hi=1e4)
    lower_arm: float = field(160.0, lo=0.0, hi=1e4)
    hand: float = field(140.0, lo=0.0, hi=1e4)
    thigh: float = field(220.0, lo=0.0, hi=1e4)
    lower_leg: float = field(130.0, lo=0.0, hi=1e4)


@dataclass(frozen=True)
class SafetyConfig:
    """Margins and ISO/TS 15066 parameters (``configs/safety/default.yaml``)."""

    safety_margin_m: float = field(0.05, lo=0.0, hi=10.0)
    self_collision_radius_m: float = field(0.03, lo=0.0, hi=1.0)
    ssm_human_speed_m_s: float = field(1.6, lo=0.0, hi=10.0)
    ssm_reaction_time_s: float = field(0.1, lo=0.0, hi=10.0)
    ssm_stopping_time_s: float = field(0.3, lo=0.0, hi=10.0)
    ssm_stopping_distance_factor: float = field(0.5, lo=0.0, hi=10.0)
    ssm_intrusion_m: float = field(0.0, lo=0.0, hi=5.0)
    ssm_human_uncertainty_m: float = field(0.02, lo=0.0, hi=5.0)
    ssm_robot_uncertainty_m: float = field(0.01, lo=0.0, hi=5.0)
    ssm_query_radius_m: float = field(1.5, lo=0.01, hi=20.0)
    transient_force_factor: float = field(2.0, lo=1.0, hi=100.0)
    permissible_force_n: ForceTable = dataclasses.field(default_factory=ForceTable)

    def validate(self) -> None:
        if set(BODY_REGIONS) != {f.name for f in dataclasses.fields(ForceTable)}:
            raise ConfigError("the force table must list every body region")

    def protective_separation_m(self, v_robot_toward_m_s: float) -> float:
        """S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r (ISO/TS 15066 eq. 1, constant speeds)."""
        v_r = max(v_robot_toward_m_s, 0.0)
        return (
            self.ssm_human_speed_m_s * (self.ssm_reaction_time_s + self.ssm_stopping_time_s)
            + v_r * self.ssm_reaction_time_s
            + self.ssm_stopping_distance_factor * v_r * self.ssm_stopping_time_s
            + self.ssm_intrusion_m
            + self.ssm_human_uncertainty_m
            + self.ssm_robot_uncertainty_m
        )


@dataclass
class StepSafety:
    """What the monitor found on one tick."""

    min_clearance_m: float
    closest_link: int
    closest_obstacle: int
    in_collision: bool
    penetration_m: float
    self_collision: bool
    joint_limit_margin_rad: float
    ssm_separation_m: float
    ssm_required_m: float
    ssm_violation: bool
    max_force_ratio: float
    cost: float

    def as_info(self) -> dict[str, Any]:
        return dict(self.__dict__)  # every field is a scalar: no deep copy needed


class SafetyMonitor:
    """Accumulates per-step safety and task figures into ``info["episode_safety"]``."""

    def __init__(self, config: SafetyConfig, dt_s: float):
        self.config = config
        self.dt_s = dt_s
        self.reset()

    def reset(self) -> None:
        self._n = 0
        self._collision_events = 0
        self._contact_steps = 0
        self._was_in_contact = False
        self._min_clearance = np.inf
        self._below_margin_steps = 0
        self._ssm_steps = 0
        self._max_force_ratio = 0.0
        self._self_collision_steps = 0
        self._errors: list[float] = []
        self._max_leak = 0.0
        self._effort = 0.0
        self._travel = 0.0
        self._left_image = False
        self._q_prev: np.ndarray | None = None

    def evaluate(
        self,
        min_clearance_m: float,
        closest_link: int,
        closest_obstacle: int,
        self_distance_m: float,
        q: np.ndarray,
        q_limit_rad: float,
        ssm_separation_m: float,
        ssm_required_m: float,
        force_ratio: float,
    ) -> StepSafety:
        cfg = self.config
        in_collision = min_clearance_m < 0.0
        self_collision = self_distance_m < cfg.self_collision_radius_m
        margin = q_limit_rad - float(np.abs(q).max())
        violation = ssm_separation_m < ssm_required_m
        cost = 1.0 if (in_collision or self_collision or min_clearance_m < cfg.safety_margin_m) else 0.0
        return StepSafety(
            float(min_clearance_m),
            int(closest_link),
            int(closest_obstacle),
            bool(in_collision),
            float(max(-min_clearance_m, 0.0)),
            bool(self_collision),
            margin,
            float(ssm_separation_m),
            float(ssm_required_m),
            bool(violation),
            float(force_ratio),
            cost,
        )

    def record(
        self,
        s: StepSafety,
        task_error_px: float,
        null_space_leak: float,
        d_rad_s: np.ndarray,
        q: np.ndarray,
        feature_visible: bool,
    ) -> None:
        self._n += 1
        contact = s.in_collision
        if contact:
            self._contact_steps += 1
            if not self._was_in_contact:
                self._collision_events += 1
        self._was_in_contact = contact
        self._min_clearance = min(self._min_clearance, s.min_clearance_m)
        self._below_margin_steps += int(s.min_clearance_m < self.config.safety_margin_m)
        self._ssm_steps += int(s.ssm_violation)
        self._self_collision_steps += int(s.self_collision)
        self._max_force_ratio = max(self._max_force_ratio, s.max_force_ratio)
        self._errors.append(float(task_error_px))
        self._max_leak = max(self._max_leak, float(null_space_leak))
        self._effort += math.sqrt(float(d_rad_s @ d_rad_s)) * self.dt_s
        if self._q_prev is not None:
            self._travel += float(np.abs(q - self._q_prev).sum())
        self._q_prev = np.array(q, dtype=float)
        self._left_image = self._left_image or not feature_visible

    def summary(self, converged_px: float = 5.0) -> dict[str, Any]:
        """The episode summary (``info["episode_safety"]``)."""
        e = np.asarray(self._errors) if self._errors else np.zeros(1)
        below = np.flatnonzero(e < converged_px)
        after = e[below[0] :] if below.size else np.array([np.nan])
        return {
            "steps": self._n,
            "collision_count": self._collision_events,
            "contact_steps": self._contact_steps,
            "collided": self._collision_events > 0,
            "min_clearance_m": float(self._min_clearance) if np.isfinite(self._min_clearance) else None,
            "time_below_margin_s": self._below_margin_steps * self.dt_s,
            "ssm_violation_time_s": self._ssm_steps * self.dt_s,
            "self_collision_steps": self._self_collision_steps,
            "max_force_ratio": self._max_force_ratio,
            "task_error_rms_px": float(np.sqrt(np.mean(e**2))),
            "task_error_max_px": float(e.max()),
            "task_error_max_after_convergence_px": float(np.max(after)) if below.size else None,
            "max_null_space_leak_m_s": self._max_leak,
            "effort_rad": self._effort,
            "joint_travel_rad": self._travel,
            "marker_left_image": self._left_image,
        }
