"""Argument checks shared by every public function.

Validation happens once, at the top of a public function; the messages name the argument and
the offending value or shape. Private kernels trust their input.
"""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np

#: The largest image a camera may have, in pixels (8192 x 8192). Larger requests are refused
#: before any buffer is allocated: a G-buffer of that size already needs about 3 GiB.
MAX_PIXELS = 8192 * 8192
#: The longest image side (the rasterizer's exact fixed-point arithmetic is sized for it).
MAX_SIDE = 16384


def as_float_array(value, name: str, *, dtype=None) -> np.ndarray:
    """Convert to a float array; float32 stays float32, float64 stays float64, the rest -> float32."""
    try:
        a = np.asarray(value)
    except Exception as exc:  # pragma: no cover - numpy's own message is kept
        raise ValueError(f"{name} must be array-like, got {type(value).__name__}") from exc
    if a.dtype.kind not in "iuf":  # (a bool array is a mask, not values: True would be 1.0)
        raise ValueError(f"{name} must be a real numeric array, got dtype {a.dtype}")
    if dtype is None:
        dtype = a.dtype if a.dtype in (np.float32, np.float64) else np.float32
    return a.astype(dtype, copy=False)


def count_and_first(bad: np.ndarray) -> tuple[int, tuple[int, ...]]:
    """How many entries of a boolean mask are set, and the index of the first (for messages)."""
    return int(bad.sum()), tuple(int(i) for i in np.argwhere(bad)[0])


def check_in_dtype(values: np.ndarray, covered: np.ndarray, depth: np.ndarray, what: str,
                   fix: str) -> None:
    """Raise ValueError when a per-pixel quantity of the depth overflowed its dtype on a
    covered pixel: how many, the first ``(y, x)`` and its depth, and what to do."""
    bad = covered & ~np.isfinite(values)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"{what} overflows {np.dtype(depth.dtype).name} at {count} pixel(s), "
                         f"the first at (y, x) = {first} (depth {float(depth[first]):g}): {fix}")


def check_finite(a: np.ndarray, name: str) -> None:
    """Raise ValueError naming how many entries of `a` are not finite and where the first is."""
    bad = ~np.isfinite(a)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(
            f"{name} has {count} non-finite value(s); the first is {a[first]!r} at index {first}"
        )


#: How far from 1 a G-buffer normal's length may be (float32 rounding of a normalised vector
#: is ~1e-7; an 8-bit normal map decoded without renormalising is off by up to ~1e-2, which is
#: refused: every kernel takes N as a unit vector).
UNIT_NORMAL_TOL = 1e-3


def check_unit_normals(normal: np.ndarray, covered: np.ndarray, name: str) -> None:
    """Raise ValueError where a covered pixel's normal is not finite, or not a unit vector
    (length off 1 by more than :data:`UNIT_NORMAL_TOL`: zero, unnormalised), naming how many
    and the first pixel."""
    with np.errstate(invalid="ignore", over="ignore"):  # inf - inf: not finite, as wanted
        # (squares, then a matrix-vector sum: several times faster than einsum over (H, W, 3))
        sq = np.square(normal) @ np.ones(3, normal.dtype)
        off = ~(np.abs(sq - 1.0) <= 2.0 * UNIT_NORMAL_TOL)  # NaN and inf included
    if not (covered & off).any():
        return
    bad = covered & ~np.isfinite(sq)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(
            f"{name} is not finite at {count} covered pixel(s); the first is at index {first}")
    bad = covered & off
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(
            f"{name} is not a unit vector at {count} covered pixel(s); the first is at index "
            f"{first}, of length {float(np.sqrt(sq[first])):.6g} (normalise the normals)")


def check_no_nan(a: np.ndarray, name: str) -> None:
    """Raise ValueError naming how many entries of `a` are NaN and where the first is."""
    bad = np.isnan(a)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"{name} has {count} NaN value(s); the first is at index {first}")


def check_int(value, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name} must be <= {maximum}, got {value}")
    return value


def check_real(
    value,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
    allow_inf: bool = False,
) -> float:
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise ValueError(f"{name} must be finite, got {value}")
    if positive and not value > 0:
        raise ValueError(f"{name} must be > 0, got {value}")
    if nonnegative and not value >= 0:
        raise ValueError(f"{name} must be >= 0, got {value}")
    return value


#: The range of a screen-space kernel's eye-space radius: its square, and its inverse square,
#: must be normal float64 numbers (a radius of 1e-200 made ``1 / R^2`` divide by zero, one of
#: 1e200 made ``R^2`` overflow); scenes of any scale between fit (the kernels are scale
#: invariant, tested from 1e-20 to 1e20).
RADIUS_RANGE = (1e-150, 1e150)


def check_radius(value, name: str = "radius") -> float:
    """A screen-space kernel's radius: a real number in :data:`RADIUS_RANGE`."""
    r = check_real(value, name, positive=True)
    lo, hi = RADIUS_RANGE
    if not lo <= r <= hi:
        raise ValueError(f"{name} must be in [{lo:g}, {hi:g}] (its square must be a normal "
                         f"float64; scale the scene instead), got {r:g}")
    return r


def check_bool(value, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_choice(value, name: str, choices) -> str:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, choices))}; got {value!r}")
    return value


def check_tuning(tuning, cls, default):
    """``tuning`` as a ``cls``: ``default`` for None, else it must be a ``cls`` (named in the
    error)."""
    if tuning is None:
        return default
    if not isinstance(tuning, cls):
        raise ValueError(f"tuning must be a {cls.__name__} or None, got {type(tuning).__name__}")
    return tuning


def check_vector3(value, name: str) -> tuple[float, float, float]:
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 numbers, got {value!r}") from None
    if a.dtype.kind not in "iuf":  # strings and booleans are not numbers
        raise ValueError(f"{name} must be 3 numbers, got {value!r}")
    a = a.astype(np.float64)
    if a.shape != (3,):
        raise ValueError(f"{name} must be 3 numbers, got {value!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))
