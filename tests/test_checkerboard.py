"""Checkerboard detector: boundary, synthetic boards with known corners, the Bouguet images."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom import InvalidArgumentError, find_checkerboard
from conftest import shared

# --- synthetic boards ------------------------------------------------------------------------


def render_board(cols, rows, image_from_board, shape, square=1.0, supersample=4, blur=0.0, rng=None, noise=0.0, margin=0.0):
    """A board of (cols + 1) x (rows + 1) squares of `square` board units, no white margin unless
    `margin` > 0, seen through the homography `image_from_board` (board units -> pixels), on a
    grey background. Returns the uint8 image and the true inner corners, row-major."""
    h, w = shape
    s = supersample
    ys, xs = np.mgrid[0 : h * s, 0 : w * s]
    px = (xs + 0.5) / s - 0.5
    py = (ys + 0.5) / s - 0.5
    board_from_image = np.linalg.inv(image_from_board)
    q = board_from_image @ np.stack([px.ravel(), py.ravel(), np.ones(px.size)])
    bx = (q[0] / q[2]).reshape(px.shape) / square
    by = (q[1] / q[2]).reshape(px.shape) / square
    inside = (bx >= 0) & (bx < cols + 1) & (by >= 0) & (by < rows + 1)
    board = np.where((np.floor(bx) + np.floor(by)) % 2 == 0, 30.0, 220.0)
    m = margin
    on_card = (bx >= -m) & (bx < cols + 1 + m) & (by >= -m) & (by < rows + 1 + m)
    img = np.where(inside, board, np.where(on_card, 220.0, 120.0))
    img = img.reshape(h, s, w, s).mean(axis=(1, 3))
    if blur > 0:
        from scipy.ndimage import gaussian_filter

        img = gaussian_filter(img, blur)
    if noise > 0:
        img = img + rng.normal(0, noise, img.shape)
    corners_board = np.array([[(i + 1) * square, (j + 1) * square] for j in range(rows) for i in range(cols)])
    c = image_from_board @ np.c_[corners_board, np.ones(len(corners_board))].T
    corners = (c[:2] / c[2]).T
    return np.clip(np.round(img), 0, 255).astype(np.uint8), corners


def oblique_homography(scale=22.0, offset=(60.0, 50.0), tilt=0.0006, shear=0.15, angle=0.2):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[scale * c, -scale * s + shear * scale, offset[0]], [scale * s, scale * c, offset[1]], [tilt * scale, 0.5 * tilt * scale, 1.0]])


def match_symmetry(found, truth, cols, rows):
    """The smallest max distance between `found` and `truth` over the board's symmetries."""
    grid = truth.reshape(rows, cols, 2)
    best = np.inf
    variants = [grid, grid[::-1, ::-1], grid[::-1], grid[:, ::-1]]
    if cols == rows:
        variants += [np.transpose(v, (1, 0, 2)) for v in variants]
    for v in variants:
        best = min(best, np.abs(found - v.reshape(-1, 2)).max())
    return best


def test_synthetic_oblique_board_is_found_to_a_twentieth_of_a_pixel():
    cols, rows = 9, 6
    H = oblique_homography()
    # 8 x 8 supersampling: the rendering's own coverage error is below ~0.02 px.
    img, truth = render_board(cols, rows, H, (320, 400), square=1.0, blur=0.8, supersample=8)
    r = find_checkerboard(img, (cols, rows))
    assert r.found, r.reason
    assert r.corners.shape == (cols * rows, 2) and r.corners.dtype == np.float64
    # cols + rows odd: the order is fixed on the board, so it must equal the rendered order up to
    # the one half-turn the rule allows, and the rule picks the dark first square.
    err = np.abs(r.corners - truth).max()
    err_rot = np.abs(r.corners - truth[::-1]).max()
    # Anti-aliased rendering and 0.8 px blur: the estimator's own bias is ~0.01 px (Rust test);
    # u8 rounding of the image adds a little.
    print(f"synthetic: max {err:.4f} px, median {np.median(np.linalg.norm(r.corners - truth, axis=1)):.4f} px")
    assert err < 0.05, (err, err_rot)


def test_order_rule_picks_the_dark_first_square():
    cols, rows = 7, 4
    img, truth = render_board(cols, rows, oblique_homography(angle=0.05), (240, 300), blur=0.7)
    r = find_checkerboard(img, (cols, rows))
    assert r.found, r.reason
    c = r.corners
    centre = (c[0] + c[1] + c[cols] + c[cols + 1]) / 4
    assert img[int(round(centre[1])), int(round(centre[0]))] < 100
    # Rows run along the 7-corner direction, and the row direction turned clockwise gives the
    # column direction (image x, y handedness).
    u = c[cols - 1] - c[0]
    v = c[(rows - 1) * cols] - c[0]
    assert u[0] * v[1] - u[1] * v[0] > 0


def test_pattern_size_either_way_round_gives_the_requested_shape():
    img, truth = render_board(8, 5, oblique_homography(), (300, 360), blur=0.7)
    a = find_checkerboard(img, (8, 5))
    b = find_checkerboard(img, (5, 8))
    assert a.found and b.found
    # The same corners, as 5 rows of 8 or 8 rows of 5.
    assert match_symmetry(b.corners, a.corners.reshape(5, 8, 2).transpose(1, 0, 2).reshape(-1, 2), 5, 8) < 1e-9


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_noisy_distorted_board_under_uneven_light(seed):
    rng = np.random.default_rng(seed)
    cols, rows = 10, 7
    # The whole board stays inside the 480 x 360 image for every angle drawn.
    H = oblique_homography(scale=20, offset=(110, 50), angle=rng.uniform(-0.3, 0.3))
    img, truth = render_board(cols, rows, H, (360, 480), blur=0.9, rng=rng, noise=2.0, supersample=8)
    # A brightness ramp from 35% to 100% left to right (uneven lighting).
    ramp = np.linspace(0.35, 1.0, img.shape[1])[None, :]
    img = np.round(img * ramp).astype(np.uint8)
    r = find_checkerboard(img, (cols, rows))
    assert r.found, r.reason
    # Noise sigma 2 grey levels on edges of 66 (dark end) to 190 levels: measured max 0.06-0.12 px
    # over the 70 corners for these seeds (0.03-0.07 px without noise and ramp).
    assert match_symmetry(r.corners, truth, cols, rows) < 0.15


@pytest.mark.parametrize("square", [5.0, 8.0])
def test_small_squares_are_found(square):
    # A 640 x 480 view is searched at half size first, where 8-pixel squares are 4 pixels and the
    # board may read as a whole board of another size: the full-size image still decides.
    c, s = np.cos(0.3), np.sin(0.3)
    H = np.array([[square * c, -square * s, 200.0], [square * s, square * c, 150.0], [0, 0, 1.0]])
    img, truth = render_board(9, 6, H, (480, 640), margin=1.0, blur=0.8)
    r = find_checkerboard(img, (9, 6))
    assert r.found, r.reason
    # The refinement window (2 px half-size at these squares) spans the blurred edges of the
    # neighbouring squares: up to 0.46 px measured at 5-pixel squares, 0.35 at 8.
    assert match_symmetry(r.corners, truth, 9, 6) < 0.6


def test_no_board_gives_a_reason(rng):
    blank = np.full((240, 320), 128, np.uint8)
    r = find_checkerboard(blank, (9, 6))
    assert not r.found and r.corners is None and "no board" in r.reason
    noise = rng.integers(0, 256, (240, 320)).astype(np.uint8)
    r = find_checkerboard(noise, (9, 6))
    assert not r.found and r.reason


def test_wrong_size_names_the_size_found():
    img, _ = render_board(9, 6, oblique_homography(), (320, 400), blur=0.8)
    # A whole board (its border on all four sides) of another size is named, oriented like the
    # request, whether the request is smaller or larger.
    small = find_checkerboard(img, (7, 5))
    assert not small.found and "found 9 x 6 inner corners" in small.reason and "not the requested 7 x 5" in small.reason
    big = find_checkerboard(img, (6, 10))
    assert not big.found and "found 6 x 9 inner corners" in big.reason
    # Part of the board behind clutter: not a whole board, so the reason says what the grid holds.
    hidden = img.copy()
    hidden[:, 200:] = np.random.default_rng(1).integers(0, 256, hidden[:, 200:].shape)
    part = find_checkerboard(hidden, (9, 6))
    assert not part.found and "too small" in part.reason


@pytest.mark.parametrize("extra", [(1, 0), (0, 1), (1, 1), (2, 0)])
def test_a_larger_board_is_never_taken_for_the_requested_one(extra):
    # Every 9 x 6 window of a larger board is a complete grid; none has the board's border on
    # all four sides, so none is returned.
    cols, rows = 9 + extra[0], 6 + extra[1]
    img, _ = render_board(cols, rows, oblique_homography(scale=20), (360, 440), blur=0.8, margin=0.8)
    r = find_checkerboard(img, (9, 6))
    assert not r.found, r.corners
    assert f"found {cols} x {rows} inner corners" in r.reason


def test_bad_arguments_raise_and_inputs_are_not_modified():
    img, _ = render_board(5, 4, oblique_homography(), (200, 240), blur=0.7)
    before = img.copy()
    find_checkerboard(img, (5, 4))
    assert np.array_equal(img, before)
    with pytest.raises(InvalidArgumentError, match="image"):
        find_checkerboard(img.astype(np.float64), (5, 4))
    with pytest.raises(InvalidArgumentError, match="image"):
        find_checkerboard(np.dstack([img] * 3), (5, 4))
    with pytest.raises(InvalidArgumentError, match="pattern_size"):
        find_checkerboard(img, (1, 4))
    with pytest.raises(InvalidArgumentError, match="pattern_size"):
        find_checkerboard(img, "5x4")
    with pytest.raises(InvalidArgumentError, match="sigma"):
        find_checkerboard(img, (5, 4), sigma=float("nan"))
    with pytest.raises(ValueError):  # InvalidArgumentError is also a ValueError
        find_checkerboard(np.zeros((4, 4), np.uint8), (5, 4))


# --- Bouguet's calibration example ------------------------------------------------------------

BOUGUET = ("bouguet_calib_example",)
PATTERN = (12, 13)  # 12 x 13 = 156 inner corners: see test_reference_corner_count


def bouguet_image(k):
    from PIL import Image

    return np.asarray(Image.open(shared(*BOUGUET, f"Image{k}.tif")).convert("L"))


def bouguet_reference():
    path = shared(*BOUGUET, "reference", "corners_Calib_Results_images1-20.csv")
    return np.genfromtxt(path, delimiter=",", skip_header=1)


def test_reference_corner_count():
    ref = bouguet_reference()
    one = ref[ref[:, 0] == 1]
    # The issue says 11 x 12 inner corners; the toolbox's corners say 12 x 13 (11 x 12 is the
    # toolbox's count of squares spanned by the grid; the board has 13 x 14 squares).
    assert len(np.unique(one[:, 4])) == 12 and len(np.unique(one[:, 5])) == 13 and len(one) == 156


@pytest.fixture(scope="module")
def bouguet_results():
    return {k: find_checkerboard(bouguet_image(k), PATTERN) for k in range(1, 21)}


def to_reference_order(corners, ref_xy, cols=PATTERN[0], rows=PATTERN[1]):
    """`corners` permuted by the board symmetry that brings them closest to the reference."""
    best, best_err = None, np.inf
    g = corners.reshape(rows, cols, 2)
    variants = [g, g[::-1, ::-1], g[::-1], g[:, ::-1]]
    variants += [np.transpose(v, (1, 0, 2)) for v in variants]
    for v in variants:
        v = v.reshape(-1, 2)
        if v.shape != ref_xy.shape:
            continue
        e = np.linalg.norm(v - ref_xy, axis=1)
        if np.median(e) < best_err:
            best, best_err = v, np.median(e)
    return best


def test_bouguet_board_found_in_at_least_18_of_20(bouguet_results):
    found = [k for k, r in bouguet_results.items() if r.found]
    for k, r in bouguet_results.items():
        if not r.found:
            print(f"Image{k}: {r.reason}")
    assert len(found) >= 18, found


def test_bouguet_corners_agree_with_the_toolbox(bouguet_results):
    ref = bouguet_reference()
    medians = []
    for k, r in bouguet_results.items():
        if not r.found:
            continue
        ref_xy = ref[ref[:, 0] == k][:, 2:4]
        # The toolbox's index order: X (12 values) fastest, Y from 360 down to 0.
        ours = to_reference_order(r.corners, ref_xy.reshape(13, 12, 2).reshape(-1, 2))
        e = np.linalg.norm(ours - ref_xy, axis=1)
        medians.append(np.median(e))
        print(f"Image{k}: median {np.median(e):.3f} px, max {e.max():.3f} px")
        # The toolbox's own refinement (11 x 12 window, squared-gradient weights) and ours
        # (|g| weights, window 0.4 of the square size) differ by up to ~0.5 px on this blurred,
        # interlaced video; OpenCV's cornerSubPix started at the toolbox corners moves them by
        # a median 0.13-0.16 px too. A wrong correspondence would be off by a square (>= 13 px).
        assert e.max() < 1.0
    # Measured: median of the per-image medians 0.158 px (0.09-0.25 px per image).
    assert np.median(medians) < 0.25


def test_bouguet_order_is_the_same_board_corner_in_every_view(bouguet_results):
    ref = bouguet_reference()
    # cols + rows = 25 is odd: our corner 0 must always be the same board corner, so the symmetry
    # that maps our order onto the toolbox's must be the same for every image.
    # The toolbox's own frame is not consistent: in Image5 its X axis runs along the 13-corner
    # direction (13 distinct X_mm values, 12 elsewhere), so Image5 is left out of this check.
    perms = set()
    for k, r in bouguet_results.items():
        ref_k = ref[ref[:, 0] == k]
        if not r.found or len(np.unique(ref_k[:, 4])) != 12:
            continue
        ref_xy = ref[ref[:, 0] == k][:, 2:4]
        d = np.linalg.norm(r.corners[:, None, :] - ref_xy[None, :, :], axis=2)
        perms.add(tuple(d.argmin(axis=1)))
    assert len(perms) == 1


def test_opencv_finds_fewer_bouguet_boards(bouguet_results):
    cv2 = pytest.importorskip("cv2")
    ours = sum(r.found for r in bouguet_results.values())
    theirs = 0
    for k in range(1, 21):
        ok, _ = cv2.findChessboardCorners(bouguet_image(k), PATTERN, flags=cv2.CALIB_CB_ADAPTIVE_THRESH)
        theirs += bool(ok)
    print(f"boards found in Image1..20: camgeom {ours}, cv2.findChessboardCorners {theirs}")
    assert ours > theirs


def test_exported_names():
    assert camgeom.find_checkerboard is find_checkerboard
    assert camgeom.CheckerboardResult.__name__ == "CheckerboardResult"


def test_half_turn_symmetric_board_starts_nearest_the_top_left():
    # 8 + 6 is even: the board looks the same after a half turn, so the rule falls back to the
    # image: corner 0 is the candidate with the smallest x + y.
    cols, rows = 8, 6
    img, truth = render_board(cols, rows, oblique_homography(angle=0.1), (320, 400), blur=0.8)
    r = find_checkerboard(img, (cols, rows))
    assert r.found, r.reason
    c = r.corners
    assert c[0].sum() < c[-1].sum()
    turned = find_checkerboard(np.ascontiguousarray(img[::-1, ::-1]), (cols, rows))
    assert turned.found, turned.reason
    # The same rule in the turned image: corner 0 is again the top-left candidate, i.e. the
    # physical corner opposite the first one.
    flipped_back = np.array([399, 319]) - turned.corners
    assert np.abs(flipped_back[::-1] - c).max() < 0.05


def test_result_object():
    img, _ = render_board(5, 4, oblique_homography(), (200, 240), blur=0.7)
    r = find_checkerboard(img, (5, 4))
    assert bool(r) and r.pattern_size == (5, 4) and r.reason is None and r.candidates >= 20
    assert "found=True" in repr(r)
    miss = find_checkerboard(np.zeros((50, 60), np.uint8), (5, 4))
    assert not miss and miss.corners is None and "found=False" in repr(miss)
