"""Camera subcommands: project, convert-camera, camera-info."""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .. import camera_io
from .._camgeom import Camera, ChapterCamera, PinholeCamera
from .._files import read_table, write_text
from ..errors import InvalidArgumentError
from ._args import pair


def register(sub) -> None:
    p = sub.add_parser(
        "project",
        help="project world points from a CSV file with a camera file",
        description="Project world points (CSV rows x,y,z; an optional header line) to "
        "pixels with the camera of FILE (JSON, OpenCV YAML or COLMAP cameras.txt). "
        "Writes u,v,valid rows; points at or behind the camera are nan,nan,0. "
        "Pixel (0, 0) is the centre of the top-left pixel.",
    )
    p.add_argument("--camera", required=True, metavar="FILE", help="camera file")
    p.add_argument("points", help="CSV file of world points x,y,z")
    p.add_argument("-o", "--output", help="output CSV (default: standard output)")
    p.set_defaults(func=_project)

    p = sub.add_parser(
        "convert-camera",
        help="convert a camera file between formats",
        description="Convert a camera file between camgeom JSON, OpenCV's calibration YAML or JSON "
        "(cv2.FileStorage) and COLMAP's cameras.txt or cameras.bin (formats from the "
        "extensions unless --to is given; OpenCV's JSON is recognised when read). Every "
        "camera of a COLMAP file goes to a COLMAP output; a single-camera output takes "
        "--camera-id. A model the output cannot express exactly is an error, never an "
        "approximation. Principal points are shifted between COLMAP's pixel convention "
        "((0.5, 0.5) = centre of the top-left pixel) and the others' ((0, 0)).",
    )
    p.add_argument("input", help="camera file to read")
    p.add_argument("output", help="camera file to write")
    p.add_argument("--to", choices=camera_io.FORMATS, help="output format (default: from OUT's extension)")
    p.add_argument("--camera-id", type=int, metavar="ID", help="the camera of a COLMAP input with several cameras")
    p.add_argument("--drop-pose", action="store_true", help="allow writing a posed camera to a format without a pose (OpenCV, COLMAP)")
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
    src_fmt = camera_io.detect_format(args.input)
    dst_fmt = args.to or camera_io.detect_format(args.output)
    if src_fmt in ("colmap", "colmap-bin"):
        read = camera_io.read_colmap_cameras if src_fmt == "colmap" else camera_io.read_colmap_cameras_bin
        cams = read(args.input)
        if args.camera_id is not None:
            if args.camera_id not in cams:
                raise InvalidArgumentError(f"--camera-id: expected one of {sorted(cams)}, got {args.camera_id}")
            cams = {args.camera_id: cams[args.camera_id]}
        if dst_fmt in ("colmap", "colmap-bin"):
            if dst_fmt == "colmap-bin":
                camera_io.write_colmap_cameras_bin(args.output, cams, drop_pose=args.drop_pose)
            else:
                camera_io.write_colmap_cameras_text(args.output, cams, drop_pose=args.drop_pose)
            return 0
        if len(cams) > 1:
            raise InvalidArgumentError(f"--camera-id: {args.input} holds cameras {sorted(cams)}; {dst_fmt} holds one, pick it")
        cam = next(iter(cams.values()))
    else:
        if args.camera_id is not None:
            raise InvalidArgumentError(f"--camera-id: {args.input} is not a COLMAP file")
        cam = camera_io.read_camera(args.input)
    camera_io.write_camera(args.output, cam, format=dst_fmt, drop_pose=args.drop_pose)
    return 0


def _matrix(name: str, m: np.ndarray) -> list[str]:
    rows = ["  [" + ", ".join(f"{v: .10g}" for v in r) + "]" for r in m]
    return [f"{name} ="] + rows


def _lens_field_of_view(cam: Camera, size: tuple[int, int]) -> str:
    """The angles between the rays through the outer edges of the middle row and column."""
    w, h = size
    k = cam.intrinsics
    edges = np.array([[-0.5, k.cy], [w - 0.5, k.cy], [k.cx, -0.5], [k.cx, h - 0.5]])
    rays, ok = cam.ray_from_pixel(edges)
    if not ok.all():
        return "field of view: the image edges lie beyond the lens's valid field"
    off = [math.degrees(math.acos(float(np.clip(r[2], -1.0, 1.0)))) for r in rays]

    def span(i: int, axis: int) -> float:
        # edges on both sides of the axis: the two off-axis angles add (right past 180 degrees,
        # where the angle between the two rays wraps); on one side, the angle between the rays
        if rays[i][axis] * rays[i + 1][axis] <= 0:
            return off[i] + off[i + 1]
        return math.degrees(math.acos(float(np.clip(rays[i] @ rays[i + 1], -1.0, 1.0))))

    hfov, vfov = span(0, 0), span(2, 1)
    return f"field of view: {hfov:.6f} deg horizontal, {vfov:.6f} deg vertical (edge to edge through the lens)"


def _info(args: argparse.Namespace) -> int:
    f = camera_io.read_camera(args.camera)
    cam, size = f.camera, f.image_size
    if args.size:
        size = args.size
    k = cam.intrinsics
    chapter = cam if isinstance(cam, ChapterCamera) else None
    standard = cam.to_standard() if isinstance(cam, ChapterCamera) else cam
    lines = [
        f"file: {args.camera}",
        f"convention: {'chapter' if chapter else 'standard'}",
        f"image size: {f'{size[0]} x {size[1]}' if size else 'unknown'}",
        f"fx = {k.fx!r} px, fy = {k.fy!r} px, cx = {k.cx!r} px, cy = {k.cy!r} px, skew = {k.skew!r}",
        "pixel convention: (0, 0) is the centre of the top-left pixel",
    ]
    if isinstance(standard, Camera):
        names = Camera.param_names(standard.model)
        lines.append(f"model: {standard.model} (lens {standard.lens}): " + ", ".join(f"{n} = {v!r}" for n, v in zip(names, standard.params.tolist())))
        lines.append(f"widest ray the lens images: {math.degrees(standard.max_angle):.6f} deg off axis")
    else:
        d = standard.distortion
        lines.append(f"distortion: {d.model} {d.coefficients.tolist()} (closed form {d.closed_form_direction})")
    if chapter is not None and chapter.radial is not None:
        lines.append(
            f"chapter radial (Eq. 4, mm): k1 = {chapter.radial[0]!r}, k2 = {chapter.radial[1]!r}; "
            f"pixel size {chapter.pixel_size_mm} mm; f = {chapter.focal_length_mm!r} mm"
        )
    if size and isinstance(standard, Camera):
        lines.append(_lens_field_of_view(standard, size))
    elif size:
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
