"""``camgeom triangulate``: world points from their pixels in two or more cameras.

Each camera is a camera file with its pose (camgeom JSON; OpenCV YAML or COLMAP cameras.txt hold
no pose, so they place the camera at the world origin), or a plain-text 3x4 projection matrix
(three rows of four numbers, world frame to pixels, any scale, no distortion). When every view is
a camera file, any lens model triangulates (fisheye rays past 90 degrees included): each pixel
becomes its ray through the lens's inverse and the refinement minimises the reprojection error
through the lenses. Beside a plain matrix, pixels of a camera with distortion are undistorted
(Newton's method) first. Pixels come from a CSV file with one row per point and the
columns u1, v1, u2, v2[, u3, v3 ...] (pixel (0, 0) = centre of the top-left pixel); a first line
that is not numeric is taken as a header, lines starting with # are skipped. The output CSV has
the columns x, y, z, reprojection_error_px, parallax_deg, in_front, valid.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .._files import read_text, write_text
from ..errors import InvalidArgumentError
from ._args import real


def read_camera_matrix(path: str) -> np.ndarray:
    """A 3x4 projection matrix from a plain-text file (whitespace or comma separated)."""
    from .._files import read_table

    m = read_table(path, 4, what="a 3x4 projection matrix: 3 lines of 4 numbers")
    if m.shape != (3, 4):
        raise InvalidArgumentError(f"{path}: expected a 3x4 projection matrix (3 lines of 4 numbers), got {m.shape[0]} lines")
    return m


def load_camera(path: str):
    """(3x4 projection matrix, the camera if it came from a camera file, else None)."""
    from ..camera_io import read_camera

    lines = [ln for ln in read_text(path).splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    try:
        [float(v) for ln in lines for v in ln.replace(",", " ").split()]
    except ValueError:
        pass  # not a plain matrix: a camera file
    else:
        return read_camera_matrix(path), None

    cam = read_camera(path).camera
    if hasattr(cam, "to_standard"):  # a ChapterCamera: the same pixels as its standard twin
        cam = cam.to_standard()
    return cam.projection_matrix, cam


def ideal_pixels(cam, pixels: np.ndarray) -> np.ndarray:
    """Pixels with the camera's lens distortion removed (the pinhole pixels of the same rays),
    for triangulating beside a plain 3x4 matrix."""
    if cam is None or (cam.lens == "pinhole" if hasattr(cam, "lens") else cam.distortion.model == "none"):
        return pixels
    rays, ok = cam.rays(pixels, frame="camera")
    if not ok.all():
        row = int(np.flatnonzero(~ok)[0])
        raise InvalidArgumentError(f"pixels: row {row + 1} cannot be undistorted with this camera's lens model")
    return cam.intrinsics.pixel_from_normalized(rays[:, :2] / rays[:, 2:3])


def read_pixels(path: str, n_cameras: int) -> list[np.ndarray]:
    """One (N, 2) array per camera from the CSV described in the module docstring."""
    rows: list[list[float]] = []
    seen_first = False
    for i, line in enumerate(read_text(path).splitlines()):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        first, seen_first = not seen_first, True
        try:
            rows.append([float(f) for f in s.split(",")])
        except ValueError:
            if first:
                continue  # a header line
            raise InvalidArgumentError(f"{path}, line {i + 1}: expected numbers, got {s!r}") from None
    if not rows:
        raise InvalidArgumentError(f"{path}: no pixel rows")
    width = 2 * n_cameras
    bad = [k for k, r in enumerate(rows) if len(r) != width]
    if bad:
        raise InvalidArgumentError(f"{path}: expected {width} columns (u, v per camera for {n_cameras} cameras), row {bad[0] + 1} has {len(rows[bad[0]])}")
    table = np.array(rows, dtype=np.float64)
    return [np.ascontiguousarray(table[:, 2 * i : 2 * i + 2]) for i in range(n_cameras)]


def run(args: argparse.Namespace) -> int:
    from .. import triangulate_points

    loaded = [load_camera(p) for p in args.cameras]
    views = read_pixels(args.pixels, len(loaded))
    if all(cam is not None for _, cam in loaded):
        # every view a camera file: triangulate through the lenses (rays by the lens inverse,
        # reprojection error through the lens), fisheye rays past 90 degrees included
        cameras = [cam for _, cam in loaded]
        pixels = views
    else:
        cameras = [m for m, _ in loaded]
        pixels = [ideal_pixels(cam, px) for (_, cam), px in zip(loaded, views)]
    result = triangulate_points(
        cameras,
        pixels,
        refine=not args.no_refine,
        min_parallax=math.radians(args.min_parallax_deg),
    )
    pts = result.points_world
    lines = ["x,y,z,reprojection_error_px,parallax_deg,in_front,valid"]
    for p, e, a, f, v in zip(pts, result.reprojection_error, result.parallax, result.in_front, result.valid):
        lines.append(f"{p[0]:.17g},{p[1]:.17g},{p[2]:.17g},{e:.6g},{math.degrees(a):.6g},{int(f)},{int(v)}")
    text = "\n".join(lines) + "\n"
    if args.out:
        write_text(args.out, text)
    else:
        sys.stdout.write(text)
    n_valid = int(np.count_nonzero(result.valid))
    print(f"camgeom triangulate: {len(pts)} points, {n_valid} valid", file=sys.stderr)
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "triangulate",
        help="triangulate world points from pixels in two or more cameras",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("cameras", nargs="+", metavar="CAMERA", help="camera file (.json/.yaml/.txt) or 3x4 projection matrix text file, one per view (>= 2)")
    p.add_argument("--pixels", required=True, metavar="CSV", help="pixels: u1,v1,u2,v2[,...] per row")
    p.add_argument("--out", metavar="CSV", help="output file (default: standard output)")
    p.add_argument("--no-refine", action="store_true", help="linear DLT only, no reprojection-error refinement")
    p.add_argument(
        "--min-parallax-deg",
        type=real(0.0, 180.0),
        default=1.0,
        metavar="DEG",
        help="points seen under a smaller angle between rays are marked invalid (default 1)",
    )
    p.set_defaults(func=run)
