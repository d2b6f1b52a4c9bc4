"""``camgeom calibrate``: planar calibration from a CSV of corners (or images), with a report.

The CSV has the columns of Bouguet's toolbox export: image, index, x_px, y_px, X_mm, Y_mm, Z_mm
(one row per corner; (0, 0) = centre of the top-left pixel; board points with Z = 0).

With --images, the board (--pattern: a checkerboard, a symmetric or asymmetric circle grid, or a
ChArUco board) is detected in each image (several at once); the corners (or circle centres) found
are written to OUTDIR/corners.csv (that CSV), report.md names each view by its file and lists the
images not used with the reason, and --overlays draws the corners on each image. A ChArUco board
(--board COLSxROWS squares, --square, --marker, --dictionary as cv2.aruco.CharucoBoard) may be
partly outside a view: each view gives the corners it shows, known by their ids.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from .. import _camgeom
from .._files import read_text
from ..boards import CSV_COLUMNS as COLUMNS
from ..boards import DEFAULT_DICTIONARY, PATTERNS
from ..errors import InvalidArgumentError
from ._args import ITERATIONS, POSITIVE, THREADS, add_max_image_pixels, pair


def read_corners_csv(path: str | Path) -> tuple[list[str], list[np.ndarray], list[np.ndarray]]:
    """(view names, board points per view (N, 3), pixels per view (N, 2)) in file order."""
    import io

    reader = csv.DictReader(io.StringIO(read_text(path), newline=""))
    missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise InvalidArgumentError(f"--corners: {path} lacks the columns {', '.join(missing)} (expected {', '.join(COLUMNS)})")
    views: dict[str, list[list[float]]] = {}
    try:
        for line, row in enumerate(reader, start=2):
            try:
                values = [float(row[c]) for c in COLUMNS[2:]]
            except (TypeError, ValueError):
                raise InvalidArgumentError(f"--corners: {path}, line {line}: expected numbers in columns {', '.join(COLUMNS[2:])}") from None
            if not all(np.isfinite(values)):
                raise InvalidArgumentError(f"--corners: {path}, line {line}: expected finite numbers")
            views.setdefault(row["image"], []).append(values)
    except csv.Error as e:
        raise InvalidArgumentError(f"--corners: {path}, line {reader.line_num}: {e}") from None
    if not views:
        raise InvalidArgumentError(f"--corners: {path} holds no corners")
    arrays = [np.asarray(v) for v in views.values()]
    return list(views), [a[:, 2:5] for a in arrays], [a[:, 0:2] for a in arrays]


class ProgressBar:
    """A one-line text bar on stderr: Levenberg-Marquardt iteration and RMS error."""

    def __init__(self, total: int | None, stream=None, width: int = 30):
        self.total, self.stream, self.width = total, stream or sys.stderr, width

    def __call__(self, iteration: int, rms: float) -> None:
        # Without a limit given, no bar: the iterations needed are not known in advance.
        bar = ""
        if self.total:
            done = int(self.width * min(iteration, self.total) / self.total)
            bar = f"[{'#' * done}{'.' * (self.width - done)}] "
        self.stream.write(f"\rcalibrating {bar}iteration {iteration:3d}  rms {rms:.5f} px")
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


def _run(args: argparse.Namespace) -> int:
    from ..calib_report import write_report

    failures: dict[str, str] | None = None
    if args.images:
        views, obj, img, size, failures = _views_from_images(args)
        if args.image_size is not None and tuple(args.image_size) != tuple(size):
            raise InvalidArgumentError(f"--image-size: {args.image_size[0]}x{args.image_size[1]} was given, but the images are {size[0]}x{size[1]}")
        args.image_size = size
    elif args.corners:
        if args.image_size is None:
            raise InvalidArgumentError("--image-size WxH is needed with --corners (the CSV does not hold the image size)")
        views, obj, img = read_corners_csv(args.corners)
    else:
        raise InvalidArgumentError("give --corners CSV, or --images GLOB with --board COLSxROWS and --square SIZE")
    names = _camgeom.Camera.param_names(args.model)
    fixed = None
    if args.fix is not None:
        fixed = [n.strip() for n in args.fix.split(",") if n.strip()]
    elif args.estimate_k3 or args.fix_tangential:
        fixed = ["k3"] if args.model.upper() == "OPENCV5" else []
        if args.estimate_k3:
            fixed = [n for n in fixed if n != "k3"]
        if args.fix_tangential:
            if "p1" not in names:
                raise InvalidArgumentError(f"--fix-tangential: the {args.model} model has no tangential coefficients p1, p2")
            fixed += ["p1", "p2"]
    bar = None if args.quiet else ProgressBar(args.max_iterations)
    try:
        cal = _camgeom.calibrate_planar(
            obj,
            img,
            args.image_size,
            model=args.model,
            fix_aspect_ratio=args.fix_aspect_ratio,
            fix_principal_point=args.fix_principal_point,
            fix_skew=not args.estimate_skew,
            fixed=fixed,
            reject_outliers=args.reject_outliers,
            max_iterations=args.max_iterations,
            progress=bar,
        )
    finally:
        if bar is not None:
            bar.close()
    files = write_report(cal, obj, img, args.output, view_names=views, failures=failures)
    values = cal.camera.parameters()
    shown = ", ".join(f"{n} {values[n]:.5f} +- {3 * cal.std[n]:.5f}" for n in cal.parameter_names[:4] if n in values)
    print(f"{len(views)} views, {cal.model}: {shown} (3 std); rms {cal.rms:.5f} px")
    if cal.undetermined:
        print(
            f"warning: these views do not tell apart {', '.join(cal.undetermined)}: their values are not meaningful "
            "(the camera still projects the views' field); hold some with --fix",
            file=sys.stderr,
        )
    rejected = [views[i] for i in np.flatnonzero(~cal.views_used)]
    if rejected:
        print(f"rejected views (outliers, refitted without them): {', '.join(rejected)}")
    used = [views[i] for i in np.flatnonzero(cal.views_used)]
    outliers = [used[i] for i in np.flatnonzero(cal.view_outliers)]
    if outliers:
        print(f"outlier views: {', '.join(outliers)}")
    print(f"report: {files['report']}")
    return 0


def _views_from_images(args: argparse.Namespace):
    import glob

    from ..boards import detect_boards, print_progress, write_corners_csv

    if args.board is None or args.square is None:
        raise InvalidArgumentError("--images needs --board COLSxROWS (inner corners, circles, or ChArUco squares) and --square SIZE")
    if args.pattern == "charuco" and args.marker is None:
        raise InvalidArgumentError("--pattern charuco needs --marker SIZE (the markers' side, in the unit of --square)")
    paths = sorted({p for pattern in args.images for p in glob.glob(pattern)})
    if not paths:
        raise InvalidArgumentError(f"--images: no file matches {' '.join(args.images)}")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    views = detect_boards(
        paths,
        args.board,
        args.square,
        progress=None if args.quiet else print_progress,
        max_pixels=args.max_image_pixels,
        threads=args.threads or None,
        overlay_dir=out / "boards" if args.overlays else None,
        pattern=args.pattern,
        marker=args.marker,
        dictionary=args.dictionary,
        legacy=args.legacy_charuco,
        marker_origin=args.marker_origin,
    )
    print(f"board found in {len(views.names)} of {len(paths)} images")
    for name, reason in views.failures.items():
        print(f"  {name}: {reason}")
    if views.names:
        # The corners found, for another run with --corners (or another tool).
        write_corners_csv(out / "corners.csv", views)
    if views.image_size is None or len(views.names) < 2:
        raise InvalidArgumentError(f"--images: the board was found in {len(views.names)} image(s); calibration needs at least 2")
    return views.names, views.object_points, views.image_points, views.image_size, views.failures


def register(sub) -> None:
    p = sub.add_parser(
        "calibrate",
        help="calibrate a camera from checkerboard corners (planar, Zhang + LM)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--corners", metavar="CSV", help="corners with columns " + ", ".join(COLUMNS))
    p.add_argument("--images", metavar="GLOB", nargs="+", help="image files or globs to detect the board in")
    p.add_argument(
        "--pattern",
        choices=PATTERNS,
        default="checkerboard",
        help="with --images: the board (default checkerboard; circles: a symmetric circle grid, acircles: an asymmetric one, as cv2.findCirclesGrid; "
        "charuco: a ChArUco board, as cv2.aruco.CharucoBoard, partial views used)",
    )
    p.add_argument(
        "--board",
        metavar="COLSxROWS",
        type=pair("inner corners"),
        help="inner corners of the board (circles per row x rows for circle grids, squares for ChArUco boards)",
    )
    p.add_argument("--square", metavar="MM", type=POSITIVE, help="square size (circle spacing for circle grids)")
    p.add_argument("--marker", metavar="MM", type=POSITIVE, help="with --pattern charuco: the markers' side (as --square)")
    p.add_argument(
        "--dictionary",
        metavar="NAME",
        default=DEFAULT_DICTIONARY,
        help=f"with --pattern charuco: the markers' ArUco dictionary (default {DEFAULT_DICTIONARY}; any of camgeom.aruco_dictionaries())",
    )
    p.add_argument(
        "--legacy-charuco",
        action="store_true",
        help="with --pattern charuco: a board printed by OpenCV before 4.6 with an even number of rows (setLegacyPattern(True): the top-left square white)",
    )
    p.add_argument(
        "--marker-origin",
        metavar="COLxROW",
        type=pair("marker origin", minimum=0),
        help="with --pattern checkerboard: the board carries OpenCV's marker (three dots in an L, findChessboardCornersSB's CALIB_CB_MARKER; "
        "partial views used) and this is its origin corner among the --board inner corners, in the marker's frame "
        "(gen_pattern.py -c C -r R -m x y x y-1 x+1 y: --board (C-1)x(R-1) --marker-origin (x-1)x(R-2-y))",
    )
    p.add_argument(
        "--overlays", action="store_true", help="with --images: write OUTDIR/boards/<image>.png, each image with the corners found drawn (or why not)"
    )
    p.add_argument("--threads", type=THREADS, default=0, help="with --images: images detected at once (0 = one per core)")
    add_max_image_pixels(p)
    p.add_argument("--image-size", metavar="WxH", type=pair("image size"), help="image size in pixels")
    p.add_argument("-o", "--output", metavar="OUTDIR", required=True, help="folder for the report and camera files")
    p.add_argument(
        "--model",
        default="OPENCV5",
        metavar="NAME",
        help="camera model to fit (default OPENCV5: k1, k2, p1, p2, k3); e.g. OPENCV_FISHEYE, FULL_OPENCV, "
        "DOUBLE_SPHERE, EUCM (any name of camgeom.Camera.models())",
    )
    p.add_argument("--fix", metavar="NAMES", help="comma-separated lens coefficients to hold (default: k3 for OPENCV5)")
    p.add_argument("--reject-outliers", action="store_true", help="drop the outlier corners and views and refit")
    p.add_argument("--fix-aspect-ratio", action="store_true", help="hold fx = fy")
    p.add_argument("--fix-principal-point", action="store_true", help="hold the principal point at the image centre")
    p.add_argument("--fix-tangential", action="store_true", help="hold p1 = p2 = 0")
    p.add_argument("--estimate-skew", action="store_true", help="estimate the skew (held at 0 by default)")
    p.add_argument("--estimate-k3", action="store_true", help="estimate k3 (held at 0 by default)")
    p.add_argument("--max-iterations", type=ITERATIONS, help="Levenberg-Marquardt iterations at most (default: calibrate_planar's)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)
