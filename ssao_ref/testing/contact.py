"""Contact geometry for tests of a reference or a kernel at creases and corners.

Meshes with a known crease or corner at the origin, each quad wound counter-clockwise seen from
the side its normal points to: :func:`crease_mesh` (a floor meeting a wall along the z axis)
and :func:`corner_mesh` (a floor and two walls meeting at the origin), both of side ``size``.
"""

from __future__ import annotations

import numpy as np
import trimesh

__all__ = ["SIZE", "quad", "union", "crease_mesh", "corner_mesh"]

#: Side of the faces of :func:`crease_mesh` and :func:`corner_mesh` (world units).
SIZE = 4.0


def quad(p0, p1, p2, p3) -> trimesh.Trimesh:
    """Two triangles ``(p0, p1, p2)`` and ``(p0, p2, p3)``, counter-clockwise seen from the side
    the winding normal points to.

    Parameters
    ----------
    p0, p1, p2, p3 : (3,) array_like
        The quad's corners in order (world space, coplanar).

    Returns
    -------
    trimesh.Trimesh
        The two triangles (not processed).
    """
    return trimesh.Trimesh(np.array([p0, p1, p2, p3], float), [[0, 1, 2], [0, 2, 3]],
                           process=False)


def union(*meshes) -> trimesh.Trimesh:
    """The meshes joined, faces in order (no merging, no reordering).

    Parameters
    ----------
    *meshes : trimesh.Trimesh
        The parts, in order.

    Returns
    -------
    trimesh.Trimesh
        One mesh.
    """
    return trimesh.util.concatenate(list(meshes))


def crease_mesh(size: float = SIZE, *, split: bool = False) -> trimesh.Trimesh:
    """Floor ``y = 0`` (``x <= 0``, normal +y) and wall ``x = 0`` (``y >= 0``, normal -x), the
    crease along z; ``split=True`` splits both at ``z = 0`` so that the origin is a vertex.

    Parameters
    ----------
    size : float
        Side of the floor's and the wall's faces (world units).
    split : bool
        Split both faces at ``z = 0`` (the origin becomes a vertex).

    Returns
    -------
    trimesh.Trimesh
        The floor and the wall.
    """
    L = size
    if split:
        floor = union(quad([0, 0, -L], [-L, 0, -L], [-L, 0, 0], [0, 0, 0]),
                      quad([0, 0, 0], [-L, 0, 0], [-L, 0, L], [0, 0, L]))
        wall = union(quad([0, 0, -L], [0, 0, 0], [0, L, 0], [0, L, -L]),
                     quad([0, 0, 0], [0, 0, L], [0, L, L], [0, L, 0]))
    else:
        floor = quad([0, 0, -L], [-L, 0, -L], [-L, 0, L], [0, 0, L])
        wall = quad([0, 0, -L], [0, 0, L], [0, L, L], [0, L, -L])
    return union(floor, wall)


def corner_mesh(size: float = SIZE) -> trimesh.Trimesh:
    """Floor ``y = 0`` and walls ``x = 0``, ``z = 0`` of the room ``x <= 0, z <= 0``; every quad
    starts at the corner.

    Parameters
    ----------
    size : float
        Side of the floor's and the walls' faces (world units).

    Returns
    -------
    trimesh.Trimesh
        The floor and the two walls.
    """
    L = size
    floor = quad([0, 0, 0], [0, 0, -L], [-L, 0, -L], [-L, 0, 0])
    wall_x = quad([0, 0, 0], [0, L, 0], [0, L, -L], [0, 0, -L])
    wall_z = quad([0, 0, 0], [-L, 0, 0], [-L, L, 0], [0, L, 0])
    return union(floor, wall_x, wall_z)
