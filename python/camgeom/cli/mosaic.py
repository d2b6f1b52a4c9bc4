"""``camgeom mosaic``: blend images onto the plane of a reference image, given homographies."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, TextIO

import numpy as np

from .._files import read_matrix3
from ..errors import InvalidArgumentError
from ._args import POSITIVE, add_max_image_pixels, integer


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "mosaic",
        help="build a mosaic from images and their homographies to a reference plane",
        description="Warp every IMAGE onto the plane of a reference image by its 3x3 homography "
        "(ref_from_image: x_ref ~ H x_image, pixels, (0, 0) = centre of the top-left pixel; plain "
        "text as the Oxford graf H1to3p files, or the word 'identity'), on a canvas holding the "
        "union of the footprints, and blend the overlaps. The output has an alpha channel: opaque "
        "where an image covers the canvas, transparent elsewhere.",
    )
    p.add_argument("images", nargs="+", metavar="IMAGE", help="input images (PNG, TIFF, JPEG...)")
    p.add_argument(
        "--homographies",
        nargs="+",
        metavar="H.txt",
        help="one ref_from_image homography per image, in the same order: a 3x3 text file, 'identity' "
        "for the reference, or a CSV of correspondences (x_src,y_src = image pixels, x_dst,y_dst = "
        "reference pixels) from which it is estimated robustly. Without it, the first image is the "
        "reference and each other image's homography to it is found from the images themselves",
    )
    p.add_argument("--threshold", type=POSITIVE, default=3.0,
                   help="inlier threshold (px) when a homography is estimated from correspondences")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output image (PNG keeps the alpha channel)")
    p.add_argument("--blend", choices=["feather", "multiband", "average", "first", "last"], default="feather")
    p.add_argument("--levels", type=integer(1, 7), default=5, help="multiband pyramid levels (1 to 7, default 5)")
    p.add_argument("--gain", action="store_true", help="compensate gains between images (one per image)")
    p.add_argument("--gain-per-channel", action="store_true", help="compensate gains per image and channel")
    p.add_argument("--interpolation", choices=["nearest", "bilinear", "bicubic"], default="bilinear")
    p.add_argument("--reference", type=integer(0, 2**31), metavar="K", help="re-express the homographies relative to image K (0-based)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_max_image_pixels(p)
    p.set_defaults(func=run)


def _homography(text: str, threshold: float) -> np.ndarray:
    if text == "identity":
        return np.eye(3)
    if text.lower().endswith(".csv"):
        from .. import find_homography
        from .homography import read_pairs

        src, dst = read_pairs(text)
        fit = find_homography(src, dst, method="ransac", threshold=threshold, seed=0)
        print(f"{text}: {fit.num_inliers}/{len(src)} inliers, RMS {fit.rms_error:.3f} px", file=sys.stderr)
        return fit.dst_from_src
    return read_matrix3(text)


def progress_bar(stream: TextIO, label: str = "mosaic", width: int = 30) -> Callable[[int, int], None]:
    """A progress(done, total) callback drawing one updating line on ``stream``."""

    def show(done: int, total: int) -> None:
        filled = width * done // max(total, 1)
        stream.write(f"\r{label} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
        if done >= total:
            stream.write("\n")
        stream.flush()

    return show


def run(args: argparse.Namespace) -> int:
    from .. import mosaic
    from ..imageio import check_image_writable, read_image, write_image

    if args.homographies is None:
        from .match import find_homography_between

        homographies = [np.eye(3)]
        for path in args.images[1:]:
            homographies.append(find_homography_between(path, args.images[0], args.threshold, 0)[2].dst_from_src)
    elif len(args.homographies) != len(args.images):
        raise InvalidArgumentError(
            f"homographies: expected one per image ({len(args.images)}), got {len(args.homographies)}"
        )
    else:
        homographies = [_homography(h, args.threshold) for h in args.homographies]
    if args.reference is not None and args.reference >= len(args.images):
        raise InvalidArgumentError(f"reference: expected an image index from 0 to {len(args.images) - 1}, got {args.reference}")
    images = [read_image(path, max_pixels=args.max_image_pixels) for path in args.images]
    # the mosaic carries an alpha channel: refuse a format without one before the work
    first = images[0]
    colour = 1 if first.ndim == 2 else first.shape[2] - (first.shape[2] in (2, 4))
    check_image_writable(args.output, first.dtype.name, colour + 1)
    gain: bool | str = "channel" if args.gain_per_channel else bool(args.gain)
    result = mosaic(
        images,
        homographies,
        blend=args.blend,
        levels=args.levels,
        gain_compensation=gain,
        interpolation=args.interpolation,
        reference=args.reference,
        progress=None if args.quiet else progress_bar(sys.stderr),
    )
    write_image(args.output, result.image)
    h, w = result.image.shape[:2]
    x, y = result.offset
    print(f"canvas {w}x{h}, offset ({x}, {y}): canvas pixel (u, v) is reference pixel (u + {x}, v + {y})")
    if gain:
        print("gains: " + "; ".join(" ".join(f"{g:.4f}" for g in row) for row in result.gains))
    return 0
