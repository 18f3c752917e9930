"""The reference on every built-in scene: no pixel changes when its point moves off contact.

A pixel whose centre ray meets a crease or a corner is where a wrong ray origin shows (on
``cornell-box`` a wrong origin once put whole diagonals of pixels 0.25-0.5 too low). Each pixel's value at
its G-buffer point is compared with the value at the point moved ``1e-4`` of its depth towards
the eye (off every face through it, into the free segment to the eye), which no contact error
can affect.

The criterion: ``|a - b| <= 4 sqrt(se_a^2 + se_b^2)`` at every covered pixel. Both evaluations
use the same seed and pixel ids (common random numbers), so they trace the same directions and
differ only through the rays whose hit changes when the origin moves by ``1e-4`` of the depth:
their difference is far smaller than independent estimates' (whose 4-sigma exceedances would
be expected ~6e-5 per pixel, a few per 10^5 pixels). A contact error moves whole sectors of
the hemisphere (0.25-0.5) and is flagged; where both estimates are exact (every ray agrees,
stderr 0) any difference is flagged.
"""

import warnings

import numpy as np
import pytest

from ssao_ref.raster.gbuffer import GBuffer
from ssao_ref.raster.rasterizer import rasterize
from ssao_ref.reference.estimator import reference_ao
from ssao_ref.scene.scenes import builtin_scene, builtin_scene_names

MOVE_REL = 1e-4  # of the depth, towards the eye
K_SIGMA = 4.0


def moved_towards_eye(gb: GBuffer, rel: float) -> GBuffer:
    """The G-buffer with every point moved ``rel`` of its depth towards the eye (eye space:
    towards the origin, so a scaling of positions and depths)."""
    k = np.float32(1.0 - rel)
    return GBuffer(gb.depth * k, gb.position * k, gb.normal, gb.face, gb.camera)


@pytest.mark.slow
@pytest.mark.parametrize("name", builtin_scene_names())
@pytest.mark.parametrize("size", ["own", (160, 120)])
def test_reference_images_stable_off_contact(name, size):
    scene = builtin_scene(name)
    cam = scene.camera if size == "own" else scene.camera.resized(*size)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scenes with degenerate triangles warn; not the point
        gb = rasterize(scene.mesh, cam)
        moved = moved_towards_eye(gb, MOVE_REL)
        covered = np.isfinite(gb.depth[0])
        assert covered.sum() > 1000
        for radius in (0.5, np.inf):
            a = reference_ao(scene.mesh, gb, radius=radius, samples=64, seed=1)
            b = reference_ao(scene.mesh, moved, radius=radius, samples=64, seed=1)
            diff = np.abs(a.occlusion - b.occlusion)[covered]
            sigma = np.hypot(a.stderr, b.stderr)[covered]
            bad = diff > K_SIGMA * sigma
            assert not bad.any(), (
                f"{name} {cam.width}x{cam.height} R={radius}: {bad.sum()} pixels, worst "
                f"|diff| {diff[bad].max():.3f}"
            )
            # and no estimate strictly inside (0, 1) reports a zero error
            inside = (a.occlusion > 0) & (a.occlusion < 1)
            assert np.all(a.stderr[inside] > 0)
