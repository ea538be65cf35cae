"""Safety monitor: per-step clearance, contact, ISO/TS 15066 separation, force and contact-speed checks, and the
episode summary. It takes distances, velocities and forces; it does not know PyBullet."""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from avnsi_gym.config import ConfigError, field
from avnsi_gym.robot import ur5
from avnsi_gym.safety.body import BodyPart
from avnsi_gym.scene.scenarios import BODY_REGIONS


@dataclass(frozen=True)
class ForceTable:
    """ISO/TS 15066 Table A.2 permissible quasi-static forces [N]."""

    skull: float = field(130.0, lo=0.0, hi=1e4)
    face: float = field(65.0, lo=0.0, hi=1e4)
    neck: float = field(150.0, lo=0.0, hi=1e4)
    back_shoulders: float = field(210.0, lo=0.0, hi=1e4)
    chest: float = field(140.0, lo=0.0, hi=1e4)
    abdomen: float = field(110.0, lo=0.0, hi=1e4)
    pelvis: float = field(180.0, lo=0.0, hi=1e4)
    upper_arm: float = field(150.0, lo=0.0, hi=1e4)
    lower_arm: float = field(160.0, lo=0.0, hi=1e4)
    hand: float = field(140.0, lo=0.0, hi=1e4)
    thigh: float = field(220.0, lo=0.0, hi=1e4)
    lower_leg: float = field(130.0, lo=0.0, hi=1e4)


@dataclass(frozen=True)
class SpringTable:
    """ISO/TS 15066:2016 Table A.2 effective spring constants k of the body regions [N/mm]."""

    skull: float = field(150.0, lo=0.001, hi=1e4)
    face: float = field(75.0, lo=0.001, hi=1e4)
    neck: float = field(50.0, lo=0.001, hi=1e4)
    back_shoulders: float = field(35.0, lo=0.001, hi=1e4)
    chest: float = field(25.0, lo=0.001, hi=1e4)
    abdomen: float = field(10.0, lo=0.001, hi=1e4)
    pelvis: float = field(25.0, lo=0.001, hi=1e4)
    upper_arm: float = field(30.0, lo=0.001, hi=1e4)
    lower_arm: float = field(40.0, lo=0.001, hi=1e4)
    hand: float = field(75.0, lo=0.001, hi=1e4)
    thigh: float = field(50.0, lo=0.001, hi=1e4)
    lower_leg: float = field(60.0, lo=0.001, hi=1e4)


@dataclass(frozen=True)
class MassTable:
    """ISO/TS 15066:2016 Table A.3 effective masses m_H of the body regions [kg] (a 75 kg adult)."""

    skull: float = field(4.4, lo=0.001, hi=1e3)
    face: float = field(4.4, lo=0.001, hi=1e3)
    neck: float = field(1.2, lo=0.001, hi=1e3)
    back_shoulders: float = field(40.0, lo=0.001, hi=1e3)
    chest: float = field(40.0, lo=0.001, hi=1e3)
    abdomen: float = field(40.0, lo=0.001, hi=1e3)
    pelvis: float = field(40.0, lo=0.001, hi=1e3)
    upper_arm: float = field(3.0, lo=0.001, hi=1e3)
    lower_arm: float = field(2.0, lo=0.001, hi=1e3)
    hand: float = field(0.6, lo=0.001, hi=1e3)
    thigh: float = field(75.0, lo=0.001, hi=1e3)
    lower_leg: float = field(75.0, lo=0.001, hi=1e3)


#: the per-region tables of :class:`SafetyConfig`: field name -> its dataclass
_REGION_TABLES = {
    "permissible_force_n": ForceTable,
    "spring_constant_n_per_mm": SpringTable,
    "effective_mass_kg": MassTable,
}


@dataclass(frozen=True)
class SafetyConfig:
    """Margins and ISO/TS 15066 parameters (``configs/safety/default.yaml``)."""

    safety_margin_m: float = field(0.05, lo=0.0, hi=10.0)
    self_collision_radius_m: float = field(0.03, lo=0.0, hi=1.0)
    ssm_human_speed_m_s: float = field(1.6, lo=0.0, hi=10.0)
    ssm_reaction_time_s: float = field(0.1, lo=0.0, hi=10.0)
    ssm_stopping_time_s: float = field(0.3, lo=0.0, hi=10.0)
    ssm_stopping_distance_factor: float = field(0.5, lo=0.0, hi=10.0)
    ssm_intrusion_m: float = field(0.0, lo=0.0, hi=5.0)
    ssm_human_uncertainty_m: float = field(0.02, lo=0.0, hi=5.0)
    ssm_robot_uncertainty_m: float = field(0.01, lo=0.0, hi=5.0)
    ssm_query_radius_m: float = field(1.5, lo=0.01, hi=20.0)
    #: a person counts as near the robot while the separation (robot to the nearest body part) is below this [m]
    near_person_m: float = field(0.5, lo=0.0, hi=20.0)
    transient_force_factor: float = field(2.0, lo=1.0, hi=100.0)
    permissible_force_n: ForceTable = dataclasses.field(default_factory=ForceTable)
    spring_constant_n_per_mm: SpringTable = dataclasses.field(default_factory=SpringTable)
    effective_mass_kg: MassTable = dataclasses.field(default_factory=MassTable)
    robot_payload_kg: float = field(0.0, lo=0.0, hi=1e3)

    def validate(self) -> None:
        if self.near_person_m > self.ssm_query_radius_m:
            raise ConfigError(
                f"key 'near_person_m' ({self.near_person_m}) must not exceed 'ssm_query_radius_m' "
                f"({self.ssm_query_radius_m}): separations beyond that radius are not resolved"
            )
        for name, table in _REGION_TABLES.items():
            if set(BODY_REGIONS) != {f.name for f in dataclasses.fields(table)}:
                raise ConfigError(f"the table {name} must list every body region")

    def robot_effective_mass_kg(self, moving_mass_kg: float = ur5.MOVING_MASS_KG) -> float:
        """m_R = M / 2 + m_L (ISO/TS 15066:2016 Annex A): half the total mass ``moving_mass_kg`` of the robot's
        moving parts plus the payload (tool and workpiece) [kg]."""
        return 0.5 * moving_mass_kg + self.robot_payload_kg

    def protective_separation_m(self, v_robot_toward_m_s: float) -> float:
        """S_p = v_h (T_r + T_s) + v_r T_r + S_s + C + Z_d + Z_r (ISO/TS 15066 eq. 1, constant speeds)."""
        v_r = max(v_robot_toward_m_s, 0.0)
        return (
            self.ssm_human_speed_m_s * (self.ssm_reaction_time_s + self.ssm_stopping_time_s)
            + v_r * self.ssm_reaction_time_s
            + self.ssm_stopping_distance_factor * v_r * self.ssm_stopping_time_s
            + self.ssm_intrusion_m
            + self.ssm_human_uncertainty_m
            + self.ssm_robot_uncertainty_m
        )

    def body_part(self, region: str, moving: bool) -> BodyPart:
        """A person's body part of ``region`` with this config's force limits (transient if it ``moving``), spring
        constant (converted to N/m) and effective mass."""
        return BodyPart(
            region,
            getattr(self.permissible_force_n, region),
            moving,
            self.transient_force_factor,
            spring_constant_n_per_m=1000.0 * getattr(self.spring_constant_n_per_mm, region),
            effective_mass_kg=getattr(self.effective_mass_kg, region),
        )


class Clearance(Protocol):
    """The nearest obstacle point of one robot link (e.g. ``avnsi_gym.sim.ClosestPoint``)."""

    link: int  #: the sim's link id
    obstacle: int  #: the sim's body id of the obstacle, -1 for none in range
    distance_m: float  #: signed; negative = penetration


@dataclass(slots=True)
class PersonProximity:
    """The robot point nearest to any part of a person, and how that point moves."""

    distance_m: float
    point_on_robot_m: np.ndarray
    point_on_person_m: np.ndarray
    robot_point_velocity_m_s: np.ndarray


@dataclass(slots=True)
class PersonContact:
    """One point where the robot penetrates a part of a person, and how the robot's point moves."""

    body: int  #: the sim's body id of the part
    point_on_robot_m: np.ndarray
    normal: np.ndarray  #: unit, from the part toward the robot (the robot's way out)
    robot_point_velocity_m_s: np.ndarray  #: over the tick


@dataclass(slots=True)
class ProximityReading:
    """What the sim reports for one tick's safety check."""

    clearances: Sequence[Clearance]  #: per moving link, from the proximal link to the distal one
    self_distance_m: float | None  #: nearest pair of links three or more apart; None: not checked
    person: PersonProximity | None  #: None: nobody within the SSM query radius
    contact_forces_n: Mapping[int, float] | None  #: summed normal force per obstacle body; None: not measured
    person_contacts: Sequence[PersonContact] = ()  #: the robot's contacts with parts of people


def approach_speed_m_s(person: PersonProximity) -> float:
    """Speed of the nearest robot point toward the person [m/s] (negative: moving away)."""
    n = person.point_on_person_m - person.point_on_robot_m
    n = n / max(math.sqrt(float(n @ n)), 1e-9)
    return float(person.robot_point_velocity_m_s @ n)


def contact_speed_m_s(contact: PersonContact) -> float:
    """Speed of the robot's contact point into the body part along the contact normal [m/s] (0: moving away)."""
    return max(-float(contact.robot_point_velocity_m_s @ contact.normal), 0.0)


_BY_DISTANCE = operator.attrgetter("distance_m")
#: ``ndarray.max()`` / ``.sum()`` of a 1-d array without their Python wrappers (every tick)
_max, _sum = np.maximum.reduce, np.add.reduce


@dataclass
class StepSafety:
    """What the monitor found on one tick."""

    min_clearance_m: float
    closest_link: int
    closest_obstacle: int
    in_collision: bool
    penetration_m: float
    self_collision: bool
    joint_limit_margin_rad: float
    ssm_separation_m: float
    ssm_required_m: float
    ssm_violation: bool
    max_force_ratio: float
    pfl_speed_ratio: float  #: fastest contact with a person over its permissible speed (ISO/TS 15066 PFL); 0: none
    cost: float

    def as_info(self) -> dict[str, Any]:
        return dict(self.__dict__)  # every field is a scalar: no deep copy needed


class SafetyMonitor:
    """Assesses each tick's safety and accumulates per-step safety and task figures into ``info["episode_safety"]``.

    Args:
        config: margins and ISO/TS 15066 parameters.
        dt_s: control period [s].
        link_ids: the sim's ids of the moving links, proximal first (reported as indices 0..5).
        joint_limit_rad: symmetric joint limit for the joint-limit margin.
        robot_moving_mass_kg: total mass of the robot's moving parts, for its effective mass in contacts [kg].
    """

    def __init__(
        self,
        config: SafetyConfig,
        dt_s: float,
        link_ids: Sequence[int] = tuple(range(ur5.N_JOINTS)),
        joint_limit_rad: float = ur5.JOINT_LIMIT_RAD,
        robot_moving_mass_kg: float = ur5.MOVING_MASS_KG,
    ):
        self.config = config
        self.dt_s = dt_s
        self.joint_limit_rad = joint_limit_rad
        self.robot_mass_kg = config.robot_effective_mass_kg(robot_moving_mass_kg)  #: m_R of ISO/TS 15066 [kg]
        self._link_index = {link: i for i, link in enumerate(link_ids)}
        self.reset()

    def reset(self, obstacle_ids: Sequence[int] = (), people: Mapping[int, BodyPart] | None = None) -> None:
        """Start an episode among these obstacles (sim body ids, reported by index; -1 for none) and people
        (body id -> :class:`BodyPart`, the parts whose contact forces and speeds count)."""
        self._obstacle_index = {body: i for i, body in enumerate(obstacle_ids)}
        self._people = dict(people or {})
        self._n = 0
        self._collision_events = 0
        self._contact_steps = 0
        self._was_in_contact = False
        self._collision_started = False
        self._min_clearance = np.inf
        self._below_margin_steps = 0
        self._ssm_steps = 0
        self._max_force_ratio = 0.0
        self._max_pfl_ratio = 0.0
        self._self_collision_steps = 0
        self._errors: list[float] = []
        self._near_errors: list[float] = []  #: the task errors of the ticks a person was near
        self._max_leak = 0.0
        self._effort = 0.0
        self._travel = 0.0
        self._left_image = False
        self._lost_steps = 0
        self._q_prev: np.ndarray | None = None
        self._shield_steps = 0
        self._stop_steps = 0

    @property
    def collision_started(self) -> bool:
        """The last recorded tick began a collision event (contact after a tick without)."""
        return self._collision_started

    def separation_m(self, person: PersonProximity | None) -> tuple[float, float]:
        """ISO/TS 15066 speed and separation monitoring: (separation, protective separation required) [m].

        Nobody within the SSM query radius: (that radius, 0).
        """
        if person is None:
            return self.config.ssm_query_radius_m, 0.0
        return person.distance_m, self.config.protective_separation_m(approach_speed_m_s(person))

    def force_ratio(self, contact_forces_n: Mapping[int, float]) -> float:
        """Largest contact force on a person over that body part's permissible force (0: none)."""
        ratio = 0.0
        for body, part in self._people.items():
            f = contact_forces_n.get(body, 0.0)
            if f > 0:
                ratio = max(ratio, part.force_ratio(f))
        return ratio

    def pfl_speed_ratio(self, contacts: Sequence[PersonContact]) -> float:
        """Largest contact speed into a person's body part over that part's permissible transient-contact speed
        (power and force limiting, ISO/TS 15066:2016 Annex A); 0 without contact."""
        ratio = 0.0
        for contact in contacts:
            part = self._people.get(contact.body)
            if part is not None:
                ratio = max(ratio, part.speed_ratio(contact_speed_m_s(contact), self.robot_mass_kg))
        return ratio

    def assess(self, reading: ProximityReading, q: np.ndarray) -> StepSafety:
        """This tick's safety from the sim's proximity reading and the joint angles ``q`` [rad]."""
        cfg = self.config
        best = min(reading.clearances, key=_BY_DISTANCE)
        min_clearance_m = best.distance_m
        in_collision = min_clearance_m < 0.0
        self_collision = reading.self_distance_m is not None and reading.self_distance_m < cfg.self_collision_radius_m
        margin = self.joint_limit_rad - float(_max(np.abs(q)))
        ssm_separation_m, ssm_required_m = self.separation_m(reading.person)
        violation = ssm_separation_m < ssm_required_m
        cost = 1.0 if (in_collision or self_collision or min_clearance_m < cfg.safety_margin_m) else 0.0
        forces = reading.contact_forces_n
        contacts = reading.person_contacts
        return StepSafety(
            float(min_clearance_m),
            self._link_index[best.link],  # 0..5 = shoulder .. wrist 3
            self._obstacle_index.get(best.obstacle, -1),  # index in the episode's obstacles, -1 = none
            bool(in_collision),
            float(max(-min_clearance_m, 0.0)),
            bool(self_collision),
            margin,
            float(ssm_separation_m),
            float(ssm_required_m),
            bool(violation),
            float(0.0 if forces is None else self.force_ratio(forces)),
            float(self.pfl_speed_ratio(contacts)) if contacts else 0.0,
            cost,
        )

    def record(
        self,
        s: StepSafety,
        task_error_px: float,
        null_space_leak: float,
        d_rad_s: np.ndarray,
        q: np.ndarray,
        feature_visible: bool,
        feature_in_image: bool = True,
        shield_scale: float = 1.0,
        protective_stop: bool = False,
    ) -> None:
        """Add one tick (its safety, task error, null-space leak, intent and joint angles) to the episode.

        ``feature_visible``: the sensor measured the feature; ``feature_in_image``: the feature's true projection
        lies in the image, in front of the camera (a marker that turned away is in the image but not visible).
        ``shield_scale``: the factor a safety shield scaled the tick's command by (1: not limited);
        ``protective_stop``: the shield stopped the robot."""
        self._n += 1
        self._shield_steps += int(shield_scale < 1.0)
        self._stop_steps += int(protective_stop)
        contact = s.in_collision
        self._collision_started = contact and not self._was_in_contact
        self._contact_steps += int(contact)
        self._collision_events += int(self._collision_started)
        self._was_in_contact = contact
        self._min_clearance = min(self._min_clearance, s.min_clearance_m)
        self._below_margin_steps += int(s.min_clearance_m < self.config.safety_margin_m)
        self._ssm_steps += int(s.ssm_violation)
        self._self_collision_steps += int(s.self_collision)
        self._max_force_ratio = max(self._max_force_ratio, s.max_force_ratio)
        self._max_pfl_ratio = max(self._max_pfl_ratio, s.pfl_speed_ratio)
        self._errors.append(float(task_error_px))
        if s.ssm_separation_m < self.config.near_person_m:
            self._near_errors.append(float(task_error_px))
        self._max_leak = max(self._max_leak, float(null_space_leak))
        self._effort += math.sqrt(float(d_rad_s @ d_rad_s)) * self.dt_s
        if self._q_prev is not None:
            self._travel += float(_sum(np.abs(q - self._q_prev)))
        self._q_prev = np.array(q, dtype=float)
        self._left_image = self._left_image or not feature_in_image
        self._lost_steps += int(not feature_visible)

    def summary(self, converged_px: float = 5.0) -> dict[str, Any]:
        """The episode summary (``info["episode_safety"]``).

        The vision task's cost of a safety shield: ``first_convergence_s``, the time of the first tick whose task
        error is below ``converged_px`` (None: never; ``converged`` says whether it was), the task error's RMS and
        maximum from that tick on (``task_error_rms_after_convergence_px``, ``task_error_max_after_convergence_px``;
        None if it never converged), and, over the ticks a person was near (separation below the safety config's
        ``near_person_m``), their time ``near_person_s`` and the task error's RMS ``task_error_rms_near_person_px``
        (None: nobody came near)."""
        errors = np.asarray(self._errors, dtype=float)
        e = errors if errors.size else np.zeros(1)
        below = np.flatnonzero(errors < converged_px)  # empty without a tick
        after = e[below[0] :] if below.size else None
        near = np.asarray(self._near_errors)
        return {
            "steps": self._n,
            "collision_count": self._collision_events,
            "contact_steps": self._contact_steps,
            "collided": self._collision_events > 0,
            "min_clearance_m": float(self._min_clearance) if np.isfinite(self._min_clearance) else None,
            "time_below_margin_s": self._below_margin_steps * self.dt_s,
            "ssm_violation_time_s": self._ssm_steps * self.dt_s,
            "self_collision_steps": self._self_collision_steps,
            "max_force_ratio": self._max_force_ratio,
            "unsafe_contact": self._max_pfl_ratio > 1.0,
            "max_pfl_speed_ratio": self._max_pfl_ratio,
            "task_error_rms_px": float(np.sqrt(np.mean(e**2))),
            "task_error_max_px": float(e.max()),
            "task_error_max_after_convergence_px": None if after is None else float(np.max(after)),
            "task_error_rms_after_convergence_px": None if after is None else float(np.sqrt(np.mean(after**2))),
            "converged": after is not None,
            "first_convergence_s": None if after is None else float((below[0] + 1) * self.dt_s),
            "near_person_s": near.size * self.dt_s,
            "task_error_rms_near_person_px": float(np.sqrt(np.mean(near**2))) if near.size else None,
            "max_null_space_leak_m_s": self._max_leak,
            "effort_rad": self._effort,
            "joint_travel_rad": self._travel,
            "marker_left_image": self._left_image,
            "feature_lost_s": self._lost_steps * self.dt_s,
            "shield_intervention_s": self._shield_steps * self.dt_s,
            "protective_stop_s": self._stop_steps * self.dt_s,
        }
