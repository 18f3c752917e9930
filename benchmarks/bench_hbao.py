"""Benchmark: HBAO at 1024x1024, 8 directions x 8 steps, against its unavoidable gathers.

The anchor: 64 ``np.take`` gathers of 1024*1024 indices each from a 1024x1024
float32 array, timed in the same process. The indices are the kernel's own kind of sample
pattern (per-pixel random direction sets, 8 jittered steps of ~3 px), built once.

Inputs (``--inputs``, a comma list, default all three):

- ``default``: the built-in default scene (a room), rasterized at ``--size`` (97 % covered);
- ``grazing-floor``: the built-in deep scene (a ground plane to ~100 units, sky above: 52 %
  covered, projected radii from ~1 px at the horizon to hundreds of px at the feet);
- ``synthetic``: the seeded bumpy floor with boxes this benchmark used before (depth 3-3.7,
  projected radii within 25 %: the case the removed shared-step kernel was tuned for).

For every input: ``hbao(gbuffer)`` with the defaults of :class:`ssao_ref.HBAOParams` (the
stage's; ``sampling="exact"``) against the anchor, one thread each, ``--repeats`` rounds with
ours and the anchor alternated so that the shared machine's load hits both alike. The ratio is
reported as the median of the per-round ratios and as the ratio of the medians; the load
average (``os.getloadavg``) before and after is printed, since other users of the machine move
both sides.

Checks before timing: the result is finite, in [0, 1], float32, zero on empty pixels, and a
plane gives zero (bias 0). Peak memory: ``tracemalloc`` peak of one run at 4x4, 8x8 and 16x16
directions x steps on the first input (it must not grow with them).

``--multilayer``: instead, the cost of sampling more layers (``sample_layers`` 2 and 3 against
1, median of the per-round ratios) with the defaults otherwise (8 x 8; ``--steps`` for others,
directions = steps), on four built-in scenes at 160x120 and ``default`` at 640x480, peeled to
3 layers. ``--baseline REV`` also times the kernel of git revision ``REV``
(``ssao_ref/methods/hbao.py`` as it was there, loaded beside this one) in the same rounds, and
checks that its multi-layer output equals this one's bit for bit.

Run: ``python benchmarks/bench_hbao.py [--size 1024] [--repeats 7]
[--inputs default,grazing-floor,synthetic] [--multilayer [--steps 4,8,16] [--baseline HEAD]
[--only default@160x120,...] [--no-attenuation]]``
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import os
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from ssao_ref import builtin_scene, rasterize
from ssao_ref.methods.hbao import hbao
from ssao_ref.raster.depth import gbuffer_from_depth
from ssao_ref.scene.camera import Camera


def synthetic_depth(n: int) -> np.ndarray:
    """A seeded bumpy floor with boxes and a sky band: steps, slopes and empty pixels."""
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[:n, :n] / n
    z = 3.0 + 0.2 * np.sin(19 * xx) * np.cos(17 * yy) + 0.5 * yy
    for _ in range(20):
        x0, y0 = rng.random(2) * 0.9
        z[(xx > x0) & (xx < x0 + 0.08) & (yy > y0) & (yy < y0 + 0.08)] -= 0.15
    z[: n // 16] = np.inf
    return z.astype(np.float32)


def gbuffer_of(name: str, n: int):
    """The G-buffer of one benchmark input at n x n."""
    if name == "synthetic":
        return gbuffer_from_depth(synthetic_depth(n), Camera(n, n, fov_y_deg=60.0))
    scene = builtin_scene(name)
    return rasterize(scene.mesh, dataclasses.replace(scene.camera, width=n, height=n), layers=1)


def baseline_indices(n: int, directions: int, steps: int) -> list[np.ndarray]:
    rng = np.random.default_rng(2)
    yy, xx = np.mgrid[:n, :n]
    rot = rng.random((n, n)) * 2 * np.pi
    out = []
    for d in range(directions):
        c = np.cos(rot + 2 * np.pi * d / directions)
        s = np.sin(rot + 2 * np.pi * d / directions)
        for k in range(steps):
            t = (k + rng.random((n, n))) * 3.0
            x = np.clip(np.rint(xx + t * c), 0, n - 1)
            y = np.clip(np.rint(yy + t * s), 0, n - 1)
            out.append((y * n + x).astype(np.intp).ravel())
    return out


def run_baseline(src: np.ndarray, idx: list[np.ndarray], outs: list[np.ndarray]) -> None:
    for i, o in zip(idx, outs):
        np.take(src, i, out=o)


def seconds(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def check(gb, occ) -> None:
    depth = gb.depth[0]
    assert occ.dtype == np.float32 and occ.shape == depth.shape
    assert np.isfinite(occ).all() and occ.min() >= 0.0 and occ.max() <= 1.0
    assert (occ[~np.isfinite(depth)] == 0).all()


#: The inputs of ``--multilayer``: (scene, width, height).
MULTILAYER_INPUTS = (("default", 160, 120), ("colonnade", 160, 120), ("grazing-floor", 160, 120),
                     ("cornell-box", 160, 120), ("default", 640, 480))


def kernel_at(rev: str):
    """``hbao`` of ``ssao_ref/methods/hbao.py`` at git revision ``rev``, loaded as a sibling
    module of today's (its relative imports resolve to this package)."""
    root = Path(__file__).resolve().parent.parent
    source = subprocess.run(["git", "show", f"{rev}:ssao_ref/methods/hbao.py"], cwd=root,
                            check=True, capture_output=True, text=True).stdout
    name = "ssao_ref.methods._hbao_baseline"
    spec = importlib.util.spec_from_loader(name, loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "ssao_ref.methods"
    sys.modules[name] = module
    exec(compile(source, f"{rev}:ssao_ref/methods/hbao.py", "exec"), module.__dict__)
    return module.hbao


def multilayer_cost(repeats: int, steps_list, baseline: str | None, only=None,
                    attenuation: bool = True) -> None:
    """``sample_layers`` 2 and 3 against 1 on MULTILAYER_INPUTS (or those of ``only``, names
    ``scene@WxH``), hbao defaults otherwise."""
    old = kernel_at(baseline) if baseline else None
    print(f"hbao() defaults but directions = steps{'' if attenuation else ', attenuation off'}, "
          f"3 peeled layers; {repeats} rounds (2 at "
          "640x480 and beyond); time of sample_layers K over sample_layers 1 (median of the "
          "per-round ratios)" + (f"; 'before': the kernel of {baseline}" if old else ""))
    print("load average before: %.2f %.2f %.2f" % os.getloadavg())
    head = f"{'scene':>14s} {'size':>8s} {'steps':>5s} {'1 layer ms':>10s} {'2 layers':>9s} " \
           f"{'3 layers':>9s}"
    print(head + (f" {'2 before':>9s} {'3 before':>9s}" if old else ""))
    for name, w, h in MULTILAYER_INPUTS:
        if only and f"{name}@{w}x{h}" not in only:
            continue
        scene = builtin_scene(name)
        cam = dataclasses.replace(scene.camera, width=w, height=h)
        gb = rasterize(scene.mesh, cam, layers=3)
        rounds = repeats if w * h <= 160 * 120 else min(repeats, 2)
        for steps in steps_list:
            kw = dict(directions=steps, steps=steps, attenuation=attenuation)
            kernels = {(k, "new"): (hbao, k) for k in (1, 2, 3)}
            if old is not None:
                kernels.update({(k, "old"): (old, k) for k in (2, 3)})
                for k in (2, 3):  # the same answer, bit for bit
                    a, b = hbao(gb, sample_layers=k, **kw), old(gb, sample_layers=k, **kw)
                    assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), (name, k)
            times = {key: [] for key in kernels}
            for _ in range(rounds):  # alternate, so load changes hit all of them
                for key, (fn, k) in kernels.items():
                    times[key].append(seconds(
                        lambda fn=fn, k=k, gb=gb, kw=kw: fn(gb, sample_layers=k, **kw)))
            one = np.array(times[(1, "new")])
            ratio = {key: float(np.median(np.array(t) / one)) for key, t in times.items()}
            line = (f"{name:>14s} {f'{w}x{h}':>8s} {steps:5d} {np.median(one) * 1e3:10.1f} "
                    f"{ratio[(2, 'new')]:8.2f}x {ratio[(3, 'new')]:8.2f}x")
            if old is not None:
                line += f" {ratio[(2, 'old')]:8.2f}x {ratio[(3, 'old')]:8.2f}x"
            print(line, flush=True)
    print("goal: 3 layers <= 4x one layer" + (
        "; 'before' equals this kernel bit for bit (checked)" if old else ""))
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--inputs", default="default,grazing-floor,synthetic")
    ap.add_argument("--multilayer", action="store_true",
                    help="the cost of sample_layers 2 and 3 instead (MULTILAYER_INPUTS)")
    ap.add_argument("--steps", default="8",
                    help="--multilayer: comma list of steps (directions = steps)")
    ap.add_argument("--baseline", default=None,
                    help="--multilayer: also time the kernel of this git revision")
    ap.add_argument("--only", default=None,
                    help="--multilayer: comma list of scene@WxH of MULTILAYER_INPUTS")
    ap.add_argument("--no-attenuation", action="store_true",
                    help="--multilayer: attenuation off")
    args = ap.parse_args()
    if args.multilayer:
        multilayer_cost(args.repeats, [int(k) for k in args.steps.split(",")], args.baseline,
                        args.only.split(",") if args.only else None,
                        attenuation=not args.no_attenuation)
        return
    n = args.size
    names = args.inputs.split(",")
    print("load average before: %.2f %.2f %.2f" % os.getloadavg())

    # a plane facing the camera is open (bias 0)
    cam = Camera(n, n, fov_y_deg=60.0)
    flat = hbao(gbuffer_from_depth(np.full((n, n), 3.0, np.float32), cam), angle_bias_deg=0.0)
    assert np.abs(flat).max() < 1e-3, np.abs(flat).max()

    src = synthetic_depth(n)
    src[~np.isfinite(src)] = 0.0
    src = src.ravel()
    idx = baseline_indices(n, 8, 8)
    outs = [np.empty(n * n, np.float32) for _ in idx]
    run_baseline(src, idx, outs)  # warm-up: the first run pays the page faults of ``outs``

    print(f"{n}x{n}, hbao() defaults (8 directions x 8 steps, radius 0.5, sampling 'exact'), "
          f"one thread; anchor: 64 np.take gathers of {n * n} elements; {args.repeats} rounds")
    print(f"{'input':>14s} {'covered':>7s} {'R_px':>9s} {'mean occ':>8s} {'hbao s':>7s} "
          f"{'gathers s':>9s} {'ratio (median of rounds)':>24s} {'ratio of medians':>16s}")
    gbuffers = {}
    for name in names:
        gb = gbuffers[name] = gbuffer_of(name, n)
        occ = hbao(gb)
        check(gb, occ)
        depth = gb.depth[0]
        covered = np.isfinite(depth)
        r_px = 0.5 * gb.camera.focal_px / depth[covered]
        t_ours, t_base = [], []
        for _ in range(args.repeats):  # alternate, so load changes hit both
            t_ours.append(seconds(lambda gb=gb: hbao(gb)))
            t_base.append(seconds(lambda: run_baseline(src, idx, outs)))
        mo, mb = float(np.median(t_ours)), float(np.median(t_base))
        per_round = float(np.median(np.array(t_ours) / np.array(t_base)))
        print(f"{name:>14s} {covered.mean():7.2f} {np.percentile(r_px, 5):4.0f}-"
              f"{np.percentile(r_px, 95):<4.0f} {occ.mean():8.4f} {mo:7.3f} {mb:9.3f} "
              f"{per_round:23.2f}x {mo / mb:15.2f}x")
    print("R_px: 5th-95th percentile of the projected radius over covered pixels")
    print("goal: ratio <= 2.5x; bound: <= 4x on a rasterized built-in scene")
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())

    # -- peak memory does not grow with directions x steps
    gb = gbuffers[names[0]]
    for d, s in ((4, 4), (8, 8), (16, 16)):
        tracemalloc.start()
        hbao(gb, directions=d, steps=s)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"peak traced memory, {names[0]}, {d:2d} x {s:2d}: {peak / 2**20:7.1f} MiB")


if __name__ == "__main__":
    main()
