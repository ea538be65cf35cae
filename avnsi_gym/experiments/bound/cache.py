"""The label cache: one JSON file per episode, named by the sha256 of what the label depends on.

A label depends on the scenario (what its episode seeds derive from, ``Unit.seed_key``: a shipped name or the
sha256 of a file's content, and the resolved spec's content), the split, the env, the episode's reset seed, the
search settings, :data:`BOUND_VERSION`, and the code and presets that make the episode (:func:`code_identity`: a
sha256 over the package's Python sources and the shipped YAML presets, so a changed env, scene or search never
reads a stale label; the sources that only report, train or record, and the operators the search never runs, are
left out: :data:`LABEL_INDEPENDENT_SOURCES`).
Not on how a file's path is spelled, the episode's index, the output folder or the number of workers.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import warnings
from pathlib import Path
from typing import Any

from avnsi_gym.experiments.bound.search import BoundSettings
from avnsi_gym.experiments.io import atomic_write_json, jsonable

#: raise when a change of the search, the replay or the env makes cached labels stale
BOUND_VERSION = 2
#: the environment variable naming the cache folder (default ``~/.cache/avnsi-gym/bound``)
CACHE_ENV = "AVNSI_GYM_CACHE"
#: a label's fields and the types each may hold (None where it may be unknown)
LABEL_FIELDS: dict[str, tuple[type, ...]] = {
    "none_collided": (bool,),
    "first_contact_s": (float, type(None)),
    "assessed": (bool,),
    "avoidable": (bool, type(None)),
    "geometry": (str, type(None)),
    "oracle_margin_m": (float, type(None)),
    "path_clearance_m": (float, type(None)),
    "path_sim_clearance_m": (float, type(None)),
    "r_drift_m": (float, type(None)),
    "moving_r": (bool, type(None)),
    "speed_limit_rad_s": (float,),
    "time_s": (float,),
}


class BoundCacheWarning(UserWarning):
    """A cache file could not be used (unreadable, not a label, another key): the label is computed again."""


def default_cache_dir() -> Path:
    """``$AVNSI_GYM_CACHE``, else ``~/.cache/avnsi-gym/bound``."""
    env = os.environ.get(CACHE_ENV, "").strip()
    return Path(env).expanduser() if env else Path.home() / ".cache" / "avnsi-gym" / "bound"


def scenario_identity(unit: Any) -> dict[str, Any]:
    """What a unit's scenario is, for the key: its seed key and its resolved spec (without the description)."""
    from avnsi_gym.scene.scenarios import load_scenario

    spec = jsonable(dataclasses.asdict(load_scenario(unit.source)))
    spec.pop("description", None)
    return {"seed_key": unit.seed_key, "spec": spec}


#: package sources and preset folders that cannot change a label: what only reports, trains or runs around an
#: episode (the command line, evaluate's summary, figures and files, training, recording, plots, the demo and the
#: benchmark) and the operators the search never runs (it runs ``none``, from ``scripted.py``, and
#: ``planning.py``'s search): editing them keeps the cached labels. Paths relative to the package / configs folder.
LABEL_INDEPENDENT_SOURCES = (
    "cli.py",
    "envs/push_directions.py",
    "experiments/bench.py",
    "experiments/callbacks.py",
    "experiments/demo.py",
    "experiments/evaluate/__init__.py",
    "experiments/evaluate/figures.py",
    "experiments/evaluate/log.py",
    "experiments/evaluate/runner.py",
    "experiments/evaluate/summary.py",
    "experiments/imitation.py",
    "experiments/plots.py",
    "experiments/record/",
    "experiments/reproduce/",
    "experiments/run.py",
    "experiments/stats.py",
    "experiments/train.py",
    "operators/clairvoyant.py",
    "operators/grab_link.py",
    "operators/gui_sliders.py",
    "operators/human_model.py",
    "operators/keyboard.py",
    "operators/planner.py",
    "operators/policy.py",
    "operators/push_weight_policy.py",
    "operators/repulsive.py",
)
LABEL_INDEPENDENT_PRESETS = ("train/",)


def sources_identity(package: Path, configs: Path) -> str:
    """sha256 over ``package``'s ``*.py`` files and ``configs``' ``*.yaml`` presets (paths and bytes), without
    :data:`LABEL_INDEPENDENT_SOURCES` and :data:`LABEL_INDEPENDENT_PRESETS`."""
    h = hashlib.sha256()
    skipped = ((package, "*.py", LABEL_INDEPENDENT_SOURCES), (configs, "*.yaml", LABEL_INDEPENDENT_PRESETS))
    for root, pattern, skip in skipped:
        for path in sorted(root.rglob(pattern)):
            rel = path.relative_to(root).as_posix()
            if any(rel == s or (s.endswith("/") and rel.startswith(s)) for s in skip):
                continue
            h.update(rel.encode("utf-8") + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


@functools.cache
def code_identity() -> str:
    """:func:`sources_identity` of the installed package and its shipped presets: what makes an episode (env, scene,
    robot, controller, sensing, operators, scenario and safety presets) and the search."""
    from avnsi_gym.resources import configs_dir

    return sources_identity(Path(__file__).resolve().parents[2], configs_dir())


def label_identity(unit: Any, seed: int, settings: BoundSettings) -> dict[str, Any]:
    """Everything a label depends on, as plain JSON values."""
    return {
        "version": BOUND_VERSION,
        "code": code_identity(),
        "scenario": scenario_identity(unit),
        "split": unit.split,
        "env_id": unit.env_id,
        "sim_mode": "kinematic",
        "episode_seed": int(seed),
        "settings": settings.identity(),
    }


def key_of(identity: dict[str, Any]) -> str:
    """sha256 (hex) of the canonical JSON of ``identity`` (sorted keys, no spaces)."""
    text = json.dumps(jsonable(identity), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def label_problem(label: Any) -> str | None:
    """Why ``label`` is not a label (None: it is one)."""
    if not isinstance(label, dict):
        return "no label object"
    for name, types in LABEL_FIELDS.items():
        if name not in label:
            return f"no field {name!r}"
        v = label[name]
        if isinstance(v, int) and not isinstance(v, bool) and float in types:
            v = float(v)  # JSON writes 1.0 as 1.0, but a hand-edited 1 is a number too
        if not isinstance(v, types) or (isinstance(v, float) and not math.isfinite(v)):
            return f"field {name!r} holds {label[name]!r}"
    if (label["avoidable"] is None) == label["assessed"]:
        return "avoidable must be unknown exactly when the episode is not assessed"
    return None


class LabelCache:
    """The cache folder: :meth:`get` a label by key (None if absent or unusable), :meth:`put` one atomically."""

    def __init__(self, folder: str | Path | None = None):
        self.folder = Path(folder).expanduser() if folder is not None else default_cache_dir()
        self.corrupt: list[Path] = []  #: files found unusable (and recomputed) since this object was made

    def path(self, key: str) -> Path:
        """The file of ``key``: ``<folder>/<first two hex digits>/<key>.json``."""
        return self.folder / key[:2] / f"{key}.json"

    def get(self, key: str, identity: dict[str, Any]) -> dict[str, Any] | None:
        """The cached label of ``key``; None if there is none. A file that is unreadable, not a label or made for
        another identity warns (:class:`BoundCacheWarning`) and counts as absent."""
        path = self.path(key)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            return self._unusable(path, f"cannot read it ({type(exc).__name__})")
        if not isinstance(data, dict) or data.get("key") != key:
            return self._unusable(path, "it is not a label file of this key")
        if data.get("identity") != jsonable(identity):
            return self._unusable(path, "it was made for other settings")
        problem = label_problem(data.get("label"))
        if problem:
            return self._unusable(path, problem)
        label = data["label"]
        return {k: float(v) if isinstance(v, int) and not isinstance(v, bool) else v for k, v in label.items()}

    def _unusable(self, path: Path, why: str) -> None:
        self.corrupt.append(path)
        warnings.warn(f"bound cache file {path}: {why}; computing the label again", BoundCacheWarning, stacklevel=3)
        return None

    def put(self, key: str, identity: dict[str, Any], label: dict[str, Any]) -> Path:
        """Write ``label`` under ``key`` (atomically: a reader sees the old file or the new one)."""
        problem = label_problem(label)
        if problem:
            raise ValueError(f"not a bound label: {problem}")
        return atomic_write_json(self.path(key), {"key": key, "identity": identity, "label": label})
