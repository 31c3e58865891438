"""The population test (as mujoco_menagerie does it): every serial arm that load_robot
discovers in the installed example-robot-data, each file once, plus the project's finger
and the tests' own small arms, loaded through the public API and pushed for 2 s with IPL
under the default errors and gains (sim.studies.arms.population_record). Stable
(saturation <= 1% of steps, no joint-limit violation, finite) and the tool within 0.5 mm
of C_d^-1 ∫F dt at the end. Nothing is skipped: an arm that cannot run fails with why."""

import numpy as np
import pytest
from small_urdfs import chain_urdf, hand_arm_urdf

from maxwell_control.robots import example_robot_data_dir, load_robot, robot_spec
from sim.studies.arms import (
    POPULATION_END_MM,
    population_names,
    population_ok,
    population_record,
)

NAMES = population_names()


def test_the_population_is_every_serial_arm_of_example_robot_data():
    root = example_robot_data_dir()
    files = {str(p.resolve()) for p in root.rglob("*.urdf")}
    from_erd = {n for n in NAMES if str(robot_spec(n).urdf().resolve()) in files}
    # the serial arms of example-robot-data 6.0: UR3/5/10 (7 files), Panda (2), Kinova,
    # xArm7, Z1, SO-100/101, Talos's left arm, the double pendulums (3), TwoDofs,
    # finger_edu and the two flying arms
    assert len(from_erd) >= 23, sorted(from_erd)
    assert {"ur5", "panda", "xarm7", "z1", "so101", "kinova"} <= set(NAMES)
    assert "finger" in NAMES and "ur5_robot" not in NAMES  # ur5 stands for that file


@pytest.mark.parametrize("name", NAMES)
def test_every_arm_is_stable_and_ends_at_the_maxwell_rest(name):
    robot = load_robot(name)  # the public API
    assert robot.nv == robot_spec(name).dof
    row = population_record(name, controllers=("ipl",))
    ok, why = population_ok(row)
    assert ok, f"{name}: {why} (push scale {row.get('push_scale')})"
    assert row["ipl_final_mm"] <= POPULATION_END_MM


SMALL = {
    "prismatic": chain_urdf(
        "prismatic", ("revolute", "prismatic", "revolute"), axes=("0 1 0", "0 0 1", "1 0 0")
    ),
    "continuous": chain_urdf("continuous", ("continuous", "continuous", "revolute")),
    "fixed_tool": chain_urdf("fixed_tool", tool="tool_tip"),
    "duplicate_names": chain_urdf("duplicate_names", duplicate="wrist"),
    "gripper": chain_urdf("gripper", gripper=True),
    "hand_arm": hand_arm_urdf(),
}


@pytest.mark.parametrize("kind", list(SMALL))
def test_small_arms_run_the_same_push(kind, tmp_path):
    path = tmp_path / f"{kind}.urdf"
    path.write_text(SMALL[kind])
    row = population_record(str(path), controllers=("ipl",))
    ok, why = population_ok(row)
    assert ok, f"{kind}: {why} (push scale {row.get('push_scale')})"
    if kind == "hand_arm":  # 0.5 N m joints: the 5 N push is scaled down, and says so
        assert 0.0 < row["push_scale"] < 1.0
    else:
        assert row["push_scale"] == 1.0
    assert np.isfinite(row["ipl_final_mm"])


def test_docs_robots_md_is_the_generated_table_of_this_population():
    from pathlib import Path

    text = (Path(__file__).resolve().parent.parent / "docs" / "robots.md").read_text()
    assert "Generated on this machine by `python -m sim.studies.arms`" in text
    table = [ln for ln in text.splitlines() if ln.startswith("| ") and ln.count("|") == 13]
    rows = table[2:]  # after the header and its rule
    names = [ln.split("|")[1].strip() for ln in rows]
    assert names == NAMES, "regenerate: python -m sim.studies.arms"
    passing = sum(ln.split("|")[11].strip() == "yes" for ln in rows)
    assert f"**Summary: {len(NAMES)} arms; {passing} pass" in text
