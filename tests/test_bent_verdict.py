"""Tests of ssao_ref.oracle.bent_verdict (the same-method verdict for bent normals) and of the
bent normals a GTAO spread keeps."""

import json
import math
import warnings

import numpy as np
import pytest

from ssao_ref import builtin_scene, gtao, gtao_spread, hbao_spread, rasterize
from ssao_ref.cli import main
from ssao_ref.oracle.bent_verdict import BENT_ALLOWANCE_DEG, bent_normal_verdict
from ssao_ref.oracle.metrics import BANDS, CandidateWarning
from ssao_ref.oracle.verdict import method_spread

W, H = 96, 72
KW = dict(radius=0.5, slices=4, steps=8)


def _gbuffer(name="default", guard_band=0):
    sc = builtin_scene(name)
    cam = sc.camera.resized(W, H)
    return rasterize(sc.mesh, cam.with_guard_band(guard_band) if guard_band else cam)


@pytest.fixture(scope="module")
def gb():
    return _gbuffer()


@pytest.fixture(scope="module")
def spread(gb):
    return gtao_spread(gb, seed=1000, **KW)


def test_the_spread_keeps_each_seeds_bent_normal_and_the_same_occlusion(gb, spread):
    assert spread.bent_samples.shape == (8, H, W, 3)
    for i in (0, 7):
        r = gtao(gb, seed=1000 + i, **KW)
        np.testing.assert_array_equal(spread.bent_samples[i], r.bent_normal)
        np.testing.assert_array_equal(spread.samples[i], r.occlusion)
    plain = gtao_spread(gb, seed=1000, bent_normal=False, **KW)
    assert plain.bent_samples is None
    np.testing.assert_array_equal(plain.samples, spread.samples)  # occlusion alone: same bits
    assert hbao_spread(gb, seeds=2).bent_samples is None
    with pytest.raises(ValueError, match="HBAO gives no bent normal"):
        method_spread(gb, "hbao", seeds=2, bent_normal=True)


@pytest.mark.parametrize("seed", [1, 2])
def test_own_gtao_with_other_seeds_is_consistent(gb, spread, seed):
    with warnings.catch_warnings():
        warnings.simplefilter("error", CandidateWarning)
        v = bent_normal_verdict(gtao(gb, seed=seed, **KW).bent_normal, spread)
    assert v.consistent, v.summary()
    assert v.convention == "given" and v.candidate_zero == 0
    assert v.overall.pixels == np.isfinite(gb.depth[0]).sum()
    assert v.allowance_deg == BENT_ALLOWANCE_DEG
    # a correct candidate's RMS angle is about sqrt(1 + 1/N) times the spread's RMS
    assert 0.7 < v.overall.rms_deg / (v.overall.spread_rms_deg * math.sqrt(1 + 1 / 8)) < 1.4


def test_an_independent_per_pixel_random_pattern_is_consistent(gb, spread):
    extra = np.stack([gtao(gb, seed=300 + s, **KW).bent_normal for s in range(16)])
    rng = np.random.default_rng(3)
    for _ in range(2):
        pick = rng.integers(0, len(extra), size=gb.shape)
        cand = np.take_along_axis(extra, pick[None, ..., None], 0)[0]
        assert bent_normal_verdict(cand, spread).consistent


@pytest.mark.parametrize("name", ["surface normal", "half slices", "xegtao", "radius 0.8x"])
def test_wrong_bent_normals_are_not_consistent(gb, spread, name):
    # benchmarks/accuracy_bent_verdict.py: on every built-in scene the first three are caught;
    # a radius 0.8x on default (not on every scene)
    cand = {"surface normal": lambda: gb.normal[0],
            "half slices": lambda: gtao(gb, seed=5, **{**KW, "slices": 2}).bent_normal,
            "xegtao": lambda: gtao(gb, seed=5, variant="xegtao", **KW).bent_normal,
            "radius 0.8x": lambda: gtao(gb, seed=5, **{**KW, "radius": 0.4}).bent_normal}[name]()
    v = bent_normal_verdict(cand, spread)
    assert not v.consistent
    assert v.failures() and "NOT consistent" in v.summary()


def test_reversed_bent_normals_are_named_and_fail(gb, spread):
    right = gtao(gb, seed=5, **KW).bent_normal
    with pytest.warns(CandidateWarning, match="point into the surface"):
        v = bent_normal_verdict(-right, spread)
    assert not v.consistent and v.convention == "negated"
    assert v.overall.beyond_fraction > 0.99


def test_the_statistics_are_the_seeds_angles_to_their_mean_direction():
    # one pixel's seeds turned about x by known small angles around +z: their mean direction
    # and RMS angle to it follow by hand; a candidate just inside and just outside 3 spreads
    gb = _gbuffer("corner")
    sp = gtao_spread(gb, seeds=4, **KW)
    angles = np.radians([-2.0, -1.0, 1.0, 2.0])  # symmetric: the mean direction is +z
    b = np.zeros((4,) + gb.shape + (3,))
    b[..., 1], b[..., 2] = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    sp = type(sp)(**{**sp.__dict__, "bent_samples": b.astype(np.float32)})
    spread_deg = math.sqrt((4 + 1 + 1 + 4) / 3)  # sqrt(sum theta^2 / (N - 1))
    limit = 3.0 * math.sqrt(1 + 1 / 4) * spread_deg + BENT_ALLOWANCE_DEG
    for off, beyond in ((limit - 0.05, 0), (limit + 0.05, 1)):
        cand = np.zeros(gb.shape + (3,))
        t = math.radians(off)
        cand[..., 0], cand[..., 2] = math.sin(t), math.cos(t)
        v = bent_normal_verdict(cand, sp)
        assert v.overall.spread_rms_deg == pytest.approx(spread_deg, rel=1e-5)
        assert v.overall.mean_deg == pytest.approx(off, rel=1e-5)
        assert v.overall.beyond_fraction == beyond


def test_a_candidate_on_the_view_of_a_guard_banded_gbuffer():
    gb = _gbuffer(guard_band=6)
    sp = gtao_spread(gb, **KW)
    cand = gtao(gb, seed=50, **KW).bent_normal[gb.camera.inner]
    v = bent_normal_verdict(cand, sp)
    assert v.consistent, v.summary()
    assert v.beyond_mask.shape == (H, W)


def test_to_dict_is_json_and_the_table_lists_every_band(gb, spread):
    v = bent_normal_verdict(gtao(gb, seed=9, **KW).bent_normal, spread)
    d = json.loads(json.dumps(v.to_dict(), allow_nan=False))
    assert d["consistent"] is True and set(d["bands"]) == set(BANDS)
    assert d["params"]["slices"] == 4 and d["method"] == "gtao"
    lines = v.table().splitlines()
    assert [ln.split()[0] for ln in lines[1:]] == ["all", *BANDS]


def test_bad_input_names_the_argument(gb, spread):
    right = gtao(gb, seed=9, **KW).bent_normal
    with pytest.raises(ValueError, match="spread has no bent normals"):
        bent_normal_verdict(right, hbao_spread(gb, seeds=2))
    with pytest.raises(ValueError, match="spread must be a MethodSpread"):
        bent_normal_verdict(right, right)
    with pytest.raises(ValueError, match=r"candidate has shape \(72, 95, 3\)"):
        bent_normal_verdict(right[:, 1:], spread)
    with pytest.raises(ValueError, match=r"candidate must be an \(H, W, 3\)"):
        bent_normal_verdict(right[..., 0], spread)
    with pytest.raises(ValueError, match="neither unit"):
        bent_normal_verdict(right * 2.0, spread)
    with pytest.raises(ValueError, match="decode them as 2 v - 1"):
        bent_normal_verdict(0.5 * right + 0.5, spread)
    nan = right.copy()
    nan[30, 40] = np.nan
    with pytest.raises(ValueError, match=r"non-finite.*\[y=30, x=40\]"):
        bent_normal_verdict(nan, spread)
    with pytest.raises(ValueError, match="allowance_deg"):
        bent_normal_verdict(right, spread, allowance_deg=-1.0)
    with pytest.raises(ValueError, match="false_alarm"):
        bent_normal_verdict(right, spread, false_alarm=1.0)


def test_zero_candidate_vectors_are_left_out_with_a_warning(gb, spread):
    cand = gtao(gb, seed=9, **KW).bent_normal.copy()
    cand[10:20, 10:20] = 0.0
    covered = np.isfinite(gb.depth[0])
    with pytest.warns(CandidateWarning, match="zero on"):
        v = bent_normal_verdict(cand, spread)
    assert v.candidate_zero == covered[10:20, 10:20].sum() > 0
    assert v.overall.pixels == covered.sum() - v.candidate_zero


def test_cli_compare_gtao_spread_bent_normal(tmp_path, capsys):
    from pathlib import Path

    ex = Path(__file__).resolve().parents[1] / "data" / "examples" / "gl-default"
    (tmp_path / "p.toml").write_text("[effects.gtao]\nradius = 0.5\nslices = 4\nsteps = 8\n")
    (tmp_path / "s.toml").write_text("[effects.gtao]\nradius = 0.5\nslices = 4\nsteps = 8\n"
                                     "seed = 11\n")
    common = ["--depth", f"{ex}/depth.pfm", "--kind", "window", "--normals", f"{ex}/normals.pfm",
              "--camera", f"{ex}/camera.toml", "--quiet"]
    assert main(["reference", *common, "--params", str(tmp_path / "p.toml"), "--effects",
                 "gtao_spread", "--out", str(tmp_path / "ref")]) == 0
    assert main(["reference", *common, "--params", str(tmp_path / "s.toml"), "--effects",
                 "gtao", "--out", str(tmp_path / "shader")]) == 0
    ref = ["--reference", str(tmp_path / "ref"), "--key", "gtao_spread_bent_normal"]
    shader = [str(tmp_path / "shader" / "result.npz"), "--candidate-key", "gtao_bent_normal"]
    assert main(["compare", *shader, *ref, "--out", str(tmp_path / "v")]) == 0
    assert "bent normals consistent with GTAO's" in capsys.readouterr().out
    data = json.loads((tmp_path / "v" / "verdict.json").read_text())
    assert data["consistent"] is True and data["key"] == "gtao_spread_bent_normal"
    with np.load(tmp_path / "shader" / "result.npz") as npz:
        np.save(tmp_path / "normal.npy", npz["normal"][0])  # the surface normal for the bent one
    assert main(["compare", str(tmp_path / "normal.npy"), *ref, "--quiet"]) == 1
    assert "bent normals NOT consistent" in capsys.readouterr().err
    assert main(["compare", *shader, *ref, "--tolerance", "1"]) == 2
    assert "--tolerance does not apply" in capsys.readouterr().err
