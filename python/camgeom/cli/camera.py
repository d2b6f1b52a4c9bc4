"""Camera subcommands: project, convert-camera, camera-info."""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .. import camera_io
from .._files import read_table, write_text
from .._camgeom import ChapterCamera, PinholeCamera
from ..errors import InvalidArgumentError
from ._args import pair


def register(sub) -> None:
    p = sub.add_parser("project", help="project world points from a CSV file with a camera file",
                       description="Project world points (CSV rows x,y,z; an optional header line) to "
                                   "pixels with the camera of FILE (JSON, OpenCV YAML or COLMAP cameras.txt). "
                                   "Writes u,v,valid rows; points at or behind the camera are nan,nan,0. "
                                   "Pixel (0, 0) is the centre of the top-left pixel.")
    p.add_argument("--camera", required=True, metavar="FILE", help="camera file")
    p.add_argument("points", help="CSV file of world points x,y,z")
    p.add_argument("-o", "--output", help="output CSV (default: standard output)")
    p.set_defaults(func=_project)

    p = sub.add_parser("convert-camera", help="convert a camera file between formats",
                       description="Convert a camera file between camgeom JSON, OpenCV calibration YAML "
                                   "and COLMAP cameras.txt (formats from the extensions unless --to is given).")
    p.add_argument("input", help="camera file to read")
    p.add_argument("output", help="camera file to write")
    p.add_argument("--to", choices=camera_io.FORMATS, help="output format (default: from OUT's extension)")
    p.add_argument("--drop-pose", action="store_true",
                   help="allow writing a posed camera to a format without a pose (OpenCV YAML, COLMAP)")
    p.set_defaults(func=_convert)

    p = sub.add_parser("camera-info", help="print a camera's parameters, field of view and chapter-form matrices")
    p.add_argument("camera", metavar="FILE", help="camera file")
    p.add_argument("--size", metavar="WxH", type=pair("image size"), help="image size for the field of view, if the file has none")
    p.set_defaults(func=_info)


def _read_points(path: str) -> np.ndarray:
    return read_table(path, 3, delimiter=",", header=("x", "y", "z"), what="x,y,z values")


def _project(args: argparse.Namespace) -> int:
    cam = camera_io.read_camera(args.camera).camera
    pixels, valid = cam.project(_read_points(args.points))
    out = ["u,v,valid"] + [f"{u!r},{v!r},{int(ok)}" for (u, v), ok in zip(pixels.tolist(), valid.tolist())]
    text = "\n".join(out) + "\n"
    if args.output:
        write_text(args.output, text)
    else:
        sys.stdout.write(text)
    return 0


def _convert(args: argparse.Namespace) -> int:
    cam = camera_io.read_camera(args.input)
    camera_io.write_camera(args.output, cam, format=args.to, drop_pose=args.drop_pose)
    return 0


def _matrix(name: str, m: np.ndarray) -> list[str]:
    rows = ["  [" + ", ".join(f"{v: .10g}" for v in r) + "]" for r in m]
    return [f"{name} ="] + rows


def _info(args: argparse.Namespace) -> int:
    f = camera_io.read_camera(args.camera)
    cam, size = f.camera, f.image_size
    if args.size:
        size = args.size
    k = cam.intrinsics
    chapter = cam if isinstance(cam, ChapterCamera) else None
    standard = cam.to_standard() if isinstance(cam, ChapterCamera) else cam
    lines = [f"file: {args.camera}",
             f"convention: {'chapter' if chapter else 'standard'}",
             f"image size: {f'{size[0]} x {size[1]}' if size else 'unknown'}",
             f"fx = {k.fx!r} px, fy = {k.fy!r} px, cx = {k.cx!r} px, cy = {k.cy!r} px, skew = {k.skew!r}",
             "pixel convention: (0, 0) is the centre of the top-left pixel"]
    d = standard.distortion
    lines.append(f"distortion: {d.model} {d.coefficients.tolist()} (closed form {d.closed_form_direction})")
    if chapter is not None and chapter.radial is not None:
        lines.append(f"chapter radial (Eq. 4, mm): k1 = {chapter.radial[0]!r}, k2 = {chapter.radial[1]!r}; "
                     f"pixel size {chapter.pixel_size_mm} mm; f = {chapter.focal_length_mm!r} mm")
    if size:
        hfov, vfov = k.field_of_view(*size)
        lines.append(f"field of view: {math.degrees(hfov):.6f} deg horizontal, {math.degrees(vfov):.6f} deg vertical")
    else:
        lines.append("field of view: unknown (no image size; pass --size WxH)")
    lines.append(f"camera centre (world): {(standard.center + 0.0).tolist()}")
    # the chapter's form of the same camera: R = D R', T = D T', M_int with -fx, -fy (Eq. 21-23);
    # the matrices do not involve the lens, so a lens the chapter lacks is left out of them
    ch = chapter or PinholeCamera(k, R=standard.R, T=standard.T).to_chapter()
    lines.append("chapter form (Eq. 21-23; R = D R', T = D T', D = diag(-1, -1, 1); lens not included):")
    lines += _matrix("M_int", ch.M_int) + _matrix("M_ext = [R | T]", ch.M_ext)
    lines += _matrix("M = M_int M_ext", ch.projection_matrix)
    print("\n".join(lines))
    return 0
