"""Horizon-based ambient occlusion (HBAO), vectorized, as the lecture and Bavoil et al. describe it.

The lecture (VGP353 week 9, "Horizon-Based AO" slides) and Bavoil, Sainz & Dimitrov 2008 [1]_:

1. "Treat the depth buffer as a height field"; "sample linearly out from the point" in a few
   uniformly spaced directions, rotated per pixel, the samples jittered.
2. "Calculate a sphere in eye space, project that sphere into screen space, use this to set the
   filter radius": the step length in pixels comes from the eye-space radius ``R`` at the
   pixel's depth.
3. Tangent angle from the *geometric* normal, horizon angle ``theta_H = atan(H_z / |H_xy|)``,
   ``AO = sin(theta_H) - sin(theta_T + theta_bias)``.
4. Per-sample attenuation ``W(r) = 1 - r^2``, ``r = |S - P| / R``, with the incremental update
   ``WAO += W(S) (AO - AO_prev)`` whenever the horizon rises.

What this module adds to the slides, and every deviation, is listed in the Notes of
:func:`hbao`; the code cites the slide (or the paper) each line implements.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from ._validation import as_float_array, check_bool, check_int, check_real, count_and_first
from .gbuffer import GBuffer

__all__ = ["hbao", "HBAOParams", "rotation_tile"]

#: Side of the tile of per-pixel random rotations and jitters (Bavoil et al. 2008 use a 4x4
#: tile of random vectors, repeated over the screen). Pixels ``(y, x)`` with the same
#: ``(y % 4, x % 4)`` share a rotation and a jitter, so the kernel works on these 16
#: deinterleaved sub-images one at a time, with the direction and the jitter as scalars.
TILE = 4

#: The attenuated horizon update is carried in units of ``(_C / m) W`` (``W = 1 - r^2``,
#: ``m = |dir|^2 <= ~300`` for any field of view below 170 degrees), so that the weight also
#: serves as the "is this sample inside the sphere" mask: a sample inside has ``W >= 2**-24``
#: (float32 spacing below 1) and therefore ``(_C/m) W >= 2**24 / 300 > 5e4``, far above any
#: (``sqrt(m)``-scaled) sine, while a sample outside has a weight ``<= 0``. A power of two.
_C = 2.0**48

#: Pixels per task: whole rows of one deinterleaved sub-image. The ~17 float32 work arrays
#: the sample loop touches (~1.1 MB) stay in a core's L2 cache (2 MB here). Measured, 1
#: thread, 1024x1024, 8 x 8, ratio to the gather anchor, on an earlier stage of this kernel
#: (the order is what matters; today's figure is in :func:`hbao`'s Notes): 8192: 2.6-3.2x,
#: 16384: 2.6-2.8x, 32768: 5.3x (out of L2).
_TILE_PIXELS = 16384

#: The pixels of a tile whose projected radii are within this factor share one step length
#: (a "step class", see ``_tile``); a pixel's step is then between its own and this factor
#: times its own. On the benchmark scene every tile is one class.
_STEP_RATIO = 1.25

#: Steps of at least this many pixels are snapped to a whole-pixel vector (see ``_tile``):
#: the direction moves by at most ~asin(0.71 / 8) = 5 degrees, the step by at most 9 %.
#: Measured (1024x1024, 8 x 8, 1 thread): 0.31 s instead of 0.38 s; the error against a
#: 32 x 32 run is unchanged (0.0101 vs 0.0100 mean |error| on the benchmark scene at 512^2).
_SNAP_STEP_PX = 8.0

#: A row band whose projected radii span more than this factor (more than two step classes)
#: is computed by the gather path (``_chunk``: each pixel its own step, one ``np.take`` per
#: sample) instead of one slice pass per class: small images of deep scenes (128x96 of a
#: receding floor: 1.7-2.4 s at 64 x 64 instead of 4.5-6.8 s with slices).
_MANY_CLASSES = _STEP_RATIO**2

#: Worker threads over tiles. NumPy releases the GIL in ufunc loops, but each call on a tile
#: takes only a few microseconds and the handoffs of the GIL between two threads cost more
#: than they gain: measured at 1024x1024, 8 x 8, load 0.6: 1 thread 0.32 s, 2 threads 0.47 s.
#: Results do not depend on it.
_THREADS = 1

#: ``N . dir`` of a normal that is exactly edge-on to its view ray is clamped to this (relative
#: to ``|dir|``) so that the tangent plane stays defined; the rasterizer turns normals toward
#: the camera, so only exactly edge-on triangles reach it.
_EDGE_ON = 1e-6


# ---------------------------------------------------------------------------- parameters
def _check_hbao_args(radius, directions, steps, angle_bias_deg, attenuation, jitter, seed,
                     max_radius_px, layer):
    radius = check_real(radius, "radius", positive=True)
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
    return (radius, directions, steps, bias, attenuation, jitter, seed,
            max_radius_px, layer)


@dataclass(frozen=True)
class HBAOParams:
    """Parameters of the ``hbao`` stage, from a scene's ``[effects.hbao]`` table.

    The fields are the keyword arguments of :func:`hbao`, with the same defaults and checks.
    """

    radius: float = 0.5  # (0, inf) eye/world units: radius R of the occlusion sphere
    directions: int = 8  # [1, ~] directions per pixel (uniformly spaced, rotated per pixel)
    steps: int = 8  # [1, ~] samples per direction
    angle_bias_deg: float = 30.0  # [0, 90) degrees added to the tangent angle
    attenuation: bool = True  # per-sample W(r) = 1 - r^2 with the incremental update
    jitter: bool = True  # per-pixel rotation and jittered first step (4x4 seeded tile)
    seed: int = 0  # [0, ~] the rotation/jitter tile
    max_radius_px: float | None = None  # (0, ~] clamp of the projected radius, or none
    layer: int = 0  # [0, layers) G-buffer layer evaluated (and sampled)

    def __post_init__(self):
        _check_hbao_args(self.radius, self.directions, self.steps, self.angle_bias_deg,
                         self.attenuation, self.jitter, self.seed, self.max_radius_px,
                         self.layer)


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
        Rotation of the direction set of pixels ``(y, x)`` with ``(y % 4, x % 4)``.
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
    """
    if not jitter:
        return np.zeros((TILE, TILE)), np.full((TILE, TILE), 0.5)
    rng = np.random.default_rng(seed)
    n = TILE * TILE
    a, b = rng.random(2)
    rot = (rng.permutation(n) + a) / n * (2.0 * math.pi / directions)
    jit = 1.0 - (rng.permutation(n) + b) / n  # in (0, 1]: the first sample is never at P
    return rot.reshape(TILE, TILE), jit.reshape(TILE, TILE)


# ---------------------------------------------------------------------------- the kernel
def hbao(gbuffer: GBuffer, *, radius=0.5, directions=8, steps=8, angle_bias_deg=30.0,
         attenuation=True, jitter=True, seed=0, max_radius_px=None, layer=0) -> np.ndarray:
    """Horizon-based ambient occlusion of one G-buffer layer.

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

    Returns
    -------
    occlusion : (H, W) float32 or float64 (the G-buffer's dtype)
        0 = open, 1 = fully occluded; 0 where the layer is empty and where the projected radius
        is under one pixel.

    Notes
    -----
    **Per pixel** ``P`` (slide "Calculate a sphere in eye space / project that sphere into
    screen space"): the projected radius is ``R_px = R f / z_P`` (``f`` the focal length in
    pixels, ``z_P`` the depth: the sphere's size at its centre's depth), clamped to
    ``max_radius_px``; if ``R_px < 1`` the occlusion is 0. The step is ``R_px / steps``.

    **Directions** (slide "sample from the point in a few uniformly spaced directions ... rotate
    sampling directions, jitter samples"): ``phi_i = 2 pi i / directions + rotation``; sample
    ``k = 1..steps`` of a direction lies at the screen distance
    ``t_k = (k - 1 + jitter) * step`` from ``P``, ``jitter`` in ``(0, 1]`` (1/2 without jitter):
    the jittered first step of Bavoil et al. [1]_.

    **A sample** at the exact screen point ``p + t_k (cos phi, sin phi)`` reads the depth of the
    nearest pixel. *Deviation:* that depth is moved from the pixel's centre to the exact point
    along the tangent plane of ``P`` (inverse depth is affine in screen space on a plane, so
    this is a first-order, sub-pixel correction, exact on planes). Without it, the half-pixel
    snapping puts samples off the slice, and a tilted plane shows occlusion with jitter on.
    Samples outside the image and samples on empty pixels are ignored (nothing is known there;
    the multi-layer guard band of Bavoil & Sainz 2009 is the cure). The sample of ``P``'s own
    pixel is skipped: moved along ``P``'s own plane it lies on the tangent and cannot raise the
    horizon.

    **Shared samples** [deviations, for speed: no gathers]. The pixels of one deinterleaved
    sub-image of the 4x4 tile share the rotation and the jitter; the kernel also lets the
    pixels of a row band of that sub-image share the step (unless the band needs more than two
    step classes, see Implementation), so that sample ``k`` is the same
    integer pixel offset for all of them (a shifted slice of a deinterleaved depth image, see
    ``_tile``). (1) *Step classes:* pixels whose projected radii lie within a factor
    :data:`_STEP_RATIO` share the step ``R_hi / steps`` of the nearest of them, so a pixel's
    step is between its own and 1.25 times its own; its samples cover its whole projected
    radius, the farthest ones may lie up to 25 % beyond it and count only if inside the
    eye-space sphere. (2) *Snapping:* steps of at least :data:`_SNAP_STEP_PX` pixels are
    rounded to a whole-pixel vector, as Bavoil et al.'s shader does (direction within 5
    degrees, length within 9 %); the jittered start is kept and corrected like any sample.
    Measured effect (benchmark scene at 512x512, radius 0.6, mean |error| against the
    previous per-pixel kernel at 32 x 32): 4 x 4: 0.0208 (per-pixel kernel: 0.0198), 8 x 8:
    0.0101 (0.0091); snapping alone changes it by < 0.0001; at 32 x 32 the two kernels differ
    by 0.0008. ``benchmarks/hbao_convergence.py`` (128x96, where every band takes the gather
    path) against ``--path slices`` on its four scenes: mean |error| within 10 % of each other
    at every size, the slices mostly higher below 32 x 32 (by up to 10 %, corner with
    attenuation) and within +-9 % from 32 x 32 on.

    **Angles** (slide "Calculate two angles"): with ``H = S - P`` in eye space,
    ``sin(theta_H) = H_z / |H|``: the same angle as ``atan(H_z / |H_xy|)`` but defined when
    ``|H_xy| = 0``. The tangent ``T`` is the intersection of the tangent plane of the geometric
    normal ``N`` (slide "must be the geometric normal") with the plane through the eye that
    holds the screen line of the samples; ``sin(theta_T) = T_z / |T|``. On a plane every
    sample lies on ``T``, so ``theta_H = theta_T`` to rounding. The bias is added to the angle:
    ``sin(min(theta_T + bias, 90 deg))``.

    **Update** (slide "Modify update algorithm using per-sample attenuation factor"): for each
    sample inside the sphere (``|S - P| < R``; others are ignored), if ``theta_H`` rises above
    the running horizon, ``WAO += W(r) (AO - AO_prev)``. *Interpretation:* the slide starts
    with ``horizon_prev = 0``, ``AO_prev = 0``; with ``AO_prev = 0`` the matching horizon is the
    biased tangent angle (``AO = 0`` there), which is where Bavoil et al. start it. Without
    attenuation ``W = 1`` and the sum telescopes to ``sin(theta_H) - sin(theta_T + bias)`` of the
    highest sample (0 if none rises). The result is the mean over directions, clipped to
    [0, 1] (a deviation that matters only for an odd number of directions, where a direction
    on a steep slope has no opposite partner and the mean could exceed 1).

    **What it converges to.** With bias 0, no attenuation and many directions and steps, the
    mean of ``sin(theta_H) - sin(theta_T)`` over directions is ``(1/2 pi)`` times the solid
    angle below the horizon and above the tangent plane: the "uniform" estimand of the
    reference (DESIGN.md), exactly for an orthographic view; with attenuation each rise is
    weighted by ``W`` of the first sample that reached it, which converges to the
    ``falloff="quadratic"`` estimand. Under perspective the slices contain the view ray rather
    than the view axis, which the height-field model treats as equal (a first-order effect in
    the angle off the view axis).

    **Implementation.** The 16 deinterleaved sub-images of the 4x4 rotation tile are processed
    in tasks of whole sub-image rows (:data:`_TILE_PIXELS` pixels) on :data:`_THREADS`
    thread(s); memory is ``O(H W)`` and does not grow with ``directions * steps``. Per sample
    the kernel reads one contiguous slice of a deinterleaved depth image (no gather) and runs
    ~18 in-place ufuncs on the tile; the angle algebra works with ratios of depths and a few
    per-pixel constants (see ``_tile``), all in the G-buffer's float dtype. A band whose
    projected radii span more than :data:`_MANY_CLASSES` (small images of deep scenes) is
    computed instead with each pixel's own step and one gather per sample (``_chunk``, the
    lecture's sampling exactly; same algebra). 1024x1024, 8 x 8, one thread: ~2.2x the time
    of 64 ``np.take`` gathers of the same size (``benchmarks/bench_hbao.py``).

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
    (radius, directions, steps, bias_deg, attenuation, jitter, seed, max_radius_px,
     layer) = _check_hbao_args(radius, directions, steps, angle_bias_deg, attenuation, jitter,
                               seed, max_radius_px, layer)
    if layer >= gbuffer.layers:
        raise ValueError(f"layer must be < {gbuffer.layers} (the G-buffer's layers), got {layer}")
    depth = as_float_array(gbuffer.depth[layer], "gbuffer.depth")  # float32 unless float64
    dtype = depth.dtype.type
    normal = np.asarray(gbuffer.normal[layer], dtype=dtype)
    cam = gbuffer.camera
    h, w = depth.shape
    out = np.zeros((h, w), dtype=dtype)

    covered = np.isfinite(depth) & (depth > 0)
    if not covered.any():
        return out
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf: not finite, as wanted
        bad = covered & ~np.isfinite(normal[..., 0] + normal[..., 1] + normal[..., 2])
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(
            f"gbuffer.normal[{layer}] is not finite at {count} covered pixel(s); "
            f"the first is at index {first}"
        )

    focal = cam.focal_px
    r_px = np.divide(radius * focal, depth, out=np.zeros((h, w)), where=covered, dtype=np.float64)
    if max_radius_px is not None:
        np.minimum(r_px, max_radius_px, out=r_px)
    active = covered & (r_px >= 1.0)  # slide: projected radius < 1 px -> nothing to sample
    if not active.any():
        return out

    # The height field, padded so that samples outside the image land on "empty" cells.
    # Depths are in units of R (scale invariance); an empty cell gets a depth 4 R behind the
    # farthest surface, so its |S - P| > R for every P and it is ignored by the range test.
    scale = math.sqrt(_C) / radius  # (sqrt(C) z / R)^2 den = (C/m) |H|^2 / R^2, see _tile
    z_empty = (float(np.max(depth, where=covered, initial=0.0)) / radius + 4.0) * math.sqrt(_C)
    # The image is cut into TILE x TILE deinterleaved sub-images of (h4, w4) pixels (the
    # right and bottom edges padded with empty pixels). Rows of empty pixels above and below
    # hold the samples that leave the image vertically; horizontally a sample that leaves
    # its sub-image row is masked (see _tile). Samples reach at most ~R_px (the step of a
    # class is that of its nearest pixel, snapping adds < 1 px per step); an offset beyond the
    # image is outside for every pixel and is skipped, so the pad never exceeds the image.
    h4, w4 = -(-h // TILE), -(-w // TILE)
    rmax = float(r_px[active].max())
    reach = min(1.1 * rmax + 2.0, h + 1.0)
    pad4 = int(math.ceil(reach / TILE)) + 2  # rows of each sub-image above and below
    zpad = np.full((TILE * (h4 + 2 * pad4), TILE * w4), z_empty, dtype=dtype)
    inner = zpad[TILE * pad4:TILE * pad4 + h, :w]
    np.multiply(depth, scale, out=inner, dtype=np.float64, casting="same_kind")
    np.copyto(inner, z_empty, where=~covered)
    # deinterleaved, flattened: zsub[ry][rx][I * w4 + J] = zpad[TILE I + ry, TILE J + rx];
    # and its square, for the range test
    zsub = [[np.ascontiguousarray(zpad[ry::TILE, rx::TILE]).ravel() for rx in range(TILE)]
            for ry in range(TILE)]
    zsq = [[np.square(zs) for zs in row] for row in zsub]
    del zpad
    # per-pixel inputs on the grid of whole sub-images
    grid = (TILE * h4, TILE * w4)
    if grid == (h, w):
        act_g, r_g, n_g, out_g = active, r_px, normal, out
    else:
        act_g = np.zeros(grid, dtype=bool)
        act_g[:h, :w] = active
        r_g = np.zeros(grid)
        r_g[:h, :w] = r_px
        n_g = np.zeros(grid + (3,), dtype=dtype)
        n_g[:h, :w] = normal
        out_g = np.zeros(grid, dtype=dtype)

    rot, jit = rotation_tile(directions, jitter=jitter, seed=seed)
    setup = _Setup(
        dtype=dtype, zsub=zsub, zsq=zsq, pad4=pad4, w4=w4, w=w, h=h,
        s=cam.pixel_size, directions=directions, steps=steps, bias=math.radians(bias_deg),
        attenuation=attenuation,
    )
    rows_per_tile = max(1, _TILE_PIXELS // w4)
    tasks = []
    for a in range(TILE):
        for b in range(TILE):
            act_s, r_s = act_g[a::TILE, b::TILE], r_g[a::TILE, b::TILE]
            for i0 in range(0, h4, rows_per_tile):
                i1 = min(i0 + rows_per_tile, h4)
                r_band = r_s[i0:i1][act_s[i0:i1]]
                if r_band.size:
                    # more than two step classes: one gather pass beats a pass per class
                    many = float(r_band.max()) > _MANY_CLASSES * float(r_band.min())
                    tasks.append((a, b, i0, i1, many))
    gather = _gather_setup(depth, covered, r_px, active, radius, directions, steps, bias_deg,
                           attenuation, cam) if any(t[-1] for t in tasks) else None

    def run(task):
        a, b, i0, i1, many = task
        rows = slice(TILE * i0 + a, TILE * (i1 - 1) + a + 1, TILE)
        act = act_g[rows, b::TILE]
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            if many:
                y, x = np.nonzero(act)
                y, x = TILE * (y + i0) + a, TILE * x + b
                for c0 in range(0, len(y), _TILE_PIXELS // 2):
                    yc, xc = y[c0:c0 + _TILE_PIXELS // 2], x[c0:c0 + _TILE_PIXELS // 2]
                    out_g[yc, xc] = _chunk(gather, yc, xc, n_g[yc, xc], r_g[yc, xc],
                                           float(rot[a, b]), float(jit[a, b]))
            else:
                out_g[rows, b::TILE] = _tile(  # disjoint pixels per task: safe from threads
                    setup, a, b, i0, i1, n_g[rows, b::TILE], r_g[rows, b::TILE], act,
                    float(rot[a, b]), float(jit[a, b]))

    threads = min(_THREADS, os.cpu_count() or 1, len(tasks))
    if threads > 1:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, tasks))
    else:
        for t in tasks:
            run(t)
    if out_g is not out:
        out[...] = out_g[:h, :w]
    # Deviation: clip the mean to [0, 1]. With an even number of directions opposite
    # directions pair up and the mean stays in [0, 1]; with an odd number one direction's
    # sin(theta_H) - sin(theta_T) (up to 2 on a steep slope) is not paired and can push the mean
    # above 1. Occlusion is a fraction, so the result is clipped.
    return _clip_to_unit(out)


def _clip_to_unit(out: np.ndarray) -> np.ndarray:
    """The final clip of hbao's mean to [0, 1], in place (a function of its own so that the
    property tests can check the unclipped kernel's bound)."""
    return np.clip(out, 0.0, 1.0, out=out)


def _gather_setup(depth, covered, r_px, active, radius, directions, steps, bias_deg,
                  attenuation, cam) -> _GatherSetup:
    """The padded full-resolution height field of the gather path (``_chunk``)."""
    h, w = depth.shape
    dtype = depth.dtype
    zr = np.where(covered, depth.astype(np.float64) / radius, np.nan)
    z_empty = float(np.nanmax(zr)) + 4.0
    zr *= math.sqrt(_C)  # (sqrt(C) z / R)^2 den = (C/m) |H|^2 / R^2, see _chunk
    z_empty *= math.sqrt(_C)
    rmax = float(r_px[active].max())
    clip = rmax > max(h, w)
    pad = int(math.ceil(min(rmax, max(h, w) + 2.0))) + 2
    hp, wp = h + 2 * pad, w + 2 * pad
    zpad = np.full((hp, wp), z_empty, dtype=dtype)
    zpad[pad:pad + h, pad:pad + w] = np.where(covered, zr, z_empty)
    # flat indices are computed in floats: float32 is exact below 2**24
    idx_dtype = np.float32 if (dtype == np.float32 and hp * wp < 2**24) else np.float64
    return _GatherSetup(
        dtype=dtype, idx_dtype=idx_dtype, zflat=zpad.ravel(), wp=wp, pad=pad, w=w, h=h,
        s=cam.pixel_size, directions=directions, steps=steps,
        bias=math.radians(bias_deg), attenuation=attenuation, clip=pad if clip else None,
    )


@dataclass(frozen=True)
class _Setup:
    dtype: type
    zsub: list  # [ry][rx] deinterleaved padded sqrt(C) z / R, flattened rows of w4
    zsq: list  # its square
    pad4: int  # empty sub-image rows above and below
    w4: int
    w: int
    h: int
    s: float
    directions: int
    steps: int
    bias: float
    attenuation: bool


def _tile(st: _Setup, a, b, i0, i1, n, r_px, act, rot, jit):
    """HBAO of the rows ``i0:i1`` of the deinterleaved sub-image ``(a, b)``.

    The sub-image holds the pixels ``(y, x) = (TILE i + a, TILE j + b)``, which share one
    rotation and one jitter (:func:`rotation_tile`). The pixels of the tile also share their
    sample offsets (one step length per class of projected radius, below), so that sample
    ``k`` of every pixel lies in one deinterleaved depth image at one flat shift: a
    contiguous slice, no gather and no index arithmetic; the tile's ~12 work arrays stay in
    L2. Where the shift wraps a sub-image row (the sample left the image sideways) the
    sample's weight is set below 0, so that it is ignored like any sample outside the image.

    Notation (all per pixel unless a scalar): ``dir = (u, v, -1)`` the eye-space ray through
    the pixel centre at depth 1, ``m = |dir|^2``; a screen direction ``d = (c, s_)`` (x right,
    y down) moves the eye ray by ``D = s (c, -s_, 0)`` per pixel (``s`` = pixel size). A
    sample at screen distance ``t`` (pixels) along ``d`` with depth ``z_S`` is
    ``S = z_S (dir + t D)``; with ``sigma = z_P / z_S - 1``::

        H = S - P = z_S (t D - sigma dir),   H_z = z_S sigma,
        |H|^2 / (m z_S^2) = (sigma - t B)^2 + t^2 K =: den,
        B = eps / m,  K = (s^2 - eps^2 / m) / m,  eps = D . dir,

    so that (slide "Calculate two angles", slide "per-sample attenuation factor")::

        sqrt(m) sin(theta_H) = sigma / sqrt(den),
        (C/m) W(r) = (C/m) (1 - |H|^2 / R^2) = C/m - (sqrt(C) z_S / R)^2 den.

    ``sigma`` is computed as ``(z_P - z_S) / z_S`` (exact difference, no cancellation for
    samples close to ``P``) and moved from the centre of the sample's pixel, at the integer
    offset ``o``, to the exact sample point ``t d`` along ``P``'s tangent plane:
    ``+ G . (t d - o) = g_x r_x + g_y r_y`` with the residual ``r = t d - o`` a pair of scalars
    per sample (one pair per direction once the step is snapped; see :func:`hbao` Notes).
    Sines are carried scaled by ``sqrt(m)`` and weights by ``C/m``; both are per-pixel
    constants, divided out at the end.

    **Step classes** [deviation]. The lecture's step is the pixel's own ``R_px / steps``. The
    tile's active pixels are split into classes of projected radius within a factor
    :data:`_STEP_RATIO` (most tiles have one); a class uses the step ``L = R_hi / steps`` of its
    nearest pixel for all its pixels, so that every pixel's projected radius is covered by the
    ``steps`` samples, at a step between once and :data:`_STEP_RATIO` times its own. Steps of
    at least :data:`_SNAP_STEP_PX` are snapped to a whole-pixel vector ``V`` (direction and
    length change a little): the samples are then ``o_k = rint(jitter V) + (k - 1) V`` and
    share one residual ``t d - o``, so that the plane correction is one per-direction array.
    """
    dt = st.dtype
    s = st.s
    C = _C
    w4 = st.w4
    shape = act.shape
    npx = act.size
    lo = (st.pad4 + i0) * w4  # flat index of the tile's first pixel in a sub-image
    zp = st.zsub[a][b][lo:lo + npx]  # exactly the value a sample of P's own pixel reads
    act = act.ravel()
    r_px = r_px.ravel()
    # -- per pixel (once per pixel), in the working dtype: the eye ray dir = (u, v, -1)
    u = ((TILE * np.arange(w4, dtype=dt) + (b + 0.5 - st.w / 2.0)) * s)[None, :]
    v = ((TILE * np.arange(i0, i1, dtype=dt) + (a + 0.5 - st.h / 2.0)) * -s)[:, None]
    mm = np.add(1.0 + v * v, u * u).ravel()  # m = |dir|^2
    sqm = np.sqrt(mm)
    rm = np.divide(1.0, mm)
    bu = (s * u * rm.reshape(shape)).ravel()  # B = c bu - s_ bv
    bv = (s * v * rm.reshape(shape)).ravel()
    s2m = rm * (s * s)  # K = s^2/m - B^2
    cm = rm * C
    # the normal (strided views); pixels that are not computed (empty ones have NaN normals)
    # compute garbage that is replaced by 0 at the end
    nx, ny, nz = n[..., 0], n[..., 1], n[..., 2]
    ndp = (nx * u + ny * v - nz).ravel()  # N . dir < 0 (the normal faces the camera)
    np.minimum(ndp, sqm * -_EDGE_ON, out=ndp)
    # screen gradient of rho = z_P / z on P's tangent plane: rho(f) = N . dir(f) / N . dir_P
    np.divide(s, ndp, out=ndp)
    gx = nx.ravel() * ndp
    gy = ny.ravel() * -ndp
    acc = np.zeros(npx, dtype=dt)

    # -- step classes (see the docstring): (mask or None, step)
    r_act = r_px[act]
    r_lo, r_hi = float(r_act.min()), float(r_act.max())
    if r_hi < _STEP_RATIO * r_lo:
        classes = [(None, r_hi / st.steps)]
    else:
        cls = np.floor(np.log(np.maximum(r_px, r_lo) / r_lo) * (1.0 / math.log(_STEP_RATIO)))
        cls[~act] = -1
        classes = []
        for k_cls in np.unique(cls[act]):
            sel = cls == k_cls
            classes.append((sel.astype(dt), float(r_px[sel].max()) / st.steps))

    # full-resolution rows spanned by the tile, to skip samples outside the image
    y_lo, y_hi = TILE * i0 + a, TILE * (i1 - 1) + a
    row_limit = TILE * (st.pad4 - 1)  # |oy| <= row_limit keeps the slices in the array

    # -- work arrays, reused for every direction and step: memory is O(tile)
    sg, e, den, sh, wt, tmp, hor, hnew, wao = (np.empty(npx, dtype=dt) for _ in range(9))
    wt2 = wt.reshape(shape)
    lam_t, B, K, corr = (np.empty(npx, dtype=dt) for _ in range(4))  # per direction
    cb, sb = math.cos(st.bias), math.sin(st.bias)

    def slice_frame(c, sn):
        """lam_t = G . d (sigma = t lam_t on P's tangent plane), B and K of the slice along
        ``d = (c, sn)``, and the start of the horizon, the biased tangent."""
        np.multiply(gx, c, out=lam_t)
        np.multiply(gy, sn, out=tmp)
        np.add(lam_t, tmp, out=lam_t)
        np.multiply(bu, c, out=B)
        np.multiply(bv, sn, out=tmp)
        np.subtract(B, tmp, out=B)
        np.multiply(B, B, out=K)
        np.subtract(s2m, K, out=K)
        # slide "Calculate two angles": the tangent of the slice, from the geometric normal,
        # by the samples' own formula with sigma = t lam_t:
        # sqrt(m) sin(theta_T) = lam_t / sqrt((lam_t - B)^2 + K)
        np.subtract(lam_t, B, out=tmp)
        np.multiply(tmp, tmp, out=tmp)
        np.add(tmp, K, out=tmp)
        np.sqrt(tmp, out=tmp)
        h0 = lam_t / tmp
        if st.bias > 0.0:
            # slide "angle bias on theta_T", capped at the zenith: sin(min(theta_T + b, 90 deg))
            # = sin(t') cos b + cos(t') sin b with t' = min(theta_T, 90 deg - b)
            np.minimum(h0, sqm_cb, out=h0)  # sqrt(m) sin(t')
            np.multiply(h0, h0, out=tmp)
            np.subtract(mm, tmp, out=tmp)
            np.maximum(tmp, 0.0, out=tmp)
            np.sqrt(tmp, out=tmp)  # sqrt(m) cos(t')
            np.multiply(h0, cb, out=h0)
            np.multiply(tmp, sb, out=tmp)
            np.add(h0, tmp, out=h0)
        return h0

    sqm_cb = sqm * cb
    for i in range(st.directions):
        phi = 2.0 * math.pi * i / st.directions + rot  # slide: uniformly spaced, rotated
        c_phi, s_phi = math.cos(phi), math.sin(phi)
        frame = None
        for mask, step in classes:
            if step >= _SNAP_STEP_PX:
                # [deviation] the step vector snapped to whole pixels (as Bavoil et al.'s
                # shader does): every sample then has the same offset from its pixel centre
                vx, vy = round(step * c_phi), round(step * s_phi)
                step = math.hypot(vx, vy)
                c, sn = vx / step, vy / step
                ox0, oy0 = round(jit * vx), round(jit * vy)
                res_x, res_y = jit * vx - ox0, jit * vy - oy0
            else:
                vx = None
                c, sn = c_phi, s_phi
            if frame != (c, sn):
                h0 = slice_frame(c, sn)
                frame = (c, sn)
            if vx is not None:  # the shared correction G . (t d - o), see below
                np.multiply(gx, res_x, out=corr)
                np.multiply(gy, res_y, out=tmp)
                corr += tmp
            hor[...] = h0  # the horizon starts at the biased tangent
            # one class: the rises of every direction are summed straight into acc
            sink = acc if (mask is None and st.attenuation) else wao
            if sink is wao:
                wao[...] = 0.0
            for k in range(st.steps):
                t = (k + jit) * step  # slide "jitter samples": t_1 = jitter * step
                # slide "sample linearly out from the point": the nearest pixel, at offset o
                if vx is None:
                    ox, oy = round(t * c), round(t * sn)
                else:
                    ox, oy = ox0 + k * vx, oy0 + k * vy
                if abs(oy) > row_limit or abs(ox) >= st.w:
                    break  # this and all farther samples are outside for every pixel
                if (ox == 0 and oy == 0) or y_hi + oy < 0 or y_lo + oy >= st.h:
                    continue  # P's own pixel, or outside the image for the whole tile
                ry, di = (a + oy) % TILE, (a + oy) // TILE
                rx, dj = (b + ox) % TILE, (b + ox) // TILE
                if abs(dj) >= w4:
                    continue
                off = lo + di * w4 + dj
                zs = st.zsub[ry][rx][off:off + npx]
                # sigma = z_P / z_S - 1 (exact difference) ...
                np.subtract(zp, zs, out=sg)
                np.divide(sg, zs, out=sg)
                # ... moved to the exact point along P's plane [deviation]: + G . (t d - o)
                if vx is not None:
                    np.add(sg, corr, out=sg)
                else:
                    res_x, res_y = t * c - ox, t * sn - oy
                    if res_x != 0.0:
                        np.multiply(gx, res_x, out=tmp)
                        np.add(sg, tmp, out=sg)
                    if res_y != 0.0:
                        np.multiply(gy, res_y, out=tmp)
                        np.add(sg, tmp, out=sg)
                _sample_angle(sg, B, t, K, st.zsq[ry][rx][off:off + npx], cm, e, den, sh, wt, tmp)
                # a shift past the end of a sub-image row left the image: ignored
                if dj > 0:
                    wt2[:, w4 - dj:] = -C
                elif dj < 0:
                    wt2[:, :-dj] = -C
                hor, hnew = _rise(sh, wt, hor, hnew, sink, st.attenuation, tmp)
            if sink is acc:
                continue
            if st.attenuation:
                part = wao  # sum of (C/m) W (sqrt(m) sin) rises
            else:
                part = np.subtract(hor, h0, out=hor)  # sqrt(m) (sin(theta_H) - sin(theta_Tb))
            if mask is None:
                acc += part
            else:
                np.multiply(part, mask, out=part)
                acc += part
    # slide: the result is averaged over directions
    if st.attenuation:
        acc *= sqm * (1.0 / (C * st.directions))
    else:
        acc /= sqm * st.directions
    acc[~act] = 0.0
    return acc.reshape(shape)


@dataclass(frozen=True)
class _GatherSetup:
    dtype: type
    idx_dtype: type
    zflat: np.ndarray  # padded full-resolution sqrt(C) z / R, flattened
    wp: int
    pad: int
    w: int
    h: int
    s: float
    directions: int
    steps: int
    bias: float
    attenuation: bool
    clip: int | None


def _chunk(st: _GatherSetup, y, x, n, r_px, rot, jit):
    """HBAO of ``len(y)`` pixels of one deinterleaved sub-image (same rotation and jitter),
    each with its own step (the lecture's): the path for tiles with many step classes.

    Per sample and pixel the kernel gathers one depth value at the pixel's own offset
    (``np.take`` from the padded full-resolution height field); the algebra is the one of
    :func:`_tile` with the step ``R_px / steps`` of each pixel and the exact-point correction
    ``G . (t - rint(t))`` per pixel.

    Notation (all per pixel unless a scalar): ``dir = (u, v, -1)`` the eye-space ray through
    the pixel centre at depth 1, ``m = |dir|^2``; a screen direction ``(c, s_)`` (x right, y
    down) moves the eye ray by ``D = s (c, -s_, 0)`` per pixel (``s`` = pixel size). A sample at
    screen distance ``t = a step`` with depth ``z_S`` is ``S = z_S (dir + t D)``; with
    ``sigma = z_P / z_S - 1``::

        H = S - P = z_S (t D - sigma dir),   H_z = z_S sigma,
        |H|^2 / (m z_S^2) = (sigma - a beta)^2 + a^2 kappa =: den,
        beta = eps step / m,  kappa = step^2 (s^2 - eps^2 / m) / m,  eps = D . dir,

    so that (slide "Calculate two angles", slide "per-sample attenuation factor")::

        sqrt(m) sin(theta_H) = sigma / sqrt(den),
        (C/m) W(r) = (C/m) (1 - |H|^2 / R^2) = C/m - (sqrt(C) z_S / R)^2 den.

    ``sigma`` is computed as ``(z_P - z_S) / z_S`` (exact difference, no cancellation for
    samples close to ``P``) and moved to the exact sample point along ``P``'s tangent plane,
    ``+ G . (t - rint(t))`` (see :func:`hbao` Notes). Sines are carried scaled by ``sqrt(m)``
    and weights by ``C/m``; both are per-pixel constants, divided out at the end.
    """
    dt = st.dtype
    f64 = np.float64
    s = st.s
    C = _C
    # -- per pixel, in float64 (once per pixel), then cast to the working dtype
    u = (x.astype(f64) + 0.5 - st.w / 2.0) * s
    v = -(y.astype(f64) + 0.5 - st.h / 2.0) * s
    m = 1.0 + u * u + v * v
    sqm = np.sqrt(m)
    nn = n.astype(f64)
    nx, ny, nz = nn[:, 0], nn[:, 1], nn[:, 2]
    ndp = nx * u + ny * v - nz  # N . dir < 0 (the normal faces the camera)
    ndp = np.minimum(ndp, -_EDGE_ON * sqm)
    step = r_px / st.steps
    # screen gradient of rho = z_P / z on P's tangent plane: rho(f) = N . dir(f) / N . dir_P
    gx = nx * s / ndp
    gy = -ny * s / ndp
    G2 = np.stack([gx, gy]).astype(dt)
    base = ((y.astype(f64) + st.pad) * st.wp + (x.astype(f64) + st.pad)).astype(st.idx_dtype)
    nd = len(y)
    zflat = st.zflat
    zp = zflat[base.astype(np.intp)]  # exactly the value a sample of P's own pixel reads
    cm = (C / m).astype(dt)
    acc = np.zeros(nd, dtype=f64)

    # -- work arrays, reused for every direction and step: memory is O(chunk)
    t2 = np.empty((2, nd), dtype=dt)  # (tx, ty) screen offset of the exact sample point
    o2 = np.empty((2, nd), dtype=dt)  # its nearest pixel, then the residual t - rint(t)
    g2 = np.empty((2, nd), dtype=dt)
    SCS = np.empty((2, nd), dtype=dt)
    fi = np.empty(nd, dtype=st.idx_dtype)
    ii = np.empty(nd, dtype=np.intp)
    zs = np.empty(nd, dtype=dt)
    sg = np.empty(nd, dtype=dt)
    e = np.empty(nd, dtype=dt)
    den = np.empty(nd, dtype=dt)
    sh = np.empty(nd, dtype=dt)
    wt = np.empty(nd, dtype=dt)
    tmp = np.empty(nd, dtype=dt)
    hor = np.empty(nd, dtype=dt)
    hnew = np.empty(nd, dtype=dt)
    wao = np.empty(nd, dtype=dt)
    wp = float(st.wp)

    for i in range(st.directions):
        phi = 2.0 * math.pi * i / st.directions + rot  # slide: uniformly spaced, rotated
        c, sn = math.cos(phi), math.sin(phi)
        # slide "Calculate two angles": the tangent of the slice, from the geometric normal.
        # On P's tangent plane sigma = t lam_t (lam_t = G . d); its elevation by the samples'
        # formula, in float64:
        eps = s * (c * u - sn * v)  # D . dir
        lam_t = gx * c + gy * sn
        sin_t = lam_t / np.sqrt(m * lam_t * lam_t - 2.0 * lam_t * eps + s * s)
        # slide "angle bias on theta_T", capped at the zenith
        theta_tb = np.minimum(np.arcsin(np.clip(sin_t, -1.0, 1.0)) + st.bias, 0.5 * math.pi)
        h0 = (sqm * np.sin(theta_tb)).astype(dt)  # the horizon starts at the biased tangent
        hor[...] = h0
        wao[...] = 0.0
        SCS[0] = step * c
        SCS[1] = step * sn
        beta = (eps * step / m).astype(dt)
        kappa = (step * step * (s * s - eps * eps / m) / m).astype(dt)
        np.multiply(SCS, jit, out=t2)  # slide "jitter samples": t_1 = jitter * step
        for k in range(st.steps):
            a = k + jit  # t_k / step
            # slide "sample linearly out from the point": nearest pixel of the exact point
            np.rint(t2, out=o2)
            if st.clip is not None:  # only for radii beyond the image: keep them outside
                np.clip(o2, -st.clip, st.clip, out=o2)
            np.multiply(o2[1], wp, out=fi)
            np.add(fi, o2[0], out=fi)
            np.add(fi, base, out=fi)
            np.copyto(ii, fi, casting="unsafe")
            np.take(zflat, ii, out=zs)
            # sigma = z_P / z_S - 1, moved to the exact point along P's plane [deviation]
            np.subtract(t2, o2, out=o2)
            np.multiply(G2, o2, out=g2)
            np.subtract(zp, zs, out=sg)
            np.divide(sg, zs, out=sg)
            np.add(sg, g2[0], out=sg)
            np.add(sg, g2[1], out=sg)
            np.multiply(zs, zs, out=wt)  # z_S^2, consumed by _sample_angle
            _sample_angle(sg, beta, a, kappa, wt, cm, e, den, sh, wt, tmp)
            hor, hnew = _rise(sh, wt, hor, hnew, wao, st.attenuation, tmp)
            np.add(t2, SCS, out=t2)
        if st.attenuation:
            acc += wao.astype(f64) * (sqm / C)
        else:
            acc += (hor.astype(f64) - h0.astype(f64)) / sqm
    # slide: the result is averaged over directions
    return (acc / st.directions).astype(dt)


def _sample_angle(sg, lin, t, quad, zsq, cm, e, den, sh, wt, tmp) -> None:
    """The per-sample algebra shared by both sampling paths, in place.

    ``sg`` is the sample's height ``sigma`` over P (in units of P's depth), ``lin * t`` and
    ``quad * t^2`` the slice terms of ``|H|^2`` at step parameter ``t``, ``zsq`` the sample's
    squared depth (may be ``wt`` itself). Writes ``den = |H|^2 / (m z_S^2)``, ``sh = sqrt(m)
    sin(theta_H)`` and ``wt = (C/m) W(r)``; ``e`` and ``tmp`` are scratch.
    """
    # den = |H|^2 / (m z_S^2) = (sigma - t lin)^2 + t^2 quad
    np.multiply(lin, t, out=e)
    np.subtract(sg, e, out=e)
    np.multiply(e, e, out=den)
    np.multiply(quad, t * t, out=tmp)
    np.add(den, tmp, out=den)
    # sqrt(m) sin(theta_H) = sigma / sqrt(den)   (slide: theta_H = atan(H_z / |H_xy|))
    np.sqrt(den, out=sh)
    np.divide(sg, sh, out=sh)
    # (C/m) W(r), W = 1 - r^2, r = |S - P| / R   (slide: per-sample attenuation)
    np.multiply(zsq, den, out=wt)
    np.subtract(cm, wt, out=wt)


def _rise(sh, wt, hor, hnew, sink, attenuation: bool, tmp):
    """The lecture's incremental update for one sample; returns ``(hor, hnew)`` swapped.

    Samples outside the sphere (``W <= 0``) are ignored: they cannot raise the horizon.
    Slide: ``if (horizon > horizon_prev) { WAO += W (AO - AO_prev); horizon_prev = horizon }``.
    """
    np.minimum(sh, wt, out=sh)
    np.maximum(hor, sh, out=hnew)
    if attenuation:
        np.subtract(hnew, hor, out=tmp)
        np.multiply(tmp, wt, out=tmp)
        np.add(sink, tmp, out=sink)
    return hnew, hor
