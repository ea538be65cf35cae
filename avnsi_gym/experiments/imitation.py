"""Behaviour cloning and DAgger into a stable-baselines3 policy (``avnsi-gym train`` with ``algo: bc`` / ``dagger``).

Written against torch and SB3's own policy classes (the ``imitation`` library pins older gymnasium and SB3), so the
result is a normal PPO model: ``--operator policy:path=<run>`` loads it and ``init_from: <run>`` lets PPO continue.

* **Expert.** ``imitation.expert`` is an operator name (``clairvoyant``, ``planner``, ``repulsive``, ...; its
  config ``imitation.expert_config``) or, for ``bc`` only, a Minari dataset written by ``avnsi-gym record`` (its
  folder or its id under Minari's root).
* **Rounds.** Round ``i`` rolls out ``episodes_per_round`` episodes over the config's ``scenarios`` (cycled); at
  every step the expert is asked (it sees every state, so a stateful expert keeps its state) and its action is the
  label, while the action *executed* is the expert's with probability ``beta_i = beta_decay ** i`` and the
  learner's otherwise (Ross et al. 2011, DAgger). Round 0 is pure expert (``bc`` has one round). After each round the
  policy is trained for ``epochs`` passes over everything gathered so far, minimising the mean squared error between
  the policy's mean action (what ``--operator policy`` executes, deterministically) and the expert's, with Adam and
  ``weight_decay``, on observations normalised with statistics fixed after round 0 (saved as ``vecnormalize.pkl``,
  as VecNormalize would). The Gaussian's log-std is left at ``policy_kwargs.log_std_init`` (PPO's exploration when
  it continues, ``init_from``): a likelihood loss shrinks it until the policy is over-confident off the data.
* **The learner** acts in the rollouts as ``--operator policy`` does: the ``policy`` operator loads the last round's
  agent folder (``rounds/round_<i>``) in each worker.
* **Curves.** After every round the learner alone runs ``eval_episodes`` episodes of each ``eval.scenarios`` entry;
  ``imitation_curve.csv`` and ``learning_curve.png`` hold per round: samples, train and validation loss (the last
  tenth of the episodes is held out from fitting), evaluation return and collision rate.
* **Untrained baseline.** ``untrained/`` is an agent folder with the network's initial weights and the same
  normalisation: what "it learned" is measured against.

Every file is written atomically; per-round models are kept in ``rounds/``.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from avnsi_gym.config import ConfigError
from avnsi_gym.experiments.executor import execute
from avnsi_gym.experiments.io import atomic_savefig, atomic_write_json, atomic_write_text

IMITATION_ALGOS = ("BC", "DAGGER")
#: the share of episodes (the last ones) kept out of fitting for the validation loss
VALIDATION_FRACTION = 0.1


@dataclass(frozen=True)
class CollectJob:
    """One episode: the env, who acts (expert with probability ``beta``, else the learner) and who labels."""

    scenario: str
    env_id: str
    scenario_split: str
    env_kwargs: dict[str, Any]
    max_steps: int | None
    seed: int
    expert: str | None  #: operator name (None: no labels, an evaluation episode)
    expert_config: str | None
    beta: float
    #: the learner's agent folder, loaded by the ``policy`` operator (None: the expert acts throughout)
    learner: str | None
    round_index: int
    #: the env observes the push directions (a ``PushWeightPolicy`` learner)
    push_directions: bool = False
    push_ahead_s: tuple[float, ...] = ()


def _make_env(job: CollectJob):
    import gymnasium as gym

    import avnsi_gym  # noqa: F401 - registers the env IDs

    kwargs = dict(job.env_kwargs, scenario=job.scenario)
    if job.scenario_split:
        kwargs["scenario_split"] = job.scenario_split
    env = gym.make(job.env_id, max_episode_steps=job.max_steps, **kwargs)
    if job.push_directions:
        from avnsi_gym.envs.push_directions import PushDirectionObservation

        env = PushDirectionObservation(env, job.push_ahead_s)
    return env


def collect_episode(job: CollectJob) -> dict[str, Any]:
    """Roll out one episode of ``job``; flat observations, expert labels, return, whether it collided."""
    from gymnasium import spaces

    from avnsi_gym.operators import make_operator

    env = _make_env(job)
    try:
        learner = make_operator("policy", env, path=job.learner) if job.learner else None
        kwargs = {"config": job.expert_config} if job.expert_config else {}
        expert = make_operator(job.expert, env, **kwargs) if job.expert else None
        rng = np.random.default_rng([job.seed, job.round_index])
        obs, info = env.reset(seed=job.seed)
        if expert is not None:
            expert.reset(job.seed)
        X, Y, total = [], [], 0.0
        while True:
            x = spaces.flatten(env.observation_space, obs).astype(np.float32)
            a_exp = np.asarray(expert.act(obs, info), np.float32) if expert is not None else None
            if learner is not None and (a_exp is None or rng.random() >= job.beta):
                a = learner.act(obs, info)
            else:
                a = a_exp
            if a_exp is not None:
                X.append(x)
                Y.append(a_exp)
            obs, reward, terminated, truncated, info = env.step(a)
            total += float(reward)
            if terminated or truncated:
                break
        safety = env.unwrapped.episode_safety()
    finally:
        env.close()
    dim = spaces.flatdim(env.observation_space)
    return {
        "obs": np.asarray(X, np.float32).reshape(-1, dim),
        "actions": np.asarray(Y, np.float32).reshape(-1, 6),
        "return": total,
        "collided": bool(safety["collided"]),
    }


# -- the dataset expert -----------------------------------------------------------------------------------------------


def dataset_samples(source: str, obs_space: Any) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per-episode flat observations and actions of a Minari dataset (a folder or an id); the dataset's observation
    keys and shapes must be the env's."""
    from gymnasium import spaces

    from avnsi_gym.experiments.record.dataset import load_dataset

    ds = load_dataset(source)
    X, Y = [], []
    for ep in ds.iterate_episodes():
        obs = ep.observations
        if not isinstance(obs, dict) or set(obs) != set(obs_space.spaces):
            got = sorted(obs) if isinstance(obs, dict) else type(obs).__name__
            raise ConfigError(
                f"dataset {source!r} has observations {got}, the env's are {sorted(obs_space.spaces)} "
                "(record it with the same env_kwargs)"
            )
        n = len(ep.actions)
        cols = []
        for key, sub in obs_space.spaces.items():
            if tuple(np.shape(obs[key])[1:]) != tuple(sub.shape):
                raise ConfigError(f"dataset {source!r}: observation {key!r} has shape {np.shape(obs[key])[1:]}")
            cols.append(np.asarray(obs[key][:n], np.float32).reshape(n, -1))
        X.append(np.concatenate(cols, axis=1))
        Y.append(np.clip(np.asarray(ep.actions, np.float32).reshape(n, -1), -1.0, 1.0))
    if not X:
        raise ConfigError(f"dataset {source!r} holds no episodes")
    flat = spaces.flatdim(obs_space)
    if X[0].shape[1] != flat:
        raise ConfigError(f"dataset {source!r}: flat observation size {X[0].shape[1]}, the env's is {flat}")
    return X, Y


# -- fitting ----------------------------------------------------------------------------------------------------------


def _mean_action(policy: Any, x: Any) -> Any:
    """The mean of ``policy``'s action distribution at the observations ``x`` (a tensor)."""
    return policy.get_distribution(x).distribution.mean


def fit_policy(
    policy: Any,
    X: np.ndarray,
    Y: np.ndarray,
    *,
    epochs: int,
    batch_size: int,
    lr: float,
    rng: np.random.Generator,
    weight_decay: float = 0.0,
) -> float:
    """``epochs`` passes of Adam on the mean squared error between ``policy``'s mean action at the (normalised)
    observations ``X`` and the expert's actions ``Y`` (the log-std is not trained); returns the last epoch's loss."""
    import torch

    params = [p for name, p in policy.named_parameters() if name != "log_std"]
    opt = torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    xt, yt = torch.as_tensor(X), torch.as_tensor(Y)
    policy.set_training_mode(True)
    last = float("nan")
    for _ in range(epochs):
        order = torch.as_tensor(rng.permutation(len(X)))
        losses = []
        for k in range(0, len(X), batch_size):
            idx = order[k : k + batch_size]
            loss = ((_mean_action(policy, xt[idx]) - yt[idx]) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
        last = float(np.mean(losses))
    policy.set_training_mode(False)
    return last


def action_mse(policy: Any, X: np.ndarray, Y: np.ndarray) -> float:
    """The mean squared error of ``policy``'s mean action against ``Y`` at ``X`` (no gradient); NaN for none."""
    import torch

    if len(X) == 0:
        return float("nan")
    with torch.no_grad():
        return float(((_mean_action(policy, torch.as_tensor(X)) - torch.as_tensor(Y)) ** 2).mean())


# -- the run ----------------------------------------------------------------------------------------------------------


def check_imitation_config(origin: str, cfg: Any) -> None:
    """What an imitation config must hold (ConfigError naming the key)."""
    from avnsi_gym.operators import operator_names

    tc, im = cfg.train, cfg.train.imitation
    if tc.policy not in ("MlpPolicy", "PushWeightPolicy"):
        raise ConfigError(f"{origin}: key 'policy' must be 'MlpPolicy' or 'PushWeightPolicy' for algo {tc.algo}")
    if tc.residual.base != "none":
        raise ConfigError(f"{origin}: key 'residual.base' must be 'none' for algo {tc.algo} (a standalone policy)")
    live = im.expert in operator_names()
    if tc.algo.upper() == "DAGGER" and not live:
        raise ConfigError(
            f"{origin}: key 'imitation.expert' must be an operator name for dagger (it labels the learner's states), "
            f"got {im.expert!r}; operators: {', '.join(operator_names())}"
        )
    if tc.policy == "PushWeightPolicy" and not live:
        raise ConfigError(
            f"{origin}: key 'imitation.expert': a PushWeightPolicy learns from a live expert (an operator name; a "
            f"dataset's observations hold no push directions), got {im.expert!r}"
        )
    if tc.algo.upper() == "BC" and im.rounds != 1:
        raise ConfigError(f"{origin}: key 'imitation.rounds' must be 1 for bc (dagger has rounds), got {im.rounds}")
    if not live and not (Path(im.expert).expanduser().is_dir() or "/" in im.expert):
        raise ConfigError(
            f"{origin}: key 'imitation.expert' is neither an operator ({', '.join(operator_names())}) nor a Minari "
            f"dataset folder or id: {im.expert!r}"
        )


def _jobs(cfg: Any, entries: list, n: int, seeds: np.ndarray, expert: str | None, beta: float, learner, r: int):
    tc, im = cfg.train, cfg.train.imitation
    return [
        CollectJob(
            scenario=entries[k % len(entries)].scenario,
            env_id=entries[k % len(entries)].env_id or tc.env_id,
            scenario_split=entries[k % len(entries)].scenario_split,
            env_kwargs=dict(cfg.env_kwargs),
            max_steps=tc.max_episode_steps if expert else tc.eval.max_episode_steps or tc.max_episode_steps,
            seed=int(seeds[k]),
            expert=expert,
            expert_config=(im.expert_config or None) if expert else None,
            beta=beta,
            learner=None if learner is None else str(learner),
            round_index=r,
            push_directions=tc.policy == "PushWeightPolicy",
            push_ahead_s=tuple(tc.push_ahead_s),
        )
        for k in range(n)
    ]


def _run_jobs(jobs: list[CollectJob], workers: int, progress: bool, what: str) -> list[dict[str, Any]]:
    from tqdm.auto import tqdm

    results: dict[int, dict[str, Any]] = {}
    bar = tqdm(total=len(jobs), desc=what, unit="ep", disable=not progress, leave=False)
    index = {id(j): i for i, j in enumerate(jobs)}

    def done(job: CollectJob, res: dict[str, Any]) -> None:
        results[index[id(job)]] = res
        bar.update(1)

    failures = execute(collect_episode, jobs, workers=workers, on_result=done)
    bar.close()
    if failures:
        job, why = failures[0]
        raise RuntimeError(f"{what}: episode {job.scenario} seed {job.seed} failed: {why}")
    return [results[i] for i in range(len(jobs))]


class _Run:
    """State of one imitation run: the model, the aggregate dataset, the normalisation and the curve."""

    def __init__(self, cfg: Any, out: Path, model: Any, obs_space: Any, progress: bool):
        self.cfg, self.out, self.model, self.progress = cfg, out, model, progress
        self.obs_space = obs_space  #: the env's Dict observation space (a dataset's observations are checked on it)
        self.X: list[np.ndarray] = []
        self.Y: list[np.ndarray] = []
        self.stats_set = False  #: the observation statistics are round 0's, fixed
        self.curve: list[dict[str, Any]] = []
        self.rng = np.random.default_rng(cfg.train.seed)
        self.seed_rng = np.random.default_rng([cfg.train.seed, 1])

    def set_stats(self) -> None:
        """Normalisation from round 0's observations, fixed from then on (and in the model's VecNormalize)."""
        vn = self.model.get_vec_normalize_env()
        if vn is None or self.stats_set:
            return
        X = np.concatenate(self.X)
        mean, var = X.mean(0).astype(float), X.var(0).astype(float)
        raw = getattr(self.model.policy, "raw_observation_index", None)  # a PushWeightPolicy's push values
        if raw is not None:
            index = raw()
            mean[index], var[index] = 0.0, 1.0 - vn.epsilon
        vn.obs_rms.mean, vn.obs_rms.var, vn.obs_rms.count = mean, var, len(X)
        self.stats_set = True

    def normalized(self, X: list[np.ndarray]) -> np.ndarray:
        """The episodes' flat observations, stacked and normalised as the model's VecNormalize does (if any)."""
        vn = self.model.get_vec_normalize_env()
        stacked = np.concatenate(X) if X else np.zeros((0, self.model.observation_space.shape[0]), np.float32)
        return (stacked if vn is None else vn.normalize_obs(stacked)).astype(np.float32)

    def fit(self) -> tuple[float, float]:
        """Fit on all but the last tenth of the episodes; (train loss, validation loss)."""
        im = self.cfg.train.imitation
        n_val = int(math.floor(len(self.X) * VALIDATION_FRACTION)) if len(self.X) >= 10 else 0
        fit_eps = self.X[: len(self.X) - n_val], self.Y[: len(self.Y) - n_val]
        val_eps = self.X[len(self.X) - n_val :], self.Y[len(self.Y) - n_val :]
        Xf, Xv = self.normalized(fit_eps[0]), self.normalized(val_eps[0])
        Yv = np.concatenate(val_eps[1]) if n_val else np.zeros((0, 6), np.float32)
        loss = fit_policy(
            self.model.policy, Xf, np.concatenate(fit_eps[1]), epochs=im.epochs, batch_size=im.batch_size,
            lr=im.learning_rate, rng=self.rng, weight_decay=im.weight_decay,
        )  # fmt: skip
        return loss, action_mse(self.model.policy, Xv, Yv)

    def evaluate(self, r: int, agent: Path) -> tuple[float | None, float | None]:
        """Mean return and collision rate of the learner (its agent folder ``agent``) alone on the eval scenarios
        (None: no eval scenarios)."""
        tc = self.cfg.train
        n = tc.imitation.eval_episodes * len(tc.eval.scenarios)
        if n == 0:
            return None, None
        seeds = 10**6 + tc.seed * 10**4 + np.arange(n)  # the same episodes every round
        jobs = _jobs(self.cfg, tc.eval.scenarios, n, seeds, None, 0.0, agent, r)
        res = _run_jobs(jobs, tc.imitation.workers, self.progress, f"evaluate round {r}")
        return float(np.mean([x["return"] for x in res])), float(np.mean([x["collided"] for x in res]))


def _write_curve(out: Path, curve: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = list(curve[0])
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    w.writerows(curve)
    atomic_write_text(out / "imitation_curve.csv", buf.getvalue())
    r = [c["round"] for c in curve]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    axes[0].plot(r, [c["train_loss"] for c in curve], "o-", label="train")
    axes[0].plot(r, [c["validation_loss"] for c in curve], "s--", label="validation (held-out episodes)")
    axes[0].set_ylabel("action mean squared error")
    axes[1].plot(r, [c["eval_return"] for c in curve], "o-", color="C2")
    axes[1].set_ylabel("evaluation return (learner alone)")
    axes[2].plot(r, [c["eval_collision_rate"] for c in curve], "o-", color="C3")
    axes[2].set_ylabel("evaluation collision rate")
    axes[2].set_ylim(-0.05, 1.05)
    for ax in axes:
        ax.set_xlabel("round (0 = untrained for evaluations)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    atomic_savefig(fig, out / "learning_curve.png", dpi=110)
    plt.close(fig)


def _gather(run: _Run, r: int, beta: float) -> int:
    """Round ``r``'s expert-labelled episodes (or the dataset, for a dataset expert); returns the episodes added."""
    tc, im = run.cfg.train, run.cfg.train.imitation
    from avnsi_gym.operators import operator_names

    if im.expert not in operator_names():
        X, Y = dataset_samples(im.expert, run.obs_space)
        run.X += X
        run.Y += Y
        return len(X)
    learner = None if r == 0 or beta >= 1.0 else run.out / "rounds" / f"round_{r - 1}"  # the last round's fit
    seeds = run.seed_rng.integers(0, 2**31 - 1, im.episodes_per_round)
    jobs = _jobs(run.cfg, tc.scenarios, im.episodes_per_round, seeds, im.expert, beta, learner, r)
    res = _run_jobs(jobs, im.workers, run.progress, f"round {r}: expert {im.expert}, beta {beta:.2f}")
    for x in res:
        run.X.append(x["obs"])
        run.Y.append(x["actions"])
    return len(res)


def run_imitation(cfg: Any, out: Path, model: Any, obs_space: Any, progress: bool, save_agent: Any) -> dict[str, Any]:
    """Behaviour cloning / DAgger of ``cfg`` into ``model`` (a PPO model on the flattened env), written to ``out``.

    ``obs_space``: the env's Dict observation space; ``save_agent(model, folder)`` writes an agent folder (model,
    statistics, ``agent.json``).
    """
    tc, im = cfg.train, cfg.train.imitation
    t0 = time.perf_counter()
    run = _Run(cfg, out, model, obs_space, progress)
    rounds = 1 if tc.algo.upper() == "BC" else im.rounds
    for r in range(rounds):
        beta = 1.0 if tc.algo.upper() == "BC" else float(im.beta_decay**r)
        added = _gather(run, r, beta)
        run.set_stats()
        if r == 0:
            save_agent(model, out / "untrained")
            ret0, coll0 = run.evaluate(0, out / "untrained")
            run.curve.append(_row(-1, 1.0, 0, 0, math.nan, math.nan, ret0, coll0, t0))
        loss, val = run.fit()
        save_agent(model, out / "rounds" / f"round_{r}")
        ret, coll = run.evaluate(r + 1, out / "rounds" / f"round_{r}")
        samples = int(sum(len(x) for x in run.X))
        run.curve.append(_row(r, beta, added, samples, loss, val, ret, coll, t0))
        _write_curve(out, run.curve)
    save_agent(model, out)
    summary = {"algo": tc.algo.lower(), "expert": im.expert, "rounds": rounds, "curve": run.curve}
    summary["samples"] = int(sum(len(x) for x in run.X))
    summary["episodes"] = len(run.X)
    summary["wall_time_s"] = time.perf_counter() - t0
    atomic_write_json(out / "imitation.json", summary)
    return summary


def _row(r, beta, added, samples, loss, val, ret, coll, t0) -> dict[str, Any]:
    return {
        "round": r + 1,
        "beta": round(beta, 6),
        "episodes_added": added,
        "samples": samples,
        "train_loss": loss,
        "validation_loss": val,
        "eval_return": ret,
        "eval_collision_rate": coll,
        "wall_time_s": round(time.perf_counter() - t0, 3),
    }


__all__ = [
    "run_imitation",
    "collect_episode",
    "fit_policy",
    "action_mse",
    "dataset_samples",
    "IMITATION_ALGOS",
]
