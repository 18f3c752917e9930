"""The ``ssao-ref`` command line.

``ssao-ref render [SCENE] [--out DIR] [--size WxH] [--effects a,b,...] [--quiet]`` renders a
scene (a TOML file or a built-in name; default: the built-in ``default``) and writes
``DIR/result.npz``, ``DIR/report.json`` and PNG previews. ``ssao-ref scenes`` lists the built-in
scenes, ``ssao-ref effects`` the effects. Exit status: 0 on success, 2 on bad input (with a
one-line message, no traceback).
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from pathlib import Path

EXIT_BAD_INPUT = 2


def _parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"--size must look like WIDTHxHEIGHT (e.g. 640x480), got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 1 or h < 1:
        raise ValueError(f"--size must be positive, got {text!r}")
    return w, h


def _build_parser() -> argparse.ArgumentParser:
    # argparse reports bad arguments in one line after the usage and exits with 2 (EXIT_BAD_INPUT)
    parser = argparse.ArgumentParser(
        prog="ssao-ref", description="Reference screen-space ambient occlusion."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene and write result.npz, report.json, PNGs")
    r.add_argument("scene", nargs="?", default="default", help="a scene file or a built-in name (default: default)")
    r.add_argument("--out", default="out", help="output folder (default: ./out)")
    r.add_argument("--size", help="override the camera resolution, WIDTHxHEIGHT")
    r.add_argument("--effects", help="comma-separated effects to compute (default: the scene's own)")
    r.add_argument("--quiet", action="store_true", help="no progress bars or summary")
    sub.add_parser("scenes", help="list the built-in scenes")
    sub.add_parser("effects", help="list the effects (render stages)")
    return parser


def _load(scene_arg: str):
    from .scene import builtin_scene, builtin_scene_names, load_scene

    if scene_arg in builtin_scene_names():
        return builtin_scene(scene_arg)
    path = Path(scene_arg)
    if path.suffix.lower() == ".toml" or path.exists():
        return load_scene(path)
    raise ValueError(
        f"{scene_arg!r} is neither a scene file nor a built-in scene "
        f"({', '.join(builtin_scene_names())})"
    )


def _render(args) -> int:
    import ssao_ref

    scene = _load(args.scene)
    if args.size:
        scene = scene.with_size(*_parse_size(args.size))
    effects = None
    if args.effects is not None:
        effects = [e.strip() for e in args.effects.split(",") if e.strip()]
        if not effects:
            raise ValueError(f"--effects names no effect: {args.effects!r}")
    progress = not args.quiet and sys.stderr.isatty()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = ssao_ref.render(scene, effects=effects, progress=progress)
    from .output import save_result

    written = save_result(result, args.out)
    for w in caught:
        print(f"ssao-ref: warning: {w.message}", file=sys.stderr)
    if not args.quiet:
        print(f"scene {scene.name or args.scene!r}: {scene.camera.width}x{scene.camera.height}, "
              f"{len(scene.mesh.faces)} triangles")
        for run in result.report:
            print(f"  {run.name:<16} {run.seconds * 1e3:9.1f} ms  {run.params}")
        print(f"wrote {len(written)} files to {args.out}")
    return 0


def main(argv=None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "scenes":
            from .scene import builtin_scene, builtin_scene_names

            for name in builtin_scene_names():
                print(f"{name:<16} {builtin_scene(name).description}")
            return 0
        if args.command == "effects":
            from .stages import PIPELINE

            for name, stage in sorted(PIPELINE.stages.items()):
                print(f"{name:<16} {stage.doc}")
            return 0
        return _render(args)
    except ValueError as exc:
        print(f"ssao-ref: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:  # an output folder that cannot be written, a full disk
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"ssao-ref: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ssao-ref: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
