"""Properties of HBAO on random depth images, cameras and parameters."""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ssao_ref.methods.hbao import hbao
from ssao_ref.raster.depth import gbuffer_from_depth
from ssao_ref.testing import strategies as sst

radii = st.floats(0.05, 5.0)
biases = st.floats(0.0, 60.0)


@st.composite
def depth_and_camera(draw):
    depth = draw(sst.depth_images())
    h, w = depth.shape
    cam = draw(sst.cameras(width=st.just(w), height=st.just(h)))
    return depth, cam


@given(depth_and_camera(), radii, st.integers(1, 3), st.integers(1, 6), biases, st.booleans(),
       st.booleans(), st.integers(0, 2**16))
def test_hbao_is_an_occlusion(dc, radius, half_directions, steps, bias, attenuation, jitter,
                              seed):
    """Finite, the input dtype, 0 on empty pixels; the attenuated occlusion is at most the
    unattenuated one (the same rises weighted by W <= 1; rounding is monotone, so exactly)."""
    depth, cam = dc
    gb = gbuffer_from_depth(depth, cam)
    kwargs = dict(radius=radius, directions=2 * half_directions, steps=steps,
                  angle_bias_deg=bias, attenuation=attenuation, jitter=jitter, seed=seed)
    occ = hbao(gb, **kwargs)
    assert occ.shape == depth.shape and occ.dtype == np.float32
    assert np.isfinite(occ).all()
    assert (occ[~np.isfinite(depth)] == 0).all()
    if attenuation:
        plain = hbao(gb, **{**kwargs, "attenuation": False})
        assert (occ <= plain).all()


@given(depth_and_camera(), radii, st.floats(0.01, 100.0), biases, st.booleans())
def test_hbao_is_scale_invariant(dc, radius, k, bias, attenuation):
    """Scaling the scene and the radius by one factor leaves the occlusion unchanged."""
    depth, cam = dc
    depth = depth.astype(np.float64)
    kw = dict(directions=4, steps=4, angle_bias_deg=bias, attenuation=attenuation)
    base = hbao(gbuffer_from_depth(depth, cam), radius=radius, **kw)
    scaled = hbao(gbuffer_from_depth(depth * k, cam), radius=radius * k, **kw)
    # float64 throughout: only the rounding of depth / radius (a few 1e-16 relative) differs
    np.testing.assert_allclose(scaled, base, atol=1e-9)


@given(st.sampled_from([np.float32, np.float64]), st.floats(0.5, 20.0), st.data(), radii,
       st.booleans(), st.integers(1, 6), st.integers(1, 6))
def test_hbao_fronto_parallel_plane_is_open(dtype, depth_value, data, radius, jitter,
                                            directions, steps):
    """A constant-depth (fronto-parallel) plane gives occlusion 0 for bias 0."""
    cam = data.draw(sst.cameras())
    depth = np.full(cam.shape, depth_value, dtype=dtype)
    occ = hbao(gbuffer_from_depth(depth, cam), radius=radius, angle_bias_deg=0.0,
               jitter=jitter, directions=directions, steps=steps)
    assert occ.dtype == dtype
    # as in tests/test_hbao.py: a sample at t >= 1/2 px has |H| >= t s z, so the depths'
    # relative rounding u moves its elevation by at most ~4 u / s; a factor 4 margin
    u = 2.0**-24 if dtype == np.float32 else 2.0**-53
    assert np.abs(occ).max() <= 16 * u / cam.pixel_size


@given(depth_and_camera(), st.data(), radii, st.integers(1, 4), st.integers(1, 6), biases,
       st.booleans())
def test_hbao_more_sampled_layers_never_lower_occlusion(dc, data, radius, directions, steps,
                                                      bias, attenuation):
    """A second peeled layer (behind the first by a random gap, empty in places) never lowers
    the occlusion: every choice of layers open with one layer is open with two and the best
    is kept. Exactly: the plain update and the multi-layer one both carry AO_prev as the AO
    of the sample that set it, so the plain choice's WAO is computed alike in both."""
    from ssao_ref.raster.gbuffer import GBuffer

    depth, cam = dc
    rng = np.random.default_rng(data.draw(st.integers(0, 2**32 - 1)))
    gap = rng.uniform(0.01, 5.0, size=depth.shape).astype(np.float32)
    second = np.where(rng.uniform(size=depth.shape) < 0.3, np.inf, depth + gap)
    second = np.where(np.isfinite(depth), second, np.inf).astype(np.float32)
    gb0 = gbuffer_from_depth(depth, cam)
    both = np.stack([depth, second])
    normal = np.concatenate([gb0.normal, np.broadcast_to(gb0.normal, gb0.normal.shape)])
    gb = GBuffer(both, cam.unproject(both), normal,
                 np.where(np.isfinite(both), 0, -1).astype(np.int32), cam)
    kw = dict(radius=radius, directions=directions, steps=steps, angle_bias_deg=bias,
              attenuation=attenuation)
    one = hbao(gb, sample_layers=1, **kw)
    two = hbao(gb, sample_layers=2, **kw)
    np.testing.assert_array_equal(one, hbao(gb0, **kw))
    assert (two >= one).all()
    assert (two[~np.isfinite(depth)] == 0).all()
