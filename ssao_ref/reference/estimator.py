"""Ray-traced ground-truth ambient occlusion with explicit estimands and honest error bars.

The reference is what every screen-space kernel in this package is measured against, so it
takes the estimand as parameters (DESIGN.md, "The reference estimands"):

- ``weighting="cosine"``: ``O = (1/pi) * integral over the hemisphere of occ(w) cos(theta) dw``
  (Lambertian AO, what GTAO estimates [2]_);
  ``weighting="uniform"``: ``O = (1/2pi) * integral of occ(w) dw`` (what HBAO's
  ``AO = sin(theta_H) - sin(theta_T)`` integrates over directions [1]_, lecture slide
  "Calculate AO from those angles").
- ``radius``: a hit counts only at distance ``t < radius``.
- ``falloff="none"``: a hit counts 1; ``falloff="quadratic"``: a hit counts
  ``W(r) = 1 - r^2``, ``r = t / radius`` (lecture slide "per-sample attenuation factor").
- ``target="mesh"`` traces the mesh; ``target="heightfield"`` traces the G-buffer's layer-0
  depth closed into a view-space height field (:func:`ssao_ref.reference.heightfield.heightfield_mesh`).

The defaults of :func:`reference_ao` and :func:`reference_ao_at` are the fields of
:class:`ReferenceParams` (the render graph's ``[effects.reference]`` table), written once.

Sampling
--------
Randomized quasi-Monte Carlo with independent replicates [3]_ (:mod:`ssao_ref.reference.qmc`). Each
point gets :data:`REPLICATES` independent Cranley-Patterson rotations (uniform random toroidal
shifts) of one 2D Sobol' point set of ``samples // REPLICATES`` points; the shifts come from a
counter-based hash of ``(seed, point index, replicate)``, so pixels are decorrelated, the
result is deterministic for a seed, and a point's value does not depend on which other points
are traced with it. Each shifted set is mapped to the hemisphere by the weighting's own
inverse CDF (cosine: ``r = sqrt(u1)``, Malley's method; uniform: ``cos(theta) = 1 - u1``), so
the per-ray estimator is just the hit weight. The estimate is the mean of the replicate means
and the standard error is their sample standard deviation over ``sqrt(REPLICATES)``: an
unbiased variance estimate for any integrand, which is what makes the error bar honest (QMC's
own error has no such estimate).

Ray origins
-----------
embreex starts rays at ``tnear = 0``, so a ray leaving a surface point hits that surface at
``t ~ 0``; a ``tnear`` offset would also drop true contact occluders (a wall through the point
is hit at ``t = 0`` too). Origins are moved off the point into free space by a distance derived
from float32 error bounds (:mod:`ssao_ref.reference.origins`): ``o = p + d v + a n``, ``v`` a direction
into free space, so that ``o`` clears *every* face through the point (at a crease, the other
face too) by the bound, not only the point's own plane. The hemisphere stays the normal's, so
geometry that touches the point still occludes: a wall through a floor point is hit at
``t ~ d``. Free space is

- for a G-buffer point (:func:`reference_ao`): the direction to the eye (a layer-0 point is
  visible, so the segment to the eye is empty; a deeper layer's point is seen from the same
  side, where its camera-facing normal points, and the move is a few hundred ulps: free unless
  another surface lies that close);
- for :func:`reference_ao_at`: ``towards`` when given (e.g. the direction to a viewer); without
  it, at points equal to a mesh vertex, the normalised sum of the point's normal and the
  distinct normals of the faces around the vertex (their winding's side); elsewhere the normal
  itself, which clears the point's own face and convex edges but not a concave crease the point
  lies on (pass ``towards`` for those).

Bent normal
-----------
With ``bent_normal=True`` the same rays also estimate the bent normal, the cosine-weighted
mean unoccluded direction ``b = normalize(integral of (1 - occ(w) W(t(w))) w (n . w) dw)``
with the same radius rule: a ray unoccluded (a miss, or a hit at ``t >= radius``) counts 1, a
counted hit ``1 - W``: 0 with ``falloff="none"``, ``(t / radius)^2`` with ``"quadratic"``
(the part of the direction the falloff leaves open). Cosine-distributed rays estimate the
integral by the mean of ``(1 - occ W) w``; ``weighting="uniform"`` rays weight that by their
cosine ``w . n``. Each ray's vector is summed in fixed point
(:data:`ssao_ref.reference.rays.BENT_QUANTUM`, exact, so the sums are the same in any task
order). With ``V_j`` the mean vector of replicate ``j`` and ``V`` their mean,
``b = V / |V|`` and its standard error is ``sqrt(sum_j |P (V_j - V)|^2 / (M (M - 1))) / |V|``
radians, ``P = I - b b^T``: the replicates' unbiased covariance of ``V`` (what makes the
occlusion's error bar honest, the same ``M - 1`` degrees of freedom) carried through
``normalize`` to first order (the delta method), the root-mean-square of the angle between
``b`` and the true direction. For a round error the angle over this is Rayleigh distributed
with ``P(angle > k stderr) = exp(-k^2)`` (1.8% beyond 2, 0.01% beyond 3) when the spread is
known; estimated from 8 replicates (``2 x 7`` degrees of freedom) the tail is
``P(F(2, 14) > k^2) = (1 + k^2 / 7)^-7``: 4.2% beyond 2, 0.31% beyond 3 (measured over 300
seeds on the closed forms of :mod:`ssao_ref.testing.closed_forms` at 4096 rays: the rms angle
within 3% of the rms error bar, 3-7% beyond 2). It is 180 degrees (nothing is known) where
fewer than two replicates saw an unoccluded ray (no spread across the hemisphere to estimate
it from: ``V = 0``, a single replicate, or one replicate's rays alone), and where the
replicates' vectors are exactly parallel; it is never 0 for a traced point.

Standard error floor
--------------------
The replicate spread can be exactly 0 for an estimate strictly between 0 and 1: each replicate
mean is a multiple of ``h = 1 / n`` (``n`` Sobol' points per replicate), and when all
:data:`REPLICATES` agree the spread says only that the true error is below the resolution
``h``. The reported standard error is at least ``h sqrt(2 / ((M + 2) (M + 3)))`` there
(:func:`stderr_floor`; ``0.135 h`` for ``M = 8``): the posterior standard deviation of ``O``
given ``M`` agreeing replicates, when a replicate's count takes the two integers next to
``n O`` with mean ``n O`` (a shifted net counts any interval of one coordinate that way) and
``O`` has a flat prior: the likelihood of ``x = n O - k`` is ``(1 - |x|)^M`` on ``(-1, 1)``,
whose variance is ``2 / ((M + 2)(M + 3))``. With ``falloff="quadratic"`` a replicate mean is
not quantized, but which rays hit still is, and the same floor is kept. Estimates of exactly 0
or 1 keep their spread (0 when every ray agrees: an open plane is exactly 0).

Performance
-----------
Ray generation and tracing live in :mod:`ssao_ref.reference.rays` (its docstring says where the time
goes); the Embree scene is cached by mesh contents (:func:`ssao_ref.reference.raytrace.cached_scene`),
so repeated calls on one scene skip the BVH build. A first call pays that build and nothing
else: it imports no SciPy (the Sobol' points are built in, :mod:`ssao_ref.reference.qmc`; importing
``scipy.stats.qmc`` cost 0.3-1.4 s) and tqdm only with ``progress=True``. Measured at 512x512,
64 rays per pixel, 102k triangles (``benchmarks/bench_reference.py --cold 9 --samples 64``,
medians of 9 fresh processes, over several runs): of a 0.80-0.88 s first call, 0.09-0.10 s is
the BVH build, 0.02 s the per-pixel setup (block by block, in one pass), 0.01 s the estimates
and the rest ray generation and tracing; raw embreex (build and ``OCCLUDED`` on the same rays)
takes 0.89-0.92x of the call.

References
----------
.. [1] L. Bavoil, M. Sainz, R. Dimitrov. Image-space horizon-based ambient occlusion.
   ACM SIGGRAPH 2008 Talks.
.. [2] J. Jimenez, X. Wu, A. Pesce, A. Jarabo. Practical real-time strategies for accurate
   indirect occlusion. SIGGRAPH 2016 Course: Physically Based Shading in Theory and Practice.
.. [3] A. B. Owen. Monte Carlo theory, methods and examples, ch. 17 (randomized QMC,
   replicated estimates).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._validation import (
    as_float_array,
    check_bool,
    check_choice,
    check_finite,
    check_int,
    check_real,
    check_tuning,
    count_and_first,
)
from ..raster.gbuffer import GBuffer
from ..raster.rasterizer import DegenerateTriangleWarning
from ..scene.meshes import mesh_arrays
from . import origins, rays, raytrace
from .heightfield import heightfield_mesh
from .rays import RayTuning
from .surface import mesh_surface

__all__ = [
    "ReferenceAO",
    "ReferenceParams",
    "ReferenceRays",
    "RayTuning",
    "reference_ao",
    "reference_ao_at",
    "reference_rays",
    "stderr_floor",
    "bent_normal_estimate",
    "UNKNOWN_DIRECTION_DEG",
    "heightfield_mesh",
    "REPLICATES",
    "SurfaceMismatchWarning",
    "MOSTLY_MISMATCHED",
]


class SurfaceMismatchWarning(UserWarning):
    """Pixels of a depth buffer whose depth matches no surface of the mesh within its bound."""

WEIGHTINGS = ("cosine", "uniform")
FALLOFFS = ("none", "quadratic")
TARGETS = ("mesh", "heightfield")

#: Independent randomized-QMC replicates per point. The standard error is estimated from their
#: spread with REPLICATES - 1 degrees of freedom (per-point relative noise ~1/sqrt(2 * 7) = 27%,
#: unbiased on average); more replicates make that estimate steadier but each replicate's
#: Sobol' set smaller, which loses some of the QMC variance reduction.
REPLICATES = 8

#: First adaptive stage, in points per replicate (8 replicates x 4 = 32 rays per point).
_ADAPTIVE_FIRST = 4

#: Reported stderr when a point has a single sample (no spread to estimate it from): the largest
#: standard deviation a single [0, 1]-valued sample can have, an honest upper bound.
_SINGLE_SAMPLE_STDERR = 0.5


@dataclass(frozen=True)
class ReferenceAO:
    """Ray-traced occlusion with its standard error.

    Parameters
    ----------
    occlusion : (N,) or (H, W) float64
        The estimate, 0 = open, 1 = fully blocked.
    stderr : (N,) or (H, W) float64
        Its standard error (0 where no sample was traced, i.e. empty pixels).
    samples : (N,) or (H, W) int64
        Rays traced for each point (0 for empty pixels).
    mismatch : (H, W) bool, optional
        For a G-buffer read from a depth buffer (one with ``depth_error``): covered pixels
        whose depth matches no surface of the mesh within the depth's own bound
        (:func:`ssao_ref.reference.surface.mesh_surface`). Such a pixel is traced from the
        mesh hit nearest to its depth, or not at all (occlusion 0, samples 0) where its ray
        misses the mesh. ``None`` otherwise.
    depth_offset : (H, W) float64, optional
        With ``mismatch``: the buffer's depth minus the mesh's at the point traced (> 0: the
        buffer lies behind the mesh); ``inf`` where the ray missed the mesh, 0 where empty.
    bent_normal : (N, 3) or (H, W, 3) float64, optional
        With ``bent_normal=True``: the unit bent normal (module docstring, "Bent normal"),
        world space for :func:`reference_ao_at`, eye space for :func:`reference_ao`; zero
        where nothing was traced or no ray got through. ``None`` otherwise.
    bent_normal_stderr_deg : (N,) or (H, W) float64, optional
        With ``bent_normal=True``: its standard error in degrees (the root-mean-square
        angular error, from the replicates; module docstring); 0 where nothing was traced,
        180 where the direction is unknown (no ray got through, a single replicate, or
        replicates that agree exactly). ``None`` otherwise.
    """

    occlusion: np.ndarray
    stderr: np.ndarray
    samples: np.ndarray
    mismatch: np.ndarray | None = None
    depth_offset: np.ndarray | None = None
    bent_normal: np.ndarray | None = None
    bent_normal_stderr_deg: np.ndarray | None = None


# ------------------------------------------------------------------------------- validation
def _check_mesh(mesh):
    """The rasterizer's mesh checks (mesh_arrays), at least one face, and the same treatment of
    triangles with a non-finite vertex: dropped, with one warning."""
    vertices, faces = mesh_arrays(mesh)
    if faces.size == 0:
        raise ValueError(f"mesh has no faces (vertices {vertices.shape}, faces {faces.shape})")
    if np.isfinite(vertices).all():  # the usual case: nothing to drop
        return vertices, faces
    finite = np.isfinite(vertices).all(axis=1)
    bad = ~finite[faces].all(axis=1)
    if bad.all():
        check_finite(vertices, "mesh.vertices")
    if bad.any():
        warnings.warn(
            f"reference: dropped {int(bad.sum())} triangle(s) of {len(faces)} with non-finite "
            "vertices",
            DegenerateTriangleWarning,
            stacklevel=4,
        )
        faces = faces[~bad]
    if not finite.all():
        vertices = np.where(finite[:, None], vertices, 0.0)  # unreferenced now; Embree wants finite
    return vertices, faces


def _check_options(radius, samples, weighting, falloff, seed, target_stderr):
    radius = check_real(radius, "radius", positive=True, allow_inf=True)
    samples = check_int(samples, "samples", minimum=1)
    check_choice(weighting, "weighting", WEIGHTINGS)
    check_choice(falloff, "falloff", FALLOFFS)
    seed = check_int(seed, "seed", minimum=0)
    if target_stderr is not None:
        target_stderr = check_real(target_stderr, "target_stderr", positive=True)
    return radius, samples, seed, target_stderr


def _unit_normals(normals: np.ndarray, name: str) -> np.ndarray:
    norm = rays.row_norms(normals)
    bad = ~(norm > 1e-12)
    if bad.any():
        first = int(np.argmax(bad))
        raise ValueError(
            f"{name} has {int(bad.sum())} zero-length vector(s); the first is at index {first}"
        )
    return normals / norm[:, None]


# ------------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class ReferenceParams:
    """Parameters of the ``reference`` stage, from a scene's ``[effects.reference]`` table.

    Parameters
    ----------
    radius : float
        In ``(0, inf]`` world units: a hit counts only at distance ``t < radius`` (default
        inf).
    samples : int
        Rays per pixel (>= 1; the cap with ``target_stderr``; default 256).
    weighting : {"cosine", "uniform"}
        The estimand's hemisphere weighting (default ``"cosine"``).
    falloff : {"none", "quadratic"}
        A hit at ``t`` counts 1, or ``1 - (t / radius)^2`` (default ``"none"``).
    target : {"mesh", "heightfield"}
        The surface traced: the mesh, or layer 0's depth closed into a height field.
    seed : int
        The sampling pattern (>= 0).
    target_stderr : float or None
        Adaptive sampling: trace until each pixel's standard error is below it (> 0), at most
        ``samples`` rays; None: exactly ``samples`` rays.
    layer : int
        The G-buffer layer whose surface is evaluated (>= 0; 0 for the height field).
    bent_normal : bool
        Also estimate the bent normal and its error bar in degrees.
    """

    radius: float = math.inf  # (0, inf] world units: a hit counts only at t < radius
    samples: int = 256  # [1, ~] rays per pixel (the cap with target_stderr)
    weighting: str = "cosine"  # "cosine" | "uniform"
    falloff: str = "none"  # "none" | "quadratic": a hit at t counts 1 - (t / radius)^2
    target: str = "mesh"  # "mesh" | "heightfield" (layer-0 depth closed into a height field)
    seed: int = 0  # [0, ~] sampling pattern
    target_stderr: float | None = None  # (0, ~] adaptive sampling target, or none
    layer: int = 0  # [0, layers) G-buffer layer whose surface is evaluated
    bent_normal: bool = False  # also estimate the bent normal and its error bar in degrees

    def __post_init__(self):
        _check_options(
            self.radius, self.samples, self.weighting, self.falloff, self.seed,
            self.target_stderr,
        )
        check_choice(self.target, "target", TARGETS)
        check_int(self.layer, "layer", minimum=0)
        check_bool(self.bent_normal, "bent_normal")
        if self.target == "heightfield" and self.layer != 0:
            raise ValueError(f"layer must be 0 for target='heightfield', got {self.layer}")


# ------------------------------------------------------------------------------- public API
_P = ReferenceParams  # the defaults below are its fields (written once)


def reference_ao_at(
    mesh,
    points,
    normals,
    *,
    radius=_P.radius,
    samples=_P.samples,
    weighting=_P.weighting,
    falloff=_P.falloff,
    seed=_P.seed,
    target_stderr=_P.target_stderr,
    towards=None,
    progress=False,
    tuning=None,
    bent_normal=_P.bent_normal,
) -> ReferenceAO:
    """Ray-traced ambient occlusion at arbitrary surface points.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The occluding geometry (anything with ``vertices (V, 3)`` and ``faces (F, 3)``,
        ``F >= 1``).
    points : (N, 3) float
        World-space surface points, finite.
    normals : (N, 3) float
        Their normals, finite and non-zero (normalised here); the hemisphere is the normal's.
    radius : float
        A hit counts only at distance ``t < radius`` (``inf`` allowed), ``> 0``.
    samples : int
        Rays per point, ``>= 1`` (the cap when ``target_stderr`` is set). The count used is
        rounded down to a multiple of :data:`REPLICATES` when ``samples >= REPLICATES``.
    weighting : {"cosine", "uniform"}
        The estimand's direction weighting (module docstring).
    falloff : {"none", "quadratic"}
        ``"quadratic"`` weights a hit at distance ``t`` by ``1 - (t / radius)^2``.
    seed : int
        Seed of the sampling pattern, ``>= 0``.
    target_stderr : float, optional
        Adaptive sampling: trace more rays (doubling the count, up to ``samples``) only at
        points whose standard error is still above this.
    towards : (N, 3) float, optional
        A direction into free space at each point, finite and non-zero (normalised here), e.g.
        towards the viewer of a visible point: the ray origin moves off the point along it, so
        it clears every face through the point (module docstring, "Ray origins"). Without it,
        points equal to a mesh vertex (as float64: pass ``mesh.vertices`` for per-vertex AO)
        get one from the faces around the vertex, and other points use their normal.
    progress : bool
        Show a tqdm progress bar (rays traced).
    tuning : RayTuning, optional
        Speed knobs of the ray generator (task and block sizes); no answer depends on them.
    bent_normal : bool
        Also estimate the bent normal from the same rays (module docstring, "Bent normal").

    Returns
    -------
    ReferenceAO
        ``occlusion`` (N,) float64, ``stderr`` (N,) float64, ``samples`` (N,) int64; with
        ``bent_normal``, ``bent_normal`` (N, 3) float64 (world space) and
        ``bent_normal_stderr_deg`` (N,) float64.

    Notes
    -----
    The estimator is randomized QMC with :data:`REPLICATES` independent replicates (module
    docstring). With ``r = t / radius`` and ``occ_k`` the hit weight of ray ``k``
    (1, or ``1 - r^2``, or 0 on a miss), each replicate mean is an unbiased estimate of
    ``O``, because the sampling density equals the weighting (``cos(theta)/pi`` or
    ``1/(2 pi)``).

    Ray origins are ``p + d v + a n`` (:func:`ssao_ref.reference.origins.offset_origins`), ``d`` and
    ``a`` a few hundred float32 ulps of the scene's size; hit distances are measured from the
    origin. The standard error is at least :func:`stderr_floor` where the estimate is strictly
    between 0 and 1.

    References
    ----------
    .. [1] Bavoil, Sainz, Dimitrov. Image-space horizon-based ambient occlusion. SIGGRAPH 2008
       talks.
    .. [2] Duff et al. Building an orthonormal basis, revisited. JCGT 6(1), 2017.
    .. [3] Jimenez et al. Practical real-time strategies for accurate indirect occlusion.
       SIGGRAPH 2016 course notes.
    .. [4] Owen. Monte Carlo theory, methods and examples, ch. 17 (randomized QMC,
       replicated estimates of variance), 2013.

    Examples
    --------
    >>> import trimesh
    >>> sphere = trimesh.creation.icosphere(4, radius=0.5).apply_translation([0, 0, 2])
    >>> ao = reference_ao_at(sphere, [[0, 0, 0]], [[0, 0, 1]], samples=1024)
    >>> float(ao.occlusion[0])  # (r / h)^2 = 0.0625 for the true sphere  # doctest: +SKIP
    0.062...
    >>> ao = reference_ao_at(sphere, [[0.6, 0, 0]], [[0, 0, 1]], samples=256, bent_normal=True)
    >>> b = ao.bent_normal[0]  # the sphere is towards -x: b leans away from it, to +x
    >>> bool(b[0] > 0 and abs(b @ b - 1) < 1e-12 and ao.bent_normal_stderr_deg[0] > 0)
    True
    """
    vertices, faces = _check_mesh(mesh)
    radius, samples, seed, target_stderr = _check_options(
        radius, samples, weighting, falloff, seed, target_stderr
    )
    tuning = check_tuning(tuning, RayTuning, rays.DEFAULT_TUNING)
    bent_normal = check_bool(bent_normal, "bent_normal")
    points_in = as_float_array(points, "points")
    points = points_in.astype(np.float64)
    normals = as_float_array(normals, "normals", dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got shape {points.shape}")
    if normals.shape != points.shape:
        raise ValueError(f"normals must have the shape of points {points.shape}, got {normals.shape}")
    check_finite(points, "points")
    check_finite(normals, "normals")
    normals = _unit_normals(normals, "normals")
    if towards is not None:
        towards = as_float_array(towards, "towards", dtype=np.float64)
        if towards.shape != points.shape:
            raise ValueError(
                f"towards must have the shape of points {points.shape}, got {towards.shape}"
            )
        check_finite(towards, "towards")
        towards = _unit_normals(towards, "towards")
    scene = raytrace.cached_scene(vertices, faces)
    local = points - scene.shift
    # float32 points carry their rounding (<= u |p_i| per coordinate, sqrt(3) u |p|_inf in all)
    point_scale = rays.row_absmax(points) if points_in.dtype == np.float32 else 0.0
    bound = origins.error_bound(
        np.maximum(rays.row_absmax(local), scene.extent), point_scale, point_ulps=2.0
    )
    facing = None
    if towards is None:
        towards, facing = origins.vertex_free_directions(vertices, faces, points, normals)
    ids = np.arange(len(points), dtype=np.int64)
    s = _make_setup(
        scene, local, normals, towards, bound, facing, ids, radius=radius, samples=samples,
        weighting=weighting, falloff=falloff, seed=seed, tuning=tuning, bent_normal=bent_normal,
    )
    return _trace(s, samples, target_stderr, progress, tuning)


def reference_ao(
    mesh,
    gbuffer,
    *,
    layer=_P.layer,
    radius=_P.radius,
    samples=_P.samples,
    weighting=_P.weighting,
    falloff=_P.falloff,
    target=_P.target,
    seed=_P.seed,
    target_stderr=_P.target_stderr,
    progress=False,
    tuning=None,
    strict=False,
    bent_normal=_P.bent_normal,
) -> ReferenceAO:
    """Ray-traced ambient occlusion of the visible surface of one G-buffer layer.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The world-space scene the G-buffer was rasterized from (traced and checked only for
        ``target="mesh"``; the height field is built from the G-buffer alone).
    gbuffer : GBuffer
        Depth-peeled layers; its camera maps eye to world space.
    layer : int
        Which layer's surface points to evaluate, ``0 <= layer < gbuffer.layers``. The
        ``"heightfield"`` target closes layer 0, so it needs ``layer=0``.
    radius, samples, weighting, falloff, seed, target_stderr, progress, tuning
        As in :func:`reference_ao_at`.
    progress : bool
        Show a tqdm progress bar over the rays (on a terminal).
    target : {"mesh", "heightfield"}
        ``"mesh"`` traces ``mesh``; ``"heightfield"`` traces :func:`heightfield_mesh` of layer
        0's depth, in eye space: what a screen-space method could see if the depth buffer
        were infinitely thick (not HBAO's limit: HBAO ignores samples beyond R).
    strict : bool
        For a G-buffer read from a depth buffer: raise a ValueError when any pixel's depth
        matches no mesh surface (``mismatch``), instead of a :class:`SurfaceMismatchWarning`.
    bent_normal : bool
        Also estimate the bent normal from the same rays (module docstring, "Bent normal");
        no cost when False.

    Returns
    -------
    ReferenceAO
        Fields shaped ``(H, W)`` like the G-buffer (guard band included); empty pixels have
        occlusion 0, stderr 0, samples 0. ``mismatch`` and ``depth_offset`` for a G-buffer
        read from a depth buffer with the mesh target. With ``bent_normal``:
        ``bent_normal`` (H, W, 3) float64 unit vectors in eye space (zero where empty or no
        ray got through) and ``bent_normal_stderr_deg`` (H, W) float64.

    Notes
    -----
    Points and normals are the layer's ``position`` and ``normal`` (eye space), taken to world
    space with ``camera.world_from_eye`` for the mesh target. A G-buffer read from someone
    else's depth buffer (:func:`~ssao_ref.gbuffer_from_depth`, which sets ``depth_error``) is
    rounded: with the mesh target its points and normals come from the mesh instead, the hit
    of each pixel's primary ray that matches the buffer's depth within its bound
    (:func:`ssao_ref.reference.surface.mesh_surface`), so no ray starts inside a solid. Pixel ``(y, x)`` seeds its
    sampling pattern with index ``y * W + x``. Ray origins move off the point towards the eye
    (module docstring, "Ray origins"); the error bound includes the G-buffer position's own
    float32 rounding (:data:`ssao_ref.reference.origins.GBUFFER_ERROR_ULPS`). The keywords
    are the fields of :class:`ReferenceParams`, so
    ``reference_ao(mesh, gbuffer, **dataclasses.asdict(params))`` runs a scene's table.
    """
    return _reference_ao(
        mesh, gbuffer, layer=layer, radius=radius, samples=samples, weighting=weighting,
        falloff=falloff, target=target, seed=seed, target_stderr=target_stderr,
        progress=check_bool(progress, "progress"), tuning=tuning,
        strict=check_bool(strict, "strict"), bent_normal=check_bool(bent_normal, "bent_normal"),
    )


class ReferenceRays(NamedTuple):
    """The rays :func:`reference_ao` traces, before tracing (for benchmarks and checks).

    Parameters
    ----------
    setup : ssao_ref.reference.rays.RaySetup
        Per-point origins, frames, ids and the estimand.
    tasks : list of (pts, k0, k1)
        The tracing tasks of a non-adaptive call, in order; ``ssao_ref.reference.rays.task_rays(setup,
        *task)`` makes a task's rays, ``ssao_ref.reference.rays.trace_task(setup, task)`` traces them.
    pixels : (N,) int64
        Flat indices ``y * W + x`` of the covered pixels, in point order.
    """

    setup: rays.RaySetup
    tasks: list
    pixels: np.ndarray


def reference_rays(
    mesh,
    gbuffer,
    *,
    layer=_P.layer,
    radius=_P.radius,
    samples=_P.samples,
    weighting=_P.weighting,
    falloff=_P.falloff,
    target=_P.target,
    seed=_P.seed,
    tuning=None,
) -> ReferenceRays | None:
    """The rays of ``reference_ao(mesh, gbuffer, ...)``, untraced.

    Parameters
    ----------
    mesh, gbuffer, layer, radius, samples, weighting, falloff, target, seed, tuning
        As in :func:`reference_ao` (a fixed ``samples``: no adaptive stages).

    Returns
    -------
    ReferenceRays or None
        ``None`` when no pixel of the layer is covered.

    Notes
    -----
    ``benchmarks/bench_reference.py`` feeds these rays to raw Embree, the baseline the
    reference's own overhead is measured against.
    """
    prepared = _prepare_gbuffer(
        mesh, gbuffer, layer=layer, radius=radius, samples=samples, weighting=weighting,
        falloff=falloff, target=target, seed=seed, target_stderr=None, tuning=tuning,
        strict=False,
    )
    if prepared.setup is None:
        return None
    s, samples, tuning, flat = prepared.setup, prepared.samples, prepared.tuning, prepared.pixels
    replicates = s.replicates
    todo = list(rays.tasks(np.arange(len(flat)), replicates, 0, samples // replicates, tuning))
    return ReferenceRays(setup=s, tasks=todo, pixels=flat)


class _Prepared(NamedTuple):
    """A G-buffer layer's rays, set up: ``setup`` None when nothing is to be traced."""

    setup: rays.RaySetup | None
    samples: int
    target_stderr: float | None
    tuning: RayTuning
    pixels: np.ndarray  # flat indices of the traced pixels
    surface: object  # MeshSurface of a G-buffer from a depth buffer, or None


def _prepare_gbuffer(mesh, gbuffer, *, layer, radius, samples, weighting, falloff, target, seed,
                     target_stderr, tuning, strict, bent_normal=False):
    """Validate, unpack the layer and set up its rays (:class:`_Prepared`)."""
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    radius, samples, seed, target_stderr = _check_options(
        radius, samples, weighting, falloff, seed, target_stderr
    )
    check_choice(target, "target", TARGETS)
    tuning = check_tuning(tuning, RayTuning, rays.DEFAULT_TUNING)
    # the mesh is traced only for target="mesh"; the height field is built from the G-buffer
    vertices, faces = _check_mesh(mesh) if target == "mesh" else (None, None)
    layer = check_int(layer, "layer", minimum=0, maximum=gbuffer.layers - 1)
    if target == "heightfield" and layer != 0:
        raise ValueError(
            f"layer must be 0 for target='heightfield' (the height field closes layer 0, so "
            f"deeper layers lie inside it), got {layer}"
        )
    cam = gbuffer.camera
    covered = np.isfinite(gbuffer.depth[layer])
    flat = np.flatnonzero(covered)
    surface = None
    if flat.size == 0:
        return _Prepared(None, samples, target_stderr, tuning, flat, surface)
    if target == "mesh" and gbuffer.depth_error is not None:
        # a rounded depth buffer: its surface is found on the mesh (module surface)
        scene = raytrace.cached_scene(vertices, faces)
        surface = mesh_surface(vertices, faces, gbuffer, layer=layer)
        _report_mismatch(surface, strict, _upside_down_match(surface, vertices, faces, gbuffer,
                                                             layer))
        keep = surface.face >= 0
        flat = surface.pixels[keep]
        if flat.size == 0:
            return _Prepared(None, samples, target_stderr, tuning, flat, surface)
        points = surface.points[keep]
        normals = surface.normals[keep]
        towards = cam.world_from_eye[:3, 3] - points  # the segment to the eye is free
        towards /= rays.row_norms(towards)[:, None]
        local = points - scene.shift
        bound = origins.error_bound(np.maximum(rays.row_absmax(local), scene.extent))
    elif target == "mesh":
        scene = raytrace.cached_scene(vertices, faces)
        s = _mesh_setup(gbuffer, layer, flat, scene, radius=radius, samples=samples,
                        weighting=weighting, falloff=falloff, seed=seed, tuning=tuning,
                        bent_normal=bent_normal)
        if s is None:  # a non-finite value or a zero normal: raise the full message
            _check_layer(gbuffer, layer, covered)
        return _Prepared(s, samples, target_stderr, tuning, flat, surface)
    else:
        pos_eye, nrm_eye = _check_layer(gbuffer, layer, covered)
        towards = -pos_eye / rays.row_norms(pos_eye)[:, None]  # towards the eye: free space
        hf_vertices, hf_faces = heightfield_mesh(gbuffer.depth[0], cam, radius=radius)
        if len(hf_faces) == 0:  # fewer than 3 covered neighbours anywhere: nothing to hit
            hf_vertices, hf_faces = _far_dummy_triangle(pos_eye)
        # The walls reach far behind the surface; centre Embree's frame on the visible surface
        # and scale the bound by its extent: rounding near a point depends on the vertices
        # near it (the walls' near edges are surface vertices), not on the far ends.
        top = pos_eye  # the visible surface (the height field's top vertices)
        centre = 0.5 * (top.min(axis=0) + top.max(axis=0))
        scene = raytrace.cached_scene(hf_vertices, hf_faces, shift=centre)
        base = float(np.max(np.abs(top - centre)))
        local = pos_eye - scene.shift
        normals = nrm_eye
        # the G-buffer position's own float32 error is part of the bound
        bound = origins.error_bound(np.maximum(rays.row_absmax(local), base),
                                    rays.row_absmax(pos_eye))
    s = _make_setup(
        scene, local, normals, towards, bound, None, flat.astype(np.int64), radius=radius,
        samples=samples, weighting=weighting, falloff=falloff, seed=seed, tuning=tuning,
        bent_normal=bent_normal,
    )
    return _Prepared(s, samples, target_stderr, tuning, flat, surface)


#: Mismatched pixels named in a message (the first few, row by row).
_MISMATCH_SHOWN = 3

#: Above this fraction of a depth buffer's covered pixels off the mesh, the buffer as a whole
#: was read or rendered otherwise than described (not a few pixels of a shader's own
#: rounding or a missing object): the message names the likely causes, and the buffer turned
#: upside down is matched too. A correct buffer of a complete mesh has none off it (the
#: built-in scenes and the OpenGL example: 0 of 75117).
MOSTLY_MISMATCHED = 0.5


def _upside_down_match(surface, vertices, faces, gbuffer, layer) -> float | None:
    """For a buffer mostly off the mesh (:data:`MOSTLY_MISMATCHED`): the fraction of its
    covered pixels on the mesh once turned upside down (a bottom-up read-back not flipped);
    None otherwise."""
    n = len(surface.matched)
    if n == 0 or (~surface.matched).sum() <= MOSTLY_MISMATCHED * n:
        return None
    flip = slice(layer, layer + 1), slice(None, None, -1)
    flipped = GBuffer(
        depth=np.ascontiguousarray(gbuffer.depth[flip]),
        position=np.ascontiguousarray(gbuffer.position[flip]),
        normal=np.ascontiguousarray(gbuffer.normal[flip]),
        face=np.ascontiguousarray(gbuffer.face[flip]),
        camera=gbuffer.camera,
        depth_error=None if gbuffer.depth_error is None else
        np.ascontiguousarray(gbuffer.depth_error[flip]),
    )
    turned = mesh_surface(vertices, faces, flipped, layer=0)
    return float(turned.matched.mean()) if len(turned.matched) else None


def _report_mismatch(surface, strict: bool, upside_down: float | None = None) -> None:
    """Say how many pixels of a depth buffer lie off the mesh, where and how far (or raise);
    for a buffer mostly off it, the likely causes (``upside_down``: the fraction matched
    upside down, :func:`_upside_down_match`)."""
    bad = ~surface.matched
    if not bad.any():
        return
    w = surface.shape[1]
    where = ", ".join(f"(y={p // w}, x={p % w})" for p in surface.pixels[bad][:_MISMATCH_SHOWN])
    off = surface.offset[bad]
    missed = int(np.isinf(off).sum())
    finite = off[np.isfinite(off)]
    far = f"; the largest offset {finite[np.argmax(np.abs(finite))]:+.4g}" if finite.size else ""
    msg = (f"reference: {int(bad.sum())} of {len(bad)} pixel(s) of the depth buffer match no "
           f"mesh surface within the depth's rounding bound ({missed} where the ray misses the "
           f"mesh{far} in depth units; first at {where}); they are traced from the nearest mesh "
           "hit and flagged in reference_mismatch")
    if bad.sum() > MOSTLY_MISMATCHED * len(bad):
        if upside_down is not None and upside_down > 1.0 - MOSTLY_MISMATCHED:
            msg += (f". Turned upside down, {upside_down:.1%} of them match: it is a bottom-up "
                    "read-back (row 0 at the bottom, glReadPixels' order); flip it (np.flipud; on "
                    "the command line --flip-y)")
        else:
            msg += (". With most of the buffer off the mesh, it was read or rendered otherwise "
                    "than described: check its kind (linear, window or reversed-Z window: "
                    "--kind), the camera's near, far and convention, the view pose (--view) "
                    "and the mesh file")
    if strict:
        raise ValueError(msg.replace("; they are traced from the nearest mesh hit and flagged in "
                                     "reference_mismatch", "") + " (strict)")
    warnings.warn(msg, SurfaceMismatchWarning, stacklevel=5)


def _check_layer(gbuffer, layer, covered):
    """The covered pixels' eye-space positions and unit normals (float64), validated."""
    for name in ("position", "normal"):  # where, as (y, x) of the image
        bad = covered & ~np.isfinite(getattr(gbuffer, name)[layer]).all(axis=-1)
        if bad.any():
            count, first = count_and_first(bad)
            raise ValueError(f"gbuffer.{name}[{layer}] is not finite at {count} covered "
                             f"pixel(s); the first at (y, x) = {first}")
    pos_eye = gbuffer.position[layer][covered].astype(np.float64)
    nrm_eye = gbuffer.normal[layer][covered].astype(np.float64)
    return pos_eye, _unit_normals(nrm_eye, f"gbuffer.normal[{layer}]")


def _mesh_setup(gbuffer, layer, flat, scene, *, radius, samples, weighting, falloff, seed,
                tuning, bent_normal) -> rays.RaySetup | None:
    """The mesh target's ray setup of a G-buffer layer (:func:`_make_setup`), or None when a
    position or normal is not finite or a normal is zero.

    One pass over blocks of points on the tracing threads: the points and unit normals taken to
    world space (points in Embree's frame), the unit directions to the eye, the error bounds,
    the origins (:func:`ssao_ref.reference.origins.offset_origins`) and the float32 setup rows
    (:func:`ssao_ref.reference.rays.setup_rows`). These are the operations of unpacking all
    points first and setting them up after, on the same values, so the same bits: every value
    is a function of its own pixel, and blocking changes none. The block arrays are
    component-major ``(3, B)`` (the helpers get their (B, 3) transposes), so every pass runs
    over contiguous rows, and no (N, 3) float64 array of the whole layer is made.
    """
    n = len(flat)
    pos_all = gbuffer.position[layer].reshape(-1, 3)
    nrm_all = gbuffer.normal[layer].reshape(-1, 3)
    m = gbuffer.camera.world_from_eye
    rot, eye = m[:3, :3], m[:3, 3]
    move = (eye - scene.shift)[None, :]
    origin = np.empty((n, 3), dtype=np.float32)
    frame = np.empty((3, 3, n), dtype=np.float32)

    def rows(x):  # (B, 3) float64, the transpose of a C-contiguous (3, B) array
        return np.ascontiguousarray(x.T, dtype=np.float64).T

    def block(a, b):
        idx = flat[a:b]
        pos = rows(pos_all[idx])
        nrm = rows(nrm_all[idx])
        if not (np.isfinite(pos).all() and np.isfinite(nrm).all()):
            return False
        norm = rays.row_norms(nrm)
        if not np.all(norm > 1e-12):
            return False
        nrm /= norm[:, None]
        # free space: towards the eye (at the eye-space origin); the point is visible
        tw = pos / rays.row_norms(pos)[:, None]
        np.negative(tw, out=tw)
        lc = rays.rotate(rot, pos, out=np.empty_like(pos))  # empty_like keeps the layout
        lc += move
        normals = rays.rotate(rot, nrm, out=np.empty_like(nrm))
        towards = rays.rotate(rot, tw, out=np.empty_like(tw))
        # the G-buffer position's own float32 error is part of the bound
        bound = origins.error_bound(np.maximum(rays.row_absmax(lc), scene.extent),
                                    rays.row_absmax(pos))
        o = origins.offset_origins(lc, normals, towards, bound, out=pos)  # pos is used up
        rays.setup_rows(origin, frame, a, o, normals)
        return True

    if not all(rays.by_blocks(block, n, tuning)):
        return None
    return rays.RaySetup(
        scene=scene, origin=origin, frame=frame, ids=flat.astype(np.int64, copy=False), seed=seed,
        replicates=min(REPLICATES, samples), weighting=weighting, falloff=falloff,
        radius=radius, bent_normal=bool(bent_normal),
    )


def _reference_ao(
    mesh, gbuffer, *, layer, radius, samples, weighting, falloff, target, seed, target_stderr,
    progress=False, tuning=None, strict=False, bent_normal=False,
) -> ReferenceAO:
    prepared = _prepare_gbuffer(
        mesh, gbuffer, layer=layer, radius=radius, samples=samples, weighting=weighting,
        falloff=falloff, target=target, seed=seed, target_stderr=target_stderr, tuning=tuning,
        strict=strict, bent_normal=bent_normal,
    )
    h, w = gbuffer.shape
    occ = np.zeros(h * w)
    err = np.zeros(h * w)
    cnt = np.zeros(h * w, dtype=np.int64)
    extra = {}
    if bent_normal:
        bent = np.zeros((h * w, 3))
        bent_err = np.zeros(h * w)
    if prepared.setup is not None:  # else nothing to trace: occlusion 0, stderr 0, samples 0
        flat = prepared.pixels
        res = _trace(prepared.setup, prepared.samples, prepared.target_stderr, progress,
                     prepared.tuning)
        occ[flat], err[flat], cnt[flat] = res.occlusion, res.stderr, res.samples
        if bent_normal:
            b = res.bent_normal
            if target == "mesh":  # traced in world space; the height field is in eye space
                b = rays.rotate(gbuffer.camera.eye_from_world[:3, :3], b)
            bent[flat], bent_err[flat] = b, res.bent_normal_stderr_deg
    if bent_normal:
        extra = dict(bent_normal=bent.reshape(h, w, 3),
                     bent_normal_stderr_deg=bent_err.reshape(h, w))
    surface = prepared.surface
    if surface is not None:
        extra.update(mismatch=surface.mismatch, depth_offset=surface.image(surface.offset, 0.0))
    return ReferenceAO(occ.reshape(h, w), err.reshape(h, w), cnt.reshape(h, w), **extra)


def _far_dummy_triangle(points):
    c = np.zeros(3) if len(points) == 0 else points.mean(axis=0)
    v = c + 1e30 * np.array([[1.0, 0, 0], [1.0, 1e-3, 0], [1.0, 0, 1e-3]])
    return v, np.array([[0, 1, 2]])


# ------------------------------------------------------------------------------- the kernel
def _make_setup(scene, local, normals, towards, bound, facing, ids, *, radius, samples, weighting,
                falloff, seed, tuning, bent_normal=False) -> rays.RaySetup:
    """Ray origins clearing every face through each point (module doc, "Ray origins") and the
    ray generator's per-point inputs. ``local``: points in Embree's frame."""
    o = origins.offset_origins(local, normals, towards, bound, facing)
    return rays.make_setup(
        scene, o, normals, ids, radius=radius, weighting=weighting, falloff=falloff,
        seed=seed, replicates=min(REPLICATES, samples), tuning=tuning,
        bent_normal=bent_normal,
    )


def _trace(s: rays.RaySetup, samples: int, target_stderr, progress, tuning) -> ReferenceAO:
    """Trace all points of a setup, in adaptive stages when ``target_stderr`` is set."""
    n_points = len(s.ids)
    replicates = s.replicates
    n_cap = samples // replicates  # Sobol' points per replicate
    sums = np.zeros((n_points, replicates))
    count = np.zeros(n_points, dtype=np.int64)  # Sobol' points per replicate used
    bent_sums = np.zeros((n_points, replicates, 3), dtype=np.int64) if s.bent_normal else None

    # stages of the per-replicate count: all at once, or doubling for the adaptive mode
    if target_stderr is None:
        stages = [n_cap]
    else:
        stages = []
        k = min(_ADAPTIVE_FIRST, n_cap)
        while k < n_cap:
            stages.append(k)
            k *= 2
        stages.append(n_cap)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_points * replicates * n_cap, unit="ray", unit_scale=True,
                   leave=False, desc="reference AO", disable=None)
    active = np.arange(n_points)
    k_done = 0
    try:
        for k_next in stages:
            if len(active) == 0:
                break
            rays.trace_sums(s, active, k_done, k_next, sums, bar=bar, tuning=tuning,
                            bent_sums=bent_sums)
            count[active] = k_next
            k_done = k_next
            if target_stderr is not None:
                _, err = _estimate(sums[active], count[active], replicates, tuning)
                active = active[err > target_stderr]
                if bar is not None:
                    bar.total = bar.n + len(active) * replicates * (n_cap - k_done)
                    bar.refresh()
    finally:
        if bar is not None:
            bar.close()
    occ, err = _estimate(sums, count, replicates, tuning)
    extra = {}
    if s.bent_normal:
        parts = rays.by_blocks(
            lambda a, b: bent_normal_estimate(bent_sums[a:b], count[a:b]), n_points, tuning)
        extra = dict(bent_normal=np.concatenate([p[0] for p in parts]).reshape(-1, 3),
                     bent_normal_stderr_deg=np.concatenate([p[1] for p in parts]))
    return ReferenceAO(occlusion=occ, stderr=err, samples=count * replicates, **extra)


#: Reported bent-normal standard error where the direction is unknown (degrees): no ray got
#: through, a single replicate, or no spread to estimate it from.
UNKNOWN_DIRECTION_DEG = 180.0


def bent_normal_estimate(bent_sums: np.ndarray, count: np.ndarray):
    """Bent normals and their standard errors in degrees from per-replicate vector sums.

    Parameters
    ----------
    bent_sums : (N, M, 3) int64
        Per (point, replicate) sums of :func:`ssao_ref.reference.rays.bent_vectors`, in units
        of :data:`ssao_ref.reference.rays.BENT_QUANTUM`.
    count : (N,) int
        Rays per replicate of each point (``>= 1``).

    Returns
    -------
    bent_normal : (N, 3) float64
        ``V / |V|``, ``V`` the mean of the replicate means ``V_j``; zero where ``V = 0``.
    stderr_deg : (N,) float64
        ``degrees(sqrt(sum_j |P (V_j - V)|^2 / (M (M - 1))) / |V|)``, ``P = I - b b^T``, at
        most 180; :data:`UNKNOWN_DIRECTION_DEG` where fewer than two ``V_j`` are non-zero or
        the spread is 0 (module docstring, "Bent normal").
    """
    n, m = bent_sums.shape[:2]
    if n == 0:
        return np.zeros((0, 3)), np.zeros(0)
    means = bent_sums * (rays.BENT_QUANTUM / np.maximum(count, 1).astype(np.float64))[:, None,
                                                                                        None]
    v = means.mean(axis=1)
    length = np.sqrt(np.einsum("ij,ij->i", v, v))
    known = length > 0.0
    b = np.zeros_like(v)
    b[known] = v[known] / length[known, None]
    err = np.full(n, UNKNOWN_DIRECTION_DEG)
    if m > 1:
        dev = means - v[:, None, :]
        dev -= np.einsum("njk,nk->nj", dev, b)[:, :, None] * b[:, None, :]  # P (V_j - V)
        spread = np.sqrt(np.einsum("njk,njk->n", dev, dev) / (m * (m - 1)))
        seen = np.count_nonzero(np.any(bent_sums != 0, axis=2), axis=1)  # exact integers
        ok = known & (seen >= 2) & (spread > 0.0)
        err[ok] = np.minimum(np.degrees(spread[ok] / length[ok]), UNKNOWN_DIRECTION_DEG)
    return b, err


def _estimate(sums: np.ndarray, count: np.ndarray, replicates: int, tuning: RayTuning):
    """Mean of replicate means and its standard error ``std(ddof=1) / sqrt(M)``."""
    if len(sums) <= tuning.block_points:
        return _estimate_block(sums, count, replicates)
    parts = rays.by_blocks(
        lambda a, b: _estimate_block(sums[a:b], count[a:b], replicates), len(sums), tuning
    )
    return tuple(np.concatenate(p) for p in zip(*parts))


def stderr_floor(n: np.ndarray, replicates: int) -> np.ndarray:
    """The smallest standard error reported for an estimate strictly between 0 and 1.

    Parameters
    ----------
    n : int or array of int
        Sobol' points per replicate, ``>= 1``.
    replicates : int
        ``M >= 2``.

    Returns
    -------
    float64 (shaped like ``n``)
        ``(1 / n) sqrt(2 / ((M + 2) (M + 3)))``: the posterior standard deviation of the
        occlusion given ``M`` replicate means that agree at the resolution ``1 / n`` (module
        docstring, "Standard error floor").
    """
    return math.sqrt(2.0 / ((replicates + 2) * (replicates + 3))) / np.asarray(n, dtype=np.float64)


def _pairwise_sum(cols: list) -> np.ndarray:
    """``np.add.reduce`` of the rows of the (N, M) array with columns ``cols``, bit for bit, for
    ``M <= 8``: NumPy sums each contiguous row pairwise, which for fewer than 8 values is the
    sum from left to right and for 8 is ``((c0 + c1) + (c2 + c3)) + ((c4 + c5) + (c6 + c7))``
    (the values are >= 0 here, so the reduction's initial 0.0 changes none). By columns, the
    estimates of 254k points took 6 ms instead of 18 (``means.mean(axis=1)`` and ``std``)."""
    if len(cols) > 8:
        raise ValueError(f"at most 8 replicates are summed in NumPy's order, got {len(cols)}")
    if len(cols) == 8:
        left = cols[0] + cols[1]
        left += cols[2] + cols[3]
        right = cols[4] + cols[5]
        right += cols[6] + cols[7]
        left += right
        return left
    acc = cols[0] + 0.0
    for c in cols[1:]:
        acc += c
    return acc


def _estimate_block(sums: np.ndarray, count: np.ndarray, replicates: int):
    """``means = sums / count``, then ``means.mean(axis=1)`` and
    ``means.std(axis=1, ddof=1) / sqrt(M)`` as NumPy computes them (the same operations in the
    same order, by columns: :func:`_pairwise_sum`), floored (module doc, "Standard error
    floor")."""
    if len(sums) == 0:
        return np.zeros(0), np.zeros(0)
    div = np.maximum(count, 1).astype(np.float64)
    means = [sums[:, j] / div for j in range(replicates)]  # replicates <= REPLICATES = 8
    occ = _pairwise_sum(means)
    occ /= replicates
    if replicates == 1:
        return occ, np.full(len(sums), _SINGLE_SAMPLE_STDERR)
    for m in means:  # squared deviations, in place
        m -= occ
        m *= m
    err = _pairwise_sum(means)
    err /= replicates - 1
    np.sqrt(err, out=err)
    err /= math.sqrt(replicates)
    inside = (occ > 0.0) & (occ < 1.0)  # module doc, "Standard error floor"
    # a point inside has count >= 1 (count 0 gives occ = 0): the floor of max(count, 1) there
    np.maximum(err, stderr_floor(np.maximum(count, 1), replicates), out=err, where=inside)
    return occ, err
