"""Mesh primitives, joining, and the one check every consumer of a mesh applies.

Everything here returns :class:`trimesh.Trimesh` objects built with ``process=False``, so face
indices stay as built (the rasterizer reports ``face`` indices into ``mesh.faces``, and a test
or a scene that joins meshes needs to know where each part's faces went). Primitives are
centred on the origin; the ones with an axis stand on +Y (the scene format's up).

Examples
--------
>>> from ssao_ref.scene import meshes
>>> floor = meshes.plane((4.0, 4.0))
>>> pole = meshes.cylinder(0.1, 2.0, 16).apply_translation((0.0, 1.0, 0.0))
>>> scene = meshes.concatenate([floor, pole])
>>> len(scene.faces) == len(floor.faces) + len(pole.faces)
True
>>> vertices, faces = meshes.mesh_arrays(scene)
>>> vertices.dtype.name, faces.dtype.name
('float64', 'int64')
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

__all__ = [
    "box",
    "capsule",
    "concatenate",
    "cylinder",
    "mesh_arrays",
    "plane",
    "sphere",
    "torus",
]


def mesh_arrays(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of a mesh, validated.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Or anything with ``vertices (V, 3)`` and ``faces (F, 3)`` integer attributes.

    Returns
    -------
    vertices : (V, 3) float64
        The vertex positions.
    faces : (F, 3) int64
        Vertex indices of each triangle, every one in ``[0, V)``; ``F`` may be 0.

    Raises
    ------
    ValueError
        Naming the attribute and its shape or the offending index.
    """
    try:
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces)
    except AttributeError:
        raise ValueError(
            f"mesh must be a trimesh.Trimesh (with vertices and faces), got {type(mesh).__name__}"
        ) from None
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"mesh.vertices must be (n, 3), got shape {vertices.shape}")
    if faces.size == 0:
        faces = faces.reshape(0, 3).astype(np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
        raise ValueError(f"mesh.faces must be (m, 3) integers, got {faces.dtype} {faces.shape}")
    if faces.size:
        lo, hi = int(faces.min()), int(faces.max())
        if lo < 0 or hi >= len(vertices):
            raise ValueError(
                f"mesh.faces refers to vertex {lo if lo < 0 else hi} but the mesh has "
                f"{len(vertices)} vertices"
            )
    if len(faces) >= 2**31:
        raise ValueError(f"mesh has {len(faces)} faces; at most 2^31 - 1 are supported")
    return vertices, faces.astype(np.int64, copy=False)


def concatenate(parts) -> trimesh.Trimesh:
    """Join meshes without any processing: each part's faces keep their order, offset by the
    vertices of the parts before it (``trimesh.util.concatenate`` may merge or reorder).

    Parameters
    ----------
    parts : iterable of trimesh.Trimesh
        The meshes, in order (at least one).

    Returns
    -------
    trimesh.Trimesh
        One mesh with every part's vertices and faces (not processed).
    """
    vertices, faces, offset = [], [], 0
    for m in parts:
        vertices.append(np.asarray(m.vertices, dtype=np.float64))
        faces.append(np.asarray(m.faces, dtype=np.int64) + offset)
        offset += len(m.vertices)
    return trimesh.Trimesh(np.concatenate(vertices), np.concatenate(faces), process=False)


def plane(size=(1.0, 1.0)) -> trimesh.Trimesh:
    """A ``size[0] x size[1]`` quad in the XZ plane facing +Y (two triangles).

    Parameters
    ----------
    size : (float, float)
        Its full extents along X and Z (world units), centred on the origin.

    Returns
    -------
    trimesh.Trimesh
        The quad.
    """
    sx, sz = size[0] / 2.0, size[1] / 2.0
    vertices = np.array([[-sx, 0, -sz], [sx, 0, -sz], [sx, 0, sz], [-sx, 0, sz]], dtype=float)
    faces = np.array([[0, 2, 1], [0, 3, 2]])  # counter-clockwise seen from +Y
    return trimesh.Trimesh(vertices, faces, process=False)


def box(extents=(1.0, 1.0, 1.0)) -> trimesh.Trimesh:
    """An axis-aligned box with the given full extents (12 triangles).

    Parameters
    ----------
    extents : (float, float, float)
        Its full sizes along X, Y and Z (world units), centred on the origin.

    Returns
    -------
    trimesh.Trimesh
        The box.
    """
    return trimesh.creation.box(extents=extents)


def sphere(radius=1.0, subdivisions=3) -> trimesh.Trimesh:
    """An icosphere (``20 * 4**subdivisions`` triangles).

    Parameters
    ----------
    radius : float
        Its radius (world units), centred on the origin.
    subdivisions : int
        Subdivisions of the icosahedron (>= 0).

    Returns
    -------
    trimesh.Trimesh
        The sphere.
    """
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)


def _y_up(m: trimesh.Trimesh) -> trimesh.Trimesh:
    """A trimesh primitive built around the z axis, turned to stand on the y axis."""
    return m.apply_transform(trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]))


def cylinder(radius=0.5, height=1.0, sections=32) -> trimesh.Trimesh:
    """A closed cylinder along Y, centred on the origin.

    Parameters
    ----------
    radius : float
        Its radius (world units).
    height : float
        Its length along Y (world units).
    sections : int
        Segments of its circumference.

    Returns
    -------
    trimesh.Trimesh
        The cylinder.
    """
    return _y_up(trimesh.creation.cylinder(radius=radius, height=height, sections=sections))


def capsule(radius=0.5, height=1.0) -> trimesh.Trimesh:
    """A capsule along Y; ``height`` is the distance between the cap centres.

    Parameters
    ----------
    radius : float
        The radius of its body and caps (world units).
    height : float
        The distance between the cap centres (world units).

    Returns
    -------
    trimesh.Trimesh
        The capsule, centred on the origin.
    """
    return _y_up(trimesh.creation.capsule(height=height, radius=radius))


def torus(major_radius=1.0, minor_radius=0.25, major_sections=32, minor_sections=16):
    """A torus lying in the XZ plane.

    Parameters
    ----------
    major_radius : float
        The radius of the ring's centre circle (world units).
    minor_radius : float
        The radius of the tube (world units).
    major_sections : int
        Segments around the ring.
    minor_sections : int
        Segments around the tube.

    Returns
    -------
    trimesh.Trimesh
        The torus, centred on the origin.
    """
    return _y_up(
        trimesh.creation.torus(
            major_radius=major_radius,
            minor_radius=minor_radius,
            major_sections=major_sections,
            minor_sections=minor_sections,
        )
    )
