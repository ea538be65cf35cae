"""The marker's pose from its four corners, and the resolution of the planar pose ambiguity.

A square seen at a grazing angle and from ~40 px has two poses that reproject its four corners almost
equally well (IPPE's two solutions): the true one and one whose normal is mirrored about the line of
sight. Their reprojection errors differ by ~0.1-0.2 px at 1.8 m with a 6 cm marker, less than the
corner errors of the detector, so the image alone often cannot tell them apart. What tells them apart is
the marker's orientation in the world, which the robot's joint encoders and kinematics give (the same
forward kinematics that gives the feature point r): the camera does not move during an episode, so the
camera-from-world rotation implied by the right pose, ``Q = R_cm R_wm^T``, is the same in every frame.
The mirrored pose is, to first order, ``D R_cm D`` with ``D = diag(1, 1, -1)``; it implies
``D Q D_w`` with ``D_w`` the reflection through the marker plane in the world, which turns by twice
the angle the marker normal turned, and lies ~2x the view angle (> 90 deg at grazing views) from Q.

:class:`PoseAmbiguityResolver` keeps that rotation per episode. It is seeded by two frames whose marker
normals differ enough that only one pairing of their poses implies the same camera rotation; until then
a frame is decided by the image only if its second pose reprojects clearly worse (a perspective cue of
~0.2-0.5 px at these sizes, which corner errors of that size can also reverse, hence no seeding by it);
an undecided frame is for the caller to drop or to use where both poses agree. Pure numpy/OpenCV.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import cv2
import numpy as np

#: reprojection errors below this are treated as this [px] (the ratio of two near-zero errors is noise)
_ERR_FLOOR_PX = 0.01
#: the held camera rotation is the mean of this many consistent frames (then it is kept)
_MEAN_FRAMES = 50


@dataclass(frozen=True)
class PoseCandidate:
    """One pose of the square marker in the camera frame (marker frame: x right, y up, normal +z)."""

    R: np.ndarray  #: (3, 3) camera-from-marker rotation
    t: np.ndarray  #: (3,) marker centre in the camera frame [m]
    reprojection_px: float  #: RMS distance of the reprojected corners to the detected ones [px]

    @property
    def normal(self) -> np.ndarray:
        """The marker normal in the camera frame."""
        return self.R[:, 2].copy()


def square_pose_candidates(corners_px: np.ndarray, K: np.ndarray, marker_side_m: float) -> list[PoseCandidate]:
    """Both IPPE poses of a square of side ``marker_side_m`` from its corners (ArUco order), best first.

    The corners are normalised with ``K`` first (so a skewed ``K`` is handled); the reprojection error is
    measured in pixels with ``K``.
    """
    K = np.asarray(K, dtype=float)
    c = np.asarray(corners_px, dtype=float).reshape(4, 2)
    norm = np.linalg.solve(K, np.column_stack((c, np.ones(4))).T).T[:, :2]
    h = marker_side_m / 2.0
    obj = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    try:
        n, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, norm, np.eye(3), None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    except cv2.error:
        return []
    out = []
    for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True):
        R, _ = cv2.Rodrigues(rv)
        t = np.asarray(tv, dtype=float).reshape(3)
        uvw = (obj @ R.T + t) @ K.T
        if np.any(uvw[:, 2] <= 0.0):
            continue
        px = uvw[:, :2] / uvw[:, 2:3]
        out.append(PoseCandidate(R, t, float(np.sqrt(np.mean(np.sum((px - c) ** 2, axis=1))))))
    return sorted(out, key=lambda p: p.reprojection_px)


def offset_shift_px(pose: PoseCandidate, K: np.ndarray, offset_m: float) -> np.ndarray:
    """Image shift [px] from the marker centre to the point ``offset_m`` behind the face (along -normal)."""
    K = np.asarray(K, dtype=float)
    pts = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -offset_m]]) @ pose.R.T + pose.t
    uvw = pts @ K.T
    px = uvw[:, :2] / uvw[:, 2:3]
    return px[1] - px[0]


def ambiguity_ratio(candidates: list[PoseCandidate]) -> float:
    """Reprojection error of the second pose over the first's (inf with a single pose)."""
    if len(candidates) < 2:
        return float("inf")
    return max(candidates[1].reprojection_px, _ERR_FLOOR_PX) / max(candidates[0].reprojection_px, _ERR_FLOOR_PX)


def rotation_angle_deg(A: np.ndarray, B: np.ndarray) -> float:
    """Angle of the rotation ``A^T B`` [deg]."""
    c = (float(np.sum(A * B)) - 1.0) / 2.0  # trace(A^T B) = sum of the elementwise product
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two unit vectors [deg]."""
    return math.degrees(math.acos(min(1.0, max(-1.0, float(a @ b)))))


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


@dataclass(frozen=True)
class PoseChoice:
    """Which candidate is the marker's pose (``index``, ``None``: undecided) and how that was decided."""

    index: int | None
    #: "single" (one pose), "image" (reprojection ratio), "kinematic" (the implied camera rotation),
    #: "ambiguous" (undecided) or "inconsistent" (no pose implies the camera rotation held)
    source: str


class PoseAmbiguityResolver:
    """Chooses between the two poses with the camera rotation they imply (see the module docstring).

    ``ratio_min``: while no camera rotation is held, a frame whose second pose reprojects at least this many
    times worse than the first is decided by the image (and otherwise left undecided). ``tolerance_deg``: a
    pose is consistent with the held rotation within this angle (the mirrored pose is ~2x the view angle
    away, the right one within the pose noise, ~0.2 deg typical, 2 deg seen). ``min_turn_deg``: two frames
    seed the rotation if their marker normals differ by at least this and exactly one pairing of their poses
    implies rotations within this of each other (the mirrored pairing: ~2x the turn apart).
    ``max_misses``: after this many consecutive frames in which no pose is consistent with the held
    rotation, it is dropped and re-seeded.
    """

    def __init__(
        self,
        ratio_min: float = 5.0,
        tolerance_deg: float = 10.0,
        min_turn_deg: float = 2.0,
        max_misses: int = 3,
        history: int = 16,
    ):
        self.ratio_min = float(ratio_min)
        self.tolerance_deg = float(tolerance_deg)
        self.min_turn_deg = float(min_turn_deg)
        self.max_misses = int(max_misses)
        self._history_len = int(history)
        self.reset()

    def reset(self) -> None:
        """Forget the camera rotation (call when the camera may have changed, e.g. at every env reset)."""
        self._Q_sum: np.ndarray | None = None
        self._n_held = 0
        self.camera_rotation: np.ndarray | None = None  #: the held camera-from-world rotation estimate
        self._misses = 0
        self._history: deque[tuple[np.ndarray, list[np.ndarray]]] = deque(maxlen=self._history_len)

    def _hold(self, Q: np.ndarray) -> None:
        self._misses = 0
        if self._n_held >= _MEAN_FRAMES:
            return
        self._Q_sum = Q.copy() if self._Q_sum is None else self._Q_sum + Q
        self._n_held += 1
        self.camera_rotation = _nearest_rotation(self._Q_sum)  # chordal mean of the consistent frames

    def choose(self, candidates: list[PoseCandidate], R_world_marker: np.ndarray | None) -> PoseChoice:
        """Decide this frame's pose; ``R_world_marker``: the marker frame's world rotation (``None``: unknown)."""
        if not candidates:
            return PoseChoice(None, "inconsistent")
        if len(candidates) == 1:
            return PoseChoice(0, "single")
        by_image = ambiguity_ratio(candidates) >= self.ratio_min
        if R_world_marker is None:
            return PoseChoice(0, "image") if by_image else PoseChoice(None, "ambiguous")
        Rw = np.asarray(R_world_marker, dtype=float)
        Qs = [p.R @ Rw.T for p in candidates]
        if self.camera_rotation is not None:
            d = [rotation_angle_deg(Q, self.camera_rotation) for Q in Qs]
            k = int(np.argmin(d))
            if d[k] <= self.tolerance_deg:
                self._hold(Qs[k])
                return PoseChoice(k, "kinematic")
            self._misses += 1
            if self._misses < self.max_misses:
                return PoseChoice(None, "inconsistent")
            self.reset()  # the held rotation explains nothing any more: re-seed it
        n_w = Rw[:, 2]
        for n_j, Qs_j in self._history:
            turn = self.min_turn_deg
            if _angle_deg(n_j, n_w) < turn:
                continue
            pairs = [
                (a, b) for a in range(len(Qs)) for b in range(len(Qs_j)) if rotation_angle_deg(Qs[a], Qs_j[b]) <= turn
            ]
            if len(pairs) == 1:
                a, b = pairs[0]
                self._history.clear()
                self._hold(Qs_j[b])
                self._hold(Qs[a])
                return PoseChoice(a, "kinematic")
        if not self._history or _angle_deg(self._history[-1][0], n_w) >= 1.0:  # static frames add nothing
            self._history.append((n_w.copy(), Qs))
        if by_image:  # decides this frame only: ~0.4 px corner errors can reverse the perspective cue
            return PoseChoice(0, "image")
        return PoseChoice(None, "ambiguous")
