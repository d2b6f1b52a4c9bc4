"""The plane camera on real data: Bouguet's calibration example (published K, distortion, poses).

The board is the plane Z_w = 0 of each view's world frame, so Eq. 28 applies directly. The
published pixel error of that calibration is 0.117 / 0.115 px (std per axis over 20 views): the
tolerances below are a small multiple of it, because the corners carry that detection noise.
"""

from __future__ import annotations

import re

import camgeom
import cv2
import numpy as np
import pytest
from conftest import shared
from test_models_support import rotation


def published():
    text = shared("bouguet_calib_example", "reference", "Calib_Results.m").read_text()

    def vec(name):
        m = re.search(rf"^{name}\s*=\s*\[([^\]]*)\];", text, re.M)
        return np.array([float(v) for v in m.group(1).split(";")])

    fc, cc, kc = vec("fc"), vec("cc"), vec("kc")
    K = np.array([[fc[0], 0, cc[0]], [0, fc[1], cc[1]], [0, 0, 1.0]])
    poses = {i: (rotation(vec(f"omc_{i}")), vec(f"Tc_{i}")) for i in (1, 2, 5)}
    return K, kc, poses


def corners(image):
    path = shared("bouguet_calib_example", "reference", "corners_Calib_Results_images1-20.csv")
    table = np.loadtxt(path, delimiter=",", skiprows=1)
    rows = table[table[:, 0] == image]
    rows = rows[np.argsort(rows[:, 1])]
    return rows[:, 2:4], rows[:, 4:7]


def distort(xn, kc):
    """Bouguet's model (k1, k2, p1, p2, k3) on normalised coordinates, written out."""
    x, y = xn[:, 0], xn[:, 1]
    r2 = x * x + y * y
    radial = 1 + kc[0] * r2 + kc[1] * r2**2 + kc[4] * r2**3
    dx = 2 * kc[2] * x * y + kc[3] * (r2 + 2 * x * x)
    dy = kc[2] * (r2 + 2 * y * y) + 2 * kc[3] * x * y
    return np.stack([x * radial + dx, y * radial + dy], axis=1)


def undistort_pixels(px, K, kc):
    """Ideal pixels from distorted ones by fixed-point iteration (converges for this lens)."""
    xd = (px - K[:2, 2]) / np.diag(K)[:2]
    x = xd.copy()
    for _ in range(100):
        x = x + (xd - distort(x, kc))
    return x * np.diag(K)[:2] + K[:2, 2]


def P_of(K, pose):
    R, T = pose
    return K @ np.hstack([R, T[:, None]])


def test_eq28_reproduces_the_detected_corners():
    K, kc, poses = published()
    px, board = corners(1)
    H = camgeom.image_from_plane(P_of(K, poses[1]), [0, 0, 1], 0.0)
    h = np.hstack([board[:, :2], np.ones((len(board), 1))]) @ H.T
    ideal = h[:, :2] / h[:, 2:]
    xd = distort((ideal - K[:2, 2]) / np.diag(K)[:2], kc)
    err = xd * np.diag(K)[:2] + K[:2, 2] - px
    rms = np.sqrt((err**2).mean(axis=0))
    # Published 0.117 / 0.115 px over 20 views (measured 0.106 / 0.101 on view 1); a single view
    # within about 2x of it.
    assert (rms < 0.25).all(), rms


@pytest.mark.parametrize("image", [1, 2, 5])
def test_backprojection_recovers_the_board(image):
    K, kc, poses = published()
    px, board = corners(image)
    pts, mask = camgeom.backproject_to_plane(P_of(K, poses[image]), undistort_pixels(px, K, kc), [0, 0, 1], 0.0)
    assert mask.all()
    assert np.abs(pts[:, 2]).max() < 1e-9  # on the plane by construction
    err = np.linalg.norm(pts[:, :2] - board[:, :2], axis=1)
    # 0.12 px of corner noise per axis at ~850 mm and f = 657 px is ~0.16 mm per axis, ~0.23 mm
    # as a 2D distance (measured 0.20-0.27 mm on these views); 0.4 mm leaves room for pose error.
    assert np.sqrt((err**2).mean()) < 0.4


def test_induced_homography_between_two_views():
    K, kc, poses = published()
    px1, board1 = corners(1)
    px2, board2 = corners(2)
    np.testing.assert_array_equal(board1, board2)
    u1, u2 = undistort_pixels(px1, K, kc), undistort_pixels(px2, K, kc)
    # Both published poses are cam_from_board for the same board: the plane is Z = 0 of that frame.
    H = camgeom.homography_from_plane(P_of(K, poses[1]), P_of(K, poses[2]), [0, 0, 1], 0.0)
    h = np.hstack([u1, np.ones((len(u1), 1))]) @ H.T
    err = np.linalg.norm(h[:, :2] / h[:, 2:] - u2, axis=1)
    rms = np.sqrt((err**2).mean())
    # Corner noise of both views (~0.12 px per axis each) plus pose error; measured 0.17 px.
    assert rms < 0.5, rms
    # OpenCV's least-squares homography on the same pairs fits the noise, so it is a lower bound.
    Hcv, _ = cv2.findHomography(u1, u2, 0)
    hc = np.hstack([u1, np.ones((len(u1), 1))]) @ Hcv.T
    rms_cv = np.sqrt((np.linalg.norm(hc[:, :2] / hc[:, 2:] - u2, axis=1) ** 2).mean())
    assert rms_cv <= rms < 3 * rms_cv + 0.1
