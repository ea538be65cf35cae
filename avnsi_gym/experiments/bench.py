"""Speed figures of the env, each beside a baseline measured in the same run.

``run_bench(repeats, budget)`` measures, per repeat, and reports the median with min and max:

* env steps/s of ``avnsi_gym/NullSpaceReach-v0`` (through ``gym.make``, so with gymnasium's standard
  wrappers) in ``kinematic`` and ``dynamic`` mode on the ``empty`` and ``clutter`` scenarios, random
  actions from a seeded ``numpy.random.Generator`` drawn before timing; only ``step()`` is timed
  (a reset at an episode end falls outside the clock);
* the bare sim work of the same ticks without the env: a separate ``BulletWorld`` with the same
  obstacles replays the env's recorded joint-velocity commands through the env's own per-tick sim
  calls (``avnsi_gym.envs.plant.Plant``: marker Jacobian, scripted obstacles and arm step, marker pose,
  proximity reading), and the per-repeat ratio env tick time / bare tick time (1.0 would be an env whose
  controller, sensor, safety monitor, observation and info cost nothing; the target is <= 1.5);
* ``reset()`` time;
* the numpy control law alone (``controller.observe`` + ``controller.command``) per tick, replayed
  on inputs recorded from an episode, starting from a copy of the controller right after reset;
* panda-gym ``PandaReach-v3`` steps/s in the same run (None, with a note, when panda_gym is missing)
  and our steps/s over it;
* SB3 PPO training fps (``MlpPolicy`` on ``FlattenObservation``, SB3 defaults except a small
  ``n_steps``, identical settings) on our env and on ``PandaReach-v3``: timesteps over the wall time
  of ``learn()``, so rollout and gradient updates together.

* env steps/s with ``camera_mode="rendered"`` at 1440x1080, ROI rendering and the full frame every tick.
* the safety shield's cost: ms per env step on ``coworker_reach`` (held-out; the co-worker within the SSM's
  static floor from the start) with zero intent, under ``safety_shield`` ``none``, ``pfl`` and ``ssm+pfl`` (the
  same episode each), and each shield's time per step over ``none``'s in the same repeat.
* one decision of the default ``policy`` agent (``act``: its observation, normalisation and forward pass) on a
  held-out ``coworker_reach`` episode, beside one ``planner`` search.

``avnsi-gym bench [--budget tiny|full] [--repeats N] [--json] [--out FILE]`` prints the table.
"""

from __future__ import annotations

import contextlib
import copy
import importlib.metadata
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import avnsi_gym  # noqa: F401  (registers the env IDs)
from avnsi_gym.envs.plant import Plant
from avnsi_gym.experiments.executor import default_workers
from avnsi_gym.registration import SIM_MODES
from avnsi_gym.robot import ur5
from avnsi_gym.scene.layout import Scene
from avnsi_gym.sim import BulletWorld
from avnsi_gym.sim.world import pybullet  # imported there with PyBullet's build-time banner silenced

ENV_ID = "avnsi_gym/NullSpaceReach-v0"
PANDA_ID = "PandaReach-v3"
BUDGETS = ("full", "tiny")
MODES = SIM_MODES
SCENARIOS = ("empty", "clutter")

#: per budget: env (and panda) steps per measurement, resets timed, control-law ticks, PPO n_steps and timesteps
_BUDGET = {
    "full": {
        "env_steps": 1200,
        "resets": 20,
        "control_ticks": 1200,
        "ppo_n_steps": 512,
        "ppo_timesteps": 2048,
        "rendered_steps": 150,
        "rendered_full_steps": 8,
        "vec_steps": 1500,
        "planner_directions": 1500,
        "shield_steps": 900,
        "decision_steps": 600,
    },
    "tiny": {
        "env_steps": 150,
        "resets": 3,
        "control_ticks": 150,
        "ppo_n_steps": 64,
        "ppo_timesteps": 64,
        "rendered_steps": 10,
        "rendered_full_steps": 2,
        "vec_steps": 20,
        "planner_directions": 200,
        "shield_steps": 60,
        "decision_steps": 30,
    },
}
#: the shield figures' scene and shields (``safety_shield=``); ``none`` first: the baseline of the ratios
SHIELD_SCENARIO = ("coworker_reach", "heldout")
SHIELDS = ("none", "pfl", "ssm+pfl")

RENDERED_NOTE = (
    "camera_mode='rendered' at 1440x1080: the env renders a window around the predicted marker (ROI) or, with "
    "roi_min_px = 4096, the whole frame every tick; each tick is render + ArUco detection + the env step"
)
#: a sensor whose window is the whole 1440x1080 frame
FULL_FRAME_SENSOR = {"roi_min_px": 4096, "roi_max_px": 4096}
PANDA_MISSING_NOTE = "panda_gym is not importable (pip install panda-gym); panda-gym figures and ratios are None"

#: (key, unit, what) of every figure, in table order
FIGURES: tuple[tuple[str, str, str], ...] = (
    ("kinematic_steps_per_s", "steps/s", "env step, kinematic, empty"),
    ("dynamic_steps_per_s", "steps/s", "env step, dynamic, empty"),
    ("kinematic_clutter_steps_per_s", "steps/s", "env step, kinematic, clutter"),
    ("dynamic_clutter_steps_per_s", "steps/s", "env step, dynamic, clutter"),
    ("bare_kinematic_steps_per_s", "ticks/s", "bare PyBullet tick, kinematic, empty"),
    ("bare_dynamic_steps_per_s", "ticks/s", "bare PyBullet tick, dynamic, empty"),
    ("bare_kinematic_clutter_steps_per_s", "ticks/s", "bare PyBullet tick, kinematic, clutter"),
    ("bare_dynamic_clutter_steps_per_s", "ticks/s", "bare PyBullet tick, dynamic, clutter"),
    ("env_over_bare_ratio", "x", "env tick time / bare PyBullet tick time, kinematic, empty (target <= 1.5)"),
    ("env_over_bare_ratio_dynamic", "x", "env tick time / bare tick time, dynamic, empty (target <= 1.5)"),
    ("env_over_bare_ratio_clutter", "x", "env tick time / bare tick time, kinematic, clutter"),
    ("env_over_bare_ratio_dynamic_clutter", "x", "env tick time / bare tick time, dynamic, clutter"),
    ("reset_ms", "ms", "reset(), kinematic, empty"),
    ("reset_clutter_ms", "ms", "reset(), kinematic, clutter (layout drawn)"),
    ("control_law_us_per_tick", "us", "numpy control law, observe + command"),
    (
        "planner_search_s",
        "s",
        "one warm `planner` search (1500 flange axes, tiny budget 200; a ball sweeping through the elbow)",
    ),
    ("planner_search_over_env_tick_ratio", "x", "one planner search / one env tick, kinematic, empty"),
    (
        "planner_coworker_search_s",
        "s",
        "one warm `planner` search against a co-worker's 8 body parts (its third plan in a held-out "
        "coworker_pick_place episode; 1500 flange axes, tiny budget 200)",
    ),
    (
        "policy_decision_ms",
        "ms",
        "one decision of the default `policy` agent (the network and its observation), coworker_reach held-out",
    ),
    ("panda_reach_steps_per_s", "steps/s", "panda-gym PandaReach-v3 step"),
    ("kinematic_over_panda_reach_ratio", "x", "kinematic empty / PandaReach-v3 steps/s"),
    ("dynamic_over_panda_reach_ratio", "x", "dynamic empty / PandaReach-v3 steps/s"),
    ("kinematic_clutter_over_panda_reach_ratio", "x", "kinematic clutter / PandaReach-v3 steps/s"),
    ("dynamic_clutter_over_panda_reach_ratio", "x", "dynamic clutter / PandaReach-v3 steps/s"),
    ("ppo_fps", "fps", "SB3 PPO training, our env (kinematic, empty)"),
    ("ppo_fps_panda_reach", "fps", "SB3 PPO training, PandaReach-v3"),
    ("ppo_fps_over_panda_reach_ratio", "x", "PPO fps ours / PandaReach-v3"),
    ("vec_dummy1_steps_per_s", "steps/s", "SB3 DummyVecEnv, 1 env, kinematic, empty (env steps)"),
    ("vec_subproc2_steps_per_s", "steps/s", "SB3 SubprocVecEnv, 2 workers, kinematic, empty (env steps)"),
    ("vec_subproc2_over_dummy1_ratio", "x", "SubprocVecEnv(2) / DummyVecEnv(1) env steps/s"),
    ("rendered_roi_steps_per_s", "steps/s", "env step, rendered camera, ROI"),
    ("rendered_full_steps_per_s", "steps/s", "env step, rendered camera, full frame"),
    ("pixels_steps_per_s", "steps/s", "env step, observation_mode='pixels', 96x96 camera view (target >= 100)"),
    ("state_over_pixels_ratio", "x", "env steps/s, state / pixels (kinematic, empty)"),
    ("shield_none_ms_per_step", "ms", "env step, coworker_reach held-out, zero intent, shield none"),
    ("shield_pfl_ms_per_step", "ms", "env step, coworker_reach held-out, zero intent, shield pfl"),
    ("shield_ssm_pfl_ms_per_step", "ms", "env step, coworker_reach held-out, zero intent, shield ssm+pfl"),
    ("shield_pfl_over_none_ratio", "x", "ms per step, shield pfl / none (same repeat)"),
    ("shield_ssm_pfl_over_none_ratio", "x", "ms per step, shield ssm+pfl / none (same repeat)"),
)
FIGURE_KEYS = tuple(k for k, _, _ in FIGURES)
#: figures timed by wall clock only (torch threads or worker processes are not this thread's CPU time)
WALL_ONLY_KEYS = (
    "ppo_fps",
    "ppo_fps_panda_reach",
    "ppo_fps_over_panda_reach_ratio",
    "vec_dummy1_steps_per_s",
    "vec_subproc2_steps_per_s",
    "vec_subproc2_over_dummy1_ratio",
)
#: figures that are None when panda_gym is missing
PANDA_KEYS = (
    "panda_reach_steps_per_s",
    "kinematic_over_panda_reach_ratio",
    "dynamic_over_panda_reach_ratio",
    "kinematic_clutter_over_panda_reach_ratio",
    "dynamic_clutter_over_panda_reach_ratio",
    "ppo_fps_panda_reach",
    "ppo_fps_over_panda_reach_ratio",
)
#: the rendered camera's figures
RENDERED_KEYS = ("rendered_roi_steps_per_s", "rendered_full_steps_per_s")


def _shield_tag(shield: str) -> str:
    return shield.replace("+", "_")


def _tag(mode: str, scenario: str) -> str:
    return mode if scenario == "empty" else f"{mode}_{scenario}"


def _ratio_key(mode: str, scenario: str) -> str:
    suffix = ("" if mode == "kinematic" else "_dynamic") + ("" if scenario == "empty" else f"_{scenario}")
    return "env_over_bare_ratio" + suffix


# -- helpers -------------------------------------------------------------------------------
from avnsi_gym.sim.world import quiet_c_stdout  # noqa: E402  (C-level prints of PyBullet clients)


def _version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def _loadavg() -> float | None:
    """The 1-minute load average (other processes on these few cores skew every figure)."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def _panda_available() -> bool:
    try:
        import panda_gym  # noqa: F401
    except ImportError:
        return False
    return True


def machine_facts() -> dict[str, Any]:
    """CPU count, Python and library versions of this run."""
    usable = default_workers()
    facts: dict[str, Any] = {
        "cpu_count": os.cpu_count(),
        "cpus_usable": usable,
        "machine": platform.machine(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "pybullet": _version("pybullet"),
        "pybullet_api": pybullet.getAPIVersion(),
        "numpy": np.__version__,
        "gymnasium": gym.__version__,
        "stable_baselines3": _version("stable-baselines3"),
        "torch": _version("torch"),
        "panda_gym": _version("panda-gym"),
    }
    with contextlib.suppress(ImportError):
        import torch

        facts["torch_default_threads"] = torch.get_num_threads()
    return facts


class _Clock:
    """Wall time and this thread's CPU time, summed over the ``with`` sections it times."""

    def __init__(self) -> None:
        self.wall = 0.0
        self.cpu = 0.0

    def __enter__(self) -> _Clock:
        self._cpu0 = time.thread_time()
        self._wall0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall += time.perf_counter() - self._wall0
        self.cpu += time.thread_time() - self._cpu0

    def rate(self, n: int) -> tuple[float, float]:
        """``n`` per second by wall time and by CPU time."""
        return n / self.wall, n / max(self.cpu, 1e-9)

    def per(self, n: int, unit_s: float) -> tuple[float, float]:
        """Time per item in units of ``unit_s`` by wall time and by CPU time."""
        return self.wall / n / unit_s, max(self.cpu, 1e-9) / n / unit_s


Pair = tuple[float, float]  #: (by wall time, by CPU time)


def _step_loop(env: gym.Env, actions: np.ndarray, seed: int, record: bool) -> tuple[Pair, dict[str, Any]]:
    """Steps/s over ``actions`` (only ``step`` timed; episode ends reset outside the clock)."""
    env.reset(seed=seed)
    n = len(actions)
    qs: list[np.ndarray] = []
    us: list[np.ndarray] = []
    segments: list[tuple[int, np.ndarray]] = []
    if record:
        segments.append((0, env.unwrapped.world.q))
    clock = _Clock()
    step = env.step
    i = 0
    while i < n:
        done = False
        with clock:
            while i < n and not done:
                _, _, term, trunc, info = step(actions[i])
                if record:
                    qs.append(info["q"])
                    us.append(info["u"])
                i += 1
                done = term or trunc
        if done and i < n:
            env.reset(seed=seed + i)
            if record:
                segments.append((i, env.unwrapped.world.q))
    return clock.rate(n), {"q": qs, "u": us, "segments": segments}


def _warm(env: gym.Env, rng: np.random.Generator, n: int = 5) -> None:
    """Untimed reset and steps: gymnasium's passive checker runs on the first step."""
    env.reset(seed=0)
    for a in rng.uniform(-1.0, 1.0, (n,) + env.action_space.shape).astype(np.float32):
        env.step(a)


# -- bare PyBullet tick --------------------------------------------------------------------
class _BareTick:
    """The sim work of one env tick without the env: the env's own per-tick sim calls (``Plant``) on a
    separate BulletWorld holding the same obstacles (``Scene``), with no controller, sensor, safety
    monitor, observation or info.

    Per tick, as ``NullSpaceEnv.step`` makes them: ``Plant.jacobian`` (the marker Jacobian); ``Plant.advance``
    (the scripted obstacles moved, then ``step_kinematic`` or ``step_dynamic`` under the recorded command);
    ``Plant.marker_pose``; ``Plant.proximity`` (one closest-point query per object and per body part, the
    robot-point velocity toward the nearest person, contact forces in dynamic mode with people, the
    self-collision query).
    """

    def __init__(self, env: gym.Env):
        u = env.unwrapped
        self.dt_s = u.dt_s
        self.world = BulletWorld()
        if u.sim_mode == "dynamic":
            self.world.configure_dynamics(u.dt_s / u.physics_substeps)
        self.scene = Scene(self.world, u.scenario, u.scenario_split, u.safety_config)
        R = u.config.clearance_query_radius_m
        self.plant = Plant(self.world, self.scene, u.dt_s, u.sim_mode, u.physics_substeps, R, u.safety_config)

    def load_obstacles(self, env: gym.Env) -> None:
        """Copy the env's current episode layout (call after its reset)."""
        scene = env.unwrapped.scene
        self.scene.build(scene.specs, scene.person)

    def run(self, rec: dict[str, Any]) -> Pair:
        """Ticks/s replaying a recorded env run (``_step_loop(record=True)``): its commands from its start poses."""
        us, segments = rec["u"], rec["segments"]
        n = len(us)
        bounds = [s for s, _ in segments] + [n]
        clock = _Clock()
        for k, (start, q0) in enumerate(segments):
            self.world.set_q(q0)
            with clock:
                self._ticks(us[start : bounds[k + 1]])
        return clock.rate(n)

    def _ticks(self, commands: list[np.ndarray]) -> None:
        plant, dt = self.plant, self.dt_s
        t = 0.0
        for u in commands:
            plant.jacobian()
            plant.advance(u, t + dt)
            t += dt
            plant.marker_pose()
            plant.proximity()

    def close(self) -> None:
        self.world.close()


def _last_segment(rec: dict[str, Any]) -> dict[str, Any]:
    start, q0 = rec["segments"][-1]
    return {"q": rec["q"][start:], "u": rec["u"][start:], "segments": [(0, q0)]}


# -- the other figures -----------------------------------------------------------------------
def _reset_ms(env: gym.Env, n: int, seed: int) -> Pair:
    clock = _Clock()
    with clock:
        for k in range(n):
            env.reset(seed=seed + k)
    return clock.per(n, 1e-3)


def _record_control_inputs(env: gym.Env, actions: np.ndarray, seed: int) -> tuple[Any, list[tuple]]:
    """The controller right after reset and, per tick, the command inputs and the next measurement."""
    u = env.unwrapped
    env.reset(seed=seed)
    ctl0 = copy.deepcopy(u.controller)
    ticks = []
    for a in actions:
        J = u.world.marker_jacobian()
        d = np.clip(np.asarray(a, dtype=float), -1.0, 1.0) * u.d_max_rad_s
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            break
        r = u.feature_position_m()
        ticks.append((J, d, info["x_px"], r, info["x_d_px"], info["feature_visible"], info["joint_limit_clipped"]))
    return ctl0, ticks


def _control_law_us(ctl0: Any, ticks: list[tuple]) -> Pair:
    ctl = copy.deepcopy(ctl0)
    command, observe = ctl.command, ctl.observe
    clock = _Clock()
    with clock:
        for J, d, x, r, x_d, measured, clipped in ticks:
            command(J, d)
            observe(x, r, x_d, measured=measured, joint_limit_clipped=clipped)
    return clock.per(len(ticks), 1e-6)


def _planner_search_s(n_directions: int) -> Pair:
    """One warm search of the ``planner`` operator with its default settings (``n_directions`` flange axes):
    the start posture of the reach env, a 4.5 cm ball crossing its elbow at 0.1 m/s half way through the horizon."""
    from avnsi_gym.config import load_config
    from avnsi_gym.envs.null_space_env import EnvConfig
    from avnsi_gym.operators.planner import PlannerConfig
    from avnsi_gym.operators.planning import CapsuleTrack, plan_null_space_path

    cfg, q = PlannerConfig(), np.asarray(load_config(EnvConfig, "env", "reach").q_start_rad, dtype=float)
    frames = ur5.fk_dh_frames(q)
    t_rel = np.arange(int(round(cfg.horizon_s / cfg.sample_s)) + 1) * cfg.sample_s
    v = np.array([0.0, 0.1, 0.0])
    track = CapsuleTrack.extrapolated(frames[2][:3, 3] - v * cfg.horizon_s / 2, v, np.zeros(3), 0.045, t_rel)

    def search():
        plan_null_space_path(
            q, frames[-1][:3, 3], 0.0, [track], cfg.sample_s, v_max_rad_s=0.5, step_s=cfg.step_s,
            n_directions=n_directions, margins_m=tuple(cfg.margins_m), goal_weight=cfg.goal_weight,
        )  # fmt: skip

    search()  # untimed: a process's first search pays imports and first-call costs (about twice a warm one)
    clock = _Clock()
    with clock:
        search()
    return clock.per(1, 1.0)


#: the co-worker search's scene and the plan of its episode that is timed again
COWORKER_SEARCH_SCENARIO = ("coworker_pick_place", "heldout")
COWORKER_SEARCH_PLAN = 3


def _planner_coworker_search_s(n_directions: int, seed: int) -> Pair:
    """One warm search of the ``planner`` operator against the body of a co-worker (every moving part a track): the
    env runs a held-out ``coworker_pick_place`` episode under the planner until its third plan, and that search is
    made again, timed, from the same posture, time and tracks."""
    from avnsi_gym.operators import make_operator

    with quiet_c_stdout():
        env = gym.make(ENV_ID, scenario=COWORKER_SEARCH_SCENARIO[0], scenario_split=COWORKER_SEARCH_SCENARIO[1])
    try:
        op = make_operator("planner", env, overrides={"n_directions": n_directions})
        obs, info = env.reset(seed=seed)
        op.reset(seed)
        while op.plans_made < COWORKER_SEARCH_PLAN:
            obs, _, terminated, truncated, info = env.step(op.act(obs, info))
            if terminated or truncated:
                raise RuntimeError(f"the planner made {op.plans_made} plans in the bench's episode, fewer than 3")
        q, moving = np.asarray(info["q"], dtype=float), op.moving_obstacles()  # that plan's posture, parts
        clock = _Clock()
        with clock:
            op.replan(q, moving)
        return clock.per(1, 1.0)
    finally:
        env.close()


def _policy_decision_ms(steps: int, seed: int) -> Pair:
    """One ``act`` of the default ``policy`` operator (the shipped agent: its observation, normalisation and network
    forward pass), timed alone, on the ticks of a held-out ``coworker_reach`` episode driven by its own actions."""
    from avnsi_gym.operators import make_operator

    with quiet_c_stdout():
        env = gym.make(ENV_ID, scenario=SHIELD_SCENARIO[0], scenario_split=SHIELD_SCENARIO[1])
    try:
        op = make_operator("policy", env)
        obs, info = env.reset(seed=seed)
        op.reset(seed)
        op.act(obs, info)  # untimed: torch's first call
        clock = _Clock()
        for _ in range(steps):
            with clock:
                a = op.act(obs, info)
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                obs, info = env.reset(seed=seed + 1)
                op.reset(seed + 1)
    finally:
        env.close()
    return clock.per(steps, 1e-3)


def _make_ours() -> gym.Env:
    with quiet_c_stdout():
        return gym.make(ENV_ID)


def _make_panda() -> gym.Env:
    import panda_gym  # noqa: F401  (registers PandaReach-v3)

    with quiet_c_stdout():
        return gym.make(PANDA_ID)


def _ppo_fps(
    make_env: Callable[[], gym.Env], n_steps: int, timesteps: int, seed: int, torch_threads: int | None = 1
) -> float:
    """Timesteps per wall second of ``PPO.learn`` (rollouts and updates together).

    ``torch_threads`` is set for the run and restored after (None: torch's own default).
    """
    import torch
    from gymnasium.wrappers import FlattenObservation
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import Logger

    threads = torch.get_num_threads()
    env = FlattenObservation(make_env())
    try:
        if torch_threads is not None:
            torch.set_num_threads(torch_threads)
        model = PPO("MlpPolicy", env, n_steps=n_steps, seed=seed, device="cpu", verbose=0)
        # SB3's default logger for verbose=0 leaves an empty SB3-<date> folder in the temp dir per call
        model.set_logger(Logger(folder=None, output_formats=[]))
        t0 = time.perf_counter()
        model.learn(total_timesteps=timesteps)
        return model.num_timesteps / (time.perf_counter() - t0)
    finally:
        torch.set_num_threads(threads)
        env.close()


def _vec_steps_per_s(n_envs: int, steps: int, seed: int) -> float:
    """Env steps per wall second (summed over the envs) of an SB3 vec env stepping random actions.

    ``n_envs == 1``: ``DummyVecEnv`` (in-process); otherwise ``SubprocVecEnv`` with ``forkserver`` workers.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    fns = [_make_ours] * n_envs
    venv = DummyVecEnv(fns) if n_envs == 1 else SubprocVecEnv(fns, start_method="forkserver")
    try:
        venv.seed(seed)
        venv.reset()
        rng = np.random.default_rng(seed)
        actions = rng.uniform(-1.0, 1.0, (steps, n_envs, 6)).astype(np.float32)
        for a in actions[: max(steps // 10, 1)]:  # warm-up, untimed
            venv.step(a)
        t0 = time.perf_counter()
        for a in actions:
            venv.step(a)
        return steps * n_envs / (time.perf_counter() - t0)
    finally:
        venv.close()


# -- the run ---------------------------------------------------------------------------------
class _Figures:
    """Every figure's values per repeat, by wall time and by this thread's CPU time."""

    def __init__(self, progress: bool):
        self.wall: dict[str, list[float]] = {k: [] for k in FIGURE_KEYS}
        self.cpu: dict[str, list[float]] = {k: [] for k in FIGURE_KEYS}
        self.progress = progress
        self.t0 = time.perf_counter()

    def say(self, msg: str) -> None:
        if self.progress:
            print(f"[bench {time.perf_counter() - self.t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    def add(self, key: str, pair: Pair) -> None:
        self.wall[key].append(pair[0])
        self.cpu[key].append(pair[1])

    def add_wall(self, key: str, value: float) -> None:
        """A figure whose CPU time this thread cannot see (torch threads, worker processes)."""
        self.wall[key].append(value)

    def ratio(self, a: str, b: str) -> Pair:
        """This repeat's ``a / b``, paired by wall and by CPU time."""
        return self.wall[a][-1] / self.wall[b][-1], self.cpu[a][-1] / self.cpu[b][-1]

    def summary(self) -> dict[str, Any]:
        """Medians (None for a figure not measured), their range and the CPU-time medians."""
        out: dict[str, Any] = {}
        spread: dict[str, dict[str, float] | None] = {}
        cpu_median: dict[str, float | None] = {}
        for key in FIGURE_KEYS:
            vals = self.wall[key]
            out[key] = float(statistics.median(vals)) if vals else None
            spread[key] = {"min": float(min(vals)), "max": float(max(vals)), "n": len(vals)} if vals else None
            cpu_median[key] = float(statistics.median(self.cpu[key])) if self.cpu[key] else None
        return {**out, "range": spread, "cpu_time": cpu_median}


def _check_bench_args(repeats: int, budget: str, torch_threads: int | None) -> None:
    if budget not in BUDGETS:
        raise ValueError(f"unknown budget {budget!r}; available: {', '.join(BUDGETS)}")
    if not isinstance(repeats, int) or isinstance(repeats, bool) or repeats < 1:
        raise ValueError(f"repeats must be a positive integer, got {repeats!r}")
    if torch_threads is not None and (not isinstance(torch_threads, int) or torch_threads < 1):
        raise ValueError(f"torch_threads must be a positive integer or None, got {torch_threads!r}")


def _bench_envs() -> tuple[dict, dict, dict, dict]:
    """The envs measured (mode x scenario), the rendered ones, a bare tick beside each of the first, and the
    shielded ones (by shield)."""
    with quiet_c_stdout():  # each DIRECT connection prints "argv[0]="
        envs = {(m, s): gym.make(ENV_ID, sim_mode=m, scenario=s) for m in MODES for s in SCENARIOS}
        rendered = {
            "rendered_roi_steps_per_s": gym.make(ENV_ID, camera_mode="rendered"),
            "rendered_full_steps_per_s": gym.make(ENV_ID, camera_mode="rendered", sensor=FULL_FRAME_SENSOR),
            "pixels_steps_per_s": gym.make(ENV_ID, observation_mode="pixels"),
        }
        bares = {key: _BareTick(env) for key, env in envs.items()}
        scenario, split = SHIELD_SCENARIO
        shielded = {sh: gym.make(ENV_ID, scenario=scenario, scenario_split=split, safety_shield=sh) for sh in SHIELDS}
    return envs, rendered, bares, shielded


def _measure_shields(fig: _Figures, shielded: dict, seed: int, b) -> dict[str, float]:
    """ms per zero-intent step under each shield (one episode, the same for all) and the ratios to ``none``;
    returns the fraction of the ticks each shield limited."""
    fig.say("safety shield")
    actions = np.zeros((b["shield_steps"], 6), dtype=np.float32)
    acted = {}
    for shield, env in shielded.items():
        wall, cpu = _step_loop(env, actions, seed, record=False)[0]
        fig.add(f"shield_{_shield_tag(shield)}_ms_per_step", (1e3 / wall, 1e3 / cpu))
        summary = env.unwrapped.episode_safety()
        acted[shield] = summary["shield_intervention_s"] / max(summary["steps"] * env.unwrapped.dt_s, 1e-9)
    for shield in SHIELDS[1:]:
        tag = _shield_tag(shield)
        fig.add(f"shield_{tag}_over_none_ratio", fig.ratio(f"shield_{tag}_ms_per_step", "shield_none_ms_per_step"))
    return acted


def _measure_envs(fig: _Figures, envs: dict, bares: dict, rendered: dict, actions: np.ndarray, seed: int, b) -> None:
    for (mode, scen), env in envs.items():
        fig.say(f"{mode} {scen}")
        sps, rec = _step_loop(env, actions, seed, record=True)
        bare = bares[(mode, scen)]
        bare.load_obstacles(env)  # the layout of the loop's last episode
        if len(rec["segments"]) > 1:  # so replay that episode only
            rec = _last_segment(rec)
        tag = _tag(mode, scen)
        fig.add(f"{tag}_steps_per_s", sps)
        fig.add(f"bare_{tag}_steps_per_s", bare.run(rec))
        fig.add(_ratio_key(mode, scen), fig.ratio(f"bare_{tag}_steps_per_s", f"{tag}_steps_per_s"))
    for key, env in rendered.items():
        fig.say(key)
        n = b["rendered_full_steps"] if "full" in key else b["rendered_steps"]
        fig.add(key, _step_loop(env, actions[:n], seed, record=False)[0])
    fig.add("state_over_pixels_ratio", fig.ratio("kinematic_steps_per_s", "pixels_steps_per_s"))


def _measure_parts(fig: _Figures, envs: dict, ctl0: Any, ticks: list, seed: int, b) -> None:
    """Reset, the control law, one planner search (also in env ticks: search time x ticks per second) and one
    decision of the default policy agent."""
    fig.say("reset, control law, planner search")
    fig.add("reset_ms", _reset_ms(envs[("kinematic", "empty")], b["resets"], seed))
    fig.add("reset_clutter_ms", _reset_ms(envs[("kinematic", "clutter")], b["resets"], seed))
    fig.add("control_law_us_per_tick", _control_law_us(ctl0, ticks))
    fig.add("planner_search_s", _planner_search_s(b["planner_directions"]))
    w, c = fig.wall["planner_search_s"][-1], fig.cpu["planner_search_s"][-1]
    fig.add(
        "planner_search_over_env_tick_ratio",
        (w * fig.wall["kinematic_steps_per_s"][-1], c * fig.cpu["kinematic_steps_per_s"][-1]),
    )
    fig.say("planner search against a co-worker")
    fig.add("planner_coworker_search_s", _planner_coworker_search_s(b["planner_directions"], seed))
    fig.say("policy decision")
    fig.add("policy_decision_ms", _policy_decision_ms(b["decision_steps"], seed))


def _measure_panda(fig: _Figures, panda_env: Any, rng: np.random.Generator, seed: int, b) -> None:
    fig.say(PANDA_ID)
    p_actions = rng.uniform(-1.0, 1.0, (b["env_steps"],) + panda_env.action_space.shape)
    fig.add("panda_reach_steps_per_s", _step_loop(panda_env, p_actions.astype(np.float32), seed, record=False)[0])
    for mode in MODES:
        for scen in SCENARIOS:
            tag = _tag(mode, scen)
            fig.add(f"{tag}_over_panda_reach_ratio", fig.ratio(f"{tag}_steps_per_s", "panda_reach_steps_per_s"))


def _measure_training(fig: _Figures, panda: bool, seed: int, torch_threads: int | None, b) -> None:
    fig.say("vec envs")
    with quiet_c_stdout():  # wall time only: the workers' CPU time is not this thread's
        fig.add_wall("vec_dummy1_steps_per_s", _vec_steps_per_s(1, b["vec_steps"], seed))
        fig.add_wall("vec_subproc2_steps_per_s", _vec_steps_per_s(2, b["vec_steps"], seed))
    w = fig.wall
    fig.add_wall("vec_subproc2_over_dummy1_ratio", w["vec_subproc2_steps_per_s"][-1] / w["vec_dummy1_steps_per_s"][-1])
    fig.say("PPO")
    ppo_args = (b["ppo_n_steps"], b["ppo_timesteps"], seed, torch_threads)
    fig.add_wall("ppo_fps", _ppo_fps(_make_ours, *ppo_args))
    if panda:
        fig.add_wall("ppo_fps_panda_reach", _ppo_fps(_make_panda, *ppo_args))
        fig.add_wall("ppo_fps_over_panda_reach_ratio", w["ppo_fps"][-1] / w["ppo_fps_panda_reach"][-1])


def run_bench(
    repeats: int = 5, budget: str = "full", progress: bool = False, torch_threads: int | None = 1
) -> dict[str, Any]:
    """Measure every figure ``repeats`` times; return medians, their spread, notes and the machine.

    ``torch_threads`` (PPO only; None = torch's default, one per core): on a 2-vCPU machine with other
    load, torch's default of 2 threads made PPO ~20x slower than 1 thread, so 1 is the default here.

    Top-level figure keys (``FIGURE_KEYS``) hold the median over repeats (a positive float) or None
    for a figure that cannot be measured here (``PANDA_KEYS`` without panda_gym, ``RENDERED_KEYS``
    always; ``panda_reach_note`` and ``rendered_note`` say why). ``range[key]`` is
    ``{"min", "max", "n"}`` (None with the figure). ``cpu_time[key]`` is the same median computed from
    this thread's CPU time instead of wall time (less sensitive to other processes on the machine, but
    a VM's vCPU descheduled by its host still counts; None for the PPO and vec-env figures, whose torch
    threads or worker processes it would not count). The ratios are paired per repeat, so they survive a
    machine's speed drifting.
    """
    _check_bench_args(repeats, budget, torch_threads)
    b = _BUDGET[budget]
    fig = _Figures(progress)
    panda = _panda_available()
    load_start = _loadavg()
    envs, rendered, bares, shielded = _bench_envs()
    panda_env = _make_panda() if panda else None
    try:
        warm_rng = np.random.default_rng(12345)
        for env in [*envs.values(), *shielded.values(), *([panda_env] if panda_env is not None else [])]:
            _warm(env, warm_rng)
        ctl_actions = np.random.default_rng(999).uniform(-1.0, 1.0, (b["control_ticks"], 6)).astype(np.float32)
        ctl0, ticks = _record_control_inputs(envs[("kinematic", "empty")], ctl_actions, seed=999)
        if budget == "full":  # untimed: torch's first forward and backward passes (tiny skips it for time)
            fig.say("PPO warm-up")
            _ppo_fps(_make_ours, 64, 64, seed=0, torch_threads=torch_threads)
        acted: dict[str, float] = {}
        for rep in range(repeats):
            fig.say(f"repeat {rep + 1}/{repeats}")
            seed = 1000 * rep
            rng = np.random.default_rng(seed)
            actions = rng.uniform(-1.0, 1.0, (b["env_steps"], 6)).astype(np.float32)
            _measure_envs(fig, envs, bares, rendered, actions, seed, b)
            _measure_parts(fig, envs, ctl0, ticks, seed, b)
            acted = _measure_shields(fig, shielded, seed, b)
            if panda_env is not None:
                _measure_panda(fig, panda_env, rng, seed, b)
            _measure_training(fig, panda, seed, torch_threads, b)
    finally:
        for env in [*envs.values(), *rendered.values(), *bares.values(), *shielded.values()]:
            env.close()
        if panda_env is not None:
            panda_env.close()
    results = fig.summary()
    results["shield_note"] = shield_note(acted)
    results["rendered_note"] = RENDERED_NOTE
    results["panda_reach_note"] = None if panda else PANDA_MISSING_NOTE
    results["settings"] = {
        "repeats": repeats,
        "budget": budget,
        "env_id": ENV_ID,
        "panda_id": PANDA_ID,
        **b,
        "ppo": "SB3 PPO MlpPolicy, defaults except n_steps, FlattenObservation, device cpu; fps = timesteps / learn()",
        "ppo_torch_threads": torch_threads,
        "ratios": "per repeat, paired; ours over the baseline in steps/s, except env_over_bare_* = env tick time "
        "over bare tick time; then median/min/max",
    }
    results["machine"] = {**machine_facts(), "loadavg_1min_start": load_start, "loadavg_1min_end": _loadavg()}
    results["wall_s"] = time.perf_counter() - fig.t0
    fig.say(f"done in {results['wall_s']:.1f} s")
    return results


def shield_note(acted: dict[str, float]) -> str:
    """What the shield figures measured: the scene, and the fraction of the ticks each shield limited (last repeat)."""
    scenario, split = SHIELD_SCENARIO
    limited = ", ".join(f"{sh} {frac:.0%}" for sh, frac in acted.items())
    return (
        f"{scenario} ({split}), zero intent, the same episode under each shield; the ticks each shield limited "
        f"(last repeat): {limited}; the ratios are this shield's ms per step over none's in the same repeat"
    )


# -- output ----------------------------------------------------------------------------------
def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    if v >= 100:
        return f"{v:,.0f}"
    if v >= 10:
        return f"{v:.1f}"
    return f"{v:.3g}"


def format_table(results: dict[str, Any]) -> str:
    """A plain-text table of every figure (median, min, max, CPU-time median) with units, notes, machine."""
    rows = [("figure", "key", "median", "min", "max", "cpu-time", "unit")]
    spread = results.get("range") or {}
    cpu = results.get("cpu_time") or {}
    for key, unit, what in FIGURES:
        v = results.get(key)
        r = spread.get(key) or {}
        median = _fmt(v) if v is not None else "None"
        rows.append((what, key, median, _fmt(r.get("min")), _fmt(r.get("max")), _fmt(cpu.get(key)), unit))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    right = {2, 3, 4, 5}
    lines = []
    for n, row in enumerate(rows):
        cells = [c.rjust(widths[i]) if i in right else c.ljust(widths[i]) for i, c in enumerate(row)]
        lines.append("  ".join(cells).rstrip())
        if n == 0:
            lines.append("  ".join("-" * w for w in widths))
    s = results.get("settings", {})
    lines.append("")
    lines.append(
        f"budget {s.get('budget')}, repeats {s.get('repeats')}, {s.get('env_steps')} steps per measurement, "
        f"PPO n_steps {s.get('ppo_n_steps')}, {s.get('ppo_timesteps')} timesteps, "
        f"torch threads {s.get('ppo_torch_threads') or 'default'}; "
        f"wall {results.get('wall_s', 0):.1f} s"
    )
    lines.append("ratios: " + str(s.get("ratios")))
    lines.append(
        "cpu-time: the median from this thread's CPU time instead of wall time "
        "(robust to other processes in this machine, not to a busy host under a VM)"
    )
    if results.get("panda_reach_note"):
        lines.append("note: " + results["panda_reach_note"])
    if results.get("rendered_note"):
        lines.append("note: rendered_roi_steps_per_s, rendered_full_steps_per_s: " + results["rendered_note"])
    if results.get("shield_note"):
        lines.append("note: shield_*: " + results["shield_note"])
    m = results.get("machine", {})
    lines.append("machine: " + ", ".join(f"{k} {v}" for k, v in m.items()))
    return "\n".join(lines)
