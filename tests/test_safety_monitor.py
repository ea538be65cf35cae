"""The safety monitor and the body parts on hand-made distances, velocities and forces (no sim)."""

from types import SimpleNamespace as Clearance

import numpy as np
import pytest

from avnsi_gym.config import ConfigError, load_config
from avnsi_gym.robot import ur5
from avnsi_gym.safety.body import BodyPart
from avnsi_gym.safety.monitor import (
    PersonContact,
    PersonProximity,
    ProximityReading,
    SafetyConfig,
    SafetyMonitor,
    approach_speed_m_s,
    contact_speed_m_s,
)

LINK_IDS = (11, 12, 13, 14, 15, 16)  # the sim's link ids, reported as 0..5
Q = np.zeros(6)


def far(link, d=0.3):
    return Clearance(link=link, obstacle=-1, distance_m=d)


def reading(clearances=None, self_distance_m=None, person=None, forces=None, contacts=()):
    return ProximityReading(clearances or [far(k) for k in LINK_IDS], self_distance_m, person, forces, contacts)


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
        BodyPart("tail", 100.0, spring_constant_n_per_m=75e3, effective_mass_kg=0.6)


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


def test_summary_times_the_first_convergence_and_the_task_error_while_a_person_is_near(monitor):
    """Ticks 1..6 at 1/30 s: separations 1.0, 0.4, 0.3, nobody, 0.49, 0.5 m (near: below 0.5 m) and task errors
    20, 8, 4, 6, 2, 1 px: first below 5 px on tick 3 (after it: 4, 6, 2, 1 px); near on ticks 2, 3, 5 (0.5 m itself
    is not near)."""
    d = np.zeros(6)
    for sep, err in ((1.0, 20.0), (0.4, 8.0), (0.3, 4.0), (None, 6.0), (0.49, 2.0), (0.5, 1.0)):
        person = None if sep is None else _person(sep, [0.0, 0.0, 0.0])
        s = monitor.assess(reading(person=person), Q)
        monitor.record(s, task_error_px=err, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    summary = monitor.summary()
    assert summary["converged"] is True and summary["first_convergence_s"] == pytest.approx(3 / 30)
    assert summary["task_error_rms_after_convergence_px"] == pytest.approx(np.sqrt((4**2 + 6**2 + 2**2 + 1**2) / 4))
    assert summary["task_error_max_after_convergence_px"] == 6.0  # the 6 px after the first convergence counts
    assert summary["task_error_rms_px"] > summary["task_error_rms_after_convergence_px"]  # the 20 px start is out
    assert summary["near_person_s"] == pytest.approx(3 / 30)
    assert summary["task_error_rms_near_person_px"] == pytest.approx(np.sqrt((8**2 + 4**2 + 2**2) / 3))

    monitor.reset()
    s = monitor.assess(reading(), Q)  # nobody in the query radius, never converged
    monitor.record(s, task_error_px=30.0, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    summary = monitor.summary()
    assert summary["converged"] is False and summary["first_convergence_s"] is None
    assert summary["task_error_rms_after_convergence_px"] is None
    assert summary["task_error_max_after_convergence_px"] is None
    assert summary["near_person_s"] == 0.0 and summary["task_error_rms_near_person_px"] is None
    empty = SafetyMonitor(SafetyConfig(), 1 / 30, LINK_IDS).summary()  # no tick: nothing converged
    assert empty["converged"] is False and empty["first_convergence_s"] is None
    assert empty["task_error_rms_after_convergence_px"] is None and empty["task_error_max_after_convergence_px"] is None


def test_near_person_distance_is_configurable_within_the_query_radius():
    m = SafetyMonitor(load_config(SafetyConfig, "safety", {"near_person_m": 0.2}), 1 / 30, LINK_IDS)
    m.reset()
    m.record(m.assess(reading(person=_person(0.3, [0.0, 0.0, 0.0])), Q), 1.0, 0.0, np.zeros(6), Q, True)
    assert m.summary()["near_person_s"] == 0.0  # 0.3 m is near at 0.5 m, not at 0.2 m
    with pytest.raises(ConfigError, match="near_person_m"):
        load_config(SafetyConfig, "safety", {"near_person_m": 2.0})  # beyond the 1.5 m query radius


# -- power and force limiting: contact speed against ISO/TS 15066 Annex A ---------------------------------------

#: m_R = M / 2 of the UR5 without payload [kg]
M_R = 0.5 * ur5.MOVING_MASS_KG


def _v_max_by_hand(force_n, k_n_per_mm, m_h_kg, m_r_kg=M_R):
    mu = 1.0 / (1.0 / m_h_kg + 1.0 / m_r_kg)
    return force_n / np.sqrt(mu * k_n_per_mm * 1000.0)


def test_permissible_contact_speed_is_annex_a_for_the_hand_and_the_chest():
    cfg = SafetyConfig()
    assert cfg.robot_effective_mass_kg() == pytest.approx(M_R) and M_R == pytest.approx(8.525, abs=1e-3)
    hand, chest = cfg.body_part("hand", moving=False), cfg.body_part("chest", moving=True)
    # transient force 2 x 140 N on both; k 75 and 25 N/mm; m_H 0.6 and 40 kg
    assert hand.permissible_speed_m_s(M_R) == pytest.approx(_v_max_by_hand(280.0, 75.0, 0.6))
    assert hand.permissible_speed_m_s(M_R) == pytest.approx(1.366, abs=1e-3)
    assert chest.permissible_speed_m_s(M_R) == pytest.approx(_v_max_by_hand(280.0, 25.0, 40.0))
    assert chest.permissible_speed_m_s(M_R) == pytest.approx(0.668, abs=1e-3)
    assert hand.speed_ratio(1.366 / 2, M_R) == pytest.approx(0.5, abs=1e-3)


def test_payload_adds_to_the_robot_effective_mass_and_lowers_the_permissible_speed():
    heavy = SafetyConfig(robot_payload_kg=5.0)
    assert heavy.robot_effective_mass_kg() == pytest.approx(M_R + 5.0)
    m_r = heavy.robot_effective_mass_kg()
    assert heavy.body_part("chest", False).permissible_speed_m_s(m_r) == pytest.approx(
        _v_max_by_hand(280.0, 25.0, 40.0, M_R + 5.0)
    )
    assert heavy.body_part("chest", False).permissible_speed_m_s(m_r) < SafetyConfig().body_part(
        "chest", False
    ).permissible_speed_m_s(M_R)
    assert SafetyMonitor(heavy, 1 / 30, LINK_IDS).robot_mass_kg == pytest.approx(M_R + 5.0)


def test_region_tables_are_validated():
    with pytest.raises(ConfigError, match=r"spring_constant_n_per_mm\.hand"):
        load_config(SafetyConfig, "safety", {"spring_constant_n_per_mm": {"hand": 0.0}})
    with pytest.raises(ConfigError, match=r"effective_mass_kg\.skul"):
        load_config(SafetyConfig, "safety", {"effective_mass_kg": {"skul": 4.4}})
    with pytest.raises(ConfigError, match="robot_payload_kg"):
        load_config(SafetyConfig, "safety", {"robot_payload_kg": -1.0})
    shipped = load_config(SafetyConfig, "safety")
    assert shipped == SafetyConfig()  # the YAML holds the tables' figures


def _contact(body, speed_into_m_s, sideways_m_s=0.0):
    """A contact whose normal is +z (the robot's way out): the robot point moves down at ``speed_into_m_s``."""
    v = np.array([sideways_m_s, 0.0, -speed_into_m_s])
    return PersonContact(body, np.zeros(3), np.array([0.0, 0.0, 1.0]), v)


@pytest.fixture
def people_monitor():
    m = SafetyMonitor(SafetyConfig(), 1 / 30, LINK_IDS)
    cfg = m.config
    m.reset(obstacle_ids=[101, 102, 103], people={101: cfg.body_part("hand", False), 102: cfg.body_part("face", True)})
    return m


def test_pfl_ratio_scales_linearly_with_the_approach_speed(people_monitor):
    v_hand = people_monitor.config.body_part("hand", False).permissible_speed_m_s(M_R)
    ratios = [people_monitor.assess(reading(contacts=[_contact(101, v)]), Q).pfl_speed_ratio for v in (0.1, 0.2, 0.4)]
    assert ratios[0] == pytest.approx(0.1 / v_hand)
    np.testing.assert_allclose(ratios, [ratios[0], 2 * ratios[0], 4 * ratios[0]])
    assert contact_speed_m_s(_contact(101, 0.3, sideways_m_s=5.0)) == pytest.approx(0.3)  # along the normal only


def test_a_point_moving_away_scores_zero_and_the_fastest_contact_counts(people_monitor):
    assert people_monitor.assess(reading(contacts=[_contact(101, -0.5)]), Q).pfl_speed_ratio == 0.0
    v_face = people_monitor.config.body_part("face", True).permissible_speed_m_s(M_R)
    both = [_contact(101, 0.2), _contact(102, 0.2), _contact(101, -1.0)]
    assert people_monitor.assess(reading(contacts=both), Q).pfl_speed_ratio == pytest.approx(0.2 / v_face)
    assert people_monitor.assess(reading(contacts=[_contact(103, 2.0)]), Q).pfl_speed_ratio == 0.0  # an object


def test_no_contact_scores_zero_and_the_summary_flags_an_unsafe_contact(people_monitor):
    m = people_monitor
    d = np.zeros(6)
    s = m.assess(reading(), Q)
    assert s.pfl_speed_ratio == 0.0 and s.as_info()["pfl_speed_ratio"] == 0.0
    m.record(s, task_error_px=1.0, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    assert m.summary()["unsafe_contact"] is False and m.summary()["max_pfl_speed_ratio"] == 0.0
    slow = m.assess(reading(contacts=[_contact(101, 0.5)]), Q)
    m.record(slow, task_error_px=1.0, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    assert m.summary()["unsafe_contact"] is False and m.summary()["max_pfl_speed_ratio"] == slow.pfl_speed_ratio
    fast = m.assess(reading(contacts=[_contact(102, 0.5)]), Q)  # the face allows 0.28 m/s
    assert fast.pfl_speed_ratio > 1.0
    m.record(fast, task_error_px=1.0, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    m.record(slow, task_error_px=1.0, null_space_leak=0.0, d_rad_s=d, q=Q, feature_visible=True)
    summary = m.summary()
    assert summary["unsafe_contact"] is True
    assert summary["max_pfl_speed_ratio"] == pytest.approx(fast.pfl_speed_ratio)


def test_collision_started_marks_the_first_tick_of_each_contact_event(monitor):
    touching = [far(k) for k in LINK_IDS]
    touching[2] = Clearance(link=13, obstacle=102, distance_m=-0.001)
    started = []
    for cl in (None, touching, touching, None, touching):
        s = monitor.assess(reading(cl), Q)
        monitor.record(s, task_error_px=3.0, null_space_leak=0.0, d_rad_s=np.zeros(6), q=Q, feature_visible=True)
        started.append(monitor.collision_started)
    assert started == [False, True, False, False, True]
    monitor.reset()
    assert not monitor.collision_started
