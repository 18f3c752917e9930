"""HBAO+'s N.V estimator (:func:`ssao_ref.methods.hbao_plus.hbao_plus`): closed forms,
invariants and bad input. Its equality with the specification and its convergence to the
limit are in ``tests/spec/test_hbao_plus_spec.py``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ssao_ref import Camera, builtin_scene, gbuffer_from_depth, rasterize
from ssao_ref.methods.hbao_plus import HBAOPlusParams, hbao_plus
from ssao_ref.testing import invariants as inv
from ssao_ref.testing.invariants import plane_gbuffer


def kernel(**params):
    """The invariants' kernel protocol ``(gbuffer, radius, seed) -> occlusion``."""
    return lambda gb, radius, seed: hbao_plus(gb, radius=radius, seed=seed, **params)


@pytest.fixture(scope="module")
def default_gbuffer():
    sc = builtin_scene("default")
    return rasterize(sc.mesh, sc.camera.resized(48, 36), layers=1)


# ---------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("jitter", [True, False])
@pytest.mark.parametrize("tilt", [0.0, 35.0, 70.0])
def test_hbao_plus_unoccluded_plane_is_exactly_open_with_a_bias(tilt, jitter, dtype):
    """Every sample lies on the plane, so N.V = 0 exactly in real arithmetic; the float32 depths
    leave |N.V / |V|| at most ~1e-5 (below), far under the bias 0.1: every term is 0 and the
    occlusion is exactly 0, up to the plane's silhouette (samples beyond add 0)."""
    gb = plane_gbuffer(tilt)
    if dtype == np.float64:
        gb = dataclasses.replace(gb, depth=gb.depth.astype(np.float64),
                                 position=gb.position.astype(np.float64),
                                 normal=gb.normal.astype(np.float64))
    for radius in (0.5, 3.0):
        occ = hbao_plus(gb, radius=radius, jitter=jitter)
        assert occ.dtype == dtype
        assert (occ == 0).all()


@pytest.mark.parametrize("tilt", [0.0, 35.0, 70.0])
def test_hbao_plus_unoccluded_plane_without_bias_is_open_to_rounding(tilt):
    """With bias 0 a term is ``max(N.V / |V|, 0) W``, where ``N.V / |V|`` is 0 up to the
    rounding of the float32 depths and normals: positions carry ~2**-24 |P| ~ 2e-7 (the plane
    lies 3 units away), divided by |V| >= one pixel's width at that depth (~0.07): ~1e-5 per
    term; with the map ``2 AO`` and the power 1.5 the occlusion stays under ~3e-5. 1e-4 (the
    invariant's atol) leaves room for that and catches any real occluder (0.01 and more)."""
    inv.check_plane_unoccluded(kernel(ndotv_bias=0.0), tilts_deg=(tilt,), atol=1e-4)


def _step(near=2.0, far=2.4, size=(32, 16)):
    w, h = size
    cam = Camera(w, h, fov_y_deg=60.0, near=0.1, far=100.0)
    depth = np.where(np.arange(w)[None, :] < w // 2, near, far) * np.ones((h, 1))
    gb = gbuffer_from_depth(depth.astype(np.float32), cam)
    normal = np.zeros_like(gb.normal)
    normal[..., 2] = 1.0  # the planes' own normal, facing the camera
    return dataclasses.replace(gb, normal=normal)


def test_hbao_plus_step_occludes_below_it_and_not_above():
    """Two planes facing the camera: from the upper one (depth 2) every sample of the lower one
    lies behind P's tangent plane (N.V = z_P - z_S < 0): exactly 0; the lower one sees the
    step within the disc (R_px = 0.5 R f / z = 5.8 px here) and nothing beyond it."""
    gb = _step()
    occ = hbao_plus(gb, radius=2.0)
    assert (occ[:, :16] == 0).all()
    assert (occ[:, 16:19] > 0.05).all()
    assert (occ[:, 24:] == 0).all()  # more than 1 + R_px from the step


def test_hbao_plus_no_early_out_a_disc_under_a_pixel_still_samples_its_neighbours():
    """gl_ssao has no early-out: at R_px = 0.5 R f / z < 1 the first sample is still 1 px out,
    and a neighbour nearer than R adds its term (here a step 0.1 deep beside P)."""
    gb = _step(near=2.0, far=2.1)
    f = gb.camera.focal_px
    radius = 1.5 * 2.1 / f  # R_px = 0.75 px at depth 2.1
    occ = hbao_plus(gb, radius=radius)
    assert 0.5 * radius * f / 2.1 < 1.0
    assert (occ[:, 16] > 0).all() and (occ[:, :16] == 0).all()


def test_hbao_plus_power_and_bias_act_as_gl_ssao_defines_them(default_gbuffer):
    base = hbao_plus(default_gbuffer, power=1.0).astype(np.float64)
    vis = 1 - base
    assert vis.min() > 1 / 16  # so that p v^(p - 1) <= 2 below, for p = 0.5 and 2
    for p in (0.0, 0.5, 2.0):
        occ = hbao_plus(default_gbuffer, power=p).astype(np.float64)
        # 1 - v^p of the same visibility: v read from a float32 result (2**-25), moved by
        # p v^(p-1) <= 2, and the result's own float32 rounding (2**-25)
        np.testing.assert_allclose(occ, 1 - vis**p, atol=4 * 2.0**-24, rtol=0)
    assert (hbao_plus(default_gbuffer, power=0.0) == 0).all()
    # a term with the bias, max(c - b, 0) / (1 - b), never exceeds max(c, 0) (as c <= 1), and
    # the samples do not depend on b: occlusion falls with the bias at every pixel (up to
    # float32 rounding of the results)
    more = hbao_plus(default_gbuffer, ndotv_bias=0.0).astype(np.float64)
    less = hbao_plus(default_gbuffer, ndotv_bias=0.5).astype(np.float64)
    assert (less <= more + 2.0**-23).all()
    assert (less < more).sum() > 10


def test_hbao_plus_defaults_are_gl_ssaos():
    p = HBAOPlusParams()
    assert (p.directions, p.steps, p.ndotv_bias, p.power) == (8, 4, 0.1, 1.5)
    assert p.jitter and p.max_radius_px is None


# ---------------------------------------------------------------------------- invariants
def test_hbao_plus_range_on_builtin_scenes():
    for name in ("corner", "cornell-box", "thin-rods", "grazing-floor"):
        sc = builtin_scene(name)
        gb = rasterize(sc.mesh, sc.camera.resized(40, 30), layers=1)
        for params in ({}, dict(ndotv_bias=0.0, power=3.0), dict(radius=5.0)):
            inv.check_ao_range(hbao_plus(gb, **params), gb.depth)


def test_hbao_plus_is_deterministic_and_seeded(default_gbuffer):
    inv.check_deterministic(kernel(), default_gbuffer, radius=0.5, seed=3)
    a = hbao_plus(default_gbuffer, seed=0)
    b = hbao_plus(default_gbuffer, seed=1)
    assert not np.array_equal(a, b)  # the tile is the seed's
    c = hbao_plus(default_gbuffer, jitter=False, seed=0)
    assert np.array_equal(c, hbao_plus(default_gbuffer, jitter=False, seed=5))  # no pattern


def test_hbao_plus_scale_invariance(default_gbuffer):
    """Scaling the scene and R by 4 (exact in floating point) leaves R_px, every texel and
    every N.V / |V| and |V|^2 / R^2 the same up to rounding: 1e-5 (the invariant's default)."""
    inv.check_scale_invariance(kernel(), default_gbuffer, radius=0.5)
    inv.check_scale_invariance(kernel(), plane_gbuffer(30.0), radius=0.5)


def test_hbao_plus_empty_pixels_and_empty_images_are_zero():
    depth = np.full((6, 8), np.inf, dtype=np.float32)
    gb = gbuffer_from_depth(depth, Camera(8, 6))
    out = hbao_plus(gb)
    assert out.shape == (6, 8) and out.dtype == np.float32 and (out == 0).all()


def test_hbao_plus_max_radius_px_clamps(default_gbuffer):
    cam = default_gbuffer.camera
    z = default_gbuffer.depth[0].astype(np.float64)  # the kernel's R_px is float64
    covered = np.isfinite(z)
    r_px = np.where(covered, 0.5 * 3.0 * cam.focal_px / np.where(covered, z, 1.0), 0.0)
    clamp = float(np.median(r_px[covered]))
    clamped = hbao_plus(default_gbuffer, radius=3.0, max_radius_px=clamp)
    free = hbao_plus(default_gbuffer, radius=3.0)
    # where the clamp does not bind, the disc is its own: equal to the unclamped result; where
    # it binds, the samples move in (some pixel changes)
    loose = covered & (r_px <= clamp)
    np.testing.assert_array_equal(clamped[loose], free[loose])
    assert (clamped[covered & ~loose] != free[covered & ~loose]).any()


def test_hbao_plus_second_layer():
    sc = builtin_scene("colonnade")
    gb = rasterize(sc.mesh, sc.camera.resized(24, 18), layers=2)
    occ = hbao_plus(gb, layer=1, radius=1.0)
    inv.check_ao_range(occ, gb.depth[1])


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, name", [
    (dict(radius=0.0), "radius"), (dict(radius=-1.0), "radius"),
    (dict(radius=float("nan")), "radius"), (dict(radius=float("inf")), "radius"),
    (dict(radius="1"), "radius"),
    (dict(directions=0), "directions"), (dict(directions=2.5), "directions"),
    (dict(steps=0), "steps"), (dict(steps=True), "steps"),
    (dict(ndotv_bias=1.0), "ndotv_bias"), (dict(ndotv_bias=-0.1), "ndotv_bias"),
    (dict(ndotv_bias=float("nan")), "ndotv_bias"),
    (dict(power=-1.0), "power"), (dict(power=float("inf")), "power"),
    (dict(jitter=1), "jitter"), (dict(seed=-1), "seed"), (dict(seed=1.0), "seed"),
    (dict(layer=1), "layer"), (dict(layer=-1), "layer"),
    (dict(max_radius_px=0.0), "max_radius_px"), (dict(max_radius_px=float("nan")), "max_radius_px"),
])
def test_hbao_plus_rejects_bad_parameters(kwargs, name):
    gb = plane_gbuffer(0.0, width=8, height=6)
    with pytest.raises(ValueError, match=name):
        hbao_plus(gb, **kwargs)
    if kwargs.get("layer") != 1:  # layer 1 is a valid parameter, too many for this G-buffer
        with pytest.raises(ValueError, match=name):
            HBAOPlusParams(**kwargs)


def test_hbao_plus_rejects_non_gbuffers_and_nan_normals():
    with pytest.raises(TypeError, match="gbuffer"):
        hbao_plus(np.ones((4, 4)))
    gb = plane_gbuffer(0.0, width=8, height=6)
    normal = gb.normal.copy()
    normal[0, 2, 3] = np.nan
    with pytest.raises(ValueError, match=r"gbuffer.normal\[0\] is not finite at 1 covered"):
        hbao_plus(dataclasses.replace(gb, normal=normal))
