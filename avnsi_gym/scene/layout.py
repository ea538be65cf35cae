"""The scene of one episode in a ``BulletWorld``: the drawn layout and start pose (re-drawn while a random
layout starts inside the safety margin), the obstacle bodies, their scripted motion, people vs objects.

It talks to the sim through public ``BulletWorld`` methods only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from avnsi_gym.safety.body import BodyPart
from avnsi_gym.safety.monitor import SafetyConfig
from avnsi_gym.scene.scenarios import ObstacleInstance, ObstacleSpec, ScenarioSpec, draw_layout

if TYPE_CHECKING:
    from avnsi_gym.sim import BulletWorld

#: a random layout is drawn at most this many times before the reset gives up
MAX_LAYOUT_DRAWS = 100
_NO_VELOCITIES: Mapping[int, np.ndarray] = MappingProxyType({})


class Scene:
    """The obstacles of the current episode of ``scenario`` (``split`` for its random draws) in ``world``.

    ``safety`` gives the start margin a layout must keep from the robot and the force limits of the
    people's body parts (every human obstacle carries its :class:`~avnsi_gym.safety.body.BodyPart`).
    """

    def __init__(self, world: BulletWorld, scenario: ScenarioSpec, split: str, safety: SafetyConfig):
        self.world = world
        self.scenario = scenario
        self.split = split
        self.safety = safety
        self.obstacles: list[ObstacleInstance] = []  #: in layout order; ``body_ids`` index them
        self.humans: list[ObstacleInstance] = []  #: the parts of people (those with a body region)
        self.moving: list[ObstacleInstance] = []  #: the scripted ones
        self.body_ids: list[int] = []
        self.human_ids: list[int] = []
        self.object_ids: list[int] = []
        margin = safety.safety_margin_m
        if scenario.clutter is not None:
            margin = max(margin, scenario.clutter.min_start_clearance_m)
        self.start_margin_m = margin  #: no robot link may start this close to an obstacle [m]

    @property
    def randomised(self) -> bool:
        """Whether a reset draws the layout or the start pose at random (and may re-draw it)."""
        spec = self.scenario
        return spec.clutter is not None or spec.sweep is not None or spec.q_start_low_rad is not None

    @property
    def people(self) -> dict[int, BodyPart]:
        """Body id -> body part, for every part of a person in the scene."""
        return {o.body_id: o.body_part for o in self.humans}

    def reset(self, rng: np.random.Generator, q_default_rad: np.ndarray, user_q: bool) -> None:
        """Draw this episode's layout and start pose (the scenario's, or ``q_default_rad`` if it has none or
        ``user_q``); re-draw random layouts that start inside :attr:`start_margin_m`."""
        margin = self.start_margin_m
        for _ in range(MAX_LAYOUT_DRAWS):
            specs, q_scenario = draw_layout(self.scenario, rng, self.split)
            self.world.set_q(q_default_rad if (user_q or q_scenario is None) else q_scenario)
            self.build(specs)
            pts = self.world.closest_points(margin + 1e-9) if specs else []
            if not pts:
                return
            if not self.randomised:
                link, body, dist = min(pts, key=lambda p: p.distance_m)[:3]
                name = self.obstacles[self.body_ids.index(body)].spec.name
                raise ValueError(
                    f"scenario {self.scenario.name!r} starts inside the safety margin ({margin} m): obstacle "
                    f"{name!r} is {dist:.3f} m from link {link}"
                )
        raise RuntimeError(f"scenario {self.scenario.name!r}: no layout clear of the robot in {MAX_LAYOUT_DRAWS} draws")

    def build(self, specs: Sequence[ObstacleSpec]) -> None:
        """Replace the world's obstacles by bodies of ``specs``, scripted ones where they are at t = 0."""
        world = self.world
        world.clear_obstacles()
        self.obstacles = []
        for o in specs:
            body = world.add_obstacle_spec(o)
            part = self.safety.body_part(o.body_region, o.motion is not None) if o.body_region else None
            inst = ObstacleInstance(o, body, part)
            if inst.moving:
                world.move_obstacle(body, inst.position(0.0))
            self.obstacles.append(inst)
        self.body_ids = [o.body_id for o in self.obstacles]
        self.humans = [o for o in self.obstacles if o.body_part is not None]
        self.human_ids = [o.body_id for o in self.humans]
        self.object_ids = [o.body_id for o in self.obstacles if o.body_part is None]
        self.moving = [o for o in self.obstacles if o.moving]

    def move_obstacles(self, t_s: float) -> None:
        """Put the scripted obstacles where they are at ``t_s`` (with their velocity, for the contact solver)."""
        world = self.world
        for o in self.moving:
            world.move_obstacle(o.body_id, o.position(t_s), o.velocity(t_s))

    def velocities_m_s(self, t_s: float) -> Mapping[int, np.ndarray]:
        """Body id -> velocity at ``t_s`` [m/s] of each scripted obstacle (empty without any)."""
        if not self.moving:
            return _NO_VELOCITIES
        return {o.body_id: o.velocity(t_s) for o in self.moving}
