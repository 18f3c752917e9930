"""Ray origins that leave every surface through a point, from float32 error bounds.

Embree starts rays at ``tnear = 0`` and works in float32. A ray from a point on a surface
therefore meets every face through that point at ``t ~ 0``, and which side of such a face the
origin lies on is decided by rounding. The reference needs the origin strictly on the free
side of *every* face through the point, not only its own: at a concave crease (floor meets
wall) an origin on the wall's plane loses the wall's hits at ``t = 0``, and one rounded into the
wall sees everything blocked. This module moves the origin off the point by a distance derived
from a bound on the float32 errors (in the spirit of pbrt-v4's error-bounded ray origins [1]_
and Waechter and Binder's offset [2]_), along a direction into free space:

``o = p + d v + a n``, with

- ``c`` (:func:`error_bound`): how far a point can be from a face plane and still be put on
  the wrong side of it by Embree's rounding and the point's own error;
- ``v``: a unit direction into free space at ``p`` (towards the eye for a visible G-buffer
  point, the segment to the eye being empty); every face through ``p`` then has ``v . n_i > 0``;
- ``d = c / facing``, ``facing = max(v . n_i over the faces through p, MIN_FACING)``
  (:data:`MIN_FACING` when the faces are unknown): a face with ``v . n_i >= facing`` is cleared
  by ``d v . n_i >= c``;
- ``a = max(0, c - d v . n)``: the point's own plane is cleared by ``c`` even when ``v`` grazes it.

The hemisphere stays the normal's, and hit distances are measured from ``o``: geometry that
touches the point still occludes (a wall through a floor point is hit at ``t ~ d / |w . n_wall|``),
and every occluder is found except those within ``d + a`` of the point on its open side.

Limits: a face through the point seen from ``v`` at less than ``asin(MIN_FACING)`` gets a
fraction of the clearance; and the offset clears face *planes*, not a face's open boundary
edge: at the end of an open sheet (a crease whose faces stop at the point) rays that pass within
float32 rounding of the edge are decided by rounding (measured: up to 6 of 512 rays counted
as hits at the end vertex of an open floor-wall crease). Closed geometry has no open edges.

References
----------
.. [1] Pharr, Jakob, Humphreys. Physically Based Rendering, 4th ed., sec. 6.8.6 "Robust
   spawned ray origins", 2023.
.. [2] Waechter, Binder. A fast and robust method for avoiding self-intersection. Ray Tracing
   Gems, ch. 6, 2019.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "UNIT_ROUNDOFF",
    "EMBREE_ERROR_ULPS",
    "GBUFFER_ERROR_ULPS",
    "MIN_FACING",
    "error_bound",
    "offset_origins",
    "max_offset",
    "vertex_free_directions",
]

#: float32 unit roundoff ``u = 2**-24``: a rounded value is within ``u |x|`` of ``x``.
UNIT_ROUNDOFF = 2.0**-24

#: Embree's part of the bound, in units of ``u * S``, ``S`` the largest absolute coordinate in
#: Embree's (shifted) frame near the point: the scene's half extent or the origin's own
#: coordinate, whichever is larger. Embree's default triangle test is Moeller-Trumbore in
#: float32, and the side of a face an origin ``o`` is put on is the sign of
#: ``T = Ng . (v0 - o)`` (Embree, ``kernels/geometry/triangle_intersector_moeller.h``, with
#: ``Ng = e1 x e2`` precomputed from the rounded vertices). First-order error terms, as
#: distances from the face plane: rounding the origin (``sqrt(3) u S``) and the vertices
#: (``sqrt(3) u S``) to float32; ``C = v0 - o`` rounded (``|C| <= 2 S``: ``2 sqrt(3) u S``); the
#: direction of ``Ng = e1 x e2`` rounded, ``3 u`` times the shape factor ``L_max^2 / (2 area)``
#: (``<= 2`` for triangles no thinner than a right isosceles one) times ``|C|``: ``12 u S``; the
#: dot product (``3 u |C|``: ``6 u S``). Sum ~ ``25 u S``; 32 rounds it up to a power of two.
#: Measured on jittered planes (tilted, translated, scaled 1e-3..1e3): self-hits stop between 4
#: and 16 u S, so the bound holds with a 2-8x margin there; slivers thinner than the shape
#: factor get less.
EMBREE_ERROR_ULPS = 32.0

#: The G-buffer point's own error, in units of ``u |p_eye|_inf``. The rasterizer stores
#: ``position = dirs32 * depth32``, the float32 pixel direction times the float32 rounding of an
#: accurate float64 depth: three roundings per component, ``<= 3 u |p_i|``, so within
#: ``3 sqrt(3) u |p|_inf ~ 5.2 u |p|_inf`` of the true surface point. Measured: the largest
#: distance of a G-buffer point from its face's plane over the built-in scenes (their own sizes
#: and 160x120) is ``1.9 u |p_eye|_inf`` (``corner``).
GBUFFER_ERROR_ULPS = 6.0

#: The facing ``dot(v, n_i)`` assumed for faces through the point that are not known (G-buffer
#: points, points with a direction towards free space): a face seen from ``v`` at
#: ``asin(1/8) = 7.2`` degrees or more is cleared by the full bound, more grazing ones by a
#: fraction ``8 dot(v, n_i)`` of it. The move ``d = 8 c`` stays far below any feature a G-buffer
#: resolves (``2**-16`` of the scene size with ``c = 32 u S``).
MIN_FACING = 1.0 / 8.0


def error_bound(scale_embree, scale_point=0.0, point_ulps=GBUFFER_ERROR_ULPS):
    """Distance from a face plane within which Embree may put a point on the wrong side.

    Parameters
    ----------
    scale_embree : (N,) float
        ``S``: the largest absolute coordinate of the point or the scene in Embree's frame.
    scale_point : (N,) float or float
        The scale of the point's own error (``|p_eye|_inf`` for a G-buffer point, 0 for an
        exact point).
    point_ulps : float
        The point's error in units of ``u * scale_point``.

    Returns
    -------
    (N,) float64
        ``c = u (EMBREE_ERROR_ULPS S + point_ulps scale_point)``.
    """
    return UNIT_ROUNDOFF * (
        EMBREE_ERROR_ULPS * np.asarray(scale_embree, dtype=np.float64)
        + point_ulps * np.asarray(scale_point, dtype=np.float64)
    )


def offset_origins(points, normals, towards, bound, facing=None, out=None):
    """``o = p + d v + a n`` (module docstring): origins that clear every face through ``p``.

    Parameters
    ----------
    points : (N, 3) float64
        The points (any frame; ``normals`` and ``towards`` in the same one).
    normals : (N, 3) float64
        Unit normals (the hemisphere).
    towards : (N, 3) float64
        Unit directions into free space at each point.
    bound : (N,) float64
        The error bound ``c`` (:func:`error_bound`).
    facing : (N,) float64, optional
        The smallest ``v . n_i`` over the faces through the point when they are known;
        :data:`MIN_FACING` where not given or smaller.
    out : (N, 3) float64, optional
        Where to write the origins (any strides, e.g. the transpose of a ``(3, N)`` array).

    Returns
    -------
    (N, 3) float64
        The ray origins ``o``, in the points' frame (``out`` when given).
    """
    f = MIN_FACING if facing is None else np.fmax(facing, MIN_FACING)  # nan: unknown
    d = bound / f
    s = towards[:, 0] * normals[:, 0]  # v . n, by columns: the same bits for any block of rows
    s += towards[:, 1] * normals[:, 1]
    s += towards[:, 2] * normals[:, 2]
    a = np.multiply(d, s, out=s)  # a = max(0, c - d v . n), in place over v . n
    np.subtract(bound, a, out=a)
    np.maximum(0.0, a, out=a)
    # p + d v + a n by columns, (p + d v) + a n as written (IEEE sums commute: the same bits
    # as the (N, 3) expression, whose (N, 1) x (N, 3) broadcasts measured 2x slower)
    out = np.empty((len(d), 3)) if out is None else out
    col = np.empty(len(d))
    for c in range(3):
        np.multiply(d, towards[:, c], out=col)
        np.add(points[:, c], col, out=col)
        np.multiply(a, normals[:, c], out=out[:, c])
        np.add(col, out[:, c], out=out[:, c])
    return out


def max_offset(bound):
    """The largest distance ``|o - p| <= d + a <= bound (1 / MIN_FACING + 1)`` of an origin from
    its point (:func:`offset_origins`): hit distances and the point's position shift by at
    most this.

    Parameters
    ----------
    bound : float or array
        The error bound ``c`` (:func:`error_bound`).

    Returns
    -------
    float or array
        ``bound (1 / MIN_FACING + 1)``, the same shape.
    """
    return np.asarray(bound, dtype=np.float64) * (1.0 / MIN_FACING + 1.0)


#: Face normals at a vertex count once per plane: unit normals that agree to this are one plane.
_PLANE_TOLERANCE = 1e-9


def _rows_as_bytes(x: np.ndarray) -> np.ndarray:
    """(N, 3) float64 rows as (N,) 24-byte keys; -0.0 becomes 0.0 so equal values are equal."""
    x = np.ascontiguousarray(np.asarray(x, dtype=np.float64) + 0.0)
    return x.view(np.dtype((np.void, 24))).reshape(-1)


def vertex_free_directions(vertices, faces, points, normals):
    """Free directions at points that are mesh vertices, from the faces around them.

    Parameters
    ----------
    vertices : (V, 3) float64
        The mesh's vertex positions.
    faces : (F, 3) int
        Its triangles (vertex indices, counter-clockwise on the free side).
    points : (N, 3) float64
        A point is a vertex when it equals one (as float64): pass ``mesh.vertices`` itself for
        per-vertex AO. Vertices with equal coordinates are one vertex (the faces of all of
        them are around it: concatenated meshes, split normals).
    normals : (N, 3) float64
        Unit normals of the points.

    Returns
    -------
    towards : (N, 3) float64
        ``normalize(n + sum of the distinct unit face normals at the vertex)``; the normal
        itself where the point is not a vertex or no direction has ``v . n_i > 0`` for all
        of them (a saddle).
    facing : (N,) float64
        ``min(v . n, v . n_i)`` over those faces, where a direction was found; ``nan``
        elsewhere (unknown faces).

    Notes
    -----
    The free side of a face is the side its winding's normal (counter-clockwise, trimesh's
    ``face_normals``) points to: outward for a consistently wound closed mesh, towards the
    viewer for open sheets wound that way. Matching is exact (a sorted search on the rows'
    bytes), which needs no spatial index.
    """
    n_points = len(points)
    towards = np.array(normals, dtype=np.float64, copy=True)
    facing = np.full(n_points, np.nan)
    keys, canonical = np.unique(_rows_as_bytes(vertices), return_inverse=True)
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = canonical.reshape(-1)[faces]
    wanted = _rows_as_bytes(points)
    vid = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
    on = np.flatnonzero(keys[vid] == wanted)
    if on.size == 0:
        return towards, facing
    # one representative coordinate row per canonical vertex, for the face normals below
    first_row = np.zeros(len(keys), dtype=np.int64)
    first_row[canonical.reshape(-1)[::-1]] = np.arange(len(vertices))[::-1]
    vertices = vertices[first_row]
    tri = vertices[faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fl = np.linalg.norm(fn, axis=1)
    good = fl > 0
    fn[good] /= fl[good, None]
    # (point, face) pairs: faces around each matched point's vertex
    corner_face = np.repeat(np.arange(len(faces)), 3)[good.repeat(3)]
    corner_vert = faces.ravel()[good.repeat(3)]
    order = np.argsort(corner_vert, kind="stable")
    corner_vert, corner_face = corner_vert[order], corner_face[order]
    start = np.searchsorted(corner_vert, vid[on], side="left")
    stop = np.searchsorted(corner_vert, vid[on], side="right")
    counts = stop - start
    has = counts > 0
    on, start, counts = on[has], start[has], counts[has]
    if on.size == 0:
        return towards, facing
    pair_point = np.repeat(on, counts)
    pair_face = corner_face[np.repeat(start - np.cumsum(counts) + counts, counts)
                            + np.arange(counts.sum())]
    pn = fn[pair_face]
    # one normal per plane at each point
    key = np.column_stack([pair_point, np.round(pn / _PLANE_TOLERANCE).astype(np.int64)])
    _, first = np.unique(key, axis=0, return_index=True)
    pair_point, pn = pair_point[first], pn[first]
    v = normals.copy()
    np.add.at(v, pair_point, pn)
    norm = np.linalg.norm(v, axis=1)
    ok = norm > 1e-12
    v[ok] /= norm[ok, None]
    dots = np.einsum("ij,ij->i", v[pair_point], pn)
    worst = np.einsum("ij,ij->i", v, normals)
    np.minimum.at(worst, pair_point, dots)
    found = np.zeros(n_points, dtype=bool)
    found[on] = True
    found &= ok & (worst > 0)
    towards[found] = v[found]
    facing[found] = worst[found]
    return towards, facing
