"""The feature sensors behind one interface: ``reset(camera, rng)`` per episode, ``measure(truth)`` per tick
-> :class:`FeatureReading` (measured image point, whether it was measured, the sensor's info).

:class:`AnalyticFeatureSensor` delivers the true camera's exact projection; :class:`RenderedSensor` renders
the marker plate and detects it (``avnsi_gym.sensing.render``, imported on first use: OpenCV).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol

import numpy as np

from avnsi_gym.sensing.camera import PinholeCamera

if TYPE_CHECKING:
    from avnsi_gym.sensing.render import MarkerPlate, SensorConfig

#: the info of a sensor that has nothing to report
NO_INFO: Mapping[str, Any] = MappingProxyType({})


@dataclass(slots=True)
class Projection:
    """The feature point as the true camera sees it."""

    x_px: np.ndarray  #: image point; the image centre when the point lies on the camera's principal plane
    depth_m: float  #: along the optical axis; <= 0 behind the camera
    facing_cos: float  #: cosine between the flange normal and the direction to the camera
    in_image: bool  #: in front of the camera and inside the image


@dataclass(slots=True)
class FeatureReading:
    """One tick's measurement of the feature point."""

    x_px: np.ndarray | None  #: None when not measured
    visible: bool
    info: Mapping[str, Any]


class CameraView(NamedTuple):
    """The true camera's per-episode constants that a tick reads (``PinholeCamera`` recomputes them)."""

    P3: np.ndarray  #: K R (3x3)
    p4: np.ndarray  #: K t (3)
    position_m: np.ndarray
    width_px: float
    height_px: float
    cu: float  #: image centre c [px]
    cv: float

    @classmethod
    def of(cls, cam: PinholeCamera) -> CameraView:
        P = cam.P
        w, h = float(cam.width_px), float(cam.height_px)
        return cls(P[:, :3].copy(), P[:, 3].copy(), cam.position_m, w, h, 0.5 * w, 0.5 * h)

    def inside(self, u_px: float, v_px: float) -> bool:
        """``PinholeCamera.in_image`` (margin 0) on two floats."""
        return 0.0 <= u_px <= self.width_px and 0.0 <= v_px <= self.height_px

    def project(self, r_m: np.ndarray, normal: np.ndarray) -> Projection:
        """The feature point ``r_m`` [m] with the flange normal ``normal`` (unit), as this camera sees it."""
        u, v, z = (self.P3 @ r_m + self.p4).tolist()  # K (R r + t): z is the true depth [m]
        if z != 0.0 and math.isfinite(u / z) and math.isfinite(v / z):
            x = np.array((u / z, v / z))
        else:  # on the camera's principal plane: there is no image point
            x = np.array((self.cu, self.cv))
        to_cam = self.position_m - r_m
        facing = float(normal @ to_cam) / math.sqrt(float(to_cam @ to_cam))
        return Projection(x, z, facing, bool(z > 0 and self.inside(*x.tolist())))


class FeatureSensor(Protocol):
    """What the env asks of a sensor."""

    def reset(self, camera: PinholeCamera, rng: np.random.Generator) -> None: ...

    def measure(self, truth: Projection) -> FeatureReading: ...


class AnalyticFeatureSensor:
    """The exact projection by the true camera, measured when the point is in front of it and inside the image."""

    def reset(self, camera: PinholeCamera, rng: np.random.Generator) -> None:
        pass  # the truth the env projects is all it measures

    def measure(self, truth: Projection) -> FeatureReading:
        return FeatureReading(truth.x_px, truth.in_image, NO_INFO)


class RenderedSensor:
    """The marker plate rendered from the true camera and detected (with faults): ``RenderedFeatureSensor``.

    The inner sensor is built at the first reset, from that episode's camera and generator.
    """

    def __init__(self, client: Any, config: SensorConfig, plate: MarkerPlate):
        self.client = client
        self.config = config
        self.plate = plate
        self.inner = None  #: the ``RenderedFeatureSensor``, after the first reset

    def reset(self, camera: PinholeCamera, rng: np.random.Generator) -> None:
        if self.inner is None:
            from avnsi_gym.sensing.render import RenderedFeatureSensor

            self.inner = RenderedFeatureSensor(self.client, camera, self.config, rng, plate=self.plate)
        self.inner.reset(camera=camera, rng=rng)

    def measure(self, truth: Projection) -> FeatureReading:
        x, _, info = self.inner.measure(None)
        return FeatureReading(x, x is not None, info)
