"""``HumanModel``: reaction delay, first-order lag, tremor and effort saturation around an operator."""

import math

import numpy as np
import pytest

from avnsi_gym.config import ConfigError
from avnsi_gym.operators import make_operator
from avnsi_gym.operators.human_model import HumanModel, HumanModelConfig, load_human_config, make_human

CLEAN = {"delay_s": 0.0, "lag_tau_s": 0.0, "tremor_std": 0.0, "max_effort": 1.0}


class StepOperator:
    """Inner operator: 0 before ``t_step_s``, ``level`` on every joint from then on."""

    def __init__(self, t_step_s=0.5, level=0.6):
        self.t_step_s, self.level = t_step_s, level

    def reset(self, seed=None):
        pass

    def act(self, obs, info):
        return np.full(6, self.level if info["t_s"] >= self.t_step_s else 0.0, dtype=np.float32)


def _streams(env, op, inner, n):
    """Run the env with ``op``; record (t, inner action, op action) per tick."""
    obs, info = env.reset(seed=0)
    op.reset(seed=0)
    ts, xs, ys = [], [], []
    for _ in range(n):
        ts.append(info["t_s"])
        xs.append(inner.act(obs, info))
        ys.append(op.act(obs, info))
        obs, _, _, _, info = env.step(ys[-1])
    return np.array(ts), np.array(xs), np.array(ys)


def test_shipped_preset_loads_and_is_validated(tmp_path):
    cfg = load_human_config()
    assert isinstance(cfg, HumanModelConfig)
    assert 0.0 < cfg.delay_s < 1.0 and cfg.lag_tau_s > 0 and 0 < cfg.max_effort <= 1.0
    with pytest.raises(ConfigError, match="tremor_std"):
        load_human_config(overrides={"tremor_std": -0.1})
    bad = tmp_path / "h.yaml"
    bad.write_text("delay_s: 0.1\nreaction: 2\n")
    with pytest.raises(ConfigError, match="reaction"):
        load_human_config(str(bad))


@pytest.mark.parametrize("delay_s,ticks", [(0.2, 6), (0.5, 15), (0.21, 6), (0.0, 0)])
def test_delay_shifts_response_by_whole_ticks(env, delay_s, ticks):
    inner = StepOperator()
    op = HumanModel(env, inner, CLEAN, {"delay_s": delay_s})
    assert op.delay_ticks == ticks
    assert op.delay_applied_s == pytest.approx(ticks / 30.0)
    ts, xs, ys = _streams(env, op, inner, 60)
    np.testing.assert_array_equal(ys[ticks:], xs[: len(xs) - ticks])
    np.testing.assert_array_equal(ys[:ticks], 0.0)
    # the response to the step starts exactly the delay later
    assert np.any(xs[:, 0] > 0) and np.any(ys[:, 0] > 0)
    shift = ts[np.argmax(ys[:, 0] > 0)] - ts[np.argmax(xs[:, 0] > 0)]
    assert shift == pytest.approx(ticks / 30.0, abs=1e-9)


def test_lag_reaches_63_percent_after_tau(env):
    tau = 0.2  # 6 ticks at 30 Hz
    inner = StepOperator(t_step_s=0.0, level=1.0)
    op = HumanModel(env, inner, CLEAN, {"lag_tau_s": tau})
    assert op.alpha == pytest.approx(1 - math.exp(-(1 / 30) / tau))
    _, _, ys = _streams(env, op, inner, 60)
    y = ys[:, 0].astype(float)
    # y_k is the lag's state at the end of tick k: (k + 1) dt = tau at k = 5
    assert y[5] == pytest.approx(1 - math.exp(-1), abs=1e-6)
    assert y[4] < 1 - math.exp(-1) - 0.02
    assert np.all(np.diff(y) > 0) and y[-1] > 0.99
    k = np.arange(len(y))
    np.testing.assert_allclose(y, 1 - np.exp(-(k + 1) / 30 / tau), atol=1e-6)


def test_tremor_reproducible_and_uses_own_generator(env):
    obs, info = env.reset(seed=0)

    def stream(seed, op=None):
        op = op or make_human(env, "none", CLEAN, overrides={"tremor_std": 0.05})
        op.reset(seed=seed)
        return np.array([op.act(obs, info) for _ in range(300)]), op

    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a, op = stream(7)
    b, _ = stream(7)
    c, _ = stream(8)
    again, _ = stream(7, op)  # reset with the same seed replays the same noise
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, again)
    assert not np.array_equal(a, c)
    assert a.std() == pytest.approx(0.05, rel=0.1)
    assert abs(a.mean()) < 0.01
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # global RNG untouched


def test_effort_saturation(env):
    inner = StepOperator(t_step_s=0.0, level=1.0)
    op = HumanModel(env, inner, CLEAN, {"max_effort": 0.3, "tremor_std": 0.2})
    _, _, ys = _streams(env, op, inner, 40)
    assert np.max(np.abs(ys)) <= 0.3 + 1e-7
    assert np.max(ys) == pytest.approx(0.3)


def test_human_paper_follows_paper_operator_late_and_bounded(env):
    op = make_operator("human_paper", env, overrides={"tremor_std": 0.0})
    paper = make_operator("paper", env)
    ts, xs, ys = _streams(env, op, paper, 300)  # 10 s: the paper's input starts at 6 s
    assert ys.dtype == np.float32 and np.all(np.isfinite(ys)) and np.all(np.abs(ys) <= op.config.max_effort + 1e-7)
    t_paper = ts[np.argmax(np.abs(xs[:, 1]) > 0.05)]
    t_human = ts[np.argmax(np.abs(ys[:, 1]) > 0.05)]
    assert t_human - t_paper >= op.delay_applied_s - 1e-9  # delay plus lag
    np.testing.assert_array_equal(np.sign(ys[-1]), np.sign(xs[-1]))


def test_generic_human_wraps_a_named_operator(env):
    op = make_operator("human", env, inner="grab_link", inner_kwargs={"link": 3}, overrides=CLEAN)
    assert type(op.inner).__name__ == "GrabLinkOperator"
    with pytest.raises(ValueError, match="unknown operator"):
        make_operator("human", env, inner="nobody")
    with pytest.raises(ValueError, match="inner"):
        HumanModel(env, object())
