"""The camera subcommands: project, convert-camera, camera-info."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from camgeom import Intrinsics, PinholeCamera, camera_io
from camgeom.camera_io import CameraFile
from camgeom.cli import main

CAM = CameraFile(
    PinholeCamera(
        Intrinsics(657.4629, 657.94673, 303.13665, 242.56935),
        distortion=[-0.25403, 0.12143, -0.00021, 0.00002, 0.0],
        rvec=[0.01, -0.02, 0.03],
        T=[0.1, 0.0, 0.5],
    ),
    (640, 480),
)


@pytest.fixture
def camera_file(tmp_path):
    path = tmp_path / "cam.json"
    camera_io.write_json(path, CAM)
    return path


def test_project_writes_pixels_and_validity(tmp_path, camera_file):
    pts = np.array([[0.0, 0.0, 2.0], [0.3, -0.1, 1.5], [0.0, 0.0, -5.0]])
    src = tmp_path / "points.csv"
    src.write_text("x,y,z\n" + "\n".join(",".join(repr(v) for v in p) for p in pts.tolist()) + "\n")
    out = tmp_path / "pixels.csv"
    assert main(["project", "--camera", str(camera_file), str(src), "-o", str(out)]) == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "u,v,valid"
    got = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    px, ok = CAM.camera.project(pts)
    # written with repr: exact
    np.testing.assert_array_equal(got[:2, :2], px[:2])
    assert got[:, 2].tolist() == [1, 1, 0] and np.isnan(got[2, :2]).all()


def test_project_to_stdout_as_a_command(tmp_path, camera_file):
    src = tmp_path / "points.csv"
    src.write_text("0,0,1\n")
    run = subprocess.run([str(Path(sys.executable).with_name("camgeom")), "project", "--camera", str(camera_file), str(src)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    u, v, valid = run.stdout.splitlines()[1].split(",")
    assert int(valid) == 1 and np.isfinite(float(u))


def test_project_refuses_bad_points(tmp_path, camera_file, capsys):
    src = tmp_path / "points.csv"
    src.write_text("x,y,z\n1,2\n")
    assert main(["project", "--camera", str(camera_file), str(src)]) == 2
    assert "points.csv, line 2: expected 3 values on the line (x,y,z values), got 2" in capsys.readouterr().err


def test_convert_camera_between_all_formats(tmp_path, camera_file):
    yaml, txt, back = tmp_path / "c.yaml", tmp_path / "cameras.txt", tmp_path / "back.json"
    assert main(["convert-camera", str(camera_file), str(yaml)]) == 2  # posed camera, no pose in YAML
    assert main(["convert-camera", str(camera_file), str(yaml), "--drop-pose"]) == 0
    assert main(["convert-camera", str(yaml), str(txt)]) == 0
    assert main(["convert-camera", str(txt), str(back), "--to", "json"]) == 0
    cam = camera_io.read_camera(back)
    assert cam.image_size == (640, 480)
    # through COLMAP's +0.5 / -0.5 shift: 1 ulp of values ~300
    k, k0 = cam.camera.intrinsics, CAM.camera.intrinsics
    assert (k.fx, k.fy) == (k0.fx, k0.fy)
    assert abs(k.cx - k0.cx) < 1e-12 and abs(k.cy - k0.cy) < 1e-12
    # k3 = 0: COLMAP's OPENCV model holds the camera exactly, and it comes back as that model
    assert cam.camera.model == "OPENCV"
    np.testing.assert_array_equal(cam.camera.params[4:], CAM.camera.distortion.coefficients[:4])
    assert "OPENCV 640 480" in txt.read_text()


def test_camera_info_prints_parameters_fov_and_chapter_matrices(camera_file, capsys):
    assert main(["camera-info", str(camera_file)]) == 0
    out = capsys.readouterr().out
    assert "fx = 657.4629 px" in out and "convention: standard" in out
    assert "field of view: 51.88" in out
    assert "M_int =" in out and "[-657.4629," in out and "M = M_int M_ext =" in out


def test_camera_info_without_a_size(tmp_path, capsys):
    path = tmp_path / "c.yaml"
    camera_io.write_opencv_yaml(path, CameraFile(PinholeCamera(Intrinsics(500.0, 500.0, 319.5, 239.5))))
    assert main(["camera-info", str(path)]) == 0
    assert "field of view: unknown" in capsys.readouterr().out
    assert main(["camera-info", str(path), "--size", "640x480"]) == 0
    # 2 atan(320 / 500) = 65.2388 degrees
    assert "65.238" in capsys.readouterr().out
