"""Benchmark: GTAO (4 slices x 8 steps per side) against HBAO (8 directions x 8 steps).

Both take 64 samples per pixel. Input: a built-in scene (``--scene``, default ``default``)
rasterized once at ``--size`` (default 1024x1024, one layer). ``gtao(gb, slices=4, steps=8)``
(``variant="exact"`` unless ``--variant``) and ``hbao(gb, directions=8, steps=8)``, both with
radius 0.5 and their other defaults, one thread each, ``--repeats`` rounds alternated so that
the shared machine's load hits all alike; GTAO twice: with its bent normals (the default) and
occlusion only (``bent_normal=False``: the same occlusion; HBAO computes occlusion only). Printed: the median time of each, the median of
the per-round ratios GTAO / HBAO and the ratio of the medians, and the load average before
and after. The target: ratio <= 1.

Checks before timing: GTAO's occlusion is float32, finite, in [0, 1], 0 on empty pixels; its
bent normals are unit on covered pixels and 0 on empty ones; a plane facing the camera gives
occlusion below 1e-3.

``--accuracy``: instead, the gap to the mesh reference (``reference_ao(mesh, gbuffer,
radius=0.5, weighting="cosine", falloff="none", bent_normal=True)``, ``--samples`` rays per
pixel) on built-in scenes (``--scenes``) rasterized at ``--size`` (use a small one, e.g.
128): for GTAO exact at converging settings (slices x steps 16 x 32 and 32 x 64) and for
xegtao at 4 x 8 (its own radius rule, 1.457 R). Printed per scene and setting: the mean
difference (GTAO - reference) and the RMSE of the occlusion over covered pixels, the
reference's mean standard error, and the median and 90th percentile angle between the bent
normals (degrees, pixels where the reference traced rays).

``--split``: where the time goes, from the same alternated rounds of GTAO 4 x 8, 4 x 1,
1 x 1 and HBAO 8 x 8, 8 x 1, 4 x 1 (medians): the cost of one step of every slice (direction)
``(T(.., 8) - T(.., 1)) / 7``, of one more slice with its one step (GTAO ``(T(4, 1) - T(1,
1)) / 3``; HBAO ``T(8, 1) - T(4, 1)``, a group of 4 directions) and the rest (fixed).

``--acos``: instead, the error of :func:`ssao_ref.methods.gtao.acos_float32` over every
float32 in [-1, 1] (about 2.1e9 values, in blocks; a few minutes), against float64
``np.arccos`` of the same input (itself within 1 float64 ulp): the largest ``|error| / (2**-24
acos(c))``, which :data:`ssao_ref.methods.gtao.ACOS_FLOAT32_ERROR` must bound.

Run: ``python benchmarks/bench_gtao.py [--size 1024] [--repeats 7] [--scene default]
[--variant exact] [--split]`` or ``python benchmarks/bench_gtao.py --accuracy --size 128
[--scenes default,corner,cornell-box] [--samples 512]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time

import numpy as np

from ssao_ref import builtin_scene, gbuffer_from_depth, rasterize, reference_ao
from ssao_ref.methods.gtao import ACOS_FLOAT32_ERROR, acos_float32, gtao
from ssao_ref.methods.hbao import hbao
from ssao_ref.scene.camera import Camera


def seconds(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def check(gb, res) -> None:
    depth = gb.depth[0]
    occ, bent = res.occlusion, res.bent_normal
    empty = ~np.isfinite(depth)
    assert occ.dtype == np.float32 and occ.shape == depth.shape
    assert np.isfinite(occ).all() and occ.min() >= 0.0 and occ.max() <= 1.0
    assert (occ[empty] == 0).all() and (bent[empty] == 0).all()
    lengths = np.linalg.norm(bent[~empty].astype(np.float64), axis=-1)
    assert np.all(np.abs(lengths - 1.0) < 1e-5), np.abs(lengths - 1.0).max()


def accuracy(n: int, names: list[str], samples: int) -> None:
    """The gap to the mesh reference (module docstring, ``--accuracy``)."""
    settings = [("exact 16x32", dict(slices=16, steps=32)),
                ("exact 32x64", dict(slices=32, steps=64)),
                ("xegtao 4x8", dict(slices=4, steps=8, variant="xegtao"))]
    print(f"{n}x{int(n * 3 / 4)}, radius 0.5; reference: weighting cosine, falloff none, "
          f"target mesh, {samples} rays per pixel")
    print(f"{'scene':>12s} {'setting':>12s} {'mean diff':>9s} {'RMSE':>7s} {'ref stderr':>10s} "
          f"{'bent med deg':>12s} {'bent p90 deg':>12s}")
    for name in names:
        scene = builtin_scene(name)
        cam = dataclasses.replace(scene.camera, width=n, height=int(n * 3 / 4))
        gb = rasterize(scene.mesh, cam, layers=1)
        ref = reference_ao(scene.mesh, gb, radius=0.5, samples=samples, weighting="cosine",
                           falloff="none", bent_normal=True)
        covered = np.isfinite(gb.depth[0])
        traced = covered & (np.linalg.norm(ref.bent_normal, axis=-1) > 0)
        for label, kw in settings:
            res = gtao(gb, radius=0.5, **kw)
            d = res.occlusion.astype(np.float64)[covered] - ref.occlusion[covered]
            b = res.bent_normal.astype(np.float64)[traced]
            r = ref.bent_normal[traced]
            cosang = np.clip(np.sum(b * r, axis=-1) / np.linalg.norm(b, axis=-1), -1.0, 1.0)
            ang = np.degrees(np.arccos(cosang))
            print(f"{name:>12s} {label:>12s} {d.mean():9.4f} {np.sqrt(np.mean(d * d)):7.4f} "
                  f"{ref.stderr[covered].mean():10.4f} {np.median(ang):12.2f} "
                  f"{np.percentile(ang, 90):12.2f}")


def acos_exhaustive(block: int = 1 << 22) -> None:
    """The error of ``acos_float32`` over every float32 in [-1, 1] (module docstring)."""
    top = int(np.float32(1.0).view(np.uint32))  # bit patterns 0 .. top: [0, 1]
    work = tuple(np.empty(block, np.float32) for _ in range(4))
    out = np.empty(block, np.float32)
    worst, at = 0.0, None
    for sign in (0, 1 << 31):
        for b0 in range(0, top + 1, block):
            bits = np.arange(b0, min(b0 + block, top + 1), dtype=np.uint32) | np.uint32(sign)
            c = bits.view(np.float32)
            k = len(c)
            r = acos_float32(c, out=out[:k], work=tuple(w[:k] for w in work))
            exact = np.arccos(c.astype(np.float64))
            with np.errstate(divide="ignore", invalid="ignore"):
                rel = np.abs(r - exact) / (2.0**-24 * exact)
            rel[exact == 0] = np.where(r[exact == 0] == 0, 0.0, np.inf)
            i = int(np.argmax(rel))
            if rel[i] > worst:
                worst, at = float(rel[i]), float(c[i])
    print(f"acos_float32 over every float32 in [-1, 1]: largest error {worst:.3f} * 2**-24 "
          f"* acos(c) (at c = {at!r}); the bound ACOS_FLOAT32_ERROR = {ACOS_FLOAT32_ERROR}")
    assert worst <= ACOS_FLOAT32_ERROR


def split(gb, variant: str, repeats: int) -> None:
    """Where the time goes (module docstring, ``--split``)."""
    runs = {"g48": lambda: gtao(gb, radius=0.5, slices=4, steps=8, variant=variant),
            "g41": lambda: gtao(gb, radius=0.5, slices=4, steps=1, variant=variant),
            "g11": lambda: gtao(gb, radius=0.5, slices=1, steps=1, variant=variant),
            "h88": lambda: hbao(gb, radius=0.5, directions=8, steps=8),
            "h81": lambda: hbao(gb, radius=0.5, directions=8, steps=1),
            "h41": lambda: hbao(gb, radius=0.5, directions=4, steps=1)}
    t = {k: [] for k in runs}
    for _ in range(repeats):
        for k, fn in runs.items():
            t[k].append(seconds(fn))
    m = {k: float(np.median(v)) for k, v in t.items()}
    g_step, h_step = (m["g48"] - m["g41"]) / 7, (m["h88"] - m["h81"]) / 7
    g_slice, h_group = (m["g41"] - m["g11"]) / 3, m["h81"] - m["h41"]
    print(f"gtao 4x8 {m['g48']:.3f} s: one step of the 4 slices {g_step:.4f} s (x8), one more "
          f"slice with its step {g_slice:.4f} s (its own work {g_slice - g_step / 4:.4f} s, x4), "
          f"fixed {m['g11'] - g_slice:.3f} s")
    print(f"hbao 8x8 {m['h88']:.3f} s: one step of the 8 directions {h_step:.4f} s (x8), one more "
          f"group of 4 with its step {h_group:.4f} s (its own work {h_group - h_step / 2:.4f} s, "
          f"x2), fixed {m['h41'] - h_group:.3f} s")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scene", default="default")
    ap.add_argument("--variant", default="exact")
    ap.add_argument("--accuracy", action="store_true",
                    help="the gap to the mesh reference instead (use --size 128)")
    ap.add_argument("--scenes", default="default,corner,cornell-box")
    ap.add_argument("--samples", type=int, default=512)
    ap.add_argument("--split", action="store_true", help="where the time goes (docstring)")
    ap.add_argument("--acos", action="store_true",
                    help="acos_float32's error over every float32 in [-1, 1] instead")
    args = ap.parse_args()
    n = args.size
    if args.acos:
        acos_exhaustive()
        return
    if args.accuracy:
        accuracy(n, args.scenes.split(","), args.samples)
        return
    print("load average before: %.2f %.2f %.2f" % os.getloadavg())

    cam = Camera(n, n, fov_y_deg=60.0)
    flat = gtao(gbuffer_from_depth(np.full((n, n), 3.0, np.float32), cam), slices=4, steps=8)
    assert np.abs(flat.occlusion).max() < 1e-3, np.abs(flat.occlusion).max()

    scene = builtin_scene(args.scene)
    gb = rasterize(scene.mesh, dataclasses.replace(scene.camera, width=n, height=n), layers=1)
    res = gtao(gb, radius=0.5, slices=4, steps=8, variant=args.variant)
    check(gb, res)
    only = gtao(gb, radius=0.5, slices=4, steps=8, variant=args.variant, bent_normal=False)
    assert only.bent_normal is None and np.array_equal(only.occlusion, res.occlusion)
    occ_h = hbao(gb, radius=0.5, directions=8, steps=8)

    def run_gtao():
        gtao(gb, radius=0.5, slices=4, steps=8, variant=args.variant)

    def run_gtao_occ():
        gtao(gb, radius=0.5, slices=4, steps=8, variant=args.variant, bent_normal=False)

    def run_hbao():
        hbao(gb, radius=0.5, directions=8, steps=8)

    if args.split:
        split(gb, args.variant, args.repeats)
        print("load average after: %.2f %.2f %.2f" % os.getloadavg())
        return

    t_g, t_o, t_h = [], [], []
    for _ in range(args.repeats):  # alternate, so load changes hit all alike
        t_g.append(seconds(run_gtao))
        t_o.append(seconds(run_gtao_occ))
        t_h.append(seconds(run_hbao))
    mg, mo, mh = float(np.median(t_g)), float(np.median(t_o)), float(np.median(t_h))
    per_round = float(np.median(np.array(t_g) / np.array(t_h)))
    per_round_o = float(np.median(np.array(t_o) / np.array(t_h)))
    covered = np.isfinite(gb.depth[0])
    print(f"{args.scene} rasterized at {n}x{n} ({covered.mean():.2f} covered), radius 0.5, one "
          f"thread, {args.repeats} alternated rounds")
    print(f"gtao(slices=4, steps=8, variant={args.variant!r}): median {mg:.3f} s, "
          f"mean occlusion {res.occlusion[covered].mean():.4f}")
    print(f"  occlusion only (bent_normal=False):         median {mo:.3f} s")
    print(f"hbao(directions=8, steps=8):                 median {mh:.3f} s, "
          f"mean occlusion {occ_h[covered].mean():.4f}")
    print(f"ratio gtao / hbao, with bent normals: {per_round:.2f}x (median of rounds), "
          f"{mg / mh:.2f}x (ratio of medians); target <= 1")
    print(f"ratio gtao / hbao, occlusion only:    {per_round_o:.2f}x (median of rounds), "
          f"{mo / mh:.2f}x (ratio of medians); target <= 1")
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())


if __name__ == "__main__":
    main()
