"""Robot model: a Pinocchio model of any URDF, seen from one end-effector frame.

All vectors are in the world frame; Jacobians are Pinocchio's ``LOCAL_WORLD_ALIGNED`` ones
(origin at the frame, axes of the world). :meth:`RobotModel.update` evaluates the model at
one measured state and returns a :class:`RobotState`, the step's quantities as copies that
no later update changes:

- ``M_q`` (nv, nv): joint-space inertia (CRBA, with the reflected rotor inertia), kg m^2;
- ``nle`` (nv,): Coriolis, centrifugal and gravity torques, N m;
- ``h`` (nv,): ``nle`` plus the model's viscous friction ``damping * dq``, N m (eq. 1);
- ``J6_world`` (6, nv): the frame Jacobian, m/rad (linear rows) and rad/rad (angular rows);
- ``dJdq6_world`` (6,): ``dJ dq``, the frame's classical acceleration at zero joint
  acceleration, m/s^2 and rad/s^2;
- ``position_world`` (3,), m, and ``rotation_world`` (3, 3): the frame's placement.

Task spaces (``task_rows``): any distinct rows of the 6-D frame twist, by name ``x, y, z``
(position, m) and ``rx, ry, rz`` (rotation, rad), or a preset: ``"planar"`` = (x, y),
``"position"`` = (x, y, z), ``"pose"`` = (x, y, z, rx, ry, rz). The task coordinates
(:meth:`RobotModel.task_coordinates`) are the position ``p - p_0`` and the world rotation
vector ``phi`` with ``exp([phi]x) = R R_0^T`` (:mod:`maxwell_control.rotation`), with
the Jacobian of those coordinates (``J_l(phi)^-1 J_omega`` for the rotation rows) and its
matching ``dJ dq``. Forces act through the frame Jacobian itself: a wrench ``[F; tau]``
maps to joint torques by ``J6_world^T``.

Reflected rotor inertia (armature) is not part of standard URDF. The project reads it
from the URDF's ``<transmission>`` elements: ``<mechanicalReduction>`` N and a
``<rotorInertia>`` I_r (kg m^2) of the actuator, giving ``armature = N^2 I_r``; other
parsers ignore the extra element. ``armature=`` overrides it.
"""

from __future__ import annotations

import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from .exceptions import FrameNotFoundError, ModelError, ModelWarning, ParameterError
from .model_checks import check_urdf_physics, urdf_tree
from .rotation import (
    left_jacobian_inverse,
    left_jacobian_inverse_rate,
    unwrapped_rotation_vector,
)
from .validation import as_finite_vector, freeze_arrays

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
    root = urdf_tree(xml_text, source)
    armature = np.zeros(model.nv)
    for trans in root.findall("transmission"):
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
    if not isinstance(task_rows, Sequence | np.ndarray):
        raise ParameterError(
            "task_rows", task_rows, f"must be a preset {sorted(TASK_PRESETS)} or a sequence of rows"
        )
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


@dataclass(frozen=True)
class RobotState:
    """The model evaluated at one measured state (every array a copy owned by this object).

    Attributes:
        q: Joint positions, rad (nq,). dq: joint velocities, rad/s (nv,).
        M_q: Joint-space inertia, kg m^2 (nv, nv).
        M_q_inv: Its inverse, 1/(kg m^2) (nv, nv), from Pinocchio's sparse Cholesky
            factorisation of M_q (``pin.cholesky``, which exploits the kinematic tree).
        nle: Coriolis, centrifugal and gravity torques, N m (nv,).
        h: ``nle + damping * dq``, N m (nv,).
        J6_world: Frame Jacobian (6, nv), m/rad and rad/rad, world axes.
        dJdq6_world: ``dJ dq`` (6,), m/s^2 and rad/s^2.
        position_world: Frame position, m (3,). rotation_world: frame orientation (3, 3).
    """

    q: np.ndarray
    dq: np.ndarray
    M_q: np.ndarray
    M_q_inv: np.ndarray
    nle: np.ndarray
    h: np.ndarray
    J6_world: np.ndarray
    dJdq6_world: np.ndarray
    position_world: np.ndarray
    rotation_world: np.ndarray


@dataclass(frozen=True)
class TaskCoordinates:
    """The task-space quantities of one :class:`RobotState`, in the order of ``task_rows``.

    Attributes:
        r: Displacement from the start placement, m (position rows) and rad (rotation
            rows: the unwrapped world rotation vector), (m,).
        J: Jacobian of ``r``, (m, nv): ``dr/dt = J dq``.
        dJdq: ``dJ dq`` of that Jacobian, (m,): ``d2r/dt2 = J ddq + dJdq``.
        J_wrench: Rows of the frame Jacobian (m, nv): a task force/torque ``F`` (N, N m)
            acts on the joints as ``J_wrench^T F``. Equal to J on position rows.
        phi: The full rotation vector (3,), rad (zero without rotation rows).
    """

    r: np.ndarray
    J: np.ndarray
    dJdq: np.ndarray
    J_wrench: np.ndarray
    phi: np.ndarray


def _rows_no_joint_moves(model: pin.Model, frame_id: int, rows: np.ndarray) -> list[str]:
    """The task rows (names) along which no joint moves the frame: its Jacobian row is
    zero (below 1e-12 of the Jacobian's largest entry) at the neutral pose and at 3 poses
    ``integrate(neutral, v)`` with v drawn (seed 0) uniform in [-pi, pi] per joint
    velocity. A kinematic question: the position limits are not used (a model may leave
    them at their unset +-1.8e308, or at 0..0)."""
    rng = np.random.default_rng(0)
    q0 = pin.neutral(model)
    poses = [q0] + [
        pin.integrate(model, q0, rng.uniform(-np.pi, np.pi, model.nv)) for _ in range(3)
    ]
    data = model.createData()
    moving = np.zeros(len(rows), dtype=bool)
    for q in poses:
        J = pin.computeFrameJacobian(model, data, q, frame_id, _LWA)[rows]
        moving |= np.abs(J).max(axis=1) > 1e-12 * max(1.0, float(np.abs(J).max()))
    names = ["x", "y", "z", "rx", "ry", "rz"]
    return [names[int(r)] for r, m in zip(rows, moving, strict=True) if not m]


def _default_task_rows(nv: int, source: str, stacklevel: int) -> tuple[str, ...]:
    """The planar finger's task rows, for a caller that gave none; a :class:`ModelWarning`
    when the model has more joint velocities (nv) than those two rows (``stacklevel`` as
    :func:`warnings.warn`'s, counted from here: 3 is the caller of this function's caller)."""
    rows = TASK_PRESETS["planar"]
    if nv > len(rows):
        warnings.warn(
            ModelWarning(
                f"{source}: task_rows not given: the planar finger's default ('x', 'y') is "
                f"used on a model with nv={nv} joint velocities; pass task_rows= (e.g. "
                "'position', 'pose', or rows such as ('x', 'y', 'z')) to choose the task"
            ),
            stacklevel=stacklevel,
        )
    return tuple(rows)


class RobotModel:
    """A Pinocchio model with an end-effector frame and controlled task rows.

    Args:
        model: The Pinocchio model (it is copied; the wrapper owns its copy).
        ee_frame: Name of the end-effector frame (e.g. the fingertip force-sensor frame).
        task_rows: Which rows of the 6-D frame twist are controlled: names
            (``"x", "y", "z", "rx", "ry", "rz"``), indices 0..5, or a preset
            (``"planar"``, ``"position"``, ``"pose"``). Not given: the planar finger's
            ``("x", "y")``, with a :class:`ModelWarning` when the model has more than 2
            joint velocities (pass it: ``"position"``, ``"pose"``...).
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
        task_rows: str | Sequence[str | int] | None = None,
        source: str = "pinocchio model",
    ) -> None:
        if not isinstance(model, pin.Model):
            raise ParameterError("model", type(model).__name__, "must be a pinocchio.Model")
        if task_rows is None:
            task_rows = _default_task_rows(model.nv, source, stacklevel=3)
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
        dead = _rows_no_joint_moves(self.model, self.frame_id, self.task_rows)
        if dead:
            raise ParameterError(
                "task_rows",
                task_rows,
                f"no joint moves frame {ee_frame!r} along {dead} (its Jacobian rows are zero "
                "at the neutral pose and at 3 seeded random ones): choose task rows the "
                "robot can move along, e.g. ('x', 'y') for an arm in the x-y plane",
            )
        rows = self.task_rows
        #: Position rows (indices into x, y, z) and rotation rows (into rx, ry, rz).
        self.position_rows = rows[rows < 3]
        self.rotation_rows = rows[rows >= 3] - 3
        #: True when the task rows are the position rows followed by the rotation rows.
        self.rows_sorted = bool(np.array_equal(rows, np.sort(rows)))
        self.has_rotation = len(self.rotation_rows) > 0
        # the task rows as a slice when they are consecutive (a view instead of a copy)
        first = int(rows[0])
        consecutive = bool(np.array_equal(rows, np.arange(first, first + len(rows))))
        self._rows_index = slice(first, first + len(rows)) if consecutive else rows
        self._upper = np.triu(np.ones((self.nv, self.nv), dtype=bool))  # where crba writes M_q
        self._state: RobotState | None = None

    def __getstate__(self) -> dict:
        """Pickling leaves out the Pinocchio workspaces (``pin.Data``: an unpickled one of
        Pinocchio 4.1 lacks its Cholesky structure and crashes the process); unpickling
        makes them anew from the model."""
        return {**self.__dict__, "data": None, "_fk_data": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.data = self.model.createData()
        self._fk_data = self.model.createData()
        freeze_arrays(self._state)  # read-only, as update left it

    @classmethod
    def from_urdf(
        cls,
        urdf: str | os.PathLike,
        ee_frame: str,
        task_rows: str | Sequence[str | int] | None = None,
        armature: Sequence[float] | None = None,
        locked_joints: Sequence[str] | None = None,
        locked_positions: Sequence[float] | None = None,
        check_physics: bool = True,
    ) -> RobotModel:
        """Load a URDF (a path or the XML text) into Pinocchio.

        Args:
            urdf: Path to a ``.urdf`` file, or the XML text itself.
            ee_frame: End-effector frame name.
            task_rows: Controlled rows of the frame twist (see the class). Not given: the
                planar finger's ``("x", "y")``, with a :class:`ModelWarning` when the model
                has more than 2 joint velocities (pass it: ``"position"``, ``"pose"``...).
            armature: Reflected rotor inertia per joint velocity of the file (locked joints
                included), kg m^2, finite and >= 0; by default read from the URDF's
                transmissions (zero where none is given).
            locked_joints: Joint names to lock (removed from the model with Pinocchio's
                ``buildReducedModel``), e.g. the Panda's two finger joints. Not given:
                none, with a :class:`ModelWarning` naming the joints that ``load_robot``'s
                gripper rule would lock (:func:`maxwell_control.robots.gripper_joints`);
                ``()`` keeps every joint without the warning.
            locked_positions: Positions (rad or m) the locked joints are held at, one per
                locked joint; the model's neutral positions by default.
            check_physics: Run the robot-file checks of
                :func:`maxwell_control.model_checks.check_urdf_physics` on the links that
                move (``False``: the documented opt-out, load unchecked).

        Raises:
            ModelError: the file is missing, malformed or fails the checks (naming the
                file, the element and the value).
            FrameNotFoundError: ``ee_frame`` is missing or ambiguous.
            ParameterError: ``armature`` is not finite, negative or of the wrong length.

        Warns:
            ModelWarning: ``task_rows`` or ``locked_joints`` not given where the default
                is doubtful (above).
        """
        xml_text, source = _read_urdf(urdf)
        model = build_checked_model(
            xml_text,
            source,
            () if locked_joints is None else locked_joints,
            locked_positions,
            check_physics,
            armature,
        )
        if locked_joints is None:
            from .robots import gripper_joints  # robots builds on this module

            grippers = gripper_joints(model, xml_text)
            if grippers:
                warnings.warn(
                    ModelWarning(
                        f"{source}: joints {grippers} look like gripper or finger joints "
                        "(load_robot's rule, maxwell_control.robots.gripper_joints) and move "
                        f"as arm joints here (nv={model.nv}); lock them with "
                        f"locked_joints={grippers} (load_robot holds them at 0, clipped into "
                        "their limits: locked_positions=), or pass locked_joints=() to keep "
                        "them"
                    ),
                    stacklevel=2,
                )
        if task_rows is None:
            task_rows = _default_task_rows(model.nv, source, stacklevel=3)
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

    def neutral(self) -> np.ndarray:
        """The model's neutral configuration (rad or m), (nq,)."""
        return pin.neutral(self.model)

    def check_configuration(self, name: str, q, dq=None) -> tuple[np.ndarray, np.ndarray | None]:
        """``q`` (nq,) and ``dq`` (nv,) as checked float arrays (ParameterError naming them)."""
        q = as_finite_vector(name, q, self.nq)
        if dq is not None:
            dq = as_finite_vector("d" + name, dq, self.nv)
        return q, dq

    def update(self, q: np.ndarray, dq: np.ndarray) -> RobotState:
        """The model at joint position q (rad, (nq,)) and velocity dq (rad/s, (nv,)).

        The Pinocchio calls: ``computeAllTerms`` (M_q, nle, the Jacobians and their time
        variation), the Cholesky factorisation of M_q and its inverse, the frame Jacobian
        (which also places the frame) and the frame's classical acceleration at zero
        joint acceleration (``dJ dq``). The result is also kept as :attr:`state`.
        """
        (self._state,) = self.update_frames(q, dq, (self.frame_id,))
        return self._state

    def update_frames(
        self, q: np.ndarray, dq: np.ndarray, frame_ids: Sequence[int]
    ) -> list[RobotState]:
        """The model at (q rad, dq rad/s) seen from each frame of ``frame_ids``.

        One ``computeAllTerms``; then per frame its Jacobian, classical acceleration and
        placement. The states share their joint-space quantities (q, dq, M_q, M_q_inv, nle, h:
        one copy, read-only); each has its own frame's. :attr:`state` is not changed
        (:meth:`update` is this with the end-effector frame, and keeps it).
        """
        model, data = self.model, self.data
        q = np.array(q, dtype=float)
        dq = np.array(dq, dtype=float)
        pin.computeAllTerms(model, data, q, dq)
        M = np.where(self._upper, data.M, data.M.T)  # computeAllTerms fills the upper triangle
        pin.cholesky.decompose(model, data)  # of data.M, as computeAllTerms left it
        M_inv = pin.cholesky.computeMinv(model, data).copy()
        nle = data.nle.copy()
        h = nle + model.damping * dq
        shared = (q, dq, M, M_inv, nle, h)
        for a in shared:
            a.setflags(write=False)
        states = []
        for fid in frame_ids:
            J6 = pin.getFrameJacobian(model, data, fid, _LWA)  # a new array, owned
            acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).vector.copy()
            oMf = data.oMf[fid]
            own = (J6, acc, oMf.translation.copy(), oMf.rotation.copy())
            for a in own:  # read-only, as the shared ones: the task rows are views of them
                a.setflags(write=False)
            states.append(RobotState(*shared, *own))
        return states

    @property
    def state(self) -> RobotState:
        """The last :meth:`update`'s quantities."""
        if self._state is None:
            raise ParameterError("state", None, "call update(q, dq) first")
        return self._state

    def task_coordinates(
        self, state: RobotState, placement_0: pin.SE3, phi_near: np.ndarray | None = None
    ) -> TaskCoordinates:
        """Task coordinates of ``state`` from ``placement_0`` (see :class:`TaskCoordinates`).

        ``phi_near`` (rad, (3,)): the rotation vector the unwrapped one is chosen near
        (the last step's; zero by default).
        """
        rows = self._rows_index
        six = np.zeros(6)
        six[:3] = state.position_world - placement_0.translation
        J6 = state.J6_world
        acc = state.dJdq6_world
        if not self.has_rotation:  # the rows of the frame's own quantities
            J = J6[rows]
            return TaskCoordinates(six[rows], J, acc[rows], J, np.zeros(3))
        Jc = J6.copy()
        acc = acc.copy()
        near = np.zeros(3) if phi_near is None else phi_near
        phi = unwrapped_rotation_vector(state.rotation_world @ placement_0.rotation.T, near)
        six[3:] = phi
        A = left_jacobian_inverse(phi)
        omega = J6[3:] @ state.dq
        dphi = A @ omega
        Jc[3:] = A @ J6[3:]
        acc[3:] = A @ acc[3:] + left_jacobian_inverse_rate(phi, dphi) @ omega
        return TaskCoordinates(six[rows], Jc[rows], acc[rows], J6[rows].copy(), phi)

    def kinematic_task_coordinates(
        self, q: np.ndarray, placement_0: pin.SE3, phi_near: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, J, phi)`` of :meth:`task_coordinates` at q (rad) from kinematics alone.

        Uses its own Pinocchio data: :attr:`state` is left as it was.
        """
        model, data, fid = self.model, self._fk_data, self.frame_id
        J6 = pin.computeFrameJacobian(model, data, q, fid, _LWA)
        oMf = data.oMf[fid]
        six = np.zeros(6)
        six[:3] = oMf.translation - placement_0.translation
        J = J6.copy()
        phi = np.zeros(3)
        if self.has_rotation:
            near = np.zeros(3) if phi_near is None else phi_near
            phi = unwrapped_rotation_vector(oMf.rotation @ placement_0.rotation.T, near)
            six[3:] = phi
            J[3:] = left_jacobian_inverse(phi) @ J6[3:]
        rows = self.task_rows
        return six[rows], J[rows], phi

    # -- the last update's quantities (copies) ---------------------------------------
    @property
    def M_q(self) -> np.ndarray:
        """Joint-space inertia at the last update, kg m^2 (nv, nv)."""
        return self.state.M_q.copy()

    @property
    def nle(self) -> np.ndarray:
        """Coriolis, centrifugal and gravity torques at the last update, N m (nv,)."""
        return self.state.nle.copy()

    @property
    def h(self) -> np.ndarray:
        """``nle`` plus the model's viscous friction at the last update, N m (nv,)."""
        return self.state.h.copy()

    @property
    def r_tip_world(self) -> np.ndarray:
        """Frame position at the last update, m (3,)."""
        return self.state.position_world.copy()

    @property
    def R_tip_world(self) -> np.ndarray:
        """Frame orientation at the last update (3, 3)."""
        return self.state.rotation_world.copy()

    @property
    def J_task_world(self) -> np.ndarray:
        """Task rows of the frame Jacobian at the last update (m, nv), m/rad and rad/rad."""
        return self.state.J6_world[self.task_rows].copy()

    @property
    def dJdq_task_world(self) -> np.ndarray:
        """Task rows of the frame's ``dJ dq`` at the last update (m,), m/s^2 and rad/s^2."""
        return self.state.dJdq6_world[self.task_rows].copy()

    @property
    def dr_task_world(self) -> np.ndarray:
        """Task-row frame velocity ``J dq`` at the last update, m/s and rad/s."""
        return self.state.J6_world[self.task_rows] @ self.state.dq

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
        ``log3(R R_0^T)`` (rad, |phi| <= pi: not unwrapped; the controller's coordinate is
        :meth:`task_coordinates`), the rows of ``rx, ry, rz`` that are controlled.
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


def frame_type_name(frame_type) -> str:
    """The name of a Pinocchio frame type in ``NAME:TYPE`` spellings (``BODY``, ``OP_FRAME``...)."""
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
        (name, frame_type_name(model.frames[k].type), model.names[model.frames[k].parentJoint])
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
    reduced = reduce_model(model, ids, q_ref)
    reduced.armature = armature
    reduced.name = model.name
    return reduced


def reduce_model(model: pin.Model, joint_ids, q_ref: np.ndarray, geometry=None):
    """``pin.buildReducedModel`` (with a geometry model when given: then a pair).

    Pinocchio looks joints up by frame name and fails when a link shares a joint's name
    (so100's ``gripper``): such links are renamed for the call only, and back after it.
    """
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
    ids = list(joint_ids)
    if geometry is None:
        reduced, rgeom = pin.buildReducedModel(work, ids, q_ref), None
    else:
        reduced, rgeom = pin.buildReducedModel(work, geometry, ids, q_ref)
    for k in [k for k in range(len(reduced.frames)) if reduced.frames[k].name in renamed]:
        fr = pin.Frame(reduced.frames[k])
        fr.name = renamed[fr.name]
        reduced.frames[k] = fr
    return reduced if geometry is None else (reduced, rgeom)


def build_checked_model(
    xml_text: str,
    source: str,
    locked_joints: Sequence[str] = (),
    locked_positions=None,
    check_physics: bool = True,
    armature=None,
) -> pin.Model:
    """The Pinocchio model of URDF text: built, its armature set (from the file's
    transmissions, or ``armature`` kg m^2 per joint velocity), checked
    (:func:`~maxwell_control.model_checks.check_urdf_physics`, unless ``check_physics``
    is False) and with ``locked_joints`` removed (at ``locked_positions``). A file that
    gives no effort limits (0 on every joint, Pinocchio's reading of none) has none: they
    become ``inf`` N m, not a torque clipped to 0 (one joint at 0 among limited ones is a
    ModelError of the checks).

    Raises:
        ModelError: the text does not build or fails a check (a failing check's clearer
            message first, when the build fails).
    """
    try:
        model = build_model_from_xml(xml_text, source)
    except ModelError:
        if check_physics:  # a clearer message when a check names the bad value
            check_urdf_physics(xml_text, None, source, locked_joints)
        raise
    if armature is None:
        model.armature = armature_from_transmissions(xml_text, model, source)
    else:
        model.armature = _checked_armature(armature, model)
    if check_physics:
        check_urdf_physics(xml_text, model, source, locked_joints)
    reduced = lock_joints(model, locked_joints, locked_positions, source)
    unlimited_when_none_given(reduced)
    return reduced


def unlimited_when_none_given(model: pin.Model) -> bool:
    """A file that gives no effort limits (0 on every joint, Pinocchio's reading of none)
    has none: its limits become ``inf`` N m (not a torque clipped to 0). True when so."""
    if model.nv and np.all(model.effortLimit <= 0.0):
        model.effortLimit = np.full(model.nv, np.inf)
        return True
    return False


def parse_urdf_xml(xml_text: str, source: str = "<urdf string>") -> ET.Element:
    """The ``<robot>`` root of URDF text, checked before Pinocchio's parser sees it.

    urdfdom (Pinocchio's URDF parser) prints its complaints on stderr, where Python cannot
    catch them (``Error: No name given for the robot.``), before Pinocchio raises; the
    structure it needs is checked here first: well-formed XML whose root is ``<robot>``
    with a non-empty ``name``, and joint limits as urdfdom reads them: a revolute or
    prismatic joint has a ``<limit>``, and a ``<limit>`` has numbers for ``effort`` (N m
    or N) and ``velocity`` (rad/s or m/s), and for ``lower`` and ``upper`` when given
    (rad or m). The tree returned is :func:`~maxwell_control.model_checks.urdf_tree`'s
    (tags without an XML namespace, as urdfdom reads them).

    Raises:
        ModelError: the text is not XML, its root is not a named ``<robot>``, or a joint's
            limit is missing or not a number (the joint named).
    """
    root = urdf_tree(xml_text, source)
    if root.tag != "robot":
        raise ModelError(
            source, f"not a URDF: the root element is `{root.tag}`, not `robot`", value=root.tag
        )
    if not (root.get("name") or "").strip():
        raise ModelError(
            source,
            "not a usable URDF: its `robot` element has no name (URDF requires a "
            "`name` attribute there; Pinocchio's parser rejects the file)",
            element="robot",
            value=root.get("name"),
        )
    for joint in root.findall("joint"):  # urdfdom reads the robot's own joints only
        limit, kind, name = joint.find("limit"), joint.get("type"), joint.get("name")
        if limit is None and kind in ("revolute", "prismatic"):
            problem = f"a {kind} joint needs a <limit effort=... velocity=...>"
        else:
            problem = "" if limit is None else _limit_problem(limit.attrib)
        if problem:
            raise ModelError(
                source,
                f"joint {name}: {problem} (Pinocchio's URDF parser rejects the file)",
                element=f"joint {name!r}",
                value=None if limit is None else dict(limit.attrib),
            )
    return root


#: A number as urdfdom reads one (a C++ stream in the classic locale, to the end of the
#: text): leading blanks, no trailing ones, no ``inf``, ``nan`` or ``1_0``.
_URDF_NUMBER = re.compile(r"\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def _limit_problem(attrib: dict[str, str]) -> str:
    """What urdfdom rejects in a ``<limit>``'s attributes ("" if nothing)."""
    for name in ("effort", "velocity", "lower", "upper"):
        value = attrib.get(name)
        if value is None:
            if name in ("effort", "velocity"):
                return f"<limit> has no {name}"
            continue
        if not _URDF_NUMBER.fullmatch(value):
            return f"<limit> {name} is {value!r}, not a number"
    return ""


def _checked_armature(armature, model: pin.Model) -> np.ndarray:
    """``armature`` (kg m^2, one per joint velocity of ``model``) as a checked array."""
    arm = as_finite_vector("armature", armature)
    if arm.shape != (model.nv,):
        raise ParameterError(
            "armature",
            armature,
            f"needs one reflected rotor inertia (kg m^2) per joint velocity of the file "
            f"(locked joints included): {model.nv} for joints {list(model.names)[1:]}, "
            f"got {arm.size}",
        )
    negative = np.flatnonzero(arm < 0.0)
    if negative.size:
        raise ParameterError(
            "armature",
            armature,
            f"a reflected rotor inertia is >= 0 kg m^2; entries {negative.tolist()} are negative",
        )
    return arm


def build_model_from_xml(xml_text: str, source: str = "<urdf string>") -> pin.Model:
    """Build a Pinocchio model from URDF text, turning parser failures into ModelError
    (the text is checked by :func:`parse_urdf_xml` first)."""
    parse_urdf_xml(xml_text, source)
    try:
        return pin.buildModelFromXML(xml_text)
    except (RuntimeError, ValueError) as exc:
        raise ModelError(source, f"Pinocchio could not build the model: {exc}") from exc
