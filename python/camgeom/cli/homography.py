"""``camgeom homography PAIRS.csv`` or ``camgeom homography SRC DST``: estimate dst_from_src from
a file of correspondences, or from two images (features, matches and the robust fit)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

COLUMNS = ("x_src", "y_src", "x_dst", "y_dst")


def read_pairs(path: str) -> tuple[np.ndarray, np.ndarray]:
    """src, dst as (N, 2) float64 from a CSV with a header naming the columns x_src, y_src,
    x_dst, y_dst (in any order; other columns are ignored)."""
    with open(path, newline="") as f:
        header = [h.strip() for h in f.readline().strip().split(",")]
        missing = [c for c in COLUMNS if c not in header]
        if missing:
            raise ValueError(f"{path}: expected a header with columns {', '.join(COLUMNS)}; missing {', '.join(missing)}")
        cols = [header.index(c) for c in COLUMNS]
        data = np.loadtxt(f, delimiter=",", usecols=cols, ndmin=2, dtype=np.float64)
    return data[:, :2].copy(), data[:, 2:].copy()


def write_matrix(path: str, h: np.ndarray) -> None:
    """A plain 3x3 text matrix, rows on lines (like the Oxford dataset's H1to2p files)."""
    np.savetxt(path, h, fmt="%.17g")


def _output(path: str | None, h: np.ndarray) -> None:
    if path:
        from .match import atomic_path, finish

        tmp, path = atomic_path(path)
        write_matrix(tmp, h)
        finish(tmp, path)
    else:
        np.savetxt(sys.stdout, h, fmt="%.17g")


def run(args: argparse.Namespace) -> int:
    from .. import find_homography

    if len(args.inputs) == 2:
        from .match import find_homography_between

        for name in ("confidence", "max_iterations"):
            if getattr(args, name) is not None:
                raise ValueError(f"--{name.replace('_', '-')} applies to a CSV of correspondences")
        _, _, r = find_homography_between(args.inputs[0], args.inputs[1], args.threshold, args.seed)
        _output(args.output, r.dst_from_src)
        return 0
    if len(args.inputs) != 1:
        raise ValueError(f"expected a CSV of correspondences or two images, got {len(args.inputs)} inputs")
    src, dst = read_pairs(args.inputs[0])
    if args.ransac:
        fit = find_homography(src, dst, method="ransac", threshold=args.threshold,
                              confidence=args.confidence, max_iterations=args.max_iterations, seed=args.seed)
    else:
        for name in ("threshold", "confidence", "max_iterations", "seed"):
            if getattr(args, name) is not None:
                raise ValueError(f"--{name.replace('_', '-')} needs --ransac")
        fit = find_homography(src, dst)
    _output(args.output, fit.dst_from_src)
    extra = f", {fit.iterations} iterations, threshold {fit.threshold:g} px" if args.ransac else ""
    print(f"inliers: {fit.num_inliers} / {len(src)}, rms error: {fit.rms_error:.4f} px{extra}", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "homography",
        help="estimate the homography dst_from_src from a CSV of correspondences or two images",
        description="Estimate the homography H mapping source pixels to destination pixels "
        "(x_dst ~ H x_src, pixel (0,0) = centre of the top-left pixel) from a CSV with columns "
        "x_src,y_src,x_dst,y_dst, or from two images directly (SIFT features, ratio-test matches, robust "
        "fit; --ransac is implied). Writes H as a plain 3x3 text matrix (H[2,2] = 1) and prints the "
        "inlier count and RMS transfer error to stderr.",
    )
    p.add_argument("inputs", nargs="+", metavar="PAIRS.csv | SRC DST",
                   help="CSV file with a header x_src,y_src,x_dst,y_dst, or two images (H maps SRC pixels to DST pixels)")
    p.add_argument("-o", "--output", help="write H here (default: standard output)")
    p.add_argument("--ransac", action="store_true", help="robust estimation (outliers present)")
    p.add_argument("--threshold", type=float, help="RANSAC inlier threshold, destination pixels (default 3)")
    p.add_argument("--confidence", type=float, help="RANSAC confidence in (0, 1) (default 0.999)")
    p.add_argument("--max-iterations", type=int, help="RANSAC sample limit (default 10000)")
    p.add_argument("--seed", type=int, help="RANSAC seed (default 0); the same seed gives the same H")
    p.set_defaults(func=run)
