"""The null-space planner (avnsi_gym/operators/planning.py), the arm's capsule model and the ``planner`` operator."""

import numpy as np
import pybullet
import pytest

from avnsi_gym.config import ConfigError
from avnsi_gym.experiments.evaluate import DEFAULT_ENV_ID, episode_seed, resolve_scenarios
from avnsi_gym.operators import make_operator
from avnsi_gym.operators.planning import (
    CAPSULE_EXCESS_M,
    CapsuleTrack,
    MovingRGraph,
    capsule_clearance_m,
    plan_null_space_path,
    segment_distance,
    self_motion_samples,
    wrap_rad,
)
from avnsi_gym.robot import ur5
from avnsi_gym.robot.capsules import CAPSULE_RADIUS_M, arm_capsules
from avnsi_gym.scene.scenarios import rotation_rpy

Q_START = np.array([0.0, -1.2, 1.5, -1.9, -np.pi / 2, 0.0])


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_rotation_rpy_matches_pybullet(rng):
    for _ in range(20):
        rpy = rng.uniform(-np.pi, np.pi, 3)
        want = np.array(pybullet.getMatrixFromQuaternion(pybullet.getQuaternionFromEuler(rpy))).reshape(3, 3)
        np.testing.assert_allclose(rotation_rpy(rpy.tolist()), want, atol=1e-12)


def _brute_segment_distance(p1, q1, p2, q2, n=401):
    s = np.linspace(0.0, 1.0, n)
    a = p1 + s[:, None] * (q1 - p1)
    b = p2 + s[:, None] * (q2 - p2)
    return np.linalg.norm(a[:, None] - b[None], axis=2).min()


def test_segment_distance_matches_dense_sampling(rng):
    for _ in range(60):
        p1, q1, p2, q2 = rng.normal(size=(4, 3))
        assert segment_distance(p1, q1, p2, q2) == pytest.approx(_brute_segment_distance(p1, q1, p2, q2), abs=5e-3)


def test_segment_distance_parallel_and_degenerate():
    a, b = np.array([0.0, 0, 0]), np.array([1.0, 0, 0])
    assert segment_distance(a, b, a + [0.5, 2, 0], b + [0.5, 2, 0]) == pytest.approx(2.0)  # parallel, overlapping
    assert segment_distance(a, b, a + [3, 0, 0], b + [3, 0, 0]) == pytest.approx(2.0)  # collinear, apart
    p = np.array([0.5, 0.0, 1.0])
    assert segment_distance(a, b, p, p) == pytest.approx(1.0)  # a point
    assert segment_distance(p, p, p + [0, 3, 0], p + [0, 3, 0]) == pytest.approx(3.0)  # two points


def test_arm_capsules_bound_the_pybullet_geometry(make_world, rng):
    """The capsule model's clearance to a sphere is never above PyBullet's, and below it by < a housing radius."""
    world = make_world()
    radius = 0.05
    body = world.add_obstacle("sphere", [1.0, 1.0, 1.0], radius_m=radius)
    gaps = []
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 6)
        world.set_q(q)
        segs = arm_capsules(q)
        # a sphere near a random point of the arm
        k = rng.integers(12)
        c = segs[0, k, 0] + rng.uniform() * (segs[0, k, 1] - segs[0, k, 0]) + rng.normal(scale=0.12, size=3)
        world.move_obstacle(body, c)
        pb = min(cp.distance_m for cp in world.link_clearances(0.5))
        model = float(capsule_clearance_m(segs, c[None], c[None], radius)[0, 0])
        if pb < 0.5:
            assert model <= pb + 1e-4
            gaps.append(pb - model)
    assert gaps and max(gaps) <= CAPSULE_EXCESS_M  # what the oracle's exact pass relies on


def test_self_motion_samples_keep_r(rng):
    r = ur5.fk_dh(Q_START)
    Q = self_motion_samples(r, Q_START, 300)
    assert len(Q) > 100
    np.testing.assert_allclose(Q[0], wrap_rad(Q_START))
    np.testing.assert_allclose(ur5.fk_dh(Q), np.broadcast_to(r, (len(Q), 3)), atol=1e-6)
    segs = arm_capsules(Q)
    assert ((segs[:, 2:, :, 2].min(axis=2) - CAPSULE_RADIUS_M[2:]).min(axis=1)[1:] > 0.0).all()  # above the bench


def test_capped_clearance_is_the_exact_one_below_the_cap(rng):
    """The culled computation gives min(exact clearance, cap): for obstacles far off, near and through the arm."""
    r = ur5.fk_dh(Q_START)
    segs = arm_capsules(self_motion_samples(r, Q_START, 200))
    t = np.linspace(0.0, 1.0, 40)[:, None]
    for start, end, radius in (([2.0, 2.0, 1.5], [2.5, 2.0, 1.5], 0.1), ([0.6, -0.6, 0.3], [-0.6, 0.6, 0.6], 0.05),
                               (r + [0.3, 0, 0], r - [0.3, 0, 0], 0.04)):  # fmt: skip
        centre = np.asarray(start) + t * (np.asarray(end) - np.asarray(start))
        a, b = centre - [0.0, 0.0, 0.1], centre + [0.0, 0.0, 0.1]
        exact = capsule_clearance_m(segs, a, b, radius)
        for cap in (0.05, 0.11, 0.5):
            np.testing.assert_allclose(capsule_clearance_m(segs, a, b, radius, cap_m=cap), np.minimum(exact, cap),
                                       rtol=0, atol=1e-12)  # fmt: skip


def test_capped_clearance_does_not_depend_on_the_pair_block(monkeypatch):
    """The pairs are measured block by block; any block size gives the same clearances bit for bit."""
    import avnsi_gym.operators.planning as planning

    r = ur5.fk_dh(Q_START)
    segs = arm_capsules(self_motion_samples(r, Q_START, 100))
    centre = r + np.linspace(-0.4, 0.4, 25)[:, None] * np.array([1.0, 0.5, 0.0])
    a, b = centre - [0.0, 0.0, 0.15], centre + [0.0, 0.0, 0.15]
    whole = capsule_clearance_m(segs, a, b, 0.05, cap_m=0.17)
    monkeypatch.setattr(planning, "_PAIR_BLOCK", 7)
    assert np.array_equal(capsule_clearance_m(segs, a, b, 0.05, cap_m=0.17), whole)
    assert (whole < 0.17).sum() > 7  # more pairs were measured than one block holds


def _sweep(t_rel, start, velocity, radius=0.045):
    return CapsuleTrack.extrapolated(start, velocity, np.array([0.0, 0.0, 0.125]), radius, t_rel)


def test_plan_with_nothing_near_stays_put():
    r = ur5.fk_dh(Q_START)
    t_rel = np.arange(31) * 0.1
    far = _sweep(t_rel, np.array([3.0, 3.0, 3.0]), np.array([0.1, 0.0, 0.0]))
    plan = plan_null_space_path(Q_START, r, 10.0, [far], 0.1, v_max_rad_s=0.5, n_directions=300)
    assert plan is not None and plan.margin_m == 0.12
    np.testing.assert_allclose(plan.q_rad, np.broadcast_to(Q_START, plan.q_rad.shape))
    np.testing.assert_allclose(plan.t_s, 10.0 + 0.5 * np.arange(7))
    q, v, done = plan.reference(10.7)
    np.testing.assert_allclose(q, Q_START)
    assert not done and not v.any()
    assert plan.reference(13.5)[2]


def _elbow_point(q):
    return ur5.fk_dh_frames(q)[2][:3, 3]  # frame 2: the elbow joint


def test_plan_dodges_an_obstacle_heading_for_the_elbow():
    """An obstacle that would hit the resting arm: the plan keeps r, respects the speed limit, clears the margin."""
    r = ur5.fk_dh(Q_START)
    elbow = _elbow_point(Q_START)
    v_obs = np.array([0.0, 0.1, 0.0])
    t_rel = np.arange(101) * 0.1  # 10 s; the obstacle (a ball) reaches the elbow after 5 s
    track = CapsuleTrack.extrapolated(elbow - 5.0 * v_obs, v_obs, np.zeros(3), 0.045, t_rel)
    still = arm_capsules(Q_START)
    assert capsule_clearance_m(still, track.a_m, track.b_m, track.radius_m).min() < 0  # doing nothing collides
    v_max, step = 0.5, 0.5
    plan = plan_null_space_path(Q_START, r, 0.0, [track], 0.1, v_max_rad_s=v_max, step_s=step, n_directions=800)
    assert plan is not None and plan.margin_m >= 0.04
    np.testing.assert_allclose(ur5.fk_dh(plan.q_rad), np.broadcast_to(r, (len(plan.q_rad), 3)), atol=1e-6)
    assert np.abs(np.diff(plan.q_rad, axis=0)).max() <= v_max * step + 1e-9
    # every waypoint clears the obstacle by the margin over the steps it is held on either side
    segs = arm_capsules(plan.q_rad)
    clear = capsule_clearance_m(segs, track.a_m, track.b_m, track.radius_m)  # (K, S)
    for k in range(len(plan.q_rad) - 1):
        window = slice(5 * k, 5 * (k + 1) + 1)
        assert clear[k, window].min() >= plan.margin_m - 1e-9
        assert clear[k + 1, window].min() >= plan.margin_m - 1e-9
    assert plan.info["path_clearance_m"] >= plan.margin_m


def test_plan_returns_none_when_the_obstacle_covers_r():
    r = ur5.fk_dh(Q_START)
    t_rel = np.arange(21) * 0.1
    on_r = CapsuleTrack.extrapolated(r, np.zeros(3), np.zeros(3), 0.2, t_rel)
    assert plan_null_space_path(Q_START, r, 0.0, [on_r], 0.1, v_max_rad_s=0.5, n_directions=200) is None


def test_an_exact_clearance_is_asked_only_where_it_can_open_a_path():
    """A small ball on r: the capsule model says it touches every posture, by less than CAPSULE_EXCESS_M; a
    (made-up) exact clearance is asked about exactly those entries and, where it says they are clear, the path
    exists. A large ball overlaps by more than CAPSULE_EXCESS_M everywhere: nothing is asked, there is no path."""
    r = ur5.fk_dh(Q_START)
    t_rel = np.arange(21) * 0.1
    asked = []

    def clear_everywhere(track, q_rad, sample):
        asked.append((track, q_rad.copy(), sample.copy()))
        return np.full(len(q_rad), 0.5)

    kw = {"v_max_rad_s": 0.5, "n_directions": 200, "margins_m": (0.0,), "exact_clearance_m": clear_everywhere}
    small = CapsuleTrack.extrapolated(r, np.zeros(3), np.zeros(3), 0.005, t_rel)
    plan = plan_null_space_path(Q_START, r, 0.0, [small], 0.1, **kw)
    assert plan is not None and plan.margin_m == 0.0
    ((track, q_asked, sample),) = asked  # one call per track; the ball holds still: its one pose (sample 0) only
    assert track == 0 and set(sample.tolist()) == {0} and len(q_asked) > 50
    capsule = capsule_clearance_m(arm_capsules(q_asked), small.a_m[:1], small.b_m[:1], small.radius_m)[:, 0]
    assert ((capsule < 0.0) & (capsule >= -CAPSULE_EXCESS_M)).all()  # no motion slack: the ball is still
    asked.clear()
    large = CapsuleTrack.extrapolated(r, np.zeros(3), np.zeros(3), 0.2, t_rel)
    assert plan_null_space_path(Q_START, r, 0.0, [large], 0.1, **kw) is None and asked == []


def test_without_motion_slack_only_the_sample_times_count():
    """A ball that jumps 1 m between samples, always far from the arm: with the slack for motion between samples
    (half a jump) no posture keeps a margin; at samples that are the only times that count, every margin holds."""
    r = ur5.fk_dh(Q_START)
    far = np.array([[1.5, 1.5, 1.5], [1.5, 0.5, 1.5]])[np.arange(21) % 2]
    ball = CapsuleTrack(far, far.copy(), 0.05)
    kw = {"v_max_rad_s": 0.5, "n_directions": 200, "margins_m": (0.06, 0.0)}
    assert plan_null_space_path(Q_START, r, 0.0, [ball], 0.1, **kw) is None
    plan = plan_null_space_path(Q_START, r, 0.0, [ball], 0.1, **kw, motion_slack=False)
    assert plan is not None and plan.margin_m == 0.06


def test_a_moving_r_plan_with_r_held_keeps_the_fixed_r_margin():
    """With every r_k the same, the layered search is the fixed-r one: the same best margin, r kept."""
    r = ur5.fk_dh(Q_START)
    v_obs = np.array([0.0, 0.1, 0.0])
    t_rel = np.arange(101) * 0.1
    track = CapsuleTrack.extrapolated(_elbow_point(Q_START) - 5.0 * v_obs, v_obs, np.zeros(3), 0.045, t_rel)
    kw = {"v_max_rad_s": 0.5, "step_s": 0.5, "n_directions": 400}
    fixed = plan_null_space_path(Q_START, r, 0.0, [track], 0.1, **kw)
    graph = MovingRGraph(Q_START, np.tile(r, (21, 1)), [track], 0.1, **kw)
    layered = graph.plan(0.0, (0.12, 0.09, 0.06, 0.04, 0.02, 0.0))
    assert fixed is not None and layered is not None and layered.margin_m == fixed.margin_m
    np.testing.assert_allclose(ur5.fk_dh(layered.q_rad), np.broadcast_to(r, (21, 3)), atol=1e-6)
    np.testing.assert_allclose(layered.q_rad[0], wrap_rad(Q_START))  # from q_now (not from any sample)


def test_a_moving_r_plan_follows_r_and_limits_only_the_null_space_part_of_each_move():
    """r moves 0.15 m along y in 10 s: every waypoint is on its r_k, and each move beyond the task's own
    first-order one stays within the limit (the samples' spacing needs a limit of a few 0.1 rad per step)."""
    r0 = ur5.fk_dh(Q_START)
    rs = r0 + np.linspace(0.0, 1.0, 21)[:, None] * np.array([0.0, 0.15, 0.0])
    far = CapsuleTrack.extrapolated(np.array([2.0, 2.0, 2.0]), np.zeros(3), np.zeros(3), 0.05, np.arange(101) * 0.1)
    v_max, step = 0.4, 0.5
    MARGINS = (0.06, 0.04, 0.02, 0.0)
    plan = MovingRGraph(Q_START, rs, [far], 0.1, v_max_rad_s=v_max, step_s=step, n_directions=400).plan(0.0, MARGINS)
    assert plan is not None and plan.margin_m == 0.06
    np.testing.assert_allclose(ur5.fk_dh(plan.q_rad), rs, atol=1e-6)
    for k in range(20):
        q = plan.q_rad[k]
        J = ur5.position_jacobian_dh(q[None])[0]
        task = J.T @ np.linalg.solve(J @ J.T, rs[k + 1] - rs[k])
        assert np.abs((plan.q_rad[k + 1] - q - task)[:5]).max() <= v_max * step + 1e-9
    with pytest.raises(ValueError, match="one r per step boundary"):
        MovingRGraph(Q_START, rs[:-1], [far], 0.1, v_max_rad_s=v_max, step_s=step, n_directions=50)


def test_plan_rejects_bad_input():
    r = ur5.fk_dh(Q_START)
    tr = _sweep(np.arange(11) * 0.1, np.array([3.0, 3.0, 3.0]), np.zeros(3))
    with pytest.raises(ValueError, match="at least one obstacle"):
        plan_null_space_path(Q_START, r, 0.0, [], 0.1, v_max_rad_s=0.5)
    with pytest.raises(ValueError, match="whole multiple"):
        plan_null_space_path(Q_START, r, 0.0, [tr], 0.1, v_max_rad_s=0.5, step_s=0.25)
    short = CapsuleTrack(tr.a_m[:5], tr.b_m[:4], 0.05)
    with pytest.raises(ValueError, match="same S"):
        plan_null_space_path(Q_START, r, 0.0, [tr, short], 0.1, v_max_rad_s=0.5)


def test_planner_config_errors_name_the_key(env):
    with pytest.raises(ConfigError, match="step_s"):
        make_operator("planner", env, overrides={"step_s": 0.25, "sample_s": 0.1})
    with pytest.raises(ConfigError, match="margins_m"):
        make_operator("planner", env, overrides={"margins_m": []})


def test_planner_is_the_field_without_moving_obstacles(make_env):
    """On the clutter scene (static obstacles only) the planner's actions are exactly repulsive's."""
    envs = [make_env(scenario="clutter") for _ in range(2)]
    ops = [make_operator("planner", envs[0]), make_operator("repulsive", envs[1])]
    states = [e.reset(seed=3) for e in envs]
    for op in ops:
        op.reset(seed=3)
    for _ in range(150):
        acts = [op.act(*s) for op, s in zip(ops, states, strict=True)]
        np.testing.assert_array_equal(acts[0], acts[1])
        states = [e.step(a)[0::4] for e, a in zip(envs, acts, strict=True)]
    assert ops[0].plans_made == 0


def _moving_human_heldout_env(make_env):
    (unit,), _ = resolve_scenarios(["moving_human@heldout"], DEFAULT_ENV_ID)
    env = make_env(unit.env_id, scenario=unit.source, scenario_split=unit.scenario_split, sim_mode="kinematic")
    return env, episode_seed(0, unit.label, 4)


def test_planner_avoids_a_sweep_the_potential_field_does_not(make_env):
    """Held-out moving_human episode 4 of `avnsi-gym evaluate --seed 0`: repulsive collides, the planner clears it,
    plans once (when the forearm starts moving), and leaves the image task alone."""
    results = {}
    for name in ("repulsive", "planner"):
        env, seed = _moving_human_heldout_env(make_env)
        op = make_operator(name, env)
        obs, info = env.reset(seed=seed)
        op.reset(seed=seed)
        errors = []
        while True:
            obs, _, terminated, truncated, info = env.step(op.act(obs, info))
            errors.append(info["task_error_px"])
            if terminated or truncated:
                break
        results[name] = (env.unwrapped.episode_safety(), np.array(errors), op)
    assert results["repulsive"][0]["collided"]
    safety, errors, op = results["planner"]
    assert not safety["collided"] and safety["min_clearance_m"] > 0.05
    assert op.plans_made == 1 and op.plans_failed == 0
    assert errors[-300:].max() < 0.5  # the image task holds while the arm dodges


def test_plan_from_any_sample_starts_where_a_path_exists():
    """A ball resting on the elbow: no path from the present posture (it is in collision), one from another."""
    r = ur5.fk_dh(Q_START)
    t_rel = np.arange(11) * 0.1
    on_elbow = CapsuleTrack.extrapolated(_elbow_point(Q_START), np.zeros(3), np.zeros(3), 0.05, t_rel)
    kw = dict(v_max_rad_s=0.5, n_directions=300)
    assert plan_null_space_path(Q_START, r, 0.0, [on_elbow], 0.1, **kw) is None
    plan = plan_null_space_path(Q_START, r, 0.0, [on_elbow], 0.1, from_any_sample=True, **kw)
    assert plan is not None and plan.margin_m >= 0.0
    assert np.abs(wrap_rad(plan.q_rad[0] - Q_START)[:5]).max() > 0.1  # it starts elsewhere ...
    np.testing.assert_allclose(ur5.fk_dh(plan.q_rad[0]), r, atol=1e-6)  # ... on the manifold of r
    segs = arm_capsules(plan.q_rad[:1])
    assert capsule_clearance_m(segs, on_elbow.a_m, on_elbow.b_m, 0.05).min() >= plan.margin_m - 1e-9


def test_capped_clearance_is_exact_below_the_cap_and_at_least_the_cap_above(rng):
    Q = self_motion_samples(ur5.fk_dh(Q_START[None])[0], Q_START, 60)
    segs = arm_capsules(Q)
    a = rng.uniform([-0.8, -0.6, 0.0], [0.6, 0.6, 0.9], (40, 3))
    b = a + rng.normal(size=(40, 3)) * 0.1
    exact = capsule_clearance_m(segs, a, b, 0.05)
    capped = capsule_clearance_m(segs, a, b, 0.05, cap_m=0.17)
    below = exact < 0.17
    assert below.any() and (~below).any()
    np.testing.assert_allclose(capped[below], exact[below], atol=1e-12)
    assert np.all(capped[~below] == 0.17)


def test_a_still_obstacle_is_measured_once_per_pose_with_the_same_plan():
    """An obstacle that holds still for a while (a person between moves) gives the plan of the same track with
    every sample measured."""
    t = np.arange(21) * 0.25
    hold = np.minimum(t, 2.0)  # moves for 2 s, then holds still
    start = ur5.fk_dh(Q_START[None])[0] + np.array([0.0, 0.35, 0.1])
    a = start[None] - np.outer(hold, [0.0, 0.1, 0.0])
    track = CapsuleTrack(a, a + [0.0, 0.0, 0.1], 0.05)
    plan = plan_null_space_path(Q_START, ur5.fk_dh(Q_START[None])[0], 0.0, [track], 0.25, v_max_rad_s=1.0)
    assert plan is not None and plan.margin_m >= 0.0
    assert plan.info["path_clearance_m"] >= plan.margin_m - 1e-9


def test_the_planner_replans_on_a_velocity_change_at_most_every_interval_and_shortens_its_horizon(env):
    op = make_operator("planner", env)
    cfg = op.config
    v = np.array([0.2, 0.0, 0.0])
    assert op.horizon_s([(None, v)]) == cfg.horizon_s  # 3 m at 0.2 m/s: beyond 15 s
    assert op.horizon_s([(None, 5 * v)]) == 3.0  # 3 m at 1 m/s
    assert op.horizon_s([(None, 100 * v)]) == cfg.step_s  # at least one step
    u = env.unwrapped
    assert op._needs_plan(v)  # nothing planned yet
    op._key, op._planned_at_s = v, u.t_s
    assert not op._needs_plan(v + 0.01)  # a small change: no new plan
    assert not op._needs_plan(v + 0.2)  # a large one too soon after the last plan
    op._planned_at_s = u.t_s - cfg.replan_min_interval_s
    assert op._needs_plan(v + 0.2)
    assert op._needs_plan(np.r_[v, v])  # another obstacle started moving


def test_the_clairvoyant_plans_on_the_true_future_before_anything_moves(make_env):
    """Held-out moving_human episode 4: nothing moves at start_s, so the planner has no plan, while the clairvoyant
    plans against the obstacles' true future at once (the sweep that comes later is in it)."""
    env, seed = _moving_human_heldout_env(make_env)
    ops = {name: make_operator(name, env) for name in ("planner", "clairvoyant")}
    obs, info = env.reset(seed=seed)
    for op in ops.values():
        op.reset(seed=seed)
    cfg = ops["clairvoyant"].config
    assert not any(o.moving and np.any(o.velocity(cfg.start_s)) for o in env.unwrapped.obstacles)
    while env.unwrapped.t_s < cfg.start_s + 0.2:
        acts = {name: op.act(obs, info) for name, op in ops.items()}
        obs, _, _, _, info = env.step(acts["planner"])
    assert ops["planner"].plans_made == 0
    assert ops["clairvoyant"].plans_made == 1 and ops["clairvoyant"].plan is not None
    assert ops["clairvoyant"].episode_end_s == env.spec.max_episode_steps * env.unwrapped.dt_s
    with pytest.raises(ConfigError, match="replan_every_s"):
        make_operator("clairvoyant", env, overrides={"replan_every_s": -1.0})


def test_the_planner_replans_when_the_arm_drifts_off_its_plan_only_if_asked(make_env):
    """Held-out moving_human episode 4 with the arm driven by zero intents (a learner ignoring the expert, as in
    DAgger): the planner with ``replan_deviation_rad`` plans again from where the arm is, at most every
    ``replan_min_interval_s``; the default planner keeps its one plan."""
    env, seed = _moving_human_heldout_env(make_env)
    drift = 0.05
    ops = {
        "default": make_operator("planner", env),
        "drift": make_operator("planner", env, overrides={"replan_deviation_rad": drift}),
    }
    assert ops["default"].config.replan_deviation_rad is None
    obs, info = env.reset(seed=seed)
    for op in ops.values():
        op.reset(seed=seed)
    plan_times, last = [], 0
    while ops["drift"].plans_made < 3:
        for op in ops.values():
            op.act(obs, info)
        if ops["drift"].plans_made > last:
            last = ops["drift"].plans_made
            plan_times.append(env.unwrapped.t_s)
            if last > 1:  # the arm was that far off the previous plan
                assert ops["drift"].plan is not None
        obs, _, terminated, truncated, info = env.step(np.zeros(6, np.float32))
        assert not (terminated or truncated), "the sweep ended before the planner replanned twice"
    assert ops["default"].plans_made == 1
    assert np.diff(plan_times).min() >= ops["drift"].config.replan_min_interval_s - 1e-9
    with pytest.raises(ConfigError, match="replan_deviation_rad"):
        make_operator("planner", env, overrides={"replan_deviation_rad": -1.0})
