"""Reliability of configs: malformed YAML, unknown keys, wrong types and out-of-range values
in every config the env and the operators read raise ``ConfigError`` naming the file (when there is one),
the key and what was allowed; reset options and env keywords fail as clearly."""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import avnsi_gym  # noqa: F401
from avnsi_gym.config import ConfigError, load_config, preset_path
from avnsi_gym.control import ControllerConfig
from avnsi_gym.envs.null_space_env import EnvConfig, NullSpaceEnv, RewardConfig
from avnsi_gym.operators import make_operator
from avnsi_gym.operators.human_model import HumanModelConfig
from avnsi_gym.operators.repulsive import RepulsiveConfig
from avnsi_gym.safety.monitor import SafetyConfig
from avnsi_gym.sensing.camera import CameraConfig

ENV_ID = "avnsi_gym/NullSpaceReach-v0"


# -- the fields of a config and what they allow -------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Leaf:
    key: str  #: dotted key as the error message names it
    kind: str  #: "float", "int", "bool", "list"
    lo: float | None
    hi: float | None
    length: int | None = None
    inner: str = "float"  #: entry type of a list


def leaves(cls, prefix: str = "") -> list[Leaf]:
    """Scalar and fixed-length list fields of a config dataclass, nested dataclasses flattened with dots."""
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        tp, meta, key = hints[f.name], f.metadata, prefix + f.name
        if dataclasses.is_dataclass(tp):
            out += leaves(tp, key + ".")
        elif tp is float:
            out.append(Leaf(key, "float", meta.get("lo"), meta.get("hi")))
        elif tp is int:
            out.append(Leaf(key, "int", meta.get("lo"), meta.get("hi")))
        elif tp is bool:
            out.append(Leaf(key, "bool", None, None))
        elif typing.get_origin(tp) is list and typing.get_args(tp)[0] in (float, int) and meta.get("length"):
            inner = "int" if typing.get_args(tp)[0] is int else "float"
            out.append(Leaf(key, "list", meta.get("lo"), meta.get("hi"), meta["length"], inner))
    return out


def nest(key: str, value) -> dict:
    """``"reward.w_task", 3`` -> ``{"reward": {"w_task": 3}}``."""
    parts = key.split(".")
    d = value
    for p in reversed(parts):
        d = {p: d}
    return d


NOT_NUMBERS = st.one_of(
    st.text(max_size=5).filter(lambda s: not _yaml_number(s)), st.none(), st.booleans(), st.just([1.0]), st.just({})
)


def _yaml_number(s: str) -> bool:
    """Would a YAML reader (1.1 or 1.2) or float() take this string for a number?"""
    try:
        float(s)
        return True
    except ValueError:
        pass
    try:
        v = yaml.safe_load(s)
    except yaml.YAMLError:
        return False
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def bad_scalar(leaf_kind: str, lo, hi) -> st.SearchStrategy:
    """An invalid number for a scalar field, with what the message must contain ("range", "finite", "type")."""
    options = [
        NOT_NUMBERS.map(lambda v: (v, "type")),
        st.sampled_from([math.nan, math.inf, -math.inf]).map(lambda v: (v, "finite")),
    ]
    if lo is not None:
        below = st.floats(max_value=lo, exclude_max=True, allow_nan=False, allow_infinity=False, min_value=lo - 1e6)
        options.append(below.map(lambda v: (int(math.floor(v)) if leaf_kind == "int" else v, "range")))
    if hi is not None:
        above = st.floats(min_value=hi, exclude_min=True, allow_nan=False, allow_infinity=False, max_value=hi + 1e6)
        options.append(above.map(lambda v: (int(math.ceil(v)) if leaf_kind == "int" else v, "range")))
    if leaf_kind == "int":
        mid_lo, mid_hi = (lo if lo is not None else -100), (hi if hi is not None else 100)
        options.append(st.floats(mid_lo, mid_hi).filter(lambda v: not float(v).is_integer()).map(lambda v: (v, "type")))
    return st.one_of(options)


def bad_value(leaf: Leaf) -> st.SearchStrategy:
    if leaf.kind in ("float", "int"):
        return bad_scalar(leaf.kind, leaf.lo, leaf.hi)
    if leaf.kind == "bool":
        return st.one_of(st.integers(), st.floats(allow_nan=False), st.text(max_size=4), st.none()).map(
            lambda v: (v, "type")
        )
    n = leaf.length
    good = (leaf.lo if leaf.lo is not None else 0.0) if leaf.inner == "float" else int(leaf.lo or 0)
    wrong_len = st.integers(0, n + 3).filter(lambda k: k != n).map(lambda k: ([good] * k, "length"))
    not_list = st.one_of(st.floats(allow_nan=False), st.text(max_size=4), st.none(), st.just({})).map(
        lambda v: (v, "type")
    )
    one_bad = st.tuples(st.integers(0, n - 1), bad_scalar(leaf.inner, leaf.lo, leaf.hi)).map(
        lambda t: ([t[1][0] if i == t[0] else good for i in range(n)], t[1][1])
    )
    return st.one_of(wrong_len, not_list, one_bad)


def check_message(exc: ConfigError, leaf: Leaf, reason: str, origin: str) -> None:
    msg = str(exc)
    assert origin in msg, f"the message does not name where the config came from ({origin!r}): {msg}"
    assert leaf.key in msg, f"the message does not name the key {leaf.key!r}: {msg}"
    if reason == "range":
        nums = [float(x) for x in re.findall(r"-?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?", msg)]
        for bound in (leaf.lo, leaf.hi):
            if bound is not None:
                assert any(math.isclose(bound, x, rel_tol=1e-9, abs_tol=1e-12) for x in nums), (
                    f"the message does not state the allowed range [{leaf.lo}, {leaf.hi}]: {msg}"
                )
    elif reason == "finite":
        # an integer field may say "must be an integer" for nan / inf
        assert "finite" in msg or (leaf.kind == "int" or leaf.inner == "int") and "integer" in msg, msg
    elif reason == "length":
        assert str(leaf.length) in msg and "entries" in msg, msg
    else:
        assert "must be" in msg, f"the message does not say what type was expected: {msg}"


#: (env keyword, config class, text the message must contain to say where the value came from)
ENTRY_POINTS = [
    ("controller_overrides", ControllerConfig, str(preset_path("controller", "default"))),
    ("controller", ControllerConfig, "controller config"),
    ("camera", CameraConfig, "camera config"),
    ("env_config", EnvConfig, "env config"),
    ("safety", SafetyConfig, "safety config"),
]
CASES = [(kw, cls, origin, leaf) for kw, cls, origin in ENTRY_POINTS for leaf in leaves(cls)]


@st.composite
def bad_env_kwarg(draw):
    kw, cls, origin, leaf = draw(st.sampled_from(CASES))
    value, reason = draw(bad_value(leaf))
    return kw, origin, leaf, value, reason


@settings(max_examples=250, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=bad_env_kwarg())
def test_bad_value_in_any_env_config_names_the_key_and_the_allowed_range(case):
    kw, origin, leaf, value, reason = case
    with pytest.raises(ConfigError) as info:
        NullSpaceEnv(**{kw: nest(leaf.key, value)}).close()
    check_message(info.value, leaf, reason, origin)


@st.composite
def bad_file(draw):
    kind, cls = draw(
        st.sampled_from(
            [
                ("controller", ControllerConfig),
                ("camera", CameraConfig),
                ("env", EnvConfig),
                ("safety", SafetyConfig),
                ("operators", RepulsiveConfig),
                ("operators", HumanModelConfig),
            ]
        )
    )
    leaf = draw(st.sampled_from(leaves(cls)))
    value, reason = draw(bad_value(leaf))
    return kind, cls, leaf, value, reason


@settings(max_examples=150, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=bad_file())
def test_bad_value_in_a_yaml_file_names_the_file_the_key_and_the_range(tmp_path_factory, case):
    kind, cls, leaf, value, reason = case
    path = tmp_path_factory.mktemp("cfg") / f"bad_{kind}.yaml"
    path.write_text(yaml.safe_dump(nest(leaf.key, value)))
    with pytest.raises(ConfigError) as info:
        load_config(cls, kind, str(path))
    check_message(info.value, leaf, reason, str(path))


@st.composite
def good_override(draw):
    cls = draw(st.sampled_from([ControllerConfig, CameraConfig, EnvConfig, SafetyConfig, RepulsiveConfig]))
    leaf = draw(st.sampled_from(leaves(cls)))
    lo = leaf.lo if leaf.lo is not None else -1e3
    hi = leaf.hi if leaf.hi is not None else 1e3
    if leaf.kind == "bool":
        value = draw(st.booleans())
    elif leaf.kind == "int" or (leaf.kind == "list" and leaf.inner == "int"):
        gen = st.integers(int(math.ceil(lo)), int(math.floor(hi)))
        value = (
            draw(gen) if leaf.kind == "int" else sorted(draw(st.lists(gen, min_size=leaf.length, max_size=leaf.length)))
        )
    else:
        gen = st.floats(lo, hi, allow_nan=False)
        value = (
            draw(gen)
            if leaf.kind == "float"
            else sorted(draw(st.lists(gen, min_size=leaf.length, max_size=leaf.length)))
        )
    if leaf.key == "n_k":
        value = draw(st.sampled_from([9, 15]))
    # validate() orders these two (near_person_m <= ssm_query_radius_m): each is drawn within the other's default
    if cls is SafetyConfig and leaf.key == "ssm_query_radius_m":
        value = draw(st.floats(SafetyConfig().near_person_m, hi, allow_nan=False))
    if cls is SafetyConfig and leaf.key == "near_person_m":
        value = draw(st.floats(lo, SafetyConfig().ssm_query_radius_m, allow_nan=False))
    return cls, leaf, value


@settings(max_examples=200, deadline=None, database=None)
@given(case=good_override())
def test_any_in_range_value_is_accepted_and_kept(case):
    cls, leaf, value = case
    kind = {RepulsiveConfig: "operators"}.get(cls, cls.__name__.replace("Config", "").lower())
    source = {ControllerConfig: "default", CameraConfig: "default", EnvConfig: "reach", SafetyConfig: "default"}.get(
        cls, "repulsive"
    )
    cfg = load_config(cls, kind, source, nest(leaf.key, value))
    got = cfg
    for part in leaf.key.split("."):
        got = getattr(got, part)
    assert got == value


# -- explicit cases ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "overrides",
    [
        {"L_z": np.float32(5.0)},
        {"n_k": np.int64(9)},
        {"K_p": [np.float32(3.0), np.int32(3)]},
        {"windup_saturation_s": np.int64(2)},
    ],
    ids=["float32", "int64", "list-of-numpy", "int64-for-float"],
)
def test_numpy_numbers_are_numbers(overrides):
    """Gains computed with numpy (np.linspace sweeps, arrays of ints) are numbers, not 'wrong types'."""
    cfg = load_config(ControllerConfig, "controller", "default", overrides)
    for key, value in overrides.items():
        got = getattr(cfg, key)
        assert np.allclose(got, value) and not isinstance(got, np.generic)


@pytest.mark.parametrize("overrides", ["K_p=1", 5, ["L_z"]], ids=["str", "int", "list"])
def test_non_mapping_controller_overrides_are_a_config_error(overrides):
    with pytest.raises(ConfigError, match="controller_overrides|mapping"):
        NullSpaceEnv(controller_overrides=overrides).close()


#: a preset that is not shipped and a file that does not exist: the keywords that take them
MISSING_SOURCES = {
    "no_such_preset": ("controller", "camera", "env_config", "safety", "scenario"),
    "/no/such/file.yaml": ("controller", "scenario"),
}


@pytest.mark.parametrize(
    "kwargs, key", [({keyword: source}, source) for source, keywords in MISSING_SOURCES.items() for keyword in keywords]
)
def test_unknown_preset_or_missing_file_is_a_config_error(kwargs, key):
    with pytest.raises(ConfigError) as info:
        NullSpaceEnv(**kwargs).close()
    assert key in str(info.value)


MALFORMED = {
    "unclosed_flow": "K_p: [2.0, 2.0\nc_d: 1.0\n",
    "tab_indent": "K_p: [2.0, 2.0]\n\tc_d: 1.0\n",
    "bad_indent": "K_p:\n  - 2.0\n - 2.0\n",
    "nul_bytes": "\x00\x01K_p: 1\n",
    "top_level_list": "- K_p\n- c_d\n",
    "top_level_scalar": "just a string\n",
    "unbalanced_quote": "K_p: 'abc\n",
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
@pytest.mark.parametrize("kind", ["controller", "scenario"])
def test_malformed_yaml_names_the_file(tmp_path, name, kind):
    path = tmp_path / f"{name}.yaml"
    path.write_text(MALFORMED[name])
    kwargs = {"controller": str(path)} if kind == "controller" else {"scenario": str(path)}
    with pytest.raises(ConfigError) as info:
        NullSpaceEnv(**kwargs).close()
    assert str(path) in str(info.value)


def test_malformed_yaml_error_says_where_in_the_file(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("K_p: [2.0, 2.0]\nc_d: 1.0\nL_z: [10\n")
    with pytest.raises(ConfigError) as info:
        load_config(ControllerConfig, "controller", str(path))
    assert re.search(r"line\s*\d", str(info.value)), str(info.value)


def test_duplicate_key_in_yaml_is_an_error_not_silently_dropped(tmp_path):
    """YAML requires unique mapping keys; PyYAML keeps the last, so a user's first K_p would vanish silently."""
    path = tmp_path / "dup.yaml"
    path.write_text("K_p: [5.0, 5.0]\nc_d: 1.0\nK_p: [2.0, 2.0]\n")
    with pytest.raises(ConfigError) as info:
        load_config(ControllerConfig, "controller", str(path))
    assert str(path) in str(info.value) and "K_p" in str(info.value)


def _alias_bomb(levels: int = 9) -> str:
    """A few hundred bytes that expand to 9**9 values: each anchor lists the previous one nine times."""
    parts = ["&c0 [" + ", ".join(["lol"] * 9) + "]"]
    parts += [f"&c{i} [" + ", ".join([f"*c{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "name: bomb\ndescription: [" + ", ".join(parts) + "]\n"


HOSTILE_YAML = {
    "alias_bomb": (_alias_bomb(), "expands to more than"),
    "deep_list": ("name: deep\ndescription: " + "[" * 100 + "]" * 100 + "\n", "levels"),
    "deeper_than_the_parser": ("name: deep\ndescription: " + "[" * 2000 + "]" * 2000 + "\n", "nested too deeply"),
    "recursive_alias": ("name: r\ndescription: &a [*a]\n", ""),
}


@pytest.mark.parametrize("name", sorted(HOSTILE_YAML))
def test_hostile_yaml_is_refused_at_once_naming_the_file(tmp_path, name):
    import time

    text, words = HOSTILE_YAML[name]
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    assert len(text.encode()) < 10_000
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as info:
        NullSpaceEnv(scenario=str(path)).close()
    assert time.perf_counter() - t0 < 5.0  # well under a second here; a hang would take minutes
    msg = str(info.value)
    assert str(path) in msg and words in msg and len(msg) < 1000, msg


def test_non_utf8_yaml_names_the_file_and_the_byte(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 9") as info:
        NullSpaceEnv(scenario=str(path)).close()
    assert str(path) in str(info.value)


def test_an_oversized_value_is_echoed_abbreviated(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("name: huge\ndescription: [" + "x" * 1_000_000 + "]\n")
    with pytest.raises(ConfigError) as info:
        NullSpaceEnv(scenario=str(path)).close()
    msg = str(info.value)
    assert "description" in msg and str(path) in msg and len(msg) < 1000, msg[:300]


def test_scientific_notation_in_yaml_is_a_number(tmp_path):
    """PyYAML (YAML 1.1) reads ``1e3`` as the string '1e3'; a config loader must read it as 1000.0."""
    path = tmp_path / "sci.yaml"
    path.write_text("L_z: 1e1\nz_min_m: 5e-2\n")
    cfg = load_config(ControllerConfig, "controller", str(path))
    assert cfg.L_z == 10.0 and cfg.z_min_m == 0.05


# -- scenario files --------------------------------------------------------------------------------
SCENARIO_CASES = {
    # name: (yaml text, key the message must name, words of the allowed values)
    "unknown_key": ("name: s\nbogus: 1\n", "bogus", ["allowed keys"]),
    "obstacle_unknown_key": (
        "name: s\nobstacles:\n  - {shape: box, position_m: [1, 1, 1], colour: red}\n",
        "colour",
        [],
    ),
    "obstacle_shape": ("name: s\nobstacles:\n  - {shape: cone, position_m: [1, 1, 1]}\n", "shape", ["box", "sphere"]),
    "obstacle_position_type": ("name: s\nobstacles:\n  - {shape: box, position_m: here}\n", "position_m", []),
    "obstacle_radius": (
        "name: s\nobstacles:\n  - {shape: sphere, radius_m: -1, position_m: [1, 1, 1]}\n",
        "radius_m",
        ["0.001", "5.0"],
    ),
    "motion_times": (
        "name: s\nobstacles:\n  - {shape: box, position_m: [1, 1, 1],\n"
        "     motion: {times_s: [1, 0], offsets_m: [[0, 0, 0], [0, 0, 0]]}}\n",
        "times_s",
        [],
    ),
    "split": ("name: s\nsplit: test\n", "split", ["train", "heldout"]),
    "q_start_type": ("name: s\nq_start_rad: [a, 0, 0, 0, 0, 0]\n", "q_start_rad", []),
    "q_start_nan": ("name: s\nq_start_rad: [.nan, 0, 0, 0, 0, 0]\n", "q_start_rad", ["finite"]),
    "q_start_out_of_range": ("name: s\nq_start_rad: [100, 0, 0, 0, 0, 0]\n", "q_start_rad", ["6.28"]),
    "q_start_low_above_high": (
        "name: s\nq_start_low_rad: [1, 0, 0, 0, 0, 0]\nq_start_high_rad: [0, 0, 0, 0, 0, 0]\n",
        "q_start_low_rad",
        [],
    ),
    "unknown_task": ("name: s\ntasks: [fly]\n", "tasks", ["setpoint", "circle"]),
}


@pytest.mark.parametrize("name", sorted(SCENARIO_CASES))
def test_bad_scenario_file_is_a_config_error_naming_file_and_key(closing, tmp_path, name):
    text, key, words = SCENARIO_CASES[name]
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        env = closing(NullSpaceEnv(scenario=str(path)))
        env.reset(seed=0)  # a config error must not wait until reset, but it must not pass reset either
    msg = str(info.value)
    assert str(path) in msg and key in msg, msg
    for w in words:
        assert w in msg, f"{w!r} missing from: {msg}"


# -- operator configs -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, kwargs, key, words",
    [
        ("repulsive", {"overrides": {"influence_m": 50.0}}, "influence_m", ["0.001", "5.0"]),
        ("repulsive", {"overrides": {"bogus": 1}}, "bogus", ["allowed keys"]),
        ("repulsive", {"overrides": {"nominal": "sideways"}}, "nominal", ["converged", "start"]),
        ("repulsive", {"overrides": {"filter_tau_s": "slow"}}, "filter_tau_s", ["number"]),
        ("repulsive", {"config": "no_such_preset"}, "no_such_preset", []),
        ("human_paper", {"config": {"delay_s": -1.0}}, "delay_s", ["0.0", "10.0"]),
        ("human_paper", {"overrides": {"max_effort": 2.0}}, "max_effort", ["0.0", "1.0"]),
        ("human_paper", {"overrides": {"tremor_std": None}}, "tremor_std", ["number"]),
    ],
)
def test_bad_operator_config_is_a_config_error(shared_env, name, kwargs, key, words):
    with pytest.raises(ConfigError) as info:
        make_operator(name, shared_env, **kwargs)
    msg = str(info.value)
    assert key in msg, msg
    for w in words:
        assert w in msg, f"{w!r} missing from: {msg}"


def test_bad_operator_yaml_file_names_the_file(shared_env, tmp_path):
    path = tmp_path / "repulsive.yaml"
    path.write_text("influence_m: 0.2\npush_speed_m_s: 99\n")
    with pytest.raises(ConfigError) as info:
        make_operator("repulsive", shared_env, config=str(path))
    msg = str(info.value)
    assert str(path) in msg and "push_speed_m_s" in msg and "10.0" in msg


@pytest.mark.parametrize("as_type", [str, Path], ids=["str", "Path"])
def test_paper_operator_reads_its_profile_file_from_a_path(shared_env, tmp_path, as_type):
    """``config`` is documented as a path; a str path must work like a Path."""
    path = tmp_path / "paper.yaml"
    path.write_text(preset_path("operators", "paper").read_text())
    op = make_operator("paper", shared_env, config=as_type(path))
    assert op.segments


def test_paper_operator_bad_profile_file_names_the_file_and_key(shared_env, tmp_path):
    path = tmp_path / "paper.yaml"
    path.write_text("task1:\n  - {start_s: 6.0, end_s: 13.0, ramp_s: 1.0, d_rad_s: [0, 0.3, -0.3, 0, 0]}\n")
    with pytest.raises(ConfigError) as info:
        make_operator("paper", shared_env, config=path)
    msg = str(info.value)
    assert str(path) in msg and "d_rad_s" in msg, msg


# -- reset options and env keywords ---------------------------------------------------------------------
@pytest.mark.parametrize(
    "options",
    [
        {"q_start_rad": [10.0] * 6},
        {"q_start_rad": [0.0, 0.0, 0.0, 0.0, 0.0, -7.0]},
        {"q_start_rad": "abc"},
        {"q_start_rad": [1 + 1j] * 6},
        {"q_start_rad": [0.0] * 5},
        {"q_start_rad": [np.nan] * 6},
        {"q_start_rad": None},
    ],
    ids=["above-limit", "below-limit", "str", "complex", "five", "nan", "None"],
)
def test_bad_start_pose_option_is_a_value_error_naming_the_option(closing, options):
    env = closing(NullSpaceEnv())
    with pytest.raises(ValueError, match="q_start_rad"):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("options", ["q_start_rad", [1, 2], 5], ids=["str", "list", "int"])
def test_non_mapping_reset_options_are_a_value_error(closing, options):
    env = closing(NullSpaceEnv())
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"physics_substeps": 1.5}, "physics_substeps"),
        ({"physics_substeps": True}, "physics_substeps"),
        ({"adaptation": "yes"}, "adaptation"),
        ({"sim_mode": "quantum"}, "sim_mode"),
        ({"scenario_split": "test"}, "scenario_split"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"fixed_camera": "front"}, "fixed_camera"),
    ],
)
def test_bad_env_keyword_is_a_value_error_naming_it(kwargs, word):
    with pytest.raises(ValueError, match=word):
        NullSpaceEnv(**kwargs).close()


def test_nested_keys_are_named_with_their_path():
    with pytest.raises(ConfigError, match=r"reward\.w_task"):
        NullSpaceEnv(env_config={"reward": {"w_task": -1.0}}).close()
    with pytest.raises(ConfigError, match=r"reward\.bogus") as info:
        NullSpaceEnv(env_config={"reward": {"bogus": 1.0}}).close()
    for f in dataclasses.fields(RewardConfig):
        assert f.name in str(info.value)  # the allowed keys are listed
    with pytest.raises(ConfigError, match=r"permissible_force_n\.hand"):
        NullSpaceEnv(safety={"permissible_force_n": {"hand": -5.0}}).close()
