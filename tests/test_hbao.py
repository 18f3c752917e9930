"""Tests of ssao_ref.hbao: analytic planes and step edges, invariances, parameters, the stage."""

from __future__ import annotations

import dataclasses
import inspect
import math
import tracemalloc

import numpy as np
import pytest

from ssao_ref import builtin_scene, rasterize, render
from ssao_ref.methods.hbao import SAMPLINGS, HBAOParams, hbao, rotation_tile
from ssao_ref.pipeline.graph import make_params
from ssao_ref.raster.depth import gbuffer_from_depth
from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.scene.camera import Camera


# ------------------------------------------------------------------------------ helpers
def plane_depth(cam: Camera, normal, point) -> np.ndarray:
    """Depth of the plane through ``point`` (eye space) with ``normal``; inf where not seen."""
    d = cam.pixel_directions_eye(np.float64)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    with np.errstate(divide="ignore"):
        t = (n @ np.asarray(point, float)) / (d @ n)
    return np.where(t > 0, t, np.inf)


def analytic_gbuffer(depth: np.ndarray, normal: np.ndarray, cam: Camera) -> GBuffer:
    pos = cam.unproject(depth)
    nrm = np.where(np.isfinite(depth)[..., None], normal, np.nan)
    face = np.where(np.isfinite(depth), 0, -1).astype(np.int32)
    return GBuffer(depth[None], pos[None], nrm[None].astype(depth.dtype), face[None], cam)


def bumpy_depth(cam: Camera) -> np.ndarray:
    """A seeded floor with bumps, two raised boxes and an empty band (depth in eye units)."""
    h, w = cam.shape
    yy, xx = np.mgrid[:h, :w] / max(h, w)
    z = 3.0 + 0.3 * np.sin(11 * xx) * np.cos(9 * yy) + 0.6 * yy
    z[(xx > 0.2) & (xx < 0.35) & (yy > 0.3) & (yy < 0.5)] -= 0.25
    z[(xx > 0.6) & (xx < 0.7) & (yy > 0.55) & (yy < 0.8)] -= 0.15
    z[: h // 10] = np.inf
    return z


def step_edge(n_rows=161, n_cols=61, edge_col=36, plateau_px=8, fov_deg=0.5, dtype=np.float64):
    """Floor at depth D, a plateau ``plateau_px`` pixels high (in eye units at depth D) for
    columns >= edge_col, seen from straight above through a narrow field of view."""
    cam = Camera(n_cols, n_rows, fov_y_deg=fov_deg)
    depth_floor = 1000.0
    px = cam.pixel_size * depth_floor  # eye units per pixel on the floor
    height = plateau_px * px
    cols = np.arange(n_cols)
    depth = np.where(cols[None, :] >= edge_col, depth_floor - height, depth_floor)
    depth = np.broadcast_to(depth, (n_rows, n_cols)).astype(dtype)
    normal = np.zeros((n_rows, n_cols, 3))
    normal[..., 2] = 1.0
    return analytic_gbuffer(depth, normal, cam), px, height


def step_edge_expected(k, bias_rad=0.0):
    """The closed form: floor point at distance d = k H from an infinite plateau."""
    if bias_rad == 0.0:
        return math.atan(1.0 / k) / math.pi
    if k * math.tan(bias_rad) >= 1.0:
        return 0.0
    phi0 = math.acos(k * math.tan(bias_rad))
    return (math.asin(math.sin(phi0) / math.sqrt(1 + k * k)) - phi0 * math.sin(bias_rad)) / math.pi


def step_edge_truncated(k, bias_rad, half_height_over_h, radius_over_h):
    """The same integral, by quadrature, over the directions whose edge point is inside the
    image (|y| < half height) and inside the sphere: what the finite test image can show.

    Per direction phi (from the edge normal), the horizon is the plateau edge at horizontal
    distance d / cos(phi): sin(theta_H) = H cos(phi) / sqrt(d^2 + H^2 cos^2 phi)."""
    phi = np.linspace(-math.pi / 2, math.pi / 2, 200001)[1:-1]
    c = np.cos(phi)
    dist = k / c  # in units of H
    inside = (np.abs(k * np.tan(phi)) < half_height_over_h) & (np.hypot(dist, 1.0) < radius_over_h)
    ao = np.maximum(c / np.sqrt(k * k + c * c) - math.sin(bias_rad), 0.0) * inside
    return float(np.trapezoid(ao, phi) / (2 * math.pi))


# ------------------------------------------------------------------------------ planes
PLANES = [
    ((0, 0, 1), (0, 0, -3), 60.0),  # facing the camera
    ((0.5, 0.3, 1), (0.3, -0.2, -3), 70.0),  # tilted, off axis
    ((0, 1, 0.15), (0, -1, -4), 90.0),  # a floor at a grazing angle
    ((-1, 0.2, 0.3), (0.5, 0, -2), 40.0),  # a wall seen obliquely
]


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("jitter", [True, False])
@pytest.mark.parametrize("normal, point, fov", PLANES)
def test_hbao_plane_is_open_for_bias_0(normal, point, fov, jitter, dtype):
    cam = Camera(48, 32, fov_y_deg=fov)
    depth = plane_depth(cam, normal, point).astype(dtype)
    assert np.isfinite(depth).mean() > 0.5
    gb = gbuffer_from_depth(depth, cam)
    occ = hbao(gb, radius=1.0, angle_bias_deg=0.0, jitter=jitter, directions=6, steps=6)
    assert occ.dtype == dtype
    # Tolerance: every sample lies on P's tangent line up to rounding of the depths. The input
    # depths carry a relative rounding of u = 2**-24 (float32) or 2**-53 (float64); a sample at
    # screen distance t >= 1/2 px from P has |H| >= (t s) z, so its elevation moves by at most
    # ~2 u z / |H| <= 4 u / s (s = pixel size); a factor 4 margin for the arithmetic.
    u = 2.0**-24 if dtype == np.float32 else 2.0**-53
    tol = 16 * u / cam.pixel_size
    assert np.abs(occ).max() <= tol


@pytest.mark.parametrize("sampling", SAMPLINGS)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_hbao_planes_are_open_with_long_and_clipped_steps(sampling, dtype):
    # the same planes with steps of several pixels, radii whose projection exceeds the image
    # (offsets clipped into the pad) and an odd number of directions (no opposite pairs);
    # tolerance and argument as in test_hbao_plane_is_open_for_bias_0
    u = 2.0**-24 if dtype == np.float32 else 2.0**-53
    for normal, point, fov in PLANES:
        cam = Camera(64, 40, fov_y_deg=fov)
        depth = plane_depth(cam, normal, point).astype(dtype)
        gb = gbuffer_from_depth(depth, cam)
        for radius, steps, directions in ((1.0, 6, 6), (3.0, 2, 5), (40.0, 3, 4)):
            occ = hbao(gb, radius=radius, angle_bias_deg=0.0, directions=directions,
                       steps=steps, sampling=sampling)
            assert np.abs(occ).max() <= 16 * u / cam.pixel_size, (radius, steps, directions)


# ------------------------------------------------------------------------------ far edge
def grazing_floor(width=160, height=120, eye_height=1.7, far=50.0, fov=50.0, pitch_deg=3.0):
    """A floor ``eye_height`` below a camera pitched down by ``pitch_deg``, ending ``far``
    units away (along the view axis) against empty sky: depth and the camera."""
    cam = Camera(width, height, fov_y_deg=fov)
    d = cam.pixel_directions_eye(np.float64)
    p = math.radians(pitch_deg)
    up = np.array([0.0, math.cos(p), -math.sin(p)])  # world up in the camera's frame
    with np.errstate(divide="ignore"):
        t = (up @ (-eye_height * up)) / (d @ up)
    return np.where((t > 0) & (t <= far), t, np.inf), cam


@pytest.mark.parametrize("sampling", SAMPLINGS)
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("directions", [1, 2, 4, 8])
def test_hbao_grazing_floor_is_open_up_to_the_sky(directions, dtype, sampling):
    # A defect once fixed: samples that read an empty (sky) pixel were moved along P's tangent
    # plane like any other and, on a grazing floor, came out inside the sphere above the
    # horizon: the last covered row before the sky got occlusion 0.045 on average, up to
    # 0.35, on this input (2 directions; 0.09 with 8). A sample on an empty pixel is ignored,
    # so the floor is a plane up to its silhouette: tolerance as for planes (16 u / s).
    depth, cam = grazing_floor()
    covered = np.isfinite(depth)
    far_row = np.nonzero(covered.any(axis=1))[0].min()  # the floor's far edge
    assert 0 < far_row < cam.height - 1 and covered[far_row].all()
    gb = gbuffer_from_depth(depth.astype(dtype), cam)
    occ = hbao(gb, radius=0.5, directions=directions, angle_bias_deg=0.0, sampling=sampling)
    u = 2.0**-24 if dtype == np.float32 else 2.0**-53
    assert np.abs(occ[far_row]).max() <= 16 * u / cam.pixel_size
    assert np.abs(occ).max() <= 16 * u / cam.pixel_size


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_hbao_grazing_floor_scene_is_open_at_its_far_edge(sampling):
    # The built-in grazing-floor scene, rasterized: its ground plane (faces with the normal
    # +Y at height 0) ends against the sky ~100 units away. Its last covered pixels, away from
    # the objects standing on it (more than 6 px, beyond every projected radius there), get
    # the plane's occlusion 0 (bias 0). Before the fix: mean 0.006, up to 0.036 (4 dirs).
    from scipy import ndimage

    from ssao_ref import builtin_scene, rasterize

    scene = builtin_scene("grazing-floor")
    gb = rasterize(scene.mesh, scene.camera, layers=1)
    mesh = scene.mesh
    on_ground = (np.abs(mesh.vertices[mesh.faces][..., 1]).max(axis=1) < 1e-9) & (
        mesh.face_normals[:, 1] > 0.999)
    face = gb.face[0]
    covered = face >= 0
    ground = covered & on_ground[np.maximum(face, 0)]
    far_edge = ground & ~np.roll(covered, 1, axis=0)  # the pixel above is sky
    far_edge[0] = False
    far_edge &= ~ndimage.binary_dilation(covered & ~ground, iterations=6)
    assert far_edge.sum() > 100
    r_px = 0.5 * scene.camera.focal_px / gb.depth[0][far_edge]
    assert r_px.max() < 6  # the objects are out of reach of the far-edge pixels
    for directions in (4, 8):
        occ = hbao(gb, radius=0.5, directions=directions, angle_bias_deg=0.0,
                   sampling=sampling)
        # float32 depths: the plane tolerance 16 u / s
        assert np.abs(occ[far_edge]).max() <= 16 * 2.0**-24 / scene.camera.pixel_size


@pytest.mark.parametrize("sampling", SAMPLINGS)
def test_hbao_does_not_depend_on_image_size(sampling):
    # Every pixel is computed on its own: the same scene seen by a camera with a guard band
    # of empty pixels (a multiple of the 4x4 rotation tile, so that pixels keep their
    # rotation) gives the same occlusion on the inner pixels, although the image, the work
    # chunks and the pad differ; an empty pixel and a pixel outside the image are both
    # ignored. float64: the guard-band camera's pixel rays agree to ~1e-15 relative.
    cam = Camera(96, 72, fov_y_deg=60)
    depth = bumpy_depth(cam)
    big = cam.with_guard_band(8)
    depth_big = np.full(big.shape, np.inf)
    depth_big[big.inner] = depth
    kw = dict(radius=0.5, angle_bias_deg=0.0, sampling=sampling)
    occ = hbao(gbuffer_from_depth(depth, cam), **kw)
    occ_big = hbao(gbuffer_from_depth(depth_big, big), **kw)
    assert occ.max() > 0.05
    assert (occ_big[~np.isfinite(depth_big)] == 0).all()
    np.testing.assert_allclose(occ_big[big.inner], occ, atol=1e-9)


@pytest.mark.parametrize("size", [(96, 72), (33, 17), (640, 480)])
def test_pixel_rays_are_a_column_and_a_row_table(size):
    # hbao reads a pixel's eye ray (u, v, -1) as u of its column and v of its row; that holds
    # only while the camera's pixel rays are separable, as camera.pixel_directions_eye writes
    # them: this fails if they ever stop being so
    cam = Camera(*size, fov_y_deg=50.0).with_guard_band(3)
    d = cam.pixel_directions_eye(np.float64, writeable=False)
    np.testing.assert_array_equal(d[..., 0], np.broadcast_to(d[:1, :, 0], d.shape[:2]))
    np.testing.assert_array_equal(d[..., 1], np.broadcast_to(d[:, :1, 1], d.shape[:2]))
    assert (d[..., 2] == -1.0).all()


def test_hbao_step_multipliers_gathered_per_chunk_or_per_step_agree(monkeypatch):
    # up to GATHERED_STEPS steps a chunk gathers every step's multipliers at once; beyond,
    # one step at a time: the two ways must give the same occlusion bit for bit
    import importlib

    hbao_module = importlib.import_module("ssao_ref.methods.hbao")  # the module, not the function
    scene = builtin_scene("corner")
    gb = rasterize(scene.mesh, dataclasses.replace(scene.camera, width=120, height=90), layers=2)
    kw = dict(radius=0.6, directions=8, steps=5, angle_bias_deg=0.0)
    at_once = hbao(gb, **kw)
    two_layers = hbao(gb, sample_layers=2, **kw)
    monkeypatch.setattr(hbao_module, "GATHERED_STEPS", 0)
    np.testing.assert_array_equal(hbao(gb, **kw), at_once)
    np.testing.assert_array_equal(hbao(gb, sample_layers=2, **kw), two_layers)
    assert at_once.max() > 0.05


def test_hbao_defaults_are_written_once_in_hbao_params():
    # every HBAOParams field is an hbao keyword with the field's default, and vice versa,
    # but for `pixels`: a per-call input (which pixels to compute), not a parameter
    params = inspect.signature(hbao).parameters
    fields = {f.name: f.default for f in dataclasses.fields(HBAOParams)}
    keywords = {k: p.default for k, p in params.items()
                if p.kind is p.KEYWORD_ONLY and k != "pixels"}
    assert params["pixels"].default is None
    assert keywords == fields
    assert HBAOParams().sampling == "exact" and SAMPLINGS[0] == "exact"


@pytest.mark.parametrize("eye", [(0, 0, 0), (3, -2, 5)])
def test_hbao_plane_is_open_anywhere_with_the_rasterizer_normals(eye):
    # the same with normals from derivatives of a plane placed anywhere: gbuffer_from_depth
    # gives the plane's exact normal, the camera position only changes the plane in eye space
    cam = Camera(40, 30, fov_y_deg=60.0, eye=eye, target=(eye[0], eye[1] - 1.0, eye[2] - 3.0))
    n_world = np.array([0.2, 1.0, 0.1])
    p_world = np.array([eye[0], eye[1] - 2.0, eye[2] - 3.0])
    m = cam.eye_from_world
    n_eye = m[:3, :3] @ n_world
    p_eye = m[:3, :3] @ p_world + m[:3, 3]
    depth = plane_depth(cam, n_eye, p_eye)
    occ = hbao(gbuffer_from_depth(depth, cam), radius=2.0, angle_bias_deg=0.0)
    assert np.abs(occ).max() <= 16 * 2.0**-53 / cam.pixel_size


def test_hbao_plane_with_bias_is_exactly_open():
    # with a bias every sample on the plane stays below the biased tangent: no rise at all
    cam = Camera(48, 32)
    depth = plane_depth(cam, (0.4, 0.2, 1), (0, 0, -3)).astype(np.float32)
    occ = hbao(gbuffer_from_depth(depth, cam), radius=1.0, angle_bias_deg=10.0)
    assert np.all(occ == 0)


# ------------------------------------------------------------------------------ step edge
@pytest.mark.parametrize("bias_deg", [0.0, 20.0])
def test_hbao_step_edge_converges_to_the_closed_form(bias_deg):
    # Near-orthographic (fov 0.5 deg at depth 1000: view rays within 0.25 deg of the axis).
    # Floor points at d = 3.5, 7.5, 15.5 px from the plateau edge (which the nearest-pixel
    # height field puts at the pixel boundary, edge_col - 1/2), plateau 8 px high.
    gb, px, height = step_edge()
    half_h = (gb.camera.height / 2) * px / height  # image half height in units of H
    radius_px = 48.0
    row = gb.camera.height // 2
    b = math.radians(bias_deg)
    errors = []
    for dirs, steps in [(4, 4), (16, 16), (64, 96)]:
        occ = hbao(gb, radius=radius_px * px, directions=dirs, steps=steps,
                   angle_bias_deg=bias_deg, attenuation=False, jitter=True, seed=3)
        err = []
        for x in (32, 28, 20):
            k = (36 - 0.5 - x) / 8.0  # d = 3.5, 7.5, 15.5 px
            truncated = step_edge_truncated(k, b, half_h, radius_px / 8.0)
            # the finite image and radius miss only directions near the edge's own line:
            assert abs(truncated - step_edge_expected(k, b)) < 0.012
            err.append(abs(float(occ[row, x]) - truncated))
        errors.append(max(err))
    # the error falls as directions x steps grow ...
    assert errors[0] > errors[1] > errors[2]
    # ... to the discretization left at 96 steps (0.5 px): the first plateau sample lies up to
    # one step past the edge, on average ~0.25 px / cos(phi), which lowers theta_H by
    # ~(H / (d^2 + H^2)) * 0.25 px: at most (1/pi) * 8 / (3.5^2 + 8^2) * 0.25 * 1.2 = 0.0025 per
    # unit of the mean, and up to 4x that for the worst rotation offsets; 64 rotated
    # directions integrate phi far finer. Measured: 0.006.
    assert errors[2] < 0.01


def test_hbao_step_edge_attenuation_weights_every_rise_less():
    gb, px, _ = step_edge(n_rows=61)
    kw = dict(radius=24 * px, directions=8, steps=16, angle_bias_deg=0.0)
    plain = hbao(gb, attenuation=False, **kw)
    weighted = hbao(gb, attenuation=True, **kw)
    assert (weighted <= plain + 1e-12).all()  # W(r) <= 1
    assert weighted.max() > 0.0
    # far from the edge (more than R) nothing is in range
    assert (plain[:, : 36 - 25] == 0).all()


# ------------------------------------------------------------------------------ invariances
def test_hbao_scale_invariance():
    cam = Camera(40, 32, fov_y_deg=60)
    depth = bumpy_depth(cam)
    base = hbao(gbuffer_from_depth(depth, cam), radius=0.3, angle_bias_deg=10.0)
    scaled = hbao(gbuffer_from_depth(depth * 7.3, cam), radius=0.3 * 7.3, angle_bias_deg=10.0)
    assert base.max() > 0.01  # the scene has occlusion to compare
    # float64 throughout: only the rounding of depth / radius (a few 1e-16) differs
    np.testing.assert_allclose(scaled, base, atol=1e-9)


def test_hbao_float32_matches_float64():
    cam = Camera(64, 48, fov_y_deg=60)
    depth = bumpy_depth(cam)
    for bias in (0.0, 30.0):
        for att in (True, False):
            o32 = hbao(gbuffer_from_depth(depth.astype(np.float32), cam), radius=0.4,
                       angle_bias_deg=bias, attenuation=att)
            o64 = hbao(gbuffer_from_depth(depth.astype(np.float32).astype(np.float64), cam),
                       radius=0.4, angle_bias_deg=bias, attenuation=att)
            assert o32.dtype == np.float32 and o64.dtype == np.float64
            # the stated bound; the same depths, so only float32 arithmetic (2**-24 relative,
            # amplified by 1/(t s) for samples near P, as in the plane test) differs
            assert np.abs(o32 - o64).max() < 1e-4
    assert o64.max() > 0.01


def test_hbao_is_deterministic_per_seed():
    cam = Camera(40, 30)
    gb = gbuffer_from_depth(bumpy_depth(cam), cam)
    a = hbao(gb, radius=0.4, angle_bias_deg=0.0, seed=5)
    b = hbao(gb, radius=0.4, angle_bias_deg=0.0, seed=5)
    c = hbao(gb, radius=0.4, angle_bias_deg=0.0, seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # without jitter the seed plays no role
    np.testing.assert_array_equal(
        hbao(gb, radius=0.4, jitter=False, seed=1), hbao(gb, radius=0.4, jitter=False, seed=2)
    )


def test_rotation_tile_is_stratified():
    rot, jit = rotation_tile(8, seed=0)
    assert rot.shape == jit.shape == (4, 4)
    span = 2 * math.pi / 8
    # one rotation (and one jitter) per sixteenth of its range: an N-rooks pattern
    assert sorted(np.floor(rot.ravel() / span * 16).astype(int)) == list(range(16))
    assert ((jit > 0) & (jit <= 1)).all()
    assert sorted(np.floor((1 - jit.ravel()) * 16).astype(int)) == list(range(16))


# ------------------------------------------------------------------------------ edge cases
def test_hbao_empty_pixels_and_tiny_radius_give_zero():
    cam = Camera(32, 24)
    depth = bumpy_depth(cam)
    gb = gbuffer_from_depth(depth, cam)
    occ = hbao(gb, radius=0.4, angle_bias_deg=0.0)
    assert (occ[~np.isfinite(depth)] == 0).all()
    assert occ.max() > 0
    # projected radius R f / z under one pixel: zero everywhere
    r_tiny = 0.9 * depth[np.isfinite(depth)].min() / cam.focal_px
    assert (hbao(gb, radius=r_tiny, angle_bias_deg=0.0) == 0).all()
    # the clamp applies too
    assert (hbao(gb, radius=0.4, angle_bias_deg=0.0, max_radius_px=0.99) == 0).all()
    empty = gbuffer_from_depth(np.full((24, 32), np.inf), cam)
    assert (hbao(empty) == 0).all()


def test_hbao_max_radius_px_clamps():
    gb, px, _ = step_edge(n_rows=41)
    free = hbao(gb, radius=40 * px, angle_bias_deg=0.0, attenuation=False)
    clamped = hbao(gb, radius=40 * px, angle_bias_deg=0.0, attenuation=False, max_radius_px=6)
    # a floor point 12 px from the edge sees it with R_px = 40 but not with 6
    assert free[20, 23] > 0.05 and clamped[20, 23] == 0


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"radius": 0.0}, "radius"),
        ({"radius": -1.0}, "radius"),
        ({"radius": float("nan")}, "radius"),
        ({"directions": 0}, "directions"),
        ({"steps": 0}, "steps"),
        ({"steps": 2.5}, "steps"),
        ({"angle_bias_deg": -1.0}, "angle_bias_deg"),
        ({"angle_bias_deg": 90.0}, "angle_bias_deg"),
        ({"max_radius_px": 0.0}, "max_radius_px"),
        ({"seed": -1}, "seed"),
        ({"layer": 1}, "layer"),
        ({"attenuation": "yes"}, "attenuation"),
        ({"sampling": "shared"}, "sampling"),
        ({"sampling": 1}, "sampling"),
    ],
)
def test_hbao_rejects_bad_parameters(kwargs, name):
    cam = Camera(8, 6)
    gb = gbuffer_from_depth(np.full((6, 8), 2.0), cam)
    with pytest.raises(ValueError, match=name):
        hbao(gb, **kwargs)


def test_hbao_rejects_non_gbuffer_and_nan_normals():
    with pytest.raises(ValueError, match="gbuffer"):
        hbao(np.ones((4, 4)))
    cam = Camera(8, 6)
    gb = gbuffer_from_depth(np.full((6, 8), 2.0), cam)
    normal = gb.normal.copy()
    normal[0, 2, 3] = np.nan
    bad = GBuffer(gb.depth, gb.position, normal, gb.face, cam)
    with pytest.raises(ValueError, match=r"1 covered pixel.*\(2, 3\)"):
        hbao(bad)


def test_hbao_memory_does_not_grow_with_directions_and_steps():
    cam = Camera(96, 64)
    gb = gbuffer_from_depth(bumpy_depth(cam).astype(np.float32), cam)
    peaks = []
    for d, s in ((2, 2), (16, 24)):
        tracemalloc.start()
        hbao(gb, radius=0.4, directions=d, steps=s)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    # work arrays are per chunk and reused for every direction and step
    assert peaks[1] <= 1.1 * peaks[0] + 64 * 1024


# ------------------------------------------------------------------------------ the stage
def test_hbao_params_are_validated_and_typed():
    p = make_params(HBAOParams, {"radius": 1, "directions": 4}, "effects.hbao")
    assert p.radius == 1.0 and isinstance(p.radius, float) and p.directions == 4
    with pytest.raises(ValueError, match="effects.hbao.*radius"):
        make_params(HBAOParams, {"radius": -1.0}, "effects.hbao")
    with pytest.raises(ValueError, match="effects.hbao.*angle_bias_deg"):
        make_params(HBAOParams, {"angle_bias_deg": 95.0}, "effects.hbao")
    with pytest.raises(ValueError, match="unknown key"):
        make_params(HBAOParams, {"radius_px": 3.0}, "effects.hbao")


def test_hbao_stage_computes_on_the_guard_band_and_crops():
    from ssao_ref.scene.scenes import builtin_scene

    scene = builtin_scene("corner").with_size(40, 30)
    params = {"radius": 0.5, "directions": 4, "steps": 4}
    result = render(scene, effects={"hbao": params})
    assert result.stages_run == ("gbuffer", "hbao")
    occ = result["hbao_occlusion"]
    assert occ.shape == (30, 40) and occ.dtype == np.float32
    np.testing.assert_array_equal(occ, hbao(result.gbuffer, **params))

    guarded = render(scene, effects={"hbao": params, "gbuffer": {"guard_band": 6}})
    gb = guarded.gbuffer
    assert gb.shape == (42, 52)
    occ_g = guarded["hbao_occlusion"]
    assert occ_g.shape == (30, 40)
    np.testing.assert_array_equal(occ_g, hbao(gb, **params)[gb.camera.inner])


# ------------------------------------------------------------------------------ vs reference
@pytest.mark.parametrize("scene_name", ["corner", "stairs", "sphere-on-plane"])
def test_hbao_error_falls_against_the_heightfield_reference(scene_name):
    # reference_ao(target="heightfield", weighting="uniform") with the matching falloff is
    # the integral HBAO estimates (bias 0): the error falls as directions x steps grow, down
    # to the difference between the two height-field models (ssao-ref study, "horizon model":
    # ~0.003 on the corner, ~0.012 on the stairs and ~0.02 next to the sphere, where the
    # reference's solid column behind a silhouette lies within R of P but the surface point
    # HBAO samples does not).
    from ssao_ref.raster.rasterizer import rasterize
    from ssao_ref.reference.estimator import reference_ao
    from ssao_ref.scene.scenes import builtin_scene

    scene = builtin_scene(scene_name).with_size(48, 36)
    gb = rasterize(scene.mesh, scene.camera, layers=1)
    covered = gb.covered[0]
    levels = ((2, 2), (4, 4), (8, 8), (32, 32)) if scene_name == "corner" else ((2, 2), (4, 4), (8, 8))
    for attenuation, falloff in ((True, "quadratic"), (False, "none")):
        ref = reference_ao(scene.mesh, gb, radius=0.5, samples=512, weighting="uniform",
                           falloff=falloff, target="heightfield", seed=1)
        assert ref.occlusion[covered].mean() > 0.02  # something to converge to
        # the mean |error| over pixels carries the reference's noise: twice its mean stderr
        # bounds how much the mean |error| can wobble between levels
        noise = 2 * float(ref.stderr[covered].mean())
        errs = []
        for d, s in levels:
            occ = hbao(gb, radius=0.5, directions=d, steps=s, angle_bias_deg=0.0,
                       attenuation=attenuation, seed=1)
            errs.append(float(np.abs(occ - ref.occlusion)[covered].mean()))
        assert all(b < a + noise for a, b in zip(errs, errs[1:])), errs
        # and by a real factor where the model floor is low (measured 3-9x on these two; on
        # sphere-on-plane at this size the floor is already reached at 2 x 2)
        if scene_name != "sphere-on-plane":
            assert errs[-1] < 0.5 * errs[0], errs


@pytest.mark.parametrize("directions", [1, 3, 5])
def test_hbao_odd_directions_stay_within_0_and_1(directions):
    """With an odd number of directions a direction has no opposite partner; the mean is
    clipped to [0, 1] (documented deviation). Stairs and a crease give steep slopes."""
    from ssao_ref import builtin_scene, rasterize

    for name in ("stairs", "corner", "cornell-box"):
        scene = builtin_scene(name)
        gb = rasterize(scene.mesh, scene.camera.resized(64, 48))
        occ = hbao(gb, radius=1.0, directions=directions, steps=6, angle_bias_deg=0.0, attenuation=False)
        assert np.isfinite(occ).all() and occ.min() >= 0.0 and occ.max() <= 1.0


# ------------------------------------------------------------------------------ sample_layers
def layered(layers_depth: list[np.ndarray], normal0: np.ndarray, cam: Camera) -> GBuffer:
    """A peeled G-buffer from per-layer depths (inf where a layer is empty); layer 0's normals
    (the evaluated layer's: the only ones hbao reads), deeper layers facing the camera."""
    depth = np.stack(layers_depth)
    pos = cam.unproject(depth)
    nrm = np.zeros(depth.shape + (3,), depth.dtype)
    nrm[..., 2] = 1.0
    nrm[0] = normal0
    nrm[~np.isfinite(depth)] = np.nan
    face = np.where(np.isfinite(depth), 0, -1).astype(np.int32)
    return GBuffer(depth, pos, nrm, face, cam)


def test_hbao_sample_layers_1_is_plain_hbao_bit_for_bit():
    from ssao_ref import builtin_scene, rasterize

    scene = builtin_scene("colonnade")
    cam = scene.camera.resized(80, 60)
    gb3 = rasterize(scene.mesh, cam, layers=3)
    gb1 = rasterize(scene.mesh, cam, layers=1)
    for att in (True, False):
        np.testing.assert_array_equal(hbao(gb3, sample_layers=1, attenuation=att),
                                      hbao(gb1, attenuation=att))


def test_hbao_second_layer_reveals_an_occluder_behind_a_foreground_object():
    # The step edge (a floor and a plateau 8 px high) with the plateau hidden in layer 0 by a
    # foreground slab at half the depth, far outside the sphere of every floor pixel. One
    # sampled layer: the floor pixels' samples on the slab are ignored, the floor is open.
    # Two: at every sample location only the plateau (layer 1, inside the sphere) counts, not
    # the slab (outside), so the floor pixels get the occlusion of the plateau seen alone: the
    # same samples and weights. Exactly: both updates carry AO_prev as the AO of the sample
    # that set it (AO_prev = AO) and add the same rises in the same order.
    gb_edge, px, _ = step_edge(n_rows=41, dtype=np.float32)
    plateau = gb_edge.depth[0]
    cols = np.arange(plateau.shape[1])
    slab = np.where(cols[None, :] >= 36, 500.0, plateau).astype(np.float32)
    behind = np.where(cols[None, :] >= 36, plateau, np.inf).astype(np.float32)
    gb = layered([slab, behind], gb_edge.normal[0], gb_edge.camera)
    kw = dict(radius=24 * px, directions=8, steps=12, angle_bias_deg=0.0)
    floor = np.s_[:, :36]
    alone = hbao(gb_edge, **kw)[floor]
    assert alone.max() > 0.05  # the plateau occludes the floor near the edge
    assert (hbao(gb, sample_layers=1, **kw)[floor] == 0).all()
    np.testing.assert_array_equal(hbao(gb, sample_layers=2, **kw)[floor], alone)
    np.testing.assert_array_equal(hbao(gb, sample_layers=None, **kw), hbao(gb, sample_layers=2, **kw))


@pytest.mark.parametrize("attenuation", [True, False])
@pytest.mark.parametrize("scene_name", ["colonnade", "default", "cornell-box"])
def test_hbao_more_sampled_layers_never_lower_occlusion(scene_name, attenuation):
    # Every choice of one layer per sample location open with K layers is open with K + 1,
    # and the update keeps the best one, so the occlusion cannot fall: exactly, since the
    # plain update (K = 1) and the multi-layer one both carry AO_prev as the AO of the sample
    # that set it (AO_prev = AO), so a choice's arithmetic is the same in both.
    from ssao_ref import builtin_scene, rasterize

    scene = builtin_scene(scene_name)
    gb = rasterize(scene.mesh, scene.camera.resized(96, 72), layers=3)
    kw = dict(attenuation=attenuation, angle_bias_deg=10.0)
    one, two, three = (hbao(gb, sample_layers=k, **kw) for k in (1, 2, 3))
    assert (two >= one).all()
    assert (three >= two).all()
    assert (three - one).max() > 0.05  # the deeper layers do reveal occluders


@pytest.mark.parametrize(
    "sample_layers, match",
    [(0, "sample_layers"), (2, r"sample_layers must be <= 1"), ("2", "sample_layers"),
     (1.5, "sample_layers")],
)
def test_hbao_rejects_bad_sample_layers(sample_layers, match):
    cam = Camera(8, 6)
    gb = gbuffer_from_depth(np.full((6, 8), 2.0), cam)
    with pytest.raises(ValueError, match=match):
        hbao(gb, sample_layers=sample_layers)


def test_hbao_pixels_computes_just_those_and_each_as_in_the_full_image():
    scene = builtin_scene("default").with_size(64, 48)
    gb = rasterize(scene.mesh, scene.camera)
    full = hbao(gb, radius=0.6, directions=4, steps=5)
    mask = np.zeros(gb.shape, bool)
    mask[5:30:3, 7:50:2] = True
    part = hbao(gb, radius=0.6, directions=4, steps=5, pixels=mask)
    np.testing.assert_array_equal(part[mask], full[mask])
    assert (part[~mask] == 0).all() and (full[mask] > 0).any()
    with pytest.raises(ValueError, match="pixels must be a"):
        hbao(gb, pixels=mask[:-1])
    with pytest.raises(ValueError, match="pixels must be a"):
        hbao(gb, pixels=mask.astype(int))


def test_hbao_pixels_of_a_sparse_mask_equal_those_of_a_dense_image():
    # A fully covered 512x512 depth runs in whole contiguous blocks; the pixels of a sparse
    # mask gather over many blocks into one chunk. A pixel's arithmetic is its own (its
    # pattern, rounded to float32 once): bit for bit the same.
    cam = Camera(512, 512, fov_y_deg=60.0)
    yy, xx = np.mgrid[:512, :512] / 512.0
    depth = 3.0 + 0.3 * np.sin(23 * xx) * np.cos(19 * yy) + 0.4 * (xx > 0.5) * (yy > 0.3)
    gb = gbuffer_from_depth(depth.astype(np.float32), cam)
    kw = dict(radius=0.5, directions=8, steps=2)
    full = hbao(gb, **kw)
    mask = np.random.default_rng(3).random(gb.shape) < 0.05
    part = hbao(gb, pixels=mask, **kw)
    np.testing.assert_array_equal(part[mask], full[mask])
    assert (full[mask] > 0).mean() > 0.1


@pytest.mark.parametrize("gathered_steps", [None, 0])
def test_hbao_whole_blocks_read_by_slicing_equal_the_same_pixels_read_by_gathers(
        monkeypatch, gathered_steps):
    # A whole block of the default scene is read and written by slicing, with one tile
    # pattern made for all whole blocks (its directions and step multipliers gathered once);
    # any other chunk gathers its pixels' inputs one by one. Leaving one pixel out of every
    # block sends all the others through the gathering path: bit for bit the same. With
    # GATHERED_STEPS = GATHERED_GROUPS = 0, both paths gather per group and per step instead.
    import importlib

    hbao_module = importlib.import_module("ssao_ref.methods.hbao")  # the module, not the function
    if gathered_steps is not None:
        monkeypatch.setattr(hbao_module, "GATHERED_STEPS", gathered_steps)
        monkeypatch.setattr(hbao_module, "GATHERED_GROUPS", gathered_steps)
    rows, cols = hbao_module.BLOCK
    scene = builtin_scene("default")
    gb = rasterize(scene.mesh, dataclasses.replace(scene.camera, width=cols, height=cols))
    kw = dict(directions=8, steps=3)
    active = np.isfinite(gb.depth[0])
    assert active[rows:].all()  # every block but the first is whole
    whole = hbao(gb, **kw)
    mask = active.copy()
    mask[::rows, 0] = False  # one pixel out of every block
    gathered = hbao(gb, pixels=mask, **kw)
    np.testing.assert_array_equal(gathered[mask], whole[mask])
    assert (whole[mask] > 0.01).mean() > 0.05  # the room occludes: the inputs matter


def test_hbao_view_pixels_do_not_depend_on_the_guard_band_width():
    # the rotation tile is indexed in view coordinates; the same depth with a guard band of
    # empty pixels (any width, not only multiples of 4) gives the same view
    cam = Camera(40, 30, fov_y_deg=50.0)
    d = cam.pixel_directions_eye()
    depth = (-2.0 / (d @ np.array([0.1, 0.3, 1.0]))).astype(np.float32)
    depth[10:20, 15:25] *= 0.8  # a box in front: occlusion around it
    plain_gb = gbuffer_from_depth(depth, cam)
    plain = hbao(plain_gb, radius=0.5)
    assert plain.max() > 0.05  # the box occludes: the pattern matters
    for b in (1, 2, 3, 5):
        big = cam.with_guard_band(b)
        padded = np.full(big.shape, np.inf, np.float32)
        padded[big.inner] = depth
        gb = gbuffer_from_depth(padded, big)
        # the same normals (those of the unpadded buffer), so that only the pattern could
        # differ; the pixel rays of the two cameras differ by float rounding of the field of
        # view (~1e-15 relative), far below float32's 6e-8
        normal = np.pad(plain_gb.normal, ((0, 0), (b, b), (b, b), (0, 0)), constant_values=np.nan)
        gb = GBuffer(gb.depth, gb.position, normal, gb.face, big)
        np.testing.assert_allclose(hbao(gb, radius=0.5)[big.inner], plain, rtol=0, atol=1e-6)
