"""Camera benchmark: camgeom vs OpenCV on the same machine, in one run.

- project 1,000,000 world points with 5 distortion coefficients: PinholeCamera.project vs
  cv2.projectPoints (target: >= 10x its throughput);
- project 1,000,000 camera-frame points with OpenCV's fisheye model: Camera.pixel_from_cam vs
  cv2.fisheye.projectPoints (target: >= 10x);
- calibrate OpenCV's fisheye model from 12 synthetic board views (70 corners each, 0.3 px noise,
  up to 85 degrees off the axis): calibrate_planar(model="OPENCV_FISHEYE") vs cv2.fisheye.calibrate
  with the same stopping rule (target: at least as fast); the rms of both is reported;
- undistort 1,000,000 pixels of a k1 = -0.3, k2 = 0.1, f = 1000 lens at full precision (and of
  the same lens with tangential terms): PinholeCamera.rays vs cv2.undistortPoints with its default
  (5 iterations, inexact) settings (target: at least as fast). camgeom's forward residual and
  OpenCV's maximum error against camgeom's verified answer are reported.

Prints a markdown table (medians of repeated runs); ``--out FILE`` writes it to FILE.
"""

from __future__ import annotations

import argparse

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds

N = 1_000_000


def bench_project(repeats):
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.6, 0.6, (N, 2))
    z = rng.uniform(1.0, 10.0, N)
    pts = np.column_stack([xy * z[:, None], z])
    K = np.array([[1000.0, 0, 640], [0, 1000.0, 360], [0, 0, 1]])
    dist = np.array([-0.25, 0.12, -0.0011, 0.0007, -0.03])
    rvec, tvec = np.array([0.01, -0.02, 0.03]), np.array([0.01, 0.02, 0.5])
    cam = camgeom.PinholeCamera(camgeom.Intrinsics.from_matrix(K), distortion=dist, rvec=rvec, tvec=tvec)
    t_cg = median_seconds(lambda: cam.project(pts), repeats)
    t_cv = median_seconds(lambda: cv2.projectPoints(pts, rvec, tvec, K, dist), max(3, repeats // 2))
    ours = cam.project(pts)[0]
    ref = cv2.projectPoints(pts, rvec, tvec, K, dist)[0].reshape(-1, 2)
    diff = np.abs(ours - ref).max()
    return ("project 1e6 points, 5 coefficients", t_cg, t_cv, "cv2.projectPoints", f"max |camgeom - cv2| = {diff:.1e} px")


def bench_project_model(repeats):
    # OpenCV's fisheye (Kannala-Brandt) within 90 degrees, where cv2.fisheye.projectPoints is right
    rng = np.random.default_rng(3)
    t = rng.uniform(0, np.radians(85), N)
    ph = rng.uniform(-np.pi, np.pi, N)
    pts = np.stack([np.sin(t) * np.cos(ph), np.sin(t) * np.sin(ph), np.cos(t)], 1) * rng.uniform(1, 5, (N, 1))
    K = np.array([[400.0, 0, 639.5], [0, 400.0, 359.5], [0, 0, 1]])
    D = np.array([-0.013, -0.0034, 0.0021, -0.0005])
    cam = camgeom.Camera("OPENCV_FISHEYE", [400.0, 400.0, 639.5, 359.5, *D])
    src = pts.reshape(-1, 1, 3)
    t_cg = median_seconds(lambda: cam.pixel_from_cam(pts), repeats)
    t_cv = median_seconds(lambda: cv2.fisheye.projectPoints(src, np.zeros(3), np.zeros(3), K, D), max(3, repeats // 2))
    diff = np.abs(cam.pixel_from_cam(pts)[0] - cv2.fisheye.projectPoints(src, np.zeros(3), np.zeros(3), K, D)[0].reshape(-1, 2)).max()
    return ("project 1e6 points, OpenCV fisheye (Camera.pixel_from_cam)", t_cg, t_cv, "cv2.fisheye.projectPoints", f"max |camgeom - cv2| = {diff:.1e} px")


def fisheye_views():
    """12 views of a 10 x 7 board (30 mm squares) through a 640 x 480 fisheye, 0.3 px noise."""
    true = [310.0, 308.0, 322.0, 238.0, -0.02, 0.004, -0.001, 0.0002]
    cam = camgeom.Camera("OPENCV_FISHEYE", true)
    board = np.array([[i * 30.0, j * 30.0, 0.0] for i in range(10) for j in range(7)])
    rng = np.random.default_rng(2)
    obj, img = [], []
    while len(obj) < 12:
        rvec = rng.uniform(-0.7, 0.7, 3)
        t = np.array([rng.uniform(-250, 50), rng.uniform(-200, 50), rng.uniform(150, 350)])
        pc = board @ camgeom.matrix_from_rvec(rvec).T + t
        ang = np.degrees(np.arctan2(np.hypot(pc[:, 0], pc[:, 1]), pc[:, 2]))
        px, ok = cam.pixel_from_cam(pc)
        if not (ok.all() and (px >= 0).all() and (px[:, 0] < 640).all() and (px[:, 1] < 480).all()) or ang.max() > 85:
            continue
        obj.append(board.copy())
        img.append(px + 0.3 * rng.standard_normal(px.shape))
    return obj, img


def bench_fisheye_calibration(repeats):
    obj, img = fisheye_views()
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    o3, i2 = [o.reshape(-1, 1, 3) for o in obj], [i.reshape(-1, 1, 2) for i in img]

    def ours():
        return camgeom.calibrate_planar(obj, img, (640, 480), model="OPENCV_FISHEYE")

    def theirs():
        return cv2.fisheye.calibrate(o3, i2, (640, 480), None, None, flags=flags, criteria=crit)

    t_cg = median_seconds(ours, repeats)
    t_cv = median_seconds(theirs, repeats)
    return (t_cg, t_cv, ours().rms, theirs()[0])


def bench_undistort(repeats, dist, label):
    rng = np.random.default_rng(2)
    pixels = rng.uniform([0, 0], [1279, 719], (N, 2))
    K = np.array([[1000.0, 0, 639.5], [0, 1000.0, 359.5], [0, 0, 1]])
    cam = camgeom.PinholeCamera(camgeom.Intrinsics.from_matrix(K), distortion=dist)
    src = pixels.reshape(-1, 1, 2)
    t_cg = median_seconds(lambda: cam.rays(pixels), repeats)
    t_cv = median_seconds(lambda: cv2.undistortPoints(src, K, dist), repeats)
    rays, ok = cam.rays(pixels)
    cv_n = cv2.undistortPoints(src, K, dist).reshape(-1, 2)
    # error in ideal pixels: camgeom's answer is certified by its forward residual
    back = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, dist)[0].reshape(-1, 2)
    residual = np.abs(back - pixels).max()
    cv_err = 1000.0 * np.linalg.norm(cv_n - rays[:, :2], axis=1).max()
    return (
        f"undistort 1e6 pixels, {label}, f=1000",
        t_cg,
        t_cv,
        "cv2.undistortPoints (default)",
        f"camgeom residual {residual:.1e} px (all {ok.sum()} converged); cv2 error up to {cv_err:.2f} px",
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the markdown table to this file")
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    rows = [
        bench_project(args.repeats),
        bench_project_model(args.repeats),
        # radial only: Newton on the radius (an exact reduction), verified in 2D
        bench_undistort(args.repeats, np.array([-0.3, 0.1, 0.0, 0.0]), "k1=-0.3, k2=0.1"),
        # with tangential terms: the 2x2 Newton iteration
        bench_undistort(args.repeats, np.array([-0.3, 0.1, 0.001, -0.002, 0.01]), "k1=-0.3, k2=0.1, p1=0.001, p2=-0.002, k3=0.01"),
    ]
    lines = [
        "| job | camgeom (Mpts/s) | peer | peer (Mpts/s) | camgeom / peer | accuracy |",
        "|---|---|---|---|---|---|",
    ]
    for job, t_cg, t_cv, peer, acc in rows:
        lines.append(f"| {job} | {N / t_cg / 1e6:.1f} | {peer} | {N / t_cv / 1e6:.1f} | {t_cv / t_cg:.1f}x | {acc} |")
    t_cg, t_cv, rms_cg, rms_cv = bench_fisheye_calibration(max(3, args.repeats // 3))
    lines += [
        "",
        "| job | camgeom (ms) | cv2.fisheye.calibrate (ms) | camgeom / peer | rms camgeom | rms OpenCV |",
        "|---|---|---|---|---|---|",
        f"| calibrate OpenCV fisheye, 12 views x 70 corners, 0.3 px noise | {t_cg * 1e3:.1f} | {t_cv * 1e3:.1f} | {t_cv / t_cg:.2f}x | {rms_cg:.6f} | {rms_cv:.6f} |",
    ]
    table = "\n".join(lines)
    emit(table, args.out)


if __name__ == "__main__":
    main()
