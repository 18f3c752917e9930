"""Rasterizer step 6-7: the depth test, depth peeling, and the fill of each layer.

Private to the rasterizer (:mod:`ssao_ref.raster.rasterizer`): imported by it only.

Layer 0 is the minimum key per pixel; layer k+1 is the minimum among the keys exceeding layer
k's at their pixel. Each layer's keys are then unpacked into depth and face, and its normals
(the faces' camera-facing normals) and positions (pixel ray times depth) filled in, in bands
of rows on the thread pool while the next layer is peeled.
"""

from __future__ import annotations

import numpy as np

from ._common import EMPTY_KEY, take, unpack_keys

__all__ = ["peel", "fill_layer"]


def peel(frags, boxes, out, dirs, facing32, pool, n_threads: int, sparse_fill: float) -> None:
    """Depth test and depth peeling into ``out = (depth, face, normal, position)``.

    Parameters
    ----------
    frags : list of ((n,) int64, (n,) uint64)
        Fragment lists ``(pixel, key)`` (flat pixel indices).
    boxes : list of (int, int, (h, w) uint64)
        Dense boxes ``(y, x, keys)``.
    out : tuple of (L, H, W) float32, (L, H, W) int32, (L, H, W, 3) float32 x 2
        The G-buffer's arrays, written here.
    dirs : (H, W, 3) float32
        The pixel-centre directions in eye space (``z = -1``).
    facing32 : (F + 1, 3) float32
        The faces' camera-facing normals, NaN at index -1.
    pool : concurrent.futures.Executor
        Runs the fills.
    n_threads : int
        The pool's workers: each layer is filled in ``2 n_threads`` bands.
    sparse_fill : float
        See :func:`fill_layer`.

    Notes
    -----
    The keys of a layer go to one of two buffers; while the next layer is resolved into the
    other one here (``ufunc.at`` holds the GIL, so this runs on one thread), the pool unpacks
    the finished layer and fills its normals and positions (:func:`fill_layer`). The fragment
    parts are used as they are (no concatenation).
    """
    L, H, W = out[0].shape
    buffers = [np.empty(H * W, dtype=np.uint64) for _ in range(2)]  # (untouched: free)
    n_bands = 2 * n_threads
    bands = [slice(i * H // n_bands, (i + 1) * H // n_bands) for i in range(n_bands)]
    tasks = []
    for k in range(L):
        zkey, prev = buffers[k % 2], buffers[(k + 1) % 2]
        if k >= 2:  # the tasks of layer k - 2 still read this buffer
            _finish(tasks[k - 2])
        zkey.fill(EMPTY_KEY)
        z2, p2 = zkey.reshape(H, W), prev.reshape(H, W)
        if k:  # the fragments behind layer k - 1
            peeled = []
            for pix, key in frags:
                behind = key > take(prev, pix)
                if behind.any():
                    peeled.append((pix[behind], key[behind]))
            frags = peeled
        for pix, key in frags:
            np.minimum.at(zkey, pix, key)
        live = []
        for y, x, box in boxes:
            h, w = box.shape
            view = z2[y : y + h, x : x + w]
            if k == 0:
                np.minimum(view, box, out=view)
                live.append((y, x, box))
                continue
            # the keys behind layer k - 1 (a masked np.minimum is many times slower)
            box = np.where(box > p2[y : y + h, x : x + w], box, EMPTY_KEY)
            if box.min() < EMPTY_KEY:  # else nothing is left: the box is dropped
                np.minimum(view, box, out=view)
                live.append((y, x, box))
        boxes = live
        layer = tuple(a[k] for a in out)
        args = [(z2, layer, rows, dirs, facing32, sparse_fill) for rows in bands]
        tasks.append([(pool.submit(fill_layer, *a), a) for a in args])
    for group in tasks[-2:]:  # the others were finished above
        _finish(group)


def _finish(tasks) -> None:
    """Wait for ``[(future, args)]`` of fill_layer; the ones no worker has started yet run
    here (newest first) instead of waiting for a worker."""
    for future, args in reversed(tasks):
        if not future.cancelled() and future.cancel():
            fill_layer(*args)
    for future, _ in tasks:
        if not future.cancelled():
            future.result()


def fill_layer(keys, layer, rows: slice, dirs, facing32, sparse_fill: float) -> None:
    """Unpack the keys ``keys`` (H, W) of the pixel rows ``rows`` of one layer into the
    layer's ``(depth, face, normal, position)``.

    A band with fewer covered pixels than the fraction ``sparse_fill`` gets its normals and
    positions by a NaN fill and a scatter of the covered pixels, the others by a gather of
    every pixel (NaN where empty).
    """
    depth, face, normal, position = (a[rows] for a in layer)
    depth[:], face[:] = unpack_keys(keys[rows])
    covered = face >= 0
    n_covered = np.count_nonzero(covered)
    if n_covered >= sparse_fill * covered.size:
        take(facing32, face, axis=0, out=normal)
        # position = direction * depth, so that z_eye = -depth exactly; NaN where empty
        masked = np.where(covered, depth, np.float32(np.nan))
        for c in range(3):  # per component: 2.8x faster than broadcasting masked[..., None]
            np.multiply(dirs[rows, :, c], masked, out=position[..., c])
        return
    normal.fill(np.nan)
    position.fill(np.nan)
    if n_covered:
        cov = np.flatnonzero(covered)
        normal.reshape(-1, 3)[cov] = take(facing32, take(face.ravel(), cov), axis=0)
        position.reshape(-1, 3)[cov] = (
            take(dirs[rows].reshape(-1, 3), cov, axis=0) * take(depth.ravel(), cov)[:, None]
        )
