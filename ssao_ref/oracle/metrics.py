"""Error figures of an occlusion image against a reference, split into bands: one module owns them.

:func:`compare_bent_normals` gives the same bands for bent normals, as angles in degrees.

:func:`compare` is what a graphics engineer calls to judge a shader's AO buffer against the
ray-traced reference, and what this project's tests, benchmarks and notebooks call instead of
recomputing RMSEs by hand. :func:`matching_reference` gives the ray-traced estimand whose
integrand an HBAO setting's formula discretizes (what HBAO converges to is its own limit,
:func:`ssao_ref.hbao_limit`). :func:`compare_result` compares every occlusion output of a
render with its reference (the ``compare`` render stage).

Conventions (DESIGN.md): every figure is of *occlusion* (0 open, 1 blocked); a candidate that
holds visibility (``1 - occlusion``, what a picture shows) is turned into occlusion first.
Empty pixels (depth ``inf``) are left out of every figure.

Bands
-----
Every figure is also given per band, a partition of the covered pixels in this order of
precedence (a pixel belongs to the first band whose test it passes):

1. ``border``: within :data:`BORDER_PX` pixels of the image edge (screen-space kernels lose
   their samples outside the image there);
2. ``halo``: the :data:`HALO_PX` pixels on each side of a depth discontinuity (Chebyshev
   distance, so diagonally too),
   i.e. of a pair of 4-neighbours whose depths differ by more than :data:`DISCONTINUITY_REL`
   of the nearer one (the blur's step threshold, ``DEFAULT_DEPTH_THRESHOLD``), or of which one
   is empty (a silhouette against the background); both sides of the step are in the band;
3. ``grazing``: ``n . v <`` :data:`GRAZING_COS`, with ``n`` the unit normal and ``v`` the unit
   vector from the surface point to the eye;
4. ``interior``: the rest.

Bands that need an input that was not given are empty: without ``depth`` there is no halo
band (and every pixel counts as covered), without ``normal`` no grazing band.

Candidate slips
---------------
Three mistakes in a candidate pass silently through an RMSE; :func:`compare` (and
:func:`ssao_ref.oracle.verdict.same_method_verdict`) make them loud with a one-line
:class:`CandidateWarning` and record them in the result:

- values outside ``[0, 1]`` (beyond :data:`RANGE_TOLERANCE`): visibility below 0 (occlusion
  above 1) is what a shader's strength or intensity knob above 1 gives;
- a candidate upside down (an OpenGL read-back, row 0 at the bottom) or mirrored left-right:
  the candidate is also compared flipped, and a flip that fits clearly better (RMSE below
  :data:`FLIP_RATIO` of the as-given RMSE) is reported as its ``orientation``. Every figure is
  of the candidate as given;
- a candidate read the wrong way round: occlusion given where visibility is expected (the
  default, ``candidate_is="visibility"``) or the other way: the candidate is also compared
  as ``1 - value``, and a fit clearly better that way (by :data:`FLIP_RATIO` again) names
  the other ``candidate_is`` (``swap_rmse_ratio``; ``reading_check``);
- (in the same-method verdict, against the method's own mean, where a correct candidate has
  no systematic error) a candidate scaled: its occlusion by a strength or intensity knob, its
  visibility by a stored working term; it fits clearly better divided by its least-squares
  scale (``scale_check``).

:func:`compare_bent_normals` does the same for bent normals in another view space's axes
(Direct3D's +z forward, y down) or flipped (:data:`BENT_CONVENTIONS`), and names vectors
stored as a texture's ``0.5 v + 0.5`` in its error.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from scipy import ndimage

from .._validation import check_choice, check_int, count_and_first
from ..methods.bilateral import DEFAULT_DEPTH_THRESHOLD

__all__ = [
    "BANDS",
    "BentComparison",
    "BentFigures",
    "BENT_CONVENTIONS",
    "BENT_FIT_DEG",
    "UNIT_TOLERANCE",
    "angles_deg",
    "bent_convention",
    "compare_bent_normals",
    "compare_bent_result",
    "BORDER_PX",
    "CandidateWarning",
    "Comparison",
    "DISCONTINUITY_REL",
    "FLIP_RATIO",
    "Figures",
    "GRAZING_COS",
    "HALO_PX",
    "ORIENTATIONS",
    "RANGE_TOLERANCE",
    "CANDIDATE_IS",
    "as_image",
    "band_masks",
    "check_candidate_finite",
    "compare",
    "compare_result",
    "json_number",
    "matching_reference",
    "orientation_check",
    "reading_check",
    "scale_check",
    "SCALE_MIN",
    "NORMAL_CONVENTIONS",
    "NORMAL_OFF_DEG",
    "NORMAL_MIN_PIXELS",
    "NORMAL_BOUND_DEG",
    "NormalsWarning",
    "normals_check",
    "pixel_text",
    "range_slips",
    "unit_field",
    "vector_field",
]

#: Band names, in order of precedence (see the module docstring).
BANDS = ("border", "halo", "grazing", "interior")

#: Width of the border band in pixels: an HBAO sample of a pixel this close to the edge leaves
#: the image as soon as the projected radius exceeds 8 px (the default kernels' radii project
#: to 10-40 px on the built-in scenes).
BORDER_PX = 8

#: Pixels on each side of a depth discontinuity that form the halo band (Chebyshev distance):
#: the band a depth-aware blur's step range and a screen-space kernel's silhouette errors occupy.
HALO_PX = 2

#: Relative depth step that makes a discontinuity: ``|z_p - z_q| > DISCONTINUITY_REL *
#: min(z_p, z_q)``, the cross-bilateral blur's default step threshold (5 %).
DISCONTINUITY_REL = DEFAULT_DEPTH_THRESHOLD

#: The cosine ``dot(n, v)`` below which a pixel is at a grazing angle (78.5 degrees from the
#: view ray), ``n`` the unit normal and ``v`` the unit vector to the eye.
GRAZING_COS = 0.2

CANDIDATE_IS = ("visibility", "occlusion")

#: Candidate values up to this far outside ``[0, 1]`` are rounding, not a slip, and are not
#: counted as out of range: a float32 shader that does not clamp its output computes AO from
#: two sines per direction (horizon and tangent), each within Vulkan's required absolute error
#: of ``2^-11`` for ``sin``/``cos``, so an open pixel may come out as ``-2^-10``. A strength
#: knob above 1 gives excursions of the order of the occlusion itself (0.01 to 1).
RANGE_TOLERANCE = 2.0**-10

#: A flip of the candidate "fits clearly better" when its RMSE against the reference is below
#: this fraction of the as-given RMSE (both over the same pixels). For a correct candidate
#: ``c = r + e`` (``e`` errors that do not follow the image's mirror asymmetry) the flipped
#: RMSE is about ``sqrt(D^2 + rmse^2)``, ``D`` the RMS difference between the reference and its
#: mirror image (the cross term averages out): not below the as-given RMSE, so the test does
#: not fire on noise; on a symmetric scene (``D = 0``) both fit equally (ratio 1). A flipped
#: candidate with errors of RMS ``s`` has the ratio ``s / sqrt(D^2 + s^2)``, below 1/2 once
#: ``D > sqrt(3) s``: the image's asymmetry clearly above the candidate's own error. Measured
#: on the built-in scenes at 96x72, HBAO seed 1 against seed 0: 2.6-9.9 as given, 0.10-0.38
#: flipped; left-right on the nearly symmetric corner, sphere-on-plane and thin-rods
#: 0.92-1.42 as given and 0.70-1.09 mirrored (no warning: the mirror fits about as well).
FLIP_RATIO = 0.5

#: The orientations a candidate is tried in: as given, upside down (rows reversed,
#: :func:`numpy.flipud`) and mirrored left-right (columns reversed, :func:`numpy.fliplr`).
ORIENTATIONS = ("given", "flipud", "fliplr")

#: The conventions candidate bent normals are tried in (:func:`compare_bent_normals`): as
#: given; with the eye-space axes of other view spaces, ``"-z"`` (+z forward, Direct3D's
#: left-handed view space, as XeGTAO's shaders use), ``"-y"`` (y down), ``"-y-z"`` (y down
#: and +z forward: turned a half turn about x); the vectors reversed (``"negated"``: pointing
#: into the surface, a sign slip or the mean occluded direction for the open one); and the
#: image upside down or mirrored (``"flipud"``, ``"fliplr"``; the vectors unchanged). One fits clearly better when its RMS
#: angle is below :data:`FLIP_RATIO` of the as-given one and below :data:`BENT_FIT_DEG`: for a
#: correct candidate an axis negated turns a bent normal, which faces the camera, by ``2
#: acos(|v_z|)`` or ``2 acos(|v_y|)``, tens of degrees, and a flip of the image is judged as
#: for occlusion (:data:`FLIP_RATIO`'s argument, with the RMS angle for the RMSE). Measured
#: on the OpenGL example (``data/examples/gl-default``, GTAO 4 x 8 against the reference's
#: bent normal at 64 rays, ``tests/test_cli_oracle.py::
#: test_bent_normal_conventions_on_the_opengl_example``): as given 4.5 degrees RMS, every
#: other convention 13-32x that; each of the six slips made on purpose is named, its fix at
#: 0.03-0.08x the as-given RMS angle.
BENT_CONVENTIONS = ("given", "-z", "-y", "-y-z", "negated", "flipud", "fliplr")

#: The RMS angle (degrees) below which another convention of the candidate bent normals
#: counts as a fit at all: a candidate that is wrong everywhere (a field turned 179 degrees)
#: fits any axis negated better (80 degrees RMS), yet none is its fix. GTAO at its coarsest
#: (1 slice x 2 steps) is 35 degrees RMS on the OpenGL example (``ssao-ref compare
#: --key reference_bent_normal`` against the reference's bent normal at 256 rays).
BENT_FIT_DEG = 45.0

#: Each convention's fix, for the warning.
_BENT_FIXES = {
    "-z": ("with z negated", "its view space looks down +z (Direct3D's): negate z"),
    "-y": ("with y negated", "its y axis points down: negate y"),
    "-y-z": ("with y and z negated", "its view space has y down and +z forward: negate y and z"),
    "negated": ("negated", "its vectors point into the surface (a reversed sign, or the "
                "occluded direction for the open one): negate them"),
    "flipud": ("upside down", "is row 0 at the bottom (an OpenGL read-back)? flip it with "
               "np.flipud or --flip-y"),
    "fliplr": ("mirrored left-right", "flip it with np.fliplr"),
}
_BENT_SIGNS = {"-z": (1.0, 1.0, -1.0), "-y": (1.0, -1.0, 1.0), "-y-z": (1.0, -1.0, -1.0),
               "negated": (-1.0, -1.0, -1.0)}


#: The conventions given eye-space normals are tried in (:func:`normals_check`): as given;
#: still texture-encoded (``0.5 n + 0.5``, decoded ``2 v - 1``); other view spaces' axes
#: (``"-z"``, ``"-y"``, ``"-y-z"``, as :data:`BENT_CONVENTIONS`); world space (turned to eye
#: space by the camera's pose); the image upside down.
NORMAL_CONVENTIONS = ("given", "encoded", "-z", "-y", "-y-z", "world", "flipud")

#: Median angle (degrees) between given normals and the depth buffer's own (from its position
#: derivatives, exact on planes) above which the given ones are not this buffer's eye-space
#: normals: correct normals differ only at creases and silhouettes, where one-sided differences
#: span two faces (the OpenGL example: median 0.03 deg; six slips made on purpose, 28-90 deg:
#: ``tests/test_cli_oracle.py::test_given_normals_slips_on_the_opengl_example_are_named``).
NORMAL_OFF_DEG = 5.0


#: The fewest pixels with accurate normals from depth that :func:`normals_check` judges by.
NORMAL_MIN_PIXELS = 64

#: The largest storage bound (:func:`ssao_ref.raster.depth.normal_error_bound_deg`, degrees)
#: of a pixel whose normal from depth :func:`normals_check` judges by. The bound is a worst
#: case: the normals' own median error is 0.04-0.16 of its median (``default`` at 640x480:
#: 24-bit 0.06 of 1.6 degrees, half floats 3.9 of 32, D16 8.7 of 56), so at the threshold a
#: correct normal's median error is about 0.16 x 10 = 1.6 degrees, well under
#: :data:`NORMAL_OFF_DEG`; D16 and half floats (bounds from 25 degrees up) are not judged,
#: 24-bit and float32 are, up to 1920x1080 (their bounds there at most 6.1 degrees, median
#: 3.4).
NORMAL_BOUND_DEG = 10.0


class NormalsWarning(UserWarning):
    """Given normals that are not the depth buffer's eye-space normals (:func:`normals_check`):
    texture-encoded, in another space's axes, upside down, or simply other."""


class CandidateWarning(UserWarning):
    """A candidate AO image that looks like a slip: values outside ``[0, 1]`` (a strength knob
    above 1), or upside down / mirrored (it fits the reference clearly better flipped).

    Issued by :func:`compare` and :func:`ssao_ref.oracle.verdict.same_method_verdict`, one line
    that names the fix; the result records the counts and the orientation. Silence it with
    ``warnings.simplefilter("ignore", CandidateWarning)``.
    """


@dataclass(frozen=True)
class Figures:
    """Error figures of a candidate occlusion against the reference over a set of pixels.

    Parameters
    ----------
    pixels : int
        Number of pixels the figures are over (0 gives NaN figures).
    rmse, mae : float
        Root-mean-square and mean absolute error of the occlusion.
    bias : float
        Mean signed error ``candidate - reference``: > 0 over-occludes, < 0 under-occludes.
    max_abs : float
        Largest absolute error.
    p95_abs : float
        95th percentile of the absolute error (linear interpolation, :func:`numpy.percentile`).
    psnr : float
        Peak signal-to-noise ratio in dB for a peak of 1: ``-10 log10(mse)``; ``inf`` for an
        exact match.
    beyond_3se : float or None
        Fraction of the pixels more than 3 reference standard errors, plus a float32
        candidate's rounding (:data:`RANGE_TOLERANCE`, 2^-10), away from the reference
        (``|error| > 3 stderr + RANGE_TOLERANCE``: where every ray agreed, stderr is 0, and an
        open surface's 1e-7 is no error). ``None`` when no standard error was given. A
        candidate that equals the true occlusion has about 0.3 % there (for normal errors of
        the reference). A pixel whose rays all missed (or all hit) says only that the truth is
        within about ``3 / samples`` of it, which stderr 0 does not carry: with few rays a
        correct candidate's small occlusion there still counts as beyond.
    """

    pixels: int
    rmse: float
    mae: float
    bias: float
    max_abs: float
    p95_abs: float
    psnr: float
    beyond_3se: float | None

    def to_dict(self) -> dict[str, Any]:
        """The figures as JSON-ready values (NaN -> None, inf -> "inf")."""
        return {f.name: json_number(getattr(self, f.name)) for f in fields(Figures)}


@dataclass(frozen=True)
class Comparison(Figures):
    """What :func:`compare` returns: the figures over all covered pixels, and per band.

    Parameters
    ----------
    pixels, rmse, mae, bias, max_abs, p95_abs, psnr, beyond_3se
        The figures over all covered pixels, as in :class:`Figures`.
    bands : dict of str to Figures
        The same figures over each band of :data:`BANDS` (a partition of the covered pixels).
    candidate_is : str
        How the candidate was read, ``"visibility"`` or ``"occlusion"``.
    below_0, above_1 : int
        Covered pixels whose candidate value (as given, visibility or occlusion) is below
        ``-RANGE_TOLERANCE`` or above ``1 + RANGE_TOLERANCE`` (:data:`RANGE_TOLERANCE`).
    out_of_range : int
        ``below_0 + above_1``.
    out_of_range_fraction : float
        ``out_of_range / pixels`` (0 when there are no pixels).
    orientation : {"given", "flipud", "fliplr"}
        ``"given"`` unless the candidate flipped upside down (``"flipud"``) or left-right
        (``"fliplr"``) fits the reference clearly better: RMSE below :data:`FLIP_RATIO` of the
        as-given RMSE. The figures are always of the candidate as given.
    flip_rmse_ratio : dict of str to float
        ``"flipud"`` and ``"fliplr"``: the flipped candidate's RMSE over the as-given RMSE,
        both over the covered pixels whose mirror pixel is covered too (NaN when the as-given
        RMSE is 0 there or no such pixel exists).
    swap_rmse_ratio : float
        The RMSE of the candidate read the other way round (``1 - value``: occlusion taken for
        visibility or the reverse) over the as-given RMSE (NaN when the as-given RMSE is 0);
        below :data:`FLIP_RATIO` a :class:`CandidateWarning` names the other ``candidate_is``.
    """

    bands: dict[str, Figures] = field(default_factory=dict)
    candidate_is: str = "visibility"
    below_0: int = 0
    above_1: int = 0
    out_of_range: int = 0
    out_of_range_fraction: float = 0.0
    orientation: str = "given"
    flip_rmse_ratio: dict[str, float] = field(default_factory=dict)
    swap_rmse_ratio: float = math.nan

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the overall figures, ``candidate_is``, ``bands`` (name -> figures), and
        the slips: ``below_0``, ``above_1``, ``out_of_range``, ``out_of_range_fraction``,
        ``orientation``, ``flip_rmse_ratio`` and ``swap_rmse_ratio``."""
        d = Figures.to_dict(self)
        d["candidate_is"] = self.candidate_is
        d["bands"] = {name: b.to_dict() for name, b in self.bands.items()}
        for name in ("below_0", "above_1", "out_of_range", "out_of_range_fraction", "orientation",
                     "swap_rmse_ratio"):
            d[name] = json_number(getattr(self, name))
        d["flip_rmse_ratio"] = {k: json_number(v) for k, v in self.flip_rmse_ratio.items()}
        return d

    def table(self) -> str:
        """A short text table: one row for all covered pixels and one per band."""
        head = f"{'pixels':<10}{'count':>8}{'rmse':>10}{'mae':>10}{'bias':>11}{'max_abs':>10}{'psnr':>8}{'>3se':>8}"
        rows = [head]
        for name, fig in [("all", self), *self.bands.items()]:
            if fig.pixels == 0:
                rows.append(f"{name:<10}{0:>8d}" + "".join(f"{'-':>{w}}" for w in (10, 10, 11, 10, 8, 8)))
                continue
            b3 = "-" if fig.beyond_3se is None or fig.pixels == 0 else f"{fig.beyond_3se:.2%}"
            psnr = "inf" if math.isinf(fig.psnr) else f"{fig.psnr:.1f}"
            rows.append(
                f"{name:<10}{fig.pixels:>8d}{fig.rmse:>10.4g}{fig.mae:>10.4g}{fig.bias:>+11.3e}"
                f"{fig.max_abs:>10.4g}{psnr:>8}{b3:>8}"
            )
        return "\n".join(rows)


def json_number(v):
    """A float for JSON: NaN becomes None and infinities the strings "inf" and "-inf".

    Parameters
    ----------
    v : object
        A figure; anything but a float is returned unchanged.

    Returns
    -------
    float, str, None or object
        ``v``, None, ``"inf"`` or ``"-inf"``.
    """
    if isinstance(v, float):
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
    return v


# ------------------------------------------------------------------------------ inputs
def as_image(value, name: str) -> np.ndarray:
    """``value`` as a real numeric array, or a ValueError naming ``name``.

    Parameters
    ----------
    value : array_like
        The input (bool, integer or float).
    name : str
        The argument's name, for the error message.

    Returns
    -------
    numpy.ndarray
        ``numpy.asarray(value)`` (not copied when already an array).
    """
    try:
        a = np.asarray(value)
    except Exception:
        raise ValueError(f"{name} must be an array, got {type(value).__name__}") from None
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be a real numeric array, got dtype {a.dtype}")
    return a


def _layer0(value, name: str, shape: tuple[int, int], vector: bool) -> np.ndarray:
    """``(H, W)`` (or ``(H, W, 3)``) from an image or a one-or-more-layer ``(L, H, W[, 3])`` stack."""
    a = as_image(value, name)
    want = shape + ((3,) if vector else ())
    if a.shape == want:
        return a
    if a.ndim == len(want) + 1 and a.shape[1:] == want and a.shape[0] >= 1:
        return a[0]
    raise ValueError(
        f"{name} must have shape {want} (or (L,) + {want}, of which layer 0 is used) like the "
        f"reference, got {a.shape}"
    )


def pixel_text(index: tuple[int, ...]) -> str:
    """A pixel index for a message: ``[y=.., x=..]`` (row 0 at the top).

    Parameters
    ----------
    index : tuple of int
        ``(y, x)``, or any other index (then written as a list).

    Returns
    -------
    str
        The text.
    """
    return f"[y={index[0]}, x={index[1]}]" if len(index) == 2 else str(list(index))


def band_masks(
    covered: np.ndarray,
    *,
    depth: np.ndarray | None = None,
    normal: np.ndarray | None = None,
    view: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The bands of :data:`BANDS` as boolean ``(H, W)`` masks, a partition of ``covered``.

    Parameters
    ----------
    covered : (H, W) bool
        The pixels the figures are over.
    depth : (H, W) float, optional
        Positive linear depth, ``inf`` where empty; gives the halo band.
    normal : (H, W, 3) float, optional
        Unit eye-space normals; gives the grazing band, with ``view``.
    view : (H, W, 3) float, optional
        Eye-space vectors from the surface to the eye (any length; normalised here). ``None``
        takes the view axis ``(0, 0, 1)`` everywhere (exact at the image centre).

    Returns
    -------
    dict of str to (H, W) bool
        One mask per band name, in :data:`BANDS` order; they do not overlap and their union is
        ``covered``.

    Examples
    --------
    >>> import numpy as np
    >>> depth = np.ones((20, 20)); depth[:, 10:] = 2.0          # a step between columns 9 and 10
    >>> m = band_masks(np.ones((20, 20), bool), depth=depth)
    >>> np.flatnonzero(m["halo"][10]).tolist()                  # 2 px either side, inside the border
    [8, 9, 10, 11]
    """
    covered = np.asarray(covered, dtype=bool)
    h, w = covered.shape
    taken = ~covered
    out = {}
    border = np.zeros((h, w), bool)
    k = BORDER_PX
    border[:k, :] = border[-k:, :] = True
    border[:, :k] = border[:, -k:] = True
    out["border"] = border & ~taken
    taken = taken | out["border"]
    halo = np.zeros((h, w), bool)
    if depth is not None:
        halo = _discontinuity_halo(np.asarray(depth, dtype=np.float64))
    out["halo"] = halo & ~taken
    taken = taken | out["halo"]
    grazing = np.zeros((h, w), bool)
    if normal is not None:
        n = np.asarray(normal, dtype=np.float64)
        v = np.broadcast_to(np.array([0.0, 0.0, 1.0]), n.shape) if view is None else np.asarray(view, np.float64)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.sum(n * v, axis=-1) / (np.linalg.norm(n, axis=-1) * np.linalg.norm(v, axis=-1))
        grazing = cos < GRAZING_COS  # NaN (empty) compares False
    out["grazing"] = grazing & ~taken
    taken = taken | out["grazing"]
    out["interior"] = ~taken
    return out


def _discontinuity_halo(depth: np.ndarray) -> np.ndarray:
    """Pixels within HALO_PX of a depth step (both sides marked)."""
    edge = np.zeros(depth.shape, bool)
    finite = np.isfinite(depth)
    for axis in (0, 1):
        a = depth[(slice(None), slice(0, -1)) if axis == 1 else (slice(0, -1), slice(None))]
        b = depth[(slice(None), slice(1, None)) if axis == 1 else (slice(1, None), slice(None))]
        fa = finite[(slice(None), slice(0, -1)) if axis == 1 else (slice(0, -1), slice(None))]
        fb = finite[(slice(None), slice(1, None)) if axis == 1 else (slice(1, None), slice(None))]
        with np.errstate(invalid="ignore"):
            step = np.abs(a - b) > DISCONTINUITY_REL * np.minimum(a, b)
        step = np.where(fa & fb, step, fa != fb)  # covered next to empty: a silhouette
        if axis == 1:
            edge[:, :-1] |= step
            edge[:, 1:] |= step
        else:
            edge[:-1, :] |= step
            edge[1:, :] |= step
    if not edge.any():
        return edge
    # the pixels touching a step are the first on each side; HALO_PX - 1 more each way
    size = 2 * HALO_PX - 1
    return ndimage.binary_dilation(edge, structure=np.ones((size, size), bool))


def _figures(err: np.ndarray, beyond: np.ndarray | None) -> Figures:
    n = int(err.size)
    if n == 0:
        nan = float("nan")
        return Figures(0, nan, nan, nan, nan, nan, nan, None if beyond is None else nan)
    mse = float(np.mean(err * err))
    psnr = math.inf if mse == 0 else -10.0 * math.log10(mse)
    return Figures(
        pixels=n,
        rmse=math.sqrt(mse),
        mae=float(np.mean(np.abs(err))),
        bias=float(np.mean(err)),
        max_abs=float(np.max(np.abs(err))),
        p95_abs=float(np.percentile(np.abs(err), 95)),
        psnr=psnr,
        beyond_3se=None if beyond is None else float(np.mean(beyond)),
    )


# ------------------------------------------------------------------------------ candidate slips
def check_candidate_finite(cand: np.ndarray, covered: np.ndarray) -> None:
    """Refuse NaN or inf in the candidate on a covered pixel: how many, and where the first is.
    When the candidate turned upside down is finite on every covered pixel (its empty pixels
    are NaN and it is upside down), the message says so.

    Parameters
    ----------
    cand : (H, W) float array
        The candidate image.
    covered : (H, W) bool array
        The covered pixels.

    Raises
    ------
    ValueError
        On a non-finite candidate value at a covered pixel.
    """
    bad = covered & ~np.isfinite(cand)
    if bad.any():
        count, first = count_and_first(bad)
        kind = "NaN" if np.isnan(cand[first]) else "infinite"
        hint = ""
        if np.isfinite(np.flipud(cand)[covered]).all():
            hint = ("; flipped upside down it is finite on every covered pixel: is row 0 at the "
                    "bottom? flip it with np.flipud or --flip-y")
        raise ValueError(
            f"candidate has {count} non-finite value(s) on covered pixels (NaN: "
            f"{int(np.isnan(cand[bad]).sum())}); the first is {kind} at {pixel_text(first)} "
            f"(row 0 at the top){hint}"
        )


def range_slips(cand: np.ndarray, covered: np.ndarray, candidate_is: str, *,
                 stacklevel: int) -> tuple[int, int]:
    """Counts of covered candidate values below ``-RANGE_TOLERANCE`` and above
    ``1 + RANGE_TOLERANCE``; a one-line :class:`CandidateWarning` when there are any.

    Parameters
    ----------
    cand : (H, W) float array
        The candidate as given (visibility or occlusion).
    covered : (H, W) bool array
        The covered pixels.
    candidate_is : {"visibility", "occlusion"}
        How the candidate is read (it picks the hint of the warning).
    stacklevel : int
        The warning's stack level (so that it names the user's call).

    Returns
    -------
    below_0, above_1 : int
        The counts.
    """
    v = cand[covered]
    below = int(np.count_nonzero(v < -RANGE_TOLERANCE))
    above = int(np.count_nonzero(v > 1.0 + RANGE_TOLERANCE))
    if below or above:
        # a strength knob above 1 pushes visibility below 0, occlusion above 1
        strength_side = "below 0" if candidate_is == "visibility" else "above 1"
        parts = []
        if below:
            parts.append(f"{below} below 0 (min {float(v.min()):.4g})")
        if above:
            parts.append(f"{above} above 1 (max {float(v.max()):.4g})")
        hints = []
        if (below if strength_side == "below 0" else above):
            hints.append(f"values {strength_side}: is a strength or intensity knob above 1? "
                         "set it to 1 for a check")
        other = "above 1" if strength_side == "below 0" else "below 0"
        if (above if other == "above 1" else below):
            hints.append(f"values {other}: is the output unclamped, or not scaled to [0, 1]?")
        warnings.warn(
            f"candidate ({candidate_is}) has {below + above} of {v.size} covered value(s) "
            f"outside [0, 1]: {', '.join(parts)}; {'; '.join(hints)}",
            CandidateWarning, stacklevel=stacklevel,
        )
    return below, above


def orientation_check(occ: np.ndarray, ref: np.ndarray, covered: np.ndarray, what: str, *,
                      stacklevel: int) -> tuple[str, dict[str, float]]:
    """The candidate's orientation (:data:`ORIENTATIONS`) and the flipped-over-given RMSE
    ratios; a one-line :class:`CandidateWarning` when a flip fits clearly better.

    Each flip is judged over the covered pixels whose mirror pixel is covered too, so that both
    RMSEs are over the same pixels.

    Parameters
    ----------
    occ : (H, W) float array
        The candidate's occlusion, finite on ``covered``.
    ref : (H, W) float array
        The reference (or the spread's mean), finite on ``covered``.
    covered : (H, W) bool array
        The covered pixels.
    what : str
        What ``ref`` is, for the warning (``"reference"``).
    stacklevel : int
        The warning's stack level.

    Returns
    -------
    orientation : {"given", "flipud", "fliplr"}
        The orientation that fits.
    ratios : dict of str to float
        ``"flipud"`` and ``"fliplr"``: the flipped RMSE over the as-given RMSE (NaN where
        undefined).
    """
    ratios: dict[str, float] = {}
    rmses: dict[str, tuple[float, float]] = {}
    for name, flip in (("flipud", np.flipud), ("fliplr", np.fliplr)):
        both = covered & flip(covered)
        if not both.any():
            ratios[name] = math.nan
            continue
        r = ref[both]
        given = math.sqrt(float(np.mean((occ[both] - r) ** 2)))
        flipped = math.sqrt(float(np.mean((flip(occ)[both] - r) ** 2)))
        rmses[name] = (flipped, given)
        ratios[name] = flipped / given if given > 0 else math.nan
    fits = [n for n in ("flipud", "fliplr") if ratios[n] < FLIP_RATIO]  # NaN compares False
    if not fits:
        return "given", ratios
    best = min(fits, key=ratios.__getitem__)
    flipped, given = rmses[best]
    how, fix = (("upside down", "is row 0 at the bottom (an OpenGL read-back)? flip it with "
                 "np.flipud or --flip-y (or, if the depth buffer the reference was computed "
                 "from is the one read bottom-up, flip that)") if best == "flipud" else
                ("mirrored left-right", "flip it with np.fliplr"))
    warnings.warn(
        f"candidate fits the {what} clearly better {how} (RMSE {flipped:.4g} flipped, "
        f"{given:.4g} as given): {fix}",
        CandidateWarning, stacklevel=stacklevel,
    )
    return best, ratios


def _depth_image(depth, shape) -> np.ndarray:
    """Layer 0 of a depth argument as float64, checked: no NaN, and positive linear eye depth
    where finite (``inf`` marks an empty pixel)."""
    d = _layer0(depth, "depth", shape, vector=False).astype(np.float64)
    if np.isnan(d).any():
        count, first = count_and_first(np.isnan(d))
        raise ValueError(f"depth has {count} NaN value(s); the first at {pixel_text(first)}")
    bad = np.isfinite(d) & ~(d > 0)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"depth must be positive linear eye depth (inf where empty); {count} "
                         f"value(s) are <= 0, the first is {d[first]:g} at {pixel_text(first)}")
    return d


def _check_camera(camera) -> None:
    from ..scene.camera import Camera

    if not isinstance(camera, Camera):
        raise ValueError(f"camera must be a ssao_ref.Camera, got {type(camera).__name__}")


#: The least ``|k - 1|`` of a scale :func:`scale_check` names (a scale that small is no knob).
#: The decisive test is the RMSE scaled back: a correct candidate's best scale can be up to
#: 0.07 from 1 (the occlusion scale of a mostly open image is noisy), but scaling it back
#: does not halve its RMSE: none of 48 correct candidates was named (every built-in scene at
#: 96x72, HBAO and GTAO against their spreads, three seeds each).
SCALE_MIN = 0.02


def scale_check(occ: np.ndarray, ref: np.ndarray, covered: np.ndarray, what: str, *,
                stacklevel: int, warn: bool = True) -> tuple[float, float, str | None]:
    """Whether the candidate is the reference scaled: its occlusion by a strength or
    intensity knob left on, or its visibility by a stored working term (XeGTAO's is
    visibility / 1.5); a one-line :class:`CandidateWarning` naming the factor when it fits
    clearly better scaled back.

    For each of occlusion (``x = occ``, ``y = ref``) and visibility (``x = 1 - occ``, ``y = 1 -
    ref``) the least-squares scale through the origin is ``k = sum(x y) / sum(y^2)``; the
    candidate fits clearly better scaled when the RMSE of ``x / k - y`` is below
    :data:`FLIP_RATIO` of the as-given RMSE and ``|k - 1| >`` :data:`SCALE_MIN`. A wrong radius
    or a coarser setting moves open and occluded pixels differently (an open pixel stays at
    0), so a scale does not fit it.

    For a same-method check (``ref`` the method's own mean): against the truth a method's own
    error can be scale-like (a coarse HBAO under-occludes in proportion), which is no slip.

    Parameters
    ----------
    occ, ref, covered, what, stacklevel
        As :func:`orientation_check` (``occ`` the candidate's occlusion as read).
    warn : bool
        Whether to warn (False when another slip, a flip or the reading, was named: the
        scale of a candidate read the wrong way round means nothing).

    Returns
    -------
    scale : float
        The candidate's scale, as its occlusion over the reference's (> 1: over-occludes) for
        the better-fitting of the two, as its visibility's (< 1) for the visibility's; NaN
        when nothing is covered.
    ratio : float
        The better scaled RMSE over the as-given one (NaN when the as-given RMSE is 0).
    of : {"occlusion", "visibility"} or None
        What the candidate fits clearly better scaled in, when it does and the warning names
        it; None otherwise.
    """
    if not covered.any():
        return math.nan, math.nan, None
    o, r = occ[covered].astype(np.float64), ref[covered].astype(np.float64)
    given = math.sqrt(float(np.mean((o - r) ** 2)))
    if given == 0:
        return 1.0, math.nan, None
    best = (math.nan, math.inf, "")
    for kind, x, y in (("occlusion", o, r), ("visibility", 1.0 - o, 1.0 - r)):
        yy = float(np.dot(y, y))
        if not yy > 0:
            continue
        k = float(np.dot(x, y)) / yy
        if not (k > 0 and math.isfinite(k)):
            continue
        scaled = math.sqrt(float(np.mean((x / k - y) ** 2)))
        if scaled < best[1]:
            best = (k, scaled, kind)
    k, scaled, kind = best
    if not kind:
        return math.nan, math.nan, None
    ratio = scaled / given
    if not (warn and ratio < FLIP_RATIO and abs(k - 1.0) > SCALE_MIN):
        return k, ratio, None
    cause = ("a strength or intensity knob left on? set it to 1" if kind == "occlusion" else
             "a stored working term (XeGTAO's is visibility / 1.5)? undo it")
    warnings.warn(
        f"candidate fits the {what} clearly better with its {kind} divided by {k:.4g} "
        f"(RMSE {scaled:.4g}, {given:.4g} as given): {cause}, or divide the candidate's "
        f"{kind} by {k:.4g}", CandidateWarning, stacklevel=stacklevel)
    return k, ratio, kind


def reading_check(occ: np.ndarray, ref: np.ndarray, covered: np.ndarray, what: str,
                  candidate_is: str, *, stacklevel: int) -> float:
    """The RMSE of the candidate read the other way round over the as-given RMSE; a one-line
    :class:`CandidateWarning` naming the other ``candidate_is`` when it fits clearly better.

    Read the other way, the candidate's occlusion is ``1 - occ``. The test is
    :data:`FLIP_RATIO`'s, with ``D`` the RMS of ``1 - 2 ref`` (the reference against its own
    swap): a candidate read the right way with errors of RMS ``e`` gives about ``sqrt(D^2 +
    e^2) / e >= 1``, one read the wrong way ``e / sqrt(D^2 + e^2)``, below 1/2 once ``D >
    sqrt(3) e``. Only where the reference is near 1/2 everywhere (``D`` small) do both fit alike,
    and nothing is said.

    Parameters
    ----------
    occ, ref, covered, what, stacklevel
        As :func:`orientation_check` (``occ`` the candidate's occlusion as read).
    candidate_is : {"visibility", "occlusion"}
        How the candidate was read.

    Returns
    -------
    float
        The ratio (NaN when the as-given RMSE is 0 or nothing is covered).
    """
    if not covered.any():
        return math.nan
    o, r = occ[covered], ref[covered]
    given = math.sqrt(float(np.mean((o - r) ** 2)))
    swapped = math.sqrt(float(np.mean((1.0 - o - r) ** 2)))
    ratio = swapped / given if given > 0 else math.nan
    if ratio < FLIP_RATIO:  # NaN compares False
        other = "occlusion" if candidate_is == "visibility" else "visibility"
        warnings.warn(
            f"candidate fits the {what} clearly better read as {other} (RMSE {swapped:.4g} "
            f"read as {other}, {given:.4g} as {candidate_is}): is it {other} rather than "
            f"{candidate_is}? pass candidate_is={other!r} (on the command line --candidate-is "
            f"{other})",
            CandidateWarning, stacklevel=stacklevel,
        )
    return ratio


def compare(
    candidate,
    reference,
    *,
    reference_stderr=None,
    depth=None,
    normal=None,
    candidate_is="visibility",
    camera=None,
    position=None,
) -> Comparison:
    """Error figures of a candidate AO image against a reference occlusion, split into bands.

    Parameters
    ----------
    candidate : (H, W) float array
        The implementation's AO image; visibility (``1 - occlusion``, white = open) unless
        ``candidate_is="occlusion"``. NaN or inf on a covered pixel is refused (how many and
        where); on an empty pixel it is ignored, like the rest of that pixel.
    reference : (H, W) float array
        The reference occlusion (``reference_occlusion`` of :func:`ssao_ref.render`).
    reference_stderr : (H, W) float array, optional
        Its standard error; gives ``beyond_3se``.
    depth : (H, W) or (L, H, W) float array, optional
        Positive linear depth (layer 0 of a stack), ``inf`` where empty: empty pixels are left
        out, and the halo band is found from it. Without it every pixel counts.
    normal : (H, W, 3) or (L, H, W, 3) float array, optional
        Unit eye-space normals: the grazing band.
    candidate_is : {"visibility", "occlusion"}
        What ``candidate`` holds.
    camera : Camera, optional
        Gives the per-pixel view vectors of the grazing test
        (:meth:`~ssao_ref.Camera.pixel_directions_eye`).
    position : (H, W, 3) or (L, H, W, 3) float array, optional
        Eye-space positions; the view vector is ``-position`` (used when ``camera`` is not
        given). Without either, the view axis ``(0, 0, 1)`` stands for every pixel's view
        vector.

    Returns
    -------
    Comparison
        ``rmse``, ``mae``, ``bias`` (signed: > 0 is over-occlusion), ``max_abs``, ``psnr``
        (peak 1), ``beyond_3se`` and ``bands`` (:data:`BANDS`), all of occlusion over the
        covered pixels; and the candidate's slips: ``below_0``, ``above_1``,
        ``out_of_range``, ``out_of_range_fraction``, ``orientation``, ``flip_rmse_ratio``.

    Raises
    ------
    ValueError
        For shapes that differ from the reference's, a bad ``candidate_is``, NaN or inf in the
        candidate on a covered pixel, and non-finite reference values on a covered pixel.

    Warns
    -----
    CandidateWarning
        When covered candidate values lie outside ``[0, 1]`` (beyond
        :data:`RANGE_TOLERANCE`), and when the candidate fits the reference clearly better
        flipped upside down or left-right (:data:`FLIP_RATIO`); one line each, naming the fix.

    Notes
    -----
    ``err = occ_candidate - reference`` per covered pixel; ``rmse = sqrt(mean(err^2))``,
    ``psnr = -10 log10(mean(err^2))``. See the module docstring for the bands.

    The orientation test compares ``rmse(flip(occ) - reference)`` with
    ``rmse(occ - reference)`` over the covered pixels whose mirror pixel is covered too, for
    ``flip`` = :func:`numpy.flipud` and :func:`numpy.fliplr`; the smaller ratio below
    :data:`FLIP_RATIO` names the orientation (its justification is at the constant).

    Examples
    --------
    >>> import numpy as np
    >>> ref = np.full((16, 16), 0.25)
    >>> c = compare(1.0 - ref - 0.1, ref)       # a visibility image 0.1 too dark everywhere
    >>> round(c.rmse, 6), round(c.bias, 6)      # over-occludes by 0.1
    (0.1, 0.1)
    >>> c.bands["border"].pixels + c.bands["interior"].pixels
    256
    """
    check_choice(candidate_is, "candidate_is", CANDIDATE_IS)
    ref = as_image(reference, "reference").astype(np.float64)
    if ref.ndim != 2:
        raise ValueError(f"reference must be an (H, W) image, got shape {ref.shape}")
    shape = ref.shape
    cand = as_image(candidate, "candidate")
    if cand.shape != shape:
        raise ValueError(f"candidate has shape {cand.shape}, the reference {shape}")
    cand = cand.astype(np.float64)
    if depth is not None:
        d = _depth_image(depth, shape)
        covered = np.isfinite(d)
    else:
        d = None
        covered = np.ones(shape, bool)
    n = None if normal is None else _layer0(normal, "normal", shape, vector=True)
    view = None
    if camera is not None:
        _check_camera(camera)
        if tuple(camera.shape) != shape:
            raise ValueError(f"camera is {camera.width}x{camera.height}, the reference {shape[1]}x{shape[0]}")
        view = -camera.pixel_directions_eye(np.float64, writeable=False)
    elif position is not None:
        view = -_layer0(position, "position", shape, vector=True).astype(np.float64)
    check_candidate_finite(cand, covered)
    bad = covered & ~np.isfinite(ref)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"reference has {count} non-finite value(s) on covered pixels; the first at {pixel_text(first)}")
    se = None
    if reference_stderr is not None:
        se = as_image(reference_stderr, "reference_stderr").astype(np.float64)
        if se.shape != shape:
            raise ValueError(f"reference_stderr has shape {se.shape}, the reference {shape}")
        if not (se[covered] >= 0).all():
            count, first = count_and_first(covered & ~(se >= 0))
            raise ValueError(f"reference_stderr must be >= 0; {count} value(s) are not, the first at {pixel_text(first)}")
    below_0, above_1 = range_slips(cand, covered, candidate_is, stacklevel=3)
    occ = 1.0 - cand if candidate_is == "visibility" else cand
    orientation, flip_ratio = orientation_check(occ, ref, covered, "reference", stacklevel=3)
    swap_ratio = reading_check(occ, ref, covered, "reference", candidate_is, stacklevel=3)
    err_img = occ - ref
    beyond_img = None if se is None else np.abs(err_img) > 3.0 * se + RANGE_TOLERANCE
    masks = band_masks(covered, depth=d, normal=n, view=view)

    def figs(mask):
        return _figures(err_img[mask], None if beyond_img is None else beyond_img[mask])

    overall = figs(covered)
    return Comparison(
        **{f.name: getattr(overall, f.name) for f in fields(Figures)},
        bands={name: figs(m) for name, m in masks.items()},
        candidate_is=candidate_is,
        below_0=below_0,
        above_1=above_1,
        out_of_range=below_0 + above_1,
        out_of_range_fraction=(below_0 + above_1) / overall.pixels if overall.pixels else 0.0,
        orientation=orientation,
        flip_rmse_ratio=flip_ratio,
        swap_rmse_ratio=swap_ratio,
    )


# ------------------------------------------------------------------------------ estimands
def matching_reference(hbao_params=None, **overrides):
    """The ray-traced estimand whose integrand a method's formula, at these settings, discretizes.

    Parameters
    ----------
    hbao_params : HBAOParams, GTAOParams, HBAOPlusParams or mapping, optional
        The kernel's settings: :class:`~ssao_ref.HBAOParams` (or a ``[effects.hbao]`` table
        as a mapping, or None for HBAO's defaults), :class:`~ssao_ref.GTAOParams` or
        :class:`~ssao_ref.HBAOPlusParams`.
    **overrides
        Other fields of :class:`~ssao_ref.ReferenceParams` to set (``samples``, ``seed``,
        ``target_stderr``, ``target="mesh"`` to trace the true geometry).

    Returns
    -------
    ReferenceParams
        ``radius`` = the kernel's ``R`` and ``target="heightfield"`` (the depth buffer closed
        into a height field: what a screen-space method with an infinitely thick depth buffer
        could see) for layer 0, for a deeper layer ``target="mesh"`` on that layer; and

        - HBAO: ``weighting="uniform"`` (its ``sin(theta_H) - sin(theta_T)`` integrates the
          solid angle, not Lambert's cosine), ``falloff="quadratic"`` when ``attenuation`` is
          on (the lecture's ``W(r) = 1 - r^2``) and ``"none"`` otherwise;
        - GTAO (either variant): ``weighting="cosine"`` (its inner integral is Lambert's
          cosine-weighted one), ``falloff="none"`` (a horizon within ``R`` blocks fully);
        - HBAO+'s N.V estimator: ``weighting="cosine"`` (each sample is weighted by ``N.V /
          |V|``, the cosine of its direction) and ``falloff="quadratic"`` (its
          ``1 - |V|^2 / R^2``).

    Notes
    -----
    This is the estimand of the *integral* a method's formula samples, not the method's limit:
    HBAO ignores samples beyond ``R`` and reads one depth per sample, so with unlimited
    directions and steps it converges to :func:`ssao_ref.hbao_limit`, which stays away from the
    height-field reference (the horizon model: 0.010-0.209 RMSE on the built-in scenes at
    160x120, ``docs/study``) because the closed height field is solid behind every silhouette.
    GTAO has the same horizon model. The N.V estimator is not an integral over directions at
    all (a sum over a screen-space disc, mapped by ``clamp(1 - 2 AO)`` and a power): its
    reference is the nearest estimand, the one whose integrand its terms resemble, and its
    error against it includes what its map and disc measure change. An ``angle_bias_deg``, an
    N.V bias, a ``max_radius_px`` clamp and XeGTAO's deviations (its radius multiplier,
    falloff and final power) have no reference counterpart and are not reflected here. For
    XeGTAO ``R`` is still the radius that matches: its horizon fades linearly from full weight
    at ``(1 - 0.615) R_eff`` to none at ``R_eff = 1.457 R``, so the fade's middle lies at
    ``1.457 (1 - 0.615 / 2) R = 1.009 R``.

    Examples
    --------
    >>> from ssao_ref import GTAOParams, HBAOParams
    >>> p = matching_reference(HBAOParams(radius=0.3, attenuation=True), samples=512)
    >>> p.weighting, p.radius, p.falloff, p.target, p.samples
    ('uniform', 0.3, 'quadratic', 'heightfield', 512)
    >>> g = matching_reference(GTAOParams(radius=0.3), target="mesh")
    >>> g.weighting, g.radius, g.falloff, g.target
    ('cosine', 0.3, 'none', 'mesh')
    """
    from ..methods.gtao import GTAOParams
    from ..methods.hbao import HBAOParams
    from ..methods.hbao_plus import HBAOPlusParams
    from ..pipeline.graph import make_params
    from ..reference.estimator import ReferenceParams

    if isinstance(hbao_params, GTAOParams):
        kp, weighting, falloff = hbao_params, "cosine", "none"
    elif isinstance(hbao_params, HBAOPlusParams):
        kp, weighting, falloff = hbao_params, "cosine", "quadratic"
    else:
        kp = make_params(HBAOParams, hbao_params, "hbao_params")
        weighting, falloff = "uniform", ("quadratic" if kp.attenuation else "none")
    base = dict(
        weighting=weighting,
        radius=float(kp.radius),
        falloff=falloff,
        target="heightfield" if kp.layer == 0 else "mesh",
        layer=kp.layer,
    )
    p = make_params(ReferenceParams, base, "matching_reference")
    if overrides:
        p = make_params(ReferenceParams, {**{f.name: getattr(p, f.name) for f in fields(p)}, **overrides},
                        "matching_reference")
    return p


# ------------------------------------------------------------------------------ the compare stage
def _render_inputs(values, layer):
    """What :func:`compare_result` and :func:`compare_bent_result` take from a render's values:
    the mapping, the G-buffer, the reference, its layer (checked), the view's camera and the
    crop of an image on the G-buffer's frame to the view."""
    if not isinstance(values, Mapping):
        values = getattr(values, "values", values)  # a Result
    if not isinstance(values, Mapping):
        raise ValueError(f"values must be a Result or a mapping of stage outputs, got {type(values).__name__}")
    for need, attr in (("gbuffer", "gbuffer"), ("reference", "reference")):
        if not hasattr(values.get(need), attr):
            raise ValueError(f"compare needs the {need!r} stage's output; the values hold: {', '.join(sorted(values))}")
    gbuffer = values["gbuffer"].gbuffer
    ref = values["reference"].reference
    if layer is None:
        layer = getattr(values["reference"], "layer", 0)
    layer = check_int(layer, "reference layer", minimum=0, maximum=gbuffer.layers - 1)
    g = gbuffer.camera.guard_band
    vh, vw = gbuffer.shape[0] - 2 * g, gbuffer.shape[1] - 2 * g

    def crop(a):
        # an image on the G-buffer's frame, or on the central part an effect asked for
        # (GBufferOut.for_band), to the view
        a = np.asarray(a)
        d = (a.shape[0] - vh) // 2
        if 0 < d <= g and a.shape[:2] == (vh + 2 * d, vw + 2 * d):
            return a[d:d + vh, d:d + vw]
        return a

    return values, gbuffer, ref, layer, gbuffer.camera.without_guard_band(), crop


def compare_result(values, *, layer: int | None = None) -> dict[str, Comparison]:
    """Compare every occlusion output of a render with its reference (the ``compare`` stage).

    Parameters
    ----------
    values : Result or mapping of str to typed stage output
        :class:`ssao_ref.Result` (its ``values``), or the mapping itself: stage name ->
        the stage's typed output (:mod:`ssao_ref.pipeline.stages`). It must hold ``"gbuffer"`` (a
        ``.gbuffer``) and ``"reference"`` (a ``.reference``, :class:`~ssao_ref.ReferenceAO`).
        Every other value with an ``occlusion`` array is a candidate: on the G-buffer's frame
        (guard band included, cropped here) or on the view's; a value that says which
        ``layer`` it is of is compared only when that is the reference's layer.
    layer : int, optional
        The G-buffer layer the reference was traced on. Default: the ``layer`` of the
        reference stage's output (:class:`ssao_ref.pipeline.stages.ReferenceOut` records it), else 0.

    Returns
    -------
    dict of str to Comparison
        Stage name -> :func:`compare` of its occlusion (``candidate_is="occlusion"``) with the
        reference's occlusion and standard error, on the scene camera's view, with the
        G-buffer's depth, normals and camera for the bands. Sorted by stage name.

    Examples
    --------
    >>> import ssao_ref
    >>> scene = ssao_ref.builtin_scene("corner").with_size(24, 18)
    >>> r = ssao_ref.render(scene, effects={"hbao": {"radius": 0.3},
    ...                     "reference": {"samples": 16, "radius": 0.3}})
    >>> sorted(compare_result(r))
    ['hbao']
    """
    values, gbuffer, ref, layer, view_cam, crop = _render_inputs(values, layer)
    rows, cols = gbuffer.camera.inner

    ref_occ, ref_se = crop(ref.occlusion), crop(ref.stderr)
    depth = gbuffer.depth[layer][rows, cols]
    normal = gbuffer.normal[layer][rows, cols]
    out = {}
    for name in sorted(values):
        if name in ("gbuffer", "reference"):
            continue
        occ = getattr(values[name], "occlusion", None)
        if occ is None:
            continue
        if getattr(values[name], "layer", layer) != layer:
            continue
        occ = crop(occ)
        out[name] = compare(occ, ref_occ, reference_stderr=ref_se, depth=depth, normal=normal,
                            candidate_is="occlusion", camera=view_cam)
    return out


# ------------------------------------------------------------------------------ bent normals
#: A non-zero vector counts as unit when its length is within this of 1 (it is normalised
#: before the angle is taken). A bent normal stored in an 8-bit UNORM texture
#: (``0.5 v + 0.5`` rounded to 1/255) has each component off by up to 1/255, its length by up to
#: ``sqrt(3) / 255 = 0.0068``; half floats are off by ``2**-11`` per component. A vector
#: farther from unit length was not normalised (or is not a direction).
UNIT_TOLERANCE = 1e-2


@dataclass(frozen=True)
class BentFigures:
    """Angular error figures of candidate bent normals against the reference's.

    Parameters
    ----------
    pixels : int
        Pixels compared (0 gives NaN figures).
    median_deg, mean_deg, p95_deg, max_deg : float
        Median, mean, 95th percentile (linear interpolation) and largest angle between the
        candidate's and the reference's direction, in degrees.
    rms_deg : float
        Root-mean-square angle, degrees.
    beyond_3se : float or None
        Fraction of the pixels whose angle exceeds 3 reference standard errors
        (``angle > 3 stderr_deg``); ``None`` without ``stderr_deg``. For a candidate equal to
        the true bent normal it is about 0.3 % with the reference's error bars (an 8-replicate
        root-mean-square angle: ``P(F(2, 14) > 9) = (1 + 18/14)^-7``).
    """

    pixels: int
    median_deg: float
    mean_deg: float
    p95_deg: float
    max_deg: float
    rms_deg: float
    beyond_3se: float | None

    def to_dict(self) -> dict[str, Any]:
        """The figures as JSON-ready values (NaN -> None)."""
        return {f.name: json_number(getattr(self, f.name)) for f in fields(BentFigures)}


@dataclass(frozen=True)
class BentComparison(BentFigures):
    """What :func:`compare_bent_normals` returns: the figures over all compared pixels, per
    band, and the angle image.

    Parameters
    ----------
    pixels, median_deg, mean_deg, p95_deg, max_deg, rms_deg, beyond_3se
        The figures over all compared pixels, as in :class:`BentFigures`.
    bands : dict of str to BentFigures
        The figures over each band of :data:`BANDS` (a partition of the compared pixels).
    angle_deg : (H, W) float64
        The angle per pixel in degrees, NaN where not compared.
    reference_zero : int
        Covered pixels where the reference is the zero vector (no bent normal: empty, or no
        ray got through), left out.
    candidate_zero : int
        Covered pixels with a reference direction where the candidate is the zero vector,
        left out (with a :class:`CandidateWarning`).
    convention : str
        One of :data:`BENT_CONVENTIONS`: ``"given"`` unless the candidate with an axis
        negated or its image flipped fits the reference clearly better (RMS angle below
        :data:`FLIP_RATIO` of the as-given one and below :data:`BENT_FIT_DEG`; with a
        :class:`CandidateWarning`). The figures are always of the candidate as given.
    convention_rms_ratio : dict of str to float
        Every other convention: its RMS angle over the as-given RMS angle, over the compared
        pixels (for a flip of the image: those whose mirror pixel is compared too); NaN
        where undefined.
    """

    bands: dict[str, BentFigures] = field(default_factory=dict)
    angle_deg: np.ndarray | None = field(default=None, repr=False, compare=False)
    reference_zero: int = 0
    candidate_zero: int = 0
    convention: str = "given"
    convention_rms_ratio: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the overall figures, ``bands`` (name -> figures), ``reference_zero``,
        ``candidate_zero``, ``convention`` and ``convention_rms_ratio`` (not the angle
        image)."""
        d = BentFigures.to_dict(self)
        d["bands"] = {name: b.to_dict() for name, b in self.bands.items()}
        d["reference_zero"] = self.reference_zero
        d["candidate_zero"] = self.candidate_zero
        d["convention"] = self.convention
        d["convention_rms_ratio"] = {k: json_number(v) for k, v in self.convention_rms_ratio.items()}
        return d

    def table(self) -> str:
        """A short text table in degrees: one row for all compared pixels and one per band."""
        cols = (("median", 9), ("mean", 9), ("p95", 9), ("max", 9), ("rms", 9), (">3se", 8))
        rows = [f"{'degrees':<10}{'count':>8}" + "".join(f"{c:>{w}}" for c, w in cols)]
        for name, fig in [("all", self), *self.bands.items()]:
            if fig.pixels == 0:
                rows.append(f"{name:<10}{0:>8d}" + "".join(f"{'-':>{w}}" for _, w in cols))
                continue
            b3 = "-" if fig.beyond_3se is None else f"{fig.beyond_3se:.2%}"
            rows.append(
                f"{name:<10}{fig.pixels:>8d}{fig.median_deg:>9.3g}{fig.mean_deg:>9.3g}"
                f"{fig.p95_deg:>9.3g}{fig.max_deg:>9.3g}{fig.rms_deg:>9.3g}{b3:>8}"
            )
        return "\n".join(rows)


def _bent_figures(angle: np.ndarray, beyond: np.ndarray | None) -> BentFigures:
    n = int(angle.size)
    if n == 0:
        nan = float("nan")
        return BentFigures(0, nan, nan, nan, nan, nan, None if beyond is None else nan)
    return BentFigures(
        pixels=n,
        median_deg=float(np.median(angle)),
        mean_deg=float(np.mean(angle)),
        p95_deg=float(np.percentile(angle, 95)),
        max_deg=float(np.max(angle)),
        rms_deg=math.sqrt(float(np.mean(angle * angle))),
        beyond_3se=None if beyond is None else float(np.mean(beyond)),
    )


def vector_field(value, name: str, shape=None) -> np.ndarray:
    """An ``(H, W, 3)`` image of vectors as float64, refused with ``name`` in the message when
    it is of another shape (or not ``shape``, the reference's).

    Parameters
    ----------
    value : array_like
        The vectors.
    name : str
        What they are, for the message.
    shape : tuple, optional
        The shape they must have.

    Returns
    -------
    (H, W, 3) float64 array
        The vectors.
    """
    a = as_image(value, name)
    if a.ndim != 3 or a.shape[-1] != 3:
        raise ValueError(f"{name} must be an (H, W, 3) array of vectors, got shape {a.shape}")
    if shape is not None and a.shape != shape:
        raise ValueError(f"{name} has shape {a.shape}, the reference {shape}")
    return a.astype(np.float64)


def _encoded_hint(v: np.ndarray) -> str:
    """A hint when vectors look stored as a texture's ``0.5 v + 0.5``: every component in
    ``[0, 1]`` and ``2 v - 1`` of unit length (within twice :data:`UNIT_TOLERANCE`: 8-bit
    storage is off by up to ``2 sqrt(3) / 255 = 0.014`` once decoded)."""
    if not v.size or v.min() < 0.0 or v.max() > 1.0:
        return ""
    decoded = np.sqrt(np.einsum("...k,...k->...", 2.0 * v - 1.0, 2.0 * v - 1.0))
    if not np.all(np.abs(decoded - 1.0) <= 2.0 * UNIT_TOLERANCE):
        return ""
    return ("; every component lies in [0, 1] and 2 v - 1 has unit length: the vectors look "
            "encoded as a texture's 0.5 v + 0.5, decode them as 2 v - 1")


def unit_field(v: np.ndarray, covered: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Bent-normal-like vectors checked and normalised: on ``covered`` each must be finite and
    zero ("none") or unit within :data:`UNIT_TOLERANCE` (a texture's ``0.5 v + 0.5`` encoding
    is named in the error).

    Parameters
    ----------
    v : (H, W, 3) float array
        The vectors.
    covered : (H, W) bool array
        The pixels checked.
    name : str
        What they are, for the message.

    Returns
    -------
    unit : (H, W, 3) float array
        ``v / |v|`` (NaN where ``v`` is zero).
    zero : (H, W) bool array
        The covered pixels whose vector is zero.
    """
    bad = covered & ~np.isfinite(v).all(axis=-1)
    if bad.any():
        count, first = count_and_first(bad)
        raise ValueError(f"{name} has {count} non-finite vector(s) on covered pixels; the first "
                         f"is {v[first].tolist()} at {pixel_text(first)}")
    length = np.sqrt(np.einsum("...k,...k->...", v, v))
    zero = covered & (length == 0.0)
    off = covered & ~zero & ~(np.abs(length - 1.0) <= UNIT_TOLERANCE)
    if off.any():
        count, first = count_and_first(off)
        raise ValueError(
            f"{name} has {count} vector(s) that are neither unit (within {UNIT_TOLERANCE}) nor "
            f"zero on covered pixels; the first has length {float(length[first]):.6g} at "
            f"{pixel_text(first)}{_encoded_hint(v[covered & ~zero])}")
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = v / length[..., None]
    return unit, zero


def compare_bent_normals(
    candidate,
    reference,
    *,
    stderr_deg=None,
    covered=None,
    depth=None,
    normal=None,
    camera=None,
    position=None,
) -> BentComparison:
    """Angular error of candidate bent normals against the reference's, in degrees, in bands.

    Parameters
    ----------
    candidate : (H, W, 3) float array
        The implementation's bent normals, unit vectors in the reference's space (eye space
        for :func:`ssao_ref.reference_ao`); the zero vector where it has none.
    reference : (H, W, 3) float array
        The reference bent normals (``reference_ao(..., bent_normal=True).bent_normal``); the
        zero vector where it has none (an empty pixel, or one no ray got out of).
    stderr_deg : (H, W) float array, optional
        The reference's standard error in degrees (``bent_normal_stderr_deg``), ``>= 0``;
        gives ``beyond_3se``.
    covered : (H, W) bool array, optional
        The pixels to compare (default: all, or those of finite ``depth``).
    depth : (H, W) or (L, H, W) float array, optional
        Positive linear depth (layer 0 of a stack), ``inf`` where empty: empty pixels are left
        out and the halo band is found from it.
    normal : (H, W, 3) or (L, H, W, 3) float array, optional
        Unit eye-space normals: the grazing band.
    camera : Camera, optional
        The per-pixel view vectors of the grazing test.
    position : (H, W, 3) or (L, H, W, 3) float array, optional
        Eye-space positions (the view vector is ``-position``) when ``camera`` is not given.

    Returns
    -------
    BentComparison
        ``median_deg``, ``mean_deg``, ``p95_deg``, ``max_deg``, ``rms_deg``, ``beyond_3se``
        over the compared pixels, the same per band (:data:`BANDS`, as in :func:`compare`),
        the per-pixel ``angle_deg``, and the counts of zero vectors left out.

    Raises
    ------
    ValueError
        For arrays that are not ``(H, W, 3)`` or differ from the reference's shape, NaN or
        inf vectors on covered pixels, vectors that are neither zero nor unit within
        :data:`UNIT_TOLERANCE`, and a negative or non-finite ``stderr_deg`` on a compared pixel.

    Warns
    -----
    CandidateWarning
        When the candidate is the zero vector on covered pixels where the reference has a
        direction (those pixels are left out and counted in ``candidate_zero``), and when it
        fits the reference clearly better in another convention (:data:`BENT_CONVENTIONS`:
        an axis negated, as another view space has it, or the image flipped), naming the fix
        (``convention``).

    Notes
    -----
    Zero vectors mean "no bent normal": a pixel is compared when it is covered and both
    vectors are non-zero. Both are normalised, and the angle is
    ``atan2(|a x b|, a . b)`` (accurate at small angles, where ``acos`` loses half the digits).

    Examples
    --------
    >>> import numpy as np
    >>> ref = np.zeros((16, 16, 3)); ref[..., 2] = 1.0
    >>> t = np.radians(10.0)                       # the field turned 10 degrees about x
    >>> cand = np.zeros_like(ref); cand[..., 1], cand[..., 2] = np.sin(t), np.cos(t)
    >>> c = compare_bent_normals(cand, ref)
    >>> round(c.median_deg, 9), round(c.max_deg, 9), c.pixels
    (10.0, 10.0, 256)
    """
    ref = vector_field(reference, "reference")
    shape = ref.shape[:2]
    cand = vector_field(candidate, "candidate", ref.shape)
    cov = np.ones(shape, bool)
    if covered is not None:
        c = np.asarray(covered)
        if c.dtype != bool or c.shape != shape:
            raise ValueError(f"covered must be an {shape} bool array, got {c.dtype} {c.shape}")
        cov &= c
    d = None
    if depth is not None:
        d = _depth_image(depth, shape)
        cov &= np.isfinite(d)
    n = None if normal is None else _layer0(normal, "normal", shape, vector=True)
    view = None
    if camera is not None:
        _check_camera(camera)
        if tuple(camera.shape) != shape:
            raise ValueError(f"camera is {camera.width}x{camera.height}, the reference "
                             f"{shape[1]}x{shape[0]}")
        view = -camera.pixel_directions_eye(np.float64, writeable=False)
    elif position is not None:
        view = -_layer0(position, "position", shape, vector=True).astype(np.float64)
    ref_u, ref_zero = unit_field(ref, cov, "reference")
    cand_u, cand_zero = unit_field(cand, cov, "candidate")
    compared = cov & ~ref_zero & ~cand_zero
    cand_only_zero = cand_zero & ~ref_zero
    if cand_only_zero.any():
        count, first = count_and_first(cand_only_zero)
        warnings.warn(
            f"candidate bent normals are zero on {count} covered pixel(s) where the reference "
            f"has a direction (first at {pixel_text(first)}); they are left out "
            "(candidate_zero)", CandidateWarning, stacklevel=2)
    se = None
    if stderr_deg is not None:
        se = as_image(stderr_deg, "stderr_deg").astype(np.float64)
        if se.shape != shape:
            raise ValueError(f"stderr_deg has shape {se.shape}, the reference {shape}")
        bad = compared & ~(np.isfinite(se) & (se >= 0))
        if bad.any():
            count, first = count_and_first(bad)
            raise ValueError(f"stderr_deg must be finite and >= 0; {count} value(s) are not, the "
                             f"first is {se[first]!r} at {pixel_text(first)}")
    angle = np.full(shape, np.nan)
    angle[compared] = angles_deg(ref_u[compared], cand_u[compared])
    convention, ratios = bent_convention(cand_u, ref_u, compared, angle)
    beyond = None if se is None else np.where(compared, angle > 3.0 * se, False)
    masks = band_masks(compared, depth=d, normal=n, view=view)

    def figs(mask):
        return _bent_figures(angle[mask], None if beyond is None else beyond[mask])

    overall = figs(compared)
    return BentComparison(
        **{f.name: getattr(overall, f.name) for f in fields(BentFigures)},
        bands={name: figs(m) for name, m in masks.items()},
        angle_deg=angle,
        reference_zero=int(np.count_nonzero(cov & ref_zero)),
        candidate_zero=int(np.count_nonzero(cand_only_zero)),
        convention=convention,
        convention_rms_ratio=ratios,
    )


def angles_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles in degrees between the unit vectors of ``a`` and ``b``, ``(..., 3)`` each.

    Taken as ``atan2(norm(a x b), a . b)``: accurate near 0 and 180 degrees, where ``acos``
    loses half the digits.

    Parameters
    ----------
    a, b : (..., 3) float arrays
        Unit vectors.

    Returns
    -------
    (...) float array
        The angles, in [0, 180].
    """
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1),
                                 np.einsum("...k,...k->...", a, b)))


def _rms(x: np.ndarray) -> float:
    return math.sqrt(float(np.mean(x * x))) if x.size else math.nan


def bent_convention(cand_u, ref_u, compared, angle, *, stacklevel: int = 3) -> tuple[str, dict[str, float]]:
    """The candidate bent normals' convention (:data:`BENT_CONVENTIONS`) and every other
    convention's RMS angle over the as-given one; a one-line :class:`CandidateWarning` when
    one fits clearly better (:data:`FLIP_RATIO` and :data:`BENT_FIT_DEG`), naming the fix.

    Parameters
    ----------
    cand_u, ref_u : (H, W, 3) float arrays
        The candidate's and the reference's unit vectors (:func:`unit_field`).
    compared : (H, W) bool array
        The pixels judged.
    angle : (H, W) float array
        The as-given angles (degrees) on ``compared``.
    stacklevel : int
        The warning's stack level.

    Returns
    -------
    convention : str
        ``"given"``, or the convention that fits clearly better.
    ratios : dict of str to float
        Each other convention's RMS angle over the as-given one (NaN where undefined).
    """
    ratios: dict[str, float] = {}
    rms: dict[str, tuple[float, float]] = {}
    given = _rms(angle[compared])
    a = ref_u[compared]
    for name, signs in _BENT_SIGNS.items():
        other = _rms(angles_deg(a, cand_u[compared] * np.array(signs)))
        rms[name] = (other, given)
        ratios[name] = other / given if given > 0 else math.nan
    for name, flip in (("flipud", np.flipud), ("fliplr", np.fliplr)):
        both = compared & flip(compared)
        if not both.any():
            ratios[name] = math.nan
            continue
        as_given = _rms(angle[both])
        other = _rms(angles_deg(ref_u[both], flip(cand_u)[both]))
        rms[name] = (other, as_given)
        ratios[name] = other / as_given if as_given > 0 else math.nan
    fits = [n for n in BENT_CONVENTIONS[1:]  # NaN compares False
            if ratios[n] < FLIP_RATIO and rms[n][0] < BENT_FIT_DEG]
    if not fits:
        return "given", ratios
    best = min(fits, key=ratios.__getitem__)
    other, as_given = rms[best]
    how, fix = _BENT_FIXES[best]
    warnings.warn(
        f"candidate bent normals fit the reference clearly better {how} (RMS angle "
        f"{other:.3g} deg, {as_given:.3g} deg as given): {fix}", CandidateWarning,
        stacklevel=stacklevel)
    return best, ratios


def normals_check(normals, derived, covered, *, eye_from_world=None, reliable=None,
                  what: str = "normals", stacklevel: int = 2) -> tuple[str, dict[str, float]]:
    """Whether given normals are the eye-space normals of a depth buffer, and if not, which slip
    makes them so.

    Each convention of :data:`NORMAL_CONVENTIONS` is applied to the given vectors, which are
    then normalised and turned to face the camera as :func:`ssao_ref.gbuffer_from_depth`'s
    are; its median angle to the depth's own normals ``derived`` is taken over the covered
    pixels. Correct normals differ from them only at creases and silhouettes (median near 0).
    When the as-given median exceeds :data:`NORMAL_OFF_DEG`, a one-line
    :class:`NormalsWarning` says so and names the convention that fits, if one has a median
    below :data:`FLIP_RATIO` of it and below :data:`NORMAL_OFF_DEG`.

    Parameters
    ----------
    normals : (H, W, 3) float array
        The given normals (finite and non-zero on ``covered``).
    derived : (H, W, 3) float array
        The depth buffer's unit normals, facing the camera (a G-buffer's ``normal[0]``).
    covered : (H, W) bool array
        The covered pixels.
    eye_from_world : (4, 4) array, optional
        The camera's pose, for the ``"world"`` convention (skipped without it).
    reliable : (H, W) bool array, optional
        The pixels whose ``derived`` normals are accurate enough to judge by (their storage
        error bound, :func:`ssao_ref.raster.depth.normal_error_bound_deg`, below
        :data:`NORMAL_BOUND_DEG`); None: every covered pixel. With fewer than
        :data:`NORMAL_MIN_PIXELS` of them (a D16 or half-float buffer at 640x480) nothing is
        judged: ``("given", {})``.
    what : str
        What the normals are, for the warning (a file name).
    stacklevel : int
        The warning's stack level.

    Returns
    -------
    convention : str
        ``"given"``, or the convention that fits.
    medians : dict of str to float
        Each convention's median angle in degrees (NaN where it cannot be applied).
    """
    n = np.asarray(normals, dtype=np.float64)
    d = np.asarray(derived, dtype=np.float64)
    covered = np.asarray(covered, bool)
    flat = covered & np.isfinite(d).all(axis=-1)
    if reliable is not None:
        flat &= np.asarray(reliable, bool)
    medians: dict[str, float] = {}
    if flat.sum() < NORMAL_MIN_PIXELS:
        return "given", medians
    at_flat = n[flat], d[flat]  # (the same pixels for every convention but the flip)
    for name in NORMAL_CONVENTIONS:
        if name == "world" and eye_from_world is None:
            medians[name] = math.nan
            continue
        if name == "flipud":
            ok = flat & np.flipud(flat)
            v, ref = np.flipud(n)[ok], d[ok]
        else:
            v, ref = at_flat
        if name == "encoded":
            v = 2.0 * v - 1.0
        elif name in _BENT_SIGNS:
            v = v * np.array(_BENT_SIGNS[name])
        elif name == "world":
            v = v @ np.asarray(eye_from_world, dtype=np.float64)[:3, :3].T
        length = np.linalg.norm(v, axis=-1)
        good = np.isfinite(length) & (length > 0)
        if not good.any():
            medians[name] = math.nan
            continue
        u = v[good] / length[good, None]
        # turned to face the camera as the given normals are: toward the derived ones (which
        # face it), so a back-facing vector counts as its negation
        dot = np.abs(np.einsum("ij,ij->i", u, ref[good]))
        medians[name] = float(np.degrees(np.arccos(np.clip(np.median(dot), 0.0, 1.0))))
    given = medians["given"]
    if not given > NORMAL_OFF_DEG:
        return "given", medians
    fits = [c for c in NORMAL_CONVENTIONS[1:]
            if medians[c] < FLIP_RATIO * given and medians[c] < NORMAL_OFF_DEG]
    if not fits:
        warnings.warn(
            f"{what}: the given normals differ from the depth buffer's own by a median "
            f"{given:.3g} deg (correct eye-space normals: near 0); are they this depth buffer's "
            "eye-space normals (y up, looking down -z, one per pixel, row 0 at the top)?",
            NormalsWarning, stacklevel=stacklevel)
        return "given", medians
    best = min(fits, key=medians.__getitem__)
    fix = {
        "encoded": ("as 2 v - 1", "they are stored as a texture's 0.5 n + 0.5: decode them "
                    "with 2 v - 1"),
        "world": ("turned to eye space", "they are world-space normals: turn them to eye space "
                  "(eye_from_world's rotation)"),
    }.get(best) or _BENT_FIXES[best]
    how, text = fix
    warnings.warn(
        f"{what}: the given normals differ from the depth buffer's own by a median {given:.3g} "
        f"deg, {medians[best]:.3g} deg {how}: {text}", NormalsWarning, stacklevel=stacklevel)
    return best, medians


def compare_bent_result(values, *, layer: int | None = None) -> dict[str, BentComparison]:
    """Compare every bent-normal output of a render with the reference's.

    Parameters
    ----------
    values : Result or mapping of str to typed stage output
        As in :func:`compare_result`: it must hold ``"gbuffer"`` and ``"reference"``, the
        reference traced with ``bent_normal=True`` (``[effects.reference] bent_normal =
        true``). Every other value with a ``bent_normal`` array (H, W, 3) is a candidate, on the
        G-buffer's frame (cropped here) or on the view's.
    layer : int, optional
        The reference's G-buffer layer (default: the reference stage's ``layer``, else 0).

    Returns
    -------
    dict of str to BentComparison
        Stage name -> :func:`compare_bent_normals` of its bent normals with the reference's
        and their error bars, with the G-buffer's depth, normals and camera for the bands.
        Sorted by stage name; empty when no stage gives bent normals.

    Raises
    ------
    ValueError
        Without the ``gbuffer`` or ``reference`` output, or when a candidate has bent normals
        but the reference was traced without them.

    Examples
    --------
    >>> import types
    >>> import ssao_ref
    >>> scene = ssao_ref.builtin_scene("corner").with_size(24, 18)
    >>> r = ssao_ref.render(scene, effects={"reference": {"samples": 16, "bent_normal": True}})
    >>> mine = types.SimpleNamespace(bent_normal=r.values["reference"].reference.bent_normal)
    >>> c = compare_bent_result({**r.values, "mine": mine})["mine"]
    >>> c.max_deg, c.beyond_3se
    (0.0, 0.0)
    """
    values, gbuffer, ref, layer, view_cam, crop = _render_inputs(values, layer)
    rows, cols = gbuffer.camera.inner

    candidates = {name: getattr(v, "bent_normal", None) for name, v in values.items()
                  if name not in ("gbuffer", "reference")}
    candidates = {k: v for k, v in candidates.items() if v is not None
                  and getattr(values[k], "layer", layer) == layer}
    if not candidates:
        return {}
    if ref.bent_normal is None:
        raise ValueError(f"{', '.join(sorted(candidates))} give bent normals but the reference "
                         "was traced without them: set bent_normal = true in [effects.reference]")
    ref_b, ref_se = crop(ref.bent_normal), crop(ref.bent_normal_stderr_deg)
    depth = gbuffer.depth[layer][rows, cols]
    normal = gbuffer.normal[layer][rows, cols]
    return {name: compare_bent_normals(crop(candidates[name]), ref_b, stderr_deg=ref_se,
                                       depth=depth, normal=normal, camera=view_cam)
            for name in sorted(candidates)}
