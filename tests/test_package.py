"""The habits of a real package: a license that matches pyproject, a citation, py.typed,
a changelog that names this version, a base install that is the control library alone."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import maxwell_control
from sim.extra import SIM_EXTRA, missing_sim_packages

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = (ROOT / "pyproject.toml").read_text()
PROJECT = tomllib.loads(PYPROJECT)["project"]


def _project_field(name: str) -> str:
    match = re.search(rf"^{name} = (.+)$", PYPROJECT, re.M)
    assert match, name
    return match.group(1)


def test_requires_python_admits_no_python_the_tests_cannot_run_on():
    """The tests read pyproject with tomllib, new in Python 3.11 (PEP 680): requires-python
    admits this interpreter and no 3.10; every Python version classifier is admitted by
    it, and the floor's minor version is among them."""
    from packaging.specifiers import SpecifierSet
    from packaging.version import Version

    spec = SpecifierSet(PROJECT["requires-python"])
    assert Version(".".join(map(str, sys.version_info[:3]))) in spec
    assert not any(Version(f"3.10.{patch}") in spec for patch in range(20))
    minors = [
        Version(c.rsplit(" :: ", 1)[1])
        for c in PROJECT.get("classifiers", [])
        if re.fullmatch(r"Programming Language :: Python :: 3\.\d+", c)
    ]
    assert minors and all(v in spec for v in minors)
    assert Version("3.11") in minors


def test_license_file_is_the_one_pyproject_names():
    assert "BSD-3-Clause" in _project_field("license")
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("BSD 3-Clause License")
    assert "Neither the name of the copyright holder nor the names of its" in text  # clause 3


def test_citation_cites_the_paper_and_this_software_at_this_version():
    import yaml

    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"].startswith("1.2")
    assert cff["type"] == "software" and cff["license"] == "BSD-3-Clause"
    assert str(cff["version"]) == maxwell_control.__version__
    paper = cff["preferred-citation"]
    assert paper["title"] == "Human Robot Hand Interaction with Plastic Deformation Control"
    assert paper["authors"] and cff["authors"]


def test_py_typed_ships_as_package_data():
    assert (ROOT / "maxwell_control" / "py.typed").is_file()
    section = PYPROJECT.split("[tool.setuptools.package-data]")[1].split("\n[")[0]
    assert re.search(r'^maxwell_control = \[.*"py.typed".*\]', section, re.M)


def test_version_is_one_and_the_changelog_has_it():
    assert _project_field("version").strip('"') == maxwell_control.__version__
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## {maxwell_control.__version__}" in changelog and "## Unreleased" in changelog


def _names(requirements: list[str]) -> list[str]:
    """The distribution names of requirement strings (``"pin>=3.0"`` -> ``"pin"``), extras kept."""
    return [re.match(r"[A-Za-z0-9._-]+(\[[a-z,]+\])?", r).group(0) for r in requirements]


def test_extras_bring_xdist_for_the_tests_and_jupyter_for_the_notebooks():
    extras = PROJECT["optional-dependencies"]
    test, notebook = _names(extras["test"]), _names(extras["notebook"])
    assert "pytest-xdist" in test and "ipywidgets" in test  # notebook 01's sliders run in tests
    assert "jupyterlab" in notebook and "ipywidgets" in notebook
    # the tests and the notebooks run the simulator: both extras bring the sim extra
    assert "maxwell-control[sim]" in test and "maxwell-control[sim]" in notebook


def test_the_base_install_is_the_control_library_and_the_sim_extra_the_simulator():
    base = _names(PROJECT["dependencies"])
    assert base == ["pin", "eigenpy", "numpy", "example-robot-data"]
    # the sim extra is the list maxwell-sim checks for before it runs
    assert _names(PROJECT["optional-dependencies"]["sim"]) == list(SIM_EXTRA)
    assert not set(base) & set(SIM_EXTRA)


#: The simulator's modules (the sim extra's and sim itself), none loaded by maxwell_control.
SIM_MODULES = (*SIM_EXTRA.values(), "sim")


def _python(code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip


def test_importing_maxwell_control_and_its_public_api_loads_no_simulator_package():
    """The import boundary: ``maxwell_control`` and every name of its ``__all__`` load
    none of the sim extra's modules (matplotlib, meshcat, yourdfpy, ...) and never sim."""
    proc = _python(
        "import sys, maxwell_control\n"
        "for name in maxwell_control.__all__: getattr(maxwell_control, name)\n"
        "import maxwell_control.validation, maxwell_control.robots\n"
        f"print(sorted(m for m in {SIM_MODULES!r} if any(k == m or k.startswith(m + '.') "
        "for k in sys.modules)))\n"
        "print(len(maxwell_control.__all__), 'numpy' in sys.modules, 'pinocchio' in sys.modules)"
    )
    assert proc.returncode == 0, proc.stderr
    loaded, count = proc.stdout.splitlines()
    assert loaded == "[]", loaded
    assert count == f"{len(maxwell_control.__all__)} True True"  # the check saw the library


def test_without_the_sim_extra_the_control_step_runs_and_inspect_urdf_names_the_extra():
    """matplotlib, meshcat and yourdfpy made unimportable (None in sys.modules): the whole
    public API imports, a control step gives a finite torque, inspect_urdf raises
    MissingDependencyError naming yourdfpy and the install command."""
    proc = _python(
        "import sys\n"
        "for m in ('matplotlib', 'meshcat', 'yourdfpy'): sys.modules[m] = None\n"
        "import numpy as np\n"
        "import maxwell_control as mc\n"
        "from maxwell_control import *\n"
        "robot = load_robot('finger')\n"
        "ctrl = PlasticDeformationController(robot, MaxwellModel([0.5, 0.5], [100, 100], [2, 2]),"
        " dt=1e-3, ipl=True)\n"
        "q = np.array(robot_spec('finger').q0); ctrl.reset(q)\n"
        "tau = ctrl.step(q, np.zeros(2), force_world=np.array([0.2, 0.2]))\n"
        "print(bool(np.isfinite(tau).all() and np.abs(tau).max() > 0))\n"
        "try:\n"
        "    inspect_urdf(mc.robots.FINGER_URDF)\n"
        "except MissingDependencyError as exc:\n"
        "    print(exc.packages, exc.name, exc.extra, isinstance(exc, ImportError))\n"
        "    print(exc)\n"
    )
    assert proc.returncode == 0, proc.stderr
    finite, data, message = proc.stdout.splitlines()
    assert finite == "True"
    assert data == "('yourdfpy',) yourdfpy sim True"
    assert "inspect_urdf" in message and "yourdfpy" in message
    assert message.endswith('pip install "maxwell-control[sim]"'), message


def test_inspect_urdf_with_the_sim_extra_installed_reads_the_file():
    assert missing_sim_packages() == []  # the test environment has the sim extra
    report = maxwell_control.inspect_urdf(maxwell_control.robots.FINGER_URDF)
    assert report.valid and report.nv == 2
