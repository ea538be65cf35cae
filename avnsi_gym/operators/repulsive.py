"""``repulsive``: the potential-field baseline surrogate for the human operator.

For each moving link within ``influence_m`` of an obstacle, a Cartesian push away from the obstacle's
closest point (``push_speed_m_s ((rho0 - rho)/rho0)^2`` along the normal from the obstacle to the link),
mapped to an intent with the task-priority inverse ``(J_l N)^+`` of that link's point Jacobian (N the
image task's null-space projector, so the push is the part of the wanted motion the null space allows
and never opposes it); the links' intents are summed and the whole vector is scaled to the action bounds.
Links three or more apart in the chain repel each other the same way within ``self_influence_m``.
The arm is pulled back toward a nominal posture, fading in as the pushes fade out, and the intent
is smoothed by a first-order filter (a human does not chatter).

**Anticipation of moving obstacles** (``anticipation_s > 0``): a scripted moving obstacle (a sweeping
forearm) is extrapolated at its current velocity to ``anticipation_samples`` times up to
``anticipation_s`` ahead; for each link, the nearest of those predicted positions (within
``anticipation_influence_m``) pushes the link away from it with the same quadratic profile
(``anticipation_push_speed_m_s`` at contact), through the same ``(J_l N)^+``. Only links the obstacle
is approaching are pushed (a predicted distance below the link's present distance to that obstacle): a
receding or a static obstacle adds nothing, so scenes without moving obstacles get exactly the static
field. The predicted normals point away from the obstacle's path, so the link dodges out of the path
instead of trying to outrun the obstacle along it (which the null space rarely allows: the image task
fixes the flange point r). The queries place the scripted obstacle's body at the predicted positions
(``BulletWorld.move_obstacle``) and put it back at its present position and velocity before ``act``
returns; the env re-places scripted obstacles at every step anyway.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from avnsi_gym.config import ConfigError, field, load_config
from avnsi_gym.control.linalg import damped_pinv, jacobian_terms, saturate
from avnsi_gym.operators.base import register_operator
from avnsi_gym.robot import ur5


@dataclass(frozen=True)
class RepulsiveConfig:
    """Gains of the potential field (``configs/operators/repulsive.yaml``)."""

    influence_m: float = field(0.25, lo=1e-3, hi=5.0)
    push_speed_m_s: float = field(0.4, lo=0.0, hi=10.0)
    pinv_damping_m: float = field(0.02, lo=0.0, hi=1.0)
    nominal: str = "converged"
    nominal_error_px: float = field(5.0, lo=0.0, hi=1e4)
    nominal_gain_1_s: float = field(0.5, lo=0.0, hi=100.0)
    #: time constant of a first-order filter on the intent [s] (removes chatter between pushes); 0 = off
    filter_tau_s: float = field(0.2, lo=0.0, hi=100.0)
    #: links three or more apart in the chain push each other away within this distance [m]; 0 = off
    self_influence_m: float = field(0.08, lo=0.0, hi=1.0)
    #: look-ahead for moving obstacles [s]: their positions are extrapolated this far at their present velocity;
    #: 0 = off (the static field alone)
    anticipation_s: float = field(3.0, lo=0.0, hi=30.0)
    #: predicted positions sampled evenly in (0, anticipation_s]
    anticipation_samples: int = field(6, lo=1, hi=50)
    #: distance to a predicted obstacle position at which a link starts to be pushed [m]
    anticipation_influence_m: float = field(0.3, lo=1e-3, hi=5.0)
    #: push at (predicted) contact [m/s]
    anticipation_push_speed_m_s: float = field(0.6, lo=0.0, hi=10.0)

    def validate(self) -> None:
        if self.nominal not in ("converged", "start"):
            raise ConfigError(f"key 'nominal' must be 'converged' or 'start', got {self.nominal!r}")


def approach_pushes(current: dict[int, Any], predicted: list[dict[int, Any]]) -> dict[int, Any]:
    """Per link, the nearest predicted pair that is nearer than the link's present one to the same obstacle.

    ``current`` maps a link to its present closest pair with the obstacle (absent: out of range), ``predicted``
    holds one such map per predicted obstacle position; pairs have ``distance_m``. A link the obstacle
    recedes from (every predicted pair at least as far as the present one) gets nothing.
    """
    out: dict[int, Any] = {}
    for pairs in predicted:
        for link, sp in pairs.items():
            now = current.get(link)
            if now is not None and sp.distance_m >= now.distance_m:
                continue
            if link not in out or sp.distance_m < out[link].distance_m:
                out[link] = sp
    return out


def push_speed(distance_m: float, influence_m: float, speed_m_s: float) -> float:
    """Quadratic potential-field speed: 0 at the influence distance, ``speed_m_s`` at contact and inside."""
    if distance_m >= influence_m:
        return 0.0
    x = (influence_m - max(distance_m, 0.0)) / influence_m
    return speed_m_s * x * x


@register_operator("repulsive")
class RepulsiveOperator:
    """Potential-field operator; ``config`` is a preset name, YAML path or mapping, ``overrides`` a mapping."""

    def __init__(self, env: Any, config: Any = "repulsive", overrides: dict | None = None):
        self.env = env.unwrapped
        self.config = load_config(RepulsiveConfig, "operators", config, overrides)
        if self.config.influence_m > self.env.config.clearance_query_radius_m:
            raise ValueError(
                f"influence_m ({self.config.influence_m} m) exceeds the env's clearance query radius "
                f"({self.env.config.clearance_query_radius_m} m): the operator would not see obstacles that far"
            )
        self.d_max_rad_s = float(self.env.d_max_rad_s)
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        self.q_nominal: np.ndarray | None = None
        self._d_filtered = np.zeros(ur5.N_JOINTS)

    def update_nominal(self, info: dict[str, Any]) -> None:
        """Take the nominal posture (the pull-back's target) once: at the first tick, or when |e| first drops below
        ``nominal_error_px`` (``nominal: converged``)."""
        cfg = self.config
        if self.q_nominal is None and (cfg.nominal == "start" or info["task_error_px"] < cfg.nominal_error_px):
            self.q_nominal = np.array(info["q"], dtype=float)

    def set_filter_state(self, d_rad_s: np.ndarray) -> None:
        """Make ``d_rad_s`` the intent filter's present output (a caller that drove the arm itself hands back)."""
        self._d_filtered = np.array(d_rad_s, dtype=float)

    def _nearest_per_link(self, body: int, radius_m: float) -> dict[int, Any]:
        """The body's nearest point to each link within ``radius_m`` (links farther away are absent)."""
        world = self.env.world
        nearest = world.link_clearances(radius_m, world.closest_points(radius_m, [body]))
        return {cp.link: cp for cp in nearest if cp.obstacle >= 0}

    def anticipated_pairs(self) -> list[Any]:
        """The links' closest pairs with predicted positions of approaching moving obstacles (see the module doc)."""
        cfg = self.config
        if cfg.anticipation_s <= 0.0:
            return []
        env, world = self.env, self.env.world
        t = env.t_s
        radius = cfg.anticipation_influence_m
        out: list[Any] = []
        for o in env.obstacles:
            if not o.moving:
                continue
            v = o.velocity(t)
            if float(v @ v) <= 0.0:
                continue
            p = o.position(t)
            try:
                current = self._nearest_per_link(o.body_id, radius)
                predicted = []
                for k in range(1, cfg.anticipation_samples + 1):
                    world.move_obstacle(o.body_id, p + v * (cfg.anticipation_s * k / cfg.anticipation_samples), v)
                    predicted.append(self._nearest_per_link(o.body_id, radius))
            finally:
                world.move_obstacle(o.body_id, p, v)  # back where the env put it
            out.extend(approach_pushes(current, predicted).values())
        return out

    def intent_rad_s(self, info: dict[str, Any]) -> np.ndarray:
        cfg, world = self.config, self.env.world
        q = np.asarray(info["q"], dtype=float)
        self.update_nominal(info)
        N = jacobian_terms(world.marker_jacobian(), 0.0, 0.0).N
        d = np.zeros(ur5.N_JOINTS)
        proximity = 0.0  # largest push relative to push_speed_m_s: 0 (nothing near) .. 1 (contact)
        # each link's nearest obstacle point within the env's query radius, then approaching moving obstacles
        # where they will be: each pushes its link away along its normal
        pushes = [(cp, cfg.influence_m, cfg.push_speed_m_s) for cp in self.env.clearances if cp.obstacle >= 0]
        ahead = (cfg.anticipation_influence_m, cfg.anticipation_push_speed_m_s)
        pushes += [(sp, *ahead) for sp in self.anticipated_pairs()]
        for cp, influence_m, speed_m_s in pushes:
            v = push_speed(cp.distance_m, influence_m, speed_m_s)
            if v <= 0.0:
                continue
            proximity = max(proximity, v / max(speed_m_s, 1e-12))
            J = world.link_point_jacobian(cp.link, cp.point_on_link_m)
            d += damped_pinv(J @ N, cfg.pinv_damping_m) @ (v * cp.normal)
        if cfg.self_influence_m > 0:  # the distal link of a close pair is pushed away from the proximal one
            for sp in world.self_pairs(cfg.self_influence_m):
                v = push_speed(sp.distance_m, cfg.self_influence_m, cfg.push_speed_m_s)
                if v > 0.0:
                    proximity = max(proximity, v / max(cfg.push_speed_m_s, 1e-12))
                    # both links move with the shared joints: push along their relative Jacobian
                    J_rel = world.link_point_jacobian(sp.link, sp.point_on_link_m) - world.link_point_jacobian(
                        sp.obstacle, sp.point_on_obstacle_m
                    )
                    d += damped_pinv(J_rel @ N, cfg.pinv_damping_m) @ (v * sp.normal)
        if self.q_nominal is not None:  # the pull-back fades in as the pushes fade out
            d += (1.0 - min(proximity, 1.0)) * cfg.nominal_gain_1_s * (self.q_nominal - q)
        if cfg.filter_tau_s > 0:
            alpha = 1.0 - np.exp(-self.env.dt_s / cfg.filter_tau_s)
            self._d_filtered = self._d_filtered + alpha * (d - self._d_filtered)
            return self._d_filtered.copy()
        return d

    def act(self, obs, info) -> np.ndarray:
        a, _, _ = saturate(self.intent_rad_s(info) / self.d_max_rad_s, 1.0)
        return a.astype(np.float32)
