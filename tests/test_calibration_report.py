"""The calibration report (pictures, camera files) and the ``camgeom calibrate`` command."""

from __future__ import annotations

import json

import camgeom
import cv2
import numpy as np
import pytest
from camgeom.calib_report import write_report
from camgeom.cli import main
from camgeom.cli.calibrate import read_corners_csv
from conftest import shared
from PIL import Image

CSV = ("bouguet_calib_example", "reference", "corners_Calib_Results_images1-20.csv")


@pytest.fixture(scope="module")
def bouguet():
    names, obj, img = read_corners_csv(shared(*CSV))
    return names, obj, img, camgeom.calibrate_planar(obj, img, (640, 480))


def test_csv_reader_groups_views_in_file_order(bouguet):
    names, obj, img, _ = bouguet
    assert names == [str(i) for i in range(1, 21)]
    assert all(o.shape == (156, 3) for o in obj) and all(i.shape == (156, 2) for i in img)
    d = np.loadtxt(shared(*CSV), delimiter=",", skiprows=1)
    np.testing.assert_array_equal(img[4], d[d[:, 0] == 5][:, 2:4])


def test_report_files(bouguet, tmp_path):
    _, obj, img, cal = bouguet
    files = write_report(cal, obj, img, tmp_path / "out")
    for key in ("residuals", "per_view_rms", "coverage", "distortion", "poses"):
        with Image.open(files[key]) as im:
            assert im.format == "PNG" and im.width >= 400
            # Something was drawn: far more than one colour.
            assert len(im.getcolors(maxcolors=1 << 16) or range(1 << 16)) > 10
    text = files["report"].read_text()
    assert "| fx | 657.463 |" in text and "| k3 | 0 | 0 | fixed |" in text
    assert all(files[k].name in text for k in ("residuals", "poses"))


def test_opencv_yaml_reads_back_in_opencv(bouguet, tmp_path):
    _, obj, img, cal = bouguet
    files = write_report(cal, obj, img, tmp_path)
    fs = cv2.FileStorage(str(files["camera_yaml"]), cv2.FILE_STORAGE_READ)
    try:
        # repr() of a float64 round-trips exactly.
        np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), cal.K)
        np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().ravel(), cal.dist)
        assert int(fs.getNode("image_width").real()) == 640 and int(fs.getNode("image_height").real()) == 480
    finally:
        fs.release()
    cam = json.loads(files["camera_json"].read_text())
    assert cam["format"] == "camgeom-camera" and cam["image_size"] == [640, 480]
    assert cam["model"] == "OPENCV5" and cam["params"][0] == cal.K[0, 0] and cam["params"][4] == cal.dist[0]
    assert cam["calibration"]["std"]["fx"] == cal.std["fx"]
    # Both files are camera files camgeom reads back: the same camera, to the last bit.
    from camgeom.camera_io import read_camera

    back = read_camera(files["camera_json"])
    assert back.camera == cal.camera and back.image_size == (640, 480)
    back = read_camera(files["camera_yaml"])
    # OpenCV's 5-vector is read as the OPENCV5 model the calibration used
    assert back.camera == cal.camera and back.image_size == (640, 480)
    np.testing.assert_array_equal(back.camera.K, cal.K)


def test_cli_calibrates_from_corners(tmp_path, capsys):
    out = tmp_path / "cal"
    rc = main(["calibrate", "--corners", str(shared(*CSV)), "--image-size", "640x480", "-o", str(out)])
    assert rc == 0
    captured = capsys.readouterr()
    assert "fx 657.46290" in captured.out and "rms 0.16395" in captured.out
    assert "calibrating iteration" in captured.err  # the progress line
    assert (out / "camera.yaml").exists() and (out / "report.md").exists()


def test_cli_options_and_errors(tmp_path, capsys):
    out = tmp_path / "cal"
    assert main(["calibrate", "--corners", str(shared(*CSV)), "--image-size", "640x480", "-o", str(out), "-q", "--fix-aspect-ratio", "--fix-tangential"]) == 0
    cam = json.loads((out / "camera.json").read_text())
    # OPENCV5's parameters: fx, fy, cx, cy, k1, k2, p1, p2, k3
    assert cam["params"][0] == cam["params"][1] and cam["params"][6] == cam["params"][7] == 0.0
    assert "calibrating" not in capsys.readouterr().err
    # Missing image size, a CSV with wrong columns, a glob that matches nothing: clear errors, rc 2.
    assert main(["calibrate", "--corners", str(shared(*CSV)), "-o", str(out)]) == 2
    assert "--image-size" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["calibrate", "--corners", str(bad), "--image-size", "640x480", "-o", str(out)]) == 2
    assert "lacks the columns" in capsys.readouterr().err
    assert main(["calibrate", "--images", str(tmp_path / "*.tif"), "--board", "12x13", "--square", "30", "-o", str(out)]) == 2
    assert "no file matches" in capsys.readouterr().err
    assert main(["calibrate", "--images", str(tmp_path / "*.tif"), "-o", str(out)]) == 2
    assert "--board" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["calibrate", "--corners", "x.csv", "--image-size", "640", "-o", str(out)])


def test_cli_calibrates_any_model_and_rejects_unknown_ones(tmp_path, capsys):
    out = tmp_path / "fish"
    assert main(["calibrate", "--corners", str(shared(*CSV)), "--image-size", "640x480", "-o", str(out), "-q", "--model", "OPENCV_FISHEYE"]) == 0
    cam = json.loads((out / "camera.json").read_text())
    assert cam["model"] == "OPENCV_FISHEYE" and len(cam["params"]) == 8
    # and OpenCV's YAML in cv2.fisheye's form (K, 4 coefficients, distortion_model: fisheye)
    from camgeom.camera_io import read_camera

    yaml = read_camera(out / "camera.yaml").camera
    assert yaml.model == "OPENCV_FISHEYE" and yaml.params.tolist() == cam["params"]
    assert "distortion_model: fisheye" in (out / "camera.yaml").read_text()
    assert "OPENCV_FISHEYE" in capsys.readouterr().out
    assert main(["calibrate", "--corners", str(shared(*CSV)), "--image-size", "640x480", "-o", str(out), "-q", "--model", "NOPE"]) == 2
    assert "model" in capsys.readouterr().err
