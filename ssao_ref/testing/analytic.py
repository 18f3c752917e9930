"""Closed forms for checking ambient occlusion: what a convex planar polygon occludes.

For a point with unit normal ``n`` and a convex planar polygon above its tangent plane (seen
whole, nothing else in the way, radius infinite), the occlusion of each estimand of
:func:`ssao_ref.reference_ao` is exact:

- ``weighting="uniform"``: the polygon's solid angle over ``2 pi``, from the Van Oosterom and
  Strackee formula for a triangle's solid angle [1]_, summed over a fan;
- ``weighting="cosine"``: Lambert's polygon form factor,
  ``(1 / 2 pi) |sum_i gamma_i n . (v_i x v_{i+1}) / |v_i x v_{i+1}||``.

Disjoint polygons (occluding disjoint direction sets) add up.

Examples
--------
>>> import math
>>> from ssao_ref.testing.analytic import polygon_occlusion
>>> wall = [[1, -1e6, 0], [1, 1e6, 0], [1, 1e6, 1e6], [1, -1e6, 1e6]]  # x = 1, z >= 0
>>> round(polygon_occlusion(wall, "uniform", (0, 0, 1)), 5)  # half the hemisphere (a crease)
0.5
>>> round(polygon_occlusion(wall, "cosine", (0, 0, 1)), 5)
0.5

References
----------
.. [1] A. van Oosterom, J. Strackee. The solid angle of a plane triangle. IEEE Trans.
   Biomed. Eng. 30(2), 1983.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["polygon_form_factor", "polygon_occlusion", "polygon_solid_angle"]


def polygon_solid_angle(vertices_rel) -> float:
    """Solid angle of a convex planar polygon, vertices ``(k, 3)`` relative to the point.

    Parameters
    ----------
    vertices_rel : (k, 3) array_like
        The polygon's vertices in order (``k >= 3``), minus the point.

    Returns
    -------
    float
        The solid angle in steradians, in ``[0, 2 pi]`` for a polygon on one side of a plane
        through the point.
    """
    v = np.asarray(vertices_rel, float)
    total = 0.0
    for i in range(1, len(v) - 1):
        a, b, c = v[0], v[i], v[i + 1]
        la, lb, lc = np.linalg.norm(a), np.linalg.norm(b), np.linalg.norm(c)
        num = abs(np.dot(a, np.cross(b, c)))
        den = la * lb * lc + np.dot(a, b) * lc + np.dot(a, c) * lb + np.dot(b, c) * la
        total += 2.0 * math.atan2(num, den)
    return total


def polygon_form_factor(vertices_rel, normal) -> float:
    """Lambert's form factor ``(1/pi) * integral of cos`` of a polygon above the tangent plane
    of the unit ``normal``.

    Parameters
    ----------
    vertices_rel : (k, 3) array_like
        The polygon's vertices in order (``k >= 3``), minus the point.
    normal : (3,) array_like
        The point's unit normal.

    Returns
    -------
    float
        The form factor, in ``[0, 1]``.
    """
    v = np.asarray(vertices_rel, float)
    normal = np.asarray(normal, float)
    total = 0.0
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        c = np.cross(a, b)
        gamma = math.atan2(np.linalg.norm(c), np.dot(a, b))
        total += gamma * np.dot(normal, c / np.linalg.norm(c))
    return float(abs(total) / (2.0 * math.pi))


def polygon_occlusion(vertices_rel, weighting: str, normal) -> float:
    """The exact occlusion of the polygon for ``weighting`` ("uniform" or "cosine"), R = inf.

    Parameters
    ----------
    vertices_rel : (k, 3) array_like
        The polygon's vertices in order (``k >= 3``), minus the point; above the tangent plane.
    weighting : {"uniform", "cosine"}
        The estimand (as :func:`ssao_ref.reference_ao`'s ``weighting``).
    normal : (3,) array_like
        The point's unit normal.

    Returns
    -------
    float
        The occlusion, in ``[0, 1]``.
    """
    if weighting == "uniform":
        return polygon_solid_angle(vertices_rel) / (2.0 * math.pi)
    if weighting == "cosine":
        return polygon_form_factor(vertices_rel, normal)
    raise ValueError(f"weighting must be 'uniform' or 'cosine', got {weighting!r}")
