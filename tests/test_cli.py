"""The avnsi-gym command."""

import json
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np

from avnsi_gym.cli import main


def test_demo_writes_metrics_and_figures(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--duration", "8", "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert str(out.resolve()) in printed
    m = json.loads((out / "metrics.json").read_text())
    for run in ("adaptive", "no_adaptation"):
        assert m[run]["t_below_5px_s"] is not None and m[run]["t_below_5px_s"] > 0
        assert m[run]["initial_error_px"] > 300
    assert m["adaptive"]["t_below_5px_s"] < m["no_adaptation"]["t_below_5px_s"]
    assert m["adaptive"]["max_error_during_input_px"] < 1.0  # the paper's input starts at 6 s
    for name in m["figures"].values():
        img = mpimg.imread(out / name)
        assert img.shape[0] > 300 and img.shape[1] > 300 and np.std(img) > 0.01
    assert not list(out.glob(".*.tmp"))  # atomic writes leave no temporaries


def test_cli_error_is_one_line_and_nonzero(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "avnsi_gym.cli", "demo", "--out", str(tmp_path), "--duration", "-1"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0
    lines = [ln for ln in proc.stderr.strip().splitlines() if "pybullet build time" not in ln]
    assert len(lines) == 1 and "duration" in lines[0], proc.stderr


def test_cli_rejects_unknown_command():
    proc = subprocess.run([sys.executable, "-m", "avnsi_gym.cli", "teleport"], capture_output=True, text=True)
    assert proc.returncode == 2 and "invalid choice" in proc.stderr


def test_atomic_writes_make_ordinary_readable_files(tmp_path):
    import os
    import stat

    from avnsi_gym.experiments.io import atomic_write_json

    path = atomic_write_json(tmp_path / "r.json", {"a": float("nan"), "b": [1, 2]})
    mode = stat.S_IMODE(os.stat(path).st_mode)
    assert mode & stat.S_IRGRP and mode & stat.S_IROTH  # not mkstemp's 0600
    assert json.loads(path.read_text()) == {"a": None, "b": [1, 2]}  # NaN is written as null, valid JSON


def test_empty_or_unwritable_out_is_refused_before_any_work(tmp_path):
    for out, words in (("", "--out is empty"), ("/proc/avnsi-gym-x", "cannot write in '/proc'")):
        proc = subprocess.run(
            [sys.executable, "-m", "avnsi_gym.cli", "evaluate", "--out", out, "--episodes", "1"],
            capture_output=True,
            text=True,
            cwd=tmp_path,
        )
        assert proc.returncode == 2 and words in proc.stderr, proc.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written into the current folder


def test_ctrl_c_says_in_one_line_what_was_kept_and_how_to_resume(tmp_path):
    import signal
    import time

    out = tmp_path / "ev"
    proc = subprocess.Popen(
        [sys.executable, "-m", "avnsi_gym.cli", "evaluate", "--operators", "none", "--scenarios", "clutter"]
        + ["--episodes", "50", "--out", str(out), "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Ctrl-C as a terminal delivers it: a test run started in the background (`cmd &`) has SIGINT ignored, and
        # a Python started with it ignored never raises KeyboardInterrupt
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    while not (out / "episodes.csv").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    lines = [ln for ln in err.strip().splitlines() if "pybullet build time" not in ln]
    assert proc.returncode == 130, err
    assert "Traceback" not in err and len(lines) == 1, err
    assert "interrupted" in lines[0] and "episodes.csv" in lines[0] and "resume" in lines[0]
