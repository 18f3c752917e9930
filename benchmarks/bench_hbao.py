"""Benchmark: HBAO at 1024x1024, 8 directions x 8 steps, against its unavoidable gathers.

The anchor (issue 4): 64 ``np.take`` gathers of 1024*1024 indices each from a 1024x1024
float32 array, timed in the same process. The indices are the kernel's own kind of sample
pattern (per-pixel random direction sets, 8 jittered steps of ~3 px), built once. Both sides
are timed on the same number of threads (``--threads``, a comma list, default ``1,2``: the
kernel splits its tiles over a thread pool, the baseline splits its gathers over rows the same
way); medians of ``--repeats`` runs, ours and the baseline alternated so that the shared
machine's load hits both alike. The ratio is reported as the median of the per-round ratios
and as the ratio of the medians; the load average (``os.getloadavg``) before and after is
printed, since other users of the machine move both sides.

Checks before timing: the result is finite, in [0, 1], zero on empty pixels, and a plane gives
zero (bias 0). Peak memory: ``tracemalloc`` peak of one run at 4x4, 8x8 and 16x16
directions x steps (it must not grow with them).

Run: ``python benchmarks/bench_hbao.py [--size 1024] [--repeats 9] [--threads 1,2]``
"""

from __future__ import annotations

import argparse
import importlib
import os
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ssao_ref.camera import Camera
from ssao_ref.depth import gbuffer_from_depth
from ssao_ref.hbao import hbao

# the module (``import ssao_ref.hbao as m`` would give the function the package exports)
hbao_mod = importlib.import_module("ssao_ref.hbao")


def scene_depth(n: int) -> np.ndarray:
    """A seeded bumpy floor with boxes and a sky band: steps, slopes and empty pixels."""
    rng = np.random.default_rng(1)
    yy, xx = np.mgrid[:n, :n] / n
    z = 3.0 + 0.2 * np.sin(19 * xx) * np.cos(17 * yy) + 0.5 * yy
    for _ in range(20):
        x0, y0 = rng.random(2) * 0.9
        z[(xx > x0) & (xx < x0 + 0.08) & (yy > y0) & (yy < y0 + 0.08)] -= 0.15
    z[: n // 16] = np.inf
    return z.astype(np.float32)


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


def run_baseline(src: np.ndarray, idx: list[np.ndarray], outs: list[np.ndarray], threads: int):
    n = src.size
    parts = np.linspace(0, n, threads + 1).astype(int)

    def work(j):
        lo, hi = parts[j], parts[j + 1]
        for i, o in zip(idx, outs):
            np.take(src, i[lo:hi], out=o[lo:hi])

    if threads == 1:
        work(0)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(work, range(threads)))


def seconds(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--threads", default="1,2", help="comma list of thread counts")
    ap.add_argument("--radius", type=float, default=0.3)
    args = ap.parse_args()
    n = args.size
    thread_counts = [int(t) for t in args.threads.split(",")]
    print("load average before: %.2f %.2f %.2f" % os.getloadavg())
    cam = Camera(n, n, fov_y_deg=60.0)
    z = scene_depth(n)
    gb = gbuffer_from_depth(z, cam)

    # -- correctness checks on the benchmarked input (and the same result on any thread count)
    occ = hbao(gb, radius=args.radius)
    assert occ.dtype == np.float32 and occ.shape == (n, n)
    assert np.isfinite(occ).all() and occ.min() >= 0.0 and occ.max() <= 1.0
    assert (occ[~np.isfinite(z)] == 0).all()
    flat = hbao(gbuffer_from_depth(np.full((n, n), 3.0, np.float32), cam), radius=args.radius,
                angle_bias_deg=0.0)
    assert np.abs(flat).max() < 1e-3, np.abs(flat).max()
    r_px = args.radius * cam.focal_px / z[np.isfinite(z)]
    print(f"{n}x{n}, 8 directions x 8 steps, radius {args.radius} "
          f"(projected {r_px.min():.0f}-{r_px.max():.0f} px); mean occlusion {occ.mean():.4f}")

    src = z.copy()
    src[~np.isfinite(src)] = 0.0
    src = src.ravel()
    idx = baseline_indices(n, 8, 8)
    outs = [np.empty(n * n, np.float32) for _ in idx]

    print(f"{'threads':>7s} {'hbao median s':>13s} {'gathers median s':>16s} "
          f"{'ratio (median of rounds)':>24s} {'ratio of medians':>16s}")
    for threads in thread_counts:
        hbao_mod._THREADS = threads
        assert np.array_equal(hbao(gb, radius=args.radius), occ)
        t_ours, t_base = [], []
        for _ in range(args.repeats):  # alternate, so load changes hit both
            t_ours.append(seconds(lambda: hbao(gb, radius=args.radius)))
            t_base.append(seconds(lambda threads=threads: run_baseline(src, idx, outs, threads)))
        mo, mb = float(np.median(t_ours)), float(np.median(t_base))
        per_round = float(np.median(np.array(t_ours) / np.array(t_base)))
        print(f"{threads:7d} {mo:13.3f} {mb:16.3f} {per_round:23.2f}x {mo / mb:15.2f}x")
    print("target: ratio <= 2.5x")
    print("load average after: %.2f %.2f %.2f" % os.getloadavg())

    # -- peak memory does not grow with directions x steps
    for d, s in ((4, 4), (8, 8), (16, 16)):
        tracemalloc.start()
        hbao(gb, radius=args.radius, directions=d, steps=s)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"peak traced memory, {d:2d} x {s:2d}: {peak / 2**20:7.1f} MiB")


if __name__ == "__main__":
    main()
