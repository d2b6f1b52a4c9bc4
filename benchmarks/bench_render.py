"""Benchmark of the renderer against Open3D's ray casting (Embree) and against warping, in one run.

A 115k-triangle mesh at 1920x1080 through a pinhole, a Brown-Conrady and an OpenCV fisheye
camera: camgeom's renderer (rays computed once per camera, as for a sequence of poses; and once
per call) against Open3D's RaycastingScene.cast_rays fed the same rays (built once: the peer's
ray set-up is not timed either), with the default output (8-bit colour), with depth and triangle
ids only (what cast_rays returns besides barycentrics and normals) and with every buffer but the
normals (float32 colour, depth, triangle ids: the default before it became 8-bit colour alone).
And a textured plane filling a 1920x1080 view against camgeom's and OpenCV's warp_perspective of
the same texture: rendered with the default output (8-bit colour, what the warp returns), and
with float32 colour, depth and triangle ids. Usage: python benchmarks/bench_render.py [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import sys

import camgeom as cg
import numpy as np
from _timing import emit, median_seconds_alternated

W, H = 1920, 1080
# Every buffer but the normals: the default outputs before they became 8-bit colour alone.
ALL = ("color", "depth", "triangle_id")


def opencv_rays(cam):
    import cv2

    xs, ys = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pix = np.c_[xs.ravel(), ys.ravel()]
    if isinstance(cam, cg.Camera):
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        n = cv2.fisheye.undistortPoints(pix.reshape(-1, 1, 2), cam.K, cam.params[4:8], criteria=crit).reshape(-1, 2)
        d = np.c_[n, np.ones(len(n))]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.c_[np.tile(cam.center, (len(d), 1)), d @ cam.R].astype(np.float32)
    K = cam.intrinsics.K
    dist = np.asarray(cam.distortion.coefficients, np.float64)
    if dist.size:
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
        n = cv2.undistortPoints(pix.reshape(-1, 1, 2), K, dist, None, None, criteria=crit).reshape(-1, 2)
    else:
        n = (np.linalg.inv(K) @ np.c_[pix, np.ones(len(pix))].T).T[:, :2]
    d = np.c_[n, np.ones(len(n))]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.c_[np.tile(cam.center, (len(d), 1)), d @ cam.R].astype(np.float32)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    import cv2
    import open3d as o3d

    mesh = cg.Mesh.sphere([0.0, 0.0, 0.0], 1.0, rings=240, segments=241)
    ntri = len(mesh)
    pose = cg.Rigid3.look_at([0.4, -0.8, -3.2], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0])
    K = cg.Intrinsics(1400.0, 1400.0, (W - 1) / 2, (H - 1) / 2)
    cams = {
        "pinhole": cg.PinholeCamera(K, cam_from_world=pose),
        "Brown-Conrady": cg.PinholeCamera(K, distortion=[-0.28, 0.09, 0.001, -0.0015, 0.0], cam_from_world=pose),
        # about the pinhole's field of view (rays to ~55 degrees at the corners)
        "OpenCV fisheye": cg.Camera("OPENCV_FISHEYE", [1000.0, 1000.0, (W - 1) / 2, (H - 1) / 2, 0.05, -0.01, 0.004, -0.001], cam_from_world=pose),
    }
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    rows = []
    for name, cam in cams.items():
        rays = o3d.core.Tensor(opencv_rays(cam))
        r = cg.Renderer(cam, (W, H), shading="flat")
        r_di = cg.Renderer(cam, (W, H), shading="flat", outputs=("depth", "triangle_id"))
        r_all = cg.Renderer(cam, (W, H), shading="flat", outputs=ALL, color_dtype="float32")
        ours = lambda: r.render(mesh)  # noqa: E731
        peer = lambda: scene.cast_rays(rays)  # noqa: E731
        t_ours, t_peer = median_seconds_alternated(ours, peer, args.repeat)
        t_di, t_peer2 = median_seconds_alternated(lambda: r_di.render(mesh), peer, args.repeat)
        t_all, t_peer3 = median_seconds_alternated(lambda: r_all.render(mesh), peer, args.repeat)
        t_peer = (t_peer + t_peer2 + t_peer3) / 3
        t_once, _ = median_seconds_alternated(lambda: cg.Renderer(cam, (W, H), shading="flat").render(mesh), lambda: None, max(3, args.repeat // 2))
        hit = int((r_di.render(mesh)[2] >= 0).sum())
        rows.append(
            (
                f"{ntri // 1000}k triangles, {name}",
                t_ours * 1e3,
                t_di * 1e3,
                t_all * 1e3,
                t_once * 1e3,
                t_peer * 1e3,
                t_peer / t_ours,
                t_peer / t_di,
                t_peer / t_all,
                hit,
            )
        )
        print(
            f"{name}: camgeom {t_ours * 1e3:.1f} ms (depth + ids {t_di * 1e3:.1f} ms, all {t_all * 1e3:.1f} ms, with rays {t_once * 1e3:.1f} ms), Open3D {t_peer * 1e3:.1f} ms",
            file=sys.stderr,
        )

    # A textured plane filling the view, against warping the texture by the same homography.
    rng = np.random.default_rng(0)
    tex = rng.integers(0, 256, (1080, 1920, 3), dtype=np.uint8)
    plane = cg.Mesh.textured_plane(tex, (1920.0, 1080.0))
    cam = cg.PinholeCamera(
        cg.Intrinsics(2000.0, 2000.0, 959.5, 539.5), cam_from_world=cg.Rigid3.look_at([1000.0, 500.0, -1900.0], [960.0, 540.0, 0.0], [0.0, -1.0, 0.0])
    )
    Hm = cg.image_from_plane(cam, [0.0, 0.0, 1.0], 0.0) @ np.array([[1.0, 0, 0.5], [0, 1.0, 0.5], [0, 0, 1.0]])
    r = cg.Renderer(cam, (W, H), shading="flat")
    r_all = cg.Renderer(cam, (W, H), shading="flat", outputs=ALL, color_dtype="float32")
    warp = lambda: cg.warp_perspective(tex, Hm, size=(W, H))  # noqa: E731
    t_plane, t_warp = median_seconds_alternated(lambda: r.render(plane), warp, args.repeat)
    t_all, t_warp2 = median_seconds_alternated(lambda: r_all.render(plane), warp, args.repeat)
    t_warp = 0.5 * (t_warp + t_warp2)
    _, t_cv = median_seconds_alternated(lambda: None, lambda: cv2.warpPerspective(tex, Hm, (W, H)), args.repeat)
    print(f"plane: camgeom {t_plane * 1e3:.1f} ms (float32 colour, depth, ids {t_all * 1e3:.1f} ms), warp {t_warp * 1e3:.1f} ms", file=sys.stderr)

    lines = [
        f"Rendering 1920x1080, medians of {args.repeat} runs, {os.cpu_count()} CPUs; Open3D {o3d.__version__} RaycastingScene.cast_rays fed the same rays (from OpenCV's undistortion, converged: cv2.undistortPoints, cv2.fisheye.undistortPoints).",
        "",
        "| scene, camera | camgeom, 8-bit colour (ms) | camgeom depth + ids (ms) | camgeom float32 colour + depth + ids (ms) | camgeom incl. rays (ms) | Open3D (ms) | speed 8-bit colour / Open3D | speed depth + ids / Open3D | speed float32 + depth + ids / Open3D | pixels hit |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [f"| {a} | {b:.1f} | {c:.1f} | {d:.1f} | {e:.1f} | {f:.1f} | {g:.2f} | {h:.2f} | {i:.2f} | {j} |" for a, b, c, d, e, f, g, h, i, j in rows]
    lines += [
        "",
        "| textured plane 1920x1080 RGB | camgeom render, 8-bit colour (ms) | camgeom render, float32 colour + depth + ids (ms) | camgeom warp_perspective (ms) | cv2.warpPerspective (ms) | speed 8-bit colour / camgeom warp | speed float32 + depth + ids / camgeom warp |",
        "|---|---|---|---|---|---|---|",
        f"| bilinear, level 0 | {t_plane * 1e3:.1f} | {t_all * 1e3:.1f} | {t_warp * 1e3:.1f} | {t_cv * 1e3:.1f} | {t_warp / t_plane:.2f} | {t_warp / t_all:.2f} |",
    ]
    emit("### render\n\n" + "\n".join(lines), args.out)


if __name__ == "__main__":
    main()
