"""Mosaic of graf img1 (by H1to3p) and img3: camgeom.mosaic against OpenCV's stitching blenders.

The OpenCV pipeline does the same work: warp each image onto its rectangle of the canvas
(cv2.warpPerspective, bilinear, replicated border), warp its footprint mask, then feed
cv2.detail.FeatherBlender / MultiBandBlender (5 bands, the same count as camgeom's default).
OpenCV's multi-band blender is fed the full footprints (it finds no seams itself); camgeom's
chooses seams from the feather weights first. Throughput is canvas megapixels per second;
ratio = camgeom / OpenCV (above 1: camgeom faster). Medians of repeated runs, one process.

    .venv/bin/python benchmarks/bench_mosaic.py [--repeats 7] [--out FILE]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

import camgeom
from _timing import emit, median_seconds

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "graf"


def opencv_mosaic(images, homographies, offset, size, blender):
    w, h = size
    blender.prepare((0, 0, w, h))
    for img, H in zip(images, homographies):
        T = np.array([[1.0, 0, -offset[0]], [0, 1, -offset[1]], [0, 0, 1]]) @ H
        ih, iw = img.shape[:2]
        c = cv2.perspectiveTransform(np.array([[[-0.5, -0.5], [iw - 0.5, -0.5], [iw - 0.5, ih - 0.5], [-0.5, ih - 0.5]]]), T)[0]
        x0, y0 = np.maximum(np.floor(c.min(axis=0)).astype(int), 0)
        x1, y1 = np.minimum(np.ceil(c.max(axis=0)).astype(int), [w - 1, h - 1])
        S = np.array([[1.0, 0, -x0], [0, 1, -y0], [0, 0, 1]]) @ T
        rw, rh = x1 - x0 + 1, y1 - y0 + 1
        warped = cv2.warpPerspective(img, S, (rw, rh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        mask = cv2.warpPerspective(np.full((ih, iw), 255, np.uint8), S, (rw, rh), flags=cv2.INTER_NEAREST)
        blender.feed(warped.astype(np.int16), mask, (int(x0), int(y0)))
    out, out_mask = blender.blend(None, None)
    return out, out_mask


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--out")
    args = ap.parse_args()
    img1 = np.asarray(Image.open(DATA / "img1.png").convert("RGB"))
    img3 = np.asarray(Image.open(DATA / "img3.png").convert("RGB"))
    hs = [np.loadtxt(DATA / "H1to3p"), np.eye(3)]
    ref = camgeom.mosaic([img1, img3], hs, blend="first")
    size = ref.image.shape[1], ref.image.shape[0]
    mp = size[0] * size[1] / 1e6
    rows = []
    for name, blend, make in [
        ("feather", "feather", lambda: cv2.detail.FeatherBlender(0.02)),
        ("multiband, 5 levels", "multiband", lambda: cv2.detail.MultiBandBlender(0, 5)),
    ]:
        t_cg = median_seconds(lambda: camgeom.mosaic([img1, img3], hs, blend=blend, levels=5), args.repeats)
        t_cv = median_seconds(lambda: opencv_mosaic([img1, img3], hs, ref.offset, size, make()), args.repeats)
        rows.append((name, mp / t_cg, mp / t_cv, t_cv / t_cg))
    t_gain = median_seconds(lambda: camgeom.mosaic([img1, img3], hs, blend="feather", gain_compensation=True), args.repeats)
    rows.append(("feather + gain compensation", mp / t_gain, float("nan"), float("nan")))
    lines = [
        f"### Mosaic: graf img1 + img3, canvas {size[0]}x{size[1]} RGB uint8 (canvas MP/s, medians of {args.repeats})",
        "",
        "| blend | camgeom | OpenCV detail blender | camgeom / OpenCV |",
        "|---|---|---|---|",
    ]
    for name, a, b, r in rows:
        lines.append(f"| {name} | {a:.1f} | {'-' if np.isnan(b) else f'{b:.1f}'} | {'-' if np.isnan(r) else f'{r:.2f}'} |")
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
