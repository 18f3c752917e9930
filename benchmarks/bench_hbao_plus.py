"""Benchmark: HBAO+'s N.V estimator against HBAO 8 x 8 on the same rasterized scene.

Input: the built-in ``default`` scene rasterized at ``--size`` (default 640x480), one layer.
Candidates: ``hbao_plus(gbuffer, radius=R)`` at gl_ssao's 8 directions x 4 steps (the defaults
of :class:`ssao_ref.methods.hbao_plus.HBAOPlusParams`) and, with ``--steps-8``, also at 8 x 8
(the same sample count as the baseline); baseline ``hbao(gbuffer, radius=R)`` at 8 x 8 (the
defaults of :class:`ssao_ref.HBAOParams`), ``R`` the scene's ``[effects.hbao]`` radius. One
thread each, ``--repeats`` rounds with the candidates and the baseline alternated so that the
shared machine's load hits all alike; reported: each candidate's median time, and its time
over the baseline's as the median of the per-round ratios and as the ratio of the medians,
with the load average before and after.

Checks before timing: each result is float32, in [0, 1], zero on empty pixels
(:func:`ssao_ref.testing.invariants.check_ao_range`), and not all zero.

Run: ``python benchmarks/bench_hbao_plus.py [--size 640x480] [--repeats 7] [--steps-8]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

import numpy as np

from ssao_ref import builtin_scene, rasterize
from ssao_ref.methods.hbao import hbao
from ssao_ref.methods.hbao_plus import hbao_plus
from ssao_ref.testing.invariants import check_ao_range


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="640x480", help="WIDTHxHEIGHT (default 640x480)")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--steps-8", action="store_true", help="also time hbao_plus at 8 x 8")
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    scene = builtin_scene("default")
    gb = rasterize(scene.mesh, dataclasses.replace(scene.camera, width=w, height=h), layers=1)
    radius = scene.effects.get("hbao", {}).get("radius", 0.5)

    runs = {"hbao 8x8": lambda: hbao(gb, radius=radius),
            "hbao_plus 8x4": lambda: hbao_plus(gb, radius=radius)}
    if args.steps_8:
        runs["hbao_plus 8x8"] = lambda: hbao_plus(gb, radius=radius, steps=8)
    for name, run in runs.items():
        out = run()
        assert out.dtype == np.float32, (name, out.dtype)
        check_ao_range(out, gb.depth)
        assert (out > 0).any(), f"{name} found no occlusion"

    times = {name: [] for name in runs}
    load0 = os.getloadavg()[0]
    for _ in range(args.repeats):
        for name, run in runs.items():
            t0 = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - t0)
    load1 = os.getloadavg()[0]
    covered = float(np.isfinite(gb.depth[0]).mean())
    print(f"default {w}x{h} ({covered:.0%} covered), radius {radius}, {args.repeats} rounds, "
          f"load {load0:.2f} -> {load1:.2f}")
    base = times["hbao 8x8"]
    for name, ts in times.items():
        ratios = [t / b for t, b in zip(ts, base)]
        print(f"  {name:14s} median {statistics.median(ts) * 1e3:8.1f} ms   / hbao 8x8: median "
              f"of ratios {statistics.median(ratios):.3f}, ratio of medians "
              f"{statistics.median(ts) / statistics.median(base):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
