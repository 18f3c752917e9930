"""Rasterizer step 2-3: cull and clip eye-space triangles, project them and snap to the grid.

Private to the rasterizer (:mod:`ssao_ref.raster.rasterizer`): imported by it only.

Triangles wholly behind the near plane, beyond the far plane or outside a side plane of the
frustum are culled; the rest are clipped against the near plane and a guard band
(Sutherland-Hodgman, one plane at a time, each producing 0, 1 or 2 triangles), then taken
``eye -> px`` and snapped to a 1/SUBPIXEL pixel grid, so that edge functions are exact
integers held in float64 and the top-left fill rule is exact. The snapped coordinates are
held as int32 (they are integers below 2^24 in magnitude, see ``_GUARD_PX``): the set-up's
gathers and pixel boxes of all triangles move half the bytes of float64.

The tests against the frustum and the guard band, and the projection of an unclipped
triangle, are the same per vertex whichever triangle the vertex belongs to: they are computed
once per vertex (:func:`vertex_classes`) and gathered per corner (:func:`clip_and_snap`), the
same values as computing them per corner, in about a third of the operations (a subdivided
mesh has half as many vertices as faces, six times fewer than corners).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..scene.camera import Camera
from ._common import SUBPIXEL, take

__all__ = ["VertexClasses", "vertex_classes", "clip_and_snap"]

#: Screen positions are kept within +-_GUARD_PX pixels of the image centre's half size (the
#: guard band). With image sides <= 16384 px every snapped coordinate is below 2^24 in
#: magnitude (an int32), edge vectors below 2^25 and every edge-function product and sum
#: below 2^52: exact in float64, which makes the fill rule exact.
_GUARD_PX = 2**13


#: Bits of :func:`vertex_classes`: the vertex is outside a plane of the frustum (a triangle
#: whose three vertices share one of these bits is culled): near 1, far 2, right 4, left 8,
#: top 16, bottom 32 ...
_OUTSIDE = 63
#: ... or it is in front of the near plane or outside the guard band (a triangle with such a
#: vertex is clipped).
_CLIP = 64


class VertexClasses(NamedTuple):
    """Per vertex, for one camera (:func:`vertex_classes`)."""

    bits: np.ndarray  # (V,) uint8: the outside bits (_OUTSIDE) and _CLIP
    x_subpx: np.ndarray  # (V,) int32: the snapped pixel coordinates (garbage where _CLIP)
    y_subpx: np.ndarray  # (V,) int32


def _slopes(camera: Camera):
    """``(kx, ky, gx, gy)``: the frustum's slopes (``|x_eye| <= kx depth`` inside it) and the
    guard band's (``|x_px - W/2| <= _GUARD_PX  <=>  |x_eye| <= gx depth``)."""
    kx = camera.tan_half_fov_y * camera.aspect
    ky = camera.tan_half_fov_y
    return kx, ky, kx * (_GUARD_PX / (camera.width / 2.0)), ky * (_GUARD_PX / (camera.height / 2.0))


def vertex_classes(x_eye, y_eye, z_eye, camera: Camera) -> VertexClasses:
    """The frustum and guard-band bits and the snapped pixel coordinates of eye-space vertices.

    ``x_eye, y_eye, z_eye`` are ``(V,)`` float64. The bits are the tests that
    :func:`clip_and_snap` makes per corner: ``depth < near``, ``depth > far``,
    ``x > kx depth``, ``-x > kx depth``, ``y > ky depth``, ``-y > ky depth`` (kx, ky the
    frustum's slopes) and, for :data:`_CLIP`, ``depth < near`` or outside the guard band.
    """
    x, y = x_eye, y_eye
    d = -z_eye  # depth = -z_eye
    near, far = camera.near, camera.far
    kx, ky, gx, gy = _slopes(camera)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        behind = d < near
        bits = behind.astype(np.uint8)  # bit 1
        kd = kx * d
        bits |= (d > far).view(np.uint8) << 1
        bits |= (x > kd).view(np.uint8) << 2
        bits |= (-x > kd).view(np.uint8) << 3
        kd = ky * d
        bits |= (y > kd).view(np.uint8) << 4
        bits |= (-y > kd).view(np.uint8) << 5
        clip = behind | (np.abs(x) > gx * d) | (np.abs(y) > gy * d)
        bits |= clip.view(np.uint8) << 6
        # (garbage, possibly NaN, where _CLIP: those vertices are clipped, never gathered)
        x_snapped, y_snapped = (a.astype(np.int32) for a in _px_from_eye(x, y, d, camera))
    return VertexClasses(bits, x_snapped, y_snapped)


def clip_and_snap(vertices_eye, corners, vc: VertexClasses, camera: Camera):
    """Cull and clip triangles; project them to pixels and snap them to the grid.

    Parameters
    ----------
    vertices_eye : 3 (V,) float64
        The eye-space vertices' components.
    corners : 3 (n,) int
        The triangles' vertex indices (of faces that :func:`~ssao_ref.raster._setup.face_planes`
        found drawable).
    vc : VertexClasses
        :func:`vertex_classes` of the vertices for ``camera``.
    camera : Camera

    Returns
    -------
    x_subpx, y_subpx : lists of 3 (m,) int32
        The snapped pixel-space vertices ``x_px * SUBPIXEL`` (integers), ``x_px`` the column
        coordinate (pixel ``x`` has its centre at ``x + 0.5``) and ``y_px`` the row one (row 0
        at the top). A clipped triangle may give several.
    src : (m,) int
        Each output triangle's index into ``corners``.
    """
    c0, c1, c2 = corners
    b0, b1, b2 = (take(vc.bits, c) for c in corners)
    # cull: all three vertices outside one plane of the frustum
    culled = (b0 & b1 & b2 & _OUTSIDE) != 0
    # triangles that cross the near plane or leave the guard band are clipped
    need = ((b0 | b1 | b2) & _CLIP) != 0
    direct = np.flatnonzero(~culled & ~need)
    todo = np.flatnonzero(~culled & need)
    x_subpx, y_subpx = [], []
    for c in corners:
        v = take(c, direct)
        x_subpx.append(take(vc.x_subpx, v))
        y_subpx.append(take(vc.y_subpx, v))
    out_src = direct
    if todo.size:
        near = camera.near
        _, _, gx, gy = _slopes(camera)
        tri = np.stack(
            [np.stack([take(comp, take(c, todo)) for comp in vertices_eye], axis=1)
             for c in corners],
            axis=1,
        )  # (n, 3 vertices, 3 components)
        tsrc = todo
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
        x_subpx = [np.concatenate([x_subpx[k], x_snapped[:, k].astype(np.int32)]) for k in range(3)]
        y_subpx = [np.concatenate([y_subpx[k], y_snapped[:, k].astype(np.int32)]) for k in range(3)]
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
