"""Dual-resolution SSAO (ssao_ref.methods.dual_resolution): the lecture's endpoints, the recompute rule,
odd sizes, the stage."""

import dataclasses

import numpy as np
import pytest
from scipy import ndimage

import ssao_ref
from ssao_ref import Camera, builtin_scene, hbao, joint_bilateral_upsample, rasterize, render
from ssao_ref.methods.bilateral import DEFAULT_DEPTH_THRESHOLD
from ssao_ref.methods.dual_resolution import DualResolutionParams, dual_resolution_ao
from ssao_ref.raster.rasterizer import eye_space_mesh

HBAO = {"radius": 0.6, "directions": 4, "steps": 6, "seed": 3}


@pytest.fixture(scope="module", params=[(64, 48), (63, 47)], ids=["even", "odd"])
def scene(request):
    return builtin_scene("default").with_size(*request.param)


def test_camera_downsampled_has_twice_the_pixel_size_on_the_same_axis():
    cam = Camera(64, 48, fov_y_deg=55.0)
    half = cam.downsampled(2)
    assert half.shape == (24, 32)
    assert half.pixel_size == pytest.approx(2 * cam.pixel_size, rel=1e-14)
    # even sides: each half-resolution ray is the mean of its 2 x 2 full-resolution rays
    d = cam.pixel_directions_eye()
    mean = 0.25 * (d[0::2, 0::2] + d[1::2, 0::2] + d[0::2, 1::2] + d[1::2, 1::2])
    np.testing.assert_allclose(half.pixel_directions_eye(), mean, rtol=0, atol=1e-14)
    # odd sides: one more pixel, the frame wider by half a full pixel on each side
    odd = Camera(5, 3, fov_y_deg=40.0).downsampled(2)
    assert odd.shape == (2, 3)
    assert odd.pixel_size == pytest.approx(2 * Camera(5, 3, fov_y_deg=40.0).pixel_size, rel=1e-14)
    with pytest.raises(ValueError, match="without a guard band"):
        cam.with_guard_band(2).downsampled(2)


def test_upsampling_about_the_centre_maps_odd_sides_geometrically():
    # W = 5 full pixels at -2s..2s, w = 3 half pixels at -2s, 0, 2s: with a window of one
    # pixel the upsampler returns the nearest half pixel, ties (x = 1 at -s) rounding up
    low = np.array([[0.0, 1.0, 2.0]], np.float32)
    out = joint_bilateral_upsample(low, np.ones((1, 3)), np.ones((1, 5)), radius=0,
                                   depth_threshold=0.1, scale=0.5)
    np.testing.assert_array_equal(out[0], [0, 1, 1, 2, 2])
    # the frame-aligned default maps x = 1 to 0.4 instead (a stretch of the frame)
    out = joint_bilateral_upsample(low, np.ones((1, 3)), np.ones((1, 5)), radius=0,
                                   depth_threshold=0.1)
    np.testing.assert_array_equal(out[0], [0, 0, 1, 2, 2])


@pytest.mark.parametrize("layers, guard_band", [(1, 0), (2, 3)])
def test_an_eye_space_mesh_gives_bitwise_the_result_of_the_mesh(scene, layers, guard_band):
    # both rasterizations from the caller's eye-space mesh (the one its full-resolution
    # G-buffer came from), or from one made here, or each from the mesh: the same bits
    kw = dict(HBAO, threshold=0.1, layers=layers, guard_band=guard_band)
    full_cam = scene.camera.with_guard_band(2 * guard_band)
    posed = eye_space_mesh(scene.mesh, scene.camera)
    gb = rasterize(posed, full_cam, layers=layers)
    plain = dual_resolution_ao(scene.mesh, scene.camera,
                               gbuffer=rasterize(scene.mesh, full_cam, layers=layers), **kw)
    runs = [dual_resolution_ao(posed, scene.camera, gbuffer=gb, **kw),
            dual_resolution_ao(posed, scene.camera, **kw),
            dual_resolution_ao(scene.mesh, scene.camera, **kw)]
    for run in runs:
        for name in ("occlusion", "recomputed", "half_occlusion", "upsampled", "spread"):
            np.testing.assert_array_equal(getattr(run, name), getattr(plain, name), err_msg=name)
    assert runs[0].seconds["eye_space"] == runs[0].seconds["raster_full"] == 0.0
    assert runs[2].seconds["eye_space"] > 0.0
    moved = dataclasses.replace(scene.camera, eye=(0.0, 5.0, 5.0))
    with pytest.raises(ValueError, match="another camera pose"):
        dual_resolution_ao(posed, moved, **kw)


def test_threshold_0_is_full_resolution_hbao(scene):
    dual = dual_resolution_ao(scene.mesh, scene.camera, threshold=0.0, **HBAO)
    full = hbao(rasterize(scene.mesh, scene.camera), **HBAO)
    covered = np.isfinite(rasterize(scene.mesh, scene.camera).depth[0])
    np.testing.assert_array_equal(dual.recomputed, covered)
    assert dual.fraction_recomputed == 1.0
    np.testing.assert_allclose(dual.occlusion, full, rtol=0, atol=1e-5)


def test_threshold_1_is_the_upsampled_half_resolution_ao(scene):
    dual = dual_resolution_ao(scene.mesh, scene.camera, threshold=1.0, **HBAO)
    assert not dual.recomputed.any() and dual.fraction_recomputed == 0.0
    half_gb = rasterize(scene.mesh, scene.camera.downsampled(2))
    half = hbao(half_gb, **HBAO)
    np.testing.assert_array_equal(dual.half_occlusion, half)
    full_depth = rasterize(scene.mesh, scene.camera).depth[0]
    expected = joint_bilateral_upsample(half, half_gb.depth[0], full_depth, radius=1,
                                        sigma_spatial=0.5, depth_threshold=DEFAULT_DEPTH_THRESHOLD,
                                        scale=0.5)
    np.testing.assert_array_equal(dual.occlusion, expected)
    assert dual.occlusion.shape == scene.camera.shape
    assert dual.half_occlusion.shape == (-(-scene.camera.height // 2), -(-scene.camera.width // 2))


@pytest.mark.parametrize("kernel", [3, 5])
def test_pixels_are_recomputed_where_their_half_resolution_window_spreads(scene, kernel):
    t = 0.1
    dual = dual_resolution_ao(scene.mesh, scene.camera, threshold=t, kernel=kernel, **HBAO)
    half = dual.half_occlusion
    # the spread by brute force: max - min over the clamped kernel x kernel window
    h, w = half.shape
    pad = np.pad(half, kernel // 2, mode="edge")
    windows = np.stack([pad[dy:dy + h, dx:dx + w] for dy in range(kernel) for dx in range(kernel)])
    np.testing.assert_array_equal(dual.spread, windows.max(0) - windows.min(0))
    # the separable filters of the slides (scipy's, an independent implementation)
    hi = ndimage.maximum_filter1d(ndimage.maximum_filter1d(half, kernel, axis=0, mode="nearest"),
                                  kernel, axis=1, mode="nearest")
    lo = ndimage.minimum_filter1d(ndimage.minimum_filter1d(half, kernel, axis=0, mode="nearest"),
                                  kernel, axis=1, mode="nearest")
    np.testing.assert_array_equal(dual.spread, hi - lo)
    H, W = scene.camera.shape
    iy = np.floor((np.arange(H) + 0.5 - H / 2) / 2 + h / 2).astype(int)
    ix = np.floor((np.arange(W) + 0.5 - W / 2) / 2 + w / 2).astype(int)
    expected = (dual.spread > t)[iy[:, None], ix[None, :]] & dual.covered
    np.testing.assert_array_equal(dual.recomputed, expected)
    assert 0 < dual.fraction_recomputed < 1
    full = hbao(rasterize(scene.mesh, scene.camera), **HBAO)
    r = dual.recomputed
    np.testing.assert_array_equal(dual.occlusion[r], full[r])
    np.testing.assert_array_equal(dual.occlusion[~r], dual.upsampled[~r])
    assert (dual.occlusion[~dual.covered] == 0).all()


def test_a_higher_threshold_never_recomputes_more():
    scene = builtin_scene("stairs").with_size(80, 60)
    prev = None
    for t in (0.0, 0.05, 0.1, 0.2, 1.0):
        r = dual_resolution_ao(scene.mesh, scene.camera, threshold=t, **HBAO).recomputed
        if prev is not None:
            assert not (r & ~prev).any(), t
        prev = r


def test_guard_band_endpoint_is_guard_banded_full_resolution_hbao():
    scene = builtin_scene("corner").with_size(40, 30)
    b = 3
    dual = dual_resolution_ao(scene.mesh, scene.camera, threshold=0.0, guard_band=b, **HBAO)
    cam = scene.camera.with_guard_band(2 * b)
    # the radius is clamped to the guard band (2b full-resolution pixels)
    full = hbao(rasterize(scene.mesh, cam), max_radius_px=2.0 * b, **HBAO)[cam.inner]
    np.testing.assert_allclose(dual.occlusion, full, rtol=0, atol=1e-5)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"threshold": 1.5}, "threshold must be in"),
        ({"threshold": -0.1}, "threshold"),
        ({"kernel": 4}, "kernel must be 3 or 5"),
        ({"layers": 0}, "layers"),
        ({"guard_band": -1}, "guard_band"),
        ({"radious": 1.0}, "unknown HBAO parameter 'radious'"),
        ({"layer": 1}, "layer is set by dual_resolution_ao"),
        ({"radius": -1.0}, "radius"),
    ],
)
def test_dual_resolution_refuses_bad_arguments(kwargs, match):
    scene = builtin_scene("corner").with_size(16, 12)
    with pytest.raises(ValueError, match=match):
        dual_resolution_ao(scene.mesh, scene.camera, **kwargs)


def test_dual_resolution_refuses_a_guard_banded_camera_or_a_foreign_gbuffer():
    scene = builtin_scene("corner").with_size(16, 12)
    with pytest.raises(ValueError, match="no guard band"):
        dual_resolution_ao(scene.mesh, scene.camera.with_guard_band(2))
    other = rasterize(scene.mesh, scene.camera.with_guard_band(1))
    with pytest.raises(ValueError, match="gbuffer must be rasterized with"):
        dual_resolution_ao(scene.mesh, scene.camera, gbuffer=other)


def test_params_take_hbaos_defaults_and_checks():
    p = DualResolutionParams()
    assert (p.threshold, p.kernel, p.layers, p.guard_band) == (0.1, 3, 1, 0)
    assert p.radius == ssao_ref.HBAOParams().radius and p.steps == ssao_ref.HBAOParams().steps
    with pytest.raises(ValueError, match="kernel"):
        DualResolutionParams(kernel=7)
    with pytest.raises(ValueError, match="directions"):
        DualResolutionParams(directions=0)


def test_dual_resolution_stage_shares_the_gbuffer_and_reports_its_steps():
    scene = builtin_scene("default").with_size(48, 36)
    result = render(scene, effects={"dual_resolution": dict(HBAO, threshold=0.1), "hbao": HBAO})
    assert result.stages_run.count("gbuffer") == 1
    direct = dual_resolution_ao(scene.mesh, scene.camera, threshold=0.1, **HBAO)
    np.testing.assert_array_equal(result["dual_resolution_occlusion"], direct.occlusion)
    np.testing.assert_array_equal(result["dual_resolution_recomputed"], direct.recomputed)
    run = result.report[result.stages_run.index("dual_resolution")]
    assert run.details["fraction_recomputed"] == direct.fraction_recomputed
    assert set(run.details["seconds"]) == {"eye_space", "raster_half", "hbao_half", "spread",
                                           "raster_full", "upsample", "hbao_full"}
    # it reuses the G-buffer stage's eye-space set-up
    assert run.details["seconds"]["eye_space"] == 0.0
    # the guard band it asks of the G-buffer stage is twice its own (full-resolution pixels)
    banded = render(scene, effects={"dual_resolution": {"guard_band": 2}})
    assert banded.gbuffer.camera.guard_band == 4
    assert banded["dual_resolution_occlusion"].shape == scene.camera.shape
    # a wider G-buffer (for another effect, or its own table) gives it the central part it
    # asked for: the same bits as rasterizing that alone
    wider = render(scene, effects={"dual_resolution": {"guard_band": 2}, "gbuffer": {"guard_band": 6}})
    assert wider.gbuffer.camera.guard_band == 6
    np.testing.assert_array_equal(wider["dual_resolution_occlusion"],
                                  banded["dual_resolution_occlusion"])
