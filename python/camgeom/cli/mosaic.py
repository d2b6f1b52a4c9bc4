"""``camgeom mosaic``: blend N images into one canvas, from their homographies, from
correspondences between them (aligned first: match graph, reference, bundle adjustment), or from
the images alone (their features matched, then aligned as correspondences)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable, TextIO

import numpy as np

from .._files import check_output_folder
from ..errors import CamgeomError, InvalidArgumentError
from ._args import POSITIVE, add_max_image_pixels, integer
from ._homography_spec import parse_homography

SURFACES = ["plane", "cylinder", "sphere", "auto"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    p = sub.add_parser(
        "mosaic",
        help="build a mosaic (or a panorama) from images",
        description="Blend IMAGEs into one canvas. Where each image lands comes from --homographies "
        "(one ref_from_image per image: x_ref ~ H x_image, pixels, (0, 0) = centre of the top-left pixel), "
        "from --matches (correspondences between pairs of images: they are verified, the images that "
        "match nothing or form a group apart are left out and named, the rest aligned by a bundle "
        "adjustment), or from the images alone (SIFT features matched between every pair of images, or "
        "along the file order for large sets, then aligned as --matches). The output has an alpha channel (coverage) where its format has one; JPEG is flattened on "
        "black. Stages report progress on stderr; the results on stdout.",
    )
    p.add_argument("images", nargs="+", metavar="IMAGE", help="input images (PNG, TIFF, JPEG...)")
    p.add_argument(
        "-o",
        "--output",
        "--out",
        required=True,
        metavar="OUT",
        help="output image (PNG keeps the alpha channel); a .zarr (Zarr v3 multiscale) or .tif/.tiff (tiled "
        "pyramidal BigTIFF) canvas is made chunk by chunk on Dask (planar mosaics), the same pixels",
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--homographies",
        nargs="+",
        metavar="SPEC",
        help="one ref_from_image per image, in order: 'identity', a 3x3 text file, a CSV of correspondences "
        "(x_src,y_src = image, x_dst,y_dst = reference pixels) to estimate it from, or ALIGNMENT.json#IMAGE; "
        "factors joined by '@' are multiplied (A@B: B first), '^-1' inverts one (graf: img2 on img3's plane is "
        "H1to3p@H1to2p^-1). A single ALIGNMENT.json gives every image its own entry, by file name",
    )
    src.add_argument(
        "--matches",
        metavar="MATCHES.csv",
        help="correspondences: a CSV with columns image_a,image_b,x_a,y_a,x_b,y_b, one row per matched "
        "pixel pair, images named by file name, stem or 0-based index",
    )
    p.add_argument("--threshold", type=POSITIVE, default=3.0, help="RANSAC inlier threshold, pixels (default 3)")
    p.add_argument(
        "--surface",
        choices=SURFACES,
        default="plane",
        help="project onto the reference's plane (default), a cylinder or a sphere (a camera turning about its "
        "centre: rotations and focal length are fitted), or 'auto': the rotation model where it explains the "
        "matches, on a cylinder (a sphere if the views reach beyond 45 degrees of latitude) when they span "
        "more than 100 degrees of longitude, the plane otherwise",
    )
    p.add_argument(
        "--reference",
        type=image_name,
        metavar="IMAGE",
        help="the reference image (file name, stem or 0-based index): with --matches, the plane (or the "
        "frame) the others are aligned on (default: the match graph's centre); with --homographies, they are "
        "re-expressed relative to it",
    )
    p.add_argument("--save-alignment", metavar="FILE.json", help="write the homographies (and rotations, focal length) here")
    p.add_argument("--graph", metavar="GRAPH.png", help="draw the match graph here (with --matches or from the images alone)")
    p.add_argument("--blend", choices=["feather", "multiband", "average", "first", "last"], default="feather")
    p.add_argument("--levels", type=integer(1, 7), help="multiband pyramid levels (1 to 7, default 5)")
    p.add_argument("--seams", choices=["none", "distance", "graphcut"], help="seam finder (default: distance for multiband, none otherwise)")
    p.add_argument("--gain", action="store_true", help="compensate gains between images (one per image)")
    p.add_argument("--gain-per-channel", action="store_true", help="compensate gains per image and channel")
    p.add_argument("--interpolation", choices=["nearest", "bilinear", "bicubic"], default="bilinear")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--chunk", type=integer(16, 1 << 16), default=2048, help="with a .zarr or .tif output: chunk side, pixels (default 2048)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS", help="with a .zarr or .tif output: run on this Dask scheduler (tcp://host:8786)")
    where.add_argument("--workers", type=integer(1, 4096), help="with a .zarr or .tif output: run on a local cluster of this many processes")
    add_max_image_pixels(p)
    p.set_defaults(func=run)


def image_name(text: str) -> str:
    """An argparse type for an image named by file name, stem or 0-based index (not negative)."""
    if text.lstrip("-").isdigit() and text.startswith("-"):
        raise argparse.ArgumentTypeError(f"expected an image name or a 0-based index, got {text}")
    return text


def reference_index(name: str, names: list[str]) -> int:
    """The image ``--reference`` names: by file name, path, stem or 0-based index."""
    for k, n in enumerate(names):
        if name in (n, Path(n).name, Path(n).stem):
            return k
    if name.isdigit():
        if int(name) < len(names):
            return int(name)
        raise InvalidArgumentError(f"reference: expected an image index from 0 to {len(names) - 1}, got {name}")
    raise InvalidArgumentError(f"reference: expected one of the images ({', '.join(Path(n).name for n in names)}) or an index, got {name!r}")


def progress_bar(stream: TextIO, label: str = "mosaic", width: int = 30) -> Callable[[int, int, str], None]:
    """A progress(done, total, stage) callback drawing one updating line per stage on ``stream``."""

    def show(done: int, total: int, stage: str) -> None:
        filled = width * done // max(total, 1)
        stream.write(f"\r{label} {stage:<8} [{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
        if done >= total:
            stream.write("\n")
        stream.flush()

    return show


def output_channels(path: str, dtype: np.dtype, colour: int) -> int:
    """The channels the output gets: colour and alpha (coverage) where the format stores them,
    colour alone (flattened) where it has no alpha; refused before the work where it stores
    neither."""
    from ..imageio import check_image_writable

    try:
        check_image_writable(path, dtype.name, colour + 1)
        return colour + 1
    except InvalidArgumentError:
        check_image_writable(path, dtype.name, colour)
        return colour


def stage(args: argparse.Namespace, text: str) -> None:
    if not args.quiet:
        print(text, file=sys.stderr, flush=True)


def homographies_from_specs(args: argparse.Namespace, names: list[str], sizes: list[tuple[int, int]]) -> Any:
    """An Alignment (planar) from --homographies: one SPEC per image, or one alignment file."""
    from ..stitch import Alignment, load_alignment

    specs = args.homographies
    if len(specs) == 1 and len(names) > 1 and specs[0].lower().endswith(".json") and "#" not in specs[0]:
        a = load_alignment(specs[0])
        order = [a.index(n) for n in names]
        return Alignment(
            motion=a.motion,
            names=names,
            sizes=sizes,
            reference=order.index(a.reference) if a.reference in order else 0,
            ref_from_image=[a.ref_from_image[k] for k in order],
            cam_from_world=[a.cam_from_world[k] for k in order] if a.cam_from_world else [],
            intrinsics=[a.intrinsics[k] for k in order] if a.intrinsics else [],
            focal=a.focal,
            left_out=[(order.index(k), why, [order.index(g) for g in group if g in order]) for k, why, group in a.left_out if k in order],
            rms=a.rms,
        )
    if len(specs) != len(names):
        raise InvalidArgumentError(f"homographies: expected one per image ({len(names)}), got {len(specs)}")
    hs = [parse_homography(s, threshold=args.threshold, what="homographies") for s in specs]
    ref = next((k for k, h in enumerate(hs) if np.allclose(h, np.eye(3), atol=0, rtol=0)), 0)
    return Alignment(motion="planar", names=names, sizes=sizes, reference=ref, ref_from_image=hs)


def align(args: argparse.Namespace, names: list[str], paths: list[str], sizes: list[tuple[int, int]], images: list[np.ndarray]) -> tuple[Any, list[Any]]:
    """Correspondences (from --matches, or the images alone), then the alignment for the surface."""
    from .. import align_images
    from ..stitch import alignment_from_result, candidate_pairs, match_pairs, read_matches

    if args.matches:
        matches = read_matches(args.matches, paths)
        stage(args, f"correspondences: {sum(len(m[2]) for m in matches)} matched pixels in {len(matches)} pairs of images, from {args.matches}")
    else:
        stage(args, f"correspondences: from the images alone (SIFT features, {len(candidate_pairs(len(images)))} candidate pairs)")
        matches = match_pairs(images, progress=None if args.quiet else progress_bar(sys.stderr))
        stage(args, f"correspondences: {sum(len(m[2]) for m in matches)} matches in {len(matches)} pairs of images")
    reference = None if args.reference is None else reference_index(args.reference, names)
    kw = dict(reference=reference, threshold=args.threshold)
    motion = "rotation" if args.surface in ("cylinder", "sphere") else "planar"
    res = align_images(sizes, matches, motion=motion, **kw)
    if args.surface == "auto":
        try:
            rot = align_images(sizes, matches, motion="rotation", **kw)
        except CamgeomError as e:
            stage(args, f"alignment: the rotation model does not fit ({e}); on the plane")
            rot = None
        # The rotation model (3 parameters per image and one focal length against 8) explains
        # the matches when it fits about as well as free homographies.
        if rot is not None and rot.rms <= 1.25 * res.rms + 0.2:
            res = rot
    verified = sum(1 for p in res.pairs if p[4])
    stage(args, f"alignment: {verified} of {len(res.pairs)} pairs verified, bundle adjustment in {res.iterations} iterations")
    return alignment_from_result(res, names, sizes), list(res.pairs)


def surface_for(args: argparse.Namespace, a: Any) -> str:
    """The surface to project on: as asked, or from the rotations' spread for 'auto'."""
    if args.surface != "auto":
        return str(args.surface)
    if a.motion != "rotation":
        return "plane"
    dirs = np.array([r.T @ [0, 0, 1.0] for r in a.cam_from_world if r is not None])
    lon = np.degrees(np.sort(np.arctan2(dirs[:, 0], dirs[:, 2])))
    lat = np.degrees(np.arctan2(dirs[:, 1], np.hypot(dirs[:, 0], dirs[:, 2])))
    hfov = max(np.degrees(2 * np.arctan(w / 2 / a.focal)) for w, _ in a.sizes)
    vfov = max(np.degrees(2 * np.arctan(h / 2 / a.focal)) for _, h in a.sizes)
    # The longitudes covered: the turn less the largest gap between optical axes, plus a view.
    gaps = np.diff(np.concatenate([lon, [lon[0] + 360]]))
    span = 360 - gaps.max() + hfov
    if span < 100:
        return "plane"
    # A cylinder stretches heights as tan(latitude): beyond 45 degrees, a sphere.
    return "sphere" if (np.abs(lat) + vfov / 2).max() > 45 else "cylinder"


TILED = (".zarr", ".tif", ".tiff")


def write_tiled(args: argparse.Namespace, paths: list[str], homographies: list[Any], names: list[str], idx: list[int], opts: dict[str, Any]) -> int:
    """The planar mosaic made chunk by chunk on Dask and written to a .zarr or .tif canvas."""
    from ..tiled import tiled_mosaic

    reference = idx.index(reference_index(args.reference, names)) if args.homographies and args.reference is not None else None
    progress = opts.pop("progress")
    tm = tiled_mosaic(paths, homographies, chunk=args.chunk, max_image_pixels=args.max_image_pixels, reference=reference, progress=progress, **opts)
    h, w = tm.array.shape[:2]
    place = f"on the scheduler {args.scheduler}" if args.scheduler else f"on {args.workers} local workers" if args.workers else "on threads"
    stage(args, f"compositing: {len(tm.sources)} chunks of {args.chunk} px {place}")
    levels = tm.write(args.output, scheduler=args.scheduler, workers=args.workers, progress=progress)
    x, y = tm.offset
    print(f"canvas {w}x{h}, offset ({x}, {y}): canvas pixel (u, v) is reference pixel (u + {x}, v + {y}); {levels} pyramid levels in {args.output}")
    if opts["gain_compensation"]:
        print("gains: " + "; ".join(" ".join(f"{g:.4f}" for g in row) for row in tm.gains))
    return 0


def run(args: argparse.Namespace) -> int:
    from .. import mosaic, mosaic_rotations
    from ..imageio import read_image, write_image
    from ..stitch import describe_left_out, draw_match_graph, save_alignment

    check_output_folder(args.output)
    tiled = Path(args.output).suffix.lower() in TILED
    if not tiled and (args.scheduler or args.workers):
        raise InvalidArgumentError("scheduler: --scheduler and --workers make a tiled canvas: give a .zarr or .tif output")
    for extra in (args.save_alignment, args.graph):
        if extra:
            check_output_folder(extra)
    if args.graph and args.homographies:
        raise InvalidArgumentError("graph: a match graph needs correspondences (--matches or the images alone), not --homographies")
    paths = list(args.images)
    # Images are named by their file names (what an alignment file records), or by the paths
    # given where two share a file name.
    names = [Path(p).name for p in paths]
    if len(set(names)) < len(names):
        names = paths
    if args.reference is not None:
        reference_index(args.reference, names)
    images: list[np.ndarray] = []
    if tiled and args.homographies:
        from ..tiled import _header

        # The chunks read the images where they are made: here, only their headers.
        heads = [_header(p) for p in paths]
        sizes = [h[0] for h in heads]
        dtype, colour = np.dtype(heads[0][2]), 1 if heads[0][1] <= 2 else 3
    else:
        stage(args, f"reading: {len(paths)} images")
        images = [read_image(p, max_pixels=args.max_image_pixels) for p in paths]
        sizes = [(im.shape[1], im.shape[0]) for im in images]
        dtype, colour = images[0].dtype, 1 if images[0].ndim == 2 or images[0].shape[2] <= 2 else 3
    if tiled:
        if dtype not in (np.uint8, np.uint16):
            raise InvalidArgumentError(f"output: {args.output}: a tiled canvas holds uint8 or uint16 samples, the images are {dtype}")
        keep_alpha = True
    else:
        keep_alpha = output_channels(args.output, dtype, colour) > colour
    pairs: list[Any] = []
    if args.homographies:
        if args.surface == "auto":
            raise InvalidArgumentError("surface: 'auto' chooses from the correspondences' fit; give --matches, or a surface")
        a = homographies_from_specs(args, names, sizes)
    else:
        a, pairs = align(args, names, paths, sizes, images)
        for line in describe_left_out(a):
            print(line)
        kept = sum(h is not None for h in a.ref_from_image)
        extra = f", focal length {a.focal:.2f} px" if a.focal else ""
        print(f"aligned {kept} of {len(names)} images on {Path(names[a.reference]).name} ({a.motion}){extra}, RMS {a.rms:.3f} px")
    if args.save_alignment:
        save_alignment(args.save_alignment, a)
        print(f"alignment written to {args.save_alignment}")
    if args.graph:
        draw_match_graph(args.graph, a, pairs)
        print(f"match graph drawn in {args.graph}")
    surface = surface_for(args, a)
    idx = [k for k, h in enumerate(a.ref_from_image) if h is not None]
    gain: bool | str = "channel" if args.gain_per_channel else bool(args.gain)
    opts = dict(
        blend=args.blend,
        levels=args.levels,
        seams=args.seams,
        gain_compensation=gain,
        interpolation=args.interpolation,
        alpha=keep_alpha,
        progress=None if args.quiet else progress_bar(sys.stderr),
    )
    if tiled:
        if surface != "plane":
            raise InvalidArgumentError(f"surface: tiled canvases are planar; a {surface} panorama goes to PNG, TIFF or JPEG in memory")
        return write_tiled(args, [paths[k] for k in idx], [a.ref_from_image[k] for k in idx], names, idx, opts)
    used = [images[k] for k in idx]
    if surface == "plane":
        # With given homographies, --reference re-expresses them relative to that image.
        reference = idx.index(reference_index(args.reference, names)) if args.homographies and args.reference is not None else None
        result = mosaic(used, [a.ref_from_image[k] for k in idx], reference=reference, **opts)
        out = result.image
        h, w = out.shape[:2]
        x, y = result.offset
        where = f"canvas {w}x{h}, offset ({x}, {y}): canvas pixel (u, v) is reference pixel (u + {x}, v + {y})"
    else:
        if a.motion != "rotation":
            raise InvalidArgumentError(f"surface: a {surface} needs the rotations of a turning camera; the alignment is {a.motion}")
        pano = mosaic_rotations(used, [a.cam_from_world[k] for k in idx], [a.intrinsics[k] for k in idx], surface=surface, **opts)
        result, out = pano, pano.image
        h, w = out.shape[:2]
        turn = ", a full turn" if pano.wraps else ""
        where = f"canvas {w}x{h} on a {surface}, {pano.pixels_per_radian:.2f} px per radian{turn}"
    write_image(args.output, out)
    print(where)
    if gain:
        print("gains: " + "; ".join(" ".join(f"{g:.4f}" for g in row) for row in result.gains))
    return 0
