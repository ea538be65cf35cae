"""Reliability: soak. Random env IDs, scenarios, sim modes, operators and seeds, resetting at
episode ends: no exception, no NaN, the observation in its space, estimates bounded, |u| within the limit, and the
process's resident memory (VmRSS) not growing.

RSS is read between blocks, right after an env is closed (an open env holds a PyBullet client of ~28 MB), so
the comparison is like with like. Bounds: growth < 30 MB over the 5e3-tick CI soak, < 60 MB over the 1e5-tick
``slow`` soak, both measured after a warm-up block.
"""

from __future__ import annotations

import contextlib
import gc
import math

import gymnasium as gym
import numpy as np
import pytest

import avnsi_gym  # noqa: F401
from avnsi_gym.operators import make_operator
from avnsi_gym.scene.scenarios import scenario_names
from tests.helpers import finite_everywhere, rss_mb

ENV_IDS = ("avnsi_gym/NullSpaceReach-v0", "avnsi_gym/NullSpaceTrack-v0")
OPERATORS = ("none", "paper", "repulsive", "grab_link", "human_paper", "random")


def _check_tick(env, obs, reward, info, bounds, where: str) -> None:
    c = env.unwrapped.controller
    bz, bk = bounds
    assert finite_everywhere(obs) and math.isfinite(reward), f"{where}: non-finite observation or reward"
    assert finite_everywhere(info), (
        f"{where}: non-finite info {[k for k, v in info.items() if not finite_everywhere(v)]}"
    )
    outside = [k for k, v in obs.items() if not env.observation_space[k].contains(v)]
    assert not outside, f"{where}: observation outside its space: {outside}"
    assert np.max(np.abs(info["u"])) <= c.config.max_joint_speed_rad_s + 1e-9, f"{where}: |u| over the limit"
    assert np.linalg.norm(c.theta_z_hat) <= bz * (1 + 1e-9), f"{where}: |theta_z_hat| beyond its bound"
    assert np.linalg.norm(c.theta_k_hat) <= bk * (1 + 1e-9), f"{where}: |theta_k_hat| beyond its bound"
    assert info["depth_hat_m"] >= c.config.z_min_m - 1e-12, f"{where}: z_hat {info['depth_hat_m']} < z_min"


def _bounds(controller) -> tuple[float, float]:
    f = controller.config.theta_norm_bound_factor
    bz = getattr(controller, "_theta_z_bound", f * max(np.linalg.norm(controller.theta_z_hat), 1e-9))
    bk = getattr(controller, "_theta_k_bound", f * max(np.linalg.norm(controller.theta_k_hat), 1e-9))
    return float(bz), float(bk)


def soak(total_ticks: int, seed: int, block_ticks: int, warmup_blocks: int = 1) -> dict:
    """Blocks of ``block_ticks``: one env (random ID, scenario, sim mode), episodes of random length with a random
    operator and seed each, then the env is closed. Returns ticks, episodes and the RSS after each block."""
    rng = np.random.default_rng(seed)
    scenarios = scenario_names()
    ticks = episodes = 0
    rss_after_block: list[float] = []
    combos = set()
    while ticks < total_ticks:
        env_id = ENV_IDS[rng.integers(len(ENV_IDS))]
        scenario = scenarios[rng.integers(len(scenarios))]
        sim_mode = "dynamic" if rng.random() < 0.3 else "kinematic"
        with contextlib.closing(gym.make(env_id, scenario=scenario, sim_mode=sim_mode)) as env:
            block_end = min(ticks + block_ticks, total_ticks)
            while ticks < block_end:
                op_name = OPERATORS[rng.integers(len(OPERATORS))]
                ep_seed = int(rng.integers(2**31 - 1))
                obs, info = env.reset(seed=ep_seed)
                op = None if op_name == "random" else make_operator(op_name, env)
                if op is not None:
                    op.reset(ep_seed)
                bounds = _bounds(env.unwrapped.controller)
                where0 = f"{env_id} {scenario} {sim_mode} {op_name} seed {ep_seed}"
                _check_tick(env, obs, 0.0, info, bounds, f"{where0} reset")
                combos.add((scenario, op_name))
                length = int(rng.integers(60, 700))
                for k in range(length):
                    a = rng.uniform(-1.0, 1.0, 6) if op is None else op.act(obs, info)
                    obs, reward, terminated, truncated, info = env.step(a)
                    ticks += 1
                    _check_tick(env, obs, reward, info, bounds, f"{where0} tick {k}")
                    if terminated or truncated or ticks >= block_end:
                        break
                assert finite_everywhere(env.unwrapped.episode_safety())
                episodes += 1
        gc.collect()
        rss_after_block.append(rss_mb())
    return {"ticks": ticks, "episodes": episodes, "rss": rss_after_block, "warmup": warmup_blocks, "combos": combos}


def test_soak_ci_5e3_ticks():
    r = soak(5_000, seed=20240610, block_ticks=1_000, warmup_blocks=1)
    assert r["ticks"] == 5_000 and r["episodes"] >= 5
    growth = r["rss"][-1] - r["rss"][r["warmup"] - 1]
    assert growth < 30.0, f"RSS grew {growth:.1f} MB over the soak (after each block: {r['rss']})"


@pytest.mark.slow
def test_soak_slow_1e5_ticks():
    r = soak(100_000, seed=7, block_ticks=2_500, warmup_blocks=2)
    assert r["ticks"] == 100_000
    assert len(r["combos"]) >= 20, r["combos"]  # most scenario x operator pairs were exercised
    growth = r["rss"][-1] - r["rss"][r["warmup"] - 1]
    assert growth < 60.0, f"RSS grew {growth:.1f} MB over the soak (after each block: {r['rss']})"
