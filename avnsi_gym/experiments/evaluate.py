"""Batch evaluation: operators x scenarios x episodes, resumable, with bootstrap confidence intervals.

``run_evaluation(env_id, operators, scenarios, episodes, seed, ...)`` runs every episode of the grid and
writes into ``out_dir``:

* ``episodes.csv``: one row per episode: ``operator, scenario, split, episode, seed, env`` and every key
  of the env's episode safety summary (``info["episode_safety"]``). Each row is appended, flushed and
  fsync'd as its episode finishes; when the grid is complete the file is rewritten atomically in a
  canonical order (operator, scenario, split, episode), so its content does not depend on the number of
  workers, the backend or on interruptions.
* ``summary.csv``, ``summary.md``: per operator x scenario (and per scenario group, pooled): episodes,
  collision rate (fraction of episodes with ``collision_count > 0``), means of min clearance, time below
  the safety margin, SSM violation time, task error RMS, intent effort and joint travel, each with a
  bootstrap 95 % CI (BCa, percentile where BCa is undefined; a constant sample gives ``[c, c]``).
* ``collision_rate.png``, ``min_clearance.png``, ``task_error.png``; ``evaluation.json`` (the run's
  arguments, checked on resume). All of these are replaced atomically.

**Scenarios.** An entry of ``scenarios`` is a shipped scenario name (run with its own default split),
``split:train`` / ``split:heldout`` (every *randomised* shipped scenario -- one with ``clutter``, a
``sweep`` or a start-pose range -- run with that ``scenario_split``; fixed scenarios such as
``paper_task1_coworker`` have no held-out variant and are not part of a split group: name them
directly), or a path to a scenario YAML file (its text in the ``scenario`` column; it runs with its own
default split; a changed file is refused on resume). Fixed scenarios get ``split = "fixed"``. A group
also gets a summary row ``scenario = "split:heldout"`` pooling its scenarios' episodes.

**Env per scenario.** A scenario whose ``tasks`` list names only ``circle`` runs in
``avnsi_gym/NullSpaceTrack-v0``; every other scenario in ``env_id``.

**Seeds.** Episode ``i`` of scenario ``s`` is reset with the seed drawn from
``numpy.random.SeedSequence([seed, zlib.crc32(s), i])`` (``s`` the ``scenario`` column's text), and the
operator with the same seed: every operator meets the same layouts and cameras, and the same ``seed``
gives the same table.

**Resume.** A rerun with the same ``out_dir`` skips the episodes already in ``episodes.csv`` (key:
operator, scenario, split, episode, seed) and never duplicates a row; a partial last line (a process
killed mid-write) is dropped. ``env_id``, ``seed``, ``sim_mode``, ``max_steps``, the keyword arguments
of an operator already run and the content of a scenario file already run must be the same as in
``evaluation.json`` (else ``ValueError``); operators, scenarios and episodes may be added (the summary
covers exactly the grid of the current call; fewer episodes summarise the first ones). Two evaluations
cannot write into one folder at once (lock file ``.evaluation.lock``).

**Backends.** ``local``: ``workers`` processes (``spawn`` context; ``workers=1`` runs in this
process). ``ray`` (``pip install "avnsi-gym[ray]"``): one Ray task per episode, on the cluster at
``address`` (``ray.init(address=...)``; avnsi-gym must be installed on its nodes) or on a local Ray
instance with ``workers`` CPUs; an already initialised Ray connection is used as it is. The rows are
the same as with ``local``.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import time
import zlib
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from avnsi_gym.config import looks_like_path
from avnsi_gym.experiments.executor import BACKENDS, MissingDependencyError, execute, import_ray, one_line
from avnsi_gym.experiments.io import atomic_savefig, atomic_write_json, atomic_write_text
from avnsi_gym.experiments.stats import CI_LEVEL, CI_RESAMPLES, bootstrap_ci
from avnsi_gym.operators.base import parse_operator_args

DEFAULT_ENV_ID = "avnsi_gym/NullSpaceReach-v0"
TRACK_ENV_ID = "avnsi_gym/NullSpaceTrack-v0"
DEFAULT_OUT_DIR = "evaluation_out"
SIM_MODES = ("kinematic", "dynamic")
SPLIT_PREFIX = "split:"
FIXED_SPLIT = "fixed"
#: operators that need a person at a terminal or a GUI: not for batch runs
INTERACTIVE_OPERATORS = ("keyboard", "gui_sliders")
KEY_COLUMNS = ("operator", "scenario", "split", "episode", "seed")
META_COLUMNS = (*KEY_COLUMNS, "env")
_INT_COLUMNS = ("episode", "seed")
#: keys of run_episode's result that are not part of the episode summary
_RUN_META = ("env", "scenario", "operator", "sim_mode", "seed")
FORMAT_VERSION = 1
#: summary metric -> (episodes.csv column, per-episode transform, label with unit)
METRICS: dict[str, tuple[str, Callable[[Any], float], str]] = {
    "collision_rate": ("collision_count", lambda v: float(v > 0), "collision rate"),
    "min_clearance_m": ("min_clearance_m", float, "min clearance [m]"),
    "time_below_margin_s": ("time_below_margin_s", float, "time below margin [s]"),
    "ssm_violation_time_s": ("ssm_violation_time_s", float, "SSM violation time [s]"),
    "task_error_rms_px": ("task_error_rms_px", float, "task error RMS [px]"),
    "effort": ("effort_rad", float, "intent effort [rad]"),
    "joint_travel_rad": ("joint_travel_rad", float, "joint travel [rad]"),
}
FILES = {
    "episodes": "episodes.csv",
    "summary_csv": "summary.csv",
    "summary_md": "summary.md",
    "arguments": "evaluation.json",
    "collision_rate_figure": "collision_rate.png",
    "min_clearance_figure": "min_clearance.png",
    "task_error_figure": "task_error.png",
}
LOCK_FILE = ".evaluation.lock"


# -- the plan ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Unit:
    """One scenario at one split: a ``scenario`` x ``split`` cell of the table."""

    label: str  #: the ``scenario`` column: a shipped name or the YAML path as given
    split: str  #: ``train``, ``heldout`` or ``fixed``
    source: Any  #: what the env gets as ``scenario``: a shipped name or the loaded ScenarioSpec
    scenario_split: str | None  #: the env's ``scenario_split`` (None for fixed scenarios)
    env_id: str
    sha256: str | None = None  #: of a user's YAML file

    @property
    def key(self) -> tuple[str, str]:
        return (self.label, self.split)


@dataclass(frozen=True)
class Job:
    """One episode (picklable: runs in a worker process or a Ray task)."""

    operator: str
    operator_kwargs: dict
    scenario: str
    split: str
    episode: int
    seed: int
    env_id: str
    source: Any
    scenario_split: str | None
    sim_mode: str
    max_steps: int | None

    @property
    def key(self) -> tuple[str, str, str, int, int]:
        return (self.operator, self.scenario, self.split, self.episode, self.seed)

    def describe(self) -> str:
        return (
            f"operator {self.operator!r}, scenario {self.scenario!r} ({self.split}), episode {self.episode}, "
            f"seed {self.seed}"
        )


def episode_seed(seed: int, scenario: str, episode: int) -> int:
    """The reset seed of episode ``episode`` of ``scenario`` (stable across processes, machines and runs)."""
    ss = np.random.SeedSequence([int(seed), zlib.crc32(scenario.encode("utf-8")), int(episode)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _is_randomised(spec: Any) -> bool:
    return spec.clutter is not None or spec.sweep is not None or spec.q_start_low_rad is not None


def _env_for(spec: Any, env_id: str) -> str:
    tasks = set(spec.tasks)
    return TRACK_ENV_ID if tasks == {"circle"} else env_id


def resolve_scenarios(scenarios: Sequence[str], env_id: str) -> tuple[list[Unit], dict[str, list[tuple[str, str]]]]:
    """The units (scenario x split) to run and the groups (``split:S`` -> unit keys); ValueError on a bad entry."""
    from avnsi_gym.scene.scenarios import SPLITS, load_scenario, scenario_names

    if isinstance(scenarios, str) or not scenarios:
        raise ValueError(f"scenarios must be a non-empty list of names, split:S or YAML paths, got {scenarios!r}")
    units: dict[tuple[str, str], Unit] = {}
    groups: dict[str, list[tuple[str, str]]] = {}
    shipped = scenario_names()
    for arg in scenarios:
        if not isinstance(arg, str) or not arg.strip():
            raise ValueError(f"a scenario must be a non-empty string, got {arg!r}")
        if arg.startswith(SPLIT_PREFIX):
            split = arg[len(SPLIT_PREFIX) :]
            if split not in SPLITS:
                raise ValueError(
                    f"unknown scenario group {arg!r}; available: {', '.join('split:' + s for s in SPLITS)}"
                )
            members = []
            for name in shipped:
                spec = load_scenario(name)
                if _is_randomised(spec):
                    u = Unit(name, split, name, split, _env_for(spec, env_id))
                    units.setdefault(u.key, u)
                    members.append(u.key)
            groups[arg] = members
        elif not looks_like_path(arg):
            if arg not in shipped:
                raise ValueError(
                    f"unknown scenario {arg!r}; shipped: {', '.join(shipped)}; or split:train, split:heldout, "
                    "or a scenario YAML path"
                )
            spec = load_scenario(arg)
            split = spec.split if _is_randomised(spec) else FIXED_SPLIT
            u = Unit(arg, split, arg, spec.split if _is_randomised(spec) else None, _env_for(spec, env_id))
            units.setdefault(u.key, u)
        else:
            path = Path(arg).expanduser()
            if not path.is_file():
                raise ValueError(f"scenario file {arg!r} not found")
            try:
                spec = load_scenario(str(path))
            except ValueError as exc:
                raise ValueError(f"scenario file {arg!r}: {one_line(exc)}") from None
            digest = hashlib.sha256(path.read_bytes()).hexdigest()
            split = spec.split if _is_randomised(spec) else FIXED_SPLIT
            u = Unit(arg, split, spec, spec.split if _is_randomised(spec) else None, _env_for(spec, env_id), digest)
            units.setdefault(u.key, u)
    return list(units.values()), groups


def _check_operators(operators: Sequence[str], operator_kwargs: dict | None) -> tuple[list[str], dict[str, dict]]:
    from avnsi_gym.operators import operator_names

    if isinstance(operators, str) or not operators:
        raise ValueError(f"operators must be a non-empty list of operator names, got {operators!r}")
    known = operator_names()
    out: list[str] = []
    for name in operators:
        if name not in known:
            raise ValueError(f"unknown operator {name!r}; available: {', '.join(known)}")
        if name in INTERACTIVE_OPERATORS:
            raise ValueError(f"operator {name!r} is interactive and cannot run in a batch evaluation")
        if name not in out:
            out.append(name)
    kwargs = dict(operator_kwargs or {})
    for name, kw in kwargs.items():
        if name not in out:
            raise ValueError(
                f"operator_kwargs names operator {name!r}, which is not evaluated; it maps operator name -> "
                f"keyword arguments, operators: {', '.join(out)}"
            )
        if not isinstance(kw, dict):
            raise ValueError(f"operator_kwargs[{name!r}] must be a dict of keyword arguments, got {kw!r}")
        try:
            json.dumps(kw, sort_keys=True)
        except (TypeError, ValueError):
            raise ValueError(f"operator_kwargs[{name!r}] must be JSON-serialisable, got {kw!r}") from None
    return out, {k: dict(v) for k, v in kwargs.items() if v}


def _check_operator_construction(operators: list[str], kwargs: dict[str, dict], env_ids: Iterable[str]) -> None:
    """Build each operator once per env (no episode): a bad keyword argument fails here, not in a worker."""
    import gymnasium as gym

    from avnsi_gym.operators import make_operator

    for env_id in sorted(set(env_ids)):
        env = gym.make(env_id)
        try:
            for name in operators:
                try:
                    op = make_operator(name, env, **kwargs.get(name, {}))
                except Exception as exc:  # any construction failure is a bad argument here
                    raise ValueError(
                        f"operator {name!r} with {kwargs.get(name, {})} cannot be built for {env_id}: {one_line(exc)}"
                    ) from None
                if hasattr(op, "close"):
                    op.close()
        finally:
            env.close()


# -- one episode (in a worker) ------------------------------------------------------------------------------------


def run_job(job: Job) -> dict[str, Any]:
    """Run one episode; return its episodes.csv row. Top level: picklable for process pools and Ray."""
    from avnsi_gym.experiments.run import run_episode

    env_kwargs = {"scenario_split": job.scenario_split} if job.scenario_split is not None else None
    result = run_episode(
        job.env_id,
        scenario=job.source,
        operator=job.operator,
        operator_kwargs=job.operator_kwargs,
        sim_mode=job.sim_mode,
        seed=job.seed,
        max_steps=job.max_steps,
        env_kwargs=env_kwargs,
    )
    row: dict[str, Any] = {
        "operator": job.operator,
        "scenario": job.scenario,
        "split": job.split,
        "episode": job.episode,
        "seed": job.seed,
        "env": job.env_id,
    }
    for k, v in result.items():
        if k not in _RUN_META:
            row[k] = v
    return row


# -- episodes.csv -------------------------------------------------------------------------------------------------


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return v
    from avnsi_gym.experiments.io import jsonable

    return json.dumps(jsonable(v), sort_keys=True)


def _parse(s: str) -> Any:
    if s == "":
        return None
    if s in ("True", "False"):
        return s == "True"
    try:
        return int(s)
    except ValueError:
        pass
    try:
        return float(s)
    except ValueError:
        return s


def _csv_line(values: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue()


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class EpisodeLog:
    """``episodes.csv``: read (dropping a partial last line), append durably, rewrite in canonical order."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.header: list[str] | None = None
        self.rows: dict[tuple, dict[str, str]] = {}  #: key -> raw string fields
        self.dropped_partial_line = False
        self._fd: int | None = None

    @staticmethod
    def key_of(raw: dict[str, str]) -> tuple:
        return (raw["operator"], raw["scenario"], raw["split"], int(raw["episode"]), int(raw["seed"]))

    def load(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):  # killed mid-write: drop the partial line, append from a clean end
            cut = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as fh:
                fh.truncate(cut)
                fh.flush()
                os.fsync(fh.fileno())
            data = data[:cut]
            self.dropped_partial_line = True
        if not data:
            return
        lines = list(csv.reader(io.StringIO(data.decode("utf-8"), newline="")))
        header = lines[0]
        missing = [c for c in META_COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{self.path} is not an evaluation episodes file (no column {missing[0]!r})")
        self.header = header
        for lineno, fields in enumerate(lines[1:], start=2):
            if len(fields) != len(header):
                raise ValueError(f"{self.path} line {lineno}: {len(fields)} fields, the header has {len(header)}")
            raw = dict(zip(header, fields, strict=True))
            try:
                key = self.key_of(raw)
            except ValueError:
                raise ValueError(f"{self.path} line {lineno}: episode and seed must be integers") from None
            self.rows.setdefault(key, raw)

    def append(self, row: dict[str, Any]) -> None:
        text = ""
        if self.header is None:
            self.header = list(row)
            text = _csv_line(self.header)
        elif set(row) != set(self.header):
            extra = sorted(set(row) ^ set(self.header))
            raise ValueError(
                f"{self.path} has columns that differ from this version's episode summary ({', '.join(extra)}); "
                "use a new out_dir"
            )
        raw = {k: _fmt(row[k]) for k in self.header}
        text += _csv_line([raw[k] for k in self.header])
        new = self._fd is None and not self.path.exists()
        if self._fd is None:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        buf = text.encode("utf-8")
        while buf:  # one write(2) in practice; a kill between writes leaves a partial line, dropped on load
            n = os.write(self._fd, buf)
            buf = buf[n:]
        os.fsync(self._fd)
        if new:
            _fsync_dir(self.path.parent)
        self.rows.setdefault(self.key_of(raw), raw)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def rewrite_sorted(self) -> None:
        """Replace the file atomically with the same rows in canonical order (operator, scenario, split, episode)."""
        self.close()
        if self.header is None:
            return
        order = sorted(self.rows, key=lambda k: (k[0], k[1], k[2], k[3], k[4]))
        text = _csv_line(self.header) + "".join(_csv_line([self.rows[k][c] for c in self.header]) for k in order)
        atomic_write_text(self.path, text)

    def parsed(self, key: tuple) -> dict[str, Any]:
        raw = self.rows[key]
        out: dict[str, Any] = {}
        for k, v in raw.items():
            if k in _INT_COLUMNS:
                out[k] = int(v)
            elif k in META_COLUMNS:
                out[k] = v
            else:
                out[k] = _parse(v)
        return out


def read_episodes(path: str | Path) -> list[dict[str, Any]]:
    """The rows of an ``episodes.csv`` with typed values (a partial last line is ignored, the file not changed)."""
    path = Path(path)
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
    lines = list(csv.reader(io.StringIO(data.decode("utf-8"), newline="")))
    if not lines:
        return []
    header = lines[0]
    out = []
    for fields in lines[1:]:
        row = {}
        for k, v in zip(header, fields, strict=True):
            row[k] = int(v) if k in _INT_COLUMNS else (v if k in META_COLUMNS else _parse(v))
        out.append(row)
    return out


# -- evaluation.json ----------------------------------------------------------------------------------------------


def _check_and_merge_arguments(path: Path, args: dict[str, Any], has_rows: bool) -> dict[str, Any]:
    """Refuse to resume into a folder made with different arguments; return the merged record to store."""
    if not path.exists():
        if has_rows:
            raise ValueError(
                f"{path.parent} has {FILES['episodes']} but no {FILES['arguments']}: not made by run_evaluation; "
                "use a new out_dir"
            )
        return args
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {one_line(exc)}") from None
    if not isinstance(old, dict) or old.get("format") != FORMAT_VERSION:
        raise ValueError(f"{path} was written by another version of the evaluation (format); use a new out_dir")
    for key in ("env_id", "seed", "sim_mode", "max_steps"):
        if old.get(key) != args[key]:
            raise ValueError(
                f"cannot resume into {path.parent}: it was made with {key}={old.get(key)!r}, this run has "
                f"{key}={args[key]!r}; use another out_dir"
            )
    old_kwargs = old.get("operator_kwargs", {})
    for op in args["operators"]:
        if op in old.get("operators", []) and old_kwargs.get(op, {}) != args["operator_kwargs"].get(op, {}):
            raise ValueError(
                f"cannot resume into {path.parent}: operator {op!r} was run with {old_kwargs.get(op, {})}, this run "
                f"has {args['operator_kwargs'].get(op, {})}; use another out_dir"
            )
    old_files = old.get("scenario_files", {})
    for label, digest in args["scenario_files"].items():
        if label in old_files and old_files[label] != digest:
            raise ValueError(
                f"cannot resume into {path.parent}: scenario file {label!r} changed since it was run; "
                "use another out_dir"
            )
    merged = dict(args)
    merged["operators"] = list(dict.fromkeys([*old.get("operators", []), *args["operators"]]))
    merged["scenarios"] = list(dict.fromkeys([*old.get("scenarios", []), *args["scenarios"]]))
    merged["episodes"] = max(int(old.get("episodes", 0)), args["episodes"])
    merged["operator_kwargs"] = {**old_kwargs, **args["operator_kwargs"]}
    merged["scenario_files"] = {**old_files, **args["scenario_files"]}
    return merged


@contextlib.contextmanager
def _folder_lock(out: Path):
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    fh = open(out / LOCK_FILE, "a")  # held for the whole run
    try:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ValueError(f"another evaluation is writing into {out}") from None
        yield
    finally:
        fh.close()


# -- statistics -----------------------------------------------------------------------------------------------------


def _metric_values(rows: list[dict[str, Any]], metric: str) -> list[float]:
    column, transform, _ = METRICS[metric]
    out = []
    for r in rows:
        v = r.get(column)
        if v is None or isinstance(v, str):
            continue
        v = transform(v)
        if math.isfinite(v):
            out.append(v)
    return out


def _summary_row(operator: str, scenario: str, split: str, env: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"operator": operator, "scenario": scenario, "split": split, "env": env}
    out["episodes"] = len(rows)
    for metric in METRICS:
        vals = _metric_values(rows, metric)
        out[metric] = float(np.mean(vals)) if vals else None
        out[f"{metric}_ci"] = bootstrap_ci(vals)
    return out


def _summarise(
    log: EpisodeLog, operators: list[str], units: list[Unit], groups: dict[str, list[tuple[str, str]]], jobs_by_key
) -> tuple[list[dict[str, Any]], dict[tuple[str, str, str], list[dict[str, Any]]]]:
    cells: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for key in jobs_by_key:
        if key in log.rows:
            op, label, split = key[:3]
            cells.setdefault((op, label, split), []).append(log.parsed(key))
    by_key = {u.key: u for u in units}
    rows = []
    for op in operators:
        for u in units:
            rows.append(_summary_row(op, u.label, u.split, u.env_id, cells.get((op, u.label, u.split), [])))
        for name, members in groups.items():
            pooled = [r for m in members for r in cells.get((op, *m), [])]
            envs = ",".join(sorted({by_key[m].env_id for m in members}))
            rows.append(_summary_row(op, name, name[len(SPLIT_PREFIX) :], envs, pooled))
    return rows, cells


def _summary_csv(rows: list[dict[str, Any]]) -> str:
    header = ["operator", "scenario", "split", "env", "episodes"]
    for m in METRICS:
        header += [m, f"{m}_ci_lo", f"{m}_ci_hi"]
    lines = [_csv_line(header)]
    for r in rows:
        vals = [r["operator"], r["scenario"], r["split"], r["env"], str(r["episodes"])]
        for m in METRICS:
            ci = r[f"{m}_ci"] or [None, None]
            vals += [_fmt(r[m]), _fmt(ci[0]), _fmt(ci[1])]
        lines.append(_csv_line(vals))
    return "".join(lines)


def _cell(v: float | None, ci: list[float] | None, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    if ci is None:
        return f"{v:.{digits}g}"
    return f"{v:.{digits}g} [{ci[0]:.{digits}g}, {ci[1]:.{digits}g}]"


def format_table(rows: list[dict[str, Any]], metrics: Sequence[str] | None = None) -> str:
    """The summary rows as a Markdown table (value [95 % CI])."""
    metrics = list(metrics or METRICS)
    head = ["operator", "scenario", "split", "episodes", *(METRICS[m][2] for m in metrics)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        vals = [r["operator"], f"`{r['scenario']}`", r["split"], str(r["episodes"])]
        vals += [_cell(r[m], r[f"{m}_ci"]) for m in metrics]
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines)


def _summary_md(rows: list[dict[str, Any]], args: dict[str, Any], groups: dict[str, list[tuple[str, str]]]) -> str:
    L = ["# Evaluation summary\n"]
    L.append(
        f"env `{args['env_id']}` (scenarios whose tasks name only `circle`: `{TRACK_ENV_ID}`), sim_mode "
        f"`{args['sim_mode']}`, seed {args['seed']}, {args['episodes']} episodes per operator and scenario"
        + (f", episodes cut at {args['max_steps']} ticks" if args["max_steps"] else "")
        + ". Episode i of scenario s is reset with SeedSequence([seed, crc32(s), i]): every operator meets the "
        "same layouts and cameras.\n"
    )
    for name, members in groups.items():
        L.append(f"`{name}` pools: {', '.join(f'`{m[0]}`' for m in members) or 'none'}.\n")
    L.append(
        f"Each cell: mean over the episodes [{CI_LEVEL:.0%} bootstrap CI of the mean, BCa, {CI_RESAMPLES} resamples, "
        "fixed seed]. Collision rate: fraction of episodes with at least one collision (collision_count > 0).\n"
    )
    L.append(format_table(rows))
    return "\n".join(L) + "\n"


# -- figures --------------------------------------------------------------------------------------------------------


def _figures(
    out: Path,
    rows: list[dict[str, Any]],
    cells: dict[tuple[str, str, str], list[dict[str, Any]]],
    operators: list[str],
    units: list[Unit],
) -> dict[str, str]:
    from matplotlib.figure import Figure

    colors = [f"C{i}" for i in range(10)]
    files = {}

    def label(scenario: str, split: str) -> str:
        return scenario if split in (FIXED_SPLIT,) or scenario.startswith(SPLIT_PREFIX) else f"{scenario}\n({split})"

    # collision rate with CIs, per scenario (and group) and operator
    cols = list(dict.fromkeys((r["scenario"], r["split"]) for r in rows))
    fig = Figure(figsize=(max(5.0, 1.4 * len(cols) * max(1, len(operators)) / 2 + 2), 4), constrained_layout=True)
    ax = fig.add_subplot()
    width = 0.8 / len(operators)
    for i, op in enumerate(operators):
        xs, ys, err = [], [], [[], []]
        for j, c in enumerate(cols):
            r = next(r for r in rows if r["operator"] == op and (r["scenario"], r["split"]) == c)
            if r["collision_rate"] is None:
                continue
            lo, hi = r["collision_rate_ci"]
            xs.append(j - 0.4 + width * (i + 0.5))
            ys.append(r["collision_rate"])
            err[0].append(r["collision_rate"] - lo)
            err[1].append(hi - r["collision_rate"])
        ax.bar(xs, ys, width, yerr=err, capsize=3, color=colors[i % 10], label=op)
        for x, y in zip(xs, ys, strict=True):
            ax.annotate(f"{y:.2f}", (x, y), xytext=(0, 2), textcoords="offset points", ha="center", fontsize=7)
    ax.set_xticks(range(len(cols)), [label(*c) for c in cols], fontsize=8)
    ax.set_ylabel("collision rate (episodes with a collision)")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"collision rate, {CI_LEVEL:.0%} bootstrap CI")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    files["collision_rate_figure"] = str(atomic_savefig(fig, out / FILES["collision_rate_figure"], dpi=120))

    def distributions(key: str, ylabel: str, title: str, groups: list[tuple[str, list[list[float]]]]) -> str:
        fig = Figure(figsize=(max(5.0, 1.2 * len(groups) * max(1, len(operators)) / 2 + 2), 4), constrained_layout=True)
        ax = fig.add_subplot()
        rng = np.random.default_rng(0)
        for j, (_, per_op) in enumerate(groups):
            for i, vals in enumerate(per_op):
                if not vals:
                    continue
                x = j - 0.4 + width * (i + 0.5)
                bp = ax.boxplot([vals], positions=[x], widths=width * 0.8, patch_artist=True, showfliers=False)
                for patch in bp["boxes"]:
                    patch.set_facecolor(colors[i % 10])
                    patch.set_alpha(0.35)
                ax.scatter(x + rng.uniform(-0.25, 0.25, len(vals)) * width, vals, s=8, color=colors[i % 10], zorder=3)
        for i, op in enumerate(operators):
            ax.scatter([], [], color=colors[i % 10], label=op)
        ax.set_xticks(range(len(groups)), [g[0] for g in groups], fontsize=8)
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(fontsize=8)
        ax.grid(axis="y", alpha=0.3)
        return str(atomic_savefig(fig, out / FILES[key], dpi=120))

    clearance = [
        (
            label(u.label, u.split),
            [_metric_values(cells.get((op, u.label, u.split), []), "min_clearance_m") for op in operators],
        )
        for u in units
    ]
    files["min_clearance_figure"] = distributions(
        "min_clearance_figure", "min clearance per episode [m]", "clearance distributions", clearance
    )
    errors = [
        (
            "all scenarios",
            [
                _metric_values([r for u in units for r in cells.get((op, u.label, u.split), [])], "task_error_rms_px")
                for op in operators
            ],
        )
    ]
    errors += [
        (
            label(u.label, u.split),
            [_metric_values(cells.get((op, u.label, u.split), []), "task_error_rms_px") for op in operators],
        )
        for u in units
    ]
    files["task_error_figure"] = distributions(
        "task_error_figure", "task error RMS per episode [px]", "task error by operator", errors
    )
    return files


# -- the run ----------------------------------------------------------------------------------------------------------


def _positive_int(name: str, v: Any, allow_none: bool = False) -> None:
    if v is None and allow_none:
        return
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
        raise ValueError(f"{name} must be a positive integer{' or None' if allow_none else ''}, got {v!r}")


def run_evaluation(
    env_id: str,
    operators: Sequence[str],
    scenarios: Sequence[str],
    episodes: int,
    seed: int,
    workers: int = 1,
    sim_mode: str = "kinematic",
    out_dir: str | Path = DEFAULT_OUT_DIR,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    operator_kwargs: dict[str, dict] | None = None,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Run ``episodes`` episodes of every operator on every scenario; write and return the summary (see module doc).

    ``operator_kwargs`` maps an operator name to its keyword arguments, e.g. ``{"repulsive": {"overrides": ...}}``.
    ``max_steps`` cuts every episode after that many ticks (None: the env's full episode). Returns
    ``{"rows": [...], "files": {...}, "episodes_run", "episodes_skipped", "dropped_partial_line", "wall_time_s"}``;
    raises ValueError on a bad argument before any episode runs, RuntimeError naming the episodes that failed.
    """
    start = time.perf_counter()
    import gymnasium as gym

    import avnsi_gym  # noqa: F401 - registers the env IDs

    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; available: {', '.join(BACKENDS)}")
    if sim_mode not in SIM_MODES:
        raise ValueError(f"unknown sim_mode {sim_mode!r}; available: {', '.join(SIM_MODES)}")
    _positive_int("episodes", episodes)
    _positive_int("workers", workers)
    _positive_int("max_steps", max_steps, allow_none=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if address is not None and backend != "ray":
        raise ValueError('address is for backend="ray"')
    try:
        gym.spec(env_id)
    except Exception:  # gymnasium raises its own error types
        raise ValueError(f"unknown env {env_id!r}; avnsi-gym registers {DEFAULT_ENV_ID}, {TRACK_ENV_ID}") from None
    ops, op_kwargs = _check_operators(operators, operator_kwargs)
    units, groups = resolve_scenarios(scenarios, env_id)
    if backend == "ray":
        import_ray()
    _check_operator_construction(ops, op_kwargs, {u.env_id for u in units})

    seed, episodes = int(seed), int(episodes)
    jobs = [
        Job(
            op,
            op_kwargs.get(op, {}),
            u.label,
            u.split,
            i,
            episode_seed(seed, u.label, i),
            u.env_id,
            u.source,
            u.scenario_split,
            sim_mode,
            max_steps,
        )
        for op in ops
        for u in units
        for i in range(episodes)
    ]
    jobs_by_key = {j.key: j for j in jobs}
    args = {
        "format": FORMAT_VERSION,
        "env_id": env_id,
        "seed": seed,
        "sim_mode": sim_mode,
        "max_steps": max_steps,
        "operators": ops,
        "operator_kwargs": op_kwargs,
        "scenarios": list(dict.fromkeys(scenarios)),
        "scenario_files": {u.label: u.sha256 for u in units if u.sha256},
        "episodes": episodes,
    }

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _folder_lock(out):
        log = EpisodeLog(out / FILES["episodes"])
        has_rows = log.path.exists() and log.path.stat().st_size > 0
        stored = _check_and_merge_arguments(out / FILES["arguments"], args, has_rows)
        log.load()
        atomic_write_json(out / FILES["arguments"], stored)

        todo = [j for j in jobs if j.key not in log.rows]
        skipped = len(jobs) - len(todo)

        def full_steps(j: Job) -> int:
            return max_steps or gym.spec(j.env_id).max_episode_steps or 0

        todo.sort(key=lambda j: -full_steps(j))  # longest first: better balance
        from tqdm import tqdm

        bar = tqdm(
            total=len(jobs), initial=skipped, desc="evaluation", unit="episode", disable=not progress, smoothing=0.1
        )

        def on_result(_job: Job, row: dict[str, Any]) -> None:
            log.append(row)
            bar.update(1)
            bar.set_postfix_str(f"{row['operator']} / {row['scenario']} #{row['episode']}", refresh=False)

        try:
            if not todo:
                failures = []
            else:
                failures = execute(
                    run_job, todo, workers=workers, on_result=on_result, backend=backend, ray_address=address
                )
        finally:
            bar.close()
            log.close()
        if failures:
            listed = "; ".join(f"{j.describe()}: {msg}" for j, msg in failures[:5])
            more = f" (and {len(failures) - 5} more)" if len(failures) > 5 else ""
            raise RuntimeError(
                f"{len(failures)} of {len(todo)} episodes failed, the others are in {log.path}: {listed}{more}"
            )
        log.rewrite_sorted()

        rows, cells = _summarise(log, ops, units, groups, jobs_by_key)
        atomic_write_text(out / FILES["summary_csv"], _summary_csv(rows))
        atomic_write_text(out / FILES["summary_md"], _summary_md(rows, args, groups))
        files = {
            k: str(out / v) for k, v in FILES.items() if k in ("episodes", "summary_csv", "summary_md", "arguments")
        }
        files.update(_figures(out, rows, cells, ops, units))
    return {
        "rows": rows,
        "files": files,
        "groups": {k: [list(m) for m in v] for k, v in groups.items()},
        "episodes_run": len(todo),
        "episodes_skipped": skipped,
        "dropped_partial_line": log.dropped_partial_line,
        "wall_time_s": time.perf_counter() - start,
    }


__all__ = [
    "BACKENDS",
    "METRICS",
    "MissingDependencyError",
    "bootstrap_ci",
    "episode_seed",
    "format_table",
    "parse_operator_args",
    "read_episodes",
    "resolve_scenarios",
    "run_evaluation",
]
