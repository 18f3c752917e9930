"""Bilateral filtering: the lecture's filter, its depth-aware cross form, and joint upsampling.

The lecture (VGP353 week 9, "Bilateral Filtering") defines

    A_p = (1 / k(p)) sum_{p' in Omega} g_d(p' - p) g_r(A_p - A_p') A_p'
    k(p) = sum_{p' in Omega} g_d(p' - p) g_r(A_p - A_p')

with ``g_d`` the usual Gaussian of the image-space distance and ``g_r`` a weight of the
difference of pixel *values* (:func:`bilateral`). For SSAO it changes ``g_r`` to look at the
depth instead, and to be a step: 1 when the depth difference is under a threshold, else 0
(:func:`cross_bilateral`, the cross/joint bilateral filter of Petschnigg et al. 2004). "Is this
a separable filter? Technically it isn't due to the g_r term. [...] SSAO [can] treat it as
separable": ``separable=True`` runs a horizontal pass and then a vertical one with the same
guide. :func:`joint_bilateral_upsample` is Kopf et al. 2007's joint bilateral upsampling, the
upscale step of the lecture's "Dual Resolution" slides.

Implementation: every kernel is a loop over the window offsets ``(dy, dx)`` (never over
pixels), on bands of rows small enough for the work arrays to stay in the L2 cache, with
in-place ufuncs on the flattened padded image (where each offset is a contiguous slice); the
bands are independent and run on a small thread pool (NumPy's ufuncs release the GIL).
Banding and threads do not change a single bit of the result.

Empty pixels (guide depth ``inf``) neither give nor take weight. The normaliser ``k(p)`` is 0
only at an empty centre (a covered centre always accepts itself, ``g_d(0) g_r(0) = 1``); there
the centre value is kept.

References: the VGP353 week 9 lecture notes (``shared/seed/000_eaefef7434157f96.txt``), slides
"Bilateral Filtering" and "Dual Resolution"; Petschnigg et al. 2004; Kopf et al. 2007.
"""

from __future__ import annotations

import dataclasses
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .._validation import (
    as_float_array,
    check_bool,
    check_choice,
    check_finite,
    check_int,
    check_real,
    check_tuning,
    count_and_first,
)

__all__ = [
    "bilateral",
    "cross_bilateral",
    "joint_bilateral_upsample",
    "BilateralTuning",
    "BlurParams",
    "SIGMA_SPATIAL_MIN",
]

#: Border modes: ``numpy.pad`` names that need no fill value. ``"reflect"`` mirrors about the
#: edge pixel without repeating it (d c b | a b c d | c b a), which is OpenCV's
#: BORDER_REFLECT_101 and scipy.ndimage's "mirror"; ``"symmetric"`` repeats it (BORDER_REFLECT);
#: ``"edge"`` clamps (BORDER_REPLICATE, a GPU sampler's CLAMP_TO_EDGE); ``"wrap"`` is periodic.
BORDERS = ("reflect", "symmetric", "edge", "wrap")
#: Window shapes: every offset with max(|dy|, |dx|) <= radius, or only those with
#: dy^2 + dx^2 <= radius^2 (OpenCV's bilateral filters use the disk).
WINDOWS = ("square", "disk")
#: Range weights of the cross filter: the lecture's step, or a Gaussian.
RANGES = ("step", "gaussian")

#: Threads for the tile pool by default: NumPy ufuncs release the GIL, so tiles run in
#: parallel; two at most, since every call hands the GIL over, which limits the scaling (not
#: measured beyond two cores).
_DEFAULT_THREADS = max(1, min(os.cpu_count() or 1, 2))


@dataclass(frozen=True)
class BilateralTuning:
    """How the filters split their work into tiles and threads; never what they compute.

    Banding and threads do not change a single bit of the result (each output pixel's sums run
    over the window offsets in one order, whatever tile it falls in); the defaults are the
    fastest measured on the reference machine (a shared 2-core VM).

    Parameters
    ----------
    tile_rows : int
        Rows per tile on one thread: the five or six float32 work arrays of 32 x 1038 (130 KiB
        each) and the rows they read stay within a core's 2 MiB L2 cache.
    tile_rows_threaded : int
        Rows per tile on the thread pool: larger, because the workers hand the GIL over around
        every NumPy call, which costs ~10 us on the reference machine (estimated from the
        2-thread slowdown with 32-row tiles); fewer, longer calls amortise it (128 measured
        best among 32, 64, 128, 256 and 512 rows for the exact filter at 1024 x 1024).
    threads : int
        Threads of the tile pool, ``min(2, os.cpu_count())`` by default; 1: no pool.
    min_pixels_for_threads : int
        Below this many output pixels the thread pool costs more than it saves.
    upsample_lattice : bool
        :func:`joint_bilateral_upsample` on an output grid that is a lattice of the
        low-resolution one (an integer factor, e.g. dual resolution's half-resolution buffers)
        reads each window offset as one strided slice per phase of the lattice instead of a
        gather per output pixel; bitwise the same result (``False``: always the gathers).
    lattice_tile_pixels : int
        Output pixels per phase of the lattice in one tile of that path: its ~6 float32 work
        arrays (~0.7 MB) stay in a core's L2 cache. It runs on one thread: with two, the
        workers hand the GIL over at each of its 7 NumPy calls per window offset and phase,
        which measured slower (dual resolution's 640x480 upsampling: 6.2 ms on one thread in
        tiles of 96 x 320, 9.7 ms on two in tiles of 128 rows; 64 rows 6.3, 256 rows 7.6 ms).

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref.methods.bilateral import BilateralTuning, bilateral
    >>> img = np.random.default_rng(0).random((300, 300)).astype(np.float32)
    >>> kw = dict(radius=3, sigma_spatial=1.5, sigma_range=0.2)
    >>> one = bilateral(img, **kw, tuning=BilateralTuning(threads=1, tile_rows=7))
    >>> bool(np.array_equal(one, bilateral(img, **kw)))
    True
    """

    tile_rows: int = 32  # [1, ~] rows per tile on one thread
    tile_rows_threaded: int = 128  # [1, ~] rows per tile on the thread pool
    threads: int = _DEFAULT_THREADS  # [1, ~] threads of the tile pool
    min_pixels_for_threads: int = 64 * 1024  # [0, ~] output pixels from which the pool is used
    upsample_lattice: bool = True  # strided slices instead of gathers on a lattice (upsampling)
    lattice_tile_pixels: int = 96 * 320  # [1, ~] output pixels per phase per lattice tile

    def __post_init__(self):
        check_int(self.tile_rows, "tile_rows", minimum=1)
        check_int(self.tile_rows_threaded, "tile_rows_threaded", minimum=1)
        check_int(self.threads, "threads", minimum=1)
        check_int(self.min_pixels_for_threads, "min_pixels_for_threads", minimum=0)
        check_bool(self.upsample_lattice, "upsample_lattice")
        check_int(self.lattice_tile_pixels, "lattice_tile_pixels", minimum=1)


# ============================================================================ validation
#: The largest window half-size: 1024 is a 2049 x 2049 window (4.2M offsets), far past any use;
#: a bigger one would try to allocate a padded image of unbounded size.
_MAX_RADIUS = 1024


def _check_image(image, name: str) -> np.ndarray:
    a = as_float_array(image, name)
    if a.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (H, W) image, got shape {a.shape}")
    check_finite(a, name)
    return a


def _check_guide(guide, name: str, shape: tuple, dtype, *, relative: bool) -> np.ndarray:
    """A depth guide: no NaN, no -inf, +inf marks empty pixels; > 0 where finite if relative."""
    g = as_float_array(guide, name, dtype=dtype)
    if g.ndim != 2:
        raise ValueError(f"{name} must be a 2-D (H, W) image, got shape {g.shape}")
    if shape is not None and g.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {g.shape}")
    # one comparison passes every valid guide (NaN, -inf and, if relative, values <= 0 fail
    # it; +inf passes): the checks below, which name the culprit, only run on a bad one
    if (g > 0).all() if relative else (g > -np.inf).all():
        return g
    bad = np.isnan(g) | (g == -np.inf)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(
            f"{name} has {count} NaN or -inf value(s) (only +inf, for empty pixels, is "
            f"allowed); the first is {g[first]!r} at index {first}"
        )
    if relative:
        nonpos = np.isfinite(g) & ~(g > 0)
        if nonpos.any():
            first = tuple(int(i) for i in np.argwhere(nonpos)[0])
            raise ValueError(
                f"{name} must be > 0 where finite when relative=True (the difference is divided "
                f"by the centre depth); {int(nonpos.sum())} value(s) are not, the first is "
                f"{g[first]!r} at index {first}"
            )
    return g


#: The smallest ``sigma_spatial`` (pixels): its square is a normal float64, so the Gaussian's
#: ``1 / (2 sigma^2)`` is finite. Far below it the window is its centre alone: every weight but
#: the centre's is ``exp(-1/(2 sigma^2)) = 0`` from ``sigma`` about 0.04 px on.
SIGMA_SPATIAL_MIN = 1e-150


def _check_sigma_spatial(value) -> float:
    v = check_real(value, "sigma_spatial", positive=True, allow_inf=True)
    if v < SIGMA_SPATIAL_MIN:
        raise ValueError(f"sigma_spatial must be >= {SIGMA_SPATIAL_MIN:g} (pixels; from about "
                         f"0.04 the window is its centre alone), got {v!r}")
    return v


def _check_range(range, depth_threshold, sigma_range):
    """Validate the range-weight arguments; return (kind, parameter)."""
    check_choice(range, "range", RANGES)
    if range == "step":
        if sigma_range is not None:
            raise ValueError(
                f"sigma_range applies only to range='gaussian'; got sigma_range={sigma_range!r} "
                "with range='step' (use depth_threshold)"
            )
        if depth_threshold is None:
            raise ValueError(
                "depth_threshold is required with range='step' (no hidden default: the blur "
                f"stage's is DEFAULT_DEPTH_THRESHOLD = {DEFAULT_DEPTH_THRESHOLD}, a relative "
                "depth difference of 5 %; pass depth_threshold=0.05 for it)")
        return "step", check_real(depth_threshold, "depth_threshold", nonnegative=True)
    if depth_threshold is not None:
        raise ValueError(
            f"depth_threshold applies only to range='step'; got "
            f"depth_threshold={depth_threshold!r} with range='gaussian' (use sigma_range)"
        )
    if sigma_range is None:
        raise ValueError("sigma_range is required with range='gaussian'")
    return "gaussian", check_real(sigma_range, "sigma_range", positive=True, allow_inf=True)


# ============================================================================ window offsets
def _offsets_2d(radius: int, sigma_spatial: float, window: str) -> list[tuple[int, int, float]]:
    """``[(dy, dx, ln g_d)]`` over the window, ``g_d = exp(-(dy^2 + dx^2) / (2 sigma_s^2))``.

    ``g_d`` is left unnormalised: its normalisation cancels in ``1 / k(p)``, and the centre
    weight ``g_d(0) g_r(0) = 1`` then makes ``k(p) >= 1`` for every covered centre.
    """
    inv = 0.0 if math.isinf(sigma_spatial) else 0.5 / sigma_spatial**2
    out = []
    for dy in np.arange(-radius, radius + 1).tolist():
        # "disk": only the offsets with dy^2 + dx^2 <= radius^2 (OpenCV's window)
        half = math.isqrt(radius * radius - dy * dy) if window == "disk" else radius
        out += [(dy, dx, -(dy * dy + dx * dx) * inv) for dx in np.arange(-half, half + 1).tolist()]
    return out


def _offsets_1d(radius: int, sigma_spatial: float, axis: int) -> list[tuple[int, int, float]]:
    """A 1-D window along ``axis`` (0: vertical, 1: horizontal)."""
    inv = 0.0 if math.isinf(sigma_spatial) else 0.5 / sigma_spatial**2
    ds = np.arange(-radius, radius + 1).tolist()
    if axis == 0:
        return [(d, 0, -d * d * inv) for d in ds]
    return [(0, d, -d * d * inv) for d in ds]


# ============================================================================ the kernel
@dataclass(frozen=True)
class _RangeSpec:
    """How ``g_r`` is evaluated on the (padded) guide; the guide has NaN where empty."""

    kind: str  # "step" or "gaussian"
    value: float  # depth_threshold, or 1 / (sqrt(2) sigma_r) (0 for sigma_r = inf)
    relative: bool
    has_empty: bool


def _prepare_guide(guide: np.ndarray, kind: str, value: float, relative: bool):
    """NaN where empty (so that every comparison and every weight with it fails); for the
    absolute Gaussian, scaled by 1 / (sqrt(2) sigma_r) once instead of once per offset."""
    empty = np.isinf(guide)
    has_empty = bool(empty.any())
    g = guide.copy()
    np.copyto(g, np.nan, where=empty)  # (half the time of np.where)
    if kind == "gaussian":
        scale = 0.0 if math.isinf(value) else 1.0 / (math.sqrt(2.0) * value)
        if not relative:
            g = g * guide.dtype.type(scale)
        spec = _RangeSpec("gaussian", scale, relative, has_empty)
    else:
        spec = _RangeSpec("step", value, relative, has_empty)
    return g, spec


def _centre_term(rng: _RangeSpec, centre: np.ndarray, out=None):
    """What ``g_r`` needs of the centre ``Z_p`` (the guide at the output pixels, NaN where
    empty), once per tile: the step's threshold, ``threshold * Z_p`` when relative; for the
    relative Gaussian ``1 / (sqrt(2) sigma_r Z_p)``; None for the absolute Gaussian (the guide
    carries ``1 / (sqrt(2) sigma_r)`` already)."""
    value = centre.dtype.type(rng.value)
    if rng.kind == "step":
        # relative=True compares |Z_p - Z_p'| / Z_p, i.e. |Z_p - Z_p'| <= threshold * Z_p
        # (XeGTAO, ASSAO)
        return np.multiply(centre, value, out=out) if rng.relative else value
    if rng.relative:  # Gaussian of (Z_p - Z_p') / Z_p
        return np.divide(value, centre, out=out)
    return None


def _range_weight(diff, rng: _RangeSpec, centre_term, spatial, out, mask):
    """The weight ``w = g_d g_r`` of one window offset, into ``out``.

    ``diff`` is ``Z_p' - Z_p`` (NaN where either is empty; overwritten), ``centre_term`` is
    :func:`_centre_term`'s, ``spatial`` the offset's ``g_d`` for the step and ``ln g_d`` for
    the Gaussian (one ``exp`` then gives the product), ``mask`` a boolean work array of
    ``diff``'s shape. Empty pixels get weight 0: NaN compares False (step) and ``fmax`` maps
    the NaN exponent to ``-inf`` (Gaussian; skipped when ``rng.has_empty`` is False, where it
    changes nothing).
    """
    if rng.kind == "step":
        # lecture: g_r(Z_p - Z_p') = 1 if |Z_p - Z_p'| <= threshold, else 0
        np.abs(diff, out=diff)
        np.less_equal(diff, centre_term, out=mask)
        return np.multiply(mask, spatial, out=out)
    if centre_term is not None:
        np.multiply(diff, centre_term, out=diff)
    np.multiply(diff, diff, out=diff)  # (Z_p - Z_p')^2 / (2 sigma_r^2)
    np.subtract(spatial, diff, out=diff)  # ln g_d - ...
    if rng.has_empty:
        np.fmax(diff, -np.inf, out=diff)  # NaN (an empty pixel) -> -inf -> weight 0
    return np.exp(diff, out=out)


class _Flat:
    """An (H, W) image padded by ``r`` on every side and stored flat, with ``r`` spare
    elements at each end.

    On the flattened padded image the neighbour ``(dy, dx)`` of every pixel of a band of rows
    is one *contiguous* slice, shifted by ``dy Wp + dx`` (``Wp = W + 2 r``): NumPy's ufuncs
    run about twice as fast on it as on the equivalent 2-D strided view (measured 14 vs 26 us
    per 64 x 1024 float32 operation). The ``2 r`` padding columns of each row are computed
    along and thrown away; the spare end elements are only ever read for them.
    """

    def __init__(self, a: np.ndarray | None, r: int, border: str, *, like: "_Flat | None" = None):
        if like is not None:  # an output buffer of the same layout
            self.H, self.W, self.r, self.Wp = like.H, like.W, like.r, like.Wp
            self.flat = np.empty_like(like.flat)  # every element read is written first
            return
        H, W = a.shape
        self.H, self.W, self.r, self.Wp = H, W, r, W + 2 * r
        Hp = H + 2 * r
        self.flat = np.empty(Hp * self.Wp + 2 * r, a.dtype)
        padded = self.padded
        padded[r : r + H, r : r + W] = a
        if r:
            # the source row / column of every padded one, from numpy.pad on the indices
            src_y = np.pad(np.arange(H), r, mode=border)
            src_x = np.pad(np.arange(W), r, mode=border)
            padded[r : r + H, :r] = a[:, src_x[:r]]
            padded[r : r + H, r + W :] = a[:, src_x[r + W :]]
            padded[:r] = padded[r + src_y[:r]]
            padded[r + H :] = padded[r + src_y[r + H :]]
            self.flat[:r] = self.flat[r]
            self.flat[-r:] = self.flat[-r - 1]

    @property
    def padded(self) -> np.ndarray:
        """The (H + 2r, W + 2r) padded image (a view)."""
        r = self.r
        return self.flat[r : r + (self.H + 2 * r) * self.Wp].reshape(self.H + 2 * r, self.Wp)

    def inner(self) -> np.ndarray:
        """A copy of the (H, W) image without its padding."""
        r = self.r
        return self.padded[r : r + self.H, r : r + self.W].copy()


def _run_tiles(fn, row_start: int, row_stop: int, n_pixels: int, tuning: BilateralTuning):
    """Call ``fn(y0, y1, scratch)`` on tiles of rows ``[row_start, row_stop)``, on the thread
    pool when the image is large (``tuning`` says how).

    ``scratch`` is a dict private to the calling thread, so that a worker allocates its work
    arrays once per call and not once per tile.
    """
    threaded = tuning.threads > 1 and n_pixels >= tuning.min_pixels_for_threads
    rows = tuning.tile_rows_threaded if threaded else tuning.tile_rows
    bounds = [(y0, min(y0 + rows, row_stop)) for y0 in np.arange(row_start, row_stop, rows).tolist()]
    if not threaded or len(bounds) < 2:
        scratch: dict = {}
        for y0, y1 in bounds:
            fn(y0, y1, scratch)
        return
    local = threading.local()

    def call(b):
        if not hasattr(local, "scratch"):
            local.scratch = {}
        fn(b[0], b[1], local.scratch)

    with ThreadPoolExecutor(max_workers=min(tuning.threads, len(bounds))) as pool:
        list(pool.map(call, bounds))  # list() re-raises any exception from a tile


def _work(scratch: dict, name: str, size: int, dtype) -> np.ndarray:
    """A 1-D work array of ``size`` elements from ``scratch`` (reused from tile to tile)."""
    a = scratch.get(name)
    if a is None or a.dtype != dtype or a.shape[0] < size:
        a = scratch[name] = np.empty(size, dtype)
    return a[:size]


def _filter(img: _Flat, gde: _Flat, out: _Flat, offsets, rng: _RangeSpec, rows,
            tuning: BilateralTuning) -> None:
    """The bilateral sum ``sum w A_p' / sum w`` over ``offsets`` for padded rows ``rows``.

    ``img`` (the image), ``gde`` (the guide: NaN where empty and, for the absolute Gaussian,
    already scaled by ``1 / (sqrt(2) sigma_r)``) and ``out`` share one layout; the result for
    padded rows ``rows = (first, stop)`` goes to ``out`` at the same flat positions. Every
    offset must stay within the padding.
    """
    dtype = img.flat.dtype
    Wp, r = img.Wp, img.r
    shifts = [dy * Wp + dx for dy, dx, _ in offsets]
    if rng.kind == "step":  # the spatial factor of _range_weight: g_d, or ln g_d
        spatial = [dtype.type(math.exp(lg)) for _, _, lg in offsets]
    else:
        spatial = [dtype.type(lg) for _, _, lg in offsets]
    img_flat, gde_flat, out_flat = img.flat, gde.flat, out.flat

    def tile(y0: int, y1: int, scratch: dict):
        size = (y1 - y0) * Wp
        start = r + y0 * Wp  # flat index of padded pixel (y0, 0)
        centre = gde_flat[start : start + size]  # Z_p (NaN if empty)
        num = _work(scratch, "num", size, dtype)
        den = _work(scratch, "den", size, dtype)
        t = _work(scratch, "t", size, dtype)
        w = _work(scratch, "w", size, dtype)
        mask = _work(scratch, "mask", size, np.bool_)
        num.fill(0)
        den.fill(0)
        centre_term = _centre_term(rng, centre, out=_work(scratch, "c", size, dtype))
        for k, shift in enumerate(shifts):
            guide_q = gde_flat[start + shift : start + shift + size]  # Z_p'
            value_q = img_flat[start + shift : start + shift + size]  # A_p'
            np.subtract(guide_q, centre, out=t)  # Z_p' - Z_p (NaN where either is empty)
            _range_weight(t, rng, centre_term, spatial[k], w, mask)  # w = g_d g_r
            np.add(den, w, out=den)  # k(p) = sum g_d g_r
            np.multiply(w, value_q, out=w)
            np.add(num, w, out=num)  # sum g_d g_r A_p'
        # k(p) = 0 (an empty centre): keep the centre value
        result = out_flat[start : start + size]
        np.copyto(result, img_flat[start : start + size])
        np.divide(num, den, out=result, where=den > 0)

    with np.errstate(over="ignore", invalid="ignore"):
        _run_tiles(tile, rows[0], rows[1], img.H * img.W, tuning)


def _bilateral_sum(image, guide_k, spec: _RangeSpec, radius, sigma_spatial, separable, window,
                   border, tuning: BilateralTuning) -> np.ndarray:
    """The exact or separable filter of ``image`` with the prepared guide ``guide_k``."""
    r = radius
    img = _Flat(image, r, border)
    gde = _Flat(guide_k, r, border)
    out = _Flat(None, r, border, like=img)
    H = image.shape[0]
    if not separable:
        _filter(img, gde, out, _offsets_2d(r, sigma_spatial, window), spec, (r, r + H), tuning)
        return out.inner()
    # the lecture's separable approximation: a horizontal pass, then a vertical pass over its
    # output, with the same guide. The horizontal pass also runs on the padding rows: they are
    # copies of image rows and it acts on each row alone, so its output there is the padding
    # of its output, H(pad(A)) = pad(H(A)), ready for the vertical pass.
    _filter(img, gde, out, _offsets_1d(r, sigma_spatial, 1), spec, (0, H + 2 * r), tuning)
    final = _Flat(None, r, border, like=img)
    _filter(out, gde, final, _offsets_1d(r, sigma_spatial, 0), spec, (r, r + H), tuning)
    return final.inner()


# ============================================================================ public API
def bilateral(image, *, radius, sigma_spatial, sigma_range, window="square", border="reflect",
              tuning=None):
    """The classic bilateral filter of the lecture: a Gaussian blur that keeps edges.

    Parameters
    ----------
    image : (H, W) float32 or float64
        The image to filter; must be finite. Other real dtypes are converted to float32.
    radius : int
        Half-size of the window, >= 0: offsets with ``max(|dy|, |dx|) <= radius``
        (``(2 radius + 1)^2`` pixels) for ``window="square"``.
    sigma_spatial : float
        Standard deviation of the spatial Gaussian ``g_d``, in pixels, > 0 (``inf``: a box).
    sigma_range : float
        Standard deviation of the range Gaussian ``g_r``, in image units, > 0 (``inf``: no
        range weight, i.e. a truncated Gaussian blur).
    window : {"square", "disk"}
        ``"disk"`` keeps only offsets with ``dy^2 + dx^2 <= radius^2`` (as OpenCV does).
    border : {"reflect", "symmetric", "edge", "wrap"}
        ``numpy.pad`` mode for pixels outside the image; ``"reflect"`` is OpenCV's
        BORDER_REFLECT_101.
    tuning : BilateralTuning, optional
        Tiles and threads (:class:`BilateralTuning`); the result does not depend on them.

    Returns
    -------
    (H, W) ndarray
        The filtered image, of the same shape and float dtype as ``image``.

    Notes
    -----
    The lecture's definition [1]_ (slide "Bilateral Filtering"), after Tomasi and Manduchi:

    .. math::

        A'_p = \\frac{1}{k(p)} \\sum_{p' \\in \\Omega} g_d(p' - p)\\, g_r(A_p - A_{p'})\\, A_{p'},
        \\qquad k(p) = \\sum_{p' \\in \\Omega} g_d(p' - p)\\, g_r(A_p - A_{p'})

    with :math:`g_d(d) = \\exp(-|d|^2 / 2\\sigma_s^2)` and
    :math:`g_r(a) = \\exp(-a^2 / 2\\sigma_r^2)`. The centre's own weight is 1, so
    :math:`k(p) \\ge 1`. Cost: one ``exp`` per pixel and window offset, vectorised over
    row tiles. With ``sigma_range=inf`` this is a Gaussian blur truncated at ``radius``, the
    same as ``scipy.ndimage.gaussian_filter(image, sigma_spatial, radius=radius,
    mode="mirror")`` for the square window.

    References
    ----------
    .. [1] VGP353 week 9 lecture notes, "Bilateral Filtering".
    .. [2] C. Tomasi, R. Manduchi, "Bilateral filtering for gray and color images", ICCV 1998.

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref.methods.bilateral import bilateral
    >>> step = np.repeat(np.r_[np.zeros(8), np.ones(8)][None], 4, 0).astype(np.float32)
    >>> out = bilateral(step, radius=3, sigma_spatial=2.0, sigma_range=0.1)
    >>> bool(np.abs(out - step).max() < 1e-10)   # the edge survives
    True
    """
    img = _check_image(image, "image")
    radius = check_int(radius, "radius", minimum=0, maximum=_MAX_RADIUS)
    sigma_spatial = _check_sigma_spatial(sigma_spatial)
    sigma_range = check_real(sigma_range, "sigma_range", positive=True, allow_inf=True)
    check_choice(window, "window", WINDOWS)
    check_choice(border, "border", BORDERS)
    tuning = check_tuning(tuning, BilateralTuning, BilateralTuning())
    if img.size == 0 or radius == 0:
        return img.copy()
    guide, spec = _prepare_guide(img, "gaussian", sigma_range, False)
    return _bilateral_sum(img, guide, spec, radius, sigma_spatial, False, window, border, tuning)


def cross_bilateral(
    image,
    guide,
    *,
    radius,
    sigma_spatial,
    range="step",
    depth_threshold=None,
    sigma_range=None,
    relative=True,
    separable=False,
    window="square",
    border="reflect",
    tuning=None,
):
    """The lecture's depth-aware bilateral filter for SSAO: ``g_r`` looks at the guide depth.

    Parameters
    ----------
    image : (H, W) float32 or float64
        The image to filter (an occlusion buffer); must be finite.
    guide : (H, W) float
        The guide, normally the linear eye depth ``Z``; ``+inf`` marks empty pixels, which
        neither give nor take weight. NaN and ``-inf`` are refused; with ``relative=True`` the
        finite values must be > 0. Converted to ``image``'s dtype.
    radius : int
        Half-size of the window, >= 0.
    sigma_spatial : float
        Standard deviation of ``g_d`` in pixels, > 0 (``inf``: a box).
    range : {"step", "gaussian"}
        ``"step"``: ``g_r = 1`` when the depth difference is at most ``depth_threshold``, else 0
        (the lecture's definition). ``"gaussian"``: ``g_r = exp(-d^2 / 2 sigma_range^2)``.
    depth_threshold : float
        Required with ``range="step"`` (and refused otherwise), >= 0: the largest difference
        that still mixes, relative to ``Z_p`` if ``relative`` else in depth units.
    sigma_range : float
        Required with ``range="gaussian"`` (and refused otherwise), > 0 (``inf`` allowed).
    relative : bool
        True: the difference is ``(Z_p - Z_p') / Z_p``, scale-free (as XeGTAO and ASSAO do).
        False: ``Z_p - Z_p'`` as is (as HBAO+ does).
    separable : bool
        True: a horizontal pass, then a vertical pass over its output, both with the same guide
        (the lecture's approximation; ``window`` is then irrelevant, both 1-D windows being
        ``|d| <= radius``). False: the exact 2-D filter.
    window : {"square", "disk"}
        Window of the exact filter (see :func:`bilateral`).
    border : {"reflect", "symmetric", "edge", "wrap"}
        ``numpy.pad`` mode, applied to the image and to the guide alike.
    tuning : BilateralTuning, optional
        Tiles and threads (:class:`BilateralTuning`); the result does not depend on them.

    Returns
    -------
    (H, W) ndarray
        The filtered image, same shape and float dtype as ``image``. Pixels whose normaliser
        ``k(p)`` is 0, i.e. empty centres, keep their value.

    Notes
    -----
    The lecture's form for post-processing 3D images [1]_ (slide "Bilateral Filtering": "have
    g_r return 0 if the parameter is above some threshold or 1 otherwise"):

    .. math::

        A'_p = \\frac{1}{k(p)} \\sum_{p' \\in \\Omega} g_d(p' - p)\\, g_r(Z_p - Z_{p'})\\, A_{p'}

    the cross (joint) bilateral filter of Petschnigg et al. [2]_. Empty pixels are NaN inside
    the kernel, so every comparison with them fails (step) and their exponent is mapped to
    ``-inf`` (Gaussian): they never give weight; an empty centre has ``k(p) = 0`` and keeps its
    value. A covered centre always accepts itself (``g_d(0) g_r(0) = 1``), so its ``k(p) >= 1``.

    With ``separable=True`` the filter is the product of two 1-D cross-bilateral passes,
    ``V(H(A))``; each uses the guide at its own centre, which is exact for a guide constant
    along rows or columns and an approximation elsewhere (the lecture: "technically it isn't
    [separable] due to the g_r term [but] SSAO [can] treat it as separable"). Across a step
    edge above the threshold it still never mixes, since neither pass does. In a pass, a pixel
    with ``k = 0`` keeps its value from the previous pass.

    References
    ----------
    .. [1] VGP353 week 9 lecture notes, "Bilateral Filtering".
    .. [2] G. Petschnigg, R. Szeliski, M. Agrawala, M. Cohen, H. Hoppe, K. Toyama, "Digital
       photography with flash and no-flash image pairs", ACM TOG 23(3), 2004.

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref.methods.bilateral import cross_bilateral
    >>> depth = np.where(np.arange(16) < 8, 1.0, 2.0)[None].repeat(4, 0).astype(np.float32)
    >>> occ = np.where(depth == 1.0, 0.25, 0.5).astype(np.float32)
    >>> out = cross_bilateral(occ, depth, radius=3, sigma_spatial=2.0, depth_threshold=0.1)
    >>> bool(np.array_equal(out, occ))   # nothing leaks across the depth edge
    True
    """
    img = _check_image(image, "image")
    relative = check_bool(relative, "relative")
    separable = check_bool(separable, "separable")
    g = _check_guide(guide, "guide", img.shape, img.dtype, relative=relative)
    radius = check_int(radius, "radius", minimum=0, maximum=_MAX_RADIUS)
    sigma_spatial = _check_sigma_spatial(sigma_spatial)
    kind, value = _check_range(range, depth_threshold, sigma_range)
    check_choice(window, "window", WINDOWS)
    check_choice(border, "border", BORDERS)
    tuning = check_tuning(tuning, BilateralTuning, BilateralTuning())
    if img.size == 0 or radius == 0:
        return img.copy()
    guide_k, spec = _prepare_guide(g, kind, value, relative)
    return _bilateral_sum(img, guide_k, spec, radius, sigma_spatial, separable, window, border,
                          tuning)


def joint_bilateral_upsample(
    low,
    guide_low,
    guide_high,
    *,
    radius=2,
    sigma_spatial=1.0,
    range="step",
    depth_threshold=None,
    sigma_range=None,
    relative=True,
    border="edge",
    scale=None,
    tuning=None,
):
    """Joint bilateral upsampling (Kopf et al. 2007) of a low-resolution image.

    Parameters
    ----------
    low : (h, w) float32 or float64
        The low-resolution image (e.g. half-resolution occlusion); must be finite.
    guide_low : (h, w) float
        The guide at low resolution (the depth the low image was computed with); ``+inf``
        where empty. Converted to ``low``'s dtype.
    guide_high : (H, W) float
        The guide at the output resolution, ``H >= h``, ``W >= w``; ``+inf`` where empty.
    radius : int
        Half-size of the window in *low-resolution* pixels, >= 0 (default 2: a 5 x 5 window).
    sigma_spatial : float
        Standard deviation of ``g_d`` in low-resolution pixels, > 0 (``inf``: a box).
    range, depth_threshold, sigma_range, relative
        The range weight, as in :func:`cross_bilateral`, on ``guide_high[p] - guide_low[q]``
        (relative to ``guide_high[p]``).
    border : {"reflect", "symmetric", "edge", "wrap"}
        ``numpy.pad`` mode for low-resolution pixels outside the image (default ``"edge"``, a
        texture sampler's clamp).
    scale : float, optional
        Low-resolution pixels per output pixel, the same on both axes, about the common image
        centre (``0.5`` for a half-resolution buffer with twice the pixel size, even when an
        odd output side makes the half-resolution frame half an output pixel wider on each
        side). ``None`` (default): ``h / H`` down and ``w / W`` across, i.e. both images span
        the same frame.
    tuning : BilateralTuning, optional
        Tiles and threads (:class:`BilateralTuning`); the result does not depend on them.

    Returns
    -------
    (H, W) ndarray
        The upsampled image, in ``low``'s float dtype.

    Notes
    -----
    Kopf et al. [1]_, eq. (2), with the guide compared at the low-resolution sample:

    .. math::

        \\tilde S_p = \\frac{1}{k_p} \\sum_{q_\\downarrow \\in \\Omega} S_{q_\\downarrow}\\,
        f(\\lVert p_\\downarrow - q_\\downarrow \\rVert)\\,
        g(\\tilde I_p - I_{q_\\downarrow})

    Output pixel ``(y, x)`` has the fractional low-resolution position
    ``p_low = ((y + 0.5 - H/2) s_y + h/2 - 0.5, (x + 0.5 - W/2) s_x + w/2 - 0.5)`` with
    ``s_y, s_x = scale`` or ``h / H, w / W`` (then ``p_low = ((y + 0.5) h / H - 0.5, ...)``:
    pixel centres aligned); the
    window is the ``(2 radius + 1)^2`` low-resolution pixels around ``round(p_low)`` and
    ``f`` is a Gaussian of the *fractional* distance ``|p_low - q|``, so the result varies
    smoothly within each low-resolution pixel. ``g`` is the step or Gaussian of
    :func:`cross_bilateral` on the depth difference ``guide_high[p] - guide_low[q]``: the
    depth-aware upsampling of the lecture's "Dual Resolution" slides (Bavoil and Sainz 2009).
    Where ``k_p = 0`` because every low-resolution neighbour was rejected by the step range
    (the pixels that a dual-resolution scheme must recompute at full resolution) the nearest
    low-resolution value ``low[round(p_low)]`` is returned. Empty output pixels (``guide_high``
    is ``inf``) are 0, as every empty pixel.

    References
    ----------
    .. [1] J. Kopf, M. F. Cohen, D. Lischinski, M. Uyttendaele, "Joint bilateral
       upsampling", ACM TOG 26(3) (SIGGRAPH 2007), article 96.
    .. [2] L. Bavoil, M. Sainz, "Multi-layer dual-resolution screen-space ambient occlusion",
       SIGGRAPH 2009 Talks.
    """
    lo = _check_image(low, "low")
    relative = check_bool(relative, "relative")
    g_lo = _check_guide(guide_low, "guide_low", lo.shape, lo.dtype, relative=relative)
    g_hi = _check_guide(guide_high, "guide_high", None, lo.dtype, relative=relative)
    h, w = lo.shape
    H, W = g_hi.shape
    if H < h or W < w:
        raise ValueError(
            f"guide_high must be at least as large as low {lo.shape}, got shape {g_hi.shape}"
        )
    radius = check_int(radius, "radius", minimum=0, maximum=_MAX_RADIUS)
    sigma_spatial = _check_sigma_spatial(sigma_spatial)
    kind, value = _check_range(range, depth_threshold, sigma_range)
    check_choice(border, "border", BORDERS)
    tuning = check_tuning(tuning, BilateralTuning, BilateralTuning())
    dtype = lo.dtype
    if H * W == 0:
        return np.zeros((H, W), dtype)
    if h * w == 0:
        raise ValueError(f"low must not be empty when guide_high is not, got shape {lo.shape}")

    # fractional low-resolution position of each output pixel centre, and the nearest sample
    if scale is None:  # the same frame: centres aligned
        uy = (np.arange(H, dtype=np.float64) + 0.5) * (h / H) - 0.5
        ux = (np.arange(W, dtype=np.float64) + 0.5) * (w / W) - 0.5
    else:  # about the common centre
        s = check_real(scale, "scale", positive=True)
        uy = (np.arange(H, dtype=np.float64) + 0.5 - H / 2.0) * s + (h / 2.0 - 0.5)
        ux = (np.arange(W, dtype=np.float64) + 0.5 - W / 2.0) * s + (w / 2.0 - 0.5)
    if scale is None:  # round(p_low), ties up, in integers: (y + 0.5) h / H - 0.5 + 0.5 floored
        # (the float64 product can fall an ulp below an exact tie: 14.5 came out 14.4999...)
        cy = (2 * np.arange(H, dtype=np.intp) + 1) * h // (2 * H)
        cx = (2 * np.arange(W, dtype=np.intp) + 1) * w // (2 * W)
    else:
        cy = np.clip(np.floor(uy + 0.5).astype(np.intp), 0, h - 1)
        cx = np.clip(np.floor(ux + 0.5).astype(np.intp), 0, w - 1)
    r = radius
    lo_pad = np.pad(lo, r, mode=border)
    g_lo_k, spec = _prepare_guide(g_lo, kind, value, relative)
    g_hi_k, _ = _prepare_guide(g_hi, kind, value, relative)
    # the centre comes from guide_high, whose empty pixels spec.has_empty does not know of
    spec = dataclasses.replace(spec, has_empty=True)
    glo_pad = np.pad(g_lo_k, r, mode=border)
    inv2s = 0.0 if math.isinf(sigma_spatial) else 0.5 / sigma_spatial**2
    # separable spatial weights f = f_y f_x, per offset: (H,) and (W,) arrays
    offsets = [int(o) for o in np.arange(-r, r + 1)]
    fy = {o: np.exp(-((cy + o) - uy) ** 2 * inv2s).astype(dtype) for o in offsets}
    fx = {o: np.exp(-((cx + o) - ux) ** 2 * inv2s).astype(dtype) for o in offsets}
    no_spatial = _no_spatial(kind, dtype)
    out = np.empty((H, W), dtype)
    lattice_y = _lattice(cy, fy, offsets) if tuning.upsample_lattice else None
    lattice_x = _lattice(cx, fx, offsets) if lattice_y is not None else None

    def tile(y0: int, y1: int, scratch: dict):
        n = y1 - y0
        centre = g_hi_k[y0:y1]  # guide at p, high resolution (NaN if empty)
        num = np.zeros((n, W), dtype)
        den = np.zeros((n, W), dtype)
        mask = np.empty((n, W), np.bool_)
        centre_term = _centre_term(spec, centre)
        for oy in offsets:
            rows = (cy[y0:y1] + oy + r)[:, None]
            f_y = fy[oy][y0:y1, None]
            for ox in offsets:
                cols = (cx + ox + r)[None, :]
                value_q = lo_pad[rows, cols]  # S_q (a gather: q depends on p)
                d = glo_pad[rows, cols]
                np.subtract(d, centre, out=d)  # I_q - I_p (NaN where either is empty)
                wgt = _range_weight(d, spec, centre_term, no_spatial, d, mask)  # g
                wgt *= f_y
                wgt *= fx[ox][None, :]
                den += wgt
                wgt *= value_q
                num += wgt
        nearest = lo[cy[y0:y1, None], cx[None, :]]
        ok = den > 0
        np.divide(num, den, out=num, where=ok)
        out[y0:y1] = np.where(ok, num, nearest)

    if lattice_x is not None:
        upsample_on_lattice(out, lo, lo_pad, glo_pad, g_hi_k, spec, (cy, cx), (fy, fx),
                          (lattice_y, lattice_x), offsets, r, tuning)
    else:
        _run_tiles(tile, 0, H, H * W, tuning)
    # empty output pixels (guide_high inf) take no value: 0, as every empty pixel
    out[np.isinf(g_hi)] = 0
    return out


def _no_spatial(kind: str, dtype) -> np.floating:
    """The spatial factor that leaves :func:`_range_weight`'s weight the range weight alone
    (1 for the step, ``ln 1 = 0`` for the Gaussian): the upsampler multiplies its separable
    spatial weights in afterwards."""
    return dtype.type(1) if kind == "step" else dtype.type(0)


def _lattice(c: np.ndarray, f: dict, offsets) -> int | None:
    """The period ``P`` of an output axis on the low-resolution grid, or None.

    ``c`` is the window centre (low-resolution index) of each output index and ``f[o]`` its
    spatial weight at offset ``o`` (as :func:`joint_bilateral_upsample` computes them). The
    axis is a lattice of period ``P`` when every output index ``i = P k + p`` (``p < P``) has
    ``c[i] = c[p] + k`` and ``f[o][i] = f[o][p]`` exactly: then the ``k``-th output of phase
    ``p`` reads low-resolution index ``c[p] + k + o`` for offset ``o``, a slice. The only
    candidate is the mean number of outputs per centre, rounded; it is verified on every
    index (an axis whose centres were clipped at a border, or a non-integer factor, is not a
    lattice).
    """
    n = c.size
    if n == 1:
        return 1
    span = int(c[-1] - c[0])
    if span <= 0:
        return None
    period = round((n - 1) / span)
    if not 1 <= period < n or not np.array_equal(c[period:], c[:-period] + 1):
        return None
    for o in offsets:
        if not np.array_equal(f[o][period:], f[o][:-period]):
            return None
    return period


def upsample_on_lattice(out, lo, lo_pad, glo_pad, g_hi_k, spec, centres, weights, periods,
                      offsets, r, tuning: BilateralTuning) -> None:
    """:func:`joint_bilateral_upsample`'s sums on a lattice (:func:`_lattice`), into ``out``.

    For each phase ``(py, px)`` of the lattice the outputs ``out[py::Py, px::Px]`` read, at
    offset ``(oy, ox)``, the low-resolution block that starts at ``(cy[py] + oy, cx[px] + ox)``
    (a strided slice of the padded image, not a gather), and their spatial weights are the
    scalars ``fy[oy][py]`` and ``fx[ox][px]``. Every output pixel gets the same operations on
    the same values in the same order as in the gather path (the weight ``g``, times ``f_y``,
    times ``f_x``; the sums over ``oy`` then ``ox``): bitwise the same result.
    """
    cy, cx = centres
    fy, fx = weights
    Py, Px = periods
    H, W = out.shape
    dtype = out.dtype
    no_spatial = _no_spatial(spec.kind, dtype)
    phases = [(py, px) for py in range(Py) for px in range(Px)]
    rows_of = {py: len(range(py, H, Py)) for py in range(Py)}
    cols_of = {px: len(range(px, W, Px)) for px in range(Px)}

    def tile(k0: int, k1: int, scratch: dict):
        # rows k0..k1 of every phase (a phase with fewer rows stops earlier)
        for py, px in phases:
            k1p, nx = min(k1, rows_of[py]), cols_of[px]
            if k1p <= k0:
                continue
            n = k1p - k0
            y0, x0 = int(cy[py]) + k0 + r, int(cx[px]) + r  # the window centre in lo_pad
            # the guide at p (NaN if empty), made contiguous once: read at every offset
            centre = np.ascontiguousarray(g_hi_k[py + Py * k0:py + Py * k1p:Py, px::Px])
            num = _work(scratch, "num", n * nx, dtype).reshape(n, nx)
            den = _work(scratch, "den", n * nx, dtype).reshape(n, nx)
            d = _work(scratch, "d", n * nx, dtype).reshape(n, nx)
            mask = _work(scratch, "mask", n * nx, np.bool_).reshape(n, nx)
            num.fill(0)
            den.fill(0)
            centre_term = _centre_term(spec, centre, out=_work(scratch, "c", n * nx, dtype)
                                       .reshape(n, nx))
            for oy in offsets:
                f_y = fy[oy][py]
                for ox in offsets:
                    rows, cols = slice(y0 + oy, y0 + oy + n), slice(x0 + ox, x0 + ox + nx)
                    np.subtract(glo_pad[rows, cols], centre, out=d)  # I_q - I_p
                    if spec.kind == "step":
                        # g f_y f_x with g in {0, 1}: 0, or (1 f_y) f_x rounded as the
                        # gather path rounds it (the same float ops on the same scalars)
                        wgt = _range_weight(d, spec, centre_term, no_spatial * f_y * fx[ox][px],
                                            d, mask)
                    else:
                        wgt = _range_weight(d, spec, centre_term, no_spatial, d, mask)  # g
                        wgt *= f_y
                        wgt *= fx[ox][px]
                    den += wgt
                    wgt *= lo_pad[rows, cols]  # S_q
                    num += wgt
            nearest = lo[y0 - r:y0 - r + n, x0 - r:x0 - r + nx]
            ok = den > 0
            np.divide(num, den, out=num, where=ok)
            out[py + Py * k0:py + Py * k1p:Py, px::Px] = np.where(ok, num, nearest)

    # one thread, tiles of about lattice_tile_pixels outputs per phase (BilateralTuning)
    n_rows = max(rows_of.values())
    step = max(1, tuning.lattice_tile_pixels // max(cols_of.values()))
    scratch: dict = {}
    for k0 in range(0, n_rows, step):
        tile(k0, min(k0 + step, n_rows), scratch)


# ============================================================================ render stage
#: The ``blur`` stage's step threshold when none is given: 5% of the centre depth. A plane
#: seen at angle theta from its normal changes depth by about ``n tan(theta) pixel_size`` over
#: n pixels (relative); with a 60 degree field of view at 512 rows (pixel_size 0.00226) that
#: stays under 5% over the 7-pixel default radius up to theta ~ 72 degrees, while a depth
#: edge between objects is usually far larger. Grazing floors beyond that get less blur.
DEFAULT_DEPTH_THRESHOLD = 0.05

@dataclass(frozen=True)
class BlurParams:
    """Parameters of the ``blur`` stage (``[effects.blur]``): a cross-bilateral blur of the
    ``hbao`` stage's occlusion, guided by the depth of the G-buffer layer HBAO ran on (see
    :func:`cross_bilateral`; the defaults are the lecture's step range, relative to the
    depth, and its separable approximation). The guard band, if any, is filtered too and then
    cropped: output ``blurred_occlusion``, in the scene camera's view.

    Parameters
    ----------
    radius : int
        Half-size of the window in pixels (>= 0; default 7, a 15 x 15 window).
    sigma_spatial : float
        ``g_d``'s standard deviation in pixels (> 0, inf allowed; default 3.5, radius / 2).
    range : {"step", "gaussian"}
        The depth range weight ``g_r``: the lecture's step, or a Gaussian.
    depth_threshold : float or None
        The step's threshold (>= 0); None: ``DEFAULT_DEPTH_THRESHOLD`` (0.05) for the step.
    sigma_range : float or None
        The Gaussian's standard deviation (> 0, inf allowed), for ``range="gaussian"``.
    relative : bool
        Divide the depth difference by ``Z_p`` (as XeGTAO and ASSAO do).
    separable : bool
        The lecture's separable approximation (two 1-D passes).
    window : {"square", "disk"}
        The window's shape.
    border : {"reflect", "symmetric", "edge", "wrap"}
        How the image continues beyond its border (``numpy.pad``'s modes).
    """

    radius: int = 7  # [0, ~] px: half-size of the window, 15 x 15 pixels
    sigma_spatial: float = 3.5  # (0, inf] px: g_d's standard deviation, radius / 2
    range: str = "step"  # "step" (the lecture's) or "gaussian"
    depth_threshold: float | None = None  # [0, ~]: step threshold; None: 0.05 for "step"
    sigma_range: float | None = None  # (0, inf]: for range = "gaussian"
    relative: bool = True  # divide the depth difference by Z_p (XeGTAO, ASSAO)
    separable: bool = True  # the lecture's separable approximation
    window: str = "square"  # "square" or "disk"
    border: str = "reflect"  # numpy.pad mode

    def filter_kwargs(self) -> dict:
        """The keyword arguments of :func:`cross_bilateral` these parameters stand for."""
        return dict(
            radius=self.radius,
            sigma_spatial=self.sigma_spatial,
            range=self.range,
            depth_threshold=self.resolved_depth_threshold,
            sigma_range=self.sigma_range,
            relative=self.relative,
            separable=self.separable,
            window=self.window,
            border=self.border,
        )

    @property
    def resolved_depth_threshold(self) -> float | None:
        """``depth_threshold``, or ``DEFAULT_DEPTH_THRESHOLD`` (0.05) for the step range."""
        if self.depth_threshold is None and self.range == "step":
            return DEFAULT_DEPTH_THRESHOLD
        return self.depth_threshold

    def __post_init__(self):
        check_int(self.radius, "radius", minimum=0, maximum=_MAX_RADIUS)
        _check_sigma_spatial(self.sigma_spatial)
        _check_range(self.range, self.resolved_depth_threshold, self.sigma_range)
        check_bool(self.relative, "relative")
        check_bool(self.separable, "separable")
        check_choice(self.window, "window", WINDOWS)
        check_choice(self.border, "border", BORDERS)
