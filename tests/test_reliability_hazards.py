"""Reliability: hazards of the control law (docs/architecture.md, "Controller hazards").

An unreachable target, the upright singular start, a joint at its limit, a depth estimate of 5 % of the
truth or of the wrong sign, a marker out of view, persistent saturation and task gains at the edge of their
allowed range. In every case, on every tick:

* the command stays within the joint-speed limit (``max |info["u"]| <= pi + 1e-9``);
* the estimates stay inside their norm balls (``|theta_hat| <= theta_norm_bound_factor |theta_hat(0)|``)
  and do not change on a tick whose ``adaptation_frozen`` names a reason (the z_min projection aside);
* ``z_hat >= z_min``;
* the flags say what happened: ``saturated`` matches the unsaturated command, ``feature_visible`` matches
  the true camera, an invisible marker or a clipped joint freezes adaptation, ``sigma_min_J`` is reported;
* everything returned is finite and the observation lies in the observation space.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import avnsi_gym  # noqa: F401
from avnsi_gym.config import ConfigError
from avnsi_gym.control import AdaptiveVisionController, ControllerConfig
from avnsi_gym.robot.ur5 import JOINT_LIMIT_RAD, fk_dh, position_jacobian_dh
from avnsi_gym.sensing.camera import CameraConfig, PinholeCamera, sample_initial_estimates
from tests.helpers import Q_START, finite_everywhere, random_camera

UPRIGHT = np.array([0.0, -np.pi / 2, 0.0, -np.pi / 2, 0.0, 0.0])


class Checked:
    """Steps an env and asserts the per-tick invariants; keeps what the tests look at afterwards."""

    def __init__(self, env, theta_z0=None, theta_k0=None):
        self.env = env
        self.base = env.unwrapped
        c = self.base.controller
        cfg = c.config
        tz0 = c.theta_z_hat if theta_z0 is None else theta_z0
        tk0 = c.theta_k_hat if theta_k0 is None else theta_k0
        self.bound_z = cfg.theta_norm_bound_factor * max(np.linalg.norm(tz0), 1e-9)
        self.bound_k = cfg.theta_norm_bound_factor * max(np.linalg.norm(tk0), 1e-9)
        self.norm_z0, self.norm_k0 = float(np.linalg.norm(tz0)), float(np.linalg.norm(tk0))
        self.limit = cfg.max_joint_speed_rad_s
        self.z_min = cfg.z_min_m
        self.infos: list[dict] = []
        self.max_ratio_z = self.max_ratio_k = 0.0

    def step(self, action) -> dict:
        base, c = self.base, self.base.controller
        tz, tk = c.theta_z_hat.copy(), c.theta_k_hat.copy()
        obs, reward, terminated, truncated, info = self.env.step(action)
        tick = len(self.infos)
        where = f"tick {tick}: frozen={info['adaptation_frozen']!r}"
        assert finite_everywhere(obs) and math.isfinite(reward) and finite_everywhere(info), (
            f"{where}: non-finite output {[k for k, v in info.items() if not finite_everywhere(v)]}"
        )
        space = self.env.observation_space
        outside = [k for k, v in obs.items() if not space[k].contains(v)]
        assert not outside, f"{where}: observation outside the space: {outside}"
        # the joint-speed limit, and the saturation flag tells the truth
        assert np.max(np.abs(info["u"])) <= self.limit + 1e-9, f"{where}: |u| = {np.max(np.abs(info['u']))}"
        raw = np.max(np.abs(info["u_T"] + info["u_N"]))
        assert info["saturated"] == bool(raw > self.limit), f"{where}: saturated={info['saturated']}, raw |u| {raw}"
        assert isinstance(info["sigma_min_J"], float) and info["sigma_min_J"] >= 0.0
        assert isinstance(info["adaptation_frozen"], str)
        # bounded estimates, z_hat >= z_min
        nz, nk = np.linalg.norm(c.theta_z_hat), np.linalg.norm(c.theta_k_hat)
        assert nz <= self.bound_z * (1 + 1e-9) and nk <= self.bound_k * (1 + 1e-9), f"{where}: |theta| {nz}, {nk}"
        self.max_ratio_z = max(self.max_ratio_z, nz / self.norm_z0)
        self.max_ratio_k = max(self.max_ratio_k, nk / self.norm_k0)
        assert info["depth_hat_m"] >= self.z_min - 1e-12, f"{where}: z_hat = {info['depth_hat_m']}"
        # frozen means frozen: only the z_min projection may move theta_z
        if info["adaptation_frozen"]:
            np.testing.assert_array_equal(c.theta_k_hat, tk, err_msg=f"{where}: theta_k moved while frozen")
            if info["depth_hat_m"] > self.z_min + 1e-9:
                np.testing.assert_array_equal(c.theta_z_hat, tz, err_msg=f"{where}: theta_z moved while frozen")
        # feature_visible is what the true camera sees; an unseen marker or a clipped joint freezes adaptation
        cam, r = base.true_camera, base.feature_position_m()
        seen = bool(cam.depth(r) > 0 and cam.in_image(cam.project(r)))
        assert info["feature_visible"] == seen, where
        if not info["feature_visible"] or info["joint_limit_clipped"]:
            assert info["adaptation_frozen"], (
                f"{where}: adapted although visible={seen}, clipped={info['joint_limit_clipped']}"
            )
        self.infos.append(info)
        return info

    def run(self, n: int, action=None) -> list[dict]:
        a = np.zeros(6) if action is None else action
        for _ in range(n):
            self.step(a(len(self.infos)) if callable(a) else a)
        return self.infos

    def errors(self) -> np.ndarray:
        return np.array([i["task_error_px"] for i in self.infos])


# -- unreachable target -------------------------------------------------------------------------
FAR_TARGETS = [[1e5, -1e5], [-1e5, 1e5], [3000.0, 540.0], [720.0, -5000.0]]


@pytest.mark.parametrize("target", FAR_TARGETS, ids=lambda t: f"{t[0]:g},{t[1]:g}")
@pytest.mark.parametrize("seed", [0, 1])
def test_unreachable_target_keeps_the_guards(make_env, target, seed):
    env = make_env(env_config={"target_px": target})
    env.reset(seed=seed)
    run = Checked(env)
    infos = run.run(360)
    assert any(i["saturated"] for i in infos), "an unreachable target must drive the command into saturation"
    # the error cannot fall to zero: adaptation has stopped by the end, and says why
    tail = infos[-60:]
    assert all(i["adaptation_frozen"] for i in tail), {i["adaptation_frozen"] for i in tail}


@pytest.mark.parametrize("target", FAR_TARGETS, ids=lambda t: f"{t[0]:g},{t[1]:g}")
@pytest.mark.parametrize("seed", [0, 1])
def test_unreachable_target_does_not_wind_up_the_estimates(make_env, target, seed):
    """The norm ball is the last resort, not the wind-up guard: with a target the image can never show, the
    estimates must not run off. Bound stated here: |theta_hat| stays within 2x its initial norm (a normal
    Task 1 episode stays within 1.5x; the ball allows 10x)."""
    env = make_env(env_config={"target_px": target})
    env.reset(seed=seed)
    run = Checked(env)
    run.run(120)
    assert run.max_ratio_z <= 2.0 and run.max_ratio_k <= 2.0, (
        f"estimates wound up: |theta_z| reached {run.max_ratio_z:.2f}x, |theta_k| {run.max_ratio_k:.2f}x the "
        f"initial norm (depth estimate up to {max(i['depth_hat_m'] for i in run.infos):.1f} m, true "
        f"{run.infos[0]['depth_true_m']:.2f} m)"
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_normal_episode_estimates_stay_well_inside_the_wind_up_bound(make_env, seed):
    """The reference for the bound above: the paper's Task 1 with its operator."""
    from avnsi_gym.operators import make_operator

    env = make_env()
    obs, info = env.reset(seed=seed)
    op = make_operator("paper", env)
    run = Checked(env)
    for _ in range(900):
        info = run.step(op.act(obs, info))
    assert run.max_ratio_z <= 1.5 and run.max_ratio_k <= 1.5
    assert run.errors()[-30:].max() < 1.0


# -- singular start -------------------------------------------------------------------------------------
@pytest.mark.parametrize("sim_mode", ["kinematic", "dynamic"])
@pytest.mark.parametrize("seed", [0, 1])
def test_upright_singular_start(make_env, sim_mode, seed):
    env = make_env(sim_mode=sim_mode)
    _, info0 = env.reset(seed=seed, options={"q_start_rad": UPRIGHT})
    cfg = env.unwrapped.controller.config
    assert info0["sigma_min_J"] < cfg.damping_sigma_threshold_m, info0["sigma_min_J"]
    run = Checked(env)
    infos = run.run(300, action=lambda k: np.full(6, 0.3) if k < 60 else np.zeros(6))
    assert infos[0]["sigma_min_J"] < cfg.damping_sigma_threshold_m
    assert "singular" in infos[0]["adaptation_frozen"], infos[0]["adaptation_frozen"]
    assert run.errors()[-30:].max() < 5.0, "the damped inverse must get the arm out of the singularity"


# -- joint limit ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("sim_mode", ["kinematic", "dynamic"])
@pytest.mark.parametrize("joint", range(6))
def test_joint_at_its_limit_pushed_further(make_env, sim_mode, joint):
    q0 = Q_START.copy()
    q0[joint] = 2 * np.pi - 1e-3
    push = np.zeros(6)
    push[joint] = 1.0
    env = make_env(sim_mode=sim_mode)
    env.reset(seed=0, options={"q_start_rad": q0})
    run = Checked(env)
    infos = run.run(150, action=push)
    tol = 1e-9 if sim_mode == "kinematic" else 5e-3  # PyBullet's limits are soft in dynamic mode
    worst = max(np.max(np.abs(i["q"])) for i in infos)
    assert worst <= JOINT_LIMIT_RAD + tol, f"a joint went {worst - JOINT_LIMIT_RAD:.2e} rad past its limit"
    for i in infos:
        if i["joint_limit_clipped"]:
            assert i["adaptation_frozen"], "adaptation ran on a tick that clipped a joint"
    if joint >= 3:  # the wrist pushes pass the null space: the limit is reached and reported
        assert any(i["joint_limit_clipped"] for i in infos)


# -- depth estimate hazards ------------------------------------------------------------------------------------
@pytest.mark.parametrize("factor", [0.05, -1.0, -0.05], ids=["5%", "wrong-sign", "wrong-sign-5%"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bad_initial_depth_estimate_in_the_env(make_env, factor, seed):
    env = make_env()
    env.reset(seed=seed)
    base = env.unwrapped
    c = base.controller
    tz_reset, tk_reset = c.theta_z_hat.copy(), c.theta_k_hat.copy()
    c.theta_z_hat = factor * base.theta_z_true
    run = Checked(env, theta_z0=tz_reset, theta_k0=tk_reset)
    run.run(450)
    assert run.errors()[-30:].max() < 5.0, "the loop must recover from a bad depth estimate"


@pytest.mark.parametrize("factor", [0.05, -1.0, -0.05, 0.0], ids=["5%", "wrong-sign", "wrong-sign-5%", "zero"])
@pytest.mark.parametrize("seed", [0, 1])
def test_bad_initial_depth_estimate_controller_alone(factor, seed):
    """The controller built directly (pure numpy closed loop, exact kinematics): z_hat >= z_min from the first
    sample, |u| <= the limit, estimates inside the ball, convergence."""
    rng = np.random.default_rng(seed)
    cam = random_camera(rng)
    cfg = ControllerConfig()
    tz0, tk0 = sample_initial_estimates(rng, cam, CameraConfig(), cfg.image_scale_px, cfg.n_k)
    tz0 = factor * cam.theta_z(cfg.image_scale_px) if factor else np.zeros(4)
    dt = 1 / 30
    ctl = AdaptiveVisionController(cfg, dt, cam.center_px)
    ctl.reset(tz0, tk0)
    # the documented ball |theta| <= 10 |theta(0)| is empty for theta(0) = 0 (and then cannot hold with z >= z_min):
    # for the zero estimate only z_min, the speed limit and finiteness are checked
    bound_z = cfg.theta_norm_bound_factor * np.linalg.norm(tz0) if factor else np.inf
    bound_k = cfg.theta_norm_bound_factor * np.linalg.norm(tk0)
    q = Q_START.copy()
    x_d = np.array([720.0, 540.0])
    err = []
    for _ in range(600):
        r = fk_dh(q)
        x = cam.project(r)
        ctl.observe(x, r, x_d, measured=True)
        assert ctl.depth_hat_m >= cfg.z_min_m - 1e-12, ctl.depth_hat_m
        assert np.linalg.norm(ctl.theta_z_hat) <= bound_z * (1 + 1e-9)
        assert np.linalg.norm(ctl.theta_k_hat) <= bound_k * (1 + 1e-9)
        out = ctl.command(position_jacobian_dh(q), np.zeros(6))
        assert np.all(np.isfinite(out.u)) and np.max(np.abs(out.u)) <= cfg.max_joint_speed_rad_s + 1e-9
        q = q + dt * out.u
        err.append(float(np.linalg.norm(x - x_d)))
    if factor != 0.0:
        assert max(err[-30:]) < 5.0, max(err[-30:])


def test_z_min_is_kept_for_a_larger_z_min(make_env):
    env = make_env(controller_overrides={"z_min_m": 1.0})
    env.reset(seed=3)
    c = env.unwrapped.controller
    tz_reset = c.theta_z_hat.copy()
    c.theta_z_hat = -c.theta_z_hat
    run = Checked(env, theta_z0=tz_reset)
    run.run(200)
    assert min(i["depth_hat_m"] for i in run.infos) >= 1.0 - 1e-12


# -- marker out of view --------------------------------------------------------------------------------------------
def _camera_like(env, R, position):
    cam = env.unwrapped.true_camera
    return PinholeCamera(cam.K, R, -R @ position, cam.width_px, cam.height_px)


def test_marker_behind_the_camera(make_env):
    probe = make_env()
    probe.reset(seed=0)
    cam, r0 = probe.unwrapped.true_camera, probe.unwrapped.feature_position_m()
    R_away = np.diag([-1.0, 1.0, -1.0]) @ cam.R  # turned around: the marker is behind it
    away = _camera_like(probe, R_away, cam.position_m)
    probe.close()
    assert away.depth(r0) < 0
    env = make_env(fixed_camera=away)
    _, info0 = env.reset(seed=0)
    assert not info0["feature_visible"] and finite_everywhere(info0)
    run = Checked(env)
    infos = run.run(90, action=np.full(6, 0.5))
    assert not any(i["feature_visible"] for i in infos)
    assert all(i["adaptation_frozen"] == "feature not measured" for i in infos)
    # never measured: no task motion at all, only the operator's null-space motion
    assert max(np.max(np.abs(i["u_T"])) for i in infos) == 0.0


def test_marker_on_the_camera_plane_gives_finite_outputs(make_env):
    """The marker in the camera's principal plane (depth exactly 0) projects to +-inf: nothing inf may leak out."""
    probe = make_env()
    probe.reset(seed=0)
    cam, r0 = probe.unwrapped.true_camera, probe.unwrapped.feature_position_m()
    side = np.cross(cam.R[2], [0.0, 0.0, 1.0])
    plane = _camera_like(probe, cam.R, r0 + 0.3 * side / np.linalg.norm(side))  # optical centre beside the marker
    probe.close()
    assert abs(plane.depth(r0)) < 1e-9
    env = make_env(fixed_camera=plane)
    with np.errstate(divide="ignore", invalid="ignore"):
        _, info0 = env.reset(seed=0)
        assert finite_everywhere(info0), {k: v for k, v in info0.items() if not finite_everywhere(v)}
        assert not info0["feature_visible"]
        run = Checked(env)
        run.run(30, action=np.full(6, 0.5))


@pytest.mark.parametrize("seed", [0, 3])
def test_marker_leaving_the_image_freezes_the_estimates(make_env, seed):
    env = make_env(env_config={"target_px": [1700.0, 540.0]})  # just right of the 1440 px image
    env.reset(seed=seed)
    run = Checked(env)
    infos = run.run(240)
    hidden = [k for k, i in enumerate(infos) if not i["feature_visible"]]
    assert hidden, "the marker should leave the image on its way to the target"
    for k in hidden:
        assert infos[k]["adaptation_frozen"] == "feature not measured"


# -- saturation and gains ------------------------------------------------------------------------------------
def test_persistent_saturation_freezes_adaptation(make_env):
    env = make_env(controller_overrides={"max_joint_speed_rad_s": 0.05, "windup_saturation_s": 1.0})
    env.reset(seed=0)
    run = Checked(env)
    infos = run.run(150)
    n = int(round(1.0 * 30))
    assert all(i["saturated"] for i in infos)
    assert all(i["adaptation_frozen"] == "persistent saturation" for i in infos[n:]), {
        i["adaptation_frozen"] for i in infos[n:]
    }


@pytest.mark.parametrize("K", [25.0, 50.0, 100.0])
@pytest.mark.parametrize("seed", [0, 5])
def test_task_gain_the_config_accepts_does_not_chatter_at_the_speed_limit(make_env, K, seed):
    """At 30 Hz the discrete loop q+ = q + dt u has gain K_p dt (times z_hat/z): from K_p ~ 25 some cameras end in
    a saturated limit cycle at full joint speed, ~30 px from the target, forever. A K_p the config accepts must
    converge; otherwise the config must reject it, naming K_p."""
    try:
        env = make_env(controller_overrides={"K_p": [K, K]})
    except ConfigError as exc:
        assert "K_p" in str(exc)
        return
    env.reset(seed=seed)
    run = Checked(env)
    infos = run.run(450)
    tail = infos[-60:]
    assert max(i["task_error_px"] for i in tail) < 5.0 and not any(i["saturated"] for i in tail), (
        f"K_p = {K}: still {max(i['task_error_px'] for i in tail):.1f} px off after 15 s, saturated on "
        f"{sum(i['saturated'] for i in tail)} of the last 60 ticks"
    )
