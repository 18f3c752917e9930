"""Benchmark: what dual resolution costs beyond the full-resolution G-buffer, and what it loses.

The target: at ``threshold=0.1`` on 640x480 and 1920x1080 views of
a ~100k-triangle scene and of a ~100k-triangle scene with thin geometry, what dual resolution
adds beyond the full-resolution rasterization it needs anyway (half-resolution rasterization
and HBAO, the spread, the upsampling, the recomputed pixels) costs at most 0.45x of
full-resolution HBAO, with an error against the ray-traced reference within 1.15x of
full-resolution HBAO's.

Input (``--scene``): ``default``, the built-in ``default`` scene subdivided twice (101,920
triangles, the same input as ``bench_reference.py``); or ``thin-rods``, the built-in
``thin-rods`` scene (rods 0.006-0.024 units wide, about 1-3.5 pixels at 640x480, on a floor
before a wall) with its faces split until no edge exceeds 0.085 units (``trimesh``'s
``subdivide_to_size``: 121,344 triangles, the same surfaces). Each with its own camera at ``--size`` (default
640x480), HBAO with radius 0.5, 8 x 8, bias 0, attenuation on. The reference is the estimand
HBAO converges to (uniform weighting, quadratic falloff, the same radius; the mesh target),
``--samples`` rays per pixel.

Timing: full-resolution HBAO on the full-resolution G-buffer, and ``dual_resolution_ao`` given
that same G-buffer and the eye-space mesh it was rasterized from
(``ssao_ref.raster.rasterizer.eye_space_mesh``: the resolution-independent set-up, step 1 of the
rasterizer, which the render graph's ``gbuffer`` stage shares the same way), so that its time
is exactly what it adds; alternated, medians of ``--repeats`` runs, the ratio as the median of
the per-round ratios. ``own eye`` is the same ratio with the plain mesh (dual resolution then
makes the eye-space mesh itself: its ``eye_space`` sub-step).

The sub-steps are also shown as fractions of full-resolution HBAO (``/full``), with the part
that is HBAO alone (``hbao_half + hbao_full``): what the two HBAO passes cost whatever the rest
of dual resolution does.

Run: ``python benchmarks/bench_dual_resolution.py [--scene default] [--size 640x480]
[--repeats 7] [--samples 256]``
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from ssao_ref import builtin_scene, dual_resolution_ao, hbao, rasterize, reference_ao
from ssao_ref.raster.rasterizer import eye_space_mesh


def rmse(a, b, covered):
    d = (np.asarray(a, np.float64) - np.asarray(b, np.float64))[covered]
    return float(np.sqrt(np.mean(d * d)))


#: The thin-geometry input: thin-rods' faces split until no edge is longer than this (units).
THIN_MAX_EDGE = 0.085


def bench_mesh(name: str):
    """The benchmark's scene and mesh (module docstring, "Input")."""
    scene = builtin_scene(name)
    if name == "default":
        return scene, scene.mesh.subdivide().subdivide()
    return scene, scene.mesh.subdivide_to_size(max_edge=THIN_MAX_EDGE)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="default", choices=("default", "thin-rods"))
    ap.add_argument("--size", default="640x480")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--thresholds", default="0,0.05,0.1,0.2,1")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    scene, mesh = bench_mesh(args.scene)
    camera = scene.camera.resized(w, h)
    params = dict(radius=0.5, directions=8, steps=8, angle_bias_deg=0.0, attenuation=True, seed=0)
    how = "subdivided twice" if args.scene == "default" else f"split to edges <= {THIN_MAX_EDGE}"
    print(f"input: {args.scene} scene {how} ({len(mesh.faces)} triangles), {w}x{h}, "
          f"HBAO {params}")
    print("load average before: %.2f %.2f %.2f" % os.getloadavg())
    posed = eye_space_mesh(mesh, camera)  # shared by the full and half resolution rasters
    gb = rasterize(posed, camera)
    covered = np.isfinite(gb.depth[0])
    full = hbao(gb, **params)
    ref = reference_ao(mesh, gb, radius=0.5, weighting="uniform", falloff="quadratic",
                       samples=args.samples, seed=1)
    err_full = rmse(full, ref.occlusion, covered)
    print(f"reference: uniform, quadratic falloff, radius 0.5, mesh, {args.samples} rays/px, "
          f"mean stderr {ref.stderr[covered].mean():.4f}")
    print(f"full-resolution HBAO: RMSE {err_full:.4f}")
    print()
    print(f"{'threshold':>9} {'recomputed':>10} {'RMSE':>7} {'RMSE/full':>9} "
          f"{'dual s':>7} {'full s':>7} {'dual/full':>9} {'own eye':>7}   sub-steps (median s)")
    for t in (float(v) for v in args.thresholds.split(",")):
        dual = dual_resolution_ao(posed, camera, threshold=t, gbuffer=gb, **params)
        own = dual_resolution_ao(mesh, camera, threshold=t, gbuffer=gb, **params)
        assert np.array_equal(own.occlusion, dual.occlusion)  # the same bits either way
        err = rmse(dual.occlusion, ref.occlusion, covered)
        t_dual, t_full, ratios, own_ratios, subs = [], [], [], [], []
        for i in range(args.repeats):
            order = (0, 1, 2) if i % 2 == 0 else (2, 1, 0)
            times = [0.0, 0.0, 0.0]
            for which in order:
                t0 = time.perf_counter()
                if which == 0:
                    d = dual_resolution_ao(posed, camera, threshold=t, gbuffer=gb, **params)
                elif which == 1:
                    hbao(gb, **params)
                else:
                    dual_resolution_ao(mesh, camera, threshold=t, gbuffer=gb, **params)
                times[which] = time.perf_counter() - t0
            subs.append(d.seconds)
            t_dual.append(times[0])
            t_full.append(times[1])
            ratios.append(times[0] / times[1])
            own_ratios.append(times[2] / times[1])
        skip = ("raster_full", "eye_space")  # 0: given
        sub = {k: float(np.median([s[k] for s in subs])) for k in subs[0] if k not in skip}
        # each sub-step over the full-resolution HBAO of its own round, medians
        frac = {k: float(np.median([s[k] / f for s, f in zip(subs, t_full)])) for k in sub}
        hbao_only = float(np.median([(s["hbao_half"] + s["hbao_full"]) / f
                                     for s, f in zip(subs, t_full)]))
        sub_text = " ".join(f"{k}={v:.3f}" for k, v in sub.items())
        frac_text = " ".join(f"{k}={v:.3f}" for k, v in frac.items())
        print(f"{t:9.2f} {dual.fraction_recomputed:10.3f} {err:7.4f} {err / err_full:9.3f} "
              f"{np.median(t_dual):7.3f} {np.median(t_full):7.3f} {np.median(ratios):9.3f} "
              f"{np.median(own_ratios):7.3f}   {sub_text}")
        print(f"{'':9s} /full: {frac_text}; HBAO alone (hbao_half + hbao_full) {hbao_only:.3f}")
    print("target at threshold 0.1: dual/full <= 0.45, RMSE/full <= 1.15")
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
