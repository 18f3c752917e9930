"""The study's figures, with matplotlib: error against time, convergence, heat maps, error maps.

Every function takes the results of :func:`ssao_ref.study.run.run_study` (or ``study.json``
loaded back, plus ``study.npz`` for the error maps) and returns a
:class:`matplotlib.figure.Figure` built without pyplot (so no GUI backend and no global
state); :func:`save_figure` writes it as PNG and SVG (Agg), each file under a temporary name
renamed into place. Every figure's title says which input it comes from (scene and size).

matplotlib is the optional extra ``plot`` (``pip install 'ssao-ref[plot]'``); the tests
install it.

How to read them:

- :func:`pareto_figure`: one point per configuration, its median time beyond the G-buffer
  against its RMSE to the mesh reference (log-log); the black staircase is the Pareto front,
  the screen-space configurations nothing beats in both. A knob that buys accuracy cheaply
  moves a point down more than right. Attenuation-off configurations (another estimand) are
  hollow and not on the front; the ray-traced reference itself (red stars, rays per pixel)
  is the yardstick, not on the front.
- :func:`convergence_figure`: HBAO's error against directions x steps: against its own limit
  (falls towards 0: the discretization), against the height-field reference (levels off at
  the horizon model) and against the mesh reference (levels off near the converged kernel's
  error against the mesh, dash-dot).
- :func:`grid_heatmap_figure`: RMSE to the mesh reference over the directions x steps grid,
  each cell annotated with its time.
- :func:`error_maps_figure`: per pixel, the three parts of one configuration's error.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..oracle.buffers import write_atomic

__all__ = [
    "pareto_figure",
    "convergence_figure",
    "grid_heatmap_figure",
    "error_maps_figure",
    "save_figure",
    "write_figures",
    "diagonal_rows",
    "FIGURES",
]

#: Marker and colour of each family on the error-against-time plot.
_STYLE = {
    "hbao": ("o", "#1f77b4"),
    "blur": ("s", "#2ca02c"),
    "layers": ("^", "#9467bd"),
    "dual": ("D", "#ff7f0e"),
    "gtao": ("P", "#17becf"),
    "xegtao": ("X", "#8c564b"),
    "hbao_plus": ("v", "#e377c2"),
    "reference": ("*", "#d62728"),
}
_PART_TITLES = {
    "discretization": "discretization\n(kernel - limit)",
    "horizon_model": "horizon model\n(limit - height field)",
    "missing_information": "missing information\n(height field - mesh)",
}


def _scene_rows(study: dict, scene: str) -> list[dict]:
    return [r for r in study["rows"] if r["scene"] == scene]


def _size(study: dict, scene: str) -> str:
    w, h = study["scenes"][scene]["size"]
    return f"{w}x{h}"


def _panels(n: int, *, width=5.2, height=4.0, ncols=2):
    ncols = min(ncols, n)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(width * ncols, height * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def _short(row: dict) -> str:
    label = row["label"]
    return label.replace(" att on", "").replace(" bias 0", "").replace("dual threshold", "dual")


def pareto_figure(study: dict) -> Figure:
    """Error against time, one panel per scene, with the Pareto front.

    Parameters
    ----------
    study : dict
        What :func:`ssao_ref.study.run.run_study` returns (or ``study.json``).

    Returns
    -------
    matplotlib.figure.Figure
        One log-log panel per scene: each run's RMSE against its estimand's mesh reference
        over its median time, by family (attenuation off hollow), the reference's own points
        by rays per pixel, and the Pareto front as a step line.
    """
    scenes = list(study["scenes"])
    fig, axes = _panels(len(scenes))
    for ax, scene in zip(axes, scenes):
        rows = _scene_rows(study, scene)
        ref = sorted((r for r in rows if r["family"] == "reference"), key=lambda r: r["seconds"])
        if ref:
            marker, colour = _STYLE["reference"]
            ax.plot([r["seconds"] for r in ref], [r["rmse"] for r in ref], marker=marker,
                    color=colour, ms=7, lw=1, label="reference itself (rays/px)", zorder=3)
            for r in ref:
                ax.annotate(str(r["samples"]), (r["seconds"], r["rmse"]), fontsize=6.5,
                            color=colour, xytext=(3, -9), textcoords="offset points")
        for family, (marker, colour) in _STYLE.items():
            if family == "reference":
                continue
            fam = [r for r in rows if r["family"] == family]
            # HBAO with attenuation off is measured against another estimand: drawn hollow
            on = [r for r in fam if r.get("attenuation", True) is not False]
            off = [r for r in fam if r not in on]
            if on:
                ax.scatter([r["seconds"] for r in on], [r["rmse"] for r in on], marker=marker,
                           s=28, color=colour, alpha=0.8, label=family, zorder=3)
            if off:
                ax.scatter([r["seconds"] for r in off], [r["rmse"] for r in off], marker=marker,
                           s=28, facecolors="none", edgecolors="0.6", zorder=2,
                           label=f"{family}, attenuation off")
        front = sorted((r for r in rows if r["pareto"]), key=lambda r: r["seconds"])
        if front:
            xs = [r["seconds"] for r in front]
            ys = [r["rmse"] for r in front]
            ax.step(xs, ys, where="post", color="k", lw=1.2, zorder=4, label="Pareto front")
            for r in front:
                ax.annotate(_short(r), (r["seconds"], r["rmse"]), fontsize=6.5,
                            xytext=(3, 3), textcoords="offset points", zorder=5)
        base = diagonal_rows(rows, True, study["samplings"][0])
        if base and base[0].get("floor"):
            ax.axhline(base[0]["floor"]["rmse"], color="0.4", ls=":", lw=1,
                       label="converged HBAO (64x64) vs mesh")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("median time beyond the G-buffer [s]")
        ax.set_ylabel("RMSE against the mesh reference")
        ax.set_title(f"{scene} ({_size(study, scene)})")
        ax.grid(True, which="both", alpha=0.25)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("What accuracy costs in time (each family against its own estimand's mesh "
                 "reference, R = 0.5"
                 + (", quick run" if study.get("quick") else "") + ")")
    return fig


def diagonal_rows(rows: list[dict], attenuation: bool, sampling=None) -> list[dict]:
    """The study's HBAO rows with bias 0, ``directions == steps`` and this attenuation (and
    sampling), by cost: the convergence figure's points.

    Parameters
    ----------
    rows : list of dict
        The study's rows of one scene.
    attenuation : bool
        The HBAO attenuation kept.
    sampling : str, optional
        The HBAO sampling kept; None keeps every sampling.

    Returns
    -------
    list of dict
        The rows kept, by ``directions * steps``.
    """
    out = [r for r in rows if r["family"] == "hbao" and r["attenuation"] == attenuation
           and r["angle_bias_deg"] == 0 and r["directions"] == r["steps"]
           and (sampling is None or r["sampling"] == sampling)]
    return sorted(out, key=lambda r: r["directions"] * r["steps"])


def convergence_figure(study: dict) -> Figure:
    """HBAO (bias 0) error against directions x steps, split into its parts, per scene.

    Parameters
    ----------
    study : dict
        What :func:`ssao_ref.study.run.run_study` returns (or ``study.json``).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per scene: the RMSE against HBAO's own limit, the height field and the mesh
        over samples per pixel, attenuation on and off, with the converged level and the
        reference's mean standard error as lines.
    """
    scenes = list(study["scenes"])
    sampling = study["samplings"][0]
    fig, axes = _panels(len(scenes))
    for ax, scene in zip(axes, scenes):
        rows = _scene_rows(study, scene)
        for att, colour in ((True, "#1f77b4"), (False, "#d62728")):
            diag = diagonal_rows(rows, att, sampling)
            if not diag:
                continue
            n = [r["directions"] * r["steps"] for r in diag]
            tag = "att. on" if att else "att. off"
            ax.plot(n, [r["parts"]["discretization"]["rmse"] for r in diag], "o-", color=colour,
                    label=f"vs its limit ({tag})")
            ax.plot(n, [r["against_heightfield"]["rmse"] for r in diag], "s--", color=colour,
                    alpha=0.8, label=f"vs height field ({tag})")
            ax.plot(n, [r["rmse"] for r in diag], "^:", color=colour, alpha=0.8,
                    label=f"vs mesh ({tag})")
            ax.axhline(diag[0]["floor"]["rmse"], color=colour, lw=0.8, ls="-.", alpha=0.6,
                       label=f"converged (64x64) vs mesh ({tag})")
        refs = study["scenes"][scene]["reference"]
        noise = max(v["mean_stderr"] for v in refs.values())
        ax.axhline(noise, color="0.5", lw=0.8, ls=":", label="reference mean stderr")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("directions x steps (samples per pixel)")
        ax.set_ylabel("RMSE")
        ax.set_title(f"{scene} ({_size(study, scene)}): HBAO, bias 0")
        ax.grid(True, which="both", alpha=0.25)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("HBAO convergence: against its own limit (discretization), the height field "
                 "(+ horizon model) and the mesh (+ missing information)", fontsize=9)
    return fig


def grid_heatmap_figure(study: dict) -> Figure:
    """RMSE against the mesh reference over directions x steps (attenuation on, bias 0).

    Cells the plan did not run are blank; each cell shows its RMSE and median time.

    Parameters
    ----------
    study : dict
        What :func:`ssao_ref.study.run.run_study` returns (or ``study.json``).

    Returns
    -------
    matplotlib.figure.Figure
        One heat map per scene, directions by steps.
    """
    scenes = list(study["scenes"])
    sampling = study["samplings"][0]
    fig, axes = _panels(len(scenes), width=4.6, height=4.0)
    for ax, scene in zip(axes, scenes):
        rows = [r for r in _scene_rows(study, scene) if r["family"] == "hbao"
                and r["attenuation"] and r["angle_bias_deg"] == 0 and r["sampling"] == sampling]
        dirs = sorted({r["directions"] for r in rows})
        steps = sorted({r["steps"] for r in rows})
        grid = np.full((len(dirs), len(steps)), np.nan)
        for r in rows:
            grid[dirs.index(r["directions"]), steps.index(r["steps"])] = r["rmse"]
        im = ax.imshow(grid, cmap="viridis", origin="lower", aspect="auto")
        mid = np.nanmean([np.nanmin(grid), np.nanmax(grid)]) if rows else 0.0
        for r in rows:
            i, j = dirs.index(r["directions"]), steps.index(r["steps"])
            ax.text(j, i, f"{r['rmse']:.3f}\n{r['seconds'] * 1e3:.0f} ms", ha="center",
                    va="center", fontsize=7, color="k" if grid[i, j] > mid else "w")
        ax.set_xticks(range(len(steps)), [str(s) for s in steps])
        ax.set_yticks(range(len(dirs)), [str(d) for d in dirs])
        ax.set_xlabel("steps")
        ax.set_ylabel("directions")
        ax.set_title(f"{scene} ({_size(study, scene)})")
        fig.colorbar(im, ax=ax, label="RMSE against the mesh reference")
    fig.suptitle("HBAO (attenuation on, bias 0): RMSE and median time per directions x steps")
    return fig


def error_maps_figure(study: dict, arrays: dict | None = None) -> Figure:
    """Per pixel, the three parts of one configuration's error, per scene.

    Parameters
    ----------
    study : dict
        What :func:`ssao_ref.study.run.run_study` returns (its ``arrays``), or ``study.json``.
    arrays : dict, optional
        ``{scene: {name: (H, W) array}}`` (``study.npz`` read back); default
        ``study["arrays"]``.

    Returns
    -------
    matplotlib.figure.Figure
        One row per scene: the mesh reference and the kernel as visibility ``1 - occlusion``
        (white = open), then each part and the total as signed occlusion errors (red: too
        much occlusion), empty pixels grey.
    """
    arrays = study["arrays"] if arrays is None else arrays
    scenes = [s for s in study["scenes"] if arrays.get(s) and "limit" in arrays[s]]
    if not scenes:
        raise ValueError("study has no per-pixel arrays for the error maps (attenuation on)")
    fig = Figure(figsize=(2.6 * 6, 2.4 * len(scenes)), layout="constrained")
    axes = fig.subplots(len(scenes), 6, squeeze=False)
    for row_axes, scene in zip(axes, scenes):
        a = arrays[scene]
        covered = np.asarray(a["covered"], bool)
        mesh, hf = a["mesh_reference"], a["heightfield_reference"]
        kernel, limit = a["kernel"], a["limit"]
        parts = {
            "discretization": kernel - limit,
            "horizon_model": limit - hf,
            "missing_information": hf - mesh,
            "total": kernel - mesh,
        }
        lim = max(0.05, max(float(np.percentile(np.abs(p[covered]), 99)) if covered.any()
                            else 0.0 for p in parts.values()))
        config = study["scenes"][scene].get("error_map_configuration", "")
        for ax, (title, img) in zip(row_axes[:2], (("mesh reference", mesh),
                                                   (f"HBAO {config}", kernel))):
            ax.imshow(np.where(covered, 1.0 - img, np.nan), cmap="gray", vmin=0, vmax=1)
            ax.set_title(f"{scene}: {title}" if title == "mesh reference" else title,
                         fontsize=8)
        for ax, (name, img) in zip(row_axes[2:], parts.items()):
            im = ax.imshow(np.where(covered, img, np.nan), cmap="RdBu_r", vmin=-lim, vmax=lim)
            ax.set_title(_PART_TITLES.get(name, "total\n(kernel - mesh)"), fontsize=8)
        cmap_ax = row_axes[-1]
        fig.colorbar(im, ax=cmap_ax, shrink=0.8, label="occlusion error")
        for ax in row_axes:
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_facecolor("0.75")
    fig.suptitle("Where the error comes from (visibility 1 - occlusion; errors in occlusion)")
    return fig


#: The figures :func:`write_figures` writes: file stem -> function.
FIGURES = {
    "pareto": pareto_figure,
    "convergence": convergence_figure,
    "grid_heatmap": grid_heatmap_figure,
    "error_maps": error_maps_figure,
}


def save_figure(fig: Figure, stem: Path, *, formats=("png", "svg"), dpi=120,
                files=None) -> list[Path]:
    """Write ``stem.png`` and ``stem.svg`` (Agg), each atomically; returns the paths.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    stem : Path
        The files' path without suffix (its folder must exist).
    formats : sequence of str
        The formats written, one file each (``stem.FORMAT``).
    dpi : int
        The raster formats' resolution.
    files : ssao_ref.oracle.buffers.FileSet, optional
        Stage the files in this set (written when it commits) instead of writing each now.

    Returns
    -------
    list of Path
        The files written (or staged).
    """
    stem = Path(stem)
    FigureCanvasAgg(fig)
    paths = []
    for fmt in formats:
        buf = io.BytesIO()
        fig.savefig(buf, format=fmt, dpi=dpi, metadata={"Date": None} if fmt == "svg" else None)
        path = stem.with_name(f"{stem.name}.{fmt}")
        if files is None:
            write_atomic(path, buf.getvalue())
        else:
            files.add(path, buf.getvalue())
        paths.append(path)
    return paths


def write_figures(study: dict, out: Path, *, files=None) -> list[Path]:
    """Every figure of :data:`FIGURES` into ``out`` as PNG and SVG; returns the paths.

    The error maps are skipped when the study kept no limit arrays.

    Parameters
    ----------
    study : dict
        What :func:`ssao_ref.study.run.run_study` returns (or ``study.json``).
    out : Path
        The folder written to (it must exist).
    files : ssao_ref.oracle.buffers.FileSet, optional
        Stage the files in this set instead of writing each now (:func:`save_figure`).

    Returns
    -------
    list of Path
        The files written (or staged).
    """
    paths = []
    for stem, fn in FIGURES.items():
        if stem == "error_maps" and not any(a and "limit" in a for a in study.get("arrays", {}).values()):
            continue
        paths += save_figure(fn(study), Path(out) / stem, files=files)
    return paths
