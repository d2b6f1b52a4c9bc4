"""ArUco markers and ChArUco boards against cv2.aruco on views with known corners
(tests/charuco_scenes.py), partial views, images without markers, and calibration from partial
ChArUco views (API and CLI)."""

from __future__ import annotations

import camgeom
import charuco_scenes as cs
import cv2
import numpy as np
import pytest
from camgeom.boards import board_points, detect_boards, find_board

SIZE = (640, 480)


def _cv_markers(b, view):
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(b.getDictionary(), p).detectMarkers(view)
    if ids is None:
        return np.zeros(0, int), np.zeros((0, 4, 2))
    order = np.argsort(ids.ravel())
    return ids.ravel()[order], np.asarray(corners)[:, 0][order]


def _cv_charuco(b, view):
    corners, ids, _, _ = cv2.aruco.CharucoDetector(b).detectBoard(view)
    if ids is None:
        return np.zeros(0, int), np.zeros((0, 2))
    return ids.ravel(), corners.reshape(-1, 2)


VIEWS = {
    "plain": dict(),
    "barrel lens": dict(k=-0.25),
    "blur and noise": dict(blur=1.0, noise=4.0),
    "oblique": dict(H=cs.homography(SIZE, (7, 5), angle=-0.6, tilt=(6e-4, 3e-4))),
}


@pytest.mark.parametrize("name", VIEWS)
def test_markers_and_corners_as_opencv_finds_them_and_no_less_accurate(name):
    b = cs.board()
    view, corners, markers = cs.render(b, **VIEWS[name])
    ids, mc = camgeom.detect_markers(view)
    cv_ids, cv_mc = _cv_markers(b, view)
    assert list(ids) == list(cv_ids) == list(range(17))  # a 7 x 5 board has 17 markers, all in view
    err = np.linalg.norm(mc - markers[ids], axis=2)
    cv_err = np.linalg.norm(cv_mc - markers[cv_ids], axis=2)
    # Both refine the same anti-aliased corners; 0.02 px of slack is the spread between views of
    # the rendering's resampling error.
    assert np.median(err) <= np.median(cv_err) + 0.02, (np.median(err), np.median(cv_err))
    cids, cc, mids, _ = camgeom.detect_charuco(view, (7, 5), 0.7)
    assert list(mids) == list(ids)
    cv_cids, cv_cc = _cv_charuco(b, view)
    assert sorted(cids) == sorted(cv_cids) == list(range(24))
    e = np.linalg.norm(cc - corners[cids], axis=1)
    cv_e = np.linalg.norm(cv_cc - corners[cv_cids], axis=1)
    assert np.median(e) <= np.median(cv_e) + 0.02, (np.median(e), np.median(cv_e))
    # X-junctions of the rendered board: a few hundredths of a pixel sharp, a tenth blurred and noisy.
    assert np.max(e) < 0.3, np.max(e)


def test_partial_views_give_the_right_ids():
    b = cs.board()
    for shift in ((260.0, 0.0), (-250.0, 60.0), (0.0, 190.0)):
        view, corners, _ = cs.render(b, H=cs.homography(SIZE, (7, 5), shift=shift, scale=0.9))
        cids, cc, _, _ = camgeom.detect_charuco(view, (7, 5), 0.7)
        assert 4 <= len(cids) < 24, (shift, len(cids))
        # Each corner found is where its id's corner is (a wrong id would be a square away).
        assert np.max(np.linalg.norm(cc - corners[cids], axis=1)) < 0.3
        cv_cids, _ = _cv_charuco(b, view)
        assert set(cids) >= set(cv_cids) - {i for i in cv_cids if not (2 < corners[i][0] < SIZE[0] - 3 and 2 < corners[i][1] < SIZE[1] - 3)}


def test_no_markers_in_images_without_them():
    rng = np.random.default_rng(7)
    images = [rng.integers(0, 256, (240, 320), dtype=np.uint8)]
    # Blocky noise: dark and bright squares of a marker's cell size, the likeliest false markers.
    images.append(np.kron(rng.integers(0, 2, (30, 40)) * 200 + 30, np.ones((8, 8))).astype(np.uint8))
    # A plain checkerboard (black squares are quadrilaterals with a black "border").
    images.append((np.kron((np.indices((12, 16)).sum(axis=0) % 2) * 200 + 30, np.ones((20, 20)))).astype(np.uint8))
    for dictionary in ("DICT_4X4_50", "DICT_4X4_1000", "DICT_6X6_250", "DICT_ARUCO_ORIGINAL"):
        for img in images:
            ids, corners = camgeom.detect_markers(img, dictionary)
            assert len(ids) == 0, (dictionary, ids)
            assert corners.shape == (0, 4, 2)


def test_no_markers_in_photographs_without_them():
    from conftest import shared
    from PIL import Image

    files = [shared("graf", f"img{k}.png") for k in range(1, 7)]
    files += [shared("opencv_chessboards", f"right0{k}.jpg") for k in (1, 2)]
    # The largest 4 x 4 family (DICT_4X4_50..250 are its first codes, corrected as little), and
    # the families correcting the most bits. A letter of img5 has a convex hull that is a
    # quadrilateral whose cells read as DICT_4X4_1000 marker 378: its outline is not one.
    dictionaries = ("DICT_4X4_1000", "DICT_APRILTAG_16h5", "DICT_5X5_50", "DICT_6X6_50", "DICT_7X7_50", "DICT_ARUCO_ORIGINAL")
    for f in files:
        img = np.asarray(Image.open(f).convert("L"))
        for dictionary in dictionaries:
            ids, _ = camgeom.detect_markers(img, dictionary)
            assert len(ids) == 0, (f.name, dictionary, ids)


def test_dictionaries_are_opencvs_bit_for_bit():
    names = camgeom.aruco_dictionaries()
    assert {"DICT_4X4_50", "DICT_5X5_1000", "DICT_6X6_250", "DICT_7X7_1000", "DICT_ARUCO_ORIGINAL"} <= set(names)
    for name in ("DICT_5X5_100", "DICT_7X7_250", "DICT_ARUCO_ORIGINAL"):
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        n = d.markerSize + 2
        for marker_id in (0, 3, d.bytesList.shape[0] - 1):
            # A printed marker: 12 pixels a cell on a white page, turned a quarter.
            img = np.full((n * 12 + 80, n * 12 + 80), 255, np.uint8)
            img[40:-40, 40:-40] = cv2.aruco.generateImageMarker(d, marker_id, n * 12)
            ids, corners = camgeom.detect_markers(np.rot90(img).copy(), name)
            assert list(ids) == [marker_id]
            # The marker's top-left corner, turned a quarter anticlockwise, is at the bottom-left.
            assert abs(corners[0, 0, 0] - 39.5) < 0.5 and abs(corners[0, 0, 1] - (img.shape[0] - 40.5)) < 0.5, corners[0]


def test_board_points_are_opencvs_chessboard_corners():
    b = cs.board((6, 4), 0.75)
    pts = board_points((6, 4), 25.0, "charuco")
    np.testing.assert_allclose(pts, 25.0 * np.asarray(b.getChessboardCorners()), atol=1e-9)


def test_bad_arguments_are_named():
    img = np.zeros((64, 64), np.uint8)
    with pytest.raises(camgeom.InvalidArgumentError, match="dictionary"):
        camgeom.detect_markers(img, "DICT_3X3_1")
    with pytest.raises(camgeom.InvalidArgumentError, match="dictionary"):
        camgeom.detect_charuco(img, (11, 10), 0.7, "DICT_4X4_50")  # 55 markers, the dictionary has 50
    with pytest.raises(camgeom.InvalidArgumentError, match="marker_ratio"):
        camgeom.detect_charuco(img, (5, 5), 1.2)
    with pytest.raises(camgeom.InvalidArgumentError, match="squares"):
        camgeom.detect_charuco(img, (1, 5), 0.5)
    with pytest.raises(camgeom.InvalidArgumentError, match="image"):
        camgeom.detect_markers(np.zeros((64, 64)))
    with pytest.raises(camgeom.InvalidArgumentError, match="marker_ratio"):
        find_board(img, (5, 5), "charuco")
    with pytest.raises(camgeom.InvalidArgumentError, match="marker"):
        detect_boards([], (5, 5), 30.0, pattern="charuco", marker=40.0)


@pytest.fixture(scope="module")
def camera_views(tmp_path_factory):
    """Partial views of a 9 x 7 board (25 mm squares, 18 mm markers) through a known camera, as
    image files: (K, paths, true corners by id per view)."""
    return _camera_views(tmp_path_factory.mktemp("charuco_views"))


def _camera_views(tmp_path, n=8, squares=(9, 7), legacy=False):
    K = np.array([[520.0, 0, 322.0], [0, 515.0, 236.0], [0, 0, 1]])
    b = cs.board(squares, 0.72)
    b.setLegacyPattern(legacy)
    paths, truth = [], []
    for v in range(n):
        a = 0.35 * np.array([np.sin(v), np.cos(1.3 * v), 0.2 * v - 0.7])
        R, _ = cv2.Rodrigues(a)
        # Board origin (mm) and distance chosen so that part of the board leaves the view.
        t = np.array([-120.0 + 35 * (v % 3), -90.0 + 30 * (v % 2), 330.0 + 15 * v])
        # Board-image pixel -> board mm -> camera -> pixel, as one homography.
        px_to_mm = np.array([[25.0 / cs.PX, 0, -25.0 / cs.PX * (cs.MARGIN - 0.5)], [0, 25.0 / cs.PX, -25.0 / cs.PX * (cs.MARGIN - 0.5)], [0, 0, 1]])
        H = K @ np.column_stack([R[:, 0], R[:, 1], t]) @ px_to_mm
        view, corners, _ = cs.render(b, size=SIZE, H=H / H[2, 2], blur=0.5, noise=1.0, seed=v)
        p = tmp_path / f"view{v:02d}.png"
        cv2.imwrite(str(p), view)
        paths.append(p)
        truth.append(corners)
    return K, paths, truth


def test_calibration_from_partial_charuco_views(camera_views):
    K, paths, truth = camera_views
    views = detect_boards(paths, (9, 7), 25.0, pattern="charuco", marker=18.0)
    assert len(views.names) >= 6, views.failures
    counts = [len(i) for i in views.ids]
    assert min(counts) < 48, counts  # some views are partial (the board has 48 corners)
    for name, ids, img in zip(views.names, views.ids, views.image_points):
        k = int(name[4:6])
        assert np.max(np.linalg.norm(img - truth[k][ids], axis=1)) < 0.3
    cal = camgeom.calibrate_planar(views.object_points, views.image_points, SIZE, model="PINHOLE")
    p = cal.camera.parameters()
    # Corners good to ~0.05 px over views spanning the image: the focal lengths to a few tenths
    # of a percent, the principal point to a pixel or two.
    assert abs(p["fx"] - 520) < 3 and abs(p["fy"] - 515) < 3, p
    assert abs(p["cx"] - 322) < 2.5 and abs(p["cy"] - 236) < 2.5, p
    assert cal.rms < 0.15


def test_cli_calibrate_with_charuco(camera_views, tmp_path):
    from camgeom.cli import main

    _, paths, _ = camera_views
    out = tmp_path / "out"
    argv = ["calibrate", "--images", str(paths[0].parent / "view*.png"), "--pattern", "charuco", "--board", "9x7", "--square", "25", "--marker", "18"]
    assert main([*argv, "--model", "PINHOLE", "-o", str(out), "-q"]) == 0
    rows = (out / "corners.csv").read_text().splitlines()
    assert rows[0].startswith("image,index")
    assert len(rows) > 6 * 20
    assert "view00.png" in rows[1]
    assert "view00.png" in (out / "report.md").read_text()


def test_cli_reads_boards_printed_by_opencv_before_4_6(tmp_path):
    from camgeom.cli import main

    # An even number of rows: the legacy layout differs (top-left square white).
    _, paths, truth = _camera_views(tmp_path, n=3, squares=(8, 6), legacy=True)
    argv = ["calibrate", "--images", str(tmp_path / "view*.png"), "--pattern", "charuco", "--board", "8x6", "--square", "25", "--marker", "18"]
    out = tmp_path / "out"
    assert main([*argv, "--legacy-charuco", "--model", "PINHOLE", "-o", str(out), "-q"]) == 0
    rows = (out / "corners.csv").read_text().splitlines()[1:]
    assert len(rows) > 3 * 15, len(rows)
    views = detect_boards(paths, (8, 6), 25.0, pattern="charuco", marker=18.0, legacy=True)
    for name, ids, img in zip(views.names, views.ids, views.image_points):
        assert np.max(np.linalg.norm(img - truth[int(name[4:6])][ids], axis=1)) < 0.3
    # Read with today's layout, the markers sit in the wrong squares: no view is used.
    assert len(detect_boards(paths, (8, 6), 25.0, pattern="charuco", marker=18.0).names) == 0


def test_legacy_layout_as_opencv_reads_it():
    b = cs.board((6, 4), 0.7)
    b.setLegacyPattern(True)
    view, corners, _ = cs.render(b, H=cs.homography(SIZE, (6, 4), angle=0.3))
    cids, cc, mids, _ = camgeom.detect_charuco(view, (6, 4), 0.7, legacy=True)
    cv_cids, _ = _cv_charuco(b, view)
    assert sorted(cids) == sorted(cv_cids) == list(range(15))
    assert list(mids) == list(range(12))
    # Sharp anti-aliased X-junctions (as the views above).
    assert np.max(np.linalg.norm(cc - corners[cids], axis=1)) < 0.3
    points, reason = find_board(view, (6, 4), "charuco", marker_ratio=0.7, legacy=True)
    assert reason is None and np.isfinite(points).all()


FISHEYE = {
    "centred": ((0.3, -0.4, 0.2), (-1.5, -1.0)),
    "turned, tilted": ((-0.5, 0.2, -0.6), (1.0, 0.5)),
    "near the image corner": ((0.0, 0.0, 0.4), (3.5, 2.0)),
}


@pytest.mark.parametrize("name", FISHEYE)
def test_charuco_through_a_fisheye_lens(name):
    b = cs.board()
    cam = camgeom.Camera("OPENCV_FISHEYE", [230.0, 230.0, 322.0, 238.0, 0.01, -0.01, 0.005, -0.002])
    rvec, shift = FISHEYE[name]
    R, _ = cv2.Rodrigues(np.array(rvec))
    # The board's centre (3.5, 2.5) squares at 5 squares from the camera, shifted sideways.
    T = -R @ np.array([3.5, 2.5, 0.0]) + np.array([shift[0], shift[1], 5.0])
    view, corners = cs.render_through(b, cam, R, T)
    cids, cc, _, _ = camgeom.detect_charuco(view, (7, 5), 0.7)
    cv_cids, cv_cc = _cv_charuco(b, view)
    assert len(cv_cids) == 24
    assert set(cids) >= set(cv_cids)
    e = np.linalg.norm(cc - corners[cids], axis=1)
    cv_e = np.linalg.norm(cv_cc - corners[cv_cids], axis=1)
    # Sharp X-junctions, 11-25 px squares: a few hundredths of a pixel (a wrong id is a square off).
    assert np.max(e) < 0.3, np.max(e)
    assert np.median(e) <= np.median(cv_e) + 0.02, (np.median(e), np.median(cv_e))
