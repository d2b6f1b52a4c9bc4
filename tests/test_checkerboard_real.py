"""Checkerboard detection on real photographs: OpenCV's sample chessboards, and refusals.

Every board OpenCV finds must be found, with corners where OpenCV's refinement puts them; and no
grid may be returned for a board of another size or for an image without a board.
"""

from __future__ import annotations

import numpy as np
import pytest
from camgeom import find_checkerboard
from conftest import shared
from PIL import Image

OPENCV_PATTERN = (9, 6)  # OpenCV's sample stereo set: 10 x 7 squares
BOUGUET_PATTERN = (12, 13)


def gray(path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("L"))


def opencv_images() -> list:
    return sorted(shared("opencv_chessboards").glob("right*.jpg"))


def bouguet_images() -> list:
    folder = shared("bouguet_calib_example")
    return [folder / f"Image{k}.tif" for k in range(1, 26)]


@pytest.fixture(scope="module")
def opencv_results():
    return {p.name: (gray(p), find_checkerboard(gray(p), OPENCV_PATTERN)) for p in opencv_images()}


def test_every_opencv_sample_board_is_found(opencv_results):
    missed = {name: r.reason for name, (_, r) in opencv_results.items() if not r.found}
    assert len(opencv_results) == 13 and not missed, missed


def test_opencv_sample_corners_agree_with_cornersubpix(opencv_results):
    cv2 = pytest.importorskip("cv2")
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    worst = 0.0
    for name, (img, r) in opencv_results.items():
        ok, theirs = cv2.findChessboardCorners(img, OPENCV_PATTERN)
        assert ok, name
        theirs = cv2.cornerSubPix(img, theirs, (5, 5), (-1, -1), criteria).reshape(-1, 2).astype(float)
        d = np.linalg.norm(r.corners[:, None, :] - theirs[None, :, :], axis=2)
        # The same 54 board corners (a one-to-one nearest match, a square apart otherwise).
        assert len(set(d.argmin(axis=1))) == 54, name
        e = d.min(axis=1)
        worst = max(worst, e.max())
        print(f"{name}: median {np.median(e):.3f} px, max {e.max():.3f} px")
        # Both refine by gradient orthogonality in an 11 x 11 window (OpenCV weights gradients
        # squared, camgeom by magnitude): they agree to a median of 0.07-0.12 px per image on
        # these JPEG-compressed video frames; the worst corner is 0.3 px at most.
        assert np.median(e) < 0.15, name
    assert worst < 0.3, worst


def test_the_order_is_the_same_board_corner_in_every_opencv_view(opencv_results):
    # 9 + 6 is odd: corner 0 is fixed on the board, its first square (corners 0, 1, 9, 10) dark,
    # and rows turn clockwise into columns, in every view.
    for name, (img, r) in opencv_results.items():
        c = r.corners
        centre = (c[0] + c[1] + c[9] + c[10]) / 4
        assert img[int(round(centre[1])), int(round(centre[0]))] < 100, name
        u, v = c[8] - c[0], c[45] - c[0]
        assert u[0] * v[1] - u[1] * v[0] > 0, name


@pytest.mark.parametrize(
    "images, pattern, wrong_sizes",
    [
        (opencv_images, OPENCV_PATTERN, [(8, 6), (9, 5), (8, 5), (10, 6), (9, 7), (7, 6)]),
        (bouguet_images, BOUGUET_PATTERN, [(11, 13), (12, 12), (11, 12), (13, 13), (12, 14)]),
    ],
    ids=["opencv", "bouguet"],
)
def test_no_grid_for_a_board_of_another_size(images, pattern, wrong_sizes):
    named = 0
    for path in images():
        img = gray(path)
        for size in wrong_sizes:
            r = find_checkerboard(img, size)
            assert not r.found, (path.name, size)
            named += f"found {pattern[0]} x {pattern[1]} inner corners" in r.reason.replace(
                f"found {pattern[1]} x {pattern[0]}", f"found {pattern[0]} x {pattern[1]}"
            )
    # Nearly every refusal names the board's true size (one Bouguet image has its board's
    # edge partly off the image: its size cannot be vouched for).
    total = len(images()) * len(wrong_sizes)
    assert named >= 0.9 * total, (named, total)


def test_no_grid_in_images_without_a_board():
    rng = np.random.default_rng(7)
    graf = [gray(p) for p in sorted(shared("graf").glob("img*.png"))]
    # Random texture, a fine grid of lines (every crossing a saddle of the intensity, no
    # squares of alternating colour) and a brick-like pattern, besides the graffiti photographs.
    noise = rng.integers(0, 256, (480, 640)).astype(np.uint8)
    yy, xx = np.mgrid[0:480, 0:640]
    lines = np.where((xx % 24 < 3) | (yy % 24 < 3), 40, 200).astype(np.uint8)
    bricks = np.where((yy % 30 < 4) | (((xx + 40 * ((yy // 30) % 2)) % 80) < 4), 60, 190).astype(np.uint8)
    for k, img in enumerate(graf + [noise, lines, bricks]):
        for size in [(9, 6), (7, 5), (4, 3), (12, 13)]:
            r = find_checkerboard(img, size)
            assert not r.found, (k, size)


def test_every_bouguet_board_is_found():
    missed = {p.name: r.reason for p in bouguet_images() if not (r := find_checkerboard(gray(p), BOUGUET_PATTERN)).found}
    assert not missed, missed
