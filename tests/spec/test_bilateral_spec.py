"""The fast bilateral filters (ssao_ref.methods.bilateral) equal their specifications
(ssao_ref.spec.bilateral) at every pixel, on every built-in scene and on generated images, in
float32 and float64, for every tuning (tiles, threads, the upsampler's lattice path).

Tolerances (:func:`tolerance`) are derived from the operations, not tuned. ``u`` is the unit
roundoff of the image's dtype (2^-24 float32, 2^-53 float64), ``u64 = 2^-53``; the spec sums in
float64 and rounds its result once to the dtype. Both compute ``m = sum w_i a_i / sum w_i`` with
``a_i`` in [0, 1] and weights ``w_i = exp(-E_i)`` in [0, 1] (``E_i >= 0`` the sum of the
spatial and range exponents).

1. Sums. ``n`` non-negative terms summed in order, each product ``w a`` rounded once, then one
   division: the fast quotient has a relative error of at most ``gamma_2n = 2n u / (1 - 2n u)``
   from its computed weights (Higham 2002, Lemma 3.1 and sec. 4.2), so at most ``gamma_2n``
   absolutely since ``m <= 1``. The spec's float64 sums: ``gamma_2n(u64)``; its rounding to the
   dtype: ``u`` (none for float64).
2. One weight. The fast evaluates ``exp`` in the dtype: at most ``EXP_ULPS = 4`` ulps (NumPy's
   float32 SIMD ``exp`` is documented within 2.52 ulps; 2.38 measured over 2e6 arguments here),
   i.e. ``8 u`` relative; at most four more roundings (casts, the products ``g_r f_y f_x``):
   ``4 u``. Its exponent is made of at most ten roundings relative to ``E`` (``ln g_d`` cast,
   ``Z_q - Z_p``, ``1 / (sqrt 2 sigma_r)`` cast, ``/ Z_p``, the product, the square doubling
   the relative error of its argument, the sum with ``ln g_d``): ``10 u E``. With an absolute
   Gaussian the fast scales the guide by ``s = 1 / (sqrt 2 sigma_r)`` *before* subtracting, so
   each scaled value carries an absolute error ``u S`` with ``S = s max|Z|`` (the image itself
   for :func:`bilateral`): the difference ``x`` is off by ``2 u S``, its square by
   ``4 u S sqrt(E)``. The fast's float64 spatial factors add ``u64 (4 + 4 E)``, the spec's own
   float64 weights ``u64 (8 + 8 E)``. Together the relative error of one weight is at most
   ``delta(E) = u (12 + 10 E + 4 S sqrt(E)) + u64 (12 + 12 E)`` (+ the upsampler's float64
   positions: ``P = 2 D du / sigma_s^2`` for a distance ``D`` per axis and a position error
   ``du <= 4 u64 (N s + n)``).
3. From weights to the mean. Filters: the centre's weight is exactly 1 in both (``k(p) >= 1``),
   so ``|m' - m| <= sum_i |dw_i| <= n sup_E exp(-E) delta(E) <= n (a + b / e + c / sqrt(2 e))``
   for ``delta = a + b E + c sqrt(E)``: no bound on ``E`` is needed. The upsampler has no
   centre of weight 1 (``k_p`` can be tiny), so it uses the relative form
   ``|m' - m| <= delta_max / (1 - delta_max)`` with ``delta_max = delta(E_max)``, ``E_max`` bounded
   by construction of the inputs (< 87, so that no float32 weight is subnormal).
4. The separable filter is two 1-D passes; the second is a convex combination of the first's
   output, so their bounds add: ``2 tolerance(n = 2 radius + 1)``.

Step-range decisions: the spec evaluates ``|Z_p - Z_p'| <= threshold Z_p`` in the image's dtype
(:func:`ssao_ref.spec.bilateral.step_range`), the same two rounded quantities the fast kernel
compares, so no decision can flip; the equality cases are tested on their own
(``test_step_range_at_the_threshold_equals_the_spec``).
"""

import math
from fractions import Fraction
from unittest import mock

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

import ssao_ref
from ssao_ref.methods import bilateral as fast_module
from ssao_ref.methods.bilateral import (
    BilateralTuning,
    BlurParams,
    bilateral,
    cross_bilateral,
    joint_bilateral_upsample,
)
from ssao_ref.spec.bilateral import (
    BORDERS,
    bilateral_spec,
    border_index,
    cross_bilateral_spec,
    joint_bilateral_upsample_spec,
    low_resolution_position,
    nearest_low_resolution_index,
)
from ssao_ref.testing import strategies as sst

DTYPES = [np.float32, np.float64]
U64 = 2.0**-53
#: NumPy's exp in ulps (see the module docstring): 8 u relative.
EXP_ULPS = 4
#: The largest exponent with a normal float32 weight: exp(-87.3) is float32's smallest normal.
E_NORMAL_FLOAT32 = 87.0

#: Every path of the fast kernels: the default, one thread in tiles of one row, the thread pool
#: even on small images in tiles of 3 rows, one tile, the upsampler's gathers instead of the
#: lattice path, and the lattice path in tiles of one output pixel per phase.
TUNINGS = {
    "default": BilateralTuning(),
    "one-thread-1-row": BilateralTuning(threads=1, tile_rows=1),
    "pool-3-rows": BilateralTuning(threads=2, tile_rows_threaded=3, min_pixels_for_threads=0),
    "one-tile": BilateralTuning(threads=1, tile_rows=10**6),
    "gathers": BilateralTuning(upsample_lattice=False),
    "lattice-1-pixel": BilateralTuning(lattice_tile_pixels=1),
}


# ============================================================================ tolerances
def unit_roundoff(dtype) -> float:
    return float(np.finfo(dtype).eps) / 2.0


def gamma(k: int, u: float) -> float:
    return k * u / (1.0 - k * u)


def weight_error(dtype, E: float, S: float = 0.0) -> float:
    """``delta(E)``: the relative error of one weight ``exp(-E)`` (module docstring, 2)."""
    u = unit_roundoff(dtype)
    return u * (2 * EXP_ULPS + 4 + 10 * E + 4 * S * math.sqrt(E)) + U64 * (12 + 12 * E)


def sum_error(dtype, n: int) -> float:
    """The sums and the quotient in both, and the spec's rounding (module docstring, 1)."""
    u = unit_roundoff(dtype)
    return gamma(2 * n, u) + gamma(2 * n, U64) + (u if np.dtype(dtype) == np.float32 else 0.0)


def filter_tolerance(dtype, n: int, S: float = 0.0) -> float:
    """A filter with ``k(p) >= 1`` over a window of ``n`` pixels (module docstring, 3)."""
    u = unit_roundoff(dtype)
    a = u * (2 * EXP_ULPS + 4) + U64 * 12
    b = u * 10 + U64 * 12
    c = u * 4 * S
    per_weight = a + b / math.e + c / math.sqrt(2 * math.e)
    # exp(d) - 1 <= d (1 + d) for the largest relative error d of a normal float32 weight;
    # a subnormal or flushed weight is off by at most float32's smallest normal
    second_order = 1.0 + weight_error(dtype, E_NORMAL_FLOAT32, S)
    tiny = float(np.finfo(np.float32).tiny)
    return n * (per_weight * second_order + tiny) + sum_error(dtype, n)


def upsample_tolerance(dtype, n: int, E_max: float, S: float = 0.0, P: float = 0.0) -> float:
    """The upsampler: relative weight errors, ``E_max`` bounded by the inputs (docstring, 3)."""
    assert E_max < E_NORMAL_FLOAT32, "the inputs must keep every weight normal"
    d = weight_error(dtype, E_max, S) + P
    return d / (1.0 - d) + sum_error(dtype, n)


def window_size(radius: int, window: str = "square") -> int:
    return sum(1 for dy in range(-radius, radius + 1) for dx in range(-radius, radius + 1)
               if window == "square" or dy * dy + dx * dx <= radius * radius)


def cross_tolerance(image, depth, kw) -> float:
    """:func:`filter_tolerance` for ``cross_bilateral(image, depth, **kw)``."""
    radius, dtype = kw["radius"], image.dtype
    S = 0.0
    if kw.get("range") == "gaussian" and not kw.get("relative", True):
        finite = depth[np.isfinite(depth)]
        zmax = float(np.abs(finite).max()) if finite.size else 0.0
        S = zmax / (math.sqrt(2) * kw["sigma_range"]) * (1 + unit_roundoff(dtype))
    if kw.get("separable", False):
        return 2 * filter_tolerance(dtype, 2 * radius + 1, S)
    return filter_tolerance(dtype, window_size(radius, kw.get("window", "square")), S)


def bilateral_tolerance(image, kw) -> float:
    S = float(np.abs(image).max(initial=0.0)) / (math.sqrt(2) * kw["sigma_range"])
    S *= 1 + unit_roundoff(image.dtype)
    return filter_tolerance(image.dtype, window_size(kw["radius"], kw.get("window", "square")), S)


def upsample_bound(low, guide_low, guide_high, kw) -> float:
    """:func:`upsample_tolerance` for ``joint_bilateral_upsample(low, ...)``: ``E_max`` from
    the largest distance per axis (the spec's own positions) and the guides' range."""
    (h, w), (H, W) = low.shape, guide_high.shape
    radius, scale = kw.get("radius", 2), kw.get("scale")
    sigma_s = kw.get("sigma_spatial", 1.0)

    def reach(N, n):  # the farthest window sample from an output pixel's position, per axis
        return radius + max((abs(low_resolution_position(i, N, n, scale)
                                 - nearest_low_resolution_index(
                                     low_resolution_position(i, N, n, scale), n))
                             for i in range(N)), default=0)

    D_y, D_x = float(reach(H, h)), float(reach(W, w))
    E_d = (D_y**2 + D_x**2) / (2 * sigma_s**2)
    E_r = S = 0.0
    if kw.get("range") == "gaussian":
        z = np.concatenate([guide_low[np.isfinite(guide_low)], guide_high[np.isfinite(guide_high)]])
        if z.size:
            zmin, zmax = float(z.min()), float(z.max())
            diff = (zmax - zmin) / zmin if kw.get("relative", True) else zmax - zmin
            E_r = diff**2 / (2 * kw["sigma_range"] ** 2)
            if not kw.get("relative", True):
                S = zmax / (math.sqrt(2) * kw["sigma_range"]) * (1 + unit_roundoff(low.dtype))
    s = 1.0 if scale is None else scale
    du = 4 * U64 * (max(H, W) * s + max(h, w))
    P = 2 * max(D_y, D_x) * du / sigma_s**2
    n = (2 * radius + 1) ** 2
    return upsample_tolerance(low.dtype, n, E_d + E_r, S, P)


def assert_within(fast, spec, tol, what):
    assert fast.dtype == spec.dtype and fast.shape == spec.shape, what
    err = np.abs(fast.astype(np.float64) - spec.astype(np.float64))
    worst = np.unravel_index(np.argmax(err), err.shape) if err.size else None
    assert err.max(initial=0.0) <= tol, (
        f"{what}: |fast - spec| = {err.max():.3g} > {tol:.3g} at pixel {worst}")


# ============================================================================ scenes
SIZE = (25, 19)  # full resolution (W, H); odd sides: the half-resolution frame is wider

#: The filters on the scenes' occlusion: the lecture's bilateral filter, the cross filter with
#: the step (default relative, 5%), its Gaussian variants, and the blur stage's defaults (the
#: separable approximation). Each runs with every tuning of TUNINGS.
BILATERAL_CASES = [
    dict(radius=3, sigma_spatial=1.5, sigma_range=0.2),
    dict(radius=2, sigma_spatial=np.inf, sigma_range=0.1, window="disk", border="wrap"),
]
CROSS_CASES = [
    dict(radius=3, sigma_spatial=1.5, depth_threshold=0.05),
    dict(radius=2, sigma_spatial=1.0, depth_threshold=0.1, relative=False, border="symmetric"),
    dict(radius=3, sigma_spatial=2.0, range="gaussian", sigma_range=0.05, window="disk",
         border="edge"),
    dict(radius=2, sigma_spatial=1.0, range="gaussian", sigma_range=0.2, relative=False,
         border="wrap"),
    BlurParams().filter_kwargs(),  # the blur stage's default: separable, radius 7, 5%
    dict(BlurParams().filter_kwargs(), separable=False, radius=4),
]
#: The upsampler on the half-resolution occlusion: dual resolution's (lattice path), the
#: frame-aligned positions, an absolute threshold with a reflected border. Step ranges only:
#: a scene's depth ratios make a Gaussian's k_p underflow in float32 (not in the float64
#: spec), which the generated inputs below avoid by construction.
UPSAMPLE_CASES = [
    dict(radius=1, sigma_spatial=0.5, depth_threshold=0.05, scale=0.5),
    dict(radius=2, sigma_spatial=1.0, depth_threshold=0.05),
    dict(radius=2, sigma_spatial=0.7, depth_threshold=0.02, relative=False, border="reflect",
         scale=0.5),
]


@pytest.fixture(scope="module", params=ssao_ref.builtin_scene_names())
def scene_buffers(request):
    """A scene's HBAO occlusion and depth at full and half resolution."""
    sc = ssao_ref.builtin_scene(request.param)
    cam = sc.camera.resized(*SIZE)
    full = ssao_ref.rasterize(sc.mesh, cam)
    half = ssao_ref.rasterize(sc.mesh, cam.downsampled(2))
    return (request.param, ssao_ref.hbao(full), full.depth[0], ssao_ref.hbao(half),
            half.depth[0])


@pytest.mark.parametrize("dtype", DTYPES)
def test_filters_equal_the_spec_on_every_scene(scene_buffers, dtype):
    name, occ, depth, _, _ = scene_buffers
    occ, depth = occ.astype(dtype), depth.astype(dtype)
    for kw in BILATERAL_CASES:
        spec = bilateral_spec(occ, **kw)
        for tname, tuning in TUNINGS.items():
            assert_within(bilateral(occ, **kw, tuning=tuning), spec,
                          bilateral_tolerance(occ, kw), f"{name} bilateral {kw} {tname}")
    for kw in CROSS_CASES:
        spec = cross_bilateral_spec(occ, depth, **kw)
        for tname, tuning in TUNINGS.items():
            assert_within(cross_bilateral(occ, depth, **kw, tuning=tuning), spec,
                          cross_tolerance(occ, depth, kw), f"{name} cross {kw} {tname}")


@pytest.mark.parametrize("dtype", DTYPES)
def test_upsampler_equals_the_spec_on_every_scene(scene_buffers, dtype):
    name, _, depth, half_occ, half_depth = scene_buffers
    low, g_lo, g_hi = half_occ.astype(dtype), half_depth.astype(dtype), depth.astype(dtype)
    for kw in UPSAMPLE_CASES:
        spec = joint_bilateral_upsample_spec(low, g_lo, g_hi, **kw)
        tol = upsample_bound(low, g_lo, g_hi, kw)
        for tname, tuning in TUNINGS.items():
            assert_within(joint_bilateral_upsample(low, g_lo, g_hi, **kw, tuning=tuning), spec,
                          tol, f"{name} upsample {kw} {tname}")


def test_the_lattice_path_is_the_one_tested():
    # dual resolution's grid (factor 2 about the centre, odd sides) takes the lattice path, the
    # gathers tuning does not: both are compared with the spec above
    low, g_lo, g_hi = np.zeros((10, 13)), np.ones((10, 13)), np.ones((19, 25))
    for tuning, calls in ((TUNINGS["default"], 1), (TUNINGS["gathers"], 0)):
        with mock.patch.object(fast_module, "upsample_on_lattice",
                               wraps=fast_module.upsample_on_lattice) as lattice:
            joint_bilateral_upsample(low, g_lo, g_hi, **UPSAMPLE_CASES[0], tuning=tuning)
        assert lattice.call_count == calls


def test_the_comparison_detects_a_different_filter():
    # the tolerances are far below what a different statement changes: another border, the
    # separable approximation for the exact filter, another sigma, another upsampling window
    # (the separable filter is a different answer; it is tested against its own spec above)
    sc = ssao_ref.builtin_scene("default")
    cam = sc.camera.resized(*SIZE)
    full, half = ssao_ref.rasterize(sc.mesh, cam), ssao_ref.rasterize(sc.mesh, cam.downsampled(2))
    occ, depth, half_occ = ssao_ref.hbao(full), full.depth[0], ssao_ref.hbao(half)
    kw = CROSS_CASES[0]
    tol = cross_tolerance(occ, depth, kw)
    exact = cross_bilateral_spec(occ, depth, **kw)
    for other in (dict(kw, border="symmetric"), dict(kw, separable=True),
                  dict(kw, sigma_spatial=1.4), dict(kw, depth_threshold=0.04)):
        assert np.abs(cross_bilateral(occ, depth, **other) - exact).max() > tol, other
    kw = UPSAMPLE_CASES[0]
    up = joint_bilateral_upsample_spec(half_occ, half.depth[0], depth, **kw)
    for other in (dict(kw, radius=2), dict(kw, scale=None), dict(kw, sigma_spatial=0.45)):
        fast = joint_bilateral_upsample(half_occ, half.depth[0], depth, **other)
        assert np.abs(fast - up).max() > upsample_bound(half_occ, half.depth[0], depth, kw), other


# ============================================================================ generated inputs
radii = st.integers(0, 4)
sigmas = st.one_of(st.floats(0.3, 5.0), st.just(np.inf))
windows = st.sampled_from(["square", "disk"])
borders = st.sampled_from(list(BORDERS))
tunings = st.sampled_from(list(TUNINGS))
dtypes = st.sampled_from(DTYPES)
small = st.integers(1, 12)


@given(sst.images(height=small, width=small), dtypes, radii, sigmas,
       st.one_of(st.floats(0.01, 10.0), st.just(np.inf)), windows, borders, tunings)
def test_bilateral_equals_the_spec(image, dtype, radius, sigma_s, sigma_r, window, border,
                                   tname):
    image = image.astype(dtype)
    kw = dict(radius=radius, sigma_spatial=sigma_s, sigma_range=sigma_r, window=window,
              border=border)
    assert_within(bilateral(image, **kw, tuning=TUNINGS[tname]), bilateral_spec(image, **kw),
                  bilateral_tolerance(image, kw), f"{kw} {tname}")


@st.composite
def cross_cases(draw):
    """An occlusion image, its depth guide (slabs of a few levels, some empty) and the filter's
    parameters."""
    depth = draw(sst.depth_images(height=small, width=small))
    h, w = depth.shape
    dtype = draw(dtypes)
    image = draw(sst.images(height=st.just(h), width=st.just(w)))
    kw = dict(radius=draw(radii), sigma_spatial=draw(sigmas), relative=draw(st.booleans()),
              separable=draw(st.booleans()), window=draw(windows), border=draw(borders))
    if draw(st.booleans()):
        kw.update(range="step", depth_threshold=draw(st.sampled_from([0.0, 0.01, 0.05, 0.3, 2.0])))
    else:
        kw.update(range="gaussian", sigma_range=draw(st.sampled_from([0.1, 0.5, 3.0, np.inf])))
    return image.astype(dtype), depth.astype(dtype), kw


@given(cross_cases(), tunings)
def test_cross_bilateral_equals_the_spec(case, tname):
    image, depth, kw = case
    assert_within(cross_bilateral(image, depth, **kw, tuning=TUNINGS[tname]),
                  cross_bilateral_spec(image, depth, **kw), cross_tolerance(image, depth, kw),
                  f"{kw} {tname}")


@st.composite
def upsample_cases(draw):
    """A low-resolution image, both guides and the upsampler's parameters. Positions are exact
    in float64 (scale None on sides up to 20, see test_upsampler_window_centre..., or a dyadic
    scale); guides in [2, 3] and sigma_range >= 0.15, sigma_spatial >= 0.7, with at most 3
    clamped output pixels beyond the low image, keep E_max < 87 (module docstring, 3)."""
    dtype = draw(dtypes)
    h, w = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    mode = draw(st.sampled_from(["frame", "half", "dyadic"]))
    if mode == "frame":
        H, W, scale = draw(st.integers(h, 20)), draw(st.integers(w, 20)), None
    elif mode == "half":  # dual resolution's: h = ceil(H / 2)
        H = max(h, 2 * h - draw(st.integers(0, 1)))
        W = max(w, 2 * w - draw(st.integers(0, 1)))
        scale = 0.5
    else:  # dyadic scales: exact positions; scale 1 with H > h clamps the centres
        H, W = draw(st.integers(h, h + 3)), draw(st.integers(w, w + 3))
        scale = draw(st.sampled_from([1.0, 0.75, 0.25]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    low = rng.random((h, w))

    def guide(shape):  # slabs in [2, 3] with empty pixels
        d = draw(sst.depth_images(height=st.just(shape[0]), width=st.just(shape[1])))
        return np.where(np.isfinite(d), 2.0 + (d - 0.5) / 19.5, np.inf)

    g_lo = guide((h, w))
    if draw(st.booleans()):  # the full-resolution guide from the low one: many accepted
        ys = [nearest_low_resolution_index(low_resolution_position(i, H, h, scale), h)
              for i in range(H)]
        xs = [nearest_low_resolution_index(low_resolution_position(i, W, w, scale), w)
              for i in range(W)]
        g_hi = g_lo[np.ix_(ys, xs)] * (1.0 + 0.02 * rng.standard_normal((H, W)))
    else:
        g_hi = guide((H, W))
    kw = dict(radius=draw(st.integers(0, 2)), scale=scale, relative=draw(st.booleans()),
              sigma_spatial=draw(st.one_of(st.floats(0.7, 3.0), st.just(np.inf))),
              border=draw(borders))
    if draw(st.booleans()):
        kw.update(range="step", depth_threshold=draw(st.sampled_from([0.0, 0.01, 0.05, 0.3])))
    else:
        kw.update(range="gaussian", sigma_range=draw(st.sampled_from([0.15, 0.5, np.inf])))
    return low.astype(dtype), g_lo.astype(dtype), g_hi.astype(dtype), kw


@given(upsample_cases(), tunings)
def test_upsampler_equals_the_spec(case, tname):
    low, g_lo, g_hi, kw = case
    assert_within(joint_bilateral_upsample(low, g_lo, g_hi, **kw, tuning=TUNINGS[tname]),
                  joint_bilateral_upsample_spec(low, g_lo, g_hi, **kw),
                  upsample_bound(low, g_lo, g_hi, kw), f"{kw} {tname}")


# ============================================================================ the decisions
def exact_tie(dtype, z: float, threshold: float, relative: bool):
    """``(z_p, z_q)`` of ``dtype`` near ``z`` with ``z_q - z_p`` *exactly* the limit
    ``threshold * z_p`` (or ``threshold``) as the dtype rounds it, preferring one where that
    rounded limit is not the real one: there the dtype's decision (mix) and the real numbers'
    (reject) differ, as would a float64 evaluation or the division form ``|d| / Z_p``."""
    t = np.dtype(dtype).type
    fallback = None
    for j in range(400):
        z_p = t(z) * t(1 + j * 2.0**-20)
        limit = t(threshold) * z_p if relative else t(threshold)
        z_q = z_p + limit
        if z_q - z_p != limit:
            continue
        real = Fraction(threshold) * (Fraction(float(z_p)) if relative else 1)
        if Fraction(float(limit)) > real:
            return z_p, z_q
        fallback = fallback or (z_p, z_q)
    return fallback or (t(z), t(z) + (t(threshold) * t(z) if relative else t(threshold)))


@given(dtypes, st.sampled_from([0.0, 0.05, 0.1, 0.25, 1.0 / 3.0]), st.booleans(),
       st.floats(0.01, 20.0), st.integers(-2, 2), st.integers(-2, 2))
@example(np.float32, 0.25, True, 2.0, 0, 0)  # |Z_p - Z_q| = 0.5 = 0.25 * 2 exactly: mixes
@example(np.float32, 0.1, True, 3.0, 0, 1)
@example(np.float32, 0.1, False, 0.01, 0, 0)
@example(np.float64, 0.1, True, 1.0, 0, -1)
def test_step_range_at_the_threshold_equals_the_spec(dtype, threshold, relative, z, k1, k2):
    """Depths exactly on the threshold as the dtype rounds it (:func:`exact_tie`) and k ulps
    off it: the fast kernels take the spec's decisions (in the dtype, at the threshold they
    mix). Values 0, 1, 1/2 make a flipped decision change an output by >= 1/6, far above the
    tolerance."""
    t = np.dtype(dtype).type
    z_p, z_q = exact_tie(dtype, z, threshold, relative)
    limit = t(threshold) * z_p if relative else t(threshold)

    def off(value, k):  # k ulps away from value
        for _ in range(abs(k)):
            value = np.nextafter(value, t(np.inf) if k > 0 else t(-np.inf))
        return value

    depth = np.array([[off(z_p - limit, k2), z_p, off(z_q, k1)]], dtype)
    if relative and not (depth > 0).all():
        return
    image = np.array([[0.5, 0.0, 1.0]], dtype)
    kw = dict(radius=1, sigma_spatial=np.inf, depth_threshold=threshold, relative=relative)
    spec = cross_bilateral_spec(image, depth, **kw)
    assert_within(cross_bilateral(image, depth, **kw), spec, cross_tolerance(image, depth, kw),
                  f"{depth} {kw}")
    # the upsampler's step: the same rule on guide_high[p] - guide_low[q]
    g_hi = np.full((1, 3), z_p, dtype)
    up = joint_bilateral_upsample_spec(image, depth, g_hi, **kw)
    assert_within(joint_bilateral_upsample(image, depth, g_hi, **kw), up,
                  upsample_bound(image, depth, g_hi, kw), f"{depth} {kw}")


def test_step_range_mixes_at_the_threshold():
    # the spec's statement itself: exactly at the threshold the pixels mix, one ulp beyond not
    # (two pixels, radius 1, a box: with the reflected border each sees the other twice)
    kw = dict(radius=1, sigma_spatial=np.inf, depth_threshold=0.25)
    image = np.array([[0.0, 1.0]])
    out = cross_bilateral_spec(image, np.array([[2.0, 2.5]]), **kw)  # |2 - 2.5| = 0.25 * 2
    np.testing.assert_allclose(out, [[2 / 3, 1 / 3]], rtol=1e-15)
    out = cross_bilateral_spec(image, np.array([[2.0, np.nextafter(2.5, 3.0)]]), **kw)
    assert out[0, 0] == 0.0  # 2 rejects 2.5 + 1 ulp ...
    assert out[0, 1] == pytest.approx(1 / 3, rel=1e-15)  # ... which accepts 2 (limit 0.625)


# ============================================================================ the spec's pieces
def test_border_index_is_numpy_pad():
    # the spec's borders are numpy.pad's modes (as the fast kernels' docstrings say), also far
    # beyond the image (windows wider than the image)
    for border in BORDERS:
        for n in range(1, 7):
            for r in range(0, 15):
                expected = np.pad(np.arange(n), r, mode=border)
                got = [border_index(i, n, border) for i in range(-r, n + r)]
                assert got == expected.tolist(), (border, n, r)


def test_upsampler_window_centre_is_the_spec_on_small_sides():
    # a radius-0 window returns low[round(p_low)] (as f S / f, to an ulp): with low = its own
    # column index the fast kernel shows its window centre. On sides up to 32 (the generated
    # inputs' domain) and at the dyadic scales it is the spec's (exact positions, ties up)
    for H in range(1, 33):
        for h in range(1, H + 1):
            low = np.arange(h, dtype=np.float64)[None]
            for scale in (None, 0.5, 1.0, 0.75, 0.25):
                centres = joint_bilateral_upsample(low, np.ones((1, h)), np.ones((1, H)),
                                                   radius=0, depth_threshold=0.0, scale=scale)
                expected = [nearest_low_resolution_index(low_resolution_position(x, H, h, scale),
                                                         h) for x in range(H)]
                assert np.rint(centres[0]).tolist() == expected, (h, H, scale)


def test_upsampler_window_centre_at_an_exact_tie_on_larger_sides():
    """Found by this file: the fast kernel computed p_low = (y + 0.5) (h / H) - 0.5 in float64,
    and at an exact tie (14.5) the rounded h / H put it below (14.499999999999998), centring
    the window on 14, not on round(14.5) = 15 as documented; it now rounds in integers."""
    h, H, y = 18, 33, 27  # the smallest sides where it happens (and e.g. (2, 49), (6, 47))
    assert low_resolution_position(y, H, h, None) == 14.5
    low = np.arange(h, dtype=np.float64)[:, None]
    centres = joint_bilateral_upsample(low, np.ones((h, 1)), np.ones((H, 1)), radius=0,
                                       depth_threshold=0.0)
    spec_centre = nearest_low_resolution_index(low_resolution_position(y, H, h, None), h)
    assert spec_centre == 15
    assert np.rint(centres[y, 0]) == spec_centre  # the fast kernel's is 14


def test_spec_keeps_the_dtype_and_the_empty_pixels():
    depth = np.array([[1.0, np.inf], [1.0, 1.0]])
    occ = np.array([[0.2, 0.7], [0.4, 0.6]], np.float32)
    out = cross_bilateral_spec(occ, depth, radius=1, sigma_spatial=np.inf, depth_threshold=0.1)
    assert out.dtype == np.float32
    assert out[0, 1] == np.float32(0.7)  # an empty centre keeps its value (k(p) = 0)
    other = cross_bilateral_spec(np.where(np.isinf(depth), 0.9, occ), depth, radius=1,
                                 sigma_spatial=np.inf, depth_threshold=0.1)
    covered = np.isfinite(depth)
    np.testing.assert_array_equal(out[covered], other[covered])  # the empty pixel gives nothing
    up = joint_bilateral_upsample_spec(occ, depth, np.full((4, 4), np.inf), depth_threshold=0.1)
    assert up.dtype == np.float32 and not up.any()  # empty output pixels are 0
