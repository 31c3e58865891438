"""The viewer for arms: robots by name, path or RobotModel; locked joints at their values;
a camera framed on the robot; 6-D runs animate; the page in a real browser."""

import numpy as np
import pinocchio as pin
import pytest

from maxwell_control.robots import load_robot, robot_spec
from sim.studies.arms import ArmScenario
from sim.view.viewer import MeshcatScene, write_arm_html

W, H = 800, 600


def _frame_distance(drawing, q, a, b):
    data = drawing.model.createData()
    pin.framesForwardKinematics(drawing.model, data, q)
    pa = data.oMf[drawing.model.getFrameId(a)].translation
    pb = data.oMf[drawing.model.getFrameId(b)].translation
    return float(np.linalg.norm(pa - pb))


def test_add_robot_by_name_draws_that_robot_not_the_finger():
    scene = MeshcatScene()
    ur5 = scene.add_robot("ur5")
    assert ur5.model.nv == 6 and ur5.model.existFrame("tool0")
    assert any("forearm" in n for n in ur5.node_names)
    finger = MeshcatScene().add_robot("nominal")  # a label, not a robot: the finger
    assert finger.model.nv == 2


def test_robot_model_draws_with_the_locked_fingers_at_their_values():
    panda = load_robot("panda")
    drawing = MeshcatScene().add_robot("p", robot=panda, q=np.array(robot_spec("panda").q0))
    assert drawing.model.nq == panda.nq == 7
    q = np.array(robot_spec("panda").q0)
    # locked at 0.04 m each: the finger links are 0.08 m apart (at 0 they would touch)
    gap = _frame_distance(drawing, q, "panda_leftfinger", "panda_rightfinger")
    assert gap == pytest.approx(0.08, abs=1e-6)


@pytest.mark.parametrize("name", ["ur5", "panda", "so101", "finger_edu"])
def test_camera_is_framed_on_the_robot(name):
    scene = MeshcatScene()
    q = np.array(robot_spec(name).q0)
    drawing = scene.add_robot(name, q=q)
    pts = drawing.bounding_points(q)
    px = scene.camera.project(pts, W, H)
    assert np.all(px[:, 0] > 0) and np.all(px[:, 0] < W)  # all of it in view
    assert np.all(px[:, 1] > 0) and np.all(px[:, 1] < H)
    span = max(np.ptp(px[:, 0]) / W, np.ptp(px[:, 1]) / H)
    assert span > 0.35  # and not a speck (the finger's fixed camera sees a UR5 base)


def test_a_6d_panda_run_animates(tmp_path):
    sc = ArmScenario("panda", "push", duration=0.3)
    res = {"ipl": sc.run("ipl")}
    assert res["ipl"].r_c_world.shape[1] == 6
    page = write_arm_html(sc, res, tmp_path / "panda.html")
    text = page.read_text()
    assert page.stat().st_size > 100_000 and "panda" in text
    scene = MeshcatScene()
    drawing = scene.add_robot("ipl", robot="panda")
    scene.add_run(res["ipl"], drawing, force_scale=0.02)
    anim = scene.animation(speed=1.0, fps=10.0)
    assert len(anim.clips) >= len(drawing.node_names)  # every visual is animated
    before = {n: T[:3, 3] for n, T, _ in drawing.placements(res["ipl"].q[0])}
    after = {n: T[:3, 3] for n, T, _ in drawing.placements(res["ipl"].q[-1])}
    moved = max(np.linalg.norm(after[n] - before[n]) for n in before)
    assert moved > 0.01  # the 5 N push moves the hand by centimetres


def test_browser_shows_the_arm_filling_a_fair_part_of_the_view(tmp_path):
    from test_browser import _chromium, background_like, screenshot

    if _chromium() is None:
        pytest.fail("chromium is not installed (.ci/run installs it: apt-get install chromium)")
    sc = ArmScenario("ur5", "push", duration=0.3)
    page = write_arm_html(sc, {"ipl": sc.run("ipl")}, tmp_path / "ur5.html")
    img = screenshot(page.as_uri(), tmp_path / "ur5.png", tmp_path / "profile", wait_ms=5000)
    body = img[100:, :]  # below the caption
    fg = ~background_like(body) & (body.max(axis=-1) > 0)
    grid = (np.ptp(body, axis=-1) < 20) & (body.min(axis=-1) > 150)
    robot = fg & ~grid
    ys, xs = np.nonzero(robot)
    assert robot.mean() > 0.03, robot.mean()
    assert np.ptp(xs) > 0.25 * W and np.ptp(ys) > 0.25 * (H - 100)
    assert xs.min() > 5 and xs.max() < W - 5  # all of it in view, not a close-up
