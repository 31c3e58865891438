"""Robot model: a Pinocchio model of any URDF, seen from one end-effector frame.

All vectors are in the world frame; Jacobians are Pinocchio's ``LOCAL_WORLD_ALIGNED``
ones (origin at the frame, axes of the world). Per control step :meth:`RobotModel.update`
makes three Pinocchio calls (``computeAllTerms``, ``updateFramePlacement`` and the
frame's classical acceleration, which with zero joint acceleration is ``dJ dq``) and
fills these read-only buffers:

- ``M_q`` (nv, nv): joint-space inertia (CRBA, with the reflected rotor inertia), kg m^2.
- ``h`` (nv,): Coriolis, centrifugal, gravity and the model's viscous friction
  ``damping * dq``, N m (eq. 1).
- ``J_task_world`` (m, nv): rows ``task_rows`` of the frame Jacobian.
- ``dJdq_task_world`` (m,): the same rows of ``dJ dq``, m/s^2.
- ``r_tip_world`` (3,): frame position, m; ``dr_task_world`` (m,): ``J dq``, m/s.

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

from ._validation import as_finite_vector
from .exceptions import FrameNotFoundError, ModelError, ParameterError
from .model_checks import check_urdf_physics

TASK_AXES = {"x": 0, "y": 1, "z": 2, "rx": 3, "ry": 4, "rz": 5}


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
        n = float(reduction) if reduction is not None else 1.0
        jid = model.getJointId(name)
        idx = model.joints[jid].idx_v
        armature[idx : idx + model.joints[jid].nv] = n * n * float(rotor)
    return armature


class RobotModel:
    """A Pinocchio model with an end-effector frame and controlled task rows.

    Args:
        model: The Pinocchio model (it is copied; the wrapper owns its copy).
        ee_frame: Name of the end-effector frame (e.g. the fingertip force-sensor frame).
        task_rows: Which rows of the 6-D frame twist are controlled, as names
            (``"x", "y", "z", "rx", "ry", "rz"``) or indices 0..5; ``("x", "y")`` for the
            planar finger.
        source: Where the model came from, for error messages.

    Raises:
        FrameNotFoundError: ``ee_frame`` is not a frame of the model.
        ParameterError: ``task_rows`` is empty, repeated or unknown.
    """

    def __init__(
        self,
        model: pin.Model,
        ee_frame: str,
        task_rows: Sequence[str | int] = ("x", "y"),
        source: str = "pinocchio model",
    ) -> None:
        self.model = pin.Model(model)
        self.data = self.model.createData()
        self._fk_data = self.model.createData()
        self.source = source
        if not self.model.existFrame(ee_frame):
            raise FrameNotFoundError(ee_frame, [f.name for f in self.model.frames], source)
        self.ee_frame = ee_frame
        self.frame_id = self.model.getFrameId(ee_frame)
        rows = []
        for r in task_rows:
            idx = TASK_AXES.get(r) if isinstance(r, str) else int(r)
            if idx is None or not 0 <= idx < 6:
                raise ParameterError("task_rows", task_rows, f"unknown task row {r!r}")
            rows.append(idx)
        if not rows or len(set(rows)) != len(rows):
            raise ParameterError("task_rows", task_rows, "must name distinct rows")
        if any(i >= 3 for i in rows):
            raise ParameterError(
                "task_rows", task_rows, "only position rows x, y, z are supported so far"
            )
        self.task_rows = np.array(rows, dtype=int)
        self.task_dim = len(rows)
        self.nq, self.nv = self.model.nq, self.model.nv
        self.M_q = np.zeros((self.nv, self.nv))
        self.h = np.zeros(self.nv)
        self.J_task_world = np.zeros((self.task_dim, self.nv))
        self.dJdq_task_world = np.zeros(self.task_dim)
        self.r_tip_world = np.zeros(3)
        self.dr_task_world = np.zeros(self.task_dim)
        self._triu = np.triu_indices(self.nv, 1)

    @classmethod
    def from_urdf(
        cls,
        urdf: str | os.PathLike,
        ee_frame: str,
        task_rows: Sequence[str | int] = ("x", "y"),
        armature: Sequence[float] | None = None,
    ) -> RobotModel:
        """Load a URDF (a path or the XML text) into Pinocchio.

        Args:
            urdf: Path to a ``.urdf`` file, or the XML text itself.
            ee_frame: End-effector frame name.
            task_rows: Controlled rows of the frame twist (see the class).
            armature: Reflected rotor inertia per joint velocity, kg m^2; by default read
                from the URDF's transmissions (zero where none is given).
        """
        xml_text, source = _read_urdf(urdf)
        model = build_model_from_xml(xml_text, source)
        if armature is None:
            model.armature = armature_from_transmissions(xml_text, model, source)
        else:
            model.armature = as_finite_vector("armature", armature, model.nv)
        check_urdf_physics(xml_text, model, source)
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

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def check_configuration(self, name: str, q, dq=None) -> tuple[np.ndarray, np.ndarray | None]:
        q = as_finite_vector(name, q, self.nq)
        if dq is not None:
            dq = as_finite_vector("d" + name, dq, self.nv)
        return q, dq

    def update(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Compute every per-step quantity at joint position q (rad) and velocity dq (rad/s)."""
        model, data, fid = self.model, self.data, self.frame_id
        pin.computeAllTerms(model, data, q, dq)
        pin.updateFramePlacement(model, data, fid)
        M = data.M
        M[self._triu[1], self._triu[0]] = M[self._triu]
        self.M_q[:] = M
        np.multiply(model.damping, dq, out=self.h)
        self.h += data.nle
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        self.J_task_world[:] = J6[self.task_rows]
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        self.dJdq_task_world[:] = acc.linear[self.task_rows]
        self.r_tip_world[:] = data.oMf[fid].translation
        np.dot(self.J_task_world, dq, out=self.dr_task_world)

    def tip_position_world(self, q: np.ndarray) -> np.ndarray:
        """Position of the end-effector frame in the world, m (forward kinematics only)."""
        q, _ = self.check_configuration("q", q)
        data = self._fk_data
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.frame_id].translation.copy()

    def __repr__(self) -> str:
        return (
            f"RobotModel({self.model.name!r}, ee_frame={self.ee_frame!r}, "
            f"task_rows={self.task_rows.tolist()}, nq={self.nq}, nv={self.nv})"
        )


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
