"""The render graph's machinery: stages, their parameters and dependencies, and :func:`render`.

A *stage* turns its inputs (the scene and the typed outputs of upstream stages) into one typed
output (a small frozen dataclass, see :mod:`ssao_ref.pipeline.stages`), from which it exports named
arrays. An *effect* is a stage that a user asks for by name; :func:`render` runs the asked-for
effects and every stage they need, each at most once, upstream first, and nothing else.

Parameters flow two ways. A stage's own parameters come from the scene's ``[effects.NAME]``
table (or the defaults of its parameter dataclass). A stage may also *request* parameters of
the stages it needs (the multi-layer effect asks the ``gbuffer`` stage for three layers and a
guard band); the upstream stage's ``combine`` merges those requests with its own parameters
(the ``gbuffer`` stage takes the maximum of each). Requests are resolved downstream first, so
each stage runs once with parameters that satisfy all of its consumers.

There is no global registry: a :class:`Pipeline` is an immutable table of stages. The built-in
one, :data:`ssao_ref.pipeline.stages.PIPELINE`, is declared in :mod:`ssao_ref.pipeline.stages` (one entry per
stage; the kernels know nothing of the graph); a test or an extension builds its own with
``PIPELINE.with_stages(...)`` and calls its :meth:`Pipeline.render`.

Guard bands are cropped in one place: every exported array declared on the G-buffer's frame
(:class:`Output` ``frame="gbuffer"``) is cut to the scene camera's view by :func:`render`.
"""

from __future__ import annotations

import dataclasses
import numbers
import time
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = [
    "Output",
    "Pipeline",
    "Result",
    "Stage",
    "StageContext",
    "StageRun",
    "make_params",
    "normalize_effects",
    "params_dict",
    "view_band",
]


@dataclass(frozen=True)
class StageContext:
    """What a stage's ``run`` receives.

    Parameters
    ----------
    scene : Scene
        The scene rendered.
    params : dataclass instance
        The stage's resolved parameters (its ``params`` dataclass, requests merged in).
    inputs : mapping
        The typed outputs of the stages this one needs, by stage name (of every stage that ran
        before, for a stage that ``sees_all``).
    progress : bool
        Whether long stages may show a progress bar.
    """

    scene: Any
    params: Any
    inputs: Mapping[str, Mapping[str, Any]]
    """Outputs of the stages this one needs, by stage name."""
    progress: bool = False
    """Whether long stages may show a progress bar."""


def _no_needs(params) -> dict[str, dict]:
    return {}


def _combine_equal(stage_name: str):
    def combine(params, requests: Sequence[Mapping[str, Any]]):
        for req in requests:
            for key, value in req.items():
                if getattr(params, key) != value:
                    raise ValueError(
                        f"effects.{stage_name}.{key}: two effects need different values "
                        f"({getattr(params, key)!r} and {value!r})"
                    )
        return params

    return combine


@dataclass(frozen=True)
class Output:
    """One array a stage exports to the result (``result.npz``).

    Parameters
    ----------
    name : str
        The result name (``result["name"]``).
    get : callable(value) -> numpy.ndarray or None
        Takes the stage's typed output and returns the array; None for an optional output
        that this run's parameters did not ask for (the reference's bent normal), which is
        then not exported.
    frame : {"gbuffer", "view"}
        ``"gbuffer"``: the array is on the G-buffer's camera (guard band included; its last two
        axes are the G-buffer's ``(H, W)``) and :func:`render` crops it to the scene camera's
        view. ``"view"``: already in the view (or not an image); exported as it is.
    vector : bool
        The array is a vector image ending in ``(H, W, 3)`` (the image axes are the two before
        the last).
    """

    name: str
    get: Callable[[Any], np.ndarray]
    frame: str = "gbuffer"
    vector: bool = False

    def __post_init__(self):
        if self.frame not in ("gbuffer", "view"):
            raise ValueError(f"output {self.name!r}: frame must be 'gbuffer' or 'view', got {self.frame!r}")


@dataclass(frozen=True)
class Stage:
    """One node of the render graph.

    Parameters
    ----------
    name : str
        The stage (and effect) name, as used in ``[effects.NAME]`` and ``--effects``.
    params : type
        A frozen dataclass of the stage's parameters, every field with a default.
    run : callable(StageContext) -> value
        Computes the stage's typed output (``ctx.inputs[up]`` are the upstream stages' typed
        outputs).
    needs : callable(params) -> dict[str, dict]
        Upstream stage names mapped to the parameters requested of them (may be empty dicts).
    combine : callable(params, list of request dicts) -> params, optional
        Merges downstream requests into this stage's parameters. Default: every request must
        agree with the stage's own value.
    outputs : tuple of Output
        The arrays this stage adds to the result.
    doc : str
        One line for ``ssao-ref effects``.
    sees_all : bool
        The stage runs after every other planned stage and ``ctx.inputs`` holds all of their
        outputs, not only those of ``needs`` (a stage that judges the others: ``compare``).
    """

    name: str
    params: type
    run: Callable[[StageContext], Any]
    needs: Callable[[Any], dict] = _no_needs
    combine: Callable[[Any, Sequence[Mapping[str, Any]]], Any] | None = None
    outputs: tuple[Output, ...] = ()
    doc: str = ""
    sees_all: bool = False

    def __post_init__(self):
        if not dataclasses.is_dataclass(self.params):
            raise TypeError(f"stage {self.name!r}: params must be a dataclass type")

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.outputs)


class Pipeline:
    """An immutable table of stages, and the planner and runner over it.

    Parameters
    ----------
    stages : iterable of Stage
        Names must be unique, and so must the output names across stages.
    """

    def __init__(self, stages):
        table: dict[str, Stage] = {}
        writers: dict[str, str] = {}
        for stage in stages:
            if stage.name in table:
                raise ValueError(f"two stages are named {stage.name!r}")
            for out in stage.output_names:
                if out in writers:
                    raise ValueError(
                        f"stage {stage.name!r} writes {out!r}, which stage {writers[out]!r} writes too"
                    )
                writers[out] = stage.name
            table[stage.name] = stage
        self._stages = types.MappingProxyType(table)

    @property
    def stages(self) -> Mapping[str, Stage]:
        """The stages by name (read-only)."""
        return self._stages

    def with_stages(self, *stages: Stage) -> Pipeline:
        """A new pipeline with these stages added, or replacing those of the same name.

        Parameters
        ----------
        *stages : Stage
            The stages to add; one with the name of an existing stage replaces it.

        Returns
        -------
        Pipeline
            The new pipeline (this one is unchanged).
        """
        table = dict(self._stages)
        for stage in stages:
            table[stage.name] = stage
        return Pipeline(table.values())

    def get(self, name: str) -> Stage:
        try:
            return self._stages[name]
        except KeyError:
            raise ValueError(
                f"unknown effect {name!r}; known effects: {', '.join(sorted(self._stages))}"
            ) from None

    def plan(self, effects: Mapping[str, Any]) -> list[tuple[Stage, Any]]:
        """The stages to run for the asked-for ``effects`` (name -> params), upstream first.

        Parameters
        ----------
        effects : mapping
            Effect name to its parameters (a table of field values, an instance of the
            stage's parameter dataclass, or None for the defaults).

        Returns
        -------
        list of (Stage, params)
            Each stage to run once, with its resolved parameters, upstream first.
        """
        return _plan(self, effects)

    def render(self, scene, *, effects=None, progress: bool = False) -> Result:
        """Run the stages that the asked-for effects need, each at most once.

        Parameters
        ----------
        scene : Scene
            The mesh, camera and the effects (with parameters) the scene calls for.
        effects : sequence of str or mapping, optional
            The effects to compute. ``None`` (default) means the scene's own effects (or just
            the ``gbuffer`` when the scene asks for none). Names take their parameters from the
            scene's ``[effects.NAME]`` table; a mapping ``{name: params}`` gives parameters
            directly.
        progress : bool
            Allow long stages to show a progress bar (the command line turns it on on a
            terminal).

        Returns
        -------
        Result
            Output arrays by name (cropped to the scene camera's view) and a report of the
            stages that ran.
        """
        return _render(self, scene, effects=effects, progress=progress)


# ---------------------------------------------------------------------------- parameters
def _type_ok(value, annotation) -> bool:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, a) for a in typing.get_args(annotation))
    if annotation is type(None):
        return value is None
    if annotation is float:  # NumPy scalars too (np.float32(0.5)), never a bool
        return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))
    if annotation is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    if annotation is bool:
        return isinstance(value, (bool, np.bool_))
    if annotation is str:
        return isinstance(value, str)
    if origin is tuple or annotation is tuple:
        return isinstance(value, (list, tuple))
    return True


def _type_name(annotation) -> str:
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(annotation))
    if annotation is type(None):
        return "none"
    return getattr(annotation, "__name__", str(annotation))


def make_params(cls: type, mapping: Mapping[str, Any] | Any | None, where: str):
    """Build the parameter dataclass ``cls`` from a mapping, checking keys and types.

    An instance of ``cls`` is returned as is; ``None`` gives the defaults.

    Parameters
    ----------
    mapping : mapping, instance of cls, or None
        The table of field values (lists become tuples, ints become floats for float fields,
        NumPy scalars the Python numbers they hold).
    where : str
        The table's name in error messages (``"effects.hbao"``).

    Returns
    -------
    cls instance
        The checked parameters.
    """
    if mapping is None:
        return cls()
    if isinstance(mapping, cls):
        return mapping
    if not isinstance(mapping, Mapping):
        raise ValueError(f"{where} must be a table of parameters, got {mapping!r}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    kwargs = {}
    for key, value in mapping.items():
        if key not in names:
            known = ", ".join(names) if names else "(none)"
            raise ValueError(f"{where}.{key}: unknown key; known keys: {known}")
        if not _type_ok(value, hints[key]):
            raise ValueError(
                f"{where}.{key} must be {_type_name(hints[key])}, got {value!r}"
            )
        if isinstance(value, np.generic):  # a NumPy scalar: the Python number it holds
            value = value.item()
        if hints[key] is float and isinstance(value, int):
            value = float(value)
        if isinstance(value, list):
            value = tuple(value)
        kwargs[key] = value
    try:
        return cls(**kwargs)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def params_dict(params) -> dict[str, Any]:
    """The fields of a parameter dataclass instance as a dict (name -> value), in field order.

    Parameters
    ----------
    params : dataclass instance
        The parameters.

    Returns
    -------
    dict
        Field name to value.
    """
    return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}


# ---------------------------------------------------------------------------- results
@dataclass(frozen=True)
class StageRun:
    """One line of the report: a stage that ran, with what parameters, for how long.

    ``details`` holds what the stage reports beyond its wall time (a typed output's
    ``report`` mapping: sub-step times, the fraction of pixels recomputed, ...).

    Parameters
    ----------
    name : str
        The stage's name.
    params : dict
        Its resolved parameters (field name to value).
    seconds : float
        Its wall time (seconds).
    outputs : tuple of str
        The names of the arrays it declares.
    details : dict
        What it reports beyond its wall time (empty if nothing).
    """

    name: str
    params: dict
    seconds: float
    outputs: tuple[str, ...]
    details: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {
            "name": self.name,
            "params": _jsonable(self.params),
            "seconds": self.seconds,
            "outputs": list(self.outputs),
        }
        if self.details:
            d["details"] = _jsonable(self.details)
        return d


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class Result:
    """What :func:`render` returns.

    ``result["name"]`` gives an output array (in the scene camera's view); ``result.arrays``
    all of them; ``result.values[stage]`` each stage's typed output (:mod:`ssao_ref.pipeline.stages`:
    ``values["gbuffer"].gbuffer`` is the full :class:`~ssao_ref.GBuffer`, guard band
    included, as wide as the widest guard band asked for; each effect's value is on the frame
    it computed on, the view enlarged by the guard band it asked for
    (``values["gbuffer"].for_band``; :func:`view_band` of an image's shape tells it), so crop
    a value by its own band, not the full G-buffer's); ``result.report`` lists the stages that
    ran in order, each with its parameters and wall time.

    Parameters
    ----------
    arrays : dict of str to numpy.ndarray
        The exported arrays by name, cropped to the scene camera's view.
    report : tuple of StageRun
        The stages that ran, in order.
    values : dict of str to object
        Each stage's typed output, by stage name.
    """

    arrays: dict[str, np.ndarray]
    report: tuple[StageRun, ...]
    values: dict[str, Any] = field(repr=False)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.arrays[name]
        except KeyError:
            raise KeyError(
                f"no output {name!r} in this result; it has: {', '.join(sorted(self.arrays))}"
            ) from None

    def __contains__(self, name: str) -> bool:
        return name in self.arrays

    @property
    def stages_run(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.report)

    @property
    def gbuffer(self):
        """The full G-buffer (guard band included), if the ``gbuffer`` stage ran."""
        return self.values["gbuffer"].gbuffer

    def report_dict(self) -> dict:
        return {
            "stages": [r.to_dict() for r in self.report],
            "total_seconds": sum(r.seconds for r in self.report),
            "arrays": {
                k: {"shape": list(v.shape), "dtype": str(v.dtype)} for k, v in self.arrays.items()
            },
        }


# ---------------------------------------------------------------------------- planning
def _explicit(effects: Mapping[str, Any], name: str, stage: Stage):
    return make_params(stage.params, effects.get(name), f"effects.{name}")


def _plan(pipeline: Pipeline, effects: Mapping[str, Any], asked=None) -> list[tuple[Stage, Any]]:
    """The stages to run for the asked-for effects, upstream first.

    ``effects`` maps stage names to their parameter tables (those of the asked-for effects,
    and any others a dependency may take its parameters from); ``asked`` names the effects
    asked for (default: every key of ``effects``). Each stage appears once, with parameters
    merged from its own table and its consumers' requests.
    """
    asked = tuple(effects) if asked is None else asked
    # 1. the closure of the asked-for effects, with a topological order (upstream first)
    order: list[str] = []
    state: dict[str, int] = {}

    def visit(name: str, chain: tuple[str, ...]):
        if state.get(name) == 2:
            return
        if state.get(name) == 1:
            raise ValueError(f"the render graph has a cycle: {' -> '.join(chain + (name,))}")
        stage = pipeline.get(name)
        state[name] = 1
        for up in stage.needs(_explicit(effects, name, stage)):
            visit(up, chain + (name,))
        state[name] = 2
        order.append(name)

    for name in asked:
        visit(name, ())
    # stages that see every output run last (in the order asked for); nothing may need them
    last = [n for n in order if pipeline.get(n).sees_all]
    for name in order:
        for up in pipeline.get(name).needs(_explicit(effects, name, pipeline.get(name))):
            if up in last:
                raise ValueError(f"stage {name!r} needs {up!r}, which sees every output and runs last")
    order = [n for n in order if n not in last] + last

    # 2. resolve parameters downstream first, collecting requests for upstream stages
    requests: dict[str, list[dict]] = {name: [] for name in order}
    final: dict[str, Any] = {}
    for name in reversed(order):
        stage = pipeline.get(name)
        params = _explicit(effects, name, stage)
        if requests[name]:
            combine = stage.combine or _combine_equal(name)
            params = combine(params, requests[name])
        final[name] = params
        for up, req in stage.needs(params).items():
            if up not in requests:
                raise ValueError(f"stage {name!r} needs {up!r}, which was not planned")
            requests[up].append(dict(req))
    return [(pipeline.get(name), final[name]) for name in order]


def normalize_effects(scene_effects: Mapping[str, Any], effects, pipeline: Pipeline) -> dict[str, Any]:
    """Turn the ``effects`` argument of :func:`render` into a name -> params mapping.

    Parameters
    ----------
    scene_effects : mapping
        The scene's own ``[effects]`` tables, by name.
    effects : sequence of str, mapping or None
        :func:`render`'s argument: None (the scene's effects, or just ``gbuffer``), names
        (their tables from the scene), or ``{name: params}`` (None params: the scene's table).
    pipeline : Pipeline
        The pipeline whose stages the names must be.

    Returns
    -------
    dict
        Effect name to its parameter table (or None for the defaults).
    """
    if effects is None:
        chosen = dict(scene_effects) if scene_effects else {"gbuffer": None}
    elif isinstance(effects, str):
        raise ValueError(
            f"effects must be a sequence of names or a mapping, got the string {effects!r}; "
            "did you mean [" + repr(effects) + "]?"
        )
    elif isinstance(effects, Mapping):
        chosen = {k: (v if v is not None else scene_effects.get(k)) for k, v in effects.items()}
    else:
        chosen = {}
        for name in effects:
            if not isinstance(name, str):
                raise ValueError(f"effects must contain effect names, got {name!r}")
            chosen[name] = scene_effects.get(name)
    if not chosen:
        raise ValueError("effects is empty: ask for at least one effect")
    for name in chosen:
        pipeline.get(name)
    return chosen


def _render(pipeline: Pipeline, scene, *, effects, progress) -> Result:
    if not (hasattr(scene, "mesh") and hasattr(scene, "camera")):
        raise ValueError(f"scene must be a ssao_ref.Scene (mesh, camera, effects), got {type(scene).__name__}")
    scene_effects = getattr(scene, "effects", {}) or {}
    chosen = normalize_effects(scene_effects, effects, pipeline)
    # a stage pulled in as a dependency takes its parameters from the scene's table, if any
    tables = {**{k: v for k, v in scene_effects.items() if k not in chosen}, **chosen}
    steps = _plan(pipeline, tables, asked=tuple(chosen))
    values: dict[str, Any] = {}
    arrays: dict[str, np.ndarray] = {}
    report = []
    for stage, params in steps:
        inputs = dict(values) if stage.sees_all else {up: values[up] for up in stage.needs(params)}
        ctx = StageContext(scene=scene, params=params, inputs=inputs, progress=progress)
        t0 = time.perf_counter()
        value = stage.run(ctx)
        seconds = time.perf_counter() - t0
        values[stage.name] = value
        for out in stage.outputs:
            array = out.get(value)
            if array is None:  # an optional output the stage's parameters did not ask for
                continue
            arrays[out.name] = _in_view(np.asarray(array), out, values, stage.name)
        details = getattr(value, "report", None)
        report.append(
            StageRun(stage.name, params_dict(params), seconds, stage.output_names,
                     dict(details) if details else {})
        )
    return Result(arrays=arrays, report=tuple(report), values=values)


def _in_view(array: np.ndarray, out: Output, values: Mapping[str, Any], stage: str) -> np.ndarray:
    """Crop an output on the G-buffer's frame to the scene camera's view (the one crop)."""
    if out.frame == "view":
        return array
    gbuffer = getattr(values.get("gbuffer"), "gbuffer", None)
    if gbuffer is None:
        raise ValueError(f"stage {stage!r}: output {out.name!r} is on the G-buffer's frame, but no G-buffer ran")
    image_shape = array.shape[-3:-1] if out.vector else array.shape[-2:]
    d = view_band(image_shape, gbuffer.camera)
    if d is None:
        raise ValueError(
            f"stage {stage!r}: output {out.name!r} has shape {array.shape}, not on the G-buffer's "
            f"frame {gbuffer.shape} or a central part of it"
        )
    rows, cols = slice(d, image_shape[0] - d), slice(d, image_shape[1] - d)
    if out.vector:
        return np.ascontiguousarray(array[..., rows, cols, :])
    return np.ascontiguousarray(array[..., rows, cols])


def view_band(image_shape, camera) -> int | None:
    """The guard band of an image on a central part of ``camera``'s frame: ``(H, W)`` is the
    view's enlarged by ``b`` pixels on each side, ``0 <= b <= camera.guard_band``; None when it
    is no such frame. (An effect computes on the guard band it asked for,
    :meth:`~ssao_ref.pipeline.stages.GBufferOut.for_band`.)

    Parameters
    ----------
    image_shape : (int, int)
        The image's ``(H, W)``.
    camera : Camera
        The G-buffer's camera (with its guard band).

    Returns
    -------
    int or None
        ``b``.
    """
    g = camera.guard_band
    vh, vw = camera.height - 2 * g, camera.width - 2 * g
    dh, dw = image_shape[0] - vh, image_shape[1] - vw
    if dh != dw or dh % 2 or not 0 <= dh // 2 <= g:
        return None
    return dh // 2
