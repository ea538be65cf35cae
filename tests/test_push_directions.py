"""avnsi_gym.envs.push_directions: the null-space push directions a PushWeightPolicy weighs."""

from __future__ import annotations

import numpy as np
import pytest

from avnsi_gym.control.linalg import damped_pinv, jacobian_terms
from avnsi_gym.envs.parts import NearestParts
from avnsi_gym.envs.push_directions import (
    PUSH_DAMPING_M,
    PushDirectionObservation,
    direction_slices,
    link_point_jacobians,
    profile_index,
)

SCALE = 2.0 * PUSH_DAMPING_M


def _until(env, predicate, steps=600):
    """Step with no intent until ``predicate(obs)``; the observation then (fails after ``steps``)."""
    obs, _ = env.reset(seed=5)
    for _ in range(steps):
        if predicate(obs):
            return obs
        obs = env.step(np.zeros(6, np.float32))[0]
    pytest.fail("the predicate never held")


def test_point_jacobians_are_the_sims(make_env, rng):
    env = make_env(scenario="coworker_reach", scenario_split="heldout")
    env.reset(seed=1)
    world = env.unwrapped.world
    world.set_q(rng.uniform(-2.0, 2.0, 6))
    links = np.arange(6)
    points = rng.normal(scale=0.3, size=(6, 3))
    J = link_point_jacobians(world.q, links, points)
    for li, p, Ja in zip(links, points, J, strict=True):
        np.testing.assert_allclose(Ja, world.link_point_jacobian(world.link_ids[li], p), atol=1e-6)


def test_a_links_direction_is_the_repulsive_fields_and_leaves_the_feature_alone(make_env):
    env = PushDirectionObservation(make_env(scenario="paper_task2_toolbox", observe_parts=2))
    obs = _until(env, lambda o: np.abs(o["link_push_direction"]).max() > 0)
    base = env.unwrapped
    world = base.world
    J_marker = world.marker_jacobian()
    N = jacobian_terms(J_marker, 0.0, 0.0).N
    rows = obs["link_push_direction"].reshape(6, 6)
    seen = set()
    for cp in base.clearances:
        li = world.link_ids.index(cp.link)
        if cp.obstacle < 0:
            np.testing.assert_array_equal(rows[li], 0.0)
            continue
        seen.add(li)
        J = world.link_point_jacobian(cp.link, cp.point_on_link_m)
        expected = damped_pinv(J @ N, PUSH_DAMPING_M) @ cp.normal  # what the repulsive field pushes along
        np.testing.assert_allclose(rows[li], SCALE * expected, atol=1e-5)
        dq = N @ rows[li].astype(float)  # the intent's joint motion through the null space
        assert np.abs(J_marker @ dq).max() < 1e-6  # the feature point does not move
        assert (J @ dq) @ cp.normal > 0  # the link point moves away from the obstacle
    assert seen
    assert np.linalg.norm(rows, axis=1).max() <= 1.0 + 1e-6


def test_part_rows_follow_the_observed_parts_and_their_approach_speed(make_env):
    env = PushDirectionObservation(make_env(scenario="moving_human", scenario_split="heldout", observe_parts=4))
    obs = _until(env, lambda o: np.abs(o["part_approach_speed_m_s"]).max() > 0.05)
    rows = obs["part_push_direction"].reshape(4, 6)
    mask = obs["part_mask"].astype(bool)
    np.testing.assert_array_equal(rows[~mask], 0.0)
    assert np.abs(rows[mask]).max() > 0
    # the approach speed is the rate at which a part's distance to the (here still) arm shrinks
    base = env.unwrapped
    parts, t, q, h = base.scene.watched, base.t_s, base.world.q, 1e-4
    finder = NearestParts(4, base.observe_parts_radius_m)
    order, d0, _, _ = finder.nearest(parts, t, q)
    for j, i in enumerate(order.tolist()):
        d1 = finder.nearest([parts[i]], t + h, q)[1]
        if len(d1):
            assert (d1[0] - d0[j]) / h == pytest.approx(-obs["part_approach_speed_m_s"][j], abs=2e-3)
    assert env.observation_space.contains(obs)


def test_direction_slices_locate_the_keys_in_the_flat_observation(make_env):
    from gymnasium import spaces

    env = PushDirectionObservation(make_env(scenario="coworker_reach", observe_parts=3))
    obs = _until(env, lambda o: o["part_mask"].sum() > 0)
    flat = spaces.flatten(env.observation_space, obs)
    (o1, c1), (o2, c2) = direction_slices(env.observation_space)
    assert (c1, c2) == (6, 3)
    np.testing.assert_array_equal(flat[o1 : o1 + 36], obs["link_push_direction"])
    np.testing.assert_array_equal(flat[o2 : o2 + 18], obs["part_push_direction"])
    with pytest.raises(ValueError, match="no push directions"):
        direction_slices(env.unwrapped.observation_space)


def test_profile_index_reads_each_pushs_distance_and_approach_speed(make_env):
    from gymnasium import spaces

    env = PushDirectionObservation(make_env(scenario="coworker_reach", observe_parts=3))
    obs = _until(env, lambda o: o["part_mask"].sum() > 0)
    flat = spaces.flatten(env.observation_space, obs)
    rows = np.array(profile_index(env.observation_space))
    phi = np.where(rows == -1, 0.0, np.where(rows == -2, 1.0, flat[np.maximum(rows, 0)]))  # -1: 0, -2: 1
    assert phi.shape == (6 + 3, 3)
    np.testing.assert_array_equal(phi[:6, 0], obs["link_obstacle_distance_m"])
    np.testing.assert_array_equal(phi[:6, 1:], 0.0)  # a link's nearest point: no approach speed, not a part
    np.testing.assert_array_equal(phi[6:, 0], obs["part_distance_m"])
    np.testing.assert_array_equal(phi[6:, 1], obs["part_approach_speed_m_s"])
    np.testing.assert_array_equal(phi[6:, 2], 1.0)
    with pytest.raises(ValueError, match="no push directions"):
        profile_index(env.unwrapped.observation_space)


def test_look_ahead_rows_are_the_parts_own_when_nothing_moves_and_shift_with_the_velocity(make_env, monkeypatch):
    """With every part's velocity zero the look-ahead rows repeat the present ones (direction and distance); with the
    true velocities, a part's distance a time tau ahead is that of its capsule moved by v tau."""
    ahead = (1.0, 2.5)
    env = PushDirectionObservation(
        make_env(scenario="moving_human", scenario_split="heldout", observe_parts=3), ahead_s=ahead
    )
    obs = _until(env, lambda o: np.abs(o["part_approach_speed_m_s"]).max() > 0.05)
    assert env.observation_space.contains(obs)
    assert obs["part_ahead_push_direction"].shape == (3 * 2 * 6,) and obs["part_ahead_distance_m"].shape == (6,)
    base, push = env.unwrapped, env.push
    # moved by v tau: the distance the parts' own search gives for a capsule there
    parts, t, q = base.scene.watched, base.t_s, np.asarray(base.world.q, dtype=float)
    order = push.parts.nearest(parts, t, q)[0]
    for j, i in enumerate(order.tolist()):
        centre, half, radius = parts[i].capsule_m(t)
        v = parts[i].point_velocity_m_s(t, centre)
        for a, tau in enumerate(ahead):
            cap = (centre + v * tau, half, radius)
            moved = type("Moved", (), {"capsule_m": lambda self, _t, cap=cap: cap,
                                       "point_velocity_m_s": lambda self, _t, _p, v=v: v})()  # fmt: skip
            d = NearestParts(1, base.observe_parts_radius_m).nearest([moved], t, q)[1]
            expected = d[0] if len(d) else base.observe_parts_radius_m
            assert obs["part_ahead_distance_m"][j * 2 + a] == pytest.approx(expected, abs=1e-5)
    for part in parts:  # nothing moves: tau changes nothing
        monkeypatch.setattr(part, "point_velocity_m_s", lambda _t, _p: np.zeros(3))
        monkeypatch.setattr(part, "velocity", lambda _t: np.zeros(3))
    push.parts.forget()
    still = push(env)
    rows = still["part_ahead_push_direction"].reshape(3, 2, 6)
    for a in range(2):
        np.testing.assert_allclose(rows[:, a], still["part_push_direction"].reshape(3, 6), atol=1e-6)
    mask = obs["part_mask"].astype(bool)
    np.testing.assert_allclose(still["part_ahead_distance_m"].reshape(3, 2)[mask, 0], obs["part_distance_m"][mask],
                               atol=1e-5)  # fmt: skip


@pytest.mark.parametrize(("ahead", "count", "match"), [((0.0,), 3, r"\(0, 10\]"), ((11.0,), 3, r"\(0, 10\]"),
                                                       ("x", 3, "ahead_s"), ((1.0,), 0, "observed parts")])  # fmt: skip
def test_bad_look_ahead_times_are_refused(ahead, count, match):
    from avnsi_gym.envs.push_directions import PushDirections

    with pytest.raises(ValueError, match=match):
        PushDirections(count, 1.5, ahead)


def test_the_wrapper_needs_the_state_observation(make_env):
    with pytest.raises(ValueError, match="state observation"):
        PushDirectionObservation(make_env(observation_mode="pixels"))


def test_the_wrapper_and_the_env_search_the_parts_once_per_tick(make_env, monkeypatch):
    """On an env that observes parts itself, the push directions reuse its search (one per tick, not two), and a
    search of another size is refused."""
    from avnsi_gym.envs.push_directions import PushDirections

    calls = []
    search = NearestParts._search
    monkeypatch.setattr(NearestParts, "_search", lambda self, *a: calls.append(1) or search(self, *a))
    env = PushDirectionObservation(make_env(scenario="coworker_reach", scenario_split="heldout", observe_parts=4))
    assert env.push.parts is env.unwrapped.nearest_parts
    env.reset(seed=0)
    calls.clear()
    for _ in range(20):
        env.step(np.zeros(6, np.float32))
    assert len(calls) == 20
    with pytest.raises(ValueError, match="parts"):
        PushDirections(3, 1.5, parts=NearestParts(4, 1.5))
