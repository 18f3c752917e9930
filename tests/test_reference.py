"""Tests of the ray-traced reference against closed forms.

Tolerances: ``K_SIGMA`` reported standard errors of the (averaged) estimate plus a stated
geometric bound: the tessellated occluder is bracketed between two shapes with closed forms
(inscribed / circumscribed), or a truncated "infinite" occluder is compared with the exact
value of the finite polygon (solid angle [VOS]_ or Lambert's polygon form factor).

.. [VOS] Van Oosterom, Strackee, The solid angle of a plane triangle, IEEE TBME 30(2), 1983.
"""

import math
import tracemalloc

import numpy as np
import pytest
import trimesh

from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.reference import origins, rays, raytrace
from ssao_ref.reference.estimator import (
    RayTuning,
    ReferenceAO,
    heightfield_mesh,
    reference_ao,
    reference_ao_at,
)
from ssao_ref.scene.camera import Camera
from ssao_ref.testing import analytic

#: Reported standard errors allowed: with the estimates' errors ~normal, 4 sigma is exceeded
#: with probability 6e-5 per check (the seeds are fixed, so a pass is reproducible).
K_SIGMA = 4.0

UP = np.array([0.0, 0.0, 1.0])


# ------------------------------------------------------------------------------- helpers
def quad(p0, p1, p2, p3):
    """Two-triangle mesh of the quad p0 p1 p2 p3 (in order)."""
    return trimesh.Trimesh(np.array([p0, p1, p2, p3], float), [[0, 1, 2], [0, 2, 3]], process=False)


def union(*meshes):
    return trimesh.util.concatenate(list(meshes))


def floor_mesh(size=10.0, z=0.0, n=8):
    """A tessellated square floor (n x n quads) so points lie inside, on edges and vertices."""
    g = np.linspace(-size, size, n + 1)
    x, y = np.meshgrid(g, g)
    v = np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], 1)
    idx = np.arange(v.shape[0]).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    f = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    return trimesh.Trimesh(v, f, process=False)


def at_points(mesh, point, normal, n=64, **kw):
    """``n`` independent estimates at one point (distinct ids decorrelate them)."""
    pts = np.tile(np.asarray(point, float), (n, 1))
    nrm = np.tile(np.asarray(normal, float), (n, 1))
    return reference_ao_at(mesh, pts, nrm, **kw)


def mean_and_sigma(res: ReferenceAO):
    """Mean of independent estimates and its standard error from the reported ones."""
    n = res.occlusion.size
    return res.occlusion.mean(), math.sqrt(np.sum(res.stderr**2)) / n


def polygon_occlusion(vertices_rel, weighting, normal=UP):
    return analytic.polygon_occlusion(vertices_rel, weighting, normal)


def check_bracket(est, sigma, lo, hi):
    assert lo - K_SIGMA * sigma <= est <= hi + K_SIGMA * sigma, (est, sigma, lo, hi)


WEIGHTINGS = ["cosine", "uniform"]


# ------------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_sphere_on_axis(weighting):
    r, h = 0.6, 1.5
    sphere = trimesh.creation.icosphere(4, radius=r).apply_translation([0, 0, h])
    mesh = union(sphere, floor_mesh())
    res = at_points(mesh, [0, 0, 0], UP, samples=512, weighting=weighting)

    def closed(rr):
        return (rr / h) ** 2 if weighting == "cosine" else 1 - math.sqrt(1 - rr**2 / h**2)

    # tessellation bound: the icosphere lies between its inscribed sphere (radius = smallest
    # distance from the centre to a face plane) and the true sphere, and O grows with r
    tri = sphere.triangles - [0, 0, h]
    r_in = np.min(np.abs(np.einsum("ij,ij->i", sphere.face_normals, tri[:, 0])))
    est, sigma = mean_and_sigma(res)
    check_bracket(est, sigma, closed(r_in), closed(r))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_coaxial_disk(weighting):
    a, h, n = 1.0, 0.8, 256
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([a * np.cos(ang), a * np.sin(ang), np.full(n, h)], 1)
    v = np.vstack([[0, 0, h], ring])
    f = np.stack([np.zeros(n, int), 1 + np.arange(n), 1 + (np.arange(n) + 1) % n], 1)
    disk = trimesh.Trimesh(v, f, process=False)
    res = at_points(union(disk, floor_mesh()), [0, 0, 0], UP, samples=512, weighting=weighting)

    def closed(aa):
        if weighting == "cosine":
            return aa**2 / (aa**2 + h**2)
        return 1 - h / math.sqrt(aa**2 + h**2)

    # the inscribed n-gon lies between circles of radius a cos(pi/n) and a
    est, sigma = mean_and_sigma(res)
    check_bracket(est, sigma, closed(a * math.cos(math.pi / n)), closed(a))


@pytest.mark.parametrize(
    "weighting, falloff",
    [("cosine", "none"), ("uniform", "none"), ("cosine", "quadratic"), ("uniform", "quadratic")],
)
def test_reference_infinite_ceiling(weighting, falloff):
    h, R = 0.5, 1.25
    # the ceiling only matters within distance R, i.e. horizontally within sqrt(R^2 - h^2):
    # a square of half-size 2R is exact ("infinite" for this radius)
    L = 2 * R
    ceiling = quad([-L, -L, h], [L, -L, h], [L, L, h], [-L, L, h])
    res = at_points(
        union(ceiling, floor_mesh()), [0.1, -0.2, 0], UP, samples=512, radius=R,
        weighting=weighting, falloff=falloff,
    )
    c = h / R
    expected = {
        ("cosine", "none"): 1 - c**2,
        ("uniform", "none"): 1 - c,
        ("cosine", "quadratic"): (1 - c**2) + 2 * c**2 * math.log(c),
        # derived: integral over mu in [c, 1] of (1 - c^2 / mu^2) d mu = (1 - c)^2
        ("uniform", "quadratic"): (1 - c) ** 2,
    }[(weighting, falloff)]
    est, sigma = mean_and_sigma(res)
    # hit distances are measured from the offset origin: it is at most eps from the point
    # (the scene's half extent is 10), which shifts t by at most eps, O by |dO/dh| eps < 10 eps
    eps = origins.max_offset(origins.error_bound(10.0))
    check_bracket(est, sigma, expected - 10 * eps, expected + 10 * eps)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("c", [0.3, 0.7])
def test_reference_wall_finite_radius(weighting, c):
    R, d = 2.0, 2.0 * c
    L = 2 * R  # a wall of half-width and height 2R covers all of it within distance R
    wall = quad([d, -L, 0], [d, L, 0], [d, L, L], [d, -L, L])
    res = at_points(union(wall, floor_mesh()), [0, 0, 0], UP, samples=512, radius=R,
                    weighting=weighting)
    if weighting == "cosine":
        expected = (math.acos(c) - c * math.sqrt(1 - c * c)) / math.pi
    else:
        expected = (1 - c) / 2
    est, sigma = mean_and_sigma(res)
    eps = origins.max_offset(origins.error_bound(10.0))  # t shifted by <= eps; |dO/dd| < 1 / d
    check_bracket(est, sigma, expected - eps / d, expected + eps / d)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_wall_infinite_radius(weighting):
    d, L = 0.5, 200.0
    wall = quad([d, -L, 0], [d, L, 0], [d, L, L], [d, -L, L])
    res = at_points(union(wall, floor_mesh(size=L, n=4)), [0, 0, 0], UP, samples=512,
                    weighting=weighting)
    est, sigma = mean_and_sigma(res)
    # truncation bound: the exact value of the finite rectangle, against the closed form 1/2
    exact = polygon_occlusion([[d, -L, 0], [d, L, 0], [d, L, L], [d, -L, L]], weighting)
    trunc = abs(0.5 - exact)
    assert trunc < 0.005
    check_bracket(est, sigma, 0.5 - trunc, 0.5)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("psi_deg", [20.0, 45.0, 70.0])
def test_reference_v_groove_apex(weighting, psi_deg):
    """Walls through the point: the contact occlusion must be kept exactly."""
    psi = math.radians(psi_deg)
    L = 50.0
    # two half-planes through the x axis, at angle psi on either side of the normal +z
    ey1 = np.array([0, math.sin(psi), math.cos(psi)])
    ey2 = np.array([0, -math.sin(psi), math.cos(psi)])
    w1 = quad([-L, 0, 0], [L, 0, 0], L * ey1 + [L, 0, 0], L * ey1 - [L, 0, 0])
    w2 = quad([-L, 0, 0], [L, 0, 0], L * ey2 + [L, 0, 0], L * ey2 - [L, 0, 0])
    res = at_points(union(w1, w2), [0.3, 0, 0], UP, samples=512, weighting=weighting)
    expected = 1 - math.sin(psi) if weighting == "cosine" else 1 - 2 * psi / math.pi
    # finite walls: from the apex a blocked ray meets a wall within eps / sin(angle to the
    # wall); it escapes past the ends (length L) only within ~eps / L rad of the wall planes,
    # a solid angle fraction below 1e-6
    est, sigma = mean_and_sigma(res)
    check_bracket(est, sigma, expected - 1e-6, expected + 1e-6)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_cube_corner(weighting):
    L = 20.0
    walls = union(
        quad([0, 0, 0], [L, 0, 0], [L, L, 0], [0, L, 0]),
        quad([0, 0, 0], [0, L, 0], [0, L, L], [0, 0, L]),
        quad([0, 0, 0], [0, 0, L], [L, 0, L], [L, 0, 0]),
    )
    n = np.ones(3) / math.sqrt(3)
    res = at_points(walls, [0, 0, 0], n, samples=512, weighting=weighting)
    expected = 1 - math.sqrt(3) / 4 if weighting == "cosine" else 0.75
    # every direction out of the open octant exits through one of the three quarter planes;
    # it misses them (length L) only within ~eps / L rad of a plane: below 1e-6
    est, sigma = mean_and_sigma(res)
    check_bracket(est, sigma, expected - 1e-6, expected + 1e-6)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_cylindrical_well(weighting):
    a, D, n = 0.5, 1.2, 128
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rim = np.stack([a * np.cos(ang), a * np.sin(ang)], 1)
    bottom = np.hstack([rim, np.zeros((n, 1))])
    top = np.hstack([rim, np.full((n, 1), D)])
    v = np.vstack([bottom, top, [[0, 0, 0]]])
    i = np.arange(n)
    j = (i + 1) % n
    walls = np.concatenate([np.stack([i, j, n + j], 1), np.stack([i, n + j, n + i], 1)])
    floor = np.stack([np.full(n, 2 * n), i, j], 1)
    well = trimesh.Trimesh(v, np.concatenate([walls, floor]), process=False)
    res = at_points(well, [0, 0, 0], UP, samples=512, weighting=weighting)

    def closed(aa):  # O = 1 - (occlusion of the opening, a disk of radius aa at height D)
        return D**2 / (aa**2 + D**2) if weighting == "cosine" else D / math.sqrt(aa**2 + D**2)

    # the opening is the inscribed n-gon, between circles of radius a cos(pi/n) and a;
    # O decreases with the opening
    est, sigma = mean_and_sigma(res)
    check_bracket(est, sigma, closed(a), closed(a * math.cos(math.pi / n)))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("falloff", ["none", "quadratic"])
@pytest.mark.parametrize("offset", [0.0, 1e3])
def test_reference_open_plane_is_zero(weighting, falloff, offset):
    """No self-hits, wherever the point falls: inside triangles, on edges, on vertices."""
    rng = np.random.default_rng(3)
    plane = floor_mesh(size=4.0, n=16)
    rot = trimesh.transformations.rotation_matrix(0.7, [1, 2, 0])
    plane.apply_transform(rot).apply_translation([offset, 0, 0])
    v = plane.vertices
    f = plane.faces[rng.integers(len(plane.faces), size=600)]
    b = rng.dirichlet([1, 1, 1], size=600)
    b[:200, 2] = 0  # on edges
    b[:200, :2] /= b[:200, :2].sum(1, keepdims=True)
    b[200:300] = [1, 0, 0]  # on vertices
    pts = np.einsum("nk,nkd->nd", b, v[f])
    keep = np.linalg.norm(pts - [offset, 0, 0], axis=1) < 3.0  # away from the border
    n = rot[:3, :3] @ UP
    res = reference_ao_at(plane, pts[keep], np.tile(n, (keep.sum(), 1)), samples=64,
                          weighting=weighting, falloff=falloff, radius=2.0)
    assert np.all(res.occlusion == 0.0)
    assert np.all(res.stderr == 0.0)


# ------------------------------------------------------------------------------- error bars
@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_stderr_matches_spread_across_seeds(weighting):
    """The reported stderr is honest: the spread over seeds matches it within 20%."""
    rng = np.random.default_rng(7)
    n_pts, n_seeds = 600, 8
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0, 0, 0.5])
    mesh = union(box, floor_mesh())
    # floor points around the box, with tilted normals: a spread of occlusion values
    ang = rng.uniform(0, 2 * np.pi, n_pts)
    dist = rng.uniform(0.52, 1.5, n_pts)
    pts = np.stack([dist * np.cos(ang) * 1.2, dist * np.sin(ang) * 1.2, np.zeros(n_pts)], 1)
    pts = pts[np.max(np.abs(pts[:, :2]), axis=1) > 0.52]
    nrm = np.hstack([rng.normal(scale=0.3, size=(len(pts), 2)), np.ones((len(pts), 1))])
    est, err2 = [], []
    for seed in range(n_seeds):
        r = reference_ao_at(mesh, pts, nrm, samples=64, weighting=weighting, seed=seed)
        est.append(r.occlusion)
        err2.append(r.stderr**2)
    est = np.array(est)
    spread = math.sqrt(np.mean(est.var(axis=0, ddof=1)))
    reported = math.sqrt(np.mean(err2))
    # the comparison itself is noisy: with ~500 points x 7 dof each side, the relative sd of
    # either mean variance is <~ sqrt(2 / 3500) * (kurtosis factor ~2) ~ 5%, well inside 20%
    assert 0.8 <= spread / reported <= 1.2, (spread, reported)
    assert 0.02 < est.mean() < 0.5  # the scene does have occlusion to estimate


def test_reference_adaptive_target_stderr():
    h = 0.5
    ceiling = quad([-5, -5, h], [5, -5, h], [5, 5, h], [-5, 5, h])
    mesh = union(ceiling, floor_mesh())
    # points with a varying amount of ceiling in their hemisphere (normals tilted, radius 1)
    rng = np.random.default_rng(2)
    n = 300
    tilt = rng.uniform(0, 1.4, n)
    nrm = np.stack([np.sin(tilt), np.zeros(n), np.cos(tilt)], 1)
    pts = np.zeros((n, 3))
    nrm[:50] = [0, 0, -1]  # facing the floor, which lies in their tangent plane: O = 0
    target, cap = 0.01, 4096
    res = reference_ao_at(mesh, pts, nrm, radius=1.0, samples=cap, target_stderr=target)
    done = res.samples < cap
    assert np.all(res.stderr[done] <= target)
    assert np.all(res.samples <= cap)
    # open points stop after the first stage (8 replicates x 4), occluded ones go further
    assert np.all(res.samples[:50] == 32) and np.all(res.occlusion[:50] == 0)
    assert res.samples[50:].max() > 32
    fixed = reference_ao_at(mesh, pts, nrm, radius=1.0, samples=cap)
    # the adaptive estimates agree with 4096-ray ones: no bias beyond K_SIGMA standard errors
    # of the mean difference, and a spread like the combined reported errors (the stopping
    # rule makes the stopped points' stderr a little optimistic, hence the 1.5)
    diff = (res.occlusion - fixed.occlusion)[50:]
    comb2 = (res.stderr**2 + fixed.stderr**2)[50:]
    assert abs(diff.mean()) <= K_SIGMA * math.sqrt(comb2.sum()) / len(diff)
    assert math.sqrt(np.mean(diff**2)) <= 1.5 * math.sqrt(np.mean(comb2))


def test_reference_deterministic_and_local():
    mesh = union(trimesh.creation.icosphere(2, radius=0.5).apply_translation([0, 0, 1]), floor_mesh())
    rng = np.random.default_rng(0)
    pts = np.hstack([rng.uniform(-1, 1, (50, 2)), np.zeros((50, 1))])
    nrm = np.tile(UP, (50, 1))
    a = reference_ao_at(mesh, pts, nrm, samples=64, seed=5)
    b = reference_ao_at(mesh, pts, nrm, samples=64, seed=5)
    c = reference_ao_at(mesh, pts, nrm, samples=64, seed=6)
    np.testing.assert_array_equal(a.occlusion, b.occlusion)
    np.testing.assert_array_equal(a.stderr, b.stderr)
    assert not np.array_equal(a.occlusion, c.occlusion)
    assert a.occlusion.dtype == np.float64 and a.stderr.dtype == np.float64
    assert a.samples.dtype.kind == "i" and np.all(a.samples == 64)


def test_reference_point_value_independent_of_batch_and_tasks():
    # A point's estimate depends on (seed, its id) alone: the same with other points beside it,
    # and whatever the task size (tasks that split a point's samples, per-thread buffers reused
    # across task shapes). Hit counts are integers, so equality is exact.
    mesh = union(trimesh.creation.icosphere(2, radius=0.5).apply_translation([0, 0, 1]), floor_mesh())
    rng = np.random.default_rng(1)
    pts = np.hstack([rng.uniform(-1, 1, (300, 2)), np.zeros((300, 1))])
    nrm = np.tile(UP, (300, 1))
    full = reference_ao_at(mesh, pts, nrm, samples=128, seed=3)
    tiny = RayTuning(task_rays=512, block_points=7)  # 4 points per task, or 64-sample pieces
    small = reference_ao_at(mesh, pts, nrm, samples=128, seed=3, tuning=tiny)
    np.testing.assert_array_equal(full.occlusion, small.occlusion)
    np.testing.assert_array_equal(full.stderr, small.stderr)
    big = reference_ao_at(mesh, pts, nrm, samples=1024, seed=3, tuning=tiny)  # 8 x 128 > 512
    np.testing.assert_array_equal(big.occlusion, reference_ao_at(mesh, pts, nrm, samples=1024, seed=3).occlusion)
    # ids index the shifts: the first point alone (id 0) keeps its value
    alone = reference_ao_at(mesh, pts[:1], nrm[:1], samples=128, seed=3)
    assert alone.occlusion[0] == full.occlusion[0]


def test_reference_task_rays_workspace_matches_fresh_arrays():
    # the generator writes into reused per-thread buffers (directions as a (3, n) transpose);
    # the fresh-array path must give the same bits, and Embree reads both alike
    mesh = floor_mesh()
    rng = np.random.default_rng(2)
    n = 40
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    scene = raytrace.cached_scene(mesh.vertices, mesh.faces)
    for weighting in ("cosine", "uniform"):
        s = rays.make_setup(scene, rng.normal(size=(n, 3)), normals, np.arange(n),
                            radius=np.inf, weighting=weighting, falloff="none", seed=1,
                            replicates=8)
        pts = np.arange(5, 35)
        o_ws, d_ws = rays.task_rays(s, pts, 2, 6, rays.Workspace())
        o, d = rays.task_rays(s, pts, 2, 6)
        np.testing.assert_array_equal(o_ws, o)
        np.testing.assert_array_equal(d_ws, d)
        assert o.flags.c_contiguous and d.flags.c_contiguous and d.dtype == np.float32
        # unit directions in the normal's hemisphere (float32 rounding: |d| within 1e-6)
        np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-6)
        nrm_of_ray = np.tile(normals[pts], (8 * 4, 1))
        assert np.all(np.sum(d * nrm_of_ray, axis=1) >= -1e-6)
        emb = scene.embree
        np.testing.assert_array_equal(emb.run(o_ws, d_ws, query="OCCLUDED"), emb.run(o, d, query="OCCLUDED"))


def test_reference_scene_cache_follows_mesh_changes():
    # Embree scenes are cached by the mesh's contents: equal contents share a scene, and a
    # mesh edited in place is rebuilt (a stale scene would keep the old ceiling)

    mesh = quad([-50, -50, 1], [50, -50, 1], [50, 50, 1], [-50, 50, 1])
    v, f = np.array(mesh.vertices), np.array(mesh.faces)
    a = raytrace.cached_scene(v, f)
    assert raytrace.cached_scene(v.copy(), f.astype(np.int32)) is a
    assert raytrace.cached_scene(v, f, shift=[0.0, 0.0, 1.0]) is not a
    moved = v.copy()
    moved[0, 0] += 1e-9
    assert raytrace.cached_scene(moved, f) is not a
    # through the public function: a ceiling at height 1 over a 100 x 100 quad blocks every
    # ray but those within ~0.01 rad of the horizon (cosine weight ~4e-4 of the hemisphere)
    before = reference_ao_at(mesh, [[0, 0, 0]], [UP], samples=64)
    assert before.occlusion[0] > 0.99
    mesh.vertices[:, 2] -= 2.0  # in place: now below the point, outside its hemisphere
    after = reference_ao_at(mesh, [[0, 0, 0]], [UP], samples=64)
    assert after.occlusion[0] == 0.0


def test_reference_samples_rounding_and_single_sample():
    mesh = floor_mesh()
    r = reference_ao_at(mesh, [[0, 0, 0]], [UP], samples=100)
    assert r.samples[0] == 96  # 8 replicates x 12
    r = reference_ao_at(mesh, [[0, 0, 0]], [UP], samples=3)
    assert r.samples[0] == 3
    r = reference_ao_at(mesh, [[0, 0, 0]], [UP], samples=1)
    assert r.samples[0] == 1 and r.stderr[0] == 0.5  # documented upper bound


def test_reference_memory_independent_of_samples():
    mesh = floor_mesh()
    pts = np.zeros((4000, 3))
    nrm = np.tile(UP, (4000, 1))
    reference_ao_at(mesh, pts, nrm, samples=256)  # untraced: the per-thread workspaces exist
    peaks = []
    for samples in (256, 2048):
        tracemalloc.start()
        reference_ao_at(mesh, pts, nrm, samples=samples)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    # 8x the rays; the per-point accumulators and the bounded task window are the same
    assert peaks[1] < 1.25 * peaks[0], peaks


# ------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(points=[[np.nan, 0, 0]]), "points"),
        (dict(points=[[np.inf, 0, 0]]), "points"),
        (dict(normals=[[0, np.nan, 1]]), "normals"),
        (dict(normals=[[0, 0, np.inf]]), "normals"),
        (dict(normals=[[0, 0, 0]]), "normals"),
        (dict(radius=0.0), "radius"),
        (dict(radius=-1.0), "radius"),
        (dict(radius=float("nan")), "radius"),
        (dict(samples=0), "samples"),
        (dict(samples=2.5), "samples"),
        (dict(weighting="lambert"), "weighting"),
        (dict(falloff="linear"), "falloff"),
        (dict(target_stderr=0.0), "target_stderr"),
        (dict(seed=-1), "seed"),
        (dict(points=[[0, 0]]), "points"),
        (dict(normals=[[0, 0, 1], [0, 0, 1]]), "normals"),
    ],
)
def test_reference_ao_at_bad_input(kwargs, match):
    args = dict(mesh=floor_mesh(), points=[[0, 0, 0]], normals=[[0, 0, 1]])
    args.update(kwargs)
    mesh, points, normals = args.pop("mesh"), args.pop("points"), args.pop("normals")
    with pytest.raises(ValueError, match=match):
        reference_ao_at(mesh, points, normals, **args)


def test_reference_mesh_without_faces():
    empty = trimesh.Trimesh(np.zeros((3, 3)), np.zeros((0, 3), int), process=False)
    with pytest.raises(ValueError, match="mesh"):
        reference_ao_at(empty, [[0, 0, 0]], [[0, 0, 1]])
    with pytest.raises(ValueError, match="mesh"):
        reference_ao_at(object(), [[0, 0, 0]], [[0, 0, 1]])


# ------------------------------------------------------------------------------- G-buffers
def plane_gbuffer(camera: Camera, point_world, normal_world, dtype=np.float32):
    """The exact G-buffer of an infinite plane (analytic ray/plane depth)."""
    m = camera.eye_from_world
    n_eye = m[:3, :3] @ np.asarray(normal_world, float)
    p_eye = m[:3, :3] @ np.asarray(point_world, float) + m[:3, 3]
    dirs = camera.pixel_directions_eye()
    denom = dirs @ n_eye
    with np.errstate(divide="ignore"):
        depth = (p_eye @ n_eye) / denom  # dirs have z = -1, so t along them is the depth
    depth = np.where(depth > 0, depth, np.inf)
    if n_eye[2] < 0:  # face the camera
        n_eye = -n_eye
    depth = depth.astype(dtype)[None]
    pos = camera.unproject(depth)
    normal = np.broadcast_to(n_eye.astype(dtype), pos.shape).copy()
    normal[~np.isfinite(depth)] = np.nan
    face = np.where(np.isfinite(depth), 0, -1).astype(np.int32)
    return GBuffer(depth, pos, normal, face, camera)


def test_reference_ao_gbuffer_ceiling_world_transform():
    """Floor pixels of a tilted camera under a ceiling: 1 - h/R (uniform) everywhere."""
    h, R = 0.6, 1.0
    cam = Camera(48, 32, fov_y_deg=50, eye=(0.3, -0.2, 0.4), target=(1.5, 1.0, 0.0), up=(0, 0, 1))
    gb = plane_gbuffer(cam, [0, 0, 0], UP)
    ceiling = quad([-50, -50, h], [50, -50, h], [50, 50, h], [-50, 50, h])
    mesh = union(ceiling, floor_mesh(size=50))
    res = reference_ao(mesh, gb, radius=R, samples=256, weighting="uniform")
    cov = np.isfinite(gb.depth[0])
    assert res.occlusion.shape == cam.shape and cov.sum() > 100
    est = res.occlusion[cov].mean()
    sigma = math.sqrt(np.sum(res.stderr[cov] ** 2)) / cov.sum()
    # offset: the origin is within eps of the point (half extent 50, |p_eye| < 50), which moves
    # t by eps, O by <= eps / h
    eps = origins.max_offset(origins.error_bound(50.0, 50.0)) / h
    check_bracket(est, sigma, 1 - h / R - eps, 1 - h / R + eps)
    assert np.all(res.occlusion[~cov] == 0) and np.all(res.samples[~cov] == 0)
    assert np.all(res.stderr[~cov] == 0) and np.all(res.samples[cov] == 256)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_reference_heightfield_plane_is_zero(dtype):
    cam = Camera(64, 48, fov_y_deg=60, eye=(0, 0, 1.0), target=(0.3, 2.0, -0.2), up=(0, 0, 1))
    gb = plane_gbuffer(cam, [0, 0, 0], [0.1, -0.2, 1.0], dtype=dtype)
    assert np.isfinite(gb.depth).sum() > 1000
    res = reference_ao(floor_mesh(), gb, target="heightfield", samples=64)
    assert np.all(res.occlusion == 0.0)
    res = reference_ao(floor_mesh(), gb, target="heightfield", samples=64, radius=0.5,
                       weighting="uniform", falloff="quadratic")
    assert np.all(res.occlusion == 0.0)


def _rect_occlusion(d, y0, y1, height, weighting):
    return polygon_occlusion([[d, y0, 0], [d, y1, 0], [d, y1, height], [d, y0, height]], weighting)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_reference_heightfield_step_edge(weighting):
    """A depth step closes into a wall: O = atan(H/d)/pi (uniform) near-orthographically.

    Derivation (uniform): a floor point at distance d from an infinite wall of height H sees
    it below elevation alpha(phi) = atan(H cos(phi) / d) in azimuth phi, so
    O = (1/2pi) int_{-pi/2}^{pi/2} sin(alpha) dphi = (1/2pi) int_{-1}^{1} k ds / sqrt(1 + k^2
    - k^2 s^2) = atan(k)/pi with k = H/d; cosine: (1/pi) int sin^2(alpha)/2 dphi
    = (1 - d / sqrt(d^2 + H^2)) / 2.
    """
    D0, H = 200.0, 1.0
    W = Hpx = 128
    cam = Camera(W, Hpx, fov_y_deg=math.degrees(2 * math.atan(4.0 / D0)), near=1.0, far=1e4)
    xs = 80  # first column of the raised block
    depth = np.full((Hpx, W), D0)
    depth[:, xs:] = D0 - H
    depth = depth[None]
    pos = cam.unproject(depth)
    normal = np.broadcast_to(np.array([0, 0, 1.0]), pos.shape).copy()
    gb = GBuffer(depth, pos, normal, np.zeros(depth.shape, np.int32), cam)
    res = reference_ao(floor_mesh(), gb, target="heightfield", samples=1024, weighting=weighting)
    dx = cam.pixel_directions_eye()[0, :, 0]
    dy = cam.pixel_directions_eye()[:, 0, 1]
    row = Hpx // 2
    # the skirt runs from the floor vertex of column xs-1 (depth D0) to the top vertex of
    # column xs (depth D0 - H); laterally it lies within [min, max] of those and of the
    # block's view ray at the floor; its rows span the pixel-centre rows at depths D0-H..D0
    x_f, x_t, x_b = dx[xs - 1] * D0, dx[xs] * (D0 - H), dx[xs] * D0
    x_lo, x_hi = min(x_f, x_t, x_b), max(x_f, x_t, x_b)
    for col in (xs - 2, xs - 4, xs - 8, xs - 16):
        est = res.occlusion[row, col]
        sigma = res.stderr[row, col]
        px, py = dx[col] * D0, dy[row] * D0
        inner = _rect_occlusion(x_hi - px, dy[-1] * (D0 - H) - py, dy[0] * (D0 - H) - py, H,
                                weighting)
        outer = _rect_occlusion(x_lo - px, dy[-1] * D0 - py, dy[0] * D0 - py, H, weighting)
        check_bracket(est, sigma, inner, outer)
        # and the brief's closed form, with the rectangle's truncation and the skirt width as
        # the stated bound
        d = 0.5 * (x_lo + x_hi) - px
        closed = math.atan(H / d) / math.pi if weighting == "uniform" else (
            1 - d / math.hypot(d, H)) / 2
        bound = max(abs(closed - inner), abs(closed - outer))
        assert abs(est - closed) <= bound + K_SIGMA * sigma, (col, est, closed, bound)
        assert bound < 0.05 * closed + 0.01


def test_heightfield_mesh_is_closed_except_far_cap():
    cam = Camera(20, 16, fov_y_deg=60)
    rng = np.random.default_rng(1)
    depth = rng.uniform(2, 5, cam.shape)
    depth[5:9, 6:12] = np.inf  # a hole of empty pixels
    depth[0, 0] = np.inf
    far = 40.0
    v, f = heightfield_mesh(depth, cam, far_depth=far)
    n = cam.width * cam.height
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    far_edge = np.all(-v[uniq, 2] == far, axis=1)
    assert far_edge.sum() > 0
    # no degenerate wall triangles
    area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    assert area.min() > 0
    # every edge is shared by two triangles (watertight), except the open far rim
    assert np.all(counts[~far_edge] == 2)
    assert np.all(counts[far_edge] == 1)
    # no triangle uses an empty pixel's vertex
    used = np.unique(f[f < n])
    assert np.all(np.isfinite(depth.ravel()[used]))
    # the top vertices are the unprojected pixel centres
    cov = np.isfinite(depth)
    np.testing.assert_allclose(v[:n][cov.ravel()], cam.unproject(depth)[cov], rtol=1e-12)


def test_reference_heightfield_behind_is_solid():
    """A floating plate seen from above shadows the floor as if it were a solid block."""
    D0, H = 200.0, 1.0
    W = Hpx = 64
    cam = Camera(W, Hpx, fov_y_deg=math.degrees(2 * math.atan(2.0 / D0)), near=1.0, far=1e4)
    depth = np.full((Hpx, W), D0)
    depth[:, 40:48] = D0 - H  # a plate at height H over columns 40..47 (0.5 units wide)
    depth = depth[None]
    pos = cam.unproject(depth)
    normal = np.broadcast_to(np.array([0, 0, 1.0]), pos.shape).copy()
    gb = GBuffer(depth, pos, normal, np.zeros(depth.shape, np.int32), cam)
    # the mesh target sees a thin floating plate (no wall under it): much less occlusion at a
    # floor point next to it than the heightfield target, which closes the volume below
    x0, x1 = (cam.pixel_directions_eye()[0, [40, 47], 0] + np.array([-0.5, 0.5]) * cam.pixel_size) * (D0 - H)
    z = -(D0 - H)
    plate = quad([x0, -50, z], [x1, -50, z], [x1, 50, z], [x0, 50, z])
    floor = floor_mesh(size=50).apply_translation([0, 0, -D0])
    mesh = union(plate, floor)
    hf = reference_ao(mesh, gb, target="heightfield", samples=256, weighting="uniform")
    me = reference_ao(mesh, gb, target="mesh", samples=256, weighting="uniform")
    col, row = 38, 32
    assert hf.occlusion[row, col] > me.occlusion[row, col] + 5 * np.hypot(
        hf.stderr[row, col], me.stderr[row, col])


def test_reference_ao_bad_input():
    cam = Camera(8, 6)
    gb = plane_gbuffer(cam, [0, 0, -3], [0, 0, 1])
    mesh = floor_mesh()
    with pytest.raises(ValueError, match="target"):
        reference_ao(mesh, gb, target="screen")
    with pytest.raises(ValueError, match="layer"):
        reference_ao(mesh, gb, layer=1)
    with pytest.raises(ValueError, match="gbuffer"):
        reference_ao(mesh, np.zeros((6, 8)))
    gb2 = GBuffer(np.concatenate([gb.depth] * 2), np.concatenate([gb.position] * 2),
                  np.concatenate([gb.normal] * 2), np.concatenate([gb.face] * 2), cam)
    with pytest.raises(ValueError, match="layer"):
        reference_ao(mesh, gb2, layer=1, target="heightfield")
    bad = GBuffer(gb.depth, gb.position, np.zeros_like(gb.normal), gb.face, cam)
    with pytest.raises(ValueError, match="normal"):
        reference_ao(mesh, bad)


# ------------------------------------------------------------------------------- the stage
def test_reference_stage_in_render_graph():
    from ssao_ref import render
    from ssao_ref.scene.scenes import Scene

    cam = Camera(24, 16, fov_y_deg=60, eye=(0, -2, 1.5), target=(0, 0, 0), up=(0, 0, 1))
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0, 0, 0.5])
    scene = Scene(mesh=union(box, floor_mesh()), camera=cam,
                  effects={"reference": {"samples": 16, "weighting": "uniform"}})
    res = render(scene)
    assert res.stages_run == ("gbuffer", "reference")
    occ, err = res["reference_occlusion"], res["reference_stderr"]
    assert occ.shape == cam.shape and err.shape == cam.shape
    assert occ.dtype == np.float64 and np.all((occ >= 0) & (occ <= 1))
    # the same numbers as calling the function on the stage's G-buffer
    direct = reference_ao(scene.mesh, res.gbuffer, samples=16, weighting="uniform")
    np.testing.assert_array_equal(occ, direct.occlusion)
    # a guard band is cropped away
    res2 = render(scene, effects={"gbuffer": {"guard_band": 3}, "reference": None})
    assert res2["reference_occlusion"].shape == cam.shape
    with pytest.raises(ValueError, match="weighting"):
        render(scene, effects={"reference": {"weighting": "lambert"}})


def test_reference_ao_at_drops_triangles_with_non_finite_vertices_like_the_rasterizer():
    from ssao_ref import DegenerateTriangleWarning

    plane = trimesh.Trimesh([[-5, -5, 1], [5, -5, 1], [5, 5, 1], [-5, 5, 1]], [[0, 1, 2], [0, 2, 3]], process=False)
    v = np.vstack([plane.vertices, [[np.nan, 0, 0]]])
    f = np.vstack([plane.faces, [[0, 1, 4]]])
    broken = trimesh.Trimesh(v, f, process=False, validate=False)
    pts, nrm = np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1))
    with pytest.warns(DegenerateTriangleWarning, match="dropped 1 triangle"):
        got = reference_ao_at(broken, pts, nrm, samples=64, weighting="uniform")
    ref = reference_ao_at(plane, pts, nrm, samples=64, weighting="uniform")
    np.testing.assert_array_equal(got.occlusion, ref.occlusion)
    # every triangle broken: nothing left to trace is an error naming the vertices
    with pytest.raises(ValueError, match="mesh.vertices"):
        reference_ao_at(trimesh.Trimesh(v, [[0, 1, 4]], process=False, validate=False), pts, nrm)


# ------------------------------------------------------------------------------- structure
def test_sobol_points_match_scipy():
    # the built-in direction numbers (no SciPy import on the first call) are SciPy's, bit for bit
    from scipy.stats import qmc as scipy_qmc

    from ssao_ref.reference import qmc

    for m in (0, 1, 3, 7, 12):
        expected = scipy_qmc.Sobol(d=2, scramble=False).random_base2(m)
        np.testing.assert_array_equal(qmc.sobol_points(m), expected)


def test_reference_defaults_are_the_params_fields():
    import dataclasses
    import inspect

    from ssao_ref.reference.estimator import ReferenceParams, reference_rays

    fields = {f.name: f.default for f in dataclasses.fields(ReferenceParams)}
    for fn in (reference_ao, reference_ao_at, reference_rays):
        params = inspect.signature(fn).parameters
        shared = [k for k in fields if k in params]
        assert len(shared) >= 6, fn
        for k in shared:
            assert params[k].default == fields[k], (fn.__name__, k)
    # a scene's table runs through the public function
    cam = Camera(8, 6)
    gb = plane_gbuffer(cam, [0, 0, -3], [0, 0, 1])
    p = ReferenceParams(samples=16, radius=2.0)
    a = reference_ao(floor_mesh(), gb, **dataclasses.asdict(p), progress=False)
    b = reference_ao(floor_mesh(), gb, samples=16, radius=2.0)
    np.testing.assert_array_equal(a.occlusion, b.occlusion)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True, None])
def test_ray_tuning_bad_input(bad):
    with pytest.raises(ValueError, match="task_rays"):
        RayTuning(task_rays=bad)
    with pytest.raises(ValueError, match="block_points"):
        RayTuning(block_points=bad)
    with pytest.raises(ValueError, match="tuning"):
        reference_ao_at(floor_mesh(), [[0, 0, 0]], [UP], tuning={"task_rays": 4})


@pytest.mark.parametrize("target", ["mesh", "heightfield"])
def test_reference_ao_independent_of_tuning(target):
    # the per-pixel setup runs in blocks on the pool and the rays in tasks: neither size may
    # change a bit of the answer (DESIGN: no answer depends on a tile or chunk size)
    from ssao_ref.raster.rasterizer import rasterize

    cam = Camera(40, 30, fov_y_deg=60, eye=(0, -2, 1.5), target=(0, 0, 0), up=(0, 0, 1))
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0, 0, 0.5])
    mesh = union(box, floor_mesh())
    gb = rasterize(mesh, cam)
    kw = dict(samples=64, radius=1.0, target=target, weighting="uniform", falloff="quadratic")
    a = reference_ao(mesh, gb, **kw)
    b = reference_ao(mesh, gb, **kw, tuning=RayTuning(task_rays=1000, block_points=37))
    np.testing.assert_array_equal(a.occlusion, b.occlusion)
    np.testing.assert_array_equal(a.stderr, b.stderr)
    assert (a.occlusion > 0).sum() > 100


def test_reference_rays_are_the_traced_rays():
    # reference_rays gives the rays a call traces: raw Embree on them reproduces the estimate
    from ssao_ref.raster.rasterizer import rasterize
    from ssao_ref.reference.estimator import reference_rays

    cam = Camera(24, 16, fov_y_deg=60, eye=(0, -2, 1.5), target=(0, 0, 0), up=(0, 0, 1))
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0, 0, 0.5])
    mesh = union(box, floor_mesh())
    gb = rasterize(mesh, cam)
    res = reference_ao(mesh, gb, samples=64, radius=1.5)
    prepared = reference_rays(mesh, gb, samples=64, radius=1.5)
    np.testing.assert_array_equal(prepared.pixels, np.flatnonzero(np.isfinite(gb.depth[0])))
    occ = res.occlusion.ravel()[prepared.pixels]
    emb = prepared.setup.scene.embree
    for pts, k0, k1 in prepared.tasks:
        o, d = rays.task_rays(prepared.setup, pts, k0, k1)
        hit = emb.run(o, d, dists=np.full(len(o), 1.5, np.float32), query="OCCLUDED") >= 0
        frac = hit.reshape(prepared.setup.replicates, k1 - k0, len(pts)).mean(axis=(0, 1))
        np.testing.assert_allclose(occ[pts], frac, atol=1e-12)
    assert occ.max() > 0.1
    empty = GBuffer(np.full((1, 16, 24), np.inf, np.float32), np.full((1, 16, 24, 3), np.nan, np.float32),
                    np.full((1, 16, 24, 3), np.nan, np.float32), np.full((1, 16, 24), -1, np.int32), cam)
    assert reference_rays(mesh, empty) is None


def test_reference_names_a_non_finite_normal_by_its_pixel_and_refuses_non_bool_flags():
    import dataclasses

    import ssao_ref

    sc = ssao_ref.builtin_scene("corner")
    gb = ssao_ref.rasterize(sc.mesh, sc.camera.resized(24, 18))
    n = gb.normal.copy()
    n[0, 7, 11] = np.nan
    bad = dataclasses.replace(gb, normal=n)
    with pytest.raises(ValueError, match=r"normal\[0\] is not finite at 1 covered pixel\(s\); "
                                         r"the first at \(y, x\) = \(7, 11\)"):
        ssao_ref.reference_ao(sc.mesh, bad, samples=8)
    for flag in ("strict", "progress"):
        with pytest.raises(ValueError, match=f"{flag} must be True or False"):
            ssao_ref.reference_ao(sc.mesh, gb, samples=8, **{flag: 1})
