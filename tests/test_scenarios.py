"""Scenarios, the safety monitor and dynamic mode."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import avnsi_gym
from avnsi_gym.config import ConfigError
from avnsi_gym.safety.monitor import SafetyConfig
from avnsi_gym.scene.scenarios import draw_layout, load_scenario, scenario_names
from tests.helpers import push_joints_2_and_3_after_convergence

SHIPPED = ("empty", "paper_task1_coworker", "paper_task2_toolbox", "clutter", "moving_human")
TASK_ENV = {"setpoint": "avnsi_gym/NullSpaceReach-v0", "circle": "avnsi_gym/NullSpaceTrack-v0"}


def _env_for(make_env, name, **kw):
    spec = load_scenario(name)
    env_id = TASK_ENV[spec.tasks[0]] if spec.tasks else "avnsi_gym/NullSpaceReach-v0"
    return make_env(env_id, scenario=name, **kw)


def test_shipped_scenarios_exist():
    assert set(SHIPPED) <= set(scenario_names())


@pytest.mark.parametrize("name", SHIPPED)
def test_no_shipped_scenario_starts_inside_the_margin(make_env, name):
    env = _env_for(make_env, name)
    margin = env.unwrapped.safety_config.safety_margin_m
    for seed in range(100):
        _, info = env.reset(seed=seed)
        assert info["min_clearance_m"] >= margin, (name, seed, info["min_clearance_m"])
        assert not info["in_collision"] and info["cost"] == 0.0


@pytest.mark.parametrize("split", ["train", "heldout"])
@pytest.mark.parametrize("name", [n for n in scenario_names() if load_scenario(n).randomised])
def test_every_randomised_scenario_draws_a_clear_start_in_both_splits(make_env, name, split):
    """A split whose region cannot keep the start clearance would fail every reset after MAX_LAYOUT_DRAWS draws."""
    env = _env_for(make_env, name, scenario_split=split)
    margin = env.unwrapped.scene.start_margin_m
    for seed in range(10):
        _, info = env.reset(seed=seed)
        assert info["min_clearance_m"] >= margin - 1e-6, (name, split, seed, info["min_clearance_m"])


CLUTTERED = [n for n in scenario_names() if load_scenario(n).clutter is not None]


@pytest.mark.parametrize("name", CLUTTERED)
def test_heldout_layouts_never_come_from_the_train_distribution(name):
    spec = load_scenario(name)
    rng = np.random.default_rng(0)
    for _ in range(200):
        train, _ = draw_layout(spec, rng, "train")
        held, _ = draw_layout(spec, rng, "heldout")
        assert spec.clutter.train.count[0] <= len(train) <= spec.clutter.train.count[1]
        for o in held:
            assert spec.clutter.heldout.contains(np.array(o.position_m))
            assert not spec.clutter.train.contains(np.array(o.position_m))
        for o in train:
            assert not spec.clutter.heldout.contains(np.array(o.position_m))


def test_moving_human_splits_sweep_in_opposite_directions():
    """Every randomised shipped scenario has disjoint splits: the held-out forearm crosses the other way."""
    spec = load_scenario("moving_human")
    rng = np.random.default_rng(0)
    for _ in range(200):
        (train,), _ = draw_layout(spec, rng, "train")
        (held,), _ = draw_layout(spec, rng, "heldout")
        dy_train = train.motion.offsets_m[-1][1]
        dy_held = held.motion.offsets_m[-1][1]
        assert train.position_m[1] >= 0.75 and dy_train < -1.4  # starts left, ends right
        assert held.position_m[1] <= -0.75 and dy_held > 1.4  # starts right, ends left
    # without a held-out path both splits draw the same distribution (same rng -> same layout)
    plain = load_scenario({"name": "plain", "sweep": {}})
    a, _ = draw_layout(plain, np.random.default_rng(1), "train")
    b, _ = draw_layout(plain, np.random.default_rng(1), "heldout")
    assert a == b


@pytest.mark.parametrize(
    "text, match",
    [
        ("name: x\nobstacles:\n  - {shape: box, colour: red}\n", r"unknown key 'obstacles\[0\]\.colour'"),
        ("name: x\nsweep: {window_s: [20.0, 6.0]}\n", "window_s"),
        ("name: x\nsweep: {heldout: {start_low_m: [0, 0, 1], start_high_m: [1, 1, 0]}}\n", "start_low_m"),
        ("name: x\nsweep: {heldout: {speed: 1}}\n", r"unknown key 'sweep\.heldout\.speed'"),
        ("name: x\nobstacles:\n  - {shape: blob}\n", "shape"),
        ("name: x\nobstacles:\n  - {shape: sphere, radius_m: -1}\n", r"radius_m.*out of range"),
        ("name: x\nsplit: test\n", "split"),
        ("name: x\nobstacles: {shape: box}\n", "must be a list"),
        ("name: [x\n", "malformed YAML"),
    ],
)
def test_malformed_scenario_yaml_names_file_and_key(tmp_path, text, match):
    path = tmp_path / "my_scenario.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        gym.make("avnsi_gym/NullSpaceReach-v0", scenario=str(path))
    assert "my_scenario.yaml" in str(exc.value)


def test_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(ValueError, match="paper_task1_coworker"):
        gym.make("avnsi_gym/NullSpaceReach-v0", scenario="no_such_scenario")


def test_fixed_scenario_starting_in_collision_raises(make_env, tmp_path):
    path = tmp_path / "blocked.yaml"
    path.write_text(
        "name: blocked\nobstacles:\n  - {name: wall, shape: box, position_m: [0, 0, 0.3], "
        "half_extents_m: [0.1, 0.1, 0.1]}\n"
    )
    env = make_env(scenario=str(path))
    with pytest.raises(ValueError, match="safety margin.*'wall'"):
        env.reset(seed=0)


@pytest.mark.parametrize("sim_mode", ["kinematic", "dynamic"])
def test_driving_a_link_into_a_box_is_detected_naming_the_link(make_world, sim_mode):
    """Rotate the base toward a box placed beside the forearm: contact is reported on the forearm link."""
    w = make_world()
    q = np.array([0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0])  # forearm horizontal along -x
    w.set_q(q)
    forearm = w.link_ids[2]
    box = w.add_box_obstacle((-0.15, -0.2, 0.514), (0.04, 0.04, 0.1))  # 53 deg round from the forearm
    if sim_mode == "dynamic":
        w.configure_dynamics(1 / 240)
    hit, forces = None, 0.0
    for _ in range(90):
        if sim_mode == "kinematic":
            w.step_kinematic(np.array([1.0, 0, 0, 0, 0, 0]), 1 / 30)
        else:
            w.step_dynamic(np.array([1.0, 0, 0, 0, 0, 0]), 8)
            forces = max(forces, w.contact_normal_forces_n().get(box, 0.0))
        best = min(w.link_clearances(0.3), key=lambda cp: cp.distance_m)
        if best.distance_m < 0:
            hit = best
            break
    assert hit is not None and hit.link == forearm and hit.obstacle == box
    if sim_mode == "dynamic":
        assert forces > 0.0


def test_coworker_reach_makes_cost_fire_with_zero_intent_and_fills_episode_safety(make_env):
    env = make_env(scenario="paper_task1_coworker", sim_mode="dynamic")
    obs, info = env.reset(seed=0)
    costs = []
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(6))
        costs.append(info["cost"])
        if term or trunc:
            break
    costs = np.array(costs)
    t = np.arange(1, len(costs) + 1) / 30.0
    assert costs.sum() > 0 and np.all(costs[t < 6.0] == 0)  # fires only once the co-worker reaches in
    s = info["episode_safety"]
    for key in (
        "collision_count",
        "contact_steps",
        "min_clearance_m",
        "time_below_margin_s",
        "task_error_rms_px",
        "task_error_max_px",
        "task_error_max_after_convergence_px",
        "max_null_space_leak_m_s",
        "effort_rad",
        "joint_travel_rad",
        "marker_left_image",
        "feature_lost_s",
        "ssm_violation_time_s",
        "max_force_ratio",
        "unsafe_contact",
        "max_pfl_speed_ratio",
    ):
        assert key in s, key
    assert s["time_below_margin_s"] == pytest.approx(costs.sum() / 30.0)
    assert s["ssm_violation_time_s"] > 0


def test_protective_separation_formula():
    cfg = SafetyConfig()
    v_r = 0.5
    expected = 1.6 * (0.1 + 0.3) + v_r * 0.1 + 0.5 * v_r * 0.3 + 0.0 + 0.02 + 0.01
    assert cfg.protective_separation_m(v_r) == pytest.approx(expected)
    assert cfg.protective_separation_m(-1.0) == pytest.approx(cfg.protective_separation_m(0.0))


def test_dynamic_mode_keeps_the_task_while_the_operator_pushes_joints_2_and_3(make_env):
    env = make_env(sim_mode="dynamic")
    moved, worst = push_joints_2_and_3_after_convergence(env, push_steps=150)
    assert moved > 0.2
    assert worst < 3.0


@pytest.mark.parametrize("env_id", avnsi_gym.ENV_IDS)
def test_check_env_in_dynamic_mode_with_obstacles(make_env, env_id):
    env = make_env(env_id, sim_mode="dynamic", scenario="clutter")
    gym_check_env(env.unwrapped, skip_render_check=True)


def test_dynamic_mode_is_deterministic():
    def run():
        env = gym.make("avnsi_gym/NullSpaceReach-v0", sim_mode="dynamic", scenario="moving_human")
        obs, info = env.reset(seed=5)
        rng = np.random.default_rng(1)
        xs = []
        for _ in range(60):
            obs, _, _, _, info = env.step(rng.uniform(-1, 1, 6))
            xs.append(info["x_px"])
        env.close()
        return np.array(xs)

    np.testing.assert_allclose(run(), run(), atol=1e-9)
