"""tools/plot_collision_rates.py: counts per scenario and pooled split, the avoidable filter, errors on bad runs."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from tests.helpers import load_tool


@pytest.fixture(scope="module")
def tool():
    return load_tool("plot_collision_rates")


def _episodes(path: Path, rows: list[tuple[str, str, bool, str]]) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["operator", "scenario", "episode", "collided", "avoidable"])
        for i, (op, scenario, collided, avoidable) in enumerate(rows):
            w.writerow([op, scenario, i, collided, avoidable])
    return path


def test_counts_pool_the_split_and_filter_the_avoidable(tool, tmp_path):
    rows = [("a", "clutter_circle", True, ""), ("a", "coworker_reach", True, "True"),
            ("a", "coworker_reach", False, "True"), ("a", "coworker_pick_place", True, "False"),
            ("a", "moving_human", False, "True"), ("b", "moving_human", True, "True")]  # fmt: skip
    f = _episodes(tmp_path / "episodes.csv", rows)
    got = tool.counts(f, "a", avoidable=False)
    assert got["coworker_reach"] == (1, 2) and got["moving_human"] == (0, 1)
    assert got["split:heldout"] == (3, 4)  # clutter, reach and pick-and-place pooled; not moving_human
    avoid = tool.counts(f, "a", avoidable=True)
    assert avoid == {"coworker_reach": (1, 2), "moving_human": (0, 1)}  # unlabelled and unavoidable rows left out
    with pytest.raises(ValueError, match="operators a, b"):
        tool.counts(f, None, avoidable=False)
    with pytest.raises(ValueError, match="no rows of operator 'c'"):
        tool.counts(f, "c", avoidable=False)


def test_the_figure_is_written_and_bad_runs_are_refused(tool, tmp_path, capsys):
    f = _episodes(tmp_path / "e.csv", [("a", "moving_human", True, "True"), ("a", "moving_human", False, "True")])
    out = tmp_path / "fig.png"
    assert tool.main(["--run", f"x={f}", "--run", f"y={f}:a", "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    for bad in ("no_equals_sign", f"x={tmp_path / 'missing.csv'}"):
        with pytest.raises(SystemExit):
            tool.main(["--run", bad, "--out", str(out)])
        assert "--run" in capsys.readouterr().err
