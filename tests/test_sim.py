"""The PyBullet world: URDF kinematics against the DH model, Jacobian, stepping, clearances."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from avnsi_gym.resources import ur5_urdf_path
from avnsi_gym.robot.ur5 import fk_dh, fk_dh_frames
from avnsi_gym.sim import BulletWorld

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def world():
    w = BulletWorld()
    yield w
    w.close()


def test_urdf_forward_kinematics_matches_dh(world, rng):
    for _ in range(100):
        q = rng.uniform(-2 * np.pi, 2 * np.pi, 6)
        world.set_q(q)
        assert np.max(np.abs(world.marker_position_m() - fk_dh(q))) <= 1e-6
        frames = fk_dh_frames(q)
        # link i's frame origin is DH frame i-1 (the joint i axis origin)
        np.testing.assert_allclose(world.link_positions_m(), [f[:3, 3] for f in frames[:6]], atol=1e-6)


def test_jacobian_matches_finite_differences(world, rng):
    """Richardson-extrapolated central differences (PyBullet's link positions carry ~1e-8 m of rounding)."""
    from avnsi_gym.robot.ur5 import position_jacobian_dh

    def central(q, j, h):
        dq = np.zeros(6)
        dq[j] = h
        world.set_q(q + dq)
        rp = world.marker_position_m()
        world.set_q(q - dq)
        rm = world.marker_position_m()
        return (rp - rm) / (2 * h)

    h = 1e-2  # Richardson removes the h^2 term; rounding / h stays ~ 3e-6
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        world.set_q(q)
        J = world.marker_jacobian()
        fd = np.stack([(4 * central(q, j, h / 2) - central(q, j, h)) / 3 for j in range(6)], axis=1)
        world.set_q(q)
        np.testing.assert_allclose(J, fd, atol=1e-5)
        np.testing.assert_allclose(J, position_jacobian_dh(q), atol=1e-9)
        assert np.allclose(J[:, 5], 0.0, atol=1e-12)  # joint 6 never moves the flange point


def test_kinematic_step_is_exact_and_respects_limits(world):
    q0 = np.array([0.1, -1.0, 1.0, -1.5, -1.5, 0.2])
    world.set_q(q0)
    u = np.array([0.3, -0.2, 0.1, 0.0, 0.5, -1.0])
    assert world.step_kinematic(u, 1 / 30) is False
    np.testing.assert_array_equal(world.q, q0 + u / 30)
    world.set_q(np.array([6.28, 0, 0, 0, 0, 0]))
    assert world.step_kinematic(np.array([3.0, 0, 0, 0, 0, 0]), 1 / 30) is True
    assert world.q[0] == pytest.approx(2 * np.pi)


def test_set_q_rejects_nan(world):
    with pytest.raises(ValueError, match="finite"):
        world.set_q(np.array([0, np.nan, 0, 0, 0, 0]))


def test_clearance_to_a_box_obstacle(world):
    q = np.array([0.0, -1.2, 1.5, -1.9, -np.pi / 2, 0.0])
    world.set_q(q)
    free = world.link_clearances(0.3)
    assert all(cp.obstacle == -1 and cp.distance_m == 0.3 for cp in free)
    top = world.link_positions_m()[3] + np.array([0.0, 0.0, 0.25])  # 25 cm above the wrist-1 joint
    box = world.add_box_obstacle(top, (0.05, 0.05, 0.05))
    near = world.link_clearances(0.3)
    best = min(near, key=lambda cp: cp.distance_m)
    assert best.obstacle == box
    assert 0.0 < best.distance_m < 0.2
    # the vector points from the link toward the obstacle
    assert best.vector_m[2] > 0 and np.linalg.norm(best.vector_m) == pytest.approx(best.distance_m, abs=1e-6)


def test_close_twice_is_safe():
    w = BulletWorld()
    w.close()
    w.close()
    assert w.closed


def test_committed_urdf_matches_writer():
    spec = importlib.util.spec_from_file_location("write_ur5_urdf", ROOT / "tools" / "write_ur5_urdf.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert ur5_urdf_path().read_text() == mod.build()


def test_link_point_jacobian_matches_finite_differences(world, rng):
    """A point off the link origin (the COM is elsewhere): the Jacobian used for SSM speeds and grab_link."""
    c = world.client
    h = 1e-4
    for link_index in (2, 3, 5):
        link = world.link_ids[link_index]
        q = rng.uniform(-2, 2, 6)
        offset = rng.uniform(-0.1, 0.1, 3)

        def point(qq, link=link, offset=offset):
            world.set_q(qq)
            st = c.getLinkState(world.robot_id, link, computeForwardKinematics=True)
            return np.asarray(st[4]) + np.asarray(c.getMatrixFromQuaternion(st[5])).reshape(3, 3) @ offset

        fd = np.zeros((3, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = h
            fd[:, j] = (point(q + dq) - point(q - dq)) / (2 * h)
        p = point(q)
        np.testing.assert_allclose(world.link_point_jacobian(link, p), fd, atol=1e-3)
        q_dot = rng.normal(size=6)
        np.testing.assert_allclose(world.point_velocity_m_s(link, p, q_dot), fd @ q_dot, atol=5e-3)


def test_self_collision_pruning_never_misses_a_close_pair(world, rng):
    """The bounding-capsule filter must be conservative: compare with querying every pair."""
    from avnsi_gym.sim.world import SELF_PAIRS

    links = world.link_ids
    hits = 0
    q = rng.uniform(-np.pi, np.pi, 6)
    for k in range(600):
        # jumps between random poses, and small steps (where the cached margin lets queries be skipped)
        q = rng.uniform(-np.pi, np.pi, 6) if k % 3 == 0 else q + rng.normal(scale=0.02, size=6)
        world.set_q(q)
        for radius in (0.03, 0.08):
            brute = min(
                (
                    pt[8]
                    for i, j in SELF_PAIRS
                    for pt in world.client.getClosestPoints(world.robot_id, world.robot_id, radius, links[j], links[i])
                ),
                default=radius,
            )
            assert world.self_collision_distance_m(radius) == pytest.approx(brute, abs=1e-12)
            hits += brute < radius
    assert hits > 10  # random poses do fold the arm onto itself now and then
