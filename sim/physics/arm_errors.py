"""Error injection for any Pinocchio model.

The finger keeps its parametric path, :mod:`sim.physics.errors`.

The true robot keeps its model; the controller gets a copy with named errors applied.
Relative errors are fractions (0.2 = +20%); friction is an absolute offset, N m s/rad.

Kinds (each on every moving body, or on the bodies of the listed joints):
- ``mass``: body mass x (1 + e); the rotational inertia about the centre of mass
  follows (same shape, denser).
- ``com``: centre-of-mass position in the body frame x (1 + e) (lever from the joint).
- ``inertia``: rotational inertia about the centre of mass x (1 + e), mass unchanged.
- ``length``: every joint placement's translation (the parent link's length, and the
  base offset) and every frame placement's translation (the tool offset) x (1 + e); the
  centre of mass keeps its fraction of the link (it scales too).
- ``friction``: viscous friction ``model.damping`` + e, N m s/rad (never below 0).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError

ARM_RELATIVE_KINDS = ("mass", "com", "inertia", "length")
ARM_KINDS = (*ARM_RELATIVE_KINDS, "friction")


@dataclass(frozen=True)
class ArmError:
    """One named error of the controller's model of an arm.

    Attributes:
        kind: ``mass``, ``com``, ``inertia``, ``length`` (relative) or ``friction``
            (absolute, N m s/rad).
        value: Relative fraction (0.2 = +20%) or the friction offset.
        joints: Joint names whose bodies (or placements, velocity entries) it applies
            to; None = all.
    """

    kind: str
    value: float
    joints: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in ARM_KINDS:
            raise ParameterError("kind", self.kind, f"must be one of {ARM_KINDS}")
        if not np.isfinite(self.value):
            raise ParameterError("value", self.value, "must be finite")
        if self.kind in ARM_RELATIVE_KINDS and self.value <= -1.0:
            raise ParameterError("value", self.value, "a relative error must be > -1")
        if self.joints is not None:
            object.__setattr__(self, "joints", tuple(str(j) for j in self.joints))

    def label(self) -> str:
        return f"{self.kind}{self.value:+g}"


def parse_error(text: str) -> ArmError:
    """``"mass=0.2"`` -> ArmError("mass", 0.2); ``"friction=-0.5"`` likewise."""
    kind, sep, value = text.partition("=")
    if not sep:
        raise ParameterError("error", text, "must look like KIND=VALUE, e.g. mass=0.2")
    try:
        v = float(value)
    except ValueError as exc:
        raise ParameterError("error", text, "VALUE must be a number") from exc
    return ArmError(kind.strip(), v)


def _joint_ids(model: pin.Model, joints: Sequence[str] | None) -> list[int]:
    if joints is None:
        return list(range(1, model.njoints))
    ids = []
    for name in joints:
        if not model.existJointName(name):
            raise ParameterError("joints", joints, f"no joint {name!r}; {list(model.names)[1:]}")
        ids.append(model.getJointId(name))
    return ids


def apply_model_errors(model: pin.Model, errors: Iterable[ArmError]) -> pin.Model:
    """A copy of ``model`` with ``errors`` applied (the controller's belief)."""
    out = pin.Model(model)
    for err in errors:
        if not isinstance(err, ArmError):
            raise ParameterError("errors", err, "must be ArmError items")
        ids = _joint_ids(out, err.joints)
        f = 1.0 + err.value
        if err.kind == "friction":
            damping = out.damping.copy()
            for j in ids:
                jm = out.joints[j]
                damping[jm.idx_v : jm.idx_v + jm.nv] += err.value
            if np.any(damping < 0.0):
                raise ParameterError(
                    "value", err.value, f"friction would be negative ({damping.min():g})"
                )
            out.damping = damping
            continue
        for j in ids:
            I = out.inertias[j]  # noqa: E741
            mass, com, rot = I.mass, I.lever.copy(), I.inertia.copy()
            if err.kind == "mass":
                mass, rot = mass * f, rot * f
            elif err.kind == "com":
                com = com * f
            elif err.kind == "inertia":
                rot = rot * f
            elif err.kind == "length":
                com = com * f
                M = out.jointPlacements[j]
                out.jointPlacements[j] = pin.SE3(M.rotation, M.translation * f)
            out.inertias[j] = pin.Inertia(mass, com, rot)
        if err.kind == "length":
            for k, frame in enumerate(out.frames):
                if frame.parentJoint in ids and frame.type != pin.FrameType.JOINT:
                    fr = pin.Frame(frame)
                    fr.placement = pin.SE3(
                        frame.placement.rotation, frame.placement.translation * f
                    )
                    out.frames[k] = fr
    return out
