"""Every new operator is registered and returns finite float32 actions of shape (6,) in [-1, 1]."""

import io
import os

import numpy as np
import pybullet
import pytest

from avnsi_gym.operators import Operator, make_operator, operator_names

NEW = ("grab_link", "human", "human_paper", "keyboard", "gui_sliders", "policy")


def test_new_operators_are_registered():
    assert set(NEW) <= set(operator_names())


def _fake_sliders(monkeypatch, world, values):
    """The world's GUI-slider calls answered by a fake (the env keeps its real DIRECT client for stepping)."""
    monkeypatch.setattr(world, "connection_method", lambda: pybullet.GUI)
    monkeypatch.setattr(type(world), "has_gui", property(lambda self: True))
    monkeypatch.setattr(world, "show_gui_panel", lambda: None)
    ids = iter(range(len(values)))
    monkeypatch.setattr(world, "add_slider", lambda name, lo, hi, start: next(ids))
    monkeypatch.setattr(world, "read_slider", lambda i: values[i])
    monkeypatch.setattr(world, "remove_debug_item", lambda i: True)


@pytest.mark.parametrize(
    "name,kwargs",
    [
        ("grab_link", {}),
        ("grab_link", {"link": 5, "velocity_m_s": [0.0, 3.0, -2.0]}),  # far beyond d_max: scaled down
        ("grab_link", {"link": 2, "velocity_m_s": [1.0, 0.0, 0.0], "mode": "projected"}),
        ("human_paper", {}),
        (
            "human",
            {"inner": "grab_link", "inner_kwargs": {"velocity_m_s": [0, 0, 2.0]}, "overrides": {"max_effort": 1}},
        ),
        ("keyboard", {"keys": b"1" + b"+" * 15 + b"3---"}),
        ("gui_sliders", {}),
    ],
)
def test_actions_are_finite_float32_in_bounds(env, name, kwargs, monkeypatch):
    kwargs = dict(kwargs)
    r = None
    if name == "keyboard":
        r, w = os.pipe()
        os.write(w, kwargs.pop("keys"))
        os.close(w)
        kwargs.update(input_fd=r, output=io.StringIO())
    if name == "gui_sliders":
        _fake_sliders(monkeypatch, env.unwrapped.world, [0.1, -0.2, 0.3, -0.4, 0.5, 9.0])  # the last beyond d_max
    op = make_operator(name, env, **kwargs)
    assert isinstance(op, Operator)
    obs, info = env.reset(seed=0)
    op.reset(seed=0)
    peak = 0.0
    for _ in range(240):  # 8 s: the paper's input starts at 6 s
        a = op.act(obs, info)
        assert isinstance(a, np.ndarray) and a.dtype == np.float32 and a.shape == (6,)
        assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
        peak = max(peak, float(np.max(np.abs(a))))
        obs, _, _, _, info = env.step(a)
    assert peak > 0.05  # each case does produce an intent
    if hasattr(op, "close"):
        op.close()
    if r is not None:
        os.close(r)
