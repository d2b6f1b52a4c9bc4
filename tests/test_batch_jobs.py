"""Undistortion and board detection over a collection, as Dask graphs and through
``camgeom batch undistort`` / ``camgeom batch boards``: each file's output is what the one-image
functions give, and a file that fails (unreadable, no board) is reported while the others are
done."""

from __future__ import annotations

from pathlib import Path

import camgeom
import numpy as np
import pytest
from camgeom.boards import detect_boards
from camgeom.camera_io import CameraFile, write_camera
from camgeom.cli import main
from camgeom.imageio import read_image, write_image
from conftest import shared

pytest.importorskip("distributed")

from camgeom.batch import detect_collection  # noqa: E402

PATTERN = (12, 13)  # inner corners of Bouguet's board (30 mm squares)


@pytest.fixture
def frames(tmp_path, rng):
    """Four 64 x 48 frames and a broken file among them."""
    paths = []
    for i in range(4):
        p = tmp_path / f"frame{i}.png"
        write_image(p, rng.integers(0, 256, (48, 64, 3), dtype=np.uint8))
        paths.append(str(p))
    bad = tmp_path / "broken.png"
    bad.write_text("not an image")
    paths.insert(2, str(bad))
    return paths


def test_batch_undistort_writes_what_undistort_image_gives_and_reports_the_broken_file(frames, tmp_path):
    cam = camgeom.PinholeCamera(camgeom.Intrinsics(60.0, 60.0, 31.5, 23.5), distortion=np.array([-0.2, 0.05, 0.0, 0.0, 0.0]))
    camera = tmp_path / "camera.json"
    write_camera(camera, CameraFile(cam, (64, 48)))
    out, report = tmp_path / "out", tmp_path / "report.md"
    assert main(["batch", "undistort", *frames, "--camera", str(camera), "-o", str(out), "--keep", "valid", "--report", str(report), "--quiet"]) == 0
    view = camgeom.undistortion_view(cam, (64, 48), keep="valid")
    for p in frames:
        if "broken" in p:
            assert not (out / Path(p).name).exists()
            continue
        want, _, _ = camgeom.undistort_image(read_image(p), cam, new_intrinsics=view)
        np.testing.assert_array_equal(read_image(out / Path(p).name), want)
    text = report.read_text()
    assert "4 of 5 files done" in text and "broken.png | failed: " in text


def test_batch_undistort_refuses_an_image_of_another_size_than_the_camera(frames, tmp_path):
    cam = camgeom.PinholeCamera(camgeom.Intrinsics(60.0, 60.0, 39.5, 29.5))
    camera = tmp_path / "camera.json"
    write_camera(camera, CameraFile(cam, (80, 60)))
    report = tmp_path / "report.md"
    assert main(["batch", "undistort", frames[0], "--camera", str(camera), "-o", str(tmp_path / "out"), "--report", str(report), "--quiet"]) == 0
    assert "the camera was calibrated for 80 x 60 px" in report.read_text()


@pytest.fixture(scope="module")
def board_files(tmp_path_factory):
    """Three of Bouguet's photographs, a picture with no board and a broken file."""
    folder = tmp_path_factory.mktemp("boards")
    paths = [str(shared("bouguet_calib_example", f"Image{i}.tif")) for i in (1, 2, 3)]
    blank = folder / "blank.png"
    write_image(blank, np.full((480, 640), 128, np.uint8))
    broken = folder / "broken.png"
    broken.write_text("not an image")
    return [paths[0], str(blank), paths[1], str(broken), paths[2]]


def test_detect_collection_finds_what_detect_boards_finds_and_reports_the_rest(board_files):
    seen = []
    views, rep = detect_collection(board_files, PATTERN, 30.0, progress=lambda d, t: seen.append((d, t)))
    want = detect_boards(board_files, PATTERN, 30.0)
    assert views.names == want.names == ["Image1.tif", "Image2.tif", "Image3.tif"]
    assert views.image_size == want.image_size == (640, 480)
    for a, b in zip(views.image_points, want.image_points):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(views.object_points, want.object_points):
        np.testing.assert_array_equal(a, b)
    assert set(views.failures) == {"blank.png", "broken.png"}
    assert [Path(p).name for p in rep.failures] == ["blank.png", "broken.png"]
    assert "cannot read the image" in rep.failures[board_files[3]]
    assert seen[-1] == (5, 5)


def test_detect_collection_reports_an_image_of_another_size(board_files, tmp_path):
    # the same photograph with a border: the board is found, the size differs from the first view
    wider = tmp_path / "wider.png"
    write_image(wider, np.pad(read_image(board_files[0]), ((20, 20), (20, 20)) + ((0, 0),) * (read_image(board_files[0]).ndim - 2), mode="edge"))
    views, rep = detect_collection([board_files[0], str(wider)], PATTERN, 30.0)
    assert views.names == ["Image1.tif"]
    assert rep.failures == {str(wider): "image is 680x520, the other views are 640x480"}
    assert views.failures == {"wider.png": "image is 680x520, the other views are 640x480"}


def test_batch_boards_cli_writes_the_corners_calibrate_reads(board_files, tmp_path):
    csv, report = tmp_path / "corners.csv", tmp_path / "report.md"
    assert main(["batch", "boards", *board_files, "--board", "12x13", "--square", "30", "-o", str(csv), "--report", str(report), "--quiet"]) == 0
    rows = csv.read_text().splitlines()
    assert rows[0] == "image,index,x_px,y_px,X_mm,Y_mm,Z_mm"
    assert len(rows) == 1 + 3 * 12 * 13
    assert {r.split(",")[0] for r in rows[1:]} == {"Image1.tif", "Image2.tif", "Image3.tif"}
    assert "3 of 5 files done" in report.read_text()
    cal = tmp_path / "cal"
    assert main(["calibrate", "--corners", str(csv), "--image-size", "640x480", "-o", str(cal), "--quiet"]) == 0
