"""tools/imitation_agreement.py: the per-clearance comparison on hand-made intents, one rolled-out episode, errors."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from tests.helpers import load_tool


@pytest.fixture(scope="module")
def tool():
    return load_tool("imitation_agreement")


def test_bins_take_their_upper_edge_and_compare_norms_errors_and_directions(tool):
    clearance = np.array([-0.01, 0.0, 0.05, 0.1, 0.2, 0.3])
    expert = np.tile(np.eye(6)[0], (6, 1))
    learner = np.array([expert[0], -expert[1], 2 * expert[2], np.zeros(6), np.eye(6)[1], expert[5]])
    rows = tool.agreement(clearance, expert, learner, [0.0, 0.1, 0.2])
    assert [r["bin"] for r in rows] == ["(-inf, 0]", "(0, 0.1]", "(0.1, 0.2]", "(0.2, inf)"]
    assert [r["ticks"] for r in rows] == [2, 2, 1, 1]  # 0.0 and 0.1 fall in the bins they close
    assert rows[0]["cosine"] == pytest.approx(0.0) and rows[0]["error_norm"] == pytest.approx(1.0)  # same, opposite
    assert rows[1]["cosine"] == pytest.approx(1.0)  # the zero intent is left out of the cosine
    assert rows[1]["learner_norm"] == pytest.approx(1.0) and rows[1]["error_norm"] == pytest.approx(1.0)
    assert rows[2]["cosine"] == pytest.approx(0.0) and rows[2]["error_norm"] == pytest.approx(np.sqrt(2))
    assert rows[3]["error_norm"] == 0.0
    empty = tool.agreement(clearance, expert, learner, [-1.0, -0.5, 0.5])
    assert empty[1]["ticks"] == 0 and np.isnan(empty[1]["error_norm"]) and np.isnan(empty[1]["cosine"])


def test_bad_edges_and_shapes_are_refused(tool):
    for edges in ([], [0.1, 0.1], [0.2, 0.1], [0.0, float("nan")]):
        with pytest.raises(ValueError, match="strictly increasing"):
            tool.check_edges(edges)
    with pytest.raises(ValueError, match="intents"):
        tool.agreement(np.zeros(3), np.zeros((3, 6)), np.zeros((2, 6)), [0.1])


def test_an_operator_against_itself_agrees_everywhere_and_the_files_are_written(tool, tmp_path, capsys):
    out = tmp_path / "agreement"
    code = tool.main(["--learner", "repulsive", "--expert", "repulsive", "--scenarios", "coworker_reach@heldout",
                      "--episodes", "1", "--out", str(out)])  # fmt: skip
    assert code == 0
    with open(out / "agreement.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(tool.DEFAULT_EDGES_M) + 1 and sum(int(r["ticks"]) for r in rows) > 1000
    near = [r for r in rows if int(r["ticks"]) and r["bin"] != "(0.29, inf)"]
    assert near  # the co-worker's hand comes near the arm in this episode
    for r in (r for r in rows if int(r["ticks"])):
        assert float(r["error_norm"]) == 0.0  # two instances of a deterministic operator, asked the same
        assert r["cosine"] == "nan" or float(r["cosine"]) == pytest.approx(1.0)  # nan: both zero throughout
    assert (out / "agreement.png").stat().st_size > 0
    assert "collided in" in capsys.readouterr().out


def test_the_command_line_names_what_is_wrong(tool, tmp_path, capsys):
    for argv, match in ((["--edges", "0.2,0.1"], "strictly increasing"), (["--episodes", "0"], "at least 1"),
                        (["--scenarios", "nowhere@heldout"], "nowhere")):  # fmt: skip
        with pytest.raises(SystemExit):
            tool.main(["--learner", "none", "--expert", "repulsive", "--out", str(tmp_path), *argv])
        assert match in capsys.readouterr().err
