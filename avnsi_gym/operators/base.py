"""The ``Operator`` protocol and the registry of operators by name."""

from __future__ import annotations

import inspect
from collections.abc import Callable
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
