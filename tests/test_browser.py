"""The viewer in a real browser: headless Debian chromium renders the pages; the test
reads the screenshot's pixels where the camera projects the finger and the force arrow.

Skipped (with the reason) only where chromium cannot run at all; ``.ci/run`` installs it.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from PIL import Image

from sim.loop.runner import SimulationResult
from sim.paper.section4 import Scenario
from sim.physics.finger import finger_model
from sim.view.viewer import FINGER_CAMERA, FORCE_RGB, FORCE_SCALE, Camera, MeshcatScene
from sim.world.forces import ConstantForce

WIDTH, HEIGHT = 800, 600


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(url: str, png: Path, profile: Path, wait_ms: int = 3000) -> np.ndarray:
    """Load ``url`` in headless chromium, let ``wait_ms`` of page time pass, return RGB."""
    exe = _chromium()
    cmd = [
        exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--hide-scrollbars", f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}",
        f"--virtual-time-budget={wait_ms}", f"--screenshot={png}", url,
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0 or not png.exists():
        raise RuntimeError(f"chromium failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return np.asarray(Image.open(png).convert("RGB")).astype(int)


@pytest.fixture(scope="module")
def chromium_ok(tmp_path_factory):
    """Chromium renders a trivial page, or the module is skipped with the reason."""
    if _chromium() is None:
        pytest.skip("chromium is not installed (.ci/run installs it: apt-get install chromium)")
    d = tmp_path_factory.mktemp("chromium_probe")
    page = d / "probe.html"
    page.write_text('<html><body style="background:#00ff00"></body></html>')
    try:
        img = screenshot(page.as_uri(), d / "probe.png", d / "profile", wait_ms=100)
    except (RuntimeError, subprocess.TimeoutExpired, OSError) as exc:
        pytest.skip(f"chromium cannot run here: {exc}")
    if not (img[HEIGHT // 2, WIDTH // 2] == [0, 255, 0]).all():
        pytest.skip(f"chromium ran but drew {img[HEIGHT // 2, WIDTH // 2]} for a green page")
    return True


def push(force=(0.2, 0.2), duration=0.5) -> SimulationResult:
    """A short IPL run under a force that acts for the whole run (N, s)."""
    s = Scenario("test", "push", "test", ConstantForce(list(force), 0.0, 10.0), duration=duration)
    return s.run("ipl")


def link_midpoints_px(q: np.ndarray) -> dict[str, np.ndarray]:
    """Where the camera sees the middle of link 1 and link 2 at joint positions q."""
    robot = finger_model()
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    pos = {f.name: data.oMf[i].translation.copy() for i, f in enumerate(robot.model.frames)}
    mids = {
        "link1": 0.5 * (pos["link1"] + pos["link2"]),
        "link2": 0.5 * (pos["link2"] + pos["fingertip"]),
    }
    return {k: FINGER_CAMERA.project(v, WIDTH, HEIGHT)[0] for k, v in mids.items()}


def patch(img: np.ndarray, xy: np.ndarray, half: int = 3) -> np.ndarray:
    x, y = int(round(xy[0])), int(round(xy[1]))
    return img[y - half : y + half + 1, x - half : x + half + 1].reshape(-1, 3)


def is_link1_blue(rgb: np.ndarray) -> np.ndarray:  # URDF colour (0.25, 0.45, 0.85), lit
    return (rgb[..., 2] > rgb[..., 0] + 60) & (rgb[..., 2] > rgb[..., 1] + 30)


def is_link2_orange(rgb: np.ndarray) -> np.ndarray:  # URDF colour (0.95, 0.55, 0.15), lit
    return (rgb[..., 0] > rgb[..., 2] + 100) & (rgb[..., 0] > rgb[..., 1] + 40)


def is_force_magenta(rgb: np.ndarray) -> np.ndarray:  # unlit, so exactly FORCE_RGB
    target = np.round(255 * np.array(FORCE_RGB))
    return np.abs(rgb - target).max(axis=-1) < 30


def background_like(rgb: np.ndarray) -> np.ndarray:
    return (np.ptp(rgb, axis=-1) < 20) & (rgb.min(axis=-1) > 150)


def assert_finger_drawn(img: np.ndarray, q: np.ndarray) -> None:
    mids = link_midpoints_px(q)
    assert is_link1_blue(patch(img, mids["link1"])).mean() > 0.8, patch(img, mids["link1"])
    assert is_link2_orange(patch(img, mids["link2"])).mean() > 0.8, patch(img, mids["link2"])
    # and the frame is not simply all finger: a corner far from it is background
    corner = img[HEIGHT - 40 : HEIGHT - 10, WIDTH - 40 : WIDTH - 10].reshape(-1, 3)
    assert background_like(corner).mean() > 0.9
    assert not is_link1_blue(corner).any() and not is_link2_orange(corner).any()


def arrow_middle_px(result: SimulationResult, k: int) -> np.ndarray:
    f = np.append(result.force_world[k], 0.0)
    tip = result.r_tip_true_world[k]
    middle = tip + 0.4 * FORCE_SCALE * f  # on the shaft (the head is the last 8 mm)
    return FINGER_CAMERA.project(middle, WIDTH, HEIGHT)[0]


def test_exported_html_draws_the_finger_and_the_force_arrow(chromium_ok, tmp_path):
    pushed, free = push(), push(force=(0.0, 0.0))
    images = {}
    for name, result in (("pushed", pushed), ("free", free)):
        scene = MeshcatScene()
        scene.add_run(result)
        scene.play(autoplay=False)  # the page shows the first sample
        page = scene.save_html(tmp_path / f"{name}.html")
        images[name] = screenshot(page.as_uri(), tmp_path / f"{name}.png", tmp_path / name)
    for img in images.values():
        assert_finger_drawn(img, pushed.q[0])
    # the arrow is where the force acts, and nowhere without a force
    magenta = is_force_magenta(patch(images["pushed"], arrow_middle_px(pushed, 0), half=4))
    assert magenta.sum() >= 5
    assert not is_force_magenta(images["free"]).any()


def test_exported_animation_moves_the_finger(chromium_ok, tmp_path):
    result = push(duration=0.5)
    scene = MeshcatScene()
    scene.add_run(result)
    scene.play(autoplay=True, repetitions=1)  # 0.5 s, then it holds the last frame
    page = scene.save_html(tmp_path / "anim.html")
    img = screenshot(page.as_uri(), tmp_path / "anim.png", tmp_path / "profile", wait_ms=4000)
    start, end = link_midpoints_px(result.q[0]), link_midpoints_px(result.q[-1])
    assert np.linalg.norm(start["link2"] - end["link2"]) > 25.0  # the poses are far apart
    assert_finger_drawn(img, result.q[-1])
    assert not is_link2_orange(patch(img, start["link2"], half=1)).any()
    assert is_force_magenta(patch(img, arrow_middle_px(result, -1), half=4)).sum() >= 5


def test_live_server_page_shows_the_streamed_run(chromium_ok, tmp_path):
    s = Scenario("test", "push", "test", ConstantForce([0.2, 0.2], 0.0, 10.0), duration=0.5)
    ctrl, plant = s.build("ipl")
    with MeshcatScene(live=True) as scene:
        result = scene.stream(ctrl, plant, s.force, s.duration, np.array(s.q0), realtime=False)
        img = screenshot(scene.url, tmp_path / "live.png", tmp_path / "profile", wait_ms=3000)
    assert_finger_drawn(img, result.q[-1])
    assert is_force_magenta(patch(img, arrow_middle_px(result, -1), half=4)).sum() >= 5


def test_an_arm_is_drawn_from_its_meshes(chromium_ok, tmp_path):
    """The UR5 of example-robot-data: its .dae meshes are drawn where its links are."""
    dist = importlib.metadata.distribution("example-robot-data")
    rel = next(f for f in dist.files if str(f).endswith("ur_description/urdf/ur5_robot.urdf"))
    urdf = Path(dist.locate_file(rel))
    camera = Camera((0.0, 0.0, 0.4), (1.0, -1.0, 0.9))
    q = np.array([0.0, -1.2, 1.5, -0.3, 1.57, 0.0])
    scene = MeshcatScene(camera=camera)
    robot = scene.add_robot("ur5", urdf, package_dirs=[urdf.parents[4]], q=q)
    page = scene.save_html(tmp_path / "ur5.html")
    img = screenshot(page.as_uri(), tmp_path / "ur5.png", tmp_path / "profile", wait_ms=5000)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    at = {f.name: data.oMf[i].translation for i, f in enumerate(robot.model.frames)}
    for a, b in (("upper_arm_link", "forearm_link"), ("forearm_link", "wrist_1_link")):
        px = camera.project(0.5 * (at[a] + at[b]), WIDTH, HEIGHT)[0]
        assert not background_like(patch(img, px)).any(), (a, b, patch(img, px))
    corner = img[HEIGHT - 40 : HEIGHT - 10, WIDTH - 40 : WIDTH - 10].reshape(-1, 3)
    assert background_like(corner).mean() > 0.9
