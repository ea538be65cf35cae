"""How closely a learner's intent follows an expert's on the states the learner visits, by clearance.

The learner drives; at every tick the expert is asked what it would do there (as DAgger labels), and the two
intents are compared, binned by the arm's minimum link clearance (``info["min_clearance_m"]``; the query radius when
nothing is near). Per bin: ticks, mean ``|d_expert|`` and ``|d_learner|``, mean ``|d_learner - d_expert|`` and the mean
cosine between the two (ticks where either is zero left out of the cosine). A collision count says how often the
learner collides where the bins are taken. This tells *where* a distilled operator departs from its teacher -- in
contact, near, or where only the teacher's look-ahead acts -- with far fewer episodes than a collision rate needs.

    python tools/imitation_agreement.py --learner policy --learner-arg path=agents/dagger_push \\
        --expert repulsive --scenarios moving_human@heldout --episodes 12 --out agreement

writes ``agreement.csv`` (one row per scenario and bin) and ``agreement.png`` into ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import io
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from avnsi_gym.experiments.evaluate.grid import DEFAULT_ENV_ID, Unit, resolve_scenarios  # noqa: E402
from avnsi_gym.experiments.io import atomic_savefig, atomic_write_text  # noqa: E402
from avnsi_gym.operators.base import parse_operator_args  # noqa: E402

#: minimum-clearance bin edges [m]: in contact, near, inside the env's default query radius, beyond it
DEFAULT_EDGES_M = (0.0, 0.1, 0.2, 0.29)
COLUMNS = ("scenario", "split", "bin", "ticks", "expert_norm", "learner_norm", "error_norm", "cosine")


def check_edges(edges: Sequence[float]) -> list[float]:
    """Strictly increasing finite bin edges; ValueError naming the problem."""
    out = [float(e) for e in edges]
    if not out or not np.all(np.isfinite(out)) or np.any(np.diff(out) <= 0):
        raise ValueError(f"--edges must be finite and strictly increasing, got {list(edges)}")
    return out


def bin_labels(edges: Sequence[float]) -> list[str]:
    """``(-inf, e0]``, ``(e0, e1]``, ..., ``(e_last, inf)`` as text."""
    bounds = [-np.inf, *edges, np.inf]
    pairs = zip(bounds[:-1], bounds[1:], strict=True)
    return [f"({lo:g}, {hi:g}]" if np.isfinite(hi) else f"({lo:g}, inf)" for lo, hi in pairs]


def agreement(clearance_m: np.ndarray, expert: np.ndarray, learner: np.ndarray, edges: Sequence[float]) -> list[dict]:
    """Per bin of ``clearance_m`` (ticks,) the comparison of ``expert`` and ``learner`` (ticks, 6) intents."""
    edges = check_edges(edges)
    clearance_m, expert, learner = np.asarray(clearance_m, float), np.asarray(expert, float), np.asarray(learner, float)
    if expert.shape != learner.shape or expert.ndim != 2 or len(clearance_m) != len(expert):
        raise ValueError(f"need (ticks,) clearances and two (ticks, n) intents, got {clearance_m.shape}, "
                         f"{expert.shape}, {learner.shape}")  # fmt: skip
    which = np.searchsorted(edges, clearance_m, side="left")  # bin k: (edges[k-1], edges[k]]
    ne, nl = np.linalg.norm(expert, axis=1), np.linalg.norm(learner, axis=1)
    err = np.linalg.norm(learner - expert, axis=1)
    both = (ne > 0) & (nl > 0)
    cos = np.where(both, np.einsum("ij,ij->i", expert, learner) / np.where(both, ne * nl, 1.0), np.nan)
    rows = []
    for k, label in enumerate(bin_labels(edges)):
        m = which == k
        n_cos = int(np.sum(m & both))
        rows.append({
            "bin": label, "ticks": int(m.sum()),
            "expert_norm": float(ne[m].mean()) if m.any() else float("nan"),
            "learner_norm": float(nl[m].mean()) if m.any() else float("nan"),
            "error_norm": float(err[m].mean()) if m.any() else float("nan"),
            "cosine": float(np.nanmean(cos[m])) if n_cos else float("nan"),
        })  # fmt: skip
    return rows


class Labelled:
    """An operator that acts as ``learner`` and asks ``expert`` at the same state first (as DAgger labels)."""

    def __init__(self, learner: Any, expert: Any):
        self.learner, self.expert = learner, expert
        self.d_expert: list[np.ndarray] = []
        self.d_learner: list[np.ndarray] = []

    def reset(self, seed: int | None = None) -> None:
        self.learner.reset(seed)
        self.expert.reset(seed)
        self.d_expert, self.d_learner = [], []

    def act(self, obs: dict[str, np.ndarray], info: dict[str, Any]) -> np.ndarray:
        self.d_expert.append(np.asarray(self.expert.act(obs, info), float))
        self.d_learner.append(np.asarray(self.learner.act(obs, info), float))
        return self.d_learner[-1].astype(np.float32)


def roll_out(unit: Unit, learner: tuple[str, dict], expert: tuple[str, dict], seed: int) -> dict[str, Any]:
    """One episode driven by ``learner`` and labelled by ``expert`` (name, keyword arguments): per tick the minimum
    link clearance [m] (``info["min_clearance_m"]`` of the state both were asked at) and both intents, and the
    episode's collision count."""
    import gymnasium as gym

    import avnsi_gym  # noqa: F401 - registers the env IDs
    from avnsi_gym.experiments.rollout import rollout
    from avnsi_gym.operators import make_operator

    kwargs = {"scenario": unit.source}
    if unit.scenario_split:
        kwargs["scenario_split"] = unit.scenario_split
    env = gym.make(unit.env_id, **kwargs)
    try:
        op = Labelled(make_operator(learner[0], env, **learner[1]), make_operator(expert[0], env, **expert[1]))
        traj = rollout(env, op, seed, record=("min_clearance_m",))
        collisions = int(env.unwrapped.episode_safety()["collision_count"])
    finally:
        env.close()
    return {"clearance_m": traj["min_clearance_m"][:-1], "expert": np.array(op.d_expert),
            "learner": np.array(op.d_learner), "collisions": collisions}  # fmt: skip


def write_csv(path: Path, rows: list[dict]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in COLUMNS})
    atomic_write_text(path, buf.getvalue())


def plot(path: Path, rows: list[dict], title: str) -> None:
    """Per scenario, the error and the cosine by clearance bin."""
    units = list(dict.fromkeys((r["scenario"], r["split"]) for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    width = 0.8 / len(units)
    for j, unit in enumerate(units):
        mine = [r for r in rows if (r["scenario"], r["split"]) == unit]
        x = np.arange(len(mine)) + (j - (len(units) - 1) / 2) * width
        name = f"{unit[0]}@{unit[1]}"
        axes[0].bar(x, [r["error_norm"] for r in mine], width, label=name)
        axes[1].bar(x, [r["cosine"] for r in mine], width, label=name)
    labels = list(dict.fromkeys(r["bin"] for r in rows))
    for ax, what in zip(axes, ("mean |d_learner - d_expert|", "mean cosine(d_learner, d_expert)"), strict=True):
        ax.set_xticks(np.arange(len(labels)), labels, fontsize=8)
        ax.set_xlabel("minimum link clearance [m]")
        ax.set_ylabel(what)
        ax.grid(axis="y", alpha=0.3)
    axes[1].set_ylim(-1, 1)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--learner", required=True, help="the operator that drives (e.g. policy)")
    p.add_argument("--learner-arg", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--expert", required=True, help="the operator asked at every visited state (e.g. repulsive)")
    p.add_argument("--expert-arg", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--scenarios", default="moving_human@heldout", help="as evaluate's --scenarios (comma-separated)")
    p.add_argument("--episodes", type=int, default=12, help="episodes per scenario (reset seeds seed .. seed+N-1)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--edges", default=",".join(f"{e:g}" for e in DEFAULT_EDGES_M), help="clearance bin edges [m]")
    p.add_argument("--out", type=Path, default=Path("agreement_out"))
    args = p.parse_args(argv)
    try:
        edges = check_edges([float(e) for e in args.edges.split(",")])
        if args.episodes < 1:
            raise ValueError(f"--episodes must be at least 1, got {args.episodes}")
        learner = (args.learner, parse_operator_args(args.learner_arg, [args.learner]).get(args.learner, {}))
        expert = (args.expert, parse_operator_args(args.expert_arg, [args.expert]).get(args.expert, {}))
        units, _ = resolve_scenarios([s for s in args.scenarios.split(",") if s], DEFAULT_ENV_ID)
    except ValueError as exc:
        p.error(str(exc))
    from tqdm.auto import tqdm

    rows = []
    with tqdm(total=len(units) * args.episodes, unit="ep") as bar:
        for unit in units:
            eps = []
            for i in range(args.episodes):
                eps.append(roll_out(unit, learner, expert, args.seed + i))
                bar.update(1)
            cat = {k: np.concatenate([e[k] for e in eps]) for k in ("clearance_m", "expert", "learner")}
            for r in agreement(cat["clearance_m"], cat["expert"], cat["learner"], edges):
                rows.append({"scenario": unit.label, "split": unit.split, **r})
            print(f"{unit.label}@{unit.split}: the learner collided in {sum(e['collisions'] > 0 for e in eps)} of "
                  f"{len(eps)} episodes")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "agreement.csv", rows)
    title = " ".join([args.learner, *args.learner_arg, "against", args.expert, *args.expert_arg])
    plot(args.out / "agreement.png", rows, title)
    for r in rows:
        print(f"{r['scenario']}@{r['split']} {r['bin']:>14s} ticks {r['ticks']:6d} |expert| {r['expert_norm']:.3f} "
              f"|learner| {r['learner_norm']:.3f} |error| {r['error_norm']:.3f} cos {r['cosine']:.2f}")  # fmt: skip
    print(f"wrote {args.out / 'agreement.csv'} and {args.out / 'agreement.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
