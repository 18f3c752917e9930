"""Benchmark: this checkout's ``hbao`` against the one of an earlier git revision, in one process.

A kernel change is measured as a ratio of times against the kernel it replaces, run in the
same process and alternated round by round, so that the shared machine's load hits both
alike (separate runs of ``bench_hbao.py`` move by 5-15 % with the machine). The earlier
``ssao_ref/methods/hbao.py`` is read with ``git show REV:ssao_ref/methods/hbao.py`` and run against
this checkout's other modules, so the revision's ``hbao`` must be compatible with them (true for
changes confined to ``hbao.py``).

Inputs: ``bench_hbao.py``'s (built-in scenes rasterized at ``--size``, one layer, or
``synthetic``), ``hbao`` defaults. For each, the
largest difference between the two results (0: bitwise the same), then ``--rounds`` alternated
rounds of process time: the median of the per-round ratios new / old and its interquartile
range.

Run: ``python benchmarks/ab_hbao.py --against REV [--scenes default,grazing-floor]
[--size 1024] [--rounds 21]``
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from bench_hbao import gbuffer_of  # this folder is on sys.path when the script runs

import ssao_ref
from ssao_ref.methods.hbao import hbao

#: Where hbao.py lived before the package was laid out in folders, and how its relative
#: imports read from ``ssao_ref.methods`` (so earlier revisions can still be measured).
_FLAT_PATH = "ssao_ref/hbao.py"
_FLAT_IMPORTS = {"from ._validation import": "from .._validation import",
                 "from .gbuffer import": "from ..raster.gbuffer import"}


def hbao_at(rev: str):
    """``hbao`` of ``ssao_ref/methods/hbao.py`` at git revision ``rev``, as a module of this package.

    A revision from before the folder layout has the file at ``ssao_ref/hbao.py``; its two
    relative imports are pointed at the same modules' new homes.
    """
    root = Path(ssao_ref.__file__).resolve().parent.parent
    source = None
    for path in ("ssao_ref/methods/hbao.py", _FLAT_PATH):
        proc = subprocess.run(["git", "show", f"{rev}:{path}"], cwd=root, capture_output=True, text=True)
        if proc.returncode == 0:
            source = proc.stdout
            break
    if source is None:
        sys.exit(f"--against {rev!r}: git show failed: {proc.stderr.strip()}")
    if path == _FLAT_PATH:
        for flat, moved in _FLAT_IMPORTS.items():
            source = source.replace(flat, moved)
    name = "ssao_ref.methods._hbao_at_" + "".join(c if c.isalnum() else "_" for c in rev)
    module = importlib.util.module_from_spec(importlib.util.spec_from_loader(name, loader=None))
    module.__package__ = "ssao_ref.methods"  # relative imports resolve to this checkout's modules
    sys.modules[name] = module  # dataclasses look their module up
    exec(compile(source, f"{rev}:{path}", "exec"), module.__dict__)
    return module.hbao


def seconds(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", required=True, help="git revision of the earlier hbao.py")
    ap.add_argument("--scenes", default="default,grazing-floor")
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--rounds", type=int, default=21)
    args = ap.parse_args()
    old = hbao_at(args.against)
    print(f"hbao() defaults at {args.size}x{args.size}, this checkout (new) against "
          f"{args.against} (old), {args.rounds} alternated rounds of process time")
    print(f"{'scene':>14s} {'max |new - old|':>15s} {'old s':>7s} {'new s':>7s} "
          f"{'new / old':>9s} {'interquartile':>15s}")
    for name in args.scenes.split(","):
        gb = gbuffer_of(name, args.size)
        diff = float(np.max(np.abs(hbao(gb).astype(np.float64) - old(gb))))
        t_old, t_new = [], []
        for _ in range(args.rounds):
            t_old.append(seconds(lambda gb=gb: old(gb)))
            t_new.append(seconds(lambda gb=gb: hbao(gb)))
        q1, med, q3 = np.percentile(np.array(t_new) / np.array(t_old), [25, 50, 75])
        print(f"{name:>14s} {diff:15.2e} {np.median(t_old):7.3f} {np.median(t_new):7.3f} "
              f"{med:9.3f} {q1:7.3f}-{q3:.3f}")


if __name__ == "__main__":
    main()
