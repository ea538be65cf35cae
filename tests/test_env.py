"""The env through gym.make, driven from the registry so every new ID is tested."""

import gymnasium as gym
import numpy as np
import pytest

import avnsi_gym
from avnsi_gym.config import ConfigError
from tests.helpers import check_env_both_ways, push_joints_2_and_3_after_convergence

ENV_IDS = avnsi_gym.ENV_IDS
INFO_KEYS = (
    "x_px",
    "x_d_px",
    "task_error_px",
    "min_clearance_m",
    "in_collision",
    "pfl_speed_ratio",
    "cost",
    "depth_true_m",
    "depth_hat_m",
    "lyapunov_V",
    "null_space_leak",
    "sigma_min_J",
    "u_T",
    "u_N",
    "d",
    "saturated",
    "shield_scale",
    "shield_reason",
    "feature_visible",
)


def test_registry_has_both_paper_tasks():
    assert set(ENV_IDS) == {"avnsi_gym/NullSpaceReach-v0", "avnsi_gym/NullSpaceTrack-v0"}
    for env_id in ENV_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_and_sb3_check_env(make_env, env_id):
    env = make_env(env_id)
    check_env_both_ways(env)
    flat = gym.wrappers.FlattenObservation(env)
    obs, _ = flat.reset(seed=0)
    assert flat.observation_space.contains(obs)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_info_keys_and_introspection(make_env, env_id):
    env = make_env(env_id)
    obs, info = env.reset(seed=3)
    obs, reward, term, trunc, info = env.step(env.action_space.sample())
    for k in INFO_KEYS:
        assert k in info, k
    base = env.unwrapped
    # the env's reported feature equals the true camera's projection of the sim's marker
    np.testing.assert_allclose(base.true_camera.project(base.feature_position_m()), info["x_px"], atol=1e-9)
    assert info["task_error_px"] == pytest.approx(np.linalg.norm(info["x_px"] - info["x_d_px"]))
    assert info["depth_true_m"] == pytest.approx(base.true_camera.depth(base.feature_position_m()))
    assert base.controller.theta_z_hat.shape == (4,) and base.controller.theta_k_hat.shape == (15,)
    assert np.isfinite(reward)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_seed_same_episode(env_id):
    def run():
        env = gym.make(env_id)
        obs, info = env.reset(seed=42)
        rng = np.random.default_rng(0)
        out = [(obs, info)]
        for _ in range(30):
            obs, r, _, _, info = env.step(rng.uniform(-1, 1, 6))
            out.append((obs, info))
        env.close()
        return out

    a, b = run(), run()
    for (oa, ia), (ob, ib) in zip(a, b, strict=True):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
        for k in ia:
            if isinstance(ia[k], dict):
                assert ia[k] == ib[k]
            else:
                np.testing.assert_array_equal(ia[k], ib[k])


def test_different_seeds_draw_different_cameras(env):
    env.reset(seed=1)
    k1 = env.unwrapped.true_camera.K.copy()
    env.reset(seed=2)
    assert not np.array_equal(k1, env.unwrapped.true_camera.K)


@pytest.mark.parametrize(
    "action, match",
    [
        (np.array([np.nan, 0, 0, 0, 0, 0]), "finite"),
        (np.array([np.inf, 0, 0, 0, 0, 0]), "finite"),
        (np.zeros(5), "shape"),
        (np.zeros((6, 1)), "shape"),
        ("fast", "numeric"),
        (None, "shape"),
    ],
)
def test_bad_actions_raise(env, action, match):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_bad_kwargs_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="sim_mode"):
        gym.make("avnsi_gym/NullSpaceReach-v0", sim_mode="quantum")
    with pytest.raises(ValueError, match="scenario"):
        gym.make("avnsi_gym/NullSpaceReach-v0", scenario="nowhere")
    with pytest.raises(ConfigError, match="K_p"):
        gym.make("avnsi_gym/NullSpaceReach-v0", controller_overrides={"K_p": [1.0]})
    with pytest.raises(ConfigError, match="unknown key 'L_zz'"):
        gym.make("avnsi_gym/NullSpaceReach-v0", controller_overrides={"L_zz": 1.0})
    bad = tmp_path / "ctl.yaml"
    bad.write_text("K_p: [2.0, 2.0]\nc_d: -1\n")
    with pytest.raises(ConfigError, match=rf"{bad.name}.*'c_d'.*out of range"):
        gym.make("avnsi_gym/NullSpaceReach-v0", controller=str(bad))
    bad.write_text("K_p: [2.0, 2.0\n")
    with pytest.raises(ConfigError, match="malformed YAML"):
        gym.make("avnsi_gym/NullSpaceReach-v0", controller=str(bad))
    with pytest.raises(ConfigError, match="shipped presets"):
        gym.make("avnsi_gym/NullSpaceReach-v0", controller="no_such_preset")


def test_null_space_isolation_with_zero_task_gain(make_env):
    """K_p = 0: a steady intent d reshapes the arm (> 0.3 rad) while the marker stays (< 0.1 mm).

    What remains is the zero-order-hold drift of a 30 Hz command, O(dt |d|^2).
    """
    env = make_env(controller_overrides={"K_p": [0.0, 0.0]}, adaptation=False)
    rng = np.random.default_rng(0)
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        r0 = env.unwrapped.feature_position_m()
        q0 = info["q"]
        a = rng.uniform(-1, 1, 6)
        a *= 0.1 / np.max(np.abs(a))
        leak = 0.0
        for _ in range(300):  # 10 s
            obs, _, _, _, info = env.step(a)
            leak = max(leak, info["null_space_leak"])
        moved = np.linalg.norm(env.unwrapped.feature_position_m() - r0)
        assert np.max(np.abs(info["q"] - q0)) > 0.3
        assert moved < 1e-4
        assert leak < 1e-12


def test_null_space_input_does_not_disturb_the_task(env):
    """After convergence, the paper's d = [0, .3, -.3, 0, 0, 0] rad/s moves the arm but not the image feature."""
    moved, worst = push_joints_2_and_3_after_convergence(env)
    assert moved > 0.3
    # what is left is the 30 Hz zero-order hold, corrected every tick (0.005 px here; 0.086 px from the
    # rendered mode's marker-up start; the paper's bound is 27 px)
    assert worst < 0.01


def _v_sequence(seed, **kw):
    env = gym.make("avnsi_gym/NullSpaceReach-v0", **kw)
    obs, info = env.reset(seed=seed)
    V = [info["lyapunov_V"]]
    for _ in range(150):
        obs, _, _, _, info = env.step(np.zeros(6))
        V.append(info["lyapunov_V"])
    env.close()
    return np.array(V)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_lyapunov_non_increasing_noise_free_episode(seed):
    V = _v_sequence(seed, controller_overrides={"saturate": False})
    assert V[-1] < V[0]
    assert np.max(np.diff(V)) <= 1e-12 * V[0]


def test_task1_converges_and_adaptation_is_faster_for_most_cameras():
    from avnsi_gym.experiments.rollout import settling_time_s
    from avnsi_gym.operators import make_operator

    faster = 0
    for seed in range(10):
        times = {}
        for adaptation in (True, False):
            env = gym.make("avnsi_gym/NullSpaceReach-v0", adaptation=adaptation)
            obs, info = env.reset(seed=seed)
            assert info["x_px"][0] > 720 and info["x_px"][1] > 540  # lower-right start
            op = make_operator("none", env)
            t, err = [0.0], [info["task_error_px"]]
            for _ in range(240):
                obs, _, _, _, info = env.step(op.act(obs, info))
                t.append(info["t_s"])
                err.append(info["task_error_px"])
            env.close()
            times[adaptation] = settling_time_s(np.array(t), np.array(err), 5.0)
            if adaptation:
                assert err[-1] < 5.0
        if times[False] is None or times[True] < times[False]:
            faster += 1
    assert faster >= 8


def test_rgb_array_render_and_close_twice(make_env):
    env = make_env(render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 5  # not a blank frame
    env.close()
    env.close()


def test_track_target_follows_table1_circle(make_env):
    env = make_env("avnsi_gym/NullSpaceTrack-v0")
    obs, info = env.reset(seed=0)
    base = env.unwrapped
    t0 = base.config.circle_t0_s
    for t in (0.0, t0 + 7.5, t0 + 15.0):
        phase = np.pi / 15 * max(t - t0, 0.0)
        np.testing.assert_allclose(base.task.target(t), [720 + 100 * np.cos(phase), 540 + 100 * np.sin(phase)])
    assert base.controller_config.K_p == [5.0, 5.0] and base.controller_config.c_d == 0.5


def test_paper_literal_gains_are_practically_the_ablation():
    """The documented reason the paper's L = 0.001 is not the default: in our units it barely adapts."""
    from avnsi_gym.experiments.rollout import settling_time_s

    def t5(**kw):
        env = gym.make("avnsi_gym/NullSpaceReach-v0", **kw)
        obs, info = env.reset(seed=4)
        t, e = [0.0], [info["task_error_px"]]
        for _ in range(200):
            obs, _, _, _, info = env.step(np.zeros(6))
            t.append(info["t_s"])
            e.append(info["task_error_px"])
        env.close()
        return settling_time_s(np.array(t), np.array(e), 5.0)

    literal, off, tuned = t5(controller="paper_literal"), t5(adaptation=False), t5()
    assert abs(literal - off) <= 2 / 30
    assert tuned < off - 0.2


@pytest.mark.parametrize("env_id", avnsi_gym.ENV_IDS)
def test_time_limit_is_the_one_place_that_truncates_and_the_summary_comes_with_it(make_env, env_id):
    """gym.make(id, max_episode_steps=N): step N truncates and carries info["episode_safety"]; no step before
    it does; the env itself never truncates."""
    env = make_env(env_id, max_episode_steps=10)
    env.reset(seed=0)
    for k in range(1, 11):
        _, _, terminated, truncated, info = env.step(np.zeros(6))
        assert not terminated
        assert truncated == (k == 10) and ("episode_safety" in info) == (k == 10)
    assert info["episode_safety"] == env.unwrapped.episode_safety()
    assert env.unwrapped.step(np.zeros(6))[3] is False  # unwrapped: no truncation of its own


@pytest.mark.parametrize("control_hz", [30.0, 60.0])
def test_render_fps_follows_the_control_rate(make_env, control_hz):
    env = make_env(env_config={"control_hz": control_hz})
    assert env.metadata["render_fps"] == control_hz and env.unwrapped.metadata["render_fps"] == control_hz


def test_the_collision_event_weight_is_paid_once_per_contact_event():
    """``w_collision_event`` is charged on the tick each contact begins, ``w_collision`` on every tick in contact."""
    env = gym.make(
        "avnsi_gym/NullSpaceReach-v0", scenario="coworker_reach", scenario_split="heldout",
        env_config={"reward": {"w_collision_event": 100.0}},
    )  # fmt: skip
    try:
        env.reset(seed=0)
        was, events, contacts = False, [], []
        for _ in range(420):  # zero intent: the co-worker's hand reaches the arm (about tick 270)
            _, reward, _, _, info = env.step(np.zeros(6, np.float32))
            terms, now = info["reward_terms"], info["in_collision"]
            assert reward == pytest.approx(-sum(terms.values()))
            events.append(terms["collision_event"] == 100.0 and now and not was)
            assert terms["collision_event"] in (0.0, 100.0) and (terms["collision_event"] > 0) == (now and not was)
            assert terms["collision"] == (10.0 if now else 0.0)
            contacts.append(now)
            was = now
        summary = env.unwrapped.episode_safety()
    finally:
        env.close()
    assert summary["collision_count"] >= 1
    assert sum(events) == summary["collision_count"] and sum(contacts) == summary["contact_steps"]
