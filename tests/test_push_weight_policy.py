"""avnsi_gym.operators.push_weight_policy: a policy whose mean action weighs the observed push directions, trained
by DAgger and loaded by the policy operator."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402

from avnsi_gym.config import ConfigError  # noqa: E402
from avnsi_gym.envs.push_directions import PushDirectionObservation  # noqa: E402
from avnsi_gym.experiments.train import load_train_config, run_training  # noqa: E402
from avnsi_gym.operators import make_operator  # noqa: E402
from avnsi_gym.operators.push_weight_policy import PushWeightPolicy  # noqa: E402
from tests.helpers import write_yaml  # noqa: E402
from tests.test_imitation import STEPS, TINY  # noqa: E402

PUSH = dict(TINY, policy="PushWeightPolicy")


def _policy(slices=((2, 2),), dim=20) -> PushWeightPolicy:
    box = spaces.Box(-1.0, 1.0, (dim,), np.float32)
    act = spaces.Box(-1.0, 1.0, (6,), np.float32)
    return PushWeightPolicy(box, act, lambda _: 1e-3, direction_slices=slices, net_arch=[8])


def test_the_mean_action_is_a_free_term_plus_the_weighted_directions():
    policy = _policy()
    with torch.no_grad():
        for p in policy.parameters():
            p.normal_()
    x = torch.rand(5, 20) * 2 - 1
    u = x[:, 2:14].reshape(5, 2, 6)
    ex, head = policy.mlp_extractor, policy.action_net
    with torch.no_grad():
        h = ex.policy_net(x)
        expected = head.free(h) + (head.weight(h)[..., None] * u).sum(1)
        got = policy.get_distribution(x).distribution.mean
    torch.testing.assert_close(got, expected)
    # the weights are functions of the whole observation, the directions enter linearly once they are fixed
    x2 = x.clone()
    x2[:, 2:14] = 0.0
    with torch.no_grad():
        free = head.free(ex.policy_net(x2))
        torch.testing.assert_close(policy.get_distribution(x2).distribution.mean, free)


def test_the_profile_adds_one_shared_function_of_each_pushs_features():
    box = spaces.Box(-1.0, 1.0, (20,), np.float32)
    act = spaces.Box(-1.0, 1.0, (6,), np.float32)
    rows = [[0, -1, -1], [1, 15, -2]]  # push 1: distance x0; push 2: distance x1, approach speed x15, a part
    policy = PushWeightPolicy(box, act, lambda _: 1e-3, direction_slices=[(2, 2)], profile_index=rows, net_arch=[8])
    with torch.no_grad():
        for p in policy.parameters():
            p.normal_(std=0.5)
    x = torch.rand(5, 20) * 2 - 1
    head = policy.action_net
    phi = torch.stack([torch.stack([x[:, 0], 0 * x[:, 0], 0 * x[:, 0]], -1),
                       torch.stack([x[:, 1], x[:, 15], 1 + 0 * x[:, 0]], -1)], 1)  # fmt: skip
    with torch.no_grad():
        h = policy.mlp_extractor.policy_net(x)
        w = head.weight(h) + head.profile(phi)[..., 0]  # the same g for both pushes
        expected = head.free(h) + (w[..., None] * x[:, 2:14].reshape(5, 2, 6)).sum(1)
        torch.testing.assert_close(policy.get_distribution(x).distribution.mean, expected)
        fast = policy.numpy_mean_action()
        for row in range(5):
            np.testing.assert_allclose(fast(x[row].numpy()), expected[row].numpy(), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(policy.raw_observation_index(), [0, 1, *range(2, 14), 15])  # directions, features
    with pytest.raises(ValueError, match="profile_index"):
        PushWeightPolicy(box, act, lambda _: 1e-3, direction_slices=[(2, 2)], profile_index=rows[:1])


@pytest.mark.parametrize("slices", [(), ((15, 1),), ((-1, 1),), ((0, 0),), "nonsense"])
def test_bad_direction_slices_are_refused(slices):
    with pytest.raises(ValueError, match="direction_slices"):
        _policy(slices)


@pytest.fixture(scope="module")
def push_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("push")
    out = tmp / "run"
    return out, run_training(write_yaml(tmp, PUSH), out, progress=False)


def test_the_operator_computes_what_the_policy_was_trained_on(push_run, make_env):
    out, summary = push_run
    assert summary["samples"] == 4 * STEPS
    assert json.loads((out / "agent.json").read_text())["push_directions"] is True
    plain = make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout")
    seeing = PushDirectionObservation(
        make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout", observe_parts=4)
    )
    op = make_operator("policy", plain, path=str(out))
    vn = op.normalizer.vec_normalize
    obs, info = plain.reset(seed=3)
    trained_obs, _ = seeing.reset(seed=3)
    seen = False  # some direction was non-zero: the comparison covered them
    for _ in range(STEPS):
        x = spaces.flatten(seeing.observation_space, trained_obs).astype(np.float32)  # as DAgger stored it
        np.testing.assert_array_equal(op.preprocess(obs), vn.normalize_obs(x).astype(np.float32))
        a = op.act(obs, info)
        seen |= bool(np.abs(trained_obs["part_push_direction"]).max() > 0)
        obs, _, _, _, info = plain.step(a)
        trained_obs = seeing.step(a)[0]
    for offset, count in op.model.policy.direction_slices:  # the directions reach the policy unnormalised
        np.testing.assert_array_equal(vn.obs_rms.mean[offset : offset + 6 * count], 0.0)
        np.testing.assert_allclose(vn.obs_rms.var[offset : offset + 6 * count] + vn.epsilon, 1.0)
    assert seen


@pytest.mark.parametrize(
    "patch, key",
    [
        ({"residual": {"base": "repulsive"}}, "residual.base"),
        ({"algo": "PPO", "imitation": {}}, "init_from"),  # RL needs statistics that keep the directions as they are
        ({"algo": "PPO", "imitation": {}, "init_from": "some/run", "norm_reward": True}, "norm_reward"),
        ({"algo": "SAC", "imitation": {}, "normalize": False}, "policy"),
        ({"policy_kwargs": {"push_profile": "yes"}}, "policy_kwargs.push_profile"),
        ({"algo": "bc", "imitation": {"expert": "some/dataset-v0", "rounds": 1}}, "imitation.expert"),
    ],
)
def test_bad_push_weight_config_names_the_key(tmp_path, patch, key):
    with pytest.raises(ConfigError) as exc:
        load_train_config(write_yaml(tmp_path, dict(PUSH, **patch), name="bad.yaml"))
    assert "bad.yaml" in str(exc.value) and key in str(exc.value)


def _assert_the_fast_decision_is_predicts(op, env) -> None:
    """Along an episode the operator drives: its numpy decision is SB3's deterministic predict (clipped)."""
    obs, info = env.reset(seed=4)
    for _ in range(STEPS):
        x = op.preprocess(obs)
        predicted, _ = op.model.predict(x, deterministic=True)
        np.testing.assert_allclose(op.decide(x), np.clip(predicted, -1, 1), atol=1e-5)
        obs, _, _, _, info = env.step(op.act(obs, info))


def test_the_fast_decision_is_what_predict_returns(push_run, make_env):
    from avnsi_gym.operators.push_weight_policy import NumpyPushWeightMean

    out, _ = push_run
    env = make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout")
    op = make_operator("policy", env, path=str(out))
    assert isinstance(op._mode_of, NumpyPushWeightMean)
    _assert_the_fast_decision_is_predicts(op, env)


def test_ppo_continues_a_push_run_with_its_statistics_fixed(push_run, tmp_path):
    """PPO from a dagger PushWeightPolicy run updates the weights and never the observation statistics (running ones
    would rescale the push directions the policy sums); its agent folder loads as a push agent."""
    from stable_baselines3 import PPO

    out, _ = push_run
    cfg = dict(PUSH, algo="PPO", n_envs=1, total_timesteps=128, init_from=str(out), norm_reward=False,
               eval={"scenarios": []})  # fmt: skip
    cfg["hyperparams"] = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "learning_rate": 1e-3}
    run_training(write_yaml(tmp_path, cfg), tmp_path / "ppo", progress=False)
    with open(out / "vecnormalize.pkl", "rb") as fh:
        before = pickle.load(fh)
    with open(tmp_path / "ppo" / "vecnormalize.pkl", "rb") as fh:
        after = pickle.load(fh)
    np.testing.assert_array_equal(after.obs_rms.mean, before.obs_rms.mean)
    np.testing.assert_array_equal(after.obs_rms.var, before.obs_rms.var)
    src = PPO.load(out / "model.zip", device="cpu").policy.state_dict()
    got = PPO.load(tmp_path / "ppo" / "model.zip", device="cpu").policy
    assert isinstance(got, PushWeightPolicy)
    assert any(not torch.equal(src[k], v) for k, v in got.state_dict().items())  # it did learn
    assert json.loads((tmp_path / "ppo" / "agent.json").read_text())["push_directions"] is True


@pytest.mark.parametrize("warmup", [128, 64])
def test_critic_warmup_trains_the_value_network_alone_first(push_run, tmp_path, warmup):
    """PPO from a push run with a critic warm-up: while it lasts, the actor (layers, action net, log std) stays the
    copied one bit for bit and the critic learns; the update after it trains the actor too. ``init_log_std`` sets the
    copied policy's exploration."""
    from stable_baselines3 import PPO

    from avnsi_gym.experiments.callbacks import CRITIC_PREFIXES

    out, _ = push_run
    cfg = dict(PUSH, algo="PPO", n_envs=1, total_timesteps=128, init_from=str(out), norm_reward=False,
               critic_warmup_steps=warmup, init_log_std=-2.5, eval={"scenarios": []})  # fmt: skip
    cfg["hyperparams"] = {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "learning_rate": 1e-3}
    run_training(write_yaml(tmp_path, cfg), tmp_path / "ppo", progress=False)
    src = PPO.load(out / "model.zip", device="cpu").policy.state_dict()
    got = PPO.load(tmp_path / "ppo" / "model.zip", device="cpu").policy.state_dict()
    critic = [k for k in got if k.startswith(CRITIC_PREFIXES)]
    actor = [k for k in got if k not in critic and k != "log_std"]
    assert critic and actor
    assert all(not torch.equal(got[k], src[k]) for k in critic)
    if warmup >= 128:  # every update was in the warm-up
        assert all(torch.equal(got[k], src[k]) for k in actor)
        assert torch.all(got["log_std"] == -2.5)
    else:  # the second update trained the actor
        assert any(not torch.equal(got[k], src[k]) for k in actor)


NO_RUN = {"init_from": "", "algo": "PPO", "imitation": {}}


@pytest.mark.parametrize(
    "patch",
    [{"critic_warmup_steps": 1000}, {"init_log_std": -2.0}, {"critic_warmup_steps": 1000, **NO_RUN},
     {"init_log_std": -2.0, **NO_RUN}],
)  # fmt: skip
def test_critic_warmup_and_init_log_std_need_ppo_from_a_run(tmp_path, patch):
    """Both keys tune PPO continuing a copied policy: with dagger, or with PPO from fresh weights, they are refused."""
    with pytest.raises(ConfigError, match=next(iter(patch))):
        load_train_config(write_yaml(tmp_path, dict(PUSH, normalize=False, **patch), name="bad.yaml"))


def test_a_profile_run_keeps_its_features_raw_and_decides_in_numpy(tmp_path, make_env):
    """DAgger into a PushWeightPolicy with the shared profile: the profile's features stay out of the statistics as
    the directions do, and the operator's numpy decision is the model's; push_profile needs a PushWeightPolicy."""
    from avnsi_gym.envs.push_directions import profile_index
    from avnsi_gym.operators.push_weight_policy import NumpyPushWeightMean

    cfg = dict(PUSH, policy_kwargs={"net_arch": [16, 16], "push_profile": True})
    cfg["imitation"] = dict(PUSH["imitation"], rounds=1)
    out = tmp_path / "run"
    run_training(write_yaml(tmp_path, cfg), out, progress=False)
    env = make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout")
    op = make_operator("policy", env, path=str(out))
    assert isinstance(op._mode_of, NumpyPushWeightMean) and op._mode_of.profile is not None
    vn = op.normalizer.vec_normalize
    seeing = PushDirectionObservation(
        make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout", observe_parts=4)
    )
    rows = np.array(profile_index(seeing.observation_space))
    features = rows[rows >= 0]
    np.testing.assert_array_equal(vn.obs_rms.mean[features], 0.0)
    np.testing.assert_allclose(vn.obs_rms.var[features] + vn.epsilon, 1.0)
    _assert_the_fast_decision_is_predicts(op, env)
    with pytest.raises(ConfigError, match="push_profile"):
        load_train_config(write_yaml(tmp_path, dict(cfg, policy="MlpPolicy"), name="mlp.yaml"))


def test_a_look_ahead_run_is_what_the_operator_computes(tmp_path, make_env):
    """push_ahead_s: the training envs add the look-ahead keys, agent.json records the times and the operator computes
    the same observation itself; the key needs a PushWeightPolicy and times in (0, 10] s."""
    cfg = dict(PUSH, push_ahead_s=[1.0, 2.0])
    cfg["imitation"] = dict(PUSH["imitation"], rounds=1)
    out = tmp_path / "run"
    run_training(write_yaml(tmp_path, cfg), out, progress=False)
    assert json.loads((out / "agent.json").read_text())["push_ahead_s"] == [1.0, 2.0]
    plain = make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout")
    seeing = PushDirectionObservation(
        make_env("avnsi_gym/NullSpaceReach-v0", scenario="moving_human", scenario_split="heldout", observe_parts=4),
        ahead_s=[1.0, 2.0],
    )
    op = make_operator("policy", plain, path=str(out))
    vn = op.normalizer.vec_normalize
    obs, info = plain.reset(seed=3)
    trained_obs, _ = seeing.reset(seed=3)
    seen = False
    for _ in range(STEPS):
        x = spaces.flatten(seeing.observation_space, trained_obs).astype(np.float32)
        np.testing.assert_array_equal(op.preprocess(obs), vn.normalize_obs(x).astype(np.float32))
        seen |= bool(np.abs(trained_obs["part_ahead_push_direction"]).max() > 0)
        a = op.act(obs, info)
        obs, _, _, _, info = plain.step(a)
        trained_obs = seeing.step(a)[0]
    assert seen
    for bad, key in (({"policy": "MlpPolicy"}, "push_ahead_s"), ({"push_ahead_s": [0.0]}, "push_ahead_s")):
        with pytest.raises(ConfigError, match=key):
            load_train_config(write_yaml(tmp_path, dict(cfg, **bad), name="bad.yaml"))
