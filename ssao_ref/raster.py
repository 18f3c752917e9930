"""A vectorized NumPy rasterizer with depth peeling.

The pipeline, for all triangles at once (no Python loop over small triangles or pixels; the
loops are over clip planes, size classes, chunks of a size class, layers, and the bands of
rows of big triangles):

1. ``world -> eye``; drop degenerate triangles (zero area, repeated or non-finite vertices)
   with one warning that counts them (:mod:`~ssao_ref._raster_setup`, ``face_planes``).
2. Clip (:mod:`~ssao_ref._raster_clip`): cull triangles wholly behind the near plane, beyond
   the far plane or outside a side plane; clip the rest against the near plane and a guard
   band (Sutherland-Hodgman, one plane at a time, each producing 0, 1 or 2 triangles).
3. ``eye -> px``; snap the vertices to a 1/1024 pixel grid, so that edge functions are exact
   integers held in float64 and the top-left fill rule is exact: a pixel centre on an edge
   shared by two triangles belongs to exactly one of them.
4. Set-up and stamp (:mod:`~ssao_ref._raster_setup`, :mod:`~ssao_ref._raster_stamp`): small
   triangles (pixel box below ``RasterTuning.dense_min_pixels``) are sorted by the size class
   of their box; for each class the candidate pixel centres of all its triangles are tested
   against the three edges (top-left rule) as one array, and the covered ones become a list
   of fragments. Big triangles are cut into bands of rows, each band's box narrowed to the
   triangle's extent, and stamped as dense boxes (not-covered entries hold the empty key).
5. Each covered pixel gets its exact perspective-correct depth from its face's eye-space
   plane (``1/depth`` is affine in pixel coordinates), packed with the face index into a
   uint64 key ``(float32 depth bits << 32) | face``; positive float32 bit patterns sort like
   the numbers, so the minimum key is a depth test that also breaks ties by face:
   ``np.minimum.at`` for the fragment lists, one ``np.minimum`` per dense box.
6. Peel (:mod:`~ssao_ref._raster_peel`): layer 0 is the minimum key per pixel; layer k+1 is
   the minimum among the keys exceeding layer k's at their pixel. The fragments and boxes are
   generated once.
7. Fill: each layer's keys are unpacked into depth and face, and its normals (the faces'
   camera-facing normals) and positions (pixel ray times depth) filled in.

Triangles are double-sided: back faces are drawn, and every normal is turned to face the
camera.

Threads (see rasterize): the per-triangle set-up (steps 1-4 up to the stamping) and step 7
run on a pool; steps 4-6 run on the calling thread. Which kernel, band height, chunk size,
fill and thread count are used is :class:`RasterTuning`'s choice; the output never depends
on it.
"""

from __future__ import annotations

import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import _raster_clip, _raster_peel, _raster_setup, _raster_stamp
from ._raster_common import take
from ._validation import check_int, check_real
from .camera import Camera
from .gbuffer import GBuffer
from .meshes import mesh_arrays

__all__ = ["rasterize", "RasterTuning", "DegenerateTriangleWarning", "GBufferParams"]

#: Layers beyond this are refused (each costs a full-resolution buffer set).
_MAX_LAYERS = 64
#: Worker threads by default: the machine the defaults were measured on has 2 cores, and
#: stamping does not scale beyond one thread anyway (see rasterize).
_DEFAULT_THREADS = max(1, min(2, os.cpu_count() or 1))


@dataclass(frozen=True)
class RasterTuning:
    """Internal choices of :func:`rasterize` that trade speed and memory, never the output.

    Every setting gives bitwise the same G-buffer (the tests run each path on the same
    inputs and compare); the defaults are the fastest measured on a 2-core machine.

    Parameters
    ----------
    dense_min_pixels : int
        Triangles whose pixel box holds at least this many pixels are stamped as dense boxes,
        in bands of ``dense_rows`` rows, and depth-tested with one elementwise minimum per
        band; the others as lists of covered fragments, depth-tested with one scatter-minimum
        per work unit. 4096: a band's loop step is amortised over up to thousands of pixels.
    dense_rows : int
        Rows per band of a big triangle (each band's box is narrowed to the triangle's extent
        in its rows, so a long thin triangle wastes few candidates).
    chunk_candidates : int
        Candidate pixels stamped at once per work unit of the fragment kernel: bounds the
        temporary memory to about 40 bytes times this, as long as the small triangles' boxes
        (below ``dense_min_pixels``, rounded up to a size class: at most 1.5625 times that)
        fit in a chunk; a bigger box gets a scratch of its own.
    sparse_fill : float
        A band of a layer with fewer covered pixels than this fraction gets its normals and
        positions by a NaN fill and a scatter of the covered pixels (else by a gather of all).
    threads : int
        Worker threads for the set-up and the fills: ``min(2, os.cpu_count())`` by default
        (stamping and peeling run on the calling thread: NumPy's many small calls there hand
        the GIL back and forth, measured slower on two threads than on one).
    thread_min_faces : int
        Meshes with fewer faces are set up on one thread (faster than splitting in two).

    Examples
    --------
    >>> import trimesh
    >>> from ssao_ref import Camera, rasterize
    >>> from ssao_ref.raster import RasterTuning
    >>> box, cam = trimesh.creation.box(), Camera(32, 24, eye=(1, 1, 3), target=(0, 0, 0))
    >>> a = rasterize(box, cam, layers=2)
    >>> b = rasterize(box, cam, layers=2, tuning=RasterTuning(dense_min_pixels=1, threads=1))
    >>> bool((a.depth == b.depth).all() and (a.face == b.face).all())
    True
    """

    dense_min_pixels: int = 4096  # [1, ~] px: pixel box size from which a triangle is dense
    dense_rows: int = 16  # [1, ~] px: rows per band of a dense triangle
    chunk_candidates: int = 1 << 17  # [1, ~]: candidate pixels per fragment work unit
    sparse_fill: float = 0.25  # [0, ~]: covered fraction below which a band is filled sparsely
    threads: int = _DEFAULT_THREADS  # [1, ~]: worker threads
    thread_min_faces: int = 2048  # [0, ~]: faces from which the set-up is split over threads

    def __post_init__(self):
        check_int(self.dense_min_pixels, "dense_min_pixels", minimum=1)
        check_int(self.dense_rows, "dense_rows", minimum=1)
        check_int(self.chunk_candidates, "chunk_candidates", minimum=1)
        check_real(self.sparse_fill, "sparse_fill", nonnegative=True)
        check_int(self.threads, "threads", minimum=1)
        check_int(self.thread_min_faces, "thread_min_faces", minimum=0)


# the default's small boxes fit in a chunk (see chunk_candidates)
assert RasterTuning.dense_min_pixels * 1.5625 <= RasterTuning.chunk_candidates


class DegenerateTriangleWarning(UserWarning):
    """Some triangles were dropped because they have no area or non-finite vertices."""


def rasterize(mesh, camera: Camera, *, layers: int = 1, tuning: RasterTuning | None = None) -> GBuffer:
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
    tuning : RasterTuning, optional
        Internal speed and memory choices (kernels, bands, chunks, threads); the output does
        not depend on them. Default ``RasterTuning()``.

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
    if tuning is None:
        tuning = RasterTuning()
    elif not isinstance(tuning, RasterTuning):
        raise ValueError(f"tuning must be a RasterTuning or None, got {type(tuning).__name__}")
    H, W = camera.shape
    vertices_world, faces = mesh_arrays(mesh)
    eye_from_world = camera.eye_from_world
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite vertices are dropped below
        vertices_eye = vertices_world @ eye_from_world[:3, :3].T + eye_from_world[:3, 3]
    n_faces = len(faces)
    # Threads: NumPy releases the GIL in array work, so the per-triangle set-up (big arrays)
    # runs on the pool, each thread with a share of the faces (interleaved; one share for a
    # small mesh). Stamping does many small operations; two threads doing those spend their
    # time handing the GIL back and forth (measured: slower than one), so it runs here. The
    # normals and positions of each finished layer are filled on the pool while the next
    # layer is peeled.
    n_shares = tuning.threads if n_faces >= tuning.thread_min_faces else 1
    shares = [np.arange(i, n_faces, n_shares) for i in range(n_shares)]
    with ThreadPoolExecutor(tuning.threads) as pool:
        # 1-4: face planes, clip, snap, triangle set-up (each share on the pool)
        set_up = lambda ids: _set_up(vertices_eye, faces, ids, camera, tuning)  # noqa: E731
        parts = list(pool.map(set_up, shares))
        # 4-5: stamp the fragment lists and dense boxes of keys (on this thread), the shares'
        # triangles merged into one list per kernel (fewer, fuller work units)
        units = [
            _raster_setup.work_units(st, tuning.chunk_candidates) if st is not None else []
            for st in (_raster_setup.merge_sorted([part.small for part in parts]),
                       _raster_setup.merge_sorted([part.bands for part in parts]))
        ]
        frags, boxes = _raster_stamp.stamp(*units, camera, tuning.chunk_candidates)
        facing32 = np.empty((n_faces + 1, 3), dtype=np.float32)
        for ids, part in zip(shares, parts):
            facing32[ids] = part.facing_eye
        facing32[-1] = np.nan  # index -1: empty pixels
        n_bad = sum(part.n_degenerate for part in parts)
        if n_bad:
            warnings.warn(
                f"rasterize: dropped {n_bad} degenerate triangle(s) of {n_faces} "
                "(zero area, repeated or non-finite vertices)",
                DegenerateTriangleWarning,
                stacklevel=2,
            )
        # 6-7: depth test and peeling (on this thread); the fill of each layer (on the pool)
        depth = np.empty((layers, H, W), dtype=np.float32)
        face = np.empty((layers, H, W), dtype=np.int32)
        normal = np.empty((layers, H, W, 3), dtype=np.float32)
        position = np.empty((layers, H, W, 3), dtype=np.float32)
        dirs_eye = camera.pixel_directions_eye(np.float32, writeable=False)
        _raster_peel.peel(
            frags, boxes, (depth, face, normal, position), dirs_eye, facing32, pool,
            tuning.threads, tuning.sparse_fill,
        )
    return GBuffer(depth=depth, position=position, normal=normal, face=face, camera=camera)


@dataclass(frozen=True)
class _SetUp:
    """One thread's share of the set-up: its stamping arrays and its faces' normals."""

    small: _raster_setup.Stamps  # small triangles, sorted by size class (fragment kernel)
    bands: _raster_setup.Stamps | None  # bands of big triangles, sorted (dense-box kernel)
    facing_eye: np.ndarray  # (F, 3) float64: the share's camera-facing normals
    n_degenerate: int


def _set_up(vertices_eye, faces, face_ids, camera: Camera, tuning: RasterTuning) -> _SetUp:
    """Steps 1-4 for the faces ``face_ids``: planes, clip, snap, and the stamping set-up."""
    vertices_soa = [np.ascontiguousarray(vertices_eye[:, c]) for c in range(3)]
    corners = [take(np.ascontiguousarray(faces[:, k]), face_ids) for k in range(3)]
    tri_eye = [take(vertices_soa[c], corners[k]) for k in range(3) for c in range(3)]  # ax, ay, ...
    planes = _raster_setup.face_planes(tri_eye)
    inv_depth = _raster_setup.inverse_depth_planes(camera, planes.normal_eye, planes.offset)
    kept = np.flatnonzero(planes.good)
    x_subpx, y_subpx, src = _raster_clip.clip_and_snap([take(c, kept) for c in tri_eye], kept, camera)
    small, big = _raster_setup.triangle_setup(
        x_subpx, y_subpx, src, camera, inv_depth, face_ids, tuning.dense_min_pixels
    )
    bands = None
    if big is not None:
        bands = _raster_setup.sort_by_class(_raster_setup.dense_bands(big, tuning.dense_rows))
    return _SetUp(small, bands, planes.facing_eye, planes.n_degenerate)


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
