"""``camgeom warp`` and the Pillow image I/O it uses."""

from __future__ import annotations

import numpy as np
import pytest

import camgeom
from camgeom.cli import main
from camgeom.errors import InvalidArgumentError
from camgeom.imageio import read_image, write_image
from conftest import shared


@pytest.mark.parametrize(
    "name, dtype, shape",
    [
        ("a.png", np.uint8, (5, 7)),
        ("a.png", np.uint8, (5, 7, 2)),
        ("a.png", np.uint8, (5, 7, 3)),
        ("a.png", np.uint8, (5, 7, 4)),
        ("a.png", np.uint16, (5, 7)),
        ("a.tif", np.uint16, (5, 7)),
        ("a.tif", np.uint8, (5, 7, 3)),
        ("a.tif", np.float32, (5, 7)),
    ],
)
def test_lossless_round_trip(tmp_path, rng, name, dtype, shape):
    a = rng.random(shape, dtype=np.float32) if dtype == np.float32 else rng.integers(0, np.iinfo(dtype).max + 1, shape, dtype=dtype)
    write_image(tmp_path / name, a)
    b = read_image(tmp_path / name)
    assert b.dtype == dtype
    np.testing.assert_array_equal(a, b)


def test_jpeg_and_refusals(tmp_path, rng):
    a = rng.integers(0, 256, (16, 16, 3), dtype=np.uint8)
    write_image(tmp_path / "a.jpg", a)
    b = read_image(tmp_path / "a.jpg")
    assert b.shape == a.shape and b.dtype == np.uint8
    with pytest.raises(InvalidArgumentError):
        write_image(tmp_path / "b.png", np.zeros((4, 4, 3), np.uint16))
    with pytest.raises(InvalidArgumentError):
        write_image(tmp_path / "b.png", np.zeros((4, 4), np.float64))
    with pytest.raises(InvalidArgumentError):
        write_image(tmp_path / "b.png", np.zeros((4, 4), np.float32))


def test_cli_warps_graf_like_the_api(tmp_path):
    img1, h13 = shared("graf", "img1.png"), shared("graf", "H1to3p")
    out = tmp_path / "w.png"
    assert main(["warp", str(img1), "--homography", str(h13), "-o", str(out)]) == 0
    want, _ = camgeom.warp_perspective(read_image(img1), np.loadtxt(h13))
    np.testing.assert_array_equal(read_image(out), want)


def test_cli_sizes_auto_bounds_and_alpha(tmp_path, capsys):
    img = (np.arange(30 * 40 * 3) % 251).astype(np.uint8).reshape(30, 40, 3)
    src, hfile = tmp_path / "src.png", tmp_path / "H.txt"
    write_image(src, img)
    Hm = np.array([[1, 0, -5.5], [0, 1, 3.0], [0, 0, 1]])
    np.savetxt(hfile, Hm)
    out = tmp_path / "o.png"
    assert main(["warp", str(src), "--homography", str(hfile), "-o", str(out), "--size", "50x20", "--interpolation", "nearest"]) == 0
    assert read_image(out).shape == (20, 50, 3)
    assert main(["warp", str(src), "--homography", str(hfile), "-o", str(out), "--auto-bounds", "--alpha"]) == 0
    assert "offset (-6, 3)" in capsys.readouterr().out
    rgba = read_image(out)
    assert rgba.shape == (30, 41, 4) and (rgba[..., 3] == 255).sum() == 30 * 40
    bad = tmp_path / "bad.txt"
    bad.write_text("1 0\n0 1\n")
    assert main(["warp", str(src), "--homography", str(bad), "-o", str(out)]) == 2
    assert "homography" in capsys.readouterr().err
