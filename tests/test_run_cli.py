"""``avnsi-gym run``: one episode, its summary table, --json and --record."""

import json
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from avnsi_gym.cli import main
from avnsi_gym.experiments.run import camera_view


def test_run_json_is_one_valid_object_on_the_last_line():
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "avnsi_gym.cli",
            "run",
            "--scenario",
            "paper_task1_coworker",
            "--operator",
            "repulsive",
            "--max-steps",
            "60",
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["operator"] == "repulsive" and result["scenario"] == "paper_task1_coworker"
    assert result["steps"] == 60
    for key in ("collision_count", "min_clearance_m", "time_below_margin_s", "task_error_rms_px", "effort_rad"):
        assert key in result


def test_run_prints_a_table(capsys):
    assert main(["run", "--operator", "paper", "--max-steps", "30"]) == 0
    out = capsys.readouterr().out
    assert "min_clearance_m" in out and "task_error_rms_px" in out


def test_run_records_a_video(tmp_path):
    path = tmp_path / "episode.mp4"
    assert main(["run", "--scenario", "moving_human", "--max-steps", "20", "--record", str(path)]) == 0
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 20 and frames.shape[-1] == 3
    assert not list(tmp_path.glob(".*"))  # no temporary file left


@pytest.mark.parametrize(
    "argv, match",
    [
        (["run", "--operator", "telepathy"], "unknown operator"),
        (["run", "--scenario", "mars"], "unknown scenario"),
        (["run", "--record", "x.avi", "--max-steps", "2"], "mp4"),
        (["run", "--operator", "grab_link", "--operator-arg", "link=9"], "link"),
    ],
)
def test_run_errors_are_one_line(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]


def test_camera_view_marks_target_and_feature():
    img = camera_view(np.array([[100.0, 100.0], [1300.0, 900.0]]), np.array([720.0, 540.0]), 1440, 1080)
    assert img.shape == (180, 240, 3)
    assert tuple(img[90, 120]) == (220, 30, 30)  # target cross at the centre
    assert tuple(img[150, 216]) == (20, 60, 220)  # current feature
