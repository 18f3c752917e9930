"""The AO invariants of ssao_ref.testing.invariants: they pass on this project's HBAO and each
one catches the fault it is for."""

import numpy as np
import pytest

import ssao_ref
from ssao_ref import hbao
from ssao_ref.testing import invariants as inv


def _hbao(gbuffer, radius, seed):
    return hbao(gbuffer, radius=radius, seed=seed, angle_bias_deg=0.0)


@pytest.fixture(scope="module")
def scene_gbuffer():
    scene = ssao_ref.builtin_scene("default").with_size(40, 30)
    return ssao_ref.rasterize(scene.mesh, scene.camera, layers=2)


def test_hbao_passes_every_ao_invariant(scene_gbuffer):
    inv.check_plane_unoccluded(_hbao, atol=1e-5)  # float32 HBAO: ~2e-6 on a tilted plane
    inv.check_scale_invariance(_hbao, scene_gbuffer, radius=0.4)
    inv.check_deterministic(_hbao, scene_gbuffer, radius=0.4, seed=7)
    inv.check_ao_range(_hbao(scene_gbuffer, 0.4, 0), scene_gbuffer.depth)


def test_multi_layer_hbao_never_occludes_less_with_more_layers(scene_gbuffer):
    def multi(gbuffer, radius, seed):
        return hbao(gbuffer, radius=radius, seed=seed, sample_layers=gbuffer.layers)

    inv.check_more_layers_more_occlusion(multi, scene_gbuffer, radius=0.4)


def test_check_plane_unoccluded_catches_a_kernel_that_occludes_a_plane():
    def biased(gbuffer, radius, seed):
        return np.where(np.isfinite(gbuffer.depth[0]), 0.01, 0.0)

    with pytest.raises(AssertionError, match="must be unoccluded: mean occlusion"):
        inv.check_plane_unoccluded(biased)


def test_check_scale_invariance_catches_an_absolute_radius(scene_gbuffer):
    def fixed_radius(gbuffer, radius, seed):  # ignores the radius it is given
        return hbao(gbuffer, radius=0.4, seed=seed)

    with pytest.raises(AssertionError, match="changed the occlusion by up to"):
        inv.check_scale_invariance(fixed_radius, scene_gbuffer, radius=0.4)


def test_check_deterministic_catches_unseeded_randomness(scene_gbuffer):
    rng = np.random.default_rng()

    def noisy(gbuffer, radius, seed):
        return hbao(gbuffer, radius=radius, seed=int(rng.integers(1 << 30)))

    with pytest.raises(AssertionError, match="differ at"):
        inv.check_deterministic(noisy, scene_gbuffer, radius=0.4)


def test_check_more_layers_more_occlusion_catches_a_drop(scene_gbuffer):
    def fewer(gbuffer, radius, seed):  # occludes less with each layer
        return np.where(np.isfinite(gbuffer.depth[0]), 0.5 ** gbuffer.layers, 0.0)

    with pytest.raises(AssertionError, match="2 layers occlude less than 1"):
        inv.check_more_layers_more_occlusion(fewer, scene_gbuffer, radius=0.4)


def test_check_ao_range_catches_out_of_range_and_background():
    depth = np.array([[1.0, np.inf]])
    with pytest.raises(AssertionError, match=r"in \[0, 1\]"):
        inv.check_ao_range(np.array([[1.5, 0.0]]), depth)
    with pytest.raises(AssertionError, match="0 on empty pixels"):
        inv.check_ao_range(np.array([[0.5, 0.2]]), depth)
    with pytest.raises(AssertionError, match="NaN"):
        inv.check_ao_range(np.array([[np.nan, 0.0]]), depth)


def test_plane_gbuffer_and_scaled_gbuffer_keep_the_gbuffer_conventions():
    for tilt in (0.0, 45.0, 70.0):
        gb = inv.plane_gbuffer(tilt)
        inv.check_gbuffer(gb)
        np.testing.assert_allclose(gb.normal[0][np.isfinite(gb.depth[0])],
                                   np.broadcast_to([0, np.sin(np.radians(tilt)), np.cos(np.radians(tilt))],
                                                   (int(np.isfinite(gb.depth[0]).sum()), 3)), atol=1e-4)
    gb = inv.plane_gbuffer(70.0)
    assert np.isinf(gb.depth).any()  # towards the horizon the rays miss the plane
    s = inv.scaled_gbuffer(gb, 4.0)
    inv.check_gbuffer(s)
    assert np.array_equal(s.depth, gb.depth * 4)
