"""``keyboard`` (terminal proxy for the paper's AR sliders) and ``gui_sliders`` (PyBullet GUI)."""

import io
import os
import select
import termios
import time

import numpy as np
import pybullet
import pytest

from avnsi_gym.operators import make_operator
from avnsi_gym.operators.keyboard import KeyboardOperator

JOINT = 3  # wrist 1 (key "4"): N_jj ~ 0.9 after convergence, so d on it is mostly kept by the projector


@pytest.fixture
def pty():
    master, slave = os.openpty()
    yield master, slave
    os.close(master)
    os.close(slave)


def test_handle_key_is_pure_state_machine(env):
    op = KeyboardOperator(env, output=io.StringIO(), step=0.1)
    assert op.handle_key("3") and op.selected == 2
    for _ in range(3):
        op.handle_key("+")
    op.handle_key("=")
    assert op.intent[2] == pytest.approx(0.4)
    op.handle_key("-")
    assert op.intent[2] == pytest.approx(0.3)
    for _ in range(20):
        op.handle_key("+")
    assert op.intent[2] == 1.0  # saturates at d_max
    op.handle_keys("5--")
    assert op.selected == 4 and op.intent[4] == pytest.approx(-0.2) and op.intent[2] == 1.0
    op.handle_key(" ")
    assert op.intent[4] == 0.0 and op.intent[2] == 1.0
    op.handle_keys("1+2+")
    op.handle_key("0")
    assert np.all(op.intent == 0.0)
    assert not op.handle_key("x") and not op.handle_key("7")
    assert op.selected == 1
    op.handle_key("+")
    op.handle_key("q")
    assert op.quit_requested and np.all(op.intent == 0.0)
    op.reset()
    assert not op.quit_requested
    np.testing.assert_allclose(KeyboardOperator(env, step=0.25).intent_rad_s, 0.0)


def test_bad_step_raises(env):
    for step in (0.0, -0.1, 1.5, "big"):
        with pytest.raises(ValueError, match="step"):
            KeyboardOperator(env, step=step)


def _send(op, master, keys: bytes, timeout_s=2.0):
    """Write keys to the pty's master and poll the operator until it has read them all."""
    os.write(master, keys)
    got, deadline = 0, time.monotonic() + timeout_s
    while got < len(keys) and time.monotonic() < deadline:
        select.select([op._fd], [], [], 0.05)
        got += op.poll()
    assert got == len(keys)


def _converge(env):
    obs, info = env.reset(seed=0)
    for _ in range(180):
        obs, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert info["task_error_px"] < 0.1
    return obs, info


def test_keyboard_through_pty_moves_joint_and_restores_terminal(env, pty):
    master, slave = pty
    saved = termios.tcgetattr(slave)
    assert saved[3] & termios.ICANON and saved[3] & termios.ECHO
    out = io.StringIO()
    obs, info = _converge(env)
    world = env.unwrapped.world
    d_max = env.unwrapped.d_max_rad_s
    with make_operator("keyboard", env, input_fd=slave, output=out, step=0.1) as op:
        mode = termios.tcgetattr(slave)
        assert not mode[3] & termios.ICANON and not mode[3] & termios.ECHO  # cbreak while running
        for keys, sign in ((b"4++", +1), (b"----", -1)):
            _send(op, master, keys)
            assert op.selected == JOINT
            q0 = world.q
            for _ in range(15):
                a = op.act(obs, info)
                assert a.dtype == np.float32 and a.shape == (6,) and np.all(np.abs(a) <= 1.0)
                obs, _, _, _, info = env.step(a)
                assert info["task_error_px"] < 1.0
            assert np.sign(info["d"][JOINT]) == sign
            assert info["d"][JOINT] == pytest.approx(sign * 0.2 * d_max)
            np.testing.assert_array_equal(np.delete(info["d"], JOINT), 0.0)
            dq = world.q[JOINT] - q0[JOINT]
            assert np.sign(dq) == sign and abs(dq) > 0.5 * 0.2 * d_max * 0.5  # >= half of d over 0.5 s
        _send(op, master, b"q")
        assert op.quit_requested
        assert np.all(op.act(obs, info) == 0.0)
    assert termios.tcgetattr(slave) == saved
    text = out.getvalue()
    assert text.startswith("keys: 1-6")
    assert text.count("keys:") == 1  # help printed once
    assert "\r" in text and "joint 4" in text and "px" in text and "clearance" in text
    assert text.endswith("\n")
    op.close()  # twice is fine
    assert termios.tcgetattr(slave) == saved


def test_terminal_restored_when_the_loop_raises(env, pty):
    master, slave = pty
    saved = termios.tcgetattr(slave)
    obs, info = env.reset(seed=0)
    with pytest.raises(KeyboardInterrupt):
        with make_operator("keyboard", env, input_fd=slave, output=io.StringIO()) as op:
            op.act(obs, info)
            assert termios.tcgetattr(slave) != saved
            raise KeyboardInterrupt
    assert termios.tcgetattr(slave) == saved


def test_keyboard_reads_a_pipe_and_stops_at_eof(env):
    r, w = os.pipe()
    try:
        os.write(w, b"2+++")
        os.close(w)
        op = KeyboardOperator(env, input_fd=r, status=False)
        obs, info = env.reset(seed=0)
        a = op.act(obs, info)
        assert a[1] == pytest.approx(0.3) and op._saved_attrs is None  # not a terminal: no termios
        assert np.all(op.act(obs, info) == a)  # EOF: nothing more, no busy loop, no error
        op.close()
    finally:
        os.close(r)


def test_keyboard_says_when_the_input_is_not_a_terminal_and_when_it_ends(env):
    r, w = os.pipe()
    try:
        os.write(w, b"1+")
        os.close(w)
        out = io.StringIO()
        op = KeyboardOperator(env, input_fd=r, output=out)
        obs, info = env.reset(seed=0)
        op.act(obs, info)
        op.act(obs, info)
        text = out.getvalue()
        assert "not a terminal" in text and text.count("the input ended") == 1, text
        op.close()
    finally:
        os.close(r)


def test_keyboard_without_a_file_descriptor_raises(env):
    op = KeyboardOperator(env, input_fd=io.StringIO(), output=io.StringIO())
    with pytest.raises(ValueError, match="cannot read keys"):
        op.act({}, {})


class FakeGuiClient:
    """Just what gui_sliders uses of a PyBullet GUI client."""

    def __init__(self, method=pybullet.GUI):
        self.method, self.values, self.names, self.removed, self.panel = method, {}, {}, [], None

    def getConnectionInfo(self):
        return {"isConnected": 1, "connectionMethod": self.method}

    def configureDebugVisualizer(self, flag, enable):
        self.panel = (flag, enable)

    def addUserDebugParameter(self, name, lo, hi, start):
        i = len(self.values)
        self.values[i], self.names[i] = start, (name, lo, hi)
        return i

    def readUserDebugParameter(self, i):
        return self.values[i]

    def removeUserDebugItem(self, i):
        self.removed.append(i)


def test_gui_sliders_needs_a_gui_connection(env):
    with pytest.raises(ValueError, match="render_mode='human'"):
        make_operator("gui_sliders", env)


def test_gui_sliders_reads_one_slider_per_joint(env, monkeypatch):
    obs, info = env.reset(seed=0)
    fake = FakeGuiClient()
    monkeypatch.setattr(env.unwrapped.world, "client", fake)
    op = make_operator("gui_sliders", env)
    d_max = env.unwrapped.d_max_rad_s
    assert len(op.slider_ids) == 6 and fake.panel == (pybullet.COV_ENABLE_GUI, 1)
    assert all(lo == -d_max and hi == d_max for _, lo, hi in fake.names.values())
    a = op.act(obs, info)
    assert a.dtype == np.float32 and a.shape == (6,) and np.all(a == 0.0)
    fake.values.update({1: 0.25, 2: -0.5, 4: 3.0})  # 3.0 is beyond d_max (a stale slider): clipped
    a = op.act(obs, info)
    np.testing.assert_allclose(a, [0, 0.25 / d_max, -0.5 / d_max, 0, 1.0, 0], atol=1e-7)
    assert np.all(np.abs(a) <= 1.0)
    op.close()
    assert fake.removed == list(range(6))
    monkeypatch.setattr(env.unwrapped.world, "client", FakeGuiClient(method=pybullet.DIRECT))
    with pytest.raises(ValueError, match="GUI"):
        make_operator("gui_sliders", env)
