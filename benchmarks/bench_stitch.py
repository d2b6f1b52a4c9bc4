"""Mosaics from photographs alone, end to end: camgeom against cv2.Stitcher on the same images.

Both start from the decoded images in memory and end with the blended canvas: features, matching,
alignment, seams, gains and multi-band blending. camgeom runs ``stitch.match_pairs`` (SIFT,
ratio test), ``align_images`` (verification, bundle adjustment) and ``mosaic`` /
``mosaic_rotations`` with multi-band blending, graph-cut seams and gain compensation, which is
what cv2.Stitcher does by default (its GraphCutSeamFinder, MultiBandBlender and exposure
compensator); OpenCV finds its own features (its default detector) at its default registration
resolution (0.6 MP: the images here are below it).

- SCANS: six overlapping views of a textured plane (a 3 x 2 grid of 640 x 480 views, each
  with its own rotation, scale and a little perspective, rendered exactly from a texture of
  photographs), and graf img1-img4, a planar wall (``cv2.Stitcher_SCANS``, affine model; camgeom
  fits homographies).
- PANORAMA: 12 views 640 x 480 (f = 520 px) of a camera turning a full circle in steps of 30
  degrees with a little tilt, rendered exactly (each view's pixel rays looked up in a
  cylindrical texture of six photographs side by side); camgeom's rotation model on a
  cylinder, ``cv2.Stitcher_PANORAMA`` (spherical warper by default).

Times are medians of runs alternated between the two; ratio = OpenCV time / camgeom time (above
1: camgeom faster). Each row also says whether each side used every image.

    .venv/bin/python benchmarks/bench_stitch.py [--repeats 3] [--out FILE]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds_alternated
from camgeom.stitch import alignment_from_result, match_pairs
from PIL import Image

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "graf"


def graf_scans() -> list[np.ndarray]:
    return [np.asarray(Image.open(DATA / f"img{k}.png").convert("RGB")) for k in (1, 2, 3, 4)]


def plane_views(w: int = 640, h: int = 480) -> list[np.ndarray]:
    """Six views of a plane: view k's pixels land on the plane at ``plane_from_view[k]`` (a 3 x 2
    grid 420 px and 320 px apart, rotations within 4.6 degrees, scales 0.9-1.1, perspective up
    to 1e-4 / px), looked up in a texture of graf img1 and scikit-image's astronaut and coffee
    side by side (1000 px high): no repeated scene, known homographies."""
    from skimage import data

    photos = [Image.open(DATA / "img1.png").convert("RGB"), Image.fromarray(data.astronaut()), Image.fromarray(data.coffee())]
    tex = np.concatenate([np.asarray(p.resize((round(p.width * 1000 / p.height), 1000), Image.BICUBIC)) for p in photos], axis=1)
    rng = np.random.default_rng(11)
    views = []
    # The grid starts inside the texture, so that every view sees texture only.
    shift = np.array([[1, 0, 150.0], [0, 1, 120.0], [0, 0, 1]])
    for k in range(6):
        r, c = divmod(k, 3)
        a, s = rng.uniform(-0.08, 0.08), rng.uniform(0.9, 1.1)
        p, q = rng.uniform(-1e-4, 1e-4, 2)
        plane_from_view = shift @ np.array([[s * np.cos(a), -s * np.sin(a), c * 420.0], [s * np.sin(a), s * np.cos(a), r * 320.0], [p, q, 1.0]])
        views.append(cv2.warpPerspective(tex, plane_from_view, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP))
    return views


def turning_views(n: int = 12, w: int = 640, h: int = 480, f: float = 520.0) -> list[np.ndarray]:
    """A camera turning about its centre, each view rendered from a cylindrical texture (graf
    img1 and img6 and four of scikit-image's sample photographs side by side around the turn,
    each 640 px high): exact rotations, no parallax, no repeated scene."""
    from skimage import data

    photos = [Image.open(DATA / "img1.png").convert("RGB"), Image.open(DATA / "img6.png").convert("RGB")]
    photos += [Image.fromarray(getattr(data, n)()) for n in ("astronaut", "coffee", "chelsea", "rocket")]
    tex = np.concatenate([np.asarray(p.resize((round(p.width * 640 / p.height), 640), Image.BICUBIC)) for p in photos], axis=1)
    th_, tw_ = tex.shape[:2]
    K = np.array([[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1.0]])
    ys, xs = np.mgrid[0:h, 0:w]
    pix = np.stack([xs, ys, np.ones_like(xs)], -1).reshape(-1, 3).astype(float)
    rng = np.random.default_rng(0)
    views = []
    for k in range(n):
        yaw, tilt = 2 * np.pi * k / n, rng.uniform(-0.05, 0.05)
        world_from_cam = camgeom.matrix_from_rvec([0, yaw, 0]) @ camgeom.matrix_from_rvec([tilt, 0, 0])
        d = pix @ np.linalg.inv(K).T @ world_from_cam.T
        lon = np.arctan2(d[:, 0], d[:, 2])
        hgt = d[:, 1] / np.hypot(d[:, 0], d[:, 2])
        # Cylinder of radius tw / (2 pi) texels: longitude to x, height to y about the middle.
        r = tw_ / (2 * np.pi)
        mx = ((lon % (2 * np.pi)) * r).astype(np.float32).reshape(h, w)
        my = (hgt * r + (th_ - 1) / 2).astype(np.float32).reshape(h, w)
        views.append(cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP))
    return views


def camgeom_stitch(images: list[np.ndarray], motion: str) -> tuple[np.ndarray, int]:
    sizes = [(im.shape[1], im.shape[0]) for im in images]
    names = [str(k) for k in range(len(images))]
    res = camgeom.align_images(sizes, match_pairs(images), motion=motion)
    a = alignment_from_result(res, names, sizes)
    idx = [k for k, hm in enumerate(a.ref_from_image) if hm is not None]
    used = [images[k] for k in idx]
    opts = dict(blend="multiband", seams="graphcut", gain_compensation=True)
    if motion == "planar":
        out = camgeom.mosaic(used, [a.ref_from_image[k] for k in idx], **opts).image
    else:
        out = camgeom.mosaic_rotations(used, [a.cam_from_world[k] for k in idx], [a.intrinsics[k] for k in idx], surface="cylinder", **opts).image
    return out, len(idx)


def opencv_stitch(images: list[np.ndarray], mode: int) -> tuple[np.ndarray | None, int]:
    st = cv2.Stitcher_create(mode)
    status, pano = st.stitch([im[..., ::-1].copy() for im in images])
    if status != cv2.Stitcher_OK:
        return None, 0
    return pano, len(st.component())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out")
    args = ap.parse_args()
    cv2.setNumThreads(0)
    lines = [
        "### stitching from images alone (camgeom vs cv2.Stitcher)",
        "",
        "| case | camgeom (s) | images used | cv2.Stitcher (s) | images used | ratio |",
        "|---|---|---|---|---|---|",
    ]
    cases = [
        ("six views of a plane, 640x480 (SCANS)", plane_views(), "planar", cv2.Stitcher_SCANS),
        ("graf img1-img4, planar (SCANS)", graf_scans(), "planar", cv2.Stitcher_SCANS),
        ("12 views of a full turn, 640x480 (PANORAMA)", turning_views(), "rotation", cv2.Stitcher_PANORAMA),
    ]
    for label, images, motion, mode in cases:
        used: dict[str, int] = {}

        def ours() -> None:
            used["camgeom"] = camgeom_stitch(images, motion)[1]

        def theirs() -> None:
            used["opencv"] = opencv_stitch(images, mode)[1]

        t_ours, t_cv = median_seconds_alternated(ours, theirs, args.repeats)
        n = len(images)
        lines.append(f"| {label} | {t_ours:.2f} | {used['camgeom']}/{n} | {t_cv:.2f} | {used['opencv']}/{n} | {t_cv / t_ours:.2f} |")
        print(lines[-1], flush=True)
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
