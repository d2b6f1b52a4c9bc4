"""The renderer against an independent ray caster, Open3D's RaycastingScene (Embree), fed the
same rays: for a distorted camera, OpenCV's undistortion (iterated to convergence) gives them."""

from __future__ import annotations

import camgeom as cg
import numpy as np
import pytest
from camgeom.rendering import render

o3d = pytest.importorskip("open3d")
cv2 = pytest.importorskip("cv2")

W, H = 320, 240


def _scene():
    """A sphere in front of a box, on a tilted plane: silhouettes, occlusion, grazing angles."""
    parts = [
        cg.Mesh.sphere([0.0, 0.0, 0.0], 1.0, rings=40, segments=80),
        cg.Mesh.box([1.2, 0.4, 1.0], [1.0, 1.6, 0.8]),
        cg.Mesh.checkerboard((8, 8), 0.5, R=cg.matrix_from_rvec([1.3, 0.0, 0.0]), T=[-2.0, 1.2, -1.0]),
    ]
    return parts


def _cameras():
    """Every camera of the cross-check (add a camera here: one line)."""
    pose = cg.Rigid3.look_at([1.0, -1.5, -5.0], [0.2, 0.2, 0.0], [0.0, -1.0, 0.0])
    K = cg.Intrinsics(260.0, 255.0, 159.5, 119.5)
    return {
        "pinhole": cg.PinholeCamera(K, cam_from_world=pose),
        "brown_conrady": cg.PinholeCamera(K, distortion=[-0.28, 0.09, 0.001, -0.0015, 0.0], cam_from_world=pose),
        # a wide fisheye (rays to ~80 degrees off axis at the corners, where OpenCV's undistortion
        # still holds; camgeom itself renders past 90 degrees, tested in render/tests.rs)
        # (closer to the scene than the others, so that the scene still fills a quarter of the frame)
        "opencv_fisheye": cg.Camera(
            "OPENCV_FISHEYE",
            [140.0, 138.0, 159.5, 119.5, 0.05, -0.01, 0.004, -0.001],
            cam_from_world=cg.Rigid3.look_at([0.5, -0.8, -2.6], [0.2, 0.2, 0.0], [0.0, -1.0, 0.0]),
        ),
    }


def opencv_rays(cam, pixels):
    """Unit camera-frame rays of pixels by OpenCV's undistortion, iterated to convergence."""
    if isinstance(cam, cg.Camera):
        assert cam.model == "OPENCV_FISHEYE"
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
        n = cv2.fisheye.undistortPoints(pixels.reshape(-1, 1, 2), cam.K, cam.params[4:8], criteria=crit).reshape(-1, 2)
        d = np.c_[n, np.ones(len(n))]
        return d / np.linalg.norm(d, axis=1, keepdims=True)
    K = cam.intrinsics.K
    dist = np.asarray(cam.distortion.coefficients, np.float64)
    if dist.size:
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)
        n = cv2.undistortPoints(pixels.reshape(-1, 1, 2), K, dist, None, None, criteria=crit).reshape(-1, 2)
    else:
        n = (np.linalg.inv(K) @ np.c_[pixels, np.ones(len(pixels))].T).T[:, :2]
    d = np.c_[n, np.ones(len(n))]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.parametrize("name", list(_cameras()))
def test_hits_and_depths_agree_with_open3d(name):
    cam = _cameras()[name]
    parts = _scene()
    out = render(parts, cam, (W, H), shading="flat", outputs=("depth", "triangle_id"))
    xs, ys = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    pix = np.c_[xs.ravel(), ys.ravel()]
    d_cam = opencv_rays(cam, pix)
    d_world = d_cam @ cam.R  # R^T d, row-wise
    rays = np.c_[np.tile(cam.center, (len(pix), 1)), d_world].astype(np.float32)
    scene = o3d.t.geometry.RaycastingScene()
    for m in parts:
        scene.add_triangles(o3d.core.Tensor(m.vertices.astype(np.float32)), o3d.core.Tensor(m.triangles.astype(np.uint32)))
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    t = ans["t_hit"].numpy().reshape(H, W).astype(np.float64)
    o3d_hit = np.isfinite(t)
    o3d_z = t * d_cam[:, 2].reshape(H, W)
    ours_hit = out.triangle_id >= 0
    agree = np.mean(o3d_hit == ours_hit)
    # 99.9%: the two differ only on pixels whose centre ray grazes a triangle edge, where float32
    # (Open3D) and float64 (camgeom) round to different sides.
    assert agree >= 0.999, (name, agree)
    both = o3d_hit & ours_hit
    assert both.sum() > 0.15 * both.size
    rel = np.abs(out.depth[both] - o3d_z[both]) / o3d_z[both]
    # 1e-4 relative, at the pixels where both see a surface, excluding the silhouette pixels where
    # the two may see different surfaces (an edge rounded to either side): Open3D computes in
    # float32 (relative 6e-8 per operation on coordinates of ~5).
    ring = _silhouettes(out.depth)
    ok = rel[~ring[both]]
    # most hit pixels are away from a silhouette (the fisheye, squeezing the scene, has more
    # silhouette pixels: 13% of its hits)
    assert ok.size > 0.8 * both.sum()
    assert ok.max() < 1e-4, (name, ok.max())


def _silhouettes(depth):
    """Pixels next to a jump in depth (> 2%) or a hit/miss boundary: where a ray may graze an
    occluding edge and the two casters may see different surfaces."""
    z = np.where(np.isfinite(depth), depth, np.inf).astype(np.float64)
    e = np.zeros(z.shape, bool)
    for a, b, sa, sb in ((z[:, 1:], z[:, :-1], np.s_[:, 1:], np.s_[:, :-1]), (z[1:], z[:-1], np.s_[1:], np.s_[:-1])):
        with np.errstate(invalid="ignore"):
            jump = ~(np.abs(a - b) <= 0.02 * np.minimum(a, b))
        e[sa] |= jump
        e[sb] |= jump
    return e
