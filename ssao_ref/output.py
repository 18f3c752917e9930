"""Writing results to disk: ``result.npz``, ``report.json`` and PNG previews.

Every file is written to a temporary name in the target folder and renamed into place, so a
reader never sees a half-written file (and an interrupted run leaves none behind).
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path

import imageio.v3 as iio
import numpy as np

__all__ = ["save_result", "write_atomic", "depth_preview", "normal_preview", "visibility_preview"]


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder, then rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def depth_preview(depth: np.ndarray) -> np.ndarray:
    """``(H, W)`` uint8: near surfaces bright, far ones dark, empty pixels black."""
    finite = np.isfinite(depth)
    img = np.zeros(depth.shape, dtype=np.uint8)
    if finite.any():
        lo, hi = float(depth[finite].min()), float(depth[finite].max())
        scale = (hi - lo) or 1.0
        v = 1.0 - (depth[finite] - lo) / scale  # in [0, 1]
        img[finite] = np.round(40 + 215 * v).astype(np.uint8)
    return img


def normal_preview(normal: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8: eye-space normals mapped ``n * 0.5 + 0.5``; empty pixels black."""
    n = np.nan_to_num(np.asarray(normal, dtype=np.float64), nan=-1.0)
    return np.round(np.clip(n * 0.5 + 0.5, 0.0, 1.0) * 255).astype(np.uint8)


def visibility_preview(occlusion: np.ndarray, covered: np.ndarray | None = None) -> np.ndarray:
    """``(H, W)`` uint8 of ``1 - occlusion`` (white = open); empty pixels black."""
    vis = 1.0 - np.clip(np.nan_to_num(np.asarray(occlusion, dtype=np.float64)), 0.0, 1.0)
    img = np.round(vis * 255).astype(np.uint8)
    if covered is not None:
        img[~covered] = 0
    return img


def _png(image: np.ndarray) -> bytes:
    return iio.imwrite("<bytes>", image, extension=".png")


def save_result(result, out_dir) -> list[Path]:
    """Write ``result.npz`` (every output array by name), ``report.json`` and PNG previews.

    Previews: ``depth_layer{k}.png`` and ``normal_layer{k}.png`` for each G-buffer layer, and
    ``{name}.png`` (visibility, ``1 - occlusion``) for each 2-D output named ``*occlusion``.
    Returns the paths written.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create output folder {str(out)!r}: {exc}") from None
    written = []

    buf = io.BytesIO()
    np.savez_compressed(buf, **result.arrays)
    write_atomic(out / "result.npz", buf.getvalue())
    written.append(out / "result.npz")

    report = json.dumps(result.report_dict(), indent=2, allow_nan=False).encode() + b"\n"
    write_atomic(out / "report.json", report)
    written.append(out / "report.json")

    covered = None
    if "depth" in result.arrays:
        depth = result.arrays["depth"]
        covered = np.isfinite(depth[0])
        for k in range(depth.shape[0]):
            p = out / f"depth_layer{k}.png"
            write_atomic(p, _png(depth_preview(depth[k])))
            written.append(p)
    if "normal" in result.arrays:
        normal = result.arrays["normal"]
        for k in range(normal.shape[0]):
            p = out / f"normal_layer{k}.png"
            write_atomic(p, _png(normal_preview(normal[k])))
            written.append(p)
    for name, arr in result.arrays.items():
        if name.endswith("occlusion") and arr.ndim == 2:
            p = out / f"{name}.png"
            cov = covered if covered is not None and covered.shape == arr.shape else None
            write_atomic(p, _png(visibility_preview(arr, cov)))
            written.append(p)
    return written
