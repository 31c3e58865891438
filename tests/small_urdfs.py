"""Small serial-arm URDFs for the tests, written as text (every value in SI units).

``chain_urdf`` builds a chain of cylinders along z (links of ``length`` m, ``mass`` kg,
``radius`` m), one joint per link (``types``: revolute, continuous or prismatic; axes
alternating y, x unless given), an optional fixed tool link, and optional extra
elements (a gripper joint, a link named like a joint).
"""

from __future__ import annotations


def _cyl_inertia(m: float, r: float, length: float) -> str:
    ixx = m * (3 * r * r + length * length) / 12
    izz = m * r * r / 2
    return f'<inertia ixx="{ixx:.6g}" ixy="0" ixz="0" iyy="{ixx:.6g}" iyz="0" izz="{izz:.6g}"/>'


def chain_urdf(
    name: str = "chain",
    types: tuple[str, ...] = ("revolute", "revolute", "revolute"),
    length: float = 0.3,
    mass: float = 1.0,
    radius: float = 0.03,
    damping: float = 0.1,
    effort: float = 50.0,
    axes: tuple[str, ...] | None = None,
    tool: str | None = None,
    gripper: bool = False,
    duplicate: str | None = None,
) -> str:
    axes = axes or tuple(("0 1 0", "1 0 0")[i % 2] for i in range(len(types)))
    out = ['<?xml version="1.0"?>', f'<robot name="{name}">', '  <link name="base"/>']
    parent = "base"
    for i, (jt, ax) in enumerate(zip(types, axes, strict=True)):
        link = f"link{i + 1}"
        if duplicate and i == len(types) - 1:
            link = duplicate  # the last link shares the last joint's name
        jname = duplicate if duplicate and i == len(types) - 1 else f"joint{i + 1}"
        z = 0.0 if i == 0 else length
        limit = (
            f'<limit lower="-0.2" upper="0.2" effort="{effort}" velocity="1"/>'
            if jt == "prismatic"
            else f'<limit lower="-2.9" upper="2.9" effort="{effort}" velocity="3"/>'
            if jt == "revolute"
            else f'<limit effort="{effort}" velocity="3"/>'
        )
        out += [
            f'  <joint name="{jname}" type="{jt}">',
            f'    <parent link="{parent}"/><child link="{link}"/>',
            f'    <origin xyz="0 0 {z}" rpy="0 0 0"/><axis xyz="{ax}"/>',
            f"    {limit}",
            f'    <dynamics damping="{damping}" friction="0"/>',
            "  </joint>",
            f'  <link name="{link}">',
            "    <inertial>",
            f'      <origin xyz="0 0 {length / 2}" rpy="0 0 0"/><mass value="{mass}"/>',
            f"      {_cyl_inertia(mass, radius, length)}",
            "    </inertial>",
            f'    <visual><origin xyz="0 0 {length / 2}" rpy="0 0 0"/>'
            f'<geometry><cylinder radius="{radius}" length="{length}"/></geometry></visual>',
            "  </link>",
        ]
        parent = link
    if gripper:
        out += [
            '  <joint name="gripper_finger_joint" type="prismatic">',
            f'    <parent link="{parent}"/><child link="finger_pad"/>',
            f'    <origin xyz="0 0 {length}" rpy="0 0 0"/><axis xyz="1 0 0"/>',
            '    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>',
            "  </joint>",
            '  <link name="finger_pad"><inertial><mass value="0.05"/>'
            f"{_cyl_inertia(0.05, 0.01, 0.02)}</inertial></link>",
        ]
    if tool:
        out += [
            f'  <joint name="{tool}_joint" type="fixed">',
            f'    <parent link="{parent}"/><child link="{tool}"/>',
            f'    <origin xyz="0 0 {length + 0.05}" rpy="0 0 0"/>',
            "  </joint>",
            f'  <link name="{tool}"/>',
        ]
    out.append("</robot>")
    return "\n".join(out) + "\n"


def hand_arm_urdf() -> str:
    """A hand-sized 4-joint arm: 30 mm links of 5 g (2 mm radius), the last a wrist roll
    about its own link (1e-8 kg m^2), URDF damping 0.01 N m s/rad: a friction decay rate
    lambda_max(M^-1 B) of about 1e6 1/s."""
    return chain_urdf(
        "hand_arm", ("revolute",) * 4, length=0.03, mass=0.005, radius=0.002, damping=0.01,
        effort=0.5, axes=("0 1 0", "1 0 0", "0 1 0", "0 0 1"), tool="tool0",
    )  # fmt: skip
