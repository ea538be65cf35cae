"""rl-zoo3 trains and replays an avnsi-gym agent from the shipped ``hyperparams/*.yml`` (its own format)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "avnsi_gym/NullSpaceReach-v0"
#: a tiny budget: one env, short episodes in the empty scene (the planner base then never searches)
TINY = ["-n", "128", "--log-interval", "1", "-params", "n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1"]
ENV_KWARGS = ["--env-kwargs", "scenario:'empty'", "max_episode_steps:40"]

pytest.importorskip("rl_zoo3", reason="rl-zoo3 is in the dev extra: pip install -e '.[dev]'")


@pytest.mark.parametrize("name", ["ppo.yml", "sac.yml"])
def test_hyperparams_are_keyed_by_registered_env_ids(name):
    import gymnasium as gym

    import avnsi_gym  # noqa: F401

    conf = yaml.safe_load((ROOT / "hyperparams" / name).read_text())
    for env_id, params in conf.items():
        gym.spec(env_id)
        assert params["env_wrapper"][0] == "gymnasium.wrappers.FlattenObservation"
        assert params["policy"] == "MlpPolicy"


def test_rl_zoo3_trains_and_enjoys_a_tiny_ppo_run(tmp_path):
    logs = tmp_path / "logs"
    train = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "avnsi_gym"]
        + ["--conf-file", str(ROOT / "hyperparams" / "ppo.yml"), "-f", str(logs), "--eval-freq", "-1"]
        + TINY
        + ENV_KWARGS,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert train.returncode == 0, train.stderr[-3000:]
    assert re.search(r"ep_rew_mean\s*\|\s*-?\d", train.stdout), train.stdout[-2000:]
    (run,) = (logs / "ppo").iterdir()
    stem = ENV_ID.replace("/", "-")  # rl-zoo3's file name of the env ID
    assert (run / f"{stem}.zip").is_file() and (run / stem / "vecnormalize.pkl").is_file()
    enjoy = subprocess.run(
        [sys.executable, "-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV_ID, "--gym-packages", "avnsi_gym"]
        + ["-f", str(logs), "-n", "45", "--no-render"]
        + ENV_KWARGS,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert enjoy.returncode == 0, enjoy.stderr[-3000:]
    assert re.search(r"Mean reward: -?\d", enjoy.stdout) and "Episode Length 40" in enjoy.stdout, enjoy.stdout[-2000:]
