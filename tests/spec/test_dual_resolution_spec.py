"""Dual resolution (ssao_ref.methods.dual_resolution) equals its specification
(ssao_ref.spec.dual_resolution) at every pixel: the spread, the recompute decision, the
composition, on every built-in scene and on generated buffers.

What is compared, and how:

- ``half_occlusion``, ``covered``: the same HBAO on the same G-buffer in both: equal bit for bit.
- ``spread``: a maximum and a minimum are exact, their difference is one rounding in the AO's
  dtype in both: equal bit for bit.
- ``recomputed``: the spec's rule compares ``spread > threshold`` in the AO's dtype
  (:func:`ssao_ref.spec.dual_resolution.above_threshold`), which is the fast code's comparison
  too, so no decision can flip and the masks must be equal. The equality case
  (``spread == float32(threshold)``, which is *above* the real threshold 0.1) is tested on its
  own: ``test_a_spread_equal_to_the_threshold_is_not_above_it``.
- ``upsampled`` and ``occlusion`` (the upsampled value, or full-resolution HBAO where
  recomputed): within :func:`upsample_tolerance`, the bound of
  ``tests/spec/test_bilateral_spec.py`` (its module docstring derives it) for dual resolution's
  fixed upsampling: a 3 x 3 window (``n = 9``), ``sigma_spatial = 0.5``, the step range, scale
  0.5. Positions at scale 0.5 are half-integers, exact in float64; each output pixel is within
  half a low-resolution pixel of its window's centre, so the farthest sample is 1.5 pixels away
  per axis and ``E_max = (1.5^2 + 1.5^2) / (2 * 0.5^2) = 9``. The relative error of one weight
  is then at most ``delta = u (12 + 10 E_max) + u64 (12 + 12 E_max)``, and
  ``tol = delta / (1 - delta) + gamma_18(u) + gamma_18(u64) + u``: 7.2e-6 for float32,
  2.9e-14 for float64. Recomputed pixels hold the same HBAO value in both: equal bit for bit.

Generated inputs replace the rasterizer and HBAO by stand-ins that return generated depth and
AO images (``FakeBuffers``), in both the fast function and the spec: the decision and the
composition are then tested on any buffers, ties and empty pixels included.
"""

import math
from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ssao_ref
from ssao_ref import Camera
from ssao_ref.methods import dual_resolution as fast_module
from ssao_ref.methods.dual_resolution import dual_resolution_ao
from ssao_ref.spec import dual_resolution as spec_module
from ssao_ref.spec.dual_resolution import (
    containing_half_pixel,
    dual_resolution_spec,
    recompute_mask_spec,
    spread_spec,
)
from ssao_ref.testing import strategies as sst

U64 = 2.0**-53
HBAO = dict(radius=0.6, directions=4, steps=4, seed=3)


def upsample_tolerance(dtype) -> float:
    """Dual resolution's upsampling, fixed parameters (module docstring)."""
    u = float(np.finfo(dtype).eps) / 2.0
    n, E_max = 9, (1.5**2 + 1.5**2) / (2 * 0.5**2)
    delta = u * (12 + 10 * E_max) + U64 * (12 + 12 * E_max)

    def gamma(k, v):
        return k * v / (1 - k * v)

    return (delta / (1 - delta) + gamma(2 * n, u) + gamma(2 * n, U64)
            + (u if np.dtype(dtype) == np.float32 else 0.0))


def assert_same_result(fast, spec, what):
    """Every field of two DualResolution results: bitwise or within the upsampling bound."""
    for name in ("half_occlusion", "spread", "recomputed", "covered"):
        a, b = getattr(fast, name), getattr(spec, name)
        assert a.dtype == b.dtype and a.shape == b.shape, f"{what}: {name}"
        np.testing.assert_array_equal(a, b, err_msg=f"{what}: {name}")
    tol = upsample_tolerance(fast.upsampled.dtype)
    for name in ("upsampled", "occlusion"):
        a, b = getattr(fast, name), getattr(spec, name)
        assert a.dtype == b.dtype and a.shape == b.shape, f"{what}: {name}"
        err = np.abs(a.astype(np.float64) - b.astype(np.float64)).max(initial=0.0)
        assert err <= tol, f"{what}: {name} |fast - spec| = {err:.3g} > {tol:.3g}"
    r = spec.recomputed
    np.testing.assert_array_equal(fast.occlusion[r], spec.occlusion[r], err_msg=what)
    assert fast.fraction_recomputed == spec.fraction_recomputed


# ============================================================================ scenes
#: (width, height, options): even and odd sides, both kernels, one and two layers, guard
#: bands, a given radius clamp, and the lecture's endpoints 0 (recompute all) and 1 (none).
SCENE_CASES = [
    (24, 18, dict(threshold=0.1, kernel=3)),
    (23, 17, dict(threshold=0.05, kernel=5, layers=2, guard_band=2)),
    (24, 17, dict(threshold=0.0, kernel=3, guard_band=1, max_radius_px=3.0)),
    (23, 18, dict(threshold=1.0, kernel=5)),
]


@pytest.mark.parametrize("name", ssao_ref.builtin_scene_names())
def test_dual_resolution_equals_the_spec_on_every_scene(name):
    sc = ssao_ref.builtin_scene(name)
    fractions = []
    for width, height, options in SCENE_CASES:
        cam = sc.camera.resized(width, height)
        kw = dict(HBAO, **options)
        fast = dual_resolution_ao(sc.mesh, cam, **kw)
        spec = dual_resolution_spec(sc.mesh, cam, **kw)
        # no spread sits on the threshold (that tie has its own test), so the masks compare
        # the rule, not a rounding
        assert not (fast.spread == np.float32(kw["threshold"])).any() or kw["threshold"] in (0, 1)
        assert_same_result(fast, spec, f"{name} {width}x{height} {options}")
        fractions.append(spec.fraction_recomputed)
    # the endpoints: threshold 0 recomputes every covered pixel, 1 none
    assert fractions[2] == 1.0 and fractions[3] == 0.0


# ============================================================================ generated buffers
class FakeBuffers:
    """Stand-ins for ``rasterize`` and ``hbao``: a camera's G-buffer is the generated depth of
    its shape; HBAO of it is the generated AO (0 outside ``pixels``). The HBAO calls' radius
    clamps and layers are recorded, to compare the compositions."""

    def __init__(self, by_shape):
        self.by_shape = by_shape
        self.calls = []

    def rasterize(self, mesh, camera, layers=1, **_):
        depth, ao = self.by_shape[camera.shape]
        return SimpleNamespace(depth=depth[None], shape=depth.shape, ao=ao)

    def hbao(self, gbuffer, *, max_radius_px=None, sample_layers=None, pixels=None, **params):
        self.calls.append((gbuffer.shape, max_radius_px, sample_layers, sorted(params)))
        ao = gbuffer.ao
        return ao.copy() if pixels is None else np.where(pixels, ao, 0).astype(ao.dtype)

    def run(self, fn, camera, **kw):
        self.calls = []
        patches = [mock.patch.object(fast_module, "eye_space_mesh", lambda mesh, cam: mesh)]
        for module in (fast_module, spec_module):
            patches += [mock.patch.object(module, "rasterize", self.rasterize),
                        mock.patch.object(module, "hbao", self.hbao)]
        for p in patches:
            p.start()
        try:
            return fn(None, camera, **kw), list(self.calls)
        finally:
            for p in patches:
                p.stop()


def _float32_of(x: float) -> float:
    return float(np.float32(x))


#: AO levels that make spreads land on the thresholds: float32(0.1) - 0 is float32(0.1) itself,
#: 0.35 - 0.25 and 0.6 - 0.5 are a few ulps off it, 1 - 0 = 1 is the largest spread.
AO_LEVELS = [0.0, 0.25, 0.35, 0.5, 0.6, 1.0, _float32_of(0.1), _float32_of(0.5) + 2.0**-24]
THRESHOLDS = [0.0, 0.1, 0.25, 0.5, 1.0]


@st.composite
def dual_cases(draw):
    """A camera, its half- and full-resolution depth and AO (empty pixels, AO 0 there), and
    dual resolution's options."""
    W, H = draw(st.integers(1, 10)), draw(st.integers(1, 10))
    if W == H == 1:
        W = 2  # the two frames then differ in shape (how FakeBuffers tells them apart)
    b = draw(st.integers(0, 2))
    cam = Camera(W, H, fov_y_deg=60.0)
    half_cam, full_cam = cam.downsampled(2).with_guard_band(b), cam.with_guard_band(2 * b)
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    by_shape = {}
    for c in (half_cam, full_cam):
        h, w = c.shape
        depth = draw(sst.depth_images(height=st.just(h), width=st.just(w))).astype(np.float64)
        if draw(st.booleans()):  # two or three levels: windows often hold just two of them
            levels = draw(st.lists(st.sampled_from(AO_LEVELS), min_size=1, max_size=3,
                                   unique=True))
            ao = rng.choice(levels, size=(h, w))
        else:
            ao = rng.random((h, w))
        ao[np.isinf(depth)] = 0.0  # HBAO's empty pixels
        by_shape[c.shape] = (depth.astype(dtype), ao.astype(dtype))
    threshold = draw(st.one_of(st.sampled_from(THRESHOLDS), st.floats(0.0, 1.0)))
    options = dict(threshold=threshold, kernel=draw(st.sampled_from([3, 5])), guard_band=b,
                   layers=draw(st.integers(1, 2)))
    if draw(st.booleans()):
        options["max_radius_px"] = draw(st.sampled_from([2.0, 5.0]))
    return cam, FakeBuffers(by_shape), options


@given(dual_cases())
def test_dual_resolution_equals_the_spec_on_generated_buffers(case):
    cam, fake, options = case
    kw = dict(options, radius=0.5)
    fast, fast_calls = fake.run(dual_resolution_ao, cam, **kw)
    spec, spec_calls = fake.run(dual_resolution_spec, cam, **kw)
    assert_same_result(fast, spec, f"{cam.shape} {options}")
    # the same HBAO calls: resolution, radius clamp (halved at half resolution, the guard band
    # by default), layers; the fast code skips the full-resolution call when no pixel is
    # recomputed (the spec computes it and takes none of it)
    assert fast_calls == (spec_calls if fast.recomputed.any() else spec_calls[:-1])
    # and the decision alone, from the spec's rule on the whole frames
    half_depth, half_ao = fake.by_shape[cam.downsampled(2).with_guard_band(kw["guard_band"]).shape]
    full_cam = cam.with_guard_band(2 * kw["guard_band"])
    full_depth, _ = fake.by_shape[full_cam.shape]
    mask = recompute_mask_spec(half_ao, full_depth, threshold=kw["threshold"],
                               kernel=kw["kernel"], guard_band=kw["guard_band"])
    np.testing.assert_array_equal(mask[full_cam.inner], fast.recomputed)


def test_a_spread_equal_to_the_threshold_is_not_above_it():
    # a spread of exactly float32(0.1) = 0.100000001490116... is above the real number 0.1, but
    # not above the threshold as the AO's dtype holds it: the spec (and the fast code) keep the
    # half-resolution value; one ulp more is recomputed. (A reading in real numbers would
    # recompute the first case too: the docstrings do not say which; see the report.)
    cam = Camera(6, 4, fov_y_deg=60.0)
    for value, expected in ((np.float32(0.1), False), (np.nextafter(np.float32(0.1), 1), True)):
        half_ao = np.zeros((2, 3), np.float32)
        half_ao[0, 0] = value
        fake = FakeBuffers({(2, 3): (np.ones((2, 3), np.float32), half_ao),
                            (4, 6): (np.ones((4, 6), np.float32), np.ones((4, 6), np.float32))})
        for fn in (dual_resolution_ao, dual_resolution_spec):
            result, _ = fake.run(fn, cam, threshold=0.1, kernel=3)
            assert result.spread[0, 0] == value
            # half pixels 0 and 1 see the bright pixel in their window, 2 does not
            np.testing.assert_array_equal(result.recomputed[:, :4], expected, err_msg=fn.__name__)
            assert not result.recomputed[:, 4:].any()


# ============================================================================ the spec's pieces
def test_the_lecture_endpoints():
    # threshold 0: every covered pixel, even where the AO is constant (spread 0); threshold 1:
    # none, even where the spread is 1; empty pixels never
    depth = np.ones((4, 6))
    depth[0, 0] = np.inf
    constant = np.full((2, 3), 0.3, np.float32)
    assert (recompute_mask_spec(constant, depth, threshold=0.0) == np.isfinite(depth)).all()
    extremes = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 1.0]], np.float32)
    assert spread_spec(extremes).min() == 1.0
    assert not recompute_mask_spec(extremes, depth, threshold=1.0).any()
    assert (recompute_mask_spec(extremes, depth, threshold=0.999) == np.isfinite(depth)).all()


def test_each_full_pixel_belongs_to_the_half_pixel_containing_its_centre():
    # even sides: full pixels 2k and 2k + 1 in half pixel k; odd sides: the half frame is half
    # a full pixel wider on each side, full pixel x's centre is at (x + 1) / 2, on an edge for
    # odd x, which belongs to the half pixel after it
    assert [containing_half_pixel(x, 6, 3) for x in range(6)] == [0, 0, 1, 1, 2, 2]
    assert [containing_half_pixel(x, 5, 3) for x in range(5)] == [0, 1, 1, 2, 2]
    # with a guard band of b half pixels (2b full pixels): the same geometry about the centre
    assert [containing_half_pixel(x, 5 + 4, 3 + 2) for x in range(9)] == [0, 1, 1, 2, 2, 3, 3,
                                                                          4, 4]
    with pytest.raises(ValueError):
        containing_half_pixel(6, 6, 3)


def test_spread_is_max_minus_min_with_the_edge_repeated():
    ao = np.array([[0.0, 0.2, 0.9, 0.4]], np.float32)
    a, b, c, d = ao[0]
    np.testing.assert_array_equal(spread_spec(ao, 3), [[b - a, c - a, c - b, c - d]])
    np.testing.assert_array_equal(spread_spec(ao, 5), [[c - a, c - a, c - a, c - b]])
    assert math.isclose(spread_spec(ao.T, 3)[1, 0], 0.9, rel_tol=1e-7)
