"""Render what a :class:`~avnsi_gym.sensing.camera.PinholeCamera` sees with PyBullet's TinyRenderer, and the
rendered feature sensor built on it (an ArUco plate that follows the flange, ROI rendering, detection,
faults). Takes a ``BulletClient``; knows no env.

Convention. The view matrix is ``diag(1, -1, -1, 1) [R t; 0 1]`` (OpenCV camera frame: x right, y down,
z forward, to OpenGL eye coordinates: x right, y up, looking down -z). The projection matrix maps the
pinhole ``u = (fx x + s y) / z + u0``, ``v = fy y / z + v0`` to normalised device coordinates
``x_ndc = 2 (u + a) / W - 1``, ``y_ndc = 1 - 2 (v + b) / H`` with the depth ``z`` as clip ``w``, so
depth is positive in front of the camera, image rows grow downwards and nothing is mirrored.
``(a, b) = PIXEL_SHIFT = (0, 1)``: TinyRenderer samples rendered pixel ``i`` at window coordinate
``i`` (not ``i + 0.5``) and flips rows, and with this shift rendered pixel ``(col i, row j)`` shows
the scene at ``(u, v) = (i, j)``, the OpenCV convention of ``project()`` and of ArUco corners (checked
by ``tests/test_sensing_render.py`` with sphere centroids: < 0.1 px). An ROI is the same sensor
restricted to columns ``[x0, x0 + w)`` and rows ``[y0, y0 + h)``: the same matrices with
``u0 - x0, v0 - y0`` and size ``w x h`` (an off-axis frustum); its pixels equal the full frame's crop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avnsi_gym.config import ConfigError, field
from avnsi_gym.resources import assets_dir
from avnsi_gym.sensing import aruco
from avnsi_gym.sensing.camera import PinholeCamera
from avnsi_gym.sensing.faults import FaultConfig, FaultInjector
from avnsi_gym.sensing.pose import PoseAmbiguityResolver, ambiguity_ratio, offset_shift_px, square_pose_candidates

#: (a, b) added to (u, v) before the NDC mapping; see the module docstring
PIXEL_SHIFT = (0.0, 1.0)
_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def marker_asset_paths() -> tuple[Path, Path]:
    """The shipped plate mesh (OBJ) and its ArUco texture (PNG), written by ``tools/write_marker_assets.py``."""
    d = assets_dir() / "marker"
    return d / "marker_plate.obj", d / f"marker_4x4_50_id{aruco.MARKER_ID}.png"


#: plate geometry of the shipped asset (tools/write_marker_assets.py): printed face z = 0, normal +z
PLATE_SIDE_M = 0.08
MARKER_SIDE_M = 0.06
PLATE_THICKNESS_M = 0.002


# -- matrices ------------------------------------------------------------------------------------
def view_matrix(camera: PinholeCamera) -> np.ndarray:
    """4x4 OpenGL view matrix (world to eye) of ``camera``."""
    T = np.eye(4)
    T[:3, :3] = camera.R
    T[:3, 3] = camera.t
    return _GL_FROM_CV @ T


def projection_matrix(K: np.ndarray, width_px: int, height_px: int, near_m: float, far_m: float) -> np.ndarray:
    """4x4 OpenGL projection matrix reproducing the pinhole ``K`` on a ``width x height`` window."""
    if not 0.0 < near_m < far_m:
        raise ValueError(f"need 0 < near < far, got {near_m}, {far_m}")
    K = np.asarray(K, dtype=float)
    fx, s, u0 = K[0]
    fy, v0 = K[1, 1], K[1, 2]
    a, b = PIXEL_SHIFT
    W, H = float(width_px), float(height_px)
    return np.array(
        [
            [2.0 * fx / W, -2.0 * s / W, 1.0 - 2.0 * (u0 + a) / W, 0.0],
            [0.0, 2.0 * fy / H, 2.0 * (v0 + b) / H - 1.0, 0.0],
            [0.0, 0.0, -(far_m + near_m) / (far_m - near_m), -2.0 * far_m * near_m / (far_m - near_m)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def _gl(M: np.ndarray) -> list[float]:
    """Column-major flattening, as PyBullet expects."""
    return np.asarray(M, dtype=float).T.reshape(16).tolist()


@dataclass(frozen=True)
class Roi:
    """A sub-window of the sensor: columns ``[x0, x0 + w)``, rows ``[y0, y0 + h)`` [px]."""

    x0: int
    y0: int
    w: int
    h: int

    @property
    def origin(self) -> tuple[int, int]:
        return (self.x0, self.y0)

    @staticmethod
    def around(centre_px, side_px: int, width_px: int, height_px: int) -> Roi:
        """A ``side x side`` window centred on ``centre_px``, shifted to lie inside the sensor."""
        w = int(min(side_px, width_px))
        h = int(min(side_px, height_px))
        c = np.asarray(centre_px, dtype=float)
        x0 = int(np.clip(np.round(c[0] - w / 2.0), 0, width_px - w))
        y0 = int(np.clip(np.round(c[1] - h / 2.0), 0, height_px - h))
        return Roi(x0, y0, w, h)


class CameraRenderer:
    """TinyRenderer images of a ``PinholeCamera`` in a PyBullet client (full frame or an ROI)."""

    def __init__(self, client, camera: PinholeCamera, near_m: float = 0.05, far_m: float = 10.0):
        self.client = client
        self.near_m, self.far_m = float(near_m), float(far_m)
        self.set_camera(camera)

    def set_camera(self, camera: PinholeCamera) -> None:
        self.camera = camera
        self._view = _gl(view_matrix(camera))

    def roi_camera_matrices(self, roi: Roi | None) -> tuple[list[float], list[float], int, int]:
        cam = self.camera
        if roi is None:
            roi = Roi(0, 0, cam.width_px, cam.height_px)
        K = cam.K.copy()
        K[0, 2] -= roi.x0
        K[1, 2] -= roi.y0
        return self._view, _gl(projection_matrix(K, roi.w, roi.h, self.near_m, self.far_m)), roi.w, roi.h

    def render(self, roi: Roi | None = None) -> np.ndarray:
        """RGB uint8 image (h, w, 3) of the ROI (the full sensor if ``None``); row 0 is the top."""
        view, proj, w, h = self.roi_camera_matrices(roi)
        c = self.client
        img = c.getCameraImage(w, h, view, proj, renderer=c.ER_TINY_RENDERER, flags=c.ER_NO_SEGMENTATION_MASK)
        return np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[:, :, :3]


# -- the marker plate --------------------------------------------------------------------------------
class MarkerPlate:
    """A visual-only ArUco plate (its own multibody: mass 0, no collision shape) that follows a robot link.

    ``sync()`` moves it with ``resetBasePositionAndOrientation`` to the link's world frame composed with
    the mount transform; call it after every change of the joint angles and before rendering (the sensor
    does). Having no collision shape and being a separate body, it changes neither the robot's dynamics
    nor any contact or closest-point query. Its base frame is the mount frame; the printed face lies
    ``face_offset_m`` along the mount frame's +z (the face normal). The default, one plate thickness
    (2 mm), seats the plate's back on the flange end cap (``z = 0`` of ``marker_link``), so the printed
    centre is ``r + 2 mm n``: a face closer than about 1 mm to the coplanar cap loses the depth test to it
    in TinyRenderer (0.5 mm did). The sensor reports the point ``face_offset_m`` behind the printed
    centre, i.e. ``r`` (``SensorConfig.correct_face_offset``); where that point is in the image depends on
    the plate's pose, which the sensor estimates (``avnsi_gym.sensing.pose``), resolving the grazing-view
    ambiguity with the plate's world orientation (:attr:`rotation`, the robot's forward kinematics).
    """

    def __init__(self, client, body_id: int, robot_id: int, link: int, mount_pos, mount_orn, face_offset_m: float):
        self.client = client
        self.body_id = body_id
        self.robot_id = robot_id
        self.link = link
        self.mount_pos = list(mount_pos)
        self.mount_orn = list(mount_orn)
        self.face_offset_m = float(face_offset_m)
        self._pos = np.zeros(3)
        self._R = np.eye(3)
        self.sync()

    @classmethod
    def attach(
        cls,
        client,
        robot_id: int,
        link: int,
        *,
        mount_xyz_m=(0.0, 0.0, 0.0),
        mount_rpy_rad=(0.0, 0.0, 0.0),
        face_offset_m: float = PLATE_THICKNESS_M,
    ) -> MarkerPlate:
        """Create the plate on ``link`` of ``robot_id`` (e.g. ``world.marker_link``, face normal = flange normal)."""
        obj, png = marker_asset_paths()
        vis = client.createVisualShape(
            client.GEOM_MESH, fileName=str(obj), meshScale=[1.0, 1.0, 1.0], visualFramePosition=[0, 0, face_offset_m]
        )
        body = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis)
        tex = client.loadTexture(str(png))
        client.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1])
        orn = client.getQuaternionFromEuler(list(mount_rpy_rad))
        return cls(client, body, robot_id, link, mount_xyz_m, orn, face_offset_m)

    def sync(self) -> None:
        c = self.client
        st = c.getLinkState(self.robot_id, self.link, computeForwardKinematics=True)
        pos, orn = c.multiplyTransforms(st[4], st[5], self.mount_pos, self.mount_orn)
        c.resetBasePositionAndOrientation(self.body_id, pos, orn)
        self._pos = np.asarray(pos, dtype=float)
        self._R = np.asarray(c.getMatrixFromQuaternion(orn), dtype=float).reshape(3, 3)

    @property
    def mount_position_m(self) -> np.ndarray:
        """World position of the mount origin at the last ``sync()`` (the feature point for a zero mount)."""
        return self._pos.copy()

    @property
    def rotation(self) -> np.ndarray:
        """World rotation of the mount frame (x right, y up on the printed marker, z its normal), last ``sync()``."""
        return self._R.copy()

    @property
    def normal(self) -> np.ndarray:
        """World unit normal of the printed face at the last ``sync()``."""
        return self._R[:, 2].copy()

    @property
    def centre_m(self) -> np.ndarray:
        """World position of the printed marker's centre at the last ``sync()``."""
        return self._pos + self.face_offset_m * self._R[:, 2]

    def facing_cos(self, camera_position_m: np.ndarray) -> float:
        """Cosine between the face normal and the direction from the marker centre to the camera."""
        d = np.asarray(camera_position_m, dtype=float) - self.centre_m
        return float(self.normal @ d / np.linalg.norm(d))

    def remove(self) -> None:
        self.client.removeBody(self.body_id)


# -- the sensor --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SensorConfig:
    """Rendered feature sensor: ROI policy, detector and faults."""

    #: ROI side bounds [px]; the side is roi_scale x the last detected marker's extent + 2 roi_margin_px
    roi_min_px: int = field(96, lo=32, hi=4096)
    roi_max_px: int = field(480, lo=32, hi=4096)
    roi_scale: float = field(1.15, lo=1.0, hi=10.0)
    roi_margin_px: float = field(8.0, lo=0.0, hi=1000.0)
    #: when the ROI finds nothing (or there is no prediction), render the full frame in the same tick
    full_frame_reacquire: bool = True
    #: while lost, try a full frame only every n-th tick (a 1440x1080 frame costs ~ 0.35 s); the ticks between
    #: render the window where the marker was last seen (the image task holds the feature there)
    reacquire_period_frames: int = field(15, lo=1, hi=10000)
    #: each full frame that finds nothing doubles the wait for the next, up to this factor
    reacquire_backoff_max: int = field(8, lo=1, hi=1024)
    #: reject a detection whose shortest side is below this fraction of its longest (grazing view: corners unreliable)
    min_side_ratio: float = field(0.4, lo=0.0, hi=1.0)
    #: ArUco corner refinement: contour, subpix, apriltag or none
    corner_refinement: str = "contour"
    #: the detector's minDistanceToBorder [px]
    min_distance_to_border_px: int = field(3, lo=0, hi=100)
    marker_id: int = field(0, lo=0, hi=49)
    #: report the point face_offset_m behind the printed centre (the mount origin, e.g. the flange origin r);
    #: that needs the plate's pose, whose grazing-view two-fold ambiguity is resolved as follows
    correct_face_offset: bool = True
    #: choose the pose implying the camera rotation held for the episode, with the plate's world orientation
    #: from the robot's kinematics (False: image only)
    pose_from_kinematics: bool = True
    #: until that rotation is known, the image decides only if the other IPPE pose reprojects this many times worse
    pose_ratio_min: float = field(5.0, lo=1.0, hi=1e6)
    #: a pose is consistent with the held camera rotation within this angle [deg]
    pose_tolerance_deg: float = field(10.0, lo=0.1, hi=90.0)
    #: two frames whose plate normals differ by at least this seed the rotation if exactly one pairing of
    #: their poses implies rotations this close [deg]
    pose_min_turn_deg: float = field(2.0, lo=0.1, hi=90.0)
    #: an undecided pose is used anyway (the mean of both corrections) if their corrections differ by at
    #: most this [px]; otherwise the detection is rejected (not visible)
    max_ambiguous_shift_px: float = field(0.5, lo=0.0, hi=100.0)
    near_m: float = field(0.05, lo=1e-4, hi=100.0)
    far_m: float = field(10.0, lo=1e-3, hi=1000.0)
    faults: FaultConfig = field(FaultConfig())

    def validate(self) -> None:
        if self.roi_min_px > self.roi_max_px:
            raise ConfigError("key 'roi_min_px' must not exceed 'roi_max_px'")
        if self.near_m >= self.far_m:
            raise ConfigError("key 'near_m' must be smaller than 'far_m'")
        if self.corner_refinement not in ("contour", "subpix", "apriltag", "none"):
            allowed = "contour, subpix, apriltag, none"
            raise ConfigError(f"key 'corner_refinement' = {self.corner_refinement!r}; allowed {allowed}")
        self.faults.validate()


class RenderedFeatureSensor:
    """Measure the marker's image position by rendering and detecting it, with faults.

    ``measure(predicted_px)`` renders an ROI around ``predicted_px`` (or around the sensor's own
    constant-velocity prediction from its last detections when ``None``), detects the marker, falls back
    to a full frame to re-acquire, applies the faults and returns ``(x_px or None, corners or None, info)``
    in full-sensor pixels (the measurement delivered this tick, i.e. captured ``latency_frames`` ago).

    A detection is not measured (``info["rejected"]`` says why; the ROI still follows it) when it is seen
    nearly edge-on (``min_side_ratio``) or when the face-offset correction needs the plate's pose and the
    pose cannot be told from its mirror image (``pose_*``; :mod:`avnsi_gym.sensing.pose`).
    """

    def __init__(
        self,
        client,
        camera: PinholeCamera,
        config: SensorConfig | None = None,
        rng: np.random.Generator | None = None,
        *,
        plate: MarkerPlate | None = None,
    ):
        self.client = client
        self.config = SensorConfig() if config is None else config
        self.plate = plate
        self.renderer = CameraRenderer(client, camera, self.config.near_m, self.config.far_m)
        self.detector = aruco.MarkerDetector(
            self.config.marker_id, self.config.corner_refinement, self.config.min_distance_to_border_px
        )
        self.faults = FaultInjector(self.config.faults, rng)
        cfg = self.config
        self.pose_resolver = PoseAmbiguityResolver(cfg.pose_ratio_min, cfg.pose_tolerance_deg, cfg.pose_min_turn_deg)
        self.reset()

    @property
    def camera(self) -> PinholeCamera:
        return self.renderer.camera

    def reset(self, camera: PinholeCamera | None = None, rng: np.random.Generator | None = None) -> None:
        """Forget the track and the fault state (call at every env reset, with the new true camera)."""
        if camera is not None:
            self.renderer.set_camera(camera)
        self.faults.reset(rng)
        self.pose_resolver.reset()
        self._last: aruco.Detection | None = None
        self._anchor: aruco.Detection | None = None  # the last detection, kept while the marker is lost
        self._full_misses = 0
        self._prev_centre: np.ndarray | None = None
        self._lost_ticks = 0

    def _own_prediction(self) -> np.ndarray | None:
        if self._last is None:
            return None
        if self._prev_centre is None:
            return self._last.centre_px
        return 2.0 * self._last.centre_px - self._prev_centre

    def _roi_side(self) -> int:
        cfg = self.config
        extent = 0.0
        ref = self._last if self._last is not None else self._anchor
        if ref is not None:
            c = ref.corners_px
            extent = float(np.max(np.ptp(c, axis=0))) * PLATE_SIDE_M / MARKER_SIDE_M
        side = cfg.roi_scale * extent + 2.0 * cfg.roi_margin_px
        return int(np.clip(np.ceil(side), cfg.roi_min_px, cfg.roi_max_px))

    def measure(self, predicted_px: np.ndarray | None = None):
        cfg = self.config
        cam = self.camera
        if self.plate is not None:
            self.plate.sync()
        centre = self._own_prediction() if predicted_px is None else np.asarray(predicted_px, dtype=float)
        if centre is not None and not np.all(np.isfinite(centre)):
            centre = None
        if centre is None and self._anchor is not None:  # lost: look where it was last seen
            centre = self._anchor.centre_px
        det, rois, render_s, detect_s = self._detect(centre)
        self._track(det)
        rejected = None
        if det is not None and det.side_ratio < cfg.min_side_ratio:
            rejected = "side_ratio"  # seen nearly edge-on: its corners (and centre) are off by pixels
        x_meas, pose = None, {}
        if det is not None and rejected is None:
            x_meas = det.centre_px
            if cfg.correct_face_offset and self.plate is not None and self.plate.face_offset_m != 0.0:
                shift, pose = self._face_offset_shift(det)
                if shift is None:
                    rejected, x_meas = "pose_" + pose["pose_source"], None
                else:
                    x_meas = x_meas + shift
        if rejected is not None:
            det = None
        out = self.faults.apply(x_meas, None if det is None else det.corners_px, cam.K)
        info = {
            "detected": det is not None,
            "raw_x_px": None if x_meas is None else np.array(x_meas),  # this frame's point, before the faults
            "printed_centre_px": None if det is None else det.centre_px.copy(),
            "raw_corners_px": None if det is None else det.corners_px.copy(),
            "marker_side_px": None if det is None else det.side_px,
            "rois": [(0, 0, cam.width_px, cam.height_px) if r is None else (r.x0, r.y0, r.w, r.h) for r in rois],
            "full_frame": any(r is None for r in rois),
            "render_ms": 1e3 * render_s,
            "detect_ms": 1e3 * detect_s,
            "dropped": bool(out.dropped) if out is not None else False,
            "capture_tick": None if out is None else out.capture_tick,
            "latency_frames": cfg.faults.latency_frames,
            "rejected": rejected,  # why a detected marker was not measured: side_ratio, pose_ambiguous, ...
            "pose_source": pose.get("pose_source"),
            "pose_ambiguity_ratio": pose.get("pose_ambiguity_ratio"),
            "marker_facing_cos": None if self.plate is None else self.plate.facing_cos(cam.position_m),
            "marker_centre_m": None if self.plate is None else self.plate.centre_m,  # printed centre, world
        }
        if out is None:
            return None, None, info
        return out.x_px, out.corners_px, info

    def _detect(self, centre: np.ndarray | None) -> tuple[aruco.Detection | None, list[Roi | None], float, float]:
        """Detect the marker in a window around ``centre``, else (re-acquiring, at backed-off intervals while
        lost) in the full frame: the detection, the windows rendered (None = full frame), render and detect
        time [s]."""
        cfg, cam = self.config, self.camera
        render_s = detect_s = 0.0
        rois: list[Roi | None] = []
        det = None
        if centre is not None:
            roi = Roi.around(centre, self._roi_side(), cam.width_px, cam.height_px)
            t0 = time.perf_counter()
            img = self.renderer.render(roi)
            t1 = time.perf_counter()
            det = self.detector.detect(img, roi.origin, near_px=centre)
            render_s += t1 - t0
            detect_s += time.perf_counter() - t1
            rois.append(roi)
        if det is None and (centre is None or cfg.full_frame_reacquire):
            wait = cfg.reacquire_period_frames * min(2**self._full_misses, cfg.reacquire_backoff_max)
            if self._lost_ticks % wait == 0:
                t0 = time.perf_counter()
                img = self.renderer.render(None)
                t1 = time.perf_counter()
                det = self.detector.detect(img, (0, 0), near_px=centre)
                render_s += t1 - t0
                detect_s += time.perf_counter() - t1
                rois.append(None)
                if det is None and self._lost_ticks > 0:
                    self._full_misses += 1
                    self._lost_ticks = 0  # the next full frame comes after the doubled wait
        return det, rois, render_s, detect_s

    def _track(self, det: aruco.Detection | None) -> None:
        """Every detection of the marker keeps the ROI on it, also one rejected as a measurement afterwards."""
        if det is None:
            self._lost_ticks += 1
            self._last, self._prev_centre = None, None
        else:
            self._lost_ticks = 0
            self._full_misses = 0
            self._prev_centre = None if self._last is None else self._last.centre_px
            self._last = self._anchor = det

    def _face_offset_shift(self, det: aruco.Detection) -> tuple[np.ndarray | None, dict]:
        """Image shift from the printed centre to the point ``face_offset_m`` behind it, or ``None``
        (with the reason) when the plate's pose cannot be told from its mirror image."""
        cfg, K, offset = self.config, self.camera.K, self.plate.face_offset_m
        cands = square_pose_candidates(det.corners_px, K, MARKER_SIDE_M)
        R_wm = self.plate.rotation if cfg.pose_from_kinematics else None
        choice = self.pose_resolver.choose(cands, R_wm)
        info = {"pose_source": choice.source, "pose_ambiguity_ratio": ambiguity_ratio(cands) if cands else None}
        if choice.index is not None:
            return offset_shift_px(cands[choice.index], K, offset), info
        if choice.source == "ambiguous":
            shifts = [offset_shift_px(c, K, offset) for c in cands]
            if float(np.linalg.norm(shifts[0] - shifts[1])) <= cfg.max_ambiguous_shift_px:
                return 0.5 * (shifts[0] + shifts[1]), info  # either pose: the point is known to this much
        return None, info


def camera_view_image(client, camera: PinholeCamera, x_px, x_d_px, corners_px=None, height_px: int = 360) -> np.ndarray:
    """The true camera's view at reduced resolution with the detected corners (green), the feature (blue)
    and the target (red) drawn on it, as an RGB uint8 image ``height_px`` high."""
    import cv2

    s = height_px / camera.height_px
    K = camera.K.copy()
    K[:2] *= s
    small = PinholeCamera(K, camera.R, camera.t, int(round(camera.width_px * s)), height_px)
    img = np.ascontiguousarray(CameraRenderer(client, small).render(None)[:, :, :3])

    def pt(p):
        return int(round(float(p[0]) * s)), int(round(float(p[1]) * s))

    if corners_px is not None:
        cv2.polylines(img, [np.round(np.asarray(corners_px) * s).astype(np.int32)], True, (40, 200, 40), 1)
    cv2.drawMarker(img, pt(x_d_px), (220, 30, 30), cv2.MARKER_CROSS, 16, 2)
    cv2.circle(img, pt(x_px), 4, (30, 60, 220), -1)
    return img
