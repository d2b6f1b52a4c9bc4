"""``camgeom undistort``: undistort images with a calibrated camera file."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError
from ._args import add_max_image_pixels, pair, real


def add_undistort_options(p: argparse.ArgumentParser, images_help: str) -> None:
    """The images, camera, output folder and view options of ``undistort`` (and ``batch undistort``)."""
    p.add_argument("images", nargs="+", metavar="IMAGE", help=images_help)
    p.add_argument("--camera", required=True, metavar="CAMERA_FILE", help="camera file (.json, .yaml, .txt)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="output directory (created)")
    p.add_argument("--keep", choices=["all", "valid"], default="all", help="which pixels to keep (default: all)")
    p.add_argument("--size", type=pair("output size"), metavar="WxH", help="output size (default: the input's)")
    p.add_argument("--interpolation", choices=["nearest", "bilinear", "bicubic"], default="bilinear")


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "undistort",
        help="undistort images with a camera file",
        description="Undistort each IMAGE taken with the camera in CAMERA_FILE (camgeom JSON, OpenCV "
        "YAML or COLMAP cameras.txt, e.g. the camera.json written by 'camgeom calibrate') and write "
        "it to OUTDIR under the same name. The undistorted images are views of one ideal pinhole "
        "camera (no lens), whose K is printed: '--keep all' keeps every source pixel (pixels with no "
        "source are black), '--keep valid' keeps only pixels that have a source.",
    )
    add_undistort_options(p, "input images (PNG, TIFF, JPEG...)")
    p.add_argument(
        "--view",
        choices=["pinhole", "lonlat", "cylindrical"],
        help="the undistorted view (default pinhole; lonlat or cylindrical for lenses wider than a pinhole shows)",
    )
    p.add_argument("--fov", type=real(0.0, 360.0, open_lo=True), metavar="DEG", help="horizontal field of view of the view, degrees")
    add_max_image_pixels(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import Camera, ChapterCamera, undistort_image
    from ..camera_io import read_camera
    from ..imageio import read_image, write_image

    cf = read_camera(args.camera)
    cam = cf.camera.to_standard() if isinstance(cf.camera, ChapterCamera) else cf.camera
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    new_k = None
    first_size: tuple[int, int] | None = None
    for name in args.images:
        image = read_image(name, max_pixels=args.max_image_pixels)
        h, w = image.shape[:2]
        if cf.image_size is not None and tuple(cf.image_size) != (w, h):
            raise InvalidArgumentError(
                f"image: {name} is {w} x {h} px, the camera in {args.camera} was calibrated for {cf.image_size[0]} x {cf.image_size[1]} px"
            )
        if first_size is None:
            first_size = (w, h)
        elif (w, h) != first_size:
            raise InvalidArgumentError(f"image: {name} is {w} x {h} px, expected {first_size[0]} x {first_size[1]} px like the first image")
        # the first image's view is used for all, so that every output is the same ideal camera
        wide = args.view is not None or args.fov is not None
        if wide and not isinstance(cam, Camera):
            raise InvalidArgumentError("--view/--fov: expected a camera file of a model (camgeom JSON with a model)")
        if new_k is None:
            keep = None if (args.fov is not None or args.view in ("lonlat", "cylindrical")) else args.keep
            extra = {"view": args.view, "fov": args.fov} if isinstance(cam, Camera) else {}
            result, _, new_k = undistort_image(image, cam, keep=keep, size=args.size, interpolation=args.interpolation, **extra)
        elif isinstance(cam, Camera):
            result, _, _ = undistort_image(image, cam, target=new_k, size=args.size, interpolation=args.interpolation)
        else:
            result, _, _ = undistort_image(image, cam, new_intrinsics=new_k, size=args.size, interpolation=args.interpolation)
        write_image(out / Path(name).name, result)
        print(f"{name} -> {out / Path(name).name}")
    assert new_k is not None  # argparse requires at least one image
    with np.printoptions(precision=6, suppress=True):
        if isinstance(new_k, Camera):
            print(f"view: {new_k.model} {new_k.params.tolist()}")
        print(f"new K (keep={args.keep}):\n{new_k.K}")
    return 0
