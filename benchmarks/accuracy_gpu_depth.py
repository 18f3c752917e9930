"""Accuracy: the mesh reference from depth buffers as GPUs write them, against the exact depth's.

For each built-in scene (rasterized at ``--size``) and each depth format, emulated
(:mod:`ssao_ref.testing.gpu_depth`: near clip, 1/256 px vertex snap, then the storage) and, where
a headless OpenGL is available, drawn by OpenGL (:mod:`ssao_ref.testing.gl_depth`), the buffer
is read with :func:`ssao_ref.gbuffer_from_depth` and traced with the mesh
(:func:`ssao_ref.reference_ao`, ``--samples`` rays). Printed per row:

- ``mismatch``: pixels whose depth matches no mesh surface within the format's bound;
- ``rmse``, ``>3se``: the reference against the exact depth's (the project's own rasterized
  G-buffer), and the fraction of pixels more than 3 combined standard errors apart;
- ``own pts rmse``, ``>0.3``: the same for the buffer's own unprojected points (what the
  reference traced before it found surfaces on the mesh), and its pixels more than 0.3 off.

``python benchmarks/accuracy_gpu_depth.py --size 320x240 --samples 64``
"""

from __future__ import annotations

import argparse
import dataclasses
import warnings

import numpy as np

from ssao_ref import builtin_scene, builtin_scene_names, gbuffer_from_depth, rasterize, reference_ao
from ssao_ref.reference.estimator import SurfaceMismatchWarning
from ssao_ref.testing.gl_depth import GL_FORMATS, gl_available, gl_depth
from ssao_ref.testing.gpu_depth import FORMATS, gpu_depth


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="320x240")
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--scenes", default=",".join(builtin_scene_names()))
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))
    sources = [("emulated", fmt) for fmt in FORMATS]
    if gl_available():
        sources += [("opengl", fmt) for fmt in GL_FORMATS]
    else:
        print("(no headless OpenGL here: emulated formats only)")
    print(f"mesh reference from GPU depth buffers, {w}x{h}, {args.samples} rays per pixel")
    print(f"{'scene':<16}{'source':<9}{'format':<18}{'mismatch':>9}{'rmse':>9}{'>3se':>8}"
          f"{'own pts rmse':>14}{'>0.3':>7}")
    for name in args.scenes.split(","):
        sc = builtin_scene(name)
        cam = sc.camera.resized(w, h)
        gb = rasterize(sc.mesh, cam)
        exact = reference_ao(sc.mesh, gb, samples=args.samples)
        for source, fmt in sources:
            if source == "emulated":
                g = gpu_depth(sc.mesh, cam, fmt)
                depth = g.depth
            else:
                g = gl_depth(sc.mesh, cam, fmt)
                depth = g.depth[::-1]  # read back bottom row first
            gg = gbuffer_from_depth(depth, cam, kind=g.kind, depth_bits=g.depth_bits)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", SurfaceMismatchWarning)
                ref = reference_ao(sc.mesh, gg, samples=args.samples)
            own = reference_ao(sc.mesh, dataclasses.replace(gg, depth_error=None),
                               samples=args.samples)
            c = np.isfinite(gb.depth[0]) & np.isfinite(gg.depth[0])
            se = np.hypot(ref.stderr, exact.stderr)[c]
            d = (ref.occlusion - exact.occlusion)[c]
            d_own = (own.occlusion - exact.occlusion)[c]
            print(f"{name:<16}{source:<9}{fmt:<18}{int(ref.mismatch.sum()):>9d}"
                  f"{np.sqrt(np.mean(d**2)):>9.4f}{np.mean(np.abs(d) > 3 * se):>8.2%}"
                  f"{np.sqrt(np.mean(d_own**2)):>14.4f}{int((np.abs(d_own) > 0.3).sum()):>7d}")


if __name__ == "__main__":
    main()
