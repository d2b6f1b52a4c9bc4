"""Checkerboards with OpenCV's marker (findChessboardCornersSB's CALIB_CB_MARKER): the board of
OpenCV's ``gen_pattern.py -T radon_checkerboard -c 15 -r 10 -m 7 4 7 5 8 5`` drawn by the test under
rotation, perspective and with part of it off the image, found with OpenCV's corner order and ids."""

from __future__ import annotations

import functools

import camgeom
import cv2
import numpy as np
import pytest
from camgeom.boards import detect_boards, find_board

SQUARES = (15, 10)  # gen_pattern's -c, -r
DOTS = ((7, 4), (7, 5), (8, 5))  # its -m cells: the L's corner square (7, 5), arms above and right
BOARD = (SQUARES[0] - 1, SQUARES[1] - 1)  # inner corners
ORIGIN = (7 - 1, SQUARES[1] - 2 - 5)  # the origin corner among them, in the marker's frame
SIZE = (640, 480)


def render(H: np.ndarray, size=SIZE, dots=DOTS, blur=0.6, noise=1.5, seed=0) -> np.ndarray:
    """The board (gen_pattern's cells, 1 = one square, y down; a one-square white margin, grey
    beyond) seen through the homography H (board squares -> image pixels), 2 x 2 supersampled
    (an even count: an edge through a pixel's centre is not biased to one side), blurred and
    noisy, uint8."""
    w, h = size
    s = 2
    ys, xs = np.mgrid[0 : h * s, 0 : w * s]
    p = np.stack([(xs + 0.5) / s - 0.5, (ys + 0.5) / s - 0.5, np.ones_like(xs, float)], -1) @ np.linalg.inv(H).T
    bx, by = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    inside = (bx >= 0) & (by >= 0) & (bx < SQUARES[0]) & (by < SQUARES[1])
    margin = (bx >= -1) & (by >= -1) & (bx < SQUARES[0] + 1) & (by < SQUARES[1] + 1)
    black = inside & (np.floor(bx).astype(int) % 2 == np.floor(by).astype(int) % 2)
    img = np.where(black, 25.0, np.where(margin, 230.0, 140.0))
    for x, y in dots:
        img[np.hypot(bx - x - 0.5, by - y - 0.5) < 0.17] = 230.0 if x % 2 == y % 2 else 25.0
    img = img.reshape(h, s, w, s).mean(axis=(1, 3))
    img = cv2.GaussianBlur(img, (0, 0), blur) + np.random.default_rng(seed).normal(0, noise, img.shape)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def board_corner(H: np.ndarray, c, r) -> np.ndarray:
    """Pixel of the inner corner (c, r) of the marker's frame relative to its origin: columns
    along gen_pattern's x, rows against its y, the origin at the L's corner square's lower-left
    corner (cell (7, 5) -> point (7, 6))."""
    q = np.stack([7 + np.asarray(c, float), 6 - np.asarray(r, float), np.ones(np.shape(c))], -1) @ H.T
    return q[..., :2] / q[..., 2:]


def view(angle: float, scale: float, centre=(320.0, 240.0), tilt=(0.0, 0.0)) -> np.ndarray:
    """Board squares -> pixels: the board's centre at ``centre``, turned by ``angle``, ``scale``
    pixels a square, with a perspective ``tilt``."""
    c, s = np.cos(angle), np.sin(angle)
    to_centre = np.array([[1, 0, -SQUARES[0] / 2], [0, 1, -SQUARES[1] / 2], [0, 0, 1.0]])
    turn = np.array([[scale * c, -scale * s, 0], [scale * s, scale * c, 0], [tilt[0], tilt[1], 1.0]])
    return np.array([[1, 0, centre[0]], [0, 1, centre[1]], [0, 0, 1.0]]) @ turn @ to_centre


VIEWS = {
    "upright": view(0.0, 32.0),
    "turned": view(2.1, 26.0),
    "half turn": view(3.5, 31.0),
    "perspective": view(-0.9, 25.0, tilt=(0.04, 0.03)),
    "partial": view(0.4, 58.0, centre=(300.0, 250.0)),
    "partial, turned": view(4.4, 55.0, centre=(350.0, 220.0), tilt=(-0.02, 0.03)),
}


@functools.cache
def rendered(name: str) -> np.ndarray:
    return render(VIEWS[name])


def found_by_id(corners: np.ndarray, grid: tuple[int, int], origin: tuple[int, int]) -> dict:
    cols, _ = grid
    return {(k % cols - origin[0], k // cols - origin[1]): p for k, p in enumerate(np.asarray(corners).reshape(-1, 2))}


@pytest.mark.parametrize("name", list(VIEWS))
def test_corners_are_the_boards_in_the_markers_frame(name):
    H = VIEWS[name]
    r = camgeom.find_marked_checkerboard(rendered(name))
    assert r.found, r.reason
    cols, rows = r.pattern_size
    ids = found_by_id(r.corners, r.pattern_size, r.origin)
    truth = board_corner(H, [c for c, _ in ids], [q for _, q in ids])
    err = np.linalg.norm(np.array(list(ids.values())) - truth, axis=1)
    # Blurred, noisy, 2 x 2 supersampled edges: a few hundredths of a pixel at the median; 0.3 px
    # allows the worst corner of a strongly foreshortened view and could never pass with a corner
    # one square (>= 25 px) off.
    assert np.median(err) < 0.1 and err.max() < 0.3, (name, err.max())
    if name.startswith("partial"):
        assert cols * rows < BOARD[0] * BOARD[1]
    else:
        assert (cols, rows) == BOARD and r.origin == ORIGIN


def test_same_order_and_ids_as_opencv_where_it_finds_the_board():
    agreed = []
    for name, H in VIEWS.items():
        img = rendered(name)
        ok, cv_corners, meta = cv2.findChessboardCornersSBWithMeta(img, (4, 4), cv2.CALIB_CB_MARKER | cv2.CALIB_CB_LARGER)
        assert ok, f"{name}: OpenCV finds no board"
        rows, cols = meta.shape
        (oy, ox), *rest = np.argwhere(meta == 3)
        assert not rest  # one dark square with a white dot: the L's corner
        theirs = found_by_id(cv_corners, (cols, rows), (ox, oy))
        truth = board_corner(H, [c for c, _ in theirs], [q for _, q in theirs])
        if np.median(np.linalg.norm(np.array(list(theirs.values())) - truth, axis=1)) > 1.0:
            # OpenCV turned its frame here (its ids are whole squares off the drawn board; its
            # corner order on partial square-ish grids depends on the view); camgeom's ids are
            # checked against the drawn board for every view above.
            continue
        r = camgeom.find_marked_checkerboard(img)
        assert r.found, r.reason
        ours = found_by_id(r.corners, r.pattern_size, r.origin)
        common = ours.keys() & theirs.keys()
        # Both are rectangles of the visible corners: the whole board when it is in view, else
        # each a largest one, which may differ where the view is no rectangle; where they
        # overlap the ids agree.
        assert len(common) >= 0.7 * min(len(ours), len(theirs)), (name, len(common), len(ours), len(theirs))
        d = np.array([np.linalg.norm(ours[k] - theirs[k]) for k in common])
        # The two agree to a few hundredths of a pixel at the median; OpenCV's worst corners here
        # are up to 0.7 px off the drawn truth (camgeom's under 0.3 px, the test above), and a
        # corner under a wrong id is a square (>= 25 px) away.
        assert np.median(d) < 0.1 and d.max() < 1.5, (name, np.median(d), d.max())
        if not name.startswith("partial"):
            assert r.pattern_size == (cols, rows) and r.origin == (ox, oy), name
        agreed.append(name)
    # OpenCV's frame is the marker's in all but one partial view.
    assert len(agreed) >= len(VIEWS) - 1, agreed


def test_a_board_without_its_marker_is_refused_with_the_reason():
    H = VIEWS["turned"]
    plain = camgeom.find_marked_checkerboard(render(H, dots=()))
    assert not plain.found and "no marker" in plain.reason and "0 of its squares" in plain.reason
    two = camgeom.find_marked_checkerboard(render(H, dots=DOTS[:2]))
    assert not two.found and "2 of its squares" in two.reason
    # The plain finder still finds the marked board as a checkerboard.
    assert camgeom.find_checkerboard(rendered("turned"), BOARD).found


def test_find_board_places_a_partial_view_on_the_board():
    H = VIEWS["partial, turned"]
    img = rendered("partial, turned")
    points, reason = find_board(img, BOARD, marker_origin=ORIGIN)
    assert reason is None
    seen = np.isfinite(points[:, 0])
    assert 12 <= seen.sum() < len(points)
    k = np.flatnonzero(seen)
    c, r = k % BOARD[0] - ORIGIN[0], k // BOARD[0] - ORIGIN[1]
    assert np.linalg.norm(points[k] - board_corner(H, c, r), axis=1).max() < 0.3  # as above
    # An origin that puts the grid found off the board given is refused, not shifted.
    points, reason = find_board(img, BOARD, marker_origin=(0, 0))
    assert points is None and "runs past" in reason
    with pytest.raises(camgeom.InvalidArgumentError, match="marker_origin"):
        find_board(img, BOARD, marker_origin=(14, 0))
    with pytest.raises(camgeom.InvalidArgumentError, match="marker_origin"):
        find_board(img, BOARD, "circles", marker_origin=ORIGIN)


K = np.array([[600.0, 0, 318.0], [0, 596.0, 242.0], [0, 0, 1]])


@pytest.fixture(scope="module")
def camera_views(tmp_path_factory):
    """Views of the board (20 mm squares) through the camera K, most of them partial, as files."""
    out = tmp_path_factory.mktemp("marked_views")
    paths = []
    for v in range(7):
        R, _ = cv2.Rodrigues(0.3 * np.array([np.sin(1.7 * v), np.cos(1.1 * v), 0.5 * v - 1.5]))
        t = np.array([-150.0 + 12 * v, -100.0 + 8 * (v % 3), 260.0 + 25 * v])
        H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ np.diag([20.0, 20.0, 1.0])
        p = out / f"view{v}.png"
        cv2.imwrite(str(p), render(H / H[2, 2], seed=v))
        paths.append(p)
    return paths


def test_calibration_from_partial_views(camera_views, tmp_path):
    views = detect_boards(camera_views, BOARD, 20.0, marker_origin=ORIGIN)
    assert len(views.names) >= 6, views.failures
    assert min(len(i) for i in views.ids) < BOARD[0] * BOARD[1]  # partial views among them
    cal = camgeom.calibrate_planar(views.object_points, views.image_points, SIZE, model="PINHOLE")
    p = cal.camera.parameters()
    # Corners to ~0.05 px over views spanning the image: focal lengths to about half a percent.
    assert abs(p["fx"] - 600) < 4 and abs(p["fy"] - 596) < 4 and abs(p["cx"] - 318) < 4 and abs(p["cy"] - 242) < 4, p
    from camgeom.cli import main

    argv = ["calibrate", "--images", str(camera_views[0].parent / "view*.png"), "--board", "14x9", "--square", "20"]
    assert main([*argv, "--marker-origin", "6x3", "--model", "PINHOLE", "-o", str(tmp_path / "out"), "-q"]) == 0
    rows = (tmp_path / "out" / "corners.csv").read_text().splitlines()
    assert len(rows) > 6 * 20
