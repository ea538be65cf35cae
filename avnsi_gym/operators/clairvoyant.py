"""``clairvoyant``: a privileged operator that plans against the obstacles' true future (a teacher, not a person).

It is the ``planner`` with one difference: instead of extrapolating what it sees, it reads every obstacle's true
bounding capsule over a receding horizon (``horizon_s``; :func:`avnsi_gym.operators.planning.oracle_tracks`, as the
oracle bound does) and plans from the arm's actual posture, once the image task has converged (``start_s``). It
plans again every ``replan_every_s``, and sooner when the arm has drifted off the plan (``replan_deviation_rad``,
e.g. under a learner's actions in DAgger) or no path was found, at most every ``replan_min_interval_s`` (a
whole-episode horizon would fail as soon as one instant of it has no clear posture). Margins below zero are allowed
(the least-bad path when none keeps clear). A person cannot know the future: use it as an expert to distil a learned
operator from (``avnsi-gym train`` with ``algo: dagger``), never as a human surrogate in a results table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from avnsi_gym.config import field
from avnsi_gym.operators.base import register_operator
from avnsi_gym.operators.planner import PlannerConfig, PlannerOperator
from avnsi_gym.operators.planning import oracle_tracks


@dataclass(frozen=True)
class ClairvoyantConfig(PlannerConfig):
    """The planner's settings (``configs/operators/clairvoyant.yaml``) plus when to plan and when to plan again."""

    #: the first plan is made at this episode time (the image task has converged) [s]
    start_s: float = field(2.5, lo=0.0, hi=600.0)
    #: a new plan when a joint (1-5) is further than this from the plan's reference [rad]
    replan_deviation_rad: float | None = field(0.25, lo=0.0, hi=10.0)
    #: and at the latest this long after the last plan [s]
    replan_every_s: float = field(3.0, lo=0.01, hi=600.0)


@register_operator("clairvoyant")
class ClairvoyantOperator(PlannerOperator):
    """Plans over the obstacles' true future (privileged); ``config``: preset, path or mapping."""

    config_class = ClairvoyantConfig

    def __init__(self, env: Any, config: Any = "clairvoyant", overrides: dict | None = None):
        super().__init__(env, config, overrides)
        spec = getattr(env, "spec", None)
        steps = getattr(spec, "max_episode_steps", None)
        #: the episode's end [s] (its TimeLimit), else the planning horizon bounds the plan
        self.episode_end_s = None if steps is None else float(steps) * float(self.env.dt_s)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._planned_at_s = -np.inf

    def _plan_now(self, q: np.ndarray) -> bool:
        cfg, t = self.config, self.env.t_s
        if t < cfg.start_s - 1e-9:
            return False
        if self.plans_made == 0:
            return True
        if t - self._planned_at_s < cfg.replan_min_interval_s - 1e-9:
            return False
        if self.plan is None or t - self._planned_at_s >= cfg.replan_every_s - 1e-9:
            return True
        q_ref, _, done = self.plan.reference(t)
        dev = cfg.replan_deviation_rad
        return done or (dev is not None and float(np.abs(q_ref - q)[:5].max()) > dev)

    def _plan_true_future(self, q: np.ndarray, info: dict[str, Any]) -> None:
        cfg, env = self.config, self.env
        t = env.t_s
        end = t + cfg.horizon_s if self.episode_end_s is None else min(t + cfg.horizon_s, self.episode_end_s)
        n = max(int(np.floor((end - t) / cfg.step_s + 1e-9)), 1) * int(round(cfg.step_s / cfg.sample_s)) + 1
        self._planned_at_s = t
        self.fallback.update_nominal(info)
        self.plan_against(q, oracle_tracks(env.obstacles, t + np.arange(n) * cfg.sample_s))

    def intent_rad_s(self, info: dict[str, Any]) -> np.ndarray:
        """The intent [rad/s]: tracking the plan over the true future while one is active, else the field's."""
        q = np.asarray(info["q"], dtype=float)
        if self.env.config.task != "setpoint":
            return self.fallback.intent_rad_s(info)
        if self._plan_now(q):
            self._plan_true_future(q, info)
        if self.plan is None or self.plan.reference(self.env.t_s)[2]:
            return self.fallback.intent_rad_s(info)
        return self.track_plan(q, info)
