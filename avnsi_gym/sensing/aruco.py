"""ArUco marker texture generation and detection (pure OpenCV/numpy, no PyBullet).

Pixel convention (OpenCV): pixel ``(col i, row j)`` has its centre at ``(u, v) = (i, j)``, the same
convention as :meth:`avnsi_gym.sensing.camera.PinholeCamera.project` and as :mod:`avnsi_gym.sensing.render`.
The marker centre is the intersection of the diagonals of the four refined outer corners: under a
perspective projection that is exactly the image of the marker's physical centre (a projective map
preserves incidence), whereas the mean of the corners is biased by the perspective (about 0.2 px here).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

#: the 4x4 dictionary used by the shipped marker (``envs/assets/marker``)
DICTIONARY = cv2.aruco.DICT_4X4_50
#: the marker id printed on the shipped plate
MARKER_ID = 0
#: cells of the marker itself (4x4 bits + a one-cell black border on each side)
MARKER_CELLS = 6
#: white quiet zone around the black border on the plate, in cells per side
MARGIN_CELLS = 1

_REFINE = {
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
}


def dictionary() -> cv2.aruco.Dictionary:
    return cv2.aruco.getPredefinedDictionary(DICTIONARY)


def marker_texture(marker_id: int = MARKER_ID, cell_px: int = 32, margin_cells: int = MARGIN_CELLS) -> np.ndarray:
    """Grey uint8 image of the marker with a white quiet zone: ``(MARKER_CELLS + 2 margin) * cell_px`` square.

    Row 0 is the top of the printed marker (image convention), column 0 its left side.
    """
    if cell_px < 1 or margin_cells < 0:
        raise ValueError("cell_px must be >= 1 and margin_cells >= 0")
    core = cv2.aruco.generateImageMarker(dictionary(), int(marker_id), MARKER_CELLS * cell_px, borderBits=1)
    pad = margin_cells * cell_px
    return cv2.copyMakeBorder(core, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)


def diagonal_intersection(corners: np.ndarray) -> np.ndarray:
    """Intersection of the diagonals c0-c2 and c1-c3 of a quadrilateral (4, 2) [px]."""
    c = np.asarray(corners, dtype=float).reshape(4, 2)
    d1 = c[2] - c[0]
    d2 = c[3] - c[1]
    A = np.array([[d1[0], -d2[0]], [d1[1], -d2[1]]])
    b = c[1] - c[0]
    det = np.linalg.det(A)
    if abs(det) < 1e-12:
        return c.mean(axis=0)
    s = np.linalg.solve(A, b)[0]
    return c[0] + s * d1


def roi_to_full(points_px: np.ndarray, roi_origin_px: tuple[int, int]) -> np.ndarray:
    """Map pixel coordinates measured in an ROI image back to the full sensor: add the ROI's top-left pixel."""
    return np.asarray(points_px, dtype=float) + np.asarray(roi_origin_px, dtype=float)


@dataclass
class Detection:
    """One detected marker, in full-sensor pixels."""

    marker_id: int
    #: (4, 2), OpenCV order: the printed marker's top-left, top-right, bottom-right, bottom-left
    corners_px: np.ndarray
    centre_px: np.ndarray  #: (2,), intersection of the diagonals

    @property
    def side_px(self) -> float:
        """Mean side length of the detected quadrilateral [px]."""
        c = self.corners_px
        return float(np.mean(np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)))

    @property
    def side_ratio(self) -> float:
        """Shortest over longest side of the quadrilateral: ~1 facing the camera, -> 0 at grazing angles."""
        c = self.corners_px
        sides = np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)
        return float(sides.min() / max(sides.max(), 1e-9))


class MarkerDetector:
    """``cv2.aruco.ArucoDetector`` on the 4x4 dictionary with sub-pixel corner refinement.

    ``refine``: ``"contour"`` (default; the most accurate on rendered images: about 0.05 px median), ``"subpix"``,
    ``"apriltag"`` or ``"none"``. ``min_distance_to_border_px`` is the detector's ``minDistanceToBorder``.
    """

    def __init__(self, marker_id: int = MARKER_ID, refine: str = "contour", min_distance_to_border_px: int = 3):
        if refine not in _REFINE:
            raise ValueError(f"unknown corner refinement {refine!r}; available: {sorted(_REFINE)}")
        self.marker_id = int(marker_id)
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = _REFINE[refine]
        params.minDistanceToBorder = int(min_distance_to_border_px)
        self.params = params
        self._detector = cv2.aruco.ArucoDetector(dictionary(), params)

    def detect_all(self, image: np.ndarray, roi_origin_px: tuple[int, int] = (0, 0)) -> list[Detection]:
        """Every marker of the dictionary in ``image`` (grey or RGB uint8), in full-sensor pixels."""
        grey = image if image.ndim == 2 else cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(grey)
        out = []
        if ids is None:
            return out
        for cs, mid in zip(corners, ids.ravel(), strict=True):
            full = roi_to_full(np.asarray(cs, dtype=float).reshape(4, 2), roi_origin_px)
            out.append(Detection(int(mid), full, diagonal_intersection(full)))
        return out

    def detect(
        self, image: np.ndarray, roi_origin_px: tuple[int, int] = (0, 0), near_px: np.ndarray | None = None
    ) -> Detection | None:
        """The marker with this detector's id (the one nearest ``near_px`` if several), or ``None``."""
        found = [d for d in self.detect_all(image, roi_origin_px) if d.marker_id == self.marker_id]
        if not found:
            return None
        if near_px is None or len(found) == 1:
            return found[0]
        near = np.asarray(near_px, dtype=float)
        return min(found, key=lambda d: float(np.linalg.norm(d.centre_px - near)))
