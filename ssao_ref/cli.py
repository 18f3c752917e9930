"""The ``ssao-ref`` command line.

``ssao-ref render [SCENE] [--out DIR] [--size WxH] [--effects a,b,...] [--exr] [--quiet]``
renders a scene (a TOML file or a built-in name; default: the built-in ``default``) and writes
``DIR/result.npz``, ``DIR/report.json`` and PNG previews (``--exr``: ``DIR/result.exr`` too).
``ssao-ref reference --depth FILE --camera FILE ...`` runs the reference kernels on someone
else's depth buffer; ``ssao-ref compare CANDIDATE --reference DIR/result.npz ...`` judges an
AO image against a reference (``--key hbao_spread``, ``gtao_spread``, ``hbao_plus_spread``: the
same-method verdict); ``ssao-ref
explain [SCENE] --pixel X,Y ...`` traces one pixel through the specifications. ``ssao-ref
scenes`` lists the built-in scenes, ``ssao-ref effects`` the effects. Exit status: 0 on
success, 1 when ``compare --tolerance`` is exceeded or the candidate is not consistent with
the method of the spread, 2 on bad input (with a one-line message, no traceback, nothing written).
"""

from __future__ import annotations

import argparse
import re
import sys
import warnings
from pathlib import Path

import numpy as np

EXIT_TOLERANCE = 1
EXIT_BAD_INPUT = 2

#: The effects ``ssao-ref reference`` runs on a depth buffer from a file (one layer, no
#: rasterizer): the others need a mesh rasterized at several layers or resolutions.
REFERENCE_EFFECTS = ("reference", "hbao", "blur", "hbao_limit", "hbao_spread", "gtao",
                     "gtao_limit", "gtao_spread", "hbao_plus", "hbao_plus_limit",
                     "hbao_plus_spread", "compare")

#: The screen-space methods with a limit and a spread (``NAME_limit``, ``NAME_spread``) and a
#: same-method verdict (``compare --key NAME_spread``).
METHOD_EFFECTS = ("hbao", "gtao", "hbao_plus")


def _one_line(message: str) -> str:
    """The message on one line: line breaks and other control characters (a key of a scene
    file may hold any) are shown escaped, as ``\\n`` or ``\\x1c``."""
    return "".join(
        ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
        for ch in message
    )


def _parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"--size must look like WIDTHxHEIGHT (e.g. 640x480), got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    if w < 1 or h < 1:
        raise ValueError(f"--size must be positive, got {text!r}")
    return w, h


def _add_output_arguments(p: argparse.ArgumentParser) -> None:
    """``--out``, ``--exr``, ``--quiet``: the outputs of ``render`` and ``reference``."""
    p.add_argument("--out", default="out", help="output folder (default: ./out)")
    p.add_argument("--exr", action="store_true", help="also write result.exr (one channel per buffer)")
    p.add_argument("--quiet", action="store_true", help="no progress bars or summary")


def _build_parser() -> argparse.ArgumentParser:
    # argparse reports bad arguments in one line after the usage and exits with 2 (EXIT_BAD_INPUT)
    parser = argparse.ArgumentParser(
        prog="ssao-ref", description="Reference screen-space ambient occlusion."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene and write result.npz, report.json, PNGs")
    r.add_argument("scene", nargs="?", default="default", help="a scene file or a built-in name (default: default)")
    r.add_argument("--size", help="override the camera resolution, WIDTHxHEIGHT")
    r.add_argument("--effects", help="comma-separated effects to compute (default: the scene's own)")
    _add_output_arguments(r)

    f = sub.add_parser(
        "reference",
        help="run the reference kernels on your depth buffer",
        description="Run the reference kernels on a depth buffer from a file (through "
        "gbuffer_from_depth). Without --mesh the ray-traced reference traces the depth buffer's "
        "height field (target='heightfield').",
    )
    f.add_argument("--depth", required=True, help="the depth buffer (.npy, .npz, .exr, .pfm, .tiff, .png)")
    f.add_argument("--depth-key", help="array (.npz) or channel (.exr) of the depth")
    f.add_argument("--camera", required=True, help="camera file (TOML or JSON): width, height, "
                   "fov_y_deg, near, far, or a 4x4 projection with convention opengl|direct3d")
    f.add_argument("--normals", help="eye-space normals (H, W, 3) instead of normals from depth derivatives")
    f.add_argument("--kind", default="linear", help="depth kind: linear | eye_z | window | window_reversed (default: linear)")
    f.add_argument("--depth-bits", type=int, choices=(16, 24, 32),
                   help="a fixed-point (UNORM) window depth of that many bits (default: 16 for a "
                   "16-bit integer file, else as precise as the file's float type, float16 "
                   "included; 24-bit and float32 window depth agree)")
    f.add_argument("--empty", default="inf", choices=("inf", "far"),
                   help="linear depth: what marks an empty pixel besides inf (far: the camera's "
                   "far distance, a cleared linear buffer)")
    f.add_argument("--strict", action="store_true",
                   help="with --mesh: refuse a depth buffer with pixels that match no mesh "
                   "surface within the depth's rounding bound (default: flag them)")
    f.add_argument("--flip-y", action="store_true", help="the buffers have OpenGL's bottom-left origin "
                   "(glReadPixels into .npy, .exr, .tiff, .png; a .pfm is bottom-up by its format already)")
    f.add_argument("--effects", default="reference,hbao",
                   help=f"comma-separated, of {', '.join(REFERENCE_EFFECTS)} (default: reference,hbao)")
    f.add_argument("--params", help="TOML/JSON file with [effects.NAME] tables, as in scene files "
                   "(the camera file may hold them too; these replace its tables of the same name)")
    f.add_argument("--mesh", help="the world-space mesh the depth was rendered from (with --view)")
    f.add_argument("--view", help="TOML/JSON file with world_from_eye (4x4) or eye, target, up")
    _add_output_arguments(f)

    c = sub.add_parser(
        "compare",
        help="judge an AO image against a reference",
        description="Compare an AO image (or bent normals) with a reference result "
        "(result.npz of render or reference). Exit 0: compared (and within --tolerance, or "
        "consistent with the method of a NAME_spread key), 1: above --tolerance (or not "
        "consistent), 2: bad input. Without --tolerance or a spread key nothing fails: read "
        "the figures.",
    )
    c.add_argument("candidate", help="the AO image to judge (.npy, .npz, .exr, .pfm, .tiff, .png)")
    c.add_argument("--reference", required=True, help="DIR/result.npz (or DIR) of render or reference")
    c.add_argument("--key", default="reference_occlusion",
                   help="the reference array (default: reference_occlusion); hbao_spread, "
                   "gtao_spread, hbao_plus_spread: the same-method check, is the candidate that "
                   "method at the spread effect's settings (exit 1 when not); "
                   "reference_bent_normal: the candidate is a bent-normal image (H, W, 3), "
                   "judged in degrees (--tolerance: the RMS angle); gtao_spread_bent_normal: "
                   "the same-method check of a bent-normal image (exit 1 when not GTAO's at "
                   "the gtao_spread effect's settings)")
    c.add_argument("--candidate-key", help="array (.npz) or channel (.exr) of the candidate")
    c.add_argument("--candidate-is", default="visibility", help="visibility (1 - occlusion, default) | occlusion")
    c.add_argument("--flip-y", action="store_true", help="the candidate has OpenGL's bottom-left origin")
    c.add_argument("--tolerance", help="exit 1 when the RMSE is above this")
    c.add_argument("--out", help="write comparison.json, error_map.png, side_by_side.png here")
    c.add_argument("--quiet", action="store_true", help="no table")
    e = sub.add_parser(
        "explain",
        help="trace one pixel through the specifications (where your shader and the oracle part)",
        description="Trace one pixel through the plain specifications of the kernels asked for "
        "(--effects: HBAO, GTAO either variant, HBAO+'s N.V estimator, the multilayer effect, "
        "the blur, dual resolution's decision, the reference's rays), next to the fast kernel's "
        "value there: for HBAO per direction the samples, the depths read and moved, the angles, "
        "r, W(r), AO and the running WAO; for GTAO per slice the horizons and the integral; for "
        "the reference the rays and their hits. Prints the trace (pixels of the tables are (y, x)); "
        "with --out writes trace.json, and explain.png for hbao (each direction as a side view of "
        "the height field). The G-buffer is a scene rasterized (default: the built-in default) "
        "or your depth buffer (--depth --camera ..., as for reference).",
    )
    e.add_argument("scene", nargs="?", default="default", help="a scene file or a built-in name (default: default)")
    e.add_argument("--pixel", required=True, help="X,Y: column and row, row 0 at the top (as ssao-ref's pictures)")
    e.add_argument("--effects", default="hbao", help="comma-separated, of hbao, multilayer (the "
                   "effect of [effects.multilayer], by brute force over the layer choices), blur, "
                   "dual_resolution, gtao, hbao_plus, reference (default: hbao)")
    e.add_argument("--size", help="override the scene camera's resolution, WIDTHxHEIGHT")
    e.add_argument("--params", help="TOML/JSON file with [effects.hbao] / [effects.gtao] / "
                   "[effects.hbao_plus] / [effects.multilayer] / [effects.blur] / "
                   "[effects.dual_resolution] / [effects.reference] tables")
    e.add_argument("--depth", help="your depth buffer instead of a scene (with --camera, as for reference)")
    e.add_argument("--depth-key", help="array (.npz) or channel (.exr) of the depth")
    e.add_argument("--camera", help="camera file of --depth")
    e.add_argument("--normals", help="eye-space normals (H, W, 3) of --depth")
    e.add_argument("--kind", default="linear", help="depth kind of --depth (default: linear)")
    e.add_argument("--depth-bits", type=int, choices=(16, 24, 32), help="UNORM bits of --depth")
    e.add_argument("--empty", default="inf", choices=("inf", "far"), help="empty marker of a linear --depth")
    e.add_argument("--flip-y", action="store_true", help="--depth and --normals have OpenGL's bottom-left origin")
    e.add_argument("--mesh", help="the mesh of --depth (with --view), for the reference")
    e.add_argument("--view", help="the pose of --depth's camera (world_from_eye or eye, target, up)")
    e.add_argument("--out", help="write trace.json and explain.png here")
    e.add_argument("--quiet", action="store_true", help="no table")
    sub.add_parser("scenes", help="list the built-in scenes")
    sub.add_parser("effects", help="list the effects (render stages)")
    st = sub.add_parser(
        "study", add_help=False,
        help="what accuracy costs in time: sweep every method's cost knobs against a converged "
        "reference (ssao-ref study --help)",
    )
    st.add_argument("study_args", nargs=argparse.REMAINDER)
    return parser


def _load(scene_arg: str):
    from .scene.scenes import builtin_scene, builtin_scene_names, load_scene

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
    result = ssao_ref.render(scene, effects=effects, progress=progress)
    from .oracle.output import save_result

    written = save_result(result, args.out, exr=args.exr,
                          extra_report={"camera": _camera_dict(scene.camera)})
    if not args.quiet:
        print(f"scene {scene.name or args.scene!r}: {scene.camera.width}x{scene.camera.height}, "
              f"{len(scene.mesh.faces)} triangles")
        for run in result.report:
            print(f"  {run.name:<16} {run.seconds * 1e3:9.1f} ms  {run.params}")
        if "compare" in result.values:  # the verdict of every occlusion output
            estimands = _own_estimands(result)
            for name, comparison in result.values["compare"].comparisons.items():
                print(f"{name} against the reference:")
                if name in estimands:
                    print(f"  note: this reference is not {name}'s own estimand "
                          f"({estimands[name]}: matching_reference); the figures include the "
                          f"gap between the two")
                print("  " + comparison.table().replace("\n", "\n  "))
        print(f"wrote {len(written)} files to {args.out}")
    return 0


def _own_estimands(result) -> dict[str, str]:
    """The compared methods (``hbao``, ``gtao``, ``hbao_plus`` and their limits) whose own
    estimand (:func:`ssao_ref.matching_reference`) the render's reference is not: name -> that
    estimand in words."""
    import dataclasses

    from .oracle.metrics import matching_reference
    from .pipeline.graph import make_params
    from .pipeline.stages import PIPELINE

    runs = {run.name: run.params for run in result.report}
    ref = runs.get("reference")
    if ref is None:
        return {}
    out = {}
    for method in METHOD_EFFECTS:
        cls = PIPELINE.get(method).params
        for name in (method, f"{method}_limit"):
            if name not in runs:
                continue
            known = {f.name: runs[name][f.name] for f in dataclasses.fields(cls)
                     if f.name in runs[name]}
            own = matching_reference(make_params(cls, known, f"effects.{name}"))
            if (own.weighting, own.radius, own.falloff) != (
                    ref["weighting"], float(ref["radius"]), ref["falloff"]):
                out[name] = f"{own.weighting}, radius {own.radius:g}, falloff {own.falloff}"
    return out


def _effect_list(text: str, option: str) -> list[str]:
    names = [e.strip() for e in text.split(",") if e.strip()]
    if not names:
        raise ValueError(f"{option} names no effect: {text!r}")
    return names


def _effect_tables(path, *, only_effects: bool = True) -> dict:
    """The ``[effects.NAME]`` tables of a --params (or camera) file."""
    from .oracle.buffers import load_table

    data = load_table(Path(path), "--params" if only_effects else "camera")
    effects = data.get("effects", {})
    extra = [k for k in data if k != "effects"]
    if extra and only_effects:
        raise ValueError(f"--params {str(path)!r}: unknown key {extra[0]!r}; it holds [effects.NAME] tables")
    if not isinstance(effects, dict) or not all(isinstance(t, dict) for t in effects.values()):
        raise ValueError(f"--params {str(path)!r}: effects must be [effects.NAME] tables")
    return effects


def _with_normals(gbuffer, normals: np.ndarray, path: str):
    """The G-buffer with the user's normals (unit, turned to face the camera)."""
    from .oracle.metrics import NORMAL_BOUND_DEG, normals_check
    from .raster.depth import normal_error_bound_deg
    from .raster.gbuffer import GBuffer

    h, w = gbuffer.shape
    if normals.shape != (h, w, 3):
        raise ValueError(f"--normals {path!r} has shape {normals.shape}, the depth buffer needs {(h, w, 3)}")
    covered = np.isfinite(gbuffer.depth[0])
    n = normals.astype(np.float64)
    length = np.linalg.norm(n, axis=-1)
    valid = np.isfinite(length) & (length > 0)
    bad = covered & ~valid
    if bad.any():
        y, x = np.argwhere(bad)[0]
        # the normals' empty pixels against the depth's: upside down, or the depth misread
        upside = int((covered & ~np.flipud(valid)).sum())
        if upside < 0.5 * bad.sum():
            hint = ("; upside down they line up with the depth's covered pixels (only "
                    f"{upside} then): one of the two files is a bottom-up read-back and the "
                    "other is not; flip that one (np.flipud, or store both the same way for "
                    "--flip-y)")
        elif bad.sum() >= max(16, 0.01 * covered.sum()):  # not a stray zero normal or two
            hint = ("; the normals' empty pixels do not line up with the depth's: is the depth "
                    "read as the right kind (--kind window / window_reversed / linear) and "
                    "orientation (--flip-y)?")
        else:
            hint = ""
        raise ValueError(
            f"--normals {path!r}: {int(bad.sum())} covered pixel(s) have a zero or non-finite "
            f"normal; the first at [y={y}, x={x}]{hint}"
        )
    # texture-encoded, another space's axes, upside down: named against the depth's normals
    # (judged only where the depth's own storage leaves its normals accurate: not D16)
    reliable = normal_error_bound_deg(gbuffer) < NORMAL_BOUND_DEG
    normals_check(n, gbuffer.normal[0], covered, eye_from_world=gbuffer.camera.eye_from_world,
                  reliable=reliable, what=f"--normals {path!r}", stacklevel=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / length[..., None]
    dirs = gbuffer.camera.pixel_directions_eye(np.float64, writeable=False)
    flip = np.sum(n * dirs, axis=-1) > 0  # facing away from the eye: turn it (N . P < 0)
    n[flip] *= -1.0
    n[~covered] = np.nan
    return GBuffer(depth=gbuffer.depth, position=gbuffer.position,
                   normal=n[None].astype(gbuffer.dtype), face=gbuffer.face, camera=gbuffer.camera,
                   depth_error=gbuffer.depth_error)


def run_on_gbuffer(gbuffer, effects, tables=None, *, mesh=None, progress=False, strict=False):
    """Run the reference kernels on a one-layer G-buffer from a file, without the render graph.

    Parameters
    ----------
    gbuffer : GBuffer
        From :func:`ssao_ref.gbuffer_from_depth` (one layer).
    effects : sequence of str
        Of :data:`REFERENCE_EFFECTS`; ``blur`` brings ``hbao``, ``compare`` the ``reference``.
    tables : mapping of str to mapping, optional
        ``[effects.NAME]`` parameter tables, as in scene files.
    mesh : trimesh.Trimesh, optional
        The world-space mesh (the G-buffer's camera carries the pose): the reference traces it
        (``target="mesh"``); without it the reference traces the height field.

    Returns
    -------
    Result
        Arrays named as :func:`ssao_ref.render` names them, and a report of what ran; the
        ``compare`` entry's details hold :meth:`Comparison.to_dict` per occlusion output.

    Notes
    -----
    The reference is :func:`ssao_ref.matching_reference` of the first method asked for, of
    ``hbao``, ``gtao``, ``hbao_plus`` (for HBAO: uniform weighting, the same radius, quadratic
    falloff with attenuation; for GTAO: cosine weighting): the estimand the method's formula
    integrates. An ``[effects.reference]`` table sets the keys it gives and keeps the others
    (``bent_normal = true`` alone adds the bent normal to the same estimand). What a method
    converges to is its own limit (the ``NAME_limit`` effect); ``NAME_limit`` and
    ``NAME_spread`` take the ``[effects.NAME]`` table's settings unless they have tables of
    their own.

    Examples
    --------
    >>> import numpy as np
    >>> from ssao_ref import Camera, gbuffer_from_depth
    >>> gb = gbuffer_from_depth(np.full((12, 16), 2.0), Camera(16, 12))
    >>> r = run_on_gbuffer(gb, ["hbao", "compare"], {"reference": {"samples": 8}})
    >>> r.stages_run, float(r["reference_occlusion"].max())   # a plane: nothing occludes
    (('gbuffer', 'reference', 'hbao', 'compare'), 0.0)
    """
    import time
    from types import SimpleNamespace

    from .methods.bilateral import BlurParams, cross_bilateral
    from .methods.hbao import hbao
    from .oracle.metrics import compare_bent_result, compare_result, matching_reference
    from .pipeline.graph import Result, StageContext, StageRun, make_params, params_dict
    from .pipeline.stages import PIPELINE, GBufferOut
    from .reference.estimator import ReferenceParams, reference_ao

    tables = dict(tables or {})
    wanted = list(dict.fromkeys(effects))
    for name in list(wanted) + list(tables):
        if name not in REFERENCE_EFFECTS:
            import difflib

            table = name in tables and name not in wanted
            close = difflib.get_close_matches(name, REFERENCE_EFFECTS, n=1)
            if name in PIPELINE.stages:
                what = (f"{'[effects.' + name + ']' if table else 'effect ' + repr(name)} cannot "
                        "run on a depth buffer from a file (it needs the scene)")
            else:
                what = ((f"the table [effects.{name}]" if table else repr(name)) + " names no "
                        "effect" + (f" (did you mean {close[0]!r}?)" if close else ""))
            raise ValueError(f"{what}; known here: {', '.join(REFERENCE_EFFECTS)}")
    if "blur" in wanted and "hbao" not in wanted:
        wanted.insert(0, "hbao")
    occlusions = [e for e in wanted if e not in ("reference", "compare") and
                  not e.endswith("_spread")]
    if "compare" in wanted:
        if "reference" not in wanted:
            wanted.insert(0, "reference")
        if not occlusions:
            raise ValueError("effect 'compare' needs an occlusion to compare: add hbao (or blur, "
                             "hbao_limit, gtao, gtao_limit, hbao_plus, hbao_plus_limit)")
    # each method's settings: its own table (a limit's or spread's table adds to it)
    method_params = {}
    for m in METHOD_EFFECTS:
        stage = PIPELINE.get(m)
        mp = make_params(stage.params, tables.get(m), f"effects.{m}")
        if mp.layer != 0:
            raise ValueError(f"effects.{m}.layer must be 0 (a depth buffer from a file has one "
                             f"layer), got {mp.layer}")
        method_params[m] = mp
    hp = method_params["hbao"]
    bp = make_params(BlurParams, tables.get("blur"), "effects.blur")
    target_default = "mesh" if mesh is not None else "heightfield"
    # the estimand of the first method asked for; an [effects.reference] table sets the keys
    # it gives (bent_normal = true alone keeps the matching estimand)
    first = next((m for e in wanted for m in METHOD_EFFECTS
                  if e == m or e in (f"{m}_limit", f"{m}_spread")), "hbao")
    matched = matching_reference(method_params[first], target=target_default)
    rp = make_params(ReferenceParams, {**params_dict(matched), **tables.get("reference", {})},
                     "effects.reference")
    if rp.target == "mesh" and mesh is None:
        raise ValueError("effects.reference.target = 'mesh' needs the mesh: give --mesh and --view")
    if rp.layer != 0:
        raise ValueError(f"effects.reference.layer must be 0 (one layer), got {rp.layer}")

    arrays = {"depth": gbuffer.depth, "position": gbuffer.position, "normal": gbuffer.normal,
              "face": gbuffer.face}
    runs = [StageRun("gbuffer", {"source": "depth buffer"}, 0.0, tuple(arrays))]
    values = {"gbuffer": GBufferOut(gbuffer)}

    def timed(name, params, fn, outputs):
        t0 = time.perf_counter()
        value = fn()
        runs.append(StageRun(name, params_dict(params), time.perf_counter() - t0, outputs))
        return value

    order = [e for e in ("reference", "hbao", "blur") if e in wanted]
    for name in order:
        if name == "reference":
            names = ("reference_occlusion", "reference_stderr", "reference_samples")
            if rp.bent_normal:
                names += ("reference_bent_normal", "reference_bent_normal_stderr_deg")
            if rp.target == "mesh" and gbuffer.depth_error is not None:
                names += ("reference_mismatch", "reference_depth_offset")
            ref = timed("reference", rp, lambda: reference_ao(
                mesh, gbuffer, **{f: getattr(rp, f) for f in params_dict(rp)}, progress=progress,
                strict=strict), names)
            arrays.update(reference_occlusion=ref.occlusion, reference_stderr=ref.stderr,
                          reference_samples=ref.samples)
            if ref.bent_normal is not None:
                arrays.update(reference_bent_normal=ref.bent_normal,
                              reference_bent_normal_stderr_deg=ref.bent_normal_stderr_deg)
            if ref.mismatch is not None:
                arrays.update(reference_mismatch=ref.mismatch,
                              reference_depth_offset=ref.depth_offset)
            values["reference"] = SimpleNamespace(reference=ref)
        elif name == "hbao":
            occ = timed("hbao", hp, lambda: hbao(gbuffer, **params_dict(hp)), ("hbao_occlusion",))
            arrays["hbao_occlusion"] = occ
            values["hbao"] = SimpleNamespace(occlusion=occ, layer=0)
        else:
            blurred = timed("blur", bp, lambda: cross_bilateral(
                values["hbao"].occlusion, gbuffer.depth[0], **bp.filter_kwargs()), ("blurred_occlusion",))
            arrays["blurred_occlusion"] = blurred
            values["blur"] = SimpleNamespace(occlusion=blurred, layer=0)
    # the other methods, and each method's own limit and spread: the [effects.NAME] settings
    # unless their own table says otherwise (a user checks the settings of their shader once)
    staged = [(m, m, None) for m in METHOD_EFFECTS[1:]]
    staged += [(f"{m}_{k}", m, k) for m in METHOD_EFFECTS for k in ("limit", "spread")]
    for name, m, kind in staged:
        if name not in wanted:
            continue
        cls = PIPELINE.get(name).params
        base = params_dict(method_params[m])
        params = make_params(cls, {**base, **dict(tables.get(name) or {})} if kind else base,
                             f"effects.{name}")
        if params.layer != 0:
            raise ValueError(f"effects.{name}.layer must be 0 (one layer), got {params.layer}")
        # the stage's own run and outputs, on this G-buffer (no guard band: nothing to crop)
        stage = PIPELINE.get(name)
        t0 = time.perf_counter()
        value = stage.run(StageContext(scene=None, params=params,
                                       inputs={"gbuffer": GBufferOut(gbuffer)}))
        out = {o.name: o.get(value) for o in stage.outputs}
        out = {k: v for k, v in out.items() if v is not None}
        runs.append(StageRun(name, params_dict(params), time.perf_counter() - t0, tuple(out),
                             getattr(value, "report", {})))
        arrays.update(out)
        values[name] = value  # the limit has an occlusion: compare judges it too
    if "compare" in wanted:
        t0 = time.perf_counter()
        comparisons = {name: c.to_dict() for name, c in compare_result(values).items()}
        if values["reference"].reference.bent_normal is not None:
            comparisons.update({f"{name}_bent_normal": c.to_dict()
                                for name, c in compare_bent_result(values).items()})
        runs.append(StageRun("compare", {}, time.perf_counter() - t0, (), comparisons))
    return Result(arrays=arrays, report=tuple(runs), values=values)


def _depth_bits(args, stored) -> int | None:
    """The UNORM bits of a window depth file: ``--depth-bits``, or what an integer file holds
    (a 16-bit PNG is a D16 buffer); a contradiction or an 8-bit depth file is refused."""
    if args.kind not in ("window", "window_reversed") or stored.unorm_bits is None:
        return args.depth_bits
    if stored.unorm_bits == 8:
        raise ValueError(f"--depth {args.depth!r} holds 8-bit integers, which no GPU depth format "
                         "is; save the depth buffer as a 16-bit PNG, floats or .npy")
    if stored.unorm_bits == 16:
        if args.depth_bits not in (None, 16):
            raise ValueError(f"--depth {args.depth!r} holds 16-bit integers (a D16 buffer), not "
                             f"{args.depth_bits}-bit values: drop --depth-bits {args.depth_bits}")
        return 16
    return args.depth_bits


def _depth_inputs(args):
    """The G-buffer, the effect tables and the mesh (or None) of ``--depth --camera ...``,
    checked: what ``reference`` and ``explain`` read from someone else's buffers."""
    import trimesh

    from .oracle.buffers import read_camera, read_depth_stored, read_normals
    from .raster.depth import DEPTH_KINDS, gbuffer_from_depth

    if args.camera is None:
        raise ValueError("--depth needs --camera (the camera file it was rendered with)")
    if args.kind not in DEPTH_KINDS:
        raise ValueError(f"--kind must be one of {', '.join(DEPTH_KINDS)}; got {args.kind!r}")
    if (args.mesh is None) != (args.view is None):
        raise ValueError("--mesh and --view go together (the mesh is traced from the camera's pose)")
    camera = read_camera(args.camera, view=args.view)
    tables = _effect_tables(args.camera, only_effects=False)  # beside the camera, as in a scene
    if args.params:
        tables.update(_effect_tables(args.params))  # a table of --params replaces the camera file's
    stored = read_depth_stored(args.depth, key=args.depth_key, flip_y=args.flip_y)
    depth, depth_bits = stored.depth, _depth_bits(args, stored)
    args.depth_bits = depth_bits  # (recorded in report.json as used)
    if depth.ndim != 2:
        raise ValueError(
            f"--depth {args.depth!r} holds an array of shape {depth.shape}, not an image; the "
            f"camera file says {camera.width}x{camera.height}: save it as "
            f"(height, width) = ({camera.height}, {camera.width})"
            + (" (np.reshape of a flat readback, rows as stored)" if depth.size == camera.width * camera.height else "")
        )
    if depth.shape != camera.shape:
        raise ValueError(
            f"--depth {args.depth!r} is {depth.shape[1]}x{depth.shape[0]}, the camera file says "
            f"{camera.width}x{camera.height}"
        )
    try:
        gbuffer = gbuffer_from_depth(depth, camera, kind=args.kind, depth_bits=depth_bits,
                                     empty=args.empty)
    except ValueError as exc:
        raise ValueError(f"--depth {args.depth!r}: {exc}") from None
    if args.normals:
        gbuffer = _with_normals(gbuffer, read_normals(args.normals, flip_y=args.flip_y), args.normals)
    mesh = None
    if args.mesh:
        if not Path(args.mesh).is_file():
            raise ValueError(f"--mesh: no such file {args.mesh!r}")
        try:
            mesh = trimesh.load(args.mesh, force="mesh", process=False)
        except Exception as exc:  # trimesh raises many kinds
            raise ValueError(f"--mesh: cannot load {args.mesh!r}: {exc}") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ValueError(f"--mesh: {args.mesh!r} holds no triangles")
    return gbuffer, tables, mesh, camera


def _parse_pixel(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*,\s*(\d+)\s*", text or "")
    if not m:
        raise ValueError(f"--pixel must look like X,Y (column, row; e.g. 120,80), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _explain(args) -> int:
    import json

    from .methods.hbao import HBAOParams
    from .oracle.buffers import write_atomic
    from .oracle.explain import EXPLAINED, explain
    from .oracle.metrics import matching_reference
    from .oracle.output import remove_stale
    from .pipeline.graph import make_params, params_dict
    from .raster.rasterizer import rasterize

    x, y = _parse_pixel(args.pixel)
    effects = _effect_list(args.effects, "--effects")
    unknown = [e for e in effects if e not in EXPLAINED]
    if unknown:
        raise ValueError(f"--effects: explain traces {', '.join(EXPLAINED)}; got {unknown[0]!r}")
    if args.depth:
        ignored = [flag for flag, given in (("SCENE", args.scene != "default"),
                                           ("--size", args.size is not None)) if given]
        if ignored:
            raise ValueError(f"{' and '.join(ignored)} "
                             f"{'do' if len(ignored) > 1 else 'does'} not apply with --depth: "
                             "the depth buffer is the G-buffer, at its own size")
        gbuffer, tables, mesh, _ = _depth_inputs(args)
        where = f"depth buffer {args.depth!r}"
    else:
        if args.mesh or args.view:
            raise ValueError("--mesh and --view go with --depth (a scene has its own mesh and "
                             "camera)")
        scene = _load(args.scene)
        if args.size:
            scene = scene.with_size(*_parse_size(args.size))
        tables = {k: dict(v) for k, v in scene.effects.items()}
        if args.params:
            tables.update(_effect_tables(args.params))
        # (the multilayer effect's layers and guard band: explain rasterizes them itself)
        gbuffer = rasterize(scene.mesh, scene.camera)
        mesh = scene.mesh
        where = f"scene {scene.name or args.scene!r}"
    from .pipeline.stages import PIPELINE

    unknown_tables = [name for name in tables if name not in PIPELINE.stages]
    if unknown_tables:
        import difflib

        close = difflib.get_close_matches(unknown_tables[0], list(PIPELINE.stages), n=1)
        raise ValueError(f"the table [effects.{unknown_tables[0]}] names no effect"
                         + (f" (did you mean {close[0]!r}?)" if close else "")
                         + f"; effects: {', '.join(sorted(PIPELINE.stages))}")
    h, w = gbuffer.shape
    if not (0 <= x < w and 0 <= y < h):
        raise ValueError(f"--pixel {x},{y} is outside the {w}x{h} image (X in [0, {w - 1}], "
                         f"Y in [0, {h - 1}])")
    hp = make_params(HBAOParams, tables.get("hbao"), "effects.hbao")
    if "reference" in tables and not args.depth:  # the scene's estimand, as render traces it
        rp = dict(tables["reference"])
    else:  # the estimand of the (first) method explained, on the mesh; with a depth buffer
        # from a file an [effects.reference] table sets the keys it gives (as reference does)
        from .methods.gtao import GTAOParams
        from .methods.hbao_plus import HBAOPlusParams

        est = hp
        for name, cls in (("gtao", GTAOParams), ("hbao_plus", HBAOPlusParams)):
            if name in effects and "hbao" not in effects:
                est = make_params(cls, tables.get(name), f"effects.{name}")
                break
        rp = {**params_dict(matching_reference(est, target="mesh")), **tables.get("reference", {})}
    for key in ("target", "layer", "target_stderr"):
        rp.pop(key, None)
    if "reference" in effects and mesh is None:
        raise ValueError("--effects reference needs the mesh: give --mesh and --view with --depth")
    if "dual_resolution" in effects and mesh is None:
        raise ValueError("--effects dual_resolution needs the mesh: give --mesh and --view with --depth")
    e = explain(gbuffer, x=x, y=y, effects=effects, mesh=mesh, hbao_params=hp,
                reference_params=rp, blur_params=tables.get("blur"),
                dual_resolution_params=tables.get("dual_resolution"),
                gtao_params=tables.get("gtao"), hbao_plus_params=tables.get("hbao_plus"),
                multilayer_params=(tables.get("multilayer") or {}) if "multilayer" in effects
                else None)
    if not args.quiet:
        print(f"{where}, {w}x{h}:")
        print(e.table())
    if args.out:
        out = Path(args.out)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(f"cannot create output folder {str(out)!r}: {exc}") from None
        write_atomic(out / "trace.json", (json.dumps(e.to_dict(), indent=2, allow_nan=False)
                                          + "\n").encode())
        written = ["trace.json"]
        if "hbao" in effects:
            import io

            buf = io.BytesIO()
            e.figure().savefig(buf, format="png", dpi=110)
            write_atomic(out / "explain.png", buf.getvalue())
            written.append("explain.png")
        remove_stale(out, written, "explain")
        if not args.quiet:
            print(f"wrote {', '.join(written)} to {args.out}")
    return 0


def _reference(args) -> int:
    from .oracle.output import save_result

    effects = _effect_list(args.effects, "--effects")
    gbuffer, tables, mesh, camera = _depth_inputs(args)
    progress = not args.quiet and sys.stderr.isatty()
    result = run_on_gbuffer(gbuffer, effects, tables, mesh=mesh, progress=progress,
                            strict=args.strict)
    ref_run = next((r for r in result.report if r.name == "reference"), None)
    target = ref_run.params["target"] if ref_run else None
    extra = {
        "input": {
            "depth": str(args.depth),
            "kind": args.kind,
            "depth_bits": args.depth_bits,
            "empty": args.empty,
            "flip_y": bool(args.flip_y),
            "normals": str(args.normals) if args.normals else "from depth derivatives",
            "camera": _camera_dict(camera),
            "mesh": str(args.mesh) if args.mesh else None,
        },
        "camera": _camera_dict(camera),
        "reference_target": target,
    }
    if "reference_mismatch" in result.arrays:
        extra["reference_mismatch_pixels"] = int(result.arrays["reference_mismatch"].sum())
    written = save_result(result, args.out, exr=args.exr, extra_report=extra)
    if not args.quiet:
        print(f"depth buffer {args.depth!r} ({args.kind}): {camera.width}x{camera.height}, "
              f"{int(np.isfinite(gbuffer.depth).sum())} covered pixels")
        if target == "heightfield":
            print("  reference: traced the depth buffer's height field (target='heightfield'; "
                  "give --mesh and --view to trace the real mesh)")
        elif target == "mesh":
            print(f"  reference: traced the mesh {args.mesh!r}, each pixel's surface found on it")
            if "reference_mismatch" in result.arrays:
                bad = int(result.arrays["reference_mismatch"].sum())
                print(f"  {bad} pixel(s) match no mesh surface within the depth's rounding bound"
                      + (" (reference_mismatch; compare leaves them out)" if bad else ""))
        for run in result.report[1:]:
            print(f"  {run.name:<16} {run.seconds * 1e3:9.1f} ms  {run.params}")
        for m in METHOD_EFFECTS:
            if f"{m}_limit" in result.values:
                print(f"  {result.values[f'{m}_limit'].limit.summary()}")
        print(f"wrote {len(written)} files to {args.out}")
    return 0


def _camera_dict(camera) -> dict:
    """What a verdict needs of a camera (its view vectors), for report.json."""
    return {"width": camera.width, "height": camera.height, "fov_y_deg": camera.fov_y_deg,
            "near": camera.near, "far": camera.far if np.isfinite(camera.far) else "inf"}


def _spread_from_result(arrays, ref_path, method_name="hbao"):
    """The MethodSpread saved by the ``NAME_spread`` effect, rebuilt from result.npz and the
    report.json beside it (its parameters, the camera)."""
    import json

    from .oracle.verdict import METHODS, MethodSpread
    from .pipeline.graph import make_params
    from .raster.gbuffer import GBuffer
    from .scene.camera import Camera

    key = f"{method_name}_spread"
    need = (f"{key}_mean", f"{key}_spread", f"{key}_samples", "depth", "normal", "position")
    missing = [k for k in need if k not in arrays]
    if missing:
        raise ValueError(f"--reference {str(ref_path)!r} has no {', '.join(missing)}: run "
                         f"reference (or render) with the {key} effect for --key {key}")
    report_path = ref_path.parent / "report.json"
    cls = METHODS[method_name].params
    fields = {f for f in cls.__dataclass_fields__}
    try:
        report = json.loads(report_path.read_text())
        run = next(r for r in report["stages"] if r["name"] == key)
        cam = report["camera"]
        values = {k: v for k, v in run["params"].items() if k in fields}
        far = float("inf") if cam["far"] == "inf" else cam["far"]
        camera = Camera(cam["width"], cam["height"], fov_y_deg=cam["fov_y_deg"],
                        near=cam["near"], far=far)
    except (OSError, ValueError, KeyError, StopIteration, TypeError, AttributeError):
        raise ValueError(f"--key {key} needs the report.json beside {str(ref_path)!r} "
                         f"(with the {key} stage and the camera), written by the run that "
                         "wrote the result; it is missing or not such a report") from None
    params = make_params(cls, values, key)
    face = arrays.get("face")
    depth = arrays["depth"]
    gbuffer = GBuffer(depth=depth, position=arrays["position"], normal=arrays["normal"],
                      face=np.full(depth.shape, -1, np.int32) if face is None else face,
                      camera=camera)
    samples = arrays[f"{key}_samples"]
    return MethodSpread(mean=arrays[f"{key}_mean"], spread=arrays[f"{key}_spread"],
                        seeds=len(samples), params=params, samples=samples, gbuffer=gbuffer,
                        method=method_name, bent_samples=arrays.get(f"{key}_bent_normal"))


def _same_method(args, arrays, ref_path, candidate, tol, method_name="hbao") -> int:
    """``compare --key NAME_spread``: the same-method verdict, on the terminal, in
    verdict.json and in the exit status."""

    from .oracle.verdict import METHODS, same_method_verdict

    key = f"{method_name}_spread"
    title = METHODS[method_name].title
    if tol is not None:
        raise ValueError(f"--tolerance does not apply to --key {key} (the verdict has its "
                         "own, calibrated tests)")
    spread = _spread_from_result(arrays, ref_path, method_name)
    try:
        verdict = same_method_verdict(candidate, spread, candidate_is=args.candidate_is)
    except ValueError as exc:
        raise ValueError(f"compare {args.candidate!r} with {str(ref_path)!r}[{key}]: {exc}") from None
    return _report_verdict(
        args, ref_path, verdict,
        f"{args.candidate} ({args.candidate_is}) against {title} over {spread.seeds} seeds "
        f"({ref_path}[{key}]):", f"NOT consistent with {title} at these settings")


def _report_verdict(args, ref_path, verdict, heading: str, not_consistent: str) -> int:
    """A same-method verdict's ends: ``verdict.json`` (with --out), the table and the summary
    (unless --quiet), and the exit status: 1, with the first failed test on stderr, when not
    consistent."""
    import json

    from .oracle.buffers import write_atomic
    from .oracle.output import remove_stale

    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        data = {"candidate": str(args.candidate), "reference": str(ref_path), "key": args.key,
                **verdict.to_dict()}
        write_atomic(out / "verdict.json", json.dumps(data, indent=2, allow_nan=False).encode() + b"\n")
        remove_stale(out, [out / "verdict.json"], "compare")
    if not args.quiet:
        print(heading)
        print(verdict.table())
        print(verdict.summary())
        if args.out:
            print(f"wrote verdict.json to {args.out}")
    if not verdict.consistent:
        failed = verdict.failures()
        print(f"ssao-ref: {not_consistent}: {failed[0]}"
              + (f" (and {len(failed) - 1} more failed test(s))" if len(failed) > 1 else ""),
              file=sys.stderr)
        return EXIT_TOLERANCE
    return 0


def _same_method_bent(args, arrays, ref_path, tol) -> int:
    """``compare --key gtao_spread_bent_normal``: the bent-normal same-method verdict, on the
    terminal, in verdict.json and in the exit status."""

    from .oracle.bent_verdict import bent_normal_verdict
    from .oracle.buffers import read_normals

    key = args.key
    if tol is not None:
        raise ValueError(f"--tolerance does not apply to --key {key} (the verdict has its "
                         "own, calibrated tests)")
    if key not in arrays:
        raise ValueError(f"--reference {str(ref_path)!r} has no {key}: run reference (or "
                         "render) with the gtao_spread effect (it keeps the seeds' bent normals)")
    spread = _spread_from_result(arrays, ref_path, "gtao")
    candidate = read_normals(args.candidate, key=args.candidate_key, flip_y=args.flip_y)
    try:
        verdict = bent_normal_verdict(candidate, spread)
    except ValueError as exc:
        raise ValueError(f"compare {args.candidate!r} with {str(ref_path)!r}[{key}]: {exc}") from None
    return _report_verdict(
        args, ref_path, verdict,
        f"{args.candidate} (bent normals) against GTAO over {spread.seeds} seeds "
        f"({ref_path}[{key}]), angles to the seeds' mean direction in degrees:",
        "bent normals NOT consistent with GTAO's at these settings")


def _compare_bent(args, arrays, ref_path, tol) -> int:
    """``compare --key reference_bent_normal``: a bent-normal image against the reference's,
    in degrees; --tolerance bounds the RMS angle."""
    import json

    from .oracle.buffers import read_normals, write_atomic
    from .oracle.metrics import compare_bent_normals
    from .oracle.output import remove_stale

    if "reference_bent_normal" not in arrays:
        raise ValueError(f"--reference {str(ref_path)!r} has no reference_bent_normal: run the "
                         "reference with bent_normal = true in [effects.reference]")
    candidate = read_normals(args.candidate, key=args.candidate_key, flip_y=args.flip_y)
    try:
        result = compare_bent_normals(candidate, arrays["reference_bent_normal"],
                                      stderr_deg=arrays.get("reference_bent_normal_stderr_deg"),
                                      depth=arrays.get("depth"), normal=arrays.get("normal"),
                                      position=arrays.get("position"))
    except ValueError as exc:
        raise ValueError(f"compare {args.candidate!r} with {str(ref_path)!r}[{args.key}]: {exc}") from None
    if result.pixels == 0:
        raise ValueError(f"--reference {str(ref_path)!r} has no pixel with a bent normal to compare")
    passed = tol is None or result.rms_deg <= tol
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        data = {"candidate": str(args.candidate), "reference": str(ref_path), "key": args.key,
                "tolerance_deg": tol, "passed": passed, **result.to_dict()}
        write_atomic(out / "comparison.json",
                     json.dumps(data, indent=2, allow_nan=False).encode() + b"\n")
        remove_stale(out, [out / "comparison.json"], "compare")
    if not args.quiet:
        print(f"{args.candidate} (bent normals) against {ref_path}[{args.key}], in degrees:")
        print(result.table())
        if args.out:
            print(f"wrote comparison.json to {args.out}")
    if not passed:
        print(f"ssao-ref: RMS angle {result.rms_deg:.4g} deg is above the tolerance {tol:g}",
              file=sys.stderr)
        return EXIT_TOLERANCE
    return 0


def _parse_tolerance(text):
    if text is None:
        return None
    try:
        tol = float(text)
    except ValueError:
        raise ValueError(f"--tolerance must be a number (an RMSE), got {text!r}") from None
    if not (tol >= 0 and np.isfinite(tol)):
        raise ValueError(f"--tolerance must be a finite number >= 0, got {text!r}")
    return tol


def _compare(args) -> int:
    from .oracle.buffers import read_ao
    from .oracle.metrics import compare
    from .oracle.output import save_comparison
    from .reference.estimator import MOSTLY_MISMATCHED, SurfaceMismatchWarning

    tol = _parse_tolerance(args.tolerance)
    if args.candidate_is not in ("visibility", "occlusion"):
        raise ValueError(f"--candidate-is must be visibility or occlusion, got {args.candidate_is!r}")
    ref_path = Path(args.reference)
    if ref_path.is_dir():
        ref_path = ref_path / "result.npz"
    if not ref_path.is_file():
        raise ValueError(f"--reference: no such file {str(ref_path)!r}")
    try:
        loaded = np.load(ref_path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise ValueError("it holds one array, not the named arrays of a result.npz")
        with loaded as npz:
            arrays = {k: npz[k] for k in npz.files}
    except Exception as exc:  # not a zip, truncated, pickled objects
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if "allow_pickle" in why:
            why = "it holds Python objects (a pickle), not arrays"
        raise ValueError(f"--reference {str(ref_path)!r} is not a result.npz of render or "
                         f"reference: {why}") from None
    for m in METHOD_EFFECTS:
        if args.key in (f"{m}_spread", f"{m}_spread_mean"):
            candidate = read_ao(args.candidate, key=args.candidate_key, flip_y=args.flip_y)
            return _same_method(args, arrays, ref_path, candidate, tol, m)
    if args.key == "reference_bent_normal":
        return _compare_bent(args, arrays, ref_path, tol)
    if args.key == "gtao_spread_bent_normal":
        return _same_method_bent(args, arrays, ref_path, tol)
    if args.key not in arrays:
        raise ValueError(f"--reference {str(ref_path)!r} has no array {args.key!r}; it has: {', '.join(sorted(arrays))}")
    if not args.key.endswith("occlusion"):
        usable = sorted(k for k in arrays if k.endswith("occlusion"))
        raise ValueError(f"--key {args.key!r} is not an occlusion (an AO image is compared with an "
                         f"occlusion: {', '.join(usable) or 'none in this file'}; or a --key "
                         "NAME_spread, reference_bent_normal, gtao_spread_bent_normal)")
    reference = arrays[args.key]
    if reference.ndim == 3 and reference.shape[0] >= 1:
        reference = reference[0]
    stderr = arrays.get("reference_stderr") if args.key == "reference_occlusion" else None
    candidate = read_ao(args.candidate, key=args.candidate_key, flip_y=args.flip_y)
    depth = arrays.get("depth")
    left_out = 0
    if args.key.startswith("reference") and "reference_mismatch" in arrays and depth is not None:
        # pixels whose depth matches no mesh surface have no reference value to hold to
        mismatch = arrays["reference_mismatch"].astype(bool)
        left_out = int(mismatch.sum())
        depth = np.array(depth, dtype=np.float64)
        (depth[0] if depth.ndim == 3 else depth)[mismatch] = np.inf
    try:
        result = compare(candidate, reference, reference_stderr=stderr, depth=depth,
                         normal=arrays.get("normal"), position=arrays.get("position"),
                         candidate_is=args.candidate_is)
    except ValueError as exc:
        raise ValueError(f"compare {args.candidate!r} with {str(ref_path)!r}[{args.key}]: {exc}") from None
    if result.pixels == 0:
        if left_out:
            raise ValueError(
                f"--reference {str(ref_path)!r}: all {left_out} covered pixel(s) are left out, "
                "their depth matches no mesh surface (reference_mismatch): the depth buffer "
                "given to `ssao-ref reference` was read or rendered otherwise than described "
                "(its warning names the likely cause)")
        raise ValueError(f"--reference {str(ref_path)!r} has no covered pixel to compare")
    if left_out > MOSTLY_MISMATCHED * (left_out + result.pixels):
        warnings.warn(
            f"compare: {left_out} of {left_out + result.pixels} covered pixel(s) are left out, "
            f"their depth matches no mesh surface (reference_mismatch); the figures are over the "
            f"{result.pixels} others only: the depth buffer given to `ssao-ref reference` was "
            "read or rendered otherwise than described (its warning names the likely cause)",
            SurfaceMismatchWarning, stacklevel=2)
    passed = tol is None or result.rmse <= tol
    if args.out:
        if depth is None:
            covered = np.ones(reference.shape, bool)
        else:
            covered = np.isfinite(depth[0] if depth.ndim == 3 else depth)
        occ = 1.0 - candidate if args.candidate_is == "visibility" else candidate
        save_comparison(result, occ, reference, covered, args.out, extra={
            "candidate": str(args.candidate), "reference": str(ref_path), "key": args.key,
            "tolerance": tol, "passed": passed,
        })
    if not args.quiet:
        print(f"{args.candidate} ({args.candidate_is}) against {ref_path}[{args.key}]:")
        print(result.table())
        if left_out:
            print(f"left out {left_out} pixel(s) whose depth matches no mesh surface "
                  "(reference_mismatch)")
        if args.out:
            print(f"wrote comparison.json, error_map.png, side_by_side.png to {args.out}")
    if not passed:
        print(f"ssao-ref: RMSE {result.rmse:.6g} is above the tolerance {tol:g}", file=sys.stderr)
        return EXIT_TOLERANCE
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["study"]:  # its own parser (ssao_ref.study.run), its own --help
        from .study.run import main as study_main

        return study_main(argv[1:])
    parser = _build_parser()
    args = parser.parse_args(argv)
    # every warning of a command is one line on stderr ("ssao-ref: warning: ..."), once
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            return _run(args)
        finally:
            for message in dict.fromkeys(_one_line(str(w.message)) for w in caught):
                print(f"ssao-ref: warning: {message}", file=sys.stderr)


def _run(args) -> int:
    try:
        if args.command == "scenes":
            from .scene.scenes import builtin_scene, builtin_scene_names

            for name in builtin_scene_names():
                print(f"{name:<16} {builtin_scene(name).description}")
            return 0
        if args.command == "effects":
            from .pipeline.stages import PIPELINE

            for name, stage in sorted(PIPELINE.stages.items()):
                print(f"{name:<16} {stage.doc}")
            return 0
        if args.command == "reference":
            return _reference(args)
        if args.command == "explain":
            return _explain(args)
        if args.command == "compare":
            return _compare(args)
        return _render(args)
    except ValueError as exc:
        print(f"ssao-ref: error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print("ssao-ref: error: out of memory: the image size or a cost knob (directions, steps, "
              "slices, samples, layers, seeds) asks for more than this machine has; lower it",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:  # the reader of stdout went away (`| head`): nothing more to say
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)  # so that Python's flush at exit stays quiet
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # an output folder that cannot be written, a full disk
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"ssao-ref: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ssao-ref: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
