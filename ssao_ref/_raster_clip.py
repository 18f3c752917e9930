"""Rasterizer step 2-3: cull and clip eye-space triangles, project them and snap to the grid.

Private to the rasterizer (:mod:`ssao_ref.raster`): imported by it only.

Triangles wholly behind the near plane, beyond the far plane or outside a side plane of the
frustum are culled; the rest are clipped against the near plane and a guard band
(Sutherland-Hodgman, one plane at a time, each producing 0, 1 or 2 triangles), then taken
``eye -> px`` and snapped to a 1/SUBPIXEL pixel grid, so that edge functions are exact
integers held in float64 and the top-left fill rule is exact.
"""

from __future__ import annotations

import numpy as np

from ._raster_common import SUBPIXEL
from .camera import Camera

__all__ = ["clip_and_snap"]

#: Screen positions are kept within +-_GUARD_PX pixels of the image centre's half size (the
#: guard band). With image sides <= 16384 px every snapped coordinate is below 2^24 in
#: magnitude, edge vectors below 2^25 and every edge-function product and sum below 2^52:
#: exact in float64, which makes the fill rule exact.
_GUARD_PX = 2**13


def clip_and_snap(tri_eye, src: np.ndarray, camera: Camera):
    """Cull and clip eye-space triangles; project them to pixels and snap them to the grid.

    Parameters
    ----------
    tri_eye : list of 9 (n,) float64
        The triangles' eye-space vertices as component arrays ``(ax, ay, az, bx, ..., cz)``.
    src : (n,) int
        Each triangle's index in the caller's space.
    camera : Camera

    Returns
    -------
    x_subpx, y_subpx : lists of 3 (m,) float64
        The snapped pixel-space vertices ``x_px * SUBPIXEL`` (integers), ``x_px`` the column
        coordinate (pixel ``x`` has its centre at ``x + 0.5``) and ``y_px`` the row one (row 0
        at the top). A clipped triangle may give several.
    src : (m,) int
        Each output triangle's index into ``src``'s space.
    """
    ax, ay, az, bx, by, bz, cx, cy, cz = tri_eye
    d0, d1, d2 = -az, -bz, -cz  # depth = -z_eye
    near, far = camera.near, camera.far
    kx = camera.tan_half_fov_y * camera.aspect
    ky = camera.tan_half_fov_y
    # guard-band factor: |x_px - W/2| <= _GUARD_PX  <=>  |x_eye| <= gx * depth
    gx = kx * (_GUARD_PX / (camera.width / 2.0))
    gy = ky * (_GUARD_PX / (camera.height / 2.0))

    def all3(f):
        return f(ax, ay, d0) & f(bx, by, d1) & f(cx, cy, d2)

    def any3(f):
        return f(ax, ay, d0) | f(bx, by, d1) | f(cx, cy, d2)

    # cull: all three vertices outside one plane of the frustum
    culled = (
        all3(lambda x, y, d: d < near)
        | all3(lambda x, y, d: d > far)
        | all3(lambda x, y, d: x > kx * d)
        | all3(lambda x, y, d: -x > kx * d)
        | all3(lambda x, y, d: y > ky * d)
        | all3(lambda x, y, d: -y > ky * d)
    )
    # triangles that cross the near plane or leave the guard band are clipped
    need = any3(lambda x, y, d: (d < near) | (np.abs(x) > gx * d) | (np.abs(y) > gy * d))
    direct = np.flatnonzero(~culled & ~need)
    todo = np.flatnonzero(~culled & need)
    x_subpx, y_subpx = [], []
    for x, y, d in ((ax, ay, d0), (bx, by, d1), (cx, cy, d2)):
        x, y, d = x[direct], y[direct], d[direct]
        x_snapped, y_snapped = _px_from_eye(x, y, d, camera)
        x_subpx.append(x_snapped)
        y_subpx.append(y_snapped)
    out_src = src[direct]
    if todo.size:
        tri = np.stack(
            [np.stack([c[todo] for c in tri_eye[3 * k : 3 * k + 3]], axis=1) for k in range(3)],
            axis=1,
        )  # (n, 3 vertices, 3 components)
        tsrc = src[todo]
        planes = [  # signed distances, >= 0 inside
            lambda t: -t[..., 2] - near,
            lambda t: gx * -t[..., 2] - t[..., 0],
            lambda t: gx * -t[..., 2] + t[..., 0],
            lambda t: gy * -t[..., 2] - t[..., 1],
            lambda t: gy * -t[..., 2] + t[..., 1],
        ]
        for plane in planes:
            if len(tri) == 0:
                break
            dist = plane(tri)
            cut = (dist < 0).any(axis=1)
            if cut.any():
                clipped, csrc = _clip_to_half_space(tri[cut], tsrc[cut], dist[cut])
                tri = np.concatenate([tri[~cut], clipped])
                tsrc = np.concatenate([tsrc[~cut], csrc])
        x_snapped, y_snapped = _px_from_eye(tri[..., 0], tri[..., 1], -tri[..., 2], camera)
        x_subpx = [np.concatenate([x_subpx[k], x_snapped[:, k]]) for k in range(3)]
        y_subpx = [np.concatenate([y_subpx[k], y_snapped[:, k]]) for k in range(3)]
        out_src = np.concatenate([out_src, tsrc])
    return x_subpx, y_subpx, out_src


def _px_from_eye(x_eye, y_eye, depth, camera: Camera):
    """Snapped pixel coordinates ``rint(px * SUBPIXEL)`` of eye-space points at ``depth``.

    The pixel coordinates are :meth:`Camera.project_eye`'s, in the same operations (so the
    same bits), written here on component arrays: calling it on stacked ``(n, 3, 3)``
    vertices made this step 3x slower (measured 17 vs 5.5 ms for 82k triangles).
    """
    f = camera.focal_px
    S = float(SUBPIXEL)
    x_px = x_eye / depth * f + camera.width / 2.0
    y_px = -y_eye / depth * f + camera.height / 2.0
    return np.rint(x_px * S), np.rint(y_px * S)


def _clip_to_half_space(tri: np.ndarray, src: np.ndarray, dist: np.ndarray):
    """Clip triangles ``(n, 3, 3)`` to the half-space ``dist >= 0`` (``dist`` is ``(n, 3)``).

    Returns the clipped triangles and their source indices. New vertices are interpolated from
    the inside vertex towards the outside one, so that an edge shared by two triangles is cut at
    bitwise the same point in both (no cracks along the clip plane).
    """
    inside = dist >= 0
    count = inside.sum(axis=1)
    keep = count == 3
    out_tri = [tri[keep]]
    out_src = [src[keep]]

    def cut(v_in, d_in, v_out, d_out):
        t = d_in / (d_in - d_out)
        return v_in + t[:, None] * (v_out - v_in)

    def rolled(sel, first):  # vertex ``first`` to position 0 (cyclic: winding is kept)
        order = (first[:, None] + np.arange(3)[None, :]) % 3
        v = np.take_along_axis(tri[sel], order[:, :, None], axis=1)
        return v, np.take_along_axis(dist[sel], order, axis=1)

    # one vertex inside: roll it to position 0
    sel = np.flatnonzero(count == 1)
    if sel.size:
        v, d = rolled(sel, np.argmax(inside[sel], axis=1))
        p01 = cut(v[:, 0], d[:, 0], v[:, 1], d[:, 1])
        p02 = cut(v[:, 0], d[:, 0], v[:, 2], d[:, 2])
        out_tri.append(np.stack([v[:, 0], p01, p02], axis=1))
        out_src.append(src[sel])

    # two vertices inside: roll the outside one to position 0; the quad splits in two triangles
    sel = np.flatnonzero(count == 2)
    if sel.size:
        v, d = rolled(sel, np.argmin(inside[sel], axis=1))
        p_a = cut(v[:, 1], d[:, 1], v[:, 0], d[:, 0])  # on edge o-a
        p_b = cut(v[:, 2], d[:, 2], v[:, 0], d[:, 0])  # on edge b-o
        out_tri.append(np.stack([p_a, v[:, 1], v[:, 2]], axis=1))
        out_tri.append(np.stack([p_a, v[:, 2], p_b], axis=1))
        out_src.append(src[sel])
        out_src.append(src[sel])
    return np.concatenate(out_tri), np.concatenate(out_src)
