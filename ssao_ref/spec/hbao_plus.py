"""HBAO+'s N.V estimator, the plain specification: one pixel at a time, in gl_ssao's names.

:func:`ssao_ref.methods.hbao_plus.hbao_plus` is a vectorized schedule of this definition;
``tests/spec/test_hbao_plus_spec.py`` proves the two equal at every pixel of the built-in
scenes and of generated G-buffers. The estimator is the one of ``nvpro-samples/gl_ssao`` [1]_
(``hbao.frag.glsl``, its "classic" full-resolution path, and the uniforms ``ssao.cpp`` sets;
the shader says it is based on L. Bavoil's DeinterleavedTexturing sample), NVIDIA's public
sample of the N.V estimator of HBAO+ [2]_. For one pixel ``P`` (core: ``_pixel``):

1. ``RadiusPixels = RadiusToScreen / z_P`` with ``RadiusToScreen = R * 0.5 * projScale``:
   the radius projected at *half* size (:func:`disc_radius_px`); ``StepSizePixels =
   RadiusPixels / (NUM_STEPS + 1)`` (:func:`step_size_px`).
2. Per direction ``i`` the angle ``2 pi i / NUM_DIRECTIONS`` turned by the pixel's random
   rotation (:func:`~ssao_ref.spec.hbao.pixel_pattern`, the 4x4 tile); the first sample at
   ``RayPixels = jitter * StepSizePixels + 1`` pixel, then one step further per sample
   (:func:`ray_distance_px`), the offset rounded to whole texels (:func:`snapped_texel`).
3. ``S`` the point of that texel (its centre's ray at its depth), ``V = S - P``; per sample
   ``clamp(N.V / |V| - NDotVBias, 0, 1) * clamp(1 - |V|^2 / R^2, 0, 1)`` (:func:`ao_term`,
   gl_ssao's ``ComputeAO``).
4. ``AO = sum * AOMultiplier / (NUM_DIRECTIONS * NUM_STEPS)``, ``AOMultiplier = 1 / (1 -
   NDotVBias)`` (:func:`ao_multiplier`); the visibility ``clamp(1 - 2 AO, 0, 1)``
   (:func:`visibility_map`), raised to ``PowExponent``; the occlusion returned is 1 minus it
   (:func:`occlusion_from_visibility`).

Each deviation from gl_ssao is its own function: :func:`geometric_normal` (the G-buffer's
normal, not one reconstructed from depth), :func:`sample_is_ignored` (a texel outside the image
or empty contributes 0; gl_ssao reads clamp-to-edge and the far plane), :func:`first_jitter`
(our seeded tile's jitter mapped into gl_ssao's ``[0, 1)``). All arithmetic is float64 (Python
floats), the G-buffer's values read exactly whatever its dtype, in the order the fast kernel
uses, so that the two agree bit for bit in float64 (the tests check it).

:func:`hbao_plus_exact_limit` is what the estimator converges to as directions and steps grow, at
each pixel exactly (no sampling): the disc integral of the Notes of
:func:`ssao_ref.methods.hbao_plus.hbao_plus`, as a weighted sum over texels
(:func:`texel_weights`, the exact polar measure of each texel's cell). The ``hbao_plus_limit``
effect and :func:`ssao_ref.hbao_plus_limit` find the same limit the way they find every
method's, by doubling directions and steps until the image stops changing (fast, with an error
bar); this function is exact and slow (a Python loop over pixels), for tests and small images.

Names: ``P, S`` eye-space points (OpenGL eye space, the camera looks down -Z), ``z`` the depth
``-z_eye`` (> 0); ``N`` the normal; ``V = S - P``; screen offsets ``(dx, dy)`` in pixels, x
right, y down, pixel ``(y, x)`` centred at ``(x + 0.5, y + 0.5)``.

References
----------
.. [1] NVIDIA, nvpro-samples/gl_ssao: ``hbao.frag.glsl`` (``ComputeAO``, ``ComputeCoarseAO``,
   ``main``) and ``ssao.cpp`` (``Tweak``, ``prepareHbaoData``, ``initMisc``), 2014-2018.
.. [2] NVIDIA GameWorks, HBAO+ (GFSDK_SSAO), github.com/NVIDIAGameWorks/HBAOPlus.

Examples
--------
>>> import numpy as np
>>> from ssao_ref import Camera, gbuffer_from_depth
>>> gb = gbuffer_from_depth(np.full((6, 8), 3.0), Camera(8, 6))
>>> tr = hbao_plus_pixel(gb, 3, 4, radius=2.0, directions=4, steps=2, jitter=False, trace=True)
>>> tr.value  # a plane facing the camera: every N.V is 0
0.0
>>> [s.texel for s in tr.directions[0].samples]  # (y, x) read along phi = 0, to the right
[(3, 5), (3, 6)]
>>> tr.to_dict()["directions"][0]["samples"][0]["ignored"] is None  # plain JSON data
True
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields

import numpy as np

from .._validation import check_int
from ..methods.hbao_plus import HBAOPlusParams, check_hbao_plus_params
from ..raster.gbuffer import GBuffer
from ..scene.camera import Camera
from .hbao import direction_angles, eye_ray, nearest_pixel, pixel_pattern, plain_data

__all__ = [
    "hbao_plus_pixel",
    "hbao_plus_spec",
    "hbao_plus_exact_limit",
    "texel_weights",
    "circle_arcs",
    "texel_term",
    "PixelTrace",
    "DirectionTrace",
    "SampleTrace",
    "IGNORED",
    "disc_radius_px",
    "step_size_px",
    "first_jitter",
    "ray_distance_px",
    "snapped_texel",
    "sample_point",
    "geometric_normal",
    "sample_is_ignored",
    "ao_term",
    "ao_multiplier",
    "visibility_map",
    "occlusion_from_visibility",
]

#: Why a sample contributes 0 without being computed (:func:`sample_is_ignored`).
IGNORED = ("outside_image", "empty")

_P = HBAOPlusParams  # the defaults are HBAOPlusParams' fields, written once there


# ---------------------------------------------------------------------------- the trace
@dataclass(frozen=True)
class SampleTrace:
    """One sample ``k`` of one direction; ``None`` where undefined (an ignored sample).

    Parameters
    ----------
    k : int
        The step, ``0 .. steps - 1``.
    t_px : float
        ``RayPixels = 1 + (jitter + k) StepSizePixels``, the distance from P's centre (pixels).
    offset_px : tuple of 2 floats
        The exact screen offset ``t d = (dx, dy)`` (pixels, y down).
    texel : tuple of 2 ints or None
        ``(y, x)`` of the snapped texel; None outside the image.
    depth_read : float or None
        That texel's depth (inf: empty).
    S : tuple of 3 floats or None
        The texel's eye-space point.
    V_length : float or None
        ``|V| = |S - P|`` (eye-space units).
    NdotV : float or None
        ``N . V / |V|``, in ``[-1, 1]``.
    ndotv_clamped : float or None
        ``clamp(N.V / |V| - bias, 0, 1)``.
    falloff_clamped : float or None
        ``clamp(1 - |V|^2 / R^2, 0, 1)``.
    term : float
        The product of the two clamps, in ``[0, 1]``; 0 for an ignored sample.
    ignored : str or None
        None when the term is computed, else one of :data:`IGNORED`.
    """

    k: int  # 0..steps-1
    t_px: float  # RayPixels = 1 + (jitter + k) StepSizePixels
    offset_px: tuple[float, float]  # the exact offset t d = (dx, dy), px
    texel: tuple[int, int] | None  # (y, x) of the snapped texel; None outside the image
    depth_read: float | None  # that texel's depth (inf: empty)
    S: tuple[float, float, float] | None  # the texel's eye-space point
    V_length: float | None  # |V| = |S - P|
    NdotV: float | None  # N . V / |V|
    ndotv_clamped: float | None  # clamp(N.V / |V| - bias, 0, 1)
    falloff_clamped: float | None  # clamp(1 - |V|^2 / R^2, 0, 1)
    term: float  # their product; 0 for an ignored sample
    ignored: str | None  # None (computed) or one of IGNORED


@dataclass(frozen=True)
class DirectionTrace:
    """One direction ``i`` of the pixel.

    Parameters
    ----------
    i : int
        The direction, ``0 .. directions - 1``.
    phi_rad : float
        Its angle ``2 pi i / directions + rotation`` (radians).
    d : tuple of 2 floats
        The unit screen direction ``(cos phi, sin phi)`` (x right, y down).
    samples : tuple of SampleTrace
        The direction's samples, nearest first.
    sum : float
        The direction's sum of terms.
    """

    i: int  # 0..directions-1
    phi_rad: float  # 2 pi i / directions + rotation
    d: tuple[float, float]  # screen direction (cos phi, sin phi): x right, y down
    samples: tuple[SampleTrace, ...]
    sum: float  # the direction's sum of terms


@dataclass(frozen=True)
class PixelTrace:
    """Everything :func:`hbao_plus_pixel` computed for pixel ``(y, x)``.

    ``skipped`` is ``"empty"`` for an empty pixel (``value`` 0, no directions), else None.

    Parameters
    ----------
    y, x : int
        The pixel (row 0 at the top).
    params : dict
        The parameters (the fields of :class:`~ssao_ref.methods.hbao_plus.HBAOPlusParams`).
    rotation_rad : float
        The pixel's rotation of the direction set, in ``[0, 2 pi / directions)`` (radians).
    jitter : float
        gl_ssao's ``Rand.z`` in ``[0, 1)`` (:func:`first_jitter`).
    z_P : float
        The pixel's depth (inf: empty).
    P : tuple of 3 floats or None
        The pixel's eye-space point; None when empty.
    N : tuple of 3 floats or None
        The G-buffer's unit normal (:func:`geometric_normal`); None when empty.
    R_px : float or None
        ``RadiusPixels``, the half-size projected radius (pixels), clamped to
        ``max_radius_px``; None when empty.
    step_px : float or None
        ``StepSizePixels = R_px / (steps + 1)``; None when empty.
    skipped : str or None
        ``"empty"`` or None.
    directions : tuple of DirectionTrace
        Every direction (empty when skipped).
    sum : float
        The sum of terms over directions and steps.
    scale : float
        ``AOMultiplier / (directions steps)``.
    AO : float
        ``sum * scale``.
    visibility : float
        ``clamp(1 - 2 AO, 0, 1)``.
    visibility_pow : float
        ``visibility ** power``.
    value : float
        The occlusion ``1 - visibility_pow``, in ``[0, 1]``.
    """

    y: int
    x: int
    params: dict  # HBAOPlusParams' fields
    rotation_rad: float  # the pixel's rotation of the direction set
    jitter: float  # gl_ssao's Rand.z, in [0, 1) (first_jitter)
    z_P: float  # the pixel's depth (inf: empty)
    P: tuple[float, float, float] | None
    N: tuple[float, float, float] | None  # the G-buffer's normal (geometric_normal)
    R_px: float | None  # RadiusPixels: the half-size projected radius, clamped
    step_px: float | None  # StepSizePixels = R_px / (steps + 1)
    skipped: str | None
    directions: tuple[DirectionTrace, ...]
    sum: float  # the sum over directions and steps
    scale: float  # AOMultiplier / (directions steps)
    AO: float  # sum * scale
    visibility: float  # clamp(1 - 2 AO, 0, 1)
    visibility_pow: float  # visibility ** power
    value: float  # the occlusion, 1 - visibility_pow

    def to_dict(self) -> dict:
        """The trace as plain JSON-able data (dicts, lists, numbers, strings, ``None``; also
        ``None`` for a non-finite float)."""
        return plain_data(self)

    def rows(self) -> list[dict]:
        """One flat dict per sample (the direction's ``i``, ``phi_rad`` first), for a table."""
        return [{"i": dt.i, "phi_rad": dt.phi_rad, **plain_data(s)}
                for dt in self.directions for s in dt.samples]


# ---------------------------------------------------------------------------- public
def hbao_plus_pixel(gbuffer: GBuffer, y: int, x: int, *, radius=_P.radius,
                    directions=_P.directions, steps=_P.steps, ndotv_bias=_P.ndotv_bias,
                    power=_P.power, jitter=_P.jitter, seed=_P.seed, layer=_P.layer,
                    max_radius_px=_P.max_radius_px, trace=False):
    """HBAO+'s N.V estimator at one pixel: the plain specification of
    :func:`ssao_ref.methods.hbao_plus.hbao_plus`.

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    y, x : int
        The pixel (row 0 at the top), inside the image.
    radius, directions, steps, ndotv_bias, power, jitter, seed, layer, max_radius_px
        As :func:`~ssao_ref.methods.hbao_plus.hbao_plus` (validated by
        :class:`~ssao_ref.methods.hbao_plus.HBAOPlusParams`).
    trace : bool
        Return the :class:`PixelTrace` instead of the value.

    Returns
    -------
    occlusion : float
        In [0, 1]; or, with ``trace=True``, the :class:`PixelTrace` whose ``value`` it is.
    """
    p = _checked(gbuffer, dict(radius=radius, directions=directions, steps=steps,
                               ndotv_bias=ndotv_bias, power=power, jitter=jitter, seed=seed,
                               layer=layer, max_radius_px=max_radius_px))
    y, x = _checked_pixel(gbuffer, y, x)
    return _pixel(_View.of(gbuffer, p.layer), y, x, p, trace)


def hbao_plus_spec(gbuffer: GBuffer, *, pixels=None, **params) -> np.ndarray:
    """:func:`hbao_plus_pixel` at every pixel: ``(H, W)`` float64 occlusion.

    Slow (a Python loop over pixels, directions and steps): for tests at small sizes. float64
    whatever the G-buffer's dtype (the specification's value, not rounded).

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    pixels : (H, W) bool array, optional
        The pixels computed (the others are 0); default all.
    **params
        :func:`~ssao_ref.methods.hbao_plus.hbao_plus`'s keyword arguments.

    Returns
    -------
    occlusion : (H, W) float64 array
        In ``[0, 1]``, 0 where empty or not computed.
    """
    p = _checked(gbuffer, params)
    pixels = _checked_mask(gbuffer, pixels)
    view = _View.of(gbuffer, p.layer)
    out = np.zeros(gbuffer.shape, dtype=np.float64)
    for y, x in np.ndindex(*gbuffer.shape):
        if pixels is None or pixels[y, x]:
            out[y, x] = _pixel(view, y, x, p, False)
    return out


def hbao_plus_exact_limit(gbuffer: GBuffer, *, radius=_P.radius, ndotv_bias=_P.ndotv_bias,
                    power=_P.power, layer=_P.layer, max_radius_px=_P.max_radius_px,
                    pixels=None) -> np.ndarray:
    """What :func:`~ssao_ref.methods.hbao_plus.hbao_plus` converges to as ``directions`` and
    ``steps`` grow: ``(H, W)`` float64 occlusion, computed exactly (no sampling).

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    radius, ndotv_bias, power, layer, max_radius_px
        As :func:`~ssao_ref.methods.hbao_plus.hbao_plus` (the limit does not depend on
        ``directions``, ``steps``, ``jitter`` or ``seed``).
    pixels : (H, W) bool, optional
        Compute only these pixels (the others are 0).

    Returns
    -------
    occlusion : (H, W) float64
        The limit occlusion in ``[0, 1]``, 0 where empty or not computed.

    Notes
    -----
    As the directions and steps grow the mean of the terms is a Riemann sum of
    ``(1 / (2 pi R_px)) int_0^{2 pi} int_1^{1 + R_px} F(t, phi) dt dphi`` (the Notes of
    :func:`~ssao_ref.methods.hbao_plus.hbao_plus`), ``F`` the term of the texel that the offset
    ``t (cos phi, sin phi)`` rounds to: a sum over texels ``q`` of ``w_q F_q``, ``w_q`` the
    polar measure of the part of ``q``'s cell in the annulus (:func:`texel_weights`). The limit
    occlusion is ``1 - clamp(1 - 2 AOMultiplier sum_q w_q F_q, 0, 1)^power``.
    """
    p = _checked(gbuffer, dict(radius=radius, ndotv_bias=ndotv_bias, power=power, layer=layer,
                               max_radius_px=max_radius_px))
    pixels = _checked_mask(gbuffer, pixels)
    view = _View.of(gbuffer, p.layer)
    out = np.zeros(gbuffer.shape, dtype=np.float64)
    neg_inv_R2 = -1.0 / (p.radius * p.radius)
    for y, x in np.ndindex(*gbuffer.shape):
        if pixels is not None and not pixels[y, x]:
            continue
        z_P = float(view.depth[y, x])
        if not _is_depth(z_P):
            continue
        R_px = disc_radius_px(p.radius, z_P, view.camera.focal_px, p.max_radius_px)
        P, N = _point_and_normal(view, y, x, z_P)
        oy, ox, w = texel_weights(R_px)
        total = 0.0
        for dy, dx, wq in zip(oy.tolist(), ox.tolist(), w.tolist()):
            q = snapped_texel(y, x, (dx, dy), view.depth.shape)
            total += wq * _texel_term(view, y, x, q, P, N, p.ndotv_bias, neg_inv_R2)[0]
        vis = visibility_map(total * ao_multiplier(p.ndotv_bias))
        out[y, x] = occlusion_from_visibility(vis, p.power)[1]
    return out


def texel_term(gbuffer: GBuffer, y: int, x: int, qy: int, qx: int, *, radius=_P.radius,
               ndotv_bias=_P.ndotv_bias, layer=_P.layer) -> float:
    """The term of pixel ``(y, x)``'s sample at texel ``(qy, qx)`` (:func:`ao_term`; 0 for a
    texel outside the image or empty, :func:`sample_is_ignored`); ``(y, x)`` must be covered.
    What :func:`hbao_plus_exact_limit` weighs; public for the convergence tests.

    Parameters
    ----------
    gbuffer : GBuffer
        The G-buffer (float32 or float64).
    y, x : int
        The pixel, covered in ``layer``.
    qy, qx : int
        The texel read (may lie outside the image: the term is then 0).
    radius : float
        ``R``, the eye-space radius (> 0).
    ndotv_bias : float
        gl_ssao's ``NDotVBias``, in ``[0, 1)``.
    layer : int
        The G-buffer layer evaluated.

    Returns
    -------
    float
        The sample's term in ``[0, 1]``.
    """
    p = _checked(gbuffer, dict(radius=radius, ndotv_bias=ndotv_bias, layer=layer))
    y, x = _checked_pixel(gbuffer, y, x)
    view = _View.of(gbuffer, p.layer)
    z_P = float(view.depth[y, x])
    if not _is_depth(z_P):
        raise ValueError(f"pixel {(y, x)} of layer {p.layer} is empty")
    P, N = _point_and_normal(view, y, x, z_P)
    h, w = gbuffer.shape
    q = (int(qy), int(qx)) if 0 <= qy < h and 0 <= qx < w else None
    return _texel_term(view, y, x, q, P, N, p.ndotv_bias, -1.0 / (p.radius * p.radius))[0]


def _checked(gbuffer, params: dict) -> HBAOPlusParams:
    """The parameters, validated once, as the fast kernel validates them."""
    if not isinstance(gbuffer, GBuffer):
        raise TypeError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    known = {f.name for f in fields(HBAOPlusParams)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"unknown HBAO+ parameter(s) {unknown}; known: {sorted(known)}")
    p = HBAOPlusParams(**params)
    check_hbao_plus_params(gbuffer, p)
    return p


def _checked_pixel(gbuffer, y, x) -> tuple[int, int]:
    h, w = gbuffer.shape
    return (check_int(y, "y", minimum=0, maximum=h - 1), check_int(x, "x", minimum=0, maximum=w - 1))


def _checked_mask(gbuffer, pixels):
    if pixels is None:
        return None
    pixels = np.asarray(pixels)
    if pixels.dtype != bool or pixels.shape != gbuffer.shape:
        raise ValueError(f"pixels must be a {gbuffer.shape} bool mask, got {pixels.dtype} "
                         f"{pixels.shape}")
    return pixels


@dataclass(frozen=True)
class _View:
    """The evaluated layer: its depth (the buffer that is sampled), normals, camera."""

    depth: np.ndarray  # (H, W), inf where empty
    normal: np.ndarray  # (H, W, 3)
    camera: Camera

    @classmethod
    def of(cls, gbuffer: GBuffer, layer: int) -> _View:
        return cls(gbuffer.depth[layer], gbuffer.normal[layer], gbuffer.camera)


# ---------------------------------------------------------------------------- one pixel
def _is_depth(z) -> bool:
    """A depth of a point in front of the eye: finite and > 0 (inf marks an empty pixel)."""
    return math.isfinite(z) and z > 0.0


def _point_and_normal(view: _View, y: int, x: int, z_P: float):
    dir_P = eye_ray(view.camera, x + 0.5, y + 0.5)
    P = (dir_P[0] * z_P, dir_P[1] * z_P, dir_P[2] * z_P)
    N = geometric_normal(view.normal, y, x)
    return P, N


def _texel_term(view: _View, y, x, q, P, N, bias, neg_inv_R2):
    """``(term, z_read, S, |V|, N.V/|V|, clamp 1, clamp 2, ignored)`` of the texel ``q``."""
    z_read = float(view.depth[q]) if q is not None else None
    ignored = sample_is_ignored(q, z_read)
    if ignored is not None:
        return 0.0, z_read, None, None, None, None, None, ignored
    S = sample_point(view.camera, q, z_read)
    V_length, NdotV, c1, c2, term = ao_term(P, N, S, bias, neg_inv_R2)
    return term, z_read, S, V_length, NdotV, c1, c2, None


def _pixel(view: _View, y: int, x: int, p: HBAOPlusParams, trace: bool):
    """The core: pixel ``(y, x)``'s occlusion (or its :class:`PixelTrace`)."""
    cam = view.camera
    rotation, hbao_jitter = pixel_pattern(cam, y, x, p.directions, jitter=p.jitter, seed=p.seed)
    jitter = first_jitter(hbao_jitter)
    z_P = float(view.depth[y, x])
    scale = ao_multiplier(p.ndotv_bias) / (p.directions * p.steps)
    pixel = dict(y=y, x=x, params={f.name: getattr(p, f.name) for f in fields(p)},
                 rotation_rad=rotation, jitter=jitter, z_P=z_P, scale=scale)
    if not _is_depth(z_P):  # our convention: an empty pixel has occlusion 0
        if not trace:
            return 0.0
        return PixelTrace(**pixel, P=None, N=None, R_px=None, step_px=None, skipped="empty",
                          directions=(), sum=0.0, AO=0.0, visibility=1.0, visibility_pow=1.0,
                          value=0.0)
    P, N = _point_and_normal(view, y, x, z_P)
    if not all(math.isfinite(c) for c in N):
        raise ValueError(f"the normal of covered pixel {(y, x)} is not finite: {N}")
    # main: "Compute projection of disk of radius control.R into screen space"
    R_px = disc_radius_px(p.radius, z_P, cam.focal_px, p.max_radius_px)
    step = step_size_px(R_px, p.steps)
    neg_inv_R2 = -1.0 / (p.radius * p.radius)  # gl_ssao's NegInvR2
    shape = view.depth.shape

    total = 0.0
    direction_traces = []
    for i, phi in enumerate(direction_angles(p.directions, rotation)):
        d = (math.cos(phi), math.sin(phi))  # screen: x right, y down
        sample_traces = []
        direction_sum = 0.0
        for k in range(p.steps):
            t = ray_distance_px(k, jitter, step)
            offset = (t * d[0], t * d[1])
            q = snapped_texel(y, x, offset, shape)
            term, z_read, S, V_length, NdotV, c1, c2, ignored = _texel_term(
                view, y, x, q, P, N, p.ndotv_bias, neg_inv_R2)
            total += term  # "AO += ComputeAO(ViewPosition, ViewNormal, S)"
            direction_sum += term
            if trace:
                sample_traces.append(SampleTrace(
                    k=k, t_px=t, offset_px=offset, texel=q, depth_read=z_read, S=S,
                    V_length=V_length, NdotV=NdotV, ndotv_clamped=c1, falloff_clamped=c2,
                    term=term, ignored=ignored))
        if trace:
            direction_traces.append(DirectionTrace(i=i, phi_rad=phi, d=d,
                                                   samples=tuple(sample_traces),
                                                   sum=direction_sum))
    AO = total * scale  # "AO *= control.AOMultiplier / (NUM_DIRECTIONS * NUM_STEPS)"
    vis = visibility_map(AO)
    vis_pow, value = occlusion_from_visibility(vis, p.power)
    if not trace:
        return value
    return PixelTrace(**pixel, P=P, N=N, R_px=R_px, step_px=step, skipped=None,
                      directions=tuple(direction_traces), sum=total, AO=AO, visibility=vis,
                      visibility_pow=vis_pow, value=value)


# ---------------------------------------------------------------------------- the steps
def disc_radius_px(radius: float, z_P: float, focal_px: float,
                   max_radius_px: float | None) -> float:
    """gl_ssao's ``RadiusPixels = RadiusToScreen / z_P`` with ``RadiusToScreen = R * 0.5 *
    projScale`` (``ssao.cpp``, ``prepareHbaoData``; ``projScale = height / (2 tan(fov / 2))``,
    our ``focal_px``): the sphere of radius ``R`` projected at **half** its size,
    ``0.5 R f / z_P``. *Option*: clamped to ``max_radius_px`` when given (gl_ssao does not
    clamp). There is no early-out: gl_ssao samples from 1 px on whatever the radius.

    Parameters
    ----------
    radius : float
        ``R``, the eye-space radius (> 0).
    z_P : float
        P's depth (> 0).
    focal_px : float
        The camera's focal length in pixels (``projScale``).
    max_radius_px : float or None
        The clamp in pixels, or None for none.

    Returns
    -------
    float
        ``RadiusPixels`` (pixels).
    """
    R_px = 0.5 * radius * focal_px / z_P
    return R_px if max_radius_px is None else min(R_px, max_radius_px)


def step_size_px(R_px: float, steps: int) -> float:
    """``StepSizePixels = RadiusPixels / (NUM_STEPS + 1)`` (``ComputeCoarseAO``: "so that the
    farthest samples are not fully attenuated").

    Parameters
    ----------
    R_px : float
        ``RadiusPixels`` (:func:`disc_radius_px`).
    steps : int
        ``NUM_STEPS``, the samples per direction (>= 1).

    Returns
    -------
    float
        ``StepSizePixels`` (pixels).
    """
    return R_px / (steps + 1)


def first_jitter(hbao_jitter: float) -> float:
    """*Deviation* (the pattern): gl_ssao's ``Rand.z`` is a Mersenne-twister draw in
    ``[0, 1)`` per entry of its 4x4 random texture (``ssao.cpp``, ``initMisc``); ours is the
    entry's jitter of :func:`~ssao_ref.methods.hbao.rotation_tile` (a seeded, stratified 4x4
    tile, values in ``(0, 1]``, 1/2 without jitter) mapped to ``1 - jitter`` in ``[0, 1)``
    (1/2 stays 1/2). The rotations are that tile's too, in ``[0, 2 pi / directions)`` as
    gl_ssao draws them.

    Parameters
    ----------
    hbao_jitter : float
        The tile entry's jitter in ``(0, 1]`` (:func:`~ssao_ref.spec.hbao.pixel_pattern`).

    Returns
    -------
    float
        ``Rand.z`` in ``[0, 1)``.
    """
    return 1.0 - hbao_jitter


def ray_distance_px(k: int, jitter: float, step: float) -> float:
    """Sample ``k = 0..steps-1`` at ``RayPixels = 1 + (jitter + k) StepSizePixels`` from P's
    centre (``ComputeCoarseAO``: "Jitter starting sample within the first step",
    ``RayPixels = Rand.z * StepSizePixels + 1.0``, then ``RayPixels += StepSizePixels``;
    written here in closed form, which the fast kernel computes in the same operations).

    Parameters
    ----------
    k : int
        The step, ``0 .. steps - 1``.
    jitter : float
        ``Rand.z`` in ``[0, 1)`` (:func:`first_jitter`).
    step : float
        ``StepSizePixels`` (:func:`step_size_px`).

    Returns
    -------
    float
        ``RayPixels`` (pixels, >= 1).
    """
    return 1.0 + (jitter + k) * step


def snapped_texel(y: int, x: int, offset: tuple[float, float],
                  shape: tuple[int, int]) -> tuple[int, int] | None:
    """``SnappedUV = round(RayPixels * Direction) * InvFullResolution + FullResUV``: the texel
    at P's pixel plus the offset rounded to whole pixels (an exact half to the even one, as
    :func:`numpy.rint`; GLSL leaves the direction of a half open). ``None`` when that texel is
    outside the image. As ``t >= 1``, the offset never rounds to P's own texel.

    Parameters
    ----------
    y, x : int
        P's pixel.
    offset : tuple of 2 floats
        The screen offset ``(dx, dy)`` (pixels, y down).
    shape : tuple of 2 ints
        The image's ``(H, W)``.

    Returns
    -------
    tuple of 2 ints or None
        ``(y, x)`` of the texel, or None outside the image.
    """
    return nearest_pixel(y, x, offset, shape)


def sample_point(camera: Camera, q: tuple[int, int], z_read: float):
    """``S = FetchViewPos(SnappedUV)``: the point of texel ``q`` at its depth, on the ray
    through the texel's centre (the snapped UV is that centre, so the read is exact: no
    sub-pixel correction is needed, unlike :mod:`ssao_ref.spec.hbao`).

    Parameters
    ----------
    camera : Camera
        The G-buffer's camera.
    q : tuple of 2 ints
        ``(y, x)`` of the texel.
    z_read : float
        Its (finite, positive) depth.

    Returns
    -------
    tuple of 3 floats
        ``S``, eye space.
    """
    ray = eye_ray(camera, q[1] + 0.5, q[0] + 0.5)
    return (ray[0] * z_read, ray[1] * z_read, ray[2] * z_read)


def geometric_normal(normal: np.ndarray, y: int, x: int):
    """*Deviation* (the normal): the G-buffer's geometric normal of pixel ``(y, x)``. gl_ssao's
    classic path reconstructs it from depth (``ReconstructNormal``: the cross product of the
    shorter one-sided differences to the four neighbours), its cache-aware path reads a view
    normal texture; the project's convention is the geometric normal of the G-buffer, which
    the reconstruction approximates (equal on a plane, off across creases and silhouettes).

    Parameters
    ----------
    normal : (H, W, 3) array
        The evaluated layer's unit eye-space normals.
    y, x : int
        The pixel.

    Returns
    -------
    tuple of 3 floats
        ``N``, as float64.
    """
    return tuple(float(c) for c in normal[y, x])


def sample_is_ignored(texel, z_read) -> str | None:
    """*Deviation* (reads off the surface): why a sample's term is 0 without being computed,
    one of :data:`IGNORED`, or None.

    - ``"outside_image"``: the snapped texel is outside the image. gl_ssao's depth texture is
      ``GL_CLAMP_TO_EDGE``: it reads the edge texel's depth and places it at the unclamped
      screen point, a point that lies on no surface. Ours counts 0: nothing is known there (a
      term is added, not maximised, so 0 is "no evidence of occlusion"); on a plane this keeps
      the exact 0 up to the image border.
    - ``"empty"``: the texel is empty (depth inf). gl_ssao reads the far plane's depth (the
      depth buffer is cleared to it), ``|V| >= R`` there whenever the far plane lies more than
      ``R`` behind P, so its falloff, and its term, is 0: ours gives 0 directly.

    A sample behind the eye does not arise: every sample is a texel's own point at its own
    depth (> 0), and the sphere may hold the eye (``R > z_P``) without harm to ``N.V / |V|``.

    Parameters
    ----------
    texel : tuple of 2 ints or None
        The snapped texel (:func:`snapped_texel`), None outside the image.
    z_read : float or None
        Its depth (inf: empty); None outside the image.

    Returns
    -------
    str or None
        The reason, or None when the term is computed.
    """
    if texel is None:
        return "outside_image"
    if not _is_depth(z_read):
        return "empty"
    return None


def ao_term(P, N, S, bias: float, neg_inv_R2: float):
    """gl_ssao's ``ComputeAO(P, N, S)``: ``V = S - P``, ``N.V / |V|`` (as ``dot(N, V) *
    1 / sqrt(V.V)``, written ``N.V / sqrt(V.V)``), the term ``clamp(N.V / |V| - bias, 0, 1) *
    clamp(1 + V.V NegInvR2, 0, 1)`` with ``NegInvR2 = -1 / R^2`` (the falloff ``1 - |V|^2 /
    R^2``). Returns ``(|V|, N.V / |V|, the first clamp, the second, the term)``; the fast
    kernel does the same float64 operations in the same order.

    Parameters
    ----------
    P : tuple of 3 floats
        The pixel's eye-space point.
    N : tuple of 3 floats
        Its unit normal.
    S : tuple of 3 floats
        The sample's eye-space point (``S != P``).
    bias : float
        ``NDotVBias``, in ``[0, 1)``.
    neg_inv_R2 : float
        ``NegInvR2 = -1 / R^2``.

    Returns
    -------
    tuple of 5 floats
        ``(|V|, N.V / |V|, clamp(N.V / |V| - bias, 0, 1), clamp(1 + V.V NegInvR2, 0, 1),
        term)``.
    """
    Vx, Vy, Vz = S[0] - P[0], S[1] - P[1], S[2] - P[2]
    VdotV = Vx * Vx + Vy * Vy + Vz * Vz
    V_length = math.sqrt(VdotV)
    NdotV = (N[0] * Vx + N[1] * Vy + N[2] * Vz) / V_length
    c1 = min(max(NdotV - bias, 0.0), 1.0)
    c2 = min(max(VdotV * neg_inv_R2 + 1.0, 0.0), 1.0)
    return V_length, NdotV, c1, c2, c1 * c2


def ao_multiplier(bias: float) -> float:
    """``AOMultiplier = 1 / (1 - NDotVBias)`` (``ssao.cpp``, ``prepareHbaoData``): a sample
    straight along ``N`` then adds 1 whatever the bias.

    Parameters
    ----------
    bias : float
        ``NDotVBias``, in ``[0, 1)``.

    Returns
    -------
    float
        ``AOMultiplier`` (>= 1).
    """
    return 1.0 / (1.0 - bias)


def visibility_map(AO: float) -> float:
    """``clamp(1.0 - AO * 2.0, 0, 1)`` (``ComputeCoarseAO``'s return): gl_ssao's visibility.

    Parameters
    ----------
    AO : float
        The scaled sum of terms (>= 0).

    Returns
    -------
    float
        The visibility in ``[0, 1]``.
    """
    return min(max(1.0 - AO * 2.0, 0.0), 1.0)


def occlusion_from_visibility(visibility: float, power: float) -> tuple[float, float]:
    """``pow(AO, PowExponent)`` of gl_ssao's ``main`` (its ``AO`` is the visibility), and our
    convention's occlusion ``1 - visibility^power``: returns both. ``0 ** 0`` is 1.

    Parameters
    ----------
    visibility : float
        gl_ssao's visibility in ``[0, 1]`` (:func:`visibility_map`).
    power : float
        ``PowExponent`` (>= 0).

    Returns
    -------
    visibility_pow : float
        ``visibility ** power``.
    occlusion : float
        ``1 - visibility_pow``.
    """
    vis_pow = visibility ** power
    return vis_pow, 1.0 - vis_pow


# ---------------------------------------------------------------------------- the limit
def _acos_antiderivative(c: float, t: float) -> float:
    """``int acos(c / t) dt = t acos(c / t) - c ln(t + sqrt(t^2 - c^2))`` (``t >= |c|``)."""
    return t * math.acos(c / t) - c * math.log(t + math.sqrt(max(t * t - c * c, 0.0)))


def _asin_antiderivative(c: float, t: float) -> float:
    """``int asin(c / t) dt = t asin(c / t) + c ln(t + sqrt(t^2 - c^2))`` (``t >= |c|``)."""
    return t * math.asin(c / t) + c * math.log(t + math.sqrt(max(t * t - c * c, 0.0)))


def circle_arcs(t: float):
    """The arcs of the circle of radius ``t`` (px, about P's centre) between the angles where
    its rounded offset ``(rint(t cos phi), rint(t sin phi))`` changes: a list of
    ``(phi_start, phi_end, (dy, dx), start_kind, end_kind)``, ``phi`` increasing from the first
    boundary, the last arc ending at the first boundary plus ``2 pi``; a kind is
    ``(family, c, branch)``: the angle where ``t cos phi`` (family ``"x"``) or ``t sin phi``
    (``"y"``) equals ``c = n + 1/2``, on the branch ``+`` or ``-`` (see :func:`texel_weights`).

    Parameters
    ----------
    t : float
        The circle's radius (pixels, > 1/2).

    Returns
    -------
    list of tuple
        The arcs, as described above.
    """
    bounds = []
    n_max = int(math.floor(t - 0.5))
    for n in range(-n_max - 1, n_max + 1):
        c = n + 0.5
        if abs(c) >= t:
            continue
        a = math.acos(c / t)
        bounds.append((a, ("x", c, "+")))
        bounds.append((2.0 * math.pi - a, ("x", c, "-")))
        s = math.asin(c / t)
        bounds.append((s + 2.0 * math.pi if s < 0 else s, ("y", c, "+")))
        bounds.append((math.pi - s, ("y", c, "-")))
    bounds.sort(key=lambda b: b[0])
    arcs = []
    for j, (phi0, kind0) in enumerate(bounds):
        phi1, kind1 = bounds[(j + 1) % len(bounds)]
        if j + 1 == len(bounds):
            phi1 += 2.0 * math.pi
        mid = 0.5 * (phi0 + phi1)
        dxy = (round(t * math.sin(mid)), round(t * math.cos(mid)))
        arcs.append((phi0, phi1, dxy, kind0, kind1))
    return arcs


def _boundary_integral(kind, a: float, b: float, wrap: bool) -> float:
    """``int_a^b phi(t) dt`` of one boundary angle ``phi(t)`` (its kind from
    :func:`circle_arcs`); ``wrap`` adds ``2 pi`` (the end of the last arc)."""
    family, c, branch = kind
    width = b - a
    if family == "x":
        A = _acos_antiderivative(c, b) - _acos_antiderivative(c, a)
        value = A if branch == "+" else 2.0 * math.pi * width - A
    else:
        A = _asin_antiderivative(c, b) - _asin_antiderivative(c, a)
        if branch == "+":
            value = A + (2.0 * math.pi * width if c < 0 else 0.0)
        else:
            value = math.pi * width - A
    return value + (2.0 * math.pi * width if wrap else 0.0)


def texel_weights(R_px: float):
    """The converged weight of every texel offset: ``(dy, dx, w)``, ``(n,)`` arrays each.

    ``w_q = (1 / (2 pi R_px)) int int_{t in [1, 1 + R_px]} [rint(t cos phi), rint(t sin phi)
    = q] dt dphi``: the polar measure (``dt dphi = dA / |p|``) of the part of texel ``q``'s
    cell (the offsets that round to it) inside the annulus ``1 <= |p| <= 1 + R_px``, over the
    annulus' own measure ``2 pi R_px``; the weights sum to 1.

    Computed exactly: between consecutive radii where the arcs change (the circle touches a
    line ``x or y = n + 1/2``, ``t = |n + 1/2|``, or passes a corner, ``t = |(n + 1/2, m +
    1/2)|``), each arc is bounded by angles ``acos(c / t)``, ``asin(c / t)`` (and their
    reflections), whose integrals in ``t`` have closed forms (``_acos_antiderivative``).

    Parameters
    ----------
    R_px : float
        The disc's radius ``RadiusPixels`` (pixels, > 0).

    Returns
    -------
    dy, dx : (n,) int64 arrays
        The texel offsets from P's pixel.
    w : (n,) float64 array
        Their weights, summing to 1.

    Examples
    --------
    >>> dy, dx, w = texel_weights(3.0)
    >>> round(float(w.sum()), 12)
    1.0
    """
    dy, dx, w = _texel_weights(float(R_px))
    return dy.copy(), dx.copy(), w.copy()


@functools.lru_cache(maxsize=256)
def _texel_weights(R_px: float):
    """:func:`texel_weights`, cached (the pixels of a plane facing the camera share ``R_px``);
    the arrays are read-only."""
    t0, t1 = 1.0, 1.0 + R_px
    radii = {t0, t1}
    m = int(math.ceil(t1)) + 1
    for n in range(-m, m):
        c = n + 0.5
        if t0 < abs(c) < t1:
            radii.add(abs(c))
        for k in range(-m, m):
            r = math.hypot(c, k + 0.5)
            if t0 < r < t1:
                radii.add(r)
    radii = sorted(radii)
    weights: dict[tuple[int, int], float] = {}
    for a, b in zip(radii[:-1], radii[1:]):
        if not b > a:
            continue
        arcs = circle_arcs(0.5 * (a + b))
        for j, (_, _, dxy, kind0, kind1) in enumerate(arcs):
            measure = (_boundary_integral(kind1, a, b, j + 1 == len(arcs))
                       - _boundary_integral(kind0, a, b, False))
            weights[dxy] = weights.get(dxy, 0.0) + measure
    keys = sorted(weights)
    scale = 1.0 / (2.0 * math.pi * R_px)
    dy = np.array([k[0] for k in keys], dtype=np.int64)
    dx = np.array([k[1] for k in keys], dtype=np.int64)
    w = np.array([weights[k] * scale for k in keys])
    for a in (dy, dx, w):
        a.flags.writeable = False
    return dy, dx, w
