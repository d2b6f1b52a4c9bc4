"""``camgeom calibrate-dlt``: pairs in, chapter parameters out, a camera file that reprojects them."""

import camgeom
import numpy as np
from camgeom.camera_io import read_camera
from camgeom.cli import main


def _scene(rng, n=40):
    K = np.array([[800.0, 0, 320], [0, 790.0, 240], [0, 0, 1]])
    R = camgeom.matrix_from_rvec([0.1, -0.2, 0.05])
    T = np.array([0.1, -0.2, 5.0])
    world = rng.uniform(-1, 1, (n, 3))  # a cube of points: not coplanar
    cam = camgeom.PinholeCamera(camgeom.Intrinsics.from_matrix(K), R=R, T=T)
    px, ok = cam.project(world)
    assert ok.all()
    return K, R, T, world, px


def _write(path, world, px):
    rows = ["u,v,X,Y,Z"] + [",".join(f"{v:.17g}" for v in (*p, *w)) for p, w in zip(px, world)]
    path.write_text("\n".join(rows) + "\n")


def test_calibrate_dlt_writes_a_camera_that_reprojects_the_pairs(tmp_path, rng, capsys):
    K, R, T, world, px = _scene(rng)
    pairs = tmp_path / "pairs.csv"
    _write(pairs, world, px)
    out = tmp_path / "cam.json"
    assert main(["calibrate-dlt", str(pairs), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "chapter parameters" in text and "f_x" in text and "T_z" in text
    cam = read_camera(out).camera
    again, ok = cam.project(world)
    # Exact pairs (written with 17 digits): the DLT and its refinement recover the camera to rounding.
    np.testing.assert_allclose(again, px, atol=1e-7)
    np.testing.assert_allclose(cam.intrinsics.K, K, atol=1e-6)


def test_calibrate_dlt_coplanar_pairs_are_refused_with_the_reason(tmp_path, rng, capsys):
    _, _, _, world, px = _scene(rng)
    world[:, 2] = 0.0
    pairs = tmp_path / "pairs.csv"
    _write(pairs, world, px)  # pixels no longer match, but coplanarity is checked first
    assert main(["calibrate-dlt", str(pairs)]) == 2
    assert "coplanar" in capsys.readouterr().err.lower()


def test_calibrate_dlt_needs_the_columns(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["calibrate-dlt", str(bad)]) == 2
    assert "line 1: expected a header with columns u, v, X, Y, Z; missing" in capsys.readouterr().err
