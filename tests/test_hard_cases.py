"""Every kernel on every case of the hard-case catalogue: finite outputs, occlusion in [0, 1],
0 on empty pixels, and the G-buffer invariants."""

import warnings

import numpy as np
import pytest

from ssao_ref import (
    DegenerateTriangleWarning,
    cross_bilateral,
    gbuffer_from_depth,
    gtao,
    hbao,
    hbao_plus,
    rasterize,
    reference_ao,
)
from ssao_ref.testing.hard_cases import CATALOGUE, by_name
from ssao_ref.testing.invariants import check_gbuffer


def check_occlusion(occ, covered):
    assert np.isfinite(occ).all(), "occlusion has NaN or inf"
    assert occ.min() >= 0.0 and occ.max() <= 1.0, (occ.min(), occ.max())
    assert (occ[~covered] == 0).all(), "empty pixels must have occlusion 0"


@pytest.fixture(scope="module", params=CATALOGUE, ids=lambda c: c.name)
def case(request):
    mesh, camera = request.param.build()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateTriangleWarning)
        gb = rasterize(mesh, camera, layers=2)
    return request.param, mesh, camera, gb


def test_hard_case_gbuffer_invariants(case):
    _, _, _, gb = case
    check_gbuffer(gb)


@pytest.mark.parametrize("jitter", [False, True])
def test_hard_case_hbao_is_stable(case, jitter):
    _, _, _, gb = case
    occ = hbao(gb, radius=0.3, directions=4, steps=4, jitter=jitter)
    check_occlusion(occ, gb.face[0] >= 0)


@pytest.mark.parametrize("variant", ["exact", "xegtao"])
def test_hard_case_gtao_is_stable(case, variant):
    _, _, _, gb = case
    covered = gb.face[0] >= 0
    r = gtao(gb, radius=0.3, slices=2, steps=4, variant=variant)
    check_occlusion(r.occlusion, covered)
    assert np.isfinite(r.bent_normal).all(), "bent normal has NaN or inf"
    length = np.linalg.norm(r.bent_normal, axis=-1)
    # unit where covered (float32 normalisation: a few ulps), zero where empty
    assert np.all(np.abs(length[covered] - 1.0) < 1e-5), length[covered].min()
    assert (r.bent_normal[~covered] == 0).all()


def test_hard_case_hbao_plus_is_stable(case):
    _, _, _, gb = case
    check_occlusion(hbao_plus(gb, radius=0.3, directions=4, steps=4), gb.face[0] >= 0)


def test_hard_case_hbao_from_its_own_depth_buffer(case):
    """The same through gbuffer_from_depth: normals from derivatives of a hard depth buffer."""
    _, _, camera, gb = case
    g2 = gbuffer_from_depth(gb.depth[0], camera)
    check_gbuffer(g2)
    check_occlusion(hbao(g2, radius=0.3, directions=4, steps=4), gb.face[0] >= 0)


@pytest.mark.parametrize("weighting", ["cosine", "uniform"])
def test_hard_case_reference_is_stable(case, weighting):
    hard, mesh, _, gb = case
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ref = reference_ao(mesh, gb, radius=0.5, samples=16, weighting=weighting)
    # like the rasterizer, the reference drops triangles with non-finite vertices, warning once
    dropped = [w for w in caught if issubclass(w.category, DegenerateTriangleWarning)]
    assert len(dropped) == (1 if hard.name == "degenerate-triangles" else 0)
    covered = gb.face[0] >= 0
    check_occlusion(ref.occlusion, covered)
    assert np.isfinite(ref.stderr).all() and (ref.stderr >= 0).all()
    assert (ref.samples[~covered] == 0).all() and (ref.samples[covered] > 0).all()


def test_hard_case_reference_heightfield_is_stable(case):
    _, mesh, _, gb = case
    ref = reference_ao(mesh, gb, radius=0.5, samples=16, weighting="uniform", target="heightfield")
    check_occlusion(ref.occlusion, gb.face[0] >= 0)


@pytest.mark.parametrize("separable", [False, True])
def test_hard_case_cross_bilateral_is_stable(case, separable):
    _, _, _, gb = case
    covered = gb.face[0] >= 0
    occ = hbao(gb, radius=0.3, directions=4, steps=4)
    out = cross_bilateral(occ, gb.depth[0], radius=3, sigma_spatial=1.5, range="step",
                          depth_threshold=0.05, separable=separable)
    check_occlusion(out, covered)


def test_hard_case_catalogue_names_are_unique_and_described():
    names = [c.name for c in CATALOGUE]
    assert len(set(names)) == len(names) >= 10
    assert all(c.why for c in CATALOGUE)
    assert by_name("thin-rods").name == "thin-rods"
    with pytest.raises(ValueError, match="unknown hard case"):
        by_name("nope")


def test_hard_case_empty_view_is_empty_and_degenerates_warn():
    mesh, camera = by_name("empty-view").build()
    assert (rasterize(mesh, camera).face == -1).all()
    mesh, camera = by_name("degenerate-triangles").build()
    with pytest.warns(DegenerateTriangleWarning, match="dropped 5 degenerate"):
        rasterize(mesh, camera)
