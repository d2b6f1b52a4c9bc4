"""``camgeom warp``."""

from __future__ import annotations

import camgeom
import numpy as np
from camgeom.cli import main
from camgeom.imageio import read_image, write_image
from conftest import shared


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
