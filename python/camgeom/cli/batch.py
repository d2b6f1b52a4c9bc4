"""``camgeom batch``: jobs over collections of images as Dask graphs (``camgeom.batch``):
undistortion and board detection per file, SIFT features per file, matches between candidate
pairs, with a per-file and per-pair report."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from .._files import check_output_folder, write_text
from ..errors import InvalidArgumentError
from ._args import POSITIVE, SEED, THREADS, add_max_image_pixels, integer, pair, real
from .undistort import add_undistort_options


def _where(p: argparse.ArgumentParser) -> None:
    """Where the graph runs: threads here (default), a local cluster or a scheduler."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="run on this Dask scheduler (tcp://host:8786); workers need the files at the same paths")
    where.add_argument("--workers", type=integer(1, 4096), help="run on a local cluster of this many worker processes")
    where.add_argument("--threads", type=THREADS, help="threads of this process (default: all cores)")
    p.add_argument("--report", metavar="REPORT.md", help="write the per-file (and per-pair) report here as Markdown")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_max_image_pixels(p)


def _max_features(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-features", type=integer(1, 10**7), help="keep at most this many features per image, the strongest")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "batch",
        help="undistortion, boards, features and matches across a collection of images, on Dask",
        description="Jobs over many image files as one Dask graph, on threads, a local cluster (--workers) or a "
        "cluster (--scheduler). A file or pair that fails is reported with its reason and the run goes on.",
    )
    jobs = p.add_subparsers(dest="job", metavar="JOB")
    jobs.required = True
    u = jobs.add_parser(
        "undistort",
        help="undistort every image with a camera file, a task per image",
        description="Undistort each IMAGE taken with the camera in CAMERA_FILE (camgeom JSON, OpenCV YAML or COLMAP "
        "cameras.txt) onto one ideal pinhole camera (its K is printed; '--keep all' keeps every source pixel, "
        "'--keep valid' only pixels that have a source) and write it to OUTDIR under the same name.",
    )
    add_undistort_options(u, "input images (PNG, TIFF, JPEG...), all of one size")
    _where(u)
    u.set_defaults(func=run_undistort)
    b = jobs.add_parser(
        "boards",
        help="detect a board in every image; the corners CSV 'camgeom calibrate --corners' reads",
        description="Detect the board (a checkerboard's inner corners, or a circle grid's circles) in each IMAGE and "
        "write the corners of the views found as CSV (image, index, x_px, y_px, X_mm, Y_mm, Z_mm; pixels with (0,0) "
        "the centre of the top-left pixel, board points in the unit of --square), the input of 'camgeom calibrate "
        "--corners'. An image without the board is reported with its reason.",
    )
    b.add_argument("images", nargs="+", metavar="IMAGE", help="input images (PNG, TIFF, JPEG...)")
    b.add_argument("--pattern", choices=("checkerboard", "circles", "acircles"), default="checkerboard", help="the board (default checkerboard)")
    b.add_argument("--board", required=True, metavar="COLSxROWS", type=pair("inner corners"), help="inner corners (circles per row x rows for circle grids)")
    b.add_argument("--square", required=True, metavar="MM", type=POSITIVE, help="square size (circle spacing for circle grids)")
    b.add_argument("-o", "--output", required=True, metavar="CORNERS.csv", help="corners CSV")
    _where(b)
    b.set_defaults(func=run_boards)
    f = jobs.add_parser(
        "features",
        help="SIFT features of every image, one .features.npz per image",
        description="Detect SIFT features in each IMAGE and write OUTDIR/<file name>.features.npz (keypoints: x, y, "
        "scale, angle, response, pixels with (0,0) the centre of the top-left pixel; descriptors: 128 bytes).",
    )
    f.add_argument("images", nargs="+", metavar="IMAGE", help="input images (PNG, TIFF, JPEG...)")
    f.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output directory (created)")
    _where(f)
    _max_features(f)
    f.set_defaults(func=run_features)
    m = jobs.add_parser(
        "match",
        help="match candidate pairs across a collection; a CSV 'camgeom mosaic --matches' reads",
        description="Detect SIFT features in each IMAGE, match candidate pairs (every pair up to 20 images, each "
        "with the next --window along the file order beyond; nearest neighbour with the ratio test) and keep "
        "each pair's homography inliers (RANSAC). Writes the matches as CSV image_a,image_b,x_a,y_a,x_b,y_b "
        "(images by file name), the input of 'camgeom mosaic --matches'.",
    )
    m.add_argument("images", nargs="+", metavar="IMAGE", help="input images (PNG, TIFF, JPEG...)")
    m.add_argument("-o", "--output", required=True, metavar="MATCHES.csv", help="matches CSV")
    m.add_argument("--window", type=integer(1, 1 << 20), help="beyond 20 images, match each with this many after it (default 4)")
    m.add_argument("--ratio", type=real(0.0, 1.0, open_lo=True), help="ratio test threshold (default 0.8)")
    m.add_argument("--threshold", type=POSITIVE, help="RANSAC inlier threshold, pixels (default 3)")
    m.add_argument("--seed", type=SEED, help="seed of the robust fits (default 0)")
    m.add_argument("--no-verify", action="store_true", help="keep every descriptor match, no homography fit")
    m.add_argument("--features-dir", metavar="DIR", help="also write each image's features here (created)")
    _where(m)
    _max_features(m)
    m.set_defaults(func=run_match)


def _progress(args: argparse.Namespace, label: str) -> Any:
    from ..batch import text_progress

    return None if args.quiet else text_progress(label)


def _place(args: argparse.Namespace) -> dict[str, Any]:
    return {"scheduler": args.scheduler, "workers": args.workers, "threads": args.threads}


def _options(args: argparse.Namespace) -> dict[str, Any]:
    return {} if args.max_features is None else {"max_features": args.max_features}


def _finish(args: argparse.Namespace, report: Any, markdown: str) -> None:
    if args.report:
        write_text(args.report, markdown)
    for what, why in report.failures.items():
        print(f"failed: {what}: {why}")
    print(report.summary())


def _output_folder(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(f"output: {out}: expected a folder")
    return out


def run_undistort(args: argparse.Namespace) -> int:
    import numpy as np

    from .. import Camera, ChapterCamera, undistortion_view
    from ..batch import map_files, undistort_one
    from ..camera_io import camera_to_dict, read_camera
    from ..tiled import _header

    cf = read_camera(args.camera)
    cam = cf.camera.to_standard() if isinstance(cf.camera, ChapterCamera) else cf.camera
    if isinstance(cam, Camera):
        raise InvalidArgumentError(
            f"camera: {args.camera} holds a camera model; 'camgeom batch undistort' takes a pinhole camera with a lens (use 'camgeom undistort')"
        )
    out = _output_folder(args.output)
    if args.report:
        check_output_folder(args.report)
    # one view for every image, known before any is read: the camera's size, else the first file's
    size = tuple(cf.image_size) if cf.image_size is not None else _header(args.images[0])[0]
    new_k = undistortion_view(cam, size, keep=args.keep, size=args.size)
    out.mkdir(parents=True, exist_ok=True)
    rep = map_files(
        undistort_one,
        args.images,
        camera_to_dict(cf),
        str(out.resolve()),
        new_k.K.tolist(),
        args.size,
        args.interpolation,
        args.max_image_pixels,
        progress=_progress(args, "undistort"),
        **_place(args),
    )
    _finish(args, rep, rep.markdown("Undistortion"))
    with np.printoptions(precision=6, suppress=True):
        print(f"new K (keep={args.keep}):\n{new_k.K}")
    return 0


def run_boards(args: argparse.Namespace) -> int:
    from ..batch import detect_collection
    from ..boards import write_corners_csv

    check_output_folder(args.output)
    if args.report:
        check_output_folder(args.report)
    views, rep = detect_collection(
        args.images, args.board, args.square, pattern=args.pattern, max_pixels=args.max_image_pixels, progress=_progress(args, "boards"), **_place(args)
    )
    write_corners_csv(args.output, views)
    _finish(args, rep, rep.markdown("Boards"))
    print(f"corners of {len(views.names)} views written to {args.output}")
    return 0


def run_features(args: argparse.Namespace) -> int:
    from ..batch import features_to_folder, map_files

    out = _output_folder(args.output)
    if args.report:
        check_output_folder(args.report)
    out.mkdir(parents=True, exist_ok=True)
    rep = map_files(
        features_to_folder, args.images, _options(args), str(out.resolve()), args.max_image_pixels, progress=_progress(args, "features"), **_place(args)
    )
    _finish(args, rep, rep.markdown("Features"))
    return 0


def run_match(args: argparse.Namespace) -> int:
    from ..batch import match_collection

    check_output_folder(args.output)
    if args.report:
        check_output_folder(args.report)
    features_dir = None
    if args.features_dir:
        features_dir = Path(args.features_dir)
        features_dir.mkdir(parents=True, exist_ok=True)
        features_dir = features_dir.resolve()
    rep = match_collection(
        args.images,
        window=args.window,
        features=_options(args),
        ratio=args.ratio,
        verify=not args.no_verify,
        threshold=args.threshold,
        seed=args.seed,
        features_dir=features_dir,
        max_pixels=args.max_image_pixels,
        progress=_progress(args, "features and pairs"),
        **_place(args),
    )
    write_text(args.output, rep.csv())
    _finish(args, rep, rep.markdown())
    print(f"matches written to {args.output}")
    return 0
