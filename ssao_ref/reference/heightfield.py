"""The depth buffer closed into a view-space height field: the ``"heightfield"`` target.

:func:`heightfield_mesh` turns a layer-0 depth image into a triangle mesh in eye space that
bounds everything behind the visible surface along the view rays. Tracing it
(``reference_ao(..., target="heightfield")``) gives the limit that a screen-space method
(HBAO, lecture "Treat the depth buffer as a height field") reaches with infinitely many
directions and steps.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene.camera import Camera

__all__ = ["heightfield_mesh", "HEIGHTFIELD_FAR_FACTOR"]

#: The first wall segment below a heightfield boundary vertex reaches 2**_WALL_FIRST_LOG2 of its
#: depth further back; the next ones double (see :func:`heightfield_mesh`).
_WALL_FIRST_LOG2 = -6

#: Heightfield walls reach ``min(max_depth + radius, HEIGHTFIELD_FAR_FACTOR * max_depth)``.
HEIGHTFIELD_FAR_FACTOR = 64.0


def heightfield_mesh(depth, camera: Camera, *, radius=math.inf, far_depth=None):
    """The depth image closed into a view-space height field, as a triangle mesh (eye space).

    Parameters
    ----------
    depth : (H, W) float
        Layer-0 linear eye depth, ``inf`` where empty.
    camera : Camera
        The camera of ``depth``.
    radius : float
        The AO radius the mesh will be traced with; sets the default ``far_depth``.
    far_depth : float, optional
        Depth the walls reach. Default ``min(max_depth + radius, 64 * max_depth)``.

    Returns
    -------
    vertices : (V, 3) float64
        Eye-space pixel-centre points ``unproject(depth)`` (rows ``0 .. HW-1``; 0 where empty)
        followed by the wall vertices: the boundary pixels' view rays at increasing depths.
    faces : (F, 3) int64
        Top surface and walls.

    Notes
    -----
    The solid is everything behind the visible surface along the view rays. Its boundary:

    - Top: every 2x2 quad of pixel centres ``a=(y, x), b=(y, x+1), c=(y+1, x), d=(y+1, x+1)``
      is split along the ``a-d`` diagonal into ``(a, b, d)`` and ``(a, d, c)``; a triangle is
      kept when its three pixels are covered. *All* covered neighbours are connected, also
      across depth discontinuities: there the triangle is a steep "skirt" spanning one pixel,
      and it is part of the solid's boundary (the volume behind the nearer surface is solid),
      not a gap. Each triangle has its vertices on three distinct view rays, so every view
      ray through it crosses it once: the surface is a height field over the image.
    - Walls: every edge of the top surface that belongs to a single triangle (the image border,
      and the border between covered and empty pixels) is extruded along its two view rays to
      ``far_depth``, in segments that start 1/64 of the depth long and double (a float32
      precision measure, see the code). Rays from points in front of the surface reach the solid only through the
      top or these walls, so the far cap is not needed (depth grows monotonically along a ray
      that goes away from the camera, so it cannot come back to the cap from behind).

    Outside the frustum of the covered pixels nothing is known, and nothing is solid: a screen
    space method cannot see there either. ``far_depth`` truncates the solid; with a finite
    ``radius`` the default reaches every depth a ray can (``max_depth + radius``), with an
    infinite radius a ray must get past ``64 * max_depth`` before it enters the solid to be
    missed, which happens only within the last 1/64 of its screen-space path.

    A plane gives a planar top (pixel centres on a plane, the fan around any point coplanar),
    so it has no occlusion; a step edge gives a skirt that is a wall one pixel wide.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2 or depth.shape != camera.shape:
        raise ValueError(f"depth must have shape {camera.shape}, got {depth.shape}")
    h, w = depth.shape
    covered = np.isfinite(depth)
    top = camera.unproject(np.where(covered, depth, 1.0)).reshape(-1, 3)
    top[~covered.ravel()] = 0.0
    if far_depth is None:
        dmax = float(depth[covered].max()) if covered.any() else 1.0
        far_depth = min(dmax + radius, HEIGHTFIELD_FAR_FACTOR * dmax)
    dirs = camera.pixel_directions_eye(np.float64).reshape(-1, 3)

    idx = np.arange(h * w, dtype=np.int64).reshape(h, w)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    cov = covered.ravel()
    tris = tris[cov[tris].all(axis=1)]
    if len(tris) == 0:
        return top, np.zeros((0, 3), dtype=np.int64)

    # boundary edges: used by exactly one kept triangle
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    code = key[:, 0] * (h * w) + key[:, 1]
    _, inverse, counts = np.unique(code, return_inverse=True, return_counts=True)
    boundary = edges[counts[inverse] == 1]

    # walls: each boundary edge extruded along its two view rays, through depths d * g_k
    # (g_k = 1 + 2**j, j = -6, -5, ...) and finally far_depth, so the wall triangles that touch
    # the surface are ~1/64 of its depth long. One long triangle from the surface to far_depth
    # makes Embree's float32 edge tests near the surface vertex err by ~|far vertex| * 2**-24,
    # which gave self-hits at the image border (measured); short first segments do not.
    bverts, binv = np.unique(boundary, return_inverse=True)
    binv = binv.reshape(boundary.shape)
    dmin = float(depth[covered].min())
    jmax = max(0, math.ceil(math.log2(max(far_depth / dmin - 1.0, 1.0)))) + 1
    gains = 1.0 + 2.0 ** np.arange(_WALL_FIRST_LOG2, jmax)
    level_depth = np.minimum(depth.ravel()[bverts][None, :] * gains[:, None], far_depth)
    level_depth = np.vstack([level_depth, np.full((1, len(bverts)), far_depth)])
    n_levels = level_depth.shape[0]  # levels 1..n_levels; level 0 is the surface itself
    level_pos = dirs[bverts][None, :, :] * level_depth[:, :, None]
    vertices = np.concatenate([top, level_pos.reshape(-1, 3)])
    n_top, nb = h * w, len(bverts)

    # once a ray has reached far_depth, later levels reuse that vertex (same id, so the
    # surface stays topologically closed; the collapsed triangles are dropped below)
    first_far = 1 + np.argmax(level_depth >= far_depth, axis=0)  # (nb,) 1-based level

    def vid(level, i_edge_end):  # vertex ids of the boundary edges' ends at a level
        if level == 0:
            return boundary[:, i_edge_end]
        i = binv[:, i_edge_end]
        return n_top + (np.minimum(level, first_far[i]) - 1) * nb + i

    walls = []
    for k in range(n_levels):
        p0, q0, p1, q1 = vid(k, 0), vid(k, 1), vid(k + 1, 0), vid(k + 1, 1)
        # quad (p0, q0, q1, p1); once a ray reached far_depth its segment has collapsed and
        # the triangle along it is degenerate: drop it
        p_open = level_depth[k - 1, binv[:, 0]] < far_depth if k > 0 else slice(None)
        q_open = level_depth[k - 1, binv[:, 1]] < far_depth if k > 0 else slice(None)
        walls.append(np.stack([p0, q0, q1], 1)[q_open])
        walls.append(np.stack([p0, q1, p1], 1)[p_open])
    return vertices, np.concatenate([tris] + walls)
