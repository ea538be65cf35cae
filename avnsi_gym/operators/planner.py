"""``planner``: a surrogate operator that plans the null-space motion around moving obstacles.

When an obstacle starts moving, or changes velocity (by more than ``replan_velocity_change_m_s``, at most every
``replan_min_interval_s``: a person's hand changes velocity every tick), while the image target is fixed (a
``setpoint`` task, so the image task holds the flange point r), the operator extrapolates every moving obstacle at
its present velocity over ``horizon_s`` (less for a fast one: ``horizon_travel_m``) and plans a path on the
self-motion manifold of r that keeps the arm the largest margin away from them at the intent's speed limit
(:func:`avnsi_gym.operators.planning.plan_null_space_path`); the intent then tracks that path,
``d = c_d (q_dot_ref + track_gain_1_s (q_ref - q))`` (joint 6 left alone), which the null-space projector passes
unchanged because the path keeps r. Everywhere else -- no moving obstacle, a moving image target, no feasible path,
or the plan's horizon run out -- the intent is the ``fallback`` potential field's (``repulsive``: the potential
field with look-ahead and the pull-back to the nominal posture).

Like ``repulsive``, the operator reads the obstacles' present pose and velocity from the env (what a person
sees); it never reads their future.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from avnsi_gym.config import ConfigError, field, load_config
from avnsi_gym.control.linalg import saturate
from avnsi_gym.operators.base import register_operator
from avnsi_gym.operators.planning import CapsuleTrack, NullSpacePlan, plan_null_space_path
from avnsi_gym.operators.repulsive import RepulsiveOperator
from avnsi_gym.robot import ur5


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planning operator (``configs/operators/planner.yaml``)."""

    fallback: str = "repulsive"
    horizon_s: float = field(15.0, lo=0.1, hi=120.0)
    #: the horizon ends sooner when the fastest moving obstacle would travel this far (a hand extrapolated at its
    #: present velocity leaves the workspace within a second or two) [m]; at least one step
    horizon_travel_m: float = field(3.0, lo=0.01, hi=100.0)
    sample_s: float = field(0.25, lo=0.01, hi=10.0)
    step_s: float = field(0.5, lo=0.01, hi=10.0)
    n_directions: int = field(1500, lo=10, hi=100_000)
    speed_fraction: float = field(1.0, lo=0.01, hi=10.0)
    margins_m: list[float] = field([0.12, 0.09, 0.06, 0.04, 0.02, 0.0], lo=-1.0, hi=1.0)
    track_gain_1_s: float = field(2.0, lo=0.0, hi=100.0)
    goal_weight: float = field(2.0, lo=0.0, hi=1e3)
    self_margin_m: float = field(0.01, lo=-1.0, hi=1.0)
    #: a moving obstacle's velocity must change by more than this to trigger a new plan [m/s]
    replan_velocity_change_m_s: float = field(0.05, lo=0.0, hi=10.0)
    #: and at least this long after the last plan (a person's hand changes velocity every tick) [s]
    replan_min_interval_s: float = field(0.5, lo=0.0, hi=60.0)
    #: a new plan, too, when a joint (1-5) is further than this from the active plan's reference (at most every
    #: ``replan_min_interval_s``): the plan is then always one made from near the present posture, as an expert
    #: labelling a learner's states in DAgger needs [rad]; None = never
    replan_deviation_rad: float | None = field(None, lo=0.0, hi=10.0)

    def validate(self) -> None:
        per = self.step_s / self.sample_s
        if abs(per - round(per)) > 1e-9:
            raise ConfigError(f"key 'step_s' ({self.step_s}) must be a whole multiple of 'sample_s' ({self.sample_s})")
        if self.horizon_s < self.step_s:
            raise ConfigError(f"key 'horizon_s' ({self.horizon_s}) must be at least 'step_s' ({self.step_s})")
        if not self.margins_m:
            raise ConfigError("key 'margins_m' needs at least one margin")


@register_operator("planner")
class PlannerOperator:
    """Plans around moving obstacles, else defers to a potential field; ``config``: preset, path or mapping."""

    #: the settings' dataclass (a subclass's own)
    config_class: type[PlannerConfig] = PlannerConfig

    def __init__(self, env: Any, config: Any = "planner", overrides: dict | None = None):
        self.env = env.unwrapped
        self.config = load_config(self.config_class, "operators", config, overrides)
        self.fallback = RepulsiveOperator(env, config=self.config.fallback)
        self.d_max_rad_s = float(self.env.d_max_rad_s)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.fallback.reset(seed)
        self.plan: NullSpacePlan | None = None
        self._key: np.ndarray | None = None  #: the moving obstacles' velocities the plan (or failed plan) was made for
        self._planned_at_s = -np.inf
        self.plans_made = 0
        self.plans_failed = 0

    def moving_obstacles(self) -> list[tuple[Any, np.ndarray]]:
        """The obstacles moving now, each with its present velocity [m/s]."""
        t = self.env.t_s
        out = []
        for o in self.env.obstacles:
            if o.moving:
                v = o.velocity(t)
                if float(v @ v) > 0.0:
                    out.append((o, v))
        return out

    def horizon_s(self, moving: list[tuple[Any, np.ndarray]]) -> float:
        """The planning horizon [s]: ``horizon_s``, or less when the fastest moving obstacle covers
        ``horizon_travel_m`` sooner (whole steps, at least one)."""
        cfg = self.config
        fastest = max(float(np.linalg.norm(v)) for _, v in moving)
        horizon = min(cfg.horizon_s, cfg.horizon_travel_m / fastest)
        return max(cfg.step_s, cfg.step_s * np.floor(horizon / cfg.step_s + 1e-9))

    def replan(self, q: np.ndarray, moving: list[tuple[Any, np.ndarray]]) -> None:
        """A new :attr:`plan` from ``q`` against the ``moving`` obstacles, each extrapolated at its present velocity."""
        cfg, env = self.config, self.env
        t_rel = np.arange(int(round(self.horizon_s(moving) / cfg.sample_s)) + 1) * cfg.sample_s
        tracks = []
        for o, v in moving:  # each part translated at its present velocity (a turning part keeps its present axis)
            centre, half, radius = o.capsule_m(env.t_s)
            tracks.append(CapsuleTrack.extrapolated(centre, v, half, radius, t_rel))
        self.plan_against(q, tracks)

    def plan_against(self, q: np.ndarray, tracks: list[CapsuleTrack]) -> None:
        """Search a path from ``q`` that keeps clear of ``tracks`` (sampled every ``sample_s`` from now) at the
        configured speed limit and margins, ending near the field's nominal posture; it becomes :attr:`plan`."""
        cfg, env = self.config, self.env
        self.plan = plan_null_space_path(
            q,
            env.world.marker_position_m(),
            env.t_s,
            tracks,
            cfg.sample_s,
            v_max_rad_s=cfg.speed_fraction * self.d_max_rad_s / float(env.controller_config.c_d),
            step_s=cfg.step_s,
            n_directions=cfg.n_directions,
            margins_m=tuple(cfg.margins_m),
            q_goal=self.fallback.q_nominal,
            goal_weight=cfg.goal_weight,
            self_margin_m=cfg.self_margin_m,
        )
        self.plans_made += 1
        self.plans_failed += self.plan is None

    def _needs_plan(self, key: np.ndarray) -> bool:
        """A new plan when the set of moving obstacles changed, when their velocities changed by more than
        ``replan_velocity_change_m_s`` at least ``replan_min_interval_s`` after the last plan, or when the plan
        ran out."""
        cfg, t = self.config, self.env.t_s
        if self._key is None or key.shape != self._key.shape:
            return True
        if self.plan is not None and self.plan.reference(t)[2]:
            return True
        changed = float(np.abs(key - self._key).max()) > cfg.replan_velocity_change_m_s
        return changed and t - self._planned_at_s >= cfg.replan_min_interval_s - 1e-9

    def _drifted(self, q: np.ndarray) -> bool:
        """The arm is further than ``replan_deviation_rad`` off the active plan, at least ``replan_min_interval_s``
        after it was made."""
        cfg, t = self.config, self.env.t_s
        if cfg.replan_deviation_rad is None or self.plan is None:
            return False
        if t - self._planned_at_s < cfg.replan_min_interval_s - 1e-9:
            return False
        q_ref, _, done = self.plan.reference(t)
        return not done and float(np.abs(q_ref - q)[:5].max()) > cfg.replan_deviation_rad

    def intent_rad_s(self, info: dict[str, Any]) -> np.ndarray:
        """The intent [rad/s]: tracking the plan while one is active, else the field's."""
        q = np.asarray(info["q"], dtype=float)
        moving = self.moving_obstacles() if self.env.config.task == "setpoint" else []
        if not moving:
            self.plan, self._key = None, None
            return self.fallback.intent_rad_s(info)
        key = np.concatenate([v for _, v in moving])
        if self._needs_plan(key) or self._drifted(q):
            self._key, self._planned_at_s = key, self.env.t_s
            self.fallback.update_nominal(info)  # the plan ends near the field's nominal posture
            self.replan(q, moving)
        if self.plan is None or self.plan.reference(self.env.t_s)[2]:
            return self.fallback.intent_rad_s(info)
        return self.track_plan(q, info)

    def track_plan(self, q: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The intent [rad/s] that tracks the active plan, ``c_d (q_dot_ref + gain (q_ref - q))`` (joint 6 left
        alone); the field is not computed, but its nominal posture is kept and its filter handed the intent."""
        q_ref, q_dot_ref, _ = self.plan.reference(self.env.t_s)
        self.fallback.update_nominal(info)
        c_d = float(self.env.controller_config.c_d)
        d = c_d * (q_dot_ref + self.config.track_gain_1_s * (q_ref - q))
        d[ur5.N_JOINTS - 1] = 0.0
        self.fallback.set_filter_state(d)  # the field's filter starts from here when the plan hands back
        return d

    def act(self, obs, info) -> np.ndarray:
        a, _, _ = saturate(self.intent_rad_s(info) / self.d_max_rad_s, 1.0)
        return a.astype(np.float32)
