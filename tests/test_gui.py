"""The PyBullet GUI path (render_mode="human", gui_sliders) under a virtual X server, when one is installed."""

import os
import shutil
import subprocess
import sys

import pytest

CODE = """
import gymnasium as gym, avnsi_gym, numpy as np
from avnsi_gym.operators import make_operator
env = gym.make("avnsi_gym/NullSpaceReach-v0", render_mode="human", scenario="paper_task1_coworker")
client = env.unwrapped.world.client
assert client.getConnectionInfo()["connectionMethod"] == 1  # pybullet.GUI
op = make_operator("gui_sliders", env)
obs, info = env.reset(seed=0)
op.reset(0)
for _ in range(90):
    a = op.act(obs, info)
    assert a.shape == (6,) and np.all(a == 0.0)  # sliders start at zero intent
    obs, r, term, trunc, info = env.step(a)
assert info["task_error_px"] < 50.0
env.close()
env.close()
print("GUI-OK")
"""


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="needs xvfb (apt-get install xvfb; .ci/run installs it)")
def test_human_render_mode_with_gui_sliders_under_xvfb():
    proc = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", sys.executable, "-c", CODE],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0 and "GUI-OK" in proc.stdout, proc.stderr[-3000:]


def test_human_render_mode_without_a_display_is_a_clear_error():
    """Without DISPLAY PyBullet's GUI would print "cannot connect to X server" and end the process."""
    code = (
        "import gymnasium as gym, avnsi_gym\n"
        "try:\n"
        "    gym.make('avnsi_gym/NullSpaceReach-v0', render_mode='human')\n"
        "except RuntimeError as exc:\n"
        "    print('ERR:', exc)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "ERR:" in proc.stdout and "DISPLAY is not set" in proc.stdout and "xvfb-run" in proc.stdout, proc.stdout
