"""The mesh reference from depth buffers drawn by a real OpenGL (Mesa's llvmpipe, headless).

Skipped where moderngl or a headless OpenGL driver is missing (``pip install moderngl``;
``apt-get install libegl1 libgl1-mesa-dri``). The buffers are read back bottom row first, as
``glReadPixels`` returns them, and read with ``flip_y`` like a user's readback.
"""

import math
import warnings

import numpy as np
import pytest

from ssao_ref import builtin_scene, builtin_scene_names, gbuffer_from_depth, rasterize, reference_ao
from ssao_ref.reference.estimator import SurfaceMismatchWarning
from ssao_ref.testing.gl_depth import GL_FORMATS, gl_available, gl_depth
from ssao_ref.testing.gpu_depth import max_silhouette_flips, silhouette_mask

pytestmark = pytest.mark.skipif(not gl_available(), reason="no moderngl or headless OpenGL here")

W, H = 96, 72
SAMPLES = 64
#: As in test_gpu_depth: |difference| / combined SE of two 8-replicate estimates is at most as
#: heavy-tailed as Student's t_7, P(|t_7| > 3) = 0.020.
T7_BEYOND_3 = 0.020


@pytest.fixture(scope="module", params=builtin_scene_names())
def scene(request):
    sc = builtin_scene(request.param)
    cam = sc.camera.resized(W, H)
    gb = rasterize(sc.mesh, cam)
    return sc, cam, gb, reference_ao(sc.mesh, gb, samples=SAMPLES)


@pytest.mark.parametrize("fmt", list(GL_FORMATS))
def test_gl_depth_gives_the_mesh_reference_of_the_exact_depth(scene, fmt):
    sc, cam, gb, exact = scene
    g = gl_depth(sc.mesh, cam, fmt)
    gg = gbuffer_from_depth(g.depth[::-1], cam, kind=g.kind, depth_bits=g.depth_bits)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SurfaceMismatchWarning)  # counted below
        ref = reference_ao(sc.mesh, gg, samples=SAMPLES)
    # OpenGL covers the pixels the project's rasterizer covers, up to silhouette flips
    covered = np.isfinite(gb.depth[0])
    flips = covered != np.isfinite(gg.depth[0])
    assert not (flips & ~silhouette_mask(gb.depth[0])).any()
    assert flips.sum() <= max_silhouette_flips(gb.depth[0], 1.0 / 256)
    both = covered & np.isfinite(gg.depth[0])
    diff = (ref.occlusion - exact.occlusion)[both]
    se = np.hypot(ref.stderr, exact.stderr)[both]
    allowed = T7_BEYOND_3 + 3.0 * math.sqrt(T7_BEYOND_3 * (1 - T7_BEYOND_3) / diff.size)
    assert np.mean(np.abs(diff) > 3.0 * se) <= allowed
    # a pixel matching no mesh surface is a silhouette flip, at most as many as a full snap
    # step (1/256 px) of every silhouette edge can make
    assert not (ref.mismatch & ~silhouette_mask(gb.depth[0])).any()
    assert ref.mismatch.sum() <= max_silhouette_flips(gb.depth[0], 1.0 / 256)
