"""Benchmark the rendered camera on the paper's Task 1 at 1440x1080 (issue: rendered camera, item 5).

One run measures, on ``gym.make("avnsi_gym/NullSpaceReach-v0", camera_mode="rendered")``:

* per operator (``none`` and the paper's input ``paper``), one Task 1 episode (``--ticks``, default 900 = 30 s)
  in the Task 1 scenario: the detection error ``|info["x_px"] - info["x_true_px"]|`` (the measured point
  against the true camera's analytic projection of r) over the ticks where the marker was measured
  (median, 95th percentile, max), how many ticks it was measured, the facing cosine's minimum, the final
  true image error, and the env steps per second of the episode (ROI rendering);
* the full-frame figure in the same run: ``--full-ticks`` steps with the window set to the whole sensor;
* Task 1 with 1 px pixel noise (``sensor.faults.pixel_noise_std_px = 1``): the true image error after the run.

    python tools/bench_rendered.py --seed 0 --out bench_rendered.json

Prints a table and, with ``--out``, writes the figures as JSON (atomically).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402

import avnsi_gym  # noqa: E402,F401  (registers the env IDs)
from avnsi_gym.experiments.io import atomic_write_json  # noqa: E402
from avnsi_gym.operators import make_operator  # noqa: E402
from avnsi_gym.sim.world import quiet_c_stdout  # noqa: E402

ENV_ID = "avnsi_gym/NullSpaceReach-v0"
SCENARIO = "paper_task1_coworker"
FULL_FRAME_SENSOR = {"roi_min_px": 4096, "roi_max_px": 4096}


def episode(operator: str, seed: int, ticks: int, sensor: dict | None = None) -> dict:
    """One rendered Task 1 episode; detection error statistics and its speed."""
    kw = {"sensor": sensor} if sensor is not None else {}
    with quiet_c_stdout():
        env = gym.make(ENV_ID, camera_mode="rendered", scenario=SCENARIO, **kw)
    try:
        obs, info = env.reset(seed=seed)
        op = make_operator(operator, env)
        op.reset(seed)
        errors, facing = [], []
        t0 = time.perf_counter()
        for _ in range(ticks):
            obs, _, terminated, truncated, info = env.step(op.act(obs, info))
            facing.append(info["marker_facing_cos"])
            if info["feature_visible"]:
                errors.append(float(np.linalg.norm(info["x_px"] - info["x_true_px"])))
            if terminated or truncated:
                break
        wall = time.perf_counter() - t0
        n = len(facing)
        err = np.asarray(errors)
        true_error = float(np.linalg.norm(info["x_true_px"] - info["x_d_px"]))
        return {
            "operator": operator,
            "ticks": n,
            "visible_ticks": int(err.size),
            "error_median_px": float(np.median(err)) if err.size else None,
            "error_p95_px": float(np.percentile(err, 95)) if err.size else None,
            "error_max_px": float(err.max()) if err.size else None,
            "facing_cos_min": float(min(facing)),
            "final_true_error_px": true_error,
            "steps_per_s": n / wall,
        }
    finally:
        env.close()


def full_frame_steps_per_s(seed: int, ticks: int) -> float:
    with quiet_c_stdout():
        env = gym.make(ENV_ID, camera_mode="rendered", scenario=SCENARIO, sensor=FULL_FRAME_SENSOR)
    try:
        env.reset(seed=seed)
        a = np.zeros(6, dtype=np.float32)
        t0 = time.perf_counter()
        for _ in range(ticks):
            env.step(a)
        return ticks / (time.perf_counter() - t0)
    finally:
        env.close()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--ticks", type=int, default=900, help="ticks per Task 1 episode (900 = 30 s)")
    p.add_argument("--full-ticks", type=int, default=10, help="full-frame ticks timed")
    p.add_argument("--noise-ticks", type=int, default=300, help="ticks of the 1 px noise run")
    p.add_argument("--out", type=Path, default=None, help="write the figures here as JSON")
    args = p.parse_args(argv)
    if min(args.ticks, args.full_ticks, args.noise_ticks) < 1:
        p.error("tick counts must be positive")
    load0 = os.getloadavg()[0]
    rows = []
    for op in ("none", "paper"):
        print(f"[bench_rendered] Task 1, operator {op}, {args.ticks} ticks ...", file=sys.stderr, flush=True)
        rows.append(episode(op, args.seed, args.ticks))
    print(f"[bench_rendered] full frame, {args.full_ticks} ticks ...", file=sys.stderr, flush=True)
    full = full_frame_steps_per_s(args.seed, args.full_ticks)
    print(f"[bench_rendered] 1 px pixel noise, {args.noise_ticks} ticks ...", file=sys.stderr, flush=True)
    noisy = episode("none", args.seed, args.noise_ticks, sensor={"faults": {"pixel_noise_std_px": 1.0}})
    result = {
        "env_id": ENV_ID,
        "scenario": SCENARIO,
        "seed": args.seed,
        "resolution_px": [1440, 1080],
        "episodes": rows,
        "roi_steps_per_s": rows[0]["steps_per_s"],
        "full_frame_steps_per_s": full,
        "noise_1px_final_true_error_px": noisy["final_true_error_px"],
        "machine": {
            "cpu_count": os.cpu_count(),
            "python": platform.python_version(),
            "loadavg_1min_start": load0,
            "loadavg_1min_end": os.getloadavg()[0],
        },
    }
    print(f"{'operator':9s} {'ticks':>5s} {'visible':>7s} {'median':>8s} {'p95':>8s} {'max':>8s} {'steps/s':>8s}")
    for r in rows:
        print(
            f"{r['operator']:9s} {r['ticks']:5d} {r['visible_ticks']:7d} {r['error_median_px']:8.3f} "
            f"{r['error_p95_px']:8.3f} {r['error_max_px']:8.3f} {r['steps_per_s']:8.1f}"
        )
    print(f"errors in px against the analytic projection; full frame {full:.2f} steps/s in the same run")
    print(f"1 px pixel noise: true image error {noisy['final_true_error_px']:.2f} px after {noisy['ticks']} ticks")
    print(f"load average {load0:.2f} -> {result['machine']['loadavg_1min_end']:.2f}")
    if args.out is not None:
        atomic_write_json(args.out, result)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
