"""A catalogue of hard cases for SSAO implementations.

Each :class:`HardCase` builds a small input on which implementations typically go wrong:
division by zero at grazing angles, NaN from empty pixels, aliasing on sub-pixel geometry,
z-fighting, near-plane crossings, degenerate triangles, extreme depth ranges, tiny images.
``ssao_ref``'s own kernels are run on every case by ``tests/test_hard_cases.py``, which checks
that every output is finite, every occlusion lies in [0, 1] and is 0 on empty pixels; other
implementations can do the same::

    from ssao_ref.testing.hard_cases import CATALOGUE

    for case in CATALOGUE:
        mesh, camera = case.build()
        ...

``build()`` returns ``(mesh, camera)``: a ``trimesh.Trimesh`` (possibly with degenerate or
non-finite triangles, as the case says) and a :class:`~ssao_ref.Camera`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import trimesh

from ..scene.camera import Camera
from ..scene.meshes import concatenate, cylinder, plane

__all__ = ["HardCase", "CATALOGUE", "by_name"]


@dataclass(frozen=True)
class HardCase:
    """One hard input: a name, what makes it hard, and a builder of ``(mesh, camera)``.

    Parameters
    ----------
    name : str
        The case's short name (a test id).
    why : str
        What makes it hard, one line.
    build : callable
        ``build() -> (mesh, camera)``: the world-space mesh and the camera that sees it.
    """

    name: str
    why: str
    build: Callable[[], tuple]


def _quad(size=1.0, y=0.0):
    return plane((size, size)).apply_translation((0.0, y, 0.0))


def _grazing_floor():
    # a huge floor seen from 2 cm above: every pixel below the horizon sees it at a grazing
    # angle; depth derivatives blow up towards the horizon
    return _quad(1000.0), Camera(64, 48, eye=(0, 0.02, 0), target=(0, 0.0, -10.0), near=0.01, far=1e4)


def _thin_rods():
    rods = [cylinder(0.002, 1.0, 6).apply_translation((x, 0.5, 0.0)) for x in np.linspace(-0.5, 0.5, 7)]
    return concatenate([_quad(4.0), *rods]), Camera(48, 36, eye=(0, 0.8, 2.5), target=(0, 0.4, 0))


def _z_fighting():
    # two coplanar copies of a floor with a box on it: ties at equal depth everywhere
    box = trimesh.creation.box(extents=(0.5, 0.5, 0.5))
    box.apply_translation((0, 0.25, 0))
    return concatenate([_quad(4.0), _quad(4.0), box]), Camera(40, 30, eye=(1.5, 1.5, 1.5), target=(0, 0, 0))


def _camera_inside_box():
    # the camera sits inside a closed box: every wall crosses the frustum, the near plane cuts
    # the nearby ones
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    return trimesh.Trimesh(box.vertices, box.faces, process=False), Camera(
        40, 30, eye=(0.3, -0.2, 0.4), target=(0, 0, -1), near=0.05, fov_y_deg=100.0
    )


def _degenerate_triangles():
    good = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    v = np.vstack([good.vertices, [[0, 0, 0], [1, 1, 1], [np.nan, 0, 0], [np.inf, 0, 0]]])
    k = len(good.vertices)
    bad = [[k, k, k + 1], [k, k + 1, k + 1], [k + 2, 0, 1], [k + 3, 1, 2], [0, 0, 0]]
    mesh = trimesh.Trimesh(v, np.vstack([bad, good.faces]), process=False, validate=False)
    return mesh, Camera(32, 32, eye=(0, 0, 2), target=(0, 0, 0))


def _extreme_depth_range():
    # a pebble 2 cm from the eye in front of a wall 5 km away
    pebble = trimesh.creation.icosphere(subdivisions=2, radius=0.005).apply_translation((0, 0, -0.02))
    wall = trimesh.Trimesh(
        [[-5e3, -5e3, -5e3], [5e3, -5e3, -5e3], [5e3, 5e3, -5e3], [-5e3, 5e3, -5e3]],
        [[0, 1, 2], [0, 2, 3]],
        process=False,
    )
    return concatenate([pebble, wall]), Camera(32, 24, near=1e-3, far=1e5)


def _single_pixel_image():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    return concatenate([_quad(4.0, y=-0.5), sphere]), Camera(1, 1, eye=(0, 0.3, 2), target=(0, 0, 0))


def _one_row_image():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    return concatenate([_quad(4.0, y=-0.5), sphere]), Camera(64, 1, eye=(0, 0.3, 2), target=(0, 0, 0))


def _empty_view():
    # the geometry is behind the camera: every pixel is empty
    return trimesh.creation.box(extents=(1, 1, 1)).apply_translation((0, 0, 5)), Camera(16, 12)


def _silhouette_at_border():
    # a box cut by the image border: samples leave the image right at a depth edge
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0)).apply_translation((0.9, 0, 0))
    return concatenate([_quad(6.0, y=-0.5), box]), Camera(32, 24, eye=(0, 0.5, 2.5), target=(0, 0, 0))


def _deep_crease():
    # two planes meeting at 10 degrees: a crease sharper than any sampling pattern resolves
    a = np.radians(5.0)
    s = 2.0
    v = [[-s, 0, 0], [s, 0, 0], [s, s * np.sin(a), -s * np.cos(a)], [-s, s * np.sin(a), -s * np.cos(a)],
         [s, -s * np.sin(a), -s * np.cos(a)], [-s, -s * np.sin(a), -s * np.cos(a)]]
    f = [[0, 1, 2], [0, 2, 3], [0, 4, 1], [0, 5, 4]]
    return trimesh.Trimesh(v, f, process=False), Camera(32, 24, eye=(0.2, 0.0, 1.5), target=(0, 0, -1))


CATALOGUE: tuple[HardCase, ...] = (
    HardCase("grazing-floor", "a ground plane at a grazing angle: huge depth derivatives near the horizon", _grazing_floor),
    HardCase("thin-rods", "geometry far thinner than a pixel: aliasing, isolated covered pixels", _thin_rods),
    HardCase("z-fighting", "coplanar duplicate faces: equal depths, ties in every test", _z_fighting),
    HardCase("camera-inside-box", "the camera inside closed geometry: near-plane clipping, wide field of view", _camera_inside_box),
    HardCase("degenerate-triangles", "zero-area, repeated and non-finite vertices among good ones", _degenerate_triangles),
    HardCase("extreme-depth-range", "depths from 2 cm to 5 km in one image", _extreme_depth_range),
    HardCase("single-pixel", "a 1x1 image: no neighbours for derivatives or filters", _single_pixel_image),
    HardCase("one-row", "a 64x1 image: no vertical neighbours", _one_row_image),
    HardCase("empty-view", "nothing in view: every pixel empty", _empty_view),
    HardCase("silhouette-at-border", "a depth edge at the image border: samples leave the image", _silhouette_at_border),
    HardCase("deep-crease", "two planes meeting at 10 degrees: a crease sharper than the sampling", _deep_crease),
)


def by_name(name: str) -> HardCase:
    """The case of :data:`CATALOGUE` called ``name``.

    Parameters
    ----------
    name : str
        A case's name.

    Returns
    -------
    HardCase
        The case; a ValueError lists the known names for an unknown one.
    """
    for case in CATALOGUE:
        if case.name == name:
            return case
    raise ValueError(f"unknown hard case {name!r}; known: {', '.join(c.name for c in CATALOGUE)}")
