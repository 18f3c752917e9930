"""Ray-traced ground-truth ambient occlusion with explicit estimands and honest error bars.

The reference is what every screen-space kernel in this package is measured against, so it
takes the estimand as parameters (DESIGN.md, "The reference estimands"):

- ``weighting="cosine"``: ``O = (1/pi) * integral over the hemisphere of occ(w) cos(theta) dw``
  (Lambertian AO, what GTAO estimates [3]_);
  ``weighting="uniform"``: ``O = (1/2pi) * integral of occ(w) dw`` (what HBAO's
  ``AO = sin(theta_H) - sin(theta_T)`` integrates over directions [1]_, lecture slide
  "Calculate AO from those angles").
- ``radius``: a hit counts only at distance ``t < radius``.
- ``falloff="none"``: a hit counts 1; ``falloff="quadratic"``: a hit counts
  ``W(r) = 1 - r^2``, ``r = t / radius`` (lecture slide "per-sample attenuation factor").
- ``target="mesh"`` traces the mesh; ``target="heightfield"`` traces the G-buffer's layer-0
  depth closed into a view-space height field (:func:`heightfield_mesh`).

Sampling
--------
Randomized quasi-Monte Carlo with independent replicates [4]_. Each point gets
:data:`REPLICATES` independent Cranley-Patterson rotations (uniform random toroidal shifts) of
one 2D Sobol' point set of ``samples // REPLICATES`` points; the shifts come from a counter-based
hash of ``(seed, point index, replicate)``, so pixels are decorrelated, the result is
deterministic for a seed, and a point's value does not depend on which other points are traced
with it. Each shifted set is mapped to the hemisphere by the weighting's own inverse CDF
(cosine: ``r = sqrt(u1)``, Malley's method; uniform: ``cos(theta) = 1 - u1``), so the
per-ray estimator is just the hit weight. The estimate is the mean of the replicate means and
the standard error is their sample standard deviation over ``sqrt(REPLICATES)``: an unbiased
variance estimate for any integrand, which is what makes the error bar honest (QMC's own
error has no such estimate).

Ray origins
-----------
embreex starts rays at ``tnear = 0``, so a ray leaving a surface point hits that surface at
``t ~ 0``. A ``tnear`` offset would also drop true contact occluders (a wall through the point
is hit at ``t = 0`` too). Origins are instead moved off the surface along the normal by
``eps = RAY_OFFSET_REL * scale`` (:data:`RAY_OFFSET_REL`); the hemisphere stays the normal's,
so geometry that touches the point still occludes: at the apex of a V-groove every direction
outside the groove still hits a wall, at ``t ~ eps``.

Performance
-----------
Embree's own time per ray is the floor (``benchmarks/bench_reference.py`` compares the whole
call with raw embreex ``OCCLUDED`` queries on the same rays); around it:

- rays are made in tasks of :data:`_TASK_RAYS`, laid out (replicate, sample, point) so every
  NumPy pass runs over rows of points, in float32, in place into per-thread buffers that are
  reused from task to task (:class:`_Workspace`); directions go to Embree as the transpose of
  a ``(3, n)`` array (no interleaving copy);
- one thread generates at a time (:data:`_GEN_LOCK`) while the other traces: two threads
  running NumPy at once fight over the GIL;
- the per-(point, replicate) work (hash shifts, the azimuth rotation, in float32) is done
  per task, on the tracing threads; the per-point setup and the estimates run in blocks on
  them too (:func:`_by_blocks`);
- the Embree scene is cached by mesh contents (:func:`ssao_ref.raytrace.cached_scene`), so
  repeated calls on one scene skip the BVH build.
"""

from __future__ import annotations

import functools
import math
import threading
import warnings
from dataclasses import dataclass

import numpy as np

from . import raytrace
from ._validation import as_float_array, check_choice, check_finite, check_int, check_real
from .camera import Camera
from .gbuffer import GBuffer
from .meshes import mesh_arrays
from .raster import DegenerateTriangleWarning

__all__ = [
    "ReferenceAO",
    "ReferenceParams",
    "reference_ao",
    "reference_ao_at",
    "heightfield_mesh",
    "RAY_OFFSET_REL",
    "REPLICATES",
]

WEIGHTINGS = ("cosine", "uniform")
FALLOFFS = ("none", "quadratic")
TARGETS = ("mesh", "heightfield")

#: Ray origins are moved ``RAY_OFFSET_REL * scale`` along the normal, ``scale`` being the largest
#: absolute float32 coordinate Embree sees near the point (the mesh's half extent after
#: :mod:`ssao_ref.raytrace` centres it, or the point's own coordinate if larger). Embree works in
#: float32: vertices and origins are rounded to 2**-24 relative and its ray/triangle test adds a
#: few ulps, so a surface is only known to a few ulps of ``scale``. Measured on jittered,
#: Delaunay-triangulated planes (tilted, translated, scaled 1e-3..1e3; points inside triangles,
#: on edges and on vertices): offsets of 2**-22 still self-hit (~1e-4 of the rays), 2**-20 and
#: above never did. 2**-16 (128 float32 ulps) keeps a 16x margin over that, yet is 1.5e-5 of
#: the scene size, far below any feature a G-buffer resolves. The offset changes hit distances
#: by at most ``eps`` and hides only occluders closer than ``eps`` on the open side of the
#: surface; unlike a ``tnear`` offset it keeps contact occluders (walls through the point).
RAY_OFFSET_REL = 2.0**-16

#: Independent randomized-QMC replicates per point. The standard error is estimated from their
#: spread with REPLICATES - 1 degrees of freedom (per-point relative noise ~1/sqrt(2 * 7) = 27%,
#: unbiased on average); more replicates make that estimate steadier but each replicate's
#: Sobol' set smaller, which loses some of the QMC variance reduction.
REPLICATES = 8

#: Rays per tracing task: the unit of work a thread generates and traces at once. The ray
#: generator's rows are the task's points (``_TASK_RAYS / samples`` of them), and NumPy's
#: passes get faster with longer rows: measured at samples=256 (2 threads, reference rate over
#: raw Embree), 2**14: 0.61, 2**15: 0.73, 2**16: 0.71-0.79, 2**17: 0.80, 2**18: 0.79. A task's
#: buffers are ~50 bytes per ray (6.5 MB per thread at 2**17), reused from task to task.
_TASK_RAYS = 1 << 17

#: Points per block of the per-point passes around the tracing (:func:`_by_blocks`).
_BLOCK_POINTS = 1 << 15

#: First adaptive stage, in points per replicate (8 replicates x 4 = 32 rays per point).
_ADAPTIVE_FIRST = 4

#: The first wall segment below a heightfield boundary vertex reaches 2**_WALL_FIRST_LOG2 of its
#: depth further back; the next ones double (see :func:`heightfield_mesh`).
_WALL_FIRST_LOG2 = -6

#: Heightfield walls reach ``min(max_depth + radius, HEIGHTFIELD_FAR_FACTOR * max_depth)``.
_HEIGHTFIELD_FAR_FACTOR = 64.0

#: Reported stderr when a point has a single sample (no spread to estimate it from): the largest
#: standard deviation a single [0, 1]-valued sample can have, an honest upper bound.
_SINGLE_SAMPLE_STDERR = 0.5


@dataclass(frozen=True)
class ReferenceAO:
    """Ray-traced occlusion with its standard error.

    Attributes
    ----------
    occlusion : (N,) or (H, W) float64
        The estimate, 0 = open, 1 = fully blocked.
    stderr : (N,) or (H, W) float64
        Its standard error (0 where no sample was traced, i.e. empty pixels).
    samples : (N,) or (H, W) int64
        Rays traced for each point (0 for empty pixels).
    """

    occlusion: np.ndarray
    stderr: np.ndarray
    samples: np.ndarray


# ------------------------------------------------------------------------------- validation
def _check_mesh(mesh):
    """The rasterizer's mesh checks (mesh_arrays), at least one face, and the same treatment of
    triangles with a non-finite vertex: dropped, with one warning."""
    vertices, faces = mesh_arrays(mesh)
    if faces.size == 0:
        raise ValueError(f"mesh has no faces (vertices {vertices.shape}, faces {faces.shape})")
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


def _row_norms(x: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(x, axis=1)`` of (N, 3) ``x``, bit for bit (the same sums in the same
    order), by columns: a reduction over a length-3 axis measured 3x slower."""
    s = x[:, 0] * x[:, 0]
    s += x[:, 1] * x[:, 1]
    s += x[:, 2] * x[:, 2]
    return np.sqrt(s, out=s)


def _row_absmax(x: np.ndarray) -> np.ndarray:
    """``np.max(np.abs(x), axis=1)`` of (N, 3) ``x`` by columns (measured 8x faster)."""
    m = np.abs(x[:, 0])
    np.maximum(m, np.abs(x[:, 1]), out=m)
    np.maximum(m, np.abs(x[:, 2]), out=m)
    return m


def _unit_normals(normals: np.ndarray, name: str) -> np.ndarray:
    norm = _row_norms(normals)
    bad = ~(norm > 1e-12)
    if bad.any():
        first = int(np.argmax(bad))
        raise ValueError(
            f"{name} has {int(bad.sum())} zero-length normal(s); the first is at index {first}"
        )
    return normals / norm[:, None]


# ------------------------------------------------------------------------------- public API
def reference_ao_at(
    mesh,
    points,
    normals,
    *,
    radius=math.inf,
    samples=256,
    weighting="cosine",
    falloff="none",
    seed=0,
    target_stderr=None,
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

    Returns
    -------
    ReferenceAO
        ``occlusion`` (N,) float64, ``stderr`` (N,) float64, ``samples`` (N,) int64.

    Notes
    -----
    The estimator is randomized QMC with :data:`REPLICATES` independent replicates (module
    docstring). With ``r = t / radius`` and ``occ_k`` the hit weight of ray ``k``
    (1, or ``1 - r^2``, or 0 on a miss), each replicate mean is an unbiased estimate of
    ``O``, because the sampling density equals the weighting (``cos(theta)/pi`` or
    ``1/(2 pi)``).

    Ray origins are offset along the normal by ``RAY_OFFSET_REL * scale``; hit distances are
    measured from the offset origin.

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
    """
    vertices, faces = _check_mesh(mesh)
    radius, samples, seed, target_stderr = _check_options(
        radius, samples, weighting, falloff, seed, target_stderr
    )
    points = as_float_array(points, "points", dtype=np.float64)
    normals = as_float_array(normals, "normals", dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got shape {points.shape}")
    if normals.shape != points.shape:
        raise ValueError(f"normals must have the shape of points {points.shape}, got {normals.shape}")
    check_finite(points, "points")
    check_finite(normals, "normals")
    normals = _unit_normals(normals, "normals")
    scene = raytrace.cached_scene(vertices, faces)
    ids = np.arange(len(points), dtype=np.int64)
    return _trace_points(
        scene, points, normals, ids, radius=radius, samples=samples, weighting=weighting,
        falloff=falloff, seed=seed, target_stderr=target_stderr,
    )


def reference_ao(
    mesh,
    gbuffer,
    *,
    layer=0,
    radius=math.inf,
    samples=256,
    weighting="cosine",
    falloff="none",
    target="mesh",
    seed=0,
    target_stderr=None,
    progress=False,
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
    radius, samples, weighting, falloff, seed, target_stderr
        As in :func:`reference_ao_at`.
    progress : bool
        Show a tqdm progress bar over the rays (on a terminal).
    target : {"mesh", "heightfield"}
        ``"mesh"`` traces ``mesh``; ``"heightfield"`` traces :func:`heightfield_mesh` of layer
        0's depth, in eye space: the limit that screen-space HBAO reaches with unlimited
        directions and steps.

    Returns
    -------
    ReferenceAO
        Fields shaped ``(H, W)`` like the G-buffer (guard band included); empty pixels have
        occlusion 0, stderr 0, samples 0.

    Notes
    -----
    Points and normals are the layer's ``position`` and ``normal`` (eye space), taken to world
    space with ``camera.world_from_eye`` for the mesh target. Pixel ``(y, x)`` seeds its
    sampling pattern with index ``y * W + x``. The ray offset scale includes the point's
    eye-space coordinates, since G-buffer positions carry their float32 rounding.
    """
    return _reference_ao(
        mesh, gbuffer, layer=layer, radius=radius, samples=samples, weighting=weighting,
        falloff=falloff, target=target, seed=seed, target_stderr=target_stderr,
        progress=progress,
    )


def _reference_ao(
    mesh, gbuffer, *, layer, radius, samples, weighting, falloff, target, seed, target_stderr,
    progress=False,
) -> ReferenceAO:
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    radius, samples, seed, target_stderr = _check_options(
        radius, samples, weighting, falloff, seed, target_stderr
    )
    check_choice(target, "target", TARGETS)
    # the mesh is traced only for target="mesh"; the height field is built from the G-buffer
    vertices, faces = _check_mesh(mesh) if target == "mesh" else (None, None)
    layer = check_int(layer, "layer", minimum=0, maximum=gbuffer.layers - 1)
    if target == "heightfield" and layer != 0:
        raise ValueError(
            f"layer must be 0 for target='heightfield' (the height field closes layer 0, so "
            f"deeper layers lie inside it), got {layer}"
        )
    cam = gbuffer.camera
    h, w = gbuffer.shape
    covered = np.isfinite(gbuffer.depth[layer])
    flat = np.flatnonzero(covered)
    if flat.size == 0:  # nothing visible: occlusion 0, stderr 0, samples 0 everywhere
        return ReferenceAO(np.zeros((h, w)), np.zeros((h, w)), np.zeros((h, w), dtype=np.int64))
    pos_eye = gbuffer.position[layer][covered].astype(np.float64)
    nrm_eye = gbuffer.normal[layer][covered].astype(np.float64)
    check_finite(pos_eye, f"gbuffer.position[{layer}] (covered pixels)")
    check_finite(nrm_eye, f"gbuffer.normal[{layer}] (covered pixels)")
    nrm_eye = _unit_normals(nrm_eye, f"gbuffer.normal[{layer}]")
    # eye-space float32 rounding of the G-buffer positions is part of the offset scale
    scale_floor = _row_absmax(pos_eye)
    scale_base = None
    if target == "mesh":
        m = cam.world_from_eye
        points = _rotate(m[:3, :3], pos_eye) + m[:3, 3]
        normals = _rotate(m[:3, :3], nrm_eye)
        scene = raytrace.cached_scene(vertices, faces)
    else:
        hf_vertices, hf_faces = heightfield_mesh(gbuffer.depth[0], cam, radius=radius)
        points, normals = pos_eye, nrm_eye
        if len(hf_faces) == 0:  # fewer than 3 covered neighbours anywhere: nothing to hit
            hf_vertices, hf_faces = _far_dummy_triangle(points)
        # The walls reach far behind the surface; centre Embree's frame on the visible surface
        # and scale the offset by its extent: rounding near a point depends on the vertices
        # near it (the walls' near edges are surface vertices), not on the far ends.
        top = pos_eye  # the visible surface (the height field's top vertices)
        centre = 0.5 * (top.min(axis=0) + top.max(axis=0))
        scene = raytrace.cached_scene(hf_vertices, hf_faces, shift=centre)
        scale_base = float(np.max(np.abs(top - centre)))
    res = _trace_points(
        scene, points, normals, flat.astype(np.int64), radius=radius, samples=samples,
        weighting=weighting, falloff=falloff, seed=seed, target_stderr=target_stderr,
        scale_floor=scale_floor, scale_base=scale_base, progress=progress,
    )
    occ = np.zeros(h * w)
    err = np.zeros(h * w)
    cnt = np.zeros(h * w, dtype=np.int64)
    occ[flat], err[flat], cnt[flat] = res.occlusion, res.stderr, res.samples
    return ReferenceAO(occ.reshape(h, w), err.reshape(h, w), cnt.reshape(h, w))


def _rotate(rot: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x @ rot.T`` for (N, 3) ``x``, as three axpys per output column (BLAS matmul on (N, 3)
    measured 7x slower here, on a busy 2-core machine; (N, 1) x (3,) broadcasts 3x slower)."""
    out = np.empty(x.shape, dtype=np.result_type(x, rot))
    for i in range(3):
        col = x[:, 0] * rot[i, 0]
        col += x[:, 1] * rot[i, 1]
        col += x[:, 2] * rot[i, 2]
        out[:, i] = col
    return out


def _far_dummy_triangle(points):
    c = np.zeros(3) if len(points) == 0 else points.mean(axis=0)
    v = c + 1e30 * np.array([[1.0, 0, 0], [1.0, 1e-3, 0], [1.0, 0, 1e-3]])
    return v, np.array([[0, 1, 2]])


# ------------------------------------------------------------------------------- height field
def heightfield_mesh(depth, camera: Camera, *, radius=math.inf, far_depth=None):
    """The depth image closed into a view-space height field, as a triangle mesh (eye space).

    Parameters
    ----------
    depth : (H, W) float
        Layer-0 linear eye depth, ``inf`` where empty.
    camera : Camera
        The camera of ``depth``.
    radius : float
        The AO radius the mesh will be traced with; sets the default ``far_depth``.
    far_depth : float, optional
        Depth the walls reach. Default ``min(max_depth + radius, 64 * max_depth)``.

    Returns
    -------
    vertices : (V, 3) float64
        Eye-space pixel-centre points ``unproject(depth)`` (rows ``0 .. HW-1``; 0 where empty)
        followed by the wall vertices: the boundary pixels' view rays at increasing depths.
    faces : (F, 3) int64
        Top surface and walls.

    Notes
    -----
    The solid is everything behind the visible surface along the view rays. Its boundary:

    - Top: every 2x2 quad of pixel centres ``a=(y, x), b=(y, x+1), c=(y+1, x), d=(y+1, x+1)``
      is split along the ``a-d`` diagonal into ``(a, b, d)`` and ``(a, d, c)``; a triangle is
      kept when its three pixels are covered. *All* covered neighbours are connected, also
      across depth discontinuities: there the triangle is a steep "skirt" spanning one pixel,
      and it is part of the solid's boundary (the volume behind the nearer surface is solid),
      not a gap. Each triangle has its vertices on three distinct view rays, so every view
      ray through it crosses it once: the surface is a height field over the image.
    - Walls: every edge of the top surface that belongs to a single triangle (the image border,
      and the border between covered and empty pixels) is extruded along its two view rays to
      ``far_depth``, in segments that start 1/64 of the depth long and double (a float32
      precision measure, see the code). Rays from points in front of the surface reach the solid only through the
      top or these walls, so the far cap is not needed (depth grows monotonically along a ray
      that goes away from the camera, so it cannot come back to the cap from behind).

    Outside the frustum of the covered pixels nothing is known, and nothing is solid: a screen
    space method cannot see there either. ``far_depth`` truncates the solid; with a finite
    ``radius`` the default reaches every depth a ray can (``max_depth + radius``), with an
    infinite radius a ray must get past ``64 * max_depth`` before it enters the solid to be
    missed, which happens only within the last 1/64 of its screen-space path.

    A plane gives a planar top (pixel centres on a plane, the fan around any point coplanar),
    so it has no occlusion; a step edge gives a skirt that is a wall one pixel wide.
    """
    depth = np.asarray(depth, dtype=np.float64)
    if depth.ndim != 2 or depth.shape != camera.shape:
        raise ValueError(f"depth must have shape {camera.shape}, got {depth.shape}")
    h, w = depth.shape
    covered = np.isfinite(depth)
    top = camera.unproject(np.where(covered, depth, 1.0)).reshape(-1, 3)
    top[~covered.ravel()] = 0.0
    if far_depth is None:
        dmax = float(depth[covered].max()) if covered.any() else 1.0
        far_depth = min(dmax + radius, _HEIGHTFIELD_FAR_FACTOR * dmax)
    dirs = camera.pixel_directions_eye(np.float64).reshape(-1, 3)

    idx = np.arange(h * w, dtype=np.int64).reshape(h, w)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    tris = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    cov = covered.ravel()
    tris = tris[cov[tris].all(axis=1)]
    if len(tris) == 0:
        return top, np.zeros((0, 3), dtype=np.int64)

    # boundary edges: used by exactly one kept triangle
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    code = key[:, 0] * (h * w) + key[:, 1]
    _, inverse, counts = np.unique(code, return_inverse=True, return_counts=True)
    boundary = edges[counts[inverse] == 1]

    # walls: each boundary edge extruded along its two view rays, through depths d * g_k
    # (g_k = 1 + 2**j, j = -6, -5, ...) and finally far_depth, so the wall triangles that touch
    # the surface are ~1/64 of its depth long. One long triangle from the surface to far_depth
    # makes Embree's float32 edge tests near the surface vertex err by ~|far vertex| * 2**-24,
    # which gave self-hits at the image border (measured); short first segments do not.
    bverts, binv = np.unique(boundary, return_inverse=True)
    binv = binv.reshape(boundary.shape)
    dmin = float(depth[covered].min())
    jmax = max(0, math.ceil(math.log2(max(far_depth / dmin - 1.0, 1.0)))) + 1
    gains = 1.0 + 2.0 ** np.arange(_WALL_FIRST_LOG2, jmax)
    level_depth = np.minimum(depth.ravel()[bverts][None, :] * gains[:, None], far_depth)
    level_depth = np.vstack([level_depth, np.full((1, len(bverts)), far_depth)])
    n_levels = level_depth.shape[0]  # levels 1..n_levels; level 0 is the surface itself
    level_pos = dirs[bverts][None, :, :] * level_depth[:, :, None]
    vertices = np.concatenate([top, level_pos.reshape(-1, 3)])
    n_top, nb = h * w, len(bverts)

    # once a ray has reached far_depth, later levels reuse that vertex (same id, so the
    # surface stays topologically closed; the collapsed triangles are dropped below)
    first_far = 1 + np.argmax(level_depth >= far_depth, axis=0)  # (nb,) 1-based level

    def vid(level, i_edge_end):  # vertex ids of the boundary edges' ends at a level
        if level == 0:
            return boundary[:, i_edge_end]
        i = binv[:, i_edge_end]
        return n_top + (np.minimum(level, first_far[i]) - 1) * nb + i

    walls = []
    for k in range(n_levels):
        p0, q0, p1, q1 = vid(k, 0), vid(k, 1), vid(k + 1, 0), vid(k + 1, 1)
        # quad (p0, q0, q1, p1); once a ray reached far_depth its segment has collapsed and
        # the triangle along it is degenerate: drop it
        p_open = level_depth[k - 1, binv[:, 0]] < far_depth if k > 0 else slice(None)
        q_open = level_depth[k - 1, binv[:, 1]] < far_depth if k > 0 else slice(None)
        walls.append(np.stack([p0, q0, q1], 1)[q_open])
        walls.append(np.stack([p0, q1, p1], 1)[p_open])
    return vertices, np.concatenate([tris] + walls)


# ------------------------------------------------------------------------------- the kernel
_MASK64 = (1 << 64) - 1


def _mix64(x: np.ndarray) -> np.ndarray:
    """splitmix64 finalizer (Steele, Lea, Flood 2014), a bijective hash, in place on uint64."""
    t = x >> np.uint64(30)
    x ^= t
    x *= np.uint64(0xBF58476D1CE4E5B9)
    np.right_shift(x, np.uint64(27), out=t)
    x ^= t
    x *= np.uint64(0x94D049BB133111EB)
    np.right_shift(x, np.uint64(31), out=t)
    x ^= t
    return x


def _shifts(seed: int, ids: np.ndarray, replicates: int):
    """Cranley-Patterson shifts in [0, 1): a hash of (seed, point id, replicate).

    Returns ``(u1, phi)``, each ``(M, N)`` float32 (replicate-major, the layout the ray
    generator uses: its per-(replicate, point) arrays then run over contiguous rows): the shift
    of u1, and the azimuth rotation ``phi = 2 pi u2`` that the shift of u2 amounts to.
    ``u = (k >> 11) 2**-53`` for a 64-bit hash ``k``; u1 goes to float32 straight from the
    integer (the same correctly rounded value as through float64: scaling by 2**-53 is exact).
    """
    golden = np.uint64(0x9E3779B97F4A7C15)
    with np.errstate(over="ignore"):
        s = _mix64(np.array([seed], dtype=np.uint64) * golden + np.uint64(1))
        k = _mix64(ids.astype(np.uint64) ^ s)  # (N,)
        rep = np.arange(1, replicates + 1, dtype=np.uint64)[:, None] * golden  # (M, 1)
        k = _mix64(k[None, :] + rep)  # (M, N)
        k2 = _mix64(k ^ golden)
    to_unit = 2.0**-53
    k >>= np.uint64(11)
    u1 = k.astype(np.float32)
    u1 *= np.float32(to_unit)
    k2 >>= np.uint64(11)
    u2 = k2.astype(np.float64)
    u2 *= to_unit
    u2 *= 2.0 * np.pi
    return u1, u2.astype(np.float32)


@functools.lru_cache(maxsize=8)
def _sobol(m: int) -> np.ndarray:
    """The first ``2**m`` points of the unscrambled 2D Sobol' sequence, (2**m, 2) float64."""
    from scipy.stats import qmc

    return qmc.Sobol(d=2, scramble=False).random_base2(m)


def _base_points(n: int):
    """``(u1 (n,) float32, cos(2 pi u2), sin(2 pi u2))`` of the first n Sobol' points."""
    pts = _sobol(max(0, math.ceil(math.log2(max(n, 1)))))[:n]
    phi = 2.0 * np.pi * pts[:, 1]
    return (
        pts[:, 0].astype(np.float32),
        np.cos(phi).astype(np.float32),
        np.sin(phi).astype(np.float32),
    )


def _tangent_frames(n: np.ndarray):
    """Orthonormal ``t1, t2`` with ``t1 x t2 = n`` for unit normals (N, 3), branchless [2]_.

    Returns them as rows: ``t1, t2`` each (3, N) (component-major, as the ray generator reads
    them)."""
    n0, n1, n2 = n[:, 0], n[:, 1], n[:, 2]
    sign = np.where(n2 >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n2)
    b = n0 * n1 * a
    t1 = np.stack([1.0 + sign * n0**2 * a, sign * b, -sign * n0])
    t2 = np.stack([b, sign + n1**2 * a, -n1])
    return t1, t2


@dataclass(frozen=True, eq=False)
class _Setup:
    """Everything a tracing task needs, precomputed per point (float32 for Embree)."""

    scene: object
    origin: np.ndarray  # (N, 3) float32, offset and shifted into the Embree frame
    frame: np.ndarray  # (3, 3, N) float32: t1, t2, normal (first axis), components (second)
    ids: np.ndarray  # (N,) int64 point ids seeding the Cranley-Patterson shifts
    seed: int
    replicates: int
    weighting: str
    falloff: str
    radius: float


def _by_blocks(fn, n: int) -> list:
    """``[fn(a, b) for blocks [a, b) of [0, n)]``, computed on the tracing threads.

    For the per-point passes before and after tracing (setup, estimates): every point's
    values depend on that point alone, so blocking changes no bits, and the blocks' arrays
    (~1 MB) stay in cache.
    """
    bounds = [(a, min(a + _BLOCK_POINTS, n)) for a in range(0, n, _BLOCK_POINTS)]
    return list(raytrace.map_ordered(lambda ab: fn(*ab), bounds))


def _setup(scene, points, normals, ids, *, radius, weighting, falloff, seed, replicates,
           scale_floor=None, scale_base=None) -> _Setup:
    n_points = len(points)
    base = scene.extent if scale_base is None else scale_base
    origin = np.empty((n_points, 3), dtype=np.float32)
    frame = np.empty((3, 3, n_points), dtype=np.float32)

    def block(a, b):
        local = points[a:b] - scene.shift
        nrm = normals[a:b]
        scale = np.maximum(_row_absmax(local), base)
        if scale_floor is not None:
            scale = np.maximum(scale, scale_floor[a:b])
        # RAY_OFFSET_REL (module doc)
        origin[a:b] = local + (RAY_OFFSET_REL * scale)[:, None] * nrm
        t1, t2 = _tangent_frames(nrm)
        frame[0, :, a:b], frame[1, :, a:b], frame[2, :, a:b] = t1, t2, nrm.T  # to float32

    _by_blocks(block, n_points)
    return _Setup(
        scene=scene,
        origin=origin,
        frame=frame,
        ids=np.asarray(ids, dtype=np.int64),
        seed=seed,
        replicates=replicates,
        weighting=weighting,
        falloff=falloff,
        radius=radius,
    )


class _Workspace(threading.local):
    """Per-thread scratch arrays, reused from task to task.

    Tasks have at most ~:data:`_TASK_RAYS` rays, so a thread keeps ~50 bytes per task ray
    (6.5 MB), mostly cache-resident from one pass to the next, and no task pays for fresh
    pages (a new 1.5 MB array is a fresh mmap, zero-filled by the kernel on first touch).
    Buffers grow to the largest request and are never shrunk; views returned by :meth:`get`
    are valid until the next request of the same name in the same thread.
    """

    def __init__(self):
        self.buffers: dict = {}

    def get(self, name: str, shape: tuple, dtype) -> np.ndarray:
        size = math.prod(shape)
        buf = self.buffers.get(name)
        if buf is None or buf.size < size or buf.dtype != dtype:
            buf = np.empty(size, dtype=dtype)
            self.buffers[name] = buf
        return buf[:size].reshape(shape)


_WORKSPACE = _Workspace()

#: Ray generation runs in one thread at a time, while the other threads trace (embreex
#: releases the GIL in ``run``). Two threads generating at once contend for the GIL at each of
#: the ~30 ufunc calls of a task: measured on 2 threads, generation cost 2.2x its 1-thread CPU
#: time (15.9 vs 7.3 ns/ray), and the reference reached 0.74 of the raw rate instead of 0.8.
#: Generation is ~1/6 of a task, so the lock is rarely contended.
_GEN_LOCK = threading.Lock()


def _task_rays(s: _Setup, pts: np.ndarray, k0: int, k1: int, ws: _Workspace | None = None):
    """Origins and directions ``(M * n * P, 3)`` float32 for points ``pts``, Sobol' ``k0:k1``.

    Ray order is (replicate, sample, point): the point axis, the longest, is innermost, so
    every NumPy pass below runs over long contiguous rows (measured 2.5x faster than
    point-major order). The Cranley-Patterson shift of u2 is a rotation of the azimuth,
    applied to the tangent frame once per (point, replicate); the shift of u1 is per ray.

    With ``ws`` the arrays are views of that workspace's buffers, overwritten by the next
    call in the same thread; the directions are then the transpose of a ``(3, M * n * P)``
    array (one contiguous row per component, no interleaving copy; Embree takes it as is).
    Without ``ws`` they are fresh C-contiguous arrays. Every float32 operation is the same
    either way, so both give the same bits.
    """
    own = ws is None
    ws = _Workspace() if own else ws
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
    b1, bc, bs = _base_points(k1)
    n, P, M = k1 - k0, len(pts), s.replicates
    b1 = b1[k0:].reshape(1, n, 1)
    bc = bc[k0:].reshape(1, n, 1)
    bs = bs[k0:].reshape(1, n, 1)
    sh1, phi = _shifts(s.seed, np.take(s.ids, pts), M)  # (M, P) float32 each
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
    if s.weighting == "cosine":
        # Malley: uniform disk point lifted to the hemisphere, pdf cos(theta)/pi;
        # 1 - u1 > 0 for u1 in [0, 1), so z needs no clamp
        np.sqrt(u1, out=r)
        np.subtract(1.0, u1, out=z)
        np.sqrt(z, out=z)
    else:
        # uniform on the hemisphere, pdf 1/(2 pi): cos(theta) = 1 - u1
        np.subtract(1.0, u1, out=z)
        np.subtract(2.0, u1, out=r)
        np.multiply(r, u1, out=r)
        np.sqrt(r, out=r)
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


def _trace_task(s: _Setup, task):
    """Sum of hit weights per (point, replicate) for one task: ``(P, M)`` float64."""
    pts, k0, k1 = task
    ws = _WORKSPACE
    with _GEN_LOCK:  # one generator at a time: see _GEN_LOCK
        o, d = _task_rays(s, pts, k0, k1, ws)
    embree = s.scene.embree
    tfar = ws.get("tfar", (len(o),), np.float32)
    tfar.fill(s.radius)  # refilled every task: INTERSECT overwrites it
    shape = (s.replicates, k1 - k0, len(pts))
    if s.falloff == "none":
        hit = embree.run(o, d, dists=tfar, query="OCCLUDED") >= 0
        return np.count_nonzero(hit.reshape(shape), axis=1).T.astype(np.float64)
    res = embree.run(o, d, dists=tfar, query="INTERSECT", output=1)
    t = res["tfar"].astype(np.float64)
    r = t / s.radius
    weight = np.where(res["primID"] >= 0, 1.0 - r * r, 0.0)  # lecture: W(r) = 1 - r^2
    return weight.reshape(shape).sum(axis=1).T


def _tasks(active: np.ndarray, replicates: int, k0: int, k1: int):
    """Tasks ``(point indices, k0, k1)`` of at most ~_TASK_RAYS rays each."""
    per = max(1, _TASK_RAYS // (replicates * (k1 - k0)))
    for a in range(0, len(active), per):
        pts = active[a : a + per]
        # split the sample range too when one point alone exceeds a task
        step = max(1, _TASK_RAYS // (replicates * len(pts)))
        for j0 in range(k0, k1, step):
            yield pts, j0, min(j0 + step, k1)


def _trace_points(
    scene, points, normals, ids, *, radius, samples, weighting, falloff, seed, target_stderr,
    scale_floor=None, scale_base=None, progress=False,
) -> ReferenceAO:
    n_points = len(points)
    replicates = min(REPLICATES, samples)
    n_cap = samples // replicates  # Sobol' points per replicate
    s = _setup(
        scene, points, normals, ids, radius=radius, weighting=weighting, falloff=falloff,
        seed=seed, replicates=replicates, scale_floor=scale_floor, scale_base=scale_base,
    )
    sums = np.zeros((n_points, replicates))
    count = np.zeros(n_points, dtype=np.int64)  # Sobol' points per replicate used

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

    from tqdm.auto import tqdm

    bar = tqdm(
        total=n_points * replicates * n_cap, unit="ray", unit_scale=True, leave=False,
        desc="reference AO", disable=None if progress else True,
    )
    active = np.arange(n_points)
    k_done = 0
    try:
        for k_next in stages:
            if len(active) == 0:
                break
            tasks = list(_tasks(active, replicates, k_done, k_next))
            for (pts, k0, k1), part in zip(
                tasks, raytrace.map_ordered(functools.partial(_trace_task, s), tasks)
            ):
                if pts[-1] - pts[0] == len(pts) - 1:  # a run of points: add in place
                    sums[pts[0] : pts[-1] + 1] += part
                else:  # adaptive stages: gather, add, scatter
                    sums[pts] += part
                bar.update(part.size * (k1 - k0))
            count[active] = k_next
            k_done = k_next
            if target_stderr is not None:
                _, err = _estimate(sums[active], count[active], replicates)
                active = active[err > target_stderr]
                bar.total = bar.n + len(active) * replicates * (n_cap - k_done)
                bar.refresh()
    finally:
        bar.close()
    occ, err = _estimate(sums, count, replicates)
    return ReferenceAO(occlusion=occ, stderr=err, samples=count * replicates)


def _estimate(sums: np.ndarray, count: np.ndarray, replicates: int):
    """Mean of replicate means and its standard error ``std(ddof=1) / sqrt(M)``."""
    if len(sums) <= _BLOCK_POINTS:
        return _estimate_block(sums, count, replicates)
    parts = _by_blocks(lambda a, b: _estimate_block(sums[a:b], count[a:b], replicates), len(sums))
    return tuple(np.concatenate(p) for p in zip(*parts))


def _estimate_block(sums: np.ndarray, count: np.ndarray, replicates: int):
    if len(sums) == 0:
        return np.zeros(0), np.zeros(0)
    means = sums / np.maximum(count, 1)[:, None]
    occ = means.mean(axis=1)
    if replicates == 1:
        err = np.full(len(sums), _SINGLE_SAMPLE_STDERR)
    else:
        err = means.std(axis=1, ddof=1) / math.sqrt(replicates)
    return occ, err


# ------------------------------------------------------------------------------- the stage
@dataclass(frozen=True)
class ReferenceParams:
    """Parameters of the ``reference`` stage, from a scene's ``[effects.reference]`` table."""

    radius: float = math.inf  # (0, inf] world units: a hit counts only at t < radius
    samples: int = 256  # [1, ~] rays per pixel (the cap with target_stderr)
    weighting: str = "cosine"  # "cosine" | "uniform"
    falloff: str = "none"  # "none" | "quadratic": a hit at t counts 1 - (t / radius)^2
    target: str = "mesh"  # "mesh" | "heightfield" (layer-0 depth closed into a height field)
    seed: int = 0  # [0, ~] sampling pattern
    target_stderr: float | None = None  # (0, ~] adaptive sampling target, or none
    layer: int = 0  # [0, layers) G-buffer layer whose surface is evaluated

    def __post_init__(self):
        _check_options(
            self.radius, self.samples, self.weighting, self.falloff, self.seed,
            self.target_stderr,
        )
        check_choice(self.target, "target", TARGETS)
        check_int(self.layer, "layer", minimum=0)
        if self.target == "heightfield" and self.layer != 0:
            raise ValueError(f"layer must be 0 for target='heightfield', got {self.layer}")
