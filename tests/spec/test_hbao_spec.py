"""The fast HBAO kernel (:func:`ssao_ref.hbao`) equals its specification
(:mod:`ssao_ref.spec.hbao`) at every pixel, to a tolerance derived from floating-point rounding.

The tolerance (:func:`pixel_bounds`) is computed for every pixel from the specification's own
trace of it, so it is as tight as the pixel's conditioning allows; nothing in it is tuned.
Its derivation, in four parts:

1. **Per sample, the rounding of AO, r and W.** Each implementation evaluates
   ``AO = sin(theta_H) - sin(theta_T + bias)`` and ``W(r)`` through its own chain of
   floating-point operations: the fast kernel in the G-buffer's dtype (unit roundoff
   ``u = 2**-24`` for float32, ``2**-53`` for float64) through inverse depths ``g = R / z``,
   ``sigma = g_S / g_P - 1``, ``e = sigma - t eps / m``, ``|H / z_S|^2 = m e^2 + t^2 (s^2 -
   eps^2 / m)`` and ``sin(theta_T) = lam / sqrt(m lam^2 - 2 lam eps + s^2)`` (the notation of
   ``_exact_kernel``'s docstring), the specification in float64 through eye-space points
   (``S = z_S eye_ray(point)``, ``H = S - P``). :func:`_kernel_rounding` and
   :func:`_spec_rounding` bound each chain's error to first order: every operation rounds its
   result by at most ``u`` of its magnitude, and every input error is carried by the
   quantity's derivative (each line there says which operations it counts). The two bounds
   are added: ``dA``, ``dr``, ``dW`` per sample.
2. **Per direction, the update is Lipschitz in AO.** With ``a_j`` the running horizon
   (``AO_prev`` after sample ``j``, ``a_0 = 0``), ``WAO = sum_j W_j (a_j - a_{j-1})
   = sum_j a_j (W_j - W_{j+1})`` (Abel summation over the counted samples in order,
   ``W_{n+1} = 0``). ``a_j`` is a running maximum: with each AO within ``dA`` it lies between
   the running maxima ``L_j`` of ``AO - dA`` and ``U_j`` of ``AO + dA``, so it moves by at most
   ``e_j = max(U_j - a_j, a_j - L_j)`` (only samples near the horizon count). So ``WAO`` moves
   by at most ``sum_j e_j (|W_j - W_{j+1}| + dW_j + dW_{j+1}) + sum_j dW_j (a_j - a_{j-1} +
   e_j + e_{j-1})`` (the second sum: the kernel's weights within ``dW``; ``dW = 0`` without
   attenuation, where ``W = 1`` exactly). This covers the "rise flips": a sample whose AO is
   within rounding of AO_prev rises in one implementation and not in the other, and moves
   ``WAO`` by at most that rounding. Summing ``WAO`` over at most ``steps`` rises rounds by
   ``(steps + 3) u a_top`` in the kernel (``a_top`` the highest horizon).
3. **Per direction, discrete decisions that rounding can flip.** Part 2 runs on the stable
   samples, those no rounding can flip; a flip takes a sample out of the specification's
   samples or puts one into the kernel's. A sample within rounding of the sphere
   (``|r - 1| <= dr``) may count in one and not in the other. Counting it adds ``W (AO - a)``
   and raises the horizon to its AO, which takes at most ``AO - a`` from the rises of later
   samples (``a`` the horizon before it): the flip moves ``WAO`` by at most ``(AO - a)^+``,
   the AO jump at that sample, not by ``W ~ 0``. ``a`` is bounded below by the stable
   samples' horizon (less its ``e`` in the kernel). A sample whose exact point is within
   rounding of a pixel border (``rint`` of the offset can go either way), or whose moved
   inverse depth is within rounding of 0, may read another sample altogether: its AO is
   unknown, at most ``1 - sin(theta_T + bias)`` (``sin(theta_H) <= 1``).
4. **Per pixel**: the mean over directions (rounded in ``directions + 2`` operations), the
   clip (1-Lipschitz); a projected radius within rounding of 1 px may be sampled in one and
   not the other: bound 1 (no such pixel occurs in these tests; they are counted).

Where a flip's bound is loose (a sample at ``r ~ 1`` whose AO jump is large) the test reports
the largest difference seen and how many samples of each kind could flip
(:class:`Comparison`), and asserts the bound as derived. Two tests check that the bound is
not vacuous: it catches a bias off by 0.003 degree (float32) and a radius off by 1e-11
relative (float64).

What the equality tests found: the kernel counted samples that lie behind the eye (their
inverse depth, moved along a steep tangent plane, is negative) when the sphere holds the eye,
``R > z_P``; the specification ignores them, and so does the kernel since
(:func:`test_hbao_counts_no_sample_behind_the_eye`).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
import warnings

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import ssao_ref
from ssao_ref import builtin_scene, builtin_scene_names, gbuffer_from_depth, hbao, rasterize
from ssao_ref.methods import hbao as fast_module
from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.spec import hbao as spec
from ssao_ref.spec.hbao import hbao_pixel, hbao_spec
from ssao_ref.testing import strategies as sst

U32 = 2.0**-24  # float32 unit roundoff
U64 = 2.0**-53  # float64 unit roundoff


# ---------------------------------------------------------------------------- inputs
def as_float64(gb: GBuffer) -> GBuffer:
    """The same G-buffer stored in float64 (every value exact): the kernel then computes in
    float64."""
    return dataclasses.replace(gb, depth=gb.depth.astype(np.float64),
                               position=gb.position.astype(np.float64),
                               normal=gb.normal.astype(np.float64))


@functools.cache
def scene_gbuffer(name: str, width: int, height: int, guard_band: int = 0, layers: int = 1):
    """A built-in scene rasterized at ``width x height`` (plus a guard band on each side)."""
    sc = builtin_scene(name)
    cam = sc.camera.resized(width, height)
    if guard_band:
        cam = cam.with_guard_band(guard_band)
    return rasterize(sc.mesh, cam, layers=layers)


def scene_params(name: str, **params) -> dict:
    """The scene's own HBAO settings (its ``[effects.hbao]``), overridden by ``params``."""
    return {**builtin_scene(name).effects.get("hbao", {}), **params}


# ---------------------------------------------------------------------------- the bound
_NAN2, _NAN3 = (math.nan,) * 2, (math.nan,) * 3


def _sample_row(s: spec.SampleTrace) -> tuple:
    return (s.t_px, s.depth_read, s.depth, s.r, s.W, s.AO, *s.point_px, *(s.pixel or _NAN2),
            *(s.S or _NAN3), *(s.H or _NAN3), s.ignored is None, s.ignored == "behind_eye")


def _arrays(traces: list) -> dict:
    """Sampled pixels' traces as arrays: ``(n, 1, 1)`` per pixel, ``(n, D, ...)`` per
    direction, ``(n, D, K, ...)`` per sample; None as NaN."""
    def per_pixel(name):
        return np.array([getattr(tr, name) for tr in traces], dtype=float)

    def per_direction(name):
        return np.array([[getattr(dt, name) for dt in tr.directions] for tr in traces],
                        dtype=float)

    rows = np.array([[[_sample_row(s) for s in dt.samples] for dt in tr.directions]
                     for tr in traces], dtype=float)
    a = {name: rows[..., i] for i, name in enumerate(("t", "z_read", "z_S", "r", "W", "AO"))}
    a.update(point=rows[..., 6:8], pixel=rows[..., 8:10], S=rows[..., 10:13], H=rows[..., 13:16],
             counted=rows[..., 16] == 1, behind=rows[..., 17] == 1)
    a.update(z_P=per_pixel("z_P")[:, None, None], dir_P=per_pixel("dir_P")[:, None],
             N=per_pixel("N")[:, None], N_plane=per_pixel("N_plane")[:, None],
             P=per_pixel("P")[:, None])
    for name in ("phi_rad", "d", "D", "T", "sin_theta_T", "sin_theta_T_bias", "WAO"):
        a[name] = per_direction(name)
    return a


def _norm(v):
    return np.sqrt(np.sum(v * v, axis=-1))


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _kernel_rounding(u: float, a: dict, p: dict, cam) -> tuple:
    """First-order bounds of the fast kernel's rounding, unit roundoff ``u``, per sample:
    ``(dA, dr, dW, do, dinv)`` (``do``: of each offset component, px; ``dinv``: of the moved
    inverse depth ``1 / z_S``). Notation of ``_exact_kernel``; each comment counts the
    roundings of one quantity (a rounding: ``u`` of its result's magnitude)."""
    R, s = p["radius"], cam.pixel_size
    dir_P = a["dir_P"]  # (n, 1, 3)
    m = _dot(dir_P, dir_P)[..., None]  # (n, 1, 1)
    uv1 = (np.abs(dir_P[..., 0]) + np.abs(dir_P[..., 1]))  # (n, 1): |u| + |v|
    t = a["t"]
    # d's components: phi (2 roundings at |phi|), cos / sin (1), the cast to the dtype (1)
    dd = u * (2.0 * np.abs(a["phi_rad"]) + 2.0)  # (n, D)
    # the offset (step d) a: R_px (R f's cast, the division), step's cast, step d, the cast of
    # a = k + jitter, the product: 6 relative, plus d's own error
    do = 6.0 * u * t + t * dd[..., None]
    g_P, g_q, g_S = R / a["z_P"], R / a["z_read"], R / a["z_S"]
    n_dot = _dot(a["N_plane"], dir_P)  # (n, 1): the kernel's clamped N . dir_P
    G = s * np.stack([a["N"][..., 0], -a["N"][..., 1]], axis=-1) / n_dot[..., None]  # (n, 1, 2)
    G1 = np.abs(G).sum(axis=-1)  # (n, 1)
    res = a["point"] - (a["pixel"][..., ::-1] + 0.5)  # f - q's centre, (x, y) px
    res_inf = np.abs(res).max(axis=-1)
    corr = g_P * _dot(G[:, :, None, :], res)
    # g_P G (G's cast, g_P's 2, the product: 4), times the residual and summed (2): 6 on
    # |G|_1 |res|; the residual f - rint(f) is exact (Sterbenz) and carries the offset's error
    dcorr = g_P * G1[..., None] * (6.0 * u * res_inf + do)
    num = g_q - g_P + corr
    sigma = num / g_P
    # g = R / z: R's cast is common to g_q and g_P and cancels in sigma; the divisions round
    # each (1), and not at all the difference where z_q is z_P (the same float: P's own pixel,
    # a plane facing the camera); g_q - g_P and + corr (1 each); / g_P (1) and g_P's division
    # in the denominator (1)
    dg = np.where(a["z_read"] == a["z_P"], 0.0, u * (g_q + g_P))
    dsigma = (dg + u * np.abs(g_q - g_P) + dcorr + u * np.abs(num)) / g_P + 2 * u * np.abs(sigma)
    eps = _dot(a["D"], dir_P)[..., None]  # D . dir_P, (n, D, 1)
    # s u and s v (each cast: 1), d's error, two products and a difference
    deps = ((4.0 * u + dd) * s * uv1)[..., None]
    tem = t * eps / m
    # eps (step / m): step (R_px's 2), / m, the cast, the product; times a (cast, product): 7
    dtem = 7 * u * np.abs(tem) + t * deps / m
    e = sigma - tem
    de = dsigma + dtem + u * np.abs(e)  # the subtraction
    h = np.sqrt(m * e * e + t * t * (s * s - eps * eps / m))
    # m e^2 (e^2, m's cast, the product: 3); t^2 (s^2 - eps^2 / m) from step^2 s^2 and
    # eps^2 step^2 / m (casts, products, the difference) times a^2 (cast, product), t^2
    # carrying t's 7 twice: 16 on its two terms; the sum (1)
    dh2 = 2 * m * np.abs(e) * de + 2 * t * t * np.abs(eps) * deps / m \
        + 3 * u * m * e * e + 16 * u * t * t * (s * s + eps * eps / m) + u * h * h
    dh = dh2 / (2 * h) + u * h  # the square root
    sin_h = sigma / h
    dsin_h = dsigma / h + np.abs(sigma) * dh / (h * h) + u * np.abs(sin_h)  # the division
    # g_S = (g_q - g_P + corr) + g_P, relative to R (R's cast scales r's numerator alike)
    dg_S = dg + u * np.abs(g_q - g_P) + dcorr + u * np.abs(num) + 2 * u * g_S
    r = h / g_S
    dr = r * (dh / h + dg_S / g_S + u)  # the division
    dW = 2 * r * dr + 2 * u  # r^2, 1 - r^2
    # the tangent: lam = G . d (G's cast, d's error, two products, the sum)
    lam = _dot(G, a["d"])  # (n, D)
    dlam = (3.0 * u + dd) * G1
    eps = eps[..., 0]
    deps = deps[..., 0]
    q = m[..., 0] * lam * lam - 2 * lam * eps + s * s
    # m lam, - eps twice, * lam, + s^2: 4 on the terms' magnitudes
    dq = 4 * u * (m[..., 0] * lam * lam + 2 * np.abs(lam * eps) + s * s) \
        + 2 * np.abs(m[..., 0] * lam - eps) * dlam + 2 * np.abs(lam) * deps
    sin_t = lam / np.sqrt(q)
    dsin_t = dlam / np.sqrt(q) + np.abs(lam) * dq / (2 * q**1.5) + 2 * u * np.abs(sin_t)
    bias = math.radians(p["angle_bias_deg"])
    if bias > 0.0:
        # sin(t' + b) = sin t' cos b + cos t' sin b with cos t' = sqrt(1 - sin^2 t'): the square
        # root is ill-conditioned where cos t' ~ 0 (a tangent near the nadir)
        sin_t_ = np.minimum(sin_t, math.cos(bias))
        c = np.sqrt(np.maximum(0.0, 1.0 - sin_t_ * sin_t_))
        dc2 = 2 * np.abs(sin_t_) * dsin_t + 2 * u  # sin^2, 1 - sin^2
        with np.errstate(divide="ignore", invalid="ignore"):
            dc = np.minimum(np.sqrt(dc2), np.where(c > 0, dc2 / (2 * c), np.inf)) + u * c
        # cos b and sin b's casts, two products, the sum
        dtb = dsin_t * math.cos(bias) + dc * math.sin(bias) + 4 * u
    else:
        dtb = dsin_t
    dA = dsin_h + dtb[..., None] + u * np.abs(a["AO"])  # the subtraction
    # the kernel's quantities reconstructed from the trace are the trace's (to float64
    # rounding), so the bound speaks of the numbers the trace shows
    ok = np.isfinite(a["H"][..., 2])
    assert np.allclose((_norm(a["H"]) / a["z_S"])[ok], h[ok], rtol=1e-9, atol=0)
    assert np.allclose(a["sin_theta_T"], sin_t, rtol=0, atol=1e-9)
    return dA, dr, dW, do, dg_S / R


def _spec_rounding(u: float, a: dict, p: dict, cam) -> tuple:
    """First-order bounds of the specification's float64 rounding, unit roundoff ``u``, per
    sample: ``(dA, dr, dW, do, dinv)`` as :func:`_kernel_rounding`. The specification works
    with absolute screen points, so part of its error scales with the image's extent."""
    R, s = p["radius"], cam.pixel_size
    dir_P, N, P = a["dir_P"], a["N_plane"], a["P"]  # (n, 1, 3)
    t = a["t"]
    dd = u * (2.0 * np.abs(a["phi_rad"]) + 2.0)[..., None]  # phi (2), cos / sin (1)
    extent = max(cam.width, cam.height) + t  # bounds |point| (px)
    do = 3 * u * t + t * dd  # t = (k - 1 + jitter) step (2), t d (1)
    dpoint = do + u * extent  # + P's centre
    px, py = a["point"][..., 0], a["point"][..., 1]
    dir_f = np.stack([(px - cam.width / 2) * s, -(py - cam.height / 2) * s, -np.ones_like(px)], -1)
    qy, qx = a["pixel"][..., 0], a["pixel"][..., 1]
    dir_q = np.stack([(qx + 0.5 - cam.width / 2) * s, -(qy + 0.5 - cam.height / 2) * s,
                      -np.ones_like(px)], -1)
    # eye_ray: - W/2 (1 at |point|), * s (1), in x and y
    ddir_f = math.sqrt(2.0) * s * (dpoint + u * extent) + u * _norm(dir_f)
    diff = dir_f - dir_q
    ddiff = ddir_f + u * _norm(dir_q) + u * _norm(diff)  # dir_q's * s, the subtraction
    nN, nP = _norm(N)[..., None], _norm(P)[..., None]  # (n, 1, 1)
    NP = _dot(N, P)[..., None]
    num = _dot(diff, N[:, :, None, :])
    dnum = nN * ddiff + 3 * u * nN * _norm(diff)  # the dot product (3)
    dden = 4 * u * nN * nP  # P (1), the dot product (3)
    corr = num / NP
    dcorr = dnum / np.abs(NP) + np.abs(corr) * (dden / np.abs(NP) + u)  # the division
    inv = 1 / a["z_read"] + corr
    dinv = u / a["z_read"] + dcorr + u * np.abs(inv)  # 1 / z_read, the sum
    z_S = a["z_S"]
    dz_S = z_S * z_S * dinv + u * z_S  # 1 / inv
    dS = _norm(dir_f) * dz_S + z_S * ddir_f + u * _norm(a["S"])  # z_S dir_f
    lH = _norm(a["H"])
    dH = dS + u * nP + u * lH  # P = z_P dir_P (1), S - P (1)
    dsin_h = 2 * dH / lH + 4 * u  # |H| (dot, sqrt: 3), the division
    r = a["r"]
    dr = dH / R + 4 * u * r
    dW = 2 * r * dr + 2 * u
    # the tangent: lam = N . D / N . dir_P (dots: 3 each, the division), T = D - lam dir_P
    Dv = a["D"]
    lD = _norm(Dv)
    nd = _dot(N, dir_P)  # (n, 1)
    lam = _dot(Dv, N) / nd
    ldir = _norm(dir_P)
    dD = u * lD + s * dd[..., 0] * math.sqrt(2.0)
    nN, nP = nN[..., 0], nP[..., 0]
    dlam = (3 * u * nN * lD + nN * dD) / np.abs(nd) + np.abs(lam) * (3 * u * nN * ldir / np.abs(nd) + u)
    dT = dlam * ldir + dD + 2 * u * (lD + np.abs(lam) * ldir)
    dsin_t = 2 * dT / _norm(a["T"]) + 4 * u  # |T| (3), the division
    dtb = dsin_t + (6 * u if p["angle_bias_deg"] > 0 else 0.0)  # atan2, hypot, +, min, sin
    dA = dsin_h + dtb[..., None] + u * np.abs(a["AO"])
    return dA, dr, dW, do, dinv


@dataclasses.dataclass
class Bounds:
    """Each pixel's bound on ``|hbao - hbao_spec|`` and what went into it, ``(H, W)``."""

    bound: np.ndarray
    flip_r: np.ndarray  # samples within rounding of the sphere (r ~ 1)
    flip_pixel: np.ndarray  # samples whose nearest pixel (or moved depth's sign) may differ
    flip_bound: np.ndarray  # the part of the bound from those flips
    fragile_pixel: np.ndarray  # R_px within rounding of 1 px: bound 1


def pixel_bounds(traces: list, shape, cam, u_fast: float) -> Bounds:
    """The derived bound of every pixel (module docstring, parts 1 to 4), from the
    specification's traces (row-major, all with the same parameters)."""
    u_spec = U64
    p = traces[0].params
    n_pix = len(traces)
    out = Bounds(*(np.zeros(n_pix) for _ in range(4)), np.zeros(n_pix, bool))
    for i, tr in enumerate(traces):  # part 4: R_px within rounding of 1 px
        if tr.skipped != "empty":
            R_px = p["radius"] * cam.focal_px / tr.z_P
            out.fragile_pixel[i] = abs(R_px - 1.0) <= 2 * (u_fast + u_spec) * R_px and (
                p["max_radius_px"] is None or p["max_radius_px"] >= 1.0)
    sampled = [i for i, tr in enumerate(traces) if tr.skipped is None]
    if sampled:
        parts = _direction_bounds([traces[i] for i in sampled], p, cam, u_fast, u_spec)
        for name, value in zip(("bound", "flip_r", "flip_pixel", "flip_bound"), parts):
            getattr(out, name)[sampled] = value
    out.bound[out.fragile_pixel] = 1.0
    return Bounds(*(v.reshape(shape) for v in dataclasses.astuple(out)))


def _direction_bounds(traces, p, cam, u_fast, u_spec):
    """Parts 1 to 3 and the mean of part 4 for the sampled pixels ``traces``."""
    a = _arrays(traces)
    dA, dr, dW, do, dinv = (k + s for k, s in zip(_kernel_rounding(u_fast, a, p, cam),
                                                  _spec_rounding(u_spec, a, p, cam)))
    if not p["attenuation"]:
        dW = np.zeros_like(dW)  # W = 1 exactly in both
    AO, W, r, counted = a["AO"], a["W"], a["r"], a["counted"]
    has_ao = np.isfinite(AO)
    # part 3: the decisions rounding can flip. r ~ 1: in or out of the sphere
    flip_r = has_ao & (np.abs(r - 1.0) <= dr)
    # the exact point within rounding of a pixel border: rint(offset) may differ
    offset = a["t"][..., None] * a["d"][:, :, None, :]
    tie = (np.abs(np.abs(offset) % 1.0 - 0.5) <= do[..., None]).any(axis=-1)
    # the moved inverse depth within rounding of 0: in front of the eye or not
    inv = np.where(np.isfinite(a["z_S"]), 1.0 / a["z_S"], 0.0)
    sign = np.isfinite(a["z_read"]) & (np.abs(inv) <= dinv)
    unknown = tie | sign
    flip_r &= ~unknown
    fragile = flip_r | unknown
    stable = counted & ~fragile
    in_play = has_ao & (counted | fragile)
    dA = np.where(in_play, dA, 0.0)
    dW = np.where(in_play, dW, 0.0)
    # part 2, on the stable samples (those no rounding can flip): the running horizon
    # a_j = max(0, A_1..A_j) of AOs each within dA lies in [L_j, U_j], the running maxima of
    # A - dA and A + dA, so it moves by at most e_j = max(U_j - a_j, a_j - L_j)
    zero = np.zeros(AO.shape[:-1] + (1,))

    def running_max(v):  # over the stable samples, from 0
        return np.maximum(np.maximum.accumulate(np.where(stable, v, -np.inf), axis=-1), 0.0)

    a_run, U, L = running_max(AO), running_max(AO + dA), running_max(AO - dA)
    e = np.maximum(U - a_run, a_run - L)
    # the same just before each sample (for the flips)
    a_before = np.concatenate([zero, a_run[..., :-1]], axis=-1)
    e_before = np.concatenate([zero, e[..., :-1]], axis=-1)
    # WAO = sum_j a_j (W_j - W_{j+1}) over the stable samples in order (Abel), W_{n+1} = 0;
    # with the kernel's W within dW: sum_j e_j (|W_j - W_{j+1}| + dW_j + dW_{j+1}), and the
    # weights' own error sum_j dW_j (a_j - a_{j-1} + e_j + e_{j-1})
    order = np.argsort(~stable, axis=-1, kind="stable")  # the stable samples first, in order

    def compressed(v):
        return np.concatenate([np.take_along_axis(np.where(stable, v, 0.0), order, axis=-1),
                               zero], axis=-1)

    Wc, dWc, ec = compressed(W), compressed(dW), compressed(e)
    rise_c = np.diff(np.concatenate([zero, compressed(a_run)[..., :-1]], axis=-1), axis=-1)
    rise_c = np.concatenate([np.maximum(rise_c, 0.0), zero], axis=-1)
    continuous = (ec[..., :-1] * (np.abs(np.diff(Wc, axis=-1)) + dWc[..., :-1] + dWc[..., 1:])).sum(-1)
    continuous += (dWc[..., :-1] * (rise_c[..., :-1] + ec[..., :-1]
                                    + np.concatenate([zero, ec[..., :-2]], axis=-1))).sum(-1)
    # part 3: a flipped sample, taken out of the spec's samples or put into the kernel's,
    # moves WAO by at most its AO jump above the stable horizon before it; an unknown one
    # (another pixel read) has AO <= 1 - sin(theta_T + bias)
    A_unknown = (1.0 - a["sin_theta_T_bias"])[..., None] + dA.max(axis=-1, keepdims=True)
    jump_out = np.where(counted & fragile, np.maximum(0.0, AO - a_before), 0.0)
    jump_in = np.where(in_play & fragile, np.maximum(0.0, AO + dA - a_before + e_before), 0.0)
    jump_in = np.where(unknown, np.maximum(jump_in, A_unknown - a_before + e_before), jump_in)
    flips = (jump_out + jump_in).sum(axis=-1)
    a_top = np.maximum(np.where(in_play, AO + dA, 0.0).max(axis=-1, initial=0.0),
                       np.where(unknown, A_unknown, 0.0).max(axis=-1, initial=0.0))
    b_dir = continuous + flips + (p["steps"] + 3) * u_fast * a_top
    n_dir = p["directions"]
    mean_rounding = (u_fast + u_spec) * (n_dir + 2) * np.abs(a["WAO"]).sum(axis=-1) / n_dir
    return (b_dir.sum(axis=-1) / n_dir + mean_rounding, flip_r.sum(axis=(1, 2)),
            unknown.sum(axis=(1, 2)), flips.sum(axis=-1) / n_dir)


@dataclasses.dataclass
class Comparison:
    """``hbao`` against ``hbao_spec`` at every pixel, with each pixel's bound."""

    fast: np.ndarray
    spec: np.ndarray
    bounds: Bounds
    seconds: float  # the specification's time

    @property
    def bound(self) -> np.ndarray:
        return self.bounds.bound

    @property
    def diff(self) -> np.ndarray:
        return np.abs(self.fast.astype(np.float64) - self.spec)

    def summary(self) -> str:
        d, b = self.diff, self.bound
        worst = np.unravel_index(int(np.argmax(d)), d.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(b > 0, d / b, np.where(d > 0, np.inf, 0.0))
        bb = self.bounds
        return (f"max |diff| {d.max():.3g} at {tuple(int(i) for i in worst)} (bound there "
                f"{b[worst]:.3g}); max diff/bound {ratio.max():.3g}; median bound "
                f"{np.median(b[b > 0]) if (b > 0).any() else 0:.3g}; samples that may flip: "
                f"{int(bb.flip_r.sum())} at r ~ 1, {int(bb.flip_pixel.sum())} at a pixel "
                f"border (largest flip bound {bb.flip_bound.max():.3g}); "
                f"{int(bb.fragile_pixel.sum())} pixels at R_px ~ 1")


def compare(gb: GBuffer, **params) -> Comparison:
    """Run both at every pixel; each pixel's bound from its trace."""
    u_fast = U64 if gb.dtype == np.float64 else U32
    fast = hbao(gb, **params)
    t0 = time.perf_counter()
    h, w = gb.shape
    traces = [hbao_pixel(gb, y, x, trace=True, **params) for y in range(h) for x in range(w)]
    seconds = time.perf_counter() - t0
    values = np.array([tr.value for tr in traces]).reshape(h, w)
    return Comparison(fast, values, pixel_bounds(traces, (h, w), gb.camera, u_fast), seconds)


def assert_within_bound(c: Comparison, label: str) -> None:
    over = c.diff > c.bound
    assert not over.any(), (
        f"{label}: hbao and hbao_spec differ beyond the derived bound at {int(over.sum())} "
        f"pixel(s), first {tuple(int(i) for i in np.argwhere(over)[0])}; {c.summary()}")


# ---------------------------------------------------------------------------- built-in scenes
#: Parameter sets, each ``(size, guard band, float64, params)``: every kernel path at least
#: once (groups of 4, 2 and 1 directions; steps beyond the gathered 8; offsets clipped into
#: the pad; a guard band that is not a multiple of the tile).
PARAM_SETS = {
    "defaults": ((40, 30), 0, False, {}),
    "bias-0": ((32, 24), 0, False, dict(angle_bias_deg=0.0, directions=4, steps=6)),
    "no-attenuation": ((32, 24), 0, False, dict(attenuation=False, directions=6, steps=5)),
    "no-jitter": ((32, 24), 0, False, dict(jitter=False, directions=5, steps=4)),
    "max-radius-px": ((32, 24), 0, False, dict(radius=1.5, max_radius_px=3.0, directions=8,
                                               steps=3, seed=5)),
    "huge-radius": ((24, 18), 0, False, dict(radius=30.0, directions=4, steps=3)),
    "guard-band": ((26, 18), 3, False, dict(directions=4, steps=10, seed=7)),
    "float64": ((32, 24), 0, True, dict(angle_bias_deg=10.0, directions=8, steps=4)),
}


@pytest.mark.parametrize("name", builtin_scene_names())
@pytest.mark.parametrize("param_set", list(PARAM_SETS))
def test_hbao_equals_spec_on_builtin_scenes(name, param_set):
    (w, h), guard, f64, params = PARAM_SETS[param_set]
    gb = scene_gbuffer(name, w, h, guard)
    if f64:
        gb = as_float64(gb)
    params = scene_params(name, **params)
    c = compare(gb, **params)
    assert c.fast.dtype == gb.dtype and c.spec.dtype == np.float64
    # an empty pixel is 0 in both, exactly
    empty = ~np.isfinite(gb.depth[0])
    assert (c.fast[empty] == 0).all() and (c.spec[empty] == 0).all()
    assert_within_bound(c, f"{name} {param_set} {params}")


def test_hbao_equals_spec_on_a_sampled_layer_1():
    # layer 1 of a peeled G-buffer: evaluated and sampled (sample_layers=1)
    gb = scene_gbuffer("default", 32, 24, layers=2)
    assert np.isfinite(gb.depth[1]).sum() > 100
    c = compare(gb, layer=1, radius=0.5, directions=4, steps=4)
    assert_within_bound(c, "default layer 1")
    assert (c.spec[~np.isfinite(gb.depth[1])] == 0).all()


def test_hbao_equals_spec_in_whole_blocks():
    # the kernel's whole-block path (a fully active block of BLOCK pixels, read by slicing,
    # with one pattern for all of them) only runs on images of at least 32 x 512 covered
    # pixels: the spec at a sample of its pixels (a pixel's value does not depend on others)
    rows, cols = fast_module.BLOCK
    cam = ssao_ref.Camera(cols, rows, fov_y_deg=5.0)
    d = cam.pixel_directions_eye()
    depth = 3.0 / (d @ np.array([0.05, 0.4, 1.0]) / -np.linalg.norm([0.05, 0.4, 1.0]))
    yy, xx = np.mgrid[:rows, :cols]
    depth = depth + 0.02 * np.sin(xx / 5.0) * np.cos(yy / 3.0) + 0.03 * ((xx // 37) % 2)
    gb = gbuffer_from_depth(depth.astype(np.float32), cam)
    params = dict(radius=0.05, directions=8, steps=6)
    fast = hbao(gb, **params)
    assert (0.05 * cam.focal_px / depth >= 1).all()  # every pixel active: whole blocks
    rng = np.random.default_rng(1)
    where = list(zip(rng.integers(0, rows, 60).tolist(), rng.integers(0, cols, 60).tolist()))
    traces = [hbao_pixel(gb, y, x, trace=True, **params) for y, x in where]
    bound = pixel_bounds(traces, (len(where),), cam, U32).bound
    diff = np.abs(np.array([fast[y, x] for y, x in where], np.float64)
                  - [tr.value for tr in traces])
    assert (diff <= bound).all(), (diff.max(), where[int(np.argmax(diff - bound))])
    assert fast.max() > 0.05  # the bumps occlude


# ---------------------------------------------------------------------------- generated inputs
@st.composite
def gbuffers(draw):
    """A small G-buffer: fronto-parallel slabs with empty pixels (normals from depth), a
    triangulated tilted plane or a triangle soup (rasterized, possibly with a guard band); in
    float32 or float64."""
    w, h = draw(st.integers(8, 16)), draw(st.integers(8, 12))
    kind = draw(st.sampled_from(["slabs", "plane", "soup"]))
    if kind == "slabs":
        depth = draw(sst.depth_images(height=st.just(h), width=st.just(w)))
        cam = draw(sst.cameras(width=st.just(w), height=st.just(h)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gb = gbuffer_from_depth(depth, cam)
    elif kind == "plane":
        mesh, cam = draw(sst.planar_triangulations(camera=sst.cameras(
            width=st.just(w), height=st.just(h), fov_y_deg=st.floats(20.0, 90.0))))
        gb = rasterize(mesh, cam)
    else:
        mesh = draw(sst.triangle_soups(count=st.integers(1, 24)))
        cam = draw(sst.cameras(width=st.just(w), height=st.just(h),
                               target=st.just((0.0, 0.0, 0.0)), distance=st.floats(2.0, 8.0)))
        cam = cam.with_guard_band(draw(st.integers(0, 3)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gb = rasterize(mesh, cam)
    return as_float64(gb) if draw(st.booleans()) else gb


@st.composite
def cases(draw):
    """A generated G-buffer and HBAO parameters. The radius is drawn as the projected radius
    ``R_px`` at the median covered depth (0.5 to 12 px), so that pixels are sampled; a sphere
    may hold the eye (``R > z_P``), where samples can fall behind it
    (:func:`test_hbao_counts_no_sample_behind_the_eye`)."""
    gb = draw(gbuffers())
    depth = gb.depth[0][np.isfinite(gb.depth[0])]
    z = float(np.median(depth)) if depth.size else 1.0
    params = draw(st.fixed_dictionaries({
        "directions": st.integers(1, 8),
        "steps": st.integers(1, 6),
        "angle_bias_deg": st.sampled_from([0.0, 10.0, 30.0, 60.0]),
        "attenuation": st.booleans(),
        "jitter": st.booleans(),
        "seed": st.integers(0, 2**16),
        "max_radius_px": st.none() | st.floats(1.0, 8.0),
    }))
    params["radius"] = draw(st.floats(0.5, 12.0)) * z / gb.camera.focal_px
    return gb, params


@given(cases())
def test_hbao_equals_spec_on_generated_gbuffers(case):
    gb, params = case
    c = compare(gb, **params)
    assert c.fast.dtype == gb.dtype
    assert_within_bound(c, f"{gb.dtype} {gb.shape} guard {gb.camera.guard_band} {params}")


def test_hbao_counts_no_sample_behind_the_eye():
    """Found by this file: the kernel counted a sample whose inverse depth, moved along P's
    tangent plane, is negative (the point lies behind the eye): r = |H / z_S| / g_S < 0 passed
    r^2 < 1. It now ignores it, as the specification does."""
    # P (depth 1) on a plane seen almost edge-on (N . dir_P = -0.01), its neighbours to the
    # right at depth 2, R = 4 > z_P (the sphere holds the eye). The first sample of direction
    # 0 (x 7.96, pixel (4, 7)) moved along P's tangent plane gets 1 / z_S = 1/2 - 6.41 < 0
    # (z_S = -0.169, behind the eye), that of direction 1 (pixel (7, 4)) 1 - 1.71 < 0. The
    # specification ignores both (sample_is_ignored, "behind_eye"); the kernel counted them
    # (r = -0.30 and -0.64, AO = 0.0068 and 0.054, W AO = 0.0062 and 0.0317): occlusion 0.0095
    # where the specification gives 0.
    cam = ssao_ref.Camera(8, 8, fov_y_deg=60.0)
    d = cam.pixel_directions_eye()
    depth = np.full((8, 8), 1.0)
    depth[:, 5:] = 2.0
    y, x = 4, 4
    ray = d[y, x] / np.linalg.norm(d[y, x])
    edge_on = np.cross(ray, [math.cos(5 * math.pi / 12), math.sin(5 * math.pi / 12), 0.0])
    n_P = edge_on / np.linalg.norm(edge_on) - 0.01 * ray
    normal = np.zeros((8, 8, 3))
    normal[..., 2] = 1.0
    normal[y, x] = n_P / np.linalg.norm(n_P)
    gb = GBuffer(depth[None], (d * depth[..., None])[None], normal[None],
                 np.zeros((1, 8, 8), np.int32), cam)
    params = dict(radius=4.0, directions=4, steps=4, angle_bias_deg=0.0, jitter=False)
    tr = hbao_pixel(gb, y, x, trace=True, **params)
    first = tr.directions[0].samples[0]
    assert first.ignored == "behind_eye" and first.depth < 0 and first.pixel == (4, 7)
    assert tr.directions[1].samples[0].ignored == "behind_eye"
    assert tr.value == 0.0
    c = compare(gb, **params)
    assert_within_bound(c, "a sample behind the eye")  # the kernel gave 0.0095


# ---------------------------------------------------------------------------- the bound itself
def test_the_bound_catches_a_bias_off_by_three_thousandths_of_a_degree():
    # the float32 tolerance is not vacuous: a kernel whose bias is off by 0.003 degree (its
    # sine moves by 5e-5 cos) differs from the specification beyond the bound at most occluded
    # pixels (95 % when written; 54 % at 0.001 degree)
    gb = scene_gbuffer("default", 40, 30)
    fast = hbao(gb, radius=0.5, angle_bias_deg=30.003)
    c = compare(gb, radius=0.5)
    over = np.abs(fast - c.spec) > c.bound
    sampled = c.spec > 0
    assert over[sampled].mean() > 0.5, (over[sampled].mean(), c.summary())


def test_the_float64_bound_catches_a_radius_off_by_1e_11():
    # float64: a radius off by 1e-11 relative is beyond the bound at every occluded pixel
    # (96 % at 1e-12)
    gb = as_float64(scene_gbuffer("corner", 24, 18))
    fast = hbao(gb, radius=0.5 * (1 + 1e-11), directions=4, steps=4)
    c = compare(gb, radius=0.5, directions=4, steps=4)
    over = np.abs(fast - c.spec) > c.bound
    assert over[c.spec > 0].mean() > 0.5, (over[c.spec > 0].mean(), c.summary())


# ---------------------------------------------------------------------------- the trace
def test_hbao_pixel_trace_value_is_the_value_and_the_clipped_mean_of_its_directions():
    gb = scene_gbuffer("cornell-box", 24, 18)
    checked = 0
    for params in (dict(directions=8), dict(directions=3, angle_bias_deg=0.0)):
        for y, x in np.ndindex(*gb.shape):
            tr = hbao_pixel(gb, y, x, trace=True, **params)
            value = hbao_pixel(gb, y, x, **params)
            assert tr.value == value and isinstance(value, float)
            if tr.skipped is None:
                waos = [dt.WAO for dt in tr.directions]
                assert len(waos) == params["directions"]
                assert tr.value == min(1.0, max(0.0, sum(waos) / len(waos)))
                # each direction's WAO is the sum of its samples' additions, run in order
                for dt in tr.directions:
                    assert dt.WAO == dt.samples[-1].WAO
                    assert all(s.WAO_added == 0.0 for s in dt.samples if not s.horizon_rose)
                    assert all(s.ignored is None for s in dt.samples if s.horizon_rose)
                checked += 1
            else:
                assert tr.value == 0.0 and tr.directions == ()
    assert checked > 300


def test_hbao_pixel_trace_to_dict_is_plain_json_without_nan():
    gb = scene_gbuffer("grazing-floor", 24, 18)  # sky: empty pixels and samples
    empty = np.argwhere(~np.isfinite(gb.depth[0]))[0]
    near_sky = np.argwhere(np.isfinite(gb.depth[0]))[0]
    for y, x in (empty, near_sky):
        d = hbao_pixel(gb, int(y), int(x), trace=True).to_dict()
        text = json.dumps(d, allow_nan=False)  # raises on NaN or inf
        assert json.loads(text) == d
    d = hbao_pixel(gb, int(empty[0]), int(empty[1]), trace=True).to_dict()
    assert d["skipped"] == "empty" and d["z_P"] is None and d["value"] == 0.0
    tr = hbao_pixel(gb, int(near_sky[0]), int(near_sky[1]), trace=True)
    reasons = {s.ignored for dt in tr.directions for s in dt.samples}
    assert reasons - {None} <= set(spec.IGNORED) and len(reasons) > 1
    rows = tr.rows()
    assert len(rows) == 8 * 8 and {"i", "phi_rad", "k", "AO", "WAO"} <= set(rows[0])


def test_hbao_pixel_trace_holds_the_documented_quantities():
    gb = scene_gbuffer("default", 24, 18)
    y, x = 12, 10
    tr = hbao_pixel(gb, y, x, radius=0.5, trace=True)
    assert tr.skipped is None
    cam = gb.camera
    z = float(gb.depth[0, y, x])
    assert tr.z_P == z and tr.R_px == pytest.approx(0.5 * cam.focal_px / z, rel=1e-15)
    assert tr.step_px == tr.R_px / 8
    np.testing.assert_array_equal(tr.P, np.array(tr.dir_P) * z)
    rot, jit = fast_module.rotation_tile(8, seed=0)
    assert (tr.rotation_rad, tr.jitter) == (rot[y % 4, x % 4], jit[y % 4, x % 4])
    for dt in tr.directions:
        assert dt.phi_rad == pytest.approx(2 * math.pi * dt.i / 8 + tr.rotation_rad)
        for s in dt.samples:
            assert s.t_px == pytest.approx((s.k - 1 + tr.jitter) * tr.step_px)
            if s.H is not None:
                assert s.sin_theta_H == pytest.approx(s.H[2] / np.linalg.norm(s.H))
                assert s.r == pytest.approx(np.linalg.norm(s.H) / 0.5)


# ---------------------------------------------------------------------------- scope and details
def test_hbao_spec_rejects_several_sampled_layers():
    gb = scene_gbuffer("default", 16, 12, layers=2)
    with pytest.raises(ValueError, match="ssao_ref.spec.multilayer"):
        hbao_spec(gb, sample_layers=2)
    with pytest.raises(ValueError, match="ssao_ref.spec.multilayer"):
        hbao_pixel(gb, 3, 3, sample_layers=None)  # None: both layers
    assert hbao_pixel(gb, 3, 3, layer=1, sample_layers=None) == hbao_pixel(gb, 3, 3, layer=1)
    with pytest.raises(ValueError, match="sample_layers must be <= 1"):
        hbao_spec(gb, layer=1, sample_layers=2)
    with pytest.raises(ValueError, match="layer must be < 2"):
        hbao_spec(gb, layer=2)
    with pytest.raises(ValueError, match="unknown HBAO parameter"):
        hbao_spec(gb, radius_px=3)
    with pytest.raises(ValueError, match="angle_bias_deg"):
        hbao_pixel(gb, 0, 0, angle_bias_deg=90.0)
    with pytest.raises(ValueError, match="y must be"):
        hbao_pixel(gb, 12, 0)


def test_hbao_spec_pixels_mask_computes_just_those():
    gb = scene_gbuffer("stairs", 16, 12)
    mask = np.zeros(gb.shape, bool)
    mask[3:7, 2:9] = True
    part = hbao_spec(gb, pixels=mask, directions=4, steps=3)
    full = hbao_spec(gb, directions=4, steps=3)
    assert (part[~mask] == 0).all() and (part[mask] == full[mask]).all()
    assert (full[mask] > 0).any()


def test_edge_on_clamp_is_the_kernels():
    assert spec.EDGE_ON == fast_module.EDGE_ON
    dir_P = np.array([0.3, -0.2, -1.0])
    edge_on = np.cross(dir_P, [0.0, 1.0, 0.0])  # N . dir_P = 0
    N_plane = spec.edge_on_clamp(edge_on, dir_P)
    assert np.dot(N_plane, dir_P) == pytest.approx(-spec.EDGE_ON * np.linalg.norm(dir_P),
                                                   rel=1e-9)
    facing = np.array([0.0, 0.0, 1.0])
    assert spec.edge_on_clamp(facing, dir_P) is facing


def test_nearest_pixel_rounds_a_tie_to_the_even_offset_as_numpy_rint():
    for off in (0.5, 1.5, 2.5, -0.5, -1.5, 0.49999999999999994, 2.5000000000000004):
        q = spec.nearest_pixel(10, 10, (off, -off), (30, 30))
        assert q == (10 + int(np.rint(-off)), 10 + int(np.rint(off)))
    assert spec.nearest_pixel(0, 0, (-0.6, 0.0), (4, 4)) is None


def test_pixel_pattern_is_counted_in_the_views_coordinates():
    # a guard band of b shifts the tile entry by b: the view's pixel keeps its pattern
    cam = ssao_ref.Camera(16, 12)
    rot, jit = fast_module.rotation_tile(6, seed=3)
    for b in (1, 2, 3, 5):
        banded = cam.with_guard_band(b)
        for y, x in ((0, 0), (5, 7), (11, 15)):
            assert spec.pixel_pattern(banded, y + b, x + b, 6, jitter=True, seed=3) == (
                rot[y % 4, x % 4], jit[y % 4, x % 4])
