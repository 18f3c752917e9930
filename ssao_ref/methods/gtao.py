"""Ground-truth ambient occlusion (GTAO) with bent normals, vectorized: Jimenez et al. 2016
exactly (``variant="exact"``) or as Intel's XeGTAO ships it (``variant="xegtao"``).

The definition is the specification :func:`ssao_ref.spec.gtao.gtao_pixel`: one pixel in the
paper's names (Algorithm 1 of Jimenez, Wu, Pesce & Jarabo 2016 [1]_, line by line), each
deviation a named function; ``variant="xegtao"`` makes the choices of Intel's XeGTAO [2]_.
This module is its schedule, for speed (chunks of pixels, work
arrays reused, the two sides of a slice sharing their index arithmetic), proven equal to it at
every pixel of the built-in scenes and of generated G-buffers to a per-pixel rounding bound
(``tests/spec/test_gtao_spec.py``): the parameters (:class:`GTAOParams`, with each variant's
defaults in :data:`VARIANT_DEFAULTS`), their validation and the kernel. The Notes of
:func:`gtao` state what it computes, what it converges to and each deviation.

References
----------
.. [1] J. Jimenez, X. Wu, A. Pesce, A. Jarabo. Practical real-time strategies for accurate
   indirect occlusion. SIGGRAPH 2016 Course: Physically Based Shading in Theory and Practice.
.. [2] F. Strugar, S. McCalla. XeGTAO (Intel), https://github.com/GameTechDev/XeGTAO,
   ``Source/Rendering/Shaders/XeGTAO.hlsli`` (version 1.30).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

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
from .hbao import EDGE_ON, TILE, rotation_tile
from .workspace import Workspace

__all__ = ["gtao", "GTAOParams", "GTAOResult", "VARIANTS", "VARIANT_DEFAULTS", "KNOBS",
           "GOLDEN", "acos_float32", "ACOS_FLOAT32_ERROR", "MAX_SAMPLE_DISTRIBUTION_POWER"]

#: The values of ``gtao(..., variant=...)``.
VARIANTS = ("exact", "xegtao")

#: The knobs whose ``None`` means "the variant's default", and each variant's value of them.
#: ``"exact"``: Jimenez et al.'s Algorithm 1 with HBAO's sample reads (every knob is the
#: identity). ``"xegtao"``: XeGTAO 1.30's defaults (``XE_GTAO_DEFAULT_*`` and the constants of
#: ``XeGTAO_MainPass``).
VARIANT_DEFAULTS = {
    "exact": dict(radius_multiplier=1.0, falloff_range=0.0, sample_distribution_power=1.0,
                  min_skip_px=0.0, normal_length_lerp=0.0, final_value_power=1.0,
                  slice_angles="view", snap_samples=False, step_noise="jitter",
                  centre_depth_scale=1.0, small_radius_fade=False, min_visibility=0.0,
                  bent_frame="slice"),
    "xegtao": dict(radius_multiplier=1.457, falloff_range=0.615, sample_distribution_power=2.0,
                   min_skip_px=1.3, normal_length_lerp=0.05, final_value_power=2.2,
                   slice_angles="screen", snap_samples=True, step_noise="r1",
                   centre_depth_scale=0.99999, small_radius_fade=True, min_visibility=0.03,
                   bent_frame="rotated"),
}

#: The names of the knobs (the keys of each :data:`VARIANT_DEFAULTS` entry).
KNOBS = tuple(VARIANT_DEFAULTS["exact"])

#: The values of the ``slice_angles`` and ``step_noise`` knobs.
SLICE_ANGLES = ("view", "screen")
STEP_NOISES = ("jitter", "r1")
BENT_FRAMES = ("slice", "rotated")

#: XeGTAO's R1 sequence step, ``(sqrt(5) - 1) / 2`` (``0.6180339887498948482`` there).
GOLDEN = 0.6180339887498948482


# ---------------------------------------------------------------------------- parameters
#: The largest ``sample_distribution_power`` (XeGTAO's default is 2). Beyond about 5 the first
#: of 8 steps can lie within 1e-12 px of P, where the rounding of ``S - P`` decides the
#: horizon: an open plane came out 0.004 occluded at 6 and 0.05 at 8 in float64 (the
#: specification itself), and float32 parted from float64 at 12 (0.48 against 1e-4); up to 5
#: all three agree. The bound leaves room above the practical range.
MAX_SAMPLE_DISTRIBUTION_POWER = 4.0


def _check_knobs(k: dict) -> dict:
    """The knobs checked (None stays None)."""
    out = dict(k)
    for name in ("radius_multiplier", "sample_distribution_power", "final_value_power"):
        if k[name] is not None:
            out[name] = check_real(k[name], name, positive=True)
    power = out["sample_distribution_power"]
    if power is not None and power > MAX_SAMPLE_DISTRIBUTION_POWER:
        raise ValueError(
            f"sample_distribution_power must be in (0, {MAX_SAMPLE_DISTRIBUTION_POWER:g}] (XeGTAO's "
            f"default is 2; higher powers put the first samples within rounding of P), got {power}")
    for name in ("falloff_range", "normal_length_lerp", "min_visibility"):
        if k[name] is not None:
            v = check_real(k[name], name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {v}")
            out[name] = v
    if k["min_skip_px"] is not None:
        out["min_skip_px"] = check_real(k["min_skip_px"], "min_skip_px", nonnegative=True)
    if k["centre_depth_scale"] is not None:
        v = check_real(k["centre_depth_scale"], "centre_depth_scale", positive=True)
        if v > 1.0:
            raise ValueError(f"centre_depth_scale must be in (0, 1], got {v}")
        out["centre_depth_scale"] = v
    for name in ("snap_samples", "small_radius_fade"):
        if k[name] is not None:
            out[name] = check_bool(k[name], name)
    for name, choices in (("slice_angles", SLICE_ANGLES), ("step_noise", STEP_NOISES),
                          ("bent_frame", BENT_FRAMES)):
        if k[name] is not None:
            if not isinstance(k[name], str):
                raise ValueError(f"{name} must be a string, one of {choices}; got {k[name]!r}")
            out[name] = check_choice(k[name], name, choices)
    return out


@dataclass(frozen=True)
class GTAOParams:
    """Parameters of :func:`gtao` (and of a ``gtao`` stage).

    The fields are the keyword arguments of :func:`gtao`; their defaults are written here only,
    :func:`gtao` takes them from this class. A knob left ``None`` takes the variant's value
    (:data:`VARIANT_DEFAULTS`, given below as exact / xegtao; :meth:`resolved` fills them in).

    Parameters
    ----------
    radius : float
        Eye/world-space radius ``R`` of the occlusion sphere, in ``[1e-150, 1e150]``
        (its square a normal float64); default 0.5.
    slices : int
        Slices per pixel (half-circles about the view vector), >= 1; default 4.
    steps : int
        Samples per side of each slice, >= 1; default 8.
    variant : str
        One of :data:`VARIANTS`: ``"exact"`` (the paper, the default) or ``"xegtao"``
        (XeGTAO's choices as the knobs' defaults).
    jitter : bool
        Per-pixel slice rotation and first-step jitter from the seeded 4x4 tile; default True.
    seed : int
        Seed of the rotation/jitter tile, >= 0; default 0.
    max_radius_px : float or None
        Clamp of the projected radius in pixels, > 0, or None (no clamp, the default).
    layer : int
        The G-buffer layer evaluated (and sampled), in ``[0, layers)``; default 0.
    radius_multiplier : float or None
        ``R_eff = R`` times this, > 0 (1 / 1.457).
    falloff_range : float or None
        Fraction of ``R_eff``, in ``[0, 1]``, over which a sample's horizon cosine fades
        linearly to the low horizon (0 / 0.615); 0: samples beyond ``R_eff`` are ignored.
    sample_distribution_power : float or None
        Sample distances ``((j + noise) / steps)^p`` of the projected radius, ``p`` in ``(0,
        4]`` (:data:`MAX_SAMPLE_DISTRIBUTION_POWER`; 1 / 2).
    min_skip_px : float or None
        Pixels added to every sample distance, >= 0 (0 / 1.3).
    normal_length_lerp : float or None
        ``|n_p|`` lerped toward 1 by this, in ``[0, 1]`` (0 / 0.05).
    final_value_power : float or None
        The visibility raised to this, > 0 (1 / 2.2).
    slice_angles : str or None
        ``"view"``: slices uniform in rotation about the view vector; ``"screen"``: uniform
        screen angles ("view" / "screen").
    snap_samples : bool or None
        Read the pixel centres unmoved instead of moving the depth to the sample point
        (False / True).
    step_noise : str or None
        ``"jitter"``: HBAO's jittered first step; ``"r1"``: XeGTAO's R1 sequence per step
        ("jitter" / "r1").
    centre_depth_scale : float or None
        P's depth scaled toward the eye by this, in ``(0, 1]`` (1 / 0.99999).
    small_radius_fade : bool or None
        XeGTAO's visibility fade where the projected radius is under 10 px (False / True).
    min_visibility : float or None
        The visibility's floor after ``final_value_power``, in ``[0, 1]`` (0 / 0.03: XeGTAO's
        ``max(0.03, visibility)``, "disallow total occlusion").
    bent_frame : str or None
        The slice tangent of the bent normal: ``"slice"``, the slice direction orthogonal to
        ``V`` (the paper's frame); ``"rotated"``, the screen direction turned by the rotation
        of the view axis onto ``V`` (XeGTAO 1.30's ``RotFromToMatrix``; with
        ``slice_angles="screen"`` only) ("slice" / "rotated"). The occlusion does not depend
        on it.
    """

    radius: float = 0.5  # [1e-150, 1e150] eye/world units: radius R of the occlusion sphere
    slices: int = 4  # [1, ~] slices per pixel (half-circles about the view vector)
    steps: int = 8  # [1, ~] samples per side of each slice
    variant: str = "exact"  # one of VARIANTS: "exact" (the paper), "xegtao" (XeGTAO's choices)
    jitter: bool = True  # per-pixel slice rotation and first-step jitter (4x4 seeded tile)
    seed: int = 0  # [0, ~] the rotation/jitter tile
    max_radius_px: float | None = None  # (0, ~] clamp of the projected radius, or none
    layer: int = 0  # [0, layers) G-buffer layer evaluated (and sampled)
    # -- knobs, None = the variant's default (exact / xegtao)
    radius_multiplier: float | None = None  # (0, ~] R_eff = R * this (1 / 1.457)
    falloff_range: float | None = None  # [0, 1] of R_eff: linear fade of the horizon cosine
    #   to its low value over the outer range (0 / 0.615); 0: samples beyond R_eff ignored
    sample_distribution_power: float | None = None  # (0, 4] s_j = ((j + noise)/steps)^p (1 / 2)
    min_skip_px: float | None = None  # [0, ~] px added to every sample distance (0 / 1.3)
    normal_length_lerp: float | None = None  # [0, 1] |n_p| lerped toward 1 (0 / 0.05)
    final_value_power: float | None = None  # (0, ~] visibility raised to it (1 / 2.2)
    slice_angles: str | None = None  # "view": uniform in rotation about V / "screen": uniform
    #   screen angles ("view" / "screen")
    snap_samples: bool | None = None  # read pixel centres unmoved (False / True)
    step_noise: str | None = None  # "jitter": HBAO's first-step jitter / "r1": XeGTAO's R1
    #   sequence per step ("jitter" / "r1")
    centre_depth_scale: float | None = None  # (0, 1] P's depth scaled toward the eye (1 / 0.99999)
    small_radius_fade: bool | None = None  # XeGTAO's visibility fade under 10 px (False / True)
    min_visibility: float | None = None  # [0, 1] floor after the power (0 / 0.03)
    bent_frame: str | None = None  # the bent normal's slice tangent ("slice" / "rotated")

    def __post_init__(self):
        _check_gtao_args(self.radius, self.slices, self.steps, self.variant, self.jitter,
                         self.seed, self.max_radius_px, self.layer,
                         {k: getattr(self, k) for k in KNOBS})

    def resolved(self) -> GTAOParams:
        """These parameters with every ``None`` knob replaced by the variant's value."""
        d = VARIANT_DEFAULTS[self.variant]
        r = replace(self, **{k: d[k] if getattr(self, k) is None else getattr(self, k)
                             for k in KNOBS})
        if r.bent_frame == "rotated" and r.slice_angles != "screen":
            raise ValueError('bent_frame="rotated" (XeGTAO\'s) turns the screen direction of a '
                             'slice and needs slice_angles="screen", got slice_angles='
                             f"{r.slice_angles!r}")
        return r


def _check_gtao_args(radius, slices, steps, variant, jitter, seed, max_radius_px, layer, knobs):
    radius = check_radius(radius)
    slices = check_int(slices, "slices", minimum=1)
    steps = check_int(steps, "steps", minimum=1)
    if not isinstance(variant, str):
        raise ValueError(f"variant must be a string, one of {VARIANTS}; got {variant!r}")
    variant = check_choice(variant, "variant", VARIANTS)
    jitter = check_bool(jitter, "jitter")
    seed = check_int(seed, "seed", minimum=0)
    if max_radius_px is not None:
        max_radius_px = check_real(max_radius_px, "max_radius_px", positive=True)
    layer = check_int(layer, "layer", minimum=0)
    return (radius, slices, steps, variant, jitter, seed, max_radius_px, layer,
            _check_knobs(knobs))


class GTAOResult(NamedTuple):
    """What :func:`gtao` returns.

    Parameters
    ----------
    occlusion : (H, W) float32 or float64
        ``1 - visibility``; 0 at empty pixels.
    bent_normal : (H, W, 3) float32 or float64, or None
        Unit eye-space bent normals, zeros at empty pixels; None with
        ``gtao(..., bent_normal=False)``.
    """

    #: (H, W) occlusion, 1 - visibility; 0 at empty pixels.
    occlusion: np.ndarray
    #: (H, W, 3) unit eye-space bent normals; zeros at empty pixels. None when
    #: ``gtao(..., bent_normal=False)``.
    bent_normal: np.ndarray | None


#: Pixels per work chunk (measured fastest of 8192 to 65536 at 1024x1024 on `default`, 4 x 8:
#: 16384 and 32768 tie, 8192 is 12% and 65536 20% slower): its ``(2, CHUNK)`` float32 work
#: arrays stay near the cache. Every pixel is computed on its own, so results do not depend
#: on it (``tests/spec/test_gtao_spec.py``).
CHUNK = 16384



# ---------------------------------------------------------------------------- gtao
_P = GTAOParams  # the defaults below are the fields' defaults, written once (in GTAOParams)


def gtao(gbuffer: GBuffer, *, radius=_P.radius, slices=_P.slices, steps=_P.steps,
         variant=_P.variant, jitter=_P.jitter, seed=_P.seed, max_radius_px=_P.max_radius_px,
         layer=_P.layer, radius_multiplier=None, falloff_range=None,
         sample_distribution_power=None, min_skip_px=None, normal_length_lerp=None,
         final_value_power=None, slice_angles=None, snap_samples=None, step_noise=None,
         centre_depth_scale=None, small_radius_fade=None, min_visibility=None,
         bent_frame=None, pixels=None, bent_normal=True) -> GTAOResult:
    """Ground-truth ambient occlusion (GTAO) and bent normals of one G-buffer layer.

    Parameters
    ----------
    gbuffer : GBuffer
        Depth (positive linear eye depth, ``inf`` where empty) and geometric normals (eye
        space, facing the camera). A guard band, if any, is used as ordinary image.
    radius : float
        Eye-space radius ``R`` of the occlusion sphere, > 0.
    slices : int
        Slices per pixel, >= 1: planes through the view vector, uniformly spaced over a half
        turn, each sampled on both sides.
    steps : int
        Samples per side of each slice, >= 1.
    variant : {"exact", "xegtao"}
        ``"exact"``: Algorithm 1 of Jimenez et al. [1]_ with HBAO's sample reads (Notes).
        ``"xegtao"``: the defaults of the knobs below become XeGTAO's [2]_.
    jitter : bool
        Rotate the slices and jitter the steps per pixel (HBAO's seeded 4x4 tile).
    seed : int
        Seed of the tile, >= 0.
    max_radius_px : float, optional
        Clamp of the projected radius in pixels (``None``: none).
    layer : int
        The G-buffer layer evaluated; its depth is the height field that is sampled.
    radius_multiplier, falloff_range, sample_distribution_power, min_skip_px : float, optional
        XeGTAO's knobs; ``None``: the variant's value (:data:`VARIANT_DEFAULTS`; exact 1, 0,
        1, 0; xegtao 1.457, 0.615, 2, 1.3). Ranges in :class:`GTAOParams`.
    normal_length_lerp, final_value_power, centre_depth_scale, min_visibility : float, optional
        Exact 0, 1, 1, 0; xegtao 0.05, 2.2, 0.99999, 0.03.
    slice_angles : {"view", "screen"}, optional
        Slices uniform in rotation about the view vector (exact) or in screen angle (xegtao).
    snap_samples, small_radius_fade : bool, optional
        Exact False, False; xegtao True, True.
    bent_frame : {"slice", "rotated"}, optional
        The bent normal's slice tangent: exact ``"slice"``, xegtao ``"rotated"`` (XeGTAO's
        ``RotFromToMatrix``; needs screen slices).
    step_noise : {"jitter", "r1"}, optional
        Exact ``"jitter"`` (HBAO's jittered first step), xegtao ``"r1"``.
    pixels : (H, W) bool, optional
        Compute only these pixels (the others are 0); a pixel's value does not depend on
        which others are computed.
    bent_normal : bool
        Compute the bent normal (default). ``False``: occlusion only (the same occlusion, bit
        for bit; the bent-normal integrals and their normalisation are skipped) and
        ``bent_normal=None`` in the result.

    Returns
    -------
    GTAOResult
        ``occlusion`` : (H, W) float32 or float64 (the G-buffer's dtype), ``1 - visibility``,
        0 at empty pixels and where the projected radius is under one pixel;
        ``bent_normal`` : (H, W, 3), same dtype, unit eye-space vectors, zeros at empty
        pixels (the normal itself where nothing was sampled); None if ``bent_normal=False``.

    Notes
    -----
    **What it computes** (``variant="exact"``; the specification
    :func:`ssao_ref.spec.gtao.gtao_pixel` cites Algorithm 1 of [1]_ line by line). For a pixel
    ``P`` with view vector ``V = -P / |P|`` and normal ``N``, slice ``k`` is the plane through P
    spanned by ``V`` and a unit direction ``t_k`` perpendicular to ``V`` at the angle
    ``phi_k = pi k / slices + rotation`` *about V*. The plane holds the eye, so its screen
    image is a line through P's pixel; ``steps`` samples on each side of it at HBAO's screen
    distances ``(j + jitter) R_px / steps`` (``R_px = R f / z_P``) are read exactly as HBAO
    reads a sample (nearest pixel, moved to the exact point along P's tangent plane; ignored
    outside the image, on empty pixels, behind the eye and beyond the sphere, ``|S - P| >=
    R``). Each side's horizon is the sample of largest ``cos h = (S - P) . V / |S - P|``; with
    the projected normal's angle ``n = atan2(N . t, N . V)`` and length ``|n_p|``, the horizons
    clamped to ``n -+ pi/2`` and Eq. 10's closed-form inner integral
    ``a(h) = (-cos(2h - n) + cos n + 2 h sin n) / 4``, the visibility is
    ``(1/slices) sum_k |n_p| (a(h_-) + a(h_+))``, clipped to [0, 1]. Occlusion is
    ``1 - visibility``.

    **Bent normal**: ``normalize(integral over the unoccluded directions of w (N . w) dw)``.
    In slice coordinates ``w = cos(theta) V + sin(theta) t``, ``dw = |sin theta| dtheta dphi``,
    ``N . w = |n_p| cos(theta - n)``; each slice's integral over ``[h_-, h_+]`` is closed form
    (:func:`ssao_ref.spec.gtao.bent_integral`), and the slices' sum is normalized.

    **What it converges to.** As slices and steps grow (and jitter averages the pattern),
    ``1 - occlusion`` converges to Eq. 10: the cosine-weighted visibility
    ``(1/pi) int V(w) (N . w)^+ dw`` of a *horizon model*: in every slice, every direction
    below the highest sample within ``R`` (on the depth buffer, the layer sampled) is
    occluded, whatever lies behind that sample; samples beyond ``R`` are ignored. That is the
    reference's ``weighting="cosine", falloff="none"`` estimand with the radius rule "a
    horizon counts if the point that makes it lies within R"; it is neither the mesh
    (``target="mesh"``: a thin occluder occludes only its own directions, and a surface beyond
    R can still occlude the directions below a nearer horizon) nor the closed height field
    (which is solid behind silhouettes without the radius rule). With slices uniform in
    rotation about V an open plane is exactly open in the limit at every angle off the axis;
    with few slices the per-slice weights ``|n_p| (cos n + n sin n)`` average to 1 only up to
    their ``cos(2 slices phi)`` harmonic (4 slices: within 2.4e-5 at 35 degrees, 0.0067 at 70).

    **Deviations of** ``variant="xegtao"`` (XeGTAO 1.30 [2]_, ``XeGTAO_MainPass``; each a named
    function of :mod:`ssao_ref.spec.gtao`, each its own knob): the radius multiplied by 1.457;
    the falloff: a sample's horizon cosine lerped toward the side's low horizon
    ``cos(n +- pi/2)`` by ``saturate((R_eff - |S - P|) / (0.615 R_eff))``, the horizons
    starting at those low values; sample distances ``R_px ((j + noise)/steps)^2 + 1.3`` px with
    XeGTAO's R1 noise per step; samples snapped to the nearest pixel's centre; uniform screen
    angles (off axis not uniform about V: an open plane 35 degrees off the view axis is not
    open); P's depth scaled by 0.99999; ``|n_p|`` lerped toward 1 by 0.05; the fade
    ``saturate((10 - R_px) / 100) / 2`` added to the slices' sum; the visibility raised to 2.2
    and saturated (as XeGTAO's final denoise pass). *Left out:* XeGTAO's depth MIP chain
    (samples read the full-resolution depth), its thin-occluder compensation (0 by default),
    its ``fast_acos`` approximation (``acos`` to the dtype's accuracy instead), its edge-clamped sampler (HBAO's ignore
    rules instead: a sample outside the image or on an empty pixel is ignored), its spatial
    denoiser and temporal noise. XeGTAO computes in float16/float32; here the G-buffer's
    dtype (Precision).

    **Precision.** As HBAO: the work arrays have the G-buffer's dtype (float32 for a float32
    G-buffer, float64 for float64). Per-pixel constants are formed in float64 from the
    G-buffer's exact values and rounded once; per slice and per sample everything is in the
    working dtype; the mean over the slices and the bent normal's normalisation in float64.
    A float32 answer differs from the specification's by a per-pixel bound derived in
    ``tests/spec/test_gtao_spec.py`` (a running error analysis of this kernel's operations,
    with the decisions rounding can flip: a sample on a pixel border or on the sphere); about
    1e-5 on the built-in scenes. The flips are rare but not small, as in HBAO: a sample
    within float32 rounding of a pixel border may read the neighbouring pixel (at 1024 x 1024
    on ``default``, 4 x 8, 7 of the 1M pixels differ from the specification by more than 1e-4,
    the largest by 0.18, each within its bound). A float64 answer differs by float64
    rounding.

    **Implementation.** Pixels are processed in chunks of ``CHUNK`` pixels: contiguous runs in
    image order when every pixel of a run is sampled, else gathered over runs. The height
    field is stored as ``lam R_eff / z`` (inverse depth: HBAO's correction is affine in it; a
    power of two ``lam`` makes ``lam (g_S - |H / z_S|)`` the sample's mask without a
    multiplication), padded with NaN (empty and outside). The two sides of a slice share the
    index and correction arithmetic of a step (``rint`` is odd, so side ``-`` reads ``P -
    rint(o)`` and its residual is the negative of side ``+``'s). A sample's horizon cosine is
    ``e / |H / z_S|`` with ``e = (g_S - g_P) sqrt(m) / g_P -+ t eps / sqrt(m)`` and ``|H /
    z_S|^2 = e^2 + t^2 (s^2 - eps^2 / m)`` (``_kernel``'s notation, HBAO's): 12 operations per
    sample, about 15 more per step for both sides; an ignored sample becomes NaN or at most -1
    and ``fmax`` passes over it. No transcendental function runs per sample, and per slice
    only ``acos`` of the two horizons (float32: :func:`acos_float32`, branch-free Cephes, within
    ``3 u acos(c)`` and twice as fast as ``np.arccos``; float64: ``np.arccos``); a slice's
    bent-normal integrals are skipped with ``bent_normal=False``: ``n`` enters through ``|n_p| cos n = N.V``, ``|n_p| sin
    n = N.t``, the clamp is applied to the cosines (``c_+ >= -sin n``, ``c_- >= sin n``: the
    horizons start there), ``sin h = sqrt((1 - c)(1 + c))`` and ``cos(2h - n)`` is expanded;
    the slice's screen line, ``N . t`` and ``eps`` are linear in ``(cos phi, sin phi)`` with
    per-pixel coefficients. Time against HBAO 8 x 8: ``benchmarks/bench_gtao.py`` (4 x 8 at
    1024 x 1024 on ``default``, one thread, on the shared machine, over many runs: 1.23-1.35x
    HBAO's time with the bent normal, 1.15-1.25x occlusion only; a step of the four slices costs what a step of
    HBAO's eight directions costs, ``--split``; the rest is the per-slice work, 0.03-0.045 s a
    slice (the slice geometry, ``acos``, Eq. 10 and the bent-normal integrals; HBAO 0.003-0.017
    s a group of four directions), and the fixed rest, mostly the float64 per-pixel constants,
    0.08-0.09 s (HBAO 0.035-0.065 s); ranges over five runs of ``--split``).

    References
    ----------
    .. [1] J. Jimenez, X. Wu, A. Pesce, A. Jarabo. Practical real-time strategies for accurate
       indirect occlusion. SIGGRAPH 2016 Course: Physically Based Shading in Theory and
       Practice.
    .. [2] F. Strugar, S. McCalla. XeGTAO (Intel), https://github.com/GameTechDev/XeGTAO,
       ``Source/Rendering/Shaders/XeGTAO.hlsli`` (version 1.30).

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref import Camera, gbuffer_from_depth
    >>> from ssao_ref.methods.gtao import gtao
    >>> res = gtao(gbuffer_from_depth(np.full((48, 64), 3.0), Camera(64, 48)), slices=8)
    >>> float(abs(res.occlusion).max()) < 1e-6  # a plane facing the camera is open
    True
    >>> bool(np.allclose(res.bent_normal[24, 32], [0, 0, 1], atol=1e-3))  # bent normal ~ N
    True
    """
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    p = GTAOParams(radius=radius, slices=slices, steps=steps, variant=variant, jitter=jitter,
                   seed=seed, max_radius_px=max_radius_px, layer=layer,
                   radius_multiplier=radius_multiplier, falloff_range=falloff_range,
                   sample_distribution_power=sample_distribution_power, min_skip_px=min_skip_px,
                   normal_length_lerp=normal_length_lerp, final_value_power=final_value_power,
                   slice_angles=slice_angles, snap_samples=snap_samples, step_noise=step_noise,
                   centre_depth_scale=centre_depth_scale,
                   small_radius_fade=small_radius_fade, min_visibility=min_visibility,
                   bent_frame=bent_frame).resolved()
    want_bent = check_bool(bent_normal, "bent_normal")
    if p.layer >= gbuffer.layers:
        raise ValueError(f"layer must be < {gbuffer.layers} (the G-buffer's layers), got {p.layer}")
    if pixels is not None:
        pixels = np.asarray(pixels)
        if pixels.dtype != bool or pixels.shape != gbuffer.shape:
            raise ValueError(f"pixels must be a {gbuffer.shape} bool mask, got {pixels.dtype} "
                             f"{pixels.shape}")
    depth = as_float_array(gbuffer.depth[p.layer], "gbuffer.depth")  # float32 unless float64
    dtype = depth.dtype
    h, w = depth.shape
    occlusion = np.zeros((h, w), dtype=dtype)
    bent = np.zeros((h, w, 3), dtype=dtype) if want_bent else None
    depth = depth.astype(np.float64)
    normal = np.asarray(gbuffer.normal[p.layer])
    if normal.dtype not in (np.float32, np.float64):
        normal = normal.astype(np.float64)
    all_covered = np.isfinite(depth) & (depth > 0)
    covered = all_covered & pixels if pixels is not None else all_covered
    if not covered.any():
        return GTAOResult(occlusion, bent)
    check_unit_normals(normal, covered, f"gbuffer.normal[{p.layer}]")
    cam = gbuffer.camera
    R_eff = check_radius(p.radius * p.radius_multiplier, "radius x radius_multiplier")
    with np.errstate(divide="ignore", invalid="ignore"):
        z_P = depth * p.centre_depth_scale if p.centre_depth_scale != 1.0 else depth
        r_px = (R_eff * cam.focal_px) / z_P
    if p.max_radius_px is not None:
        np.minimum(r_px, p.max_radius_px, out=r_px)
    active = covered & (r_px >= 1.0)
    unsampled = covered & ~active
    if want_bent and unsampled.any():
        bent[unsampled] = normal[unsampled]  # nothing sampled: the open hemisphere
    if not active.any():
        return GTAOResult(occlusion, bent)

    # the height field lam R_eff / depth (divided in float64, rounded once to the working
    # dtype, scaled by the power of two lam: _mask_scale), padded with NaN: empty and outside
    reach = math.ceil(float(np.max(r_px, where=active, initial=0.0)) + p.min_skip_px) + 1
    pad = min(reach, max(h, w) + 1) + 1
    clip = float(pad - 1) if reach > pad - 1 else None
    wp = w + 2 * pad
    field = np.full((h + 2 * pad, wp), np.nan, dtype=dtype)
    with np.errstate(divide="ignore", over="ignore"):
        g_field = (R_eff / depth).astype(dtype)
    check_in_dtype(g_field, all_covered, gbuffer.depth[p.layer],
                   f"radius x radius_multiplier = {R_eff:g} over the depth",
                   "scale the scene, or give a float64 G-buffer")
    lam = _mask_scale(float(np.max(g_field, where=all_covered, initial=0.0)), dtype)
    g_field *= lam  # exact: a power of two, no overflow (_mask_scale)
    np.copyto(field[pad:pad + h, pad:pad + w], g_field, where=all_covered)
    field = field.ravel()

    tables = _pattern_tables(p, dtype)
    g = cam.guard_band
    dirs = cam.pixel_directions_eye(np.float64, writeable=False)
    u_of_x, v_of_y = dirs[0, :, 0], dirs[:, 0, 1]
    # int32 where the field allows (intp indices measured 3-4% slower in all: twice the memory
    # of the index arithmetic outweighs np.take's conversion of int32 indices)
    index_dtype = np.int32 if field.size < 2**31 else np.intp
    occ_flat = occlusion.reshape(-1)
    bent_flat = bent.reshape(-1, 3) if want_bent else None
    normal_flat, z_flat, r_flat = normal.reshape(-1, 3), z_P.ravel(), r_px.ravel()
    active_flat = active.ravel()
    ws = Workspace(min(CHUNK, int(np.count_nonzero(active_flat))), dtype)
    consts = dict(s=cam.pixel_size, R_eff=R_eff, lam=lam, wp=wp, pad=pad, clip=clip,
                  want_bent=want_bent)

    def compute(f):
        """The pixels of flat indices ``f`` (an array, or a slice of whole active pixels)."""
        fi = np.arange(f.start, f.stop) if isinstance(f, slice) else f
        y, x = np.divmod(fi, w)
        entry = ((y - g) & (TILE - 1)) * TILE + ((x - g) & (TILE - 1))  # (y - g) % TILE ...
        base = ((y + pad) * wp + (x + pad)).astype(index_dtype)
        occ, bn = _kernel(p, field, base, entry, u_of_x.take(x), v_of_y.take(y),
                          np.array(normal_flat[f].T, np.float64, order="C"), z_flat[f], r_flat[f], tables, ws,
                          **consts)
        occ_flat[f] = occ
        if want_bent:
            bent_flat[f] = bn

    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        # contiguous runs of CHUNK pixels in image order; a run that is not wholly active
        # gives its active pixels to chunks gathered over runs (every pixel is computed on
        # its own: the grouping changes no bit)
        pending, n_pending = [], 0
        for c0 in range(0, h * w, CHUNK):
            run = active_flat[c0:c0 + CHUNK]
            if len(run) == CHUNK and run.all():
                compute(slice(c0, c0 + CHUNK))
                continue
            some = np.flatnonzero(run)
            if len(some):
                pending.append(some + c0)
                n_pending += len(some)
            while n_pending >= CHUNK:
                together = np.concatenate(pending)
                compute(together[:CHUNK])
                pending, n_pending = [together[CHUNK:]], n_pending - CHUNK
        if n_pending:
            compute(np.concatenate(pending))
    return GTAOResult(occlusion, bent)


def _pattern_tables(p: GTAOParams, dtype) -> dict:
    """Per tile entry (16), computed in float64 with Python's ``math`` exactly as the
    specification computes them and rounded once to the working ``dtype``: ``cos phi_k,
    sin phi_k`` (slices, 16) and the step factors ``a`` (slices, steps, 16): the sample
    distance is ``a * (R_px / steps)`` (HBAO's rule; also ``a^2``) or ``R_px * (a + min_skip_px /
    R_px)`` (the general rule, ``a`` then kept in float64 and the distance rounded once)."""
    rot, jit = rotation_tile(2 * p.slices, jitter=p.jitter, seed=p.seed)
    rot, jit = rot.ravel().tolist(), jit.ravel().tolist()
    phi = [[math.pi * k / p.slices + r for r in rot] for k in range(p.slices)]
    hbao_rule = p.sample_distribution_power == 1.0 and p.min_skip_px == 0.0

    def noise(e, k, j):
        if p.step_noise == "jitter":
            return jit[e]
        v = jit[e] + (k + j * p.steps) * GOLDEN
        return v - math.floor(v)

    def factor(e, k, j):
        if hbao_rule:  # sample_distance(j + 1, noise, step): (k - 1 + jitter) step
            return (j + 1 - 1) + noise(e, k, j)
        return ((j + noise(e, k, j)) / p.steps) ** p.sample_distribution_power

    a = np.array([[[factor(e, k, j) for e in range(TILE * TILE)] for j in range(p.steps)]
                  for k in range(p.slices)])
    return dict(
        cos=np.array([[math.cos(v) for v in row] for row in phi]).astype(dtype),
        sin=np.array([[math.sin(v) for v in row] for row in phi]).astype(dtype),
        a=a, a_d=a.astype(dtype), jit=np.array([jit[e] for e in range(TILE * TILE)]).astype(dtype),
        hbao_rule=hbao_rule, a_is_j_plus_jitter=hbao_rule and p.step_noise == "jitter")


#: The minimax coefficients of Cephes' ``asinf`` (S. L. Moshier): ``asin(x) = x + x z (((( P0 z + P1) z
#: + P2) z + P3) z + P4)``, ``z = x^2``, for ``|x| <= 1/2``.
_ASIN_P = tuple(np.float32(c) for c in (4.2163199048e-2, 2.4181311049e-2, 4.5470025998e-2,
                                         7.4953002686e-2, 1.6666752422e-1))

#: The bound of :func:`acos_float32`: ``|acos_float32(c) - acos(c)| <= ACOS_FLOAT32_ERROR *
#: 2**-24 * acos(c)`` for every float32 ``c`` in [-1, 1] (measured over all of them:
#: ``benchmarks/bench_gtao.py --acos``: largest 2.41, at c = -0.50088; rounded up).
ACOS_FLOAT32_ERROR = 3.0


def acos_float32(c: np.ndarray, *, out: np.ndarray | None = None, work=None) -> np.ndarray:
    """``arccos`` of a float32 array in [-1, 1], branch-free, without a masked operation.

    Parameters
    ----------
    c : float32 array
        Values in [-1, 1] (outside: undefined; NaN gives NaN).
    out : float32 array, optional
        The result, the shape of ``c`` (not ``c`` itself).
    work : tuple of 4 float32 arrays, optional
        Work arrays of ``c``'s shape (allocated if ``None``).

    Returns
    -------
    float32 array
        ``acos(c)`` in [0, pi], within ``ACOS_FLOAT32_ERROR * 2**-24 * acos(c)``.

    Notes
    -----
    Cephes' ``acosf`` [1]_ without its branches: with ``a = |c|``, ``z = min(a^2, (1 - a) /
    2)`` and ``x = min(a, sqrt((1 - a) / 2))`` (both pick ``a^2, a`` for ``a <= 1/2`` and ``(1 -
    a) / 2`` and its root above, exactly), ``r = asin(x)`` by the minimax polynomial of
    ``asinf``; then ``acos(c) = pi/2 - sign(c) r`` for ``a <= 1/2`` and ``2 sign(c) r + (pi if
    c < 0)`` above (``acos(a) = 2 asin(sqrt((1 - a) / 2))``). The two candidates are multiplied
    by ``1 - k`` and ``k`` (``k = [a > 1/2]``, exact products) and added (one is zero: exact).
    About 2x faster than ``np.arccos`` on float32 (which has no SIMD loop on most CPUs); its
    error bound is measured over every float32 in [-1, 1] (:data:`ACOS_FLOAT32_ERROR`).

    References
    ----------
    .. [1] S. L. Moshier. Cephes Math Library, ``asinf.c`` and ``acosf.c`` (single precision).

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref.methods.gtao import acos_float32
    >>> c = np.array([1.0, 0.5, 0.0, -0.5, -1.0], np.float32)
    >>> bool(np.allclose(acos_float32(c), np.arccos(c.astype(np.float64)), rtol=2e-7, atol=0))
    True
    """
    c = np.asarray(c)
    if c.dtype != np.float32:
        raise TypeError(f"c must be a float32 array, got {c.dtype}")
    if out is None:
        out = np.empty_like(c)
    w1, w2, w3, w4 = work if work is not None else (np.empty_like(c) for _ in range(4))
    p0, p1, p2, p3, p4 = _ASIN_P
    a = np.abs(c, out=w1)
    np.subtract(1.0, a, out=w2)
    np.multiply(w2, 0.5, out=w2)  # (1 - a) / 2: exact for a >= 1/4 (Sterbenz)
    np.sqrt(w2, out=w3)
    np.minimum(a, w3, out=w3)  # x
    np.greater(a, 0.5, out=w4)  # k (0 or 1)
    np.multiply(a, a, out=w1)
    np.minimum(w1, w2, out=w1)  # z
    np.multiply(w1, p0, out=w2)
    for q in (p1, p2, p3):
        np.add(w2, q, out=w2)
        np.multiply(w2, w1, out=w2)
    np.add(w2, p4, out=w2)
    np.multiply(w2, w1, out=w2)
    np.multiply(w2, w3, out=w2)
    np.add(w2, w3, out=w3)  # r = asin(x)
    np.less(c, 0.0, out=w1)  # [c < 0] (0 or 1)
    np.add(w1, w1, out=w2)
    np.subtract(1.0, w2, out=w2)  # sign(c) (+-1; +1 at 0, where r = 0)
    np.multiply(w3, w2, out=w3)  # sign(c) r
    np.subtract(np.float32(math.pi / 2), w3, out=out)
    np.multiply(out, np.subtract(1.0, w4, out=w2), out=out)  # (1 - k) (pi/2 - sign(c) r)
    np.multiply(w1, np.float32(math.pi), out=w1)
    np.add(w3, w3, out=w3)
    np.add(w3, w1, out=w3)
    np.multiply(w3, w4, out=w3)  # k (2 sign(c) r + (pi if c < 0))
    np.add(out, w3, out=out)
    return out


def _mask_scale(g_max: float, dtype) -> float:
    """The power of two ``lam`` the height field is scaled by, so that ``lam (g_S - |H / z_S|)``
    is the sample's mask (``_kernel``): the largest with
    ``lam g_max <= 2**60`` (float32; ``2**500`` for float64). A counted sample has ``|H / z_S|
    < g_S <= g_max``, so its scaled ``e`` and ``|H / z_S|`` stay below ``2**60`` and their
    squares finite (an overflow to ``inf`` elsewhere only ignores a sample already outside)."""
    top = 60 if np.dtype(dtype) == np.float32 else 500
    if not g_max > 0.0 or not math.isfinite(g_max):
        return 1.0
    return 2.0 ** (top - math.ceil(math.log2(g_max)))


def _kernel(p: GTAOParams, field, base, entry, u, v, normal, z_P, r_px, tables, ws, *, s,
            R_eff, lam, wp, pad, clip, want_bent=True):
    """GTAO of ``n`` pixels: their occlusion ``(n,)`` and bent normal ``(n, 3)`` (float64; None
    unless ``want_bent``).

    Per pixel (float64 inputs): ``base`` its flat index in ``field`` (``g = R_eff / depth`` in
    the working dtype ``ws.dtype``, the G-buffer's), ``entry`` its tile entry, ``(u, v, -1) =
    dir_P`` its eye ray, ``normal`` ``(3, n)`` (float64), ``z_P`` its (pulled) depth, ``r_px`` its
    projected radius; ``field`` holds ``lam g`` (:func:`_mask_scale`), and so do ``g_P``, the
    correction, ``e`` and ``|H / z_S|`` here (ratios are unchanged). Per-pixel constants are formed in float64 and rounded once to the
    working dtype; per slice and per sample everything is in the working dtype; the mean over
    slices and the bent normal's normalisation in float64.

    Notation (HBAO's ``_exact_kernel``): ``m = |dir_P|^2``, ``g_P = R_eff / z_P``, a sample at
    screen distance ``t`` along ``d`` with (moved) inverse depth ``g_S``, ``sigma = g_S / g_P -
    1``, ``D = s (d_x, -d_y, 0)``, ``eps = D . dir_P``. Then ``H = S - P = z_S (t D - sigma
    dir_P)``, ``H . V / z_S = sqrt(m) sigma - t eps / sqrt(m) =: e`` and ``|H / z_S|^2 = e^2 +
    t^2 (s^2 - eps^2 / m)``, so ``cos h = e / |H / z_S|`` and ``|S - P| < R_eff`` is
    ``|H / z_S| < g_S``. A snapped sample (XeGTAO) is the same with ``t D`` replaced by ``s
    (o_x, -o_y, 0)``, ``o`` its whole-pixel offset. Side ``-`` reads ``P - rint(o)`` with the
    opposite residual (``rint`` is odd): ``t eps`` and the correction change sign.

    *The mask.* A sample's cosine is replaced by ``minimum(cos h, lam (g_S - |H / z_S|))``: itself
    where ``|S - P| < R_eff`` (there ``lam (g_S - |H / z_S|) = lam g_S (1 - r) >= 1`` unless
    ``1 - r < 1 / (lam g_S)``, at most ``2**-60 g_max / g_S``), at most ``-1`` (below every
    horizon: ignored) beyond the sphere or behind the eye (``g_S <= 0``: then ``g_S - |H / z_S|
    < 0``) unless ``r - 1 < 1 / (lam g_S)``, and NaN (``fmax`` passes over it) where the pixel
    is empty or outside, and at P itself (a snapped sample within half a pixel of P: ``cos h =
    0 / 0``, the specification's ``at_centre``), which ``minimum``, unlike ``fmin``, keeps NaN.
    """
    dt = ws.dtype
    fdt = np.dtype(dt).type
    n = len(base)
    snap, falloff, view = p.snap_samples, p.falloff_range, p.slice_angles == "view"
    hbao_rule = tables["hbao_rule"]
    # -- per pixel, float64, then rounded once
    N0, N1, N2 = normal  # contiguous rows
    m = (u * u + v * v) + 1.0
    sm = np.sqrt(m)
    V0, V1, V2 = -u / sm, -v / sm, 1.0 / sm  # line 3: V = -dir_P / |dir_P|
    nv = N0 * V0 + N1 * V1 + N2 * V2
    # P's tangent plane (HBAO's edge_on_clamp) and the screen gradient of g on it:
    # g += R_eff s (N_x r_x - N_y r_y) / N_plane . P for the residual r (px, y down)
    nu = N0 * u + N1 * v
    limit = -EDGE_ON * sm
    NpP = z_P * np.minimum(nu - N2, limit)  # N_plane . P: N . dir_P, at most -EDGE_ON sqrt(m)
    g_P64 = R_eff / z_P

    def row(name, values):
        out = ws.array(name, 1, n)
        out[0] = values
        return out

    # lam g_P, rounded as the field (P's own pixel reads g_P); lam sqrt(m) sigma = (g_S - g_P)
    # kP (lam g); lam times the gradient
    g_P = row("g_P", g_P64.astype(dt) * fdt(lam))
    kP = row("kP", sm / g_P64)
    G = ws.array("G", 2, n)
    G[0], G[1] = ((R_eff * s) * N0) / NpP * lam, -((R_eff * s) * N1) / NpP * lam
    lam2 = lam * lam
    step64 = r_px / p.steps
    su, sv = (s * u).astype(dt), (s * v).astype(dt)
    inv_sm = (lam / sm).astype(dt)  # lam / sqrt(m)
    nv_d, nv2 = nv.astype(dt), (nv * nv).astype(dt)
    if not view:  # (the screen slices)
        N0d, N1d, N2d = N0.astype(dt), N1.astype(dt), N2.astype(dt)
    Vd = (V0.astype(dt), V1.astype(dt), V2.astype(dt)) if want_bent or not view else None
    rotated = want_bent and p.bent_frame == "rotated"
    if rotated:  # 1 / (1 + V_z), V_z = 1 / sqrt(m) > 0
        inv_1pV2 = (1.0 / (1.0 + V2)).astype(dt)
    if view:  # e1 = normalize(X - (X . V) V) = (1 - V_x^2, -V_x V_y, -V_x V_z) / l with
        # l = sqrt(1 - V_x^2) (|V| = 1), and e2 = e1 x V = (0, -V_z, V_y) / l
        length = np.sqrt(1.0 - V0 * V0)
        E1_64 = (length, -V0 * V1 / length, -V0 * V2 / length)
        E2_64 = (None, -V2 / length, V1 / length)
        if want_bent:  # (the bent normal's frame)
            E1 = tuple(c.astype(dt) for c in E1_64)
            E2 = (None, E2_64[1].astype(dt), E2_64[2].astype(dt))
        # t = cos phi e1 + sin phi e2 projects to the screen direction (t_x + u t_z, -(t_y +
        # v t_z)) = (cos phi - sin phi u v / sqrt(m), sin phi (1 + v^2) / sqrt(m)) / l; its
        # N . t = cos phi (N . e1) + sin phi (N . e2), and lam eps / sqrt(m) of the unnormalized
        # direction cos phi lam s u / sqrt(m) - sin phi lam s v
        b_uv, d_vv = (-(u * v) / sm).astype(dt), ((1.0 + v * v) / sm).astype(dt)
        ne1 = (N0 * E1_64[0] + N1 * E1_64[1] + N2 * E1_64[2]).astype(dt)
        ne2 = (N1 * E2_64[1] + N2 * E2_64[2]).astype(dt)
        ep1, ep2 = ((lam * s) * u / sm).astype(dt), (-(lam * s) * v).astype(dt)
    if hbao_rule:
        step_d = step64.astype(dt)
        step2_s2 = ((step64 * step64) * (s * s) * lam2).astype(dt)  # lam^2 step^2 s^2
        jit = tables["jit"].take(entry)  # a = j + jitter
    else:
        skip = p.min_skip_px / r_px
    s2 = fdt(s * s * lam2)  # lam^2 s^2

    # -- work arrays
    offt = ws.array("offt", 3, n)  # the step's offsets (x, y) and t eps / sqrt(m)
    off, tv = offt[:2], offt[2]
    pix = ws.array("pix", 2, n)
    pix_i = ws.array("pix_i", 2, n, base.dtype)
    flat_f = ws.array("flat_f", 1, n)[0]
    # |o| <= pad - 1 (the clip, or the reach), so |o_y wp + o_x| < pad (wp + 1): whole numbers
    # that the dtype holds exactly below 2**24 (float32) or 2**53
    float_index = pad * (wp + 1) < 2.0 ** (24 if np.dtype(dt) == np.float32 else 53)
    flat = ws.array("flat", 1, n, base.dtype)[0]
    idx = ws.array("idx", 2, n, base.dtype)
    res = ws.array("res", 2, n)  # the residual, then its products with G
    corr, ck, t2K, a, tmp = (ws.array(k, 1, n)[0] for k in ("corr", "ck", "t2K", "a", "tmp"))
    gv, gS, e, hh = (ws.array(k, 2, n) for k in ("gv", "gS", "e", "hh"))
    hc, low = ws.array("hc", 2, n), ws.array("low", 2, n)
    step_vec = ws.array("step_vec", 3, n)  # (step d_x, step d_y, step eps / sqrt(m))
    K2 = ws.array("K2", 1, n)[0]  # s^2 - eps^2 / m, or step^2 times it
    if falloff > 0.0:
        fw = ws.array("fw", 2, n)
    # after a slice's steps, the steps' work arrays serve its Eq. 10 and bent normal
    x_w, w_w, bv_w = corr, ck, t2K
    acos_work = (gS, e, hh, pix)
    vis_sum, bV_sum = np.zeros(n, dt), np.zeros(n, dt)
    bt_sum = [np.zeros(n, dt) for _ in range(2 if view else 3)]
    for k in range(p.slices):
        c, sn = tables["cos"][k].take(entry), tables["sin"][k].take(entry)
        if view:  # lines 6-9: t about V (docstring above), its screen line (unnormalized)
            dxr = c + sn * b_uv
            dyr = sn * d_vv
            inv_len = 1.0 / np.sqrt(dxr * dxr + dyr * dyr)
            nt = c * ne1 + sn * ne2
            tvr = c * ep1 + sn * ep2
        else:  # deviation (XeGTAO): uniform screen angles
            wv = c * Vd[0] + sn * Vd[1]
            t0, t1, t2 = c - wv * Vd[0], sn - wv * Vd[1], -(wv * Vd[2])
            inv_t = 1.0 / np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            t0, t1, t2 = t0 * inv_t, t1 * inv_t, t2 * inv_t
            dxr, dyr, inv_len = c, -sn, None
            nt = N0d * t0 + N1d * t1 + N2d * t2
            tvr = (su * dxr - sv * dyr) * inv_sm  # lam eps / sqrt(m)
        # lines 10-13: |n_p|, and the cosine and sine of its angle n = atan2(N . t, N . V)
        n_p = np.sqrt(nv2 + nt * nt)
        sin_n = nt / n_p
        np.minimum(sin_n, 1.0, out=sin_n)
        np.maximum(sin_n, -1.0, out=sin_n)
        # the low horizons cos(n +- pi/2) = (-sin n, sin n) of the sides (+, -); lines 14-15:
        # the horizons start at -1, or (falloff) at the low horizons; as lines 24-25 clamp
        # them to the low horizons (below), both start at the low horizons (max is exact)
        np.negative(sin_n, out=low[0])
        low[1] = sin_n
        hc[...] = low
        if hbao_rule:  # (step d_x, step d_y, lam step eps / sqrt(m)), d normalized
            si = step_d * inv_len if inv_len is not None else step_d
            np.multiply(si, dxr, out=step_vec[0])
            np.multiply(si, dyr, out=step_vec[1])
            np.multiply(si, tvr, out=step_vec[2])
            np.multiply(step_vec[2], step_vec[2], out=K2)  # lam^2 step^2 (s^2 - eps^2 / m)
            np.subtract(step2_s2, K2, out=K2)
        else:
            if inv_len is not None:
                dx, dy, tv_unit = dxr * inv_len, dyr * inv_len, tvr * inv_len
            else:
                dx, dy, tv_unit = dxr, dyr, tvr
            np.multiply(tv_unit, tv_unit, out=K2)  # lam^2 (s^2 - eps^2 / m)
            np.subtract(s2, K2, out=K2)
        for j in range(p.steps):
            # the sample distance t and the offsets t d, t eps / sqrt(m)
            if hbao_rule:  # t = a step, a = j + jitter (or the table's a: R1 noise)
                if tables["a_is_j_plus_jitter"]:
                    np.add(jit, fdt(j), out=a)
                else:
                    tables["a_d"][k, j].take(entry, out=a)
                np.multiply(step_vec, a, out=offt)
                if not snap:
                    np.multiply(K2, a, out=t2K)
                    np.multiply(t2K, a, out=t2K)
            else:
                t = (r_px * (tables["a"][k, j].take(entry) + skip)).astype(dt)
                np.multiply(t, dx, out=off[0])
                np.multiply(t, dy, out=off[1])
                np.multiply(t, tv_unit, out=tv)
                if not snap:
                    np.multiply(t, t, out=t2K)
                    np.multiply(t2K, K2, out=t2K)
            np.rint(off, out=pix)
            if clip is not None:
                np.minimum(pix, clip, out=pix)
                np.maximum(pix, -clip, out=pix)
            if float_index:  # o_y wp + o_x, exact in the dtype
                np.multiply(pix[1], wp, out=flat_f)
                np.add(flat_f, pix[0], out=flat_f)
                np.copyto(flat, flat_f, casting="unsafe")
            else:
                np.copyto(pix_i, pix, casting="unsafe")
                np.multiply(pix_i[1], wp, out=flat)
                np.add(flat, pix_i[0], out=flat)
            np.add(base, flat, out=idx[0])
            np.subtract(base, flat, out=idx[1])
            if snap:  # deviation (XeGTAO): the pixel centre's point; t D -> s (o_x, -o_y, 0)
                np.multiply(pix[0], su, out=tv)
                np.multiply(pix[1], sv, out=tmp)
                np.subtract(tv, tmp, out=tv)
                np.multiply(tv, inv_sm, out=tv)  # lam s (o_x u - o_y v) / sqrt(m)
                np.multiply(pix, pix, out=res)
                np.add(res[0], res[1], out=t2K)
                np.multiply(t2K, s2, out=t2K)
                np.multiply(tv, tv, out=tmp)
                np.subtract(t2K, tmp, out=t2K)  # lam^2 (s^2 |o|^2 - (s o . dir_P)^2 / m)
                np.negative(tv, out=ck)
            else:  # HBAO's read: g moved to the exact point along P's tangent plane
                np.subtract(off, pix, out=res)
                np.multiply(res, G, out=res)
                np.add(res[0], res[1], out=corr)
                np.multiply(corr, kP[0], out=ck)
                np.subtract(ck, tv, out=ck)  # corr kP - t eps / sqrt(m) (lam)
            np.take(field, idx, out=gv, mode="wrap")
            if snap:
                np.copyto(gS, gv)
            else:  # the moved g_S (side -: the residual is opposite)
                np.add(gv[0], corr, out=gS[0])
                np.subtract(gv[1], corr, out=gS[1])
            np.subtract(gv, g_P, out=gv)  # g_read - g_P (exact for nearby depths)
            np.multiply(gv, kP, out=gv)
            # e = (S - P) . V / z_S = (g_S - g_P) kP - t eps / sqrt(m), the correction in kP
            np.add(gv[0], ck, out=e[0])
            np.subtract(gv[1], ck, out=e[1])
            np.multiply(e, e, out=hh)
            np.add(hh, t2K, out=hh)
            np.sqrt(hh, out=hh)  # |H / z_S|
            np.divide(e, hh, out=e)  # lines 19-21: cos h = (S - P) . V / |S - P|
            if falloff > 0.0:  # deviation (XeGTAO): the cosine lerped toward the low horizon
                np.divide(hh, gS, out=fw)  # r = |S - P| / R_eff
                np.multiply(fw, fdt(-1.0 / falloff), out=fw)
                np.add(fw, fdt(1.0 / falloff), out=fw)  # (1 - r) / falloff_range
                np.minimum(fw, 1.0, out=fw)
                np.maximum(fw, 0.0, out=fw)
            # the mask (docstring): ignored samples become NaN or at most -1 (minimum keeps the
            # NaN of a sample at P itself: 0 / 0)
            np.subtract(gS, hh, out=gS)
            np.minimum(e, gS, out=e)
            if falloff > 0.0:
                np.subtract(e, low, out=e)
                np.multiply(e, fw, out=e)
                np.add(e, low, out=e)
            np.fmax(hc, e, out=hc)  # line 22
        # lines 24-25, in cosines: h_+ <= n + pi/2 is c_+ >= cos(n + pi/2) = -sin n, and
        # h_- >= n - pi/2 is c_- >= sin n; and <= 1 against rounding
        np.minimum(hc, 1.0, out=hc)  # (fmax with low: the start)
        # line 23: h_+ = acos(c_+) = H[0], h_- = -acos(c_-) = -H[1]; sin h_+ = S[0], sin h_- =
        # -S[1] with S = sqrt((1 - c)(1 + c)) (accurate near c = +-1)
        if dt == np.float32:  # (the bound: acos_float32)
            H = acos_float32(hc, out=gv, work=acos_work)
        else:
            H = np.arccos(hc, out=gv)
        q = np.subtract(1.0, hc, out=gS)
        np.multiply(q, np.add(hc, 1.0, out=e), out=q)  # S^2
        S = np.sqrt(q, out=hh)
        # line 26, both sides: a(h_-) + a(h_+) = A / 2 with (Eq. 10 expanded, cos(2h - n) =
        # (2c^2 - 1) cos n + 2 s c sin n) A = cos n (S_+^2 + S_-^2) - sin n (S_+ c_+ - S_- c_-
        # - H_+ + H_-)
        Sc = np.multiply(S, hc, out=e)
        X = np.subtract(Sc[0], Sc[1], out=x_w)
        np.subtract(X, np.subtract(H[0], H[1], out=tmp), out=X)
        # the slice's weight |n_p| times cos n and sin n: N . V and N . t (lerp 0)
        if p.normal_length_lerp == 0.0:
            wc, wsn = nv_d, nt
        else:
            weight = n_p + fdt(p.normal_length_lerp) * (1.0 - n_p)
            wc, wsn = weight * (nv_d / n_p), weight * sin_n
        wA = np.add(q[0], q[1], out=w_w)  # wc (S_+^2 + S_-^2) - wsn X
        np.multiply(wc, wA, out=wA)
        np.subtract(wA, np.multiply(wsn, X, out=tmp), out=wA)
        vis_sum += wA
        if not want_bent:
            continue
        # the bent-normal integral, times 3: b_V = cos n (2 - C3) + sin n S3, b_t = cos n S3 +
        # sin n (C3 - 3 C1 + 4), C3 = c_+^3 + c_-^3, S3 = S_+^3 - S_-^3, C1 = c_+ + c_-
        s3 = np.multiply(S, q, out=gS)
        S3 = np.subtract(s3[0], s3[1], out=x_w)
        c3 = np.multiply(hc, hc, out=e)
        np.multiply(c3, hc, out=c3)
        C3 = np.add(c3[0], c3[1], out=w_w)
        C1 = np.add(hc[0], hc[1], out=tmp)
        bV = np.subtract(2.0, C3, out=bv_w)  # wc (2 - C3) + wsn S3
        np.multiply(wc, bV, out=bV)
        np.add(bV, np.multiply(wsn, S3, out=c3[0]), out=bV)
        bV_sum += bV
        wt = np.multiply(C1, 3.0, out=C1)  # wc S3 + wsn ((C3 - 3 C1) + 4)
        np.subtract(C3, wt, out=wt)
        np.add(wt, 4.0, out=wt)
        np.multiply(wsn, wt, out=wt)
        np.add(np.multiply(wc, S3, out=c3[0]), wt, out=wt)
        if view:  # t = cos phi e1 + sin phi e2
            bt_sum[0] += np.multiply(wt, c, out=c3[0])
            bt_sum[1] += np.multiply(wt, sn, out=c3[0])
        elif rotated:  # (XeGTAO's frame: w turned from the view axis onto V)
            kr = wv * inv_1pV2
            bt_sum[0] += np.multiply(wt, c - Vd[0] * kr, out=c3[0])
            bt_sum[1] += np.multiply(wt, sn - Vd[1] * kr, out=c3[0])
            bt_sum[2] -= np.multiply(wt, wv, out=c3[0])
        else:
            bt_sum[0] += np.multiply(wt, t0, out=c3[0])
            bt_sum[1] += np.multiply(wt, t1, out=c3[0])
            bt_sum[2] += np.multiply(wt, t2, out=c3[0])
    fade = np.clip((10.0 - r_px) / 100.0, 0.0, 1.0) * 0.5 if p.small_radius_fade else 0.0
    mean = (fade + 0.5 * vis_sum.astype(np.float64)) / p.slices  # line 27
    if p.final_value_power != 1.0:
        mean = np.maximum(mean, 0.0) ** p.final_value_power
    vis = np.minimum(np.maximum(mean, p.min_visibility), 1.0)  # (the floor, then <= 1)
    if not want_bent:
        return 1.0 - vis, None
    bent = np.empty((3, n))  # the components in the dtype, then normalized in float64
    for i in range(3):
        if view:
            b = Vd[i] * bV_sum
            b += E1[i] * bt_sum[0]
            if i:  # e2_x = 0
                b += E2[i] * bt_sum[1]
        else:
            b = Vd[i] * bV_sum
            b += bt_sum[i]
        bent[i] = b
    length = np.sqrt(bent[0] * bent[0] + bent[1] * bent[1] + bent[2] * bent[2])
    good = length > 0.0
    bent /= length
    if not good.all():
        bent[:, ~good] = normal[:, ~good]
    return 1.0 - vis, bent.T
