"""The oracle bound: which colliding episodes *any* null-space operator could have kept clear, in time.

The image task holds the flange point r(t); the operator's intent d only moves the arm along the self-motion
manifold of r, so (up to the controller's null-space leak) r(t) is the same for every operator and the `none`
operator (d = 0) reveals it. For every episode of a grid (scenarios resolved and episodes seeded exactly as
``avnsi-gym evaluate`` does: ``resolve_scenarios``, ``episode_seed(seed, unit.seed_key, i)``, so the labels line
up with evaluate's episodes one to one), ``run_bound`` replays `none`; if it collides, it searches a path from
*any* posture on the manifold of r at ``start_s`` (default 2.5 s, when the image task has converged: whatever an
operator did before) to the episode's end that keeps clear of the obstacles at their *true* future poses (each
obstacle's ``capsule_m(t)`` at the sample times: the scripted or drawn motion is known in advance, and turning
parts such as a co-worker's forearm are exact), with no joint faster than the speed limit. The search is the
``planner`` operator's (:func:`avnsi_gym.operators.planning.plan_null_space_path`: capsule arm model, 1500 flange
axes, 0.5 s steps), on margins from 0.06 m down to -0.1 m; the largest met is the episode's ``oracle_margin_m``.
The obstacles are sampled at the env's control ticks, the only times its collision rule (``min_clearance_m < 0``
after a step) looks at, so no clearance is kept for their motion between samples.

**The path is checked in the env's own geometry.** A path at margin >= 0 is replayed at every tick after
``start_s`` (its joint-space interpolation, against PyBullet's closest points of the moving links, as the env
measures ``min_clearance_m``): the episode is avoidable when that clearance stays >= 0 (``path_sim_clearance_m``).
When the capsule model finds no such path (it is more conservative than PyBullet's cylinders by up to a housing
radius), the search runs once more at margin 0 with PyBullet's clearance wherever the capsules overlap
(``geometry``: ``"capsule"`` or ``"pybullet"``, whichever found the path; None: no path).

**Speed limit.** The intent is bounded per joint, |d_i| <= d_max, and moves the arm by q_dot = N d / c_d with N an
orthogonal projector, so |q_dot|_inf <= |N d|_2 <= |d|_2 <= sqrt(6) d_max / c_d: the default limit (1.22 rad/s for
the reach env) admits every motion an operator can command, and more. ``speed_factor=1`` gives d_max / c_d.

**Labels** (per episode): ``none_collided``; ``first_contact_s`` of `none`; ``assessed`` (False when `none`'s first
contact is before ``start_s``: the search cannot address it; such an episode is neither avoidable nor not);
``avoidable`` (True when `none` does not collide or a checked path exists, None when not assessed); ``geometry``;
``oracle_margin_m`` (the capsule model's best margin, None when `none` does not collide or there is no path even at
-0.1 m); ``path_clearance_m`` (that path's, capsule model), ``path_sim_clearance_m`` (the avoiding path's, checked
at every tick), ``r_drift_m`` (how far r moves after ``start_s``: the manifold searched is r's at the start),
``speed_limit_rad_s`` and ``time_s`` (the episode's wall time).

**What it shows, and what not.** An avoidable episode has a path that the env's own collision rule finds clear at
every tick (r held at its ``start_s`` point; ``r_drift_m`` says how far the image task's r moves after it). An
episode without one is *not proven* unavoidable: the manifold is sampled (1500 flange axes, waypoints every
``step_s``, linear motion between them); the summary also lists the episodes without a path even with
``TOLERANCE_M`` (0.02 m) of overlap. The labels make the benchmark's regret: an operator's collision rate on the
avoidable episodes, and the ``oracle`` row of ``evaluate``'s summary.

**Cache.** One JSON file per episode under ``$AVNSI_GYM_CACHE`` (default ``~/.cache/avnsi-gym/bound``), named by
the sha256 of what the label depends on (:mod:`~avnsi_gym.experiments.bound.cache`); a rerun reads every label and
searches nothing; a corrupt file warns and is recomputed. The parts: ``search`` (the replay, the oracle tracks,
one episode's label), ``cache``, ``runner`` (``run_bound``: jobs, executor, bound.json / bound.csv).
"""

from avnsi_gym.experiments.bound.cache import (
    BOUND_VERSION,
    CACHE_ENV,
    BoundCacheWarning,
    LabelCache,
    default_cache_dir,
    key_of,
    label_identity,
)
from avnsi_gym.experiments.bound.runner import (
    FILES,
    BoundJob,
    cached_labels,
    compute_labels,
    format_summary,
    grid_jobs,
    run_bound,
)
from avnsi_gym.experiments.bound.search import (
    MARGINS_M,
    TOLERANCE_M,
    BoundSettings,
    label_episode,
    oracle_tracks,
    replay_none,
)

__all__ = [
    "BOUND_VERSION",
    "CACHE_ENV",
    "FILES",
    "MARGINS_M",
    "TOLERANCE_M",
    "BoundCacheWarning",
    "BoundJob",
    "BoundSettings",
    "LabelCache",
    "cached_labels",
    "compute_labels",
    "default_cache_dir",
    "format_summary",
    "grid_jobs",
    "key_of",
    "label_episode",
    "label_identity",
    "oracle_tracks",
    "replay_none",
    "run_bound",
]
