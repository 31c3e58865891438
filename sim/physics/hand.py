"""The paper's hand: three copies of the project's two-joint finger on a fixed palm.

The URDF is written from :class:`HandParameters`: one :class:`FingerParameters` (every
finger the same, each link's inertia from its mass, length and radius, as
:mod:`sim.physics.finger` does) and the placement of each finger's joint 1 on the palm.
``urdf/hand.urdf`` in the repository (the documented source; ``urdf/README.md`` lists the
assumptions) and its copy shipped as package data, ``maxwell_control/data/hand.urdf``
(:data:`HAND_URDF_PATH`, the file that exists after a normal install), are this module's
output for the nominal parameters (tests check that all three agree);
:func:`write_hand_urdf` refreshes both.

Frames: ``palm`` is the world (fixed). Finger k (1-based) is the finger of
:mod:`sim.physics.finger` with every name prefixed ``finger{k}_`` (``finger1_joint1``,
``finger1_joint2``, ``finger1_fingertip``, ...). Every joint turns about z, so every finger
moves in its own horizontal plane and gravity (-z) does no work; the default placement
puts the fingers side by side along z, 30 mm apart, all with the orientation of the
single finger, so each fingertip has the single finger's workspace about its own start.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from maxwell_control import ParameterError, RobotModel
from maxwell_control.robots import HAND_URDF
from sim.physics.errors import InjectedError, apply_errors
from sim.physics.finger import (
    Q_INITIAL,
    RPM,
    TIP_FRAME,
    FingerParameters,
    finger_chain_elements,
    source_checkout_files,
)

#: The hand's URDF as shipped (package data, ``maxwell_control/data/hand.urdf``).
HAND_URDF_PATH = HAND_URDF
#: Spacing of the fingers' planes along z, m (see urdf/README.md).
FINGER_SPACING = 0.030


@dataclass(frozen=True)
class FingerPlacement:
    """Where a finger's joint 1 sits on the palm.

    Attributes:
        xyz: Position of joint 1 in the palm frame, m (3,).
        yaw: Turn of the finger about the palm's z axis, rad.
    """

    xyz: tuple[float, float, float]
    yaw: float = 0.0

    def __post_init__(self) -> None:
        xyz = tuple(float(v) for v in self.xyz)
        if len(xyz) != 3 or not all(np.isfinite(xyz)):
            raise ParameterError("xyz", self.xyz, "must be 3 finite numbers, m")
        if not np.isfinite(self.yaw):
            raise ParameterError("yaw", self.yaw, "must be finite, rad")
        object.__setattr__(self, "xyz", xyz)


@dataclass(frozen=True)
class WristParameters:
    """A revolute wrist about z that turns the whole palm: joints every fingertip shares.

    Not part of the paper's hand (its palm is fixed); the values are *assumptions* of the
    project's scale (urdf/README.md). The wrist axis is ``axis_x`` (m) along x from the
    palm frame's origin, i.e. behind the finger bases; the palm is a solid box.

    Attributes:
        axis_x: Position of the wrist axis along the palm's x, m.
        palm_mass: kg. palm_size: Box edges (x, y, z), m. palm_centre_x: Box centre along
            x in the palm frame, m.
        viscous_friction: N m s/rad. reduction, rotor_inertia: gear ratio and kg m^2
            (armature N^2 I_r). effort_limit: N m. velocity_limit: rad/s.
    """

    axis_x: float = -0.03
    palm_mass: float = 0.1
    palm_size: tuple[float, float, float] = (0.02, 0.04, 0.09)
    palm_centre_x: float = -0.02
    viscous_friction: float = 0.05
    reduction: float = 100.0
    rotor_inertia: float = 2.5e-7
    effort_limit: float = 2.0
    velocity_limit: float = 200.0 * RPM

    def __post_init__(self) -> None:
        for name in ("palm_mass", "reduction", "effort_limit", "velocity_limit"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise ParameterError(name, v, "must be finite and > 0")
        for name in ("viscous_friction", "rotor_inertia"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ParameterError(name, v, "must be finite and >= 0")
        if len(self.palm_size) != 3 or not all(np.isfinite(v) and v > 0 for v in self.palm_size):
            raise ParameterError("palm_size", self.palm_size, "must be 3 edges > 0, m")

    def palm_inertia(self) -> np.ndarray:
        """Solid box about its centre: diag(m (b^2 + c^2) / 12, ...), kg m^2."""
        a, b, c = self.palm_size
        m = self.palm_mass
        return np.diag([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12.0


def _default_placements() -> tuple[FingerPlacement, ...]:
    return tuple(FingerPlacement((0.0, 0.0, z)) for z in (-FINGER_SPACING, 0.0, FINGER_SPACING))


@dataclass(frozen=True)
class HandParameters:
    """The hand: one finger design, placed once per finger; defaults are the nominal hand.

    Attributes:
        finger: Every finger's parameters (:class:`FingerParameters`).
        placements: One placement per finger (three by default, side by side along z).
        name: The robot's name.
        wrist: None (the paper's fixed palm) or a wrist that turns the palm.
    """

    finger: FingerParameters = field(default_factory=FingerParameters)
    placements: tuple[FingerPlacement, ...] = field(default_factory=_default_placements)
    name: str = "maxwell_hand"
    wrist: WristParameters | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.finger, FingerParameters):
            raise ParameterError("finger", self.finger, "must be FingerParameters")
        if not self.placements or not all(isinstance(p, FingerPlacement) for p in self.placements):
            raise ParameterError("placements", self.placements, "must be FingerPlacement items")
        if self.wrist is not None and not isinstance(self.wrist, WristParameters):
            raise ParameterError("wrist", self.wrist, "must be WristParameters or None")

    @property
    def n_fingers(self) -> int:
        return len(self.placements)

    def tip_frames(self) -> list[str]:
        """The fingertip frame names, finger 1 first."""
        return [f"finger{k}_{TIP_FRAME}" for k in range(1, self.n_fingers + 1)]

    def q_initial(self) -> np.ndarray:
        """Every finger at the single finger's initial posture (-pi/2, pi/2) and the wrist
        (if any, first) at 0, rad (2 n,) or (2 n + 1,)."""
        fingers = np.tile(Q_INITIAL, self.n_fingers)
        return fingers if self.wrist is None else np.concatenate([[0.0], fingers])


def with_finger_errors(params: HandParameters, errors: Sequence[InjectedError]) -> HandParameters:
    """The hand ``params`` with ``errors`` applied to its finger's parameters
    (:func:`sim.physics.errors.apply_errors`, every finger alike); placements, name and
    wrist unchanged."""
    return replace(params, finger=apply_errors(params.finger, errors))


def hand_urdf(params: HandParameters | None = None) -> str:
    """URDF text of the hand for ``params`` (nominal when None)."""
    p = params or HandParameters()
    zs = [pl.xyz[2] for pl in p.placements]
    half = 0.5 * (max(zs) - min(zs)) + 0.015
    centre = 0.5 * (max(zs) + min(zs))
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by sim.physics.hand.hand_urdf(); see urdf/README.md for every value. -->",
        f'<robot name="{p.name}">',
    ]
    w = p.wrist
    if w is not None:
        I = w.palm_inertia()  # noqa: E741
        out += [
            '  <link name="hand_base"/>',
            '  <joint name="wrist" type="revolute">',
            '    <parent link="hand_base"/>',
            '    <child link="palm"/>',
            f'    <origin xyz="{_f(w.axis_x)} 0 0" rpy="0 0 0"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_f(-np.pi)}" upper="{_f(np.pi)}" effort="{_f(w.effort_limit)}" '
            f'velocity="{_f(w.velocity_limit)}"/>',
            f'    <dynamics damping="{_f(w.viscous_friction)}" friction="0"/>',
            "  </joint>",
        ]
    shift = 0.0 if w is None else -w.axis_x  # the palm frame sits on the wrist axis
    out += ['  <link name="palm">']
    if w is not None:
        out += [
            "    <inertial>",
            f'      <origin xyz="{_f(w.palm_centre_x + shift)} 0 {_f(centre)}" rpy="0 0 0"/>',
            f'      <mass value="{_f(w.palm_mass)}"/>',
            f'      <inertia ixx="{_f(I[0, 0])}" ixy="0" ixz="0" iyy="{_f(I[1, 1])}" iyz="0" '
            f'izz="{_f(I[2, 2])}"/>',
            "    </inertial>",
        ]
    out += [
        "    <visual>",
        f'      <origin xyz="{_f(-0.02 + shift)} 0 {_f(centre)}" rpy="0 0 0"/>',
        f'      <geometry><box size="0.02 0.04 {_f(2.0 * half)}"/></geometry>',
        '      <material name="palm_grey"><color rgba="0.5 0.5 0.5 1"/></material>',
        "    </visual>",
        "  </link>",
    ]
    transmissions: list[str] = []
    for k, pl in enumerate(p.placements, start=1):
        xyz = (pl.xyz[0] + shift, pl.xyz[1], pl.xyz[2])
        chain, trans = finger_chain_elements(p.finger, f"finger{k}_", "palm", xyz, pl.yaw)
        out += chain
        transmissions += trans
    if w is not None:
        transmissions += [
            '  <transmission name="wrist_transmission">',
            "    <type>transmission_interface/SimpleTransmission</type>",
            '    <joint name="wrist">',
            "      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>",
            "    </joint>",
            '    <actuator name="wrist_motor">',
            f"      <mechanicalReduction>{_f(w.reduction)}</mechanicalReduction>",
            f"      <rotorInertia>{_f(w.rotor_inertia)}</rotorInertia>",
            "    </actuator>",
            "  </transmission>",
        ]
    out += transmissions
    out.append("</robot>")
    return "\n".join(out) + "\n"


def _f(x: float) -> str:
    return f"{x:.10g}"


def hand_pin_model(params: HandParameters | None = None) -> pin.Model:
    """The hand as a Pinocchio model, loaded with the robot-file checks and the reflected
    rotor inertia of its transmissions (:meth:`RobotModel.from_urdf`)."""
    return hand_robot_model(params).model


def load_hand(params: HandParameters | None = None) -> tuple[pin.Model, list[str]]:
    """The hand's Pinocchio model and its fingertip frame names (finger 1 first)."""
    p = params or HandParameters()
    return hand_pin_model(p), p.tip_frames()


def hand_robot_model(params: HandParameters | None = None, frame: str | None = None) -> RobotModel:
    """The hand as a :class:`RobotModel` seen from ``frame`` (finger 1's tip by default),
    task rows (x, y): what :class:`sim.physics.plant.Plant` takes."""
    p = params or HandParameters()
    frame = frame or p.tip_frames()[0]
    return RobotModel.from_urdf(hand_urdf(p), frame, ("x", "y"))


def write_hand_urdf(path: str | os.PathLike | None = None) -> tuple[Path, ...]:
    """Write the nominal hand URDF to ``path``; by default (in a source checkout) refresh
    the committed copies, ``urdf/hand.urdf`` and the package data
    ``maxwell_control/data/hand.urdf``. Returns the files written."""
    paths = (Path(path),) if path is not None else source_checkout_files("hand.urdf", HAND_URDF)
    text = hand_urdf()
    for p in paths:
        p.write_text(text)
    return paths


__all__ = [
    "with_finger_errors",
    "FINGER_SPACING",
    "HAND_URDF_PATH",
    "FingerPlacement",
    "HandParameters",
    "WristParameters",
    "hand_pin_model",
    "hand_robot_model",
    "hand_urdf",
    "load_hand",
    "write_hand_urdf",
]
