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

#: (id, argv, words the message must contain (lower case)); ``{tmp}`` is the module's temporary folder
OUR_ERRORS = [
    ("demo-duration-zero", ["demo", "--out", "{tmp}/d0", "--duration", "0", "--no-progress"], ["duration"]),
    ("demo-duration-inf", ["demo", "--out", "{tmp}/d1", "--duration", "inf", "--no-progress"], ["duration"]),
    ("demo-duration-nan", ["demo", "--out", "{tmp}/d2", "--duration", "nan", "--no-progress"], ["duration"]),
    (
        "demo-negative-seed",
        ["demo", "--out", "{tmp}/d3", "--seed", "-1", "--duration", "0.2", "--no-progress"],
        ["seed"],
    ),
    ("demo-out-is-a-file", ["demo", "--out", "{tmp}/a_file", "--duration", "0.2", "--no-progress"], ["a_file"]),
    ("run-max-steps-zero", ["run", "--max-steps", "0"], ["max-steps"]),
    ("run-unknown-operator", ["run", "--operator", "telepathy", "--max-steps", "2"], ["telepathy"]),
    (
        "run-unknown-operator-kwarg",
        ["run", "--operator", "repulsive", "--operator-arg", "bogus=1", "--max-steps", "2"],
        ["bogus"],
    ),
    ("run-empty-operator-kwarg", ["run", "--operator-arg", "=1", "--max-steps", "2"], ["operator"]),
    (
        "run-operator-overrides-not-a-mapping",
        ["run", "--operator", "repulsive", "--operator-arg", "overrides=[1]", "--max-steps", "2"],
        ["overrides"],
    ),
    ("run-operator-arg-without-value", ["run", "--operator-arg", "x", "--max-steps", "2"], ["key=value"]),
    (
        "run-bad-operator-value",
        ["run", "--operator", "grab_link", "--operator-arg", "link=99", "--max-steps", "2"],
        ["link"],
    ),
    (
        "run-paper-profile-file-bad",
        ["run", "--operator", "paper", "--operator-arg", "config={tmp}/bad_paper.yaml", "--max-steps", "2"],
        ["d_rad_s"],
    ),
    ("run-unknown-env", ["run", "--env", "nope/Nope-v0", "--max-steps", "2"], ["nope"]),
    ("run-foreign-env", ["run", "--env", "CartPole-v1", "--max-steps", "2"], ["cartpole"]),
    ("run-unknown-scenario", ["run", "--scenario", "moon_base", "--max-steps", "2"], ["moon_base"]),
    ("run-missing-scenario-file", ["run", "--scenario", "{tmp}/missing.yaml", "--max-steps", "2"], ["missing.yaml"]),
    (
        "run-malformed-scenario-file",
        ["run", "--scenario", "{tmp}/malformed.yaml", "--max-steps", "2"],
        ["malformed.yaml"],
    ),
    ("run-scenario-unknown-key", ["run", "--scenario", "{tmp}/unknown_key.yaml", "--max-steps", "2"], ["colour"]),
    (
        "run-scenario-start-beyond-limits",
        ["run", "--scenario", "{tmp}/q_out.yaml", "--max-steps", "2"],
        ["q_start_rad"],
    ),
    ("run-negative-seed", ["run", "--seed", "-1", "--max-steps", "2"], ["seed"]),
    ("run-bad-render", ["run", "--render", "rgb", "--max-steps", "2"], ["render"]),
    ("run-bad-record-suffix", ["run", "--record", "{tmp}/v.avi", "--max-steps", "2"], ["record"]),
    ("reproduce-zero-cameras", ["reproduce", "--cameras", "0", "--out", "{tmp}/r0", "--no-progress"], ["cameras"]),
    ("reproduce-negative-cameras", ["reproduce", "--cameras", "-3", "--out", "{tmp}/r1", "--no-progress"], ["cameras"]),
    (
        "reproduce-zero-workers",
        ["reproduce", "--workers", "0", "--quick", "--out", "{tmp}/r2", "--no-progress"],
        ["workers"],
    ),
    (
        "reproduce-out-is-a-file",
        ["reproduce", "--out", "{tmp}/a_file", "--quick", "--cameras", "1", "--no-progress"],
        ["a_file"],
    ),
    ("bench-zero-repeats", ["bench", "--repeats", "0", "--no-progress"], ["repeats"]),
    ("evaluate-negative-max-steps", ["evaluate", "--max-steps", "-3", "--out", "{tmp}/e0"], ["--max-steps"]),
    # an --out that cannot be written fails before any work (the bench would run for minutes first)
    ("bench-out-under-a-file", ["bench", "--out", "{tmp}/a_file/b.json", "--no-progress"], ["--out", "a_file"]),
    ("demo-too-long", ["demo", "--out", "{tmp}/dl", "--duration", "100", "--no-progress"], ["duration", "40"]),
    ("run-record-is-a-folder", ["run", "--record", "{tmp}", "--max-steps", "2"], ["--record", "folder"]),
    (
        "run-operator-kwarg-lists-accepted",
        ["run", "--operator", "none", "--operator-arg", "gain=1", "--max-steps", "2"],
        ["gain", "takes no arguments"],
    ),
    ("train-empty-config", ["train", "--config", "{tmp}/empty.yaml", "--out", "{tmp}/t0"], ["empty.yaml", "empty"]),
    ("train-unknown-preset", ["train", "--config", "nosuch", "--out", "{tmp}/t1"], ["nosuch", "ppo, sac"]),
    (
        "bench-negative-threads",
        ["bench", "--budget", "tiny", "--repeats", "1", "--torch-threads", "-1", "--no-progress"],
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
