"""Depth buffers as GPUs write them, from a mesh and a camera: for tests of the oracle's readers.

A GPU's depth differs from the exact depth of the mesh in two ways, both emulated here:

1. The rasterizer clips triangles at the near plane and snaps the vertices to a sub-pixel grid
   (:data:`GPU_SUBPIXEL`, 1/256 px: 8 bits of sub-pixel precision, what current desktop GPUs
   and Mesa's llvmpipe use), which moves each triangle's depth plane by up to half a snap step
   times its depth gradient (:func:`snap_vertices`: each vertex moves within its own depth
   plane to the snapped pixel position, and the moved mesh is rasterized).
2. The storage rounds the value: 24-bit or 16-bit UNORM window depth, float32 window depth
   (``gl_FragCoord.z``), reversed-Z float32, or linear depth written by a shader in float16 or
   float32 (:data:`FORMATS`).

:func:`gpu_depth` returns the buffer, the ``kind`` and ``depth_bits`` to read it with
(:func:`ssao_ref.gbuffer_from_depth`), top row first unless ``bottom_up=True`` (what
``glReadPixels`` returns).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..raster.rasterizer import rasterize
from ..scene.camera import Camera
from ..scene.meshes import mesh_arrays

__all__ = [
    "GPU_SUBPIXEL",
    "FORMATS",
    "GPUDepth",
    "snap_vertices",
    "gpu_depth",
    "window_depth",
    "silhouette_mask",
    "max_silhouette_flips",
]

#: Sub-pixel grid of a GPU's vertex snapping, per pixel (8 bits).
GPU_SUBPIXEL = 256

#: Depth formats: name -> (kind to read it as, depth_bits, stored dtype).
FORMATS = {
    "unorm24": ("window", 24, np.float64),
    "unorm16": ("window", 16, np.float64),
    "float32": ("window", None, np.float32),
    "reversed_float32": ("window_reversed", None, np.float32),
    "linear_float32": ("linear", None, np.float32),
    "linear_float16": ("linear", None, np.float16),
}


class GPUDepth(NamedTuple):
    """A depth buffer as a GPU writes it, and how to read it.

    Parameters
    ----------
    depth : (H, W) array
        The buffer, in the format's dtype (UNORM values as their float64 quotient).
    kind : str
        The ``kind`` of :func:`ssao_ref.gbuffer_from_depth` that reads it.
    depth_bits : int or None
        Its ``depth_bits`` (the UNORM width), or None for a float format.
    """

    depth: np.ndarray
    """(H, W), in the format's dtype (UNORM values as their float64 quotient)."""
    kind: str
    """The ``kind`` of :func:`ssao_ref.gbuffer_from_depth`."""
    depth_bits: int | None
    """Its ``depth_bits``."""


def snap_vertices(mesh, camera: Camera, *, subpixel: int = GPU_SUBPIXEL):
    """The mesh as a GPU's rasterizer sees it: clipped at the near plane, then snapped.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        World-space mesh.
    camera : Camera
        The camera whose near plane clips and whose pixel grid the vertices snap to.
    subpixel : int
        Grid steps per pixel.

    Returns
    -------
    trimesh.Trimesh
        Triangles wholly in front of the near plane as they were, those crossing it clipped
        there (one or two triangles each, in clip space before the snap, as a GPU does: a
        vertex behind the eye has no pixel position), none behind it; then every vertex moved
        within its own depth plane to the nearest grid point of its pixel position (at most
        ``1 / (2 subpixel)`` px per axis).
    """
    import trimesh

    vertices, faces = mesh_arrays(mesh)
    ones = np.ones((len(vertices), 1))
    eye = (np.hstack([vertices, ones]) @ camera.eye_from_world.T)[:, :3]
    tri = _clip_near(eye[faces], camera.near * (1.0 + _NEAR_INSIDE))
    pts = tri.reshape(-1, 3)
    depth = -pts[:, 2]
    px = camera.project_eye(pts)
    snapped = np.round(px * subpixel) / subpixel
    f = camera.focal_px
    moved = pts.copy()
    moved[:, 0] = (snapped[:, 0] - camera.width / 2.0) / f * depth
    moved[:, 1] = -(snapped[:, 1] - camera.height / 2.0) / f * depth
    world = (np.hstack([moved, np.ones((len(moved), 1))]) @ camera.world_from_eye.T)[:, :3]
    return trimesh.Trimesh(world, np.arange(len(world)).reshape(-1, 3), process=False)


#: The emulated clip plane lies this far (relative) in front of ``near``, so that the
#: rasterizer's own near clip leaves the clipped triangles alone.
_NEAR_INSIDE = 2.0**-20


def _clip_near(tri, near):
    """Triangles ``(T, 3, 3)`` in eye space clipped to ``-z >= near``: ``(T', 3, 3)``."""
    s = -tri[..., 2] - near  # > = 0 in front
    front = s >= 0
    count = front.sum(axis=1)
    out = [tri[count == 3]]
    for k in (1, 2):
        t, sd, fr = tri[count == k], s[count == k], front[count == k]
        if len(t) == 0:
            continue
        # rotate each triangle so that vertex 0 is the lone front (k=1) or lone back (k=2) one
        lone = np.argmax(fr if k == 1 else ~fr, axis=1)
        order = (lone[:, None] + np.arange(3)[None]) % 3
        t = np.take_along_axis(t, order[..., None], axis=1)
        sd = np.take_along_axis(sd, order, axis=1)
        p0, p1, p2 = t[:, 0], t[:, 1], t[:, 2]
        q1 = p0 + (p1 - p0) * (sd[:, 0] / (sd[:, 0] - sd[:, 1]))[:, None]  # edge 0-1 at near
        q2 = p0 + (p2 - p0) * (sd[:, 0] / (sd[:, 0] - sd[:, 2]))[:, None]  # edge 0-2 at near
        if k == 1:
            out.append(np.stack([p0, q1, q2], axis=1))
        else:  # the quad q1, p1, p2, q2 (same winding)
            out.append(np.stack([q1, p1, p2], axis=1))
            out.append(np.stack([q1, p2, q2], axis=1))
    return np.concatenate(out, axis=0)


def window_depth(depth, camera: Camera) -> np.ndarray:
    """OpenGL window depth in [0, 1] (``glDepthRange(0, 1)``) of linear depth, float64; 1 where
    empty. ``d = f (z - n) / (z (f - n))``, ``1 - n / z`` for ``far = inf``.

    Parameters
    ----------
    depth : (H, W) float array
        Linear depth ``-z_eye`` (inf: empty).
    camera : Camera
        Gives ``near`` (``n``) and ``far`` (``f``).

    Returns
    -------
    (H, W) float64 array
        The window depth.
    """
    z = np.asarray(depth, dtype=np.float64)
    n, f = camera.near, camera.far
    with np.errstate(invalid="ignore", divide="ignore"):
        d = 1.0 - n / z if math.isinf(f) else f * (z - n) / (z * (f - n))
    return np.where(np.isfinite(z), d, 1.0)


def gpu_depth(mesh, camera: Camera, fmt: str, *, subpixel: int = GPU_SUBPIXEL,
              bottom_up: bool = False) -> GPUDepth:
    """The depth buffer a GPU writes for ``mesh`` seen by ``camera``, in format ``fmt``.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The world-space scene.
    camera : Camera
        The view (its near and far planes set the window depth).
    fmt : str
        One of :data:`FORMATS`.
    subpixel : int
        The vertex snap grid (:func:`snap_vertices`); 0 for no snapping.
    bottom_up : bool
        Rows bottom first, as ``glReadPixels`` returns them.

    Returns
    -------
    GPUDepth
        The buffer and how :func:`ssao_ref.gbuffer_from_depth` reads it.
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {', '.join(FORMATS)}, got {fmt!r}")
    kind, bits, dtype = FORMATS[fmt]
    snapped = snap_vertices(mesh, camera, subpixel=subpixel) if subpixel else mesh
    z = rasterize(snapped, camera).depth[0].astype(np.float64)
    if kind == "linear":
        out = z.astype(dtype)
    else:
        d = window_depth(z, camera)
        if bits is not None:
            scale = 2.0**bits - 1.0
            d = np.round(d * scale) / scale
        out = (d if kind == "window" else 1.0 - d).astype(dtype)
    if bottom_up:
        out = out[::-1].copy()
    return GPUDepth(out, kind, bits)


def silhouette_mask(depth, *, px: int = 1, rel: float = 0.01) -> np.ndarray:
    """``(H, W)`` bool: pixels within ``px`` (Chebyshev) of a silhouette of a depth image.

    A silhouette lies between 4-neighbours of which one is empty (``inf``) or whose depths
    differ by more than ``rel`` of the nearer one; both sides are marked, then dilated by
    ``px`` (``px=0``: just the pixels on either side).

    Parameters
    ----------
    depth : (H, W) float array
        Linear depth (inf: empty).
    px : int
        The dilation in pixels (>= 0).
    rel : float
        The relative depth step that makes a silhouette.

    Returns
    -------
    (H, W) bool array
        The pixels near a silhouette.
    """
    from scipy import ndimage

    d = np.where(np.isfinite(depth), np.asarray(depth, dtype=np.float64), 1e30)
    edge = np.zeros(d.shape, bool)
    for axis in (0, 1):
        a = np.moveaxis(d, axis, 0)
        e = np.moveaxis(edge, axis, 0)  # a view: writes go to edge
        jump = np.abs(a[1:] - a[:-1]) > rel * np.minimum(a[1:], a[:-1])
        e[1:] |= jump
        e[:-1] |= jump
    if px:
        edge = ndimage.binary_dilation(edge, structure=np.ones((3, 3), bool), iterations=px)
    return edge


def max_silhouette_flips(depth, snap_px: float) -> float:
    """A 3-sigma bound on how many pixel centres a snap of ``snap_px`` moves across silhouettes.

    A silhouette pixel's centre changes sides only when it lies within ``snap_px`` of the edge,
    a fraction ``2 snap_px`` of the pixel at most (either side); with ``m`` such pixels
    (:func:`silhouette_mask` with ``px=0``) the count is at most Poisson with mean
    ``2 snap_px m``: the bound is that mean plus 3 of its standard deviations, plus 3 for the
    small-count regime.

    Parameters
    ----------
    depth : (H, W) float array
        Linear depth (inf: empty).
    snap_px : float
        The largest vertex move in pixels.

    Returns
    -------
    float
        The bound on the number of pixels that change sides.
    """
    mean = 2.0 * snap_px * float(silhouette_mask(depth, px=0).sum())
    return mean + 3.0 * mean**0.5 + 3.0
