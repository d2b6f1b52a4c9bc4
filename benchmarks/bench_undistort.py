"""Undistortion throughput: camgeom vs OpenCV on the same 1920x1080 image and lens, all cores.

Cases (Bouguet's example lens k = (-0.254, 0.121, -0.0002, 0.00002, 0) at f = 1600 px):
- view: choosing the new K for keep="valid" of the 1920x1080 view (camgeom.undistortion_view) vs
  cv2.getOptimalNewCameraMatrix(alpha=0);
- maps: the per-pixel float32 maps for a given new K (camgeom dtype="float32", with the fold
  check) vs cv2.initUndistortRectifyMap (CV_32FC1), and camgeom's float64 maps against the same;
- image: undistorting an RGB uint8 image for a given new K, bilinear (maps + remap in both:
  camgeom.undistort_image vs cv2.initUndistortRectifyMap + cv2.remap, i.e. cv2.undistort).
Each timing is the median of repeated runs, the two alternated so both see the same load.
Usage: python benchmarks/bench_undistort.py [--repeat N] [--out FILE]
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
KC = np.array([-0.25403, 0.12143, -0.00021, 0.00002, 0.0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--out", help="also write the markdown table to this file")
    args = ap.parse_args()

    cam = camgeom.PinholeCamera(camgeom.Intrinsics(1600.0, 1601.0, 959.5, 539.5), distortion=KC)
    K = cam.intrinsics.K
    img = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    new_k = camgeom.undistortion_maps(cam, (W, H), keep="valid")[2]
    NK = new_k.K

    def cv_image():
        mx, my = cv2.initUndistortRectifyMap(K, KC, None, NK, (W, H), cv2.CV_32FC1)
        return cv2.remap(img, mx, my, cv2.INTER_LINEAR)

    cases = {
        "view (new K, keep=valid)": (
            lambda: camgeom.undistortion_view(cam, (W, H), keep="valid"),
            lambda: cv2.getOptimalNewCameraMatrix(K, KC, (W, H), 0, (W, H)),
            None,
        ),
        "maps (float32)": (
            lambda: camgeom.undistortion_maps(cam, (W, H), new_intrinsics=new_k, dtype="float32"),
            lambda: cv2.initUndistortRectifyMap(K, KC, None, NK, (W, H), cv2.CV_32FC1),
            W * H / 1e6,
        ),
        "maps (camgeom float64, OpenCV float32)": (
            lambda: camgeom.undistortion_maps(cam, (W, H), new_intrinsics=new_k),
            lambda: cv2.initUndistortRectifyMap(K, KC, None, NK, (W, H), cv2.CV_32FC1),
            W * H / 1e6,
        ),
        "image (RGB uint8, bilinear)": (
            lambda: camgeom.undistort_image(img, cam, new_intrinsics=new_k),
            cv_image,
            W * H / 1e6,
        ),
    }
    ncpu = os.cpu_count() or 1
    cv2.setNumThreads(ncpu)
    rows = []
    for name, (f_cg, f_cv, mp) in cases.items():
        t_cg, t_cv = median_seconds(f_cg, f_cv, args.repeat)
        rows.append((name, t_cg * 1e3, t_cv * 1e3, mp, t_cv / t_cg))
    lines = [
        f"Undistortion {W}x{H}, medians of {args.repeat} runs (OpenCV {cv2.__version__}, {ncpu} CPUs, all threads)",
        "",
        "| case | camgeom ms | OpenCV ms | camgeom MP/s | OpenCV MP/s | speed camgeom / OpenCV |",
        "|---|---|---|---|---|---|",
    ]
    for n, a, b, mp, r in rows:
        mps = f"{mp / a * 1e3:.0f} | {mp / b * 1e3:.0f}" if mp else "- | -"
        lines.append(f"| {n} | {a:.2f} | {b:.2f} | {mps} | {r:.2f} |")
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
