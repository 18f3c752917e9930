"""GTAO (:func:`ssao_ref.methods.gtao.gtao`): closed forms, invariants, the variants' knobs,
bad input. Its equality with the specification is in ``tests/spec/test_gtao_spec.py``."""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest
from scipy.integrate import quad

from ssao_ref import builtin_scene, rasterize
from ssao_ref.methods.gtao import KNOBS, VARIANT_DEFAULTS, GTAOParams, GTAOResult, gtao
from ssao_ref.methods.hbao import rotation_tile
from ssao_ref.spec import gtao as spec
from ssao_ref.testing import closed_forms as cf
from ssao_ref.testing import invariants as inv

#: Float32 depths put the samples of a plane up to ~1e-7 relative above or below it; as in
#: :func:`ssao_ref.testing.invariants.check_plane_unoccluded`, 1e-3 leaves room for that and
#: catches any real occluder.
PLANE_ATOL = 1e-3


def _scene(name="default", w=48, h=36, layers=1):
    sc = builtin_scene(name)
    return rasterize(sc.mesh, sc.camera.resized(w, h), layers=layers)


def _kernel(**params):
    return lambda gb, radius, seed: gtao(gb, radius=radius, seed=seed, **params).occlusion


def _angle_deg(a, b) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


# ---------------------------------------------------------------------------- closed forms
def _open_plane_prediction(gb, slices, radius, jitter=True, seed=0):
    """Eq. 10 with open horizons (``h = n +- pi/2``) for the kernel's own slices: per slice
    ``|n_p| (cos n + n sin n) = N.V + (N.t) atan2(N.t, N.V)``; the mean over the slices,
    clipped to [0, 1], as occlusion ``1 - that``. The slice directions are the method's
    definition (uniform in rotation about V, the tile's rotation); a pixel whose projected
    radius is under 1 px is not sampled (occlusion 0, as HBAO)."""
    cam = gb.camera
    rot, _ = rotation_tile(2 * slices, jitter=jitter, seed=seed)
    dirs = cam.pixel_directions_eye(np.float64)
    out = np.zeros(gb.shape)
    for y, x in zip(*np.nonzero(np.isfinite(gb.depth[0]))):
        if radius * cam.focal_px / float(gb.depth[0, y, x]) < 1.0:
            continue
        V = spec.view_vector(tuple(dirs[y, x]))
        N = tuple(float(c) for c in gb.normal[0, y, x])
        nv = float(np.dot(N, V))
        total = 0.0
        for phi in spec.slice_angles(slices, float(rot[y % 4, x % 4])):
            nt = float(np.dot(N, spec.slice_direction_view(phi, V)))
            total += nv + nt * math.atan2(nt, nv)
        out[y, x] = 1.0 - min(1.0, max(0.0, total / slices))
    return out


@pytest.mark.parametrize("angle", [0.0, 35.0, 70.0])
def test_gtao_open_plane_is_eq10_of_its_slices(angle):
    """At every pixel the occlusion of an open plane is Eq. 10 with open horizons over the
    pixel's slices (with 4 slices not exactly 0 off the normal: the harmonic of the slice
    sum), to PLANE_ATOL."""
    s = cf.plane_scene(angle)
    gb = s.gbuffer()
    res = gtao(gb, radius=0.5, slices=4)
    pred = _open_plane_prediction(gb, 4, 0.5)
    covered = np.isfinite(gb.depth[0])
    assert np.max(np.abs(res.occlusion - pred)[covered]) <= PLANE_ATOL


@pytest.mark.parametrize("angle", [0.0, 35.0, 70.0])
def test_gtao_open_plane_is_open_at_0_35_70_degrees(angle):
    """With slices uniform in rotation about V the open plane's visibility is 1 at the point
    seen ``angle`` off its normal: with 16 slices the slice sum's harmonic is below 3e-7 up
    to 70 degrees (the closed-form sum of the test above), the rest is float32 depth
    rounding (PLANE_ATOL). Its bent normal is its normal (same tolerance, in radians)."""
    s = cf.plane_scene(angle)
    gb = s.gbuffer()
    y, x = s.pixel
    res = gtao(gb, radius=0.5, slices=16)
    assert abs(float(res.occlusion[y, x])) <= PLANE_ATOL
    assert math.radians(_angle_deg(res.bent_normal[y, x], s.normal_eye)) <= PLANE_ATOL
    # and everywhere the slices' harmonic is small: pixels within 75 degrees of the normal
    V = -gb.position[0] / np.linalg.norm(gb.position[0], axis=-1, keepdims=True)
    cos_off = np.sum(V * gb.normal[0], axis=-1)
    near = np.isfinite(gb.depth[0]) & (cos_off > math.cos(math.radians(75.0)))
    assert np.max(res.occlusion[near]) <= PLANE_ATOL


def test_gtao_screen_angles_do_not_open_a_plane_off_axis():
    """XeGTAO's uniform screen angles (``slice_angles="screen"``, every other knob exact):
    off the view axis the slices are not uniform about V, and a plane 35 degrees off its
    normal shows occlusion far above float32 rounding, even with 16 slices (measured 0.012);
    the exact slices give 0 there (test above)."""
    gb = cf.plane_scene(35.0).gbuffer()
    covered = np.isfinite(gb.depth[0])
    occ = gtao(gb, radius=0.5, slices=16, slice_angles="screen").occlusion
    assert np.max(occ[covered]) > 10 * PLANE_ATOL
    exact = gtao(gb, radius=0.5, slices=16).occlusion
    assert np.max(exact[covered]) <= PLANE_ATOL


def _at_point(s: cf.ClosedForm, **params) -> GTAOResult:
    gb = s.gbuffer()
    mask = np.zeros(gb.shape, bool)
    mask[s.pixel] = True
    return gtao(gb, pixels=mask, jitter=False, **params)


def test_gtao_long_step_converges_to_its_closed_form():
    """Step ``d = H = 1`` seen from above: visibility ``1/2 + d / (2 sqrt(d^2 + H^2))``.

    Tolerance, derived (the centre pixel sees the floor head on, so HBAO's sub-pixel
    correction does not move a read; a sample on the plateau is an exact plateau point):
    the horizon sample lies within ``max(read, step) = 0.5 px`` of the wall's top edge on
    screen, ``0.5 * 2 * 3 tan(75 deg) / 257 = 0.0436`` at the plateau's depth 3; the edge's
    elevation ``atan(H / rho)`` moves by at most ``H / (d^2 + H^2) = 1/2`` per unit of
    ``rho``, a side's ``cos^2(beta) / 2`` by at most ``1/2`` per radian: 0.0109. The edge
    leaves the image (half width ``3 tan 75 = 11.2``) for slices within ``acos(1 / 11.2)``
    of the wall's direction: at most ``(H / d)^2 (pi/2 - psi_c)^3 / (3 pi) = 8e-5`` of
    occlusion missed; the jump there, at most ``sin^2(beta_c) / 2 <= (H cos psi_c / d)^2 / 2``,
    costs the 64 uniform slices at most that over 64; the rest of the slice profile is
    smooth and periodic, which uniform slices integrate far more closely. The bent normal: the same horizon error, 0.022 rad, moves it by at most as much."""
    s = cf.step_scene(1.0, 1.0, shape=(257, 257), fov_y_deg=150.0)
    res = _at_point(s, radius=100.0, slices=64, steps=256, max_radius_px=128.0)
    y, x = s.pixel
    psi_gap = math.pi / 2 - math.acos(1.0 / (3.0 * math.tan(math.radians(75.0))))
    cos_c = 1.0 / (3.0 * math.tan(math.radians(75.0)))
    tol = (0.5 * 0.5 * (0.5 * 6.0 * math.tan(math.radians(75.0)) / 257)
           + psi_gap**3 / (3 * math.pi) + 0.5 * cos_c**2 / 64)
    assert abs(1.0 - float(res.occlusion[y, x]) - s.visibility) <= tol
    assert math.radians(_angle_deg(res.bent_normal[y, x], s.bent_normal_eye)) <= 2 * 0.0218


@pytest.mark.parametrize("alpha", [60.0, 90.0, 120.0])
def test_gtao_groove_converges_to_its_closed_form(alpha):
    """V-groove of opening ``alpha``, the point at the crease: visibility
    ``(1 - cos alpha) / 2``. Face B passes through the point (within ``1e-4 L``), so every
    sample on it gives the exact horizon up to how far its read lies off the slice: with
    pixel-centre reads (``snap_samples``) a read is within ``sqrt(2) / 2`` px of the exact
    point, which turns the direction to it by at most ``atan(0.71 / t)`` and, with the centre
    skip (``min_skip_px = 8``, ``t >= 8`` px), the horizon by at most 0.088 rad; the
    visibility moves by at most that (``|da/dh| <= 1``). (HBAO's moved reads carry a
    sample of face B along face A's plane: at the crease they converge slowly, measured
    0.147 instead of 0.25 at 60 degrees with 64 x 256.)"""
    s = cf.groove_scene(alpha, shape=(129, 129))
    res = _at_point(s, radius=1000.0, slices=64, steps=128, max_radius_px=129.0,
                    snap_samples=True, min_skip_px=8.0)
    tol = math.atan(math.sqrt(0.5) / 8.0) + s.occlusion_bound
    assert abs(1.0 - float(res.occlusion[s.pixel]) - s.visibility) <= tol


def test_gtao_inner_and_bent_integrals_are_the_quadratures():
    """Eq. 10's inner integral and the bent-normal integral against numeric quadrature
    (``quad``'s error estimate is below 1e-12 for these smooth integrands)."""
    for n in (-1.2, -0.4, 0.0, 0.3, 1.1):
        for h0, h1 in ((n - math.pi / 2, n + math.pi / 2), (-0.3, 0.9), (-1.0, 0.0),
                       (0.0, 0.2)):
            h0, h1 = max(h0, n - math.pi / 2), min(h1, n + math.pi / 2)
            h0, h1 = min(h0, 0.0), max(h1, 0.0)

            def w(th, n=n):
                return math.cos(th - n) * abs(math.sin(th))

            vis = quad(w, h0, 0.0)[0] + quad(w, 0.0, h1)[0]
            got = spec.inner_integral(h0, n) + spec.inner_integral(h1, n)
            assert abs(got - vis) < 1e-10
            bV = quad(lambda th: math.cos(th) * w(th), h0, 0)[0] + quad(
                lambda th: math.cos(th) * w(th), 0, h1)[0]
            bt = quad(lambda th: math.sin(th) * w(th), h0, 0)[0] + quad(
                lambda th: math.sin(th) * w(th), 0, h1)[0]
            gV, gt = spec.bent_integral(h0, h1, n)
            assert abs(gV - bV) < 1e-10 and abs(gt - bt) < 1e-10


def test_gtao_open_hemisphere_integrates_to_one():
    """Over many slices the open per-slice weights ``|n_p| (cos n + n sin n)`` average to 1
    for every normal (Eq. 10 over the whole hemisphere): with 64 slices the harmonic is below
    1e-12 up to 80 degrees off V."""
    V = (0.0, 0.0, 1.0)
    for tilt in (0.0, 35.0, 70.0, 80.0):
        t = math.radians(tilt)
        N = (math.sin(t), 0.0, math.cos(t))
        total = 0.0
        for phi in spec.slice_angles(64, 0.1):
            n, n_p = spec.projected_normal(N, V, spec.slice_direction_view(phi, V))
            lo = spec.clamp_horizon(-math.pi, n)
            hi = spec.clamp_horizon(math.pi, n)
            total += n_p * (spec.inner_integral(lo, n) + spec.inner_integral(hi, n))
        assert abs(total / 64 - 1.0) < 1e-12


# ---------------------------------------------------------------------------- invariants
@pytest.mark.parametrize("variant", ["exact", "xegtao"])
def test_gtao_invariants(variant):
    gb = _scene("default", 40, 30)
    res = gtao(gb, variant=variant)
    inv.check_ao_range(res.occlusion, gb.depth)
    empty = ~np.isfinite(gb.depth[0])
    assert np.all(res.bent_normal[empty] == 0)
    lengths = np.linalg.norm(res.bent_normal[~empty].astype(np.float64), axis=-1)
    assert np.all(np.abs(lengths - 1.0) < 1e-6)  # unit to float32 rounding
    inv.check_deterministic(_kernel(variant=variant), gb, radius=0.5, seed=3)
    # a power of two: every depth scales exactly; the answer only through rounding
    inv.check_scale_invariance(_kernel(variant=variant), gb, radius=0.5, scale=4.0, atol=1e-5)


def test_gtao_plane_invariant_with_16_slices():
    """The public plane check (tilts 0, 35, 70; its pixels up to ~30 degrees further off);
    16 exact slices keep the slice harmonic under its 1e-3 except at the most grazing pixels,
    which the check's plane keeps within 85 degrees of its normal."""
    inv.check_plane_unoccluded(_kernel(slices=16), tilts_deg=(0.0, 35.0))


def test_gtao_dtypes_and_seed():
    gb = _scene("default", 24, 18)
    gb64 = dataclasses.replace(gb, depth=gb.depth.astype(np.float64),
                               position=gb.position.astype(np.float64),
                               normal=gb.normal.astype(np.float64))
    r32, r64 = gtao(gb), gtao(gb64)
    assert r32.occlusion.dtype == np.float32 and r32.bent_normal.dtype == np.float32
    assert r64.occlusion.dtype == np.float64 and r64.bent_normal.dtype == np.float64
    # float32 work arrays for a float32 G-buffer, float64 for float64: the two differ by the
    # float32 kernel's rounding, whose per-pixel bound (tests/spec/test_gtao_spec.py, derived
    # there and asserted against the specification at every pixel) stays below 4e-5 on the
    # built-in scenes at this size (float64's is ~1e-13); 1e-4 holds it with room and is 50x
    # below the largest change a radius off by 1e-3 makes here (5e-3)
    assert np.max(np.abs(r32.occlusion - r64.occlusion)) <= 1e-4
    assert np.max(np.abs(r32.bent_normal - r64.bent_normal)) <= 1e-4
    assert not np.array_equal(gtao(gb, seed=1).occlusion, r32.occlusion)


def test_gtao_pixels_mask_changes_no_value():
    gb = _scene("default", 24, 18)
    full = gtao(gb, variant="xegtao")
    mask = np.zeros(gb.shape, bool)
    mask[::3, 1::2] = True
    part = gtao(gb, variant="xegtao", pixels=mask)
    assert np.array_equal(part.occlusion[mask], full.occlusion[mask])
    assert np.all(part.occlusion[~mask] == 0) and np.all(part.bent_normal[~mask] == 0)


@pytest.mark.parametrize("variant", ["exact", "xegtao"])
def test_gtao_occlusion_only_is_the_same_occlusion(variant):
    """``bent_normal=False`` skips only the bent-normal integrals: the occlusion is the
    default's bit for bit (also with a pixel mask and unsampled pixels), the bent normal None."""
    gb = _scene("corner", 40, 30)
    mask = np.zeros(gb.shape, bool)
    mask[1::2, ::3] = True
    for kw in (dict(), dict(pixels=mask), dict(radius=0.05)):  # last: no pixel sampled
        full = gtao(gb, variant=variant, **kw)
        only = gtao(gb, variant=variant, bent_normal=False, **kw)
        assert only.bent_normal is None and full.bent_normal is not None
        assert only.occlusion.dtype == full.occlusion.dtype
        assert np.array_equal(only.occlusion, full.occlusion)
    assert np.any(gtao(gb, variant=variant, bent_normal=False).occlusion > 0)  # not vacuous


# ---------------------------------------------------------------------------- the variants
def test_gtao_xegtao_is_exact_plus_its_knobs():
    """``variant`` only selects the knobs' defaults: xegtao with every knob at the exact
    value is the exact variant bit for bit, and each knob alone changes the answer."""
    gb = _scene("default", 32, 24)
    exact = gtao(gb)
    assert np.array_equal(gtao(gb, variant="xegtao", **VARIANT_DEFAULTS["exact"]).occlusion,
                          exact.occlusion)
    for knob in KNOBS:
        if knob == "bent_frame":  # (the bent normal's alone, and with screen slices only)
            screen = gtao(gb, slice_angles="screen")
            rotated = gtao(gb, slice_angles="screen", bent_frame="rotated")
            np.testing.assert_array_equal(rotated.occlusion, screen.occlusion)
            assert not np.array_equal(rotated.bent_normal, screen.bent_normal)
            continue
        # (XeGTAO's floor of 0.03 bites only where visibility is under it: none here, so a
        # floor of 0.5 stands in for it; test_gtao_min_visibility_is_xegtaos_floor)
        value = 0.5 if knob == "min_visibility" else VARIANT_DEFAULTS["xegtao"][knob]
        one = gtao(gb, **{knob: value})
        assert not np.array_equal(one.occlusion, exact.occlusion), knob
    with pytest.raises(ValueError, match='needs slice_angles="screen"'):
        gtao(gb, bent_frame="rotated")


def test_gtao_rotated_bent_frame_is_xegtaos_rotation_of_the_screen_direction():
    # bent_direction_rotated: unit, orthogonal to V, the screen direction on the view axis,
    # and XeGTAO's RotFromToMatrix(z -> V) applied to (cos phi, sin phi, 0) (the matrix built
    # here by Rodrigues' formula, independently of the specification's closed form)
    rng = np.random.default_rng(4)
    for _ in range(50):
        V = rng.normal(size=3)
        V[2] = abs(V[2]) + 0.3
        V /= np.linalg.norm(V)
        phi = rng.uniform(0, 2 * math.pi)
        r = np.array(spec.bent_direction_rotated(phi, tuple(V)))
        a = np.array([0.0, 0.0, 1.0])
        axis, cos = np.cross(a, V), float(a @ V)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + K + K @ K / (1.0 + cos)
        np.testing.assert_allclose(r, R @ [math.cos(phi), math.sin(phi), 0.0], atol=1e-12)
        assert abs(np.linalg.norm(r) - 1.0) < 1e-12 and abs(r @ V) < 1e-12
    on_axis = spec.bent_direction_rotated(0.3, (0.0, 0.0, 1.0))
    np.testing.assert_allclose(on_axis, [math.cos(0.3), math.sin(0.3), 0.0], atol=1e-15)


def test_gtao_min_visibility_is_xegtaos_floor():
    # XeGTAO 1.30's max(0.03, visibility) after the power: occlusion at most 0.97, exactly
    # the exact variant's capped there (the floor is the last step but the clip), the bent
    # normals untouched; cornell-box at radius 2 has 7 pixels above 0.97 at 48x36
    gb = _scene("cornell-box", 48, 36)
    exact = gtao(gb, radius=2.0)
    floored = gtao(gb, radius=2.0, min_visibility=0.03)
    assert (exact.occlusion > 0.97).sum() > 0
    np.testing.assert_array_equal(floored.occlusion,
                                  np.minimum(exact.occlusion, np.float32(1.0 - 0.03)))
    np.testing.assert_array_equal(floored.bent_normal, exact.bent_normal)
    assert GTAOParams(variant="xegtao").resolved().min_visibility == 0.03
    assert GTAOParams().resolved().min_visibility == 0.0
    with pytest.raises(ValueError, match="min_visibility must be in"):
        GTAOParams(min_visibility=1.5)


def test_gtao_defaults_come_from_gtaoparams():
    sig = inspect.signature(gtao)
    for f in dataclasses.fields(GTAOParams):
        assert sig.parameters[f.name].default == f.default, f.name
    p = GTAOParams(variant="xegtao", falloff_range=0.2).resolved()
    assert p.falloff_range == 0.2 and p.radius_multiplier == 1.457 and p.final_value_power == 2.2


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs, match", [
    (dict(radius=-1.0), "radius must be > 0"),
    (dict(radius=float("nan")), "radius must be finite"),
    (dict(slices=0), "slices must be >= 1"),
    (dict(steps=1.5), "steps must be an integer"),
    (dict(variant="gtao"), "variant must be one of"),
    (dict(variant=3), "variant must be a string"),
    (dict(falloff_range=float("nan")), "falloff_range must be finite"),
    (dict(falloff_range=1.5), r"falloff_range must be in \[0, 1\]"),
    (dict(radius_multiplier=0.0), "radius_multiplier must be > 0"),
    (dict(min_skip_px=-1.0), "min_skip_px must be >= 0"),
    (dict(normal_length_lerp=2.0), "normal_length_lerp must be in"),
    (dict(final_value_power=float("inf")), "final_value_power must be finite"),
    (dict(slice_angles="polar"), "slice_angles must be one of"),
    (dict(snap_samples=1), "snap_samples must be True or False"),
    (dict(centre_depth_scale=1.5), "centre_depth_scale must be in"),
    (dict(step_noise="blue"), "step_noise must be one of"),
    (dict(jitter="yes"), "jitter must be True or False"),
    (dict(seed=-1), "seed must be >= 0"),
    (dict(max_radius_px=0.0), "max_radius_px must be > 0"),
    (dict(layer=2), "layer must be < 1"),
    (dict(pixels=np.ones((2, 2), bool)), "pixels must be a"),
    (dict(bent_normal=1), "bent_normal must be True or False"),
])
def test_gtao_bad_input(kwargs, match):
    gb = _scene("default", 12, 9)
    with pytest.raises(ValueError, match=match):
        gtao(gb, **kwargs)


def test_gtao_bad_gbuffer_and_normals():
    with pytest.raises(ValueError, match="gbuffer must be a GBuffer"):
        gtao(np.ones((4, 4)))
    gb = _scene("default", 12, 9)
    normal = gb.normal.copy()
    normal[0, 4, 5] = np.nan
    with pytest.raises(ValueError, match="not finite at 1 covered pixel"):
        gtao(dataclasses.replace(gb, normal=normal))


@pytest.mark.parametrize("angle", [0.0, 35.0, 70.0])
def test_gtao_xegtao_opens_a_plane_with_its_non_exact_knobs_off(angle):
    """XeGTAO's falloff, radius multiplier, distribution power, centre skip, R1 noise, centre
    pull and final power all leave an open plane open (its horizons stay at the tangent,
    which the clamp keeps); with its screen angles, pixel-centre snapping, ``|n_p|`` lerp and
    small-radius fade switched off it is open to PLANE_ATOL (16 slices: the harmonic is far
    below it, test above)."""
    s = cf.plane_scene(angle)
    gb = s.gbuffer()
    res = gtao(gb, radius=0.5, slices=16, variant="xegtao", slice_angles="view",
               bent_frame="slice", snap_samples=False, normal_length_lerp=0.0,
               small_radius_fade=False)
    assert abs(float(res.occlusion[s.pixel])) <= PLANE_ATOL
