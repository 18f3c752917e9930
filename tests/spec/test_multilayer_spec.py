"""hbao(..., sample_layers=K) against the brute force of ssao_ref.spec.multilayer.

The fast kernel chooses one layer per sample location by a dynamic programme over running
horizons (``_max_over_layers``); the specification tries every choice (up to ``K ** steps``).
They must agree at every pixel to a bound derived from the arithmetic, not tuned.

Tolerance (:func:`_bounds`, per pixel, from the specification's trace). ``u`` is the unit
roundoff of the kernel's dtype (2^-24 for float32, 2^-53 for float64); the specification works
in float64 with the same differences of inverse depths, so its own error has the same form with
u = 2^-53 and the bound is the sum of the two. Per sample of depth ``z_S`` read as ``z_q`` at
screen distance ``t`` from ``P`` (``rho = z_P / z_q``, ``sigma = z_P / z_S - 1``,
``c = sigma - rho + 1`` the tangent-plane correction, ``G`` P's screen gradient of
``z_P / z``, ``g1 = |G_x| + |G_y|``, ``m = |dir_P|^2``, ``s`` the pixel size):

- ``sigma`` is formed from ``R / z`` (one rounding each; none when ``z_q == z_P``: the same value
  cancels exactly), one subtraction, the correction (4 roundings, and the rounded exact point:
  ``|d offset| <= 6 u t`` from the float32 radius, step, direction and step multiplier; the
  residual ``offset - rint(offset)`` adds ``u`` unless the pixel is P's own, where it is the
  offset itself), one addition and one division:
  ``d sigma <= u (2 rho [z_q != z_P] + |rho - 1| + 4 |c| + 2 |sigma|) + g1 (6 u t + u)``.
- An error in ``sigma`` moves S along its ray by ``z_S^2 |dir_f| d sigma / z_P``;
  ``sin(theta_H) = H_z / |H|`` has a gradient of norm <= 1 / |H| in S, so
  ``d sin(theta_H) <= (z_S^2 |dir_f| d sigma / z_P + 6 u t z_S s) / |H| + 8 m u`` (the second term:
  the exact point's rounding moving the ray; the last: the <= 8 roundings of
  ``sigma / sqrt(m e^2 + t^2 (s^2 - eps^2 / m))``, amplified at most by ``m``).
- ``sin(theta_T) = lam / sqrt(m lam^2 - 2 lam eps + s^2)`` has ``|d/d lam| <= 2 m / s`` and
  ``lam = G . d`` is rounded by ``3 u g1``: ``d sin(theta_T) <= u (6 m g1 / s + 8 m + 1)``. With a
  bias, ``sin(t') cos b + cos(t') sin b`` with ``cos(t') = sqrt(1 - sin^2)`` adds
  ``sin b min((d + u) / cos t', sqrt(2 d + 2 u))`` (sqrt is 1/2-Holder where cos t' -> 0).
- ``r = |H| / R`` moves with ``|H|``: ``d r <= r d_rel``, ``d W <= 2 r d r + 2 u``.
- The update is continuous in every AO and W: the running horizon moves by at most the largest
  error so far (``Delta_k``), so a choice's WAO moves by at most
  ``sum_k (2 W_k Delta_k + dW_k (AO_k + dAO_k))`` plus ``2 u`` per addition. A sample with
  ``AO + dAO <= 0`` never rises in either (AO_prev >= 0) and is left out of the sum. The maximum
  over choices moves by at most the largest such change: *a choice whose WAO ties another's
  within rounding may be picked differently without changing the value by more than this
  bound*. The mean over directions adds ``4 u`` (sums of values <= 2, the float32 output).

Three decisions are not continuous; the trace shows where they are within rounding:

- *a sample at r within rounding of 1* (``|r - 1| <= d r``) may count in one and not in the
  other. Its own W is ~0, but it sets AO_prev, which can change later rises by up to 2 (and
  without attenuation it counts in full). The effect is bounded by recomputing the brute force
  with each such sample counted (W = 0) and not counted: the kernel must lie within the bound of
  one of those readings (:func:`_allowed`; exercised by a test that puts samples at r = 1).
- *a location within rounding of a pixel boundary* (an offset within ``6 u |o| + u`` of a half
  integer) reads another pixel, *a projected radius within rounding of 1 px* switches the pixel
  on or off, and *a moved sample behind the eye* (ignored by the specification, its inverse
  depth <= 0) within reach of R (1 % slack) may count in the kernel. Such pixels cannot be
  bounded; they are left out and counted: none on the built-in scenes (asserted), a few
  structured ties on generated ones (no jitter and a whole step; exact ties computed exactly by
  both are compared in their own test).

Observed on the scenes (40920 pixels each dtype): float64 differences <= 3.2e-15 (29 u), float32
<= 1.25e-6 (21 u); the largest difference is 3.6 % (float64) and 16 % (float32) of its pixel's
bound, and the bounds reach 4.2e-13 and 1.1e-4 (grazing surfaces, samples near P).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import trimesh
from hypothesis import assume, event, given
from hypothesis import strategies as st

from ssao_ref import GBuffer, builtin_scene, gbuffer_from_depth, hbao, rasterize
from ssao_ref.spec import multilayer as ml
from ssao_ref.testing import strategies as sst

U64 = 2.0**-53
UNIT = {np.dtype(np.float32): 2.0**-24, np.dtype(np.float64): U64}
SCENES = ["colonnade", "sphere-on-plane", "grazing-floor", "thin-rods", "default"]
SIZE = (24, 18)
RADIUS = 1.0  # a projected radius of 3-8 px at 24x18: most samples read other pixels and layers


def as_float64(gb: GBuffer) -> GBuffer:
    return GBuffer(gb.depth.astype(np.float64), gb.position.astype(np.float64),
                   gb.normal.astype(np.float64), gb.face, gb.camera)


# ---------------------------------------------------------------------------- the bound
def _bounds(gb: GBuffer, tr: ml.PixelTrace, kw: dict, us, exact_ties: bool = False):
    """The module docstring's bound for one pixel's trace, for each kernel unit roundoff ``u``
    of ``us`` (plus the specification's, 2^-53): a list of ``(bound, near_r1, unbounded)``,
    ``near_r1`` the samples ``(direction, step, layer)`` at r within rounding of 1,
    ``unbounded`` whether a decision that cannot be bounded is within rounding of its
    threshold. ``exact_ties``: the caller knows that every offset is computed exactly by both
    (whole steps along the axes), so that an offset at a half integer is the same tie in both.
    """
    cam, layer = gb.camera, kw.get("layer", 0)
    s, R = cam.pixel_size, kw["radius"]
    b = math.radians(kw.get("angle_bias_deg", 30.0))
    attenuation = kw.get("attenuation", True)
    y, x = tr.y, tr.x
    z_P = float(gb.depth[layer, y, x])
    if not math.isfinite(z_P):
        return [(0.0, [], False) for _ in us]
    r_px = R * cam.focal_px / z_P  # rounded by <= 4 u; a clamp below that is exact in both
    clamp = kw.get("max_radius_px")
    if any((clamp is None or clamp > r_px * (1 - 4 * u)) and abs(r_px - 1.0) <= 4 * u * r_px
           for u in us):
        return [(0.0, [], True) for _ in us]  # the test "R_px < 1" may flip
    if not tr.directions:
        return [(0.0, [], False) for _ in us]
    N = [float(c) for c in gb.normal[layer, y, x]]
    dir_P = ((x + 0.5 - cam.width / 2) * s, -(y + 0.5 - cam.height / 2) * s, -1.0)
    m = sum(c * c for c in dir_P)
    n_dot_dir = min(sum(a * c for a, c in zip(N, dir_P)), -1e-6 * math.sqrt(m))
    g1 = (abs(N[0]) + abs(N[1])) * s / -n_dot_dir

    def tangent_error(sin_tangent, u):
        d = u * (6 * m * g1 / s + 8 * m + 1)
        if b == 0:
            return d
        cos_t = math.cos(math.asin(min(1.0, sin_tangent)) - b)
        d_cos = min((d + u) / cos_t if cos_t > 0 else math.inf, math.sqrt(2 * d + 2 * u)) + u
        return d + math.sin(b) * d_cos + 3 * u

    def relative_error(smp, t, len_f, own, u):
        """Of sin(theta_H) (absolute) and of r (relative); ``own``: read at P's own pixel,
        where the residual is the offset itself (no rounding of its own)."""
        z_q, z_S = smp.depth_read, smp.depth
        rho, sigma = z_P / z_q, z_P / z_S - 1.0
        c = sigma - (rho - 1.0)
        d_sigma = (u * (2 * rho * (z_q != z_P) + abs(rho - 1) + 4 * abs(c) + 2 * abs(sigma))
                   + g1 * (6 * u * t + (0.0 if own else u)))
        H = smp.r * R
        return (z_S * z_S * len_f * d_sigma / z_P + 6 * u * t * z_S * s) / H + 8 * m * u

    n = len(us)
    total, near_r1, unbounded = [0.0] * n, [[] for _ in us], [False] * n
    for i, d in enumerate(tr.directions):
        d_tangent = [tangent_error(d.sin_tangent, u) + tangent_error(d.sin_tangent, U64)
                     for u in us]
        running = [0.0] * n  # Delta_k: the largest AO error so far of a sample that may rise
        for k, loc in enumerate(d.locations):
            t = loc.t_px
            for a, u in enumerate(us):
                if not exact_ties and any(abs(abs(o) % 1.0 - 0.5) <= 6 * u * abs(o) + u
                                          for o in loc.offset_px):
                    unbounded[a] = True  # the nearest pixel may differ
            dir_f = ((x + 0.5 + loc.offset_px[0] - cam.width / 2) * s,
                     -(y + 0.5 + loc.offset_px[1] - cam.height / 2) * s, -1.0)
            len_f = math.sqrt(sum(c * c for c in dir_f))
            own = loc.pixel == (y, x)
            per_location = [0.0] * n
            for j, smp in enumerate(loc.samples):
                z_q, z_S = smp.depth_read, smp.depth
                if math.isfinite(z_q) and not math.isnan(z_S) and not z_S > 0:
                    # behind the eye for the specification: does it reach into the kernel's
                    # sphere (1 % slack: a flag, not a bound)?
                    if math.isfinite(z_S) and math.dist(
                            [z_S * c for c in dir_f], [z_P * c for c in dir_P]) < 1.01 * R:
                        unbounded = [True] * n
                    continue
                if math.isnan(smp.r):
                    continue
                d_spec = relative_error(smp, t, len_f, own, U64)
                for a, u in enumerate(us):
                    d_rel = relative_error(smp, t, len_f, own, u) + d_spec
                    d_r = smp.r * d_rel
                    near = abs(smp.r - 1.0) <= d_r
                    if near:
                        near_r1[a].append((i, k, j))
                    d_ao = d_rel + d_tangent[a] + 2 * u
                    if not (smp.counts or near) or smp.ao + d_ao <= 0.0:
                        continue  # never rises in either: AO_prev >= 0
                    running[a] = max(running[a], d_ao)
                    d_w = 2 * smp.r * d_r + 2 * u if attenuation else 0.0
                    rise = smp.ao + d_ao  # at most AO - 0
                    per_location[a] = max(per_location[a],
                                          2 * running[a] * max(smp.weight, 0.0) + d_w * rise)
            for a, u in enumerate(us):
                total[a] += per_location[a] + 2 * u
    return [(total[a] / len(tr.directions) + 4 * u, near_r1[a], unbounded[a])
            for a, u in enumerate(us)]


def _allowed(tr: ml.PixelTrace, near_r1, attenuation: bool):
    """The values the pixel may take when each sample of ``near_r1`` counts (W = 0) or not."""
    if not near_r1:
        return tr.occlusion, tr.occlusion
    values = []
    for flips in itertools.product((False, True), repeat=len(near_r1)):
        directions = [list(d.locations) for d in tr.directions]
        for (i, k, j), counts in zip(near_r1, flips):
            loc = directions[i][k]
            smp = loc.samples[j]._replace(r=math.nextafter(1.0, 0.0) if counts else 1.0,
                                          weight=0.0 if attenuation else 1.0)
            directions[i][k] = loc._replace(samples=loc.samples[:j] + (smp,) + loc.samples[j + 1:])
        waos = [ml.best_choice(locs)[0] for locs in directions]
        values.append(ml.clipped_mean(waos))
    return min(values), max(values)


def compare(gbs, kw: dict, sample_layers: int, exact_ties=False):
    """The fast kernel on each G-buffer of ``gbs`` (the same values, in float32 and float64)
    against one brute force (it reads the values exactly) at every pixel; per G-buffer
    ``(largest difference, largest bound, pixels left out)``, and the traces."""
    gb = gbs[0]
    h, w = gb.shape
    traces = [ml.multilayer_trace(gb, y, x, sample_layers=sample_layers, **kw)
              for y in range(h) for x in range(w)]
    fast = [hbao(g, sample_layers=sample_layers, **kw) for g in gbs]
    assert [f.dtype for f in fast] == [g.dtype for g in gbs]
    us = [UNIT[g.dtype] for g in gbs]
    worst, worst_bound, left_out = [0.0] * len(gbs), [0.0] * len(gbs), [0] * len(gbs)
    bad = []
    for tr in traces:
        for a, (bound, near_r1, unbounded) in enumerate(_bounds(gb, tr, kw, us, exact_ties)):
            if unbounded:
                left_out[a] += 1
                continue
            lo, hi = _allowed(tr, near_r1, kw.get("attenuation", True))
            value = float(fast[a][tr.y, tr.x])
            if max(lo - value, value - hi) > bound:
                bad.append((gbs[a].dtype.name, tr.y, tr.x, value, tr.occlusion, bound))
            worst[a] = max(worst[a], abs(value - tr.occlusion))
            worst_bound[a] = max(worst_bound[a], bound)
    assert not bad, f"fast != brute force beyond the bound at (dtype, y, x, fast, spec, bound): {bad[:5]}"
    return list(zip(worst, worst_bound, left_out)), traces


# ---------------------------------------------------------------------------- scenes
@pytest.fixture(scope="module")
def scene_gbuffers():
    out = {}
    for name in SCENES:
        sc = builtin_scene(name)
        out[name] = rasterize(sc.mesh, sc.camera.resized(*SIZE), layers=3)
    return out


@pytest.mark.parametrize("sample_layers", [2, 3])
@pytest.mark.parametrize("name", SCENES)
def test_fast_multilayer_equals_brute_force_on_scenes(scene_gbuffers, name, sample_layers):
    """Every pixel, K in {2, 3}, steps 2-4, attenuation on and off, bias 0 and 30, on the
    scene's float32 G-buffer and on the same values in float64 (one brute force serves both:
    it reads the values exactly)."""
    gbs = [scene_gbuffers[name], as_float64(scene_gbuffers[name])]
    deeper = 0
    for n, (steps, attenuation, bias) in enumerate(
            itertools.product([2, 3, 4], [True, False], [0.0, 30.0])):
        kw = dict(radius=RADIUS, directions=4, steps=steps, angle_bias_deg=bias,
                  attenuation=attenuation, seed=n)
        results, traces = compare(gbs, kw, sample_layers)
        assert [left_out for _, _, left_out in results] == [0, 0]  # every pixel compared
        # the layers matter: the brute force picks a deeper layer somewhere
        deeper += sum(any(map(any, tr.best_layers)) for tr in traces)
    assert deeper > 0


# ---------------------------------------------------------------------------- generated
@st.composite
def multilayer_gbuffers(draw):
    """A small float32 3-layer G-buffer: a plane, a triangle soup about it and a few triangles
    nearer the eye rasterized, or stacked fronto-parallel slabs with holes (the normals from
    layer 0's depth)."""
    if draw(st.booleans()):  # a plane through the target, a soup of triangles about it
        camera = sst.cameras(width=st.integers(6, 12), height=st.integers(5, 10),
                             distance=st.floats(2.0, 8.0), target=st.just((0.0, 0.0, 0.0)))
        plane, cam = draw(sst.planar_triangulations(camera=camera, points=st.integers(0, 4)))
        soup = draw(sst.triangle_soups(count=st.integers(3, 30), extent=st.floats(0.3, 2.0)))
        # and a few occluders on the way to the eye, which hide the first soup
        front = draw(sst.triangle_soups(count=st.integers(0, 6), extent=st.floats(0.1, 0.6)))
        front.apply_translation(draw(st.floats(0.2, 0.6)) * np.asarray(cam.eye))
        gb = rasterize(trimesh.util.concatenate([plane, soup, front]), cam, layers=3)
    else:
        depth = draw(sst.depth_images(height=st.integers(4, 10), width=st.integers(4, 12)))
        h, w = depth.shape
        cam = draw(sst.cameras(width=st.just(w), height=st.just(h)))
        rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
        layers = [depth]
        for _ in range(2):
            gap = rng.uniform(0.01, 3.0, size=depth.shape)
            deeper = np.where(rng.uniform(size=depth.shape) < 0.3, np.inf, layers[-1] + gap)
            layers.append(np.where(np.isfinite(layers[-1]), deeper, np.inf).astype(np.float32))
        stack = np.stack(layers)
        normal = gbuffer_from_depth(depth, cam).normal
        normals = np.where(np.isfinite(stack)[..., None], np.broadcast_to(normal, (3,) + normal.shape[1:]),
                           np.nan).astype(np.float32)
        gb = GBuffer(stack, cam.unproject(stack), normals,
                     np.where(np.isfinite(stack), 0, -1).astype(np.int32), cam)
    assume(np.isfinite(gb.depth[0]).any())
    return gb


@st.composite
def hbao_kwargs(draw, gb):
    """Parameters for ``gb``: the radius a fraction of its median depth, so that samples reach
    other pixels and the layers behind them."""
    depth = np.median(gb.depth[0][np.isfinite(gb.depth[0])])
    return dict(radius=float(depth) * draw(st.floats(0.05, 0.6)),
                directions=draw(st.integers(1, 4)), steps=draw(st.integers(1, 4)),
                angle_bias_deg=draw(st.sampled_from([0.0, 30.0]) | st.floats(0.0, 60.0)),
                attenuation=draw(st.booleans()), jitter=draw(st.booleans()),
                seed=draw(st.integers(0, 2**16)),
                max_radius_px=draw(st.none() | st.floats(1.0, 8.0)))


@given(multilayer_gbuffers(), st.data())
def test_fast_multilayer_equals_brute_force_on_generated_gbuffers(gb, data):
    """Every pixel whose decisions are not within rounding of a threshold that cannot be
    bounded (an exact tie of a structured input, e.g. no jitter and a whole step, is left out
    here and compared in the next test)."""
    kw = data.draw(hbao_kwargs(gb), "kw")
    layer, sample_layers = data.draw(st.sampled_from([(0, 2), (0, 3), (0, 3), (1, 2), (0, 1)]),
                                     "(layer, sample_layers)")
    assume(np.isfinite(gb.depth[layer]).any())
    results, traces = compare([gb, as_float64(gb)], dict(kw, layer=layer), sample_layers)
    left_out = results[0][2]
    event(f"pixels left out: {min(left_out, 3)}{'+' if left_out >= 3 else ''}")
    event(f"a deeper layer is chosen: {any(any(map(any, tr.best_layers)) for tr in traces)}")


def test_fast_multilayer_equals_brute_force_at_exact_ties_of_the_nearest_pixel(scene_gbuffers):
    """Without jitter and with whole steps along the axes the samples lie at ``(k - 1/2)``
    times a whole number of px: every location is a tie between two pixels, computed exactly
    by both (whole numbers times 1, 0 or -1). The specification rounds an exact half to the even
    neighbour, as the kernel's ``rint`` does; steps of 1 and 3 px reach both sides."""
    gbs = [scene_gbuffers["default"], as_float64(scene_gbuffers["default"])]
    for steps, step_px in [(3, 1.0), (2, 3.0)]:
        kw = dict(radius=4.0, directions=4, steps=steps, angle_bias_deg=0.0, jitter=False,
                  max_radius_px=steps * step_px)
        results, traces = compare(gbs, kw, 3, exact_ties=True)
        assert [left_out for _, _, left_out in results] == [0, 0]
        assert all(tr.r_px == steps * step_px for tr in traces if tr.directions)  # clamped
        offsets = [abs(o) % 1.0 for tr in traces for d in tr.directions
                   for loc in d.locations for o in loc.offset_px]
        assert offsets.count(0.5) > 100


def test_a_sample_at_r_within_rounding_of_1_is_bounded_by_both_readings(scene_gbuffers):
    """With the projected radius clamped, R moves no sample: set R to a sample's own |S - P|
    and it sits at r = 1 to rounding. Without attenuation it is the highest sample of its
    direction, so counting it or not changes the pixel beyond the bound; the bound flags it, the
    kernel must give one of the two readings (to the bound). On these 8 pixels the kernel takes
    either reading (its r^2 rounds to either side of 1)."""
    gbs = [scene_gbuffers["default"], as_float64(scene_gbuffers["default"])]
    gb, clamp = gbs[0], 2.0
    kw = dict(radius=4.0, directions=4, steps=2, angle_bias_deg=0.0, attenuation=False,
              max_radius_px=clamp)
    cases = []  # (y, x, |S - P|) of the highest sample of a direction, far enough to stay clamped
    for y, x in np.ndindex(*gb.shape):
        tr = ml.multilayer_trace(gb, y, x, sample_layers=2, **kw)
        cases += [(y, x, smp.r * kw["radius"]) for d in tr.directions for loc in d.locations
                  for smp in loc.samples if smp.counts and smp.ao == d.wao > 0.05
                  and smp.r * kw["radius"] * gb.camera.focal_px / gb.depth[0, y, x] > clamp][:1]
    assert len(cases) >= 8
    for y, x, length_H in cases[:8]:
        kw["radius"] = length_H
        tr = ml.multilayer_trace(gb, y, x, sample_layers=2, **kw)
        r = [smp.r for d in tr.directions for loc in d.locations for smp in loc.samples]
        assert min(abs(v - 1.0) for v in r if not math.isnan(v)) <= 4 * U64
        for bound, near_r1, unbounded in _bounds(gb, tr, kw, [UNIT[g.dtype] for g in gbs]):
            assert near_r1 and not unbounded
            lo, hi = _allowed(tr, near_r1, attenuation=False)
            assert hi - lo > 10 * bound  # the two readings differ, by far more than the bound
        compare(gbs, kw, 2)


# ---------------------------------------------------------------------------- properties
@pytest.mark.parametrize("name", ["colonnade", "grazing-floor", "default"])
def test_one_layer_brute_force_is_plain_hbao(scene_gbuffers, name):
    """K = 1: one choice, the slide's plain update, equal to hbao's one-layer kernel (the
    default ``sample_layers``); one choice also allows the default 8 directions x 8 steps."""
    gbs = [scene_gbuffers[name], as_float64(scene_gbuffers[name])]
    for g in gbs:
        kw = dict(radius=RADIUS, steps=8)
        np.testing.assert_array_equal(hbao(g, **kw), hbao(g, sample_layers=1, **kw))
    for steps, directions, attenuation, bias in [(8, 8, True, 30.0), (5, 3, False, 0.0),
                                                 (4, 4, True, 0.0)]:
        kw = dict(radius=RADIUS, directions=directions, steps=steps, angle_bias_deg=bias,
                  attenuation=attenuation)
        results, traces = compare(gbs, kw, 1)
        assert [left_out for _, _, left_out in results] == [0, 0]
        spec = ml.multilayer_spec(gbs[1], sample_layers=1, **kw)
        assert spec.dtype == np.float64
        np.testing.assert_array_equal(
            spec, np.array([tr.occlusion for tr in traces]).reshape(spec.shape))
    assert ml.multilayer_spec(gbs[0], sample_layers=1, **kw).dtype == np.float32


@pytest.mark.parametrize("name", SCENES)
def test_adding_a_layer_never_lowers_the_brute_force(scene_gbuffers, name):
    """Every choice open with K layers is open with K + 1 and gives the same WAO (the samples
    are the same): the brute force is non-decreasing in K exactly, and rises somewhere."""
    gb = scene_gbuffers[name]
    rises = 0
    for steps, attenuation, bias in [(3, True, 0.0), (4, False, 30.0), (2, True, 30.0)]:
        kw = dict(radius=RADIUS, directions=4, steps=steps, angle_bias_deg=bias,
                  attenuation=attenuation)
        o1, o2, o3 = (ml.multilayer_spec(gb, sample_layers=k, **kw) for k in (1, 2, 3))
        assert (o2 >= o1).all() and (o3 >= o2).all()
        rises += int((o3 > o1).sum())
    assert rises > 0


def test_best_choice_beats_the_highest_sample_of_each_location(scene_gbuffers):
    """hbao's Notes: choosing at each location the highest sample (the largest AO) lowers the
    occlusion with attenuation; the brute force finds a better choice somewhere, and the choice
    it reports gives its WAO through the plain update."""
    gb = scene_gbuffers["default"]
    kw = dict(radius=RADIUS, directions=4, steps=4, angle_bias_deg=0.0, attenuation=True)
    better = 0
    for y, x in np.ndindex(*gb.shape):
        tr = ml.multilayer_trace(gb, y, x, sample_layers=3, **kw)
        for d in tr.directions:
            chosen = [loc.samples[j] for loc, j in zip(d.locations, d.best_layers)]
            assert ml.choice_wao(chosen) == d.wao
            greedy = [max(loc.samples, key=lambda s: s.ao if s.counts else -math.inf)
                      for loc in d.locations]
            assert ml.choice_wao(greedy) <= d.wao
            better += ml.choice_wao(greedy) < d.wao - 1e-3
    assert better > 0


def test_multilayer_spec_validates_its_arguments(scene_gbuffers):
    gb = scene_gbuffers["default"]
    with pytest.raises(ValueError, match="sample_layers must be <= 3"):
        ml.multilayer_spec(gb, sample_layers=4)
    with pytest.raises(ValueError, match="MAX_CHOICES"):
        ml.multilayer_pixel(gb, 0, 0, sample_layers=3, steps=9)
    with pytest.raises(ValueError, match="unknown HBAO parameter"):
        ml.multilayer_spec(gb, sample_layers=2, pixels=None)
    with pytest.raises(ValueError, match="angle_bias_deg"):
        ml.multilayer_pixel(gb, 0, 0, sample_layers=2, angle_bias_deg=90.0)
    with pytest.raises(ValueError, match="y must be <= 17"):
        ml.multilayer_pixel(gb, 18, 0, sample_layers=2)


@pytest.mark.parametrize("name", ["colonnade", "default"])
def test_fast_multilayer_equals_brute_force_at_more_steps(scene_gbuffers, name):
    """As many steps as the brute force allows (``K ** steps <= MAX_CHOICES``): the fast
    kernel keeps only the running states that no other dominates, and with more locations
    more states are kept and pruned, and larger sets of them meet (bias 0, a clamp that keeps
    every sample inside the sphere's projection, so that most samples count)."""
    gbs = [scene_gbuffers[name], as_float64(scene_gbuffers[name])]
    for sample_layers, steps, attenuation in [(2, 7, True), (3, 5, True), (2, 6, False)]:
        assert sample_layers ** steps <= ml.MAX_CHOICES
        kw = dict(radius=RADIUS, directions=4, steps=steps, angle_bias_deg=0.0,
                  attenuation=attenuation, max_radius_px=6.0, seed=7)
        results, traces = compare(gbs, kw, sample_layers)
        assert [left_out for _, _, left_out in results] == [0, 0]
        assert sum(any(map(any, tr.best_layers)) for tr in traces) > 0  # deeper layers chosen
