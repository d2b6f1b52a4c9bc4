"""Issue 5 end to end: calibrate from the 20 photographs of Bouguet's example, as a user would."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

import camgeom
from camgeom.boards import board_points, detect_boards
from camgeom.cli import main as cli_main
from conftest import shared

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
    code = cli_main(["calibrate", "--images", str(folder / "Image1.tif"), str(folder / "Image1?.tif"),
                     "--board", "12x13", "--square", "30", "-o", str(tmp_path), "-q"])
    assert code == 0
    out = capsys.readouterr().out
    assert "board found in 11 of 11 images" in out
    for name in ("report.md", "camera.json", "camera.yaml", "residuals.png", "poses.png"):
        assert (tmp_path / name).exists()
