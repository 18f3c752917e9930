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


def test_compare_beyond_3se_allows_a_float32_candidates_rounding_where_stderr_is_0():
    # an open surface: every ray missed (reference 0, stderr 0), a float32 kernel gives 1e-7;
    # beyond only past RANGE_TOLERANCE
    from ssao_ref.oracle.metrics import RANGE_TOLERANCE

    ref, se = np.zeros((10, 10)), np.zeros((10, 10))
    cand = np.full(ref.shape, 1e-7)
    cand[:2] = 2.0 * RANGE_TOLERANCE
    c = compare(cand, ref, reference_stderr=se, candidate_is="occlusion")
    assert c.beyond_3se == pytest.approx(0.2)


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


# ------------------------------------------------------------------------------ bent normals
def _random_unit_field(shape=(40, 48), seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=shape + (3,))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _rotation(axis, angle_deg):
    """Rodrigues' rotation matrix about a unit axis."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    t = math.radians(angle_deg)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(t) * kx + (1 - math.cos(t)) * kx @ kx


def _turned(field, angle_deg, seed=1):
    """Every vector turned by exactly angle_deg about an axis perpendicular to it."""
    rng = np.random.default_rng(seed)
    axis = np.cross(field, rng.normal(size=field.shape))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    t = math.radians(angle_deg)
    # Rodrigues with k perpendicular to v: v cos t + (k x v) sin t
    return field * math.cos(t) + np.cross(axis, field) * math.sin(t)


@pytest.mark.parametrize("angle", [0.0, 0.5, 10.0, 90.0, 179.0])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compare_bent_normals_known_rotation_gives_that_angle_everywhere(angle, dtype):
    import contextlib

    from ssao_ref.oracle.metrics import CandidateWarning, compare_bent_normals

    ref = _random_unit_field()
    cand = _turned(ref, angle)
    # 179 degrees everywhere is 1 degree from the vectors reversed: named as that slip
    named = pytest.warns(CandidateWarning, match="negated") if angle > 170 else contextlib.nullcontext()
    with named:
        c = compare_bent_normals(cand.astype(dtype), ref.astype(dtype))
    # float32 inputs: each unit vector is off by <= sqrt(3) 2**-24; the angle between two such
    # vectors moves by <= 2 sqrt(3) 2**-24 rad = 1.2e-5 degrees (float64: ~1e-12); at 0 and
    # near 180 degrees atan2 keeps that accuracy (acos would lose half the digits)
    tol = 2e-5 if dtype == np.float32 else 1e-9
    for v in (c.median_deg, c.mean_deg, c.p95_deg, c.max_deg, c.rms_deg):
        assert abs(v - angle) <= tol, (v, angle)
    assert c.pixels == ref.shape[0] * ref.shape[1]
    assert np.nanmax(np.abs(c.angle_deg - angle)) <= tol


def test_compare_bent_normals_rotation_of_the_whole_field():
    # a camera-space slip: the candidate in another frame, turned 7 degrees about y: every
    # vector off by the angle between v and R v, which is 7 degrees only for v perpendicular
    # to y, and 0 along y
    from ssao_ref.oracle.metrics import compare_bent_normals

    ref = _random_unit_field(seed=3)
    rot = _rotation([0, 1, 0], 7.0)
    c = compare_bent_normals(ref @ rot.T, ref)
    sin_to_axis = np.sqrt(1 - ref[..., 1] ** 2)  # |v x y|
    # the angle between v and R v for a turn t about k: 2 asin(|v x k| sin(t / 2))
    expected = np.degrees(2 * np.arcsin(sin_to_axis * math.sin(math.radians(3.5))))
    np.testing.assert_allclose(c.angle_deg, expected, rtol=0, atol=1e-9)
    assert c.max_deg <= 7.0 + 1e-9 and c.max_deg > 6.9


def test_compare_bent_normals_bands_and_percentiles():
    from ssao_ref.oracle.metrics import BANDS, compare_bent_normals

    h, w = 40, 48
    ref = np.zeros((h, w, 3))
    ref[..., 2] = 1.0
    cand = _turned(ref, 3.0)
    depth = np.ones((h, w))
    depth[:, 24:] = 2.0  # a step: the halo band
    depth[0, 20] = np.inf  # one empty pixel
    cand[20, 30] = _turned(ref[:1, :1], 40.0)[0, 0]  # one interior outlier
    c = compare_bent_normals(cand, ref, depth=depth)
    assert set(c.bands) == set(BANDS)
    assert sum(b.pixels for b in c.bands.values()) == c.pixels == h * w - 1
    assert np.isnan(c.angle_deg[0, 20])
    assert c.bands["halo"].pixels > 0 and c.bands["interior"].pixels > 0
    assert abs(c.bands["halo"].max_deg - 3.0) < 1e-9  # the outlier is not in the halo
    assert abs(c.bands["interior"].max_deg - 40.0) < 1e-9
    assert abs(c.median_deg - 3.0) < 1e-9
    n = c.bands["interior"].pixels
    assert abs(c.bands["interior"].mean_deg - (3.0 * (n - 1) + 40.0) / n) < 1e-9
    d = c.to_dict()
    json.dumps(d)
    assert set(d["bands"]) == set(BANDS) and d["pixels"] == c.pixels
    text = c.table()
    assert text.splitlines()[0].split()[:3] == ["degrees", "count", "median"]
    assert len(text.splitlines()) == 2 + len(BANDS)


def test_compare_bent_normals_beyond_3se():
    from ssao_ref.oracle.metrics import compare_bent_normals

    ref = _random_unit_field((10, 10))
    cand = _turned(ref, 1.0)
    se = np.full((10, 10), 0.5)  # 1 degree is 2 standard errors: within 3
    se[:2] = 0.2  # 20 pixels where 1 degree is 5 standard errors
    c = compare_bent_normals(cand, ref, stderr_deg=se)
    assert c.beyond_3se == pytest.approx(0.2)
    assert compare_bent_normals(cand, ref).beyond_3se is None
    with pytest.raises(ValueError, match="stderr_deg"):
        compare_bent_normals(cand, ref, stderr_deg=-se)
    with pytest.raises(ValueError, match="stderr_deg"):
        compare_bent_normals(cand, ref, stderr_deg=se[:5])


def test_compare_bent_normals_zero_vectors_are_left_out():
    import warnings

    from ssao_ref.oracle.metrics import CandidateWarning, compare_bent_normals

    ref = _random_unit_field((8, 8))
    cand = _turned(ref, 2.0)
    ref[0, 0] = 0.0  # the reference has no bent normal there (empty, or fully occluded)
    cand[1, 1] = 0.0  # the candidate has none where the reference has one: warned
    with pytest.warns(CandidateWarning, match="zero"):
        c = compare_bent_normals(cand, ref)
    assert c.pixels == 62 and c.reference_zero == 1 and c.candidate_zero == 1
    assert np.isnan(c.angle_deg[0, 0]) and np.isnan(c.angle_deg[1, 1])
    cand[1, 1] = ref[1, 1]
    cand[0, 0] = 0.0  # both zero: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c = compare_bent_normals(cand, ref)
    assert c.pixels == 63 and c.candidate_zero == 0
    # nothing to compare: NaN figures, no crash
    c = compare_bent_normals(np.zeros((4, 4, 3)), np.zeros((4, 4, 3)))
    assert c.pixels == 0 and math.isnan(c.median_deg) and c.reference_zero == 16


def _facing_field(shape=(40, 48), seed=5):
    """Random unit vectors on the camera's side (+z in eye space), as bent normals are."""
    v = _random_unit_field(shape, seed)
    v[..., 2] = np.abs(v[..., 2]) + 0.2
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("slip, fix", [
    ("-z", "negate z"), ("-y", "negate y"), ("-y-z", "negate y and z"),
    ("negated", "point into the surface"),
    ("flipud", "flip it with np.flipud"), ("fliplr", "flip it with np.fliplr"),
])
def test_compare_bent_normals_names_another_view_space_or_a_flip(slip, fix):
    from ssao_ref.oracle.metrics import BENT_CONVENTIONS, CandidateWarning, compare_bent_normals

    ref = _facing_field()
    right = _turned(ref, 2.0)  # a correct candidate: 2 degrees off everywhere
    signs = {"-z": [1, 1, -1], "-y": [1, -1, 1], "-y-z": [1, -1, -1], "negated": [-1, -1, -1]}
    if slip in signs:
        cand = right * np.array(signs[slip], float)
    else:
        cand = getattr(np, slip)(right)
    with pytest.warns(CandidateWarning, match=fix):
        c = compare_bent_normals(cand, ref)
    assert c.convention == slip and slip in BENT_CONVENTIONS
    assert c.convention_rms_ratio[slip] < 0.1  # 2 degrees against tens of degrees
    assert c.rms_deg > 20.0  # the figures are of the candidate as given
    assert c.to_dict()["convention"] == slip


def test_compare_bent_normals_right_or_wrong_everywhere_names_no_convention():
    import warnings

    from ssao_ref.oracle.metrics import compare_bent_normals

    ref = _facing_field()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        right = compare_bent_normals(_turned(ref, 2.0), ref)
        # 100 degrees off everywhere: negated they are 80 degrees off, better, but no fit
        # (BENT_FIT_DEG), and no axis fixes them either, so no fix is named
        ref2 = _random_unit_field()
        wrong = compare_bent_normals(_turned(ref2, 100.0), ref2)
    assert right.convention == "given" and min(right.convention_rms_ratio.values()) > 2.0
    assert wrong.convention == "given" and wrong.convention_rms_ratio["negated"] < 0.9


def test_compare_bent_normals_names_texture_encoded_vectors():
    from ssao_ref.oracle.metrics import compare_bent_normals

    ref = _facing_field((6, 7))
    encoded = np.round((0.5 * ref + 0.5) * 255) / 255  # an RGB8 texture read back
    with pytest.raises(ValueError, match=r"neither unit.*decode them as 2 v - 1"):
        compare_bent_normals(encoded, ref)
    decoded = 2 * encoded - 1
    decoded /= np.linalg.norm(decoded, axis=-1, keepdims=True)
    assert compare_bent_normals(decoded, ref).max_deg < 1.0
    with pytest.raises(ValueError, match="neither unit") as exc:  # long vectors: no such hint
        compare_bent_normals(ref * 1.5, ref)
    assert "decode" not in str(exc.value)


def test_compare_bent_normals_bad_input():
    from ssao_ref.oracle.metrics import UNIT_TOLERANCE, compare_bent_normals

    ref = _random_unit_field((6, 7))
    with pytest.raises(ValueError, match=r"candidate has shape \(6, 6, 3\)"):
        compare_bent_normals(ref[:, :6], ref)
    with pytest.raises(ValueError, match=r"reference must be an \(H, W, 3\)"):
        compare_bent_normals(ref[..., 0], ref[..., 0])
    bad = ref.copy()
    bad[2, 3] = np.nan
    with pytest.raises(ValueError, match=r"candidate has 1 non-finite vector.*\[y=2, x=3\]"):
        compare_bent_normals(bad, ref)
    with pytest.raises(ValueError, match="reference has 1 non-finite"):
        compare_bent_normals(ref, bad)
    # ... unless the pixel is not covered
    depth = np.ones((6, 7))
    depth[2, 3] = np.inf
    assert compare_bent_normals(bad, ref, depth=depth).pixels == 41
    long = ref.copy()
    long[4, 5] *= 1 + 2 * UNIT_TOLERANCE
    with pytest.raises(ValueError, match=r"neither unit.*\[y=4, x=5\]"):
        compare_bent_normals(long, ref)
    near = ref.copy()
    near[4, 5] *= 1 + 0.5 * UNIT_TOLERANCE  # an 8-bit encoding's error: accepted, normalised
    assert compare_bent_normals(near, ref).max_deg <= 1e-6
    with pytest.raises(ValueError, match="real numeric"):
        compare_bent_normals(ref.astype(str), ref)
    with pytest.raises(ValueError, match="covered"):
        compare_bent_normals(ref, ref, covered=np.ones((6, 7)))


def test_compare_bent_normals_of_the_reference_on_a_scene():
    # the reference against itself with another seed: the angles are its own noise, so the
    # fraction beyond 3 standard errors is small (the 8-replicate rms error bar: P(F(2, 14) >
    # 9) = 0.3% per pixel for independent errors; two noisy estimates add their variances, so
    # against 3 of one stderr the expected fraction is P(F(2, 14) > 4.5) = 3.1%; 10% leaves
    # room for the F tail's dependence on the angle's anisotropy)
    from ssao_ref.oracle.metrics import compare_bent_normals

    scene = ssao_ref.builtin_scene("default").with_size(32, 24)
    gb = ssao_ref.rasterize(scene.mesh, scene.camera)
    a = ssao_ref.reference_ao(scene.mesh, gb, samples=256, bent_normal=True, seed=0)
    b = ssao_ref.reference_ao(scene.mesh, gb, samples=256, bent_normal=True, seed=1)
    c = compare_bent_normals(b.bent_normal, a.bent_normal, stderr_deg=a.bent_normal_stderr_deg,
                             depth=gb.depth, normal=gb.normal, camera=gb.camera)
    assert c.pixels == int(np.isfinite(gb.depth[0]).sum()) - c.reference_zero
    assert c.beyond_3se < 0.10, c.table()
    # and against the plain normal, the bent normal differs where the scene occludes
    d = compare_bent_normals(gb.normal[0].astype(float), a.bent_normal, depth=gb.depth)
    assert d.p95_deg > 5.0


def test_compare_bent_result_finds_bent_normal_outputs():
    import types

    from ssao_ref.oracle.metrics import compare_bent_result

    scene = ssao_ref.builtin_scene("corner").with_size(20, 15)
    r = ssao_ref.render(scene, effects={"reference": {"samples": 16, "bent_normal": True}})
    ref = r.values["reference"].reference
    turned = _turned(np.where(np.linalg.norm(ref.bent_normal, axis=-1, keepdims=True) > 0,
                              ref.bent_normal, [0.0, 0.0, 1.0]), 5.0)
    turned[~np.isfinite(r.values["gbuffer"].gbuffer.depth[0])] = 0.0
    mine = types.SimpleNamespace(bent_normal=turned)
    out = compare_bent_result({**r.values, "mine": mine, "other": types.SimpleNamespace()})
    assert list(out) == ["mine"]
    assert abs(out["mine"].median_deg - 5.0) < 1e-9 and abs(out["mine"].max_deg - 5.0) < 1e-9
    assert compare_bent_result(r) == {}  # no stage gives bent normals
    plain = ssao_ref.render(scene, effects={"reference": {"samples": 16}})
    with pytest.raises(ValueError, match="bent_normal = true"):
        compare_bent_result({**plain.values, "mine": mine})
