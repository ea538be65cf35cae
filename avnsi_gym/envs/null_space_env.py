"""The gymnasium env: the adaptive vision term always runs; the action is the human intent d.

Composition per control tick: operator action -> validated, scaled to ``d`` [rad/s] ->
controller (measured ``x`` from the camera, ``r`` and ``J`` from the sim) -> ``u = u_T + u_N``,
saturated -> sim advances one control period -> clearances -> observation, reward, info.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avnsi_gym.config import ConfigError, field, load_config
from avnsi_gym.control import AdaptiveVisionController, ControllerConfig
from avnsi_gym.envs.tasks import CircleTask, SetpointTask
from avnsi_gym.robot import ur5
from avnsi_gym.safety.monitor import SafetyConfig, SafetyMonitor
from avnsi_gym.scene.scenarios import ObstacleInstance, ScenarioSpec, draw_layout, load_scenario
from avnsi_gym.sensing.camera import CameraConfig, PinholeCamera, sample_camera, sample_initial_estimates
from avnsi_gym.sim import BulletWorld

SIM_MODES = ("kinematic", "dynamic")
CAMERA_MODES = ("analytic", "rendered")
RENDER_VIEWS = ("third_person", "camera", "both")
MAX_LAYOUT_DRAWS = 100


class _CameraCache(NamedTuple):
    """The true camera's per-episode constants that a tick reads (``PinholeCamera`` recomputes them)."""

    P3: np.ndarray  #: K R (3x3)
    p4: np.ndarray  #: K t (3)
    position_m: np.ndarray
    width_px: float
    height_px: float
    cu: float  #: image centre c [px]
    cv: float

    @classmethod
    def of(cls, cam: PinholeCamera) -> _CameraCache:
        P = cam.P
        w, h = float(cam.width_px), float(cam.height_px)
        return cls(P[:, :3].copy(), P[:, 3].copy(), cam.position_m, w, h, 0.5 * w, 0.5 * h)

    def inside(self, u_px: float, v_px: float) -> bool:
        """``PinholeCamera.in_image`` (margin 0) on two floats."""
        return 0.0 <= u_px <= self.width_px and 0.0 <= v_px <= self.height_px


OBS_IMAGE_BOUND = 5.0  # normalised image quantities are clipped to +- this (5000 px)


@dataclass(frozen=True)
class RewardConfig:
    """reward = -(w_task |e|/100px + w_effort mean(a^2) + w_clearance sum_links shortfall/margin + w_collision)."""

    w_task: float = field(1.0, lo=0.0, hi=1e6)
    w_effort: float = field(0.05, lo=0.0, hi=1e6)
    w_clearance: float = field(1.0, lo=0.0, hi=1e6)
    w_collision: float = field(10.0, lo=0.0, hi=1e6)


@dataclass(frozen=True)
class EnvConfig:
    """Task, timing, start pose and reward of one env ID (``configs/env/*.yaml``)."""

    task: str = "setpoint"
    #: setpoint, or circle centre [px]
    target_px: list[float] = field([720.0, 540.0], lo=-1e5, hi=1e5, length=2)
    circle_radius_px: float = field(100.0, lo=0.0, hi=1e5)
    circle_period_s: float = field(30.0, lo=1e-3, hi=1e6)
    circle_t0_s: float = field(0.0, lo=0.0, hi=1e6)
    #: controller preset name or YAML path
    controller: str = "default"
    control_hz: float = field(30.0, lo=1.0, hi=10000.0)
    #: |action| = 1 maps to this intent per joint [rad/s]
    d_max_rad_s: float = field(0.5, lo=1e-6, hi=100.0)
    q_start_rad: list[float] = field([0.0, -1.2, 1.5, -1.9, -np.pi / 2, 0.0], lo=-2 * np.pi, hi=2 * np.pi, length=6)
    #: start pose with camera_mode="rendered" (the tool-down start hides the flange's marker from cameras above)
    rendered_q_start_rad: list[float] = field(
        [0.0, -1.2, 1.5, -1.9, np.pi / 2, 0.0], lo=-2 * np.pi, hi=2 * np.pi, length=6
    )
    #: the sampled camera is aimed at this reachable point [m]
    target_point_m: list[float] = field([-0.45, 0.35, 0.45], lo=-10.0, hi=10.0, length=3)
    clearance_query_radius_m: float = field(0.3, lo=1e-3, hi=10.0)
    reward: RewardConfig = dataclasses.field(default_factory=RewardConfig)

    def validate(self) -> None:
        if self.task not in ("setpoint", "circle"):
            raise ConfigError(f"key 'task' must be 'setpoint' or 'circle', got {self.task!r}")


def _choice(name: str, value: Any, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; available: {', '.join(allowed)}")
    return value


class NullSpaceEnv(gym.Env):
    """UR5 + uncalibrated camera + the paper's adaptive controller; action = human intent ``d``.

    Args:
        env_config: preset of ``configs/env`` (``"reach"``, ``"track"``), YAML path, mapping or EnvConfig.
        controller: preset of ``configs/controller``, YAML path or mapping (default: the env config's).
        controller_overrides: mapping merged on top of the controller config (e.g. ``{"K_p": [5, 5]}``).
        camera: preset of ``configs/camera``, YAML path or mapping for drawing cameras.
        adaptation: ``False`` runs the ablation (L_z = L_k = 0); ``None`` keeps the config's.
        fixed_camera: use this :class:`PinholeCamera` at every reset instead of drawing one.
        sim_mode: ``"kinematic"`` (q integrated exactly, collisions by distance queries) or
            ``"dynamic"`` (torque-limited velocity motors, gravity, real contacts, ``physics_substeps``
            physics steps per control tick).
        camera_mode: ``"analytic"`` projection of the feature point, or ``"rendered"``: an ArUco plate at the
            flange rendered by PyBullet from the true camera and detected with OpenCV, with faults
            (``sensor``: preset of ``configs/sensor``, YAML path or mapping).
        render_view: for ``render_mode="rgb_array"``: ``"third_person"``, ``"camera"`` (the camera's view
            with the detected corners, the feature and the target) or ``"both"`` side by side.
        scenario: a shipped scenario name (``configs/scenarios``) or a path to a scenario YAML.
        scenario_split: ``"train"`` or ``"heldout"`` for randomised layouts (default: the scenario's).
        safety: preset of ``configs/safety``, YAML path or mapping (margin, ISO/TS 15066 parameters).
        max_episode_steps: the env truncates itself here and fills ``info["episode_safety"]``.
        render_mode: ``"rgb_array"`` (third-person view) or ``"human"`` (PyBullet GUI).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}

    def __init__(
        self,
        env_config: str | Mapping[str, Any] | EnvConfig = "reach",
        controller: str | Mapping[str, Any] | ControllerConfig | None = None,
        controller_overrides: Mapping[str, Any] | None = None,
        camera: str | Mapping[str, Any] | CameraConfig | None = None,
        adaptation: bool | None = None,
        fixed_camera: PinholeCamera | None = None,
        sim_mode: str = "kinematic",
        camera_mode: str = "analytic",
        sensor: Any = None,
        render_view: str = "third_person",
        scenario: str | Mapping[str, Any] | ScenarioSpec = "empty",
        scenario_split: str | None = None,
        safety: str | Mapping[str, Any] | SafetyConfig | None = None,
        physics_substeps: int = 8,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
    ):
        # what pickle / deepcopy carry: the construction arguments, never the PyBullet client
        self._init_kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        super().__init__()
        self.config = load_config(EnvConfig, "env", env_config)
        if controller_overrides is not None and not isinstance(controller_overrides, Mapping):
            raise ConfigError(
                f"controller_overrides must be a mapping of controller keys, got {controller_overrides!r}"
            )
        ctl_overrides = dict(controller_overrides or {})
        if adaptation is not None:
            if not isinstance(adaptation, bool):
                raise ValueError(f"adaptation must be True, False or None, got {adaptation!r}")
            ctl_overrides["adaptation"] = adaptation
        self.controller_config = load_config(
            ControllerConfig,
            "controller",
            controller if controller is not None else self.config.controller,
            ctl_overrides,
        )
        kp_max = 0.5 * self.config.control_hz  # K_p dt <= 0.5; beyond, some cameras end in a saturated limit cycle
        if max(self.controller_config.K_p) > kp_max:
            raise ConfigError(
                f"controller config: key 'K_p' = {self.controller_config.K_p} is out of range at control_hz = "
                f"{self.config.control_hz}; allowed [0, {kp_max:g}] (K_p dt <= 0.5)"
            )
        self.camera_config = load_config(CameraConfig, "camera", camera)
        self.sim_mode = _choice("sim_mode", sim_mode, SIM_MODES)
        self.camera_mode = _choice("camera_mode", camera_mode, CAMERA_MODES)
        self.render_view = _choice("render_view", render_view, RENDER_VIEWS)
        self.sensor_config = None
        if camera_mode == "rendered":
            from avnsi_gym.sensing.render import SensorConfig

            self.sensor_config = load_config(SensorConfig, "sensor", sensor)
        elif sensor is not None:
            raise ValueError("sensor= configures camera_mode='rendered'; it has no effect with the analytic camera")
        self.scenario: ScenarioSpec = load_scenario(scenario)
        if scenario_split is not None:
            _choice("scenario_split", scenario_split, ("train", "heldout"))
        self.scenario_split = scenario_split or self.scenario.split
        self.safety_config = load_config(SafetyConfig, "safety", safety)
        if not isinstance(physics_substeps, int) or isinstance(physics_substeps, bool) or physics_substeps < 1:
            raise ValueError(f"physics_substeps must be a positive integer, got {physics_substeps!r}")
        self.physics_substeps = physics_substeps
        if max_episode_steps is not None and (
            not isinstance(max_episode_steps, int) or isinstance(max_episode_steps, bool) or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}")
        self.max_episode_steps = max_episode_steps
        if render_mode is not None:
            _choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self.render_mode = render_mode
        if fixed_camera is not None and not isinstance(fixed_camera, PinholeCamera):
            raise ValueError("fixed_camera must be a PinholeCamera")
        self._fixed_camera = fixed_camera

        cfg = self.config
        self.dt_s = 1.0 / cfg.control_hz
        self.d_max_rad_s = cfg.d_max_rad_s
        if cfg.task == "setpoint":
            self.task = SetpointTask(tuple(cfg.target_px))
        else:
            self.task = CircleTask(tuple(cfg.target_px), cfg.circle_radius_px, cfg.circle_period_s, cfg.circle_t0_s)
        self.world = BulletWorld(gui=render_mode == "human")
        if self.sim_mode == "dynamic":
            self.world.configure_dynamics(self.dt_s / physics_substeps)
        self.safety_monitor = SafetyMonitor(self.safety_config, self.dt_s)
        self.sensor = None
        self._plate = None
        if self.camera_mode == "rendered":
            from avnsi_gym.sensing.render import MarkerPlate

            self._plate = MarkerPlate.attach(self.world.client, self.world.robot_id, self.world.marker_link)
        self.obstacles: list[ObstacleInstance] = []
        self._obstacle_index: dict[int, int] = {}
        self._link_index = {link: i for i, link in enumerate(self.world.link_ids)}
        self._moving: list[ObstacleInstance] = []
        self._obs_zero_velocity = np.zeros((ur5.N_JOINTS, 3), dtype=np.float32)
        self._q_start = np.asarray(cfg.rendered_q_start_rad if camera_mode == "rendered" else cfg.q_start_rad)
        self._scale_px = self.controller_config.image_scale_px
        n_links = ur5.N_JOINTS
        R = cfg.clearance_query_radius_m
        b = OBS_IMAGE_BOUND
        self.action_space = spaces.Box(-1.0, 1.0, (ur5.N_JOINTS,), np.float32)
        self.observation_space = spaces.Dict(
            {
                "q": spaces.Box(-2 * np.pi, 2 * np.pi, (ur5.N_JOINTS,), np.float32),
                "image_error": spaces.Box(-b, b, (2,), np.float32),
                "feature": spaces.Box(-b, b, (2,), np.float32),
                "target": spaces.Box(-b, b, (2,), np.float32),
                "link_obstacle_vector_m": spaces.Box(-R, R, (n_links, 3), np.float32),
                "link_obstacle_distance_m": spaces.Box(-R, R, (n_links,), np.float32),
                "obstacle_velocity_m_s": spaces.Box(-5.0, 5.0, (n_links, 3), np.float32),
            }
        )
        self.true_camera: PinholeCamera | None = None
        self.controller: AdaptiveVisionController | None = None
        self._t_s = 0.0
        self._step = 0

    # -- introspection ---------------------------------------------------------------
    def feature_position_m(self) -> np.ndarray:
        """The marker point r in the world frame, read from PyBullet [m]."""
        return self.world.marker_position_m()

    @property
    def t_s(self) -> float:
        return self._t_s

    @property
    def clearances(self) -> list:
        """This tick's nearest obstacle point per moving link (``avnsi_gym.sim.ClosestPoint``, PyBullet link ids)."""
        return list(self._clearances)

    # -- gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if options is not None and not isinstance(options, Mapping):
            raise ValueError(f"reset options must be a mapping such as {{'q_start_rad': [...]}}, got {options!r}")
        options = dict(options or {})
        user_q = "q_start_rad" in options
        raw_q = options.pop("q_start_rad", self._q_start)
        try:
            q0 = np.asarray(raw_q, dtype=float)
        except (TypeError, ValueError):
            q0 = np.full(ur5.N_JOINTS, np.nan)
        lim = ur5.JOINT_LIMIT_RAD
        if q0.shape != (ur5.N_JOINTS,) or not np.all(np.isfinite(q0)) or np.any(np.abs(q0) > lim):
            raise ValueError(
                f"options['q_start_rad'] must be 6 finite joint angles in [-{lim}, {lim}] rad, got {raw_q!r}"
            )
        if options:
            raise ValueError(f"unknown reset option(s): {', '.join(sorted(options))}; known: q_start_rad")
        rng = self.np_random
        self._place_layout(rng, q0, user_q)
        r0 = self.world.marker_position_m()
        if self._fixed_camera is not None:
            cam = self._fixed_camera
        else:
            cam = sample_camera(rng, self.camera_config, np.asarray(self.config.target_point_m), r0)
        self.true_camera = cam
        self._cam = _CameraCache.of(cam)
        ccfg = self.controller_config
        tz0, tk0 = sample_initial_estimates(rng, cam, self.camera_config, ccfg.image_scale_px, ccfg.n_k)
        if self.camera_mode == "rendered":
            from avnsi_gym.sensing.render import RenderedFeatureSensor

            if self.sensor is None:
                self.sensor = RenderedFeatureSensor(self.world.client, cam, self.sensor_config, rng, plate=self._plate)
            self.sensor.reset(camera=cam, rng=rng)
        self._sensor_info: dict[str, Any] = {}
        self.controller = AdaptiveVisionController(ccfg, self.dt_s, cam.center_px)
        self.controller.reset(tz0, tk0)
        self._theta_z_true = cam.theta_z(ccfg.image_scale_px)
        self._theta_k_true = cam.theta_k(ccfg.image_scale_px, ccfg.n_k)
        self._t_s = 0.0
        self._step = 0
        self._last_out = None
        self._last_d = np.zeros(ur5.N_JOINTS)
        self._last_clip = False
        self.safety_monitor.reset()
        self._measure(joint_limit_clipped=False)
        obs = self._observation()
        return obs, self._info(reward_terms=None)

    def _place_layout(self, rng: np.random.Generator, q_default: np.ndarray, user_q: bool) -> None:
        """Build this episode's obstacles; re-draw random layouts that start inside the safety margin."""
        spec = self.scenario
        randomised = spec.clutter is not None or spec.sweep is not None or spec.q_start_low_rad is not None
        margin = self.safety_config.safety_margin_m
        if spec.clutter is not None:
            margin = max(margin, spec.clutter.min_start_clearance_m)
        for _ in range(MAX_LAYOUT_DRAWS):
            self.world.clear_obstacles()
            specs, q_sc = draw_layout(spec, rng, self.scenario_split)
            q0 = q_default if (user_q or q_sc is None) else q_sc
            self.world.set_q(q0)
            self.obstacles = []
            self._obstacle_index = {}
            for o in specs:
                body = self.world.add_obstacle_spec(o)
                inst = ObstacleInstance(o, body)
                self._obstacle_index[body] = len(self.obstacles)
                if inst.moving:
                    self.world.move_obstacle(body, inst.position(0.0))
                self.obstacles.append(inst)
            pts = self.world.closest_points(margin + 1e-9) if specs else []
            if not pts:
                self._humans = [o for o in self.obstacles if o.spec.body_region]
                self._human_ids = [o.body_id for o in self._humans]
                self._object_ids = [o.body_id for o in self.obstacles if not o.spec.body_region]
                self._moving = [o for o in self.obstacles if o.moving]
                return
            if not randomised:
                link, body, dist = min(pts, key=lambda p: p.distance_m)[:3]
                name = next(o.spec.name for o in self.obstacles if o.body_id == body)
                raise ValueError(
                    f"scenario {spec.name!r} starts inside the safety margin ({margin} m): obstacle {name!r} is "
                    f"{dist:.3f} m from link {link}"
                )
        raise RuntimeError(f"scenario {spec.name!r}: no layout clear of the robot in {MAX_LAYOUT_DRAWS} draws")

    def _validate_action(self, action: Any) -> np.ndarray:
        if type(action) is np.ndarray and action.dtype.kind == "f" and action.shape == (ur5.N_JOINTS,):
            a = action.astype(np.float64)  # the common case (a policy's float32/64 array): no wrapping
        else:
            try:
                raw = np.asarray(action)
            except (TypeError, ValueError):
                raise ValueError(f"action must be a numeric array of shape (6,), got {action!r}") from None
            if raw.dtype.kind == "c":
                raise ValueError(f"action must be real, got complex values {raw.tolist()!r}")
            try:
                a = np.array(raw, dtype=np.float64)  # a copy: clipped in place below
            except (TypeError, ValueError):
                raise ValueError(f"action must be a numeric array of shape (6,), got {action!r}") from None
            if a.shape != (ur5.N_JOINTS,):
                raise ValueError(f"action must have shape (6,), got shape {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        # float32 round-off of the bounds is tolerated; anything beyond is clipped to the space
        return np.minimum(np.maximum(a, -1.0, out=a), 1.0, out=a)

    def step(self, action):
        if self.controller is None:
            raise RuntimeError("call reset() before step()")
        a = self._validate_action(action)
        d = a * self.d_max_rad_s
        J = self.world.marker_jacobian()
        out = self.controller.command(J, d)
        self._move_obstacles(self._t_s + self.dt_s)  # scripted obstacles at the end of this tick
        if self.sim_mode == "dynamic":
            clipped = self.world.step_dynamic(out.u, self.physics_substeps)
        else:
            clipped = self.world.step_kinematic(out.u, self.dt_s)
        self._t_s += self.dt_s
        self._step += 1
        self._last_out, self._last_d, self._last_clip = out, d, clipped
        self._measure(joint_limit_clipped=clipped)
        obs = self._observation()
        terms = self._reward_terms(a)
        reward = -float(sum(terms.values()))
        info = self._info(terms)
        truncated = self.max_episode_steps is not None and self._step >= self.max_episode_steps
        if truncated:
            info["episode_safety"] = self.safety_monitor.summary()
        return obs, reward, False, truncated, info

    def episode_safety(self) -> dict[str, Any]:
        """The safety summary of the episode so far (what ``info["episode_safety"]`` holds at its end)."""
        return self.safety_monitor.summary()

    def _move_obstacles(self, t_s: float) -> None:
        for o in self._moving:
            self.world.move_obstacle(o.body_id, o.position(t_s), o.velocity(t_s))

    # -- pieces ------------------------------------------------------------------------
    def _measure(self, joint_limit_clipped: bool) -> None:
        self._r, normal = self.world.marker_pose()
        cam = self._cam
        u, v, z = (cam.P3 @ self._r + cam.p4).tolist()  # K (R r + t): z is the true depth [m]
        self._depth_true = z
        if z != 0.0 and math.isfinite(u / z) and math.isfinite(v / z):
            x_true = np.array((u / z, v / z))
        else:  # on the camera's principal plane: there is no image point
            x_true = np.array((cam.cu, cam.cv))
        to_cam = cam.position_m - self._r
        self._facing_cos = float(normal @ to_cam) / math.sqrt(float(to_cam @ to_cam))
        self._x_true_px = x_true
        if self.sensor is None:
            x, self._visible = x_true, bool(z > 0 and cam.inside(*x_true.tolist()))
        else:
            x, _, self._sensor_info = self.sensor.measure(None)
            self._visible = x is not None
        if self._visible:
            self._x_px = np.asarray(x, dtype=float)
        elif self._step == 0:  # nothing measured yet: the controller's held value starts at the truth
            self._x_px = x_true
        self._x_d = self.task.target(self._t_s)
        (xu, xv), (du, dv) = self._x_px.tolist(), self._x_d.tolist()
        self._error_px = math.hypot(xu - du, xv - dv)
        self.controller.observe(
            self._x_px,
            self._r,
            self._x_d,
            measured=self._visible,
            joint_limit_clipped=joint_limit_clipped,
            target_in_image=cam.inside(du, dv),
        )
        self._update_safety()

    def _update_safety(self) -> None:
        """Clearances, ISO/TS 15066 separation and contact forces of this tick."""
        world, scfg = self.world, self.safety_config
        R = self.config.clearance_query_radius_m
        humans, objects, human_ids = self._humans, self._object_ids, self._human_ids
        raw = world._raw_closest(R, objects) if objects else []
        raw_humans = world._raw_closest(scfg.ssm_query_radius_m, human_ids) if humans else []
        self._clearances = world.link_clearances(R, raw + raw_humans)  # points beyond R are dropped there
        self._velocity_of = {o.body_id: o.velocity(self._t_s) for o in self._moving}
        sep, req = scfg.ssm_query_radius_m, 0.0
        if raw_humans:
            link, body, dist, pa, pb, _ = world._pair(*min(raw_humans, key=lambda bp: bp[1][8]))
            n = pb - pa
            n = n / max(math.sqrt(float(n @ n)), 1e-9)
            v_r = float(world.point_velocity_m_s(link, pa, world.q_dot) @ n)
            sep, req = dist, scfg.protective_separation_m(v_r)
        force_ratio = 0.0
        if self.sim_mode == "dynamic" and humans:
            forces = world.contact_normal_forces_n()
            for o in humans:
                f = forces.get(o.body_id, 0.0)
                if f > 0:
                    limit = getattr(scfg.permissible_force_n, o.spec.body_region)
                    if o.moving:
                        limit *= scfg.transient_force_factor
                    force_ratio = max(force_ratio, f / limit)
        best = min(self._clearances, key=lambda cp: cp.distance_m)
        r_self = scfg.self_collision_radius_m
        self_dist = world.self_collision_distance_m(r_self) if r_self > 0 else 1.0
        self._safety = self.safety_monitor.evaluate(
            best.distance_m,
            self._link_index[best.link],  # 0..5 = shoulder .. wrist 3
            self._obstacle_index.get(best.obstacle, -1),  # index in env.unwrapped.obstacles, -1 = none
            self_dist,
            world.q,
            ur5.JOINT_LIMIT_RAD,
            sep,
            req,
            force_ratio,
        )
        if self._step > 0:
            leak = self._last_out.null_space_leak if self._last_out else 0.0
            err_px = self._error_px
            self.safety_monitor.record(self._safety, err_px, leak, self._last_d, world.q, self._visible)

    def _observation(self) -> dict[str, np.ndarray]:
        b = OBS_IMAGE_BOUND
        cu, cv = self._cam.cu, self._cam.cv  # the image centre c
        inv_s = 1.0 / self._scale_px
        (xu, xv), (du, dv) = self._x_px.tolist(), self._x_d.tolist()
        fu, fv = min(max((xu - cu) * inv_s, -b), b), min(max((xv - cv) * inv_s, -b), b)
        tu, tv = min(max((du - cu) * inv_s, -b), b), min(max((dv - cv) * inv_s, -b), b)
        R = self.config.clearance_query_radius_m
        cl = self._clearances
        # distances and vectors are within [-R, R] by construction of the query, up to float32 rounding
        # (clearances beyond R are reported as R; penetration deeper than R is clipped here)
        dist = np.array([cp.distance_m for cp in cl], dtype=np.float32)
        np.minimum(np.maximum(dist, -R, out=dist), R, out=dist)
        vec = np.array([cp.vector_m for cp in cl], dtype=np.float32)
        np.minimum(np.maximum(vec, -R, out=vec), R, out=vec)
        if self._velocity_of:
            vel = np.array([self._velocity_of.get(cp.obstacle, (0.0, 0.0, 0.0)) for cp in cl], dtype=np.float32)
            np.minimum(np.maximum(vel, -5.0, out=vel), 5.0, out=vel)
        else:
            vel = self._obs_zero_velocity.copy()
        q = np.array(self.world._q, dtype=np.float32)
        lim = np.float32(2 * np.pi)
        np.minimum(np.maximum(q, -lim, out=q), lim, out=q)  # dynamic mode's limits are soft
        return {
            "q": q,
            "image_error": np.array((min(max(fu - tu, -b), b), min(max(fv - tv, -b), b)), dtype=np.float32),
            "feature": np.array((fu, fv), dtype=np.float32),
            "target": np.array((tu, tv), dtype=np.float32),
            "link_obstacle_vector_m": vec,
            "link_obstacle_distance_m": dist,
            "obstacle_velocity_m_s": vel,
        }

    def _reward_terms(self, a: np.ndarray) -> dict[str, float]:
        w = self.config.reward
        margin = self.safety_config.safety_margin_m
        err_px = self._error_px
        shortfall = 0.0
        if margin > 0:
            shortfall = sum(max(0.0, margin - cp.distance_m) / margin for cp in self._clearances)
        collision = self._safety.in_collision
        return {
            "task": w.w_task * min(err_px, 5000.0) / 100.0,
            "effort": w.w_effort * float(a @ a) / a.size,
            "clearance": w.w_clearance * shortfall,
            "collision": w.w_collision * float(collision),
        }

    def _info(self, reward_terms: dict[str, float] | None) -> dict[str, Any]:
        ctl = self.controller
        out = self._last_out
        zeros = np.zeros(ur5.N_JOINTS)
        return {
            **self._safety.as_info(),
            "t_s": self._t_s,
            "x_px": self._x_px.copy(),
            "x_d_px": self._x_d.copy(),
            "task_error_px": self._error_px,
            "depth_true_m": self._depth_true,
            "depth_hat_m": float(ctl.depth_hat_m),
            "lyapunov_V": ctl.lyapunov(self._theta_z_true, self._theta_k_true),
            "null_space_leak": out.null_space_leak if out else 0.0,
            "sigma_min_J": out.sigma_min_J
            if out
            else float(np.linalg.svd(self.world.marker_jacobian(), compute_uv=False)[-1]),
            "u_T": out.u_T.copy() if out else zeros.copy(),
            "u_N": out.u_N.copy() if out else zeros.copy(),
            "u": out.u.copy() if out else zeros.copy(),
            "d": self._last_d.copy(),
            "saturated": bool(out.saturated) if out else False,
            "feature_visible": self._visible,
            "x_true_px": self._x_true_px.copy(),  # analytic projection of r by the true camera
            "marker_facing_cos": self._facing_cos,  # flange normal vs direction to the camera
            "joint_limit_clipped": self._last_clip,
            "adaptation_frozen": ctl.frozen_reason,
            "q": self.world.q,
            "reward_terms": dict(reward_terms or {}),
        }

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        views = []
        if self.render_view in ("third_person", "both"):
            views.append(self.world.render_third_person())
        if self.render_view in ("camera", "both"):
            from avnsi_gym.sensing.render import camera_view_image

            views.append(
                camera_view_image(
                    self.world.client,
                    self.true_camera,
                    self._x_px,
                    self._x_d,
                    self._sensor_info.get("raw_corners_px"),
                    height_px=360,
                )
            )
        if len(views) == 1:
            return views[0]
        h = max(v.shape[0] for v in views)
        return np.concatenate([np.pad(v, ((0, h - v.shape[0]), (0, 0), (0, 0))) for v in views], axis=1)

    def __getstate__(self):
        """Pickle (and deepcopy) carry the construction arguments only: a PyBullet client id is valid in this
        process and for this env alone. The copy builds its own client and needs reset() like a new env."""
        return {"init_kwargs": self._init_kwargs}

    def __setstate__(self, state):
        self.__init__(**state["init_kwargs"])

    def close(self):
        """Release the PyBullet client; safe to call twice."""
        if getattr(self, "world", None) is not None:
            self.world.close()
