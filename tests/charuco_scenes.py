"""ChArUco views with known corners: OpenCV's board image warped by a homography and a radial lens.

A board of (cols, rows) squares is drawn by ``cv2.aruco.CharucoBoard.generateImage`` at ``PX``
pixels a square with a margin of ``MARGIN`` pixels, so board point (X, Y) (square units) is the
board-image pixel (MARGIN + PX X - 0.5, MARGIN + PX Y - 0.5) (pixel centres at integers). The view
is rendered at twice its size and averaged down 2 x 2 (so edges are anti-aliased); the lens maps a
view pixel u to the pinhole pixel c + (u - c)(1 + k |u - c|^2 / f^2).
"""

from __future__ import annotations

import cv2
import numpy as np

PX = 40
MARGIN = 20


def board(squares=(7, 5), ratio=0.7, dictionary="DICT_4X4_50"):
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary))
    return cv2.aruco.CharucoBoard(squares, 1.0, ratio, d)


def board_image(b) -> np.ndarray:
    cols, rows = b.getChessboardSize()
    return b.generateImage((cols * PX + 2 * MARGIN, rows * PX + 2 * MARGIN), marginSize=MARGIN, borderBits=1)


def homography(size, squares, angle=0.2, tilt=(2e-4, -1e-4), scale=0.8, shift=(0.0, 0.0)) -> np.ndarray:
    """Board-image pixels to view pixels: the board centred in the view, turned, in perspective."""
    w, h = size
    cols, rows = squares
    bw, bh = cols * PX + 2 * MARGIN, rows * PX + 2 * MARGIN
    s = scale * min(w / bw, h / bh)
    c, si = np.cos(angle), np.sin(angle)
    centre = np.array([[1, 0, -bw / 2], [0, 1, -bh / 2], [0, 0, 1.0]])
    rot = np.array([[s * c, -s * si, 0], [s * si, s * c, 0], [0, 0, 1.0]])
    persp = np.array([[1, 0, 0], [0, 1, 0], [tilt[0], tilt[1], 1.0]])
    place = np.array([[1, 0, w / 2 + shift[0]], [0, 1, h / 2 + shift[1]], [0, 0, 1.0]])
    return place @ persp @ rot @ centre


def _apply(H, p):
    q = np.column_stack([p, np.ones(len(p))]) @ H.T
    return q[:, :2] / q[:, 2:]


def _distort(v, centre, f, k):
    """The view pixel u of pinhole pixel v (the lens inverted by fixed-point iteration)."""
    u = v.copy()
    for _ in range(50):
        r2 = np.sum((u - centre) ** 2, axis=1) / f**2
        u = centre + (v - centre) / (1 + k * r2)[:, None]
    return u


def render(b, size=(640, 480), H=None, k=0.0, blur=0.0, noise=0.0, seed=0):
    """(view uint8, true corners (N, 2) by ChArUco id, true marker corners (M, 4, 2) by id)."""
    cols, rows = b.getChessboardSize()
    w, h = size
    H = homography(size, (cols, rows)) if H is None else H
    img = board_image(b)
    # The view at twice the size: view pixel u is 2x pixel 2 u + 0.5.
    S = np.array([[2, 0, 0.5], [0, 2, 0.5], [0, 0, 1.0]])
    H2 = S @ H
    centre, f = np.array([w / 2 - 0.5, h / 2 - 0.5]), float(w)
    if k == 0:
        big = cv2.warpPerspective(img, H2, (2 * w, 2 * h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=128)
    else:
        gx, gy = np.meshgrid(np.arange(2 * w, dtype=np.float32), np.arange(2 * h, dtype=np.float32))
        ux, uy = (gx - 0.5) / 2 - centre[0], (gy - 0.5) / 2 - centre[1]
        s = 1 + k * (ux * ux + uy * uy) / f**2
        vx, vy = centre[0] + ux * s, centre[1] + uy * s
        Hi = np.linalg.inv(H).astype(np.float32)
        den = Hi[2, 0] * vx + Hi[2, 1] * vy + Hi[2, 2]
        mx = (Hi[0, 0] * vx + Hi[0, 1] * vy + Hi[0, 2]) / den
        my = (Hi[1, 0] * vx + Hi[1, 1] * vy + Hi[1, 2]) / den
        big = cv2.remap(img, mx.astype(np.float32), my.astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=128)
    view = cv2.resize(big.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    if blur > 0:
        view = cv2.GaussianBlur(view, (0, 0), blur)
    if noise > 0:
        view = view + np.random.default_rng(seed).normal(0, noise, view.shape)
    view = np.clip(np.round(view), 0, 255).astype(np.uint8)

    def to_view(points):
        return _distort(_apply(H, MARGIN + PX * points - 0.5), centre, f, k)

    corners = to_view(np.asarray(b.getChessboardCorners(), float)[:, :2])
    markers = np.stack([to_view(np.asarray(m, float)[:, :2]) for m in b.getObjPoints()])
    return view, corners, markers


def render_through(b, cam, R, T, size=(640, 480), blur=0.0):
    """(view uint8, true corners (N, 2) by ChArUco id) of the board seen by camgeom camera ``cam``
    (any lens: pixels are ray-cast), board point (X, Y) (square units) at camera point
    R (X, Y, 0) + T. Rendered at twice the size and averaged down 2 x 2, as :func:`render`."""
    w, h = size
    img = board_image(b)
    gx, gy = np.meshgrid(np.arange(2 * w, dtype=float), np.arange(2 * h, dtype=float))
    # Pixel g of the doubled view is view pixel (g - 0.5) / 2.
    pix = np.column_stack([(gx.ravel() - 0.5) / 2, (gy.ravel() - 0.5) / 2])
    rays, ok = cam.rays(pix)
    n = R[:, 2]
    nd = rays @ n
    t = np.where(ok & (nd * (T @ n) > 0), (T @ n) / np.where(np.abs(nd) > 1e-12, nd, 1.0), np.nan)
    board_pts = ((rays * t[:, None]) - T) @ R  # rows: R^T (p - T)
    mx = (MARGIN + PX * board_pts[:, 0] - 0.5).reshape(2 * h, 2 * w)
    my = (MARGIN + PX * board_pts[:, 1] - 0.5).reshape(2 * h, 2 * w)
    mx, my = np.nan_to_num(mx, nan=-1e4), np.nan_to_num(my, nan=-1e4)
    big = cv2.remap(img, mx.astype(np.float32), my.astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=128)
    view = cv2.resize(big.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
    if blur > 0:
        view = cv2.GaussianBlur(view, (0, 0), blur)
    view = np.clip(np.round(view), 0, 255).astype(np.uint8)
    obj = np.asarray(b.getChessboardCorners(), float)
    obj[:, 2] = 0.0
    corners, _ = cam.pixel_from_cam(obj @ R.T + T)
    return view, corners
