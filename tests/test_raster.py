"""The rasterizer against Embree (an independent exact-visibility oracle) and its own rules."""

import dataclasses
import warnings

import numpy as np
import pytest
import trimesh
from conftest import RASTER_TUNINGS

from ssao_ref import (
    Camera,
    DegenerateTriangleWarning,
    builtin_scene,
    builtin_scene_names,
    rasterize,
)
from ssao_ref.raster.rasterizer import RasterTuning, eye_space_mesh
from ssao_ref.reference.raytrace import build_scene, first_hits
from ssao_ref.scene.meshes import concatenate, plane
from ssao_ref.testing.invariants import check_gbuffer

EPS32 = 2.0**-24
#: Continuation offset of the Embree rays, relative to the scene extent: 100x Embree's ~1e-7
#: rounding. Surfaces closer than this along a ray (coplanar faces, a crease) are coincident
#: for the oracle, which cannot order them.
OFFSET = 1e-5


def embree_layers(mesh, camera, layers):
    """Face and depth of the first ``layers`` hits along each pixel-centre ray, by Embree.

    Layer k+1 continues the ray from layer k's hit, offset by ``offset`` along the ray so that
    Embree (which starts rays at t = 0) does not hit the same surface again.
    """
    scene = build_scene(mesh.vertices, mesh.faces)
    origin, dirs_world = camera.pixel_rays_world()
    dirs = dirs_world.reshape(-1, 3)
    n = len(dirs)
    d_eye = camera.pixel_directions_eye(writeable=False).reshape(-1, 3)
    depth_per_t = 1.0 / np.linalg.norm(d_eye, axis=1)  # depth = t * (-d_z / |d|)
    offset = OFFSET * scene.extent
    faces = np.full((layers, n), -1)
    ts = np.full((layers, n), np.inf)
    t_total = np.zeros(n)
    origins = np.broadcast_to(origin, dirs.shape).copy()
    alive = np.ones(n, bool)
    for k in range(layers):
        idx = np.flatnonzero(alive)
        hits = first_hits(scene, origins[idx], dirs[idx])
        hit = hits.face >= 0
        t_total[idx[hit]] += hits.t[hit]
        faces[k, idx[hit]] = hits.face[hit]
        ts[k, idx[hit]] = t_total[idx[hit]]
        alive[idx[~hit]] = False
        origins[idx[hit]] += dirs[idx[hit]] * (hits.t[hit] + offset)[:, None]
        t_total[idx[hit]] += offset
    depth = ts * depth_per_t
    return faces.reshape(layers, *camera.shape), depth.reshape(layers, *camera.shape), scene.extent


def exact_plane_depth(mesh, camera, face):
    """Float64 ray-plane depth of ``face`` (L, H, W) at every pixel centre (NaN where -1)."""
    tri = mesh.vertices[mesh.faces] @ camera.eye_from_world[:3, :3].T + camera.eye_from_world[:3, 3]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    offset = np.einsum("ij,ij->i", n, tri[:, 0])
    d = camera.pixel_directions_eye(writeable=False)
    f = np.where(face >= 0, face, 0)
    depth = offset[f] / np.einsum("lhwc,hwc->lhw", n[f], d)
    return np.where(face >= 0, depth, np.nan), np.abs(
        np.einsum("lhwc,hwc->lhw", n[f], d)
    ) / (np.linalg.norm(n[f], axis=-1) * np.linalg.norm(d, axis=-1))


def compare_with_embree(mesh, camera, layers, min_agreement=0.999):
    gb = rasterize(mesh, camera, layers=layers)
    check_gbuffer(gb)
    e_face, e_depth, extent = embree_layers(mesh, camera, layers)
    # Layer k is compared where layers 0..k-1 agreed (a surface missed at an edge shifts all
    # later layers of that pixel). Embree cannot order surfaces closer than its continuation
    # offset (coplanar faces, creases): a different face at the same depth, or a surface that
    # the offset stepped over, is not a disagreement.
    tol = 2 * OFFSET * extent
    agreed = np.ones(camera.shape, bool)
    for k in range(layers):
        ours = gb.face[k]
        covered = ((ours >= 0) | (e_face[k] >= 0)) & agreed
        differ = (ours != e_face[k]) & covered
        with np.errstate(invalid="ignore"):  # inf - inf where both are empty
            coincident = differ & (
                (np.abs(gb.depth[k] - e_depth[k]) <= tol)
                | ((k > 0) & (gb.depth[k] - gb.depth[max(k - 1, 0)] <= tol))
            )
        bad = int((differ & ~coincident).sum())
        # pixel centres within the 1/2048 px snapping of an edge may flip: allow 0.1% of the
        # covered pixels, and at least 2 pixels for the small counts of deep layers
        allowed = max(2, (1.0 - min_agreement) * covered.sum())
        assert bad <= allowed, f"layer {k}: {bad} of {covered.sum()} covered pixels differ from Embree"
        agreed &= ~differ | coincident
    # depth: our value is the exact float64 ray-plane depth rounded to float32 ...
    exact, cos = exact_plane_depth(mesh, camera, gb.face)
    cov = gb.face >= 0
    rel = np.abs(gb.depth[cov] - exact[cov]) / exact[cov]
    assert rel.max() <= EPS32 * 1.01, rel.max()
    # ... and agrees with Embree to 1e-5, or to Embree's own float32 error where that is larger:
    # Embree's t carries a few ulps of the scene's coordinates, amplified by 1/cos at grazing
    # incidence (16 ulps allowed).
    same = cov & (gb.face == e_face)
    rel_e = np.abs(gb.depth[same] - e_depth[same]) / gb.depth[same]
    bound = np.maximum(1e-5, 16 * EPS32 * (extent + gb.depth[same]) / (gb.depth[same] * cos[same]))
    assert (rel_e <= bound).all(), np.max(rel_e / bound)
    # the relaxed bound is for grazing incidence only: beyond 1e-5 on at most 0.1% of pixels
    assert (rel_e > 1e-5).mean() <= 1e-3, (rel_e > 1e-5).mean()
    return gb


@pytest.mark.parametrize("name", builtin_scene_names())
def test_rasterize_matches_embree_on_builtin_scenes(name):
    scene = builtin_scene(name)
    cam = scene.camera.resized(160, 120)
    compare_with_embree(scene.mesh, cam, layers=3)


@pytest.mark.parametrize("seed", range(6))
def test_rasterize_matches_embree_on_random_scenes(seed):
    rng = np.random.default_rng(seed)
    n = 400
    centres = rng.uniform(-2, 2, size=(n, 1, 3))
    vertices = (centres + 0.5 * rng.normal(size=(n, 3, 3))).reshape(-1, 3)
    mesh = trimesh.Trimesh(vertices, np.arange(3 * n).reshape(n, 3), process=False)
    direction = rng.normal(size=3)
    eye = 6.0 * direction / np.linalg.norm(direction)
    cam = Camera(96, 72, fov_y_deg=float(rng.uniform(30, 90)), eye=tuple(eye), target=(0, 0, 0), near=0.01)
    compare_with_embree(mesh, cam, layers=4)


def test_rasterize_matches_embree_on_a_dense_sphere():
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    cam = Camera(200, 150, eye=(0.3, 0.8, 2.6), target=(0, 0, 0))
    gb = compare_with_embree(mesh, cam, layers=2)
    # a closed sphere: every covered pixel of layer 0 has a back surface in layer 1
    assert np.array_equal(gb.face[0] >= 0, gb.face[1] >= 0)


def test_rasterize_clips_triangles_crossing_the_near_plane():
    # a floor under the camera that extends behind it: its triangles cross the near plane
    floor = trimesh.Trimesh(
        [[-50, 0, -50], [50, 0, -50], [50, 0, 50], [-50, 0, 50]], [[0, 2, 1], [0, 3, 2]], process=False
    )
    cam = Camera(64, 48, eye=(0, 1.0, 0), target=(0, 0.5, -3.0), near=1.5, far=1000.0)
    gb = rasterize(floor, cam)
    check_gbuffer(gb)
    d = cam.pixel_directions_eye(writeable=False) @ cam.world_from_eye[:3, :3].T  # world direction, eye-z = -1
    with np.errstate(divide="ignore"):
        expected = np.where(d[..., 1] < 0, 1.0 / -d[..., 1], np.inf)  # depth to the plane y = 0
    hit = np.asarray(cam.eye) + d * np.where(np.isfinite(expected), expected, 0)[..., None]
    outside = (np.abs(hit[..., 0]) > 50) | (np.abs(hit[..., 2]) > 50)
    expected[(expected < cam.near) | (expected > cam.far) | outside] = np.inf
    np.testing.assert_array_equal(np.isfinite(gb.depth[0]), np.isfinite(expected))
    fin = np.isfinite(expected)
    np.testing.assert_allclose(gb.depth[0][fin], expected[fin], rtol=2 * EPS32)
    # the near plane cuts the floor: the bottom rows see it closer than near and stay empty
    assert np.isinf(gb.depth[0, -1]).all() and np.isfinite(gb.depth[0]).sum() > 500


def test_rasterize_culls_triangles_behind_the_camera_without_wrapping():
    behind = trimesh.Trimesh([[-1, -1, 2], [1, -1, 2], [0, 1, 2]], [[0, 1, 2]], process=False)
    cam = Camera(32, 32)  # at the origin looking down -Z: the triangle at z = +2 is behind
    gb = rasterize(behind, cam)
    assert (gb.face == -1).all()
    # a triangle with one vertex behind the camera: only the part in front is drawn
    tri = trimesh.Trimesh([[-1, -1, -2], [1, -1, -2], [0, 0.2, 3.0]], [[0, 1, 2]], process=False)
    gb = rasterize(tri, cam)
    check_gbuffer(gb)
    e_face, _, _ = embree_layers(tri, cam, 1)
    assert ((gb.face[0] >= 0) == (e_face[0] >= 0)).mean() >= 0.999


def test_rasterize_drops_degenerate_triangles_with_one_warning():
    good = trimesh.creation.box(extents=(1, 1, 1))
    v = np.vstack([good.vertices, [[0, 0, 0.5], [0, 0, 0.5], [np.nan, 0, 0], [0.1, 0.1, 0.5]]])
    k = len(good.vertices)
    bad_faces = [[k, k, k + 1], [k, k + 1, k + 3], [k + 2, 0, 1], [0, 0, 1]]  # repeated, zero area, NaN
    faces = np.vstack([bad_faces, good.faces])
    mesh = trimesh.Trimesh(v, faces, process=False)
    cam = Camera(48, 48, eye=(1.5, 1.2, 2.5), target=(0, 0, 0))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gb = rasterize(mesh, cam, layers=2)
    ours = [w for w in caught if issubclass(w.category, DegenerateTriangleWarning)]
    assert len(ours) == 1 and "dropped 4 degenerate" in str(ours[0].message)
    check_gbuffer(gb)
    # the good faces are drawn with their indices in the caller's mesh (shifted by 4)
    ref = rasterize(good, cam, layers=2)
    np.testing.assert_array_equal(np.where(gb.face >= 0, gb.face - 4, -1), ref.face)
    np.testing.assert_array_equal(gb.depth, ref.depth)


def test_rasterize_is_double_sided_with_normals_facing_the_camera():
    tri = trimesh.Trimesh([[-1, -1, -2], [1, -1, -2], [0, 1, -2]], [[0, 1, 2]], process=False)
    flipped = trimesh.Trimesh(tri.vertices, [[0, 2, 1]], process=False)
    cam = Camera(32, 32)
    a, b = rasterize(tri, cam), rasterize(flipped, cam)
    np.testing.assert_array_equal(a.face, b.face)
    cov = a.face >= 0
    assert cov.sum() > 100
    np.testing.assert_allclose(a.normal[cov], np.tile([0, 0, 1], (cov.sum(), 1)), atol=1e-7)
    np.testing.assert_allclose(b.normal[cov], a.normal[cov])


def test_rasterize_empty_mesh_gives_an_empty_gbuffer():
    mesh = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int), process=False)
    gb = rasterize(mesh, Camera(8, 6), layers=2)
    assert gb.depth.shape == (2, 6, 8) and np.isinf(gb.depth).all() and (gb.face == -1).all()
    check_gbuffer(gb)


@pytest.mark.parametrize(
    "kwargs, match",
    [(dict(layers=0), "layers"), (dict(layers=65), "layers"), (dict(layers=1.5), "layers")],
)
def test_rasterize_rejects_bad_layers(kwargs, match):
    with pytest.raises(ValueError, match=match):
        rasterize(trimesh.creation.box(), Camera(8, 8, eye=(0, 0, 3), target=(0, 0, 0)), **kwargs)


def test_rasterize_rejects_bad_mesh_and_camera():
    with pytest.raises(ValueError, match="camera"):
        rasterize(trimesh.creation.box(), (8, 8))
    with pytest.raises(ValueError, match="mesh"):
        rasterize("box.obj", Camera(8, 8))
    bad = trimesh.Trimesh(np.zeros((3, 3)), np.array([[0, 1, 5]]), process=False, validate=False)
    with pytest.raises(ValueError, match="vertex 5"):
        rasterize(bad, Camera(8, 8))


def test_rasterize_float_depth_layers_are_front_to_back_on_colonnade():
    scene = builtin_scene("colonnade")
    gb = rasterize(scene.mesh, scene.camera.resized(128, 96), layers=6)
    check_gbuffer(gb)
    # pillars in front of pillars in front of a wall: some pixels see at least 5 surfaces
    assert (gb.face[4] >= 0).sum() > 100


@pytest.mark.parametrize("name", builtin_scene_names())
def test_rasterize_single_layer_equals_layer_0_of_peeling(name):
    """layers=1 must be bit-identical to layer 0 of a peeled render."""
    scene = builtin_scene(name)
    cam = scene.camera.resized(200, 150)
    one = rasterize(scene.mesh, cam, layers=1)
    two = rasterize(scene.mesh, cam, layers=2)
    np.testing.assert_array_equal(one.face[0], two.face[0])
    np.testing.assert_array_equal(one.depth[0], two.depth[0])
    np.testing.assert_array_equal(one.normal[0], two.normal[0])


@pytest.mark.parametrize("seed", range(4))
def test_rasterize_single_layer_equals_layer_0_on_closed_and_random_meshes(seed):
    rng = np.random.default_rng(seed)
    spheres = [trimesh.creation.icosphere(subdivisions=3, radius=r).apply_translation(c)
               for r, c in zip(rng.uniform(0.2, 0.8, 5), rng.uniform(-1.5, 1.5, (5, 3)))]
    n = 200
    soup = (rng.uniform(-2, 2, (n, 1, 3)) + 0.3 * rng.normal(size=(n, 3, 3))).reshape(-1, 3)
    mesh = concatenate(spheres + [trimesh.Trimesh(soup, np.arange(3 * n).reshape(n, 3), process=False)])
    eye = 5.0 * rng.normal(size=3) / 2
    cam = Camera(160, 120, eye=tuple(eye + [0, 0, 6.0]), target=(0, 0, 0), near=0.01)
    one, two = rasterize(mesh, cam, layers=1), rasterize(mesh, cam, layers=2)
    np.testing.assert_array_equal(one.face[0], two.face[0])
    np.testing.assert_array_equal(one.depth[0], two.depth[0])


def test_gbuffer_refuses_nan_or_non_positive_depth_and_bad_layers():
    from ssao_ref import GBuffer

    gb = rasterize(trimesh.creation.box(), Camera(8, 6, eye=(0, 0, 3), target=(0, 0, 0)), layers=2)
    for bad in (np.nan, 0.0, -1.0, -np.inf):
        depth = gb.depth.copy()
        depth[0, 2, 3] = bad
        with pytest.raises(ValueError, match=r"depth must be > 0.*index \(0, 2, 3\)"):
            GBuffer(depth, gb.position, gb.normal, gb.face, gb.camera)
    with pytest.raises(ValueError, match="face must be an integer"):
        GBuffer(gb.depth, gb.position, gb.normal, gb.face.astype(float), gb.camera)
    assert gb.layer(1).layers == 1
    for k in (-1, 2):
        with pytest.raises(ValueError, match="k must be"):
            gb.layer(k)


def _sphere_over_box(subdivisions=4):
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    ground = trimesh.creation.box(extents=(6.0, 0.2, 6.0))
    return concatenate([sphere, ground.apply_translation((0.0, -1.1, 0.0))])


def _random_soup(seed, n=300):
    rng = np.random.default_rng(seed)
    vertices = (rng.uniform(-2, 2, (n, 1, 3)) + rng.normal(size=(n, 3, 3))).reshape(-1, 3)
    return trimesh.Trimesh(vertices, np.arange(3 * n).reshape(n, 3), process=False)


def _builtin(name, width, height):
    scene = builtin_scene(name)
    return scene.mesh, scene.camera.resized(width, height)


PATH_CASES = {
    "default": lambda: _builtin("default", 200, 150),
    "colonnade": lambda: _builtin("colonnade", 160, 120),
    "grazing-floor": lambda: _builtin("grazing-floor", 160, 120),
    "sphere-over-box": lambda: (
        _sphere_over_box(),
        Camera(256, 256, eye=(0.0, 1.0, 3.5), target=(0.0, -0.3, 0.0)),
    ),
    "soup": lambda: (_random_soup(3), Camera(120, 90, eye=(1.0, 2.0, 6.0), target=(0, 0, 0), near=0.01)),
    # a ground plane reaching the horizon under a rolled camera with far = inf: 1/depth is a
    # sum of O(1) terms cancelling to almost 0, the case most sensitive to evaluation order
    "horizon": lambda: (_ground(1e12), _level_camera(161, 101, far=np.inf, roll=np.arctan(0.25))),
}


def _ground(half_size):
    return plane((2 * half_size, 2 * half_size))


def _level_camera(width, height, far, roll=0.0):
    up = (np.sin(roll), np.cos(roll), 0.0)
    return Camera(
        width, height, fov_y_deg=50.0, near=0.1, far=far, eye=(0, 1.0, 0), target=(0, 1.0, -1.0), up=up
    )


@pytest.mark.parametrize("config", [c for c in RASTER_TUNINGS if c != "default"])
@pytest.mark.parametrize("case", sorted(PATH_CASES))
def test_rasterize_kernels_threads_and_fills_agree(case, config):
    """Every internal path gives bitwise the same G-buffer: the fragment-list and dense-box
    kernels, any band height and chunk size, the dense and sparse fills, one or two threads.

    Coverage is exact integer arithmetic in every path, and both kernels evaluate a pixel's
    ``1/depth`` in the same order from the triangle's own box origin, so the near and far
    discards, the depths and the depth test agree exactly.
    """
    mesh, camera = PATH_CASES[case]()
    expected = rasterize(mesh, camera, layers=4)
    got = rasterize(mesh, camera, layers=4, tuning=RASTER_TUNINGS[config])
    for name in ("face", "depth", "normal", "position"):
        np.testing.assert_array_equal(getattr(got, name), getattr(expected, name), err_msg=name)


@pytest.mark.parametrize("half_size", [1e5, 1e6, 1e12])
def test_rasterize_with_infinite_far_leaves_the_exact_horizon_empty(half_size):
    """far = inf, a level camera with an odd height: the horizon passes exactly through the
    centres of the middle row, where 1/depth = 0. Those pixels are discarded (a stored depth is
    always finite); the rows below see the ground at finite depth."""
    camera = _level_camera(48, 101, far=np.inf)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no divide-by-zero or invalid-value RuntimeWarning
        gb = rasterize(_ground(half_size), camera, layers=2)
    check_gbuffer(gb)
    assert (gb.face[0, 50] == -1).all() and np.isinf(gb.depth[0, 50]).all()
    assert (gb.face[0, 51:] >= 0).all() and np.isfinite(gb.depth[0, 51:]).all()
    assert (gb.face[0, :50] == -1).all()


def test_raster_tuning_defaults_and_validation():
    assert RasterTuning() == RASTER_TUNINGS["default"]
    t = RasterTuning()
    assert (t.dense_min_pixels, t.dense_rows, t.chunk_candidates) == (4096, 16, 1 << 17)
    assert t.merge_candidates == 3200
    assert t.sparse_fill == 0.25 and t.thread_min_faces == 2048 and 1 <= t.threads <= 2
    for kwargs, match in [
        (dict(dense_min_pixels=0), "dense_min_pixels must be >= 1"),
        (dict(dense_rows=0), "dense_rows must be >= 1"),
        (dict(dense_rows=2.0), "dense_rows must be an integer"),
        (dict(chunk_candidates=0), "chunk_candidates must be >= 1"),
        (dict(merge_candidates=-1), "merge_candidates must be >= 0"),
        (dict(sparse_fill=-0.5), "sparse_fill must be >= 0"),
        (dict(sparse_fill=float("nan")), "sparse_fill must be finite"),
        (dict(threads=0), "threads must be >= 1"),
        (dict(thread_min_faces=-1), "thread_min_faces must be >= 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            RasterTuning(**kwargs)
    with pytest.raises(ValueError, match="tuning must be a RasterTuning"):
        rasterize(trimesh.creation.box(), Camera(8, 8, eye=(0, 0, 3), target=(0, 0, 0)),
                  tuning={"threads": 1})


# ----------------------------------------------------------------------------- eye-space mesh
def _cameras_of_one_pose(camera):
    """Cameras that share ``camera``'s pose: dual resolution's half-resolution frame with a
    guard band, a guard band at full resolution, an odd size, other near and far planes."""
    return [
        camera,
        camera.downsampled(2).with_guard_band(3),
        camera.with_guard_band(6),
        camera.resized(camera.width + 1, camera.height // 2 + 1),
        dataclasses.replace(camera, near=camera.near * 7.0, far=camera.far / 3.0, fov_y_deg=35.0),
    ]


@pytest.mark.parametrize("case", sorted(PATH_CASES))
def test_rasterize_from_an_eye_space_mesh_is_bitwise_the_mesh(case):
    """One eye_space_mesh shared by cameras of the same pose gives bitwise the G-buffers of
    rasterizing the mesh for each of them (step 1 of the pipeline does not depend on the
    image), with one and two threads."""
    mesh, camera = PATH_CASES[case]()
    posed = eye_space_mesh(mesh, camera)
    assert posed.n_faces == len(mesh.faces)
    # shares of the set-up (one or two) that need not match the rasterizing threads
    one = eye_space_mesh(mesh, camera, tuning=RASTER_TUNINGS["one-thread"])
    two = eye_space_mesh(mesh, camera, tuning=RASTER_TUNINGS["two-threads"])
    variants = [(posed, None), (one, RASTER_TUNINGS["two-threads"]),
                (two, RASTER_TUNINGS["one-thread"])]
    for cam in _cameras_of_one_pose(camera):
        for layers in (1, 4):
            expected = rasterize(mesh, cam, layers=layers)
            for p, tuning in variants:
                got = rasterize(p, cam, layers=layers, tuning=tuning)
                for name in ("face", "depth", "normal", "position"):
                    np.testing.assert_array_equal(getattr(got, name), getattr(expected, name),
                                                  err_msg=f"{name} {cam} {layers}")


def test_eye_space_mesh_warns_of_degenerate_faces_at_every_rasterize_and_checks_the_pose():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2]], float)
    mesh = trimesh.Trimesh(v, [[0, 1, 2], [3, 3, 0]], process=False)
    cam = Camera(16, 16, eye=(0.3, 0.3, 3.0), target=(0.3, 0.3, 0.0))
    posed = eye_space_mesh(mesh, cam)
    assert (posed.n_faces, posed.n_degenerate) == (2, 1)
    for camera in (cam, cam.downsampled(2)):
        with pytest.warns(DegenerateTriangleWarning, match="dropped 1 degenerate triangle"):
            gb = rasterize(posed, camera)
        assert (gb.face[0] == 0).any()
    moved = dataclasses.replace(cam, eye=(0.3, 0.3, 3.5))
    with pytest.raises(ValueError, match="another camera pose"):
        rasterize(posed, moved)
    with pytest.raises(ValueError, match="camera"):
        eye_space_mesh(mesh, (16, 16))
    with pytest.raises(ValueError, match="mesh"):
        eye_space_mesh("box.obj", cam)
