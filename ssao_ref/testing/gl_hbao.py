"""A GLSL HBAO shader run on a real OpenGL: an independent implementation to judge.

What a user brings to the oracle is a shader. This module is one, written for this project
from the lecture's slides (not from :mod:`ssao_ref.methods.hbao`'s code), run on Mesa's
llvmpipe through moderngl (:func:`ssao_ref.testing.gl_depth.gl_available`): a geometry pass
writes the 24-bit depth buffer and eye-space face normals (``cross(dFdx(P), dFdy(P))``, the
lecture's "use dFdx()/dFdy() functions on position"); a full-screen pass computes HBAO from the
depth buffer and the normals:

- the projected radius ``R_px = R f / z_P``, steps of ``R_px / steps``, ``directions``
  uniformly spaced directions rotated per pixel and the first step jittered, both from an
  integer hash of the pixel and ``seed`` (an independent random pattern per pixel, not a tile);
- each sample reads the nearest pixel's depth and moves it to the exact sample point along
  P's tangent plane (inverse depth is affine in screen space on a plane); samples outside the
  image, on empty pixels or outside the sphere (``|S - P| >= R``) are ignored;
- ``sin(theta_H) = H_z / |H|``, the tangent ``T`` of the normal's plane in the samples' slice,
  ``AO = sin(theta_H) - sin(min(theta_T + bias, 90 deg))``, ``WAO += W(r) (AO - AO_prev)`` on
  each rise with ``W(r) = 1 - r^2`` (or 1 without attenuation), the mean over directions
  clipped to [0, 1].

These are the choices :func:`ssao_ref.hbao` documents, so a correct shader at the same
settings is consistent with its spread over seeds (:func:`ssao_ref.oracle.verdict.hbao_spread`)
though its random pattern differs; a shader given other settings is not.

Everything is returned as ``glReadPixels`` gives it: bottom row first.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..scene.camera import Camera
from ..scene.meshes import mesh_arrays
from .gl_depth import gl_context

__all__ = ["GLHBAO", "gl_hbao"]

_GEOMETRY_VERTEX = """
#version 330
uniform mat4 ndc_from_world;
uniform mat4 eye_from_world;
in vec3 position_world;
out vec3 position_eye;
void main() {
    position_eye = (eye_from_world * vec4(position_world, 1.0)).xyz;
    gl_Position = ndc_from_world * vec4(position_world, 1.0);
}
"""

_GEOMETRY_FRAGMENT = """
#version 330
in vec3 position_eye;
out vec4 normal_out;
void main() {
    // the geometric normal from derivatives of the position, turned to face the eye
    vec3 n = normalize(cross(dFdx(position_eye), dFdy(position_eye)));
    if (dot(n, position_eye) > 0.0) n = -n;
    normal_out = vec4(n, 1.0);
}
"""

_QUAD_VERTEX = """
#version 330
in vec2 corner;
void main() { gl_Position = vec4(corner, 0.0, 1.0); }
"""

_HBAO_FRAGMENT = """
#version 330
uniform sampler2D depth_window;   // the 24-bit depth buffer, 1 where empty
uniform sampler2D normal_eye;
uniform vec2 size;                // W, H
uniform float pixel_size;         // eye units per pixel at depth 1
uniform float near;
uniform float far;                // 0: infinite
uniform float radius;
uniform float max_radius_px;      // 0: no clamp
uniform int directions;
uniform int steps;
uniform float bias_rad;
uniform bool attenuation;
uniform uint seed;
out vec4 occlusion_out;

const float PI = 3.14159265358979;

float linear_depth(ivec2 px) {
    float d = texelFetch(depth_window, px, 0).r;
    if (d >= 1.0) return 1.0 / 0.0;
    float z_ndc = 2.0 * d - 1.0;
    return far > 0.0 ? 2.0 * far * near / ((far + near) - (far - near) * z_ndc)
                     : 2.0 * near / (1.0 - z_ndc);
}

// the eye-space direction through screen point u (GL window coordinates), scaled to z = -1
vec3 ray(vec2 u) { return vec3((u - 0.5 * size) * pixel_size, -1.0); }

uint hash(uint x) {  // an integer mix (splitmix-style constants), per pixel and seed
    x ^= x >> 16; x *= 0x7feb352du; x ^= x >> 15; x *= 0x846ca68bu; x ^= x >> 16;
    return x;
}

void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    vec2 p = gl_FragCoord.xy;                       // the pixel centre
    float z_p = linear_depth(pix);
    if (isinf(z_p)) { occlusion_out = vec4(0.0); return; }
    vec3 P = ray(p) * z_p;
    vec3 N = texelFetch(normal_eye, pix, 0).xyz;
    float r_px = radius / (z_p * pixel_size);
    if (max_radius_px > 0.0) r_px = min(r_px, max_radius_px);
    if (r_px < 1.0) { occlusion_out = vec4(0.0); return; }
    float step_px = r_px / float(steps);
    uint h = hash(uint(pix.x) + 65536u * uint(pix.y) + 0x9e3779b9u * seed);
    float rotation = float(h & 0xffffu) / 65536.0 * 2.0 * PI / float(directions);
    float jitter = 1.0 - float(h >> 16) / 65536.0;  // in (0, 1]
    float n_dot_p = dot(N, P);
    float n_dot_d = dot(N, ray(p));
    if (abs(n_dot_d) < 1e-6 * length(ray(p))) n_dot_d = -1e-6 * length(ray(p));
    float total = 0.0;
    for (int i = 0; i < directions; ++i) {
        float phi = 2.0 * PI * float(i) / float(directions) + rotation;
        vec2 dir = vec2(cos(phi), sin(phi));
        // the tangent: d/dt of the tangent plane's point under p + t dir
        vec3 T = vec3(dir, 0.0) - ray(p) * dot(N, vec3(dir, 0.0)) / n_dot_d;
        float theta_t = asin(clamp(T.z / length(T), -1.0, 1.0)) + bias_rad;
        float sin_t = theta_t >= 0.5 * PI ? 1.0 : sin(theta_t);  // the bias capped at the zenith
        float wao = 0.0;
        float ao_prev = 0.0;
        for (int k = 1; k <= steps; ++k) {
            vec2 q = p + (float(k - 1) + jitter) * step_px * dir;
            ivec2 c = ivec2(floor(q));
            if (any(lessThan(c, ivec2(0))) || any(greaterThanEqual(c, ivec2(size)))) continue;
            float z_c = linear_depth(c);
            if (isinf(z_c)) continue;
            // move the read depth from the pixel centre to q along P's tangent plane
            float inv_z = 1.0 / z_c + dot(N, ray(q) - ray(vec2(c) + 0.5)) / n_dot_p;
            if (inv_z <= 0.0) continue;
            vec3 S = ray(q) / inv_z;
            vec3 H = S - P;
            float dist = length(H);
            if (dist >= radius || dist == 0.0) continue;
            float ao = H.z / dist - sin_t;
            if (ao > ao_prev) {
                float r = dist / radius;
                wao += (attenuation ? 1.0 - r * r : 1.0) * (ao - ao_prev);
                ao_prev = ao;
            }
        }
        total += wao;
    }
    occlusion_out = vec4(clamp(total / float(directions), 0.0, 1.0), 0.0, 0.0, 1.0);
}
"""


class GLHBAO(NamedTuple):
    """What the shader's two passes leave, read back bottom row first.

    Parameters
    ----------
    depth : (H, W) float32
        The 24-bit window depth (1 where empty).
    normal : (H, W, 3) float32
        Eye-space face normals (0 where empty).
    occlusion : (H, W) float32
        The shader's HBAO occlusion.
    """

    depth: np.ndarray
    """(H, W) float32: the 24-bit window depth (1 where empty)."""
    normal: np.ndarray
    """(H, W, 3) float32: eye-space face normals (0 where empty)."""
    occlusion: np.ndarray
    """(H, W) float32: the shader's HBAO occlusion."""


def gl_hbao(mesh, camera: Camera, *, radius=0.5, directions=8, steps=8, angle_bias_deg=30.0,
            attenuation=True, seed=0, max_radius_px=None) -> GLHBAO:
    """Draw ``mesh`` with OpenGL and run the GLSL HBAO shader on its depth buffer.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The world-space scene.
    camera : Camera
        The view (its projection and pose set the shader's uniforms).
    radius, directions, steps, angle_bias_deg, attenuation, max_radius_px
        As in :func:`ssao_ref.hbao` (same meanings and units).
    seed : int
        Seed of the shader's per-pixel hash (its own pattern, not :func:`ssao_ref.hbao`'s).

    Returns
    -------
    GLHBAO
        The read-back buffers, bottom row first (as ``glReadPixels`` returns them).
    """
    vertices, faces = mesh_arrays(mesh)
    tri = np.ascontiguousarray(np.asarray(vertices, dtype=np.float32)[faces].reshape(-1, 3))
    size = (camera.width, camera.height)
    ctx = gl_context()
    try:
        geo = ctx.program(vertex_shader=_GEOMETRY_VERTEX, fragment_shader=_GEOMETRY_FRAGMENT)
        geo["ndc_from_world"].write((camera.ndc_from_eye @ camera.eye_from_world).T.astype("f4").tobytes())
        geo["eye_from_world"].write(camera.eye_from_world.T.astype("f4").tobytes())
        depth = ctx.depth_texture(size)
        depth.compare_func = ""  # read as values, not as a shadow comparison
        normal = ctx.texture(size, 3, dtype="f4")
        for tex in (depth, normal):
            tex.filter = (ctx.NEAREST, ctx.NEAREST)
        fbo = ctx.framebuffer(color_attachments=[normal], depth_attachment=depth)
        fbo.use()
        ctx.enable(ctx.DEPTH_TEST)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.vertex_array(geo, [(ctx.buffer(tri.tobytes()), "3f", "position_world")]).render()
        depth_data = np.frombuffer(fbo.read(components=1, attachment=-1, dtype="f4"), np.float32)
        normal_data = np.frombuffer(fbo.read(components=3, dtype="f4"), np.float32)

        prog = ctx.program(vertex_shader=_QUAD_VERTEX, fragment_shader=_HBAO_FRAGMENT)
        values = dict(size=size, pixel_size=camera.pixel_size, near=camera.near,
                      far=0.0 if math.isinf(camera.far) else camera.far, radius=float(radius),
                      max_radius_px=0.0 if max_radius_px is None else float(max_radius_px),
                      directions=int(directions), steps=int(steps),
                      bias_rad=math.radians(angle_bias_deg), attenuation=bool(attenuation),
                      seed=int(seed))
        for name, value in values.items():
            prog[name].value = value
        prog["depth_window"].value = 0
        prog["normal_eye"].value = 1
        depth.use(0)
        normal.use(1)
        out = ctx.texture(size, 1, dtype="f4")
        ofbo = ctx.framebuffer(color_attachments=[out])
        ofbo.use()
        ctx.disable(ctx.DEPTH_TEST)
        quad = np.array([-1, -1, 1, -1, -1, 1, 1, 1], dtype="f4")
        ctx.vertex_array(prog, [(ctx.buffer(quad.tobytes()), "2f", "corner")]).render(
            mode=ctx.TRIANGLE_STRIP)
        occ = np.frombuffer(ofbo.read(components=1, dtype="f4"), np.float32)
        h, w = camera.height, camera.width
        return GLHBAO(depth_data.reshape(h, w).copy(), normal_data.reshape(h, w, 3).copy(),
                      occ.reshape(h, w).copy())
    finally:
        ctx.release()
