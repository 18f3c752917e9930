"""The render graph runs what the asked-for effects need, each stage once, and nothing else."""

from dataclasses import dataclass

import numpy as np
import pytest

import ssao_ref
from ssao_ref import Stage, builtin_scene, graph, register_stage, render


@dataclass(frozen=True)
class _P:
    layers: int = 1


@pytest.fixture
def counting_stages(monkeypatch):
    """Two probe stages on top of gbuffer; counts how often each stage runs."""
    registry = dict(graph._REGISTRY)
    monkeypatch.setattr(graph, "_REGISTRY", registry)
    calls = {}
    real = registry["gbuffer"]

    def counted(stage):
        def run(ctx):
            calls[stage.name] = calls.get(stage.name, 0) + 1
            return stage.run(ctx)

        return Stage(stage.name, stage.params, run, stage.needs, stage.combine, stage.outputs, stage.doc)

    register_stage(counted(real))

    def probe_run(ctx):
        gb = ctx.inputs["gbuffer"]["gbuffer"]
        return {f"{name}_layers": np.array(gb.layers) for name in ("probe_a", "probe_b")}

    for name, _layers in (("probe_a", 3), ("probe_b", 2)):
        register_stage(
            counted(
                Stage(
                    name,
                    _P,
                    probe_run,
                    needs=lambda p: {"gbuffer": {"layers": p.layers}},
                    outputs=(f"{name}_layers",),
                )
            )
        )
    return calls


def test_render_runs_only_the_asked_for_stages(counting_stages):
    scene = builtin_scene("corner").with_size(32, 24)
    result = render(scene, effects=["gbuffer"])
    assert result.stages_run == ("gbuffer",)
    assert "probe_a" not in counting_stages and "probe_b" not in counting_stages
    assert counting_stages["gbuffer"] == 1


def test_render_runs_a_shared_stage_once_with_merged_parameters(counting_stages):
    scene = builtin_scene("corner").with_size(32, 24)
    result = render(scene, effects={"probe_a": {"layers": 3}, "probe_b": {"layers": 2}})
    assert counting_stages == {"gbuffer": 1, "probe_a": 1, "probe_b": 1}
    assert result.stages_run[0] == "gbuffer"
    # gbuffer takes the maximum of the layers its consumers asked for
    assert result.report[0].params == {"layers": 3, "guard_band": 0}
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


def test_registered_stages_have_documented_names():
    assert "gbuffer" in ssao_ref.stages()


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
    blur = ssao_ref.stages()["blur"].params()
    expected = cross_bilateral(result["hbao_occlusion"], gb.depth[1], **blur.filter_kwargs())
    np.testing.assert_array_equal(result["blurred_occlusion"], expected)


def test_render_refuses_what_is_not_a_scene():
    with pytest.raises(ValueError, match="scene must be a ssao_ref.Scene"):
        render(None)


def test_register_stage_refuses_an_output_name_another_stage_writes(monkeypatch):
    monkeypatch.setattr(graph, "_REGISTRY", dict(graph._REGISTRY))
    with pytest.raises(ValueError, match="writes too"):
        register_stage(Stage("copycat", _P, lambda ctx: {}, outputs=("depth",)))
