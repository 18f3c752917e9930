"""Accuracy: the bent-normal verdict's false alarms and power, on every built-in scene.

On each built-in scene rasterized at ``--size`` (default 96x72), for GTAO 4 x 8 at radius 0.5
in both variants, ``--spreads`` spreads of 8 seeds each (:func:`ssao_ref.gtao_spread`, first
seeds 1000, 2000, ...) judge with :func:`ssao_ref.oracle.bent_verdict.bent_normal_verdict`:

- correct candidates: ssao-ref's GTAO bent normals with 3 seeds outside the spread's, and 2
  independent per-pixel random patterns (each pixel's vector from one of 16 more seeds,
  drawn at random): a false alarm is one of these called inconsistent;
- wrong ones (seed 5): the surface normal given as the bent normal, half the slices, half
  the steps, the radius 0.8x and 1.2x, the other variant, the vectors reversed.

Printed: per scene and variant the false alarms and which wrong candidates were caught
(against the first spread), then the totals.

``python benchmarks/accuracy_bent_verdict.py [--size 96x72] [--spreads 2]``
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import ssao_ref
from ssao_ref import builtin_scene, gtao, gtao_spread, rasterize
from ssao_ref.oracle.bent_verdict import bent_normal_verdict

SLIPS = ("surface normal", "half slices", "half steps", "radius 0.8x", "radius 1.2x",
         "other variant", "reversed")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="96x72")
    ap.add_argument("--spreads", type=int, default=2)
    ap.add_argument("--scenes", default=",".join(ssao_ref.builtin_scene_names()))
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    warnings.simplefilter("ignore")  # the slips' convention warnings
    radius = 0.5
    t0 = time.perf_counter()
    judged = alarms = 0
    caught = {s: 0 for s in SLIPS}
    tried = 0
    print(f"GTAO 4 x 8, radius {radius}, {w}x{h}; {args.spreads} spread(s) of 8 seeds per scene "
          "and variant")
    for name in args.scenes.split(","):
        sc = builtin_scene(name)
        gb = rasterize(sc.mesh, sc.camera.resized(w, h))
        for variant in ("exact", "xegtao"):
            kw = dict(radius=radius, slices=4, steps=8, variant=variant)
            extra = np.stack([gtao(gb, seed=300 + s, **kw).bent_normal for s in range(16)])
            rng = np.random.default_rng(7)
            correct = [gtao(gb, seed=s, **kw).bent_normal for s in (1, 2, 3)]
            for _ in range(2):
                pick = rng.integers(0, len(extra), size=gb.shape)
                correct.append(np.take_along_axis(extra, pick[None, ..., None], 0)[0])
            other = "xegtao" if variant == "exact" else "exact"
            wrong = {
                "surface normal": gb.normal[0],
                "half slices": gtao(gb, **{**kw, "slices": 2}, seed=5).bent_normal,
                "half steps": gtao(gb, **{**kw, "steps": 4}, seed=5).bent_normal,
                "radius 0.8x": gtao(gb, **{**kw, "radius": 0.8 * radius}, seed=5).bent_normal,
                "radius 1.2x": gtao(gb, **{**kw, "radius": 1.2 * radius}, seed=5).bent_normal,
                "other variant": gtao(gb, **{**kw, "variant": other}, seed=5).bent_normal,
                "reversed": -gtao(gb, seed=5, **kw).bent_normal,
            }
            fa = 0
            for k in range(args.spreads):
                sp = gtao_spread(gb, seeds=8, seed=1000 * (k + 1), **kw)
                bad = [not bent_normal_verdict(c, sp).consistent for c in correct]
                fa += sum(bad)
                judged += len(bad)
                if k == 0:
                    hit = [s for s in SLIPS if not bent_normal_verdict(wrong[s], sp).consistent]
                    for s in hit:
                        caught[s] += 1
                    tried += 1
            alarms += fa
            missed = [s for s in SLIPS if s not in hit]
            print(f"{name:<16}{variant:<8} false alarms {fa} of {len(correct) * args.spreads}; "
                  f"missed: {', '.join(missed) or 'none'}   ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
    print(f"false alarms: {alarms} of {judged} correct candidates")
    print("caught (of", tried, "scene-variants): "
          + ", ".join(f"{s} {caught[s]}" for s in SLIPS))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
