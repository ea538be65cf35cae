"""`avnsi-gym bound`: the oracle tracks, one searched episode, the label cache, reruns, corrupt files, bad input."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

import avnsi_gym  # noqa: F401 - registers the env IDs
from avnsi_gym.cli import main
from avnsi_gym.experiments.bound import (
    BOUND_VERSION,
    BoundCacheWarning,
    BoundSettings,
    LabelCache,
    format_summary,
    grid_jobs,
    key_of,
    label_episode,
    label_identity,
    oracle_tracks,
    replay_none,
    run_bound,
)
from avnsi_gym.experiments.bound import runner as bound_runner
from avnsi_gym.experiments.evaluate import DEFAULT_ENV_ID, episode_seed, resolve_scenarios
from avnsi_gym.scene.scenarios import ObstacleInstance, ObstacleSpec

#: a small search: enough for a label, fast enough for a test
FAST = BoundSettings(n_directions=100, margins_m=(0.06, 0.0, -0.1))
#: a sphere that sweeps through the arm's base column at 4-8 s: `none` collides whatever the camera
SWEEP = textwrap.dedent(
    """\
    name: sweep_through_the_arm
    tasks: [setpoint]
    obstacles:
      - {name: ball, shape: sphere, radius_m: 0.08, position_m: [0.7, 0.0, 0.35],
         motion: {times_s: [4.0, 8.0], offsets_m: [[0, 0, 0], [-1.4, 0, 0]]}}
    """
)
EMPTY = "name: nothing_here\ntasks: [setpoint]\n"


def _unit(path):
    (unit,), _ = resolve_scenarios([str(path)], DEFAULT_ENV_ID)
    return unit


def _labels(result):
    """The labels without what differs between two computations of the same label (the wall time)."""
    return [{k: v for k, v in r.items() if k not in ("time_s", "cached")} for r in result["labels"]]


# -- the oracle tracks -----------------------------------------------------------------------------------------------


class _Turning:
    """A capsule turning about z at 1 rad/s about a centre moving at (1, 0, 0) m/s (like a co-worker's forearm)."""

    moving = True

    def capsule_m(self, t_s: float):
        return np.array([t_s, 0.0, 0.5]), 0.1 * np.array([np.cos(t_s), np.sin(t_s), 0.0]), 0.04


def test_oracle_tracks_are_the_true_capsules_also_of_turning_parts():
    spec = ObstacleSpec(name="f", shape="capsule", position_m=[0, 0, 0], radius_m=0.05, length_m=0.2,
                        orientation_rpy_rad=[np.pi / 2, 0.0, 0.0])  # fmt: skip
    ts = 0.2 + 0.1 * np.arange(8)
    still, turning = oracle_tracks([ObstacleInstance(spec), _Turning()], ts)
    np.testing.assert_allclose(0.5 * (still.a_m + still.b_m), 0.0, atol=1e-12)
    np.testing.assert_allclose(still.b_m - still.a_m, np.broadcast_to([0.0, -0.2, 0.0], (8, 3)), atol=1e-12)
    assert still.radius_m == 0.05
    np.testing.assert_allclose(0.5 * (turning.a_m + turning.b_m), np.stack([ts, 0 * ts, 0.5 + 0 * ts], 1))
    axis = np.stack([np.cos(ts), np.sin(ts), 0 * ts], 1)
    np.testing.assert_allclose(turning.b_m - turning.a_m, 0.2 * axis, atol=1e-12)  # the axis turns with the part
    assert turning.radius_m == 0.04


# -- one episode -------------------------------------------------------------------------------------------------


def test_a_moving_obstacle_through_the_converged_arm_gets_a_label(tmp_path):
    path = tmp_path / "sweep.yaml"
    path.write_text(SWEEP)
    r = run_bound([str(path)], 1, 0, settings=FAST, cache_dir=tmp_path / "cache", progress=False)
    (label,) = r["labels"]
    assert label["none_collided"] and label["assessed"] and 2.5 < label["first_contact_s"] < 8.0
    assert isinstance(label["avoidable"], bool) and label["r_drift_m"] < 0.01 and label["moving_r"] is False
    assert label["oracle_margin_m"] is None or label["oracle_margin_m"] in FAST.margins_m
    # avoidable: a path whose joint-space interpolation the env's own geometry finds clear at every tick
    assert label["avoidable"] == (label["path_sim_clearance_m"] is not None and label["path_sim_clearance_m"] >= 0)
    assert (label["geometry"] in ("capsule", "pybullet")) == (label["path_sim_clearance_m"] is not None)
    assert label["speed_limit_rad_s"] == pytest.approx(6**0.5 * 0.5)  # sqrt(6) d_max / c_d
    assert label["seed"] == episode_seed(0, _unit(path).seed_key, 0)
    (s,) = r["summary"]
    assert s["none_collides"] == s["assessed"] == 1 and s["oracle_avoids"] == int(label["avoidable"])
    assert (tmp_path / "cache").is_dir() and r["cache"]["misses"] == 1


def test_an_obstacle_on_the_flange_point_is_not_avoidable(make_env):
    """The image task holds r: a ball that settles on r touches every posture of r."""
    seed = 3
    env = make_env(scenario={"name": "empty", "tasks": ["setpoint"]}, sim_mode="kinematic")
    rec = replay_none(env, seed)
    k = int(np.searchsorted(rec.t_s, 3.0))
    r = rec.r_m[k]
    assert np.abs(rec.r_m[k:] - r).max() < 0.01  # converged: r stays put
    ball = {"name": "ball", "shape": "sphere", "radius_m": 0.12, "position_m": r.tolist(),
            "motion": {"times_s": [0.0, 4.0, 5.0], "offsets_m": [[0, 0, 0.8], [0, 0, 0.8], [0, 0, 0]]}}  # fmt: skip
    env = make_env(scenario={"name": "on_r", "tasks": ["setpoint"], "obstacles": [ball]}, sim_mode="kinematic")
    label = label_episode(env, seed, FAST)
    assert label["none_collided"] and label["assessed"] and label["first_contact_s"] > 2.5
    assert label["avoidable"] is False and label["oracle_margin_m"] is None
    assert label["geometry"] is None and label["path_sim_clearance_m"] is None  # not even with PyBullet's geometry


def test_a_ball_on_the_circle_is_searched_along_the_moving_flange_point(make_env):
    """Task 2's circle moves r by about 0.25 m: the search follows `none`'s r(t) (moving_r) and its path, replayed
    at every tick in PyBullet's geometry, clears the ball the wrist runs into at about 13 s."""
    ball = {"name": "ball", "shape": "sphere", "radius_m": 0.04, "position_m": [-0.573, 0.467, 0.448]}
    env = make_env("avnsi_gym/NullSpaceTrack-v0", scenario={"name": "ball_on_the_circle", "tasks": ["circle"],
                   "obstacles": [ball]}, sim_mode="kinematic")  # fmt: skip
    label = label_episode(env, 2883409250, FAST)
    assert label["none_collided"] and label["assessed"] and 10.0 < label["first_contact_s"] < 16.0
    assert label["moving_r"] is True and label["r_drift_m"] > 0.1
    assert label["avoidable"] and label["geometry"] == "capsule" and label["path_sim_clearance_m"] >= 0.0


def test_a_contact_before_start_s_is_not_assessed(tmp_path):
    """The ball passes the base column at about 1 s, before the image task has converged: no label either way."""
    path = tmp_path / "early.yaml"
    path.write_text(SWEEP.replace("[4.0, 8.0]", "[0.5, 2.0]"))
    r = run_bound([str(path)], 1, 0, settings=FAST, cache_dir=tmp_path / "cache", progress=False)
    (label,) = r["labels"]
    assert label["none_collided"] and label["first_contact_s"] < 2.5
    assert label["assessed"] is False and label["avoidable"] is None and label["oracle_margin_m"] is None
    (s,) = r["summary"]
    assert s["none_collides"] == s["not_assessed"] == 1 and s["assessed"] == 0 and s["avoidable_fraction"] is None
    assert "1 touch before start_s" in format_summary(s)


def test_a_held_out_moving_human_episode_has_the_path_the_former_time_floor_found():
    """Held-out moving_human episode 4 at the full search: `none` collides, the best margin is 0.06 m (as
    tools/time_floor.py --any-start found it from the replayed positions; the capsules are now the exact ones)."""
    (unit,), _ = resolve_scenarios(["moving_human@heldout"], DEFAULT_ENV_ID)
    job = grid_jobs([unit], 5, 0, BoundSettings())[4]
    label = bound_runner.run_bound_job(job)
    assert label["none_collided"] and label["avoidable"] and label["oracle_margin_m"] == 0.06
    assert label["r_drift_m"] < 0.01


# -- the cache -----------------------------------------------------------------------------------------------------


def test_the_cache_key_follows_what_the_label_depends_on(tmp_path, monkeypatch):
    a = tmp_path / "a.yaml"
    a.write_text(SWEEP)
    (tmp_path / "b.yaml").write_text(SWEEP)
    monkeypatch.chdir(tmp_path)
    unit = _unit(a)
    key = key_of(label_identity(unit, 7, BoundSettings()))
    # not: how the file is spelled or named, the worker count, the output folder (none of them is in the identity)
    for spelling in ("a.yaml", "./a.yaml", "b.yaml"):
        assert key_of(label_identity(_unit(spelling), 7, BoundSettings())) == key
    # yes: the scenario's content, the seed, every setting
    (tmp_path / "c.yaml").write_text(SWEEP.replace("0.08", "0.09"))
    changed = [
        label_identity(_unit("c.yaml"), 7, BoundSettings()),
        label_identity(unit, 8, BoundSettings()),
        label_identity(unit, 7, BoundSettings(start_s=3.0)),
        label_identity(unit, 7, BoundSettings(speed_factor=1.0)),
        label_identity(unit, 7, BoundSettings(n_directions=1000)),
        label_identity(unit, 7, BoundSettings(margins_m=(0.0, -0.1))),
        {**label_identity(unit, 7, BoundSettings()), "env_id": "avnsi_gym/NullSpaceTrack-v0"},
        {**label_identity(unit, 7, BoundSettings()), "version": BOUND_VERSION + 1},
    ]
    keys = [key_of(i) for i in changed]
    assert key not in keys and len(set(keys)) == len(keys)
    # a shipped scenario's splits are different labels; its key is stable
    mh, _ = resolve_scenarios(["moving_human@train", "moving_human@heldout"], DEFAULT_ENV_ID)
    assert len({key_of(label_identity(u, 7, BoundSettings())) for u in mh}) == 2
    assert key_of(label_identity(mh[0], 7, BoundSettings())) == key_of(label_identity(mh[0], 7, BoundSettings()))


def test_the_code_identity_follows_the_episode_code_and_not_the_reporting_code(tmp_path):
    import shutil
    from pathlib import Path

    from avnsi_gym.experiments.bound.cache import LABEL_INDEPENDENT_PRESETS, LABEL_INDEPENDENT_SOURCES, sources_identity
    from avnsi_gym.resources import configs_dir

    package, configs = tmp_path / "avnsi_gym", tmp_path / "configs"
    shutil.copytree(Path(avnsi_gym.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(configs_dir(), configs)
    for s in LABEL_INDEPENDENT_SOURCES:  # the exclusions name files that exist (no stale entry hides a typo)
        assert (package / s).exists(), s
    for s in LABEL_INDEPENDENT_PRESETS:
        assert (configs / s).exists(), s
    base = sources_identity(package, configs)
    unchanged = ("experiments/evaluate/summary.py", "cli.py", "operators/policy.py")
    for root, rel in [(package, u) for u in unchanged] + [(configs, "train/ppo.yaml")]:
        with open(root / rel, "a") as fh:
            fh.write("\n# a comment\n")
    assert sources_identity(package, configs) == base  # reporting, training, operators never searched: labels stay
    for root, rel in (
        (package, "scene/coworker.py"),
        (package, "operators/planning.py"),
        (package, "operators/scripted.py"),  # `none`, whose collision the label is about
        (package, "experiments/bound/search.py"),
        (package, "experiments/evaluate/grid.py"),  # the episode seeds
        (configs, "scenarios/clutter_circle.yaml"),
    ):
        before = sources_identity(package, configs)
        with open(root / rel, "a") as fh:
            fh.write("\n# a comment\n")
        assert sources_identity(package, configs) != before, rel


def test_a_rerun_is_all_cache_hits_and_a_corrupt_file_is_recomputed(tmp_path, monkeypatch):
    path = tmp_path / "empty.yaml"
    path.write_text(EMPTY)
    cache_dir = tmp_path / "cache"
    kw = dict(settings=FAST, cache_dir=cache_dir, progress=False)
    first = run_bound([str(path)], 2, 0, out_dir=tmp_path / "out", **kw)
    assert first["cache"] == {"folder": str(cache_dir), "hits": 0, "misses": 2, "corrupt": 0}
    assert [r["none_collided"] for r in first["labels"]] == [False, False]
    assert all(r["avoidable"] is True and r["oracle_margin_m"] is None for r in first["labels"])

    def no_search(job):
        raise AssertionError("a cached label was searched again")

    monkeypatch.setattr(bound_runner, "run_bound_job", no_search)
    again = run_bound([str(path)], 2, 0, out_dir=tmp_path / "out", **kw)
    assert again["cache"]["hits"] == 2 and again["cache"]["misses"] == 0
    assert again["labels"] == [{**r, "cached": True} for r in first["labels"]]  # identical, wall times included
    saved = json.loads((tmp_path / "out" / "bound.json").read_text())
    assert saved["labels"] == again["labels"] and (tmp_path / "out" / "bound.csv").read_text().count("\n") == 3
    monkeypatch.undo()

    files = sorted(cache_dir.rglob("*.json"))
    assert len(files) == 2
    for bad in ("{not json", json.dumps({"key": files[0].stem, "label": {"avoidable": True}}), ""):
        files[0].write_text(bad)
        with pytest.warns(BoundCacheWarning, match=str(files[0].name)):
            fixed = run_bound([str(path)], 2, 0, **kw)
        assert fixed["cache"]["hits"] == 1 and fixed["cache"]["misses"] == 1 and fixed["cache"]["corrupt"] == 1
        assert _labels(fixed) == _labels(first)
        assert json.loads(files[0].read_text())["label"]["none_collided"] is False  # rewritten whole


def test_the_cache_refuses_a_file_of_other_settings_and_a_bad_label(tmp_path):
    (tmp_path / "e.yaml").write_text(EMPTY)
    unit = _unit(tmp_path / "e.yaml")
    cache = LabelCache(tmp_path / "cache")
    identity = label_identity(unit, 1, FAST)
    key = key_of(identity)
    label = {"none_collided": False, "first_contact_s": None, "assessed": True, "avoidable": True, "geometry": None,
             "oracle_margin_m": None, "path_clearance_m": None, "path_sim_clearance_m": None, "r_drift_m": None,
             "moving_r": None, "speed_limit_rad_s": 1.2, "time_s": 0.5}  # fmt: skip
    cache.put(key, identity, label)
    assert cache.get(key, identity) == label
    with pytest.warns(BoundCacheWarning, match="other settings"):
        assert cache.get(key, label_identity(unit, 2, FAST)) is None
    with pytest.raises(ValueError, match="not assessed"):
        cache.put(key, identity, {**label, "avoidable": None})
    with pytest.raises(ValueError, match="time_s"):
        cache.put(key, identity, {**label, "time_s": float("nan")})


# -- bad input -------------------------------------------------------------------------------------------------------


def test_bad_input_is_a_clear_error(tmp_path, capsys):
    for args, words in (
        ((["nowhere"], 1, 0), "unknown scenario 'nowhere'"),
        ((["clutter"], 0, 0), "episodes must be a positive integer"),
        ((["clutter"], 1, -1), "seed must be a non-negative integer"),
    ):
        with pytest.raises(ValueError, match=words):
            run_bound(*args, cache_dir=tmp_path, progress=False)
    with pytest.raises(ValueError, match="start_s"):
        run_bound(["clutter"], 1, 0, settings=BoundSettings(start_s=100.0), cache_dir=tmp_path, progress=False)
    with pytest.raises(ValueError, match="whole multiple of the env's control tick"):  # 0.25 s is 7.5 ticks of 30 Hz
        run_bound(["clutter"], 1, 0, settings=BoundSettings(step_s=0.25), cache_dir=tmp_path, progress=False)
    for bad in (dict(start_s=-1.0), dict(step_s=0.25, sample_s=0.1), dict(sample_s=0.0), dict(n_directions=0),
                dict(margins_m=(0.0, 0.1)), dict(exact_geometry=1)):  # fmt: skip
        with pytest.raises(ValueError):
            BoundSettings(**bad)
    for argv, words in (
        (["--episodes", "0"], "--episodes must be positive"),
        (["--scenarios", "nowhere", "--episodes", "1"], "unknown scenario 'nowhere'"),
    ):
        assert main(["bound", "--out", str(tmp_path / "out"), "--no-progress", *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("avnsi-gym bound: error:") and words in err and "\n" not in err
    assert list(tmp_path.rglob("*.json")) == []  # nothing searched, nothing written


def test_the_command_prints_a_line_per_scenario_and_the_cache(tmp_path, capsys):
    path = tmp_path / "empty.yaml"
    path.write_text(EMPTY)
    argv = ["bound", "--scenarios", str(path), "--episodes", "1", "--out", str(tmp_path / "out")]
    argv += ["--cache", str(tmp_path / "cache"), "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert f"{path} (fixed): 1 episodes, `none` collides in 0" in out and "0 hits, 1 searched" in out
    assert main(argv) == 0 and "1 hits, 0 searched" in capsys.readouterr().out
