"""Checkerboard detection: camgeom.find_checkerboard vs cv2.findChessboardCorners (+ cornerSubPix,
as a calibration uses it) and cv2.findChessboardCornersSB, on the same images in the same run.

Workloads: OpenCV's 13 sample chessboards (640 x 480, 9 x 6), Bouguet's 20 calibration images
(640 x 480, 12 x 13, no white margin: OpenCV's classic detector finds few of them, so its time
there is mostly a failing search), 12 synthetic scenes (tests/board_scenes.py: pinhole, barrel and
fisheye lenses, tilt, blur, uneven light, noise) and the 6 graffiti photographs, which hold no
board (the time to refuse). Prints a markdown table of milliseconds per image (median of repeated
runs), the ratios camgeom / OpenCV of throughputs and how many boards each found, and the speed-up
of `detect_boards` over image files from detecting several at once; `--out FILE` also writes it.
Circle grids: camgeom.find_circle_grid vs cv2.findCirclesGrid on 12 synthetic scenes of each
pattern (tests/board_scenes.py: symmetric 7 x 5, asymmetric 4 x 11). Boards with OpenCV's marker:
camgeom.find_marked_checkerboard vs cv2.findChessboardCornersSB(CALIB_CB_MARKER | CALIB_CB_LARGER) on
the 6 views of tests/test_checkerboard_marker.py.

    .venv/bin/python benchmarks/bench_checkerboard.py [--repeat 5] [--out FILE]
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
from PIL import Image

HERE = Path(__file__).resolve().parent
DATA = Path(os.environ.get("CAMGEOM_SHARED_DATA", HERE.parents[1] / "shared" / "data"))
sys.path.insert(0, str(HERE.parent / "tests"))


def gray(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("L"))


def ours(img, pattern):
    return camgeom.find_checkerboard(img, pattern).found


def classic(img, pattern):
    ok, corners = cv2.findChessboardCorners(img, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        cv2.cornerSubPix(img, corners, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001))
    return bool(ok)


def sector_based(img, pattern):
    ok, _ = cv2.findChessboardCornersSB(img, pattern)
    return bool(ok)


def workloads():
    out = []
    samples = sorted((DATA / "opencv_chessboards").glob("right*.jpg"))
    if samples:
        out.append(("OpenCV samples right*.jpg, 9x6", [gray(p) for p in samples], (9, 6)))
    bouguet = DATA / "bouguet_calib_example"
    if bouguet.exists():
        out.append(("Bouguet Image1..20, 12x13", [gray(bouguet / f"Image{k}.tif") for k in range(1, 21)], (12, 13)))
    from board_scenes import PATTERN, scene

    out.append(("synthetic scenes (lens, tilt, blur, light, noise), 9x6", [scene(s).image for s in range(12)], PATTERN))
    graf = sorted((DATA / "graf").glob("img*.png"))
    if graf:
        out.append(("graffiti photographs, no board, 9x6", [gray(p) for p in graf], (9, 6)))
    return out


def per_image_ms(fn, images, pattern, repeat):
    found = sum(fn(im, pattern) for im in images)
    seconds = median_seconds(lambda: [fn(im, pattern) for im in images], repeat)
    return 1e3 * seconds / len(images), found


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out")
    args = ap.parse_args()
    lines = [
        f"cv2 {cv2.__version__}, camgeom {camgeom.__version__}, {os.cpu_count()} CPUs, median of {args.repeat} runs; "
        "ms per image, ratios of throughput (above 1: camgeom faster)",
        "",
        "| workload | camgeom ms | findChessboardCorners ms | SB ms | camgeom / classic | camgeom / SB | found camgeom | found classic | found SB |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, images, pattern in workloads():
        (a, fa), (b, fb), (c, fc) = (per_image_ms(f, images, pattern, args.repeat) for f in (ours, classic, sector_based))
        n = len(images)
        lines.append(f"| {name} | {a:.1f} | {b:.1f} | {c:.1f} | {b / a:.2f} | {c / a:.2f} | {fa}/{n} | {fb}/{n} | {fc}/{n} |")
    from board_scenes import CIRCLE_PATTERNS, circle_scene

    lines += [
        "",
        "| circle grids (synthetic scenes) | camgeom ms | findCirclesGrid ms | camgeom / OpenCV | found camgeom | found OpenCV |",
        "|---|---|---|---|---|---|",
    ]
    for asym in (False, True):
        pattern = CIRCLE_PATTERNS[asym]
        images = [circle_scene(s, asym).image for s in range(12)]
        flags = cv2.CALIB_CB_ASYMMETRIC_GRID if asym else cv2.CALIB_CB_SYMMETRIC_GRID

        def cg(img, pattern, asym=asym):
            return camgeom.find_circle_grid(img, pattern, asymmetric=asym).found

        def cv(img, pattern, flags=flags):
            return bool(cv2.findCirclesGrid(img, pattern, flags=flags)[0])

        (a, fa), (b, fb) = (per_image_ms(f, images, pattern, args.repeat) for f in (cg, cv))
        name = f"{'asymmetric' if asym else 'symmetric'} {pattern[0]}x{pattern[1]}"
        lines.append(f"| {name} | {a:.1f} | {b:.1f} | {b / a:.2f} | {fa}/{len(images)} | {fb}/{len(images)} |")
    from test_checkerboard_marker import VIEWS, rendered

    def marked(img, pattern):
        return camgeom.find_marked_checkerboard(img).found

    def marked_sb(img, pattern):
        return bool(cv2.findChessboardCornersSB(img, pattern, flags=cv2.CALIB_CB_MARKER | cv2.CALIB_CB_LARGER)[0])

    images = [rendered(name) for name in VIEWS]
    (a, fa), (c, fc) = (per_image_ms(f, images, (4, 4), args.repeat) for f in (marked, marked_sb))
    lines += [
        "",
        "| boards with OpenCV's marker (tests/test_checkerboard_marker.py) | camgeom ms | SB (MARKER, LARGER) ms | camgeom / SB | found camgeom | found SB |",
        "|---|---|---|---|---|---|",
        f"| 6 views, 640 x 480, turned, oblique, partial | {a:.1f} | {c:.1f} | {c / a:.2f} | {fa}/{len(images)} | {fc}/{len(images)} |",
    ]
    files = [DATA / "bouguet_calib_example" / f"Image{k}.tif" for k in range(1, 26)]
    if all(f.exists() for f in files):
        from camgeom.boards import detect_boards

        t1 = median_seconds(lambda: detect_boards(files, (12, 13), 30.0, threads=1), args.repeat)
        tn = median_seconds(lambda: detect_boards(files, (12, 13), 30.0), args.repeat)
        lines += [
            "",
            f"detect_boards over Bouguet's 25 files (read + detect): {1e3 * t1:.0f} ms with 1 thread, {1e3 * tn:.0f} ms with one per CPU ({t1 / tn:.2f}x)",
        ]
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
