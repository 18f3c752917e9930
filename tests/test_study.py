"""The study: its metrics, its Pareto front, its CLI's checks, and what a --quick run shows."""

import csv
import io
import json
import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from ssao_ref.study import run as study
from ssao_ref.study.run import PARTS, error_figures, error_split, main, pareto_front

# ------------------------------------------------------------------------------ metrics


def test_errors_known_values_and_covered_mask():
    cand = np.array([[0.5, 0.2], [0.9, 0.0]])
    ref = np.array([[0.4, 0.4], [0.0, 0.0]])
    covered = np.array([[True, True], [False, True]])  # the 0.9 pixel is empty: left out
    e = error_figures(cand, ref, covered)
    diff = np.array([0.1, -0.2, 0.0])
    assert e["rmse"] == pytest.approx(math.sqrt(np.mean(diff**2)))
    assert e["bias"] == pytest.approx(diff.mean())
    assert e["p95"] == pytest.approx(np.percentile(np.abs(diff), 95))


def test_errors_empty_view_is_zero():
    z = np.zeros((3, 4))
    assert error_figures(z + 1, z, np.zeros((3, 4), bool)) == {"rmse": 0.0, "bias": 0.0, "p95": 0.0}


def test_split_means_add_up_to_the_bias():
    rng = np.random.default_rng(3)
    kernel, limit, hf, mesh = rng.random((4, 20, 30))
    covered = rng.random((20, 30)) > 0.2
    parts = error_split(kernel, limit, hf, mesh, covered)
    assert list(parts) == list(PARTS)
    total = sum(p["mean"] for p in parts.values())
    assert total == pytest.approx(error_figures(kernel, mesh, covered)["bias"], abs=1e-12)
    # RMSEs do not add in general (and this example shows it)
    assert sum(p["rmse"] for p in parts.values()) > error_figures(kernel, mesh, covered)["rmse"]


def test_pareto_front_is_the_set_of_undominated_points():
    rng = np.random.default_rng(7)
    for _ in range(50):
        n = int(rng.integers(1, 30))
        t = rng.integers(1, 10, n).astype(float)  # ties in time are common in the tables
        e = rng.integers(1, 10, n).astype(float)
        front = pareto_front(t.tolist(), e.tolist())
        # brute force: i is on the front iff no j is as fast and strictly better, or strictly
        # faster and as good; among exact duplicates the first in time order is kept
        for i in range(n):
            dominated = any((t[j] <= t[i] and e[j] < e[i]) or (t[j] < t[i] and e[j] <= e[i])
                            for j in range(n))
            if dominated:
                assert i not in front
        assert [t[i] for i in front] == sorted(t[i] for i in front)
        errs = [e[i] for i in front]
        assert all(a > b for a, b in zip(errs, errs[1:]))
        assert min(e) == errs[-1]


# ------------------------------------------------------------------------------ the CLI's checks


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--scenes", "nope"], ["--scenes", "'nope'", "corner"]),
        (["--scenes", " , "], ["--scenes"]),
        (["--size", "64by48"], ["--size", "64by48"]),
        (["--size", "4x4"], ["--size", "4x4"]),
        (["--repeats", "0"], ["--repeats", "0"]),
    ],
)
def test_main_bad_input_names_the_argument(argv, words, tmp_path, capsys):
    assert main(argv + ["--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ssao-ref study: error:")
    assert len(err.strip().splitlines()) == 1
    for w in words:
        assert w in err


def test_main_out_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["--quick", "--out", str(f), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and str(f) in err and "not a folder" in err


def test_samplings_are_the_kernels():
    from ssao_ref.methods.hbao import SAMPLINGS

    assert study.samplings() == tuple(SAMPLINGS) and "exact" in study.samplings()


# ------------------------------------------------------------------------------ a tiny run


@pytest.fixture(scope="module")
def tiny():
    """Every family once on one scene at 24x18 (seconds, not minutes)."""
    p = study.quick_plan(
        scenes=("corner",), size=(24, 18), grid=((2, 2), (4, 4)), attenuation=(True, False),
        bias_deg=(0.0,), blur_levels=((2, 2),), layers=(1, 2), guard_band_px=4,
        dual_thresholds=(0.0, 1.0), reference_samples=(8, 32), repeats=2, reference_repeats=1,
        base_level=(2, 2), gtao_grid=((1, 2), (2, 2)), hbao_plus_grid=((2, 2),),
    )
    return p, study.run_study(p, progress=False, quiet=True, command="test")


def test_tiny_run_has_every_family_and_the_stated_definitions(tiny):
    p, res = tiny
    families = {r["family"] for r in res["rows"]}
    assert families == set(study.FAMILIES)
    for key in ("estimand", "reference", "limit", "split", "floor", "time", "pareto", "inputs"):
        assert res["definitions"][key]
    assert "uniform" in res["definitions"]["estimand"] and "bias-0" in res["definitions"]["estimand"]
    assert "quick" in res["definitions"]["reference"]  # the looser target is said so
    for r in res["rows"]:
        n = p.reference_repeats if r["family"] == "reference" else p.repeats
        assert len(r["seconds_runs"]) == n
        assert r["seconds"] >= r["seconds_kernel"] > 0
        assert r["rmse"] >= abs(r["bias"]) - 1e-12  # RMSE bounds the mean error


def test_tiny_run_measures_each_family_against_its_own_estimand(tiny):
    _, res = tiny
    by_family = {}
    for r in res["rows"]:
        by_family.setdefault(r["family"], set()).add(r["estimand"])
    assert by_family["gtao"] == by_family["xegtao"] == {"cosine, radius 0.5, falloff none, mesh"}
    assert by_family["hbao_plus"] == {"cosine, radius 0.5, falloff quadratic, mesh"}
    assert by_family["blur"] == {"uniform, radius 0.5, falloff quadratic, mesh"}
    # the cosine references were traced, and the split of a GTAO row adds up to its bias
    refs = res["scenes"]["corner"]["reference"]
    assert "mesh/cosine/none" in refs and "heightfield/cosine/none" in refs
    for r in res["rows"]:
        if r["family"] in ("gtao", "xegtao", "hbao_plus"):
            total = sum(r["parts"][part]["mean"] for part in study.PARTS)
            assert total == pytest.approx(r["bias"], abs=1e-9)
    # the new families are candidates of the one Pareto front per scene; their knobs are paired
    knobs = {e["knob"] for e in study.knob_effects(res)}
    assert {"gtao slices x2", "xegtao (vs exact)"} <= knobs


def test_tiny_run_layers_follow_the_kernel(tiny):
    _, res = tiny
    layer_rows = [r for r in res["rows"] if r["family"] == "layers"]
    assert {r["layers"] for r in layer_rows} == {1, 2}
    assert {r["guard_band_px"] for r in layer_rows} == {0, 4}


def test_tiny_run_dual_endpoints(tiny):
    _, res = tiny
    rows = {r["threshold"]: r for r in res["rows"] if r["family"] == "dual"}
    assert set(rows) == {0.0, 1.0}
    # threshold 0 recomputes every pixel: full-resolution HBAO at the base level (2x2 here),
    # with the same parameters and seed, so exactly the errors of that HBAO row
    base = next(r for r in res["rows"] if r["family"] == "hbao" and r["label"] ==
                "2x2 att on bias 0")
    assert rows[0.0]["rmse"] == base["rmse"] and rows[0.0]["bias"] == base["bias"]
    assert rows[1.0]["rmse"] != base["rmse"]  # the upsampled half-resolution AO
    assert rows[0.0]["fraction_recomputed"] == 1.0 and rows[1.0]["fraction_recomputed"] == 0.0


def test_outputs_are_written_atomically_and_agree(tiny, tmp_path):
    _, res = tiny
    files = study.write_outputs(res, tmp_path, figures=False)
    assert {f.name for f in files} == {"study.json", "study.csv", "study.md", "study.npz"}
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary file left behind
    data = json.loads((tmp_path / "study.json").read_text())
    assert "arrays" not in data and len(data["rows"]) == len(res["rows"])
    rows = list(csv.DictReader(io.StringIO((tmp_path / "study.csv").read_text())))
    assert len(rows) == len(res["rows"])
    assert float(rows[0]["rmse"]) == pytest.approx(res["rows"][0]["rmse"])
    md = (tmp_path / "study.md").read_text()
    assert "## corner (24x18)" in md and "### Pareto front" in md
    with np.load(tmp_path / "study.npz") as z:
        assert z["corner/kernel"].shape == (18, 24)


# ------------------------------------------------------------------------------ --quick

#: Slack of the "error falls" checks on the --quick output: from one level of the diagonal
#: (2x2, 4x4, 8x8, 16x16) to the next the discretization RMSE may rise by at most 10 % (the
#: measured ratios are 0.46-0.71 per level); over the diagonal it must at least halve (measured:
#: divided by 5.9-7.7).
RISE_SLACK = 1.10
OVERALL_DROP = 0.5


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    assert main(["--quick", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "study.json").read_text())


@pytest.mark.slow
def test_quick_writes_every_file(quick):
    out, data = quick
    assert data["quick"] and data["plan"]["size"] == [64, 48]
    for name in ("study.json", "study.csv", "study.md", "study.npz"):
        assert (out / name).stat().st_size > 0
    for stem in ("pareto", "convergence", "grid_heatmap", "error_maps"):
        assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        root = ET.fromstring((out / f"{stem}.svg").read_text())
        assert root.tag.endswith("svg")


@pytest.mark.slow
def test_quick_split_adds_up(quick):
    _, data = quick
    with_parts = [r for r in data["rows"] if r["parts"]]
    assert len(with_parts) > 20
    for r in with_parts:
        total = sum(r["parts"][p]["mean"] for p in PARTS)
        assert total == pytest.approx(r["bias"], abs=1e-9), r["label"]
        # the floor is the limit against the mesh: the last two parts together
        floor = r["parts"]["horizon_model"]["mean"] + r["parts"]["missing_information"]["mean"]
        assert floor == pytest.approx(r["floor"]["bias"], abs=1e-9)


@pytest.mark.slow
def test_quick_discretization_falls_towards_zero(quick):
    _, data = quick
    sampling = data["samplings"][0]
    checked = 0
    for scene in data["scenes"]:
        for att in (True, False):
            for bias in data["plan"]["bias_deg"]:
                diag = sorted(
                    (r for r in data["rows"] if r["scene"] == scene and r["family"] == "hbao"
                     and r["attenuation"] == att and r["angle_bias_deg"] == bias
                     and r["sampling"] == sampling and r["directions"] == r["steps"]),
                    key=lambda r: r["directions"])
                err = [r["parts"]["discretization"]["rmse"] for r in diag]
                assert [r["directions"] for r in diag] == [2, 4, 8, 16]
                for a, b in zip(err, err[1:]):
                    assert b <= a * RISE_SLACK, (scene, att, bias, err)
                assert err[-1] <= OVERALL_DROP * err[0], (scene, att, bias, err)
                checked += 1
    assert checked == 2 * 2 * 2


def test_a_limit_is_doubled_while_its_change_is_not_below_the_bound(monkeypatch):
    """``configuration_limit`` starts at ``LIMIT_LEVEL`` checked from ``LIMIT_CHECK_LEVEL``
    and doubles both while the change is not below ``LIMIT_BOUND``, up to ``LIMIT_MAX_LEVEL``:
    with a bound no change meets it ends at the largest level, its change the one from the
    level before; with a bound every change meets it stays at the first."""
    from ssao_ref import builtin_scene, rasterize
    from ssao_ref.methods.gtao import gtao

    scene = builtin_scene("cornell-box").with_size(24, 18)
    gb = rasterize(scene.mesh, scene.camera, layers=1)
    inputs = {"gbuffer": gb, "covered": gb.covered[0], "layered": {}}
    monkeypatch.setattr(study, "LIMIT_LEVEL", 4)
    monkeypatch.setattr(study, "LIMIT_CHECK_LEVEL", 2)
    monkeypatch.setattr(study, "LIMIT_MAX_LEVEL", 16)

    def occ(n):
        return gtao(gb, radius=study.RADIUS, slices=n, steps=n, seed=study.SEED).occlusion

    monkeypatch.setattr(study, "LIMIT_BOUND", 0.0)  # never met
    limit, change, level, check = study.configuration_limit(("gtao", "exact"), inputs)
    assert (level, check) == (16, 8)
    assert np.array_equal(limit, occ(16).astype(np.float64))
    assert change == error_figures(occ(8), occ(16), inputs["covered"])["rmse"] > 0.0
    monkeypatch.setattr(study, "LIMIT_BOUND", 1.0)  # always met
    limit, change, level, check = study.configuration_limit(("gtao", "exact"), inputs)
    assert (level, check) == (4, 2)
    assert change == error_figures(occ(2), occ(4), inputs["covered"])["rmse"] < 1.0


@pytest.mark.slow
def test_quick_limits_pass_their_check(quick):
    # every limit is at LIMIT_LEVEL, checked from LIMIT_CHECK_LEVEL (multi-layer HBAO's exact
    # choice with dominance pruning reaches 64x64 too); the HBAO ones (one layer and several)
    # must converge, and every verdict is reported honestly
    _, data = quick
    for scene in data["scenes"].values():
        assert scene["limits"]
        for lim in scene["limits"]:
            sampled = re.search(r"layers (\d+)", lim["key"])  # _key_text's "layers K"
            layers = int(sampled.group(1)) if sampled else 1
            level, check, top = study.limit_levels(layers)
            doublings = round(math.log2(lim["directions"] / level))
            assert lim["directions"] == level * 2**doublings <= top, lim
            assert lim["check_from"] == check * 2**doublings, lim
            assert lim["converged"] == (lim["rmse_change"] < study.LIMIT_BOUND), lim
            # doubled only while not converged
            assert lim["converged"] or lim["directions"] == top, lim
            if not lim["key"].startswith(("gtao", "hbao_plus")):
                assert lim["converged"], lim
        assert any("layers 2" in lim["key"] for lim in scene["limits"])


@pytest.mark.slow
def test_quick_errors_fall_as_cost_rises_along_the_pareto_front(quick):
    _, data = quick
    for scene in data["scenes"]:
        rows = [r for r in data["rows"] if r["scene"] == scene]
        front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["seconds"])
        assert len(front) >= 2
        assert all(r["family"] != "reference" for r in front)
        for a, b in zip(front, front[1:]):
            assert a["seconds"] <= b["seconds"] and b["rmse"] < a["rmse"]
        # every other screen-space configuration of that estimand is beaten by a front point
        for r in rows:
            if r["family"] == "reference" or not r["estimand"].endswith("quadratic, mesh"):
                continue
            if r["family"] == "blur" and r.get("blur") == "none":
                continue  # the same image as an HBAO row (not a front candidate, timed apart)
            assert any(f["seconds"] <= r["seconds"] and f["rmse"] <= r["rmse"] for f in front)


@pytest.mark.slow
def test_quick_reference_converges_with_rays(quick):
    _, data = quick
    for scene in data["scenes"]:
        ref = sorted((r for r in data["rows"] if r["scene"] == scene
                      and r["family"] == "reference"), key=lambda r: r["samples"])
        assert [r["samples"] for r in ref] == [16, 64, 256, 1024]
        # Monte Carlo noise: 4x the rays, half the error, until the converged reference's own
        # noise (stderr <= 0.01 here) sets a floor; the first two steps are above it
        assert ref[1]["rmse"] < ref[0]["rmse"] and ref[2]["rmse"] < ref[1]["rmse"]


def test_knob_effects_pairs_configurations_that_differ_by_one_knob(tiny):
    _, res = tiny
    effects = {e["knob"]: e for e in study.knob_effects(res)}
    rows = {r["label"]: r for r in res["rows"]}
    both = effects["directions and steps x2"]  # 2x2 -> 4x4, attenuation on
    a, b = rows["2x2 att on bias 0"], rows["4x4 att on bias 0"]
    assert both["pairs"] == 1
    assert both["d_rmse"] == pytest.approx(b["rmse"] - a["rmse"])
    assert both["time_ratio"] == pytest.approx(b["seconds"] / a["seconds"])
    assert effects["reference rays x4"]["pairs"] == 1  # 8 -> 32 rays
    assert "| directions and steps x2 |" in study.knob_table_markdown(res)


def test_replot_rewrites_tables_from_the_files(tiny, tmp_path, capsys):
    _, res = tiny
    study.write_outputs(res, tmp_path, figures=False)
    (tmp_path / "study.md").write_text("stale")
    assert main(["--replot", "--no-figures", "--out", str(tmp_path), "--quiet"]) == 0
    assert "## What each knob buys" in (tmp_path / "study.md").read_text()
    back = study.load_study(tmp_path)
    assert np.array_equal(back["arrays"]["corner"]["kernel"], res["arrays"]["corner"]["kernel"])
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["--replot", "--out", str(empty), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "study.json" in err


@pytest.mark.parametrize("text", ["{}", "[1, 2]", "not json", '{"rows": [], "plan": {"x": 1}}'])
def test_replot_of_a_damaged_study_json_names_the_file(tmp_path, text):
    from ssao_ref.study.run import load_study

    (tmp_path / "study.json").write_text(text)
    with pytest.raises(ValueError, match=r"study\.json'"):
        load_study(tmp_path)
