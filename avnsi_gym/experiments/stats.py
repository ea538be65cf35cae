"""Statistics shared by the experiments: bootstrap confidence intervals with a fixed seed."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

CI_LEVEL = 0.95
CI_RESAMPLES = 9999
CI_SEED = 20240601


def bootstrap_ci(
    values: Iterable[Any],
    level: float = CI_LEVEL,
    n_resamples: int = CI_RESAMPLES,
    seed: int = CI_SEED,
    statistic: Callable[..., Any] = np.mean,
) -> list[float] | None:
    """Bootstrap CI of ``statistic`` (default the mean; it must take ``axis=``), by scipy.stats.bootstrap:
    BCa, percentile where BCa is undefined, fixed seed.

    None and non-finite values are left out; no value gives None; one value or a constant sample ``c``
    gives ``[c, c]``. The interval always contains the sample's own statistic.
    """
    x = np.asarray([float(v) for v in values if v is not None and math.isfinite(float(v))], dtype=float)
    if x.size == 0:
        return None
    if x.size == 1 or np.all(x == x[0]):
        return [float(x[0]), float(x[0])]
    from scipy import stats

    lo = hi = math.nan
    for method in ("BCa", "percentile"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            kw = {"confidence_level": level, "n_resamples": n_resamples, "method": method, "vectorized": True}
            try:
                res = stats.bootstrap((x,), statistic, rng=np.random.default_rng(seed), **kw)
            except TypeError:  # scipy < 1.15: random_state instead of rng
                res = stats.bootstrap((x,), statistic, random_state=np.random.default_rng(seed), **kw)
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            break
    m = float(statistic(x))
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return [m, m]
    return [min(lo, m), max(hi, m)]
