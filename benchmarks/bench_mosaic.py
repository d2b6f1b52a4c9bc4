"""Mosaic blending: camgeom.mosaic against OpenCV's stitching blenders, speed and memory.

Speed: graf img1 (by H1to3p) and img3 on their 800x739 canvas. The OpenCV pipeline does the same
work: warp each image onto its rectangle of the canvas (cv2.warpPerspective, bilinear, replicated
border), warp its footprint mask, then feed cv2.detail.FeatherBlender / MultiBandBlender (5 bands,
camgeom's default). OpenCV's blenders find no seams, so they are fed whole footprints, and camgeom
runs with seams='none' for the like-for-like rows; the rows with seams are camgeom's defaults
(multi-band: the distance seam). Throughput is canvas megapixels per second (medians of runs
alternated between the two, so both see the same machine load); ratio = camgeom / OpenCV (above
1: camgeom faster).

Memory: the peak resident memory a mosaic adds to a process that holds its input images, per
canvas pixel, measured in a fresh process each (Linux's VmHWM after resetting it), on graf and on a canvas
of 16 synthetic 1000x800 views (10 MP, where camgeom's tiles are a small part of the canvas).

    .venv/bin/python benchmarks/bench_mosaic.py [--repeats 9] [--out FILE]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds, median_seconds_alternated
from PIL import Image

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


def graf():
    img1 = np.asarray(Image.open(DATA / "img1.png").convert("RGB"))
    img3 = np.asarray(Image.open(DATA / "img3.png").convert("RGB"))
    return [img1, img3], [np.loadtxt(DATA / "H1to3p"), np.eye(3)]


def grid16():
    """16 views of one synthetic texture, 1000x800 each, on a 4x4 grid overlapping by ~15%, with
    small rotations: a 3.6 x 3.0 kilopixel canvas."""
    rng = np.random.default_rng(0)
    big = rng.integers(0, 256, (3200, 3800, 3), dtype=np.uint8)
    images, hs = [], []
    for k in range(16):
        r, c = divmod(k, 4)
        a = 0.02 * (k % 3 - 1)
        tx, ty = 40 + c * 850, 40 + r * 680
        H = np.array([[np.cos(a), -np.sin(a), tx], [np.sin(a), np.cos(a), ty], [0, 0, 1.0]])
        images.append(np.ascontiguousarray(big[ty : ty + 800, tx : tx + 1000]))
        hs.append(H)
    return images, hs


def blenders():
    return {
        "feather": lambda: cv2.detail.FeatherBlender(0.02),
        "multiband": lambda: cv2.detail.MultiBandBlender(0, 5),
    }


def canvas(images, hs):
    """The canvas camgeom makes (offset, (width, height)): the pixel centres of the union of the
    footprints' bounding boxes."""
    pts = []
    for img, H in zip(images, hs):
        h, w = img.shape[:2]
        c = np.array([[-0.5, -0.5, 1], [w - 0.5, -0.5, 1], [w - 0.5, h - 0.5, 1], [-0.5, h - 0.5, 1]]) @ H.T
        pts.append(c[:, :2] / c[:, 2:])
    p = np.concatenate(pts)
    lo, hi = np.ceil(p.min(axis=0) - 1e-7).astype(int), np.floor(p.max(axis=0) + 1e-7).astype(int)
    return (int(lo[0]), int(lo[1])), (int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1))


def status(field: str) -> int:
    """A memory figure of this process from /proc/self/status, in bytes."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise RuntimeError(f"{field} not in /proc/self/status")


def memory_child(case: str, who: str, blend: str, seams: str) -> None:
    """Print the peak resident memory (bytes) a mosaic adds, and the canvas pixel count."""
    images, hs = graf() if case == "graf" else grid16()
    offset, size = canvas(images, hs)
    # Reset the peak to the current resident size (Linux: "5" to clear_refs), then read both.
    Path("/proc/self/clear_refs").write_text("5")
    before = status("VmRSS")
    if who == "camgeom":
        out = camgeom.mosaic(images, hs, blend=blend, seams=seams, levels=5)
    else:
        out = opencv_mosaic(images, hs, offset, size, blenders()[blend]())
    peak = status("VmHWM")
    del out
    print(json.dumps({"added": peak - before, "pixels": size[0] * size[1]}))


def memory(case: str, who: str, blend: str, seams: str = "none") -> float:
    out = subprocess.run([sys.executable, __file__, "--memory-child", case, who, blend, seams], check=True, capture_output=True, text=True).stdout
    r = json.loads(out.strip().splitlines()[-1])
    return r["added"] / r["pixels"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--out")
    ap.add_argument("--memory-child", nargs=4, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.memory_child:
        memory_child(*args.memory_child)
        return
    images, hs = graf()
    ref = camgeom.mosaic(images, hs, blend="first")
    size = ref.image.shape[1], ref.image.shape[0]
    mp = size[0] * size[1] / 1e6
    rows = []
    for name, blend, seams in [
        ("feather", "feather", "none"),
        ("multiband, 5 levels", "multiband", "none"),
    ]:
        make = blenders()[blend]
        t_cg, t_cv = median_seconds_alternated(
            lambda: camgeom.mosaic(images, hs, blend=blend, seams=seams, levels=5),
            lambda: opencv_mosaic(images, hs, ref.offset, size, make()),
            args.repeats,
        )
        mem = [memory(case, who, blend) for case in ("graf", "grid16") for who in ("camgeom", "opencv")]
        rows.append((name, mp / t_cg, mp / t_cv, t_cv / t_cg, mem))
    extra = [
        ("multiband, 5 levels, distance seams (camgeom default)", dict(blend="multiband", levels=5)),
        ("feather + gain compensation", dict(blend="feather", gain_compensation=True)),
    ]
    for name, kw in extra:
        t = median_seconds(lambda: camgeom.mosaic(images, hs, **kw), args.repeats)
        rows.append((name, mp / t, float("nan"), float("nan"), None))
    _, big = canvas(*grid16())
    lines = [
        f"### Mosaic: graf img1 + img3, canvas {size[0]}x{size[1]} RGB uint8 (canvas MP/s, medians of {args.repeats} alternated runs)",
        "",
        f"Peak memory added, bytes per canvas pixel (inputs excluded): graf, and 16 views of 1000x800 on a {big[0]}x{big[1]} canvas.",
        "",
        f"| blend | camgeom | OpenCV detail blender | camgeom / OpenCV | memory camgeom / OpenCV, graf | memory camgeom / OpenCV, {big[0] * big[1] / 1e6:.0f} MP |",
        "|---|---|---|---|---|---|",
    ]
    for name, a, b, r, mem in rows:
        m = f"{mem[0]:.0f} / {mem[1]:.0f}" if mem else "-"
        m12 = f"{mem[2]:.0f} / {mem[3]:.0f}" if mem else "-"
        lines.append(f"| {name} | {a:.1f} | {'-' if np.isnan(b) else f'{b:.1f}'} | {'-' if np.isnan(r) else f'{r:.2f}'} | {m} | {m12} |")
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
