"""The manual's sources (docs/) and the benchmarks' results file, checked without building.

The build itself runs in ``.ci/run`` (``sphinx-build -W --keep-going -n``); these tests check
what a build cannot: that the tutorial runs the README's commands, that the tests a method page
names exist, that every name a public module's ``__all__`` lists exists, that the docstring
exclusions name real objects, that ``benchmarks/results.json`` is what ``benchmarks/run.py``
writes, and that no page speaks of how the work on the project was organised.
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import json
import pkgutil
import re
import shlex
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def _readme_check_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    m = re.search(r"<!-- readme-check.*?-->\s*```sh\n(.*?)```\s*<!-- /readme-check -->", text, re.S)
    assert m
    lines = m.group(1).replace("\\\n", " ").splitlines()
    return [" ".join(ln.partition("#")[0].split()) for ln in lines if ln.partition("#")[0].strip()]


def _code_cells(path: Path) -> list[str]:
    return re.findall(r"```\{code-cell\} python\n(.*?)```", path.read_text(), re.S)


def _run_calls(source: str) -> list[str]:
    """The literal command lines passed to ``run(...)`` in a code cell (f-strings skipped)."""
    out = []
    python = "\n".join(ln for ln in source.splitlines() if not ln.startswith("%"))  # magics
    for node in ast.walk(ast.parse(python)):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "run" and node.args
                and isinstance(node.args[0], ast.Constant)):
            out.append(" ".join(node.args[0].value.split()))
    return out


def test_the_tutorial_runs_the_readme_commands():
    """Check your shader (docs/tutorial) runs each command of the README's check block, as
    written there."""
    cells = _code_cells(DOCS / "tutorial" / "check-your-shader.md")
    assert cells
    ran = [cmd for cell in cells for cmd in _run_calls(cell)]
    for cmd in _readme_check_commands():
        assert cmd in ran, cmd


def _tests_named_on_pages() -> list[str]:
    specs = []
    for page in DOCS.rglob("*.md"):
        for block in re.findall(r"```\{ssao-tests\}\n(.*?)```", page.read_text(), re.S):
            specs += [ln.strip() for ln in block.splitlines() if ln.strip()]
    return specs


def test_every_test_a_page_names_exists():
    specs = _tests_named_on_pages()
    assert len(specs) >= 20
    for spec in specs:
        path, _, name = spec.partition("::")
        tree = ast.parse((REPO / path).read_text())
        names = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        assert name in names, spec


def test_every_method_page_has_the_sections_of_a_method_page():
    """One file per method under docs/methods (the glob of methods/index picks it up), each
    with the slides, the specification, the deviations and the tests."""
    pages = sorted(p for p in (DOCS / "methods").glob("*.md") if p.name != "index.md")
    assert {p.stem for p in pages} >= {"hbao", "bilateral", "multilayer", "dual-resolution"}
    assert ":glob:" in (DOCS / "methods" / "index.md").read_text()
    for page in pages:
        text = page.read_text()
        # what the method is stated from: the lecture's slides, a paper, or a public shader
        assert any(h in text for h in ("## The slides", "## The paper", "## The source")), page.name
        for heading in ("## The specification", "## Where it departs", "## Tests",
                        "## References"):
            assert heading in text, (page.name, heading)
        assert "{mod}`ssao_ref.spec." in text, page.name


def _public_modules() -> list[str]:
    import ssao_ref

    names = ["ssao_ref"] + [i.name for i in pkgutil.walk_packages(ssao_ref.__path__, "ssao_ref.")
                            if not any(part.startswith("_") for part in i.name.split("."))]
    return [n for n in names if getattr(importlib.import_module(n), "__all__", None) is not None]


def test_every_name_in_a_public_modules_all_exists():
    """What the API reference lists (each public module's ``__all__``) is really there."""
    modules = _public_modules()
    assert len(modules) >= 30
    for name in modules:
        module = importlib.import_module(name)
        assert len(set(module.__all__)) == len(module.__all__), name
        for attr in module.__all__:
            assert hasattr(module, attr), f"{name}.{attr}"


def test_the_docstring_exclusions_name_objects_that_exist():
    """An exclusion whose object was renamed or removed is stale: remove it."""
    exclusions = _load(DOCS / "docstring_exclusions.py", "docstring_exclusions")
    for pattern in exclusions.NUMPYDOC_EXCLUDE:
        dotted = re.sub(r"\\(.)", r"\1", pattern.strip("^$"))
        parts = dotted.split(".")
        for i in range(len(parts) - 1, 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:i]))
            except ImportError:
                continue
            for attr in parts[i:]:
                obj = getattr(obj, attr, None)
            break
        assert obj is not None, dotted
    for location, message, fix in exclusions.KNOWN_WARNINGS:
        re.compile(location), re.compile(message)
        assert fix.strip(), location


# ---------------------------------------------------------------------------------------------
# benchmarks/run.py and its results file
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def runner():
    return _load(REPO / "benchmarks" / "run.py", "benchmarks_run")


def test_the_results_file_holds_every_benchmark_with_its_command(runner):
    results = json.loads((REPO / "benchmarks" / "results.json").read_text())
    assert set(results["machine"]) >= {"cpu", "cores", "python", "numpy", "platform"}
    assert results["notes"]
    assert list(results["benchmarks"]) == list(runner.BENCHMARKS)
    for name, entry in results["benchmarks"].items():
        bench = runner.BENCHMARKS[name]
        expected = "python " + shlex.join(runner.command_line(bench, entry["quick"]))
        assert entry["command"] == expected, name
        assert entry["exit_status"] == 0, (name, entry["output"][-500:])
        assert entry["output"].strip(), name
        assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC", entry["date"]), name
        assert entry["description"] == runner.describe(bench.script)


def test_rerunning_one_benchmark_replaces_it_and_keeps_the_others(runner):
    old = {"machine": {"cpu": "a"}, "notes": [], "benchmarks": {
        "hbao": {"machine": {"cpu": "a"}, "output": "old hbao"},
        "raster": {"machine": {"cpu": "a"}, "output": "old raster"},
        "retired": {"machine": {"cpu": "a"}, "output": "kept"},
    }}
    new = runner.merge(old, {"hbao": {"machine": {"cpu": "b"}, "output": "new hbao"}})
    assert new["benchmarks"]["hbao"]["output"] == "new hbao"
    assert new["benchmarks"]["raster"]["output"] == "old raster"
    assert new["benchmarks"]["retired"]["output"] == "kept"
    assert list(new["benchmarks"]) == ["raster", "hbao", "retired"]  # the table's order first
    assert new["machine"] == {"cpu": "b"}  # the machine of the latest run
    assert old["benchmarks"]["hbao"]["output"] == "old hbao"  # the input is not changed


def test_run_refuses_an_unknown_benchmark(runner, capsys):
    with pytest.raises(SystemExit) as exc:
        runner.main(["--only", "hbao,nonesuch"])
    assert exc.value.code == 2
    assert "nonesuch" in capsys.readouterr().err


def test_every_benchmark_script_exists_and_takes_its_arguments(runner):
    """Each entry's script is in benchmarks/ and declares every option its arguments use."""
    for name, bench in runner.BENCHMARKS.items():
        source = (REPO / "benchmarks" / bench.script).read_text()
        for arg in bench.args + bench.quick_args:
            if arg.startswith("--"):
                assert f'"{arg}"' in source, (name, arg)


# ---------------------------------------------------------------------------------------------
# the words of the pages
# ---------------------------------------------------------------------------------------------
#: How the work was organised is no part of the software: these words do not belong in its
#: pages (history belongs in the git log and CHANGELOG.md, as changes to the software).
ORGANISATION = re.compile(
    r"\b(sessions?|helpers? engineer|the lead|this stop|previous stop|before this change"
    r"|issue\s*#?\d+|issues?\s+\d+)\b", re.I)


def _prose_files() -> list[Path]:
    files = [REPO / "README.md", REPO / "CHANGELOG.md", REPO / "benchmarks" / "run.py",
             DOCS / "conf.py", DOCS / "docstring_exclusions.py", *DOCS.glob("_ext/*.py")]
    files += [p for p in DOCS.rglob("*.md") if "_build" not in p.parts and "api" not in p.parts
              and "notebooks" not in p.parts]
    return files


def test_no_page_speaks_of_how_the_work_was_organised():
    files = _prose_files()
    assert len(files) >= 15
    for path in files:
        for i, line in enumerate(path.read_text().splitlines(), 1):
            m = ORGANISATION.search(line)
            assert not m, f"{path.relative_to(REPO)}:{i}: {m.group(0)!r}"
