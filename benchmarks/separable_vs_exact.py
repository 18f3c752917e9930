"""Accuracy: the separable cross-bilateral approximation against the exact 2-D filter.

The lecture: "Is this a separable filter? Technically it isn't due to the g_r term. Many uses of
bilateral filter can treat it as separable without noticeable side-effects. SSAO being one of
those uses!" This script measures that claim on the HBAO output of every built-in scene: it
renders the ``hbao`` effect (default parameters), filters ``hbao_occlusion`` with the layer-0
depth as guide, once exactly and once separably, with the ``blur`` stage's parameters, and
prints the mean, 99th percentile and maximum of ``|separable - exact|`` over covered pixels
(empty pixels are left out, as in every metric). For scale, the last columns give the mean
change that the exact filter itself makes to the HBAO output, and the share of covered pixels
where the two differ by more than 0.01 occlusion. Run::

    .venv/bin/python benchmarks/separable_vs_exact.py [--size 320x240] [--scenes a,b]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ssao_ref import builtin_scene, builtin_scene_names, render
from ssao_ref.methods.bilateral import BlurParams, cross_bilateral


def parse_size(text: str) -> tuple[int, int]:
    """``"WIDTHxHEIGHT"`` -> ``(width, height)``, as the command line's ``--size`` reads it."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        width = height = 0
    if width < 1 or height < 1:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, both > 0, got {text!r}")
    return width, height


def compare(scene, params) -> dict:
    """Render HBAO for ``scene``, filter it both ways, and return the difference statistics."""
    result = render(scene, effects=["hbao"])
    occ = result["hbao_occlusion"]
    gb = result.gbuffer
    depth = gb.depth[0]  # (the built-in scenes have no guard band: the shapes agree)
    kw = params.filter_kwargs()
    kw.pop("separable")
    t0 = time.perf_counter()
    exact = cross_bilateral(occ, depth, separable=False, **kw)
    t1 = time.perf_counter()
    sep = cross_bilateral(occ, depth, separable=True, **kw)
    t2 = time.perf_counter()
    covered = np.isfinite(depth)
    diff = np.abs(sep.astype(np.float64) - exact)[covered]
    change = np.abs(exact.astype(np.float64) - occ)[covered]
    return {
        "shape": occ.shape,
        "covered": int(covered.sum()),
        "mean": float(diff.mean()) if diff.size else 0.0,
        "p99": float(np.percentile(diff, 99)) if diff.size else 0.0,
        "max": float(diff.max()) if diff.size else 0.0,
        "over_0.01": float((diff > 0.01).mean()) if diff.size else 0.0,
        "blur_change": float(change.mean()) if change.size else 0.0,
        "t_exact": t1 - t0,
        "t_sep": t2 - t1,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=parse_size, help="override every scene's resolution, WIDTHxHEIGHT")
    ap.add_argument("--scenes", help="comma-separated built-in names (default: all)")
    ap.add_argument("--radius", type=int, default=BlurParams.radius)
    ap.add_argument("--sigma-spatial", type=float, default=BlurParams.sigma_spatial)
    ap.add_argument("--depth-threshold", type=float, default=None)
    args = ap.parse_args(argv)

    params = BlurParams(radius=args.radius, sigma_spatial=args.sigma_spatial,
                            depth_threshold=args.depth_threshold)
    names = args.scenes.split(",") if args.scenes else builtin_scene_names()
    size = args.size
    print(f"# blur parameters: radius {params.radius}, sigma_spatial {params.sigma_spatial}, "
          f"range {params.range}, depth_threshold {params.resolved_depth_threshold}, "
          f"relative {params.relative}, window {params.window}, border {params.border}; "
          "HBAO with its defaults")
    print()
    print("| scene | size | covered px | mean abs diff | p99 abs diff | max abs diff "
          "| share > 0.01 | mean change by the blur | exact s | separable s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        scene = builtin_scene(name)
        if size is not None:
            scene = scene.with_size(*size)
        s = compare(scene, params)
        h, w = s["shape"]
        print(f"| {name} | {w}x{h} | {s['covered']} | {s['mean']:.2e} | {s['p99']:.2e} "
              f"| {s['max']:.2e} | {100 * s['over_0.01']:.2f}% | {s['blur_change']:.2e} "
              f"| {s['t_exact']:.2f} | {s['t_sep']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
