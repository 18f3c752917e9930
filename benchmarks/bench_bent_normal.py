"""What ``bent_normal=True`` costs the reference, and what it finds, on a built-in scene.

One process: the scene is rasterized once and traced once to warm the Embree scene cache, then
``reference_ao`` runs without and with ``bent_normal`` interleaved, ``--repeats`` times each;
the table gives the medians and the median of the per-pair ratios (the machine is shared: each
ratio compares runs made moments apart). It then reports the bent normals: their error bars
(median and 95th percentile, degrees), their angle to the surface normal, and a second seed
compared with :func:`ssao_ref.oracle.metrics.compare_bent_normals` (the reference against its
own noise: the fraction beyond 3 of the first seed's error bars).

Run: ``.venv/bin/python benchmarks/bench_bent_normal.py [--scene default] [--size 160 120]
[--samples 256] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import ssao_ref
from ssao_ref.oracle.metrics import compare_bent_normals


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="default")
    ap.add_argument("--size", type=int, nargs=2, default=(160, 120), metavar=("W", "H"))
    ap.add_argument("--samples", type=int, default=256)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)

    scene = ssao_ref.builtin_scene(args.scene).with_size(*args.size)
    gb = ssao_ref.rasterize(scene.mesh, scene.camera)
    kw = dict(samples=args.samples, seed=0)
    plain = ssao_ref.reference_ao(scene.mesh, gb, **kw)  # warm: BVH build, buffers
    times = {False: [], True: []}
    ratios = []
    for _ in range(args.repeats):
        pair = {}
        for bent in (False, True):
            t0 = time.perf_counter()
            res = ssao_ref.reference_ao(scene.mesh, gb, bent_normal=bent, **kw)
            pair[bent] = time.perf_counter() - t0
            times[bent].append(pair[bent])
        ratios.append(pair[True] / pair[False])
    # the benchmarked result is right: the same occlusion, unit bent normals where covered
    assert np.array_equal(res.occlusion, plain.occlusion)
    cov = np.isfinite(gb.depth[0])
    known = cov & (np.linalg.norm(res.bent_normal, axis=-1) > 0)
    assert np.allclose(np.linalg.norm(res.bent_normal[known], axis=-1), 1.0, atol=1e-12)

    rays = int(res.samples.sum())
    print(f"{args.scene} {args.size[0]}x{args.size[1]}, {args.samples} rays/px "
          f"({rays / 1e6:.1f}M rays), {args.repeats} runs each, interleaved")
    print(f"  without bent_normal: median {statistics.median(times[False]):.3f} s "
          f"({min(times[False]):.3f}-{max(times[False]):.3f})")
    print(f"  with bent_normal:    median {statistics.median(times[True]):.3f} s "
          f"({min(times[True]):.3f}-{max(times[True]):.3f})")
    print(f"  ratio with/without:  median {statistics.median(ratios):.3f} "
          f"({min(ratios):.3f}-{max(ratios):.3f})")

    se = res.bent_normal_stderr_deg[known]
    n = gb.normal[0][known].astype(np.float64)
    b = res.bent_normal[known]
    tilt = np.degrees(np.arctan2(np.linalg.norm(np.cross(n, b), axis=-1),
                                 np.einsum("ij,ij->i", n, b)))
    print(f"  covered pixels {int(cov.sum())}, with a direction {int(known.sum())}; error bar "
          f"median {np.median(se):.3f} deg, p95 {np.percentile(se, 95):.3f} deg, max "
          f"{se.max():.3f} deg")
    print(f"  angle bent normal to normal: median {np.median(tilt):.2f} deg, p95 "
          f"{np.percentile(tilt, 95):.2f} deg, max {tilt.max():.2f} deg")
    other = ssao_ref.reference_ao(scene.mesh, gb, bent_normal=True, samples=args.samples, seed=1)
    c = compare_bent_normals(other.bent_normal, res.bent_normal,
                             stderr_deg=res.bent_normal_stderr_deg, depth=gb.depth,
                             normal=gb.normal, camera=gb.camera)
    print("  seed 1 against seed 0 (compare_bent_normals):")
    print("    " + c.table().replace("\n", "\n    "))


if __name__ == "__main__":
    main()
