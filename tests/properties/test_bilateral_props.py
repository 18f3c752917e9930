"""Properties of the bilateral filters on random images, guides and parameters."""

import numpy as np
import scipy.ndimage as ndi
from hypothesis import given
from hypothesis import strategies as st

from ssao_ref import bilateral, cross_bilateral
from ssao_ref.testing import strategies as sst

radii = st.integers(0, 4)
sigmas = st.floats(0.3, 5.0)


def _tol(dtype):
    # a weighted mean of at most 81 values computed in the input precision
    return 1e-5 if dtype == np.float32 else 1e-12


@given(sst.images(), radii, sigmas, st.floats(0.01, 10.0), st.sampled_from(["square", "disk"]),
       st.sampled_from(["reflect", "symmetric", "edge", "wrap"]))
def test_bilateral_is_a_convex_combination(image, radius, sigma_s, sigma_r, window, border):
    """Every output is a weighted mean of inputs: within [min, max], same shape and dtype."""
    out = bilateral(image, radius=radius, sigma_spatial=sigma_s, sigma_range=sigma_r, window=window, border=border)
    assert out.shape == image.shape and out.dtype == image.dtype
    assert np.isfinite(out).all()
    tol = _tol(image.dtype)
    assert out.min() >= image.min() - tol and out.max() <= image.max() + tol


@given(sst.images(), radii, sigmas, st.floats(0.01, 10.0), st.floats(-5.0, 5.0))
def test_bilateral_commutes_with_a_shift(image, radius, sigma_s, sigma_r, c):
    a = bilateral(image, radius=radius, sigma_spatial=sigma_s, sigma_range=sigma_r)
    b = bilateral(image + image.dtype.type(c), radius=radius, sigma_spatial=sigma_s, sigma_range=sigma_r)
    # the shift itself is rounded in the input precision: a few ulps of |c| + 1
    tol = (abs(c) + 1.0) * (4e-6 if image.dtype == np.float32 else 1e-13)
    np.testing.assert_allclose(b - image.dtype.type(c), a, atol=tol)


@given(sst.depth_images(), st.data(), radii, sigmas, st.booleans(), st.booleans(), st.sampled_from(["square", "disk"]))
def test_cross_bilateral_step_range_never_mixes_across_depth_edges(depth, data, radius, sigma_s, relative, separable, window):
    """Pixels whose guide differs by more than the threshold never exchange weight: a pixel
    whose window holds only its own depth level keeps a mean of its level's values; and a
    constant image per level stays constant (a fixed point per level)."""
    levels = np.unique(depth[np.isfinite(depth)])
    if levels.size == 0:
        return
    values = data.draw(st.lists(st.floats(0, 1), min_size=levels.size, max_size=levels.size))
    image = np.zeros(depth.shape, np.float32)
    for lvl, v in zip(levels, values):
        image[depth == lvl] = v
    # levels are at least 2% apart (relative) or 0.01 apart (absolute): a threshold below both
    gaps = np.diff(levels)
    if gaps.size and (gaps.min() < 0.01 or (gaps / levels[:-1]).min() < 0.02):
        return
    thr = 0.005
    out = cross_bilateral(image, depth, radius=radius, sigma_spatial=sigma_s, range="step",
                          depth_threshold=thr, relative=relative, separable=separable, window=window)
    covered = np.isfinite(depth)
    # each level is constant, so each covered pixel keeps its level's value exactly (float32)
    np.testing.assert_allclose(out[covered], image[covered], atol=1e-6)


@given(sst.images(dtype=st.just(np.float64)), radii, sigmas)
def test_cross_bilateral_with_a_constant_guide_is_a_gaussian_blur_and_separable_is_exact(image, radius, sigma_s):
    guide = np.full(image.shape, 3.0)
    exact = cross_bilateral(image, guide, radius=radius, sigma_spatial=sigma_s, range="step", depth_threshold=0.1)
    sep = cross_bilateral(image, guide, radius=radius, sigma_spatial=sigma_s, range="step", depth_threshold=0.1, separable=True)
    np.testing.assert_allclose(sep, exact, atol=1e-12)
    blur = ndi.gaussian_filter(image, sigma_s, radius=radius, mode="mirror") if radius else image
    np.testing.assert_allclose(exact, blur, atol=1e-12)
