import json
import math

import numpy as np
import pytest

import ssao_ref
from ssao_ref import Camera, HBAOParams, compare, gbuffer_from_depth, matching_reference
from ssao_ref.oracle.metrics import (
    BANDS,
    BORDER_PX,
    GRAZING_COS,
    HALO_PX,
    band_masks,
    compare_result,
)


def _reference(shape=(64, 80), seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 0.8, size=shape)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compare_equal_candidate_gives_zero_error(dtype):
    ref = _reference().astype(dtype)
    for cand, kind in ((1.0 - ref, "visibility"), (ref.copy(), "occlusion")):
        c = compare(cand, ref, candidate_is=kind)
        # 1 - (1 - r) rounds by at most one ulp of 1 (and the metrics are in float64)
        tol = float(np.finfo(dtype).eps)
        assert c.rmse <= tol and c.max_abs <= tol and abs(c.bias) <= tol
        assert c.pixels == ref.size
    c = compare(ref.copy(), ref, candidate_is="occlusion")
    assert c.rmse == 0.0 and c.psnr == math.inf


# its synthetic candidates step outside [0, 1] on purpose (counted and warned: test_verdict)
@pytest.mark.filterwarnings("ignore::ssao_ref.oracle.metrics.CandidateWarning")
def test_compare_noise_of_sigma_gives_rmse_within_5_percent():
    # N = 256 * 256 pixels: the RMSE of N normal errors has a relative standard deviation of
    # about 1 / sqrt(2 N) = 0.28 %, so 5 % is ~18 standard deviations (never a flaky failure)
    # and a wrong formula (MAE = 0.8 sigma, or a missing square root) is far outside it.
    ref = _reference((256, 256), seed=1)
    sigma = 0.05
    noise = np.random.default_rng(2).normal(0.0, sigma, ref.shape)
    c = compare(ref + noise, ref, candidate_is="occlusion")
    assert abs(c.rmse - sigma) < 0.05 * sigma
    assert abs(c.mae - sigma * math.sqrt(2 / math.pi)) < 0.05 * sigma  # mean |N(0, s)|
    assert abs(c.bias) < 5 * sigma / math.sqrt(ref.size)
    assert abs(c.p95_abs - 1.95996 * sigma) < 0.05 * sigma  # the 95th percentile of |N(0, s)|
    assert c.psnr == pytest.approx(-20 * math.log10(c.rmse))


# its synthetic candidates step outside [0, 1] on purpose (counted and warned: test_verdict)
@pytest.mark.filterwarnings("ignore::ssao_ref.oracle.metrics.CandidateWarning")
def test_compare_visibility_against_occlusion_and_the_sign_of_bias():
    ref = _reference()
    # a visibility image 0.1 too bright: too little occlusion, bias -0.1
    c = compare(1.0 - ref + 0.1, ref)
    assert c.candidate_is == "visibility"
    assert c.bias == pytest.approx(-0.1) and c.rmse == pytest.approx(0.1)
    assert c.psnr == pytest.approx(20.0)
    # the same buffer read as occlusion is far off
    wrong = compare(1.0 - ref + 0.1, ref, candidate_is="occlusion")
    assert wrong.rmse > 0.3
    # an occlusion image 0.1 too high over-occludes
    assert compare(ref + 0.1, ref, candidate_is="occlusion").bias == pytest.approx(0.1)


def test_compare_beyond_3se_counts_pixels_beyond_three_standard_errors():
    ref = _reference((40, 40))
    se = np.full(ref.shape, 0.01)
    cand = ref.copy()
    cand[:10] += 0.04  # 4 se: beyond
    cand[10:20] += 0.02  # 2 se: within
    c = compare(cand, ref, reference_stderr=se, candidate_is="occlusion")
    assert c.beyond_3se == pytest.approx(0.25)
    assert compare(cand, ref, candidate_is="occlusion").beyond_3se is None


# its synthetic candidates step outside [0, 1] on purpose (counted and warned: test_verdict)
@pytest.mark.filterwarnings("ignore::ssao_ref.oracle.metrics.CandidateWarning")
def test_compare_leaves_empty_pixels_out():
    ref = _reference((40, 40))
    depth = np.full(ref.shape, 3.0)
    depth[:, 30:] = np.inf
    ref[:, 30:] = 0.0
    cand = 1.0 - ref
    cand[:, 30:] = np.nan  # a shader may leave the background undefined
    cand[5, 5] += 0.5
    c = compare(cand, ref, depth=depth)
    assert c.pixels == 40 * 30
    assert c.max_abs == pytest.approx(0.5)
    assert sum(b.pixels for b in c.bands.values()) == c.pixels


def test_band_masks_halo_lies_on_the_depth_step():
    h, w = 48, 64
    step_col = 30
    depth = np.full((h, w), 2.0)
    depth[:, step_col:] = 2.0 * (1 + 2 * 0.05)  # a 10 % step: above the 5 % threshold
    m = band_masks(np.ones((h, w), bool), depth=depth)
    inner = np.zeros((h, w), bool)
    inner[BORDER_PX:-BORDER_PX, BORDER_PX:-BORDER_PX] = True
    cols = np.arange(w)
    near_step = (cols >= step_col - HALO_PX) & (cols < step_col + HALO_PX)  # both sides
    expected = inner & near_step[None, :]
    assert np.array_equal(m["halo"], expected)
    # a smooth slope (2 % per pixel, below the threshold) has no halo
    slope = 2.0 * 1.02 ** np.arange(w)[None, :].repeat(h, 0)
    assert not band_masks(np.ones((h, w), bool), depth=slope)["halo"].any()


def test_band_masks_partition_the_covered_pixels_with_border_first():
    h, w = 40, 50
    depth = np.full((h, w), 1.0)
    depth[:, :3] = np.inf  # empty columns at the left: a silhouette at column 3
    depth[20:, 25:] = 1.5
    normal = np.zeros((h, w, 3))
    normal[..., 2] = 1.0
    normal[:10, 30:40] = [0.99, 0.0, 0.1]  # n . v = 0.1 < 0.2: grazing
    normal[:10, 30:40] /= np.linalg.norm(normal[:10, 30:40], axis=-1, keepdims=True)
    covered = np.isfinite(depth)
    m = band_masks(covered, depth=depth, normal=normal)
    assert list(m) == list(BANDS)
    stack = np.stack(list(m.values()))
    assert np.array_equal(stack.sum(0), covered.astype(int))  # disjoint, union = covered
    assert m["border"][:, 3].all() and not m["halo"][:, 3].any()  # border wins at the edge
    assert m["grazing"][BORDER_PX:10, 30:40].all()
    assert not m["grazing"][20:30, 10:20].any()
    assert m["halo"][20:30, 25 - HALO_PX: 25 + HALO_PX].all()
    assert GRAZING_COS == 0.2


def test_compare_grazing_band_uses_the_per_pixel_view_vector():
    cam = Camera(64, 48, fov_y_deg=90.0)
    # a fronto-parallel plane: n = +z; the view vector -dir deviates from it towards the
    # corners (up to ~50 degrees at 90 degrees fov), but n . v stays above 0.2 everywhere
    gb = gbuffer_from_depth(np.full(cam.shape, 2.0), cam)
    ref = np.zeros(cam.shape)
    c = compare(1.0 - ref, ref, depth=gb.depth, normal=gb.normal, camera=cam)
    assert c.bands["grazing"].pixels == 0
    # a normal tilted 70 degrees to the right: grazing where the view ray leans left enough
    tilt = math.radians(70.0)
    normal = np.broadcast_to([math.sin(tilt), 0.0, math.cos(tilt)], cam.shape + (3,))
    c = compare(1.0 - ref, ref, depth=gb.depth, normal=normal, camera=cam)
    v = -cam.pixel_directions_eye()
    cos = (v @ np.array([math.sin(tilt), 0.0, math.cos(tilt)])) / np.linalg.norm(v, axis=-1)
    expected = (cos < GRAZING_COS)[BORDER_PX:-BORDER_PX, BORDER_PX:-BORDER_PX].sum()
    assert 0 < c.bands["grazing"].pixels == expected
    # the same through eye-space positions
    c2 = compare(1.0 - ref, ref, depth=gb.depth, normal=normal, position=gb.position)
    assert c2.bands["grazing"].pixels == expected


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(candidate=np.zeros((4, 5))), r"candidate has shape \(4, 5\)"),
        (dict(candidate_is="ao"), "candidate_is"),
        (dict(depth=np.ones((3, 3))), "depth must have shape"),
        (dict(normal=np.ones((8, 8))), "normal must have shape"),
        (dict(reference_stderr=np.ones((2, 2))), "reference_stderr has shape"),
        (dict(candidate=np.array(["a"] * 64).reshape(8, 8)), "candidate must be a real numeric"),
    ],
)
def test_compare_bad_input_names_the_argument(kwargs, match):
    args = dict(candidate=np.zeros((8, 8)), reference=np.zeros((8, 8)))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        compare(args.pop("candidate"), args.pop("reference"), **args)


def test_compare_nan_in_candidate_says_how_many_and_where():
    cand = np.zeros((8, 8))
    cand[3, 5] = cand[6, 1] = np.nan
    with pytest.raises(ValueError, match=r"2 non-finite .*NaN: 2.*\[y=3, x=5\]"):
        compare(cand, np.zeros((8, 8)))


def test_comparison_to_dict_is_json_and_table_lists_every_band():
    ref = _reference((30, 30))
    c = compare(ref, ref, reference_stderr=np.full(ref.shape, 0.01), depth=np.ones(ref.shape),
                candidate_is="occlusion")
    d = json.loads(json.dumps(c.to_dict(), allow_nan=False))
    assert d["psnr"] == "inf" and d["bands"]["halo"]["rmse"] is None  # an empty band
    assert set(d["bands"]) == set(BANDS)
    lines = c.table().splitlines()
    assert [ln.split()[0] for ln in lines[1:]] == ["all", *BANDS]


def test_matching_reference_pairs_hbao_settings_with_the_estimand():
    p = matching_reference(HBAOParams(radius=0.7, attenuation=False))
    assert (p.weighting, p.radius, p.falloff, p.target, p.layer) == ("uniform", 0.7, "none", "heightfield", 0)
    p = matching_reference({"radius": 2, "layer": 1}, samples=64)
    assert (p.falloff, p.target, p.layer, p.samples, p.radius) == ("quadratic", "mesh", 1, 64, 2.0)
    assert matching_reference().radius == HBAOParams().radius
    with pytest.raises(ValueError, match="radius"):
        matching_reference({"radius": -1.0})
    with pytest.raises(ValueError, match="samples"):
        matching_reference(samples=0)


def test_compare_result_compares_every_occlusion_output_on_the_view():
    scene = ssao_ref.builtin_scene("corner").with_size(32, 24)
    hb = {"radius": 0.3, "angle_bias_deg": 0.0}
    ref = {f: getattr(matching_reference(hb, samples=32), f)
           for f in ("weighting", "radius", "falloff", "target", "samples")}
    r = ssao_ref.render(scene, effects={"gbuffer": {"guard_band": 4}, "hbao": hb, "blur": None,
                                        "reference": ref})
    out = compare_result(r)
    assert sorted(out) == ["blur", "hbao"]
    direct = compare(r["hbao_occlusion"], r["reference_occlusion"],
                     reference_stderr=r["reference_stderr"], depth=r["depth"],
                     normal=r["normal"], position=r["position"], candidate_is="occlusion")
    assert out["hbao"].rmse == pytest.approx(direct.rmse, rel=1e-12)
    assert out["hbao"].pixels == np.isfinite(r["depth"][0]).sum()
    assert out["hbao"].bands["grazing"].pixels == direct.bands["grazing"].pixels
    with pytest.raises(ValueError, match="'reference' stage"):
        compare_result({"gbuffer": r.values["gbuffer"]})


def test_compare_result_layer_must_exist_in_the_gbuffer():
    scene = ssao_ref.builtin_scene("corner").with_size(16, 12)
    r = ssao_ref.render(scene, effects={"hbao": None, "reference": {"samples": 8}})
    assert compare_result(r, layer=0)["hbao"].pixels > 0
    with pytest.raises(ValueError, match="reference layer must be <= 0"):
        compare_result(r, layer=1)
