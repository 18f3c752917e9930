"""Accuracy: GTAO (exact and XeGTAO's variant), HBAO+'s N.V estimator and HBAO on every
built-in scene, against the mesh reference of each one's own estimand; XeGTAO's difference from
exact per band; GTAO's bent normals against the reference's, in degrees.

Input: every built-in scene (``--scenes``) rasterized at ``--size`` (default 160x120, one
layer). Kernels at their defaults with radius 0.5: ``hbao`` 8x8 (bias 30, attenuation),
``gtao`` 4 slices x 8 steps per side, ``variant="exact"`` and ``"xegtao"``, ``hbao_plus`` 8x4.
References: ``reference_ao(mesh, gbuffer, **matching_reference(params, target="mesh"))``,
adaptive to a standard error of ``--stderr`` per pixel (default 0.01) with at most 4096 rays,
and for GTAO with ``bent_normal=True``.

Printed per scene:

- each kernel's RMSE and mean error (kernel - reference) over covered pixels
  (:func:`ssao_ref.compare`), and the reference's mean standard error;
- ``xegtao - exact`` per band of :data:`ssao_ref.oracle.metrics.BANDS` (mean and RMSE):
  what XeGTAO's published choices change, against the paper's GTAO at the same settings;
- the angle between GTAO's bent normal (both variants) and the reference's: median, 95th
  percentile, and the reference's median error bar (:func:`ssao_ref.compare_bent_normals`).

Run: ``python benchmarks/accuracy_families.py [--size 160x120] [--scenes a,b] [--stderr 0.01]``
"""

from __future__ import annotations

import argparse
import warnings

import numpy as np

import ssao_ref
from ssao_ref import (
    GTAOParams,
    HBAOParams,
    HBAOPlusParams,
    compare,
    compare_bent_normals,
    gtao,
    hbao,
    hbao_plus,
    matching_reference,
    rasterize,
    reference_ao,
)
from ssao_ref.oracle.metrics import BANDS, CandidateWarning
from ssao_ref.pipeline.graph import params_dict

RADIUS = 0.5
CAP = 4096


def _reference(scene, gb, params, stderr, bent=False):
    rp = params_dict(matching_reference(params, target="mesh"))
    rp.update(samples=CAP, target_stderr=stderr, bent_normal=bent)
    return reference_ao(scene.mesh, gb, **rp)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--scenes", default=",".join(ssao_ref.builtin_scene_names()))
    ap.add_argument("--stderr", type=float, default=0.01)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.lower().split("x"))
    print(f"radius {RADIUS}; references adaptive to {args.stderr} per pixel (at most {CAP} "
          f"rays); every figure over covered pixels; scenes at {w}x{h}")
    for name in args.scenes.split(","):
        scene = ssao_ref.builtin_scene(name).with_size(w, h)
        gb = rasterize(scene.mesh, scene.camera)
        covered = np.isfinite(gb.depth[0])
        kernels = {  # label: (parameters, kernel)
            "hbao 8x8": (HBAOParams(radius=RADIUS), hbao),
            "gtao exact 4x8": (GTAOParams(radius=RADIUS), gtao),
            "gtao xegtao 4x8": (GTAOParams(radius=RADIUS, variant="xegtao"), gtao),
            "hbao_plus 8x4": (HBAOPlusParams(radius=RADIUS), hbao_plus),
        }
        refs = {}
        print(f"\n== {name} ({int(covered.sum())} covered pixels)")
        print(f"{'kernel':<18}{'estimand':<22}{'RMSE':>8}{'mean':>9}{'ref stderr':>12}")
        out = {}
        for label, (params, kernel) in kernels.items():
            res = kernel(gb, **params_dict(params))
            occ = getattr(res, "occlusion", res)
            out[label] = res
            est = matching_reference(params)
            key = (est.weighting, est.falloff)
            if key not in refs:
                refs[key] = _reference(scene, gb, params, args.stderr, bent=key[0] == "cosine"
                                       and key[1] == "none")
            ref = refs[key]
            c = compare(occ, ref.occlusion, depth=gb.depth[0], candidate_is="occlusion")
            print(f"{label:<18}{key[0] + ', ' + key[1]:<22}{c.rmse:>8.4f}{c.bias:>+9.4f}"
                  f"{float(ref.stderr[covered].mean()):>12.4f}")
        ex, xe = out["gtao exact 4x8"], out["gtao xegtao 4x8"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", CandidateWarning)
            d = compare(xe.occlusion, ex.occlusion, depth=gb.depth[0], normal=gb.normal[0],
                        camera=gb.camera, candidate_is="occlusion")
        print("xegtao - exact, per band (mean / RMSE): " + "; ".join(
            f"{b} {d.bands[b].bias:+.4f} / {d.bands[b].rmse:.4f} ({d.bands[b].pixels} px)"
            for b in BANDS if d.bands[b].pixels) + f"; all {d.bias:+.4f} / {d.rmse:.4f}")
        ref = refs[("cosine", "none")]
        for label in ("gtao exact 4x8", "gtao xegtao 4x8"):
            b = compare_bent_normals(out[label].bent_normal, ref.bent_normal,
                                     stderr_deg=ref.bent_normal_stderr_deg, depth=gb.depth[0],
                                     normal=gb.normal[0], camera=gb.camera)
            se = ref.bent_normal_stderr_deg[covered]
            print(f"bent normal, {label}: median {b.median_deg:.2f} deg, p95 {b.p95_deg:.2f} "
                  f"deg (reference error bar median {float(np.median(se)):.2f} deg)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
