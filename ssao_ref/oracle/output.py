"""Writing results to disk: ``result.npz``, ``report.json`` and PNG previews.

Every file is written to a temporary name in the target folder and renamed into place, so a
reader never sees a half-written file (and an interrupted run leaves none behind). A folder
written again by the same kind of command holds only the new run's files: what the earlier
run wrote and this one did not is removed (:func:`remove_stale`), and nothing else is.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np

from .buffers import FileSet, write_atomic, write_exr

__all__ = [
    "save_result",
    "depth_preview",
    "mismatch_preview",
    "normal_preview",
    "visibility_preview",
    "error_heatmap",
    "side_by_side",
    "save_comparison",
    "exr_channels",
    "remove_stale",
]


def remove_stale(out_dir, written, kind: str) -> list[Path]:
    """Remove the files an earlier run of the same ``kind`` wrote to ``out_dir`` that this run
    did not write, and record this run's files.

    A run's files are listed in ``out_dir/.ssao-ref-{kind}.json``. Files no run of that kind
    wrote (the user's own, another command's) are never touched; so a folder holding a
    reference and a comparison keeps both, and a reference run again with fewer effects loses
    the pictures of the effects it no longer has.

    Parameters
    ----------
    out_dir : str or Path
        The output folder.
    written : iterable of Path
        The files this run wrote (in ``out_dir``).
    kind : str
        The kind of run (``"result"``, ``"compare"``, ``"explain"``).

    Returns
    -------
    list of Path
        The files removed.
    """
    out = Path(out_dir)
    manifest = out / f".ssao-ref-{kind}.json"
    names = sorted({Path(w).name for w in written})
    removed = []
    try:
        before = json.loads(manifest.read_text())
        before = [n for n in before if isinstance(n, str)] if isinstance(before, list) else []
    except (OSError, ValueError):
        before = []
    for name in before:
        stale = out / name
        if name not in names and Path(name).name == name and stale.is_file():
            stale.unlink()
            removed.append(stale)
    write_atomic(manifest, json.dumps(names, indent=1).encode() + b"\n")
    return removed


def depth_preview(depth: np.ndarray) -> np.ndarray:
    """``(H, W)`` uint8: near surfaces bright, far ones dark, empty pixels black.

    Parameters
    ----------
    depth : (H, W) float array
        Linear depth (inf: empty); the finite range is mapped to grey levels 255 (nearest)
        down to 40 (farthest).

    Returns
    -------
    (H, W) uint8 array
        The preview.
    """
    finite = np.isfinite(depth)
    img = np.zeros(depth.shape, dtype=np.uint8)
    if finite.any():
        lo, hi = float(depth[finite].min()), float(depth[finite].max())
        scale = (hi - lo) or 1.0
        v = 1.0 - (depth[finite] - lo) / scale  # in [0, 1]
        img[finite] = np.round(40 + 215 * v).astype(np.uint8)
    return img


def normal_preview(normal: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8: eye-space normals mapped ``n * 0.5 + 0.5``; empty pixels black.

    Parameters
    ----------
    normal : (H, W, 3) float array
        Unit eye-space normals (NaN where empty).

    Returns
    -------
    (H, W, 3) uint8 array
        The preview (RGB).
    """
    n = np.nan_to_num(np.asarray(normal, dtype=np.float64), nan=-1.0)
    return np.round(np.clip(n * 0.5 + 0.5, 0.0, 1.0) * 255).astype(np.uint8)


def visibility_preview(occlusion: np.ndarray, covered: np.ndarray | None = None) -> np.ndarray:
    """``(H, W)`` uint8 of ``1 - occlusion`` (white = open); empty pixels black.

    Parameters
    ----------
    occlusion : (H, W) float array
        Occlusion, clipped to ``[0, 1]`` (NaN shown as 0).
    covered : (H, W) bool array, optional
        The covered pixels; the others are black. Default: none blacked out.

    Returns
    -------
    (H, W) uint8 array
        The preview.
    """
    vis = 1.0 - np.clip(np.nan_to_num(np.asarray(occlusion, dtype=np.float64)), 0.0, 1.0)
    img = np.round(vis * 255).astype(np.uint8)
    if covered is not None:
        img[~covered] = 0
    return img


def _png(image: np.ndarray) -> bytes:
    return iio.imwrite("<bytes>", image, extension=".png")


def exr_channels(arrays) -> dict[str, np.ndarray]:
    """The float buffers of a result as EXR channels (one channel per buffer).

    Layer stacks ``(L, H, W)`` give ``NAME`` for layer 0 and ``NAME_layer{k}`` for the others;
    vector images ``(..., H, W, 3)`` become ``NAME.X``, ``NAME.Y``, ``NAME.Z`` (written by
    :func:`ssao_ref.oracle.buffers.write_exr`); 2-D float outputs keep their name. Integer buffers
    (``face``, ``reference_samples``) stay in ``result.npz`` only.

    Parameters
    ----------
    arrays : mapping of str to array
        The result's output arrays by name.

    Returns
    -------
    dict of str to numpy.ndarray
        Channel name to its 2-D (or ``(H, W, 3)`` vector) float image.

    Examples
    --------
    >>> import numpy as np
    >>> sorted(exr_channels({"depth": np.ones((2, 4, 5)), "face": np.zeros((2, 4, 5), int),
    ...                      "hbao_occlusion": np.zeros((4, 5))}))
    ['depth', 'depth_layer1', 'hbao_occlusion']
    """
    out = {}
    for name, a in arrays.items():
        a = np.asarray(a)
        if a.dtype.kind != "f":
            continue
        vector = a.ndim >= 3 and a.shape[-1] == 3 and name in ("position", "normal")
        layered = a.ndim == (4 if vector else 3)
        if layered:
            for k in range(a.shape[0]):
                out[name if k == 0 else f"{name}_layer{k}"] = a[k]
        elif a.ndim == (3 if vector else 2):
            out[name] = a
    return out


def save_result(result, out_dir, *, exr: bool = False, extra_report: dict | None = None) -> list[Path]:
    """Write ``result.npz`` (every output array by name), ``report.json`` and PNG previews;
    an earlier result's files in ``out_dir`` that this one has not are removed
    (:func:`remove_stale`).

    Previews: ``depth_layer{k}.png`` and ``normal_layer{k}.png`` for each G-buffer layer, and
    ``{name}.png`` (visibility, ``1 - occlusion``) for each 2-D output named ``*occlusion``.
    ``exr=True`` also writes ``result.exr`` (:func:`exr_channels`: one channel per float
    buffer). ``extra_report`` entries are added to ``report.json``.

    Parameters
    ----------
    result : Result
        What :func:`ssao_ref.render` returned.
    out_dir : str or path
        The folder written to (created if needed).
    exr : bool
        Also write ``result.exr``.
    extra_report : dict, optional
        Entries added to ``report.json``.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create output folder {str(out)!r}: {exc}") from None
    files = FileSet()  # the run's files as one set: all or none
    with files:
        buf = io.BytesIO()
        np.savez_compressed(buf, **result.arrays)
        files.add(out / "result.npz", buf.getvalue())
        del buf

        if exr:
            channels = exr_channels(result.arrays)
            if channels:
                files.add_written(out / "result.exr", lambda tmp: write_exr(tmp, channels))

        report_dict = result.report_dict()
        if extra_report:
            report_dict.update(extra_report)
        files.add(out / "report.json",
                  json.dumps(report_dict, indent=2, allow_nan=False).encode() + b"\n")

        covered = None
        if "depth" in result.arrays:
            depth = result.arrays["depth"]
            covered = np.isfinite(depth[0])
            for k in range(depth.shape[0]):
                files.add(out / f"depth_layer{k}.png", _png(depth_preview(depth[k])))
        if "normal" in result.arrays:
            normal = result.arrays["normal"]
            for k in range(normal.shape[0]):
                files.add(out / f"normal_layer{k}.png", _png(normal_preview(normal[k])))
        for name, arr in result.arrays.items():
            if name.endswith("occlusion") and arr.ndim == 2:
                cov = covered if covered is not None and covered.shape == arr.shape else None
                files.add(out / f"{name}.png", _png(visibility_preview(arr, cov)))
        mismatch = result.arrays.get("reference_mismatch")
        if mismatch is not None and mismatch.any():
            files.add(out / "reference_mismatch.png",
                      _png(mismatch_preview(mismatch, result.arrays.get("depth"))))
        written = files.paths
    remove_stale(out, written, "result")
    return written


def mismatch_preview(mismatch: np.ndarray, depth: np.ndarray | None = None) -> np.ndarray:
    """RGB uint8 ``(H, W, 3)``: where a depth buffer matches no mesh surface (red, dilated by
    a pixel so that single pixels show), over the depth preview in grey.

    Parameters
    ----------
    mismatch : (H, W) bool array
        The pixels whose depth matches no mesh surface.
    depth : (H, W) or (L, H, W) float array, optional
        The depth whose preview is the background (layer 0 of a stack); default mid grey.

    Returns
    -------
    (H, W, 3) uint8 array
        The preview (RGB).
    """
    from scipy import ndimage

    h, w = mismatch.shape
    base = (np.full((h, w), 96, np.uint8) if depth is None
            else depth_preview(depth[0] if depth.ndim == 3 else depth))
    img = np.repeat((base.astype(np.float64) * 0.6).astype(np.uint8)[..., None], 3, axis=2)
    mark = ndimage.binary_dilation(mismatch.astype(bool), structure=np.ones((3, 3), bool))
    img[mark] = (255, 32, 32)
    return img


# ----------------------------------------------------------------------------- comparisons
#: 3x5 bitmap glyphs for the colour bar's labels (rows top to bottom, 3 bits each).
_GLYPHS = {
    "0": (7, 5, 5, 5, 7), "1": (2, 6, 2, 2, 7), "2": (7, 1, 7, 4, 7), "3": (7, 1, 7, 1, 7),
    "4": (5, 5, 7, 1, 1), "5": (7, 4, 7, 1, 7), "6": (7, 4, 7, 5, 7), "7": (7, 1, 1, 1, 1),
    "8": (7, 5, 7, 5, 7), "9": (7, 5, 7, 1, 7), ".": (0, 0, 0, 0, 2), "-": (0, 0, 7, 0, 0),
    "+": (0, 2, 7, 2, 0), "e": (0, 7, 7, 4, 7), " ": (0, 0, 0, 0, 0),
}
_EMPTY_RGB = (64, 64, 64)  # empty pixels in the comparison pictures


def _text(label: str, scale: int) -> np.ndarray:
    """``(5 s, 4 s len - s)`` bool bitmap of a label in the 3x5 font."""
    cols = []
    for ch in label:
        rows = _GLYPHS.get(ch, _GLYPHS[" "])
        g = np.array([[(r >> (2 - i)) & 1 for i in range(3)] for r in rows], bool)
        cols += [g, np.zeros((5, 1), bool)]
    bitmap = np.concatenate(cols[:-1], axis=1) if cols else np.zeros((5, 0), bool)
    return np.kron(bitmap, np.ones((scale, scale), bool)).astype(bool)


def _diverging(t: np.ndarray) -> np.ndarray:
    """``t`` in [-1, 1] -> RGB uint8: blue (-1, under-occlusion), white (0), red (+1, over)."""
    t = np.clip(np.nan_to_num(t), -1.0, 1.0)[..., None]
    white = np.array([1.0, 1.0, 1.0])
    blue, red = np.array([0.13, 0.30, 0.75]), np.array([0.75, 0.10, 0.12])
    rgb = np.where(t < 0, white + (blue - white) * -t, white + (red - white) * t)
    return np.round(rgb * 255).astype(np.uint8)


def _limit(error: np.ndarray, covered: np.ndarray) -> float:
    """A round colour-scale limit >= the largest |error| (1, 2 or 5 times a power of ten)."""
    m = float(np.max(np.abs(error[covered]), initial=0.0))
    if m <= 0:
        return 1e-3
    p = 10.0 ** np.floor(np.log10(m))
    for k in (1, 2, 5, 10):
        if m <= k * p * (1 + 1e-12):
            return k * p
    return 10 * p  # pragma: no cover


def _upscale(img: np.ndarray, min_height: int = 160) -> np.ndarray:
    k = max(1, -(-min_height // img.shape[0]))
    return np.repeat(np.repeat(img, k, axis=0), k, axis=1)


def error_heatmap(error: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """``(H', W', 3)`` uint8: the signed error map beside a labelled colour bar.

    Red is over-occlusion (candidate darker than the reference), blue under-occlusion, white
    none; the scale is symmetric, ``+-limit`` with ``limit`` the largest ``|error|`` rounded up
    to 1, 2 or 5 times a power of ten (the bar's labels). Empty pixels are dark grey. Small
    images are enlarged by a whole factor to at least 160 rows.

    Parameters
    ----------
    error : (H, W) float array
        The signed error ``candidate - reference`` (occlusion).
    covered : (H, W) bool array
        The covered pixels.

    Returns
    -------
    (H', W', 3) uint8 array
        The map and its colour bar (RGB).

    Examples
    --------
    >>> import numpy as np
    >>> img = error_heatmap(np.full((40, 50), 0.03), np.ones((40, 50), bool))
    >>> img.shape[0], img.dtype.name, img[0, 0].tolist()   # 4x enlarged; 0.03 of a 0.05 scale
    (160, 'uint8', [217, 117, 120])
    """
    limit = _limit(error, covered)
    img = _diverging(error / limit)
    img[~covered] = _EMPTY_RGB
    img = _upscale(img)
    h = img.shape[0]
    scale = 2 if h >= 120 else 1
    labels = [f"{limit:+g}", "0", f"{-limit:+g}"]
    label_w = max(_text(t, scale).shape[1] for t in labels)
    bar_w, gap = 16, 8
    width = img.shape[1] + gap + bar_w + 4 + label_w + 4
    canvas = np.full((h, width, 3), 255, np.uint8)
    canvas[:, : img.shape[1]] = img
    x0 = img.shape[1] + gap
    t = np.linspace(1.0, -1.0, h)  # top: +limit
    canvas[:, x0 : x0 + bar_w] = _diverging(t)[:, None, :]
    canvas[:, x0 - 1] = canvas[:, x0 + bar_w] = 0
    canvas[[0, -1], x0 : x0 + bar_w] = 0
    for label, y in zip(labels, (0, h // 2, h - 1)):
        glyph = _text(label, scale)
        gh, gw = glyph.shape
        top = int(np.clip(y - gh // 2, 0, h - gh))
        left = x0 + bar_w + 4
        region = canvas[top : top + gh, left : left + gw]
        region[glyph] = 0
    return canvas


def side_by_side(candidate_occlusion, reference_occlusion, covered) -> np.ndarray:
    """``(H', 3 W' + 16, 3)`` uint8: candidate, reference (both as visibility, white = open) and
    their difference (:func:`error_heatmap`'s colours and scale, without the bar).

    Parameters
    ----------
    candidate_occlusion : (H, W) float array
        The candidate's occlusion.
    reference_occlusion : (H, W) float array
        The reference's occlusion.
    covered : (H, W) bool array
        The covered pixels (the others are dark grey).

    Returns
    -------
    (H', 3 W' + 16, 3) uint8 array
        The three panels (RGB), enlarged to at least 160 rows.
    """
    cand = np.asarray(candidate_occlusion, np.float64)
    ref = np.asarray(reference_occlusion, np.float64)
    err = np.where(covered, cand - ref, 0.0)
    panels = []
    for occ in (cand, ref):
        v = visibility_preview(np.where(covered, occ, 0.0))
        rgb = np.repeat(v[..., None], 3, axis=-1)
        rgb[~covered] = _EMPTY_RGB
        panels.append(rgb)
    diff = _diverging(err / _limit(err, covered))
    diff[~covered] = _EMPTY_RGB
    panels.append(diff)
    panels = [_upscale(p) for p in panels]
    gap = np.full((panels[0].shape[0], 8, 3), 255, np.uint8)
    return np.concatenate([panels[0], gap, panels[1], gap, panels[2]], axis=1)


def save_comparison(comparison, candidate_occlusion, reference_occlusion, covered, out_dir,
                    *, extra: dict | None = None) -> list[Path]:
    """Write ``comparison.json``, ``error_map.png`` and ``side_by_side.png`` to ``out_dir``
    (an earlier comparison's other files there are removed: :func:`remove_stale`).

    ``comparison.json`` is :meth:`ssao_ref.Comparison.to_dict` plus the ``extra`` entries
    (inputs, tolerance, verdict).

    Parameters
    ----------
    comparison : Comparison
        What :func:`ssao_ref.compare` returned.
    candidate_occlusion : (H, W) float array
        The candidate, as occlusion (NaN shown as 0).
    reference_occlusion : (H, W) float array
        The reference's occlusion.
    covered : (H, W) bool array
        The covered pixels.
    out_dir : str or path
        The folder written to (created if needed).
    extra : dict, optional
        Entries added to ``comparison.json``.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"cannot create output folder {str(out)!r}: {exc}") from None
    cand = np.asarray(candidate_occlusion, np.float64)
    ref = np.asarray(reference_occlusion, np.float64)
    covered = np.asarray(covered, bool)
    err = np.where(covered, np.nan_to_num(cand) - ref, 0.0)
    doc = comparison.to_dict()
    if extra:
        doc.update(extra)
    with FileSet() as files:
        for name, data in (
            ("comparison.json", json.dumps(doc, indent=2, allow_nan=False).encode() + b"\n"),
            ("error_map.png", _png(error_heatmap(err, covered))),
            ("side_by_side.png", _png(side_by_side(np.nan_to_num(cand), ref, covered))),
        ):
            files.add(out / name, data)
        written = files.paths
    remove_stale(out, written, "compare")
    return written
