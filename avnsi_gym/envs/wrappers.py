"""Wrappers that ``gym.make`` applies to every avnsi-gym env (registered as the spec's additional wrappers)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class EpisodeSafetyInfo(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds the episode's safety summary as ``info["episode_safety"]`` on the last step of every episode, however
    it ends. It sits outside ``TimeLimit`` (gymnasium's one place that truncates), so it sees that truncation:
    ``gym.make(id, max_episode_steps=10)`` gives the summary on step 10."""

    def __init__(self, env: gym.Env):
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated or truncated:
            info = {**info, "episode_safety": self.env.unwrapped.episode_safety()}
        return obs, reward, terminated, truncated, info
