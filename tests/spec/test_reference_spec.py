"""The ray-traced reference against its specification (ssao_ref.spec.reference).

The fast reference traces float32 rays on Embree; the specification traces float64 rays with
trimesh's NumPy triangle intersector. With the same rays (same Sobol' points, shifts, frame,
hemisphere map and origin), the two engines must agree ray by ray except where float32 versus
float64 rounding decides, and the estimates by what those rays weigh.

Tolerances (``u = 2**-24``; ``S`` the largest coordinate in Embree's frame, the origin's or the
scene's half extent):

- **The rays.** The fast origin is the spec's rounded to float32 (``<= u |o_i|`` per
  coordinate) plus float64 roundings of a few coordinate sums:
  ``|o_f - o_s| <= sqrt(3) u |o_f|_inf + 16 2**-53 (|p|_inf + |shift|_inf)`` (:func:`origin_tol`).
  The fast direction is computed in float32 from the same float32 shifts: about ten roundings
  of unit-sized values per component (the frame, the base cos/sin, the rotation, the products)
  ``<= 16 u`` each component, ``<= 32 u`` in norm, plus the float32 sum ``u1 + s1`` (``<= u``)
  through the hemisphere map's slope ``|dw/du1|`` (``1 / (2 r z)`` cosine, ``1 / r`` uniform;
  ``sqrt`` is 1/2-Hoelder, so never more than ``4 sqrt(u)``) (:func:`direction_tol`).
- **A ray's tube.** At distance ``t`` the two rays are ``<= delta_o + t delta_d`` apart, and
  Embree's float32 triangle test misplaces a point relative to a face's plane or edge by at most
  ``E = EMBREE_ERROR_ULPS u S`` (the bound :mod:`ssao_ref.reference.origins` derives for
  Moeller-Trumbore's side tests); trimesh's float64 test adds its barycentric tolerance
  ``1e-13`` of an edge, below ``tau = 1e-12 S``. So ``eps(t) = E + delta_o + t delta_d + tau``.
- **Hit distances** where both hit: ``|t_f - t_s| <= eps(t) / |cos| + 4 u t`` (the plane's
  misplacement along a ray meeting it at ``cos``, and float32 ``t``).
- **Disagreeing rays.** Between the two rays lies a continuous family of rays inside the tube;
  if one engine hits a face and the other does not, some ray of the family passes through the
  face's boundary, or its hit leaves the segment ``(0, radius)``. So every disagreeing ray must
  be *certified* from the geometry: its segment passes within ``eps(t)`` of a mesh edge, or a
  hit lies within rounding of ``radius``, or the origin within ``eps(0)`` of a face. A ray that
  is not is a failure (one engine is wrong), whatever their number.
- **Estimates.** A ray's weight is in ``[0, 1]``: a disagreeing ray moves the estimate by at
  most ``1 / N`` (``N`` rays); an agreeing hit by ``|t_f^2 - t_s^2| / R^2 <= tol (2 t + tol) /
  R^2`` with the quadratic falloff. ``|O_fast - O_spec| <= (D + sum over agreeing hits) / N``
  (+ ``1e-12`` for float64 summation order). The standard error is ``std(ddof=1) / sqrt(M)`` of
  the replicate means, 1-Lipschitz in them: ``|dSE| <= |d means|_2 / sqrt(M (M - 1))``, plus
  the floor where one estimate is strictly inside (0, 1) and the other is not.
- **Bent normals** (``bent_normal=True``; :func:`compare_bent`). A ray's unoccluded vector
  ``(1 - weight) w [w . n]`` moves by at most its weight's bound times ``|w|^2 <= (1 + dd)^2``
  (``dd`` the direction bound), plus ``dd`` through ``w`` (cosine), or ``2 dd (1 + dd) +
  |n_f - n_s| (1 + dd)`` through ``(w . n) w`` (uniform, ``|n_f - n_s| <= 4 u``: the float32
  normal), plus the fast code's fixed-point rounding (``<= sqrt(3) BENT_QUANTUM / 2``, counted
  twice). A replicate's mean
  vector moves by at most ``e_j``, the mean of those over its rays, and the mean ``V`` by
  ``e = mean e_j``: the two bent normals are at most ``asin(e / |V_s|)`` apart. The standard
  error ``g = N / |V|``, ``N = sqrt(sum_j |P x_j|^2 / (M (M - 1)))``, ``x_j = V_j - V``:
  ``|P_f x_f - P_s x_s| <= |x_f - x_s| + sin(theta) |x_s|`` (``|P_f - P_s| = sin(theta)``), so
  ``|dN| <= (sqrt(sum (e_j + e)^2) + sin(theta) sqrt(sum |x_s|^2)) / sqrt(M (M - 1))`` and
  ``|dg| <= |dN| / (|V_s| - e) + N_s e / (|V_s| (|V_s| - e))`` (radians; the cap at 180
  degrees is 1-Lipschitz).
"""

import math
from collections import defaultdict

import numpy as np
import pytest
import trimesh
from hypothesis import given
from hypothesis import strategies as st

import ssao_ref
from ssao_ref.raster.depth import gbuffer_from_depth
from ssao_ref.raster.rasterizer import rasterize
from ssao_ref.reference import origins, qmc, rays, raytrace
from ssao_ref.reference.estimator import (
    REPLICATES,
    UNKNOWN_DIRECTION_DEG,
    reference_ao,
    reference_ao_at,
    reference_rays,
    stderr_floor,
)
from ssao_ref.scene.meshes import mesh_arrays
from ssao_ref.spec import reference as spec
from ssao_ref.testing import contact
from ssao_ref.testing import strategies as sst
from ssao_ref.testing.analytic import polygon_occlusion
from ssao_ref.testing.contact import corner_mesh, crease_mesh, quad, union

U = origins.UNIT_ROUNDOFF
SAMPLES = 64  # 8 replicates of 8 Sobol' points
SIZE = (32, 24)
PARAMS = {
    "cosine-inf": dict(weighting="cosine", radius=math.inf, falloff="none", seed=0),
    "uniform-quadratic": dict(weighting="uniform", radius=0.5, falloff="quadratic", seed=5),
}
#: Pixels per scene and parameter set: G-buffer creases and contacts, silhouettes, others.
N_CREASE, N_SILHOUETTE, N_OTHER = 16, 4, 10
K_SIGMA = 4.0  # analytic checks of the spec: |est - exact| <= K sigma + the offset band

STATS = defaultdict(lambda: defaultdict(float))


# ------------------------------------------------------------------------------- tolerances
def origin_tol(o_local32, point, shift):
    """``|o_f - o_s|`` bound (module docstring)."""
    o = np.abs(o_local32.astype(np.float64)).max(axis=1)
    return (math.sqrt(3.0) * U * o
            + 16 * 2.0**-53 * (float(np.abs(point).max()) + float(np.abs(shift).max())))


def direction_tol(u1, weighting):
    """``|d_f - d_s|`` bound (module docstring)."""
    with np.errstate(divide="ignore"):
        if weighting == "cosine":
            slope = 1.0 / (2.0 * np.sqrt(u1 * (1.0 - u1)))
        else:
            slope = 1.0 / np.sqrt(u1 * (2.0 - u1))
    return 32 * U + np.minimum(U * slope, 4.0 * math.sqrt(U))


def unit_face_normals(vertices, faces):
    tri = vertices[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    n[length > 0] /= length[length > 0, None]
    return n


def mesh_edges(faces):
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0)


def segment_edge_distance(o, d, T, a, b):
    """Distance between the segment ``o + s d``, ``0 <= s <= T``, and segments ``[a, b]``,
    and ``s`` at the closest points (Ericson, Real-Time Collision Detection, 5.1.9)."""
    D = d * T
    e = b - a
    r = o - a
    aa = float(D @ D)
    ee = np.einsum("ij,ij->i", e, e)
    f = np.einsum("ij,ij->i", e, r)
    c = r @ D
    bb = e @ D
    denom = aa * ee - bb * bb
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 0, np.clip((bb * f - c * ee) / denom, 0.0, 1.0), 0.0)
        t = (bb * s + f) / ee
        lo, hi = t < 0, t > 1
        s = np.where(lo, np.clip(-c / aa, 0.0, 1.0), s)
        s = np.where(hi, np.clip((bb - c) / aa, 0.0, 1.0), s)
        t = np.clip(t, 0.0, 1.0)
    gap = (o + s[:, None] * D) - (a + t[:, None] * e)
    return np.linalg.norm(gap, axis=1), s * T


# ------------------------------------------------------------------------------- fast rays
def fast_pixel_rays(mesh, gbuffer, y, x, kw, samples=SAMPLES):
    """The fast reference's rays of pixel (y, x) (reference_rays, task_rays), float32 in
    Embree's frame, and its scene."""
    prepared = reference_rays(mesh, gbuffer, samples=samples, **kw)
    w = gbuffer.shape[1]
    i = int(np.searchsorted(prepared.pixels, y * w + x))
    assert prepared.pixels[i] == y * w + x
    s = prepared.setup
    o, d = rays.task_rays(s, np.array([i]), 0, samples // s.replicates)
    return o, d, s.scene


def fast_point_setup(mesh, points, normals, towards, kw, samples):
    """reference_ao_at's ray setup, from the public pieces its docstring names."""
    vertices, faces = mesh_arrays(mesh)
    scene = raytrace.cached_scene(vertices, faces)
    pts = np.asarray(points).astype(np.float64)
    nrm = np.asarray(normals, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm, axis=1)[:, None]
    local = pts - scene.shift
    scale = rays.row_absmax(pts) if np.asarray(points).dtype == np.float32 else 0.0
    bound = origins.error_bound(np.maximum(rays.row_absmax(local), scene.extent), scale,
                                point_ulps=2.0)
    facing = None
    if towards is None:
        towards, facing = origins.vertex_free_directions(vertices, faces, pts, nrm)
    else:
        towards = towards / np.linalg.norm(towards, axis=1)[:, None]
    o = origins.offset_origins(local, nrm, towards, bound, facing)
    return rays.make_setup(scene, o, nrm, np.arange(len(pts)), radius=kw["radius"],
                           weighting=kw["weighting"], falloff=kw["falloff"], seed=kw["seed"],
                           replicates=min(REPLICATES, samples))


def embree_hits(scene, o32, d32, radius, falloff):
    """Per ray: counted hit and weight as the fast code traces them (rays.trace_task), and the
    INTERSECT distance and face (tfar = radius), and without the radius."""
    n = len(o32)
    tfar = np.full(n, np.float32(radius))
    res = scene.embree.run(o32, d32, dists=tfar.copy(), query="INTERSECT", output=1)
    face = res["primID"].astype(np.int64)
    t = np.where(face >= 0, res["tfar"].astype(np.float64), np.inf)
    if falloff == "none":
        hit = scene.embree.run(o32, d32, dists=tfar.copy(), query="OCCLUDED") >= 0
        weight = hit.astype(np.float64)
    else:
        hit = face >= 0
        r = t / radius
        weight = np.where(hit, 1.0 - r * r, 0.0)
    res = scene.embree.run(o32, d32, dists=np.full(n, np.inf, np.float32), query="INTERSECT",
                           output=1)
    face_inf = res["primID"].astype(np.int64)
    t_inf = np.where(face_inf >= 0, res["tfar"].astype(np.float64), np.inf)
    return hit, weight, t, face, t_inf, face_inf


# ------------------------------------------------------------------------------- comparison
def certify(k, trace, mesh_data, eps0, eps_slope, tol_t_fn, t_inf_s, t_inf_f, radius):
    """Why ray ``k``'s outcome is decided by rounding (module docstring), or None."""
    vertices, faces, edges, normals, reach_centre, reach = mesh_data
    o, d = trace.origin[k], trace.direction[k]
    # a hit within rounding of the radius, the same hit for both engines
    if math.isfinite(radius) and np.isfinite(t_inf_s) and np.isfinite(t_inf_f):
        tol = tol_t_fn(t_inf_s)
        if abs(t_inf_s - t_inf_f) <= tol and abs(t_inf_s - radius) <= tol + 4 * U * radius:
            return "radius"
    # the segment passes within eps(t) of a mesh edge
    ends = [t for t in (t_inf_s, t_inf_f) if np.isfinite(t)]
    T = max(ends) * (1 + 8 * U) + eps0 if len(ends) == 2 else (
        float(np.linalg.norm(o - reach_centre)) + reach)
    T = min(T, radius * (1 + 8 * U) + eps0)
    dist, s = segment_edge_distance(o, d, T, vertices[edges[:, 0]], vertices[edges[:, 1]])
    margin = dist - (eps0 + s * eps_slope)
    if margin.min() <= 0.0:
        return "edge"
    # the origin within eps(0) of a face
    tri = vertices[faces]
    closest = trimesh.triangles.closest_point(tri, np.repeat(o[None], len(tri), axis=0))
    if np.linalg.norm(closest - o, axis=1).min() <= eps0:
        return "origin"
    return None


def compare_bent(trace, per_ray, dev_d, tol_d, bent_f, bent_se_f, weighting, to_eye, label):
    """The fast bent normal and its error bar against the spec's (module docstring, "Bent
    normals"); ``per_ray`` bounds each ray's weight difference; returns the deviations over
    their bounds."""
    M = int(trace.replicate.max()) + 1
    n = len(trace.weight) // M
    dd = np.maximum(dev_d, tol_d)  # the direction bound (the measured deviation is below it)
    if weighting == "cosine":
        e_ray = per_ray * (1 + dd) ** 2 + dd
    else:
        e_ray = per_ray * (1 + dd) ** 2 + 2 * dd * (1 + dd) + 4 * U * (1 + dd)
    e_ray = e_ray + math.sqrt(3.0) * rays.BENT_QUANTUM
    e_j = e_ray.reshape(M, n).mean(axis=1) + 1e-15
    e = float(e_j.mean())
    v_j = trace.replicate_bent
    v = v_j.mean(axis=0)
    length = float(np.linalg.norm(v))
    b_s = trace.bent_normal if to_eye is None else to_eye @ trace.bent_normal
    b_f = np.asarray(bent_f, float)
    if not length > e:  # no ray (or next to none) got through: nothing to bound the direction by
        assert np.linalg.norm(b_f) in (0.0, pytest.approx(1.0, abs=1e-12)), (label, b_f)
        return 0.0, 0.0
    assert abs(np.linalg.norm(b_f) - 1.0) <= 1e-12, (label, b_f)
    sin_theta = e / length
    angle = math.asin(min(1.0, float(np.linalg.norm(np.cross(b_f, b_s)))))
    assert angle <= math.asin(sin_theta) + 1e-12, (label, b_f, b_s, angle, sin_theta)
    if M == 1:
        assert bent_se_f == trace.bent_normal_stderr_deg == UNKNOWN_DIRECTION_DEG
        return angle / math.asin(sin_theta), 0.0
    # replicates that surely saw an unoccluded ray (those within e_j of zero may go either way)
    surely = int(np.count_nonzero(np.linalg.norm(v_j, axis=1) > e_j))
    x_s = v_j - v
    x_s_perp = x_s - np.outer(x_s @ trace.bent_normal, trace.bent_normal)
    n_s = math.sqrt(float(np.sum(x_s_perp**2)) / (M * (M - 1)))
    d_n = (math.sqrt(float(np.sum((e_j + e) ** 2))) + sin_theta * math.sqrt(float(np.sum(x_s**2)))
           ) / math.sqrt(M * (M - 1))
    d_g = math.degrees(d_n / (length - e) + n_s * e / (length * (length - e))) + 1e-9
    d_se = abs(bent_se_f - trace.bent_normal_stderr_deg)
    unknown = (bent_se_f == UNKNOWN_DIRECTION_DEG, trace.bent_normal_stderr_deg
               == UNKNOWN_DIRECTION_DEG)
    if unknown[0] != unknown[1]:
        # one says "unknown" (fewer than two replicates saw a ray, or no spread): the spec's
        # replicates must be within their bounds of that
        assert surely < 2 or n_s <= d_n or d_se <= d_g, (
            label, bent_se_f, trace.bent_normal_stderr_deg, surely, n_s, d_n)
    elif not unknown[0]:
        assert d_se <= d_g, (label, bent_se_f, trace.bent_normal_stderr_deg, d_g)
    return angle / math.asin(sin_theta), d_se / d_g


def compare_point(mesh_data, trace, est_s, se_s, o32, d32, scene, est_f, se_f, kw, label,
                  bent_f=None, bent_se_f=None, to_eye=None):
    """Ray-by-ray and estimate comparison of one point (module docstring); returns stats.
    With ``bent_f`` (the fast bent normal, eye space with ``to_eye``) and ``bent_se_f``, the
    bent normals are compared too (:func:`compare_bent`)."""
    vertices, faces, edges, normals, _, _ = mesh_data
    radius, falloff, weighting = kw["radius"], kw["falloff"], kw["weighting"]
    n_rays = len(trace.weight)
    assert len(o32) == n_rays
    # the same rays
    o_f = o32.astype(np.float64) + scene.shift
    d_f = d32.astype(np.float64)
    dev_o = np.linalg.norm(o_f - trace.origin, axis=1)
    tol_o = origin_tol(o32, trace.point, scene.shift)
    dev_d = np.linalg.norm(d_f - trace.direction, axis=1)
    tol_d = direction_tol(trace.u1, weighting)
    assert np.all(dev_o <= tol_o), (label, dev_o.max(), tol_o.max())
    assert np.all(dev_d <= tol_d), (label, dev_d.max(), np.argmax(dev_d / tol_d))
    # the engines
    hit_f, w_f, t_f, face_f, t_inf_f, _ = embree_hits(scene, o32, d32, radius, falloff)
    s_emb = max(float(np.abs(o32).max()), scene.extent)
    e_emb = origins.EMBREE_ERROR_ULPS * U * s_emb
    eps0 = e_emb + tol_o + 1e-12 * s_emb  # eps(t) = eps0 + t * tol_d
    hit_s, t_s = trace.occluded, trace.t
    cos_s = np.abs(np.einsum("ij,ij->i", trace.direction, normals[np.maximum(trace.face, 0)]))
    both = hit_s & hit_f
    with np.errstate(divide="ignore", invalid="ignore"):
        tol_t = np.where(both, (eps0 + t_s * tol_d) / cos_s + 4 * U * t_s, 0.0)
    dt = np.zeros(n_rays)
    dt[both] = np.abs(t_f[both] - t_s[both])
    disagree = (hit_s != hit_f) | (both & ~(dt <= tol_t))
    reasons = []
    for k in np.flatnonzero(disagree):
        t_inf_s = spec.first_hits(vertices, faces, trace.origin[k:k + 1],
                                  trace.direction[k:k + 1])[0][0]

        def tol_t_fn(t, k=k):
            c = abs(float(trace.direction[k] @ normals[max(int(trace.face[k]), 0)]))
            return (eps0[k] + t * tol_d[k]) / max(c, 1e-300) + 4 * U * t

        why = certify(k, trace, mesh_data, eps0[k], tol_d[k], tol_t_fn, t_inf_s, t_inf_f[k],
                      radius)
        assert why is not None, (
            f"{label}: ray {k} disagrees and is not decided by rounding: spec t={t_s[k]!r} "
            f"face {trace.face[k]}, Embree t={t_f[k]!r} face {face_f[k]} (t without radius: "
            f"spec {t_inf_s!r}, Embree {t_inf_f[k]!r}), dir {trace.direction[k]}")
        reasons.append(why)
    # the estimates
    per_ray = np.where(disagree, 1.0, 0.0)
    if falloff == "quadratic" and math.isfinite(radius):
        ok = both & ~disagree
        per_ray[ok] += tol_t[ok] * (2 * t_s[ok] + tol_t[ok]) / radius**2
    M = int(trace.replicate.max()) + 1
    n = n_rays // M
    bound_est = per_ray.sum() / n_rays + 1e-12
    assert abs(est_f - est_s) <= bound_est, (label, est_f, est_s, bound_est, reasons)
    d_means = per_ray.reshape(M, n).sum(axis=1) / n
    # one replicate: stderr 0.5 whatever the rays
    bound_se = float(np.linalg.norm(d_means)) / math.sqrt(M * (M - 1)) + 1e-12 if M > 1 else 0.0
    if M > 1 and (0.0 < est_f < 1.0) != (0.0 < est_s < 1.0):
        bound_se += float(stderr_floor(n, M))
    assert abs(se_f - se_s) <= bound_se, (label, se_f, se_s, bound_se)
    # the Embree weights give the fast estimate (the rays compared are the ones it traced)
    means_f = w_f.reshape(M, n).mean(axis=1)
    assert abs(means_f.mean() - est_f) <= 1e-12, (label, means_f.mean(), est_f)
    dev_b = dev_bse = 0.0
    if bent_f is not None:
        dev_b, dev_bse = compare_bent(trace, per_ray, dev_d, tol_d, bent_f, bent_se_f,
                                      weighting, to_eye, label)
    return dict(rays=n_rays, disagree=int(disagree.sum()), reasons=reasons, dev_b=dev_b,
                dev_bse=dev_bse,
                d_est=abs(est_f - est_s), d_se=abs(se_f - se_s), bound_est=bound_est,
                dev_o=float((dev_o / tol_o).max()), dev_d=float((dev_d / tol_d).max()),
                dev_t=float(np.max(np.where(both & ~disagree, dt / np.where(tol_t > 0, tol_t, 1),
                                            0.0))))


def mesh_data_of(mesh):
    vertices, faces = mesh_arrays(mesh)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    return (vertices, faces, mesh_edges(faces), unit_face_normals(vertices, faces),
            0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo)))


def record(name, stats):
    s = STATS[name]
    s["points"] += 1
    s["rays"] += stats["rays"]
    s["disagree"] += stats["disagree"]
    for r in stats["reasons"]:
        s["by_" + r] += 1
    for key in ("d_est", "d_se", "dev_o", "dev_d", "dev_t", "dev_b", "dev_bse"):
        s["max_" + key] = max(s["max_" + key], stats[key])


# ------------------------------------------------------------------------------- pixels
def pick_pixels(gbuffer, seed):
    """Covered pixels: creases and contacts (the neighbours with another normal that are
    nearest in depth), silhouettes (an empty or far neighbour), and others, seeded."""
    z = gbuffer.depth[0].astype(np.float64)
    nrm = gbuffer.normal[0].astype(np.float64)
    cov = np.isfinite(z)
    h, w = z.shape
    crease_gap = np.full((h, w), np.inf)  # smallest relative depth gap to a neighbour turned away
    sil = np.zeros((h, w), bool)
    for dy, dx in ((0, 1), (1, 0), (0, -1), (-1, 0)):
        ys, yn = slice(max(0, -dy), h - max(0, dy)), slice(max(0, dy), h - max(0, -dy))
        xs, xn = slice(max(0, -dx), w - max(0, dx)), slice(max(0, dx), w - max(0, -dx))
        a, b = cov[ys, xs], cov[yn, xn]
        with np.errstate(invalid="ignore"):
            rel = np.abs(z[ys, xs] - z[yn, xn]) / z[ys, xs]
            dot = np.einsum("ijk,ijk->ij", nrm[ys, xs], nrm[yn, xn])
        turned = a & b & (dot < 0.95)
        crease_gap[ys, xs] = np.where(turned, np.minimum(crease_gap[ys, xs], rel),
                                      crease_gap[ys, xs])
        sil[ys, xs] |= a & (~b | ~(rel < 0.05))
    rng = np.random.default_rng(seed)
    cand = np.argwhere(np.isfinite(crease_gap))
    gap = crease_gap[tuple(cand.T)] + rng.uniform(0, 1e-9, len(cand))  # ties at random
    chosen = [tuple(p) for p in cand[np.argsort(gap)[:N_CREASE]]]
    cand = np.argwhere(sil)
    chosen += [tuple(p) for p in cand[rng.permutation(len(cand))] if tuple(p) not in chosen
               ][:N_SILHOUETTE]
    rest = [tuple(p) for p in np.argwhere(cov) if tuple(p) not in chosen]
    k = N_CREASE + N_SILHOUETTE + N_OTHER - len(chosen)
    chosen += [rest[i] for i in rng.permutation(len(rest))[:k]]
    return chosen, int(np.isfinite(crease_gap).sum())


@pytest.mark.parametrize("params", list(PARAMS))
@pytest.mark.parametrize("name", ssao_ref.builtin_scene_names())
def test_reference_ao_equals_spec_at_pixels_of_builtin_scenes(name, params):
    kw = PARAMS[params]
    scene = ssao_ref.builtin_scene(name).with_size(*SIZE)
    gb = rasterize(scene.mesh, scene.camera)
    fast = reference_ao(scene.mesh, gb, samples=SAMPLES, bent_normal=True, **kw)
    md = mesh_data_of(scene.mesh)
    pixels, n_crease = pick_pixels(gb, seed=len(name))
    assert n_crease > 0, (name, "no crease or contact pixel found")
    to_eye = gb.camera.eye_from_world[:3, :3]
    for y, x in pixels:
        est_s, se_s, trace = spec.reference_pixel_spec(scene.mesh, gb, y, x, samples=SAMPLES,
                                                       **kw)
        o32, d32, tscene = fast_pixel_rays(scene.mesh, gb, y, x, kw)
        stats = compare_point(md, trace, est_s, se_s, o32, d32, tscene,
                              float(fast.occlusion[y, x]), float(fast.stderr[y, x]), kw,
                              f"{name} {params} ({y}, {x})", fast.bent_normal[y, x],
                              float(fast.bent_normal_stderr_deg[y, x]), to_eye)
        record(f"{name}/{params}", stats)
    s = STATS[f"{name}/{params}"]
    print(f"\n{name}/{params}: {int(s['points'])} px, {int(s['rays'])} rays, "
          f"{int(s['disagree'])} disagree (edge {int(s['by_edge'])}, radius "
          f"{int(s['by_radius'])}, origin {int(s['by_origin'])}); max |dO| {s['max_d_est']:.3g}, "
          f"max |dSE| {s['max_d_se']:.3g}; rays/tol: origin {s['max_dev_o']:.3g}, dir "
          f"{s['max_dev_d']:.3g}, t {s['max_dev_t']:.3g}; bent/bound {s['max_dev_b']:.3g}, "
          f"bent SE/bound {s['max_dev_bse']:.3g}")


@pytest.mark.parametrize("name", ["corner", "stairs"])
def test_reference_ao_equals_spec_on_a_depth_buffer(name):
    """A G-buffer read from a depth buffer: both find the pixel's surface on the mesh
    (mesh_surface) and trace from there."""
    kw = PARAMS["cosine-inf"]
    scene = ssao_ref.builtin_scene(name).with_size(*SIZE)
    gb0 = rasterize(scene.mesh, scene.camera)
    gb = gbuffer_from_depth(gb0.depth[0], scene.camera)
    assert gb.depth_error is not None
    fast = reference_ao(scene.mesh, gb, samples=SAMPLES, bent_normal=True, **kw)
    md = mesh_data_of(scene.mesh)
    pixels, _ = pick_pixels(gb0, seed=1)
    for y, x in pixels[:8]:
        est_s, se_s, trace = spec.reference_pixel_spec(scene.mesh, gb, y, x, samples=SAMPLES,
                                                       **kw)
        # the spec's point lies on the mesh (mesh_surface's hit), not at the buffer's depth
        tri = md[0][md[1]]
        on = trimesh.triangles.closest_point(tri, np.repeat(trace.point[None], len(tri), 0))
        assert np.linalg.norm(on - trace.point, axis=1).min() <= 1e-12 * 8
        o32, d32, tscene = fast_pixel_rays(scene.mesh, gb, y, x, kw)
        stats = compare_point(md, trace, est_s, se_s, o32, d32, tscene,
                              float(fast.occlusion[y, x]), float(fast.stderr[y, x]), kw,
                              f"{name} depth ({y}, {x})", fast.bent_normal[y, x],
                              float(fast.bent_normal_stderr_deg[y, x]),
                              gb.camera.eye_from_world[:3, :3])
        record(f"{name}/depth", stats)


def test_reference_ao_equals_spec_on_a_deeper_layer():
    """Layer 1 of a depth-peeled G-buffer: its points are seen from the eye's side too."""
    kw = PARAMS["uniform-quadratic"]
    scene = ssao_ref.builtin_scene("default").with_size(*SIZE)
    gb = rasterize(scene.mesh, scene.camera, layers=2)
    fast = reference_ao(scene.mesh, gb, layer=1, samples=SAMPLES, bent_normal=True, **kw)
    md = mesh_data_of(scene.mesh)
    covered = np.argwhere(np.isfinite(gb.depth[1]))
    assert len(covered) >= 8
    rng = np.random.default_rng(4)
    for y, x in covered[rng.permutation(len(covered))[:8]]:
        est_s, se_s, trace = spec.reference_pixel_spec(scene.mesh, gb, y, x, layer=1,
                                                       samples=SAMPLES, **kw)
        prepared = reference_rays(scene.mesh, gb, layer=1, samples=SAMPLES, **kw)
        i = int(np.searchsorted(prepared.pixels, y * SIZE[0] + x))
        o32, d32 = rays.task_rays(prepared.setup, np.array([i]), 0, SAMPLES // REPLICATES)
        stats = compare_point(md, trace, est_s, se_s, o32, d32, prepared.setup.scene,
                              float(fast.occlusion[y, x]), float(fast.stderr[y, x]), kw,
                              f"default layer 1 ({y}, {x})", fast.bent_normal[y, x],
                              float(fast.bent_normal_stderr_deg[y, x]),
                              gb.camera.eye_from_world[:3, :3])
        record("default/layer1", stats)


# ------------------------------------------------------------------------------- analytic
SHIFT = np.array([0.37, -0.21, 0.13])
L_FACE = contact.SIZE  # the contact meshes' side
SAMPLES_ANALYTIC = 256






def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)






def box_on_floor():
    """A unit box on the floor y=0, its face x = 1 towards the open floor (x < 1)."""
    L = L_FACE
    floor = quad([L, 0, -L], [-L, 0, -L], [-L, 0, L], [L, 0, L])
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([1.5, 0.5, 0])
    return union(floor, box)


def backfacing_ceiling():
    """A quad at y = 1 wound to face up (+y), away from the points below it: rays hit its back."""
    return quad([-1, 1, -1], [-1, 1, 1], [1, 1, 1], [1, 1, -1])


CEILING = np.array([[-1, 1, -1], [-1, 1, 1], [1, 1, 1], [1, 1, -1]], float)
SIDE_FACE = np.array([[1, 0, -0.5], [1, 0, 0.5], [1, 1, 0.5], [1, 1, -0.5]], float)


def wall_occlusion(c, weighting):
    """A floor point at distance ``c R`` from an infinite wall, radius ``R``."""
    if weighting == "cosine":
        return (math.acos(c) - c * math.sqrt(1 - c * c)) / math.pi
    return (1 - c) / 2


def band(mesh, L):
    """The offset band of test_reference_contact: ``5 eps / L``, ``eps`` the largest origin
    move, ``L`` the distance to the nearest end of a face through the point (or the radius)."""
    S = max(0.5 * float(np.max(mesh.bounds[1] - mesh.bounds[0])),
            float(np.max(np.abs(mesh.bounds))))
    return 5.0 * float(origins.max_offset(origins.error_bound(S))) / L


# name: (mesh, point, normal, towards, radius, expected(weighting) or None, band length L)
CASES = {
    "crease": (crease_mesh, [0, 0, 0.3], [0, 1, 0], [-1, 1, 0.25], math.inf,
               lambda w: 0.5, L_FACE - 0.3),
    "crease-vertex-no-towards": (lambda: crease_mesh(split=True), [0, 0, 0], [0, 1, 0], None,
                                 math.inf, lambda w: 0.5, L_FACE),
    "wall-at-0.25R": (crease_mesh, [-0.25, 0, 0.3], [0, 1, 0], None, 1.0,
                      lambda w: wall_occlusion(0.25, w), 1.0),
    "room-corner-vertex": (corner_mesh, [0, 0, 0], [0, 1, 0], None, 1.0, lambda w: 0.75, 1.0),
    "box-face-at-0.2": (box_on_floor, [0.8, 0, 0], [0, 1, 0], None, math.inf,
                        lambda w: polygon_occlusion(SIDE_FACE - [0.8, 0, 0], w, [0, 1, 0]), 1.0),
    "box-contact": (box_on_floor, [1, 0, 0], [0, 1, 0], [-1, 1, 0.1], math.inf,
                    lambda w: 0.5, 0.5),
    "backfacing-ceiling": (backfacing_ceiling, [0.2, 0, 0.1], [0, 1, 0], None, math.inf,
                           lambda w: polygon_occlusion(CEILING - [0.2, 0, 0.1], w, [0, 1, 0]),
                           1.0),
    "sphere-float32": (lambda: trimesh.creation.icosphere(3, radius=0.5).apply_translation(
        [0, 2, 0]), [0.1, 0, 0.05], [0, 1, 0], None, math.inf, None, 1.0),
}


@pytest.mark.parametrize("weighting", ["cosine", "uniform"])
@pytest.mark.parametrize("case", list(CASES))
def test_reference_ao_at_equals_spec_on_analytic_cases(case, weighting):
    make, point, normal, towards, radius, expected, L = CASES[case]
    mesh = make()
    mesh.apply_translation(SHIFT)  # off the world origin: Embree's frame shift is exercised
    p = np.asarray(point, float) + SHIFT
    snap = np.linalg.norm(mesh.vertices - p, axis=1)
    if snap.min() <= 1e-12:  # the mesh's own vertex (the vertex rule matches exact vertices)
        p = np.array(mesh.vertices[int(np.argmin(snap))])
    float32 = case.endswith("float32")
    pts = np.array([p, p], np.float32 if float32 else np.float64)
    nrm = np.array([normal, normal], float)
    tw = None if towards is None else np.array([unit(towards)] * 2)
    kw = dict(weighting=weighting, radius=radius, falloff="none", seed=3)
    fast = reference_ao_at(mesh, pts, nrm, towards=tw, samples=SAMPLES_ANALYTIC,
                           bent_normal=True, **kw)
    setup = fast_point_setup(mesh, pts, nrm, tw, kw, SAMPLES_ANALYTIC)
    o32, d32 = rays.task_rays(setup, np.array([1]), 0, SAMPLES_ANALYTIC // setup.replicates)
    point_error = 2 * U * float(np.abs(pts[1].astype(float)).max()) if float32 else 0.0
    est_s, se_s, trace = spec.reference_point_spec(
        mesh, pts[1].astype(float), normal, None if tw is None else tw[1],
        samples=SAMPLES_ANALYTIC, index=1, point_error=point_error, **kw)
    stats = compare_point(mesh_data_of(mesh), trace, est_s, se_s, o32, d32, setup.scene,
                          float(fast.occlusion[1]), float(fast.stderr[1]), kw,
                          f"{case} {weighting}", fast.bent_normal[1],
                          float(fast.bent_normal_stderr_deg[1]))
    record(f"analytic/{case}", stats)
    print(f"\n{case}/{weighting}: {stats['rays']} rays, {stats['disagree']} disagree "
          f"{stats['reasons']}; spec {est_s:.6f} +- {se_s:.3g}, fast {float(fast.occlusion[1]):.6f}"
          f" +- {float(fast.stderr[1]):.3g}")
    if expected is not None:  # the spec itself against the closed form
        exact = expected(weighting)
        assert abs(est_s - exact) <= K_SIGMA * se_s + band(mesh, L), (est_s, se_s, exact)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reference_ao_at_equals_spec_at_an_open_crease_end(seed):
    """The end vertex of an open crease: rays passing within rounding of the faces' open end
    edges are decided by rounding (origins module docstring, "Limits"), and are certified as
    such; the estimates differ by at most those rays' weight."""
    mesh = crease_mesh()
    mesh.apply_translation(SHIFT)
    p = np.array(mesh.vertices[int(np.argmin(np.linalg.norm(
        mesh.vertices - ([0, 0, -L_FACE] + SHIFT), axis=1)))])
    pts, nrm = np.array([p, p]), np.array([[0.0, 1, 0]] * 2)
    tw = np.array([unit([-1, 1, 0.25])] * 2)
    kw = dict(weighting="cosine", radius=math.inf, falloff="none", seed=seed)
    samples = 1024
    fast = reference_ao_at(mesh, pts, nrm, towards=tw, samples=samples, **kw)
    setup = fast_point_setup(mesh, pts, nrm, tw, kw, samples)
    o32, d32 = rays.task_rays(setup, np.array([1]), 0, samples // setup.replicates)
    est_s, se_s, trace = spec.reference_point_spec(mesh, p, nrm[1], tw[1], samples=samples,
                                                   index=1, **kw)
    stats = compare_point(mesh_data_of(mesh), trace, est_s, se_s, o32, d32, setup.scene,
                          float(fast.occlusion[1]), float(fast.stderr[1]), kw, f"open end {seed}")
    record("analytic/open-crease-end", stats)
    print(f"\nopen crease end, seed {seed}: {stats['disagree']} of {stats['rays']} rays disagree "
          f"{stats['reasons']}; |dO| {stats['d_est']:.3g} <= {stats['bound_est']:.3g}")


def test_certify_accepts_rounding_and_refuses_the_rest():
    """The certificate of a disagreeing ray (module docstring) is not a blanket pass."""
    from types import SimpleNamespace

    mesh = quad([-1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1])  # the floor y = 0, facing +y
    md = mesh_data_of(mesh)

    def why(origin, direction, t_s, t_f, radius=math.inf):
        tr = SimpleNamespace(origin=np.array([origin], float),
                             direction=np.array([unit(direction)]), face=np.array([0]))
        eps0, slope = 1e-7, 32 * U
        return certify(0, tr, md, eps0, slope, lambda t: eps0 + t * slope + 4 * U * t, t_s, t_f,
                       radius)

    assert why([0.3, 1, -0.5], [0, -1, 0], 1.0, 1.0) is None  # a plain hit, far from edges
    assert why([0.3, 1, -0.5], [0, -1, 0], math.inf, 1.0) is None  # one engine misses: wrong
    assert why([1, 1, 0.2], [0, -1, 0], math.inf, 1.0) == "edge"  # through the edge x = 1
    assert why([1 + 1e-3, 1, 0.2], [0, -1, 0], math.inf, 1.0) is None  # 1e-3 outside: wrong
    assert why([0.3, 1, -0.5], [0, -1, 0], 1.0, 1.0, radius=1.0) == "radius"
    assert why([0.3, 1, -0.5], [0, -1, 0], 1.0, 1.0, radius=1.001) is None
    assert why([0.3, 1e-8, -0.5], [0, 1, 0], math.inf, 1e-8) == "origin"


@pytest.mark.parametrize("samples", [1, 5, 60])
def test_reference_ao_at_equals_spec_with_few_and_uneven_samples(samples):
    """M = min(REPLICATES, samples) replicates of samples // M points: one sample (stderr 0.5),
    fewer samples than replicates, and a count that is not a multiple of REPLICATES."""
    mesh = crease_mesh()
    p = np.array([[-0.1, 0, 0.3]] * 3)
    nrm = np.array([[0.0, 1, 0]] * 3)
    tw = np.array([unit([-1, 1, 0.25])] * 3)
    kw = dict(weighting="cosine", radius=math.inf, falloff="none", seed=9)
    fast = reference_ao_at(mesh, p, nrm, towards=tw, samples=samples, bent_normal=True, **kw)
    setup = fast_point_setup(mesh, p, nrm, tw, kw, samples)
    o32, d32 = rays.task_rays(setup, np.array([2]), 0, samples // setup.replicates)
    est_s, se_s, trace = spec.reference_point_spec(mesh, p[2], nrm[2], tw[2], samples=samples,
                                                   index=2, **kw)
    m = min(REPLICATES, samples)
    assert len(trace.weight) == m * (samples // m) == int(fast.samples[2])
    stats = compare_point(mesh_data_of(mesh), trace, est_s, se_s, o32, d32, setup.scene,
                          float(fast.occlusion[2]), float(fast.stderr[2]), kw, f"samples {samples}",
                          fast.bent_normal[2], float(fast.bent_normal_stderr_deg[2]))
    record("analytic/samples", stats)
    if samples == 1:
        assert se_s == 0.5


# ------------------------------------------------------------------------------- the spec's parts
def test_spec_traces_with_trimesh_triangle_intersector_not_embree(monkeypatch):
    # the engine is trimesh's pure-NumPy module, and Embree is never touched for a rasterized
    # G-buffer's pixel
    assert spec.ray_triangle.__name__ == "trimesh.ray.ray_triangle"
    calls = []
    real = spec.ray_triangle.ray_triangle_id

    def counting(*a, **k):
        calls.append(1)
        return real(*a, **k)

    def no_embree(*a, **k):
        raise AssertionError("the specification must not trace on Embree")

    monkeypatch.setattr(spec.ray_triangle, "ray_triangle_id", counting)
    for fn in ("build_scene", "cached_scene", "first_hits", "map_ordered"):
        monkeypatch.setattr(raytrace, fn, no_embree)
    scene = ssao_ref.builtin_scene("corner").with_size(12, 9)
    gb = rasterize(scene.mesh, scene.camera)
    y, x = np.argwhere(np.isfinite(gb.depth[0]))[0]
    est, se, trace = spec.reference_pixel_spec(scene.mesh, gb, y, x, samples=16)
    assert len(calls) > 0 and trace.t.shape == (16,)


def test_first_hits_exact_cases():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 2, 0], [3, 3, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2], [0, 4, 5]])  # two triangles and a degenerate one
    o = np.array([[0.2, 0.2, 1.0],  # straight down onto triangle 0 at t = 1
                  [0.5, 0.5, 1.0],  # through the shared edge: hit (no crack)
                  [0.2, 0.2, 1.0],  # upwards: nothing
                  [2.5, 2.5, 1.0],  # onto the degenerate face's line: never hit
                  [-1.0, 0.25, 1e-7]])  # grazing at |cos| = 1e-7 < trimesh's 1e-5 cut
    d = np.array([[0, 0, -1], [0, 0, -1], [0, 0, 1], [0, 0, -1], unit([1, 0, -1e-7])])
    t, face = spec.first_hits(v, f, o, d)
    assert t[0] == pytest.approx(1.0, abs=1e-15) and face[0] == 0
    assert t[1] == pytest.approx(1.0, abs=1e-15) and face[1] in (0, 1)
    assert np.isinf(t[2]) and face[2] == -1
    assert np.isinf(t[3]) and face[3] == -1
    assert face[4] in (0, 1) and t[4] == pytest.approx(1.0, rel=1e-6)
    t, face = spec.first_hits(v, f, o[:1], d[:1], t_max=1.0)  # t < t_max only
    assert np.isinf(t[0]) and face[0] == -1


def test_spec_steps_equal_the_fast_parts():
    rng = np.random.default_rng(2)
    normals = rng.normal(size=(200, 3))
    normals[:5] = [[0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 0, -1 + 1e-9], [0, 1e-9, -1]]
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    t1_fast, t2_fast = qmc.tangent_frames(normals)
    for i, n in enumerate(normals):
        t1, t2 = spec.tangent_frame(n)
        np.testing.assert_array_equal(t1, t1_fast[:, i])
        np.testing.assert_array_equal(t2, t2_fast[:, i])
        np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)
    points = rng.normal(size=(200, 3)) * 3
    towards = rng.normal(size=(200, 3))
    towards /= np.linalg.norm(towards, axis=1)[:, None]
    bound = rng.uniform(1e-7, 1e-5, 200)
    facing = np.where(rng.uniform(size=200) < 0.5, np.nan, rng.uniform(0, 1, 200))
    fast = origins.offset_origins(points, normals, towards, bound, facing)
    for i in range(200):
        o = spec.ray_origin(points[i], normals[i], towards[i], bound[i],
                            None if np.isnan(facing[i]) else facing[i])
        np.testing.assert_allclose(o, fast[i], rtol=0, atol=1e-15 * 3 * 8)
    assert spec.origin_bound(np.array([3.0, -5.0, 1.0]), np.zeros(3), 2.0) == pytest.approx(
        float(origins.error_bound(5.0)), rel=1e-15)
    # the hemisphere map: unit directions, the fast code's (r, z)
    u1 = rng.uniform(size=1000).astype(np.float32)
    for weighting in ("cosine", "uniform"):
        r32, z32 = np.empty_like(u1), np.empty_like(u1)
        qmc.hemisphere_map(u1, weighting, r32, z32)
        w = spec.hemisphere_direction(u1.astype(float), np.zeros(1000), weighting,
                                      np.array([1.0, 0, 0]), np.array([0, 1.0, 0]),
                                      np.array([0, 0, 1.0]))
        np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1.0, atol=1e-15)
        np.testing.assert_allclose(w[:, 0], r32, atol=4 * U)
        np.testing.assert_allclose(w[:, 2], z32, atol=4 * U)
    # the shifted points: the fast generator's base points and shifts
    j, i, u1s, phi = spec.shifted_points(11, 7, 8, 32)
    b1, _, _ = qmc.base_points(32)
    s1, ps = qmc.cranley_patterson_shifts(11, np.array([7]), 8)
    np.testing.assert_array_equal(u1s, np.mod(b1[i].astype(float) + s1[j, 0], 1.0))
    assert np.all((u1s >= 0) & (u1s < 1))
    assert len(set(zip(j.tolist(), i.tolist()))) == 256


def test_replicate_estimate_floor_and_single_sample():
    w = np.zeros(64)
    w[::2] = 1.0  # every replicate 0.5: spread 0, the floor applies
    est, se, means = spec.replicate_estimate(w, 8, 8)
    assert est == 0.5 and se == pytest.approx(float(stderr_floor(8, 8)))
    np.testing.assert_array_equal(means, 0.5)
    assert spec.replicate_estimate(np.zeros(64), 8, 8)[:2] == (0.0, 0.0)  # exact 0 keeps 0
    assert spec.replicate_estimate(np.ones(1), 1, 1)[:2] == (1.0, 0.5)
    w = np.arange(16) / 16.0
    est, se, _ = spec.replicate_estimate(w, 4, 4)
    means = w.reshape(4, 4).mean(axis=1)
    assert se == pytest.approx(means.std(ddof=1) / 2.0)


def test_hit_weight():
    t = np.array([0.1, 0.5, 0.49, np.inf])
    occ, w = spec.hit_weight(t, 0.5, "quadratic")
    np.testing.assert_array_equal(occ, [True, False, True, False])
    np.testing.assert_allclose(w, [1 - 0.04, 0.0, 1 - 0.98**2, 0.0])
    occ, w = spec.hit_weight(t, math.inf, "quadratic")
    np.testing.assert_array_equal(w, [1.0, 1.0, 1.0, 0.0])
    np.testing.assert_array_equal(spec.hit_weight(t, 0.5, "none")[1], [1.0, 0.0, 1.0, 0.0])


def test_pixel_spec_takes_the_reference_stage_table():
    from dataclasses import asdict

    from ssao_ref.reference.estimator import ReferenceParams

    scene = ssao_ref.builtin_scene("corner").with_size(12, 9)
    gb = rasterize(scene.mesh, scene.camera)
    params = ReferenceParams(samples=16, radius=1.0, weighting="uniform", seed=2)
    est, se, trace = spec.reference_pixel_spec(scene.mesh, gb, 4, 6, **asdict(params))
    kw = dict(radius=1.0, weighting="uniform", falloff="none", seed=2)
    assert (est, se) == spec.reference_pixel_spec(scene.mesh, gb, 4, 6, samples=16, **kw)[:2]
    fast = reference_ao(scene.mesh, gb, **asdict(params))
    o32, d32, tscene = fast_pixel_rays(scene.mesh, gb, 4, 6, kw, samples=16)
    stats = compare_point(mesh_data_of(scene.mesh), trace, est, se, o32, d32, tscene,
                          float(fast.occlusion[4, 6]), float(fast.stderr[4, 6]), kw, "table")
    assert stats["rays"] == 16


def test_pixel_spec_empty_pixel_and_bad_input():
    scene = ssao_ref.builtin_scene("sphere-on-plane").with_size(16, 12)
    gb = rasterize(scene.mesh, scene.camera)
    ys, xs = np.nonzero(~np.isfinite(gb.depth[0]))
    assert spec.reference_pixel_spec(scene.mesh, gb, ys[0], xs[0], samples=8) == (0.0, 0.0, None)
    with pytest.raises(ValueError, match="target"):
        spec.reference_pixel_spec(scene.mesh, gb, 5, 5, target="heightfield")
    with pytest.raises(ValueError, match="target_stderr"):
        spec.reference_pixel_spec(scene.mesh, gb, 5, 5, target_stderr=0.01)
    with pytest.raises(ValueError, match="y"):
        spec.reference_pixel_spec(scene.mesh, gb, 12, 5)
    with pytest.raises(ValueError, match="weighting"):
        spec.reference_point_spec(scene.mesh, [0, 0, 0], [0, 1, 0], None, weighting="lambert")
    with pytest.raises(ValueError, match="normal"):
        spec.reference_point_spec(scene.mesh, [0, 0, 0], [0, 0, 0], None)


def test_trace_fields():
    mesh = box_on_floor()
    est, se, tr = spec.reference_point_spec(mesh, [0.8, 0, 0], [0, 1, 0], [-1, 1, 0],
                                            samples=24, radius=2.0, falloff="quadratic")
    K = 24
    for name in ("origin", "direction"):
        assert getattr(tr, name).shape == (K, 3)
    for name in ("t", "face", "occluded", "weight", "replicate", "sobol_index", "u1", "phi"):
        assert getattr(tr, name).shape == (K,)
    assert tr.replicate_means.shape == (8,)
    np.testing.assert_array_equal(tr.face >= 0, tr.occluded)
    np.testing.assert_array_equal(np.isfinite(tr.t), tr.occluded)
    assert np.all(tr.t[tr.occluded] < 2.0)
    np.testing.assert_allclose(tr.weight, np.where(tr.occluded, 1 - (tr.t / 2.0) ** 2, 0))
    assert est == pytest.approx(tr.weight.mean()) and se > 0
    # each ray's origin clears the point towards free space; directions in the hemisphere
    assert np.all(tr.direction @ tr.normal > 0)
    assert np.all((tr.origin - tr.point) @ tr.towards > 0)


# ------------------------------------------------------------------------------- every pixel
@pytest.mark.parametrize("name", ssao_ref.builtin_scene_names())
def test_reference_ao_equals_spec_at_every_pixel_of_builtin_scenes(name):
    """Every covered pixel of each built-in scene at 12x9 (the sampled pixels above are at
    32x24), 16 rays each, with the same ray-by-ray certification as above."""
    kw = PARAMS[next(iter(PARAMS))]
    scene = ssao_ref.builtin_scene(name).with_size(12, 9)
    gb = rasterize(scene.mesh, scene.camera)
    fast = reference_ao(scene.mesh, gb, samples=16, bent_normal=True, **kw)
    md = mesh_data_of(scene.mesh)
    covered = np.argwhere(np.isfinite(gb.depth[0]))
    assert len(covered) > 0
    to_eye = gb.camera.eye_from_world[:3, :3]
    for y, x in covered:
        est_s, se_s, trace = spec.reference_pixel_spec(scene.mesh, gb, y, x, samples=16, **kw)
        o32, d32, tscene = fast_pixel_rays(scene.mesh, gb, y, x, kw, samples=16)
        compare_point(md, trace, est_s, se_s, o32, d32, tscene, float(fast.occlusion[y, x]),
                      float(fast.stderr[y, x]), kw, f"{name} every pixel ({y}, {x})",
                      fast.bent_normal[y, x], float(fast.bent_normal_stderr_deg[y, x]), to_eye)


@given(case=sst.planar_triangulations(camera=sst.cameras(width=st.integers(4, 8),
                                                        height=st.integers(4, 8))),
       soup=sst.triangle_soups(count=st.integers(1, 12)))
def test_reference_ao_equals_spec_on_generated_scenes(case, soup):
    """Generated scenes (a triangulated plane in view, plus a soup of random triangles that
    may cut it) at every covered pixel, 8 rays each."""
    import trimesh

    plane, cam = case
    mesh = trimesh.util.concatenate([plane, soup])
    gb = rasterize(mesh, cam)
    kw = {"radius": 1.0, "weighting": "cosine", "falloff": "quadratic", "seed": 3}
    fast = reference_ao(mesh, gb, samples=8, bent_normal=True, **kw)
    md = mesh_data_of(mesh)
    covered = np.argwhere(np.isfinite(gb.depth[0]))
    assert len(covered) > 0  # the triangulated plane is in view
    to_eye = cam.eye_from_world[:3, :3]
    for y, x in covered:
        est_s, se_s, trace = spec.reference_pixel_spec(mesh, gb, y, x, samples=8, **kw)
        o32, d32, tscene = fast_pixel_rays(mesh, gb, y, x, kw, samples=8)
        compare_point(md, trace, est_s, se_s, o32, d32, tscene, float(fast.occlusion[y, x]),
                      float(fast.stderr[y, x]), kw, f"generated ({y}, {x})",
                      fast.bent_normal[y, x], float(fast.bent_normal_stderr_deg[y, x]), to_eye)
