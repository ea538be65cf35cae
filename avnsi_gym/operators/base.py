"""The ``Operator`` protocol and the registry of operators by name."""

from __future__ import annotations

import inspect
import json
from collections.abc import Callable, Iterable, Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Operator(Protocol):
    """Who produces the human intent: ``act`` returns an action in the env's units ([-1, 1]^6)."""

    def reset(self, seed: int | None = None) -> None: ...

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray: ...


_REGISTRY: dict[str, Callable[..., Operator]] = {}


def register_operator(name: str):
    """Class decorator: make an operator constructible by name with :func:`make_operator`."""

    def deco(cls):
        _REGISTRY[name] = cls
        return cls

    return deco


def operator_names() -> list[str]:
    return sorted(_REGISTRY)


def make_operator(name: str, env: Any, **kwargs) -> Operator:
    """Build operator ``name`` for ``env`` (its unwrapped env supplies d_max, dt and the task)."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown operator {name!r}; available: {', '.join(operator_names())}")
    factory = _REGISTRY[name]
    params = list(inspect.signature(factory).parameters.values())[1:]  # after env
    if not any(p.kind is p.VAR_KEYWORD for p in params):
        accepted = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
        unknown = sorted(set(kwargs) - set(accepted))
        if unknown:
            takes = f"it takes: {', '.join(accepted)}" if accepted else "it takes no arguments"
            raise ValueError(f"operator {name!r} has no argument(s) {', '.join(unknown)}; {takes}")
    return factory(env, **kwargs)


def parse_operator_args(items: Iterable[str] | None, operators: Sequence[str] | None = None) -> dict[str, dict]:
    """``--operator-arg`` strings -> ``{operator: {keyword: value}}``, for ``avnsi-gym run`` and ``evaluate``.

    An item is ``OPERATOR.KEY=VALUE`` or ``KEY=VALUE``; the value is parsed as JSON where it can be (numbers,
    lists, objects, true/false), else kept as the string; a repeated key keeps the last value. ``KEY=VALUE``
    belongs to the one operator of ``operators`` (``run``'s operator, an evaluation of one operator); with
    several operators, or none given, the item must name its operator. With ``operators`` given, ``OPERATOR``
    must be one of them. ValueError on a malformed item.
    """
    known = list(dict.fromkeys(operators)) if operators is not None else None
    out: dict[str, dict] = {}
    for item in items or []:
        head, sep, value = item.partition("=")
        op, dot, key = head.partition(".") if "." in head else ("", "", head)
        if not sep or not key or (dot and not op):
            raise ValueError(f"--operator-arg needs KEY=VALUE or OPERATOR.KEY=VALUE, got {item!r}")
        if not dot:
            if known is None or len(known) != 1:
                among = f" (operators: {', '.join(known)})" if known else ""
                raise ValueError(f"--operator-arg {item!r} must name its operator, OPERATOR.KEY=VALUE{among}")
            op = known[0]
        elif known is not None and op not in known:
            raise ValueError(
                f"--operator-arg {item!r} names operator {op!r}, which is not run; operators: {', '.join(known)}"
            )
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        out.setdefault(op, {})[key] = parsed
    return out
