"""Rasterizer speed against Embree primary rays, and peak memory.

    python benchmarks/bench_raster.py [--size 1024] [--repeat 15] [--memory-size 2048]

Scene: an icosphere of subdivision 6 (81,920 triangles) over a ground box (12): 81,932
triangles, the "about 100k" of the target. Baseline (the anchor): one primary ray per
pixel centre with embreex on 2 threads, ``output=1`` (face and distance: what exact visibility
needs). Reported: medians of interleaved runs (the order of the three alternates between
repeats, so that none always follows another) and the ratios ``rasterize(layers=1) / embree``
(target <= 1.5) and ``rasterize(layers=4) / rasterize(layers=1)`` (target <= 2), then the
peak traced memory of ``rasterize`` at ``--memory-size`` (target < 1.5 GB). The results are
checked against Embree before anything is timed.
"""

from __future__ import annotations

import argparse
import time
import tracemalloc

import numpy as np
import trimesh

from ssao_ref import Camera, rasterize
from ssao_ref.reference.raytrace import build_scene, first_hits
from ssao_ref.scene.meshes import concatenate


def scene():
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=1.0)
    ground = trimesh.creation.box(extents=(6.0, 0.2, 6.0))
    return concatenate([sphere, ground.apply_translation((0.0, -1.1, 0.0))])


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--memory-size", type=int, default=2048)
    args = ap.parse_args()
    mesh = scene()
    cam = Camera(args.size, args.size, eye=(0.0, 1.0, 3.5), target=(0.0, -0.3, 0.0))
    tscene = build_scene(mesh.vertices, mesh.faces)
    origin, dirs = cam.pixel_rays_world()
    dirs = dirs.reshape(-1, 3)
    origins = np.broadcast_to(origin, dirs.shape)

    # correctness first
    hits = first_hits(tscene, origins, dirs)
    gb = rasterize(mesh, cam)
    face = gb.face[0].ravel()
    covered = (face >= 0) | (hits.face >= 0)
    agree = float((face == hits.face)[covered].mean())
    assert agree >= 0.999, agree

    times = {"embree": [], "layers=1": [], "layers=4": []}
    runs = {
        "embree": lambda: first_hits(tscene, origins, dirs),
        "layers=1": lambda: rasterize(mesh, cam, layers=1),
        "layers=4": lambda: rasterize(mesh, cam, layers=4),
    }
    orders = [list(runs), list(runs)[::-1], ["layers=1", "embree", "layers=4"]]
    for i in range(args.repeat):
        for name in orders[i % len(orders)]:
            t = time.perf_counter()
            runs[name]()
            times[name].append(time.perf_counter() - t)
    med = {k: float(np.median(v)) for k, v in times.items()}
    print(f"{len(mesh.faces)} triangles, {args.size}x{args.size}, {covered.sum()} covered pixels, "
          f"face agreement with Embree {agree:.5f}")
    print(f"{'':<22}{'median ms':>10}")
    for k, v in med.items():
        print(f"{k:<22}{v * 1e3:>10.1f}")
    print(f"ratio layers=1 / embree(2 threads): {med['layers=1'] / med['embree']:.2f}  (target <= 1.5)")
    print(f"ratio layers=4 / layers=1:          {med['layers=4'] / med['layers=1']:.2f}  (target <= 2)")

    big = Camera(args.memory_size, args.memory_size, eye=(0.0, 1.0, 3.5), target=(0.0, -0.3, 0.0))
    for layers in (1, 4):
        tracemalloc.start()
        rasterize(mesh, big, layers=layers)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        print(f"peak traced memory at {args.memory_size}x{args.memory_size}, layers={layers}: "
              f"{peak / 2**30:.2f} GiB  (target < 1.5 GB)")


if __name__ == "__main__":
    main()
