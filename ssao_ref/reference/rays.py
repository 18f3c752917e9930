"""Ray generation and tracing for the ray-traced reference (:mod:`ssao_ref.reference.estimator`).

The reference's estimator (:mod:`ssao_ref.reference.estimator`) is randomized QMC over the hemisphere
of each point; this module turns its per-point inputs into rays, traces them on the
:mod:`ssao_ref.reference.raytrace` pool and sums the hit weights per (point, replicate). It knows
nothing of estimands beyond the hit weight and nothing of G-buffers.

Public pieces (the benchmark feeds :func:`task_rays` to raw Embree; tests check that
:func:`task_rays` gives the same bits into a :class:`Workspace` as into fresh arrays):

- :class:`RayTuning`: the speed knobs (task and block sizes). They never change an answer
  (tested): a point's rays depend on its id and the seed alone.
- :class:`RaySetup` and :func:`make_setup` (:func:`setup_rows` block by block): everything a
  task needs, per point, in float32.
- :func:`tasks`, :func:`task_rays`, :func:`trace_task`, :func:`trace_sums`.
- With ``RaySetup.bent_normal``, :func:`trace_task` also sums each ray's unoccluded vector
  (:func:`bent_vectors`) in fixed point (:data:`BENT_QUANTUM`), so those sums are exact
  integers and no split of a point's rays over tasks changes a bit of them.

Performance
-----------
Embree's own time per ray is the floor (``benchmarks/bench_reference.py`` compares the whole
call with raw embreex ``OCCLUDED`` queries on the same rays); around it:

- rays are made in tasks of ``RayTuning.task_rays``, laid out (replicate, sample, point)
  so every NumPy pass runs over rows of points, in float32, in place into per-thread buffers
  that are reused from task to task (:class:`Workspace`); directions go to Embree as the
  transpose of a ``(3, n)`` array (no interleaving copy);
- one thread generates at a time (``_GEN_LOCK``) while the other traces: two threads
  running NumPy at once fight over the GIL;
- the per-(point, replicate) work (hash shifts, the azimuth rotation, in float32) is done
  per task, on the tracing threads; the per-point setup and the estimates run in blocks on
  them too (:func:`by_blocks`).
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass

import numpy as np

from . import qmc, raytrace

__all__ = [
    "RayTuning",
    "DEFAULT_TUNING",
    "RaySetup",
    "Workspace",
    "make_setup",
    "setup_rows",
    "tasks",
    "task_rays",
    "trace_task",
    "trace_sums",
    "bent_vectors",
    "BENT_QUANTUM",
    "by_blocks",
    "row_norms",
    "row_absmax",
    "rotate",
]


@dataclass(frozen=True)
class RayTuning:
    """Speed knobs of the ray generator; no answer depends on them (tested).

    Parameters
    ----------
    task_rays : int
        Rays per tracing task, the unit of work a thread generates and traces at once,
        ``>= 1``. The generator's rows are the task's points (``task_rays / samples`` of them),
        and NumPy's passes get faster with longer rows: measured at samples=256 (2 threads,
        reference rate over raw Embree), 2**14: 0.61, 2**15: 0.73, 2**16: 0.71-0.79,
        2**17: 0.80, 2**18: 0.79. A task's buffers are ~50 bytes per ray (6.5 MB per thread at
        2**17), reused from task to task.
    block_points : int
        Points per block of the per-point passes around the tracing (:func:`by_blocks`),
        ``>= 1``: ~1 MB of arrays per block, cache-resident.
    """

    task_rays: int = 1 << 17
    block_points: int = 1 << 15

    def __post_init__(self):
        for name in ("task_rays", "block_points"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")


#: The tuning used when none is given.
DEFAULT_TUNING = RayTuning()


# ------------------------------------------------------------------------------- row helpers
def row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1)`` of (N, 3) ``x``, bit for bit (the same sums in the same
    order), by columns: a reduction over a length-3 axis measured 3x slower.

    Parameters
    ----------
    x : (N, 3) float array
        The rows.

    Returns
    -------
    (N,) array of x's dtype
        Each row's Euclidean norm.
    """
    s = x[:, 0] * x[:, 0]
    s += x[:, 1] * x[:, 1]
    s += x[:, 2] * x[:, 2]
    return np.sqrt(s, out=s)


def row_absmax(x: np.ndarray) -> np.ndarray:
    """``np.max(np.abs(x), axis=1)`` of (N, 3) ``x`` by columns (measured 8x faster).

    Parameters
    ----------
    x : (N, 3) float array
        The rows.

    Returns
    -------
    (N,) array of x's dtype
        Each row's largest absolute component.
    """
    m = np.abs(x[:, 0])
    np.maximum(m, np.abs(x[:, 1]), out=m)
    np.maximum(m, np.abs(x[:, 2]), out=m)
    return m


def rotate(rot: np.ndarray, x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``x @ rot.T`` for (N, 3) ``x``, as three axpys per output column (BLAS matmul on (N, 3)
    measured 7x slower here, on a busy 2-core machine; (N, 1) x (3,) broadcasts 3x slower).

    Parameters
    ----------
    rot : (3, 3) float array
        The rotation (or any 3x3 matrix) applied to each row.
    x : (N, 3) float array
        The rows.
    out : (N, 3) array, optional
        Where to write the result (any strides: the transpose of a ``(3, N)`` array keeps every
        pass contiguous); not ``x`` itself.

    Returns
    -------
    (N, 3) array
        ``x @ rot.T``, in the common dtype of ``x`` and ``rot`` (``out`` when given).
    """
    if out is None:
        out = np.empty(x.shape, dtype=np.result_type(x, rot))
    direct = out.strides[0] == out.itemsize  # columns contiguous: sum into them
    col = None if direct else np.empty(len(x), dtype=out.dtype)
    tmp = np.empty(len(x), dtype=out.dtype)
    for i in range(3):
        c = out[:, i] if direct else col
        np.multiply(x[:, 0], rot[i, 0], out=c)
        np.multiply(x[:, 1], rot[i, 1], out=tmp)
        c += tmp
        np.multiply(x[:, 2], rot[i, 2], out=tmp)
        c += tmp
        if not direct:
            out[:, i] = c
    return out


def by_blocks(fn, n: int, tuning: RayTuning = DEFAULT_TUNING) -> list:
    """``[fn(a, b) for blocks [a, b) of [0, n)]``, computed on the tracing threads.

    For the per-point passes before and after tracing (setup, estimates): every point's
    values depend on that point alone, so blocking changes no bits, and the blocks' arrays
    stay in cache. Blocks have ``tuning.block_points`` points.

    Parameters
    ----------
    fn : callable
        ``fn(a, b)``, the work on points ``a:b``.
    n : int
        The number of points (>= 0).
    tuning : RayTuning
        Gives the block size.

    Returns
    -------
    list
        ``fn``'s results, in block order.
    """
    step = tuning.block_points
    bounds = [(a, min(a + step, n)) for a in range(0, n, step)]
    return list(raytrace.map_ordered(lambda ab: fn(*ab), bounds))


# ------------------------------------------------------------------------------- setup
@dataclass(frozen=True, eq=False)
class RaySetup:
    """Everything a tracing task needs, precomputed per point (float32 for Embree).

    Parameters
    ----------
    scene : ssao_ref.reference.raytrace.TraceScene
        The Embree scene the rays are traced on.
    origin : (N, 3) float32
        Ray origins in the Embree frame (``scene.shift`` subtracted).
    frame : (3, 3, N) float32
        ``t1, t2, normal`` (first axis), components (second axis).
    ids : (N,) int64
        Point ids seeding the Cranley-Patterson shifts.
    seed : int
        The reference's seed (>= 0).
    replicates : int
        ``M``, the randomized-QMC replicates per point (>= 1).
    weighting : {"cosine", "uniform"}
        The hemisphere's sampling density.
    falloff : {"none", "quadratic"}
        The hit weight: 1, or ``1 - (t / radius)^2``.
    radius : float
        The occlusion radius (world units, > 0; Embree's ``tfar``).
    bent_normal : bool
        Also sum each ray's unoccluded vector (:func:`bent_vectors`).
    """

    scene: object
    origin: np.ndarray
    frame: np.ndarray
    ids: np.ndarray
    seed: int
    replicates: int
    weighting: str
    falloff: str
    radius: float
    bent_normal: bool = False


def make_setup(scene, origins_local, normals, ids, *, radius, weighting, falloff, seed,
               replicates, tuning: RayTuning = DEFAULT_TUNING, bent_normal=False) -> RaySetup:
    """The per-point inputs of the ray generator.

    Parameters
    ----------
    scene : ssao_ref.reference.raytrace.TraceScene
        The Embree scene the rays will be traced on.
    origins_local : (N, 3) float
        Ray origins in the Embree frame (``scene.shift`` already subtracted), rounded to
        float32 here.
    normals : (N, 3) float
        Unit normals; the hemisphere is the normal's.
    ids : (N,) int
        Point ids (seeds of each point's shifts).
    radius, weighting, falloff, seed, replicates
        The estimand and the sampling (:mod:`ssao_ref.reference.estimator`).
    tuning : RayTuning
        The block size of the per-point pass (no answer depends on it).
    bent_normal : bool
        Also sum the rays' unoccluded vectors (:func:`trace_task`).

    Returns
    -------
    RaySetup
        The float32 per-point inputs.
    """
    n_points = len(origins_local)
    origin = np.empty((n_points, 3), dtype=np.float32)
    frame = np.empty((3, 3, n_points), dtype=np.float32)
    by_blocks(lambda a, b: setup_rows(origin, frame, a, origins_local[a:b], normals[a:b]),
              n_points, tuning)
    return RaySetup(
        scene=scene,
        origin=origin,
        frame=frame,
        ids=np.asarray(ids, dtype=np.int64),
        seed=seed,
        replicates=replicates,
        weighting=weighting,
        falloff=falloff,
        radius=radius,
        bent_normal=bool(bent_normal),
    )


def setup_rows(origin: np.ndarray, frame: np.ndarray, a: int, origins_local: np.ndarray,
               normals: np.ndarray) -> None:
    """Write points ``a:a + len(normals)`` of a :class:`RaySetup`'s ``origin`` and ``frame``.

    :func:`make_setup` runs it over blocks of points; a caller that computes its origins block
    by block (the G-buffer path of :mod:`ssao_ref.reference.estimator`) runs it on each block
    as it goes. Every value depends on its own point alone.

    Parameters
    ----------
    origin : (N, 3) float32
        The setup's origins, written in rows ``a:a + B``.
    frame : (3, 3, N) float32
        The setup's frames, written in columns ``a:a + B``.
    a : int
        The block's first point.
    origins_local : (B, 3) float
        Its ray origins in the Embree frame, rounded to float32 here.
    normals : (B, 3) float
        Its unit normals (any strides).
    """
    b = a + len(normals)
    origin[a:b] = origins_local
    qmc.tangent_frames(normals, out=frame[:2, :, a:b])  # t1, t2, rounded to float32
    frame[2, :, a:b] = normals.T


# ------------------------------------------------------------------------------- rays
class Workspace(threading.local):
    """Per-thread scratch arrays, reused from task to task.

    Tasks have at most ~``task_rays`` rays, so a thread keeps ~50 bytes per task ray
    (6.5 MB at the default), mostly cache-resident from one pass to the next, and no task pays
    for fresh pages (a new 1.5 MB array is a fresh mmap, zero-filled by the kernel on first
    touch). Buffers grow to the largest request and are never shrunk; views returned by
    :meth:`get` are valid until the next request of the same name in the same thread.
    """

    def __init__(self):
        self.buffers: dict = {}

    def get(self, name: str, shape: tuple, dtype) -> np.ndarray:
        """A ``shape`` view of the thread's buffer ``name`` (contents undefined).

        Parameters
        ----------
        name : str
            The buffer's name (one buffer per name and thread).
        shape : tuple of int
            The view's shape.
        dtype : numpy dtype
            Its dtype (a buffer of another dtype is replaced).

        Returns
        -------
        numpy.ndarray
            The view, valid until the next request of ``name`` in this thread.
        """
        size = math.prod(shape)
        buf = self.buffers.get(name)
        if buf is None or buf.size < size or buf.dtype != dtype:
            buf = np.empty(size, dtype=dtype)
            self.buffers[name] = buf
        return buf[:size].reshape(shape)


_WORKSPACE = Workspace()

#: Ray generation runs in one thread at a time, while the other threads trace (embreex
#: releases the GIL in ``run``). Two threads generating at once contend for the GIL at each of
#: the ~30 ufunc calls of a task: measured on 2 threads, generation cost 2.2x its 1-thread CPU
#: time (15.9 vs 7.3 ns/ray), and the reference reached 0.74 of the raw rate instead of 0.8.
#: Generation is ~1/6 of a task, so the lock is rarely contended.
_GEN_LOCK = threading.Lock()


def task_rays(s: RaySetup, pts: np.ndarray, k0: int, k1: int, ws: Workspace | None = None):
    """Origins and directions of points ``pts`` for Sobol' points ``k0:k1`` of each replicate.

    Parameters
    ----------
    s : RaySetup
        The per-point inputs (:func:`make_setup`).
    pts : (P,) int
        Indices into the setup's points.
    k0, k1 : int
        The Sobol' point range, ``0 <= k0 < k1``.
    ws : Workspace, optional
        Write into this workspace's buffers (views overwritten by the next call in the same
        thread; directions then are the transpose of a ``(3, n)`` array, which Embree takes as
        is). Without it the arrays are fresh and C-contiguous. Every float32 operation is the
        same either way, so both give the same bits.

    Returns
    -------
    origins, directions : (M * (k1 - k0) * P, 3) float32
        In the Embree frame; ray order is (replicate, sample, point).

    Notes
    -----
    The point axis, the longest, is innermost, so every NumPy pass runs over long contiguous
    rows (measured 2.5x faster than point-major order). The Cranley-Patterson shift of u2 is a
    rotation of the azimuth, applied to the tangent frame once per (point, replicate); the
    shift of u1 is per ray.
    """
    own = ws is None
    ws = Workspace() if own else ws
    with np.errstate():  # scopes the ufunc buffer size set below
        np.setbufsize(_bufsize(len(pts)))
        return _task_rays_kernel(s, pts, k0, k1, ws, own)


def _bufsize(row: int) -> int:
    """Ufunc buffer size for rows of ``row`` elements: NumPy 2.4's iterator runs broadcast
    operations (an (n, 1) times (1, P) outer product, an (n, P) times (P,) scaling) 2-3x
    slower when its buffer (8192 elements by default) is longer than the innermost row,
    measured here: 28 -> 8 us for a 65536-element outer product with 2048-element rows.
    A buffer no longer than the row avoids that; NumPy wants a multiple of 16."""
    return int(min(8192, max(16, row - row % 16)))


def _task_rays_kernel(s, pts, k0, k1, ws, own):
    b1, bc, bs = qmc.base_points(k1)
    n, P, M = k1 - k0, len(pts), s.replicates
    b1 = b1[k0:].reshape(1, n, 1)
    bc = bc[k0:].reshape(1, n, 1)
    bs = bs[k0:].reshape(1, n, 1)
    sh1, phi = qmc.cranley_patterson_shifts(s.seed, np.take(s.ids, pts), M)  # (M, P) float32
    # The azimuth rotation in float32 (a change from the first version, which rounded float64
    # cos/sin: those cost 13 ns each here (scalar libm), a third of the generation at
    # samples=32; float32 ones 0.5 ns). The angle is off by <= 2 pi 2**-25 ~ 2e-7 rad, below the
    # float32 rounding of the directions themselves: on the benchmark scene no hit/miss changed
    # (512x512, 8M rays), quadratic-falloff estimates moved by <= 1.3e-6 (hit distances).
    c = np.cos(phi)  # (M, P)
    si = np.sin(phi)
    t1, t2, nrm = np.take(s.frame, pts, axis=2)  # each (3, P), rows contiguous
    shape = (M, n, P)
    u1, r, z, tmp = (ws.get(name, shape, np.float32) for name in ("u1", "r", "z", "tmp"))
    np.add(b1, sh1[:, None, :], out=u1)  # (M, n, P), in [0, 2)
    # the toroidal shift: u1 -= floor(u1), exact, and the same bits as subtracting 1 where
    # u1 >= 1 (a float32 sum of two values below 1 reaches 2.0 only with >= 2**25 samples)
    np.floor(u1, out=tmp)
    np.subtract(u1, tmp, out=u1)
    qmc.hemisphere_map(u1, s.weighting, r, z)
    # local (x, y) = r (cos, sin)(phi_base + phi_shift); the shift rotates the frame:
    # x_rot t1 + y_rot t2 = r [cb (c t1 + s t2) + sb (c t2 - s t1)]
    dirs = ws.get("dirs", (3,) + shape, np.float32)
    r1, r2, small = (ws.get(name, (M, P), np.float32) for name in ("r1", "r2", "small"))
    for j in range(3):
        np.multiply(c, t1[j], out=r1)  # r1 = c t1 + s t2, (M, P)
        np.multiply(si, t2[j], out=small)
        r1 += small
        np.multiply(c, t2[j], out=r2)  # r2 = c t2 - s t1
        np.multiply(si, t1[j], out=small)
        r2 -= small
        d = dirs[j]
        np.multiply(bc, r1[:, None, :], out=d)
        np.multiply(bs, r2[:, None, :], out=tmp)
        d += tmp
        d *= r
        np.multiply(z, nrm[j], out=tmp)
        d += tmp
    origins = ws.get("origins", shape + (3,), np.float32)
    np.copyto(origins, np.take(s.origin, pts, axis=0)[None, None])
    dirs = dirs.reshape(3, -1).T
    if own:
        return origins.reshape(-1, 3).copy(), np.ascontiguousarray(dirs)
    return origins.reshape(-1, 3), dirs


# ------------------------------------------------------------------------------- tracing
#: Fixed-point quantum of the bent-normal sums: each ray's unoccluded vector (components in
#: [-1, 1]) is rounded to a multiple of 2**-38, far below the float32 rounding of its direction
#: (2**-24). The rounded values are integers times the quantum, so their sums are exact in
#: float64 (up to 2**15 rays per run: ``_BENT_RUN``) and in int64: the same in any order.
BENT_QUANTUM = 2.0**-38

#: Sobol' points per (replicate, point) summed in float64 at once: ``2**15 * 2**38 = 2**53``,
#: so every partial sum of integers of at most 2**38 is exact.
_BENT_RUN = 1 << 15


def _bent_weight(directions, unoccluded, weighting, normal, ws):
    """``(1 - occ W) [w . n] / BENT_QUANTUM`` per ray: float32 for the default (boolean
    ``unoccluded``, cosine rays: 0 or 2**38, exact), float64 otherwise."""
    shape = unoccluded.shape
    if unoccluded.dtype == bool and weighting == "cosine":
        w = ws.get("bent_w32", shape, np.float32)
        np.multiply(unoccluded, np.float32(1.0 / BENT_QUANTUM), out=w)
        return w
    w = ws.get("bent_w64", shape, np.float64)
    np.copyto(w, unoccluded)
    if weighting == "uniform":
        cos = ws.get("bent_cos", shape, np.float64)
        np.multiply(directions[0], normal[0], out=cos, dtype=np.float64)
        tmp = ws.get("bent_t64", shape, np.float64)
        for j in (1, 2):
            np.multiply(directions[j], normal[j], out=tmp, dtype=np.float64)
            cos += tmp
        w *= cos
    w *= 1.0 / BENT_QUANTUM  # exact: a power of 2
    return w


def bent_vectors(directions, unoccluded, weighting, normal):
    """Each ray's contribution to the bent normal, in units of :data:`BENT_QUANTUM`.

    Parameters
    ----------
    directions : (3, ...) float32
        Unit ray directions, components first.
    unoccluded : (...) bool or float64
        ``1 - occ(w) W(t)``: 1 on a miss, 0 on a counted hit, ``(t / radius)^2`` on a hit with
        ``falloff="quadratic"`` (1 minus the hit weight); bool for ``falloff="none"``.
    weighting : {"cosine", "uniform"}
        ``"uniform"`` rays are weighted by their cosine ``w . n`` (their density lacks it).
    normal : (3, ...) float32
        The hemisphere's normal, broadcast against a direction's component (used for
        ``"uniform"`` only).

    Returns
    -------
    (3, ...) int64
        ``rint(w_j (1 - occ W) [w . n] / BENT_QUANTUM)``, the same values
        :func:`trace_task` sums.

    Notes
    -----
    The mean over cosine-distributed rays (density ``cos / pi``) of ``(1 - occ W) w``
    estimates ``(1/pi) integral of (1 - occ(w) W(t)) w (n . w) dw``; over uniform ones
    (``1 / (2 pi)``), that of ``(1 - occ W) (n . w) w`` estimates ``1/(2 pi)`` times it:
    either way a positive multiple of the unoccluded moment, whose direction is the bent normal.
    """
    unoccluded = np.asarray(unoccluded)
    if unoccluded.dtype != bool:
        unoccluded = unoccluded.astype(np.float64)
    ws = Workspace()
    w = _bent_weight(directions, unoccluded, weighting, normal, ws)
    out = np.empty(directions.shape, dtype=np.int64)
    for j in range(3):
        out[j] = np.rint(directions[j] * w)
    return out


def _bent_task_sums(directions, unoccluded, weighting, normal, ws) -> np.ndarray:
    """``bent_vectors(...)`` summed over the Sobol' axis: (P, M, 3) int64, exact. The three
    components go through each pass together (one NumPy call per pass: fewer calls contend
    less for the GIL with the generating thread)."""
    m, n, p = unoccluded.shape
    w = _bent_weight(directions, unoccluded, weighting, normal, ws)
    tmp = ws.get("bent_t" + w.dtype.char, directions.shape, w.dtype)
    np.multiply(directions, w, out=tmp)
    np.rint(tmp, out=tmp)
    out = np.zeros((3, m, p), dtype=np.int64)
    for a in range(0, n, _BENT_RUN):  # exact float64 sums of at most 2**15 integers
        out += np.add.reduce(tmp[:, :, a:a + _BENT_RUN], axis=2, dtype=np.float64).astype(
            np.int64)
    return out.transpose(2, 1, 0)


def _hit_counts(ids: np.ndarray) -> np.ndarray:
    """Hits per (replicate, point) of OCCLUDED results ``ids`` (M, n, P) int32, 0 on a hit and
    -1 on a miss (embreex's values, whatever the geometry): ``n + sum`` over the sample axis,
    exact integers. Short axes are summed as rows of (M, P) (a reduction over the middle axis,
    or ``count_nonzero`` of ``ids >= 0``, measured 1.3x and 1.8x slower)."""
    n = ids.shape[1]
    if n > 64:
        acc = np.add.reduce(ids, axis=1)
        acc += n
    else:
        acc = ids[:, 0] + n
        for j in range(1, n):
            acc += ids[:, j]
    return acc


def trace_task(s: RaySetup, task):
    """Sum of hit weights per (point, replicate) for one task.

    Parameters
    ----------
    s : RaySetup
        The per-point inputs (:func:`make_setup`).
    task : (pts, k0, k1)
        As made by :func:`tasks`.

    Returns
    -------
    (P, M) float64
        Hits (``falloff="none"``) or ``W(r) = 1 - r^2`` of the hits, ``r = t / radius``
        (lecture slide "per-sample attenuation factor"), summed over the task's samples.
    (P, M, 3) int64
        Only with ``s.bent_normal`` (then the two as a tuple): the sums of
        :func:`bent_vectors` over the task's samples, in units of :data:`BENT_QUANTUM`.
    """
    pts, k0, k1 = task
    ws = _WORKSPACE
    with _GEN_LOCK:  # one generator at a time: see _GEN_LOCK
        o, d = task_rays(s, pts, k0, k1, ws)
    embree = s.scene.embree
    tfar = ws.get("tfar", (len(o),), np.float32)
    tfar.fill(s.radius)  # refilled every task: INTERSECT overwrites it
    shape = (s.replicates, k1 - k0, len(pts))
    if s.falloff == "none":
        ids = embree.run(o, d, dists=tfar, query="OCCLUDED")  # int32: 0 on a hit, -1 on a miss
        sums = _hit_counts(ids.reshape(shape)).T.astype(np.float64)
        if not s.bent_normal:
            return sums
        unoccluded = ids.reshape(shape) < 0
    else:
        res = embree.run(o, d, dists=tfar, query="INTERSECT", output=1)
        t = res["tfar"].astype(np.float64)
        r = t / s.radius
        weight = np.where(res["primID"] >= 0, 1.0 - r * r, 0.0)  # lecture: W(r) = 1 - r^2
        sums = weight.reshape(shape).sum(axis=1).T
        if not s.bent_normal:
            return sums
        unoccluded = 1.0 - weight.reshape(shape)
    directions = d.T.reshape((3,) + shape)  # a view: d is the transpose of a (3, n) array
    normal = np.take(s.frame[2], pts, axis=1)[:, None, None, :]  # (3, 1, 1, P)
    return sums, _bent_task_sums(directions, unoccluded, s.weighting, normal, ws)


def tasks(active: np.ndarray, replicates: int, k0: int, k1: int,
          tuning: RayTuning = DEFAULT_TUNING):
    """Tasks ``(point indices, k0, k1)`` of at most ~``tuning.task_rays`` rays each.

    Parameters
    ----------
    active : (P,) int
        The points to trace, in order.
    replicates : int
        ``M``, the replicates per point (each traces the same Sobol' range).
    k0, k1 : int
        Sobol' points ``k0:k1`` of each replicate.
    tuning : RayTuning
        Gives the task size ``task_rays`` (no answer depends on it).

    Yields
    ------
    (pts, k0, k1)
        Runs of ``active``; a point whose samples alone exceed a task is split over several.
    """
    per = max(1, tuning.task_rays // (replicates * (k1 - k0)))
    for a in range(0, len(active), per):
        pts = active[a : a + per]
        # split the sample range too when one point alone exceeds a task
        step = max(1, tuning.task_rays // (replicates * len(pts)))
        for j0 in range(k0, k1, step):
            yield pts, j0, min(j0 + step, k1)


def trace_sums(s: RaySetup, active: np.ndarray, k0: int, k1: int, sums: np.ndarray, *,
               bar=None, tuning: RayTuning = DEFAULT_TUNING, bent_sums=None) -> None:
    """Add the hit weights of Sobol' points ``k0:k1`` of points ``active`` to ``sums``.

    Parameters
    ----------
    s : RaySetup
        The per-point inputs (:func:`make_setup`).
    active : (P,) int
        Points to trace.
    k0, k1 : int
        The Sobol' point range of each replicate, ``0 <= k0 < k1``.
    sums : (N, M) float64
        Per (point, replicate) sums, updated in place, in task order (deterministic).
    bar : tqdm progress bar, optional
        Updated with the rays traced.
    tuning : RayTuning
        The task size (no answer depends on it).
    bent_sums : (N, M, 3) int64, optional
        With ``s.bent_normal`` (then required): the bent-vector sums, updated in place.
    """
    if s.bent_normal and bent_sums is None:
        raise ValueError("bent_sums must be given for a setup with bent_normal=True")
    todo = list(tasks(active, s.replicates, k0, k1, tuning))
    for (pts, j0, j1), part in zip(
        todo, raytrace.map_ordered(functools.partial(trace_task, s), todo)
    ):
        if s.bent_normal:
            part, vec = part
        if pts[-1] - pts[0] == len(pts) - 1:  # a run of points: add in place
            sums[pts[0] : pts[-1] + 1] += part
            if s.bent_normal:
                bent_sums[pts[0] : pts[-1] + 1] += vec
        else:  # adaptive stages: gather, add, scatter
            sums[pts] += part
            if s.bent_normal:
                bent_sums[pts] += vec
        if bar is not None:
            bar.update(part.size * (j1 - j0))
