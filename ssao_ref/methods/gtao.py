"""Ground-truth ambient occlusion (GTAO) with bent normals, vectorized: Jimenez et al. 2016
exactly (``variant="exact"``) or as Intel's XeGTAO ships it (``variant="xegtao"``).

The definition is the specification :func:`ssao_ref.spec.gtao.gtao_pixel`: one pixel in the
paper's names (Algorithm 1 of Jimenez, Wu, Pesce & Jarabo 2016 [1]_, line by line), each
deviation a named function. This module is its schedule, for speed (chunks of pixels, work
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
    check_int,
    check_real,
    count_and_first,
)
from ..raster.gbuffer import GBuffer
from .hbao import EDGE_ON, TILE, rotation_tile

__all__ = ["gtao", "GTAOParams", "GTAOResult", "VARIANTS", "VARIANT_DEFAULTS", "KNOBS",
           "GOLDEN"]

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
                  centre_depth_scale=1.0, small_radius_fade=False),
    "xegtao": dict(radius_multiplier=1.457, falloff_range=0.615, sample_distribution_power=2.0,
                   min_skip_px=1.3, normal_length_lerp=0.05, final_value_power=2.2,
                   slice_angles="screen", snap_samples=True, step_noise="r1",
                   centre_depth_scale=0.99999, small_radius_fade=True),
}

#: The names of the knobs (the keys of each :data:`VARIANT_DEFAULTS` entry).
KNOBS = tuple(VARIANT_DEFAULTS["exact"])

#: The values of the ``slice_angles`` and ``step_noise`` knobs.
SLICE_ANGLES = ("view", "screen")
STEP_NOISES = ("jitter", "r1")

#: XeGTAO's R1 sequence step, ``(sqrt(5) - 1) / 2`` (``0.6180339887498948482`` there).
GOLDEN = 0.6180339887498948482


# ---------------------------------------------------------------------------- parameters
def _check_knobs(k: dict) -> dict:
    """The knobs checked (None stays None)."""
    out = dict(k)
    for name in ("radius_multiplier", "sample_distribution_power", "final_value_power"):
        if k[name] is not None:
            out[name] = check_real(k[name], name, positive=True)
    for name in ("falloff_range", "normal_length_lerp"):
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
    for name, choices in (("slice_angles", SLICE_ANGLES), ("step_noise", STEP_NOISES)):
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
    (:data:`VARIANT_DEFAULTS`; :meth:`resolved` fills them in).
    """

    radius: float = 0.5  # (0, inf) eye/world units: radius R of the occlusion sphere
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
    sample_distribution_power: float | None = None  # (0, ~] s_j = ((j + noise)/steps)^p (1 / 2)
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

    def __post_init__(self):
        _check_gtao_args(self.radius, self.slices, self.steps, self.variant, self.jitter,
                         self.seed, self.max_radius_px, self.layer,
                         {k: getattr(self, k) for k in KNOBS})

    def resolved(self) -> GTAOParams:
        """These parameters with every ``None`` knob replaced by the variant's value."""
        d = VARIANT_DEFAULTS[self.variant]
        return replace(self, **{k: d[k] if getattr(self, k) is None else getattr(self, k)
                                for k in KNOBS})


def _check_gtao_args(radius, slices, steps, variant, jitter, seed, max_radius_px, layer, knobs):
    radius = check_real(radius, "radius", positive=True)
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
    """What :func:`gtao` returns."""

    #: (H, W) occlusion, 1 - visibility; 0 at empty pixels.
    occlusion: np.ndarray
    #: (H, W, 3) unit eye-space bent normals; zeros at empty pixels.
    bent_normal: np.ndarray


#: Pixels per work chunk (measured fastest of 1024 to 16384 at 512x512 on `default`): its work
#: rows stay near the cache. Every pixel is computed on its own, so results do not depend on it.
CHUNK = 8192

#: ``R_eff / z_P`` from which a chunk checks its samples for lying behind the eye: only a
#: sphere that holds the eye (``R_eff > z_P``) can hold such a sample inside it (beyond that
#: its distance exceeds ``z_P > R_eff`` and it is ignored as outside the sphere anyway).
_EYE_IN_SPHERE = 0.5


# ---------------------------------------------------------------------------- gtao
_P = GTAOParams  # the defaults below are the fields' defaults, written once (in GTAOParams)


def gtao(gbuffer: GBuffer, *, radius=_P.radius, slices=_P.slices, steps=_P.steps,
         variant=_P.variant, jitter=_P.jitter, seed=_P.seed, max_radius_px=_P.max_radius_px,
         layer=_P.layer, radius_multiplier=None, falloff_range=None,
         sample_distribution_power=None, min_skip_px=None, normal_length_lerp=None,
         final_value_power=None, slice_angles=None, snap_samples=None, step_noise=None,
         centre_depth_scale=None, small_radius_fade=None, pixels=None) -> GTAOResult:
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
    normal_length_lerp, final_value_power, centre_depth_scale : float, optional
        Exact 0, 1, 1; xegtao 0.05, 2.2, 0.99999.
    slice_angles : {"view", "screen"}, optional
        Slices uniform in rotation about the view vector (exact) or in screen angle (xegtao).
    snap_samples, small_radius_fade : bool, optional
        Exact False, False; xegtao True, True.
    step_noise : {"jitter", "r1"}, optional
        Exact ``"jitter"`` (HBAO's jittered first step), xegtao ``"r1"``.
    pixels : (H, W) bool, optional
        Compute only these pixels (the others are 0); a pixel's value does not depend on
        which others are computed.

    Returns
    -------
    GTAOResult
        ``occlusion`` : (H, W) float32 or float64 (the G-buffer's dtype), ``1 - visibility``,
        0 at empty pixels and where the projected radius is under one pixel;
        ``bent_normal`` : (H, W, 3), same dtype, unit eye-space vectors, zeros at empty
        pixels (the normal itself where nothing was sampled).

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
    its ``fast_acos`` approximation (exact ``acos``), its edge-clamped sampler (HBAO's ignore
    rules instead: a sample outside the image or on an empty pixel is ignored), its spatial
    denoiser and temporal noise. XeGTAO computes in float16/float32; here float64.

    **Precision.** Whatever the G-buffer's dtype, the kernel computes in float64 (the
    G-buffer's values read exactly) and rounds the result to the G-buffer's dtype once.

    **Implementation.** Pixels are processed in chunks of :data:`CHUNK` in image order. The
    height field is stored as inverse depth ``1 / z`` (HBAO's correction is affine in it; the
    depth itself for snapped reads), padded with NaN (empty and outside). The two sides of a
    slice share the index and correction arithmetic of a step (``rint`` is odd, so side ``-``
    reads ``P - rint(o)`` and its residual is the negative of side ``+``'s). A sample's
    ``(S - P) . V`` and ``|S - P|`` come from its depth ``zeta`` with per-step constants
    (``o`` the screen offset, ``dir_P = (u, v, -1)``, ``m = |dir_P|``, ``s`` the pixel size):
    ``(S - P) . V = (z_P - zeta) m + zeta s (o_x V_x - o_y V_y)``, and the part of ``S - P``
    perpendicular to V is ``zeta s |(o_x, -o_y, 0)_perp|``. An ignored sample is made NaN
    (``sqrt(R^2 - |S - P|^2)`` is NaN beyond the sphere) and ``fmax`` passes over it. No
    transcendental function runs per sample, and per slice only ``acos`` of the two horizons:
    ``n`` enters through ``cos n = N.V / |n_p|``, ``sin n = N.t / |n_p|``, the clamp is
    applied to the cosines (``c_+ >= -sin n``, ``c_- >= sin n``) and ``cos(2h - n)`` is
    expanded. The answer equals the specification's to float64 rounding. Time against HBAO
    8 x 8: ``benchmarks/bench_gtao.py``.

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
                   small_radius_fade=small_radius_fade).resolved()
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
    bent = np.zeros((h, w, 3), dtype=dtype)
    depth = depth.astype(np.float64)
    normal = np.asarray(gbuffer.normal[p.layer], dtype=np.float64)
    covered = np.isfinite(depth) & (depth > 0)
    if pixels is not None:
        covered &= pixels
    if not covered.any():
        return GTAOResult(occlusion, bent)
    with np.errstate(invalid="ignore", over="ignore"):
        bad = covered & ~np.isfinite(normal @ np.ones(3))
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"gbuffer.normal[{p.layer}] is not finite at {count} covered pixel(s); "
                         f"the first is at index {first}")
    cam = gbuffer.camera
    R_eff = p.radius * p.radius_multiplier
    with np.errstate(divide="ignore", invalid="ignore"):
        z_P = depth * p.centre_depth_scale
        r_px = (R_eff * cam.focal_px) / z_P
    if p.max_radius_px is not None:
        np.minimum(r_px, p.max_radius_px, out=r_px)
    active = covered & (r_px >= 1.0)
    bent[covered & ~active] = normal[covered & ~active]  # nothing sampled: the open hemisphere
    if not active.any():
        return GTAOResult(occlusion, bent)

    # the height field, padded with NaN: 1 / depth (moved reads) or the depth (snapped reads)
    reach = math.ceil(float(r_px[active].max()) + p.min_skip_px) + 1
    pad = min(reach, max(h, w) + 1) + 1
    clip = float(pad - 1) if reach > pad - 1 else None
    wp = w + 2 * pad
    field = np.full((h + 2 * pad, wp), np.nan)
    inner = field[pad:pad + h, pad:pad + w]
    all_covered = np.isfinite(depth) & (depth > 0)
    with np.errstate(divide="ignore"):
        np.copyto(inner, depth if p.snap_samples else 1.0 / depth, where=all_covered)
    field = field.ravel()

    tables = _pattern_tables(p)
    g = cam.guard_band
    dirs = cam.pixel_directions_eye(np.float64, writeable=False)
    u_of_x, v_of_y = dirs[0, :, 0], dirs[:, 0, 1]
    ys, xs = np.nonzero(active)
    index_dtype = np.int32 if field.size < 2**31 else np.intp
    occ_flat, bent_flat = occlusion.reshape(-1), bent.reshape(-1, 3)
    normal_flat, z_flat, r_flat = normal.reshape(-1, 3), z_P.ravel(), r_px.ravel()
    consts = dict(s=cam.pixel_size, R_eff=R_eff, wp=wp, clip=clip, index_dtype=index_dtype)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for c0 in range(0, len(ys), CHUNK):
            y, x = ys[c0:c0 + CHUNK], xs[c0:c0 + CHUNK]
            f = y * w + x
            entry = ((y - g) % TILE) * TILE + (x - g) % TILE
            base = ((y + pad) * wp + (x + pad)).astype(index_dtype)
            occ, bn = _kernel(p, field, base, entry, u_of_x[x], v_of_y[y], normal_flat[f],
                              z_flat[f], r_flat[f], tables, **consts)
            occ_flat[f] = occ
            bent_flat[f] = bn
    return GTAOResult(occlusion, bent)


def _pattern_tables(p: GTAOParams) -> dict:
    """Per tile entry (16), in float64, computed with Python's ``math`` exactly as the
    specification computes them: ``cos phi_k, sin phi_k`` (slices, 16) and the step factors
    ``a`` (slices, steps, 16): the sample distance is ``a * R_px / steps`` (HBAO's rule) or
    ``R_px * (a + min_skip_px / R_px)`` (the general rule)."""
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

    return dict(
        cos=np.array([[math.cos(a) for a in row] for row in phi]),
        sin=np.array([[math.sin(a) for a in row] for row in phi]),
        a=np.array([[[factor(e, k, j) for e in range(TILE * TILE)] for j in range(p.steps)]
                    for k in range(p.slices)]),
        hbao_rule=hbao_rule)


def _kernel(p: GTAOParams, field, base, entry, u, v, normal, z_P, r_px, tables, *, s, R_eff,
            wp, clip, index_dtype):
    """GTAO of ``n`` pixels (float64): their occlusion ``(n,)`` and bent normal ``(n, 3)``.

    Per pixel: ``base`` its flat index in ``field``, ``entry`` its tile entry, ``(u, v, -1)``
    its eye ray, ``normal`` ``(n, 3)``, ``z_P`` its (pulled) depth, ``r_px`` its projected
    radius. Every expression that decides which pixel a sample reads (the screen direction,
    the sample distance, the offset) is evaluated in the same order as in the specification,
    so those decisions are the same; the rest differs from it by rounding only.
    """
    n_pix = len(base)
    N0, N1, N2 = normal[:, 0].copy(), normal[:, 1].copy(), normal[:, 2].copy()
    m = np.sqrt((u * u + v * v) + 1.0)  # |dir_P|
    V0, V1, V2 = -u / m, -v / m, 1.0 / m  # line 3: V = -dir_P / |dir_P|
    nv = N0 * V0 + N1 * V1 + N2 * V2
    # P's tangent plane (HBAO's edge_on_clamp) and the screen gradient of 1 / z on it
    nd = (N0 * u + N1 * v) - N2
    limit = -EDGE_ON * m
    Np2 = np.where(nd <= limit, N2, (N0 * u + N1 * v) - limit)
    NpP = z_P * ((N0 * u + N1 * v) - Np2)  # N_plane . P
    Gx, Gy = (N0 * s) / NpP, -(N1 * s) / NpP
    A = z_P * m
    snap, falloff = p.snap_samples, p.falloff_range
    eye_check = bool(np.any(R_eff >= _EYE_IN_SPHERE * z_P))
    if p.slice_angles == "view":  # e1 = normalize(X - (X . V) V), e2 = e1 x V
        e0, e1_, e2_ = 1.0 - V0 * V0, -V0 * V1, -V0 * V2
        length = np.sqrt(e0 * e0 + e1_ * e1_ + e2_ * e2_)
        E1 = (e0 / length, e1_ / length, e2_ / length)
        E2 = (E1[1] * V2 - E1[2] * V1, E1[2] * V0 - E1[0] * V2, E1[0] * V1 - E1[1] * V0)
    steps, hbao_rule = p.steps, tables["hbao_rule"]
    step = r_px / steps
    skip = p.min_skip_px / r_px
    vis_sum = np.zeros(n_pix)
    bent = np.zeros((3, n_pix))
    # work arrays of one step: (2, n) offsets, nearest pixels, residuals
    off, pix, res = (np.empty((2, n_pix)) for _ in range(3))
    pix_i = np.empty((2, n_pix), index_dtype)
    flat = np.empty(n_pix, index_dtype)
    idx = np.empty((2, n_pix), index_dtype)
    gval, zeta, hv, perp, h2, cosh, mask, tmp = (np.empty((2, n_pix)) for _ in range(8))
    B, G = np.empty((2, n_pix)), np.stack([Gx, Gy])
    corr, tsw, Kq = (np.empty(n_pix) for _ in range(3))
    R2 = R_eff * R_eff
    for k in range(p.slices):
        c, sn = tables["cos"][k].take(entry), tables["sin"][k].take(entry)
        if p.slice_angles == "view":  # lines 6-9: t about V, its screen line
            t0, t1, t2 = (c * E1[0] + sn * E2[0], c * E1[1] + sn * E2[1],
                          c * E1[2] + sn * E2[2])
            dx = t0 + u * t2
            dy = -(t1 + v * t2)
            length = np.sqrt(dx * dx + dy * dy)
            dx, dy = dx / length, dy / length
        else:  # deviation (XeGTAO): uniform screen angles
            wv = c * V0 + sn * V1
            t0, t1, t2 = c - wv * V0, sn - wv * V1, -wv * V2
            length = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            t0, t1, t2 = t0 / length, t1 / length, t2 / length
            dx, dy = c, -sn
        nt = N0 * t0 + N1 * t1 + N2 * t2
        # lines 10-13: |n_p|, and the cosine and sine of its angle n = atan2(N . t, N . V)
        n_p = np.sqrt(nv * nv + nt * nt)
        cos_n, sin_n = nv / n_p, nt / n_p
        # the low horizons cos(n +- pi/2) of the sides (+, -): -+ sin n
        low = np.stack([-sin_n, sin_n])
        hc = low.copy() if falloff > 0.0 else np.full((2, n_pix), -1.0)
        sw = s * (dx * V0 - dy * V1)  # s (d_x, -d_y, 0) . V
        K_unit = np.sqrt(np.maximum(s * s - sw * sw, 0.0))  # s |(d_x, -d_y, 0)_perp|
        for j in range(steps):
            a = tables["a"][k, j].take(entry)
            t = a * step if hbao_rule else r_px * (a + skip)
            np.multiply(t, dx, out=off[0])
            np.multiply(t, dy, out=off[1])
            np.rint(off, out=pix)
            if clip is not None:
                np.clip(pix, -clip, clip, out=res)
                np.copyto(pix_i, res, casting="unsafe")
            else:
                np.copyto(pix_i, pix, casting="unsafe")
            np.multiply(pix_i[1], wp, out=flat)
            np.add(flat, pix_i[0], out=flat)
            np.add(base, flat, out=idx[0])
            np.subtract(base, flat, out=idx[1])
            np.take(field, idx, out=gval, mode="wrap")
            if snap:  # deviation (XeGTAO): the pixel centre's point, zeta = the depth read
                np.multiply(pix[0], V0, out=corr)
                np.multiply(pix[1], V1, out=tsw)
                np.subtract(corr, tsw, out=corr)  # o_x V_x - o_y V_y
                np.multiply(pix[0], pix[0], out=Kq)
                np.multiply(pix[1], pix[1], out=tsw)
                np.add(Kq, tsw, out=Kq)
                np.multiply(corr, corr, out=tsw)
                np.subtract(Kq, tsw, out=Kq)
                np.maximum(Kq, 0.0, out=Kq)
                np.sqrt(Kq, out=Kq)
                np.multiply(Kq, s, out=Kq)
                np.multiply(corr, s, out=tsw)
                zeta = gval
            else:  # HBAO's read: 1/z moved to the exact point along P's tangent plane
                np.subtract(off, pix, out=res)
                np.multiply(res, G, out=tmp)
                np.add(tmp[0], tmp[1], out=corr)
                np.add(gval[0], corr, out=gval[0])  # side -: the residual is opposite
                np.subtract(gval[1], corr, out=gval[1])
                np.divide(1.0, gval, out=zeta)
                np.multiply(t, sw, out=tsw)
                np.multiply(t, K_unit, out=Kq)
            # (S - P) . V = (z_P - zeta) m + zeta s (o_x V_x - o_y V_y) = A - zeta B
            np.subtract(m, tsw, out=B[0])
            np.add(m, tsw, out=B[1])
            np.multiply(zeta, B, out=hv)
            np.subtract(A, hv, out=hv)
            np.multiply(zeta, Kq, out=perp)
            np.multiply(hv, hv, out=h2)
            np.multiply(perp, perp, out=perp)
            np.add(h2, perp, out=h2)  # |S - P|^2
            np.sqrt(h2, out=cosh)
            np.divide(hv, cosh, out=cosh)  # lines 19-21: cos h = (S - P) . V / |S - P|
            if falloff > 0.0:  # deviation (XeGTAO): the cosine lerped toward the low horizon
                np.sqrt(h2, out=tmp)
                np.divide(tmp, -R_eff * falloff, out=tmp)
                np.add(tmp, 1.0 / falloff, out=tmp)  # (1 - r) / falloff_range
                np.clip(tmp, 0.0, 1.0, out=tmp)
                np.subtract(cosh, low, out=cosh)
                np.multiply(cosh, tmp, out=cosh)
                np.add(cosh, low, out=cosh)
            # a sample beyond the sphere (|S - P|^2 >= R^2), empty or outside (NaN) or at P
            # (0 / 0) is NaN here, and fmax ignores it: sqrt(R^2 - |S - P|^2) is NaN beyond
            np.subtract(R2, h2, out=mask)
            np.sqrt(mask, out=mask)
            if eye_check and not snap:  # a sample moved behind the eye (1/z <= 0) too
                np.sqrt(gval, out=tmp)
                np.multiply(mask, tmp, out=mask)
            np.multiply(mask, 0.0, out=mask)
            np.add(cosh, mask, out=cosh)
            np.fmax(hc, cosh, out=hc)  # line 22
        # lines 24-25, in cosines: h_+ <= n + pi/2 is c_+ >= cos(n + pi/2) = -sin n, and
        # h_- >= n - pi/2 is c_- >= sin n; and [-1, 1] against rounding
        np.fmax(hc, low, out=hc)
        np.minimum(hc, 1.0, out=hc)
        hang = np.arccos(hc)  # line 23: h_+ = acos(c_+), h_- = -acos(c_-)
        sin_h = np.sqrt(1.0 - hc * hc)
        h1, h0 = hang[0], -hang[1]
        c1, c0, s1, s0 = hc[0], hc[1], sin_h[0], -sin_h[1]
        weight = n_p + p.normal_length_lerp * (1.0 - n_p)
        vis_sum += weight * (_inner(h0, c0, s0, cos_n, sin_n) + _inner(h1, c1, s1, cos_n, sin_n))
        bV, bt = _bent_integral(c0, s0, c1, s1, cos_n, sin_n)
        wV, wt = weight * bV, weight * bt
        bent[0] += V0 * wV + t0 * wt
        bent[1] += V1 * wV + t1 * wt
        bent[2] += V2 * wV + t2 * wt
    fade = np.clip((10.0 - r_px) / 100.0, 0.0, 1.0) * 0.5 if p.small_radius_fade else 0.0
    mean = (fade + vis_sum) / p.slices  # line 27
    if p.final_value_power != 1.0:
        mean = np.maximum(mean, 0.0) ** p.final_value_power
    vis = np.clip(mean, 0.0, 1.0)
    length = np.sqrt(bent[0] * bent[0] + bent[1] * bent[1] + bent[2] * bent[2])
    good = length > 0.0
    out_bent = np.where(good[:, None], (bent / np.where(good, length, 1.0)).T, normal)
    return 1.0 - vis, out_bent


def _inner(h, ch, sh, cn, sn):
    """Line 26, :func:`ssao_ref.spec.gtao.inner_integral` ``(-cos(2h - n) + cos n + 2 h sin n)
    / 4`` from ``h``, its cosine and sine and those of ``n``:
    ``cos(2h - n) = cos 2h cos n + sin 2h sin n``."""
    cos_2h_n = (2.0 * ch * ch - 1.0) * cn + (2.0 * sh * ch) * sn
    return (-cos_2h_n + cn + 2.0 * h * sn) / 4.0


def _bent_integral(c0, s0, c1, s1, cn, sn):
    """:func:`ssao_ref.spec.gtao.bent_integral`, vectorized, from the horizons' cosines and
    sines."""
    def F(c, s):
        c3, s3 = c * c * c, s * s * s
        return -cn * c3 / 3.0 + sn * s3 / 3.0, cn * s3 / 3.0 + sn * (c3 / 3.0 - c)

    (v1, t1), (v0, t0) = F(c1, s1), F(c0, s0)
    return v1 + v0 + 2.0 * cn / 3.0, t1 + t0 + 4.0 * sn / 3.0
