"""tools/time_floor.py: the oracle obstacle tracks and one searched episode."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tf():
    sys.path.insert(0, str(ROOT / "tools"))
    spec = importlib.util.spec_from_file_location("time_floor", ROOT / "tools" / "time_floor.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_oracle_tracks_interpolate_the_replayed_positions(tf):
    from avnsi_gym.scene.scenarios import ObstacleSpec

    spec = ObstacleSpec(name="f", shape="capsule", position_m=[0, 0, 0], radius_m=0.05, length_m=0.2,
                        orientation_rpy_rad=[np.pi / 2, 0.0, 0.0])  # fmt: skip
    t = np.arange(1, 31) / 30.0
    pos = np.stack([t, 2 * t, np.zeros_like(t)], 1)[:, None]  # (T, 1, 3): moving at (1, 2, 0) m/s
    ts, (track,) = tf.oracle_tracks({"t": t, "obs_pos": pos, "specs": [spec]}, 0.2, 0.9, 0.1)
    np.testing.assert_allclose(ts, 0.2 + 0.1 * np.arange(8))
    centre = 0.5 * (track.a_m + track.b_m)
    np.testing.assert_allclose(centre, np.stack([ts, 2 * ts, 0 * ts], 1), atol=1e-12)
    np.testing.assert_allclose(track.b_m - track.a_m, np.broadcast_to([0.0, -0.2, 0.0], (8, 3)), atol=1e-12)
    assert track.radius_m == 0.05


def test_an_avoidable_episode_has_a_path(tf, tmp_path, capsys):
    """Held-out moving_human episode 4: `none` collides, the oracle search finds a path; the JSON says so."""
    out = tmp_path / "tf.json"
    assert tf.main(["--episode-index", "4", "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    ep = res["results"]["4"]
    assert ep["none_collided"] and ep["avoidable"] and ep["margin_m"] >= 0.0 and ep["r_drift_m"] < 0.01
    assert (
        res["no_path"] == res["no_path_within_tolerance"] == []
        and res["k"] == 0
        and res["speed_limit_rad_s"] == pytest.approx(6**0.5 * 0.5)
    )
    assert "no path at margin 0" in capsys.readouterr().out
