"""``HumanModel``: wrap any operator in a simple model of a human's motor output.

Per control tick, in this order:

1. **reaction delay** ``delay_s``: a FIFO of the inner operator's actions, ``n = round(delay_s / dt)``
   whole ticks long (primed with zeros), so the output at tick k uses the inner action of tick k - n;
2. **first-order lag** with time constant ``lag_tau_s``: ``y_k = y_{k-1} + alpha (x_k - y_{k-1})``,
   ``alpha = 1 - exp(-dt / tau)`` (exact discretisation for an input held over the tick, so ``y_k`` is the
   lag's state at the end of tick k: a unit step entering at tick 0 gives ``y_k = 1 - exp(-(k+1) dt / tau)``,
   63 % once ``(k+1) dt = tau``); ``tau = 0`` passes the input through;
3. **tremor**: Gaussian noise of std ``tremor_std`` [action units] per joint, drawn from a
   :class:`numpy.random.Generator` seeded by ``reset(seed)`` (never the global ``np.random``);
4. **effort saturation**: clipped to ``|action| <= max_effort``.

Config: :class:`HumanModelConfig`, preset ``configs/operators/human_model.yaml``. Registered names:
``human`` (kwarg ``inner``, the name of the wrapped operator, and ``inner_kwargs``) and ``human_paper``
(the model around the ``paper`` operator).
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from avnsi_gym.config import field, load_config
from avnsi_gym.operators.base import Operator, make_operator, register_operator
from avnsi_gym.robot import ur5

#: the shipped preset of ``configs/operators/``
DEFAULT_PRESET = "human_model"


@dataclass(frozen=True)
class HumanModelConfig:
    """Reaction delay, lag, tremor and effort limit of :class:`HumanModel`."""

    #: reaction delay [s], rounded to whole control ticks
    delay_s: float = field(0.2, lo=0.0, hi=10.0)
    #: time constant of the first-order lag [s]; 0 = no lag
    lag_tau_s: float = field(0.15, lo=0.0, hi=100.0)
    #: std of the Gaussian tremor per joint and tick [action units]
    tremor_std: float = field(0.01, lo=0.0, hi=1.0)
    #: largest |action| produced [action units]
    max_effort: float = field(0.8, lo=0.0, hi=1.0)


def load_human_config(
    source: str | Path | Mapping[str, Any] | HumanModelConfig | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> HumanModelConfig:
    """A preset name of ``configs/operators``, a YAML path, a mapping or a config (``None``: the shipped preset)."""
    return load_config(HumanModelConfig, "operators", DEFAULT_PRESET if source is None else source, overrides)


def lag_alpha(dt_s: float, tau_s: float) -> float:
    """Exact discretisation of ``tau y' = x - y`` for an input held over ``dt_s``: ``1 - exp(-dt/tau)``."""
    return 1.0 if tau_s <= 0.0 else 1.0 - math.exp(-dt_s / tau_s)


class HumanModel:
    """Delay, lag, tremor and saturation around ``inner`` (any :class:`Operator`).

    Args:
        env: the avnsi_gym env (its unwrapped env supplies ``dt_s``).
        inner: the operator whose intent is delayed, lagged, perturbed and saturated.
        config: see :func:`load_human_config`.
        overrides: mapping merged on top of ``config`` (e.g. ``{"delay_s": 0.3}``).
    """

    def __init__(
        self,
        env: Any,
        inner: Operator,
        config: str | Path | Mapping[str, Any] | HumanModelConfig | None = None,
        overrides: Mapping[str, Any] | None = None,
    ):
        if not (callable(getattr(inner, "act", None)) and callable(getattr(inner, "reset", None))):
            raise ValueError(f"inner must be an operator with reset() and act(), got {inner!r}")
        self.inner = inner
        self.config = load_human_config(config, overrides)
        self.dt_s = float(env.unwrapped.dt_s)
        self.delay_ticks = int(round(self.config.delay_s / self.dt_s))
        self.alpha = lag_alpha(self.dt_s, self.config.lag_tau_s)
        self._rng = np.random.default_rng()
        self._clear()

    def _clear(self) -> None:
        zero = np.zeros(ur5.N_JOINTS)
        self._fifo: collections.deque[np.ndarray] = collections.deque(
            [zero.copy() for _ in range(self.delay_ticks)], maxlen=self.delay_ticks + 1
        )
        self._lagged = zero.copy()

    @property
    def delay_applied_s(self) -> float:
        """The delay actually applied: ``delay_s`` rounded to whole ticks [s]."""
        return self.delay_ticks * self.dt_s

    def reset(self, seed: int | None = None) -> None:
        """Empty the delay line and the lag, reseed the tremor, reset the inner operator with the same seed."""
        self._rng = np.random.default_rng(seed)
        self._clear()
        self.inner.reset(seed)

    def act(self, obs, info) -> np.ndarray:
        x = np.asarray(self.inner.act(obs, info), dtype=float).reshape(ur5.N_JOINTS)
        self._fifo.append(x)
        delayed = self._fifo.popleft()
        self._lagged = self._lagged + self.alpha * (delayed - self._lagged)
        out = self._lagged
        if self.config.tremor_std > 0.0:
            out = out + self.config.tremor_std * self._rng.standard_normal(ur5.N_JOINTS)
        m = self.config.max_effort
        return np.clip(out, -m, m).astype(np.float32)


def make_human(
    env: Any,
    inner_name: str,
    config: str | Path | Mapping[str, Any] | HumanModelConfig | None = None,
    inner_kwargs: Mapping[str, Any] | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> HumanModel:
    """:class:`HumanModel` around the registered operator ``inner_name`` (built with ``inner_kwargs``)."""
    return HumanModel(env, make_operator(inner_name, env, **dict(inner_kwargs or {})), config, overrides)


@register_operator("human")
def _human(
    env: Any,
    inner: str = "none",
    inner_kwargs: Mapping[str, Any] | None = None,
    config: str | Path | Mapping[str, Any] | HumanModelConfig | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> HumanModel:
    if inner in ("human", "human_paper"):
        raise ValueError(f"inner operator {inner!r} is already a human model")
    return make_human(env, inner, config, inner_kwargs, overrides)


@register_operator("human_paper")
def _human_paper(
    env: Any,
    config: str | Path | Mapping[str, Any] | HumanModelConfig | None = None,
    overrides: Mapping[str, Any] | None = None,
    profile: str | None = None,
    paper_config: str | None = None,
) -> HumanModel:
    """The human model around the ``paper`` operator (``profile``, ``paper_config``: the paper operator's)."""
    return make_human(env, "paper", config, {"profile": profile, "config": paper_config}, overrides)
