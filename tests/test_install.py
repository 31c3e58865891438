"""A normal install works: the finger URDF is package data, and a wheel built from this
tree, installed into a fresh virtual environment (no system site-packages, no editable
install; its dependencies from the package index), runs from a temporary folder.

The wheel test needs the package index (pip) and takes about a minute; it is marked
``install`` so that it can be selected (``-m install``) or left out (``-m "not install"``),
and it runs in the default suite, as ``.ci/run`` runs it.
"""

import os
import shutil
import subprocess
import venv
from pathlib import Path

import pytest

from maxwell_control.robots import FINGER_URDF, load_robot
from sim.physics.finger import FINGER_URDF_PATH, finger_urdf

ROOT = Path(__file__).resolve().parent.parent


def test_packaged_finger_urdf_is_the_generated_one():
    assert FINGER_URDF.parent.name == "data" and FINGER_URDF.parent.parent.name == (
        "maxwell_control"
    )
    text = finger_urdf()
    assert FINGER_URDF.read_text() == text, (
        "refresh: sim.physics.finger.write_finger_urdf(maxwell_control.robots.FINGER_URDF)"
    )
    assert FINGER_URDF_PATH.read_text() == text  # and the repository's urdf/finger.urdf
    assert load_robot("finger").source == str(FINGER_URDF)


def test_pyproject_ships_the_urdf_as_package_data():
    text = (ROOT / "pyproject.toml").read_text()
    assert "[tool.setuptools.package-data]" in text and '"data/*.urdf"' in text


def _ignore(folder, names):
    skip = {".git", ".venv", "out", "build", "dist", "__pycache__", ".pytest_cache"}
    return [n for n in names if n in skip or n.endswith(".egg-info")]


@pytest.mark.install
def test_wheel_installs_into_a_fresh_venv_and_runs(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=_ignore)  # build from a copy: the tree stays clean
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True, system_site_packages=False, clear=True).create(env_dir)
    py, bin_dir = env_dir / "bin" / "python", env_dir / "bin"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"

    def run(*cmd, cwd=tmp_path, timeout=900):
        proc = subprocess.run(
            [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
            timeout=timeout,
        )  # fmt: skip
        assert proc.returncode == 0, f"{cmd}: {proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        return proc.stdout

    run(py, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp_path / "wheels", src)
    wheel = next((tmp_path / "wheels").glob("maxwell_control-*.whl"))
    run(py, "-m", "pip", "install", "-q", wheel)
    work = tmp_path / "work"
    work.mkdir()
    out = run(
        py, "-c",
        "import maxwell_control, sim; from maxwell_control import load_robot; "
        "r = load_robot('finger'); print(maxwell_control.__file__); print(sim.__file__); "
        "print(r.source); print(r.nv, r.ee_frame)",
        cwd=work,
    )  # fmt: skip
    lines = out.splitlines()
    for line in lines[:3]:  # the installed copy, not this checkout
        assert line.startswith(str(env_dir)), lines
    assert lines[3] == "2 fingertip"
    run(bin_dir / "maxwell-sim", "run", "--scenario", "fig5", "--html", "--out", "fig5",
        "--quiet", cwd=work)  # fmt: skip
    assert (work / "fig5" / "metrics.json").is_file()
    assert (work / "fig5" / "html" / "fig5_friction.html").stat().st_size > 100_000
    run(bin_dir / "maxwell-sim", "run", "--robot", "ur5", "--duration", "0.5", "--out", "ur5",
        "--quiet", cwd=work)  # fmt: skip
    assert (work / "ur5" / "metrics.json").is_file() and (work / "ur5" / "ur5_push.png").is_file()
