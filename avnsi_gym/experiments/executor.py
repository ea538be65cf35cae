"""One parallel executor for every experiment: run a picklable function over jobs, in this process, in a pool of
local processes, or as Ray tasks.

``execute(fn, jobs, workers=..., on_result=...)`` calls ``on_result(job, result)`` in this process as each job
finishes (in completion order) and returns the jobs that raised, each with a one-line ``"Type: message"``; the
caller decides whether a failure ends the run. Local pools use the ``spawn`` context (PyBullet clients are not
fork-safe) and their workers leave when this process dies. ``backend="ray"`` runs one task per job on the cluster
at ``ray_address`` or on a local Ray instance with ``workers`` CPUs; an already initialised Ray connection is used
as it is.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from typing import Any, TypeVar

J = TypeVar("J")
BACKENDS = ("local", "ray")


class MissingDependencyError(ImportError, RuntimeError):
    """An optional dependency (e.g. Ray) is needed for what was asked and is not installed."""


def one_line(exc: BaseException) -> str:
    """The exception's message on one line (its lines and runs of white space joined by single spaces)."""
    return " ".join(str(exc).split())


def describe_failure(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {one_line(exc)}"


def default_workers() -> int:
    """The CPUs this process may run on."""
    try:
        n = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        n = os.cpu_count() or 1
    return max(1, n)


def import_ray() -> Any:
    """``import ray``, or a :class:`MissingDependencyError` naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise MissingDependencyError(
            'backend="ray" needs Ray, which is not installed: pip install "avnsi-gym[ray]"'
        ) from None
    return ray


def _exit_with_parent(parent_pid: int, period_s: float = 0.5) -> None:
    """Pool-worker initializer: leave when the parent process is gone (killed), instead of idling forever; leave
    Ctrl-C to the parent (which stops the pool and says what was kept), instead of a traceback per worker."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(period_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def execute(
    fn: Callable[[J], Any],
    jobs: Sequence[J],
    *,
    workers: int,
    on_result: Callable[[J, Any], None],
    backend: str = "local",
    ray_address: str | None = None,
) -> list[tuple[J, str]]:
    """Run ``fn(job)`` for every job; ``on_result(job, result)`` as each finishes; return the failures."""
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; available: {', '.join(BACKENDS)}")
    if backend == "ray":
        return _execute_ray(fn, jobs, workers, ray_address, on_result)
    if workers <= 1 or len(jobs) <= 1:
        return _execute_here(fn, jobs, on_result)
    return _execute_pool(fn, jobs, workers, on_result)


def _execute_here(fn: Callable[[J], Any], jobs: Sequence[J], on_result: Callable[[J, Any], None]):
    failures: list[tuple[J, str]] = []
    for job in jobs:
        try:
            result = fn(job)
        except Exception as exc:  # reported with the job after the rest has run
            failures.append((job, describe_failure(exc)))
            continue
        on_result(job, result)
    return failures


def _execute_pool(fn: Callable[[J], Any], jobs: Sequence[J], workers: int, on_result: Callable[[J, Any], None]):
    failures: list[tuple[J, str]] = []
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=get_context("spawn"),
        initializer=_exit_with_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(fn, job): job for job in jobs}
        for fut in as_completed(futures):
            try:
                result = fut.result()
            except Exception as exc:
                failures.append((futures[fut], describe_failure(exc)))
                continue
            on_result(futures[fut], result)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return failures


def _execute_ray(
    fn: Callable[[J], Any],
    jobs: Sequence[J],
    workers: int,
    address: str | None,
    on_result: Callable[[J, Any], None],
) -> list[tuple[J, str]]:
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
        started = True
    failures: list[tuple[J, str]] = []
    pending: list[Any] = []
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(fn)
        refs = {task.remote(job): job for job in jobs}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    result = ray.get(ref)
                except Exception as exc:  # a RayTaskError wraps the worker's exception
                    failures.append((refs[ref], describe_failure(getattr(exc, "cause", None) or exc)))
                    continue
                on_result(refs[ref], result)
    finally:
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref)
        if started:
            ray.shutdown()
    return failures
