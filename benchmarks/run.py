"""Run the benchmark scripts and record what they print in ``benchmarks/results.json``.

Each benchmark is one script of this folder run with fixed arguments (the table ``BENCHMARKS``
below; ``--quick`` uses its short arguments). For each, the results file keeps the exact
command, the date, the machine (CPU, logical cores, Python, NumPy, platform), the load average
before and after, the wall time, the exit status and the script's output: every figure the
documentation's benchmarks page shows is read from there (``docs/benchmarks.md``), none is
typed by hand.

Re-running some benchmarks replaces their entries and keeps the others::

    python benchmarks/run.py                       # all of them (~20 min on 2 shared cores)
    python benchmarks/run.py --quick               # all, short settings (~1 min)
    python benchmarks/run.py --only hbao,bilateral # re-run two and merge them into the file
    python benchmarks/run.py --list                # the names, scripts and arguments

The speed scripts time ratios against a baseline run in the same process (interleaved runs,
medians), so a ratio is meaningful on a shared machine; absolute times are not. Exit status:
0 when every script ran, 1 when one failed (its output is recorded all the same), 2 on a bad
argument. ``ab_hbao.py`` is not in the table: it compares the kernel with an earlier git
revision named on its command line, which is a tool for measuring a change, not a figure.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
RESULTS = HERE / "results.json"


@dataclass(frozen=True)
class Benchmark:
    """One entry of the results file: a script of this folder and its arguments."""

    script: str
    args: tuple[str, ...] = ()
    quick_args: tuple[str, ...] = ()


#: Every benchmark, by the name the results file and ``--only`` use. The full arguments are
#: those the scripts' docstrings give for their figures; the quick ones shrink the image and the
#: repeats so that the whole table runs in minutes.
BENCHMARKS: dict[str, Benchmark] = {
    "raster": Benchmark("bench_raster.py", (),
                        ("--size", "256", "--repeat", "3", "--memory-size", "512")),
    "reference": Benchmark("bench_reference.py", (),
                           ("--size", "128", "--samples", "16", "--subset", "4", "--repeats", "3")),
    "reference_cold": Benchmark("bench_reference.py", ("--cold", "9", "--samples", "64"),
                                ("--cold", "3", "--samples", "16", "--size", "128")),
    "hbao": Benchmark("bench_hbao.py", ("--repeats", "9"), ("--size", "256", "--repeats", "3")),
    "hbao_multilayer": Benchmark("bench_hbao.py", ("--multilayer",),
                                 ("--multilayer", "--repeats", "3")),
    "gtao": Benchmark("bench_gtao.py", (), ("--size", "256", "--repeats", "3")),
    "gtao_split": Benchmark("bench_gtao.py", ("--split",),
                            ("--split", "--size", "256", "--repeats", "3")),
    "gtao_accuracy": Benchmark("bench_gtao.py", ("--accuracy", "--size", "128"),
                               ("--accuracy", "--size", "64", "--samples", "64",
                                "--scenes", "default")),
    "hbao_plus": Benchmark("bench_hbao_plus.py", (), ("--size", "160x120", "--repeats", "3")),
    "bent_normal": Benchmark("bench_bent_normal.py", (),
                             ("--size", "80", "60", "--samples", "64", "--repeats", "1")),
    "bilateral": Benchmark("bench_bilateral.py", (), ("--size", "256", "--repeats", "3")),
    "separable_vs_exact": Benchmark("separable_vs_exact.py", ("--size", "640x480"),
                                    ("--size", "160x120")),
    "dual_resolution": Benchmark("bench_dual_resolution.py",
                                 ("--repeats", "9", "--samples", "64"),
                                 ("--size", "160x120", "--repeats", "3", "--samples", "16")),
    "dual_resolution_thin": Benchmark("bench_dual_resolution.py",
                                      ("--scene", "thin-rods", "--repeats", "9", "--samples", "64"),
                                      ("--scene", "thin-rods", "--size", "160x120",
                                       "--repeats", "3", "--samples", "16")),
    "dual_resolution_1080": Benchmark("bench_dual_resolution.py",
                                      ("--size", "1920x1080", "--repeats", "7", "--samples", "16",
                                       "--thresholds", "0.1,1"),
                                      ("--size", "320x180", "--repeats", "3", "--samples", "16",
                                       "--thresholds", "0.1,1")),
    "dual_resolution_thin_1080": Benchmark("bench_dual_resolution.py",
                                           ("--scene", "thin-rods", "--size", "1920x1080",
                                            "--repeats", "7", "--samples", "16",
                                            "--thresholds", "0.1,1"),
                                           ("--scene", "thin-rods", "--size", "320x180",
                                            "--repeats", "3", "--samples", "16",
                                            "--thresholds", "0.1,1")),
    "accuracy_verdict": Benchmark("accuracy_verdict.py", ("--scene", "default", "--size", "160x120"),
                                  ("--scene", "default", "--size", "160x120")),
    "accuracy_families": Benchmark("accuracy_families.py", (),
                                   ("--size", "80x60", "--scenes", "default,corner",
                                    "--stderr", "0.02")),
    "accuracy_gpu_depth": Benchmark("accuracy_gpu_depth.py", ("--size", "320x240", "--samples", "64"),
                                    ("--size", "80x60", "--samples", "16",
                                     "--scenes", "default,corner")),
}

#: What every results file says about how to read it.
NOTES = (
    "The machine is shared with other jobs: each speed figure is a ratio against a baseline "
    "run in the same process (interleaved runs, medians); absolute times move with the load "
    "(see each run's load average).",
    "A run with quick settings measures smaller images and fewer repeats than the scripts' "
    "defaults: its figures show the method, not the targets' operating point.",
)


def describe(script: str) -> str:
    """The first line of a script's docstring: what it measures."""
    tree = ast.parse((HERE / script).read_text())
    doc = ast.get_docstring(tree) or ""
    return doc.strip().splitlines()[0] if doc.strip() else script


def machine() -> dict[str, object]:
    """The CPU, logical cores, Python, NumPy and platform of this machine."""
    import numpy

    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "numpy": numpy.__version__, "platform": platform.platform()}


def command_line(bench: Benchmark, quick: bool) -> list[str]:
    """The arguments after ``python``: the script (relative to the repository) and its args."""
    return [f"benchmarks/{bench.script}", *(bench.quick_args if quick else bench.args)]


def run_one(name: str, bench: Benchmark, *, quick: bool, echo: bool = True) -> dict[str, object]:
    """Run one benchmark from the repository's root and return its results entry."""
    argv = command_line(bench, quick)
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], cwd=REPO, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    output = proc.stdout
    if proc.returncode != 0:
        output += "\n" + proc.stderr
    if echo:
        print(f"== {name}: python {shlex.join(argv)} ({seconds:.0f} s, exit {proc.returncode})")
        print(output.rstrip())
    return {
        "command": "python " + shlex.join(argv),
        "description": describe(bench.script),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "quick": quick,
        "seconds": round(seconds, 1),
        "load_before": round(load_before, 2),
        "load_after": round(os.getloadavg()[0], 2),
        "exit_status": proc.returncode,
        "machine": machine(),
        "output": output,
    }


def merge(results: dict, entries: dict[str, dict]) -> dict:
    """``results`` with ``entries`` replacing the benchmarks of the same names, in table order."""
    benchmarks = dict(results.get("benchmarks", {}))
    benchmarks.update(entries)
    order = [n for n in BENCHMARKS if n in benchmarks]
    order += [n for n in benchmarks if n not in BENCHMARKS]  # kept, not re-run
    latest = next(iter(entries.values()))["machine"] if entries else results.get("machine")
    return {"machine": latest, "notes": list(NOTES),
            "benchmarks": {n: benchmarks[n] for n in order}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help=f"comma-separated, of {', '.join(BENCHMARKS)} (default: all)")
    ap.add_argument("--quick", action="store_true", help="short settings (small images, few repeats)")
    ap.add_argument("--results", default=str(RESULTS), help="the results file (default: %(default)s)")
    ap.add_argument("--list", action="store_true", help="print the benchmarks and exit")
    args = ap.parse_args(argv)
    if args.list:
        for name, bench in BENCHMARKS.items():
            print(f"{name:<20} python {shlex.join(command_line(bench, False))}")
            print(f"{'':<20} --quick: python {shlex.join(command_line(bench, True))}")
        return 0
    names = list(BENCHMARKS)
    if args.only:
        names = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = [n for n in names if n not in BENCHMARKS]
        if unknown or not names:
            ap.error(f"--only: unknown benchmark(s) {', '.join(unknown) or args.only!r}; "
                     f"choose from {', '.join(BENCHMARKS)}")
    path = Path(args.results)
    results = json.loads(path.read_text()) if path.exists() else {}
    failed = []
    for name in names:
        entry = run_one(name, BENCHMARKS[name], quick=args.quick)
        if entry["exit_status"] != 0:
            failed.append(name)
        results = merge(results, {name: entry})
        tmp = path.with_suffix(".json.tmp")  # written after each benchmark, renamed into place
        tmp.write_text(json.dumps(results, indent=1) + "\n")
        tmp.replace(path)
    if failed:
        print(f"benchmarks that failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
