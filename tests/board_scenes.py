"""Synthetic checkerboard photographs with known corners, for the detector's tests and benchmark.

Each scene shows a 10 x 7-square board (9 x 6 inner corners, a white margin of one square)
through a pinhole, a strongly distorted (barrel) or a fisheye lens, seen at up to 60 degrees of
tilt, then blurs it, lights it unevenly and adds noise. The true corners are the lens's
projections of the board's corners (pixel (0, 0) the centre of the top-left pixel).

The picture is ray-cast: each pixel centre's ray (the lens's own inverse) meets the board plane,
and the pattern there is box-filtered over the pixel's footprint on the board, analytically (the
filtered square wave is zero on each edge line whatever the footprint, so the corners are exact).
camgeom's renderer (``rendering.checkerboard_photo``) gives the same pictures by supersampling, at
a second per scene instead of a few hundredths.
"""

from __future__ import annotations

from dataclasses import dataclass

import camgeom as cg
import numpy as np

SQUARES = (10, 7)
PATTERN = (9, 6)
SIZE = (640, 480)
LENSES = ("pinhole", "barrel", "fisheye")


@dataclass
class Scene:
    image: np.ndarray  # (H, W) uint8
    corners: np.ndarray  # (54, 2) true corner pixels
    lens: str
    blur: float  # Gaussian sigma, pixels
    noise: float  # Gaussian noise sigma, grey levels
    light: float  # darkest / brightest illumination gain across the image
    square_px: float  # shortest distance between neighbouring corners, pixels


def _camera(rng: np.random.Generator, lens: str):
    w, h = SIZE
    cx, cy = (w - 1) / 2 + rng.uniform(-10, 10), (h - 1) / 2 + rng.uniform(-10, 10)
    if lens == "pinhole":
        f = rng.uniform(500, 900)
        return cg.PinholeCamera(cg.Intrinsics(f, f, cx, cy)), f
    if lens == "barrel":
        f = rng.uniform(420, 650)
        k = [rng.uniform(-0.45, -0.2), rng.uniform(0.02, 0.12), 0.0, 0.0, 0.0]
        return cg.PinholeCamera(cg.Intrinsics(f, f, cx, cy), distortion=k), f
    f = rng.uniform(200, 300)
    return cg.Camera("OPENCV_FISHEYE", [f, f, cx, cy, *rng.uniform(-0.02, 0.02, 4)]), f


def _rotation(rng: np.random.Generator) -> np.ndarray:
    # The board tilted up to 60 degrees away from facing the camera, turned any way in its plane.
    tilt = np.radians(rng.uniform(0, 60))
    axis = rng.uniform(0, 2 * np.pi)
    spin = rng.uniform(0, 2 * np.pi)
    r_tilt = cg.matrix_from_rvec(tilt * np.array([np.cos(axis), np.sin(axis), 0.0]))
    r_spin = cg.matrix_from_rvec([0.0, 0.0, spin])
    return r_tilt @ r_spin


def scene(seed: int, lens: str | None = None) -> Scene:
    """One scene, fixed by its seed (the lens too unless given)."""
    rng = np.random.default_rng(seed)
    lens = lens or LENSES[seed % len(LENSES)]
    cam, f = _camera(rng, lens)
    square = 30.0
    w, h = SIZE
    for _ in range(200):
        R = _rotation(rng)
        # The board spans 20% to 75% of the image width (fisheye boards look smaller: closer).
        span = rng.uniform(0.2, 0.75) * w
        z = f * (SQUARES[0] + 2) * square / span
        centre_board = np.array([SQUARES[0] * square / 2, SQUARES[1] * square / 2, 0.0])
        reach = (1.0 - span / w) * 0.5 * z / f
        centre_cam = np.array([rng.uniform(-reach, reach) * w, rng.uniform(-reach, reach) * h, z])
        T = centre_cam - R @ centre_board
        corners_cam = cg.checkerboard_corners(SQUARES, square, R=R, T=T)
        if np.any(corners_cam[:, 2] <= 0):
            continue
        px, ok = cam.project(corners_cam)
        if not ok.all() or px[:, 0].min() < 6 or px[:, 1].min() < 6 or px[:, 0].max() > w - 7 or px[:, 1].max() > h - 7:
            continue
        grid = px.reshape(PATTERN[1], PATTERN[0], 2)
        steps = np.concatenate([np.linalg.norm(np.diff(grid, axis=0), axis=2).ravel(), np.linalg.norm(np.diff(grid, axis=1), axis=2).ravel()])
        if steps.min() < 7:
            continue
        break
    else:
        raise RuntimeError(f"seed {seed}: no pose with the whole board in view")
    img = _picture(cam, R, T, square, background=rng.uniform(0.3, 0.7))
    corners = px
    # Degradations: defocus, a light falling off across the image, sensor noise.
    blur = rng.uniform(0.0, 2.5)
    noise = rng.uniform(0.0, 8.0)
    a = img.astype(np.float64)
    if blur > 0.3:
        import cv2

        a = cv2.GaussianBlur(a, (0, 0), blur)
    yy, xx = np.mgrid[0:h, 0:w]
    theta = rng.uniform(0, 2 * np.pi)
    ramp = ((xx - w / 2) * np.cos(theta) + (yy - h / 2) * np.sin(theta)) / (0.5 * np.hypot(w, h))
    low = rng.uniform(0.35, 1.0)
    gain = 0.5 * (1 + low) + 0.5 * (1 - low) * ramp
    a = a * gain + rng.normal(0.0, noise, a.shape)
    image = np.clip(np.round(a), 0, 255).astype(np.uint8)
    return Scene(image, corners, lens, blur, noise, low, float(steps.min()))


def _square_wave_filtered(x: np.ndarray, width: np.ndarray, s: float) -> np.ndarray:
    """The square wave (+1 on [0, s), -1 on [s, 2 s), period 2 s) averaged over [x - width / 2,
    x + width / 2]: differences of its integral, the triangle wave s - |x mod 2 s - s|."""
    tri = lambda t: s - np.abs(np.mod(t, 2 * s) - s)  # noqa: E731
    w = np.maximum(width, 1e-9)
    return (tri(x + w / 2) - tri(x - w / 2)) / w


def _inside_filtered(x: np.ndarray, width: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The fraction of [x - width / 2, x + width / 2] inside [lo, hi]."""
    w = np.maximum(width, 1e-9)
    return np.clip((np.minimum(x + w / 2, hi) - np.maximum(x - w / 2, lo)) / w, 0.0, 1.0)


def _picture(cam, R: np.ndarray, T: np.ndarray, square: float, background: float) -> np.ndarray:
    w, h = SIZE
    yy, xx = np.mgrid[0:h, 0:w]
    rays, ok = cam.rays(np.column_stack([xx.ravel(), yy.ravel()]).astype(float))
    # The board plane: points T + R (u, v, 0); a ray t d meets it at t = n.T / n.d.
    n = R[:, 2]
    nd = rays @ n
    t = np.where(np.abs(nd) > 1e-12, (T @ n) / np.where(np.abs(nd) > 1e-12, nd, 1.0), -1.0)
    hit = ok & (t > 0)
    local = (t[:, None] * rays - T) @ R
    u = np.where(hit, local[:, 0], np.inf).reshape(h, w)
    v = np.where(hit, local[:, 1], np.inf).reshape(h, w)
    finite = np.isfinite(u) & np.isfinite(v)
    u, v = np.where(finite, u, -1e9), np.where(finite, v, -1e9)
    # The pixel's footprint on the board, per board axis (from the neighbouring pixel centres).
    du_x, du_y = np.gradient(u, axis=1), np.gradient(u, axis=0)
    dv_x, dv_y = np.gradient(v, axis=1), np.gradient(v, axis=0)
    wu = np.minimum(np.abs(du_x) + np.abs(du_y), 10 * square)
    wv = np.minimum(np.abs(dv_x) + np.abs(dv_y), 10 * square)
    nx, ny = SQUARES
    # Squares on u in [-s, (nx - 1) s], v in [-s, (ny - 1) s] (inner corner (0, 0) at the origin);
    # the white margin one square wider.
    squares = _inside_filtered(u, wu, -square, (nx - 1) * square) * _inside_filtered(v, wv, -square, (ny - 1) * square)
    board = _inside_filtered(u, wu, -2 * square, nx * square) * _inside_filtered(v, wv, -2 * square, ny * square)
    checker = 0.5 + 0.5 * _square_wave_filtered(u, wu, square) * _square_wave_filtered(v, wv, square)
    dark, white = 0.08, 0.92
    pattern = dark + (white - dark) * checker
    value = background * (1 - board) + board * (white * (1 - squares) + squares * pattern)
    value = np.where(finite, value, background)
    return np.round(255 * value).astype(np.uint8)


def corner_errors(found: np.ndarray, truth: np.ndarray) -> np.ndarray | None:
    """Per-corner distance to the true corner if ``found`` is the board's grid (each true corner
    matched by exactly one found corner, within 2 pixels), else None: a wrong grid."""
    found = np.asarray(found, dtype=float).reshape(-1, 2)
    if found.shape != truth.shape:
        return None
    d = np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2)
    nearest = d.argmin(axis=1)
    e = d.min(axis=1)
    # A corner one square off is 7 px or more away in these scenes: 2 px separates them.
    if len(set(nearest.tolist())) != len(truth) or e.max() > 2.0:
        return None
    return e
