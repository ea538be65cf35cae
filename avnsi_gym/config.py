"""Typed, validated configuration loaded from YAML.

Every config is a frozen dataclass whose fields carry their units in the name or docstring.
``load_config(Cls, source, overrides)`` accepts a shipped preset name, a path to a YAML file
or a mapping, applies overrides, and raises :class:`ConfigError` naming the file, the key and
what was expected on an unknown key, a wrong type or an out-of-range value.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
import re
import reprlib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import yaml

from avnsi_gym.resources import configs_dir


class ConfigError(ValueError):
    """A config file or mapping has an unknown key, a wrong type or an out-of-range value."""


T = TypeVar("T")


def field(default: Any, *, lo: float | None = None, hi: float | None = None, length: int | None = None):
    """A dataclass field with an allowed range [lo, hi] (for numbers and each list entry)."""
    if isinstance(default, list):
        return dataclasses.field(
            default_factory=lambda d=default: list(d), metadata={"lo": lo, "hi": hi, "length": length}
        )
    return dataclasses.field(default=default, metadata={"lo": lo, "hi": hi, "length": length})


#: the longest value an error message echoes [characters]
MAX_ECHO_CHARS = 200
#: a YAML document may expand (aliases counted at every use) to at most this many values
MAX_YAML_VALUES = 100_000
#: and nest at most this deep
MAX_YAML_DEPTH = 64
_ECHO = reprlib.Repr()
_ECHO.maxlevel, _ECHO.maxlist, _ECHO.maxtuple, _ECHO.maxdict = 3, 8, 8, 8
_ECHO.maxstring = _ECHO.maxother = _ECHO.maxlong = MAX_ECHO_CHARS // 2


def echo(value: Any) -> str:
    """``repr(value)`` for an error message: nesting, lists and strings abbreviated, at most
    :data:`MAX_ECHO_CHARS` characters (a huge or alias-expanded YAML value is never printed in full)."""
    text = _ECHO.repr(value)
    return text if len(text) <= MAX_ECHO_CHARS else text[: MAX_ECHO_CHARS - 3] + "..."


def _where(origin: str, key: str) -> str:
    return f"{origin}: key '{key}'"


def _check_number(value: Any, origin: str, key: str, meta: Mapping[str, Any], integer: bool = False) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{_where(origin, key)} must be {kind}, got {echo(value)} ({type(value).__name__})")
    if integer and not float(value).is_integer():
        raise ConfigError(f"{_where(origin, key)} must be an integer, got {echo(value)}")
    if not math.isfinite(float(value)):
        raise ConfigError(f"{_where(origin, key)} must be finite, got {echo(value)}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        rng = f"[{'-inf' if lo is None else lo}, {'inf' if hi is None else hi}]"
        raise ConfigError(f"{_where(origin, key)} = {echo(value)} is out of range; allowed {rng}")
    return int(value) if integer else float(value)


def _coerce(value: Any, tp: Any, origin: str, key: str, meta: Mapping[str, Any]) -> Any:
    org = typing.get_origin(tp)
    if tp is float:
        return _check_number(value, origin, key, meta)
    if tp is int:
        return _check_number(value, origin, key, meta, integer=True)
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{_where(origin, key)} must be true or false, got {echo(value)}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{_where(origin, key)} must be a string, got {echo(value)}")
        return value
    if org is list:
        (inner,) = typing.get_args(tp)
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{_where(origin, key)} must be a list, got {echo(value)}")
        n = meta.get("length")
        if n is not None and len(value) != n:
            raise ConfigError(f"{_where(origin, key)} must have {n} entries, got {len(value)}")
        return [_coerce(v, inner, origin, f"{key}[{i}]", meta) for i, v in enumerate(value)]
    if org is typing.Union or str(org) == "<class 'types.UnionType'>":
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(value, args[0], origin, key, meta)
    if dataclasses.is_dataclass(tp):
        return build_config(tp, value, origin, prefix=f"{key}.")
    raise TypeError(f"unsupported config field type {tp!r}")  # a programming error, not user input


def build_config(cls: type[T], data: Any, origin: str, prefix: str = "") -> T:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{origin}: {prefix.rstrip('.') or 'top level'} must be a mapping, got {echo(data)}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{origin}: unknown key '{prefix}{unknown[0]}'; allowed keys: {', '.join(sorted(fields))}")
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _coerce(value, hints[name], origin, prefix + name, fields[name].metadata)
    obj = cls(**kwargs)
    post = getattr(obj, "validate", None)
    if post is not None:
        try:
            post()
        except ConfigError as exc:
            raise ConfigError(f"{origin}: {exc}") from None
    return obj


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects duplicate keys, documents that expand (through aliases) to more than
    :data:`MAX_YAML_VALUES` values or nest deeper than :data:`MAX_YAML_DEPTH`, and reads ``1e3`` as a number
    (YAML 1.2), not the string '1e3'."""

    def compose_document(self):
        node = super().compose_document()
        _check_expanded_size(node)
        return node


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _check_expanded_size(root: yaml.Node) -> None:
    """Count the values a document stands for, every use of an alias in full (iteratively: no recursion)."""
    size: dict[int, int] = {}  # id(node) -> values it expands to, once known
    open_: set[int] = set()
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, children_done = stack.pop()
        if depth > MAX_YAML_DEPTH:
            raise yaml.YAMLError(f"the document nests more than {MAX_YAML_DEPTH} levels deep")
        key = id(node)
        if children_done:
            open_.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in _children(node))
            if size[key] > MAX_YAML_VALUES:
                raise yaml.YAMLError(
                    f"the document expands to more than {MAX_YAML_VALUES} values (aliases counted at every use)"
                )
            continue
        if key in size:
            continue
        if key in open_:
            raise yaml.YAMLError("an alias refers to a value that contains it (a recursive structure)")
        open_.add(key)
        stack.append((node, depth, True))
        stack.extend((c, depth + 1, False) for c in _children(node) if id(c) not in size)


def _mapping_without_duplicates(loader, node, deep=False):
    seen = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=True)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {echo(key)} (first on line {seen[key] + 1})", key_node.start_mark
            )
        seen[key] = key_node.start_mark.line
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)


def read_yaml(path: str | Path) -> Any:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{path}: not UTF-8 text (byte {exc.start}: {exc.object[exc.start : exc.start + 1]!r})"
        ) from None
    try:
        data = yaml.load(text, Loader=_Loader)
    except RecursionError:
        raise ConfigError(f"{path}: malformed YAML: nested too deeply (more than {MAX_YAML_DEPTH} levels)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
        raise ConfigError(f"{path}: malformed YAML{where}: {problem}") from None
    if data is None:  # an empty (or comments-only) file is almost always a mistake: say so, do not run defaults
        raise ConfigError(f"{path}: the file is empty (no config keys); omit the config to use the defaults")
    return data


def looks_like_path(source: str) -> bool:
    """Whether a config source names a file (ends in .yaml/.yml or has a folder part) rather than a preset."""
    return source.endswith((".yaml", ".yml")) or "/" in source or os.sep in source


def source_path(kind: str, source: str | Path) -> Path:
    """The YAML file a config source names: the path itself, or the shipped preset ``configs/<kind>/<name>.yaml``."""
    s = str(source)
    return Path(s) if looks_like_path(s) else preset_path(kind, s)


def preset_path(kind: str, name: str) -> Path:
    """Path of the shipped preset ``configs/<kind>/<name>.yaml``."""
    return configs_dir() / kind / f"{name}.yaml"


def list_presets(kind: str) -> list[str]:
    return sorted(p.stem for p in (configs_dir() / kind).glob("*.yaml"))


def merge(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive dict merge; ``over`` wins."""
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out


def load_config(
    cls: type[T],
    kind: str,
    source: str | Path | Mapping[str, Any] | T | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> T:
    """Build config ``cls`` from a preset name of ``configs/<kind>/``, a YAML path, a mapping or an instance.

    ``None`` means the preset ``default``. ``overrides`` (a mapping) is merged on top.
    """
    if isinstance(source, cls):
        if not overrides:
            return source
        source = dataclasses.asdict(source)
    origin = f"{kind} config"
    if source is None:
        source = "default"
    if isinstance(source, (str, Path)):
        s = str(source)
        path = source_path(kind, s)
        if not path.is_file():
            known = ", ".join(list_presets(kind))
            raise ConfigError(f"unknown {kind} config {s!r}: no file {path}; shipped presets: {known}")
        data = read_yaml(path)
        origin = str(path)
    elif isinstance(source, Mapping):
        data = dict(source)
    else:
        raise ConfigError(f"{kind} config must be a preset name, a YAML path or a mapping, got {echo(source)}")
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(f"{origin}: overrides must be a mapping of config keys, got {echo(overrides)}")
    if overrides:
        if not isinstance(data, Mapping):
            raise ConfigError(f"{origin}: top level must be a mapping")
        data = merge(data, overrides)
        origin = f"{origin} (with overrides)"
    return build_config(cls, data, origin)
