"""HBAO+'s N.V estimator, vectorized, as NVIDIA's ``nvpro-samples/gl_ssao`` computes it.

Not a horizon method: no horizon is tracked. Every sample ``S`` of a screen-space disc around
the pixel adds ``clamp(N.V / |V| - bias, 0, 1) * clamp(1 - |V|^2 / R^2, 0, 1)``, ``V = S - P``
(gl_ssao's ``ComputeAO``), an obscurance-like sum; the sum is scaled, mapped to a visibility
and raised to a power. The definition is the specification
:func:`ssao_ref.spec.hbao_plus.hbao_plus_pixel` (one pixel in gl_ssao's names, each deviation
a named function); this module is its schedule, for speed (chunks of pixels, one NumPy
operation per sample for all of them), and it does the specification's float64 operations in
the same order, so that the two agree bit for bit in float64
(``tests/spec/test_hbao_plus_spec.py``): the parameters (:class:`HBAOPlusParams`), their
validation and the kernel (:func:`hbao_plus`, whose Notes state what it computes, each
deviation and what it converges to).
"""

from __future__ import annotations

import math
from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from .._validation import (
    as_float_array,
    check_bool,
    check_int,
    check_radius,
    check_real,
    check_unit_normals,
)
from ..raster.gbuffer import GBuffer
from .hbao import TILE, rotation_tile

__all__ = ["hbao_plus", "HBAOPlusParams", "check_hbao_plus_params"]

#: Pixels per work chunk: large enough that the ~1 us cost of a ufunc call is small against
#: its elements, small enough that a chunk's ten float64 work rows stay near the cache.
#: Measured on `default` at 640x480 against hbao 8 x 8 in the same process (median of 5
#: alternated rounds): 2048 px 1.93x, 4096 1.53x, 8192 1.36x, 16384 1.44x, 32768 1.67x.
#: Every pixel is computed on its own, so results do not depend on it.
CHUNK = 8192


# ---------------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class HBAOPlusParams:
    """Parameters of :func:`hbao_plus`; the defaults are written here only.

    ``directions``, ``steps``, ``ndotv_bias`` and ``power`` default to what gl_ssao ships
    (``hbao.frag.glsl``: ``NUM_DIRECTIONS = 8``, ``NUM_STEPS = 4``; ``ssao.cpp``'s ``Tweak``:
    ``bias = 0.1f``, ``intensity = 1.5f``, the ``PowExponent``). Its ``radius = 2.0f`` is in
    the units of its own 16-unit test scene; ours defaults to HBAO's 0.5, for the built-in
    scenes.

    Parameters
    ----------
    radius : float
        ``R`` of the falloff ``1 - |V|^2 / R^2``, eye/world units (> 0).
    directions : int
        Directions per pixel (>= 1; gl_ssao ``NUM_DIRECTIONS = 8``).
    steps : int
        Samples per direction (>= 1; gl_ssao ``NUM_STEPS = 4``).
    ndotv_bias : float
        Subtracted from ``N.V / |V|``, in ``[0, 1)`` (gl_ssao ``NDotVBias``, 0.1).
    power : float
        Exponent of the visibility (>= 0; gl_ssao ``PowExponent``, 1.5).
    jitter : bool
        Per-pixel rotation and first-step jitter (the 4x4 seeded tile).
    seed : int
        The rotation/jitter tile's seed (>= 0).
    layer : int
        The G-buffer layer evaluated and sampled, in ``[0, layers)``.
    max_radius_px : float or None
        Clamp of the (half-size) disc radius in pixels (> 0), or None for none.
    """

    radius: float = 0.5  # [1e-150, 1e150] eye/world units: R of the falloff 1 - |V|^2 / R^2
    directions: int = 8  # [1, ~] directions per pixel (gl_ssao NUM_DIRECTIONS = 8)
    steps: int = 4  # [1, ~] samples per direction (gl_ssao NUM_STEPS = 4)
    ndotv_bias: float = 0.1  # [0, 1) subtracted from N.V / |V| (gl_ssao NDotVBias, bias 0.1)
    power: float = 1.5  # [0, ~) exponent of the visibility (gl_ssao PowExponent, intensity 1.5)
    jitter: bool = True  # per-pixel rotation and first-step jitter (4x4 seeded tile)
    seed: int = 0  # [0, ~] the rotation/jitter tile
    layer: int = 0  # [0, layers) G-buffer layer evaluated and sampled
    max_radius_px: float | None = None  # (0, ~] clamp of the (half-size) disc radius, or none

    def __post_init__(self):
        bias = check_real(self.ndotv_bias, "ndotv_bias")
        if not 0.0 <= bias < 1.0:
            raise ValueError(f"ndotv_bias must be in [0, 1), got {bias}")
        checked = dict(
            radius=check_radius(self.radius),
            directions=check_int(self.directions, "directions", minimum=1),
            steps=check_int(self.steps, "steps", minimum=1),
            ndotv_bias=bias,
            power=check_real(self.power, "power", nonnegative=True),
            jitter=check_bool(self.jitter, "jitter"),
            seed=check_int(self.seed, "seed", minimum=0),
            layer=check_int(self.layer, "layer", minimum=0),
            max_radius_px=None if self.max_radius_px is None else
            check_real(self.max_radius_px, "max_radius_px", positive=True),
        )
        for name, value in checked.items():  # Python numbers: a NumPy float32 radius would
            object.__setattr__(self, name, value)  # make the kernel's float64 work float32


def check_hbao_plus_params(gbuffer: GBuffer, params: HBAOPlusParams) -> None:
    """Raise ValueError if ``params`` do not fit ``gbuffer`` (its ``layer`` must exist); the
    one check the dataclass cannot make alone, shared with the specification.

    Parameters
    ----------
    gbuffer : GBuffer
        The input G-buffer.
    params : HBAOPlusParams
        The (already validated) parameters.
    """
    if params.layer >= gbuffer.layers:
        raise ValueError(f"layer must be < {gbuffer.layers} (the G-buffer's layers), "
                         f"got {params.layer}")


# ---------------------------------------------------------------------------- the kernel
_P = HBAOPlusParams


def hbao_plus(gbuffer: GBuffer, *, radius=_P.radius, directions=_P.directions, steps=_P.steps,
              ndotv_bias=_P.ndotv_bias, power=_P.power, jitter=_P.jitter, seed=_P.seed,
              layer=_P.layer, max_radius_px=_P.max_radius_px) -> np.ndarray:
    """HBAO+'s N.V estimator of one G-buffer layer, as ``nvpro-samples/gl_ssao`` computes it.

    Parameters
    ----------
    gbuffer : GBuffer
        Depth (positive linear eye depth, ``inf`` where empty) and geometric normals (eye
        space, facing the camera). A guard band, if any, is used as ordinary image.
    radius : float
        Eye-space radius ``R`` (> 0): of the falloff, and, projected at half size, of the disc.
    directions : int
        Number of uniformly spaced screen directions per pixel, >= 1 (gl_ssao: 8).
    steps : int
        Samples per direction, >= 1 (gl_ssao: 4).
    ndotv_bias : float
        ``NDotVBias``, subtracted from ``N.V / |V|``, in ``[0, 1)`` (gl_ssao: 0.1).
    power : float
        ``PowExponent`` of the visibility, >= 0 (gl_ssao: 1.5).
    jitter : bool
        Rotate the directions and jitter the first step per pixel (a 4x4 tile); ``False``:
        no rotation, jitter 1/2.
    seed : int
        Seed of the rotation/jitter tile, >= 0.
    layer : int
        The G-buffer layer evaluated; its depth is the buffer that is sampled.
    max_radius_px : float, optional
        Clamp of the disc radius ``RadiusPixels`` in pixels; ``None`` (default, as gl_ssao):
        none.

    Returns
    -------
    occlusion : (H, W) float32 or float64 (the G-buffer's dtype)
        ``1 - visibility^power``: 0 open, 1 fully occluded; 0 where the layer is empty.

    Notes
    -----
    gl_ssao [1]_ (``hbao.frag.glsl``'s classic, full-resolution path and the uniforms of
    ``ssao.cpp``; "based on DeinterleavedTexturing sample by Louis Bavoil"), the public sample
    of the N.V estimator of NVIDIA's HBAO+ [2]_. Per pixel ``P`` (depth
    ``z_P``, normal ``N``):

    - **Disc.** ``R_px = 0.5 R f / z_P`` (``RadiusToScreen = R * 0.5 * projScale``; ``f`` the
      focal length in pixels): the sphere projected at *half* size; ``step = R_px / (steps +
      1)``. No early-out: gl_ssao samples from 1 px on whatever ``R_px``.
    - **Samples.** Direction ``i`` at ``phi_i = 2 pi i / directions + rotation``; sample
      ``k = 0..steps-1`` at ``t_k = 1 + (jitter + k) step`` px (first sample jittered within
      the first step, one pixel out), its offset ``t_k (cos phi_i, sin phi_i)`` rounded to whole
      texels; ``S`` that texel's point (its centre's ray at its depth), ``V = S - P``.
    - **Term** (``ComputeAO``): ``clamp(N.V / |V| - b, 0, 1) clamp(1 - |V|^2 / R^2, 0, 1)``.
    - **Result.** ``AO = sum / ((1 - b) directions steps)`` (``AOMultiplier = 1 / (1 - b)``),
      visibility ``v = clamp(1 - 2 AO, 0, 1)``, returned as the occlusion ``1 - v^power``.

    *Deviations*, each a named function of :mod:`ssao_ref.spec.hbao_plus`: the normal is the
    G-buffer's geometric one (gl_ssao reconstructs it from depth: ``geometric_normal``); a
    texel outside the image or empty adds 0 (gl_ssao reads clamp-to-edge, placing the edge's
    depth at the unclamped point, and the far plane, whose falloff is 0:
    ``sample_is_ignored``); the rotations and jitters come from a seeded stratified 4x4 tile
    (:func:`~ssao_ref.methods.hbao.rotation_tile`; gl_ssao draws its 4x4 texture from a
    Mersenne twister: ``first_jitter``). Not modelled: gl_ssao's default "cache-aware" path,
    the same estimator on quarter-resolution interleaved buffers (offsets snapped to 4-pixel
    texels, the first sample 4 px out), and its bilateral blur.

    **Not a horizon method.** Nothing is tracked along a direction: a sample below a higher one
    still adds its own term, and a sample adds in proportion to ``N.V / |V|``, the cosine of
    its direction to the normal, not the solid angle it hides. It is an obscurance estimate.

    **What it converges to.** For a pixel the sample radii ``t_k`` are stratified over ``[1,
    1 + steps step) = [1, 1 + R_px steps / (steps + 1))`` and the directions are uniformly
    spaced, so as ``directions`` and ``steps`` grow, with ``F(t, phi)`` the term of the texel
    that ``t (cos phi, sin phi)`` rounds to, the mean term tends to

    ``L = (1 / (2 pi R_px)) int_0^{2 pi} int_1^{1 + R_px} F(t, phi) dt dphi``,

    a disc integral in screen space with the radial measure *uniform in screen distance*
    from 1 px to ``1 + R_px`` (``dt dphi = dA / t``: per unit area, samples near P weigh more),
    and the occlusion tends to ``1 - clamp(1 - 2 L / (1 - b), 0, 1)^power``. Because offsets
    snap to texels, ``L`` is a finite sum ``sum_q w_q F_q`` over the texels of the annulus,
    ``w_q`` the polar measure of each texel's cell:
    :func:`ssao_ref.spec.hbao_plus.hbao_plus_exact_limit` computes it exactly. The error of a
    finite count is at most ``TV_phi / directions + 2 TV_t / steps`` in ``L`` (Koksma's
    inequality for the stratified radii and the equally spaced angles, ``TV`` the total
    variation of ``F`` around a circle and along a ray; the tests use it). On a plane every
    ``S`` lies on P's tangent plane, ``N.V = 0``: with ``b > 0`` every term is 0 and the
    occlusion is exactly 0 (with ``b = 0``, rounding of the depths can leave ``N.V / |V|`` at
    a few ``1e-6``).

    **Implementation.** Pixels are processed in chunks of ``CHUNK`` (8192), each pixel with its
    own tile entry; per sample about 40 in-place NumPy operations on the chunk, in float64
    whatever the G-buffer's dtype (its values are exact in float64), in the specification's
    order of operations (so the two agree bit for bit), the result cast to the G-buffer's
    dtype at the end. The depth is padded so that a gather never leaves it; the pad and the
    empty texels hold a depth ``2 R + 1`` behind the farthest pixel, whose falloff, and so
    whose term, is exactly 0. Time: about 1.4x HBAO 8 x 8 at gl_ssao's 8 x 4
    (``benchmarks/bench_hbao_plus.py``).

    References
    ----------
    .. [1] NVIDIA, nvpro-samples/gl_ssao: ``hbao.frag.glsl``, ``ssao.cpp``, 2014-2018.
    .. [2] NVIDIA GameWorks, HBAO+ (GFSDK_SSAO), github.com/NVIDIAGameWorks/HBAOPlus.

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref import Camera, gbuffer_from_depth
    >>> gb = gbuffer_from_depth(np.full((48, 64), 3.0), Camera(64, 48))
    >>> float(hbao_plus(gb).max())  # a plane facing the camera is open, exactly
    0.0
    """
    if not isinstance(gbuffer, GBuffer):
        raise TypeError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    p = HBAOPlusParams(radius=radius, directions=directions, steps=steps,
                       ndotv_bias=ndotv_bias, power=power, jitter=jitter, seed=seed,
                       layer=layer, max_radius_px=max_radius_px)
    check_hbao_plus_params(gbuffer, p)
    depth = as_float_array(gbuffer.depth[p.layer], "gbuffer.depth")
    dtype = depth.dtype.type
    h, w = depth.shape
    out = np.zeros((h, w), dtype=dtype)
    covered = np.isfinite(depth) & (depth > 0)
    if not covered.any():
        return out
    normal = np.asarray(gbuffer.normal[p.layer], dtype=np.float64)
    check_unit_normals(normal, covered, f"gbuffer.normal[{p.layer}]")
    cam = gbuffer.camera
    z = depth.astype(np.float64)  # exact
    # disc_radius_px: R_px = 0.5 R f / z_P, in the specification's order, clamped
    r_px = 0.5 * p.radius * cam.focal_px / z[covered]
    if p.max_radius_px is not None:
        np.minimum(r_px, p.max_radius_px, out=r_px)
    # the largest offset a sample can have (|t d| < 1 + R_px, rounded), or, beyond the image,
    # one that leaves it: offsets are then clipped to +-limit, which changes no term (a texel
    # outside adds 0 anyway)
    reach = int(math.ceil(1.0 + float(r_px.max()))) + 1
    limit = min(reach, max(h, w) + 1)
    pad = limit
    s = cam.pixel_size
    # sample_is_ignored: a texel outside the image (the pad) or empty adds 0. The field holds
    # a far depth there, 2 R + 1 behind the farthest pixel, so that |V| > 2 R, the falloff
    # clamps to exactly 0 and so does the term (as the specification's 0.0, bit for bit), with
    # no test per sample; if that depth could overflow |V|^2 the kernel tests instead
    far = float(z[covered].max()) + 2.0 * p.radius + 1.0
    extent = 1.0 + (max(h, w) + 2 * pad) * s  # bounds |u|, |v| of every (padded) texel + 1
    use_far = far * extent < 1e150
    field = np.full((h + 2 * pad, w + 2 * pad), far if use_far else np.inf)
    field[pad:pad + h, pad:pad + w] = np.where(covered, z, field[0, 0])
    wp = w + 2 * pad

    rot, jit = rotation_tile(p.directions, jitter=p.jitter, seed=p.seed)
    g = cam.guard_band
    # per tile entry: the directions' (cos, sin) as math.cos / math.sin give them (the
    # specification's), the jitter 1 - j (first_jitter)
    phis = [[2.0 * math.pi * i / p.directions + r for i in range(p.directions)]
            for r in rot.ravel().tolist()]
    cos_t = np.array([[math.cos(a) for a in row] for row in phis])  # (16, directions)
    sin_t = np.array([[math.sin(a) for a in row] for row in phis])
    jit_t = np.array([1.0 - j for j in jit.ravel().tolist()])
    consts = _Constants(s=s, w=w, h=h, pad=pad, wp=wp, limit=limit, clip=reach > limit,
                        use_far=use_far, steps=p.steps, bias=p.ndotv_bias,
                        neg_inv_R2=-1.0 / (p.radius * p.radius),
                        scale=(1.0 / (1.0 - p.ndotv_bias)) / (p.directions * p.steps),
                        power=p.power)

    ys, xs = np.nonzero(covered)
    entry = ((ys - g) % TILE) * TILE + (xs - g) % TILE
    occ = np.empty(len(ys))
    work = _Work(min(CHUNK, len(ys)), p.steps)
    field_flat = field.ravel()
    # without the far depth, ignored samples compute with inf (their NaN terms are replaced)
    quiet = np.errstate(invalid="ignore", over="ignore") if not use_far else nullcontext()
    with quiet:
        for c0 in range(0, len(ys), CHUNK):
            sl = slice(c0, c0 + CHUNK)
            e = entry[sl]
            occ[sl] = _chunk(field_flat, consts, work, ys[sl], xs[sl], z[ys[sl], xs[sl]],
                             normal[ys[sl], xs[sl]], r_px[sl], cos_t[e], sin_t[e], jit_t[e])
    out[covered] = occ
    return out


@dataclass(frozen=True)
class _Constants:
    """What every chunk reads: the camera's pixel size and image size, the padded field's
    geometry, the clip and far-depth choices, and the settings as the kernel uses them."""

    s: float
    w: int
    h: int
    pad: int
    wp: int
    limit: int
    clip: bool
    use_far: bool
    steps: int
    bias: float
    neg_inv_R2: float
    scale: float
    power: float


class _Work:
    """A chunk's work arrays, made once per call (``n`` pixels): the step distances of up to
    :data:`_KEPT_STEPS` steps kept for all directions, and per sample eight float64 rows, an
    index row and a mask row."""

    def __init__(self, n: int, steps: int):
        self.t = np.empty((min(steps, _KEPT_STEPS), n))
        self.f = np.empty((8, n))
        self.index = np.empty(n, dtype=np.intp)
        self.ok = np.empty(n, dtype=bool)

    def views(self, n: int):
        return self.t[:, :n], self.f[:, :n], self.index[:n], self.ok[:n]


#: Steps up to which a chunk keeps every step's distance ``t`` for all directions (memory:
#: this many rows of the chunk); beyond, each is computed per sample.
_KEPT_STEPS = 16


def _chunk(field, c: _Constants, work: _Work, y, x, z_P, N, r_px, cos_d, sin_d, jitter):
    """The occlusion of the pixels ``(y, x)`` (``(n,)`` each): the specification's float64
    operations, in its order, on all of them at once (in place, in ``work``'s arrays). Where
    an operation is written differently its result is the same bits, as said beside it."""
    n = len(y)
    t_kept, f, index, ok = work.views(n)
    ox, oy, Vx_, Vy_, Vz_, VV, NV, tmp = f
    # eye_ray's x and y of the pixel's centre before the pixel size: ((x + 0.5) - W/2) and
    # ((y + 0.5) - H/2), exact (halves of small integers); a texel's is that plus its offset,
    # exact too, so ((q + 0.5) - W/2) s is (o + ax) s to the bit
    ax = (x + 0.5) - c.w / 2.0
    ay = (y + 0.5) - c.h / 2.0
    Px, Py = (ax * c.s) * z_P, (-(ay * c.s)) * z_P  # P = eye_ray(centre) z_P
    Nx, Ny, Nz = N[:, 0].copy(), N[:, 1].copy(), N[:, 2].copy()
    base = ((y + c.pad) * c.wp + (x + c.pad)).astype(np.float64)  # exact
    step = r_px / (c.steps + 1)  # step_size_px
    neg_s = -c.s
    total = np.zeros(n)

    def distance(k, out):  # ray_distance_px: 1 + (jitter + k) step
        np.add(jitter, k, out=out)
        np.multiply(out, step, out=out)
        np.add(out, 1.0, out=out)
        return out

    kept = t_kept.shape[0] == c.steps
    if kept:
        for k in range(c.steps):
            distance(k, t_kept[k])
    for i in range(cos_d.shape[1]):
        dx, dy = cos_d[:, i].copy(), sin_d[:, i].copy()
        for k in range(c.steps):
            t = t_kept[k] if kept else distance(k, t_kept[0])
            # snapped_texel: the offsets rint(t d), as whole floats
            np.multiply(t, dx, out=ox)
            np.rint(ox, out=ox)
            np.multiply(t, dy, out=oy)
            np.rint(oy, out=oy)
            if c.clip:
                np.clip(ox, -c.limit, c.limit, out=ox)
                np.clip(oy, -c.limit, c.limit, out=oy)
            # the texel's flat index in the padded field (exact in float64)
            np.multiply(oy, c.wp, out=tmp)
            np.add(tmp, ox, out=tmp)
            np.add(tmp, base, out=tmp)
            np.copyto(index, tmp, casting="unsafe")
            z_q = field.take(index, out=tmp, mode="wrap")  # every index is in the field
            # sample_point and ao_term: V = S - P, S = eye_ray(texel centre) z_q
            np.add(ox, ax, out=Vx_)
            np.multiply(Vx_, c.s, out=Vx_)
            np.multiply(Vx_, z_q, out=Vx_)
            np.subtract(Vx_, Px, out=Vx_)
            np.add(oy, ay, out=Vy_)
            np.multiply(Vy_, neg_s, out=Vy_)  # (-a) s: the same bits as -(a s)
            np.multiply(Vy_, z_q, out=Vy_)
            np.subtract(Vy_, Py, out=Vy_)
            np.subtract(z_P, z_q, out=Vz_)  # -z_q - (-z_P): the same bits
            if not c.use_far:
                np.isfinite(z_q, out=ok)
            np.multiply(Vx_, Vx_, out=VV)  # (Vx Vx + Vy Vy) + Vz Vz
            np.multiply(Vy_, Vy_, out=tmp)
            np.add(VV, tmp, out=VV)
            np.multiply(Vz_, Vz_, out=tmp)
            np.add(VV, tmp, out=VV)
            np.multiply(Nx, Vx_, out=NV)  # (Nx Vx + Ny Vy) + Nz Vz
            np.multiply(Ny, Vy_, out=tmp)
            np.add(NV, tmp, out=NV)
            np.multiply(Nz, Vz_, out=tmp)
            np.add(NV, tmp, out=NV)
            np.sqrt(VV, out=tmp)
            np.divide(NV, tmp, out=NV)  # N.V / |V|
            np.subtract(NV, c.bias, out=NV)  # clamp(N.V / |V| - bias, 0, 1)
            np.maximum(NV, 0.0, out=NV)
            np.minimum(NV, 1.0, out=NV)
            # clamp(V.V NegInvR2 + 1, 0, 1): the product is <= 0, so the sum is <= 1 and the
            # upper clamp changes nothing
            np.multiply(VV, c.neg_inv_R2, out=VV)
            np.add(VV, 1.0, out=VV)
            np.maximum(VV, 0.0, out=VV)
            np.multiply(NV, VV, out=NV)  # the term
            if not c.use_far:  # an ignored sample's term is 0
                np.copyto(NV, 0.0, where=~ok)
            np.add(total, NV, out=total)
    AO = total * c.scale
    vis = np.minimum(np.maximum(1.0 - AO * 2.0, 0.0), 1.0)  # visibility_map
    return 1.0 - vis ** c.power  # occlusion_from_visibility
