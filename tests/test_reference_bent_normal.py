"""The reference's bent normal (reference_ao(..., bent_normal=True)): plumbing, invariances,
degenerate points and error bars. Against closed forms: tests/test_closed_forms.py; against
the specification: tests/spec/test_reference_spec.py."""

import dataclasses
import math

import numpy as np
import pytest
import trimesh

import ssao_ref
from ssao_ref import ReferenceParams, rasterize, reference_ao, reference_ao_at
from ssao_ref.reference import rays
from ssao_ref.reference.estimator import UNKNOWN_DIRECTION_DEG, bent_normal_estimate
from ssao_ref.reference.rays import RayTuning
from ssao_ref.spec import reference as spec
from ssao_ref.testing import closed_forms as cf

UP = np.array([0.0, 1.0, 0.0])


def _box_on_floor():
    floor = cf.plane_scene(0.0, size=4.0).mesh
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([1.2, 0.5, 0.0])
    return trimesh.util.concatenate([floor, box])


def _points(n=200, seed=1):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(-1.5, 0.6, n), np.zeros(n), rng.uniform(-1, 1, n)])


def test_default_has_no_bent_normal_and_costs_nothing_extra():
    mesh = _box_on_floor()
    pts = _points(20)
    ao = reference_ao_at(mesh, pts, np.tile(UP, (20, 1)), samples=64)
    assert ao.bent_normal is None and ao.bent_normal_stderr_deg is None
    assert ReferenceParams().bent_normal is False


@pytest.mark.parametrize("falloff, radius", [("none", math.inf), ("quadratic", 1.5)])
@pytest.mark.parametrize("weighting", ["cosine", "uniform"])
def test_bent_normal_leaves_the_occlusion_unchanged(weighting, falloff, radius):
    # the same rays: occlusion, stderr and samples are bit for bit those without it
    mesh = _box_on_floor()
    pts = _points()
    nrm = np.tile(UP, (len(pts), 1))
    kw = dict(samples=64, weighting=weighting, falloff=falloff, radius=radius, seed=2)
    a = reference_ao_at(mesh, pts, nrm, **kw)
    b = reference_ao_at(mesh, pts, nrm, bent_normal=True, **kw)
    for name in ("occlusion", "stderr", "samples"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.bent_normal.shape == (len(pts), 3) and b.bent_normal.dtype == np.float64
    assert b.bent_normal_stderr_deg.shape == (len(pts),)
    np.testing.assert_allclose(np.linalg.norm(b.bent_normal, axis=1), 1.0, atol=1e-12)
    # the box is at +x: the bent normals lean away from it (-x) where it occludes
    occluded = b.occlusion > 0.2
    assert occluded.sum() > 10 and np.all(b.bent_normal[occluded, 0] < 0)


def test_bent_normal_independent_of_tuning_and_batch():
    # fixed-point sums: exact, so no split of a point's rays over tasks changes a bit
    mesh = _box_on_floor()
    pts = _points(100)
    nrm = np.tile(UP, (100, 1))
    kw = dict(samples=1024, seed=3, bent_normal=True, falloff="quadratic", radius=2.0)
    full = reference_ao_at(mesh, pts, nrm, **kw)
    tiny = reference_ao_at(mesh, pts, nrm, tuning=RayTuning(task_rays=512, block_points=7), **kw)
    np.testing.assert_array_equal(full.bent_normal, tiny.bent_normal)
    np.testing.assert_array_equal(full.bent_normal_stderr_deg, tiny.bent_normal_stderr_deg)
    alone = reference_ao_at(mesh, pts[:1], nrm[:1], **kw)
    np.testing.assert_array_equal(alone.bent_normal[0], full.bent_normal[0])
    # adaptive sampling traces the same rays for a point that runs to the cap (an open point,
    # stderr exactly 0, stops after the first stage)
    adaptive = reference_ao_at(mesh, pts, nrm, target_stderr=1e-9, **kw)
    capped = adaptive.samples == full.samples
    assert 10 < capped.sum() < len(pts)
    np.testing.assert_array_equal(adaptive.bent_normal[capped], full.bent_normal[capped])
    assert np.all(adaptive.bent_normal_stderr_deg[~capped] > 0)


@pytest.mark.parametrize("target", ["mesh", "heightfield"])
def test_gbuffer_bent_normal_is_eye_space(target):
    # an open plane seen 35 degrees off its normal: every covered pixel's bent normal is the
    # eye-space normal (the mesh target traces in world space and rotates; the height field is
    # in eye space already). Tolerances: the pooled direction over N pixels has the rms error
    # sqrt(sum s_i^2) / N (module docstring of tests/test_closed_forms.py): 4 of it
    s = cf.plane_scene(35.0, shape=(15, 21))
    gb = s.gbuffer()
    ao = reference_ao(s.mesh, gb, samples=256, bent_normal=True, target=target)
    cov = np.isfinite(gb.depth[0])
    assert cov.all()
    b = ao.bent_normal[cov]
    n_eye = gb.normal[0][cov].astype(float)
    np.testing.assert_allclose(n_eye, np.broadcast_to(s.normal_eye, n_eye.shape), atol=1e-6)
    pooled = b.sum(axis=0)
    ang = math.degrees(math.atan2(np.linalg.norm(np.cross(pooled, s.normal_eye)),
                                  pooled @ s.normal_eye))
    pooled_se = math.sqrt(float(np.sum(ao.bent_normal_stderr_deg[cov] ** 2))) / cov.sum()
    assert ang <= 4 * pooled_se, (ang, pooled_se)
    assert np.all(ao.occlusion == 0.0)


def test_empty_pixels_are_zero():
    scene = ssao_ref.builtin_scene("sphere-on-plane").with_size(24, 18)
    gb = rasterize(scene.mesh, scene.camera)
    ao = reference_ao(scene.mesh, gb, samples=16, bent_normal=True)
    empty = ~np.isfinite(gb.depth[0])
    assert empty.any()
    assert np.all(ao.bent_normal[empty] == 0.0) and np.all(ao.bent_normal_stderr_deg[empty] == 0.0)
    assert ao.bent_normal.shape == gb.shape + (3,)
    assert np.all(ao.bent_normal_stderr_deg[~empty] > 0)


def test_fully_occluded_point_has_no_direction():
    # a point inside a closed box: every ray hits, V = 0: zero vector, 180 degrees
    box = trimesh.creation.box(extents=[1, 1, 1])
    ao = reference_ao_at(box, [[0.0, -0.25, 0.0]], [UP], samples=64, bent_normal=True,
                         towards=[UP])
    assert ao.occlusion[0] == 1.0
    np.testing.assert_array_equal(ao.bent_normal[0], 0.0)
    assert ao.bent_normal_stderr_deg[0] == UNKNOWN_DIRECTION_DEG


@pytest.mark.parametrize("samples", [1, 5])
def test_too_few_replicates_give_an_unknown_error_bar(samples):
    # one sample: one replicate; 5 samples: 5 replicates of one ray each, but an open plane
    # point then has a direction per replicate: a finite error bar from 5 replicates
    mesh = cf.plane_scene(0.0).mesh
    ao = reference_ao_at(mesh, [[0.0, 0.0, 0.0]], [UP], samples=samples, bent_normal=True)
    assert np.linalg.norm(ao.bent_normal[0]) == pytest.approx(1.0, abs=1e-12)
    if samples == 1:
        assert ao.bent_normal_stderr_deg[0] == UNKNOWN_DIRECTION_DEG
    else:
        assert 0 < ao.bent_normal_stderr_deg[0] < UNKNOWN_DIRECTION_DEG


def test_bent_normal_estimate_rules():
    q = 1.0 / rays.BENT_QUANTUM
    sums = np.zeros((4, 3, 3), np.int64)
    sums[1, 0] = [0, q, 0]  # one replicate saw a ray: a direction, but no error bar
    sums[2, 0] = [q, q, 0]
    sums[2, 1] = [-q, q, 0]  # two replicates, 90 degrees apart
    sums[2, 2] = [0, 2 * q, 0]
    sums[3] = [0, q, 0]  # three identical replicates: no spread
    b, err = bent_normal_estimate(sums, np.ones(4, np.int64))
    np.testing.assert_array_equal(b[0], 0.0)
    assert err[0] == UNKNOWN_DIRECTION_DEG
    np.testing.assert_allclose(b[1], [0, 1, 0])
    assert err[1] == UNKNOWN_DIRECTION_DEG
    np.testing.assert_allclose(b[2], [0, 1, 0])
    # V = (0, 4/3, 0); tangential deviations (1, -1, 0) in x: sqrt(2 / (3 * 2)) / (4/3) rad
    assert err[2] == pytest.approx(math.degrees(math.sqrt(2 / 6) / (4 / 3)), rel=1e-12)
    assert err[3] == UNKNOWN_DIRECTION_DEG
    # the specification's rule is the same
    for i in range(4):
        bs, es = spec.bent_normal_from_replicates(sums[i] * rays.BENT_QUANTUM)
        np.testing.assert_allclose(bs, b[i], atol=1e-15)
        assert es == pytest.approx(err[i], rel=1e-12)


def test_unoccluded_vector_weights():
    # a miss counts its direction, a counted hit nothing, a quadratic hit (t / R)^2 of it;
    # uniform rays are weighted by their cosine
    w = np.array([[0.0, 1.0, 0.0], [0.6, 0.8, 0.0], [0.0, 0.6, 0.8]])
    t = np.array([np.inf, 0.5, 1.0])
    _, weight = spec.hit_weight(t, 2.0, "quadratic")
    v = spec.unoccluded_vector(w, weight, "cosine", UP)
    np.testing.assert_allclose(v, [w[0], 0.0625 * w[1], 0.25 * w[2]])
    v = spec.unoccluded_vector(w, weight, "uniform", UP)
    np.testing.assert_allclose(v, [w[0], 0.0625 * 0.8 * w[1], 0.25 * 0.6 * w[2]])
    # the fast code's fixed-point vectors are the same to the quantum
    fast = rays.bent_vectors(w.T.astype(np.float32), 1.0 - weight, "uniform",
                             UP.astype(np.float32)[:, None]) * rays.BENT_QUANTUM
    np.testing.assert_allclose(fast.T, v, atol=1e-7)  # float32 directions


@pytest.mark.parametrize("weighting, falloff", [("cosine", "none"), ("cosine", "quadratic"),
                                               ("uniform", "none")])
def test_task_sums_are_the_per_ray_vectors_summed(weighting, falloff):
    # the fused task kernel (trace_task) gives exactly the sums of bent_vectors over its rays
    mesh = _box_on_floor()
    pts = _points(30)
    nrm = np.tile(UP, (30, 1))
    from ssao_ref.reference import origins, raytrace
    from ssao_ref.reference.estimator import REPLICATES
    from ssao_ref.scene.meshes import mesh_arrays

    scene = raytrace.cached_scene(*mesh_arrays(mesh))
    local = pts - scene.shift
    o = origins.offset_origins(local, nrm, nrm, np.full(30, float(origins.error_bound(scene.extent + 2.0))))
    s = rays.make_setup(scene, o, nrm, np.arange(30), radius=1.5, weighting=weighting,
                        falloff=falloff, seed=1, replicates=REPLICATES, bent_normal=True)
    task = (np.arange(30), 0, 16)
    sums, vec = rays.trace_task(s, task)
    assert sums.shape == (30, REPLICATES) and vec.shape == (30, REPLICATES, 3)
    o32, d32 = rays.task_rays(s, *task)
    tfar = np.full(len(o32), np.float32(1.5))
    res = scene.embree.run(o32, d32, dists=tfar, query="INTERSECT", output=1)
    hit = res["primID"] >= 0
    if falloff == "none":
        unocc = ~hit
    else:
        r = res["tfar"].astype(np.float64) / 1.5
        unocc = 1.0 - np.where(hit, 1.0 - r * r, 0.0)
    shape = (REPLICATES, 16, 30)
    per_ray = rays.bent_vectors(d32.T.reshape((3,) + shape), unocc.reshape(shape), weighting,
                                s.frame[2][:, None, None, :])
    np.testing.assert_array_equal(vec, per_ray.sum(axis=2).transpose(2, 1, 0))
    assert np.any(vec != 0)


def test_uniform_and_cosine_rays_estimate_the_same_bent_normal():
    # the bent normal's definition is cosine-weighted whatever the rays: 64 points next to
    # the box, both weightings: the pooled directions agree within 4 of their combined rms
    mesh = _box_on_floor()
    pts = np.repeat([[0.5, 0.0, 0.1]], 64, axis=0)
    nrm = np.tile(UP, (64, 1))
    res = [reference_ao_at(mesh, pts, nrm, samples=512, weighting=w, bent_normal=True, seed=4)
           for w in ("cosine", "uniform")]
    b = [r.bent_normal.sum(axis=0) for r in res]
    ang = math.degrees(math.atan2(np.linalg.norm(np.cross(*b)), b[0] @ b[1]))
    se = [math.sqrt(float(np.sum(r.bent_normal_stderr_deg**2))) / 64 for r in res]
    assert ang <= 4 * math.hypot(*se), (ang, se)
    assert ang > 0  # different rays: not the same numbers


def test_bent_normal_bad_input():
    mesh = _box_on_floor()
    with pytest.raises(ValueError, match="bent_normal"):
        reference_ao_at(mesh, [[0, 0, 0]], [UP], bent_normal="yes")
    scene = ssao_ref.builtin_scene("corner").with_size(8, 6)
    gb = rasterize(scene.mesh, scene.camera)
    with pytest.raises(ValueError, match="bent_normal"):
        reference_ao(scene.mesh, gb, bent_normal=1)
    with pytest.raises(ValueError, match="bent_normal"):
        ReferenceParams(bent_normal=None)


def test_reference_params_table_turns_it_on():
    scene = ssao_ref.builtin_scene("corner").with_size(12, 9)
    gb = rasterize(scene.mesh, scene.camera)
    params = ReferenceParams(samples=16, bent_normal=True)
    ao = reference_ao(scene.mesh, gb, **dataclasses.asdict(params))
    assert ao.bent_normal.shape == (9, 12, 3)
    # the specification takes the same table
    est, se, trace = spec.reference_pixel_spec(scene.mesh, gb, 4, 6, **dataclasses.asdict(params))
    assert trace.bent_normal.shape == (3,) and trace.bent_normal_stderr_deg > 0
