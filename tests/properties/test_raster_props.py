"""Property tests of the rasterizer: exact fill rule, invariants on random scenes."""

import warnings

import numpy as np
import trimesh
from conftest import RASTER_TUNINGS
from hypothesis import given
from hypothesis import strategies as st

from ssao_ref import DegenerateTriangleWarning, rasterize
from ssao_ref.testing import strategies as sst
from ssao_ref.testing.invariants import check_gbuffer

#: The rasterizer's kernels (RASTER_TUNINGS in tests/conftest.py): the size-based choice,
#: every triangle as a fragment list, every triangle as dense boxes in bands of 16 or of 1 row.
KERNELS = st.sampled_from([RASTER_TUNINGS[k] for k in ("default", "fragments", "dense", "dense-rows-1")])


@given(sst.planar_triangulations(), KERNELS)
def test_fill_rule_covers_every_pixel_of_a_plane_exactly_once(case, kernel):
    mesh, camera = case
    gb = rasterize(mesh, camera, layers=2, tuning=kernel)
    check_gbuffer(gb)
    # the triangulated plane fills the view: none missed ...
    assert (gb.face[0] >= 0).all(), f"{(gb.face[0] < 0).sum()} pixels missed"
    # ... and no pixel covered twice by two triangles sharing an edge
    assert (gb.face[1] < 0).all(), f"{(gb.face[1] >= 0).sum()} pixels covered twice"


@given(
    st.integers(1, 6).map(lambda s: 2**s),  # grid spacing in pixels
    st.integers(8, 40),
    st.booleans(),
    KERNELS,
)
def test_fill_rule_on_a_pixel_aligned_grid(spacing, size, diagonal_flip, kernel):
    """Vertices exactly on pixel centres and edges through rows of centres: the worst case."""
    from ssao_ref import Camera

    cam = Camera(size, size, fov_y_deg=60.0)
    # a fronto-parallel plane at depth 1 whose vertices project onto pixel centres, from
    # -spacing to beyond the far edge: the pixel rays of a camera with a guard band of 2
    # spacings, whose pixel (y + pad, x + pad) is the camera's pixel (y, x)
    pad = 2 * spacing
    dirs = cam.with_guard_band(pad).pixel_directions_eye(writeable=False)
    n = size // spacing + 3
    idx = np.arange(-1, n - 1) * spacing + pad
    X, Y = np.meshgrid(dirs[pad, idx, 0], dirs[idx, pad, 1])
    vertices = np.stack([X.ravel(), Y.ravel(), -np.ones(X.size)], axis=1)
    faces = []
    for r in range(n - 1):
        for c in range(n - 1):
            a, b, d, e = r * n + c, r * n + c + 1, (r + 1) * n + c, (r + 1) * n + c + 1
            faces += [[a, b, e], [a, e, d]] if diagonal_flip else [[a, b, d], [b, e, d]]
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    gb = rasterize(mesh, cam, layers=2, tuning=kernel)
    # the grid spans the image from pixel -spacing+0.5 to beyond the far edge
    assert (gb.face[0] >= 0).all()
    assert (gb.face[1] < 0).all()


@given(sst.triangle_soups(), sst.cameras(), st.integers(1, 4))
def test_rasterize_invariants_on_random_soups(mesh, camera, layers):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DegenerateTriangleWarning)
        gb = rasterize(mesh, camera, layers=layers)
    check_gbuffer(gb)
    assert gb.face.max() < len(mesh.faces)


@given(sst.triangle_soups(count=st.integers(1, 20)), sst.cameras(), st.data())
def test_rasterize_survives_nan_and_degenerate_vertices(mesh, camera, data):
    v = mesh.vertices.copy()
    f = mesh.faces.copy()
    k = data.draw(st.integers(0, len(f) - 1))
    kind = data.draw(st.sampled_from(["nan", "inf", "repeat", "collinear"]))
    if kind == "nan":
        v[f[k, 0], 1] = np.nan
    elif kind == "inf":
        v[f[k, 1], 2] = np.inf
    elif kind == "repeat":
        v[f[k, 2]] = v[f[k, 0]]
    else:
        v[f[k, 2]] = 0.5 * (v[f[k, 0]] + v[f[k, 1]])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gb = rasterize(trimesh.Trimesh(v, f, process=False), camera, layers=2)
    assert any(issubclass(w.category, DegenerateTriangleWarning) for w in caught)
    check_gbuffer(gb)
    assert not (gb.face == k).any()
