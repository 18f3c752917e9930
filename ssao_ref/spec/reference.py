"""Specification of the ray-traced reference: one point's estimate, traced without Embree.

The fast reference (:func:`ssao_ref.reference_ao`, :func:`ssao_ref.reference_ao_at`) traces
millions of float32 rays on Embree. This module states what it computes for **one point**, as
plain float64 code in the names of its docstrings (:mod:`ssao_ref.reference.estimator`,
``qmc``, ``rays``, ``origins``), and traces each ray with trimesh's pure-NumPy triangle
intersector (:func:`trimesh.ray.ray_triangle.ray_triangle_id`), another ray engine:

1. The estimand (DESIGN.md, "The reference estimands"):
   ``O = integral over the hemisphere of occ(w) W(t(w)) p(w) dw``, ``p = cos(theta) / pi``
   (``weighting="cosine"``) or ``1 / (2 pi)`` (``"uniform"``), ``occ(w) = [t(w) < radius]``,
   ``W = 1`` (``falloff="none"``) or ``1 - (t / radius)^2`` (``"quadratic"``, the lecture's
   per-sample attenuation), ``t(w)`` the first hit distance along ``w``
   (:func:`hit_weight`).
2. Randomized QMC with ``M = min(REPLICATES, samples)`` replicates of ``n = samples // M``
   points: the first ``n`` unscrambled 2D Sobol' points ``(u1, u2)``
   (:func:`ssao_ref.reference.qmc.sobol_points`), each replicate ``j`` shifted by its
   Cranley-Patterson rotation ``(s1_j, phi_j)`` of ``(seed, index, j)``
   (:func:`ssao_ref.reference.qmc.cranley_patterson_shifts`): ``u1' = frac(u1 + s1_j)``,
   azimuth ``phi = 2 pi u2 + phi_j`` (:func:`shifted_points`).
3. The hemisphere map of the weighting's inverse CDF, so that a ray's estimator is its hit
   weight (:func:`hemisphere_direction`): cosine (Malley) ``r = sqrt(u1')``,
   ``z = sqrt(1 - u1')``; uniform ``z = 1 - u1'``, ``r = sqrt(u1' (2 - u1'))``;
   ``w = r cos(phi) t1 + r sin(phi) t2 + z n`` in Duff et al.'s frame (:func:`tangent_frame`).
4. The ray origin ``o = p + d v + a n`` (:func:`ray_origin`): ``v`` a unit direction into
   free space, ``c = u (32 S) + e_p`` (:func:`origin_bound`; ``u = 2**-24``, ``S`` the largest
   coordinate of the point or the scene in Embree's frame, ``e_p`` the point's own error),
   ``d = c / max(facing, 1/8)``, ``a = max(0, c - d v . n)``. The origin is where the fast
   code starts its rays; it exists because Embree is float32, and the specification keeps it
   so that both trace the same rays (hit distances are measured from ``o``).
5. The estimate is the mean of the replicate means, its standard error their sample standard
   deviation over ``sqrt(M)``, at least :func:`ssao_ref.reference.estimator.stderr_floor`
   strictly between 0 and 1 (0.5 for a single sample) (:func:`replicate_estimate`).
6. The bent normal (``bent_normal=True`` of the fast code; the specification always traces
   it): each ray's unoccluded vector ``(1 - occ(w) W(t)) w``, times ``w . n`` for
   ``weighting="uniform"`` rays (:func:`unoccluded_vector`); ``V_j`` the mean vector of
   replicate ``j``, ``V`` their mean, ``b = V / |V|``, and its standard error in degrees
   ``sqrt(sum_j |(I - b b^T)(V_j - V)|^2 / (M (M - 1))) / |V|`` (the delta method on the
   replicates' covariance); zero and 180 degrees where ``V = 0``, 180 where fewer than two
   ``V_j`` are non-zero or the spread is 0 (:func:`bent_normal_from_replicates`). The fast code sums each ray's vector in
   fixed point (multiples of ``2**-38``, so that the sums are exact in any order); this
   specification sums the float64 vectors.

The ray engine (:func:`first_hits`): in float64 world coordinates, each ray's candidate
triangles are tested by trimesh's narrow phase (ray-plane intersection, then barycentric
containment with trimesh's tolerance ``1e-13``), and the nearest hit at ``0 < t < radius`` is
the ray's. Two things of trimesh's are replaced, each for a stated reason:

- its broad phase is an r-tree (``rtree``, not a dependency here): instead each ray is given
  the triangles whose bounding box, padded by ``2**-30 (max |vertex| + |o|)`` (more than
  float64's rounding of the slab test), its segment ``[0, radius]`` crosses
  (``_candidates``): a superset of the triangles it meets, so this changes no hit;
- its ray-plane test calls a ray parallel to a plane when ``|d . n| <= 1e-5``, so a ray within
  1e-5 rad of grazing a face would miss it (~1e-5 of the hemisphere per face, far more than
  Embree's float32 rounding): the plane normals given to it are scaled by
  ``_NORMAL_SCALE``, which moves the cut to ``|cos| <= 1e-11``.

Public: :func:`reference_point_spec` (a point), :func:`reference_pixel_spec` (a G-buffer
pixel, the same point, normal, free direction and seed index as :func:`ssao_ref.reference_ao`),
:class:`RayTrace` (each ray, for :mod:`ssao_ref.explain`), and the steps above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from trimesh.ray import ray_triangle

from .._validation import check_choice, check_int, check_real
from ..reference import origins, qmc
from ..reference.estimator import REPLICATES, ReferenceParams, stderr_floor
from ..reference.surface import mesh_surface

__all__ = [
    "RayTrace",
    "reference_point_spec",
    "reference_pixel_spec",
    "embree_frame",
    "origin_bound",
    "ray_origin",
    "tangent_frame",
    "shifted_points",
    "hemisphere_direction",
    "first_hits",
    "hit_weight",
    "replicate_estimate",
    "unoccluded_vector",
    "bent_normal_from_replicates",
    "bent_normal_eye",
]

_P = ReferenceParams  # the defaults are the reference stage's

#: trimesh's ``planes_lines`` calls a ray parallel to a plane when ``|d . n| <= 1e-5``; plane
#: normals scaled by 2**20 (exact) move that cut to ``|cos| <= 9.5e-12``.
_NORMAL_SCALE = 2.0**20

#: Padding of the triangles' bounding boxes in the broad phase, relative to
#: ``max |vertex| + |o|``: float64 rounds the slab test's distances by ~1e-16 of that.
_BOX_PAD_REL = 2.0**-30

#: Reported standard error with a single sample (the estimator's: the largest standard
#: deviation of one [0, 1]-valued sample).
_SINGLE_SAMPLE_STDERR = 0.5


@dataclass(frozen=True, eq=False)
class RayTrace:
    """One point's rays and what they met, in ray order (replicate, then Sobol' index).

    Parameters
    ----------
    point, normal, towards : (3,) float64
        World-space point, unit normal (the hemisphere's) and unit free direction ``v``.
    t1, t2 : (3,) float64
        The tangent frame (:func:`tangent_frame`), ``t1 x t2 = normal``.
    bound : float
        The error bound ``c`` (:func:`origin_bound`).
    origin : (K, 3) float64
        Each ray's origin (all equal: ``point + d towards + a normal``).
    direction : (K, 3) float64
        Unit directions.
    replicate : (K,) int64
        The replicate ``j`` of each ray, ``0 <= j < M``.
    sobol_index : (K,) int64
        Its Sobol' point ``i``, ``0 <= i < n``.
    u1 : (K,) float64
        The shifted first coordinate ``frac(u1_i + s1_j)``.
    phi : (K,) float64
        The azimuth ``2 pi u2_i + phi_j`` (radians).
    t : (K,) float64
        Distance from the origin to the first hit closer than the radius; ``inf`` on a miss
        (nothing hit at ``t < radius``).
    face : (K,) int64
        The face first hit (one of them where the ray meets a shared edge), ``-1`` on a miss.
    occluded : (K,) bool
        ``t < radius``: the ray is blocked.
    weight : (K,) float64
        The ray's estimator ``occ(w) W(t)``: 0, 1, or ``1 - (t / radius)^2``.
    replicate_means : (M,) float64
        The mean weight of each replicate.
    bent_vector : (K, 3) float64
        Each ray's unoccluded vector (:func:`unoccluded_vector`).
    replicate_bent : (M, 3) float64
        The mean unoccluded vector of each replicate.
    bent_normal : (3,) float64
        The bent normal, world space (zero where no ray got through).
    bent_normal_stderr_deg : float
        Its standard error in degrees (:func:`bent_normal_from_replicates`).
    """

    point: np.ndarray
    normal: np.ndarray
    towards: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    bound: float
    origin: np.ndarray
    direction: np.ndarray
    replicate: np.ndarray
    sobol_index: np.ndarray
    u1: np.ndarray
    phi: np.ndarray
    t: np.ndarray
    face: np.ndarray
    occluded: np.ndarray
    weight: np.ndarray
    replicate_means: np.ndarray
    bent_vector: np.ndarray | None = None
    replicate_bent: np.ndarray | None = None
    bent_normal: np.ndarray | None = None
    bent_normal_stderr_deg: float | None = None


# ------------------------------------------------------------------------------- the steps
def embree_frame(vertices):
    """``(shift, extent)``: Embree's frame (:func:`ssao_ref.reference.raytrace.build_scene`).

    ``shift`` is the centre of the vertices' bounding box; ``extent`` the largest absolute
    coordinate of the shifted vertices rounded to float32. Only the origin's error bound uses
    them (rounding errors scale with the coordinates Embree sees).

    Parameters
    ----------
    vertices : (V, 3) float
        The mesh's world-space vertices.

    Returns
    -------
    shift : (3,) float64
        The bounding box's centre.
    extent : float
        The largest absolute shifted coordinate, as float32 rounds it.
    """
    v = np.asarray(vertices, dtype=np.float64)
    shift = 0.5 * (v.min(axis=0) + v.max(axis=0))
    extent = float(np.max(np.abs((v - shift).astype(np.float32))))
    return shift, extent


def origin_bound(point, shift, extent, point_error=0.0):
    """``c = u (EMBREE_ERROR_ULPS S) + point_error``, ``S = max(|p - shift|_inf, extent)``.

    :func:`ssao_ref.reference.origins.error_bound`: the distance from a face plane within which
    Embree's float32 may put a point on the wrong side of it, plus the point's own error.

    Parameters
    ----------
    point : (3,) float64
        The world-space point.
    shift : (3,) float64
        Embree's frame shift (:func:`embree_frame`).
    extent : float
        The scene's largest shifted coordinate (:func:`embree_frame`).
    point_error : float
        The point's own error bound ``e_p`` (world units, >= 0).

    Returns
    -------
    float
        ``c`` (world units).
    """
    scale = max(float(np.max(np.abs(point - shift))), extent)
    return origins.UNIT_ROUNDOFF * origins.EMBREE_ERROR_ULPS * scale + point_error


def ray_origin(point, normal, towards, c, facing=None):
    """``o = p + d v + a n`` (:func:`ssao_ref.reference.origins.offset_origins`).

    ``d = c / max(facing, MIN_FACING)`` clears by ``c`` every face through ``p`` that ``v``
    sees at ``v . n_i >= facing`` (``MIN_FACING = 1/8`` when the faces are unknown,
    ``facing=None`` or nan); ``a = max(0, c - d v . n)`` clears the point's own plane.

    Parameters
    ----------
    point : (3,) float64
        ``p``, the world-space point.
    normal : (3,) float64
        ``n``, its unit normal.
    towards : (3,) float64
        ``v``, a unit direction into free space.
    c : float
        The error bound (:func:`origin_bound`).
    facing : float, optional
        The smallest ``v . n_i`` over the faces through ``p``; None or nan when unknown.

    Returns
    -------
    (3,) float64
        The ray origin ``o``.
    """
    f = origins.MIN_FACING if facing is None or not facing >= origins.MIN_FACING else facing
    d = c / f
    a = max(0.0, c - d * float(np.dot(towards, normal)))
    return point + d * towards + a * normal


def tangent_frame(n):
    """``t1, t2`` with ``t1 x t2 = n`` (Duff et al. 2017, "Building an orthonormal basis,
    revisited"), as :func:`ssao_ref.reference.qmc.tangent_frames` for one unit normal.

    Parameters
    ----------
    n : (3,) float64
        The unit normal.

    Returns
    -------
    t1, t2 : (3,) float64
        Unit tangents, orthogonal to each other and to ``n``.
    """
    sign = 1.0 if n[2] >= 0.0 else -1.0
    a = -1.0 / (sign + n[2])
    b = n[0] * n[1] * a
    t1 = np.array([1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]])
    t2 = np.array([b, sign + n[1] * n[1] * a, -n[1]])
    return t1, t2


def shifted_points(seed, index, replicates, n):
    """Each replicate's shifted Sobol' set: ``u1' = frac(u1 + s1_j)``, ``phi = 2 pi u2 + phi_j``.

    Parameters
    ----------
    seed : int
        The reference's seed (>= 0).
    index : int
        The point's id, seeding its shifts.
    replicates : int
        ``M``, the number of replicates (>= 1).
    n : int
        The Sobol' points per replicate (>= 1).

    Returns
    -------
    replicate, sobol_index : (M n,) int64
        Each ray's replicate ``j`` and Sobol' index ``i``.
    u1, phi : (M n,) float64
        The shifted first coordinate in ``[0, 1)`` and the azimuth (radians). Replicate-major
        (``j * n + i``), the fast code's order for one point.
    """
    m = max(0, math.ceil(math.log2(max(n, 1))))
    sobol = qmc.sobol_points(m)[:n]  # (n, 2): the first n points of the sequence
    s1, phi_shift = qmc.cranley_patterson_shifts(seed, np.array([index]), replicates)  # (M, 1)
    j, i = np.divmod(np.arange(replicates * n), n)
    u1 = sobol[i, 0] + s1[j, 0].astype(np.float64)
    u1 -= np.floor(u1)  # the toroidal shift
    phi = 2.0 * np.pi * sobol[i, 1] + phi_shift[j, 0].astype(np.float64)
    return j, i, u1, phi


def hemisphere_direction(u1, phi, weighting, t1, t2, n):
    """``w = r cos(phi) t1 + r sin(phi) t2 + z n`` for the weighting's inverse CDF.

    ``"cosine"``: ``r = sqrt(u1)``, ``z = sqrt(1 - u1)`` (Malley's method: pdf
    ``cos(theta) / pi``); ``"uniform"``: ``z = 1 - u1``, ``r = sqrt(u1 (2 - u1))`` (pdf
    ``1 / (2 pi)``). Either way ``r^2 + z^2 = 1``.

    Parameters
    ----------
    u1 : (K,) float64
        The shifted first coordinates, in ``[0, 1)``.
    phi : (K,) float64
        The azimuths (radians).
    weighting : {"cosine", "uniform"}
        The hemisphere's density.
    t1, t2 : (3,) float64
        The tangent frame (:func:`tangent_frame`).
    n : (3,) float64
        The unit normal.

    Returns
    -------
    (K, 3) float64
        The unit directions ``w``.
    """
    if weighting == "cosine":
        r, z = np.sqrt(u1), np.sqrt(1.0 - u1)
    else:
        r, z = np.sqrt(u1 * (2.0 - u1)), 1.0 - u1
    return ((r * np.cos(phi))[:, None] * t1 + (r * np.sin(phi))[:, None] * t2
            + z[:, None] * n)


def _candidates(lo, hi, o, d, t_max, pad):
    """Triangles whose bounding box ``[lo - pad, hi + pad]`` the segment ``o + t d``,
    ``0 <= t <= t_max``, meets (the slab test)."""
    t_lo = np.zeros(len(lo))
    t_hi = np.full(len(lo), t_max)
    inside = np.ones(len(lo), dtype=bool)
    for axis in range(3):
        if d[axis] == 0.0:
            inside &= (lo[:, axis] - pad <= o[axis]) & (o[axis] <= hi[:, axis] + pad)
            continue
        ta = (lo[:, axis] - pad - o[axis]) / d[axis]
        tb = (hi[:, axis] + pad - o[axis]) / d[axis]
        t_lo = np.maximum(t_lo, np.minimum(ta, tb))
        t_hi = np.minimum(t_hi, np.maximum(ta, tb))
    return np.flatnonzero(inside & (t_lo <= t_hi))


class _AllOf:
    """What trimesh's intersector asks of an r-tree: ``bounds`` and ``intersection(box)``.
    Every triangle given is a candidate (the candidates are chosen by :func:`_candidates`)."""

    def __init__(self, triangles):
        self.bounds = np.concatenate([triangles.min(axis=(0, 1)), triangles.max(axis=(0, 1))])
        self._ids = range(len(triangles))

    def intersection(self, box):
        return self._ids


def first_hits(vertices, faces, ray_origins, ray_directions, t_max=math.inf):
    """The first hit of each ray at ``0 < t < t_max``, by trimesh's NumPy triangle intersector.

    Parameters
    ----------
    vertices : (V, 3) float
        The mesh's world-space vertices.
    faces : (F, 3) int
        Its triangles (vertex indices); degenerate ones are never hit.
    ray_origins : (K, 3) float
        The rays' world-space origins.
    ray_directions : (K, 3) float
        Unit directions.
    t_max : float
        Hits count at ``t < t_max`` (``inf`` allowed): Embree's ``tfar``, the radius.

    Returns
    -------
    t : (K,) float64
        Distance to the nearest hit with ``0 < t < t_max`` (``inf`` where none: a miss).
    face : (K,) int64
        The face hit (one of them at a shared edge), ``-1`` where none.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    tri = v[f]  # (F, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(normal, axis=1)
    good = length > 0.0  # a degenerate face has no plane: never hit (as in Embree)
    normal[good] /= length[good, None]
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    scale = float(np.max(np.abs(v)))
    n_rays = len(ray_origins)
    t_out = np.full(n_rays, np.inf)
    face_out = np.full(n_rays, -1, dtype=np.int64)
    for k in range(n_rays):
        o = np.asarray(ray_origins[k], dtype=np.float64)
        d = np.asarray(ray_directions[k], dtype=np.float64)
        pad = _BOX_PAD_REL * (scale + float(np.max(np.abs(o))))
        cand = _candidates(lo, hi, o, d, t_max, pad)
        cand = cand[good[cand]]
        if cand.size == 0:
            continue
        hit_tri, _, loc = ray_triangle.ray_triangle_id(
            tri[cand], o[None], d[None], triangles_normal=normal[cand] * _NORMAL_SCALE,
            tree=_AllOf(tri[cand]), multiple_hits=True,
        )
        if len(hit_tri) == 0:
            continue
        t = (np.asarray(loc).reshape(-1, 3) - o) @ d
        ahead = (t > 0.0) & (t < t_max)
        if ahead.any():
            first = int(np.argmin(np.where(ahead, t, np.inf)))
            t_out[k], face_out[k] = t[first], cand[hit_tri[first]]
    return t_out, face_out


def hit_weight(t, radius, falloff):
    """``occ(w) W(t)``: ``[t < radius]`` times 1 (``"none"``) or ``1 - (t / radius)^2``
    (``"quadratic"``; 1 for ``radius = inf``).

    Parameters
    ----------
    t : (K,) float64
        The first-hit distances (inf on a miss).
    radius : float
        The occlusion radius (> 0, inf allowed).
    falloff : {"none", "quadratic"}
        The hit weight ``W``.

    Returns
    -------
    occluded : (K,) bool
        ``t < radius``.
    weight : (K,) float64
        Each ray's estimator, in ``[0, 1]``.
    """
    occluded = t < radius
    if falloff == "none":
        return occluded, occluded.astype(np.float64)
    r = np.where(occluded, t, 0.0) / radius
    return occluded, np.where(occluded, 1.0 - r * r, 0.0)


def replicate_estimate(weight, replicates, n):
    """Mean of the replicate means and its standard error.

    ``std(means, ddof=1) / sqrt(M)``, at least :func:`stderr_floor` ``(n, M)`` for an estimate
    strictly between 0 and 1; 0.5 for a single sample (``M = 1``).

    Parameters
    ----------
    weight : (M n,) float64
        Each ray's estimator, replicate-major.
    replicates : int
        ``M`` (>= 1).
    n : int
        The rays per replicate (>= 1).

    Returns
    -------
    estimate, stderr : float
        The mean of the replicate means, in ``[0, 1]``, and its standard error.
    means : (M,) float64
        Each replicate's mean.
    """
    means = weight.reshape(replicates, n).mean(axis=1)
    estimate = float(means.mean())
    if replicates == 1:
        return estimate, _SINGLE_SAMPLE_STDERR, means
    stderr = float(means.std(ddof=1)) / math.sqrt(replicates)
    if 0.0 < estimate < 1.0:
        stderr = max(stderr, float(stderr_floor(n, replicates)))
    return estimate, stderr, means


def unoccluded_vector(direction, weight, weighting, normal):
    """Each ray's unoccluded vector, ``(1 - weight) w``, times the cosine for uniform rays.

    The cosine factor is ``w . n``, for ``weighting="uniform"``.

    ``1 - weight`` is 1 on a miss, 0 on a counted hit and ``(t / radius)^2`` on a hit with the
    quadratic falloff: what the hit leaves open. A cosine-distributed ray's mean of
    ``(1 - weight) w`` estimates ``(1/pi) integral of (1 - occ W) w (n . w) dw``; a uniform
    ray (density ``1 / (2 pi)``) needs the cosine as a factor.

    Parameters
    ----------
    direction : (K, 3) float64
        The rays' unit directions ``w``.
    weight : (K,) float64
        Their estimators ``occ(w) W(t)``.
    weighting : {"cosine", "uniform"}
        The rays' hemisphere density.
    normal : (3,) float64
        The unit normal ``n``.

    Returns
    -------
    (K, 3) float64
        The rays' unoccluded vectors.
    """
    u = 1.0 - np.asarray(weight, dtype=np.float64)
    if weighting == "uniform":
        u = u * (direction @ normal)
    return u[:, None] * direction


def bent_normal_from_replicates(replicate_bent):
    """``(b, stderr_deg)`` from the replicates' mean vectors ``V_j`` (M, 3).

    ``V = mean_j V_j``, ``b = V / |V|``; ``stderr_deg = degrees(sqrt(sum_j |P (V_j - V)|^2 /
    (M (M - 1))) / |V|)``, ``P = I - b b^T``, at most 180. Where ``V = 0`` (no ray got
    through): ``b = 0`` and 180; where fewer than two ``V_j`` are non-zero (``M = 1``, or one
    replicate's rays alone got through) or the spread is 0: 180 (nothing to estimate it from).

    Parameters
    ----------
    replicate_bent : (M, 3) float
        ``V_j``, each replicate's mean unoccluded vector.

    Returns
    -------
    b : (3,) float64
        The unit bent normal (zero where ``V = 0``).
    stderr_deg : float
        Its standard error in degrees, in ``[0, 180]``.
    """
    v_j = np.asarray(replicate_bent, dtype=np.float64)
    m = len(v_j)
    v = v_j.mean(axis=0)
    length = float(np.linalg.norm(v))
    if not length > 0.0:
        return np.zeros(3), 180.0
    b = v / length
    if np.count_nonzero(np.any(v_j != 0.0, axis=1)) < 2:
        return b, 180.0
    dev = v_j - v
    dev = dev - np.outer(dev @ b, b)  # the part of each deviation that turns b
    spread = math.sqrt(float(np.sum(dev * dev)) / (m * (m - 1)))
    if not spread > 0.0:
        return b, 180.0
    return b, min(math.degrees(spread / length), 180.0)


# ------------------------------------------------------------------------------- public API
def _unit(v, name):
    v = np.asarray(v, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite 3-vector, got {v!r}")
    length = float(np.linalg.norm(v))
    if not length > 1e-12:
        raise ValueError(f"{name} must be non-zero, got {v!r}")
    return v / length


def _mesh(mesh):
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"mesh must have (V, 3) vertices and (F, 3) faces, got "
                         f"{vertices.shape} and {faces.shape}")
    if len(faces) == 0 or not np.all(np.isfinite(vertices)):
        raise ValueError("mesh must have at least one face and finite vertices")
    return vertices, faces


def reference_point_spec(mesh, point, normal, towards, *, radius=_P.radius, samples=_P.samples,
                         weighting=_P.weighting, falloff=_P.falloff, seed=_P.seed, index=0,
                         point_error=0.0, facing=None, bent_normal=_P.bent_normal):
    """The reference's estimate at one point, traced with trimesh's intersector.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        World-space occluders (``vertices (V, 3)``, ``faces (F, 3)``), finite.
    point : (3,) float
        The world-space point.
    normal : (3,) float
        Its normal (normalised here): the hemisphere's.
    towards : (3,) float or None
        A direction into free space (normalised here); ``None``: the rule of
        :func:`ssao_ref.reference_ao_at` (at a mesh vertex, from the faces around it, with their
        ``facing``; elsewhere the normal).
    radius, samples, weighting, falloff, seed
        As in :func:`ssao_ref.reference_ao_at` (a fixed ``samples``: no adaptive stages).
    index : int
        The point's id, seeding its shifts: its position in a :func:`reference_ao_at` batch,
        ``y * W + x`` for a G-buffer pixel.
    point_error : float
        The point's own error bound ``e_p`` (world units), added to the origin's bound: 0 for an
        exact point, ``2 u |p|_inf`` for a float32 point given to :func:`reference_ao_at`,
        ``GBUFFER_ERROR_ULPS u |p_eye|_inf`` for a rasterized G-buffer pixel.
    facing : float, optional
        The smallest ``v . n_i`` over the faces through the point (with ``towards``).
    bent_normal : bool
        Accepted for the reference stage's table; the trace always carries the bent normal
        (step 6).

    Returns
    -------
    estimate : float
        The occlusion estimate, in ``[0, 1]``.
    stderr : float
        Its standard error.
    trace : RayTrace
        Every ray and what it met.
    """
    vertices, faces = _mesh(mesh)
    radius = check_real(radius, "radius", positive=True, allow_inf=True)
    samples = check_int(samples, "samples", minimum=1)
    check_choice(weighting, "weighting", ("cosine", "uniform"))
    check_choice(falloff, "falloff", ("none", "quadratic"))
    seed = check_int(seed, "seed", minimum=0)
    index = check_int(index, "index", minimum=0)
    p = np.asarray(point, dtype=np.float64).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValueError(f"point must be a finite 3-vector, got {point!r}")
    n = _unit(normal, "normal")
    if towards is None:
        tw, fc = origins.vertex_free_directions(vertices, faces, p[None], n[None])
        v, facing = tw[0], float(fc[0])
    else:
        v = _unit(towards, "towards")

    shift, extent = embree_frame(vertices)
    c = origin_bound(p, shift, extent, point_error)
    o = ray_origin(p, n, v, c, facing)
    t1, t2 = tangent_frame(n)

    replicates = min(REPLICATES, samples)
    per = samples // replicates  # Sobol' points per replicate
    j, i, u1, phi = shifted_points(seed, index, replicates, per)
    w = hemisphere_direction(u1, phi, weighting, t1, t2, n)
    origin = np.repeat(o[None], len(w), axis=0)
    t, face = first_hits(vertices, faces, origin, w, t_max=radius)
    occluded, weight = hit_weight(t, radius, falloff)
    estimate, stderr, means = replicate_estimate(weight, replicates, per)
    vec = unoccluded_vector(w, weight, weighting, n)
    replicate_bent = vec.reshape(replicates, per, 3).mean(axis=1)
    bent, bent_err = bent_normal_from_replicates(replicate_bent)
    trace = RayTrace(point=p, normal=n, towards=v, t1=t1, t2=t2, bound=c, origin=origin,
                     direction=w, replicate=j, sobol_index=i, u1=u1, phi=phi, t=t,
                     face=face, occluded=occluded,
                     weight=weight, replicate_means=means, bent_vector=vec,
                     replicate_bent=replicate_bent, bent_normal=bent,
                     bent_normal_stderr_deg=bent_err)
    return estimate, stderr, trace


def reference_pixel_spec(mesh, gbuffer, y, x, *, layer=_P.layer, radius=_P.radius,
                         samples=_P.samples, weighting=_P.weighting, falloff=_P.falloff,
                         seed=_P.seed, target=_P.target, target_stderr=None,
                         bent_normal=_P.bent_normal):
    """The mesh reference of one G-buffer pixel, as :func:`ssao_ref.reference_ao` traces it.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The world-space scene.
    gbuffer : GBuffer
        The scene's G-buffer (its camera gives the world frame).
    y, x : int
        The pixel.
    layer, radius, samples, weighting, falloff, seed
        As in :func:`ssao_ref.reference_ao` (``target="mesh"`` only; ``target_stderr`` must be
        None: adaptive stages are not specified here), so
        ``reference_pixel_spec(mesh, gb, y, x, **dataclasses.asdict(params))`` runs a scene's
        ``[effects.reference]`` table with the mesh target.
    target : {"mesh"}
        The surface traced: only the mesh is specified here.
    target_stderr : None
        Must be None (adaptive stages are not specified here).
    bent_normal : bool
        Accepted for the table; the trace always carries the bent normal, in world space
        (:func:`bent_normal_eye` gives the fast code's eye-space one).

    Returns
    -------
    estimate, stderr : float
        0 and 0 for an empty pixel, or a pixel of a depth buffer whose ray misses the mesh.
    trace : RayTrace or None
        None where nothing is traced.

    Notes
    -----
    The point is the layer's ``position``, normal its ``normal``, both taken to world space by
    ``camera.world_from_eye``; free space is towards the eye; the point's own error is
    ``GBUFFER_ERROR_ULPS u |p_eye|_inf``. A G-buffer read from a depth buffer (one with
    ``depth_error``) has its surface found on the mesh
    (:func:`ssao_ref.reference.surface.mesh_surface`, an Embree query): that hit's point and
    face normal, with no error of its own. The seed index is ``y * W + x``.
    """
    if target != "mesh":
        raise ValueError(f"target must be 'mesh' (the specification traces the mesh), "
                         f"got {target!r}")
    if target_stderr is not None:
        raise ValueError("target_stderr must be None: adaptive sampling is not specified here")
    h, w = gbuffer.shape
    layer = check_int(layer, "layer", minimum=0, maximum=gbuffer.layers - 1)
    y = check_int(y, "y", minimum=0, maximum=h - 1)
    x = check_int(x, "x", minimum=0, maximum=w - 1)
    index = y * w + x
    if not np.isfinite(gbuffer.depth[layer, y, x]):
        return 0.0, 0.0, None
    m = gbuffer.camera.world_from_eye
    rot, eye = m[:3, :3], m[:3, 3]
    if gbuffer.depth_error is not None:
        vertices, faces = _mesh(mesh)
        surface = mesh_surface(vertices, faces, gbuffer, layer=layer)
        k = int(np.searchsorted(surface.pixels, index))
        if surface.face[k] < 0:  # the pixel's ray misses the mesh: not traced
            return 0.0, 0.0, None
        point, normal, point_error = surface.points[k], surface.normals[k], 0.0
        towards = eye - point
    else:
        pos_eye = gbuffer.position[layer, y, x].astype(np.float64)
        nrm_eye = _unit(gbuffer.normal[layer, y, x], "gbuffer.normal")
        point = rot @ pos_eye + eye
        normal = rot @ nrm_eye
        towards = rot @ (-pos_eye / np.linalg.norm(pos_eye))  # the segment to the eye is free
        point_error = (origins.UNIT_ROUNDOFF * origins.GBUFFER_ERROR_ULPS
                       * float(np.max(np.abs(pos_eye))))
    return reference_point_spec(mesh, point, normal, towards, radius=radius, samples=samples,
                                weighting=weighting, falloff=falloff, seed=seed, index=index,
                                point_error=point_error)


def bent_normal_eye(trace, camera):
    """The trace's world-space bent normal in ``camera``'s eye space, as
    :func:`ssao_ref.reference_ao` reports it: ``eye_from_world[:3, :3] @ b``.

    Parameters
    ----------
    trace : RayTrace
        A trace of :func:`reference_point_spec` or :func:`reference_pixel_spec`.
    camera : Camera
        The camera whose eye space is wanted.

    Returns
    -------
    (3,) float64
        The unit eye-space bent normal (zero where no ray got through).
    """
    return camera.eye_from_world[:3, :3] @ trace.bent_normal
