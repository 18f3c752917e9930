"""Rays per second of ``reference_ao`` against raw embreex OCCLUDED queries on the same rays.

The scene is the built-in ``default`` scene subdivided twice (~100k triangles), rendered at
512 x 512. The baseline traces exactly the rays the reference traces (its own ray generator,
run once up front and stored as C-contiguous float32 arrays) with per-ray ``dists``, in chunks
of the same size, on the same 2-thread pool: the ratio measures what the reference adds around
Embree (ray generation, hit counting, setup, estimates).

Rows, all timed interleaved in one process (the machine is shared: each ratio compares runs
made moments apart, and the table shows medians with the spread of the ratios):

- ``tasks``: the reference's tracing tasks alone (generation + trace + counting);
- ``call``: the whole ``reference_ao`` call (G-buffer unpacking, setup, estimates), with the
  Embree scene cached from the previous call (:func:`ssao_ref.reference.raytrace.cached_scene`);
- ``cold call``: the same with the cache cleared first, so the BVH build (~0.1 s) counts;
- at ``samples=256`` (the default) the 65M rays are too many to store, so the baseline is the
  raw rate on the rays of ``--subset`` tasks spread over the image (every k-th task), and
  ``tasks`` runs those same tasks.

Cold mode (``--cold N``): ``N`` fresh subprocesses, each importing the package and building
the inputs, then timing the *first* ``reference_ao`` call (``--samples 64``: what the CLI and a
notebook cell pay, BVH build included); then raw embreex on the same mesh and the call's rays:
a fresh ``EmbreeScene`` built from the float32 vertices (BVH build and commit) and the rays
traced with ``OCCLUDED`` on the same 2-thread pool, run before and after a warm call. The
ratio is (raw build + trace, mean of the two runs) / (first call), medians over the
subprocesses. embreex is imported before the first call, so neither side pays its import.

Run: ``.venv/bin/python benchmarks/bench_reference.py [--samples 32] [--repeats 9]``,
``.venv/bin/python benchmarks/bench_reference.py --cold 7 --samples 64``
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
import subprocess
import sys
import time
import tracemalloc

import numpy as np

from ssao_ref.raster.rasterizer import rasterize
from ssao_ref.reference import estimator as ref
from ssao_ref.reference import rays, raytrace
from ssao_ref.scene.scenes import builtin_scene


def build_inputs(size: int):
    scene = builtin_scene("default")
    mesh = scene.mesh.subdivide().subdivide()
    camera = scene.camera.resized(size, size)
    gbuffer = rasterize(mesh, camera)
    return mesh, gbuffer


def reference_setup(mesh, gbuffer, samples):
    """The exact rays ``reference_ao`` traces (mesh target, layer 0), as its tasks."""
    prepared = ref.reference_rays(mesh, gbuffer, samples=samples)
    return prepared.setup.scene, prepared.setup, prepared.tasks


class Side:
    """A raw baseline and the reference's tasks on the same stored rays."""

    def __init__(self, scene, s, tasks):
        self.scene, self.s, self.tasks = scene, s, tasks
        self.rays = [rays.task_rays(s, *t) for t in tasks]  # fresh C-contiguous arrays
        self.tfars = [np.full(len(o), np.inf, dtype=np.float32) for o, _ in self.rays]
        self.n_rays = sum(len(o) for o, _ in self.rays)
        self._trace = functools.partial(rays.trace_task, s)

    def _raw_chunk(self, i):
        o, d = self.rays[i]
        return self.scene.embree.run(o, d, dists=self.tfars[i], query="OCCLUDED")

    def raw(self):
        return np.concatenate(list(raytrace.map_ordered(self._raw_chunk, range(len(self.rays)))))

    def run_tasks(self):
        for _part in raytrace.map_ordered(self._trace, self.tasks):
            pass

    def check(self, occlusion_of_points):
        """The reference's per-point estimate is the raw hit fraction of the same rays."""
        hits = self.raw() >= 0
        a = 0
        for pts, k0, k1 in self.tasks:
            assert k0 == 0, "one task per point block expected"
            size = self.s.replicates * (k1 - k0) * len(pts)
            block = hits[a : a + size].reshape(self.s.replicates, k1 - k0, len(pts))
            np.testing.assert_allclose(occlusion_of_points[pts], block.mean(axis=(0, 1)), atol=1e-12)
            a += size
        return sum(len(pts) for pts, _, _ in self.tasks)


def timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def cold_child(size: int, samples: int) -> dict:
    """One cold process: the first call, then raw embreex build + trace, a warm call, raw again.

    Nothing of the reference runs before the first call (a lazy import or a cold cache would
    show). The rays are made after it; the baseline is the mean of the raw runs on either side
    of the warm call (the machine is shared: load drifts within seconds).
    """
    from embreex import mesh_construction, rtcore_scene

    mesh, gbuffer = build_inputs(size)
    t0 = time.perf_counter()
    first = ref.reference_ao(mesh, gbuffer, samples=samples)
    t_first = time.perf_counter() - t0

    prepared = ref.reference_rays(mesh, gbuffer, samples=samples)
    stored = [rays.task_rays(prepared.setup, *t) for t in prepared.tasks]
    tfars = [np.full(len(o), np.inf, dtype=np.float32) for o, _ in stored]
    shift = prepared.setup.scene.shift
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int32)

    def raw():
        t0 = time.perf_counter()
        scene = rtcore_scene.EmbreeScene()
        local = np.ascontiguousarray(vertices - shift, dtype=np.float32)
        mesh_construction.TriangleMesh(scene, local, faces)
        scene.run(stored[0][0][:1], stored[0][1][:1], query="OCCLUDED")  # commit
        t_build = time.perf_counter() - t0
        hits = list(raytrace.map_ordered(
            lambda i: scene.run(stored[i][0], stored[i][1], dists=tfars[i], query="OCCLUDED"),
            range(len(stored))))
        return time.perf_counter() - t0, t_build, hits

    t_raw1, t_build, hits = raw()
    t0 = time.perf_counter()
    ref.reference_ao(mesh, gbuffer, samples=samples)
    t_warm = time.perf_counter() - t0
    t_raw2, _, _ = raw()
    # the stored rays are the call's: the estimates are their hit fractions
    covered = np.isfinite(gbuffer.depth[0])
    occ = first.occlusion[covered]
    n_rays = 0
    for (pts, k0, k1), h in zip(prepared.tasks, hits):
        block = (h >= 0).reshape(prepared.setup.replicates, k1 - k0, len(pts))
        np.testing.assert_allclose(occ[pts], block.mean(axis=(0, 1)), atol=1e-12)
        n_rays += h.size
    return {"first": t_first, "raw": 0.5 * (t_raw1 + t_raw2), "build": t_build, "warm": t_warm,
            "rays": n_rays}


def cold_main(args):
    runs = []
    for _ in range(args.cold):
        out = subprocess.run(
            [sys.executable, __file__, "--cold-child", "--size", str(args.size), "--samples",
             str(args.samples)], check=True, capture_output=True, text=True,
        ).stdout
        runs.append(json.loads(out.strip().splitlines()[-1]))
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    ratios = [r["raw"] / r["first"] for r in runs]
    warm_ratios = [r["raw"] / r["warm"] for r in runs]
    print(f"cold: {args.size}x{args.size}, samples={args.samples}, {int(med['rays'])} rays, "
          f"medians of {args.cold} fresh processes")
    print(f"  first reference_ao call          {med['first']:7.3f} s")
    print(f"  raw embreex build + trace        {med['raw']:7.3f} s (build {med['build']:.3f} s)")
    print(f"  warm reference_ao call           {med['warm']:7.3f} s")
    print(f"  first call vs raw build + trace  {statistics.median(ratios):7.2f} "
          f"({min(ratios):.2f}-{max(ratios):.2f})")
    print(f"  warm call vs raw build + trace   {statistics.median(warm_ratios):7.2f} "
          f"({min(warm_ratios):.2f}-{max(warm_ratios):.2f})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--subset", type=int, default=24, help="tasks of the samples=256 baseline")
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--cold", type=int, default=0, help="fresh processes of the first-call mode")
    ap.add_argument("--cold-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.cold_child:
        print(json.dumps(cold_child(args.size, args.samples)))
        return
    if args.cold:
        cold_main(args)
        return

    mesh, gbuffer = build_inputs(args.size)
    covered = np.isfinite(gbuffer.depth[0])
    n_pix = int(covered.sum())
    print(f"scene: {len(mesh.faces)} triangles, {args.size}x{args.size}, {n_pix} covered pixels, "
          f"{raytrace.THREADS} threads, {rays.DEFAULT_TUNING.task_rays} rays per task")

    small = Side(*reference_setup(mesh, gbuffer, args.samples))
    scene, s256, tasks256 = reference_setup(mesh, gbuffer, 256)
    # every k-th task: a subset spread over the image (ray cost varies across it)
    big = Side(scene, s256, tasks256[:: max(1, len(tasks256) // args.subset)])

    def call(samples):
        return ref.reference_ao(mesh, gbuffer, samples=samples)

    def cold_call():
        raytrace.clear_scene_cache()
        call(args.samples)

    # correctness: the estimates are the raw hit fractions of the stored rays, bit for bit
    small.check(call(args.samples).occlusion[covered])
    n_checked = big.check(call(256).occlusion[covered])
    print("check: reference_ao == raw hit fraction of the same rays (samples "
          f"{args.samples}: all pixels; 256: {n_checked} pixels of {len(big.tasks)} tasks)")

    # (key, label, function, rays, baseline key)
    runs = [
        ("raw", f"raw embreex OCCLUDED, samples={args.samples}", small.raw, small.n_rays, None),
        ("tasks", "  reference tasks (gen + trace)", small.run_tasks, small.n_rays, "raw"),
        ("call", "  reference_ao call (scene cached)", lambda: call(args.samples), small.n_rays, "raw"),
        ("cold", "  reference_ao call (cold: BVH build)", cold_call, small.n_rays, "raw"),
        ("raw256", f"raw embreex OCCLUDED, samples=256 ({len(big.tasks)} tasks)", big.raw,
         big.n_rays, None),
        ("tasks256", "  reference tasks (gen + trace)", big.run_tasks, big.n_rays, "raw256"),
        ("call256", "  reference_ao call, all pixels", lambda: call(256), n_pix * 256, "raw256"),
    ]
    wall = {k: [] for k, *_ in runs}
    cpu = {k: [] for k, *_ in runs}
    for _ in range(args.repeats):
        for key, _label, fn, n, _base in runs:
            w, c = timed(fn)
            wall[key].append(n / w)  # rays per second
            cpu[key].append(n / c)  # rays per CPU-second (all threads)
    print()
    print(f"{'':48s} {'Mrays/s':>8s} {'vs raw':>7s} {'(min-max)':>11s} {'CPU ratio':>9s}"
          f"   medians of {args.repeats} interleaved runs")
    for key, label, _fn, _n, base in runs:
        rate = statistics.median(wall[key]) / 1e6
        if base is None:
            print(f"{label:48s} {rate:8.2f} {1.0:7.2f}")
            continue
        ratios = [a / b for a, b in zip(wall[key], wall[base])]
        cpu_ratio = statistics.median(a / b for a, b in zip(cpu[key], cpu[base]))
        print(f"{label:48s} {rate:8.2f} {statistics.median(ratios):7.2f} "
              f"({min(ratios):.2f}-{max(ratios):.2f}) {cpu_ratio:9.2f}")

    # peak memory does not grow with samples (chunked tracing)
    del small, big
    peaks = {}
    for samples in (args.samples, 4 * args.samples):
        tracemalloc.start()
        call(samples)
        peaks[samples] = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    print()
    for k, v in peaks.items():
        print(f"peak traced memory, samples={k:5d}: {v:8.1f} MiB")


if __name__ == "__main__":
    main()
