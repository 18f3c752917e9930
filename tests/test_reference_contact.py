"""The reference at contact: creases, corners, vertices.

Every configuration is a point where faces meet, with a closed form, checked at the contact
point and at ``1e-6`` and ``1e-3`` of the scene size ``S`` from it, for both weightings, a
finite and an infinite radius, on meshes at scales ``1e-3``, ``1`` and ``1e4`` (translated off
the world origin, so Embree's frame shift and float32 rounding are exercised).

Tolerances: ``K_SIGMA`` reported standard errors plus the offset bound ``5 eps / L``, where
``eps = origins.max_offset(error_bound(S))`` is the largest distance of a ray origin from its
point and ``L`` the smaller of the radius and the distance from the point to the nearest end of
a face through it: moving the point by ``eps`` changes these closed forms by at most
``eps / R`` (their derivative in the distance to a wall is ``<= 1 / (2R)`` uniform and
``<= 2 / (pi R)`` cosine), and a blocked ray escapes past a face's end, or beyond the radius,
only if it makes an angle below ``eps / L`` with that face's plane: a band of at most
``4 eps / L`` of either weighting (the cosine density is at most twice the uniform one).
Where the integrand is constant over the hemisphere (a convex solid, 0) the check is exact.
"""

import math

import numpy as np
import pytest
import trimesh

from ssao_ref.reference import origins
from ssao_ref.reference.estimator import REPLICATES, reference_ao_at, stderr_floor
from ssao_ref.testing import contact
from ssao_ref.testing.analytic import polygon_occlusion
from ssao_ref.testing.contact import corner_mesh, crease_mesh, quad, union

K_SIGMA = 4.0  # as in test_reference.py: 6e-5 per check for normal errors, seeds fixed
SCALES = [1e-3, 1.0, 1e4]
WEIGHTINGS = ["cosine", "uniform"]
SAMPLES = 512
#: Each configuration is built in a unit frame (features of size 1, faces reaching L_FACE from
#: the contact point), then scaled by ``s`` and translated by ``s * SHIFT``.
L_FACE = contact.SIZE  # the contact meshes' side
SHIFT = np.array([0.37, -0.21, 0.13])






def placed(mesh, s):
    m = mesh.copy()
    m.apply_scale(s)
    m.apply_translation(s * SHIFT)
    return m


def snap(mesh, point):
    """The mesh's own vertex at ``point`` when there is one (to float rounding of the
    placement): the vertex rule matches points equal to a vertex."""
    d = np.linalg.norm(mesh.vertices - point, axis=1)
    i = int(np.argmin(d))
    return np.array(mesh.vertices[i]) if d[i] <= 1e-12 * max(1.0, np.abs(point).max()) else point


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def offset_bound(scene_mesh, s, L):
    """``5 eps / L`` in the scaled frame (module docstring); ``L`` in unit-frame units."""
    S = 0.5 * float(np.max(scene_mesh.bounds[1] - scene_mesh.bounds[0]))
    S = max(S, float(np.max(np.abs(scene_mesh.bounds))))  # a point's coordinate can be larger
    eps = float(origins.max_offset(origins.error_bound(S)))
    return 5.0 * eps / (L * s)


def at(mesh, point, normal, towards, n=32, **kw):
    """``n`` independent estimates at one point (distinct ids) and their pooled mean/sigma."""
    pts = np.tile(np.asarray(point, float), (n, 1))
    nrm = np.tile(np.asarray(normal, float), (n, 1))
    tw = None if towards is None else np.tile(np.asarray(towards, float), (n, 1))
    res = reference_ao_at(mesh, pts, nrm, towards=tw, samples=SAMPLES, **kw)
    return res, res.occlusion.mean(), math.sqrt(np.sum(res.stderr**2)) / n


def check(est, sigma, expected, bound):
    assert abs(est - expected) <= K_SIGMA * sigma + bound, (est, sigma, expected, bound)


# ------------------------------------------------------------------------------- closed forms
def wall_occlusion(c, weighting):
    """A floor point at distance ``c R`` from an infinite wall, radius ``R`` (c <= 1)."""
    if weighting == "cosine":
        return (math.acos(c) - c * math.sqrt(1 - c * c)) / math.pi
    return (1 - c) / 2


def step_occlusion(d, h, weighting):
    """A floor point at distance ``d`` from an infinite riser of height ``h``, R = inf
    (derivation in test_reference.test_reference_heightfield_step_edge)."""
    if d == 0:
        return 0.5
    if weighting == "uniform":
        return math.atan(h / d) / math.pi
    return (1 - d / math.hypot(d, h)) / 2


def two_walls_occlusion(c, weighting):
    """A floor point at distance ``c R`` from two perpendicular walls, radius ``R``:
    P(w_x < -c or w_y < -c) over the weighting's distribution of the horizontal components.

    Cosine: (w_x, w_y) is uniform on the unit disk (Malley); uniform: its density is
    ``1 / (2 pi sqrt(1 - r^2))`` (Archimedes), and the inner integral over ``y`` is
    ``pi / 2 - asin(c / sqrt(1 - x^2))``. Inclusion-exclusion over the two walls.
    """
    from scipy.integrate import quad as integrate

    single = wall_occlusion(c, weighting)
    top = math.sqrt(max(1 - c * c, 0.0))
    if c >= top:
        return 2 * single
    if weighting == "cosine":
        both = integrate(lambda x: math.sqrt(1 - x * x) - c, c, top, epsabs=1e-13)[0] / math.pi
    else:
        both = integrate(lambda x: math.pi / 2 - math.asin(min(1.0, c / math.sqrt(1 - x * x))),
                         c, top, epsabs=1e-13)[0] / (2 * math.pi)
    return 2 * single - both


def face_quads(mesh):
    """The quads of a mesh built from ``quad`` calls, as (4, 3) arrays (unit frame)."""
    tri = mesh.triangles
    return [np.array([tri[i][0], tri[i][1], tri[i][2], tri[i + 1][2]]) for i in range(0, len(tri), 2)]


def finite_faces_occlusion(quads, point, normal, weighting, skip=()):
    """R = inf occlusion of a point by quads whose occluded direction sets are disjoint."""
    return sum(polygon_occlusion(q - point, weighting, np.asarray(normal, float))
               for i, q in enumerate(quads) if i not in skip)


# ------------------------------------------------------------------------------- geometry




@pytest.mark.parametrize("s", SCALES)
def test_meshes_are_wound_towards_free_space(s):
    # the vertex rule reads the free side from the winding: check the builders' windings
    crease = crease_mesh()
    np.testing.assert_allclose(crease.face_normals[:2], [[0, 1, 0]] * 2, atol=1e-12)
    np.testing.assert_allclose(crease.face_normals[2:], [[-1, 0, 0]] * 2, atol=1e-12)
    corner = corner_mesh()
    np.testing.assert_allclose(corner.face_normals[[0, 2, 4]], [[0, 1, 0], [-1, 0, 0], [0, 0, -1]],
                               atol=1e-12)
    step = step_mesh()
    np.testing.assert_allclose(step.face_normals[[0, 2, 4]], [[0, 1, 0], [-1, 0, 0], [0, 1, 0]],
                               atol=1e-12)
    g1, g2 = groove_mesh(math.radians(35.0)).face_normals[[0, 2]]
    assert g1[2] > 0 and g2[2] > 0 and g1[1] < 0 < g2[1]  # into the groove


# ------------------------------------------------------------------------------- crease
@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("radius", [1.0, math.inf])
@pytest.mark.parametrize("rel", [0.0, 1e-6, 1e-3])
@pytest.mark.parametrize("side", ["floor", "wall"])
def test_crease(s, weighting, radius, rel, side):
    """Floor meets wall: 0.5 at the crease (any radius); off it, the wall's closed form."""
    mesh = placed(crease_mesh(), s)
    d = rel * 2 * L_FACE  # distance from the crease, a fraction of the scene size
    if side == "floor":
        point, normal = [-d, 0, 0.3], [0, 1, 0]
    else:  # on the wall at height d above the floor
        point, normal = [0, d, 0.3], [-1, 0, 0]
    towards = unit([-1, 1, 0.25])  # e.g. a viewer inside the open quarter space
    if radius < math.inf:  # the faces reach past R: the infinite wall's closed form
        expected = wall_occlusion(d / radius, weighting)
    elif d == 0:
        expected = 0.5  # half the azimuths, exactly (the other face through the point)
    else:  # the other face is a finite rectangle: its exact polygon value
        other = face_quads(crease_mesh())[1 if side == "floor" else 0]
        expected = polygon_occlusion(other - point, weighting, np.asarray(normal, float))
    _, est, sigma = at(mesh, s * (np.array(point) + SHIFT), normal, towards,
                       radius=radius * s, weighting=weighting)
    check(est, sigma, expected, offset_bound(mesh, s, min(radius, L_FACE - 0.3)))


def split_crease_mesh():
    """The crease of :func:`crease_mesh` with a vertex at the origin: both faces are split at
    z = 0, so the origin is a vertex with floor and wall triangles on both sides."""
    L = L_FACE
    floor = union(quad([0, 0, -L], [-L, 0, -L], [-L, 0, 0], [0, 0, 0]),
                  quad([0, 0, 0], [-L, 0, 0], [-L, 0, L], [0, 0, L]))
    wall = union(quad([0, 0, -L], [0, 0, 0], [0, L, 0], [0, L, -L]),
                 quad([0, 0, 0], [0, 0, L], [0, L, L], [0, L, 0]))
    return union(floor, wall)


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("radius", [1.0, math.inf])
def test_crease_vertex_without_towards(s, weighting, radius):
    """Points that are mesh vertices need no ``towards``: the faces around them say where free
    space is. A vertex on the crease, with either face's normal: 0.5."""
    mesh = placed(split_crease_mesh(), s)
    np.testing.assert_allclose(split_crease_mesh().face_normals[[0, 4]], [[0, 1, 0], [-1, 0, 0]],
                               atol=1e-12)
    for normal in ([0, 1, 0], [-1, 0, 0]):
        _, est, sigma = at(mesh, snap(mesh, s * SHIFT), normal, None, weighting=weighting,
                           radius=radius * s)
        check(est, sigma, 0.5, offset_bound(mesh, s, min(radius, L_FACE)))


# ------------------------------------------------------------------------------- corner
@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("radius", [1.0, math.inf])
@pytest.mark.parametrize("rel", [0.0, 1e-6, 1e-3])
def test_room_corner(s, weighting, radius, rel):
    """The floor point where two walls meet: 0.75; off it (equally far from both walls) the
    inclusion-exclusion of the two walls' closed forms."""
    mesh = placed(corner_mesh(), s)
    d = rel * 2 * L_FACE
    point = s * (np.array([-d, 0, -d]) + SHIFT)
    towards = unit([-1, 1, -1])
    if radius < math.inf:
        expected = two_walls_occlusion(d / radius, weighting)
    elif d == 0:
        expected = 0.75  # three quarters of the azimuths, exactly
    else:  # the two walls are finite rectangles (disjoint direction sets: a ray leaves the
        # room through one of them)
        expected = finite_faces_occlusion(face_quads(corner_mesh()), np.array([-d, 0, -d]),
                                          [0, 1, 0], weighting, skip=(0,))
    _, est, sigma = at(mesh, point, [0, 1, 0], towards, radius=radius * s, weighting=weighting)
    check(est, sigma, expected, offset_bound(mesh, s, min(radius, L_FACE)))


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_room_corner_vertex_without_towards(s, weighting):
    mesh = placed(corner_mesh(), s)
    for normal in ([0, 1, 0], [-1, 0, 0], [0, 0, -1]):  # each adjacent face's normal
        _, est, sigma = at(mesh, snap(mesh, s * SHIFT), normal, None, weighting=weighting)
        check(est, sigma, 0.75, offset_bound(mesh, s, L_FACE))


# ------------------------------------------------------------------------------- V-groove
def groove_mesh(psi):
    """Half-planes through the x axis at +-psi from +z, wound with normals into the groove."""
    L = L_FACE
    e1 = np.array([0, math.sin(psi), math.cos(psi)])
    e2 = np.array([0, -math.sin(psi), math.cos(psi)])
    w1 = quad([-L, 0, 0], [L, 0, 0], L * e1 + [L, 0, 0], L * e1 - [L, 0, 0])
    w2 = quad([-L, 0, 0], L * e2 - [L, 0, 0], L * e2 + [L, 0, 0], [L, 0, 0])
    return union(w1, w2)


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("rel", [0.0, 1e-6, 1e-3])
def test_v_groove_apex(s, weighting, rel):
    """Two half-planes at +-psi from the normal through the apex line: 1 - sin(psi) (cosine),
    1 - 2 psi / pi (uniform), R = inf; off the apex along the groove's axis the same (the
    groove is translation-invariant along it)."""
    psi = math.radians(35.0)
    L = L_FACE
    mesh = placed(groove_mesh(psi), s)
    d = rel * 2 * L
    point = s * (np.array([0.2 + d, 0, 0]) + SHIFT)
    expected = 1 - math.sin(psi) if weighting == "cosine" else 1 - 2 * psi / math.pi
    _, est, sigma = at(mesh, point, [0, 0, 1], [0, 0, 1], weighting=weighting)
    check(est, sigma, expected, offset_bound(mesh, s, L - 0.2 - d))


# ------------------------------------------------------------------------------- step
def step_mesh(h=1.0):
    """Floor y=0 for x <= 0, riser x=0 for 0 <= y <= h, top y=h for x >= 0 (the step up)."""
    L = L_FACE
    floor = quad([0, 0, -L], [-L, 0, -L], [-L, 0, L], [0, 0, L])
    riser = quad([0, 0, -L], [0, 0, L], [0, h, L], [0, h, -L])
    top = quad([0, h, -L], [0, h, L], [L, h, L], [L, h, -L])
    return union(floor, riser, top)


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("rel", [0.0, 1e-6, 1e-3])
def test_step_inner_edge(s, weighting, rel):
    """A floor point in front of a step's riser (height h), R = inf: the step-edge closed
    form ``atan(h / d) / pi`` (uniform), ``(1 - d / hypot(d, h)) / 2`` (cosine); 0.5 at the
    inner edge itself. The riser is finite in z: off contact the expected value is its exact
    polygon value, checked to be within the truncation bound ``4 d / L`` of the closed form
    (the infinite riser's part beyond L is seen at angles below d / L from its plane)."""
    h = 1.0
    mesh = placed(step_mesh(h), s)
    d = rel * 2 * L_FACE
    point = s * (np.array([-d, 0, 0]) + SHIFT)
    # the riser is the only face a ray from the floor meets first (the top lies behind it)
    riser = face_quads(step_mesh(h))[1]
    expected = 0.5 if d == 0 else polygon_occlusion(riser - [-d, 0, 0], weighting,
                                                   np.array([0, 1.0, 0]))
    # and the truncation to |z| < L is small: the infinite riser's closed form is near
    assert abs(expected - step_occlusion(d, h, weighting)) < 4 * d / L_FACE + 1e-12
    _, est, sigma = at(mesh, point, [0, 1, 0], unit([-1, 1, 0.1]), weighting=weighting)
    check(est, sigma, expected, offset_bound(mesh, s, L_FACE))


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_step_inner_edge_on_the_riser(s, weighting):
    """The riser's foot with the riser's normal: the floor blocks half, exactly at contact."""
    mesh = placed(step_mesh(), s)
    _, est, sigma = at(mesh, s * SHIFT, [-1, 0, 0], unit([-1, 1, 0.1]), weighting=weighting,
                       radius=0.5 * s)
    check(est, sigma, 0.5, offset_bound(mesh, s, 0.5))


# ------------------------------------------------------------------------------- convex box
def box_points():
    """Edges and vertices of the unit box [0, 1]^3 with each adjacent face's outward normal,
    at contact and 1e-6, 1e-3 of the box size along the face away from the feature."""
    cases = []
    # vertex (1, 1, 1) with each of its 3 faces
    for axis in range(3):
        n = np.zeros(3)
        n[axis] = 1
        cases.append(([1.0, 1.0, 1.0], n))
    # the edge x = 1, y = 1 at z = 0.4 with its two faces
    cases.append(([1.0, 1.0, 0.4], [1.0, 0, 0]))
    cases.append(([1.0, 1.0, 0.4], [0, 1.0, 0]))
    out = []
    for rel in (0.0, 1e-6, 1e-3):
        for p, n in cases:
            p = np.array(p, float)
            n = np.asarray(n, float)
            # move inside the face (away from the edge/vertex) by rel: along -(1,1,1) minus n
            t = -(np.ones(3) - n)
            out.append((p + rel * t, n))
    return out


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("radius", [1.0, math.inf])
@pytest.mark.parametrize("with_towards", [False, True])
def test_convex_box_never_occludes_itself(s, weighting, radius, with_towards):
    """Edges and vertices of a lone box, each adjacent face's normal: exactly 0 (a convex
    solid lies below every tangent plane of its boundary), with and without ``towards``."""
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0.5, 0.5, 0.5])
    mesh = placed(box, s)
    cases = box_points()
    pts = np.array([snap(mesh, s * (p + SHIFT)) for p, _ in cases])
    nrm = np.array([n for _, n in cases])
    towards = unit([1, 1, 1]) * np.ones((len(pts), 1)) if with_towards else None
    res = reference_ao_at(mesh, pts, nrm, towards=towards, samples=256, radius=radius * s,
                          weighting=weighting)
    assert np.all(res.occlusion == 0.0), res.occlusion
    assert np.all(res.stderr == 0.0)


@pytest.mark.parametrize("s", SCALES)
def test_mesh_vertices_of_a_box_are_open(s):
    """Per-vertex AO of a lone box (vertex normals = mean of the face normals): 0 at every
    vertex, the use it is for."""
    box = placed(trimesh.creation.box(extents=[1, 1, 1]), s)
    res = reference_ao_at(box, box.vertices, box.vertex_normals, samples=128)
    assert np.all(res.occlusion == 0.0)


# ------------------------------------------------------------------------------- stderr floor
@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_stderr_floor_on_an_exact_integrand(weighting):
    """At a floor-wall crease with R = inf the occluded set is exactly half the azimuths, and
    each replicate's shifted Sobol' set has its azimuths at ``i / n + shift``: exactly n / 2 of
    them in any half circle. So every replicate gives 0.5, the spread is 0, and the reported
    error is the floor, not 0."""
    mesh = crease_mesh()
    n_pts = 16
    pts = np.tile([-0.0, 0.0, 0.3], (n_pts, 1))
    for samples in (64, 1024):
        res = reference_ao_at(mesh, pts, np.tile([0, 1.0, 0], (n_pts, 1)),
                              towards=np.tile(unit([-1, 1, 0.2]), (n_pts, 1)),
                              samples=samples, weighting=weighting)
        # exact: a blocked ray is lost only within eps/L of the wall plane, measure < 1e-5;
        # with the fixed seeds no Sobol' point falls there
        assert np.all(res.occlusion == 0.5)
        n = samples // REPLICATES
        floor = stderr_floor(n, REPLICATES)
        np.testing.assert_array_equal(res.stderr, np.full(n_pts, floor))
        assert floor == pytest.approx(math.sqrt(2 / 110) / n)


def test_stderr_floor_formula():
    # the posterior sd of x given M agreeing replicates: integral of x^2 (1-|x|)^M over
    # integral of (1-|x|)^M on (-1, 1), by quadrature
    from scipy.integrate import quad as integrate

    for m in (2, 8, 16):
        num = integrate(lambda x, m=m: x * x * (1 - abs(x)) ** m, -1, 1, points=[0])[0]
        den = integrate(lambda x, m=m: (1 - abs(x)) ** m, -1, 1, points=[0])[0]
        assert stderr_floor(1, m) == pytest.approx(math.sqrt(num / den), rel=1e-9)
        assert stderr_floor(np.array([4, 8]), m).tolist() == pytest.approx(
            [math.sqrt(num / den) / 4, math.sqrt(num / den) / 8], rel=1e-9)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_stderr_never_zero_inside_open_interval(weighting):
    """Points around a box on a floor, few samples: where replicates agree on an occlusion
    strictly between 0 and 1, the error is still at least the floor."""
    box = trimesh.creation.box(extents=[1, 1, 1]).apply_translation([0, 0.5, 0])
    floor = quad([-5, 0, -5], [-5, 0, 5], [5, 0, 5], [5, 0, -5])
    mesh = union(box, floor)
    rng = np.random.default_rng(4)
    x = rng.uniform(0.5, 1.5, 400) * rng.choice([-1, 1], 400)
    pts = np.stack([x, np.zeros(400), rng.uniform(-0.4, 0.4, 400)], 1)
    res = reference_ao_at(mesh, pts, np.tile([0, 1.0, 0], (400, 1)), samples=32,
                          weighting=weighting)
    inside = (res.occlusion > 0) & (res.occlusion < 1)
    assert inside.sum() > 100
    assert np.all(res.stderr[inside] >= stderr_floor(4, REPLICATES))
    assert np.all(res.stderr[res.occlusion == 0] == 0)


# ------------------------------------------------------------------------------- bad input
def test_towards_bad_input():
    mesh = crease_mesh()
    with pytest.raises(ValueError, match="towards"):
        reference_ao_at(mesh, [[0, 0, 0]], [[0, 1, 0]], towards=[[0, 0, 0]])
    with pytest.raises(ValueError, match="towards"):
        reference_ao_at(mesh, [[0, 0, 0]], [[0, 1, 0]], towards=[[np.nan, 1, 0]])
    with pytest.raises(ValueError, match="towards"):
        reference_ao_at(mesh, [[0, 0, 0]], [[0, 1, 0]], towards=[[0, 1, 0], [0, 1, 0]])


def test_vertex_free_directions_rule():
    """The documented rule for points without ``towards``: an exact vertex match (duplicates
    merged, -0.0 == 0.0) gets normalize(n + distinct face normals); others keep the normal."""
    mesh = split_crease_mesh()
    v = np.asarray(mesh.vertices, float)
    pts = np.array([[-0.0, 0.0, 0.0], [1e-9, 0, 0], [-L_FACE, 0, 0]])
    nrm = np.array([[0, 1.0, 0], [0, 1.0, 0], [0, 1.0, 0]])
    towards, facing = origins.vertex_free_directions(v, np.asarray(mesh.faces), pts, nrm)
    # crease vertex: the floor plane once (own normal + floor + wall = (-1, 2, 0))
    np.testing.assert_allclose(towards[0], unit([-1, 2, 0]), atol=1e-15)
    assert facing[0] == pytest.approx(1 / math.sqrt(5))
    # not a vertex (1e-9 off): the normal, faces unknown
    np.testing.assert_array_equal(towards[1], nrm[1])
    assert np.isnan(facing[1])
    # a floor-only vertex: the floor normal, facing 1
    np.testing.assert_allclose(towards[2], [0, 1, 0], atol=1e-15)
    assert facing[2] == pytest.approx(1.0)
    # a saddle where no direction sees every face: normals opposed -> fall back to the normal
    sheet = union(quad([0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]),
                  quad([0, 0, 0], [0, 1, 0], [1, 1, 0], [1, 0, 0]))  # both windings
    t2, f2 = origins.vertex_free_directions(np.asarray(sheet.vertices, float),
                                            np.asarray(sheet.faces), np.zeros((1, 3)),
                                            np.array([[0, 0, 1.0]]))
    np.testing.assert_array_equal(t2[0], [0, 0, 1.0])
    assert np.isnan(f2[0])


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("s", SCALES)
def test_gbuffer_pixel_on_a_crease(weighting, s):
    """A rasterized pixel whose centre ray meets the crease (the camera looks at a crease
    point, so the centre pixel of an odd-sized image does): 0.5 at R = inf, whichever face
    the rasterizer's tie gives it. Its position carries float32 rounding (off the crease by
    ~u |p|, on either side), which the origin's move towards the eye clears."""
    from ssao_ref.raster.rasterizer import rasterize
    from ssao_ref.reference.estimator import reference_ao
    from ssao_ref.scene.camera import Camera

    mesh = placed(crease_mesh(), s)
    target = s * (np.array([0.0, 0.0, 0.3]) + SHIFT)
    eye = s * (np.array([-2.0, 1.5, 0.9]) + SHIFT)
    cam = Camera(5, 5, fov_y_deg=10.0, eye=tuple(eye), target=tuple(target), up=(0, 1, 0),
                 near=0.01 * s, far=100.0 * s)
    gb = rasterize(mesh, cam)
    assert np.isfinite(gb.depth[0]).all()
    p_world = cam.world_from_eye[:3, :3] @ gb.position[0, 2, 2].astype(float) + cam.world_from_eye[:3, 3]
    assert np.linalg.norm(p_world - target) < 1e-5 * s  # the centre pixel is on the crease
    res = reference_ao(mesh, gb, samples=SAMPLES, weighting=weighting)
    est, sigma = res.occlusion[2, 2], res.stderr[2, 2]
    # the point is within 1e-5 s of the crease: with R = inf the two finite faces' value
    # differs from 0.5 by less than the truncation band 4 * 1e-5 / (L - 0.3) (test_step...)
    check(est, sigma, 0.5, offset_bound(mesh, s, L_FACE - 0.3) + 4e-5 / (L_FACE - 0.3))
