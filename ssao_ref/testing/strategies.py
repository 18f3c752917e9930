"""Hypothesis strategies for cameras, meshes and depth buffers.

Each is an ``@st.composite`` whose keyword arguments accept sub-strategies, so that test suites
of other implementations can narrow them, or plain values (taken as ``st.just`` of them)::

    from ssao_ref.testing import strategies as sst

    @given(sst.cameras(width=st.just(64), height=48))
    def test_my_kernel(camera): ...

The numeric bounds (``unit_vectors(z_min=)``, ``images(lo=, hi=)``) are plain numbers.
"""

from __future__ import annotations

import numpy as np
import trimesh
from hypothesis import strategies as st
from scipy.spatial import Delaunay

from ..scene.camera import Camera

__all__ = ["cameras", "unit_vectors", "planar_triangulations", "triangle_soups", "images", "depth_images"]


def _floats(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _strategy(value):
    """A sub-strategy argument: a strategy as it is, a plain value as ``st.just(value)``."""
    return value if isinstance(value, st.SearchStrategy) else st.just(value)


def _bound(value, name: str) -> float:
    if isinstance(value, st.SearchStrategy) or isinstance(value, bool) or not isinstance(
            value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} is a plain number (a bound), got {value!r}")
    return float(value)


@st.composite
def unit_vectors(draw, *, z_min: float = -1.0):
    """A unit 3-vector with ``z >= z_min``.

    Parameters
    ----------
    z_min : float
        The smallest z component, in ``[-1, 1]`` (-1: the whole sphere, 0: the upper
        hemisphere).

    Returns
    -------
    strategy of numpy.ndarray
        (3,) float64 unit vectors, uniform in ``z`` and azimuth.
    """
    z = draw(_floats(_bound(z_min, 'z_min'), 1.0))
    phi = draw(_floats(0.0, 2 * np.pi))
    r = np.sqrt(max(0.0, 1.0 - z * z))
    return np.array([r * np.cos(phi), r * np.sin(phi), z])


@st.composite
def cameras(
    draw,
    *,
    width=st.integers(4, 48),
    height=st.integers(4, 48),
    fov_y_deg=_floats(20.0, 100.0),
    distance=_floats(0.5, 20.0),
    target=st.tuples(_floats(-2, 2), _floats(-2, 2), _floats(-2, 2)),
):
    """A camera at ``distance`` from ``target``, looking at it from a random direction.

    Parameters
    ----------
    width, height : strategy of int
        The image size in pixels.
    fov_y_deg : strategy of float
        The vertical field of view, degrees.
    distance : strategy of float
        The eye's distance from the target (world units, > 0).
    target : strategy of tuple of 3 floats
        The point looked at (world space).

    Returns
    -------
    strategy of Camera
        The cameras.
    """
    tgt = np.array(draw(_strategy(target)))
    direction = draw(unit_vectors())
    # keep away from the up axis so that the up vector is well defined
    if abs(direction[1]) > 0.98:
        direction = np.array([0.2, np.sign(direction[1]) * 0.98, 0.0])
        direction /= np.linalg.norm(direction)
    eye = tgt + draw(_strategy(distance)) * direction
    d = float(np.linalg.norm(eye - tgt))
    return Camera(
        draw(_strategy(width)),
        draw(_strategy(height)),
        fov_y_deg=draw(_strategy(fov_y_deg)),
        near=d * 1e-3,
        far=d * 1e3,
        eye=tuple(eye),
        target=tuple(tgt),
    )


@st.composite
def planar_triangulations(draw, *, camera=cameras(fov_y_deg=_floats(20.0, 90.0)), points=st.integers(0, 40), tilt_deg=_floats(0.0, 75.0)):
    """``(mesh, camera)``: a triangulated plane through the camera's target that fills its view.

    The plane is tilted by up to ``tilt_deg`` from facing the camera and triangulated (Delaunay)
    from its four corners plus random interior points, some of them placed on the rays through
    pixel centres, so that vertices and edges fall exactly on sample positions: the hard cases
    of a fill rule. Every pixel must be covered exactly once.

    Parameters
    ----------
    camera : strategy of Camera
        The camera (the plane passes through its target).
    points : strategy of int
        The number of random interior points.
    tilt_deg : strategy of float
        The largest tilt from facing the camera, degrees (capped so the plane fills the view).

    Returns
    -------
    strategy of (trimesh.Trimesh, Camera)
        The plane's mesh and the camera.
    """
    cam = draw(_strategy(camera))
    eye_from_world = cam.eye_from_world
    world_from_eye = cam.world_from_eye
    target_eye = (eye_from_world @ np.append(cam.target, 1.0))[:3]
    dist = -target_eye[2]
    # half-angle of the frustum's diagonal: a plane tilted by more than 80 deg minus it would
    # leave the top of the view empty (its rays run parallel to the plane)
    diag = np.arctan(np.hypot(cam.tan_half_fov_y * cam.aspect, cam.tan_half_fov_y))
    tilt = min(np.radians(draw(_strategy(tilt_deg))), np.radians(80.0) - diag)
    tilt = max(tilt, 0.0)
    axis = draw(st.sampled_from(["x", "y"]))
    c, s = np.cos(tilt), np.sin(tilt)
    normal = np.array([0.0, s, c]) if axis == "x" else np.array([s, 0.0, c])
    helper = np.array([0.0, 1.0, 0.0]) if abs(normal[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(helper, normal)
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    # a ray at angle a from the axis meets the plane sin(a) / cos(tilt + a) * dist from its
    # centre: twice that covers the frustum with margin
    half = 2.0 * dist * np.sin(diag) / np.cos(tilt + diag) + dist
    corners = [(-half, -half), (half, -half), (half, half), (-half, half)]
    n_pts = draw(_strategy(points))
    coords = draw(
        st.lists(st.tuples(_floats(-0.9, 0.9), _floats(-0.9, 0.9)), min_size=n_pts, max_size=n_pts)
    )
    pts2 = [(a * half, b * half) for a, b in coords]
    # points on pixel-centre rays (exactly where coverage is sampled)
    n_centre = draw(st.integers(0, 12))
    dirs = cam.pixel_directions_eye()
    centre = target_eye
    for _ in range(n_centre):
        y = draw(st.integers(0, cam.height - 1))
        x = draw(st.integers(0, cam.width - 1))
        d = dirs[y, x]
        denom = normal @ d
        if abs(denom) < 1e-6:
            continue
        t = (normal @ centre) / denom
        p = d * t - centre
        pts2.append((float(p @ u), float(p @ v)))
    pts2 = np.unique(np.array(corners + pts2, dtype=np.float64), axis=0)
    tri = Delaunay(pts2).simplices
    vertices_eye = centre + pts2[:, :1] * u + pts2[:, 1:] * v
    vertices_world = vertices_eye @ world_from_eye[:3, :3].T + world_from_eye[:3, 3]
    return trimesh.Trimesh(vertices_world, tri, process=False), cam


@st.composite
def triangle_soups(draw, *, count=st.integers(1, 60), extent=_floats(0.5, 4.0), seed=st.integers(0, 2**32 - 1)):
    """A mesh of random (possibly intersecting) triangles inside a cube of half-size ``extent``.

    Parameters
    ----------
    count : strategy of int
        The number of triangles.
    extent : strategy of float
        The cube's half-size (world units).
    seed : strategy of int
        The seed of the vertices' random positions.

    Returns
    -------
    strategy of trimesh.Trimesh
        The meshes.
    """
    n = draw(_strategy(count))
    rng = np.random.default_rng(draw(_strategy(seed)))
    e = draw(_strategy(extent))
    centres = rng.uniform(-e, e, size=(n, 1, 3))
    size = rng.uniform(0.05, 1.0, size=(n, 1, 1)) * e
    vertices = (centres + size * rng.normal(size=(n, 3, 3))).reshape(-1, 3)
    faces = np.arange(3 * n).reshape(n, 3)
    return trimesh.Trimesh(vertices, faces, process=False)


@st.composite
def images(draw, *, height=st.integers(1, 24), width=st.integers(1, 24), dtype=st.sampled_from([np.float32, np.float64]), lo=0.0, hi=1.0):
    """A random ``(H, W)`` image with values in ``[lo, hi]`` (occlusion-like by default).

    Parameters
    ----------
    height, width : strategy of int
        The image size in pixels.
    dtype : strategy of numpy dtype
        The image's dtype.
    lo, hi : float
        The range of the values.

    Returns
    -------
    strategy of numpy.ndarray
        Noise, constant or stepped images.
    """
    h, w = draw(_strategy(height)), draw(_strategy(width))
    lo, hi = _bound(lo, "lo"), _bound(hi, "hi")
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["noise", "constant", "steps"]))
    if kind == "noise":
        a = rng.uniform(lo, hi, size=(h, w))
    elif kind == "constant":
        a = np.full((h, w), rng.uniform(lo, hi))
    else:
        a = np.where(rng.uniform(size=(h, 1)) < 0.5, lo, hi) * np.ones((1, w))
    return a.astype(draw(_strategy(dtype)))


@st.composite
def depth_images(draw, *, height=st.integers(2, 24), width=st.integers(2, 24), empty_fraction=_floats(0.0, 0.3)):
    """A positive linear depth image ``(H, W)`` float32 of a few fronto-parallel slabs, some
    pixels empty (``inf``): depth edges of every size next to each other.

    Parameters
    ----------
    height, width : strategy of int
        The image size in pixels.
    empty_fraction : strategy of float
        The expected fraction of empty pixels, in ``[0, 1]``.

    Returns
    -------
    strategy of numpy.ndarray
        The depth images.
    """
    h, w = draw(_strategy(height)), draw(_strategy(width))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    levels = rng.uniform(0.5, 20.0, size=draw(st.integers(1, 4)))
    labels = rng.integers(0, len(levels), size=(max(1, h // 4), max(1, w // 4)))
    labels = np.kron(labels, np.ones((4, 4), int))[:h, :w]
    labels = np.pad(labels, ((0, h - labels.shape[0]), (0, w - labels.shape[1])), mode="edge")
    depth = levels[labels]
    depth[rng.uniform(size=(h, w)) < draw(_strategy(empty_fraction))] = np.inf
    return depth.astype(np.float32)
