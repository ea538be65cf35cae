"""``PushWeightPolicy``: an SB3 actor-critic policy whose mean action is a learned weighting of the observed
null-space push directions (:mod:`avnsi_gym.envs.push_directions`) plus a free term.

The observation is the flattened Dict observation with the push keys. An MLP of it gives a free 6-vector ``a_0``
and one weight ``w_i`` per push direction ``u_i`` (a link's, an observed part's); the mean action is
``a_0 + sum_i w_i u_i``. The network decides how hard to push each link away from what it sees -- and may push in
any mix of directions, or none -- but the directions themselves are geometry, not learned: what the ``repulsive``
field sums with a hand-set distance profile, this policy sums with weights it learns. Nothing else is computed at
inference (no field, planner or search). The value network is SB3's (a separate MLP); the Gaussian's log-std is
SB3's state-independent one, so PPO can continue the policy like any other.

``direction_slices`` (policy kwarg, set by ``avnsi-gym train``): where the directions lie in the flat observation,
as (offset, number of 6-vectors) per key. The directions must reach the policy unnormalised (they are unitless, in
[-1, 1]): training keeps them out of the observation normalisation (mean 0, variance 1 there).

**Shared push profile** (``profile_index``, set by ``train`` for ``policy_kwargs: {push_profile: true}``): each
weight gains a term ``g(phi_i)`` of the push's own features ``phi_i`` (its distance, approach speed and whether it is
a part's: :data:`avnsi_gym.envs.push_directions.PROFILE_FEATURES`), one small MLP shared by every push -- the learned
counterpart of the ``repulsive`` field's distance profile, the same for every link and part. Its features reach the
policy unnormalised, as the directions do.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial
from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import MlpExtractor
from torch import nn

from avnsi_gym.operators.policy import NumpyMeanAction
from avnsi_gym.robot import ur5


def check_direction_slices(slices: Any, features_dim: int) -> list[tuple[int, int]]:
    """``slices`` as (offset, count) pairs inside a flat observation of ``features_dim``; ValueError otherwise."""
    out: list[tuple[int, int]] = []
    try:
        pairs = [(int(o), int(c)) for o, c in slices]
    except (TypeError, ValueError):
        raise ValueError(f"direction_slices must be (offset, count) pairs, got {slices!r}") from None
    for offset, count in pairs:
        if offset < 0 or count < 1 or offset + count * ur5.N_JOINTS > features_dim:
            raise ValueError(
                f"direction_slices: ({offset}, {count}) is not inside the flat observation of {features_dim} values"
            )
        out.append((offset, count))
    if not out:
        raise ValueError("direction_slices is empty: the policy needs the observation's push directions")
    return out


def check_profile_index(index: Any, n_directions: int, features_dim: int) -> np.ndarray:
    """``index`` as an (n_directions, 3) int array of flat-observation positions or the constants -1 (0) / -2 (1);
    ValueError otherwise."""
    try:
        out = np.asarray(index, dtype=np.int64)
    except (TypeError, ValueError):
        raise ValueError(f"profile_index must be rows of 3 integers, got {index!r}") from None
    if out.shape != (n_directions, 3) or out.min() < -2 or out.max() >= features_dim:
        raise ValueError(
            f"profile_index must be {n_directions} rows of 3 positions in [-2, {features_dim}), got shape {out.shape}"
        )
    return out


class PushWeightExtractor(MlpExtractor):
    """SB3's MLP extractor whose policy latent also carries the push directions (and, with a profile, each push's
    features): ``[h, u_1, ..., u_m(, phi_1, ..., phi_m)]``."""

    def __init__(self, feature_dim: int, net_arch: Any, activation_fn: type[nn.Module], slices,
                 profile_index: np.ndarray | None = None, device: Any = "auto"):  # fmt: skip
        super().__init__(feature_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        index = np.concatenate([np.arange(o, o + c * ur5.N_JOINTS) for o, c in slices])
        self.register_buffer("direction_index", th.as_tensor(index, dtype=th.long), persistent=False)
        self.hidden_dim_pi = self.latent_dim_pi
        self.n_directions = len(index) // ur5.N_JOINTS
        self.latent_dim_pi = self.hidden_dim_pi + len(index)
        self.profile = profile_index is not None
        if self.profile:
            # positions in [x, 0, 1]: the constants -1 / -2 become the last two columns
            padded = np.where(profile_index < 0, feature_dim + (-profile_index - 1), profile_index)
            self.register_buffer("profile_index", th.as_tensor(padded.reshape(-1), dtype=th.long), persistent=False)
            self.latent_dim_pi += profile_index.size

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        parts = [self.policy_net(features), features.index_select(-1, self.direction_index)]
        if self.profile:
            ones = th.ones_like(features[..., :1])
            padded = th.cat([features, ones * 0.0, ones], dim=-1)
            parts.append(padded.index_select(-1, self.profile_index))
        return th.cat(parts, dim=-1)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)


#: hidden units of the shared push profile ``g``
PROFILE_HIDDEN = 32


class PushWeightHead(nn.Module):
    """From the latent ``[h, u_1..u_m(, phi_1..phi_m)]``: ``free(h) + sum_i (weight(h)_i (+ g(phi_i))) u_i``
    (6 values); ``g`` (with ``profile``) is a tanh MLP shared by every push."""

    def __init__(self, hidden_dim: int, n_directions: int, profile: bool = False):
        super().__init__()
        self.hidden_dim, self.n_directions = hidden_dim, n_directions
        self.free = nn.Linear(hidden_dim, ur5.N_JOINTS)
        self.weight = nn.Linear(hidden_dim, n_directions)
        self.profile = (
            nn.Sequential(nn.Linear(3, PROFILE_HIDDEN), nn.Tanh(), nn.Linear(PROFILE_HIDDEN, 1)) if profile else None
        )

    def forward(self, latent: th.Tensor) -> th.Tensor:
        m, n = self.n_directions, ur5.N_JOINTS
        h, u = latent[..., : self.hidden_dim], latent[..., self.hidden_dim : self.hidden_dim + m * n]
        u = u.reshape(*u.shape[:-1], m, n)
        w = self.weight(h)
        if self.profile is not None:
            phi = latent[..., self.hidden_dim + m * n :].reshape(*latent.shape[:-1], m, 3)
            w = w + self.profile(phi).squeeze(-1)
        return self.free(h) + (w.unsqueeze(-1) * u).sum(-2)


class NumpyPushWeightMean:
    """:class:`PushWeightHead` on the MLP's output in float32 numpy, from the weights copied once (agrees with torch
    to float32 rounding)."""

    def __init__(self, hidden: list, free: tuple[np.ndarray, np.ndarray], weight: tuple[np.ndarray, np.ndarray],
                 direction_index: np.ndarray, profile: list | None = None,
                 profile_index: np.ndarray | None = None):  # fmt: skip
        self.hidden, self.free, self.weight, self.direction_index = hidden, free, weight, direction_index
        self.profile, self.profile_index = profile, profile_index  # the shared g's layers; (m * 3,) in [x, 0, 1]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32).reshape(-1)
        h = NumpyMeanAction.run(self.hidden, x)
        u = x[self.direction_index].reshape(-1, ur5.N_JOINTS)
        weights = h @ self.weight[0] + self.weight[1]
        if self.profile is not None:
            phi = np.concatenate([x, np.array([0.0, 1.0], np.float32)])[self.profile_index].reshape(-1, 3)
            weights = weights + NumpyMeanAction.run(self.profile, phi)[:, 0]
        return h @ self.free[0] + self.free[1] + weights @ u


class PushWeightPolicy(ActorCriticPolicy):
    """:class:`~stable_baselines3.common.policies.ActorCriticPolicy` with :class:`PushWeightHead` as its action net
    (see the module docstring). ``direction_slices``: the push directions' (offset, count) in the flat observation."""

    def __init__(self, *args: Any, direction_slices: Sequence[Sequence[int]] = (),
                 profile_index: Sequence[Sequence[int]] | None = None, **kwargs: Any):  # fmt: skip
        self.direction_slices = [tuple(s) for s in direction_slices]
        self.profile_index = None if profile_index is None else [list(map(int, r)) for r in profile_index]
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.direction_slices = check_direction_slices(self.direction_slices, self.features_dim)
        n_directions = sum(c for _, c in self.direction_slices)
        profile = None
        if self.profile_index is not None:
            profile = check_profile_index(self.profile_index, n_directions, self.features_dim)
        self.mlp_extractor = PushWeightExtractor(
            self.features_dim, self.net_arch, self.activation_fn, self.direction_slices, profile, device=self.device
        )

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        ex = self.mlp_extractor
        self.action_net = PushWeightHead(ex.hidden_dim_pi, ex.n_directions, profile=ex.profile)
        if self.ortho_init:  # as SB3 initialises its action net: small outputs at the start
            self.action_net.apply(partial(self.init_weights, gain=0.01))
            if self.action_net.profile is not None:  # g's hidden layer at full gain, so that g can learn a shape
                self.init_weights(self.action_net.profile[0], gain=1.0)
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def raw_observation_index(self) -> np.ndarray:
        """The flat-observation positions that must reach the policy unnormalised: the push directions and the
        profile's features."""
        raw = [np.arange(o, o + c * ur5.N_JOINTS) for o, c in self.direction_slices]
        if self.profile_index is not None:
            index = np.asarray(self.profile_index).reshape(-1)
            raw.append(index[index >= 0])
        return np.unique(np.concatenate(raw))

    def numpy_mean_action(self) -> NumpyPushWeightMean | None:
        """The mean action in float32 numpy (the ``policy`` operator's fast path for one observation at a time);
        None if the network is not a plain tanh / ReLU MLP on the flat observation."""
        from stable_baselines3.common.torch_layers import FlattenExtractor

        if not isinstance(getattr(self, "pi_features_extractor", self.features_extractor), FlattenExtractor):
            return None
        hidden = NumpyMeanAction.layers_of(self.mlp_extractor.policy_net)
        heads = NumpyMeanAction.layers_of([self.action_net.free, self.action_net.weight])
        if hidden is None or heads is None:
            return None
        index = self.mlp_extractor.direction_index.cpu().numpy()
        if self.action_net.profile is None:
            return NumpyPushWeightMean(hidden, heads[0][:2], heads[1][:2], index)
        profile = NumpyMeanAction.layers_of(self.action_net.profile)
        if profile is None:
            return None
        # in numpy the observation is padded with [0, 1]: the same positions as in torch's padded features
        profile_index = self.mlp_extractor.profile_index.cpu().numpy()
        return NumpyPushWeightMean(hidden, heads[0][:2], heads[1][:2], index, profile, profile_index)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "direction_slices": self.direction_slices,
                "profile_index": self.profile_index}  # fmt: skip
