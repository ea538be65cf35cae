"""Collision rates of several `avnsi-gym evaluate` runs side by side: one group of bars per scenario (and the
pooled `split:heldout`), one bar per run, with 95 % Wilson intervals; each run is an ``episodes.csv`` under a label.

    python tools/plot_collision_rates.py --run "none=eval_none/episodes.csv" --run "agent=eval_agent/episodes.csv" \
        --out collision_rates.png

``--operator NAME`` picks one operator's rows of a file that holds several (``label=path:operator``).
``--avoidable`` counts only the episodes the oracle labelled avoidable (the ``avoidable`` column; unlabelled rows
are left out, and a scenario with none left is not drawn).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from avnsi_gym.experiments.evaluate.grid import DEFAULT_ENV_ID, resolve_scenarios  # noqa: E402
from avnsi_gym.experiments.io import atomic_savefig  # noqa: E402
from avnsi_gym.experiments.stats import wilson_ci  # noqa: E402

#: the shipped scenarios `split:heldout` pools (as `avnsi-gym evaluate` resolves it)
SPLIT_HELDOUT = tuple(u.label for u in resolve_scenarios(["split:heldout"], DEFAULT_ENV_ID)[0])


def parse_run(text: str) -> tuple[str, Path, str | None]:
    """``label=path[:operator]``; ValueError naming the problem."""
    label, sep, rest = text.partition("=")
    if not sep or not label or not rest:
        raise ValueError(f"--run must be label=path/to/episodes.csv[:operator], got {text!r}")
    path, _, operator = rest.partition(":")
    if not Path(path).is_file():
        raise ValueError(f"--run {label!r}: {path!r} is not a file")
    return label, Path(path), operator or None


def counts(path: Path, operator: str | None, avoidable: bool) -> dict[str, tuple[int, int]]:
    """Per scenario (and ``split:heldout`` when its three scenarios are all there): (collided, episodes)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    ops = {r["operator"] for r in rows}
    if operator is None and len(ops) > 1:
        raise ValueError(f"{str(path)!r} holds the operators {', '.join(sorted(ops))}: name one (label=path:operator)")
    rows = [r for r in rows if operator is None or r["operator"] == operator]
    if not rows:
        raise ValueError(f"{str(path)!r} has no rows of operator {operator!r}")
    if avoidable:
        rows = [r for r in rows if r.get("avoidable") == "True"]
    out: dict[str, list[int]] = {}
    for r in rows:
        k, n = out.setdefault(r["scenario"], [0, 0])
        out[r["scenario"]] = [k + (r["collided"] == "True"), n + 1]
    if all(s in out for s in SPLIT_HELDOUT):
        out["split:heldout"] = [sum(out[s][i] for s in SPLIT_HELDOUT) for i in (0, 1)]
    return {s: (k, n) for s, (k, n) in out.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run", action="append", required=True, help="label=path/to/episodes.csv[:operator]")
    parser.add_argument("--avoidable", action="store_true", help="only the episodes labelled avoidable")
    parser.add_argument("--out", type=Path, required=True, help="the figure (png, pdf, svg)")
    args = parser.parse_args(argv)
    try:
        runs = [parse_run(t) for t in args.run]
        data = {label: counts(path, op, args.avoidable) for label, path, op in runs}
    except ValueError as exc:
        parser.error(str(exc))
    scenarios = sorted({s for d in data.values() for s in d}, key=lambda s: (s.startswith("split:"), s))
    width = 0.8 / len(data)
    fig, ax = plt.subplots(figsize=(max(7.0, 1.6 * len(scenarios) * max(1, len(data) / 3)), 4.2))
    for j, (label, d) in enumerate(data.items()):
        x, y, lo, hi = [], [], [], []
        for i, s in enumerate(scenarios):
            if s not in d or d[s][1] == 0:
                continue
            k, n = d[s]
            ci = wilson_ci(k, n)
            x.append(i + (j - (len(data) - 1) / 2) * width)
            y.append(k / n)
            lo.append(k / n - ci[0])
            hi.append(ci[1] - k / n)
        ax.bar(x, y, width, yerr=[lo, hi], capsize=3, label=label)
    ax.set_xticks(np.arange(len(scenarios)), [s.replace("_", "\n", 1) for s in scenarios])
    ax.set_ylim(0.0, 1.0)
    ax.set_ylabel("collision rate" + (" on avoidable episodes" if args.avoidable else "") + " [95 % Wilson]")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncols=min(len(data), 4))
    fig.tight_layout()
    atomic_savefig(fig, args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
