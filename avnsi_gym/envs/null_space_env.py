"""The gymnasium env: the adaptive vision term always runs; the action is the human intent d.

Composition per control tick: operator action -> validated, scaled to ``d`` [rad/s] -> controller
command (``r`` and ``J`` from the sim) -> the scene moves its scripted obstacles -> the sim advances one
control period -> the sensor measures ``x`` -> the safety monitor assesses the sim's proximity reading ->
observation, reward, info. With a safety shield (``safety_shield=``), the command is scaled as a whole,
``u = s sat(u_T + u_N)`` with ``0 <= s <= 1``, after the controller and before the sim advances. The parts:
``avnsi_gym.scene.layout.Scene``, ``avnsi_gym.envs.plant.Plant`` (the sim per tick), ``avnsi_gym.sensing.feature``
(sensors), ``avnsi_gym.safety.monitor.SafetyMonitor``, ``avnsi_gym.safety.shield.SafetyShield``,
``avnsi_gym.envs.observation`` and ``avnsi_gym.envs.reward``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avnsi_gym.config import ConfigError, build_config, field, load_config
from avnsi_gym.control import AdaptiveVisionController, ControllerConfig
from avnsi_gym.envs.observation import ObservationBuilder
from avnsi_gym.envs.parts import NearestParts, check_observe_parts
from avnsi_gym.envs.pixels import OBSERVATION_MODES, PixelConfig, PixelObserver
from avnsi_gym.envs.plant import Plant
from avnsi_gym.envs.reward import RewardConfig, reward, reward_terms
from avnsi_gym.envs.tasks import CircleTask, SetpointTask
from avnsi_gym.robot import ur5
from avnsi_gym.safety.monitor import SafetyConfig, SafetyMonitor
from avnsi_gym.safety.shield import NOT_LIMITED, SafetyShield, ShieldConfig, ShieldDecision, load_shield_config
from avnsi_gym.scene.layout import Scene
from avnsi_gym.scene.scenarios import ObstacleInstance, ScenarioSpec, load_scenario
from avnsi_gym.sensing.camera import CameraConfig, PinholeCamera, sample_camera, sample_initial_estimates
from avnsi_gym.sensing.feature import AnalyticFeatureSensor, CameraView, FeatureSensor, RenderedSensor
from avnsi_gym.sim import BulletWorld

SIM_MODES = ("kinematic", "dynamic")
CAMERA_MODES = ("analytic", "rendered")
RENDER_VIEWS = ("third_person", "camera", "both")
_all = np.logical_and.reduce  #: ``ndarray.all()`` of a 1-d array without its Python wrapper (every step)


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


def _positive_int(name: str, value: Any, none_ok: bool = False) -> int | None:
    if none_ok and value is None:
        return None
    if not isinstance(value, int) or isinstance(value, bool) or value < 1:
        raise ValueError(f"{name} must be a positive integer{' or None' if none_ok else ''}, got {value!r}")
    return value


def _controller_config(
    env: EnvConfig, controller: Any, overrides: Mapping[str, Any] | None, adaptation: bool | None
) -> ControllerConfig:
    """The controller config: ``controller`` (default: the env config's) with ``overrides`` and ``adaptation``."""
    if overrides is not None and not isinstance(overrides, Mapping):
        raise ConfigError(f"controller_overrides must be a mapping of controller keys, got {overrides!r}")
    ctl_overrides = dict(overrides or {})
    if adaptation is not None:
        if not isinstance(adaptation, bool):
            raise ValueError(f"adaptation must be True, False or None, got {adaptation!r}")
        ctl_overrides["adaptation"] = adaptation
    cfg = load_config(
        ControllerConfig, "controller", controller if controller is not None else env.controller, ctl_overrides
    )
    kp_max = 0.5 * env.control_hz  # K_p dt <= 0.5; beyond, some cameras end in a saturated limit cycle
    if max(cfg.K_p) > kp_max:
        raise ConfigError(
            f"controller config: key 'K_p' = {cfg.K_p} is out of range at control_hz = "
            f"{env.control_hz}; allowed [0, {kp_max:g}] (K_p dt <= 0.5)"
        )
    return cfg


def _sensor_config(camera_mode: str, sensor: Any):
    """The rendered sensor's config (``None`` for the analytic camera, which takes no ``sensor=``)."""
    if camera_mode == "rendered":
        from avnsi_gym.sensing.render import SensorConfig

        return load_config(SensorConfig, "sensor", sensor)
    if sensor is not None:
        raise ValueError("sensor= configures camera_mode='rendered'; it has no effect with the analytic camera")
    return None


def _pixel_config(observation_mode: str, pixels: Any) -> PixelConfig | None:
    """The pixel observation's config (``None`` in ``state`` mode, which takes no ``pixels=``)."""
    if observation_mode == "state":
        if pixels is not None:
            raise ValueError(
                "pixels= configures observation_mode='pixels' or 'state+pixels'; it has no effect on 'state'"
            )
        return None
    if isinstance(pixels, PixelConfig):
        return pixels
    if pixels is not None and not isinstance(pixels, Mapping):
        raise ConfigError(f"pixels must be a mapping such as {{'width_px': 96, 'view': 'camera'}}, got {pixels!r}")
    return build_config(PixelConfig, dict(pixels or {}), "pixels")


def validate_action(action: Any) -> np.ndarray:
    """``action`` as a float64 array of shape (6,) clipped to [-1, 1]; ValueError for anything not a finite real
    numeric array of that shape."""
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
    if not _all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {a.tolist()}")
    # float32 round-off of the bounds is tolerated; anything beyond is clipped to the space
    return np.minimum(np.maximum(a, -1.0, out=a), 1.0, out=a)


def start_pose(options: Any, default_rad: np.ndarray) -> tuple[np.ndarray, bool]:
    """The start pose of a reset from its ``options`` (``q_start_rad``, else ``default_rad``) and whether the
    caller gave it; ValueError for unknown options or a pose that is not 6 finite angles within the limits."""
    if options is not None and not isinstance(options, Mapping):
        raise ValueError(f"reset options must be a mapping such as {{'q_start_rad': [...]}}, got {options!r}")
    options = dict(options or {})
    user_q = "q_start_rad" in options
    raw_q = options.pop("q_start_rad", default_rad)
    try:
        q0 = np.asarray(raw_q, dtype=float)
    except (TypeError, ValueError):
        q0 = np.full(ur5.N_JOINTS, np.nan)
    lim = ur5.JOINT_LIMIT_RAD
    if q0.shape != (ur5.N_JOINTS,) or not np.all(np.isfinite(q0)) or np.any(np.abs(q0) > lim):
        raise ValueError(f"options['q_start_rad'] must be 6 finite joint angles in [-{lim}, {lim}] rad, got {raw_q!r}")
    if options:
        raise ValueError(f"unknown reset option(s): {', '.join(sorted(options))}; known: q_start_rad")
    return q0, user_q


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
        render_mode: ``"rgb_array"`` (third-person view) or ``"human"`` (PyBullet GUI).
        safety_shield: ``"none"`` (default: no shield, the env as without it), ``"ssm"``, ``"pfl"`` or ``"ssm+pfl"``
            (:mod:`avnsi_gym.safety.shield`, parameters in ``configs/safety/shield.yaml``), a shield config's YAML
            path or mapping (merged over that file), or a :class:`~avnsi_gym.safety.shield.ShieldConfig`. The
            shield scales the whole command by one factor between the controller and the sim, so it is a part of
            the env's tick rather than a wrapper (:class:`~avnsi_gym.envs.wrappers.SafetyShieldWrapper` sets it
            on an existing env).
        observe_parts: ``0`` (default: off, the observation as without it) or k: the observation (with state) gains
            the k nearest parts of people and scripted objects within ``observe_parts_radius_m`` of the arm
            (:mod:`avnsi_gym.envs.parts`): per part its nearest point, that point's velocity, its capsule radius,
            body region (one-hot), distance and a mask, nearest first, padded with zeros.
        observe_parts_radius_m: how far from the arm parts are observed [m] (default 1.5; only with
            ``observe_parts`` > 0).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}  #: render_fps: the instance's control rate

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
        observation_mode: str = "state",
        pixels: Mapping[str, Any] | PixelConfig | None = None,
        render_mode: str | None = None,
        safety_shield: str | Mapping[str, Any] | ShieldConfig | None = None,
        observe_parts: int = 0,
        observe_parts_radius_m: float | None = None,
    ):
        # what pickle / deepcopy carry: the construction arguments, never the PyBullet client
        self._init_kwargs = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        super().__init__()
        self.config = load_config(EnvConfig, "env", env_config)
        self.controller_config = _controller_config(self.config, controller, controller_overrides, adaptation)
        self.camera_config = load_config(CameraConfig, "camera", camera)
        self.sim_mode = _choice("sim_mode", sim_mode, SIM_MODES)
        self.camera_mode = _choice("camera_mode", camera_mode, CAMERA_MODES)
        self.render_view = _choice("render_view", render_view, RENDER_VIEWS)
        self.sensor_config = _sensor_config(camera_mode, sensor)
        self.scenario: ScenarioSpec = load_scenario(scenario)
        if scenario_split is not None:
            _choice("scenario_split", scenario_split, ("train", "heldout"))
        self.scenario_split = scenario_split or self.scenario.split
        self.safety_config = load_config(SafetyConfig, "safety", safety)
        self.shield_config = load_shield_config(safety_shield)
        self.physics_substeps = _positive_int("physics_substeps", physics_substeps)
        self.observation_mode = _choice("observation_mode", observation_mode, OBSERVATION_MODES)
        self.pixel_config = _pixel_config(observation_mode, pixels)
        self.observe_parts, self.observe_parts_radius_m = check_observe_parts(
            observe_parts, observe_parts_radius_m, observation_mode
        )
        if render_mode is not None:
            _choice("render_mode", render_mode, tuple(self.metadata["render_modes"]))
        self.render_mode = render_mode
        if fixed_camera is not None and not isinstance(fixed_camera, PinholeCamera):
            raise ValueError("fixed_camera must be a PinholeCamera")
        self._fixed_camera = fixed_camera
        self._build_parts()

    def _build_parts(self) -> None:
        """The sim, the scene, the per-tick plant, the safety monitor, the sensor, the observation and the spaces."""
        cfg = self.config
        self.dt_s = 1.0 / cfg.control_hz
        self.metadata = {**type(self).metadata, "render_fps": cfg.control_hz}  # a video plays in real time
        self.d_max_rad_s = cfg.d_max_rad_s
        if cfg.task == "setpoint":
            self.task = SetpointTask(tuple(cfg.target_px))
        else:
            self.task = CircleTask(tuple(cfg.target_px), cfg.circle_radius_px, cfg.circle_period_s, cfg.circle_t0_s)
        self.world = world = BulletWorld(gui=self.render_mode == "human")
        if self.sim_mode == "dynamic":
            world.configure_dynamics(self.dt_s / self.physics_substeps)
        self.scene = Scene(world, self.scenario, self.scenario_split, self.safety_config)
        R = cfg.clearance_query_radius_m
        self.plant = Plant(world, self.scene, self.dt_s, self.sim_mode, self.physics_substeps, R, self.safety_config)
        self.safety_monitor = SafetyMonitor(self.safety_config, self.dt_s, world.link_ids, ur5.JOINT_LIMIT_RAD)
        self.shield = SafetyShield(self.shield_config, self.safety_config, self.dt_s, self.safety_monitor.robot_mass_kg)
        self._shield_decision: ShieldDecision = NOT_LIMITED
        self.sensor: FeatureSensor = AnalyticFeatureSensor()
        if self.camera_mode == "rendered":
            from avnsi_gym.sensing.render import MarkerPlate

            plate = MarkerPlate.attach(world.client, world.robot_id, world.marker_link)
            self.sensor = RenderedSensor(world.client, self.sensor_config, plate)
        rendered = self.camera_mode == "rendered"
        self._q_start = np.asarray(cfg.rendered_q_start_rad if rendered else cfg.q_start_rad)
        self._observe = ObservationBuilder(R, self.controller_config.image_scale_px)
        self._parts = NearestParts(self.observe_parts, self.observe_parts_radius_m) if self.observe_parts else None
        self.action_space = spaces.Box(-1.0, 1.0, (ur5.N_JOINTS,), np.float32)
        self._pixels = PixelObserver(world, self.pixel_config) if self.pixel_config is not None else None
        self.observation_space = self._observation_space()
        self.true_camera: PinholeCamera | None = None
        self.controller: AdaptiveVisionController | None = None
        self._sensor_info: Mapping[str, Any] = {}
        self._t_s = 0.0
        self._step = 0

    # -- introspection ---------------------------------------------------------------
    def feature_position_m(self) -> np.ndarray:
        """The marker point r in the world frame, read from PyBullet [m]."""
        return self.world.marker_position_m()

    def set_safety_shield(self, safety_shield: str | Mapping[str, Any] | ShieldConfig | None) -> None:
        """Replace the safety shield (what ``safety_shield=`` configures) from the next step on; the episode's
        intervention times go on counting. A copy (pickle, deepcopy) builds the env with this shield."""
        self.shield_config = load_shield_config(safety_shield)
        self.shield = SafetyShield(self.shield_config, self.safety_config, self.dt_s, self.safety_monitor.robot_mass_kg)
        self._init_kwargs["safety_shield"] = self.shield_config

    @property
    def t_s(self) -> float:
        return self._t_s

    @property
    def obstacles(self) -> list[ObstacleInstance]:
        """This episode's obstacles, in layout order (``info["closest_obstacle"]`` indexes them)."""
        return self.scene.obstacles

    @property
    def clearances(self) -> list:
        """This tick's nearest obstacle point per moving link (``avnsi_gym.sim.ClosestPoint``, PyBullet link ids)."""
        return list(self._clearances)

    @property
    def sensor_info(self) -> Mapping[str, Any]:
        """What the sensor reported with this tick's measurement (the rendered sensor's ROIs, detection, ...)."""
        return self._sensor_info

    @property
    def theta_z_true(self) -> np.ndarray:
        """The true camera's depth parameters theta_z at the controller's image scale (after a reset)."""
        return self._theta_z_true

    @property
    def theta_k_true(self) -> np.ndarray:
        """The true camera's projection parameters theta_k at the controller's image scale (after a reset)."""
        return self._theta_k_true

    # -- gymnasium API ---------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        q0, user_q = start_pose(options, self._q_start)
        rng = self.np_random
        self.scene.reset(rng, q0, user_q)
        cam = self._fixed_camera
        if cam is None:
            cam = sample_camera(
                rng, self.camera_config, np.asarray(self.config.target_point_m), self.world.marker_position_m()
            )
        self.true_camera = cam
        self._view = CameraView.of(cam)
        if self._pixels is not None:
            self._pixels.reset(cam)
        ccfg = self.controller_config
        tz0, tk0 = sample_initial_estimates(rng, cam, self.camera_config, ccfg.image_scale_px, ccfg.n_k)
        self.sensor.reset(cam, rng)
        self.controller = AdaptiveVisionController(ccfg, self.dt_s, cam.center_px)
        self.controller.reset(tz0, tk0)
        self._theta_z_true = cam.theta_z(ccfg.image_scale_px)
        self._theta_k_true = cam.theta_k(ccfg.image_scale_px, ccfg.n_k)
        self._t_s = 0.0
        self._step = 0
        self._last_out = None
        self._last_u = None
        self._shield_decision = NOT_LIMITED
        self._last_d = np.zeros(ur5.N_JOINTS)
        self._last_clip = False
        self.safety_monitor.reset(self.scene.body_ids, self.scene.people)
        self._sense(joint_limit_clipped=False)
        self._assess_safety()
        return self._observation(), self._info(reward_terms=None)

    def step(self, action):
        if self.controller is None:
            raise RuntimeError("call reset() before step()")
        a = validate_action(action)
        d = a * self.d_max_rad_s
        # the feed-forward's target velocity over this tick (the secant); None when it is off
        x_d_dot = self.task.target_velocity(self._t_s, self.dt_s) if self.controller_config.feedforward else None
        out = self.controller.command(self.plant.jacobian(), d, x_d_dot)
        u, decision = out.u, NOT_LIMITED
        if self.shield.active:  # the whole command scaled by one factor: J s u_N = s J u_N, no task leak
            decision = self.shield.decide(self.plant.shield_pairs(u, self._t_s, self.shield))
            if decision.scale < 1.0:
                u = u * decision.scale
        clipped = self.plant.advance(u, self._t_s + self.dt_s)  # scripted obstacles at the end of this tick
        self._t_s += self.dt_s
        self._step += 1
        self._last_out, self._last_u, self._last_d, self._last_clip = out, u, d, clipped
        self._shield_decision = decision
        self._sense(joint_limit_clipped=clipped, shielded=decision.scale < 1.0)
        self._assess_safety()
        obs = self._observation()
        margin = self.safety_config.safety_margin_m
        terms = reward_terms(
            self.config.reward, self._error_px, a, self._clearances, margin, self._safety.in_collision,
            self.safety_monitor.collision_started,
        )  # fmt: skip
        info = self._info(terms)
        return obs, reward(terms), False, False, info  # TimeLimit (gym.make) truncates

    def episode_safety(self) -> dict[str, Any]:
        """The safety summary of the episode so far (what ``info["episode_safety"]`` holds at its end)."""
        return self.safety_monitor.summary()

    # -- pieces ------------------------------------------------------------------------
    def _sense(self, joint_limit_clipped: bool, shielded: bool = False) -> None:
        """The sensor measures the feature; the controller observes it with r and the target (``joint_limit_clipped``,
        ``shielded``: the tick's motion was not the commanded one, which freezes the adaptation on it)."""
        self._r, normal = self.plant.marker_pose()
        self._truth = truth = self._view.project(self._r, normal)
        reading = self.sensor.measure(truth)
        self._visible, self._sensor_info = reading.visible, reading.info
        if self._visible:
            self._x_px = np.asarray(reading.x_px, dtype=float)
        elif self._step == 0:  # nothing measured yet: the controller's held value starts at the truth
            self._x_px = truth.x_px
        self._x_d = self.task.target(self._t_s)
        (xu, xv), (du, dv) = self._x_px.tolist(), self._x_d.tolist()
        self._error_px = math.hypot(xu - du, xv - dv)
        self.controller.observe(
            self._x_px,
            self._r,
            self._x_d,
            measured=self._visible,
            joint_limit_clipped=joint_limit_clipped,
            target_in_image=self._view.inside(du, dv),
            shielded=shielded,
        )

    def _assess_safety(self) -> None:
        """The safety monitor assesses the sim's proximity reading; from the first step on it records the tick."""
        reading = self.plant.proximity()
        self._clearances = reading.clearances
        q = self.world.q_view
        self._safety = self.safety_monitor.assess(reading, q)
        if self._step > 0:
            leak = self._last_out.null_space_leak if self._last_out else 0.0
            in_image = self._truth.in_image
            shield = self._shield_decision
            self.safety_monitor.record(
                self._safety,
                self._error_px,
                leak,
                self._last_d,
                q,
                self._visible,
                in_image,
                shield.scale,
                shield.protective_stop,
            )

    @property
    def nearest_parts(self) -> NearestParts | None:
        """The search behind the parts keys (None without ``observe_parts``); it keeps its last tick's geometry, so a
        wrapper that needs the same parts (``PushDirectionObservation``) reuses it instead of searching again."""
        return self._parts

    def _observation_space(self) -> spaces.Space:
        state = self._observe.space()
        if self._parts is not None:
            state = spaces.Dict({**state.spaces, **self._parts.space()})
        if self._pixels is None:
            return state
        if self.observation_mode == "pixels":
            return self._pixels.space()
        return spaces.Dict({**state.spaces, "pixels": self._pixels.space()})

    def _observation(self) -> dict[str, np.ndarray] | np.ndarray:
        view = self._view
        velocities = self.scene.point_velocities_m_s(self._t_s, self._clearances)
        state = self._observe(
            self._x_px, self._x_d, (view.cu, view.cv), self._clearances, velocities, self.world.q_view
        )
        if self._parts is not None:
            state.update(self._parts(self.scene.watched, self._t_s, self.world.q_view))
        if self._pixels is None:
            return state
        image = self._pixels()
        return image if self.observation_mode == "pixels" else {**state, "pixels": image}

    def _info(self, reward_terms: dict[str, float] | None) -> dict[str, Any]:
        ctl = self.controller
        out = self._last_out
        zeros = None if out else np.zeros(ur5.N_JOINTS)  # the commands before the first step
        truth = self._truth
        return {
            **self._safety.as_info(),
            "t_s": self._t_s,
            "x_px": self._x_px.copy(),
            "x_d_px": self._x_d.copy(),
            "task_error_px": self._error_px,
            "depth_true_m": truth.depth_m,
            "depth_hat_m": float(ctl.depth_hat_m),
            "lyapunov_V": ctl.lyapunov(self._theta_z_true, self._theta_k_true),
            "null_space_leak": out.null_space_leak if out else 0.0,
            "sigma_min_J": out.sigma_min_J
            if out
            else float(np.linalg.svd(self.world.marker_jacobian(), compute_uv=False)[-1]),
            "u_T": out.u_T.copy() if out else zeros.copy(),
            "u_N": out.u_N.copy() if out else zeros.copy(),
            "u": self._last_u.copy() if out else zeros.copy(),  # as applied: shield_scale * sat(u_T + u_N)
            "d": self._last_d.copy(),
            "saturated": bool(out.saturated) if out else False,
            "shield_scale": self._shield_decision.scale,
            "shield_reason": self._shield_decision.reason,
            "feature_visible": self._visible,
            "x_true_px": truth.x_px.copy(),  # analytic projection of r by the true camera
            "marker_facing_cos": truth.facing_cos,  # flange normal vs direction to the camera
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
