"""The mesh reference from depth buffers as GPUs write them: surfaces found on the mesh.

Depth buffers come from :mod:`ssao_ref.testing.gpu_depth`: the built-in scenes rasterized here
with their vertices clipped and snapped to 1/256 px as a GPU does, then stored as 24-bit and
16-bit UNORM window depth, float32 window depth, reversed-Z float32, and float32 and float16
linear depth.
"""

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest

import ssao_ref
from ssao_ref import builtin_scene, gbuffer_from_depth, rasterize, reference_ao
from ssao_ref.cli import main
from ssao_ref.raster.depth import (
    ARITH_ULPS,
    DepthKindWarning,
    FarDepthWarning,
    depth_error_bound,
)
from ssao_ref.reference.estimator import SurfaceMismatchWarning
from ssao_ref.reference.surface import mesh_surface
from ssao_ref.scene.meshes import mesh_arrays
from ssao_ref.testing.gpu_depth import (
    FORMATS,
    gpu_depth,
    max_silhouette_flips,
    silhouette_mask,
    snap_vertices,
    window_depth,
)

W, H = 96, 72
SAMPLES = 64
SCENES = ("default", "cornell-box", "stairs", "thin-rods", "grazing-floor")

#: Two estimates with the same rays differ by their sampling noise; each standard error comes
#: from 8 replicates (7 degrees of freedom), so |difference| / combined SE is at most as
#: heavy-tailed as Student's t_7, for which P(|t| > 3) = 0.020.
T7_BEYOND_3 = 0.020


@pytest.fixture(scope="module", params=SCENES)
def scene_refs(request):
    """The scene at W x H, its exact G-buffer, and the mesh and height-field references of the
    exact depth."""
    sc = builtin_scene(request.param)
    cam = sc.camera.resized(W, H)
    gb = rasterize(sc.mesh, cam)
    exact = reference_ao(sc.mesh, gb, samples=SAMPLES)
    hf = reference_ao(sc.mesh, gb, samples=SAMPLES, target="heightfield")
    return sc, cam, gb, exact, hf


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_mesh_reference_of_a_gpu_depth_equals_that_of_the_exact_depth(scene_refs, fmt):
    sc, cam, gb, exact, hf = scene_refs
    g = gpu_depth(sc.mesh, cam, fmt)
    gg = gbuffer_from_depth(g.depth, cam, kind=g.kind, depth_bits=g.depth_bits)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SurfaceMismatchWarning)  # counted below
        ref = reference_ao(sc.mesh, gg, samples=SAMPLES)
    covered = np.isfinite(gb.depth[0]) & np.isfinite(gg.depth[0])
    assert covered.sum() > 0.2 * covered.size
    diff = (ref.occlusion - exact.occlusion)[covered]
    se = np.hypot(ref.stderr, exact.stderr)[covered]
    n = diff.size
    allowed = T7_BEYOND_3 + 3.0 * math.sqrt(T7_BEYOND_3 * (1 - T7_BEYOND_3) / n)
    assert np.mean(np.abs(diff) > 3.0 * se) <= allowed, (fmt, np.mean(np.abs(diff) > 3.0 * se))
    # never traced from inside a solid: nothing far above the closed height field (the
    # stated bound, 0.5), except where the exact depth's reference is too (geometry the
    # depth buffer does not see, such as cornell-box's wall behind the camera), within 4 SE
    above = (ref.occlusion - hf.occlusion)[covered]
    above_exact = (exact.occlusion - hf.occlusion)[covered]
    assert np.all(above <= np.maximum(0.5, above_exact + 4.0 * se)), np.max(above)
    # mismatches only where the snapped silhouette covers a centre the exact one does not
    # (a centre within half a 1/256 px step of an edge)
    bad = ref.mismatch
    assert not (bad & ~silhouette_mask(gb.depth[0])).any()
    assert bad.sum() <= max_silhouette_flips(gb.depth[0], 0.5 / 256)


def test_the_buffers_own_points_fail_where_the_mesh_surface_does_not(scene_refs):
    """Without the mesh's surface (the buffer's unprojected points, as before) the same check
    fails on a 16-bit buffer: the test above can fail, and the emulation is GPU-like."""
    sc, cam, gb, exact, hf = scene_refs
    g = gpu_depth(sc.mesh, cam, "unorm16")
    gg = gbuffer_from_depth(g.depth, cam, kind=g.kind, depth_bits=g.depth_bits)
    old = reference_ao(sc.mesh, dataclasses.replace(gg, depth_error=None), samples=SAMPLES)
    covered = np.isfinite(gb.depth[0]) & np.isfinite(gg.depth[0])
    diff = (old.occlusion - exact.occlusion)[covered]
    se = np.hypot(old.stderr, exact.stderr)[covered]
    assert np.mean(np.abs(diff) > 3.0 * se) > 0.05


@pytest.mark.parametrize("name", SCENES)
def test_mesh_surface_of_the_exact_depth_matches_every_pixel(name):
    sc = builtin_scene(name)
    cam = sc.camera.resized(W, H)
    gb = rasterize(sc.mesh, cam)
    gg = gbuffer_from_depth(gb.depth[0], cam)
    v, f = mesh_arrays(sc.mesh)
    s = mesh_surface(v, f, gg)
    assert s.matched.all()
    # the point found is the rasterizer's own (float32 position, 1/1024 px snap)
    pos_world = gb.position[0].reshape(-1, 3)[s.pixels].astype(np.float64)
    pos_world = pos_world @ cam.world_from_eye[:3, :3].T + cam.world_from_eye[:3, 3]
    z = gb.depth[0].ravel()[s.pixels].astype(np.float64)
    assert np.all(np.linalg.norm(s.points - pos_world, axis=1) <= s.tolerance + 1e-5 * z)


def _plane_scene():
    sc = builtin_scene("corner")
    cam = sc.camera.resized(48, 36)
    return sc, cam, rasterize(sc.mesh, cam)


def test_a_buffer_mostly_off_the_mesh_names_its_likely_cause():
    # default is not symmetric top to bottom: a bottom-up read-back left unflipped lies off the
    # mesh almost everywhere, and turned back it matches everywhere (the correct buffer: 0 off)
    sc = builtin_scene("default")
    cam = sc.camera.resized(64, 48)
    win = gpu_depth(sc.mesh, cam, "unorm24").depth  # as a GPU writes it, vertices snapped
    right = gbuffer_from_depth(win, cam, kind="window", depth_bits=24)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SurfaceMismatchWarning)
        reference_ao(sc.mesh, right, samples=4)
    bottom_up = gbuffer_from_depth(np.flipud(win), cam, kind="window", depth_bits=24)
    with pytest.warns(SurfaceMismatchWarning, match=r"Turned upside down, 100\.0% of them "
                      r"match: it is a bottom-up read-back.*--flip-y"):
        reference_ao(sc.mesh, bottom_up, samples=4)
    # the camera's far plane not the renderer's: every depth is off, upside down too
    other = gbuffer_from_depth(win, dataclasses.replace(cam, far=cam.far * 2), kind="window",
                               depth_bits=24)
    with pytest.warns(SurfaceMismatchWarning, match=r"With most of the buffer off the mesh.*"
                      r"--kind.*near, far and convention") as caught:
        reference_ao(sc.mesh, other, samples=4)
    assert "upside down" not in str(caught[0].message)


def test_a_pixel_off_the_mesh_is_flagged_warned_and_refused_when_strict():
    sc, cam, gb = _plane_scene()
    depth = gb.depth[0].astype(np.float64).copy()
    y, x = np.argwhere(np.isfinite(depth))[len(np.argwhere(np.isfinite(depth))) // 2]
    depth[y, x] *= 1.2  # 20 % behind the surface: inside the solid
    gg = gbuffer_from_depth(depth, cam)
    with pytest.warns(SurfaceMismatchWarning, match=rf"1 of \d+ pixel\(s\).*\(y={y}, x={x}\)"):
        ref = reference_ao(sc.mesh, gg, samples=32)
    assert ref.mismatch.sum() == 1 and ref.mismatch[y, x]
    assert ref.depth_offset[y, x] == pytest.approx(0.2 * gb.depth[0][y, x], rel=1e-4)
    # traced from the mesh surface, not from inside: a free-standing corner point is not 1
    assert ref.occlusion[y, x] < 0.9
    with pytest.raises(ValueError, match=r"match no mesh surface.*\(strict\)"):
        reference_ao(sc.mesh, gg, samples=32, strict=True)
    # a pixel where the ray misses the mesh: not traced (occlusion 0, samples 0), offset inf
    empty = np.flatnonzero(~np.isfinite(depth.ravel()))
    if empty.size:
        d2 = depth.copy().ravel()
        d2[empty[0]] = 3.0
        with pytest.warns(SurfaceMismatchWarning, match="where the ray misses the mesh"):
            r2 = reference_ao(sc.mesh, gbuffer_from_depth(d2.reshape(depth.shape), cam),
                              samples=32)
        yy, xx = divmod(int(empty[0]), depth.shape[1])
        assert r2.mismatch[yy, xx] and r2.samples[yy, xx] == 0 and np.isinf(r2.depth_offset[yy, xx])


def test_depth_error_bound_closed_forms():
    cam = builtin_scene("default").camera.resized(8, 6)
    z = np.full(cam.shape, 2.5)
    n, f = cam.near, cam.far
    dz_dd = z * z * (f - n) / (f * n)
    d = window_depth(z, cam)[0, 0]
    ulp32 = float(np.spacing(np.float32(d)))  # the GPU's float32 arithmetic on d
    unorm24 = depth_error_bound(z, cam, kind="window", depth_bits=24, storage=np.float64)
    np.testing.assert_allclose(unorm24, (1.0 / (2**24 - 1) + ARITH_ULPS * ulp32) * dz_dd, rtol=1e-12)
    unorm16 = depth_error_bound(z, cam, kind="window", depth_bits=16, storage=np.float64)
    np.testing.assert_allclose(unorm16, (1.0 / (2**16 - 1) + ARITH_ULPS * ulp32) * dz_dd, rtol=1e-12)
    # float32 window depth near 1: its own spacing (2^-24 in [0.5, 1)) is the step (a whole
    # step: GL lets conversions truncate)
    f32 = depth_error_bound(z, cam, kind="window", storage=np.float32)
    np.testing.assert_allclose(f32, (1.0 + ARITH_ULPS) * ulp32 * dz_dd, rtol=1e-12)
    lin16 = depth_error_bound(z, cam, kind="linear", storage=np.float16)
    # ulp(2.5) is 2^-9 in float16 and 2^-22 in float32
    np.testing.assert_allclose(lin16, 2.0**-9 + ARITH_ULPS * 2.0**-22, rtol=0)
    z[0, 0] = np.inf
    assert depth_error_bound(z, cam, kind="window", depth_bits=24)[0, 0] == 0.0
    with pytest.raises(ValueError, match="depth_bits must be 16, 24 or 32"):
        depth_error_bound(z, cam, kind="window", depth_bits=8)
    with pytest.raises(ValueError, match="depth_bits is for window depth"):
        depth_error_bound(z, cam, kind="linear", depth_bits=24)


def test_snapping_moves_vertices_by_at_most_half_a_step():
    sc = builtin_scene("stairs")
    cam = sc.camera.resized(W, H)
    snapped = snap_vertices(sc.mesh, cam)
    v = np.asarray(snapped.vertices)
    eye = v @ cam.eye_from_world[:3, :3].T + cam.eye_from_world[:3, 3]
    assert (-eye[:, 2] >= cam.near).all()  # clipped at the near plane
    px = cam.project_eye(eye)
    assert np.abs(px * 256 - np.round(px * 256)).max() < 1e-3  # on the 1/256 grid


def test_window_depth_read_as_linear_is_caught_with_the_fix():
    sc, cam, gb = _plane_scene()
    win = window_depth(gb.depth[0], cam).astype(np.float32)
    linear_win = np.where(win < 1, win, np.inf)
    # a camera whose near plane is beyond the values: refused (nothing is drawn nearer)
    far_near = dataclasses.replace(cam, near=1.0)
    with pytest.raises(ValueError, match=r"nearer than the camera's near plane.*kind='window'"):
        gbuffer_from_depth(linear_win, far_near, kind="linear")
    # otherwise values all in [0.5, 1] for a camera reaching far: a warning names the fix
    with pytest.warns(DepthKindWarning, match="is it window depth"):
        gbuffer_from_depth(linear_win, cam, kind="linear")
    # the buffer as read back: empty pixels at the clear value 1.0, which a linear read counts
    # as covered at depth 1; the warning still fires and says so
    cleared = win.copy()
    cleared[:, :6] = 1.0  # a strip of background, cleared to 1.0
    with pytest.warns(DepthKindWarning, match=r"and 216 at exactly 1\.0 .*kind='window'"):
        gbuffer_from_depth(cleared, cam, kind="linear")
    with warnings.catch_warnings():  # the real linear depth: no warning
        warnings.simplefilter("error")
        gbuffer_from_depth(gb.depth[0], cam, kind="linear")


def test_far_as_the_empty_marker_warns_and_can_be_declared():
    sc, cam, gb = _plane_scene()
    cam = dataclasses.replace(cam, far=50.0)
    depth = np.full(cam.shape, 50.0, dtype=np.float32)
    depth[:5] = 2.0  # a strip of surface, the rest cleared to far
    with pytest.warns(FarDepthWarning, match="empty='far'"):
        g1 = gbuffer_from_depth(depth, cam)
    assert np.isfinite(g1.depth).all()  # documented: counted as covered unless declared
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g2 = gbuffer_from_depth(depth, cam, empty="far")
    assert np.isfinite(g2.depth[0]).sum() == 5 * cam.width
    with pytest.raises(ValueError, match="empty='far' is for linear depth"):
        gbuffer_from_depth(window_depth(depth, cam), cam, kind="window", empty="far")


def test_cli_reference_of_a_gpu_depth_with_the_mesh_reports_mismatches(tmp_path, capsys):
    sc = builtin_scene("thin-rods")
    cam = sc.camera.resized(W, H)
    g = gpu_depth(sc.mesh, cam, "float32", bottom_up=True)  # as glReadPixels returns it
    np.save(tmp_path / "depth.npy", g.depth)
    (tmp_path / "camera.toml").write_text(
        f"width = {W}\nheight = {H}\nfov_y_deg = {cam.fov_y_deg}\nnear = {cam.near}\n"
        f"far = {cam.far}\n[effects.reference]\nsamples = 16\n")
    (tmp_path / "view.json").write_text(json.dumps({"world_from_eye": cam.world_from_eye.tolist()}))
    sc.mesh.export(tmp_path / "mesh.ply")
    args = ["reference", "--depth", str(tmp_path / "depth.npy"), "--kind", "window", "--flip-y",
            "--camera", str(tmp_path / "camera.toml"), "--mesh", str(tmp_path / "mesh.ply"),
            "--view", str(tmp_path / "view.json"), "--effects", "reference", "--out", str(tmp_path / "out")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "match no mesh surface" in out
    with np.load(tmp_path / "out" / "result.npz") as npz:
        mismatch = npz["reference_mismatch"]
        assert npz["reference_depth_offset"].shape == (H, W)
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["reference_mismatch_pixels"] == int(mismatch.sum())
    # a pixel pushed inside the solid: --strict refuses the buffer, nothing is written
    d = g.depth.copy()
    y, x = np.argwhere(d < 1)[0]
    d[y, x] = 0.5 * (d[y, x] + 1.0)
    np.save(tmp_path / "depth.npy", d)
    strict_out = tmp_path / "strict"
    assert main(args[:-1] + [str(strict_out), "--strict"]) == 2
    err = capsys.readouterr().err
    assert "match no mesh surface" in err and "(strict)" in err
    assert not strict_out.exists()
    # without --strict: flagged at that pixel (rows read bottom-up, turned over), warned once,
    # shown in reference_mismatch.png
    flagged = tmp_path / "flagged"
    assert main(args[:-1] + [str(flagged)]) == 0
    err = capsys.readouterr().err
    assert err.count("ssao-ref: warning:") == 1 and "match no mesh surface" in err
    with np.load(flagged / "result.npz") as npz:
        assert npz["reference_mismatch"][H - 1 - y, x]
    assert (flagged / "reference_mismatch.png").is_file()


def _cli_files(tmp_path, sc, cam):
    (tmp_path / "camera.toml").write_text(
        f"width = {W}\nheight = {H}\nfov_y_deg = {cam.fov_y_deg}\nnear = {cam.near}\n"
        f"far = {cam.far}\n[effects.reference]\nsamples = 4\n")
    (tmp_path / "view.json").write_text(json.dumps({"world_from_eye": cam.world_from_eye.tolist()}))
    sc.mesh.export(tmp_path / "mesh.ply")
    return ["--camera", str(tmp_path / "camera.toml"), "--mesh", str(tmp_path / "mesh.ply"),
            "--view", str(tmp_path / "view.json"), "--effects", "reference"]


@pytest.mark.parametrize("fmt, file, kind, bits", [
    ("linear_float16", "depth.npy", "linear", None),  # half floats keep their precision
    ("linear_float16", "depth.exr", "linear", None),  # a HALF channel
    ("unorm16", "depth.png", "window", 16),  # a 16-bit PNG is a D16 buffer
])
def test_cli_reference_reads_a_depth_file_with_its_storage_precision(tmp_path, capsys, fmt, file,
                                                                       kind, bits):
    # read as float32 (the old reading), most of these buffers' pixels were off the mesh:
    # 68573 of 75117 for float16 on the OpenGL example; as stored, none is
    from ssao_ref.oracle.buffers import read_depth, read_depth_stored, write_exr, write_image

    sc = builtin_scene("default")
    cam = sc.camera.resized(W, H)
    g = gpu_depth(sc.mesh, cam, fmt)
    path = tmp_path / file
    if file.endswith(".npy"):
        np.save(path, g.depth)
    elif file.endswith(".exr"):
        write_exr(path, {"Z": g.depth}, half=True)
    else:
        write_image(path, g.depth, bits=16)
    stored = read_depth_stored(path)
    assert stored.dtype == (np.float16 if fmt == "linear_float16" else np.uint16)
    assert stored.unorm_bits == bits
    assert read_depth(path).dtype == np.float32  # read_depth itself: float32 as before
    out = tmp_path / "out"
    assert main(["reference", "--depth", str(path), "--kind", kind, *_cli_files(tmp_path, sc, cam),
                 "--out", str(out)]) == 0
    assert "0 pixel(s) match no mesh surface" in capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    assert report["input"]["depth_bits"] == bits and report["reference_mismatch_pixels"] == 0


def test_cli_reference_refuses_an_8_bit_depth_and_contradicting_depth_bits(tmp_path, capsys):
    from ssao_ref.oracle.buffers import write_image

    sc = builtin_scene("default")
    cam = sc.camera.resized(W, H)
    d = gpu_depth(sc.mesh, cam, "unorm16").depth
    for bits, extra, match in ((8, [], "holds 8-bit integers"),
                               (16, ["--depth-bits", "24"], "drop --depth-bits 24")):
        write_image(tmp_path / "d.png", d, bits=bits)
        assert main(["reference", "--depth", str(tmp_path / "d.png"), "--kind", "window", *extra,
                     *_cli_files(tmp_path, sc, cam), "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert match in err and err.startswith("ssao-ref: error:")
        assert not (tmp_path / "o").exists()


def test_flip_y_on_a_pfm_warns_and_a_flat_array_names_the_reshape(tmp_path):
    from ssao_ref.oracle.buffers import FlipWarning, read_depth, write_image

    write_image(tmp_path / "d.pfm", np.full((4, 6), 2.0, dtype=np.float32))
    with pytest.warns(FlipWarning, match="PFM stores the bottom row first"):
        read_depth(tmp_path / "d.pfm", flip_y=True)
    np.save(tmp_path / "flat.npy", np.ones(24, dtype=np.float32))
    with pytest.raises(ValueError, match=r"flat array of shape \(24,\).*reshape"):
        read_depth(tmp_path / "flat.npy", flip_y=True)


def test_gbuffer_from_depth_sets_the_error_bound_and_crops_keep_it():
    cam = ssao_ref.Camera(8, 6).with_guard_band(2)
    gb = gbuffer_from_depth(np.full(cam.shape, 2.0, dtype=np.float32), cam)
    assert gb.depth_error is not None and gb.depth_error.shape == gb.depth.shape
    assert (gb.depth_error > 0).all()
    assert gb.crop_guard_band().depth_error.shape == (1, 6, 8)
    assert gb.layer(0).depth_error is not None
    assert rasterize(builtin_scene("corner").mesh, builtin_scene("corner").camera.resized(8, 6)).depth_error is None


def test_a_snapped_sliver_is_matched_and_a_pixel_pushed_off_it_is_not():
    # thin-rods at 160x120: its rod faces are slivers (one 51 px long and 0.27 px wide, shape
    # factor F = 384); the GPU's 1/256 px snap tilts such a plane by up to SNAP_TILT F times
    # its gradient, which the translation bound SNAP_PX alone missed at one pixel (2.0e-4 off
    # against 1.7e-4; linear float32 depth)
    sc = builtin_scene("thin-rods")
    cam = sc.camera.resized(160, 120)
    v, f = mesh_arrays(sc.mesh)
    gb = gbuffer_from_depth(gpu_depth(sc.mesh, cam, "linear_float32").depth, cam)
    without = mesh_surface(v, f, gb, snap_tilt=0.0)
    off = without.pixels[~without.matched]
    assert [divmod(int(p), 160) for p in off] == [(67, 110)]
    assert mesh_surface(v, f, gb).matched.all()
    depth = gb.depth[0].astype(np.float64)
    depth[67, 110] *= 1.05  # 5 % behind the rod: inside it
    pushed = mesh_surface(v, f, gbuffer_from_depth(depth, cam))
    assert [divmod(int(p), 160) for p in pushed.pixels[~pushed.matched]] == [(67, 110)]
