"""Issue 5 end to end: calibrate from the 20 photographs of Bouguet's example, as a user would."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom.boards import board_points, detect_boards
from camgeom.cli import main as cli_main
from conftest import shared
from PIL import Image

PATTERN = (12, 13)  # inner corners (12 x 13 = 156; the board has 13 x 14 squares of 30 mm)
FC = np.array([657.46290, 657.94673])  # Bouguet's published result for Image1..20
CC = np.array([303.13665, 242.56935])


def bouguet_images() -> list:
    folder = shared("bouguet_calib_example")
    return [folder / f"Image{i}.tif" for i in range(1, 21)]


@pytest.fixture(scope="module")
def views():
    return detect_boards(bouguet_images(), PATTERN, 30.0)


def test_board_found_in_at_least_18_of_20(views):
    assert len(views.names) >= 18, views.failures
    assert views.image_size == (640, 480)


def test_calibration_from_images_matches_the_published_result(views):
    cal = camgeom.calibrate_planar(views.object_points, views.image_points, views.image_size)
    K = cal.K
    # The bounds: our corners are refined independently of the toolbox's (a median
    # 0.16 px apart), so fc and cc move by a fraction of their 3-sigma published uncertainty
    # (0.32-0.34 px and 0.59-0.65 px).
    assert np.all(np.abs([K[0, 0] - FC[0], K[1, 1] - FC[1]]) < 1.0)
    assert np.all(np.abs([K[0, 2] - CC[0], K[1, 2] - CC[1]]) < 1.5)
    # "RMS error" as Bouguet reports it: the standard deviation of the residuals per axis
    # (his own corners give [0.117, 0.115]); our corners must be no worse than 0.15 px.
    assert np.all(cal.pixel_error_std <= 0.15), cal.pixel_error_std


def test_bad_images_get_a_reason_and_the_others_go_on(tmp_path):
    good = bouguet_images()[:3]
    blank = tmp_path / "blank.png"
    Image.fromarray(np.full((480, 640), 128, np.uint8)).save(blank)
    corrupt = tmp_path / "corrupt.tif"
    corrupt.write_bytes(b"II*\x00 this is not a TIFF")
    small = tmp_path / "other_size.png"
    Image.open(good[0]).resize((320, 240)).save(small)
    paths = [good[0], blank, corrupt, good[1], small, good[2]]
    views = detect_boards(paths, PATTERN, 30.0)
    assert views.names == [p.name for p in good]
    assert set(views.failures) == {"blank.png", "corrupt.tif", "other_size.png"}
    assert "cannot read" in views.failures["corrupt.tif"]
    assert "other views are 640x480" in views.failures["other_size.png"]
    assert views.failures["blank.png"]  # the detector's own reason, e.g. no candidate corners
    wrong = detect_boards(good[:1], (9, 6), 30.0)
    assert not wrong.names and "Image1.tif" in wrong.failures


def test_board_points_are_row_major_in_square_units():
    pts = board_points((3, 2), 30.0)
    np.testing.assert_array_equal(pts[:, :2], [[0, 0], [30, 0], [60, 0], [0, 30], [30, 30], [60, 30]])
    assert np.all(pts[:, 2] == 0)


def test_cli_calibrates_from_a_glob_and_writes_the_report(tmp_path, capsys):
    folder = shared("bouguet_calib_example")
    code = cli_main(
        ["calibrate", "--images", str(folder / "Image1.tif"), str(folder / "Image1?.tif"), "--board", "12x13", "--square", "30", "-o", str(tmp_path), "-q"]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "board found in 11 of 11 images" in out
    for name in ("report.md", "camera.json", "camera.yaml", "residuals.png", "poses.png"):
        assert (tmp_path / name).exists()


def test_views_keep_the_file_order_whatever_the_threads(tmp_path):
    paths = bouguet_images()[:6]
    one = detect_boards(paths, PATTERN, 30.0, threads=1)
    many = detect_boards(paths, PATTERN, 30.0, threads=3)
    assert one.names == many.names == [p.name for p in paths]
    for a, b in zip(one.image_points, many.image_points):
        np.testing.assert_array_equal(a, b)
    seen = []
    detect_boards(paths, PATTERN, 30.0, threads=4, progress=lambda done, total, name, reason: seen.append((done, name)))
    assert seen == [(k + 1, p.name) for k, p in enumerate(paths)]
    with pytest.raises(camgeom.InvalidArgumentError, match="threads"):
        detect_boards(paths, PATTERN, 30.0, threads=0)


def test_images_are_read_by_camgeom_with_the_pixel_limit(tmp_path):
    # A colour PNG (converted to grey as Pillow's "L" does) and a 16-bit one (stretched).
    src = np.asarray(Image.open(bouguet_images()[0]).convert("L"))
    colour = tmp_path / "colour.png"
    Image.fromarray(np.dstack([src, src, src])).save(colour)
    deep = tmp_path / "deep.png"
    Image.fromarray((src.astype(np.uint16) * 16)).save(deep)
    views = detect_boards([colour, deep], PATTERN, 30.0)
    assert views.names == ["colour.png", "deep.png"], views.failures
    refused = detect_boards([colour], PATTERN, 30.0, max_pixels=1000)
    assert not refused.names and "cannot read" in refused.failures["colour.png"]
    assert "1000" in refused.failures["colour.png"]


def test_cli_writes_corners_overlays_and_names_views_in_the_report(tmp_path, capsys):
    folder = shared("bouguet_calib_example")
    blank = tmp_path / "in" / "blank.png"
    blank.parent.mkdir()
    Image.fromarray(np.full((480, 640), 128, np.uint8)).save(blank)
    out = tmp_path / "out"
    code = cli_main(
        ["calibrate", "--images", str(folder / "Image1?.tif"), str(blank), "--board", "12x13", "--square", "30", "-o", str(out), "-q", "--overlays"]
    )
    assert code == 0
    report = (out / "report.md").read_text()
    # Views are named by their files, and the image not used is listed with its reason.
    assert "| Image16.tif |" in report and "| 16 |" not in report
    assert "## Images not used (1)" in report and "| blank.png |" in report
    # The corners CSV is what --corners reads back: the same views and corners.
    from camgeom.cli.calibrate import read_corners_csv

    names, obj, img = read_corners_csv(out / "corners.csv")
    views = detect_boards(sorted(folder.glob("Image1?.tif")), PATTERN, 30.0)
    assert names == views.names
    np.testing.assert_allclose(np.concatenate(img), np.concatenate(views.image_points), atol=1e-6)
    np.testing.assert_array_equal(obj[0], board_points(PATTERN, 30.0))
    # One overlay per image: the corners drawn on the found ones, the reason on the other.
    pics = sorted(p.name for p in (out / "boards").glob("*.png"))
    assert pics == sorted([f"{n.removesuffix('.tif')}.png" for n in views.names] + ["blank.png"])
    drawn = np.asarray(Image.open(out / "boards" / "Image10.png"))
    assert drawn.shape == (480, 640, 3) and (drawn[..., 0] != drawn[..., 1]).any()
