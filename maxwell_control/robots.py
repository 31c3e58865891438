"""Robots by name, and tools for bringing your own URDF.

``load_robot(name)`` gives a :class:`~maxwell_control.robot_model.RobotModel` with a
sensible end-effector frame and task space:

| name | source | end-effector frame | task | joints |
| --- | --- | --- | --- | --- |
| ``finger`` | the project's ``urdf/finger.urdf`` | ``fingertip`` | planar (x, y) | 2 |
| ``double_pendulum`` | example-robot-data | ``tip`` (added, see below) | planar (y, z) | 2 |
| ``ur5`` | example-robot-data ``ur5_robot.urdf`` | ``tool0`` | position (x, y, z) | 6 |
| ``panda`` | example-robot-data ``panda.urdf`` (fingers locked) | ``panda_hand_tcp`` | pose | 7 |

The finger's URDF is the committed output of ``sim.physics.finger.finger_urdf()`` (a test keeps
them equal); the library reads the file and never imports ``sim``, so nothing is
duplicated. It is found next to the package in a source checkout (the project's install
is editable); :func:`register_robot` adds any other robot, including a finger with
parameter errors, under a name.

example-robot-data 6.x ships its robot files under ``cmeel.prefix/share/example-robot-data
/robots`` of its installed distribution and has no Python loader on PyPI;
:func:`example_robot_data_dir` finds that folder from the distribution's file list
(``importlib.metadata``), never from a hard-coded site-packages path, and
:func:`resolve_package_uri` turns its ``package://example-robot-data/...`` mesh URIs into
files. :func:`inspect_urdf` uses yourdfpy to list a URDF's links, joints and frames,
check that every mesh it names exists, and validate it.

Assumptions for ``double_pendulum`` (its URDF gives joint limits 0..0 and effort 0, which
would lock it): position limits +-pi rad and an effort limit of 5 N m per joint (about
eight times the largest gravity torque, 0.6 N m, with the arm horizontal); the ``tip``
frame is 0.2 m along link 2's z axis (twice its centre-of-mass height, 0.10 m).
"""

from __future__ import annotations

import importlib.metadata
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import MaxwellControlError, ModelError, ParameterError
from .robot_model import RobotModel, _read_urdf, armature_from_transmissions, lock_joints

ERD_DISTRIBUTION = "example-robot-data"
_ERD_SUBDIR = ("share", "example-robot-data", "robots")
#: The finger's URDF, shipped as package data (``maxwell_control/data/finger.urdf``).
FINGER_URDF = Path(__file__).resolve().parent / "data" / "finger.urdf"


def example_robot_data_dir() -> Path:
    """The ``robots`` folder of the installed example-robot-data distribution.

    Raises:
        ModelError: the distribution is not installed or ships no robots folder.
    """
    try:
        dist = importlib.metadata.distribution(ERD_DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError as exc:
        raise ModelError(
            ERD_DISTRIBUTION, "not installed (pip install example-robot-data)"
        ) from exc
    for f in dist.files or ():
        parts = Path(str(f)).parts
        for i in range(len(parts) - 3):
            if parts[i : i + 3] == _ERD_SUBDIR:
                root = Path(str(dist.locate_file(Path(*parts[: i + 3]))))
                if root.is_dir():
                    return root
    raise ModelError(ERD_DISTRIBUTION, f"no {'/'.join(_ERD_SUBDIR)} folder in the distribution")


def package_dirs() -> list[Path]:
    """Folders that ``package://`` URIs resolve against (for Pinocchio's geometry loaders)."""
    robots = example_robot_data_dir()
    return [robots.parent.parent, robots]


_PACKAGE_URI = re.compile(r"^package://([^/]+)/(.*)$")


def resolve_package_uri(uri: str, search: Sequence[Path] | None = None) -> Path:
    """The file a ``package://NAME/rest`` (or ``file://``, or plain) mesh URI points to.

    ``NAME`` is looked up as a folder in each search folder (default:
    :func:`package_dirs`), so ``package://example-robot-data/robots/...`` and ROS-style
    ``package://ur_description/...`` both resolve. The path is returned whether or not
    the file exists (see :func:`inspect_urdf` for the check).
    """
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    m = _PACKAGE_URI.match(uri)
    if m is None:
        return Path(uri)
    name, rest = m.groups()
    folders = list(search) if search is not None else package_dirs()
    for base in folders:
        candidate = Path(base) / name / rest
        if candidate.exists():
            return candidate
    return Path(folders[0]) / name / rest if folders else Path(name) / rest


@dataclass(frozen=True)
class RobotSpec:
    """How to load one robot by name.

    Attributes:
        name: The name ``load_robot`` takes.
        urdf: A callable returning the URDF path (resolved when loading).
        ee_frame: Default end-effector frame.
        task_rows: Default task rows (a preset or row names).
        q0: A default, non-singular starting configuration, rad.
        locked_joints: Joints to lock (with ``locked_positions``, m or rad).
        effort_limit: Override of the URDF's effort limits, N m (None: keep).
        position_limits: Override (lower, upper), rad (None: keep).
        extra_frames: (name, parent frame, translation in it, m) operational frames to add.
        description: One line for listings.
    """

    name: str
    urdf: Callable[[], Path]
    ee_frame: str
    task_rows: str | tuple[str, ...]
    q0: tuple[float, ...]
    locked_joints: tuple[str, ...] = ()
    locked_positions: tuple[float, ...] | None = None
    effort_limit: float | None = None
    position_limits: tuple[float, float] | None = None
    extra_frames: tuple[tuple[str, str, tuple[float, float, float]], ...] = ()
    description: str = ""
    notes: dict[str, str] = field(default_factory=dict)


def _erd(*rel: str) -> Callable[[], Path]:
    return lambda: example_robot_data_dir().joinpath(*rel)


def _finger_urdf() -> Path:
    if not FINGER_URDF.is_file():
        raise ModelError(
            str(FINGER_URDF),
            "the finger URDF is package data of maxwell_control (data/finger.urdf) and is "
            "missing from this install; reinstall the package, or in a checkout regenerate "
            "it with sim.physics.finger.write_finger_urdf(maxwell_control.robots.FINGER_URDF)",
        )
    return FINGER_URDF


_REGISTRY: dict[str, RobotSpec] = {}


def register_robot(spec: RobotSpec, replace: bool = False) -> None:
    """Add a robot under ``spec.name`` (``replace=True`` to overwrite one)."""
    if not isinstance(spec, RobotSpec):
        raise ParameterError("spec", spec, "must be a RobotSpec")
    if spec.name in _REGISTRY and not replace:
        raise ParameterError("spec", spec.name, "a robot of that name exists; replace=True")
    _REGISTRY[spec.name] = spec


for _spec in (
    RobotSpec(
        "finger", _finger_urdf, "fingertip", "planar", (-np.pi / 2, np.pi / 2),
        description="the paper's two-joint high-speed finger (horizontal plane)",
    ),
    RobotSpec(
        "double_pendulum",
        _erd("double_pendulum_description", "urdf", "double_pendulum.urdf"),
        "tip", ("y", "z"), (2.0, -1.5),
        effort_limit=5.0, position_limits=(-np.pi, np.pi),
        extra_frames=(("tip", "link2", (0.0, 0.0, 0.2)),),
        description="two links in the vertical y-z plane, in gravity",
    ),
    RobotSpec(
        "ur5", _erd("ur_description", "urdf", "ur5_robot.urdf"), "tool0", "position",
        (0.0, -1.0, 1.5, -2.07, -1.57, 0.0),
        description="Universal Robots UR5, 6 joints; 3-D position task (redundant by 3)",
    ),
    RobotSpec(
        "panda", _erd("panda_description", "urdf", "panda.urdf"), "panda_hand_tcp", "pose",
        (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        locked_positions=(0.04, 0.04),
        description="Franka Emika Panda, 7 joints (fingers locked); 6-D pose task",
    ),
):  # fmt: skip
    register_robot(_spec)


def robot_names() -> list[str]:
    """Names ``load_robot`` accepts."""
    return sorted(_REGISTRY)


def robot_spec(name: str) -> RobotSpec:
    """The :class:`RobotSpec` of a registered robot."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ParameterError("name", name, f"unknown robot; known: {robot_names()}") from None


def build_robot_pin_model(spec: RobotSpec) -> pin.Model:
    """The Pinocchio model of ``spec`` (locked joints removed, overrides and frames applied)."""
    path = spec.urdf()
    xml_text, source = _read_urdf(path)
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        raise ModelError(source, f"Pinocchio could not build the model: {exc}") from exc
    model.armature = armature_from_transmissions(xml_text, model, source)
    model = lock_joints(model, spec.locked_joints, spec.locked_positions, source)
    if spec.effort_limit is not None:
        model.effortLimit = np.full(model.nv, float(spec.effort_limit))
    if spec.position_limits is not None:
        lo, hi = spec.position_limits
        model.lowerPositionLimit = np.full(model.nq, float(lo))
        model.upperPositionLimit = np.full(model.nq, float(hi))
    for fname, parent, xyz in spec.extra_frames:
        if not model.existFrame(parent):
            raise ModelError(source, f"no frame {parent!r} to attach {fname!r} to")
        pf = model.frames[model.getFrameId(parent)]
        placement = pf.placement * pin.SE3(np.eye(3), np.array(xyz, dtype=float))
        model.addFrame(pin.Frame(fname, pf.parentJoint, placement, pin.FrameType.OP_FRAME))
    model.name = spec.name
    return model


def load_robot(
    name: str,
    task_rows: str | Sequence[str | int] | None = None,
    ee_frame: str | None = None,
) -> RobotModel:
    """A registered robot as a :class:`RobotModel` (defaults from its :class:`RobotSpec`).

    Args:
        name: One of :func:`robot_names` (``finger``, ``double_pendulum``, ``ur5``,
            ``panda``, or a registered one).
        task_rows: Override the task (e.g. ``"position"`` for the Panda).
        ee_frame: Override the end-effector frame.
    """
    spec = robot_spec(name)
    model = build_robot_pin_model(spec)
    return RobotModel(
        model,
        ee_frame or spec.ee_frame,
        spec.task_rows if task_rows is None else task_rows,
        source=str(spec.urdf()),
    )


@dataclass
class UrdfReport:
    """What :func:`inspect_urdf` found in a URDF.

    Attributes:
        path: The file.
        robot_name: ``<robot name>``.
        links: Link names.
        actuated_joints: Names of the joints that move.
        frames: Pinocchio's frame names (candidates for ``ee_frame``).
        meshes: Every mesh URI, resolved to a path.
        missing_meshes: The URIs whose file does not exist.
        valid: yourdfpy's validation result.
        nq, nv: Pinocchio's configuration and velocity sizes.
    """

    path: Path
    robot_name: str
    links: list[str]
    actuated_joints: list[str]
    frames: list[str]
    meshes: dict[str, Path]
    missing_meshes: list[str]
    valid: bool
    nq: int
    nv: int

    def raise_if_unusable(self) -> None:
        """Raise :class:`ModelError` if the URDF is invalid or misses meshes."""
        if not self.valid:
            raise ModelError(str(self.path), "yourdfpy validation failed")
        if self.missing_meshes:
            raise ModelError(str(self.path), f"missing meshes: {self.missing_meshes}")


def inspect_urdf(urdf: str | os.PathLike, search: Sequence[Path] | None = None) -> UrdfReport:
    """List a URDF's links, joints and frames, resolve and check its meshes, validate it.

    Args:
        urdf: Path to a ``.urdf`` file.
        search: Folders ``package://`` URIs resolve against (default :func:`package_dirs`
            plus the URDF's own folder and its parents).

    Raises:
        ModelError: the file is missing, malformed, or neither yourdfpy nor Pinocchio can
            read it.
    """
    import yourdfpy  # only needed here; not on the control path

    path = Path(urdf)
    xml_text, source = _read_urdf(path)
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise ModelError(source, f"malformed XML: {exc}") from exc
    folders = list(search) if search is not None else []
    if search is None:
        try:
            folders += package_dirs()
        except MaxwellControlError:
            pass
        folders += [path.resolve().parent, *path.resolve().parents]
    meshes = {}
    for mesh in root.iter("mesh"):
        uri = mesh.get("filename", "")
        p = resolve_package_uri(uri, folders)
        if not p.is_absolute():
            p = path.resolve().parent / p
        meshes[uri] = p
    missing = sorted(u for u, p in meshes.items() if not p.is_file())
    try:
        robot = yourdfpy.URDF.load(
            str(path),
            build_scene_graph=False,
            load_meshes=False,
            filename_handler=lambda fname: str(meshes.get(fname, fname)),
        )
    except Exception as exc:  # yourdfpy raises a variety of parser errors
        raise ModelError(source, f"yourdfpy could not read it: {exc}") from exc
    valid = bool(robot.validate())
    try:
        model = pin.buildModelFromXML(xml_text)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(source, f"Pinocchio could not build the model: {exc}") from exc
    return UrdfReport(
        path=path,
        robot_name=robot.robot.name,
        links=list(robot.link_map),
        actuated_joints=list(robot.actuated_joint_names),
        frames=[f.name for f in model.frames],
        meshes=meshes,
        missing_meshes=missing,
        valid=valid,
        nq=model.nq,
        nv=model.nv,
    )
