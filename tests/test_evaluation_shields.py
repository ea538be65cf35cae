"""`run_evaluation(shields=...)`: the shield axis. Without it the files keep their columns; with it every operator meets
the same episodes under each shield, shield `none` is the grid without the axis, the shield's metrics summarise the
episodes, the oracle row stays one per scenario, bad names and a changed axis are refused."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

import avnsi_gym  # noqa: F401 - registers the env IDs
from avnsi_gym.experiments.evaluate import FILES, METRICS, read_episodes, run_evaluation
from avnsi_gym.experiments.evaluate.summary import SHIELD_METRICS

ENV = "avnsi_gym/NullSpaceReach-v0"
#: coworker_reach held-out: the co-worker stands within the SSM's 0.67 m static floor from the start, so `ssm` stops
#: the arm; 20 ticks of one episode keep the test short
GRID = dict(env_id=ENV, operators=["none"], scenarios=["coworker_reach@heldout"], episodes=1, seed=0, max_steps=20,
            progress=False)  # fmt: skip
#: summary.csv's header of a grid without the shield axis: no shield column, none of the shield's metrics
PLAIN_SUMMARY_HEADER = (
    "operator,scenario,split,env,episodes,collision_rate,collision_rate_ci_lo,collision_rate_ci_hi,collision_rate_n,"
    "avoidable_collision_rate,avoidable_collision_rate_ci_lo,avoidable_collision_rate_ci_hi,avoidable_collision_rate_n,"
    "unsafe_contact_rate,unsafe_contact_rate_ci_lo,unsafe_contact_rate_ci_hi,unsafe_contact_rate_n,min_clearance_m,"
    "min_clearance_m_ci_lo,min_clearance_m_ci_hi,time_below_margin_s,time_below_margin_s_ci_lo,"
    "time_below_margin_s_ci_hi,ssm_violation_time_s,ssm_violation_time_s_ci_lo,ssm_violation_time_s_ci_hi,"
    "max_pfl_speed_ratio,max_pfl_speed_ratio_ci_lo,max_pfl_speed_ratio_ci_hi,task_error_rms_px,task_error_rms_px_ci_lo,"
    "task_error_rms_px_ci_hi,task_error_rms_after_convergence_px,task_error_rms_after_convergence_px_ci_lo,"
    "task_error_rms_after_convergence_px_ci_hi,task_error_rms_after_convergence_px_n,effort,effort_ci_lo,"
    "effort_ci_hi,joint_travel_rad,joint_travel_rad_ci_lo,joint_travel_rad_ci_hi,episode_return,episode_return_ci_lo,"
    "episode_return_ci_hi"
)


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    out = tmp_path_factory.mktemp("plain")
    return out, run_evaluation(out_dir=out, **GRID)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("swept")
    return out, run_evaluation(out_dir=out, shields=["none", "ssm"], **GRID)


def test_without_shields_the_files_have_no_shield_columns(plain):
    out, result = plain
    assert (out / FILES["summary_csv"]).read_text().splitlines()[0] == PLAIN_SUMMARY_HEADER
    assert "shield" not in (out / FILES["episodes"]).read_text().splitlines()[0].split(",")
    assert "shields" not in json.loads((out / FILES["arguments"]).read_text())
    assert "shield" not in (out / FILES["summary_md"]).read_text().splitlines()[-1]
    assert not (out / FILES["shield_figure"]).exists() and "shield_figure" not in result["files"]
    assert all("shield" not in row and set(SHIELD_METRICS).isdisjoint(row) for row in result["rows"])


def test_each_shield_meets_the_same_episodes_and_none_is_the_grid_without_the_axis(plain, swept):
    (plain_out, plain_result), (out, result) = plain, swept
    rows = read_episodes(out / FILES["episodes"])
    assert list(rows[0])[:3] == ["operator", "shield", "scenario"]
    assert [(r["shield"], r["episode"]) for r in rows] == [("none", 0), ("ssm", 0)]
    assert len({r["seed"] for r in rows}) == 1  # the same layout and camera under each shield
    (before,) = read_episodes(plain_out / FILES["episodes"])
    none, ssm = rows
    assert {k: v for k, v in none.items() if k != "shield"} == before  # shield "none": the env without a shield
    assert none["shield_intervention_s"] == 0.0 and none["protective_stop_s"] == 0.0
    assert ssm["protective_stop_s"] == pytest.approx(20 / 30) and ssm["effort_rad"] == 0.0
    assert ssm["converged"] is False and ssm["first_convergence_s"] is None  # the stopped arm does not converge
    assert ssm["task_error_rms_px"] > none["task_error_rms_px"]  # the task's cost of the stop

    table = {(r["operator"], r.get("shield")): r for r in result["rows"]}
    assert set(table) == {("none", "none"), ("none", "ssm"), ("oracle", None)}  # the oracle once, shield-free
    plain_row = next(r for r in plain_result["rows"] if r["operator"] == "none")
    for m in METRICS:  # shield none's summary is the summary without the axis
        assert table[("none", "none")][m] == plain_row[m], m
    assert table[("none", "ssm")]["shield_intervention_s"] == pytest.approx(ssm["shield_intervention_s"])
    assert table[("none", "ssm")]["convergence_rate"] == 0.0 and table[("none", "none")]["convergence_rate_n"] == 1
    assert table[("none", "ssm")]["first_convergence_s"] is None


def test_summary_csv_and_md_have_a_shield_column_and_the_figure_is_written(swept):
    out, result = swept
    summary = _csv(out / FILES["summary_csv"])
    assert list(summary[0])[:3] == ["operator", "shield", "scenario"]
    assert [(r["operator"], r["shield"]) for r in summary] == [("none", "none"), ("none", "ssm"), ("oracle", "")]
    for name in SHIELD_METRICS:
        assert name in summary[0] and f"{name}_ci_lo" in summary[0], name
    assert "first_convergence_s_n" in summary[0] and "task_error_rms_near_person_px_n" in summary[0]
    assert float(summary[1]["protective_stop_s"]) == pytest.approx(20 / 30)
    md = (out / FILES["summary_md"]).read_text()
    assert "| operator | shield | scenario |" in md and "| oracle | - |" in md and "below 0.5 m" in md
    assert (out / FILES["shield_figure"]).read_bytes()[:4] == b"\x89PNG"
    assert result["files"]["shield_figure"] == str(out / FILES["shield_figure"])


def test_unknown_shield_names_it_and_the_valid_ones(tmp_path):
    for shields, message in ((["none", "sara"], r"unknown shield 'sara'; available: none, ssm, pfl, ssm\+pfl"),
                             ([], "non-empty list"), ("ssm", "non-empty list")):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            run_evaluation(out_dir=tmp_path / "bad", shields=shields, **GRID)
    assert not (tmp_path / "bad" / FILES["episodes"]).exists()


def test_the_shield_axis_cannot_change_in_a_folder_but_shields_can_be_added(plain, swept, tmp_path):
    import shutil

    plain_out, _ = plain
    folder = tmp_path / "plain"
    shutil.copytree(plain_out, folder)
    with pytest.raises(ValueError, match="made without shields, this run is with shields none,ssm"):
        run_evaluation(out_dir=folder, shields=["none", "ssm"], **GRID)
    swept_out, _ = swept
    folder = tmp_path / "swept"
    shutil.copytree(swept_out, folder)
    with pytest.raises(ValueError, match="made with shields none,ssm, this run is without shields"):
        run_evaluation(out_dir=folder, **GRID)
    more = run_evaluation(out_dir=folder, shields=["ssm", "pfl"], **GRID)
    assert more["episodes_run"] == 1 and more["episodes_skipped"] == 1  # only pfl's episode is new
    stored = json.loads((folder / FILES["arguments"]).read_text())
    assert stored["shields"] == ["none", "ssm", "pfl"]
    rows = read_episodes(folder / FILES["episodes"])
    assert sorted(r["shield"] for r in rows) == ["none", "pfl", "ssm"]
    assert [(r["operator"], r.get("shield")) for r in more["rows"]] == [
        ("none", "ssm"),
        ("none", "pfl"),
        ("oracle", None),
    ]
    pfl = next(r for r in rows if r["shield"] == "pfl")
    assert np.isclose(pfl["shield_intervention_s"], 0.0)  # nobody within PFL's 0.1 m look-ahead at the start


def test_evaluate_cli_refuses_an_unknown_shield_in_one_line(tmp_path):
    cmd = [sys.executable, "-m", "avnsi_gym.cli", "evaluate", "--operators", "none", "--scenarios", "empty",
           "--episodes", "1", "--shields", "none,sara", "--out", str(tmp_path / "ev"), "--no-progress"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "unknown shield 'sara'" in err[0] and "ssm+pfl" in err[0]
    assert not (tmp_path / "ev" / FILES["episodes"]).exists()
