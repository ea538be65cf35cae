"""Reliability of output files: results are written atomically (temporary file beside the target, then rename).
If writing fails midway the old file is intact and no temporary file remains; a reader never sees half a file."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from avnsi_gym.experiments import io as aio  # noqa: E402

OLD = '{"old": true}\n'


def listing(folder) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture
def target(tmp_path):
    path = tmp_path / "results.json"
    path.write_text(OLD)
    return path


class Boom(Exception):
    pass


def test_write_callback_raising_midway_keeps_the_old_file(target):
    def half_then_fail(fh):
        fh.write(b'{"new": ')
        fh.flush()
        raise Boom("disk on fire")

    with pytest.raises(Boom):
        aio.atomic_write(target, half_then_fail)
    assert target.read_text() == OLD
    assert listing(target.parent) == ["results.json"]


@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit, MemoryError], ids=lambda e: e.__name__)
def test_base_exceptions_midway_also_clean_up(target, exc):
    def fail(fh):
        fh.write(b"partial")
        raise exc()

    with pytest.raises(exc):
        aio.atomic_write(target, fail)
    assert target.read_text() == OLD
    assert listing(target.parent) == ["results.json"]


def test_failing_fsync_keeps_the_old_file(target, monkeypatch):
    def no_space(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", no_space)
    with pytest.raises(OSError):
        aio.atomic_write_json(target, {"new": 1})
    assert target.read_text() == OLD
    assert listing(target.parent) == ["results.json"]


def test_failing_rename_keeps_the_old_file(target, monkeypatch):
    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", refuse)
    with pytest.raises(PermissionError):
        aio.atomic_write_text(target, "new\n")
    assert target.read_text() == OLD
    assert listing(target.parent) == ["results.json"]


def test_unserialisable_json_keeps_the_old_file(target):
    with pytest.raises(TypeError):
        aio.atomic_write_json(target, {"ok": 1, "bad": object()})
    assert target.read_text() == OLD
    assert listing(target.parent) == ["results.json"]


def test_failed_first_write_creates_nothing(tmp_path):
    path = tmp_path / "sub" / "new.json"

    def fail(fh):
        fh.write(b"x")
        raise Boom()

    with pytest.raises(Boom):
        aio.atomic_write(path, fail)
    assert not path.exists() and listing(path.parent) == []


def test_target_is_a_directory(tmp_path):
    (tmp_path / "out.json").mkdir()
    with pytest.raises(OSError):
        aio.atomic_write_json(tmp_path / "out.json", {"a": 1})
    assert listing(tmp_path) == ["out.json"] and (tmp_path / "out.json").is_dir()


class _BrokenFigure:
    """Writes part of a PNG, then fails like a backend error would."""

    def savefig(self, fh, format=None, **kwargs):  # noqa: A002 - matplotlib's name
        fh.write(b"\x89PNG\r\n\x1a\n partial")
        raise RuntimeError("backend crashed")


def test_savefig_failing_midway_keeps_the_old_figure(tmp_path):
    path = tmp_path / "fig.png"
    fig = plt.figure(figsize=(2, 2))
    try:
        fig.gca().plot([0, 1], [0, 1])
        aio.atomic_savefig(fig, path, dpi=50)
    finally:
        plt.close(fig)
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="backend"):
        aio.atomic_savefig(_BrokenFigure(), path)
    assert path.read_bytes() == before
    assert listing(tmp_path) == ["fig.png"]


@settings(max_examples=60, deadline=None, database=None)
@given(
    data=st.recursive(
        st.one_of(
            st.none(),
            st.booleans(),
            st.integers(-(10**12), 10**12),
            st.floats(allow_nan=True, allow_infinity=True),
            st.text(max_size=10),
        ),
        lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=5), inner, max_size=4)),
        max_leaves=20,
    )
)
def test_json_round_trip_is_valid_json_with_nan_as_null(tmp_path_factory, data):
    """Whatever results hold (NaN and inf included), the file is strict JSON; non-finite numbers become null."""
    path = tmp_path_factory.mktemp("json") / "r.json"
    aio.atomic_write_json(path, {"x": data, "arr": np.array([1.0, np.nan, np.inf]), "f32": np.float32("nan")})
    text = path.read_text()
    loaded = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))
    assert loaded["arr"] == [1.0, None, None] and loaded["f32"] is None
    assert listing(path.parent) == ["r.json"]


def test_concurrent_writers_never_leave_a_partial_file(tmp_path):
    path = tmp_path / "shared.json"
    payloads = [{"writer": i, "blob": "x" * (20000 + 997 * i)} for i in range(4)]
    stop = time.monotonic() + 1.5
    errors: list[BaseException] = []

    def writer(p):
        try:
            while time.monotonic() < stop:
                aio.atomic_write_json(path, p)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(p,)) for p in payloads]
    for t in threads:
        t.start()
    seen = 0
    while any(t.is_alive() for t in threads):
        if path.exists():
            assert json.loads(path.read_text()) in payloads  # complete, never half written
            seen += 1
    for t in threads:
        t.join()
    assert not errors, errors
    assert seen > 0 and json.loads(path.read_text()) in payloads
    assert listing(tmp_path) == ["shared.json"]


def test_killed_writer_leaves_the_old_file_intact(target):
    """SIGKILL in the middle of a write: the target still holds the old, complete content."""
    code = textwrap.dedent(
        f"""
        import sys, time
        from avnsi_gym.experiments import io
        def slow(fh):
            fh.write(b'{{"new": ')
            fh.flush()
            print("writing", flush=True)
            time.sleep(60)
        io.atomic_write({str(target)!r}, slow)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert target.read_text() == OLD


def test_temporaries_of_a_killed_writer_are_removed_by_the_next_run(tmp_path):
    """A writer killed by SIGKILL cannot clean up; the next command in that folder removes what it left (only
    temporaries whose process is gone: a live writer's file stays)."""
    import signal
    import subprocess
    import sys

    code = (
        "import sys, time; from avnsi_gym.experiments.io import TempBeside; "
        "t = TempBeside(sys.argv[1] + '/fig.png', suffix='.png'); print(t.path, flush=True); time.sleep(60)"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    stale = Path(proc.stdout.readline().strip())
    live = aio.TempBeside(tmp_path / "other.json")  # this process's: alive
    assert aio.remove_stale_temporaries(tmp_path) == []  # the writer is still running
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert stale.exists()
    assert aio.remove_stale_temporaries(tmp_path) == [stale] and not stale.exists()
    assert live.path.exists()
    (tmp_path / ".user-file").write_text("not ours")
    assert aio.remove_stale_temporaries(tmp_path) == [] and (tmp_path / ".user-file").exists()
    live.discard()


def test_recorded_video_respects_the_umask(tmp_path):
    import os

    from avnsi_gym.experiments.run import run_episode

    old = os.umask(0o027)
    try:
        run_episode("avnsi_gym/NullSpaceReach-v0", max_steps=3, record=str(tmp_path / "v.mp4"))
    finally:
        os.umask(old)
    assert (tmp_path / "v.mp4").stat().st_mode & 0o777 == 0o640
