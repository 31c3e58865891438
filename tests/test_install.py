"""A normal install works: the finger URDF is package data, and a wheel built from this
tree, installed into a fresh virtual environment (no system site-packages, no editable
install; its dependencies from the package index), runs from a temporary folder: first
alone (the control library, without the simulator's packages; ``maxwell-sim`` says which
extra to install), then with the ``sim`` extra (the simulator and ``maxwell-sim``).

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

import maxwell_control
from maxwell_control import ParameterError
from maxwell_control.robots import FINGER_URDF, HAND_URDF, load_robot
from sim.physics import finger as finger_module
from sim.physics import hand as hand_module
from sim.physics.finger import FINGER_URDF_PATH, finger_urdf, write_finger_urdf
from sim.physics.hand import HAND_URDF_PATH, hand_urdf, write_hand_urdf

ROOT = Path(__file__).resolve().parent.parent
PACKAGE_DATA = Path(maxwell_control.__file__).resolve().parent / "data"


@pytest.mark.parametrize(
    ("shipped", "sim_path", "generate", "name"),
    [
        (FINGER_URDF, FINGER_URDF_PATH, finger_urdf, "finger.urdf"),
        (HAND_URDF, HAND_URDF_PATH, hand_urdf, "hand.urdf"),
    ],
    ids=["finger", "hand"],
)
def test_shipped_robot_files_are_package_data_equal_to_the_generated_and_the_source(
    shipped, sim_path, generate, name
):
    # sim's path is the shipped file, inside the package: it exists after a normal install
    assert sim_path == shipped == PACKAGE_DATA / name and shipped.is_file()
    text = generate()
    assert shipped.read_text() == text, f"refresh: sim.physics.{name[:-5]}.write_{name[:-5]}_urdf()"
    assert (ROOT / "urdf" / name).read_text() == text  # the documented source in the repository


def test_the_finger_loads_from_the_package_data():
    assert load_robot("finger").source == str(FINGER_URDF)


@pytest.mark.parametrize("write", [write_finger_urdf, write_hand_urdf], ids=["finger", "hand"])
def test_the_writers_refresh_both_committed_copies_or_write_the_path_given(
    write, tmp_path, monkeypatch
):
    name = "finger.urdf" if write is write_finger_urdf else "hand.urdf"
    source, packaged = tmp_path / "urdf", tmp_path / "data"
    source.mkdir()
    packaged.mkdir()
    (source / "README.md").write_text("the documented source\n")
    monkeypatch.setattr(finger_module, "URDF_DIR", source)  # a stand-in checkout
    target = "FINGER_URDF" if name == "finger.urdf" else "HAND_URDF"
    module = finger_module if name == "finger.urdf" else hand_module
    monkeypatch.setattr(module, target, packaged / name)
    written = write()
    assert written == (source / name, packaged / name)
    assert (source / name).read_text() == (packaged / name).read_text() != ""
    one = write(tmp_path / "elsewhere.urdf")
    assert one == (tmp_path / "elsewhere.urdf",) and one[0].read_text().startswith("<?xml")
    monkeypatch.setattr(finger_module, "URDF_DIR", tmp_path / "no_checkout" / "urdf")
    with pytest.raises(ParameterError) as info:  # a normal install: no copies to refresh
        write()
    assert info.value.name == "path" and "not a source checkout" in str(info.value)


def test_pyproject_ships_the_urdf_as_package_data():
    text = (ROOT / "pyproject.toml").read_text()
    assert "[tool.setuptools.package-data]" in text and '"data/*.urdf"' in text


#: Run in the base install: which sim-extra modules exist, a control step's torque, the
#: inspect_urdf error (yourdfpy is in the sim extra).
BASE_INSTALL_CHECK = """
import importlib.util

import numpy as np

from maxwell_control import *

print([m for m in ("matplotlib", "meshcat", "yourdfpy") if importlib.util.find_spec(m)])
robot = load_robot("finger")
model = MaxwellModel(M_d=[0.5, 0.5], K_d=[100, 100], C_d=[2, 2])
ctrl = PlasticDeformationController(robot, model, dt=1e-3, ipl=True)
q = np.array(robot_spec("finger").q0)
ctrl.reset(q)
tau = ctrl.step(q, np.zeros(2), force_world=np.array([0.2, 0.2]))
print(bool(np.isfinite(tau).all() and np.abs(tau).max() > 0))
try:
    inspect_urdf(robot.source)
except MissingDependencyError as exc:
    print(exc)
"""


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

    def call(*cmd, cwd=tmp_path, timeout=900, status=0) -> subprocess.CompletedProcess:
        proc = subprocess.run(
            [str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True,
            timeout=timeout,
        )  # fmt: skip
        assert proc.returncode == status, f"{cmd}: {proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
        return proc

    def run(*cmd, cwd=tmp_path, timeout=900) -> str:
        return call(*cmd, cwd=cwd, timeout=timeout).stdout

    run(py, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp_path / "wheels", src)
    wheel = next((tmp_path / "wheels").glob("maxwell_control-*.whl"))
    work = tmp_path / "work"
    work.mkdir()

    # the base install, as on a robot computer: the control library, no simulator packages
    run(py, "-m", "pip", "install", "-q", wheel)
    out = run(py, "-c", BASE_INSTALL_CHECK, cwd=work)
    installed, torque, inspect = out.splitlines()
    assert installed == "[]"  # none of the simulator's packages came with the base install
    assert torque == "True"  # a control step gives a finite, nonzero torque
    assert "yourdfpy" in inspect and inspect.endswith('pip install "maxwell-control[sim]"')
    no_sim = call(bin_dir / "maxwell-sim", "list", "--robots", cwd=work, status=2)
    assert no_sim.stdout == "" and "Traceback" not in no_sim.stderr
    assert len(no_sim.stderr.strip().splitlines()) == 1, no_sim.stderr
    assert "matplotlib" in no_sim.stderr and "meshcat" in no_sim.stderr
    assert no_sim.stderr.strip().endswith('pip install "maxwell-control[sim]"'), no_sim.stderr

    # the sim extra on top: the simulator and maxwell-sim
    run(py, "-m", "pip", "install", "-q", f"{wheel}[sim]")
    out = run(
        py, "-c",
        "import maxwell_control, sim; from maxwell_control import inspect_urdf, load_robot; "
        "r = load_robot('finger'); print(maxwell_control.__file__); print(sim.__file__); "
        "print(r.source); print(r.nv, r.ee_frame, inspect_urdf(r.source).valid)",
        cwd=work,
    )  # fmt: skip
    lines = out.splitlines()
    for line in lines[:3]:  # the installed copy, not this checkout
        assert line.startswith(str(env_dir)), lines
    assert lines[3] == "2 fingertip True"  # inspect_urdf has yourdfpy now
    out = run(
        py, "-c",
        "from sim.physics.finger import FINGER_URDF_PATH as f; "
        "from sim.physics.hand import HAND_URDF_PATH as h; print(f, f.is_file(), h, h.is_file())",
        cwd=work,
    )  # fmt: skip
    finger_path, finger_ok, hand_path, hand_ok = out.split()
    assert finger_path.startswith(str(env_dir)) and hand_path.startswith(str(env_dir))
    assert finger_ok == hand_ok == "True"  # the shipped package data, not site-packages/urdf
    listing = call(bin_dir / "maxwell-sim", "list", "--robots", cwd=work)
    assert listing.stderr == ""  # no urdfdom complaint about example-robot-data's ur3.urdf
    (work / "m").mkdir()
    (work / "m" / "metrics.json").write_text("[]")
    docs = call(py, "-m", "sim.paper.report", "m", "--update-docs", cwd=work, status=2)
    assert "source checkout" in docs.stderr and "Traceback" not in docs.stderr
    run(bin_dir / "maxwell-sim", "run", "--scenario", "fig5", "--html", "--out", "fig5",
        "--quiet", cwd=work)  # fmt: skip
    assert (work / "fig5" / "metrics.json").is_file()
    assert (work / "fig5" / "html" / "fig5_friction.html").stat().st_size > 100_000
    run(bin_dir / "maxwell-sim", "run", "--robot", "ur5", "--duration", "0.5", "--out", "ur5",
        "--quiet", cwd=work)  # fmt: skip
    assert (work / "ur5" / "metrics.json").is_file() and (work / "ur5" / "ur5_push.png").is_file()
