"""One episode with any operator: the ``avnsi-gym run`` command's engine, and its video recorder."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from avnsi_gym.experiments.io import TempBeside, remove_stale_temporaries
from avnsi_gym.experiments.rollout import rollout
from avnsi_gym.operators import make_operator

INSET_PX = (240, 180)  # camera view inset (width, height) in the recorded video


def camera_view(
    x_trail_px: np.ndarray, x_d_px: np.ndarray, width_px: int, height_px: int, size_px: tuple[int, int] = INSET_PX
) -> np.ndarray:
    """A small RGB picture of the analytic camera: image frame, target (red cross), feature trail and dot (blue)."""
    w, h = size_px
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    img[[0, -1], :] = 0
    img[:, [0, -1]] = 0
    sx, sy = (w - 1) / width_px, (h - 1) / height_px

    def put(x, y, color, r):
        u, v = int(round(x * sx)), int(round(y * sy))
        img[max(v - r, 0) : min(v + r + 1, h), max(u - r, 0) : min(u + r + 1, w)] = color

    for x in x_trail_px[:-1]:
        put(x[0], x[1], (120, 160, 255), 0)
    u, v = int(round(x_d_px[0] * sx)), int(round(x_d_px[1] * sy))
    img[max(v - 6, 0) : min(v + 7, h), min(max(u, 0), w - 1)] = (220, 30, 30)
    img[min(max(v, 0), h - 1), max(u - 6, 0) : min(u + 7, w)] = (220, 30, 30)
    put(x_trail_px[-1][0], x_trail_px[-1][1], (20, 60, 220), 2)
    return img


class VideoRecorder:
    """Writes frames to ``path`` (``.mp4`` through imageio-ffmpeg, ``.gif`` through Pillow), atomically on close."""

    def __init__(self, path: str | Path, fps: float = 30.0):
        import imageio.v2 as imageio

        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".gif"):
            raise ValueError(f"--record needs a .mp4 or .gif path, got {self.path}")
        remove_stale_temporaries(self.path.parent)
        self._temp = TempBeside(self.path, suffix=self.path.suffix)  # imageio picks the format by the suffix
        kwargs = {"fps": fps}
        if self.path.suffix.lower() == ".mp4":
            kwargs.update(codec="libx264", macro_block_size=1, quality=6)
        else:
            kwargs = {"duration": 1.0 / fps, "loop": 0}
        try:
            self._writer = imageio.get_writer(self._temp.path, **kwargs)
        except Exception as exc:  # missing ffmpeg backend and the like
            self._temp.discard()
            raise ValueError(f"cannot write video {self.path}: {exc} (pip install imageio-ffmpeg for .mp4)") from None
        self.frames = 0

    def add(self, frame: np.ndarray) -> None:
        self._writer.append_data(frame)
        self.frames += 1

    def close(self, keep: bool = True) -> None:
        try:
            self._writer.close()
            if keep and self.frames:
                self._temp.commit()
        finally:
            self._temp.discard()  # nothing left to remove after a commit


def compose_frame(env: Any, x_trail_px: list[np.ndarray]) -> np.ndarray:
    """The third-person view with the camera view inset in its upper-right corner."""
    base = env.unwrapped
    scene = base.world.render_third_person()
    cam = base.true_camera
    inset = camera_view(np.asarray(x_trail_px), base.task.target(base.t_s), cam.width_px, cam.height_px)
    h, w = inset.shape[:2]
    scene[4 : 4 + h, -4 - w : -4] = inset
    return scene


def run_episode(
    env_id: str,
    scenario: str = "empty",
    operator: str = "none",
    operator_kwargs: dict | None = None,
    sim_mode: str = "kinematic",
    seed: int = 0,
    render: str | None = None,
    record: str | None = None,
    max_steps: int | None = None,
    env_kwargs: dict | None = None,
) -> dict[str, Any]:
    """Run one episode; returns ``info["episode_safety"]`` plus what was run, its steps and ``episode_return`` (the
    sum of the env's rewards)."""
    if render not in (None, "human"):
        raise ValueError(f"--render must be 'human' (or omitted), got {render!r}")
    if max_steps is not None and max_steps < 1:
        raise ValueError(f"--max-steps must be positive, got {max_steps}")
    kwargs = dict(env_kwargs or {})
    kwargs.update(scenario=scenario, sim_mode=sim_mode)
    if render == "human":
        kwargs["render_mode"] = "human"
    env = gym.make(env_id, **kwargs)
    recorder = None
    op = None
    completed = False
    try:
        op = make_operator(operator, env, **(operator_kwargs or {}))
        recorder = VideoRecorder(record, fps=env.unwrapped.metadata["render_fps"]) if record else None
        trail: list[np.ndarray] = []  # the feature's image path, drawn in the video's camera inset
        dt = env.unwrapped.dt_s
        t_wall = 0.0  # wall clock at the reset, for real-time pacing

        def on_step(step: int, info: dict[str, Any]) -> None:
            nonlocal t_wall
            if step == 0:
                t_wall = time.perf_counter()
            trail.append(info["x_px"])
            if recorder is not None and step > 0:
                recorder.add(compose_frame(env, trail))
            if render == "human":  # real time
                lag = t_wall + step * dt - time.perf_counter()
                if lag > 0:
                    time.sleep(lag)

        traj = rollout(env, op, seed, max_steps=max_steps, record=(), on_step=on_step)
        completed = True
        summary = env.unwrapped.episode_safety()
        return {
            "env": env_id,
            "scenario": scenario,
            "operator": operator,
            "sim_mode": sim_mode,
            "seed": seed,
            "steps": traj.steps,
            "episode_return": traj.total_reward,
            **summary,
        }
    finally:
        if recorder is not None:
            recorder.close(keep=completed)
        if op is not None and hasattr(op, "close"):
            op.close()
        env.close()


def format_summary(result: dict[str, Any]) -> str:
    """The episode summary as an aligned two-column table."""
    width = max(len(k) for k in result)
    lines = []
    for k, v in result.items():
        if isinstance(v, float):
            v = f"{v:.6g}"
        lines.append(f"{k:<{width}}  {v}")
    return "\n".join(lines)
