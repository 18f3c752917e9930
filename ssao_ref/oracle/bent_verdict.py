"""Are a candidate's bent normals the method's at its settings: the same-method verdict for
bent normals (GTAO's, exact or as XeGTAO ships it).

Held against the ray-traced reference's bent normal
(:func:`~ssao_ref.oracle.metrics.compare_bent_normals`), a correct GTAO 4 x 8 and a wrong one
can look alike: on the OpenGL example the plain surface normal, given as the bent normal, is
*closer* by its median angle (0.6 degrees against 1.9) and only its RMS angle is worse (8.1
against 4.3 degrees), while the method's own error is far outside the reference's error bars
on most pixels. As for occlusion (:func:`~ssao_ref.oracle.verdict.same_method_verdict`), the
question a shader engineer can act on is whether the candidate is one more draw of the method
at the settings it claims: :func:`bent_normal_verdict` judges it against the seeds of a
:func:`~ssao_ref.oracle.verdict.gtao_spread` (their ``bent_samples``).

Examples
--------
>>> from ssao_ref import builtin_scene, gtao, gtao_spread, rasterize
>>> sc = builtin_scene("corner")
>>> gb = rasterize(sc.mesh, sc.camera.resized(48, 36))
>>> spread = gtao_spread(gb, radius=0.3)
>>> bent_normal_verdict(gtao(gb, radius=0.3, seed=100).bent_normal, spread).consistent
True
>>> bent_normal_verdict(gb.normal[0], spread).consistent      # the surface normal: no
False
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
from scipy import stats

from .._validation import check_real, count_and_first
from .metrics import (
    CandidateWarning,
    angles_deg,
    band_masks,
    bent_convention,
    json_number,
    pixel_text,
    unit_field,
    vector_field,
)
from .verdict import FALSE_ALARM, METHODS, MIN_BIAS_PIXELS, SIGMAS, MethodSpread, verdict_frame

__all__ = ["BENT_ALLOWANCE_DEG", "BentBandVerdict", "BentVerdict", "bent_normal_verdict"]

#: Angle (degrees) any float32 candidate may be off on top of the statistical deviation: a
#: float32 shader's ``sin``/``cos`` may be off by ``2^-11`` (Vulkan's required absolute
#: precision), so each component of its normalised bent normal by about ``2^-10`` (the
#: argument of :data:`~ssao_ref.oracle.verdict.FLOAT32_ALLOWANCE`), which turns the vector by
#: at most ``sqrt(3) 2^-10`` radians = 0.097 degrees. Added to the per-pixel threshold and to
#: the mean-angle limit, as the occlusion verdict adds its allowance. A bent normal stored in
#: an 8-bit texture is off by up to ``sqrt(3) / 255`` radians = 0.39 degrees more: pass
#: ``allowance_deg=0.5`` for one.
BENT_ALLOWANCE_DEG = 0.1


@dataclass(frozen=True)
class BentBandVerdict:
    """The bent-normal verdict's figures over one group of pixels (all, or one band).

    Parameters
    ----------
    pixels : int
        Number of pixels judged (0: NaN figures, and the group passes).
    beyond : int
        Pixels whose candidate lies more than ``SIGMAS * sqrt(1 + 1/N) * spread +
        allowance_deg`` from the seeds' mean direction (``spread``: the seeds' RMS angle to
        it, ``N - 1`` degrees of freedom).
    beyond_fraction, allowed_fraction : float
        ``beyond / pixels``, and the largest fraction that passes: the larger of the binomial
        bound and the seeds' leave-one-out bound, as for occlusion
        (:class:`~ssao_ref.oracle.verdict.BandVerdict`).
    seed_fraction, seed_fraction_spread : float
        Mean and standard deviation over the seeds of each seed's fraction beyond, judged
        against the other seeds (NaN for fewer than 3 seeds).
    mean_deg : float
        The candidate's mean angle to the seeds' mean direction.
    seed_mean_deg, seed_mean_spread_deg : float
        Mean and standard deviation over the seeds of each seed's mean angle to the other
        seeds' mean direction (leave-one-out).
    mean_limit_deg : float
        The largest ``mean_deg`` that passes: ``seed_mean_deg + BentVerdict.fraction_critical
        * seed_mean_spread_deg * sqrt(1 + 1/N) + allowance_deg``.
    mean_tested : bool
        Whether the mean angle was tested (groups of
        :data:`~ssao_ref.oracle.verdict.MIN_BIAS_PIXELS` or more, with 3 seeds or more).
    rms_deg, spread_rms_deg : float
        RMS of the candidate's angle to the mean direction, and of the per-pixel spread (for
        information: a correct candidate's RMS angle is about ``sqrt(1 + 1/N)`` times it).
    beyond_ok, mean_ok, consistent : bool
        ``beyond_fraction <= allowed_fraction``; ``mean_deg <= mean_limit_deg`` (True when not
        tested); both.
    """

    pixels: int
    beyond: int
    beyond_fraction: float
    allowed_fraction: float
    seed_fraction: float
    seed_fraction_spread: float
    mean_deg: float
    seed_mean_deg: float
    seed_mean_spread_deg: float
    mean_limit_deg: float
    mean_tested: bool
    rms_deg: float
    spread_rms_deg: float
    beyond_ok: bool
    mean_ok: bool
    consistent: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN -> None)."""
        return {f.name: json_number(getattr(self, f.name)) for f in fields(BentBandVerdict)}


@dataclass(frozen=True, eq=False)
class BentVerdict:
    """What :func:`bent_normal_verdict` returns: are the candidate's bent normals the
    spread's method's at these settings.

    Parameters
    ----------
    consistent : bool
        True when every non-empty group (all pixels, each band) passes both tests.
    overall : BentBandVerdict
        The figures over every judged pixel.
    bands : dict of str to BentBandVerdict
        The figures per band of :data:`~ssao_ref.oracle.metrics.BANDS`.
    seeds : int
        The spread's number of seeds ``N``.
    params : GTAOParams
        The spread's settings.
    method : str
        The spread's method (a key of :data:`~ssao_ref.oracle.verdict.METHODS`).
    allowance_deg : float
        The rounding allowance used (:data:`BENT_ALLOWANCE_DEG` unless given).
    false_alarm, test_level : float
        The probability budget of calling a correct candidate inconsistent, and each test's
        share of it (over the fraction tests of the non-empty groups and the mean-angle tests).
    pixel_probability : float
        ``P(|t_{N-1}| > SIGMAS)``, the larger of the two models' probabilities that a pixel of a
        correct candidate is beyond (see :func:`bent_normal_verdict`).
    fraction_critical : float
        The ``1 - test_level`` quantile of ``t_{N-1}``: the seeds' bounds, in standard
        deviations of the seeds' figures.
    candidate_zero, spread_zero : int
        Covered pixels left out because the candidate (or a seed) has no bent normal there
        (the zero vector).
    convention : str
        ``"given"``, or the convention of
        :data:`~ssao_ref.oracle.metrics.BENT_CONVENTIONS` in which the candidate fits the
        seeds' mean clearly better (named in a
        :class:`~ssao_ref.oracle.metrics.CandidateWarning`).
    convention_rms_ratio : dict of str to float
        Each other convention's RMS angle over the as-given one.
    beyond_mask : (H, W) bool
        The pixels beyond (not in :meth:`to_dict`).
    """

    consistent: bool
    overall: BentBandVerdict
    bands: dict[str, BentBandVerdict]
    seeds: int
    params: Any
    method: str
    allowance_deg: float
    false_alarm: float
    test_level: float
    pixel_probability: float
    fraction_critical: float
    candidate_zero: int
    spread_zero: int
    convention: str
    convention_rms_ratio: dict[str, float] = field(default_factory=dict)
    beyond_mask: np.ndarray | None = None

    def groups(self) -> dict[str, BentBandVerdict]:
        """``{"all": overall, **bands}``."""
        return {"all": self.overall, **self.bands}

    def failures(self) -> list[str]:
        """One short phrase per failed test."""
        out = []
        for name, g in self.groups().items():
            if g.pixels and not g.beyond_ok:
                out.append(f"{name}: {g.beyond_fraction:.2%} of {g.pixels} pixels beyond "
                           f"{SIGMAS:g} spreads (allowed {g.allowed_fraction:.2%})")
            if g.pixels and not g.mean_ok:
                out.append(f"{name}: mean angle {g.mean_deg:.3g} deg to the method's mean "
                           f"direction (allowed {g.mean_limit_deg:.3g}, the seeds' "
                           f"{g.seed_mean_deg:.3g})")
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``consistent``, ``overall`` and ``bands``, the statistics, the slips,
        ``failures`` and ``params``."""
        d: dict[str, Any] = {"consistent": self.consistent, "overall": self.overall.to_dict(),
                             "bands": {k: b.to_dict() for k, b in self.bands.items()}}
        for name in ("seeds", "method", "allowance_deg", "false_alarm", "test_level",
                     "pixel_probability", "fraction_critical", "candidate_zero", "spread_zero",
                     "convention"):
            d[name] = json_number(getattr(self, name))
        d["sigmas"] = SIGMAS
        d["convention_rms_ratio"] = {k: json_number(v) for k, v in self.convention_rms_ratio.items()}
        d["failures"] = self.failures()
        d["params"] = asdict(self.params)
        return d

    def summary(self) -> str:
        """One line: the decision, the overall figures, and each failed test."""
        o = self.overall
        head = "consistent with" if self.consistent else "NOT consistent with"
        title = METHODS[self.method].title
        start = f"bent normals {head} {title}'s at these settings ({self.seeds} seeds)"
        if o.pixels == 0:
            return f"{start}: no pixel to judge"
        line = (f"{start}: {o.beyond_fraction:.2%} of {o.pixels} pixels beyond {SIGMAS:g} "
                f"spreads (allowed {o.allowed_fraction:.2%}), mean angle {o.mean_deg:.3g} deg "
                + (f"(allowed {o.mean_limit_deg:.3g})" if o.mean_tested else "(untested)"))
        notes = self.failures()
        if self.convention != "given":
            notes.append(f"it fits better {self.convention}")
        return line + ("; " + "; ".join(notes) if notes else "")

    def table(self) -> str:
        """A short text table, one row for all pixels and one per band: the fraction beyond
        and its allowed value, the mean angle, the seeds' and its limit (degrees), and
        whether the group passes."""
        head = (f"{'pixels':<10}{'count':>8}{'beyond':>9}{'allowed':>9}{'mean deg':>10}"
                f"{'seeds':>8}{'limit':>9}{'rms deg':>9}  ok")
        rows = [head]
        for name, g in self.groups().items():
            if g.pixels == 0:
                rows.append(f"{name:<10}{0:>8d}" + "".join(f"{'-':>{w}}" for w in (9, 9, 10, 8, 9, 9)))
                continue
            limit = f"{g.mean_limit_deg:.3g}" if g.mean_tested else "untested"
            rows.append(f"{name:<10}{g.pixels:>8d}{g.beyond_fraction:>9.2%}"
                        f"{g.allowed_fraction:>9.2%}{g.mean_deg:>10.3g}{g.seed_mean_deg:>8.3g}"
                        f"{limit:>9}{g.rms_deg:>9.3g}  {'yes' if g.consistent else 'NO'}")
        return "\n".join(rows)


def _normalised(v: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def bent_normal_verdict(candidate, spread: MethodSpread, *, depth=None, normal=None, camera=None,
                        allowance_deg=None, false_alarm=FALSE_ALARM) -> BentVerdict:
    """Whether a candidate's bent normals are the spread's method's (GTAO at the spread's
    settings, either variant).

    Parameters
    ----------
    candidate : (H, W, 3) float array
        The implementation's bent normals: unit eye-space vectors (the zero vector where it
        has none), on the spread's frame or, for a G-buffer with a guard band, on its view.
    spread : MethodSpread
        :func:`~ssao_ref.gtao_spread` at the settings the candidate claims, with its
        ``bent_samples`` (the default).
    depth : (H, W) or (L, H, W) float array, optional
        Positive linear depth (``inf`` where empty): the covered pixels and the halo band.
        Default: the spread's G-buffer's.
    normal : (H, W, 3) or (L, H, W, 3) float array, optional
        Unit eye-space normals: the grazing band. Default: the spread's G-buffer's.
    camera : Camera, optional
        The view vectors of the grazing test. Default: the spread's G-buffer's camera.
    allowance_deg : float, optional
        Angle (degrees) allowed on top of the statistical deviation, per pixel and on the
        mean angle, >= 0 (:data:`BENT_ALLOWANCE_DEG`; 0 judges a float64 port exactly).
    false_alarm : float
        Probability of calling a correct candidate inconsistent, in (0, 1).

    Returns
    -------
    BentVerdict
        ``consistent``, the figures overall and per band, the statistics and the slips.

    Raises
    ------
    ValueError
        For a spread without bent normals, shapes that differ from the spread's, vectors that
        are neither unit nor zero (an encoded texture is named), NaN or inf on a covered
        pixel, and bad ``allowance_deg`` or ``false_alarm``.

    Warns
    -----
    CandidateWarning
        When the candidate is the zero vector on covered pixels (left out), and when it fits
        the seeds' mean clearly better in another convention (an axis negated, the vectors
        reversed, the image flipped: :data:`~ssao_ref.oracle.metrics.BENT_CONVENTIONS`),
        naming the fix.

    Notes
    -----
    Per pixel the ``N`` seeds' unit bent normals ``b_i`` give the mean direction ``m =
    normalize(sum b_i)``, each seed's angle ``theta_i`` to it and the spread ``s =
    sqrt(sum theta_i^2 / (N - 1))``; the candidate ``c`` lies at ``theta_c`` from ``m``.

    (a) *Pixels beyond.* A pixel is beyond when ``theta_c > SIGMAS s sqrt(1 + 1/N) +
        allowance``. A bent normal's deviation from ``m`` lies in the tangent plane of the
        sphere: if it varies along one direction only (a pixel whose occluders all lie in one
        slice plane), ``theta_c / (s sqrt(1 + 1/N))`` is ``|t_{N-1}|`` as for occlusion;
        isotropically in two, its square is ``F(2, 2 (N - 1))`` (beyond with probability 0.31 %
        for 8 seeds, against 2.0 %). The binomial bound takes the larger probability (it passes
        more), and the seeds' leave-one-out bound (each seed judged against the other ``N -
        1``, their own mean direction and spread) carries the real distribution and the
        correlation of pixels, as for occlusion; the fraction passes up to the larger bound.
    (b) *Mean angle.* The candidate's mean ``theta_c`` over the group against the seeds' own
        mean angles (leave-one-out: each seed against the others' mean direction): it passes
        up to their mean plus ``t_{N-1}(1 - alpha)`` of their standard deviation times
        ``sqrt(1 + 1/N)``, plus the allowance. One-sided: a systematic turn (the surface
        normal given for the bent normal, a slice frame of another method, a wrong radius)
        raises it. Against ``N - 1`` seeds a seed lies a little farther from their mean than
        the candidate from the mean of ``N`` (``sqrt(1 + 1/(N - 1))`` against ``sqrt(1 +
        1/N)``), which keeps the bound on the safe side. Groups under
        :data:`~ssao_ref.oracle.verdict.MIN_BIAS_PIXELS` are not tested.

    As for occlusion, the check cannot see a candidate that is less noisy than the settings
    (more slices than claimed): it lies closer to the mean and passes. Pixels where the
    candidate or a seed is the zero vector are left out (counted).

    Measured: consistent for ssao-ref's GTAO with other seeds, and not for the surface
    normal, the bent normal of half the slices, a radius 20 % off, or the other variant
    (``tests/test_bent_verdict.py``).
    """
    if not isinstance(spread, MethodSpread):
        raise ValueError(f"spread must be a MethodSpread (from gtao_spread), got "
                         f"{type(spread).__name__}")
    if spread.bent_samples is None:
        raise ValueError(f"spread has no bent normals: {METHODS[spread.method].title}'s spread "
                         "gives them only for GTAO, with bent_normal=True (gtao_spread's default)")
    if allowance_deg is None:
        allowance_deg = BENT_ALLOWANCE_DEG
    allowance_deg = check_real(allowance_deg, "allowance_deg", nonnegative=True)
    false_alarm = check_real(false_alarm, "false_alarm")
    if not 0.0 < false_alarm < 1.0:
        raise ValueError(f"false_alarm must be in (0, 1), got {false_alarm}")
    cand = vector_field(candidate, "candidate")
    crop, d, n, view = verdict_frame(spread, cand.shape, depth=depth, normal=normal,
                                     camera=camera)
    covered = np.isfinite(d)
    cand_u, cand_zero = unit_field(cand, covered, "candidate")

    N = spread.seeds
    seeds = spread.bent_samples[(slice(None),) + crop].astype(np.float64)  # (N, H, W, 3)
    bad = covered & ~np.isfinite(seeds).all(axis=(0, -1))
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"spread.bent_samples has non-finite vectors on {count} covered "
                         f"pixel(s), the first at {pixel_text(first)}: the spread is damaged "
                         "(remake it)")
    lengths = np.linalg.norm(seeds, axis=-1)
    seed_zero = covered & ~(np.isfinite(lengths) & (lengths > 0)).all(axis=0)
    seeds = _normalised(seeds)
    total = seeds.sum(axis=0)
    mean_dir = _normalised(total)
    usable = covered & ~seed_zero & ~cand_zero & np.isfinite(mean_dir).all(axis=-1)
    cand_only_zero = cand_zero & ~seed_zero
    if cand_only_zero.any():
        count, first = count_and_first(cand_only_zero)
        warnings.warn(f"candidate bent normals are zero on {count} covered pixel(s) where the "
                      f"method has a direction (first at {pixel_text(first)}); they are left out",
                      CandidateWarning, stacklevel=2)
    safe_mean = np.where(usable[..., None], mean_dir, 0.0)
    theta_seeds = angles_deg(seeds, safe_mean[None])  # (N, H, W)
    sum_sq = np.where(usable, (theta_seeds**2).sum(axis=0), 0.0)
    sd = np.sqrt(sum_sq / (N - 1))
    theta_c = np.where(usable, angles_deg(np.where(usable[..., None], cand_u, 0.0), safe_mean), 0.0)
    inflate = math.sqrt(1.0 + 1.0 / N)
    beyond = usable & (theta_c > SIGMAS * inflate * sd + allowance_deg)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        convention, ratios = bent_convention(cand_u, mean_dir, usable, np.where(usable, theta_c, np.nan))
    for w in caught:  # re-issued here, where the user called from
        warnings.warn(str(w.message).replace("fit the reference", "fit the method's mean"),
                      w.category, stacklevel=2)

    masks = {"all": usable, **band_masks(usable, depth=d, normal=n, view=view)}
    sizes = {name: int(m.sum()) for name, m in masks.items()}
    loo = N >= 3
    tests = sum(1 for c in sizes.values() if c) + (
        sum(1 for c in sizes.values() if c >= MIN_BIAS_PIXELS) if loo else 0)
    level = false_alarm / max(tests, 1)
    p = float(2.0 * stats.t.sf(SIGMAS, N - 1))
    t_one = float(stats.t.ppf(1.0 - level, N - 1))

    # leave-one-out: each seed against the other N - 1 (their mean direction and spread)
    seed_beyond = np.zeros((N, len(masks)), np.int64)
    seed_mean = np.zeros((N, len(masks)))
    if loo:
        k_loo = SIGMAS * math.sqrt(1.0 + 1.0 / (N - 1))
        for i in range(N):
            others = np.where(usable[..., None], _normalised(total - seeds[i]), 0.0)
            th = angles_deg(seeds, others[None])  # (N, H, W), row i the seed itself
            ss = (th**2).sum(axis=0) - th[i] ** 2
            others_sd = np.sqrt(np.maximum(ss, 0.0) / (N - 2))
            b = usable & (th[i] > k_loo * others_sd + allowance_deg)
            for g, m in enumerate(masks.values()):
                seed_beyond[i, g] = np.count_nonzero(b & m)
                seed_mean[i, g] = float(th[i][m].mean()) if m.any() else math.nan

    def judge(g: int, mask: np.ndarray) -> BentBandVerdict:
        count = int(mask.sum())
        if count == 0:
            nan = math.nan
            return BentBandVerdict(0, 0, nan, nan, nan, nan, nan, nan, nan, nan, False, nan, nan,
                                   True, True, True)
        k = int(beyond[mask].sum())
        allowed = float(stats.binom.ppf(1.0 - level, count, p)) / count
        seed_fraction = seed_fraction_spread = math.nan
        seed_mean_deg = seed_mean_spread = mean_limit = math.nan
        if loo:
            f = seed_beyond[:, g] / count
            seed_fraction, seed_fraction_spread = float(f.mean()), float(f.std(ddof=1))
            allowed = max(allowed, seed_fraction + t_one * seed_fraction_spread * inflate)
            a = seed_mean[:, g]
            seed_mean_deg, seed_mean_spread = float(a.mean()), float(a.std(ddof=1))
            mean_limit = seed_mean_deg + t_one * seed_mean_spread * inflate + allowance_deg
        mean_deg = float(theta_c[mask].mean())
        mean_tested = loo and count >= MIN_BIAS_PIXELS
        beyond_ok = k / count <= allowed
        mean_ok = mean_deg <= mean_limit or not mean_tested
        return BentBandVerdict(
            pixels=count, beyond=k, beyond_fraction=k / count, allowed_fraction=allowed,
            seed_fraction=seed_fraction, seed_fraction_spread=seed_fraction_spread,
            mean_deg=mean_deg, seed_mean_deg=seed_mean_deg,
            seed_mean_spread_deg=seed_mean_spread, mean_limit_deg=mean_limit,
            mean_tested=mean_tested, rms_deg=math.sqrt(float(np.mean(theta_c[mask] ** 2))),
            spread_rms_deg=math.sqrt(float(np.mean(sd[mask] ** 2))),
            beyond_ok=beyond_ok, mean_ok=mean_ok, consistent=beyond_ok and mean_ok)

    judged = {name: judge(g, m) for g, (name, m) in enumerate(masks.items())}
    overall = judged.pop("all")
    return BentVerdict(
        consistent=overall.consistent and all(b.consistent for b in judged.values()),
        overall=overall, bands=judged, seeds=N, params=spread.params, method=spread.method,
        allowance_deg=allowance_deg, false_alarm=false_alarm, test_level=level,
        pixel_probability=p, fraction_critical=t_one,
        candidate_zero=int(np.count_nonzero(cand_only_zero)),
        spread_zero=int(np.count_nonzero(seed_zero)), convention=convention,
        convention_rms_ratio=ratios, beyond_mask=beyond)
