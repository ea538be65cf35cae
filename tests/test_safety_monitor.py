"""The safety monitor and the body parts on hand-made distances, velocities and forces (no sim)."""

from types import SimpleNamespace as Clearance

import numpy as np
import pytest

from avnsi_gym.safety.body import BodyPart
from avnsi_gym.safety.monitor import (
    PersonProximity,
    ProximityReading,
    SafetyConfig,
    SafetyMonitor,
    approach_speed_m_s,
)

LINK_IDS = (11, 12, 13, 14, 15, 16)  # the sim's link ids, reported as 0..5
Q = np.zeros(6)


def far(link, d=0.3):
    return Clearance(link=link, obstacle=-1, distance_m=d)


def reading(clearances=None, self_distance_m=None, person=None, forces=None):
    return ProximityReading(clearances or [far(k) for k in LINK_IDS], self_distance_m, person, forces)


@pytest.fixture
def monitor():
    m = SafetyMonitor(SafetyConfig(), 1 / 30, LINK_IDS)
    m.reset(obstacle_ids=[101, 102, 103])
    return m


def test_body_part_limit_is_its_region_value_and_transient_when_it_moves():
    cfg = SafetyConfig()
    static = cfg.body_part("hand", moving=False)
    moving = cfg.body_part("hand", moving=True)
    assert static.permissible_force_n == cfg.permissible_force_n.hand == 140.0
    assert moving.permissible_force_n == 140.0 * cfg.transient_force_factor
    assert static.force_ratio(70.0) == 0.5 and moving.force_ratio(70.0) == 0.25
    assert cfg.body_part("face", moving=False).permissible_force_n == 65.0


def test_body_part_rejects_an_unknown_region():
    with pytest.raises(ValueError, match="body region"):
        BodyPart("tail", 100.0)


def test_nearest_clearance_names_its_link_and_obstacle_by_index(monitor):
    cl = [far(k) for k in LINK_IDS]
    cl[3] = Clearance(link=14, obstacle=102, distance_m=0.04)
    cl[4] = Clearance(link=15, obstacle=103, distance_m=0.08)
    s = monitor.assess(reading(cl), Q)
    assert (s.min_clearance_m, s.closest_link, s.closest_obstacle) == (0.04, 3, 1)
    assert not s.in_collision and s.penetration_m == 0.0
    assert s.cost == 1.0  # inside the 5 cm margin
    assert monitor.assess(reading(), Q).closest_obstacle == -1


def test_penetration_is_a_collision(monitor):
    cl = [far(k) for k in LINK_IDS]
    cl[5] = Clearance(link=16, obstacle=101, distance_m=-0.01)
    s = monitor.assess(reading(cl), Q)
    assert s.in_collision and s.penetration_m == pytest.approx(0.01) and s.cost == 1.0


def test_self_collision_only_when_checked_and_close(monitor):
    assert not monitor.assess(reading(self_distance_m=None), Q).self_collision
    assert not monitor.assess(reading(self_distance_m=0.2), Q).self_collision
    s = monitor.assess(reading(self_distance_m=0.01), Q)
    assert s.self_collision and s.cost == 1.0


def test_joint_limit_margin(monitor):
    q = np.array([0.0, -6.0, 1.0, 0.0, 0.0, 0.0])
    assert monitor.assess(reading(), q).joint_limit_margin_rad == pytest.approx(2 * np.pi - 6.0)


def _person(distance_m, velocity_m_s):
    robot = np.zeros(3)
    return PersonProximity(distance_m, robot, robot + [distance_m, 0.0, 0.0], np.asarray(velocity_m_s, dtype=float))


def test_ssm_uses_the_robot_speed_toward_the_person(monitor):
    cfg = monitor.config
    toward = _person(0.5, [0.4, 0.3, 0.0])
    assert approach_speed_m_s(toward) == pytest.approx(0.4)
    s = monitor.assess(reading(person=toward), Q)
    assert s.ssm_separation_m == 0.5
    assert s.ssm_required_m == pytest.approx(cfg.protective_separation_m(0.4))
    assert s.ssm_violation  # 0.5 m < 1.6 (0.1 + 0.3) + ... m
    away = monitor.assess(reading(person=_person(0.9, [-1.0, 0.0, 0.0])), Q)
    assert away.ssm_required_m == pytest.approx(cfg.protective_separation_m(0.0))
    assert not away.ssm_violation


def test_nobody_near_reports_the_query_radius_and_no_requirement(monitor):
    s = monitor.assess(reading(), Q)
    assert (s.ssm_separation_m, s.ssm_required_m, s.ssm_violation) == (monitor.config.ssm_query_radius_m, 0.0, False)


def test_force_ratio_asks_each_body_part_for_its_limit(monitor):
    cfg = monitor.config
    monitor.reset(
        obstacle_ids=[101, 102, 103], people={101: cfg.body_part("hand", True), 102: cfg.body_part("face", False)}
    )
    assert monitor.assess(reading(forces=None), Q).max_force_ratio == 0.0
    s = monitor.assess(reading(forces={101: 140.0, 102: 13.0, 103: 1e4}), Q)  # 103 is an object: not counted
    assert s.max_force_ratio == pytest.approx(max(140.0 / 280.0, 13.0 / 65.0))
    assert monitor.assess(reading(forces={102: 65.0}), Q).max_force_ratio == pytest.approx(1.0)


def test_episode_summary_counts_contact_events_and_time_below_margin(monitor):
    touching = [far(k) for k in LINK_IDS]
    touching[0] = Clearance(link=11, obstacle=101, distance_m=-0.002)
    d = np.full(6, 0.1)
    for cl in (None, touching, touching, None, touching):
        s = monitor.assess(reading(cl), Q)
        monitor.record(s, task_error_px=3.0, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    summary = monitor.summary()
    assert summary["steps"] == 5 and summary["collision_count"] == 2 and summary["contact_steps"] == 3
    assert summary["time_below_margin_s"] == pytest.approx(3 / 30)
    assert summary["min_clearance_m"] == pytest.approx(-0.002)
    assert summary["effort_rad"] == pytest.approx(5 * np.sqrt(6 * 0.01) / 30)
