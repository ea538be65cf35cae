"""The potential-field baseline, and every operator that needs no terminal, GUI or model on every scenario."""

import gymnasium as gym
import numpy as np
import pytest

from avnsi_gym.operators import make_operator
from avnsi_gym.operators.repulsive import push_speed
from avnsi_gym.scene.scenarios import load_scenario, scenario_names

TASK_ENV = {"setpoint": "avnsi_gym/NullSpaceReach-v0", "circle": "avnsi_gym/NullSpaceTrack-v0"}


def _env_id(scenario):
    spec = load_scenario(scenario)
    return TASK_ENV[spec.tasks[0]] if spec.tasks else "avnsi_gym/NullSpaceReach-v0"


def _episode(env_id, scenario, operator, seed, steps=None):
    env = gym.make(env_id, scenario=scenario)
    op = make_operator(operator, env)
    obs, info = env.reset(seed=seed)
    op.reset(seed)
    n = 0
    while True:
        obs, _, _, trunc, info = env.step(op.act(obs, info))
        n += 1
        if trunc or (steps is not None and n >= steps):
            break
    summary = env.unwrapped.episode_safety()
    env.close()
    return summary


def test_push_speed_profile():
    assert push_speed(0.3, 0.25, 0.4) == 0.0
    assert push_speed(0.25, 0.25, 0.4) == 0.0
    assert push_speed(0.0, 0.25, 0.4) == pytest.approx(0.4)
    assert push_speed(-0.01, 0.25, 0.4) == pytest.approx(0.4)
    assert 0 < push_speed(0.2, 0.25, 0.4) < push_speed(0.1, 0.25, 0.4) < 0.4


def test_influence_beyond_the_query_radius_is_refused(env):
    with pytest.raises(ValueError, match="query radius"):
        make_operator("repulsive", env, overrides={"influence_m": 1.0})


@pytest.mark.parametrize("scenario", scenario_names())
@pytest.mark.parametrize("operator", ["none", "paper", "repulsive", "grab_link", "human_paper"])
def test_operators_give_finite_bounded_actions_on_every_scenario(make_env, scenario, operator):
    env = make_env(_env_id(scenario), scenario=scenario)
    op = make_operator(operator, env)
    obs, info = env.reset(seed=1)
    op.reset(1)
    for _ in range(300):  # 10 s: past the paper's input start and the scenarios' first motions
        a = op.act(obs, info)
        assert a.shape == (6,) and a.dtype == np.float32
        assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0)
        obs, _, _, _, info = env.step(a)


@pytest.mark.parametrize(
    "scenario, seed",
    # seeds where `none` comes within the margin (toolbox seed 1: `none` collides)
    [("paper_task1_coworker", 0), ("paper_task1_coworker", 1), ("paper_task2_toolbox", 0), ("paper_task2_toolbox", 1)],
)
def test_repulsive_keeps_more_clearance_than_none_with_the_task_unchanged(scenario, seed):
    env_id = _env_id(scenario)
    none = _episode(env_id, scenario, "none", seed)
    rep = _episode(env_id, scenario, "repulsive", seed)
    assert rep["min_clearance_m"] > none["min_clearance_m"]
    assert rep["time_below_margin_s"] <= none["time_below_margin_s"]
    assert rep["effort_rad"] > 0
    assert abs(rep["task_error_rms_px"] - none["task_error_rms_px"]) < 0.1  # the null space does not leak


def test_self_repulsion_pushes_close_links_apart(env):
    """Along the pair's relative Jacobian (both links share the proximal joints), through the null space."""
    from avnsi_gym.control.linalg import jacobian_terms

    env.reset(seed=0)
    world = env.unwrapped.world
    q = np.array([-0.67, -1.13, 0.68, 0.02, -2.27, 0.0])  # the wrist folded back next to the forearm
    world.set_q(q)
    before = world.self_collision_distance_m(0.1)
    assert before < 0.05
    op = make_operator("repulsive", env, overrides={"influence_m": 0.01, "nominal_gain_1_s": 0.0})
    info = {"q": q, "task_error_px": 100.0}
    d = op.intent_rad_s(info)
    N = jacobian_terms(world.marker_jacobian(), 0.0, 0.0).N
    world.set_q(q + 0.05 * N @ d)
    assert world.self_collision_distance_m(0.1) > before


def _probe_env(make_env, velocity_m_s):
    """No task motion yet (t = 0), a small ball 0.17 m beside the forearm of the start pose, moving at velocity_m_s."""
    v = np.asarray(velocity_m_s, dtype=float)
    scenario = {
        "name": "probe",
        "obstacles": [
            {
                "name": "ball",
                "shape": "sphere",
                "radius_m": 0.03,
                "position_m": [-0.34, 0.25, 0.43],
                "body_region": "hand",
                "motion": {"times_s": [0.0, 10.0], "offsets_m": [[0.0, 0.0, 0.0], (10.0 * v).tolist()]},
            }
        ],
    }
    env = make_env(scenario=scenario)
    obs, info = env.reset(seed=0)
    return env, info


def _intent(env, info, **overrides):
    op = make_operator("repulsive", env, overrides={"filter_tau_s": 0.0, "nominal_gain_1_s": 0.0, **overrides})
    op.reset(0)
    return op.intent_rad_s(info)


def test_approach_pushes_keeps_only_links_the_obstacle_approaches():
    from types import SimpleNamespace as P

    from avnsi_gym.operators.repulsive import approach_pushes

    now = {0: P(link=0, distance_m=0.20), 1: P(link=1, distance_m=0.10)}
    predicted = [
        {0: P(link=0, distance_m=0.15), 1: P(link=1, distance_m=0.12)},
        {0: P(link=0, distance_m=0.05), 1: P(link=1, distance_m=0.18), 2: P(link=2, distance_m=0.25)},
    ]
    out = approach_pushes(now, predicted)
    assert set(out) == {0, 2}  # link 1: the obstacle recedes from it
    assert out[0].distance_m == 0.05  # the nearest predicted position
    assert out[2].distance_m == 0.25  # out of range now, in range later


def test_an_approaching_obstacle_gets_a_stronger_push_than_a_receding_one_at_equal_distance(make_env):
    approach, info_a = _probe_env(make_env, [0.0, -0.1, 0.0])  # toward the forearm
    recede, info_r = _probe_env(make_env, [0.0, 0.1, 0.0])  # away from it, same place
    ca = min(approach.unwrapped.clearances, key=lambda cp: cp.distance_m)
    cr = min(recede.unwrapped.clearances, key=lambda cp: cp.distance_m)
    assert ca.distance_m == pytest.approx(cr.distance_m) and 0.05 < ca.distance_m < 0.25
    d_approach = _intent(approach, info_a)
    d_recede = _intent(recede, info_r)
    # without anticipation both get the same static push; a receding obstacle adds nothing to it
    d_static = _intent(approach, info_a, anticipation_s=0.0)
    np.testing.assert_allclose(_intent(recede, info_r, anticipation_s=0.0), d_static, atol=1e-12)
    np.testing.assert_allclose(d_recede, d_static, atol=1e-12)
    assert np.linalg.norm(d_approach) > 2.0 * np.linalg.norm(d_recede) > 0.0
    # the push keeps the task: it lies in the null space of the flange point's Jacobian
    J = approach.unwrapped.world.marker_jacobian()
    assert np.linalg.norm(J @ d_approach) < 1e-9 * max(1.0, np.linalg.norm(d_approach))
    # the predicted-position queries put the ball back where the env had it, at the same velocity
    o = approach.unwrapped.obstacles[0]
    c = approach.unwrapped.world.client
    np.testing.assert_allclose(c.getBasePositionAndOrientation(o.body_id)[0], o.position(0.0), atol=1e-12)
    np.testing.assert_allclose(c.getBaseVelocity(o.body_id)[0], o.velocity(0.0), atol=1e-12)


def test_anticipation_changes_nothing_without_moving_obstacles(make_env):
    env = make_env(scenario="clutter", scenario_split="heldout")
    obs, info = env.reset(seed=3)
    assert env.unwrapped.obstacles and not any(o.moving for o in env.unwrapped.obstacles)
    on = make_operator("repulsive", env)
    off = make_operator("repulsive", env, overrides={"anticipation_s": 0.0})
    for _ in range(150):
        a_on, a_off = on.act(obs, info), off.act(obs, info)
        np.testing.assert_array_equal(a_on, a_off)
        obs, _, _, _, info = env.step(a_on)
