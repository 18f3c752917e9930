"""Is a candidate the method it claims, and what does the method converge to: the same-method
verdict and the limit, for HBAO, GTAO and HBAO+'s N.V estimator (:data:`METHODS`).

A comparison with the ray-traced truth (:func:`~ssao_ref.oracle.metrics.compare`) mixes three
things: the method is coarse, the depth buffer lacks the geometry, the implementation is
wrong. Two answers of the method itself separate them (DESIGN.md, "The reference estimands"):

- :func:`method_limit` (:func:`hbao_limit`, :func:`gtao_limit`, :func:`hbao_plus_limit`): the
  method's own converged limit, the same settings with its two counts (directions or slices,
  and steps) doubled together until the image stops changing, the last change its error bar;
- :func:`method_spread` (:func:`hbao_spread`, :func:`gtao_spread`, :func:`hbao_plus_spread`):
  what a correct implementation of the same settings may differ by, the images of several
  random patterns (seeds), and :func:`same_method_verdict`: whether a candidate AO image is one
  more such draw, per band and overall.

The verdict is its own function rather than ``compare(..., spread=...)``: ``compare`` judges
against one reference image with an optional per-pixel standard error, and returns error
figures; the verdict judges against a distribution of images whose pixels are correlated (the
4x4 rotation tile repeats over the image), needs the seeds themselves for the bias error bar,
and returns a decision with its thresholds. It shares ``compare``'s bands, validation and
candidate slips (:class:`~ssao_ref.oracle.metrics.CandidateWarning`).

Examples
--------
>>> from ssao_ref import builtin_scene, hbao, rasterize
>>> sc = builtin_scene("corner")
>>> gb = rasterize(sc.mesh, sc.camera.resized(48, 36))
>>> spread = hbao_spread(gb, radius=0.3)
>>> v = same_method_verdict(hbao(gb, radius=0.3, seed=100), spread, candidate_is="occlusion")
>>> v.consistent
True
>>> same_method_verdict(hbao(gb, radius=0.15, seed=100), spread,
...                     candidate_is="occlusion").consistent
False
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np
from scipy import stats

from .._validation import check_choice, check_int, check_real, count_and_first
from ..methods.gtao import GTAOParams, gtao
from ..methods.hbao import HBAOParams, hbao
from ..methods.hbao_plus import HBAOPlusParams, hbao_plus
from ..raster.gbuffer import GBuffer
from .metrics import (
    CANDIDATE_IS,
    FLIP_RATIO,
    RANGE_TOLERANCE,
    CandidateWarning,
    as_image,
    band_masks,
    check_candidate_finite,
    json_number,
    orientation_check,
    pixel_text,
    range_slips,
    reading_check,
    scale_check,
)

__all__ = [
    "FALSE_ALARM",
    "VARIANT_DRAWS",
    "LIMIT_MAX_COUNT",
    "FLOAT32_ALLOWANCE",
    "LIMIT_TOLERANCE",
    "MIN_BIAS_PIXELS",
    "SIGMAS",
    "BandVerdict",
    "HBAOLimit",
    "HBAOSpread",
    "METHODS",
    "Method",
    "MethodLimit",
    "MethodSpread",
    "gtao_limit",
    "gtao_spread",
    "hbao_plus_limit",
    "hbao_plus_spread",
    "method",
    "method_limit",
    "method_of_params",
    "method_spread",
    "Verdict",
    "hbao_limit",
    "hbao_spread",
    "layer_image",
    "same_method_verdict",
    "verdict_frame",
]

#: Default RMSE change (occlusion, over covered pixels) between two successive doublings of
#: directions and steps below which :func:`hbao_limit` calls HBAO converged: a quarter to a
#: half of what separates HBAO 8x8 from 64x64 (RMSE 0.010-0.040 on the eight built-in scenes
#: at 160x120, hbao defaults). There the change falls by 0.4-0.77 per doubling; five scenes
#: reach 0.005 at 32x32 or 64x64, and cornell-box (0.0089), stairs (0.0054) and
#: grazing-floor (0.0053) are still above it at 64x64 (``converged=False``).
LIMIT_TOLERANCE = 0.005

#: Default largest count of directions (and of steps) :func:`hbao_limit` raises them to:
#: 64 x 64 costs about 40x an 8 x 8 call (0.56 s at 160x120).
LIMIT_MAX_COUNT = 64

#: The per-pixel test of the verdict: a pixel is *beyond* when ``|candidate - mean|`` exceeds
#: this many effective spreads, plus the rounding allowance (:data:`FLOAT32_ALLOWANCE`). For
#: a candidate that is one more draw, ``(candidate - mean) / (spread sqrt(1 + 1/N))`` is
#: Student-t distributed with ``N - 1`` degrees of freedom (normal per-pixel values), so a
#: pixel is beyond with probability ``P(|t_{N-1}| > 3)``: 2.0 % for 8 seeds, 0.53 % for 32.
SIGMAS = 3.0

#: Deviation from the spread's mean, in occlusion, that any float32 candidate may have on top
#: of the statistical one: a float32 shader's ``sin``/``cos`` may be off by ``2^-11``
#: (Vulkan's required absolute precision), and AO per direction is a difference of two sines
#: (the attenuated sum telescopes with weights in [0, 1]), so at most ``2^-10``, which the mean
#: over directions keeps (plain float32 arithmetic adds ~1e-6). Rounding adds to the random
#: deviation (``|d| <= |random| + |rounding|``), so it is added to the threshold rather than
#: combined in quadrature. Without it a pixel where every seed agrees (an open plane: spread
#: 0) would flag a candidate that differs by rounding. (The same bound as
#: :data:`~ssao_ref.oracle.metrics.RANGE_TOLERANCE`, below which values outside [0, 1] are
#: rounding.)
FLOAT32_ALLOWANCE = RANGE_TOLERANCE

#: Quantisation steps of UNORM candidates, by bits: ``1 / (2^bits - 1)``. A candidate whose
#: covered values are all whole multiples of one of them (to float32 precision) was stored in
#: that many bits, and may be off by half a step more: 0.5 / 255 for 8 bits.
_UNORM_BITS = (8, 16)

#: Probability that the verdict calls a correct candidate inconsistent, split equally
#: (Bonferroni) over its tests: a fraction test for each non-empty group (all pixels and each
#: band) and a bias test for each group of at least :data:`MIN_BIAS_PIXELS`. With 8 seeds and
#: 10 tests (level 0.001 each) the bias passes within ``|t_7| < 5.41`` error bars and the
#: seeds' bound of the fraction beyond is 4.79 of their standard deviations. 1 %: an oracle
#: that flags one correct shader in a hundred is trusted when it does flag.
FALSE_ALARM = 0.01

#: Smallest group (band) whose bias is tested. The t-test of a bias needs the seeds' means
#: over the group to be about normal, which holds for an average over many pixels of every
#: entry of the 4x4 rotation tile; a group of a few pixels is as spiky as one pixel (at a
#: pixel near an occluder's edge most rotations miss it and a few catch it), and a mean over
#: one pixel of the grazing band of ``default`` at 96x72 (bias 0) came out 14 error bars from
#: the seeds' for a correct candidate. 256 pixels: 16 per tile entry. Smaller groups still
#: report their bias, and their fraction beyond is still tested.
MIN_BIAS_PIXELS = 256

# ---------------------------------------------------------------------------- the methods
@dataclass(frozen=True)
class Method:
    """A screen-space method the limit, the spread and the verdict know (:data:`METHODS`).

    Parameters
    ----------
    name : str
        Its key: the name of its effect (``"hbao"``, ``"gtao"``, ``"hbao_plus"``).
    title : str
        How the verdict's lines name it (``"HBAO"``).
    params : type
        Its frozen parameter dataclass (:class:`~ssao_ref.HBAOParams`, ...): the keyword
        arguments of its kernel.
    counts : (str, str)
        The two count parameters the limit doubles together (``("directions", "steps")``;
        GTAO: ``("slices", "steps")``).
    kernel : callable
        ``kernel(gbuffer, params) -> (H, W) occlusion``.
    bent_kernel : callable, optional
        ``bent_kernel(gbuffer, params) -> ((H, W) occlusion, (H, W, 3) bent normal)`` for a
        method that gives a bent normal (GTAO); None for the others.
    """

    name: str
    title: str
    params: type
    counts: tuple[str, str]
    kernel: Callable[[GBuffer, Any], np.ndarray]
    bent_kernel: Callable[[GBuffer, Any], tuple[np.ndarray, np.ndarray]] | None = None

    def make_params(self, values: dict[str, Any], where: str):
        """``values`` (keyword arguments of the kernel) as ``params``; unknown names are
        refused with the known ones, bad values by the dataclass' own checks.

        Parameters
        ----------
        values : dict
            Keyword arguments of the method's kernel (a subset of its parameters).
        where : str
            What the values are, for the error message (``"hbao_limit"``).

        Returns
        -------
        params instance
            The method's parameter dataclass with these values (defaults elsewhere).
        """
        names = [f.name for f in fields(self.params)]
        unknown = [k for k in values if k not in names]
        if unknown:
            raise ValueError(f"{where}: unknown {self.title} parameter(s) "
                             f"{', '.join(map(repr, unknown))}; the parameters are {', '.join(names)}")
        return self.params(**values)


def _run_hbao(gbuffer: GBuffer, params) -> np.ndarray:
    return hbao(gbuffer, **asdict(params))


def _run_gtao(gbuffer: GBuffer, params) -> np.ndarray:
    return gtao(gbuffer, **asdict(params), bent_normal=False).occlusion


def _run_gtao_bent(gbuffer: GBuffer, params) -> tuple[np.ndarray, np.ndarray]:
    r = gtao(gbuffer, **asdict(params))
    return r.occlusion, r.bent_normal


def _run_hbao_plus(gbuffer: GBuffer, params) -> np.ndarray:
    return hbao_plus(gbuffer, **asdict(params))


#: The methods the limit and the spread are defined for, by name.
METHODS: dict[str, Method] = {
    "hbao": Method("hbao", "HBAO", HBAOParams, ("directions", "steps"), _run_hbao),
    "gtao": Method("gtao", "GTAO", GTAOParams, ("slices", "steps"), _run_gtao, _run_gtao_bent),
    "hbao_plus": Method("hbao_plus", "HBAO+ N.V", HBAOPlusParams, ("directions", "steps"),
                        _run_hbao_plus),
}


def method(name) -> Method:
    """The :class:`Method` called ``name`` (a key of :data:`METHODS`, or a Method itself).

    Parameters
    ----------
    name : str or Method
        ``"hbao"``, ``"gtao"`` or ``"hbao_plus"``; a Method is returned as it is.

    Returns
    -------
    Method
        The method.
    """
    if isinstance(name, Method):
        return name
    return METHODS[check_choice(name, "method", tuple(METHODS))]


def method_of_params(params) -> Method:
    """The :class:`Method` whose parameter dataclass ``params`` is an instance of.

    Parameters
    ----------
    params : HBAOParams, GTAOParams or HBAOPlusParams
        A method's parameters.

    Returns
    -------
    Method
        The method they parametrize.
    """
    for m in METHODS.values():
        if isinstance(params, m.params):
            return m
    raise ValueError(f"params must be one of {', '.join(m.params.__name__ for m in METHODS.values())}, "
                     f"got {type(params).__name__}")


def _covered(gbuffer: GBuffer, layer: int) -> np.ndarray:
    return np.isfinite(gbuffer.depth[layer])


# ---------------------------------------------------------------------------- the limit
@dataclass(frozen=True, eq=False)
class MethodLimit:
    """What :func:`method_limit` (:func:`hbao_limit`, :func:`gtao_limit`,
    :func:`hbao_plus_limit`) returns: a method's converged limit at some settings.

    Parameters
    ----------
    occlusion : (H, W) float32 or float64 (the G-buffer's dtype)
        The method at the last level (``directions`` x ``steps``); 0 on empty pixels.
    error : (H, W) float, same dtype
        Its per-pixel error bar: ``|last - previous|``, the change at the last doubling.
    rmse_change : float
        RMSE of that change over the covered pixels of the evaluated layer (0 when none is
        covered).
    directions, steps : int
        The two counts of the last level: the method's first count (HBAO's and HBAO+'s
        ``directions``, GTAO's ``slices``) and its ``steps`` (:attr:`counts` names them).
    converged : bool
        ``rmse_change < tolerance``; False when ``max_count`` was reached first (the figures
        are then of the last level reached, and its change is larger than asked for).
    params : HBAOParams, GTAOParams or HBAOPlusParams
        The settings of the last level (the given ones with its counts).
    tolerance : float
        The tolerance asked for.
    history : tuple of (int, int, float)
        ``(directions, steps, rmse_change)`` of every doubling, in order: how fast the change
        fell.
    method : str
        The method's name (a key of :data:`METHODS`).
    """

    occlusion: np.ndarray
    error: np.ndarray
    rmse_change: float
    directions: int
    steps: int
    converged: bool
    params: Any
    tolerance: float
    history: tuple[tuple[int, int, float], ...]
    method: str = "hbao"

    @property
    def counts(self) -> dict[str, int]:
        """The last level's counts by the method's names, ``{"slices": 64, "steps": 64}``."""
        first, second = METHODS[self.method].counts
        return {first: self.directions, second: self.steps}

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready scalars: ``method``, the counts, ``rmse_change``, ``max_error`` (the
        largest per-pixel change), ``converged``, ``tolerance``, ``history`` and ``params``."""
        first, second = METHODS[self.method].counts
        return {
            "method": self.method,
            first: self.directions,
            second: self.steps,
            "rmse_change": json_number(self.rmse_change),
            "max_error": json_number(float(np.max(self.error))) if self.error.size else 0.0,
            "converged": self.converged,
            "tolerance": self.tolerance,
            "history": [{first: d, second: s, "rmse_change": json_number(r)}
                        for d, s, r in self.history],
            "params": asdict(self.params),
        }

    def summary(self) -> str:
        """One line: the level reached, its change, and whether that is below the tolerance."""
        m = METHODS[self.method]
        state = "converged" if self.converged else "NOT converged (max_count reached)"
        steps = ", ".join(f"{d}x{s}: {r:.4g}" for d, s, r in self.history)
        return (f"{m.title} limit {state} at {self.directions} {m.counts[0]} x {self.steps} "
                f"{m.counts[1]}: RMSE change {self.rmse_change:.4g} (tolerance "
                f"{self.tolerance:g}); changes {steps}")


#: The name :func:`hbao_limit` has always returned: :class:`MethodLimit`.
HBAOLimit = MethodLimit


def method_limit(gbuffer: GBuffer, method_name="hbao", *, tolerance=LIMIT_TOLERANCE,
                 max_count=LIMIT_MAX_COUNT, **params) -> MethodLimit:
    """A method's own converged limit: its two counts doubled together until it stops changing.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of the method's kernel.
    method_name : {"hbao", "gtao", "hbao_plus"} or Method
        The method (:data:`METHODS`).
    tolerance : float
        RMSE change (occlusion, over the covered pixels of the evaluated layer) between two
        successive levels below which the limit is reached, > 0.
    max_count : int
        Largest value of each count; at least twice the starting counts (one doubling).
    **params
        The method's settings (the fields of its parameter dataclass), kept as given; its two
        counts (``Method.counts``; default the dataclass') are where the doubling starts.

    Returns
    -------
    MethodLimit
        The last level's occlusion, its per-pixel change ``error``, ``rmse_change``, the counts,
        ``converged`` and the ``history`` of changes.

    Raises
    ------
    ValueError
        For a bad tolerance or max_count, an unknown method, an unknown or bad parameter, and
        what the kernel refuses.

    Notes
    -----
    Levels ``(d 2^k, s 2^k)``, ``k = 0, 1, ...`` from the given counts ``(d, s)``, while both
    stay ``<= max_count``; after each doubling the change ``c_k = o_k - o_{k-1}`` is measured as
    ``rmse(c_k)`` over covered pixels, and the first level with ``rmse(c_k) < tolerance`` is
    the limit. Not reaching it is reported (``converged=False``), not raised.

    The error bar is the last change. If the change falls by a ratio ``q`` per doubling
    (``history`` shows it), the error left after level ``k`` is ``c_k q / (1 - q)``: ``c_k``
    itself for first-order convergence (``q = 1/2``, about what HBAO shows on ``default``), 3
    ``c_k`` for ``q = 3/4`` (the slowest measured for HBAO, :data:`LIMIT_TOLERANCE`). It is an
    estimate, not a bound: a pixel whose change happens to be small at the last doubling gets a
    small error bar.

    Jitter is kept as given: the limit does not depend on a pattern to first order, as at 64
    directions the per-pixel rotation spans 1/64 of a turn and the first-step jitter 1/64 of
    the radius; turning it off instead would put every sample of a pixel at the middle of its
    step, another sampling than the settings'. The answer is the method's own computation at
    each level: nothing depends on the image size (the RMSE is a mean), a subset of pixels or a
    speed heuristic.
    """
    m = method(method_name)
    tolerance = check_real(tolerance, "tolerance", positive=True)
    max_count = check_int(max_count, "max_count", minimum=1)
    p = m.make_params(params, f"{m.name}_limit")
    first, second = m.counts
    d, s = getattr(p, first), getattr(p, second)
    if 2 * max(d, s) > max_count:
        raise ValueError(f"max_count must be >= {2 * max(d, s)} (one doubling of {first}={d}, "
                         f"{second}={s}), got {max_count}")
    previous = m.kernel(gbuffer, p)  # validates the G-buffer and the layer
    covered = _covered(gbuffer, p.layer)
    history = []
    converged = False
    while 2 * max(d, s) <= max_count:
        d, s = 2 * d, 2 * s
        p = replace(p, **{first: d, second: s})
        current = m.kernel(gbuffer, p)
        change = np.abs(current.astype(np.float64) - previous)
        rmse = math.sqrt(float(np.mean(change[covered] ** 2))) if covered.any() else 0.0
        history.append((d, s, rmse))
        if rmse < tolerance:
            converged = True
            break
        previous = current
    return MethodLimit(occlusion=current, error=change.astype(current.dtype), rmse_change=rmse,
                       directions=d, steps=s, converged=converged, params=p,
                       tolerance=tolerance, history=tuple(history), method=m.name)


def hbao_limit(gbuffer: GBuffer, *, tolerance=LIMIT_TOLERANCE, max_count=LIMIT_MAX_COUNT,
               **hbao_params) -> MethodLimit:
    """HBAO's own converged limit: directions and steps doubled together until it stops changing.

    :func:`method_limit` of ``"hbao"``; see it for the Notes.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of :func:`~ssao_ref.hbao`.
    tolerance : float
        RMSE change between two successive levels below which the limit is reached, > 0.
    max_count : int
        Largest number of directions and of steps; at least twice the starting counts.
    **hbao_params
        The settings of :func:`~ssao_ref.hbao` (``radius``, ``angle_bias_deg``,
        ``attenuation``, ``jitter``, ``seed``, ``max_radius_px``, ``layer``, ``sampling``,
        ``sample_layers``), kept as given; ``directions`` and ``steps`` (default
        :class:`~ssao_ref.HBAOParams`'s, 8 and 8) are where the doubling starts.

    Returns
    -------
    MethodLimit
        The last level's occlusion, its per-pixel change ``error``, ``rmse_change``, the counts,
        ``converged`` and the ``history`` of changes.

    Examples
    --------
    >>> from ssao_ref import builtin_scene, rasterize
    >>> sc = builtin_scene("corner")
    >>> lim = hbao_limit(rasterize(sc.mesh, sc.camera.resized(48, 36)), radius=0.3)
    >>> lim.converged, lim.rmse_change < 0.005
    (True, True)
    """
    return method_limit(gbuffer, "hbao", tolerance=tolerance, max_count=max_count, **hbao_params)


def gtao_limit(gbuffer: GBuffer, *, tolerance=LIMIT_TOLERANCE, max_count=LIMIT_MAX_COUNT,
               **gtao_params) -> MethodLimit:
    """GTAO's own converged limit: slices and steps doubled together until it stops changing.

    :func:`method_limit` of ``"gtao"`` (either ``variant``); see it for the Notes.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of :func:`~ssao_ref.gtao`.
    tolerance : float
        RMSE change between two successive levels below which the limit is reached, > 0.
    max_count : int
        Largest number of slices and of steps; at least twice the starting counts.
    **gtao_params
        The settings of :func:`~ssao_ref.gtao`, kept as given; ``slices`` and ``steps`` are
        where the doubling starts.

    Returns
    -------
    MethodLimit
        As :func:`method_limit`; ``directions`` holds the slices.
    """
    return method_limit(gbuffer, "gtao", tolerance=tolerance, max_count=max_count, **gtao_params)


def hbao_plus_limit(gbuffer: GBuffer, *, tolerance=LIMIT_TOLERANCE, max_count=LIMIT_MAX_COUNT,
                    **hbao_plus_params) -> MethodLimit:
    """The N.V estimator's own converged limit: directions and steps doubled together.

    :func:`method_limit` of ``"hbao_plus"``; see it for the Notes.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of :func:`~ssao_ref.hbao_plus`.
    tolerance : float
        RMSE change between two successive levels below which the limit is reached, > 0.
    max_count : int
        Largest number of directions and of steps; at least twice the starting counts.
    **hbao_plus_params
        The settings of :func:`~ssao_ref.hbao_plus`, kept as given.

    Returns
    -------
    MethodLimit
        As :func:`method_limit`.
    """
    return method_limit(gbuffer, "hbao_plus", tolerance=tolerance, max_count=max_count,
                        **hbao_plus_params)


# ---------------------------------------------------------------------------- the spread
@dataclass(frozen=True, eq=False)
class MethodSpread:
    """What :func:`method_spread` (:func:`hbao_spread`, :func:`gtao_spread`,
    :func:`hbao_plus_spread`) returns: a method at one setting over several random patterns.

    Parameters
    ----------
    mean : (H, W) float32 or float64 (the G-buffer's dtype)
        Per-pixel mean occlusion over the seeds.
    spread : (H, W) float, same dtype
        Per-pixel sample standard deviation over the seeds (``ddof=1``); 0 where every seed
        agrees (and everywhere with ``jitter=False``, where the seed changes nothing).
    seeds : int
        Number of seeds, >= 2: ``params.seed, params.seed + 1, ..., params.seed + seeds - 1``.
    params : HBAOParams, GTAOParams or HBAOPlusParams
        The settings, ``seed`` the first seed.
    samples : (seeds, H, W) float, same dtype
        Each seed's image: the verdict's bias error bar comes from the seeds' means over a
        band (:meth:`seed_means`), because the pixels of one image are correlated.
    gbuffer : GBuffer
        The input: the verdict takes the covered pixels, depth, normals and camera of layer
        ``params.layer`` from it unless given others.
    method : str
        The method's name (a key of :data:`METHODS`).
    bent_samples : (seeds, H, W, 3) float, same dtype, optional
        Each seed's bent normals, for a method that gives them (GTAO; ``bent_normal=True`` of
        :func:`method_spread`): what :func:`~ssao_ref.oracle.bent_verdict.bent_normal_verdict`
        judges a candidate's against. None otherwise.
    """

    mean: np.ndarray
    spread: np.ndarray
    seeds: int
    params: Any
    samples: np.ndarray
    gbuffer: GBuffer
    method: str = "hbao"
    bent_samples: np.ndarray | None = None

    @property
    def covered(self) -> np.ndarray:
        """``(H, W)`` bool: the pixels covered in the evaluated layer."""
        return _covered(self.gbuffer, self.params.layer)

    def seed_means(self, mask) -> np.ndarray:
        """``(seeds,)`` float64: each seed's mean occlusion over ``mask``; NaN for an empty mask.

        The sample standard deviation of these (``ddof=1``) is the spread of a band's mean
        over patterns. A per-pixel ``rms(spread) / sqrt(pixels)`` is not: the pixels of a
        4x4 tile entry share their rotation and jitter, and neighbours see the same
        occluders (measured 0.7-3 times apart, :func:`same_method_verdict`). Equivalently,
        each seed's deviation from the mean of the others is ``N / (N - 1)`` times its
        deviation from the mean of all.

        Parameters
        ----------
        mask : (H, W) bool array
            The pixels averaged, on the spread's frame.

        Returns
        -------
        (seeds,) float64 array
            Each seed's mean occlusion over the mask.
        """
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != self.mean.shape:
            raise ValueError(f"mask must have shape {self.mean.shape}, got {mask.shape}")
        if not mask.any():
            return np.full(self.seeds, np.nan)
        return self.samples[:, mask].astype(np.float64).mean(axis=1)


#: The name :func:`hbao_spread` has always returned: :class:`MethodSpread`.
HBAOSpread = MethodSpread


def method_spread(gbuffer: GBuffer, method_name="hbao", *, seeds=8, bent_normal=None,
                  **params) -> MethodSpread:
    """A method at one setting over several seeds of its random pattern: what a correct
    implementation may differ by.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of the method's kernel.
    method_name : {"hbao", "gtao", "hbao_plus"} or Method
        The method (:data:`METHODS`).
    seeds : int
        Number of seeds (random rotation/jitter tiles), >= 2: a standard deviation needs two
        draws, and the verdict's tests are Student-t with ``seeds - 1`` degrees of freedom
        (8: a pixel beyond 3 spreads has probability 2.0 %; 32: 0.53 %, and the bias test's
        critical value falls from 5.4 to 3.6 error bars, for 10 tests).
    bent_normal : bool, optional
        Keep each seed's bent normals too (``bent_samples``), for a method that gives them
        (GTAO: about 1.2x the time of occlusion alone). Default: True for such a method,
        False for the others; True for another is refused.
    **params
        The method's settings, kept as given; ``seed`` (default 0) is the first of the seeds
        ``seed .. seed + seeds - 1``.

    Returns
    -------
    MethodSpread
        ``mean``, ``spread`` (``ddof=1``), ``seeds``, ``params`` and every seed's image.

    Raises
    ------
    ValueError
        For ``seeds`` < 2 or not an integer, an unknown method, an unknown or bad parameter,
        and what the kernel refuses.

    Notes
    -----
    The seeds include the user's own default seed 0: a candidate that is ssao-ref's kernel at
    one of the spread's seeds is part of the mean, so it lies closer to it than an independent
    draw would, and the verdict is conservative for it (it can only pass more easily). A GPU
    shader has its own pattern and is independent of every seed; to judge ssao-ref itself as
    an independent candidate, use a seed outside ``seed .. seed + seeds - 1`` for it.

    Every pixel's rotation and jitter are uniform over the seeds (the tile's entries are
    stratified within a tile, not across seeds), so at a pixel the seeds' values are
    independent draws of what the method gives there under a random pattern. The mean and
    spread are computed in float64 and stored in the G-buffer's dtype.
    """
    m = method(method_name)
    if isinstance(seeds, bool) or not isinstance(seeds, (int, np.integer)):
        raise ValueError(f"seeds must be an integer >= 2, got {seeds!r}")
    if seeds < 2:
        raise ValueError(f"seeds must be >= 2 (a sample standard deviation needs two draws), "
                         f"got {seeds}")
    seeds = int(seeds)
    if bent_normal is None:
        bent_normal = m.bent_kernel is not None
    elif not isinstance(bent_normal, (bool, np.bool_)):
        raise ValueError(f"bent_normal must be True, False or None, got {bent_normal!r}")
    if bent_normal and m.bent_kernel is None:
        raise ValueError(f"bent_normal=True: {m.title} gives no bent normal (GTAO does)")
    p = m.make_params(params, f"{m.name}_spread")
    bent = None
    for i in range(seeds):
        pi = replace(p, seed=p.seed + i) if i else p
        if bent_normal:
            occ, b = m.bent_kernel(gbuffer, pi)
        else:
            occ = m.kernel(gbuffer, pi)
        if i == 0:
            samples = np.empty((seeds,) + occ.shape, occ.dtype)
            if bent_normal:
                bent = np.empty((seeds,) + b.shape, b.dtype)
        samples[i] = occ
        if bent_normal:
            bent[i] = b
    wide = samples.astype(np.float64)
    return MethodSpread(mean=wide.mean(axis=0).astype(samples.dtype),
                        spread=wide.std(axis=0, ddof=1).astype(samples.dtype),
                        seeds=seeds, params=p, samples=samples, gbuffer=gbuffer, method=m.name,
                        bent_samples=bent)


def hbao_spread(gbuffer: GBuffer, *, seeds=8, **hbao_params) -> MethodSpread:
    """HBAO at one setting over several seeds of its random pattern: what a correct
    implementation may differ by.

    :func:`method_spread` of ``"hbao"``; see it for the Notes.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of :func:`~ssao_ref.hbao`.
    seeds : int
        Number of seeds, >= 2.
    **hbao_params
        The settings of :func:`~ssao_ref.hbao`, kept as given; ``seed`` (default 0) is the
        first of the seeds ``seed .. seed + seeds - 1``.

    Returns
    -------
    MethodSpread
        ``mean``, ``spread`` (``ddof=1``), ``seeds``, ``params`` and every seed's image.
    """
    return method_spread(gbuffer, "hbao", seeds=seeds, **hbao_params)


def gtao_spread(gbuffer: GBuffer, *, seeds=8, bent_normal=True, **gtao_params) -> MethodSpread:
    """GTAO at one setting over several seeds of its random pattern (:func:`method_spread` of
    ``"gtao"``): what a correct GTAO implementation may differ by, in occlusion and (unless
    ``bent_normal=False``) in bent normals (``bent_samples``, which
    :func:`~ssao_ref.oracle.bent_verdict.bent_normal_verdict` judges against).

    Parameters
    ----------
    gbuffer : GBuffer
        The input of :func:`~ssao_ref.gtao`.
    seeds : int
        Number of seeds, >= 2.
    bent_normal : bool
        Keep each seed's bent normals (default True).
    **gtao_params
        The settings of :func:`~ssao_ref.gtao`, kept as given.

    Returns
    -------
    MethodSpread
        As :func:`method_spread`.
    """
    return method_spread(gbuffer, "gtao", seeds=seeds, bent_normal=bent_normal, **gtao_params)


def hbao_plus_spread(gbuffer: GBuffer, *, seeds=8, **hbao_plus_params) -> MethodSpread:
    """The N.V estimator at one setting over several seeds (:func:`method_spread` of
    ``"hbao_plus"``): what a correct implementation of it may differ by.

    Parameters
    ----------
    gbuffer : GBuffer
        The input of :func:`~ssao_ref.hbao_plus`.
    seeds : int
        Number of seeds, >= 2.
    **hbao_plus_params
        The settings of :func:`~ssao_ref.hbao_plus`, kept as given.

    Returns
    -------
    MethodSpread
        As :func:`method_spread`.
    """
    return method_spread(gbuffer, "hbao_plus", seeds=seeds, **hbao_plus_params)


# ---------------------------------------------------------------------------- the verdict
@dataclass(frozen=True)
class BandVerdict:
    """The verdict's figures over one group of pixels (all covered pixels, or one band).

    Parameters
    ----------
    pixels : int
        Number of pixels (0: NaN figures, and the group passes: nothing to test).
    beyond : int
        Pixels with ``|candidate - mean| > SIGMAS * sqrt(1 + 1/N) * spread + allowance``.
    beyond_fraction : float
        ``beyond / pixels``.
    allowed_fraction : float
        The largest fraction that passes: the larger of the binomial bound (the ``1 - alpha``
        quantile of ``Binomial(pixels, Verdict.pixel_probability)``, over ``pixels``) and
        the seeds' bound (``seed_fraction + Verdict.fraction_critical * seed_fraction_spread
        * sqrt(1 + 1/N)``); see :func:`same_method_verdict`.
    seed_fraction, seed_fraction_spread : float
        Mean and sample standard deviation over the seeds of each seed's fraction beyond,
        judged against the other seeds (leave-one-out); NaN for fewer than 3 seeds.
    bias : float
        Mean of ``candidate - mean`` (occlusion): > 0 over-occludes.
    bias_error : float
        Its standard error from the seeds: the sample standard deviation of the seeds' means
        over the group, times ``sqrt(1 + 1/N)``.
    bias_limit : float
        The largest ``|bias|`` that passes: ``Verdict.bias_critical * bias_error + allowance``.
    bias_tested : bool
        Whether the bias was tested: groups under :data:`MIN_BIAS_PIXELS` pixels report it
        but do not test it.
    rmse : float
        RMS of ``candidate - mean`` (for information).
    spread_rms : float
        RMS of the per-pixel spread (for information: the typical per-pixel deviation of a
        correct candidate is ``sqrt(1 + 1/N)`` times it).
    beyond_ok, bias_ok : bool
        ``beyond_fraction <= allowed_fraction``; ``|bias| <= bias_limit`` (True when not
        tested).
    consistent : bool
        Both.
    """

    pixels: int
    beyond: int
    beyond_fraction: float
    allowed_fraction: float
    seed_fraction: float
    seed_fraction_spread: float
    bias: float
    bias_error: float
    bias_limit: float
    bias_tested: bool
    rmse: float
    spread_rms: float
    beyond_ok: bool
    bias_ok: bool
    consistent: bool

    @property
    def bias_sigmas(self) -> float:
        """``bias / bias_error`` (inf for a bias with error 0, NaN for 0 / 0)."""
        if self.bias_error > 0:
            return self.bias / self.bias_error
        return math.nan if self.bias == 0 or math.isnan(self.bias) else math.copysign(math.inf, self.bias)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN -> None, inf -> "inf"), with ``bias_sigmas``."""
        d = {f.name: json_number(getattr(self, f.name)) for f in fields(BandVerdict)}
        d["bias_sigmas"] = json_number(self.bias_sigmas)
        return d


@dataclass(frozen=True, eq=False)
class Verdict:
    """What :func:`same_method_verdict` returns: is the candidate the spread's method (HBAO,
    GTAO, HBAO+'s N.V estimator) at these settings.

    Parameters
    ----------
    consistent : bool
        True when every non-empty group (all pixels, each band) passes both tests.
    overall : BandVerdict
        The figures over every covered pixel.
    bands : dict of str to BandVerdict
        The figures per band of :data:`~ssao_ref.oracle.metrics.BANDS`.
    seeds : int
        The spread's number of seeds ``N``.
    params : HBAOParams, GTAOParams or HBAOPlusParams
        The spread's settings.
    candidate_is : str
        How the candidate was read.
    allowance : float
        The rounding allowance used: unless given, :data:`FLOAT32_ALLOWANCE` plus half the
        candidate's quantisation step.
    quantisation_step : float
        The candidate's detected UNORM step (``1/255``, ``1/65535``), or 0 for a float
        candidate (and for a given ``allowance``, where it is not looked for).
    false_alarm : float
        The probability budget of calling a correct candidate inconsistent
        (:data:`FALSE_ALARM` unless given).
    test_level : float
        Each test's share of it: ``false_alarm`` over the number of tests (a fraction test
        per non-empty group, a bias test per group of :data:`MIN_BIAS_PIXELS` or more).
    pixel_probability : float
        ``P(|t_{N-1}| > SIGMAS)``: the probability that a pixel of a correct candidate is
        beyond (for normal per-pixel values; the allowance only lowers it).
    fraction_critical : float
        The ``1 - test_level`` quantile of ``t_{N-1}``: the seeds' bound of the fraction
        beyond, in standard deviations of the seeds' fractions.
    bias_critical : float
        The ``1 - test_level / 2`` quantile of ``t_{N-1}``: the bias limit in error bars.
    below_0, above_1, out_of_range : int
        Covered candidate values outside ``[0, 1]`` (as :class:`~ssao_ref.Comparison`).
    out_of_range_fraction : float
        ``out_of_range / overall.pixels``.
    orientation : {"given", "flipud", "fliplr"}
        As :class:`~ssao_ref.Comparison`, against the spread's mean.
    flip_rmse_ratio : dict of str to float
        As :class:`~ssao_ref.Comparison`.
    swap_rmse_ratio : float
        As :class:`~ssao_ref.Comparison`, against the spread's mean.
    beyond_mask : (H, W) bool
        The pixels beyond (for a picture of where the candidate departs; not in
        :meth:`to_dict`).
    method : str
        The spread's method (a key of :data:`METHODS`).
    other_variant_rmse_ratio : float
        For a GTAO candidate found not consistent: its RMSE to GTAO's other variant (a mean
        of :data:`VARIANT_DRAWS` seeds) over its RMSE to the spread's mean; NaN otherwise.
    variant_hint : str or None
        The other variant, when the candidate fits it as a correct candidate of it would
        (named in a warning); None otherwise.
    visibility_scale, scale_rmse_ratio : float
        :func:`~ssao_ref.oracle.metrics.scale_check` against the spread's mean: the
        candidate's least-squares scale (of its occlusion, or of its visibility, whichever
        fits better) and its RMSE scaled back over the as-given RMSE (a strength knob or a
        working term is named in a warning).
    scale_of : {"occlusion", "visibility"} or None
        What the candidate fits clearly better scaled in, when a warning named it; None
        otherwise.
    """

    consistent: bool
    overall: BandVerdict
    bands: dict[str, BandVerdict]
    seeds: int
    params: Any
    candidate_is: str
    allowance: float
    quantisation_step: float
    false_alarm: float
    test_level: float
    pixel_probability: float
    fraction_critical: float
    bias_critical: float
    below_0: int
    above_1: int
    out_of_range: int
    out_of_range_fraction: float
    orientation: str
    flip_rmse_ratio: dict[str, float] = field(default_factory=dict)
    swap_rmse_ratio: float = math.nan
    beyond_mask: np.ndarray | None = None
    method: str = "hbao"
    other_variant_rmse_ratio: float = math.nan
    variant_hint: str | None = None
    visibility_scale: float = math.nan
    scale_rmse_ratio: float = math.nan
    scale_of: str | None = None

    def groups(self) -> dict[str, BandVerdict]:
        """``{"all": overall, **bands}``."""
        return {"all": self.overall, **self.bands}

    def failures(self) -> list[str]:
        """One short phrase per failed test, ``"halo: 12.5% beyond (allowed 3.3%)"``."""
        out = []
        for name, g in self.groups().items():
            if g.pixels and not g.beyond_ok:
                out.append(f"{name}: {g.beyond_fraction:.2%} of {g.pixels} pixels beyond "
                           f"{SIGMAS:g} spreads (allowed {g.allowed_fraction:.2%})")
            if g.pixels and not g.bias_ok:  # only a tested bias fails
                out.append(f"{name}: bias {g.bias:+.3g} (allowed +-{g.bias_limit:.3g}, "
                           f"{_sigmas(g.bias_sigmas)} error bars)")
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``consistent``, ``overall`` and ``bands`` (figures), the statistics
        (``seeds``, ``allowance``, ``quantisation_step``, ``false_alarm``, ``test_level``,
        ``pixel_probability``, ``fraction_critical``, ``bias_critical``, ``sigmas``), the
        slips, ``failures`` and ``params``."""
        d: dict[str, Any] = {"consistent": self.consistent, "overall": self.overall.to_dict(),
                             "bands": {k: b.to_dict() for k, b in self.bands.items()}}
        for name in ("seeds", "candidate_is", "allowance", "quantisation_step", "false_alarm",
                     "test_level", "pixel_probability", "fraction_critical", "bias_critical",
                     "below_0", "above_1", "out_of_range", "out_of_range_fraction",
                     "orientation", "swap_rmse_ratio", "other_variant_rmse_ratio",
                     "variant_hint", "visibility_scale", "scale_rmse_ratio", "scale_of"):
            d[name] = json_number(getattr(self, name))
        d["sigmas"] = SIGMAS
        d["flip_rmse_ratio"] = {k: json_number(v) for k, v in self.flip_rmse_ratio.items()}
        d["failures"] = self.failures()
        d["params"] = asdict(self.params)
        d["method"] = self.method
        return d

    def summary(self) -> str:
        """One line: the decision, the overall figures, and each failed test."""
        o = self.overall
        head = ("consistent with" if self.consistent else "NOT consistent with")
        title = METHODS[self.method].title
        line = (f"{head} {title} at these settings ({self.seeds} seeds): "
                f"{o.beyond_fraction:.2%} of {o.pixels} pixels beyond {SIGMAS:g} spreads "
                f"(allowed {o.allowed_fraction:.2%}), bias {o.bias:+.3g} "
                + (f"(allowed +-{o.bias_limit:.3g})" if o.bias_tested else "(untested)"))
        if o.pixels == 0:
            line = f"{head} {title} at these settings ({self.seeds} seeds): no covered pixel"
        notes = self.failures()
        if self.orientation != "given":
            notes.append(f"it fits better {self.orientation}")
        if self.swap_rmse_ratio < FLIP_RATIO:
            other = "occlusion" if self.candidate_is == "visibility" else "visibility"
            notes.append(f"it fits better read as {other}")
        if self.variant_hint:
            notes.append(f"it fits GTAO's variant={self.variant_hint!r} better")
        if self.scale_of is not None:  # (named by scale_check)
            notes.append(f"it fits better with its {self.scale_of} divided by "
                         f"{self.visibility_scale:.4g}")
        if self.out_of_range:
            notes.append(f"{self.out_of_range} value(s) outside [0, 1]")
        return line + ("; " + "; ".join(notes) if notes else "")

    def table(self) -> str:
        """A short text table: one row for all covered pixels and one per band: the fraction
        beyond and its allowed value, the bias, its error bar and limit, the bias in error bars
        (``t``), and whether the group passes."""
        head = (f"{'pixels':<10}{'count':>8}{'beyond':>9}{'allowed':>9}{'bias':>11}"
                f"{'error':>10}{'limit':>10}{'t':>10}  ok")
        rows = [head]
        for name, g in self.groups().items():
            if g.pixels == 0:
                rows.append(f"{name:<10}{0:>8d}" + "".join(f"{'-':>{w}}" for w in (9, 9, 11, 10, 10, 10)))
                continue
            ok = "yes" if g.consistent else "NO"
            limit = f"{g.bias_limit:.2e}" if g.bias_tested else "untested"
            rows.append(f"{name:<10}{g.pixels:>8d}{g.beyond_fraction:>9.2%}{g.allowed_fraction:>9.2%}"
                        f"{g.bias:>+11.3e}{g.bias_error:>10.2e}{limit:>10}"
                        f"{_sigmas(g.bias_sigmas):>10}  {ok}")
        return "\n".join(rows)


def _sigmas(v: float) -> str:
    """A bias in error bars, at most 9 characters (a wrong shader's are in the thousands)."""
    if math.isnan(v) or math.isinf(v):
        return f"{v:+}".replace("+nan", "nan")
    return f"{v:+.2f}" if abs(v) < 1e5 else f"{v:+.2e}"


def _seed_beyond_counts(wide, mean, sd, covered, masks, allowance) -> np.ndarray | None:
    """``(N, groups)`` int: each seed's count of pixels beyond, per group, judged as a
    candidate against the other ``N - 1`` seeds (leave-one-out); None for ``N < 3`` (the
    others' standard deviation needs two of them).

    With ``d_i = x_i - mean``, ``x_i`` lies ``N / (N - 1) d_i`` from the others' mean, and
    their sum of squares is ``(N - 1) sd^2 - N / (N - 1) d_i^2`` (clipped at 0 against
    rounding)."""
    N = wide.shape[0]
    if N < 3:
        return None
    ss = (N - 1) * sd * sd
    k = SIGMAS * math.sqrt(1.0 + 1.0 / (N - 1))
    counts = np.zeros((N, len(masks)), np.int64)
    for i in range(N):
        d = wide[i] - mean
        others_sd = np.sqrt(np.maximum(ss - d * d * (N / (N - 1)), 0.0) / (N - 2))
        b = covered & (np.abs(d) * (N / (N - 1)) > k * others_sd + allowance)
        counts[i] = [np.count_nonzero(b & m) for m in masks]
    return counts


def _quantisation_step(values: np.ndarray) -> float:
    """The UNORM step ``1 / (2^bits - 1)`` of :data:`_UNORM_BITS` of which every value is a
    whole multiple, the smallest such bits first; 0 when none (a float image).

    ``v / (2^b - 1)`` stored in float32 is off by at most half an ulp below 1, ``2^-25``:
    ``2^(b - 25)`` in units of the step; the test allows 8 times that. A float image passes
    by chance only if every non-trivial value falls that close to a multiple (per value: 1e-4
    for 8 bits, 3 % for 16), so only an image with almost no non-trivial pixel can be taken
    for a UNORM one, and that only widens the allowance by half a step."""
    for bits in _UNORM_BITS:
        levels = 2.0**bits - 1.0
        q = values * levels
        if np.all(np.abs(q - np.rint(q)) <= 2.0 ** (bits - 22)):
            return 1.0 / levels
    return 0.0


def verdict_frame(spread: MethodSpread, shape, *, depth=None, normal=None, camera=None):
    """The frame a candidate of ``shape`` is judged on against ``spread`` (both verdicts): the
    spread's frame, or for a G-buffer with a guard band its view; and the depth, normals and
    view vectors there (the spread's G-buffer's unless given).

    Parameters
    ----------
    spread : MethodSpread
        The spread.
    shape : tuple
        The candidate's shape, ``(H, W)`` or ``(H, W, 3)``.
    depth, normal, camera : optional
        As :func:`same_method_verdict`.

    Returns
    -------
    crop : tuple of 2 slices
        The candidate's pixels in the spread's frame.
    depth : (H, W) float64
        Layer ``spread.params.layer``'s depth (``inf`` empty; NaN refused).
    normal : (H, W, 3) float
        Its normals.
    view : (H, W, 3) float64
        The vectors to the eye.
    """
    layer = spread.params.layer
    gb = spread.gbuffer
    frame = spread.mean.shape
    image, extra = tuple(shape[:2]), tuple(shape[2:])
    crop = (slice(None), slice(None))
    view_cam = gb.camera
    if image != frame:
        g = gb.camera.guard_band
        inner = (frame[0] - 2 * g, frame[1] - 2 * g)
        if g and image == inner:
            crop, view_cam = gb.camera.inner, gb.camera.without_guard_band()
        else:
            also = f" (or {inner + extra}, its view without the guard band)" if g else ""
            raise ValueError(f"candidate has shape {tuple(shape)}, the spread {frame + extra}{also}")
    d = (gb.depth[layer][crop] if depth is None
         else layer_image(depth, "depth", image, layer, vector=False)).astype(np.float64)
    if np.isnan(d).any():
        count, first = count_and_first(np.isnan(d))
        raise ValueError(f"depth has {count} NaN value(s); the first at {pixel_text(first)}")
    n = gb.normal[layer][crop] if normal is None else layer_image(normal, "normal", image, layer,
                                                                   vector=True)
    cam = view_cam if camera is None else camera
    if tuple(cam.shape) != image:
        raise ValueError(f"camera is {cam.width}x{cam.height}, the candidate {image[1]}x{image[0]}")
    return crop, d, n, -cam.pixel_directions_eye(np.float64, writeable=False)


def layer_image(value, name: str, shape: tuple[int, int], layer: int, vector: bool) -> np.ndarray:
    """``(H, W)`` (``(H, W, 3)``) from an image, or layer ``layer`` of an ``(L, H, W[, 3])`` stack:
    how both verdicts take a depth or normal buffer given for the spread's layer.

    Parameters
    ----------
    value : array_like
        The image, or the stack.
    name : str
        What it is, for the message.
    shape : (int, int)
        The image's ``(H, W)``.
    layer : int
        The layer taken from a stack.
    vector : bool
        Whether it is a vector image (a last axis of 3).

    Returns
    -------
    ndarray
        The image.
    """
    a = as_image(value, name)
    want = shape + ((3,) if vector else ())
    if a.shape == want:
        return a
    if a.ndim == len(want) + 1 and a.shape[1:] == want and a.shape[0] > layer:
        return a[layer]
    raise ValueError(f"{name} must have shape {want} (or (L,) + {want} with L > {layer}, of which "
                     f"layer {layer} is used) like the spread, got {a.shape}")


def same_method_verdict(candidate, spread: MethodSpread, *, depth=None, normal=None, camera=None,
                        candidate_is="visibility", allowance=None,
                        false_alarm=FALSE_ALARM) -> Verdict:
    """Whether a candidate AO image is consistent with the spread's method (HBAO, GTAO, the N.V
    estimator) at the spread's settings.

    Parameters
    ----------
    candidate : (H, W) float array
        The implementation's AO image; visibility (``1 - occlusion``) unless
        ``candidate_is="occlusion"``. On the spread's frame, or, for a G-buffer with a guard
        band, on its view (the spread is then cropped to the view). NaN or inf on a covered
        pixel is refused (how many and where).
    spread : MethodSpread
        :func:`hbao_spread` (:func:`gtao_spread`, :func:`hbao_plus_spread`) at the settings the
        candidate claims.
    depth : (H, W) or (L, H, W) float array, optional
        Positive linear depth (``inf`` where empty; layer ``spread.params.layer`` of a
        stack): the covered pixels and the halo band. Default: the spread's G-buffer's.
    normal : (H, W, 3) or (L, H, W, 3) float array, optional
        Unit eye-space normals: the grazing band. Default: the spread's G-buffer's.
    camera : Camera, optional
        The view vectors of the grazing test. Default: the spread's G-buffer's camera.
    candidate_is : {"visibility", "occlusion"}
        What ``candidate`` holds.
    allowance : float, optional
        Deviation (occlusion) allowed on top of the statistical one, per pixel and on the
        bias, >= 0. Default: :data:`FLOAT32_ALLOWANCE` (float32 trigonometry) plus half the
        candidate's quantisation step when its covered values are all multiples of
        ``1/255`` or ``1/65535`` (an 8- or 16-bit UNORM image: ``0.5/255`` more). Pass 0 to
        judge a float64 port of this code exactly.
    false_alarm : float
        Probability of calling a correct candidate inconsistent, in (0, 1)
        (:data:`FALSE_ALARM`).

    Returns
    -------
    Verdict
        ``consistent``, the figures overall and per band, the statistics used and the slips.

    Raises
    ------
    ValueError
        For a spread that is not a :class:`MethodSpread`, shapes that differ from the spread's,
        a bad ``candidate_is``, ``allowance`` or ``false_alarm``, NaN in ``depth``, and NaN or
        inf in the candidate on a covered pixel.

    Warns
    -----
    CandidateWarning
        For candidate values outside ``[0, 1]``, and for a candidate that fits the spread's
        mean clearly better flipped (as :func:`~ssao_ref.oracle.metrics.compare`).

    Notes
    -----
    ``N`` seeds give per pixel the mean ``m`` and the sample standard deviation ``s`` (``N -
    1`` degrees of freedom). A correct candidate ``c`` is one more draw, independent of them:
    ``c - m`` has the variance ``sigma^2 (1 + 1/N)``, so the effective spread is
    ``s sqrt(1 + 1/N)`` and, for normal per-pixel values, ``(c - m) / (s sqrt(1 + 1/N))`` is
    ``t_{N-1}``. The groups are all covered pixels and each band; each test has the level
    ``alpha = false_alarm / tests`` (:data:`FALSE_ALARM`).

    (a) *Pixels beyond.* A pixel is beyond when ``|c - m| > 3 s sqrt(1 + 1/N) + allowance``:
        for a correct candidate and normal values with probability ``p = P(|t_{N-1}| > 3)``
        (2.0 % for 8 seeds). The fraction beyond passes up to the larger of two bounds:

        - *binomial*: the ``1 - alpha`` quantile of ``Binomial(n, p)`` over ``n``: about ``p``
          for a large group, more for a small one (4 of a band of 25 pixels);
        - *the seeds'*: each seed judged as a candidate against the other ``N - 1``
          (leave-one-out) is beyond on a fraction ``f_i`` of the group; a correct candidate's
          fraction is one more such draw, so it passes up to
          ``mean(f) + t_{N-1}(1 - alpha) std(f) sqrt(1 + 1/N)``.

        Both are needed. The pixels of one image are correlated (the 4x4 tile repeats:
        every pixel of an entry shares its rotation and jitter), so the fraction of a
        candidate varies far more than a binomial count, and it does not average out with
        the image size: on ``cornell-box`` (bias 10 deg, radius 1) ten candidates against one
        spread were beyond on 1.4 % on average and up to 3.7 %, at 128x96 and at 256x192
        alike, while the binomial bound at 256x192 is 2.2 %. The seeds' fractions carry that
        variation (and the real tails of per-pixel values, which need not be normal);
        against ``N - 1`` seeds they are a little larger than against ``N``, which keeps the
        bound on the safe side. The binomial bound covers a group where the seeds happen to
        agree (every ``f_i = 0``). Passing below the larger bound is at most as likely as
        below either, so the level holds if either model does.
    (b) *Bias.* ``B = mean(c - m)`` over the group. Its error bar is not ``s / sqrt(n)``
        (pixels are correlated: the seeds' spread of a band's mean is 0.7-3 times the
        per-pixel ``rms(s) / sqrt(n)``, measured with 32 seeds at 160x120 on ``default``,
        ``cornell-box`` and ``thin-rods``) but the seeds' own: their means over the group
        ``b_i`` give ``s_B = std(b_i, ddof=1)`` and the error bar ``s_B sqrt(1 + 1/N)``
        (the candidate's mean and the mean of ``N``). ``B / (s_B sqrt(1 + 1/N))`` is
        ``t_{N-1}`` for a candidate whose pattern is like a seed's (independent per-pixel
        draws average out more: the test is then on the safe side), and the bias passes when
        ``|B| <= t_{N-1}(1 - alpha / 2) s_B sqrt(1 + 1/N) + allowance`` (5.41 error bars for 8
        seeds and 10 tests); the allowance bounds the mean rounding error as it bounds each
        pixel's. Groups under :data:`MIN_BIAS_PIXELS` pixels are not bias-tested (the
        seeds' means of a few pixels are far from normal).

    Measured false alarms: 0 of 384 verdicts (8 scenes at 96x72, 8 spreads each of 8 seeds,
    3 ssao-ref candidates with other seeds and 3 per-pixel random patterns per spread) with
    the default settings, with ``angle_bias_deg=0`` and with ``angle_bias_deg=10, radius=1``
    at 128x96.

    With ``jitter=False`` every seed gives the same image: the spread is 0 and the verdict
    is an exact comparison within the allowance.

    Cost: the seeds' images in float64 (``8 N H W`` bytes: 130 MB for 8 seeds at 1920x1080)
    and ``O(N H W)`` arithmetic; nothing depends on the image size but the bands' sizes.

    Examples
    --------
    See the module docstring.
    """
    if not isinstance(spread, MethodSpread):
        raise ValueError(f"spread must be a MethodSpread (from hbao_spread, gtao_spread or "
                         f"hbao_plus_spread), got {type(spread).__name__}")
    check_choice(candidate_is, "candidate_is", CANDIDATE_IS)
    if allowance is not None:
        allowance = check_real(allowance, "allowance", nonnegative=True)
    false_alarm = check_real(false_alarm, "false_alarm")
    if not 0.0 < false_alarm < 1.0:
        raise ValueError(f"false_alarm must be in (0, 1), got {false_alarm}")
    cand = as_image(candidate, "candidate")
    crop, d, n, view = verdict_frame(spread, cand.shape, depth=depth, normal=normal,
                                     camera=camera)
    cand = cand.astype(np.float64)
    covered = np.isfinite(d)
    check_candidate_finite(cand, covered)
    below_0, above_1 = range_slips(cand, covered, candidate_is, stacklevel=3)
    step = 0.0
    if allowance is None:
        step = _quantisation_step(cand[covered])
        allowance = FLOAT32_ALLOWANCE + 0.5 * step
    occ = 1.0 - cand if candidate_is == "visibility" else cand

    N = spread.seeds
    wide = spread.samples[(slice(None),) + crop].astype(np.float64)  # (N, H, W)
    bad = covered & ~np.isfinite(wide).all(axis=0)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"spread.samples has non-finite values on {count} covered pixel(s), the "
                         f"first at {pixel_text(first)}: the spread is damaged (remake it)")
    mean = wide.mean(axis=0)
    sd = wide.std(axis=0, ddof=1)
    orientation, flip_ratio = orientation_check(occ, mean, covered,
                                                 f"{METHODS[spread.method].title} mean",
                                                 stacklevel=3)
    swap_ratio = reading_check(occ, mean, covered, f"{METHODS[spread.method].title} mean",
                               candidate_is, stacklevel=3)
    scale, scale_ratio, scale_of = scale_check(occ, mean, covered,
                                               f"{METHODS[spread.method].title} mean",
                                     stacklevel=3, warn=orientation == "given"
                                     and not swap_ratio < FLIP_RATIO)
    dev = np.where(covered, occ - mean, 0.0)
    beyond = covered & (np.abs(dev) > SIGMAS * math.sqrt(1.0 + 1.0 / N) * sd + allowance)
    masks = {"all": covered, **band_masks(covered, depth=d, normal=n, view=view)}
    sizes = {name: int(m.sum()) for name, m in masks.items()}
    tests = sum(1 for c in sizes.values() if c) + sum(1 for c in sizes.values() if c >= MIN_BIAS_PIXELS)
    level = false_alarm / max(tests, 1)
    p = float(2.0 * stats.t.sf(SIGMAS, N - 1))
    t_one = float(stats.t.ppf(1.0 - level, N - 1))  # the fraction test is one-sided
    t_two = float(stats.t.ppf(1.0 - level / 2.0, N - 1))  # the bias test two-sided
    seed_counts = _seed_beyond_counts(wide, mean, sd, covered, list(masks.values()), allowance)
    inflate = math.sqrt(1.0 + 1.0 / N)

    def judge(g: int, mask: np.ndarray) -> BandVerdict:
        count = int(mask.sum())
        if count == 0:
            nan = math.nan
            return BandVerdict(0, 0, nan, nan, nan, nan, nan, nan, nan, False, nan, nan,
                               True, True, True)
        k = int(beyond[mask].sum())
        allowed = float(stats.binom.ppf(1.0 - level, count, p)) / count
        seed_fraction = seed_fraction_spread = math.nan
        if seed_counts is not None:
            f = seed_counts[:, g] / count
            seed_fraction, seed_fraction_spread = float(f.mean()), float(f.std(ddof=1))
            allowed = max(allowed, seed_fraction + t_one * seed_fraction_spread * inflate)
        bias = float(dev[mask].mean())
        seed_means = wide[:, mask].mean(axis=1)
        bias_error = float(seed_means.std(ddof=1)) * inflate
        bias_limit = t_two * bias_error + allowance
        bias_tested = count >= MIN_BIAS_PIXELS
        beyond_ok = k / count <= allowed
        bias_ok = abs(bias) <= bias_limit or not bias_tested
        return BandVerdict(
            pixels=count, beyond=k, beyond_fraction=k / count, allowed_fraction=allowed,
            seed_fraction=seed_fraction, seed_fraction_spread=seed_fraction_spread,
            bias=bias, bias_error=bias_error, bias_limit=bias_limit, bias_tested=bias_tested,
            rmse=math.sqrt(float(np.mean(dev[mask] ** 2))),
            spread_rms=math.sqrt(float(np.mean(sd[mask] ** 2))),
            beyond_ok=beyond_ok, bias_ok=bias_ok, consistent=beyond_ok and bias_ok,
        )

    judged = {name: judge(g, m) for g, (name, m) in enumerate(masks.items())}
    overall = judged.pop("all")
    out = below_0 + above_1
    consistent = overall.consistent and all(b.consistent for b in judged.values())
    variant_ratio, hint = math.nan, None
    if not consistent and spread.method == "gtao":
        variant_ratio, hint = _variant_check(occ, spread, crop, covered, stacklevel=3)
    return Verdict(
        consistent=consistent,
        overall=overall, bands=judged, seeds=N, params=spread.params, method=spread.method, candidate_is=candidate_is,
        allowance=allowance, quantisation_step=step, false_alarm=false_alarm, test_level=level,
        pixel_probability=p, fraction_critical=t_one, bias_critical=t_two, below_0=below_0, above_1=above_1, out_of_range=out,
        out_of_range_fraction=out / overall.pixels if overall.pixels else 0.0,
        orientation=orientation, flip_rmse_ratio=flip_ratio, swap_rmse_ratio=swap_ratio,
        beyond_mask=beyond, other_variant_rmse_ratio=variant_ratio, variant_hint=hint,
        visibility_scale=scale, scale_rmse_ratio=scale_ratio, scale_of=scale_of,
    )


#: Draws of the other variant :func:`same_method_verdict` averages for its variant hint.
VARIANT_DRAWS = 4


def _variant_check(occ, spread: MethodSpread, crop, covered, *,
                   stacklevel: int) -> tuple[float, str | None]:
    """For a GTAO candidate found not consistent: its RMSE to GTAO of the other variant (the
    mean of :data:`VARIANT_DRAWS` seeds at the spread's settings, ``variant`` swapped) over
    its RMSE to the spread's mean; a one-line :class:`~ssao_ref.oracle.metrics.CandidateWarning`
    naming the variant when it fits as well as a correct candidate of that variant would (its
    RMSE within 1.5 times the noise ``sqrt(1 + 1/VARIANT_DRAWS)`` times the spread's RMS) and
    1.5 times better than the claimed one. A correct XeGTAO port judged as the paper's GTAO
    (or the reverse) differs from the spread's mean by the variants' difference, and from its
    own variant's draws by noise only (on the OpenGL example: 0.047 against 0.021)."""
    p = spread.params
    other = "exact" if p.variant == "xegtao" else "xegtao"
    q = replace(p, variant=other)
    draws = [gtao(spread.gbuffer, **{**asdict(replace(q, seed=q.seed + i)), "bent_normal": False})
             .occlusion.astype(np.float64) for i in range(VARIANT_DRAWS)]
    image = np.mean(draws, axis=0)
    o = occ[covered]
    given = math.sqrt(float(np.mean((o - spread.mean[crop].astype(np.float64)[covered]) ** 2)))
    theirs = math.sqrt(float(np.mean((o - image[crop][covered]) ** 2)))
    noise = math.sqrt(1.0 + 1.0 / VARIANT_DRAWS) * math.sqrt(
        float(np.mean(spread.spread[crop].astype(np.float64)[covered] ** 2)))
    ratio = theirs / given if given > 0 else math.nan
    if not (theirs <= 1.5 * noise and 1.5 * theirs <= given):
        return ratio, None
    warnings.warn(
        f"candidate fits GTAO's variant={other!r} clearly better (RMSE {theirs:.4g} to it, "
        f"about its noise {noise:.4g}; {given:.4g} to the spread of variant={p.variant!r}): "
        + ("is it XeGTAO's port? set variant = \"xegtao\"" if other == "xegtao"
           else "is it the paper's GTAO? set variant = \"exact\"")
        + " in [effects.gtao]", CandidateWarning, stacklevel=stacklevel)
    return ratio, other
