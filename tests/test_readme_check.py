"""The README's "Check your shader" commands, run as written on the shipped GL example.

The commands are read from the README block between ``<!-- readme-check`` and
``<!-- /readme-check -->`` and run in a copy of ``data/examples/gl-default`` (``ssao-ref`` as
``python -m ssao_ref``); a command marked ``# exit N`` must exit with N, the others with 0.
The figures the README quotes are checked against what the commands print.
"""

import json
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ssao_ref.testing.gl_depth import gl_available

REPO = Path(__file__).resolve().parent.parent
EXAMPLE = REPO / "data" / "examples" / "gl-default"


def readme_commands() -> list[tuple[str, int]]:
    """``(command, expected exit status)`` of the README's check block, in order."""
    text = (REPO / "README.md").read_text()
    m = re.search(r"<!-- readme-check.*?-->\s*```sh\n(.*?)```\s*<!-- /readme-check -->", text, re.S)
    assert m, "README.md has no readme-check block"
    lines = m.group(1).replace("\\\n", " ").splitlines()
    out = []
    for line in lines:
        code, _, comment = line.partition("#")
        if not code.strip():
            continue
        status = re.search(r"exit (\d+)", comment)
        out.append((code.strip(), int(status.group(1)) if status else 0))
    return out


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    """Every README command run in order in a copy of the example: (command, process)."""
    work = tmp_path_factory.mktemp("check")
    for f in EXAMPLE.iterdir():
        shutil.copy(f, work / f.name)
    results = []
    for cmd, status in readme_commands():
        argv = shlex.split(cmd)
        assert argv[0] == "ssao-ref", cmd
        proc = subprocess.run([sys.executable, "-m", "ssao_ref", *argv[1:]], cwd=work,
                              capture_output=True, text=True, timeout=600)
        results.append((cmd, status, proc))
    return work, results


def test_every_readme_command_exits_as_the_readme_says(ran):
    work, results = ran
    assert len(results) >= 4
    for cmd, status, proc in results:
        assert proc.returncode == status, (cmd, proc.stdout[-2000:], proc.stderr[-2000:])


def test_the_readme_figures_are_what_the_commands_print(ran):
    work, results = ran
    text = " ".join((REPO / "README.md").read_text().split())  # words, across line breaks
    by_cmd = {cmd: proc for cmd, _, proc in results}
    ref = next(p for c, p in by_cmd.items() if c.startswith("ssao-ref reference"))
    assert "0 pixel(s) match no mesh surface" in ref.stdout
    assert "HBAO limit converged at" in ref.stdout  # the limit says whether it converged
    good = next(p for c, p in by_cmd.items() if "shader_ao.pfm" in c and "hbao_spread" in c)
    line = next(ln for ln in good.stdout.splitlines() if ln.startswith("consistent with HBAO"))
    assert line in text, line  # quoted word for word
    wrong = next(p for c, p in by_cmd.items() if "wrong_radius" in c)
    assert "NOT consistent" in wrong.stderr
    assert "12.0% beyond" in text
    assert re.search(r"all: 12\.0\d% of \d+ pixels beyond", wrong.stdout + wrong.stderr)
    verdict = next(p for c, p in by_cmd.items() if "--out verdict" in c)
    row = next(ln for ln in verdict.stdout.splitlines() if ln.startswith("all "))
    assert row.split()[2] == "0.03657"  # the README's "RMSE 0.037 to the mesh"
    assert "RMSE 0.037 to the mesh" in text
    assert (work / "verdict" / "comparison.json").is_file()
    report = json.loads((work / "ref" / "report.json").read_text())
    assert report["reference_mismatch_pixels"] == 0
    with np.load(work / "ref" / "result.npz") as npz:
        assert npz["hbao_spread_samples"].shape == (8, 240, 320)


def test_the_readme_quotes_no_flip_for_the_pfm_readback():
    """The example's depth is a glReadPixels buffer written straight to PFM: the README's
    command must not flip it (the flip would warn)."""
    for cmd, _ in readme_commands():
        assert "--flip-y" not in cmd


@pytest.mark.skipif(not gl_available(), reason="no moderngl or headless OpenGL here")
def test_the_shipped_example_is_what_opengl_makes_here(tmp_path):
    """Regenerated on this machine's OpenGL, the example's depth equals the shipped one to
    the 24-bit step, and the shader's output to a float32 shader's sin/cos precision (another
    llvmpipe build may round them differently: FLOAT32_ALLOWANCE)."""
    from ssao_ref.oracle.buffers import read_image
    from ssao_ref.oracle.verdict import FLOAT32_ALLOWANCE
    from ssao_ref.testing.gl_example import write_example

    write_example(tmp_path)
    a = read_image(tmp_path / "depth.pfm")
    b = read_image(EXAMPLE / "depth.pfm")
    assert np.max(np.abs(a.astype(np.float64) - b)) <= 2.0 / (2**24 - 1)
    for name in ("shader_ao.pfm", "wrong_radius_ao.pfm"):
        a = read_image(tmp_path / name).astype(np.float64)
        b = read_image(EXAMPLE / name)
        assert np.max(np.abs(a - b)) <= FLOAT32_ALLOWANCE, name


# ---------------------------------------------------------------------------------------------
# the rest of the README: the set-up commands, the Python snippets, the command-line summary,
# the links, and its size as a front page
# ---------------------------------------------------------------------------------------------
README = REPO / "README.md"


def _fenced_blocks(language: str) -> list[str]:
    """The README's fenced code blocks of one language, in order."""
    return re.findall(rf"```{language}\n(.*?)```", README.read_text(), re.S)


def _setup_commands() -> list[str]:
    """The two set-up commands (the ``python3 -m venv`` lines of the set-up block)."""
    block = next(b for b in _fenced_blocks("sh") if "python3 -m venv" in b)
    return [ln for ln in block.splitlines() if ln.startswith("python3 -m venv")]


def _pyproject() -> dict:
    import tomllib

    return tomllib.loads((REPO / "pyproject.toml").read_text())


def test_readme_is_a_front_page():
    """About 10-15 KB: what it is, set-up, the shader check, Python, links (a front page's size)."""
    size = len(README.read_bytes())
    assert 9_000 <= size <= 16_000, size


def test_the_setup_commands_name_extras_and_entry_points_that_exist():
    """Each ``pip install -e '.[extras]'`` names extras of pyproject.toml, each ``.venv/bin/X``
    is a console script or python, and the test command is the one ``.ci/run`` runs (pytest
    over the configured test paths, after installing at least the same extras)."""
    commands = _setup_commands()
    assert len(commands) == 2, commands
    project = _pyproject()["project"]
    extras = set(project["optional-dependencies"])
    scripts = set(project["scripts"])
    for cmd in commands:
        for group in re.findall(r"pip install -e '?\.\[([\w,-]+)\]'?", cmd):
            assert set(group.split(",")) <= extras, (cmd, extras)
        for tool in re.findall(r"\.venv/bin/([\w-]+)", cmd):
            assert tool in scripts | {"pip", "python"}, (cmd, tool)
    render, tests = commands
    assert "ssao-ref render default" in render
    assert tests.endswith(".venv/bin/python -m pytest")
    ci = (REPO / ".ci" / "run").read_text()
    ci_extras = set(re.search(r"pip install -q -e '\.\[([\w,-]+)\]'", ci).group(1).split(","))
    readme_extras = set(re.search(r"\.\[([\w,-]+)\]", tests).group(1).split(","))
    assert readme_extras <= ci_extras
    assert re.search(r"^\.venv-ci/bin/python -m pytest( |$)", ci, re.M)


def test_the_first_setup_command_renders_the_default_scene(tmp_path):
    """Its ``ssao-ref render default --out out`` part, run as written (``python -m
    ssao_ref``): the outputs it promises land in ./out."""
    render = _setup_commands()[0].split("&&")[-1].strip()
    argv = shlex.split(render)
    assert argv[0].endswith("ssao-ref"), argv
    proc = subprocess.run([sys.executable, "-m", "ssao_ref", *argv[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = tmp_path / "out"
    assert (out / "result.npz").is_file() and (out / "report.json").is_file()
    assert (out / "hbao_occlusion.png").is_file()
    assert "against the reference" in proc.stdout  # the verdict the README says it ends with


def test_the_python_snippets_run_in_order(capsys):
    """Every ``python`` block of the README, executed in one namespace, in order."""
    blocks = _fenced_blocks("python")
    assert len(blocks) >= 2
    namespace: dict = {"__name__": "readme"}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 (the README's code)
    printed = capsys.readouterr().out
    rows = {ln.split()[0] for ln in printed.splitlines() if ln.strip()}
    assert {"all", "border", "halo", "grazing", "interior"} <= rows, printed


def _help(*args: str) -> str:
    proc = subprocess.run([sys.executable, "-m", "ssao_ref", *args, "--help"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_the_command_line_summary_names_real_sub_commands_and_options():
    """Each line of the README's command-line block is a sub-command whose ``--help`` lists
    every option the line shows."""
    block = next(b for b in _fenced_blocks("text") if b.startswith("ssao-ref render"))
    lines = [ln for ln in block.splitlines() if ln.strip()]
    assert len(lines) >= 6
    commands = set(re.search(r"\{([a-z_,-]+)\}", _help()).group(1).split(","))
    for line in lines:
        words = line.split()
        assert words[0] == "ssao-ref" and words[1] in commands, line
        text = _help(words[1])
        for option in re.findall(r"--[a-z][a-z-]*", line):
            assert re.search(rf"{option}\b", text), (line, option)


def test_the_readme_links_point_at_files_that_exist():
    links = re.findall(r"\]\(([^)#\s]+)\)", README.read_text())
    local = [link for link in links if "://" not in link]
    assert len(local) >= 10
    for link in local:
        assert (REPO / link).exists(), link
