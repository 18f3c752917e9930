"""Specification of the bilateral filters: the lecture's double sums, one output pixel at a time.

The lecture (VGP353 week 9, ``shared/seed/000_eaefef7434157f96.txt``), slides "Bilateral
Filtering":

    A_p  = (1 / k(p)) sum_{p' in Omega} g_d(p' - p) g_r(A_p - A_p') A_p'
    k(p) =            sum_{p' in Omega} g_d(p' - p) g_r(A_p - A_p')

"g_d sets the filter weight based on the image space distance: the usual Gaussian filter
coefficients; g_r sets the filter weight based on the distance between the pixel values"
(:func:`bilateral_spec`). For SSAO, "change the definition of g_r [...] return 0 if the
parameter is above some threshold or 1 otherwise", on the depth ``Z``:

    A_p  = (1 / k(p)) sum_{p' in Omega} g_d(p' - p) g_r(Z_p - Z_p') A_p'

(:func:`cross_bilateral_spec`; Petschnigg et al. 2004). The upscale step of "Dual Resolution"
is Kopf et al. 2007's joint bilateral upsampling (:func:`joint_bilateral_upsample_spec`).

Each function below is one line of the slides or one deviation from them; a deviation (a
threshold or a Gaussian ``g_r`` on depth, empty pixels, borders, ``k(p) = 0``, the separable
approximation, the upsampler's positions) has its own function and says so. Values are summed
in Python floats (float64) and the result is stored in the image's dtype; only the step
``g_r`` is evaluated in the image's dtype (:func:`step_range`). These are the statements that
:mod:`ssao_ref.methods.bilateral` is tested against (``tests/spec/test_bilateral_spec.py``);
they are slow (pure Python loops) and meant for small images.

Examples
--------
>>> import numpy as np
>>> depth = np.array([[1.0, 1.0, 2.0, 2.0]])
>>> occ = np.array([[0.2, 0.4, 0.8, 0.8]])
>>> out = cross_bilateral_spec(occ, depth, radius=1, sigma_spatial=np.inf, depth_threshold=0.1)
>>> out.round(4).tolist()   # nothing crosses the depth edge; x = 0 sees x = 1 twice (reflect)
[[0.3333, 0.3, 0.8, 0.8]]
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .._validation import as_float_array

__all__ = [
    # the public statements, mirroring ssao_ref.methods.bilateral
    "bilateral_spec",
    "cross_bilateral_spec",
    "joint_bilateral_upsample_spec",
    # the slides' terms and one output pixel
    "g_d",
    "g_r",
    "bilateral_pixel",
    "cross_bilateral_pixel",
    "joint_bilateral_upsample_pixel",
    # the deviations, one function each
    "step_range",
    "gaussian_depth_range",
    "empty_pixels_give_no_weight",
    "empty_output_pixel",
    "border_index",
    "window_offsets",
    "normalise",
    "separable_approximation",
    "low_resolution_position",
    "nearest_low_resolution_index",
]

BORDERS = ("reflect", "symmetric", "edge", "wrap")
WINDOWS = ("square", "disk")
RANGES = ("step", "gaussian")


# ============================================================================ the slide's terms
def g_d(dy, dx, sigma_spatial: float) -> float:
    """Slide "Bilateral Filtering": "g_d [...] is the usual Gaussian filter coefficients",
    ``exp(-|p' - p|^2 / (2 sigma_s^2))`` of the offset ``p' - p = (dy, dx)`` (in pixels; may be
    fractional). Its normalising constant is left out: it cancels in ``1 / k(p)``.
    ``sigma_spatial = inf`` gives 1 (a box).

    Parameters
    ----------
    dy, dx : float
        The offset ``p' - p`` (pixels, row and column).
    sigma_spatial : float
        The Gaussian's standard deviation ``sigma_s`` (pixels, > 0; ``inf`` allowed).

    Returns
    -------
    float
        The weight, in ``(0, 1]``.
    """
    return math.exp(-(dy * dy + dx * dx) / (2.0 * sigma_spatial * sigma_spatial))


def g_r(a_p: float, a_q: float, sigma_range: float) -> float:
    """Slide "Bilateral Filtering": ``g_r(A_p - A_p')``, "based on the distance between the pixel
    values": the Gaussian ``exp(-(A_p - A_p')^2 / (2 sigma_r^2))`` (Tomasi and Manduchi).
    ``sigma_range = inf`` gives 1.

    Parameters
    ----------
    a_p, a_q : float
        The centre's value ``A_p`` and the neighbour's ``A_p'``.
    sigma_range : float
        The Gaussian's standard deviation ``sigma_r`` (image units, > 0; ``inf`` allowed).

    Returns
    -------
    float
        The weight, in ``[0, 1]``.
    """
    diff = a_p - a_q
    return math.exp(-diff * diff / (2.0 * sigma_range * sigma_range))


# ============================================================================ deviations
def is_empty(z) -> bool:
    """Deviation (empty pixels, DESIGN.md): a pixel whose depth is ``inf`` shows no surface."""
    return math.isinf(z)


def empty_pixels_give_no_weight(z_p, z_q) -> bool:
    """Deviation: a neighbour or a centre without a surface takes part in no sum, whatever
    ``g_r`` would say: ``g_r = 0`` when ``Z_p`` or ``Z_p'`` is empty. So an empty centre has
    ``k(p) = 0`` (:func:`normalise`).

    Parameters
    ----------
    z_p, z_q : float
        The depths of the centre ``Z_p`` and of the neighbour ``Z_p'`` (inf: empty).

    Returns
    -------
    bool
        True when either is empty (the pair's weight is then 0).
    """
    return is_empty(z_p) or is_empty(z_q)


def step_range(z_p, z_q, depth_threshold: float, relative: bool) -> float:
    """Slide "Bilateral Filtering" (for 3D images): "have g_r return 0 if the parameter is above
    some threshold or 1 otherwise", the parameter being ``Z_p - Z_p'``.

    Details the slide leaves open, each a choice of this specification:

    - *at* the threshold the pixels still mix ("at most ``depth_threshold``": ``<=``);
    - the slide's parameter is the difference itself (``relative=False``); ``relative=True``,
      the documented default of :func:`ssao_ref.cross_bilateral` and of the upsampler,
      measures it relative to the centre, ``|Z_p - Z_p'| / Z_p``, written as
      ``|Z_p - Z_p'| <= threshold * Z_p`` (``Z_p > 0``);
    - the comparison is made in the image's float dtype, as a shader compares floats:
      ``z_p`` and ``z_q`` are numpy scalars of that dtype (the guide is converted to it), the
      threshold is rounded to it, ``Z_p - Z_p'`` and ``threshold * Z_p`` are rounded to it.
      The decision is then a property of the stored numbers, not of a precision chosen here.

    Parameters
    ----------
    z_p, z_q : numpy floating scalar
        The depths of the centre ``Z_p`` (> 0) and of the neighbour ``Z_p'``, in the image's
        dtype.
    depth_threshold : float
        The threshold: a depth difference (``relative=False``) or a fraction of ``Z_p``.
    relative : bool
        Measure the difference relative to ``Z_p``.

    Returns
    -------
    float
        1.0 when the pixels mix, else 0.0.
    """
    dtype = type(z_p)
    limit = dtype(depth_threshold) * z_p if relative else dtype(depth_threshold)
    return 1.0 if abs(z_p - z_q) <= limit else 0.0


def gaussian_depth_range(z_p, z_q, sigma_range: float, relative: bool) -> float:
    """Deviation (opt-in, ``range="gaussian"``): the Gaussian ``g_r`` of the bilateral slide
    applied to the depth difference instead of the step, ``exp(-d^2 / (2 sigma_r^2))`` with
    ``d = Z_p - Z_p'`` or, if ``relative``, ``d = (Z_p - Z_p') / Z_p``.

    Parameters
    ----------
    z_p, z_q : float
        The depths of the centre ``Z_p`` (> 0) and of the neighbour ``Z_p'``.
    sigma_range : float
        The Gaussian's standard deviation, in depth units or (``relative``) as a fraction of
        ``Z_p``.
    relative : bool
        Measure the difference relative to ``Z_p``.

    Returns
    -------
    float
        The weight, in ``[0, 1]``.
    """
    d = float(z_p) - float(z_q)
    if relative:
        d /= float(z_p)
    return math.exp(-d * d / (2.0 * sigma_range * sigma_range))


def depth_range(z_p, z_q, rule) -> float:
    """``g_r(Z_p - Z_p')`` of the cross filter: 0 for an empty pixel
    (:func:`empty_pixels_give_no_weight`), else the step or the Gaussian. ``rule`` is
    ``(kind, parameter, relative)``."""
    if empty_pixels_give_no_weight(z_p, z_q):
        return 0.0
    kind, parameter, relative = rule
    if kind == "step":
        return step_range(z_p, z_q, parameter, relative)
    return gaussian_depth_range(z_p, z_q, parameter, relative)


def border_index(i: int, n: int, border: str) -> int:
    """Deviation (borders): the image pixel that stands for index ``i`` of an axis of ``n``
    pixels when ``i`` is outside ``[0, n)``; both the value and the guide are read there.
    ``numpy.pad``'s modes: ``"reflect"`` mirrors about the edge pixel without repeating it
    (d c b | a b c d | c b a), ``"symmetric"`` repeats it (c b a | a b c d | d c b), ``"edge"``
    clamps, ``"wrap"`` is periodic; far outside, the mirror images repeat periodically.

    Parameters
    ----------
    i : int
        The index along the axis (any integer).
    n : int
        The axis' number of pixels (>= 1).
    border : {"reflect", "symmetric", "edge", "wrap"}
        The rule.

    Returns
    -------
    int
        The index in ``[0, n)`` read.
    """
    if 0 <= i < n:
        return i
    if border == "edge":
        return min(max(i, 0), n - 1)
    if border == "wrap":
        return i % n
    if border == "symmetric":
        j = i % (2 * n)
        return j if j < n else 2 * n - 1 - j
    if n == 1:  # "reflect" on one pixel: nothing to mirror
        return 0
    j = i % (2 * (n - 1))
    return j if j < n else 2 * (n - 1) - j


def window_offsets(radius: int, window: str) -> list[tuple[int, int]]:
    """``Omega``: the offsets ``p' - p`` with ``max(|dy|, |dx|) <= radius`` (``"square"``) or,
    a deviation that OpenCV's filters make, only those with ``dy^2 + dx^2 <= radius^2``
    (``"disk"``).

    Parameters
    ----------
    radius : int
        The window's half-size (pixels, >= 0).
    window : {"square", "disk"}
        Its shape.

    Returns
    -------
    list of tuple of 2 ints
        The offsets ``(dy, dx)``, row by row.
    """
    return [(dy, dx) for dy in range(-radius, radius + 1) for dx in range(-radius, radius + 1)
            if window == "square" or dy * dy + dx * dx <= radius * radius]


def normalise(total: float, k: float, fallback: float) -> float:
    """``(1 / k(p)) sum ...``; deviation: where ``k(p) = 0`` (nothing took part, e.g. an empty
    centre) the slide's quotient is undefined and ``fallback`` is returned instead: the centre's
    own value for the filters, the nearest low-resolution value for the upsampler.

    Parameters
    ----------
    total : float
        The weighted sum of the values.
    k : float
        ``k(p)``, the sum of the weights (>= 0).
    fallback : float
        The value returned when ``k(p) = 0``.

    Returns
    -------
    float
        The filtered value.
    """
    return total / k if k > 0 else fallback


def separable_approximation(filter_pass, image, radius: int):
    """Deviation (opt-in, ``separable=True``; the ``blur`` stage's default): slide "Is this a
    separable filter? Technically it isn't due to the g_r term. Many uses of bilateral filter can
    treat it as separable without noticeable side-effects: SSAO being one of those uses!".
    A horizontal 1-D pass over ``image``, then a vertical 1-D pass over its output:
    ``filter_pass(values, offsets)`` is the cross filter of ``values`` over the window
    ``offsets`` (the same guide and ``g_r`` in both passes, each pixel of each pass its own
    ``k(p)``; where it is 0 the pixel keeps its value from the previous pass).

    Parameters
    ----------
    filter_pass : callable
        ``filter_pass(values, offsets) -> (H, W) float64 array``, one pass of the cross filter.
    image : (H, W) array
        The image filtered.
    radius : int
        The window's half-size (pixels) along each axis.

    Returns
    -------
    (H, W) float64 array
        The image after both passes.
    """
    horizontal = filter_pass(image, [(0, d) for d in range(-radius, radius + 1)])
    return filter_pass(horizontal, [(d, 0) for d in range(-radius, radius + 1)])


# ============================================================================ the filters
def bilateral_pixel(A, y: int, x: int, offsets, sigma_spatial, sigma_range, border) -> float:
    """``A_p`` at ``p = (y, x)``: the slide's double sum, term by term.

    Parameters
    ----------
    A : (H, W) float array
        The image.
    y, x : int
        The output pixel ``p``.
    offsets : list of tuple of 2 ints
        The window ``Omega`` (:func:`window_offsets`).
    sigma_spatial : float
        :func:`g_d`'s standard deviation (pixels).
    sigma_range : float
        :func:`g_r`'s standard deviation (image units).
    border : {"reflect", "symmetric", "edge", "wrap"}
        :func:`border_index`'s rule.

    Returns
    -------
    float
        The filtered value (float64).
    """
    H, W = A.shape
    A_p = float(A[y, x])
    total = k = 0.0
    for dy, dx in offsets:  # p' in Omega
        A_q = float(A[border_index(y + dy, H, border), border_index(x + dx, W, border)])
        weight = g_d(dy, dx, sigma_spatial) * g_r(A_p, A_q, sigma_range)
        total += weight * A_q  # sum g_d g_r A_p'
        k += weight  # k(p) = sum g_d g_r
    return normalise(total, k, A_p)  # k(p) >= 1: g_d(0) g_r(0) = 1


def cross_bilateral_pixel(A, Z, y: int, x: int, offsets, sigma_spatial, rule, border) -> float:
    """``A_p`` at ``p = (y, x)`` with ``g_r`` on the depth ``Z`` (``depth_range``).

    Parameters
    ----------
    A : (H, W) float array
        The image filtered.
    Z : (H, W) float array
        The depth guide, in ``A``'s dtype (inf: empty).
    y, x : int
        The output pixel ``p``.
    offsets : list of tuple of 2 ints
        The window ``Omega`` (:func:`window_offsets`).
    sigma_spatial : float
        :func:`g_d`'s standard deviation (pixels).
    rule : tuple
        ``(kind, parameter, relative)``: ``kind`` ``"step"`` (:func:`step_range`, the
        parameter the depth threshold) or ``"gaussian"`` (:func:`gaussian_depth_range`, the
        parameter ``sigma_range``).
    border : {"reflect", "symmetric", "edge", "wrap"}
        :func:`border_index`'s rule.

    Returns
    -------
    float
        The filtered value (float64); ``A_p`` itself when ``k(p) = 0``.
    """
    H, W = A.shape
    Z_p = Z[y, x]
    total = k = 0.0
    for dy, dx in offsets:  # p' in Omega
        qy, qx = border_index(y + dy, H, border), border_index(x + dx, W, border)
        weight = g_d(dy, dx, sigma_spatial) * depth_range(Z_p, Z[qy, qx], rule)
        total += weight * float(A[qy, qx])
        k += weight
    return normalise(total, k, float(A[y, x]))  # k(p) = 0: an empty centre keeps its value


def per_pixel(shape, pixel) -> np.ndarray:
    """The image ``pixel(y, x)`` for every output pixel, one at a time, kept in float64 (the
    Python floats of the sums, unrounded); the public functions round it once to the image's
    dtype."""
    H, W = shape
    return np.array([[pixel(y, x) for x in range(W)] for y in range(H)],
                    dtype=np.float64).reshape(H, W)


def bilateral_spec(image, *, radius, sigma_spatial, sigma_range, window="square",
                   border="reflect") -> np.ndarray:
    """The lecture's bilateral filter, per pixel (mirrors :func:`ssao_ref.bilateral`).

    Parameters
    ----------
    image : (H, W) float32 or float64
        Float32 and float64 are kept; other real dtypes become float32.
    radius : int
        Half-size of the window ``Omega`` (:func:`window_offsets`).
    sigma_spatial, sigma_range : float
        Standard deviations of :func:`g_d` (pixels) and :func:`g_r` (image units); ``inf``
        allowed.
    window : {"square", "disk"}
        The shape of ``Omega`` (:func:`window_offsets`).
    border : {"reflect", "symmetric", "edge", "wrap"}
        :func:`border_index`.

    Returns
    -------
    (H, W) ndarray
        The filtered image, in the image's dtype.
    """
    A = as_float_array(image, "image")
    _check(A, radius, window, border)
    offsets = window_offsets(radius, window)
    return per_pixel(A.shape, lambda y, x: bilateral_pixel(
        A, y, x, offsets, sigma_spatial, sigma_range, border)).astype(A.dtype)


def cross_bilateral_spec(occlusion, depth, *, radius, sigma_spatial, range="step",
                         depth_threshold=None, sigma_range=None, relative=True,
                         separable=False, window="square", border="reflect") -> np.ndarray:
    """The lecture's depth-aware bilateral filter, per pixel (mirrors
    :func:`ssao_ref.cross_bilateral`).

    Parameters
    ----------
    occlusion : (H, W) float32 or float64
        ``A``, the image filtered.
    depth : (H, W) float
        ``Z``, the guide, converted to ``occlusion``'s dtype; ``inf`` where empty.
    radius, sigma_spatial, window, border
        As in :func:`bilateral_spec`.
    range : {"step", "gaussian"}
        :func:`step_range` with ``depth_threshold``, or :func:`gaussian_depth_range` with
        ``sigma_range``.
    depth_threshold : float
        The step's threshold (``range="step"``): a depth difference, or with ``relative`` a
        fraction of ``Z_p``.
    sigma_range : float
        The Gaussian's standard deviation (``range="gaussian"``), in the same units.
    relative : bool
        Measure ``Z_p - Z_p'`` relative to ``Z_p``.
    separable : bool
        :func:`separable_approximation` (two 1-D passes; ``window`` is then irrelevant).

    Returns
    -------
    (H, W) ndarray
        The filtered occlusion, in ``occlusion``'s dtype.
    """
    A = as_float_array(occlusion, "occlusion")
    Z = as_float_array(depth, "depth", dtype=A.dtype)
    _check(A, radius, window, border)
    if Z.shape != A.shape or range not in RANGES:
        raise ValueError(f"depth must have shape {A.shape} and range be one of {RANGES}")
    rule = (range, depth_threshold if range == "step" else sigma_range, bool(relative))

    def filter_pass(values, offsets):  # one pass of the filter over ``values``, guide Z
        return per_pixel(A.shape, lambda y, x: cross_bilateral_pixel(
            values, Z, y, x, offsets, sigma_spatial, rule, border))

    if separable:
        return separable_approximation(filter_pass, A, radius).astype(A.dtype)
    return filter_pass(A, window_offsets(radius, window)).astype(A.dtype)


# ============================================================================ the upsampler
def low_resolution_position(i: int, n_high: int, n_low: int, scale) -> Fraction:
    """Kopf et al. 2007, ``p_down``: the low-resolution coordinate of output pixel ``i``'s
    centre along one axis, exactly (a rational number): ``(i + 1/2 - N/2) s + n/2 - 1/2`` for
    ``N`` output and ``n`` low-resolution pixels, ``s = scale`` (low-resolution pixels per
    output pixel, about the common image centre) or, for ``scale=None``, ``s = n / N`` (both
    images span the same frame: ``(i + 1/2) n / N - 1/2``). Low-resolution pixel ``q`` has its
    centre at coordinate ``q``.

    Parameters
    ----------
    i : int
        The output pixel's index along the axis.
    n_high : int
        ``N``, the output's pixels along the axis.
    n_low : int
        ``n``, the low-resolution pixels along the axis.
    scale : float or None
        ``s``, low-resolution pixels per output pixel; None for ``n / N``.

    Returns
    -------
    fractions.Fraction
        ``p_down`` along the axis.
    """
    s = Fraction(n_low, n_high) if scale is None else Fraction(scale)
    return (i + Fraction(1, 2) - Fraction(n_high, 2)) * s + Fraction(n_low, 2) - Fraction(1, 2)


def nearest_low_resolution_index(u: Fraction, n_low: int) -> int:
    """``round(p_down)`` along one axis, the centre of the window: ``floor(u + 1/2)``, ties
    (exactly half-way between two low-resolution centres) rounding up. Deviation (borders): a
    position beyond the low-resolution image (only possible with an explicit ``scale``) is
    clamped to its first or last pixel.

    Parameters
    ----------
    u : fractions.Fraction
        ``p_down`` along the axis (:func:`low_resolution_position`).
    n_low : int
        The low-resolution pixels along the axis.

    Returns
    -------
    int
        The window's centre index, in ``[0, n_low)``.
    """
    return min(max(math.floor(u + Fraction(1, 2)), 0), n_low - 1)


def empty_output_pixel() -> float:
    """Deviation (empty pixels, DESIGN.md): an output pixel without a surface (``guide_high``
    is ``inf``) has occlusion 0, whatever its neighbours hold."""
    return 0.0


def joint_bilateral_upsample_pixel(S, I_low, I_high, y: int, x: int, radius: int,
                                   sigma_spatial, rule, border, scale) -> float:
    """Kopf et al. 2007, eq. (2), at output pixel ``p = (y, x)``:

        S~_p = (1 / k_p) sum_{q_down in Omega} S_{q_down} f(||p_down - q_down||)
                                                g(I~_p - I_{q_down})

    ``S`` the low-resolution image, ``I_low`` its guide, ``I_high`` the full-resolution guide
    (``I~``), ``f`` the Gaussian :func:`g_d` of the fractional distance, ``g`` the cross
    filter's ``depth_range`` with the full-resolution depth at the centre.

    Parameters
    ----------
    S : (h, w) float array
        The low-resolution image.
    I_low : (h, w) float array
        Its depth guide, in ``S``'s dtype (inf: empty).
    I_high : (H, W) float array
        The output-resolution depth guide (inf: empty).
    y, x : int
        The output pixel ``p``.
    radius : int
        The window's half-size in low-resolution pixels.
    sigma_spatial : float
        ``f``'s standard deviation in low-resolution pixels.
    rule : tuple
        ``(kind, parameter, relative)``, as in :func:`cross_bilateral_pixel`.
    border : {"reflect", "symmetric", "edge", "wrap"}
        :func:`border_index`'s rule on the low-resolution image and guide.
    scale : float or None
        :func:`low_resolution_position`'s ``scale``.

    Returns
    -------
    float
        The upsampled value (float64); 0 for an empty output pixel.
    """
    h, w = S.shape
    H, W = I_high.shape
    I_p = I_high[y, x]
    if is_empty(I_p):
        return empty_output_pixel()
    u_y, u_x = low_resolution_position(y, H, h, scale), low_resolution_position(x, W, w, scale)
    c_y, c_x = nearest_low_resolution_index(u_y, h), nearest_low_resolution_index(u_x, w)
    total = k = 0.0
    for o_y in range(-radius, radius + 1):  # q_down in Omega: (2 radius + 1)^2 pixels
        for o_x in range(-radius, radius + 1):
            q_y, q_x = c_y + o_y, c_x + o_x
            r_y, r_x = border_index(q_y, h, border), border_index(q_x, w, border)
            weight = (g_d(float(u_y - q_y), float(u_x - q_x), sigma_spatial)
                      * depth_range(I_p, I_low[r_y, r_x], rule))
            total += weight * float(S[r_y, r_x])
            k += weight
    # k_p = 0: every neighbour rejected (what dual resolution recomputes): the nearest value
    return normalise(total, k, float(S[c_y, c_x]))


def joint_bilateral_upsample_spec(low, guide_low, guide_high, *, radius=2, sigma_spatial=1.0,
                                  range="step", depth_threshold=None, sigma_range=None,
                                  relative=True, border="edge", scale=None) -> np.ndarray:
    """Joint bilateral upsampling, per output pixel (mirrors
    :func:`ssao_ref.joint_bilateral_upsample`).

    Parameters
    ----------
    low : (h, w) float32 or float64
        ``S``, the low-resolution image.
    guide_low : (h, w) float
        ``I``, its guide (depth), converted to ``low``'s dtype; ``inf`` where empty.
    guide_high : (H, W) float
        ``I~``, the output-resolution guide, ``H >= h``, ``W >= w``; ``inf`` where empty.
    radius : int
        Half-size of the window in low-resolution pixels.
    sigma_spatial : float
        Standard deviation of ``f`` in low-resolution pixels.
    range, depth_threshold, sigma_range, relative
        ``g``, as in :func:`cross_bilateral_spec`.
    border : {"reflect", "symmetric", "edge", "wrap"}
        :func:`border_index` on the low-resolution image and guide.
    scale : float, optional
        :func:`low_resolution_position`.

    Returns
    -------
    (H, W) ndarray
        The upsampled image, in ``low``'s dtype.
    """
    S = as_float_array(low, "low")
    I_low = as_float_array(guide_low, "guide_low", dtype=S.dtype)
    I_high = as_float_array(guide_high, "guide_high", dtype=S.dtype)
    _check(S, radius, "square", border)
    (h, w), (H, W) = S.shape, I_high.shape
    if I_low.shape != S.shape or H < h or W < w or range not in RANGES:
        raise ValueError(f"guide_low must have shape {S.shape}, guide_high be at least as "
                         f"large, range one of {RANGES}")
    rule = (range, depth_threshold if range == "step" else sigma_range, bool(relative))
    return per_pixel((H, W), lambda y, x: joint_bilateral_upsample_pixel(
        S, I_low, I_high, y, x, radius, sigma_spatial, rule, border, scale)).astype(S.dtype)


def _check(A, radius, window, border) -> None:
    if A.ndim != 2:
        raise ValueError(f"the image must be 2-D (H, W), got shape {A.shape}")
    if int(radius) != radius or radius < 0 or window not in WINDOWS or border not in BORDERS:
        raise ValueError(f"radius must be an integer >= 0, window one of {WINDOWS}, border one "
                         f"of {BORDERS}; got {radius!r}, {window!r}, {border!r}")
