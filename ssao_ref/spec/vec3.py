"""3-vectors of the specifications: tuples of Python floats (float64).

The per-pixel specifications (:mod:`ssao_ref.spec.hbao`, :mod:`ssao_ref.spec.gtao`,
:mod:`ssao_ref.spec.multilayer`) compute one pixel at a time; a NumPy array of 3 costs more per
operation than the arithmetic, so their points and directions are tuples and these are their
operations, each the plain formula in one rounding order. ``Vec3`` (``tuple[float, float,
float]``) is the type they are annotated with.

Examples
--------
>>> dot((1.0, 2.0, 2.0), (0.0, 0.0, 1.0)), norm((1.0, 2.0, 2.0))
(2.0, 3.0)
>>> unit(minus((3.0, 0.0, 0.0), (0.0, 0.0, 4.0)))
(0.6, 0.0, -0.8)
"""

from __future__ import annotations

import math

__all__ = ["dot", "norm", "scaled", "minus", "plus", "unit"]

# a 3-vector: (x, y, z) as Python floats (the type the specifications annotate with)
Vec3 = tuple[float, float, float]


def dot(a: Vec3, b: Vec3) -> float:
    """The dot product of ``a`` and ``b``, summed left to right.

    Parameters
    ----------
    a, b : Vec3
        The vectors.

    Returns
    -------
    float
        ``a[0] b[0] + a[1] b[1] + a[2] b[2]``.
    """
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def norm(a: Vec3) -> float:
    """The length of ``a``.

    Parameters
    ----------
    a : Vec3
        The vector.

    Returns
    -------
    float
        ``sqrt(a . a)``.
    """
    return math.sqrt(dot(a, a))


def scaled(a: Vec3, c: float) -> Vec3:
    """``a`` scaled by ``c``.

    Parameters
    ----------
    a : Vec3
        The vector.
    c : float
        The factor.

    Returns
    -------
    Vec3
        Each component times ``c``.
    """
    return (a[0] * c, a[1] * c, a[2] * c)


def minus(a: Vec3, b: Vec3) -> Vec3:
    """The difference ``a - b``.

    Parameters
    ----------
    a, b : Vec3
        The vectors.

    Returns
    -------
    Vec3
        The component-wise difference.
    """
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def plus(a: Vec3, b: Vec3) -> Vec3:
    """The sum ``a + b``.

    Parameters
    ----------
    a, b : Vec3
        The vectors.

    Returns
    -------
    Vec3
        The component-wise sum.
    """
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def unit(a: Vec3) -> Vec3:
    """The unit vector along ``a`` (each component divided by the length, not multiplied by
    its inverse).

    Parameters
    ----------
    a : Vec3
        A non-zero vector.

    Returns
    -------
    Vec3
        The unit vector along ``a``.
    """
    length = norm(a)
    return (a[0] / length, a[1] / length, a[2] / length)
