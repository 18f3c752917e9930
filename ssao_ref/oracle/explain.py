"""One pixel explained: the specifications' trace, where a shader and the oracle part.

:func:`explain` runs the plain specification of each asked-for kernel (``ssao_ref.spec``)
at one pixel of a G-buffer and returns its trace next to the fast kernel's value there (they
are equal to the equality tests' tolerance; the explanation says by how much they differ):

- ``"hbao"`` (:func:`ssao_ref.spec.hbao.hbao_pixel`): per direction the screen points, the
  pixels read, the depth read and moved to the sample point, ``H``, ``sin(theta_H)``,
  ``sin(theta_T + bias)``, ``r``, ``W(r)``, ``AO``, whether the horizon rose, the rise and the
  running ``WAO``;
- ``"multilayer"`` (:func:`ssao_ref.spec.multilayer.multilayer_trace`, HBAO with
  ``sample_layers > 1``): per direction every layer's sample at each location and the best
  choice of layers, found by brute force (small step counts);
- ``"blur"`` (:mod:`ssao_ref.spec.bilateral`): the cross-bilateral filter of HBAO's occlusion at
  the pixel, term by term: each window pixel's ``g_d``, ``g_r`` on depth, weight and value,
  ``k(p)`` (for the separable approximation, the blur stage's default, both passes);
- ``"dual_resolution"`` (:mod:`ssao_ref.spec.dual_resolution`): the half-resolution pixel that
  holds the pixel's centre, its ``max(AO) - min(AO)`` spread, the threshold and the decision,
  the upsampled and the full-resolution values;
- ``"gtao"`` (:func:`ssao_ref.spec.gtao.gtao_pixel`, either variant): per slice its angle, its
  direction perpendicular to the view vector and on screen, the projected normal's angle ``n``
  and length, every sample of both sides (the pixel read, the depth moved to the sample point,
  its horizon cosine, falloff weight, why it is ignored), the two horizons ``h0``, ``h1``, the
  slice's visibility and bent-normal contribution; the visibility, the occlusion and the bent
  normal;
- ``"hbao_plus"`` (:func:`ssao_ref.spec.hbao_plus.hbao_plus_pixel`): per direction the texels
  read, ``|V|``, ``N.V/|V|``, both clamps and the term; the sum, its scale, the map
  ``clamp(1 - 2 AO)`` and the power;
- ``"reference"`` (:func:`ssao_ref.spec.reference.reference_pixel_spec`, the mesh target): the
  rays, their hits and weights, the estimate and its standard error.

:meth:`Explanation.table` prints it, :meth:`Explanation.to_dict` gives JSON, and
:meth:`Explanation.figure` draws the lecture's own picture: each direction as a side view of
the height field, with the tangent line, the samples and the rising horizon.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from .._validation import check_int
from ..methods.hbao import HBAOParams, hbao
from ..pipeline.graph import make_params
from ..raster.gbuffer import GBuffer
from ..spec.hbao import hbao_pixel

__all__ = ["EXPLAINED", "Explanation", "ReferenceExplanation", "explain"]

#: The kernels :func:`explain` can trace.
EXPLAINED = ("hbao", "multilayer", "blur", "dual_resolution", "gtao", "hbao_plus", "reference")

#: Directions drawn by :meth:`Explanation.figure` (the others are in the table and the JSON).
_FIGURE_DIRECTIONS = 8


#: Rays listed by :meth:`Explanation.table` (all of them are in the JSON).
_TABLE_RAYS = 12


@dataclass(frozen=True)
class ReferenceExplanation:
    """The reference specification at one pixel: its estimate, standard error and rays
    (:class:`ssao_ref.spec.reference.RayTrace`; None where nothing was traced: an empty pixel,
    or one whose primary ray misses the mesh), and its bent normal in eye space with its
    error bar in degrees (None where nothing was traced).

    Parameters
    ----------
    estimate : float
        The specification's occlusion estimate at the pixel, in ``[0, 1]``.
    stderr : float
        Its standard error.
    rays : ssao_ref.spec.reference.RayTrace or None
        Every ray and what it met; None where nothing was traced.
    bent_normal_eye : tuple of 3 floats or None
        The unit eye-space bent normal; None where nothing was traced.
    """

    estimate: float
    stderr: float
    rays: Any
    bent_normal_eye: tuple[float, float, float] | None = None

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"estimate": _num(self.estimate), "stderr": _num(self.stderr)}
        r = self.rays
        if r is None:
            out["rays"] = []
            return out
        out.update(point=r.point.tolist(), normal=r.normal.tolist(), towards=r.towards.tolist(),
                   bound=float(r.bound), replicate_means=r.replicate_means.tolist())
        if self.bent_normal_eye is not None:
            out.update(bent_normal_eye=[_num(c) for c in self.bent_normal_eye],
                       bent_normal_stderr_deg=_num(r.bent_normal_stderr_deg))
        out["rays"] = [
            {"origin": r.origin[k].tolist(), "direction": r.direction[k].tolist(),
             "replicate": int(r.replicate[k]), "t": _num(r.t[k]), "face": int(r.face[k]),
             "weight": float(r.weight[k])}
            for k in range(len(r.t))
        ]
        return out


@dataclass(frozen=True)
class Explanation:
    """What :func:`explain` returns for one pixel.

    Parameters
    ----------
    x, y : int
        The pixel (column, row; row 0 at the top).
    hbao : ssao_ref.spec.hbao.PixelTrace or None
        The HBAO specification's trace, when asked for.
    hbao_fast : float or None
        The fast :func:`ssao_ref.hbao`'s occlusion at the pixel, same settings.
    reference : object or None
        The reference specification's trace (:mod:`ssao_ref.spec.reference`), when asked for.
    reference_fast : tuple of (float, float) or None
        The fast :func:`ssao_ref.reference_ao`'s estimate and standard error at the pixel.
    multilayer : ssao_ref.spec.multilayer.PixelTrace or None
        The multi-layer choice's brute-force trace, when asked for.
    multilayer_fast : float or None
        The fast :func:`ssao_ref.hbao` with ``sample_layers`` at the pixel.
    multilayer_effect : float or None
        The ``multilayer`` effect's value at the pixel (after its blur, when it blurs), when
        it was traced as the effect (``multilayer_params``).
    blur, dual_resolution : dict or None
        The blur's and dual resolution's traces (plain data), when asked for.
    blur_fast, dual_resolution_fast : float or None
        The fast kernels' values at the pixel.
    gtao : ssao_ref.spec.gtao.GTAOPixelTrace or None
        GTAO's specification trace, when asked for.
    gtao_fast : tuple of (float, tuple of 3 floats) or None
        The fast :func:`ssao_ref.gtao`'s occlusion and bent normal at the pixel.
    hbao_plus : ssao_ref.spec.hbao_plus.PixelTrace or None
        The N.V estimator's specification trace, when asked for.
    hbao_plus_fast : float or None
        The fast :func:`ssao_ref.hbao_plus`'s occlusion at the pixel.
    params : dict
        The settings each kernel ran with, by kernel.
    """

    x: int
    y: int
    hbao: Any = None
    hbao_fast: float | None = None
    multilayer: Any = None
    multilayer_fast: float | None = None
    multilayer_effect: float | None = None
    blur: dict | None = None
    blur_fast: float | None = None
    dual_resolution: dict | None = None
    dual_resolution_fast: float | None = None
    gtao: Any = None
    gtao_fast: tuple[float, tuple[float, float, float]] | None = None
    hbao_plus: Any = None
    hbao_plus_fast: float | None = None
    reference: Any = None
    reference_fast: tuple[float, float] | None = None
    params: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain JSON-able data (``None`` for NaN and infinities)."""
        out: dict[str, Any] = {"x": self.x, "y": self.y, "params": self.params}
        if self.hbao is not None:
            out["hbao"] = {"spec": self.hbao.to_dict(), "fast": _num(self.hbao_fast),
                           "difference": _num(self.hbao.value - self.hbao_fast)}
        if self.multilayer is not None:
            m = self.multilayer
            out["multilayer"] = {
                "spec": {"value": _num(m.occlusion), "R_px": _num(m.r_px), "directions": [
                    {"phi_rad": d.phi_rad, "sin_theta_T_bias": d.sin_tangent, "WAO": d.wao,
                     "best_layers": list(d.best_layers),
                     "locations": [{"t_px": loc.t_px, "pixel": list(loc.pixel), "samples": [
                         {"layer": smp.layer, "depth_read": _num(smp.depth_read),
                          "depth": _num(smp.depth), "r": _num(smp.r), "AO": _num(smp.ao)}
                         for smp in loc.samples]} for loc in d.locations]}
                    for d in m.directions]},
                "fast": _num(self.multilayer_fast),
                "difference": _num(m.occlusion - self.multilayer_fast),
                "effect": _num(self.multilayer_effect)}
        for name in ("blur", "dual_resolution"):
            trace = getattr(self, name)
            if trace is not None:
                fast = getattr(self, f"{name}_fast")
                out[name] = {"spec": _plain_dict(trace), "fast": _num(fast),
                             "difference": _num(trace["value"] - fast)}
        if self.gtao is not None:
            occ, bent = self.gtao_fast
            out["gtao"] = {"spec": self.gtao.to_dict(), "fast": _num(occ),
                           "fast_bent_normal": [_num(c) for c in bent],
                           "difference": _num(self.gtao.value - occ),
                           "bent_normal_difference_deg": _num(_angle_deg(self.gtao.bent_normal,
                                                                         bent))}
        if self.hbao_plus is not None:
            out["hbao_plus"] = {"spec": self.hbao_plus.to_dict(), "fast": _num(self.hbao_plus_fast),
                                "difference": _num(self.hbao_plus.value - self.hbao_plus_fast)}
        if self.reference is not None:
            est, se = self.reference_fast
            out["reference"] = {"spec": self.reference.to_dict(), "fast": _num(est),
                                "fast_stderr": _num(se)}
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False)

    def table(self) -> str:
        """The trace as text: a header per kernel, then one row per sample (HBAO) or a
        summary of the rays (reference)."""
        lines = [f"pixel x={self.x}, y={self.y} (the pixels read, in the tables below, are "
                 f"(y, x): row first)"]
        if self.hbao is not None:
            lines += _hbao_table(self.hbao, self.hbao_fast)
        if self.multilayer is not None:
            lines += _multilayer_table(self.multilayer, self.multilayer_fast,
                                       self.params.get("multilayer", {}), self.multilayer_effect)
        if self.blur is not None:
            lines += _blur_table(self.blur, self.blur_fast)
        if self.dual_resolution is not None:
            lines += _dual_table(self.dual_resolution, self.dual_resolution_fast)
        if self.gtao is not None:
            lines += _gtao_table(self.gtao, self.gtao_fast)
        if self.hbao_plus is not None:
            lines += _hbao_plus_table(self.hbao_plus, self.hbao_plus_fast)
        if self.reference is not None:
            lines += _reference_table(self.reference, self.reference_fast)
        return "\n".join(lines)

    def figure(self):
        """A matplotlib Figure (no pyplot): each HBAO direction as a side view of the height
        field along its slice, in eye units from ``P``: the samples ``S`` (``|H_xy|`` across,
        ``H_z`` up, towards the eye), the tangent and the biased tangent, and the horizon
        after each rise; ignored samples hollow. Needs the ``plot`` extra."""
        from matplotlib.figure import Figure

        if self.hbao is None or not self.hbao.directions:
            fig = Figure(figsize=(6, 2))
            ax = fig.add_subplot()
            why = "no HBAO trace" if self.hbao is None else f"not sampled ({self.hbao.skipped})"
            ax.text(0.5, 0.5, f"pixel x={self.x}, y={self.y}: {why}", ha="center", va="center")
            ax.set_axis_off()
            return fig
        dirs = self.hbao.directions[:_FIGURE_DIRECTIONS]
        ncols = min(4, len(dirs))
        nrows = math.ceil(len(dirs) / ncols)
        fig = Figure(figsize=(3.6 * ncols, 3.0 * nrows + 0.6), layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False)
        radius = self.hbao.params["radius"]
        for ax, dt in zip(axes.flat, dirs):
            _draw_direction(ax, dt, radius)
        for ax in list(axes.flat)[len(dirs):]:
            ax.set_axis_off()
        more = "" if len(self.hbao.directions) <= _FIGURE_DIRECTIONS else \
            f" (first {_FIGURE_DIRECTIONS} of {len(self.hbao.directions)} directions)"
        fig.suptitle(f"HBAO at pixel x={self.x}, y={self.y}: occlusion {self.hbao.value:.4f} "
                     f"(fast kernel {self.hbao_fast:.4f}){more}")
        return fig


def explain(gbuffer: GBuffer, *, x: int, y: int, effects=("hbao",), mesh=None,
            hbao_params=None, reference_params=None, blur_params=None,
            dual_resolution_params=None, gtao_params=None, hbao_plus_params=None,
            multilayer_params=None) -> Explanation:
    """Trace one pixel through the specifications of the asked-for kernels.

    Parameters
    ----------
    gbuffer : GBuffer
        The input (its camera maps the pixel to eye space).
    x, y : int
        The pixel: column and row (row 0 at the top), inside the G-buffer.
    effects : sequence of {"hbao", "multilayer", "blur", "dual_resolution", "gtao", "hbao_plus", "reference"}
        What to trace (:data:`EXPLAINED`). ``"multilayer"`` is the ``multilayer`` effect when
        ``multilayer_params`` is given (what ``render`` computes), else HBAO with
        ``hbao_params``' ``sample_layers`` (2 if it is 1) on this G-buffer; by brute force:
        ``sample_layers ** steps`` at most :data:`ssao_ref.spec.multilayer.MAX_CHOICES`.
    mesh : trimesh.Trimesh, optional
        The world-space mesh, for ``"reference"`` (the mesh target).
    hbao_params : HBAOParams or mapping, optional
        HBAO's settings (:func:`ssao_ref.hbao`'s keywords); ``"hbao"`` samples one layer,
        ``"multilayer"`` ``sample_layers`` of them.
    reference_params : mapping, optional
        The reference's settings (``radius``, ``samples``, ``weighting``, ``falloff``,
        ``seed``: :func:`ssao_ref.reference_ao`'s keywords).
    blur_params : BlurParams or mapping, optional
        The blur stage's settings (default :class:`ssao_ref.BlurParams`), applied to
        :func:`ssao_ref.hbao`'s occlusion with ``hbao_params``, guided by that layer's depth.
    dual_resolution_params : DualResolutionParams or mapping, optional
        Dual resolution's settings (default :class:`ssao_ref.DualResolutionParams`); it needs
        the mesh and renders at the G-buffer's camera (without a guard band).
    gtao_params : GTAOParams or mapping, optional
        GTAO's settings (:func:`ssao_ref.gtao`'s keywords, either ``variant``).
    hbao_plus_params : HBAOPlusParams or mapping, optional
        The N.V estimator's settings (:func:`ssao_ref.hbao_plus`'s keywords).
    multilayer_params : MultilayerParams or mapping, optional
        The ``multilayer`` effect's settings (``[effects.multilayer]``: ``layers``,
        ``guard_band``, ``blur`` and HBAO's): traced on its own frame, the view enlarged by its
        guard band with its layers (this G-buffer's central part if it has them, else
        rasterized from ``mesh``), HBAO sampling every layer with the radius clamp; its blur is
        not traced, its value after it is given (``multilayer_effect``).

    Returns
    -------
    Explanation
        The traces and the fast kernels' values at the pixel.

    Raises
    ------
    ValueError
        For a pixel outside the G-buffer, an unknown effect, ``"reference"`` without a mesh.

    Examples
    --------
    >>> from ssao_ref import builtin_scene, rasterize
    >>> sc = builtin_scene("corner")
    >>> gb = rasterize(sc.mesh, sc.camera.resized(32, 24))
    >>> e = explain(gb, x=16, y=20, hbao_params={"radius": 0.3})
    >>> abs(e.hbao.value - e.hbao_fast) < 1e-5
    True
    """
    if not isinstance(gbuffer, GBuffer):
        raise ValueError(f"gbuffer must be a GBuffer, got {type(gbuffer).__name__}")
    h, w = gbuffer.shape
    x = check_int(x, "x", minimum=0, maximum=w - 1)
    y = check_int(y, "y", minimum=0, maximum=h - 1)
    if isinstance(effects, str):
        effects = [e.strip() for e in effects.split(",") if e.strip()]
    if not isinstance(effects, (list, tuple)) or not all(isinstance(e, str) for e in effects):
        raise ValueError(f"effects must be names of {', '.join(EXPLAINED)} (a sequence or a "
                         f"comma-separated string); got {effects!r}")
    unknown = [e for e in effects if e not in EXPLAINED]
    if unknown or not effects:
        raise ValueError(f"effects must name some of {', '.join(EXPLAINED)}; got {list(effects)!r}")
    out: dict[str, Any] = {"x": x, "y": y, "params": {}}
    if "multilayer" in effects and multilayer_params is not None:
        (out["multilayer"], out["multilayer_fast"], out["multilayer_effect"],
         out["params"]["multilayer"]) = _explain_multilayer_effect(gbuffer, y, x, mesh,
                                                                   multilayer_params)
    elif "multilayer" in effects:
        from ..spec.multilayer import multilayer_trace

        hp = _hbao_params(hbao_params, single=False)
        kwargs = {f.name: getattr(hp, f.name) for f in fields(hp)}
        k = kwargs.pop("sample_layers") or gbuffer.layers - hp.layer
        k = 2 if k == 1 else k
        if hp.layer + k > gbuffer.layers:
            raise ValueError(f"multilayer samples {k} layers from layer {hp.layer}; the G-buffer "
                             f"has {gbuffer.layers} (rasterize it with layers={hp.layer + k})")
        out["multilayer"] = multilayer_trace(gbuffer, y, x, sample_layers=k, **kwargs)
        mask = np.zeros(gbuffer.shape, bool)
        mask[y, x] = True
        out["multilayer_fast"] = float(hbao(gbuffer, pixels=mask, sample_layers=k, **kwargs)[y, x])
        out["params"]["multilayer"] = {**kwargs, "sample_layers": k}
    if "hbao" in effects:
        hp = _hbao_params(hbao_params)
        kwargs = {f.name: getattr(hp, f.name) for f in fields(hp)}
        out["hbao"] = hbao_pixel(gbuffer, y, x, trace=True, **kwargs)
        mask = np.zeros(gbuffer.shape, bool)
        mask[y, x] = True
        out["hbao_fast"] = float(hbao(gbuffer, pixels=mask, **kwargs)[y, x])
        out["params"]["hbao"] = kwargs
    if "blur" in effects:
        out["blur"], out["blur_fast"], out["params"]["blur"] = _explain_blur(
            gbuffer, y, x, _hbao_params(hbao_params), blur_params)
    if "dual_resolution" in effects:
        if mesh is None:
            raise ValueError("effect 'dual_resolution' needs the mesh (mesh=...): it renders "
                             "the half-resolution G-buffer itself")
        out["dual_resolution"], out["dual_resolution_fast"], out["params"]["dual_resolution"] = \
            _explain_dual(mesh, gbuffer, y, x, dual_resolution_params)
    if "gtao" in effects:
        from ..methods.gtao import GTAOParams, gtao
        from ..spec.gtao import gtao_pixel

        gp = make_params(GTAOParams, gtao_params, "gtao_params")
        kwargs = {f.name: getattr(gp, f.name) for f in fields(gp)}
        out["gtao"] = gtao_pixel(gbuffer, y, x, trace=True, **kwargs)
        mask = np.zeros(gbuffer.shape, bool)
        mask[y, x] = True
        fast = gtao(gbuffer, pixels=mask, **kwargs)
        out["gtao_fast"] = (float(fast.occlusion[y, x]),
                            tuple(float(c) for c in fast.bent_normal[y, x]))
        out["params"]["gtao"] = kwargs
    if "hbao_plus" in effects:
        from ..methods.hbao_plus import HBAOPlusParams, hbao_plus
        from ..spec.hbao_plus import hbao_plus_pixel

        pp = make_params(HBAOPlusParams, hbao_plus_params, "hbao_plus_params")
        kwargs = {f.name: getattr(pp, f.name) for f in fields(pp)}
        out["hbao_plus"] = hbao_plus_pixel(gbuffer, y, x, trace=True, **kwargs)
        # every pixel is computed on its own: the pixel's value in the whole image is its own
        out["hbao_plus_fast"] = float(hbao_plus(gbuffer, **kwargs)[y, x])
        out["params"]["hbao_plus"] = kwargs
    if "reference" in effects:
        if mesh is None:
            raise ValueError("effect 'reference' needs the mesh (mesh=..., --mesh and --view)")
        from ..reference.estimator import reference_ao
        from ..spec.reference import bent_normal_eye, reference_pixel_spec

        rp = dict(reference_params or {})
        rp.pop("target", None)
        est, se, rays = reference_pixel_spec(mesh, gbuffer, y, x, **rp)
        bent = None
        if rays is not None and getattr(rays, "bent_normal", None) is not None:
            bent = tuple(float(c) for c in bent_normal_eye(rays, gbuffer.camera))
        out["reference"] = ReferenceExplanation(float(est), float(se), rays, bent)
        # the fast reference at that pixel alone: a point's estimate does not depend on which
        # other points are traced with it (its pattern is seeded by its own index y W + x)
        single = _only_pixel(gbuffer, y, x)
        fast = reference_ao(mesh, single, **rp)
        out["reference_fast"] = (float(fast.occlusion[y, x]), float(fast.stderr[y, x]))
        out["params"]["reference"] = rp
    return Explanation(**out)


# ---------------------------------------------------------------------------- helpers
def _hbao_params(params, single: bool = True) -> HBAOParams:
    hp = make_params(HBAOParams, params, "hbao_params")
    if single:  # "hbao" is one sampled layer; "multilayer" uses sample_layers
        hp = dataclasses.replace(hp, sample_layers=1)
    return hp


def _explain_blur(gbuffer, y, x, hp, blur_params):
    """The blur stage at (y, x), term by term by the specification's pieces, and the fast
    :func:`ssao_ref.cross_bilateral` there (both on the fast HBAO's occlusion)."""
    from ..methods.bilateral import BlurParams, cross_bilateral
    from ..spec import bilateral as sb

    kw = make_params(BlurParams, blur_params, "blur_params").filter_kwargs()
    hkw = {f.name: getattr(hp, f.name) for f in fields(hp)}
    A = hbao(gbuffer, **hkw).astype(np.float64)
    Z = gbuffer.depth[hp.layer].astype(np.float64)
    rule = (kw["range"], kw["depth_threshold"] if kw["range"] == "step" else kw["sigma_range"],
            bool(kw["relative"]))
    r, border, H, W = kw["radius"], kw["border"], *A.shape

    def terms(values, py, px, offsets):
        rows, total, k = [], 0.0, 0.0
        for dy, dx in offsets:
            qy, qx = sb.border_index(py + dy, H, border), sb.border_index(px + dx, W, border)
            gd = sb.g_d(dy, dx, kw["sigma_spatial"])
            gr = sb.depth_range(Z[py, px], Z[qy, qx], rule)
            rows.append({"dy": dy, "dx": dx, "pixel": (qy, qx), "A": float(values[qy, qx]),
                         "Z": float(Z[qy, qx]), "g_d": gd, "g_r": gr, "weight": gd * gr})
            total += gd * gr * float(values[qy, qx])
            k += gd * gr
        return {"at": (py, px), "terms": rows, "k": k,
                "value": sb.normalise(total, k, float(values[py, px]))}

    if kw["separable"]:  # the horizontal pass at each row the vertical pass reads, then it
        horizontal = A.copy()
        column = [sb.border_index(y + d, H, border) for d in range(-r, r + 1)]
        first = {}
        for qy in sorted(set(column)):
            first[qy] = terms(A, qy, x, [(0, d) for d in range(-r, r + 1)])
            horizontal[qy, x] = first[qy]["value"]
        passes = [first[y], terms(horizontal, y, x, [(d, 0) for d in range(-r, r + 1)])]
    else:
        passes = [terms(A, y, x, sb.window_offsets(r, kw["window"]))]
    trace = {"input": float(A[y, x]), "separable": kw["separable"], "passes": passes,
             "value": passes[-1]["value"]}
    fast = float(cross_bilateral(A.astype(gbuffer.dtype), gbuffer.depth[hp.layer], **kw)[y, x])
    return trace, fast, {**kw, "hbao": hkw}


def _explain_multilayer_effect(gbuffer, y, x, mesh, params):
    """The ``multilayer`` effect at one pixel, as the render's stage computes it: the trace of
    its HBAO (every layer sampled, the radius clamped) on its own frame, the fast kernel there,
    the effect's value after its blur, and the settings."""
    from ..methods.bilateral import BlurParams, cross_bilateral
    from ..pipeline.stages import MultilayerParams
    from ..raster.rasterizer import rasterize
    from ..spec.multilayer import multilayer_trace

    mp = make_params(MultilayerParams, params, "multilayer_params")
    band, clamp = mp.band()
    g0 = gbuffer.camera.guard_band
    from_mesh = gbuffer.layers < mp.layers or g0 < band
    if from_mesh:
        if mesh is None:
            raise ValueError(
                f"the multilayer effect needs {mp.layers} depth-peeled layers and a guard band of "
                f"{band} px; the G-buffer has {gbuffer.layers} layer(s) and {g0} px: give the "
                "mesh (mesh=..., or --mesh and --view with --depth) to rasterize them")
        gb = rasterize(mesh, gbuffer.camera.without_guard_band().with_guard_band(band),
                       layers=mp.layers)
    else:  # (the camera a rasterization of that frame has, bit for bit)
        gb = gbuffer.crop_guard_band(band, gbuffer.camera.without_guard_band().with_guard_band(band))
    py, px = y - g0 + band, x - g0 + band
    if not (0 <= py < gb.shape[0] and 0 <= px < gb.shape[1]):
        raise ValueError(f"pixel (x={x}, y={y}) lies in the G-buffer's guard band beyond the "
                         f"multilayer effect's own ({band} px): outside the frame it computes")
    kw = dict(mp.hbao_kwargs(), max_radius_px=clamp)
    trace = multilayer_trace(gb, py, px, sample_layers=mp.layers, **kw)
    full = hbao(gb, sample_layers=mp.layers, **kw)
    fast = float(full[py, px])
    effect = fast
    if mp.blur:
        effect = float(cross_bilateral(full, gb.depth[0], **BlurParams().filter_kwargs())[py, px])
    record = {**kw, "sample_layers": mp.layers, "guard_band": band, "blur": mp.blur,
              "rasterized_from_mesh": from_mesh, "pixel_on_its_frame": [py, px]}
    return trace, fast, effect, record


def _explain_dual(mesh, gbuffer, y, x, params):
    """Dual resolution at (y, x) by the specification's rules: the decision on the
    half-resolution AO (:func:`ssao_ref.dual_resolution_ao`'s, itself HBAO), the upsampled
    value by the specification's joint bilateral upsample at the pixel (on the half-resolution
    depth rasterized as dual resolution rasterizes it), the recomputed value by HBAO's
    specification; and the fast kernel's value there."""
    from ..methods.dual_resolution import DualResolutionParams, dual_resolution_ao
    from ..raster.rasterizer import rasterize
    from ..spec import bilateral as sb
    from ..spec import dual_resolution as sd

    kw = make_params(DualResolutionParams, params, "dual_resolution_params").function_kwargs()
    if gbuffer.camera.guard_band or kw["guard_band"]:
        raise ValueError("explain's dual_resolution takes a camera and settings without a guard band")
    if kw["layers"] != 1:
        raise ValueError(f"explain's dual_resolution traces one layer (layers = 1), got "
                         f"{kw['layers']}")
    res = dual_resolution_ao(mesh, gbuffer.camera, gbuffer=gbuffer, **kw)  # its own full-resolution pass
    (h, w), (H, W) = res.half_occlusion.shape, res.occlusion.shape
    i, j = sd.containing_half_pixel(y, H, h), sd.containing_half_pixel(x, W, w)
    spread = sd.spread_pixel(res.half_occlusion, i, j, kw["kernel"])
    covered = bool(res.covered[y, x])
    recompute = covered and (sd.threshold_zero_recomputes_all(kw["threshold"])
                             or sd.above_threshold(spread, kw["threshold"]))
    hp = {k: kw[k] for k in kw if k in {f.name for f in fields(HBAOParams)}}
    full = None
    if recompute:  # HBAO's specification at full resolution, at that pixel
        full = float(hbao_pixel(gbuffer, y, x, **hp))
    upsampled = 0.0
    if covered:
        half_depth = rasterize(mesh, gbuffer.camera.downsampled(2)).depth[0]
        u = sd.UPSAMPLE
        rule = (u["range"], u["depth_threshold"], u["relative"])
        upsampled = float(sb.joint_bilateral_upsample_pixel(
            res.half_occlusion, half_depth.astype(res.half_occlusion.dtype),
            gbuffer.depth[0].astype(res.half_occlusion.dtype), y, x, u["radius"],
            u["sigma_spatial"], rule, u["border"], u["scale"]))
    value = sd.dual_resolution_pixel(recompute, full, upsampled) if covered else 0.0
    trace = {"half_pixel": (i, j), "half_shape": (h, w), "spread": float(spread),
             "threshold": kw["threshold"], "kernel": kw["kernel"], "covered": covered,
             "recomputed": recompute, "recomputed_fast": bool(res.recomputed[y, x]),
             "upsampled": upsampled, "upsampled_fast": float(res.upsampled[y, x]),
             "full_resolution": full, "value": float(value), "hbao": hp}
    return trace, float(res.occlusion[y, x]), kw


def _plain_dict(d):
    if isinstance(d, dict):
        return {k: _plain_dict(v) for k, v in d.items()}
    if isinstance(d, (list, tuple)):
        return [_plain_dict(v) for v in d]
    if isinstance(d, (float, np.floating)):
        return _num(d)
    if isinstance(d, np.integer):
        return int(d)
    return d


def _blur_table(t, fast) -> list[str]:
    kind = "separable (two 1-D passes)" if t["separable"] else "exact double sum"
    lines = [f"blur (spec, {kind}) {t['value']:.6f}, fast {fast:.6f}, difference "
             f"{t['value'] - fast:+.2e}; input (HBAO) {t['input']:.6f}"]
    for n, ps in enumerate(t["passes"]):
        lines.append(f"  pass {n + 1} at {ps['at']}: k(p)={ps['k']:.4f} -> {ps['value']:.6f}")
        for term in ps["terms"]:
            if term["weight"] == 0.0 and term["g_r"] == 0.0:
                note = "  (g_r = 0: across a depth step or empty)"
            else:
                note = ""
            lines.append(f"    ({term['dy']:+d},{term['dx']:+d}) read {term['pixel']}  "
                         f"A={term['A']:.4f} Z={_f(term['Z'])} g_d={term['g_d']:.4f} "
                         f"g_r={term['g_r']:.3f} w={term['weight']:.4f}{note}")
    return lines


def _dual_table(t, fast) -> list[str]:
    full = "-" if t["full_resolution"] is None else f"{t['full_resolution']:.6f}"
    hp = t["hbao"]
    if not t["covered"]:
        return [f"dual resolution (spec) {t['value']:.6f}, fast {fast:.6f}: an empty pixel "
                "(0 in both)"]
    return [f"dual resolution (spec) {t['value']:.6f}, fast {fast:.6f}, difference "
            f"{t['value'] - fast:+.2e}; its own HBAO settings ([effects.dual_resolution]): "
            f"radius={hp['radius']} directions={hp['directions']} steps={hp['steps']} "
            f"angle_bias_deg={hp['angle_bias_deg']}",
            f"  half pixel (y, x) = {tuple(t['half_pixel'])} of {tuple(t['half_shape'])}: spread "
            f"max - min over {t['kernel']}x{t['kernel']} = {t['spread']:.4f} vs threshold "
            f"{t['threshold']:g} -> "
            f"{'recomputed at full resolution' if t['recomputed'] else 'upsampled'} "
            f"(fast kernel: {'recomputed' if t['recomputed_fast'] else 'upsampled'})",
            f"  upsampled (spec) {t['upsampled']:.6f} (fast {t['upsampled_fast']:.6f}), full "
            f"resolution HBAO (spec) {full}"]


def _only_pixel(gbuffer: GBuffer, y: int, x: int) -> GBuffer:
    """The G-buffer with every other pixel of layer 0 empty (its depth error kept)."""
    depth = np.full_like(gbuffer.depth, np.inf)
    depth[:, y, x] = gbuffer.depth[:, y, x]
    return dataclasses.replace(gbuffer, depth=depth)


def _num(v):
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _f(v, fmt="{:.4f}") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return fmt.format(v)


def _hbao_table(t, fast) -> list[str]:
    p = t.params
    lines = [f"HBAO (spec) {t.value:.6f}, fast kernel {fast:.6f}, difference "
             f"{t.value - fast:+.2e}; R={p['radius']:g} directions={p['directions']} "
             f"steps={p['steps']} bias={p['angle_bias_deg']:g} deg attenuation="
             f"{p['attenuation']}"]
    if t.skipped:
        lines.append(f"  not sampled: {t.skipped} (z_P={_f(t.z_P)}, R_px={_f(t.R_px)})")
        return lines
    lines.append(f"  z_P={t.z_P:.5f}  P={_vec(t.P)}  N={_vec(t.N)}  R_px={t.R_px:.3f}  "
                 f"step={t.step_px:.3f} px  rotation={math.degrees(t.rotation_rad):.2f} deg  "
                 f"jitter={t.jitter:.4f}")
    head = (f"  {'k':>3} {'t px':>7} {'read (y,x)':>11} {'z read':>9} {'z_S':>9} "
            f"{'sinH':>8} {'sinT+b':>8} {'r':>7} {'W':>7} {'AO':>8} {'rise':>8} {'WAO':>8}  note")
    for dt in t.directions:
        lines.append(f"  direction {dt.i}: phi={math.degrees(dt.phi_rad):.2f} deg  "
                     f"sin(theta_T)={dt.sin_theta_T:+.4f}  sin(theta_T+bias)="
                     f"{dt.sin_theta_T_bias:+.4f}  WAO={dt.WAO:.5f}")
        lines.append(head)
        for s in dt.samples:
            read = "-" if s.pixel is None else f"({s.pixel[0]},{s.pixel[1]})"
            note = s.ignored or ("rose" if s.horizon_rose else "")
            lines.append(
                f"  {s.k:>3} {s.t_px:>7.3f} {read:>11} {_f(s.depth_read):>9} {_f(s.depth):>9} "
                f"{_f(s.sin_theta_H, '{:+.4f}'):>8} {s.sin_theta_T_bias:>+8.4f} "
                f"{_f(s.r, '{:.3f}'):>7} {_f(s.W, '{:.3f}'):>7} {_f(s.AO, '{:+.4f}'):>8} "
                f"{s.rise:>8.4f} {s.WAO:>8.4f}  {note}")
    lines.append(f"  mean WAO {t.mean_WAO:.6f} -> occlusion {t.value:.6f} (clipped to [0, 1])")
    return lines


def _angle_deg(a, b) -> float | None:
    """Angle between two 3-vectors in degrees (None when either is zero: an empty pixel)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0.0 or nb == 0.0:
        return None
    c = float(np.dot(a, b)) / (na * nb)
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def _gtao_table(t, fast) -> list[str]:
    occ, bent = fast
    p = t.params
    angle = _angle_deg(t.bent_normal, bent)
    lines = [f"GTAO {p['variant']} (spec) {t.value:.6f}, fast kernel {occ:.6f}, difference "
             f"{t.value - occ:+.2e}; bent normal {_vec(t.bent_normal)} (fast "
             f"{_vec(bent)}, {'-' if angle is None else format(angle, '.2e')} deg apart); "
             f"R={p['radius']:g} slices={p['slices']} steps={p['steps']} per side"]
    if t.skipped:
        lines.append(f"  not sampled: {t.skipped} (z_P={_f(t.z_P)}, R_px={_f(t.R_px)})")
        return lines
    lines.append(f"  z_P={t.z_P:.5f}  P={_vec(t.P)}  V={_vec(t.V)}  N={_vec(t.N)}  "
                 f"R_eff={t.R_eff:.4f}  R_px={t.R_px:.3f}  rotation="
                 f"{math.degrees(t.rotation_rad):.2f} deg  jitter={t.jitter:.4f}")
    head = (f"  {'side':>4} {'j':>3} {'t px':>7} {'read (y,x)':>11} {'z read':>9} {'z_S':>9} "
            f"{'r':>7} {'cos h':>8} {'weight':>7} {'max cos':>8}  note")
    for sl in t.slices:
        lines.append(f"  slice {sl.k}: phi={math.degrees(sl.phi_rad):.2f} deg  t={_vec(sl.t)}  "
                     f"screen d=({sl.d[0]:+.4f}, {sl.d[1]:+.4f})  n={math.degrees(sl.n_rad):+.2f} "
                     f"deg  |n_p|={sl.n_p_length:.4f} (weight {sl.n_p_weight:.4f})")
        lines.append(head)
        for s in sl.samples:
            read = "-" if s.pixel is None else f"({s.pixel[0]},{s.pixel[1]})"
            lines.append(
                f"  {s.side:>+4d} {s.j:>3} {s.t_px:>7.3f} {read:>11} {_f(s.depth_read):>9} "
                f"{_f(s.depth):>9} {_f(s.r, '{:.3f}'):>7} {_f(s.cos_h, '{:+.4f}'):>8} "
                f"{_f(s.weight, '{:.3f}'):>7} {s.horizon_cos:>+8.4f}  {s.ignored or ''}")
        lines.append(f"    horizons h0={math.degrees(sl.h0_rad):+.2f} deg, "
                     f"h1={math.degrees(sl.h1_rad):+.2f} deg (clamped to the normal's "
                     f"hemisphere) -> slice visibility {sl.visibility:.5f}")
    lines.append(f"  mean visibility {t.visibility_mean:.6f} -> visibility {t.visibility:.6f} -> "
                 f"occlusion {t.value:.6f}")
    return lines


def _hbao_plus_table(t, fast) -> list[str]:
    p = t.params
    lines = [f"HBAO+ N.V (spec) {t.value:.6f}, fast kernel {fast:.6f}, difference "
             f"{t.value - fast:+.2e}; R={p['radius']:g} directions={p['directions']} "
             f"steps={p['steps']} N.V bias={p['ndotv_bias']:g} power={p['power']:g}"]
    if t.skipped:
        lines.append(f"  not sampled: {t.skipped} (z_P={_f(t.z_P)})")
        return lines
    lines.append(f"  z_P={t.z_P:.5f}  P={_vec(t.P)}  N={_vec(t.N)}  R_px={_f(t.R_px, '{:.3f}')} "
                 f"(half size)  step={_f(t.step_px, '{:.3f}')} px  rotation="
                 f"{math.degrees(t.rotation_rad):.2f} deg  jitter={t.jitter:.4f}")
    head = (f"  {'k':>3} {'t px':>7} {'texel':>11} {'z read':>9} {'|V|':>8} {'N.V/|V|':>8} "
            f"{'clamp':>7} {'falloff':>7} {'term':>7}  note")
    for dt in t.directions:
        lines.append(f"  direction {dt.i}: phi={math.degrees(dt.phi_rad):.2f} deg  "
                     f"d=({dt.d[0]:+.4f}, {dt.d[1]:+.4f})  sum={dt.sum:.5f}")
        lines.append(head)
        for s in dt.samples:
            read = "-" if s.texel is None else f"({s.texel[0]},{s.texel[1]})"
            lines.append(
                f"  {s.k:>3} {s.t_px:>7.3f} {read:>11} {_f(s.depth_read):>9} "
                f"{_f(s.V_length):>8} {_f(s.NdotV, '{:+.4f}'):>8} "
                f"{_f(s.ndotv_clamped, '{:.3f}'):>7} {_f(s.falloff_clamped, '{:.3f}'):>7} "
                f"{s.term:>7.4f}  {s.ignored or ''}")
    lines.append(f"  sum {t.sum:.5f} x scale {t.scale:.5f} = AO {t.AO:.5f}; visibility "
                 f"clamp(1 - 2 AO) = {t.visibility:.5f}, ^power = {t.visibility_pow:.5f} -> "
                 f"occlusion {t.value:.6f}")
    return lines


def _multilayer_table(t, fast, params, effect=None) -> list[str]:
    lines = [f"multi-layer HBAO (spec, brute force over every choice of layers) {t.occlusion:.6f}, "
             f"fast kernel {fast:.6f}, difference {t.occlusion - fast:+.2e}; "
             f"sample_layers={params.get('sample_layers')} steps={params.get('steps')}"
             f" directions={params.get('directions')} radius={params.get('radius')}"]
    if "guard_band" in params:  # the multilayer effect's own frame
        at = params.get("pixel_on_its_frame")
        lines.append(
            f"  the multilayer effect: a guard band of {params['guard_band']} px (this pixel at "
            f"(y={at[0]}, x={at[1]}) of its frame), the radius clamped to "
            f"{params.get('max_radius_px')} px"
            + (", rasterized from the mesh" if params.get("rasterized_from_mesh") else "")
            + (f"; after its blur the effect gives {effect:.6f} (the blur is not traced)"
               if params.get("blur") else "; no blur: the effect gives the value above"))
    lines.append("  (per location: L<layer> z=depth r=|S-P|/R AO; a layer without a counting "
                 "sample is ignored there; samples read at pixel (y, x))")
    for i, d in enumerate(t.directions):
        layers = " ".join(str(k) for k in d.best_layers)
        lines.append(f"  direction {i}: phi={math.degrees(d.phi_rad):.2f} deg  best layers per "
                     f"step [{layers}]  WAO={d.wao:.5f}")
        for loc in d.locations:
            cands = "  ".join(
                f"L{smp.layer}: z={_f(smp.depth, '{:.4f}')} r={_f(smp.r, '{:.3f}')} "
                f"AO={_f(smp.ao, '{:+.4f}')}" for smp in loc.samples)
            lines.append(f"    t={loc.t_px:6.3f} px  read {loc.pixel}  {cands}")
    return lines


def _reference_table(t, fast) -> list[str]:
    est, se = fast
    lines = [f"reference (spec, trimesh's NumPy intersector) {t.estimate:.5f} +- {t.stderr:.5f}; "
             f"fast (Embree) {est:.5f} +- {se:.5f}; difference {t.estimate - est:+.2e}"]
    r = t.rays
    if r is None:
        lines.append("  nothing traced (an empty pixel, or its primary ray misses the mesh)")
        return lines
    lines.append(f"  point {_vec(r.point)}  normal {_vec(r.normal)}  towards {_vec(r.towards)}  "
                 f"origin offset bound {r.bound:.2e}")
    lines.append(f"  {len(r.t)} rays, {int(r.occluded.sum())} blocked; replicate means "
                 + " ".join(f"{m:.3f}" for m in r.replicate_means))
    if t.bent_normal_eye is not None:
        lines.append(f"  bent normal (eye space) {_vec(t.bent_normal_eye)} +- "
                     f"{_f(r.bent_normal_stderr_deg, '{:.2f}')} deg")
    lines.append(f"  {'ray':>4} {'rep':>4} {'direction':>28} {'t':>9} {'face':>7} {'weight':>7}")
    for k in range(min(_TABLE_RAYS, len(r.t))):
        lines.append(f"  {k:>4} {int(r.replicate[k]):>4} {_vec(r.direction[k]):>28} "
                     f"{_f(float(r.t[k]), '{:.4f}'):>9} {int(r.face[k]):>7} {float(r.weight[k]):>7.3f}")
    if len(r.t) > _TABLE_RAYS:
        lines.append(f"  ... {len(r.t) - _TABLE_RAYS} more rays in the JSON")
    return lines


def _vec(v) -> str:
    return "-" if v is None else "(" + ", ".join(f"{c:+.4f}" for c in v) + ")"


def _draw_direction(ax, dt, radius):
    """One direction's side view: across |H_xy| (eye units along the slice), up H_z."""
    ax.axhline(0.0, color="0.85", lw=0.8)
    ax.axvline(0.0, color="0.85", lw=0.8)
    reach = radius
    # the tangent and the biased tangent, as lines of slope tan(theta) from P
    for sin_t, style, label in ((dt.sin_theta_T, "-", "tangent"),
                                (dt.sin_theta_T_bias, "--", "tangent + bias")):
        cos_t = math.sqrt(max(0.0, 1.0 - sin_t * sin_t))
        ax.plot([0.0, reach * cos_t], [0.0, reach * sin_t], style, color="tab:blue", lw=1,
                label=label)
    xs, zs, used = [], [], []
    for s in dt.samples:
        if s.H is None:
            continue
        across = math.hypot(s.H[0], s.H[1])
        xs.append(across)
        zs.append(s.H[2])
        used.append(s.ignored is None)
        if s.horizon_rose:  # the horizon after this rise: the line from P through S
            ax.plot([0.0, across], [0.0, s.H[2]], color="tab:red", lw=0.8, alpha=0.7)
    xs, zs, used = np.array(xs), np.array(zs), np.array(used, bool)
    if xs.size:
        ax.plot(xs[used], zs[used], "o", color="k", ms=4, label="samples S")
        ax.plot(xs[~used], zs[~used], "o", mfc="none", color="0.5", ms=4, label="ignored")
        ax.plot(xs, zs, color="0.6", lw=0.6)  # the height field along the slice
    circle = np.linspace(-math.pi / 2, math.pi / 2, 100)  # the sphere of radius R, seen side on
    ax.plot(radius * np.cos(circle), radius * np.sin(circle), ":", color="0.7", lw=0.8)
    ax.set_title(f"direction {dt.i}: phi {math.degrees(dt.phi_rad):.0f} deg, WAO {dt.WAO:.3f}",
                 fontsize=9)
    ax.set_xlabel("|H_xy| (eye units)", fontsize=8)
    ax.set_ylabel("H_z (towards the eye)", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=7)
    if dt.i == 0:
        ax.legend(fontsize=6, loc="upper right")
