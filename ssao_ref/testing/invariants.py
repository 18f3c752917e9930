"""Invariants every G-buffer and every AO implementation must satisfy.

Each check raises AssertionError with what failed. The AO checks take the implementation as a
callable, so another project's test suite can run them on its own kernel (a GPU shader behind
a read-back, a port, ...)::

    from ssao_ref.testing import invariants as inv

    def test_my_ao_is_zero_on_a_plane():
        inv.check_plane_unoccluded(lambda gb, radius, seed: my_ao(gb.depth[0], radius))

The kernel protocol: ``kernel(gbuffer, radius, seed) -> (H, W) occlusion`` of layer 0 of
``gbuffer`` (a :class:`ssao_ref.GBuffer`: ``depth``, ``position``, ``normal``, ``camera``),
called with the three arguments in that order (positionally). A kernel that uses several depth-peeled layers uses all
the layers of the G-buffer it is given.

The range, plane, scale, determinism and layer checks are *necessary* conditions: a kernel
that returns zeros everywhere passes them, and so does one that ignores its radius or steps
one sample too far. :func:`check_same_method` is the strongest: the kernel against
ssao-ref's own method at the same settings (the same-method verdict of
:func:`ssao_ref.oracle.verdict.same_method_verdict`), a statistical check whose power is the
method's own pattern noise (its docstring gives it: a radius 10 % off, half the directions or
half the steps are caught on a 64x48 view; a step fewer is not).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .._validation import check_real

__all__ = [
    "check_same_method",
    "check_gbuffer",
    "check_ao_range",
    "check_plane_unoccluded",
    "check_scale_invariance",
    "check_deterministic",
    "check_more_layers_more_occlusion",
    "plane_gbuffer",
    "scaled_gbuffer",
]


def check_gbuffer(gbuffer, *, normal_tol: float = 1e-5, position_rtol: float = 2.0**-22) -> None:
    """Assert the G-buffer conventions of DESIGN.md.

    - ``face == -1`` exactly where ``depth`` is ``inf`` (or everywhere, for a G-buffer made from
      someone else's depth buffer, whose faces are unknown); position and normal NaN there;
    - no NaN anywhere in a covered pixel; depth positive;
    - ``position.z == -depth`` and ``position = direction * depth``;
    - normals are unit and face the camera (``n . -position >= 0``);
    - layers are front to back: ``depth[k] <= depth[k+1]`` where both are covered, and a pixel
      empty in layer k is empty in every later layer.

    Parameters
    ----------
    gbuffer : GBuffer
        The G-buffer checked (any number of layers).
    normal_tol : float
        Allowed deviation of a normal's length from 1, and of ``n . -direction`` below 0.
    position_rtol : float
        Allowed relative difference of ``position`` from ``direction * depth`` (and of
        ``position.z`` from ``-depth``). The default, ``2**-22``, is two float32 roundings on
        each side (ssao-ref's own G-buffers); positions a shader rebuilt through the inverse
        projection in float32 differ by up to ~2e-6 (``1e-5`` holds them).

    Raises
    ------
    AssertionError
        Naming the first convention broken, and where: ``(layer, y, x)``.
    ValueError
        If ``gbuffer`` is not a :class:`ssao_ref.GBuffer`, or a tolerance is not a number > 0.
    """
    from ..raster.gbuffer import GBuffer

    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a ssao_ref.GBuffer, got {type(gbuffer).__name__}")
    check_real(normal_tol, "normal_tol", positive=True)
    check_real(position_rtol, "position_rtol", positive=True)
    d, p, n, f = gbuffer.depth, gbuffer.position, gbuffer.normal, gbuffer.face
    covered = np.isfinite(d)
    faces_unknown = bool((f == -1).all())
    assert faces_unknown or np.array_equal(covered, f >= 0), "face must be -1 exactly where depth is inf"
    assert not np.isnan(d).any(), "depth has NaN"
    assert (d[covered] > 0).all(), "depth must be positive"
    assert np.isinf(d[~covered]).all() and (d[~covered] > 0).all(), "empty depth must be +inf"
    assert np.isnan(p[~covered]).all() and np.isnan(n[~covered]).all(), "empty pixels must be NaN"
    assert np.isfinite(p[covered]).all() and np.isfinite(n[covered]).all(), "NaN in a covered pixel"
    where = np.argwhere(covered)  # (layer, y, x) of each covered entry

    def first(bad, what, values=None):
        if bad.any():
            i = int(np.argmax(bad))
            at = tuple(int(v) for v in where[i])
            got = "" if values is None else f" (got {float(values[i]):.9g})"
            raise AssertionError(f"{what}: {int(bad.sum())} pixel(s), the first at (layer, y, "
                                 f"x) = {at}{got}")

    z = p[covered][:, 2].astype(np.float64)
    dc = d[covered].astype(np.float64)
    first(np.abs(z + dc) > position_rtol * dc, "position.z must equal -depth", z)
    dirs = gbuffer.camera.pixel_directions_eye(p.dtype, writeable=False)
    expected = np.broadcast_to(dirs, p.shape)[covered].astype(np.float64) * dc[:, None]
    # two float32 roundings (direction, product) on each side: at most 2 ulp apart
    off = np.abs(p[covered].astype(np.float64) - expected).max(axis=-1)
    first(off > position_rtol * np.abs(expected).max(axis=-1),
          f"position must equal direction * depth (rtol {position_rtol:g})")
    length = np.linalg.norm(n[covered].astype(np.float64), axis=-1)
    first(~(np.abs(length - 1) < normal_tol), f"normals must be unit (tolerance {normal_tol:g})",
          length)
    facing = -np.einsum("ij,ij->i", n[covered].astype(np.float64), dirs.astype(np.float64)[np.nonzero(covered)[1:]])
    first(~(facing >= -normal_tol), "normals must face the camera (n . -direction >= 0)", facing)
    if d.shape[0] > 1:
        both = covered[1:] & covered[:-1]
        assert (d[1:][both] >= d[:-1][both]).all(), "layers must be front to back"
        assert not (covered[1:] & ~covered[:-1]).any(), "a layer covers a pixel the previous one does not"


# ------------------------------------------------------------------------------ the oracle
def check_same_method(kernel, gbuffer, *, method: str = "hbao", seeds: int = 8, seed: int = 1000,
                      **params) -> None:
    """Assert a kernel is ssao-ref's ``method`` at the given settings, by the same-method verdict.

    The kernel is run once (``kernel(gbuffer, radius, seed)``) and judged against the spread of
    ssao-ref's own kernel over ``seeds`` random patterns at the same settings
    (:func:`ssao_ref.oracle.verdict.method_spread`,
    :func:`ssao_ref.oracle.verdict.same_method_verdict`): per pixel within the seeds' spread,
    per band without a bias. A correct kernel with its own random pattern passes; one with
    another radius, falloff or direction count, far fewer steps, a wrong depth convention, an
    image-size dependence or nothing computed at all does not. Its power is that of the
    method's own pattern noise: on ``default`` at 64x48 (HBAO 8 x 8, radius 0.5) it catches a
    radius 10 % off, 4 directions for 8 and 4 steps for 8, not 7 or 6 steps for 8 (6 is caught
    at 128x96; a bigger image is a tighter check). The verdict's false-alarm rate is
    :data:`ssao_ref.oracle.verdict.FALSE_ALARM` (1 %) for an independent random pattern; on
    fixed inputs the outcome is fixed (no flaky test).

    Parameters
    ----------
    kernel : callable ``(gbuffer, radius, seed) -> (H, W) occlusion``
        The AO implementation (the module's kernel protocol), set up with the same settings
        as ``params`` (directions, steps, bias, ...).
    gbuffer : GBuffer
        The input: a scene with occlusion to get right (a built-in scene rasterized at 64x48
        or more), not a plane.
    method : {"hbao", "gtao", "hbao_plus"}
        The method the kernel implements.
    seeds : int
        Seeds of the spread, >= 3 (more: a tighter verdict, slower).
    seed : int
        The seed the kernel is called with (outside the spread's ``0 .. seeds - 1`` by
        default, so that ssao-ref's own kernel is an independent candidate).
    **params
        The method's settings (``radius``, ``directions``, ``steps``, ... as its kernel's
        keyword arguments); the kernel gets ``radius`` (the method's default if not given).

    Raises
    ------
    AssertionError
        With the verdict's summary: the failed tests and any slip it names (upside down,
        visibility for occlusion).

    Examples
    --------
    >>> from ssao_ref import builtin_scene, hbao, rasterize
    >>> sc = builtin_scene("default")
    >>> gb = rasterize(sc.mesh, sc.camera.resized(64, 48))
    >>> check_same_method(lambda gb, radius, seed: hbao(gb, radius=radius, seed=seed,
    ...                                                 angle_bias_deg=0.0),
    ...                   gb, radius=0.5, angle_bias_deg=0.0)
    """
    from ..oracle.verdict import METHODS, method_spread, same_method_verdict

    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    spread = method_spread(gbuffer, method, seeds=seeds, **params)
    radius = spread.params.radius
    occ = _occlusion(kernel(gbuffer, radius, seed))
    verdict = same_method_verdict(occ, spread, candidate_is="occlusion")
    assert verdict.consistent, f"the kernel is {verdict.summary()}"


# ------------------------------------------------------------------------------ AO checks
def _covered(depth) -> np.ndarray:
    d = np.asarray(depth)
    if d.dtype.kind not in "fiu":
        raise ValueError(f"depth must be a float array (H, W) or (L, H, W), got {d.dtype} "
                         f"{type(depth).__name__} (a GBuffer? pass gbuffer.depth)")
    return np.isfinite(d[0] if d.ndim == 3 else d)


def _yx(flat_or_mask, shape) -> str:
    """``(y=.., x=..)`` of a flat index, or of the first set pixel of a mask."""
    if isinstance(flat_or_mask, np.ndarray):
        flat_or_mask = int(np.argmax(flat_or_mask))
    y, x = np.unravel_index(int(flat_or_mask), shape)
    return f"(y={int(y)}, x={int(x)})"


def _occlusion(result, what: str = "kernel") -> np.ndarray:
    """A kernel's output as an array, or a clear error for what it returned instead."""
    occ = getattr(result, "occlusion", None)
    if occ is not None and not isinstance(result, np.ndarray):
        raise ValueError(f"{what} returned a {type(result).__name__}, not an (H, W) occlusion "
                         "array: return its .occlusion")
    try:
        a = np.asarray(result, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must return an (H, W) occlusion array, got "
                         f"{type(result).__name__}") from None
    if a.ndim != 2:
        raise ValueError(f"{what} must return an (H, W) occlusion array, got shape {a.shape}")
    return a


def check_ao_range(occlusion, depth) -> None:
    """Assert an AO image is occlusion in ``[0, 1]`` on covered pixels and exactly 0 on empty.

    Parameters
    ----------
    occlusion : (H, W) array
        The AO image checked (occlusion: 0 open, 1 blocked).
    depth : (H, W) or (L, H, W) array
        ``inf`` marks the empty pixels (layer 0 of a stack).

    Examples
    --------
    >>> import numpy as np
    >>> check_ao_range(np.array([[0.0, 0.5]]), np.array([[np.inf, 2.0]]))
    """
    occ = _occlusion(occlusion, "occlusion")
    covered = _covered(depth)
    assert occ.shape == covered.shape, f"occlusion has shape {occ.shape}, the depth {covered.shape}"
    nan = np.isnan(occ)
    assert not nan.any(), (f"occlusion has {int(nan.sum())} NaN value(s), the first at "
                           f"{_yx(nan, occ.shape)}")
    out = covered & ~((occ >= 0.0) & (occ <= 1.0))
    assert not out.any(), (
        f"occlusion of covered pixels must be in [0, 1]; {int(out.sum())} are not, the first "
        f"{float(occ.flat[int(np.argmax(out))])!r} at {_yx(out, occ.shape)} (range of covered "
        f"pixels [{float(occ[covered].min())}, {float(occ[covered].max())}])")
    bad = ~covered & (occ != 0)
    assert not bad.any(), (
        f"occlusion must be 0 on empty pixels; {int(bad.sum())} are not, the first "
        f"{float(occ.flat[int(np.argmax(bad))])!r} at {_yx(bad, occ.shape)}"
    )


def plane_gbuffer(tilt_deg: float = 45.0, *, width: int = 48, height: int = 36, distance: float = 3.0,
                  fov_y_deg: float = 60.0):
    """A one-layer G-buffer of an infinite plane, tilted ``tilt_deg`` about the eye's x axis.

    The plane passes through ``(0, 0, -distance)`` with the eye-space normal
    ``(0, sin t, cos t)``; pixels whose ray misses it (towards the horizon) or meet it beyond
    the far plane (100 ``distance``) are empty. Normals from :func:`ssao_ref.gbuffer_from_depth`
    (exact on a plane).

    Parameters
    ----------
    tilt_deg : float
        The plane's tilt about the eye's x axis, degrees, in ``(-90, 90)`` (0: facing the
        camera).
    width, height : int
        The image size in pixels.
    distance : float
        The plane's distance from the eye along the view axis (eye-space units, > 0).
    fov_y_deg : float
        The camera's vertical field of view, degrees.

    Returns
    -------
    GBuffer
        One float32 layer.

    Examples
    --------
    >>> gb = plane_gbuffer(0.0, width=8, height=6)
    >>> float(gb.depth.min()), float(gb.depth.max())
    (3.0, 3.0)
    """
    from ..raster.depth import gbuffer_from_depth
    from ..scene.camera import Camera

    if isinstance(tilt_deg, (bool, np.bool_)) or not (isinstance(tilt_deg, numbers.Real)
                                                      and abs(tilt_deg) < 90.0):
        raise ValueError(f"tilt_deg must be a number in (-90, 90) (90: the plane is edge-on and "
                         f"covers no pixel), got {tilt_deg!r}")
    cam = Camera(width, height, fov_y_deg=fov_y_deg, near=distance * 1e-2, far=distance * 100.0)
    t = math.radians(tilt_deg)
    d = cam.pixel_directions_eye()
    denom = math.cos(t) - math.sin(t) * d[..., 1]  # n . (-d), the ray meets it where > 0
    with np.errstate(divide="ignore"):
        depth = np.where(denom > 1e-9, distance * math.cos(t) / denom, np.inf)
    depth = np.where(depth < cam.far, depth, np.inf)
    return gbuffer_from_depth(depth.astype(np.float32), cam)


def scaled_gbuffer(gbuffer, scale: float):
    """The G-buffer of the scene scaled by ``scale`` about the eye (depths, positions, near, far).

    Parameters
    ----------
    gbuffer : GBuffer
        The G-buffer scaled.
    scale : float
        The factor (> 0; a power of two keeps every value exact).

    Returns
    -------
    GBuffer
        The scaled G-buffer, in the same dtype; normals and faces unchanged.

    Examples
    --------
    >>> float(scaled_gbuffer(plane_gbuffer(0.0, width=8, height=6), 4.0).depth.max())
    12.0
    """
    from dataclasses import replace

    from ..raster.gbuffer import GBuffer

    cam = gbuffer.camera
    cam = replace(cam, near=cam.near * scale, far=cam.far * scale,
                  eye=tuple(np.multiply(cam.eye, scale)), target=tuple(np.multiply(cam.target, scale)))
    dt = gbuffer.dtype
    return GBuffer(depth=(gbuffer.depth * scale).astype(dt), position=(gbuffer.position * scale).astype(dt),
                   normal=gbuffer.normal, face=gbuffer.face, camera=cam)


def check_plane_unoccluded(kernel, *, radius: float = 0.5, tilts_deg=(0.0, 45.0, 70.0), atol: float = 1e-3,
                           width: int = 48, height: int = 36) -> None:
    """Assert a kernel gives (almost) no occlusion on a plane, seen head-on and tilted.

    A plane occludes nothing of its own hemisphere, so every covered pixel should be 0; run
    the kernel with its angle bias at 0 for this check (a bias only hides small errors). The
    mean (the bias against the exact answer 0) and the largest value must be ``<= atol``.

    Parameters
    ----------
    kernel : callable ``(gbuffer, radius, seed) -> (H, W) occlusion``
        The AO implementation (the module's kernel protocol).
    radius : float
        Eye-space radius (the plane lies 3 units from the eye).
    tilts_deg : sequence of float
        Tilts of the plane about the eye's x axis (0: facing the camera).
    atol : float
        Allowed occlusion: float32 depths put the samples of a tilted plane up to ~1e-7
        relative above or below it; 1e-3 leaves room for that and catches any real occluder.
        A method whose own estimate of an open plane is not exactly 0 needs more: GTAO with
        few slices off the view axis (its per-slice weights average to 1 only up to their
        ``cos(2 slices phi)`` harmonic: 4 slices reach 0.036 at 70 degrees; 16 slices pass at
        1e-3) and XeGTAO's variant, whose screen-uniform slices and falloff do not leave a
        plane open (0.016 head-on).
    width, height : int
        The image size of the plane's G-buffer (:func:`plane_gbuffer`).

    Examples
    --------
    >>> from ssao_ref import hbao
    >>> check_plane_unoccluded(lambda gb, radius, seed: hbao(gb, radius=radius, seed=seed,
    ...                                                     angle_bias_deg=0.0))
    """
    for tilt in tilts_deg:
        gb = plane_gbuffer(tilt, width=width, height=height)
        occ = _occlusion(kernel(gb, radius, 0))
        check_ao_range(occ, gb.depth)
        covered = _covered(gb.depth)
        vals = occ[covered].astype(np.float64)
        assert vals.size, "the plane covers no pixel"
        mean, worst = float(vals.mean()), float(vals.max())
        assert mean <= atol and worst <= atol, (
            f"a plane tilted {tilt} degrees must be unoccluded: mean occlusion (bias) {mean:.3g}, "
            f"max {worst:.3g} at {_yx(int(np.argmax(np.where(covered, occ, -1))), occ.shape)}, "
            f"allowed {atol}"
        )


def check_scale_invariance(kernel, gbuffer, *, radius: float, scale: float = 4.0, atol: float = 1e-5) -> None:
    """Assert a kernel gives the same occlusion when the scene and the radius scale together.

    AO is a ratio of solid angles: scaling the scene about the eye by ``s`` and the radius by
    ``s`` changes nothing. The default ``scale = 4`` is a power of two, so the scaled depths
    and positions are exact in floating point and a kernel free of absolute epsilons agrees
    to rounding; ``atol`` bounds the largest difference on covered pixels.

    Parameters
    ----------
    kernel : callable ``(gbuffer, radius, seed) -> (H, W) occlusion``
        The AO implementation (the module's kernel protocol).
    gbuffer : GBuffer
        The scene's G-buffer.
    radius : float
        The eye-space radius at scale 1.
    scale : float
        The factor applied to the scene and the radius (> 0).
    atol : float
        The largest occlusion difference allowed on a covered pixel.

    Examples
    --------
    On a scene with occlusion to keep (on a plane the answer is 0 at every scale, and a kernel
    that gets the scale wrong may still give 0 there):

    >>> from ssao_ref import builtin_scene, hbao, rasterize
    >>> sc = builtin_scene("default")
    >>> gb = rasterize(sc.mesh, sc.camera.resized(48, 36))
    >>> check_scale_invariance(lambda gb, radius, seed: hbao(gb, radius=radius, seed=seed), gb, radius=0.5)
    """
    a = _occlusion(kernel(gbuffer, radius, 0))
    b = _occlusion(kernel(scaled_gbuffer(gbuffer, scale), radius * scale, 0))
    covered = _covered(gbuffer.depth)
    assert a.shape == b.shape == covered.shape, f"shapes {a.shape}, {b.shape}, {covered.shape}"
    for img, at in ((a, "scale 1"), (b, f"scale {scale}")):
        nan = covered & np.isnan(img)
        assert not nan.any(), (f"the occlusion at {at} has {int(nan.sum())} NaN value(s) on "
                               f"covered pixels, the first at {_yx(nan, img.shape)}")
    diff = np.where(covered, np.abs(a - b), 0.0)
    worst = float(diff.max(initial=0.0))
    assert worst <= atol, (
        f"scaling the scene and the radius by {scale} changed the occlusion by up to {worst:.3g} "
        f"at {_yx(int(np.argmax(diff)), diff.shape)} ({float(a.flat[int(np.argmax(diff))]):.6g} "
        f"-> {float(b.flat[int(np.argmax(diff))]):.6g}; mean "
        f"{float(diff[covered].mean()) if covered.any() else 0.0:.3g}), allowed {atol}"
    )


def check_deterministic(kernel, gbuffer, *, radius: float, seed: int = 0) -> None:
    """Assert two calls with the same inputs and seed give bit-identical occlusion.

    Parameters
    ----------
    kernel : callable ``(gbuffer, radius, seed) -> (H, W) occlusion``
        The AO implementation (the module's kernel protocol).
    gbuffer : GBuffer
        The input of both calls.
    radius : float
        The eye-space radius.
    seed : int
        The seed of both calls.

    Examples
    --------
    >>> from ssao_ref import builtin_scene, hbao, rasterize
    >>> sc = builtin_scene("default")
    >>> check_deterministic(lambda gb, radius, seed: hbao(gb, radius=radius, seed=seed),
    ...                     rasterize(sc.mesh, sc.camera.resized(48, 36)), radius=0.5, seed=3)
    """
    a = _occlusion(kernel(gbuffer, radius, seed))
    b = _occlusion(kernel(gbuffer, radius, seed))
    assert a.shape == b.shape, f"two calls gave shapes {a.shape} and {b.shape}"
    assert a.shape == gbuffer.shape, f"the kernel gave shape {a.shape}, the G-buffer is {gbuffer.shape}"
    nan = np.isfinite(gbuffer.depth[0]) & ~np.isfinite(a)  # (the same NaN twice is no answer)
    assert not nan.any(), (f"the kernel gave NaN or inf at {int(nan.sum())} covered pixel(s), "
                           f"first at {_yx(nan, a.shape)}")
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    assert same.all(), (
        f"two calls with seed {seed} differ at {int((~same).sum())} pixel(s), first at "
        f"{_yx(~same, a.shape)}"
    )


def check_more_layers_more_occlusion(kernel, gbuffer, *, radius: float, atol: float = 1e-6) -> None:
    """Assert a multi-layer kernel never occludes less when it is given more layers.

    The kernel is called on the first ``k`` depth-peeled layers of ``gbuffer`` for ``k = 1 ..
    L``; the lecture's multi-layer AO is the maximum over the layers, so a pixel's occlusion
    may only grow with ``k`` (by more than ``-atol``).

    Parameters
    ----------
    kernel : callable ``(gbuffer, radius, seed) -> (H, W) occlusion``
        The multi-layer AO implementation (it uses every layer it is given).
    gbuffer : GBuffer
        The depth-peeled G-buffer (``L`` layers).
    radius : float
        The eye-space radius.
    atol : float
        The largest drop of a pixel's occlusion allowed when a layer is added.

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref.testing.invariants import plane_gbuffer
    >>> def max_over_layers(gbuffer, radius, seed):  # a toy kernel: more layers, more cover
    ...     return np.where(np.isfinite(gbuffer.depth[0]), 1 - 0.5 ** gbuffer.layers, 0.0)
    >>> from ssao_ref import builtin_scene, rasterize
    >>> sc = builtin_scene("default")
    >>> gb = rasterize(sc.mesh, sc.camera.resized(32, 24), layers=2)
    >>> check_more_layers_more_occlusion(max_over_layers, gb, radius=0.5)
    """
    from ..raster.gbuffer import GBuffer

    if gbuffer.layers < 2:
        raise ValueError(f"the G-buffer needs at least 2 depth-peeled layers for this check, it "
                         f"has {gbuffer.layers} (rasterize(..., layers=2))")
    covered = _covered(gbuffer.depth)
    prev = None
    for k in range(1, gbuffer.layers + 1):
        sub = GBuffer(depth=gbuffer.depth[:k], position=gbuffer.position[:k], normal=gbuffer.normal[:k],
                      face=gbuffer.face[:k], camera=gbuffer.camera)
        occ = _occlusion(kernel(sub, radius, 0))
        check_ao_range(occ, gbuffer.depth)
        if prev is not None:
            drop = np.where(covered, prev - occ, 0.0)
            worst = float(drop.max(initial=0.0))
            assert worst <= atol, (
                f"{k} layers occlude less than {k - 1}: by up to {worst:.3g} at "
                f"{int((drop > atol).sum())} pixel(s), the most at "
                f"{_yx(int(np.argmax(drop)), drop.shape)}, allowed {atol}"
            )
        prev = occ
