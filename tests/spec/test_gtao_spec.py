"""The fast GTAO kernel (:func:`ssao_ref.methods.gtao.gtao`) equals its specification
(:mod:`ssao_ref.spec.gtao`) at every pixel, to a per-pixel rounding bound.

The bound (:func:`pixel_bound`), derived:

1. **Same float64 arithmetic for every discrete decision.** Both compute in float64 from the
   G-buffer's exact values. The expressions that decide which pixel a sample reads (the slice
   basis, the screen direction, the sample distance, the offset ``t d``) are evaluated with
   the same IEEE operations in the same order (``+ - * / sqrt`` are correctly rounded in
   NumPy and in Python alike), and the pattern's ``cos``/``sin``/``**`` come from the same
   Python tables; so both read the same pixels. What remains are decisions on a sample's
   distance (``|S - P| < R_eff``, behind the eye): a sample within ``1e-9`` (relative) of the
   sphere is *unstable* and its pixel is counted and excluded (none occur in these tests;
   the count is asserted to be 0, so the exclusion cannot hide a failure).
2. **The continuous part.** The specification forms ``S - P`` from eye-space points, the
   kernel from inverse depths; each rounds every operation by at most ``u = 2**-53`` of its
   magnitude, ``|P|`` for the points, so ``cos h`` differs by at most ``~20 u |P| / |S - P|``
   (about 20 operations, cancellation ``|P| / |S - P|``). ``acos`` amplifies by
   ``1 / sqrt(1 - cos^2 h)``; ``a(h)``, the bent-normal integrals, the weights and the mean are
   1-Lipschitz in ``h`` and in each other (``|da/dh| <= 1``), and ``atan2``/``acos``/``cos``
   of libm and of NumPy differ by at most a few ulp. So the visibility differs by at most
   ``C u (1 + max over the horizons of |P| / |S - P| / sqrt(1 - cos^2 h))`` with ``C = 64``
   (20 operations per chain, three chains: the specification's, the kernel's and the
   transcendental functions, rounded up). The bent normal's normalisation divides by the
   length of the slices' sum: its bound is the visibility's over that length.
3. **The output.** The kernel rounds its float64 result once to the G-buffer's dtype: at most
   half an ulp, ``2**-24 |value|`` for float32 (0 for float64).

A test checks the bound is not vacuous: it catches a radius off by 1e-9 (relative).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from ssao_ref import builtin_scene, gbuffer_from_depth, rasterize
from ssao_ref.methods.gtao import GTAOParams, gtao
from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.scene.camera import Camera
from ssao_ref.spec import gtao as spec
from ssao_ref.spec.gtao import gtao_pixel, gtao_spec
from ssao_ref.testing import strategies as sst

U64 = 2.0**-53
C_CHAIN = 64  # part 2 of the module docstring


def as_float64(gb: GBuffer) -> GBuffer:
    return dataclasses.replace(gb, depth=gb.depth.astype(np.float64),
                               position=gb.position.astype(np.float64),
                               normal=gb.normal.astype(np.float64))


@functools.cache
def scene_gbuffer(name: str, width: int, height: int, layers: int = 1, guard_band: int = 0):
    sc = builtin_scene(name)
    cam = sc.camera.resized(width, height)
    if guard_band:
        cam = cam.with_guard_band(guard_band)
    return rasterize(sc.mesh, cam, layers=layers)


def pixel_bound(tr: spec.GTAOPixelTrace, dtype) -> tuple[float, float, bool]:
    """``(bound on |occlusion|, bound on |bent normal|, unstable)`` for one traced pixel."""
    out_round = 2.0**-24 if np.dtype(dtype) == np.float32 else 0.0
    if tr.skipped is not None:
        return out_round, out_round, False
    P_len = math.sqrt(sum(c * c for c in tr.P))
    amp, unstable = 1.0, False
    for sl in tr.slices:
        for s in sl.samples:
            if s.r is not None and abs(s.r - 1.0) < 1e-9:
                unstable = True
            if s.ignored is None and s.cos_h is not None:
                dist = s.r * tr.R_eff
                amp = max(amp, P_len / dist / math.sqrt(max(1.0 - s.cos_h**2, 1e-30)))
    occ = C_CHAIN * U64 * amp * tr.params["slices"] + out_round
    bent_sum = np.sum([sl.bent for sl in tr.slices], axis=0)
    length = float(np.linalg.norm(bent_sum))
    bent = (C_CHAIN * U64 * amp * tr.params["slices"] / length if length > 0 else 1.0) + out_round
    return occ, bent, unstable


def compare(gb: GBuffer, **params):
    """Assert the kernel equals the specification at every pixel within its bound; returns
    the largest difference of the occlusion seen."""
    res = gtao(gb, **params)
    p = GTAOParams(**params).resolved()
    assert res.occlusion.dtype == gb.depth.dtype and res.bent_normal.dtype == gb.depth.dtype
    worst, unstable_pixels = 0.0, 0
    for y, x in np.ndindex(*gb.shape):
        tr = gtao_pixel(gb, y, x, trace=True, **params)
        occ_b, bent_b, unstable = pixel_bound(tr, gb.depth.dtype)
        if unstable:
            unstable_pixels += 1
            continue
        d_occ = abs(float(res.occlusion[y, x]) - tr.value)
        d_bent = float(np.max(np.abs(res.bent_normal[y, x].astype(np.float64)
                                     - np.array(tr.bent_normal))))
        assert d_occ <= occ_b, (y, x, d_occ, occ_b, p)
        assert d_bent <= bent_b, (y, x, d_bent, bent_b, p)
        worst = max(worst, d_occ)
    assert unstable_pixels == 0
    return worst


PARAMS = [
    dict(),
    dict(jitter=False),
    dict(seed=5, slices=3, steps=5),
    dict(max_radius_px=4.0),
    dict(radius=2.0, slices=2, steps=3),
    dict(variant="xegtao"),
    dict(variant="xegtao", jitter=False, seed=2),
    dict(variant="xegtao", max_radius_px=6.0, slices=3),
    dict(variant="exact", falloff_range=0.5, sample_distribution_power=1.5),
    dict(variant="xegtao", snap_samples=False, slice_angles="view"),
]


@pytest.mark.parametrize("name", ["default", "stairs", "corner"])
@pytest.mark.parametrize("params", PARAMS, ids=[str(p) for p in PARAMS])
def test_gtao_equals_spec_on_builtin_scenes(name, params):
    compare(scene_gbuffer(name, 20, 15), **params)


@pytest.mark.parametrize("params", [dict(), dict(variant="xegtao")])
def test_gtao_equals_spec_in_float64(params):
    compare(as_float64(scene_gbuffer("default", 20, 15)), **params)


def test_gtao_equals_spec_on_a_second_layer_and_a_guard_band():
    gb = scene_gbuffer("default", 18, 14, layers=2)
    compare(gb, layer=1)
    compare(scene_gbuffer("colonnade", 18, 14, guard_band=3), variant="xegtao", seed=1)


@given(depth=sst.depth_images(height=st.integers(2, 12), width=st.integers(2, 12)),
       params=st.sampled_from(PARAMS))
def test_gtao_equals_spec_on_generated_gbuffers(depth, params):
    h, w = depth.shape
    compare(gbuffer_from_depth(depth, Camera(w, h)), **params)


def test_the_bound_is_not_vacuous():
    """A radius off by 1e-9 (relative) exceeds the bound somewhere: the bound is far below
    the effect of a real change."""
    gb = as_float64(scene_gbuffer("default", 20, 15))
    wrong = gtao(gb, radius=0.5 * (1.0 + 1e-9)).occlusion
    exceeded = 0
    for y, x in np.ndindex(*gb.shape):
        tr = gtao_pixel(gb, y, x, trace=True)
        if abs(float(wrong[y, x]) - tr.value) > pixel_bound(tr, np.float64)[0]:
            exceeded += 1
    assert exceeded > 0


def test_gtao_pixel_trace_is_plain_json_and_matches_the_value():
    gb = scene_gbuffer("default", 20, 15)
    for y, x in [(7, 10), (0, 0), (14, 19)]:
        tr = gtao_pixel(gb, y, x, trace=True, variant="xegtao")
        value, bent = gtao_pixel(gb, y, x, variant="xegtao")
        assert tr.value == value and tr.bent_normal == bent
        d = json.loads(json.dumps(tr.to_dict()))
        assert d["y"] == y and d["params"]["variant"] == "xegtao"
        if tr.skipped is None:
            assert len(d["slices"]) == tr.params["slices"]
            assert len(d["slices"][0]["samples"]) == 2 * tr.params["steps"]
            assert len(tr.rows()) == 2 * tr.params["steps"] * tr.params["slices"]


def test_gtao_spec_mask_and_errors():
    gb = scene_gbuffer("default", 12, 9)
    mask = np.zeros(gb.shape, bool)
    mask[4, 5] = True
    occ, bent = gtao_spec(gb, pixels=mask)
    assert np.count_nonzero(occ[~mask]) == 0 and np.count_nonzero(bent[~mask]) == 0
    with pytest.raises(ValueError, match="unknown GTAO parameter"):
        gtao_spec(gb, directions=4)
    with pytest.raises(ValueError, match="layer"):
        gtao_pixel(gb, 0, 0, layer=3)
    with pytest.raises(ValueError, match="x must be <="):
        gtao_pixel(gb, 0, 99)
