"""The one table of env IDs; ``register_envs()`` runs on ``import avnsi_gym``."""

from __future__ import annotations

from typing import NamedTuple

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec


class EnvSpec(NamedTuple):
    id: str
    env_config: str  #: preset in configs/env
    max_episode_steps: int  #: at 30 Hz
    description: str


ENV_SPECS: tuple[EnvSpec, ...] = (
    EnvSpec("avnsi_gym/NullSpaceReach-v0", "reach", 1200, "paper Task 1: fixed target (720, 540) px, 40 s"),
    EnvSpec("avnsi_gym/NullSpaceTrack-v0", "track", 2100, "paper Task 2: Table I circle, K_p = 5, c_d = 0.5, 70 s"),
)

ENV_IDS = tuple(spec.id for spec in ENV_SPECS)
#: the ``sim_mode`` keyword of every env: q integrated exactly with distance queries, or PyBullet motors and contacts
SIM_MODES = ("kinematic", "dynamic")


EPISODE_SAFETY_WRAPPER = WrapperSpec("EpisodeSafetyInfo", "avnsi_gym.envs.wrappers:EpisodeSafetyInfo", {})


def register_envs() -> None:
    for spec in ENV_SPECS:
        if spec.id in gym.registry:
            continue
        gym.register(
            id=spec.id,
            entry_point="avnsi_gym.envs.null_space_env:NullSpaceEnv",
            max_episode_steps=spec.max_episode_steps,
            kwargs={"env_config": spec.env_config},
            # outside TimeLimit: info["episode_safety"] on the last step of every episode, however it ends
            additional_wrappers=(EPISODE_SAFETY_WRAPPER,),
        )
