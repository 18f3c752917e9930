"""Every notebook runs top to bottom in a real Jupyter kernel (nbclient) and states its checks.

The notebooks use only the public API at small image sizes; each has assert cells, so a
notebook that runs but computes the wrong thing fails here. They are committed without
outputs (checked without running them).
"""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

NOTEBOOK_DIR = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))

#: Per-cell timeout of the kernel, in seconds: the slowest cell (the tiny study in
#: 02_accuracy_vs_time) takes ~15 s on the 2-core development machine when idle.
CELL_TIMEOUT = 600


def _code_cells(nb):
    return [c for c in nb.cells if c.cell_type == "code"]


def test_there_are_the_notebooks_the_issue_asks_for():
    names = {p.name for p in NOTEBOOKS}
    assert {"00_tour.ipynb", "02_accuracy_vs_time.ipynb", "03_check_your_shader.ipynb"} <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_committed_without_outputs_and_has_asserts(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    cells = _code_cells(nb)
    assert cells
    for i, cell in enumerate(cells):
        assert cell.outputs == [] and cell.execution_count is None, f"{path.name} cell {i}"
    assert any("assert " in c.source for c in cells)


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_in_a_kernel(path, monkeypatch, tmp_path):
    from nbclient import NotebookClient

    monkeypatch.setenv("MPLBACKEND", "Agg")  # the kernel inherits it: no display needed
    monkeypatch.setenv("SSAO_REF_NOTEBOOK_SIZE", "small")  # notebooks that have a size switch
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb, timeout=CELL_TIMEOUT, kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},  # files a notebook writes go here
    )
    client.execute()  # raises CellExecutionError (with the traceback) if a cell fails
    errors = [o for c in _code_cells(nb) for o in c.outputs if o.output_type == "error"]
    assert not errors
