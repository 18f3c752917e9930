"""The fast GTAO kernel (:func:`ssao_ref.methods.gtao.gtao`) equals its specification
(:mod:`ssao_ref.spec.gtao`) at every pixel, to a per-pixel rounding bound.

The kernel computes per slice and per sample in the G-buffer's dtype (unit roundoff ``u =
2**-24`` for float32, ``2**-53`` for float64); its per-pixel constants in float64, rounded
once. The specification computes everything in float64 from eye-space points. The bound
(:func:`pixel_bounds`) is computed for every pixel from the specification's trace; nothing in
it is tuned. Its derivation:

1. **Per sample, the kernel's rounding (running error analysis).** :class:`Err` carries a
   value and a bound on the kernel's absolute error for it; :func:`_kernel_samples` replays the
   kernel's own sequence of operations (its ``_kernel``, line by line) on the trace's exact
   values. Each operation's bound is rigorous, not first order: for ``a * b``
   ``|a| db + |b| da + da db`` plus the rounding ``u (|ab| + that)``; for ``a / b`` ``(da +
   |a / b| db) / (|b| - db)`` plus the rounding; for ``sqrt(a)`` ``da / sqrt(a)`` plus the
   rounding; a cast to the dtype ``u |value|``; exact operations (a whole-pixel offset, a
   power-of-two scale) none. A float64 constant carries ``u + 16 * 2**-53`` (its own float64
   chain, then the cast). This gives ``dc`` of every sample's horizon cosine (after the
   falloff lerp where there is one), ``dM`` of its mask ``g_S - |H / z_S|`` and ``do`` of its
   screen offsets, and the errors of ``cos n``, ``sin n``, ``|n_p|`` and ``t``.
2. **Decisions that rounding can flip.** A sample whose offset is within ``do`` (plus the
   specification's float64 rounding) of a pixel border may read another pixel: its cosine is
   unknown, at most 1. The kernel counts a sample fully when ``lam M >= 1`` and ignores it when
   ``lam M <= -1`` (``lam >= 2**59 / g_max``, :func:`ssao_ref.methods.gtao` ``_mask_scale``);
   a sample with ``|M| <= dM + 1 / lam`` is *fragile*: the kernel may count it with any
   value up to its cosine, or ignore it. Empty and outside samples are NaN in both.
3. **Per side, the running maximum.** The side's cosine ``c`` is a running maximum of the
   counted samples' values, then ``max(c, low)``, ``min(c, 1)``. With every stable sample
   within ``dc`` the kernel's ``c`` lies in ``[L, U]``: ``L`` the maximum of the stable
   samples' ``value - dc`` and the start and low horizons less their error, ``U`` that of
   every sample that may count (stable or fragile) ``value + dc``, 1 for an unknown one, the
   start and low horizons plus their error, capped at 1. So does the specification's, so the
   side's error is ``Dc = max(U - c, c - L)``.
4. **Per slice.** Eq. 10's ``a(c)`` (``h = acos c``) has ``|da / dc| = |cos(h - n)| <= 1``,
   and the bent-normal integrals ``F_V, F_t`` have ``|dF / dc| = |c or s| |cos(h - n)| <= 1``,
   so the slice's visibility moves by at most ``|n_p| (Dc_- + Dc_+)`` and each bent component
   by at most ``2 |n_p| (Dc_- + Dc_+)`` (``|V_i|, |t_i| <= 1``) for the error of ``c``; the
   kernel's own evaluation at its ``c`` (``acos`` within ``K u acos(c)``: for float32 the
   kernel's :func:`ssao_ref.methods.gtao.acos_float32`, ``K =`` its ``ACOS_FLOAT32_ERROR`` = 3,
   measured over every float32 in [-1, 1] by ``benchmarks/bench_gtao.py --acos`` and checked
   on a sample below; for float64 ``np.arccos``, within 1 ulp, ``<= 2 u acos(c)``: NumPy's
   ``numpy/_core/tests/data/umath-validation-set-arccos.csv``) and its
   ``cos n``, ``sin n``, ``|n_p|``, ``t`` errors are replayed by :class:`Err`.
5. **Per pixel.** The mean over slices is formed in float64 (``(slices + 2) 2**-53`` of the
   sum), the power ``x^p`` (XeGTAO's 2.2) is ``p max(1, x)^(p - 1)``-Lipschitz, the clip
   1-Lipschitz; the bent normal's normalisation moves a component by at most ``2 |dB|_2 / |B|``;
   the output rounds to the dtype (``2**-24`` for float32). The specification's own float64
   rounding adds ``64 2**-53 (1 + max |P| / |S - P| / sin h)`` per slice (about 20 operations
   per chain, three chains), as before this kernel moved to float32.

Tests check the bound is not vacuous (a radius off by 1e-9 in float64 and by 1e-4 in float32
exceeds it somewhere), and the answer's independence of the chunk size, of the image size
(sampled pixels of a 512 x 512 render) and of which other pixels are computed.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ssao_ref import builtin_scene, gbuffer_from_depth, rasterize
from ssao_ref.methods import gtao as fast_module
from ssao_ref.methods.gtao import GTAOParams, gtao
from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.scene.camera import Camera
from ssao_ref.spec.gtao import gtao_pixel, gtao_spec
from ssao_ref.testing import strategies as sst

U32 = 2.0**-24
U64 = 2.0**-53
C_SPEC = 64  # part 5 of the module docstring
ACOS_REL = {np.float32: fast_module.ACOS_FLOAT32_ERROR, np.float64: 2.0}  # part 4


def as_float64(gb: GBuffer) -> GBuffer:
    return dataclasses.replace(gb, depth=gb.depth.astype(np.float64),
                               position=gb.position.astype(np.float64),
                               normal=gb.normal.astype(np.float64))


@functools.cache
def scene_gbuffer(name: str, width: int, height: int, layers: int = 1, guard_band: int = 0):
    sc = builtin_scene(name)
    cam = sc.camera.resized(width, height)
    if guard_band:
        cam = cam.with_guard_band(guard_band)
    return rasterize(sc.mesh, cam, layers=layers)


# ---------------------------------------------------------------------------- running errors
class Err:
    """A value (float64, the exact quantity to float64 rounding) and a bound on the kernel's
    absolute error of it (module docstring, part 1). ``u`` is the kernel's unit roundoff."""

    __slots__ = ("v", "e", "u")
    __array_ufunc__ = None  # ndarray <op> Err defers to Err's reflected operations

    def __init__(self, v, e, u):
        self.v, self.e, self.u = np.asarray(v, float), np.asarray(e, float), u

    def _r(self, v, e):  # the operation's own rounding, at the computed magnitude
        return Err(v, e + self.u * (np.abs(v) + e), self.u)

    def __add__(self, o):
        o = _lift(o, self.u)
        return self._r(self.v + o.v, self.e + o.e)

    def __sub__(self, o):
        o = _lift(o, self.u)
        return self._r(self.v - o.v, self.e + o.e)

    def __rsub__(self, o):
        return _lift(o, self.u) - self

    def __mul__(self, o):
        o = _lift(o, self.u)
        return self._r(self.v * o.v, np.abs(self.v) * o.e + np.abs(o.v) * self.e + self.e * o.e)

    __radd__, __rmul__ = __add__, __mul__

    def __truediv__(self, o):
        o = _lift(o, self.u)
        v = self.v / o.v
        room = np.abs(o.v) - o.e
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(room > 0, (self.e + np.abs(v) * o.e) / room, np.inf)
        return self._r(v, e)

    def __rtruediv__(self, o):
        return _lift(o, self.u) / self

    def __neg__(self):
        return Err(-self.v, self.e, self.u)

    def sqrt(self):
        v = np.sqrt(np.maximum(self.v, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            e = np.where(v > 0, self.e / v, np.sqrt(self.e))
        return self._r(v, e)

    def acos(self, k):
        """``acos`` of an input taken as exact (part 4), within ``k u acos``."""
        v = np.arccos(np.clip(self.v, -1.0, 1.0))
        return Err(v, k * self.u * v, self.u)


def _lift(x, u) -> Err:
    return x if isinstance(x, Err) else Err(x, 0.0, u)


def const(v, u) -> Err:
    """A float64 constant rounded once to the dtype (part 1)."""
    v = np.asarray(v, float)
    return Err(v, (u + 16 * U64) * np.abs(v), u)


# ---------------------------------------------------------------------------- the bound
@dataclasses.dataclass
class Bounds:
    """Each pixel's bounds (``(H, W)``) and what went into them."""

    occlusion: np.ndarray
    bent: np.ndarray
    fragile: np.ndarray  # samples within rounding of the sphere (count per pixel)
    unknown: np.ndarray  # samples within rounding of a pixel border


def _arrays(traces, gb, p):
    """The sampled pixels' traces as arrays: ``(n, 1, 1, 1)`` per pixel, ``(n, K, 1, 1)`` per
    slice, ``(n, K, J, 2)`` per sample (last axis: side +, side -); None as NaN."""
    def px(f):
        return np.array([f(tr) for tr in traces], float).reshape(-1, 1, 1, 1)

    def sl(f):
        return np.array([[f(s) for s in tr.slices] for tr in traces], float)[:, :, None, None]

    def sm(f):
        return np.array([[[[f(s.samples[2 * j + i]) for i in (0, 1)] for j in range(p.steps)]
                          for s in tr.slices] for tr in traces], float)

    nan = math.nan
    depth = gb.depth[p.layer]
    a = dict(
        u=px(lambda t: t.dir_P[0]), v=px(lambda t: t.dir_P[1]), z_P=px(lambda t: t.z_P),
        z_own=px(lambda t: float(depth[t.y, t.x])), R_px=px(lambda t: t.R_px),
        jit=px(lambda t: t.jitter), P_len=px(lambda t: math.sqrt(sum(c * c for c in t.P))),
        phi=sl(lambda s: s.phi_rad), n=sl(lambda s: s.n_rad), w=sl(lambda s: s.n_p_weight),
        c_m=sl(lambda s: s.horizon_cos[0]), c_p=sl(lambda s: s.horizon_cos[1]),
        t_px=sm(lambda s: s.t_px), z_read=sm(lambda s: nan if s.depth_read is None
                                             else s.depth_read),
        qy=sm(lambda s: nan if s.pixel is None else s.pixel[0]),
        qx=sm(lambda s: nan if s.pixel is None else s.pixel[1]),
        counted=sm(lambda s: s.ignored is None) == 1.0,
        at_centre=sm(lambda s: s.ignored == "at_centre") == 1.0,
        cos_h=sm(lambda s: nan if s.cos_h is None else s.cos_h),
        dist=sm(lambda s: nan if s.r is None else s.r * traces[0].R_eff))
    for i, name in enumerate("xyz"):
        a["N" + name] = px(lambda t, i=i: t.N[i])
        a["Np" + name] = px(lambda t, i=i: t.N_plane[i])
        a["V" + name] = px(lambda t, i=i: t.V[i])
    a["bent_sum"] = np.array([np.sum([s.bent for s in tr.slices], axis=0) for tr in traces])
    a["vis"] = np.array([[s.visibility for s in tr.slices] for tr in traces])
    a["mean"] = np.array([tr.visibility_mean for tr in traces])
    ys = np.array([tr.y for tr in traces]).reshape(-1, 1, 1, 1)
    xs = np.array([tr.x for tr in traces]).reshape(-1, 1, 1, 1)
    a["py"], a["px"] = ys, xs
    return a


def _kernel_replay(a, p, cam, u, g_max):
    """Parts 1-4 for the sampled pixels: per side the error ``Dc`` of the horizon cosine,
    per slice the kernel's visibility and bent chains (:class:`Err`) at the specification's
    cosines, and the counts of fragile and unknown samples."""
    s, R, J = cam.pixel_size, p.radius * p.radius_multiplier, p.steps
    view = p.slice_angles == "view"
    hbao_rule = p.sample_distribution_power == 1.0 and p.min_skip_px == 0.0
    uu, vv, z_P = a["u"], a["v"], a["z_P"]
    m = uu * uu + vv * vv + 1.0
    sm = np.sqrt(m)
    # -- per pixel (float64, rounded once)
    gP = const(R / z_P, u)
    kP = const(sm / (R / z_P), u)
    NpP = z_P * (a["Npx"] * uu + a["Npy"] * vv - a["Npz"])
    G0, G1 = const(R * s * a["Nx"] / NpP, u), const(-R * s * a["Ny"] / NpP, u)
    su, sv, inv_sm = const(s * uu, u), const(s * vv, u), const(1.0 / sm, u)
    N = [Err(a["N" + k], 0.0, u) for k in "xyz"]  # the G-buffer's own values: exact
    V = [a["V" + k] for k in "xyz"]
    nv = V[0] * a["Nx"] + V[1] * a["Ny"] + V[2] * a["Nz"]
    nv_d, nv2 = const(nv, u), const(nv * nv, u)
    Vd = [const(c, u) for c in V]
    if view:
        e0, e1, e2 = 1.0 - V[0] * V[0], -V[0] * V[1], -V[0] * V[2]
        ln = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        E1 = [e0 / ln, e1 / ln, e2 / ln]
        E2 = [E1[1] * V[2] - E1[2] * V[1], E1[2] * V[0] - E1[0] * V[2],
              E1[0] * V[1] - E1[1] * V[0]]
        E1d, E2d = [const(c, u) for c in E1], [const(c, u) for c in E2]
    # -- per slice
    c, sn = const(np.cos(a["phi"]), u), const(np.sin(a["phi"]), u)
    if view:  # the kernel's closed forms of t's screen line, N . t and eps (its _kernel)
        dxr = c + sn * const(-(uu * vv) / sm, u)
        dyr = sn * const((1.0 + vv * vv) / sm, u)
        inv_len = 1.0 / (dxr * dxr + dyr * dyr).sqrt()
        nt = c * const(sum(a["N" + k] * E1[i] for i, k in enumerate("xyz")), u) \
            + sn * const(a["Ny"] * E2[1] + a["Nz"] * E2[2], u)
        tvr = c * const(s * uu / sm, u) + sn * const(-s * vv, u)
    else:
        wv = c * Vd[0] + sn * Vd[1]
        t = [c - wv * Vd[0], sn - wv * Vd[1], -(wv * Vd[2])]
        inv_t = 1.0 / (t[0] * t[0] + t[1] * t[1] + t[2] * t[2]).sqrt()
        t = [ti * inv_t for ti in t]
        dxr, dyr, inv_len = c, -sn, None
        if p.bent_frame == "rotated":  # XeGTAO's bent tangent: w turned onto V (the kernel's
            # kr = wv / (1 + V_z) with the constant rounded once, then c - V_x kr, ...)
            kr = wv * const(1.0 / (1.0 + V[2]), u)
            rot = [c - Vd[0] * kr, sn - Vd[1] * kr, -wv]
        nt = N[0] * t[0] + N[1] * t[1] + N[2] * t[2]
        tvr = (su * dxr - sv * dyr) * inv_sm
    n_p = (nv2 + nt * nt).sqrt()
    cos_n, sin_n = nv_d / n_p, nt / n_p
    if hbao_rule:
        step = const(a["R_px"] / J, u)
        si = step * inv_len if inv_len is not None else step
        sv0, sv1, sv2 = si * dxr, si * dyr, si * tvr
        K2 = const((a["R_px"] / J) ** 2 * (s * s), u) - sv2 * sv2
        if p.step_noise == "jitter":  # a = j + jitter, added in the dtype
            aa = const(a["jit"], u) + np.arange(J).reshape(1, 1, J, 1)
        else:  # the table's j + noise, rounded once
            aa = const(a["t_px"][..., :1] / (a["R_px"] / J), u)
        off0, off1, tv = sv0 * aa, sv1 * aa, sv2 * aa
        t2K = (K2 * aa) * aa
    else:
        tt = const(a["t_px"][..., :1], u)
        if inv_len is not None:
            dx, dy, tv_unit = dxr * inv_len, dyr * inv_len, tvr * inv_len
        else:
            dx, dy, tv_unit = dxr, dyr, tvr
        K2 = const(s * s, u) - tv_unit * tv_unit
        off0, off1, tv = tt * dx, tt * dy, tt * tv_unit
        t2K = (tt * tt) * K2
    # -- per sample: which pixel (part 2)
    side = np.array([1.0, -1.0])
    spec_off = 32 * U64 * (np.abs(off0.v) + np.abs(off1.v) + a["t_px"] + 1.0)
    tie = np.zeros(a["t_px"].shape, bool)
    for o in (off0, off1):
        frac = np.abs(np.abs(o.v) % 1.0 - 0.5)
        tie |= np.broadcast_to(frac <= o.e + spec_off, tie.shape)
    pix0, pix1 = np.rint(off0.v), np.rint(off1.v)  # side +'s offsets; side - reads their negatives
    readable = np.isfinite(a["z_read"]) & (a["z_read"] > 0)
    with np.errstate(invalid="ignore"):
        # the trace's pixel is the one the kernel reads (where there is no tie)
        agree = ~readable | ((a["qx"] - a["px"]) == side * pix0) & ((a["qy"] - a["py"]) == side * pix1)
    assert np.all(agree | tie), "a sample read another pixel than the specification's"
    if p.snap_samples:
        tv = ((pix0 * su) - (pix1 * sv)) * inv_sm
        t2K = ((pix0 * pix0 + pix1 * pix1) * const(s * s, u)) - tv * tv
        ck, corr = -tv, None
    else:
        r0, r1 = Err(off0.v - pix0, off0.e, u), Err(off1.v - pix1, off1.e, u)  # exact: Sterbenz
        corr = r0 * G0 + r1 * G1
        ck = corr * kP - tv
    with np.errstate(divide="ignore", invalid="ignore"):
        g_read = const(R / a["z_read"], u)
        same = (a["z_read"] == a["z_own"]) & (p.centre_depth_scale == 1.0)
        delta = g_read - gP
        delta = Err(np.where(same, 0.0, delta.v), np.where(same, 0.0, delta.e), u)
        sigma = delta * kP
        e = Err(np.where(side > 0, (sigma + ck).v, (sigma - ck).v),
                np.where(side > 0, (sigma + ck).e, (sigma - ck).e), u)
        hh = (e * e + t2K).sqrt()
        cos = e / hh
        if corr is None:
            gS = g_read
        else:
            gp, gm = g_read + corr, g_read - corr
            gS = Err(np.where(side > 0, gp.v, gm.v), np.where(side > 0, gp.e, gm.e), u)
        M = gS - hh
        low = Err(np.where(side > 0, -sin_n.v, sin_n.v), sin_n.e + 0 * side, u)
        val = cos
        if p.falloff_range > 0.0:
            f = p.falloff_range
            fw = (hh / gS) * const(-1.0 / f, u) + const(1.0 / f, u)
            fw = Err(np.clip(fw.v, 0.0, 1.0), fw.e, u)
            val = low + fw * (cos - low)
    # part 2: stable or fragile (lam >= 2**59 / g_max: 1 / lam <= g_max 2**-59)
    thr = g_max * (2.0**-59 if u == U32 else 2.0**-499)
    good = readable & ~tie
    stable_in = good & (M.v - M.e >= thr)
    stable_out = good & (M.v + M.e <= -thr)
    at_centre_ignored = a["at_centre"] & p.snap_samples & (pix0 == 0) & (pix1 == 0) & same
    stable_in &= ~a["at_centre"]
    fragile = good & ~stable_in & ~stable_out & ~at_centre_ignored
    unknown = tie | (a["at_centre"] & ~at_centre_ignored)
    # the replay is the specification's arithmetic (to float64 rounding), and its decisions
    assert not np.any(stable_in & ~a["counted"]) and not np.any(stable_out & a["counted"])
    ok = stable_in & np.isfinite(a["cos_h"])
    assert np.allclose(cos.v[ok], a["cos_h"][ok], rtol=0, atol=1e-9)
    # part 3: per side, [L, U] around the running maximum
    init = low  # the kernel starts at the low horizons (its lines 24-25 clamp)
    hi = np.where(stable_in | fragile, val.v + val.e, -np.inf)
    hi = np.where(unknown, 1.0, hi)
    lo = np.where(stable_in, val.v - val.e, -np.inf)
    U = np.maximum(np.maximum(init.v + init.e, low.v + low.e), hi.max(axis=2, keepdims=True))
    L = np.maximum(np.maximum(init.v - init.e, low.v - low.e), lo.max(axis=2, keepdims=True))
    U, L = np.minimum(U, 1.0), np.minimum(L, 1.0)
    # the specification's clamped cosines (sides +, -): max(c, cos(n -+ pi/2)), at most 1
    c_spec = np.concatenate([np.minimum(1.0, np.maximum(a["c_p"], -np.sin(a["n"]))),
                             np.minimum(1.0, np.maximum(a["c_m"], np.sin(a["n"])))], axis=-1)
    assert np.all(L <= c_spec + 1e-9) and np.all(c_spec <= U + 1e-9)
    Dc = np.maximum(np.maximum(U - c_spec, c_spec - L), 0.0)  # (n, K, 1, 2)
    # part 4: the kernel's slice chain at the specification's cosines (taken as exact)
    ce = Err(c_spec, 0.0, u)
    H = ce.acos(ACOS_REL[np.float32 if u == U32 else np.float64])
    q = (1.0 - ce) * (1.0 + ce)
    S = q.sqrt()
    Sc = S * ce

    def pm(x):  # (side +, side -) as two Err
        e = np.broadcast_to(x.e, x.v.shape)
        return Err(x.v[..., :1], e[..., :1], u), Err(x.v[..., 1:], e[..., 1:], u)

    (Scp, Scm), (Hp, Hm), (qp, qm), (Sp, Sm), (cp, cm) = pm(Sc), pm(H), pm(q), pm(S), pm(ce)
    X = (Scp - Scm) - (Hp - Hm)
    lerp = p.normal_length_lerp
    if lerp == 0.0:  # |n_p| cos n = N . V, |n_p| sin n = N . t
        wc, ws = nv_d, nt
    else:
        weight = n_p + const(lerp, u) * (1.0 - n_p)
        wc, ws = weight * cos_n, weight * sin_n
    wA = wc * (qp + qm) - ws * X
    s3p, s3m = Sp * qp, Sm * qm
    S3 = s3p - s3m
    C3 = (cp * cp) * cp + (cm * cm) * cm
    C1 = cp + cm
    wbV = wc * (2.0 - C3) + ws * S3
    wt = wc * S3 + ws * ((C3 - 3.0 * C1) + 4.0)
    if not view and p.bent_frame == "rotated":
        t = rot  # (the bent normal's tangent; the slice's own t served the occlusion above)
    return dict(Dc=Dc, wA=wA, wbV=wbV, wt=wt, t=None if view else t, c=c, sn=sn, Vd=Vd,
                E=(E1d, E2d) if view else None, fragile=fragile.sum(axis=(1, 2, 3)),
                unknown=unknown.sum(axis=(1, 2, 3)))


def _sum_slices(x: Err) -> Err:
    """The kernel's running sum over the slices (axis 1), rounded at every addition."""
    e = np.broadcast_to(x.e, x.v.shape)
    total = Err(x.v[:, :1], e[:, :1], x.u)
    for k in range(1, x.v.shape[1]):
        total = total + Err(x.v[:, k:k + 1], e[:, k:k + 1], x.u)
    return total


def pixel_bounds(gb: GBuffer, traces, p: GTAOParams) -> Bounds:
    """The bounds of every pixel (module docstring), from the specification's traces
    (row-major)."""
    cam = gb.camera
    dt = gb.depth.dtype
    u = U32 if dt == np.float32 else U64
    out_round = U32 if dt == np.float32 else 0.0
    shape = gb.shape
    occ_b = np.full(len(traces), out_round)
    bent_b = np.full(len(traces), out_round)
    frag, unk = np.zeros(len(traces), int), np.zeros(len(traces), int)
    sampled = [i for i, tr in enumerate(traces) if tr.skipped is None]
    if sampled:
        trs = [traces[i] for i in sampled]
        a = _arrays(trs, gb, p)
        depth = gb.depth[p.layer].astype(np.float64)
        ok = np.isfinite(depth) & (depth > 0)
        R = p.radius * p.radius_multiplier
        g_max = float(np.max((R / depth[ok]).astype(dt)))
        k = _kernel_replay(a, p, cam, u, g_max)
        K = p.slices
        w = a["w"][:, :, 0, 0]
        Dc = k["Dc"][:, :, 0, :].sum(axis=-1)  # (n, K)
        vis_err = (0.5 * k["wA"].e[:, :, 0, 0] + w * Dc).sum(axis=1) / K
        vis_err += (K + 2) * U64 * np.abs(a["vis"]).sum(axis=1) / K  # the float64 mean
        if p.final_value_power != 1.0:
            pw = p.final_value_power
            vis_err *= pw * np.maximum(1.0, a["mean"] + vis_err) ** (pw - 1.0)
        # the bent normal, in the kernel's scale (3 times the specification's)
        bV = _sum_slices(k["wbV"])
        if k["E"] is not None:
            b0, b1 = _sum_slices(k["wt"] * k["c"]), _sum_slices(k["wt"] * k["sn"])
            B = [k["Vd"][0] * bV + k["E"][0][0] * b0]  # e2_x = 0
            B += [k["Vd"][i] * bV + k["E"][0][i] * b0 + k["E"][1][i] * b1 for i in (1, 2)]
        else:
            B = [k["Vd"][i] * bV + _sum_slices(k["wt"] * k["t"][i]) for i in range(3)]
        lip = 3.0 * 2.0 * (w * Dc).sum(axis=1)
        dB = np.sqrt(sum((np.broadcast_to(b.e, b.v.shape).reshape(len(trs), -1)[:, 0] + lip) ** 2
                         for b in B))
        length = 3.0 * np.linalg.norm(a["bent_sum"], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            bent_err = np.where(length > 0, 2.0 * dB / length, 2.0)
        # part 5: the specification's own float64 rounding
        with np.errstate(divide="ignore", invalid="ignore"):
            amp = a["P_len"] / a["dist"] / np.sqrt(np.maximum(1.0 - a["cos_h"] ** 2, 1e-30))
        amp = np.where(a["counted"], amp, 1.0).max(axis=(1, 2, 3))
        spec_err = C_SPEC * U64 * np.maximum(amp, 1.0) * K
        occ_b[sampled] += vis_err + spec_err
        with np.errstate(divide="ignore", invalid="ignore"):
            bent_b[sampled] += np.minimum(bent_err + np.where(length > 0, 3 * spec_err / length,
                                                              2.0), 2.0)
        frag[sampled], unk[sampled] = k["fragile"], k["unknown"]
    return Bounds(occ_b.reshape(shape), bent_b.reshape(shape), frag.reshape(shape),
                  unk.reshape(shape))


def compare(gb: GBuffer, pixels=None, **params):
    """Assert the kernel equals the specification at every pixel (or those of the mask
    ``pixels``) within its bound; returns ``(largest occlusion difference, largest ratio
    difference / bound, bounds)``."""
    res = gtao(gb, **params)
    p = GTAOParams(**params).resolved()
    assert res.occlusion.dtype == gb.depth.dtype and res.bent_normal.dtype == gb.depth.dtype
    where = list(np.ndindex(*gb.shape)) if pixels is None else list(zip(*np.nonzero(pixels)))
    traces = [gtao_pixel(gb, y, x, trace=True, **params) for y, x in where]
    if pixels is None:
        b = pixel_bounds(gb, traces, p)
        occ_b, bent_b = b.occlusion.ravel(), b.bent.ravel()
    else:
        b = pixel_bounds(gbuffer_shaped(gb, len(traces)), traces, p)
        occ_b, bent_b = b.occlusion.ravel(), b.bent.ravel()
    worst, ratio = 0.0, 0.0
    for (y, x), tr, ob, bb in zip(where, traces, occ_b, bent_b):
        d_occ = abs(float(res.occlusion[y, x]) - tr.value)
        d_bent = float(np.max(np.abs(res.bent_normal[y, x].astype(np.float64)
                                     - np.array(tr.bent_normal))))
        assert d_occ <= ob, (y, x, d_occ, ob, p)
        assert d_bent <= bb, (y, x, d_bent, bb, p)
        worst, ratio = max(worst, d_occ), max(ratio, d_occ / ob if ob > 0 else 0.0)
    return worst, ratio, b


def gbuffer_shaped(gb: GBuffer, n: int) -> GBuffer:
    """``gb`` as far as :func:`pixel_bounds` reads it, its result laid out as ``(1, n)``."""
    return _Shaped(gb, (1, n))


@dataclasses.dataclass
class _Shaped:
    gb: GBuffer
    shape: tuple

    def __getattr__(self, name):
        return getattr(self.gb, name)


PARAMS = [
    dict(),
    dict(jitter=False),
    dict(seed=5, slices=3, steps=5),
    dict(max_radius_px=4.0),
    dict(radius=2.0, slices=2, steps=3),
    dict(variant="xegtao"),
    dict(variant="xegtao", jitter=False, seed=2),
    dict(variant="xegtao", max_radius_px=6.0, slices=3),
    dict(variant="exact", falloff_range=0.5, sample_distribution_power=1.5),
    dict(variant="xegtao", snap_samples=False, slice_angles="view", bent_frame="slice"),
    dict(variant="xegtao", bent_frame="slice"),  # its occlusion with the paper's bent frame
    dict(step_noise="r1", seed=3),
    # snapped samples within half a pixel of P are P itself (the specification's at_centre):
    # without XeGTAO's 0.99999 pull of P's depth they read 0 / 0 (once taken as a closed
    # horizon: an open plane came out 0.63 occluded)
    dict(snap_samples=True),
    dict(variant="xegtao", centre_depth_scale=1.0, min_skip_px=0.0),
]


@pytest.mark.parametrize("name", ["default", "stairs", "corner"])
@pytest.mark.parametrize("params", PARAMS, ids=[str(p) for p in PARAMS])
def test_gtao_equals_spec_on_builtin_scenes(name, params):
    compare(scene_gbuffer(name, 20, 15), **params)


@pytest.mark.parametrize("params", [dict(), dict(variant="xegtao")])
def test_gtao_equals_spec_in_float64(params):
    compare(as_float64(scene_gbuffer("default", 20, 15)), **params)


def test_gtao_equals_spec_on_a_second_layer_and_a_guard_band():
    gb = scene_gbuffer("default", 18, 14, layers=2)
    compare(gb, layer=1)
    compare(scene_gbuffer("colonnade", 18, 14, guard_band=3), variant="xegtao", seed=1)


@pytest.mark.parametrize("params", [dict(), dict(variant="xegtao")])
def test_gtao_equals_spec_at_sampled_pixels_of_a_large_image(params):
    """At 512 x 512 the height field, its scale (``_mask_scale``), the pad and the step sizes
    are those of a real render (a float32 overflow of ``lam^2 step^2 / m`` there once dropped
    the mean occlusion from 0.046 to 0.007 while 20 x 15 passed): 60 pixels against the
    specification, within their bounds."""
    gb = scene_gbuffer("default", 512, 512)
    rng = np.random.default_rng(7)
    mask = np.zeros(gb.shape, bool)
    mask.ravel()[rng.choice(mask.size, 60, replace=False)] = True
    compare(gb, pixels=mask, **params)


@given(depth=sst.depth_images(height=st.integers(2, 12), width=st.integers(2, 12)),
       params=st.sampled_from(PARAMS))
def test_gtao_equals_spec_on_generated_gbuffers(depth, params):
    h, w = depth.shape
    compare(gbuffer_from_depth(depth, Camera(w, h)), **params)


@pytest.mark.parametrize("chunk", [1, 37, 500])
@pytest.mark.parametrize("params", [dict(), dict(variant="xegtao")])
def test_gtao_does_not_depend_on_the_chunk_size_or_the_other_pixels(chunk, params, monkeypatch):
    """Every pixel is computed on its own: chunks of any size, and a mask of pixels, give the
    same bits."""
    gb = scene_gbuffer("default", 40, 30)
    ref = gtao(gb, **params)
    monkeypatch.setattr(fast_module, "CHUNK", chunk)
    res = gtao(gb, **params)
    assert np.array_equal(res.occlusion, ref.occlusion)
    assert np.array_equal(res.bent_normal, ref.bent_normal)
    mask = np.zeros(gb.shape, bool)
    mask[::3, 1::2] = True
    part = gtao(gb, pixels=mask, **params)
    assert np.array_equal(part.occlusion[mask], ref.occlusion[mask])
    assert np.array_equal(part.bent_normal[mask], ref.bent_normal[mask])


@pytest.mark.parametrize("as64, change", [(True, 1e-9), (False, 1e-4)])
def test_the_bound_is_not_vacuous(as64, change):
    """A radius off by ``change`` (relative) exceeds the bound somewhere: the bound is far
    below the effect of a real change (float64: 1e-9; float32: 1e-4)."""
    gb = scene_gbuffer("default", 20, 15)
    gb = as_float64(gb) if as64 else gb
    wrong = gtao(gb, radius=0.5 * (1.0 + change)).occlusion
    traces = [gtao_pixel(gb, y, x, trace=True) for y, x in np.ndindex(*gb.shape)]
    b = pixel_bounds(gb, traces, GTAOParams().resolved())
    exceeded = sum(abs(float(wrong[y, x]) - tr.value) > b.occlusion[y, x]
                   for (y, x), tr in zip(np.ndindex(*gb.shape), traces))
    assert exceeded > 0


def test_gtao_pixel_trace_is_plain_json_and_matches_the_value():
    gb = scene_gbuffer("default", 20, 15)
    for y, x in [(7, 10), (0, 0), (14, 19)]:
        tr = gtao_pixel(gb, y, x, trace=True, variant="xegtao")
        value, bent = gtao_pixel(gb, y, x, variant="xegtao")
        assert tr.value == value and tr.bent_normal == bent
        d = json.loads(json.dumps(tr.to_dict()))
        assert d["y"] == y and d["params"]["variant"] == "xegtao"
        if tr.skipped is None:
            assert len(d["slices"]) == tr.params["slices"]
            assert len(d["slices"][0]["samples"]) == 2 * tr.params["steps"]
            assert len(tr.rows()) == 2 * tr.params["steps"] * tr.params["slices"]


def test_gtao_spec_mask_and_errors():
    gb = scene_gbuffer("default", 12, 9)
    mask = np.zeros(gb.shape, bool)
    mask[4, 5] = True
    occ, bent = gtao_spec(gb, pixels=mask)
    assert np.count_nonzero(occ[~mask]) == 0 and np.count_nonzero(bent[~mask]) == 0
    with pytest.raises(ValueError, match="unknown GTAO parameter"):
        gtao_spec(gb, directions=4)
    with pytest.raises(ValueError, match="layer"):
        gtao_pixel(gb, 0, 0, layer=3)
    with pytest.raises(ValueError, match="x must be <="):
        gtao_pixel(gb, 0, 99)


def test_acos_float32_within_its_bound():
    """Part 4's ``acos`` bound for float32 (``ACOS_FLOAT32_ERROR u acos(c)``, established over
    every float32 in [-1, 1] by ``benchmarks/bench_gtao.py --acos``), checked here on every
    float32 of [0.4995, 0.5005] and of [1 - 2**-13, 1] and their negatives (the branch switch
    and the end where ``acos`` goes to 0) and on 2**20 random ones; and that it is not loose
    (Cephes' polynomial alone is ~2 u: a bound of 1 u must fail somewhere)."""
    f32 = np.float32
    ranges = [(f32(0.4995), f32(0.5005)), (f32(1.0 - 2.0**-13), f32(1.0))]
    parts = [np.arange(lo.view(np.uint32), hi.view(np.uint32) + 1, dtype=np.uint32).view(f32)
             for lo, hi in ranges]
    parts.append(np.random.default_rng(0).uniform(-1.0, 1.0, 2**20).astype(f32))
    parts.append(np.array([0.0, -0.0, 0.5, -0.5, 1.0, -1.0], f32))
    c = np.concatenate(parts + [-x for x in parts[:2]])
    got = fast_module.acos_float32(c).astype(np.float64)
    exact = np.arccos(c.astype(np.float64))
    err = np.abs(got - exact)
    assert np.all(err <= fast_module.ACOS_FLOAT32_ERROR * U32 * exact)
    assert np.any(err > 1.0 * U32 * exact)
    assert got[exact == 0].tolist() == [0.0] * int(np.sum(exact == 0))
