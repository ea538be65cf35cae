"""Rendering from a PinholeCamera: pixel convention, ROI frustum, and the visual-only marker plate."""

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from avnsi_gym.sensing.camera import PinholeCamera, look_at_rotation
from avnsi_gym.sensing.render import CameraRenderer, MarkerPlate, Roi

RADIUS_M = 0.012
NEAR_M, FAR_M = 0.05, 10.0


@pytest.fixture(scope="module")
def scene():
    c = BulletClient(connection_mode=pybullet.DIRECT)
    bodies = {}
    for name, rgba in (("red", [1, 0, 0, 1]), ("green", [0, 1, 0, 1]), ("blue", [0, 0, 1, 1])):
        vis = c.createVisualShape(c.GEOM_SPHERE, radius=RADIUS_M, rgbaColor=rgba)
        bodies[name] = c.createMultiBody(0.0, -1, vis, basePosition=[0, 0, 5.0 + len(bodies)])
    position = np.array([1.6, 0.7, 1.1])
    R = look_at_rotation(position, np.zeros(3), np.array([0.0, 0.0, 1.0]), -np.pi / 2 + 0.3)
    K = np.array([[1750.0, 4.0, 731.3], [0.0, 1720.0, 528.7], [0.0, 0.0, 1.0]])  # skewed, off-centre
    cam = PinholeCamera(K, R, -R @ position)
    yield c, bodies, cam, CameraRenderer(c, cam, NEAR_M, FAR_M)
    c.disconnect()


def _mask(img, colour):
    rgb = img.astype(int)
    others = [i for i in range(3) if i != colour]
    return (rgb[:, :, colour] > 100) & (rgb[:, :, others[0]] < 80) & (rgb[:, :, others[1]] < 80)


def _centroid(img, colour, origin=(0, 0)):
    ys, xs = np.nonzero(_mask(img, colour))
    assert xs.size > 20, "sphere not rendered"
    return np.array([xs.mean() + origin[0], ys.mean() + origin[1]])


def _place(c, bodies, name, p):
    c.resetBasePositionAndOrientation(bodies[name], list(p), [0, 0, 0, 1])


def test_sphere_renders_where_project_predicts_full_frame_and_roi(scene):
    c, bodies, cam, rr = scene
    rng = np.random.default_rng(3)
    points = [np.array([0.0, 0.0, 0.0])] + [rng.uniform(-0.35, 0.35, 3) for _ in range(5)]
    full_err, roi_err = [], []
    for i, p in enumerate(points):
        _place(c, bodies, "red", p)
        x = cam.project(p)
        roi = Roi.around(x, 64, cam.width_px, cam.height_px)
        roi_err.append(np.linalg.norm(_centroid(rr.render(roi), 0, roi.origin) - x))
        if i < 2:
            full_err.append(np.linalg.norm(_centroid(rr.render(None), 0) - x))
    # the required accuracy is 1 px; a half-pixel convention error (0.5 px) must fail, so the bound is tighter
    assert max(full_err) < 0.3, full_err
    assert max(roi_err) < 0.3, roi_err


def test_roi_pixels_equal_full_frame_crop(scene):
    c, bodies, cam, rr = scene
    _place(c, bodies, "red", [0.05, -0.02, 0.03])
    _place(c, bodies, "green", [0.08, 0.0, 0.0])
    full = rr.render(None)
    assert full.shape == (cam.height_px, cam.width_px, 3)
    x = cam.project(np.array([0.05, -0.02, 0.03]))
    for side, shift in ((96, (0, 0)), (160, (37, -21)), (131, (-50, 12))):
        roi = Roi.around(x + np.array(shift), side, cam.width_px, cam.height_px)
        crop = full[roi.y0 : roi.y0 + roi.h, roi.x0 : roi.x0 + roi.w]
        assert np.array_equal(rr.render(roi), crop), roi


def test_opengl_to_pinhole_convention(scene):
    """Depth positive in front, image y down, no mirror: right of the camera appears at larger u."""
    c, bodies, cam, rr = scene
    centre = np.zeros(3)
    right = centre + 0.1 * cam.R[0]  # camera +x (right)
    down = centre + 0.1 * cam.R[1]  # camera +y (down)
    _place(c, bodies, "red", centre)
    _place(c, bodies, "green", right)
    _place(c, bodies, "blue", down)
    xc = cam.project(centre)
    roi = Roi.around(xc + np.array([40.0, 40.0]), 200, cam.width_px, cam.height_px)
    view, proj, w, h = rr.roi_camera_matrices(roi)
    img = c.getCameraImage(w, h, view, proj, renderer=c.ER_TINY_RENDERER)
    rgb = np.reshape(np.asarray(img[2], np.uint8), (h, w, 4))[:, :, :3]
    r_px, g_px, b_px = (_centroid(rgb, k, roi.origin) for k in (0, 1, 2))
    assert g_px[0] > r_px[0] + 50 and abs(g_px[1] - r_px[1]) < 10  # right -> larger u, same row
    assert b_px[1] > r_px[1] + 50 and abs(b_px[0] - r_px[0]) < 10  # down -> larger v (image y down)
    # the depth buffer: metric depth of the red sphere's front surface = camera.depth(centre) - radius > 0
    zbuf = np.reshape(np.asarray(img[3], dtype=float), (h, w))
    zm = FAR_M * NEAR_M / (FAR_M - (FAR_M - NEAR_M) * zbuf)
    j, i = np.round(r_px - np.array(roi.origin)).astype(int)[::-1]
    assert zm[j, i] == pytest.approx(cam.depth(centre) - RADIUS_M, abs=2e-3)
    assert cam.depth(centre) > 0
    # a sphere behind the camera renders nowhere
    _place(c, bodies, "green", cam.position_m - 0.5 * cam.R[2])
    assert not _mask(rr.render(Roi.around(xc, 300, cam.width_px, cam.height_px)), 1).any()


def test_marker_plate_is_visual_only_and_follows_the_flange(make_world):
    world = make_world()
    c = world.client
    q = np.array([0.3, -1.3, 1.4, -0.1, -np.pi / 2, 0.0])
    world.set_q(q)
    box = world.add_box_obstacle([-0.37, -0.23, 0.2], [0.05, 0.05, 0.05])
    before = [(p.link, round(p.distance_m, 9)) for p in world.closest_points(0.5)]
    plate = MarkerPlate.attach(c, world.robot_id, world.marker_link)
    assert c.getCollisionShapeData(plate.body_id, -1) == ()
    assert c.getClosestPoints(plate.body_id, world.robot_id, 1.0) == ()
    assert c.getClosestPoints(plate.body_id, box, 1.0) == ()
    assert [(p.link, round(p.distance_m, 9)) for p in world.closest_points(0.5)] == before
    for q_new in (q, q + 0.2):
        world.set_q(q_new)
        plate.sync()
        st = c.getLinkState(world.robot_id, world.marker_link, computeForwardKinematics=True)
        n = np.asarray(c.getMatrixFromQuaternion(st[5])).reshape(3, 3)[:, 2]
        np.testing.assert_allclose(plate.mount_position_m, world.marker_position_m(), atol=1e-6)
        np.testing.assert_allclose(plate.normal, n, atol=1e-6)
        np.testing.assert_allclose(plate.centre_m, world.marker_position_m() + plate.face_offset_m * n, atol=1e-6)
