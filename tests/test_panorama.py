"""A camera turning a full circle: rotations and focal length from correspondences, then the
panorama on a sphere and a cylinder, against the synthetic sky the views were rendered from."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom.errors import InvalidArgumentError

# Views of 320 x 240 at f = 260 (a 63 degree field of view) for the panoramas; the alignment
# test uses 640 x 480 views at f = 520 (the same field, a pixel of 0.11 degree).
W, H, F = 320, 240, 260.0
K = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1.0]])


def sky(d):
    """A smooth RGB texture on the sphere of directions (N, 3) -> (N, 3), 0..255."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    th, ph = np.arctan2(d[..., 0], d[..., 2]), np.arcsin(d[..., 1])
    return np.stack(
        [
            128 + 60 * np.sin(5 * th + 2 * np.sin(3 * ph)) + 30 * np.cos(7 * ph),
            128 + 50 * np.cos(3 * th - 4 * ph) + 20 * np.sin(11 * th) * np.cos(ph),
            100 + 70 * np.sin(2 * th + 6 * ph),
        ],
        -1,
    )


def rot(rvec):
    return camgeom.matrix_from_rvec(rvec)


def turn(n=9, seed=0):
    """cam_from_world of n views a full turn apart, with some tilt and roll."""
    rng = np.random.default_rng(seed)
    rs = []
    for k in range(n):
        world_from_cam = rot([0, 2 * np.pi * k / n, 0]) @ rot([rng.uniform(-0.1, 0.1), 0, 0]) @ rot([0, 0, rng.uniform(-0.05, 0.05)])
        rs.append(world_from_cam.T)
    return rs


def render(r):
    ys, xs = np.mgrid[0:H, 0:W]
    pix = np.stack([xs, ys, np.ones_like(xs)], -1).reshape(-1, 3).astype(float)
    rays = pix @ np.linalg.inv(K).T @ r  # (R^T K^-1 x)^T = x^T K^-T R
    return np.clip(np.round(sky(rays)), 0, 255).astype(np.uint8).reshape(H, W, 3)


def correspondences(rs, n=300, sigma=0.5, outliers=0.2, seed=1, size=(W, H), k=K):
    """Between neighbouring views: pixels of i whose ray lands in j, noise, random outliers."""
    rng = np.random.default_rng(seed)
    W, H = size
    K = k
    out = []
    for i in range(len(rs)):
        j = (i + 1) % len(rs)
        p = rng.uniform([0, 0], [W, H], size=(6 * n, 2))
        rays = np.column_stack([p, np.ones(len(p))]) @ np.linalg.inv(K).T @ rs[i]
        q = rays @ rs[j].T @ K.T
        front = q[:, 2] > 0
        q = q[:, :2] / q[:, 2:]
        keep = front & (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] < W) & (q[:, 1] < H)
        p, q = p[keep][:n], q[keep][:n]
        p = p + rng.normal(0, sigma, p.shape)
        q = q + rng.normal(0, sigma, q.shape)
        bad = rng.random(len(p)) < outliers
        q[bad] = rng.uniform([0, 0], [W, H], size=(bad.sum(), 2))
        out.append((i, j, p, q))
    return out


def angle_deg(r):
    return np.degrees(np.linalg.norm(camgeom.rvec_from_matrix(r)))


def test_a_full_turn_gives_rotations_within_a_tenth_of_a_degree_and_the_focal_within_a_percent():
    rs = turn()
    W, H, F = 640, 480, 520.0
    K = np.array([[F, 0, (W - 1) / 2], [0, F, (H - 1) / 2], [0, 0, 1.0]])
    res = camgeom.align_images([(W, H)] * len(rs), correspondences(rs, n=400, size=(W, H), k=K), motion="rotation")
    assert res.motion == "rotation" and res.aligned.all()
    assert abs(res.focal - F) < 0.01 * F, res.focal
    worst = max(angle_deg((res.rotations[j] @ res.rotations[i].T) @ (rs[j] @ rs[i].T).T) for i in range(len(rs)) for j in range(len(rs)))
    print(f"turn: focal {res.focal:.3f} (true {F}), worst relative rotation {worst:.4f} deg, rms {res.rms:.3f} px")
    # 0.5 px noise (0.06 degree), ~320 inliers per neighbouring pair, a loop of 9 pairs: the
    # relative rotations are known to a few hundredths of a degree.
    assert worst < 0.1, worst
    # The reference's rotation is the identity and ref_from_image is K R_k^T K^-1.
    r = res.reference
    np.testing.assert_allclose(res.rotations[r], np.eye(3), atol=1e-12)
    Kf = np.array([[res.focal, 0, (W - 1) / 2], [0, res.focal, (H - 1) / 2], [0, 0, 1.0]])
    k = (r + 1) % len(rs)
    h = Kf @ res.rotations[k].T @ np.linalg.inv(Kf)
    np.testing.assert_allclose(res.ref_from_image[k], h / h[2, 2], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("surface", ["sphere", "cylinder"])
def test_the_panorama_of_the_turn_is_the_sky(surface):
    rs = turn()
    images = [render(r) for r in rs]
    res = camgeom.align_images([(W, H)] * len(rs), correspondences(rs), motion="rotation")
    Kf = np.array([[res.focal, 0, (W - 1) / 2], [0, res.focal, (H - 1) / 2], [0, 0, 1.0]])
    # The world frame is the reference camera's: the sky seen from it is rotated by R_ref.
    r_ref = rs[res.reference]
    pano = camgeom.mosaic_rotations(images, res.rotations, [Kf] * len(rs), surface=surface, blend="multiband", levels=4)
    assert pano.wraps and pano.surface == surface
    h, w = pano.image.shape[:2]
    assert w == round(2 * np.pi * res.focal)
    f = pano.pixels_per_radian
    u0, v0 = pano.origin
    vs, us = np.mgrid[0:h, 0:w]
    th, t = (us + u0) / f, (vs + v0) / f
    if surface == "sphere":
        d = np.stack([np.sin(th) * np.cos(t), np.sin(t), np.cos(th) * np.cos(t)], -1)
    else:
        d = np.stack([np.sin(th), t, np.cos(th)], -1)
    truth = np.clip(sky(d @ r_ref), 0, 255)  # world directions of the reference's frame
    covered = pano.image[..., 3] == 255
    assert covered.mean() > 0.6
    err = np.abs(pano.image[..., :3].astype(float) - truth)[covered]
    print(f"{surface}: {w}x{h}, mean {err.mean():.2f}, 99th percentile {np.percentile(err, 99):.2f}, max {err.max():.1f}")
    # The estimated rotations (~0.01 degree, ~0.05 px here) and the views' own rounding and
    # bilinear sampling of a texture sloping up to ~15 levels per pixel: about a level on
    # average; the worst pixels sit where the texture is steepest.
    assert err.mean() < 1.5 and np.percentile(err, 99) < 6


def test_rotation_mosaics_refuse_bad_input():
    img = np.zeros((H, W, 3), np.uint8)
    with pytest.raises(InvalidArgumentError, match="surface"):
        camgeom.mosaic_rotations([img], [np.eye(3)], [K], surface="plane")
    with pytest.raises(InvalidArgumentError, match="rotations"):
        camgeom.mosaic_rotations([img], [np.eye(3), np.eye(3)], [K])
    with pytest.raises(InvalidArgumentError, match=r"cam_from_world\[0\]"):
        camgeom.mosaic_rotations([img], [2 * np.eye(3)], [K])
    with pytest.raises(InvalidArgumentError, match=r"intrinsics\[0\]"):
        camgeom.mosaic_rotations([img], [np.eye(3)], [np.eye(3) * -1])
