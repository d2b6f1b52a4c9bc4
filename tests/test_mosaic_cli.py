"""``camgeom mosaic`` on graf: the written PNG is the mosaic() result, progress goes to stderr."""

from __future__ import annotations

import numpy as np
import pytest

import camgeom
from camgeom.cli import main
from conftest import shared

PIL = pytest.importorskip("PIL.Image")


def test_cli_mosaic_of_graf(tmp_path, capsys):
    img1, img3, h13 = shared("graf", "img1.png"), shared("graf", "img3.png"), shared("graf", "H1to3p")
    out = tmp_path / "mosaic.png"
    rc = main(["mosaic", str(img1), str(img3), "--homographies", str(h13), "identity", "-o", str(out), "--blend", "multiband", "--gain"])
    assert rc == 0
    captured = capsys.readouterr()
    # The bar reaches its total: 2 warps, 1 gain step, 1 weights step, 2 multi-band layers.
    assert "mosaic [" in captured.err and "6/6" in captured.err
    assert "offset" in captured.out and "gains:" in captured.out
    written = np.asarray(PIL.open(out))
    a = np.asarray(PIL.open(img1).convert("RGB"))
    b = np.asarray(PIL.open(img3).convert("RGB"))
    res = camgeom.mosaic([a, b], [np.loadtxt(h13), np.eye(3)], blend="multiband", gain_compensation=True)
    # PNG is lossless: the file holds exactly the mosaic.
    np.testing.assert_array_equal(written, res.image)
    assert f"offset ({res.offset[0]}, {res.offset[1]})" in captured.out


def test_cli_refuses_a_homography_count_mismatch(tmp_path, capsys):
    img1 = shared("graf", "img1.png")
    rc = main(["mosaic", str(img1), str(img1), "--homographies", "identity", "-o", str(tmp_path / "x.png")])
    assert rc == 2
    assert "homographies" in capsys.readouterr().err


def test_cli_quiet_first(tmp_path, capsys):
    img1, img3, h13 = shared("graf", "img1.png"), shared("graf", "img3.png"), shared("graf", "H1to3p")
    out = tmp_path / "first.png"
    assert main(["mosaic", str(img1), str(img3), "--homographies", str(h13), "identity", "-o", str(out), "--blend", "first", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert np.asarray(PIL.open(out)).shape[2] == 4
