"""``camgeom mosaic``: blend images onto the plane of a reference image, given homographies."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, TextIO

import numpy as np

from ..errors import InvalidArgumentError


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
        required=True,
        metavar="H.txt",
        help="one ref_from_image homography per image, in the same order: a 3x3 text file, 'identity' "
        "for the reference, or a CSV of correspondences (x_src,y_src = image pixels, x_dst,y_dst = "
        "reference pixels) from which it is estimated robustly",
    )
    p.add_argument("--threshold", type=float, default=3.0,
                   help="inlier threshold (px) when a homography is estimated from correspondences")
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output image (PNG keeps the alpha channel)")
    p.add_argument("--blend", choices=["feather", "multiband", "average", "first", "last"], default="feather")
    p.add_argument("--levels", type=int, default=5, help="multiband pyramid levels (1 to 7, default 5)")
    p.add_argument("--gain", action="store_true", help="compensate gains between images (one per image)")
    p.add_argument("--gain-per-channel", action="store_true", help="compensate gains per image and channel")
    p.add_argument("--interpolation", choices=["nearest", "bilinear", "bicubic"], default="bilinear")
    p.add_argument("--reference", type=int, metavar="K", help="re-express the homographies relative to image K")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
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
    try:
        h = np.loadtxt(text, dtype=np.float64)
    except ValueError as e:
        raise InvalidArgumentError(f"homographies: {text}: {e}") from None
    if h.shape != (3, 3):
        raise InvalidArgumentError(f"homographies: {text}: expected a 3x3 matrix, got shape {h.shape}")
    return h


def progress_bar(stream: TextIO, label: str = "mosaic", width: int = 30) -> Callable[[int, int, str], None]:
    """A progress(done, total, stage) callback drawing one updating line per stage on ``stream``."""

    def show(done: int, total: int, stage: str) -> None:
        filled = width * done // max(total, 1)
        stream.write(f"\r{label} {stage:<6} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
        if done >= total:
            stream.write("\n")
        stream.flush()

    return show


def run(args: argparse.Namespace) -> int:
    from .. import mosaic
    from ..imageio import read_image, write_image

    if len(args.homographies) != len(args.images):
        raise InvalidArgumentError(
            f"homographies: expected one per image ({len(args.images)}), got {len(args.homographies)}"
        )
    homographies = [_homography(h, args.threshold) for h in args.homographies]
    images = [read_image(path) for path in args.images]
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
