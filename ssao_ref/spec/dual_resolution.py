"""Specification of dual-resolution SSAO's decision (Bavoil and Sainz 2009), one pixel at a time.

The lecture (VGP353 week 9, ``shared/seed/000_eaefef7434157f96.txt``), slides "Dual Resolution":

1. "Render depth and normals to half resolution buffers; use bilateral filter to upscale."
2. "Determine which areas need more resolution: compute AO variance; if variance is above a
   certain threshold, compute at full resolution." "Use (max(AO) - min(AO)) as a rough
   approximation, computed over small kernel in half-resolution buffer: 3x3 or 5x5."
3. "Based on variance, use half-resolution value or recalculate full-resolution value. Setting
   the threshold to 0 causes all values to be recalculated; setting the threshold to 1 uses all
   half-resolution values; [Bavoil & Sainz 2009] suggest using 0.1."

:func:`spread_spec` is the variance proxy of step 2, :func:`recompute_mask_spec` the decision of
steps 2-3 as a rule per full-resolution pixel, and :func:`dual_resolution_spec` the composition,
with :func:`ssao_ref.hbao` as the AO kernel at both resolutions (specified elsewhere) and
:func:`~ssao_ref.spec.bilateral.joint_bilateral_upsample_spec` as the upscale.
:mod:`ssao_ref.methods.dual_resolution` is tested against these
(``tests/spec/test_dual_resolution_spec.py``).

Examples
--------
>>> import numpy as np
>>> half = np.zeros((2, 3), np.float32)
>>> half[0, 2] = 0.5                    # one bright half-resolution pixel
>>> recompute_mask_spec(half, np.ones((4, 6)), threshold=0.1, kernel=3).astype(int)
array([[0, 0, 1, 1, 1, 1],
       [0, 0, 1, 1, 1, 1],
       [0, 0, 1, 1, 1, 1],
       [0, 0, 1, 1, 1, 1]])
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .._validation import as_float_array
from ..methods.dual_resolution import DualResolution
from ..methods.hbao import hbao
from ..raster.rasterizer import rasterize
from .bilateral import border_index, is_empty, joint_bilateral_upsample_spec, per_pixel

__all__ = [
    "spread_spec",
    "recompute_mask_spec",
    "dual_resolution_spec",
    "containing_half_pixel",
    "above_threshold",
    "KERNELS",
]

#: "3x3 or 5x5 is probably sufficient": the window sides of the variance proxy.
KERNELS = (3, 5)
#: The upscale (:func:`ssao_ref.dual_resolution_ao`'s Notes, step 3): joint bilateral
#: upsampling with a 3 x 3 half-resolution window, the step range on the relative depth
#: difference with the blur stage's default threshold (5% of the depth), and a spatial Gaussian
#: of 0.5 half-resolution pixels (a value the Notes leave open; the fast code's).
UPSAMPLE = dict(radius=1, sigma_spatial=0.5, range="step", depth_threshold=0.05, relative=True,
                border="edge", scale=0.5)


# ============================================================================ step 2: the spread
def spread_pixel(ao, i: int, j: int, kernel: int):
    """Slide: "Use (max(AO) - min(AO)) as a rough approximation [of the variance]; compute over
    small kernel in half-resolution buffer", at half-resolution pixel ``(i, j)``.

    Deviations: beyond the image border the edge pixels repeat (:func:`border_index`,
    ``"edge"``); empty pixels count with the occlusion the buffer holds there, 0 (so a window
    across a silhouette against the background has a large spread). The difference is
    rounded to the AO's dtype (numpy scalars), as the stored ``spread`` image is."""
    h, w = ao.shape
    r = kernel // 2
    window = [ao[border_index(i + di, h, "edge"), border_index(j + dj, w, "edge")]
              for di in range(-r, r + 1) for dj in range(-r, r + 1)]
    return max(window) - min(window)


def spread_spec(half_occlusion, kernel: int = 3) -> np.ndarray:
    """``max(AO) - min(AO)`` over each ``kernel x kernel`` window of the half-resolution AO.

    Parameters
    ----------
    half_occlusion : (h, w) float32 or float64
        The half-resolution AO (guard band included).
    kernel : {3, 5}
        Side of the window (beyond the border the edge pixels repeat, ``spread_pixel``).

    Returns
    -------
    (h, w) ndarray
        The spread of each pixel's window, in ``half_occlusion``'s dtype.
    """
    ao = as_float_array(half_occlusion, "half_occlusion")
    if kernel not in KERNELS or ao.ndim != 2:
        raise ValueError(f"kernel must be one of {KERNELS} and half_occlusion 2-D")
    out = np.empty(ao.shape, ao.dtype)
    for i in range(ao.shape[0]):
        for j in range(ao.shape[1]):
            out[i, j] = spread_pixel(ao, i, j, kernel)
    return out


# ============================================================================ step 3: the decision
def containing_half_pixel(i: int, n_full: int, n_half: int) -> int:
    """The half-resolution pixel that contains full-resolution pixel ``i``'s centre, along one
    axis: the two frames share their centre and a half-resolution pixel is two full ones wide,
    so the centre ``i + 1/2`` lies at half-resolution coordinate ``(i + 1/2 - N/2) / 2 + n/2``
    (pixel ``k`` spans ``[k, k + 1)``). A centre exactly on the edge between two half-resolution
    pixels (odd sides: the half-resolution frame is half a full pixel wider on each side)
    belongs to the one after the edge (the half-open span; a choice of this specification).

    Parameters
    ----------
    i : int
        The full-resolution pixel's index along the axis.
    n_full : int
        ``N``, the full-resolution pixels along the axis.
    n_half : int
        ``n``, the half-resolution pixels along the axis (``ceil(N / 2)`` plus guard bands).

    Returns
    -------
    int
        The half-resolution pixel's index.
    """
    k = math.floor((i + Fraction(1, 2) - Fraction(n_full, 2)) / 2 + Fraction(n_half, 2))
    if not 0 <= k < n_half:
        raise ValueError(f"full pixel {i} of {n_full} falls outside the {n_half} half pixels")
    return k


def above_threshold(spread, threshold: float) -> bool:
    """Slide: "if variance is above a certain threshold, compute at full resolution": strictly
    above, compared in the AO's dtype (``spread`` is a numpy scalar; the threshold is rounded to
    its dtype, as a shader's float constant is).

    Parameters
    ----------
    spread : numpy floating scalar
        The pixel's half-resolution window spread (:func:`spread_spec`).
    threshold : float
        The threshold, in ``[0, 1]``.

    Returns
    -------
    bool
        Whether the pixel is recomputed at full resolution.
    """
    return bool(spread > type(spread)(threshold))


def threshold_zero_recomputes_all(threshold: float) -> bool:
    """Slide: "Setting the threshold to 0 causes all values to be recalculated". With "strictly
    above" a window of constant AO (spread 0) would not be; the slide's endpoint overrides it.
    (The other endpoint, 1, needs no rule: a spread of values in [0, 1] is never above 1.)"""
    return threshold == 0


def recompute_pixel(spread, full_depth, y: int, x: int, threshold: float, view) -> bool:
    """Is full-resolution pixel ``(y, x)`` recomputed at full resolution? Only a pixel that sees
    a surface and lies in the view (not the guard band) is; it is when the spread of the
    half-resolution pixel containing its centre is above the threshold (or the threshold is 0)."""
    (y0, y1), (x0, x1) = view
    if is_empty(full_depth[y, x]) or not (y0 <= y < y1 and x0 <= x < x1):
        return False
    if threshold_zero_recomputes_all(threshold):
        return True
    (h, w), (H, W) = spread.shape, full_depth.shape
    return above_threshold(spread[containing_half_pixel(y, H, h), containing_half_pixel(x, W, w)],
                           threshold)


def recompute_mask_spec(half_occlusion, full_depth, *, threshold=0.1, kernel=3,
                        guard_band=0) -> np.ndarray:
    """Which full-resolution pixels dual resolution recomputes (its ``recomputed``).

    Parameters
    ----------
    half_occlusion : (h, w) float
        The half-resolution AO over the whole half-resolution frame (guard band included).
    full_depth : (H, W) float
        The full-resolution depth over the whole frame, ``inf`` where empty.
    threshold : float
        In ``[0, 1]``.
    kernel : {3, 5}
        Side of the window of :func:`spread_spec`.
    guard_band : int
        ``b``, in half-resolution pixels: the full-resolution frame has ``2b`` guard-band pixels
        on each side, which are never recomputed.

    Returns
    -------
    (H, W) bool array
        The recomputed pixels, over the whole full-resolution frame.
    """
    spread = spread_spec(half_occlusion, kernel)
    depth = np.asarray(full_depth)
    H, W = depth.shape
    g = 2 * guard_band
    view = ((g, H - g), (g, W - g))
    return per_pixel((H, W), lambda y, x: recompute_pixel(spread, depth, y, x, threshold,
                                                          view)).astype(bool)


# ============================================================================ the composition
def hbao_radius_clamps(max_radius_px, guard_band: int):
    """HBAO's projected-radius clamp at (half, full) resolution (the fast function's Parameters):
    ``max_radius_px`` is in full-resolution pixels and halved for the half-resolution pass;
    without one and with a guard band ``b > 0`` the radius is clamped to the guard band (the
    lecture's "clamp filter kernel size with a parameter B"): ``b`` half-resolution, ``2b``
    full-resolution pixels."""
    full = 2.0 * guard_band if max_radius_px is None and guard_band > 0 else max_radius_px
    return (None if full is None else 0.5 * full), full


def dual_resolution_pixel(recompute: bool, full_ao, upsampled):
    """Slide: "based on variance, use half-resolution value or recalculate full-resolution
    value"."""
    return full_ao if recompute else upsampled


def dual_resolution_spec(mesh, camera, *, threshold=0.1, kernel=3, layers=1, guard_band=0,
                         **hbao_params) -> DualResolution:
    """Dual-resolution HBAO composed from the pieces (mirrors :func:`ssao_ref.dual_resolution_ao`).

    1. Rasterize the half-resolution G-buffer (``camera.downsampled(2)``, guard band ``b``) and
       run :func:`ssao_ref.hbao` on it (the half-resolution clamp of
       ``hbao_radius_clamps``, all ``layers`` sampled).
    2. :func:`spread_spec` over it.
    3. Rasterize the full-resolution G-buffer (guard band ``2b``); upsample the half-resolution
       AO with :func:`~ssao_ref.spec.bilateral.joint_bilateral_upsample_spec` (``UPSAMPLE``)
       guided by the full-resolution depth.
    4. :func:`recompute_mask_spec`; full-resolution HBAO of every pixel, taken where recomputed
       (``dual_resolution_pixel``); the guard bands cropped.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The world-space scene.
    camera : Camera
        The view, without a guard band.
    threshold : float
        In ``[0, 1]``: the spread above which a pixel is recomputed.
    kernel : {3, 5}
        Side of the spread's half-resolution window.
    layers : int
        Depth-peeled layers rasterized at both resolutions, all sampled.
    guard_band : int
        Guard band in half-resolution pixels on each side (``2 guard_band`` at full
        resolution).
    **hbao_params
        Parameters of :func:`ssao_ref.hbao`, used at both resolutions.

    Returns
    -------
    DualResolution
        With empty ``seconds``.
    """
    if not 0.0 <= threshold <= 1.0 or kernel not in KERNELS:
        raise ValueError(f"threshold must be in [0, 1] and kernel one of {KERNELS}")
    b = guard_band
    params = dict(hbao_params)
    clamp_half, clamp_full = hbao_radius_clamps(params.pop("max_radius_px", None), b)
    half_cam = camera.downsampled(2).with_guard_band(b)
    full_cam = camera.with_guard_band(2 * b)
    half_gb = rasterize(mesh, half_cam, layers=layers)
    half_ao = hbao(half_gb, max_radius_px=clamp_half, sample_layers=layers, **params)
    full_gb = rasterize(mesh, full_cam, layers=layers)
    full_depth = full_gb.depth[0]
    upsampled = joint_bilateral_upsample_spec(half_ao, half_gb.depth[0], full_depth, **UPSAMPLE)
    recompute = recompute_mask_spec(half_ao, full_depth, threshold=threshold, kernel=kernel,
                                    guard_band=b)
    full_ao = hbao(full_gb, max_radius_px=clamp_full, sample_layers=layers, **params)
    occlusion = upsampled.copy()
    for y, x in np.ndindex(occlusion.shape):
        occlusion[y, x] = dual_resolution_pixel(recompute[y, x], full_ao[y, x], upsampled[y, x])
    rows, cols = full_cam.inner
    hr, hc = half_cam.inner
    return DualResolution(
        occlusion=occlusion[rows, cols],
        recomputed=recompute[rows, cols],
        half_occlusion=half_ao[hr, hc],
        upsampled=upsampled[rows, cols],
        spread=spread_spec(half_ao, kernel)[hr, hc],
        covered=np.isfinite(full_depth)[rows, cols],
        seconds={},
    )
