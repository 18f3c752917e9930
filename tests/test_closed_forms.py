"""The closed forms of ssao_ref.testing.closed_forms, and the reference on every one of them.

Tolerances:

- **The formulas** are checked against an independent Monte Carlo integral over the *ideal*
  geometry (ray-versus-plane or ray-versus-sphere tests, no mesh, no reference code): ``N``
  cosine-distributed directions, the visibility's standard error ``sqrt(V (1 - V) / N)`` and
  the bent moment's per component ``sqrt(var / N)``, both at 4.5 sigma (a normal tail of
  7e-6 per check).
- **The reference** is run at ``P = 32`` independent points (the same point, 32 ids: 32
  independent sampling patterns), ``samples`` rays each. The pooled mean of the 32 estimates
  has the standard error ``sqrt(sum se_i^2) / P`` from 32 x 7 replicate degrees of freedom,
  close to normal: it must lie within 4 of those (normal tail 6e-5) plus the mesh's bound
  (``ClosedForm.occlusion_tolerance``, the tessellation or truncation bound and the shift of
  the ray origins, :func:`ssao_ref.reference.origins.max_offset`) of the closed form. Each
  point's own error bar is checked too: the number of points off by more than 3 of their
  own standard errors (plus the bound) must be at most 4 of 32. A single estimate's
  ``error / se`` follows Student's t with 7 degrees of freedom, ``P(|t| > 3) = 2%``, so 4 or
  fewer of 32 has probability 0.9995 for honest error bars; a reference whose error bars were
  half their true size would put ~20% of the points beyond 3 (6 or more of 32 with
  probability 0.8).
- **Bent normals** likewise, in degrees: ``b_i`` with the rms error bar ``s_i``
  (:mod:`ssao_ref.reference.estimator`, "Bent normal"); the pooled direction
  ``normalize(sum b_i)`` has the rms angular error ``sqrt(sum s_i^2) / P``, and a 2D normal
  error exceeds 4 of its rms with probability ``exp(-16)``; per point, ``P(angle > 3 s) =
  P(F(2, 14) > 9) = 0.31%``, so at most 4 of 32 beyond (probability > 0.9999).
"""

import math

import numpy as np
import pytest

from ssao_ref import reference_ao, reference_ao_at
from ssao_ref.reference import origins
from ssao_ref.testing import closed_forms as cf

P = 32  # independent points per check
SAMPLES = 1024
K_POOLED = 4.0
K_POINT = 3.0
MAX_BEYOND = 4  # of P (module docstring)

SCENES = {s.name: s for s in cf.closed_form_scenes()}


def angle_deg(a, b):
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    return math.degrees(math.atan2(np.linalg.norm(np.cross(a, b)), float(a @ b)))


def origin_shift(scene):
    """The largest distance of the reference's ray origins from the point
    (:func:`ssao_ref.reference.origins.max_offset` of its float32 error bound)."""
    v = np.asarray(scene.mesh.vertices, float)
    shift = 0.5 * (v.min(axis=0) + v.max(axis=0))
    extent = float(np.max(np.abs(v - shift)))
    s = max(extent, float(np.max(np.abs(scene.point - shift))))
    # float64 points: no error of their own; G-buffer points add GBUFFER_ERROR_ULPS u |p_eye|
    bound = origins.error_bound(s, float(np.max(np.abs(scene.point_eye))))
    return float(origins.max_offset(bound))


# ------------------------------------------------------------------------------ the formulas
def _cosine_directions(n, seed):
    rng = np.random.default_rng(seed)
    u1, u2 = rng.random(n), rng.random(n)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    return np.stack([r * np.cos(phi), np.sqrt(1 - u1), r * np.sin(phi)], axis=1)  # about +y


def _check_formula(occluded, w, visibility, bent):
    n = len(w)
    v_mc = 1.0 - occluded.mean()
    se_v = math.sqrt(max(visibility * (1 - visibility), 1e-12) / n)
    assert abs(v_mc - visibility) <= 4.5 * se_v, (v_mc, visibility, se_v)
    # the moment (1/pi) integral of w (n.w) over the open set: the mean of w [open]
    terms = w * (~occluded)[:, None]
    m_mc = terms.mean(axis=0)
    se_m = terms.std(axis=0) / math.sqrt(n)
    # the closed form's direction with the Monte Carlo moment's length
    m_cf = bent * float(np.linalg.norm(m_mc))
    assert np.all(np.abs(m_mc - m_cf) <= 4.5 * se_m + 1e-12), (m_mc, m_cf, se_m)


@pytest.mark.parametrize("d, h", [(1.0, 1.0), (0.5, 2.0), (3.0, 0.5)])
def test_step_formulas_against_an_independent_integral(d, h):
    w = _cosine_directions(400_000, seed=1)
    # the infinite wall x = d, 0 <= y <= H: a ray with w_x > 0 meets x = d at y = d w_y / w_x
    occluded = (w[:, 0] > 0) & (d * w[:, 1] < h * w[:, 0])
    _check_formula(occluded, w, cf.step_visibility(d, h), cf.step_bent_normal(d, h))


@pytest.mark.parametrize("alpha", [30.0, 60.0, 90.0, 120.0, 170.0])
def test_groove_formulas_against_an_independent_integral(alpha):
    w = _cosine_directions(400_000, seed=2)
    a = math.radians(alpha)
    n_b = np.array([-math.sin(a), -math.cos(a), 0.0])  # face B's normal into the groove
    occluded = w @ n_b < 0  # heading through face B's (infinite) plane
    _check_formula(occluded, w, cf.groove_visibility(alpha), cf.groove_bent_normal(alpha))


@pytest.mark.parametrize("r, d", [(1.0, 1.0), (1.0, 2.0), (0.5, 0.2)])
def test_sphere_formulas_against_an_independent_integral(r, d):
    w = _cosine_directions(400_000, seed=3)
    c = np.array([d, r, 0.0])
    t = w @ c
    occluded = (t > 0) & (t * t - (c @ c - r * r) > 0)  # the ray meets the ball
    _check_formula(occluded, w, 1.0 - cf.sphere_occlusion(r, d), cf.sphere_bent_normal(r, d))


def test_closed_form_limits():
    # the step vanishes, the groove opens into a plane, the sphere shrinks: open, normal n
    assert cf.step_visibility(1.0, 1e-12) == pytest.approx(1.0, abs=1e-11)
    assert cf.groove_visibility(180.0) == 1.0
    assert cf.groove_visibility(90.0) == pytest.approx(0.5, abs=1e-15)  # cos(pi / 2) ~ 6e-17
    assert cf.sphere_occlusion(1e-4, 1.0) == pytest.approx(1e-12, rel=1e-6)
    np.testing.assert_allclose(cf.groove_bent_normal(180.0), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(cf.step_bent_normal(1.0, 1e-9), [0, 1, 0], atol=1e-8)
    # a tall step leaves the half space away from it: the bent normal of a quarter-space
    np.testing.assert_allclose(cf.step_bent_normal(1e-9, 1.0), cf.groove_bent_normal(90.0),
                               atol=1e-8)


def test_scene_geometry():
    for s in SCENES.values():
        gb = s.gbuffer()
        y, x = s.pixel
        assert np.isfinite(gb.depth[0, y, x]), s.name
        # the centre pixel sees the point (float32 rasterization), with the point's normal
        np.testing.assert_allclose(gb.position[0, y, x], s.point_eye, atol=1e-5, err_msg=s.name)
        np.testing.assert_allclose(gb.normal[0, y, x], s.normal_eye, atol=1e-6, err_msg=s.name)
        assert np.linalg.norm(s.bent_normal) == pytest.approx(1.0, abs=1e-12)
        assert s.bent_normal @ s.normal > 0
        np.testing.assert_allclose(s.camera.world_from_eye[:3, 3] - s.point,
                                   s.towards * np.linalg.norm(s.camera.world_from_eye[:3, 3]))
    # the sphere's inradius bound: subdivision 5 is 4x tighter than 4 (edges halve, sag / 4)
    b4 = cf.sphere_scene(1.0, 1.0, subdivisions=4).occlusion_bound
    b5 = cf.sphere_scene(1.0, 1.0, subdivisions=5).occlusion_bound
    assert 3.5 < b4 / b5 < 4.5


@pytest.mark.parametrize("bad, match", [
    (dict(shape=(64, 65)), "odd"),
    (dict(shape=(65,)), "shape"),
    (dict(view_distance=-1.0), "view_distance"),
])
def test_scene_bad_input(bad, match):
    with pytest.raises(ValueError, match=match):
        cf.plane_scene(10.0, **bad)


def test_closed_form_bad_input():
    with pytest.raises(ValueError, match="angle_deg"):
        cf.plane_scene(90.0)
    with pytest.raises(ValueError, match="alpha_deg"):
        cf.groove_visibility(0.0)
    with pytest.raises(ValueError, match="alpha_deg"):
        cf.groove_scene(180.0)
    with pytest.raises(ValueError, match="distance"):
        cf.groove_scene(90.0, distance=3.0)
    with pytest.raises(ValueError, match="height"):
        cf.step_visibility(1.0, float("nan"))
    with pytest.raises(ValueError, match="radius"):
        cf.sphere_occlusion(-1.0, 1.0)
    with pytest.raises(ValueError, match="subdivisions"):
        cf.sphere_scene(subdivisions=9)


# ------------------------------------------------------------------------------ the reference
def _pooled_checks(name, est, se, bent, bent_se, scene, shift, exact_zero):
    """The module docstring's checks on P estimates of one closed form; returns the pooled
    errors in standard errors (occlusion, bent normal)."""
    tol = scene.occlusion_tolerance(shift)
    tol_deg = scene.bent_normal_tolerance_deg(shift)
    if exact_zero:  # nothing above the plane: every ray misses, exactly
        assert np.all(est == 0.0) and np.all(se == 0.0), name
        z_occ = 0.0
    else:
        pooled = float(np.mean(est))
        pooled_se = math.sqrt(float(np.sum(se**2))) / len(est)
        err = abs(pooled - scene.occlusion)
        assert err <= K_POOLED * pooled_se + tol, (name, pooled, scene.occlusion, pooled_se, tol)
        beyond = int(np.sum(np.abs(est - scene.occlusion) > K_POINT * se + tol))
        assert beyond <= MAX_BEYOND, (name, beyond)
        z_occ = (pooled - scene.occlusion) / pooled_se
    assert np.all(bent_se > 0) and np.all(bent_se < 180), name  # never 0, never unknown here
    np.testing.assert_allclose(np.linalg.norm(bent, axis=1), 1.0, atol=1e-12)
    pooled_b = bent.sum(axis=0)
    pooled_bse = math.sqrt(float(np.sum(bent_se**2))) / len(bent)
    ang = angle_deg(pooled_b, scene.bent_normal)
    assert ang <= K_POOLED * pooled_bse + tol_deg, (name, ang, pooled_bse, tol_deg)
    angles = np.array([angle_deg(b, scene.bent_normal) for b in bent])
    beyond = int(np.sum(angles > K_POINT * bent_se + tol_deg))
    assert beyond <= MAX_BEYOND, (name, beyond, angles / bent_se)
    return z_occ, ang / pooled_bse


@pytest.mark.parametrize("weighting", ["cosine", "uniform"])
@pytest.mark.parametrize("name", list(SCENES))
def test_reference_on_closed_forms(name, weighting):
    """reference_ao_at at the closed form's point (module docstring). The occlusion is checked
    for the cosine weighting (the closed forms are Lambertian); the bent normal, which does not
    depend on how the rays are distributed, for both (uniform rays weighted by their cosine)."""
    s = SCENES[name]
    pts = np.repeat(s.point[None], P, axis=0)
    ao = reference_ao_at(s.mesh, pts, np.repeat(s.normal[None], P, axis=0),
                         towards=np.repeat(s.towards[None], P, axis=0), samples=SAMPLES,
                         weighting=weighting, bent_normal=True, seed=7)
    shift = origin_shift(s)
    if weighting == "uniform":  # the occlusion is another estimand: only the bent normal
        est, se = np.zeros(P), np.zeros(P)
        exact_zero = True
    else:
        est, se = ao.occlusion, ao.stderr
        exact_zero = name.startswith("plane")
    z_occ, z_bent = _pooled_checks(name, est, se, ao.bent_normal, ao.bent_normal_stderr_deg, s,
                                   shift, exact_zero)
    print(f"\n{name} {weighting}: pooled occlusion error {z_occ:+.2f} se, bent normal "
          f"{z_bent:.2f} se (rms); tolerance {s.occlusion_tolerance(shift):.2g}, "
          f"{s.bent_normal_tolerance_deg(shift):.2g} deg")


@pytest.mark.parametrize("name", list(SCENES))
def test_reference_gbuffer_pixel_on_closed_forms(name):
    """reference_ao on the rasterized scene (5 x 5 px, so that 32 seeds stay cheap) at the
    centre pixel: the G-buffer's float32 point and eye-space bent normal."""
    s = cf.closed_form_scenes(shape=(5, 5))[list(SCENES).index(name)]
    gb = s.gbuffer()
    y, x = s.pixel
    est, se, bent, bent_se = [], [], [], []
    for seed in range(P):
        ao = reference_ao(s.mesh, gb, samples=SAMPLES, bent_normal=True, seed=seed)
        est.append(ao.occlusion[y, x])
        se.append(ao.stderr[y, x])
        bent.append(ao.bent_normal[y, x])
        bent_se.append(ao.bent_normal_stderr_deg[y, x])
    # the G-buffer point is off the exact one by its float32 rounding (<= 8 u |p_eye|)
    shift = origin_shift(s) + 8 * origins.UNIT_ROUNDOFF * float(np.max(np.abs(s.point_eye)))
    eye = cf.ClosedForm(**{**s.__dict__, "bent_normal": s.bent_normal_eye})
    _pooled_checks(name, np.array(est), np.array(se), np.array(bent), np.array(bent_se), eye,
                   shift, name.startswith("plane"))
