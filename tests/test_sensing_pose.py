"""The marker pose behind the face-offset correction: the grazing-view two-fold ambiguity (which gave
> 1.5 px errors under the paper's null-space input) and its resolution with the flange's known orientation."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from avnsi_gym.config import ConfigError, load_config
from avnsi_gym.sensing.pose import (
    PoseAmbiguityResolver,
    ambiguity_ratio,
    offset_shift_px,
    rotation_angle_deg,
    square_pose_candidates,
)
from avnsi_gym.sensing.render import MARKER_SIDE_M, PLATE_THICKNESS_M, SensorConfig

K = np.array([[1771.3, 0.0, 737.4], [0.0, 1787.6, 552.6], [0.0, 0.0, 1.0]])  # the seed-0 Task 1 camera
T = np.array([-0.02, -0.01, 1.78])  # marker centre in the camera frame [m]
H = MARKER_SIDE_M / 2.0
OBJ = np.array([[-H, H, 0.0], [H, H, 0.0], [H, -H, 0.0], [-H, -H, 0.0]])
# the camera-from-world rotation, unknown to the sensor
Q_TRUE = Rotation.from_rotvec([0.3, -1.1, 0.4]).as_matrix()


def _project(P):
    uvw = np.asarray(P) @ K.T
    return uvw[..., :2] / uvw[..., 2:3]


def _view(tilt_deg: float, axis_deg: float = 45.0, cue: float = 1.0):
    """Corners of the marker tilted by ``tilt_deg`` from facing the camera, about an in-plane axis at
    ``axis_deg`` (45: along a diagonal, the image is a rhombus). ``cue`` scales the perspective part of the
    image (1: exact, 0: the affine image, where both poses fit equally, < 0: the cue reversed, as corner
    errors of ~0.3 px do). Returns corners, the camera-from-marker rotation and the true face-offset shift."""
    axis = np.array([np.cos(np.radians(axis_deg)), np.sin(np.radians(axis_deg)), 0.0])
    facing = Rotation.from_matrix(np.diag([1.0, -1.0, -1.0]))  # marker normal towards the camera
    R = (facing * Rotation.from_rotvec(np.radians(tilt_deg) * axis)).as_matrix()
    exact = _project(OBJ @ R.T + T)
    fx, s, _ = K[0]
    fy, z = K[1, 1], T[2]
    J = np.array([[fx / z, s / z, -(fx * T[0] + s * T[1]) / z**2], [0.0, fy / z, -fy * T[1] / z**2]])
    affine = _project(T) + (OBJ @ R.T) @ J.T
    corners = affine + cue * (exact - affine)
    p = _project(np.array([T, T - PLATE_THICKNESS_M * R[:, 2]]))
    return corners, R, p[1] - p[0]


def test_grazing_view_with_a_reversed_perspective_cue_picks_the_mirrored_pose():
    """The cause: at a facing cosine ~0.3 and 40 px, corner errors of 0.3 px make IPPE's best pose the
    mirror image, whose face-offset correction is off by twice the lateral shift (~3.8 px, as measured)."""
    corners, R, true_shift = _view(73.0, cue=-0.3)
    exact, _, _ = _view(73.0)
    assert np.max(np.abs(corners - exact)) < 0.3
    cands = square_pose_candidates(corners, K, MARKER_SIDE_M)
    assert len(cands) == 2 and 1.0 < ambiguity_ratio(cands) < SensorConfig().pose_ratio_min
    assert rotation_angle_deg(cands[0].R, R) > 90.0  # the best-reprojecting pose is the mirrored one
    wrong = offset_shift_px(cands[0], K, PLATE_THICKNESS_M)  # the image-only correction: the best-reprojecting pose
    assert np.linalg.norm(wrong - true_shift) > 3.0
    assert np.linalg.norm(offset_shift_px(cands[1], K, PLATE_THICKNESS_M) - true_shift) < 0.1
    # exact corners: the cue is there and the image decides right
    good = square_pose_candidates(exact, K, MARKER_SIDE_M)
    assert ambiguity_ratio(good) > 10.0 and rotation_angle_deg(good[0].R, R) < 0.5


def test_resolver_takes_the_pose_that_implies_the_fixed_camera_rotation():
    resolver = PoseAmbiguityResolver()
    choices = []
    for tilt in (62.0, 73.0, 78.0, 73.0):  # the flange turns; every view has its perspective cue cancelled
        corners, R, true_shift = _view(tilt, cue=0.0 if tilt != 78.0 else -0.3)
        R_world_marker = Q_TRUE.T @ R  # what the robot's kinematics give
        cands = square_pose_candidates(corners, K, MARKER_SIDE_M)
        choice = resolver.choose(cands, R_world_marker)
        choices.append(choice.source)
        if choice.index is not None:
            assert np.linalg.norm(offset_shift_px(cands[choice.index], K, PLATE_THICKNESS_M) - true_shift) < 0.15
    # the first view alone is undecidable; the second (11 deg turned) leaves one consistent pairing
    assert choices == ["ambiguous", "kinematic", "kinematic", "kinematic"]
    assert rotation_angle_deg(resolver.camera_rotation, Q_TRUE) < 1.0
    # without the kinematics an undecidable view stays undecided (the sensor then drops it)
    corners, _, _ = _view(73.0, cue=-0.3)
    lone = PoseAmbiguityResolver().choose(square_pose_candidates(corners, K, MARKER_SIDE_M), None)
    assert lone.index is None and lone.source == "ambiguous"
    resolver.reset()
    assert resolver.camera_rotation is None


def test_resolver_drops_a_held_rotation_that_no_pose_explains():
    resolver = PoseAmbiguityResolver(max_misses=2)
    for tilt in (62.0, 73.0):
        corners, R, _ = _view(tilt, cue=0.0)
        resolver.choose(square_pose_candidates(corners, K, MARKER_SIDE_M), Q_TRUE.T @ R)
    assert resolver.camera_rotation is not None
    other = Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix() @ Q_TRUE  # the camera moved by 29 deg
    corners, R, _ = _view(70.0)
    cands = square_pose_candidates(corners, K, MARKER_SIDE_M)
    assert resolver.choose(cands, other.T @ R).source == "inconsistent"
    assert resolver.choose(cands, other.T @ R).source == "image"  # re-seeding: decided by the clear cue
    assert resolver.camera_rotation is None


def test_pose_config_defaults_and_ranges():
    cfg = load_config(SensorConfig, "sensor", "default")
    assert cfg.pose_from_kinematics and cfg == SensorConfig()  # the shipped preset states the defaults
    with pytest.raises(ConfigError, match="pose_min_turn_deg"):
        load_config(SensorConfig, "sensor", {"pose_min_turn_deg": 0.0})
