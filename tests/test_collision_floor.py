"""tools/collision_floor.py: its IK, Newton projection, replayed poses and per-tick posture search."""

from __future__ import annotations

import numpy as np
import pytest

from avnsi_gym.robot import ur5
from avnsi_gym.scene.scenarios import ObstacleSpec
from tests.helpers import load_tool


@pytest.fixture(scope="module")
def floor():
    return load_tool("collision_floor")


@pytest.fixture(scope="module")
def checker(floor):
    c = floor.PostureChecker()
    yield c
    c.close()


#: flange points well inside the workspace (the moving_human sweep region and a point in front of the base)
REACHABLE_R = [np.array([-0.45, 0.35, 0.45]), np.array([-0.3, -0.2, 0.6]), np.array([0.4, 0.1, 0.3])]


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("r", REACHABLE_R, ids=lambda r: str(r.tolist()))
def test_ik_axis_solutions_hit_r_and_axis(floor, r, rng):
    """Every branch returned lands on r with flange z-axis n, by avnsi_gym.robot.ur5's own DH model."""
    n = _unit(rng.normal(size=(40, 3)))
    total = 0
    for ni in n:
        Q = floor.ik_axis(r, ni[None])
        assert Q.ndim == 2 and Q.shape[1] == 6 and len(Q) <= 8
        assert np.all((Q >= -np.pi) & (Q < np.pi))
        for q in Q:
            T = ur5.fk_dh_frames(q)[-1]
            np.testing.assert_allclose(T[:3, 3], r, atol=1e-9)
            np.testing.assert_allclose(T[:3, 2], ni, atol=1e-9)
        total += len(Q)
    assert total >= 4 * len(n)  # reachable points: most directions have several branches


def test_ik_axis_finds_a_known_posture(floor, rng):
    """Completeness: the axis and flange point of a random posture give back that posture (up to wrist 3)."""
    for _ in range(20):
        q0 = rng.uniform(-np.pi, np.pi, 6)
        T = ur5.fk_dh_frames(q0)[-1]
        Q = floor.ik_axis(T[:3, 3], T[:3, 2][None])
        diff = np.abs((Q[:, :5] - q0[:5] + np.pi) % (2 * np.pi) - np.pi).max(1)
        assert diff.min() < 1e-6


def test_ik_axis_unreachable_point_has_no_solution(floor, rng):
    assert floor.ik_axis(np.array([2.0, 0.0, 0.5]), _unit(rng.normal(size=(50, 3)))).shape == (0, 6)


def test_newton_project_converges_onto_r(floor, rng):
    r = REACHABLE_R[0]
    q, err = floor.newton_project(rng.uniform(-np.pi, np.pi, (200, 6)), r)
    ok = err < 1e-6
    assert ok.mean() > 0.9
    for qi in q[ok][:50]:
        np.testing.assert_allclose(ur5.fk_dh(qi), r, atol=1e-6)
    # its error is the true one
    np.testing.assert_allclose(err, [np.linalg.norm(ur5.fk_dh(qi) - r) for qi in q], atol=1e-12)


def test_fk_batch_matches_ur5(rng):
    """The batched FK the search uses (avnsi_gym.robot.ur5 on a (N, 6) batch) equals the per-posture FK."""
    Q = rng.uniform(-np.pi, np.pi, (10, 6))
    frames = ur5.fk_dh_frames(Q)
    for k, q in enumerate(Q):
        for F, ref in zip(frames, ur5.fk_dh_frames(q), strict=True):
            np.testing.assert_allclose(F[k], ref, atol=1e-12)


def test_checker_matches_world_clearance(floor, checker, rng):
    """The checker's clearance is the BulletWorld's own link clearance (the env's collision rule)."""
    checker.set_obstacles([ObstacleSpec(name="arm", shape="capsule", radius_m=0.045, length_m=0.25)])
    checker.place([[-0.45, 0.1, 0.45]])
    w = checker.world
    for q in rng.uniform(-np.pi, np.pi, (20, 6)):
        d, per = checker.clearance(q)
        ref = [cp.distance_m for cp in w.link_clearances(floor.QUERY_RADIUS_M)]
        np.testing.assert_allclose(per, ref, atol=1e-12)
        assert d == min(ref)


SMALL = {"grid": 200, "dense_grid": 0, "n_random": 50, "n_refine": 2}


def test_replayed_ticks_rebuild_the_envs_clearance_of_a_turning_coworker(floor, checker, make_env):
    """The checker, given a replayed tick's obstacle poses, measures the env's own clearance at that tick: also for
    a co-worker whose segments turn as they move (their orientations are replayed, not only their positions)."""
    env = make_env(scenario="coworker_reach", scenario_split="heldout", sim_mode="kinematic")
    rec = floor.replay_none(env, 12)
    checker.set_obstacles(rec["specs"])
    near = np.flatnonzero(rec["clr"] < floor.QUERY_RADIUS_M)
    assert near.size and np.ptp(rec["obs_orn"][near], axis=0).max() > 0.05  # some segment turns over these ticks
    for k in near[:: max(1, near.size // 15)]:
        checker.place(rec["obs_pos"][k], rec["obs_orn"][k])
        assert checker.clearance(rec["q"][k])[0] == pytest.approx(rec["clr"][k], abs=1e-9)


def test_search_tick_capsule_on_r_is_blocked(floor, checker, rng):
    """A forearm centred on r: r is on wrist 3's flange face, so no posture keeping r is free."""
    r = REACHABLE_R[0]
    checker.set_obstacles([ObstacleSpec(name="arm", shape="capsule", radius_m=0.045, length_m=0.25)])
    checker.place([r])
    s = floor.search_tick(checker, r, rng, **SMALL)
    assert not s["free"] and s["stage"] == "exhausted"
    assert s["best_d"] < 0 and "wrist3" in s["blocked"]
    assert s["r_err"] < 1e-6
    assert floor.r_to_obstacles_m(r, checker) == pytest.approx(-0.045, abs=1e-9)


def test_search_tick_far_capsule_first_posture_is_free(floor, checker, rng):
    r = REACHABLE_R[0]
    checker.set_obstacles([ObstacleSpec(name="arm", shape="capsule", radius_m=0.045, length_m=0.25)])
    checker.place([r + np.array([0.0, 0.0, 1.0])])
    s = floor.search_tick(checker, r, rng, **SMALL)
    assert s["free"] and s["n"] == 1 and s["stage"] == "grid" and s["best_d"] >= 0
    np.testing.assert_allclose(ur5.fk_dh(np.array(s["q"])), r, atol=1e-9)


def test_search_tick_near_capsule_needs_a_search(floor, checker, rng):
    """A vertical forearm 7 cm beside r (2.5 cm from its surface): most postures collide, the search finds a free
    one, checked by the world's own clearance and marker position."""
    r = REACHABLE_R[0]
    checker.set_obstacles([ObstacleSpec(name="arm", shape="capsule", radius_m=0.045, length_m=0.25)])
    checker.place([r + np.array([0.07, 0.0, 0.0])])
    assert floor.r_to_obstacles_m(r, checker) == pytest.approx(0.025, abs=1e-9)
    Q = floor.ik_axis(r, floor.fibonacci_sphere(200))
    assert np.mean([checker.clearance(q)[0] >= 0 for q in Q]) < 0.2  # not trivially free
    s = floor.search_tick(checker, r, rng, **SMALL)
    assert s["free"]
    checker.world.set_q(np.array(s["q"]))
    assert min(cp.distance_m for cp in checker.world.link_clearances(floor.QUERY_RADIUS_M)) >= 0
    np.testing.assert_allclose(checker.world.marker_position_m(), r, atol=1e-6)
