"""A vectorized NumPy rasterizer with depth peeling.

The pipeline, for all triangles at once (no Python loop over small triangles or pixels; the
loops are over clip planes, size classes, chunks of a size class, layers, and the 16-row
bands of big triangles: those whose pixel box holds at least 4096 pixels, so that a band's
loop step is amortised over up to thousands of pixels):

1. ``world -> eye``; drop degenerate triangles (zero area, repeated or non-finite vertices)
   with one warning that counts them.
2. Cull triangles wholly behind the near plane, beyond the far plane or outside a side plane;
   clip the rest against the near plane and a guard band (Sutherland-Hodgman, one plane at a
   time, each producing 0, 1 or 2 triangles).
3. ``eye -> px``; snap the vertices to a 1/1024 pixel grid, so that edge functions are exact
   integers held in float64 and the top-left fill rule is exact: a pixel centre on an edge
   shared by two triangles belongs to exactly one of them.
4. Small triangles (pixel box below _DENSE_MIN_PIXELS pixels) are sorted by the size class
   of their box; for each class the candidate pixel centres of all its triangles are tested
   against the three edges (top-left rule) as one array, and the covered ones become a list
   of fragments. Big triangles are cut into bands of rows, each band's box narrowed to the
   triangle's extent, and stamped as dense boxes (not-covered entries hold the empty key).
5. Each covered pixel gets its exact perspective-correct depth from its face's eye-space
   plane (``1/depth`` is affine in pixel coordinates), packed with the face index into a
   uint64 key ``(float32 depth bits << 32) | face``; positive float32 bit patterns sort like
   the numbers, so the minimum key is a depth test that also breaks ties by face:
   ``np.minimum.at`` for the fragment lists, one ``np.minimum`` per dense box.
6. Depth peeling: layer 0 is the minimum key per pixel; layer k+1 is the minimum among the
   keys exceeding layer k's at their pixel. The fragments and boxes are generated once.
7. Each layer's keys are unpacked into depth and face, and its normals (the faces'
   camera-facing normals) and positions (pixel ray times depth) filled in.

Triangles are double-sided: back faces are drawn, and every normal is turned to face the
camera.

Threads (see rasterize): the per-triangle set-up (steps 1-3 and the sorting of step 4) and
step 7 run on a pool; steps 4-6 run on the calling thread.
"""

from __future__ import annotations

import functools
import os
import sys
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ._validation import MAX_SIDE, check_int
from .camera import Camera
from .gbuffer import GBuffer
from .meshes import mesh_arrays

__all__ = ["rasterize", "DegenerateTriangleWarning", "GBufferParams"]

#: Sub-pixel resolution of snapped vertex positions (1/1024 px): snapping moves an edge by at
#: most 1/2048 px, so only pixel centres that close to an edge can flip to the neighbour.
_SUBPIXEL = 1024
#: Screen positions are kept within +-_GUARD_PX pixels of the image centre's half size (the
#: guard band). With image sides <= 16384 px every snapped coordinate is below 2^24 in
#: magnitude, edge vectors below 2^25 and every edge-function product and sum below 2^52:
#: exact in float64, which makes the fill rule exact.
_GUARD_PX = 2**13
#: A triangle whose area is below this fraction of its longest edge squared has no
#: well-defined normal (its unit normal would carry errors above ~1e-4 rad) and is degenerate.
_DEGENERATE_RELATIVE_AREA = 1e-12
#: Candidate pixels stamped at once (per size class chunk): bounds the temporary memory to
#: about 40 bytes times this, as long as the small triangles' boxes (below _DENSE_MIN_PIXELS,
#: rounded up to a size class: at most 1.5625 times that) fit in a chunk; a bigger box gets a
#: scratch of its own.
_CHUNK_CANDIDATES = 1 << 17
#: Triangles whose pixel box holds at least this many pixels are stamped as dense boxes, in
#: bands of _DENSE_ROWS rows, and depth-tested with one elementwise minimum per band (others
#: as lists of covered fragments, depth-tested with one scatter-minimum per work unit).
_DENSE_MIN_PIXELS = 4096
_DENSE_ROWS = 16
#: A band of a layer with fewer covered pixels than this fraction gets its normals and
#: positions by a NaN fill and a scatter of the covered pixels.
_SPARSE_FILL = 0.25
#: Layers beyond this are refused (each costs a full-resolution buffer set).
_MAX_LAYERS = 64
#: Worker threads for the set-up and the fills (the machine has 2 cores), and the mesh size
#: below which the set-up is faster on one thread than split in two.
_THREADS = max(1, min(2, os.cpu_count() or 1))
_THREAD_MIN_FACES = 2048
#: Which uint32 half of a uint64 holds the high bits.
_HI = 1 if sys.byteorder == "little" else 0
#: The key of an empty pixel: float32 +inf depth bits and face -1 (0xFFFFFFFF), above every
#: fragment's key (fragments have finite depths, _far_limit), and already the G-buffer's
#: empty values.
_EMPTY_KEY = np.uint64((0x7F800000 << 32) | 0xFFFFFFFF)
assert _DENSE_MIN_PIXELS * 1.5625 <= _CHUNK_CANDIDATES  # small boxes fit in a chunk


def _take(a: np.ndarray, idx: np.ndarray, **kwargs) -> np.ndarray:
    """``a[idx]`` for indices known to be valid (or -1 for the last element).

    ``np.take`` with ``mode="wrap"`` skips the bounds checks of the default ``mode="raise"``,
    which also hold the GIL: measured 3.5x faster on one thread, and it scales on two (fancy
    indexing does neither).
    """
    return np.take(a, idx, mode="wrap", **kwargs)


class DegenerateTriangleWarning(UserWarning):
    """Some triangles were dropped because they have no area or non-finite vertices."""


def _size_classes(n: np.ndarray) -> np.ndarray:
    """Round bounding-box sizes up to classes 1..8, then 4 classes per octave (10, 12, 14, 16, 20...).

    Wastes at most 25% of the stamped candidates per dimension.
    """
    n = np.maximum(n, 1)
    small = n <= 8
    octave = np.floor(np.log2(np.maximum(n - 1, 1))).astype(np.int64)  # 2^octave < n <= 2^(octave+1)
    step = np.maximum(1 << np.maximum(octave - 2, 0), 1)
    rounded = ((n + step - 1) // step) * step
    return np.where(small, n, rounded)


#: The size classes of box sides 1..MAX_SIDE (_size_classes), and each side's class number.
_CLASS_SIZES = np.unique(_size_classes(np.arange(1, MAX_SIDE + 1)))
_CLASS_OF_SIDE = np.searchsorted(_CLASS_SIZES, _size_classes(np.arange(MAX_SIDE + 1)))
assert len(_CLASS_SIZES) <= 256


def _class_key(bw: np.ndarray, bh: np.ndarray) -> np.ndarray:
    """The size class of boxes ``bw x bh`` (int64, at most MAX_SIDE) as one uint16: class of
    the width times 256 plus class of the height."""
    return (_take(_CLASS_OF_SIDE, bw) * 256 + _take(_CLASS_OF_SIDE, bh)).astype(np.uint16)


def _class_order(bw: np.ndarray, bh: np.ndarray):
    """The order that sorts boxes ``bw x bh`` by size class, and the sorted class keys (a
    stable argsort of uint16 keys is a radix sort)."""
    key = _class_key(bw, bh)
    order = np.argsort(key, kind="stable")
    return order, _take(key, order)


def _sort_by_class(st: dict) -> dict:
    """``st`` with its triangles sorted by size class (and the key as ``st["class"]``)."""
    order, key = _class_order(st["bw"], st["bh"])
    out = {name: _take(arr, order) for name, arr in st.items()}
    out["class"] = key
    return out


def _clip(tri: np.ndarray, src: np.ndarray, dist: np.ndarray):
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


def _face_geometry(v):
    """Validity, unit normal, plane offset and camera-facing normal of eye-space triangles.

    ``v`` is the triangles as 9 component arrays ``(ax, ay, az, bx, by, bz, cx, cy, cz)``, each
    ``(F,)`` (structure of arrays: contiguous 1-D work is several times faster than ``(F, 3, 3)``
    axis operations). A face is invalid when a vertex is not finite, its area is below
    ``_DEGENERATE_RELATIVE_AREA`` of its longest edge squared, or its plane passes through the
    eye (seen edge-on, it covers nothing). Returns the validity, the number of degenerate
    faces, the unit normal as 3 component arrays, the plane offset and the camera-facing
    normals ``(F, 3)``.
    """
    ax, ay, az, bx, by, bz, cx, cy, cz = v
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        e1x, e1y, e1z = bx - ax, by - ay, bz - az
        e2x, e2y, e2z = cx - ax, cy - ay, cz - az
        nx = e1y * e2z - e1z * e2y
        ny = e1z * e2x - e1x * e2z
        nz = e1x * e2y - e1y * e2x
        area2 = np.sqrt(nx * nx + ny * ny + nz * nz)
        l1 = e1x * e1x + e1y * e1y + e1z * e1z
        l2 = e2x * e2x + e2y * e2y + e2z * e2z
        l3 = (cx - bx) ** 2 + (cy - by) ** 2 + (cz - bz) ** 2
        longest2 = np.maximum(np.maximum(l1, l2), l3)
        # a non-finite vertex makes area2 or longest2 NaN or inf
        ok = np.isfinite(area2) & np.isfinite(longest2) & (area2 > _DEGENERATE_RELATIVE_AREA * longest2)
        inv = np.where(ok, 1.0 / area2, np.nan)
        nx *= inv
        ny *= inv
        nz *= inv
        offset = nx * ax + ny * ay + nz * az
    good = ok & (offset != 0)
    # facing normal: n . (eye - P) = -offset must be positive
    sign = np.where(offset > 0, -1.0, 1.0)
    facing = np.empty((len(ok), 3))
    for c, comp in enumerate((nx, ny, nz)):
        np.multiply(comp, sign, out=facing[:, c])
    return good, int(len(ok) - np.count_nonzero(ok)), (nx, ny, nz), offset, facing


def _setup_faces(vertices_eye, faces, face_ids, camera: Camera):
    """Per-triangle set-up of the faces ``face_ids`` (one thread's share).

    Returns the share's stamping work units ``(kernel, (st, cw, ch, rows))``, the faces'
    camera-facing normals and the number of degenerate faces.
    """
    vcomp = [np.ascontiguousarray(vertices_eye[:, c]) for c in range(3)]
    fcomp = [_take(np.ascontiguousarray(faces[:, k]), face_ids) for k in range(3)]
    v = [_take(vcomp[c], fcomp[k]) for k in range(3) for c in range(3)]  # ax, ay, az, bx, ...
    good, n_bad, normal, offset, facing = _face_geometry(v)
    planes = _inverse_depth_planes(camera, normal, offset)
    local = np.flatnonzero(good)
    snapped, src = _clip_and_project([_take(c, local) for c in v], local, camera)
    small, big = _stamp_setup(snapped, src, camera, planes, face_ids)
    units = [(_stamp_chunk, u) for u in _units(small)]
    if big is not None:
        units += [(_stamp_dense, u) for u in _units(_sort_by_class(_dense_bands(big, _DENSE_ROWS)))]
    return units, facing, n_bad


def _inverse_depth_planes(camera: Camera, normal, offset: np.ndarray):
    """Per face coefficients ``(a, b, c)``, each ``(F,)``, with ``1/depth = a x + b y + c`` at
    pixel ``(y, x)``.

    From ``n . (dir * depth) = offset`` with ``dir = ((x + 0.5 - W/2) s, -(y + 0.5 - H/2) s, -1)``.
    """
    s = camera.pixel_size
    nx, ny, nz = normal
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        inv_off = 1.0 / offset
        a = nx * s * inv_off
        b = -ny * s * inv_off
        c = (nx * s * (0.5 - camera.width / 2.0) - ny * s * (0.5 - camera.height / 2.0) - nz) * inv_off
    return a, b, c


def _clip_and_project(v, src, camera: Camera):
    """Cull and clip eye-space triangles (9 component arrays); snap them to the pixel grid.

    Returns the snapped pixel-space vertices as 6 component arrays ``(X0, X1, X2, Y0, Y1, Y2)``
    in units of 1/_SUBPIXEL px, and each triangle's index into ``src``'s space.
    """
    ax, ay, az, bx, by, bz, cx, cy, cz = v
    d0, d1, d2 = -az, -bz, -cz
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
    f = camera.focal_px
    S = float(_SUBPIXEL)
    cxp = camera.width / 2.0
    cyp = camera.height / 2.0
    X, Y = [], []
    for x, y, d in ((ax, ay, d0), (bx, by, d1), (cx, cy, d2)):
        x, y, d = x[direct], y[direct], d[direct]
        X.append(np.rint((x / d * f + cxp) * S))
        Y.append(np.rint((-y / d * f + cyp) * S))
    out_src = src[direct]
    if todo.size:
        tri = np.stack([np.stack([c[todo] for c in v[3 * k : 3 * k + 3]], axis=1) for k in range(3)], axis=1)
        tsrc = src[todo]
        planes = [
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
                clipped, csrc = _clip(tri[cut], tsrc[cut], dist[cut])
                tri = np.concatenate([tri[~cut], clipped])
                tsrc = np.concatenate([tsrc[~cut], csrc])
        d = -tri[..., 2]
        px = np.rint((tri[..., 0] / d * f + cxp) * S)
        py = np.rint((-tri[..., 1] / d * f + cyp) * S)
        X = [np.concatenate([X[k], px[:, k]]) for k in range(3)]
        Y = [np.concatenate([Y[k], py[:, k]]) for k in range(3)]
        out_src = np.concatenate([out_src, tsrc])
    return X + Y, out_src


def _stamp_setup(snapped, src, camera: Camera, planes, face_ids):
    """Per-triangle stamping arrays of snapped triangles: ``(small, big)``.

    ``snapped`` is the 6 component arrays ``(X0, X1, X2, Y0, Y1, Y2)`` of _clip_and_project;
    ``src`` indexes ``planes`` and ``face_ids`` (the faces' indices in the caller's mesh).
    Triangles whose pixel box is empty are dropped; those whose box holds at least
    _DENSE_MIN_PIXELS pixels are ``big`` (or None), the others ``small``, sorted by size class
    (see _edges for the arrays).
    """
    W, H = camera.width, camera.height
    S = float(_SUBPIXEL)
    half = S / 2.0
    X0, X1, X2, Y0, Y1, Y2 = snapped
    # orient every triangle so that its interior is on the positive side of all three edges
    area2 = (X1 - X0) * (Y2 - Y0) - (Y1 - Y0) * (X2 - X0)
    flip = area2 < 0
    X1, X2 = np.where(flip, X2, X1), np.where(flip, X1, X2)
    Y1, Y2 = np.where(flip, Y2, Y1), np.where(flip, Y1, Y2)
    # pixel bounding box: pixel x is a candidate when its centre (S x + S/2) is in [Xmin, Xmax]
    x_lo = np.maximum(np.ceil((np.minimum(np.minimum(X0, X1), X2) - half) / S), 0)
    x_hi = np.minimum(np.floor((np.maximum(np.maximum(X0, X1), X2) - half) / S), W - 1)
    y_lo = np.maximum(np.ceil((np.minimum(np.minimum(Y0, Y1), Y2) - half) / S), 0)
    y_hi = np.minimum(np.floor((np.maximum(np.maximum(Y0, Y1), Y2) - half) / S), H - 1)
    bw = (x_hi - x_lo + 1).astype(np.int64)  # <= 0 for an empty box
    bh = (y_hi - y_lo + 1).astype(np.int64)
    live = (area2 != 0) & (bw > 0) & (bh > 0)
    big = live & (bw * bh >= _DENSE_MIN_PIXELS)
    small = np.flatnonzero(live & ~big)
    # sorted before the set-up, so that only its inputs are gathered in class order
    order, key = _class_order(_take(bw, small), _take(bh, small))
    arrays = (X0, X1, X2, Y0, Y1, Y2, x_lo, y_lo, bw, bh, src)
    out_small = _edges(arrays, _take(small, order), planes, face_ids)
    out_small["class"] = key
    big = np.flatnonzero(big)
    out_big = _edges(arrays, big, planes, face_ids, vertices=True) if big.size else None
    return out_small, out_big


def _edges(arrays, idx, planes, face_ids, vertices=False) -> dict:
    """The stamping arrays of the triangles ``idx``, in that order.

    A dict of equal-length arrays: the pixel box (``x_lo``, ``y_lo``, ``bw``, ``bh``), the edge
    functions at its first pixel centre and their per-pixel steps (``E0_e``, ``A_e``, ``B_e``
    for the three edges), ``1/depth`` there and its steps (``inv0``, ``pa``, ``pb``), the face
    index ``gid``, and with ``vertices`` the oriented snapped vertices (``X_k``, ``Y_k``).
    """
    S = float(_SUBPIXEL)
    half = S / 2.0
    X0, X1, X2, Y0, Y1, Y2, x_lo, y_lo, bw, bh, src = (_take(a, idx) for a in arrays)
    X, Y = (X0, X1, X2), (Y0, Y1, Y2)
    # edge functions E(p) = A (px - ax) + B (py - ay) for edges (0,1), (1,2), (2,0), at the
    # bounding box's first pixel centre, plus the top-left bias: an edge is top-left when the
    # interior lies to its right (A > 0) or below a horizontal edge (A == 0, B > 0); a centre
    # exactly on it is inside (E + 1 > 0), on any other edge it is outside (E > 0). All values
    # are integers below 2^50, exact in float64.
    p0x = x_lo * S + half
    p0y = y_lo * S + half
    st = {"x_lo": x_lo, "y_lo": y_lo, "bw": bw, "bh": bh}
    for e, (i, j) in enumerate(((0, 1), (1, 2), (2, 0))):
        a = Y[i] - Y[j]
        b = X[j] - X[i]
        topleft = (a > 0) | ((a == 0) & (b > 0))
        st[f"E0_{e}"] = a * (p0x - X[i]) + b * (p0y - Y[i]) + topleft
        st[f"A_{e}"] = a * S
        st[f"B_{e}"] = b * S
        if vertices:
            st[f"X_{e}"], st[f"Y_{e}"] = X[e], Y[e]
    # 1/depth at the box origin and its steps per pixel (_inverse_depth_planes)
    pa, pb, pc = (_take(c, src) for c in planes)
    st["inv0"] = pa * x_lo + pb * y_lo + pc
    st["pa"], st["pb"] = pa, pb
    st["gid"] = _take(face_ids, src).astype(np.uint32)
    return st


def _dense_bands(st: dict, rows: int) -> dict:
    """Cut the triangles of ``st`` (with their vertices) into bands of ``rows`` rows.

    Each band's box is narrowed to the triangle's extent within the band's rows (a long thin
    triangle has a wide box but narrow bands). Returns the bands as a new stamping dict,
    without the vertices. A band is the same triangle with its box origin moved by
    ``(sx, sy)`` pixels: the edge functions there are the old ones plus ``sx`` column and
    ``sy`` row steps (exact: integer steps of exact integers, all below 2^51). ``1/depth``
    keeps the triangle's origin, with the shift as ``ox``, ``oy``: _stamp_dense evaluates it
    in the fragment kernel's order from the same origin, so both kernels give bitwise the same
    depth (and the same near and far discards).
    """
    S = float(_SUBPIXEL)
    half = S / 2.0
    count = -(-st["bh"] // rows)  # bands per triangle (ceil)
    owner = np.repeat(np.arange(count.size), count)
    k = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)  # band number
    sy = k * rows
    bh = np.minimum(rows, st["bh"][owner] - sy)
    # the closed triangle within the band's pixel-centre rows [Ya, Yb] is a convex polygon
    # whose x extent is reached at a vertex inside the slab or where an edge crosses Ya or Yb
    Ya = (st["y_lo"][owner] + sy) * S + half
    Yb = Ya + (bh - 1) * S
    X = [st[f"X_{e}"][owner] for e in range(3)]
    Y = [st[f"Y_{e}"][owner] for e in range(3)]
    lo = np.full(owner.size, np.inf)
    hi = np.full(owner.size, -np.inf)

    def extend(where, x):
        np.minimum(lo, x, out=lo, where=where)
        np.maximum(hi, x, out=hi, where=where)

    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(3):
            extend((Y[i] >= Ya) & (Y[i] <= Yb), X[i])
            j = (i + 1) % 3
            for Yc in (Ya, Yb):
                crosses = ((Y[i] - Yc) * (Y[j] - Yc) <= 0) & (Y[i] != Y[j])
                extend(crosses, X[i] + (X[j] - X[i]) * ((Yc - Y[i]) / (Y[j] - Y[i])))
        # pixel columns whose centre is in [lo, hi], widened by one pixel for the rounding of
        # the crossings, within the triangle's box
        x_box = st["x_lo"][owner]
        x_lo = np.maximum(np.ceil((lo - half) / S) - 1, x_box)
        x_hi = np.minimum(np.floor((hi - half) / S) + 1, x_box + st["bw"][owner] - 1)
    live = np.flatnonzero(x_hi >= x_lo)  # (every band meets its triangle; kept as a guard)
    owner, sy, bh, x_lo, x_hi = owner[live], sy[live], bh[live], x_lo[live], x_hi[live]
    sx = x_lo - st["x_lo"][owner]
    out = {name: arr[owner] for name, arr in st.items() if name[:2] not in ("X_", "Y_")}
    out["x_lo"] = x_lo
    out["y_lo"] = out["y_lo"] + sy
    out["bw"] = (x_hi - x_lo + 1).astype(np.int64)
    out["bh"] = bh
    out["ox"], out["oy"] = sx, sy.astype(np.float64)
    for e in range(3):
        out[f"E0_{e}"] = out[f"E0_{e}"] + out[f"A_{e}"] * sx + out[f"B_{e}"] * sy
    return out


def _units(st: dict):
    """Work units ``(st, cw, ch, rows)`` of a dict sorted by size class (``st["class"]``): the
    triangles of one class, at most _CHUNK_CANDIDATES candidate pixels per unit, are the slice
    ``rows`` of ``st``'s arrays (views: no gathers per unit)."""
    key = st["class"]
    if key.size == 0:
        return []
    bounds = np.flatnonzero(np.diff(key)) + 1
    starts = [0] + bounds.tolist()
    ends = bounds.tolist() + [key.size]
    units = []
    for s0, s1 in zip(starts, ends):
        iw, ih = divmod(int(key[s0]), 256)
        cwi, chi = int(_CLASS_SIZES[iw]), int(_CLASS_SIZES[ih])
        step = max(1, _CHUNK_CANDIDATES // (cwi * chi))
        for c0 in range(s0, s1, step):
            units.append((st, cwi, chi, slice(c0, min(c0 + step, s1))))
    return units


class _Scratch:
    """Buffers for the fragment arithmetic of one chunk (allocated once per call, reused: no
    page faults in the loop)."""

    def __init__(self, cap: int):
        self.i_local, self.i_rem, self.i_tmp = (np.empty(cap, np.int64) for _ in range(3))
        self.f_acc, self.f_tmp, self.f_tmp2 = (np.empty(cap, np.float64) for _ in range(3))
        self.u_gid = np.empty(cap, np.uint32)
        self.b_ok = np.empty(cap, bool)
        self.b_mask = np.empty(cap, bool)


def _offsets(cwi: int, chi: int, width: int):
    """Pixel offsets of the ``chi x cwi`` candidates of a box, row-major: ``dx``, ``dy``
    (float64) and the pixel-index offset ``dy * width + dx`` (int64), each ``(cwi * chi,)``.
    Small classes (the many) are cached."""
    if cwi * chi <= 1024:
        return _offsets_cached(cwi, chi, width)
    return _offsets_cached.__wrapped__(cwi, chi, width)


@functools.lru_cache(maxsize=256)
def _offsets_cached(cwi: int, chi: int, width: int):
    dx = np.tile(np.arange(cwi, dtype=np.float64), chi)
    dy = np.repeat(np.arange(chi, dtype=np.float64), cwi)
    pix = (dy * width + dx).astype(np.int64)
    for a in (dx, dy, pix):
        a.flags.writeable = False
    return dx, dy, pix


def _far_limit(camera: Camera) -> float:
    """Fragments deeper than this are discarded: the far plane, or the largest float32 (so
    that a stored depth is finite even with ``far = inf``, where a plane seen exactly at its
    horizon has ``1/depth = 0``)."""
    return min(camera.far, float(np.finfo(np.float32).max))


def _stamp_chunk(st: dict, cwi: int, chi: int, t: slice, camera: Camera, sc: _Scratch):
    """Covered fragments ``(pixel int64, key uint64)`` of the triangles ``st[...][t]`` (``t`` a
    slice) of one size class, whose boxes are at most ``cwi x chi``."""
    W = camera.width
    near, far = camera.near, _far_limit(camera)
    per = cwi * chi
    n_t = t.stop - t.start
    lut_x, lut_y, lut_pix = _offsets(cwi, chi, W)
    # inside edge e  <=>  E0 + B dy + A dx > 0  <=>  (E0 + B dy) > -(A dx): one broadcast
    # comparison of a (chi, n) and a (cwi, n) array per edge. Triangles are the last axis, so
    # the inner loops run over the chunk's triangles rather than over a box's few pixels.
    dx = np.arange(cwi, dtype=np.float64)[:, None]
    dy = np.arange(chi, dtype=np.float64)[:, None]
    if per * n_t > sc.b_mask.size:  # one box bigger than a chunk: scratch for it alone
        sc = _Scratch(per * n_t)
    mask = sc.b_mask[: per * n_t].reshape(chi, cwi, n_t)
    inside = sc.b_ok[: per * n_t].reshape(chi, cwi, n_t)
    for e in range(3):
        neg_col = dx * -st[f"A_{e}"][t]  # (cwi, n)
        row = dy * st[f"B_{e}"][t]
        row += st[f"E0_{e}"][t]  # (chi, n)
        if e == 0:  # candidates beyond the (clamped) bounding box are outside
            neg_col[dx >= st["bw"][t]] = np.inf
            row[dy >= st["bh"][t]] = -np.inf
            np.greater(row[:, None, :], neg_col[None, :, :], out=mask)
        else:
            np.greater(row[:, None, :], neg_col[None, :, :], out=inside)
            mask &= inside
    flat = np.flatnonzero(mask)  # 1-D nonzero is far faster than 3-D
    n = flat.size
    if n == 0:
        return None
    # gathers come from this chunk's small per-triangle arrays
    rem = np.floor_divide(flat, n_t, out=sc.i_rem[:n])
    local = np.multiply(rem, n_t, out=sc.i_local[:n])
    np.subtract(flat, local, out=local)
    inv = _take(st["inv0"][t], local, out=sc.f_acc[:n])
    tmp, tmp2 = sc.f_tmp[:n], sc.f_tmp2[:n]
    _take(st["pa"][t], local, out=tmp)
    _take(lut_x, rem, out=tmp2)
    tmp *= tmp2
    inv += tmp
    _take(st["pb"][t], local, out=tmp)
    _take(lut_y, rem, out=tmp2)
    tmp *= tmp2
    inv += tmp
    with np.errstate(divide="ignore"):  # 1/depth = 0 at a plane's horizon: depth inf, discarded
        depth = np.divide(1.0, inv, out=inv)  # exact perspective-correct depth
    base = (st["y_lo"][t] * W + st["x_lo"][t]).astype(np.int64)
    pix = _take(base, local)
    pix += _take(lut_pix, rem, out=sc.i_tmp[:n])
    gid_c = _take(st["gid"][t], local, out=sc.u_gid[:n])
    ok = np.greater_equal(depth, near, out=sc.b_ok[:n])
    ok &= depth <= far
    if not ok.all():
        pix, gid_c, depth = pix[ok], gid_c[ok], depth[ok]
    # key = (float32 depth bits << 32) | face, written as two uint32 halves
    key = np.empty(depth.size, dtype=np.uint64)
    halves = key.view(np.uint32).reshape(-1, 2)
    halves[:, _HI] = depth.astype(np.float32).view(np.uint32)
    halves[:, 1 - _HI] = gid_c
    return pix, key


def _stamp_dense(st: dict, cwi: int, chi: int, t: slice, camera: Camera):
    """Depth-test keys of the bands ``st[...][t]`` (``t`` a slice) of one size class as dense
    boxes.

    Returns ``[(y_lo, x_lo, keys)]``: ``keys`` is the band's ``(bh, bw)`` box of uint64 keys,
    the empty key where a pixel is not covered. For big triangles a box wastes few
    candidates, and the depth test is then one elementwise minimum per box, not a scatter.
    """
    near, far = camera.near, _far_limit(camera)
    n_t = t.stop - t.start
    dx = np.arange(cwi, dtype=np.float64)
    dy = np.arange(chi, dtype=np.float64)
    bw, bh = st["bw"][t], st["bh"][t]
    mask = np.empty((n_t, chi, cwi), bool)
    inside = np.empty((n_t, chi, cwi), bool)
    for e in range(3):
        neg_col = -(st[f"A_{e}"][t][:, None] * dx[None, :])  # (n, cw)
        row = st[f"E0_{e}"][t][:, None] + st[f"B_{e}"][t][:, None] * dy[None, :]
        out = mask if e == 0 else inside
        np.greater(row[:, :, None], neg_col[:, None, :], out=out)
        if e:
            mask &= inside
    # exact perspective-correct depth of every candidate, (inv0 + pa x) + pb y with (x, y) the
    # offset from the triangle's box origin, as in _stamp_chunk
    col = st["inv0"][t][:, None] + st["pa"][t][:, None] * (st["ox"][t][:, None] + dx[None, :])
    row = st["pb"][t][:, None] * (st["oy"][t][:, None] + dy[None, :])
    depth = np.add(col[:, None, :], row[:, :, None])
    with np.errstate(divide="ignore"):
        np.divide(1.0, depth, out=depth)
    mask &= np.greater_equal(depth, near, out=inside)
    mask &= np.less_equal(depth, far, out=inside)
    keys = np.empty((n_t, chi, cwi), dtype=np.uint64)
    halves = keys.view(np.uint32).reshape(n_t, chi, cwi, 2)
    with np.errstate(over="ignore"):  # candidates outside the triangle may have any depth
        halves[..., _HI] = depth.astype(np.float32).view(np.uint32)
    halves[..., 1 - _HI] = st["gid"][t][:, None, None]
    np.copyto(keys, _EMPTY_KEY, where=~mask)
    y_lo, x_lo = st["y_lo"][t].astype(np.int64), st["x_lo"][t].astype(np.int64)
    return [
        (int(y_lo[i]), int(x_lo[i]), keys[i, : bh[i], : bw[i]])
        for i in range(n_t)
        if bh[i] > 0 and bw[i] > 0
    ]


def _stamp_all(units, camera: Camera):
    """Run the stamping work units: the fragment lists ``[(pix, key)]`` and dense boxes
    ``[(y_lo, x_lo, keys)]`` of all triangles."""
    sc = _Scratch(_CHUNK_CANDIDATES)
    frags, boxes = [], []
    for kernel, args in units:
        if kernel is _stamp_dense:
            boxes += _stamp_dense(*args, camera)
        else:
            out = _stamp_chunk(*args, camera, sc)
            if out is not None:
                frags.append(out)
    return frags, boxes


def _peel(frags, boxes, out, dirs, facing32, pool, n_threads: int) -> None:
    """Depth test and depth peeling into ``out = (depth, face, normal, position)``.

    Layer 0 is the minimum key per pixel; layer k+1 is the minimum among the fragments whose
    key exceeds layer k's at their pixel. The keys of a layer go to one of two buffers; while
    the next layer is resolved into the other one here (``ufunc.at`` holds the GIL, so this
    runs on one thread), the pool unpacks the finished layer and fills its normals and
    positions (_fill_layer). The fragment parts are used as they are (no concatenation).
    """
    L, H, W = out[0].shape
    buffers = [np.empty(H * W, dtype=np.uint64) for _ in range(2)]  # (untouched: free)
    n_bands = 2 * n_threads
    bands = [slice(i * H // n_bands, (i + 1) * H // n_bands) for i in range(n_bands)]
    tasks = []
    for k in range(L):
        zkey, prev = buffers[k % 2], buffers[(k + 1) % 2]
        if k >= 2:  # the tasks of layer k - 2 still read this buffer
            _finish(tasks[k - 2])
        zkey.fill(_EMPTY_KEY)
        z2, p2 = zkey.reshape(H, W), prev.reshape(H, W)
        if k:  # the fragments behind layer k - 1
            peeled = []
            for pix, key in frags:
                behind = key > _take(prev, pix)
                if behind.any():
                    peeled.append((pix[behind], key[behind]))
            frags = peeled
        for pix, key in frags:
            np.minimum.at(zkey, pix, key)
        live = []
        for y, x, box in boxes:
            h, w = box.shape
            view = z2[y : y + h, x : x + w]
            if k == 0:
                np.minimum(view, box, out=view)
                live.append((y, x, box))
                continue
            # the keys behind layer k - 1 (a masked np.minimum is many times slower)
            box = np.where(box > p2[y : y + h, x : x + w], box, _EMPTY_KEY)
            if box.min() < _EMPTY_KEY:  # else nothing is left: the box is dropped
                np.minimum(view, box, out=view)
                live.append((y, x, box))
        boxes = live
        layer = tuple(a[k] for a in out)
        args = [(z2, layer, rows, dirs, facing32) for rows in bands]
        tasks.append([(pool.submit(_fill_layer, *a), a) for a in args])
    for group in tasks[-2:]:  # the others were finished above
        _finish(group)


def _finish(tasks) -> None:
    """Wait for ``[(future, args)]`` of _fill_layer; the ones no worker has started yet run
    here (newest first) instead of waiting for a worker."""
    for future, args in reversed(tasks):
        if not future.cancelled() and future.cancel():
            _fill_layer(*args)
    for future, _ in tasks:
        if not future.cancelled():
            future.result()


def _fill_layer(z2: np.ndarray, layer, rows: slice, dirs: np.ndarray, facing32: np.ndarray):
    """Unpack the keys ``z2`` (H, W) of the pixel rows ``rows`` of one layer into the layer's
    ``(depth, face, normal, position)``.

    The keys' halves are strided views: the high half is the float32 depth, the low half the
    face as int32 (the empty key's halves are inf and -1). In a mostly empty layer the normals
    and positions are filled with NaN, then the covered pixels are scattered.
    """
    depth, face, normal, position = (a[rows] for a in layer)
    halves = z2[rows].view(np.uint32)
    face[:] = halves[..., 1 - _HI :: 2].view(np.int32)
    depth[:] = halves[..., _HI::2].view(np.float32)
    covered = face >= 0
    n_covered = np.count_nonzero(covered)
    if n_covered >= _SPARSE_FILL * covered.size:
        _take(facing32, face, axis=0, out=normal)
        # position = direction * depth, so that z_eye = -depth exactly; NaN where empty
        masked = np.where(covered, depth, np.float32(np.nan))
        np.multiply(dirs[rows], masked[..., None], out=position)
        return
    normal.fill(np.nan)
    position.fill(np.nan)
    if n_covered:
        cov = np.flatnonzero(covered)
        normal.reshape(-1, 3)[cov] = _take(facing32, _take(face.ravel(), cov), axis=0)
        position.reshape(-1, 3)[cov] = (
            _take(dirs[rows].reshape(-1, 3), cov, axis=0) * _take(depth.ravel(), cov)[:, None]
        )


def rasterize(mesh, camera: Camera, *, layers: int = 1) -> GBuffer:
    """Rasterize a triangle mesh into a depth-peeled G-buffer.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        World-space triangles; used as given (``mesh.vertices[mesh.faces]``), never processed.
    camera : Camera
        The view; the image is ``camera.shape``.
    layers : int
        Number of depth-peeled layers, 1 to 64. Layer ``k`` holds the ``(k+1)``-th nearest
        surface through each pixel centre.

    Returns
    -------
    GBuffer
        ``depth`` (L, H, W) float32 (``inf`` empty), ``position`` and ``normal`` (L, H, W, 3)
        float32 eye space (NaN empty), ``face`` (L, H, W) int32 (-1 empty).

    Notes
    -----
    Coverage is sampled at pixel centres with a top-left fill rule on vertices snapped to 1/1024
    pixel, so a centre on an edge shared by two triangles is covered exactly once. Depth is not
    interpolated from the snapped vertices but computed exactly (in float64, then stored as
    float32) from the face's eye-space plane, ``1/depth = a x + b y + c``, so it is
    perspective-correct and agrees with a ray cast through the pixel centre to float32
    rounding. (Towards a plane's horizon the terms cancel: the float64 error of ``1/depth`` is
    about 2^-52 (|a x| + |b y| + |c|), which stays below float32 rounding of the depth out to
    depths of about 10^8 times the plane's distance from the eye.) Triangles crossing the near
    plane are clipped; fragments beyond ``far`` (or beyond the largest float32, so that every
    stored depth is finite) are discarded. Degenerate triangles (area below 1e-12 of the
    longest edge squared, or non-finite vertices) are dropped with one
    :class:`DegenerateTriangleWarning`. Coplanar overlapping faces give separate layers,
    ordered by face index.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a ssao_ref.Camera, got {type(camera).__name__}")
    layers = check_int(layers, "layers", minimum=1, maximum=_MAX_LAYERS)
    H, W = camera.shape
    vertices, faces = mesh_arrays(mesh)
    eye_from_world = camera.eye_from_world
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite vertices are dropped below
        vertices_eye = vertices @ eye_from_world[:3, :3].T + eye_from_world[:3, 3]
    n_faces = len(faces)
    # Threads: NumPy releases the GIL in array work, so the per-triangle set-up (big arrays)
    # runs on the pool, each thread with a share of the faces (interleaved; one share for a
    # small mesh). Stamping does many small operations; two threads doing those spend their
    # time handing the GIL back and forth (measured: slower than one), so it runs here. The
    # normals and positions of each finished layer are filled on the pool while the next
    # layer is peeled.
    n_shares = _THREADS if n_faces >= _THREAD_MIN_FACES else 1
    shares = [np.arange(i, n_faces, n_shares) for i in range(n_shares)]
    with ThreadPoolExecutor(_THREADS) as pool:
        setup = lambda ids: _setup_faces(vertices_eye, faces, ids, camera)  # noqa: E731
        parts = list(pool.map(setup, shares))
        frags, boxes = _stamp_all([unit for part in parts for unit in part[0]], camera)
        facing32 = np.empty((n_faces + 1, 3), dtype=np.float32)
        for ids, part in zip(shares, parts):
            facing32[ids] = part[1]
        facing32[-1] = np.nan  # index -1: empty pixels
        n_bad = sum(p[2] for p in parts)
        if n_bad:
            warnings.warn(
                f"rasterize: dropped {n_bad} degenerate triangle(s) of {n_faces} "
                "(zero area, repeated or non-finite vertices)",
                DegenerateTriangleWarning,
                stacklevel=2,
            )
        depth = np.empty((layers, H, W), dtype=np.float32)
        face = np.empty((layers, H, W), dtype=np.int32)
        normal = np.empty((layers, H, W, 3), dtype=np.float32)
        position = np.empty((layers, H, W, 3), dtype=np.float32)
        dirs = camera.pixel_directions_eye(np.float32, writeable=False)
        _peel(frags, boxes, (depth, face, normal, position), dirs, facing32, pool, _THREADS)
    return GBuffer(depth=depth, position=position, normal=normal, face=face, camera=camera)


# ----------------------------------------------------------------------------- render stage
@dataclass(frozen=True)
class GBufferParams:
    """Parameters of the ``gbuffer`` stage.

    layers : int    # [1, 64] depth-peeled layers
    guard_band : int  # [0, ~] pixels added on each side (enlarged frustum, Bavoil & Sainz 2009)
    """

    layers: int = 1
    guard_band: int = 0

    def __post_init__(self):
        check_int(self.layers, "layers", minimum=1, maximum=_MAX_LAYERS)
        check_int(self.guard_band, "guard_band", minimum=0)
