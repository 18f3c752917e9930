"""The ray engine: a small shared wrapper around embreex (build a scene once, trace rays from two threads).

Everything that talks to Embree goes through this module, so the float32 handling, the
coordinate shift and the threading live in one place:

- Embree is single precision. :func:`build_scene` translates the vertices by the centre of
  their bounding box (in float64) before rounding them to float32, and every query applies the
  same shift to the ray origins in float64 first. Coordinates seen by Embree are then bounded by
  the scene's half extent, not by its distance from the world origin, which keeps the absolute
  rounding error at ``~6e-8 * extent`` (``2**-24`` relative).
- embreex releases the GIL inside ``EmbreeScene.run``, so Python threads scale. Rays are cut
  into chunks of :data:`CHUNK_RAYS` and traced by :data:`THREADS` worker threads; each chunk is
  converted to float32 inside its worker, so the extra memory is a few chunks, not a copy of
  all rays.
- ``run(..., query='OCCLUDED')`` returns, per ray, ``0`` (the geometry id) on a hit and ``-1``
  on a miss; ``query='INTERSECT', output=1`` returns a dict with ``primID`` (-1 on a miss) and
  ``tfar`` (the hit distance; on a miss the input ``dists`` value), and it overwrites the
  ``dists`` array it was given in place, so we always pass a fresh one.
- embreex starts every ray at ``tnear = 0``: a ray whose origin lies on a triangle hits it at
  ``t = 0``. Callers offset their origins (see :mod:`ssao_ref.reference.estimator`).
- embreex commits the scene lazily on the first ``run``; :func:`build_scene` commits it with a
  one-ray query so that concurrent first queries cannot race on the commit.
- ``query='OCCLUDED'`` reads ``dists`` but never writes it (checked on embreex 4.4), and
  ``run`` accepts strided float32 views (e.g. the transpose of a ``(3, n)`` array), so callers
  may reuse one ``dists`` buffer and hand over directions without an interleaving copy.
- :func:`cached_scene` keeps the last few scenes keyed by a digest of the mesh's contents, so
  repeated queries on one mesh (the reference stage, parameter sweeps) skip the BVH build.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = [
    "TraceScene",
    "Hits",
    "build_scene",
    "cached_scene",
    "clear_scene_cache",
    "first_hits",
    "map_ordered",
    "THREADS",
    "CHUNK_RAYS",
]

#: Worker threads for tracing. The machine this project targets has 2 cores; embreex releases
#: the GIL inside ``run``, so 2 threads give ~1.7x one thread (measured: 9.5 -> 16 Mrays/s on
#: short AO rays against an 80k-triangle sphere).
THREADS = 2

#: Rays per ``run`` call. Large enough that the per-call overhead (argument checks, output
#: allocation) is below 1% of the tracing time, small enough that the float32 copies of a chunk
#: (~2 MB) stay in cache-sized pieces and memory does not grow with the number of rays.
CHUNK_RAYS = 1 << 16

#: Embree's RTC_SCENE_FLAG_ROBUST. Off: it did not remove the float32 self-hits that long thin
#: triangles cause near their small end (measured on the height-field walls), and costs speed.
_ROBUST = False

#: Scenes kept by :func:`cached_scene`. A 100k-triangle scene's BVH is ~10-20 MB; two cover
#: the alternation of a mesh and its height field in one render graph.
_CACHE_SIZE = 2

_POOL: ThreadPoolExecutor | None = None
_POOL_LOCK = threading.Lock()


def _pool() -> ThreadPoolExecutor:
    global _POOL
    with _POOL_LOCK:
        if _POOL is None:
            _POOL = ThreadPoolExecutor(max_workers=THREADS, thread_name_prefix="ssao-embree")
        return _POOL


@dataclass(frozen=True, eq=False)
class TraceScene:
    """A committed Embree scene of one triangle mesh.

    Parameters
    ----------
    embree : embreex.rtcore_scene.EmbreeScene
        The scene; its vertices are ``vertices - shift`` in float32.
    shift : (3,) float64
        The translation subtracted from the vertices (and from every ray origin) before the
        float32 rounding: by default the centre of the vertices' bounding box.
    extent : float
        The largest absolute coordinate of the shifted vertices (half the largest side of the
        bounding box), the scale of Embree's float32 rounding errors.
    """

    embree: object
    shift: np.ndarray
    extent: float


class Hits(NamedTuple):
    """First hits of a batch of rays.

    Parameters
    ----------
    t : (n,) float64
        Hit distance along the (not necessarily unit) direction, in units of ``|direction|``;
        ``inf`` where nothing was hit before ``tfar``.
    face : (n,) int64
        Index of the hit triangle, -1 where nothing was hit.
    """

    t: np.ndarray
    face: np.ndarray


def build_scene(vertices, faces, *, shift=None) -> TraceScene:
    """Build and commit an Embree scene from a triangle mesh.

    Parameters
    ----------
    vertices : (V, 3) float
        Vertex positions (any float dtype; rounded to float32 after the shift).
    faces : (F, 3) int
        Vertex indices of each triangle, ``F >= 1``.
    shift : (3,) float, optional
        The point that becomes Embree's origin (default: the centre of the vertices' bounding
        box). Put it where the rays start when a few far-away vertices would otherwise move
        the centre away from them.

    Returns
    -------
    TraceScene
        The committed scene, with its shift and extent.
    """
    from embreex import mesh_construction, rtcore_scene

    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise ValueError(f"vertices must be (V, 3) with V >= 1, got shape {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise ValueError(f"faces must be (F, 3) with F >= 1, got shape {faces.shape}")
    if faces.dtype.kind not in "iu":
        raise ValueError(f"faces must be integer, got dtype {faces.dtype}")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise ValueError(
            f"faces index vertices out of range [0, {len(vertices)}): "
            f"min {faces.min()}, max {faces.max()}"
        )
    if not np.all(np.isfinite(vertices)):
        raise ValueError("vertices must be finite")
    if shift is None:
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        shift = 0.5 * (lo + hi)
    shift = np.asarray(shift, dtype=np.float64).reshape(3)
    local = np.ascontiguousarray(vertices - shift, dtype=np.float32)
    extent = float(np.max(np.abs(local))) if local.size else 0.0
    scene = rtcore_scene.EmbreeScene(robust=_ROBUST)
    mesh_construction.TriangleMesh(scene, local, np.ascontiguousarray(faces, dtype=np.int32))
    # commit now (embreex commits on the first run): concurrent first runs must not race on it
    scene.run(
        np.zeros((1, 3), np.float32), np.array([[0.0, 0.0, 1.0]], np.float32), query="OCCLUDED"
    )
    return TraceScene(embree=scene, shift=shift, extent=extent)


_CACHE: OrderedDict = OrderedDict()
_CACHE_LOCK = threading.Lock()


def _digest(vertices: np.ndarray, faces: np.ndarray, shift) -> tuple:
    """Content key of a scene: shapes and a SHA-256 digest of the values it is built from
    (vertices as float64, faces as int64, the shift). SHA-256 rather than BLAKE2b: x86's SHA
    instructions make it 2.7x faster here (2.5 vs 6.8 ms on the 3.6 MB of a 100k-triangle
    mesh, medians of 21), a part of every uncached reference call."""
    h = hashlib.sha256()
    for a in (vertices, faces) + (() if shift is None else (shift,)):
        h.update(np.ascontiguousarray(a).data)
    return (vertices.shape, faces.shape, shift is None, h.digest())


def cached_scene(vertices, faces, *, shift=None) -> TraceScene:
    """:func:`build_scene`, reusing a scene built earlier from the same values.

    Parameters
    ----------
    vertices, faces, shift
        As in :func:`build_scene`.

    Returns
    -------
    TraceScene
        Shared between callers: treat it as read-only (Embree scenes are safe to query from
        several threads at once).

    Notes
    -----
    The key is the content (vertex and face values, shift), not the identity of the mesh
    object: a mesh edited in place gets a new scene, and two equal meshes share one. The last
    ``_CACHE_SIZE`` scenes are kept (least recently used first out).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if f.dtype.kind in "iu":
        f = f.astype(np.int64, copy=False)
    sh = None if shift is None else np.asarray(shift, dtype=np.float64).reshape(-1)
    key = _digest(v, f, sh)
    with _CACHE_LOCK:
        scene = _CACHE.get(key)
        if scene is not None:
            _CACHE.move_to_end(key)
            return scene
    scene = build_scene(v, f, shift=sh)  # validates; outside the lock (the build takes ~0.1 s)
    with _CACHE_LOCK:
        _CACHE[key] = scene
        _CACHE.move_to_end(key)
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return scene


def clear_scene_cache() -> None:
    """Drop the scenes kept by :func:`cached_scene` (benchmarks time cold builds with it)."""
    with _CACHE_LOCK:
        _CACHE.clear()


def _prepare(origins, dirs, tfar):
    origins = np.asarray(origins)
    dirs = np.asarray(dirs)
    if origins.ndim != 2 or origins.shape[1] != 3:
        raise ValueError(f"origins must be (n, 3), got shape {origins.shape}")
    if dirs.shape != origins.shape:
        raise ValueError(f"dirs must have the shape of origins {origins.shape}, got {dirs.shape}")
    n = len(origins)
    if tfar is None:
        tfar = np.full(n, np.inf)
    else:
        tfar = np.broadcast_to(np.asarray(tfar, dtype=np.float64), (n,))
    return origins, dirs, tfar, n


def _chunk_inputs(scene: TraceScene, origins, dirs, tfar, a: int, b: int):
    """float32 contiguous copies of rays ``a:b``, origins shifted in float64 first."""
    o = np.ascontiguousarray(origins[a:b] - scene.shift, dtype=np.float32)
    d = np.ascontiguousarray(dirs[a:b], dtype=np.float32)
    # tfar: inf is kept as float32 inf (Embree accepts it); finite values are rounded
    t = np.ascontiguousarray(tfar[a:b], dtype=np.float32)
    return o, d, t


def _map_chunks(n: int, work) -> None:
    """Run ``work(a, b)`` over chunks of ``[0, n)`` on the thread pool (inline if one chunk)."""
    bounds = [(a, min(a + CHUNK_RAYS, n)) for a in range(0, n, CHUNK_RAYS)]
    if len(bounds) <= 1 or THREADS <= 1:
        for a, b in bounds:
            work(a, b)
        return
    for fut in [_pool().submit(work, a, b) for a, b in bounds]:
        fut.result()


def map_ordered(fn, tasks, *, window: int | None = None):
    """Yield ``fn(task)`` for each task, computed on the thread pool, in task order.

    At most ``window`` tasks (default ``4 * THREADS``) are in flight, so memory is bounded by a
    few tasks' worth of rays however many tasks there are. Results come back in submission
    order, which keeps any accumulation over them deterministic.

    Parameters
    ----------
    fn : callable
        ``fn(task)``, run on the pool's threads.
    tasks : iterable
        The tasks, consumed lazily.
    window : int, optional
        The most tasks in flight at once (>= 1; default ``4 * THREADS``).

    Yields
    ------
    object
        ``fn(task)``, in task order.
    """
    from collections import deque

    window = 4 * THREADS if window is None else window
    if THREADS <= 1:
        for task in tasks:
            yield fn(task)
        return
    pool = _pool()
    pending: deque = deque()
    for task in tasks:
        pending.append(pool.submit(fn, task))
        if len(pending) >= window:
            yield pending.popleft().result()
    while pending:
        yield pending.popleft().result()


def first_hits(scene: TraceScene, origins, dirs, tfar=None) -> Hits:
    """The nearest hit of each ray at a distance in ``[0, tfar]``.

    Parameters
    ----------
    scene : TraceScene
        The Embree scene (:func:`build_scene`).
    origins : (n, 3) float
        Ray origins in the caller's (unshifted) coordinates.
    dirs : (n, 3) float
        Ray directions; ``t`` is measured in units of ``|dirs|``.
    tfar : float or (n,) float, optional
        Maximum hit distance (``inf`` by default). Rounded to float32.

    Returns
    -------
    Hits
        ``t`` (n,) float64 (``inf`` on a miss) and ``face`` (n,) int64 (-1 on a miss).

    Notes
    -----
    ``t`` is Embree's float32 distance converted to float64: its error is a few float32 ulps of
    the scene's coordinates (``~1e-7 * extent``), not float64 accuracy.
    """
    origins, dirs, tfar, n = _prepare(origins, dirs, tfar)
    t_out = np.empty(n, dtype=np.float64)
    face_out = np.empty(n, dtype=np.int64)

    def work(a, b):
        o, d, t = _chunk_inputs(scene, origins, dirs, tfar, a, b)
        res = scene.embree.run(o, d, dists=t, query="INTERSECT", output=1)  # overwrites t
        prim = res["primID"]
        hit = prim >= 0
        face_out[a:b] = prim
        t_out[a:b] = np.where(hit, res["tfar"], np.inf)

    _map_chunks(n, work)
    return Hits(t=t_out, face=face_out)
