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
    image, blur, noise, low = _degrade(rng, img)
    return Scene(image, px, lens, blur, noise, low, float(steps.min()))


def _degrade(rng: np.random.Generator, img: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Defocus, a light falling off across the image, sensor noise: (image, blur, noise, light)."""
    w, h = SIZE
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
    return np.clip(np.round(a), 0, 255).astype(np.uint8), blur, noise, low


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


def _board_coordinates(cam, R: np.ndarray, T: np.ndarray):
    """Board coordinates (u, v) seen at each pixel centre (-1e9 where the ray misses the board
    plane, behind the camera or outside the lens's domain; `finite` is False there), and each
    pixel's footprint on the board: the derivatives of u and of v along x and y, from the neighbouring pixel centres."""
    w, h = SIZE
    yy, xx = np.mgrid[0:h, 0:w]
    rays, ok = cam.rays(np.column_stack([xx.ravel(), yy.ravel()]).astype(float))
    # The board plane: points T + R (u, v, 0); a ray t d meets it at t = n.T / n.d.
    n = R[:, 2]
    nd = rays @ n
    t = np.where(np.abs(nd) > 1e-12, (T @ n) / np.where(np.abs(nd) > 1e-12, nd, 1.0), -1.0)
    hit = ok & (t > 0)
    local = (t[:, None] * rays - T) @ R
    u = np.where(hit, local[:, 0], np.nan).reshape(h, w)
    v = np.where(hit, local[:, 1], np.nan).reshape(h, w)
    finite = np.isfinite(u) & np.isfinite(v)
    u, v = np.where(finite, u, -1e9), np.where(finite, v, -1e9)
    return u, v, finite, (np.gradient(u, axis=1), np.gradient(u, axis=0)), (np.gradient(v, axis=1), np.gradient(v, axis=0))


def _picture(cam, R: np.ndarray, T: np.ndarray, square: float, background: float) -> np.ndarray:
    u, v, finite, (du_x, du_y), (dv_x, dv_y) = _board_coordinates(cam, R, T)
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


# --- circle grids ---

#: OpenCV's pattern sizes: a symmetric grid of 7 x 5 circles, an asymmetric one of 4 x 11 (its sample).
CIRCLE_PATTERNS = {False: (7, 5), True: (4, 11)}
SPACING = 30.0


@dataclass
class CircleScene:
    image: np.ndarray  # (H, W) uint8
    centres: np.ndarray  # (N, 2) the lens's projections of the circles' centres, OpenCV's row-major order
    centroids: np.ndarray  # (N, 2) centroids of the circles' images (what a blob detector measures)
    asymmetric: bool
    lens: str
    blur: float
    noise: float
    light: float
    radius_px: float  # smallest circle radius in the image, pixels


def circle_board_points(asymmetric: bool) -> np.ndarray:
    """(N, 3) circle centres on the board (OpenCV's object points, spacing SPACING), Z = 0."""
    cols, rows = CIRCLE_PATTERNS[asymmetric]
    k = np.arange(cols * rows)
    x = 2 * (k % cols) + (k // cols) % 2 if asymmetric else k % cols
    return np.column_stack([x * SPACING, (k // cols) * SPACING, np.zeros(len(k))])


def _circle_radius(asymmetric: bool) -> float:
    # Nearest neighbours are a spacing apart (symmetric) or sqrt(2) spacings (asymmetric).
    return (0.3 if not asymmetric else 0.4) * SPACING


def circle_scene(seed: int, asymmetric: bool, lens: str | None = None, camera=None) -> CircleScene:
    """A circle-grid photograph fixed by its seed: dark circles on a white board with a margin of
    a spacing and a half, through a pinhole, barrel or fisheye lens, tilted up to 60 degrees, then
    blurred, unevenly lit and noisy as the checkerboard scenes. ``camera`` (a PinholeCamera) fixes
    the camera instead (views for a calibration)."""
    rng = np.random.default_rng(10_000 + seed + (5000 if asymmetric else 0))
    lens = lens or LENSES[seed % len(LENSES)]
    cam, f = _camera(rng, lens)
    if camera is not None:
        cam, f, lens = camera, camera.intrinsics.fx, "given"
    w, h = SIZE
    obj = circle_board_points(asymmetric)
    radius = _circle_radius(asymmetric)
    lo, hi = obj.min(axis=0) - 1.5 * SPACING, obj.max(axis=0) + 1.5 * SPACING
    centre_board = 0.5 * (lo + hi)
    for _ in range(300):
        R = _rotation(rng)
        span = rng.uniform(0.3, 0.8) * w
        z = f * (hi[0] - lo[0]) / span
        reach = (1.0 - span / w) * 0.5 * z / f
        centre_cam = np.array([rng.uniform(-reach, reach) * w, rng.uniform(-reach, reach) * h, z])
        T = centre_cam - R @ centre_board
        cam_pts = obj @ R.T + T
        if np.any(cam_pts[:, 2] <= 0):
            continue
        px, ok = cam.project(cam_pts)
        rim = _rims(cam, R, T, obj, radius)
        if not ok.all() or rim is None:
            continue
        rim_px, r_px = rim
        if rim_px[..., 0].min() < 6 or rim_px[..., 1].min() < 6 or rim_px[..., 0].max() > w - 7 or rim_px[..., 1].max() > h - 7:
            continue
        if r_px.min() < 2.5:
            continue
        break
    else:
        raise RuntimeError(f"seed {seed}: no pose with the whole grid in view")
    img = _circle_picture(cam, R, T, asymmetric, background=rng.uniform(0.3, 0.7))
    image, blur, noise, low = _degrade(rng, img)
    return CircleScene(image, px, _polygon_centroids(rim_px), asymmetric, lens, blur, noise, low, float(r_px.min()))


def _rims(cam, R, T, obj, radius, n=180):
    """Each circle's outline in pixels (N, n, 2) and its smallest radius there, or None."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ring = np.column_stack([radius * np.cos(t), radius * np.sin(t), np.zeros(n)])
    pts = (obj[:, None, :] + ring[None]).reshape(-1, 3) @ R.T + T
    if np.any(pts[:, 2] <= 0):
        return None
    px, ok = cam.project(pts)
    if not ok.all():
        return None
    px = px.reshape(len(obj), n, 2)
    centre = px.mean(axis=1, keepdims=True)
    return px, np.linalg.norm(px - centre, axis=2).min(axis=1)


def _polygon_centroids(rims: np.ndarray) -> np.ndarray:
    """Area centroids (N, 2) of closed polygons (N, n, 2) (the shoelace formula)."""
    x, y = rims[..., 0], rims[..., 1]
    xn, yn = np.roll(x, -1, axis=1), np.roll(y, -1, axis=1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum(axis=1)
    cx = ((x + xn) * cross).sum(axis=1) / (6 * area)
    cy = ((y + yn) * cross).sum(axis=1) / (6 * area)
    return np.column_stack([cx, cy])


def _circle_picture(cam, R: np.ndarray, T: np.ndarray, asymmetric: bool, background: float) -> np.ndarray:
    """Ray-cast as the checkerboard picture; each pixel covers a circle by its signed distance to
    the circle's edge in pixels (from the board-to-pixel derivatives), a box filter of a straight
    edge, and the board's edge likewise."""
    u, v, finite, (du_x, du_y), (dv_x, dv_y) = _board_coordinates(cam, R, T)
    cols, rows = CIRCLE_PATTERNS[asymmetric]
    s = SPACING
    if asymmetric:
        # The lattice x = y (mod 2) has the orthogonal basis (1, 1), (1, -1): rounding in it finds
        # the nearest point.
        p = np.round((u + v) / (2 * s))
        q = np.round((u - v) / (2 * s))
        gx, gy = p + q, p - q
        inside = (gy >= 0) & (gy < rows) & (gx >= 0) & (gx < 2 * cols) & ((gx - gy) % 2 == 0)
    else:
        gx, gy = np.round(u / s), np.round(v / s)
        inside = (gx >= 0) & (gx < cols) & (gy >= 0) & (gy < rows)
    ou, ov = u - gx * s, v - gy * s
    dist = np.hypot(ou, ov)
    nu, nv = ou / np.maximum(dist, 1e-9), ov / np.maximum(dist, 1e-9)
    # The distance's gradient in pixels: |d(dist)/d(x, y)| board units per pixel.
    gpx = np.hypot(nu * du_x + nv * dv_x, nu * du_y + nv * dv_y)
    radius = _circle_radius(asymmetric)
    circle = np.clip(0.5 + (radius - dist) / np.maximum(gpx, 1e-9), 0.0, 1.0) * inside
    # The board: the grid's extent and a margin of 1.5 spacings, its edge covered the same way.
    x_hi = (2 * cols - 1 if asymmetric else cols - 1) * s
    lo_u, hi_u, lo_v, hi_v = -1.5 * s, x_hi + 1.5 * s, -1.5 * s, (rows - 1) * s + 1.5 * s
    bu = np.clip(0.5 + np.minimum(u - lo_u, hi_u - u) / np.maximum(np.hypot(du_x, du_y), 1e-9), 0, 1)
    bv = np.clip(0.5 + np.minimum(v - lo_v, hi_v - v) / np.maximum(np.hypot(dv_x, dv_y), 1e-9), 0, 1)
    board = bu * bv
    dark, white = 0.08, 0.92
    value = background * (1 - board) + board * (white - (white - dark) * circle)
    value = np.where(finite, value, background)
    return np.round(255 * value).astype(np.uint8)


def centre_errors(found: np.ndarray, truth: np.ndarray, spacing_px: float = 6.0) -> np.ndarray | None:
    """Per-point distance to ``truth`` in the same order, or None if the order is not the truth's
    (a point nearer another true point than its own) or a point is off by a third of the
    smallest spacing (``spacing_px``): a wrong grid."""
    found = np.asarray(found, dtype=float).reshape(-1, 2)
    if found.shape != truth.shape:
        return None
    d = np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2)
    if np.any(d.argmin(axis=1) != np.arange(len(truth))) or d.diagonal().max() > spacing_px / 3:
        return None
    return d.diagonal().copy()
