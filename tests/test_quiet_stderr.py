"""Ordinary commands print nothing on stderr: the URDF parser's complaints (urdfdom writes
them to the C++ stderr, where Python cannot catch them) never reach the user, because
files urdfdom would reject are checked first (``parse_urdf_xml``) and skipped the
library's way (``maxwell_control.robots.SKIPPED``, with the reason)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from maxwell_control import ModelError, RobotModel
from maxwell_control.robot_model import parse_urdf_xml
from maxwell_control.robots import SKIPPED, example_robot_data_dir, robot_names, spec_from_urdf
from sim.physics.finger import TIP_FRAME, finger_urdf

#: What urdfdom's console bridge prints (``Error:   No name given for the robot.\n at line
#: 121 in .../urdf_parser/src/model.cpp``).
URDFDOM_MARKS = ("urdf_parser", "model.cpp", "Error:", "Warning:")


def _clean(stderr: str) -> bool:
    return not any(mark in stderr for mark in URDFDOM_MARKS)


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], capture_output=True, text=True, timeout=300, check=False
    )


@pytest.mark.parametrize("args", [["list"], ["list", "--robots"]], ids=["list", "list-robots"])
def test_maxwell_sim_list_prints_nothing_on_stderr(args):
    proc = _run("-m", "sim.cli", *args)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "", proc.stderr


def test_the_robot_list_and_load_robot_print_nothing_on_stderr():
    proc = _run(
        "-c",
        "from maxwell_control import load_robot, robot_names; robot_names(); "
        "print(load_robot('xarm7').nv)",
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["7"]
    assert proc.stderr == "", proc.stderr


def test_the_nameless_ur3_file_is_skipped_with_the_reason():
    path = example_robot_data_dir() / "ur_description" / "urdf" / "ur3.urdf"
    if not path.is_file():  # another example-robot-data version: the rule below still holds
        pytest.skip(f"{path} is not in this example-robot-data")
    robot_names()
    reason = SKIPPED["ur_description/urdf/ur3.urdf"]
    assert "no name" in reason and "`robot` element" in reason
    assert str(example_robot_data_dir()) not in reason  # no machine-specific path


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('<robot><link name="a"/></robot>', ("no name",)),
        ('<robot name="  "><link name="a"/></robot>', ("no name",)),
        ('<sdf name="x"><link name="a"/></sdf>', ("`sdf`", "not `robot`")),
        ('<robot name="x"><link name="a"/>', ("malformed XML",)),
    ],
    ids=["no-name", "blank-name", "not-robot", "malformed"],
)
def test_files_urdfdom_rejects_are_model_errors_before_it_prints(tmp_path, capfd, text, words):
    with pytest.raises(ModelError) as info:
        parse_urdf_xml(text, "t.urdf")
    assert all(w in info.value.problem for w in words), info.value.problem
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    capfd.readouterr()
    for load in (
        lambda: RobotModel.from_urdf(path, "a", ("x",)),
        lambda: spec_from_urdf(path, check_physics=False),
    ):
        with pytest.raises(ModelError) as info:
            load()
        assert info.value.source == str(path)
    assert _clean(capfd.readouterr().err)


def test_a_named_robot_passes_the_precheck():
    root = parse_urdf_xml(finger_urdf())
    assert root.tag == "robot" and root.get("name")
    RobotModel.from_urdf(finger_urdf(), TIP_FRAME, ("x", "y"))
