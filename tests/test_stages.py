"""The built-in stages (ssao_ref.pipeline.stages): contracts, typed outputs, one crop of the guard band."""

import dataclasses

import numpy as np
import pytest

import ssao_ref
from ssao_ref import BlurParams, Camera, builtin_scene, cross_bilateral, render
from ssao_ref.pipeline.graph import StageContext, make_params
from ssao_ref.pipeline.stages import PIPELINE, GBufferOut, OcclusionOut, ReferenceOut


def _tilted_depth(camera: Camera) -> np.ndarray:
    """Two tilted planes with a ~10% depth step between the halves, empty in one corner."""
    d = camera.pixel_directions_eye()
    left = -2.0 / (d @ np.array([0.1, 0.05, 1.0]))
    right = -2.4 / (d @ np.array([-0.08, 0.1, 1.0]))
    depth = np.where(np.arange(camera.shape[1])[None, :] < camera.shape[1] // 2, left, right)
    depth = depth.astype(np.float32)
    depth[:3, :5] = np.inf
    return depth


def test_every_stage_declares_params_needs_and_outputs():
    assert set(PIPELINE.stages) >= {"gbuffer", "reference", "hbao", "blur"}
    for name, stage in PIPELINE.stages.items():
        assert dataclasses.is_dataclass(stage.params)
        stage.params()  # every field has a default
        assert set(stage.needs(stage.params())) <= set(PIPELINE.stages), name
    assert PIPELINE.stages["blur"].needs(BlurParams()) == {"hbao": {}, "gbuffer": {}}
    assert PIPELINE.stages["hbao"].needs(ssao_ref.HBAOParams(layer=2)) == {"gbuffer": {"layers": 3}}
    assert PIPELINE.stages["blur"].output_names == ("blurred_occlusion",)


def test_blur_params_resolve_and_refuse_from_the_scene_table():
    p = make_params(BlurParams, {"radius": 3, "depth_threshold": 0.1}, "effects.blur")
    assert p.radius == 3 and p.resolved_depth_threshold == 0.1
    assert BlurParams().resolved_depth_threshold == 0.05
    assert BlurParams(range="gaussian", sigma_range=0.1).resolved_depth_threshold is None
    with pytest.raises(ValueError, match="effects.blur: sigma_range is required"):
        make_params(BlurParams, {"range": "gaussian"}, "effects.blur")
    with pytest.raises(ValueError, match="effects.blur.radius must be int"):
        make_params(BlurParams, {"radius": 2.5}, "effects.blur")
    # refused when the scene is read, with the filter's own limit, not first at render time
    with pytest.raises(ValueError, match="effects.blur: radius must be <= 1024"):
        make_params(BlurParams, {"radius": 2000}, "effects.blur")


@pytest.mark.parametrize("guard_band", [0, 4])
def test_blur_stage_filters_the_whole_frame_guided_by_the_layer_of_its_occlusion(guard_band):
    camera = Camera(40, 30, fov_y_deg=50.0).with_guard_band(guard_band)
    depth = _tilted_depth(camera)
    gbuffer = ssao_ref.gbuffer_from_depth(depth, camera)
    occ = np.random.default_rng(14).random(camera.shape).astype(np.float32)
    occ[~np.isfinite(depth)] = 0.0
    params = BlurParams(radius=3, sigma_spatial=1.5)
    ctx = StageContext(scene=None, params=params,
                       inputs={"hbao": OcclusionOut(occ, layer=0), "gbuffer": GBufferOut(gbuffer)})
    out = PIPELINE.stages["blur"].run(ctx)
    assert isinstance(out, OcclusionOut) and out.layer == 0
    expected = cross_bilateral(occ, depth, radius=3, sigma_spatial=1.5, depth_threshold=0.05,
                               separable=True)
    assert out.occlusion.shape == camera.shape and out.occlusion.dtype == np.float32
    np.testing.assert_array_equal(out.occlusion, expected)


@pytest.mark.parametrize("guard_band", [0, 4])
def test_blur_stage_through_render_is_the_filter_of_the_full_frame_cropped(guard_band):
    scene = builtin_scene("corner")
    result = render(scene, effects={"gbuffer": {"guard_band": guard_band},
                                    "blur": {"radius": 4, "sigma_spatial": 2.0}})
    assert result.stages_run[-1] == "blur"
    assert {"gbuffer", "hbao"} <= set(result.stages_run)
    out, hb = result["blurred_occlusion"], result["hbao_occlusion"]
    assert out.shape == hb.shape == scene.camera.shape and out.dtype == hb.dtype
    gb = result.gbuffer
    assert gb.camera.guard_band == guard_band
    expected = cross_bilateral(ssao_ref.hbao(gb), gb.depth[0], radius=4, sigma_spatial=2.0,
                               depth_threshold=0.05, separable=True)[gb.camera.inner]
    np.testing.assert_array_equal(out, expected)


def test_typed_outputs_are_in_result_values_on_the_full_frame():
    scene = builtin_scene("corner").with_size(32, 24)
    result = render(scene, effects={"gbuffer": {"guard_band": 3}, "hbao": None,
                                    "reference": {"samples": 8}})
    assert isinstance(result.values["gbuffer"], GBufferOut)
    assert isinstance(result.values["reference"], ReferenceOut)
    hb = result.values["hbao"]
    assert isinstance(hb, OcclusionOut) and hb.layer == 0
    full = (24 + 6, 32 + 6)
    assert hb.occlusion.shape == full and result.values["reference"].reference.occlusion.shape == full
    # render cut the same inner view from each (the one crop)
    rows, cols = result.gbuffer.camera.inner
    np.testing.assert_array_equal(result["hbao_occlusion"], hb.occlusion[rows, cols])
    np.testing.assert_array_equal(result["reference_samples"],
                                  result.values["reference"].reference.samples[rows, cols])
    np.testing.assert_array_equal(result["normal"], result.gbuffer.normal[:, rows, cols, :])
    assert result["hbao_occlusion"].flags.c_contiguous


def test_report_lists_each_stage_once_upstream_first():
    result = render(builtin_scene("corner").with_size(16, 12), effects=["blur", "reference"])
    names = result.stages_run
    assert sorted(names) == sorted(set(names)) == ["blur", "gbuffer", "hbao", "reference"]
    assert names.index("gbuffer") < names.index("hbao") < names.index("blur")


def test_compare_stage_judges_every_occlusion_output_and_reports_the_figures():
    from ssao_ref import compare
    from ssao_ref.pipeline.stages import CompareOut

    scene = builtin_scene("default").with_size(48, 36)
    result = render(scene, effects=["hbao", "blur", "dual_resolution", "compare"])
    assert result.stages_run[-1] == "compare"  # it sees every output, so it runs last
    out = result.values["compare"]
    assert isinstance(out, CompareOut)
    assert sorted(out.comparisons) == ["blur", "dual_resolution", "hbao"]
    # the same figures as comparing by hand on the view
    gb = result.gbuffer
    by_hand = compare(result["hbao_occlusion"], result["reference_occlusion"],
                      reference_stderr=result["reference_stderr"], depth=gb.depth[0],
                      normal=gb.normal[0], candidate_is="occlusion", camera=gb.camera)
    assert out.comparisons["hbao"].rmse == pytest.approx(by_hand.rmse, rel=1e-12)
    details = result.report[-1].details
    assert details["hbao"]["rmse"] == pytest.approx(by_hand.rmse, rel=1e-12)


def test_a_dependency_takes_its_parameters_from_the_scenes_table():
    scene = builtin_scene("default").with_size(32, 24)
    assert scene.effects["reference"]["weighting"] == "uniform"
    # compare needs the reference; the scene's [effects.reference] table is used for it
    result = render(scene, effects=["hbao", "compare"])
    ref = result.report[result.stages_run.index("reference")]
    assert ref.params["weighting"] == "uniform" and ref.params["radius"] == 0.5
    # a table given in the call wins over the scene's
    result = render(scene, effects={"compare": None, "hbao": None, "reference": {"samples": 8}})
    ref = result.report[result.stages_run.index("reference")]
    assert ref.params["samples"] == 8 and ref.params["weighting"] == "cosine"


def test_a_stage_may_not_need_one_that_runs_last():
    from ssao_ref import Stage
    from ssao_ref.pipeline.graph import Output

    @dataclasses.dataclass(frozen=True)
    class _P:
        pass

    bad = Stage("after_compare", _P, lambda ctx: None, needs=lambda p: {"compare": {}},
                outputs=(Output("after_compare_x", lambda o: o, frame="view"),))
    with pytest.raises(ValueError, match="sees every output and runs last"):
        PIPELINE.with_stages(bad).render(builtin_scene("corner").with_size(8, 6),
                                         effects=["after_compare"])


def test_gtao_and_hbao_plus_stages_are_their_kernels_on_the_frame_cropped_once():
    """[effects.gtao] / [effects.hbao_plus]: the kernel on the guard-banded G-buffer, its
    occlusion and bent normal cropped to the view; the limit and the spread take the method's
    fields; a bad field is refused naming the table."""
    scene = builtin_scene("corner").with_size(32, 24)
    effects = {"gbuffer": {"guard_band": 4}, "gtao": {"radius": 0.3, "slices": 2},
               "hbao_plus": {"radius": 0.3}, "gtao_spread": {"radius": 0.3, "seeds": 2}}
    r = render(scene, effects=effects)
    gb = r.values["gbuffer"].gbuffer
    rows, cols = gb.camera.inner
    g = ssao_ref.gtao(gb, radius=0.3, slices=2)
    np.testing.assert_array_equal(r["gtao_occlusion"], g.occlusion[rows, cols])
    np.testing.assert_array_equal(r["gtao_bent_normal"], g.bent_normal[rows, cols])
    assert r["gtao_bent_normal"].shape == (24, 32, 3)
    np.testing.assert_array_equal(r["hbao_plus_occlusion"],
                                  ssao_ref.hbao_plus(gb, radius=0.3)[rows, cols])
    spread = r.values["gtao_spread"].spread
    assert spread.method == "gtao" and spread.params.slices == 4 and spread.seeds == 2
    assert r["gtao_spread_samples"].shape == (2, 24, 32)
    with pytest.raises(ValueError, match="effects.gtao"):
        render(scene, effects={"gtao": {"slices": 0}})
    with pytest.raises(ValueError, match="directions"):
        render(scene, effects={"gtao_limit": {"directions": 4}})


def test_compare_stage_judges_bent_normals_in_degrees_when_the_reference_traced_them():
    scene = builtin_scene("corner").with_size(32, 24)
    ref = {"samples": 32, "radius": 0.5, "weighting": "cosine", "bent_normal": True}
    r = render(scene, effects={"gtao": {}, "reference": ref, "compare": {}})
    out = r.values["compare"]
    assert set(out.bent_normals) == {"gtao"}
    details = next(s for s in r.report if s.name == "compare").details
    assert details["gtao_bent_normal"] == out.bent_normals["gtao"].to_dict()
    assert r["reference_bent_normal"].shape == (24, 32, 3)
    # without bent normals in the reference: occlusion only, and no bent-normal arrays
    r2 = render(scene, effects={"gtao": {}, "reference": {"samples": 8}, "compare": {}})
    assert r2.values["compare"].bent_normals == {} and "reference_bent_normal" not in r2.arrays


def test_an_effects_output_does_not_depend_on_which_other_effects_were_asked_for():
    # multilayer widens the rasterization by its guard band (32 px); HBAO, the blur, GTAO and
    # dual resolution still compute on the frames they asked for (the central part, bit for
    # bit what rasterizing those alone gives), so their outputs are the same with it or
    # without, and multilayer and dual resolution render together
    scene = builtin_scene("default").with_size(64, 48)
    small = {"steps": 4, "directions": 4}
    tables = {"hbao": {"hbao": small}, "blur": {"hbao": small, "blur": {}},
              "gtao": {"gtao": {"steps": 4}}, "dual_resolution": {"dual_resolution": small},
              "multilayer": {"multilayer": small}}
    alone = {name: render(scene, effects=t) for name, t in tables.items()}
    both = render(scene, effects={"hbao": small, "blur": {}, "gtao": {"steps": 4},
                                  "dual_resolution": small, "multilayer": small})
    assert both.gbuffer.camera.guard_band == 32
    for name, key in (("hbao", "hbao_occlusion"), ("blur", "blurred_occlusion"),
                      ("gtao", "gtao_occlusion"), ("dual_resolution", "dual_resolution_occlusion"),
                      ("multilayer", "multilayer_occlusion")):
        np.testing.assert_array_equal(both[key], alone[name][key], err_msg=name)


def test_the_gbuffer_tables_own_guard_band_is_what_the_other_effects_compute_on():
    # [effects.gbuffer] guard_band = 6: HBAO samples into it (the view's border differs from
    # HBAO without one), also when multilayer widens the rasterization further
    scene = builtin_scene("default").with_size(64, 48)
    with_band = render(scene, effects={"gbuffer": {"guard_band": 6}, "hbao": {}})
    widened = render(scene, effects={"gbuffer": {"guard_band": 6}, "hbao": {},
                                     "multilayer": {"steps": 4}})
    plain = render(scene, effects={"hbao": {}})
    np.testing.assert_array_equal(widened["hbao_occlusion"], with_band["hbao_occlusion"])
    assert not np.array_equal(with_band["hbao_occlusion"], plain["hbao_occlusion"])
    gb = widened.values["gbuffer"]
    assert gb.gbuffer.camera.guard_band == 32 and gb.for_band().camera.guard_band == 6
    assert gb.for_band().camera == scene.camera.with_guard_band(6)
    with pytest.raises(ValueError, match="effects_guard_band"):
        render(scene, effects={"gbuffer": {"guard_band": 2, "effects_guard_band": 4}})
