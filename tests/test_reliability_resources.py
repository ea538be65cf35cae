"""Reliability: resources. Make/reset/close cycles leak no file descriptors, PyBullet
connections or memory; close() twice is safe; reset() keeps the env's PyBullet client; the env survives pickle
and deepcopy; it runs in SB3's SubprocVecEnv and gymnasium's AsyncVectorEnv.

What pickling an env that owns a PyBullet client means here: the pickle carries the env's construction
arguments (its configs), never the client id (an integer naming a connection in *this* process). Unpickling
builds a new env with its own new client and the same configs; it needs reset() like any new env, and the same
seed then gives the same episode as the original. deepcopy means the same. Two envs must never share a client:
closing (or garbage-collecting) one must not disconnect the other.
"""

from __future__ import annotations

import copy
import gc
import os
import pickle

import gymnasium as gym
import numpy as np
import pybullet
import pytest

import avnsi_gym  # noqa: F401
from avnsi_gym.envs.null_space_env import NullSpaceEnv
from tests.helpers import rss_mb

ENV_ID = "avnsi_gym/NullSpaceReach-v0"
MAX_CLIENTS = 1024  # generous: pybullet's client table is smaller


def open_fds() -> int:
    return len(os.listdir("/proc/self/fd"))


def connected_clients() -> list[int]:
    return [i for i in range(MAX_CLIENTS) if pybullet.isConnected(physicsClientId=i)]


def client_id(env) -> int:
    return env.unwrapped.world.client_id


def _cycle(i: int) -> None:
    scenario = ("empty", "clutter", "paper_task1_coworker", "moving_human")[i % 4]
    env = gym.make(ENV_ID, scenario=scenario, sim_mode="dynamic" if i % 5 == 0 else "kinematic")
    env.reset(seed=i)
    env.step(np.zeros(6))
    env.close()
    env.close()  # twice is safe


def test_200_make_reset_close_cycles_leak_nothing():
    for i in range(5):  # warm-up: imports, caches, the allocator's first arenas
        _cycle(i)
    gc.collect()
    fds0, clients0, rss0 = open_fds(), connected_clients(), rss_mb()
    for i in range(200):
        _cycle(i)
    gc.collect()
    assert open_fds() == fds0, f"file descriptors: {fds0} before, {open_fds()} after 200 cycles"
    assert connected_clients() == clients0, f"PyBullet connections left open: {connected_clients()} vs {clients0}"
    probe = pybullet.connect(pybullet.DIRECT)  # a new client gets a small id again: no id was used up
    try:
        assert probe <= max(clients0, default=-1) + 1, f"new client id {probe} after 200 cycles"
    finally:
        pybullet.disconnect(physicsClientId=probe)
    growth = rss_mb() - rss0
    assert growth < 20.0, f"RSS grew {growth:.1f} MB over 200 cycles (bound 20 MB)"


def test_close_twice_and_use_after_close(make_env):
    env = make_env(ENV_ID)
    env.reset(seed=0)
    cid = client_id(env)
    env.close()
    env.close()
    env.unwrapped.close()
    assert not pybullet.isConnected(physicsClientId=cid)
    with pytest.raises(Exception):  # noqa: B017 - any clear error; not a crash or a hang
        env.step(np.zeros(6))


def test_reset_never_recreates_the_client_nor_leaks_bodies(make_env):
    env = make_env(ENV_ID, scenario="clutter")
    env.reset(seed=0)
    cid, robot = client_id(env), env.unwrapped.world.robot_id
    client = env.unwrapped.world.client
    bodies = []
    for s in range(40):
        env.reset(seed=s, options={"q_start_rad": [0.0, -1.2, 1.5, -1.9, -np.pi / 2, 0.0]} if s % 2 else None)
        env.step(np.zeros(6))
        assert client_id(env) == cid and env.unwrapped.world.robot_id == robot
        bodies.append(client.getNumBodies() - len(env.unwrapped.obstacles))
    assert len(set(bodies)) == 1, f"bodies beyond the obstacles of the episode: {bodies}"


# -- pickle and deepcopy --------------------------------------------------------------------------------------
def _episode(env, seed: int, n: int = 20) -> np.ndarray:
    obs, _ = env.reset(seed=seed)
    rows = []
    for k in range(n):
        obs, _, _, _, info = env.step(np.full(6, 0.2 * np.sin(k)))
        rows.append(np.concatenate([obs["q"], obs["feature"], info["x_px"], [info["depth_hat_m"]]]))
    return np.array(rows)


COPIERS = {"pickle": lambda e: pickle.loads(pickle.dumps(e)), "deepcopy": copy.deepcopy}


@pytest.mark.parametrize("how", sorted(COPIERS))
@pytest.mark.parametrize("wrapped", [True, False], ids=["gym.make", "unwrapped"])
def test_copied_env_owns_its_own_client(closing, how, wrapped):
    kwargs = {"scenario": "paper_task1_coworker", "controller_overrides": {"K_p": [3.0, 3.0]}}
    original = closing(gym.make(ENV_ID, **kwargs) if wrapped else NullSpaceEnv(**kwargs))
    original.reset(seed=4)
    original.step(np.zeros(6))
    clone = COPIERS[how](original)
    try:
        assert client_id(clone) != client_id(original), "the copy shares the original's PyBullet client"
        assert pybullet.isConnected(physicsClientId=client_id(clone))
        assert clone.unwrapped.config == original.unwrapped.config
        assert clone.unwrapped.controller_config == original.unwrapped.controller_config
        assert clone.unwrapped.scenario == original.unwrapped.scenario
        np.testing.assert_array_equal(_episode(clone, 11), _episode(original, 11))
    finally:
        clone.close()
        del clone
        gc.collect()
    # closing and collecting the copy must leave the original running
    assert pybullet.isConnected(physicsClientId=client_id(original))
    original.step(np.zeros(6))


def test_garbage_collected_copy_does_not_disconnect_the_original(make_env):
    original = make_env(ENV_ID)
    original.reset(seed=0)
    pickle.loads(pickle.dumps(original))  # dropped at once
    gc.collect()
    original.step(np.zeros(6))


# -- vectorised ---------------------------------------------------------------------------------------------------
def _make_env():
    import gymnasium as gym

    return gym.make("avnsi_gym/NullSpaceReach-v0", scenario="clutter")


def test_gymnasium_async_vector_env(closing):
    venv = closing(gym.vector.AsyncVectorEnv([_make_env, _make_env]))
    obs, info = venv.reset(seed=[0, 1])
    assert obs["q"].shape == (2, 6) and np.all(np.isfinite(obs["q"]))
    assert not np.array_equal(obs["feature"][0], obs["feature"][1])  # different seeds, different cameras
    for _ in range(5):
        obs, reward, terminated, truncated, info = venv.step(np.zeros((2, 6), dtype=np.float32))
    assert reward.shape == (2,) and np.all(np.isfinite(reward))
    assert np.all(np.isfinite(info["task_error_px"]))


def test_sb3_subproc_vec_env(closing):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = closing(SubprocVecEnv([_make_env, _make_env]))
    venv.seed(3)
    obs = venv.reset()
    assert obs["q"].shape == (2, 6)
    for _ in range(5):
        obs, reward, done, infos = venv.step(np.zeros((2, 6), dtype=np.float32))
    assert reward.shape == (2,) and np.all(np.isfinite(reward)) and len(infos) == 2
    assert all(np.isfinite(i["task_error_px"]) for i in infos)
