"""The analytic feature sensor and the true camera's per-tick view, against ``PinholeCamera``."""

import numpy as np
import pytest

from avnsi_gym.sensing.camera import PinholeCamera, look_at_rotation
from avnsi_gym.sensing.feature import AnalyticFeatureSensor, CameraView

K = np.array([[1200.0, 0.0, 700.0], [0.0, 1200.0, 560.0], [0.0, 0.0, 1.0]])


@pytest.fixture
def camera():
    pos = np.array([0.0, -1.0, 0.5])
    R = look_at_rotation(pos, np.zeros(3) + [0.0, 0.0, 0.5], np.array([1.0, 0.0, 0.0]), 0.0)
    return PinholeCamera(K, R, -R @ pos)


def test_view_projects_like_the_pinhole_camera(camera):
    view = CameraView.of(camera)
    r = np.array([0.1, 0.2, 0.45])
    truth = view.project(r, np.array([0.0, -1.0, 0.0]))
    np.testing.assert_allclose(truth.x_px, camera.project(r), atol=1e-9)
    assert truth.depth_m == pytest.approx(camera.depth(r))
    to_cam = camera.position_m - r
    assert truth.facing_cos == pytest.approx(-to_cam[1] / np.linalg.norm(to_cam))
    assert (view.cu, view.cv) == tuple(camera.center_px)


def test_analytic_sensor_measures_points_in_view_only(camera):
    sensor = AnalyticFeatureSensor()
    sensor.reset(camera, np.random.default_rng(0))
    view = CameraView.of(camera)
    normal = np.array([0.0, -1.0, 0.0])
    seen = sensor.measure(view.project(np.array([0.05, 0.0, 0.5]), normal))
    assert seen.visible and camera.in_image(seen.x_px) and not seen.info
    behind = sensor.measure(view.project(np.array([0.0, -2.0, 0.5]), normal))  # behind the camera
    assert not behind.visible
    outside = sensor.measure(view.project(np.array([3.0, 0.0, 0.5]), normal))  # far off to the side
    assert not outside.visible and not camera.in_image(outside.x_px)


def test_a_point_on_the_principal_plane_projects_to_the_image_centre():
    camera = PinholeCamera(K, np.eye(3), np.zeros(3))  # at the origin, looking along +z
    truth = CameraView.of(camera).project(np.array([0.3, 0.1, 0.0]), np.array([0.0, 0.0, -1.0]))
    assert truth.depth_m == 0.0
    np.testing.assert_array_equal(truth.x_px, camera.center_px)
    sensor = AnalyticFeatureSensor()
    sensor.reset(camera, np.random.default_rng(0))
    assert not sensor.measure(truth).visible
