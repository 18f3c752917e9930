"""The multilayer effect (Bavoil and Sainz 2009, the lecture's "Multi-Layer" slides): enlarged
depth-peeled layers, the radius clamped to the guard band, every layer sampled, blurred, cropped."""

import numpy as np
import pytest

from ssao_ref import GBuffer, builtin_scene, compare, hbao, rasterize, reference_ao, render
from ssao_ref.pipeline.graph import make_params
from ssao_ref.pipeline.stages import MULTILAYER_GUARD_BAND, MultilayerParams

HB = {"radius": 0.5, "directions": 4, "steps": 6, "angle_bias_deg": 0.0}


def test_multilayer_params_resolve_band_and_clamp():
    p = MultilayerParams()
    assert (p.layers, p.guard_band, p.blur) == (3, None, True)
    assert p.band() == (MULTILAYER_GUARD_BAND, float(MULTILAYER_GUARD_BAND))
    assert MultilayerParams(max_radius_px=10.5).band() == (11, 10.5)  # the band covers the clamp
    assert MultilayerParams(guard_band=12).band() == (12, 12.0)
    assert MultilayerParams(guard_band=0).band() == (0, None)  # no band: no clamp either
    with pytest.raises(ValueError, match="layers"):
        MultilayerParams(layers=0)
    with pytest.raises(ValueError, match="guard_band"):
        make_params(MultilayerParams, {"guard_band": -2}, "effects.multilayer")
    with pytest.raises(ValueError, match=r"effects\.multilayer\.layer: unknown key"):
        make_params(MultilayerParams, {"layer": 1}, "effects.multilayer")


def test_multilayer_stage_is_hbao_of_every_layer_on_the_enlarged_frame_blurred_and_cropped():
    scene = builtin_scene("colonnade").with_size(64, 48)
    result = render(scene, effects={"multilayer": dict(HB, layers=3, guard_band=6, blur=False)})
    gb = result.gbuffer
    assert gb.layers >= 3 and gb.camera.guard_band == 6  # (the scene's own table asks for 4)
    expected = hbao(gb, sample_layers=3, max_radius_px=6.0, **HB)[gb.camera.inner]
    np.testing.assert_array_equal(result["multilayer_occlusion"], expected)
    assert result["multilayer_occlusion"].shape == scene.camera.shape
    blurred = render(scene, effects={"multilayer": dict(HB, layers=3, guard_band=6)})
    assert not np.array_equal(blurred["multilayer_occlusion"], expected)  # the blur ran


@pytest.mark.parametrize("name", ["cornell-box", "corner"])
def test_a_guard_band_of_at_least_the_clamp_makes_the_border_as_a_larger_render(name):
    # with b >= the clamp, no sample of a view pixel leaves the enlarged frame: the view of a
    # render with a wider band (b + 5, not a multiple of the 4x4 pattern) is the same
    scene = builtin_scene(name).with_size(64, 48)
    params = dict(HB, layers=2, max_radius_px=6.0, blur=False)
    a = render(scene, effects={"multilayer": dict(params, guard_band=6)})["multilayer_occlusion"]
    b = render(scene, effects={"multilayer": dict(params, guard_band=11)})["multilayer_occlusion"]
    # the two G-buffers' view pixels are the same rays (the enlarged fields of view agree to
    # ~1e-15 relative); on these scenes their depths agree bit for bit, so the views of the
    # two results must be equal exactly, the border included
    gb_a = render(scene, effects={"gbuffer": {"guard_band": 6, "layers": 2}})
    gb_b = render(scene, effects={"gbuffer": {"guard_band": 11, "layers": 2}})
    np.testing.assert_array_equal(gb_a["depth"], gb_b["depth"])
    border = np.zeros(scene.camera.shape, bool)
    border[:6], border[-6:], border[:, :6], border[:, -6:] = True, True, True, True
    assert (a[border] > 1e-3).sum() >= 20  # the border is occluded: the band matters there
    np.testing.assert_array_equal(a, b)


def test_without_a_guard_band_the_border_is_under_occluded():
    scene = builtin_scene("cornell-box").with_size(80, 60)  # its creases reach the border
    params = dict(HB, layers=1, max_radius_px=8.0, blur=False)
    none = render(scene, effects={"multilayer": dict(params, guard_band=0)})
    band = render(scene, effects={"multilayer": dict(params, guard_band=8)})
    border = np.zeros(scene.camera.shape, bool)
    border[:4], border[-4:], border[:, :4], border[:, -4:] = True, True, True, True
    covered = np.isfinite(none["depth"][0])
    o_none = none["multilayer_occlusion"][border & covered]
    o_band = band["multilayer_occlusion"][border & covered]
    # samples that leave the image are ignored without a band: never more occlusion, and less
    # on the whole (they would have found the walls and the floor beyond the frame)
    assert (o_none <= o_band + 1e-6).all()
    assert o_none.mean() < o_band.mean()
    assert (o_none < o_band - 1e-3).sum() >= 20


def test_more_layers_lower_the_error_where_thin_occluders_hide_geometry():
    # colonnade: pillars before a wall; the wall behind a pillar is missing from layer 0, and
    # a single-layer HBAO sees the pillar's depth as a solid column down to the wall
    scene = builtin_scene("colonnade").with_size(80, 60)
    gb = rasterize(scene.mesh, scene.camera, layers=3)
    ref = reference_ao(scene.mesh, gb, radius=0.5, weighting="uniform", falloff="quadratic",
                       samples=256, seed=5)
    one = hbao(gb, sample_layers=1, **HB)
    three = hbao(gb, sample_layers=3, **HB)
    # where the hidden geometry matters: pixels whose second layer lies within R behind
    with np.errstate(invalid="ignore"):  # inf - inf where both layers are empty
        hidden = np.isfinite(gb.depth[1]) & (gb.depth[1] - gb.depth[0] < 0.5)
    assert hidden.sum() > 100
    # the figures on those pixels (compare leaves out the others as if empty); the
    # reference's stderr (~0.01 per pixel at 256 rays) is far below the difference asserted
    ref_hidden = np.where(hidden, ref.occlusion, 0.0)
    depth_hidden = np.where(hidden, gb.depth[0], np.inf)
    e1 = compare(np.where(hidden, one, 0), ref_hidden, candidate_is="occlusion", depth=depth_hidden)
    e3 = compare(np.where(hidden, three, 0), ref_hidden, candidate_is="occlusion",
                 depth=depth_hidden)
    assert e3.mae < 0.9 * e1.mae, (e1.mae, e3.mae)


# ---------------------------------------------------------------------------- the exact choice
def _stacked(gb, copies: int) -> GBuffer:
    """``gb``'s first layer repeated ``copies`` times: every location's samples are equal."""
    def rep(a):
        return np.repeat(a[:1], copies, axis=0)
    return GBuffer(rep(gb.depth), rep(gb.position), rep(gb.normal), rep(gb.face), gb.camera)


@pytest.mark.parametrize("name", ["colonnade", "cornell-box", "grazing-floor"])
def test_equal_layers_give_plain_hbao_bit_for_bit(name):
    # with every layer a copy of the first, each location's candidates are equal: the best
    # choice is the plain update's, computed with the same operations (one state stays per
    # direction: equal new states are one, and a horizon stays only where no copy rises)
    scene = builtin_scene(name).with_size(64, 48)
    gb = _stacked(rasterize(scene.mesh, scene.camera, layers=1), 3)
    for kw in (dict(HB), dict(HB, attenuation=False, angle_bias_deg=30.0, steps=12)):
        plain = hbao(gb, sample_layers=1, **kw)
        for k in (2, 3):
            np.testing.assert_array_equal(hbao(gb, sample_layers=k, **kw), plain)


@pytest.mark.parametrize("name", ["default", "colonnade", "thin-rods", "stairs"])
def test_adding_a_layer_never_lowers_the_occlusion_exactly(name):
    # every choice open with K layers is open with K + 1, computed with the same operations,
    # and the kernel's result is the largest WAO over the choices: so, in floating point and
    # at any steps (beyond the brute force's reach), K + 1 layers give at least K's occlusion
    # at every pixel (the mean over directions and the clip are monotone too)
    scene = builtin_scene(name).with_size(64, 48)
    gb = rasterize(scene.mesh, scene.camera, layers=3)
    rises = 0
    for kw in (dict(radius=0.5, directions=8, steps=16, angle_bias_deg=0.0, max_radius_px=12.0),
               dict(radius=0.5, directions=4, steps=24, angle_bias_deg=10.0),
               dict(radius=1.0, directions=4, steps=12, attenuation=False)):
        o1, o2, o3 = (hbao(gb, sample_layers=k, **kw) for k in (1, 2, 3))
        assert (o2 >= o1).all() and (o3 >= o2).all()
        rises += int((o3 > o1).sum())
    assert rises > 0  # the layers matter on these scenes
