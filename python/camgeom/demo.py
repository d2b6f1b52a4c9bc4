"""The main job, end to end: map a planar surface from one image into another, and mosaic them.

The scene ships with camgeom (``camgeom/scenes/plane_scene``, inside the package so that an installed camgeom has it); :func:`make_scene` made it: a poster on
the world plane Z_w = 0, seen by two pinhole cameras through camgeom's own model, so the true
homography between the views is known exactly (chapter Eq. 28: ``image_from_plane = K [r1 r2 T]``
per view, and ``view2_from_view1 = image2_from_plane @ inv(image1_from_plane)``). Its
correspondences are projections of random poster points with 0.3 px noise, a quarter of them
replaced by outliers.

:func:`run` then does what a user does with two photographs of a plane: estimate the homography
robustly from the correspondences (8 degrees of freedom, so >= 4 pairs, no three collinear),
map every pixel of view 1 into view 2, and blend both into one mosaic with an alpha channel.
"""

from __future__ import annotations

import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from . import _camgeom as cg
from ._files import save_picture, write_text
from .imageio import read_image, write_image

SCENE_DIR = Path(__file__).resolve().parent / "scenes" / "plane_scene"

VIEW_SIZE = (640, 480)  # (width, height) of both views, pixels
POSTER_SIZE = (1800, 1100)  # poster texture, pixels; one texture pixel = 1 mm on the plane
NOISE_PX = 0.3
OUTLIER_FRACTION = 0.25


def _poster(rng: np.random.Generator) -> np.ndarray:
    """A textured poster: colour gradients, a checker border, discs and text (Pillow drawing)."""
    from PIL import Image, ImageDraw, ImageFont

    w, h = POSTER_SIZE
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = np.stack(
        [
            120 + 100 * np.sin(xx / 97.0),
            120 + 100 * np.sin(yy / 71.0 + 1.0),
            120 + 100 * np.cos((xx + yy) / 133.0),
        ],
        axis=-1,
    )
    img = Image.fromarray(np.clip(base, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(img)
    sq = 30
    for i in range(0, w, sq):  # checker border along the edges
        for j in (0, h - sq):
            if (i // sq + j // sq) % 2 == 0:
                draw.rectangle([i, j, i + sq - 1, j + sq - 1], fill=(20, 20, 20))
    for j in range(sq, h - sq, sq):
        for i in (0, w - sq):
            if (i // sq + j // sq) % 2 == 0:
                draw.rectangle([i, j, i + sq - 1, j + sq - 1], fill=(20, 20, 20))
    for _ in range(220):
        cx, cy = rng.uniform(60, w - 60), rng.uniform(60, h - 60)
        r = rng.uniform(8, 40)
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        draw.ellipse([cx - r, cy - r, cx + r, cy + r], fill=colour, outline=(255, 255, 255), width=2)
    try:
        font = ImageFont.load_default(size=110)
    except TypeError:  # Pillow < 10.1 has no scalable default font
        font = ImageFont.load_default()
    draw.text((w / 2, h / 2), "camgeom", fill=(255, 255, 255), anchor="mm", font=font, stroke_width=4, stroke_fill=(0, 0, 0))
    return np.asarray(img)


def _plane_from_texture() -> np.ndarray:
    """Texture pixels (centre convention) to plane coordinates (X_w, Y_w) in mm, origin at the poster centre."""
    w, h = POSTER_SIZE
    return np.array([[1.0, 0.0, -(w - 1) / 2], [0.0, 1.0, -(h - 1) / 2], [0.0, 0.0, 1.0]])


def _cameras() -> list[cg.PinholeCamera]:
    """Two views of the poster from the left and from the right, both looking at its centre."""
    K = cg.Intrinsics(520.0, 520.0, (VIEW_SIZE[0] - 1) / 2, (VIEW_SIZE[1] - 1) / 2)
    up = [0.0, -1.0, 0.0]  # the poster's top (-Y_w) appears at the top of the images
    eyes = ([-640.0, -60.0, -820.0], [560.0, 70.0, -760.0])
    targets = ([-350.0, 0.0, 0.0], [320.0, 30.0, 0.0])
    cams = []
    for eye, target in zip(eyes, targets):
        pose = cg.Rigid3.look_at(eye, target, up)
        cams.append(cg.PinholeCamera(K, cam_from_world=pose))
    return cams


def _image_from_texture(cam: cg.PinholeCamera) -> np.ndarray:
    """Eq. 28 for the plane Z_w = 0: columns 1, 2 and 4 of M = K [R | T], then texture to plane."""
    M = cam.projection_matrix
    return M[:, [0, 1, 3]] @ _plane_from_texture()


def make_scene(out_dir: Path = SCENE_DIR, *, seed: int = 7, n_pairs: int = 400) -> None:
    """Render the two views and their correspondences into ``out_dir`` (what ships in camgeom/scenes/)."""
    rng = np.random.default_rng(seed)
    out_dir.mkdir(parents=True, exist_ok=True)
    poster = _poster(rng)
    cams = _cameras()
    views = []
    for i, cam in enumerate(cams, start=1):
        H = _image_from_texture(cam)
        view, _ = cg.warp_perspective(poster, H, size=VIEW_SIZE, interpolation="bicubic", border="constant", border_value=[70, 70, 80])
        write_image(out_dir / f"view{i}.png", view)
        views.append(H)
    truth = views[1] @ np.linalg.inv(views[0])
    truth /= truth[2, 2]
    np.savetxt(out_dir / "H_view2_from_view1.txt", truth, fmt="%.17g")

    # Correspondences: poster points seen in both views, through the full camera model.
    w, h = POSTER_SIZE
    tex = np.column_stack([rng.uniform(0, w - 1, 4 * n_pairs), rng.uniform(0, h - 1, 4 * n_pairs)])
    plane = (np.column_stack([tex, np.ones(len(tex))]) @ _plane_from_texture().T)[:, :2]
    world = np.column_stack([plane, np.zeros(len(plane))])
    px = [cam.project(world)[0] for cam in cams]
    inside = np.ones(len(world), bool)
    for p in px:
        inside &= (p[:, 0] >= 0) & (p[:, 0] <= VIEW_SIZE[0] - 1) & (p[:, 1] >= 0) & (p[:, 1] <= VIEW_SIZE[1] - 1)
    src, dst = px[0][inside][:n_pairs], px[1][inside][:n_pairs]
    src = src + rng.normal(0, NOISE_PX, src.shape)
    dst = dst + rng.normal(0, NOISE_PX, dst.shape)
    outlier = rng.random(len(src)) < OUTLIER_FRACTION
    dst[outlier] = rng.uniform([0, 0], [VIEW_SIZE[0] - 1, VIEW_SIZE[1] - 1], (outlier.sum(), 2))
    with open(out_dir / "pairs.csv", "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["x_src", "y_src", "x_dst", "y_dst"])
        for a, b in zip(src, dst):
            wr.writerow([f"{a[0]:.4f}", f"{a[1]:.4f}", f"{b[0]:.4f}", f"{b[1]:.4f}"])
    meta = {
        "description": "A poster on the plane Z_w = 0 seen by two pinhole cameras (camgeom demo scene).",
        "pixel_convention": "(0, 0) is the centre of the top-left pixel",
        "view_size": VIEW_SIZE,
        "noise_px": NOISE_PX,
        "outlier_fraction": OUTLIER_FRACTION,
        "outliers": int(outlier.sum()),
        "pairs": int(len(src)),
        "cameras": [{"K": c.intrinsics.K.tolist(), "R": c.R.tolist(), "T": c.T.tolist()} for c in cams],
        "made_by": "python -m camgeom.demo make-scene",
    }
    write_text(out_dir / "scene.json", json.dumps(meta, indent=2) + "\n")


def _read_pairs(path: Path) -> tuple[np.ndarray, np.ndarray]:
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, :2], data[:, 2:4]


def transfer_error(H: np.ndarray, H_true: np.ndarray, size: tuple[int, int], step: int = 8) -> tuple[float, float]:
    """Mean and max distance between H and H_true images of a pixel grid over a (w, h) image."""
    w, h = size
    gx, gy = np.meshgrid(np.arange(0, w, step, dtype=float), np.arange(0, h, step, dtype=float))
    grid = np.column_stack([gx.ravel(), gy.ravel()])
    a, _ = cg.apply_homography(H, grid)
    b, _ = cg.apply_homography(H_true, grid)
    d = np.linalg.norm(a - b, axis=1)
    return float(d.mean()), float(d.max())


def _progress(done: int, total: int, stage: str) -> None:
    bar = "#" * int(30 * done / max(total, 1))
    label = f"mosaic {stage}"
    print(f"\r  {label:<13} [{bar:<30}] {done}/{total}", end="" if done < total else "\n", file=sys.stderr, flush=True)


def run(out_dir: Path, scene_dir: Path = SCENE_DIR, *, blend: str = "multiband", seed: int = 0) -> dict:
    """Estimate view2_from_view1, warp view 1 into view 2, build the mosaic; write PNGs and a summary."""
    out_dir.mkdir(parents=True, exist_ok=True)
    view1 = read_image(scene_dir / "view1.png")
    view2 = read_image(scene_dir / "view2.png")
    src, dst = _read_pairs(scene_dir / "pairs.csv")
    H_true = np.loadtxt(scene_dir / "H_view2_from_view1.txt")

    t0 = time.perf_counter()
    fit = cg.find_homography(src, dst, method="ransac", threshold=2.0, seed=seed)
    t_fit = time.perf_counter() - t0
    H = fit.dst_from_src
    size = (view2.shape[1], view2.shape[0])
    mean_err, max_err = transfer_error(H, H_true, size)

    t0 = time.perf_counter()
    warped, mask = cg.warp_perspective(view1, H, size=size, interpolation="bilinear")
    t_warp = time.perf_counter() - t0
    rgba = np.dstack([warped, np.where(mask, 255, 0).astype(np.uint8)])
    write_image(out_dir / "view1_in_view2.png", rgba)

    t0 = time.perf_counter()
    mos = cg.mosaic([view1, view2], [H, np.eye(3)], blend=blend, gain_compensation=True, progress=_progress)
    t_mosaic = time.perf_counter() - t0
    write_image(out_dir / "mosaic.png", mos.image)

    summary = {
        "pairs": int(len(src)),
        "inliers": int(fit.num_inliers),
        "rms_error_px": float(fit.rms_error),
        "transfer_error_vs_truth_px": {"mean": mean_err, "max": max_err},
        "dst_from_src": (H / H[2, 2]).tolist(),
        "overlap_fraction_of_view2": float(mask.mean()),
        "mosaic_size": [int(mos.image.shape[1]), int(mos.image.shape[0])],
        "mosaic_offset": list(mos.offset),
        "seconds": {"homography": t_fit, "warp": t_warp, "mosaic": t_mosaic},
    }
    write_text(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def overview(out_dir: Path, scene_dir: Path = SCENE_DIR) -> Path:
    """One picture for people: view 1, view 2 and the mosaic side by side, on white."""
    from PIL import Image

    views = [Image.open(scene_dir / "view1.png").convert("RGB"), Image.open(scene_dir / "view2.png").convert("RGB")]
    mos = Image.open(out_dir / "mosaic.png").convert("RGBA")
    gap = 16
    width = sum(v.width for v in views) + mos.width + 2 * gap
    height = max(mos.height, *(v.height for v in views))
    canvas = Image.new("RGB", (width, height), (255, 255, 255))
    x = 0
    for v in views:
        canvas.paste(v, (x, (height - v.height) // 2))
        x += v.width + gap
    canvas.paste(mos, (x, (height - mos.height) // 2), mos)
    path = out_dir / "overview.png"
    save_picture(canvas, path)
    return path


if __name__ == "__main__":  # python -m camgeom.demo make-scene [DIR]: regenerate the shipped scene
    if sys.argv[1:2] == ["make-scene"]:
        make_scene(Path(sys.argv[2]) if len(sys.argv) > 2 else SCENE_DIR)
    else:
        print("use the CLI: camgeom demo --out DIR", file=sys.stderr)
