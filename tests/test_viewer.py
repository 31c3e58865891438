"""The meshcat viewer without a browser: what it records, exports and serves."""

from __future__ import annotations

import base64
import importlib.metadata
import re
from pathlib import Path

import numpy as np
import pytest
import umsgpack

from maxwell_control import ParameterError
from sim.loop.runner import SimulationResult
from sim.paper.section4 import Scenario
from sim.physics.finger import FINGER_URDF_PATH
from sim.view.viewer import (
    FORCE_SCALE,
    Camera,
    MeshcatScene,
    SphereTrack,
    _Arrow,
    scene_for_runs,
)
from sim.world.forces import ConstantForce


def short_run(force=(0.2, 0.2), duration=0.3, controller="ipl") -> SimulationResult:
    force_profile = ConstantForce(list(force), 0.0, 10.0)
    return Scenario("test", "push", "test push", force_profile, duration=duration).run(controller)


@pytest.fixture(scope="module")
def run_ipl() -> SimulationResult:
    return short_run()


def commands(html: str) -> list[dict]:
    """Decode the commands embedded in an exported page, in order."""
    blob = re.search(r"var commands = \[(.*?)\];", html, re.S).group(1)
    return [umsgpack.unpackb(base64.b64decode(b)) for b in re.findall(r'"([A-Za-z0-9+/=]+)"', blob)]


def test_export_is_self_contained_and_holds_every_visual(run_ipl):
    scene = MeshcatScene()
    scene.add_run(run_ipl)
    scene.play()
    page = scene.static_html()
    # no network: no script src, no fetch, no http(s) resource
    assert "<script src" not in page
    assert "fetch(" not in page.split("var commands")[1]
    assert "MeshCat.Viewer" in page
    cmds = commands(page)
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    for g in ("base_link_0", "link1_0", "link1_1", "link2_0", "link2_1", "fingertip_0"):
        assert f"/meshcat/finger/visuals/{g}" in objects
    for node in ("reference", "true_path", "force/shaft", "force/head", "reference_point"):
        assert f"/meshcat/runs/finger/{node}" in objects
    # the animation comes last, after every object it moves exists
    assert cmds[-1]["type"] == "set_animation"
    assert len(page) < 2_000_000


def test_animation_frames_follow_speed_and_fps(run_ipl):
    scene = MeshcatScene()
    scene.add_run(run_ipl)
    t_end = run_ipl.t[-1]
    for speed, fps in ((1.0, 30.0), (0.25, 30.0), (1.0, 10.0)):
        anim = scene.animation(speed=speed, fps=fps)
        clip = next(c for p, c in anim.clips.items() if p.lower().endswith("link2_0"))
        frames = clip.tracks["position"].frames
        assert len(frames) == int(np.floor(t_end / speed * fps + 1e-9)) + 1
        assert clip.fps == fps


def test_animated_link_positions_are_the_logged_forward_kinematics(run_ipl):
    scene = MeshcatScene()
    scene.add_run(run_ipl)
    fps = 20.0
    anim = scene.animation(speed=1.0, fps=fps)
    clip = next(c for p, c in anim.clips.items() if p.lower().endswith("fingertip_0"))
    values = np.array(clip.tracks["position"].values)
    # the fingertip sphere is at the logged true fingertip position at t = i / fps
    idx = np.round(np.arange(len(values)) / fps / 1e-3).astype(int)
    np.testing.assert_allclose(values, run_ipl.r_tip_true_world[idx], atol=1e-9)


def test_force_arrow_length_is_scale_times_force():
    tail = np.array([0.06, -0.065, 0.0])
    for f in ([0.2, 0.2], [0.0, 0.05], [0.3, 0.0]):
        shaft, head = _Arrow.poses(tail, np.array(f), FORCE_SCALE)
        length = FORCE_SCALE * np.linalg.norm(f)
        d = np.append(f, 0.0) / np.linalg.norm(f)
        h = min(0.008, 0.5 * length)
        # shaft: unit cylinder scaled to length - h, centred on its half
        assert shaft[2][1] == pytest.approx(length - h)
        np.testing.assert_allclose(shaft[0], tail + 0.5 * (length - h) * d, atol=1e-12)
        # head tip at tail + length * d
        np.testing.assert_allclose(np.array(head[0]) + 0.5 * h * d, tail + length * d, atol=1e-12)
    shaft, head = _Arrow.poses(tail, np.zeros(2), FORCE_SCALE)
    assert max(shaft[2]) < 1e-5 and max(head[2]) < 1e-5  # no force: hidden


def test_sphere_tracks_move_and_hide():
    t = np.array([0.0, 0.1, 0.2])
    p = np.array([[0.0, 0.0, 0.0], [np.nan] * 3, [0.1, 0.0, 0.0]])
    body = SphereTrack("human_tip", 0.008, t, p)
    np.testing.assert_allclose(body.position_at(0.15), [np.nan] * 3)
    np.testing.assert_allclose(body.position_at(0.5), [0.1, 0.0, 0.0])
    scene = MeshcatScene()
    scene.add_bodies([body])
    anim = scene.animation(speed=1.0, fps=10.0)
    clip = next(c for p_, c in anim.clips.items() if p_.lower().endswith("bodies/human_tip"))
    scales = np.array(clip.tracks["scale"].values)
    assert scales[1].max() < 1e-5 and scales[0].min() == 1.0 and scales[2].min() == 1.0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"radius": -1.0}, "radius"),
        ({"t": [0.0, 0.0]}, "t"),
        ({"position_world": np.zeros((2, 2))}, "position_world"),
        ({"name": "a/b"}, "name"),
    ],
)
def test_sphere_track_rejects_bad_input(kwargs, name):
    args = {"name": "b", "radius": 0.01, "t": [0.0, 0.1], "position_world": np.zeros((2, 3))}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=name):
        SphereTrack(**args)


def test_bad_arguments_raise_parameter_errors(run_ipl):
    scene = MeshcatScene()
    with pytest.raises(ParameterError, match="scene"):
        scene.animation()
    with pytest.raises(ParameterError, match="force_scale"):
        scene.add_run(run_ipl, force_scale=0.0)
    scene.add_run(run_ipl)
    with pytest.raises(ParameterError, match="speed"):
        scene.animation(speed=0.0)
    with pytest.raises(ParameterError, match="urdf"):
        scene.add_robot("other", urdf="/nonexistent/robot.urdf")
    with pytest.raises(ParameterError, match="name"):
        scene.add_robot("finger")


def test_camera_projection_centres_the_target():
    cam = Camera(target_world=(0.05, -0.04, 0.0), position_world=(0.05, -0.09, 0.13))
    px = cam.project([cam.target_world, (0.08, -0.04, 0.0), (0.05, -0.01, 0.0)], 800, 600)
    np.testing.assert_allclose(px[0], [400.0, 300.0])
    assert px[1][0] > 400.0  # +x is to the right
    assert px[2][1] < 300.0  # +y is up the screen (the camera looks from -y, above)


def test_side_by_side_scene_has_one_robot_per_run(run_ipl):
    nominal = short_run(controller="nominal")
    scene = scene_for_runs({"nominal": nominal, "ipl": run_ipl}, caption="two runs")
    cmds = commands(scene.static_html())
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    assert "/meshcat/nominal/visuals/link2_0" in objects
    assert "/meshcat/ipl/visuals/link2_0" in objects
    offsets = {
        c["path"]: c["matrix"][12]
        for c in cmds
        if c["type"] == "set_transform" and c["path"] in ("/meshcat/nominal", "/meshcat/ipl")
    }
    assert offsets["/meshcat/ipl"] - offsets["/meshcat/nominal"] == pytest.approx(0.16)
    colours = {
        c["path"]: c["object"]["materials"][0]["color"]
        for c in cmds
        if c["type"] == "set_object" and c["path"].endswith("true_path")
    }
    assert colours["/meshcat/runs/nominal/true_path"] != colours["/meshcat/runs/ipl/true_path"]


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as /proc/net/tcp{,6} write them) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            addr, hexport = fields[1].split(":")
            if fields[3] == "0A" and int(hexport, 16) == port:  # 0A: LISTEN
                out.append(addr)
    return out


def test_live_server_listens_on_loopback_only_and_streams(run_ipl):
    if not Path("/proc/net/tcp").exists():
        pytest.skip("no /proc/net/tcp on this system to read the listening sockets from")
    s = Scenario("test", "push", "test push", ConstantForce([0.2, 0.2], 0.0, 10.0))
    with MeshcatScene(live=True) as scene:
        web_port = int(re.search(r":(\d+)/", scene.url).group(1))
        zmq_port = int(scene.vis.window.zmq_url.rsplit(":", 1)[1])
        assert scene.url.startswith("http://127.0.0.1:")
        for port in (web_port, zmq_port):
            addrs = _listening(port)
            assert addrs, f"nothing listens on port {port}"
            assert set(addrs) == {"0100007F"}, f"port {port} listens on {addrs}"
        ctrl, plant = s.build("ipl")
        result = scene.stream(ctrl, plant, s.force, 0.3, np.array(s.q0), realtime=False)
        proc = scene._proc
    assert len(result.t) == 300 and result.meta["controller"] == "ipl"
    np.testing.assert_allclose(result.force_world[-1], [0.2, 0.2])
    assert proc.poll() is not None  # stopped with the scene


def test_arm_meshes_are_drawn_from_the_urdf():
    dist = importlib.metadata.distribution("example-robot-data")
    urdf = next(f for f in dist.files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
    urdf_path = Path(dist.locate_file(urdf))
    share = urdf_path.parents[4]  # .../share, which holds example-robot-data/robots/...
    scene = MeshcatScene(camera=Camera((0.0, 0.0, 0.4), (1.2, -1.2, 0.9)))
    robot = scene.add_robot("ur5", urdf_path, package_dirs=[share])
    cmds = commands(scene.static_html())
    meshes = [c for c in cmds if c["type"] == "set_object" and "/meshcat/ur5/visuals/" in c["path"]]
    assert len(meshes) == len(robot.visual_model.geometryObjects) >= 6
    # the .dae files are embedded, not referenced
    assert all("_meshfile" in str(c["object"]) or "geometries" in c["object"] for c in meshes)


def test_committed_finger_urdf_is_the_default_robot():
    scene = MeshcatScene()
    robot = scene.add_robot()
    assert Path(FINGER_URDF_PATH).is_file()
    assert [g.name for g in robot.visual_model.geometryObjects] == [
        "base_link_0", "link1_0", "link1_1", "link2_0", "link2_1", "fingertip_0",
    ]  # fmt: skip


def test_stream_offline_ends_at_the_last_sample_with_its_bodies():
    """stream() works on any scene; afterwards the scene holds the run (play replays it)."""
    s = Scenario("test", "push", "test push", ConstantForce([0.2, 0.0], 0.0, 10.0))
    ctrl, plant = s.build("ipl")
    t = np.array([0.0, 0.1, 0.15])
    body = SphereTrack("human_tip", 0.008, t, [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0, 0]])
    scene = MeshcatScene()
    result = scene.stream(ctrl, plant, s.force, 0.2, np.array(s.q0), realtime=False, bodies=[body])
    cmds = commands(scene.static_html())
    last = {c["path"]: c for c in cmds if c["type"] == "set_transform"}
    np.testing.assert_allclose(last["/meshcat/bodies/human_tip"]["matrix"][12:15], [0.02, 0, 0])
    # the arrow's shaft points along +x from the last fingertip position
    shaft = np.array(last["/meshcat/runs/finger/force/shaft"]["matrix"]).reshape(4, 4).T
    tip = result.r_tip_true_world[-1]
    assert shaft[0, 3] > tip[0] and shaft[1, 3] == pytest.approx(tip[1], abs=1e-9)
    anim = scene.animation(fps=10.0)  # the streamed run is part of the scene
    assert any(p.lower().endswith("link2_0") for p in anim.clips)
