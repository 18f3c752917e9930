"""Horizon-based ambient occlusion (HBAO), vectorized, as the lecture and Bavoil et al. state it.

The lecture (VGP353 week 9, "Horizon-Based AO" slides) and Bavoil, Sainz & Dimitrov 2008 [1]_:

1. "Treat the depth buffer as a height field"; "sample linearly out from the point" in a few
   uniformly spaced directions, rotated per pixel, the samples jittered.
2. "Calculate a sphere in eye space, project that sphere into screen space, use this to set the
   filter radius": each pixel's own step ``R_px / steps`` from the eye-space radius ``R``.
3. Tangent angle from the *geometric* normal, horizon angle ``theta_H = atan(H_z / |H_xy|)``,
   ``AO = sin(theta_H) - sin(theta_T + theta_bias)``.
4. Per-sample attenuation ``W(r) = 1 - r^2``, ``r = |S - P| / R``, with the incremental update
   ``WAO += W(S) (AO - AO_prev)`` whenever the horizon rises.

The definition is the specification :func:`ssao_ref.spec.hbao.hbao_pixel`: one pixel in the
slides' names, each deviation a named function, read against the slides line by line. This
module is its schedule, for speed (chunks of pixels, work arrays that hand their memory on),
proven equal to it at every pixel of the built-in scenes and of generated G-buffers to a
per-pixel rounding bound (``tests/spec/test_hbao_spec.py``): the parameters
(:class:`HBAOParams`), their validation, the one kernel (``_exact_kernel``; the Notes of
:func:`hbao` state what it computes and each deviation) and the render stage.

References
----------
.. [1] L. Bavoil, M. Sainz, R. Dimitrov. Image-space horizon-based ambient occlusion. ACM
   SIGGRAPH 2008 Talks.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .._validation import (
    as_float_array,
    check_bool,
    check_choice,
    check_in_dtype,
    check_int,
    check_radius,
    check_real,
    check_unit_normals,
)
from ..raster.gbuffer import GBuffer
from .workspace import Workspace

__all__ = ["hbao", "HBAOParams", "rotation_tile", "SAMPLINGS"]

#: Side of the tile of per-pixel random rotations and jitters (Bavoil et al. 2008 use a 4x4
#: tile of random vectors, repeated over the screen): pixel ``(y, x)`` uses entry
#: ``(y % 4, x % 4)``.
TILE = 4

#: The values of ``hbao(..., sampling=...)``. Only the lecture's own sampling is offered; see
#: the Notes of :func:`hbao` for the shared-step variant that was measured and removed.
SAMPLINGS = ("exact",)

#: Work chunk: a contiguous block of (rows, columns) pixels, each with its own entry of the
#: rotation tile. Large enough that the ~1 us cost of a ufunc call is small against its 64k
#: elements (4 directions x 16k pixels), and compact, so that its samples read a small part
#: of the height field; measured fastest of (16, 1024) to (128, 128) on ``bench_hbao.py``'s
#: default scene. Every pixel is computed on its own, so results do not depend on it.
BLOCK = (32, 512)

#: Steps up to which a chunk's step multipliers ``a``, ``a^2`` are gathered once for all its
#: groups of directions (3% faster at 8 x 8 on `default`, median of 21 alternated rounds;
#: memory: at most this many rows per chunk).
GATHERED_STEPS = 8

#: Groups of directions up to which the whole blocks' tile pattern keeps every group's screen
#: directions (made once per call; memory: ``4 x`` this many rows); beyond, they are gathered
#: per group and chunk.
GATHERED_GROUPS = 8
assert BLOCK[0] % TILE == 0 and BLOCK[1] % TILE == 0  # every whole block has one pattern

#: ``g_P = R / z_P`` from which a chunk clamps its samples' ``g_S`` at 0 (a sample behind the eye
#: is ignored): a sample can only be behind the eye and inside the sphere when ``R > z_P``
#: (``g_P > 1``); half of that leaves room for float32 rounding.
_EYE_IN_SPHERE_G = 0.5

#: ``N . dir`` of a normal that is exactly edge-on to its view ray is clamped to this (relative
#: to ``|dir|``) so that the tangent plane stays defined; the rasterizer turns normals toward
#: the camera, so only exactly edge-on triangles reach it.
EDGE_ON = 1e-6


# ---------------------------------------------------------------------------- parameters
def _check_hbao_args(radius, directions, steps, angle_bias_deg, attenuation, jitter, seed,
                     max_radius_px, layer, sampling, sample_layers):
    radius = check_radius(radius)
    directions = check_int(directions, "directions", minimum=1)
    steps = check_int(steps, "steps", minimum=1)
    bias = check_real(angle_bias_deg, "angle_bias_deg")
    if not 0.0 <= bias < 90.0:
        raise ValueError(f"angle_bias_deg must be in [0, 90), got {bias}")
    attenuation = check_bool(attenuation, "attenuation")
    jitter = check_bool(jitter, "jitter")
    seed = check_int(seed, "seed", minimum=0)
    if max_radius_px is not None:
        max_radius_px = check_real(max_radius_px, "max_radius_px", positive=True)
    layer = check_int(layer, "layer", minimum=0)
    if not isinstance(sampling, str):
        raise ValueError(f"sampling must be a string, one of {SAMPLINGS}; got {sampling!r}")
    sampling = check_choice(sampling, "sampling", SAMPLINGS)
    if sample_layers is not None:
        sample_layers = check_int(sample_layers, "sample_layers", minimum=1)
    return (radius, directions, steps, bias, attenuation, jitter, seed, max_radius_px, layer,
            sampling, sample_layers)


@dataclass(frozen=True)
class HBAOParams:
    """Parameters of :func:`hbao` (and of the ``hbao`` stage, a scene's ``[effects.hbao]``).

    The fields are the keyword arguments of :func:`hbao`; their defaults are written here only,
    :func:`hbao` takes them from this class.

    Parameters
    ----------
    radius : float
        Eye/world-space radius ``R`` of the occlusion sphere, in ``[1e-150, 1e150]``
        (its square a normal float64); default 0.5.
    directions : int
        Directions per pixel, uniformly spaced and rotated per pixel, >= 1; default 8.
    steps : int
        Samples per direction, >= 1; default 8.
    angle_bias_deg : float
        Degrees added to the tangent angle, in ``[0, 90)``; default 30.
    attenuation : bool
        The per-sample ``W(r) = 1 - r^2`` with the incremental update; default True.
    jitter : bool
        Per-pixel rotation and jittered first step from the seeded 4x4 tile; default True.
    seed : int
        Seed of the rotation/jitter tile, >= 0; default 0.
    max_radius_px : float or None
        Clamp of the projected radius in pixels, > 0, or None (no clamp, the default).
    layer : int
        The G-buffer layer evaluated (and sampled), in ``[0, layers)``; default 0.
    sampling : str
        One of :data:`SAMPLINGS`: ``"exact"``, the lecture's sampling (the default).
    sample_layers : int or None
        Layers sampled from ``layer`` on, the maximal AO over them chosen per direction, in
        ``[1, layers - layer]``, or None for all; default 1 (plain HBAO).
    """

    radius: float = 0.5  # [1e-150, 1e150] eye/world units: radius R of the occlusion sphere
    directions: int = 8  # [1, ~] directions per pixel (uniformly spaced, rotated per pixel)
    steps: int = 8  # [1, ~] samples per direction
    angle_bias_deg: float = 30.0  # [0, 90) degrees added to the tangent angle
    attenuation: bool = True  # per-sample W(r) = 1 - r^2 with the incremental update
    jitter: bool = True  # per-pixel rotation and jittered first step (4x4 seeded tile)
    seed: int = 0  # [0, ~] the rotation/jitter tile
    max_radius_px: float | None = None  # (0, ~] clamp of the projected radius, or none
    layer: int = 0  # [0, layers) G-buffer layer evaluated (and sampled)
    sampling: str = "exact"  # one of SAMPLINGS: "exact", the lecture's sampling
    sample_layers: int | None = 1  # [1, layers - layer] layers sampled (max AO), or None: all

    def __post_init__(self):
        _check_hbao_args(self.radius, self.directions, self.steps, self.angle_bias_deg,
                         self.attenuation, self.jitter, self.seed, self.max_radius_px,
                         self.layer, self.sampling, self.sample_layers)


# ---------------------------------------------------------------------------- the pattern
def rotation_tile(directions: int, *, jitter: bool = True, seed: int = 0):
    """The 4x4 tile of per-pixel direction rotations and first-step jitters.

    Parameters
    ----------
    directions : int
        Number of directions; rotations are drawn in ``[0, 2 pi / directions)`` (the
        directions are uniformly spaced, so that interval covers every rotation).
    jitter : bool
        ``False`` gives no rotation and the jitter 1/2 everywhere (samples at the middle of
        each step).
    seed : int
        Seed of :func:`numpy.random.default_rng`.

    Returns
    -------
    rotation_rad : (4, 4) float64
        Rotation of the direction set of pixels ``(y, x)`` with ``(y % 4, x % 4)``, counted
        in the view's coordinates (a guard band continues the pattern outwards).
    jitter : (4, 4) float64
        Position of the first sample within the first step, in ``(0, 1]``.

    Notes
    -----
    Bavoil et al. 2008 [1]_ read per-pixel random rotations and jitters from a 4x4 texture
    tiled over the screen; the lecture: "randomize sampling per-pixel: rotate sampling
    directions, jitter samples". Here the 16 entries are stratified rather than independent:
    entry ``i`` (a random permutation of 0..15) gets the rotation ``(i + a) / 16`` of the
    direction spacing and the jitter ``(j + b) / 16`` for another permutation ``j``, with one
    random offset ``a, b`` each, so that every 4x4 block sees 16 distinct rotations and 16
    distinct jitters (an *N*-rooks pattern) instead of clumps.

    References
    ----------
    .. [1] L. Bavoil, M. Sainz, R. Dimitrov. Image-space horizon-based ambient occlusion. ACM
       SIGGRAPH 2008 Talks.
    """
    rot, jit = _rotation_tile(directions, jitter, seed)
    return rot.copy(), jit.copy()


@functools.lru_cache(maxsize=64)
def _rotation_tile(directions: int, jitter: bool, seed: int):
    """:func:`rotation_tile`, cached (a generator costs ~50 us, a call of :func:`hbao` on a
    small mask less than a millisecond); the arrays are read-only."""
    rot, jit = _draw_rotation_tile(directions, jitter, seed)
    rot.flags.writeable = jit.flags.writeable = False
    return rot, jit


def _draw_rotation_tile(directions: int, jitter: bool, seed: int):
    if not jitter:
        return np.zeros((TILE, TILE)), np.full((TILE, TILE), 0.5)
    rng = np.random.default_rng(seed)
    n = TILE * TILE
    a, b = rng.random(2)
    rot = (rng.permutation(n) + a) / n * (2.0 * math.pi / directions)
    jit = 1.0 - (rng.permutation(n) + b) / n  # in (0, 1]: the first sample is never at P
    return rot.reshape(TILE, TILE), jit.reshape(TILE, TILE)


# ---------------------------------------------------------------------------- hbao
_P = HBAOParams  # the defaults below are the fields' defaults, written once (in HBAOParams)


def hbao(gbuffer: GBuffer, *, radius=_P.radius, directions=_P.directions, steps=_P.steps,
         angle_bias_deg=_P.angle_bias_deg, attenuation=_P.attenuation, jitter=_P.jitter,
         seed=_P.seed, max_radius_px=_P.max_radius_px, layer=_P.layer,
         sampling=_P.sampling, sample_layers=_P.sample_layers, pixels=None) -> np.ndarray:
    """Horizon-based ambient occlusion of one G-buffer layer, as the lecture states it.

    Parameters
    ----------
    gbuffer : GBuffer
        Depth (positive linear eye depth, ``inf`` where empty) and geometric normals (eye
        space, facing the camera). A guard band, if any, is used as ordinary image.
    radius : float
        Eye-space radius ``R`` of the occlusion sphere, > 0.
    directions : int
        Number of uniformly spaced screen-space directions per pixel, >= 1.
    steps : int
        Samples per direction, >= 1.
    angle_bias_deg : float
        Tangent angle bias ``theta_bias`` in degrees, in ``[0, 90)``.
    attenuation : bool
        Weight each rise of the horizon by ``W(r) = 1 - r^2`` (the lecture's incremental
        update); ``False`` gives ``max(0, sin(theta_H) - sin(theta_T + bias))`` per direction.
    jitter : bool
        Rotate the direction set and jitter the first step per pixel (:func:`rotation_tile`).
    seed : int
        Seed of the rotation/jitter tile, >= 0.
    max_radius_px : float, optional
        Clamp of the projected radius in pixels; ``None`` (default) means no clamp. Without a
        clamp a radius whose projection exceeds the image puts most samples outside it, where
        they are ignored, so the occlusion *falls* as the radius grows past the image size
        (as in the lecture's screen-space sampling); clamp it when sweeping the radius.
    layer : int
        The G-buffer layer to evaluate; its depth is the height field that is sampled.
    sampling : {"exact"}
        How samples are placed. ``"exact"`` (the default and, today, the only value): the
        lecture's sampling, every pixel its own step and nearest-pixel reads (Notes).
    sample_layers : int or None
        Number of peeled layers sampled, from ``layer`` on (for ``layer=0``: the first
        ``sample_layers`` layers), >= 1; ``None`` means every layer from ``layer`` on. At each
        sample location the layer that gives the maximal AO is used, and only that one
        (Notes, "Multi-layer sampling"). 1 (default) is plain HBAO, bit for bit.
    pixels : (H, W) bool, optional
        Compute only these pixels (the others are 0): what dual resolution recomputes at full
        resolution. A computed pixel's value does not depend on which others are computed
        (its samples, rotation and jitter are its own), so it equals the full image's.

    Returns
    -------
    occlusion : (H, W) float32 or float64 (the G-buffer's dtype)
        0 = open, 1 = fully occluded; 0 where the layer is empty and where the projected radius
        is under one pixel.

    Notes
    -----
    Every pixel is computed on its own, from the G-buffer alone: the result does not depend
    on the image size, on how pixels are grouped into work chunks, or on any speed heuristic.

    **Per pixel** ``P`` (slide "Calculate a sphere in eye space / project that sphere into
    screen space / use this to set the filter radius"): the projected radius is
    ``R_px = R f / z_P`` (``f`` the focal length in pixels, ``z_P`` the depth), clamped to
    ``max_radius_px``; if ``R_px < 1`` the occlusion is 0. The step is ``R_px / steps``.

    **Directions** (slide "sample from the point in a few uniformly spaced directions ... rotate
    sampling directions, jitter samples"): ``phi_i = 2 pi i / directions + rotation``; sample
    ``k = 1..steps`` of a direction lies at the screen distance
    ``t_k = (k - 1 + jitter) * step`` from ``P``, ``jitter`` in ``(0, 1]`` (1/2 without jitter):
    the jittered first step of Bavoil et al. [1]_.

    **A sample** (slide "sample linearly out from the point") at the exact screen point
    ``p + t_k (cos phi, sin phi)`` reads the depth of the nearest pixel. *Deviation (sub-pixel
    correction):* that depth is moved from the pixel's centre to the exact point along the
    tangent plane of ``P`` (inverse depth is affine in screen space on a plane, so this is a
    first-order, sub-pixel correction, exact on planes). Without it the nearest-pixel reads
    put samples up to half a pixel off the slice, and a tilted plane shows occlusion (bias 0,
    jitter on). A sample whose pixel is empty or outside the image is ignored outright
    (nothing is known there; the multi-layer guard band of Bavoil & Sainz 2009 [2]_ is the
    cure): it neither raises the horizon nor adds occlusion, so a plane is open up to its
    silhouette.

    **Angles** (slide "Calculate two angles"): with ``H = S - P`` in eye space,
    ``sin(theta_H) = H_z / |H|``: the sine of ``atan(H_z / |H_xy|)``, defined also when
    ``|H_xy| = 0``. The tangent ``T`` is the intersection of the tangent plane of the geometric
    normal ``N`` (slide "must be the geometric normal") with the plane through the eye that
    holds the screen line of the samples; ``sin(theta_T) = T_z / |T|``. On a plane every
    sample lies on ``T``, so ``theta_H = theta_T`` to rounding. The bias is added to the angle
    (slide "angle bias on theta_T"), capped at the zenith: ``sin(min(theta_T + bias, 90 deg))``.

    **Update** (slide "Modify update algorithm using per-sample attenuation factor"): for each
    sample inside the sphere (``|S - P| < R``; the slide's ``W(r)`` is negative beyond, and
    Bavoil et al. ignore those samples), if ``theta_H`` rises above the running horizon,
    ``AO = sin(theta_H) - sin(theta_T)``, ``WAO += W(r) (AO - AO_prev)``, ``AO_prev = AO``.
    *Interpretation:* the slide starts with ``horizon_prev = 0``, ``AO_prev = 0``; with
    ``AO_prev = 0`` the matching horizon is the biased tangent angle (``AO = 0`` there), which
    is where Bavoil et al. start it, so "the horizon rises" is ``AO > AO_prev``. Without
    attenuation ``W = 1`` and the sum telescopes to ``sin(theta_H) - sin(theta_T + bias)`` of the
    highest sample (0 if none rises). The result is the mean over directions, clipped to
    [0, 1] (a deviation that matters only for an odd number of directions, where a direction
    on a steep slope has no opposite partner and the mean could exceed 1).

    **Multi-layer sampling** (slide "Calculate maximum AO from multiple layers: at each sample
    location determine which layer gives the maximal AO, use just that layer"; Bavoil & Sainz
    2009 [2]_). At a sample location (one exact point, its nearest pixel) each sampled layer
    gives a sample (its depth, moved along P's tangent plane like any sample; empty layer
    pixels, depth ``inf``, are ignored). One layer is used per location, and the layers are
    chosen so that the direction's ``WAO`` (the slide's update, with the chosen samples) is
    maximal: "the layer that gives the maximal AO" is the one whose sample, in the best
    choice over the direction, raises ``WAO`` most. ``_max_over_layers`` computes that
    choice exactly, location by location, by keeping for every horizon a choice can have
    reached the largest ``WAO`` that reaches it, and of those only the states that no other
    dominates: a horizon at least as low with a ``WAO`` at least as high ends at least as high
    whatever layers are chosen later, also in floating point (rounding is monotone), so the
    dropped states change no bit of the result (its Notes). *Why not a choice made at each location on
    its own:* with attenuation the slide's update gives each rise the ``W`` of the sample
    that caused it, so a higher but farther sample of a deeper layer, used early, takes over
    the rise of nearer samples further out; choosing at each location the highest sample
    (the largest ``sin(theta_H) - sin(theta_T)``) lowered the occlusion of single pixels by
    up to 0.075 (``grazing-floor``, 160x120, bias 10 deg) when a layer was added, and choosing
    by the increment ``W (AO - AO_prev)`` fails the same way. With the best choice over the
    direction every choice open with ``K`` layers is open with ``K + 1``: adding a layer
    never lowers the occlusion. Without attenuation the best choice is the highest sample of
    every location, the multi-layer height field's horizon. ``sample_layers=1`` runs the
    plain update. Cost (8 x 8, 3 peeled layers, on default, colonnade, grazing-floor and
    cornell-box at 160x120 and default at 640x480; ``benchmarks/bench_hbao.py --multilayer``,
    medians of 9 alternated rounds, 2 at 640x480, on a quiet machine): 2.0-2.8x the
    single-layer time for 2 layers, 2.9-3.9x for 3 (cornell-box the most, 3.3-3.9x over five
    runs; keeping every state, 4.3-9.6x and 7.0-14.3x). Reading the layers alone costs ~2.2x
    for 3; the rest is the choice, about proportional to the kept states. Their count grows
    with the steps: every location can add up to ``layers`` states that no other dominates
    (``1 + steps layers`` at most; on cornell-box at 4, 8, 16 steps a lane keeps 1.19, 1.32,
    1.59 states on average and up to 8, 15, 29), so the cost cannot be flat in steps (3 layers
    at 4, 8, 16 steps: 2.3x, 2.8-2.9x, 3.8-4.2x on default, 3.0-3.1x, 3.7-3.8x, 5.4-5.7x on
    cornell-box; two runs of ``--steps 4,8,16``). Without attenuation a state hardly ever dominates another (a choice's WAO
    is its horizon, up to rounding), so up to every state that can still stay is kept (``1 +
    k layers``); with the default bias few samples rise and the cost is about the same
    (default: 2.8x, 2.6x, 3.7x; ``--no-attenuation``).

    **What it converges to.** With bias 0, no attenuation and many directions and steps, the
    mean of ``sin(theta_H) - sin(theta_T)`` over directions is ``(1/2 pi)`` times the solid
    angle below the horizon and above the tangent plane: the "uniform" estimand of the
    reference (DESIGN.md), exactly for an orthographic view; with attenuation each rise is
    weighted by ``W`` of the first sample that reached it, which converges to the
    ``falloff="quadratic"`` estimand. Under perspective the slices contain the view ray rather
    than the view axis, which the height-field model treats as equal (a first-order effect in
    the angle off the view axis).

    **No shared-step variant.** An earlier kernel let the pixels of a row band share one step
    (classes of projected radius within 25 %, steps of 8 px or more snapped to whole pixels)
    so that samples were shifted slices instead of gathers. On rasterized built-in scenes at
    1024x1024, 8 x 8, one thread, it ran at 0.3x (``grazing-floor``), 0.9x (``colonnade``) and
    1.0-1.1x (``default``, ``corner``, ``cornell-box``) the speed of per-pixel gathers, never
    the 1.5x that would justify a deviation (it won, 2.5x, only on the benchmark's synthetic
    depth, whose projected radii span 125-150 px), and it differed from the lecture's
    sampling by up to 0.25 (``default``) and 0.49 (``grazing-floor``) at single pixels; it
    was removed. ``sampling`` stays the place where a faster, documented variant would be
    selected.

    **Implementation.** The pixels are processed in contiguous blocks of ``BLOCK``
    pixels, each with its entry of the 4x4 rotation tile. A whole block is read and written
    by slicing, with one tile pattern for all whole blocks; the pixels of other blocks (image
    edges, empty pixels, a sparse ``pixels`` mask) are gathered in image order into chunks of
    that size. Every pixel's arithmetic is its own, so the grouping changes no bit. The
    height field holds inverse depth ``R / z`` (the correction is affine in it; ``r`` is one
    division by it). Per sample the kernel gathers one value per pixel (``np.take``) and runs
    21 ufuncs on the block, all in the G-buffer's float dtype. The directions ``phi + {0, 90,
    180, 270} deg`` (``directions % 4 == 0``; else the opposite pair, or one) share the index
    and correction arithmetic of a step: 14 ufuncs per step, about 4 per sample (beyond
    ``GATHERED_STEPS`` steps also two small gathers; ``_exact_kernel``). The kernel is
    bound by memory traffic, not by the count of ufuncs: a chunk's work arrays pass through
    the cache at every step, so it works in place where it can, per-pixel operands are single
    rows that the work arrays broadcast against, and a quantity that is no longer needed gives
    its array to the next (each sharing is commented where the arrays are made). Memory is
    ``O(H W)`` and does not grow with ``directions * steps``.
    Time against 64 ``np.take`` gathers of the image size: ``benchmarks/bench_hbao.py`` (its
    figures on the manual's benchmarks page, from ``benchmarks/results.json``).

    References
    ----------
    .. [1] L. Bavoil, M. Sainz, R. Dimitrov. Image-space horizon-based ambient occlusion.
       ACM SIGGRAPH 2008 Talks.
    .. [2] L. Bavoil, M. Sainz. Multi-layer dual-resolution screen-space ambient occlusion.
       ACM SIGGRAPH 2009 Talks.

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref import Camera, gbuffer_from_depth, hbao
    >>> cam = Camera(64, 48)
    >>> occ = hbao(gbuffer_from_depth(np.full((48, 64), 3.0), cam), angle_bias_deg=0.0)
    >>> float(abs(occ).max()) < 1e-5  # a plane facing the camera is open
    True
    """
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    (radius, directions, steps, bias_deg, attenuation, jitter, seed, max_radius_px, layer,
     sampling, sample_layers) = _check_hbao_args(radius, directions, steps, angle_bias_deg,
                                                 attenuation, jitter, seed, max_radius_px,
                                                 layer, sampling, sample_layers)
    if layer >= gbuffer.layers:
        raise ValueError(f"layer must be < {gbuffer.layers} (the G-buffer's layers), got {layer}")
    if sample_layers is None:
        sample_layers = gbuffer.layers - layer
    if layer + sample_layers > gbuffer.layers:
        raise ValueError(
            f"sample_layers must be <= {gbuffer.layers - layer} (the G-buffer's {gbuffer.layers} "
            f"layers from layer {layer} on), got {sample_layers}")
    if pixels is not None:
        pixels = np.asarray(pixels)
        if pixels.dtype != bool or pixels.shape != gbuffer.shape:
            raise ValueError(f"pixels must be a {gbuffer.shape} bool mask, got {pixels.dtype} "
                             f"{pixels.shape}")
    depth = as_float_array(gbuffer.depth[layer], "gbuffer.depth")  # float32 unless float64
    dtype = depth.dtype.type
    # the sampled layers: layer, layer + 1, ... (depth inf where a layer is empty)
    sampled = [depth] + [np.asarray(gbuffer.depth[layer + j], dtype=dtype)
                         for j in range(1, sample_layers)]
    normal = np.asarray(gbuffer.normal[layer], dtype=dtype)
    cam = gbuffer.camera
    h, w = depth.shape
    out = np.zeros((h, w), dtype=dtype)

    covered = np.isfinite(depth) & (depth > 0)
    if not covered.any():
        return out
    # (only the normals of the pixels computed are read)
    check_unit_normals(normal, covered if pixels is None else covered & pixels,
                       f"gbuffer.normal[{layer}]")

    # slide "project that sphere into screen space": R_px = R f / z_P
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # (checked below)
        r_px = np.divide(radius * cam.focal_px, depth).astype(np.float64)  # divided in depth's dtype
    if max_radius_px is not None:  # (a clamp keeps a projection beyond float32 finite)
        np.minimum(r_px, max_radius_px, out=r_px)
    check_in_dtype(r_px, covered, depth, f"radius {radius:g} x focal_px / depth",
                   "scale the scene, clamp it (max_radius_px), or give a float64 G-buffer")
    active = covered & (r_px >= 1.0)  # projected radius < 1 px: nothing to sample
    if pixels is not None:
        active &= pixels
    if not active.any():
        return out

    field = _height_field(sampled, radius, float(r_px[active].max()), covered)
    rot, jit = _rotation_tile(directions, jitter, seed)
    g = cam.guard_band
    signs, quarters = _sides(directions)
    # every tile entry's pattern in float64: the first direction phi = 2 pi i / directions +
    # rotation of each group i of directions, and the step multipliers a = k + jitter
    # (t = a step) and a^2
    phi = [[2.0 * math.pi * i / directions + r for r in rot.ravel().tolist()]
           for i in range(directions // (signs * quarters))]
    cos_table = np.array([[math.cos(p) for p in row] for row in phi])  # (groups, TILE**2)
    sin_table = np.array([[math.sin(p) for p in row] for row in phi])
    # the screen direction d = (cos phi, sin phi) of each quarter: quarter 1 is d turned by
    # +90 deg, (-sin phi, cos phi); (groups, quarters, TILE**2)
    dx_table = np.stack([cos_table, -sin_table][:quarters], axis=1).astype(dtype)
    dy_table = np.stack([sin_table, cos_table][:quarters], axis=1).astype(dtype)
    a_table = np.arange(steps)[:, None] + jit.ravel()[None, :]  # (steps, TILE**2)
    a_table, a2_table = a_table.astype(dtype), (a_table * a_table).astype(dtype)
    groups = len(phi)

    def pattern(entry, keep=False):
        """The kernel's pattern arguments ``(direction, a, a^2)`` for pixels of the tile
        entries ``entry``, each a function of the group or step index: ``direction(i)`` the
        screen directions ``(d_x, d_y)`` of group ``i``, ``(quarters, n)`` each, and the step
        multiplier ``a`` and ``a^2`` of step ``k``, ``(n,)``; rounded to the working dtype once
        (the same whatever pixels share a chunk). Up to :data:`GATHERED_STEPS` steps, every
        step's ``a`` and ``a^2`` are gathered at once (each group of directions reads them
        again); beyond, one step at a time, so that memory stays bounded whatever the steps.
        ``keep``: the pattern serves many chunks (a whole block's), so that up to
        :data:`GATHERED_GROUPS` groups, their directions are gathered once too."""
        def direction(i):
            return dx_table[i].take(entry, axis=1), dy_table[i].take(entry, axis=1)

        if keep and groups <= GATHERED_GROUPS:
            direction = [direction(i) for i in range(groups)].__getitem__
        if steps <= GATHERED_STEPS:
            a_all, a2_all = a_table.take(entry, axis=1), a2_table.take(entry, axis=1)
            return direction, a_all.__getitem__, a2_all.__getitem__
        return direction, lambda k: a_table[k].take(entry), lambda k: a2_table[k].take(entry)

    kernel_args = dict(pixel_size=cam.pixel_size, directions=directions, steps=steps,
                       bias_rad=math.radians(bias_deg), attenuation=attenuation)
    # the pixel rays (u, v, -1): u depends on the column only, v on the row only
    directions_eye = cam.pixel_directions_eye(np.float64, writeable=False)
    u_of_x, v_of_y = directions_eye[0, :, 0].copy(), directions_eye[:, 0, 1].copy()
    # the pixels' own entries of the rotation tile, indexed in the view's coordinates so that
    # a guard band of any width leaves a view pixel's pattern as it is
    entry_of_y = ((np.arange(h) - g) % TILE) * TILE
    entry_of_x = (np.arange(w) - g) % TILE
    # flat views of the per-pixel inputs, read by flat index
    normal_flat, r_px_flat, out_flat = normal.reshape(-1, 3), r_px.ravel(), out.ravel()
    rows, cols = BLOCK
    capacity = rows * cols
    workspace = Workspace(capacity, dtype, min_rows=4)
    # P's flat index in the height field, in the kernel's index type
    index_dtype = np.int32 if field.g.size < 2**31 else np.intp
    pad, wp = field.pad, field.wp

    def compute(y, x):
        """The pixels ``(y, x)``, any of them."""
        f = y * w + x
        entry = entry_of_y.take(y) + entry_of_x.take(x)
        base = ((y + pad) * wp + (x + pad)).astype(index_dtype)
        # np.take(axis=0) rather than [f]: 4x faster for (N, 3) rows
        out_flat[f] = _exact_kernel(
            field, base, u_of_x.take(x), v_of_y.take(y), np.take(normal_flat, f, axis=0),
            r_px_flat.take(f), workspace, *pattern(entry), **kernel_args)

    # a whole block, read and written by slicing: its pixels in row order, and their pattern,
    # the same for every whole block (its corner is a multiple of the tile in both axes)
    whole_i, whole_j = np.divmod(np.arange(capacity), cols)
    whole_base = (whole_i * wp + whole_j).astype(index_dtype)

    @functools.cache  # made at the first whole block
    def whole_pattern():
        return pattern(entry_of_y.take(whole_i) + entry_of_x.take(whole_j), keep=True)

    def compute_block(y0, x0):
        """The whole block of ``BLOCK`` pixels at ``(y0, x0)``."""
        block = (slice(y0, y0 + rows), slice(x0, x0 + cols))
        out[block] = _exact_kernel(
            field, whole_base + ((y0 + pad) * wp + (x0 + pad)), np.tile(u_of_x[x0:x0 + cols], rows),
            np.repeat(v_of_y[y0:y0 + rows], cols), normal[block], r_px[block].ravel(), workspace,
            *whole_pattern(), **kernel_args).reshape(rows, cols)

    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # NaN: ignored samples
        # contiguous image blocks, so that a chunk's samples read a compact part of the field;
        # the pixels of other blocks (edges, a sparse mask) gather over blocks into whole
        # chunks, so that the kernel's per-call cost is paid per `capacity` pixels
        pending, n_pending = [], 0
        for y0 in range(0, h, rows):
            for x0 in range(0, w, cols):
                block = active[y0:y0 + rows, x0:x0 + cols]
                if block.size == capacity and block.all():
                    compute_block(y0, x0)
                    continue
                i, j = np.divmod(np.flatnonzero(block), block.shape[1])
                if len(i):
                    i += y0
                    j += x0
                    pending.append((i, j))
                    n_pending += len(i)
                if n_pending >= capacity:
                    y_all, x_all = (np.concatenate(c) for c in zip(*pending))
                    full = n_pending - n_pending % capacity
                    for c0 in range(0, full, capacity):
                        compute(y_all[c0:c0 + capacity], x_all[c0:c0 + capacity])
                    pending, n_pending = [(y_all[full:], x_all[full:])], n_pending - full
        if n_pending:
            compute(*(np.concatenate(c) for c in zip(*pending)))
    # Deviation: clip the mean to [0, 1]. With an even number of directions opposite
    # directions pair up and the mean stays in [0, 1]; with an odd number one direction's
    # sin(theta_H) - sin(theta_T) (up to 2 on a steep slope) is not paired and can push the mean
    # above 1. Occlusion is a fraction, so the result is clipped.
    return np.clip(out, 0.0, 1.0, out=out)


@dataclass(frozen=True)
class _HeightField:
    """The depth buffer as the kernel samples it (slide "treat the depth buffer as a height
    field"), stored as *inverse* depth ``g = R / depth`` of each sampled layer (the tangent-plane
    correction is affine in it, and ``|S - P| / R`` is one division by it), padded by ``pad``
    pixels on every side, NaN where the pixel is empty and outside the image (a NaN sample
    fails every comparison: it is ignored), flattened with the layers of a pixel side by side:
    layer ``j`` of the padded pixel ``i`` (``y * wp + x``) is at ``i * layers + j``, so that the
    samples of every layer at a location share their cache lines (with 3 layers at 640x480,
    separate planes made the reading of the layers cost 3.5x one layer's, not ~2x)."""

    g: np.ndarray  # (hp * wp * layers,) R / depth, NaN where nothing is known
    layers: int
    pad: int
    wp: int
    clip: float | None  # pixel offsets are clipped to +-clip (radii beyond the image) or None


def _height_field(depths, radius, r_max_px, covered0) -> _HeightField:
    """The height field of the sampled layers ``depths``; ``covered0``: where ``depths[0]``
    is covered (finite and > 0), already known to the caller."""
    h, w = depths[0].shape
    # samples reach t <= steps * step = R_px from P (plus half a pixel of rounding); offsets
    # beyond the image are outside for every pixel and are clipped into the pad
    reach = math.ceil(r_max_px) + 1
    pad = min(reach, max(h, w) + 1) + 1
    clip = float(pad - 1) if reach > pad - 1 else None
    hp, wp = h + 2 * pad, w + 2 * pad
    g = np.full((hp, wp, len(depths)), np.nan, dtype=depths[0].dtype)
    for j, depth in enumerate(depths):
        covered = covered0 if j == 0 else np.isfinite(depth) & (depth > 0)
        inner = g[pad:pad + h, pad:pad + w, j]
        with np.errstate(divide="ignore", invalid="ignore"):  # the uncovered become NaN below
            np.divide(radius, depth, out=inner)
        np.copyto(inner, np.nan, where=~covered)
    return _HeightField(g=g.ravel(), layers=len(depths), pad=pad, wp=wp, clip=clip)


def _sides(directions: int) -> tuple[int, int]:
    """How the kernel groups directions: ``(signs, quarters)``, ``signs * quarters`` of them
    at once. With ``directions % 4 == 0`` a group is ``phi + {0, 90, 180, 270} deg``; with an
    even count ``phi + {0, 180} deg``; else one direction."""
    if directions % 4 == 0:
        return 2, 2
    return (2, 1) if directions % 2 == 0 else (1, 1)


# ---------------------------------------------------------------------------- the kernel
def _exact_kernel(field: _HeightField, base, u, v, normal, r_px, ws: Workspace,
                  direction, a_steps, a2_steps, *, pixel_size, directions, steps,
                  bias_rad, attenuation):
    """HBAO of ``n`` pixels, the lecture's sampling; their occlusion, ``(n,)``.

    Per pixel: ``base`` its flat index in ``field`` (an integer array, the index type of the
    samples), ``u, v`` its eye ray ``(u, v, -1)`` (float64), ``normal`` ``(..., 3)`` (the
    pixels in row order over the leading axes), ``r_px`` the projected radius (float64).
    The pixels' pattern (:func:`rotation_tile`): ``direction(i)`` the screen directions
    ``(d_x, d_y)`` of group ``i`` of directions, ``(quarters, n)`` each (row 0: the first
    direction ``(cos phi, sin phi)``; row 1: turned by +90 deg), ``a_steps(k), a2_steps(k)``
    the multiplier ``a = k + jitter`` of step ``k`` and ``a^2``, ``(n,)``; in the working
    dtype.

    Notation, per pixel ``P`` unless a scalar: ``dir_P = (u, v, -1)`` the eye ray through P's
    centre (``P = z_P dir_P``), ``m = |dir_P|^2``, ``s`` the pixel size at depth 1, ``g = R / z``
    inverse depths in units of ``1 / R`` (``field.g``). A screen direction ``d = (c, s_)`` (x
    right, y down) moves the eye ray by ``D = s (c, -s_, 0)`` per pixel; a sample at screen
    distance ``t`` along ``d`` with inverse depth ``g_S`` is ``S = (R / g_S) (dir_P + t D)``.
    With ``sigma = g_S / g_P - 1`` (``= z_P / z_S - 1``)::

        H = S - P = z_S (t D - sigma dir_P),      H_z = z_S sigma,
        |H|^2 / z_S^2 = m sigma^2 - 2 t sigma eps + t^2 s^2
                      = m (sigma - t eps / m)^2 + t^2 (s^2 - eps^2 / m),   eps = D . dir_P,

    so that ``sin(theta_H) = H_z / |H| = sigma / |H / z_S|`` and ``r = |S - P| / R =
    |H / z_S| / g_S``. On P's tangent plane ``g / g_P = 1 + G . (f - p)`` at the screen point
    ``f`` (``G`` the screen gradient, from the geometric normal), so the tangent's ``sigma`` is
    ``t G . d``, and a sample read at pixel ``q`` is moved to the exact point ``f`` by adding
    ``g_P G . (f - q)`` to its ``g`` (to ``g_S - g_P``, then ``sigma`` and ``g_S`` follow).

    *Implementation, not a deviation:* the directions of a group (:func:`_sides`) are
    ``d`` turned by quarter or half turns, and so are their samples: ``rint`` is odd and
    commutes with swapping and negating coordinates, so the nearest pixel of ``p + R o`` is
    ``p + R rint(o)`` and the sub-pixel residual turns alike (``R`` the turn). The group's
    directions are the rows of the ``(sides, n)`` work arrays, ordered ``(sign, quarter)``:
    rows ``(+, k)`` and ``(-, k)`` are opposite, rows ``(., 1)`` are ``(., 0)`` turned by 90
    deg. They share the index and correction arithmetic of the step; every other quantity is
    computed per row. ``eps``, ``G . d`` and ``sin(theta_T)`` change sign with the sign (before
    the bias), ``s^2 - eps^2 / m`` does not.
    """
    dt = ws.dtype
    s = pixel_size
    n = len(base)
    signs, quarters = _sides(directions)
    sides = signs * quarters
    # -- per pixel P, in float64 (once per pixel), then in the working dtype
    m = 1.0 + u * u + v * v  # |dir_P|^2
    normal64 = ws.array("normal64", 3, n, np.float64)
    # (..., 3) rows -> three contiguous float64 rows
    np.copyto(normal64.reshape(3, *normal.shape[:-1]), np.moveaxis(normal, -1, 0))
    n_x, n_y, n_z = normal64
    n_dot_dir = np.minimum(n_x * u + n_y * v - n_z, -EDGE_ON * np.sqrt(m))  # < 0: faces us
    G = ws.array("G", 2, n)  # the screen gradient of g / g_P on P's tangent plane
    np.divide(n_x * s, n_dot_dir, out=G[0], casting="same_kind")
    np.divide(n_y * -s, n_dot_dir, out=G[1], casting="same_kind")
    step = r_px / steps  # slide "use this to set the filter radius": each pixel its own step
    index_dtype = base.dtype
    # g_P, exactly what a sample of P's own pixel reads; per-pixel operands as (1, n) rows that
    # the (sides, n) work arrays broadcast against (3% faster than copies per row: less
    # memory traffic)
    g_p = ws.array("g_p", 1, n)
    np.take(field.g, base * field.layers if field.layers > 1 else base, out=g_p[0])
    # a sample can fall behind the eye (below) only inside a sphere that holds the eye: |H| < R
    # with |H| > z_P, so R > z_P, g_P > 1; checked with half of that for float32's rounding
    # (a chunk without such a pixel skips the clamp: the answer is the same)
    eye_in_sphere = bool(np.any(g_p >= _EYE_IN_SPHERE_G))
    G_g = ws.array("G_g", 2, n)  # g_P G: the screen gradient of g on P's tangent plane
    np.multiply(G, g_p, out=G_g)
    m_s = ws.array("m_s", 1, n)
    m_s[...] = m.astype(dt)
    # the step's screen vector and t eps / m at t = one step, as one array so that one
    # multiplication by the step multiplier gives both the offsets and t eps / m
    step_eps = ws.array("step_eps", 2 + quarters, n)
    step_xy, eps_step_over_m = step_eps[:2], step_eps[2:]
    across2 = ws.array("across2", quarters, n)
    lam, q = (ws.array(k, quarters, n) for k in ("lam", "q"))
    step_dt = step.astype(dt)
    s_u, s_v = (s * u).astype(dt), (s * v).astype(dt)
    step2 = step * step
    step_over_m, step2_over_m = (step / m).astype(dt), (step2 / m).astype(dt)
    step2_s2 = (step2 * (s * s)).astype(dt)
    cos_b, sin_b = math.cos(bias_rad), math.sin(bias_rad)
    occlusion = np.zeros(n, dt)

    # -- work arrays: (2, n) screen vectors, (quarters, n) per step, (sides, n) per row
    offset_t = ws.array("offset_t", 2 + quarters, n)  # the step's offsets and t eps / m
    offset_xy, t_along = offset_t[:2], offset_t[2:]
    # the residual is written over the offsets, and t^2 (s^2 - eps^2 / m) over the residual
    # once the correction is known
    residual_xy = offset_xy
    t2_across2 = residual_xy[:quarters]
    sin_theta_t, wao, ao_prev = (ws.array(k, sides, n) for k in (
        "sin_theta_t", "wao", "ao_prev"))
    # a sample's arrays; a quantity that is no longer needed gives its array to the next, so
    # that fewer arrays pass through the cache: e -> |H / z_S|^2 -> |H / z_S| -> r -> r^2 ->
    # W, the moved sample's g_S -> inside, sigma's: g_S as read -> g_S - g_P -> sigma ->
    # sin(theta_H) -> AO -> the new AO_prev; the old AO_prev's array takes the rise and then
    # the next sample's sigma (sigma and AO_prev trade arrays every step)
    g_s, sigma, e = (ws.array(k, sides, n) for k in ("g_s", "sigma", "e"))
    W = e  # (read_sample: |H / z_S|^2, |H / z_S|, r, r^2 and W share e's array)
    inside = g_s
    ones = ws.array("ones", 1, n)  # fmin has no fast loop for a Python scalar operand
    ones[...] = 1.0
    # the integer work of the index in one (4, n) array, in turn: the pixel offsets o (rows
    # 2, 3), o wp (rows 1, 0), the flat offsets (rows 0, 1) and the flat indices (rows :sides);
    # and two (2, n) arrays: the nearest pixel, then the products of the correction, then (in
    # the first) the correction itself. With one sampled layer and 4 rows, they use the memory
    # of e and g_S, whose quantities are dead until a sample is read (the index is read before
    # e is written, the correction before g_S is)
    layers = field.layers
    if layers == 1 and sides == 4 and base.itemsize == e.itemsize:
        index_work, pixel_xy, product_turned = e.view(index_dtype), g_s[:2], g_s[2:]
    else:
        index_work = ws.array("index_work", 4, n, index_dtype)
        pixel_xy, product_turned = (ws.array(k, 2, n) for k in ("pixel_xy", "product_turned"))
    product = pixel_xy
    correction_g = pixel_xy[:quarters]
    pixel_i, pixel_wp, flat = index_work[2:], index_work[1::-1], index_work[:quarters]
    index = index_work[:sides]

    def by_sign(a):
        """A ``(sides, n)`` array as ``(signs, quarters, n)``: ``[0]`` the + rows, ``[1]`` the -."""
        return a.reshape(signs, quarters, n)

    index_pm = by_sign(index)
    if layers > 1:  # the sample of each layer, and the states of the choice (_max_over_layers)
        ao_l, W_l = (ws.array(k, layers * sides, n).reshape(layers, sides, n)
                     for k in ("ao_l", "W_l"))
        ao_lanes, W_lanes = ao_l.reshape(layers, sides * n), W_l.reshape(layers, sides * n)
        # room for every state of 8 steps of 3 layers (1 + steps layers at most) from the start:
        # allocated, not touched (rows are set when first used: _Front.ready)
        front = _Front(ws, sides, n, min(1 + steps * layers, 32))
        index_l, index_j = (ws.array(k, sides, n, index_dtype) for k in ("index_l", "index_j"))

    def read_sample(index, sigma, e=e):
        """The samples at the flat indices ``index`` (their nearest pixels, one sampled layer)
        for the current step: ``W`` in the array ``e`` (by default the one ``W`` names),
        ``inside`` in place, and ``sin_theta_h``, returned in the array ``sigma``."""
        h2 = h = r2 = W = e
        e_pm, h2_pm = by_sign(e), by_sign(h2)
        # g_S = R / z_S, read into sigma's array (the difference is taken in place); NaN:
        # empty or outside the image. Every index lies in the padded field, so mode="wrap"
        # changes no value; it skips the bounds check of the default "raise" (measured 1.5x
        # faster per gather)
        sigma_pm = by_sign(sigma)
        np.take(field.g, index, out=sigma, mode="wrap")
        # g_S - g_P (exact for nearby depths)
        np.subtract(sigma, g_p, out=sigma)
        # [deviation] the sample moved from q's centre to the exact point along P's tangent
        # plane: g_S += g_P G . (f - q) (rows -: the residual is opposite). Added to the small
        # difference, not to g_S: g_S + g_P G . (f - q) would round at g's magnitude (10x the
        # occlusion of a float32 tilted plane at bias 0, measured)
        np.add(sigma_pm[0], correction_g, out=sigma_pm[0])
        if signs == 2:
            np.subtract(sigma_pm[1], correction_g, out=sigma_pm[1])
        # the moved sample's g_S; only now, as the correction may be in g_S's memory
        np.add(sigma, g_p, out=g_s)
        # a sample moved behind the eye (g_S <= 0: its inverse depth turned negative along a
        # steep tangent plane) lies on no height field and is ignored like an empty one:
        # g_S = 0 gives r = inf below, so W = 0 (NaN, empty, stays NaN)
        if eye_in_sphere:
            np.maximum(g_s, 0.0, out=g_s)
        # sigma = (g_S - g_P) / g_P = z_P / z_S - 1
        np.divide(sigma, g_p, out=sigma)
        # e = sigma - t eps / m (rows -: + t eps / m)
        np.subtract(sigma_pm[0], t_along, out=e_pm[0])
        if signs == 2:
            np.add(sigma_pm[1], t_along, out=e_pm[1])
        # |H / z_S|^2 = m e^2 + t^2 (s^2 - eps^2 / m)
        np.square(e, out=h2)
        np.multiply(h2, m_s, out=h2)
        np.add(h2_pm, t2_across2, out=h2_pm)
        # slide "Calculate two angles", horizon angle: sin(theta_H) = H_z / |H|
        np.sqrt(h2, out=h)
        sin_theta_h = np.divide(sigma, h, out=sigma)
        # slide "per-sample attenuation factor": r = |S - P| / R = |H / z_S| / g_S
        np.divide(h, g_s, out=r2)
        np.square(r2, out=r2)
        # slide "W(r) = 1 - r^2" for a sample inside the sphere, 0 beyond it and for an
        # ignored (NaN) sample (fmin: NaN -> 1); inside = 1 where W > 0, else 0
        np.fmin(r2, ones, out=W)
        np.subtract(1.0, W, out=W)
        np.ceil(W, out=inside)
        return sin_theta_h

    sin_t_pm = by_sign(sin_theta_t)
    for i in range(directions // sides):
        # slide "sample from the point in a few uniformly spaced directions ... rotate": the
        # group phi + (sign, quarter) turns, phi = 2 pi i / directions + rotation; the screen
        # direction of each quarter, as (quarters, n) rows: d = (cos phi, sin phi), turned
        d_x, d_y = direction(i)
        eps = eps_step_over_m  # eps = D . dir_P, in place
        np.multiply(s_u, d_x, out=eps)
        np.multiply(s_v, d_y, out=q)
        np.subtract(eps, q, out=eps)
        np.multiply(G[0], d_x, out=lam)
        np.multiply(G[1], d_y, out=q)
        np.add(lam, q, out=lam)  # lam = G . d
        # slide "Calculate two angles", tangent angle: on P's tangent plane
        # sigma = t lam, so sin(theta_T) = lam / sqrt(m lam^2 - 2 lam eps + s^2)
        np.multiply(m_s, lam, out=q)
        np.subtract(q, eps, out=q)
        np.subtract(q, eps, out=q)
        np.multiply(q, lam, out=q)
        np.add(q, s * s, out=q)
        np.sqrt(q, out=q)
        np.divide(lam, q, out=sin_t_pm[0])
        # t^2 (s^2 - eps^2 / m) and t eps / m at t = one step (a = 1)
        np.multiply(eps, eps, out=across2)
        np.multiply(across2, step2_over_m, out=across2)
        np.subtract(step2_s2, across2, out=across2)
        np.multiply(eps, step_over_m, out=eps)
        if signs == 2:
            np.negative(sin_t_pm[0], out=sin_t_pm[1])
        if bias_rad > 0.0:
            # slide "set an angle bias on theta_T": sin(theta_T + theta_bias), capped at the
            # zenith: sin(t' + b) with t' = min(theta_T, 90 deg - b), cos(t') >= 0
            np.minimum(sin_theta_t, cos_b, out=sin_theta_t)
            np.multiply(sin_theta_t, sin_theta_t, out=e)
            np.subtract(1.0, e, out=e)
            np.sqrt(e, out=e)  # cos(t')
            np.multiply(sin_theta_t, cos_b, out=sin_theta_t)
            np.multiply(e, sin_b, out=e)
            np.add(sin_theta_t, e, out=sin_theta_t)
        np.multiply(step_dt, d_x[0], out=step_xy[0])
        np.multiply(step_dt, d_y[0], out=step_xy[1])
        # slide "WAO = 0; AO_prev = 0" (AO_prev = 0: the horizon starts at the biased tangent)
        wao[...] = 0.0
        ao_prev[...] = 0.0
        if layers > 1:  # one state: the horizon at the biased tangent (AO 0), WAO = 0
            front.reset()
        for k in range(steps):  # slide "For all samples"
            a = a_steps(k)  # slide "jitter samples": t = a step, t_1 = jitter step
            # slide "Sample linearly out from the point": the exact point p + t d and its
            # nearest pixel q = p + o (turned rows: p + R o); and t eps / m
            np.multiply(step_eps, a, out=offset_t)
            np.rint(offset_xy, out=pixel_xy)
            if field.clip is not None:  # radii beyond the image: keep the offsets in the pad
                np.clip(pixel_xy, -field.clip, field.clip, out=pixel_xy)
            np.copyto(pixel_i, pixel_xy, casting="unsafe")  # exact: whole numbers
            # flat offsets: o_y wp + o_x; turned by 90 deg (-o_y, o_x): o_x wp - o_y
            np.multiply(pixel_i, field.wp, out=pixel_wp)
            np.add(pixel_wp[1], pixel_i[0], out=flat[0])  # in place: flat[0] is pixel_wp[1]
            if quarters == 2:
                np.subtract(pixel_wp[0], pixel_i[1], out=flat[1])
            if signs == 2:  # first, over o (no longer needed); then over the flat offsets
                np.subtract(base, flat, out=index_pm[1])
            np.add(base, flat, out=index_pm[0])
            # the correction of g, g_P G . (f - q): G_x r_x + G_y r_y with G_g = g_P G; for
            # the residual turned, (-r_y, r_x): G_y r_x - G_x r_y
            np.subtract(offset_xy, pixel_xy, out=residual_xy)  # in place over the offsets
            np.multiply(residual_xy, G_g, out=product)  # over the nearest pixel, now free
            if quarters == 2:
                np.multiply(residual_xy[::-1], G_g, out=product_turned)  # (r_y G_x, r_x G_y)
            np.add(product[0], product[1], out=correction_g[0])  # in place
            if quarters == 2:
                np.subtract(product_turned[1], product_turned[0], out=correction_g[1])
            np.multiply(across2, a2_steps(k), out=t2_across2)
            if layers > 1:
                np.multiply(index, layers, out=index_l)  # layer 0 of the pixels, then j
                for j in range(layers):  # the sample of every layer at this location
                    if j:
                        np.add(index_l, j, out=index_j)
                    sin_theta_h = read_sample(index_j if j else index_l, sigma, W_l[j])
                    np.subtract(sin_theta_h, sin_theta_t, out=ao_l[j])  # its AO
                    np.multiply(ao_l[j], inside, out=ao_l[j])  # 0 outside, as in the plain update
                # slide "at each sample location determine which layer gives the maximal AO,
                # use just that layer" (hbao Notes, "Multi-layer sampling")
                _max_over_layers(front, ao_lanes, W_lanes, attenuation)
                continue
            sin_theta_h = read_sample(index, sigma)
            # slide "AO = sin(horizon) - sin(tangent)"
            ao = np.subtract(sin_theta_h, sin_theta_t, out=sin_theta_h)
            # a sample outside the sphere counts as AO = 0 (NaN if empty): it cannot rise
            # above AO_prev >= 0
            np.multiply(ao, inside, out=ao)
            # slide "If (horizon > horizon_prev) ... AO_prev = AO": the new AO_prev is the
            # larger (fmax: NaN -> AO_prev), written over AO; the rise AO - AO_prev, 0 where
            # none, over the old AO_prev
            np.fmax(ao_prev, ao, out=ao)
            rise = np.subtract(ao, ao_prev, out=ao_prev)
            # slide "WAO += W(S) (AO - AO_prev)"; W = 1 without attenuation
            if attenuation:
                np.multiply(rise, W, out=rise)
            np.add(wao, rise, out=wao)
            ao_prev, sigma = ao, rise  # the rise's array takes the next sample
        if layers > 1:  # the best choice of layers: the largest WAO of the states
            np.copyto(wao.reshape(-1), front.vmax)
        np.add(occlusion, wao.sum(axis=0), out=occlusion)
    return occlusion / directions  # the mean over directions


class _Front:
    """The running states of the multi-layer choice (``_max_over_layers``) of ``lanes = sides
    * n`` directions at once (one lane per entry of the kernel's ``(sides, n)`` work arrays).

    A state is a running horizon ``h`` (``AO_prev``: the AO of the sample that set it, 0 at the
    start) and the largest ``WAO`` ``v`` of the choices of layers so far that lead to it. Only
    the states that no other state dominates are kept (``_max_over_layers``' Notes): lane
    ``i``'s ``count[i]`` states are the first entries of its column of :attr:`h` and
    :attr:`v` (``(slots, lanes)``), in no particular order; the entries after them are stale
    (states of earlier locations or directions, or states that went) and are masked by
    ``count`` where they are read. :attr:`hmin` is each lane's lowest horizon and :attr:`vmax`
    its largest ``WAO``. The arrays live in the kernel's workspace and grow (doubling their
    slots) when a lane needs more states; the next chunk of the same :func:`hbao` call starts
    with the slots the workspace's buffer already holds. A row is set (``h = inf``, ``v = -inf``: a state that never wins) only
    when a lane's count first reaches it (:meth:`ready`), so a stale entry is a state of an
    earlier location, a value written for a state that went, or that fill, never the
    workspace's uninitialised memory (a stale ``h`` of ``-inf`` would turn a masked ``WAO`` of
    ``-inf`` into NaN and then ``+inf``; ``v`` is masked where it is read, and set all the
    same).
    """

    def __init__(self, ws, sides: int, n: int, slots: int):
        self.ws, self.lanes = ws, sides * n
        self.count = ws.array("front_count", 1, self.lanes, np.intp)[0]
        self.hmin, self.vmax = (ws.array(k, 1, self.lanes)[0]
                                for k in ("front_hmin", "front_vmax"))
        self.slots, self.used, self.filled = 0, 0, 0
        # the slots the buffer holds (it is whole rows of n_max: grow's request fits it)
        self.grow(max(ws.allocated("front_h") // self.lanes, slots))

    def grow(self, slots: int) -> None:
        """Room for at least ``slots`` states per lane, the rows set so far kept."""
        if slots <= self.slots:
            return
        slots = max(slots, 2 * self.slots)
        f = self.filled
        kept = (self.h[:f].copy(), self.v[:f].copy()) if f else ()
        n = self.ws.n_max
        self.h, self.v = (self.ws.array(k, -(-slots * self.lanes // n), n).reshape(-1)
                          [:slots * self.lanes].reshape(slots, self.lanes)
                          for k in ("front_h", "front_v"))
        self.slots = slots
        if kept:
            self.h[:f], self.v[:f] = kept

    def ready(self, rows: int) -> None:
        """Rows ``[0, rows)`` set for every lane (the class docstring), before they are read."""
        if rows > self.filled:
            self.h[self.filled:rows], self.v[self.filled:rows] = np.inf, -np.inf
            self.filled = rows

    def reset(self) -> None:
        """One state per lane: the horizon at the biased tangent (AO 0) with ``WAO = 0``."""
        self.h[0], self.v[0] = 0.0, 0.0
        self.filled = max(self.filled, 1)
        self.count[...], self.hmin[...], self.vmax[...] = 1, 0.0, 0.0
        self.used = 1


def _max_over_layers(front: _Front, ao, W, attenuation: bool) -> None:
    """One sample location of the multi-layer update of every lane's states, in place.

    The slide's update, ``if (AO > AO_prev) { WAO += W (AO - AO_prev); AO_prev = AO }``, run
    for every choice of one layer per sample location at once, keeping the choice with the
    largest WAO: a state is a running horizon (``AO_prev``: the AO of the sample that set
    it, 0 at the start) with the largest ``WAO`` of the choices so far that lead to it
    (:class:`_Front`). ``ao, W`` are ``(layers, lanes)``: this location's sample of each
    layer, its AO 0 where the sample does not count (outside the sphere: it cannot rise above
    ``AO_prev >= 0``) and NaN where it is empty.

    Using layer ``j`` from state ``s``: if ``AO_j > AO_prev_s`` the horizon rises to ``AO_j``
    and ``WAO`` grows by ``W_j (AO_j - AO_prev_s)`` (a new state per layer, the best over
    ``s``); otherwise nothing changes, so state ``s`` survives the location if at least one
    layer does not rise from it. The arithmetic of a choice is the plain update's, so with
    one layer this is exactly the slide's update, and every choice open with ``K`` layers is
    open with ``K + 1``: the best WAO never falls when a layer is added.

    Notes
    -----
    *Dominated states are dropped, exactly.* A state ``(h', v')`` dominates ``(h, v)`` if
    ``h' <= h`` and ``v' >= v``. Whatever a choice of later layers does from ``(h, v)``, the
    same choice from ``(h', v')`` ends with at least its WAO, also in floating point: where
    ``(h, v)`` rises to ``AO``, so does ``(h', v')`` (``AO > h >= h'``), and rounding is
    monotone, so ``fl(AO - h') >= fl(AO - h)``, times ``W >= 0`` and plus ``v' >= v`` stays
    ``>=``; where ``(h, v)`` stays and ``(h', v')`` rises (``h' < AO <= h``), the risen state
    ``(AO, >= v')`` still dominates it. So every new state's WAO (a maximum over the states that
    rise to it) and the final maximum are the same floating-point numbers with or without the
    dominated states: the result is bit for bit that of keeping every state (``1 + k layers``
    of them after ``k`` locations). Of equal states the first is kept (an old one before a
    new one, a new one of a lower layer before a higher).

    *Only lanes where something can change are worked on.* Where no layer's AO exceeds a
    lane's lowest horizon no state rises and all stay. The others are grouped by their count
    of states (``_buckets``), so that a lane's work is about proportional to its own count, not
    to the largest (the grouping changes no lane's arithmetic).
    """
    amax = np.fmax.reduce(ao, axis=0)  # NaN only where every layer is empty
    act = np.flatnonzero(amax > front.hmin)  # elsewhere no state rises: nothing changes
    if not act.size:
        return
    for lanes, c in _buckets(act, front.count.take(act)):
        _update_lanes(front, lanes, c, ao, W, attenuation)


#: The work of one more group of lanes in ``_max_over_layers`` (~50 ufunc calls), in lane
#: states: a group is split off only if it saves more padded states than this.
_BUCKET_COST = 2048


def _buckets(lanes, count):
    """The lanes grouped by their count of states: ``[(lanes, c), ...]``, ``c`` the largest
    count a group may hold. Groups hold counts up to 2, 4, 8, ... and the largest; a group is
    merged into the next unless that saves more than :data:`_BUCKET_COST` padded states."""
    c_max = int(count.max())
    bounds = [b for b in (2 ** k for k in range(1, c_max.bit_length())) if b < c_max] + [c_max]
    if len(bounds) == 1:
        return [(lanes, c_max)]
    at_most = np.cumsum(np.bincount(count, minlength=c_max + 1))  # lanes of count <= b
    splits, lo = [], 0
    for b, b_next in zip(bounds, bounds[1:]):
        if (at_most[b] - at_most[lo]) * (b_next - b) > _BUCKET_COST:
            splits.append(b)
            lo = b
    if not splits:
        return [(lanes, c_max)]
    groups, lo = [], 0
    for b in splits + [c_max]:
        sel = (count > lo) & (count <= b)
        groups.append((lanes[sel], b))
        lo = b
    return [(g, b) for g, b in groups if g.size]


def _update_lanes(front: _Front, lanes, c: int, ao, W, attenuation: bool) -> None:
    """``_max_over_layers`` on the lanes ``lanes``, whose counts of states are at most ``c``.

    Every selection is arithmetic (``fmin`` with ``+-inf``, ``_inf_unless``), not a masked
    copy: numpy's masked copies and scans cost ~10x an arithmetic pass on irregular masks."""
    layers = ao.shape[0]
    dt = front.h.dtype
    # (c, A) copies, the WAO -inf beyond a lane's count (a state that never wins); this
    # location's samples (layers, 1, A), against every state
    h, v = front.h[:c].take(lanes, axis=1), front.v[:c].take(lanes, axis=1)
    if c > 1:
        np.fmin(v, _inf_unless(np.arange(c)[:, None] < front.count.take(lanes), dt), out=v)
    ao_a = ao.take(lanes, axis=1)[:, None]
    # the new state of each layer: the best over the states that rise to it, (layers, c, A)
    rise = np.subtract(ao_a, h)  # AO - AO_prev (NaN, empty: no rise)
    no_rise = _inf_unless(rise > 0.0, dt)
    if attenuation:  # slide: WAO += W (AO - AO_prev)
        np.multiply(rise, W.take(lanes, axis=1)[:, None], out=rise)
    np.add(rise, v, out=rise)
    np.fmin(rise, no_rise, out=rise)
    new_v = rise.max(axis=1)[:, None]  # (-inf: no state rose, no new state)
    # slide: AO_prev = AO, the new state's horizon
    new_h = ao_a
    # an old state stays unless every layer rises from it: h < min AO (NaN, empty: stays)
    np.fmin(v, _inf_unless(~(h < np.minimum.reduce(ao_a, axis=0)), dt), out=v)
    # a new state dominated by a staying old one or by another new one goes (of equal new
    # states the lower layer's stays); a state of WAO -inf dominates nothing that stays
    by_old = h <= new_h
    by_old &= v >= new_v
    gone_new = by_old.any(axis=1)  # (layers, A)
    hi, hj, vi, vj = new_h[:, None, 0], new_h[None, :, 0], new_v[:, None, 0], new_v[None, :, 0]
    by_new = (hi <= hj) & (vi >= vj)  # [i, j]: i dominates j, or equals it
    by_new &= (hi < hj) | (vi > vj) | _first(layers)  # ... and comes first if equal
    gone_new |= by_new.any(axis=0)
    np.fmin(new_v, _inf_unless(~gone_new[:, None], dt), out=new_v)
    # an old state dominated by a new one that stays goes (none equals an old one: it went)
    by_new_old = h >= new_h
    by_new_old &= v <= new_v
    np.fmin(v, _inf_unless(~by_new_old.any(axis=0), dt), out=v)
    # the states that stay, first per lane: old ones, then new ones; each state's slot
    cand_h, cand_v = np.concatenate([h, new_h[:, 0]]), np.concatenate([v, new_v[:, 0]])
    keep = cand_v > -np.inf
    slot = np.empty(keep.shape, np.intp)  # the count of kept states up to each, inclusive
    np.copyto(slot[0], keep[0])
    for r in range(1, len(keep)):
        np.add(slot[r - 1], keep[r], out=slot[r])
    count = slot[-1].copy()
    width = int(count.max())
    front.grow(width + 1)
    front.ready(width)  # the rows of the kept states (row `width`: written, never read)
    front.used = max(front.used, width)
    # kept: slot - 1; the others all to slot `width`, above every count (stale)
    slot -= width + 1
    slot *= keep
    slot += width
    slot *= front.lanes
    slot += lanes
    front.h.ravel()[slot.ravel()] = cand_h.ravel()  # (a view: h is contiguous)
    front.v.ravel()[slot.ravel()] = cand_v.ravel()
    front.count[lanes] = count
    np.fmax(cand_h, -_inf_unless(keep, dt), out=cand_h)  # inf where not kept
    front.hmin[lanes] = cand_h.min(axis=0)
    front.vmax[lanes] = cand_v.max(axis=0)


def _inf_unless(mask, dtype):
    """``+inf`` where ``mask``, ``-inf`` elsewhere, in ``dtype``: with ``np.fmin`` it keeps a
    value where ``mask`` and makes it ``-inf`` elsewhere (``fmin`` also turns NaN into the
    bound)."""
    out = np.subtract(mask, 0.5, dtype=dtype)
    out *= np.inf
    return out


@functools.cache
def _first(layers: int) -> np.ndarray:
    """``[i, j, 0]``: whether layer ``i``'s new state comes before layer ``j``'s (``i < j``)."""
    return np.less.outer(np.arange(layers), np.arange(layers))[:, :, None]
