"""Dual-resolution SSAO (Bavoil and Sainz 2009), as the lecture's "Dual Resolution" slides state it.

The slides:

1. "Most AO effects are low frequency: render depth and normals to half resolution buffers"
   (rasterized at half resolution, not downsampled), "use bilateral filter to upscale".
2. "Determine which areas need more resolution: compute AO variance; if variance is above a
   certain threshold, compute at full resolution". The variance is approximated by
   ``max(AO) - min(AO)`` "over small kernel in half-resolution buffer, 3x3 or 5x5", computed
   as separable minimum and maximum filters.
3. "Setting the threshold to 0 causes all values to be recalculated, setting the threshold to 1
   uses all half-resolution values; [Bavoil & Sainz 2009] suggest using 0.1".

:func:`dual_resolution_ao` is that algorithm, with the kernels of this package: HBAO
(:func:`ssao_ref.methods.hbao`) at both resolutions and the joint bilateral upsampler
(:func:`ssao_ref.joint_bilateral_upsample`) guided by the full-resolution depth.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from .._validation import check_int, check_real
from ..raster.gbuffer import GBuffer
from ..raster.rasterizer import EyeSpaceMesh, eye_space_mesh, rasterize
from ..scene.camera import Camera
from .bilateral import DEFAULT_DEPTH_THRESHOLD, joint_bilateral_upsample
from .hbao import HBAOParams, hbao
from .hbao_fields import hbao_fields, with_hbao_fields

__all__ = ["DualResolution", "DualResolutionParams", "dual_resolution_ao", "KERNELS"]

#: Window sides of the max - min variance proxy the lecture allows ("3x3 or 5x5").
KERNELS = (3, 5)

#: HBAO parameters that dual resolution sets itself: the layer (always the first visible
#: surface) and the layers sampled (its own ``layers``).
_OWN_HBAO_KEYS = ("layer", "sample_layers")

#: Radius, in half-resolution pixels, of the upsampling window (3 x 3: for a factor of 2 every
#: output centre lies within half a low-resolution pixel of the window's centre, so the window
#: reaches at least 0.5 pixel beyond it on every side) and its Gaussian's standard deviation.
#: Measured on the benchmark input (default scene subdivided twice, 640x480, 8 x 8, bias 0;
#: RMSE of the upsampled AO against the uniform/quadratic mesh reference, 64 rays/px):
#: radius 0: 0.0296, radius 1 sigma 0.5: 0.0268, radius 1 sigma 1: 0.0270, radius 2 sigma 1:
#: 0.0273 (full-resolution HBAO: 0.0276); radius 2 took 4x the time of radius 1.
_UPSAMPLE_RADIUS = 1
_UPSAMPLE_SIGMA = 0.5


@dataclass(frozen=True)
class DualResolution:
    """What :func:`dual_resolution_ao` returns.

    Parameters
    ----------
    occlusion : (H, W) float
        The dual-resolution occlusion in the camera's view: the upsampled half-resolution AO,
        or the full-resolution HBAO where ``recomputed``; 0 where empty.
    recomputed : (H, W) bool
        The covered pixels whose value was recomputed at full resolution.
    half_occlusion : (h, w) float
        The half-resolution AO, ``h = ceil(H / 2)``, ``w = ceil(W / 2)``, in the view (the
        guard band cropped).
    upsampled : (H, W) float
        The half-resolution AO upsampled to full resolution (before any recomputation).
    spread : (h, w) float
        ``max(AO) - min(AO)`` over the ``kernel x kernel`` half-resolution window: the
        lecture's variance proxy.
    covered : (H, W) bool
        The full-resolution pixels that see a surface.
    seconds : dict
        Wall time of each sub-step: ``eye_space`` (the mesh's eye-space set-up shared by
        both rasterizations, 0 when given an :class:`~ssao_ref.raster.rasterizer.EyeSpaceMesh`),
        ``raster_half``, ``hbao_half``, ``upsample``, ``spread``, ``raster_full`` (0 when
        given the G-buffer), ``hbao_full``.
    """

    occlusion: np.ndarray
    recomputed: np.ndarray
    half_occlusion: np.ndarray
    upsampled: np.ndarray
    spread: np.ndarray
    covered: np.ndarray
    seconds: dict = field(default_factory=dict)

    @property
    def fraction_recomputed(self) -> float:
        """Recomputed pixels over covered pixels (0 for an empty view)."""
        covered = np.count_nonzero(self.covered)
        return float(np.count_nonzero(self.recomputed) / covered) if covered else 0.0

    @property
    def report(self) -> dict:
        """The figures the render report shows: the fraction recomputed and each sub-step's
        wall time."""
        return {"fraction_recomputed": self.fraction_recomputed, "seconds": dict(self.seconds)}


def _check(threshold, kernel, layers, guard_band, hbao_params) -> tuple:
    threshold = check_real(threshold, "threshold", nonnegative=True)
    if threshold > 1.0:
        raise ValueError(f"threshold must be in [0, 1], got {threshold}")
    kernel = check_int(kernel, "kernel")
    if kernel not in KERNELS:
        raise ValueError(f"kernel must be 3 or 5 (the lecture's 3x3 or 5x5 window), got {kernel}")
    layers = check_int(layers, "layers", minimum=1)
    guard_band = check_int(guard_band, "guard_band", minimum=0)
    known = [f.name for f in hbao_fields(_OWN_HBAO_KEYS)]
    for key in hbao_params:
        if key in _OWN_HBAO_KEYS:
            raise ValueError(
                f"{key} is set by dual_resolution_ao itself (it evaluates the first layer and "
                f"samples `layers` layers); pass layers= instead"
            )
        if key not in known:
            raise ValueError(f"unknown HBAO parameter {key!r}; known: {', '.join(known)}")
    HBAOParams(**hbao_params)  # checks the values, with hbao's messages
    return threshold, kernel, layers, guard_band


def dual_resolution_ao(
    mesh,
    camera: Camera,
    *,
    threshold=0.1,
    kernel=3,
    layers=1,
    guard_band=0,
    gbuffer: GBuffer | None = None,
    **hbao_params,
) -> DualResolution:
    """Dual-resolution HBAO of a mesh seen by a camera (Bavoil and Sainz 2009).

    Parameters
    ----------
    mesh : trimesh.Trimesh or EyeSpaceMesh
        The world-space scene, or the scene in the eye space of ``camera``'s pose
        (:func:`ssao_ref.raster.rasterizer.eye_space_mesh`), e.g. the one the full-resolution G-buffer
        was rasterized from: both rasterizations then skip the resolution-independent
        set-up (bitwise the same buffers).
    camera : Camera
        The view, ``W x H``, without a guard band.
    threshold : float
        In ``[0, 1]``. Pixels whose half-resolution window has ``max(AO) - min(AO)`` above it
        are recomputed at full resolution; 0 recomputes every covered pixel, 1 none (the
        lecture's endpoints); Bavoil and Sainz suggest 0.1.
    kernel : {3, 5}
        Side of the half-resolution window of the variance proxy.
    layers : int
        Depth-peeled layers rasterized at both resolutions; HBAO samples all of them
        (``sample_layers=layers``; 1 is plain HBAO).
    guard_band : int
        Guard band in half-resolution pixels on each side: the half-resolution buffers are
        ``(w + 2b) x (h + 2b)`` and the full-resolution ones ``(W + 4b) x (H + 4b)`` (the same
        frame). With ``b > 0`` and no ``max_radius_px`` given, HBAO's projected radius is
        clamped to the guard band (``b`` half-resolution, ``2b`` full-resolution pixels: the
        lecture's "clamp filter kernel size with a parameter B").
    gbuffer : GBuffer, optional
        The full-resolution G-buffer, if it was rasterized already (the render graph's
        ``gbuffer`` stage): on ``camera.with_guard_band(2 * guard_band)`` with at least
        ``layers`` layers. Rasterized here when not given.
    **hbao_params
        Parameters of :func:`ssao_ref.hbao` (``radius``, ``directions``, ``steps``, ...),
        used at both resolutions; ``max_radius_px`` is in full-resolution pixels (halved for
        the half-resolution pass).

    Returns
    -------
    DualResolution
        ``occlusion``, ``recomputed``, ``half_occlusion`` and the intermediate images.

    Notes
    -----
    Step by step (slides "Dual Resolution"):

    1. Rasterize the half-resolution G-buffer with :meth:`Camera.downsampled` (pixels twice as
       large, ``ceil(W/2) x ceil(H/2)``) and compute HBAO on it. The eye-space radius is the
       same, so its projection covers half as many pixels. Both resolutions are rasterized
       from one :func:`~ssao_ref.raster.rasterizer.eye_space_mesh` (the eye-space transform and the
       face planes do not depend on the image), made here unless ``mesh`` is one.
    2. ``spread = max(AO) - min(AO)`` over each ``kernel x kernel`` half-resolution window, as
       a separable maximum and a separable minimum filter (edge pixels repeat the border:
       ``mode="nearest"``). Empty pixels count with occlusion 0, so windows that straddle a
       silhouette against the background are recomputed.
    3. Upsample the half-resolution AO with :func:`ssao_ref.joint_bilateral_upsample` guided
       by the full-resolution depth (the step range on the relative depth difference, with
       the blur's default threshold, a 3 x 3 half-resolution window, see ``_UPSAMPLE_RADIUS``).
    4. Rasterize the full-resolution G-buffer (which the final shading needs anyway). Each
       full-resolution pixel belongs to the half-resolution pixel that contains its centre;
       where that pixel's spread exceeds ``threshold`` (every covered pixel when
       ``threshold == 0``), HBAO is computed at full resolution, with the same parameters and
       seed, and replaces the upsampled value.

    With ``threshold=0`` the result is full-resolution HBAO; with ``threshold=1`` it is the
    upsampled half-resolution AO.

    Cost, against full-resolution HBAO given the full-resolution G-buffer
    (``benchmarks/bench_dual_resolution.py``, threshold 0.1, 8 x 8; ``default`` subdivided
    twice and ``thin-rods`` split to 121k triangles): an HBAO pixel costs about the same at
    both resolutions, so the half-resolution pass is 0.27x at 640x480 and the recomputed
    pixels (8.5% and 6.5% of them) 0.09-0.11x, HBAO's per-call set-up of the whole image
    included: 0.36-0.37x for the two HBAO passes alone. Rasterizing the half-resolution
    buffer adds 0.11-0.13x (its per-triangle work does not shrink with the image) and the
    upsampling 0.05x: 0.54-0.58x in all at 640x480, 0.39-0.43x at 1920x1080 (there the
    rasterization is 0.04x). With no pixel recomputed (``threshold=1``) it still costs
    0.45-0.47x at 640x480 (0.36x at 1920x1080): the half-resolution pass, its rasterization
    and the upsampling alone.

    References
    ----------
    .. [1] L. Bavoil, M. Sainz. Multi-layer dual-resolution screen-space ambient occlusion.
       ACM SIGGRAPH 2009 Talks.
    .. [2] J. Kopf, M. F. Cohen, D. Lischinski, M. Uyttendaele. Joint bilateral upsampling.
       ACM TOG 26(3), 2007.

    Examples
    --------
    >>> import ssao_ref
    >>> scene = ssao_ref.builtin_scene("corner").with_size(40, 30)
    >>> dual = ssao_ref.dual_resolution_ao(scene.mesh, scene.camera, threshold=0.1)
    >>> dual.occlusion.shape, dual.half_occlusion.shape
    ((30, 40), (15, 20))
    >>> 0.0 <= dual.fraction_recomputed <= 1.0
    True
    """
    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a ssao_ref.Camera, got {type(camera).__name__}")
    if camera.guard_band:
        raise ValueError(
            f"camera must have no guard band (pass guard_band= instead), it has {camera.guard_band}"
        )
    threshold, kernel, layers, b = _check(threshold, kernel, layers, guard_band, hbao_params)
    params = dict(hbao_params)
    clamp_full = params.pop("max_radius_px", None)
    if clamp_full is None and b > 0:
        clamp_full = 2.0 * b
    seconds = {}

    def timed(name, fn, *args, **kwargs):
        t0 = time.perf_counter()
        value = fn(*args, **kwargs)
        seconds[name] = time.perf_counter() - t0
        return value

    # the resolution-independent set-up of both rasterizations (eye space, face planes)
    if isinstance(mesh, EyeSpaceMesh):
        posed, seconds["eye_space"] = mesh, 0.0  # given: made by the caller
    else:
        posed = timed("eye_space", eye_space_mesh, mesh, camera)

    # 1. half resolution: rasterized, not downsampled
    half_cam = camera.downsampled(2).with_guard_band(b)
    half_gb: GBuffer = timed("raster_half", rasterize, posed, half_cam, layers=layers)
    clamp_half = None if clamp_full is None else 0.5 * clamp_full
    half_ao = timed("hbao_half", hbao, half_gb, max_radius_px=clamp_half, sample_layers=layers,
                    **params)

    # 2. the variance proxy: separable max and min over kernel x kernel
    spread = timed("spread", _spread, half_ao, kernel)

    # 4a. full resolution G-buffer on the same frame (2b full-resolution pixels each side)
    full_cam = camera.with_guard_band(2 * b)
    if gbuffer is None:
        full_gb: GBuffer = timed("raster_full", rasterize, posed, full_cam, layers=layers)
    else:
        full_gb = _check_full_gbuffer(gbuffer, full_cam, layers)
        seconds["raster_full"] = 0.0  # given: rasterized by the caller
    full_depth = full_gb.depth[0]

    # 3. joint bilateral upsampling guided by the full-resolution depth (whole frames: the
    # guard band feeds the windows at the view's border)
    upsampled = timed(
        "upsample", joint_bilateral_upsample, half_ao, half_gb.depth[0], full_depth,
        radius=_UPSAMPLE_RADIUS, sigma_spatial=_UPSAMPLE_SIGMA, range="step",
        depth_threshold=DEFAULT_DEPTH_THRESHOLD, scale=0.5,
    )

    # 4b. which full-resolution pixels are recomputed: their half-resolution pixel's spread
    hh, hw = half_gb.shape
    fh, fw = full_gb.shape
    # the half-resolution pixel containing each full-resolution centre, about the common centre
    iy = np.floor((np.arange(fh) + 0.5 - fh / 2.0) * 0.5 + hh / 2.0).astype(np.intp)
    ix = np.floor((np.arange(fw) + 0.5 - fw / 2.0) * 0.5 + hw / 2.0).astype(np.intp)
    iy, ix = np.clip(iy, 0, hh - 1), np.clip(ix, 0, hw - 1)
    covered = np.isfinite(full_depth)
    need = spread > threshold if threshold > 0 else np.ones(spread.shape, bool)
    rows, cols = full_cam.inner
    # (two 1-D takes: 4x faster than the 2-D fancy index need[iy[:, None], ix[None, :]])
    recompute = need.take(iy, axis=0).take(ix, axis=1) & covered
    if b:  # only the view's pixels are recomputed, not the guard band's
        view = np.zeros(full_gb.shape, bool)
        view[rows, cols] = True
        recompute &= view
    # HBAO for those pixels only (each the value the full image would have); empty pixels are
    # 0 in both (the upsampler leaves them 0, recompute is within covered); (a copy and a
    # masked copy: half the time of np.where)
    occlusion = upsampled.copy()
    if recompute.any():
        full_ao = timed("hbao_full", hbao, full_gb, max_radius_px=clamp_full, pixels=recompute,
                        sample_layers=layers, **params)
        np.copyto(occlusion, full_ao, where=recompute)
    else:  # (nothing to recompute: not even HBAO's set-up, 0.013x full HBAO at 640x480)
        seconds["hbao_full"] = 0.0
    hr, hc = half_cam.inner
    return DualResolution(
        occlusion=np.ascontiguousarray(occlusion[rows, cols]),
        recomputed=np.ascontiguousarray(recompute[rows, cols]),
        half_occlusion=np.ascontiguousarray(half_ao[hr, hc]),
        upsampled=np.ascontiguousarray(upsampled[rows, cols]),
        spread=np.ascontiguousarray(spread[hr, hc]),
        seconds=seconds,
        covered=np.ascontiguousarray(covered[rows, cols]),
    )


def _spread(image: np.ndarray, kernel: int) -> np.ndarray:
    """``max(AO) - min(AO)`` over each ``kernel x kernel`` window of an image, edge pixels
    repeated beyond the border: the separable maximum and minimum filters
    (``scipy.ndimage.maximum_filter1d`` / ``minimum_filter1d`` along both axes with
    ``mode="nearest"``, the same values: a maximum is exact). Written as the ``kernel``
    shifted slices per axis of the image padded once on both axes (the row filter of an
    edge-padded column is the edge-padded row filter): 0.3-0.7 ms against 2.6 ms for scipy's
    four filters on the benchmark's 320 x 240 AO."""
    r = kernel // 2
    h, w = image.shape
    padded = np.pad(image, r, mode="edge")
    filtered = []
    for op in (np.maximum, np.minimum):
        rows = padded[:h].copy()  # (h, w + 2r): along axis 0 ...
        for k in range(1, kernel):
            op(rows, padded[k:k + h], out=rows)
        out = rows[:, :w].copy()  # ... then along axis 1
        for k in range(1, kernel):
            op(out, rows[:, k:k + w], out=out)
        filtered.append(out)
    high, low = filtered
    return np.subtract(high, low, out=high)


def _check_full_gbuffer(gbuffer, full_cam: Camera, layers: int) -> GBuffer:
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    if gbuffer.camera != full_cam:
        raise ValueError(
            f"gbuffer must be rasterized with camera.with_guard_band(2 * guard_band) "
            f"({full_cam.width}x{full_cam.height}, guard band {full_cam.guard_band}), got "
            f"{gbuffer.camera.width}x{gbuffer.camera.height}, guard band {gbuffer.camera.guard_band}"
        )
    if gbuffer.layers < layers:
        raise ValueError(f"gbuffer has {gbuffer.layers} layer(s), layers={layers} needs {layers}")
    return gbuffer  # HBAO samples only the first `layers` of them


def _function_kwargs(self) -> dict:
    """The keyword arguments of :func:`dual_resolution_ao` these parameters stand for."""
    return dataclasses.asdict(self)


def _check_params(own: dict, hbao_values: dict) -> None:
    _check(own["threshold"], own["kernel"], own["layers"], own["guard_band"], hbao_values)


DualResolutionParams = with_hbao_fields(
    "DualResolutionParams",
    [("threshold", float, 0.1), ("kernel", int, 3), ("layers", int, 1), ("guard_band", int, 0)],
    exclude=_OWN_HBAO_KEYS,
    check=_check_params,
    module=__name__,
    doc="Parameters of the ``dual_resolution`` stage (``[effects.dual_resolution]``): the "
    "keyword arguments of :func:`dual_resolution_ao` (``threshold`` 0.1, ``kernel`` 3, "
    "``layers`` 1, ``guard_band`` 0) and the HBAO parameters it passes on, with "
    ":class:`~ssao_ref.HBAOParams`' defaults (taken from it, not repeated).\n\n"
    "    Parameters\n"
    "    ----------\n"
    "    threshold : float\n"
    "        In ``[0, 1]``: pixels whose half-resolution window has ``max(AO) - min(AO)`` above\n"
    "        it are recomputed at full resolution (0: every covered pixel, 1: none).\n"
    "    kernel : {3, 5}\n"
    "        Side of the half-resolution window of the variance proxy.\n"
    "    layers : int\n"
    "        Depth-peeled layers rasterized at both resolutions and sampled by HBAO (>= 1).\n"
    "    guard_band : int\n"
    "        Guard band in half-resolution pixels on each side (>= 0; ``2 guard_band`` at full\n"
    "        resolution).\n"
    "    radius, directions, steps, angle_bias_deg, attenuation, jitter, seed, max_radius_px, "
    "sampling\n"
    "        As :class:`ssao_ref.HBAOParams` (same meaning, range and default), used at both\n"
    "        resolutions; ``max_radius_px`` in full-resolution pixels.\n",
    methods={"function_kwargs": _function_kwargs},
)
