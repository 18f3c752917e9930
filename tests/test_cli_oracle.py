"""The oracle's command line: ``ssao-ref reference`` and ``ssao-ref compare`` end to end."""

import json

import imageio.v3 as iio
import numpy as np
import pytest

import ssao_ref
from ssao_ref.cli import main
from ssao_ref.oracle.buffers import read_image, write_image

W, H = 48, 36


def _camera_file(tmp_path, scene, **extra):
    cam = scene.camera
    lines = [f"width = {W}", f"height = {H}", f"fov_y_deg = {cam.fov_y_deg}",
             f"near = {cam.near}", f"far = {cam.far}"]
    lines += [f"{k} = {v!r}" for k, v in extra.items()]
    p = tmp_path / "camera.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def _one_error_line(capsys, match):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("ssao-ref: error:") and match in err[0], err[0]
    return err[0]


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """``render --exr`` of the corner scene at 48x36: the G-buffer as EXR."""
    out = tmp_path_factory.mktemp("render")
    assert main(["render", "corner", "--size", f"{W}x{H}", "--effects", "gbuffer", "--exr",
                 "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture(scope="module")
def reference_dir(rendered, tmp_path_factory):
    """``reference`` on the EXR depth: HBAO, blur and the height-field reference, compared."""
    tmp = tmp_path_factory.mktemp("reference")
    cam = _camera_file(tmp, ssao_ref.builtin_scene("corner"))
    params = tmp / "params.toml"
    params.write_text("[effects.hbao]\nradius = 0.3\nangle_bias_deg = 0.0\n"
                      "[effects.reference]\nsamples = 64\nradius = 0.3\nweighting = 'uniform'\n"
                      "falloff = 'quadratic'\n")
    out = tmp / "out"
    assert main(["reference", "--depth", str(rendered / "result.exr"), "--camera", str(cam),
                 "--effects", "hbao,blur,compare", "--params", str(params), "--out", str(out),
                 "--exr", "--quiet"]) == 0
    return out


def test_render_exr_holds_one_channel_per_float_buffer(rendered):
    with np.load(rendered / "result.npz") as npz:
        depth, normal = npz["depth"], npz["normal"]
    assert np.array_equal(read_image(rendered / "result.exr", key="depth"), depth[0])
    assert np.array_equal(read_image(rendered / "result.exr", key="normal"), normal[0])
    assert np.isinf(depth).any() or np.isfinite(depth).all()


def test_reference_from_exr_depth_end_to_end(rendered, reference_dir):
    with np.load(reference_dir / "result.npz") as npz:
        names = set(npz.files)
        depth = npz["depth"]
        ref = npz["reference_occlusion"]
    with np.load(rendered / "result.npz") as npz:
        assert np.array_equal(depth, npz["depth"])  # the depth came through the EXR unchanged
    assert {"reference_occlusion", "reference_stderr", "hbao_occlusion", "blurred_occlusion"} <= names
    assert ref.shape == (H, W) and 0 < ref.max() <= 1
    report = json.loads((reference_dir / "report.json").read_text())
    assert report["reference_target"] == "heightfield"  # no mesh: the output says so
    ref_run = next(s for s in report["stages"] if s["name"] == "reference")
    assert ref_run["params"]["target"] == "heightfield" and ref_run["params"]["samples"] == 64
    compare_run = next(s for s in report["stages"] if s["name"] == "compare")
    assert set(compare_run["details"]) == {"hbao", "blur"}
    assert compare_run["details"]["hbao"]["rmse"] < 0.2
    assert (reference_dir / "result.exr").exists()


def test_compare_judges_a_candidate_png_and_tolerance_sets_the_exit_code(reference_dir, tmp_path, capsys):
    with np.load(reference_dir / "result.npz") as npz:
        ref = npz["reference_occlusion"]
        covered = np.isfinite(npz["depth"][0])
    cand = tmp_path / "cand.png"
    write_image(cand, 1.0 - ref, bits=16)  # the reference itself, as a 16-bit visibility PNG
    out = tmp_path / "cmp"
    assert main(["compare", str(cand), "--reference", str(reference_dir / "result.npz"),
                 "--tolerance", "1e-4", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "rmse" in table and "interior" in table
    doc = json.loads((out / "comparison.json").read_text())
    # 16-bit quantisation: at most half a code, 7.6e-6
    assert doc["max_abs"] <= 0.5 / 65535 + 1e-7 and doc["passed"] is True
    assert doc["pixels"] == covered.sum()
    assert sum(b["pixels"] for b in doc["bands"].values()) == doc["pixels"]
    assert iio.imread(out / "error_map.png").ndim == 3
    sbs = iio.imread(out / "side_by_side.png")
    assert sbs.shape[1] > 3 * sbs.shape[0] * W / H  # three panels side by side

    # 0.05 too bright everywhere: RMSE 0.05 against a tolerance of 0.01 -> exit 1
    write_image(cand, np.clip(1.0 - ref + 0.05, 0, 1), bits=16)
    assert main(["compare", str(cand), "--reference", str(reference_dir), "--tolerance", "0.01",
                 "--quiet"]) == 1
    assert "above the tolerance" in capsys.readouterr().err
    assert main(["compare", str(cand), "--reference", str(reference_dir), "--tolerance", "0.1",
                 "--quiet"]) == 0


def test_compare_occlusion_candidate_and_flip_y(reference_dir, tmp_path):
    with np.load(reference_dir / "result.npz") as npz:
        hb = npz["hbao_occlusion"]
    cand = tmp_path / "hbao_gl.npy"
    np.save(cand, hb[::-1])  # occlusion, bottom row first (an OpenGL read-back)
    out = tmp_path / "o"
    assert main(["compare", str(cand), "--reference", str(reference_dir), "--key", "hbao_occlusion",
                 "--candidate-is", "occlusion", "--flip-y", "--out", str(out), "--quiet"]) == 0
    doc = json.loads((out / "comparison.json").read_text())
    assert doc["rmse"] == 0.0 and doc["beyond_3se"] is None  # no stderr for hbao_occlusion


def test_reference_window_depth_with_a_direct3d_projection(rendered, tmp_path):
    scene = ssao_ref.builtin_scene("corner")
    cam = scene.camera.resized(W, H)
    with np.load(rendered / "result.npz") as npz:
        linear = npz["depth"][0].astype(np.float64)
    n, f = cam.near, cam.far
    window = np.where(np.isfinite(linear), f * (linear - n) / ((f - n) * linear), 1.0)
    np.save(tmp_path / "z.npy", window[::-1])  # bottom row first, as glReadPixels gives it
    # Direct3D, right-handed (XMMatrixPerspectiveFovRH written for column vectors)
    t = cam.tan_half_fov_y
    p = np.zeros((4, 4))
    p[0, 0], p[1, 1] = 1 / (t * cam.aspect), 1 / t
    p[2, 2], p[2, 3], p[3, 2] = f / (n - f), n * f / (n - f), -1.0
    (tmp_path / "cam.json").write_text(json.dumps(
        {"width": W, "height": H, "projection": p.tolist(), "convention": "direct3d"}))
    out = tmp_path / "out"
    assert main(["reference", "--depth", str(tmp_path / "z.npy"), "--camera", str(tmp_path / "cam.json"),
                 "--kind", "window", "--flip-y", "--effects", "hbao", "--out", str(out), "--quiet"]) == 0
    with np.load(out / "result.npz") as npz:
        back = npz["depth"][0]
    covered = np.isfinite(linear)
    assert np.array_equal(np.isfinite(back), covered)
    # float64 window depth: linear depth back to ~1e-12 relative (the float32 result: 1e-7)
    np.testing.assert_allclose(back[covered], linear[covered], rtol=3e-7)


def test_reference_traces_the_mesh_with_mesh_and_view(rendered, tmp_path, capsys):
    scene = ssao_ref.builtin_scene("corner")
    cam = scene.camera.resized(W, H)
    mesh_path = tmp_path / "corner.ply"
    scene.mesh.export(mesh_path)
    (tmp_path / "view.json").write_text(json.dumps({"world_from_eye": cam.world_from_eye.tolist()}))
    camfile = _camera_file(tmp_path, scene)
    out = tmp_path / "out"
    assert main(["reference", "--depth", str(rendered / "result.npz"), "--camera", str(camfile),
                 "--mesh", str(mesh_path), "--view", str(tmp_path / "view.json"),
                 "--params", str(_ref_params(tmp_path)), "--effects", "reference", "--out", str(out)]) == 0
    assert "traced the mesh" in capsys.readouterr().out
    report = json.loads((out / "report.json").read_text())
    assert report["reference_target"] == "mesh"
    # the table's keys over HBAO's matching estimand (no method asked for: HBAO's defaults)
    used = next(s["params"] for s in report["stages"] if s["name"] == "reference")
    assert (used["samples"], used["radius"], used["weighting"], used["falloff"]) == (
        32, 0.5, "uniform", "quadratic")
    # the same estimand through the render graph (rasterized G-buffer, face normals)
    direct = ssao_ref.render(scene.with_size(W, H), effects={"reference": {
        "samples": 32, "radius": 0.5, "target": "mesh", "weighting": "uniform",
        "falloff": "quadratic"}})
    with np.load(out / "result.npz") as npz:
        ref, se, normal = npz["reference_occlusion"], npz["reference_stderr"], npz["normal"][0]
    # same points and seed; where the normals from depth derivatives equal the face normals
    # (everywhere but the pixels on a crease, where a one-sided difference spans two faces)
    # the rays differ only by float32 rounding, so the two estimates agree within 4 combined
    # standard errors almost everywhere (stderr from 4 replicates has heavy tails: 2 %)
    same = np.linalg.norm(np.nan_to_num(normal - direct["normal"][0]), axis=-1) < 1e-4
    assert same.sum() > 0.8 * same.size
    c = ssao_ref.compare(ref, direct["reference_occlusion"], candidate_is="occlusion",
                         depth=np.where(same, direct["depth"][0], np.inf),
                         reference_stderr=np.hypot(se, direct["reference_stderr"]) * 4 / 3)
    assert c.beyond_3se < 0.02
    assert abs(c.bias) < 0.005


def test_a_depth_buffer_off_the_mesh_is_named_by_reference_and_compare(rendered, tmp_path, capsys):
    # the view pose 0.3 units behind the renderer's: no pixel's depth lies on the mesh
    scene = ssao_ref.builtin_scene("corner")
    cam = scene.camera.resized(W, H)
    mesh_path = tmp_path / "corner.ply"
    scene.mesh.export(mesh_path)
    pose = cam.world_from_eye.copy()
    pose[:3, 3] += 0.3 * pose[:3, 2]  # along the eye's +z: away from what it looks at
    (tmp_path / "view.json").write_text(json.dumps({"world_from_eye": pose.tolist()}))
    out = tmp_path / "out"
    assert main(["reference", "--depth", str(rendered / "result.npz"), "--camera",
                 str(_camera_file(tmp_path, scene)), "--mesh", str(mesh_path), "--view",
                 str(tmp_path / "view.json"), "--params", str(_ref_params(tmp_path)),
                 "--effects", "reference", "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "With most of the buffer off the mesh" in err and "the view pose (--view)" in err
    with np.load(out / "result.npz") as npz:
        covered = int(np.isfinite(npz["depth"]).sum())
        cand = 1.0 - npz["reference_occlusion"]
        assert int(npz["reference_mismatch"].sum()) == covered
    np.save(tmp_path / "cand.npy", cand)
    assert main(["compare", str(tmp_path / "cand.npy"), "--reference", str(out)]) == 2
    _one_error_line(capsys, f"all {covered} covered pixel(s) are left out")
    # most but not all left out: the figures come with a warning over how few pixels they are
    with np.load(out / "result.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    keep = np.flatnonzero(arrays["reference_mismatch"].ravel())[:100]
    arrays["reference_mismatch"].ravel()[keep] = False
    np.savez(tmp_path / "most.npz", **arrays)
    assert main(["compare", str(tmp_path / "cand.npy"), "--reference",
                 str(tmp_path / "most.npz")]) == 0
    assert (f"{covered - 100} of {covered} covered pixel(s) are left out" in capsys.readouterr().err)


def test_a_partial_reference_table_keeps_the_matching_estimand(rendered, tmp_path):
    # bent_normal = true alone (what compare --key reference_bent_normal asks for) adds the
    # bent normal to the estimand of the method checked, GTAO's here: cosine, its radius, no
    # falloff; a key the table gives wins
    from ssao_ref.cli import run_on_gbuffer

    scene = ssao_ref.builtin_scene("corner")
    gb = ssao_ref.rasterize(scene.mesh, scene.camera.resized(24, 18))
    tables = {"gtao": {"radius": 0.3}, "reference": {"bent_normal": True, "samples": 8}}
    r = run_on_gbuffer(gb, ["gtao", "compare"], tables)
    used = next(run.params for run in r.report if run.name == "reference")
    expected = ssao_ref.matching_reference(ssao_ref.GTAOParams(radius=0.3), samples=8,
                                           bent_normal=True)
    assert {k: used[k] for k in ("radius", "weighting", "falloff", "bent_normal", "samples")} == {
        "radius": 0.3, "weighting": expected.weighting, "falloff": expected.falloff,
        "bent_normal": True, "samples": 8}
    assert "reference_bent_normal" in r.arrays
    tables["reference"]["falloff"] = "quadratic"
    r = run_on_gbuffer(gb, ["gtao", "compare"], tables)
    assert next(run.params for run in r.report if run.name == "reference")["falloff"] == "quadratic"


def _ref_params(tmp_path):
    p = tmp_path / "ref.toml"
    p.write_text("[effects.reference]\nsamples = 32\nradius = 0.5\n")
    return p


def test_reference_with_given_normals_uses_them(rendered, tmp_path):
    scene = ssao_ref.builtin_scene("corner")
    camfile = _camera_file(tmp_path, scene)
    with np.load(rendered / "result.npz") as npz:
        normal = npz["normal"][0]
    np.save(tmp_path / "n.npy", np.nan_to_num(-normal))  # facing away: turned to the camera
    out = tmp_path / "out"
    assert main(["reference", "--depth", str(rendered / "result.exr"), "--camera", str(camfile),
                 "--normals", str(tmp_path / "n.npy"), "--effects", "hbao", "--out", str(out),
                 "--quiet"]) == 0
    with np.load(out / "result.npz") as npz:
        got = npz["normal"][0]
    covered = np.isfinite(normal[..., 0])
    np.testing.assert_allclose(got[covered], normal[covered], atol=1e-6)


@pytest.mark.parametrize(
    "make, args, match",
    [
        (lambda d: np.save(d / "c.npy", np.zeros((5, 5))), ["compare", "{d}/c.npy"], "has shape (5, 5)"),
        (lambda d: np.save(d / "c.npy", _with_nan()), ["compare", "{d}/c.npy"],
         "3 non-finite value(s) on covered pixels (NaN: 3); the first is NaN at [y=2, x=7]"),
        (lambda d: (d / "c.png").write_bytes(b"junk"), ["compare", "{d}/c.png"], "not a PNG file"),
        (lambda d: np.save(d / "c.npy", np.zeros((H, W))), ["compare", "{d}/c.npy", "--tolerance", "abc"],
         "--tolerance must be a number"),
        (lambda d: np.save(d / "c.npy", np.zeros((H, W))), ["compare", "{d}/c.npy", "--key", "nope"],
         "has no array 'nope'"),
        (lambda d: np.save(d / "c.npy", np.zeros((H, W))), ["compare", "{d}/c.npy", "--key", "depth"],
         "--key 'depth' is not an occlusion (an AO image is compared with an occlusion: "
         "blurred_occlusion, hbao_occlusion, reference_occlusion"),
        (lambda d: np.save(d / "c.npy", np.zeros((H, W))), ["compare", "{d}/c.npy", "--candidate-is", "ao"],
         "--candidate-is"),
    ],
)
def test_compare_bad_input_exits_2_with_one_line_and_writes_nothing(reference_dir, tmp_path, capsys, make, args, match):
    make(tmp_path)
    argv = [a.format(d=tmp_path) for a in args] + ["--reference", str(reference_dir), "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    _one_error_line(capsys, match)
    assert not (tmp_path / "o").exists()


def _with_nan():
    a = np.zeros((H, W))
    a[2, 7] = a[3, 1] = a[30, 40] = np.nan
    return a


@pytest.mark.parametrize(
    "camera, extra, match",
    [
        ("width = 48\n", [], "camera.height is missing"),
        ("width = 48\nheight = 36\nfov = 60\n", [], "camera.fov: unknown key"),
        ("width = 48\nheight = [36\n", [], "is not valid TOML"),
        ("width = 48\nheight = 36\nprojection = [[1.299, 0, 0.1, 0], [0, 1.732, 0, 0], [0, 0, -1.002, -0.2], [0, 0, -1, 0]]\n",
         [], "P[0][2] = 0.1"),
        ("width = 48\nheight = 36\nprojection = [[1.0, 0, 0, 0], [0, 1.732, 0, 0], [0, 0, -1.002, -0.2], [0, 0, -1, 0]]\n",
         [], "square pixels needs width / height = 1.33333"),
        ("width = 48\nheight = 36\n", ["--kind", "linearr"], "--kind must be one of"),
        ("width = 48\nheight = 36\n", ["--effects", "dual_resolution"], "cannot run on a depth buffer"),
        ("width = 48\nheight = 36\n", ["--effects", "gtoa"], "'gtoa' names no effect (did you mean 'gtao'?)"),
        ("width = 48\nheight = 36\n[effects.hboa]\nradius = 0.5\n", [],
         "the table [effects.hboa] names no effect (did you mean 'hbao'?)"),
        ("width = 48\nheight = 36\n", ["--mesh", "m.obj"], "--mesh and --view go together"),
        ("width = 40\nheight = 36\n", [], "the camera file says 40x36"),
        ("width = 48\nheight = 36\n", ["--kind", "window"], "depth of kind 'window' must be in [0, 1]"),
    ],
)
def test_reference_bad_input_exits_2_with_one_line_and_writes_nothing(rendered, tmp_path, capsys, camera, extra, match):
    (tmp_path / "cam.toml").write_text(camera)
    argv = ["reference", "--depth", str(rendered / "result.exr"), "--camera", str(tmp_path / "cam.toml"),
            "--out", str(tmp_path / "o"), *extra]
    assert main(argv) == 2
    _one_error_line(capsys, match)
    assert not (tmp_path / "o").exists()


def test_reference_target_mesh_without_a_mesh_is_refused(rendered, tmp_path, capsys):
    (tmp_path / "cam.toml").write_text(f"width = {W}\nheight = {H}\n")
    (tmp_path / "p.toml").write_text("[effects.reference]\ntarget = 'mesh'\n")
    assert main(["reference", "--depth", str(rendered / "result.exr"), "--camera", str(tmp_path / "cam.toml"),
                 "--params", str(tmp_path / "p.toml"), "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, "needs the mesh: give --mesh and --view")


def test_reference_reads_effect_tables_beside_the_camera_and_params_replace_them(rendered, tmp_path):
    (tmp_path / "cam.toml").write_text(
        f"[camera]\nwidth = {W}\nheight = {H}\nnear = 0.05\nfar = 50.0\n"
        "[effects.hbao]\nradius = 0.2\nsteps = 2\n[effects.blur]\nradius = 2\n")
    (tmp_path / "p.toml").write_text("[effects.hbao]\nradius = 0.25\n")
    out = tmp_path / "out"
    assert main(["reference", "--depth", str(rendered / "result.exr"), "--camera", str(tmp_path / "cam.toml"),
                 "--params", str(tmp_path / "p.toml"), "--effects", "blur", "--out", str(out), "--quiet"]) == 0
    stages = {s["name"]: s["params"] for s in json.loads((out / "report.json").read_text())["stages"]}
    assert stages["hbao"]["radius"] == 0.25 and stages["hbao"]["steps"] == 8  # replaced whole
    assert stages["blur"]["radius"] == 2 and "reference" not in stages


def test_compare_an_exr_candidate_by_channel(reference_dir, tmp_path):
    from ssao_ref.oracle.buffers import write_exr

    with np.load(reference_dir / "result.npz") as npz:
        ref = npz["reference_occlusion"]
    write_exr(tmp_path / "c.exr", {"ao": ref, "depth": np.ones_like(ref)})
    out = tmp_path / "o"
    assert main(["compare", str(tmp_path / "c.exr"), "--candidate-key", "ao", "--candidate-is", "occlusion",
                 "--reference", str(reference_dir), "--out", str(out), "--quiet", "--tolerance", "1e-7"]) == 0
    # EXR holds float32: the float64 reference comes back to within half an ulp (3e-8 at 1)
    assert json.loads((out / "comparison.json").read_text())["max_abs"] <= 2.0**-25


@pytest.mark.parametrize(
    "name, content, match",
    [
        ("d.exr", b"junk", "not an OpenEXR file"),
        ("d.pfm", b"Pf\n48 36\n-1.0\n", "truncated"),
        ("d.npz", b"junk", "cannot read"),
    ],
)
def test_reference_bad_depth_file_exits_2_with_one_line(tmp_path, capsys, name, content, match):
    (tmp_path / name).write_bytes(content)
    (tmp_path / "cam.toml").write_text(f"width = {W}\nheight = {H}\n")
    assert main(["reference", "--depth", str(tmp_path / name), "--camera", str(tmp_path / "cam.toml"),
                 "--out", str(tmp_path / "o")]) == 2
    _one_error_line(capsys, match)
    assert not (tmp_path / "o").exists()


def test_compare_key_hbao_spread_needs_the_spread_and_refuses_a_tolerance(reference_dir, tmp_path, capsys):
    cand = tmp_path / "c.npy"
    with np.load(reference_dir / "result.npz") as npz:
        np.save(cand, 1.0 - npz["hbao_occlusion"])
    assert main(["compare", str(cand), "--reference", str(reference_dir), "--key", "hbao_spread"]) == 2
    _one_error_line(capsys, "run reference (or render) with the hbao_spread effect")
    assert main(["compare", str(cand), "--reference", str(reference_dir), "--key", "hbao_spread",
                 "--tolerance", "0.1"]) == 2
    _one_error_line(capsys, "--tolerance does not apply to --key hbao_spread")


def test_render_and_compare_key_hbao_spread_end_to_end(tmp_path, capsys):
    """The spread saved by render judges ssao-ref's own HBAO with another seed (consistent,
    exit 0, verdict.json) and with half the radius (not, exit 1, one line on stderr)."""
    out = tmp_path / "r"
    assert main(["render", "corner", "--size", f"{W}x{H}", "--effects", "hbao_spread",
                 "--out", str(out), "--quiet"]) == 0
    gb = ssao_ref.rasterize(ssao_ref.builtin_scene("corner").mesh,
                            ssao_ref.builtin_scene("corner").camera.resized(W, H))
    np.save(tmp_path / "good.npy", ssao_ref.hbao(gb, seed=100))
    np.save(tmp_path / "bad.npy", ssao_ref.hbao(gb, seed=100, radius=0.25))
    capsys.readouterr()
    args = ["--reference", str(out), "--key", "hbao_spread", "--candidate-is", "occlusion"]
    assert main(["compare", str(tmp_path / "good.npy"), *args, "--out", str(tmp_path / "v")]) == 0
    assert "consistent with HBAO" in capsys.readouterr().out
    verdict = json.loads((tmp_path / "v" / "verdict.json").read_text())
    assert verdict["consistent"] is True and verdict["seeds"] == 8
    assert main(["compare", str(tmp_path / "bad.npy"), *args]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssao-ref: NOT consistent with HBAO")


@pytest.mark.parametrize("method", ["gtao", "hbao_plus"])
def test_reference_on_a_depth_buffer_then_the_same_method_verdict_of_gtao_and_hbao_plus(
        rendered, tmp_path, capsys, method):
    """A depth buffer from a file through the method's effect, its limit and its spread;
    compare --key METHOD_spread then passes the method at another seed (exit 0) and fails it
    at a smaller radius (exit 1, one line naming the method)."""
    scene = ssao_ref.builtin_scene("corner")
    with np.load(rendered / "result.npz") as npz:
        depth = npz["depth"][0]
    np.save(tmp_path / "depth.npy", depth)
    cam = _camera_file(tmp_path, scene)
    ref = tmp_path / "ref"
    effects = f"reference,{method},{method}_limit,{method}_spread,compare"
    assert main(["reference", "--depth", str(tmp_path / "depth.npy"), "--camera", str(cam),
                 "--effects", effects, "--out", str(ref), "--quiet"]) == 0
    with np.load(ref / "result.npz") as npz:
        names = set(npz.files)
        assert {f"{method}_occlusion", f"{method}_limit_occlusion", f"{method}_spread_samples"} <= names
        occ = npz[f"{method}_occlusion"]
    report = json.loads((ref / "report.json").read_text())
    stages = {s["name"]: s for s in report["stages"]}
    assert stages[f"{method}_limit"]["details"]["method"] == method
    # without a table of its own, the reference is the method's estimand
    assert stages["reference"]["params"]["weighting"] == "cosine"
    assert method in stages["compare"]["details"]
    # the file's G-buffer is what the effect ran on: the kernel on it is the same image
    gb = ssao_ref.gbuffer_from_depth(depth, ssao_ref.read_camera(cam))
    kernel = getattr(ssao_ref, method)
    mine = kernel(gb)
    mine = mine.occlusion if method == "gtao" else mine
    np.testing.assert_array_equal(occ, mine)
    good = kernel(gb, seed=100)
    bad = kernel(gb, seed=100, radius=0.25)
    np.save(tmp_path / "good.npy", good.occlusion if method == "gtao" else good)
    np.save(tmp_path / "bad.npy", bad.occlusion if method == "gtao" else bad)
    capsys.readouterr()
    args = ["--reference", str(ref), "--key", f"{method}_spread", "--candidate-is", "occlusion"]
    title = {"gtao": "GTAO", "hbao_plus": "HBAO+ N.V"}[method]
    assert main(["compare", str(tmp_path / "good.npy"), *args]) == 0
    assert f"consistent with {title}" in capsys.readouterr().out
    assert main(["compare", str(tmp_path / "bad.npy"), *args]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ssao-ref: NOT consistent with {title}"), err


def test_reference_with_bent_normals_then_compare_a_bent_normal_image_in_degrees(rendered, tmp_path, capsys):
    """[effects.reference] bent_normal = true exports the bent normal and its error bar; the
    compare stage judges GTAO's in degrees; compare --key reference_bent_normal judges an
    image: the reference's own passes any tolerance, a 10-degree turn of it is 10 degrees."""
    scene = ssao_ref.builtin_scene("corner")
    with np.load(rendered / "result.npz") as npz:
        depth = npz["depth"][0]
    np.save(tmp_path / "depth.npy", depth)
    cam = _camera_file(tmp_path, scene)
    params = tmp_path / "p.toml"
    params.write_text("[effects.gtao]\nradius = 0.5\n[effects.reference]\nsamples = 32\n"
                      "radius = 0.5\nweighting = 'cosine'\nbent_normal = true\n")
    ref = tmp_path / "ref"
    assert main(["reference", "--depth", str(tmp_path / "depth.npy"), "--camera", str(cam),
                 "--params", str(params), "--effects", "gtao,compare", "--out", str(ref),
                 "--quiet"]) == 0
    with np.load(ref / "result.npz") as npz:
        bent = npz["reference_bent_normal"]
        assert npz["reference_bent_normal_stderr_deg"].shape == bent.shape[:2]
    report = json.loads((ref / "report.json").read_text())
    figures = next(s for s in report["stages"] if s["name"] == "compare")["details"]
    assert figures["gtao_bent_normal"]["pixels"] > 0
    assert 0 < figures["gtao_bent_normal"]["median_deg"] < 90
    # a known turn: every vector rotated by 10 degrees about the eye's z axis
    c, s = np.cos(np.radians(10.0)), np.sin(np.radians(10.0))
    turned = bent @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    turned[np.linalg.norm(bent, axis=-1) == 0] = 0.0
    np.save(tmp_path / "same.npy", bent)
    np.save(tmp_path / "turned.npy", turned)
    args = ["--reference", str(ref), "--key", "reference_bent_normal"]
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "same.npy"), *args, "--tolerance", "0"]) == 0
    assert main(["compare", str(tmp_path / "turned.npy"), *args, "--out", str(tmp_path / "c")]) == 0
    data = json.loads((tmp_path / "c" / "comparison.json").read_text())
    # the angle between b and its turn about z is 10 deg only for b in the x-y plane: at most
    # 10, and exactly acos(1 - (1 - cos 10)(1 - b_z^2)) per pixel
    covered = np.linalg.norm(bent, axis=-1) > 0
    bz = bent[..., 2][covered]
    expected = np.degrees(np.arccos(1.0 - (1.0 - c) * (1.0 - bz * bz)))
    assert data["pixels"] == covered.sum()
    assert data["median_deg"] == pytest.approx(float(np.median(expected)), abs=1e-4)
    assert 0 < data["median_deg"] <= 10.0 + 1e-6
    assert main(["compare", str(tmp_path / "turned.npy"), *args, "--tolerance", "0.5"]) == 1
    assert "RMS angle" in capsys.readouterr().err


def test_bent_normal_conventions_on_the_opengl_example(tmp_path):
    # BENT_CONVENTIONS' figures: GTAO 4 x 8 on the OpenGL example against the reference's bent
    # normal at 64 rays: as given the other conventions are 13-32x worse (checked against 5x:
    # the figures move with the reference's noise), each slip is named and its fix is at
    # 0.03-0.08x (checked against 0.1, far below FLIP_RATIO)
    import warnings
    from pathlib import Path

    from ssao_ref.oracle.metrics import CandidateWarning, compare_bent_normals

    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    (tmp_path / "p.toml").write_text("[effects.gtao]\nradius = 0.5\nslices = 4\nsteps = 8\n"
                                     "seed = 11\n\n[effects.reference]\nbent_normal = true\n"
                                     "samples = 64\n")
    assert main(["reference", "--depth", f"{ex}/depth.pfm", "--kind", "window", "--normals",
                 f"{ex}/normals.pfm", "--camera", f"{ex}/camera.toml", "--mesh",
                 f"{ex}/mesh.ply", "--view", f"{ex}/view.toml", "--params",
                 str(tmp_path / "p.toml"), "--effects", "reference,gtao", "--quiet",
                 "--out", str(tmp_path / "ref")]) == 0
    with np.load(tmp_path / "ref" / "result.npz") as npz:
        ref, cand, depth = npz["reference_bent_normal"], npz["gtao_bent_normal"], npz["depth"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CandidateWarning)  # zero vectors (fully occluded)
        given = compare_bent_normals(cand, ref, depth=depth)
    assert given.convention == "given" and given.rms_deg < 10.0
    assert min(given.convention_rms_ratio.values()) > 5.0
    slips = {"-z": cand * [1, 1, -1], "-y": cand * [1, -1, 1], "-y-z": cand * [1, -1, -1],
             "negated": -cand, "flipud": np.flipud(cand), "fliplr": np.fliplr(cand)}
    for name, slipped in slips.items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            c = compare_bent_normals(slipped, ref, depth=depth)
        assert c.convention == name, (name, c.convention_rms_ratio)
        assert c.convention_rms_ratio[name] < 0.1
        assert any("clearly better" in str(w.message) for w in caught)
    # compare --key reference_bent_normal bands as the occlusion's compare does, with the view
    # vectors (without them the grazing band held 10 pixels here, with them 271)
    np.save(tmp_path / "gtao_bent.npy", cand)
    assert main(["compare", str(tmp_path / "gtao_bent.npy"), "--reference", str(tmp_path / "ref"),
                 "--key", "reference_bent_normal", "--out", str(tmp_path / "c"), "--quiet"]) == 0
    bands = json.loads((tmp_path / "c" / "comparison.json").read_text())["bands"]
    with np.load(tmp_path / "ref" / "result.npz") as npz, warnings.catch_warnings():
        warnings.simplefilter("ignore", CandidateWarning)
        kw = dict(stderr_deg=npz["reference_bent_normal_stderr_deg"], depth=depth,
                  normal=npz["normal"])
        with_view = compare_bent_normals(cand, ref, position=npz["position"], **kw)
        without = compare_bent_normals(cand, ref, **kw)
    assert bands["grazing"]["pixels"] == with_view.bands["grazing"].pixels
    assert with_view.bands["grazing"].pixels > 2 * without.bands["grazing"].pixels


def test_given_normals_slips_on_the_opengl_example_are_named(tmp_path, capsys):
    # NORMAL_OFF_DEG's figures: the example's normals differ from its depth's own by a median
    # of 0.03 deg; each slip made on purpose is 28-90 deg off as given and named with its fix
    # (the fix at the given normals' 0.03 deg), and a field of other normals is called off
    import warnings
    from pathlib import Path

    from ssao_ref import gbuffer_from_depth, read_camera, read_depth, read_normals
    from ssao_ref.oracle.metrics import NORMAL_OFF_DEG, NormalsWarning, normals_check

    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    cam = read_camera(ex / "camera.toml", view=ex / "view.toml")
    gb = gbuffer_from_depth(read_depth(ex / "depth.pfm"), cam, kind="window")
    n = read_normals(ex / "normals.pfm")
    covered = np.isfinite(gb.depth[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", NormalsWarning)
        convention, medians = normals_check(n, gb.normal[0], covered,
                                            eye_from_world=cam.eye_from_world)
    assert convention == "given" and medians["given"] < 0.1 * NORMAL_OFF_DEG
    rot = cam.eye_from_world[:3, :3]
    slips = {"encoded": 0.5 * n + 0.5, "-z": n * [1, 1, -1], "-y": n * [1, -1, 1],
             "-y-z": n * [1, -1, -1], "world": n @ rot, "flipud": np.flipud(n)}
    for name, slipped in slips.items():
        if name == "world" and np.allclose(rot, np.eye(3)):
            continue  # (the example's pose turns: world and eye axes differ)
        with pytest.warns(NormalsWarning, match="differ from the depth buffer's own") as caught:
            c, m = normals_check(np.where(covered[..., None], slipped, np.nan), gb.normal[0],
                                 covered, eye_from_world=cam.eye_from_world)
        assert c == name, (name, m)
        assert m["given"] > NORMAL_OFF_DEG and m[name] < 0.1 * NORMAL_OFF_DEG
        assert len(caught) == 1
    other = np.random.default_rng(0).normal(size=n.shape)
    with pytest.warns(NormalsWarning, match="are they this depth buffer's eye-space normals"):
        assert normals_check(other, gb.normal[0], covered)[0] == "given"
    # through the command line: the warning names the fix; a normals file upside down against
    # the depth (empty pixels where the depth is covered) is refused with the flip named
    np.save(tmp_path / "enc.npy", 0.5 * n + 0.5)
    np.save(tmp_path / "ud.npy", np.flipud(n))
    base = ["reference", "--depth", f"{ex}/depth.pfm", "--kind", "window", "--camera",
            f"{ex}/camera.toml", "--effects", "hbao", "--quiet"]
    assert main(base + ["--normals", str(tmp_path / "enc.npy"), "--out", str(tmp_path / "a")]) == 0
    assert "decode them with 2 v - 1" in capsys.readouterr().err
    assert main(base + ["--normals", str(tmp_path / "ud.npy"), "--out", str(tmp_path / "b")]) == 2
    _one_error_line(capsys, "upside down they line up with the depth's covered pixels")
    # one stray zero normal is named where it is, with no story about misread empty pixels
    one = n.copy()
    y, x = np.argwhere(covered)[1000]
    one[y, x] = 0.0
    np.save(tmp_path / "one.npy", one)
    assert main(base + ["--normals", str(tmp_path / "one.npy"), "--out", str(tmp_path / "c")]) == 2
    line = _one_error_line(capsys, f"1 covered pixel(s) have a zero or non-finite normal; the "
                                   f"first at [y={y}, x={x}]")
    assert "line up" not in line


def test_an_output_folder_written_again_holds_only_the_new_runs_files(tmp_path, capsys):
    out = tmp_path / "out"
    size = ["--size", f"{W}x{H}", "--quiet"]
    assert main(["render", "corner", *size, "--effects", "hbao,reference", "--out", str(out)]) == 0
    assert (out / "hbao_occlusion.png").is_file() and (out / "reference_occlusion.png").is_file()
    (out / "notes.txt").write_text("the user's own file\n")
    # the same folder again with fewer effects: the pictures of the effects it no longer has go
    assert main(["render", "corner", *size, "--effects", "hbao", "--out", str(out)]) == 0
    assert (out / "hbao_occlusion.png").is_file()
    assert not (out / "reference_occlusion.png").exists()
    # a comparison into the same folder leaves the result; a verdict after it replaces the
    # comparison's files, not the result's nor the user's
    with np.load(out / "result.npz") as npz:
        np.save(tmp_path / "cand.npy", 1.0 - npz["hbao_occlusion"])
    assert main(["render", "corner", *size, "--effects", "reference,hbao_spread", "--out",
                 str(tmp_path / "ref")]) == 0
    assert main(["compare", str(tmp_path / "cand.npy"), "--reference", str(tmp_path / "ref"),
                 "--out", str(out), "--quiet"]) == 0
    assert (out / "comparison.json").is_file() and (out / "error_map.png").is_file()
    main(["compare", str(tmp_path / "cand.npy"), "--reference", str(tmp_path / "ref"),
          "--key", "hbao_spread", "--out", str(out), "--quiet"])
    assert (out / "verdict.json").is_file()
    assert not (out / "comparison.json").exists() and not (out / "error_map.png").exists()
    assert (out / "result.npz").is_file() and (out / "hbao_occlusion.png").is_file()
    assert (out / "notes.txt").read_text() == "the user's own file\n"


def test_exact_normals_beside_a_coarse_depth_buffer_are_not_called_off(tmp_path, capsys):
    # a D16 depth at 640x480 turns its own normals by tens of degrees (median 8.7 deg against
    # the exact ones on default, above NORMAL_OFF_DEG): where the depth's storage bound
    # (normal_error_bound_deg) is that coarse the given normals are not judged by it; the
    # 24-bit buffer of the same view keeps every pixel and judges
    from ssao_ref.oracle.buffers import write_image
    from ssao_ref.oracle.metrics import NORMAL_BOUND_DEG
    from ssao_ref.raster.depth import normal_error_bound_deg
    from ssao_ref.testing.gpu_depth import gpu_depth

    scene = ssao_ref.builtin_scene("default")
    cam = scene.camera.resized(640, 480)
    exact = ssao_ref.rasterize(scene.mesh, cam).normal[0]
    camfile = tmp_path / "camera.toml"
    camfile.write_text(f"width = 640\nheight = 480\nfov_y_deg = {cam.fov_y_deg}\n"
                       f"near = {cam.near}\nfar = {cam.far}\n")
    write_image(tmp_path / "d16.png", gpu_depth(scene.mesh, cam, "unorm16").depth, bits=16)
    np.save(tmp_path / "n.npy", exact)
    np.save(tmp_path / "enc.npy", 0.5 * exact + 0.5)
    base = ["reference", "--depth", str(tmp_path / "d16.png"), "--kind", "window", "--camera",
            str(camfile), "--effects", "hbao", "--quiet"]
    assert main(base + ["--normals", str(tmp_path / "n.npy"), "--out", str(tmp_path / "a")]) == 0
    assert "differ from the depth buffer's own" not in capsys.readouterr().err
    d16 = ssao_ref.gbuffer_from_depth(ssao_ref.read_depth(tmp_path / "d16.png"), cam,
                                      kind="window", depth_bits=16)
    assert not (normal_error_bound_deg(d16) < NORMAL_BOUND_DEG).any()  # nothing to judge by
    d24 = gpu_depth(scene.mesh, cam, "unorm24")
    g24 = ssao_ref.gbuffer_from_depth(d24.depth, cam, kind="window", depth_bits=24)
    covered = np.isfinite(g24.depth[0])
    assert (normal_error_bound_deg(g24) < NORMAL_BOUND_DEG)[covered].all()
    np.save(tmp_path / "d24.npy", d24.depth)
    base24 = ["reference", "--depth", str(tmp_path / "d24.npy"), "--kind", "window",
              "--depth-bits", "24", "--camera", str(camfile), "--effects", "hbao", "--quiet"]
    assert main(base24 + ["--normals", str(tmp_path / "enc.npy"), "--out", str(tmp_path / "b")]) == 0
    assert "decode them with 2 v - 1" in capsys.readouterr().err
