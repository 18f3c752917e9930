"""Bilateral filters: limits with a closed form, independent oracles, and the depth edge.

Oracles: scipy.ndimage (the Gaussian-blur limit) and OpenCV (cv2.bilateralFilter and
cv2.ximgproc.jointBilateralFilter, both with BORDER_REFLECT_101), which share no code with
ssao_ref.bilateral.

Tolerances come from float rounding. A sum of n float32 terms has a worst-case relative error
of n 2^-24 (Higham, Accuracy and Stability of Numerical Algorithms, sec. 4.2), but rounding
errors of either sign add like a random walk, so the typical error is about sqrt(n) 2^-24
(ibid., sec. 2.8). The numerator and the normaliser k(p) of a bilateral filter are such sums,
so an output in [0, 1] from a window of n offsets is typically within 2 sqrt(n) 2^-24 of the
exact value: 1.8e-6 for the 15 x 15 square window (n = 225) and 9.7e-6 for the largest window
tested, radius 40 (n = 6561); against OpenCV (float32 too, a radius-7 disk of n = 149 offsets)
the two errors add: 2 x 1.5e-6. Hence 1e-5 for float32. For float64 the same estimate is at
most 1.8e-14 (n = 6561), and 1e-12 is about 50 times that.
"""

import doctest
import math

import numpy as np
import pytest
import scipy.ndimage as ndi

import ssao_ref
from ssao_ref import Camera
from ssao_ref.methods.bilateral import (
    DEFAULT_DEPTH_THRESHOLD,
    BilateralTuning,
    bilateral,
    cross_bilateral,
    joint_bilateral_upsample,
)

cv2 = pytest.importorskip("cv2")

DTYPES = [np.float32, np.float64]
# numpy.pad mode -> scipy.ndimage mode with the same meaning
SCIPY_MODES = {"reflect": "mirror", "symmetric": "reflect", "edge": "nearest", "wrap": "wrap"}
TOL = {np.float32: 1e-5, np.float64: 1e-12}  # see the module docstring


def _rng(seed=0):
    return np.random.default_rng(seed)


def _two_planes(shape=(48, 64), split=30, seed=0):
    """Depth of two tilted planes seen by a camera, the right one 10% farther at the seam.

    Built from the camera's rays (depth = c / (n . d) for the plane n . x = c in eye space), so
    that the depth within each plane varies like a real one, with a step of ~10% between them.
    """
    cam = Camera(shape[1], shape[0], fov_y_deg=50.0)
    d = cam.pixel_directions_eye(writeable=False)
    n_left = np.array([0.1, 0.05, 1.0])
    n_right = np.array([-0.08, 0.1, 1.0])
    depth_left = -2.0 / (d @ n_left)  # plane n . x = -2 (in front of the camera)
    depth_right = -2.4 / (d @ n_right)
    right = np.zeros(shape, bool)
    right[:, split:] = True
    depth = np.where(right, depth_right, depth_left)
    assert np.all(depth > 0)
    return depth, right


# ----------------------------------------------------------------------------- Gaussian limit
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("border", list(SCIPY_MODES))
@pytest.mark.parametrize("radius,sigma", [(7, 3.5), (3, 1.0), (40, 4.0)])
def test_bilateral_infinite_sigma_range_is_gaussian_blur(dtype, border, radius, sigma):
    # radius 40 > the 37-row image: numpy.pad's repeated reflections against scipy's
    img = _rng(1).random((37, 53)).astype(dtype)
    out = bilateral(img, radius=radius, sigma_spatial=sigma, sigma_range=np.inf, border=border)
    expected = ndi.gaussian_filter(
        img.astype(np.float64), sigma, radius=radius, mode=SCIPY_MODES[border]
    )
    assert out.dtype == dtype
    np.testing.assert_allclose(out, expected, rtol=0, atol=TOL[dtype])


@pytest.mark.parametrize("dtype", DTYPES)
def test_bilateral_infinite_sigmas_is_box_filter(dtype):
    img = _rng(2).random((40, 33)).astype(dtype)
    out = bilateral(img, radius=4, sigma_spatial=np.inf, sigma_range=np.inf)
    expected = ndi.uniform_filter(img.astype(np.float64), size=9, mode="mirror")
    np.testing.assert_allclose(out, expected, rtol=0, atol=TOL[dtype])


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("window", ["square", "disk"])
@pytest.mark.parametrize("border", list(SCIPY_MODES))
def test_bilateral_constant_image_is_fixed_point(dtype, window, border):
    img = np.full((20, 27), 0.3, dtype)
    out = bilateral(img, radius=5, sigma_spatial=2.0, sigma_range=0.1, window=window,
                    border=border)
    # num and k(p) are sums of n = 121 terms, each within n eps of c * k(p) and k(p)
    eps = np.finfo(dtype).eps
    np.testing.assert_allclose(out, 0.3, rtol=2 * 121 * eps, atol=0)


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("window", ["square", "disk"])
def test_bilateral_shift_by_constant_shifts_output(dtype, window):
    # values on a 2^-12 grid in [0, 1) and c = 2: A + c is exact in float32, so the range
    # weights are bit-identical and only the sums' rounding (n = 81 terms) differs
    img = (np.floor(_rng(3).random((31, 29)) * 4096) / 4096).astype(dtype)
    c = 2.0
    out = bilateral(img, radius=4, sigma_spatial=2.0, sigma_range=0.05, window=window)
    out_c = bilateral(img + dtype(c), radius=4, sigma_spatial=2.0, sigma_range=0.05,
                      window=window)
    eps = np.finfo(dtype).eps
    np.testing.assert_allclose(out_c, out + c, rtol=0, atol=2 * 81 * eps * (1 + c))
    assert np.abs(out - img).max() > 0.01  # the filter did something


def test_bilateral_keeps_a_step_edge_that_a_blur_smears():
    img = np.zeros((16, 32))
    img[:, 16:] = 1.0
    sharp = bilateral(img, radius=4, sigma_spatial=2.0, sigma_range=0.1)
    blurred = bilateral(img, radius=4, sigma_spatial=2.0, sigma_range=np.inf)
    # the range weight of the other side is exp(-1 / (2 0.1^2)) = exp(-50) ~ 2e-22
    np.testing.assert_allclose(sharp, img, atol=1e-20)
    assert abs(blurred[0, 15] - 0.5) < 0.4 and blurred[0, 15] > 0.1


# ----------------------------------------------------------------------------- OpenCV oracles
# OpenCV's float bilateralFilter evaluates exp() per weight in float32; jointBilateralFilter
# takes its range weight from a lookup table with linear interpolation, whose error grows like
# (range of the guide / sigma_color)^2: measured here (OpenCV 5.1, 64 x 80 random images in
# [0, 1]) max |difference| 2.4e-5 at sigma_color = 0.01, 4.4e-6 at 0.02 and <= 7e-7 for
# sigma_color >= 0.05, the float32 rounding floor. The tests use sigma_color >= 0.1.
@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", [(64, 80), (23, 41)])
@pytest.mark.parametrize("radius,sigma_s,sigma_r", [(7, 3.5, 0.1), (4, 2.0, 0.3), (2, 5.0, 1.0)])
def test_bilateral_disk_matches_opencv_bilateralFilter(dtype, shape, radius, sigma_s, sigma_r):
    img32 = _rng(4).random(shape).astype(np.float32)
    expected = cv2.bilateralFilter(
        img32, 2 * radius + 1, sigma_r, sigma_s, borderType=cv2.BORDER_REFLECT_101
    )
    out = bilateral(img32.astype(dtype), radius=radius, sigma_spatial=sigma_s,
                    sigma_range=sigma_r, window="disk", border="reflect")
    assert out.dtype == dtype
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-5)
    # and the square window is a different filter: the oracle can tell them apart
    square = bilateral(img32, radius=radius, sigma_spatial=sigma_s, sigma_range=sigma_r)
    assert np.abs(square - expected).max() > 1e-4


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("shape", [(64, 80), (23, 41)])
@pytest.mark.parametrize("radius,sigma_s,sigma_r", [(7, 3.5, 0.1), (4, 2.0, 0.3), (3, 1.5, 2.0)])
def test_cross_bilateral_matches_opencv_jointBilateralFilter(dtype, shape, radius, sigma_s,
                                                             sigma_r):
    rng = _rng(5)
    img32 = rng.random(shape).astype(np.float32)
    guide32 = rng.random(shape).astype(np.float32)  # not constant: OpenCV would blur then
    expected = cv2.ximgproc.jointBilateralFilter(
        guide32, img32, 2 * radius + 1, sigma_r, sigma_s, borderType=cv2.BORDER_REFLECT_101
    )
    out = cross_bilateral(img32.astype(dtype), guide32.astype(dtype), radius=radius,
                          sigma_spatial=sigma_s, range="gaussian", sigma_range=sigma_r,
                          relative=False, window="disk", border="reflect")
    assert out.dtype == dtype
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-5)


# ----------------------------------------------------------------------------- the step range
@pytest.mark.parametrize("separable", [False, True])
@pytest.mark.parametrize("relative,threshold", [(True, 0.05), (False, 0.1)])
@pytest.mark.parametrize("window", ["square", "disk"])
def test_step_range_never_mixes_across_a_depth_edge(separable, relative, threshold, window):
    depth, right = _two_planes()
    # the seam jumps by more than the threshold, each plane's own neighbours by less
    jump = np.abs(np.diff(depth, axis=1))[:, 29]
    assert np.all((jump / depth[:, 29] > threshold) if relative else (jump > threshold))
    rng = _rng(6)
    occlusion = np.where(right, 0.7, 0.2) + 0.05 * rng.standard_normal(depth.shape)
    kw = dict(radius=6, sigma_spatial=3.0, depth_threshold=threshold, relative=relative,
              separable=separable, window=window)
    out = cross_bilateral(occlusion, depth, **kw)
    # each plane untouched by the other: change either side entirely, the other side's
    # output does not move by a single bit
    other = occlusion.copy()
    other[right] = rng.random(int(right.sum()))
    np.testing.assert_array_equal(cross_bilateral(other, depth, **kw)[~right], out[~right])
    other = occlusion.copy()
    other[~right] = rng.random(int((~right).sum()))
    np.testing.assert_array_equal(cross_bilateral(other, depth, **kw)[right], out[right])
    # and within each plane it does filter: the noise is reduced
    assert np.std(out[~right][:, None]) < 0.6 * np.std(occlusion[~right])
    # constant occlusion per plane comes out as that constant (sums of <= 169 float64 terms)
    flat = np.where(right, 0.7, 0.2)
    np.testing.assert_allclose(cross_bilateral(flat, depth, **kw), flat, rtol=0, atol=1e-13)


def test_gaussian_range_does_mix_across_the_edge():
    # the negative control of the test above: a wide Gaussian range lets the planes leak
    depth, right = _two_planes()
    flat = np.where(right, 0.7, 0.2)
    out = cross_bilateral(flat, depth, radius=6, sigma_spatial=3.0, range="gaussian",
                          sigma_range=10.0)
    assert np.abs(out - flat).max() > 0.05


@pytest.mark.parametrize("range_kw", [dict(depth_threshold=0.05),
                                      dict(range="gaussian", sigma_range=0.03)])
@pytest.mark.parametrize("axis", [0, 1])
def test_separable_equals_exact_for_a_guide_varying_along_one_axis(range_kw, axis):
    # g_d(dy, dx) = g(dy) g(dx), and with the guide constant along one axis the range weight
    # only acts in the other pass, so V(H(A)) is the exact 2-D filter (see the Notes)
    rng = _rng(7)
    profile = 1.0 + np.cumsum(rng.choice([0.0, 0.01, 0.3], size=50, p=[0.5, 0.4, 0.1]))
    guide = np.broadcast_to(profile[:, None] if axis == 0 else profile[None, :], (50, 50))
    img = rng.random((50, 50))
    kw = dict(radius=5, sigma_spatial=2.5, window="square", **range_kw)
    exact = cross_bilateral(img, guide, separable=False, **kw)
    sep = cross_bilateral(img, guide, separable=True, **kw)
    np.testing.assert_allclose(sep, exact, rtol=0, atol=1e-12)
    # while for a guide varying along both it is only an approximation
    guide2 = profile[:, None] + profile[None, :]
    diff = np.abs(cross_bilateral(img, guide2, separable=True, **kw)
                  - cross_bilateral(img, guide2, separable=False, **kw))
    assert diff.max() > 1e-3


# ----------------------------------------------------------------------------- empty pixels
@pytest.mark.parametrize("separable", [False, True])
@pytest.mark.parametrize("range_kw", [dict(depth_threshold=0.05),
                                      dict(depth_threshold=0.05, relative=False),
                                      dict(range="gaussian", sigma_range=0.1),
                                      dict(range="gaussian", sigma_range=np.inf)])
@pytest.mark.parametrize("dtype", DTYPES)
def test_empty_pixels_neither_give_nor_take_weight(separable, range_kw, dtype):
    rng = _rng(8)
    depth = (2.0 + 0.01 * rng.random((40, 40))).astype(dtype)
    empty = rng.random((40, 40)) < 0.3
    empty[10:20, 10:20] = True
    depth[empty] = np.inf
    occlusion = rng.random((40, 40)).astype(dtype)
    kw = dict(radius=4, sigma_spatial=2.0, separable=separable, **range_kw)
    out = cross_bilateral(occlusion, depth, **kw)
    assert out.dtype == dtype
    # k(p) = 0 at an empty centre: its value is kept, bit for bit
    np.testing.assert_array_equal(out[empty], occlusion[empty])
    # the values at empty pixels do not reach any covered pixel
    other = occlusion.copy()
    other[empty] = rng.random(int(empty.sum())) * 100
    np.testing.assert_array_equal(cross_bilateral(other, depth, **kw)[~empty], out[~empty])
    assert np.abs(out[~empty] - occlusion[~empty]).max() > 0.05  # it did filter


def test_all_empty_guide_returns_the_image():
    img = _rng(9).random((12, 13)).astype(np.float32)
    out = cross_bilateral(img, np.full((12, 13), np.inf), radius=3, sigma_spatial=1.0,
                          depth_threshold=0.1)
    np.testing.assert_array_equal(out, img)


# ----------------------------------------------------------------------------- API edge cases
@pytest.mark.parametrize("dtype,out_dtype", [(np.float32, np.float32), (np.float64, np.float64),
                                             (np.int16, np.float32), (np.uint8, np.float32)])
def test_output_dtype_and_shape(dtype, out_dtype):
    img = (_rng(10).random((9, 11)) * 100).astype(dtype)
    guide = np.ones((9, 11), np.float64) + np.arange(11)
    assert bilateral(img, radius=2, sigma_spatial=1.0, sigma_range=5.0).dtype == out_dtype
    out = cross_bilateral(img, guide, radius=2, sigma_spatial=1.0, depth_threshold=0.1)
    assert out.dtype == out_dtype and out.shape == (9, 11)


def test_radius_zero_and_empty_images():
    img = _rng(11).random((5, 6)).astype(np.float32)
    np.testing.assert_array_equal(bilateral(img, radius=0, sigma_spatial=1.0, sigma_range=1.0),
                                  img)
    np.testing.assert_array_equal(
        cross_bilateral(img, img + 1, radius=0, sigma_spatial=1.0, depth_threshold=0.0), img)
    for shape in [(0, 5), (4, 0)]:
        empty = np.zeros(shape, np.float32)
        assert bilateral(empty, radius=3, sigma_spatial=1.0, sigma_range=1.0).shape == shape
        assert cross_bilateral(empty, empty + 1, radius=3, sigma_spatial=1.0,
                               depth_threshold=0.1).shape == shape


def test_threshold_zero_keeps_only_equal_depths():
    # a threshold of 0 mixes exactly the pixels of equal depth: a depth that is constant on
    # columns 0-4 and different at every other pixel gives a blur there, the identity elsewhere
    guide = 2.0 + 0.01 * np.arange(100.0).reshape(10, 10)
    guide[:, :5] = 1.0
    img = _rng(12).random((10, 10))
    out = cross_bilateral(img, guide, radius=2, sigma_spatial=1.0, depth_threshold=0.0,
                          separable=False)
    # (near the border a pixel also meets its own reflection, A (1 + g) / (1 + g): 2 ulp)
    np.testing.assert_allclose(out[:, 5:], img[:, 5:], rtol=4 * np.finfo(float).eps, atol=0)
    assert np.abs(out[:, :5] - img[:, :5]).max() > 0.01


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(radius=-1), "radius"),
        (dict(radius=1.5), "radius"),
        (dict(sigma_spatial=0.0), "sigma_spatial"),
        (dict(sigma_spatial=np.nan), "sigma_spatial"),
        (dict(depth_threshold=None), "depth_threshold is required"),
        (dict(depth_threshold=-0.1), "depth_threshold"),
        (dict(sigma_range=0.1), "sigma_range applies only"),
        (dict(range="gaussian"), "depth_threshold applies only"),
        (dict(range="gaussian", depth_threshold=None), "sigma_range is required"),
        (dict(range="box"), "range"),
        (dict(window="circle"), "window"),
        (dict(border="constant"), "border"),
        (dict(relative=1), "relative"),
        (dict(separable="yes"), "separable"),
    ],
)
def test_cross_bilateral_refuses_bad_arguments(kwargs, match):
    img = np.zeros((8, 8), np.float32)
    kw = dict(radius=2, sigma_spatial=1.0, depth_threshold=0.1)
    kw.update(kwargs)
    with pytest.raises(ValueError, match=match):
        cross_bilateral(img, img + 1, **kw)


def test_bad_images_and_guides_are_refused():
    img = np.zeros((8, 8), np.float32)
    ok = dict(radius=2, sigma_spatial=1.0, depth_threshold=0.1)
    with pytest.raises(ValueError, match=r"image must be a 2-D"):
        cross_bilateral(np.zeros((2, 8, 8)), img + 1, **ok)
    with pytest.raises(ValueError, match=r"guide must have shape \(8, 8\)"):
        cross_bilateral(img, np.ones((8, 9)), **ok)
    nan_img = img.copy()
    nan_img[3, 4] = np.nan
    with pytest.raises(ValueError, match=r"image has 1 non-finite value.*\(3, 4\)"):
        cross_bilateral(nan_img, img + 1, **ok)
    with pytest.raises(ValueError, match=r"image has 1 non-finite"):
        bilateral(nan_img, radius=2, sigma_spatial=1.0, sigma_range=1.0)
    for bad in (np.nan, -np.inf):
        guide = img + 1
        guide[1, 2] = bad
        with pytest.raises(ValueError, match=r"guide has 1 NaN or -inf .*\(1, 2\)"):
            cross_bilateral(img, guide, **ok)
    guide = img + 1
    guide[0, 5] = 0.0
    with pytest.raises(ValueError, match=r"guide must be > 0 where finite"):
        cross_bilateral(img, guide, **ok)
    # relative=False accepts any finite guide
    cross_bilateral(img, guide - 5, relative=False, **ok)
    with pytest.raises(ValueError, match="sigma_range"):
        bilateral(img, radius=2, sigma_spatial=1.0, sigma_range=-1.0)
    with pytest.raises(ValueError, match="window"):
        bilateral(img, radius=2, sigma_spatial=1.0, sigma_range=1.0, window="round")


# ----------------------------------------------------------------------------- upsampling
@pytest.mark.parametrize("range_kw", [dict(depth_threshold=0.03),
                                      dict(range="gaussian", sigma_range=0.02, relative=False)])
@pytest.mark.parametrize("border", ["reflect", "edge", "wrap"])
def test_upsample_at_equal_resolution_is_the_cross_filter(range_kw, border):
    # with H = h the fractional position is the pixel itself and the window is the square
    # one: two different code paths that must agree to float64 rounding
    rng = _rng(13)
    depth = 1.0 + 0.1 * rng.random((30, 34))
    depth[rng.random((30, 34)) < 0.1] = np.inf
    img = rng.random((30, 34))
    kw = dict(radius=3, sigma_spatial=1.5, border=border, **range_kw)
    up = joint_bilateral_upsample(img, depth, depth, **kw)
    ref = cross_bilateral(img, depth, window="square", **kw)
    finite = np.isfinite(depth)
    np.testing.assert_allclose(up[finite], ref[finite], rtol=0, atol=1e-12)
    assert (up[~finite] == 0).all()  # empty output pixels take no value: 0, as every empty pixel


@pytest.mark.parametrize("dtype", DTYPES)
def test_upsample_constant_and_depth_edge(dtype):
    # two planes at low and high resolution (factor 2); occlusion constant on each plane
    depth_hi, right_hi = _two_planes((48, 64), split=32)
    depth_lo, right_lo = _two_planes((24, 32), split=16)
    low = np.where(right_lo, 0.7, 0.2).astype(dtype)
    up = joint_bilateral_upsample(low, depth_lo, depth_hi, radius=2, sigma_spatial=1.0,
                                  depth_threshold=0.05)
    assert up.dtype == dtype and up.shape == (48, 64)
    # nothing leaks across the seam; sums of 25 terms: 2 * 25 eps
    eps = np.finfo(dtype).eps
    np.testing.assert_allclose(up, np.where(right_hi, 0.7, 0.2), rtol=50 * eps, atol=0)
    # a bilinear-like blur (no range weight) does leak
    blur = joint_bilateral_upsample(low, depth_lo, depth_hi, radius=2, sigma_spatial=1.0,
                                    range="gaussian", sigma_range=np.inf)
    assert np.abs(blur - np.where(right_hi, 0.7, 0.2)).max() > 0.1


def test_upsample_of_a_smooth_image_interpolates():
    # no range weight, box spatial weight over the 3 x 3 low pixels around the nearest one:
    # for a linear ramp the symmetric window average is the ramp at the nearest low pixel,
    # (a closed form independent of the kernel)
    h, w = 16, 20
    yy, xx = np.mgrid[0:h, 0:w]
    low = 0.5 * yy + 0.25 * xx
    guide_lo = np.ones((h, w))
    guide_hi = np.ones((3 * h, 3 * w))
    up = joint_bilateral_upsample(low, guide_lo, guide_hi, radius=1, sigma_spatial=np.inf,
                                  range="gaussian", sigma_range=np.inf, border="reflect")
    cy = (np.arange(3 * h) + 0.5) / 3 - 0.5
    cx = (np.arange(3 * w) + 0.5) / 3 - 0.5
    ny, nx = np.floor(cy + 0.5).astype(int), np.floor(cx + 0.5).astype(int)
    inner = (slice(3, -3), slice(3, -3))  # away from the reflected border
    expected = 0.5 * ny[:, None] + 0.25 * nx[None, :]
    np.testing.assert_allclose(up[inner], expected[inner], rtol=0, atol=1e-12)


#: (low shape, output shape, scale): factor 2 about the common centre with even and odd output
#: sides (dual resolution's half-resolution buffers) and with aligned frames (scale None),
#: factor 3 with aligned frames (its phases' spatial weights differ by an ulp, so it is no
#: lattice to the bit and every tuning runs the gather path), and grids that
#: are no lattice (4/9, 1/3 at a clipped border) or only along one axis; each is compared
#: with the gather path.
UPSAMPLE_GRIDS = [
    ((24, 32), (48, 64), 0.5),
    ((25, 33), (49, 65), 0.5),
    ((25, 32), (49, 64), 0.5),
    ((1, 3), (1, 5), 0.5),
    ((12, 10), (24, 20), None),
    ((8, 7), (24, 21), None),
    ((4, 4), (9, 9), None),
    ((8, 7), (24, 20), 1.0 / 3.0),
    ((12, 9), (24, 20), None),
]
UPSAMPLE_KWARGS = [
    dict(radius=1, sigma_spatial=0.5, depth_threshold=0.05),  # dual resolution's
    dict(radius=2, sigma_spatial=1.0, depth_threshold=0.03, relative=False, border="reflect"),
    dict(radius=0, depth_threshold=0.05),
    dict(radius=3, sigma_spatial=np.inf, depth_threshold=0.0, border="wrap"),
    dict(radius=1, range="gaussian", sigma_range=0.1),
    dict(radius=2, range="gaussian", sigma_range=0.05, relative=False, border="symmetric"),
]


@pytest.mark.parametrize("grid", UPSAMPLE_GRIDS, ids=lambda g: f"{g[0]}->{g[1]}@{g[2]}")
@pytest.mark.parametrize("dtype", DTYPES)
def test_upsample_lattice_is_bitwise_the_gather_path(grid, dtype):
    # BilateralTuning(upsample_lattice=False) forces the gathers of every window offset; the
    # default reads strided slices where the output grid is a lattice of the low one: the
    # same operations on the same values, so the same bits (empty pixels in both guides)
    (h, w), (H, W), scale = grid
    rng = _rng(17)
    low = rng.random((h, w)).astype(dtype)
    guide_lo = (2.0 + rng.random((h, w))).astype(dtype)
    guide_hi = (2.0 + rng.random((H, W))).astype(dtype)
    guide_lo[rng.random((h, w)) < 0.1] = np.inf
    guide_hi[rng.random((H, W)) < 0.1] = np.inf
    gathers = BilateralTuning(upsample_lattice=False)
    for kw in UPSAMPLE_KWARGS:
        expected = joint_bilateral_upsample(low, guide_lo, guide_hi, scale=scale,
                                            tuning=gathers, **kw)
        tiles = BilateralTuning(lattice_tile_pixels=7)  # tiles of one row
        for tuning in (None, tiles, *TUNINGS.values()):
            up = joint_bilateral_upsample(low, guide_lo, guide_hi, scale=scale, tuning=tuning,
                                          **kw)
            assert up.dtype == expected.dtype
            np.testing.assert_array_equal(up, expected, err_msg=f"{kw} {tuning}")


def test_upsample_refuses_bad_arguments():
    low = np.zeros((4, 5))
    with pytest.raises(ValueError, match=r"guide_low must have shape \(4, 5\)"):
        joint_bilateral_upsample(low, np.ones((4, 4)), np.ones((8, 10)), depth_threshold=0.1)
    with pytest.raises(ValueError, match="guide_high must be at least as large"):
        joint_bilateral_upsample(low, np.ones((4, 5)), np.ones((3, 10)), depth_threshold=0.1)
    with pytest.raises(ValueError, match="depth_threshold is required"):
        joint_bilateral_upsample(low, np.ones((4, 5)), np.ones((8, 10)))
    g = np.ones((8, 10))
    g[2, 3] = np.nan
    with pytest.raises(ValueError, match=r"guide_high has 1 NaN"):
        joint_bilateral_upsample(low, np.ones((4, 5)), g, depth_threshold=0.1)


def test_public_names_are_importable_from_the_module():
    # the package __init__ exports the filters (so the name ssao_ref.bilateral is the function,
    # and the module is reached by ``from ssao_ref.methods.bilateral import ...``)
    for fn in (bilateral, cross_bilateral, joint_bilateral_upsample):
        assert getattr(ssao_ref, fn.__name__) is fn
    assert math.isclose(DEFAULT_DEPTH_THRESHOLD, 0.05)


def test_docstring_examples():
    finder, runner = doctest.DocTestFinder(), doctest.DocTestRunner()
    for obj in (bilateral, cross_bilateral, BilateralTuning):
        for test in finder.find(obj):
            runner.run(test)
    failed, attempted = runner.summarize(verbose=False)
    assert attempted >= 8 and failed == 0


# ----------------------------------------------------------------------------- tiles and threads
#: Tilings and thread counts to compare with the default: one thread in tiles of 7 rows (tiles
#: that do not divide the image), the thread pool even for small images with tiles of 5 rows,
#: one tile for the whole image.
TUNINGS = {
    "one-thread-7-rows": BilateralTuning(threads=1, tile_rows=7),
    "pool-5-rows": BilateralTuning(threads=2, tile_rows_threaded=5, min_pixels_for_threads=0),
    "one-tile": BilateralTuning(threads=1, tile_rows=10**6),
}


@pytest.mark.parametrize("tuning", list(TUNINGS))
@pytest.mark.parametrize("dtype", DTYPES)
def test_results_do_not_depend_on_tiles_or_threads(tuning, dtype):
    rng = _rng(15)
    img = rng.random((41, 37)).astype(dtype)
    depth = (2.0 + 0.1 * rng.random((41, 37))).astype(dtype)
    depth[rng.random((41, 37)) < 0.1] = np.inf
    t = TUNINGS[tuning]
    runs = [
        lambda **kw: bilateral(img, radius=3, sigma_spatial=1.5, sigma_range=0.2, **kw),
        lambda **kw: cross_bilateral(img, depth, radius=3, sigma_spatial=1.5,
                                     depth_threshold=0.03, separable=True, **kw),
        lambda **kw: cross_bilateral(img, depth, radius=3, sigma_spatial=1.5, range="gaussian",
                                     sigma_range=0.05, window="disk", **kw),
        lambda **kw: joint_bilateral_upsample(img[::2, ::2], depth[::2, ::2], depth,
                                              depth_threshold=0.03, **kw),
    ]
    for run in runs:
        np.testing.assert_array_equal(run(tuning=t), run())


def test_bilateral_tuning_is_validated():
    t = BilateralTuning()
    assert (t.tile_rows, t.tile_rows_threaded, t.min_pixels_for_threads) == (32, 128, 65536)
    assert 1 <= t.threads <= 2
    for kwargs, match in [
        (dict(tile_rows=0), "tile_rows must be >= 1"),
        (dict(tile_rows_threaded=0), "tile_rows_threaded must be >= 1"),
        (dict(threads=0), "threads must be >= 1"),
        (dict(threads=1.0), "threads must be an integer"),
        (dict(min_pixels_for_threads=-1), "min_pixels_for_threads must be >= 0"),
        (dict(upsample_lattice=1), "upsample_lattice must be True or False"),
        (dict(lattice_tile_pixels=0), "lattice_tile_pixels must be >= 1"),
    ]:
        with pytest.raises(ValueError, match=match):
            BilateralTuning(**kwargs)
    img = np.zeros((4, 4), np.float32)
    with pytest.raises(ValueError, match="tuning must be a BilateralTuning"):
        bilateral(img, radius=1, sigma_spatial=1.0, sigma_range=1.0, tuning={"threads": 1})


def test_filters_refuse_an_unbounded_radius():
    img = np.zeros((3, 3), np.float32)
    with pytest.raises(ValueError, match="radius must be <= 1024"):
        bilateral(img, radius=10**6, sigma_spatial=1.0, sigma_range=0.1)
    with pytest.raises(ValueError, match="radius must be <= 1024"):
        cross_bilateral(img, img + 1, radius=10**6, sigma_spatial=1.0, depth_threshold=0.1)
