"""``camgeom homography PAIRS.csv`` or ``camgeom homography SRC DST``: estimate dst_from_src from
a file of correspondences, or from two images (features, matches and the robust fit)."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from .._files import check_output_folder, format_matrix, read_csv_columns, write_text
from ..errors import EstimationError, InvalidArgumentError
from ._args import ITERATIONS, POSITIVE, SEED, real

COLUMNS = ("x_src", "y_src", "x_dst", "y_dst")

#: Pairs farther than this from a robust fit make a least-squares fit untrustworthy (pixels).
OUTLIER_CHECK_PX = 3.0


def read_pairs(path: str) -> tuple[np.ndarray, np.ndarray]:
    """src, dst as (N, 2) float64 from a CSV with a header naming the columns x_src, y_src,
    x_dst, y_dst (in any order; other columns are ignored)."""
    data = read_csv_columns(path, COLUMNS, what="x_src,y_src,x_dst,y_dst pairs")
    return data[:, :2].copy(), data[:, 2:].copy()


def write_matrix(path: str, h: np.ndarray) -> None:
    """A plain 3x3 text matrix, rows on lines (like the Oxford dataset's H1to2p files), written
    atomically at full precision."""
    write_text(path, format_matrix(h))


def outliers_of_least_squares(src: np.ndarray, dst: np.ndarray) -> tuple[int, int] | None:
    """(outliers, pairs) when a robust fit finds pairs farther than OUTLIER_CHECK_PX from it, which a
    least-squares fit would follow; None when every pair agrees with the robust fit."""
    from .. import find_homography

    if len(src) < 5:
        return None
    try:
        robust = find_homography(src, dst, method="ransac", threshold=OUTLIER_CHECK_PX, seed=0)
    except EstimationError:
        return None
    bad = int(len(src) - robust.num_inliers)
    return (bad, len(src)) if bad > 0 else None


def _output(path: str | None, h: np.ndarray) -> None:
    if path:
        write_matrix(path, h)
    else:
        sys.stdout.write(format_matrix(h))


def run(args: argparse.Namespace) -> int:
    from .. import find_homography

    if args.output:
        check_output_folder(args.output)
    if len(args.inputs) == 2:
        from .match import find_homography_between

        for name in ("confidence", "max_iterations", "keep_outliers"):
            if getattr(args, name) not in (None, False):
                raise InvalidArgumentError(f"--{name.replace('_', '-')} applies to a CSV of correspondences")
        _, _, r = find_homography_between(args.inputs[0], args.inputs[1], args.threshold, args.seed)
        _output(args.output, r.dst_from_src)
        return 0
    if len(args.inputs) != 1:
        raise InvalidArgumentError(f"expected a CSV of correspondences or two images, got {len(args.inputs)} inputs")
    src, dst = read_pairs(args.inputs[0])
    if args.ransac:
        fit = find_homography(
            src, dst, method="ransac", threshold=args.threshold, confidence=args.confidence, max_iterations=args.max_iterations, seed=args.seed
        )
    else:
        for name in ("threshold", "confidence", "max_iterations", "seed"):
            if getattr(args, name) is not None:
                raise InvalidArgumentError(f"--{name.replace('_', '-')} needs --ransac")
        bad = outliers_of_least_squares(src, dst)
        if bad is not None and not args.keep_outliers:
            raise InvalidArgumentError(
                f"{bad[0]} of {bad[1]} pairs are more than {OUTLIER_CHECK_PX:g} px from a robust fit: a least-squares "
                "homography would follow these outliers. Use --ransac (or --keep-outliers to fit every pair anyway)"
            )
        fit = find_homography(src, dst)
        if bad is not None:
            print(f"warning: {bad[0]} of {bad[1]} pairs are outliers of a robust fit; fitted anyway (--keep-outliers)", file=sys.stderr)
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
    p.add_argument(
        "inputs",
        nargs="+",
        metavar="PAIRS.csv | SRC DST",
        help="CSV file with a header x_src,y_src,x_dst,y_dst, or two images (H maps SRC pixels to DST pixels)",
    )
    p.add_argument("-o", "--output", help="write H here (default: standard output)")
    p.add_argument("--ransac", action="store_true", help="robust estimation (outliers present)")
    p.add_argument(
        "--keep-outliers", action="store_true", help="without --ransac, fit every pair even when some are outliers of a robust fit (refused otherwise)"
    )
    p.add_argument("--threshold", type=POSITIVE, help="RANSAC inlier threshold, destination pixels (default 3)")
    p.add_argument("--confidence", type=real(0.0, 1.0, open_lo=True, open_hi=True), help="RANSAC confidence in (0, 1) (default 0.999)")
    p.add_argument("--max-iterations", type=ITERATIONS, help="RANSAC sample limit (default 10000)")
    p.add_argument("--seed", type=SEED, help="RANSAC seed (default 0); the same seed gives the same H")
    p.set_defaults(func=run)
