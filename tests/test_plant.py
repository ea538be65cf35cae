"""The plant (the env's per-tick sim calls) on a second world replays an env episode exactly."""

import numpy as np

from avnsi_gym.envs.plant import Plant
from avnsi_gym.safety.monitor import SafetyMonitor
from avnsi_gym.scene.layout import Scene


def test_a_second_plant_fed_the_env_commands_reproduces_its_states_and_safety(make_env, make_world):
    env = make_env(scenario="paper_task1_coworker")
    world = make_world()
    u = env.unwrapped
    env.reset(seed=4)
    q0 = u.world.q
    rng = np.random.default_rng(1)
    infos = [env.step(a)[4] for a in rng.uniform(-1, 1, (240, 6)).astype(np.float32)]  # 8 s: the person moves
    scene = Scene(world, u.scenario, u.scenario_split, u.safety_config)
    scene.build([o.spec for o in u.obstacles])
    R = u.config.clearance_query_radius_m
    plant = Plant(world, scene, u.dt_s, u.sim_mode, u.physics_substeps, R, u.safety_config)
    monitor = SafetyMonitor(u.safety_config, u.dt_s, world.link_ids)
    monitor.reset(scene.body_ids, scene.people)
    world.set_q(q0)
    t = 0.0
    for info in infos:
        plant.advance(info["u"], t + u.dt_s)
        t += u.dt_s
        np.testing.assert_array_equal(world.q, info["q"])
        s = monitor.assess(plant.proximity(), world.q)
        assert s.as_info() == {k: info[k] for k in s.as_info()}
    assert any(i["ssm_violation"] for i in infos)  # the reading did see the person
