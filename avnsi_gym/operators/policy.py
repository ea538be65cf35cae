"""``policy``: a trained stable-baselines3 model as the operator.

The model is loaded from ``path`` (``algo`` one of PPO, SAC, TD3, A2C) and acts deterministically.
It sees the env's Dict observation flattened with ``gymnasium.spaces.flatten`` (the layout of
``gymnasium.wrappers.FlattenObservation``, which is how SB3's ``MlpPolicy`` is trained on this env);
a model trained on the Dict space itself (``MultiInputPolicy``) gets the dict unchanged.

If the model was trained under ``VecNormalize``, pass its saved statistics as ``vecnormalize_path``:
the operator sees one raw observation at a time, so it applies the observation normalisation
``clip((obs - mean) / sqrt(var + eps), -clip_obs, clip_obs)`` itself, with the loaded statistics.

**Security:** SB3 model files (zip archives holding pickled objects) and VecNormalize files
(plain pickles) can run arbitrary code when loaded. Load them only from paths you trust.

**Agent folders and the shipped agent.** ``path`` may be a folder written by ``avnsi-gym train``
(``model.zip``, optional ``vecnormalize.pkl``, ``agent.json`` with algo and residual); without ``path``
the shipped agent ``agents/<DEFAULT_AGENT>/`` is loaded (from the installed package's ``_agents`` or
the source tree's ``agents``).

**Residual agents** (``residual_base`` one of :data:`RESIDUAL_BASES` other than ``none``, e.g. ``"planner"``,
``residual_scale=s``): the policy sees the flattened observation followed by the base operator's action ``a_r``
and the intent is
``clip(a_r + s * a, -1, 1)``; :class:`ResidualWrapper` does the same around an env for training.
``residual_base_config`` (``agent.json``'s key of the same name) names the base's operator config, so an
agent acts on the base it was trained with (None: the operator's default config; ``agents/residual_ppo``'s).

stable-baselines3 (and torch) are imported when the operator is built, not when
``avnsi_gym`` is imported.
"""

from __future__ import annotations

import functools
import json
import math
import pickle
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avnsi_gym.operators.base import register_operator
from avnsi_gym.robot import ur5

ALGOS = ("PPO", "SAC", "TD3", "A2C")
#: operators a residual agent can act on top of (each takes ``config=``, a preset name or path)
RESIDUAL_BASES = ("none", "repulsive", "planner")
#: the agent shipped in agents/<name>/ and loaded when no path is given
DEFAULT_AGENT = "dagger_push"
_PACKAGE_DIR = Path(__file__).resolve().parent.parent


def default_agent_dir(name: str = DEFAULT_AGENT) -> Path:
    """``avnsi_gym/_agents/<name>`` in an installed package, else ``<repo>/agents/<name>``."""
    installed = _PACKAGE_DIR / "_agents" / name
    return installed if installed.is_dir() else _PACKAGE_DIR.parent / "agents" / name


def _base_operator(env: Any, base: str, base_config: str | None = None):
    """The residual's base operator; ``base_config`` names its config (``configs/operators/<name>.yaml`` or a
    path; None = the operator's default)."""
    if base not in RESIDUAL_BASES:
        raise ValueError(f"unknown residual base {base!r}; available: {', '.join(RESIDUAL_BASES)}")
    if base == "none":
        return None
    from avnsi_gym.operators.base import make_operator

    return make_operator(base, env) if base_config is None else make_operator(base, env, config=base_config)


class ResidualWrapper(gym.Wrapper):
    """Residual action on top of a base operator, around a ``FlattenObservation``-wrapped avnsi_gym env.

    Observation: the flattened env observation followed by the base action ``a_r`` (6 values);
    action ``a`` in [-1, 1]^6; the env receives ``clip(a_r + scale * a, -1, 1)``.
    """

    def __init__(self, env: gym.Env, base: str = "repulsive", scale: float = 0.3, base_config: str | None = None):
        super().__init__(env)
        if not isinstance(env.observation_space, spaces.Box) or len(env.observation_space.shape) != 1:
            raise ValueError("ResidualWrapper needs a flat Box observation (wrap in FlattenObservation first)")
        self.base = _base_operator(env, base, base_config)
        self.scale = float(scale)
        lo = np.concatenate([env.observation_space.low, -np.ones(ur5.N_JOINTS)]).astype(np.float32)
        hi = np.concatenate([env.observation_space.high, np.ones(ur5.N_JOINTS)]).astype(np.float32)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self._a_base = np.zeros(ur5.N_JOINTS, np.float32)

    def _augment(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self._a_base = (
            self.base.act(obs, info) if self.base is not None else np.zeros(ur5.N_JOINTS, np.float32)
        ).astype(np.float32)
        return np.concatenate([np.asarray(obs, np.float32), self._a_base])

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if self.base is not None:
            self.base.reset(kwargs.get("seed"))
        return self._augment(obs, info), info

    def step(self, action):
        a = np.clip(self._a_base + self.scale * np.asarray(action, np.float32), -1.0, 1.0).astype(np.float32)
        obs, reward, terminated, truncated, info = self.env.step(a)
        return self._augment(obs, info), reward, terminated, truncated, info


def _resolve(path: str | Path, what: str) -> Path:
    p = Path(path).expanduser()
    if p.is_file():
        return p
    zipped = p.with_name(p.name + ".zip")  # SB3 saves "model" as "model.zip"
    if p.suffix != ".zip" and zipped.is_file():
        return zipped
    raise ValueError(f"{what} file {str(path)!r} does not exist (or is not a file)")


class ObsNormalizer:
    """A saved ``VecNormalize``'s observation normalisation (``VecNormalize.normalize_obs``) applied to single
    observations, with its statistics checked when loaded."""

    def __init__(self, path: str | Path):
        p = _resolve(path, "VecNormalize statistics")
        try:
            with open(p, "rb") as fh:
                self.vec_normalize = pickle.load(fh)  # trusted path only: see the module docstring
            rms = self.vec_normalize.obs_rms
            self.keys = (
                list(getattr(self.vec_normalize, "norm_obs_keys", None) or rms) if isinstance(rms, dict) else None
            )
            stats = {k: rms[k] for k in self.keys} if self.keys is not None else {"": rms}
            self.stats = {k: (np.asarray(v.mean, float), np.asarray(v.var, float)) for k, v in stats.items()}
            clip, eps = float(self.vec_normalize.clip_obs), float(self.vec_normalize.epsilon)
        except Exception as exc:  # unpickling can raise almost anything on a corrupt file
            raise ValueError(f"cannot load VecNormalize statistics from {str(p)!r}: {exc}") from exc
        self.path = p
        self._check_statistics(clip, eps)

    def _check_statistics(self, clip_obs: float, epsilon: float) -> None:
        """Finite means, finite non-negative variances, a positive clip: anything else would turn observations into
        NaN (and the policy's error would not name the file)."""
        for key, (mean, var) in self.stats.items():
            where = f" (key {key!r})" if key else ""
            if not np.all(np.isfinite(mean)) or not np.all(np.isfinite(var)) or np.any(var < 0):
                raise ValueError(
                    f"VecNormalize statistics {str(self.path)!r}{where} are corrupt: means and variances must be "
                    f"finite and variances non-negative (min variance {float(np.min(var)):g})"
                )
        clip_ok = math.isfinite(clip_obs) and clip_obs > 0
        if not (clip_ok and math.isfinite(epsilon) and epsilon >= 0):
            raise ValueError(
                f"VecNormalize statistics {str(self.path)!r} are corrupt: clip_obs = {clip_obs}, epsilon = {epsilon}"
            )

    def _check_shapes(self, obs: Any) -> None:
        if (self.keys is None) == isinstance(obs, dict):
            kind = "a flat observation" if self.keys is None else "a Dict observation"
            raise ValueError(f"VecNormalize statistics {str(self.path)!r} are for {kind}")
        for key, (mean, _) in self.stats.items():
            x = obs[key] if key else obs
            if np.shape(mean) != np.shape(x):
                raise ValueError(
                    f"VecNormalize statistics {str(self.path)!r} have shape {np.shape(mean)}, observation {np.shape(x)}"
                )

    def __call__(self, obs: Any) -> Any:
        if not getattr(self.vec_normalize, "norm_obs", True):
            return obs
        self._check_shapes(obs)
        if self.keys is None:
            return self.vec_normalize.normalize_obs(np.asarray(obs, dtype=float)).astype(np.float32)
        out = self.vec_normalize.normalize_obs({k: np.asarray(v, dtype=float) for k, v in obs.items()})
        return {k: (np.asarray(v, np.float32) if k in self.keys else obs[k]) for k, v in out.items()}


class NumpyMeanAction:
    """The mean action of an SB3 actor-critic MLP (flatten features, linear layers with tanh / ReLU, a linear action
    head) in float32 numpy, from the policy's weights copied once: for one observation at a time it costs a tenth
    of torch's call, and agrees with it to float32 rounding (about 1e-7)."""

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray, Any]]):
        self.layers = layers  #: (weight (in, out), bias, activation or None) per layer

    @staticmethod
    def layers_of(modules: Any) -> list[tuple[np.ndarray, np.ndarray, Any]] | None:
        """``modules`` (torch linear layers, each optionally followed by a tanh / ReLU) as (weight (in, out), bias,
        activation or None) in float32 numpy; None if one is anything else."""
        import torch

        activations = {torch.nn.Tanh: np.tanh, torch.nn.ReLU: lambda h: np.maximum(h, 0.0)}
        layers: list[tuple[np.ndarray, np.ndarray, Any]] = []
        for m in modules:
            if isinstance(m, torch.nn.Linear) and m.bias is not None:
                w, b = m.weight.detach().cpu().numpy().T.copy(), m.bias.detach().cpu().numpy().copy()
                layers.append((w.astype(np.float32), b.astype(np.float32), None))
            elif type(m) in activations and layers and layers[-1][2] is None:
                layers[-1] = (*layers[-1][:2], activations[type(m)])
            else:
                return None
        return layers

    @classmethod
    def of(cls, policy: Any) -> NumpyMeanAction | None:
        """The numpy copy of ``policy``'s mean action, or None when its network is not one it can copy."""
        from stable_baselines3.common.torch_layers import FlattenExtractor

        extractor = getattr(policy, "pi_features_extractor", policy.features_extractor)
        if not isinstance(extractor, FlattenExtractor):
            return None
        layers = cls.layers_of([*policy.mlp_extractor.policy_net, policy.action_net])
        return cls(layers) if layers and layers[-1][2] is None else None

    @staticmethod
    def run(layers: list[tuple[np.ndarray, np.ndarray, Any]], h: np.ndarray) -> np.ndarray:
        """``layers`` (:meth:`layers_of`'s) applied to ``h`` (its last axis the input)."""
        for w, b, activation in layers:
            h = h @ w + b
            if activation is not None:
                h = activation(h)
        return h

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.run(self.layers, np.asarray(x, dtype=np.float32).reshape(-1))


@register_operator("policy")
class PolicyOperator:
    """A stable-baselines3 model acting deterministically on the env's observations.

    Args:
        env: the avnsi_gym env (its unwrapped env supplies the observation space).
        path: the model file (``.zip``, as written by ``model.save``). Required for now.
        algo: ``"PPO"`` (default), ``"SAC"``, ``"TD3"`` or ``"A2C"``.
        vecnormalize_path: optional ``VecNormalize.save`` file whose observation statistics are applied.
        device: torch device for the policy (``"cpu"`` by default).
    """

    def __init__(
        self,
        env: Any,
        path: str | Path | None = None,
        algo: str | None = None,
        vecnormalize_path: str | Path | None = None,
        device: str = "cpu",
        residual_base: str | None = None,
        residual_scale: float | None = None,
        residual_base_config: str | None = None,
    ):
        agent: dict[str, Any] = {}
        if path is None:
            path = default_agent_dir()
            if not path.is_dir():
                raise ValueError(
                    f"the policy operator needs a model file: pass path=... (a stable-baselines3 .zip or an agent "
                    f"folder); the shipped agent folder {str(path)!r} does not exist"
                )
        p_dir = Path(path).expanduser()
        if p_dir.is_dir():  # an agent folder written by avnsi-gym train
            meta = p_dir / "agent.json"
            if meta.is_file():
                try:
                    agent = json.loads(meta.read_text())
                except ValueError as exc:
                    raise ValueError(f"cannot read agent metadata {str(meta)!r}: {exc}") from exc
            path = p_dir / "model.zip"
            if vecnormalize_path is None and (p_dir / "vecnormalize.pkl").is_file():
                vecnormalize_path = p_dir / "vecnormalize.pkl"
        algo = algo if algo is not None else agent.get("algo", "PPO")
        if not isinstance(algo, str) or algo.upper() not in ALGOS:
            raise ValueError(f"unknown algo {algo!r}; available: {', '.join(ALGOS)}")
        self.algo = algo.upper()
        self.env = env.unwrapped
        self.env_obs_space = self._own_keys(agent)
        base = residual_base if residual_base is not None else agent.get("residual_base", "none")
        self.residual_scale = float(residual_scale if residual_scale is not None else agent.get("residual_scale", 1.0))
        # the base's config as trained (agents from before the field existed used the default then)
        base_config = residual_base_config if residual_base_config is not None else agent.get("residual_base_config")
        self.base = _base_operator(env, base, base_config)
        self.residual_base = base
        self.residual_base_config = base_config
        p = _resolve(path, "policy model")
        import stable_baselines3  # heavy (torch): only when a policy is used

        cls = getattr(stable_baselines3, self.algo)
        try:
            self.model = cls.load(str(p), device=device)
        except Exception as exc:  # a corrupt zip / pickle raises many kinds of errors
            raise ValueError(f"cannot load {self.algo} model from {str(p)!r}: {exc}") from exc
        self.path = p
        self._flatten = not isinstance(self.model.observation_space, spaces.Dict)
        expected = spaces.flatten_space(self.env_obs_space) if self._flatten else self.env_obs_space
        if self.base is not None:
            if not self._flatten:
                raise ValueError(f"residual model {str(p)!r} must be trained on flattened observations")
            expected = spaces.Box(-np.inf, np.inf, (expected.shape[0] + ur5.N_JOINTS,), np.float32)
        got = self.model.observation_space
        if (self._flatten and got.shape != expected.shape) or (not self._flatten and set(got.spaces) != set(expected)):
            raise ValueError(
                f"model {str(p)!r} expects observations {got}, but the env's (flattened) observations are {expected}"
            )
        if self.model.action_space.shape != (ur5.N_JOINTS,):
            raise ValueError(f"model {str(p)!r} has action space {self.model.action_space}, the env needs shape (6,)")
        self.normalizer = ObsNormalizer(vecnormalize_path) if vecnormalize_path is not None else None
        self._a_base = np.zeros(ur5.N_JOINTS, np.float32)
        self._mode_of = self._distribution_of()

    def _own_keys(self, agent: dict[str, Any]) -> spaces.Dict:
        """Set up the keys the agent sees beyond the env's (:meth:`_own_parts`, :meth:`_own_push`); the observation
        space the agent sees."""
        space = self.env.observation_space
        self.parts = self._own_parts(agent)
        if self.parts is not None:
            space = spaces.Dict({**space.spaces, **self.parts.space()})
        self.push = self._own_push(agent)
        if self.push is not None:
            space = spaces.Dict({**space.spaces, **self.push.space()})
        return space

    def _own_parts(self, agent: dict[str, Any]) -> Any:
        """The nearest-parts observation an agent trained with ``observe_parts`` needs, computed here when the env
        does not observe parts itself (so the agent runs on any env, e.g. beside other operators in evaluate)."""
        count = int(agent.get("observe_parts", 0) or 0)
        if not count or any(k.startswith("part_") for k in self.env.observation_space.spaces):
            return None
        from avnsi_gym.envs.parts import NearestParts, check_observe_parts

        return NearestParts(*check_observe_parts(count, agent.get("observe_parts_radius_m"), "state"))

    def _own_push(self, agent: dict[str, Any]) -> Any:
        """The push directions a ``PushWeightPolicy`` agent sees (``agent.json``'s ``push_directions``), for its
        observed parts, computed here from the env's state (:mod:`avnsi_gym.envs.push_directions`)."""
        if not agent.get("push_directions"):
            return None
        from avnsi_gym.envs.parts import check_observe_parts
        from avnsi_gym.envs.push_directions import PushDirections

        count = int(agent.get("observe_parts", 0) or 0)
        parts = check_observe_parts(count, agent.get("observe_parts_radius_m"), "state")
        # one search of the nearest parts per tick for the parts keys and the directions: this operator's, else the
        # env's if it observes the same parts
        search = self.parts if self.parts is not None else getattr(self.env, "nearest_parts", None)
        if search is not None and (search.count, search.radius_m) != parts:
            search = None
        return PushDirections(*parts, agent.get("push_ahead_s") or (), search)

    def reset(self, seed: int | None = None) -> None:
        if self.push is not None and self.push.parts is not None:
            self.push.parts.forget()
        if self.base is not None:
            self.base.reset(seed)

    def preprocess(self, obs: dict[str, np.ndarray]) -> Any:
        """The model's input for one env observation: the agent's own nearest parts added (if the env has none) and
        its push directions (a ``PushWeightPolicy``'s), flattened (if the model is flat), then normalised.

        For a residual model the base action last computed by :meth:`act` is appended (as in training).
        """
        if self.parts is not None:
            env = self.env
            obs = {**obs, **self.parts(env.scene.watched, env.t_s, env.world.q_view)}
        if self.push is not None:
            obs = {**obs, **self.push(self.env)}
        x = spaces.flatten(self.env_obs_space, obs).astype(np.float32) if self._flatten else obs
        if self.base is not None:
            x = np.concatenate([x, self._a_base]).astype(np.float32)
        return self.normalizer(x) if self.normalizer is not None else x

    def _distribution_of(self) -> Any:
        """``decide``'s fast path, chosen once: for a flat, unsquashed actor-critic policy (PPO, A2C), a function from
        the model input to its distribution's mode (numpy): :class:`NumpyMeanAction` for a diagonal Gaussian on a
        plain tanh / ReLU MLP (a policy's own ``numpy_mean_action()`` copy if it has one), else the policy's
        ``get_distribution`` under ``torch.no_grad``; None for any other model (``predict``)."""
        import torch
        from stable_baselines3.common.distributions import DiagGaussianDistribution
        from stable_baselines3.common.policies import ActorCriticPolicy

        policy = self.model.policy
        if not (self._flatten and isinstance(policy, ActorCriticPolicy) and not policy.squash_output):
            return None
        numpy_copy = getattr(policy, "numpy_mean_action", None) or functools.partial(NumpyMeanAction.of, policy)
        mean = numpy_copy() if isinstance(policy.action_dist, DiagGaussianDistribution) else None
        if mean is not None:
            return mean

        def mode(x: Any) -> np.ndarray:
            with torch.no_grad():
                return policy.get_distribution(torch.as_tensor(x).reshape(1, -1)).mode().numpy()

        return mode

    def decide(self, x: Any) -> np.ndarray:
        """The model's deterministic action for the model input ``x`` (float64, shape (6,)). A flat PPO / A2C
        policy's is its distribution's mode, computed directly (what ``predict`` returns, without its per-call
        conversions; a plain MLP's in numpy, a tenth of torch's time for one observation); any other model's through
        ``predict``."""
        if self._mode_of is not None:
            return np.asarray(self._mode_of(x), dtype=np.float64).reshape(ur5.N_JOINTS)
        action, _ = self.model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float64).reshape(ur5.N_JOINTS)

    def act(self, obs, info) -> np.ndarray:
        if self.base is not None:
            self._a_base = np.asarray(self.base.act(obs, info), np.float32)
        a = self.decide(self.preprocess(obs))
        if not np.all(np.isfinite(a)):
            raise ValueError(f"model {str(self.path)!r} returned a non-finite action {a.tolist()}")
        if self.base is not None:
            a = self._a_base + self.residual_scale * np.clip(a, -1.0, 1.0)
        return np.clip(a, -1.0, 1.0).astype(np.float32)
