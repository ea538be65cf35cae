"""``policy``: a stable-baselines3 model file as the operator."""

import json
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import FlattenObservation

from avnsi_gym.operators import make_operator

ENV_ID = "avnsi_gym/NullSpaceReach-v0"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny PPO (128 steps) and its VecNormalize statistics, saved to a temp folder."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    out = tmp_path_factory.mktemp("policy")
    env = FlattenObservation(gym.make(ENV_ID))
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    model.set_logger(Logger(folder=None, output_formats=[]))  # not SB3's default SB3-<date> temp folder
    model.learn(128)
    model.save(out / "ppo.zip")
    env.close()
    venv = VecNormalize(DummyVecEnv([lambda: FlattenObservation(gym.make(ENV_ID))]), norm_reward=False)
    venv.reset()
    for _ in range(50):
        venv.step(np.array([venv.action_space.sample()]))
    venv.save(out / "vecnormalize.pkl")
    venv.close()
    return {"model": model, "path": out / "ppo.zip", "vecnormalize": out / "vecnormalize.pkl", "dir": out}


def test_policy_acts_like_the_saved_model(trained, env):
    op = make_operator("policy", env, path=str(trained["path"]))
    obs, info = env.reset(seed=0)
    op.reset(0)
    for _ in range(20):
        a = op.act(obs, info)
        assert a.dtype == np.float32 and a.shape == (6,) and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
        flat = spaces.flatten(env.unwrapped.observation_space, obs)
        expected, _ = trained["model"].predict(flat, deterministic=True)
        np.testing.assert_allclose(a, np.clip(expected, -1, 1), atol=1e-6)
        np.testing.assert_array_equal(op.act(obs, info), a)  # deterministic
        obs, _, _, _, info = env.step(a)


def test_path_without_zip_suffix_and_algo_case(trained, env):
    op = make_operator("policy", env, path=str(trained["dir"] / "ppo"), algo="ppo")
    assert op.algo == "PPO" and op.path.name == "ppo.zip"


def test_vecnormalize_statistics_are_applied(trained, env):
    op = make_operator("policy", env, path=trained["path"], vecnormalize_path=trained["vecnormalize"])
    obs, info = env.reset(seed=0)
    with open(trained["vecnormalize"], "rb") as fh:
        stats = pickle.load(fh)  # SB3's own normalize_obs is the reference
    flat = spaces.flatten(env.unwrapped.observation_space, obs)
    expected_in = stats.normalize_obs(flat)
    np.testing.assert_allclose(op.preprocess(obs), expected_in, rtol=1e-5, atol=1e-6)
    assert not np.allclose(op.preprocess(obs), flat)  # the statistics did change the input
    expected, _ = trained["model"].predict(expected_in.astype(np.float32), deterministic=True)
    np.testing.assert_allclose(op.act(obs, info), np.clip(expected, -1, 1), atol=1e-5)


def test_without_a_path_the_shipped_agent_is_loaded(env):
    op = make_operator("policy", env)
    obs, info = env.reset(seed=0)
    op.reset(0)
    a = op.act(obs, info)
    assert a.shape == (6,) and a.dtype == np.float32 and np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)


def test_default_agent_is_the_standalone_push_weight_network(env):
    """The default agent acts alone (no base operator) and computes the keys it was trained on itself: the env
    observes neither parts nor push directions."""
    from avnsi_gym.operators.policy import default_agent_dir
    from avnsi_gym.operators.push_weight_policy import PushWeightPolicy

    op = make_operator("policy", env)
    assert op.path == default_agent_dir("dagger_push") / "model.zip"
    assert op.base is None and op.residual_base == "none"
    assert isinstance(op.model.policy, PushWeightPolicy)
    assert op.push is not None and op.parts is op.push.parts  # one nearest-parts search per tick for both
    assert not any(k.startswith("part_") or k.endswith("push_direction") for k in env.observation_space.spaces)


def test_residual_agent_acts_on_the_base_it_was_trained_with(env):
    """agents/residual_ppo: agent.json's residual base and its config are the ones of its training config, and the
    loaded operator's base has exactly that operator config."""
    import yaml

    from avnsi_gym.operators.policy import default_agent_dir

    folder = default_agent_dir("residual_ppo")
    residual = yaml.safe_load((folder / "config.yaml").read_text())["residual"]
    trained_on = residual.get("base_config") or None
    agent = json.loads((folder / "agent.json").read_text())
    assert agent["residual_base"] == residual["base"] and agent["residual_base_config"] == trained_on
    op = make_operator("policy", env, path=folder)
    assert op.residual_base == residual["base"] == "planner" and op.residual_base_config == trained_on
    kwargs = {} if trained_on is None else {"config": trained_on}
    assert op.base.config == make_operator(residual["base"], env, **kwargs).config


def test_residual_base_config_reaches_the_base_and_bad_names_fail(make_env):
    from avnsi_gym.operators.policy import ResidualWrapper

    flat = FlattenObservation(make_env(ENV_ID))
    assert ResidualWrapper(flat, base_config="repulsive_static").base.config.anticipation_s == 0.0
    assert ResidualWrapper(flat).base.config.anticipation_s > 0.0
    with pytest.raises(ValueError, match="no_such_config"):
        ResidualWrapper(flat, base_config="no_such_config")


def test_missing_file_names_the_path(env, tmp_path):
    missing = tmp_path / "nope.zip"
    with pytest.raises(ValueError, match="nope.zip"):
        make_operator("policy", env, path=str(missing))


@pytest.mark.parametrize("content", [b"\x00garbage\xff" * 100, b"PK\x03\x04 not really a zip"])
def test_corrupt_file_names_the_path(env, tmp_path, content):
    bad = tmp_path / "corrupt.zip"
    bad.write_bytes(content)
    with pytest.raises(ValueError, match="corrupt.zip"):
        make_operator("policy", env, path=str(bad))


def test_corrupt_vecnormalize_names_the_path(trained, env, tmp_path):
    bad = tmp_path / "stats.pkl"
    bad.write_bytes(b"\x80\x04garbage")
    with pytest.raises(ValueError, match="stats.pkl"):
        make_operator("policy", env, path=trained["path"], vecnormalize_path=bad)
    with pytest.raises(ValueError, match="missing.pkl"):
        make_operator("policy", env, path=trained["path"], vecnormalize_path=tmp_path / "missing.pkl")


def test_unknown_algo_and_mismatched_algo(trained, env):
    with pytest.raises(ValueError, match="DQN"):
        make_operator("policy", env, path=trained["path"], algo="DQN")
    with pytest.raises(ValueError, match="ppo.zip"):
        make_operator("policy", env, path=trained["path"], algo="SAC")  # a PPO file is not a SAC model


@pytest.mark.parametrize("attack", ["negative_variance", "nan_mean", "zero_clip"])
def test_vecnormalize_with_impossible_statistics_names_the_file(trained, env, tmp_path, attack):
    """A pickle that loads but holds a negative variance (or a NaN mean, a clip of 0) would turn every
    observation into NaN; it is refused when the operator is built, naming the file."""
    import pickle

    with open(trained["vecnormalize"], "rb") as fh:
        vn = pickle.load(fh)
    if attack == "negative_variance":
        vn.obs_rms.var = vn.obs_rms.var.copy()
        vn.obs_rms.var[0] = -1.0
    elif attack == "nan_mean":
        vn.obs_rms.mean = vn.obs_rms.mean.copy()
        vn.obs_rms.mean[3] = float("nan")
    else:
        vn.clip_obs = 0.0
    vn.venv, vn.class_attributes, vn.returns = None, {}, None  # what VecNormalize.__getstate__ drops again
    bad = tmp_path / "tampered.pkl"
    with open(bad, "wb") as fh:
        pickle.dump(vn, fh)
    with pytest.raises(ValueError, match=r"tampered\.pkl.*corrupt"):
        make_operator("policy", env, path=trained["path"], vecnormalize_path=bad)


@pytest.mark.parametrize("activation", ["Tanh", "ReLU", "ELU"])
def test_numpy_mean_action_agrees_with_torch_or_is_not_used(env, tmp_path, activation):
    """A plain tanh / ReLU MLP's mean action is computed in numpy and agrees with torch's mode to float32 rounding;
    a network it cannot copy (here ELU) keeps torch's path, with the same actions."""
    import torch
    from stable_baselines3 import PPO

    from avnsi_gym.operators.policy import NumpyMeanAction

    flat = FlattenObservation(gym.make(ENV_ID))
    kwargs = {"net_arch": [32, 16], "activation_fn": getattr(torch.nn, activation)}
    PPO("MlpPolicy", flat, policy_kwargs=kwargs, seed=1, device="cpu").save(tmp_path / "m.zip")
    flat.close()
    op = make_operator("policy", env, path=str(tmp_path / "m.zip"))
    assert isinstance(op._mode_of, NumpyMeanAction) == (activation != "ELU")
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 3.0, (20, op.model.observation_space.shape[0])).astype(np.float32)
    with torch.no_grad():
        mode = op.model.policy.get_distribution(torch.as_tensor(x)).mode().numpy()
    got = np.array([op.decide(row) for row in x])
    np.testing.assert_allclose(got, mode, rtol=0, atol=1e-5)
    assert np.abs(mode).max() > 1e-3  # the weights are not zero: the comparison sees the network
