"""PyBullet bodies for scene objects (part of the PyBullet backend): static collision and visual
shapes for boxes, cylinders, spheres and convex mesh parts, and the unit mesh files their pictures use."""

from __future__ import annotations

import os

import numpy as np

from envs.collision.bullet.client import pybullet as p
from cellio.tempfiles import temp_folder
from scenes import SceneObject


def body_key(obj: SceneObject) -> tuple | None:
    """What makes two primitive objects' bodies interchangeable (shape, size, pose, colour); None for
    meshes (not reused)."""
    if obj.type == "mesh":
        return None
    return (obj.type, tuple(obj.size), tuple(obj.position), tuple(obj.orientation), tuple(obj.rgba))


def make_bodies(obj: SceneObject, cid: int) -> list[int]:
    """Static PyBullet bodies (mass 0) for one scene object; a mesh gives one convex body per part."""
    pos, orn, rgba = list(obj.position), list(obj.orientation), list(obj.rgba)
    shapes = []
    if obj.type == "box":
        half = [s / 2 for s in obj.size]
        shapes.append((
            p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid),
            p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba, physicsClientId=cid),
        ))
    elif obj.type in ("cylinder", "sphere"):
        # The collision shape is the exact primitive. The picture is a unit mesh file scaled to size:
        # PyBullet's renderer tessellates a primitive cylinder or sphere through a convex hull when the
        # body is created (about 0.8 ms, four times a box), and meshes given as vertex arrays are never
        # freed, not even by resetSimulation (about 13 kB each); a mesh file is neither slow nor leaks.
        # Same outline as before; the sides are shaded by their true (radial) normals.
        if obj.type == "cylinder":
            r, h = obj.size
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h, physicsClientId=cid)
            scale = [r, r, h]
        else:
            r = obj.size[0]
            col = p.createCollisionShape(p.GEOM_SPHERE, radius=r, physicsClientId=cid)
            scale = [r, r, r]
        vis = p.createVisualShape(
            p.GEOM_MESH, fileName=_unit_mesh_file(obj.type), meshScale=scale, rgbaColor=rgba, physicsClientId=cid
        )
        shapes.append((col, vis))
    else:
        mesh = obj.mesh
        for part in mesh.parts:
            verts = mesh.vertices[part]
            faces = mesh.faces[np.all(np.isin(mesh.faces, part), axis=1)]
            remap = {int(v): k for k, v in enumerate(part)}
            indices = [remap[int(v)] for v in faces.reshape(-1)]
            shapes.append((
                p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), physicsClientId=cid),
                p.createVisualShape(
                    p.GEOM_MESH, vertices=verts.tolist(), indices=indices, rgbaColor=rgba, physicsClientId=cid
                ),
            ))
    return [
        p.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
            basePosition=pos, baseOrientation=orn, physicsClientId=cid,
        )
        for col, vis in shapes
    ]


def _unit_cylinder(segments: int = 32) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """A closed cylinder of radius 1 and height 1 about z with 32 sides like the renderer's own: vertices
    (V, 3), normals (V, 3; radial on the side, axial on the caps), triangle indices."""
    angle = 2 * np.pi * np.arange(segments) / segments
    ring = np.stack([np.sin(angle), np.cos(angle), np.zeros(segments)], axis=1)
    lo, hi = ring + [0, 0, -0.5], ring + [0, 0, 0.5]
    verts = np.concatenate([lo, hi, lo, hi, [[0, 0, -0.5], [0, 0, 0.5]]])
    down, up = np.tile([0.0, 0.0, -1.0], (segments, 1)), np.tile([0.0, 0.0, 1.0], (segments, 1))
    normals = np.concatenate([ring, ring, down, up, [[0, 0, -1.0], [0, 0, 1.0]]])
    n = segments
    indices: list[int] = []
    for k in range(n):
        a, b = k, (k + 1) % n
        indices += [a, n + b, b, a, n + a, n + b]  # side
        indices += [4 * n, 2 * n + a, 2 * n + b, 4 * n + 1, 3 * n + b, 3 * n + a]  # caps
    return verts, normals, indices


def _unit_sphere(rings: int = 12, segments: int = 24) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """A unit sphere (latitude-longitude grid): vertices (V, 3), normals (V, 3), triangle indices."""
    theta = np.pi * np.arange(rings + 1) / rings
    phi = 2 * np.pi * np.arange(segments + 1) / segments
    t, f = np.meshgrid(theta, phi, indexing="ij")
    verts = np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], axis=-1).reshape(-1, 3)
    indices: list[int] = []
    for i in range(rings):
        for k in range(segments):
            a, b = i * (segments + 1) + k, (i + 1) * (segments + 1) + k
            indices += [a, b, a + 1, a + 1, b, b + 1]
    return verts, verts.copy(), indices


_UNIT_MESH_FILES: dict[str, str] = {}


def _unit_mesh_file(kind: str) -> str:
    """Path of a Wavefront OBJ file of the unit cylinder or sphere, written once per process."""
    path = _UNIT_MESH_FILES.get(kind)
    if path is None or not os.path.exists(path):
        verts, normals, indices = _unit_cylinder() if kind == "cylinder" else _unit_sphere()
        path = os.path.join(temp_folder(), f"unit_{kind}.obj")
        lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in verts]
        lines += [f"vn {x:.9f} {y:.9f} {z:.9f}" for x, y, z in normals]
        lines += [
            f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}"
            for a, b, c in zip(indices[0::3], indices[1::3], indices[2::3])
        ]
        with open(path, "w") as fh:
            fh.write("\n".join(lines) + "\n")
        _UNIT_MESH_FILES[kind] = path
    return path
