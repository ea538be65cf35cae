"""``evaluation.json``: the arguments of the runs in a folder, checked when a run resumes there."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from avnsi_gym.experiments.evaluate.files import FILES
from avnsi_gym.experiments.evaluate.grid import Unit
from avnsi_gym.experiments.executor import one_line

FORMAT_VERSION = 1
#: arguments a resumed run must share with the folder's earlier runs
_FIXED_KEYS = ("env_id", "seed", "sim_mode", "max_steps")


def evaluation_arguments(
    env_id: str,
    seed: int,
    sim_mode: str,
    max_steps: int | None,
    operators: list[str],
    operator_kwargs: dict[str, dict],
    scenarios: Sequence[str],
    units: list[Unit],
    episodes: int,
) -> dict[str, Any]:
    """The record of one call, as stored in ``evaluation.json``."""
    return {
        "format": FORMAT_VERSION,
        "env_id": env_id,
        "seed": seed,
        "sim_mode": sim_mode,
        "max_steps": max_steps,
        "operators": operators,
        "operator_kwargs": operator_kwargs,
        "scenarios": list(dict.fromkeys(scenarios)),
        "scenario_files": {u.label: u.sha256 for u in units if u.sha256},
        "episodes": episodes,
    }


def _read(path: Path) -> dict[str, Any]:
    try:
        old = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {one_line(exc)}") from None
    if not isinstance(old, dict) or old.get("format") != FORMAT_VERSION:
        raise ValueError(f"{path} was written by another version of the evaluation (format); use a new out_dir")
    return old


def _check_resumable(old: dict[str, Any], args: dict[str, Any], folder: Path) -> None:
    for key in _FIXED_KEYS:
        if old.get(key) != args[key]:
            raise ValueError(
                f"cannot resume into {folder}: it was made with {key}={old.get(key)!r}, this run has "
                f"{key}={args[key]!r}; use another out_dir"
            )
    old_kwargs = old.get("operator_kwargs", {})
    for op in args["operators"]:
        if op in old.get("operators", []) and old_kwargs.get(op, {}) != args["operator_kwargs"].get(op, {}):
            raise ValueError(
                f"cannot resume into {folder}: operator {op!r} was run with {old_kwargs.get(op, {})}, this run "
                f"has {args['operator_kwargs'].get(op, {})}; use another out_dir"
            )
    old_files = old.get("scenario_files", {})
    for label, digest in args["scenario_files"].items():
        if label in old_files and old_files[label] != digest:
            raise ValueError(
                f"cannot resume into {folder}: scenario file {label!r} changed since it was run; use another out_dir"
            )


def _merge(old: dict[str, Any], args: dict[str, Any]) -> dict[str, Any]:
    merged = dict(args)
    merged["operators"] = list(dict.fromkeys([*old.get("operators", []), *args["operators"]]))
    merged["scenarios"] = list(dict.fromkeys([*old.get("scenarios", []), *args["scenarios"]]))
    merged["episodes"] = max(int(old.get("episodes", 0)), args["episodes"])
    merged["operator_kwargs"] = {**old.get("operator_kwargs", {}), **args["operator_kwargs"]}
    merged["scenario_files"] = {**old.get("scenario_files", {}), **args["scenario_files"]}
    return merged


def check_and_merge_arguments(path: Path, args: dict[str, Any], has_rows: bool) -> dict[str, Any]:
    """Refuse to resume into a folder made with different arguments; return the merged record to store."""
    if not path.exists():
        if has_rows:
            raise ValueError(
                f"{path.parent} has {FILES['episodes']} but no {FILES['arguments']}: not made by run_evaluation; "
                "use a new out_dir"
            )
        return args
    old = _read(path)
    _check_resumable(old, args, path.parent)
    return _merge(old, args)
