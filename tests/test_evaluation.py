"""`run_evaluation`: rows, summary, seeds, resume after a kill, partial lines, argument checks, Ray = local."""

import json
import math
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import avnsi_gym  # noqa: F401 - registers the env IDs
from avnsi_gym.experiments.evaluate import (
    FILES,
    TRACK_ENV_ID,
    MissingDependencyError,
    bootstrap_ci,
    episode_seed,
    parse_operator_args,
    read_episodes,
    resolve_scenarios,
    run_evaluation,
    wilson_ci,
)
from avnsi_gym.safety.monitor import SafetyConfig, SafetyMonitor
from avnsi_gym.scene.scenarios import load_scenario, scenario_names

ENV = "avnsi_gym/NullSpaceReach-v0"
#: the shipped randomised scenarios in the split groups, in registry order
IN_SPLITS = [n for n in scenario_names() if load_scenario(n).randomised and load_scenario(n).in_splits]
OPS = ["none", "repulsive"]
GRID = dict(env_id=ENV, operators=OPS, scenarios=["split:heldout"], episodes=2, seed=0, max_steps=20, progress=False)
SUMMARY_KEYS = set(SafetyMonitor(SafetyConfig(), 1 / 30).summary())


def _run(out_dir, **overrides):
    return run_evaluation(out_dir=out_dir, **{**GRID, **overrides})


def _data_rows(path):
    try:
        text = path.read_text()
    except FileNotFoundError:
        return 0
    return max(sum(1 for line in text.splitlines(keepends=True) if line.endswith("\n")) - 1, 0)


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    out = tmp_path_factory.mktemp("baseline")
    return out, _run(out)


def test_tiny_grid_writes_rows_and_summary(baseline):
    out, result = baseline
    rows = read_episodes(out / FILES["episodes"])
    # split:heldout = the randomised shipped scenarios with in_splits (not clutter, moving_human), held-out split
    scenarios = set(IN_SPLITS)
    assert {"coworker_pick_place", "coworker_reach", "clutter_circle"} == scenarios
    keys = [(r["operator"], r["scenario"], r["split"], r["episode"]) for r in rows]
    assert sorted(keys) == sorted((o, s, "heldout", i) for o in OPS for s in scenarios for i in range(2))
    assert len(set(keys)) == len(keys) == 2 * len(OPS) * len(scenarios)
    for r in rows:
        assert SUMMARY_KEYS <= set(r), SUMMARY_KEYS - set(r)
        assert r["seed"] == episode_seed(0, r["scenario"], r["episode"])
        assert r["steps"] == 20 and r["env"] == (TRACK_ENV_ID if r["scenario"] == "clutter_circle" else ENV)
        assert r["avoidable"] is None  # no oracle label in this session's cache
    # every operator meets the same seeds
    seeds = {(r["scenario"], r["episode"]): set() for r in rows}
    for r in rows:
        seeds[(r["scenario"], r["episode"])].add(r["seed"])
    assert all(len(s) == 1 for s in seeds.values())

    table = {(r["operator"], r["scenario"]): r for r in result["rows"]}
    assert set(table) == {(o, s) for o in [*OPS, "oracle"] for s in [*scenarios, "split:heldout"]}
    for (op, sc), row in table.items():
        if op == "oracle":  # no labels: no episode, no rate
            assert row["episodes"] == 0 and row["collision_rate"] is None and row["collision_rate_ci"] is None
            continue
        assert row["episodes"] == (2 * len(scenarios) if sc == "split:heldout" else 2)
        mine = [r for r in rows if r["operator"] == op and (sc == "split:heldout" or r["scenario"] == sc)]
        assert row["task_error_rms_px"] == pytest.approx(np.mean([r["task_error_rms_px"] for r in mine]))
        k = sum(r["collision_count"] > 0 for r in mine)
        assert row["collision_rate"] == pytest.approx(k / len(mine)) and row["collision_rate_n"] == len(mine)
        assert row["collision_rate_ci"] == pytest.approx(wilson_ci(k, len(mine)))  # pooled rows pool the counts
        assert row["unsafe_contact_rate_n"] == len(mine)
        assert row["avoidable_collision_rate"] is None and row["avoidable_collision_rate_n"] == 0
        assert row["effort"] == pytest.approx(np.mean([r["effort_rad"] for r in mine]))
        for m in ("collision_rate", "min_clearance_m", "time_below_margin_s", "task_error_rms_px", "effort"):
            lo, hi = row[f"{m}_ci"]
            assert lo <= row[m] + 1e-12 and row[m] <= hi + 1e-12, (m, row)
    assert table[("none", "coworker_reach")]["effort"] == 0.0  # d = 0
    # the return column is the env's reward summed over the episode: one cell replayed by hand
    r0 = next(r for r in rows if r["operator"] == "none" and r["scenario"] == "coworker_reach" and r["episode"] == 1)
    env = gym.make(ENV, scenario="coworker_reach", scenario_split="heldout")
    env.reset(seed=r0["seed"])
    by_hand = sum(env.step(np.zeros(6, np.float32))[1] for _ in range(20))
    env.close()
    assert r0["episode_return"] == pytest.approx(by_hand, rel=1e-12) and by_hand < 0
    mine = [r["episode_return"] for r in rows if r["operator"] == "none" and r["scenario"] == "coworker_reach"]
    assert table[("none", "coworker_reach")]["episode_return"] == pytest.approx(np.mean(mine))
    assert table[("repulsive", "coworker_reach")]["effort"] > 0.0

    summary_csv = (out / FILES["summary_csv"]).read_text().splitlines()
    assert len(summary_csv) == 1 + len(result["rows"])
    assert "collision_rate_ci_lo" in summary_csv[0]
    md = (out / FILES["summary_md"]).read_text()
    assert "`split:heldout`" in md and "repulsive" in md
    assert "Wilson score interval" in md and "bootstrap CI" in md
    assert f"0 of {2 * len(scenarios)} episodes labelled" in md
    for key in ("collision_rate_figure", "min_clearance_figure", "task_error_figure"):
        assert (out / FILES[key]).read_bytes()[:4] == b"\x89PNG"
    stored = json.loads((out / FILES["arguments"]).read_text())
    assert stored["seed"] == 0 and stored["env_id"] == ENV and stored["max_steps"] == 20


def test_same_seed_same_table_other_seed_other_layouts(make_env, baseline, tmp_path):
    out, _ = baseline
    _run(tmp_path / "same")
    assert (tmp_path / "same" / FILES["episodes"]).read_bytes() == (out / FILES["episodes"]).read_bytes()

    _run(tmp_path / "other", seed=1, operators=["none"])
    a = {(r["scenario"], r["episode"]): r for r in read_episodes(out / FILES["episodes"]) if r["operator"] == "none"}
    b = {(r["scenario"], r["episode"]): r for r in read_episodes(tmp_path / "other" / FILES["episodes"])}
    assert a.keys() == b.keys()
    assert all(a[k]["seed"] != b[k]["seed"] for k in a)
    assert any(a[k]["task_error_rms_px"] != b[k]["task_error_rms_px"] for k in a)  # other cameras
    # the drawn layouts themselves differ
    env = make_env(ENV, scenario="coworker_reach", scenario_split="heldout")
    layouts = []
    for s in (a[("coworker_reach", 0)]["seed"], b[("coworker_reach", 0)]["seed"]):
        env.reset(seed=s)
        layouts.append([tuple(np.round(o.spec.position_m, 6)) for o in env.unwrapped.obstacles])
    assert layouts[0] != layouts[1]


def test_killed_run_resumes_every_episode_once(tmp_path):
    # episodes long enough (~0.2 s each) that the run is stopped in the middle
    grid = dict(GRID, scenarios=["clutter"], episodes=4, max_steps=120)
    reference = tmp_path / "reference"
    _run(reference, **grid)
    killed = tmp_path / "killed"
    args = {k: v for k, v in grid.items() if k != "progress"}
    code = textwrap.dedent(
        f"""
        from avnsi_gym.experiments.evaluate import run_evaluation
        run_evaluation(out_dir={str(killed)!r}, progress=False, **{args!r})
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    csv_path = killed / FILES["episodes"]
    deadline = time.monotonic() + 60
    try:
        while _data_rows(csv_path) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the run did not write 2 rows in 60 s"
            time.sleep(0.002)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    written = _data_rows(csv_path)
    assert 2 <= written < 8, f"killed after {written} of 8 episodes"
    result = _run(killed, **grid)
    assert result["episodes_skipped"] == written and result["episodes_run"] == 8 - written
    rows = read_episodes(csv_path)
    keys = [(r["operator"], r["scenario"], r["split"], r["episode"], r["seed"]) for r in rows]
    assert len(keys) == len(set(keys)) == 8
    # per-episode metrics (and the whole file, rewritten in canonical order) equal to the uninterrupted run
    assert rows == read_episodes(reference / FILES["episodes"])
    assert csv_path.read_bytes() == (reference / FILES["episodes"]).read_bytes()
    # a rerun of the complete grid runs nothing and changes nothing
    again = _run(killed, **grid)
    assert again["episodes_run"] == 0 and csv_path.read_bytes() == (reference / FILES["episodes"]).read_bytes()


def test_partial_last_line_is_dropped(baseline, tmp_path):
    out, _ = baseline
    work = tmp_path / "partial"
    shutil.copytree(out, work)
    csv_path = work / FILES["episodes"]
    lines = csv_path.read_text().splitlines(keepends=True)
    csv_path.write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])  # killed while writing the last row
    result = _run(work)
    assert result["dropped_partial_line"] is True
    assert result["episodes_run"] == 1
    assert csv_path.read_bytes() == (out / FILES["episodes"]).read_bytes()


@pytest.mark.parametrize("kind", ["binary", "binary_without_newline", "abc", "nan", "inf"])
def test_a_corrupt_episodes_file_is_refused_naming_file_and_line_and_left_untouched(baseline, tmp_path, kind):
    """A refused file is left byte for byte (no partial-line truncation first), and a corrupt metric cell is never
    silently dropped from a mean."""
    out, _ = baseline
    work = tmp_path / kind
    shutil.copytree(out, work)
    csv_path = work / FILES["episodes"]
    text = csv_path.read_text()
    if kind.startswith("binary"):
        data = text.encode()[:200] + bytes(range(128, 256)) * 10 + (b"\n" if kind == "binary" else b"") + b"tail"
    else:
        header, first, *rest = text.splitlines(keepends=True)
        column = header.split(",").index("min_clearance_m")
        cells = first.split(",")
        cells[column] = kind
        data = (header + ",".join(cells) + "".join(rest)).encode()
    csv_path.write_bytes(data)
    with pytest.raises(ValueError) as info:
        _run(work)
    assert str(csv_path) in str(info.value)
    if not kind.startswith("binary"):
        assert "line 2" in str(info.value) and "min_clearance_m" in str(info.value)
    assert csv_path.read_bytes() == data


def test_resume_with_other_arguments_is_refused(baseline, tmp_path):
    out, _ = baseline
    work = tmp_path / "other_args"
    shutil.copytree(out, work)
    before = (work / FILES["episodes"]).read_bytes()
    for change, word in (
        ({"seed": 1}, "seed"),
        ({"sim_mode": "dynamic"}, "sim_mode"),
        ({"max_steps": 21}, "max_steps"),
        ({"env_id": TRACK_ENV_ID}, "env_id"),
        ({"operator_kwargs": {"repulsive": {"overrides": {"influence_m": 0.2}}}}, "repulsive"),
    ):
        with pytest.raises(ValueError, match=word):
            _run(work, **change)
    assert (work / FILES["episodes"]).read_bytes() == before
    # more episodes extend the same table
    grown = _run(work, episodes=3)
    n = len(OPS) * len(IN_SPLITS)  # (operator, scenario) cells
    assert grown["episodes_run"] == n and grown["episodes_skipped"] == 2 * n
    assert all(r["episodes"] in (3, 3 * len(IN_SPLITS)) for r in grown["rows"] if r["operator"] != "oracle")


def test_ray_backend_matches_local(tmp_path):
    pytest.importorskip("ray")
    grid = dict(GRID, scenarios=["clutter"], workers=2)
    _run(tmp_path / "local", **grid)
    _run(tmp_path / "ray", backend="ray", **grid)
    local = read_episodes(tmp_path / "local" / FILES["episodes"])
    ray = read_episodes(tmp_path / "ray" / FILES["episodes"])
    assert len(local) == 4
    assert local == ray


def test_bootstrap_ci():
    assert bootstrap_ci([0.0] * 20) == [0.0, 0.0]
    assert bootstrap_ci([3.5] * 7) == [3.5, 3.5]
    assert bootstrap_ci([False] * 5) == [0.0, 0.0]
    assert bootstrap_ci([2.0]) == [2.0, 2.0]
    assert bootstrap_ci([]) is None and bootstrap_ci([None, math.nan]) is None
    x = np.random.default_rng(1).normal(1.0, 0.5, 30)
    lo, hi = bootstrap_ci(x)
    assert lo < x.mean() < hi and bootstrap_ci(x) == [lo, hi]  # fixed Generator seed
    lo, hi = bootstrap_ci([0] * 19 + [1])  # a rare event: finite, contains the mean
    assert 0.0 <= lo <= 0.05 <= hi <= 1.0
    y = np.concatenate([x, [50.0, 60.0]])  # outliers move the mean's interval, hardly the median's
    mlo, mhi = bootstrap_ci(y, statistic=np.median)
    assert mlo <= np.median(y) <= mhi < 2.0 < bootstrap_ci(y)[1]


def test_wilson_intervals_of_rates():
    """Against the closed form (Wilson 1927): (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)."""
    from avnsi_gym.experiments.evaluate.summary import MetricSummary, format_table, summary_row

    assert wilson_ci(0, 50) == pytest.approx([0.0, 0.0713476], abs=1e-6)  # never [0, 0]
    assert wilson_ci(50, 50) == pytest.approx([0.9286524, 1.0], abs=1e-6)
    assert wilson_ci(7, 20) == pytest.approx([0.1811918, 0.5671457], abs=1e-6)
    z = 1.959963984540054
    for k, n in ((0, 50), (7, 20), (3, 4)):
        p = k / n
        mid, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert wilson_ci(k, n) == pytest.approx([(mid - half) / (1 + z * z / n), (mid + half) / (1 + z * z / n)])
    assert wilson_ci(0, 0) is None
    with pytest.raises(ValueError):
        wilson_ci(3, 2)
    # in a summary: 0 of 50 collisions print [0.000, 0.071]; a mean keeps its bootstrap CI
    rows = [{"collision_count": 0, "unsafe_contact": False, "min_clearance_m": 0.1 + 0.001 * i} for i in range(50)]
    row = summary_row("none", "s", "heldout", ENV, rows)
    assert row.metrics["collision_rate"] == MetricSummary(0.0, pytest.approx((0.0, 0.0713476), abs=1e-6), 50)
    assert row.metrics["min_clearance_m"].ci == pytest.approx(tuple(bootstrap_ci([r["min_clearance_m"] for r in rows])))
    table = format_table([row], ["collision_rate", "unsafe_contact_rate", "min_clearance_m"])
    assert "0.000 [0.000, 0.071] (0/50)" in table
    assert row.metrics["max_pfl_speed_ratio"].mean is None  # a column the rows do not have: an empty cell


def _label(collided, avoidable, margin=None):
    return {"none_collided": collided, "first_contact_s": 9.0 if collided else None, "assessed": avoidable is not None,
            "avoidable": avoidable, "geometry": "capsule" if avoidable and collided else None,
            "oracle_margin_m": margin, "path_clearance_m": margin, "path_sim_clearance_m": margin, "r_drift_m": None,
            "moving_r": False, "speed_limit_rad_s": 1.2, "time_s": 1.0}  # fmt: skip


def test_cached_oracle_labels_join_the_episodes_and_the_summary(tmp_path):
    """Labels in the cache (here made by hand) fill episodes.csv's avoidable, the collision rate on the avoidable
    episodes and the oracle row; episodes without a label stay empty."""
    from avnsi_gym.experiments.bound import BoundSettings, LabelCache, grid_jobs, key_of

    cache = LabelCache(tmp_path / "cache")
    units, _ = resolve_scenarios(["clutter"], ENV)
    jobs = grid_jobs(units, 3, 0, BoundSettings())
    for job, label in zip(jobs, [_label(False, True), _label(True, False, -0.1)], strict=False):  # episode 2: none
        cache.put(key_of(job.identity), job.identity, label)
    r = _run(tmp_path / "ev", scenarios=["clutter"], episodes=3, bound_cache=tmp_path / "cache")
    assert r["labelled"] == 2
    rows = read_episodes(tmp_path / "ev" / FILES["episodes"])
    assert [row["avoidable"] for row in rows] == [True, False, None] * 2
    table = {row["operator"]: row for row in r["rows"]}
    for op in OPS:
        assert table[op]["avoidable_collision_rate_n"] == 1 and table[op]["collision_rate_n"] == 3
    oracle = table["oracle"]
    assert oracle["episodes"] == 2 and oracle["collision_rate"] == 0.5 and oracle["collision_rate_n"] == 2
    assert oracle["collision_rate_ci"] == pytest.approx(wilson_ci(1, 2)) and oracle["min_clearance_m"] is None
    md = (tmp_path / "ev" / FILES["summary_md"]).read_text()
    assert "2 of 3 episodes labelled" in md and "--bound` computes the missing" in md
    assert "| oracle | `clutter` | train | 2 | 0.500 [0.095, 0.905] (1/2) |" in md


def test_evaluate_with_bound_computes_the_missing_labels(tmp_path):
    own = tmp_path / "nothing.yaml"
    own.write_text("name: nothing\ntasks: [setpoint]\n")
    r = _run(tmp_path / "ev", operators=["none"], scenarios=[str(own)], episodes=1, bound=True,
             bound_cache=tmp_path / "cache")  # fmt: skip
    assert r["labelled"] == 1 and len(list((tmp_path / "cache").rglob("*.json"))) == 1
    (row,) = read_episodes(tmp_path / "ev" / FILES["episodes"])
    assert row["avoidable"] is True  # nothing to collide with
    again = _run(tmp_path / "ev", operators=["none"], scenarios=[str(own)], episodes=1, bound_cache=tmp_path / "cache")
    assert again["labelled"] == 1 and again["episodes_run"] == 0


def test_bad_names_raise_before_any_episode(tmp_path):
    out = tmp_path / "bad"
    cases = (
        ({"operators": ["none", "nobody"]}, "unknown operator 'nobody'"),
        ({"operators": ["keyboard"]}, "interactive"),
        ({"scenarios": ["clutter", "nowhere"]}, "unknown scenario 'nowhere'"),
        ({"scenarios": ["split:test"]}, "unknown scenario group"),
        ({"scenarios": [str(tmp_path / "missing.yaml")]}, "not found"),
        ({"operator_kwargs": {"repulsive": {"no_such_kwarg": 1}}}, "cannot be built"),
        ({"operator_kwargs": {"paper": {}}}, "not evaluated"),
        ({"backend": "slurm"}, "unknown backend"),
        ({"env_id": "avnsi_gym/Nothing-v0"}, "unknown env"),
    )
    for change, message in cases:
        with pytest.raises(ValueError, match=message) as exc:
            _run(out, **change)
        assert "\n" not in str(exc.value)
    assert not (out / FILES["episodes"]).exists()


def test_ray_missing_names_the_extra(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(MissingDependencyError, match=r'pip install "avnsi-gym\[ray\]"'):
        _run(tmp_path / "noray", backend="ray")
    assert not (tmp_path / "noray" / FILES["episodes"]).exists()


def test_scenario_arguments(tmp_path):
    own = tmp_path / "my_circle.yaml"
    own.write_text("name: my_circle\ntasks: [circle]\n")
    units, groups = resolve_scenarios(["split:train", "paper_task1_coworker", "paper_task2_toolbox", str(own)], ENV)
    by = {u.key: u for u in units}
    # the randomised scenarios: a drawn layout, path or person
    assert groups == {"split:train": [(name, "train") for name in IN_SPLITS]}  # not clutter, moving_human
    assert by[("paper_task1_coworker", "fixed")].env_id == ENV
    assert by[("paper_task2_toolbox", "fixed")].env_id == TRACK_ENV_ID  # tasks: [circle] -> the circle env
    mine = by[(str(own), "fixed")]
    assert mine.env_id == TRACK_ENV_ID and mine.sha256 and mine.source.name == "my_circle"
    assert episode_seed(0, "clutter", 0) == episode_seed(0, "clutter", 0) != episode_seed(0, "clutter", 1)
    assert parse_operator_args(['repulsive.overrides={"influence_m": 0.2}', "paper.profile=task1"]) == {
        "repulsive": {"overrides": {"influence_m": 0.2}},
        "paper": {"profile": "task1"},
    }


def test_concurrent_evaluation_in_one_folder_is_refused(tmp_path):
    fcntl = pytest.importorskip("fcntl")
    out = tmp_path / "locked"
    out.mkdir()
    with open(out / ".evaluation.lock", "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        with pytest.raises(ValueError, match="another evaluation"):
            _run(out)


def test_evaluate_cli_json_last_line_and_bad_name(tmp_path):
    import subprocess
    import sys

    cmd = [
        sys.executable,
        "-m",
        "avnsi_gym.cli",
        "evaluate",
        "--operators",
        "none,repulsive",
        "--scenarios",
        "clutter",
        "--episodes",
        "1",
        "--max-steps",
        "20",
        "--out",
        str(tmp_path / "ev"),
        "--json",
        "--no-progress",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads(proc.stdout.strip().splitlines()[-1])["rows"]
    assert {r["operator"] for r in rows} == {"none", "repulsive", "oracle"}
    for r in rows:
        for key in (
            "scenario",
            "episodes",
            "collision_rate",
            "min_clearance_m",
            "time_below_margin_s",
            "task_error_rms_px",
            "effort",
            "collision_rate_ci",
        ):
            assert key in r, key
    bad = subprocess.run(cmd[:5] + ["telepathy"] + cmd[6:], capture_output=True, text=True, timeout=300)
    assert bad.returncode != 0
    assert len(bad.stderr.strip().splitlines()) == 1 and "telepathy" in bad.stderr


def test_a_scenario_file_gets_the_same_episodes_however_its_path_is_spelled(tmp_path, monkeypatch):
    """Seeds derive from the file's content: copy.yaml, ./copy.yaml and the absolute path meet the same layouts."""
    import os

    text = (Path(avnsi_gym.__file__).parents[1] / "configs" / "scenarios" / "clutter.yaml").read_text()
    (tmp_path / "copy.yaml").write_text(text)
    (tmp_path / "renamed.yaml").write_text(text)
    monkeypatch.chdir(tmp_path)
    spellings = ["copy.yaml", f".{os.sep}copy.yaml", str(tmp_path / "copy.yaml"), "renamed.yaml"]
    units = [resolve_scenarios([s], ENV)[0][0] for s in spellings]
    assert len({u.seed_key for u in units}) == 1 and units[0].seed_key.startswith("sha256:")
    results = []
    for k, spelling in enumerate(spellings[:3]):
        run = run_evaluation(
            ENV, ["none"], [spelling], episodes=2, seed=0, out_dir=tmp_path / f"out{k}", max_steps=5, progress=False
        )
        rows = read_episodes(tmp_path / f"out{k}" / "episodes.csv")
        results.append([(r["seed"], r["min_clearance_m"]) for r in rows])
        assert run["episodes_run"] == 2
    assert results[0] == results[1] == results[2]
    (tmp_path / "copy.yaml").write_text(text + "\n# edited\n")
    assert resolve_scenarios(["copy.yaml"], ENV)[0][0].seed_key != units[0].seed_key  # new content, new episodes


def test_a_shipped_scenario_at_a_named_split():
    (unit,), groups = resolve_scenarios(["moving_human@heldout"], ENV)
    assert (unit.label, unit.split, unit.scenario_split) == ("moving_human", "heldout", "heldout") and not groups
    assert unit.seed_key == "moving_human"  # the same episodes as in a split group
    for bad, words in (
        ("moving_human@test", "unknown split 'test'"),
        ("nowhere@heldout", "unknown scenario 'nowhere'"),
        ("empty@heldout", "is fixed"),
    ):
        with pytest.raises(ValueError, match=words):
            resolve_scenarios([bad], ENV)
