"""The study's figures: each draws what the study holds, and saves as PNG and SVG."""

import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from ssao_ref.study import figures  # noqa: E402
from ssao_ref.study import run as study  # noqa: E402


@pytest.fixture(scope="module")
def res():
    """A tiny study: two scenes (two panels), every family, seconds to run."""
    p = study.quick_plan(
        scenes=("corner", "stairs"), size=(24, 18), grid=((2, 2), (4, 4), (2, 4), (4, 2)),
        bias_deg=(0.0,), blur_levels=((2, 2),), layers=(1,), guard_band_px=4,
        dual_thresholds=(0.0, 1.0), reference_samples=(8, 32), repeats=1, reference_repeats=1,
        base_level=(2, 2),
    )
    return study.run_study(p, progress=False, quiet=True)


def _visible_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and ax.get_label() != "<colorbar>"]


def test_pareto_figure_draws_the_front_of_each_scene(res):
    fig = figures.pareto_figure(res)
    axes = _visible_axes(fig)
    assert [ax.get_title() for ax in axes] == ["corner (24x18)", "stairs (24x18)"]
    for ax, scene in zip(axes, res["scenes"]):
        front = sorted((r for r in res["rows"] if r["scene"] == scene and r["pareto"]),
                       key=lambda r: r["seconds"])
        (line,) = [ln for ln in ax.get_lines() if ln.get_label() == "Pareto front"]
        assert np.allclose(line.get_xdata(), [r["seconds"] for r in front])
        assert np.allclose(line.get_ydata(), [r["rmse"] for r in front])
        assert ax.get_xscale() == "log" and ax.get_yscale() == "log"


def test_convergence_figure_plots_the_diagonal_against_samples(res):
    fig = figures.convergence_figure(res)
    ax = _visible_axes(fig)[0]
    (limit_line,) = [ln for ln in ax.get_lines() if ln.get_label() == "vs its limit (att. on)"]
    assert list(limit_line.get_xdata()) == [4, 16]  # 2x2 and 4x4: the diagonal only
    rows = figures.diagonal_rows([r for r in res["rows"] if r["scene"] == "corner"], True)
    assert np.allclose(limit_line.get_ydata(), [r["parts"]["discretization"]["rmse"] for r in rows])


def test_grid_heatmap_has_one_cell_per_directions_and_steps(res):
    fig = figures.grid_heatmap_figure(res)
    ax = _visible_axes(fig)[0]
    img = ax.get_images()[0].get_array()
    assert img.shape == (2, 2)
    r = next(r for r in res["rows"] if r["scene"] == "corner" and r["label"] == "2x4 att on bias 0")
    assert img[0, 1] == pytest.approx(r["rmse"])  # row: directions 2, column: steps 4


def test_error_maps_need_arrays(res):
    fig = figures.error_maps_figure(res)
    assert len(fig.axes) >= 12  # 2 scenes x 6 panels (+ colour bars)
    with pytest.raises(ValueError, match="per-pixel arrays"):
        figures.error_maps_figure(res, arrays={})


def test_write_figures_png_and_svg(res, tmp_path):
    paths = figures.write_figures(res, tmp_path)
    assert sorted(p.name for p in paths) == sorted(
        f"{stem}.{ext}" for stem in figures.FIGURES for ext in ("png", "svg"))
    for p in paths:
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        else:
            assert ET.fromstring(p.read_text()).tag.endswith("svg")
    assert not list(tmp_path.glob(".*.tmp"))
