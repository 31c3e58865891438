"""The paper's two-joint high-speed finger, generated from its parameters.

The URDF is written from :class:`FingerParameters` so that every inertia follows from a
link's mass, length, radius and centre-of-mass position (a solid cylinder along the
link's x axis), and a 20% error in any one of them gives a consistent rigid body.
``urdf/finger.urdf`` in the repository (the documented source; ``urdf/README.md`` lists
which values come from the paper and which are assumptions, with the reasons) and its copy
shipped as package data, ``maxwell_control/data/finger.urdf`` (:data:`FINGER_URDF_PATH`,
the file that exists after a normal install), are this function's output for the nominal
parameters (tests check that all three agree); :func:`write_finger_urdf` refreshes both.

Frames: ``base_link`` is the world; joints ``joint1`` and ``joint2`` turn about z
(parallel axes, motion in the horizontal x-y plane, gravity along -z does no work);
link i extends along its own +x from its joint; ``fingertip`` is the force-sensor frame
at the end of link 2.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from maxwell_control import ParameterError, RobotModel
from maxwell_control.robots import FINGER_URDF

RPM = 2.0 * np.pi / 60.0
#: The repository's ``urdf/`` folder, the documented source of the robot files; it exists
#: in a source checkout only (a normal install has the package data copies instead).
URDF_DIR = Path(__file__).resolve().parents[2] / "urdf"
#: The finger's URDF as shipped (package data, ``maxwell_control/data/finger.urdf``).
FINGER_URDF_PATH = FINGER_URDF
TIP_FRAME = "fingertip"
#: Initial posture: distal link parallel to +x (Fig. 4a); link 1 along -y, elbow at 90 deg.
Q_INITIAL = np.array([-np.pi / 2.0, np.pi / 2.0])


@dataclass(frozen=True)
class LinkParameters:
    """One link and the joint that drives it (SI units).

    Attributes:
        length: Joint-to-joint (or joint-to-tip) length, m.
        mass: Link mass including what it carries, kg.
        radius: Radius of the cylinder the inertia is computed from, m.
        com_fraction: Centre of mass along the link's x axis, as a fraction of length.
        viscous_friction: Viscous friction of the driving joint, N m s/rad.
        reduction: Gear reduction ratio of the driving joint.
        rotor_inertia: Motor rotor + wave generator inertia, kg m^2 (reflected: N^2 I_r).
        effort_limit: Maximum joint torque, N m.
        velocity_limit: Maximum joint speed, rad/s.
        lower, upper: Joint position limits, rad.
    """

    length: float
    mass: float
    radius: float
    com_fraction: float
    viscous_friction: float
    reduction: float
    rotor_inertia: float
    effort_limit: float
    velocity_limit: float
    lower: float = -np.pi
    upper: float = np.pi

    def __post_init__(self) -> None:
        for name in ("length", "mass", "radius", "reduction", "effort_limit", "velocity_limit"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0.0:
                raise ParameterError(name, v, "must be finite and > 0")
        for name in ("viscous_friction", "rotor_inertia", "com_fraction"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ParameterError(name, v, "must be finite and >= 0")
        if not self.lower < self.upper:
            raise ParameterError("lower", (self.lower, self.upper), "must be below upper")

    @property
    def com(self) -> np.ndarray:
        """Centre of mass in the link frame, m."""
        return np.array([self.com_fraction * self.length, 0.0, 0.0])

    @property
    def inertia_about_com(self) -> np.ndarray:
        """Solid cylinder along x: diag(m r^2/2, m(3r^2+L^2)/12, m(3r^2+L^2)/12), kg m^2."""
        m, r, L = self.mass, self.radius, self.length
        axial = 0.5 * m * r * r
        transverse = m * (3.0 * r * r + L * L) / 12.0
        return np.diag([axial, transverse, transverse])

    @property
    def armature(self) -> float:
        """Reflected rotor inertia N^2 I_r, kg m^2."""
        return self.reduction**2 * self.rotor_inertia


def _nominal_links() -> tuple[LinkParameters, LinkParameters]:
    return (
        LinkParameters(
            length=0.065, mass=0.060, radius=0.008, com_fraction=0.5,
            viscous_friction=0.05, reduction=50.0, rotor_inertia=4.0e-8,
            effort_limit=0.9, velocity_limit=200.0 * RPM,
        ),
        LinkParameters(
            length=0.060, mass=0.030, radius=0.007, com_fraction=0.5,
            viscous_friction=0.05, reduction=50.0, rotor_inertia=1.6e-8,
            effort_limit=0.21, velocity_limit=200.0 * RPM,
        ),
    )  # fmt: skip


@dataclass(frozen=True)
class FingerParameters:
    """Parameters of the two links; defaults are the nominal finger (see urdf/README.md)."""

    links: tuple[LinkParameters, ...] = field(default_factory=_nominal_links)
    name: str = "maxwell_finger"

    def __post_init__(self) -> None:
        if len(self.links) != 2:
            raise ParameterError("links", self.links, "the finger has exactly two links")

    def with_link(self, index: int, **changes: float) -> FingerParameters:
        """A copy with fields of link ``index`` replaced."""
        links = list(self.links)
        links[index] = replace(links[index], **changes)
        return replace(self, links=tuple(links))


def _f(x: float) -> str:
    return f"{x:.10g}"


def finger_urdf(params: FingerParameters | None = None) -> str:
    """URDF text of the finger for ``params`` (nominal when None)."""
    p = params or FingerParameters()
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated by sim.physics.finger.finger_urdf();"
        " see urdf/README.md for every value. -->",
        f'<robot name="{p.name}">',
        '  <link name="base_link">',
        "    <visual>",
        '      <origin xyz="0 0 -0.012" rpy="0 0 0"/>',
        '      <geometry><cylinder radius="0.012" length="0.012"/></geometry>',
        '      <material name="base_grey"><color rgba="0.5 0.5 0.5 1"/></material>',
        "    </visual>",
        "  </link>",
    ]
    chain, transmissions = finger_chain_elements(p)
    out += chain + transmissions
    out.append("</robot>")
    return "\n".join(out) + "\n"


def finger_chain_elements(
    params: FingerParameters,
    prefix: str = "",
    parent: str = "base_link",
    origin_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
    origin_yaw: float = 0.0,
) -> tuple[list[str], list[str]]:
    """URDF lines of one finger hung from link ``parent``: (links and joints, transmissions).

    The names are the finger's (``joint1``, ``link1``, ..., ``fingertip``) with ``prefix``
    in front; joint 1 sits at ``origin_xyz`` (m) in ``parent``, turned by ``origin_yaw``
    (rad) about z.
    """
    p = params
    colors = ("0.25 0.45 0.85 1", "0.95 0.55 0.15 1")
    tip = f"{prefix}{TIP_FRAME}"
    out: list[str] = []
    xyz = " ".join(_f(v) for v in origin_xyz)
    rpy = f"0 0 {_f(origin_yaw)}"
    for i, link in enumerate(p.links, start=1):
        I = link.inertia_about_com  # noqa: E741
        c = link.com
        out += [
            f'  <joint name="{prefix}joint{i}" type="revolute">',
            f'    <parent link="{parent}"/>',
            f'    <child link="{prefix}link{i}"/>',
            f'    <origin xyz="{xyz}" rpy="{rpy}"/>',
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{_f(link.lower)}" upper="{_f(link.upper)}" '
            f'effort="{_f(link.effort_limit)}" velocity="{_f(link.velocity_limit)}"/>',
            f'    <dynamics damping="{_f(link.viscous_friction)}" friction="0"/>',
            "  </joint>",
            f'  <link name="{prefix}link{i}">',
            "    <inertial>",
            f'      <origin xyz="{_f(c[0])} {_f(c[1])} {_f(c[2])}" rpy="0 0 0"/>',
            f'      <mass value="{_f(link.mass)}"/>',
            f'      <inertia ixx="{_f(I[0, 0])}" ixy="0" ixz="0" iyy="{_f(I[1, 1])}" iyz="0" '
            f'izz="{_f(I[2, 2])}"/>',
            "    </inertial>",
            "    <visual>",
            f'      <origin xyz="{_f(link.length / 2)} 0 0" rpy="0 1.5707963268 0"/>',
            f'      <geometry><cylinder radius="{_f(link.radius)}" '
            f'length="{_f(link.length)}"/></geometry>',
            f'      <material name="link{i}_color"><color rgba="{colors[i - 1]}"/></material>',
            "    </visual>",
            "    <visual>",
            '      <origin xyz="0 0 0" rpy="0 0 0"/>',
            f'      <geometry><cylinder radius="{_f(1.2 * link.radius)}" '
            f'length="{_f(2.5 * link.radius)}"/></geometry>',
            '      <material name="joint_grey"><color rgba="0.3 0.3 0.3 1"/></material>',
            "    </visual>",
            "    <collision>",
            f'      <origin xyz="{_f(link.length / 2)} 0 0" rpy="0 1.5707963268 0"/>',
            f'      <geometry><cylinder radius="{_f(link.radius)}" '
            f'length="{_f(link.length)}"/></geometry>',
            "    </collision>",
            "  </link>",
        ]
        parent, xyz, rpy = f"{prefix}link{i}", f"{_f(link.length)} 0 0", "0 0 0"
    out += [
        f'  <joint name="{prefix}fingertip_joint" type="fixed">',
        f'    <parent link="{prefix}link2"/>',
        f'    <child link="{tip}"/>',
        f'    <origin xyz="{_f(p.links[1].length)} 0 0" rpy="0 0 0"/>',
        "  </joint>",
        f'  <link name="{tip}">',
        "    <visual>",
        '      <geometry><sphere radius="0.004"/></geometry>',
        '      <material name="sensor_black"><color rgba="0.1 0.1 0.1 1"/></material>',
        "    </visual>",
        "  </link>",
    ]
    trans: list[str] = []
    for i, link in enumerate(p.links, start=1):
        trans += [
            f'  <transmission name="{prefix}joint{i}_transmission">',
            "    <type>transmission_interface/SimpleTransmission</type>",
            f'    <joint name="{prefix}joint{i}">',
            "      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>",
            "    </joint>",
            f'    <actuator name="{prefix}joint{i}_motor">',
            f"      <mechanicalReduction>{_f(link.reduction)}</mechanicalReduction>",
            "      <!-- project extension: rotor + wave-generator inertia, kg m^2 -->",
            f"      <rotorInertia>{_f(link.rotor_inertia)}</rotorInertia>",
            "    </actuator>",
            "  </transmission>",
        ]
    return out, trans


def finger_model(params: FingerParameters | None = None) -> RobotModel:
    """The finger as a :class:`RobotModel` with the fingertip frame and task rows (x, y)."""
    return RobotModel.from_urdf(finger_urdf(params), TIP_FRAME, ("x", "y"))


def source_checkout_files(name: str, packaged: Path) -> tuple[Path, Path]:
    """The committed copies of the robot file ``name``: the repository's ``urdf/NAME`` and
    the package data ``packaged``.

    Raises:
        ParameterError: (``path``) not a source checkout (no ``urdf/README.md`` beside
            ``sim/``): a normal install has no committed copies to refresh.
    """
    if not (URDF_DIR / "README.md").is_file():
        raise ParameterError(
            "path",
            None,
            f"not given, and this is not a source checkout ({URDF_DIR} does not exist): "
            f"the default refreshes the committed urdf/{name} and its package data copy; "
            f"pass the file to write instead",
        )
    return URDF_DIR / name, packaged


def _write(text: str, paths: tuple[Path, ...]) -> tuple[Path, ...]:
    for p in paths:
        p.write_text(text)
    return paths


def write_finger_urdf(path: str | os.PathLike | None = None) -> tuple[Path, ...]:
    """Write the nominal finger URDF to ``path``; by default (in a source checkout)
    refresh the committed copies, ``urdf/finger.urdf`` and the package data
    ``maxwell_control/data/finger.urdf``. Returns the files written."""
    paths = (Path(path),) if path is not None else source_checkout_files("finger.urdf", FINGER_URDF)
    return _write(finger_urdf(), paths)


__all__ = [
    "FINGER_URDF_PATH",
    "FingerParameters",
    "LinkParameters",
    "Q_INITIAL",
    "TIP_FRAME",
    "finger_chain_elements",
    "finger_model",
    "finger_urdf",
    "source_checkout_files",
    "write_finger_urdf",
]
