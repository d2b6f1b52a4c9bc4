"""ArUco markers and ChArUco boards: camgeom.detect_markers / detect_charuco vs
cv2.aruco.ArucoDetector.detectMarkers (CORNER_REFINE_SUBPIX) / CharucoDetector.detectBoard, on the
same images in the same run.

Workload: 12 views (640 x 480) of a 7 x 5 ChArUco board (DICT_4X4_50, markers 0.7 of a square)
rendered by tests/charuco_scenes.py: turned, in perspective, through barrel lenses, blurred, noisy,
some half outside the view. Prints a markdown table of milliseconds per image (median of repeated
runs), the ratio of throughputs (above 1: camgeom faster), what each found and the median and
largest corner errors against the rendered truth; `--out FILE` also writes it.

    .venv/bin/python benchmarks/bench_charuco.py [--repeat 5] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))

import charuco_scenes as cs  # noqa: E402


def scenes():
    b = cs.board()
    out = []
    for s in range(12):
        H = cs.homography((640, 480), (7, 5), angle=0.3 * s - 1.5, tilt=(2e-4 * (s % 3 - 1), 1.5e-4 * (s % 2)), shift=(0.0 if s % 4 else 230.0, 0.0))
        out.append(cs.render(b, H=H, k=-0.1 * (s % 3), blur=0.6 * (s % 2), noise=2.0 * (s % 3), seed=s))
    return b, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out")
    args = ap.parse_args()
    b, views = scenes()
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    aruco = cv2.aruco.ArucoDetector(b.getDictionary(), params)
    charuco = cv2.aruco.CharucoDetector(b)
    images = [v[0] for v in views]

    def errors(found):
        e = np.concatenate([np.linalg.norm(np.asarray(c).reshape(-1, 2) - t, axis=1) for c, t in found if len(c)])
        return f"{np.median(e):.3f} / {e.max():.3f}"

    rows = []
    ours_m = [camgeom.detect_markers(im) for im in images]
    cv_m = [aruco.detectMarkers(im) for im in images]
    m_truth = [v[2] for v in views]
    ours_err = errors([(c, t[i].reshape(-1, 2)) for (i, c), t in zip(ours_m, m_truth)])
    cv_err = errors([(np.asarray(c).reshape(-1, 2), t[np.ravel(i)].reshape(-1, 2)) for (c, i, _), t in zip(cv_m, m_truth) if i is not None])
    a = median_seconds(lambda: [camgeom.detect_markers(im) for im in images], args.repeat) / len(images)
    o = median_seconds(lambda: [aruco.detectMarkers(im) for im in images], args.repeat) / len(images)
    n_ours = sum(len(i) for i, _ in ours_m)
    n_cv = sum(0 if i is None else len(i) for _, i, _ in cv_m)
    rows.append(f"| markers (detectMarkers, SUBPIX) | {1e3 * a:.1f} | {1e3 * o:.1f} | {o / a:.2f} | {n_ours} | {n_cv} | {ours_err} | {cv_err} |")

    ours_c = [camgeom.detect_charuco(im, (7, 5), 0.7) for im in images]
    cv_c = [charuco.detectBoard(im) for im in images]
    c_truth = [v[1] for v in views]
    ours_err = errors([(c, t[i]) for (i, c, _, _), t in zip(ours_c, c_truth)])
    cv_err = errors([(c.reshape(-1, 2), t[i.ravel()]) for (c, i, _, _), t in zip(cv_c, c_truth) if i is not None])
    a = median_seconds(lambda: [camgeom.detect_charuco(im, (7, 5), 0.7) for im in images], args.repeat) / len(images)
    o = median_seconds(lambda: [charuco.detectBoard(im) for im in images], args.repeat) / len(images)
    n_ours = sum(len(r[0]) for r in ours_c)
    n_cv = sum(0 if r[1] is None else len(r[1]) for r in cv_c)
    rows.append(f"| ChArUco corners (detectBoard) | {1e3 * a:.1f} | {1e3 * o:.1f} | {o / a:.2f} | {n_ours} | {n_cv} | {ours_err} | {cv_err} |")
    lines = [
        f"cv2 {cv2.__version__}, camgeom {camgeom.__version__}, {os.cpu_count()} CPUs, median of {args.repeat} runs; "
        "12 rendered 640 x 480 views of a 7 x 5 ChArUco board (DICT_4X4_50); ms per image, ratio of throughput (above 1: camgeom faster); "
        "found: markers or corners over all views; error: median / largest px against the rendered truth",
        "",
        "| workload | camgeom ms | OpenCV ms | camgeom / OpenCV | found camgeom | found OpenCV | error camgeom | error OpenCV |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
