"""``camgeom match A B``: features in two images, their matches, and the homography's inliers."""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from .._files import check_output_folder, write_text
from ._args import POSITIVE, SEED, add_max_image_pixels, integer


def find_homography_between(src_path: str, dst_path: str, threshold: float | None, seed: int | None, max_pixels: int | None = None) -> Any:
    """Read two images and run :func:`camgeom.homography_from_images`, reporting on stderr."""
    from .. import homography_from_images
    from ..imageio import read_image

    src, dst = read_image(src_path, max_pixels=max_pixels), read_image(dst_path, max_pixels=max_pixels)
    print(f"matching {src_path} and {dst_path} ...", file=sys.stderr, flush=True)
    r = homography_from_images(src, dst, threshold=threshold, seed=seed)
    print(
        f"{len(r.src_features)} and {len(r.dst_features)} keypoints, {len(r.matches)} matches, "
        f"{r.num_inliers} inliers within {r.threshold:g} px, RMS {r.rms_error:.3f} px",
        file=sys.stderr,
    )
    return src, dst, r


def draw_matches(src: np.ndarray, dst: np.ndarray, p: np.ndarray, q: np.ndarray, max_drawn: int | None = None) -> np.ndarray:
    """The two images side by side (RGB) with a line per match from p (in src) to q (in dst); at
    most ``max_drawn`` of them (an even random subset, the same for the same matches), since
    thousands of lines hide the images and each other."""
    from PIL import Image, ImageDraw

    def rgb8(a: np.ndarray) -> np.ndarray:
        if a.dtype != np.uint8:
            scale = 255.0 / 65535.0 if a.dtype == np.uint16 else 255.0
            a = np.clip(a.astype(np.float64) * scale, 0, 255).astype(np.uint8)
        if a.ndim == 2:
            a = np.dstack([a] * 3)
        return a[..., :3] if a.shape[2] >= 3 else np.dstack([a[..., 0]] * 3)

    a, b = rgb8(src), rgb8(dst)
    h = max(a.shape[0], b.shape[0])
    canvas = np.zeros((h, a.shape[1] + b.shape[1], 3), np.uint8)
    canvas[: a.shape[0], : a.shape[1]] = a
    canvas[: b.shape[0], a.shape[1] :] = b
    im = Image.fromarray(canvas)
    d = ImageDraw.Draw(im)
    rng = np.random.default_rng(0)
    if max_drawn is not None and len(p) > max_drawn:
        keep = np.sort(rng.choice(len(p), max_drawn, replace=False))
        p, q = p[keep], q[keep]
    for (x0, y0), (x1, y1) in zip(p, q):
        colour = tuple(int(c) for c in rng.integers(60, 256, 3))
        d.line([(x0 + 0.5, y0 + 0.5), (x1 + a.shape[1] + 0.5, y1 + 0.5)], fill=colour, width=1)
        d.ellipse([x0 - 2, y0 - 2, x0 + 3, y0 + 3], outline=colour)
        d.ellipse([x1 + a.shape[1] - 2, y1 - 2, x1 + a.shape[1] + 3, y1 + 3], outline=colour)
    return np.asarray(im)


def run(args: argparse.Namespace) -> int:
    from ..imageio import write_image

    check_output_folder(args.output)
    if args.draw:
        from ..imageio import check_image_writable

        check_image_writable(args.draw, "uint8", 3)
    src, dst, r = find_homography_between(args.src, args.dst, args.threshold, args.seed, args.max_image_pixels)
    p, q = r.src_points, r.dst_points
    table = np.c_[p, q, r.matches.distances, r.inliers.astype(np.float64)]
    rows = "".join(",".join(f"{v:.6f}" for v in row[:5]) + f",{int(row[5])}\n" for row in table)
    write_text(args.output, "x_src,y_src,x_dst,y_dst,distance,inlier\n" + rows)
    if args.draw:
        write_image(args.draw, draw_matches(src, dst, p[r.inliers], q[r.inliers], args.draw_max))
        n = int(r.inliers.sum())
        shown = n if args.draw_max is None else min(n, args.draw_max)
        print(f"drew {shown} of {n} inlier matches in {args.draw}", file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "match",
        help="match SIFT features between two images and keep the homography's inliers",
        description="Detect SIFT features in SRC and DST, match them (nearest neighbour, ratio test "
        "0.8), fit the homography dst_from_src robustly and write every match as CSV "
        "(x_src,y_src,x_dst,y_dst,distance,inlier; pixels, (0,0) = centre of the top-left pixel). "
        "The CSV is read by 'camgeom homography' and 'camgeom mosaic'.",
    )
    p.add_argument("src", metavar="SRC", help="source image")
    p.add_argument("dst", metavar="DST", help="destination image")
    p.add_argument("-o", "--output", required=True, metavar="CSV", help="matches CSV")
    p.add_argument("--draw", metavar="PNG", help="also draw the inlier matches, the images side by side")
    p.add_argument("--draw-max", type=integer(1, 10**9), default=300, metavar="N", help="draw at most N inlier matches, a random subset (default 300)")
    p.add_argument("--threshold", type=POSITIVE, help="inlier threshold, destination pixels (default 3)")
    p.add_argument("--seed", type=SEED, help="seed of the robust fit (default 0)")
    add_max_image_pixels(p)
    p.set_defaults(func=run)
