"""A real GLSL HBAO shader (ssao_ref.testing.gl_hbao, on Mesa's llvmpipe) against the verdict.

Skipped where moderngl or a headless OpenGL driver is missing. The shader's settings are the
ones the spread is made with, or one of them changed the way a port gets a convention wrong.
"""

import dataclasses
import warnings

import numpy as np
import pytest

from ssao_ref import builtin_scene, gbuffer_from_depth, hbao_spread, same_method_verdict
from ssao_ref.oracle.metrics import CandidateWarning
from ssao_ref.testing.gl_depth import gl_available
from ssao_ref.testing.gl_hbao import gl_hbao

pytestmark = pytest.mark.skipif(not gl_available(), reason="no moderngl or headless OpenGL here")

W, H = 160, 120
SETTINGS = dict(radius=0.5, directions=8, steps=8, angle_bias_deg=10.0, attenuation=True)


@pytest.fixture(scope="module")
def spread():
    """The spread on the shader's own inputs: its depth buffer and its normals."""
    sc = builtin_scene("default")
    cam = sc.camera.resized(W, H)
    g = gl_hbao(sc.mesh, cam, **SETTINGS)
    gb = gbuffer_from_depth(g.depth[::-1], cam, kind="window", depth_bits=24)
    normal = g.normal[::-1].astype(np.float32)
    normal[~np.isfinite(gb.depth[0])] = np.nan
    gb = dataclasses.replace(gb, normal=normal[None])
    return sc, cam, hbao_spread(gb, seeds=8, **SETTINGS)


def _shader(sc, cam, **changes):
    return gl_hbao(sc.mesh, cam, seed=7, **{**SETTINGS, **changes}).occlusion[::-1]


def test_a_correct_shader_is_consistent(spread):
    sc, cam, sp = spread
    for seed in (3, 11):
        occ = gl_hbao(sc.mesh, cam, seed=seed, **SETTINGS).occlusion[::-1]
        v = same_method_verdict(occ, sp, candidate_is="occlusion")
        assert v.consistent, v.summary()


@pytest.mark.parametrize("changes", [
    {"radius": 0.25},
    {"angle_bias_deg": 20.0},
    {"angle_bias_deg": 0.0},
    {"attenuation": False},
], ids=["radius halved", "bias +10", "bias -10", "no attenuation"])
def test_a_shader_with_another_convention_is_not(spread, changes):
    sc, cam, sp = spread
    v = same_method_verdict(_shader(sc, cam, **changes), sp, candidate_is="occlusion")
    assert not v.consistent, v.summary()


def test_an_upside_down_readback_is_not_and_is_named(spread):
    sc, cam, sp = spread
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        v = same_method_verdict(_shader(sc, cam)[::-1], sp, candidate_is="occlusion")
    assert not v.consistent
    assert v.orientation == "flipud"
    assert any(issubclass(w.category, CandidateWarning) for w in caught)
