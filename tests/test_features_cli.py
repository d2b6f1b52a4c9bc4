"""``camgeom match``, ``camgeom homography SRC DST`` and the two-image forms of warp and mosaic."""

import numpy as np
import pytest
from camgeom.cli import main
from camgeom.imageio import read_image
from conftest import shared


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


@pytest.fixture(scope="module")
def graf13():
    return str(shared("graf", "img1.png")), str(shared("graf", "img3.png")), np.loadtxt(shared("graf", "H1to3p"))


def test_match_writes_csv_and_picture(graf13, tmp_path, capsys):
    a, b, h_true = graf13
    out, pic = tmp_path / "m.csv", tmp_path / "m.png"
    assert main(["match", a, b, "-o", str(out), "--draw", str(pic)]) == 0
    t = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "x_src,y_src,x_dst,y_dst,distance,inlier"
    inl = t[:, 5] == 1
    err = np.linalg.norm(project(h_true, t[inl, :2]) - t[inl, 2:4], axis=1)
    # Inliers agree with the ground truth to SIFT's localisation (median well under 1 px).
    assert inl.sum() > 200 and np.median(err) < 1.0
    img = read_image(pic)
    assert img.shape == (640, 1600, 3)
    err_text = capsys.readouterr().err
    assert "inliers" in err_text and f"drew {min(300, int(inl.sum()))} of {int(inl.sum())} inlier matches" in err_text
    assert not list(tmp_path.glob(".camgeom-*"))  # no temporary file left behind
    # --draw-max: fewer lines drawn over the same side-by-side images
    few = tmp_path / "few.png"
    assert main(["match", a, b, "-o", str(out), "--draw", str(few), "--draw-max", "5"]) == 0
    assert f"drew 5 of {int(inl.sum())}" in capsys.readouterr().err
    plain = np.concatenate([read_image(a)[..., :3] if read_image(a).ndim == 3 else np.dstack([read_image(a)] * 3), read_image(b)[..., :3]], axis=1)
    changed = lambda im: int(np.any(im != plain, axis=2).sum())  # noqa: E731
    assert 0 < changed(read_image(few)) < changed(img) / 10


def test_homography_from_two_images_and_from_the_match_csv(graf13, tmp_path):
    a, b, h_true = graf13
    out = tmp_path / "H.txt"
    assert main(["homography", a, b, "-o", str(out)]) == 0
    h = np.loadtxt(out)
    g = np.c_[np.mgrid[100:600:50, 100:500:50].reshape(2, -1).T].astype(float)
    assert np.abs(project(h, g) - project(h_true, g)).max() < 2.0
    m = tmp_path / "m.csv"
    assert main(["match", a, b, "-o", str(m)]) == 0
    assert main(["homography", str(m), "--ransac", "-o", str(tmp_path / "H2.txt")]) == 0


def test_warp_and_mosaic_find_the_homography(graf13, tmp_path):
    a, b, _ = graf13
    w = tmp_path / "w.png"
    assert main(["warp", a, b, "-o", str(w)]) == 0
    assert read_image(w).shape == (640, 800, 3)
    mos = tmp_path / "mos.png"
    assert main(["mosaic", a, b, "-o", str(mos), "--quiet"]) == 0
    assert read_image(mos).shape[2] == 4


def test_errors_are_one_line_and_exit_2(graf13, tmp_path, capsys):
    a, _, _ = graf13
    assert main(["warp", a, "-o", str(tmp_path / "x.png")]) == 2
    assert "homography" in capsys.readouterr().err
    noise = tmp_path / "noise.png"
    from PIL import Image

    Image.fromarray(np.random.default_rng(0).integers(0, 256, (200, 200), dtype=np.uint8)).save(noise)
    assert main(["homography", a, str(noise), "-o", str(tmp_path / "H.txt")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and err[-1].startswith("camgeom homography: error:")
    assert not (tmp_path / "H.txt").exists()
