"""``camgeom match A B``: features in two images, their matches, and the homography's inliers."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from typing import Any

import numpy as np


def atomic_path(path: str) -> tuple[str, str]:
    """A temporary file beside ``path`` with the same extension (rename it onto ``path`` when
    written, so that a reader never sees half a file)."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".camgeom-", suffix=os.path.splitext(path)[1], dir=folder)
    os.close(fd)
    return tmp, path


def finish(tmp: str, path: str) -> None:
    os.replace(tmp, path)


def find_homography_between(src_path: str, dst_path: str, threshold: float | None, seed: int | None) -> Any:
    """Read two images and run :func:`camgeom.homography_from_images`, reporting on stderr."""
    from .. import homography_from_images
    from ..imageio import read_image

    src, dst = read_image(src_path), read_image(dst_path)
    print(f"matching {src_path} and {dst_path} ...", file=sys.stderr, flush=True)
    r = homography_from_images(src, dst, threshold=threshold, seed=seed)
    print(
        f"{len(r.src_features)} and {len(r.dst_features)} keypoints, {len(r.matches)} matches, "
        f"{r.num_inliers} inliers within {r.threshold:g} px, RMS {r.rms_error:.3f} px",
        file=sys.stderr,
    )
    return src, dst, r


def draw_matches(src: np.ndarray, dst: np.ndarray, p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The two images side by side (RGB) with a line per match from p (in src) to q (in dst)."""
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
    for (x0, y0), (x1, y1) in zip(p, q):
        colour = tuple(int(c) for c in rng.integers(60, 256, 3))
        d.line([(x0 + 0.5, y0 + 0.5), (x1 + a.shape[1] + 0.5, y1 + 0.5)], fill=colour, width=1)
        d.ellipse([x0 - 2, y0 - 2, x0 + 3, y0 + 3], outline=colour)
        d.ellipse([x1 + a.shape[1] - 2, y1 - 2, x1 + a.shape[1] + 3, y1 + 3], outline=colour)
    return np.asarray(im)


def run(args: argparse.Namespace) -> int:
    from ..imageio import write_image

    src, dst, r = find_homography_between(args.src, args.dst, args.threshold, args.seed)
    p, q = r.src_points, r.dst_points
    table = np.c_[p, q, r.matches.distances, r.inliers.astype(np.float64)]
    tmp, path = atomic_path(args.output)
    try:
        np.savetxt(tmp, table, delimiter=",", header="x_src,y_src,x_dst,y_dst,distance,inlier", comments="", fmt=["%.6f"] * 5 + ["%d"])
        finish(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    if args.draw:
        pic = draw_matches(src, dst, p[r.inliers], q[r.inliers])
        tmp, path = atomic_path(args.draw)
        try:
            write_image(tmp, pic)
            finish(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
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
    p.add_argument("--threshold", type=float, help="inlier threshold, destination pixels (default 3)")
    p.add_argument("--seed", type=int, help="seed of the robust fit (default 0)")
    p.set_defaults(func=run)
