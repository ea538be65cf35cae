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


class PushWeightExtractor(MlpExtractor):
    """SB3's MLP extractor whose policy latent also carries the push directions: ``[h, u_1, ..., u_m]``."""

    def __init__(self, feature_dim: int, net_arch: Any, activation_fn: type[nn.Module], slices, device: Any = "auto"):
        super().__init__(feature_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        index = np.concatenate([np.arange(o, o + c * ur5.N_JOINTS) for o, c in slices])
        self.register_buffer("direction_index", th.as_tensor(index, dtype=th.long), persistent=False)
        self.hidden_dim_pi = self.latent_dim_pi
        self.n_directions = len(index) // ur5.N_JOINTS
        self.latent_dim_pi = self.hidden_dim_pi + len(index)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return th.cat([self.policy_net(features), features.index_select(-1, self.direction_index)], dim=-1)

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)


class PushWeightHead(nn.Module):
    """From the latent ``[h, u_1..u_m]``: ``free(h) + sum_i weight(h)_i u_i`` (6 values)."""

    def __init__(self, hidden_dim: int, n_directions: int):
        super().__init__()
        self.hidden_dim, self.n_directions = hidden_dim, n_directions
        self.free = nn.Linear(hidden_dim, ur5.N_JOINTS)
        self.weight = nn.Linear(hidden_dim, n_directions)

    def forward(self, latent: th.Tensor) -> th.Tensor:
        h, u = latent[..., : self.hidden_dim], latent[..., self.hidden_dim :]
        u = u.reshape(*u.shape[:-1], self.n_directions, ur5.N_JOINTS)
        return self.free(h) + (self.weight(h).unsqueeze(-1) * u).sum(-2)


class NumpyPushWeightMean:
    """:class:`PushWeightHead` on the MLP's output in float32 numpy, from the weights copied once (agrees with torch
    to float32 rounding)."""

    def __init__(self, hidden: list, free: tuple[np.ndarray, np.ndarray], weight: tuple[np.ndarray, np.ndarray],
                 direction_index: np.ndarray):  # fmt: skip
        self.hidden, self.free, self.weight, self.direction_index = hidden, free, weight, direction_index

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float32).reshape(-1)
        h = x
        for w, b, activation in self.hidden:
            h = h @ w + b
            if activation is not None:
                h = activation(h)
        u = x[self.direction_index].reshape(-1, ur5.N_JOINTS)
        return h @ self.free[0] + self.free[1] + (h @ self.weight[0] + self.weight[1]) @ u


class PushWeightPolicy(ActorCriticPolicy):
    """:class:`~stable_baselines3.common.policies.ActorCriticPolicy` with :class:`PushWeightHead` as its action net
    (see the module docstring). ``direction_slices``: the push directions' (offset, count) in the flat observation."""

    def __init__(self, *args: Any, direction_slices: Sequence[Sequence[int]] = (), **kwargs: Any):
        self.direction_slices = [tuple(s) for s in direction_slices]
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.direction_slices = check_direction_slices(self.direction_slices, self.features_dim)
        self.mlp_extractor = PushWeightExtractor(
            self.features_dim, self.net_arch, self.activation_fn, self.direction_slices, device=self.device
        )

    def _build(self, lr_schedule: Any) -> None:
        super()._build(lr_schedule)
        ex = self.mlp_extractor
        self.action_net = PushWeightHead(ex.hidden_dim_pi, ex.n_directions)
        if self.ortho_init:  # as SB3 initialises its action net: small outputs at the start
            self.action_net.apply(partial(self.init_weights, gain=0.01))
        self.optimizer = self.optimizer_class(self.parameters(), lr=lr_schedule(1), **self.optimizer_kwargs)

    def numpy_mean_action(self) -> NumpyPushWeightMean | None:
        """The mean action in float32 numpy (the ``policy`` operator's fast path for one observation at a time);
        None if the network is not a plain tanh / ReLU MLP on the flat observation."""
        from stable_baselines3.common.torch_layers import FlattenExtractor

        from avnsi_gym.operators.policy import NumpyMeanAction

        if not isinstance(getattr(self, "pi_features_extractor", self.features_extractor), FlattenExtractor):
            return None
        hidden = NumpyMeanAction.layers_of(self.mlp_extractor.policy_net)
        heads = NumpyMeanAction.layers_of([self.action_net.free, self.action_net.weight])
        if hidden is None or heads is None:
            return None
        index = self.mlp_extractor.direction_index.cpu().numpy()
        return NumpyPushWeightMean(hidden, heads[0][:2], heads[1][:2], index)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        return {**super()._get_constructor_parameters(), "direction_slices": self.direction_slices}
