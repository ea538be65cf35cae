"""``keyboard``: a terminal stand-in for the paper's AR sliders.

Keys (read without blocking, one tick's worth at a time):

=========  =====================================================================
``1``-``6``  select a joint
``+`` ``=``  raise the selected joint's intent by ``step`` (a fraction of d_max)
``-`` ``_``  lower it by ``step``
space      zero the selected joint's intent
``0``      zero every joint's intent
``q``      quit: zero the intent and set ``quit_requested`` (also Ctrl-C / Ctrl-D in raw input)
=========  =====================================================================

The terminal (``input_fd``, default ``sys.stdin``) is switched to cbreak mode (keys arrive one by one,
no echo; Ctrl-C still raises ``KeyboardInterrupt``) on :meth:`KeyboardOperator.start` (the first
``act`` or ``with`` entry) and restored by :meth:`KeyboardOperator.close`, on leaving the ``with``
block (also through an exception or Ctrl-C) and at interpreter exit (``atexit``). A help line is
printed once, then a status line (selected joint, intent per joint [rad/s], task error [px], min
clearance [m]) is rewritten in place with ``\\r`` each tick on ``output`` (default ``sys.stdout``).

Key handling (:meth:`KeyboardOperator.handle_key`) touches no terminal, so it can be tested directly.
"""

from __future__ import annotations

import atexit
import math
import os
import select
import sys
from typing import Any, TextIO

import numpy as np

from avnsi_gym.operators.base import register_operator
from avnsi_gym.robot import ur5

try:  # POSIX only; without them the operator still reads keys, it just cannot set cbreak mode
    import termios
    import tty
except ImportError:  # pragma: no cover - Windows
    termios = None
    tty = None

QUIT_KEYS = ("q", "Q", "\x03", "\x04")


@register_operator("keyboard")
class KeyboardOperator:
    """Human intent from the keyboard: per-joint intents in action units, changed by key presses.

    Args:
        env: the avnsi_gym env (its unwrapped env supplies ``d_max_rad_s``).
        input_fd: file descriptor (or object with ``fileno()``) to read keys from; default ``sys.stdin``.
        output: text stream for the help and status lines; default ``sys.stdout``.
        step: change of the selected joint's intent per key press, as a fraction of d_max (0 < step <= 1).
        status: print the help and status lines.
    """

    def __init__(
        self,
        env: Any,
        input_fd: int | Any | None = None,
        output: TextIO | None = None,
        step: float = 0.1,
        status: bool = True,
    ):
        if isinstance(step, bool) or not isinstance(step, (int, float)) or not 0.0 < step <= 1.0:
            raise ValueError(f"step must be a number in (0, 1] (fraction of d_max), got {step!r}")
        self.d_max_rad_s = float(env.unwrapped.d_max_rad_s)
        self.step = float(step)
        self.status = bool(status)
        self._input = input_fd
        self._output = output
        self.selected = 0  #: index 0..5 of the selected joint
        self.intent = np.zeros(ur5.N_JOINTS)  #: per-joint intent [action units, x d_max_rad_s = rad/s]
        self.quit_requested = False
        self._fd: int | None = None
        self._saved_attrs: list | None = None
        self._started = False
        self._eof = False
        self._help_printed = False
        self._status_len = 0

    # -- key handling (pure: no terminal) ----------------------------------------------------
    def handle_key(self, ch: str) -> bool:
        """Apply one key to the intent state. Returns whether the key means anything."""
        if len(ch) == 1 and ch in "123456":
            self.selected = int(ch) - 1
        elif ch in ("+", "="):
            self._nudge(+1)
        elif ch in ("-", "_"):
            self._nudge(-1)
        elif ch == " ":
            self.intent[self.selected] = 0.0
        elif ch == "0":
            self.intent[:] = 0.0
        elif ch in QUIT_KEYS:
            self.intent[:] = 0.0
            self.quit_requested = True
        else:
            return False
        return True

    def handle_keys(self, text: str) -> None:
        for ch in text:
            self.handle_key(ch)

    def _nudge(self, sign: int) -> None:
        v = self.intent[self.selected] + sign * self.step
        # round to the step grid so repeated presses do not accumulate float error
        self.intent[self.selected] = float(np.clip(round(v / self.step) * self.step, -1.0, 1.0))

    @property
    def intent_rad_s(self) -> np.ndarray:
        return self.intent * self.d_max_rad_s

    # -- terminal ----------------------------------------------------------------------------
    @property
    def output(self) -> TextIO:
        return self._output if self._output is not None else sys.stdout

    def _resolve_fd(self) -> int:
        src = sys.stdin if self._input is None else self._input
        if isinstance(src, int):
            return src
        try:
            return src.fileno()
        except (AttributeError, OSError, ValueError) as exc:
            raise ValueError(f"keyboard operator: cannot read keys from {src!r} (no file descriptor: {exc})") from None

    def start(self) -> None:
        """Put the input terminal in cbreak mode (if it is a terminal) and print the help line."""
        if self._started:
            return
        fd = self._resolve_fd()
        self._fd = fd
        self._eof = False
        is_tty = os.isatty(fd)
        if termios is not None and is_tty:
            self._saved_attrs = termios.tcgetattr(fd)
            atexit.register(self.close)
            try:
                tty.setcbreak(fd, termios.TCSANOW)
            except BaseException:
                self.close()
                raise
        self._started = True
        if self.status and not self._help_printed:
            self._help_printed = True
            if not is_tty:
                self.output.write("keyboard: the input is not a terminal; keys are read from it as they arrive\n")
            self.output.write(
                f"keys: 1-6 select joint | + / = raise, - lower intent by {self.step:g} d_max "
                f"({self.step * self.d_max_rad_s:g} rad/s) | space zero joint | 0 zero all | q quit\n"
            )
            self.output.flush()

    def close(self) -> None:
        """Restore the terminal attributes and end the status line. Safe to call twice."""
        if self._saved_attrs is not None:
            saved, self._saved_attrs = self._saved_attrs, None
            try:
                termios.tcsetattr(self._fd, termios.TCSADRAIN, saved)
            except (termios.error, OSError):
                pass  # the terminal is gone: nothing to restore
            atexit.unregister(self.close)
        if self._status_len:
            self._status_len = 0
            try:
                self.output.write("\n")
                self.output.flush()
            except (OSError, ValueError):
                pass
        self._started = False

    def __enter__(self) -> KeyboardOperator:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def poll(self) -> int:
        """Read and apply every key waiting on the input, without blocking. Returns how many bytes were read."""
        self.start()
        n = 0
        while not self._eof:
            ready, _, _ = select.select([self._fd], [], [], 0.0)
            if not ready:
                break
            try:
                data = os.read(self._fd, 1024)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. EIO once a pseudo-terminal's other side has closed
                self._eof = True
                break
            if not data:
                self._eof = True
                if self.status:
                    self.output.write("\nkeyboard: the input ended; the intent stays as it is\n")
                    self.output.flush()
                break
            n += len(data)
            self.handle_keys(data.decode("utf-8", errors="ignore"))
        return n

    def status_line(self, info: dict[str, Any]) -> str:
        d = self.intent_rad_s
        joints = " ".join(
            (f"[{i + 1}:{v:+.2f}]" if i == self.selected else f" {i + 1}:{v:+.2f} ") for i, v in enumerate(d)
        )

        def num(key: str) -> float:
            try:
                return float(info.get(key, math.nan))
            except (TypeError, ValueError):
                return math.nan

        return (
            f"joint {self.selected + 1} | d [rad/s] {joints} | |e| {num('task_error_px'):.2f} px"
            f" | clearance {num('min_clearance_m'):.3f} m"
        )

    def _print_status(self, info: dict[str, Any]) -> None:
        line = self.status_line(info)
        pad = max(0, self._status_len - len(line))
        self.output.write("\r" + line + " " * pad)
        self.output.flush()
        self._status_len = len(line)

    # -- operator API ------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        self.intent[:] = 0.0
        self.quit_requested = False

    def act(self, obs, info) -> np.ndarray:
        self.poll()
        if self.status:
            self._print_status(info)
        return np.clip(self.intent, -1.0, 1.0).astype(np.float32)
