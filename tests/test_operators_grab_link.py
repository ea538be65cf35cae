"""``grab_link``: the Cartesian pull on one link of the arm, mapped to d through the link's Jacobian."""

import numpy as np
import pytest

from avnsi_gym.operators import make_operator
from avnsi_gym.operators.grab_link import GrabLinkOperator, cartesian_to_action, damped_pinv
from avnsi_gym.robot.ur5 import fk_dh_frames

CONVERGE_STEPS = 180  # 6 s at 30 Hz with d = 0: |e| is far below 1 px by then
GRAB_STEPS = 30  # 1 s


def _converge(env, seed=0):
    obs, info = env.reset(seed=seed)
    for _ in range(CONVERGE_STEPS):
        obs, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert info["task_error_px"] < 0.1
    return obs, info


@pytest.mark.parametrize("link", [1, 2, 3, 4, 5])
def test_link_origin_jacobian_matches_dh_model(env, link):
    env.reset(seed=0)
    q = env.unwrapped.world.q
    J = GrabLinkOperator(env, link=link).link_jacobian()
    h = 1e-6
    Jn = np.zeros((3, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        Jn[:, j] = (fk_dh_frames(q + dq)[link][:3, 3] - fk_dh_frames(q - dq)[link][:3, 3]) / (2 * h)
    np.testing.assert_allclose(J, Jn, atol=1e-6)
    assert np.all(J[:, link + 1 :] == 0.0)  # joints past the link cannot move it


def test_offset_point_jacobian_matches_finite_difference(env):
    env.reset(seed=0)
    world = env.unwrapped.world
    c = world.client
    link, p = 3, np.array([0.1, 0.05, -0.02])

    def point():
        st = c.getLinkState(world.robot_id, world.link_ids[link], computeForwardKinematics=True)
        return np.array(c.getMatrixFromQuaternion(st[5])).reshape(3, 3) @ p + np.array(st[4])

    q = world.q
    J = GrabLinkOperator(env, link=link, local_position_m=p).link_jacobian()
    h = 1e-4  # link frames come back from PyBullet in single precision
    Jn = np.zeros((3, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = h
        world.set_q(q + dq)
        a = point()
        world.set_q(q - dq)
        b = point()
        Jn[:, j] = (a - b) / (2 * h)
    world.set_q(q)
    np.testing.assert_allclose(J, Jn, atol=1e-3)
    assert np.abs(J[:, link]).max() > 0.01  # an off-axis point does depend on its own joint


def test_pinv_math_and_scaling():
    rng = np.random.default_rng(0)
    J = rng.normal(size=(3, 6))
    np.testing.assert_allclose(damped_pinv(J, 0.0), np.linalg.pinv(J), atol=1e-12)
    np.testing.assert_allclose(J @ damped_pinv(J, 1e-9), np.eye(3), atol=1e-6)
    v = np.array([0.01, -0.02, 0.005])
    a = cartesian_to_action(J, v, d_max_rad_s=0.5, damping=0.0)
    assert np.max(np.abs(a)) < 1.0
    np.testing.assert_allclose(J @ (a * 0.5), v, atol=1e-12)  # exact when nothing saturates
    big = cartesian_to_action(J, 100 * v, d_max_rad_s=0.5, damping=0.0)
    assert np.max(np.abs(big)) == pytest.approx(1.0)
    np.testing.assert_allclose(big, a / np.max(np.abs(a)), atol=1e-12)  # whole vector scaled, direction kept
    masked = cartesian_to_action(J, v, d_max_rad_s=0.5, damping=0.0, n_active=3)
    assert np.all(masked[3:] == 0.0) and np.any(masked[:3] != 0.0)


def _grab(env, **kwargs):
    """Converge, then pull for 1 s; returns the link's displacement and the largest |e| during the pull."""
    obs, info = _converge(env)
    op = make_operator("grab_link", env, **kwargs)
    op.reset(0)
    link = op.link
    world = env.unwrapped.world
    p0 = world.link_positions_m()[link]
    q0 = world.q
    e_max = 0.0
    for _ in range(GRAB_STEPS):
        a = op.act(obs, info)
        assert a.dtype == np.float32 and a.shape == (6,) and np.all(np.abs(a) <= 1.0) and np.all(np.isfinite(a))
        if op.mode == "pinv":
            assert np.all(a[link + 1 :] == 0.0)
        obs, _, _, _, info = env.step(a)
        e_max = max(e_max, info["task_error_px"])
    assert np.linalg.norm(world.q - q0) > 1e-3  # the arm did move
    return world.link_positions_m()[link] - p0, e_max


@pytest.mark.parametrize(
    "link,velocity",
    [(3, [0.0, 0.0, 0.05]), (3, [0.0, 0.0, -0.05]), (3, [0.05, 0.0, 0.0]), (4, [0.0, -0.05, 0.0]), (5, [0.05, 0, 0])],
)
def test_grab_moves_link_along_command_and_keeps_task(env, link, velocity):
    displacement, e_max = _grab(env, link=link, velocity_m_s=velocity)
    assert float(displacement @ np.asarray(velocity)) > 0.0
    assert e_max < 1.0


def test_projected_mode_follows_where_pinv_does_not(env):
    """The forearm pulled sideways: d = J_l^+ v is undone by the projector, (J_l N)^+ v is not."""
    v = np.array([0.0, 0.05, 0.0])
    disp_pinv, _ = _grab(env, link=2, velocity_m_s=v)
    assert float(disp_pinv @ v) < 0.0  # the documented limitation of the paper's plain pseudo-inverse
    for link in (2, 3):
        disp, e_max = _grab(env, link=link, velocity_m_s=v, mode="projected")
        assert float(disp @ v) > 0.1 * float(v @ v) * 1.0  # along v: at least 10 % of the 5 cm commanded over 1 s
        assert e_max < 1.0


def test_time_window(env):
    obs, info = env.reset(seed=0)
    op = make_operator("grab_link", env, start_s=0.5, end_s=1.0)
    active = []
    for _ in range(45):
        a = op.act(obs, info)
        active.append((info["t_s"], bool(np.any(a != 0))))
        obs, _, _, _, info = env.step(a)
    for t, on in active:
        assert on == (0.5 <= t < 1.0), t
    assert 14 <= sum(on for _, on in active) <= 16  # 0.5 s at 30 Hz


@pytest.mark.parametrize(
    "kwargs",
    [
        {"link": 6},
        {"link": -1},
        {"link": 1.5},
        {"velocity_m_s": [0, 1]},
        {"velocity_m_s": [0, np.nan, 0]},
        {"start_s": 2.0, "end_s": 1.0},
        {"damping": -1.0},
        {"mode": "transpose"},
    ],
)
def test_bad_arguments_raise(env, kwargs):
    with pytest.raises(ValueError):
        make_operator("grab_link", env, **kwargs)
