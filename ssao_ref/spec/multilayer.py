"""Multi-layer HBAO by brute force: every choice of one layer per sample location, the best kept.

The lecture's "Multi-Layer" slide (VGP353 week 9; Bavoil & Sainz 2009 [2]_): "Calculate maximum
AO from multiple layers: at each sample location determine which layer gives the maximal AO,
use just that layer". :func:`ssao_ref.hbao` with ``sample_layers=K`` reads that, in its Notes
("Multi-layer sampling"), as: one layer per sample location, the layers chosen so that the
direction's ``WAO`` (the "Horizon-Based AO" slide's incremental update run on the chosen
samples) is maximal; its ``_max_over_layers`` finds that choice by a dynamic programme over
running horizons. This module states the same thing without any cleverness: for one pixel and
one direction it lists every choice of one layer per location (up to ``K ** steps``; layers
without a sample at a location are one choice there), runs the slide's plain update on each and
keeps the largest ``WAO``. It is exponential in ``steps``: a specification for small cases
(``steps <= 5``, ``K <= 3``), not a renderer.

Per pixel ``P`` (the one-layer geometry of :func:`ssao_ref.hbao`'s Notes, Bavoil, Sainz &
Dimitrov 2008 [1]_, written here on its own; the slide each line implements is cited where it
is used):

1. ``R_px = R f / z_P`` (clamped to ``max_radius_px``), 0 below one pixel; ``step = R_px / steps``.
2. Directions ``phi_i = 2 pi i / directions + rotation``, sample ``k = 1..steps`` at the screen
   distance ``t_k = (k - 1 + jitter) step`` (:func:`ssao_ref.methods.hbao.rotation_tile`).
3. At each location, the nearest pixel ``q`` of the exact point ``f``; every sampled layer's
   depth there, moved to ``f`` along P's tangent plane, is one candidate sample ``S``.
4. ``sin(theta_H) = H_z / |H|`` with ``H = S - P``; ``sin(theta_T) = T_z / |T|`` with ``T`` the
   tangent plane's line in the slice; ``AO = sin(theta_H) - sin(theta_T + bias)``.
5. The slide's update on a choice of one candidate per location; the largest ``WAO`` over all
   choices; the mean over directions, clipped to [0, 1].

Every deviation from the slides is its own function below (``_projected_radius_px``,
``_known``, ``_nearest_pixel``, ``_facing_n_dot_dir``, ``_moved_along_tangent_plane``,
``_in_front_of_the_eye``, ``_inside_sphere``, ``_biased_tangent_sine``, ``_rises``,
``best_choice``, ``clipped_mean``). Arithmetic is float64 Python scalars throughout (the
G-buffer's values are read exactly); the image of :func:`multilayer_spec` is returned in the
G-buffer's dtype, as :func:`ssao_ref.hbao` returns it.

References
----------
.. [1] L. Bavoil, M. Sainz, R. Dimitrov. Image-space horizon-based ambient occlusion.
   ACM SIGGRAPH 2008 Talks.
.. [2] L. Bavoil, M. Sainz. Multi-layer dual-resolution screen-space ambient occlusion.
   ACM SIGGRAPH 2009 Talks.

Examples
--------
>>> import numpy as np
>>> from ssao_ref import Camera, gbuffer_from_depth
>>> gb = gbuffer_from_depth(np.full((8, 8), 3.0), Camera(8, 8))
>>> multilayer_pixel(gb, 4, 4, sample_layers=1, radius=2.0, directions=4, steps=2,
...                  angle_bias_deg=0.0) < 1e-12  # a plane facing the camera is open
True
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from .._validation import check_int
from ..methods.hbao import TILE, HBAOParams, rotation_tile
from ..raster.gbuffer import GBuffer
from .vec3 import dot as _dot

__all__ = ["multilayer_pixel", "multilayer_trace", "multilayer_spec", "PixelTrace",
           "DirectionTrace", "Location", "Sample", "MAX_CHOICES", "best_choice", "choice_wao",
           "clipped_mean"]

#: The most choices of layers (``sample_layers ** steps``) a direction may have: the brute force
#: runs the update once per choice. 3 layers at HBAO's default 8 steps (6561, the multilayer
#: effect's defaults) take at most 0.12 s a pixel (``default`` at 160x120, six pixels; most
#: locations have fewer layers whose samples count, so far fewer choices are run).
MAX_CHOICES = 3**8

#: ``N . dir_P`` of an exactly edge-on normal is clamped to ``-_EDGE_ON |dir_P|`` so that the
#: tangent plane stays defined (the value of :func:`ssao_ref.hbao`'s clamp).
_EDGE_ON = 1e-6

_P = HBAOParams  # the defaults are HBAOParams' fields, written once there


# ---------------------------------------------------------------------------- the trace
class Sample(NamedTuple):
    """One layer's candidate sample at one location (a named tuple: the brute force makes
    many).

    ``r`` and ``ao`` are NaN where there is no sample: the layer's pixel is empty or outside
    the image, or the moved point is not in front of the eye. A sample *counts* when
    ``r < 1`` (inside the sphere); ``weight`` is ``W(r)`` (1 without attenuation).

    Parameters
    ----------
    layer : int
        Index of the sampled layer (0 = the evaluated layer).
    depth_read : float
        ``z_q``: the layer's depth at the nearest pixel (inf: empty; NaN: outside the image).
    depth : float
        ``z_S``, moved to the exact point along P's tangent plane; NaN where nothing was read,
        ``<= 0`` or inf where the move carried it behind the eye (no sample).
    r : float
        ``|S - P| / R``.
    ao : float
        ``sin(theta_H) - sin(theta_T + bias)``.
    weight : float
        ``W(r) = 1 - r^2``, or 1 without attenuation.
    """

    layer: int  # index of the sampled layer (0 = the evaluated layer)
    depth_read: float  # z_q: the layer's depth at the nearest pixel (inf: empty; NaN: outside)
    depth: float  # z_S, moved to the exact point along P's tangent plane; NaN where nothing
    # was read, <= 0 or inf where the move carried it behind the eye (no sample)
    r: float  # |S - P| / R
    ao: float  # sin(theta_H) - sin(theta_T + bias)
    weight: float  # W(r) = 1 - r^2, or 1

    @property
    def counts(self) -> bool:
        return _inside_sphere(self.r)


class Location(NamedTuple):
    """One sample location of a direction: the exact screen point and its candidates.

    Parameters
    ----------
    t_px : float
        The screen distance from P's centre (pixels).
    offset_px : tuple of 2 floats
        ``(dx, dy)`` of the exact point ``f`` from P's centre (pixels, y down).
    pixel : tuple of 2 ints
        ``(y, x)`` of the nearest pixel ``q`` (may be outside the image).
    samples : tuple of Sample
        One candidate per sampled layer.
    """

    t_px: float  # screen distance from P's centre
    offset_px: tuple[float, float]  # (dx, dy) of the exact point f from P's centre
    pixel: tuple[int, int]  # (y, x) of the nearest pixel q (may be outside the image)
    samples: tuple[Sample, ...]  # one per sampled layer


@dataclass(frozen=True)
class DirectionTrace:
    """One direction: its samples and the best choice of layers.

    Parameters
    ----------
    phi_rad : float
        The direction's angle ``2 pi i / directions + rotation`` (radians).
    sin_tangent : float
        ``sin(theta_T + bias)``, capped at the zenith.
    locations : tuple of Location
        The direction's sample locations, nearest first.
    best_layers : tuple of int
        Per step, the index of the chosen layer (0 = ``layer``).
    wao : float
        The largest ``WAO`` over every choice.
    """

    phi_rad: float
    sin_tangent: float  # sin(theta_T + bias), capped at the zenith
    locations: tuple[Location, ...]
    best_layers: tuple[int, ...]  # per step: the index of the chosen layer (0 = ``layer``)
    wao: float  # the largest WAO over every choice


@dataclass(frozen=True)
class PixelTrace:
    """One pixel: its occlusion and every direction's trace (for ``explain``-style output).

    Parameters
    ----------
    y, x : int
        The pixel (row 0 at the top).
    occlusion : float
        Its multi-layer occlusion, in ``[0, 1]``.
    r_px : float
        The projected radius in pixels (0 for an empty pixel).
    directions : tuple of DirectionTrace
        Every direction (empty where nothing is sampled).
    """

    y: int
    x: int
    occlusion: float
    r_px: float  # projected radius (0 for an empty pixel)
    directions: tuple[DirectionTrace, ...]  # () where nothing is sampled

    @property
    def best_layers(self) -> list[tuple[int, ...]]:
        """Per direction, the best choice: one layer index per step."""
        return [d.best_layers for d in self.directions]


# ---------------------------------------------------------------------------- public
def multilayer_trace(gbuffer: GBuffer, y: int, x: int, *, sample_layers: int,
                     radius=_P.radius, directions=_P.directions, steps=_P.steps,
                     angle_bias_deg=_P.angle_bias_deg, attenuation=_P.attenuation,
                     jitter=_P.jitter, seed=_P.seed, max_radius_px=_P.max_radius_px,
                     layer=_P.layer, sampling=_P.sampling) -> PixelTrace:
    """Multi-layer HBAO of pixel ``(y, x)`` by brute force, with every sample and the best
    choice of layers of each direction.

    Parameters
    ----------
    gbuffer : GBuffer
        At least ``layer + sample_layers`` layers.
    y, x : int
        The pixel.
    sample_layers : int
        ``K``, the layers sampled from ``layer`` on; ``K ** steps <= MAX_CHOICES``.
    radius, directions, steps, angle_bias_deg, attenuation, jitter, seed, max_radius_px, layer, sampling
        As :func:`ssao_ref.hbao` (validated by :class:`ssao_ref.HBAOParams`).

    Returns
    -------
    PixelTrace
        ``occlusion`` is :func:`multilayer_pixel`'s value; ``best_layers`` the chosen layer
        index (0 = ``layer``) of every step, per direction.
    """
    params = _checked(gbuffer, sample_layers, dict(
        radius=radius, directions=directions, steps=steps, angle_bias_deg=angle_bias_deg,
        attenuation=attenuation, jitter=jitter, seed=seed, max_radius_px=max_radius_px,
        layer=layer, sampling=sampling))
    h, w = gbuffer.shape
    y = check_int(y, "y", minimum=0, maximum=h - 1)
    x = check_int(x, "x", minimum=0, maximum=w - 1)
    return _pixel(gbuffer, y, x, params)


def multilayer_pixel(gbuffer: GBuffer, y: int, x: int, *, sample_layers: int,
                     radius=_P.radius, directions=_P.directions, steps=_P.steps,
                     angle_bias_deg=_P.angle_bias_deg, attenuation=_P.attenuation,
                     jitter=_P.jitter, seed=_P.seed, max_radius_px=_P.max_radius_px,
                     layer=_P.layer, sampling=_P.sampling) -> float:
    """The occlusion of pixel ``(y, x)`` with ``sample_layers`` layers, by brute force
    (:func:`multilayer_trace`'s ``occlusion``).

    Parameters
    ----------
    gbuffer : GBuffer
        At least ``layer + sample_layers`` layers.
    y, x : int
        The pixel.
    sample_layers : int
        ``K``, the layers sampled from ``layer`` on.
    radius, directions, steps, angle_bias_deg, attenuation, jitter, seed, max_radius_px, layer, sampling
        As :func:`ssao_ref.hbao` (validated by :class:`ssao_ref.HBAOParams`).

    Returns
    -------
    float
        The occlusion, in ``[0, 1]``.
    """
    return multilayer_trace(
        gbuffer, y, x, sample_layers=sample_layers, radius=radius, directions=directions,
        steps=steps, angle_bias_deg=angle_bias_deg, attenuation=attenuation, jitter=jitter,
        seed=seed, max_radius_px=max_radius_px, layer=layer, sampling=sampling).occlusion


def multilayer_spec(gbuffer: GBuffer, *, sample_layers: int, **params) -> np.ndarray:
    """Multi-layer HBAO of every pixel by brute force: ``(H, W)`` in the G-buffer's dtype.

    The result is meant to equal ``hbao(gbuffer, sample_layers=sample_layers, **params)`` to
    rounding.

    Parameters
    ----------
    gbuffer : GBuffer
        At least ``layer + sample_layers`` layers.
    sample_layers : int
        ``K``, the layers sampled from ``layer`` on.
    **params
        :func:`ssao_ref.hbao`'s keyword arguments (not ``pixels``).

    Returns
    -------
    (H, W) ndarray
        The occlusion, float64 for a float64 G-buffer, else float32.
    """
    p = _checked(gbuffer, sample_layers, params)
    out = np.zeros(gbuffer.shape, dtype=gbuffer.dtype if gbuffer.dtype == np.float64
                   else np.float32)
    for y, x in np.ndindex(*gbuffer.shape):
        out[y, x] = _pixel(gbuffer, y, x, p).occlusion
    return out


@dataclass(frozen=True)
class _Params:
    hbao: HBAOParams
    sample_layers: int


def _checked(gbuffer, sample_layers, params) -> _Params:
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    known = {f.name for f in fields(HBAOParams)} - {"sample_layers"}
    unknown = sorted(set(params) - known)
    if unknown:
        raise ValueError(f"unknown HBAO parameter(s) {unknown}; known: {sorted(known)}")
    sample_layers = check_int(sample_layers, "sample_layers", minimum=1)
    hp = HBAOParams(**params, sample_layers=sample_layers)  # validates every field
    if hp.layer + sample_layers > gbuffer.layers:
        raise ValueError(f"sample_layers must be <= {gbuffer.layers - hp.layer} (the G-buffer's "
                         f"{gbuffer.layers} layers from layer {hp.layer} on), got {sample_layers}")
    if sample_layers**hp.steps > MAX_CHOICES:
        raise ValueError(f"sample_layers ** steps = {sample_layers}**{hp.steps} exceeds "
                         f"MAX_CHOICES = {MAX_CHOICES}: the brute force is for small cases")
    return _Params(hp, sample_layers)


# ---------------------------------------------------------------------------- one pixel
@dataclass(frozen=True)
class _Point:
    """The pixel ``P`` and what each of its samples needs."""

    z: float  # z_P, its depth
    dir: tuple[float, float, float]  # dir_P, its eye ray (P = z_P dir_P)
    N: tuple[float, float, float]  # its geometric normal
    n_dot_dir: float  # N . dir_P (< 0: facing the eye; _facing_n_dot_dir)
    s: float  # the pixel size at depth 1


def _pixel(gb: GBuffer, y: int, x: int, params: _Params) -> PixelTrace:
    p, K = params.hbao, params.sample_layers
    cam = gb.camera
    z_P = float(gb.depth[p.layer, y, x])
    if not math.isfinite(z_P):  # an empty pixel: occlusion 0
        return PixelTrace(y, x, 0.0, 0.0, ())
    # slide "calculate a sphere in eye space, project that sphere into screen space, use this
    # to set the filter radius"
    r_px = _projected_radius_px(p.radius, cam.focal_px, z_P, p.max_radius_px)
    if r_px is None:
        return PixelTrace(y, x, 0.0, 0.0, ())
    step_px = r_px / p.steps
    s = cam.pixel_size
    N = tuple(float(c) for c in gb.normal[p.layer, y, x])
    dir_P = _ray_eye(cam, x + 0.5, y + 0.5)
    P = _Point(z_P, dir_P, N, _facing_n_dot_dir(N, dir_P), s)
    # slide "rotate sampling directions, jitter samples": the pixel's entry of the 4x4 tile,
    # counted in the view's coordinates
    rotation, jitter = rotation_tile(p.directions, jitter=p.jitter, seed=p.seed)
    g = cam.guard_band
    entry = ((y - g) % TILE, (x - g) % TILE)
    rotation_rad, jitter = float(rotation[entry]), float(jitter[entry])
    bias_rad = math.radians(p.angle_bias_deg)

    traces = []
    for i in range(p.directions):  # slide "sample ... in a few uniformly spaced directions"
        phi = 2.0 * math.pi * i / p.directions + rotation_rad
        d = (math.cos(phi), math.sin(phi))  # screen direction, x right, y down
        D = (s * d[0], -s * d[1], 0.0)  # the eye ray's change per pixel along d
        sin_tangent = _biased_tangent_sine(_tangent_sine(P, D), bias_rad)
        locations = []
        for k in range(1, p.steps + 1):  # slide "sample linearly out from the point"
            t = (k - 1 + jitter) * step_px
            offset = (t * d[0], t * d[1])  # f - P's centre, px
            q = _nearest_pixel(y, x, offset)
            residual = (offset[0] - (q[1] - x), offset[1] - (q[0] - y))  # f - q's centre, px
            dir_f = _ray_eye(cam, x + 0.5 + offset[0], y + 0.5 + offset[1])
            samples = tuple(_sample(gb, p.layer + j, j, q, residual, offset, dir_f, P,
                                    sin_tangent, p) for j in range(K))
            locations.append(Location(t, offset, q, samples))
        wao, best = best_choice(locations)
        traces.append(DirectionTrace(phi, sin_tangent, tuple(locations), best, wao))
    occlusion = clipped_mean([tr.wao for tr in traces])
    return PixelTrace(y, x, occlusion, r_px, tuple(traces))


def _sample(gb, layer, index, q, residual, offset, dir_f, P: _Point, sin_tangent,
            p: HBAOParams) -> Sample:
    """Layer ``layer``'s candidate at the location whose nearest pixel is ``q``."""
    z_q = _read_depth(gb, layer, q)
    if not _known(z_q):
        return Sample(index, z_q, math.nan, math.nan, math.nan, math.nan)
    # 1/z_S - 1/z_P: the read inverse depth's difference, moved to the exact point
    d_inv_z = (1.0 / z_q - 1.0 / P.z) + _moved_along_tangent_plane(residual, P)
    inv_z_S = 1.0 / P.z + d_inv_z
    if not _in_front_of_the_eye(inv_z_S):
        behind = 1.0 / inv_z_S if inv_z_S != 0.0 else math.inf
        return Sample(index, z_q, behind, math.nan, math.nan, math.nan)
    z_S = 1.0 / inv_z_S
    # H = S - P with S = z_S dir_f, P = z_P dir_P, written as
    # (z_S - z_P) dir_f + z_P (dir_f - dir_P), dir_f - dir_P = s (dx, -dy, 0), so that it
    # keeps its precision when S is near P
    dz = -z_S * P.z * d_inv_z  # z_S - z_P
    H = (dz * dir_f[0] + P.z * P.s * offset[0], dz * dir_f[1] - P.z * P.s * offset[1],
         dz * dir_f[2])
    length_H = math.sqrt(_dot(H, H))
    # slide "Calculate two angles": theta_H = atan(H_z / |H_xy|), so sin(theta_H) = H_z / |H|
    sin_horizon = H[2] / length_H
    # slide "AO = sin(theta_H) - sin(theta_T + theta_bias)"
    ao = sin_horizon - sin_tangent
    # slide "per-sample attenuation factor": r = |S - P| / R, W(r) = 1 - r^2
    r = length_H / p.radius
    weight = 1.0 - r * r if p.attenuation else 1.0
    return Sample(index, z_q, z_S, r, ao, weight)


def choice_wao(chosen: list[Sample | None]) -> float:
    """Slide "Modify update algorithm using per-sample attenuation factor", on one choice:
    ``WAO = 0; AO_prev = 0; for all samples: if (horizon > horizon_prev) { AO = ...;
    WAO += W(S) (AO - AO_prev); AO_prev = AO }``.

    Parameters
    ----------
    chosen : list of Sample or None
        One choice per location, nearest first (None: no sample there).

    Returns
    -------
    float
        The choice's ``WAO``.
    """
    wao = 0.0
    ao_prev = 0.0
    for sample in chosen:
        if sample is None or not sample.counts:  # empty, outside the image, beyond R: ignored
            continue
        if _rises(sample.ao, ao_prev):
            wao += sample.weight * (sample.ao - ao_prev)
            ao_prev = sample.ao
    return wao


# ---------------------------------------------------------------------------- geometry
def _ray_eye(cam, fx: float, fy: float) -> tuple[float, float, float]:
    """The eye ray ``(u, v, -1)`` through the screen point ``(fx, fy)`` (pixel units, row 0 at
    the top): the camera's pixel-ray formula at any point, ``((fx - W/2) s, -(fy - H/2) s, -1)``."""
    s = cam.pixel_size
    return ((fx - cam.width / 2.0) * s, -(fy - cam.height / 2.0) * s, -1.0)


def _tangent_sine(P: _Point, D) -> float:
    """Slide "Calculate two angles", tangent angle: ``sin(theta_T) = T_z / |T|``.

    ``T`` is the line where P's tangent plane (normal ``N``, slide "must be the geometric
    normal") meets the plane through the eye that holds the screen line of the samples, the
    plane spanned by ``dir_P`` and ``D``: ``T = N x (dir_P x D) = (N . D) dir_P - (N . dir_P) D``,
    which points along the samples (its ``D`` component ``-N . dir_P`` is > 0: N faces us).
    """
    n_dot_D = _dot(P.N, D)
    T = tuple(n_dot_D * a - P.n_dot_dir * b for a, b in zip(P.dir, D))
    return T[2] / math.sqrt(_dot(T, T))


# ---------------------------------------------------------------------------- deviations
def _projected_radius_px(radius, focal_px, z_P, max_radius_px) -> float | None:
    """[deviation: clamp and floor] ``R_px = R f / z_P``, clamped to ``max_radius_px`` (if
    given); ``None`` (occlusion 0) when it is under one pixel: no other pixel to sample."""
    r_px = radius * focal_px / z_P
    if max_radius_px is not None:
        r_px = min(r_px, max_radius_px)
    return r_px if r_px >= 1.0 else None


def _read_depth(gb, layer, q) -> float:
    """The depth of ``layer`` at pixel ``q = (y, x)``: ``inf`` where it is empty, NaN where
    ``q`` is outside the image."""
    (qy, qx), (h, w) = q, gb.shape
    return float(gb.depth[layer, qy, qx]) if 0 <= qy < h and 0 <= qx < w else math.nan


def _known(z_q) -> bool:
    """[deviation: unknown samples] A sample whose pixel is empty (``inf``) or outside the image
    (NaN) is ignored outright (hbao Notes, "A sample"): nothing is known there, so it neither
    raises the horizon nor adds occlusion, and an empty layer pixel leaves its location to the
    other layers (Notes, "Multi-layer sampling")."""
    return math.isfinite(z_q)


def _nearest_pixel(y, x, offset) -> tuple[int, int]:
    """[detail the Notes leave open] The nearest pixel ``(y, x)`` of the exact point
    ``P's centre + offset``: each coordinate of the offset rounded to the nearest whole
    number, an exact half to the even one (``round``, as :func:`numpy.rint`)."""
    return (y + round(offset[1]), x + round(offset[0]))


def _facing_n_dot_dir(N, dir_P) -> float:
    """[deviation: edge-on normals] ``N . dir_P``, negative for a normal that faces the eye;
    clamped to at most ``-_EDGE_ON |dir_P|`` so that the tangent plane of an exactly edge-on
    normal stays defined (it is nowhere else reached: normals are turned to face the eye)."""
    return min(_dot(N, dir_P), -_EDGE_ON * math.sqrt(_dot(dir_P, dir_P)))


def _moved_along_tangent_plane(residual, P: _Point) -> float:
    """[deviation: sub-pixel correction] The change of inverse depth that moves a sample read
    at the nearest pixel's centre to the exact point along P's tangent plane (hbao Notes, "A
    sample"); it is added to the read ``1 / z_q``.

    On the plane ``N . X = N . P`` the point seen along ``dir(f)`` has
    ``1 / z = N . dir(f) / (N . P)``, affine in the screen point ``f``; from the pixel's
    centre to ``f`` (``residual = f - q``, px) it changes by
    ``(N_x s dx - N_y s dy) / (N . P)``, ``N . P = z_P N . dir_P`` (``s`` the pixel size).
    """
    dx, dy = residual
    return (P.N[0] * dx - P.N[1] * dy) * P.s / (P.z * P.n_dot_dir)


def _in_front_of_the_eye(inv_z_S) -> bool:
    """[deviation, a case the Notes leave open] The moved sample is a point only if its inverse
    depth is still > 0: far behind a silhouette a steep tangent plane can carry the correction
    through 0 (the point would lie behind the eye); such a sample is ignored, like an empty
    one."""
    return inv_z_S > 0.0


def _inside_sphere(r) -> bool:
    """[deviation: samples beyond R] Only samples inside the sphere count: ``r < 1``. The
    slide's ``W(r) = 1 - r^2`` is negative beyond it; Bavoil et al. ignore those samples. NaN
    (no sample) is not inside."""
    return r < 1.0


def _biased_tangent_sine(sin_tangent, bias_rad) -> float:
    """Slide "set an angle bias on theta_T": ``sin(theta_T + theta_bias)``, [deviation] capped
    at the zenith, ``sin(min(theta_T + theta_bias, 90 deg))``."""
    theta_t = math.asin(max(-1.0, min(1.0, sin_tangent)))
    return math.sin(min(theta_t + bias_rad, math.pi / 2.0))


def _rises(ao, ao_prev) -> bool:
    """[interpretation] The slide's ``If (horizon > horizon_prev)`` with ``horizon_prev = 0`` and
    ``AO_prev = 0``: the horizon matching ``AO_prev = 0`` is the biased tangent angle (where
    Bavoil et al. start it), and AO rises with the horizon, so the test is ``AO > AO_prev``."""
    return ao > ao_prev


def best_choice(locations) -> tuple[float, tuple[int, ...]]:
    """[interpretation of "determine which layer gives the maximal AO, use just that layer"]
    One layer per location, chosen so that the direction's ``WAO`` is maximal (hbao Notes,
    "Multi-layer sampling"): every choice of a layer per location is run through the slide's
    update and the largest ``WAO`` is kept. A layer without a sample at a location (empty,
    outside the image, beyond R) leaves the location without one; the layers that do so are
    one choice there, listed once (``_choices_at``). Ties go to the first choice in the
    order of the layers' indices.

    Parameters
    ----------
    locations : sequence of Location
        The direction's sample locations.

    Returns
    -------
    wao : float
        The largest ``WAO``.
    layers : tuple of int
        The chosen layer index per location.
    """
    best_wao, best = -math.inf, ()
    for choice in itertools.product(*(_choices_at(loc) for loc in locations)):
        wao = choice_wao([sample for _, sample in choice])
        if wao > best_wao:
            best_wao, best = wao, tuple(layer for layer, _ in choice)
    return best_wao, best


def _choices_at(location) -> list[tuple[int, Sample | None]]:
    """The distinct choices at one location, ``(layer index, sample)``: each layer whose
    sample counts, and ``(first such layer, None)`` for "no sample" if any layer has none
    (choosing any of those layers is the same choice)."""
    choices, none_listed = [], False
    for sample in location.samples:
        if sample.counts:
            choices.append((sample.layer, sample))
        elif not none_listed:
            choices.append((sample.layer, None))
            none_listed = True
    return choices


def clipped_mean(waos) -> float:
    """The mean over directions, [deviation] clipped to [0, 1]: with an odd number of
    directions one direction on a steep slope has no opposite partner and the mean could
    exceed 1 (hbao Notes, "Update").

    Parameters
    ----------
    waos : sequence of float
        Each direction's ``WAO`` (not empty).

    Returns
    -------
    float
        The occlusion, in ``[0, 1]``.
    """
    return min(1.0, max(0.0, sum(waos) / len(waos)))
