"""Robot model: a Pinocchio model of any URDF, seen from one end-effector frame.

All vectors are in the world frame; Jacobians are Pinocchio's ``LOCAL_WORLD_ALIGNED``
ones (origin at the frame, axes of the world). Per control step :meth:`RobotModel.update`
makes three Pinocchio calls (``computeAllTerms``; ``getFrameJacobian``, which also places
the frame: it sets ``data.oMf[frame]`` from the joint placements; and the frame's classical
acceleration, which with zero joint acceleration is ``dJ dq``) and exposes:

- ``M_q`` (nv, nv): joint-space inertia (CRBA, with the reflected rotor inertia), kg m^2.
  A view of Pinocchio's ``data.M``, overwritten by the next update.
- ``nle`` (nv,): Coriolis, centrifugal and gravity torques (``data.nle``, a view), N m.
- ``h`` (nv,): ``nle`` plus the model's viscous friction ``damping * dq``, N m (eq. 1).
- ``J_task_world`` (m, nv): rows ``task_rows`` of the frame Jacobian (m/rad for the
  position rows, rad/rad for the rotation rows).
- ``dJdq_task_world`` (m,): the same rows of ``dJ dq`` (m/s^2, rad/s^2).
- ``r_tip_world`` (3,): frame position, m; ``R_tip_world`` (3, 3): frame orientation
  (views of Pinocchio's ``data.oMf[frame]``, overwritten by the next update).
- ``dr_task_world`` (m,): ``J dq`` (m/s, rad/s).

Task spaces (``task_rows``): any distinct rows of the 6-D frame twist, by name
``x, y, z`` (position, m) and ``rx, ry, rz`` (rotation, rad), or a preset:
``"planar"`` = (x, y), ``"position"`` = (x, y, z), ``"pose"`` = (x, y, z, rx, ry, rz).
The rotation coordinates of the endpoint are the world-frame rotation vector
``phi = log3(R R_0^T)`` of the rotation since ``R_0`` (see :meth:`task_displacement_world`);
their rates are taken as the world angular velocity ``omega``, which is exact to first
order in |phi| (``dphi/dt = J_l(phi)^-1 omega = omega - phi x omega / 2 + O(|phi|^2)``).

Reflected rotor inertia (armature) is not part of standard URDF. The project reads it
from the URDF's ``<transmission>`` elements: ``<mechanicalReduction>`` N and a
``<rotorInertia>`` I_r (kg m^2) of the actuator, giving ``armature = N^2 I_r``; other
parsers ignore the extra element. ``armature=`` overrides it.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import FrameNotFoundError, ModelError, ParameterError
from .model_checks import check_urdf_physics
from .validation import as_finite_vector

TASK_AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}
TASK_PRESETS: dict[str, tuple[str, ...]] = {
    "planar": ("x", "y"),
    "position": ("x", "y", "z"),
    "pose": ("x", "y", "z", "rx", "ry", "rz"),
}
_LWA = pin.LOCAL_WORLD_ALIGNED


def _read_urdf(urdf: str | os.PathLike) -> tuple[str, str]:
    """Return (xml_text, source_name) from a path or an XML string."""
    text = str(urdf)
    if isinstance(urdf, os.PathLike) or not text.lstrip().startswith("<"):
        path = Path(text)
        if not path.is_file():
            raise ModelError(text, "URDF file not found")
        return path.read_text(), str(path)
    return text, "<urdf string>"


def armature_from_transmissions(
    xml_text: str, model: pin.Model, source: str = "urdf"
) -> np.ndarray:
    """Reflected rotor inertia per velocity index, N^2 I_r, kg m^2, from ``<transmission>``."""
    try:
        root = ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise ModelError(source, f"malformed XML: {exc}") from exc
    armature = np.zeros(model.nv)
    for trans in root.iter("transmission"):
        joint = trans.find("joint")
        actuator = trans.find("actuator")
        if joint is None or actuator is None:
            continue
        name = joint.get("name")
        reduction = actuator.findtext("mechanicalReduction") or trans.findtext(
            "mechanicalReduction"
        )
        rotor = actuator.findtext("rotorInertia")
        if rotor is None or name is None or not model.existJointName(name):
            continue
        where = f"transmission of joint {name!r}"
        n = _urdf_number(source, where, "mechanicalReduction", reduction, 1.0)
        i_r = _urdf_number(source, where, "rotorInertia", rotor, 0.0)
        jid = model.getJointId(name)
        idx = model.joints[jid].idx_v
        armature[idx : idx + model.joints[jid].nv] = n * n * i_r
    return armature


def _urdf_number(source: str, where: str, what: str, text: str | None, default: float) -> float:
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ModelError(
            source, f"{where}: {what} {text!r} is not a number", element=where, value=text
        ) from None


def parse_task_rows(task_rows: str | Sequence[str | int]) -> np.ndarray:
    """Indices 0..5 of the controlled twist rows from names, indices or a preset name."""
    if isinstance(task_rows, str):
        if task_rows not in TASK_PRESETS:
            raise ParameterError(
                "task_rows", task_rows, f"a preset must be one of {sorted(TASK_PRESETS)}"
            )
        task_rows = TASK_PRESETS[task_rows]
    rows = []
    for r in task_rows:
        if isinstance(r, str):
            idx = TASK_AXES.get(r)
        elif isinstance(r, int | np.integer):
            idx = int(r)
        else:
            idx = None
        if idx is None or not 0 <= idx < 6:
            raise ParameterError(
                "task_rows", task_rows, f"unknown task row {r!r}; use {list(TASK_AXES)}"
            )
        rows.append(idx)
    if not rows or len(set(rows)) != len(rows):
        raise ParameterError("task_rows", task_rows, "must name distinct rows")
    return np.array(rows, dtype=int)


def _as_slice(rows: np.ndarray) -> slice | np.ndarray:
    """A basic slice when the rows are contiguous (views instead of copies)."""
    if len(rows) and np.array_equal(rows, np.arange(rows[0], rows[0] + len(rows))):
        return slice(int(rows[0]), int(rows[0]) + len(rows))
    return rows


class RobotModel:
    """A Pinocchio model with an end-effector frame and controlled task rows.

    Args:
        model: The Pinocchio model (it is copied; the wrapper owns its copy).
        ee_frame: Name of the end-effector frame (e.g. the fingertip force-sensor frame).
        task_rows: Which rows of the 6-D frame twist are controlled: names
            (``"x", "y", "z", "rx", "ry", "rz"``), indices 0..5, or a preset
            (``"planar"``, ``"position"``, ``"pose"``); ``("x", "y")`` for the planar finger.
        source: Where the model came from, for error messages.

    Raises:
        FrameNotFoundError: ``ee_frame`` is not a frame of the model (the error lists
            the frames the model has), or names several (a link and a joint of the same
            name): the error lists each with its type; ``ee_frame="NAME:TYPE"`` (e.g.
            ``"gripper:BODY"``) chooses one.
        ParameterError: ``task_rows`` is empty, repeated or unknown, or has more rows
            than the robot has joints.
    """

    def __init__(
        self,
        model: pin.Model,
        ee_frame: str,
        task_rows: str | Sequence[str | int] = ("x", "y"),
        source: str = "pinocchio model",
    ) -> None:
        if not isinstance(model, pin.Model):
            raise ParameterError("model", model, "must be a pinocchio.Model")
        self.model = pin.Model(model)
        self.data = self.model.createData()
        self._fk_data = self.model.createData()
        self.source = source
        self.frame_id = find_frame(self.model, ee_frame, source)
        self.ee_frame = ee_frame
        self.task_rows = parse_task_rows(task_rows)
        self.task_dim = len(self.task_rows)
        self.nq, self.nv = self.model.nq, self.model.nv
        if self.task_dim > self.nv:
            raise ParameterError(
                "task_rows",
                task_rows,
                f"{self.task_dim} task rows need at least as many joints; the model has "
                f"nv={self.nv}",
            )
        rows = self.task_rows
        #: Position rows (indices into x, y, z) and rotation rows (into rx, ry, rz).
        self.position_rows = rows[rows < 3]
        self.rotation_rows = rows[rows >= 3] - 3
        #: True when the task rows are the position rows followed by the rotation rows.
        self.rows_sorted = bool(np.array_equal(rows, np.sort(rows)))
        self._rows = _as_slice(rows)
        self._pos = _as_slice(self.position_rows)
        self._rot = _as_slice(self.rotation_rows)
        self.has_rotation = len(self.rotation_rows) > 0
        self._lin_only = not self.has_rotation
        # Pinocchio's data arrays are stable views, updated in place by each call.
        self.M_q = self.data.M
        self.nle = self.data.nle
        oMf = self.data.oMf[self.frame_id]  # placed by getFrameJacobian at each update
        self.r_tip_world = oMf.translation
        self.R_tip_world = oMf.rotation
        self._dq = np.zeros(self.nv)
        self._J6 = np.zeros((6, self.nv))  # the last update's 6-row frame Jacobian
        self._acc6: np.ndarray | None = np.zeros(6)  # and the frame's classical acceleration
        self._dJ6 = np.zeros((6, self.nv))  # (or, where _acc6 is None, dJ: dJ dq = acc)
        # Does computeAllTerms fill both triangles of M (Pinocchio 4 does)? Checked once.
        q = pin.integrate(self.model, pin.neutral(self.model), 0.3 + 0.1 * np.arange(self.nv))
        pin.computeAllTerms(self.model, self.data, q, np.zeros(self.nv))
        self._triu = np.triu_indices(self.nv, 1)
        lower = self.M_q[self._triu[1], self._triu[0]]
        self._symmetrize = not np.array_equal(lower, self.M_q[self._triu])

    @classmethod
    def from_urdf(
        cls,
        urdf: str | os.PathLike,
        ee_frame: str,
        task_rows: str | Sequence[str | int] = ("x", "y"),
        armature: Sequence[float] | None = None,
        locked_joints: Sequence[str] = (),
        locked_positions: Sequence[float] | None = None,
        check_physics: bool = True,
    ) -> RobotModel:
        """Load a URDF (a path or the XML text) into Pinocchio.

        Args:
            urdf: Path to a ``.urdf`` file, or the XML text itself.
            ee_frame: End-effector frame name.
            task_rows: Controlled rows of the frame twist (see the class).
            armature: Reflected rotor inertia per joint velocity, kg m^2; by default read
                from the URDF's transmissions (zero where none is given).
            locked_joints: Joint names to lock (removed from the model with Pinocchio's
                ``buildReducedModel``), e.g. the Panda's two finger joints.
            locked_positions: Positions (rad or m) the locked joints are held at, one per
                locked joint; the model's neutral positions by default.
            check_physics: Run the robot-file checks of
                :func:`maxwell_control.model_checks.check_urdf_physics` on the links that
                move (``False``: the documented opt-out, load unchecked).

        Raises:
            ModelError: the file is missing, malformed or fails the checks (naming the
                file, the element and the value).
            FrameNotFoundError: ``ee_frame`` is missing or ambiguous.
        """
        xml_text, source = _read_urdf(urdf)
        try:
            model = build_model_from_xml(xml_text, source)
        except ModelError:
            if check_physics:  # a clearer message when a check names the bad value
                check_urdf_physics(xml_text, None, source, locked_joints)
            raise
        if armature is None:
            model.armature = armature_from_transmissions(xml_text, model, source)
        else:
            model.armature = as_finite_vector("armature", armature, model.nv)
        if check_physics:
            check_urdf_physics(xml_text, model, source, locked_joints)
        model = lock_joints(model, locked_joints, locked_positions, source)
        return cls(model, ee_frame, task_rows, source=source)

    # -- quantities -------------------------------------------------------------------
    @property
    def viscous_friction(self) -> np.ndarray:
        """Viscous friction per joint velocity, N m s/rad (``model.damping``)."""
        return self.model.damping.copy()

    @property
    def effort_limit(self) -> np.ndarray:
        """Torque limit per joint velocity, N m."""
        return self.model.effortLimit.copy()

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint position limits from the URDF, rad (or m)."""
        return self.model.lowerPositionLimit.copy(), self.model.upperPositionLimit.copy()

    @property
    def frame_names(self) -> list[str]:
        """Names of every frame of the model (candidates for ``ee_frame``)."""
        return [f.name for f in self.model.frames]

    @property
    def J_task_world(self) -> np.ndarray:
        """Task rows of the frame Jacobian at the last update (m, nv), m/rad and rad/rad."""
        return self._J6[self._rows]

    @property
    def dJdq_task_world(self) -> np.ndarray:
        """Task rows of ``dJ dq`` at the last update (m,), m/s^2 and rad/s^2."""
        if self._acc6 is None:  # the controller's 2x2 path keeps dJ itself (see there)
            return self._dJ6[self._rows] @ self._dq
        return self._acc6[self._rows]

    @property
    def h(self) -> np.ndarray:
        """Coriolis, centrifugal, gravity and viscous friction at the last update, N m."""
        return self.nle + self.model.damping * self._dq

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def check_configuration(self, name: str, q, dq=None) -> tuple[np.ndarray, np.ndarray | None]:
        q = as_finite_vector(name, q, self.nq)
        if dq is not None:
            dq = as_finite_vector("d" + name, dq, self.nv)
        return q, dq

    def update(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Compute every per-step quantity at joint position q (rad) and velocity dq (rad/s).

        ``q`` (nq,) and ``dq`` (nv,) must be float arrays (not checked here; the
        controller checks them).
        """
        model, data, fid = self.model, self.data, self.frame_id
        pin.computeAllTerms(model, data, q, dq)
        if self._symmetrize:
            M = self.M_q
            M[self._triu[1], self._triu[0]] = M[self._triu]
        self._dq = dq  # kept by reference for h and dr_task_world
        # the Jacobian also places the frame: r_tip_world, R_tip_world (views) are current
        self._J6 = pin.getFrameJacobian(model, data, fid, _LWA)
        self._acc6 = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector

    @property
    def dr_task_world(self) -> np.ndarray:
        """Task-row velocity ``J dq`` at the last update, m/s and rad/s."""
        return self.J_task_world @ self._dq

    def frame_placement_world(self, q) -> pin.SE3:
        """Placement (position, m; orientation) of the end-effector frame at q (FK only)."""
        q, _ = self.check_configuration("q", q)
        data = self._fk_data
        pin.framesForwardKinematics(self.model, data, q)
        return pin.SE3(data.oMf[self.frame_id])

    def tip_position_world(self, q: np.ndarray) -> np.ndarray:
        """Position of the end-effector frame in the world, m (forward kinematics only)."""
        return self.frame_placement_world(q).translation.copy()

    def task_displacement_world(
        self, position_world: np.ndarray, rotation_world: np.ndarray, placement_0: pin.SE3
    ) -> np.ndarray:
        """Task-row displacement of a frame pose from ``placement_0``, world axes.

        Position rows: ``p - p_0`` (m). Rotation rows: the world rotation vector
        ``log3(R R_0^T)`` (rad), the rows of ``rx, ry, rz`` that are controlled.
        Returned in the order of ``task_rows``.
        """
        six = np.zeros(6)
        six[:3] = position_world - placement_0.translation
        if self.has_rotation:
            six[3:] = pin.log3(rotation_world @ placement_0.rotation.T)
        return six[self.task_rows]

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.model.name!r}, ee_frame={self.ee_frame!r}, "
            f"task_rows={self.task_rows.tolist()}, nq={self.nq}, nv={self.nv})"
        )


FRAME_TYPES = {
    "OP_FRAME": pin.FrameType.OP_FRAME,
    "JOINT": pin.FrameType.JOINT,
    "FIXED_JOINT": pin.FrameType.FIXED_JOINT,
    "BODY": pin.FrameType.BODY,
    "SENSOR": pin.FrameType.SENSOR,
}


def _type_name(frame_type) -> str:
    return next(k for k, v in FRAME_TYPES.items() if v == frame_type)


def find_frame(model: pin.Model, ee_frame: str, source: str = "pinocchio model") -> int:
    """The index of the frame ``ee_frame`` (``"NAME"`` or ``"NAME:TYPE"``) in ``model``.

    Raises:
        FrameNotFoundError: no such frame, or ``NAME`` names several frames and no
            ``TYPE`` (``BODY``, ``JOINT``, ``FIXED_JOINT``, ``OP_FRAME``, ``SENSOR``) picks one.
    """
    names = [f.name for f in model.frames]
    if not isinstance(ee_frame, str):
        raise FrameNotFoundError(str(ee_frame), names, source)
    name, sep, type_name = ee_frame.rpartition(":")
    if not sep or type_name not in FRAME_TYPES:
        name, type_name = ee_frame, ""
    hits = [
        k
        for k, f in enumerate(model.frames)
        if f.name == name and (not type_name or f.type == FRAME_TYPES[type_name])
    ]
    if len(hits) == 1:
        return hits[0]
    if not hits:
        raise FrameNotFoundError(ee_frame, names, source)
    cands = [
        (name, _type_name(model.frames[k].type), model.names[model.frames[k].parentJoint])
        for k in hits
    ]
    raise FrameNotFoundError(ee_frame, names, source, candidates=cands)


def lock_joints(
    model: pin.Model,
    locked_joints: Sequence[str],
    locked_positions: Sequence[float] | None = None,
    source: str = "pinocchio model",
) -> pin.Model:
    """A reduced model with ``locked_joints`` held at ``locked_positions`` (or neutral)."""
    names = list(locked_joints)
    if not names:
        return model
    missing = [n for n in names if not model.existJointName(n)]
    if missing:
        joints = list(model.names)[1:]
        raise ModelError(source, f"no joint named {missing} to lock; joints: {joints}")
    q_ref = pin.neutral(model)
    ids = [model.getJointId(n) for n in names]
    if locked_positions is not None:
        pos = as_finite_vector("locked_positions", locked_positions)
        if len(pos) != len(names):
            raise ParameterError(
                "locked_positions", locked_positions, f"must have {len(names)} entries"
            )
        for jid, p in zip(ids, pos, strict=True):
            if model.joints[jid].nq != 1:
                raise ParameterError(
                    "locked_positions", locked_positions, "only 1-DoF joints can be set"
                )
            q_ref[model.joints[jid].idx_q] = p
    armature = np.delete(
        model.armature, [model.joints[j].idx_v + k for j in ids for k in range(model.joints[j].nv)]
    )
    # buildReducedModel looks joints up by frame name and fails when a link shares a
    # joint's name (so100's "gripper"): such links are renamed for the call only.
    joint_names = set(model.names)
    work = pin.Model(model)
    renamed: dict[str, str] = {}
    for k in range(len(work.frames)):
        fr = work.frames[k]
        if fr.name in joint_names and fr.type != pin.FrameType.JOINT:
            tmp = pin.Frame(fr)
            tmp.name = f"{fr.name}__link{k}"
            renamed[tmp.name] = fr.name
            work.frames[k] = tmp
    reduced = pin.buildReducedModel(work, ids, q_ref)
    for k in [k for k in range(len(reduced.frames)) if reduced.frames[k].name in renamed]:
        fr = pin.Frame(reduced.frames[k])
        fr.name = renamed[fr.name]
        reduced.frames[k] = fr
    reduced.armature = armature
    reduced.name = model.name
    return reduced


def build_model_from_xml(xml_text: str, source: str = "<urdf string>") -> pin.Model:
    """Build a Pinocchio model from URDF text, turning parser failures into ModelError."""
    try:
        ET.fromstring(xml_text)
    except ET.ParseError as exc:
        raise ModelError(source, f"malformed XML: {exc}") from exc
    try:
        return pin.buildModelFromXML(xml_text)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(source, f"Pinocchio could not build the model: {exc}") from exc
