"""Depth buffers rendered by a real OpenGL, for tests that hold the oracle against a GPU.

Needs ``moderngl`` (``pip install moderngl``) and a headless OpenGL 3.3 driver (Debian's Mesa
llvmpipe through EGL: ``apt-get install libegl1 libgl1-mesa-dri``); :func:`gl_available` says
whether both are there, so tests can skip where they are not.

:func:`gl_depth` draws a mesh with the camera's own projection (:attr:`Camera.ndc_from_eye`
times :attr:`Camera.eye_from_world`), depth-tested against a 24-bit depth attachment, and reads
back what a renderer would store, as ``glReadPixels`` returns it (bottom row first):

- ``"unorm24"``: the depth attachment itself (window depth, 1 where empty);
- ``"unorm16"``: ``gl_FragCoord.z`` written to a 16-bit UNORM colour target;
- ``"float32"``: ``gl_FragCoord.z`` written to an R32F target;
- ``"reversed_float32"``: reversed-Z window depth ``n (f - z) / (z (f - n))`` computed by the
  fragment shader in float32 (what a reversed-Z pipeline stores; 0 where empty);
- ``"linear_float32"``, ``"linear_float16"``: the eye depth ``-z_eye`` written to an R32F or
  R16F target, ``inf`` where empty.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene.camera import Camera
from ..scene.meshes import mesh_arrays
from .gpu_depth import GPUDepth

__all__ = ["gl_available", "gl_context", "gl_depth", "GL_FORMATS"]

#: name -> (kind, depth_bits, what the shader writes: 0 window, 1 linear, 2 reversed,
#: 3 the depth attachment, colour target dtype, its clear value)
GL_FORMATS = {
    "unorm24": ("window", 24, 3, None, 1.0),
    "unorm16": ("window", 16, 0, "nu2", 1.0),
    "float32": ("window", None, 0, "f4", 1.0),
    "reversed_float32": ("window_reversed", None, 2, "f4", 0.0),
    "linear_float32": ("linear", None, 1, "f4", math.inf),
    "linear_float16": ("linear", None, 1, "f2", math.inf),
}

_VERTEX = """
#version 330
uniform mat4 ndc_from_world;
uniform mat4 eye_from_world;
in vec3 position_world;
out float depth_eye;
void main() {
    depth_eye = -(eye_from_world * vec4(position_world, 1.0)).z;
    gl_Position = ndc_from_world * vec4(position_world, 1.0);
}
"""

_FRAGMENT = """
#version 330
uniform int mode;      // 0: window depth, 1: linear depth, 2: reversed-Z window depth
uniform float near;
uniform float far;     // 0 for an infinite far plane
in float depth_eye;
out vec4 value;
void main() {
    float v = gl_FragCoord.z;
    if (mode == 1) v = depth_eye;
    if (mode == 2) v = far > 0.0 ? near * (far - depth_eye) / (depth_eye * (far - near))
                                 : near / depth_eye;
    value = vec4(v, 0.0, 0.0, 1.0);
}
"""


def gl_context():
    """A headless OpenGL context (moderngl, EGL); release it when done."""
    import moderngl

    return moderngl.create_standalone_context(backend="egl")


def gl_available() -> bool:
    """Whether moderngl and a headless OpenGL context can be had here."""
    try:
        ctx = gl_context()
    except Exception:  # no moderngl, no EGL, no driver: each raises its own kind
        return False
    ctx.release()
    return True


def gl_depth(mesh, camera: Camera, fmt: str = "unorm24") -> GPUDepth:
    """The depth buffer OpenGL draws for ``mesh`` seen by ``camera``, bottom row first.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        World-space mesh.
    camera : Camera
        Its size, projection and pose.
    fmt : str
        One of :data:`GL_FORMATS`.

    Returns
    -------
    GPUDepth
        ``depth`` (H, W) float32 (row 0 the *bottom* of the image, as read back), and the
        ``kind`` and ``depth_bits`` to read it with.
    """
    if fmt not in GL_FORMATS:
        raise ValueError(f"fmt must be one of {', '.join(GL_FORMATS)}, got {fmt!r}")
    kind, bits, mode, dtype, clear = GL_FORMATS[fmt]
    vertices, faces = mesh_arrays(mesh)
    tri = np.ascontiguousarray(np.asarray(vertices, dtype=np.float32)[faces].reshape(-1, 3))
    ctx = gl_context()
    try:
        prog = ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)
        # GLSL matrices are column-major: the transpose's bytes
        prog["ndc_from_world"].write((camera.ndc_from_eye @ camera.eye_from_world).T.astype("f4").tobytes())
        prog["eye_from_world"].write(camera.eye_from_world.T.astype("f4").tobytes())
        prog["mode"].value = max(mode, 0) if mode != 3 else 0
        prog["near"].value = camera.near
        prog["far"].value = 0.0 if math.isinf(camera.far) else camera.far
        vao = ctx.vertex_array(prog, [(ctx.buffer(tri.tobytes()), "3f", "position_world")])
        size = (camera.width, camera.height)
        depth_tex = ctx.depth_texture(size)
        color = ctx.texture(size, 1, dtype=dtype or "f4")
        fbo = ctx.framebuffer(color_attachments=[color], depth_attachment=depth_tex)
        fbo.use()
        ctx.enable(ctx.DEPTH_TEST)
        fbo.clear(red=clear if dtype != "nu2" else 1.0, depth=1.0)
        vao.render()
        if mode == 3:
            raw = np.frombuffer(fbo.read(components=1, attachment=-1, dtype="f4"), dtype=np.float32)
        else:
            raw = np.frombuffer(fbo.read(components=1, dtype=dtype), dtype=np.dtype(dtype.lstrip("n")))
            if dtype == "nu2":
                raw = raw.astype(np.float64) / 65535.0
        depth = raw.reshape(camera.height, camera.width).astype(np.float32 if dtype != "f2" else np.float16)
        return GPUDepth(depth.copy(), kind, bits)
    finally:
        ctx.release()
