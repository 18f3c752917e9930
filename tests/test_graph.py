"""The render graph runs what the asked-for effects need, each stage once, and nothing else."""

from dataclasses import dataclass

import numpy as np
import pytest

from ssao_ref import Pipeline, Stage, builtin_scene, render
from ssao_ref.pipeline.graph import Output
from ssao_ref.pipeline.stages import PIPELINE


@dataclass(frozen=True)
class _P:
    layers: int = 1


@dataclass(frozen=True)
class _Probe:
    layers: np.ndarray


@pytest.fixture
def counting():
    """The built-in pipeline plus two probe stages on top of gbuffer, every stage counted.

    Returns ``(pipeline, calls)``; ``calls[name]`` counts how often stage ``name`` ran. The
    built-in pipeline itself is not changed (a Pipeline is immutable)."""
    calls = {}

    def counted(stage):
        def run(ctx):
            calls[stage.name] = calls.get(stage.name, 0) + 1
            return stage.run(ctx)

        return Stage(stage.name, stage.params, run, stage.needs, stage.combine, stage.outputs, stage.doc)

    def probe_run(ctx):
        return _Probe(np.array(ctx.inputs["gbuffer"].gbuffer.layers))

    probes = [
        counted(
            Stage(
                name,
                _P,
                probe_run,
                needs=lambda p: {"gbuffer": {"layers": p.layers}},
                outputs=(Output(f"{name}_layers", lambda o: o.layers, frame="view"),),
            )
        )
        for name in ("probe_a", "probe_b")
    ]
    pipeline = PIPELINE.with_stages(counted(PIPELINE.stages["gbuffer"]), *probes)
    assert "probe_a" not in PIPELINE.stages
    return pipeline, calls


def test_render_runs_only_the_asked_for_stages(counting):
    pipeline, calls = counting
    scene = builtin_scene("corner").with_size(32, 24)
    result = pipeline.render(scene, effects=["gbuffer"])
    assert result.stages_run == ("gbuffer",)
    assert "probe_a" not in calls and "probe_b" not in calls
    assert calls["gbuffer"] == 1


def test_render_runs_a_shared_stage_once_with_merged_parameters(counting):
    pipeline, calls = counting
    scene = builtin_scene("corner").with_size(32, 24)
    result = pipeline.render(scene, effects={"probe_a": {"layers": 3}, "probe_b": {"layers": 2}})
    assert calls == {"gbuffer": 1, "probe_a": 1, "probe_b": 1}
    assert int(result["probe_a_layers"]) == int(result["probe_b_layers"]) == 3
    assert result.stages_run[0] == "gbuffer"
    # gbuffer takes the maximum of the layers its consumers asked for
    assert result.report[0].params == {"layers": 3, "guard_band": 0, "effects_guard_band": 0}
    assert result.gbuffer.layers == 3
    for run in result.report:
        assert run.seconds >= 0


def test_render_default_effects_are_the_scenes_own():
    scene = builtin_scene("colonnade").with_size(32, 24)
    result = render(scene)
    assert result.stages_run == ("gbuffer",)
    assert result.report[0].params["layers"] == 4
    assert result["depth"].shape == (4, 24, 32)
    assert set(result.arrays) >= {"depth", "position", "normal", "face"}


def test_render_guard_band_is_cropped_from_the_outputs():
    scene = builtin_scene("corner").with_size(32, 24)
    plain = render(scene, effects={"gbuffer": {"guard_band": 0}})
    guarded = render(scene, effects={"gbuffer": {"guard_band": 5}})
    assert guarded.gbuffer.depth.shape == (1, 34, 42)
    assert guarded["depth"].shape == (1, 24, 32)
    # the inner pixels are the same rays: same faces, depths to float32 rounding of the fov
    same = plain["face"] == guarded["face"]
    assert same.mean() > 0.995
    # both are float32 roundings of exact depths whose rays differ by ~1e-15: at most 1 ulp
    np.testing.assert_allclose(guarded["depth"][same], plain["depth"][same], rtol=2.0**-23, atol=0)


@pytest.mark.parametrize(
    "effects, match",
    [
        (["nope"], "unknown effect 'nope'"),
        ("gbuffer", "string"),
        ([], "empty"),
        ({"gbuffer": {"layers": -1}}, "layers"),
        ({"gbuffer": {"colour": 1}}, r"effects\.gbuffer\.colour: unknown key"),
    ],
)
def test_render_rejects_bad_effects(effects, match):
    with pytest.raises(ValueError, match=match):
        render(builtin_scene("corner").with_size(8, 8), effects=effects)


def test_result_report_is_json_ready():
    import json

    result = render(builtin_scene("corner").with_size(16, 12))
    report = result.report_dict()
    text = json.dumps(report, allow_nan=False)
    assert '"gbuffer"' in text and report["arrays"]["depth"]["shape"] == [1, 12, 16]
    with pytest.raises(KeyError, match="no output 'nope'"):
        result["nope"]


def test_builtin_stages_have_documented_names():
    for name, stage in PIPELINE.stages.items():
        assert stage.name == name and stage.doc


def test_render_default_scene_runs_only_what_hbao_needs():
    scene = builtin_scene("default").with_size(32, 24)
    assert set(scene.effects) >= {"reference", "hbao", "blur"}
    result = render(scene, effects=["hbao"])
    assert result.stages_run == ("gbuffer", "hbao")
    assert "reference_occlusion" not in result and "blurred_occlusion" not in result


def test_render_reference_and_blur_follow_the_layer_they_are_given():
    from ssao_ref import cross_bilateral

    scene = builtin_scene("colonnade").with_size(40, 30)
    result = render(scene, effects={"reference": {"layer": 1, "samples": 16}, "hbao": {"layer": 1}, "blur": None})
    assert result.gbuffer.layers >= 2
    gb = result.gbuffer
    assert (result["reference_samples"][np.isfinite(gb.depth[1])] > 0).all()
    blur = PIPELINE.stages["blur"].params()
    expected = cross_bilateral(result["hbao_occlusion"], gb.depth[1], **blur.filter_kwargs())
    np.testing.assert_array_equal(result["blurred_occlusion"], expected)


def test_render_refuses_what_is_not_a_scene():
    with pytest.raises(ValueError, match="scene must be a ssao_ref.Scene"):
        render(None)


def test_pipeline_refuses_an_output_name_another_stage_writes():
    with pytest.raises(ValueError, match="writes too"):
        PIPELINE.with_stages(Stage("copycat", _P, lambda ctx: None, outputs=(Output("depth", lambda o: o),)))


def test_pipeline_refuses_two_stages_of_one_name():
    stage = Stage("twin", _P, lambda ctx: None)
    with pytest.raises(ValueError, match="two stages are named 'twin'"):
        Pipeline([stage, stage])


def test_stage_refuses_parameters_that_are_not_a_dataclass():
    with pytest.raises(TypeError, match="params must be a dataclass"):
        Stage("bad", dict, lambda ctx: None)


def test_render_refuses_an_output_off_the_gbuffer_frame():
    wrong = Stage(
        "wrong", _P, lambda ctx: _Probe(np.zeros((3, 3))),
        needs=lambda p: {"gbuffer": {}},
        outputs=(Output("wrong_image", lambda o: o.layers),),
    )
    with pytest.raises(ValueError, match="not on the G-buffer's frame"):
        PIPELINE.with_stages(wrong).render(builtin_scene("corner").with_size(8, 6), effects=["wrong"])
