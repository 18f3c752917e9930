import math

import numpy as np
import pytest

from ssao_ref import Camera


def test_camera_eye_from_world_inverts_world_from_eye():
    cam = Camera(64, 48, eye=(1.0, 2.0, 3.0), target=(-1.0, 0.5, 0.0), up=(0.0, 1.0, 0.0))
    np.testing.assert_allclose(cam.eye_from_world @ cam.world_from_eye, np.eye(4), atol=1e-12)
    # the eye maps to the origin, the target onto the -Z axis
    eye = cam.eye_from_world @ np.array([1.0, 2.0, 3.0, 1.0])
    np.testing.assert_allclose(eye[:3], 0, atol=1e-12)
    t = cam.eye_from_world @ np.array([-1.0, 0.5, 0.0, 1.0])
    assert t[2] < 0
    np.testing.assert_allclose(t[:2], 0, atol=1e-12)


def test_camera_ndc_from_eye_maps_near_and_far_to_minus_one_and_one():
    cam = Camera(64, 48, near=0.5, far=20.0)
    for depth, expected in ((0.5, -1.0), (20.0, 1.0)):
        clip = cam.ndc_from_eye @ np.array([0.0, 0.0, -depth, 1.0])
        assert clip[3] == pytest.approx(depth)
        assert clip[2] / clip[3] == pytest.approx(expected)


def test_camera_pixel_directions_hit_pixel_centres():
    cam = Camera(40, 30, fov_y_deg=70.0, eye=(0.3, -1.0, 2.0), target=(0.0, 0.0, 0.0))
    d = cam.pixel_directions_eye()
    xy = cam.project_eye(d * 3.7)
    yy, xx = np.mgrid[0:30, 0:40]
    np.testing.assert_allclose(xy[..., 0], xx + 0.5, atol=1e-9)
    np.testing.assert_allclose(xy[..., 1], yy + 0.5, atol=1e-9)
    # the top row looks up (+Y), the left column left (-X)
    assert d[0, 20, 1] > 0 and d[15, 0, 0] < 0
    # the vertical field of view spans exactly the image height
    top = math.tan(math.radians(35.0))
    assert d[0, 0, 1] + cam.pixel_size / 2 == pytest.approx(top)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_camera_unproject_gives_minus_depth_z_and_nan_for_empty(dtype):
    cam = Camera(16, 12)
    depth = np.full((12, 16), 2.5, dtype=dtype)
    depth[3, 4] = np.inf
    pos = cam.unproject(depth)
    assert pos.dtype == dtype
    assert np.isnan(pos[3, 4]).all()
    finite = np.isfinite(depth)
    np.testing.assert_allclose(pos[finite][:, 2], -2.5)


def test_camera_guard_band_keeps_inner_pixels():
    cam = Camera(64, 48, fov_y_deg=50.0, eye=(0, 1, 2), target=(0, 0, 0))
    big = cam.with_guard_band(8)
    assert (big.width, big.height, big.guard_band) == (80, 64, 8)
    np.testing.assert_allclose(
        big.pixel_directions_eye()[big.inner], cam.pixel_directions_eye(), rtol=1e-14, atol=1e-15
    )
    back = big.without_guard_band()
    assert (back.width, back.height, back.guard_band) == (64, 48, 0)
    assert back.fov_y_deg == pytest.approx(cam.fov_y_deg, rel=1e-14)
    assert cam.with_guard_band(0) is cam


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(width=0, height=10), "width"),
        (dict(width=10, height=-1), "height"),
        (dict(width=10.5, height=10), "width"),
        (dict(width=100000, height=100000), "width"),
        (dict(width=8192, height=16384), "limit"),
        (dict(width=10, height=10, fov_y_deg=180.0), "fov_y_deg"),
        (dict(width=10, height=10, fov_y_deg=float("nan")), "fov_y_deg"),
        (dict(width=10, height=10, near=1.0, far=1.0), "far"),
        (dict(width=10, height=10, near=-1.0), "near"),
        (dict(width=10, height=10, eye=(1, 1, 1), target=(1, 1, 1)), "target"),
        (dict(width=10, height=10, up=(0, 0, -1)), "up"),
        (dict(width=10, height=10, eye=(0, float("inf"), 0)), "eye"),
        (dict(width=10, height=10, eye=("1", "2", "3")), "eye must be 3 numbers"),
        (dict(width=10, height=10, up=(False, True, False)), "up must be 3 numbers"),
    ],
)
def test_camera_rejects_bad_arguments(kwargs, match):
    w = kwargs.pop("width")
    h = kwargs.pop("height")
    with pytest.raises(ValueError, match=match):
        Camera(w, h, **kwargs)


def test_camera_px_from_ndc_after_ndc_from_eye_is_project_eye():
    cam = Camera(40, 30, fov_y_deg=70.0, eye=(0.3, -1.0, 2.0), target=(0.0, 0.0, 0.0))
    p_eye = np.array([[0.2, -0.1, -1.5], [-0.4, 0.3, -3.0], [0.0, 0.0, -0.7]])
    clip = np.c_[p_eye, np.ones(3)] @ cam.ndc_from_eye.T
    ndc_xy1 = np.c_[clip[:, :2] / clip[:, 3:], np.ones(3)]
    px = ndc_xy1 @ cam.px_from_ndc.T
    np.testing.assert_allclose(px[:, :2], cam.project_eye(p_eye), rtol=1e-12)
