"""The wheel carries the URDF and configs: build it and load the env from outside the source tree."""

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(ROOT)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (whl,) = out.glob("avnsi_gym-*.whl")
    return whl


def test_wheel_contains_assets_and_configs(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "avnsi_gym/_assets/ur5/ur5.urdf" in names
    assert "avnsi_gym/_assets/marker/marker_plate.obj" in names
    assert "avnsi_gym/_agents/dagger_push/model.zip" in names  # the default surrogate operator
    assert "avnsi_gym/_agents/residual_ppo/model.zip" in names
    assert "avnsi_gym/sensing/render.py" in names
    for cfg in (
        "controller/default.yaml",
        "controller/paper_literal.yaml",
        "env/reach.yaml",
        "env/track.yaml",
        "camera/default.yaml",
        "operators/paper.yaml",
    ):
        assert f"avnsi_gym/_configs/{cfg}" in names, cfg
    assert any(n.endswith("entry_points.txt") for n in names)


def test_wheel_contains_every_module_of_the_source_tree(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    source = {str(p.relative_to(ROOT)) for p in (ROOT / "avnsi_gym").rglob("*.py")}
    missing = sorted(source - names)
    assert not missing, f"modules left out of the wheel (add their package to pyproject.toml): {missing}"


def test_env_loads_from_the_installed_wheel(wheel, tmp_path):
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    # -S: no site module, so no .pth file (and no editable-install finder) points back at the source tree;
    # the dependencies come from this interpreter's site-packages, after the wheel's own files.
    deps = sysconfig.get_paths()["purelib"]
    code = (
        "import gymnasium as gym, avnsi_gym, pathlib;"
        f"assert pathlib.Path(avnsi_gym.__file__).is_relative_to({str(site)!r}), avnsi_gym.__file__;"
        "e = gym.make('avnsi_gym/NullSpaceReach-v0'); e.reset(seed=0);"
        "print(e.step(e.action_space.sample())[4]['task_error_px']); e.close()"
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(site), deps]))
    proc = subprocess.run([sys.executable, "-S", "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    float(proc.stdout.strip().splitlines()[-1])
