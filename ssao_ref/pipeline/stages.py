"""The stages of the render graph, declared in one place.

Each entry of :data:`PIPELINE` says what a stage takes (its parameter dataclass, the upstream
stages it needs and what it asks of them), what it computes (a call of a plain kernel
function that knows nothing of the graph) and what it gives (a typed output below, and the
arrays exported from it). Adding a stage is one entry here plus its kernel.

Data flow (DESIGN.md)::

    gbuffer ──┬── reference ──────────────┐
              ├── hbao ── blur            ├── compare (runs last, judges every occlusion)
              ├── multilayer              │
              ├── dual_resolution         │
              ├── gtao                    │
              ├── hbao_plus ──────────────┘
              └── {hbao,gtao,hbao_plus}_limit, {hbao,gtao,hbao_plus}_spread

Typed outputs:

- :class:`GBufferOut`: the full depth-peeled :class:`~ssao_ref.GBuffer`, guard band included.
- :class:`OcclusionOut`: an occlusion on the G-buffer's frame (guard band included) and the
  G-buffer layer it belongs to (its depth guides a filter downstream): ``hbao``, ``blur``,
  ``multilayer``, ``hbao_plus``.
- :class:`GTAOOut`: GTAO's occlusion and bent normal, and its layer.
- :class:`LimitOut`, :class:`SpreadOut`: a method's converged limit and its spread over seeds
  (``hbao_limit``, ``gtao_limit``, ``hbao_plus_limit``; ``hbao_spread``, ...).
- :class:`ReferenceOut`: the full :class:`~ssao_ref.ReferenceAO` and its layer.
- :class:`~ssao_ref.DualResolution`: already in the view (it crops its own frames).
- :class:`CompareOut`: a :class:`~ssao_ref.Comparison` per judged stage, in the report.

Exported arrays declared on the G-buffer's frame are cropped to the view once, by
:func:`ssao_ref.render` (:class:`ssao_ref.pipeline.graph.Output`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .._validation import check_bool, check_int
from ..methods.bilateral import BlurParams, cross_bilateral
from ..methods.dual_resolution import DualResolution, DualResolutionParams, dual_resolution_ao
from ..methods.gtao import GTAOParams, gtao
from ..methods.hbao import HBAOParams, hbao
from ..methods.hbao_fields import with_fields, with_hbao_fields
from ..methods.hbao_plus import HBAOPlusParams, hbao_plus
from ..oracle.metrics import compare_bent_result, compare_result
from ..oracle.verdict import (
    LIMIT_MAX_COUNT,
    LIMIT_TOLERANCE,
    MethodLimit,
    MethodSpread,
    method_limit,
    method_spread,
)
from ..raster.gbuffer import GBuffer
from ..raster.rasterizer import EyeSpaceMesh, GBufferParams, eye_space_mesh, rasterize
from ..reference.estimator import ReferenceAO, ReferenceParams, reference_ao
from ..scene.camera import Camera
from .graph import Output, Pipeline, Result, Stage, StageContext

__all__ = [
    "PIPELINE",
    "render",
    "HBAOLimitParams",
    "HBAOSpreadParams",
    "GTAOLimitParams",
    "GTAOSpreadParams",
    "HBAOPlusLimitParams",
    "HBAOPlusSpreadParams",
    "GTAOOut",
    "LimitOut",
    "SpreadOut",
    "MultilayerParams",
    "GBufferOut",
    "OcclusionOut",
    "ReferenceOut",
    "CompareOut",
    "CompareParams",
]


# ------------------------------------------------------------------------------ typed outputs
@dataclass(frozen=True)
class GBufferOut:
    """Output of the ``gbuffer`` stage.

    Parameters
    ----------
    gbuffer : GBuffer
        The depth-peeled layers, on the guard-banded camera.
    eye_mesh : EyeSpaceMesh or None
        The scene mesh the G-buffer was rasterized from, in eye space (what the ``reference``
        stage traces); None when not kept.
    base_band : int or None
        The guard band of the G-buffer that effects asking for none compute on
        (:meth:`for_band`); None: the whole G-buffer's.
    view_camera : Camera or None
        The scene's camera, without a guard band (the cropped G-buffers' cameras are its
        ``with_guard_band``).
    """

    gbuffer: GBuffer  # depth-peeled layers on the guard-banded camera
    eye_mesh: EyeSpaceMesh | None = None  # the scene mesh it was rasterized from, in eye space
    base_band: int | None = None  # the guard band of the effects that ask for none
    view_camera: Camera | None = None  # the scene camera (no guard band)

    def for_band(self, band: int = 0) -> GBuffer:
        """The G-buffer an effect that asked for a guard band of ``band`` computes on: the
        central part with a guard band of ``max(base_band, band)`` (the ``gbuffer`` table's
        ``effects_guard_band``), bit for bit what rasterizing that camera alone gives, so that
        its output does not depend on which other effects widened the rasterization.

        Parameters
        ----------
        band : int
            The guard band the effect asked for (pixels on each side, >= 0).

        Returns
        -------
        GBuffer
            The G-buffer on the view enlarged by ``max(base_band, band)``.
        """
        gb = self.gbuffer
        return self.at_band(max(gb.camera.guard_band if self.base_band is None
                                else self.base_band, band))

    def at_band(self, band: int) -> GBuffer:
        """The G-buffer's central part with a guard band of exactly ``band`` (at most the
        rasterized one), on the camera a rasterization of it has.

        Parameters
        ----------
        band : int
            The guard band kept (pixels on each side).

        Returns
        -------
        GBuffer
            The central part (a view, no copy).
        """
        gb = self.gbuffer
        if band >= gb.camera.guard_band:
            return gb
        cam = None if self.view_camera is None else self.view_camera.with_guard_band(band)
        return gb.crop_guard_band(band, cam)


@dataclass(frozen=True)
class OcclusionOut:
    """An occlusion computed on the G-buffer's frame.

    ``occlusion`` is ``(H + 2b, W + 2b)``, guard band included; ``layer`` is the G-buffer
    layer whose surface it is the occlusion of (a downstream filter is guided by that layer's
    depth).

    Parameters
    ----------
    occlusion : (H + 2b, W + 2b) float array
        The occlusion in ``[0, 1]`` (0 where empty), guard band ``b`` included.
    layer : int
        The G-buffer layer it belongs to (>= 0).
    """

    occlusion: np.ndarray
    layer: int


@dataclass(frozen=True)
class GTAOOut:
    """Output of the ``gtao`` stage, on the G-buffer's frame: the occlusion ``(H + 2b, W + 2b)``,
    the bent normal ``(H + 2b, W + 2b, 3)`` (unit eye-space; zeros where empty) and the layer.

    Parameters
    ----------
    occlusion : (H + 2b, W + 2b) float array
        GTAO's occlusion in ``[0, 1]`` (0 where empty), guard band ``b`` included.
    bent_normal : (H + 2b, W + 2b, 3) float array
        The unit eye-space bent normal (zeros where empty).
    layer : int
        The G-buffer layer evaluated.
    """

    occlusion: np.ndarray
    bent_normal: np.ndarray
    layer: int


@dataclass(frozen=True)
class ReferenceOut:
    """Output of the ``reference`` stage: the ray-traced estimate on the G-buffer's frame, of
    the surface of G-buffer layer ``layer``.

    Parameters
    ----------
    reference : ReferenceAO
        The ray-traced estimate (occlusion, standard error, ...) on the G-buffer's frame.
    layer : int
        The G-buffer layer whose surface was traced (default 0, the nearest).
    """

    reference: ReferenceAO
    layer: int = 0


@dataclass(frozen=True)
class CompareParams:
    """Parameters of the ``compare`` stage (``[effects.compare]``): none. It compares every
    occlusion output of the render with the ``reference`` stage's (which it needs; set its
    estimand in ``[effects.reference]``, e.g. from :func:`ssao_ref.matching_reference`)."""


@dataclass(frozen=True)
class CompareOut:
    """Output of the ``compare`` stage: a :class:`~ssao_ref.Comparison` per judged stage, and
    a :class:`~ssao_ref.oracle.metrics.BentComparison` (angles in degrees) per stage with
    bent normals when the reference traced them (``[effects.reference] bent_normal = true``).

    Parameters
    ----------
    comparisons : dict of str to Comparison
        The occlusion's figures against the reference, by judged stage name.
    bent_normals : dict of str to BentComparison
        The bent normal's angular figures, by stage name (empty when the reference traced no
        bent normals).
    """

    comparisons: dict
    bent_normals: dict = dataclasses.field(default_factory=dict)

    @property
    def report(self) -> dict:
        """The figures, for the render report (``details``): the occlusion's by stage name,
        the bent normal's as ``NAME_bent_normal``."""
        out = {name: c.to_dict() for name, c in self.comparisons.items()}
        out.update({f"{name}_bent_normal": c.to_dict() for name, c in self.bent_normals.items()})
        return out


# ------------------------------------------------------------------------------ gbuffer
def _combine_gbuffer(params: GBufferParams, requests) -> GBufferParams:
    """Every consumer gets at least what it asked for: the maximum of each parameter."""
    layers = max([params.layers] + [r.get("layers", 1) for r in requests])
    guard = max([params.guard_band] + [r.get("guard_band", 0) for r in requests])
    return GBufferParams(layers=layers, guard_band=guard, effects_guard_band=params.base_band)


def _run_gbuffer(ctx: StageContext) -> GBufferOut:
    p: GBufferParams = ctx.params
    view = ctx.scene.camera
    try:
        camera = view.with_guard_band(p.guard_band)
    except ValueError as exc:
        raise ValueError(
            f"the G-buffer's guard band of {p.guard_band} px (the widest that [effects.gbuffer] "
            f"or an effect asked for: multilayer's guard_band, twice dual_resolution's) makes it "
            f"{view.width + 2 * p.guard_band}x{view.height + 2 * p.guard_band}: {exc}") from None
    # kept for the other rasterizations of the same pose (dual resolution's half resolution)
    eye_mesh = eye_space_mesh(ctx.scene.mesh, camera)
    return GBufferOut(rasterize(eye_mesh, camera, layers=p.layers), eye_mesh,
                      base_band=p.base_band, view_camera=ctx.scene.camera)


# ------------------------------------------------------------------------------ reference
def _run_reference(ctx: StageContext) -> ReferenceOut:
    p: ReferenceParams = ctx.params
    gbuffer = ctx.inputs["gbuffer"].for_band()
    return ReferenceOut(
        reference_ao(ctx.scene.mesh, gbuffer, **dataclasses.asdict(p), progress=ctx.progress),
        layer=p.layer,
    )


# ------------------------------------------------------------------------------ hbao
def _run_hbao(ctx: StageContext) -> OcclusionOut:
    p: HBAOParams = ctx.params
    gbuffer = ctx.inputs["gbuffer"].for_band()
    # the parameters are hbao's keywords; computed on the full buffer (guard band included)
    return OcclusionOut(hbao(gbuffer, **dataclasses.asdict(p)), layer=p.layer)


# ------------------------------------------------------------------------------ blur
def _run_blur(ctx: StageContext) -> OcclusionOut:
    p: BlurParams = ctx.params
    occ: OcclusionOut = ctx.inputs["hbao"]
    gbuffer = ctx.inputs["gbuffer"].for_band()  # HBAO's frame
    # guided by the depth of the layer HBAO ran on; the guard band is filtered too
    blurred = cross_bilateral(occ.occlusion, gbuffer.depth[occ.layer], **p.filter_kwargs())
    return OcclusionOut(blurred, layer=occ.layer)


# ------------------------------------------------------------------------------ dual resolution
def _dual_needs(p) -> dict:
    # the full-resolution G-buffer it needs anyway, on the same frame as its half-resolution one
    return {"gbuffer": {"layers": p.layers, "guard_band": 2 * p.guard_band}}


def _run_dual(ctx: StageContext) -> DualResolution:
    p = ctx.params
    gbuffer = ctx.inputs["gbuffer"].at_band(2 * p.guard_band)  # (widened for another effect)
    if gbuffer.camera.guard_band != 2 * p.guard_band:
        raise ValueError(
            f"effects.dual_resolution.guard_band = {p.guard_band} needs a full-resolution guard "
            f"band of {2 * p.guard_band} pixels, but effects.gbuffer.guard_band is "
            f"{gbuffer.camera.guard_band}"
        )
    view = gbuffer.camera.without_guard_band()
    mesh = ctx.inputs["gbuffer"].eye_mesh  # the G-buffer's eye-space set-up, when it has one
    if mesh is None:
        mesh = ctx.scene.mesh
    return dual_resolution_ao(mesh, view, gbuffer=gbuffer, **p.function_kwargs())


# ------------------------------------------------------------------------------ multilayer
#: The guard band (pixels on each side) and radius clamp of the ``multilayer`` effect when
#: neither ``guard_band`` nor ``max_radius_px`` is given: the lecture's ``B`` as
#: ``(W + B) x (H + B)`` with ``B = 2 * 32`` (a 640x480 view grows by 10% across, 13% down).
MULTILAYER_GUARD_BAND = 32


def _check_multilayer(own: dict, hbao_values: dict) -> None:
    check_int(own["layers"], "layers", minimum=1)
    if own["guard_band"] is not None:
        check_int(own["guard_band"], "guard_band", minimum=0)
    check_bool(own["blur"], "blur")
    HBAOParams(**hbao_values)


def _multilayer_band(self) -> tuple[int, float | None]:
    """``(guard band, radius clamp)``: the guard band given, or the clamp rounded up, or
    ``MULTILAYER_GUARD_BAND``; the clamp given, or the guard band (none when 0)."""
    clamp = self.max_radius_px
    band = self.guard_band
    if band is None:
        band = MULTILAYER_GUARD_BAND if clamp is None else int(-(-clamp // 1))
    if clamp is None and band > 0:
        clamp = float(band)
    return band, clamp


MultilayerParams = with_hbao_fields(
    "MultilayerParams",
    [("layers", int, 3), ("guard_band", int | None, None), ("blur", bool, True)],
    exclude=("layer", "sample_layers"),
    check=_check_multilayer,
    module=__name__,
    doc="""Parameters of the ``multilayer`` effect (``[effects.multilayer]``), Bavoil and Sainz
    2009 as the lecture's "Multi-Layer" slides state it.

    ``layers`` (default 3, "usually good enough") depth-peeled layers are rendered enlarged by
    ``guard_band`` pixels on each side (default: the radius clamp rounded up, else
    ``MULTILAYER_GUARD_BAND``, 32); HBAO samples every layer (``sample_layers=layers``) with its
    projected radius clamped to ``max_radius_px`` (default: the guard band), so no sample of a
    view pixel leaves the enlarged frame; with ``blur`` the cross-bilateral blur (``BlurParams``
    defaults) filters the whole enlarged frame; the result is cropped to the view. The other
    fields are HBAO's, with its defaults.

    Parameters
    ----------
    layers : int
        Depth-peeled layers rendered and sampled (>= 1, default 3).
    guard_band : int or None
        Pixels added on each side of the view (>= 0); None: the radius clamp rounded up, else
        ``MULTILAYER_GUARD_BAND``.
    blur : bool
        Cross-bilateral blur the enlarged frame before cropping (default True).
    radius, directions, steps, angle_bias_deg, attenuation, jitter, seed, max_radius_px, sampling
        As :class:`ssao_ref.HBAOParams` (same meaning, range and default); ``max_radius_px``
        None here means the guard band.""",
    methods={"band": _multilayer_band},
)


def _multilayer_needs(p) -> dict:
    band, _ = p.band()
    return {"gbuffer": {"layers": p.layers, "guard_band": band}}


def _run_multilayer(ctx: StageContext) -> OcclusionOut:
    p = ctx.params
    band, clamp = p.band()
    gbuffer = ctx.inputs["gbuffer"].for_band(band)
    if gbuffer.camera.guard_band < band:
        raise ValueError(f"multilayer needs a guard band of {band} pixels, the G-buffer has "
                         f"{gbuffer.camera.guard_band}")
    kwargs = dict(p.hbao_kwargs(), max_radius_px=clamp)
    occlusion = hbao(gbuffer, sample_layers=p.layers, **kwargs)
    if p.blur:
        occlusion = cross_bilateral(occlusion, gbuffer.depth[0], **BlurParams().filter_kwargs())
    return OcclusionOut(occlusion, layer=0)


def _layers_for(layer: int) -> dict:
    return {"gbuffer": {"layers": layer + 1}}  # layer k needs k + 1 peeled layers


# ------------------------------------------------------------------------------ the method's limit and spread
def _limit_check(base: type):
    def check(own: dict, values: dict) -> None:
        check_int(own["max_count"], "max_count", minimum=2)
        base(**values)
        if not own["tolerance"] > 0:
            raise ValueError(f"tolerance must be > 0, got {own['tolerance']!r}")
    return check


def _spread_check(base: type):
    def check(own: dict, values: dict) -> None:
        check_int(own["seeds"], "seeds", minimum=2)
        base(**values)
    return check


def _method_params(kind: str, base: type, method_name: str, title: str):
    """``{Method}LimitParams`` / ``{Method}SpreadParams``: the method's fields after the
    limit's (``tolerance``, ``max_count``) or the spread's (``seeds``)."""
    if kind == "limit":
        own = [("tolerance", float, LIMIT_TOLERANCE), ("max_count", int, LIMIT_MAX_COUNT)]
        doc = (f"""Parameters of the ``{method_name}_limit`` effect (``[effects.{method_name}_limit]``):
    {title}'s own converged limit (:func:`ssao_ref.method_limit`), its counts doubled from the
    given ones until the RMSE change falls below ``tolerance`` (at most ``max_count`` each). The
    other fields are :class:`ssao_ref.{base.__name__}`'s, with its defaults: set them as in
    ``[effects.{method_name}]``.

    Parameters
    ----------
    tolerance : float
        The RMSE change between successive doublings that counts as converged (> 0, occlusion
        units; default ``LIMIT_TOLERANCE``, 0.005).
    max_count : int
        The largest count reached by each doubled count (>= 2; default ``LIMIT_MAX_COUNT``,
        64).
    {", ".join(f.name for f in dataclasses.fields(base))}
        As :class:`ssao_ref.{base.__name__}` (same meaning, range and default); the counts
        are the ones the doubling starts from.""")
        check = _limit_check(base)
    else:
        own = [("seeds", int, 8)]
        doc = (f"""Parameters of the ``{method_name}_spread`` effect (``[effects.{method_name}_spread]``):
    {title} over ``seeds`` random patterns (:func:`ssao_ref.method_spread`), what a correct
    implementation of the same settings may differ by; ``ssao-ref compare --key
    {method_name}_spread`` judges a candidate against it. The other fields are
    :class:`ssao_ref.{base.__name__}`'s, with its defaults: set them as in
    ``[effects.{method_name}]``.

    Parameters
    ----------
    seeds : int
        The number of random patterns (>= 2, default 8).
    {", ".join(f.name for f in dataclasses.fields(base))}
        As :class:`ssao_ref.{base.__name__}` (same meaning, range and default).""")
        check = _spread_check(base)
    name = f"{base.__name__[:-len('Params')]}{kind.capitalize()}Params"
    return with_fields(name, base, own, exclude=(), check=check, module=__name__, doc=doc)


HBAOLimitParams = _method_params("limit", HBAOParams, "hbao", "HBAO")
HBAOSpreadParams = _method_params("spread", HBAOParams, "hbao", "HBAO")
GTAOLimitParams = _method_params("limit", GTAOParams, "gtao", "GTAO")
GTAOSpreadParams = _method_params("spread", GTAOParams, "gtao", "GTAO")
HBAOPlusLimitParams = _method_params("limit", HBAOPlusParams, "hbao_plus", "HBAO+'s N.V estimator")
HBAOPlusSpreadParams = _method_params("spread", HBAOPlusParams, "hbao_plus",
                                      "HBAO+'s N.V estimator")


@dataclass(frozen=True)
class LimitOut:
    """Output of a ``*_limit`` stage, on the G-buffer's frame (``compare`` judges it).

    Parameters
    ----------
    limit : MethodLimit
        The method's converged limit, its error bar and the counts reached.
    layer : int
        The G-buffer layer evaluated.
    """

    limit: MethodLimit
    layer: int

    @property
    def occlusion(self) -> np.ndarray:
        return self.limit.occlusion

    @property
    def report(self) -> dict:
        """The counts reached, the last change and whether it converged (``details``)."""
        return self.limit.to_dict()


@dataclass(frozen=True)
class SpreadOut:
    """Output of a ``*_spread`` stage, on the G-buffer's frame.

    Parameters
    ----------
    spread : MethodSpread
        The method's per-pixel mean and spread over seeds.
    """

    spread: MethodSpread

    @property
    def report(self) -> dict:
        return {"method": self.spread.method, "seeds": self.spread.seeds,
                "params": dataclasses.asdict(self.spread.params)}


def _hbao_layers(p) -> dict:
    return {"gbuffer": {"layers": p.layer + (p.sample_layers or 1)}}


def _one_layer(p) -> dict:
    return {"gbuffer": {"layers": p.layer + 1}}


def _limit_runner(method_name: str):
    def run(ctx: StageContext) -> LimitOut:
        p = ctx.params
        lim = method_limit(ctx.inputs["gbuffer"].for_band(), method_name, tolerance=p.tolerance,
                           max_count=p.max_count, **p.kernel_kwargs())
        return LimitOut(lim, layer=p.layer)
    return run


def _spread_runner(method_name: str):
    def run(ctx: StageContext) -> SpreadOut:
        p = ctx.params
        return SpreadOut(method_spread(ctx.inputs["gbuffer"].for_band(), method_name, seeds=p.seeds,
                                       **p.kernel_kwargs()))
    return run




# ------------------------------------------------------------------------------ gtao, hbao_plus
def _run_gtao(ctx: StageContext) -> GTAOOut:
    p: GTAOParams = ctx.params
    r = gtao(ctx.inputs["gbuffer"].for_band(), **dataclasses.asdict(p))
    return GTAOOut(r.occlusion, r.bent_normal, layer=p.layer)


def _run_hbao_plus(ctx: StageContext) -> OcclusionOut:
    p: HBAOPlusParams = ctx.params
    return OcclusionOut(hbao_plus(ctx.inputs["gbuffer"].for_band(), **dataclasses.asdict(p)),
                        layer=p.layer)


def _method_stages(name: str, params, limit_params, spread_params, run, outputs, doc, title,
                   needs=_one_layer):
    """The method's stage and its ``_limit`` and ``_spread`` stages, all three with the same
    ``needs`` of the G-buffer."""
    return [
        Stage(name=name, params=params, run=run, needs=needs, outputs=outputs, doc=doc),
        Stage(
            name=f"{name}_limit",
            params=limit_params,
            run=_limit_runner(name),
            needs=needs,
            outputs=(Output(f"{name}_limit_occlusion", lambda o: o.limit.occlusion),
                     Output(f"{name}_limit_error", lambda o: o.limit.error)),
            doc=f"{title}'s own converged limit at these settings (its counts doubled until it "
            "stops changing), with the last change as its error bar.",
        ),
        Stage(
            name=f"{name}_spread",
            params=spread_params,
            run=_spread_runner(name),
            needs=needs,
            outputs=(Output(f"{name}_spread_mean", lambda o: o.spread.mean),
                     Output(f"{name}_spread_spread", lambda o: o.spread.spread),
                     Output(f"{name}_spread_samples", lambda o: o.spread.samples))
            # GTAO's: each seed's bent normals
            + ((Output(f"{name}_spread_bent_normal", lambda o: o.spread.bent_samples,
                       vector=True),) if name == "gtao" else ()),
            doc=f"{title} over several random patterns (seeds): what a correct implementation "
            f"of the same settings may differ by (compare --key {name}_spread"
            + (f"; its bent normals: --key {name}_spread_bent_normal)." if name == "gtao" else ")."),
        ),
    ]


# ------------------------------------------------------------------------------ compare
def _run_compare(ctx: StageContext) -> CompareOut:
    # ctx.inputs holds every output computed before it (sees_all)
    bent = {}
    if ctx.inputs["reference"].reference.bent_normal is not None:
        bent = compare_bent_result(ctx.inputs)
    return CompareOut(compare_result(ctx.inputs), bent)


# ------------------------------------------------------------------------------ the table
PIPELINE = Pipeline(
    [
        Stage(
            name="gbuffer",
            params=GBufferParams,
            run=_run_gbuffer,
            combine=_combine_gbuffer,
            outputs=(
                Output("depth", lambda o: o.gbuffer.depth),
                Output("position", lambda o: o.gbuffer.position, vector=True),
                Output("normal", lambda o: o.gbuffer.normal, vector=True),
                Output("face", lambda o: o.gbuffer.face),
            ),
            doc="Rasterize the scene into a depth-peeled G-buffer (cropped to the scene's camera).",
        ),
        Stage(
            name="reference",
            params=ReferenceParams,
            run=_run_reference,
            needs=lambda p: _layers_for(p.layer),
            outputs=(
                Output("reference_occlusion", lambda o: o.reference.occlusion),
                Output("reference_stderr", lambda o: o.reference.stderr),
                Output("reference_samples", lambda o: o.reference.samples),
                # with bent_normal = true only
                Output("reference_bent_normal", lambda o: o.reference.bent_normal, vector=True),
                Output("reference_bent_normal_stderr_deg",
                       lambda o: o.reference.bent_normal_stderr_deg),
            ),
            doc="Ray-traced ground-truth AO (Embree) with its standard error (and, with "
            "bent_normal = true, the bent normal with its error bar in degrees).",
        ),
        # layer k sampling K layers reads layers k .. k + K - 1
        *_method_stages(
            "hbao", HBAOParams, HBAOLimitParams, HBAOSpreadParams, _run_hbao,
            (Output("hbao_occlusion", lambda o: o.occlusion),),
            "Horizon-based AO (Bavoil et al. 2008) of the G-buffer, per the lecture.",
            "HBAO", needs=_hbao_layers,
        ),
        Stage(
            name="blur",
            params=BlurParams,
            run=_run_blur,
            needs=lambda p: {"hbao": {}, "gbuffer": {}},
            outputs=(Output("blurred_occlusion", lambda o: o.occlusion),),
            doc="Cross-bilateral blur of the HBAO occlusion, guided by the depth of the layer "
            "HBAO ran on.",
        ),
        Stage(
            name="multilayer",
            params=MultilayerParams,
            run=_run_multilayer,
            needs=_multilayer_needs,
            outputs=(Output("multilayer_occlusion", lambda o: o.occlusion),),
            doc="Multi-layer HBAO (Bavoil & Sainz 2009): every peeled layer sampled, on an "
            "enlarged (guard-banded) frame with the radius clamped to it, blurred, cropped.",
        ),
        Stage(
            name="dual_resolution",
            params=DualResolutionParams,
            run=_run_dual,
            needs=_dual_needs,
            outputs=(
                Output("dual_resolution_occlusion", lambda o: o.occlusion, frame="view"),
                Output("dual_resolution_recomputed", lambda o: o.recomputed, frame="view"),
            ),
            doc="Dual-resolution HBAO (Bavoil & Sainz 2009): half-resolution AO, upsampled, "
            "recomputed at full resolution where max - min AO exceeds a threshold.",
        ),
        *_method_stages(
            "gtao", GTAOParams, GTAOLimitParams, GTAOSpreadParams, _run_gtao,
            (Output("gtao_occlusion", lambda o: o.occlusion),
             Output("gtao_bent_normal", lambda o: o.bent_normal, vector=True)),
            "Ground-truth-based AO (Jimenez et al. 2016) of the G-buffer: the cosine-weighted "
            "horizon integral per slice, and the bent normal (variant exact or xegtao).",
            "GTAO",
        ),
        *_method_stages(
            "hbao_plus", HBAOPlusParams, HBAOPlusLimitParams, HBAOPlusSpreadParams,
            _run_hbao_plus, (Output("hbao_plus_occlusion", lambda o: o.occlusion),),
            "HBAO+'s N.V estimator (as nvpro-samples/gl_ssao computes it): a sum of N.V and "
            "falloff-weighted samples, not a horizon method.",
            "HBAO+'s N.V estimator",
        ),
        Stage(
            name="compare",
            params=CompareParams,
            run=_run_compare,
            needs=lambda p: {"gbuffer": {}, "reference": {}},
            sees_all=True,
            doc="Compare every occlusion output with the reference (figures in the report), and "
            "every bent normal in degrees when the reference traced them.",
        ),
    ]
)
"""The built-in stages. ``PIPELINE.with_stages(...)`` extends it; ``ssao_ref.render`` runs it."""


def render(scene, *, effects=None, progress: bool = False) -> Result:
    """Run the built-in stages that the asked-for effects need, each at most once.

    ``PIPELINE.render(scene, ...)`` (:meth:`ssao_ref.pipeline.graph.Pipeline.render`).

    Parameters
    ----------
    scene : Scene
        The scene rendered (mesh, camera and its own ``[effects]``).
    effects : sequence of str or mapping, optional
        The effects to compute: names (parameters from the scene's ``[effects.NAME]``) or a
        mapping ``{name: params}``; None runs the scene's own effects (or just the
        ``gbuffer``).
    progress : bool
        Allow long stages to show a progress bar.

    Returns
    -------
    Result
        Output arrays by name (cropped to the scene camera's view) and a report of the stages
        that ran.
    """
    return PIPELINE.render(scene, effects=effects, progress=progress)
