"""``ssao_ref.explain`` and ``ssao-ref explain``: one pixel through the specifications.

That the specifications equal the fast kernels at every pixel is proven in ``tests/spec``;
here: the explanation carries the specification's own value and the fast kernel's value at
that pixel as the full image has it, and its table, JSON, figure and command line.
"""

import json
from pathlib import Path

import numpy as np
import pytest

import ssao_ref
from ssao_ref import builtin_scene, explain, hbao, rasterize, reference_ao
from ssao_ref.cli import main
from ssao_ref.spec.hbao import hbao_pixel

W, H = 48, 36


@pytest.fixture(scope="module")
def scene():
    sc = builtin_scene("default")
    cam = sc.camera.resized(W, H)
    return sc, rasterize(sc.mesh, cam)


def test_explain_carries_the_spec_and_the_fast_kernel_at_the_pixel(scene):
    sc, gb = scene
    params = {"radius": 0.5, "angle_bias_deg": 10.0}
    full = hbao(gb, **params)
    for x, y in ((10, 30), (24, 20), (40, 8)):
        e = explain(gb, x=x, y=y, hbao_params=params)
        assert e.hbao.value == hbao_pixel(gb, y, x, **params)
        assert e.hbao_fast == float(full[y, x])  # one pixel computed alone is the full image's
        # the equality tests' tolerance is per pixel and derived (tests/spec); at these
        # pixels the two are within float32 rounding of a few operations
        assert abs(e.hbao.value - e.hbao_fast) < 1e-5


def test_explain_reference_is_the_spec_and_embree_at_the_pixel(scene):
    sc, gb = scene
    rp = {"samples": 32, "radius": 0.5, "weighting": "uniform", "falloff": "quadratic"}
    e = explain(gb, x=24, y=30, effects=("reference",), mesh=sc.mesh, reference_params=rp)
    ref = reference_ao(sc.mesh, gb, **rp)
    est, se = e.reference_fast
    assert est == float(ref.occlusion[30, 24]) and se == float(ref.stderr[30, 24])
    # tests/spec/test_reference_spec.py: Embree and trimesh agree ray by ray here
    assert e.reference.estimate == pytest.approx(est, abs=1e-6)
    d = e.reference.to_dict()
    assert len(d["rays"]) == 32
    assert sum(r["weight"] for r in d["rays"]) / 32 == pytest.approx(e.reference.estimate, abs=1e-12)


def test_table_json_and_figure(scene):
    pytest.importorskip("matplotlib")
    sc, gb = scene
    e = explain(gb, x=24, y=20)
    text = e.table()
    assert text.startswith("pixel x=24, y=20")
    assert text.count("direction ") == 8 and "WAO" in text
    d = json.loads(json.dumps(e.to_dict(), allow_nan=False))
    spec = d["hbao"]["spec"]
    assert len(spec["directions"]) == 8 and len(spec["directions"][0]["samples"]) == 8
    assert spec["value"] == e.hbao.value
    fig = e.figure()
    assert len([ax for ax in fig.axes if ax.get_visible() and ax.has_data()]) == 8


def test_explain_refuses_bad_input(scene):
    sc, gb = scene
    with pytest.raises(ValueError, match="x must be"):
        explain(gb, x=W, y=0)
    with pytest.raises(ValueError, match="effects must name"):
        explain(gb, x=0, y=0, effects=("ssao",))
    with pytest.raises(ValueError, match="needs the mesh"):
        explain(gb, x=0, y=0, effects=("reference",))
    with pytest.raises(ValueError, match="the G-buffer has 1"):
        explain(gb, x=0, y=0, effects=("multilayer",), hbao_params={"sample_layers": 2})


def test_explain_multilayer_is_the_brute_force_and_the_fast_kernel_at_the_pixel():
    sc = builtin_scene("sphere-on-plane")
    gb = rasterize(sc.mesh, sc.camera.resized(W, H), layers=3)
    params = {"steps": 4, "directions": 4, "sample_layers": 3}
    full = hbao(gb, **params)
    e = explain(gb, x=24, y=24, effects=("multilayer", "hbao"), hbao_params=params)
    assert e.multilayer_fast == float(full[24, 24])
    # tests/spec/test_multilayer_spec.py: within float32 rounding of a few operations here
    assert abs(e.multilayer.occlusion - e.multilayer_fast) < 1e-5
    assert e.hbao.params["sample_layers"] == 1  # "hbao" is the one-layer kernel
    assert all(len(d.best_layers) == 4 for d in e.multilayer.directions)
    assert "best layers per step" in e.table()
    json.dumps(e.to_dict(), allow_nan=False)


def test_an_empty_pixel_is_explained_as_not_sampled():
    sc = builtin_scene("grazing-floor")
    gb = rasterize(sc.mesh, sc.camera.resized(W, H))
    y, x = np.argwhere(~np.isfinite(gb.depth[0]))[0]
    e = explain(gb, x=int(x), y=int(y))
    assert e.hbao.skipped == "empty" and e.hbao.value == 0.0 == e.hbao_fast
    assert "not sampled: empty" in e.table()


def test_cli_explain_prints_and_writes_the_trace(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["explain", "default", "--size", f"{W}x{H}", "--pixel", "24,20",
                 "--effects", "hbao,reference", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "HBAO (spec)" in text and "reference (spec" in text
    trace = json.loads((out / "trace.json").read_text())
    assert trace["x"] == 24 and trace["y"] == 20 and "reference" in trace
    assert (out / "explain.png").is_file()
    # the same pixel from the scene file's settings through the Python API
    sc = builtin_scene("default").with_size(W, H)
    hp = dict(sc.effects.get("hbao") or {})
    e = ssao_ref.explain(rasterize(sc.mesh, sc.camera), x=24, y=20, hbao_params=hp)
    assert trace["hbao"]["spec"]["value"] == e.hbao.value


def test_cli_explain_on_a_depth_buffer_and_its_errors(tmp_path, capsys):
    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    args = ["explain", "--depth", f"{ex}/depth.pfm", "--kind", "window", "--camera",
            f"{ex}/camera.toml", "--normals", f"{ex}/normals.pfm", "--params", f"{ex}/params.toml"]
    assert main(args + ["--pixel", "160,200", "--quiet"]) == 0
    assert main(args + ["--pixel", "320,10"]) == 2
    assert "outside the 320x240 image" in capsys.readouterr().err
    assert main(args + ["--pixel", "1;2"]) == 2
    assert "--pixel must look like X,Y" in capsys.readouterr().err
    assert main(args + ["--pixel", "10,10", "--effects", "reference"]) == 2
    assert "needs the mesh" in capsys.readouterr().err


def test_cli_explain_a_partial_reference_table_keeps_the_matching_estimand(tmp_path, capsys):
    # on a depth buffer from a file, as `reference` does: the table's keys over the estimand
    # of the method explained (HBAO with attenuation: uniform, its radius, quadratic falloff)
    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    (tmp_path / "p.toml").write_text("[effects.hbao]\nradius = 0.4\n\n"
                                     "[effects.reference]\nsamples = 8\n")
    out = tmp_path / "e"
    assert main(["explain", "--depth", f"{ex}/depth.pfm", "--kind", "window", "--camera",
                 f"{ex}/camera.toml", "--normals", f"{ex}/normals.pfm", "--mesh",
                 f"{ex}/mesh.ply", "--view", f"{ex}/view.toml", "--params",
                 str(tmp_path / "p.toml"), "--pixel", "160,200", "--effects", "hbao,reference",
                 "--quiet", "--out", str(out)]) == 0
    used = json.loads((out / "trace.json").read_text())["params"]["reference"]
    assert (used["samples"], used["radius"], used["weighting"], used["falloff"]) == (
        8, 0.4, "uniform", "quadratic")


def test_cli_explain_multilayer_on_a_scene(tmp_path, capsys):
    (tmp_path / "p.toml").write_text("[effects.hbao]\nsteps = 4\ndirections = 4\n")
    assert main(["explain", "sphere-on-plane", "--size", f"{W}x{H}", "--pixel", "24,24",
                 "--effects", "multilayer", "--params", str(tmp_path / "p.toml")]) == 0
    out = capsys.readouterr().out
    # the multilayer effect at its defaults (3 layers, 8 steps: the brute force takes them)
    assert "multi-layer HBAO (spec, brute force" in out and "sample_layers=3 steps=8" in out


@pytest.mark.parametrize("table", [{"layers": 2, "radius": 1.0, "steps": 4},
                                   {"layers": 3, "blur": False, "guard_band": 8}])
def test_explain_multilayer_is_the_multilayer_effect_of_render(tmp_path, table):
    # explain --effects multilayer traces the effect render computes from [effects.multilayer]
    # (its guard band, radius clamp, layers, HBAO settings; its blur's value given): the
    # effect's value at the pixel is render's multilayer_occlusion there
    import ssao_ref

    sc = builtin_scene("default").with_size(80, 60)
    r = ssao_ref.render(sc, effects={"multilayer": table})
    gb = rasterize(sc.mesh, sc.camera)
    for x, y in ((34, 22), (0, 35), (60, 50)):
        e = explain(gb, x=x, y=y, effects=("multilayer",), mesh=sc.mesh, multilayer_params=table)
        assert e.multilayer_effect == float(r["multilayer_occlusion"][y, x])
        assert abs(e.multilayer.occlusion - e.multilayer_fast) < 1e-5
        p = e.params["multilayer"]
        assert p["rasterized_from_mesh"] and p["sample_layers"] == table["layers"]
    lines = ["[effects.multilayer]"] + [f"{k} = {str(v).lower()}" for k, v in table.items()]
    (tmp_path / "p.toml").write_text("\n".join(lines) + "\n")
    assert main(["explain", "default", "--size", "80x60", "--pixel", "34,22", "--effects",
                 "multilayer", "--params", str(tmp_path / "p.toml"), "--quiet", "--out",
                 str(tmp_path / "e")]) == 0
    trace = json.loads((tmp_path / "e" / "trace.json").read_text())
    assert trace["multilayer"]["effect"] == pytest.approx(float(r["multilayer_occlusion"][22, 34]))
    with pytest.raises(ValueError, match="give the mesh"):
        explain(gb, x=3, y=3, effects=("multilayer",), multilayer_params=table)


@pytest.mark.parametrize("separable", [True, False])
def test_explain_blur_is_the_double_sum_and_the_fast_filter_at_the_pixel(scene, separable):
    sc, gb = scene
    bp = {"radius": 2, "sigma_spatial": 1.0, "separable": separable}
    e = explain(gb, x=30, y=28, effects=("blur",), blur_params=bp)
    # tests/spec/test_bilateral_spec.py: a normalised sum of (2r+1)^2 terms in float32, well
    # inside its derived bound (1.5e-5 at radius 7) here
    assert abs(e.blur["value"] - e.blur_fast) < 1e-5
    assert len(e.blur["passes"]) == (2 if separable else 1)
    last = e.blur["passes"][-1]
    assert last["k"] == pytest.approx(sum(t["weight"] for t in last["terms"]), abs=1e-12)
    assert "blur (spec" in e.table()


def test_explain_dual_resolution_follows_the_decision_of_the_fast_kernel(scene):
    sc, gb = scene
    for x, y in ((30, 28), (5, 5), (24, 12)):
        e = explain(gb, x=x, y=y, effects=("dual_resolution",), mesh=sc.mesh)
        d = e.dual_resolution
        assert d["recomputed"] == d["recomputed_fast"]
        assert d["value"] == pytest.approx(e.dual_resolution_fast, abs=1e-6)
        # the specification's own upsample at the pixel (and HBAO's where recomputed), within
        # float32 rounding of the fast kernel's
        assert d["upsampled"] == pytest.approx(d["upsampled_fast"], abs=1e-6)
    with pytest.raises(ValueError, match="needs the mesh"):
        explain(gb, x=0, y=0, effects=("dual_resolution",))


def test_cli_explain_blur_and_dual_resolution(tmp_path, capsys):
    assert main(["explain", "default", "--size", f"{W}x{H}", "--pixel", "30,28",
                 "--effects", "blur,dual_resolution", "--out", str(tmp_path / "e")]) == 0
    out = capsys.readouterr().out
    assert "blur (spec" in out and "dual resolution (spec)" in out
    trace = json.loads((tmp_path / "e" / "trace.json").read_text())
    assert {"blur", "dual_resolution"} <= set(trace)


@pytest.mark.parametrize("variant", ["exact", "xegtao"])
def test_explain_gtao_is_the_spec_and_the_fast_kernel_at_the_pixel(scene, variant):
    from ssao_ref.spec.gtao import gtao_pixel

    _, gb = scene
    params = {"radius": 0.5, "slices": 3, "steps": 5, "variant": variant}
    full = ssao_ref.gtao(gb, **params)
    for x, y in ((10, 30), (24, 20)):
        e = explain(gb, x=x, y=y, effects=("gtao",), gtao_params=params)
        value, bent = gtao_pixel(gb, y, x, **params)
        assert e.gtao.value == value and e.gtao.bent_normal == bent
        occ, fast_bent = e.gtao_fast
        assert occ == float(full.occlusion[y, x])  # one pixel alone is the full image's
        assert fast_bent == tuple(float(c) for c in full.bent_normal[y, x])
        # tests/spec/test_gtao_spec.py proves the two equal to a derived per-pixel bound (median
        # ~1e-5; larger where a float32 sample offset may flip to a neighbouring pixel); here
        # a loose check (1e-3, 100 times that median) that explain's two values are of the
        # same pixel and settings
        assert abs(e.gtao.value - occ) < 1e-3
    d = json.loads(e.to_json())
    assert d["gtao"]["spec"]["params"]["variant"] == variant
    assert len(d["gtao"]["spec"]["slices"]) == 3
    assert d["gtao"]["bent_normal_difference_deg"] < 0.1  # the same pairing, in degrees
    text = e.table()
    assert f"GTAO {variant} (spec)" in text and "slice 2:" in text and "horizons h0=" in text


def test_explain_hbao_plus_is_the_spec_and_the_fast_kernel_at_the_pixel(scene):
    from ssao_ref.spec.hbao_plus import hbao_plus_pixel

    _, gb = scene
    params = {"radius": 0.5, "directions": 4, "steps": 3}
    full = ssao_ref.hbao_plus(gb, **params)
    e = explain(gb, x=24, y=30, effects=("hbao_plus",), hbao_plus_params=params)
    assert e.hbao_plus.value == hbao_plus_pixel(gb, 30, 24, **params)
    assert e.hbao_plus_fast == float(full[30, 24])
    d = json.loads(e.to_json())
    assert len(d["hbao_plus"]["spec"]["directions"]) == 4
    assert "HBAO+ N.V (spec)" in e.table() and "clamp(1 - 2 AO)" in e.table()


def test_cli_explain_gtao_takes_the_scene_tables_and_the_cosine_reference(tmp_path, capsys):
    params = tmp_path / "p.toml"
    params.write_text("[effects.gtao]\nradius = 0.4\nslices = 2\nsteps = 3\n"
                      "[effects.reference]\nsamples = 16\nradius = 0.4\nweighting = 'cosine'\n")
    out = tmp_path / "e"
    assert main(["explain", "default", "--size", f"{W}x{H}", "--pixel", "24,30", "--params",
                 str(params), "--effects", "gtao,hbao_plus,reference", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "GTAO exact (spec)" in text and "HBAO+ N.V (spec)" in text and "reference (spec" in text
    trace = json.loads((out / "trace.json").read_text())
    assert trace["params"]["gtao"]["radius"] == 0.4 and trace["params"]["gtao"]["slices"] == 2
    assert trace["params"]["reference"]["weighting"] == "cosine"


def test_explain_reference_carries_the_bent_normal_of_the_specification(scene):
    from ssao_ref.spec.reference import bent_normal_eye

    sc, gb = scene
    rp = {"samples": 64, "radius": 0.5, "weighting": "cosine"}
    e = explain(gb, x=24, y=30, effects=("reference",), mesh=sc.mesh, reference_params=rp)
    b = np.asarray(e.reference.bent_normal_eye)
    np.testing.assert_array_equal(b, bent_normal_eye(e.reference.rays, gb.camera))
    assert abs(float(b @ b) - 1.0) < 1e-12
    # the fast reference's bent normal at that pixel, from the same rays: the same direction
    fast = reference_ao(sc.mesh, gb, bent_normal=True, **rp)
    assert float(b @ fast.bent_normal[30, 24]) > np.cos(np.radians(1e-3))
    assert "bent normal (eye space)" in e.table()


def test_cli_explain_refuses_options_that_do_not_apply(tmp_path, capsys):
    from pathlib import Path

    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    depth = ["--depth", f"{ex}/depth.pfm", "--kind", "window", "--camera", f"{ex}/camera.toml"]
    assert main(["explain", *depth, "--size", "10x10", "--pixel", "1,1"]) == 2
    assert "--size does not apply with --depth" in capsys.readouterr().err
    assert main(["explain", "corner", "--mesh", f"{ex}/mesh.ply", "--pixel", "1,1"]) == 2
    assert "--mesh and --view go with --depth" in capsys.readouterr().err
    (tmp_path / "p.toml").write_text("[effects.hboa]\nradius = 1.0\n")
    assert main(["explain", "corner", "--params", str(tmp_path / "p.toml"), "--pixel", "1,1"]) == 2
    assert "did you mean 'hbao'" in capsys.readouterr().err
