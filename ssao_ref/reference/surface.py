"""Surface points of someone else's depth buffer, found on the mesh.

A GPU's depth buffer is not the mesh: its values are rounded by the storage (24-bit or 16-bit
UNORM, float32, float16) and by the rasterizer's own arithmetic, which snaps vertices to a
sub-pixel grid (1/256 px on current hardware) and so moves each triangle's depth plane by up to
half a snap step times its depth gradient, a lot at grazing angles. A point unprojected from
such a depth can lie behind the true surface, inside the solid, where every ray is blocked.

So when the reference has the mesh, each pixel's surface comes from the mesh
(:func:`mesh_surface`): the pixel's primary ray (through its centre, from the eye) is
intersected with the mesh, hit after hit front to back, and the first hit whose depth matches
the buffer's within the bound

``tolerance = depth_error + max(SNAP_PX, SNAP_TILT F) g + e_v (1 + f g / z)``,
``g = |dz/dx| + |dz/dy|``

(:data:`SNAP_PX`: two steps of the 1/256 px grid; :data:`SNAP_TILT` ``F``: the tilt snapping
gives the hit face's plane, ``F`` its screen shape factor, the larger of the two wherever ``F``
applies; ``e_v = VERTEX_ULPS 2^-24 S``, the float32
vertex transform's error for the hit face's largest world coordinate ``S``, or the eye's, moving
the vertices in depth and by ``e_v f / z`` pixels on screen)

is the pixel's point, with that face's normal. ``depth_error`` is the storage's part
(:func:`ssao_ref.raster.depth.depth_error_bound`, carried by the G-buffer); ``dz/dx``,
``dz/dy`` are the hit plane's eye-depth gradient per pixel,
``z s |n_x| / |n . D|`` and ``z s |n_y| / |n . D|`` (``n`` the eye-space normal, ``D`` the
pixel's direction scaled to ``z = -1``, ``s`` the pixel size at depth 1).

A pixel whose depth matches no hit (the buffer shows a surface the mesh does not have there,
or the mesh a surface in front of the buffer's beyond the bound) is a *mismatch*: it is
reported (``MeshSurface.matched``, ``MeshSurface.offset``), never traced from the
buffer's own point. The reference traces it from the hit nearest to the buffer's depth, or
not at all when the ray misses the mesh, and says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..raster.gbuffer import GBuffer
from . import raytrace

__all__ = ["MeshSurface", "mesh_surface", "SNAP_PX", "SNAP_TILT", "VERTEX_ULPS", "MAX_HITS"]

#: The bound's factor on the depth gradient, in pixels. Rounding a vertex to a 1/256 px grid
#: moves it by at most 1/512 px per axis, which moves the depth plane at a pixel centre by at
#: most ``(|dz/dx| + |dz/dy|) / 512`` to first order; a GPU's float32 plane set-up adds to that, so
#: the bound is two whole steps (four times the first-order bound).
SNAP_PX = 2.0 / 256.0

#: Snapping also tilts a triangle's plane: moving its vertices by ``delta`` (at most ``sqrt(2) /
#: 512`` px) changes a barycentric ``lambda_i`` at a point inside by at most ``delta / h_i``
#: (``h_i`` the height over the edge opposite vertex ``i``), so the depth there by at most
#: ``delta sum_i |z_i - z| / h_i <= delta g L sum_i 1 / h_i = delta g F`` with ``F = L P / (2
#: A)`` (``L`` the longest edge, ``P`` the perimeter, ``A`` the area, in pixels; the
#: translation of :data:`SNAP_PX`'s first-order bound is the case of equal moves). ``F`` is
#: least for an equilateral triangle, ``2 sqrt(3) = 3.46`` (a random sample of 200,000
#: triangles: none lower), so ``SNAP_TILT F`` is at least 1.22 :data:`SNAP_PX`: it rules
#: wherever it applies (a well-shaped triangle, ``F`` 3.5-6, gets 1.2-2 times the two steps),
#: and a sliver gets far more: thin-rods' rod faces at 160x120 have slivers 51 px long and
#: 0.27 px wide (``F = 384``), whose snapped planes put a pixel 2.0e-4 off a tolerance of
#: 1.7e-4 (linear float32 depth). :data:`SNAP_PX` remains for the faces where ``F`` does not
#: apply: those reaching behind the near plane (clipped by the GPU, new vertices) and those of
#: no screen area.
SNAP_TILT = math.sqrt(2.0) / 512.0

#: The GPU's float32 vertex transform (world to clip, a sum of products of coordinates up to
#: the face's largest ``S``) moves each vertex by a few ulps of ``S``: the bound is this many,
#: times ``2^-24 S``. With both bounds, ``benchmarks/accuracy_gpu_depth.py`` flags only
#: silhouette flips on every built-in scene and depth format of Mesa's llvmpipe (320x240), and
#: ``tests/test_gl_depth.py`` checks it at 96x72; without this term grazing-floor's 200-unit
#: floor was flagged at 13,641 pixels of 320x240 (24-bit window depth).
VERTEX_ULPS = 8.0

#: Hits along one primary ray that are looked at, front to back, before a pixel is called a
#: mismatch: a depth complexity no built-in scene reaches (the colonnade's is under 8).
MAX_HITS = 16

#: A continued primary ray starts this far (relative to the scene's extent and the distance
#: travelled) past the last hit, so that Embree's float32 does not find the same face again.
_CONTINUE_REL = 2.0**-18

#: Relative float32 rounding of a depth computed by the rasterizer that made the buffer
#: (a few ulps), added to every tolerance.
_F32_REL = 4.0 * 2.0**-24


@dataclass(frozen=True)
class MeshSurface:
    """The mesh surface under each covered pixel of one G-buffer layer.

    Parameters
    ----------
    pixels : (N,) int64
        Flat indices ``y * W + x`` of the covered pixels.
    points : (N, 3) float64
        World-space points on the mesh (the matched hit, or for a mismatch the hit nearest to
        the buffer's depth); the eye where the ray missed the mesh (``face == -1``).
    normals : (N, 3) float64
        Unit world-space face normals, turned towards the eye.
    face : (N,) int64
        The face hit, ``-1`` where the ray missed the mesh.
    matched : (N,) bool
        Whether the buffer's depth matches ``points`` within ``tolerance``.
    offset : (N,) float64
        Buffer depth minus the mesh depth at ``points`` (> 0: the buffer lies behind the mesh);
        ``inf`` where the ray missed the mesh.
    tolerance : (N,) float64
        The bound the depth was held to (module docstring; ``inf`` at a hit seen edge-on).
    shape : (int, int)
        ``(H, W)`` of the layer.
    """

    pixels: np.ndarray
    points: np.ndarray
    normals: np.ndarray
    face: np.ndarray
    matched: np.ndarray
    offset: np.ndarray
    tolerance: np.ndarray
    shape: tuple[int, int]

    def image(self, values, fill) -> np.ndarray:
        """``(H, W)`` image of per-pixel ``values`` (N,), ``fill`` where not covered.

        Parameters
        ----------
        values : (N,) array
            One value per covered pixel, in the order of ``pixels``.
        fill : scalar
            The value of the pixels not covered.

        Returns
        -------
        (H, W) array
            The image, in ``values``' dtype.
        """
        values = np.asarray(values)
        out = np.full(self.shape[0] * self.shape[1], fill, dtype=values.dtype)
        out[self.pixels] = values
        return out.reshape(self.shape)

    @property
    def mismatch(self) -> np.ndarray:
        """``(H, W)`` bool: covered pixels whose depth matches no mesh hit."""
        return self.image(~self.matched, False)


def _shape_factor(tri_world: np.ndarray, cam) -> np.ndarray:
    """``F = L P / (2 A)`` of each triangle ``(n, 3, 3)`` on screen, in pixels (:data:`SNAP_TILT`);
    0 for a triangle reaching behind the near plane (the GPU clips it) or of no screen area."""
    m = cam.eye_from_world
    e = tri_world @ m[:3, :3].T + m[:3, 3]  # (n, 3, 3) eye space
    front = (e[..., 2] < -cam.near).all(axis=1)
    z = np.where(front[:, None], e[..., 2], -1.0)
    px = e[..., :2] / -z[..., None] / cam.pixel_size  # pixel units (the offset cancels)
    edges = np.roll(px, -1, axis=1) - px
    lengths = np.linalg.norm(edges, axis=-1)
    area = 0.5 * np.abs(edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 0, 1] * edges[:, 1, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        f = lengths.max(axis=1) * lengths.sum(axis=1) / (2.0 * area)
    return np.where(front & np.isfinite(f), f, 0.0)


def mesh_surface(vertices, faces, gbuffer: GBuffer, *, layer: int = 0,
                 snap_px: float = SNAP_PX, snap_tilt: float = SNAP_TILT) -> MeshSurface:
    """Find the surface of each covered pixel of a G-buffer layer on the mesh.

    Parameters
    ----------
    vertices : (V, 3) float
        World-space mesh vertices (checked by the caller: finite where referenced).
    faces : (F, 3) int
        Triangles.
    gbuffer : GBuffer
        Its ``depth[layer]`` is matched; ``depth_error[layer]`` (the storage's error bound) is
        used when present, 0 otherwise.
    layer : int
        The layer.
    snap_px : float
        The rasterizer's vertex snap step in pixels (:data:`SNAP_PX`).
    snap_tilt : float
        The snap's tilt of a sliver's plane, per unit of its shape factor (:data:`SNAP_TILT`;
        0 leaves it out).

    Returns
    -------
    MeshSurface
        Per covered pixel: the point, normal and face on the mesh, whether it matched, the
        buffer's offset from it and the tolerance.

    Notes
    -----
    Primary rays go from the eye through pixel centres, ``(x + 0.5, y + 0.5)``, like a GPU's
    samples. A hit's depth is computed in float64 from the face's plane, not from Embree's
    float32 distance. Each miss of the tolerance in front of the buffer's depth continues the
    ray past that hit (at most :data:`MAX_HITS` hits); a hit behind the buffer's depth by more
    than the tolerance, or a miss, ends the search.
    """
    cam = gbuffer.camera
    h, w = gbuffer.shape
    z_all = gbuffer.depth[layer].astype(np.float64).ravel()
    pixels = np.flatnonzero(np.isfinite(z_all))
    n = len(pixels)
    z_buf = z_all[pixels]
    err = (np.zeros(n) if gbuffer.depth_error is None
           else gbuffer.depth_error[layer].astype(np.float64).ravel()[pixels])
    d_eye = cam.pixel_directions_eye(np.float64, writeable=False).reshape(-1, 3)[pixels]
    d_len = np.linalg.norm(d_eye, axis=1)  # depth = t / |D| along the unit ray
    m = cam.world_from_eye
    rot, eye = m[:3, :3], m[:3, 3]
    u_world = (d_eye / d_len[:, None]) @ rot.T
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    scene = raytrace.cached_scene(v, f)
    s = cam.pixel_size  # eye units per pixel at depth 1: f = 1 / s
    eye_scale = float(np.abs(eye).max())

    points = np.repeat(eye[None], n, axis=0)
    normals = -u_world.copy()
    face = np.full(n, -1, dtype=np.int64)
    matched = np.zeros(n, dtype=bool)
    offset = np.full(n, np.inf)
    tolerance = np.full(n, np.inf)
    best = np.full(n, np.inf)  # |offset| of the best hit so far (for mismatches)

    active = np.arange(n)
    t_from = np.zeros(n)  # where each active ray starts, along it from the eye
    for _ in range(MAX_HITS):
        if len(active) == 0:
            break
        hits = raytrace.first_hits(scene, eye + u_world[active] * t_from[active, None],
                                   u_world[active])
        hit = hits.face >= 0
        active, fc = active[hit], hits.face[hit]
        if len(active) == 0:
            break
        a, b, c = v[f[fc, 0]], v[f[fc, 1]], v[f[fc, 2]]
        nrm = np.cross(b - a, c - a)
        nrm /= np.linalg.norm(nrm, axis=1)[:, None]
        u = u_world[active]
        cos = np.einsum("ij,ij->i", nrm, u)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_plane = np.einsum("ij,ij->i", nrm, a - eye) / cos
        # edge-on (cos ~ 0) the plane's distance is undefined: Embree's own distance stands
        t_hit = np.where(np.isfinite(t_plane) & (np.abs(cos) > 1e-12), t_plane,
                         t_from[active] + hits.t[hit])
        z_hit = t_hit / d_len[active]
        nrm = np.where((cos > 0)[:, None], -nrm, nrm)  # towards the eye
        n_eye = nrm @ rot  # rot^T applied to each row
        with np.errstate(divide="ignore", invalid="ignore"):
            grad = z_hit * s * (np.abs(n_eye[:, 0]) + np.abs(n_eye[:, 1])) / np.abs(
                np.einsum("ij,ij->i", n_eye, d_eye[active]))
        grad = np.where(np.isfinite(grad), grad, np.inf)
        scale = np.maximum(np.abs(np.stack([a, b, c], axis=1)).max(axis=(1, 2)), eye_scale)
        e_v = VERTEX_ULPS * 2.0**-24 * scale
        snap = np.maximum(snap_px, snap_tilt * _shape_factor(np.stack([a, b, c], axis=1), cam))
        tol = err[active] + snap * grad + e_v * (1.0 + grad / (z_hit * s)) + _F32_REL * z_hit
        diff = z_buf[active] - z_hit
        ok = np.abs(diff) <= tol
        better = ~matched[active] & (np.abs(diff) < best[active])
        take = ok | better
        idx = active[take]
        points[idx] = eye + u[take] * t_hit[take, None]
        normals[idx] = nrm[take]
        face[idx] = fc[take]
        offset[idx] = diff[take]
        tolerance[idx] = tol[take]
        best[idx] = np.abs(diff[take])
        matched[active[ok]] = True
        # go on past hits in front of the buffer's depth; stop on a match or a hit behind it
        go = ~ok & (diff > tol)
        active = active[go]
        t_from[active] = t_hit[go] + _CONTINUE_REL * (scene.extent + t_hit[go])
    return MeshSurface(pixels=pixels.astype(np.int64), points=points, normals=normals, face=face,
                       matched=matched, offset=offset, tolerance=tolerance, shape=(h, w))
