"""Quasi-Monte Carlo sampling of the hemisphere for the ray-traced reference.

The reference's estimator is randomized QMC with independent replicates (Owen [1]_, ch. 17):
one 2D Sobol' point set, shifted per (point, replicate) by a Cranley-Patterson rotation
(a uniform random toroidal shift), mapped to the hemisphere by the weighting's inverse CDF.
This module holds those pieces; :mod:`ssao_ref.reference.rays` assembles them into rays.

- :func:`sobol_points`: the first ``2**m`` unscrambled 2D Sobol' points. Each 1D projection of
  them is the set ``{i / 2**m}`` (every value once), so a shifted set puts exactly
  ``n * L`` points in any interval of length ``L`` that is a multiple of ``1/n``, wherever the
  shift falls: a crease's half circle of azimuths integrates exactly.
- :func:`cranley_patterson_shifts`: the shifts, from a counter-based hash of
  ``(seed, point id, replicate)`` (splitmix64 [2]_), so a point's shifts depend on its id alone.
- :func:`hemisphere_map`: ``u1 -> (r, z)`` of the weighting's sampling density
  (cosine: Malley's method, pdf ``cos(theta) / pi``; uniform: pdf ``1 / (2 pi)``).
- :func:`tangent_frames`: an orthonormal basis around each normal (Duff et al. [3]_).

``scipy.stats.qmc`` is imported only when a point set longer than ``_SOBOL_BUILTIN_LOG2``
is first asked for (its import costs ~0.3 s, more than tracing a small image): shorter sets
come from the direction numbers below, which are the first ones of the Joe-Kuo table that
SciPy uses, so both give the same bits (tested).

References
----------
.. [1] Owen. Monte Carlo theory, methods and examples, ch. 17 (randomized QMC, replicated
   estimates of variance), 2013.
.. [2] Steele, Lea, Flood. Fast splittable pseudorandom number generators. OOPSLA 2014.
.. [3] Duff et al. Building an orthonormal basis, revisited. JCGT 6(1), 2017.
"""

from __future__ import annotations

import functools
import math

import numpy as np

__all__ = [
    "sobol_points",
    "base_points",
    "cranley_patterson_shifts",
    "hemisphere_map",
    "tangent_frames",
    "mix64",
]


def mix64(x: np.ndarray) -> np.ndarray:
    """The splitmix64 finalizer, a bijective hash, in place on a uint64 array (returned).

    splitmix64 is Steele, Lea and Flood's generator [1]_; its finalizer mixes the bits of a
    64-bit counter.

    Parameters
    ----------
    x : uint64 array
        The values hashed, overwritten.

    Returns
    -------
    uint64 array
        ``x`` itself, holding the hashes.

    References
    ----------
    .. [1] Steele, Lea, Flood. Fast splittable pseudorandom number generators. OOPSLA 2014.
    """
    t = x >> np.uint64(30)
    x ^= t
    x *= np.uint64(0xBF58476D1CE4E5B9)
    np.right_shift(x, np.uint64(27), out=t)
    x ^= t
    x *= np.uint64(0x94D049BB133111EB)
    np.right_shift(x, np.uint64(31), out=t)
    x ^= t
    return x


def cranley_patterson_shifts(seed: int, ids: np.ndarray, replicates: int):
    """Cranley-Patterson shifts in [0, 1): a hash of (seed, point id, replicate).

    Parameters
    ----------
    seed : int
        ``>= 0``.
    ids : (N,) int
        Point ids; a point's shifts depend on ``(seed, id)`` only.
    replicates : int
        ``M``, the number of independent shifts per point.

    Returns
    -------
    u1 : (M, N) float32
        The shift of the first coordinate.
    phi : (M, N) float32
        The azimuth rotation ``2 pi u2`` that the shift of the second coordinate amounts to.

    Notes
    -----
    Replicate-major, the layout the ray generator uses (its per-(replicate, point) arrays run
    over contiguous rows). ``u = (k >> 11) 2**-53`` for a 64-bit hash ``k``; u1 goes to float32
    straight from the integer (the same correctly rounded value as through float64: scaling by
    2**-53 is exact).
    """
    golden = np.uint64(_GOLDEN)
    s = np.uint64(_seed_hash(int(seed)))
    k = mix64(np.asarray(ids).astype(np.uint64) ^ s)  # (N,)
    k = mix64(np.add(k[None, :], _replicate_offsets(int(replicates))))  # (M, N)
    k2 = mix64(k ^ golden)
    # u = (k >> 11) 2**-53; k >> 11 < 2**53 is the same value as an int64, whose conversions
    # (correctly rounded, as from uint64) are faster
    k >>= np.uint64(11)
    u1 = np.empty(k.shape, dtype=np.float32)
    np.copyto(u1, k.view(np.int64), casting="unsafe")
    u1 *= np.float32(2.0**-53)
    k2 >>= np.uint64(11)
    u2 = np.empty(k2.shape)
    np.copyto(u2, k2.view(np.int64), casting="unsafe")
    # (x 2**-53) 2 pi in one product: scaling by a power of two is exact, so
    # x (2 pi 2**-53) rounds to the same double
    u2 *= (2.0 * np.pi) * 2.0**-53
    phi = np.empty(k2.shape, dtype=np.float32)
    np.copyto(phi, u2, casting="same_kind")
    return u1, phi


#: splitmix64's increment (the golden ratio in 64 bits).
_GOLDEN = 0x9E3779B97F4A7C15
_MASK64 = (1 << 64) - 1


@functools.lru_cache(maxsize=16)
def _seed_hash(seed: int) -> int:
    """``mix64(seed * golden + 1)`` (mod 2**64), in Python integers: the seed's part of every
    point's hash."""
    x = (int(np.uint64(seed)) * _GOLDEN + 1) & _MASK64  # a seed beyond uint64 raises
    x ^= x >> 30
    x = (x * 0xBF58476D1CE4E5B9) & _MASK64
    x ^= x >> 27
    x = (x * 0x94D049BB133111EB) & _MASK64
    x ^= x >> 31
    return x


@functools.lru_cache(maxsize=16)
def _replicate_offsets(replicates: int) -> np.ndarray:
    """``(j + 1) golden`` (mod 2**64) for replicates ``j``, (M, 1) uint64, read-only."""
    rep = np.arange(1, replicates + 1, dtype=np.uint64)[:, None] * np.uint64(_GOLDEN)
    rep.setflags(write=False)
    return rep


#: Point sets up to 2**_SOBOL_BUILTIN_LOG2 points are made here, without importing SciPy.
#: 2**20 points per replicate is 8M rays per point, beyond any practical ``samples``.
_SOBOL_BUILTIN_LOG2 = 20


def _sobol_builtin(m: int) -> np.ndarray:
    """2D unscrambled Sobol' points ``(2**m, 2)`` float64, in Gray-code order.

    Dimension 1 is the van der Corput sequence (direction numbers ``v_j = 2**-j``); dimension 2
    has the primitive polynomial ``x + 1`` (s = 1, a = 0) and initial ``m_1 = 1``, so
    ``m_j = m_{j-1} XOR (2 m_{j-1})`` [Joe and Kuo 2008, the table scipy.stats.qmc uses]. Point
    ``i`` is the XOR of the direction numbers of the set bits of its Gray code ``i ^ (i >> 1)``
    (Antonov-Saleev), the order of ``scipy.stats.qmc.Sobol(d=2, scramble=False)``.
    """
    n = 1 << m
    bits = 32  # SciPy's unscrambled Sobol' uses 30-bit integers; 32 leaves room for all m here
    v1 = np.array([1 << (bits - 1 - j) for j in range(max(m, 1))], dtype=np.uint64)
    mj = [1]
    for _ in range(1, max(m, 1)):
        mj.append(mj[-1] ^ (mj[-1] << 1))
    v2 = np.array([mj[j] << (bits - 1 - j) for j in range(max(m, 1))], dtype=np.uint64)
    i = np.arange(n, dtype=np.uint64)
    i ^= i >> np.uint64(1)  # Gray code
    x1 = np.zeros(n, dtype=np.uint64)
    x2 = np.zeros(n, dtype=np.uint64)
    for j in range(m):
        on = ((i >> np.uint64(j)) & np.uint64(1)).astype(bool)
        x1[on] ^= v1[j]
        x2[on] ^= v2[j]
    scale = 2.0**-bits
    return np.stack([x1 * scale, x2 * scale], axis=1)


@functools.lru_cache(maxsize=8)
def sobol_points(m: int) -> np.ndarray:
    """The first ``2**m`` points of the unscrambled 2D Sobol' sequence.

    Parameters
    ----------
    m : int
        ``>= 0``.

    Returns
    -------
    (2**m, 2) float64
        Read-only (cached). The same values as
        ``scipy.stats.qmc.Sobol(d=2, scramble=False).random_base2(m)``.
    """
    if m <= _SOBOL_BUILTIN_LOG2:
        pts = _sobol_builtin(m)
    else:  # pragma: no cover - 8M rays per point
        from scipy.stats import qmc

        pts = qmc.Sobol(d=2, scramble=False).random_base2(m)
    pts.setflags(write=False)
    return pts


def base_points(n: int):
    """The first ``n`` Sobol' points as the ray generator uses them.

    Parameters
    ----------
    n : int
        The number of points (>= 0).

    Returns
    -------
    u1 : (n,) float32
        The points' first coordinates, in ``[0, 1)``.
    cos_phi, sin_phi : (n,) float32
        ``cos(2 pi u2)``, ``sin(2 pi u2)``, computed in float64 and rounded.
    """
    pts = sobol_points(max(0, math.ceil(math.log2(max(n, 1)))))[:n]
    phi = 2.0 * np.pi * pts[:, 1]
    return (
        pts[:, 0].astype(np.float32),
        np.cos(phi).astype(np.float32),
        np.sin(phi).astype(np.float32),
    )


def hemisphere_map(u1: np.ndarray, weighting: str, r: np.ndarray, z: np.ndarray) -> None:
    """Map shifted ``u1`` in [0, 1) to the disk radius ``r`` and height ``z`` of a direction.

    Parameters
    ----------
    u1 : float32 array
        The shifted first coordinate, in [0, 1).
    weighting : {"cosine", "uniform"}
        ``"cosine"``: Malley's method, a uniform disk point lifted to the hemisphere,
        ``r = sqrt(u1)``, ``z = sqrt(1 - u1)``, pdf ``cos(theta) / pi``;
        ``"uniform"``: ``z = cos(theta) = 1 - u1``, ``r = sqrt(1 - z^2) = sqrt((2 - u1) u1)``,
        pdf ``1 / (2 pi)``.
    r, z : float32 arrays shaped like ``u1``
        Written in place. The direction is ``r (cos phi t1 + sin phi t2) + z n``.

    Notes
    -----
    With the density equal to the weighting, each ray's estimator is just its hit weight.
    ``1 - u1 > 0`` for ``u1 < 1``, so no clamp is needed.
    """
    if weighting == "cosine":
        np.sqrt(u1, out=r)
        np.subtract(1.0, u1, out=z)
        np.sqrt(z, out=z)
    else:
        np.subtract(1.0, u1, out=z)
        np.subtract(2.0, u1, out=r)
        np.multiply(r, u1, out=r)
        np.sqrt(r, out=r)


def tangent_frames(n: np.ndarray, out: np.ndarray | None = None):
    """Orthonormal ``t1, t2`` with ``t1 x t2 = n`` for unit normals, branchless.

    Duff et al.'s construction [1]_, its sign of ``n_z`` taken with ``numpy.where`` (no branch).

    Parameters
    ----------
    n : (N, 3) float
        Unit normals.
    out : (2, 3, N) float array, optional
        Where to write ``t1, t2`` (e.g. float32 rows of the ray generator's frames): each value
        is computed in float64 and rounded once on the store, so the bits are those of the
        float64 result converted.

    Returns
    -------
    t1, t2 : (3, N) float
        As rows (component-major, as the ray generator reads them); float64, or views of
        ``out``.

    References
    ----------
    .. [1] Duff et al. Building an orthonormal basis, revisited. JCGT 6(1), 2017.
    """
    n0, n1, n2 = n[:, 0], n[:, 1], n[:, 2]
    sign = np.where(n2 >= 0.0, 1.0, -1.0)
    a = -1.0 / (sign + n2)
    b = n0 * n1 * a
    t1, t2 = np.empty((2, 3, len(n))) if out is None else out
    # t1 = (1 + sign n0^2 a, sign b, -sign n0), t2 = (b, sign + n1^2 a, -n1), each evaluated
    # left to right as written, one rounding per operation
    tmp = sign * n0**2
    tmp *= a
    np.add(1.0, tmp, out=t1[0])
    np.multiply(sign, b, out=t1[1])
    np.negative(sign, out=sign)
    np.multiply(sign, n0, out=t1[2])
    t2[0] = b
    np.multiply(n1**2, a, out=tmp)
    np.negative(sign, out=sign)
    np.add(sign, tmp, out=t2[1])
    np.negative(n1, out=t2[2])
    return t1, t2
