"""Loose obstacles (``mass_kg > 0``): pushed by the arm in dynamic mode, never moved in kinematic mode.

Set-ups on the bench (top surface z = 0):

* world API: a low pose puts the wrist 6-20 cm above the bench, 0.63 m from the base axis; turning
  the base at 1 rad/s sweeps the wrist through a small box standing on the bench 0.45 rad ahead.
* env: with the task gain off (K_p = 0) an intent on wrist 2, projected into the null space, swings
  the wrist sideways into a crate standing 6 cm beside it.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import yaml

from avnsi_gym.config import ConfigError
from avnsi_gym.scene.scenarios import load_scenario
from avnsi_gym.sim import BulletWorld

#: wrist 1 joint 0.11 m above the bench, the wrist pointing up; nothing below z = 0.06
Q_LOW = np.array([0.0, -0.7, 1.4, 2.443, -np.pi / 2, 0.0])
BOX_HALF_M = (0.04, 0.04, 0.05)
PAN = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # rad/s on the base joint
CONTROL_DT_S = 1 / 30
SUBSTEPS = 8


def _box_in_the_sweep() -> np.ndarray:
    """Centre of a box standing on the bench, 0.45 rad of base rotation ahead of the wrist."""
    angle = np.arctan2(-0.109 / 2, -0.625) + 0.45
    return np.array([0.64 * np.cos(angle), 0.64 * np.sin(angle), BOX_HALF_M[2]])


def _position(world: BulletWorld, body: int) -> np.ndarray:
    return np.array(world.client.getBasePositionAndOrientation(body)[0])


def _world_with_box(w: BulletWorld, mass_kg: float) -> tuple[BulletWorld, int, np.ndarray]:
    w.set_q(Q_LOW)
    p0 = _box_in_the_sweep()
    body = w.add_obstacle("box", p0, half_extents_m=BOX_HALF_M, mass_kg=mass_kg)
    assert min(cp.distance_m for cp in w.link_clearances(0.3)) > 0.03  # clear of the arm at the start
    return w, body, p0


def test_loose_box_rests_on_the_bench_until_the_arm_pushes_it(make_world):
    w, box, p0 = _world_with_box(make_world(), 0.2)
    w.configure_dynamics(CONTROL_DT_S / SUBSTEPS)
    assert w.client.getDynamicsInfo(box, -1)[0] == pytest.approx(0.2)
    for _ in range(15):  # the arm holds still: the box stays where it stands
        w.step_dynamic(np.zeros(6), SUBSTEPS)
    rest = _position(w, box)
    assert np.linalg.norm(rest - p0) < 1e-3
    assert w.contact_normal_forces_n().get(box, 0.0) == 0.0
    force = 0.0
    for _ in range(30):  # 1 rad of base rotation; the box is 0.45 rad ahead
        w.step_dynamic(PAN, SUBSTEPS)
        force = max(force, w.contact_normal_forces_n().get(box, 0.0))
    moved = _position(w, box) - rest
    assert force > 0.0
    assert np.linalg.norm(moved[:2]) > 0.05, moved  # pushed across the bench
    assert _position(w, box)[2] > 0.0  # on the bench, not through it
    assert w.q[0] > 0.9  # the light box did not stop the arm


def test_static_box_in_the_same_place_does_not_move_and_stops_the_arm(make_world):
    w, box, p0 = _world_with_box(make_world(), 0.0)
    w.configure_dynamics(CONTROL_DT_S / SUBSTEPS)
    force = 0.0
    for _ in range(30):
        w.step_dynamic(PAN, SUBSTEPS)
        force = max(force, w.contact_normal_forces_n().get(box, 0.0))
        np.testing.assert_array_equal(_position(w, box), p0)
    assert force > 10.0  # the torque-limited base motor presses against it
    assert w.q[0] < 0.45  # blocked before it reached the box's bearing


def test_kinematic_stepping_never_moves_a_loose_box(make_world):
    """The arm is driven straight through the loose box: penetration is reported, the box stays put."""
    w, box, p0 = _world_with_box(make_world(), 0.2)
    deepest = np.inf
    for _ in range(30):
        w.step_kinematic(PAN, CONTROL_DT_S)
        deepest = min(deepest, min(cp.distance_m for cp in w.link_clearances(0.3)))
        np.testing.assert_array_equal(_position(w, box), p0)
    assert deepest < -0.01  # the link went through it
    assert w.contact_normal_forces_n() == {}  # no physics step, no contact forces


# -- through the env ---------------------------------------------------------------------------

#: beside the wrist at Q_LOW, 6 cm from it (outside the 5 cm safety margin a fixed scenario needs)
CRATE = {"name": "crate", "shape": "box", "half_extents_m": [0.05, 0.04, 0.1], "position_m": [-0.70, -0.255, 0.1]}


def _scenario(tmp_path, obstacles: list[dict], name: str = "loose") -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"name": name, "q_start_rad": Q_LOW.tolist(), "obstacles": obstacles}))
    return str(path)


def _env(make_env, path: str, sim_mode: str):
    return make_env(
        scenario=path,
        sim_mode=sim_mode,
        controller_overrides={"K_p": [0.0, 0.0]},  # only the null-space term moves the arm
        env_config={"d_max_rad_s": 2.0},
    )


@pytest.mark.parametrize(
    "sim_mode, mass_kg",
    [("dynamic", 0.2), ("dynamic", 0.0), ("kinematic", 0.2), ("kinematic", 0.0)],
)
def test_env_wrist_swing_pushes_only_a_loose_crate_in_dynamic_mode(make_env, tmp_path, sim_mode, mass_kg):
    path = _scenario(tmp_path, [{**CRATE, "mass_kg": mass_kg}])
    env = _env(make_env, path, sim_mode)
    _, info = env.reset(seed=0)
    u = env.unwrapped
    body = u.obstacles[0].body_id
    assert u.world.client.getDynamicsInfo(body, -1)[0] == pytest.approx(mass_kg)
    assert info["min_clearance_m"] > u.safety_config.safety_margin_m
    p0 = _position(u.world, body)
    a = np.array([0.0, 0.0, 0.0, 0.0, -1.0, 0.0])  # intent on wrist 2
    force, deepest = 0.0, np.inf
    for _ in range(60):
        _, _, _, _, info = env.step(a)
        force = max(force, u.world.contact_normal_forces_n().get(body, 0.0))
        deepest = min(deepest, info["min_clearance_m"])
    moved = _position(u.world, body) - p0
    if sim_mode == "dynamic" and mass_kg > 0:
        assert np.linalg.norm(moved[:2]) > 0.01, moved
        assert force > 0.0
    elif sim_mode == "dynamic":
        assert np.array_equal(moved, np.zeros(3))
        assert force > 10.0
    else:  # kinematic: the wrist passes through either crate, nothing moves it
        assert np.array_equal(moved, np.zeros(3))
        assert deepest < -0.01
        assert force == 0.0


@pytest.mark.parametrize(
    "sim_mode, mass_kg, falls", [("dynamic", 0.2, True), ("dynamic", 0.0, False), ("kinematic", 0.2, False)]
)
def test_env_gravity_acts_on_loose_obstacles_only_in_dynamic_mode(make_env, tmp_path, sim_mode, mass_kg, falls):
    """A crate released 2 cm above the bench, far from the arm."""
    hover = {**CRATE, "position_m": [-0.9, 0.5, 0.12], "mass_kg": mass_kg}
    env = _env(make_env, _scenario(tmp_path, [hover]), sim_mode)
    env.reset(seed=0)
    u = env.unwrapped
    body = u.obstacles[0].body_id
    for _ in range(15):
        env.step(np.zeros(6))
    z = _position(u.world, body)[2]
    if falls:
        assert z == pytest.approx(0.1, abs=2e-3)  # standing on the bench top (z = 0)
    else:
        assert z == 0.12


def test_scenario_with_a_moving_loose_obstacle_is_rejected_naming_the_file(tmp_path):
    obstacle = {
        "name": "thrown_box",
        "shape": "box",
        "position_m": [-0.5, 0.4, 0.3],
        "mass_kg": 0.5,
        "motion": {"times_s": [0.0, 1.0], "offsets_m": [[0, 0, 0], [0.1, 0, 0]]},
    }
    path = _scenario(tmp_path, [obstacle], name="moving_loose")
    for make in (lambda: load_scenario(path), lambda: gym.make("avnsi_gym/NullSpaceReach-v0", scenario=path)):
        with pytest.raises(ConfigError, match=r"motion.*mass_kg") as exc:
            make()
        assert "moving_loose.yaml" in str(exc.value)
