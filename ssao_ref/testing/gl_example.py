"""The files a shader engineer brings to the oracle, made with a real OpenGL.

``python -m ssao_ref.testing.gl_example OUT [--scene default] [--size WxH] [--shader-params k=v,...]``
draws a built-in scene with OpenGL (:mod:`ssao_ref.testing.gl_hbao`), runs the GLSL HBAO shader
on its depth buffer and writes what a user has after ``glReadPixels``, each buffer straight to
a PFM file (PFM stores the bottom row first, as ``glReadPixels`` returns rows, so none needs a
flip):

- ``depth.pfm``: the 24-bit window depth (1 where empty);
- ``normals.pfm``: the geometry pass's eye-space normals;
- ``shader_ao.pfm``: the shader's *visibility* (``1 - occlusion``, what it would display);
- ``camera.toml``: the image size and the OpenGL projection matrix, row-major as written in
  maths (``P[3][2] = -1``);
- ``view.toml``: the camera's pose (``world_from_eye``);
- ``mesh.ply``: the scene's mesh in world space;
- ``params.toml``: the shader's settings as ``[effects.hbao]`` (the same table sets
  ``hbao_spread`` and ``hbao_limit``);
- ``wrong_radius_ao.pfm``: the same shader run with half the radius that ``params.toml``
  claims (a convention slip the same-method check must catch).

The README's "Check your shader" runs ``ssao-ref`` on these files; the repository ships them in
``data/examples/gl-default/``. ``--shader-params`` changes the shader's settings only (a
deliberately wrong shader: ``radius=0.25``), not ``params.toml``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..oracle.buffers import write_atomic, write_image
from ..scene.scenes import builtin_scene
from .gl_hbao import gl_hbao

__all__ = ["SHADER_PARAMS", "write_example", "main"]

#: The example shader's settings: the HBAO defaults but the bias, which a shader usually
#: keeps small (10 degrees: an N.V bias of sin(10 deg) = 0.17).
SHADER_PARAMS = {"radius": 0.5, "directions": 8, "steps": 8, "angle_bias_deg": 10.0,
                 "attenuation": True}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if not isinstance(v, str) else f'"{v}"'


def _matrix(rows) -> str:
    return "[\n" + "".join("  [" + ", ".join(f"{x:.17g}" for x in r) + "],\n" for r in rows) + "]"


def write_example(out, *, scene: str = "default", size=None, shader_params=None,
                  seed: int = 1) -> dict:
    """Write the example's files to ``out`` (module docstring); returns their paths by name.

    Parameters
    ----------
    out : str or Path
        The folder (created).
    scene : str
        A built-in scene.
    size : (int, int), optional
        ``(width, height)``; default the scene's.
    shader_params : mapping, optional
        Settings that the shader runs with instead of :data:`SHADER_PARAMS` (``params.toml``
        keeps the defaults: a shader that disagrees with what it claims).
    seed : int
        The shader's hash seed.
    """
    sc = builtin_scene(scene)
    cam = sc.camera if size is None else sc.camera.resized(*size)
    run = {**SHADER_PARAMS, **dict(shader_params or {})}
    g = gl_hbao(sc.mesh, cam, seed=seed, **run)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in ("depth.pfm", "normals.pfm", "shader_ao.pfm",
                                           "camera.toml", "view.toml", "mesh.ply", "params.toml")}
    # glReadPixels rows are bottom first, and so are a PFM file's: writing the rows as read
    # means handing write_image (which takes row 0 at the top) the image turned over
    write_image(paths["depth.pfm"], g.depth[::-1])
    write_image(paths["normals.pfm"], g.normal[::-1])
    write_image(paths["shader_ao.pfm"], 1.0 - g.occlusion[::-1])
    wrong = gl_hbao(sc.mesh, cam, seed=seed, **{**run, "radius": run["radius"] / 2})
    paths["wrong_radius_ao.pfm"] = out / "wrong_radius_ao.pfm"
    write_image(paths["wrong_radius_ao.pfm"], 1.0 - wrong.occlusion[::-1])
    proj = cam.ndc_from_eye
    write_atomic(paths["camera.toml"], (
        f"# the {cam.width}x{cam.height} OpenGL camera of the built-in scene {scene!r}\n"
        f"width = {cam.width}\nheight = {cam.height}\nconvention = \"opengl\"\n"
        f"projection = {_matrix(proj)}\n").encode())
    write_atomic(paths["view.toml"], (
        "# the camera's pose: eye space to world space, row-major\n"
        f"world_from_eye = {_matrix(cam.world_from_eye)}\n").encode())
    write_atomic(paths["mesh.ply"], sc.mesh.export(file_type="ply"))
    write_atomic(paths["params.toml"], (
        "# the shader's settings, in ssao-ref's names (the manual's tutorial: your shader's knobs)\n[effects.hbao]\n"
        + "".join(f"{k} = {_toml_value(v)}\n" for k, v in SHADER_PARAMS.items())).encode())
    return paths


def main(argv=None) -> int:
    """The command line: write the example files to ``OUT`` (the module docstring).

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``): ``OUT [--scene NAME] [--size WxH]
        [--shader-params k=v,...]``.

    Returns
    -------
    int
        The exit status, 0 (bad arguments exit through argparse with status 2).
    """
    ap = argparse.ArgumentParser(prog="python -m ssao_ref.testing.gl_example",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--scene", default="default")
    ap.add_argument("--size", help="WIDTHxHEIGHT (default: the scene's)")
    ap.add_argument("--shader-params", default="", help="k=v,... the shader runs with instead")
    args = ap.parse_args(argv)
    size = None
    if args.size:
        try:
            w, h = (int(v) for v in args.size.lower().split("x"))
        except ValueError:
            ap.error(f"--size must look like WIDTHxHEIGHT, got {args.size!r}")
        size = (w, h)
    over = {}
    for item in filter(None, args.shader_params.split(",")):
        k, _, v = item.partition("=")
        if k not in SHADER_PARAMS or not v:
            ap.error(f"--shader-params: {item!r} is not k=v with k one of {', '.join(SHADER_PARAMS)}")
        flag = {"true": True, "false": False}.get(v.lower())
        try:
            over[k] = flag if flag is not None else float(v)
        except ValueError:
            ap.error(f"--shader-params: {k}={v!r} is not a number, true or false")
        if k in ("directions", "steps"):
            over[k] = int(over[k])
    paths = write_example(args.out, scene=args.scene, size=size, shader_params=over)
    print(f"wrote {', '.join(p.name for p in paths.values())} to {args.out}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
