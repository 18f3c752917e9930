"""The fast HBAO+ N.V estimator (:func:`ssao_ref.methods.hbao_plus.hbao_plus`) equals its
specification (:mod:`ssao_ref.spec.hbao_plus`) at every pixel, and converges to the
specification's exact limit (:func:`~ssao_ref.spec.hbao_plus.hbao_plus_exact_limit`).

**The equality bound.** Both compute in float64 from the G-buffer's values (exact in float64
whatever its dtype), with the same IEEE operations in the same order: the pattern (``math.cos``
/ ``math.sin`` of the same angles, the same ``1 + (jitter + k) step``), the texel (``rint`` and
Python's ``round`` both round half to even), the term (``+ - * /`` and ``sqrt`` are correctly
rounded in NumPy and in Python alike) and the sum (the same order over directions and steps).
Only ``visibility ** power`` goes through two implementations of ``pow`` (NumPy's and the C
library's through Python), each within 1 ulp of the exact power, a value in [0, 1]: so
``|fast - spec| <= 2 ulp(1) = 2**-51`` in float64 (:data:`POW_BOUND`), and a float32 result is
the float64 one rounded once: within one float32 ulp of the specification's value rounded
(:func:`float32_bound`). :func:`test_the_equality_bound_is_not_vacuous` checks that a radius off
by 1e-9 relative is caught.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ssao_ref import Camera, builtin_scene, builtin_scene_names, gbuffer_from_depth, rasterize
from ssao_ref.methods import hbao_plus as fast_module
from ssao_ref.methods.hbao_plus import hbao_plus
from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.spec import hbao_plus as spec
from ssao_ref.spec.hbao import direction_angles, pixel_pattern
from ssao_ref.testing import strategies as sst

#: Two implementations of pow, each within 1 ulp of the exact value in [0, 1] (module docstring).
POW_BOUND = 2.0**-51


def float32_bound(value: np.ndarray) -> np.ndarray:
    """One float32 ulp of ``value`` (the fast float32 result is the float64 one rounded)."""
    return np.spacing(np.abs(value).astype(np.float32)).astype(np.float64) + POW_BOUND


def as_float64(gb: GBuffer) -> GBuffer:
    """The same G-buffer stored in float64 (every value exact)."""
    return dataclasses.replace(gb, depth=gb.depth.astype(np.float64),
                               position=gb.position.astype(np.float64),
                               normal=gb.normal.astype(np.float64))


@functools.cache
def scene_gbuffer(name: str, width: int, height: int, guard_band: int = 0, layers: int = 1):
    sc = builtin_scene(name)
    cam = sc.camera.resized(width, height)
    if guard_band:
        cam = cam.with_guard_band(guard_band)
    return rasterize(sc.mesh, cam, layers=layers)


def assert_fast_equals_spec(gb: GBuffer, **params):
    fast = hbao_plus(gb, **params)
    ref = spec.hbao_plus_spec(gb, **params)
    assert fast.dtype == gb.dtype
    if gb.dtype == np.float64:
        bound = POW_BOUND
        diff = np.abs(fast - ref)
    else:
        bound = float32_bound(ref)
        diff = np.abs(fast.astype(np.float64) - ref.astype(np.float32).astype(np.float64))
    worst = np.unravel_index(int(np.argmax(diff - bound)), diff.shape)
    assert (diff <= bound).all(), (
        f"fast and spec differ by {float(diff[worst]):.3g} at {worst} (bound "
        f"{float(np.broadcast_to(bound, diff.shape)[worst]):.3g}), params {params}")
    return fast, ref


# ---------------------------------------------------------------------------- equality
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("name", builtin_scene_names())
def test_fast_equals_spec_on_every_builtin_scene(name, dtype):
    gb = scene_gbuffer(name, 24, 18)
    gb = as_float64(gb) if dtype == np.float64 else gb
    params = {k: v for k, v in builtin_scene(name).effects.get("hbao", {}).items()
              if k == "radius"}
    fast, ref = assert_fast_equals_spec(gb, **params)
    if name == "grazing-floor":  # one plane: every N.V is 0 up to rounding, under the bias
        assert (ref == 0).all()
    else:  # the comparison is not vacuous: the scene shows occlusion at this size
        assert (ref > 0).sum() >= 10


@pytest.mark.parametrize("params", [
    dict(directions=3, steps=5, ndotv_bias=0.0, power=1.0),
    dict(directions=1, steps=1, ndotv_bias=0.5, power=0.5),
    dict(directions=6, steps=2, jitter=False, power=0.0),
    dict(radius=3.0, max_radius_px=2.5, seed=7),
    dict(radius=40.0),  # a disc far beyond the image: most texels outside
    dict(radius=0.02),  # a disc under a pixel: samples still read the neighbours
    dict(radius=1e150),  # no far depth for the pad (|V|^2 would overflow): tested per sample
])
def test_fast_equals_spec_across_parameters(params):
    gb = scene_gbuffer("default", 16, 12)
    assert_fast_equals_spec(gb, **params)
    assert_fast_equals_spec(as_float64(gb), **params)


def test_fast_equals_spec_on_a_second_layer_and_a_guard_band():
    gb = scene_gbuffer("colonnade", 14, 10, layers=2)
    assert_fast_equals_spec(gb, layer=1, radius=1.0)
    gb = scene_gbuffer("corner", 12, 10, guard_band=3)
    assert_fast_equals_spec(gb, radius=1.0)


@given(depth=sst.depth_images(), camera_fov=st.floats(20.0, 100.0),
       radius=st.floats(0.05, 5.0), bias=st.floats(0.0, 0.9), seed=st.integers(0, 50))
def test_fast_equals_spec_on_generated_depth_buffers(depth, camera_fov, radius, bias, seed):
    h, w = depth.shape
    gb = gbuffer_from_depth(depth, Camera(w, h, fov_y_deg=camera_fov, near=0.01, far=1e3))
    assert_fast_equals_spec(gb, radius=radius, ndotv_bias=bias, seed=seed, directions=4,
                            steps=3)


def test_the_equality_bound_is_not_vacuous():
    """A radius off by 1e-9 relative moves some pixel by more than the bound."""
    gb = as_float64(scene_gbuffer("default", 16, 12))
    ref = spec.hbao_plus_spec(gb, radius=0.5)
    off = hbao_plus(gb, radius=0.5 * (1 + 1e-9))
    assert np.abs(off - ref).max() > POW_BOUND


def test_fast_does_not_depend_on_the_chunk_size(monkeypatch):
    gb = scene_gbuffer("cornell-box", 20, 14)
    whole = hbao_plus(gb)
    monkeypatch.setattr(fast_module, "CHUNK", 7)
    assert np.array_equal(hbao_plus(gb), whole)


# ---------------------------------------------------------------------------- the trace
def test_trace_is_json_and_adds_up():
    gb = scene_gbuffer("corner", 16, 12)
    ys, xs = np.nonzero(spec.hbao_plus_spec(gb, radius=1.0) > 0)
    y, x = int(ys[0]), int(xs[0])
    tr = spec.hbao_plus_pixel(gb, y, x, radius=1.0, trace=True)
    assert tr.value == spec.hbao_plus_pixel(gb, y, x, radius=1.0) > 0
    d = json.loads(json.dumps(tr.to_dict()))  # plain JSON, no NaN
    assert len(d["directions"]) == 8 and all(len(dt["samples"]) == 4 for dt in d["directions"])
    terms = [s.term for dt in tr.directions for s in dt.samples]
    assert math.fsum(terms) == pytest.approx(tr.sum, rel=1e-15)
    for dt in tr.directions:
        for s in dt.samples:
            if s.ignored is None:
                assert s.term == s.ndotv_clamped * s.falloff_clamped
                assert 1.0 <= s.t_px < 1.0 + tr.R_px
    assert tr.AO == tr.sum * tr.scale
    assert tr.scale == (1 / (1 - 0.1)) / 32
    assert tr.visibility == min(max(1 - 2 * tr.AO, 0.0), 1.0)
    assert tr.value == 1 - tr.visibility ** 1.5
    assert len(tr.rows()) == 32


def test_trace_of_an_empty_pixel_and_an_image_edge():
    depth = np.full((6, 8), 3.0)
    depth[0, 0] = np.inf
    gb = gbuffer_from_depth(depth, Camera(8, 6))
    tr = spec.hbao_plus_pixel(gb, 0, 0, trace=True)
    assert tr.skipped == "empty" and tr.value == 0.0 and tr.directions == ()
    tr = spec.hbao_plus_pixel(gb, 3, 7, radius=2.0, directions=4, steps=2, jitter=False,
                              trace=True)
    right = tr.directions[0].samples  # phi = 0 points right, off the image at x = 8
    assert right[0].ignored == "outside_image" and right[0].texel is None
    assert tr.directions[2].samples[0].texel == (3, 6)  # phi = pi points left
    assert tr.to_dict()["directions"][0]["samples"][0]["S"] is None


def test_the_disc_is_projected_at_half_size_and_the_steps_start_one_pixel_out():
    cam = Camera(8, 6)
    assert spec.disc_radius_px(2.0, 4.0, cam.focal_px, None) == 0.5 * 2.0 * cam.focal_px / 4.0
    assert spec.disc_radius_px(2.0, 4.0, cam.focal_px, 0.1) == 0.1
    step = spec.step_size_px(10.0, 4)
    assert step == 2.0
    assert [spec.ray_distance_px(k, 0.0, step) for k in range(4)] == [1.0, 3.0, 5.0, 7.0]
    assert spec.first_jitter(0.5) == 0.5 and spec.first_jitter(1.0) == 0.0
    assert spec.ao_multiplier(0.1) == 1 / 0.9
    assert spec.visibility_map(0.6) == 0.0 and spec.visibility_map(-1.0) == 1.0
    assert spec.occlusion_from_visibility(0.0, 0.0) == (1.0, 0.0)


# ---------------------------------------------------------------------------- the limit
@pytest.mark.parametrize("R_px", [0.2, 1.0, 2.7, 6.3])
def test_texel_weights_are_the_exact_polar_measure(R_px):
    """Sum 1; the 8 symmetries of the grid; and every cell wholly inside the annulus has the
    closed form ``(1 / (2 pi R)) int int_cell dA / |p|`` (antiderivative ``x ln(y + r) +
    y ln(x + r)``), to float64 rounding of a sum of ~100 logarithms."""
    dy, dx, w = spec.texel_weights(R_px)
    assert math.fsum(w.tolist()) == pytest.approx(1.0, abs=1e-12)
    table = {(int(a), int(b)): float(c) for a, b, c in zip(dy, dx, w)}
    for (a, b), c in table.items():
        for sym in ((b, a), (-a, b), (a, -b), (-b, -a)):
            assert table[sym] == pytest.approx(c, rel=1e-9, abs=1e-14)

    def F(x, y):
        r = math.hypot(x, y)
        return x * math.log(y + r) + y * math.log(x + r)

    inside = 0
    for (a, b), c in table.items():
        x0, x1, y0, y1 = b - 0.5, b + 0.5, a - 0.5, a + 0.5
        if x0 <= 0 or y0 <= 0:
            continue  # the closed form below is for the first quadrant
        nearest, farthest = math.hypot(x0, y0), math.hypot(x1, y1)
        if nearest > 1.0 and farthest < 1.0 + R_px:
            exact = (F(x1, y1) - F(x0, y1) - F(x1, y0) + F(x0, y0)) / (2 * math.pi * R_px)
            assert c == pytest.approx(exact, rel=1e-9)
            inside += 1
    assert inside > 0 or R_px < 3


def test_limit_of_a_plane_is_exactly_open():
    depth = np.full((10, 12), 2.0)
    gb = gbuffer_from_depth(depth, Camera(12, 10))
    assert (spec.hbao_plus_exact_limit(gb, radius=1.0) == 0).all()


def _step_gbuffer():
    """Two planes facing the camera, depth 2.0 left of column 16 and 2.4 from it on, normals
    exactly (0, 0, 1): a step edge seen from above."""
    cam = Camera(32, 16, fov_y_deg=60.0, near=0.1, far=100.0)
    depth = np.where(np.arange(32)[None, :] < 16, 2.0, 2.4) * np.ones((16, 1))
    gb = gbuffer_from_depth(depth, cam)
    normal = np.zeros_like(gb.normal, dtype=np.float64)
    normal[..., 2] = 1.0
    gb = as_float64(gb)
    return dataclasses.replace(gb, normal=normal)


def _radii(R_px):
    """The radii in (1, 1 + R_px) where the circle's arcs change (tangencies, corners)."""
    t1 = 1.0 + R_px
    out = {1.0, t1}
    m = int(math.ceil(t1)) + 1
    for n in range(-m, m):
        c = n + 0.5
        if 1.0 < abs(c) < t1:
            out.add(abs(c))
        for k in range(-m, m):
            r = math.hypot(c, k + 0.5)
            if 1.0 < r < t1:
                out.add(r)
    return sorted(out)


def _tv_around(F, R_px):
    """max over t of the total variation of F around the circle of radius t (exact: the arcs
    are fixed between consecutive radii of :func:`_radii`)."""
    best = 0.0
    r = _radii(R_px)
    for a, b in zip(r[:-1], r[1:]):
        vals = [F(dxy) for *_, dxy, _, _ in spec.circle_arcs(0.5 * (a + b))]
        best = max(best, sum(abs(vals[i] - vals[i - 1]) for i in range(len(vals))))
    return best


def _tv_along(F, R_px, phi):
    """The total variation of F along the ray at angle phi, t in [1, 1 + R_px] (exact: the
    rounded offset changes where t |cos| or t |sin| crosses n + 1/2)."""
    c, s = math.cos(phi), math.sin(phi)
    cuts = {1.0, 1.0 + R_px}
    for comp in (abs(c), abs(s)):
        if comp > 0:
            n = 0.5
            while n / comp < 1.0 + R_px:
                if n / comp > 1.0:
                    cuts.add(n / comp)
                n += 1.0
    cuts = sorted(cuts)
    vals = [F((round(0.5 * (a + b) * s), round(0.5 * (a + b) * c)))
            for a, b in zip(cuts[:-1], cuts[1:])]
    return sum(abs(vals[i] - vals[i - 1]) for i in range(1, len(vals)))


STEP_SETTINGS = dict(radius=2.0, ndotv_bias=0.1, power=1.0)
STEP_D, STEP_K = 256, 128


@functools.cache
def _step_fast():
    return hbao_plus(_step_gbuffer(), directions=STEP_D, steps=STEP_K, jitter=False,
                     **STEP_SETTINGS)


@pytest.mark.parametrize("x", [13, 15, 16, 17, 19])
def test_fast_converges_to_the_limit_within_the_koksma_bound(x):
    """Kernel at D directions x K steps (no jitter: jitter 1/2, rotation 0) against the exact
    limit at pixels across a step edge. With F the texel terms, the mean term is within
    ``TV_phi / D + (1 / D) sum_i 2 TV_t(phi_i) / K`` of the limit (Koksma: the equally spaced
    angles have discrepancy 1/D on the circle; the radii ``(1/2 + k) / (K + 1)`` of [0, 1] are
    K of K + 1 stratified points, discrepancy 1/(K + 1), and dropping the last moves the mean
    by at most TV_t / K more). With power 1 the occlusion is ``clamp(2 AO / (1 - b))``: the
    bound times ``2 / (1 - b)``. Plus 1e-9 for float64 rounding of the sample positions.
    Measured (256 x 128): errors 0.0015 (x = 16) and 0.0003 (x = 19) against bounds 0.028 and
    0.012; the bound is rigorous, not tight."""
    gb = _step_gbuffer()
    y, D, K = 8, STEP_D, STEP_K
    radius, bias = STEP_SETTINGS["radius"], STEP_SETTINGS["ndotv_bias"]
    R_px = spec.disc_radius_px(radius, float(gb.depth[0, y, x]), gb.camera.focal_px, None)

    @functools.cache
    def F(dyx):
        return spec.texel_term(gb, y, x, y + dyx[0], x + dyx[1], radius=radius, ndotv_bias=bias)

    rotation, _ = pixel_pattern(gb.camera, y, x, D, jitter=False, seed=0)
    phis = direction_angles(D, rotation)
    err_L = _tv_around(F, R_px) / D + sum(2 * _tv_along(F, R_px, phi) / K for phi in phis) / D
    bound = 2 / (1 - bias) * err_L + 1e-9
    mask = np.zeros(gb.shape, bool)
    mask[y, x] = True
    limit = spec.hbao_plus_exact_limit(gb, pixels=mask, **STEP_SETTINGS)
    fast = _step_fast()
    assert abs(fast[y, x] - limit[y, x]) <= bound, (fast[y, x], limit[y, x], bound)
    if x >= 16:  # the lower side sees the step: the bound resolves the limit to a fifth
        assert limit[y, x] > 5 * bound
    else:  # the upper side sees nothing above it: exactly 0, both
        assert limit[y, x] == 0.0 and fast[y, x] == 0.0


def test_spec_rejects_bad_input_as_the_kernel_does():
    gb = scene_gbuffer("default", 16, 12)
    with pytest.raises(ValueError, match="y must be <= 11"):
        spec.hbao_plus_pixel(gb, 12, 0)
    with pytest.raises(ValueError, match="x must be >= 0"):
        spec.hbao_plus_pixel(gb, 0, -1)
    with pytest.raises(ValueError, match="unknown HBAO\\+ parameter"):
        spec.hbao_plus_spec(gb, angle_bias_deg=3.0)
    with pytest.raises(ValueError, match="ndotv_bias"):
        spec.hbao_plus_exact_limit(gb, ndotv_bias=1.0)
    with pytest.raises(ValueError, match="layer must be < 1"):
        spec.hbao_plus_pixel(gb, 0, 0, layer=1)
    with pytest.raises(ValueError, match="pixels must be"):
        spec.hbao_plus_spec(gb, pixels=np.ones((3, 3), bool))
    with pytest.raises(TypeError, match="gbuffer"):
        spec.hbao_plus_spec(gb.depth)
