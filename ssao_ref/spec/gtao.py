"""GTAO, the plain specification: one pixel at a time, in the paper's names.

:func:`ssao_ref.gtao` (``ssao_ref/methods/gtao.py``) is a vectorized schedule of this
definition; ``tests/spec/test_gtao_spec.py`` proves the two equal at every pixel of the
built-in scenes and of generated G-buffers. This module is written from Algorithm 1 and Eq. 10
of Jimenez, Wu, Pesce & Jarabo 2016 [1]_ and, for ``variant="xegtao"``, from the published
choices of Intel's XeGTAO [2]_ (each its own named function below). For one pixel ``P`` (core:
``_pixel``):

1. ``R_eff = R * radius_multiplier`` (:func:`effective_radius`); P's depth, scaled toward the
   eye by ``centre_depth_scale`` (:func:`centre_pull`); ``R_px = R_eff f / z_P``, clamped to
   ``max_radius_px`` (HBAO's :func:`~ssao_ref.spec.hbao.projected_radius_px`); ``R_px < 1``
   gives occlusion 0 and the bent normal ``N``.
2. ``V = -P / |P|`` (Algorithm 1, line 3). The pixel's rotation and jitter come from HBAO's
   4x4 tile (:func:`~ssao_ref.spec.hbao.pixel_pattern`, drawn for ``2 slices`` directions, so
   the rotation lies in ``[0, pi / slices)``): ``phi_k = pi k / slices + rotation``
   (lines 4-5, :func:`slice_angles`).
3. Per slice, the direction ``t`` perpendicular to ``V`` (lines 6-9): uniform in rotation about
   V (:func:`slice_direction_view`) or, *deviation* (XeGTAO), uniform in screen angle
   (:func:`slice_direction_screen`). The slice plane through P spanned by ``V`` and ``t``
   holds the eye; its screen line through P's pixel has the direction
   :func:`screen_direction`. The normal projected into the slice (lines 10-13):
   ``gamma = n = atan2(N . t, N . V)``, ``|n_p| = sqrt((N . V)^2 + (N . t)^2)``
   (:func:`projected_normal`).
4. Per side ``+-`` and step ``j = 0..steps-1`` (lines 14-21): the screen distance ``t_j``
   (:func:`gtao_sample_distance`: HBAO's ``(j + jitter) R_px / steps`` for the exact variant)
   along ``+-d``; the sample is read exactly as HBAO reads one
   (:func:`~ssao_ref.spec.hbao.nearest_pixel`, :func:`~ssao_ref.spec.hbao.subpixel_correction`,
   :func:`~ssao_ref.spec.hbao.sample_is_ignored` with ``r = |S - P| / R_eff``) or, *deviation*
   (XeGTAO), at the nearest pixel's centre (:func:`snapped_sample`). Its horizon cosine
   ``cos h = (S - P) . V / |S - P|`` (:func:`horizon_cosine`) raises the side's maximum
   (line 22), after the *deviation* (XeGTAO) :func:`falloff_lerp` when ``falloff_range > 0``.
5. ``h_+ = acos(c_+)``, ``h_- = -acos(c_-)`` (line 23), clamped to the normal's hemisphere
   ``h = n + clamp(h - n, -pi/2, pi/2)`` (lines 24-25, :func:`clamp_horizon`); the slice's
   visibility ``|n_p| (a(h_-) + a(h_+))`` with Eq. 10's inner integral
   ``a(h) = (-cos(2h - n) + cos n + 2 h sin n) / 4`` (line 26, :func:`inner_integral`), its
   bent-normal contribution ``|n_p| (b_V V + b_t t)`` (:func:`bent_integral`).
6. The visibility is the mean over slices (line 27), with XeGTAO's *deviations*
   :func:`small_radius_fade`, :func:`normal_length_lerp`, :func:`final_power`,
   :func:`visibility_floor`; it is clipped
   to [0, 1] (:func:`clip_visibility`); occlusion ``1 - visibility``. The bent normal is the
   normalized sum of the slices' contributions (:func:`bent_normal`).

All arithmetic is float64 (Python floats; a 3-vector is a tuple of three), the G-buffer's
values read exactly, whatever its dtype. Names: ``P, S`` eye-space points (OpenGL eye space,
the camera looks down -Z), ``z`` the depth ``-z_eye``, ``N`` the geometric normal, ``V`` the
unit view vector (toward the eye), ``t`` the slice's unit direction perpendicular to ``V``,
``theta`` the angle from ``V`` toward ``t`` in the slice, ``n`` (the paper's ``gamma``) the
projected normal's angle; screen points ``(x, y)`` in pixels, x right, y down.

:func:`gtao_pixel` with ``trace=True`` returns a :class:`GTAOPixelTrace`: every quantity of
every slice (:class:`SliceTrace`) and sample (:class:`GTAOSampleTrace`), for
``ssao_ref.explain``; ``to_dict()`` gives plain JSON (floats, lists, ``None`` for undefined or
non-finite values).

References
----------
.. [1] J. Jimenez, X. Wu, A. Pesce, A. Jarabo. Practical real-time strategies for accurate
   indirect occlusion. SIGGRAPH 2016 Course: Physically Based Shading in Theory and Practice.
.. [2] F. Strugar, S. McCalla. XeGTAO (Intel), https://github.com/GameTechDev/XeGTAO,
   ``Source/Rendering/Shaders/XeGTAO.hlsli`` (version 1.30).

Examples
--------
>>> import numpy as np
>>> from ssao_ref import Camera, gbuffer_from_depth
>>> gb = gbuffer_from_depth(np.full((6, 8), 3.0), Camera(8, 6))
>>> tr = gtao_pixel(gb, 3, 4, radius=1.0, slices=2, steps=2, jitter=False, trace=True)
>>> abs(tr.value) < 1e-12  # a plane facing the camera (at the image centre) is open
True
>>> [abs(round(c, 12)) for c in tr.bent_normal]  # ... and its bent normal is its normal
[0.0, 0.0, 1.0]
>>> tr.to_dict()["slices"][0]["samples"][0]["ignored"] is None  # plain JSON data
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .._validation import check_int
from ..methods.gtao import GOLDEN, GTAOParams
from ..raster.gbuffer import GBuffer
from .hbao import (
    edge_on_clamp,
    eye_ray,
    nearest_pixel,
    pixel_pattern,
    plain_data,
    projected_radius_px,
    sample_distance,
    sample_is_ignored,
    subpixel_correction,
)
from .vec3 import Vec3
from .vec3 import dot as _dot
from .vec3 import minus as _minus
from .vec3 import norm as _norm
from .vec3 import plus as _plus
from .vec3 import scaled as _scaled
from .vec3 import unit as _unit

__all__ = [
    "gtao_pixel",
    "gtao_spec",
    "GTAOPixelTrace",
    "SliceTrace",
    "GTAOSampleTrace",
    "SKIPPED",
    "effective_radius",
    "centre_pull",
    "view_vector",
    "slice_angles",
    "slice_direction_view",
    "slice_direction_screen",
    "bent_direction_rotated",
    "screen_direction",
    "projected_normal",
    "gtao_sample_distance",
    "step_noise_r1",
    "snapped_sample",
    "horizon_cosine",
    "low_horizon_cosines",
    "falloff_lerp",
    "clamp_horizon",
    "inner_integral",
    "bent_integral",
    "normal_length_lerp",
    "small_radius_fade",
    "final_power",
    "visibility_floor",
    "clip_visibility",
    "bent_normal",
]

#: Why a pixel is not sampled: it is empty (occlusion 0, bent normal 0), or its projected
#: radius is under one pixel (occlusion 0, bent normal N), as in HBAO.
SKIPPED = ("empty", "radius_under_1px")

_P = GTAOParams  # the defaults are GTAOParams' fields, written once there


# ---------------------------------------------------------------------------- the trace
@dataclass(frozen=True)
class GTAOSampleTrace:
    """One sample of one side of one slice. Undefined quantities are ``None``.

    Parameters
    ----------
    side : int
        +1: along ``+d`` (``theta > 0``, toward ``t``); -1: along ``-d``.
    j : int
        The step, ``0 .. steps - 1``.
    t_px : float
        Screen distance (pixels) of the sample from P's pixel centre
        (:func:`gtao_sample_distance`).
    point_px : tuple of 2 floats
        The exact screen point ``(x, y)`` of the sample (pixels, y down).
    pixel : tuple of 2 ints or None
        ``(y, x)`` of the nearest pixel; None outside the image.
    depth_read : float or None
        The depth read at that pixel (inf: empty); None outside the image.
    depth : float or None
        ``z_S``: the read depth moved to the exact point along P's tangent plane (or as read,
        with ``snap_samples``).
    S : tuple of 3 floats or None
        The sample's eye-space point.
    r : float or None
        ``|S - P| / R_eff``, the sample's distance in units of the effective radius.
    cos_h : float or None
        The sample's horizon cosine ``(S - P) . V / |S - P|`` in ``[-1, 1]``.
    weight : float or None
        The falloff weight in ``[0, 1]`` (1 without falloff); None if the sample is ignored.
    cos_used : float or None
        The cosine that raised the side's maximum (after :func:`falloff_lerp`); None if
        ignored.
    ignored : str or None
        None when the sample counts, else why not: one of ``IGNORED`` of
        :mod:`ssao_ref.spec.hbao`, or ``"at_centre"`` (the sample is P itself).
    horizon_cos : float
        The side's running maximum horizon cosine after this sample.
    """

    side: int  # +1: along +d (theta > 0, toward t), -1: along -d
    j: int  # 0..steps-1
    t_px: float  # screen distance from P's centre (px), gtao_sample_distance
    point_px: tuple[float, float]  # the exact screen point (x, y)
    pixel: tuple[int, int] | None  # (y, x) of the nearest pixel; None outside the image
    depth_read: float | None  # depth at that pixel (inf: empty)
    depth: float | None  # z_S: moved to the exact point (or as read, snap_samples)
    S: tuple[float, float, float] | None  # the sample's eye-space point
    r: float | None  # |S - P| / R_eff
    cos_h: float | None  # (S - P) . V / |S - P|
    weight: float | None  # falloff weight (1 without falloff), None if ignored
    cos_used: float | None  # the cosine that raised the maximum (after falloff_lerp)
    ignored: str | None  # None (counts) or one of IGNORED of ssao_ref.spec.hbao, "at_centre"
    horizon_cos: float  # the side's running maximum after this sample


@dataclass(frozen=True)
class SliceTrace:
    """One slice ``k`` of the pixel.

    Parameters
    ----------
    k : int
        The slice, ``0 .. slices - 1``.
    phi_rad : float
        Its angle ``pi k / slices + rotation`` (radians).
    t : tuple of 3 floats
        The slice's unit eye-space direction, perpendicular to ``V``.
    d : tuple of 2 floats
        The unit screen direction of the slice's line through P's pixel (x right, y down).
    n_rad : float
        ``gamma``: the angle (radians) of the normal projected into the slice, from ``V``
        toward ``t``.
    n_p_length : float
        ``|n_p|``, the length of the projected normal, in ``[0, 1]``.
    n_p_weight : float
        The slice's weight: ``|n_p|`` after :func:`normal_length_lerp`.
    horizon_cos_init : tuple of 2 floats
        The starting maximum horizon cosines of the sides ``(-, +)``.
    samples : tuple of GTAOSampleTrace
        Every sample of both sides, in the order taken.
    horizon_cos : tuple of 2 floats
        ``(c_-, c_+)``: the sides' maximum horizon cosines after all samples.
    h0_rad : float
        ``-acos(c_-)`` after :func:`clamp_horizon` (radians, ``<= 0`` before the clamp).
    h1_rad : float
        ``acos(c_+)`` after :func:`clamp_horizon` (radians).
    visibility : float
        The slice's visibility ``n_p_weight (a(h0) + a(h1))`` (:func:`inner_integral`).
    bent : tuple of 3 floats
        The slice's unnormalized bent-normal contribution ``n_p_weight (b_V V + b_t t)``
        (:func:`bent_integral`), eye space.
    """

    k: int  # 0..slices-1
    phi_rad: float  # pi k / slices + rotation
    t: tuple[float, float, float]  # unit direction of the slice, perpendicular to V
    d: tuple[float, float]  # screen direction of the slice's line (x right, y down)
    n_rad: float  # gamma: angle of the projected normal from V toward t
    n_p_length: float  # |n_p|
    n_p_weight: float  # |n_p| after normal_length_lerp
    horizon_cos_init: tuple[float, float]  # (side -, side +) starting maxima
    samples: tuple[GTAOSampleTrace, ...]
    horizon_cos: tuple[float, float]  # (c_-, c_+) after all samples
    h0_rad: float  # -acos(c_-), clamped
    h1_rad: float  # acos(c_+), clamped
    visibility: float  # n_p_weight (a(h0) + a(h1))
    bent: tuple[float, float, float]  # n_p_weight (b_V V + b_t t)


@dataclass(frozen=True)
class GTAOPixelTrace:
    """Everything :func:`gtao_pixel` computed for pixel ``(y, x)``.

    ``skipped`` is None for a sampled pixel, else one of :data:`SKIPPED` (then ``slices`` is
    empty). ``visibility_mean`` is the mean of the slices' visibility (with the fade);
    ``visibility`` after :func:`final_power`, :func:`visibility_floor` and
    :func:`clip_visibility`; ``value`` the
    occlusion ``1 - visibility``.

    Parameters
    ----------
    y, x : int
        The pixel (row 0 at the top).
    params : dict
        The resolved GTAO parameters (the fields of :class:`ssao_ref.GTAOParams`).
    rotation_rad : float
        The pixel's slice rotation from HBAO's 4x4 tile, in ``[0, pi / slices)`` (radians).
    jitter : float
        The pixel's step jitter from the same tile, in ``[0, 1)``.
    z_P : float
        The pixel's depth (inf: empty), after :func:`centre_pull`.
    dir_P : tuple of 3 floats
        The eye ray through the pixel's centre, ``(u, v, -1)`` (so ``P = z_P dir_P``).
    P : tuple of 3 floats or None
        The pixel's eye-space point; None for an empty pixel.
    V : tuple of 3 floats or None
        The unit view vector ``-P / |P|``; None for an empty pixel.
    N : tuple of 3 floats or None
        The pixel's unit geometric normal (eye space); None for an empty pixel.
    N_plane : tuple of 3 floats or None
        The normal of the tangent plane samples are moved along
        (:func:`~ssao_ref.spec.hbao.edge_on_clamp`); None when the pixel is skipped.
    R_eff : float
        The effective eye-space radius (:func:`effective_radius`).
    R_px : float or None
        The projected radius in pixels (clamped to ``max_radius_px``); None for an empty pixel.
    skipped : str or None
        None for a sampled pixel, else one of :data:`SKIPPED`.
    slices : tuple of SliceTrace
        Every slice (empty when skipped).
    fade : float
        :func:`small_radius_fade`'s term added to the slices' sum (0 when off).
    visibility_mean : float
        The mean visibility over the slices, with the fade.
    visibility : float
        The visibility after :func:`final_power`, :func:`visibility_floor` and
        :func:`clip_visibility`, in ``[0, 1]``.
    value : float
        The occlusion ``1 - visibility``, in ``[0, 1]``.
    bent_normal : tuple of 3 floats
        The unit bent normal (eye space); ``N`` when nothing is unoccluded, zero for an empty
        pixel.
    """

    y: int
    x: int
    params: dict  # the resolved GTAO parameters (GTAOParams' fields)
    rotation_rad: float
    jitter: float
    z_P: float  # the pixel's depth (inf: empty), after centre_pull
    dir_P: tuple[float, float, float]
    P: tuple[float, float, float] | None
    V: tuple[float, float, float] | None
    N: tuple[float, float, float] | None
    N_plane: tuple[float, float, float] | None
    R_eff: float
    R_px: float | None
    skipped: str | None
    slices: tuple[SliceTrace, ...]
    fade: float  # small_radius_fade's term (0 when off)
    visibility_mean: float
    visibility: float
    value: float  # the occlusion
    bent_normal: tuple[float, float, float]

    def to_dict(self) -> dict:
        """The trace as plain JSON-able data (non-finite floats as ``None``)."""
        return plain_data(self)

    plain = to_dict

    def rows(self) -> list[dict]:
        """One flat dict per sample (the slice's ``k``, ``phi_rad`` first), for a table."""
        return [{"k": sl.k, "phi_rad": sl.phi_rad, **plain_data(s)}
                for sl in self.slices for s in sl.samples]


# ---------------------------------------------------------------------------- public
def gtao_pixel(gbuffer: GBuffer, y: int, x: int, *, trace=False, **params):
    """GTAO of one pixel, the plain specification of :func:`ssao_ref.gtao`.

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    y, x : int
        The pixel (row 0 at the top), inside the image.
    **params
        :func:`ssao_ref.gtao`'s keyword arguments (validated by :class:`ssao_ref.GTAOParams`).
    trace : bool
        Return the :class:`GTAOPixelTrace` instead of the values.

    Returns
    -------
    occlusion, bent_normal : float, tuple of 3 floats
        Or, with ``trace=True``, the :class:`GTAOPixelTrace` (``value``, ``bent_normal``).
    """
    p = _checked(gbuffer, params)
    h, w = gbuffer.shape
    y = check_int(y, "y", minimum=0, maximum=h - 1)
    x = check_int(x, "x", minimum=0, maximum=w - 1)
    tr = _pixel(gbuffer, y, x, p)
    return tr if trace else (tr.value, tr.bent_normal)


def gtao_spec(gbuffer: GBuffer, *, pixels=None, **params):
    """GTAO of every pixel by :func:`gtao_pixel`: ``(occlusion (H, W), bent_normal (H, W, 3))``,
    float64 whatever the G-buffer's dtype (the specification's value, not rounded).

    Slow (a Python loop over pixels, slices and steps): for tests at small sizes.

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    pixels : (H, W) bool array, optional
        The pixels computed (the others are 0); default all.
    **params
        :func:`ssao_ref.gtao`'s keyword arguments (validated by :class:`ssao_ref.GTAOParams`).

    Returns
    -------
    occlusion : (H, W) float64 array
        The occlusion of every pixel, in ``[0, 1]``.
    bent_normal : (H, W, 3) float64 array
        The unit eye-space bent normal of every pixel (zero where empty or not computed).
    """
    p = _checked(gbuffer, params)
    if pixels is not None:
        pixels = np.asarray(pixels)
        if pixels.dtype != bool or pixels.shape != gbuffer.shape:
            raise ValueError(f"pixels must be a {gbuffer.shape} bool mask, got {pixels.dtype} "
                             f"{pixels.shape}")
    occ = np.zeros(gbuffer.shape, dtype=np.float64)
    bent = np.zeros(gbuffer.shape + (3,), dtype=np.float64)
    for y, x in np.ndindex(*gbuffer.shape):
        if pixels is None or pixels[y, x]:
            tr = _pixel(gbuffer, y, x, p)
            occ[y, x], bent[y, x] = tr.value, tr.bent_normal
    return occ, bent


def _checked(gbuffer, params: dict) -> GTAOParams:
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    known = {f.name for f in fields(GTAOParams)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"unknown GTAO parameter(s) {unknown}; known: {sorted(known)}")
    p = GTAOParams(**params).resolved()
    if p.layer >= gbuffer.layers:
        raise ValueError(f"layer must be < {gbuffer.layers} (the G-buffer's layers), got {p.layer}")
    return p


# ---------------------------------------------------------------------------- one pixel
def _pixel(gb: GBuffer, y: int, x: int, p: GTAOParams) -> GTAOPixelTrace:
    """The core: pixel ``(y, x)``'s trace (its ``value`` and ``bent_normal`` the result)."""
    cam = gb.camera
    depth, normal = gb.depth[p.layer], gb.normal[p.layer]
    # the tile drawn for 2 slices directions: rotations in [0, pi / slices)
    rotation, jitter = pixel_pattern(cam, y, x, 2 * p.slices, jitter=p.jitter, seed=p.seed)
    R_eff = effective_radius(p.radius, p.radius_multiplier)
    dir_P = eye_ray(cam, x + 0.5, y + 0.5)
    z_read = float(depth[y, x])
    pixel = dict(y=y, x=x, params={f.name: getattr(p, f.name) for f in fields(p)},
                 rotation_rad=rotation, jitter=jitter, z_P=z_read, dir_P=dir_P, R_eff=R_eff)
    if not (math.isfinite(z_read) and z_read > 0.0):
        return _skipped(pixel, "empty", (0.0, 0.0, 0.0))
    z_P = centre_pull(z_read, p.centre_depth_scale)
    P = _scaled(dir_P, z_P)
    V = view_vector(dir_P)  # line 3: V = -P / |P|
    N = tuple(float(c) for c in normal[y, x])
    if not all(math.isfinite(c) for c in N):
        raise ValueError(f"the normal of covered pixel {(y, x)} is not finite: {N}")
    R_px = projected_radius_px(R_eff, z_P, cam.focal_px, p.max_radius_px)
    pixel.update(z_P=z_P, P=P, V=V, N=N, R_px=R_px)
    if R_px < 1.0:  # as HBAO: nothing to sample; the hemisphere is open
        return _skipped(pixel, "radius_under_1px", N)
    N_plane = edge_on_clamp(N, dir_P)  # the tangent plane the samples are moved along
    fade = small_radius_fade(R_px) if p.small_radius_fade else 0.0

    slice_traces, vis_sum, bent_sum = [], 0.0, (0.0, 0.0, 0.0)
    for k, phi in enumerate(slice_angles(p.slices, rotation)):  # lines 4-5
        if p.slice_angles == "view":  # lines 6-9
            t = slice_direction_view(phi, V)
            d = screen_direction(t, dir_P)
        else:
            t = slice_direction_screen(phi, V)
            d = (math.cos(phi), -math.sin(phi))
        n, n_p = projected_normal(N, V, t)  # lines 10-13
        low = low_horizon_cosines(n)  # (side -, side +)
        # lines 14-15: the horizon cosines start at -1 (the paper); with a falloff at the
        # low horizons cos(n -+ pi/2) (XeGTAO: the falloff lerps toward them)
        init = low if p.falloff_range > 0.0 else (-1.0, -1.0)
        c = {-1: init[0], +1: init[1]}
        samples = []
        for j in range(p.steps):  # line 16
            t_px = gtao_sample_distance(j, _noise(p, jitter, k, j), R_px, p.steps,
                                        p.sample_distribution_power, p.min_skip_px)
            for side in (+1, -1):  # lines 17-22, the two sides
                s = _sample(gb, p, y, x, side, j, t_px, d, P, V, N_plane, R_eff, depth,
                            low[0] if side < 0 else low[1], c[side])
                c[side] = s.horizon_cos
                samples.append(s)
        # line 23: h = +-acos(c), the cosine clipped to [-1, 1] against rounding
        h0 = -math.acos(min(1.0, max(-1.0, c[-1])))
        h1 = math.acos(min(1.0, max(-1.0, c[+1])))
        h0, h1 = clamp_horizon(h0, n), clamp_horizon(h1, n)  # lines 24-25
        weight = normal_length_lerp(n_p, p.normal_length_lerp)
        vis = weight * (inner_integral(h0, n) + inner_integral(h1, n))  # line 26
        b_V, b_t = bent_integral(h0, h1, n)
        t_bent = bent_direction_rotated(phi, V) if p.bent_frame == "rotated" else t
        bent = _plus(_scaled(V, weight * b_V), _scaled(t_bent, weight * b_t))
        vis_sum += vis
        bent_sum = _plus(bent_sum, bent)
        slice_traces.append(SliceTrace(
            k=k, phi_rad=phi, t=t, d=d, n_rad=n, n_p_length=n_p, n_p_weight=weight,
            horizon_cos_init=init, samples=tuple(samples), horizon_cos=(c[-1], c[+1]),
            h0_rad=h0, h1_rad=h1, visibility=vis, bent=bent))
    mean = (fade + vis_sum) / p.slices  # line 27
    visibility = clip_visibility(visibility_floor(final_power(mean, p.final_value_power),
                                                  p.min_visibility))
    return GTAOPixelTrace(**pixel, N_plane=N_plane, skipped=None, slices=tuple(slice_traces),
                          fade=fade, visibility_mean=mean, visibility=visibility,
                          value=1.0 - visibility, bent_normal=bent_normal(bent_sum, N))


def _noise(p: GTAOParams, jitter: float, k: int, j: int) -> float:
    """The sample's noise in [0, 1]: the pixel's first-step jitter (HBAO) or XeGTAO's R1."""
    return jitter if p.step_noise == "jitter" else step_noise_r1(jitter, k, j, p.steps)


def _sample(gb, p, y, x, side, j, t_px, d, P, V, N_plane, R_eff, depth, low, c_prev):
    """One sample of one side (lines 17-22)."""
    cam = gb.camera
    offset = (side * (t_px * d[0]), side * (t_px * d[1]))
    point = (x + 0.5 + offset[0], y + 0.5 + offset[1])
    q = nearest_pixel(y, x, offset, depth.shape)
    z_read = float(depth[q]) if q is not None else None
    z_S = S = r = cos_h = weight = used = None
    readable = z_read is not None and math.isfinite(z_read) and z_read > 0.0
    if readable:
        if p.snap_samples:
            z_S, S = snapped_sample(cam, q, z_read)
        else:  # HBAO's read: moved to the exact point along P's tangent plane
            dir_point = eye_ray(cam, *point)
            z_S = subpixel_correction(z_read, dir_point, eye_ray(cam, q[1] + 0.5, q[0] + 0.5),
                                      P, N_plane)
            if math.isfinite(z_S) and z_S > 0.0:
                S = _scaled(dir_point, z_S)
    at_centre = False
    if S is not None:
        H = _minus(S, P)
        dist = _norm(H)
        at_centre = dist == 0.0
        if not at_centre:
            r = dist / R_eff
            cos_h = horizon_cosine(H, V)  # lines 19-21
    ignored = "at_centre" if at_centre else sample_is_ignored(q, z_read, z_S, r)
    c = c_prev
    if ignored is None:
        if p.falloff_range > 0.0:
            weight, used = falloff_lerp(cos_h, low, r, p.falloff_range)
        else:
            weight, used = 1.0, cos_h
        c = max(c_prev, used)  # line 22
    return GTAOSampleTrace(side=side, j=j, t_px=t_px, point_px=point, pixel=q,
                           depth_read=z_read, depth=z_S, S=S, r=r, cos_h=cos_h,
                           weight=weight, cos_used=used, ignored=ignored, horizon_cos=c)


def _skipped(pixel: dict, reason: str, bent) -> GTAOPixelTrace:
    defaults = dict(P=None, V=None, N=None, N_plane=None, R_px=None)
    return GTAOPixelTrace(**{**defaults, **pixel}, skipped=reason, slices=(), fade=0.0,
                          visibility_mean=1.0, visibility=1.0, value=0.0,
                          bent_normal=tuple(bent))


# ---------------------------------------------------------------------------- the steps
def effective_radius(radius: float, radius_multiplier: float) -> float:
    """*Deviation* (XeGTAO, ``XE_GTAO_DEFAULT_RADIUS_MULTIPLIER = 1.457``, "to counter inherent
    screen space biases"): the sphere's radius is ``R * radius_multiplier`` (1 for the exact
    variant).

    Parameters
    ----------
    radius : float
        ``R``, the eye-space radius of the sampled sphere (> 0).
    radius_multiplier : float
        The factor applied to it (XeGTAO 1.457; 1 for the exact variant).

    Returns
    -------
    float
        ``R_eff``, the eye-space radius actually used.
    """
    return radius * radius_multiplier


def centre_pull(z_P: float, scale: float) -> float:
    """*Deviation* (XeGTAO: ``viewspaceZ *= 0.99999`` for a float32 depth buffer, "to avoid
    imprecision artifacts"): P's depth scaled toward the eye by ``scale`` (1: unchanged). P, V
    and the projected radius use the scaled depth.

    Parameters
    ----------
    z_P : float
        The depth read at P's pixel (positive, eye-space units).
    scale : float
        The factor toward the eye (XeGTAO 0.99999; 1 for the exact variant).

    Returns
    -------
    float
        The depth used for P.
    """
    return z_P * scale


def view_vector(dir_P: Vec3) -> Vec3:
    """Algorithm 1, line 3: ``V = -P / |P|``, from the eye ray ``dir_P`` through P's centre
    (``P = z_P dir_P``): ``V = -dir_P / |dir_P|``.

    Parameters
    ----------
    dir_P : tuple of 3 floats
        The eye ray through P's pixel centre, ``(u, v, -1)``.

    Returns
    -------
    tuple of 3 floats
        The unit view vector, pointing from P toward the eye.
    """
    m = _norm(dir_P)
    return (-dir_P[0] / m, -dir_P[1] / m, -dir_P[2] / m)


def slice_angles(slices: int, rotation_rad: float) -> list[float]:
    """Algorithm 1, lines 4-5: ``phi_k = pi k / slices + rotation``, ``k = 0..slices-1``, the
    rotation (HBAO's tile, drawn for ``2 slices`` directions) in ``[0, pi / slices)``: the
    slices are uniformly spaced over the half turn (a slice holds both sides).

    Parameters
    ----------
    slices : int
        The number of slices (>= 1).
    rotation_rad : float
        The pixel's rotation in ``[0, pi / slices)`` (radians).

    Returns
    -------
    list of float
        The ``slices`` angles ``phi_k`` (radians).
    """
    return [math.pi * k / slices + rotation_rad for k in range(slices)]


def slice_direction_view(phi: float, V: Vec3) -> Vec3:
    """Lines 6-9 as the integral (Eq. 10) needs them: the slice's unit direction ``t``
    perpendicular to ``V`` at the angle ``phi`` *about V*, so that uniform ``phi`` is uniform
    in rotation about the view vector: ``t = cos(phi) e1 + sin(phi) e2`` with ``e1`` the eye's x
    axis made perpendicular to V, ``e1 = normalize(X - (X . V) V)``, and ``e2 = e1 x V`` (at
    the image centre ``e1`` is screen right and ``e2`` screen down, as HBAO's
    ``(cos phi, sin phi)``).

    Parameters
    ----------
    phi : float
        The slice angle about V (radians).
    V : tuple of 3 floats
        The unit view vector.

    Returns
    -------
    tuple of 3 floats
        ``t``, unit, perpendicular to V.
    """
    e1 = _unit((1.0 - V[0] * V[0], -V[0] * V[1], -V[0] * V[2]))
    e2 = (e1[1] * V[2] - e1[2] * V[1], e1[2] * V[0] - e1[0] * V[2], e1[0] * V[1] - e1[1] * V[0])
    c, s = math.cos(phi), math.sin(phi)
    return (c * e1[0] + s * e2[0], c * e1[1] + s * e2[1], c * e1[2] + s * e2[2])


def slice_direction_screen(phi: float, V: Vec3) -> Vec3:
    """*Deviation* (XeGTAO, lines 8-9 there: ``directionVec = (cos phi, sin phi, 0)`` made
    orthogonal to V): uniform *screen* angles. ``t = normalize(w - (w . V) V)``,
    ``w = (cos phi, sin phi, 0)`` (eye space, y up; the screen direction is
    ``(cos phi, -sin phi)``, y down). Off the view axis these slices are not uniform in
    rotation about V, and an unoccluded plane seen off axis is not open: the cosine-weighted
    integral of Eq. 10 needs uniform rotation about V.

    Parameters
    ----------
    phi : float
        The slice's screen angle (radians, counter-clockwise from screen right, y up).
    V : tuple of 3 floats
        The unit view vector.

    Returns
    -------
    tuple of 3 floats
        ``t``, unit, perpendicular to V.
    """
    c, s = math.cos(phi), math.sin(phi)
    wv = c * V[0] + s * V[1]
    return _unit((c - wv * V[0], s - wv * V[1], -wv * V[2]))


def bent_direction_rotated(phi: float, V: Vec3) -> Vec3:
    """*Deviation* (XeGTAO 1.30's bent normal, ``bent_frame="rotated"``): the slice's tangent
    for the bent normal is ``w = (cos phi, sin phi, 0)`` turned by the rotation that takes the
    view axis to ``V`` (XeGTAO's ``RotFromToMatrix(-z, viewVec)`` in its +z-forward view space;
    here ``+z -> V``), not ``w`` made orthogonal to ``V`` (:func:`slice_direction_screen`).
    Both are unit and orthogonal to ``V``, and equal on the view axis; off it they part. With
    ``s = w . V`` the rotation gives ``(w_x - V_x s / (1 + V_z), w_y - V_y s / (1 + V_z),
    -s)`` (Rodrigues' formula for the turn about ``z x V``).

    Parameters
    ----------
    phi : float
        The slice's screen angle (radians, counter-clockwise from screen right, y up).
    V : tuple of 3 floats
        The unit view vector (``V_z > 0``: towards the eye).

    Returns
    -------
    tuple of 3 floats
        The tangent, unit, perpendicular to ``V``.
    """
    c, s = math.cos(phi), math.sin(phi)
    wv = c * V[0] + s * V[1]
    k = wv / (1.0 + V[2])
    return (c - V[0] * k, s - V[1] * k, -wv)


def screen_direction(t: Vec3, dir_P: Vec3) -> tuple[float, float]:
    """The screen direction ``d`` (x right, y down, unit) of the slice's line through P's
    pixel: the slice plane (through P, spanned by V and ``t``) holds the eye, so it projects
    to a line; its direction is the derivative of the projection at P along ``t``:
    ``(t_x + u t_z, -(t_y + v t_z))`` normalized, ``dir_P = (u, v, -1)`` (never 0: ``t`` is not
    parallel to the view ray).

    Parameters
    ----------
    t : tuple of 3 floats
        The slice's unit eye-space direction, perpendicular to V.
    dir_P : tuple of 3 floats
        The eye ray through P's pixel centre, ``(u, v, -1)``.

    Returns
    -------
    tuple of 2 floats
        ``d``, the unit screen direction ``(dx, dy)``.
    """
    dx = t[0] + dir_P[0] * t[2]
    dy = -(t[1] + dir_P[1] * t[2])
    length = math.sqrt(dx * dx + dy * dy)
    return (dx / length, dy / length)


def projected_normal(N: Vec3, V: Vec3, t: Vec3) -> tuple[float, float]:
    """Lines 10-13: the normal projected into the slice plane, its angle and its length.

    ``n_p = (N . V) V + (N . t) t``; its angle from V toward t,
    ``gamma = n = atan2(N . t, N . V)``, and its length
    ``|n_p| = sqrt((N . V)^2 + (N . t)^2)``. (XeGTAO's ``sign(d . n_p) acos(saturate(cos))``
    is the same angle for a normal that faces the eye, ``N . V >= 0``.)

    Parameters
    ----------
    N : tuple of 3 floats
        The pixel's unit geometric normal (eye space).
    V : tuple of 3 floats
        The unit view vector.
    t : tuple of 3 floats
        The slice's unit direction, perpendicular to V.

    Returns
    -------
    n : float
        The projected normal's angle ``gamma`` in ``[-pi, pi]`` (radians).
    n_p_length : float
        Its length ``|n_p|`` in ``[0, 1]``.
    """
    nv, nt = _dot(N, V), _dot(N, t)
    return math.atan2(nt, nv), math.sqrt(nv * nv + nt * nt)


def gtao_sample_distance(j: int, noise: float, R_px: float, steps: int, power: float,
                         min_skip_px: float) -> float:
    """Line 16 (``s = j / steps``, jittered): the screen distance of step ``j = 0..steps-1``.

    With ``power = 1`` and ``min_skip_px = 0`` it is HBAO's
    (:func:`~ssao_ref.spec.hbao.sample_distance`): ``(j + noise) R_px / steps``, so that the
    exact variant samples a slice's side exactly as HBAO samples a direction. Otherwise,
    *deviations* (XeGTAO): ``R_px (((j + noise) / steps)^power + min_skip_px / R_px)``, the
    sample distribution power (2: "small crevices more important than big surfaces") and the
    1.3-pixel centre skip (``minS = 1.3 / screenspaceRadius``: "avoid sampling center
    pixel"). XeGTAO's offset can exceed ``R_px`` by the skip; such samples fall outside the
    sphere.

    Parameters
    ----------
    j : int
        The step, ``0 .. steps - 1``.
    noise : float
        The step's noise in ``[0, 1)`` (the pixel's jitter, or :func:`step_noise_r1`).
    R_px : float
        The projected radius in pixels (>= 1).
    steps : int
        The number of steps per side (>= 1).
    power : float
        XeGTAO's sample distribution power (1 for the exact variant).
    min_skip_px : float
        XeGTAO's centre skip in pixels (0 for the exact variant).

    Returns
    -------
    float
        The screen distance ``t_j`` from P's pixel centre (pixels).
    """
    if power == 1.0 and min_skip_px == 0.0:
        return sample_distance(j + 1, noise, R_px / steps)
    return R_px * (((j + noise) / steps) ** power + min_skip_px / R_px)


def step_noise_r1(jitter: float, k: int, j: int, steps: int) -> float:
    """*Deviation* (XeGTAO): step ``j`` of slice ``k`` has its own noise from the R1 sequence,
    ``frac(noise + (k + j steps) GOLDEN)``, the pixel's ``noise`` its tile jitter.

    Parameters
    ----------
    jitter : float
        The pixel's tile jitter in ``[0, 1)``.
    k : int
        The slice, ``0 .. slices - 1``.
    j : int
        The step, ``0 .. steps - 1``.
    steps : int
        The number of steps per side.

    Returns
    -------
    float
        The step's noise in ``[0, 1)``.
    """
    v = jitter + (k + j * steps) * GOLDEN
    return v - math.floor(v)


def snapped_sample(camera, q: tuple[int, int], z_read: float):
    """*Deviation* (XeGTAO: "snap to pixel center", ``round(sampleOffset)``): the sample is the
    point seen at the nearest pixel's centre, ``S = z_read eye_ray(q's centre)``, not moved to
    the exact point (so it lies up to half a pixel off the slice).

    Parameters
    ----------
    camera : Camera
        The G-buffer's camera.
    q : tuple of 2 ints
        ``(y, x)`` of the nearest pixel.
    z_read : float
        The (finite, positive) depth read at ``q``.

    Returns
    -------
    z_S : float
        The sample's depth, ``z_read``.
    S : tuple of 3 floats
        The sample's eye-space point.
    """
    return z_read, _scaled(eye_ray(camera, q[1] + 0.5, q[0] + 0.5), z_read)


def horizon_cosine(H: Vec3, V: Vec3) -> float:
    """Lines 19-21: the horizon cosine of a sample.

    ``cos h = H . V / |H|``, ``H = S - P``.

    Parameters
    ----------
    H : tuple of 3 floats
        ``S - P``, nonzero (eye space).
    V : tuple of 3 floats
        The unit view vector.

    Returns
    -------
    float
        The cosine of the angle between ``H`` and ``V``, in ``[-1, 1]``.
    """
    return _dot(H, V) / _norm(H)


def low_horizon_cosines(n: float) -> tuple[float, float]:
    """The cosines of the tangent directions of the slice, ``(cos(n - pi/2), cos(n + pi/2))``
    for the sides ``(-, +)``: the lowest horizons the clamp (:func:`clamp_horizon`) lets
    through (XeGTAO's ``lowHorizonCos1, lowHorizonCos0``).

    Parameters
    ----------
    n : float
        The projected normal's angle ``gamma`` (radians).

    Returns
    -------
    tuple of 2 floats
        The low horizon cosines of the sides ``(-, +)``.
    """
    return math.cos(n - math.pi / 2.0), math.cos(n + math.pi / 2.0)


def falloff_lerp(cos_h: float, low: float, r: float, falloff_range: float):
    """*Deviation* (XeGTAO, "any sample out of radius should be discarded - also use falloff
    range for smooth transitions"): the sample's weight ``w = saturate((1 - r) /
    falloff_range)`` (1 up to ``(1 - falloff_range) R_eff``, 0 at ``R_eff``), and its horizon
    cosine lerped toward the side's low horizon, ``low + w (cos_h - low)``: applied to the
    cosine, not to the angle.

    Parameters
    ----------
    cos_h : float
        The sample's horizon cosine.
    low : float
        The side's low horizon cosine (:func:`low_horizon_cosines`).
    r : float
        The sample's distance ``|S - P| / R_eff``.
    falloff_range : float
        The falloff's width as a fraction of ``R_eff``, in ``(0, 1]``.

    Returns
    -------
    w : float
        The sample's weight in ``[0, 1]``.
    cosine : float
        The lerped horizon cosine.
    """
    w = min(1.0, max(0.0, (1.0 - r) / falloff_range))
    return w, low + w * (cos_h - low)


def clamp_horizon(h: float, n: float) -> float:
    """Lines 24-25: the horizon clamped to the normal's hemisphere,
    ``h = n + clamp(h - n, -pi/2, pi/2)``. (XeGTAO skips it; its low starting horizons make
    it a no-op there.)

    Parameters
    ----------
    h : float
        The horizon angle from V (radians; negative on the ``-`` side).
    n : float
        The projected normal's angle ``gamma`` (radians).

    Returns
    -------
    float
        The clamped horizon angle, within ``pi/2`` of ``n``.
    """
    return n + min(math.pi / 2.0, max(-math.pi / 2.0, h - n))


def inner_integral(h: float, n: float) -> float:
    """Line 26, Eq. 10's inner integral for one side, in closed form:
    ``a(h) = (-cos(2h - n) + cos n + 2 h sin n) / 4 = int_0^h cos(theta - n) |sin theta|
    dtheta`` (signed: for ``h < 0`` the integral from ``h`` to 0).

    Parameters
    ----------
    h : float
        The side's (clamped) horizon angle from V (radians).
    n : float
        The projected normal's angle ``gamma`` (radians).

    Returns
    -------
    float
        ``a(h)``, the side's share of the slice's cosine-weighted visibility.
    """
    return (-math.cos(2.0 * h - n) + math.cos(n) + 2.0 * h * math.sin(n)) / 4.0


def bent_integral(h0: float, h1: float, n: float) -> tuple[float, float]:
    """The slice's unnormalized bent normal in the slice basis ``(V, t)``: ``(b_V, b_t) =
    int_{h0}^{h1} (cos theta, sin theta) cos(theta - n) |sin theta| dtheta``, ``h0 <= 0 <= h1``.

    With ``cos(theta - n) = cos theta cos n + sin theta sin n`` the antiderivatives for
    ``theta >= 0`` (``|sin| = sin``) are ``F_V = -cos n cos^3/3 + sin n sin^3/3`` and
    ``F_t = cos n sin^3/3 + sin n (cos^3/3 - cos)``; for ``theta <= 0`` they change sign, so
    ``b = F(h1) + F(h0) - 2 F(0)``, ``F_V(0) = -cos n / 3``, ``F_t(0) = -2 sin n / 3``.
    Times ``|n_p|`` and summed over the slices (``dw = |sin theta| dtheta dphi``,
    ``N . w = |n_p| cos(theta - n)``) it is ``int over the unoccluded set of w (N . w) dw``.

    Parameters
    ----------
    h0 : float
        The ``-`` side's clamped horizon angle (radians, ``<= 0``).
    h1 : float
        The ``+`` side's clamped horizon angle (radians, ``>= 0``).
    n : float
        The projected normal's angle ``gamma`` (radians).

    Returns
    -------
    b_V, b_t : float
        The components along ``V`` and ``t``.
    """
    cn, sn = math.cos(n), math.sin(n)

    def F(h):
        c, s = math.cos(h), math.sin(h)
        c3, s3 = c * c * c, s * s * s
        return -cn * c3 / 3.0 + sn * s3 / 3.0, cn * s3 / 3.0 + sn * (c3 / 3.0 - c)

    (v1, t1), (v0, t0) = F(h1), F(h0)
    return v1 + v0 + 2.0 * cn / 3.0, t1 + t0 + 4.0 * sn / 3.0


def normal_length_lerp(n_p: float, amount: float) -> float:
    """*Deviation* (XeGTAO: ``lerp(projectedNormalVecLength, 1, 0.05)``, "I can't figure out
    the slight overdarkening on high slopes, so I'm adding this fudge"): the slice's weight
    ``|n_p| + amount (1 - |n_p|)`` (``amount = 0``: the paper's ``|n_p|``).

    Parameters
    ----------
    n_p : float
        ``|n_p|``, the projected normal's length in ``[0, 1]``.
    amount : float
        The lerp amount toward 1, in ``[0, 1]`` (XeGTAO 0.05).

    Returns
    -------
    float
        The slice's weight.
    """
    return n_p + amount * (1.0 - n_p)


def small_radius_fade(R_px: float) -> float:
    """*Deviation* (XeGTAO, "fade out for small screen radii"): ``saturate((10 - R_px) / 100)
    / 2`` added to the sum of the slices' visibility before the mean (so up to ``0.045 /
    slices`` more visibility under 10 px).

    Parameters
    ----------
    R_px : float
        The projected radius in pixels.

    Returns
    -------
    float
        The visibility added to the slices' sum, in ``[0, 0.045]``.
    """
    return min(1.0, max(0.0, (10.0 - R_px) / 100.0)) * 0.5


def final_power(visibility: float, power: float) -> float:
    """*Deviation* (XeGTAO: ``max(0, pow(visibility, FinalValuePower))``, 2.2): the visibility
    raised to ``power`` (1: unchanged).

    Parameters
    ----------
    visibility : float
        The mean visibility over the slices.
    power : float
        The exponent (XeGTAO 2.2; 1 for the exact variant).

    Returns
    -------
    float
        The powered visibility (>= 0 unless ``power`` is 1).
    """
    if power == 1.0:
        return visibility
    return max(0.0, visibility) ** power


def visibility_floor(visibility: float, floor: float) -> float:
    """*Deviation* (XeGTAO 1.30: ``max(0.03, visibility)`` after the power, "disallow total
    occlusion"): the visibility raised to at least ``floor`` (0 for the exact variant: no
    floor).

    Parameters
    ----------
    visibility : float
        The visibility after :func:`final_power`.
    floor : float
        The floor, in ``[0, 1]`` (XeGTAO 0.03).

    Returns
    -------
    float
        ``max(visibility, floor)``.
    """
    return max(visibility, floor)


def clip_visibility(visibility: float) -> float:
    """*Deviation* (as XeGTAO's final denoise pass, "visibility for a single slice can be
    higher than 1"): the visibility clipped to [0, 1]. Eq. 10 integrates to 1 over an open
    hemisphere only in the limit of many slices; with a few, a slice whose normal leans toward
    it weighs more than 1 (an open plane 70 degrees off V gives 0.993-1.007 with 4 slices).

    Parameters
    ----------
    visibility : float
        The visibility after :func:`final_power` and :func:`visibility_floor`.

    Returns
    -------
    float
        The visibility in ``[0, 1]``.
    """
    return min(1.0, max(0.0, visibility))


def bent_normal(bent_sum: Vec3, N: Vec3) -> Vec3:
    """The bent normal: the slices' summed ``|n_p| (b_V V + b_t t)`` normalized, the cosine
    weighted mean unoccluded direction. ``N`` where the sum is 0 (no unoccluded direction).

    Parameters
    ----------
    bent_sum : tuple of 3 floats
        The slices' summed contributions (eye space).
    N : tuple of 3 floats
        The pixel's unit geometric normal, the fallback.

    Returns
    -------
    tuple of 3 floats
        The unit bent normal (eye space).
    """
    length = _norm(bent_sum)
    if not length > 0.0:
        return N
    return (bent_sum[0] / length, bent_sum[1] / length, bent_sum[2] / length)
