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
