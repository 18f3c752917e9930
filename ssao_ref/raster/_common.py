"""What the rasterizer's private modules share: the gather, the sub-pixel grid, the key.

Private to the rasterizer (:mod:`ssao_ref.raster.rasterizer`): imported by it and its ``_raster_*``
modules only.

The key of a fragment packs its depth and its face into one uint64,
``(float32 depth bits << 32) | face``. Positive float32 bit patterns sort like the numbers, so
the minimum key per pixel is the depth test, and it breaks ties by the face index.
"""

from __future__ import annotations

import sys

import numpy as np

__all__ = ["SUBPIXEL", "EMPTY_KEY", "take", "pack_keys", "unpack_keys"]

#: Sub-pixel resolution of snapped vertex positions (1/1024 px): snapping moves an edge by at
#: most 1/2048 px, so only pixel centres that close to an edge can flip to the neighbour.
SUBPIXEL = 1024
#: Which uint32 half of a uint64 holds the high bits.
_HI = 1 if sys.byteorder == "little" else 0
#: The key of an empty pixel: float32 +inf depth bits and face -1 (0xFFFFFFFF), above every
#: fragment's key (fragments have finite depths, see _raster_stamp.far_limit), and already
#: the G-buffer's empty values.
EMPTY_KEY = np.uint64((0x7F800000 << 32) | 0xFFFFFFFF)


def take(a: np.ndarray, idx: np.ndarray, **kwargs) -> np.ndarray:
    """``a[idx]`` for indices known to be valid (or -1 for the last element).

    ``np.take`` with ``mode="wrap"`` skips the bounds checks of the default ``mode="raise"``,
    which also hold the GIL: measured 3.5x faster on one thread, and it scales on two (fancy
    indexing does neither).
    """
    return np.take(a, idx, mode="wrap", **kwargs)


def pack_keys(depth: np.ndarray, face) -> np.ndarray:
    """The keys ``(float32(depth) bits << 32) | face`` (uint64, ``depth``'s shape).

    ``depth`` is float64 and > 0 where it matters (an entry outside float32's range becomes
    inf, silently: candidates outside a triangle may have any depth); ``face`` is uint32,
    broadcast to ``depth``'s shape. The key is written as its two uint32 halves.
    """
    keys = np.empty(depth.shape, dtype=np.uint64)
    halves = keys.view(np.uint32).reshape(*depth.shape, 2)
    with np.errstate(over="ignore"):
        halves[..., _HI] = depth.astype(np.float32).view(np.uint32)
    halves[..., 1 - _HI] = face
    return keys


def unpack_keys(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The float32 depth and int32 face of uint64 ``keys`` (``(..., W)``), as strided views
    of the keys' halves (the empty key gives ``inf`` and -1)."""
    halves = keys.view(np.uint32)
    return halves[..., _HI::2].view(np.float32), halves[..., 1 - _HI :: 2].view(np.int32)
