"""Invariants every G-buffer must satisfy; each raises AssertionError with what failed."""

from __future__ import annotations

import numpy as np

__all__ = ["check_gbuffer"]


def check_gbuffer(gbuffer, *, normal_tol: float = 1e-5) -> None:
    """Assert the G-buffer conventions of DESIGN.md.

    - ``face == -1`` exactly where ``depth`` is ``inf`` (or everywhere, for a G-buffer made from
      someone else's depth buffer, whose faces are unknown); position and normal NaN there;
    - no NaN anywhere in a covered pixel; depth positive;
    - ``position.z == -depth`` and ``position = direction * depth``;
    - normals are unit and face the camera (``n . -position >= 0``);
    - layers are front to back: ``depth[k] <= depth[k+1]`` where both are covered, and a pixel
      empty in layer k is empty in every later layer.
    """
    d, p, n, f = gbuffer.depth, gbuffer.position, gbuffer.normal, gbuffer.face
    covered = np.isfinite(d)
    faces_unknown = bool((f == -1).all())
    assert faces_unknown or np.array_equal(covered, f >= 0), "face must be -1 exactly where depth is inf"
    assert not np.isnan(d).any(), "depth has NaN"
    assert (d[covered] > 0).all(), "depth must be positive"
    assert np.isinf(d[~covered]).all() and (d[~covered] > 0).all(), "empty depth must be +inf"
    assert np.isnan(p[~covered]).all() and np.isnan(n[~covered]).all(), "empty pixels must be NaN"
    assert np.isfinite(p[covered]).all() and np.isfinite(n[covered]).all(), "NaN in a covered pixel"
    assert np.array_equal(p[covered][:, 2], -d[covered]), "position.z must equal -depth"
    dirs = gbuffer.camera.pixel_directions_eye(p.dtype, writeable=False)
    expected = np.broadcast_to(dirs, p.shape)[covered] * d[covered][:, None]
    # two float32 roundings (direction, product) on each side: at most 2 ulp apart
    np.testing.assert_allclose(p[covered], expected, rtol=2.0**-22, atol=0)
    length = np.linalg.norm(n[covered].astype(np.float64), axis=-1)
    assert np.all(np.abs(length - 1) < normal_tol), "normals must be unit"
    facing = -np.einsum("ij,ij->i", n[covered].astype(np.float64), dirs.astype(np.float64)[np.nonzero(covered)[1:]])
    assert (facing >= -normal_tol).all(), "normals must face the camera"
    if d.shape[0] > 1:
        both = covered[1:] & covered[:-1]
        assert (d[1:][both] >= d[:-1][both]).all(), "layers must be front to back"
        assert not (covered[1:] & ~covered[:-1]).any(), "a layer covers a pixel the previous one does not"
