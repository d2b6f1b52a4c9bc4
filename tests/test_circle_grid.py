"""Circle grids (symmetric 7 x 5, asymmetric 4 x 11) on rendered boards with known centres, against
cv2.findCirclesGrid: found at least as often, the same points in the same order, centres as
accurate, never a wrong grid; refusals for images without a grid and for other sizes.

The scenes (tests/board_scenes.py) are ray-cast through pinhole, barrel and fisheye lenses, tilted
up to 60 degrees, blurred, unevenly lit and noisy. Two truths per circle: the lens's projection of
its centre, and the centroid of its image (the projected outline's area centroid). A blob detector
measures the second: under perspective (and a lens) the image of a circle is not centred on the
image of its centre (the near half looks larger); the scenes' shifts are printed and bounded below.
"""

from __future__ import annotations

import numpy as np
import pytest
from board_scenes import CIRCLE_PATTERNS, LENSES, circle_board_points, circle_scene
from camgeom import InvalidArgumentError, find_circle_grid

cv2 = pytest.importorskip("cv2")

SEEDS = range(12)  # 4 scenes per lens and pattern


def _flags(asymmetric: bool) -> int:
    return cv2.CALIB_CB_ASYMMETRIC_GRID if asymmetric else cv2.CALIB_CB_SYMMETRIC_GRID


def grid_errors(found, truth: np.ndarray, cols: int, rows: int, asymmetric: bool) -> np.ndarray | None:
    """Per-point distance to the matching true point if ``found`` is the whole grid in an order
    that is a symmetry of the pattern (the board turned or turned over: every order a planar
    calibration can use), else None: a wrong grid. For the asymmetric grid with an odd number of
    rows the only such order is the board's own."""
    found = np.asarray(found, dtype=float).reshape(-1, 2)
    if found.shape != truth.shape:
        return None
    d = np.linalg.norm(found[:, None, :] - truth[None, :, :], axis=2)
    match = d.argmin(axis=1)
    e = d[np.arange(len(found)), match]
    spacing = np.sort(d, axis=1)[:, 1].min() if len(truth) > 1 else 1.0
    # A point a third of the nearest spacing away is not its circle's centre.
    if len(set(match.tolist())) != len(truth) or e.max() > spacing / 3:
        return None
    # The board points in the found order must be an isometry of the board points in order.
    obj = circle_board_points(asymmetric)[:, :2]
    src, dst = obj, obj[match]
    a, *_ = np.linalg.lstsq(np.column_stack([src, np.ones(len(src))]), dst, rcond=None)
    if np.abs(np.column_stack([src, np.ones(len(src))]) @ a - dst).max() > 1e-6:
        return None
    if asymmetric and rows % 2 == 1 and np.any(match != np.arange(len(truth))):
        return None
    return e


@pytest.fixture(scope="module")
def outcomes():
    rows = []
    for asym in (False, True):
        cols, nrows = CIRCLE_PATTERNS[asym]
        for seed in SEEDS:
            s = circle_scene(seed, asym)
            r = find_circle_grid(s.image, (cols, nrows), asymmetric=asym)
            ours = grid_errors(r.centres, s.centroids, cols, nrows, asym) if r.found else None
            ok, theirs = cv2.findCirclesGrid(s.image, (cols, nrows), flags=_flags(asym))
            cv = grid_errors(theirs, s.centroids, cols, nrows, asym) if ok else None
            rows.append(dict(asym=asym, seed=seed, scene=s, r=r, ours=ours, cv_points=theirs if ok else None, cv=cv))
    return rows


def test_scenes_cover_the_lenses_and_degradations(outcomes):
    lenses = {o["scene"].lens for o in outcomes}
    assert lenses == set(LENSES)
    assert max(o["scene"].blur for o in outcomes) > 2.0 and max(o["scene"].noise for o in outcomes) > 6.0


def test_never_a_wrong_grid(outcomes):
    wrong = [(o["asym"], o["seed"]) for o in outcomes if o["r"].found and o["ours"] is None]
    assert not wrong, wrong


@pytest.mark.parametrize("asym", [False, True])
def test_found_at_least_as_often_as_findCirclesGrid(outcomes, asym):
    rows = [o for o in outcomes if o["asym"] == asym]
    ours = sum(o["ours"] is not None for o in rows)
    theirs = sum(o["cv"] is not None for o in rows)
    missed = [(o["seed"], o["scene"].lens, o["r"].reason) for o in rows if o["ours"] is None]
    print(f"asymmetric={asym}: found camgeom {ours}/{len(rows)}, cv2.findCirclesGrid {theirs}/{len(rows)}; camgeom missed {missed}")
    # Measured: symmetric 12 vs 11, asymmetric 12 vs 10 (seeds 0-59, not in the test: 59 vs 56,
    # 57 vs 43, no wrong grid).
    assert ours >= theirs, missed


def test_same_points_in_the_same_order_as_findCirclesGrid(outcomes):
    both = [o for o in outcomes if o["ours"] is not None and o["cv_points"] is not None]
    assert len(both) >= 12
    same = 0
    for o in both:
        d = np.linalg.norm(o["r"].centres - o["cv_points"].reshape(-1, 2), axis=1)
        # Two estimates of the same centroids: within a quarter pixel of each other (each is within
        # 0.15 px of the truth below); a point of another circle is a spacing away.
        same += bool(d.max() < 0.25)
    print(f"point for point the same as OpenCV on {same} of {len(both)} grids both found")
    assert same == len(both)


def test_centres_as_accurate_as_findCirclesGrid(outcomes):
    ours = np.concatenate([o["ours"] for o in outcomes if o["ours"] is not None])
    both = [o for o in outcomes if o["ours"] is not None and o["cv"] is not None]
    ours_both = np.concatenate([o["ours"] for o in both])
    theirs_both = np.concatenate([o["cv"] for o in both])
    shift = np.concatenate([np.linalg.norm(o["scene"].centres - o["scene"].centroids, axis=1) for o in outcomes])
    print(
        f"centre error to the image centroid: camgeom median {np.median(ours):.3f} px, max {ours.max():.3f}; "
        f"on the {len(both)} grids both found {np.median(ours_both):.3f} vs OpenCV {np.median(theirs_both):.3f} px; "
        f"perspective shift centroid - projected centre: median {np.median(shift):.3f}, max {shift.max():.3f} px"
    )
    # Centroids of soft-thresholded, symmetric blurs are exact for ellipses; what is left is the
    # noise on the edge band (up to 8 grey levels on a contrast near 200) and the scenes' edge
    # antialiasing: 0.114 px at most measured over these scenes. OpenCV's median is within 10%.
    assert ours.max() < 0.15
    assert np.median(ours_both) <= 1.1 * np.median(theirs_both) + 0.005
    # Against the projected centres the error is that plus the perspective shift (no detector
    # working on the image alone removes it; a calibration can, knowing the pose).
    for o in outcomes:
        if o["ours"] is not None:
            s = o["scene"]
            d = np.linalg.norm(s.centres - s.centroids, axis=1)
            assert np.all(o["ours"] <= 0.15), o["seed"]
            assert d.max() < 1.0  # the scenes' shifts stay below a pixel


def test_wrong_sizes_are_refused_naming_the_size_found(outcomes):
    named = total = 0
    for o in outcomes:
        if o["ours"] is None or o["seed"] % 3:
            continue
        asym, img = o["asym"], o["scene"].image
        cols, rows = CIRCLE_PATTERNS[asym]
        for size in [(cols - 1, rows), (cols, rows - 1), (cols + 1, rows), (cols, rows + 1)]:
            r = find_circle_grid(img, size, asymmetric=asym)
            assert not r.found, (o["seed"], size)
            total += 1
            named += f"found a whole grid of {cols} x {rows} circles" in r.reason
    print(f"size named in {named} of {total} refusals")
    assert total >= 8 and named == total


def test_no_grid_in_images_without_one(outcomes):
    from board_scenes import scene

    rng = np.random.default_rng(3)
    noise = rng.integers(0, 256, (240, 320), dtype=np.uint8)
    blank = np.full((240, 320), 200, np.uint8)
    # Random blobs: a grid of them does not form by chance.
    blobs = np.full((480, 640), 220, np.uint8)
    yy, xx = np.mgrid[0:480, 0:640]
    for x, y, r in zip(rng.uniform(20, 620, 60), rng.uniform(20, 460, 60), rng.uniform(4, 12, 60)):
        blobs[(xx - x) ** 2 + (yy - y) ** 2 < r * r] = 40
    checker = scene(0).image
    for img in (noise, blank, blobs, checker):
        for asym in (False, True):
            r = find_circle_grid(img, CIRCLE_PATTERNS[asym], asymmetric=asym)
            assert not r.found, r
            assert r.reason


def test_clutter_around_the_board_changes_nothing(outcomes):
    o = next(o for o in outcomes if o["ours"] is not None and o["asym"] and o["scene"].lens == "pinhole")
    s = o["scene"]
    img = s.image.copy()
    rng = np.random.default_rng(5)
    yy, xx = np.mgrid[0 : img.shape[0], 0 : img.shape[1]]
    lo, hi = s.centres.min(axis=0) - 40, s.centres.max(axis=0) + 40
    added = 0
    for x, y, r in zip(rng.uniform(10, 630, 200), rng.uniform(10, 470, 200), rng.uniform(3, 9, 200)):
        if lo[0] < x < hi[0] and lo[1] < y < hi[1]:
            continue  # clutter off the board
        img[(xx - x) ** 2 + (yy - y) ** 2 < r * r] = 30
        added += 1
    assert added > 20
    r = find_circle_grid(img, CIRCLE_PATTERNS[True], asymmetric=True)
    assert r.found, r.reason
    # The same circles; a clutter blob near an outer circle narrows its background ring (the
    # ring stays within half the way to the nearest blob), moving it by thousandths of a pixel.
    np.testing.assert_allclose(r.centres, o["r"].centres, atol=0.01)


def test_light_circles_on_a_dark_board(outcomes):
    o = next(o for o in outcomes if o["ours"] is not None and not o["asym"])
    inv = 255 - o["scene"].image
    assert not find_circle_grid(inv, CIRCLE_PATTERNS[False]).found
    r = find_circle_grid(inv, CIRCLE_PATTERNS[False], blob_color="light")
    assert r.found, r.reason
    # The same edges seen with the opposite sign: the same centres to a few hundredths.
    np.testing.assert_allclose(r.centres, o["r"].centres, atol=0.03)


def test_bad_arguments():
    img = np.zeros((40, 40), np.uint8)
    with pytest.raises(InvalidArgumentError, match="pattern_size"):
        find_circle_grid(img, (1, 5))
    with pytest.raises(InvalidArgumentError, match="image"):
        find_circle_grid(img.astype(float), (4, 5))
    with pytest.raises(InvalidArgumentError, match="blob_color"):
        find_circle_grid(img, (4, 5), blob_color="red")
    with pytest.raises(InvalidArgumentError, match="min_inertia"):
        find_circle_grid(img, (4, 5), min_inertia=2.0)
    with pytest.raises(InvalidArgumentError, match="max_area"):
        find_circle_grid(img, (4, 5), min_area=50, max_area=10)


@pytest.mark.parametrize("pattern", ["circles", "acircles"])
def test_cli_calibrates_from_circle_grid_images(tmp_path, capsys, pattern):
    import json

    import camgeom
    from camgeom.boards import board_points, detect_boards
    from camgeom.cli import main as cli_main
    from PIL import Image

    asym = pattern == "acircles"
    cam = camgeom.PinholeCamera(camgeom.Intrinsics(600.0, 600.0, 322.0, 236.0), distortion=[-0.2, 0.05, 0.0, 0.0, 0.0])
    folder = tmp_path / "in"
    folder.mkdir()
    truths = {}
    for seed in range(6):
        s = circle_scene(100 + seed, asym, camera=cam)
        Image.fromarray(s.image).save(folder / f"view{seed}.png")
        truths[f"view{seed}.png"] = s.centroids
    Image.fromarray(np.full((480, 640), 128, np.uint8)).save(folder / "blank.png")
    cols, rows = CIRCLE_PATTERNS[asym]
    views = detect_boards(sorted(folder.glob("*.png")), (cols, rows), 30.0, pattern=pattern)
    assert "blank.png" in views.failures
    assert len(views.names) >= 5, views.failures
    np.testing.assert_array_equal(views.object_points[0], board_points((cols, rows), 30.0, pattern))
    out = tmp_path / "out"
    code = cli_main(
        ["calibrate", "--images", str(folder / "*.png"), "--pattern", pattern, "--board", f"{cols}x{rows}", "--square", "30"]
        + ["-o", str(out), "-q", "--overlays"]
    )
    assert code == 0
    assert (out / "corners.csv").exists() and (out / "boards" / "view0.png").exists()
    params = json.loads((out / "camera.json").read_text())
    text = json.dumps(params)
    assert "fx" in text
    printed = capsys.readouterr().out
    fx = float(printed.split("fx ")[1].split()[0])
    # Six views of a 35 or 44 circle board, centres within 0.15 px of the image centroids, which
    # are up to a few tenths of a pixel off the projected centres (the perspective shift the
    # calibration does not model): the focal length within 1%.
    assert abs(fx - 600.0) < 6.0, printed


def test_board_points_of_circle_grids_are_opencvs_object_points():
    from camgeom.boards import board_points

    p = board_points((4, 11), 2.0, "acircles")
    # OpenCV's sample: Point3f((2 j + i % 2) * size, i * size, 0) for i in rows, j in cols.
    expected = [((2 * j + i % 2) * 2.0, i * 2.0, 0.0) for i in range(11) for j in range(4)]
    np.testing.assert_array_equal(p, expected)
    np.testing.assert_array_equal(board_points((3, 2), 1.0, "circles")[:, :2], [[0, 0], [1, 0], [2, 0], [0, 1], [1, 1], [2, 1]])
    with pytest.raises(InvalidArgumentError, match="pattern"):
        board_points((3, 2), 1.0, "hexagons")
