"""Features: camgeom against OpenCV on graf img1 (800x640) in one run.

Detection + description (cv2.SIFT_create().detectAndCompute) at 1 and 2 threads, brute-force
2-NN matching (cv2.BFMatcher.knnMatch) of graf img1 against img3, and images to homography end
to end (OpenCV: SIFT on both, ratio test, USAC_MAGSAC). Medians of alternated runs; ``--out``
writes the table.

    .venv/bin/python benchmarks/bench_features.py [--repeat 7] [--out FILE]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import camgeom as cg
import cv2
import numpy as np
from _timing import emit, median_seconds_alternated

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "graf"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out")
    args = ap.parse_args()
    a = cv2.cvtColor(cv2.imread(str(DATA / "img1.png")), cv2.COLOR_BGR2RGB)
    b = cv2.cvtColor(cv2.imread(str(DATA / "img3.png")), cv2.COLOR_BGR2RGB)
    ga, gb = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), cv2.cvtColor(b, cv2.COLOR_RGB2GRAY)
    sift = cv2.SIFT_create()
    rows = []
    for threads in (1, 2):
        cv2.setNumThreads(threads)
        n_ours = len(cg.detect_features(ga, threads=threads))
        n_cv = len(sift.detect(ga, None))
        t_ours, t_cv = median_seconds_alternated(lambda: cg.detect_features(ga, threads=threads), lambda: sift.detectAndCompute(ga, None), args.repeat)
        rows.append((f"SIFT detect + describe, {threads} thread{'s' if threads > 1 else ''} ({n_ours} / {n_cv} keypoints)", t_ours, t_cv))

        fa, fb = cg.detect_features(ga), cg.detect_features(gb)
        da, db = fa.descriptors, fb.descriptors
        fda, fdb = da.astype(np.float32), db.astype(np.float32)
        bf = cv2.BFMatcher(cv2.NORM_L2)
        t_ours, t_cv = median_seconds_alternated(
            lambda: cg.knn_match(da, db, 2, index="brute", threads=threads), lambda: bf.knnMatch(fda, fdb, k=2), args.repeat
        )
        rows.append((f"2-NN brute force {len(da)} x {len(db)}, {threads} thread{'s' if threads > 1 else ''}", t_ours, t_cv))

        def opencv_pipeline() -> None:
            ka, xa = sift.detectAndCompute(ga, None)
            kb, xb = sift.detectAndCompute(gb, None)
            good = [m for m, n in bf.knnMatch(xa, xb, k=2) if m.distance < 0.8 * n.distance]
            src = np.array([ka[m.queryIdx].pt for m in good])
            dst = np.array([kb[m.trainIdx].pt for m in good])
            cv2.findHomography(src, dst, cv2.USAC_MAGSAC, 3.0)

        t_ours, t_cv = median_seconds_alternated(lambda: cg.homography_from_images(a, b, threads=threads), opencv_pipeline, max(3, args.repeat // 2))
        rows.append((f"images to homography (graf 1 -> 3), {threads} thread{'s' if threads > 1 else ''}", t_ours, t_cv))
    lines = [
        "Features on graf img1/img3 (800x640), medians of alternated runs, OpenCV at the same thread count",
        "",
        "| job | camgeom (ms) | OpenCV (ms) | speed camgeom / OpenCV |",
        "|---|---|---|---|",
    ]
    for name, t_ours, t_cv in rows:
        lines.append(f"| {name} | {t_ours * 1e3:.1f} | {t_cv * 1e3:.1f} | {t_cv / t_ours:.2f}x |")
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
