"""avnsi_gym.experiments.train: a tiny residual-PPO run, checkpoints loading through the policy operator, resume."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from avnsi_gym.config import ConfigError  # noqa: E402
from avnsi_gym.experiments.train import latest_checkpoint, load_train_config, run_training  # noqa: E402
from avnsi_gym.operators import make_operator  # noqa: E402
from tests.helpers import write_yaml  # noqa: E402

TINY = {
    "algo": "PPO",
    "n_envs": 2,
    "normalize": True,
    "total_timesteps": 512,
    "seed": 3,
    "max_episode_steps": 60,
    "checkpoint_freq": 256,
    "residual": {"base": "repulsive", "scale": 0.3},
    "scenarios": [
        {"scenario": "clutter", "scenario_split": "train"},
        {"scenario": "paper_task2_toolbox", "env_id": "avnsi_gym/NullSpaceTrack-v0"},
    ],
    "eval": {
        "scenarios": [{"scenario": "clutter", "scenario_split": "heldout"}],
        "eval_freq": 256,
        "n_eval_episodes": 1,
        "max_episode_steps": 30,
    },
    "hyperparams": {"n_steps": 128, "batch_size": 64, "n_epochs": 1},
    "policy_kwargs": {"net_arch": [16, 16]},
}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    cfg = write_yaml(tmp, TINY)
    out = tmp / "run"
    sb3_default_dirs = set(Path(tempfile.gettempdir()).glob("SB3-*"))
    summary = run_training(cfg, out, progress=False)
    leaked = set(Path(tempfile.gettempdir()).glob("SB3-*")) - sb3_default_dirs
    return {"tmp": tmp, "cfg": cfg, "out": out, "summary": summary, "leaked": leaked}


def _acts(make_env, op, env_id="avnsi_gym/NullSpaceReach-v0", scenario="clutter", steps=20):
    env = make_env(env_id, scenario=scenario, scenario_split="heldout")
    obs, info = env.reset(seed=1)
    op_ = make_operator("policy", env, **op)
    op_.reset(1)
    for _ in range(steps):
        a = op_.act(obs, info)
        assert a.shape == (6,) and a.dtype == np.float32
        assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            break


def test_smoke_training_writes_files(trained):
    out = trained["out"]
    assert trained["summary"]["num_timesteps"] >= TINY["total_timesteps"]
    for f in ("model.zip", "vecnormalize.pkl", "agent.json", "config.yaml", "learning_curve.png", "training.json"):
        assert (out / f).is_file(), f
    assert (out / "eval" / "evaluations.npz").is_file() and (out / "eval" / "best_model.zip").is_file()
    evals = np.load(out / "eval" / "evaluations.npz")
    assert len(evals["timesteps"]) >= 1 and evals["results"].shape[0] == len(evals["timesteps"])
    assert sorted(p.name for p in (out / "eval").iterdir()) == ["best_model.zip", "evaluations.npz"]  # no scratch
    found = latest_checkpoint(out / "checkpoints")
    assert found is not None and found[1] is not None and found[2] >= TINY["total_timesteps"]
    assert not list(out.rglob("*.tmp"))  # atomic writes leave no temporaries
    agent = json.loads((out / "agent.json").read_text())
    assert agent["residual_base"] == "repulsive" and agent["algo"] == "PPO"


def test_training_logs_to_tensorboard_inside_the_run_folder(trained):
    events = list((trained["out"] / "tb").rglob("events.out.tfevents.*"))
    assert events and all(e.stat().st_size > 0 for e in events)
    assert not trained["leaked"], f"SB3 wrote its default log folder outside the run: {trained['leaked']}"


def test_checkpoint_and_folder_load_through_policy_operator(make_env, trained):
    out = trained["out"]
    _acts(make_env, {"path": str(out)})  # the agent folder: model, statistics, residual from agent.json
    model, vn, _ = latest_checkpoint(out / "checkpoints")
    _acts(
        make_env,
        {"path": str(model), "vecnormalize_path": str(vn), "residual_base": "repulsive", "residual_scale": 0.3},
    )


def test_resume_continues_the_step_count(trained, tmp_path):
    out = trained["out"]
    before = trained["summary"]["num_timesteps"]
    more = dict(TINY, total_timesteps=before + 256)
    cfg = write_yaml(tmp_path, more)
    summary = run_training(cfg, out, resume=True, progress=False)
    assert summary["start_timesteps"] == before
    assert summary["num_timesteps"] > before
    assert latest_checkpoint(out / "checkpoints")[2] == summary["num_timesteps"]


def test_total_timesteps_argument_replaces_the_config_and_extends_on_resume(trained, tmp_path):
    out = tmp_path / "short"
    small = run_training(trained["cfg"], out, progress=False, total_timesteps=256)
    assert small["total_timesteps"] == 256 and 256 <= small["num_timesteps"] < TINY["total_timesteps"]
    more = run_training(trained["cfg"], out, resume=True, progress=False, total_timesteps=small["num_timesteps"] + 256)
    assert more["start_timesteps"] == small["num_timesteps"] and more["num_timesteps"] > small["num_timesteps"]
    with pytest.raises(ValueError, match="total_timesteps must be a positive integer"):
        run_training(trained["cfg"], tmp_path / "bad", progress=False, total_timesteps=0)


def test_resume_with_another_config_is_refused_naming_the_keys(trained, tmp_path):
    out = trained["out"]
    steps = latest_checkpoint(out / "checkpoints")[2]
    other = dict(TINY, seed=7, total_timesteps=steps + 256, hyperparams=dict(TINY["hyperparams"], n_epochs=2))
    with pytest.raises(ValueError, match=r"differs .* in hyperparams\.n_epochs, seed; a resumed run may change only"):
        run_training(write_yaml(tmp_path, other), out, resume=True, progress=False)
    assert latest_checkpoint(out / "checkpoints")[2] == steps  # nothing trained, nothing overwritten
    assert yaml.safe_load((out / "config.yaml").read_text())["seed"] == TINY["seed"]


def test_resume_of_a_finished_run_is_refused(trained, tmp_path):
    out = trained["out"]
    steps = latest_checkpoint(out / "checkpoints")[2]
    before = (out / "training.json").read_text()
    with pytest.raises(ValueError, match=f"already holds {steps} steps.*raise total_timesteps"):
        run_training(write_yaml(tmp_path, dict(TINY, total_timesteps=steps)), out, resume=True, progress=False)
    assert (out / "training.json").read_text() == before


def test_shipped_presets_load_by_name_and_empty_files_are_refused(tmp_path):
    assert load_train_config("ppo").train.algo == "PPO"
    presets = (
        "dagger, dagger_clairvoyant, dagger_push, dagger_push_ahead, dagger_push_sweeps, ppo, ppo_from_dagger, "
        "ppo_from_dagger_push, sac"
    )
    with pytest.raises(ConfigError, match=f"'nosuch' does not exist.*shipped presets: {presets}"):
        load_train_config("nosuch")
    empty = tmp_path / "empty.yaml"
    empty.write_text("# only a comment\n")
    with pytest.raises(ConfigError, match="empty.yaml: the file is empty"):
        load_train_config(empty)


def test_fresh_run_into_a_folder_with_checkpoints_is_refused(trained):
    with pytest.raises(ValueError, match="resume"):
        run_training(trained["cfg"], trained["out"], progress=False)


def test_resume_without_checkpoint_names_the_folder(tmp_path):
    cfg = write_yaml(tmp_path, TINY)
    with pytest.raises(ValueError, match="no checkpoint"):
        run_training(cfg, tmp_path / "empty", resume=True, progress=False)


def test_missing_and_corrupt_model_files_name_the_path(env, tmp_path):
    missing = tmp_path / "missing.zip"
    with pytest.raises(ValueError, match="missing.zip"):
        make_operator("policy", env, path=str(missing))
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"not a zip at all")
    with pytest.raises(ValueError, match="corrupt.zip"):
        make_operator("policy", env, path=str(corrupt))
    folder = tmp_path / "agent"
    folder.mkdir()
    with pytest.raises(ValueError, match="model"):
        make_operator("policy", env, path=str(folder))


@pytest.mark.parametrize(
    "patch, key",
    [
        ({"bogus": 1}, "bogus"),
        ({"hyperparams": {"n_stepz": 8}}, "hyperparams.n_stepz"),
        ({"policy_kwargs": {"foo": 1}}, "policy_kwargs.foo"),
        ({"env_kwargs": {"nope": 1}}, "env_kwargs.nope"),
        ({"algo": "DQN"}, "algo"),
        ({"vec_env": "ray"}, "vec_env"),
        ({"n_envs": 0}, "n_envs"),
        ({"scenarios": [{"scenario": "clutter", "split": "train"}]}, "scenarios[0].split"),
        ({"residual": {"base": "paper"}}, "base"),
    ],
)
def test_bad_config_names_file_and_key(tmp_path, patch, key):
    p = write_yaml(tmp_path, dict(TINY, **patch), name="bad.yaml")
    with pytest.raises(ConfigError) as exc:
        load_train_config(p)
    assert "bad.yaml" in str(exc.value) and key in str(exc.value)


def test_multi_input_policy_trains_on_the_dict_observation_and_loads(make_env, tmp_path):
    cfg = dict(TINY, policy="MultiInputPolicy", residual={"base": "none"}, total_timesteps=128, n_envs=1,
               env_kwargs={"observe_parts": 4}, eval={"scenarios": []})  # fmt: skip
    cfg["hyperparams"] = {"n_steps": 64, "batch_size": 32, "n_epochs": 1}
    run_training(write_yaml(tmp_path, cfg), tmp_path / "run", progress=False)
    from stable_baselines3 import PPO

    model = PPO.load(tmp_path / "run" / "model.zip", device="cpu")
    assert "part_mask" in model.observation_space.spaces  # the Dict itself, the parts keys in it
    env = make_env("avnsi_gym/NullSpaceReach-v0", scenario="coworker_reach", observe_parts=4)
    op = make_operator("policy", env, path=str(tmp_path / "run"))
    obs, info = env.reset(seed=0)
    assert op.act(obs, info).shape == (6,)
    with pytest.raises(ConfigError, match="MlpPolicy"):
        load_train_config(write_yaml(tmp_path, dict(cfg, residual={"base": "repulsive"}), "bad.yaml"))


def test_shipped_configs_validate():
    from avnsi_gym.resources import configs_dir

    # the ppo_from_dagger presets need their init_from run folders (relative to the working folder)
    imitation = ("dagger", "dagger_clairvoyant", "dagger_push", "dagger_push_ahead", "dagger_push_sweeps")
    for name in ("ppo", "sac", *imitation):
        load_train_config(configs_dir() / "train" / f"{name}.yaml")
