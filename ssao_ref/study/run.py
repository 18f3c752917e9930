"""What accuracy costs in time: every method's cost knobs swept against a converged reference.

``ssao-ref study [--scenes a,b] [--quick] [--out DIR]`` (:func:`main`) runs, on built-in scenes
rasterized at a small size, every configuration of :func:`plan` and measures, for each, the
median wall time of several interleaved runs and its error against a converged ray-traced
reference of the estimand the method converges to. It writes ``study.json`` (everything),
``study.csv`` (one row per configuration), ``study.md`` (the tables), ``study.npz`` (the
per-pixel references, limits and error parts of the figures) and, with matplotlib installed,
the figures of :mod:`ssao_ref.study.figures` (PNG and SVG).

The families of configurations (:func:`plan`, :func:`quick_plan`):

- ``hbao``: directions x steps, attenuation on and off, angle bias, every ``sampling`` that
  :func:`ssao_ref.hbao` offers (``ssao_ref.methods.hbao.SAMPLINGS``);
- ``blur``: HBAO followed by no blur, the separable or the exact cross-bilateral filter
  (:class:`ssao_ref.BlurParams` defaults: a 15 x 15 window; and a 5 x 5 one);
- ``layers``: HBAO sampling the first 1..4 depth-peeled layers, with and without a guard band
  of ``b`` pixels (both with the projected radius clamped to ``b``: the lecture's "clamp filter
  kernel size with a parameter B", so that only the band differs);
- ``dual``: :func:`ssao_ref.dual_resolution_ao` at several thresholds;
- ``gtao`` and ``xegtao``: :func:`ssao_ref.gtao` (``variant="exact"``, ``"xegtao"``), slices x
  steps per side;
- ``hbao_plus``: HBAO+'s N.V estimator :func:`ssao_ref.hbao_plus`, directions x steps, at its
  shipped bias and power;
- ``reference``: :func:`ssao_ref.reference_ao` itself at 16 ... 4096 rays per pixel, against
  the converged reference (another seed).

The estimands
-------------
Every configuration is measured against the mesh reference of the estimand its method claims
(:func:`estimand`; DESIGN.md, "The reference estimands"): for the HBAO families
``reference_ao(weighting="uniform", radius=R, target="mesh")`` with ``falloff="quadratic"``
when HBAO's attenuation is on and ``"none"`` when off, what ``sin(theta_H) - sin(theta_T)``
with ``W(r) = 1 - r^2`` integrates; for GTAO (both variants) the cosine-weighted estimand
``weighting="cosine"``, ``falloff="none"`` at the same ``R``, what its inner integral
computes; for the N.V estimator what :func:`ssao_ref.matching_reference` names for it. An
angle bias has no counterpart in the reference: a biased configuration is measured against the
bias-0 estimand, so its error includes what the bias removes (as are the N.V estimator's bias
and power, and XeGTAO's deviations: the error of a variant includes what it changes). The reference is adaptive (``target_stderr``, :data:`TARGET_STDERR` per pixel;
the quick run uses :data:`QUICK_TARGET_STDERR`) with a cap of :data:`REFERENCE_SAMPLES_CAP`
rays; the stderr reached is reported.

The error split
---------------
Per covered pixel, with ``limit`` the kernel's own converged limit, ``hf`` the ray-traced
height field (``target="heightfield"``, same estimand) and ``mesh`` the mesh reference::

    kernel - mesh = (kernel - limit) + (limit - hf) + (hf - mesh)
                     discretization    horizon model   missing information

exactly, so the mean signed errors of the three parts add up to the total bias (to rounding).
Their RMSEs do not add (the parts are correlated). The parts:

- *discretization*: the kernel at its directions x steps against the same kernel converged;
- *horizon model*: the converged kernel against the exact integral over the height field.
  HBAO counts everything below the highest height-field sample within R of a slice as
  blocked, ignores samples beyond R (the solid column behind a silhouette, which the closed
  height field counts) and slices along the view ray; a bias adds its own offset here;
- *missing information*: the height field against the mesh: what the depth buffer does not
  show (geometry behind the first surface, outside the view).

The converged limit of a kernel is :func:`ssao_ref.hbao` with the configuration's own
parameters at :data:`LIMIT_LEVEL` x :data:`LIMIT_LEVEL` directions x steps (jitter on, seed 0,
as every configuration): the RMSE change from :data:`LIMIT_CHECK_LEVEL` squared to it is
printed and stored, and must stay below :data:`LIMIT_BOUND` (the change estimates the limit's
own error: HBAO's discretization error falls like ``1 / N`` here, measured, so the error of
the 64 x 64 run is about the 32 -> 64 change). Where it does not, both levels are doubled,
up to :data:`LIMIT_MAX_LEVEL` (the limit is then the last level; its check, the change from
the one before, is reported with both levels). For the blur and dual-resolution families the
limit is that of the HBAO they start from, so their "discretization" includes the filter's and
the upsampling's effect; for multi-layer configurations it is multi-layer HBAO at
:data:`MULTILAYER_LIMIT_LEVEL` x :data:`MULTILAYER_LIMIT_LEVEL` (checked from half of it, the
same levels as one layer's), and its check is reported like the others'.

Time
----
Cost is the wall time beyond the one-layer full-resolution G-buffer that the frame needs
anyway: the HBAO call; HBAO and the blur; for ``layers`` the HBAO call plus the extra
rasterization (median time of the K-layer, guard-banded G-buffer minus that of the plain one);
for ``dual`` the whole :func:`~ssao_ref.dual_resolution_ao` call given the full-resolution
G-buffer (its half-resolution rasterization included); for ``reference`` the tracing. Each is
the median of ``repeats`` runs, interleaved (round-robin over the configurations of a scene)
so that a change of machine load spreads over all of them.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import platform
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..methods.bilateral import BlurParams, cross_bilateral
from ..methods.dual_resolution import dual_resolution_ao
from ..methods.gtao import gtao
from ..methods.hbao import SAMPLINGS, hbao
from ..methods.hbao_plus import HBAOPlusParams, hbao_plus
from ..oracle.buffers import FileSet
from ..oracle.metrics import compare
from ..raster.rasterizer import rasterize
from ..reference.estimator import reference_ao
from ..scene.scenes import builtin_scene, builtin_scene_names

__all__ = [
    "Plan",
    "plan",
    "quick_plan",
    "run_study",
    "pareto_front",
    "write_outputs",
    "load_study",
    "knob_effects",
    "main",
    "PARTS",
    "error_figures",
    "error_split",
    "estimand",
    "FAMILIES",
    "RADIUS",
    "TARGET_STDERR",
    "QUICK_TARGET_STDERR",
    "REFERENCE_SAMPLES_CAP",
    "LIMIT_LEVEL",
    "LIMIT_CHECK_LEVEL",
    "LIMIT_BOUND",
    "LIMIT_MAX_LEVEL",
    "configuration_limit",
    "limit_levels",
    "MULTILAYER_LIMIT_LEVEL",
]

#: Eye-space AO radius of every configuration and reference, in world units (the built-in
#: scenes are room-sized: 0.5 is the default scene's radius).
RADIUS = 0.5
#: Per-pixel standard error the converged reference is sampled to (adaptive).
TARGET_STDERR = 0.005
#: The looser target of ``--quick`` (said so in its output).
QUICK_TARGET_STDERR = 0.01
#: Cap of rays per pixel of the adaptive reference; at 160x120 the built-in scenes reach
#: 0.005 everywhere with 50-320 rays per pixel on average (measured).
REFERENCE_SAMPLES_CAP = 16384
#: Directions and steps (GTAO: slices and steps) of a kernel's converged limit.
LIMIT_LEVEL = 64
#: The level the limit's RMSE change is measured from (to :data:`LIMIT_LEVEL`).
LIMIT_CHECK_LEVEL = 32
#: Bound on the RMSE change of the limit from LIMIT_CHECK_LEVEL^2 to LIMIT_LEVEL^2: with the
#: ~1/N convergence measured here, it is also about the limit's own RMSE (measured on the
#: built-in scenes at 64x48 and 160x120: 0.002-0.007).
LIMIT_BOUND = 0.01
#: The largest level a limit is doubled to while its change is not below :data:`LIMIT_BOUND`
#: (one-layer configurations; multi-layer ones stay at :data:`MULTILAYER_LIMIT_LEVEL`). At
#: 160x120 on cornell-box, GTAO exact's change is 0.0152 from 32 to 64 and 0.0074 from 64 to
#: 128, XeGTAO's 0.0115 and 0.0028; a 128 x 128 GTAO takes 4-6 s there.
LIMIT_MAX_LEVEL = 128
#: The limit level of multi-layer configurations (checked from half of it). 16 x 16 (checked
#: from 8 x 8) did not converge; 32 x 32 neither (cornell-box: 0.018-0.019 from 16 x 16); at
#: 64 x 64 the change from 32 x 32 is 0.003-0.009 on the built-in scenes (cornell-box the
#: most), below LIMIT_BOUND, and a scene's six multi-layer limits take 49-239 s of CPU
#: (``benchmarks/bench_multilayer_limits.py``).
MULTILAYER_LIMIT_LEVEL = LIMIT_LEVEL
#: Seed of every kernel and of the converged reference; the reference family uses another one.
SEED = 0
REFERENCE_ROW_SEED = 1
#: The three parts of the error split, in order (module docstring).
PARTS = ("discretization", "horizon_model", "missing_information")

_FALLOFF = {True: "quadratic", False: "none"}

#: The families of configurations, in the order of the tables.
FAMILIES = ("hbao", "blur", "layers", "dual", "gtao", "xegtao", "hbao_plus", "reference")


def estimand(family: str, attenuation: bool = True) -> tuple[str, str]:
    """``(weighting, falloff)`` of the reference a family's configurations are measured
    against (radius :data:`RADIUS`, the mesh; module docstring, "The estimands").

    Parameters
    ----------
    family : str
        One of :data:`FAMILIES`.
    attenuation : bool
        For the HBAO families: whether HBAO's attenuation is on (quadratic falloff) or off.

    Returns
    -------
    (str, str)
        The ``weighting`` and ``falloff`` of :func:`ssao_ref.reference_ao`.

    Examples
    --------
    >>> estimand("hbao", attenuation=False), estimand("gtao")
    (('uniform', 'none'), ('cosine', 'none'))
    """
    if family in ("gtao", "xegtao"):
        return ("cosine", "none")
    if family == "hbao_plus":
        from ..oracle.metrics import matching_reference

        ref = matching_reference(HBAOPlusParams(radius=RADIUS))
        return (ref.weighting, ref.falloff)
    return ("uniform", _FALLOFF[bool(attenuation)])


def _estimand_text(est: tuple[str, str]) -> str:
    return f"{est[0]}, radius {RADIUS:g}, falloff {est[1]}, mesh"


# ================================================================================ the plan
@dataclass(frozen=True)
class Plan:
    """The configurations and inputs of one study run.

    Parameters
    ----------
    scenes : tuple of str
        Built-in scene names.
    size : (int, int)
        ``(width, height)`` every scene is rasterized at.
    grid : tuple of (int, int)
        ``(directions, steps)`` pairs of the ``hbao`` family.
    attenuation : tuple of bool
        HBAO attenuation settings of the ``hbao`` family.
    bias_deg : tuple of float
        Angle biases of the ``hbao`` family (the others use 0).
    blur_levels : tuple of (int, int)
        ``(directions, steps)`` of the HBAO the ``blur`` family filters.
    blur_radii : tuple of int
        Window half-sizes of the blur, pixels (``sigma_spatial = radius / 2``, the rule of
        :class:`~ssao_ref.BlurParams`' defaults, 7 and 3.5; the rest its defaults).
    layers : tuple of int
        Sampled layers of the ``layers`` family.
    guard_band_px : int
        The guard band ``b`` (pixels per side) of the ``layers`` family, also its radius clamp.
    dual_thresholds : tuple of float
        Thresholds of the ``dual`` family.
    gtao_grid : tuple of (int, int)
        ``(slices, steps)`` pairs of the ``gtao`` and ``xegtao`` families (steps per side).
    hbao_plus_grid : tuple of (int, int)
        ``(directions, steps)`` pairs of the ``hbao_plus`` family.
    reference_samples : tuple of int
        Rays per pixel of the ``reference`` family.
    base_level : (int, int)
        ``(directions, steps)`` of the HBAO inside the ``layers`` and ``dual`` families.
    repeats, reference_repeats : int
        Timed runs per configuration (the median is reported).
    target_stderr : float
        Per-pixel standard error of the converged reference.
    quick : bool
        Whether this is the reduced ``--quick`` plan (stated in the outputs).
    """

    scenes: tuple = ("corner", "sphere-on-plane", "stairs", "default")
    size: tuple = (160, 120)
    grid: tuple = tuple((d, s) for d in (2, 4, 8, 16) for s in (2, 4, 8, 16))
    attenuation: tuple = (True, False)
    bias_deg: tuple = (0.0, 10.0, 30.0)
    blur_levels: tuple = ((4, 4), (8, 8))
    blur_radii: tuple = (7, 2)
    layers: tuple = (1, 2, 3, 4)
    guard_band_px: int = 20
    dual_thresholds: tuple = (0.0, 0.05, 0.1, 0.2, 1.0)
    gtao_grid: tuple = tuple((s, t) for s in (1, 2, 4, 8) for t in (2, 4, 8, 16))
    hbao_plus_grid: tuple = tuple((d, s) for d in (4, 8, 16) for s in (2, 4, 8))
    reference_samples: tuple = (16, 64, 256, 1024, 4096)
    base_level: tuple = (8, 8)
    repeats: int = 5
    reference_repeats: int = 3
    target_stderr: float = TARGET_STDERR
    quick: bool = False

    def __post_init__(self):
        names = builtin_scene_names()
        for name in self.scenes:
            if name not in names:
                raise ValueError(
                    f"--scenes: unknown built-in scene {name!r}; built-in scenes: {', '.join(names)}"
                )
        if not self.scenes:
            raise ValueError("--scenes: give at least one built-in scene name")
        w, h = self.size
        if w < 8 or h < 8:
            raise ValueError(f"--size must be at least 8x8, got {w}x{h}")
        if self.repeats < 1 or self.reference_repeats < 1:
            raise ValueError(f"--repeats must be >= 1, got {self.repeats}")


def plan(**changes) -> Plan:
    """The full study: 4 scenes at 160x120, the whole grid, 5 runs per timing.

    Parameters
    ----------
    **changes
        Fields of :class:`Plan` to set instead of its defaults.

    Returns
    -------
    Plan
        The plan.

    Examples
    --------
    >>> p = plan(scenes=("corner",))
    >>> len(p.grid), p.size, p.target_stderr
    (16, (160, 120), 0.005)
    """
    return Plan(**changes)


def quick_plan(**changes) -> Plan:
    """The reduced plan of ``--quick`` (CI): 2 scenes at 64x48, the diagonal of the grid.

    The reference is sampled to :data:`QUICK_TARGET_STDERR`, timings are medians of 3 runs
    (2 for the reference family).

    Parameters
    ----------
    **changes
        Fields of :class:`Plan` to set instead of the quick plan's.

    Returns
    -------
    Plan
        The reduced plan (``quick=True``).

    Examples
    --------
    >>> quick_plan().grid
    ((2, 2), (4, 4), (8, 8), (16, 16))
    """
    base = dict(
        scenes=("sphere-on-plane", "default"),
        size=(64, 48),
        grid=((2, 2), (4, 4), (8, 8), (16, 16)),
        gtao_grid=((1, 4), (2, 4), (4, 8)),
        hbao_plus_grid=((4, 2), (8, 4)),
        bias_deg=(0.0, 30.0),
        blur_levels=((4, 4),),
        layers=(1, 2),
        guard_band_px=8,
        reference_samples=(16, 64, 256, 1024),
        repeats=3,
        reference_repeats=2,
        target_stderr=QUICK_TARGET_STDERR,
        quick=True,
    )
    base.update(changes)
    return Plan(**base)


def samplings() -> tuple:
    """The ``sampling`` values :func:`ssao_ref.hbao` offers (:data:`ssao_ref.methods.hbao.SAMPLINGS`)."""
    return tuple(SAMPLINGS)


# ================================================================================ metrics
def error_figures(candidate, reference, covered) -> dict:
    """Error of an occlusion image against a reference over the covered pixels, by
    :func:`ssao_ref.compare` (the oracle's metrics: every error figure of the study comes
    from it).

    Parameters
    ----------
    candidate, reference : (H, W) float
        Occlusion images.
    covered : (H, W) bool
        The pixels that see a surface (empty pixels are left out).

    Returns
    -------
    dict
        ``rmse``, ``bias`` (mean of ``candidate - reference``) and ``p95`` (95th percentile of
        ``|candidate - reference|``), as floats.

    Examples
    --------
    >>> import numpy as np
    >>> e = error_figures(np.full((2, 2), 0.3), np.full((2, 2), 0.1), np.ones((2, 2), bool))
    >>> round(e["rmse"], 12), round(e["bias"], 12), round(e["p95"], 12)
    (0.2, 0.2, 0.2)
    """
    covered = np.asarray(covered, bool)
    if not covered.any():
        return {"rmse": 0.0, "bias": 0.0, "p95": 0.0}
    c = compare(np.where(covered, candidate, 0.0), np.where(covered, reference, 0.0),
                candidate_is="occlusion", depth=np.where(covered, 1.0, np.inf))
    return {"rmse": c.rmse, "bias": c.bias, "p95": c.p95_abs}


def error_split(candidate, limit, hf, mesh, covered) -> dict:
    """Mean and RMSE of the three parts of ``candidate - mesh`` (module docstring, "split").

    Parameters
    ----------
    candidate : (H, W) float
        The configuration's occlusion.
    limit : (H, W) float
        The kernel's converged limit.
    hf : (H, W) float
        The ray-traced height-field reference (the same estimand).
    mesh : (H, W) float
        The ray-traced mesh reference.
    covered : (H, W) bool
        The pixels that see a surface.

    Returns
    -------
    dict
        :data:`PARTS` to ``{"mean", "rmse"}``: discretization ``candidate - limit``, horizon
        model ``limit - hf``, missing information ``hf - mesh``. The means add up to the bias
        against the mesh; the RMSEs do not add.
    """
    out = {}
    for name, (a, b) in zip(PARTS, ((candidate, limit), (limit, hf), (hf, mesh))):
        e = error_figures(a, b, covered)
        out[name] = {"mean": e["bias"], "rmse": e["rmse"]}
    return out


def pareto_front(seconds, errors) -> list[int]:
    """Indices of the configurations no other one beats in both time and error.

    Parameters
    ----------
    seconds, errors : sequence of float
        Cost and error of each configuration.

    Returns
    -------
    list of int
        Sorted by time; along it the time rises and the error falls strictly.

    Examples
    --------
    >>> pareto_front([1.0, 2.0, 3.0, 2.5], [0.5, 0.2, 0.1, 0.3])
    [0, 1, 2]
    """
    order = sorted(range(len(seconds)), key=lambda i: (seconds[i], errors[i]))
    front, best = [], math.inf
    for i in order:
        if errors[i] < best:
            front.append(i)
            best = errors[i]
    return front


# ================================================================================ running
@dataclass
class _Config:
    family: str
    label: str
    knobs: dict
    attenuation: bool
    limit_key: tuple | None  # None: no split (the reference family)
    run: object  # () -> occlusion (H, W) in the view
    extra: dict = field(default_factory=dict)

    @property
    def estimand(self) -> tuple[str, str]:
        return estimand(self.family, self.attenuation)


class _Timer:
    """Round-robin timing of tasks: ``repeats`` rounds, each task once per round."""

    def __init__(self, bar):
        self.bar = bar

    def run(self, tasks: dict, repeats: int, desc: str) -> tuple[dict, dict]:
        times = {k: [] for k in tasks}
        first = {}
        for _ in range(repeats):
            for key, fn in tasks.items():
                self.bar.set_description(f"{desc}: {key}"[:60], refresh=False)
                t0 = time.perf_counter()
                value = fn()
                times[key].append(time.perf_counter() - t0)
                first.setdefault(key, value)
                self.bar.update(1)
        return times, first


def _log(msg: str, quiet: bool, bar=None) -> None:
    if quiet:
        return
    if bar is not None and not bar.disable:
        bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr)


def _scene_configs(p: Plan, scene, inputs: dict, notes: list) -> list[_Config]:
    """Every configuration of one scene, in the order of the tables."""
    R = RADIUS
    gb1 = inputs["gbuffer"]
    b = p.guard_band_px
    base_d, base_s = p.base_level
    configs = []
    sampling_names = samplings()

    for sampling in sampling_names:
        for att in p.attenuation:
            for bias in p.bias_deg:
                for d, s in p.grid:
                    kw = dict(radius=R, directions=d, steps=s, angle_bias_deg=bias,
                              attenuation=att, seed=SEED, sampling=sampling)
                    label = f"{d}x{s} att {'on' if att else 'off'} bias {bias:g}"
                    if sampling != sampling_names[0]:  # the default sampling keeps plain labels
                        label += f" {sampling}"
                    configs.append(_Config(
                        "hbao", label,
                        dict(directions=d, steps=s, attenuation=att, angle_bias_deg=bias,
                             sampling=sampling),
                        att, ("hbao", sampling, att, bias, 1, 0, None),
                        (lambda kw=kw: hbao(gb1, **kw)),
                    ))

    guide = gb1.depth[0]
    for d, s in p.blur_levels:
        kw = dict(radius=R, directions=d, steps=s, angle_bias_deg=0.0, attenuation=True,
                  seed=SEED)
        variants = [("none", 0)] + [(m, r) for r in p.blur_radii for m in ("separable", "exact")]
        for mode, radius_px in variants:
            if mode == "none":
                def run(kw=kw):
                    return hbao(gb1, **kw)
                label = f"{d}x{s} blur none"
            else:
                # BlurParams' defaults (the lecture's step range), sigma = radius / 2 as theirs
                blur = BlurParams(radius=radius_px, sigma_spatial=radius_px / 2.0,
                                  separable=(mode == "separable"))
                fkw = blur.filter_kwargs()

                def run(kw=kw, fkw=fkw):
                    return cross_bilateral(hbao(gb1, **kw), guide, **fkw)
                label = f"{d}x{s} blur {mode} r{radius_px}"
            configs.append(_Config(
                "blur", label, dict(directions=d, steps=s, blur=mode, blur_radius_px=radius_px),
                True, ("hbao", samplings()[0], True, 0.0, 1, 0, None), run,
            ))

    for layers in p.layers:
        for guard in (0, b):
            gb = inputs["layered"][guard]
            kw = dict(radius=R, directions=base_d, steps=base_s, angle_bias_deg=0.0,
                      attenuation=True, seed=SEED, max_radius_px=float(b))
            if layers > 1:
                kw["sample_layers"] = layers
            rows, cols = gb.camera.inner

            def run(kw=kw, gb=gb, rows=rows, cols=cols):
                return hbao(gb, **kw)[rows, cols]
            configs.append(_Config(
                "layers", f"{layers} layer{'s' if layers > 1 else ''} guard {guard}px",
                dict(layers=layers, guard_band_px=guard, max_radius_px=b,
                     directions=base_d, steps=base_s),
                True, ("hbao", samplings()[0], True, 0.0, layers, guard, float(b)), run,
                extra={"raster_key": (layers, guard)},
            ))

    for t in p.dual_thresholds:
        kw = dict(radius=R, directions=base_d, steps=base_s, angle_bias_deg=0.0,
                  attenuation=True, seed=SEED)

        def run(t=t, kw=kw):  # the DualResolution: its occlusion and fraction recomputed
            return dual_resolution_ao(scene.mesh, scene.camera, threshold=t, gbuffer=gb1, **kw)
        configs.append(_Config(
            "dual", f"dual threshold {t:g}",
            dict(threshold=t, directions=base_d, steps=base_s), True,
            ("hbao", samplings()[0], True, 0.0, 1, 0, None), run,
        ))

    for variant in ("exact", "xegtao"):
        for sl, st in p.gtao_grid:
            kw = dict(radius=R, slices=sl, steps=st, variant=variant, seed=SEED)
            family = "gtao" if variant == "exact" else "xegtao"
            configs.append(_Config(
                family, f"{sl}x{st} {variant}", dict(slices=sl, steps=st, variant=variant),
                True, ("gtao", variant),
                (lambda kw=kw: gtao(gb1, **kw).occlusion),
            ))

    for d, s in p.hbao_plus_grid:
        kw = dict(radius=R, directions=d, steps=s, seed=SEED)
        configs.append(_Config(
            "hbao_plus", f"{d}x{s} hbao+", dict(directions=d, steps=s), True, ("hbao_plus",),
            (lambda kw=kw: hbao_plus(gb1, **kw)),
        ))
    return configs


def limit_levels(layers: int) -> tuple[int, int, int]:
    """The levels of a configuration's converged limit (module docstring).

    Parameters
    ----------
    layers : int
        The layers the configuration samples (1 for GTAO and the N.V estimator).

    Returns
    -------
    tuple of int
        ``(level, check level, largest level)``: the limit starts at ``level x level``,
        checked from ``check level x check level``, and is doubled up to the largest.
    """
    if layers > 1:
        return MULTILAYER_LIMIT_LEVEL, MULTILAYER_LIMIT_LEVEL // 2, MULTILAYER_LIMIT_LEVEL
    return LIMIT_LEVEL, LIMIT_CHECK_LEVEL, LIMIT_MAX_LEVEL


def configuration_limit(key, inputs) -> tuple[np.ndarray, float, int, int]:
    """The converged limit of a kernel configuration, as :func:`run_study` computes it.

    Parameters
    ----------
    key : tuple
        The configuration's limit key: ``("hbao", sampling, attenuation, bias_deg, layers,
        guard_px, clamp_px)`` (``clamp_px`` None for none), ``("gtao", variant)`` or
        ``("hbao_plus",)``.
    inputs : dict
        ``"gbuffer"``: the one-layer G-buffer; ``"covered"``: its covered pixels (the view);
        ``"layered"``: ``{guard_px: G-buffer}`` with the layers and guard band that multi-layer
        and guard-banded configurations sample (their view cropped out).

    Returns
    -------
    tuple
        ``(limit, change, level, check level)``: the occlusion at ``level x level`` (float64,
        the view), the RMSE change from ``check level x check level`` over the covered pixels,
        and the two levels (doubled from :func:`limit_levels`' while the change is not below
        :data:`LIMIT_BOUND`).
    """
    if key[0] in ("gtao", "hbao_plus"):  # the same rule as one-layer HBAO's
        gb = inputs["gbuffer"]
        if key[0] == "gtao":
            def run(n):
                return gtao(gb, radius=RADIUS, slices=n, steps=n, variant=key[1],
                            seed=SEED).occlusion
        else:
            def run(n):
                return hbao_plus(gb, radius=RADIUS, directions=n, steps=n, seed=SEED)
        layers = 1
    else:
        _, sampling, att, bias, layers, guard, clamp = key
        gb = inputs["gbuffer"] if (layers == 1 and guard == 0) else inputs["layered"][guard]
        rows, cols = gb.camera.inner
        kw = dict(radius=RADIUS, angle_bias_deg=bias, attenuation=att, seed=SEED,
                  max_radius_px=clamp, sampling=sampling)
        if layers > 1:
            kw["sample_layers"] = layers

        def run(n):
            return hbao(gb, directions=n, steps=n, **kw)[rows, cols]
    level, check, top = limit_levels(layers)
    lo, hi = run(check), run(level)
    change = error_figures(lo, hi, inputs["covered"])["rmse"]
    while not change < LIMIT_BOUND and level < top:  # doubled while not converged
        lo, hi, check, level = hi, run(2 * level), level, 2 * level
        change = error_figures(lo, hi, inputs["covered"])["rmse"]
    return hi.astype(np.float64), change, level, check


def _key_text(key) -> str:
    if key[0] == "gtao":
        return f"gtao {key[1]}"
    if key[0] == "hbao_plus":
        return "hbao_plus"
    _, sampling, att, bias, layers, guard, clamp = key
    text = f"att {'on' if att else 'off'} bias {bias:g}"
    if len(samplings()) > 1:
        text += f" sampling {sampling}"
    if layers > 1 or guard or clamp is not None:
        text += f" layers {layers} guard {guard}px clamp {clamp:g}px"
    return text


def _scene_study(p: Plan, name: str, bar, quiet: bool) -> dict:
    """Run every configuration of one scene; rows, scene figures and per-pixel arrays."""
    scene = builtin_scene(name).with_size(*p.size)
    cam = scene.camera
    b = p.guard_band_px
    timer = _Timer(bar)
    notes: list[str] = []
    max_layers = max(p.layers)

    gb1 = rasterize(scene.mesh, cam, layers=1)
    covered = gb1.covered[0]
    layered = {g: rasterize(scene.mesh, cam.with_guard_band(g), layers=max_layers) for g in (0, b)}
    inputs = {"gbuffer": gb1, "covered": covered, "layered": layered}

    configs = _scene_configs(p, scene, inputs, notes)

    # -- the converged references: mesh and height field of every estimand asked for (not timed)
    refs = {}
    ref_stats = {}
    estimands = list(dict.fromkeys([estimand("hbao", att) for att in p.attenuation]
                                   + [c.estimand for c in configs]))
    for weighting, falloff in estimands:
        for target in ("mesh", "heightfield"):
            bar.set_description(f"{name}: reference {target} {weighting} {falloff}"[:60],
                                refresh=True)
            ref = reference_ao(
                scene.mesh, gb1, radius=RADIUS, samples=REFERENCE_SAMPLES_CAP,
                weighting=weighting, falloff=falloff, target=target, seed=SEED,
                target_stderr=p.target_stderr,
            )
            refs[(weighting, falloff, target)] = ref.occlusion
            se = ref.stderr[covered]
            # the HBAO estimands keep their names of before ("mesh/quadratic")
            key = (f"{target}/{falloff}" if weighting == "uniform"
                   else f"{target}/{weighting}/{falloff}")
            ref_stats[key] = {
                "mean_stderr": float(se.mean()) if se.size else 0.0,
                "max_stderr": float(se.max()) if se.size else 0.0,
                "fraction_above_target": float(np.mean(se > p.target_stderr)) if se.size else 0.0,
                "mean_rays_per_pixel": float(ref.samples[covered].mean()) if se.size else 0.0,
                "mean_occlusion": float(ref.occlusion[covered].mean()) if se.size else 0.0,
            }
            bar.update(1)

    # -- timing, interleaved: the kernels, then the rasterizations the layers family adds
    tasks = {c.label: c.run for c in configs}
    raster_keys = sorted({c.extra["raster_key"] for c in configs if "raster_key" in c.extra})
    raster_keys = sorted(set(raster_keys) | {(1, 0)})
    for layers, guard in raster_keys:
        def rast(layers=layers, guard=guard):
            rasterize(scene.mesh, cam.with_guard_band(guard), layers=layers)
        tasks[f"raster {layers} layers guard {guard}px"] = rast
    times, outputs = timer.run(tasks, p.repeats, name)
    raster_s = {k: float(np.median(times[f"raster {k[0]} layers guard {k[1]}px"]))
                for k in raster_keys}

    # -- the limits
    limits, limit_info = {}, []
    for key in dict.fromkeys(c.limit_key for c in configs if c.limit_key is not None):
        bar.set_description(f"{name}: limit {_key_text(key)}"[:60], refresh=True)
        limits[key], change, level, check = configuration_limit(key, inputs)
        info = {"key": _key_text(key), "directions": level, "steps": level,
                "check_from": check, "rmse_change": change,
                "converged": bool(change < LIMIT_BOUND)}
        limit_info.append(info)
        _log(f"  {name}: limit {_key_text(key)}: RMSE change {check}x"
             f"{check} -> {level}x{level} = {change:.4f} "
             f"({'below' if info['converged'] else 'NOT below'} {LIMIT_BOUND})", quiet, bar)
        bar.update(1)

    rows = []
    for c in configs:
        value = outputs[c.label]
        occ = np.asarray(getattr(value, "occlusion", value), np.float64)
        mesh_ref = refs[c.estimand + ("mesh",)]
        hf_ref = refs[c.estimand + ("heightfield",)]
        seconds = float(np.median(times[c.label]))
        row = {
            "scene": name, "family": c.family, "label": c.label, **_plain(c.knobs),
            "estimand": _estimand_text(c.estimand),
            "seconds_kernel": seconds,
            "seconds_runs": [float(t) for t in times[c.label]],
        }
        if hasattr(value, "fraction_recomputed"):
            row["fraction_recomputed"] = value.fraction_recomputed
        if "raster_key" in c.extra:
            extra = max(0.0, raster_s[c.extra["raster_key"]] - raster_s[(1, 0)])
            row["seconds_raster_extra"] = extra
            seconds += extra
        row["seconds"] = seconds
        row.update(error_figures(occ, mesh_ref, covered))
        row["against_heightfield"] = error_figures(occ, hf_ref, covered)
        row["parts"] = error_split(occ, limits[c.limit_key], hf_ref, mesh_ref, covered)
        # what no number of directions x steps removes: the converged kernel against the mesh
        row["floor"] = error_figures(limits[c.limit_key], mesh_ref, covered)
        rows.append(row)

    # -- the reference itself, against the converged reference (another seed)
    att_ref = True if True in p.attenuation else p.attenuation[0]
    est_ref = estimand("hbao", att_ref)
    ref_tasks = {}
    for n in p.reference_samples:
        def trace(n=n):
            return reference_ao(scene.mesh, gb1, radius=RADIUS, samples=n, weighting="uniform",
                                falloff=_FALLOFF[att_ref], target="mesh",
                                seed=REFERENCE_ROW_SEED).occlusion
        ref_tasks[f"reference {n} rays"] = trace
    rtimes, routs = timer.run(ref_tasks, p.reference_repeats, name)
    for n in p.reference_samples:
        key = f"reference {n} rays"
        s = float(np.median(rtimes[key]))
        row = {
            "scene": name, "family": "reference", "label": key, "samples": n,
            "estimand": _estimand_text(est_ref),
            "seconds_kernel": s, "seconds_runs": [float(t) for t in rtimes[key]], "seconds": s,
        }
        row.update(error_figures(routs[key], refs[est_ref + ("mesh",)], covered))
        row["against_heightfield"] = None
        row["parts"] = None
        row["floor"] = None
        rows.append(row)

    _mark_pareto(rows)

    # -- per-pixel arrays for the error maps: the base configuration's parts
    base = f"{p.base_level[0]}x{p.base_level[1]} att on bias 0"
    if base not in outputs:
        base = next(c.label for c in configs if c.family == "hbao")
    arrays = {}
    if True in p.attenuation:
        lim = limits.get(("hbao", samplings()[0], True, 0.0, 1, 0, None))
        arrays = {
            "covered": covered,
            "mesh_reference": refs[("uniform", "quadratic", "mesh")],
            "heightfield_reference": refs[("uniform", "quadratic", "heightfield")],
            "kernel": np.asarray(getattr(outputs[base], "occlusion", outputs[base]), np.float64),
        }
        if lim is not None:
            arrays["limit"] = lim
    return {
        "rows": rows,
        "scene": {
            "name": name, "size": list(p.size), "reference": ref_stats, "limits": limit_info,
            "raster_seconds": {f"{k[0]} layers guard {k[1]}px": v for k, v in raster_s.items()},
            "notes": notes, "error_map_configuration": base,
        },
        "arrays": arrays,
    }


def _on_front_candidates(r: dict) -> bool:
    """The rows the Pareto front is drawn over: the screen-space configurations of every
    family, each against the mesh reference of its own estimand, with HBAO's attenuation on
    (the lecture's default; the attenuation-off rows are shown, not on the front), less the
    blur family's "none" rows (the same images as the HBAO rows they start from). The
    reference family is the yardstick."""
    if r["family"] == "reference" or (r["family"] == "blur" and r.get("blur") == "none"):
        return False
    return not (r["family"] == "hbao" and not r.get("attenuation", True))


def _mark_pareto(rows: list[dict]) -> None:
    """Set ``row["pareto"]`` per scene (:func:`pareto_front` over the candidate rows)."""
    for scene in dict.fromkeys(r["scene"] for r in rows):
        cand = [r for r in rows if r["scene"] == scene and _on_front_candidates(r)]
        front = {id(cand[i]) for i in pareto_front([r["seconds"] for r in cand],
                                                   [r["rmse"] for r in cand])}
        for r in rows:
            if r["scene"] == scene:
                r["pareto"] = id(r) in front


def _plain(d: dict) -> dict:
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in d.items()}


def _n_steps(p: Plan) -> int:
    """Progress-bar steps per scene (an estimate for the limits)."""
    n_hbao = len(samplings()) * len(p.attenuation) * len(p.bias_deg) * len(p.grid)
    n_layers = len(p.layers) * 2
    n_blur = len(p.blur_levels) * (1 + 2 * len(p.blur_radii))
    n_new = 2 * len(p.gtao_grid) + len(p.hbao_plus_grid)
    n_cfg = n_hbao + n_blur + n_layers + len(p.dual_thresholds) + n_new
    n_raster = n_layers  # one rasterization per (layers, guard band), (1, 0) among them
    n_limits = len(samplings()) * len(p.attenuation) * len(p.bias_deg) + n_layers + 3
    return (2 * (len(p.attenuation) + 2) + (n_cfg + n_raster) * p.repeats
            + len(p.reference_samples) * p.reference_repeats + n_limits)


def run_study(p: Plan, *, progress: bool = True, quiet: bool = False, command: str = "") -> dict:
    """Run a study plan and return its results (what ``study.json`` holds).

    Parameters
    ----------
    p : Plan
        The configurations (:func:`plan`, :func:`quick_plan`).
    progress : bool
        A tqdm progress bar over the configurations, shown only on a terminal.
    quiet : bool
        No log lines on stderr.
    command : str
        The command line, recorded in the outputs.

    Returns
    -------
    dict
        ``rows`` (one per configuration and scene: ``seconds``, ``rmse``, ``bias``, ``p95``,
        ``parts``, ``pareto``, the knobs), ``scenes`` (reference statistics, limit checks,
        notes), ``arrays`` (per scene, per-pixel images; not JSON), and the statement of the
        estimands and definitions.
    """
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    total = sum(_n_steps(p) for _ in p.scenes)
    bar = tqdm(total=total, unit="run", leave=False, file=sys.stderr,
               disable=None if progress else True)
    rows, scenes, arrays = [], {}, {}
    try:
        for name in p.scenes:
            out = _scene_study(p, name, bar, quiet)
            rows += out["rows"]
            scenes[name] = out["scene"]
            arrays[name] = out["arrays"]
    finally:
        bar.close()
    return {
        "command": command,
        "quick": p.quick,
        "plan": _plan_json(p),
        "samplings": list(samplings()),
        "definitions": definitions(p),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version(), "numpy": np.__version__},
        "wall_seconds": time.perf_counter() - t_start,
        "scenes": scenes,
        "rows": rows,
        "arrays": arrays,
    }


_PAIR_FIELDS = ("grid", "blur_levels", "gtao_grid", "hbao_plus_grid")


def _plan_json(p: Plan) -> dict:
    d = asdict(p)
    return {k: (list(map(list, v)) if k in _PAIR_FIELDS else
                (list(v) if isinstance(v, tuple) else v)) for k, v in d.items()}


def definitions(p: Plan) -> dict:
    """The estimands, the limit, the split and the time, as the outputs state them."""
    return {
        "estimand": (
            f"each family against the mesh reference of its own estimand, radius {RADIUS:g}: "
            "HBAO and the families built on it reference_ao(weighting='uniform', "
            "target='mesh'), falloff='quadratic' when HBAO's attenuation is on and 'none' "
            "when off; gtao and xegtao weighting='cosine', falloff='none'; hbao_plus weighting="
            f"'{estimand('hbao_plus')[0]}', falloff='{estimand('hbao_plus')[1]}' "
            "(matching_reference); an angle bias > 0 has no reference counterpart and is "
            "measured against the bias-0 estimand"
        ),
        "reference": (
            f"adaptive to target_stderr={p.target_stderr:g} per pixel"
            + (" (the quick run's looser target)" if p.quick else "")
            + f", at most {REFERENCE_SAMPLES_CAP} rays, seed {SEED}"
        ),
        "limit": (
            f"hbao with the configuration's own parameters at {LIMIT_LEVEL}x{LIMIT_LEVEL} "
            f"directions x steps, jitter on, seed {SEED}; checked by the RMSE change from "
            f"{LIMIT_CHECK_LEVEL}x{LIMIT_CHECK_LEVEL}, which must be below {LIMIT_BOUND}; "
            f"both levels doubled while it is not, up to {LIMIT_MAX_LEVEL}x{LIMIT_MAX_LEVEL}; "
            f"multi-layer configurations at {MULTILAYER_LIMIT_LEVEL}x{MULTILAYER_LIMIT_LEVEL}, "
            f"checked from {MULTILAYER_LIMIT_LEVEL // 2}x{MULTILAYER_LIMIT_LEVEL // 2}; "
            "gtao, xegtao and "
            f"hbao_plus as one-layer hbao, in slices (directions) x steps"
        ),
        "split": (
            "kernel - mesh = (kernel - limit) [discretization] + (limit - heightfield) "
            "[horizon model] + (heightfield - mesh) [missing information], per pixel; the "
            "means add up to the bias, the RMSEs do not add"
        ),
        "time": (
            "median wall time of interleaved runs beyond the one-layer full-resolution "
            "G-buffer: the kernel (and blur); plus the extra rasterization for layers/guard "
            "band; the whole dual_resolution_ao call given the full-resolution G-buffer; the "
            "tracing for the reference"
        ),
        "floor": (
            "the converged limit against the mesh reference (horizon model + missing "
            "information): where more directions x steps lead; not a strict lower bound "
            "(a coarse kernel's error can partly cancel it)"
        ),
        "pareto": (
            "over the screen-space configurations of every family, each against its own "
            "estimand's mesh reference (HBAO with attenuation on; blur 'none' rows are the "
            "HBAO rows again and left out); the reference family is shown beside it, not on it"
        ),
        "inputs": (
            f"built-in scenes {', '.join(p.scenes)} rasterized at {p.size[0]}x{p.size[1]}"
        ),
    }


# ================================================================================ outputs
_CSV_FIELDS = (
    "scene", "family", "label", "directions", "slices", "variant", "steps", "attenuation",
    "angle_bias_deg",
    "sampling", "blur", "blur_radius_px", "layers", "guard_band_px", "threshold", "fraction_recomputed", "samples", "seconds",
    "seconds_kernel", "rmse", "bias", "p95", "discretization_mean", "discretization_rmse",
    "horizon_model_mean", "horizon_model_rmse", "missing_information_mean",
    "missing_information_rmse", "floor_rmse", "pareto", "estimand",
)


def _flat(row: dict) -> dict:
    out = {k: row.get(k, "") for k in _CSV_FIELDS}
    for part in PARTS:
        if row.get("parts"):
            out[f"{part}_mean"] = row["parts"][part]["mean"]
            out[f"{part}_rmse"] = row["parts"][part]["rmse"]
    if row.get("floor"):
        out["floor_rmse"] = row["floor"]["rmse"]
    return out


def to_csv(study: dict) -> str:
    """``study.csv``: one row per configuration and scene, the split flattened."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=_CSV_FIELDS, lineterminator="\n")
    w.writeheader()
    for row in study["rows"]:
        w.writerow(_flat(row))
    return buf.getvalue()


def _ms(s: float) -> str:
    return f"{s * 1e3:.1f}" if s < 10 else f"{s * 1e3:.0f}"


def _split_cell(row, part) -> str:
    if not row.get("parts"):
        return ""
    q = row["parts"][part]
    return f"{q['mean']:+.4f} / {q['rmse']:.4f}"


def _label_cell(r: dict) -> str:
    if "fraction_recomputed" in r:
        return f"{r['label']} ({r['fraction_recomputed']:.0%} recomputed)"
    return r["label"]


def table_markdown(rows: list[dict], *, front_only: bool = False) -> str:
    """A Markdown table of study rows: time, RMSE, bias, p95 and the split (mean / RMSE);
    ``front_only``: the Pareto front's rows, by time."""
    head = ("| family | configuration | time ms | RMSE | bias | p95 | discretization | "
            "horizon model | missing information | floor RMSE | Pareto |")
    lines = [head, "| " + " | ".join(["---"] * 11) + " |"]
    if front_only:  # the front in its own order: time rising, error falling
        rows = sorted((r for r in rows if r["pareto"]), key=lambda r: r["seconds"])
    for r in rows:
        lines.append(
            f"| {r['family']} | {_label_cell(r)} | {_ms(r['seconds'])} | {r['rmse']:.4f} | "
            f"{r['bias']:+.4f} | {r['p95']:.4f} | {_split_cell(r, 'discretization')} | "
            f"{_split_cell(r, 'horizon_model')} | {_split_cell(r, 'missing_information')} | "
            f"{'' if not r.get('floor') else format(r['floor']['rmse'], '.4f')} | "
            f"{'yes' if r['pareto'] else ''} |"
        )
    return "\n".join(lines) + "\n"


def to_markdown(study: dict) -> str:
    """``study.md``: what was run, the definitions, per scene the Pareto front and every row."""
    d = study["definitions"]
    out = ["# What accuracy costs in time", ""]
    if study.get("command"):
        out += [f"Command: `{study['command']}`" + (" (quick run)" if study["quick"] else ""), ""]
    out += [f"Inputs: {d['inputs']}. Wall time of the study: {study['wall_seconds']:.0f} s "
            f"({study['machine']['cpus']} CPUs, shared). Figures next to this file (PNG and "
            "SVG): `pareto` (error against time), `convergence`, `grid_heatmap`, `error_maps`.",
            ""]
    for key in ("estimand", "reference", "limit", "split", "floor", "time", "pareto"):
        out.append(f"- **{key}**: {d[key]}")
    out += ["", "Cells of the split are `mean / RMSE` of each part; errors are occlusion "
            "(0..1) over the covered pixels. *floor RMSE*: the converged limit against the mesh "
            "reference (horizon model + missing information), where more directions x steps "
            "lead.", ""]
    out += ["## What each knob buys", "",
            "Median change of the RMSE against the mesh reference (negative: more accurate) "
            "and median time ratio, over the pairs of configurations that differ by that knob "
            "alone (HBAO: attenuation on).", "", knob_table_markdown(study)]
    for name, sc in study["scenes"].items():
        rows = [r for r in study["rows"] if r["scene"] == name]
        out += [f"## {name} ({sc['size'][0]}x{sc['size'][1]})", ""]
        refs = ", ".join(f"{k}: mean stderr {v['mean_stderr']:.4f}, max {v['max_stderr']:.4f}, "
                         f"{v['mean_rays_per_pixel']:.0f} rays/px"
                         for k, v in sc["reference"].items())
        out += [f"Converged references: {refs}.", ""]
        lim = "; ".join(f"{q['key']}: {q['check_from']}^2 -> {q['directions']}^2 "
                        f"{q['rmse_change']:.4f}" + ("" if q["converged"] else " (NOT converged)")
                        for q in sc["limits"])
        out += [f"Limit checks (RMSE change): {lim}.", ""]
        for note in sc["notes"]:
            out.append(f"- note: {note}")
        out += ["### Pareto front", "", table_markdown(rows, front_only=True),
                "### Every configuration", "", table_markdown(rows)]
    return "\n".join(out)


def _pairs(rows: list[dict], sampling) -> dict:
    """``knob -> [(from_row, to_row)]``: configurations that differ by that knob alone."""
    by = {}
    for r in rows:
        f = r["family"]
        if f == "hbao" and r["attenuation"] and r["sampling"] == sampling:
            by[("hbao", r["directions"], r["steps"], r["angle_bias_deg"])] = r
        elif f == "blur":
            by[("blur", r["directions"], r["steps"], r["blur"], r["blur_radius_px"])] = r
        elif f == "layers":
            by[("layers", r["layers"], r["guard_band_px"])] = r
        elif f == "dual":
            by[("dual", r["threshold"])] = r
        elif f in ("gtao", "xegtao"):
            by[("gtao", r["variant"], r["slices"], r["steps"])] = r
        elif f == "hbao_plus":
            by[("hbao_plus", r["directions"], r["steps"])] = r
        elif f == "reference":
            by[("reference", r["samples"])] = r
    out: dict = {}

    def add(knob, a, b):
        if a in by and b in by:
            out.setdefault(knob, []).append((by[a], by[b]))

    for key in list(by):
        kind = key[0]
        if kind == "hbao":
            _, d, st, bias = key
            if bias == 0:
                add("directions x2", key, ("hbao", 2 * d, st, 0.0))
                add("steps x2", key, ("hbao", d, 2 * st, 0.0))
                add("directions and steps x2", key, ("hbao", 2 * d, 2 * st, 0.0))
                for b in (10.0, 30.0):
                    add(f"angle bias {b:g} deg (vs 0)", key, ("hbao", d, st, b))
        elif kind == "blur" and key[3] == "none":
            for other in [k for k in by if k[0] == "blur" and k[1:3] == key[1:3]
                          and k[3] != "none"]:
                add(f"blur {other[3]} r{other[4]} (vs none)", key, other)
        elif kind == "layers":
            _, layers, guard = key
            if layers == 1:
                for k in range(2, 5):
                    add(f"{k} layers (vs 1)", key, ("layers", k, guard))
            if guard == 0:
                for other in [k for k in by if k[0] == "layers" and k[1] == layers and k[2] > 0]:
                    add("guard band (vs none)", key, other)
        elif kind == "dual" and key[1] == 0.0:
            for t in sorted(k[1] for k in by if k[0] == "dual" and k[1] > 0):
                add(f"dual threshold {t:g} (vs 0)", key, ("dual", t))
        elif kind == "gtao" and key[1] == "exact":
            _, _, sl, st = key
            add("gtao slices x2", key, ("gtao", "exact", 2 * sl, st))
            add("gtao steps x2", key, ("gtao", "exact", sl, 2 * st))
            add("xegtao (vs exact)", key, ("gtao", "xegtao", sl, st))
        elif kind == "hbao_plus":
            _, d, st = key
            add("hbao_plus directions x2", key, ("hbao_plus", 2 * d, st))
            add("hbao_plus steps x2", key, ("hbao_plus", d, 2 * st))
        elif kind == "reference":
            add("reference rays x4", key, ("reference", 4 * key[1]))
    return out


def knob_effects(study: dict) -> list[dict]:
    """What each knob buys: the median change of RMSE and the median time ratio over the
    pairs of configurations of a scene that differ by that knob alone.

    Parameters
    ----------
    study : dict
        What :func:`run_study` returns (or :func:`load_study`).

    Returns
    -------
    list of dict
        ``knob``, ``scene``, ``pairs``, ``d_rmse`` (median of ``rmse_after - rmse_before``:
        negative buys accuracy) and ``time_ratio`` (median of ``seconds_after /
        seconds_before``), in a stable order.
    """
    out = []
    sampling = study["samplings"][0]
    for scene in study["scenes"]:
        rows = [r for r in study["rows"] if r["scene"] == scene]
        for knob, pairs in _pairs(rows, sampling).items():
            out.append({
                "knob": knob, "scene": scene, "pairs": len(pairs),
                "d_rmse": float(np.median([b["rmse"] - a["rmse"] for a, b in pairs])),
                "time_ratio": float(np.median([b["seconds"] / a["seconds"] for a, b in pairs])),
            })
    return out


def knob_table_markdown(study: dict) -> str:
    """The :func:`knob_effects` as a Markdown table: one row per knob, one column per scene,
    cells ``change of RMSE (x time)``."""
    effects = knob_effects(study)
    scenes = list(study["scenes"])
    knobs = list(dict.fromkeys(e["knob"] for e in effects))
    cell = {(e["knob"], e["scene"]): e for e in effects}
    lines = ["| knob | " + " | ".join(scenes) + " |", "| --- |" + " --- |" * len(scenes)]
    for k in knobs:
        cells = []
        for sc in scenes:
            e = cell.get((k, sc))
            cells.append("" if e is None else f"{e['d_rmse']:+.4f} (x{e['time_ratio']:.2f})")
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serializable: {type(o).__name__}")


def to_json(study: dict) -> str:
    """``study.json``: the study without its per-pixel arrays."""
    return json.dumps({k: v for k, v in study.items() if k != "arrays"}, indent=1,
                      default=_json_default) + "\n"


def load_study(folder) -> dict:
    """A study written by :func:`write_outputs`, read back.

    Parameters
    ----------
    folder : str or Path
        The folder holding ``study.json`` (and ``study.npz``).

    Returns
    -------
    dict
        ``study.json`` with its per-pixel ``arrays`` from ``study.npz`` (``{}`` if that file is
        missing) and this version's definitions.
    """
    folder = Path(folder)
    path = folder / "study.json"
    if not path.is_file():
        raise ValueError(f"--out {str(folder)!r} has no study.json to replot")
    try:
        data = json.loads(path.read_text())
        if not isinstance(data, dict) or not isinstance(data.get("rows"), list) or not isinstance(
                data.get("plan"), dict):
            raise ValueError("it has no rows and plan")
    except ValueError as exc:
        raise ValueError(f"{str(path)!r} is not a study.json written by ssao-ref study "
                         f"({str(exc).splitlines()[0]}): run the study again") from None
    arrays: dict = {}
    if (folder / "study.npz").is_file():
        with np.load(folder / "study.npz") as z:
            for key in z.files:
                scene, name = key.split("/", 1)
                arrays.setdefault(scene, {})[name] = z[key]
    data["arrays"] = arrays
    _mark_pareto(data["rows"])
    plan_fields = {k: (tuple(map(tuple, v)) if k in _PAIR_FIELDS else
                       (tuple(v) if isinstance(v, list) else v))
                   for k, v in data["plan"].items()}
    try:
        data["definitions"] = definitions(Plan(**plan_fields))  # this version's statement
    except TypeError as exc:
        raise ValueError(f"{str(path)!r}: its plan is not this version's ({exc}): run the "
                         "study again") from None
    return data


def write_outputs(study: dict, out: Path, *, figures: bool = True) -> list[Path]:
    """Write ``study.json``, ``study.csv``, ``study.md``, ``study.npz`` and the figures.

    Every file is written under a temporary name and renamed into place. Figures need
    matplotlib (the ``plot`` extra); without it they are skipped with a note on stderr.

    Parameters
    ----------
    study : dict
        What :func:`run_study` returns.
    out : Path
        The output folder (it must exist).
    figures : bool
        Also write the figures of :mod:`ssao_ref.study.figures`.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out)
    with FileSet() as files:  # one set: study.md never names figures that were not written
        for name, text in (("study.json", to_json(study)), ("study.csv", to_csv(study)),
                           ("study.md", to_markdown(study))):
            files.add(out / name, text.encode())
        buf = io.BytesIO()
        flat = {f"{scene}/{k}": v for scene, arrs in study["arrays"].items()
                for k, v in arrs.items()}
        np.savez_compressed(buf, **flat)
        files.add(out / "study.npz", buf.getvalue())
        if figures:
            try:
                from . import figures as fig_module
            except ImportError as exc:  # matplotlib is an optional extra
                print(f"ssao-ref study: figures skipped ({exc}); pip install 'ssao-ref[plot]'",
                      file=sys.stderr)
            else:
                fig_module.write_figures(study, out, files=files)
        written = files.paths
    return written


# ================================================================================ the CLI
def _parse_size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m:
        raise ValueError(f"--size must look like WIDTHxHEIGHT (e.g. 160x120), got {text!r}")
    return int(m.group(1)), int(m.group(2))


def _prepare_out(text: str) -> Path:
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {text!r} exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {text!r} cannot be created: {exc.strerror or exc}") from None
    if not os.access(out, os.W_OK):
        raise ValueError(f"--out {text!r} is not writable")
    return out


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ssao-ref study``."""
    ap = argparse.ArgumentParser(
        prog="ssao-ref study",
        description="What accuracy costs in time: sweep every method's cost knobs on built-in "
        "scenes against a converged ray-traced reference; write study.json, study.csv, "
        "study.md, study.npz and the figures.",
    )
    ap.add_argument("--scenes", help="comma-separated built-in scene names (default: "
                    "corner,sphere-on-plane,stairs,default; --quick: sphere-on-plane,default)")
    ap.add_argument("--quick", action="store_true",
                    help="the reduced plan (64x48, the grid's diagonal, a looser reference): "
                    "under 2 minutes, for CI")
    ap.add_argument("--out", default="study", help="output folder (default: ./study)")
    ap.add_argument("--size", help="override the image size, WIDTHxHEIGHT")
    ap.add_argument("--repeats", type=int, help="timed runs per configuration (median reported)")
    ap.add_argument("--no-figures", action="store_true", help="write the tables only")
    ap.add_argument("--replot", action="store_true",
                    help="rewrite the tables and figures of DIR (--out) from its study.json "
                    "and study.npz, without running anything")
    ap.add_argument("--quiet", action="store_true", help="no progress bar, no log lines")
    return ap


def main(argv=None) -> int:
    """``ssao-ref study [--scenes a,b] [--quick] [--out DIR] [--size WxH] [--repeats N]
    [--no-figures] [--replot] [--quiet]``.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, or 2 on bad input.

    Examples
    --------
    Bad input is refused before anything runs, with a one-line message on stderr that names
    the argument (``ssao-ref study: error: --scenes: unknown built-in scene 'no-such-scene';
    built-in scenes: ...``):

    >>> main(["--scenes", "no-such-scene", "--quiet"])
    2
    """
    args = build_parser().parse_args(argv)
    try:
        changes = {}
        if args.scenes is not None:
            changes["scenes"] = tuple(s.strip() for s in args.scenes.split(",") if s.strip())
            if not changes["scenes"]:
                raise ValueError(f"--scenes: give at least one built-in scene name, got {args.scenes!r}")
        if args.size is not None:
            changes["size"] = _parse_size(args.size)
        if args.repeats is not None:
            changes["repeats"] = args.repeats
            changes["reference_repeats"] = args.repeats
        if args.replot:
            out = _prepare_out(args.out)
            files = write_outputs(load_study(out), out, figures=not args.no_figures)
            if not args.quiet:
                print("ssao-ref study: rewrote " + ", ".join(f.name for f in files)
                      + f" in {out}", file=sys.stderr)
            return 0
        p = quick_plan(**changes) if args.quick else plan(**changes)
        out = _prepare_out(args.out)
        command = "ssao-ref study " + " ".join(argv if argv is not None else sys.argv[1:])
        if not args.quiet:
            d = definitions(p)
            print(f"ssao-ref study: {d['inputs']}" + (" (quick)" if p.quick else ""),
                  file=sys.stderr)
            for key in ("estimand", "reference", "limit"):
                print(f"  {key}: {d[key]}", file=sys.stderr)
        study = run_study(p, progress=not args.quiet, quiet=args.quiet, command=command.strip())
        files = write_outputs(study, out, figures=not args.no_figures)
        if not args.quiet:
            print(to_markdown_summary(study), file=sys.stderr)
            print(f"ssao-ref study: {study['wall_seconds']:.0f} s; wrote "
                  + ", ".join(f.name for f in files) + f" in {out}", file=sys.stderr)
        return 0
    except ValueError as exc:
        print(f"ssao-ref study: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
        print(f"ssao-ref study: error: cannot write{where}: {exc.strerror or exc}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ssao-ref study: interrupted", file=sys.stderr)
        return 130


def to_markdown_summary(study: dict) -> str:
    """The Pareto front of every scene, as Markdown (what the command prints at the end)."""
    out = []
    for name in study["scenes"]:
        rows = [r for r in study["rows"] if r["scene"] == name]
        out += [f"{name}: Pareto front", table_markdown(rows, front_only=True)]
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
