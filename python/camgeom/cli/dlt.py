"""``camgeom calibrate-dlt``: a camera from image-world point pairs (chapter section 5.2).

The CSV has one row per pair with the columns u, v (pixels; (0, 0) = centre of the top-left pixel)
and X, Y, Z (world units), found by header name; at least 6 pairs, not all on one plane. The DLT
(Hartley-normalised) gives M, decomposed into the chapter's ten parameters, then refined by
Levenberg-Marquardt on the reprojection error; each parameter is printed with its standard
deviation, and the camera is written to a camera file (.json, .yaml, or COLMAP .txt).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from .._files import read_csv_columns
from ._args import ITERATIONS

COLUMNS = ("u", "v", "X", "Y", "Z")


def read_pairs(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(world points (N, 3), pixels (N, 2)) from the CSV described above."""
    table = read_csv_columns(path, COLUMNS, what="u,v,X,Y,Z pairs")
    return np.ascontiguousarray(table[:, 2:5]), np.ascontiguousarray(table[:, 0:2])


def _run(args: argparse.Namespace) -> int:
    from .. import Intrinsics, PinholeCamera, calibrate_dlt
    from ..camera_io import CameraFile, write_camera

    world, pixels = read_pairs(args.pairs)
    cal = calibrate_dlt(world, pixels, distortion=args.distortion, max_iterations=args.max_iterations)
    print(f"{len(world)} pairs, {cal.iterations} iterations, RMS reprojection error {cal.rms:.5f} px")
    print("chapter parameters (value +- 1 std):")
    for name, value in cal.chapter.items():
        print(f"  {name:>6} {value: .9g} +- {cal.chapter_std.get(name, float('nan')):.3g}")
    if args.distortion:
        print("distortion (k1, k2, p1, p2, k3): " + ", ".join(f"{v:.6g}" for v in cal.dist))
    if args.output:
        cam = PinholeCamera(Intrinsics.from_matrix(cal.K), distortion=cal.dist, R=cal.R, T=cal.T)
        write_camera(args.output, CameraFile(cam), drop_pose=args.drop_pose)
        print(f"wrote {args.output}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate-dlt",
        help="calibrate a camera from image-world point pairs (DLT + LM)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("pairs", help="CSV with columns " + ", ".join(COLUMNS))
    p.add_argument("-o", "--output", help="camera file to write (.json keeps the pose; .yaml/.txt need --drop-pose)")
    p.add_argument("--distortion", type=int, default=0, choices=[0, 2, 4, 5], help="Brown-Conrady terms to estimate: 0, 2 (k1, k2), 4 (+ p1, p2), 5 (+ k3)")
    p.add_argument("--max-iterations", type=ITERATIONS, default=100)
    p.add_argument("--drop-pose", action="store_true", help="write intrinsics only (OpenCV YAML, COLMAP)")
    p.set_defaults(func=_run)
