"""Robust homography: camgeom vs OpenCV on 2000 pairs with 50% outliers and 1 px noise.

Time (median CPU time of repeated runs, per seed, one thread each) and accuracy (mean distance to the true H over the true
inliers' source points), over several seeds, in one run on this machine. Prints a markdown table
and the ratios camgeom / OpenCV; ``--out FILE`` also writes the table there.

    .venv/bin/python benchmarks/bench_homography.py [--seeds 10] [--repeats 9] [--out FILE]
"""

from __future__ import annotations

import argparse
import time

import camgeom as cg
import cv2
import numpy as np
from _timing import emit

H_TRUE = np.array([[0.9, 0.05, 30.0], [-0.08, 1.1, 12.0], [2e-4, -1e-4, 1.0]])
W, H = 800, 640


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


def pairs(seed, n=2000, outliers=0.5, sigma=1.0):
    r = np.random.default_rng(seed)
    src = r.uniform([0, 0], [W, H], (n, 2))
    dst = project(H_TRUE, src) + r.normal(0, sigma, (n, 2))
    out = r.random(n) < outliers
    dst[out] = r.uniform([0, 0], [W, H], (out.sum(), 2))
    return src, dst, ~out


def median_time(fn, repeats):
    """Median CPU time of the process per call: unlike wall time it does not count the time other
    processes hold the cores (the development machines are shared), and with one thread on each
    side it is the time a call costs."""
    fn()  # warm-up
    ts = []
    for _ in range(repeats):
        t = time.process_time()
        fn()
        ts.append(time.process_time() - t)
    return float(np.median(ts))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--threshold", type=float, default=3.0)
    ap.add_argument("--out")
    args = ap.parse_args()
    t = args.threshold
    cv2.setNumThreads(1)  # camgeom's estimator is single-threaded: compare at the same thread count
    methods = {
        "camgeom ransac (MAGSAC++)": lambda s, d, seed: cg.find_homography(s, d, method="ransac", threshold=t, seed=seed).dst_from_src,
        "cv2 RANSAC": lambda s, d, seed: cv2.findHomography(s, d, cv2.RANSAC, t)[0],
        "cv2 USAC_MAGSAC": lambda s, d, seed: cv2.findHomography(s, d, cv2.USAC_MAGSAC, t)[0],
    }
    times = {k: [] for k in methods}
    errs = {k: [] for k in methods}
    lsq = []
    for seed in range(args.seeds):
        src, dst, inl = pairs(seed)
        cv2.setRNGSeed(seed)
        for name, fn in methods.items():
            times[name].append(median_time(lambda: fn(src, dst, seed), args.repeats))
            h = fn(src, dst, seed)
            errs[name].append(np.linalg.norm(project(h, src[inl]) - project(H_TRUE, src[inl]), axis=1).mean())
        h_ls, _ = cv2.findHomography(src[inl], dst[inl], 0)
        lsq.append(np.linalg.norm(project(h_ls, src[inl]) - project(H_TRUE, src[inl]), axis=1).mean())

    ref_t = np.median(times["cv2 RANSAC"])
    ref_m = np.median(times["cv2 USAC_MAGSAC"])
    lines = [
        f"Robust homography, 2000 pairs, 50% outliers, 1 px noise, threshold {t:g} px, {args.seeds} seeds "
        f"(median CPU time per call over seeds, one thread each; mean error on the true inliers "
        f"against the true H).",
        "",
        "| method | time (ms) | calls/s | mean error (px) | time / cv2 RANSAC | time / cv2 MAGSAC |",
        "|---|---|---|---|---|---|",
    ]
    for name in methods:
        tm = np.median(times[name])
        lines.append(f"| {name} | {tm * 1e3:.2f} | {1 / tm:.0f} | {np.mean(errs[name]):.4f} | {tm / ref_t:.2f} | {tm / ref_m:.2f} |")
    lines.append(f"| least squares on the true inliers (reference) | | | {np.mean(lsq):.4f} | | |")
    ours = np.median(times["camgeom ransac (MAGSAC++)"])
    lines += [
        "",
        f"camgeom / cv2 RANSAC time ratio: {ours / ref_t:.2f} (target <= 0.5); "
        f"camgeom / cv2 MAGSAC error ratio: {np.mean(errs['camgeom ransac (MAGSAC++)']) / np.mean(errs['cv2 USAC_MAGSAC']):.3f} (target <= 1)",
    ]
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
