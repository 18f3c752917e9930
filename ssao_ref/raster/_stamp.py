"""Rasterizer step 4-5: stamp triangles into depth-tested keys.

Private to the rasterizer (:mod:`ssao_ref.raster.rasterizer`): imported by it only.

Two kernels on the work units of :func:`~ssao_ref.raster._setup.work_units` (triangles of one
size class, whose boxes are at most ``cw x ch`` pixels):

- :func:`stamp_fragments`: the candidate pixel centres of all the unit's triangles are tested
  against the three edges as one array; the covered ones become a list of fragments
  ``(pixel, key)``, depth-tested later by one scatter-minimum per unit.
- :func:`stamp_boxes`: for big triangles, cut into bands of rows: each band is a dense box of
  keys (the empty key where not covered), depth-tested by one elementwise minimum.

Each covered pixel gets its exact perspective-correct depth from its face's eye-space plane
(``1/depth`` is affine in pixel coordinates), packed with the face index into a key
(:func:`~ssao_ref.raster._common.pack_keys`). Fragments nearer than ``near`` or beyond
:func:`far_limit` are discarded.
"""

from __future__ import annotations

import functools

import numpy as np

from ..scene.camera import Camera
from ._common import EMPTY_KEY, pack_keys, take

__all__ = ["stamp", "stamp_fragments", "stamp_boxes", "far_limit", "Scratch"]

#: Boxes of at most this many candidates have their pixel offsets cached (the many small
#: classes) ...
_CACHED_OFFSETS = 1024
#: ... and up to this many in a smaller cache (the few big classes of a view, each used by
#: every rasterization of that view: 12 us a unit to make; at most 32 x 8192 x 24 bytes);
#: bigger ones are rare and computed per unit.
_CACHED_BIG_OFFSETS = 8192


def stamp(fragment_units, box_units, camera: Camera, chunk_candidates: int):
    """Run the stamping work units: the fragment lists ``[(pix, key)]`` of ``fragment_units``
    and the dense boxes ``[(y, x, keys)]`` of ``box_units``."""
    sc = Scratch(chunk_candidates)
    frags = []
    for unit in fragment_units:
        out = stamp_fragments(*unit, camera, sc)
        if out is not None:
            frags.append(out)
    boxes = []
    for unit in box_units:
        boxes += stamp_boxes(*unit, camera)
    return frags, boxes


def far_limit(camera: Camera) -> float:
    """Fragments deeper than this are discarded: the far plane, or the largest float32 (so
    that a stored depth is finite even with ``far = inf``, where a plane seen exactly at its
    horizon has ``1/depth = 0``)."""
    return min(camera.far, float(np.finfo(np.float32).max))


class Scratch:
    """Buffers for the fragment arithmetic of one unit of up to ``cap`` candidates (allocated
    once per call, reused: no page faults in the loop)."""

    def __init__(self, cap: int):
        self.i_local, self.i_rem, self.i_tmp = (np.empty(cap, np.int64) for _ in range(3))
        self.f_acc, self.f_tmp, self.f_tmp2 = (np.empty(cap, np.float64) for _ in range(3))
        self.u_face = np.empty(cap, np.uint32)
        self.b_ok = np.empty(cap, bool)
        self.b_mask = np.empty(cap, bool)


def stamp_fragments(st, cw: int, ch: int, t: slice, camera: Camera, sc: Scratch):
    """Covered fragments ``(pixel int64, key uint64)`` of the triangles ``t`` (a slice) of the
    :class:`~ssao_ref.raster._setup.Stamps` ``st``, whose boxes are at most ``cw x ch``; None
    if none is covered. ``pixel`` is the flat index ``y * W + x``."""
    W = camera.width
    near, far = camera.near, far_limit(camera)
    per = cw * ch
    n_t = t.stop - t.start
    lut_x, lut_y, lut_pix = _offsets(cw, ch, W)
    # inside edge e  <=>  E0 + B dy + A dx > 0  <=>  (E0 + B dy) > -(A dx): one broadcast
    # comparison of a (ch, n) and a (cw, n) array per edge. The longer of the box's pixels
    # and the unit's triangles is the last axis, so that the inner loops are long: triangles
    # last for the many small boxes, pixels last for a few big ones. (The order of the
    # fragments differs between the two; the depth test and the peel do not depend on it.)
    if per * n_t > sc.b_mask.size:  # one box bigger than a chunk: scratch for it alone
        sc = Scratch(per * n_t)
    triangles_last = n_t >= per
    mask = _edge_mask(st, t, cw, ch, sc, triangles_last)
    flat = np.flatnonzero(mask)  # 1-D nonzero is far faster than 3-D
    n = flat.size
    if n == 0:
        return None
    if triangles_last:
        rem = np.floor_divide(flat, n_t, out=sc.i_rem[:n])  # the candidate's offset in its box
        local = np.multiply(rem, n_t, out=sc.i_local[:n])
        np.subtract(flat, local, out=local)  # the candidate's triangle in the unit
    else:
        local = np.floor_divide(flat, per, out=sc.i_local[:n])  # the candidate's triangle
        rem = np.multiply(local, per, out=sc.i_rem[:n])
        np.subtract(flat, rem, out=rem)  # the candidate's offset in its box
    # gathers come from this chunk's small per-triangle arrays
    inv = take(st.inv0[t], local, out=sc.f_acc[:n])
    tmp, tmp2 = sc.f_tmp[:n], sc.f_tmp2[:n]
    take(st.inv_dx[t], local, out=tmp)
    take(lut_x, rem, out=tmp2)
    tmp *= tmp2
    inv += tmp
    take(st.inv_dy[t], local, out=tmp)
    take(lut_y, rem, out=tmp2)
    tmp *= tmp2
    inv += tmp
    with np.errstate(divide="ignore"):  # 1/depth = 0 at a plane's horizon: depth inf, discarded
        depth = np.divide(1.0, inv, out=inv)  # exact perspective-correct depth
    base = (st.box_y[t] * W + st.box_x[t]).astype(np.int64)
    pix = take(base, local)
    pix += take(lut_pix, rem, out=sc.i_tmp[:n])
    face = take(st.face[t], local, out=sc.u_face[:n])
    ok = np.greater_equal(depth, near, out=sc.b_ok[:n])
    ok &= depth <= far
    if not ok.all():
        pix, face, depth = pix[ok], face[ok], depth[ok]
    return pix, pack_keys(depth, face)


def _edge_mask(st, t: slice, cw: int, ch: int, sc: Scratch, triangles_last: bool) -> np.ndarray:
    """Which candidates of the triangles ``t`` (boxes at most ``cw x ch``) are inside all
    three edges (top-left rule), in ``sc.b_mask``: ``(ch, cw, n)`` with ``triangles_last``,
    else ``(n, ch, cw)``. The edge functions are exact integers, so both give the same
    values."""
    n_t = t.stop - t.start
    size = cw * ch * n_t
    shape = (ch, cw, n_t) if triangles_last else (n_t, ch, cw)
    mask = sc.b_mask[:size].reshape(shape)
    inside = sc.b_ok[:size].reshape(shape)
    dx = np.arange(cw, dtype=np.float64)
    dy = np.arange(ch, dtype=np.float64)
    for e in range(3):
        if triangles_last:
            neg_col = dx[:, None] * -st.edge_dx[e, t]  # (cw, n)
            row = dy[:, None] * st.edge_dy[e, t]
            row += st.edge0[e, t]  # (ch, n)
            if e == 0:  # candidates beyond the (clamped) bounding box are outside
                neg_col[dx[:, None] >= st.box_w[t]] = np.inf
                row[dy[:, None] >= st.box_h[t]] = -np.inf
            rows, cols = row[:, None, :], neg_col[None, :, :]
        else:
            neg_col = -st.edge_dx[e, t][:, None] * dx  # (n, cw)
            row = st.edge_dy[e, t][:, None] * dy
            row += st.edge0[e, t][:, None]  # (n, ch)
            if e == 0:
                neg_col[dx >= st.box_w[t][:, None]] = np.inf
                row[dy >= st.box_h[t][:, None]] = -np.inf
            rows, cols = row[:, :, None], neg_col[:, None, :]
        np.greater(rows, cols, out=mask if e == 0 else inside)
        if e:
            mask &= inside
    return mask


def stamp_boxes(st, cw: int, ch: int, t: slice, camera: Camera):
    """Depth-test keys of the bands ``t`` (a slice) of the
    :class:`~ssao_ref.raster._setup.Stamps` ``st``, whose boxes are at most ``cw x ch``, as
    dense boxes.

    Returns ``[(y, x, keys)]``: ``keys`` is the band's ``(box_h, box_w)`` box of uint64 keys
    with its first pixel at ``(y, x)``, the empty key where a pixel is not covered. For big
    triangles a box wastes few candidates, and the depth test is then one elementwise minimum
    per box, not a scatter.
    """
    near, far = camera.near, far_limit(camera)
    n_t = t.stop - t.start
    dx = np.arange(cw, dtype=np.float64)
    dy = np.arange(ch, dtype=np.float64)
    box_w, box_h = st.box_w[t], st.box_h[t]
    mask = np.empty((n_t, ch, cw), bool)
    inside = np.empty((n_t, ch, cw), bool)
    for e in range(3):
        neg_col = -(st.edge_dx[e, t][:, None] * dx[None, :])  # (n, cw)
        row = st.edge0[e, t][:, None] + st.edge_dy[e, t][:, None] * dy[None, :]
        out = mask if e == 0 else inside
        np.greater(row[:, :, None], neg_col[:, None, :], out=out)
        if e:
            mask &= inside
    # exact perspective-correct depth of every candidate, (inv0 + inv_dx x) + inv_dy y with
    # (x, y) the offset from the triangle's box origin, as in stamp_fragments
    col = st.inv0[t][:, None] + st.inv_dx[t][:, None] * (st.origin_dx[t][:, None] + dx[None, :])
    row = st.inv_dy[t][:, None] * (st.origin_dy[t][:, None] + dy[None, :])
    depth = np.add(col[:, None, :], row[:, :, None])
    with np.errstate(divide="ignore"):
        np.divide(1.0, depth, out=depth)
    mask &= np.greater_equal(depth, near, out=inside)
    mask &= np.less_equal(depth, far, out=inside)
    keys = pack_keys(depth, st.face[t][:, None, None])  # any depth where not covered
    np.copyto(keys, EMPTY_KEY, where=~mask)
    box_y, box_x = st.box_y[t].astype(np.int64), st.box_x[t].astype(np.int64)
    return [
        (int(box_y[i]), int(box_x[i]), keys[i, : box_h[i], : box_w[i]])
        for i in range(n_t)
        if box_h[i] > 0 and box_w[i] > 0
    ]


def _offsets(cw: int, ch: int, width: int):
    """Pixel offsets of the ``ch x cw`` candidates of a box, row-major: ``dx``, ``dy``
    (float64) and the pixel-index offset ``dy * width + dx`` (int64), each ``(cw * ch,)``.
    Small classes (the many) and big ones up to _CACHED_BIG_OFFSETS are cached."""
    if cw * ch <= _CACHED_OFFSETS:
        return _offsets_cached(cw, ch, width)
    if cw * ch <= _CACHED_BIG_OFFSETS:
        return _offsets_big(cw, ch, width)
    return _offsets_cached.__wrapped__(cw, ch, width)


@functools.lru_cache(maxsize=256)
def _offsets_cached(cw: int, ch: int, width: int):
    dx = np.tile(np.arange(cw, dtype=np.float64), ch)
    dy = np.repeat(np.arange(ch, dtype=np.float64), cw)
    pix = (dy * width + dx).astype(np.int64)
    for a in (dx, dy, pix):
        a.flags.writeable = False
    return dx, dy, pix


_offsets_big = functools.lru_cache(maxsize=32)(_offsets_cached.__wrapped__)
