"""ArUco texture, detection and the rendered feature sensor on the robot."""

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest

from avnsi_gym.sensing import aruco
from avnsi_gym.sensing.camera import PinholeCamera, look_at_rotation
from avnsi_gym.sensing.render import (
    MARKER_SIDE_M,
    MarkerPlate,
    RenderedFeatureSensor,
    SensorConfig,
    marker_asset_paths,
)
from avnsi_gym.sim.world import BulletWorld

ROOT = Path(__file__).resolve().parents[1]
Q_FACING = np.array([0.3, -1.3, 1.4, -0.1, -np.pi / 2, 0.0])  # flange normal horizontal, free in front


def _tool():
    spec = importlib.util.spec_from_file_location("write_marker_assets", ROOT / "tools" / "write_marker_assets.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_shipped_assets_equal_the_generator_output():
    mod = _tool()
    obj, png = marker_asset_paths()
    assert obj.read_text() == mod.build_obj()
    assert np.array_equal(cv2.imread(str(png), cv2.IMREAD_GRAYSCALE), mod.build_png())
    assert mod.plate_side_m() == pytest.approx(0.08)
    assert " vt " not in obj.read_text() and obj.read_text().count("\nvt ") == 5  # explicit UVs


def test_diagonal_intersection_and_roi_mapping():
    quad = np.array([[0.0, 0.0], [4.0, 0.0], [3.0, 2.0], [1.0, 2.0]])  # a trapezoid: mean != intersection
    x = aruco.diagonal_intersection(quad)
    # the diagonals (0,0)-(3,2) and (4,0)-(1,2) meet at (2, 4/3)
    np.testing.assert_allclose(x, [2.0, 4.0 / 3.0], atol=1e-12)
    assert np.linalg.norm(x - quad.mean(axis=0)) > 0.1
    np.testing.assert_allclose(aruco.roi_to_full(quad, (100, 7)), quad + [100, 7])


def test_detects_warped_texture_centre_sub_pixel():
    tex = aruco.marker_texture(cell_px=16)
    s = tex.shape[0]
    m = aruco.MARGIN_CELLS * 16
    src = np.float32([[0, 0], [s, 0], [s, s], [0, s]])
    dst = np.float32([[40.3, 52.1], [131.7, 61.9], [120.2, 150.4], [35.6, 137.8]])
    H = cv2.getPerspectiveTransform(src, dst)
    img = cv2.warpPerspective(tex, H, (180, 200), flags=cv2.INTER_AREA, borderValue=255)
    det = aruco.MarkerDetector().detect(img, roi_origin_px=(500, 300))
    assert det is not None and det.marker_id == aruco.MARKER_ID
    # warpPerspective maps pixel centres (integers) to pixel centres: texture pixel c covers [c - 0.5, c + 0.5]
    lo, hi = m - 0.5, s - m - 0.5
    corners = cv2.perspectiveTransform(np.float32([[[lo, lo], [hi, lo], [hi, hi], [lo, hi]]]), H)[0]
    true_centre = cv2.perspectiveTransform(np.float32([[[s / 2 - 0.5, s / 2 - 0.5]]]), H)[0, 0]
    offset = np.array([500.0, 300.0])
    # contour refinement pulls each corner ~0.5 px inward, symmetrically: the centre stays unbiased
    assert np.max(np.linalg.norm(det.corners_px - (corners + offset), axis=1)) < 1.0
    assert np.linalg.norm(det.centre_px - (true_centre + offset)) < 0.25


@pytest.fixture(scope="module")
def robot_scene():
    world = BulletWorld()
    world.set_q(Q_FACING)
    plate = MarkerPlate.attach(world.client, world.robot_id, world.marker_link)
    r = world.marker_position_m()
    up = np.array([0.0, 0.0, 1.0])
    a = np.deg2rad(35.0)
    position = r + 1.8 * (np.cos(a) * plate.normal + np.sin(a) * up)
    R = look_at_rotation(position, r, np.array([0.3, 1.0, 0.1]), 0.4)
    K = np.array([[1780.0, 0.0, 733.0], [0.0, 1765.0, 531.0], [0.0, 0.0, 1.0]])
    cam = PinholeCamera(K, R, -R @ position)
    yield world, plate, cam
    world.close()


def test_detection_on_the_robot_matches_the_analytic_projection(robot_scene):
    world, plate, cam = robot_scene
    sensor = RenderedFeatureSensor(world.client, cam, SensorConfig(), np.random.default_rng(0), plate=plate)
    r = world.marker_position_m()
    x, corners, info = sensor.measure()  # no prediction yet: full frame
    assert info["full_frame"] and x is not None
    assert 0.7 < info["marker_facing_cos"] < 0.9
    assert np.linalg.norm(x - cam.project(r)) < 0.5  # the required accuracy is 1 px
    # the printed centre is 2 mm in front of r: about 1 px away in this view; the reported point is r
    assert np.linalg.norm(info["printed_centre_px"] - cam.project(plate.centre_m)) < 0.5
    assert np.linalg.norm(info["printed_centre_px"] - cam.project(r)) > 0.5
    # corners in the printed marker's order: not mirrored, not rotated
    h = MARKER_SIDE_M / 2
    st = world.client.getLinkState(world.robot_id, world.marker_link, computeForwardKinematics=True)
    R_plate = np.asarray(world.client.getMatrixFromQuaternion(st[5])).reshape(3, 3)
    local = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]])
    true_corners = cam.project(plate.centre_m + local @ R_plate.T)
    assert np.max(np.linalg.norm(corners - true_corners, axis=1)) < 1.0
    x2, _, info2 = sensor.measure()  # tracked: ROI only
    assert not info2["full_frame"] and info2["rois"][0][2] < 400
    assert np.linalg.norm(x2 - cam.project(r)) < 0.5


def test_fully_occluded_marker_gives_no_detection(robot_scene):
    world, plate, cam = robot_scene
    r = world.marker_position_m()
    mid = r + 0.3 * (cam.position_m - r) / np.linalg.norm(cam.position_m - r)
    box = world.add_box_obstacle(mid, [0.12, 0.12, 0.12], rgba=(0.1, 0.1, 0.1, 1.0))
    try:
        sensor = RenderedFeatureSensor(world.client, cam, SensorConfig(), np.random.default_rng(0), plate=plate)
        x, corners, info = sensor.measure(predicted_px=cam.project(r))
        assert x is None and corners is None
        assert not info["detected"] and info["full_frame"]  # the ROI found nothing, the full frame neither
    finally:
        world.client.removeBody(box)
        world.obstacle_ids.remove(box)
    x, _, info = RenderedFeatureSensor(world.client, cam, plate=plate).measure(predicted_px=cam.project(r))
    assert x is not None and not info["full_frame"]  # the same view without the box detects


def test_sensor_applies_latency_and_dropout_from_its_config(robot_scene):
    from avnsi_gym.config import load_config

    world, plate, cam = robot_scene
    cfg = load_config(SensorConfig, "sensor", {"faults": {"latency_frames": 2, "pixel_noise_std_px": 0.0}})
    sensor = RenderedFeatureSensor(world.client, cam, cfg, np.random.default_rng(1), plate=plate)
    r_px = cam.project(world.marker_position_m())
    outs = [sensor.measure(predicted_px=r_px) for _ in range(4)]
    assert outs[0][0] is None and outs[1][0] is None and outs[0][2]["detected"]
    assert outs[2][2]["capture_tick"] == 0 and np.linalg.norm(outs[2][0] - r_px) < 0.5
    dropping = SensorConfig(faults=load_config(type(cfg.faults), "faults", {"dropout_prob": 1.0}))
    x, _, info = RenderedFeatureSensor(world.client, cam, dropping, np.random.default_rng(1), plate=plate).measure(
        predicted_px=r_px
    )
    assert x is None and info["detected"] and info["dropped"]
