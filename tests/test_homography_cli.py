"""The ``camgeom homography`` command."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from camgeom.cli import main

H_TRUE = np.array([[0.9, 0.05, 30.0], [-0.08, 1.1, 12.0], [2e-4, -1e-4, 1.0]])


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


def write_pairs(path, src, dst, header="x_src,y_src,x_dst,y_dst"):
    np.savetxt(path, np.c_[src, dst], delimiter=",", header=header, comments="", fmt="%.17g")


@pytest.fixture
def pairs_csv(tmp_path, rng):
    src = rng.uniform(0, 800, (200, 2))
    dst = project(H_TRUE, src)
    dst[::4] = rng.uniform(0, 800, (50, 2))  # 25% outliers
    path = tmp_path / "pairs.csv"
    write_pairs(path, src, dst)
    return path


def test_ransac_writes_the_matrix_and_reports_inliers(pairs_csv, tmp_path, capsys):
    out = tmp_path / "H.txt"
    assert main(["homography", str(pairs_csv), "--ransac", "--threshold", "2", "--seed", "3", "-o", str(out)]) == 0
    h = np.loadtxt(out)
    # Noise-free inliers: the refit is exact to rounding; 1e-9 relative covers the %.17g round trip.
    np.testing.assert_allclose(h, H_TRUE, rtol=1e-9, atol=1e-12)
    err = capsys.readouterr().err
    assert "inliers: 150 / 200" in err and "rms error" in err


def test_least_squares_to_stdout_reads_like_the_oxford_files(tmp_path, capsys):
    src = np.array([[0.0, 0.0], [799.0, 0.0], [799.0, 639.0], [0.0, 639.0], [400.0, 300.0]])
    path = tmp_path / "p.csv"
    # Columns in another order, plus one unused column.
    np.savetxt(path, np.c_[project(H_TRUE, src), np.arange(5), src], delimiter=",", header="x_dst,y_dst,id,x_src,y_src", comments="", fmt="%.17g")
    assert main(["homography", str(path)]) == 0
    captured = capsys.readouterr()
    h = np.loadtxt(captured.out.splitlines())
    np.testing.assert_allclose(h, H_TRUE, rtol=1e-9, atol=1e-12)
    assert "inliers: 5 / 5" in captured.err


def test_errors_are_messages_and_exit_code_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    assert main(["homography", str(bad)]) == 2
    assert "x_src" in capsys.readouterr().err
    few = tmp_path / "few.csv"
    write_pairs(few, np.eye(2), np.eye(2))
    assert main(["homography", str(few)]) == 2
    assert "at least 4" in capsys.readouterr().err
    assert main(["homography", str(few), "--threshold", "2"]) == 2
    assert "--ransac" in capsys.readouterr().err
    assert main(["homography", str(tmp_path / "missing.csv")]) == 2


def test_console_script_runs(pairs_csv, tmp_path):
    exe = Path(sys.executable).with_name("camgeom")
    out = tmp_path / "H.txt"
    r = subprocess.run([str(exe), "homography", str(pairs_csv), "--ransac", "-o", str(out)], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert np.loadtxt(out).shape == (3, 3)
