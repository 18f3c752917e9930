"""Sphinx extension of the ssao-ref manual: the pages that are generated, never typed.

- ``config-inited`` writes ``api/``: one page per public module (every module of the package
  that has an ``__all__`` and no ``_`` in its dotted name), with its docstring and an
  autosummary table of exactly its ``__all__``; ``api/index.rst`` lists the modules and the
  top-level names of ``ssao_ref`` with the module that defines each.
- ``ssao-cli`` runs ``python -m ssao_ref --help`` and every sub-command's ``--help`` at
  build time and shows what the argument parser prints.
- ``ssao-benchmarks`` renders ``benchmarks/results.json`` (written by
  ``benchmarks/run.py``): the machine, the date, and each benchmark's command and output.
- ``ssao-outputs`` lists every stage of the render graph and the arrays it exports;
  ``ssao-tests`` lists tests by name with their docstrings (a missing test fails the build).
- ``missing-reference``: a reference to a name through a module that re-exports it
  (``ssao_ref.hbao``) resolves to the page of the module that defines it
  (``ssao_ref.methods.hbao.hbao``), so docstrings may cite either spelling.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import json
import logging
import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

from docutils import nodes
from sphinx.util import logging as sphinx_logging
from sphinx.util.docutils import SphinxDirective

logger = sphinx_logging.getLogger(__name__)
REPO = Path(__file__).resolve().parents[2]
PACKAGE = "ssao_ref"


# ----------------------------------------------------------------------------------------------
# API pages
# ----------------------------------------------------------------------------------------------
def public_modules() -> list[str]:
    """Dotted names of the package's public modules: those with an ``__all__``, no ``_`` part."""
    pkg = importlib.import_module(PACKAGE)
    names = [PACKAGE]
    for info in pkgutil.walk_packages(pkg.__path__, prefix=PACKAGE + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    out = []
    for name in sorted(names):
        module = importlib.import_module(name)
        if getattr(module, "__all__", None) is not None:
            out.append(name)
    return out


def defining_module(module_name: str, name: str) -> str:
    """The module whose page documents ``module_name.name``: where the object was defined."""
    obj = getattr(importlib.import_module(module_name), name)
    home = getattr(obj, "__module__", None) if (inspect.isclass(obj) or inspect.isfunction(obj)) else None
    return home or module_name


def _module_page(name: str) -> str:
    module = importlib.import_module(name)
    own = [n for n in module.__all__ if defining_module(name, n) == name]
    reexported = [n for n in module.__all__ if n not in own]
    title = f"``{name}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {name}", "   :no-members:", "",
             f".. currentmodule:: {name}", ""]
    if own:
        lines += [".. autosummary::", "   :toctree: generated/", "   :nosignatures:", ""]
        lines += [f"   {n}" for n in own] + [""]
    if reexported:
        lines += ["Re-exported here", "----------------", "",
                  "Documented on the page of the module that defines each.", "",
                  ".. autosummary::", "   :nosignatures:", ""]
        lines += [f"   {n}" for n in reexported] + [""]
    return "\n".join(lines)


def write_api_pages(app) -> None:
    """Write ``api/`` under the source folder (ignored by git: see ``docs/.gitignore``)."""
    root = Path(app.srcdir) / "api"
    root.mkdir(exist_ok=True)
    modules = [m for m in public_modules() if m != PACKAGE]
    wanted = {f"{m}.rst" for m in modules} | {"index.rst"}
    for stale in root.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    for m in modules:
        _write_if_changed(root / f"{m}.rst", _module_page(m))
    pkg = importlib.import_module(PACKAGE)
    index = [
        "API reference", "=============", "",
        "Every public name of the package, generated from the ``__all__`` of each module. The",
        "names most users need are re-exported by ``ssao_ref`` itself (below); each name is",
        "documented once, on the page of the module that defines it.", "",
        f".. automodule:: {PACKAGE}", "   :no-members:", "",
        f".. currentmodule:: {PACKAGE}", "",
        "The top-level names", "-------------------", "",
        ".. autosummary::", "   :nosignatures:", "",
    ]
    index += [f"   {n}" for n in pkg.__all__]
    index += ["", "Modules", "-------", "", ".. toctree::", "   :maxdepth: 1", ""]
    index += [f"   {m}" for m in modules] + [""]
    _write_if_changed(root / "index.rst", "\n".join(index))


def _write_if_changed(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


# ----------------------------------------------------------------------------------------------
# the command line, from the argument parser
# ----------------------------------------------------------------------------------------------
def _help(*args: str) -> str:
    env = dict(os.environ, COLUMNS="100")
    proc = subprocess.run([sys.executable, "-m", PACKAGE, *args, "--help"], capture_output=True,
                          text=True, env=env, cwd=REPO, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"ssao-ref {' '.join(args)} --help failed: {proc.stderr}")
    return proc.stdout


def subcommands(top_help: str) -> list[str]:
    """The sub-commands named in the top-level usage line ``{render,reference,...}``."""
    m = re.search(r"\{([a-z_,-]+)\}", top_help)
    if not m:
        raise RuntimeError("the top-level --help names no sub-commands")
    return m.group(1).split(",")


# Nodes are built directly (not parsed from text), so the directives read the same from a
# Markdown (MyST) page and from a reStructuredText one.
def _section(directive: SphinxDirective, title: str, *children) -> nodes.section:
    section = nodes.section(ids=[nodes.make_id(f"{directive.env.docname}-{title}")],
                            names=[nodes.fully_normalize_name(title)])
    section += nodes.title(title, title)
    for child in children:
        section += child
    return section


def _code(text: str, language: str = "text") -> nodes.literal_block:
    block = nodes.literal_block(text, text)
    block["language"] = language
    return block


def _paragraph(*parts) -> nodes.paragraph:
    """A paragraph of strings (where ````text```` is code, as in a docstring) and
    ``("code", text)`` pairs."""
    para = nodes.paragraph()
    for part in parts:
        if isinstance(part, tuple):
            para += nodes.literal(part[1], part[1])
            continue
        for i, piece in enumerate(part.split("``")):
            if piece:
                para += nodes.literal(piece, piece) if i % 2 else nodes.Text(piece)
    return para


class CliDirective(SphinxDirective):
    """``ssao-cli``: each sub-command's ``--help``, as the argument parser prints it."""

    has_content = False

    def run(self):
        top = _help()
        out = [_section(self, "ssao-ref", _code(top))]
        for cmd in subcommands(top):
            out.append(_section(self, f"ssao-ref {cmd}", _code(_help(cmd))))
        return out


class BenchmarksDirective(SphinxDirective):
    """``ssao-benchmarks``: the machine and each benchmark of ``benchmarks/results.json``."""

    has_content = False

    def run(self):
        path = REPO / "benchmarks" / "results.json"
        self.env.note_dependency(str(path))
        data = json.loads(path.read_text())
        latest = data["machine"]

        def describe_machine(m):
            return (f"CPU {m['cpu']} ({m['cores']} logical cores), Python {m['python']}, "
                    f"NumPy {m['numpy']}, {m['platform']}")

        notes = nodes.bullet_list()
        for text in [describe_machine(latest), *data.get("notes", [])]:
            notes += nodes.list_item("", _paragraph(text))
        out = [_section(self, "The machine", notes)]
        for name, run in data["benchmarks"].items():
            where = "" if run["machine"] == latest else f"; on {describe_machine(run['machine'])}"
            settings = "quick settings" if run["quick"] else "the script's full settings"
            out.append(_section(
                self, name,
                _paragraph(run["description"]),
                _paragraph(f"Run {run['date']} from the repository's root, {settings}, "
                           f"{run['seconds']:.0f} s, load average {run['load_before']:.2f} "
                           f"before and {run['load_after']:.2f} after, exit status "
                           f"{run['exit_status']}{where}:"),
                _code(run["command"], "sh"),
                _code(run["output"].rstrip()),
            ))
        return out


class OutputsDirective(SphinxDirective):
    """``ssao-outputs``: every stage of ``ssao_ref.pipeline.stages.PIPELINE``, its parameters
    class and the ``result.npz`` names it exports, as the render graph declares them."""

    has_content = False

    def run(self):
        from ssao_ref.pipeline.stages import PIPELINE

        items = nodes.bullet_list()
        for name, stage in PIPELINE.stages.items():
            parts = [("code", name), f" ({stage.params.__name__})"]
            if stage.doc:
                parts.append(": " + " ".join(stage.doc.split()).rstrip("."))
            exported = [o.name + (" (H, W, 3)" if o.vector else "") for o in stage.outputs]
            parts.append(". Exports: " if exported else ". Exports nothing to result.npz.")
            for i, out in enumerate(exported):
                parts += [", " if i else "", ("code", out)]
            items += nodes.list_item("", _paragraph(*parts))
        return [items]


# ----------------------------------------------------------------------------------------------
# tests named on a page: each must exist, and is shown with its docstring
# ----------------------------------------------------------------------------------------------
def test_docstring(spec: str) -> tuple[str, str]:
    """``tests/x.py::test_name`` -> (path, first paragraph of its docstring); raises when the
    file or the test does not exist."""
    import ast

    path, _, name = spec.partition("::")
    tree = ast.parse((REPO / path).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name == name:
            doc = ast.get_docstring(node) or ""
            return path, " ".join(doc.split("\n\n")[0].split())
    raise LookupError(f"{path} has no test {name!r}")


class TestsDirective(SphinxDirective):
    """``ssao-tests`` with one ``path::test_name`` per line: a list of those tests, each with
    its docstring's first paragraph. A test that does not exist fails the build."""

    has_content = True

    def run(self):
        items = nodes.bullet_list()
        for spec in (line.strip() for line in self.content):
            if not spec:
                continue
            try:
                path, doc = test_docstring(spec)
            except (LookupError, OSError) as exc:
                raise self.error(str(exc)) from exc
            self.env.note_dependency(str(REPO / path))
            name = spec.partition("::")[2]
            parts = [("code", name), " (", ("code", path), ")"] + ([": " + doc] if doc else [])
            items += nodes.list_item("", _paragraph(*parts))
        return [items]


# ----------------------------------------------------------------------------------------------
# references through re-exports
# ----------------------------------------------------------------------------------------------
def _canonical(target: str) -> str | None:
    """``ssao_ref.hbao`` -> ``ssao_ref.methods.hbao.hbao``: the defining module's dotted name."""
    parts = target.split(".")
    for i in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        if inspect.ismodule(obj):
            return obj.__name__
        home = getattr(obj, "__module__", None)
        qual = getattr(obj, "__qualname__", None)
        if home and qual and (inspect.isclass(obj) or inspect.isfunction(obj)
                              or inspect.ismethoddescriptor(obj) or callable(obj)):
            return f"{home}.{qual}"
        return None
    return None


def _candidates(target: str, module: str | None) -> list[str]:
    """Dotted names ``target`` may mean, in order: as written, in the referring module's
    namespace (a name it imports), in the package's top-level namespace."""
    out = [target] if target.startswith(PACKAGE) else []
    if module and not target.startswith(PACKAGE):
        out.append(f"{module}.{target}")
    if not target.startswith(PACKAGE):
        out.append(f"{PACKAGE}.{target}")
    return out


def resolve_reexport(app, env, node, contnode):
    """Resolve a Python reference the domain did not find: through the module that defines
    the object (a re-export, a name the referring module imports), or, for a bare name, the one
    documented object whose dotted name ends with it (the class of ``Camera.ndc_from_eye``)."""
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    domain = env.get_domain("py")
    for candidate in _candidates(target, node.get("py:module")):
        canonical = _canonical(candidate)
        if canonical is None or canonical not in domain.objects:
            continue
        new = node.deepcopy()
        new["reftarget"] = canonical
        return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                   canonical, new, contnode)
    if not target.startswith(PACKAGE) and not target.startswith("_"):
        ends = [name for name in domain.objects if name.endswith("." + target)]
        if len(ends) == 1:
            new = node.deepcopy()
            new["reftarget"] = ends[0]
            return domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                       ends[0], new, contnode)
    return None


# ----------------------------------------------------------------------------------------------
# the docstrings' known gaps (docs/docstring_exclusions.py): listed, so that nothing new slips
# ----------------------------------------------------------------------------------------------
class KnownGapsFilter(logging.Filter):
    """Drops exactly the warnings listed in ``KNOWN_WARNINGS`` (location and message regular
    expressions); counts each use, so that an entry no warning needs any more is reported."""

    def __init__(self, app, known):
        super().__init__()
        self.translate = sphinx_logging.WarningLogRecordTranslator(app)  # location as text
        self.known = [(re.compile(loc), re.compile(msg)) for loc, msg, _fix in known]
        self.used = [0] * len(self.known)

    def filter(self, record):
        if record.levelno < logging.WARNING:
            return True
        located = copy.copy(record)  # the translation appends to the message: on a copy
        self.translate.filter(located)
        location = str(getattr(located, "location", "") or "")
        message = record.getMessage()
        text = f"{location}: {message}"
        for i, (loc, msg) in enumerate(self.known):
            if loc.search(text) and msg.search(message):
                self.used[i] += 1
                return False
        return True


def _install_known_gaps_filter(app):
    from docstring_exclusions import KNOWN_WARNINGS

    filt = KnownGapsFilter(app, KNOWN_WARNINGS)
    for handler in logging.getLogger("sphinx").handlers:
        if any(isinstance(f, sphinx_logging.WarningSuppressor) for f in handler.filters):
            handler.filters.insert(0, filt)  # before the warning is counted
    app._ssao_known_gaps = filt  # noqa: SLF001 (read back at build-finished)


def _report_unused_gaps(app, exception):
    from docstring_exclusions import KNOWN_WARNINGS

    filt = app._ssao_known_gaps  # noqa: SLF001
    stale = [KNOWN_WARNINGS[i][:2] for i, n in enumerate(filt.used) if n == 0]
    if stale and exception is None and app.builder.name == "html":
        logger.info("docs: known docstring gaps no warning needed any more (remove them from "
                    "docs/docstring_exclusions.py): %s", stale)


def _tolerate_sourceless_objects() -> None:
    """numpydoc's ``Validator.method_source`` catches ``TypeError`` but not the ``OSError`` that
    ``inspect.getsource`` raises for a function made at run time (``exec``, a dataclass's
    generated methods): such an object is treated as having no source (as for TypeError)."""
    from numpydoc.validate import Validator

    original = Validator.method_source.fget

    def method_source(self):
        try:
            return original(self)
        except OSError:
            return ""

    Validator.method_source = property(method_source)


def setup(app):
    _tolerate_sourceless_objects()
    _install_known_gaps_filter(app)
    app.connect("build-finished", _report_unused_gaps)
    # at config-inited, before the source files are listed: autosummary then finds the pages
    app.connect("config-inited", lambda app, config: write_api_pages(app))
    app.connect("missing-reference", resolve_reexport)
    app.add_directive("ssao-cli", CliDirective)
    app.add_directive("ssao-benchmarks", BenchmarksDirective)
    app.add_directive("ssao-tests", TestsDirective)
    app.add_directive("ssao-outputs", OutputsDirective)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
