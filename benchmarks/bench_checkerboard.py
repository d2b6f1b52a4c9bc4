"""Checkerboard detection: camgeom.find_checkerboard vs cv2.findChessboardCorners (+ cornerSubPix).

Two workloads, each run by both in the same process: Bouguet's 20 calibration images (640 x 480,
12 x 13 inner corners, no white margin: OpenCV finds few of them, so its time there is mostly a
failing search) and a synthetic 9 x 6 board with a white margin that both find. Prints a markdown
table of images per second (median of repeated runs), the ratio camgeom / OpenCV, and how many
boards each found; `--out FILE` also writes it.

    .venv/bin/python benchmarks/bench_checkerboard.py [--repeat 5] [--out FILE]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

import camgeom
from _timing import emit

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "bouguet_calib_example"


def synthetic_board(cols=9, rows=6, square=40, margin=40):
    h = (rows + 1) * square + 2 * margin
    w = (cols + 1) * square + 2 * margin
    yy, xx = np.mgrid[0:h, 0:w]
    bx, by = (xx - margin) // square, (yy - margin) // square
    inside = (bx >= 0) & (bx <= cols) & (by >= 0) & (by <= rows)
    img = np.where(inside & ((bx + by) % 2 == 0), 30, 220).astype(np.uint8)
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    dst = np.float32([[30, 40], [w + 60, 10], [w + 20, h + 50], [10, h + 20]])
    warped = cv2.warpPerspective(img, cv2.getPerspectiveTransform(src, dst), (w + 100, h + 80), borderValue=220)
    return cv2.GaussianBlur(warped, (0, 0), 1.0)


def opencv(img, pattern):
    ok, corners = cv2.findChessboardCorners(img, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        cv2.cornerSubPix(img, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001))
    return bool(ok)


def ours(img, pattern):
    return camgeom.find_checkerboard(img, pattern).found


def timed(fn, images, pattern, repeat):
    runs, found = [], 0
    for _ in range(repeat):
        t = time.perf_counter()
        found = sum(fn(im, pattern) for im in images)
        runs.append(time.perf_counter() - t)
    return len(images) / statistics.median(runs), found


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out")
    args = ap.parse_args()
    workloads = [("synthetic 9x6 board (both find it)", [synthetic_board()], (9, 6))]
    if DATA.exists():
        bouguet = [np.asarray(Image.open(DATA / f"Image{k}.tif").convert("L")) for k in range(1, 21)]
        workloads.append(("Bouguet Image1..20, 12x13", bouguet, (12, 13)))
    lines = [
        f"cv2 {cv2.__version__}, camgeom {camgeom.__version__}, median of {args.repeat} runs",
        "",
        "| workload | camgeom images/s | OpenCV images/s | ratio camgeom/OpenCV | found camgeom | found OpenCV |",
        "|---|---|---|---|---|---|",
    ]
    for name, images, pattern in workloads:
        ours_rate, ours_found = timed(ours, images, pattern, args.repeat)
        cv_rate, cv_found = timed(opencv, images, pattern, args.repeat)
        lines.append(
            f"| {name} | {ours_rate:.1f} | {cv_rate:.1f} | {ours_rate / cv_rate:.2f} | "
            f"{ours_found}/{len(images)} | {cv_found}/{len(images)} |"
        )
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
