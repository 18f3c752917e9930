"""Bad input to the screen-space kernels (HBAO, HBAO+, GTAO), the same for each: a normal that
is zero, not a unit vector or not finite on a covered pixel, a radius whose square is not a
normal float64, a NumPy scalar where a number is wanted, and GTAO's knob ranges."""

from __future__ import annotations

import numpy as np
import pytest

from ssao_ref import Camera, gbuffer_from_depth, hbao
from ssao_ref.methods.gtao import MAX_SAMPLE_DISTRIBUTION_POWER, gtao
from ssao_ref.methods.hbao_plus import HBAOPlusParams, hbao_plus
from ssao_ref.raster.gbuffer import GBuffer

KERNELS = {"hbao": hbao, "hbao_plus": hbao_plus, "gtao": lambda gb, **kw: gtao(gb, **kw).occlusion}


def _plane(dtype=np.float32):
    return gbuffer_from_depth(np.full((24, 32), 3.0, dtype=dtype), Camera(32, 24))


def _with_normal(gb, y, x, value):
    n = gb.normal.copy()
    n[0, y, x] = value
    return GBuffer(gb.depth, gb.position, n, gb.face, gb.camera, gb.depth_error)


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("value, match", [
    ((0.0, 0.0, 0.0), r"not a unit vector at 1 covered pixel\(s\); the first is at index "
                      r"\(12, 16\), of length 0"),  # once: GTAO 1.0 there, NaN at a border
    ((0.0, 0.0, 0.5), r"not a unit vector .* of length 0\.5 \(normalise"),
    ((0.0, 0.0, 1.01), "not a unit vector"),  # an 8-bit normal map, not renormalised
    ((np.nan, 0.0, 1.0), r"gbuffer.normal\[0\] is not finite at 1 covered pixel"),
])
def test_a_bad_normal_on_a_covered_pixel_is_refused_by_every_kernel(kernel, value, match):
    with pytest.raises(ValueError, match=match):
        KERNELS[kernel](_with_normal(_plane(), 12, 16, value))


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_normals_within_rounding_of_unit_and_bad_ones_on_empty_pixels_are_accepted(kernel):
    gb = _plane()
    ok = _with_normal(gb, 3, 4, (0.0, 0.0, 1.0 + 1e-4))  # within the 1e-3 allowed
    assert np.isfinite(KERNELS[kernel](ok)).all()
    depth = gb.depth.copy()
    depth[0, 5, 6] = np.inf  # an empty pixel: its normal is never read
    n = gb.normal.copy()
    n[0, 5, 6] = 0.0
    empty = GBuffer(depth, gb.position, n, gb.face, gb.camera, gb.depth_error)
    assert KERNELS[kernel](empty)[5, 6] == 0.0


@pytest.mark.parametrize("kernel", list(KERNELS))
@pytest.mark.parametrize("radius", [1e-200, 1e200])
def test_a_radius_outside_the_float64_range_is_refused(kernel, radius):
    # once: ZeroDivisionError (1 / R^2) and OverflowError (R^2) from inside the kernels
    with pytest.raises(ValueError, match=r"radius must be in \[1e-150, 1e\+150\]"):
        KERNELS[kernel](_plane(), radius=radius)


def test_gtao_radius_times_its_multiplier_is_checked_too():
    with pytest.raises(ValueError, match=r"radius x radius_multiplier must be in"):
        gtao(_plane(), radius=1e100, radius_multiplier=1e60)


@pytest.mark.parametrize("kernel", list(KERNELS))
def test_numpy_scalars_give_the_same_bits_as_python_numbers(kernel):
    # once: hbao_plus with radius=np.float32(0.5) made its float64 work float32 and failed
    gb = _plane(np.float64)
    ref = KERNELS[kernel](gb, radius=0.5)
    for r in (np.float32(0.5), np.float64(0.5), np.float16(0.5)):
        np.testing.assert_array_equal(KERNELS[kernel](gb, radius=r), ref)
    assert type(HBAOPlusParams(radius=np.float32(0.5)).radius) is float


def test_gtao_sample_distribution_power_is_bounded():
    with pytest.raises(ValueError, match=r"sample_distribution_power must be in \(0, 4\]"):
        gtao(_plane(), sample_distribution_power=MAX_SAMPLE_DISTRIBUTION_POWER * 1.5)
    # at the bound an open plane is still open in float32, as in float64 and the specification
    occ = gtao(_plane(), sample_distribution_power=MAX_SAMPLE_DISTRIBUTION_POWER).occlusion
    assert occ.max() < 1e-3


def test_numpy_scalars_in_parameter_tables_are_the_python_numbers_they_hold():
    # once: explain(..., hbao_plus_params={"radius": np.float32(0.5)}) was refused as not float
    from ssao_ref.pipeline.graph import make_params

    p = make_params(HBAOPlusParams, {"radius": np.float32(0.5), "steps": np.int64(3),
                                     "jitter": np.bool_(False)}, "effects.hbao_plus")
    assert (type(p.radius), type(p.steps), type(p.jitter)) == (float, int, bool)
    assert p == HBAOPlusParams(radius=0.5, steps=3, jitter=False)
    for bad, match in (({"radius": True}, "radius must be float"),
                       ({"steps": 2.0}, "steps must be int"),
                       ({"jitter": 1}, "jitter must be bool")):
        with pytest.raises(ValueError, match=match):
            make_params(HBAOPlusParams, bad, "effects.hbao_plus")


def test_explain_and_the_comparisons_refuse_malformed_arguments_with_their_names():
    from ssao_ref import compare, explain
    from ssao_ref.oracle.metrics import compare_bent_normals

    gb = _plane()
    with pytest.raises(ValueError, match="effects must be names of"):
        explain(gb, x=3, y=3, effects=None)  # once a TypeError from iterating None
    e = explain(gb, x=3, y=3, effects=("hbao_plus",), hbao_plus_params={"radius": np.float32(.5)})
    assert e.to_dict()["x"] == 3
    field = np.zeros((24, 32, 3))
    field[..., 2] = 1.0
    for fn, a in ((compare_bent_normals, field), (compare, np.zeros((24, 32)))):
        with pytest.raises(ValueError, match="camera must be a ssao_ref.Camera, got str"):
            fn(a, a, camera="cam")  # once an AttributeError
        depth = np.full((24, 32), 3.0)
        depth[2, 5] = -1.0  # once counted as covered
        with pytest.raises(ValueError, match=r"1 value\(s\) are <= 0, the first is -1 at "
                                             r"\[y=2, x=5\]"):
            fn(a, a, depth=depth)


@pytest.mark.parametrize("kernel", ["hbao", "gtao"])
def test_only_the_normals_of_the_pixels_computed_are_checked(kernel):
    # a pixel mask computes some pixels only: a bad normal elsewhere is never read
    fn = {"hbao": hbao, "gtao": lambda gb, **kw: gtao(gb, **kw).occlusion}[kernel]
    bad = _with_normal(_plane(), 12, 16, (0.0, 0.0, 0.0))
    mask = np.zeros(bad.shape, bool)
    mask[3:6, 3:6] = True
    assert np.isfinite(fn(bad, pixels=mask)).all()
    mask[12, 16] = True
    with pytest.raises(ValueError, match="not a unit vector at 1 covered pixel"):
        fn(bad, pixels=mask)


@pytest.mark.parametrize("kernel, radius", [("hbao", 1e38), ("gtao", 1e100)])
def test_a_radius_whose_projection_overflows_float32_is_refused(kernel, radius):
    # (R f / z for HBAO, R / z for GTAO's height field, in the G-buffer's float32)
    with pytest.raises(ValueError, match=r"overflows float32|more pixels than float32 holds"):
        KERNELS[kernel](_plane(), radius=radius)
    # a float64 G-buffer holds it (a plane facing the camera: open, up to GTAO's 4-slice
    # harmonic off the view axis)
    assert np.all(KERNELS[kernel](_plane(np.float64), radius=radius) < 1e-3)


@pytest.mark.parametrize("sigma", [1e-200, 0.0])
def test_a_spatial_sigma_whose_square_underflows_is_refused_by_every_filter(sigma):
    from ssao_ref import BlurParams, bilateral, cross_bilateral, joint_bilateral_upsample

    img, depth = np.zeros((6, 6)), np.ones((6, 6))
    calls = [lambda: bilateral(img, radius=1, sigma_spatial=sigma, sigma_range=0.1),
             lambda: cross_bilateral(img, depth, radius=1, sigma_spatial=sigma,
                                     depth_threshold=0.05),
             lambda: cross_bilateral(img, depth, radius=1, sigma_spatial=sigma,
                                     depth_threshold=0.05, separable=True),
             lambda: joint_bilateral_upsample(img[:3, :3], depth[:3, :3], depth,
                                              sigma_spatial=sigma, depth_threshold=0.05),
             lambda: BlurParams(sigma_spatial=sigma)]
    for call in calls:
        with pytest.raises(ValueError, match="sigma_spatial must be"):
            call()


def test_a_boolean_depth_buffer_is_refused():
    with pytest.raises(ValueError, match="depth must be a real numeric array, got dtype bool"):
        gbuffer_from_depth(np.ones((24, 32), bool), Camera(32, 24))


def test_a_clamped_radius_may_project_beyond_float32():
    # max_radius_px keeps the projection finite: the answer of any radius that large
    gb = _plane()
    np.testing.assert_array_equal(hbao(gb, radius=1e38, max_radius_px=6.0),
                                  hbao(gb, radius=1e30, max_radius_px=6.0))
