"""Pixel observations (observation_mode="pixels" | "state+pixels"): spaces, content, determinism, bad input, and
SB3's CnnPolicy / MultiInputPolicy taking them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import avnsi_gym  # noqa: F401
from avnsi_gym.config import ConfigError

ENV_ID = "avnsi_gym/NullSpaceReach-v0"


@pytest.mark.parametrize("view", ["camera", "third_person"])
@pytest.mark.parametrize("mode", ["pixels", "state+pixels"])
def test_pixel_observations_are_uint8_images_in_their_space(mode, view):
    env = gym.make(ENV_ID, observation_mode=mode, pixels={"width_px": 64, "height_px": 48, "view": view})
    try:
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        image = obs if mode == "pixels" else obs["pixels"]
        assert image.shape == (48, 64, 3) and image.dtype == np.uint8 and image.std() > 5  # a scene, not a blank
        if mode == "state+pixels":
            assert {"q", "image_error", "pixels"} <= set(obs)
        obs, *_ = env.step(np.zeros(6))
        assert env.observation_space.contains(obs)
    finally:
        env.close()


def test_the_image_shows_the_arm_move_and_is_deterministic():
    def run():
        env = gym.make(ENV_ID, observation_mode="pixels")
        try:
            first, _ = env.reset(seed=3)
            push = np.array([0.0, 1.0, -1.0, 0.0, 0.0, 0.0], np.float32)  # null-space motion: the links move
            for _ in range(60):
                last, *_ = env.step(push)
            return first, last
        finally:
            env.close()

    (a0, a1), (b0, b1) = run(), run()
    np.testing.assert_array_equal(a0, b0)
    np.testing.assert_array_equal(a1, b1)
    assert np.mean(np.any(a0 != a1, axis=2)) > 0.002  # some pixels changed with the arm


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"observation_mode": "depth"}, ValueError, "observation_mode"),
        ({"pixels": {"width_px": 64}}, ValueError, "pixels="),
        ({"observation_mode": "pixels", "pixels": {"view": "top"}}, ConfigError, "view"),
        ({"observation_mode": "pixels", "pixels": {"width_px": 4}}, ConfigError, "width_px"),
        ({"observation_mode": "pixels", "pixels": {"colour": 1}}, ConfigError, "colour"),
    ],
)
def test_bad_pixel_settings_are_refused_naming_them(kwargs, error, words):
    with pytest.raises(error, match=words):
        gym.make(ENV_ID, **kwargs).close()


@pytest.mark.parametrize(("mode", "policy"), [("pixels", "CnnPolicy"), ("state+pixels", "MultiInputPolicy")])
def test_sb3_trains_on_pixel_observations(mode, policy):
    from stable_baselines3 import PPO

    env = gym.make(ENV_ID, observation_mode=mode, max_episode_steps=40)
    try:
        model = PPO(policy, env, n_steps=32, batch_size=16, n_epochs=1, seed=0, device="cpu")
        model.learn(64)
        obs, _ = env.reset(seed=1)
        action, _ = model.predict(obs, deterministic=True)
        assert env.action_space.contains(action)
    finally:
        env.close()
