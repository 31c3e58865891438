"""The habits of a real package: a license that matches pyproject, a citation, py.typed,
a changelog that names this version."""

from __future__ import annotations

import re
from pathlib import Path

import maxwell_control

ROOT = Path(__file__).resolve().parent.parent
PYPROJECT = (ROOT / "pyproject.toml").read_text()


def _project_field(name: str) -> str:
    match = re.search(rf"^{name} = (.+)$", PYPROJECT, re.M)
    assert match, name
    return match.group(1)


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


def test_extras_bring_xdist_for_the_tests_and_jupyter_for_the_notebooks():
    extras = PYPROJECT.split("[project.optional-dependencies]")[1].split("\n[")[0]
    test = extras.split("test = [")[1].split("]")[0]
    notebook = extras.split("notebook = [")[1].split("]")[0]
    assert "pytest-xdist" in test and "ipywidgets" in test  # notebook 01's sliders run in tests
    assert "jupyterlab" in notebook and "ipywidgets" in notebook
