"""``camgeom warp``: warp an image by a homography read from a text file."""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import InvalidArgumentError
from ._args import THREADS, add_max_image_pixels, pair
from ._homography_spec import parse_homography


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "warp",
        help="warp an image by a homography",
        description="Warp IMAGE by a homography (x_dst ~ H x_src, pixels, (0, 0) = centre of the top-left "
        "pixel, as in the Oxford graf H1to3p files), from a file, an alignment, or a product of inverses.",
    )
    p.add_argument("image", metavar="IMAGE", help="input image (PNG, TIFF, JPEG...)")
    p.add_argument(
        "reference",
        metavar="REFERENCE",
        nargs="?",
        help="without --homography: warp IMAGE onto this image's plane, the homography found "
        "from the two images (features, matches, robust fit); the output has its size",
    )
    p.add_argument(
        "--homography",
        metavar="SPEC",
        help="dst_from_src: a 3x3 text file, 'identity', ALIGNMENT.json#IMAGE (an image's ref_from_image from "
        "camgeom mosaic --save-alignment), or a CSV of correspondences; factors joined by '@' are multiplied "
        "(A@B: B first), '^-1' inverts one (graf: img3 to img1 is H1to3p^-1)",
    )
    p.add_argument("-o", "--output", required=True, metavar="OUT", help="output image")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--size", type=pair("output size"), metavar="WxH", help="output size (default: the input's)")
    g.add_argument("--auto-bounds", action="store_true", help="output on a canvas holding the whole warped image")
    p.add_argument("--interpolation", choices=["nearest", "bilinear", "bicubic"], default="bilinear")
    p.add_argument("--border", choices=["constant", "replicate", "reflect", "reflect101"], default="constant")
    p.add_argument("--alpha", action="store_true", help="add the validity mask as an alpha channel (8-bit images)")
    p.add_argument("--threads", type=THREADS, default=0, help="worker threads (0 = all cores)")
    add_max_image_pixels(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import warp_perspective
    from ..imageio import check_image_writable, read_image, write_image

    if (args.homography is None) == (args.reference is None):
        raise InvalidArgumentError("homography: give either --homography SPEC or a REFERENCE image to find it from")
    Hm = parse_homography(args.homography) if args.homography is not None else None
    image = read_image(args.image, max_pixels=args.max_image_pixels)
    channels = 1 if image.ndim == 2 else image.shape[2]
    if args.alpha:
        if image.dtype != np.uint8:
            raise InvalidArgumentError("alpha: --alpha needs an 8-bit image")
        channels = channels + 1 if channels in (1, 3) else channels
    check_image_writable(args.output, image.dtype.name, channels)
    if args.reference is not None:
        from .match import find_homography_between

        _, ref, r = find_homography_between(args.image, args.reference, None, None, args.max_image_pixels)
        Hm = r.dst_from_src
        if args.size is None and not args.auto_bounds:
            args.size = (ref.shape[1], ref.shape[0])
    opts = dict(interpolation=args.interpolation, border=args.border, threads=args.threads)
    if args.auto_bounds:
        out, mask, (x0, y0) = warp_perspective(image, Hm, auto_bounds=True, **opts)
        print(f"canvas {mask.shape[1]}x{mask.shape[0]}, offset ({x0}, {y0}): canvas pixel (i, j) is destination point (i + {x0}, j + {y0})")
    else:
        out, mask = warp_perspective(image, Hm, size=args.size, **opts)
    if args.alpha:
        colour = out[..., None] if out.ndim == 2 else out
        if colour.shape[2] in (2, 4):
            colour = colour[..., :-1]
        out = np.concatenate([colour, np.where(mask, 255, 0).astype(np.uint8)[..., None]], axis=-1)
    write_image(args.output, out)
    return 0
