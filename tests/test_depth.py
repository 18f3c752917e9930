"""Tests of ssao_ref.raster.depth.gbuffer_from_depth: the four depth kinds, NaN, normals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ssao_ref.raster.depth import gbuffer_from_depth, linear_depth
from ssao_ref.scene.camera import Camera


def sphere_on_plane_depth(cam: Camera) -> np.ndarray:
    """Analytic depth: a sphere in front of a tilted plane, some sky (inf)."""
    d = cam.pixel_directions_eye(np.float64)
    n = np.array([0.0, 1.0, 0.3]) / np.linalg.norm([0.0, 1.0, 0.3])
    p0 = np.array([0.0, -1.0, -4.0])
    with np.errstate(divide="ignore"):
        t_plane = (n @ p0) / (d @ n)
    t_plane = np.where(t_plane > 0, t_plane, np.inf)
    c, r = np.array([0.3, -0.2, -3.0]), 0.6
    a = np.sum(d * d, -1)
    b = -2 * (d @ c)
    disc = b * b - 4 * a * (c @ c - r * r)
    with np.errstate(invalid="ignore"):
        t_sph = (-b - np.sqrt(disc)) / (2 * a)
    t_sph = np.where(disc > 0, t_sph, np.inf)
    return np.minimum(t_plane, t_sph)  # depth along the axis: d has z = -1


def encode(depth: np.ndarray, cam: Camera, kind: str) -> np.ndarray:
    """The same depth as another renderer would store it (OpenGL conventions)."""
    if kind == "linear":
        return depth
    if kind == "eye_z":
        return -depth
    z_eye = -depth
    m = cam.ndc_from_eye
    with np.errstate(invalid="ignore"):
        ndc = (m[2, 2] * z_eye + m[2, 3]) / (-z_eye)
    win = np.where(np.isfinite(depth), 0.5 * ndc + 0.5, 1.0)
    return win if kind == "window" else 1.0 - win


@pytest.mark.parametrize("kind", ["linear", "eye_z", "window", "window_reversed"])
@pytest.mark.parametrize("far", [100.0, math.inf])
def test_gbuffer_from_depth_round_trips_every_kind(kind, far):
    cam = Camera(48, 36, fov_y_deg=60, near=0.5, far=far)
    depth = sphere_on_plane_depth(cam)
    assert np.isinf(depth).any() and np.isfinite(depth).mean() > 0.5
    gb = gbuffer_from_depth(encode(depth, cam, kind), cam, kind=kind)
    assert gb.layers == 1 and gb.depth.dtype == np.float64
    covered = np.isfinite(depth)
    np.testing.assert_array_equal(np.isfinite(gb.depth[0]), covered)
    # float64 window depth: z = 2fn / ((f+n) - (f-n) z_ndc) loses ~ z / near * 2**-52
    # relative; covered depths reach ~80 here, so ~ 80 / 0.5 * 2.2e-16 = 3.5e-14; 1e-12
    # leaves room
    np.testing.assert_allclose(gb.depth[0][covered], depth[covered], rtol=1e-12)
    np.testing.assert_allclose(gb.position[0][covered], cam.unproject(depth)[covered], rtol=1e-11,
                               atol=1e-12)
    assert np.isnan(gb.position[0][~covered]).all() and np.isnan(gb.normal[0][~covered]).all()
    assert (gb.face == -1).all()


def test_gbuffer_from_depth_keeps_float32():
    cam = Camera(16, 12)
    gb = gbuffer_from_depth(np.full((12, 16), 2.0, dtype=np.float32), cam)
    assert gb.depth.dtype == gb.position.dtype == gb.normal.dtype == np.float32
    gb = gbuffer_from_depth(np.full((12, 16), 2, dtype=np.int64), cam)
    assert gb.depth.dtype == np.float32


def test_gbuffer_from_depth_refuses_nan_with_count_and_location():
    cam = Camera(8, 6)
    depth = np.full((6, 8), 2.0)
    depth[1, 2] = depth[4, 0] = depth[5, 7] = np.nan
    with pytest.raises(ValueError, match=r"3 NaN.*\(1, 2\)"):
        gbuffer_from_depth(depth, cam)


@pytest.mark.parametrize(
    "kind, value",
    [("linear", -1.0), ("linear", 0.0), ("eye_z", 2.0), ("window", 1.5), ("window_reversed", -0.1)],
)
def test_gbuffer_from_depth_refuses_out_of_range_values(kind, value):
    cam = Camera(8, 6)
    depth = encode(np.full((6, 8), 2.0), cam, kind).copy()
    depth[3, 4] = value
    with pytest.raises(ValueError, match=r"1 pixel.*\(3, 4\)"):
        gbuffer_from_depth(depth, cam, kind=kind)


def test_gbuffer_from_depth_refuses_bad_arguments():
    cam = Camera(8, 6)
    with pytest.raises(ValueError, match="shape"):
        gbuffer_from_depth(np.ones((6, 7)), cam)
    with pytest.raises(ValueError, match="kind"):
        gbuffer_from_depth(np.ones((6, 8)), cam, kind="log")
    with pytest.raises(ValueError, match="camera"):
        gbuffer_from_depth(np.ones((6, 8)), None)
    with pytest.raises(ValueError, match="depth"):
        gbuffer_from_depth(np.ones((6, 8), dtype=complex), cam)


def test_gbuffer_from_depth_window_empty_values():
    cam = Camera(8, 6, near=0.1, far=10.0)
    win = np.full((6, 8), 0.5)
    win[0, 0] = 1.0
    assert np.isinf(linear_depth(win, cam, kind="window")[0, 0])
    assert np.isinf(linear_depth(1.0 - win, cam, kind="window_reversed")[0, 0])
    assert linear_depth(np.zeros((6, 8)), cam, kind="window")[0, 0] == pytest.approx(0.1)


@pytest.mark.parametrize("normal", [(0, 0, 1), (0.3, -0.2, 1), (0, 1, 0.25), (-1, 0.1, 0.4)])
def test_gbuffer_from_depth_normals_are_exact_on_planes(normal):
    cam = Camera(40, 30, fov_y_deg=70)
    d = cam.pixel_directions_eye(np.float64)
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    p0 = np.array([0.2, 0.1, -3.0])
    with np.errstate(divide="ignore"):
        t = (n @ p0) / (d @ n)
    depth = np.where(t > 0, t, np.inf)
    gb = gbuffer_from_depth(depth, cam)
    covered = np.isfinite(depth)
    got = gb.normal[0][covered]
    # facing the camera: the plane's normal or its opposite, whichever has N . P < 0
    expect = np.where((cam.unproject(depth)[covered] @ n)[:, None] < 0, n, -n)
    # differences of float64 points ~3 units apart, 1 pixel (~0.1) apart: ~1e-15 / 0.1
    np.testing.assert_allclose(got, expect, atol=1e-12)


def test_gbuffer_from_depth_normals_at_silhouettes_use_the_nearer_neighbour():
    # a box (facing the camera, depth 2) in front of a tilted floor: the pixels on both sides of
    # the silhouette must keep their own surface's normal (a central difference across the
    # gap, like a GPU's dFdx on the quad, would tilt them wildly)
    cam = Camera(40, 30, fov_y_deg=60)
    d = cam.pixel_directions_eye(np.float64)
    n_floor = np.array([0.0, 1.0, 0.4]) / np.linalg.norm([0.0, 1.0, 0.4])
    t_floor = (n_floor @ np.array([0.0, -1.0, -4.0])) / (d @ n_floor)
    depth = np.where(t_floor > 0, t_floor, np.inf)
    box = np.zeros(depth.shape, bool)
    box[10:20, 12:25] = True
    depth = np.where(box, 2.0, depth)
    gb = gbuffer_from_depth(depth, cam)
    nrm = gb.normal[0]
    # every box pixel, the rim included, faces the camera
    np.testing.assert_allclose(nrm[box], np.broadcast_to([0, 0, 1.0], nrm[box].shape), atol=1e-12)
    # every floor pixel, including those touching the box, has the floor's normal
    floor = ~box & np.isfinite(depth)
    np.testing.assert_allclose(nrm[floor], np.broadcast_to(n_floor, nrm[floor].shape), atol=1e-12)
    # the naive central difference would have been wrong right at the rim
    central = gb.position[0][15, 12] - gb.position[0][15, 10]
    assert abs(central[2]) > 0.5  # spans the gap


def test_gbuffer_from_depth_isolated_pixel_faces_the_camera():
    cam = Camera(9, 7)
    depth = np.full((7, 9), np.inf)
    depth[3, 4] = 2.0
    gb = gbuffer_from_depth(depth, cam)
    dirs = cam.pixel_directions_eye()[3, 4]
    np.testing.assert_allclose(gb.normal[0, 3, 4], -dirs / np.linalg.norm(dirs), atol=1e-12)
