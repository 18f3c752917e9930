"""The AO invariants of ssao_ref.testing.invariants: they pass on this project's HBAO and each
one catches the fault it is for."""

import warnings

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


@pytest.fixture(scope="module")
def oracle_gbuffer():
    scene = ssao_ref.builtin_scene("default")
    return ssao_ref.rasterize(scene.mesh, scene.camera.resized(64, 48))


def test_check_same_method_passes_each_method_of_this_project(oracle_gbuffer):
    from ssao_ref.methods.gtao import gtao
    from ssao_ref.methods.hbao_plus import hbao_plus

    inv.check_same_method(_hbao, oracle_gbuffer, radius=0.5, angle_bias_deg=0.0)
    inv.check_same_method(lambda gb, r, s: gtao(gb, radius=r, seed=s).occlusion, oracle_gbuffer,
                          method="gtao", radius=0.5)
    inv.check_same_method(lambda gb, r, s: hbao_plus(gb, radius=r, seed=s), oracle_gbuffer,
                          method="hbao_plus", radius=0.5)


# faults the necessary invariants let through (each passes the plane check, the scale check on
# a plane and the determinism check) and the same-method check catches
FAULTS = {
    "zeros": lambda gb, r, s: np.zeros(gb.shape),
    "radius ignored": lambda gb, r, s: hbao(gb, radius=0.35, seed=s, angle_bias_deg=0.0),
    "radius 10% off": lambda gb, r, s: hbao(gb, radius=0.9 * r, seed=s, angle_bias_deg=0.0),
    "half the steps": lambda gb, r, s: hbao(gb, radius=r, seed=s, steps=4, angle_bias_deg=0.0),
    "half the directions": lambda gb, r, s: hbao(gb, radius=r, seed=s, directions=4,
                                                 angle_bias_deg=0.0),
    "no attenuation": lambda gb, r, s: hbao(gb, radius=r, seed=s, attenuation=False,
                                            angle_bias_deg=0.0),
    "visibility": lambda gb, r, s: np.where(np.isfinite(gb.depth[0]),
                                            1.0 - _hbao(gb, r, s), 0.0),
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_check_same_method_catches_what_the_necessary_invariants_let_through(oracle_gbuffer, fault):
    kernel = FAULTS[fault]
    if fault != "visibility":  # (visibility fails the plane check already)
        inv.check_plane_unoccluded(kernel, atol=1e-5)
        inv.check_deterministic(kernel, inv.plane_gbuffer(30.0), radius=0.5)
    with pytest.raises(AssertionError, match="the kernel is NOT consistent with HBAO"), \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        inv.check_same_method(kernel, oracle_gbuffer, radius=0.5, angle_bias_deg=0.0)
    if fault == "visibility":  # named with its fix
        assert any("read as visibility" in str(w.message) for w in caught)


def test_the_checks_say_where_and_refuse_what_is_no_occlusion(scene_gbuffer):
    from ssao_ref.methods.gtao import gtao

    depth = np.full((3, 4), 2.0)
    occ = np.zeros((3, 4))
    occ[1, 2] = np.nan
    with pytest.raises(AssertionError, match=r"1 NaN value\(s\), the first at \(y=1, x=2\)"):
        inv.check_ao_range(occ, depth)
    occ[1, 2] = 1.5
    with pytest.raises(AssertionError, match=r"the first 1\.5 at \(y=1, x=2\)"):
        inv.check_ao_range(occ, depth)
    with pytest.raises(ValueError, match="a GBuffer\\? pass gbuffer.depth"):
        inv.check_ao_range(np.zeros(scene_gbuffer.shape), scene_gbuffer)
    with pytest.raises(ValueError, match=r"returned a GTAOResult.*return its \.occlusion"):
        inv.check_deterministic(lambda gb, r, s: gtao(gb, radius=r, seed=s), scene_gbuffer,
                                radius=0.4)
    with pytest.raises(ValueError, match="at least 2 depth-peeled layers"):
        inv.check_more_layers_more_occlusion(_hbao, inv.plane_gbuffer(0.0), radius=0.4)
    with pytest.raises(ValueError, match=r"tilt_deg must be a number in \(-90, 90\)"):
        inv.plane_gbuffer(90.0)

    def nan_at_scale(gbuffer, radius, seed):  # NaN once the scene is scaled
        out = _hbao(gbuffer, radius, seed)
        if radius > 1.0:
            out[np.isfinite(gbuffer.depth[0])] = np.nan
        return out

    with pytest.raises(AssertionError, match=r"at scale 4\.0 has \d+ NaN value\(s\)"):
        inv.check_scale_invariance(nan_at_scale, scene_gbuffer, radius=0.4)


def test_check_gbuffer_names_the_pixel_and_takes_a_position_tolerance():
    gb = inv.plane_gbuffer(30.0)
    pos = gb.position.copy()
    covered = np.isfinite(gb.depth)
    k, y, x = np.argwhere(covered)[5]
    pos[k, y, x] *= 1.0 + 2e-6  # a float32 inverse projection's rounding
    rebuilt = ssao_ref.GBuffer(gb.depth, pos, gb.normal, gb.face, gb.camera)
    with pytest.raises(AssertionError, match=rf"the first at \(layer, y, x\) = \({k}, {y}, {x}\)"):
        inv.check_gbuffer(rebuilt)
    inv.check_gbuffer(rebuilt, position_rtol=1e-5)
    n = gb.normal.copy()
    n[k, y, x] *= 2.0
    with pytest.raises(AssertionError, match=r"normals must be unit .*\(got 2\.0000"):
        inv.check_gbuffer(ssao_ref.GBuffer(gb.depth, gb.position, n, gb.face, gb.camera))
    with pytest.raises(ValueError, match="must be a ssao_ref.GBuffer, got ndarray"):
        inv.check_gbuffer(gb.depth)


def test_the_checks_refuse_a_kernel_that_answers_nothing_and_bad_tolerances():
    from ssao_ref.testing.invariants import check_deterministic, check_gbuffer

    sc = ssao_ref.builtin_scene("corner")
    gb = ssao_ref.rasterize(sc.mesh, sc.camera.resized(24, 18))
    with pytest.raises(AssertionError, match="NaN or inf at 432 covered pixel"):
        check_deterministic(lambda g, radius, seed: np.full(g.shape, np.nan), gb, radius=0.5)
    with pytest.raises(AssertionError, match=r"shape \(9, 12\), the G-buffer is \(18, 24\)"):
        check_deterministic(lambda g, radius, seed: np.zeros((9, 12)), gb, radius=0.5)
    with pytest.raises(ValueError, match="normal_tol"):
        check_gbuffer(gb, normal_tol=float("nan"))
