import json
import os
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from ssao_ref.cli import main


def test_cli_render_default_writes_npz_report_and_previews(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["render", "--out", str(out), "--size", "48x36", "--quiet"]) == 0
    with np.load(out / "result.npz") as npz:
        names = set(npz.files)
        depth = npz["depth"]
    # the default scene calls for the reference, HBAO and the blur
    assert {"depth", "position", "normal", "face", "reference_occlusion", "reference_stderr",
            "hbao_occlusion", "blurred_occlusion"} <= names
    assert depth.shape[1:] == (36, 48)
    for name in ("reference_occlusion", "hbao_occlusion", "blurred_occlusion"):
        assert iio.imread(out / f"{name}.png").shape == (36, 48)
    report = json.loads((out / "report.json").read_text())
    assert [s["name"] for s in report["stages"]][0] == "gbuffer"
    for k in range(depth.shape[0]):
        img = iio.imread(out / f"depth_layer{k}.png")
        assert img.shape == (36, 48)
        assert iio.imread(out / f"normal_layer{k}.png").shape == (36, 48, 3)
    # no temporary files left behind
    assert not [p for p in os.listdir(out) if p.endswith(".tmp")]


def test_cli_render_scene_file_and_effects(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text("[camera]\nwidth = 16\nheight = 12\neye = [0, 0, 4]\n[[mesh]]\nprimitive = 'sphere'\n")
    assert main(["render", str(scene), "--out", str(tmp_path / "o"), "--effects", "gbuffer", "--quiet"]) == 0
    assert (tmp_path / "o" / "result.npz").exists()


def test_cli_scenes_lists_builtins(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    for name in ("default", "corner", "thin-rods", "grazing-floor"):
        assert name in out


@pytest.mark.parametrize(
    "args, match",
    [
        (["render", "nope"], "neither a scene file nor a built-in"),
        (["render", "--size", "12"], "--size"),
        (["render", "--size", "0x5"], "--size"),
        (["render", "--effects", "hbaoo"], "unknown effect"),
        (["render", "missing.toml"], "scene file not found"),
        (["render", "--size", "100000x100000"], "width"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, args, match):
    assert main(args + ["--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssao-ref: error:") and match in err[0]
    assert not (tmp_path / "o" / "result.npz").exists()


def test_cli_module_entry_point_runs_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[mesh]\n")
    proc = subprocess.run(
        [sys.executable, "-m", "ssao_ref", "render", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "not valid TOML" in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "ssao_ref", "scenes"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and "default" in proc.stdout


def test_cli_unwritable_output_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "o"
    (out / "result.npz").mkdir(parents=True)  # a folder where the file should go
    assert main(["render", "corner", "--out", str(out), "--size", "16x12", "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ssao-ref: error: cannot write")


def test_cli_error_with_a_line_break_in_a_key_stays_on_one_line(tmp_path, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text('[[mesh]]\nprimitive = "box"\n[effects.blur]\n"rad\\nius" = 1\n')
    assert main(["render", str(scene), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "effects.blur.rad\\nius" in err[0]  # the key, its line break escaped


def test_cli_render_exr_writes_result_exr(tmp_path):
    from ssao_ref.oracle.buffers import read_image

    out = tmp_path / "o"
    assert main(["render", "corner", "--size", "16x12", "--effects", "hbao", "--exr", "--out", str(out), "--quiet"]) == 0
    with np.load(out / "result.npz") as npz:
        hb = npz["hbao_occlusion"]
    assert np.array_equal(read_image(out / "result.exr", key="hbao_occlusion"), hb.astype(np.float32))


def test_render_prints_the_verdict_when_the_scene_asks_for_compare(tmp_path, capsys):
    from ssao_ref.cli import main

    code = main(["render", "default", "--size", "48x36", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0
    # the default scene asks for compare: every occlusion output gets its table
    for name in ("hbao", "blur", "dual_resolution"):
        assert f"{name} against the reference:" in out
    assert "interior" in out and "rmse" in out
    # its reference is HBAO's own estimand (uniform, R 0.5, quadratic): no note
    assert "own estimand" not in out


def test_render_notes_a_reference_that_is_not_a_methods_own_estimand(tmp_path, capsys):
    # sphere-on-plane declares no [effects.reference]: the reference is ReferenceParams'
    # default (cosine, unlimited radius), which is neither GTAO's estimand (radius 0.5) nor
    # HBAO's (uniform, quadratic)
    code = main(["render", "sphere-on-plane", "--size", "32x24", "--effects",
                 "reference,hbao,gtao,compare", "--out", str(tmp_path / "o")])
    out = capsys.readouterr().out
    assert code == 0
    assert ("note: this reference is not gtao's own estimand (cosine, radius 0.5, falloff "
            "none: matching_reference)") in out
    assert "not hbao's own estimand (uniform, radius 0.5, falloff quadratic" in out


def test_a_run_that_cannot_write_one_file_writes_none_and_names_it(tmp_path, capsys):
    # the output folder's files are one set (FileSet): an earlier run's stay as they were
    out = tmp_path / "out"
    assert main(["render", "corner", "--size", "24x18", "--effects", "hbao", "--out", str(out),
                 "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    (out / "hbao_occlusion.png").unlink()
    (out / "hbao_occlusion.png").mkdir()  # a folder where a picture goes
    assert main(["render", "sphere-on-plane", "--size", "32x24", "--effects", "hbao", "--out",
                 str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "hbao_occlusion.png" in err and ".tmp" not in err
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == {k: v for k, v in before.items() if k != "hbao_occlusion.png"}


def test_an_interrupt_while_the_files_are_staged_leaves_the_earlier_set(tmp_path, monkeypatch):
    from ssao_ref.oracle import output

    out = tmp_path / "out"
    assert main(["render", "corner", "--size", "24x18", "--effects", "hbao", "--out", str(out),
                 "--quiet"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    calls = []

    def interrupted(*args, **kwargs):  # the third picture: Ctrl-C
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return b"png"

    monkeypatch.setattr(output, "_png", interrupted)
    assert main(["render", "sphere-on-plane", "--size", "32x24", "--effects", "hbao", "--out",
                 str(out), "--quiet"]) == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # no temporaries either


def test_out_of_memory_is_one_line_and_exit_2(monkeypatch, capsys):
    import ssao_ref.cli as cli

    def no_memory(args):
        raise MemoryError
    monkeypatch.setattr(cli, "_render", no_memory)
    assert main(["render", "corner", "--quiet"]) == 2
    assert "out of memory" in capsys.readouterr().err


def test_a_guard_band_too_wide_names_the_guard_band(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('[[mesh]]\nprimitive = "box"\n\n[camera]\nwidth = 32\n'
                                     'height = 24\neye = [3.0, 2.0, 3.0]\ntarget = [0.0, 0.0, 0.0]\n\n'
                                     '[effects.gbuffer]\nguard_band = 100000\n')
    assert main(["render", str(tmp_path / "s.toml"), "--quiet"]) == 2
    assert "guard band of 100000 px" in capsys.readouterr().err


def test_a_damaged_spread_or_report_is_bad_input(tmp_path, capsys):
    from pathlib import Path

    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    ref = tmp_path / "ref"
    assert main(["reference", "--depth", f"{ex}/depth.pfm", "--kind", "window", "--normals",
                 f"{ex}/normals.pfm", "--camera", f"{ex}/camera.toml", "--params",
                 f"{ex}/params.toml", "--effects", "hbao_spread", "--out", str(ref),
                 "--quiet"]) == 0
    with np.load(ref / "result.npz") as npz:
        arrays = dict(npz)
    arrays["hbao_spread_samples"][2, 100, 150] = np.nan
    np.savez(ref / "result.npz", **arrays)
    cmd = ["compare", f"{ex}/shader_ao.pfm", "--reference", str(ref), "--key", "hbao_spread"]
    assert main(cmd) == 2
    assert "spread.samples has non-finite values" in capsys.readouterr().err
    (ref / "report.json").write_text("[1, 2]")
    assert main(cmd) == 2
    assert "needs the report.json" in capsys.readouterr().err
