"""A vectorized NumPy rasterizer with depth peeling.

The pipeline, for all triangles at once (no Python loop over small triangles or pixels; the
loops are over clip planes, size classes, chunks of a size class, layers, and the bands of
rows of big triangles):

1. ``world -> eye``; drop degenerate triangles (zero area, repeated or non-finite vertices)
   with one warning that counts them (``ssao_ref.raster._setup``, ``face_planes``).
2. Clip (``ssao_ref.raster._clip``): cull triangles wholly behind the near plane, beyond
   the far plane or outside a side plane; clip the rest against the near plane and a guard
   band (Sutherland-Hodgman, one plane at a time, each producing 0, 1 or 2 triangles).
3. ``eye -> px``; snap the vertices to a 1/1024 pixel grid, so that edge functions are exact
   integers held in float64 and the top-left fill rule is exact: a pixel centre on an edge
   shared by two triangles belongs to exactly one of them.
4. Set-up and stamp (``ssao_ref.raster._setup``, ``ssao_ref.raster._stamp``): small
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
6. Peel (``ssao_ref.raster._peel``): layer 0 is the minimum key per pixel; layer k+1 is
   the minimum among the keys exceeding layer k's at their pixel. The fragments and boxes are
   generated once.
7. Fill: each layer's keys are unpacked into depth and face, and its normals (the faces'
   camera-facing normals) and positions (pixel ray times depth) filled in.

Triangles are double-sided: back faces are drawn, and every normal is turned to face the
camera.

Threads (see rasterize): the per-triangle set-up (steps 2-4 up to the stamping, but the
vertex classes) and step 7 run on a pool; steps 4-6 run on the calling thread. Step 1 is
done once per pose by :func:`eye_space_mesh` (which :func:`rasterize` calls when given a
plain mesh), so that cameras of one pose can share it. Which kernel, band height, chunk size,
fill and thread count are used is :class:`RasterTuning`'s choice; the output never depends
on it.
"""

from __future__ import annotations

import os
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .._validation import check_int, check_real, check_tuning
from ..scene.camera import Camera
from ..scene.meshes import mesh_arrays
from . import _clip, _peel, _setup, _stamp
from ._common import take
from .gbuffer import GBuffer

__all__ = ["rasterize", "eye_space_mesh", "EyeSpaceMesh", "RasterTuning", "DegenerateTriangleWarning",
           "GBufferParams"]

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
    merge_candidates : int
        A size class of small triangles, or of bands of big ones, is stamped with the boxes of
        a larger class when that adds fewer than this many candidate pixels (its triangles
        times the difference of the box areas): the ~50 us overhead of a work unit is worth
        ~6400 candidates at ~8 ns each (reference machine); half that, 3200, measured best
        (half resolution of the benchmark scene: 104 fragment units become 21, and 16 units of
        bands 2; at 640x480 86 units of bands become 12, stamping them 8.5 -> 5.9 ms). 0: every
        class on its own.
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
    >>> from ssao_ref.raster.rasterizer import RasterTuning
    >>> box, cam = trimesh.creation.box(), Camera(32, 24, eye=(1, 1, 3), target=(0, 0, 0))
    >>> a = rasterize(box, cam, layers=2)
    >>> b = rasterize(box, cam, layers=2, tuning=RasterTuning(dense_min_pixels=1, threads=1))
    >>> bool((a.depth == b.depth).all() and (a.face == b.face).all())
    True
    """

    dense_min_pixels: int = 4096  # [1, ~] px: pixel box size from which a triangle is dense
    dense_rows: int = 16  # [1, ~] px: rows per band of a dense triangle
    chunk_candidates: int = 1 << 17  # [1, ~]: candidate pixels per fragment work unit
    merge_candidates: int = 3200  # [0, ~]: extra candidates a sparse class may cost to merge
    sparse_fill: float = 0.25  # [0, ~]: covered fraction below which a band is filled sparsely
    threads: int = _DEFAULT_THREADS  # [1, ~]: worker threads
    thread_min_faces: int = 2048  # [0, ~]: faces from which the set-up is split over threads

    def __post_init__(self):
        check_int(self.dense_min_pixels, "dense_min_pixels", minimum=1)
        check_int(self.dense_rows, "dense_rows", minimum=1)
        check_int(self.chunk_candidates, "chunk_candidates", minimum=1)
        check_int(self.merge_candidates, "merge_candidates", minimum=0)
        check_real(self.sparse_fill, "sparse_fill", nonnegative=True)
        check_int(self.threads, "threads", minimum=1)
        check_int(self.thread_min_faces, "thread_min_faces", minimum=0)


# the default's small boxes fit in a chunk (see chunk_candidates)
assert RasterTuning.dense_min_pixels * 1.5625 <= RasterTuning.chunk_candidates


class DegenerateTriangleWarning(UserWarning):
    """Some triangles were dropped because they have no area or non-finite vertices."""


@dataclass(frozen=True, eq=False)
class EyeSpaceMesh:
    """A mesh in the eye space of one camera pose, with its face planes: the part of
    :func:`rasterize`'s set-up that does not depend on the image.

    Made by :func:`eye_space_mesh`; :func:`rasterize` takes it in place of the mesh for any
    camera with the same pose (``eye``, ``target``, ``up``: the same ``eye_from_world``),
    whatever its size, field of view, guard band or near and far planes, and then skips
    step 1 of its pipeline (the eye-space transform, the face planes, the drop of degenerate
    faces; about a fifth of rasterizing the 102k-triangle benchmark scene at 320x240): dual
    resolution's half- and full-resolution buffers, or a guard band added later. The
    G-buffers are bitwise the ones of ``rasterize(mesh, camera)``.

    Parameters
    ----------
    eye_from_world : (4, 4) float64
        The pose (read-only).
    n_faces : int
        Faces of the mesh (``face`` indices in a G-buffer refer to them).
    n_degenerate : int
        Faces without a well-defined normal (zero area, repeated or non-finite vertices),
        dropped with a :class:`DegenerateTriangleWarning` by every :func:`rasterize` call.
    _vertices_eye : tuple of 3 (V,) float64 arrays
        Internal: the eye-space x, y and z of every vertex.
    _shares : tuple
        Internal: the drawable faces and their planes, one share per set-up thread.
    _facing32 : (F + 1, 3) float32
        Internal: each face's unit normal turned towards the camera, NaN at index -1 (so
        that ``face == -1`` reads NaN).
    """

    eye_from_world: np.ndarray
    n_faces: int
    n_degenerate: int
    _vertices_eye: tuple  # 3 (V,) float64: x, y, z of every vertex
    _shares: tuple  # of _Share: the faces of each set-up thread
    _facing32: np.ndarray  # (F + 1, 3) float32: camera-facing normals, NaN at index -1


@dataclass(frozen=True)
class _Share:
    """The drawable faces of one set-up thread (interleaved face indices) and their planes."""

    face: np.ndarray  # (n,) int64: the faces' indices in the mesh
    corners: tuple  # 3 (n,) int64: their vertex indices
    normal_eye: tuple  # 3 (n,) float64: their unit normals
    offset: np.ndarray  # (n,) float64: n . p on their planes


def eye_space_mesh(mesh, camera: Camera, *, tuning: RasterTuning | None = None) -> EyeSpaceMesh:
    """The mesh in ``camera``'s eye space with its face planes, for :func:`rasterize`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        World-space triangles, as for :func:`rasterize`.
    camera : Camera
        Only its pose (``eye_from_world``) is used.
    tuning : RasterTuning, optional
        Threads (the faces are set up in shares, one per thread); never the result.

    Returns
    -------
    EyeSpaceMesh
        The posed mesh, usable by :func:`rasterize` with any camera of this pose.

    Examples
    --------
    >>> import numpy as np, trimesh
    >>> from ssao_ref import Camera, rasterize
    >>> from ssao_ref.raster.rasterizer import eye_space_mesh
    >>> box, cam = trimesh.creation.box(), Camera(32, 24, eye=(1, 1, 3), target=(0, 0, 0))
    >>> posed = eye_space_mesh(box, cam)
    >>> half = cam.downsampled(2)
    >>> a, b = rasterize(posed, half), rasterize(box, half)  # the same bits
    >>> bool(np.array_equal(a.depth, b.depth) and np.array_equal(a.face, b.face))
    True
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a ssao_ref.Camera, got {type(camera).__name__}")
    tuning = check_tuning(tuning, RasterTuning, RasterTuning())
    with ThreadPoolExecutor(tuning.threads) as pool:
        return _eye_space_mesh(mesh, camera, tuning, pool)


def _eye_space_mesh(mesh, camera: Camera, tuning: RasterTuning, pool) -> EyeSpaceMesh:
    """Step 1 of the pipeline: eye space, face planes, the drawable faces, per share."""
    vertices_world, faces = mesh_arrays(mesh)
    eye_from_world = camera.eye_from_world
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite vertices are dropped below
        vertices_eye = vertices_world @ eye_from_world[:3, :3].T + eye_from_world[:3, 3]
    vertices_soa = tuple(np.ascontiguousarray(vertices_eye[:, c]) for c in range(3))
    n_faces = len(faces)
    # Threads: NumPy releases the GIL in array work, so the per-triangle set-up (big arrays)
    # runs on the pool, each thread with a share of the faces (interleaved, so that visible
    # faces are shared evenly; one share for a small mesh).
    n_shares = tuning.threads if n_faces >= tuning.thread_min_faces else 1
    ids = [np.arange(i, n_faces, n_shares) for i in range(n_shares)]
    facing32 = np.empty((n_faces + 1, 3), dtype=np.float32)
    facing32[-1] = np.nan  # index -1: empty pixels

    def share(face_ids):
        corners = [take(np.ascontiguousarray(faces[:, k]), face_ids) for k in range(3)]
        tri_eye = [take(vertices_soa[c], corners[k]) for k in range(3) for c in range(3)]
        planes = _setup.face_planes(tri_eye)  # ax, ay, ...
        facing32[face_ids] = planes.facing_eye
        kept = np.flatnonzero(planes.good)
        drawable = _Share(
            face=take(face_ids, kept),
            corners=tuple(take(c, kept) for c in corners),
            normal_eye=tuple(take(c, kept) for c in planes.normal_eye),
            offset=take(planes.offset, kept),
        )
        return drawable, planes.n_degenerate

    parts = list(pool.map(share, ids))
    eye_from_world.flags.writeable = False
    return EyeSpaceMesh(
        eye_from_world=eye_from_world,
        n_faces=n_faces,
        n_degenerate=sum(n for _, n in parts),
        _vertices_eye=vertices_soa,
        _shares=tuple(p for p, _ in parts),
        _facing32=facing32,
    )


def rasterize(mesh, camera: Camera, *, layers: int = 1, tuning: RasterTuning | None = None) -> GBuffer:
    """Rasterize a triangle mesh into a depth-peeled G-buffer.

    Parameters
    ----------
    mesh : trimesh.Trimesh or EyeSpaceMesh
        World-space triangles; used as given (``mesh.vertices[mesh.faces]``), never processed.
        Or the mesh already in the eye space of ``camera``'s pose (:func:`eye_space_mesh`),
        shared by several cameras: the same G-buffer, without step 1 of the pipeline.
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
    about ``2^-52 (|a x| + |b y| + |c|)``, which stays below float32 rounding of the depth out to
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
    tuning = check_tuning(tuning, RasterTuning, RasterTuning())
    if isinstance(mesh, EyeSpaceMesh) and not np.array_equal(mesh.eye_from_world,
                                                              camera.eye_from_world):
        raise ValueError(
            "mesh is an EyeSpaceMesh of another camera pose (eye_from_world differs); make it "
            "with eye_space_mesh(mesh, camera) for this camera's eye, target and up"
        )
    H, W = camera.shape
    with ThreadPoolExecutor(tuning.threads) as pool:
        # 1: eye space, face planes, the drawable faces (each share on the pool)
        posed = mesh if isinstance(mesh, EyeSpaceMesh) else _eye_space_mesh(mesh, camera, tuning, pool)
        if posed.n_degenerate:
            warnings.warn(
                f"rasterize: dropped {posed.n_degenerate} degenerate triangle(s) of "
                f"{posed.n_faces} (zero area, repeated or non-finite vertices)",
                DegenerateTriangleWarning,
                stacklevel=2,
            )
        # 2-4: clip, snap, triangle set-up: the vertices' frustum tests and pixel coordinates
        # (here: measured slower split over the pool), then each share's triangles on the pool
        vc = _clip.vertex_classes(*posed._vertices_eye, camera)
        set_up = lambda share: _set_up(posed, share, vc, camera, tuning)  # noqa: E731
        parts = list(pool.map(set_up, posed._shares))
        # 4-5: stamp the fragment lists and dense boxes of keys (on this thread), the shares'
        # triangles merged into one list per kernel (fewer, fuller work units). Stamping does
        # many small operations; two threads doing those spend their time handing the GIL
        # back and forth (measured: slower than one), so it runs here.
        units = [
            _setup.work_units(st, tuning.chunk_candidates) if st is not None else []
            for st in (_setup.merge_sorted([small for small, _ in parts],
                                                  tuning.merge_candidates),
                       _setup.merge_sorted([bands for _, bands in parts],
                                                  tuning.merge_candidates))
        ]
        frags, boxes = _stamp.stamp(*units, camera, tuning.chunk_candidates)
        # 6-7: depth test and peeling (on this thread); the fill of each layer (on the pool,
        # while the next layer is peeled)
        depth = np.empty((layers, H, W), dtype=np.float32)
        face = np.empty((layers, H, W), dtype=np.int32)
        normal = np.empty((layers, H, W, 3), dtype=np.float32)
        position = np.empty((layers, H, W, 3), dtype=np.float32)
        dirs_eye = camera.pixel_directions_eye(np.float32, writeable=False)
        _peel.peel(
            frags, boxes, (depth, face, normal, position), dirs_eye, posed._facing32, pool,
            tuning.threads, tuning.sparse_fill,
        )
    return GBuffer(depth=depth, position=position, normal=normal, face=face, camera=camera)


def _set_up(posed: EyeSpaceMesh, share: _Share, vc, camera: Camera, tuning: RasterTuning):
    """Steps 2-4 for one share's drawable faces: clip, snap, and the stamping set-up.

    Returns the small triangles and the bands of the big ones (None if there are none), each
    a :class:`~ssao_ref._setup.Stamps` sorted by size class.
    """
    x_subpx, y_subpx, src = _clip.clip_and_snap(posed._vertices_eye, share.corners, vc,
                                                       camera)
    small, big = _setup.triangle_setup(
        x_subpx, y_subpx, src, camera, (share.normal_eye, share.offset), share.face,
        tuning.dense_min_pixels
    )
    bands = None
    if big is not None:
        bands = _setup.sort_by_class(_setup.dense_bands(big, tuning.dense_rows))
    return small, bands


# ----------------------------------------------------------------------------- render stage
@dataclass(frozen=True)
class GBufferParams:
    """Parameters of the ``gbuffer`` stage.

    Parameters
    ----------
    layers : int
        Depth-peeled layers, in ``[1, 64]`` (default 1).
    guard_band : int
        Pixels added on each side (>= 0; an enlarged frustum, Bavoil & Sainz 2009).
    effects_guard_band : int or None
        The guard band of the G-buffer the effects that ask for none compute on (HBAO, GTAO,
        HBAO+, the blur, the reference, the limits and spreads), at most ``guard_band``; None:
        ``guard_band``. When another effect asks for a wider band (``multilayer``,
        ``dual_resolution`` with a guard band), the G-buffer is rasterized that wide and each
        effect gets the central part it asked for, bit for bit what rasterizing that camera
        alone gives (the pixel centres coincide): an effect's output does not depend on which
        other effects were asked for. Set by the pipeline to the table's own ``guard_band``.
    """

    layers: int = 1
    guard_band: int = 0
    effects_guard_band: int | None = None

    def __post_init__(self):
        check_int(self.layers, "layers", minimum=1, maximum=_MAX_LAYERS)
        check_int(self.guard_band, "guard_band", minimum=0)
        if self.effects_guard_band is not None:
            check_int(self.effects_guard_band, "effects_guard_band", minimum=0)
            if self.effects_guard_band > self.guard_band:
                raise ValueError(f"effects_guard_band ({self.effects_guard_band}) must be at most "
                                 f"guard_band ({self.guard_band})")

    @property
    def base_band(self) -> int:
        """The guard band the effects that ask for none compute on."""
        return self.guard_band if self.effects_guard_band is None else self.effects_guard_band
