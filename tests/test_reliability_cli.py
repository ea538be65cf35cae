"""Reliability of the CLI: every command (``demo``, ``run``, ``reproduce``, ``bench``) given bad
arguments exits non-zero with a one-line message on stderr; a traceback only with ``--debug``.

The commands run as ``python -m avnsi_gym.cli ...`` subprocesses, four at a time (module fixture), so the
whole table costs a few seconds. Every stderr line counts (PyBullet's "build time" banner included: the
package silences it on purpose, so a command that lets it through breaks the one-line contract).
"""

from __future__ import annotations

import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import pytest


def _run(*args: str) -> list[str]:
    """``run ARGS --max-steps 2``: a run that fails on its arguments before its two steps."""
    return ["run", *args, "--max-steps", "2"]


def _quiet(command: str, *args: str) -> list[str]:
    """``COMMAND ARGS --no-progress``."""
    return [command, *args, "--no-progress"]


#: (id, argv, words the message must contain (lower case)); ``{tmp}`` is the module's temporary folder
OUR_ERRORS = [
    ("demo-duration-zero", _quiet("demo", "--out", "{tmp}/d0", "--duration", "0"), ["duration"]),
    ("demo-duration-inf", _quiet("demo", "--out", "{tmp}/d1", "--duration", "inf"), ["duration"]),
    ("demo-duration-nan", _quiet("demo", "--out", "{tmp}/d2", "--duration", "nan"), ["duration"]),
    ("demo-negative-seed", _quiet("demo", "--out", "{tmp}/d3", "--seed", "-1", "--duration", "0.2"), ["seed"]),
    ("demo-out-is-a-file", _quiet("demo", "--out", "{tmp}/a_file", "--duration", "0.2"), ["a_file"]),
    ("run-max-steps-zero", ["run", "--max-steps", "0"], ["max-steps"]),
    ("run-unknown-operator", _run("--operator", "telepathy"), ["telepathy"]),
    ("run-unknown-operator-kwarg", _run("--operator", "repulsive", "--operator-arg", "bogus=1"), ["bogus"]),
    ("run-empty-operator-kwarg", _run("--operator-arg", "=1"), ["operator"]),
    (
        "run-operator-overrides-not-a-mapping",
        _run("--operator", "repulsive", "--operator-arg", "overrides=[1]"),
        ["overrides"],
    ),
    ("run-operator-arg-without-value", _run("--operator-arg", "x"), ["key=value"]),
    ("run-bad-operator-value", _run("--operator", "grab_link", "--operator-arg", "link=99"), ["link"]),
    (
        "run-paper-profile-file-bad",
        _run("--operator", "paper", "--operator-arg", "config={tmp}/bad_paper.yaml"),
        ["d_rad_s"],
    ),
    ("run-unknown-env", _run("--env", "nope/Nope-v0"), ["nope"]),
    ("run-foreign-env", _run("--env", "CartPole-v1"), ["cartpole"]),
    ("run-unknown-scenario", _run("--scenario", "moon_base"), ["moon_base"]),
    ("run-missing-scenario-file", _run("--scenario", "{tmp}/missing.yaml"), ["missing.yaml"]),
    ("run-malformed-scenario-file", _run("--scenario", "{tmp}/malformed.yaml"), ["malformed.yaml"]),
    ("run-scenario-unknown-key", _run("--scenario", "{tmp}/unknown_key.yaml"), ["colour"]),
    ("run-scenario-start-beyond-limits", _run("--scenario", "{tmp}/q_out.yaml"), ["q_start_rad"]),
    ("run-negative-seed", _run("--seed", "-1"), ["seed"]),
    ("run-bad-render", _run("--render", "rgb"), ["render"]),
    ("run-bad-record-suffix", _run("--record", "{tmp}/v.avi"), ["record"]),
    ("reproduce-zero-cameras", _quiet("reproduce", "--cameras", "0", "--out", "{tmp}/r0"), ["cameras"]),
    ("reproduce-negative-cameras", _quiet("reproduce", "--cameras", "-3", "--out", "{tmp}/r1"), ["cameras"]),
    ("reproduce-zero-workers", _quiet("reproduce", "--workers", "0", "--quick", "--out", "{tmp}/r2"), ["workers"]),
    ("reproduce-out-is-a-file", _quiet("reproduce", "--out", "{tmp}/a_file", "--quick", "--cameras", "1"), ["a_file"]),
    ("bench-zero-repeats", _quiet("bench", "--repeats", "0"), ["repeats"]),
    ("evaluate-negative-max-steps", ["evaluate", "--max-steps", "-3", "--out", "{tmp}/e0"], ["--max-steps"]),
    # an --out that cannot be written fails before any work (the bench would run for minutes first)
    ("bench-out-under-a-file", _quiet("bench", "--out", "{tmp}/a_file/b.json"), ["--out", "a_file"]),
    ("demo-too-long", _quiet("demo", "--out", "{tmp}/dl", "--duration", "100"), ["duration", "40"]),
    ("run-record-is-a-folder", _run("--record", "{tmp}"), ["--record", "folder"]),
    (
        "run-operator-kwarg-lists-accepted",
        _run("--operator", "none", "--operator-arg", "gain=1"),
        ["gain", "takes no arguments"],
    ),
    ("train-empty-config", ["train", "--config", "{tmp}/empty.yaml", "--out", "{tmp}/t0"], ["empty.yaml", "empty"]),
    (
        "train-unknown-preset",
        ["train", "--config", "nosuch", "--out", "{tmp}/t1"],
        ["nosuch", "dagger, dagger_clairvoyant, dagger_push, dagger_push_ahead, dagger_push_sweeps, ppo"],
    ),
    (
        "bench-negative-threads",
        _quiet("bench", "--budget", "tiny", "--repeats", "1", "--torch-threads", "-1"),
        ["--torch-threads"],
    ),
]

#: argparse rejects these itself: its usage block and then one "error:" line naming the argument (its convention)
USAGE_ERRORS = [
    ("run-seed-not-int", ["run", "--seed", "abc"], ["--seed"]),
    ("run-bad-sim-mode", ["run", "--sim-mode", "quantum"], ["--sim-mode"]),
    ("demo-duration-not-a-number", ["demo", "--duration", "soon"], ["--duration"]),
    ("reproduce-bad-sim-mode", ["reproduce", "--sim-mode", "quantum"], ["--sim-mode"]),
    ("bench-bad-budget", ["bench", "--budget", "huge"], ["--budget"]),
    ("evaluate-empty-operators", ["evaluate", "--operators", ""], ["--operators"]),
    ("no-command", [], ["command"]),
]

DEBUG = [
    ("debug-run-max-steps-zero", ["--debug", "run", "--max-steps", "0"], ["max-steps"]),
    ("debug-demo-duration-zero", ["--debug", "demo", "--out", "{tmp}/dd", "--duration", "0"], ["duration"]),
    ("debug-after-the-command", ["run", "--max-steps", "0", "--debug"], ["max-steps"]),
]


def _write_inputs(tmp) -> None:
    (tmp / "a_file").write_text("not a folder\n")
    (tmp / "empty.yaml").write_text("# nothing but a comment\n")
    (tmp / "malformed.yaml").write_text("name: x\nobstacles: [\n")
    (tmp / "unknown_key.yaml").write_text("name: x\nobstacles:\n  - {shape: box, position_m: [1, 1, 1], colour: red}\n")
    (tmp / "q_out.yaml").write_text("name: x\nq_start_rad: [100, 0, 0, 0, 0, 0]\n")
    (tmp / "bad_paper.yaml").write_text(
        "task1:\n  - {start_s: 6.0, end_s: 13.0, ramp_s: 1.0, d_rad_s: [0, 0.3, -0.3, 0, 0]}\n"
    )


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    _write_inputs(tmp)
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONWARNINGS="ignore")
    cases = OUR_ERRORS + USAGE_ERRORS + DEBUG

    def run(case):
        name, argv, _ = case
        argv = [a.replace("{tmp}", str(tmp)) for a in argv]
        proc = subprocess.run(
            [sys.executable, "-m", "avnsi_gym.cli", *argv],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
            cwd=tmp,
        )
        return name, proc

    with ThreadPoolExecutor(max_workers=4) as pool:
        out = dict(pool.map(run, cases))
    return out, tmp


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


@pytest.mark.parametrize("name, argv, words", OUR_ERRORS, ids=[c[0] for c in OUR_ERRORS])
def test_bad_arguments_exit_nonzero_with_one_line_on_stderr(results, name, argv, words):
    procs, tmp = results
    proc = procs[name]
    err = _lines(proc.stderr)
    detail = f"rc={proc.returncode}\nstderr:\n{proc.stderr}"
    assert proc.returncode != 0, f"`{' '.join(argv)}` succeeded on bad arguments; {detail}"
    assert "Traceback" not in proc.stderr, f"a traceback without --debug; {detail}"
    assert len(err) == 1, f"stderr must be one line, got {len(err)}; {detail}"
    command = argv[0]
    assert err[0].startswith(f"avnsi-gym {command}: error: "), detail
    for w in words:
        assert w.lower() in err[0].lower(), f"the message does not name {w!r}; {detail}"


@pytest.mark.parametrize("name, argv, words", USAGE_ERRORS, ids=[c[0] for c in USAGE_ERRORS])
def test_usage_errors_name_the_argument_without_a_traceback(results, name, argv, words):
    proc = results[0][name]
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    last = _lines(proc.stderr)[-1]
    assert "error:" in last and all(w in last for w in words), proc.stderr


@pytest.mark.parametrize("name, argv, words", DEBUG, ids=[c[0] for c in DEBUG])
def test_debug_shows_the_traceback(results, name, argv, words):
    proc = results[0][name]
    assert proc.returncode != 0
    assert "Traceback" in proc.stderr and all(w in proc.stderr for w in words), proc.stderr


def test_failed_commands_leave_no_partial_output(results):
    """A command that failed on its arguments must not leave half-written results or temporary files behind."""
    _, tmp = results
    leftovers = [p for p in tmp.rglob("*") if p.name.startswith(".") or p.suffix in (".tmp", ".json", ".png", ".md")]
    assert not leftovers, leftovers
