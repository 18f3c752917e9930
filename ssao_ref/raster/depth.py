"""G-buffers from someone else's depth buffer: depth conventions and normals from derivatives."""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_float_array, check_choice, check_no_nan, count_and_first
from ..scene.camera import Camera
from .gbuffer import GBuffer

__all__ = ["gbuffer_from_depth", "DEPTH_KINDS", "linear_depth"]

#: The depth conventions :func:`gbuffer_from_depth` reads.
DEPTH_KINDS = ("linear", "eye_z", "window", "window_reversed")


def linear_depth(depth, camera: Camera, *, kind: str = "linear") -> np.ndarray:
    """Positive linear eye depth (``inf`` where empty) from a depth buffer of the given kind.

    See :func:`gbuffer_from_depth` for the kinds. Validates like it; returns float32 unless
    ``depth`` is float64.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a Camera, got {type(camera).__name__}")
    check_choice(kind, "kind", DEPTH_KINDS)
    d = as_float_array(depth, "depth")
    if d.ndim != 2 or d.shape != camera.shape:
        raise ValueError(f"depth must have shape {camera.shape} (the camera's), got {d.shape}")
    check_no_nan(d, "depth")
    dtype = d.dtype
    d64 = d.astype(np.float64)
    n, f = camera.near, camera.far
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == "linear":
            bad = ~(d64 > 0)  # -inf, 0 and negative depths
            what = "> 0 (inf marks empty pixels)"
            z = d64
        elif kind == "eye_z":
            bad = ~(d64 < 0)
            what = "< 0 (z_eye; -inf marks empty pixels)"
            z = -d64
        else:
            win = d64 if kind == "window" else 1.0 - d64
            bad = ~((d64 >= 0.0) & (d64 <= 1.0))
            what = "in [0, 1]"
            # OpenGL: z_ndc = 2 d - 1 and z_ndc = (f + n)/(f - n) - 2 f n / ((f - n) z), so
            # z = 2 f n / ((f + n) - (f - n) z_ndc); far = inf: z = 2 n / (1 - z_ndc).
            z_ndc = 2.0 * win - 1.0
            if math.isinf(f):
                z = 2.0 * n / (1.0 - z_ndc)
            else:
                z = 2.0 * f * n / ((f + n) - (f - n) * z_ndc)
            z = np.where(win >= 1.0, np.inf, z)  # the far plane / cleared value is empty
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(
            f"depth of kind {kind!r} must be {what}; {count} pixel(s) are not, the first is "
            f"{d[first]!r} at index {first}"
        )
    return z.astype(dtype)


def gbuffer_from_depth(depth, camera: Camera, *, kind: str = "linear") -> GBuffer:
    """A one-layer G-buffer from a depth buffer, with normals from position derivatives.

    Parameters
    ----------
    depth : (H, W) float array
        The depth buffer, ``(H, W) = camera.shape``. NaN anywhere is refused.
    camera : Camera
        The camera it was rendered with (its ``near`` and ``far`` for the window kinds).
    kind : {"linear", "eye_z", "window", "window_reversed"}
        ``"linear"``: positive linear eye depth ``-z_eye``, ``inf`` where empty.
        ``"eye_z"``: ``z_eye`` itself (negative), ``-inf`` where empty.
        ``"window"``: OpenGL window depth in ``[0, 1]`` for the camera's near and far
        (``glDepthRange(0, 1)``, the ``gluPerspective`` projection of :attr:`Camera.ndc_from_eye`);
        1 (the far plane, the cleared value) is empty.
        ``"window_reversed"``: reversed-Z, ``1 - window depth``: near is 1, far and empty 0.

    Returns
    -------
    GBuffer
        One layer: ``depth`` (1, H, W) linear (float32 unless ``depth`` is float64),
        ``position`` from :meth:`Camera.unproject`, ``normal`` from derivatives, ``face`` -1.

    Notes
    -----
    Normals follow the lecture's "use dFdx()/dFdy() functions on position" (slide "Tangent plane
    implied by per-pixel normal"), with one change that matters at silhouettes: a GPU's
    ``dFdx`` differences a 2x2 quad blindly, so a pixel next to a depth discontinuity gets a
    tangent that spans the gap and a bogus normal. Here, per axis, the neighbour (left or right;
    up or down) whose depth differs least from the pixel's is used (a one-sided difference),
    so each pixel's tangents stay on its own surface as long as one neighbour per axis does.
    Neighbours outside the image or empty are not used; a pixel with no usable neighbour on an
    axis (an isolated pixel, a one-pixel-wide line) gets the normal facing the camera,
    ``-dir / |dir|``. ``N = T_x x T_y`` normalised, turned to face the camera
    (``N . P < 0``). Exact on planes: the one-sided differences of points on a plane lie in it.

    The window kinds are converted in float64; a float32 window depth keeps only ~24 bits, so
    far depths come back with the precision the buffer had (relative error ~
    ``2**-24 z / near``).

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref import Camera
    >>> from ssao_ref.raster.depth import gbuffer_from_depth
    >>> gb = gbuffer_from_depth(np.full((4, 6), 2.0, dtype=np.float32), Camera(6, 4))
    >>> (gb.normal[0, 2, 3].round(6) + 0.0).tolist()  # + 0.0 turns -0.0 into 0.0
    [0.0, 0.0, 1.0]
    """
    z = linear_depth(depth, camera, kind=kind)
    dtype = z.dtype
    pos = camera.unproject(z)  # NaN where empty
    normal = _normals_from_positions(pos.astype(np.float64), z.astype(np.float64), camera)
    return GBuffer(
        depth=z[None],
        position=pos[None].astype(dtype, copy=False),
        normal=normal[None].astype(dtype),
        face=np.full((1,) + z.shape, -1, dtype=np.int32),
        camera=camera,
    )


def _one_sided(pos: np.ndarray, z: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Tangent along ``axis`` (+1 pixel) from the neighbour with the smaller depth difference.

    Returns the tangent ``(H, W, 3)`` and whether one was found ``(H, W)``.
    """
    inf = np.inf
    fwd = np.full(z.shape, inf)
    bwd = np.full(z.shape, inf)
    tf = np.zeros(pos.shape)
    tb = np.zeros(pos.shape)
    sl = [slice(None)] * 2
    lo, hi = list(sl), list(sl)
    lo[axis], hi[axis] = slice(0, -1), slice(1, None)
    lo, hi = tuple(lo), tuple(hi)
    with np.errstate(invalid="ignore"):
        dz = np.abs(z[hi] - z[lo])  # inf - inf -> nan where both empty
    dz = np.where(np.isfinite(dz), dz, inf)
    fwd[lo] = dz  # pixel i uses i+1
    bwd[hi] = dz  # pixel i uses i-1
    tf[lo] = pos[hi] - pos[lo]
    tb[hi] = pos[hi] - pos[lo]
    use_f = fwd <= bwd
    t = np.where(use_f[..., None], tf, tb)
    found = np.isfinite(np.minimum(fwd, bwd))
    return t, found


def _normals_from_positions(pos: np.ndarray, z: np.ndarray, camera: Camera) -> np.ndarray:
    covered = np.isfinite(z)
    tx, fx = _one_sided(pos, z, axis=1)  # +x pixel
    ty, fy = _one_sided(pos, z, axis=0)  # +y pixel (down the image)
    n = np.cross(tx, ty)
    length = np.linalg.norm(n, axis=-1)
    ok = covered & fx & fy & (length > 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / length[..., None]
    dirs = camera.pixel_directions_eye(np.float64)
    view = -dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)
    n = np.where(ok[..., None], n, view)
    # face the camera: N . P < 0, i.e. N . view > 0
    flip = np.sum(n * view, axis=-1) < 0
    n[flip] *= -1.0
    n[~covered] = np.nan
    return n
