"""The notebooks: each answers one question, runs small in a real kernel, and says what is true.

- Without running them: every notebook asks its question in its title, has the size switch
  ``SSAO_REF_NOTEBOOK_SIZE=small``, states its checks as ``assert`` cells, and is stored
  *executed at the full size* (so that readers of the repository see the pictures): every code
  cell ran, in order, without an error, the first cell's output names the full size, every
  figure cell holds a PNG, and all the stored pictures together stay under
  :data:`MAX_PNG_BYTES`. No stale text about functions that "land" later.
- Running them (``slow``): each notebook runs top to bottom small, in a Jupyter kernel
  (nbclient), and afterwards a probe cell in the same kernel reads the numbers the notebook's
  prose claims, which are checked here against the ranges the prose states.

To refresh the stored outputs after a change, execute them at the full size (without
``SSAO_REF_NOTEBOOK_SIZE``) in place, with nbclient::

    .venv/bin/python -c "import sys, nbformat, nbclient; [nbformat.write(nbclient.NotebookClient(
        nbformat.read(p, as_version=4), timeout=1200).execute(), p) for p in sys.argv[1:]]" \
        notebooks/*.ipynb
"""

import base64
import json
import re
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))

#: Per-cell timeout of the kernel, in seconds: the slowest cell small (the study of
#: 02_accuracy_vs_time at 80x60) takes ~15 s on the 2-core development machine when idle.
CELL_TIMEOUT = 600

#: The stored pictures of all notebooks together, bytes: GitHub renders a notebook up to a few
#: MB, and the repository should not grow by more per refresh.
MAX_PNG_BYTES = 4_000_000

#: The full size the notebooks are stored at (the first code cell prints it), and the small
#: sizes that must not appear there instead.
FULL_SIZE = "320x240"
SMALL_SIZES = ("160x120", "80x60")

#: Each notebook's question, as its title asks it.
QUESTIONS = {
    "00_tour.ipynb": "What does each effect do to this scene?",
    "01_gbuffer.ipynb": "What does a screen-space method see of the scene?",
    "02_accuracy_vs_time.ipynb": "What does accuracy cost?",
    "03_check_your_shader.ipynb": "Is my shader right?",
    "04_explain_a_pixel.ipynb": "Why does this pixel differ?",
}

#: Phrases that have no place in a notebook: promises of later work, and how the work was done.
STALE = ("when it lands", "replaces it", "session", "issue ", "helper engineer", "TODO")


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def _read(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    return nb


def _png_bytes(nb) -> int:
    return sum(len(base64.b64decode(o["data"]["image/png"]))
               for c in _code_cells(nb) for o in c.outputs
               if "data" in o and "image/png" in o["data"])


def _text(outputs) -> str:
    parts = []
    for o in outputs:
        if o.output_type == "stream":
            parts.append(o.text)
        elif "data" in o and "text/plain" in o["data"]:
            parts.append(o["data"]["text/plain"])
    return "".join(parts)


def test_there_is_one_notebook_per_question():
    assert {p.name for p in NOTEBOOKS} == set(QUESTIONS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_asks_its_question_and_has_the_size_switch(path):
    nb = _read(path)
    first = nb.cells[0]
    assert first.cell_type == "markdown"
    assert first.source.splitlines()[0] == f"# {QUESTIONS[path.name]}"
    code = "\n".join(c.source for c in _code_cells(nb))
    assert 'os.environ.get("SSAO_REF_NOTEBOOK_SIZE") == "small"' in code
    assert "assert " in code
    assert "import ssao_ref" in code or "from ssao_ref" in code
    text = "\n".join(c.source for c in nb.cells)
    for phrase in STALE:
        assert phrase not in text, f"{path.name}: {phrase!r}"
    assert not re.search(r"\._[a-z]\w*\(", code), f"{path.name} calls a private name"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_executed_at_full_size(path):
    nb = _read(path)
    cells = _code_cells(nb)
    counts = [c.execution_count for c in cells]
    assert counts == list(range(1, len(cells) + 1)), f"{path.name}: run top to bottom once"
    errors = [o for c in cells for o in c.outputs if o.output_type == "error"]
    assert not errors, f"{path.name}: {errors[0].ename}: {errors[0].evalue}"
    stderr = [o.text for c in cells for o in c.outputs
              if o.output_type == "stream" and o.name == "stderr"]
    assert not stderr, f"{path.name} stored warnings: {stderr[0][:200]}"
    head = _text(cells[0].outputs)
    assert FULL_SIZE in head and not any(s in head for s in SMALL_SIZES), head[:200]
    for i, c in enumerate(cells):
        if re.search(r"^show\(", c.source, re.M):
            assert any("data" in o and "image/png" in o["data"] for o in c.outputs), \
                f"{path.name} code cell {i} shows no picture"


def test_the_stored_pictures_stay_small():
    total = sum(_png_bytes(_read(p)) for p in NOTEBOOKS)
    assert 0 < total < MAX_PNG_BYTES, total


# ------------------------------------------------------------------ running them small
#: Per notebook: an expression evaluated in the kernel after the last cell, giving the numbers
#: its prose states, and the checks of those numbers (the prose's claim in a comment).
PROBES = {
    "00_tour.ipynb": (
        "dict(hbao=rmse(occ, ref.occlusion), biased=rmse(biased, ref.occlusion),"
        " multi=rmse(multi, ref.occlusion), grain_hbao=grain(occ), grain_blur=grain(blurred),"
        " recomputed=float(dual.fraction_recomputed), kept_diff=float(np.abs(dual.occlusion"
        " - occ)[kept].mean()), unattenuated_min=float((unattenuated - occ).min()),"
        " plus_bias=float(np.mean((plus - own['hbao_plus'])[covered])))"
    ),
    "01_gbuffer.ipynb": (
        "dict(layers=int(gb.layers), most=int(complexity.max()),"
        " median_angle=float(np.nanmedian(angle)), missing_mean=float(np.nanmean(missing)),"
        " depth_ok=bool(np.all(depth_err <= from_gpu.depth_error[0][covered])))"
    ),
    "02_accuracy_vs_time.ipynb": (
        "dict(disc=[r['parts']['discretization']['rmse'] for r in diag],"
        " horizon=base['parts']['horizon_model']['rmse'],"
        " front=[(r['seconds'], r['rmse']) for r in front])"
    ),
    "03_check_your_shader.ipynb": (
        "dict(ok=bool(verdict.consistent), wrong=bool(verdict_wrong.consistent),"
        " wrong_groups={k: bool(g.consistent) for k, g in verdict_wrong.groups().items()},"
        " derived_halo=bool(verdict_derived.bands['halo'].consistent),"
        " shader_mesh=vs_mesh.rmse, shader_limit=vs_limit.rmse, limit_mesh=limit_vs_mesh.rmse,"
        " halo=vs_mesh.bands['halo'].rmse, interior=vs_mesh.bands['interior'].rmse,"
        " claimed=claimed.hbao.value, used=used.hbao.value)"
    ),
    "04_explain_a_pixel.ipynb": (
        "dict(spec=e.hbao.value, fast=e.hbao_fast, missed=float(missed),"
        " gap=float(gap), one=values['HBAO sampling 1 layer'],"
        " three=values['HBAO sampling 3 layers'])"
    ),
}


def _check_00(v):
    # "the error against the reference doubles" with the 30-degree bias
    assert 1.5 < v["biased"] / v["hbao"] < 3.5, v
    # "the error against the reference falls" with three layers
    assert v["multi"] < v["hbao"], v
    # the blur removes the grain of the 4x4 pattern
    assert v["grain_blur"] < 0.5 * v["grain_hbao"], v
    # dual resolution recomputes a minority of pixels; elsewhere "almost the full-resolution one"
    assert 0.0 < v["recomputed"] < 0.5 and v["kept_diff"] < 0.01, v
    # attenuation off only adds occlusion (float32 rounding of the weighted sums)
    assert v["unattenuated_min"] >= -1e-6, v
    # HBAO+ with its N.V bias leaves the shadows lighter than its own reference
    assert v["plus_bias"] < 0, v


def _check_01(v):
    # "all four peeled layers wherever a pillar stands before the wall"
    assert v["most"] == v["layers"] == 4, v
    # derivative normals are exact on the planes (the median pixel is on a plane)
    assert v["median_angle"] < 0.5, v
    # the closed height field adds occlusion behind the silhouettes
    assert v["missing_mean"] > 0.02 and v["depth_ok"], v


def _check_02(v):
    disc = v["disc"]
    # "HBAO's error against its own limit falls towards 0 as directions x steps grow"
    assert all(b < a for a, b in zip(disc, disc[1:])), disc
    # at 8x8 the discretization is smaller than the horizon model (the floor dominates)
    assert disc[2] < v["horizon"], v
    front = v["front"]  # faster to slower, each step down in error
    assert all(b[1] < a[1] and b[0] >= a[0] for a, b in zip(front, front[1:])), front


def _check_03(v):
    # the correct shader passes; the one with half its radius fails "overall and in every band"
    assert v["ok"] and not v["wrong"], v
    assert not any(v["wrong_groups"].values()), v
    # with normals from depth derivatives "the halo band no longer passes"
    assert not v["derived_halo"], v
    # most of the gap to the truth is the method's: the limit is further from the mesh than the
    # shader from the limit; the halo band is the worst
    assert v["limit_mesh"] > v["shader_limit"] and v["halo"] > v["interior"], v
    assert v["used"] < v["claimed"], v


def _check_04(v):
    # the specification and the fast kernel agree to float32 rounding (tests/spec/ bound)
    assert abs(v["spec"] - v["fast"]) < 1e-5, v
    # most blocked rays hit what HBAO cannot read; three layers close half the gap or more
    assert v["missed"] > 0.5 and v["gap"] > 0.1, v
    assert v["three"] - v["one"] > 0.5 * v["gap"], v


CHECKS = {"00_tour.ipynb": _check_00, "01_gbuffer.ipynb": _check_01,
          "02_accuracy_vs_time.ipynb": _check_02, "03_check_your_shader.ipynb": _check_03,
          "04_explain_a_pixel.ipynb": _check_04}


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_small_and_its_claims_hold(path, monkeypatch, tmp_path):
    from nbclient import NotebookClient
    from nbformat.v4 import new_code_cell

    monkeypatch.setenv("MPLBACKEND", "Agg")  # the kernel inherits it: no display needed
    monkeypatch.setenv("SSAO_REF_NOTEBOOK_SIZE", "small")
    nb = _read(path)
    for c in _code_cells(nb):
        c.outputs, c.execution_count = [], None
    probe = new_code_cell(f"import json as _json\nprint(_json.dumps({PROBES[path.name]}))")
    nb.cells.append(probe)
    client = NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},  # files a notebook writes go here
    )
    client.execute()  # raises CellExecutionError (with the traceback) if a cell fails
    errors = [o for c in _code_cells(nb) for o in c.outputs if o.output_type == "error"]
    assert not errors
    head = _text(_code_cells(nb)[0].outputs)
    if path.name != "03_check_your_shader.ipynb":  # the capture keeps its size: fewer rays only
        assert any(s in head for s in SMALL_SIZES), head[:200]
    values = json.loads(_text(nb.cells[-1].outputs).strip().splitlines()[-1])
    CHECKS[path.name](values)
