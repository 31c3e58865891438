"""Robots by name, and tools for bringing your own URDF.

``load_robot(name)`` gives a :class:`~maxwell_control.robot_model.RobotModel` with a
sensible end-effector frame and task space. The names are the project's finger, the
curated robots below, and every serial arm in the installed example-robot-data,
discovered by walking its ``robots`` folder (:func:`robot_names`, :func:`list_robots`):
a file's name is its stem, and its frame, task, posture and locked gripper joints follow
the documented rules of :func:`spec_from_urdf` (the same rules read any URDF given by
path: ``load_robot("my_arm.urdf")``). Files that are not serial arms are listed with the
reason in :data:`SKIPPED`. The curated robots:

| name | source | end-effector frame | task | joints |
| --- | --- | --- | --- | --- |
| ``finger`` | package data ``data/finger.urdf`` | ``fingertip`` | planar (x, y) | 2 |
| ``double_pendulum`` | example-robot-data | ``tip`` (added, see below) | planar (y, z) | 2 |
| ``ur5`` | example-robot-data ``ur5_robot.urdf`` | ``tool0`` | position (x, y, z) | 6 |
| ``panda`` | example-robot-data ``panda.urdf`` (fingers locked) | ``panda_hand_tcp`` | pose | 7 |

The finger's URDF is the committed output of ``sim.physics.finger.finger_urdf()``, shipped
as package data (a test keeps it, ``urdf/finger.urdf`` and the generator equal); the
library reads the file and never imports ``sim``. :func:`register_robot` adds any other
robot, including a finger with parameter errors, under a name (for the running process).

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
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import MaxwellControlError, ModelError, ParameterError
from .model_checks import check_urdf_physics
from .robot_model import (
    RobotModel,
    _read_urdf,
    armature_from_transmissions,
    build_checked_model,
    build_model_from_xml,
    find_frame,
    frame_type_name,
    lock_joints,
    parse_urdf_xml,
)

ERD_DISTRIBUTION = "example-robot-data"
#: Moving joints whose name matches this (case-insensitive) are gripper or finger joints
#: and are locked (see :func:`spec_from_urdf`).
GRIPPER_PATTERN = re.compile(r"finger|gripper|jaw|knuckle|thumb|claw|hand", re.IGNORECASE)
#: Tool-frame name tiers, best first (name tokens split at non-alphanumerics).
TOOL_FRAME_TIERS = (("tcp",), ("tool0",), ("tool", "flange"), ("ee", "eef", "endeffector"))
#: An arm has at least this many moving joints after locking.
MIN_ARM_DOF = 2
#: Candidates of the default-posture rule (seeded: ``numpy.random.default_rng(0)``).
Q0_CANDIDATES = 64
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
    check_physics: bool = True
    origin: str = "registered"
    nv: int | None = None

    @property
    def dof(self) -> int:
        """Joint velocities the robot moves (locked joints removed)."""
        return len(self.q0) if self.nv is None else self.nv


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
        raise ParameterError("spec", type(spec), "must be a RobotSpec")  # not a model dump
    if spec.name in _REGISTRY and not replace:
        raise ParameterError("spec", spec.name, "a robot of that name exists; replace=True")
    _REGISTRY[spec.name] = spec


for _spec in (
    RobotSpec(
        "finger", _finger_urdf, "fingertip", "planar", (-np.pi / 2, np.pi / 2),
        description="the paper's two-joint high-speed finger (horizontal plane)",
        origin="project",
    ),
    RobotSpec(
        "double_pendulum",
        _erd("double_pendulum_description", "urdf", "double_pendulum.urdf"),
        "tip", ("y", "z"), (2.0, -1.5),
        effort_limit=5.0, position_limits=(-np.pi, np.pi),
        extra_frames=(("tip", "link2", (0.0, 0.0, 0.2)),),
        description="two links in the vertical y-z plane, in gravity",
        origin="curated",
    ),
    RobotSpec(
        "ur5", _erd("ur_description", "urdf", "ur5_robot.urdf"), "tool0", "position",
        (0.0, -1.0, 1.5, -2.07, -1.57, 0.0),
        description="Universal Robots UR5, 6 joints; 3-D position task (redundant by 3)",
        origin="curated",
    ),
    RobotSpec(
        "panda", _erd("panda_description", "urdf", "panda.urdf"), "panda_hand_tcp", "pose",
        (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
        locked_joints=("panda_finger_joint1", "panda_finger_joint2"),
        locked_positions=(0.04, 0.04),
        description="Franka Emika Panda, 7 joints (fingers locked); 6-D pose task",
        origin="curated",
    ),
):  # fmt: skip
    register_robot(_spec)


def robot_names() -> list[str]:
    """Names ``load_robot`` accepts: registered, curated and discovered robots."""
    _discover()
    return sorted(_REGISTRY)


def robot_spec(name: str) -> RobotSpec:
    """The :class:`RobotSpec` of a robot by name (an alias such as ``ur5_robot`` -> ``ur5``)."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    _discover()
    name = _ALIASES.get(name, name)
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ParameterError("name", name, f"unknown robot; known: {robot_names()}") from None


def resolve_robot(name: str | os.PathLike, check_physics: bool | None = None) -> RobotSpec:
    """The spec of a robot name, or of a URDF path (``*.urdf``, by :func:`spec_from_urdf`)."""
    text = os.fspath(name)
    if isinstance(name, os.PathLike) or text.endswith(".urdf") or os.sep in text:
        if text not in _REGISTRY:
            return spec_from_urdf(
                Path(text), check_physics=True if check_physics is None else check_physics
            )
    return robot_spec(text)


def build_robot_pin_model(spec: RobotSpec, check_physics: bool | None = None) -> pin.Model:
    """The Pinocchio model of ``spec`` (locked joints removed, overrides and frames applied).

    The robot-file checks (:func:`~maxwell_control.model_checks.check_urdf_physics`) run
    unless ``check_physics`` (default: ``spec.check_physics``) is False.
    """
    xml_text, source = _read_urdf(spec.urdf())
    check = spec.check_physics if check_physics is None else check_physics
    model = build_checked_model(xml_text, source, spec.locked_joints, spec.locked_positions, check)
    if spec.effort_limit is not None:
        model.effortLimit = np.full(model.nv, float(spec.effort_limit))
    if spec.position_limits is not None:
        lo, hi = spec.position_limits
        model.lowerPositionLimit = np.full(model.nq, float(lo))
        model.upperPositionLimit = np.full(model.nq, float(hi))
    for fname, parent, xyz in spec.extra_frames:
        if not model.existFrame(parent.rpartition(":")[0] or parent):
            raise ModelError(source, f"no frame {parent!r} to attach {fname!r} to")
        model.addFrame(_extra_frame(model, fname, parent, xyz))
    model.name = spec.name
    return model


def load_robot(
    name: str | os.PathLike,
    task_rows: str | Sequence[str | int] | None = None,
    ee_frame: str | None = None,
    check_physics: bool | None = None,
) -> RobotModel:
    """A robot by name, or any URDF file, as a :class:`RobotModel`.

    Args:
        name: One of :func:`robot_names` (the project's ``finger``, the curated
            ``double_pendulum``, ``ur5``, ``panda``, every serial arm discovered in
            example-robot-data by its URDF stem, or a registered one), or a path to a
            ``.urdf`` file (read by the rules of :func:`spec_from_urdf`).
        task_rows: Override the task (e.g. ``"position"`` for the Panda).
        ee_frame: Override the end-effector frame (``"NAME"`` or ``"NAME:TYPE"``).
        check_physics: Run the robot-file checks (default: the spec's, True); False is
            the documented opt-out.

    Attributes:
        (none) -- see :func:`list_robots` for every name with its DoF, frame and task.
    """
    spec = resolve_robot(name, check_physics=check_physics)
    model = build_robot_pin_model(spec, check_physics)
    return RobotModel(
        model,
        ee_frame or spec.ee_frame,
        spec.task_rows if task_rows is None else task_rows,
        source=str(spec.urdf()),
    )


# -- robots discovered by rule -----------------------------------------------------------
class NotAnArmError(ModelError):
    """A robot file is not a serial arm (branched, too few joints, or multi-DoF joints)."""


def _tokens(name: str) -> list[str]:
    low = name.lower().replace("end_effector", "endeffector").replace("end-effector", "x")
    return [t for t in re.split(r"[^a-z0-9]+", low) if t]


def gripper_joints(model: pin.Model, xml_text: str = "") -> list[str]:
    """The joints the gripper/finger rule locks (see :func:`spec_from_urdf`)."""
    mimic = set()
    if xml_text:
        for joint in ET.fromstring(xml_text).iter("joint"):
            if joint.find("mimic") is not None:
                mimic.add(joint.get("name", ""))
    names = list(model.names)[1:]
    hits = [n for n in names if GRIPPER_PATTERN.search(n) or n in mimic]
    if len(names) - len(hits) < MIN_ARM_DOF:
        hits = [n for n in hits if n in mimic]  # an arm of "finger" joints: keep them
    return hits


def _locked_position(model: pin.Model, name: str) -> float:
    jid = model.getJointId(name)
    iq = model.joints[jid].idx_q
    lo, hi = model.lowerPositionLimit[iq], model.upperPositionLimit[iq]
    return float(np.clip(0.0, lo, hi)) if lo <= hi else 0.0


def is_serial(model: pin.Model) -> bool:
    """Every joint is the child of the one before, with one velocity (revolute,
    continuous or prismatic), and there are at least :data:`MIN_ARM_DOF` of them."""
    return (
        model.njoints - 1 >= MIN_ARM_DOF
        and all(model.parents[j] == j - 1 for j in range(1, model.njoints))
        and all(model.joints[j].nv == 1 for j in range(1, model.njoints))
    )


def default_ee_frame(model: pin.Model, with_tier: bool = False):
    """The end-effector rule: on the last joint of the chain, the first tier of
    :data:`TOOL_FRAME_TIERS` that names a frame (``tcp``; ``tool0``; ``tool``/``flange``;
    ``ee``/``eef``/``end_effector``), else any frame there; among several, the one
    farthest from the joint (the last on a tie). ``NAME:TYPE`` when the name is shared.
    ``with_tier``: return (frame, whether a tool tier named it)."""
    last = model.njoints - 1
    frames = [
        k
        for k in range(len(model.frames))
        if model.frames[k].parentJoint == last and model.frames[k].type != pin.FrameType.JOINT
    ]
    if not frames:
        frames = [k for k in range(len(model.frames)) if model.frames[k].parentJoint == last]
    chosen = frames
    named = False
    for tier in TOOL_FRAME_TIERS:
        hit = [k for k in frames if set(_tokens(model.frames[k].name)) & set(tier)]
        if hit:
            chosen, named = hit, True
            break
    dist = [float(np.linalg.norm(model.frames[k].placement.translation)) for k in chosen]
    best = max(range(len(chosen)), key=lambda i: (round(dist[i], 9), i))
    fr = model.frames[chosen[best]]
    if with_tier:
        return _frame_spelling(model, fr), named
    return _frame_spelling(model, fr)


def _frame_spelling(model: pin.Model, fr) -> str:
    if sum(f.name == fr.name for f in model.frames) > 1:
        return f"{fr.name}:{frame_type_name(fr.type)}"
    return fr.name


def _tip_frame(model: pin.Model, frame: str) -> tuple | None:
    """``("tip", parent, xyz)`` when ``frame`` is at the last joint's origin (see
    :func:`spec_from_urdf`), else None."""
    fid = find_frame(model, frame)
    last = model.njoints - 1
    fr = model.frames[fid]
    if fr.parentJoint != last or np.linalg.norm(fr.placement.translation) > 1e-9:
        return None
    lever = model.inertias[last].lever
    if np.linalg.norm(lever) < 1e-9 or model.existFrame("tip"):
        return None
    xyz = fr.placement.actInv(2.0 * lever)
    return ("tip", frame, tuple(float(x) for x in xyz))


def _extra_frame(model: pin.Model, name: str, parent: str, xyz) -> pin.Frame:
    pf = model.frames[find_frame(model, parent)]
    placement = pf.placement * pin.SE3(np.eye(3), np.array(xyz, dtype=float))
    return pin.Frame(name, pf.parentJoint, placement, pin.FrameType.OP_FRAME)


def _tangent_box(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(model.nv, -np.pi)
    hi = np.full(model.nv, np.pi)
    for j in range(1, model.njoints):
        jm = model.joints[j]
        if jm.nq == jm.nv:  # revolute or prismatic: the URDF limits (clipped to +-pi)
            a = model.lowerPositionLimit[jm.idx_q]
            b = model.upperPositionLimit[jm.idx_q]
            lo[jm.idx_v] = max(a, -np.pi) if np.isfinite(a) else -np.pi
            hi[jm.idx_v] = min(b, np.pi) if np.isfinite(b) else np.pi
    return lo, hi


def default_task(model: pin.Model, frame_id: int, q0: np.ndarray) -> str | tuple[str, ...]:
    """The task rule: 6+ joints ``pose``; 3-5 ``position``; 2 the two world position axes
    along which the frame moves most at q0 (largest Jacobian rows)."""
    if model.nv >= 6:
        return "pose"
    if model.nv >= 3:
        return "position"
    data = model.createData()
    J = pin.computeFrameJacobian(model, data, q0, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
    rows = sorted(np.argsort(-np.linalg.norm(J, axis=1), kind="stable")[:2].tolist())
    return tuple("xyz"[r] for r in rows)


def default_q0(model: pin.Model, frame_id: int, rows: np.ndarray) -> np.ndarray:
    """The posture rule: of the limits' midpoint and :data:`Q0_CANDIDATES` - 1 seeded draws
    in the central half of each joint's range (clipped to +-pi), the one where the gravity
    torque is at most half the effort limit on every joint and the task Jacobian (position
    rows divided by the frame's distance from the first joint) has the largest smallest
    singular value; if none meets the torque bound, the one nearest to it."""
    lo, hi = _tangent_box(model)
    mid, half = 0.5 * (lo + hi), 0.25 * (hi - lo)
    rng = np.random.default_rng(0)
    cands = [mid, *rng.uniform(mid - half, mid + half, size=(Q0_CANDIDATES - 1, model.nv))]
    data = model.createData()
    effort = np.where(model.effortLimit > 0, model.effortLimit, np.inf)
    best, best_key = None, None
    for x in cands:
        q = pin.integrate(model, pin.neutral(model), x)
        g = pin.computeGeneralizedGravity(model, data, q)
        load = float(np.max(np.abs(g) / effort))
        J = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL_WORLD_ALIGNED)
        reach = max(
            float(np.linalg.norm(data.oMf[frame_id].translation - data.oMi[1].translation)), 1e-3
        )
        J = J.copy()
        J[:3] /= reach
        sv = float(np.linalg.svd(J[rows], compute_uv=False).min())
        key = (load <= 0.5, sv if load <= 0.5 else -load)
        if best_key is None or key > best_key:
            best, best_key = q, key
    return np.asarray(best, dtype=float)


def spec_from_urdf(
    path: Path,
    name: str | None = None,
    ee_frame: str | None = None,
    task_rows: str | tuple[str, ...] | None = None,
    check_physics: bool = True,
    origin: str = "file",
) -> RobotSpec:
    """A :class:`RobotSpec` for any serial-arm URDF, by the documented rules.

    - name: the file's stem;
    - locked joints: every moving joint whose name matches :data:`GRIPPER_PATTERN`
      (``finger``, ``gripper``, ``jaw``, ``knuckle``, ``thumb``, ``claw``, ``hand``) or that
      mimics another, unless fewer than :data:`MIN_ARM_DOF` joints would remain (then only
      mimic joints); held at 0 clipped into their limits;
    - serial: after locking, every joint is the child of the previous one, 1-DoF
      (else :class:`NotAnArmError`);
    - end-effector frame: :func:`default_ee_frame`; task: :func:`default_task`;
      posture q0: :func:`default_q0`;
    - URDF effort limits that are all 0 read as "none given": unbounded (inf); position
      limits with lower >= upper on every joint (``0 0``) likewise: +-pi rad;
    - when no tool frame is named and the farthest frame sits at the last joint's origin
      (the last joint would not move it), a frame ``tip`` is added at twice the last
      body's centre of mass (the curated double pendulum's rule).

    Raises:
        ModelError: the file cannot be built; NotAnArmError: not a serial arm.
    """
    path = Path(path)
    xml_text, source = _read_urdf(path)
    model = build_model_from_xml(xml_text, source)
    locked = gripper_joints(model, xml_text)
    positions = tuple(_locked_position(model, n) for n in locked)
    reduced = lock_joints(model, locked, positions, source)
    if not is_serial(reduced):
        raise NotAnArmError(
            source,
            f"not a serial arm: {reduced.njoints - 1} moving joints after locking "
            f"{locked}, parents {list(reduced.parents)[1:]}",
        )
    if check_physics:  # the robot-file checks before the rules: they need a sound model
        model.armature = armature_from_transmissions(xml_text, model, source)
        check_urdf_physics(xml_text, model, source, locked)
    effort = None
    if np.all(reduced.effortLimit <= 0.0):
        effort = float("inf")
        reduced.effortLimit = np.full(reduced.nv, np.inf)
    position_limits = None
    lo, hi = reduced.lowerPositionLimit, reduced.upperPositionLimit
    if np.all(lo >= hi):  # "0 0" everywhere: limits not given
        position_limits = (-np.pi, np.pi)
        reduced.lowerPositionLimit = np.full(reduced.nq, -np.pi)
        reduced.upperPositionLimit = np.full(reduced.nq, np.pi)
    extra: tuple = ()
    if ee_frame is None:
        frame, named = default_ee_frame(reduced, with_tier=True)
        tip = None if named else _tip_frame(reduced, frame)
        if tip is not None:
            extra = (tip,)
            reduced.addFrame(_extra_frame(reduced, *tip))
            frame = tip[0]
    else:
        frame = ee_frame
    fid = find_frame(reduced, frame, source)
    pos_rows = np.arange(3)
    if task_rows is None:
        q_try = default_q0(reduced, fid, pos_rows if reduced.nv < 6 else np.arange(6))
        task = default_task(reduced, fid, q_try)
    else:
        task = task_rows
    from .robot_model import parse_task_rows

    rows = parse_task_rows(task)
    q0 = default_q0(reduced, fid, rows)
    J = pin.computeFrameJacobian(reduced, reduced.createData(), q0, fid, pin.LOCAL_WORLD_ALIGNED)
    if np.linalg.svd(J[rows], compute_uv=False).min() < 1e-6:
        raise NotAnArmError(
            source,
            f"frame {frame!r} cannot move along every row of the task {task!r} at any "
            f"candidate posture (its Jacobian is singular); choose a task "
            "(task_rows=, --task) or a frame (ee_frame=, --frame)",
        )
    resolved = path.resolve()
    return RobotSpec(
        name or path.stem,
        lambda: resolved,
        frame,
        task,
        tuple(float(x) for x in q0),
        locked_joints=tuple(locked),
        locked_positions=positions if locked else None,
        effort_limit=effort,
        position_limits=position_limits,
        extra_frames=extra,
        description=f"{path.name}, {reduced.nv} joints" + (f", locked {locked}" if locked else ""),
        check_physics=check_physics,
        origin=origin,
        nv=reduced.nv,
        notes={"effort_zero_is_unbounded": "yes"} if effort is not None else {},
    )


_ALIASES: dict[str, str] = {}
#: Files of example-robot-data that are not discovered as arms, with the reason.
SKIPPED: dict[str, str] = {}
_DISCOVERED = False


def _discover() -> None:
    global _DISCOVERED
    if _DISCOVERED:
        return
    _DISCOVERED = True
    try:
        root = example_robot_data_dir()
    except ModelError as exc:
        SKIPPED["example-robot-data"] = str(exc)
        return
    curated = {}
    for n, sp in _REGISTRY.items():
        try:
            curated[str(Path(sp.urdf()).resolve())] = n
        except ModelError:
            continue
    found: dict[str, list[tuple[Path, RobotSpec | None]]] = {}
    for path in sorted(root.rglob("*.urdf")):
        rel = str(path.relative_to(root))
        if str(path.resolve()) in curated:
            found.setdefault(path.stem, []).append((path, None))
            continue
        try:
            # by structure only; the checks run when it is loaded (a failure then says why)
            spec = spec_from_urdf(path, origin="example-robot-data", check_physics=False)
            spec = replace(spec, check_physics=True)
        except ModelError as exc:
            SKIPPED[rel] = exc.problem
            continue
        found.setdefault(path.stem, []).append((path, spec))
    for stem, entries in found.items():
        for path, spec in entries:
            name = stem if len(entries) == 1 else f"{path.relative_to(root).parts[0]}/{stem}"
            if spec is None:
                alias_of = curated[str(path.resolve())]
                if name != alias_of:
                    _ALIASES[name] = alias_of
                continue
            if name in _REGISTRY:
                SKIPPED[str(path.relative_to(root))] = f"name {name!r} is taken"
                continue
            _REGISTRY[name] = replace(spec, name=name)


def list_robots() -> list[dict]:
    """One row per robot ``load_robot`` knows: name, DoF, frame, task, origin, file."""
    rows = []
    for name in robot_names():
        sp = _REGISTRY[name]
        task = sp.task_rows if isinstance(sp.task_rows, str) else ",".join(sp.task_rows)
        try:
            where = str(sp.urdf())
        except ModelError as exc:
            where = f"(missing: {exc.problem})"
        aliases = sorted(a for a, t in _ALIASES.items() if t == name)
        rows.append(
            {
                "name": name, "dof": sp.dof, "frame": sp.ee_frame, "task": task,
                "origin": sp.origin, "urdf": where, "aliases": aliases,
                "locked": list(sp.locked_joints),
            }
        )  # fmt: skip
    return rows


def format_robot_list(rows: list[dict] | None = None) -> str:
    """:func:`list_robots` as aligned text (what ``maxwell-sim list --robots`` prints)."""
    rows = list_robots() if rows is None else rows
    lines = [f"{'name':34s} {'dof':>3s}  {'frame':28s} {'task':9s} origin"]
    for r in rows:
        alias = f"  (also {', '.join(r['aliases'])})" if r["aliases"] else ""
        lines.append(
            f"{r['name']:34s} {r['dof']:3d}  {r['frame']:28s} {r['task']:9s} {r['origin']}{alias}"
        )
    return "\n".join(lines)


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
    root = parse_urdf_xml(xml_text, source)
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
    model = build_model_from_xml(xml_text, source)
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
