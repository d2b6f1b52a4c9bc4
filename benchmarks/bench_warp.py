"""Warp throughput: camgeom.warp_perspective vs cv2.warpPerspective, same image, same thread count.

Cases: 1920x1080 RGB uint8 (the target), gray uint8, RGB uint16 and gray float32, bilinear,
constant border, a homography with rotation, scale and perspective that keeps most of the output
inside the source. Each timing is
the median of repeated runs (the two alternate, so both see the same machine load); MP/s = output megapixels per second. Usage:
    python benchmarks/bench_warp.py [--repeat N] [--out FILE]
"""

from __future__ import annotations

import argparse
import os

import camgeom
import cv2
import numpy as np
from _timing import emit
from _timing import median_seconds_alternated as median_seconds

W, H = 1920, 1080
HOMOGRAPHY = np.array([[0.92, 0.08, 40.0], [-0.06, 0.95, 30.0], [2e-5, 1e-5, 1.0]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--out", help="also write the markdown table to this file")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    images = {
        "RGB uint8": rng.integers(0, 256, (H, W, 3), dtype=np.uint8),
        "gray uint8": rng.integers(0, 256, (H, W), dtype=np.uint8),
        "RGB uint16": rng.integers(0, 65536, (H, W, 3), dtype=np.uint16),
        "gray float32": rng.random((H, W), dtype=np.float32),
    }
    ncpu = os.cpu_count() or 1
    rows = []
    for name, img in images.items():
        for threads in (1, ncpu):
            cv2.setNumThreads(threads)
            t_cv, t_cg = median_seconds(
                lambda: cv2.warpPerspective(img, HOMOGRAPHY, (W, H), flags=cv2.INTER_LINEAR),
                lambda: camgeom.warp_perspective(img, HOMOGRAPHY, size=(W, H), threads=threads),
                args.repeat,
            )
            mp = W * H / 1e6
            rows.append((name, threads, mp / t_cg, mp / t_cv, t_cv / t_cg))
    cv2.setNumThreads(ncpu)
    lines = [
        f"Warp {W}x{H}, bilinear, medians of {args.repeat} runs (OpenCV {cv2.__version__}, {ncpu} CPUs)",
        "",
        "| image | threads | camgeom MP/s | OpenCV MP/s | camgeom / OpenCV |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {n} | {t} | {a:.0f} | {b:.0f} | {r:.2f} |" for n, t, a, b, r in rows]
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
