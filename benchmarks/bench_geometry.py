"""Rotation conversions: camgeom's batched calls against cv2.Rodrigues (one call per rotation, it has
no batch form) and scipy's Rotation (batched), same machine, same run.

Usage: python benchmarks/bench_geometry.py [--n N] [--out FILE]
Prints a markdown table of throughputs (rotations per second, medians of repeated runs) and the
ratio camgeom / OpenCV.
"""

from __future__ import annotations

import argparse

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds
from scipy.spatial.transform import Rotation


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=100_000, help="rotations per batch")
    ap.add_argument("--out", help="also write the table to this file")
    args = ap.parse_args()
    n = args.n
    rng = np.random.default_rng(0)
    rv = rng.normal(size=(n, 3))
    R = camgeom.matrix_from_rvec(rv)
    # cv2.Rodrigues is called once per rotation: time a tenth of the batch and scale.
    n_cv = max(n // 10, 1)

    def cv_to_matrix():
        for v in rv[:n_cv]:
            cv2.Rodrigues(v)

    def cv_to_rvec():
        for m in R[:n_cv]:
            cv2.Rodrigues(m)

    rows = []
    for name, cg, cv, sp in [
        (
            "rvec -> R",
            lambda: camgeom.matrix_from_rvec(rv),
            cv_to_matrix,
            lambda: Rotation.from_rotvec(rv).as_matrix(),
        ),
        (
            "R -> rvec (checked)",
            lambda: camgeom.rvec_from_matrix(R),
            cv_to_rvec,
            lambda: Rotation.from_matrix(R).as_rotvec(),
        ),
    ]:
        t_cg = n / median_seconds(cg, 7)
        t_cv = n_cv / median_seconds(cv, 7)
        t_sp = n / median_seconds(sp, 7)
        rows.append((name, t_cg, t_cv, t_sp))

    lines = [
        f"Rotation conversions, {n} rotations per call (rotations/s, median of 7 runs)",
        "",
        "| conversion | camgeom | cv2.Rodrigues (loop) | scipy Rotation | camgeom / OpenCV |",
        "|---|---|---|---|---|",
    ]
    for name, a, b, c in rows:
        lines.append(f"| {name} | {a / 1e6:.2f} M/s | {b / 1e6:.2f} M/s | {c / 1e6:.2f} M/s | {a / b:.1f}x |")
    table = "\n".join(lines)
    emit(table, args.out)


if __name__ == "__main__":
    main()
