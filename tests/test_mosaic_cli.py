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
    # One bar per stage, each reaching its total: the gains (one step), the canvas's one tile.
    assert "mosaic gains" in captured.err and "1/1" in captured.err and "mosaic blend" in captured.err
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


def test_mosaic_from_correspondences_equals_the_mosaic_from_their_homography(tmp_path):
    # The shipped demo scene: the homography estimated by the CLI from pairs.csv must give the
    # same mosaic as find_homography on the same pairs (same seed, same threshold).
    import numpy as np

    import camgeom
    from camgeom import demo
    from camgeom.cli import main
    from camgeom.cli.homography import read_pairs
    from camgeom.imageio import read_image

    scene = demo.SCENE_DIR
    out = tmp_path / "m.png"
    code = main(["mosaic", str(scene / "view1.png"), str(scene / "view2.png"), "--homographies",
                 str(scene / "pairs.csv"), "identity", "-o", str(out), "--quiet"])
    assert code == 0
    src, dst = read_pairs(str(scene / "pairs.csv"))
    H = camgeom.find_homography(src, dst, method="ransac", threshold=3.0, seed=0).dst_from_src
    views = [read_image(scene / "view1.png"), read_image(scene / "view2.png")]
    expected = camgeom.mosaic(views, [H, np.eye(3)]).image
    np.testing.assert_array_equal(read_image(out), expected)
