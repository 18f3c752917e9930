"""Benchmark: the study's multi-layer limits, per scene: converged or not, and their time.

The study (:mod:`ssao_ref.study.run`) takes a configuration's converged limit as HBAO with the
configuration's own parameters at ``level x level`` directions x steps, checked from half of
that level: the RMSE change between the two must stay below ``LIMIT_BOUND``. For multi-layer
configurations (the ``layers`` family: ``sample_layers`` 2, 3, 4, each with no guard band and
with the plan's guard band, which is also the radius clamp) the level is
``MULTILAYER_LIMIT_LEVEL``. This script runs that computation (the study's own
``ssao_ref.study.run.configuration_limit`` on the study's own inputs: the plan's size, the
layered G-buffers ``run_study`` rasterizes) for
each built-in scene and prints, per scene, the level, the largest RMSE change over its
multi-layer configurations, whether every one is below the bound, and the seconds the scene's
multi-layer limits took (the sum over its six configurations, both levels each; wall and CPU
time of this process, which differ when other processes share the machine).

Run: ``python benchmarks/bench_multilayer_limits.py [--scenes a,b] [--level N]
[--layers 2,3,4]`` (``--level`` overrides ``MULTILAYER_LIMIT_LEVEL``, to see what a level
gives; the default is the study's). One thread, one run per configuration: the machine's load
moves the seconds, so the load average is printed with them.
"""

from __future__ import annotations

import argparse
import os
import time

from ssao_ref import builtin_scene, builtin_scene_names, rasterize
from ssao_ref.methods.hbao import SAMPLINGS
from ssao_ref.study import run


def scene_limits(name: str, layers_list, p, verbose: bool = False) -> list[dict]:
    """The multi-layer limits of one scene, as ``run_study`` computes them: one row per
    configuration (layers, guard band) with its level, RMSE change and seconds."""
    scene = builtin_scene(name).with_size(*p.size)
    cam = scene.camera
    b = p.guard_band_px
    gb1 = rasterize(scene.mesh, cam, layers=1)
    layered = {g: rasterize(scene.mesh, cam.with_guard_band(g), layers=max(p.layers))
               for g in (0, b)}
    inputs = {"gbuffer": gb1, "covered": gb1.covered[0], "layered": layered}
    rows = []
    for layers in layers_list:
        for guard in (0, b):
            # the key of the layers family's configurations (run._scene_configs)
            key = ("hbao", SAMPLINGS[0], True, 0.0, layers, guard, float(b))
            t0, c0 = time.perf_counter(), time.process_time()
            _, change, level, check = run.configuration_limit(key, inputs)
            seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
            rows.append(dict(layers=layers, guard=guard, level=level, check=check,
                             change=change, seconds=seconds, cpu=cpu))
            if verbose:
                print(f"{'':>16s}   {layers} layers guard {guard:2d}px: change {change:.4f}, "
                      f"{seconds:.1f} s ({cpu:.1f} s CPU)", flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default=",".join(builtin_scene_names()))
    ap.add_argument("--level", type=int, default=None,
                    help="multi-layer limit level (default: the study's MULTILAYER_LIMIT_LEVEL)")
    ap.add_argument("--layers", default="2,3,4", help="sampled layers (default: the study's)")
    ap.add_argument("--verbose", action="store_true", help="one line per configuration too")
    args = ap.parse_args()
    if args.level is not None:
        run.MULTILAYER_LIMIT_LEVEL = args.level  # what limit_levels reads
    p = run.plan()
    layers_list = [int(k) for k in args.layers.split(",")]
    level = run.MULTILAYER_LIMIT_LEVEL
    print(f"the study's multi-layer limits: {p.size[0]}x{p.size[1]}, layers {layers_list}, "
          f"guard band 0 and {p.guard_band_px} px (radius clamp {p.guard_band_px} px), "
          f"{level}x{level} checked from {level // 2}x{level // 2}; bound {run.LIMIT_BOUND}")
    print("load average before: %.2f %.2f %.2f" % os.getloadavg())
    print(f"{'scene':>16s} {'levels':>12s} {'max change':>10s} {'converged':>9s} {'seconds':>8s} "
          f"{'CPU s':>8s}")
    for name in args.scenes.split(","):
        rows = scene_limits(name, layers_list, p, args.verbose)
        worst = max(r["change"] for r in rows)
        ok = all(r["change"] < run.LIMIT_BOUND for r in rows)
        levels = f"{rows[0]['check']}->{rows[0]['level']}"
        print(f"{name:>16s} {levels:>12s} {worst:10.4f} {'yes' if ok else 'NO':>9s} "
              f"{sum(r['seconds'] for r in rows):8.1f} {sum(r['cpu'] for r in rows):8.1f}",
              flush=True)
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())


if __name__ == "__main__":
    main()
