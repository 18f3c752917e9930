"""Rasterizer set-up: face planes, and the per-triangle arrays that the stamping kernels read.

Private to the rasterizer (:mod:`ssao_ref.raster.rasterizer`): imported by it only.

- :func:`face_planes`: each eye-space face's validity, unit normal, plane offset and
  camera-facing normal (step 1 of the pipeline in :mod:`ssao_ref.raster.rasterizer`).
- :func:`inverse_depth_planes`: ``1/depth`` as an affine function of the pixel coordinates.
- :func:`triangle_setup` (step 4): the snapped triangles' pixel boxes, edge functions and
  ``1/depth`` at the box origin, as a :class:`Stamps`, split into small triangles (sorted by
  the size class of their box) and big ones; :func:`dense_bands` cuts the big ones into bands
  of rows; :func:`work_units` splits a class-sorted :class:`Stamps` into chunks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._validation import MAX_SIDE
from ..scene.camera import Camera
from ._common import SUBPIXEL, take

__all__ = [
    "FacePlanes",
    "Stamps",
    "face_planes",
    "inverse_depth_planes",
    "triangle_setup",
    "dense_bands",
    "sort_by_class",
    "merge_sorted",
    "coarsen_classes",
    "work_units",
]

#: SUBPIXEL as a shift: snapped coordinates are int32, ``c >> _SUBPIXEL_BITS`` is
#: ``floor(c / SUBPIXEL)``.
_SUBPIXEL_BITS = SUBPIXEL.bit_length() - 1
assert SUBPIXEL == 1 << _SUBPIXEL_BITS

#: A triangle whose area is below this fraction of its longest edge squared has no
#: well-defined normal (its unit normal would carry errors above ~1e-4 rad) and is degenerate.
_DEGENERATE_RELATIVE_AREA = 1e-12


# ----------------------------------------------------------------------------- face planes
class FacePlanes(NamedTuple):
    """The planes of eye-space faces (``F`` of them), from :func:`face_planes`."""

    good: np.ndarray  # (F,) bool: the face can be drawn
    n_degenerate: int  # faces without a well-defined normal (area or non-finite vertices)
    normal_eye: tuple  # 3 (F,) float64: the unit normal's components (NaN if degenerate)
    offset: np.ndarray  # (F,) float64: n . p for every point p of the plane
    facing_eye: np.ndarray  # (F, 3) float64: the normal turned to face the camera


def face_planes(tri_eye) -> FacePlanes:
    """Validity, unit normal, plane offset and camera-facing normal of eye-space triangles.

    ``tri_eye`` is the triangles as 9 component arrays ``(ax, ay, az, bx, by, bz, cx, cy,
    cz)``, each ``(F,)`` (structure of arrays: contiguous 1-D work is several times faster
    than ``(F, 3, 3)`` axis operations). A face is invalid when a vertex is not finite, its
    area is below ``_DEGENERATE_RELATIVE_AREA`` of its longest edge squared, or its plane
    passes through the eye (seen edge-on, it covers nothing).
    """
    ax, ay, az, bx, by, bz, cx, cy, cz = tri_eye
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
    return FacePlanes(good, int(len(ok) - np.count_nonzero(ok)), (nx, ny, nz), offset, facing)


def inverse_depth_planes(camera: Camera, normal_eye, offset: np.ndarray):
    """Per face coefficients ``(a, b, c)``, each ``(F,)``, with ``1/depth = a x + b y + c`` at
    pixel ``(y, x)``.

    From ``n . (dir * depth) = offset`` with ``dir`` the pixel-centre direction of
    :meth:`Camera.pixel_directions_eye`, ``((x + 0.5 - W/2) s, -(y + 0.5 - H/2) s, -1)``, whose
    affine form in ``(x, y)`` is what is needed here.
    """
    s = camera.pixel_size
    nx, ny, nz = normal_eye
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        inv_off = 1.0 / offset
        a = nx * s * inv_off
        b = -ny * s * inv_off
        c = (nx * s * (0.5 - camera.width / 2.0) - ny * s * (0.5 - camera.height / 2.0) - nz) * inv_off
    return a, b, c


# ----------------------------------------------------------------------------- stamping arrays
@dataclass(frozen=True)
class Stamps:
    """The stamping arrays of ``n`` triangles (or bands of triangles), one column each.

    The pixel box is the candidate pixels ``box_x <= x < box_x + box_w``,
    ``box_y <= y < box_y + box_h``. Edge ``e`` (of ``(0, 1)``, ``(1, 2)``, ``(2, 0)``) has the
    edge function ``edge0[e] + edge_dx[e] dx + edge_dy[e] dy`` at the box's pixel
    ``(box_y + dy, box_x + dx)``, in units of (1/SUBPIXEL px)^2, top-left bias included: the
    pixel is covered when all three are > 0. ``1/depth`` there is
    ``(inv0 + inv_dx (origin_dx + dx)) + inv_dy (origin_dy + dy)``: from the triangle's own box
    origin, which a band moves away from.
    """

    box_x: np.ndarray  # (n,) float64 px: first column of the box
    box_y: np.ndarray  # (n,) float64 px: first row
    box_w: np.ndarray  # (n,) int64 px: columns (> 0)
    box_h: np.ndarray  # (n,) int64 px: rows (> 0)
    edge0: np.ndarray  # (3, n) float64: edge functions at the first pixel centre (exact integers)
    edge_dx: np.ndarray  # (3, n) float64: their step per column
    edge_dy: np.ndarray  # (3, n) float64: their step per row
    inv0: np.ndarray  # (n,) float64: 1/depth at the triangle's box origin
    inv_dx: np.ndarray  # (n,) float64: its step per column
    inv_dy: np.ndarray  # (n,) float64: its step per row
    face: np.ndarray  # (n,) uint32: the face's index in the caller's mesh
    size_class: np.ndarray | None = None  # (n,) uint16: class_key of the box, when sorted
    origin_dx: np.ndarray | None = None  # (n,) float64 px: box origin minus the triangle's
    origin_dy: np.ndarray | None = None  # (n,) float64 px
    x_subpx: np.ndarray | None = None  # (3, n) float64: the oriented snapped vertices, for
    y_subpx: np.ndarray | None = None  # (3, n)           dense_bands

    def take(self, idx: np.ndarray) -> Stamps:
        """The stamping arrays of the triangles ``idx``, in that order."""
        return Stamps(**{
            f.name: None if (a := getattr(self, f.name)) is None else take(a, idx, axis=-1)
            for f in dataclasses.fields(self)
        })


def triangle_setup(x_subpx, y_subpx, src, camera: Camera, planes, face_ids, dense_min_pixels):
    """The stamping arrays of snapped triangles: ``(small, big)``, two :class:`Stamps`.

    ``x_subpx``, ``y_subpx`` are the 3 vertices' snapped coordinates (int32) from
    :func:`~ssao_ref.raster._clip.clip_and_snap`; ``src`` indexes ``planes``, the faces'
    ``(normal_eye, offset)`` (:func:`face_planes`), and ``face_ids`` (their indices in the
    caller's mesh). The :func:`inverse_depth_planes` are computed for the triangles that are
    set up only (at 320x240, 1 in 8 of the benchmark scene's).
    Triangles whose pixel box is empty are dropped; those whose box holds at least
    ``dense_min_pixels`` pixels are ``big`` (with their vertices, or None if there are none),
    the others ``small``, sorted by size class.
    """
    W, H = camera.width, camera.height
    x0, x1, x2 = x_subpx
    y0, y1, y2 = y_subpx
    # pixel bounding box: pixel x is a candidate when its centre (S x + S/2) is in [xmin, xmax]
    # (the minimum and maximum of the three vertices, in whatever order they come):
    # ceil((xmin - S/2) / S) <= x <= floor((xmax - S/2) / S), in int32 (exact; S = SUBPIXEL)
    box_x = _first_centre(np.minimum(np.minimum(x0, x1), x2), 0)
    x_hi = _last_centre(np.maximum(np.maximum(x0, x1), x2), W - 1)
    box_y = _first_centre(np.minimum(np.minimum(y0, y1), y2), 0)
    y_hi = _last_centre(np.maximum(np.maximum(y0, y1), y2), H - 1)
    # only the triangles whose box holds a pixel centre go on (at 320x240, 1 in 8 of the
    # benchmark scene's: most triangles fall between the centres), in float64 (box sides
    # int64) from here on
    boxed = np.flatnonzero((x_hi >= box_x) & (y_hi >= box_y))
    box_w = take(x_hi, boxed) - take(box_x, boxed) + 1
    box_h = take(y_hi, boxed) - take(box_y, boxed) + 1
    box_w, box_h = box_w.astype(np.int64), box_h.astype(np.int64)
    x0, x1, x2, y0, y1, y2, box_x, box_y = (
        take(a, boxed).astype(np.float64) for a in (x0, x1, x2, y0, y1, y2, box_x, box_y))
    src = take(src, boxed)
    # orient every triangle so that its interior is on the positive side of all three edges
    area2 = (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)
    flip = area2 < 0
    x1, x2 = np.where(flip, x2, x1), np.where(flip, x1, x2)
    y1, y2 = np.where(flip, y2, y1), np.where(flip, y1, y2)
    live = area2 != 0
    big = live & (box_w * box_h >= dense_min_pixels)
    small = np.flatnonzero(live & ~big)
    # sorted before the set-up, so that only its inputs are gathered in class order
    order, key = _class_order(take(box_w, small), take(box_h, small))
    arrays = (x0, x1, x2, y0, y1, y2, box_x, box_y, box_w, box_h, src)
    out_small = _edge_setup(arrays, take(small, order), camera, planes, face_ids)
    out_small = dataclasses.replace(out_small, size_class=key)
    big = np.flatnonzero(big)
    out_big = (_edge_setup(arrays, big, camera, planes, face_ids, vertices=True) if big.size
               else None)
    return out_small, out_big


def _first_centre(lo_subpx: np.ndarray, first: int) -> np.ndarray:
    """``max(ceil((lo - S/2) / S), first)`` of int32 snapped coordinates (in place)."""
    lo_subpx += SUBPIXEL // 2 - 1  # ceil(a / S) = floor((a + S - 1) / S)
    lo_subpx >>= _SUBPIXEL_BITS
    return np.maximum(lo_subpx, first, out=lo_subpx)


def _last_centre(hi_subpx: np.ndarray, last: int) -> np.ndarray:
    """``min(floor((hi - S/2) / S), last)`` of int32 snapped coordinates (in place)."""
    hi_subpx -= SUBPIXEL // 2
    hi_subpx >>= _SUBPIXEL_BITS
    return np.minimum(hi_subpx, last, out=hi_subpx)


def _edge_setup(arrays, idx, camera: Camera, planes, face_ids, vertices=False) -> Stamps:
    """The :class:`Stamps` of the triangles ``idx`` of ``arrays`` (from triangle_setup), in
    that order; with ``vertices``, their oriented snapped vertices too."""
    S = float(SUBPIXEL)
    half = S / 2.0
    x0, x1, x2, y0, y1, y2, box_x, box_y, box_w, box_h, src = (take(a, idx) for a in arrays)
    xs, ys = (x0, x1, x2), (y0, y1, y2)
    # edge functions E(p) = A (px - ax) + B (py - ay) for edges (0,1), (1,2), (2,0), at the
    # bounding box's first pixel centre, plus the top-left bias: an edge is top-left when the
    # interior lies to its right (A > 0) or below a horizontal edge (A == 0, B > 0); a centre
    # exactly on it is inside (E + 1 > 0), on any other edge it is outside (E > 0). All values
    # are integers below 2^50, exact in float64.
    p0x = box_x * S + half
    p0y = box_y * S + half
    n = idx.size
    edge0, edge_dx, edge_dy = (np.empty((3, n)) for _ in range(3))
    for e, (i, j) in enumerate(((0, 1), (1, 2), (2, 0))):
        a = ys[i] - ys[j]
        b = xs[j] - xs[i]
        topleft = (a > 0) | ((a == 0) & (b > 0))
        np.add(a * (p0x - xs[i]) + b * (p0y - ys[i]), topleft, out=edge0[e])
        np.multiply(a, S, out=edge_dx[e])
        np.multiply(b, S, out=edge_dy[e])
    # 1/depth at the box origin and its steps per pixel
    normal_eye, offset = planes
    pa, pb, pc = inverse_depth_planes(camera, [take(c, src) for c in normal_eye], take(offset, src))
    return Stamps(
        box_x=box_x, box_y=box_y, box_w=box_w, box_h=box_h,
        edge0=edge0, edge_dx=edge_dx, edge_dy=edge_dy,
        inv0=pa * box_x + pb * box_y + pc, inv_dx=pa, inv_dy=pb,
        face=take(face_ids, src).astype(np.uint32),
        x_subpx=np.stack(xs) if vertices else None,
        y_subpx=np.stack(ys) if vertices else None,
    )


def dense_bands(st: Stamps, rows: int) -> Stamps:
    """Cut the triangles of ``st`` (with their vertices) into bands of ``rows`` rows.

    Each band's box is narrowed to the triangle's extent within the band's rows (a long thin
    triangle has a wide box but narrow bands). Returns the bands, without the vertices. A band
    is the same triangle with its box origin moved by ``(sx, sy)`` pixels: the edge functions
    there are the old ones plus ``sx`` column and ``sy`` row steps (exact: integer steps of
    exact integers, all below 2^51). ``1/depth`` keeps the triangle's origin, with the shift
    as ``origin_dx``, ``origin_dy``: the dense kernel evaluates it in the fragment kernel's
    order from the same origin, so both kernels give bitwise the same depth (and the same near
    and far discards).
    """
    S = float(SUBPIXEL)
    half = S / 2.0
    count = -(-st.box_h // rows)  # bands per triangle (ceil)
    owner = np.repeat(np.arange(count.size), count)
    k = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)  # band number
    sy = k * rows
    box_h = np.minimum(rows, st.box_h[owner] - sy)
    # the closed triangle within the band's pixel-centre rows [ya, yb] is a convex polygon
    # whose x extent is reached at a vertex inside the slab or where an edge crosses ya or yb
    ya = (st.box_y[owner] + sy) * S + half
    yb = ya + (box_h - 1) * S
    xs = [st.x_subpx[e][owner] for e in range(3)]
    ys = [st.y_subpx[e][owner] for e in range(3)]
    lo = np.full(owner.size, np.inf)
    hi = np.full(owner.size, -np.inf)

    def extend(where, x):
        np.minimum(lo, x, out=lo, where=where)
        np.maximum(hi, x, out=hi, where=where)

    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(3):
            extend((ys[i] >= ya) & (ys[i] <= yb), xs[i])
            j = (i + 1) % 3
            for yc in (ya, yb):
                crosses = ((ys[i] - yc) * (ys[j] - yc) <= 0) & (ys[i] != ys[j])
                extend(crosses, xs[i] + (xs[j] - xs[i]) * ((yc - ys[i]) / (ys[j] - ys[i])))
        # pixel columns whose centre is in [lo, hi], widened by one pixel for the rounding of
        # the crossings, within the triangle's box
        x_box = st.box_x[owner]
        box_x = np.maximum(np.ceil((lo - half) / S) - 1, x_box)
        x_hi = np.minimum(np.floor((hi - half) / S) + 1, x_box + st.box_w[owner] - 1)
    live = np.flatnonzero(x_hi >= box_x)  # (every band meets its triangle; kept as a guard)
    owner, sy, box_h, box_x, x_hi = owner[live], sy[live], box_h[live], box_x[live], x_hi[live]
    sx = box_x - st.box_x[owner]
    edge_dx, edge_dy = st.edge_dx[:, owner], st.edge_dy[:, owner]
    return Stamps(
        box_x=box_x,
        box_y=st.box_y[owner] + sy,
        box_w=(x_hi - box_x + 1).astype(np.int64),
        box_h=box_h,
        edge0=st.edge0[:, owner] + edge_dx * sx + edge_dy * sy,
        edge_dx=edge_dx,
        edge_dy=edge_dy,
        inv0=st.inv0[owner],
        inv_dx=st.inv_dx[owner],
        inv_dy=st.inv_dy[owner],
        face=st.face[owner],
        origin_dx=sx,
        origin_dy=sy.astype(np.float64),
    )


# ----------------------------------------------------------------------------- size classes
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


def _class_order(box_w: np.ndarray, box_h: np.ndarray):
    """The order that sorts boxes ``box_w x box_h`` (int64, at most MAX_SIDE) by size class,
    and the sorted class keys: class of the width times 256 plus class of the height, as
    uint16 (a stable argsort of uint16 keys is a radix sort)."""
    key = (take(_CLASS_OF_SIDE, box_w) * 256 + take(_CLASS_OF_SIDE, box_h)).astype(np.uint16)
    order = np.argsort(key, kind="stable")
    return order, take(key, order)


def sort_by_class(st: Stamps) -> Stamps:
    """``st`` sorted by the size class of its boxes (with the classes as ``size_class``)."""
    order, key = _class_order(st.box_w, st.box_h)
    return dataclasses.replace(st.take(order), size_class=key)


def merge_sorted(parts: list, merge_candidates: int = 0) -> Stamps | None:
    """One :class:`Stamps` sorted by size class from several sorted ones (None if none).

    The work units of the merged arrays hold as many triangles as the chunk allows, instead
    of one short unit per class and part: with the set-up split over two threads, stamping
    the parts' units as they were cost 1.6x the merged ones (half resolution of the
    benchmark scene, 181 against 104 units). With ``merge_candidates > 0`` sparse classes
    are also stamped with a larger box (:func:`coarsen_classes`).
    """
    parts = [p for p in parts if p is not None and p.face.size]
    if not parts:
        return None
    if len(parts) == 1 and not merge_candidates:
        return parts[0]
    joined = parts[0] if len(parts) == 1 else Stamps(**{
        f.name: None if getattr(parts[0], f.name) is None
        else np.concatenate([getattr(p, f.name) for p in parts], axis=-1)
        for f in dataclasses.fields(Stamps)
    })
    key = coarsen_classes(joined.size_class, merge_candidates)
    order = np.argsort(key, kind="stable")  # uint16 keys: a radix sort
    return dataclasses.replace(joined.take(order), size_class=take(key, order))


def coarsen_classes(key: np.ndarray, merge_candidates: int) -> np.ndarray:
    """Size-class keys with sparse classes moved into larger ones (a copy; ``key`` itself if
    nothing moves).

    A work unit costs a fixed overhead (~50 us of NumPy calls on the reference machine) plus
    ~8 ns per candidate pixel. A class of ``n`` triangles is moved into the smallest kept
    class whose boxes contain its boxes (both sides at least as large) when that adds fewer
    than ``merge_candidates`` candidates (``n`` times the difference of the box areas):
    classes are visited from the largest box down, so a class is only ever moved into one
    that stays. The fragment kernel masks every candidate beyond a triangle's own box and
    the box kernel cuts its keys to the band's own box, so the class a triangle or band is
    stamped with never changes its fragments or keys. Half resolution of the
    benchmark scene: 104 classes become 21, stamping 7.9 -> 4.3 ms (model; see
    ``RasterTuning.merge_candidates``).
    """
    if key.size == 0 or merge_candidates <= 0:
        return key
    classes, counts = np.unique(key, return_counts=True)
    iw, ih = np.divmod(classes.astype(np.int64), 256)
    cw, ch = _CLASS_SIZES[iw].tolist(), _CLASS_SIZES[ih].tolist()
    n = counts.tolist()
    area = [w * h for w, h in zip(cw, ch)]
    target = list(range(len(classes)))
    kept: list[int] = []
    for a in sorted(range(len(classes)), key=lambda i: (-area[i], i)):
        best = -1
        for b in kept:
            if cw[b] >= cw[a] and ch[b] >= ch[a] and (best < 0 or area[b] < area[best]):
                best = b
        if best >= 0 and n[a] * (area[best] - area[a]) < merge_candidates:
            target[a] = best
        else:
            kept.append(a)
    if target == list(range(len(classes))):
        return key
    new_class = classes[np.asarray(target)]
    return take(new_class, np.searchsorted(classes, key)).astype(np.uint16)


def work_units(st: Stamps, chunk_candidates: int) -> list:
    """Work units ``(st, cw, ch, rows)`` of a :class:`Stamps` sorted by size class: the
    triangles of one class, whose boxes are at most ``cw x ch``, at most ``chunk_candidates``
    candidate pixels per unit (but at least one triangle), are the slice ``rows`` of ``st``'s
    arrays (views: no gathers per unit)."""
    key = st.size_class
    if key.size == 0:
        return []
    bounds = np.flatnonzero(np.diff(key)) + 1
    starts = [0] + bounds.tolist()
    ends = bounds.tolist() + [key.size]
    units = []
    for s0, s1 in zip(starts, ends):
        iw, ih = divmod(int(key[s0]), 256)
        cw, ch = int(_CLASS_SIZES[iw]), int(_CLASS_SIZES[ih])
        step = max(1, chunk_candidates // (cw * ch))
        for c0 in range(s0, s1, step):
            units.append((st, cw, ch, slice(c0, min(c0 + step, s1))))
    return units
