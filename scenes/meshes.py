"""Triangle meshes from files: the thesis' .RAW format (Blender export, nine numbers a line, one
triangle) and, through trimesh, .obj and .stl. Every reader returns a ``Mesh`` in metres."""

from __future__ import annotations

import os

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from scenes.errors import SceneFileError
from scenes.model import MAX_LENGTH, Mesh, length_problem

MESH_SUFFIXES = (".raw", ".obj", ".stl")


def read_raw(path: str | os.PathLike, scale: float = 1.0) -> Mesh:
    """Read a .RAW file: each non-blank line holds x1 y1 z1 x2 y2 z2 x3 y3 z3, one triangle, in the
    file's unit; ``scale`` converts that unit to metres. Raises ``SceneFileError`` naming the file
    and line for a line with the wrong count of numbers, a non-number, NaN or infinity, or a
    coordinate beyond ``MAX_LENGTH`` (1 km) once in metres, and for an empty file."""
    path = os.fspath(path)
    try:
        with open(path) as fh:
            text = fh.read()
    except FileNotFoundError:
        raise SceneFileError(f"{path}: mesh file does not exist") from None
    triangles = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        fields = line.split()
        if not fields:
            continue
        if len(fields) != 9:
            raise SceneFileError(f"{path}, line {lineno}: expected 9 numbers (one triangle), found {len(fields)}")
        try:
            values = [float(f) for f in fields]
        except ValueError:
            bad = next(f for f in fields if not _is_float(f))
            raise SceneFileError(f"{path}, line {lineno}: {bad!r} is not a number") from None
        if not all(np.isfinite(values)):
            raise SceneFileError(f"{path}, line {lineno}: coordinates must be finite")
        if max(abs(v) for v in values) * scale > MAX_LENGTH:
            big = max(values, key=abs)
            raise SceneFileError(
                f"{path}, line {lineno}: coordinate {big:.6g} ({big * scale:.6g} m) is beyond the "
                f"{MAX_LENGTH:g} m bound of a work cell"
            )
        triangles.append(values)
    if not triangles:
        raise SceneFileError(f"{path}: no triangles in the file")
    corners = np.array(triangles).reshape(-1, 3, 3) * scale
    areas = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1) / 2.0
    if not np.any(areas > 1e-12):  # m^2: every triangle is a point or a line
        raise SceneFileError(f"{path}: no triangle of the file has an area (each has coinciding or collinear corners)")
    return mesh_from_triangles(corners)


def read_mesh_file(path: str | os.PathLike, scale: float = 1.0) -> Mesh:
    """Read a .raw, .obj or .stl file (in its unit; ``scale`` converts to metres). Coordinates must be
    finite and within ``MAX_LENGTH`` (1 km) once in metres; ``SceneFileError`` names the file and the
    line (.raw) or vertex (.obj, .stl) otherwise."""
    path = os.fspath(path)
    suffix = os.path.splitext(path)[1].lower()
    if suffix == ".raw":
        return read_raw(path, scale)
    if suffix not in MESH_SUFFIXES:
        raise SceneFileError(f"{path}: unknown mesh format {suffix!r}; use one of {', '.join(MESH_SUFFIXES)}")
    if not os.path.isfile(path):
        raise SceneFileError(f"{path}: mesh file does not exist")
    import trimesh  # imported here: only .obj/.stl need it

    try:
        loaded = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for broken files
        raise SceneFileError(f"{path}: cannot read mesh ({exc})") from None
    faces = np.asarray(loaded.faces)
    if faces.size == 0:
        raise SceneFileError(f"{path}: no triangles in the file")
    vertices = np.asarray(loaded.vertices, dtype=float) * scale
    bad = ~np.all(np.isfinite(vertices) & (np.abs(vertices) <= MAX_LENGTH), axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SceneFileError(
            f"{path}: vertex {k + 1} at {vertices[k].tolist()} m is not finite or beyond the "
            f"{MAX_LENGTH:g} m bound of a work cell"
        )
    return mesh_from_triangles(vertices[faces])


def mesh_from_triangles(triangles: np.ndarray, tolerance: float = 1e-5) -> Mesh:
    """Build a ``Mesh`` from a triangle soup (F, 3, 3) in metres: vertices closer than ``tolerance``
    are merged (Blender's exports differ in the last printed digit) and the connected components
    become the convex parts used for collision. Raises ``ValueError`` for a coordinate that is not
    finite or beyond ``MAX_LENGTH``."""
    points = np.asarray(triangles, dtype=float).reshape(-1, 3)
    problem = length_problem(points, "a mesh vertex coordinate")
    if problem:
        raise ValueError(problem)
    keys = np.round(points / tolerance).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    vertices = points[first]
    faces = inverse.reshape(-1, 3)
    n = len(vertices)
    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    parts = tuple(np.flatnonzero(labels == k) for k in range(count))
    return Mesh(vertices=vertices, faces=faces, parts=parts)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
