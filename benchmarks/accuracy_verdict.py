"""Accuracy: the same-method verdict on correct and broken HBAO candidates.

On a built-in scene rasterized at ``--size`` (HBAO at ``--bias`` degrees, the other settings the
defaults), the spread of :func:`ssao_ref.hbao` over 8 seeds (0..7) judges:

- correct candidates: ssao-ref's HBAO with seeds 100-102 (outside the spread's), and an
  independent per-pixel random pattern (each pixel's value from one of 32 more seeds, drawn
  at random); with a headless OpenGL, the GLSL shader of :mod:`ssao_ref.testing.gl_hbao`
  on its own depth buffer and normals (its own per-pixel hash pattern);
- broken ones: the radius halved, the angle bias off by +-10 degrees, attenuation off, the
  image upside down.

Printed per candidate: the verdict, the fraction of pixels beyond 3 spreads and the allowed
fraction, the bias and how many error bars it is, and its RMSE to the spread's mean.

``python benchmarks/accuracy_verdict.py --scene default --size 160x120``
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import numpy as np

from ssao_ref import (
    builtin_scene,
    gbuffer_from_depth,
    hbao,
    hbao_spread,
    rasterize,
    same_method_verdict,
)
from ssao_ref.testing.gl_depth import gl_available


def _row(label, v, occ, spread):
    o = v.overall
    cov = spread.covered
    rmse = float(np.sqrt(np.mean((np.asarray(occ, np.float64) - spread.mean)[cov] ** 2)))
    print(f"{label:<34}{'consistent' if v.consistent else 'NOT':<12}{o.beyond_fraction:>8.2%}"
          f"{o.allowed_fraction:>9.2%}{o.bias:>+11.2e}{o.bias_sigmas:>+9.1f}{rmse:>9.4f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="default")
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--bias", type=float, default=30.0, help="angle_bias_deg of the settings")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    sc = builtin_scene(args.scene)
    cam = sc.camera.resized(w, h)
    settings = dict(angle_bias_deg=args.bias)
    gb = rasterize(sc.mesh, cam)
    spread = hbao_spread(gb, seeds=8, **settings)
    print(f"{args.scene} at {w}x{h}, HBAO defaults with angle_bias_deg={args.bias:g}; spread over "
          "seeds 0..7")
    print(f"{'candidate':<34}{'verdict':<12}{'beyond':>8}{'allowed':>9}{'bias':>11}{'err bars':>9}"
          f"{'rmse':>9}")

    def row(label, occ):
        _row(label, same_method_verdict(occ, spread, candidate_is="occlusion"), occ, spread)

    for seed in (100, 101, 102):
        row(f"ssao-ref, seed {seed}", hbao(gb, seed=seed, **settings))
    rng = np.random.default_rng(0)
    extra = np.stack([hbao(gb, seed=200 + k, **settings) for k in range(32)])
    pick = rng.integers(0, 32, size=(h, w))
    row("per-pixel random pattern", np.take_along_axis(extra, pick[None], 0)[0])
    broken = {
        "radius halved": dict(settings, radius=0.25),
        "bias +10 deg": dict(settings, angle_bias_deg=args.bias + 10),
        "bias -10 deg": dict(settings, angle_bias_deg=max(args.bias - 10, 0.0)),
        "attenuation off": dict(settings, attenuation=False),
    }
    for label, params in broken.items():
        row(label, hbao(gb, seed=100, **params))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        row("upside down", hbao(gb, seed=100, **settings)[::-1])
    if not gl_available():
        print("(no headless OpenGL here: the GLSL shader rows are left out)")
        return
    from ssao_ref.testing.gl_hbao import gl_hbao

    g = gl_hbao(sc.mesh, cam, seed=3, angle_bias_deg=args.bias)
    gg = gbuffer_from_depth(g.depth[::-1], cam, kind="window", depth_bits=24)
    normal = g.normal[::-1].astype(np.float32)
    normal[~np.isfinite(gg.depth[0])] = np.nan
    gg = dataclasses.replace(gg, normal=normal[None])
    spread = hbao_spread(gg, seeds=8, **settings)
    row("GLSL shader (OpenGL), its inputs", g.occlusion[::-1])
    for label, params in broken.items():
        occ = gl_hbao(sc.mesh, cam, seed=3, **{"angle_bias_deg": args.bias, **params}).occlusion
        row(f"GLSL shader, {label}", occ[::-1])


if __name__ == "__main__":
    main()
