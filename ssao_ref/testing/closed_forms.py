"""Analytic scenes with closed-form ambient occlusion and bent normals.

Each builder returns a :class:`ClosedForm`: a world-space mesh, a camera that sees the point
of interest at the centre pixel, and the exact answers for that point. The estimand is the
reference's ``weighting="cosine"``, ``radius=inf``, ``falloff="none"``, ``target="mesh"``:

- occlusion ``O = (1/pi) * integral over occluded w of (n . w) dw`` (visibility ``1 - O``);
- bent normal ``b = normalize(integral over unoccluded w of w (n . w) dw)``.

Every scene puts its point at the world origin with normal ``n = +y``; the occluder, where
there is one, lies on the ``+x`` side.

These are the *mesh's* answers, for the cosine weighting and an unlimited radius. The
ray-traced reference meets them on every scene. A screen-space kernel meets them only at its
own limit and only where its horizon model is the mesh's and the occluder is on screen
within its radius: the scenes' default cameras (65 x 65, 40 degrees) leave most of the step,
the groove and the sphere outside the image, so run a kernel on a wide view at many samples
and a large radius, as ``tests/test_gtao.py`` does for GTAO (the step at
``step_scene(1, 1, shape=(257, 257), fov_y_deg=150)``, radius 100, 64 slices x 256 steps,
against a derived tolerance; the groove with pixel-centre reads). A uniform-weighted method
(HBAO) has no closed form here; hold it to the reference or to :func:`ssao_ref.hbao_limit`.

Scenes and their closed forms
-----------------------------
- :func:`plane_scene`: an open plane seen ``angle_deg`` off its normal: ``O = 0``, ``b = n``.
- :func:`step_scene`: a long step (a box of height ``H`` whose wall is the plane ``x = d``) on
  a floor, seen from above: visibility ``1/2 + d / (2 sqrt(d^2 + H^2))``.
- :func:`groove_scene`: a V-groove of opening angle ``alpha``, the point on one face:
  visibility ``(1 - cos alpha) / 2``.
- :func:`sphere_scene`: a sphere of radius ``r`` resting on the floor, the point at distance
  ``d`` from the contact point: ``O = r^3 / D^3``, ``D = sqrt(d^2 + r^2)``.

Profile integrals (the step and the groove)
-------------------------------------------
For geometry that does not change along ``z``, write a direction as
``w = (cos(beta) sin(phi), cos(beta) cos(phi), sin(beta))``: ``phi`` the angle from ``n`` in
the ``xy`` plane (towards ``+x``), ``beta`` the angle out of it, ``dw = cos(beta) dbeta dphi``
and ``n . w = cos(beta) cos(phi)``. Whether ``w`` is occluded depends on ``phi`` only, so for
an unoccluded range ``phi0 <= phi <= phi1`` the ``beta`` integrals factor out
(``integral of cos^2 = pi/2``, ``integral of cos^3 = 4/3``):

- visibility ``V = (sin(phi1) - sin(phi0)) / 2`` (the form factor of a strip [1]_);
- ``integral of w (n . w) dw = (4/3) (Bx, By, 0)`` with
  ``Bx = (sin^2(phi1) - sin^2(phi0)) / 2`` and
  ``By = (phi1 - phi0) / 2 + (sin(2 phi1) - sin(2 phi0)) / 4``.

The step leaves ``phi`` in ``[-pi/2, atan(d / H)]`` open (the wall's top edge is seen at
``atan(d / H)`` from the normal); the groove, the point on face A with face B leaving the
crease at ``alpha`` from face A, leaves ``[-pi/2, alpha - pi/2]`` open at every point of face A
(a direction towards face B's side crosses the plane of an infinite face B somewhere).

The sphere
----------
Seen from the point, the sphere fills a cone of half-angle ``theta_s``, ``sin(theta_s) = r/D``,
around ``c = (d, r, 0) / D``; ``c . n = r / D``. A sphere above the tangent plane has form
factor ``sin^2(theta_s) (c . n) = r^3 / D^3`` [1]_. With the cone's second moment
``integral over the cone of w w^T dw = a c c^T + b (I - c c^T)``,
``a = 2 pi (1 - cos^3(theta_s)) / 3``, ``b = pi (2 - 3 cos(theta_s) + cos^3(theta_s)) / 3``,
the unoccluded moment is ``(2 pi / 3) n - a (c . n) c - b (n - (c . n) c)``.

Error bounds of the meshes
--------------------------
``occlusion_bound`` bounds ``|O_mesh - O|`` for the finite, tessellated mesh, and
``bent_normal_bound_deg`` the angle between the mesh's bent normal and ``b``: if the mesh's
occluded set differs from the ideal one on a set of cosine measure ``m`` (``(1/pi) integral of
n . w``), the unoccluded moment changes by a vector of length at most ``pi m``, which turns a
moment of length ``|B|`` by at most ``asin(pi m / |B|)``.

- Step: only the wall occludes (the box's other faces hide behind it), and the finite wall
  ``|z| <= L`` misses only directions with ``|w_z| >= c = L / sqrt(L^2 + d^2 + H^2)`` on the
  wall's side (``w_x > 0``): by Malley's projection onto the tangent disk [2]_, cosine measure at most
  ``(acos(c) - c sqrt(1 - c^2)) / pi``.
- Groove: face B is a rectangle reaching ``L`` from the crease. A ray from the point towards
  face B's side misses it only if it crosses face B's plane farther than ``L - s`` away (``s``
  the distance to the crease), so at an angle ``<= beta = asin(h / (L - s))`` to that plane,
  ``h = s sin(alpha)`` the distance to it; the half band ``-sin(beta) <= w . n_B < 0`` has
  solid angle ``2 pi sin(beta)`` (Archimedes), hence cosine measure at most ``2 sin(beta)``.
- Sphere: the icosphere's vertices lie on the sphere and it is convex, so it contains the
  ball of its inradius ``r_in`` (the smallest distance from the centre to a face plane, computed
  from the mesh) and lies inside the ball of radius ``r``, both centred at the sphere's centre.
  Occlusion is monotone in the occluder, so ``r_in^2 r / D^3 <= O_mesh <= r^3 / D^3`` (the same
  form factor with the smaller radius): ``occlusion_bound = (r^2 - r_in^2) r / D^3``.
- Plane: nothing occludes, the bounds are 0.

A ray tracer starts its rays a little off the point (the reference: a few hundred float32 ulps
of the scene's size, :func:`ssao_ref.reference.origins.max_offset`); ``occlusion_slope`` and
``bent_normal_slope_deg`` bound how fast the answer moves with the point (first order), so
:meth:`ClosedForm.occlusion_tolerance` covers such a shift.

Examples
--------
>>> from ssao_ref.testing.closed_forms import step_scene, step_visibility
>>> s = step_scene(distance=1.0, height=1.0)
>>> round(s.visibility, 6) == round(step_visibility(1.0, 1.0), 6)
True
>>> round(step_visibility(1.0, 1.0), 6)  # 1/2 + 1 / (2 sqrt 2)
0.853553
>>> s.pixel
(32, 32)

References
----------
.. [1] J. R. Howell, M. P. Menguc, R. Siegel. Thermal Radiation Heat Transfer, 6th ed., 2015,
   appendix C (configuration factors: differential area to a parallel strip, to a sphere).
.. [2] T. Malley. A shading method for computer generated images. MSc thesis, University of
   Utah, 1988 (cosine-weighted directions by projection onto the tangent disk).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from .._validation import check_int, check_real
from ..raster.gbuffer import GBuffer
from ..raster.rasterizer import rasterize
from ..scene.camera import Camera

__all__ = [
    "ClosedForm",
    "plane_scene",
    "step_scene",
    "groove_scene",
    "sphere_scene",
    "step_visibility",
    "step_bent_normal",
    "groove_visibility",
    "groove_bent_normal",
    "sphere_occlusion",
    "sphere_bent_normal",
    "closed_form_scenes",
]

_N = np.array([0.0, 1.0, 0.0])  # the point's normal in every scene
_UP = (0.0, 0.0, -1.0)  # camera up hint: perpendicular to every view direction used (z = 0)


@dataclass(frozen=True)
class ClosedForm:
    """An analytic scene and its exact answers at one point.

    Parameters
    ----------
    name : str
        A short label, e.g. ``"step(d=1, H=1)"``.
    mesh : trimesh.Trimesh
        The world-space geometry (faces wound counter-clockwise seen from outside).
    camera : Camera
        A camera aimed at ``point``; odd image sides, so ``point`` is on the centre pixel's ray.
    point : (3,) float64
        The world-space point (the origin).
    normal : (3,) float64
        Its unit normal, ``+y``.
    towards : (3,) float64
        Unit direction from ``point`` to the camera (free space: pass it to
        :func:`ssao_ref.reference_ao_at` as ``towards``).
    occlusion : float
        Cosine-weighted occlusion of the ideal (infinite, smooth) geometry, ``radius=inf``.
    occlusion_bound : float
        ``|O_mesh - occlusion| <= occlusion_bound`` for ``mesh`` at ``point`` (module
        docstring).
    occlusion_slope : float
        How fast that error can grow when the point moves (per unit length, first order): a
        ray tracer that starts its rays ``delta`` off the point is within
        :meth:`occlusion_tolerance` ``(delta)``.
    bent_normal : (3,) float64
        Unit world-space bent normal of the ideal geometry.
    bent_normal_bound_deg : float
        The angle between the mesh's bent normal at ``point`` and ``bent_normal`` is at most
        this (degrees).
    bent_normal_slope_deg : float
        Degrees per unit length by which that angle can grow when the point moves.
    """

    name: str
    mesh: trimesh.Trimesh
    camera: Camera
    point: np.ndarray
    normal: np.ndarray
    towards: np.ndarray
    occlusion: float
    occlusion_bound: float
    occlusion_slope: float
    bent_normal: np.ndarray
    bent_normal_bound_deg: float
    bent_normal_slope_deg: float

    def occlusion_tolerance(self, shift: float = 0.0) -> float:
        """``occlusion_bound + occlusion_slope * shift``: the mesh's occlusion from a point at
        most ``shift`` (small against the scene) off ``point`` is within this of
        ``occlusion``.

        Parameters
        ----------
        shift : float
            How far the evaluated point may lie off ``point`` (world units, >= 0).

        Returns
        -------
        float
            The occlusion tolerance.
        """
        return self.occlusion_bound + self.occlusion_slope * shift

    def bent_normal_tolerance_deg(self, shift: float = 0.0) -> float:
        """``bent_normal_bound_deg + bent_normal_slope_deg * shift``, in degrees.

        Parameters
        ----------
        shift : float
            How far the evaluated point may lie off ``point`` (world units, >= 0).

        Returns
        -------
        float
            The bent normal's angular tolerance in degrees.
        """
        return self.bent_normal_bound_deg + self.bent_normal_slope_deg * shift

    @property
    def visibility(self) -> float:
        """``1 - occlusion``."""
        return 1.0 - self.occlusion

    @property
    def pixel(self) -> tuple[int, int]:
        """``(y, x)`` of the centre pixel, whose ray passes through ``point``."""
        h, w = self.camera.shape
        return (h // 2, w // 2)

    @property
    def normal_eye(self) -> np.ndarray:
        """``normal`` in the camera's eye space, (3,) float64."""
        return self.camera.eye_from_world[:3, :3] @ self.normal

    @property
    def bent_normal_eye(self) -> np.ndarray:
        """``bent_normal`` in the camera's eye space, (3,) float64."""
        return self.camera.eye_from_world[:3, :3] @ self.bent_normal

    @property
    def point_eye(self) -> np.ndarray:
        """``point`` in the camera's eye space, (3,) float64."""
        m = self.camera.eye_from_world
        return m[:3, :3] @ self.point + m[:3, 3]

    def gbuffer(self, layers: int = 1) -> GBuffer:
        """The scene rasterized by :func:`ssao_ref.rasterize` with its camera.

        Parameters
        ----------
        layers : int
            Depth-peeled layers (>= 1).

        Returns
        -------
        GBuffer
            The G-buffer (float32).
        """
        return rasterize(self.mesh, self.camera, layers=layers)


# ------------------------------------------------------------------------------ closed forms
def _profile(phi0: float, phi1: float):
    """``(V, (Bx, By))`` of the open range ``[phi0, phi1]`` (module docstring), the moment
    without its factor 4/3."""
    v = 0.5 * (math.sin(phi1) - math.sin(phi0))
    bx = 0.5 * (math.sin(phi1) ** 2 - math.sin(phi0) ** 2)
    by = 0.5 * (phi1 - phi0) + 0.25 * (math.sin(2 * phi1) - math.sin(2 * phi0))
    return v, np.array([bx, by, 0.0])


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def step_visibility(distance: float, height: float) -> float:
    """Cosine-weighted visibility of a floor point at ``distance`` from a long step of
    ``height``: ``1/2 + d / (2 sqrt(d^2 + H^2))``.

    Parameters
    ----------
    distance, height : float
        ``d > 0`` and ``H > 0`` (world units).

    Returns
    -------
    float
        The visibility, in ``(1/2, 1)``.

    Examples
    --------
    >>> round(step_visibility(1.0, 1e-9), 6)  # no step: open
    1.0
    """
    d = check_real(distance, "distance", positive=True)
    h = check_real(height, "height", positive=True)
    return 0.5 + d / (2.0 * math.hypot(d, h))


def step_bent_normal(distance: float, height: float) -> np.ndarray:
    """Bent normal of a floor point (normal ``+y``) at ``distance`` from a long step of
    ``height`` whose wall is the plane ``x = d``.

    Parameters
    ----------
    distance, height : float
        ``d > 0`` and ``H > 0``.

    Returns
    -------
    (3,) float64
        ``normalize(Bx, By, 0)`` with the profile integrals over ``[-pi/2, atan(d/H)]``
        (module docstring); it leans away from the step (``Bx < 0``).

    Examples
    --------
    >>> b = step_bent_normal(1.0, 1.0)
    >>> bool(b[0] < 0 and abs(np.linalg.norm(b) - 1) < 1e-12)
    True
    """
    d = check_real(distance, "distance", positive=True)
    h = check_real(height, "height", positive=True)
    return _unit(_profile(-0.5 * math.pi, math.atan2(d, h))[1])


def _check_alpha(alpha_deg) -> float:
    a = check_real(alpha_deg, "alpha_deg", positive=True)
    if not a <= 180.0:
        raise ValueError(f"alpha_deg must be in (0, 180], got {a}")
    return a


def groove_visibility(alpha_deg: float) -> float:
    """Cosine-weighted visibility of a point on one face of a V-groove of opening angle
    ``alpha``, with that face's normal: ``(1 - cos alpha) / 2``.

    Parameters
    ----------
    alpha_deg : float
        Opening angle between the faces, in (0, 180] degrees (180: a plane).

    Returns
    -------
    float
        The visibility, in ``(0, 1]``.

    Examples
    --------
    >>> round(groove_visibility(90.0), 12)  # a floor meeting a wall
    0.5
    """
    a = math.radians(_check_alpha(alpha_deg))
    return 0.5 * (1.0 - math.cos(a))


def groove_bent_normal(alpha_deg: float) -> np.ndarray:
    """Bent normal of a point on face A (normal ``+y``, the face along ``-x`` from the crease)
    of a V-groove whose face B leaves the crease along ``(-cos alpha, sin alpha, 0)``.

    Parameters
    ----------
    alpha_deg : float
        Opening angle, in (0, 180] degrees.

    Returns
    -------
    (3,) float64
        ``normalize(Bx, By, 0)`` over ``[-pi/2, alpha - pi/2]`` (module docstring).

    Examples
    --------
    >>> np.round(groove_bent_normal(180.0), 12)  # a plane: the normal
    array([0., 1., 0.])
    """
    a = math.radians(_check_alpha(alpha_deg))
    return _unit(_profile(-0.5 * math.pi, a - 0.5 * math.pi)[1])


def _sphere_check(radius, distance):
    r = check_real(radius, "radius", positive=True)
    d = check_real(distance, "distance", positive=True)
    return r, d


def sphere_occlusion(radius: float, distance: float) -> float:
    """Cosine-weighted occlusion of a floor point by a sphere resting on the floor, the point
    at ``distance`` from the contact point: ``r^3 / D^3``, ``D = sqrt(d^2 + r^2)``.

    Parameters
    ----------
    radius, distance : float
        ``r > 0`` and ``d > 0``.

    Returns
    -------
    float
        The occlusion, in ``(0, 1)``.

    Examples
    --------
    >>> round(sphere_occlusion(1.0, 1.0), 6)  # 2^(-3/2)
    0.353553
    """
    r, d = _sphere_check(radius, distance)
    return (r / math.hypot(d, r)) ** 3


def _sphere_moment(q, r_ball: float) -> np.ndarray:
    """Unoccluded moment ``integral of w (n . w) dw`` beside a ball of radius ``r_ball`` whose
    centre is at ``q`` (3,) from the point, the ball above the tangent plane."""
    q = np.asarray(q, dtype=np.float64)
    big_d = float(np.linalg.norm(q))
    c = q / big_d
    cn = float(c @ _N)
    cos_s = math.sqrt(max(0.0, 1.0 - (r_ball / big_d) ** 2))
    a = 2.0 * math.pi * (1.0 - cos_s**3) / 3.0
    b = math.pi * (2.0 - 3.0 * cos_s + cos_s**3) / 3.0
    return (2.0 * math.pi / 3.0) * _N - a * cn * c - b * (_N - cn * c)


def sphere_bent_normal(radius: float, distance: float) -> np.ndarray:
    """Bent normal of a floor point (normal ``+y``) beside a sphere of ``radius`` resting on
    the floor at ``(distance, 0, 0)``.

    Parameters
    ----------
    radius, distance : float
        ``r > 0`` and ``d > 0``.

    Returns
    -------
    (3,) float64
        The normalized moment of the module docstring; it leans away from the sphere.

    Examples
    --------
    >>> bool(sphere_bent_normal(1.0, 1.0)[0] < 0)
    True
    """
    r, d = _sphere_check(radius, distance)
    return _unit(_sphere_moment([d, r, 0.0], r))


# ------------------------------------------------------------------------------ meshes
def _quad(corners, normal) -> trimesh.Trimesh:
    """Two triangles over the 4 corners (in order around the quad), wound so that their
    winding normal is ``normal``'s side."""
    p = np.asarray(corners, dtype=np.float64)
    if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), normal) < 0:
        p = p[::-1].copy()
    return trimesh.Trimesh(p, [[0, 1, 2], [0, 2, 3]], process=False)


def _floor(x0, x1, z0, z1) -> trimesh.Trimesh:
    return _quad([[x0, 0, z0], [x1, 0, z0], [x1, 0, z1], [x0, 0, z1]], _N)


def _check_view(shape, view_distance, fov_y_deg):
    try:
        h, w = shape
    except (TypeError, ValueError):
        raise ValueError(f"shape must be (height, width), got {shape!r}") from None
    h = check_int(h, "shape[0]", minimum=1)
    w = check_int(w, "shape[1]", minimum=1)
    if h % 2 == 0 or w % 2 == 0:
        raise ValueError(f"shape must have odd sides (the point on the centre pixel), got {shape!r}")
    dist = check_real(view_distance, "view_distance", positive=True)
    fov = check_real(fov_y_deg, "fov_y_deg", positive=True)
    return h, w, dist, fov


def _camera(direction, shape, view_distance, fov_y_deg, far) -> tuple[Camera, np.ndarray]:
    h, w, dist, fov = _check_view(shape, view_distance, fov_y_deg)
    towards = _unit(np.asarray(direction, dtype=np.float64))
    eye = towards * dist
    cam = Camera(w, h, fov_y_deg=fov, near=min(0.01, 0.1 * dist), far=far,
                 eye=tuple(eye), target=(0.0, 0.0, 0.0), up=_UP)
    return cam, towards


def _angle_bound_deg(moment_change: float, moment: np.ndarray) -> float:
    """Largest angle between ``moment`` and ``moment + e``, ``|e| <= moment_change``."""
    ratio = moment_change / float(np.linalg.norm(moment))
    return 180.0 if ratio >= 1.0 else math.degrees(math.asin(ratio))


#: Relative step of the central differences that give the bent normal's slope; their O(h^2)
#: truncation is ~1e-10 relative, far below what the slope is used for (shifts of ~1e-5).
_DIFF_STEP = 1e-5


def _slope_deg(bent, x0: np.ndarray, scale: float) -> float:
    """Frobenius norm of the Jacobian of the unit vector ``bent(x)`` at ``x0`` (an upper bound
    of its spectral norm: radians per unit of ``x``), in degrees, by central differences."""
    h = _DIFF_STEP * scale
    cols = []
    for k in range(len(x0)):
        e = np.zeros(len(x0))
        e[k] = h
        cols.append((bent(x0 + e) - bent(x0 - e)) / (2 * h))
    return math.degrees(float(np.linalg.norm(np.array(cols))))


def _make(name, mesh, cam, towards, occlusion, occ_bound, occ_slope, moment, bent_bound_deg,
          bent_slope_deg):
    return ClosedForm(
        name=name, mesh=mesh, camera=cam, point=np.zeros(3), normal=_N.copy(), towards=towards,
        occlusion=float(occlusion), occlusion_bound=float(occ_bound),
        occlusion_slope=float(occ_slope), bent_normal=_unit(moment),
        bent_normal_bound_deg=float(bent_bound_deg), bent_normal_slope_deg=float(bent_slope_deg),
    )


def plane_scene(angle_deg: float = 0.0, *, shape=(65, 65), view_distance: float = 4.0,
                fov_y_deg: float = 40.0, size: float = 100.0) -> ClosedForm:
    """An open plane ``y = 0`` seen from ``angle_deg`` off its normal.

    Parameters
    ----------
    angle_deg : float
        Angle between the view direction and the normal, in [0, 90) degrees.
    shape : (int, int)
        Image ``(height, width)``, odd sides.
    view_distance : float
        Distance from the camera to the point, > 0.
    fov_y_deg : float
        Vertical field of view in degrees.
    size : float
        Half side of the square plane.

    Returns
    -------
    ClosedForm
        ``occlusion = 0``, ``bent_normal = n``, bounds and slopes 0.

    Examples
    --------
    >>> s = plane_scene(35.0)
    >>> s.occlusion, s.bent_normal.tolist()
    (0.0, [0.0, 1.0, 0.0])
    """
    a = check_real(angle_deg, "angle_deg", nonnegative=True)
    if not a < 90.0:
        raise ValueError(f"angle_deg must be in [0, 90), got {a}")
    half = check_real(size, "size", positive=True)
    t = math.radians(a)
    cam, towards = _camera([math.sin(t), math.cos(t), 0.0], shape, view_distance, fov_y_deg,
                           far=4.0 * half)
    mesh = _floor(-half, half, -half, half)
    return _make(f"plane({a:g} deg)", mesh, cam, towards, 0.0, 0.0, 0.0,
                 (2 * math.pi / 3) * _N, 0.0, 0.0)


def step_scene(distance: float = 1.0, height: float = 1.0, *, length: float | None = None,
               shape=(65, 65), view_distance: float = 4.0, fov_y_deg: float = 40.0
               ) -> ClosedForm:
    """A floor point at ``distance`` from a long step of ``height``, seen from above.

    Parameters
    ----------
    distance, height : float
        ``d > 0``: the step's wall is the plane ``x = d``; ``H > 0`` its height.
    length : float, optional
        Half length ``L`` of the step along ``z`` (default ``20 sqrt(d^2 + H^2)``); the
        truncation enters ``occlusion_bound``.
    shape, view_distance, fov_y_deg
        The camera (:func:`plane_scene`); it looks straight down at the point.

    Returns
    -------
    ClosedForm
        ``occlusion = 1 - step_visibility(d, H)``, ``bent_normal = step_bent_normal(d, H)``;
        ``occlusion_slope = H / (2 D^2)``, the gradient's norm of ``O`` when the point moves
        (``d -> d - dx``, ``H -> H - dy``).

    Examples
    --------
    >>> s = step_scene(1.0, 2.0)
    >>> bool(s.occlusion_bound < 1e-4)
    True
    """
    d = check_real(distance, "distance", positive=True)
    h = check_real(height, "height", positive=True)
    big_d = math.hypot(d, h)
    lz = 20.0 * big_d if length is None else check_real(length, "length", positive=True)
    cam, towards = _camera([0.0, 1.0, 0.0], shape, view_distance, fov_y_deg,
                           far=4.0 * (lz + view_distance))
    depth = max(d, h)
    box = trimesh.creation.box(extents=[depth, h, 2 * lz])
    box.apply_translation([d + 0.5 * depth, 0.5 * h, 0.0])
    mesh = trimesh.util.concatenate([_floor(-lz, d, -lz, lz), box])
    c = lz / math.sqrt(lz * lz + big_d * big_d)
    occ_bound = (math.acos(c) - c * math.sqrt(1.0 - c * c)) / math.pi
    v, moment = _profile(-0.5 * math.pi, math.atan2(d, h))
    moment = moment * (4.0 / 3.0)

    def bent(x):  # the point moved by (x[0], x[1]) in the xy plane
        return _unit(_profile(-0.5 * math.pi, math.atan2(d - x[0], h - x[1]))[1])

    return _make(f"step(d={d:g}, H={h:g})", mesh, cam, towards, 1.0 - v, occ_bound,
                 h / (2.0 * big_d**2), moment, _angle_bound_deg(math.pi * occ_bound, moment),
                 _slope_deg(bent, np.zeros(2), big_d))


def groove_scene(alpha_deg: float = 90.0, *, distance: float | None = None, size: float = 4.0,
                 shape=(65, 65), view_distance: float | None = None, fov_y_deg: float = 40.0
                 ) -> ClosedForm:
    """A point on face A of a V-groove of opening angle ``alpha``, ``distance`` from the crease.

    The point is the origin and the crease the line ``x = s, y = 0`` (``s = distance``). Face A
    is the floor ``s - L <= x <= s``, ``|z| <= L``; face B leaves the crease along
    ``(-cos alpha, sin alpha, 0)`` for ``L``, over ``|z| <= L``.

    Parameters
    ----------
    alpha_deg : float
        Opening angle, in (0, 180) degrees.
    distance : float, optional
        ``s >= 0``, distance from the point to the crease, ``< size / 2``; default
        ``1e-4 L`` (at the crease, but the centre pixel on face A). With ``s = 0`` the point
        is on the crease: pass ``towards`` to :func:`ssao_ref.reference_ao_at`; the centre
        pixel then lies on the crease and may be rasterized on either face.
    size : float
        ``L``, the side of the faces.
    shape, fov_y_deg
        The camera (:func:`plane_scene`); it looks along the groove's bisector.
    view_distance : float, optional
        Distance of the camera from the point, default ``L / 2``.

    Returns
    -------
    ClosedForm
        ``occlusion = 1 - groove_visibility(alpha)``, ``bent_normal = groove_bent_normal(alpha)``
        (the same at every point of face A of an infinite groove); the bounds are the
        truncation of face B (module docstring), ``occlusion_slope`` their growth when the
        point moves.

    Examples
    --------
    >>> s = groove_scene(60.0)
    >>> round(s.occlusion, 6)  # (1 + cos 60) / 2
    0.75
    """
    a_deg = _check_alpha(alpha_deg)
    if a_deg == 180.0:
        raise ValueError("alpha_deg must be < 180 for a groove (use plane_scene for 180)")
    big_l = check_real(size, "size", positive=True)
    s = 1e-4 * big_l if distance is None else check_real(distance, "distance", nonnegative=True)
    if not s < 0.5 * big_l:
        raise ValueError(f"distance must be < size / 2 = {0.5 * big_l}, got {s}")
    dist = 0.5 * big_l if view_distance is None else view_distance
    a = math.radians(a_deg)
    crease = np.array([s, 0.0, 0.0])
    along_b = np.array([-math.cos(a), math.sin(a), 0.0])
    n_b = np.array([-math.sin(a), -math.cos(a), 0.0])  # face B's normal into the groove
    zs = np.array([0.0, 0.0, big_l])
    face_a = _floor(s - big_l, s, -big_l, big_l)
    face_b = _quad([crease - zs, crease + big_l * along_b - zs, crease + big_l * along_b + zs,
                    crease + zs], n_b)
    bisector = np.array([-math.cos(0.5 * a), math.sin(0.5 * a), 0.0])
    cam, towards = _camera(bisector, shape, dist, fov_y_deg, far=8.0 * big_l)
    h_plane = s * math.sin(a)  # distance from the point to face B's plane
    reach = big_l - s  # face B covers its plane within this distance of the point
    occ_bound = min(1.0, 2.0 * h_plane / reach)
    # d/dδ of 2 (h + δ) / (reach - δ) at δ = 0: a move δ changes h and reach by at most δ
    occ_slope = 2.0 / reach + 2.0 * h_plane / reach**2
    v, moment = _profile(-0.5 * math.pi, a - 0.5 * math.pi)
    moment = moment * (4.0 / 3.0)
    # the ideal bent normal does not depend on the point; its bound grows as asin(pi m / |B|)
    bent_slope = math.degrees(math.pi * occ_slope / float(np.linalg.norm(moment)))
    return _make(f"groove({a_deg:g} deg, s={s:g})", trimesh.util.concatenate([face_a, face_b]),
                 cam, towards, 1.0 - v, occ_bound, occ_slope, moment,
                 _angle_bound_deg(math.pi * occ_bound, moment), bent_slope)


def sphere_scene(radius: float = 1.0, distance: float = 1.0, *, subdivisions: int = 5,
                 shape=(65, 65), view_distance: float = 4.0, fov_y_deg: float = 40.0,
                 view_angle_deg: float = 30.0) -> ClosedForm:
    """A floor point at ``distance`` from the contact point of a sphere resting on the floor.

    Parameters
    ----------
    radius, distance : float
        ``r > 0``, ``d > 0``: the sphere's centre is ``(d, r, 0)``.
    subdivisions : int
        Of the icosphere (``trimesh.creation.icosphere``, ``20 * 4^k`` faces), 1 to 6.
    shape, view_distance, fov_y_deg
        The camera (:func:`plane_scene`).
    view_angle_deg : float
        The camera looks at the point from this angle off the normal, on the side away from
        the sphere, in [0, 90).

    Returns
    -------
    ClosedForm
        ``occlusion = sphere_occlusion(r, d)``, ``bent_normal = sphere_bent_normal(r, d)``;
        ``occlusion_bound`` from the mesh's inradius (module docstring); ``occlusion_slope``
        the norm of the gradient of ``r^2 q_y / |q|^3`` in the centre's offset ``q``.

    Examples
    --------
    >>> s = sphere_scene(1.0, 1.0)
    >>> round(s.occlusion, 6), bool(s.occlusion_bound < 1e-3)
    (0.353553, True)
    """
    r, d = _sphere_check(radius, distance)
    sub = check_int(subdivisions, "subdivisions", minimum=1, maximum=6)
    va = check_real(view_angle_deg, "view_angle_deg", nonnegative=True)
    if not va < 90.0:
        raise ValueError(f"view_angle_deg must be in [0, 90), got {va}")
    ball = trimesh.creation.icosphere(subdivisions=sub, radius=r)
    # inradius: the smallest distance from the centre to a face plane (the mesh is centred)
    tri = ball.vertices[ball.faces]
    fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    fn /= np.linalg.norm(fn, axis=1)[:, None]
    r_in = float(np.min(np.abs(np.einsum("ij,ij->i", fn, tri[:, 0]))))
    ball.apply_translation([d, r, 0.0])
    big_d = math.hypot(d, r)
    half = 10.0 * (big_d + r)
    t = math.radians(va)
    cam, towards = _camera([-math.sin(t), math.cos(t), 0.0], shape, view_distance, fov_y_deg,
                           far=4.0 * half)
    mesh = trimesh.util.concatenate([_floor(-half, half, -half, half), ball])
    occ_bound = (r * r - r_in * r_in) * r / big_d**3
    q0 = np.array([d, r, 0.0])
    grad = r * r * (_N / big_d**3 - 3.0 * r * q0 / big_d**5)  # of r^2 q_y / |q|^3 at q0
    moment = _sphere_moment(q0, r)
    return _make(f"sphere(r={r:g}, d={d:g})", mesh, cam, towards, sphere_occlusion(r, d),
                 occ_bound, float(np.linalg.norm(grad)), moment,
                 _angle_bound_deg(math.pi * occ_bound, moment),
                 _slope_deg(lambda x: _unit(_sphere_moment(q0 - x, r)), np.zeros(3), big_d))


def closed_form_scenes(shape=(65, 65)) -> list[ClosedForm]:
    """The standard set: planes at 0, 35, 70 degrees, steps, grooves, spheres.

    Parameters
    ----------
    shape : (int, int)
        Image ``(height, width)`` of every camera, odd sides.

    Returns
    -------
    list of ClosedForm
        ``plane_scene`` at 0, 35, 70 degrees; ``step_scene`` with ``(d, H)`` = (1, 1), (0.5, 2);
        ``groove_scene`` at 60, 90, 120 degrees; ``sphere_scene`` with ``(r, d)`` = (1, 1),
        (1, 2).

    Examples
    --------
    >>> len(closed_form_scenes())
    10
    """
    return [
        *(plane_scene(a, shape=shape) for a in (0.0, 35.0, 70.0)),
        step_scene(1.0, 1.0, shape=shape),
        step_scene(0.5, 2.0, shape=shape),
        *(groove_scene(a, shape=shape) for a in (60.0, 90.0, 120.0)),
        sphere_scene(1.0, 1.0, shape=shape),
        sphere_scene(1.0, 2.0, shape=shape),
    ]
