"""Reliability of actions: whatever is passed as an action, the env either takes a normal step whose
observation, reward and info are finite everywhere, or raises a ValueError that says what was wrong.
Never a NaN, and a rejected action leaves the env untouched."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import avnsi_gym  # noqa: F401  (registers the IDs)
from avnsi_gym.envs.null_space_env import NullSpaceEnv
from avnsi_gym.operators import make_operator
from avnsi_gym.scene.scenarios import scenario_names

ENV_ID = "avnsi_gym/NullSpaceReach-v0"
OPERATORS = ("none", "paper", "repulsive", "grab_link", "human_paper")


# -- the finiteness oracle ----------------------------------------------------------------------
def non_finite_paths(value, path="") -> list[str]:
    """Every place in a (nested) return value that is a non-finite number or an unexpected object.

    Booleans, strings and None (the summary's "not applicable") are fine; numbers and numeric arrays must be finite.
    """
    if value is None or isinstance(value, (bool, np.bool_, str, bytes)):
        return []
    if isinstance(value, (int, np.integer)):
        return []
    if isinstance(value, (float, np.floating)):
        return [] if math.isfinite(float(value)) else [f"{path}={value!r}"]
    if isinstance(value, (complex, np.complexfloating)):
        return [f"{path} is complex ({value!r})"]
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "biu":
            return []
        if value.dtype.kind == "f":
            return [] if np.all(np.isfinite(value)) else [f"{path}={value.tolist()!r}"]
        if value.dtype.kind in "US":
            return []
        if value.dtype.kind == "O":
            return [p for i, v in enumerate(value.flat) for p in non_finite_paths(v, f"{path}[{i}]")]
        return [f"{path} has dtype {value.dtype}"]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in non_finite_paths(v, f"{path}.{k}" if path else str(k))]
    if isinstance(value, (list, tuple)):
        return [p for i, v in enumerate(value) for p in non_finite_paths(v, f"{path}[{i}]")]
    return [f"{path} is an unexpected {type(value).__name__}"]


def assert_step_finite(result) -> None:
    obs, reward, terminated, truncated, info = result
    assert isinstance(terminated, (bool, np.bool_)) and isinstance(truncated, (bool, np.bool_))
    bad = non_finite_paths(obs, "obs") + non_finite_paths(reward, "reward") + non_finite_paths(info, "info")
    assert not bad, f"non-finite values returned: {bad}"


# -- what a given input is ----------------------------------------------------------------------
def classify(action) -> tuple[set[str], np.ndarray | None]:
    """An independent view of the input: its defects (empty: valid) and, if valid, the action as floats.

    Defects: "numeric" (not numbers), "complex" (a non-zero imaginary part would be lost), "shape", "finite".
    An input may have several; a rejection must name at least one of them.
    """
    if action is None:
        return {"shape", "numeric"}, None
    defects = set()
    if isinstance(action, (str, bytes, dict, set)):
        defects.add("numeric")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError):
            return defects | {"numeric"}, None
        if raw.shape != (6,):
            defects.add("shape")
        if raw.dtype.kind == "c" and np.any(np.imag(raw) != 0):
            defects.add("complex")
        if raw.dtype.kind == "O" and any(isinstance(v, complex) and v.imag != 0 for v in raw.flat):
            defects.add("complex")
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            return defects | {"numeric"}, None
    if not np.all(np.isfinite(a)):
        defects.add("finite")
    return defects, (a if not defects else None)


DTYPE_WORDS = ("complex", "real", "numeric", "number", "dtype", "bool", "string")


def odd_dtype(action) -> bool:
    """Not plain int / float: complex, bool, strings, bytes or objects."""
    try:
        kind = np.asarray(action).dtype.kind
    except (TypeError, ValueError):
        return True
    return kind in "cbUSO"


MESSAGE_WORDS = {
    "numeric": ("numeric", "number"),
    "complex": ("complex", "real"),
    "shape": ("shape",),
    "finite": ("finite", "nan", "inf"),
}


def check_one_action(env, action) -> None:
    """Step with ``action``; assert the contract and that a rejection leaves the env as it was."""
    base = env.unwrapped
    defects, a = classify(action)
    t0, q0 = base.t_s, base.world.q
    tz0, tk0 = base.controller.theta_z_hat.copy(), base.controller.theta_k_hat.copy()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy's cast warnings are not the contract; the result is
            result = env.step(action)
    except ValueError as exc:
        msg = str(exc).lower()
        if not defects and odd_dtype(action):
            # a (6,) array of a wrong dtype (complex, bool, strings, objects) holding usable values may go either way
            assert any(w in msg for w in DTYPE_WORDS), f"{action!r} rejected with an unclear message: {exc}"
            return
        if not defects:
            pytest.fail(f"a valid action {action!r} was rejected: {exc}")
        words = [w for d in defects for w in MESSAGE_WORDS[d]] + (list(DTYPE_WORDS) if odd_dtype(action) else [])
        assert any(w in msg for w in words), f"{action!r} ({sorted(defects)}) rejected with an unclear message: {exc}"
        assert "action" in msg, f"the message does not say it is about the action: {exc}"
        # a rejected action must not have advanced or changed anything
        assert base.t_s == t0
        np.testing.assert_array_equal(base.world.q, q0)
        np.testing.assert_array_equal(base.controller.theta_z_hat, tz0)
        np.testing.assert_array_equal(base.controller.theta_k_hat, tk0)
        return
    assert not defects, f"an invalid action {action!r} ({sorted(defects)}) was silently accepted"
    assert_step_finite(result)
    info = result[4]
    # the step used exactly this action: d = clip(a, -1, 1) * d_max
    np.testing.assert_allclose(info["d"], np.clip(a, -1.0, 1.0) * base.d_max_rad_s, rtol=0, atol=1e-12)
    if result[3]:
        env.reset(seed=int(base.t_s * 1000) % 1000)


# -- strategies ---------------------------------------------------------------------------------
FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
REALISH = st.one_of(FLOATS, st.integers(-(10**30), 10**30), st.booleans())

# complex inputs with a non-zero imaginary part in shape (6,) are the explicit cases below (a known failure
# today would stop the property search at the first one); here complex arrays carry real values only
real_dtypes = st.one_of(
    hnp.floating_dtypes(),
    hnp.integer_dtypes(),
    hnp.unsigned_integer_dtypes(),
    hnp.boolean_dtypes(),
    hnp.unicode_string_dtypes(max_len=4),
    hnp.byte_string_dtypes(max_len=4),
)
shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7)
real_valued_complex = st.one_of(
    hnp.arrays(np.complex128, st.one_of(st.just(6), shapes), elements=FLOATS.map(complex)),
    hnp.arrays(np.complex64, 6, elements=st.floats(-1.0, 1.0, width=32).map(complex)),
)
arrays_of_six = st.one_of(
    hnp.arrays(np.float64, 6, elements=FLOATS),
    hnp.arrays(np.float32, 6, elements=st.floats(allow_nan=True, allow_infinity=True, width=32)),
    hnp.arrays(real_dtypes, 6),
    real_valued_complex,
)
arrays_any_shape = st.one_of(hnp.arrays(real_dtypes, shapes), hnp.arrays(hnp.complex_number_dtypes(), (2, 3)))
sequences = st.one_of(
    st.lists(REALISH, min_size=0, max_size=8),
    st.lists(REALISH, min_size=6, max_size=6).map(tuple),
    st.lists(st.lists(REALISH, min_size=6, max_size=6), min_size=1, max_size=2),  # nested
    st.lists(st.one_of(REALISH, st.text(max_size=3), st.none()), min_size=6, max_size=6),
)
odd_objects = st.one_of(
    st.none(),
    REALISH,
    st.text(max_size=8),
    st.binary(max_size=8),
    st.dictionaries(st.text(max_size=2), REALISH, max_size=3),
    st.complex_numbers(allow_nan=True, allow_infinity=True),  # a scalar: the shape is wrong anyway
    hnp.arrays(np.float64, (), elements=FLOATS),  # 0-d arrays
    st.lists(REALISH, min_size=6, max_size=6).map(lambda v: np.array(v, dtype=object)),
)
valid_actions = st.one_of(
    hnp.arrays(np.float64, 6, elements=st.floats(-1e300, 1e300)),
    hnp.arrays(np.float32, 6, elements=st.floats(-1.0, 1.0, width=32)),
    st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6),
)
any_action = st.one_of(arrays_of_six, arrays_any_shape, sequences, odd_objects, valid_actions)


@settings(max_examples=300, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(action=any_action)
def test_arbitrary_action_is_a_finite_step_or_a_clear_value_error(shared_env, action):
    check_one_action(shared_env, action)


@pytest.mark.parametrize(
    "action, defects",
    [
        (None, {"shape", "numeric"}),
        (np.array(0.5), {"shape"}),
        (np.full(6, np.nan), {"finite"}),
        (np.array([0.0, 0.0, np.inf, 0.0, 0.0, 0.0]), {"finite"}),
        (np.array([0.0, 0.0, -np.inf, 0.0, 0.0, 0.0], dtype=np.float32), {"finite"}),
        (np.zeros((6, 1)), {"shape"}),
        (np.zeros(7), {"shape"}),
        ([[0.1] * 6], {"shape"}),
        ("abcdef", {"numeric", "shape"}),
        (b"abcdef", {"numeric", "shape"}),
        ({"joint": 1.0}, {"numeric", "shape"}),
        ([0, 0, 0, 0, 0, "x"], {"numeric"}),
        (np.array([None] * 6), {"finite"}),
        (np.full(6, 1.0 + 2.0j), {"complex"}),  # the imaginary part must not be dropped silently
        ([0.1, 0.1, 0.1, 0.1, 0.1, 0.1j], {"complex", "numeric"}),
        (np.full(6, 1e308), set()),  # huge but finite: clipped to the box
        (np.full(6, -1e308), set()),
        (np.zeros(6, dtype=np.int64), set()),
        (np.ones(6, dtype=bool), set()),
        ((0.1,) * 6, set()),
        ([0.2] * 6, set()),
        (np.zeros(6, dtype=object), set()),
    ],
    ids=[
        "None",
        "0-d",
        "nan",
        "inf",
        "-inf-f32",
        "6x1",
        "7",
        "nested",
        "str",
        "bytes",
        "dict",
        "str-entry",
        "None-entries",
        "complex-array",
        "complex-entry",
        "huge",
        "-huge",
        "int64",
        "bool",
        "tuple",
        "list",
        "object",
    ],
)
def test_listed_action_inputs(shared_env, action, defects):
    assert classify(action)[0] == defects  # the oracle agrees with the table
    check_one_action(shared_env, action)


def test_env_still_works_after_many_rejections(shared_env):
    for bad in (None, "x", np.full(6, np.nan), np.zeros(5), [0, 0, 0, 0, 0, "y"]):
        with pytest.raises(ValueError):
            shared_env.step(bad)
    shared_env.reset(seed=7)
    for _ in range(30):
        assert_step_finite(shared_env.step(np.zeros(6)))


def test_step_before_reset_is_an_error_not_a_crash(closing):
    e = closing(NullSpaceEnv())
    with pytest.raises(RuntimeError, match="reset"):
        e.step(np.zeros(6))


@pytest.mark.parametrize("scenario", scenario_names())
def test_every_operator_on_every_scenario_stays_finite(make_env, scenario):
    """Short episodes (the long ones are the soak): each operator, then random and extreme actions."""
    env = make_env(ENV_ID, scenario=scenario)
    rng = np.random.default_rng(abs(hash(scenario)) % 2**32)
    for k, name in enumerate(OPERATORS + ("random",)):
        obs, info = env.reset(seed=k)
        assert_step_finite((obs, 0.0, False, False, info))
        op = make_operator(name, env) if name != "random" else None
        if op is not None:
            op.reset(k)
        for _ in range(45):
            if op is None:
                a = rng.choice([-1.0, 1.0], 6) * rng.uniform(0.0, 3.0, 6)  # beyond the box: clipped
            else:
                a = op.act(obs, info)
            result = env.step(a)
            assert_step_finite(result)
            obs, info = result[0], result[4]
        assert not non_finite_paths(env.unwrapped.episode_safety(), "episode_safety")


def test_truncated_step_carries_a_finite_episode_summary(make_env):
    env = make_env(scenario="paper_task1_coworker", max_episode_steps=40)
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(40):
        result = env.step(rng.uniform(-1, 1, 6))
        assert_step_finite(result)
    assert result[3] and "episode_safety" in result[4]
