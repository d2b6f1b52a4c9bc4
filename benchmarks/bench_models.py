"""Benchmark of the models area against OpenCV on the same machine, in one run.

Prints a markdown table of throughputs (medians of repeated runs) and the ratio camgeom/OpenCV
(> 1: camgeom is faster). Usage: python benchmarks/bench_models.py [--out FILE] [--repeat N]
"""

from __future__ import annotations

import argparse

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds


def look_at(centre, target, up=(0.3, 0.1, 1.0)):
    centre = np.asarray(centre, float)
    z = np.asarray(target, float) - centre
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(z, x), z])
    return R, -R @ centre


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    ap.add_argument("--repeat", type=int, default=9)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    (R1, t1), (R2, t2) = look_at([-1, 0.2, -6], [0, 0, 0]), look_at([1.5, -0.3, -5.5], [0, 0, 0])
    P1, P2 = K @ np.hstack([R1, t1[:, None]]), K @ np.hstack([R2, t2[:, None]])
    rows = []

    def add(job, n, unit, ours, theirs, peer):
        t_ours = median_seconds(ours, args.repeat)
        t_cv = median_seconds(theirs, args.repeat)
        rows.append((job, peer, n / t_ours / 1e6, n / t_cv / 1e6, unit, t_cv / t_ours))

    # Projection of 1e6 points, no distortion.
    n = 1_000_000
    X = rng.uniform(-1, 1, (n, 3))
    cam = camgeom.ProjectiveCamera(P1)
    rvec, _ = cv2.Rodrigues(R1)
    add("project 1e6 points (projective camera)", n, "Mpts/s", lambda: cam.project(X), lambda: cv2.projectPoints(X, rvec, t1, K, None), "cv2.projectPoints")

    # Triangulation of 1e5 points in two views with 0.5 px noise.
    n = 100_000
    X = rng.uniform(-1, 1, (n, 3))
    pix = []
    for Pm in (P1, P2):
        h = np.hstack([X, np.ones((n, 1))]) @ Pm.T
        pix.append(h[:, :2] / h[:, 2:] + rng.normal(0, 0.5, (n, 2)))
    x1t, x2t = pix[0].T.copy(), pix[1].T.copy()
    add(
        "triangulate 1e5 points, 2 views, linear",
        n,
        "Mpts/s",
        lambda: camgeom.triangulate_points([P1, P2], pix, refine=False),
        lambda: cv2.triangulatePoints(P1, P2, x1t, x2t),
        "cv2.triangulatePoints",
    )
    add(
        "triangulate 1e5 points, 2 views, linear + refined",
        n,
        "Mpts/s",
        lambda: camgeom.triangulate_points([P1, P2], pix),
        lambda: cv2.triangulatePoints(P1, P2, x1t, x2t),
        "cv2.triangulatePoints (linear only)",
    )

    # Back-projection of 1e6 pixels onto a plane vs mapping them by the plane homography.
    n = 1_000_000
    px = rng.uniform(0, 640, (n, 2))
    normal, d = np.array([0.2, -0.1, 1.0]), 0.3
    H = camgeom.image_from_plane(P1, normal, d)
    Hinv = np.linalg.inv(H)
    px3 = px.reshape(-1, 1, 2)
    add(
        "back-project 1e6 pixels onto a plane (3D points)",
        n,
        "Mpts/s",
        lambda: camgeom.backproject_to_plane(P1, px, normal, d),
        lambda: cv2.perspectiveTransform(px3, Hinv),
        "cv2.perspectiveTransform (2D plane coords only)",
    )

    lines = [
        "| job | peer | camgeom | peer | unit | ratio camgeom/peer |",
        "|---|---|---|---|---|---|",
    ]
    for job, peer, ours, theirs, unit, ratio in rows:
        lines.append(f"| {job} | {peer} | {ours:.2f} | {theirs:.2f} | {unit} | {ratio:.2f} |")
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
