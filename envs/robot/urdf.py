"""The URDF writer: ``urdf_text(robot)`` for PyBullet (links with inertials and collision/visual
primitives in URDF link frames, revolute joints with the file's limits, a fixed ``tool0`` flange), and
``urdf_file(robot)``, which writes it into cellplan's per-process temporary folder."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from cellio.tempfiles import temp_folder
from envs.robot.parts import CollisionShape
from envs.robot.transforms import dh, rotz, rpy_from_matrix

if TYPE_CHECKING:
    from envs.robot.model import Robot


def urdf_file(robot: "Robot") -> str:
    """Write ``urdf_text(robot)`` to a file in the process's temporary folder; returns its path."""
    path = os.path.join(temp_folder(), f"{robot.name}-{id(robot):x}.urdf")
    with open(path, "w") as fh:
        fh.write(robot.urdf())
    return path


def _origin(pose: np.ndarray) -> str:
    r, p, y = rpy_from_matrix(pose[:3, :3])
    x = pose[:3, 3]
    return f'<origin xyz="{x[0]:.9g} {x[1]:.9g} {x[2]:.9g}" rpy="{r:.17g} {p:.17g} {y:.17g}"/>'


def _geometry(shape: CollisionShape) -> str:
    if shape.kind == "box":
        return '<box size="{:.9g} {:.9g} {:.9g}"/>'.format(*shape.dims)
    if shape.kind == "sphere":
        return f'<sphere radius="{shape.dims[0]:.9g}"/>'
    return f'<{shape.kind} radius="{shape.dims[0]:.9g}" length="{shape.dims[1]:.9g}"/>'


def urdf_text(robot: "Robot") -> str:
    """The URDF document of ``robot`` as text."""
    lines = ['<?xml version="1.0"?>', f'<robot name="{robot.name}">']
    lines.append('  <material name="body"><color rgba="0.95 0.45 0.1 1"/></material>')
    for link in robot.links:
        i = link.inertia
        lines.append(f'  <link name="{link.name}">')
        lines.append("    <inertial>")
        lines.append(f'      <origin xyz="{link.com[0]:.9g} {link.com[1]:.9g} {link.com[2]:.9g}" rpy="0 0 0"/>')
        lines.append(f'      <mass value="{link.mass:.9g}"/>')
        lines.append(
            f'      <inertia ixx="{i[0, 0]:.9g}" ixy="{i[0, 1]:.9g}" ixz="{i[0, 2]:.9g}" '
            f'iyy="{i[1, 1]:.9g}" iyz="{i[1, 2]:.9g}" izz="{i[2, 2]:.9g}"/>'
        )
        lines.append("    </inertial>")
        for shape in link.shapes:
            for tag in ("visual", "collision"):
                material = '<material name="body"/>' if tag == "visual" else ""
                lines.append(f"    <{tag}>{_origin(shape.pose)}<geometry>{_geometry(shape)}</geometry>{material}</{tag}>")
        lines.append("  </link>")
    # A massless flange link would get PyBullet's default 1 kg: give it a negligible inertial instead.
    lines.append(
        '  <link name="tool0"><inertial><mass value="1e-9"/>'
        '<inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial></link>'
    )
    for k in range(robot.dof):
        # Joint k+1 places link k+1 (DH frame k turned by the offset) in link k's frame.
        if k == 0:
            origin = rotz(robot.offset[0])
        else:
            origin = dh(0.0, robot.d[k - 1], robot.a[k - 1], robot.alpha[k - 1]) @ rotz(robot.offset[k])
        lines.append(f'  <joint name="{robot.joint_names[k]}" type="revolute">')
        lines.append(f'    <parent link="{robot.links[k].name}"/><child link="{robot.links[k + 1].name}"/>')
        lines.append(f"    {_origin(origin)}")
        lines.append('    <axis xyz="0 0 1"/>')
        lines.append(
            f'    <limit lower="{robot.lower[k]:.17g}" upper="{robot.upper[k]:.17g}" '
            f'effort="{robot.max_torque[k]:.9g}" velocity="{robot.max_velocity[k]:.17g}"/>'
        )
        lines.append("  </joint>")
    last = robot.dof - 1
    flange = dh(0.0, robot.d[last], robot.a[last], robot.alpha[last])
    lines.append('  <joint name="flange" type="fixed">')
    lines.append(f'    <parent link="{robot.links[-1].name}"/><child link="tool0"/>')
    lines.append(f"    {_origin(flange)}")
    lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"
