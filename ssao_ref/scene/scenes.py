"""Scenes: one world-space mesh, a camera, and the effects the scene calls for.

A scene file is TOML (read with :mod:`tomllib`)::

    name = "my-scene"                     # optional
    description = "..."                   # optional

    [camera]                              # every key optional: 640x480, else Camera's defaults
    width = 320
    height = 240
    eye = [0.0, 1.5, 4.0]
    target = [0.0, 0.5, 0.0]
    up = [0.0, 1.0, 0.0]
    fov_y_deg = 60.0
    near = 0.1
    far = 100.0

    [[mesh]]                              # one or more
    primitive = "box"                     # or file = "chair.obj" (relative to this file)
    extents = [4.0, 0.1, 4.0]
    scale = 1.0                           # a number or [sx, sy, sz]
    rotate_deg = [0.0, 30.0, 0.0]         # about x, then y, then z (degrees)
    translate = [0.0, -0.05, 0.0]

    [effects.gbuffer]                     # one table per effect, with its parameters
    layers = 2

Primitives and their parameters (defaults in brackets): ``box`` (``extents`` [1, 1, 1]),
``sphere`` (``radius`` [1], ``subdivisions`` [3]: an icosphere), ``plane`` (``size``
[1, 1]: a quad in the XZ plane facing +Y), ``cylinder`` (``radius`` [0.5], ``height`` [1],
``sections`` [32], axis along Y), ``capsule`` (``radius`` [0.5], ``height`` [1] between the
cap centres, axis along Y), ``torus`` (``major_radius`` [1], ``minor_radius`` [0.25],
``major_sections`` [32], ``minor_sections`` [16], lying in the XZ plane).
Every primitive is centred on the origin before its transform (scale, then rotate, then
translate). Unknown keys and wrong types are errors that name the key.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from .._validation import check_int, check_real
from ..pipeline.graph import make_params
from ..pipeline.stages import PIPELINE
from . import meshes
from .camera import Camera

__all__ = ["Scene", "load_scene", "parse_scene", "builtin_scene", "builtin_scene_names"]


@dataclass(frozen=True)
class Scene:
    """A world-space mesh, a camera and the effects (name -> parameter table) it calls for.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The scene's geometry, in world space.
    camera : Camera
        The view rendered.
    effects : dict of str to dict
        The effects the scene calls for, each with its parameter table (``[effects.NAME]``).
    name : str
        The scene's name (a scene file's stem unless it sets one).
    description : str
        One line about the scene.
    """

    mesh: trimesh.Trimesh
    camera: Camera
    effects: dict[str, dict[str, Any]] = field(default_factory=dict)
    name: str = ""
    description: str = ""

    def with_size(self, width: int, height: int) -> "Scene":
        """The same scene rendered at another resolution.

        Parameters
        ----------
        width, height : int
            The new image size in pixels (the vertical field of view is kept).

        Returns
        -------
        Scene
            The scene with the resized camera.
        """
        return replace(self, camera=self.camera.resized(width, height))


# ----------------------------------------------------------------------------- primitives
# name -> (builder, {param: (kind, default)}); kind: "pos" positive number, "int" integer >= lo,
# "vec3"/"vec2" positive numbers
_PRIMITIVES = {
    "box": (meshes.box, {"extents": ("vec3", (1.0, 1.0, 1.0))}),
    "sphere": (
        meshes.sphere,
        {"radius": ("pos", 1.0), "subdivisions": ("int", 3)},
    ),
    "plane": (meshes.plane, {"size": ("vec2", (1.0, 1.0))}),
    "cylinder": (
        meshes.cylinder,
        {"radius": ("pos", 0.5), "height": ("pos", 1.0), "sections": ("int", 32)},
    ),
    "capsule": (meshes.capsule, {"radius": ("pos", 0.5), "height": ("pos", 1.0)}),
    "torus": (
        meshes.torus,
        {
            "major_radius": ("pos", 1.0),
            "minor_radius": ("pos", 0.25),
            "major_sections": ("int", 32),
            "minor_sections": ("int", 16),
        },
    ),
}
_INT_LIMITS = {"subdivisions": (0, 7), "sections": (3, 4096), "major_sections": (3, 4096), "minor_sections": (3, 4096)}
_TRANSFORM_KEYS = ("scale", "rotate_deg", "translate")


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _vector(value, n: int, where: str, *, positive=False) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n or not all(map(_is_number, value)):
        raise ValueError(f"{where} must be a list of {n} finite numbers, got {value!r}")
    if positive and not all(v > 0 for v in value):
        raise ValueError(f"{where} must be positive, got {value!r}")
    return tuple(float(v) for v in value)


def _primitive(kind: str, spec: dict, where: str) -> trimesh.Trimesh:
    if not isinstance(kind, str) or kind not in _PRIMITIVES:
        raise ValueError(
            f"{where}.primitive must be one of {', '.join(map(repr, _PRIMITIVES))}; got {kind!r}"
        )
    builder, params = _PRIMITIVES[kind]
    for key in spec:
        if key not in params and key not in _TRANSFORM_KEYS and key != "primitive":
            known = ", ".join(list(params) + list(_TRANSFORM_KEYS))
            raise ValueError(f"{where}.{key}: unknown key for a {kind}; known keys: {known}")
    kwargs = {}
    for key, (pkind, default) in params.items():
        value = spec.get(key, default)
        w = f"{where}.{key}"
        if pkind == "pos":
            kwargs[key] = check_real(value, w, positive=True)
        elif pkind == "vec3":
            kwargs[key] = _vector(value, 3, w, positive=True)
        elif pkind == "vec2":
            kwargs[key] = _vector(value, 2, w, positive=True)
        else:
            lo, hi = _INT_LIMITS[key]
            kwargs[key] = check_int(value, w, minimum=lo, maximum=hi)
    if kind == "torus" and not kwargs["minor_radius"] < kwargs["major_radius"]:
        raise ValueError(
            f"{where}: minor_radius ({kwargs['minor_radius']}) must be < major_radius "
            f"({kwargs['major_radius']})"
        )
    return builder(**kwargs)


def _mesh_file(rel: Any, base_dir: Path | None, where: str, spec: dict) -> trimesh.Trimesh:
    if not isinstance(rel, str) or not rel:
        raise ValueError(f"{where}.file must be a non-empty string, got {rel!r}")
    for key in spec:
        if key not in ("file",) + _TRANSFORM_KEYS:
            raise ValueError(
                f"{where}.{key}: unknown key for a mesh file; known keys: file, "
                + ", ".join(_TRANSFORM_KEYS)
            )
    if base_dir is None:
        raise ValueError(f"{where}.file: a scene given as data has no folder to load {rel!r} from")
    if Path(rel).is_absolute():
        raise ValueError(f"{where}.file must be relative to the scene file, got the absolute path {rel!r}")
    base = base_dir.resolve()
    path = (base / rel).resolve()
    if not path.is_relative_to(base):
        raise ValueError(f"{where}.file {rel!r} leaves the scene's folder {str(base)!r}")
    if not path.is_file():
        raise ValueError(f"{where}.file: no such file {str(path)!r}")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds; the message is what matters
        raise ValueError(f"{where}.file: cannot load {str(path)!r}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ValueError(f"{where}.file: {str(path)!r} holds no triangles")
    return loaded


def _transform(spec: dict, where: str) -> np.ndarray:
    m = np.eye(4)
    if "scale" in spec:
        s = spec["scale"]
        if _is_number(s):
            scale = (check_real(s, f"{where}.scale", positive=True),) * 3
        else:
            scale = _vector(s, 3, f"{where}.scale", positive=True)
        m = np.diag(list(scale) + [1.0]) @ m
    if "rotate_deg" in spec:
        rx, ry, rz = _vector(spec["rotate_deg"], 3, f"{where}.rotate_deg")
        for angle, axis in ((rx, [1, 0, 0]), (ry, [0, 1, 0]), (rz, [0, 0, 1])):
            m = trimesh.transformations.rotation_matrix(math.radians(angle), axis) @ m
    if "translate" in spec:
        m = trimesh.transformations.translation_matrix(_vector(spec["translate"], 3, f"{where}.translate")) @ m
    return m


_CAMERA_KEYS = {
    "width": "int",
    "height": "int",
    "fov_y_deg": "num",
    "near": "num",
    "far": "num",
    "eye": "vec3",
    "target": "vec3",
    "up": "vec3",
}
_TOP_KEYS = ("name", "description", "camera", "mesh", "effects")


def _camera(table: Any) -> Camera:
    if not isinstance(table, dict):
        raise ValueError(f"camera must be a table, got {table!r}")
    kwargs = {}
    for key, value in table.items():
        if key not in _CAMERA_KEYS:
            raise ValueError(f"camera.{key}: unknown key; known keys: {', '.join(_CAMERA_KEYS)}")
        kind = _CAMERA_KEYS[key]
        w = f"camera.{key}"
        if kind == "int":
            kwargs[key] = check_int(value, w)
        elif kind == "num":
            kwargs[key] = check_real(value, w, allow_inf=key == "far")
        else:
            kwargs[key] = _vector(value, 3, w)
    width = kwargs.pop("width", 640)
    height = kwargs.pop("height", 480)
    try:
        return Camera(width, height, **kwargs)
    except ValueError as exc:
        raise ValueError(f"camera: {exc}") from None


def parse_scene(data: dict, *, base_dir: str | Path | None = None, where: str = "scene") -> Scene:
    """Build a :class:`Scene` from parsed TOML data (mesh files relative to ``base_dir``).

    Parameters
    ----------
    data : dict
        The parsed scene file: ``name``, ``description``, ``[camera]``, ``[[mesh]]`` and
        ``[effects.NAME]`` tables.
    base_dir : str or path, optional
        The folder mesh files are relative to.
    where : str
        What the data is, for error messages (the file's path).

    Returns
    -------
    Scene
        The scene, its effects' parameters checked.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a table, got {type(data).__name__}")
    for key in data:
        if key not in _TOP_KEYS:
            raise ValueError(f"{where}: unknown key {key!r}; known keys: {', '.join(_TOP_KEYS)}")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise ValueError(f"{key} must be a string, got {data[key]!r}")
    camera = _camera(data.get("camera", {}))
    specs = data.get("mesh")
    if specs is None:
        raise ValueError(f"{where} has no [[mesh]]: a scene needs at least one mesh")
    if not isinstance(specs, list) or not specs:
        raise ValueError(f"mesh must be an array of tables ([[mesh]]), got {specs!r}")
    base = Path(base_dir) if base_dir is not None else None
    parts = []
    for i, spec in enumerate(specs):
        w = f"mesh[{i}]"
        if not isinstance(spec, dict):
            raise ValueError(f"{w} must be a table, got {spec!r}")
        has_file, has_prim = "file" in spec, "primitive" in spec
        if has_file == has_prim:
            import difflib

            hint = ""
            if not has_file:  # a misspelt key, most likely: name it
                for key in spec:
                    close = difflib.get_close_matches(key, ("file", "primitive"), n=1)
                    if close:
                        hint = f" (is {key!r} a misspelling of {close[0]!r}?)"
                        break
            raise ValueError(f"{w} needs exactly one of 'file' or 'primitive', it has "
                             + (", ".join(repr(k) for k in spec) or "no key") + hint)
        if has_file:
            mesh = _mesh_file(spec["file"], base, w, spec)
        else:
            mesh = _primitive(spec["primitive"], spec, w)
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
        mesh.apply_transform(_transform(spec, w))
        parts.append(mesh)
    effects = data.get("effects", {})
    if not isinstance(effects, dict):
        raise ValueError(f"effects must be a table of [effects.NAME] tables, got {effects!r}")
    checked = {}
    for name, table in effects.items():
        stage = PIPELINE.get(name)  # unknown effect names are refused here
        if not isinstance(table, dict):
            raise ValueError(f"effects.{name} must be a table, got {table!r}")
        make_params(stage.params, table, f"effects.{name}")
        checked[name] = dict(table)
    return Scene(
        mesh=meshes.concatenate(parts),
        camera=camera,
        effects=checked,
        name=data.get("name", ""),
        description=data.get("description", ""),
    )


def load_scene(path) -> Scene:
    """Read a TOML scene file. Mesh files are relative to the scene file's folder.

    Parameters
    ----------
    path : str or path
        The ``.toml`` scene file.

    Returns
    -------
    Scene
        The scene (named after the file's stem unless it names itself).

    Raises
    ------
    ValueError
        For a missing or unreadable file, invalid TOML, unknown keys or wrong types (the message
        names the key), and mesh files that are absolute, outside the scene's folder, missing or
        not loadable.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a file name (str or Path), got {type(path).__name__}")
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"scene file not found: {str(path)!r}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scene file {str(path)!r} is not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read scene file {str(path)!r}: {exc}") from None
    scene = parse_scene(data, base_dir=path.parent, where=str(path))
    if not scene.name:
        scene = replace(scene, name=path.stem)
    return scene


def _builtin_dir():
    return resources.files("ssao_ref.scene") / "builtin"


def builtin_scene_names() -> list[str]:
    """Names of the scenes that ship with the package."""
    return sorted(p.name[: -len(".toml")] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def builtin_scene(name: str = "default") -> Scene:
    """A scene that ships with the package (see :func:`builtin_scene_names`).

    Parameters
    ----------
    name : str
        One of :func:`builtin_scene_names`.

    Returns
    -------
    Scene
        The scene.
    """
    names = builtin_scene_names()
    if name not in names:
        raise ValueError(f"unknown built-in scene {name!r}; built-in scenes: {', '.join(names)}")
    res = _builtin_dir() / f"{name}.toml"
    with resources.as_file(res) as path:
        return load_scene(path)
