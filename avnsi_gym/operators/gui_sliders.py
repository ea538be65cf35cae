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
from avnsi_gym.sim.world import pybullet  # imported there with its start-up banner silenced

#: PyBullet connection methods that have a GUI (and so debug parameters)
GUI_CONNECTIONS = {pybullet.GUI, pybullet.GUI_SERVER, pybullet.GUI_MAIN_THREAD, pybullet.SHARED_MEMORY_GUI}


@register_operator("gui_sliders")
class GuiSlidersOperator:
    """Per-joint intent sliders in the PyBullet GUI.

    Args:
        env: an avnsi_gym env made with ``render_mode="human"``.
        show_panel: turn on PyBullet's debug GUI panel (where the sliders live).
    """

    def __init__(self, env: Any, show_panel: bool = True):
        base = env.unwrapped
        self.client = base.world.client
        info = self.client.getConnectionInfo()
        method = info.get("connectionMethod") if isinstance(info, dict) else None
        if not (isinstance(info, dict) and info.get("isConnected")) or method not in GUI_CONNECTIONS:
            raise ValueError(
                "the gui_sliders operator needs a PyBullet GUI connection: make the env with "
                f"render_mode='human' (this env's client has connection method {method!r}, "
                f"GUI is {pybullet.GUI}); use the 'keyboard' operator in a terminal instead"
            )
        self.d_max_rad_s = float(base.d_max_rad_s)
        if show_panel:
            self.client.configureDebugVisualizer(pybullet.COV_ENABLE_GUI, 1)
        self.slider_ids = [
            self.client.addUserDebugParameter(f"d{i + 1} {name} [rad/s]", -self.d_max_rad_s, self.d_max_rad_s, 0.0)
            for i, name in enumerate(ur5.JOINT_NAMES)
        ]

    def reset(self, seed: int | None = None) -> None:
        pass  # PyBullet cannot move a slider programmatically: the user's settings carry over

    def intent_rad_s(self) -> np.ndarray:
        return np.array([self.client.readUserDebugParameter(i) for i in self.slider_ids], dtype=float)

    def act(self, obs, info) -> np.ndarray:
        d = self.intent_rad_s()
        d = np.where(np.isfinite(d), d, 0.0)
        return np.clip(d / self.d_max_rad_s, -1.0, 1.0).astype(np.float32)

    def close(self) -> None:
        """Remove the sliders (if the GUI is still connected). Safe to call twice."""
        ids, self.slider_ids = self.slider_ids, []
        for i in ids:
            try:
                self.client.removeUserDebugItem(i)
            except pybullet.error:
                return
