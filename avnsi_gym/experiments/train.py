"""Training of a surrogate human operator with stable-baselines3 (``avnsi-gym train``).

``run_training(config_path, out_dir, resume=False, progress=True)`` reads a YAML config in the style of
rl-baselines3-zoo (``configs/train/*.yaml``), validated like every other config (an unknown key, a wrong
type or an out-of-range value raises :class:`avnsi_gym.config.ConfigError` naming the file and the key),
and writes into ``out_dir``:

* ``model.zip`` (the final model), ``vecnormalize.pkl`` (its VecNormalize statistics, if ``normalize``),
  ``agent.json`` (algo, residual base and scale: what the ``policy`` operator needs), ``config.yaml``
  (a copy of the config);
* ``checkpoints/rl_model_<steps>_steps.zip`` and ``checkpoints/rl_model_vecnormalize_<steps>_steps.pkl``;
* ``eval/evaluations.npz`` (EvalCallback on held-out scenarios), ``eval/best_model.zip``;
* ``learning_curve.csv`` (timesteps, training episode return), ``training.json`` (steps, wall time, seed);
* ``tb/`` TensorBoard logs (``tensorboard`` is a dependency); without it, SB3's scalars go to
  ``sb3_log/progress.csv`` instead (SB3 would otherwise leave an ``SB3-<date>`` folder in the temp dir).

Every model, statistics and result file is written atomically (temporary file in the same folder, then
``os.replace``). ``resume=True`` continues from the newest checkpoint and its statistics with the step
counter intact (``reset_num_timesteps=False``) up to ``total_timesteps``.

**Residual agents.** With ``residual: {base: planner, scale: s}`` (or ``repulsive``) the env is wrapped in
:class:`avnsi_gym.operators.policy.ResidualWrapper`: the policy sees the flattened observation plus the
base operator's action ``a_r`` and the env receives ``clip(a_r + s * a, -1, 1)``; the ``policy``
operator applies the same composition when it loads the agent folder.

**Security:** model files and VecNormalize statistics are pickles; resume only from folders you trust.
"""

from __future__ import annotations

import dataclasses
import glob
import inspect
import json
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from avnsi_gym.config import ConfigError, build_config, field, list_presets, read_yaml, source_path
from avnsi_gym.envs.push_directions import AHEAD_MAX_S
from avnsi_gym.experiments.imitation import IMITATION_ALGOS, check_imitation_config, run_imitation
from avnsi_gym.experiments.io import atomic_path, atomic_write_json, atomic_write_text, remove_stale_temporaries
from avnsi_gym.operators.policy import RESIDUAL_BASES

#: reinforcement learning (SB3) and imitation (:mod:`avnsi_gym.experiments.imitation`, saved as PPO models)
ALGOS = ("PPO", "SAC", "BC", "DAGGER")
VEC_ENVS = ("dummy", "subproc")
#: SB3 policies: MlpPolicy on the flattened observation, MultiInputPolicy on the Dict observation itself,
#: PushWeightPolicy (avnsi_gym.operators.push_weight_policy) on the flattened observation with the push directions
POLICIES = ("MlpPolicy", "MultiInputPolicy", "PushWeightPolicy")
CHECKPOINT_PREFIX = "rl_model"
_CKPT_RE = re.compile(rf"^{CHECKPOINT_PREFIX}_(\d+)_steps\.zip$")
#: policy_kwargs keys accepted in the YAML (activation_fn by name)
POLICY_KWARGS = ("net_arch", "log_std_init", "ortho_init", "activation_fn", "squash_output", "use_sde", "push_profile")
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


@dataclass(frozen=True)
class ScenarioEntry:
    """One env of the scenario mix (entries are cycled across the ``n_envs`` envs)."""

    scenario: str = "empty"
    env_id: str = ""  # "" = the config's env_id
    scenario_split: str = ""  # "" = the scenario's default split

    def validate(self) -> None:
        if self.scenario_split not in ("", "train", "heldout"):
            raise ConfigError(f"key 'scenario_split' must be 'train' or 'heldout', got {self.scenario_split!r}")


@dataclass(frozen=True)
class EvalSection:
    """EvalCallback on held-out scenarios."""

    scenarios: list[ScenarioEntry] = dataclasses.field(default_factory=list)
    #: evaluate every this many total env steps (0 = no evaluation)
    eval_freq: int = field(20000, lo=0, hi=10**9)
    n_eval_episodes: int = field(4, lo=1, hi=10**6)
    #: episode length of the evaluation envs (None: the env's own)
    max_episode_steps: int | None = field(None, lo=1, hi=10**7)


@dataclass(frozen=True)
class ResidualSection:
    """``action = clip(base_action + scale * policy_action)``; base ``none`` = the plain policy."""

    base: str = "none"
    scale: float = field(1.0, lo=0.0, hi=2.0)
    #: the base operator's config (``configs/operators/<name>.yaml`` or a path); "" = its default
    base_config: str = ""

    def validate(self) -> None:
        if self.base not in RESIDUAL_BASES:
            raise ConfigError(f"key 'base' must be one of {', '.join(RESIDUAL_BASES)}, got {self.base!r}")


@dataclass(frozen=True)
class ImitationSection:
    """``algo: bc`` / ``dagger``: the expert and the rounds (see :mod:`avnsi_gym.experiments.imitation`)."""

    #: an operator name, or (bc) a Minari dataset folder or id
    expert: str = "clairvoyant"
    #: the expert operator's config (preset or path); "" = its default
    expert_config: str = ""
    rounds: int = field(1, lo=1, hi=1000)
    episodes_per_round: int = field(8, lo=1, hi=10**6)
    #: the expert acts with probability beta_decay ** round (round 0: the expert alone)
    beta_decay: float = field(0.5, lo=0.0, hi=1.0)
    epochs: int = field(20, lo=1, hi=10**5)
    batch_size: int = field(512, lo=1, hi=10**7)
    learning_rate: float = field(1e-3, lo=1e-8, hi=1.0)
    #: Adam's L2 weight decay
    weight_decay: float = field(0.0, lo=0.0, hi=1.0)
    #: learner-only evaluation episodes per eval scenario after every round
    eval_episodes: int = field(4, lo=0, hi=10**5)
    #: parallel rollout processes
    workers: int = field(2, lo=1, hi=256)


@dataclass(frozen=True)
class TrainConfig:
    """Top level of ``configs/train/*.yaml``; ``hyperparams``, ``policy_kwargs`` and ``env_kwargs`` are mappings."""

    algo: str = "PPO"
    policy: str = "MlpPolicy"
    n_envs: int = field(4, lo=1, hi=256)
    vec_env: str = "dummy"
    normalize: bool = True
    norm_reward: bool = True
    clip_obs: float = field(10.0, lo=1e-3, hi=1e6)
    total_timesteps: int = field(100000, lo=1, hi=10**10)
    seed: int = field(0, lo=0, hi=2**31 - 1)
    env_id: str = "avnsi_gym/NullSpaceReach-v0"
    #: train episode length (env kwarg max_episode_steps); None = the env's own
    max_episode_steps: int | None = field(None, lo=1, hi=10**7)
    scenarios: list[ScenarioEntry] = dataclasses.field(default_factory=lambda: [ScenarioEntry()])
    #: checkpoint every this many total env steps
    checkpoint_freq: int = field(50000, lo=1, hi=10**10)
    residual: ResidualSection = dataclasses.field(default_factory=ResidualSection)
    eval: EvalSection = dataclasses.field(default_factory=EvalSection)
    #: torch threads in the training process
    torch_threads: int = field(1, lo=1, hi=256)
    imitation: ImitationSection = dataclasses.field(default_factory=ImitationSection)
    #: a run folder (``avnsi-gym train`` output, e.g. a bc / dagger run) whose policy weights and observation
    #: statistics a new PPO / SAC run starts from ("" = fresh weights)
    init_from: str = ""
    #: with ``init_from`` (PPO): the first this many env steps update the value network alone, the actor (its layers,
    #: action net and log std) frozen, so that the policy gradient starts from a critic fitted to the copied policy's
    #: returns instead of an untrained one (0 = off)
    critic_warmup_steps: int = field(0, lo=0, hi=10**10)
    #: with ``init_from`` (PPO): the copied policy's log standard deviation (its exploration) is set to this; None =
    #: init_from's (an imitation run's is never fitted: ``policy_kwargs.log_std_init`` of that run)
    init_log_std: float | None = field(None, lo=-20.0, hi=2.0)
    #: a PushWeightPolicy's look-ahead times [s] (``PushDirectionObservation(ahead_s=...)``); [] = none
    push_ahead_s: list[float] = dataclasses.field(default_factory=list)

    @property
    def frozen_statistics(self) -> bool:
        """RL on a ``PushWeightPolicy`` with ``normalize``: the observation statistics are ``init_from``'s, never
        updated (running statistics would rescale the push directions the policy sums)."""
        return self.policy == "PushWeightPolicy" and self.normalize and self.algo.upper() not in IMITATION_ALGOS

    def validate(self) -> None:
        if self.algo.upper() not in ALGOS:
            raise ConfigError(f"key 'algo' must be one of {', '.join(a.lower() for a in ALGOS)}, got {self.algo!r}")
        if self.vec_env not in VEC_ENVS:
            raise ConfigError(f"key 'vec_env' must be one of {', '.join(VEC_ENVS)}, got {self.vec_env!r}")
        if self.policy not in POLICIES:
            raise ConfigError(f"key 'policy' must be one of {', '.join(POLICIES)}, got {self.policy!r}")
        if self.policy == "MultiInputPolicy" and self.residual.base != "none":
            raise ConfigError("key 'policy': a residual agent ('residual.base') needs 'MlpPolicy' (flat observations)")
        if self.policy == "PushWeightPolicy" and self.residual.base != "none":
            raise ConfigError("key 'policy': 'PushWeightPolicy' acts alone; it takes no 'residual.base'")
        if self.policy == "PushWeightPolicy" and self.algo.upper() not in ("PPO", *IMITATION_ALGOS):
            raise ConfigError(f"key 'policy': 'PushWeightPolicy' is an actor-critic policy for PPO (or bc / dagger), "
                              f"not {self.algo}")  # fmt: skip
        if self.push_ahead_s and self.policy != "PushWeightPolicy":
            raise ConfigError("key 'push_ahead_s' needs 'policy: PushWeightPolicy'")
        if any(not (0.0 < float(t) <= AHEAD_MAX_S) for t in self.push_ahead_s):
            raise ConfigError(
                f"key 'push_ahead_s': every time must be in (0, {AHEAD_MAX_S:g}] s, got {self.push_ahead_s}"
            )
        if self.frozen_statistics and not self.init_from:
            # VecNormalize's running statistics would rescale the push directions the policy sums
            raise ConfigError(
                "key 'normalize': 'PushWeightPolicy' trained by RL takes its observation statistics from "
                "'init_from' (a bc / dagger run, whose statistics keep the push directions as they are) and keeps "
                "them fixed; give 'init_from' or set 'normalize: false'"
            )
        if self.frozen_statistics and self.norm_reward:
            raise ConfigError("key 'norm_reward': 'PushWeightPolicy' trained by RL keeps its statistics fixed, so "
                              "it cannot normalise rewards; set 'norm_reward: false'")  # fmt: skip
        for key, on in (("critic_warmup_steps", self.critic_warmup_steps > 0),
                        ("init_log_std", self.init_log_std is not None)):  # fmt: skip
            if on and (not self.init_from or self.algo.upper() != "PPO"):
                raise ConfigError(f"key '{key}' tunes PPO continuing a copied policy: it needs 'algo: PPO' and "
                                  f"'init_from'")  # fmt: skip
        if not self.scenarios:
            raise ConfigError("key 'scenarios' must list at least one scenario")


@dataclass(frozen=True)
class LoadedConfig:
    train: TrainConfig
    hyperparams: dict[str, Any]
    policy_kwargs: dict[str, Any]
    env_kwargs: dict[str, Any]
    raw: dict[str, Any]
    origin: str


_MAPPING_KEYS = ("hyperparams", "policy_kwargs", "env_kwargs")
_RESERVED_ENV_KWARGS = ("scenario", "scenario_split", "max_episode_steps", "render_mode")


def sb3_algo(algo: str) -> str:
    """The SB3 algorithm a config's ``algo`` trains or saves: imitation runs are saved as PPO models."""
    return "PPO" if algo.upper() in IMITATION_ALGOS else algo.upper()


def _algo_class(algo: str):
    import stable_baselines3

    return getattr(stable_baselines3, sb3_algo(algo))


def train_config_path(path: str | Path) -> Path:
    """The YAML file of a training config given as a path or as a shipped preset's name (``ppo``, ``sac``)."""
    p = source_path("train", path)
    if not p.is_file():
        raise ConfigError(
            f"training config {str(path)!r} does not exist (or is not a file); shipped presets: "
            f"{', '.join(list_presets('train'))}"
        )
    return p


#: the one key a resumed run may change (to train further)
RESUME_MAY_CHANGE = ("total_timesteps",)


def _config_differences(old: dict[str, Any], new: dict[str, Any]) -> list[str]:
    """Keys (``a`` or ``a.b`` one level into mappings) whose values differ, except ``RESUME_MAY_CHANGE``."""
    out = []
    for k in sorted(set(old) | set(new)):
        if k in RESUME_MAY_CHANGE:
            continue
        a, b = old.get(k), new.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out += [f"{k}.{kk}" for kk in sorted(set(a) | set(b)) if a.get(kk) != b.get(kk)]
        elif a != b:
            out.append(k)
    return out


def load_train_config(path: str | Path) -> LoadedConfig:
    """Read and validate a training config; ConfigError names the file and the offending key."""
    p = train_config_path(path)
    data = read_yaml(p)
    origin = str(p)
    if not isinstance(data, dict):
        raise ConfigError(f"{origin}: top level must be a mapping")
    maps = {}
    for k in _MAPPING_KEYS:
        v = data.get(k) or {}
        if not isinstance(v, dict):
            raise ConfigError(f"{origin}: key '{k}' must be a mapping, got {v!r}")
        maps[k] = dict(v)
    rest = {k: v for k, v in data.items() if k not in _MAPPING_KEYS}
    try:
        cfg = build_config(TrainConfig, rest, origin)
    except ConfigError as exc:
        if "unknown key" in str(exc):
            allowed = sorted({f.name for f in dataclasses.fields(TrainConfig)} | set(_MAPPING_KEYS))
            raise ConfigError(f"{str(exc).split('; allowed keys')[0]}; allowed keys: {', '.join(allowed)}") from None
        raise
    _check_hyperparams(origin, sb3_algo(cfg.algo), maps["hyperparams"])
    _check_policy_kwargs(origin, maps["policy_kwargs"])
    if maps["policy_kwargs"].get("push_profile") and cfg.policy != "PushWeightPolicy":
        raise ConfigError(f"{origin}: key 'policy_kwargs.push_profile' needs 'policy: PushWeightPolicy'")
    _check_env_kwargs(origin, maps["env_kwargs"])
    _check_env_ids(origin, cfg)
    loaded = LoadedConfig(cfg, maps["hyperparams"], maps["policy_kwargs"], maps["env_kwargs"], data, origin)
    if cfg.algo.upper() in IMITATION_ALGOS:
        check_imitation_config(origin, loaded)
    elif cfg.init_from and not (Path(cfg.init_from).expanduser() / "model.zip").is_file():
        raise ConfigError(f"{origin}: key 'init_from' must be a run folder holding model.zip, got {cfg.init_from!r}")
    return loaded


#: constructor arguments of an SB3 algorithm that the config may not set (the trainer sets them)
_ALGO_ARGS_SET_BY_TRAINER = (
    "self",
    "policy",
    "env",
    "seed",
    "policy_kwargs",
    "tensorboard_log",
    "verbose",
    "device",
    "_init_setup_model",
)


def _check_hyperparams(origin: str, algo: str, hyperparams: dict[str, Any]) -> None:
    """hyperparams: keyword arguments of the algorithm's constructor."""
    sig = inspect.signature(_algo_class(algo).__init__).parameters
    allowed = sorted(k for k in sig if k not in _ALGO_ARGS_SET_BY_TRAINER)
    for k in hyperparams:
        if k not in allowed:
            raise ConfigError(f"{origin}: unknown key 'hyperparams.{k}' for {algo}; allowed keys: {', '.join(allowed)}")


def _check_policy_kwargs(origin: str, policy_kwargs: dict[str, Any]) -> None:
    for k, v in policy_kwargs.items():
        if k not in POLICY_KWARGS:
            raise ConfigError(f"{origin}: unknown key 'policy_kwargs.{k}'; allowed keys: {', '.join(POLICY_KWARGS)}")
        if k == "push_profile" and not isinstance(v, bool):
            raise ConfigError(f"{origin}: key 'policy_kwargs.push_profile' must be true or false, got {v!r}")
        if k == "activation_fn" and v not in ACTIVATIONS:
            raise ConfigError(f"{origin}: key 'policy_kwargs.activation_fn' must be one of {', '.join(ACTIVATIONS)}")


def _check_env_kwargs(origin: str, env_kwargs: dict[str, Any]) -> None:
    from avnsi_gym.envs.null_space_env import NullSpaceEnv

    env_sig = set(inspect.signature(NullSpaceEnv.__init__).parameters) - {"self"}
    for k in env_kwargs:
        if k in _RESERVED_ENV_KWARGS:
            raise ConfigError(f"{origin}: key 'env_kwargs.{k}' is set by the config's scenarios / max_episode_steps")
        if k not in env_sig:
            allowed_env = ", ".join(sorted(env_sig - set(_RESERVED_ENV_KWARGS)))
            raise ConfigError(f"{origin}: unknown key 'env_kwargs.{k}'; allowed keys: {allowed_env}")


def _check_env_ids(origin: str, cfg: TrainConfig) -> None:
    """Every scenario entry's env ID is registered (before training starts)."""
    import gymnasium as gym

    import avnsi_gym  # noqa: F401 - registers the env IDs

    for i, entry in enumerate([*cfg.scenarios, *cfg.eval.scenarios]):
        try:
            gym.spec(entry.env_id or cfg.env_id)
        except Exception:
            raise ConfigError(f"{origin}: scenarios[{i}]: unknown env_id {entry.env_id or cfg.env_id!r}") from None


# -- envs -----------------------------------------------------------------------------------------------------------


def make_env_fn(cfg: LoadedConfig, entry: ScenarioEntry, rank: int, max_episode_steps: int | None, monitor_dir=None):
    """A picklable thunk building one wrapped env (FlattenObservation for MlpPolicy, optional residual, Monitor)."""

    def _thunk():
        import gymnasium as gym
        from gymnasium.wrappers import FlattenObservation
        from stable_baselines3.common.monitor import Monitor

        import avnsi_gym  # noqa: F401
        from avnsi_gym.envs.push_directions import PushDirectionObservation
        from avnsi_gym.operators.policy import ResidualWrapper

        kwargs = dict(cfg.env_kwargs)
        kwargs["scenario"] = entry.scenario
        if entry.scenario_split:
            kwargs["scenario_split"] = entry.scenario_split
        env_id = entry.env_id or cfg.train.env_id
        env = gym.make(env_id, max_episode_steps=max_episode_steps, **kwargs)  # None: the registered limit
        if cfg.train.policy == "PushWeightPolicy":
            env = PushDirectionObservation(env, cfg.train.push_ahead_s)
        if cfg.train.policy != "MultiInputPolicy":
            env = FlattenObservation(env)
        if cfg.train.residual.base != "none":
            res = cfg.train.residual
            env = ResidualWrapper(env, base=res.base, scale=res.scale, base_config=res.base_config or None)
        filename = None if monitor_dir is None else str(Path(monitor_dir) / f"env{rank}")
        return Monitor(env, filename=filename)

    return _thunk


def _make_vec(cfg: LoadedConfig, entries: list[ScenarioEntry], n: int, max_steps, seed: int):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [make_env_fn(cfg, entries[i % len(entries)], i, max_steps) for i in range(n)]
    venv = SubprocVecEnv(fns, start_method="spawn") if cfg.train.vec_env == "subproc" and n > 1 else DummyVecEnv(fns)
    venv.seed(seed)
    return venv


# -- atomic saving --------------------------------------------------------------------------------------------------


def atomic_save_model(model, path: Path) -> Path:
    """``model.save`` to a temporary file in the same folder, then ``os.replace`` (path must end in .zip)."""
    with atomic_path(path) as tmp:  # suffix ".tmp": SB3 does not append ".zip"
        model.save(str(tmp))
    return Path(path)


def atomic_save_vecnormalize(vn, path: Path) -> Path:
    """``VecNormalize.save`` to a temporary file in the same folder, then ``os.replace``."""
    with atomic_path(path) as tmp:
        vn.save(str(tmp))
    return Path(path)


def latest_checkpoint(ckpt_dir: Path) -> tuple[Path, Path | None, int] | None:
    """(model zip, its VecNormalize pickle or None, steps) of the newest checkpoint in ``ckpt_dir``."""
    best = None
    for f in glob.glob(str(Path(ckpt_dir) / f"{CHECKPOINT_PREFIX}_*_steps.zip")):
        m = _CKPT_RE.match(Path(f).name)
        if m and (best is None or int(m.group(1)) > best[1]):
            best = (Path(f), int(m.group(1)))
    if best is None:
        return None
    vn = Path(ckpt_dir) / f"{CHECKPOINT_PREFIX}_vecnormalize_{best[1]}_steps.pkl"
    return best[0], (vn if vn.is_file() else None), best[1]


def _callbacks(cfg: LoadedConfig, out: Path, eval_env, progress: bool, total: int, curve: list):
    from avnsi_gym.experiments.callbacks import AtomicCheckpoint, AtomicEval, LearningCurve

    n = cfg.train.n_envs
    ckpt = AtomicCheckpoint(
        atomic_save_model,
        atomic_save_vecnormalize,
        save_freq=max(cfg.train.checkpoint_freq // n, 1),
        save_path=str(out / "checkpoints"),
        name_prefix=CHECKPOINT_PREFIX,
    )
    cbs = [ckpt, LearningCurve(curve, total, progress)]
    if cfg.train.critic_warmup_steps:
        from avnsi_gym.experiments.callbacks import CriticWarmup

        cbs.append(CriticWarmup(cfg.train.critic_warmup_steps))
    if eval_env is not None:
        ev = cfg.train.eval
        eval_freq = max(ev.eval_freq // n, 1)
        cbs.append(
            AtomicEval(
                eval_env,
                out / "eval",
                n_eval_episodes=ev.n_eval_episodes,
                eval_freq=eval_freq,
                deterministic=True,
                verbose=0,
            )
        )
    return ckpt, cbs


def _policy_kwargs(pk: dict[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    out = {k: v for k, v in pk.items() if k != "push_profile"}  # push_profile: _new_model's (profile_index)
    if "activation_fn" in out:
        out["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU}[
            out["activation_fn"]
        ]
    return out


def write_learning_curve(out: Path, curve: list[tuple[int, float, int]]) -> Path | None:
    """``learning_curve.csv`` and ``learning_curve.png`` (training returns, eval returns if present)."""
    rows = ["timesteps,episode_return,episode_length\n"] + [f"{t},{r:.6g},{n}\n" for t, r, n in curve]
    atomic_write_text(out / "learning_curve.csv", "".join(rows))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from avnsi_gym.experiments.io import atomic_savefig

    fig, ax = plt.subplots(figsize=(7, 4))
    if curve:
        t = np.array([c[0] for c in curve], float)
        r = np.array([c[1] / max(c[2], 1) for c in curve], float)
        ax.plot(t, r, ".", ms=2, alpha=0.3, color="C0", label="train episode (mean reward per step)")
        k = max(1, len(r) // 20)
        if len(r) >= k:
            ax.plot(t[k - 1 :], np.convolve(r, np.ones(k) / k, mode="valid"), color="C0", label=f"train, mean of {k}")
    ev = out / "eval" / "evaluations.npz"
    if ev.is_file():
        d = np.load(ev)
        lens = np.maximum(d["ep_lengths"].mean(axis=1), 1)
        ax.plot(d["timesteps"], d["results"].mean(axis=1) / lens, "o-", color="C1", label="held-out eval")
    ax.set_xlabel("timesteps")
    ax.set_ylabel("reward per step")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8)
    else:  # a run too short to finish an episode or an evaluation
        ax.text(0.5, 0.5, "no episode finished yet", ha="center", va="center", transform=ax.transAxes)
    fig.tight_layout()
    path = atomic_savefig(fig, out / "learning_curve.png", dpi=110)
    plt.close(fig)
    return path


def run_training(
    config_path: str | Path,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = True,
    total_timesteps: int | None = None,
) -> dict:
    """Train the agent of ``config_path`` into ``out_dir`` (see the module doc); returns a summary dict.

    ``total_timesteps`` replaces the config's (a short smoke run of a shipped config, or training further on
    ``resume``); ``training.json`` records the total used.
    """
    t0 = time.perf_counter()
    cfg = _with_total_timesteps(load_train_config(config_path), total_timesteps)
    tc = cfg.train
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out, recursive=True)
    found = _check_run_folder(cfg, out, resume)
    if tc.algo.upper() in IMITATION_ALGOS:
        return _run_imitation(cfg, out, resume, progress, t0)

    import torch
    from stable_baselines3.common.utils import set_random_seed

    torch.set_num_threads(tc.torch_threads)
    start_steps = found[2] if resume else 0
    set_random_seed(tc.seed + start_steps)
    tb = str(out / "tb") if _has_tensorboard() else None
    model, venv, eval_env = _build_model(cfg, out, found if resume else None, tb)
    before = int(model.num_timesteps)
    curve = _resumed_curve(out, before) if resume else []
    ckpt, cbs = _callbacks(cfg, out, eval_env, progress, tc.total_timesteps, curve)
    t_learn = time.perf_counter()
    if tc.total_timesteps > before:
        model.learn(tc.total_timesteps - before, callback=cbs, reset_num_timesteps=not resume, tb_log_name=tc.algo)
    learn_s = time.perf_counter() - t_learn
    ckpt.model = model  # the final state is a checkpoint too (what --resume continues from)
    ckpt.num_timesteps = model.num_timesteps
    ckpt.save_now()
    has_vn = _save_agent(model, tc, out, cfg.env_kwargs)
    write_learning_curve(out, curve)
    venv.close()
    if eval_env is not None:
        eval_env.close()
    prev = json.loads((out / "training.json").read_text()) if resume and (out / "training.json").is_file() else {}
    summary = {
        "num_timesteps": int(model.num_timesteps),
        "total_timesteps": tc.total_timesteps,
        "start_timesteps": before,
        "seed": tc.seed,
        "algo": tc.algo,
        "learn_wall_time_s": learn_s,
        "wall_time_s": time.perf_counter() - t0,
        "total_learn_wall_time_s": learn_s + float(prev.get("total_learn_wall_time_s", 0.0)),
        "steps_per_s": (model.num_timesteps - before) / learn_s if learn_s > 0 else None,
        "model": str(out / "model.zip"),
        "vecnormalize": str(out / "vecnormalize.pkl") if has_vn else None,
        "tensorboard": tb,
    }
    atomic_write_json(out / "training.json", summary)
    return summary


def _run_imitation(cfg: LoadedConfig, out: Path, resume: bool, progress: bool, t0: float) -> dict:
    """``algo: bc`` / ``dagger``: a PPO model on one env of the mix, fitted by :func:`run_imitation`."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    tc = cfg.train
    if resume:
        raise ValueError(f"--resume: {tc.algo} runs are not resumable (its rounds are short); start a new --out")
    torch.set_num_threads(tc.torch_threads)
    set_random_seed(tc.seed)
    venv = _make_vec(cfg, tc.scenarios[:1], 1, tc.max_episode_steps, tc.seed)
    obs_space = venv.envs[0].unwrapped.observation_space
    venv = _normalized(cfg, venv)
    model = _new_model(cfg, venv, None)

    def save_agent(m: Any, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        _save_agent(m, tc, folder, cfg.env_kwargs)

    result = run_imitation(cfg, out, model, obs_space, progress, save_agent)
    venv.close()
    summary = {
        "algo": tc.algo.lower(),
        "saved_as": sb3_algo(tc.algo),
        "expert": tc.imitation.expert,
        "episodes": result["episodes"],
        "samples": result["samples"],
        "seed": tc.seed,
        "wall_time_s": time.perf_counter() - t0,
        "model": str(out / "model.zip"),
        "vecnormalize": str(out / "vecnormalize.pkl") if tc.normalize else None,
    }
    atomic_write_json(out / "training.json", summary)
    return summary


def _with_total_timesteps(cfg: LoadedConfig, total_timesteps: int | None) -> LoadedConfig:
    if total_timesteps is None:
        return cfg
    if isinstance(total_timesteps, bool) or not isinstance(total_timesteps, int) or total_timesteps < 1:
        raise ValueError(f"total_timesteps must be a positive integer, got {total_timesteps!r}")
    return dataclasses.replace(cfg, train=dataclasses.replace(cfg.train, total_timesteps=total_timesteps))


def _check_run_folder(cfg: LoadedConfig, out: Path, resume: bool) -> tuple[Path, Path | None, int] | None:
    """The latest checkpoint in ``out``, after checking that the run may start (or resume) there; writes the run's
    ``config.yaml`` before training starts (kept if the run is killed)."""
    ckpt_dir = out / "checkpoints"
    found = latest_checkpoint(ckpt_dir)
    if resume and found is None:
        raise ValueError(f"--resume: no checkpoint in {str(ckpt_dir)!r}")
    if not resume and found is not None:
        raise ValueError(f"{str(out)!r} already holds checkpoints; pass resume=True (--resume) or use another folder")
    src = Path(cfg.origin)  # the file load_train_config read
    run_config = out / "config.yaml"
    if resume:
        if run_config.is_file():
            changed = _config_differences(read_yaml(run_config), cfg.raw)
            if changed:
                raise ValueError(
                    f"--resume: {str(src)!r} differs from the run's {str(run_config)!r} in {', '.join(changed)}; "
                    f"a resumed run may change only {', '.join(RESUME_MAY_CHANGE)} (start a new run in another --out)"
                )
        if found[2] >= cfg.train.total_timesteps:
            raise ValueError(
                f"--resume: {str(out)!r} already holds {found[2]} steps, total_timesteps = "
                f"{cfg.train.total_timesteps}; raise total_timesteps (in the config, or --total-timesteps) to train "
                "further"
            )
    if src.resolve() != run_config.resolve():
        atomic_write_text(run_config, src.read_text())
    return found


def _has_tensorboard() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _build_model(cfg: LoadedConfig, out: Path, checkpoint: tuple[Path, Path | None, int] | None, tb: str | None):
    """The model (new, or loaded from ``checkpoint``), its training VecEnv and the evaluation VecEnv (or None)."""
    from stable_baselines3.common.logger import configure as configure_logger
    from stable_baselines3.common.vec_env import VecNormalize

    tc = cfg.train
    start_steps = checkpoint[2] if checkpoint else 0
    venv = _make_vec(cfg, tc.scenarios, tc.n_envs, tc.max_episode_steps, tc.seed + start_steps)
    eval_env = None
    if tc.eval.scenarios and tc.eval.eval_freq > 0:
        eval_env = _make_vec(cfg, tc.eval.scenarios, len(tc.eval.scenarios), tc.eval.max_episode_steps, 10**6 + tc.seed)
    algo = _algo_class(tc.algo)
    if checkpoint is not None:
        model_path, vn_path, _ = checkpoint
        if tc.normalize:
            if vn_path is None:
                raise ValueError(f"--resume: checkpoint {str(model_path)!r} has no VecNormalize statistics beside it")
            venv = VecNormalize.load(str(vn_path), venv)
            venv.training = not tc.frozen_statistics
        try:
            model = algo.load(str(model_path), env=venv, device="cpu", tensorboard_log=tb)
        except Exception as exc:
            raise ValueError(f"cannot load {tc.algo} checkpoint {str(model_path)!r}: {exc}") from exc
    else:
        venv = _normalized(cfg, venv)
        if tc.init_from:
            venv = _init_statistics(cfg, venv)
        model = _new_model(cfg, venv, tb)
        if tc.init_from:
            _init_weights(cfg, model)
    if tb is None:
        model.set_logger(configure_logger(str(out / "sb3_log"), ["csv"]))
    if eval_env is not None and tc.normalize:
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, clip_obs=tc.clip_obs)
    return model, venv, eval_env


def _normalized(cfg: LoadedConfig, venv: Any) -> Any:
    """``venv`` under a fresh VecNormalize (observations, and rewards if ``norm_reward``) if ``normalize``."""
    from stable_baselines3.common.vec_env import VecNormalize

    tc = cfg.train
    if not tc.normalize:
        return venv
    gamma = float(cfg.hyperparams.get("gamma", 0.99))
    return VecNormalize(venv, norm_obs=True, norm_reward=tc.norm_reward, clip_obs=tc.clip_obs, gamma=gamma)


def _new_model(cfg: LoadedConfig, venv: Any, tb: str | None) -> Any:
    """A fresh model of the config's algorithm, policy, hyperparameters and seed on ``venv``."""
    tc = cfg.train
    policy_kwargs, policy = _policy_kwargs(cfg.policy_kwargs), tc.policy
    if policy == "PushWeightPolicy":
        from avnsi_gym.envs.push_directions import direction_slices, profile_index
        from avnsi_gym.operators.push_weight_policy import PushWeightPolicy

        space = _dict_space(cfg)
        policy_kwargs["direction_slices"] = direction_slices(space)
        if cfg.policy_kwargs.get("push_profile"):
            policy_kwargs["profile_index"] = profile_index(space)
        policy = PushWeightPolicy
    return _algo_class(tc.algo)(
        policy, venv, seed=tc.seed, device="cpu", verbose=0, tensorboard_log=tb, policy_kwargs=policy_kwargs,
        **cfg.hyperparams,
    )  # fmt: skip


def _dict_space(cfg: LoadedConfig) -> Any:
    """The Dict observation the config's first scenario gives its policy (before flattening), from one env."""
    from gymnasium.wrappers import FlattenObservation

    env = make_env_fn(cfg, cfg.train.scenarios[0], 0, None)()
    try:
        while not isinstance(env, FlattenObservation):
            env = env.env
        return env.env.observation_space
    finally:
        env.close()


def _init_statistics(cfg: LoadedConfig, venv: Any) -> Any:
    """The VecNormalize of ``init_from``'s run around ``venv`` (its observation statistics carried on), if any."""
    from stable_baselines3.common.vec_env import VecNormalize

    src = Path(cfg.train.init_from).expanduser() / "vecnormalize.pkl"
    if cfg.train.frozen_statistics and not src.is_file():
        raise ValueError(f"init_from: {str(src)!r} does not exist; a PushWeightPolicy trained by RL with 'normalize' "
                         "keeps init_from's observation statistics fixed")  # fmt: skip
    if not isinstance(venv, VecNormalize) or not src.is_file():
        return venv
    loaded = VecNormalize.load(str(src), venv.venv)
    if loaded.obs_rms.mean.shape != venv.observation_space.shape:
        raise ValueError(f"init_from: {str(src)!r} has statistics of shape {loaded.obs_rms.mean.shape}, the env "
                         f"{venv.observation_space.shape}")  # fmt: skip
    loaded.norm_reward, loaded.clip_obs = venv.norm_reward, venv.clip_obs
    loaded.training = not cfg.train.frozen_statistics
    return loaded


def _init_weights(cfg: LoadedConfig, model: Any) -> None:
    """Copy ``init_from``'s policy weights into ``model`` (same algorithm, spaces and network required)."""
    src_dir = Path(cfg.train.init_from).expanduser()
    meta = json.loads((src_dir / "agent.json").read_text()) if (src_dir / "agent.json").is_file() else {}
    src_algo = str(meta.get("algo", "PPO")).upper()
    if src_algo != sb3_algo(cfg.train.algo):
        raise ValueError(f"init_from: {str(src_dir)!r} holds a {src_algo} model, this run trains "
                         f"{sb3_algo(cfg.train.algo)} (their policy networks differ)")  # fmt: skip
    src = _algo_class(src_algo).load(str(src_dir / "model.zip"), device="cpu")
    if src.observation_space.shape != model.observation_space.shape:
        raise ValueError(f"init_from: {str(src_dir)!r} was trained on observations of shape "
                         f"{src.observation_space.shape}, this run's are {model.observation_space.shape}")  # fmt: skip
    try:
        model.policy.load_state_dict(src.policy.state_dict())
    except RuntimeError as exc:
        raise ValueError(f"init_from: {str(src_dir)!r} has another network than policy_kwargs: {exc}") from None
    if cfg.train.init_log_std is not None:
        import torch

        with torch.no_grad():
            model.policy.log_std.fill_(cfg.train.init_log_std)


def _resumed_curve(out: Path, before: int) -> list[tuple[int, float, int]]:
    """The learning curve of the run so far (its rows up to the checkpoint's step ``before``)."""
    curve: list[tuple[int, float, int]] = []
    old_curve = out / "learning_curve.csv"
    if old_curve.is_file():
        for line in old_curve.read_text().splitlines()[1:]:
            t, r, n = line.split(",")
            if int(t) <= before:
                curve.append((int(t), float(r), int(n)))
    return curve


def _save_agent(model: Any, tc: TrainConfig, out: Path, env_kwargs: dict[str, Any]) -> bool:
    """``model.zip``, ``vecnormalize.pkl`` (if any) and ``agent.json``; whether VecNormalize statistics exist."""
    atomic_save_model(model, out / "model.zip")
    vn = model.get_vec_normalize_env()
    if vn is not None:
        atomic_save_vecnormalize(vn, out / "vecnormalize.pkl")
    agent = {
        "algo": sb3_algo(tc.algo),
        "trained_by": tc.algo.lower(),
        "residual_base": tc.residual.base,
        "residual_scale": tc.residual.scale,
        "residual_base_config": tc.residual.base_config or None,
        "vecnormalize": vn is not None,
        "env_id": tc.env_id,
        # what the policy operator adds to an env that does not observe parts itself
        "observe_parts": int(env_kwargs.get("observe_parts", 0) or 0),
        "observe_parts_radius_m": env_kwargs.get("observe_parts_radius_m"),
        # what the policy operator computes for a PushWeightPolicy (avnsi_gym.envs.push_directions)
        "push_directions": tc.policy == "PushWeightPolicy",
        "push_ahead_s": list(tc.push_ahead_s),
    }
    atomic_write_json(out / "agent.json", agent)
    return vn is not None


__all__ = ["run_training", "load_train_config", "train_config_path", "latest_checkpoint", "TrainConfig"]
