"""Tests of ssao_ref.oracle.verdict (the same-method verdict, HBAO's limit) and of the
candidate slips of ssao_ref.oracle.metrics.compare (out of range, flipped)."""

import contextlib
import json
import math
import warnings

import numpy as np
import pytest

import ssao_ref
from ssao_ref import builtin_scene, compare, hbao, rasterize
from ssao_ref.oracle.metrics import (
    BANDS,
    FLIP_RATIO,
    RANGE_TOLERANCE,
    CandidateWarning,
    band_masks,
)
from ssao_ref.oracle.verdict import (
    FLOAT32_ALLOWANCE,
    MIN_BIAS_PIXELS,
    HBAOSpread,
    hbao_limit,
    hbao_spread,
    same_method_verdict,
)
from ssao_ref.testing.invariants import plane_gbuffer

W, H = 96, 72  # small enough that every verdict below costs ~0.1 s


def _gbuffer(name="default", guard_band=0):
    sc = builtin_scene(name)
    cam = sc.camera.resized(W, H)
    if guard_band:
        cam = cam.with_guard_band(guard_band)
    return rasterize(sc.mesh, cam)


@pytest.fixture(scope="module")
def gb():
    return _gbuffer()


@pytest.fixture(scope="module")
def spread(gb):
    # hbao's defaults (radius 0.5, 8 x 8, bias 30 deg, attenuation, jitter), seeds 0..7
    return hbao_spread(gb)


@contextlib.contextmanager
def _no_candidate_warning():
    """A context in which a CandidateWarning fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", CandidateWarning)
        yield


# ------------------------------------------------------------------------------ hbao_spread
def test_hbao_spread_is_the_mean_and_sample_std_over_the_seeds(gb):
    sp = hbao_spread(gb, seeds=3, seed=5, radius=0.4)
    images = np.stack([hbao(gb, radius=0.4, seed=s) for s in (5, 6, 7)]).astype(np.float64)
    assert sp.seeds == 3 and sp.params.seed == 5 and sp.params.radius == 0.4
    assert sp.mean.dtype == gb.dtype and sp.spread.dtype == gb.dtype
    assert np.array_equal(sp.samples, images.astype(gb.dtype))
    # stored in the G-buffer's float32: one rounding of the float64 mean and std
    np.testing.assert_allclose(sp.mean, images.mean(0), rtol=2.0**-23, atol=1e-12)
    np.testing.assert_allclose(sp.spread, images.std(0, ddof=1), rtol=2.0**-23, atol=1e-12)
    assert np.array_equal(sp.covered, np.isfinite(gb.depth[0]))
    mask = sp.covered
    np.testing.assert_allclose(sp.seed_means(mask), images[:, mask].mean(1), rtol=1e-12)


@pytest.mark.parametrize("seeds, match", [(1, "seeds must be >= 2.*got 1"), (0, "got 0"),
                                          (2.5, "seeds must be an integer"),
                                          (True, "seeds must be an integer")])
def test_hbao_spread_refuses_fewer_than_two_seeds(gb, seeds, match):
    with pytest.raises(ValueError, match=match):
        hbao_spread(gb, seeds=seeds)


def test_hbao_spread_refuses_unknown_and_bad_parameters(gb):
    with pytest.raises(ValueError, match="unknown HBAO parameter.*'radus'"):
        hbao_spread(gb, radus=0.5)
    with pytest.raises(ValueError, match="radius must be > 0"):
        hbao_spread(gb, radius=-1.0)
    with pytest.raises(ValueError, match="gbuffer must be a GBuffer"):
        hbao_spread(np.ones((4, 4)))


# ------------------------------------------------------------------------------ the verdict: correct
@pytest.mark.parametrize("seed", [100, 101, 102])
def test_verdict_own_hbao_with_other_seeds_is_consistent(gb, spread, seed):
    # ssao-ref's own hbao at the same settings with a seed outside the spread's 0..7: one
    # more draw. Measured margins (default, 96x72): 0.3-0.5 % beyond against 2.5 % allowed,
    # |bias| under 2 error bars against 5.4.
    with _no_candidate_warning():
        v = same_method_verdict(1.0 - hbao(gb, seed=seed), spread)  # visibility
    assert v.consistent, v.summary()
    assert v.overall.pixels == np.isfinite(gb.depth[0]).sum()
    assert v.orientation == "given" and v.out_of_range == 0
    assert v.quantisation_step == 0.0 and v.allowance == FLOAT32_ALLOWANCE


def test_verdict_independent_per_pixel_random_pattern_is_consistent(gb, spread):
    # A shader whose every pixel has its own random rotation and jitter: per pixel the value
    # of a randomly chosen one of 32 other seeds (each pixel then has an independent pattern)
    extra = np.stack([hbao(gb, seed=s) for s in range(200, 232)])
    rng = np.random.default_rng(7)
    for _ in range(3):
        pick = rng.integers(0, extra.shape[0], size=gb.shape)
        cand = np.take_along_axis(extra, pick[None], 0)[0]
        v = same_method_verdict(cand, spread, candidate_is="occlusion")
        assert v.consistent, v.summary()


def test_verdict_high_occlusion_correct_candidates_stay_consistent_at_a_larger_size():
    # Where most pixels vary (cornell-box, bias 10 deg, radius 1), the fraction beyond of a
    # correct candidate scatters with its tile pattern and does not average out with the image
    # size: at 256x192 a binomial bound alone (2.2 % overall) calls the candidates seeded
    # 105, 106 and 111 inconsistent (measured; and 115 of 100..115); the seeds' leave-one-out
    # bound carries that scatter.
    sc = builtin_scene("cornell-box")
    gbc = rasterize(sc.mesh, sc.camera.resized(256, 192))
    kw = dict(angle_bias_deg=10.0, radius=1.0)
    sp = hbao_spread(gbc, **kw)
    for seed in range(100, 112):
        v = same_method_verdict(hbao(gbc, seed=seed, **kw), sp, candidate_is="occlusion")
        assert v.consistent, (seed, v.summary())
        assert v.overall.allowed_fraction >= v.overall.seed_fraction


def test_verdict_8bit_candidate_is_consistent_and_its_step_detected(gb, spread):
    vis = np.round((1.0 - hbao(gb, seed=100)) * 255.0).astype(np.uint8)
    v = same_method_verdict(vis.astype(np.float32) / 255.0, spread)
    assert v.quantisation_step == pytest.approx(1.0 / 255.0)
    assert v.allowance == pytest.approx(FLOAT32_ALLOWANCE + 0.5 / 255.0)
    assert v.consistent, v.summary()
    # judged with no allowance at all, the same rounding flags more pixels: those where the
    # seeds agree more closely than the rounding (the open floor is exactly 0 and stays so)
    strict = same_method_verdict(vis.astype(np.float32) / 255.0, spread, allowance=0.0)
    assert strict.overall.beyond > v.overall.beyond


def test_verdict_open_plane_has_spread_0_and_the_allowance_is_its_floor():
    # a plane facing the camera: every seed gives 0 (spread 0 everywhere)
    gbp = plane_gbuffer(0.0, width=W, height=H)
    sp = hbao_spread(gbp, angle_bias_deg=0.0)
    assert np.abs(sp.mean).max() == 0.0 and sp.spread.max() == 0.0
    rng = np.random.default_rng(3)
    # rounding within the allowance (99 % of it) passes...
    noise = rng.uniform(-0.99, 0.99, gbp.shape) * FLOAT32_ALLOWANCE
    v = same_method_verdict(np.abs(noise), sp, candidate_is="occlusion")
    assert v.consistent and v.overall.beyond == 0, v.summary()
    # ...a real error where every seed agrees does not: 0.02 of occlusion on 5 % of pixels
    cand = np.zeros(gbp.shape)
    cand[30:40, 40:58] = 0.02
    v = same_method_verdict(cand, sp, candidate_is="occlusion")
    assert not v.consistent and v.overall.beyond == 180


# ------------------------------------------------------------------------------ the verdict: broken
BROKEN = {
    "radius halved": dict(radius=0.25),
    "angle bias 10 deg low": dict(angle_bias_deg=20.0),
    "angle bias 10 deg high": dict(angle_bias_deg=40.0),
    "attenuation off": dict(attenuation=False),
}


@pytest.mark.parametrize("name", list(BROKEN))
def test_verdict_other_settings_are_not_consistent(gb, spread, name):
    # Measured (default, 96x72, seed 100 against seeds 0..7): beyond 3.3-11.6 % against
    # 2.5 % allowed overall, 8-37 % of the halo against 4.4 %, bias 30-78 error bars
    v = same_method_verdict(hbao(gb, seed=100, **BROKEN[name]), spread, candidate_is="occlusion")
    assert not v.consistent, v.summary()
    assert not v.overall.bias_ok and not v.bands["halo"].beyond_ok
    assert v.failures() and v.summary().startswith("NOT consistent")


def test_verdict_upside_down_is_not_consistent_and_warns(gb, spread):
    cand = np.flipud(hbao(gb, seed=100))
    with pytest.warns(CandidateWarning, match=r"upside down.*np\.flipud or --flip-y"):
        v = same_method_verdict(cand, spread, candidate_is="occlusion")
    assert not v.consistent and v.orientation == "flipud"
    assert v.flip_rmse_ratio["flipud"] < FLIP_RATIO
    # 22 % beyond against 2.5 % allowed (measured)
    assert not v.overall.beyond_ok


@pytest.mark.filterwarnings("ignore:candidate fits the HBAO mean clearly better with its occlusion")
def test_verdict_counts_values_out_of_range_and_warns(gb, spread):
    # a strength knob of 2: visibility 1 - 2 occ, below 0 where occ > 1/2
    occ = hbao(gb, seed=100).astype(np.float64)
    with pytest.warns(CandidateWarning, match="strength or intensity knob above 1"):
        v = same_method_verdict(1.0 - 2.0 * occ, spread)
    # ... and the scale that undoes it (scale_check: the occlusion divided by 2)
    assert v.visibility_scale == pytest.approx(2.0, rel=0.01) and v.scale_rmse_ratio < 0.5
    assert v.scale_of == "occlusion" and "occlusion divided by 1.99" in v.summary()
    covered = np.isfinite(gb.depth[0])
    below = int((1.0 - 2.0 * occ[covered] < -RANGE_TOLERANCE).sum())
    assert below > 0 and v.below_0 == below and v.above_1 == 0
    assert v.out_of_range_fraction == pytest.approx(below / covered.sum())
    assert not v.consistent


def test_verdict_bias_error_bar_is_the_seeds_spread_of_the_band_mean(gb, spread):
    v = same_method_verdict(hbao(gb, seed=100), spread, candidate_is="occlusion")
    masks = {"all": spread.covered}
    masks.update(band_masks(spread.covered, depth=gb.depth[0], normal=gb.normal[0],
                            view=-gb.camera.pixel_directions_eye()))
    n = spread.seeds
    for name, g in v.groups().items():
        assert g.pixels == masks[name].sum()
        if g.pixels == 0:
            continue
        expected = spread.seed_means(masks[name]).std(ddof=1) * math.sqrt(1 + 1 / n)
        assert g.bias_error == pytest.approx(expected, rel=1e-9)  # float64 sums in both
        assert g.bias_limit == pytest.approx(v.bias_critical * expected + v.allowance, rel=1e-9)
        assert g.bias_tested == (g.pixels >= MIN_BIAS_PIXELS)
        # the seeds' leave-one-out fractions give an allowed fraction at least theirs
        assert g.allowed_fraction >= g.seed_fraction


def test_verdict_two_seeds_use_the_binomial_bound_only(gb):
    sp = hbao_spread(gb, seeds=2)
    v = same_method_verdict(hbao(gb, seed=100), sp, candidate_is="occlusion")
    assert math.isnan(v.overall.seed_fraction)
    assert v.pixel_probability == pytest.approx(0.2048, abs=1e-4)  # P(|t_1| > 3)
    assert v.consistent, v.summary()


def test_verdict_candidate_on_the_view_of_a_guard_banded_gbuffer():
    gbg = _gbuffer(guard_band=8)
    sp = hbao_spread(gbg)
    rows, cols = gbg.camera.inner
    v = same_method_verdict(hbao(gbg, seed=100)[rows, cols], sp, candidate_is="occlusion")
    assert v.overall.pixels == np.isfinite(gbg.depth[0][rows, cols]).sum()
    assert v.consistent, v.summary()
    with pytest.raises(ValueError, match=r"candidate has shape \(10, 10\).*without the guard band"):
        same_method_verdict(np.zeros((10, 10)), sp)


def test_verdict_to_dict_is_json_and_table_lists_every_band(gb, spread):
    v = same_method_verdict(hbao(gb, seed=100, radius=0.25), spread, candidate_is="occlusion")
    d = json.loads(json.dumps(v.to_dict(), allow_nan=False))
    assert d["consistent"] is False and set(d["bands"]) == set(BANDS)
    assert d["seeds"] == 8 and d["params"]["radius"] == 0.5 and d["orientation"] == "given"
    assert d["overall"]["beyond"] == v.overall.beyond and d["failures"] == v.failures()
    for key in ("pixel_probability", "bias_critical", "fraction_critical", "allowance",
                "out_of_range", "flip_rmse_ratio"):
        assert key in d
    lines = v.table().splitlines()
    assert [ln.split()[0] for ln in lines[1:]] == ["all", *BANDS]
    assert "NO" in v.table() and "\n" not in v.summary()


def test_verdict_bad_input_names_the_argument(gb, spread):
    good = hbao(gb, seed=100)
    with pytest.raises(ValueError, match="spread must be a MethodSpread"):
        same_method_verdict(good, good)
    with pytest.raises(ValueError, match=r"candidate has shape \(4, 5\), the spread \(72, 96\)"):
        same_method_verdict(np.zeros((4, 5)), spread)
    with pytest.raises(ValueError, match="candidate_is"):
        same_method_verdict(good, spread, candidate_is="ao")
    with pytest.raises(ValueError, match="allowance must be >= 0"):
        same_method_verdict(good, spread, allowance=-1e-3)
    with pytest.raises(ValueError, match=r"false_alarm must be in \(0, 1\)"):
        same_method_verdict(good, spread, false_alarm=1.5)
    with pytest.raises(ValueError, match="depth must have shape"):
        same_method_verdict(good, spread, depth=np.ones((3, 3)))
    bad = good.astype(np.float64)
    covered = np.isfinite(gb.depth[0])
    ys, xs = np.nonzero(covered)
    bad[ys[0], xs[0]] = np.nan
    bad[ys[5], xs[5]] = np.inf
    with pytest.raises(ValueError, match=rf"2 non-finite .*NaN: 1.*\[y={ys[0]}, x={xs[0]}\]"):
        same_method_verdict(bad, spread, candidate_is="occlusion")
    assert isinstance(spread, HBAOSpread)


# ------------------------------------------------------------------------------ hbao_limit
def test_hbao_limit_converges_on_a_scene_with_the_last_change_as_error_bar(gb):
    lim = hbao_limit(gb, tolerance=0.005, radius=0.5)
    assert lim.converged and lim.rmse_change < 0.005
    # every earlier doubling changed more than the tolerance, and the change falls (first
    # order: measured 0.0117, 0.0072, 0.0036 from 8x8 on)
    changes = [r for _, _, r in lim.history]
    assert all(r >= 0.005 for r in changes[:-1]) and changes == sorted(changes, reverse=True)
    assert [d for d, _, _ in lim.history] == [16 * 2**i for i in range(len(changes))]
    d = lim.directions
    assert lim.steps == d and lim.params.directions == d and lim.params.radius == 0.5
    last = hbao(gb, directions=d, steps=d)
    previous = hbao(gb, directions=d // 2, steps=d // 2)
    assert np.array_equal(lim.occlusion, last)  # hbao's own answer at that level, bit for bit
    change = np.abs(last.astype(np.float64) - previous)
    np.testing.assert_allclose(lim.error, change, rtol=2.0**-23, atol=0)  # stored as float32
    covered = np.isfinite(gb.depth[0])
    assert lim.rmse_change == pytest.approx(math.sqrt(np.mean(change[covered] ** 2)), rel=1e-12)
    assert json.loads(json.dumps(lim.to_dict(), allow_nan=False))["converged"] is True


def test_hbao_limit_reports_not_converged_when_max_count_is_reached(gb):
    lim = hbao_limit(gb, max_count=16)  # 8x8 -> 16x16 changes by 0.012 > 0.005 (measured)
    assert not lim.converged and (lim.directions, lim.steps) == (16, 16)
    assert lim.rmse_change > lim.tolerance and len(lim.history) == 1
    assert "NOT converged" in lim.summary()


@pytest.mark.parametrize("tilt_deg", [0.0, 45.0])
def test_hbao_limit_of_an_open_plane_is_0(tilt_deg):
    gbp = plane_gbuffer(tilt_deg)
    lim = hbao_limit(gbp, angle_bias_deg=0.0)
    # tolerance of test_hbao_plane_is_open_for_bias_0: float32 depths (u = 2^-24) move a
    # sample's elevation by at most 4 u / s (s the pixel size), with a factor 4 margin
    tol = 16 * 2.0**-24 / gbp.camera.pixel_size
    assert np.abs(lim.occlusion).max() <= tol and lim.error.max() <= 2 * tol
    assert lim.converged and lim.directions == 16  # the first doubling changes nothing


def test_hbao_limit_bad_input_names_the_argument(gb):
    with pytest.raises(ValueError, match=r"max_count must be >= 16 \(one doubling"):
        hbao_limit(gb, max_count=8)
    with pytest.raises(ValueError, match="max_count must be >= 32"):
        hbao_limit(gb, max_count=20, directions=16, steps=4)
    with pytest.raises(ValueError, match="tolerance must be > 0"):
        hbao_limit(gb, tolerance=0.0)
    with pytest.raises(ValueError, match="unknown HBAO parameter.*'pixels'"):
        hbao_limit(gb, pixels=None)
    with pytest.raises(ValueError, match="angle_bias_deg must be in"):
        hbao_limit(gb, angle_bias_deg=90.0)


# ------------------------------------------------------------------------------ compare's slips
def test_compare_counts_values_outside_0_1_and_warns_with_the_fix():
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.0, 0.8, (40, 50))
    vis = 1.0 - 2.0 * ref  # strength 2: below 0 where ref > 1/2
    with pytest.warns(CandidateWarning, match=r"values below 0: is a strength or intensity "
                                              r"knob above 1\? set it to 1 for a check"):
        c = compare(vis, ref)
    below = int((vis < -RANGE_TOLERANCE).sum())
    assert below > 0 and c.below_0 == below and c.above_1 == 0 and c.out_of_range == below
    assert c.out_of_range_fraction == pytest.approx(below / ref.size)
    # the figures are those of the candidate as given
    assert c.rmse == pytest.approx(math.sqrt(np.mean(ref**2)))  # (1 - vis) - ref = ref
    d = json.loads(json.dumps(c.to_dict(), allow_nan=False))
    assert d["below_0"] == below and d["out_of_range_fraction"] == pytest.approx(below / ref.size)
    # an occlusion candidate above 1 is the strength knob too
    with pytest.warns(CandidateWarning, match="values above 1: is a strength"):
        assert compare(2.0 * ref, ref, candidate_is="occlusion").above_1 > 0
    # rounding of an unclamped float32 shader is not a slip: no warning, nothing counted
    with _no_candidate_warning():
        c = compare(np.clip(1.0 - ref, 0, 1) + RANGE_TOLERANCE * 0.9, ref)
    assert c.out_of_range == 0


def test_compare_flags_a_flipped_candidate_and_not_a_correct_one(gb):
    ref = hbao(gb, seed=0)
    cand = hbao(gb, seed=1)  # correct: another pattern
    with _no_candidate_warning():
        c = compare(cand, ref, depth=gb.depth, candidate_is="occlusion")
        noisy = np.clip(cand + np.random.default_rng(2).normal(0, 0.02, cand.shape), 0, 1)
        cn = compare(noisy, ref, depth=gb.depth, candidate_is="occlusion")
    # a correct candidate fits worse flipped (measured ratios 5-6 on default)
    assert c.orientation == cn.orientation == "given"
    assert min(c.flip_rmse_ratio.values()) > 1.0 and min(cn.flip_rmse_ratio.values()) > 1.0
    with pytest.warns(CandidateWarning, match=r"upside down.*np\.flipud or --flip-y"):
        c_ud = compare(np.flipud(cand), ref, depth=gb.depth, candidate_is="occlusion")
    with pytest.warns(CandidateWarning, match=r"mirrored left-right.*np\.fliplr"):
        c_lr = compare(np.fliplr(cand), ref, depth=gb.depth, candidate_is="occlusion")
    assert (c_ud.orientation, c_lr.orientation) == ("flipud", "fliplr")
    assert c_ud.flip_rmse_ratio["flipud"] < FLIP_RATIO
    # the figures stay those of the candidate as given
    err = np.flipud(cand).astype(np.float64) - ref
    covered = np.isfinite(gb.depth[0])
    assert c_ud.rmse == pytest.approx(math.sqrt(np.mean(err[covered] ** 2)), rel=1e-12)
    assert json.loads(json.dumps(c_ud.to_dict()))["orientation"] == "flipud"


def test_a_candidate_read_the_wrong_way_round_is_named_and_a_correct_one_is_not(gb, spread):
    # occlusion handed over where visibility is expected (the default) and the reverse
    ref = hbao(gb, seed=0)
    occ = hbao(gb, seed=1)  # correct: another pattern
    with _no_candidate_warning():
        c = compare(occ, ref, depth=gb.depth, candidate_is="occlusion")
        v = same_method_verdict(1.0 - occ, spread)
    # a correct candidate fits far worse swapped: D = RMS(1 - 2 ref) against its own error
    assert c.swap_rmse_ratio > 1.0 and v.swap_rmse_ratio > 1.0
    with pytest.warns(CandidateWarning, match=r"read as occlusion.*--candidate-is occlusion"):
        cs = compare(occ, ref, depth=gb.depth)  # occlusion read as visibility
    assert cs.swap_rmse_ratio < FLIP_RATIO
    assert json.loads(json.dumps(cs.to_dict()))["swap_rmse_ratio"] == cs.swap_rmse_ratio
    with pytest.warns(CandidateWarning, match=r"read as visibility.*--candidate-is visibility"):
        vs = same_method_verdict(1.0 - occ, spread, candidate_is="occlusion")
    assert not vs.consistent and vs.swap_rmse_ratio < FLIP_RATIO
    assert "it fits better read as visibility" in vs.summary()
    assert vs.to_dict()["swap_rmse_ratio"] == vs.swap_rmse_ratio


def test_compare_mirror_of_a_symmetric_scene_does_not_warn():
    # `corner` is left-right symmetric: a candidate and its mirror image fit equally (measured
    # flipped/given ratios 0.93-1.07 for seeds 1..4, either side of 1), so neither may warn;
    # upside down it is not symmetric
    gbc = _gbuffer("corner")
    ref = hbao(gbc, seed=0)
    for seed in (1, 2, 3, 4):
        cand = hbao(gbc, seed=seed)
        for image in (cand, np.fliplr(cand)):
            with _no_candidate_warning():
                c = compare(image, ref, depth=gbc.depth, candidate_is="occlusion")
            assert c.orientation == "given" and c.flip_rmse_ratio["fliplr"] > 0.8
    with pytest.warns(CandidateWarning, match="upside down"):
        assert compare(np.flipud(cand), ref, depth=gbc.depth,
                       candidate_is="occlusion").orientation == "flipud"


def test_compare_nan_background_upside_down_says_so():
    depth = np.full((20, 30), 3.0)
    depth[:5] = np.inf  # the sky at the top
    ref = np.where(np.isfinite(depth), 0.2, 0.0)
    cand = np.where(np.isfinite(depth), 0.8, np.nan)[::-1]  # NaN sky, upside down
    with pytest.raises(ValueError, match=r"150 non-finite.*flipped upside down it is finite.*np\.flipud"):
        compare(cand, ref, depth=depth)


# ------------------------------------------------------------------------------ every method
@pytest.mark.parametrize("tilt_deg", [0.0, 35.0, 70.0])
def test_gtao_and_hbao_plus_limits_of_an_open_plane_are_0(tilt_deg):
    from ssao_ref.oracle.verdict import gtao_limit, hbao_plus_limit

    gb = plane_gbuffer(tilt_deg)
    # GTAO exact's slice integral gives visibility 1 on a plane at any tilt; what is left is
    # HBAO's sampling (a nearest pixel's depth moved to the sample point lies off a tilted
    # plane), which the limit removes: at 70 degrees the largest pixel falls 0.036 -> 0.0056
    # -> 0.0007 over 4x8, 8x16, 16x32, within the bound of check_plane_unoccluded (1e-3),
    # which also covers float32 depth (~6e-8 relative off the plane). The N.V estimator's
    # terms are exactly 0 there (N.V/|V| ~ 1e-7 is under the bias 0.1)
    g = gtao_limit(gb, radius=0.5, max_count=32)
    assert g.method == "gtao" and g.counts == {"slices": g.directions, "steps": g.steps}
    assert g.converged and float(np.max(g.occlusion)) < 1e-3
    h = hbao_plus_limit(gb, radius=0.5, max_count=16)
    assert h.converged and float(np.max(h.occlusion)) == 0.0
    assert "GTAO limit converged" in g.summary() and "slices" in g.summary()


@pytest.mark.parametrize("method, wrong", [
    ("gtao", {"radius": 0.25}),
    ("gtao", {"variant": "xegtao"}),  # a port of XeGTAO judged as the paper's GTAO
    ("hbao_plus", {"ndotv_bias": 0.3}),
])
def test_method_spread_verdict_tells_a_right_from_a_wrong_implementation(gb, method, wrong):
    from ssao_ref.oracle.verdict import method_spread

    kernel = {"gtao": lambda **k: ssao_ref.gtao(gb, **k).occlusion,
              "hbao_plus": lambda **k: ssao_ref.hbao_plus(gb, **k)}[method]
    spread = method_spread(gb, method)
    assert spread.method == method
    with _no_candidate_warning():
        right = same_method_verdict(kernel(seed=100), spread, candidate_is="occlusion")
    # (a port of the other variant is named: test_a_gtao_port_of_the_other_variant_is_named)
    hint = pytest.warns(CandidateWarning, match="variant=") if "variant" in wrong else _no_candidate_warning()
    with hint:
        wrong_v = same_method_verdict(kernel(seed=100, **wrong), spread, candidate_is="occlusion")
    assert right.consistent, right.summary()
    assert not wrong_v.consistent, wrong_v.summary()
    assert wrong_v.to_dict()["method"] == method


def test_method_limit_and_spread_refuse_unknown_methods_and_parameters(gb):
    from ssao_ref.oracle.verdict import method_limit, method_spread

    with pytest.raises(ValueError, match="method must be one of"):
        method_limit(gb, "ssao")
    with pytest.raises(ValueError, match="unknown GTAO parameter.*'directions'"):
        method_spread(gb, "gtao", directions=4)
    with pytest.raises(ValueError, match="max_count must be >= 16"):
        method_limit(gb, "gtao", slices=8, max_count=8)


def test_a_gtao_port_of_the_other_variant_is_named(gb):
    # a correct XeGTAO port judged as the paper's GTAO (and the reverse) is not consistent,
    # and the verdict names the variant it fits; a wrong radius is named as no variant
    from ssao_ref.oracle.verdict import gtao_spread

    for claimed, other in (("exact", "xegtao"), ("xegtao", "exact")):
        spread = gtao_spread(gb, variant=claimed, bent_normal=False)
        port = ssao_ref.gtao(gb, variant=other, seed=100, bent_normal=False).occlusion
        with pytest.warns(CandidateWarning, match=f"variant='{other}' clearly better"):
            v = same_method_verdict(port, spread, candidate_is="occlusion")
        assert not v.consistent and v.variant_hint == other
        assert f"variant='{other}' better" in v.summary()
        wrong = ssao_ref.gtao(gb, variant=claimed, radius=0.25, seed=100, bent_normal=False)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            v = same_method_verdict(wrong.occlusion, spread, candidate_is="occlusion")
        assert not v.consistent and v.variant_hint is None
        assert not any("variant=" in str(w.message) for w in caught)


@pytest.mark.parametrize("kind, factor, match", [
    ("occlusion", 1.3, "occlusion divided by 1.3"),   # a strength knob of 1.3 (clipped at 1)
    ("visibility", 1 / 1.5, "visibility divided by 0.66"),  # XeGTAO's working term
])
def test_a_scaled_candidate_is_named_with_the_factor(gb, spread, kind, factor, match):
    occ = hbao(gb, seed=100).astype(np.float64)
    cand = np.minimum(occ * factor, 1.0) if kind == "occlusion" else 1.0 - (1.0 - occ) * factor
    with pytest.warns(CandidateWarning, match=match):
        v = same_method_verdict(cand, spread, candidate_is="occlusion")
    assert not v.consistent and v.scale_rmse_ratio < 0.5
    # a correct candidate is not helped by a scale: nothing is said
    with _no_candidate_warning():
        right = same_method_verdict(occ, spread, candidate_is="occlusion")
    assert right.scale_rmse_ratio > 0.5 and "divided by" not in right.summary()
