"""``gui_sliders``: one PyBullet GUI slider per joint, for ``render_mode="human"``.

Each slider sets that joint's intent ``d`` [rad/s] in ``[-d_max, d_max]``; the operator reads them every
tick (``readUserDebugParameter``) and returns ``d / d_max``. It needs the env's PyBullet client to be a
GUI connection (``gym.make(..., render_mode="human")``) and turns on PyBullet's debug panel, which the
env hides by default, so the sliders are visible.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from avnsi_gym.operators.base import register_operator
from avnsi_gym.robot import ur5


@register_operator("gui_sliders")
class GuiSlidersOperator:
    """Per-joint intent sliders in the PyBullet GUI (through the env's world: this module needs no PyBullet).

    Args:
        env: an avnsi_gym env made with ``render_mode="human"``.
        show_panel: turn on PyBullet's debug GUI panel (where the sliders live).
    """

    def __init__(self, env: Any, show_panel: bool = True):
        base = env.unwrapped
        self.world = base.world
        if not self.world.has_gui:
            raise ValueError(
                "the gui_sliders operator needs a PyBullet GUI connection: make the env with "
                f"render_mode='human' (this env's client has connection method {self.world.connection_method()!r}, "
                "not a GUI); use the 'keyboard' operator in a terminal instead"
            )
        self.d_max_rad_s = float(base.d_max_rad_s)
        if show_panel:
            self.world.show_gui_panel()
        self.slider_ids = [
            self.world.add_slider(f"d{i + 1} {name} [rad/s]", -self.d_max_rad_s, self.d_max_rad_s, 0.0)
            for i, name in enumerate(ur5.JOINT_NAMES)
        ]

    def reset(self, seed: int | None = None) -> None:
        pass  # PyBullet cannot move a slider programmatically: the user's settings carry over

    def intent_rad_s(self) -> np.ndarray:
        return np.array([self.world.read_slider(i) for i in self.slider_ids], dtype=float)

    def act(self, obs, info) -> np.ndarray:
        d = self.intent_rad_s()
        d = np.where(np.isfinite(d), d, 0.0)
        return np.clip(d / self.d_max_rad_s, -1.0, 1.0).astype(np.float32)

    def close(self) -> None:
        """Remove the sliders (if the GUI is still connected). Safe to call twice."""
        ids, self.slider_ids = self.slider_ids, []
        for i in ids:
            if not self.world.remove_debug_item(i):
                return
