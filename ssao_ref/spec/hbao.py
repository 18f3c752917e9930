"""HBAO, the plain specification: one pixel at a time, in the lecture's names.

:func:`ssao_ref.hbao` (``ssao_ref/methods/hbao.py``) is a vectorized, cache-tuned schedule of
this definition; ``tests/spec/test_hbao_spec.py`` proves the two equal at every pixel of the
built-in scenes and of generated G-buffers. This module is written from the lecture's
"Horizon-Based AO" slides (VGP353 week 9; Bavoil, Sainz & Dimitrov 2008 [1]_) and from the
documented statement of the algorithm: the Notes of :func:`ssao_ref.hbao` and the docstring of
:func:`ssao_ref.methods.hbao.rotation_tile`. For one pixel ``P`` (core: ``_pixel``):

1. ``R_px = R f / z_P`` (``f`` the focal length in pixels), clamped to ``max_radius_px``;
   ``R_px < 1`` gives 0; ``step = R_px / steps`` (slide "project that sphere into screen space").
2. The pixel's rotation and jitter from the 4x4 tile (:func:`pixel_pattern`); the directions
   ``phi_i = 2 pi i / directions + rotation``; sample ``k = 1..steps`` at the screen distance
   ``t_k = (k - 1 + jitter) step`` (slide "rotate sampling directions, jitter samples").
3. A sample reads the depth of the pixel nearest to the exact screen point, moved to that point
   along P's tangent plane; ``S`` is the point seen there, ``H = S - P``,
   ``sin(theta_H) = H_z / |H|`` (slide "Calculate two angles").
4. ``T`` is P's tangent plane's line in the slice, ``sin(theta_T) = T_z / |T|``; the bias is
   added to the angle, capped at the zenith; ``AO = sin(theta_H) - sin(theta_T + bias)``.
5. The slide's update, ``if AO > AO_prev: WAO += W(r) (AO - AO_prev); AO_prev = AO``, with
   ``r = |S - P| / R``, ``W(r) = 1 - r^2`` (1 without attenuation), for every sample that is
   not ignored; the occlusion is the mean of the directions' ``WAO``, clipped to [0, 1].

Each deviation from the slides, and each detail the Notes leave open, is its own function:
:func:`edge_on_clamp`, :func:`nearest_pixel`, :func:`subpixel_correction`,
:func:`sample_is_ignored`, :func:`biased_tangent_sine`, :func:`horizon_rises`,
:func:`clip_mean`. All arithmetic is float64 (Python floats; a 3-vector is a tuple of three),
the G-buffer's values read exactly, whatever its dtype.

Names: ``P, S`` eye-space points (OpenGL eye space, the camera looks down -Z), ``z`` the depth
``-z_eye`` (> 0); ``N`` the geometric normal; ``T`` the tangent, ``H = S - P``; screen points
``(x, y)`` in pixels, x right, y down, pixel ``(y, x)`` centred at ``(x + 0.5, y + 0.5)``;
``dir_P`` the eye ray ``(u, v, -1)`` through P's centre, so that ``P = z_P dir_P``.

:func:`hbao_pixel` with ``trace=True`` returns a :class:`PixelTrace`: every quantity of every
direction (:class:`DirectionTrace`) and sample (:class:`SampleTrace`), for ``ssao_ref.explain``;
``to_dict()`` gives plain JSON (floats, lists, ``None`` for undefined or non-finite values).

Scope: one sampled layer (``sample_layers=1``). The multi-layer choice is specified in
:mod:`ssao_ref.spec.multilayer`.

References
----------
.. [1] L. Bavoil, M. Sainz, R. Dimitrov. Image-space horizon-based ambient occlusion.
   ACM SIGGRAPH 2008 Talks.

Examples
--------
>>> import numpy as np
>>> from ssao_ref import Camera, gbuffer_from_depth
>>> gb = gbuffer_from_depth(np.full((6, 8), 3.0), Camera(8, 6))
>>> tr = hbao_pixel(gb, 3, 4, radius=1.0, directions=4, steps=2, angle_bias_deg=0.0,
...                 jitter=False, trace=True)
>>> abs(tr.value) < 1e-12  # a plane facing the camera is open
True
>>> [s.pixel for s in tr.directions[0].samples]  # (y, x) read along phi = 0, to the right
[(3, 4), (3, 5)]
>>> tr.to_dict()["directions"][0]["samples"][0]["ignored"] is None  # plain JSON data
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .._validation import check_int
from ..methods.hbao import TILE, HBAOParams, rotation_tile
from ..raster.gbuffer import GBuffer
from ..scene.camera import Camera
from .vec3 import Vec3
from .vec3 import dot as _dot
from .vec3 import minus as _minus
from .vec3 import norm as _norm
from .vec3 import scaled as _scaled

__all__ = [
    "hbao_pixel",
    "hbao_spec",
    "plain_data",
    "PixelTrace",
    "DirectionTrace",
    "SampleTrace",
    "IGNORED",
    "SKIPPED",
    "EDGE_ON",
    "eye_ray",
    "projected_radius_px",
    "pixel_pattern",
    "direction_angles",
    "sample_distance",
    "nearest_pixel",
    "edge_on_clamp",
    "tangent_in_slice",
    "subpixel_correction",
    "sample_is_ignored",
    "attenuation_weight",
    "biased_tangent_sine",
    "horizon_rises",
    "clip_mean",
]

#: The reasons a sample is ignored (:func:`sample_is_ignored`), in the order they are tested.
IGNORED = ("outside_image", "empty", "behind_eye", "outside_sphere")

#: The reasons a pixel is not sampled at all (its occlusion is 0): it is empty, or its
#: projected radius is under one pixel.
SKIPPED = ("empty", "radius_under_1px")

#: How near to edge-on a normal may be before its tangent plane is tilted (:func:`edge_on_clamp`).
#: ``N . dir_P`` of a normal that is (within this, relative to ``|dir_P|``) edge-on to its view
#: ray is clamped to ``-EDGE_ON |dir_P|``; the value of the fast kernel's ``EDGE_ON`` (a test
#: checks they are equal).
EDGE_ON = 1e-6

_P = HBAOParams  # the defaults are HBAOParams' fields, written once there


# ---------------------------------------------------------------------------- the trace
@dataclass(frozen=True)
class SampleTrace:
    """One sample ``k`` of one direction. Undefined quantities are ``None``; ``AO`` and the
    quantities before it are also given for a sample ignored as ``"outside_sphere"`` (what it
    would have added).

    Parameters
    ----------
    k : int
        The step, ``1 .. steps``.
    t_px : float
        ``t_k = (k - 1 + jitter) step``, the screen distance from P's centre (pixels).
    point_px : tuple of 2 floats
        The exact screen point ``(x, y)`` (pixels, y down).
    pixel : tuple of 2 ints or None
        ``(y, x)`` of the nearest pixel read; None outside the image.
    depth_read : float or None
        The depth at that pixel (inf: empty).
    depth : float or None
        ``z_S``: ``depth_read`` moved to the exact point (:func:`subpixel_correction`).
    S : tuple of 3 floats or None
        The sample's eye-space point ``z_S eye_ray(point)``.
    H : tuple of 3 floats or None
        ``S - P``.
    sin_theta_H : float or None
        ``H_z / |H|``, the sine of the sample's elevation angle.
    sin_theta_T_bias : float
        The direction's ``sin(theta_T + bias)``, capped at the zenith.
    r : float or None
        ``|S - P| / R``.
    W : float or None
        The attenuation ``W(r) = 1 - r^2``, or 1 without attenuation.
    AO : float or None
        ``sin(theta_H) - sin(theta_T + bias)``.
    ignored : str or None
        None when the sample counts, else one of :data:`IGNORED`.
    horizon_rose : bool
        The sample counts and ``AO > AO_prev``.
    rise : float
        ``AO - AO_prev`` where the horizon rose, else 0.
    WAO_added : float
        ``W(r) rise``, what this sample adds to the direction's ``WAO``.
    AO_prev : float
        The direction's horizon ``AO`` after this sample.
    WAO : float
        The direction's running weighted occlusion after this sample.
    """

    k: int  # 1..steps
    t_px: float  # t_k = (k - 1 + jitter) step, screen distance from P's centre (px)
    point_px: tuple[float, float]  # the exact screen point (x, y), px
    pixel: tuple[int, int] | None  # (y, x) of the nearest pixel read; None outside the image
    depth_read: float | None  # depth at that pixel (inf: empty)
    depth: float | None  # z_S: depth_read moved to the exact point (subpixel_correction)
    S: tuple[float, float, float] | None  # the sample's eye-space point, z_S eye_ray(point)
    H: tuple[float, float, float] | None  # S - P
    sin_theta_H: float | None  # H_z / |H|
    sin_theta_T_bias: float  # sin(theta_T + bias), capped at the zenith (the direction's)
    r: float | None  # |S - P| / R
    W: float | None  # W(r) = 1 - r^2, or 1 without attenuation
    AO: float | None  # sin(theta_H) - sin(theta_T + bias)
    ignored: str | None  # None (the sample counts) or one of IGNORED
    horizon_rose: bool  # the sample counts and AO > AO_prev
    rise: float  # AO - AO_prev where the horizon rose, else 0
    WAO_added: float  # W(r) * rise
    AO_prev: float  # after this sample
    WAO: float  # running, after this sample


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
    D : tuple of 3 floats
        The eye ray's change per pixel along ``d``.
    T : tuple of 3 floats
        The tangent of P's (edge-on clamped) plane in the slice (:func:`tangent_in_slice`).
    sin_theta_T : float
        ``T_z / |T|``, the sine of the tangent angle.
    sin_theta_T_bias : float
        ``sin(min(theta_T + bias, 90 deg))`` (:func:`biased_tangent_sine`).
    samples : tuple of SampleTrace
        The direction's samples, nearest first.
    WAO : float
        The direction's weighted occlusion.
    """

    i: int  # 0..directions-1
    phi_rad: float  # 2 pi i / directions + rotation
    d: tuple[float, float]  # screen direction (cos phi, sin phi): x right, y down
    D: tuple[float, float, float]  # the eye ray's change per pixel along d
    T: tuple[float, float, float]  # tangent of P's (edge-on clamped) plane in the slice
    sin_theta_T: float  # T_z / |T|
    sin_theta_T_bias: float  # sin(min(theta_T + bias, 90 deg))
    samples: tuple[SampleTrace, ...]
    WAO: float  # the direction's weighted occlusion


@dataclass(frozen=True)
class PixelTrace:
    """Everything :func:`hbao_pixel` computed for pixel ``(y, x)``.

    ``skipped`` is None for a sampled pixel, else one of :data:`SKIPPED` (then ``value`` is 0
    and ``directions`` is empty; ``P``, ``N`` ... are given where defined). ``value`` is
    ``clip_mean`` of the directions' ``WAO``: ``mean_WAO`` clipped to [0, 1].

    Parameters
    ----------
    y, x : int
        The pixel (row 0 at the top).
    params : dict
        The HBAO parameters used (the fields of :class:`ssao_ref.HBAOParams`).
    rotation_rad : float
        The pixel's rotation of the direction set (:func:`pixel_pattern`), radians.
    jitter : float
        The pixel's first-step jitter, in ``(0, 1]``.
    z_P : float
        The pixel's depth (inf: empty).
    dir_P : tuple of 3 floats
        The eye ray through P's centre, ``(u, v, -1)``.
    P : tuple of 3 floats or None
        ``z_P dir_P``; None when empty.
    N : tuple of 3 floats or None
        The G-buffer's unit normal; None when empty.
    N_plane : tuple of 3 floats or None
        The tangent plane's normal (:func:`edge_on_clamp`); None when skipped.
    R_px : float or None
        The projected radius in pixels, clamped to ``max_radius_px``; None when empty.
    step_px : float or None
        ``R_px / steps``; None when skipped.
    skipped : str or None
        None for a sampled pixel, else one of :data:`SKIPPED`.
    directions : tuple of DirectionTrace
        Every direction (empty when skipped).
    mean_WAO : float
        The mean of the directions' ``WAO`` before clipping (0 if skipped).
    value : float
        The occlusion, in ``[0, 1]``.
    """

    y: int
    x: int
    params: dict  # the HBAO parameters used (HBAOParams' fields)
    rotation_rad: float  # the pixel's rotation of the direction set (pixel_pattern)
    jitter: float  # the pixel's first-step jitter, in (0, 1]
    z_P: float  # the pixel's depth (inf: empty)
    dir_P: tuple[float, float, float]  # eye ray through P's centre, (u, v, -1)
    P: tuple[float, float, float] | None  # z_P dir_P
    N: tuple[float, float, float] | None  # the G-buffer's normal
    N_plane: tuple[float, float, float] | None  # the tangent plane's normal (edge_on_clamp)
    R_px: float | None  # projected radius, clamped to max_radius_px
    step_px: float | None  # R_px / steps
    skipped: str | None
    directions: tuple[DirectionTrace, ...]
    mean_WAO: float  # mean over directions of WAO, before clipping (0 if skipped)
    value: float  # the occlusion

    def to_dict(self) -> dict:
        """The trace as plain JSON-able data: dicts, lists, ints, floats, bools, strings and
        ``None`` (also for NaN and infinite values: an empty pixel's depth is ``None``)."""
        return plain_data(self)

    def rows(self) -> list[dict]:
        """One flat dict per sample (the direction's ``i``, ``phi_rad`` first), for a table."""
        return [{"i": dt.i, "phi_rad": dt.phi_rad, **plain_data(s)}
                for dt in self.directions for s in dt.samples]


def plain_data(value):
    """``value`` as plain JSON-able data: dataclasses as dicts, tuples and arrays as lists,
    NumPy scalars as Python ones and non-finite floats as ``None`` (what the specifications'
    traces' ``to_dict`` return).

    Parameters
    ----------
    value : object
        A trace, or any nesting of dataclasses, dicts, sequences, arrays and numbers.

    Returns
    -------
    object
        The same structure made of dicts, lists, ints, floats, bools, strings and ``None``.

    Examples
    --------
    >>> import numpy as np
    >>> plain_data({"a": (np.float32(0.5), np.inf), "b": np.int64(3)})
    {'a': [0.5, None], 'b': 3}
    """
    if hasattr(value, "__dataclass_fields__"):
        return {f.name: plain_data(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, dict):
        return {k: plain_data(v) for k, v in value.items()}
    if isinstance(value, (tuple, list, np.ndarray)):
        return [plain_data(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


# ---------------------------------------------------------------------------- public
def hbao_pixel(gbuffer: GBuffer, y: int, x: int, *, radius=_P.radius, directions=_P.directions,
               steps=_P.steps, angle_bias_deg=_P.angle_bias_deg, attenuation=_P.attenuation,
               jitter=_P.jitter, seed=_P.seed, max_radius_px=_P.max_radius_px, layer=_P.layer,
               sampling=_P.sampling, sample_layers=_P.sample_layers, trace=False):
    """HBAO of one pixel, the plain specification of :func:`ssao_ref.hbao`.

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    y, x : int
        The pixel (row 0 at the top), inside the image.
    radius, directions, steps, angle_bias_deg, attenuation, jitter, seed, max_radius_px, layer, sampling
        As :func:`ssao_ref.hbao` (validated by :class:`ssao_ref.HBAOParams`).
    sample_layers : int or None
        Must resolve to 1 (None: every layer from ``layer`` on, so only for the last layer):
        the multi-layer choice is specified in :mod:`ssao_ref.spec.multilayer`.
    trace : bool
        Return the :class:`PixelTrace` instead of the value.

    Returns
    -------
    occlusion : float
        In [0, 1]; or, with ``trace=True``, the :class:`PixelTrace` whose ``value`` it is.
    """
    p = _checked(gbuffer, dict(
        radius=radius, directions=directions, steps=steps, angle_bias_deg=angle_bias_deg,
        attenuation=attenuation, jitter=jitter, seed=seed, max_radius_px=max_radius_px,
        layer=layer, sampling=sampling, sample_layers=sample_layers))
    h, w = gbuffer.shape
    y = check_int(y, "y", minimum=0, maximum=h - 1)
    x = check_int(x, "x", minimum=0, maximum=w - 1)
    return _pixel(_View.of(gbuffer, p.layer), y, x, p, trace)


def hbao_spec(gbuffer: GBuffer, *, pixels=None, **params) -> np.ndarray:
    """HBAO of every pixel by :func:`hbao_pixel`: ``(H, W)`` float64 occlusion.

    Slow (a Python loop over pixels, directions and steps): for tests at small sizes. The
    result is float64 whatever the G-buffer's dtype: the specification's value, not rounded
    to the fast kernel's dtype.

    Parameters
    ----------
    gbuffer : GBuffer
        float32 or float64; its values are read exactly and computed with in float64.
    pixels : (H, W) bool array, optional
        The pixels computed (the others are 0), as in :func:`ssao_ref.hbao`; default all.
    **params
        :func:`ssao_ref.hbao`'s keyword arguments.

    Returns
    -------
    occlusion : (H, W) float64 array
        In ``[0, 1]``, 0 where empty or not computed.
    """
    p = _checked(gbuffer, params)
    if pixels is not None:
        pixels = np.asarray(pixels)
        if pixels.dtype != bool or pixels.shape != gbuffer.shape:
            raise ValueError(f"pixels must be a {gbuffer.shape} bool mask, got {pixels.dtype} "
                             f"{pixels.shape}")
    view = _View.of(gbuffer, p.layer)
    out = np.zeros(gbuffer.shape, dtype=np.float64)
    for y, x in np.ndindex(*gbuffer.shape):
        if pixels is None or pixels[y, x]:
            out[y, x] = _pixel(view, y, x, p, False)
    return out


def _checked(gbuffer, params: dict) -> HBAOParams:
    """The parameters, validated once, as :func:`ssao_ref.hbao` validates them."""
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    known = {f.name for f in fields(HBAOParams)}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"unknown HBAO parameter(s) {unknown}; known: {sorted(known)}")
    p = HBAOParams(**params)  # checks every field as hbao does
    if p.layer >= gbuffer.layers:
        raise ValueError(f"layer must be < {gbuffer.layers} (the G-buffer's layers), got {p.layer}")
    available = gbuffer.layers - p.layer
    sample_layers = available if p.sample_layers is None else p.sample_layers
    if sample_layers > available:
        raise ValueError(f"sample_layers must be <= {available} (the G-buffer's {gbuffer.layers} "
                         f"layers from layer {p.layer} on), got {sample_layers}")
    if sample_layers != 1:
        raise ValueError(
            f"ssao_ref.spec.hbao specifies one sampled layer (sample_layers=1), got "
            f"sample_layers={p.sample_layers!r} ({sample_layers} layers); the multi-layer "
            f"choice is specified in ssao_ref.spec.multilayer")
    return p


@dataclass(frozen=True)
class _View:
    """The evaluated layer: its depth (the height field that is sampled), normals, camera."""

    depth: np.ndarray  # (H, W), inf where empty
    normal: np.ndarray  # (H, W, 3)
    camera: Camera
    screen: _Screen  # the camera's width, height and pixel size, computed once

    @classmethod
    def of(cls, gbuffer: GBuffer, layer: int) -> _View:
        cam = gbuffer.camera
        return cls(gbuffer.depth[layer], gbuffer.normal[layer], cam,
                   _Screen(cam.width, cam.height, cam.pixel_size))


@dataclass(frozen=True)
class _Screen:
    """What :func:`eye_ray` reads of a camera (a :class:`Camera`'s ``pixel_size`` is a
    property, recomputed at every read)."""

    width: int
    height: int
    pixel_size: float


# ---------------------------------------------------------------------------- one pixel
def _pixel(view: _View, y: int, x: int, p: HBAOParams, trace: bool):
    """The core: pixel ``(y, x)``'s occlusion (or its :class:`PixelTrace`)."""
    cam, screen = view.camera, view.screen
    rotation, jitter = pixel_pattern(cam, y, x, p.directions, jitter=p.jitter, seed=p.seed)
    z_P = float(view.depth[y, x])
    dir_P = eye_ray(screen, x + 0.5, y + 0.5)
    pixel = dict(y=y, x=x, params=_params_dict(p), rotation_rad=rotation, jitter=jitter,
                 z_P=z_P, dir_P=dir_P)
    if not _is_depth(z_P):
        return _skipped(trace, pixel, "empty")
    P = _scaled(dir_P, z_P)
    N = tuple(float(c) for c in view.normal[y, x])
    if not all(math.isfinite(c) for c in N):
        raise ValueError(f"the normal of covered pixel {(y, x)} is not finite: {N}")
    # slide "Calculate a sphere in eye space / project that sphere into screen space / use
    # this to set the filter radius"
    R_px = projected_radius_px(p.radius, z_P, cam.focal_px, p.max_radius_px)
    pixel.update(P=P, N=N, R_px=R_px)
    if R_px < 1.0:  # Notes: "if R_px < 1 the occlusion is 0"
        return _skipped(trace, pixel, "radius_under_1px")
    step = R_px / p.steps
    N_plane = edge_on_clamp(N, dir_P)  # slide "tangent plane implied by per-pixel normal"
    bias_rad = math.radians(p.angle_bias_deg)

    direction_traces, WAO_of_directions = [], []
    for i, phi in enumerate(direction_angles(p.directions, rotation)):
        # slide "sample from the point in a few uniformly spaced directions"
        d = (math.cos(phi), math.sin(phi))  # screen: x right, y down
        D = (screen.pixel_size * d[0], -screen.pixel_size * d[1], 0.0)  # the ray's change per px
        # slide "Calculate two angles", tangent angle; slide "angle bias on theta_T"
        T = tangent_in_slice(N_plane, dir_P, D)
        sin_theta_T = T[2] / _norm(T)
        sin_theta_T_bias = biased_tangent_sine(T, bias_rad)
        # slide "WAO = 0; AO_prev = 0" (the horizon starts at the biased tangent)
        WAO, AO_prev = 0.0, 0.0
        sample_traces = []
        for k in range(1, p.steps + 1):  # slide "For all samples"
            # slide "sample linearly out from the point"; "jitter samples"
            t = sample_distance(k, jitter, step)
            offset = (t * d[0], t * d[1])
            point = (x + 0.5 + offset[0], y + 0.5 + offset[1])
            q = nearest_pixel(y, x, offset, view.depth.shape)
            z_read = float(view.depth[q]) if q is not None else None
            dir_point = eye_ray(screen, *point)
            z_S = S = H = sin_theta_H = r = W = AO = None
            if z_read is not None and _is_depth(z_read):
                z_S = subpixel_correction(z_read, dir_point,
                                          eye_ray(screen, q[1] + 0.5, q[0] + 0.5), P, N_plane)
            if z_S is not None and _is_depth(z_S):
                S = _scaled(dir_point, z_S)
                H = _minus(S, P)
                length_H = _norm(H)
                # slide "Calculate two angles", horizon angle: the sine of atan(H_z / |H_xy|)
                sin_theta_H = H[2] / length_H
                # slide "per-sample attenuation factor": r = |S - P| / R
                r = length_H / p.radius
                W = attenuation_weight(r) if p.attenuation else 1.0
                # slide "AO = sin(theta_H) - sin(theta_T + theta_bias)"
                AO = sin_theta_H - sin_theta_T_bias
            ignored = sample_is_ignored(q, z_read, z_S, r)
            rose = ignored is None and horizon_rises(AO, AO_prev)
            rise = 0.0
            if rose:  # slide "If (horizon > horizon_prev)"
                rise = AO - AO_prev
                WAO += W * rise  # slide "WAO += W(S) (AO - AO_prev)"
                AO_prev = AO  # slide "AO_prev = AO"
            if trace:
                sample_traces.append(SampleTrace(
                    k=k, t_px=t, point_px=point, pixel=q, depth_read=z_read, depth=z_S,
                    S=S, H=H, sin_theta_H=sin_theta_H,
                    sin_theta_T_bias=sin_theta_T_bias, r=r, W=W, AO=AO, ignored=ignored,
                    horizon_rose=rose, rise=rise, WAO_added=W * rise if rose else 0.0,
                    AO_prev=AO_prev, WAO=WAO))
        WAO_of_directions.append(WAO)
        if trace:
            direction_traces.append(DirectionTrace(
                i=i, phi_rad=phi, d=d, D=D, T=T, sin_theta_T=sin_theta_T,
                sin_theta_T_bias=sin_theta_T_bias, samples=tuple(sample_traces), WAO=WAO))
    value = clip_mean(WAO_of_directions)
    if not trace:
        return value
    return PixelTrace(**pixel, N_plane=N_plane, step_px=step, skipped=None,
                      directions=tuple(direction_traces),
                      mean_WAO=sum(WAO_of_directions) / len(WAO_of_directions), value=value)


def _skipped(trace: bool, pixel: dict, reason: str):
    """A pixel that is not sampled: occlusion 0."""
    if not trace:
        return 0.0
    defaults = dict(P=None, N=None, N_plane=None, R_px=None, step_px=None)
    return PixelTrace(**{**defaults, **pixel}, skipped=reason, directions=(), mean_WAO=0.0,
                      value=0.0)


def _is_depth(z) -> bool:
    """A depth of a point in front of the eye: finite and > 0 (inf marks an empty pixel)."""
    return math.isfinite(z) and z > 0.0


def _params_dict(p: HBAOParams) -> dict:
    return {f.name: getattr(p, f.name) for f in fields(p)}


# ---------------------------------------------------------------------------- the slides' steps
def eye_ray(camera: Camera, x_px: float, y_px: float) -> Vec3:
    """The eye ray ``(u, v, -1)`` through the screen point ``(x_px, y_px)`` (pixels, row 0 at
    the top): the camera's pixel-ray formula ``((x - W/2) s, -(y - H/2) s, -1)``, ``s`` the
    pixel size, at any point (a pixel's centre is ``(x + 0.5, y + 0.5)``). The point at depth
    ``z`` on it is ``z`` times it.

    Parameters
    ----------
    camera : Camera
        The camera (or anything with its ``width``, ``height`` and ``pixel_size``).
    x_px, y_px : float
        The screen point (pixels, x right, y down).

    Returns
    -------
    tuple of 3 floats
        ``(u, v, -1)``, eye space.
    """
    s = camera.pixel_size
    return ((x_px - camera.width / 2.0) * s, -(y_px - camera.height / 2.0) * s, -1.0)


def projected_radius_px(radius: float, z_P: float, focal_px: float,
                        max_radius_px: float | None) -> float:
    """Slide "calculate a sphere in eye space, project that sphere into screen space, use this
    to set the filter radius": ``R_px = R f / z_P``; *deviation* (Notes, "Per pixel"): clamped
    to ``max_radius_px`` when given. (The caller gives 0 where it is under one pixel.)

    Parameters
    ----------
    radius : float
        ``R``, the eye-space radius (> 0).
    z_P : float
        P's depth (> 0).
    focal_px : float
        The camera's focal length in pixels.
    max_radius_px : float or None
        The clamp in pixels, or None for none.

    Returns
    -------
    float
        ``R_px`` (pixels).
    """
    R_px = radius * focal_px / z_P
    return R_px if max_radius_px is None else min(R_px, max_radius_px)


def pixel_pattern(camera: Camera, y: int, x: int, directions: int, *, jitter: bool,
                  seed: int) -> tuple[float, float]:
    """Slide "randomize sampling per-pixel: rotate sampling directions, jitter samples": the
    pixel's ``(rotation_rad, jitter)``, entry ``((y - g) % 4, (x - g) % 4)`` of
    :func:`~ssao_ref.methods.hbao.rotation_tile` (Bavoil et al.'s 4x4 tile). The entry is
    counted in the view's coordinates (``rotation_tile``: "a guard band continues the pattern
    outwards"): ``g`` is the camera's guard band, so a view pixel keeps its pattern whatever
    the guard band.

    Parameters
    ----------
    camera : Camera
        The G-buffer's camera (its ``guard_band`` is read).
    y, x : int
        The pixel.
    directions : int
        The number of directions (the rotations lie in ``[0, 2 pi / directions)``).
    jitter : bool
        Jitter the first step (False: every jitter is 1/2).
    seed : int
        The tile's seed.

    Returns
    -------
    rotation_rad : float
        The pixel's rotation (radians).
    jitter : float
        The pixel's first-step jitter, in ``(0, 1]``.
    """
    rotation, jitters = rotation_tile(directions, jitter=jitter, seed=seed)
    g = camera.guard_band
    entry = ((y - g) % TILE, (x - g) % TILE)
    return float(rotation[entry]), float(jitters[entry])


def direction_angles(directions: int, rotation_rad: float) -> list[float]:
    """Slide "sample from the point in a few uniformly spaced directions ... rotate sampling
    directions" (Notes, "Directions"): ``phi_i = 2 pi i / directions + rotation``.

    Parameters
    ----------
    directions : int
        The number of directions (>= 1).
    rotation_rad : float
        The pixel's rotation (radians).

    Returns
    -------
    list of float
        The ``directions`` angles ``phi_i`` (radians).
    """
    return [2.0 * math.pi * i / directions + rotation_rad for i in range(directions)]


def sample_distance(k: int, jitter: float, step: float) -> float:
    """Slide "sample linearly out from the point ... jitter samples" (Notes, "Directions"):
    sample ``k = 1..steps`` lies at the screen distance ``t_k = (k - 1 + jitter) step`` from P's
    centre, ``jitter`` in ``(0, 1]``: Bavoil et al.'s jittered first step.

    Parameters
    ----------
    k : int
        The step, ``1 .. steps``.
    jitter : float
        The pixel's jitter, in ``(0, 1]``.
    step : float
        The step length ``R_px / steps`` (pixels).

    Returns
    -------
    float
        ``t_k`` (pixels).
    """
    return (k - 1 + jitter) * step


def nearest_pixel(y: int, x: int, offset: tuple[float, float],
                  shape: tuple[int, int]) -> tuple[int, int] | None:
    """*Detail the Notes leave open* (Notes, "A sample": "reads the depth of the nearest
    pixel"): the pixel ``(y, x)`` whose centre is nearest to the exact point ``P's centre +
    offset`` (``offset = (dx, dy)`` px) is P's pixel moved by the offset rounded to whole
    pixels; an exact half (the point on a pixel border) rounds to the even offset, as
    :func:`numpy.rint` (and Python's ``round``). ``None`` where that pixel is outside the
    image (of ``shape``, a guard band included).

    Parameters
    ----------
    y, x : int
        P's pixel.
    offset : tuple of 2 floats
        ``(dx, dy)``, the screen offset (pixels, y down).
    shape : tuple of 2 ints
        The image's ``(H, W)``.

    Returns
    -------
    tuple of 2 ints or None
        ``(y, x)`` of the pixel read, or None outside the image.
    """
    qy, qx = y + round(offset[1]), x + round(offset[0])
    h, w = shape
    return (qy, qx) if 0 <= qy < h and 0 <= qx < w else None


def tangent_in_slice(N: Vec3, dir_P: Vec3, D: Vec3) -> Vec3:
    """Slide "tangent plane implied by per-pixel normal", Notes "Angles": the tangent ``T`` is
    the line where P's tangent plane (normal ``N``) meets the slice, the plane through the eye
    that holds the screen line of the samples (spanned by ``dir_P`` and ``D``, the eye ray's
    change per pixel along the screen direction).

    ``T = D - (N . D / N . dir_P) dir_P``: the step ``D`` projected onto the tangent plane
    along the view ray (``N . T = 0``), so that ``T`` points the way the samples go. Its
    length is that of the tangent plane's point per pixel, over ``z_P``.

    Parameters
    ----------
    N : tuple of 3 floats
        The tangent plane's normal (after :func:`edge_on_clamp`).
    dir_P : tuple of 3 floats
        The eye ray through P's centre, ``(u, v, -1)``.
    D : tuple of 3 floats
        The eye ray's change per pixel along the direction.

    Returns
    -------
    tuple of 3 floats
        ``T``.
    """
    return _minus(D, _scaled(dir_P, _dot(N, D) / _dot(N, dir_P)))


def edge_on_clamp(N: Vec3, dir_P: Vec3) -> Vec3:
    """*Deviation* (the fast kernel's ``EDGE_ON`` clamp, a detail the Notes leave open): the
    normal of P's tangent plane. A normal faces the eye, ``N . dir_P < 0``; one that is edge-on
    to its view ray (``N . dir_P > -EDGE_ON |dir_P|``; the rasterizer turns normals toward the
    camera, so only exactly edge-on triangles get there) has no tangent plane that the samples
    could be moved along. Its z component is changed so that ``N . dir_P = -EDGE_ON |dir_P|``:
    the plane is tilted to just off edge-on. Every other normal is returned as it is.

    Parameters
    ----------
    N : tuple of 3 floats
        The pixel's unit normal.
    dir_P : tuple of 3 floats
        The eye ray through P's centre, ``(u, v, -1)``.

    Returns
    -------
    tuple of 3 floats
        The normal of the tangent plane (not renormalized).
    """
    limit = -EDGE_ON * _norm(dir_P)
    if _dot(N, dir_P) <= limit:
        return N
    # N . dir_P = N_x u + N_y v - N_z (dir_P = (u, v, -1)): solve for N_z
    return (N[0], N[1], N[0] * dir_P[0] + N[1] * dir_P[1] - limit)


def subpixel_correction(z_read: float, dir_point: Vec3, dir_pixel: Vec3, P: Vec3,
                        N_plane: Vec3) -> float:
    """*Deviation* (Notes, "A sample"): the depth read at the nearest pixel's centre, moved to
    the exact screen point along P's tangent plane.

    On the plane ``N . X = N . P`` the point seen along the ray ``dir`` is ``X = z dir`` with
    ``1 / z = N . dir / N . P``: inverse depth is affine in screen space on a plane. The read
    inverse depth ``1 / z_read`` is moved by the plane's change of it from the pixel's centre
    (ray ``dir_pixel``) to the exact point (ray ``dir_point``); exact on planes, a first-order
    sub-pixel correction elsewhere. Without it the nearest-pixel reads put samples up to half a
    pixel off the slice and a tilted plane shows occlusion. Returns ``z_S``; not a depth
    (``inf`` or negative) where the moved inverse depth is not > 0 (:func:`sample_is_ignored`).

    Parameters
    ----------
    z_read : float
        The depth read at the nearest pixel (finite, > 0).
    dir_point : tuple of 3 floats
        The eye ray through the exact screen point.
    dir_pixel : tuple of 3 floats
        The eye ray through the nearest pixel's centre.
    P : tuple of 3 floats
        P's eye-space point.
    N_plane : tuple of 3 floats
        The tangent plane's normal (:func:`edge_on_clamp`).

    Returns
    -------
    float
        ``z_S``.
    """
    inv_z = 1.0 / z_read + _dot(N_plane, _minus(dir_point, dir_pixel)) / _dot(N_plane, P)
    return 1.0 / inv_z if inv_z != 0.0 else math.inf


def sample_is_ignored(pixel, z_read, z_S, r) -> str | None:
    """*Deviation* (Notes, "A sample" and "Update"): why a sample is ignored (one of
    :data:`IGNORED`), or None if it counts. An ignored sample neither raises the horizon nor
    adds occlusion.

    - ``"outside_image"``: its pixel is outside the image; ``"empty"``: the pixel is empty
      (depth inf). Nothing is known there; the multi-layer guard band of Bavoil & Sainz 2009
      is the cure. So a plane is open up to its silhouette.
    - ``"behind_eye"``: the inverse depth moved along P's tangent plane
      (:func:`subpixel_correction`) is not > 0, so the moved sample is no point in front of
      the eye (a case the Notes leave open: a steep tangent plane can carry a far depth
      through infinity within half a pixel). *The fast kernel differs here* when the sphere
      holds the eye (``R > z_P``): it counts such a sample, with ``r < 0`` and the sign of
      ``sin(theta_H)`` turned (``tests/spec/test_hbao_spec.py``,
      ``test_hbao_counts_no_sample_behind_the_eye``, xfail).
    - ``"outside_sphere"``: ``r = |S - P| / R >= 1``. The slide's ``W(r) = 1 - r^2`` is
      negative beyond the sphere; Bavoil et al. ignore those samples (with or without
      attenuation).

    Parameters
    ----------
    pixel : tuple of 2 ints or None
        The pixel read (:func:`nearest_pixel`); None outside the image.
    z_read : float or None
        Its depth (inf: empty).
    z_S : float or None
        The moved depth (:func:`subpixel_correction`).
    r : float or None
        ``|S - P| / R``.

    Returns
    -------
    str or None
        The reason, or None when the sample counts.
    """
    if pixel is None:
        return "outside_image"
    if not _is_depth(z_read):
        return "empty"
    if not _is_depth(z_S):
        return "behind_eye"
    if not r < 1.0:
        return "outside_sphere"
    return None


def attenuation_weight(r: float) -> float:
    """Slide "use a per-sample attenuation factor": ``W(r) = 1 - r^2`` (for ``r < 1``; beyond,
    the sample is ignored).

    Parameters
    ----------
    r : float
        ``|S - P| / R``, in ``[0, 1)``.

    Returns
    -------
    float
        ``W(r)``, in ``(0, 1]``.
    """
    return 1.0 - r * r


def biased_tangent_sine(T: Vec3, bias_rad: float) -> float:
    """Slide "fix this by setting an angle bias on theta_T": ``sin(theta_T + theta_bias)``
    with ``theta_T = atan(T_z / |T_xy|)`` (slide "Calculate two angles"); *deviation* (Notes,
    "Angles"): capped at the zenith, ``sin(min(theta_T + theta_bias, 90 deg))``, so that a
    bias never turns the tangent back down. Without bias it is ``T_z / |T|``.

    Parameters
    ----------
    T : tuple of 3 floats
        The tangent in the slice (:func:`tangent_in_slice`).
    bias_rad : float
        The angle bias (radians, >= 0).

    Returns
    -------
    float
        ``sin(theta_T + theta_bias)``, in ``[-1, 1]``.
    """
    if bias_rad == 0.0:
        return T[2] / _norm(T)
    theta_T = math.atan2(T[2], math.hypot(T[0], T[1]))
    return math.sin(min(theta_T + bias_rad, math.pi / 2.0))


def horizon_rises(AO: float, AO_prev: float) -> bool:
    """*Interpretation* (Notes, "Update") of the slide's ``If (horizon > horizon_prev)`` with
    ``horizon_prev = 0; AO_prev = 0``: with ``AO_prev = 0`` the matching horizon is the biased
    tangent angle (``AO = 0`` there), which is where Bavoil et al. start it, and ``AO`` rises
    with the horizon, so the horizon rises exactly when ``AO > AO_prev``.

    Parameters
    ----------
    AO : float
        The sample's ``sin(theta_H) - sin(theta_T + bias)``.
    AO_prev : float
        The direction's horizon so far (0 at the start).

    Returns
    -------
    bool
        Whether the horizon rises.
    """
    return AO > AO_prev


def clip_mean(WAO_of_directions) -> float:
    """The pixel's occlusion: the mean over directions of ``WAO``; *deviation* (Notes,
    "Update"): clipped to [0, 1]. With an even number of directions opposite ones pair up and
    the mean stays in [0, 1]; with an odd number one direction on a steep slope
    (``sin(theta_H) - sin(theta_T)`` up to 2) has no partner and could push it above 1.

    Parameters
    ----------
    WAO_of_directions : sequence of float
        Every direction's ``WAO`` (not empty).

    Returns
    -------
    float
        The occlusion, in ``[0, 1]``.
    """
    mean = sum(WAO_of_directions) / len(WAO_of_directions)
    return min(1.0, max(0.0, mean))
