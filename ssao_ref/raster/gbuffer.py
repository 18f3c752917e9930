"""The G-buffer: depth-peeled layers of depth, eye-space position, normal and face index."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import check_int, count_and_first
from ..scene.camera import Camera

__all__ = ["GBuffer"]


@dataclass(frozen=True)
class GBuffer:
    """Depth-peeled geometry buffers, front to back.

    Parameters
    ----------
    depth : (L, H, W) float32 (or float64)
        Positive linear eye depth ``-z_eye``; ``inf`` where the layer is empty. Layers are front
        to back: ``depth[k] <= depth[k + 1]`` wherever both are covered.
    position : (L, H, W, 3) float
        Eye-space position, NaN where empty.
    normal : (L, H, W, 3) float
        Unit geometric (face) normal in eye space, turned to face the camera; NaN where empty.
    face : (L, H, W) int32
        Index into the caller's ``mesh.faces``; -1 where empty (or unknown, for a G-buffer built
        from someone else's depth buffer).
    camera : Camera
        The camera the buffers were made with (possibly with a guard band).
    depth_error : (L, H, W) float64, optional
        For a G-buffer read from someone else's depth buffer
        (:func:`~ssao_ref.raster.depth.gbuffer_from_depth`): a bound on the error of ``depth``
        from the buffer's own storage and arithmetic (eye units), so that its surface can be
        found on the mesh (:func:`ssao_ref.reference.surface.mesh_surface`). ``None`` for a
        rasterized G-buffer, whose points lie on the mesh.
    """

    depth: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    face: np.ndarray
    camera: Camera
    depth_error: np.ndarray | None = None

    def __post_init__(self):
        if not isinstance(self.camera, Camera):
            raise ValueError(f"camera must be a ssao_ref.Camera, got {type(self.camera).__name__}")
        for name in ("depth", "position", "normal", "face", "depth_error"):
            a = getattr(self, name)
            if a is None and name == "depth_error":
                continue
            if not isinstance(a, np.ndarray):
                raise ValueError(f"{name} must be a NumPy array, got {type(a).__name__} "
                                 "(np.asarray it)")
        d = self.depth
        if d.ndim != 3:
            raise ValueError(f"depth must be (L, H, W), got shape {d.shape}")
        if d.shape[1:] != self.camera.shape:
            raise ValueError(f"depth shape {d.shape} does not match camera {self.camera.shape}")
        for name in ("position", "normal"):
            a = getattr(self, name)
            if a.shape != d.shape + (3,):
                raise ValueError(f"{name} must have shape {d.shape + (3,)}, got {a.shape}")
        if self.face.shape != d.shape:
            raise ValueError(f"face must have shape {d.shape}, got {self.face.shape}")
        if d.dtype.kind != "f":
            raise ValueError(f"depth must be a float array, got dtype {d.dtype}")
        if self.face.dtype.kind not in "iu":
            raise ValueError(f"face must be an integer array, got dtype {self.face.dtype}")
        # depth is positive, +inf where empty: NaN, zero, negative or -inf depth is refused
        # (a kernel would otherwise take it silently for an empty pixel)
        if not (d > 0).all():
            count, first = count_and_first(~(d > 0))
            raise ValueError(
                f"depth must be > 0 (or +inf where empty); {count} value(s) are not, "
                f"the first is {d[first]!r} at index {first}"
            )
        e = self.depth_error
        if e is not None:
            if e.shape != d.shape:
                raise ValueError(f"depth_error must have shape {d.shape}, got {e.shape}")
            if not (e[np.isfinite(d)] >= 0).all():
                raise ValueError("depth_error must be >= 0 and finite on covered pixels")

    @property
    def layers(self) -> int:
        return self.depth.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return self.depth.shape[1:]

    @property
    def dtype(self) -> np.dtype:
        return self.depth.dtype

    @property
    def covered(self) -> np.ndarray:
        """``(L, H, W)`` bool: where each layer has a surface."""
        return np.isfinite(self.depth)

    def layer(self, k: int) -> "GBuffer":
        """A one-layer G-buffer holding layer ``k``.

        Parameters
        ----------
        k : int
            The layer, in ``[0, layers)``.

        Returns
        -------
        GBuffer
            One layer (views of this G-buffer's arrays), the same camera.
        """
        k = check_int(k, "k", minimum=0, maximum=self.layers - 1)
        sl = slice(k, k + 1)
        err = None if self.depth_error is None else self.depth_error[sl]
        return GBuffer(self.depth[sl], self.position[sl], self.normal[sl], self.face[sl], self.camera,
                       err)

    def crop_guard_band(self, band: int = 0, camera=None) -> "GBuffer":
        """The G-buffer with a narrower guard band: its central pixels (a view, no copy).

        Parameters
        ----------
        band : int
            The guard band kept on each side, ``0 <= band <= camera.guard_band`` (default 0:
            the original camera's view).
        camera : Camera, optional
            The camera of the result, ``band`` its guard band and of the same pixels (e.g.
            the view camera's ``with_guard_band(band)``, bit for bit the camera a direct
            rasterization would have). Default: derived from this one (its field of view
            may differ from the original's in the last bit).

        Returns
        -------
        GBuffer
            The buffers' central ``(H - 2 d) x (W - 2 d)`` pixels, ``d = guard_band - band``.
        """
        cam = self.camera
        band = check_int(band, "band", minimum=0, maximum=cam.guard_band)
        d = cam.guard_band - band
        if camera is None:
            camera = cam.without_guard_band().with_guard_band(band) if d else cam
        h, w = self.shape
        if tuple(camera.shape) != (h - 2 * d, w - 2 * d) or camera.guard_band != band:
            raise ValueError(f"camera must be {w - 2 * d}x{h - 2 * d} with guard band {band}, "
                             f"got {camera.width}x{camera.height} with {camera.guard_band}")
        if d == 0 and camera is cam:
            return self
        rows, cols = slice(d, h - d), slice(d, w - d)
        return GBuffer(
            self.depth[:, rows, cols],
            self.position[:, rows, cols],
            self.normal[:, rows, cols],
            self.face[:, rows, cols],
            camera,
            None if self.depth_error is None else self.depth_error[:, rows, cols],
        )

    def arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The buffers by name, for saving: ``depth``, ``position``, ``normal``, ``face``.

        Parameters
        ----------
        prefix : str
            Put before every name (``"gbuffer_"``: ``gbuffer_depth``, ...).

        Returns
        -------
        dict of str to numpy.ndarray
            The four arrays (not copied).
        """
        return {
            prefix + "depth": self.depth,
            prefix + "position": self.position,
            prefix + "normal": self.normal,
            prefix + "face": self.face,
        }
