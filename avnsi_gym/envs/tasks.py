"""Image-space tasks: where the feature should be at time t (pure numpy)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SetpointTask:
    """Paper Task 1: a fixed image target."""

    target_px: tuple[float, float] = (720.0, 540.0)

    def target(self, t_s: float) -> np.ndarray:
        return np.asarray(self.target_px, dtype=float)

    def target_velocity(self, t_s: float, dt_s: float) -> np.ndarray:
        """The target's mean image velocity over [t, t + dt] [px/s]: zero."""
        return np.zeros(2)


@dataclass(frozen=True)
class CircleTask:
    """Paper Task 2 (Table I): ``x = cx + R cos(w (t - t0))``, ``y = cy + R sin(w (t - t0))``, w = 2 pi / period.

    Before ``t0_s`` the target rests at the circle's start point.
    """

    center_px: tuple[float, float] = (720.0, 540.0)
    radius_px: float = 100.0
    period_s: float = 30.0
    t0_s: float = 0.0

    def target(self, t_s: float) -> np.ndarray:
        phase = 2.0 * np.pi / self.period_s * max(t_s - self.t0_s, 0.0)
        return np.array(
            [self.center_px[0] + self.radius_px * np.cos(phase), self.center_px[1] + self.radius_px * np.sin(phase)]
        )

    def target_velocity(self, t_s: float, dt_s: float) -> np.ndarray:
        """The target's mean image velocity over [t, t + dt] [px/s] (the secant: exact for one control tick)."""
        return (self.target(t_s + dt_s) - self.target(t_s)) / dt_s
