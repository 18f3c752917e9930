"""Benchmark: ssao_ref's bilateral filters against OpenCV, as ratios timed in one process.

The targets, 1024 x 1024 float32, radius 7 (15 x 15), both sides on 2 threads:

- the separable cross-bilateral filter within 2.5x of ``cv2.bilateralFilter(d=15)``;
- the exact 2-D cross-bilateral filter within 2.5x of ``cv2.ximgproc.jointBilateralFilter``.

The inputs are built once from a fixed seed; before timing, the filters that compute the same
thing as OpenCV are checked against it (to 1e-5, see tests/test_bilateral.py). The runs of all
cases are interleaved (ours, OpenCV, ours, ...) so that the load of the shared machine hits
them alike, and the table reports medians. Run::

    .venv/bin/python benchmarks/bench_bilateral.py [--repeats 7] [--size 1024]
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import time

import cv2
import numpy as np

from ssao_ref.methods.bilateral import BilateralTuning, bilateral, cross_bilateral

RADIUS = 7
SIGMA_SPATIAL = 3.5  # px, radius / 2 (the blur stage's default)
SIGMA_RANGE = 0.1  # image / guide units, for the Gaussian ranges
DEPTH_THRESHOLD = 0.05  # relative, the blur stage's default


def _inputs(size: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    image = rng.random((size, size), dtype=np.float32)
    # a guide in [0, 1] for the Gaussian-range comparisons with OpenCV, and a depth-like
    # guide (smooth slope plus steps plus noise, > 0) for the step range
    guide = rng.random((size, size), dtype=np.float32)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32) / size
    depth = (2.0 + xx + 0.5 * (yy > 0.5) + 0.01 * rng.random((size, size))).astype(np.float32)
    return image, guide, depth


def _cases(image, guide, depth, tuning: BilateralTuning):
    d = 2 * RADIUS + 1
    ours = functools.partial(cross_bilateral, tuning=tuning)
    border = cv2.BORDER_REFLECT_101
    return {
        # name: (callable, baseline name or None)
        "cv2.bilateralFilter(d=15)": (
            lambda: cv2.bilateralFilter(image, d, SIGMA_RANGE, SIGMA_SPATIAL, borderType=border),
            None,
        ),
        "cv2.ximgproc.jointBilateralFilter(d=15)": (
            lambda: cv2.ximgproc.jointBilateralFilter(
                guide, image, d, SIGMA_RANGE, SIGMA_SPATIAL, borderType=border
            ),
            None,
        ),
        "cross_bilateral separable, step, relative": (
            lambda: ours(
                image, depth, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL,
                depth_threshold=DEPTH_THRESHOLD, separable=True,
            ),
            "cv2.bilateralFilter(d=15)",
        ),
        "cross_bilateral separable, gaussian": (
            lambda: ours(
                image, guide, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL, range="gaussian",
                sigma_range=SIGMA_RANGE, relative=False, separable=True,
            ),
            "cv2.bilateralFilter(d=15)",
        ),
        "cross_bilateral exact, gaussian, disk (= joint)": (
            lambda: ours(
                image, guide, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL, range="gaussian",
                sigma_range=SIGMA_RANGE, relative=False, window="disk",
            ),
            "cv2.ximgproc.jointBilateralFilter(d=15)",
        ),
        "cross_bilateral exact, step, relative, square": (
            lambda: ours(
                image, depth, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL,
                depth_threshold=DEPTH_THRESHOLD,
            ),
            "cv2.ximgproc.jointBilateralFilter(d=15)",
        ),
        "bilateral exact, disk (= bilateralFilter)": (
            lambda: bilateral(
                image, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL, sigma_range=SIGMA_RANGE,
                window="disk", tuning=tuning,
            ),
            "cv2.bilateralFilter(d=15)",
        ),
    }


#: The targets: (our case, its baseline) -> maximum ratio
TARGETS = {
    "cross_bilateral separable, step, relative": 2.5,
    "cross_bilateral separable, gaussian": 2.5,
    "cross_bilateral exact, gaussian, disk (= joint)": 2.5,
    "cross_bilateral exact, step, relative, square": 2.5,
}


def _check(image, guide, tuning: BilateralTuning):
    """The benchmarked kernels compute what OpenCV computes (to the tests' tolerance)."""
    d = 2 * RADIUS + 1
    ours = cross_bilateral(image, guide, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL,
                           range="gaussian", sigma_range=SIGMA_RANGE, relative=False,
                           window="disk", tuning=tuning)
    theirs = cv2.ximgproc.jointBilateralFilter(guide, image, d, SIGMA_RANGE, SIGMA_SPATIAL,
                                               borderType=cv2.BORDER_REFLECT_101)
    err_joint = float(np.abs(ours - theirs).max())
    ours = bilateral(image, radius=RADIUS, sigma_spatial=SIGMA_SPATIAL,
                     sigma_range=SIGMA_RANGE, window="disk", tuning=tuning)
    theirs = cv2.bilateralFilter(image, d, SIGMA_RANGE, SIGMA_SPATIAL,
                                 borderType=cv2.BORDER_REFLECT_101)
    err_bil = float(np.abs(ours - theirs).max())
    assert err_joint < 1e-5, f"cross_bilateral differs from jointBilateralFilter by {err_joint}"
    assert err_bil < 1e-5, f"bilateral differs from bilateralFilter by {err_bil}"
    return err_joint, err_bil


def _time(cases, repeats: int) -> dict[str, list[float]]:
    times = {name: [] for name in cases}
    for fn, _ in cases.values():  # warm-up (page faults, thread pools, OpenCV's dispatch)
        fn()
    for _ in range(repeats):
        for name, (fn, _) in cases.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return times


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--threads", type=int, default=2, help="threads for both sides")
    args = ap.parse_args(argv)

    cv2.setNumThreads(args.threads)
    tuning = BilateralTuning(threads=args.threads)  # our tile pool (results do not depend on it)
    image, guide, depth = _inputs(args.size)
    err_joint, err_bil = _check(image, guide, tuning)
    load0 = os.getloadavg()[0]
    cases = _cases(image, guide, depth, tuning)
    times = _time(cases, args.repeats)
    load1 = os.getloadavg()[0]

    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"# {args.size}x{args.size} float32, radius {RADIUS} ({2 * RADIUS + 1}x"
          f"{2 * RADIUS + 1}), sigma_s {SIGMA_SPATIAL}, {args.threads} threads each, "
          f"median of {args.repeats}; OpenCV {cv2.__version__}, NumPy {np.__version__}")
    print(f"# check vs OpenCV: jointBilateralFilter max|diff| {err_joint:.1e}, "
          f"bilateralFilter {err_bil:.1e}; load average {load0:.2f} -> {load1:.2f}")
    print()
    print(f"| {'case':48s} | {'ms':>7s} | {'min ms':>7s} | {'ratio to baseline':>28s} |"
          f" {'target':>6s} |")
    print(f"|{'-' * 50}|{'-' * 9}|{'-' * 9}|{'-' * 30}|{'-' * 8}|")
    failed = []
    for name, (_, base) in cases.items():
        ms = 1e3 * med[name]
        lo = 1e3 * min(times[name])
        if base is None:
            ratio_s, target_s = "(baseline)", ""
        else:
            ratio = med[name] / med[base]
            short = base.split("(")[0].replace("cv2.ximgproc.", "").replace("cv2.", "")
            ratio_s = f"{ratio:5.2f}x {short}"
            target = TARGETS.get(name)
            target_s = f"{target:.1f}x" if target else "-"
            if target and ratio > target:
                failed.append(name)
                target_s += " !"
        print(f"| {name:48s} | {ms:7.1f} | {lo:7.1f} | {ratio_s:>28s} | {target_s:>6s} |")
    if failed:
        print(f"\nover target (on a shared machine, check the load): {', '.join(failed)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
