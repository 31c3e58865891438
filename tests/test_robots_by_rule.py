"""Robots by name discovered by rule; any URDF by path; duplicate frame names; the CLI."""

import json
import subprocess
import sys

import numpy as np
import pytest
from small_urdfs import chain_urdf

from maxwell_control import FrameNotFoundError, RobotModel
from maxwell_control.robots import (
    GRIPPER_PATTERN,
    NotAnArmError,
    example_robot_data_dir,
    list_robots,
    load_robot,
    robot_names,
    robot_spec,
    spec_from_urdf,
)
from sim.studies.arms import ArmScenario


def _write(tmp_path, text, name):
    p = tmp_path / f"{name}.urdf"
    p.write_text(text)
    return p


def test_discovered_names_are_file_stems_and_the_curated_names_stay():
    root = example_robot_data_dir()
    stems = {p.stem for p in root.rglob("*.urdf")}
    rows = {r["name"]: r for r in list_robots()}
    for name, r in rows.items():
        if r["origin"] == "example-robot-data":
            stem = name.split("/")[-1]
            assert stem in stems and r["urdf"].endswith(stem + ".urdf")
    assert {"finger", "ur5", "panda", "double_pendulum"} <= set(rows)
    assert robot_spec("ur5_robot") is robot_spec("ur5")  # the file's stem is an alias
    assert rows["panda"]["dof"] == 7 and rows["panda"]["task"] == "pose"
    assert rows["xarm7"]["frame"] == "link_eef" and rows["z1"]["dof"] == 6


def test_gripper_joints_are_locked_by_the_documented_rule(tmp_path):
    spec = spec_from_urdf(_write(tmp_path, chain_urdf("g", gripper=True), "g"))
    assert spec.locked_joints == ("gripper_finger_joint",) and spec.dof == 3
    assert GRIPPER_PATTERN.search("panda_finger_joint1") and not GRIPPER_PATTERN.search("elbow")
    assert robot_spec("so101").locked_joints == ("gripper",)
    assert robot_spec("panda_collision").locked_joints == (
        "panda_finger_joint1", "panda_finger_joint2",
    )  # fmt: skip
    # an arm whose joints are all called "finger..." keeps them (finger_edu)
    assert robot_spec("finger_edu").dof == 3 and robot_spec("finger_edu").locked_joints == ()


def test_the_tool_frame_rule_prefers_a_named_tool_then_the_farthest_frame(tmp_path):
    assert spec_from_urdf(_write(tmp_path, chain_urdf("t", tool="tool_tip"), "t")).ee_frame == (
        "tool_tip"
    )
    assert robot_spec("panda_collision").ee_frame == "panda_hand_tcp"  # tcp beats hand
    assert robot_spec("ur10_robot").ee_frame == "tool0"
    # no tool and the last link's frame on the joint: a "tip" at twice its COM is added
    spec = spec_from_urdf(_write(tmp_path, chain_urdf("n"), "n"))
    assert spec.ee_frame == "tip" and spec.extra_frames[0][0] == "tip"
    r = load_robot(tmp_path / "n.urdf")
    data = r.model.createData()
    import pinocchio as pin

    pin.framesForwardKinematics(r.model, data, r.neutral())
    assert data.oMf[r.frame_id].translation[2] == pytest.approx(0.3 + 0.3 + 0.3)


def test_not_a_serial_arm_is_a_model_error_with_the_reason():
    root = example_robot_data_dir()
    with pytest.raises(NotAnArmError, match="not a serial arm"):
        spec_from_urdf(root / "solo_description" / "robots" / "solo12.urdf")
    assert "solo12" not in robot_names()


def test_duplicate_frame_names_list_each_candidate_with_its_type(tmp_path):
    path = _write(tmp_path, chain_urdf("d", duplicate="wrist"), "d")
    with pytest.raises(FrameNotFoundError) as info:
        RobotModel.from_urdf(path, "wrist", "position")
    err = info.value
    types = sorted(t for _, t, _ in err.candidates)
    assert types == ["BODY", "JOINT"] and err.available.count("wrist") == 1
    assert "ee_frame='wrist:BODY'" in str(err) and "ee_frame='wrist:JOINT'" in str(err)
    body = RobotModel.from_urdf(path, "wrist:BODY", "position")
    joint = RobotModel.from_urdf(path, "wrist:JOINT", "position")
    assert body.frame_id != joint.frame_id
    # so100 of example-robot-data: the link and the joint "gripper"
    with pytest.raises(FrameNotFoundError, match="2 frames are named 'gripper'"):
        load_robot("so100", ee_frame="gripper")
    assert load_robot("so100", ee_frame="gripper:BODY").nv == 5


def test_continuous_joints_load_with_nq_not_nv(tmp_path):
    r = load_robot(_write(tmp_path, chain_urdf("c", ("continuous", "continuous", "revolute")), "c"))
    assert (r.nq, r.nv) == (5, 3)


def test_an_unlisted_robot_never_gets_zero_true_friction(tmp_path):
    path = _write(tmp_path, chain_urdf("z", damping=0.0), "z")
    sc = ArmScenario(str(path))
    b = sc.friction()
    assert np.all(b > 0.0) and "default" in sc.friction_source()
    assert sc.true_model().viscous_friction.tolist() == b.tolist()
    given = ArmScenario(str(_write(tmp_path, chain_urdf("y", damping=0.3), "y")))
    assert given.friction().tolist() == [0.3] * 3 and given.friction_source() == "URDF damping"


def _cli(*args, timeout=180):
    cmd = [sys.executable, "-m", "sim.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def test_cli_lists_the_robots():
    proc = _cli("list", "--robots")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].split()[:4] == ["name", "dof", "frame", "task"]
    names = {ln.split()[0] for ln in lines[1:]}
    installed = {  # not what other tests of this process registered
        n
        for n in robot_names()
        if robot_spec(n).origin in ("project", "curated", "example-robot-data")
    }
    assert names == installed and len(names) >= 24


def test_cli_runs_any_urdf_with_frame_task_and_planar_scenario(tmp_path):
    path = _write(tmp_path, chain_urdf("cli", tool="tool_tip", damping=0.0), "cli")
    out = tmp_path / "out"
    proc = _cli(
        "run", "--robot", str(path), "--frame", "tool_tip", "--task", "x,z",
        "--scenario", "planar", "--controller", "both", "--duration", "1.5", "--out", str(out),
        "--html",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "true viscous friction" in proc.stdout and "default" in proc.stdout
    recs = json.loads((out / "metrics.json").read_text())
    assert [r["controller"] for r in recs] == ["nominal", "ipl"]
    for r in recs:
        assert r["robot"] == "cli" and np.isfinite(r["final_error_mm"])
        assert 0.0 <= r["saturated_fraction"] <= 1.0
    assert recs[1]["final_error_mm"] < recs[0]["final_error_mm"]
    assert (out / "cli_planar.png").stat().st_size > 10_000
    assert (out / "html" / "cli_planar.html").stat().st_size > 100_000


def test_cli_reports_a_bad_frame_and_a_bad_file(tmp_path):
    proc = _cli("run", "--robot", "ur5", "--frame", "flange", "--out", str(tmp_path))
    assert proc.returncode == 2 and "no frame named 'flange'" in proc.stderr
    assert "--frame flange: ur5 (" in proc.stderr and "ur5_robot.urdf" in proc.stderr
    arm = _write(tmp_path, chain_urdf("frameless"), "frameless")
    proc = _cli("run", "--robot", str(arm), "--frame", "tool0", "--out", str(tmp_path))
    assert proc.returncode == 2 and f"--frame tool0: {arm}: no frame named 'tool0'" in proc.stderr
    assert "pinocchio model" not in proc.stderr and "link3" in proc.stderr  # the frames it has
    bad = _write(
        tmp_path, chain_urdf("bad").replace('<mass value="1.0"/>', '<mass value="-1"/>', 1), "bad"
    )
    proc = _cli("run", "--robot", str(bad), "--out", str(tmp_path))
    assert proc.returncode == 2 and "mass -1.0 kg is negative" in proc.stderr
    assert "--no-physics-checks" in proc.stderr


def test_cli_robot_options_without_a_robot_are_an_error(tmp_path):
    proc = _cli("run", "--scenario", "fig5", "--frame", "tool0", "--out", str(tmp_path))
    assert proc.returncode == 2 and "--frame needs --robot" in proc.stderr
    assert not (tmp_path / "metrics.json").exists()


def test_robot_spec_takes_a_urdf_path_as_load_robot_does(tmp_path):
    """``robot_spec(path)`` refused a path that ``load_robot(path)`` takes, so a newcomer's
    own arm had no start posture from Python: now both read the file by the same rules."""
    from small_urdfs import chain_urdf

    from maxwell_control import load_robot, robot_spec
    from maxwell_control.robot_model import parse_task_rows

    path = tmp_path / "arm3.urdf"
    path.write_text(chain_urdf("arm3", tool="tool"))
    for given in (path, str(path)):
        spec = robot_spec(given)
        robot = load_robot(given)
        assert spec.ee_frame == robot.ee_frame == "tool"
        assert len(spec.q0) == robot.nq == 3
        assert robot.task_rows.tolist() == parse_task_rows(spec.task_rows).tolist()
