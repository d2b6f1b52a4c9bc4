"""Calibration speed: camgeom.calibrate_planar vs cv2.calibrateCamera on the same points.

Bouguet's 20 views x 156 corners (k3 fixed, as published), medians of repeated runs, 1 and all
threads as the machine gives them. Prints a markdown table with the ratio camgeom / OpenCV of
throughputs (calibrations per second); --out FILE also writes it there.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds

DATA = Path(os.environ.get("CAMGEOM_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data"))
CSV = DATA / "bouguet_calib_example" / "reference" / "corners_Calib_Results_images1-20.csv"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args(argv)
    if not CSV.exists():
        print(f"shared data not found: {CSV} (set CAMGEOM_SHARED_DATA)", file=sys.stderr)
        return 1
    d = np.loadtxt(CSV, delimiter=",", skiprows=1)
    obj = [d[d[:, 0] == i][:, 4:7].copy() for i in range(1, 21)]
    img = [d[d[:, 0] == i][:, 2:4].copy() for i in range(1, 21)]
    obj32 = [o.astype(np.float32) for o in obj]
    img32 = [i.astype(np.float32) for i in img]

    rows = []
    for label, options, flags in [
        ("k1 k2 p1 p2 (k3 fixed)", {}, cv2.CALIB_FIX_K3),
        ("k1 k2 p1 p2 k3", {"fixed": []}, 0),
        (
            "k1 k2, fx = fy",
            {"fixed": ["k3", "p1", "p2"], "fix_aspect_ratio": True},
            cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_ASPECT_RATIO,
        ),
    ]:
        K0 = np.eye(3) if flags & cv2.CALIB_FIX_ASPECT_RATIO else None
        ours = median_seconds(lambda: camgeom.calibrate_planar(obj, img, (640, 480), **options), args.repeats)
        theirs = median_seconds(lambda: cv2.calibrateCamera(obj32, img32, (640, 480), K0, None, flags=flags), args.repeats)
        c = camgeom.calibrate_planar(obj, img, (640, 480), **options)
        rms, K, _, _, _ = cv2.calibrateCamera(obj32, img32, (640, 480), K0, None, flags=flags)
        rows.append((label, 1 / ours, 1 / theirs, theirs / ours, c.rms, rms, abs(c.K - K).max()))

    lines = [
        f"calibrate 20 views x 156 corners (Bouguet), medians of {args.repeats} runs, OpenCV {cv2.__version__}, {os.cpu_count()} CPUs",
        "",
        "| model | camgeom (calib/s) | cv2.calibrateCamera (calib/s) | ratio camgeom/OpenCV | rms camgeom | rms OpenCV | max abs K diff (px) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, a, b, r, ra, rb, dk in rows:
        lines.append(f"| {label} | {a:.1f} | {b:.1f} | {r:.2f}x | {ra:.6f} | {rb:.6f} | {dk:.1e} |")
    emit("\n".join(lines), args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
