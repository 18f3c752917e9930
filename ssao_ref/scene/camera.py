"""Pinhole camera with OpenGL conventions.

Eye space is right-handed: the camera sits at the origin, looks down -Z, +Y is up. ``depth`` is
the positive linear distance along the view axis, ``-z_eye``. Images are ``(H, W)`` with row 0
at the top; pixel ``(y, x)`` has its centre at ``(x + 0.5, y + 0.5)`` in pixel coordinates.

Transforms are named ``a_from_b`` so that a product reads right to left:
``ndc_from_world = ndc_from_eye @ eye_from_world``.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, replace
from functools import lru_cache

import numpy as np

from .._validation import MAX_PIXELS, MAX_SIDE, check_int, check_real, check_vector3

__all__ = ["Camera"]


def _pixel_directions(camera: "Camera", dtype: str) -> np.ndarray:
    """The camera's pixel-centre directions (read-only, cached): they depend only on the image
    size and the field of view, not on where the camera is."""
    return _directions(camera.width, camera.height, camera.pixel_size, dtype)


@lru_cache(maxsize=8)
def _directions(width: int, height: int, pixel_size: float, dtype: str) -> np.ndarray:
    s = pixel_size
    x = (np.arange(width, dtype=np.float64) + 0.5 - width / 2.0) * s
    y = -(np.arange(height, dtype=np.float64) + 0.5 - height / 2.0) * s
    d = np.empty((height, width, 3), dtype=np.float64)
    d[..., 0] = x[None, :]
    d[..., 1] = y[:, None]
    d[..., 2] = -1.0
    d = d.astype(dtype, copy=False)
    d.flags.writeable = False
    return d


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Parameters
    ----------
    width, height : int
        Image size in pixels: each side in [1, 16384], at most 8192 x 8192 pixels in all.
    fov_y_deg : float
        Vertical field of view in degrees, in (0, 180).
    near, far : float
        Clip distances along the view axis, ``0 < near < far`` (``far`` may be ``inf``).
    eye, target, up : 3 floats
        World-space position of the camera, the point it looks at, and the up hint.
    guard_band : int
        Number of pixels on each side by which this camera was enlarged with
        :meth:`with_guard_band` (0 for an ordinary camera). The central
        ``(height - 2 guard_band, width - 2 guard_band)`` pixels are the original camera's.

    Notes
    -----
    Pixels are square: one pixel spans ``pixel_size = 2 tan(fov_y / 2) / height`` eye units at
    depth 1, horizontally and vertically. The ray through the centre of pixel ``(y, x)`` has the
    eye-space direction ``((x + 0.5 - W/2) s, -(y + 0.5 - H/2) s, -1)`` with ``s = pixel_size``,
    so ``position_eye = direction * depth``.
    """

    width: int
    height: int
    _: KW_ONLY
    fov_y_deg: float = 60.0
    near: float = 0.1
    far: float = 100.0
    eye: tuple = (0.0, 0.0, 0.0)
    target: tuple = (0.0, 0.0, -1.0)
    up: tuple = (0.0, 1.0, 0.0)
    guard_band: int = 0

    def __post_init__(self):
        set_ = object.__setattr__
        width = check_int(self.width, "width", minimum=1, maximum=MAX_SIDE)
        height = check_int(self.height, "height", minimum=1, maximum=MAX_SIDE)
        if width * height > MAX_PIXELS:
            raise ValueError(
                f"camera size {width}x{height} has {width * height} pixels, more than the "
                f"limit of {MAX_PIXELS} (8192x8192)"
            )
        set_(self, "width", width)
        set_(self, "height", height)
        fov = check_real(self.fov_y_deg, "fov_y_deg", positive=True)
        if not fov < 180.0:
            raise ValueError(f"fov_y_deg must be in (0, 180), got {fov}")
        set_(self, "fov_y_deg", fov)
        near = check_real(self.near, "near", positive=True)
        far = check_real(self.far, "far", positive=True, allow_inf=True)
        if not far > near:
            raise ValueError(f"far must be > near, got near={near}, far={far}")
        set_(self, "near", near)
        set_(self, "far", far)
        eye = check_vector3(self.eye, "eye")
        target = check_vector3(self.target, "target")
        up = check_vector3(self.up, "up")
        forward = np.subtract(target, eye)
        if not np.linalg.norm(forward) > 0:
            raise ValueError(f"target must differ from eye, both are {eye}")
        f = forward / np.linalg.norm(forward)
        if np.linalg.norm(np.cross(f, up)) < 1e-9 * max(np.linalg.norm(up), 1e-300):
            raise ValueError(f"up {up} must not be parallel to the view direction {tuple(f)}")
        set_(self, "eye", eye)
        set_(self, "target", target)
        set_(self, "up", up)
        gb = check_int(self.guard_band, "guard_band", minimum=0)
        if 2 * gb >= min(width, height):
            raise ValueError(f"guard_band {gb} leaves no inner image in a {width}x{height} camera")
        set_(self, "guard_band", gb)

    # ------------------------------------------------------------------ derived constants
    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)``."""
        return (self.height, self.width)

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @property
    def tan_half_fov_y(self) -> float:
        return math.tan(math.radians(self.fov_y_deg) / 2.0)

    @property
    def pixel_size(self) -> float:
        """Width (= height) of one pixel in eye units at depth 1."""
        return 2.0 * self.tan_half_fov_y / self.height

    @property
    def focal_px(self) -> float:
        """Focal length in pixels: an eye-space length ``l`` at depth ``d`` spans ``l f / d`` px."""
        return 1.0 / self.pixel_size

    # ------------------------------------------------------------------ transforms
    @property
    def eye_from_world(self) -> np.ndarray:
        """4x4 float64 view matrix (the inverse of :attr:`world_from_eye`)."""
        eye = np.asarray(self.eye)
        f = np.subtract(self.target, eye)
        f /= np.linalg.norm(f)
        r = np.cross(f, self.up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = r, u, -f
        m[:3, 3] = -m[:3, :3] @ eye
        return m

    @property
    def world_from_eye(self) -> np.ndarray:
        """4x4 float64 camera-to-world matrix."""
        v = self.eye_from_world
        m = np.eye(4)
        m[:3, :3] = v[:3, :3].T
        m[:3, 3] = np.asarray(self.eye)
        return m

    @property
    def ndc_from_eye(self) -> np.ndarray:
        """4x4 OpenGL projection (``gluPerspective``); NDC z in [-1, 1] maps near to far."""
        t = self.tan_half_fov_y
        n, f = self.near, self.far
        m = np.zeros((4, 4))
        m[0, 0] = 1.0 / (t * self.aspect)
        m[1, 1] = 1.0 / t
        if math.isinf(f):
            m[2, 2], m[2, 3] = -1.0, -2.0 * n
        else:
            m[2, 2] = -(f + n) / (f - n)
            m[2, 3] = -2.0 * f * n / (f - n)
        m[3, 2] = -1.0
        return m

    @property
    def px_from_ndc(self) -> np.ndarray:
        """3x3 map of homogeneous NDC ``(x, y, 1)`` to pixel coordinates (row 0 at the top)."""
        w, h = self.width, self.height
        return np.array([[w / 2.0, 0.0, w / 2.0], [0.0, -h / 2.0, h / 2.0], [0.0, 0.0, 1.0]])

    # ------------------------------------------------------------------ rays and unprojection
    def pixel_directions_eye(self, dtype=np.float64, *, writeable=True) -> np.ndarray:
        """``(H, W, 3)`` eye-space direction through each pixel centre, scaled to ``z = -1``.

        ``position_eye = direction * depth``; normalise it for a unit ray. The float32 version
        is the float64 one rounded. This is the one place the pixel-ray formula is written:
        ``((x + 0.5 - W/2) s, -(y + 0.5 - H/2) s, -1)`` with ``s = pixel_size``.

        With ``writeable=True`` (default) a fresh array is returned. With ``writeable=False``
        it is a read-only array shared by every camera of the same size and field of view
        (cached: the directions do not depend on where the camera is), for callers that only
        read it.

        Parameters
        ----------
        dtype : numpy dtype
            float64 (default) or float32 (the float64 directions rounded).
        writeable : bool
            Return a fresh array (True) or the shared read-only one (False).

        Returns
        -------
        (H, W, 3) array
            The directions ``(u, v, -1)``.
        """
        dirs = _pixel_directions(self, np.dtype(dtype).str)
        return dirs.copy() if writeable else dirs

    def pixel_rays_world(self) -> tuple[np.ndarray, np.ndarray]:
        """``(origin (3,), unit directions (H, W, 3))`` in world space through pixel centres."""
        d_eye = self.pixel_directions_eye()
        d_eye /= np.linalg.norm(d_eye, axis=-1, keepdims=True)
        d_world = d_eye @ self.world_from_eye[:3, :3].T
        return np.asarray(self.eye, dtype=np.float64), d_world

    def unproject(self, depth) -> np.ndarray:
        """Eye-space positions ``(..., H, W, 3)`` of a depth image ``(..., H, W)``.

        ``inf`` (empty) depth gives NaN positions. The dtype follows ``depth`` (float32 unless
        float64).

        Parameters
        ----------
        depth : (..., H, W) array
            Linear depth ``-z_eye`` (inf: empty), e.g. a stack of layers.

        Returns
        -------
        (..., H, W, 3) array
            The eye-space positions.
        """
        depth = np.asarray(depth)
        if depth.shape[-2:] != self.shape:
            raise ValueError(f"depth must end in shape {self.shape}, got {depth.shape}")
        dtype = np.float64 if depth.dtype == np.float64 else np.float32
        dirs = _pixel_directions(self, np.dtype(dtype).str)  # read-only: only multiplied
        with np.errstate(invalid="ignore"):
            pos = dirs * depth.astype(dtype, copy=False)[..., None]
        pos[~np.isfinite(depth)] = np.nan
        return pos

    def project_eye(self, position_eye) -> np.ndarray:
        """Pixel coordinates ``(..., 2)`` as ``(x, y)`` of eye-space points ``(..., 3)``.

        Parameters
        ----------
        position_eye : (..., 3) array_like
            Eye-space points in front of the eye (``z < 0``).

        Returns
        -------
        (..., 2) float64 array
            ``(x, y)`` in pixels (x right, y down; pixel ``(y, x)`` centred at
            ``(x + 0.5, y + 0.5)``).
        """
        p = np.asarray(position_eye, dtype=np.float64)
        depth = -p[..., 2]
        f = self.focal_px
        x = p[..., 0] / depth * f + self.width / 2.0
        y = -p[..., 1] / depth * f + self.height / 2.0
        return np.stack([x, y], axis=-1)

    # ------------------------------------------------------------------ guard band
    def with_guard_band(self, b: int) -> "Camera":
        """A ``(W + 2b) x (H + 2b)`` camera with an enlarged frustum.

        Its central ``W x H`` pixels are this camera's pixels (same centres, same size, up to
        float rounding of the field of view, ~1e-15 relative); the lecture's "(W+B) x (H+B)"
        counts both sides, so ``B = 2b``.

        Parameters
        ----------
        b : int
            Pixels added on each side (>= 0; 0 returns this camera).

        Returns
        -------
        Camera
            The enlarged camera (its ``guard_band`` grows by ``b``).
        """
        b = check_int(b, "b", minimum=0)
        if b == 0:
            return self
        h_new = self.height + 2 * b
        tan_new = self.tan_half_fov_y * h_new / self.height
        fov_new = math.degrees(2.0 * math.atan(tan_new))
        return replace(
            self,
            width=self.width + 2 * b,
            height=h_new,
            fov_y_deg=fov_new,
            guard_band=self.guard_band + b,
        )

    def downsampled(self, factor: int = 2) -> "Camera":
        """A ``ceil(W / factor) x ceil(H / factor)`` camera whose pixels are ``factor`` times
        larger, on the same view axis (the lecture's half-resolution buffers: ``factor=2``).

        Where a side is not a multiple of ``factor`` the new frame is wider than this one by
        less than one of its pixels, shared equally by both sides (pixel centres of the two
        images map onto each other about the common image centre; see the ``scale`` argument
        of :func:`ssao_ref.joint_bilateral_upsample`). Defined for a camera without a guard
        band; add one to the result with :meth:`with_guard_band`.

        Parameters
        ----------
        factor : int
            The downsampling factor (>= 1; 1 returns this camera).

        Returns
        -------
        Camera
            The low-resolution camera.
        """
        factor = check_int(factor, "factor", minimum=1)
        if self.guard_band:
            raise ValueError(
                f"downsampled needs a camera without a guard band, this one has {self.guard_band}"
            )
        if factor == 1:
            return self
        w, h = -(-self.width // factor), -(-self.height // factor)
        # pixel size factor * s: tan(fov'/2) = h * factor * s / 2
        tan_new = h * factor * self.pixel_size / 2.0
        return replace(self, width=w, height=h, fov_y_deg=math.degrees(2.0 * math.atan(tan_new)))

    @property
    def inner(self) -> tuple[slice, slice]:
        """Index ``(rows, cols)`` of the central region without the guard band."""
        g = self.guard_band
        return (slice(g, self.height - g), slice(g, self.width - g))

    def without_guard_band(self) -> "Camera":
        """The original camera that :meth:`with_guard_band` enlarged."""
        g = self.guard_band
        if g == 0:
            return self
        h_new = self.height - 2 * g
        tan_new = self.tan_half_fov_y * h_new / self.height
        return replace(
            self,
            width=self.width - 2 * g,
            height=h_new,
            fov_y_deg=math.degrees(2.0 * math.atan(tan_new)),
            guard_band=0,
        )

    def resized(self, width: int, height: int) -> "Camera":
        """The same view at another resolution (the vertical field of view is kept).

        Parameters
        ----------
        width, height : int
            The new image size in pixels.

        Returns
        -------
        Camera
            The resized camera.
        """
        return replace(self, width=width, height=height)
