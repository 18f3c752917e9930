"""G-buffers from someone else's depth buffer: depth conventions and normals from derivatives."""

from __future__ import annotations

import math
import warnings

import numpy as np

from .._validation import as_float_array, check_choice, check_no_nan, count_and_first
from ..scene.camera import Camera
from .gbuffer import GBuffer

__all__ = [
    "gbuffer_from_depth",
    "DEPTH_KINDS",
    "EMPTY_MARKERS",
    "ARITH_ULPS",
    "FarDepthWarning",
    "DepthKindWarning",
    "linear_depth",
    "depth_error_bound",
    "normal_error_bound_deg",
]

#: The depth conventions :func:`gbuffer_from_depth` reads.
DEPTH_KINDS = ("linear", "eye_z", "window", "window_reversed")

#: What marks an empty pixel of a linear depth buffer, besides ``inf``: nothing more, or the
#: camera's far distance (a cleared linear buffer often holds ``far``).
EMPTY_MARKERS = ("inf", "far")

#: The GPU's own arithmetic on a depth value before it is stored (the division by w, the
#: interpolation across the triangle, the shader's own float32 work), in float32 ulps of the
#: value. The storage adds a whole step of its own (GL allows a conversion to a fixed-point or
#: smaller float format to truncate rather than round). The vertex transform's error depends on
#: the mesh, so :func:`ssao_ref.reference.surface.mesh_surface` adds it.
ARITH_ULPS = 4.0

#: A linear buffer whose covered pixels sit at ``far`` for more than this fraction is taken to
#: mark empty pixels with ``far`` (a warning says so and how to declare it).
_FAR_MAJORITY = 0.5

#: Relative slack of the near-plane and far-value tests: float32 rounding of the stored depth.
_REL_SLACK = 1e-6


#: A linear buffer whose covered values all lie in [0.5, 1), not all equal (a plane), with a
#: median of at least 0.9, for a camera reaching at least 4 units, looks like window depth:
#: that is above 0.5 beyond twice the near distance and above 0.9 beyond ten times it, where
#: most of a scene lies. Values of exactly 1.0 are left out of the test: they are what a
#: window depth buffer is cleared to (its empty pixels), which a linear read counts as
#: covered at depth 1.
_WINDOW_LIKE = (0.5, 0.9, 4.0)


class DepthKindWarning(UserWarning):
    """A depth buffer's values look like another kind than the one it was read as."""


class FarDepthWarning(UserWarning):
    """Most of a linear depth buffer sits at the camera's far distance (an empty marker?)."""


def linear_depth(depth, camera: Camera, *, kind: str = "linear", empty: str = "inf") -> np.ndarray:
    """Positive linear eye depth (``inf`` where empty) from a depth buffer of the given kind.

    Validates like :func:`gbuffer_from_depth`.

    Parameters
    ----------
    depth : (H, W) float array
        The depth buffer, ``(H, W) = camera.shape``; NaN is refused.
    camera : Camera
        The camera it was rendered with (its ``near`` and ``far`` for the window kinds).
    kind : {"linear", "eye_z", "window", "window_reversed"}
        How the buffer stores depth (as in :func:`gbuffer_from_depth`).
    empty : {"inf", "far"}
        For linear kinds, what marks an empty pixel besides ``inf``: ``"far"`` also takes
        the camera's far distance as empty.

    Returns
    -------
    (H, W) ndarray
        ``-z_eye`` (> 0, ``inf`` where empty), float32 unless ``depth`` is float64.
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a Camera, got {type(camera).__name__}")
    check_choice(kind, "kind", DEPTH_KINDS)
    check_choice(empty, "empty", EMPTY_MARKERS)
    if empty == "far" and kind not in ("linear", "eye_z"):
        raise ValueError(f"empty='far' is for linear depth; a {kind!r} buffer marks empty pixels "
                         "with its far value already")
    if empty == "far" and math.isinf(camera.far):
        raise ValueError("empty='far' needs a finite camera far distance, got far=inf")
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
    if kind in ("linear", "eye_z"):
        z = _linear_checks(z, d, camera, kind, empty)
    return z.astype(dtype)


def _linear_checks(z, d, camera, kind, empty):
    """A linear buffer's slips: depths nearer than ``near`` (window depth passed as linear?)
    and ``far`` as the empty marker (declared with ``empty='far'``, or warned about)."""
    n, f = camera.near, camera.far
    finite = np.isfinite(z)
    near_bad = finite & (z < n * (1.0 - _REL_SLACK))
    if near_bad.any():
        count, first = count_and_first(near_bad)
        hint = (" (all of them in [0, 1]: is it window depth? pass kind='window', on the command "
                "line --kind window)" if (d[finite] >= 0).all() and (np.abs(d[finite]) <= 1).all()
                else "")
        raise ValueError(
            f"depth of kind {kind!r}: {count} pixel(s) are nearer than the camera's near plane "
            f"(near={n:g}), the first is {d[first]!r} at index {first}{hint}"
        )
    zc = z[finite]
    cleared = int(np.count_nonzero(zc == 1.0))  # a window buffer's clear value, if it is one
    zc = zc[zc != 1.0] if cleared else zc
    if (zc.size and zc.min() >= _WINDOW_LIKE[0] and zc.max() < 1.0 and zc.max() > zc.min()
            and np.median(zc) >= _WINDOW_LIKE[1] and f >= _WINDOW_LIKE[2]):
        also = (f" and {cleared} at exactly 1.0 (a window buffer's clear value, counted here "
                "as covered at depth 1; or a surface exactly 1 unit away)" if cleared else "")
        warnings.warn(
            f"depth of kind {kind!r}: every covered pixel lies in [{zc.min():.3g}, "
            f"{zc.max():.3g}]{also} while the camera reaches {f:g}: is it window depth? pass "
            "kind='window' (on the command line --kind window)",
            DepthKindWarning,
            stacklevel=4,
        )
    if math.isinf(f):
        return z
    at_far = finite & (np.abs(z - f) <= _REL_SLACK * f)
    if empty == "far":
        return np.where(at_far, np.inf, z)
    covered = int(finite.sum())
    if covered and at_far.sum() > _FAR_MAJORITY * covered:
        warnings.warn(
            f"depth: {int(at_far.sum())} of {covered} pixel(s) sit at the camera's far distance "
            f"({f:g}) and count as covered; if far marks empty pixels, pass empty='far' "
            "(on the command line --empty far)",
            FarDepthWarning,
            stacklevel=4,
        )
    return z


def depth_error_bound(depth, camera: Camera, *, kind: str = "linear", depth_bits=None,
                      storage=np.float32) -> np.ndarray:
    """A bound on the eye-depth error of a depth buffer from its storage and arithmetic.

    Parameters
    ----------
    depth : (H, W) float array
        The buffer's linear eye depth (:func:`linear_depth`), ``inf`` where empty.
    camera : Camera
        Its camera (``near`` and ``far`` for the window kinds).
    kind : str
        The buffer's kind (:data:`DEPTH_KINDS`).
    depth_bits : {16, 24, 32}, optional
        A fixed-point (UNORM) window depth buffer of that many bits (``GL_DEPTH_COMPONENT16``,
        ``24``, ``32``): the stored values are multiples of ``1 / (2**bits - 1)``. ``None``:
        the values are as precise as the float type ``storage`` they were given in.
    storage : numpy float dtype
        The dtype the buffer was stored in (float16, float32 or float64).

    Returns
    -------
    (H, W) float64
        In eye depth: the storage's step plus :data:`ARITH_ULPS` float32 ulps of the value
        the GPU computed. For linear kinds ``step(z) + ARITH_ULPS ulp32(z)``; for window kinds
        ``(step(d) + ARITH_ULPS ulp32(d)) |dz/dd|`` with ``step(d)`` the
        spacing of stored values at ``d`` (``ulp(d)`` of the float type; ``1 / (2**bits - 1)``
        for UNORM), ``d`` the stored value (``1 - d`` for reversed-Z) and
        ``|dz/dd| = z^2 (f - n) / (f n)`` (``z^2 / n`` for ``far = inf``). 0 where empty.

    Notes
    -----
    This is the storage's part only. A GPU also transforms vertices in float32 and snaps them to
    a sub-pixel grid, which moves each triangle's depth plane; those parts depend on the
    surface, so :func:`ssao_ref.reference.surface.mesh_surface` adds them from the mesh.
    """
    check_choice(kind, "kind", DEPTH_KINDS)
    if depth_bits is not None and depth_bits not in (16, 24, 32):
        raise ValueError(f"depth_bits must be 16, 24 or 32 (UNORM depth), got {depth_bits!r}")
    if depth_bits is not None and kind not in ("window", "window_reversed"):
        raise ValueError(f"depth_bits is for window depth (UNORM buffers), not kind {kind!r}")
    storage = np.dtype(storage)
    if storage.kind != "f":
        raise ValueError(f"storage must be a float dtype, got {storage}")
    z = np.asarray(depth, dtype=np.float64)
    covered = np.isfinite(z)
    zc = np.where(covered, z, 1.0)
    n, f = camera.near, camera.far
    if kind in ("linear", "eye_z"):
        step = np.spacing(zc.astype(storage)).astype(np.float64)
        err = step + ARITH_ULPS * np.spacing(zc.astype(np.float32)).astype(np.float64)
    else:
        if math.isinf(f):
            d = 1.0 - n / zc
            dz_dd = zc * zc / n
        else:
            d = f * (zc - n) / (zc * (f - n))
            dz_dd = zc * zc * (f - n) / (f * n)
        stored = np.abs(d if kind == "window" else 1.0 - d)
        if depth_bits is None:
            step = np.spacing(stored.astype(storage)).astype(np.float64)
        else:
            step = np.full(stored.shape, 1.0 / (2.0**depth_bits - 1.0))
        arith = ARITH_ULPS * np.spacing(stored.astype(np.float32)).astype(np.float64)
        err = (step + arith) * dz_dd
    return np.where(covered, err, 0.0)


def normal_error_bound_deg(gbuffer, layer: int = 0) -> np.ndarray:
    """About how far (degrees) a G-buffer's normals from depth derivatives may be turned by
    the depth's own storage error.

    A one-sided difference spans one pixel, ``z s`` eye units across (``s`` the camera's
    ``Camera.pixel_size``), and two depths each off by up to ``e`` (the
    G-buffer's ``depth_error``) tilt it by up to ``atan(2 e / (z s))``. On ``default`` at
    640x480 (``gpu_depth``; 5th, 50th, 95th percentiles): a 24-bit or float32 window buffer
    0.8, 1.6, 2.4 degrees (a bound: its normals are off by a median 0.06), half floats 25,
    32, 40 and a 16-bit one (D16) 36, 56, 65 degrees, where normals from depth cannot judge
    given normals.

    Parameters
    ----------
    gbuffer : GBuffer
        With ``depth_error`` (:func:`gbuffer_from_depth`); without it (a rasterized G-buffer,
        exact depths) the bound is 0.
    layer : int
        The layer.

    Returns
    -------
    (H, W) float64
        The bound in degrees; NaN where empty.
    """
    z = gbuffer.depth[layer].astype(np.float64)
    covered = np.isfinite(z)
    err = (np.zeros(z.shape) if gbuffer.depth_error is None
           else gbuffer.depth_error[layer].astype(np.float64))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.degrees(np.arctan(2.0 * err / (z * gbuffer.camera.pixel_size)))
    return np.where(covered, out, np.nan)


def gbuffer_from_depth(depth, camera: Camera, *, kind: str = "linear", depth_bits=None,
                       empty: str = "inf") -> GBuffer:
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
    depth_bits : {16, 24, 32}, optional
        A fixed-point (UNORM) window depth buffer of that many bits; ``None`` (default): as
        precise as its float type (a float32 window depth and a 24-bit one have the same
        spacing near 1). Sets the G-buffer's ``depth_error`` (:func:`depth_error_bound`).
    empty : {"inf", "far"}
        For linear kinds, what marks an empty pixel besides ``inf``: ``"far"`` also takes the
        camera's far distance as empty (a cleared linear buffer). Without it, a warning
        (:class:`FarDepthWarning`) fires when most covered pixels sit at ``far``.

    Returns
    -------
    GBuffer
        One layer: ``depth`` (1, H, W) linear (float32 unless ``depth`` is float64),
        ``position`` from :meth:`Camera.unproject`, ``normal`` from derivatives, ``face`` -1,
        ``depth_error`` the buffer's own error bound (so the reference finds its surface on
        the mesh: :func:`ssao_ref.reference.surface.mesh_surface`).

    Raises
    ------
    ValueError
        NaN, values outside the kind's range, and linear depths nearer than ``near`` (no
        rasterizer draws them: a window depth passed as linear, the message says).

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
    storage = np.asarray(depth).dtype
    z = linear_depth(depth, camera, kind=kind, empty=empty)
    err = depth_error_bound(z, camera, kind=kind, depth_bits=depth_bits,
                            storage=storage if storage.kind == "f" else np.float32)
    dtype = z.dtype
    pos = camera.unproject(z)  # NaN where empty
    normal = _normals_from_positions(pos.astype(np.float64), z.astype(np.float64), camera)
    return GBuffer(
        depth=z[None],
        position=pos[None].astype(dtype, copy=False),
        normal=normal[None].astype(dtype),
        face=np.full((1,) + z.shape, -1, dtype=np.int32),
        camera=camera,
        depth_error=err[None],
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
