"""Reliability: determinism. The same seed gives bitwise-identical trajectories in kinematic
mode (in one process, with other envs interleaved, after earlier episodes, whatever the global RNGs do, and across
two processes); in dynamic mode they agree within 1e-9."""

from __future__ import annotations

import hashlib
import json
import os
import random
import subprocess
import sys

import numpy as np
import pytest

import avnsi_gym  # noqa: F401
from avnsi_gym.operators import make_operator

#: (env ID, scenario, operator, seed): the human model's tremor, random clutter and a moving obstacle included
CASES = [
    ("avnsi_gym/NullSpaceReach-v0", "paper_task1_coworker", "human_paper", 3),
    ("avnsi_gym/NullSpaceReach-v0", "clutter", "repulsive", 8),
    ("avnsi_gym/NullSpaceTrack-v0", "moving_human", "grab_link", 5),
]
TICKS = 150


def trajectory(env, op_name: str, seed: int, ticks: int = TICKS, disturb=None) -> np.ndarray:
    obs, info = env.reset(seed=seed)
    op = make_operator(op_name, env)
    op.reset(seed)
    c = env.unwrapped.controller
    rows = []
    for k in range(ticks):
        if disturb is not None:
            disturb(k)
        obs, reward, _, _, info = env.step(op.act(obs, info))
        rows.append(
            np.concatenate(
                [
                    *(np.asarray(v, dtype=np.float64).ravel() for v in obs.values()),
                    info["x_px"],
                    info["u"],
                    info["d"],
                    c.theta_z_hat,
                    c.theta_k_hat,
                    [reward, info["depth_hat_m"], info["min_clearance_m"], info["lyapunov_V"]],
                ]
            )
        )
    return np.array(rows)


def digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


@pytest.mark.parametrize("env_id, scenario, op, seed", CASES, ids=[c[1] for c in CASES])
def test_kinematic_same_seed_bitwise_identical_in_process(make_env, env_id, scenario, op, seed):
    a_env, b_env = make_env(env_id, scenario=scenario), make_env(env_id, scenario=scenario)
    a = trajectory(a_env, op, seed)
    trajectory(b_env, "repulsive", seed + 1, ticks=50)  # b has run another episode first
    b = trajectory(b_env, op, seed)
    assert digest(a) == digest(b), f"first difference at tick {np.argmax(np.any(a != b, axis=1))}"


def test_kinematic_interleaved_envs_and_global_rngs_do_not_matter(make_env):
    env_id, scenario, op, seed = CASES[0]
    ref = trajectory(make_env(env_id, scenario=scenario), op, seed)
    a_env, b_env = make_env(env_id, scenario=scenario), make_env(env_id, scenario="clutter")
    b_obs, _ = b_env.reset(seed=99)

    def disturb(k):  # another env steps in between, and someone plays with the global RNGs
        b_env.step(np.full(6, np.sin(k)))
        np.random.seed(k)
        np.random.random(7)
        random.random()

    got = trajectory(a_env, op, seed, disturb=disturb)
    assert digest(got) == digest(ref)


_CHILD = r"""
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
import gymnasium as gym
from test_reliability_determinism import trajectory
out = {{}}
for env_id, scenario, op, seed, mode in json.loads(sys.argv[1]):
    env = gym.make(env_id, scenario=scenario, sim_mode=mode)
    out[f"{{scenario}}/{{mode}}"] = trajectory(env, op, seed)
    env.close()
np.savez(sys.argv[2], **out)
"""
CROSS = [(case, mode) for case in CASES[:2] for mode in ("kinematic", "dynamic")]


@pytest.fixture(scope="module")
def other_processes(tmp_path_factory):
    """Two fresh interpreters (different PYTHONHASHSEED), run side by side, each computing every CROSS case."""
    tmp = tmp_path_factory.mktemp("det")
    code = _CHILD.format(tests=os.path.dirname(__file__))
    spec = json.dumps([[*case, mode] for case, mode in CROSS])
    procs = []
    for hash_seed in ("1", "2"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed, MPLBACKEND="Agg")
        out = tmp / f"child{hash_seed}.npz"
        procs.append(
            (
                subprocess.Popen(
                    [sys.executable, "-c", code, spec, str(out)], env=env, stderr=subprocess.PIPE, text=True
                ),
                out,
            )
        )
    results = []
    for proc, out in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
        with np.load(out) as data:
            results.append({k: data[k] for k in data.files})
    return results


@pytest.mark.parametrize("case", CASES[:2], ids=[c[1] for c in CASES[:2]])
def test_kinematic_bitwise_identical_across_processes(make_env, case, other_processes):
    here = digest(trajectory(make_env(case[0], scenario=case[1]), case[2], case[3]))
    key = f"{case[1]}/kinematic"
    assert digest(other_processes[0][key]) == digest(other_processes[1][key]) == here


@pytest.mark.parametrize("case", CASES[:2], ids=[c[1] for c in CASES[:2]])
def test_dynamic_identical_within_1e_9(make_env, case, other_processes):
    env_id, scenario, op, seed = case
    a_env = make_env(env_id, scenario=scenario, sim_mode="dynamic")
    b_env = make_env(env_id, scenario=scenario, sim_mode="dynamic")
    a = trajectory(a_env, op, seed)
    trajectory(b_env, "none", seed + 1, ticks=40)
    b = trajectory(b_env, op, seed)
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-9)
    for other in other_processes:
        np.testing.assert_allclose(other[f"{scenario}/dynamic"], a, rtol=0, atol=1e-9)


def test_different_seeds_differ(make_env):
    env_id, scenario, op, _ = CASES[1]
    env = make_env(env_id, scenario=scenario)
    assert digest(trajectory(env, op, 1, ticks=30)) != digest(trajectory(env, op, 2, ticks=30))
