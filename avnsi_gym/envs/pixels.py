"""Pixel observations: an RGB image of the scene, rendered by PyBullet's TinyRenderer each tick.

``view="camera"``: the uncalibrated eye-to-hand camera's viewpoint with its whole field of view, squeezed into
``width_px x height_px`` (the intrinsics scaled per axis). ``view="third_person"``: the fixed third-person viewpoint
of ``render()``. The image is a ``Box(0, 255, (H, W, 3), uint8)``, as SB3's ``CnnPolicy`` and
``MultiInputPolicy`` expect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from avnsi_gym.config import ConfigError, field
from avnsi_gym.sensing.camera import PinholeCamera

OBSERVATION_MODES = ("state", "pixels", "state+pixels")
PIXEL_VIEWS = ("camera", "third_person")


@dataclass(frozen=True)
class PixelConfig:
    """Size and viewpoint of the pixel observation (``gym.make(..., pixels={...})``)."""

    width_px: int = field(96, lo=8, hi=2048)
    height_px: int = field(96, lo=8, hi=2048)
    #: "camera" (the uncalibrated camera's viewpoint) or "third_person"
    view: str = "camera"

    def validate(self) -> None:
        if self.view not in PIXEL_VIEWS:
            raise ConfigError(f"key 'view' must be one of {', '.join(PIXEL_VIEWS)}, got {self.view!r}")


class PixelObserver:
    """Renders the pixel observation of a ``BulletWorld`` (re-aimed at each episode's camera by :meth:`reset`)."""

    def __init__(self, world, config: PixelConfig):
        self.world, self.config = world, config
        self._renderer = None

    def space(self) -> spaces.Box:
        return spaces.Box(0, 255, (self.config.height_px, self.config.width_px, 3), np.uint8)

    def reset(self, camera: PinholeCamera) -> None:
        """Aim the ``camera`` view at this episode's camera: its field of view in ``width x height`` pixels."""
        if self.config.view != "camera":
            return
        from avnsi_gym.sensing.render import CameraRenderer  # PyBullet rendering, only when pixels are asked for

        K = camera.K.copy()
        K[0] *= self.config.width_px / camera.width_px
        K[1] *= self.config.height_px / camera.height_px
        small = PinholeCamera(K, camera.R, camera.t, self.config.width_px, self.config.height_px)
        self._renderer = CameraRenderer(self.world.client, small)

    def __call__(self) -> np.ndarray:
        c = self.config
        if c.view == "third_person":
            return self.world.render_third_person(c.width_px, c.height_px)
        return np.ascontiguousarray(self._renderer.render(None))
