"""The command line on bad input: one line on stderr naming what was wrong, exit code 2, never a
traceback; outputs checked before the work and written atomically."""

from __future__ import annotations

import os
import subprocess
import sys

import camgeom as cg
import numpy as np
import pytest
from camgeom.cli import main
from camgeom.imageio import write_image


def _run(argv, capsys):
    code = main(argv)
    err = capsys.readouterr().err
    return code, err


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err
    return lines[-1]


@pytest.fixture
def image(tmp_path):
    p = tmp_path / "img.png"
    write_image(p, (np.arange(40 * 30 * 3) % 251).astype(np.uint8).reshape(30, 40, 3))
    return p


@pytest.fixture
def pairs(tmp_path, rng):
    H = np.array([[1.02, 0.03, 5.0], [-0.01, 0.98, -3.0], [1e-5, 2e-5, 1.0]])
    src = rng.uniform(0, 600, (400, 2))
    h = np.c_[src, np.ones(400)] @ H.T
    dst = h[:, :2] / h[:, 2:] + rng.normal(0, 0.3, (400, 2))
    dst[:100] = rng.uniform(0, 600, (100, 2))  # 25% outliers
    p = tmp_path / "pairs.csv"
    p.write_text("x_src,y_src,x_dst,y_dst\n" + "".join(f"{a},{b},{c},{d}\n" for (a, b), (c, d) in zip(src, dst)))
    return p


@pytest.mark.parametrize(
    "extra, needle",
    [
        (["--seed", "99999999999999999999"], "--seed"),
        (["--max-iterations", "-1"], "--max-iterations"),
        (["--threshold", "nan"], "--threshold"),
        (["--confidence", "1.5"], "--confidence"),
    ],
)
def test_out_of_range_numbers_are_usage_errors(pairs, capsys, extra, needle):
    with pytest.raises(SystemExit) as e:
        main(["homography", str(pairs), "--ransac", *extra])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_sizes_and_indices_are_checked(image, tmp_path, capsys):
    for argv in (
        ["warp", str(image), "--homography", "x", "-o", str(tmp_path / "o.png"), "--size", "1e30x5"],
        ["mosaic", str(image), "--homographies", "identity", "-o", str(tmp_path / "m.png"), "--reference", "-1"],
    ):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2
        assert "Traceback" not in capsys.readouterr().err
    code, err = _run(["mosaic", str(image), "--homographies", "identity", "-o", str(tmp_path / "m.png"), "--reference", "3"], capsys)
    assert code == 2 and "reference: expected an image index from 0 to 0" in _one_line(err)


def test_least_squares_on_outliers_is_refused(pairs, tmp_path, capsys):
    code, err = _run(["homography", str(pairs), "-o", str(tmp_path / "H.txt")], capsys)
    line = _one_line(err)
    assert code == 2 and "pairs are more than 3 px from a robust fit" in line and "--ransac" in line
    assert not (tmp_path / "H.txt").exists()
    code, err = _run(["homography", str(pairs), "--keep-outliers", "-o", str(tmp_path / "H.txt")], capsys)
    assert code == 0 and "warning" in err
    code, err = _run(["homography", str(pairs), "--ransac", "-o", str(tmp_path / "H.txt")], capsys)
    assert code == 0 and "inliers: 300 / 400" in err


def test_malformed_csvs_name_the_file_and_line(tmp_path, capsys):
    cases = {
        "nul.csv": "x_src,y_src,x_dst,y_dst\n1,2,3,4\n1,2,\x00,4\n",
        "word.csv": "x_src,y_src,x_dst,y_dst\n1,2,3,4\n1,2,three,4\n",
        "short.csv": "x_src,y_src,x_dst,y_dst\n1,2,3\n",
        "empty.csv": "",
        "header.csv": "a,b\n1,2\n",
        "inf.csv": "x_src,y_src,x_dst,y_dst\n1,2,inf,4\n",
    }
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        code, err = _run(["homography", str(p)], capsys)
        line = _one_line(err)
        assert code == 2 and name in line, line
        assert "usecols" not in line and "loadtxt" not in line


def test_camera_files_that_are_not_camera_files(tmp_path, capsys):
    pts = tmp_path / "pts.csv"
    pts.write_text("x,y,z\n0,0,5\n")
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100000 + "]" * 100000)
    zero = tmp_path / "zero.json"
    os.symlink("/dev/zero", zero)
    binary = tmp_path / "bin.json"
    binary.write_bytes(b"\xff\xfe\x00\x01" * 10)
    for cam in (deep, zero, binary, tmp_path, tmp_path / "missing.json"):
        code, err = _run(["project", "--camera", str(cam), str(pts)], capsys)
        line = _one_line(err)
        assert code == 2 and line.startswith("camgeom project: error:"), line


def test_image_bombs_are_refused_with_the_option_to_raise_the_limit(tmp_path, capsys):
    from test_imageio import _one_bit_png

    bomb = tmp_path / "bomb.png"
    bomb.write_bytes(_one_bit_png(13000, 13000))
    H = tmp_path / "H.txt"
    H.write_text("1 0 0\n0 1 0\n0 0 1\n")
    code, err = _run(["warp", str(bomb), "--homography", str(H), "-o", str(tmp_path / "o.png")], capsys)
    line = _one_line(err)
    assert code == 2 and "169000000 pixels" in line and "max_pixels" in line
    small = tmp_path / "small.png"
    small.write_bytes(_one_bit_png(64, 48))
    code, err = _run(["warp", str(small), "--homography", str(H), "-o", str(tmp_path / "o.png"), "--max-image-pixels", "100"], capsys)
    assert code == 2


def test_outputs_are_checked_before_the_work(image, tmp_path, capsys):
    # A mosaic goes to JPEG flattened (no alpha); a format camgeom does not write is refused.
    out = tmp_path / "m.webm"
    code, err = _run(["mosaic", str(image), str(image), "--homographies", "identity", "identity", "-o", str(out), "--quiet"], capsys)
    assert code == 2 and "expected a file name ending in" in _one_line(err) and not out.exists()
    code, err = _run(["warp", str(image), "--homography", "missing.txt", "-o", str(tmp_path / "nope" / "o.png")], capsys)
    assert code == 2
    H = tmp_path / "H.txt"
    H.write_text("1 0 0\n0 1 0\n0 0 1\n")
    code, err = _run(["warp", str(image), "--homography", str(H), "-o", str(tmp_path / "nope" / "o.png")], capsys)
    assert code == 2 and "does not exist" in _one_line(err)


def test_calibrate_refuses_an_image_size_the_images_do_not_have(tmp_path, capsys):
    from conftest import shared

    imgs = str(shared("bouguet_calib_example", "Image1.tif")).replace("Image1.tif", "Image[1-3].tif")
    code, err = _run(
        ["calibrate", "--images", imgs, "--board", "12x13", "--square", "30", "--image-size", "800x600", "-o", str(tmp_path / "cal"), "-q"], capsys
    )
    assert code == 2 and "800x600 was given, but the images are 640x480" in _one_line(err)


def test_the_installed_command_never_prints_a_traceback(tmp_path):
    # a subprocess, as a user runs it: the entry point and the interpreter's own exit path
    bad = tmp_path / "bad.json"
    bad.write_text('{"model": "pinhole", "K": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "T": null}')
    pts = tmp_path / "pts.csv"
    pts.write_text("0,0,5\n")
    r = subprocess.run([sys.executable, "-m", "camgeom.cli", "project", "--camera", str(bad), str(pts)], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1, r.stderr


def test_version_is_printed(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"camgeom {cg.__version__}"
