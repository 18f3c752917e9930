"""HBAO against its exact integral: error vs directions x steps vs time, on built-in scenes.

For each scene, layer 0 of the rasterized G-buffer is traced by the reference as a closed
height field (``target="heightfield"``, ``weighting="uniform"``: what ``sin(theta_H) -
sin(theta_T)`` integrates, DESIGN.md) with the falloff that matches HBAO's attenuation
(``attenuation=True`` -> ``falloff="quadratic"``, ``False`` -> ``"none"``) and the same radius;
HBAO runs with bias 0 (the reference has no bias) at growing directions x steps. The table
gives the mean and the 95th percentile of |HBAO - reference| over the covered pixels, the
reference's own mean standard error (the noise floor of the comparison), and the HBAO time:
the project's "accuracy costs time" table.

The error does not go to 0; what is left at many samples is the difference between the two
height-field models:

- the lecture ignores samples with ``|S - P| > R``, so the solid column *behind* a silhouette
  surface point ``S`` that lies beyond R does not occlude, while the reference's closed height
  field counts every part of that column within R (the floor next to the sphere: errors ~0.6
  on a few percent of the pixels, the bulk of the ~0.02 floor of sphere-on-plane and default);
- the reference joins pixel centres with triangles (and a one-pixel skirt at silhouettes),
  HBAO reads the nearest pixel (moved along the tangent plane);
- under perspective HBAO's slices hold the view ray where the height-field model assumes the
  view axis.

Below that floor the error falls as directions x steps grow (corner: 8x over the table); once
it is reached, more samples can make it slightly larger (stairs: coarse sampling
underestimates occlusion, which partly cancels the model difference).

``--sampling`` selects ``hbao(..., sampling=...)`` (one of ``ssao_ref.hbao.SAMPLINGS``; the
default ``exact`` is the lecture's sampling).

Run: ``python benchmarks/hbao_convergence.py [--size 128x96] [--samples 1024]
[--scenes corner,sphere-on-plane,stairs,default] [--attenuation both] [--sampling exact]
[--svg error_vs_time.svg]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ssao_ref.hbao import SAMPLINGS, hbao
from ssao_ref.raster import rasterize
from ssao_ref.reference import reference_ao
from ssao_ref.scene import builtin_scene

LEVELS = ((2, 2), (4, 4), (8, 8), (16, 16), (32, 32), (64, 64))


def convergence_rows(scene_name, size, radius, samples, attenuation, levels=LEVELS, seed=0,
                     sampling="exact"):
    """Rows ``(directions, steps, mean_err, p95_err, seconds)`` and the reference's mean stderr."""
    scene = builtin_scene(scene_name).with_size(*size)
    gb = rasterize(scene.mesh, scene.camera, layers=1)
    ref = reference_ao(scene.mesh, gb, radius=radius, samples=samples, weighting="uniform",
                       falloff="quadratic" if attenuation else "none", target="heightfield",
                       seed=seed)
    covered = gb.covered[0]
    rows = []
    for d, s in levels:
        t0 = time.perf_counter()
        occ = hbao(gb, radius=radius, directions=d, steps=s, angle_bias_deg=0.0,
                   attenuation=attenuation, seed=seed, sampling=sampling)
        dt = time.perf_counter() - t0
        err = np.abs(occ.astype(np.float64) - ref.occlusion)[covered]
        rows.append((d, s, float(err.mean()), float(np.percentile(err, 95)), dt))
    return rows, float(ref.stderr[covered].mean()), float(ref.occlusion[covered].mean())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="128x96")
    ap.add_argument("--samples", type=int, default=1024)
    ap.add_argument("--radius", type=float, default=0.5)
    ap.add_argument("--scenes", default="corner,sphere-on-plane,stairs,default")
    ap.add_argument("--attenuation", choices=("on", "off", "both"), default="both")
    ap.add_argument("--sampling", choices=SAMPLINGS, default="exact")
    ap.add_argument("--svg", help="also write the error-against-time plot to this SVG file")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    modes = {"on": [True], "off": [False], "both": [True, False]}[args.attenuation]
    print(f"HBAO (bias 0) vs reference_ao(target='heightfield', weighting='uniform'), "
          f"{w}x{h}, radius {args.radius}, {args.samples} reference rays/pixel, "
          f"sampling {args.sampling!r}")
    series, labels = {}, {}
    for name in args.scenes.split(","):
        for att in modes:
            rows, noise, mean_ref = convergence_rows(name, (w, h), args.radius, args.samples, att,
                                                     sampling=args.sampling)
            key = f"{name}" + ("" if len(modes) == 1 else (" (att.)" if att else " (no att.)"))
            series[key] = [(dt, me) for _, _, me, _, dt in rows]
            labels[key] = [f"{d}x{s}" for d, s, *_ in rows]
            falloff = "quadratic" if att else "none"
            print(f"\n{name}: attenuation={att} (falloff={falloff}); mean reference occlusion "
                  f"{mean_ref:.4f}, its mean stderr {noise:.4f}")
            print(f"  {'dirs x steps':>12s} {'samples':>7s} {'mean |err|':>10s} "
                  f"{'p95 |err|':>10s} {'time s':>8s}")
            for d, s, me, p95, dt in rows:
                print(f"  {f'{d} x {s}':>12s} {d * s:7d} {me:10.4f} {p95:10.4f} {dt:8.3f}")
    if args.svg:
        from ssao_ref.plot import error_vs_time_svg, write_svg

        first = next(iter(labels))
        svg = error_vs_time_svg(
            series,
            title=f"HBAO vs height-field reference ({w}x{h}, R={args.radius})",
            xlabel="HBAO time [s]",
            ylabel="mean |error| over covered pixels",
            labels={first: labels[first]},
        )
        write_svg(args.svg, svg)
        print(f"\nwrote {args.svg}")


if __name__ == "__main__":
    main()
