"""``camgeom render``: draw a mesh file through a camera; orbits, zoom sweeps, the dolly zoom and
the chapter's other cameras as options."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import InvalidArgumentError
from ._args import pair

MODELS = ("perspective", "weak-perspective", "affine", "orthographic")


def _factors(text: str) -> list[float]:
    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers (e.g. 1,1.5,2), got {text!r}") from None
    if not v or any(not (x > 0 and np.isfinite(x)) for x in v):
        raise argparse.ArgumentTypeError(f"expected positive factors, got {text!r}")
    return v


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "render",
        help="render a mesh through a camera (orbits, zoom, dolly zoom, the chapter's cameras)",
        description="Render MESH (OBJ with MTL textures, or PLY) through the camera in --camera "
        "(camgeom JSON, OpenCV YAML, COLMAP cameras.txt; lens distortion drawn exactly), or through "
        "a pinhole camera framing the mesh. With --orbit, --zoom-sweep or --dolly-zoom, writes one "
        "frame per view (OUT_0000.png, ...), an animated GIF and a strip of all views.",
    )
    p.add_argument("mesh", metavar="MESH", help="mesh file (.obj or .ply)")
    p.add_argument("--camera", metavar="CAM", help="camera file (default: a pinhole camera framing the mesh)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.png", help="output image (frames: OUT_0000.png ...)")
    p.add_argument("--size", type=pair("image size"), metavar="WxH", help="image size (default: the camera file's, else 800x600)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--orbit", type=int, metavar="N", help="N frames on a circle around the mesh centre")
    g.add_argument("--zoom-sweep", type=_factors, metavar="F,F,...", help="focal lengths scaled by each factor")
    g.add_argument("--dolly-zoom", type=_factors, metavar="F,F,...", help="focal lengths scaled by each factor, the camera moved back as much")
    g.add_argument("--models", metavar="M,M,...", help=f"the same view through several of the chapter's cameras: {', '.join(MODELS)}")
    p.add_argument("--elevation", type=float, default=0.0, help="orbit elevation in degrees (default 0)")
    p.add_argument("--shading", choices=["flat", "lambert"], default="lambert")
    p.add_argument("--supersample", type=int, default=3, help="samples per pixel side, odd (default 3)")
    p.add_argument("--cull-back-faces", action="store_true")
    p.add_argument("--depth", metavar="DEPTH.tif", help="also write the depth (camera Z, float32 TIFF; NaN where empty)")
    p.add_argument("--mp4", action="store_true", help="with several views, also write OUT.mp4 (needs imageio-ffmpeg)")
    p.add_argument("--fps", type=float, default=12.0, help="animation frame rate (default 12)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)


def _framing_camera(vertices: np.ndarray, size: tuple[int, int]):
    """A pinhole camera (60 degrees across) looking at the mesh's bounding sphere from -Z and a
    little above (world -Y up), at the distance that fits it in the image."""
    from .. import Intrinsics, PinholeCamera, Rigid3

    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    c = 0.5 * (lo + hi)
    r = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-9)
    w, h = size
    f = 0.5 * w / np.tan(np.radians(30.0))
    dist = 1.1 * r * f / (0.5 * min(w, h)) + r
    eye = c + dist * np.array([0.0, -0.35, -1.0]) / np.linalg.norm([0.0, -0.35, -1.0])
    pose = Rigid3.look_at(eye, c, [0.0, -1.0, 0.0])
    return PinholeCamera(Intrinsics(f, f, 0.5 * (w - 1), 0.5 * (h - 1)), cam_from_world=pose), c


def _chapter_cameras(names: list[str], cam, vertices: np.ndarray, size: tuple[int, int]):
    """(name, camera) per requested model, all approximating the perspective view ``cam``."""
    from .. import AffineCamera, OrthographicCamera, PinholeCamera, WeakPerspectiveCamera

    K, R, T = cam.intrinsics.K, cam.R, cam.T
    wp = WeakPerspectiveCamera.from_points(K, R, T, vertices)
    out = []
    for n in names:
        if n == "perspective":
            out.append((n, PinholeCamera(cam.intrinsics, cam_from_world=cam.cam_from_world)))
        elif n == "weak-perspective":
            out.append((n, wp))
        elif n == "orthographic":
            k = cam.intrinsics
            out.append((n, OrthographicCamera(k.fx / wp.z_bar, k.fy / wp.z_bar, k.cx, k.cy, R, T)))
        elif n == "affine":
            # The affine camera closest (least squares) to the perspective view of the vertices.
            px, ok = PinholeCamera(cam.intrinsics, cam_from_world=cam.cam_from_world).project(vertices)
            out.append((n, AffineCamera.estimate(vertices[ok], px[ok])))
        else:
            raise InvalidArgumentError(f"models: expected names among {', '.join(MODELS)}, got {n!r}")
    return out, wp


def _strip(frames: list[np.ndarray], limit: int = 8) -> np.ndarray:
    """Up to ``limit`` frames side by side (evenly picked), separated by 4 white columns."""
    idx = np.linspace(0, len(frames) - 1, min(limit, len(frames))).round().astype(int)
    sep = np.full((frames[0].shape[0], 4, 3), 255, np.uint8)
    parts = []
    for i in idx:
        parts += [frames[i], sep]
    return np.concatenate(parts[:-1], axis=1)


def run(args: argparse.Namespace) -> int:
    from .. import Renderer, dolly_zoom, orbit, zoom_sweep
    from ..camera_io import read_camera
    from ..imageio import write_image
    from ..rendering import Rendering, _atomic, load_mesh, write_animation, write_frames

    meshes = load_mesh(args.mesh)
    vertices = np.concatenate([m.vertices for m in meshes])
    size = args.size
    if args.camera:
        cf = read_camera(args.camera)
        cam = cf.camera
        size = size or cf.image_size or (800, 600)
        centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    else:
        size = size or (800, 600)
        cam, centre = _framing_camera(vertices, size)
    # Only what is written: 8-bit colour (the PNG's own rounding of the float colour), and depth
    # with --depth.
    outputs = ("color", "depth") if args.depth else ("color",)
    opts = dict(shading=args.shading, supersample=args.supersample, cull_back_faces=args.cull_back_faces, outputs=outputs, color_dtype="uint8")
    out = Path(args.output)

    def say(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    views: list[tuple[str, Rendering]] = []
    std_cam = cam.to_standard() if hasattr(cam, "to_standard") else cam
    if args.orbit is not None:
        if not (1 <= args.orbit <= 10000):
            raise InvalidArgumentError(f"orbit: expected 1 to 10000 frames, got {args.orbit}")
        eye = std_cam.center
        up = -std_cam.R[1]
        radius = float(np.linalg.norm(eye - centre))
        poses = orbit(centre, eye, up, radius, args.orbit, elevation=np.radians(args.elevation))
        r = Renderer(std_cam, size, **opts)
        for i, pose in enumerate(poses):
            say(f"render: frame {i + 1}/{len(poses)}")
            views.append((f"frame {i}", Rendering(*r.render(meshes, cam_from_world=pose))))
    elif args.zoom_sweep or args.dolly_zoom:
        cams = zoom_sweep(std_cam, args.zoom_sweep) if args.zoom_sweep else dolly_zoom(std_cam, centre, args.dolly_zoom)
        for i, c in enumerate(cams):
            say(f"render: view {i + 1}/{len(cams)} (f = {c.intrinsics.fx:.1f} px)")
            views.append((f"f={c.intrinsics.fx:.1f}", Rendering(*Renderer(c, size, **opts).render(meshes))))
    elif args.models:
        names = [n.strip() for n in args.models.split(",") if n.strip()]
        cams, wp = _chapter_cameras(names, std_cam, vertices, size)
        diag = wp.diagnose(vertices)
        print(
            f"weak perspective: relative depth range {diag['relative_depth_range']:.4f} "
            f"(the chapter asks for < 0.05), largest pixel difference from perspective {diag['max_pixel_difference']:.2f} px"
        )
        for n, c in cams:
            say(f"render: {n}")
            views.append((n, Rendering(*Renderer(c, size, **opts).render(meshes))))
    else:
        views.append(("view", Rendering(*Renderer(std_cam, size, **opts).render(meshes))))

    frames = [v.image for _, v in views]
    if len(frames) == 1:
        _atomic(out, lambda t: write_image(t, frames[0]))
        print(f"wrote {out} ({size[0]}x{size[1]}, {int(views[0][1].mask.sum())} pixels drawn)")
    else:
        paths = write_frames(out.with_suffix(""), frames)
        gif = write_animation(out.with_suffix(".gif"), frames, fps=args.fps)
        _atomic(out, lambda t: write_image(t, _strip(frames)))
        print(f"wrote {len(paths)} frames {paths[0].name} .. {paths[-1].name}, {gif.name} and the strip {out.name}")
        if args.mp4:
            print(f"wrote {write_animation(out.with_suffix('.mp4'), frames, fps=args.fps).name}")
    if args.depth:
        depth = views[0][1].depth
        _atomic(Path(args.depth), lambda t: write_image(t, depth))
        print(f"wrote {args.depth} (camera Z of {'the first view' if len(views) > 1 else 'the view'})")
    return 0
