"""Triangulation: exact on exact data, no worse than cv2.triangulatePoints + the same refinement, flags."""

from __future__ import annotations

import math

import camgeom
import cv2
import numpy as np
import pytest
from camgeom import errors
from camgeom.cli import main
from test_models_support import K, P, look_at, project


def rig(n_cameras=2):
    """Cameras ~6 units from a unit cloud at the origin, baselines 1.5-3 units (15-30 degrees)."""
    centres = [[-1.0, 0.2, -6.0], [1.5, -0.3, -5.5], [0.3, 1.8, -5.8], [-2.0, -1.5, -5.0]]
    ks = [K(800.0, 320.0, 240.0), K(750.0, 330.0, 250.0, fy=760.0), K(900.0, 310.0, 230.0), K(820.0, 300.0, 260.0)]
    return [P(ks[i], *look_at(centres[i], [0.0, 0.0, 0.0])) for i in range(n_cameras)]


@pytest.mark.parametrize("n_cameras", [2, 3, 4])
def test_exact_data_is_exact(n_cameras, rng):
    cams = rig(n_cameras)
    X = rng.uniform(-1, 1, size=(200, 3))
    pixels = [project(c, X) for c in cams]
    before = [p.copy() for p in pixels]
    t = camgeom.triangulate_points(cams, pixels)
    for p, b in zip(pixels, before):
        np.testing.assert_array_equal(p, b)
    # 1e-9 world units at ~6 units from the cameras: float64 rounding through the DLT and LM.
    np.testing.assert_allclose(t.points_world, X, atol=1e-9, rtol=0)
    assert t.valid.all() and t.in_front.all()
    assert (t.reprojection_error < 1e-9).all()
    assert len(t) == 200
    # The linear solution alone is already exact on exact data.
    lin = camgeom.triangulate_points(cams, pixels, refine=False)
    np.testing.assert_allclose(lin.points_world, X, atol=1e-9, rtol=0)
    # A (M, N, 2) array and camera objects are accepted too.
    t2 = camgeom.triangulate_points([camgeom.ProjectiveCamera(c) for c in cams], np.stack(pixels))
    np.testing.assert_array_equal(t2.points_world, t.points_world)


def test_no_worse_than_opencv_plus_the_same_refinement():
    """Over 20 seeds x 300 points with 0.5 px noise: mean reprojection and 3D errors."""
    cams = rig(2)
    ours_rep, cv_rep, ours_3d, cv_3d, ours_lin_3d, cv_lin_3d = [], [], [], [], [], []
    for seed in range(20):
        rng = np.random.default_rng(seed)
        X = rng.uniform(-1, 1, size=(300, 3))
        pixels = [project(c, X) + rng.normal(0, 0.5, size=(300, 2)) for c in cams]
        ours = camgeom.triangulate_points(cams, pixels)
        h = cv2.triangulatePoints(cams[0], cams[1], pixels[0].T.copy(), pixels[1].T.copy())
        cv_lin = (h[:3] / h[3]).T
        cv = camgeom.refine_points(cams, pixels, cv_lin)
        lin = camgeom.triangulate_points(cams, pixels, refine=False)
        ours_rep.append(ours.reprojection_error.mean())
        cv_rep.append(cv.reprojection_error.mean())
        ours_3d.append(np.linalg.norm(ours.points_world - X, axis=1).mean())
        cv_3d.append(np.linalg.norm(cv.points_world - X, axis=1).mean())
        ours_lin_3d.append(np.linalg.norm(lin.points_world - X, axis=1).mean())
        cv_lin_3d.append(np.linalg.norm(cv_lin - X, axis=1).mean())
    ours_rep, cv_rep, ours_3d, cv_3d = map(np.array, (ours_rep, cv_rep, ours_3d, cv_3d))
    # Both end at the reprojection-error minimum; 1e-9 relative allows only the last digits of
    # the LM stopping point to differ.
    assert (ours_rep <= cv_rep * (1 + 1e-9)).all()
    assert ours_3d.mean() <= cv_3d.mean() * (1 + 1e-9)
    # The refinement helps: the refined points have lower reprojection error than the linear
    # ones by construction, and here a lower 3D error too.
    assert ours_3d.mean() < np.mean(ours_lin_3d)
    # Our linear (normalised) DLT is not worse than OpenCV's on 3D error (1e-6 relative: the two
    # DLTs differ only by conditioning, which matters at the 1e-9 level here).
    assert np.mean(ours_lin_3d) <= np.mean(cv_lin_3d) * (1 + 1e-6)


def test_behind_and_near_parallel_are_flagged():
    cams = rig(2)
    behind = np.array([[0.0, 0.0, -20.0]])  # behind both cameras (they sit at Z ~ -6 looking +Z)
    pixels = []
    for c in cams:
        h = c @ np.append(behind[0], 1.0)
        pixels.append((h[:2] / h[2])[None])
    t = camgeom.triangulate_points(cams, pixels)
    assert not t.in_front[0] and not t.valid[0]
    np.testing.assert_allclose(t.points_world, behind, atol=1e-8)
    far = np.array([[0.0, 0.0, 5000.0]])
    t = camgeom.triangulate_points(cams, [project(c, far) for c in cams])
    assert t.in_front[0] and not t.valid[0]
    assert t.parallax[0] < math.radians(1.0)
    # The threshold is an option (radians).
    t = camgeom.triangulate_points(cams, [project(c, far) for c in cams], min_parallax=0.0)
    assert t.valid[0]


def test_degenerate_and_bad_arguments(rng):
    cams = rig(2)
    X = rng.uniform(-1, 1, size=(5, 3))
    pixels = [project(c, X) for c in cams]
    with pytest.raises(errors.InvalidArgumentError, match="cameras"):
        camgeom.triangulate_points(cams[:1], pixels[:1])
    with pytest.raises(errors.DegenerateGeometryError, match="same centre"):
        camgeom.triangulate_points([cams[0], 2.0 * cams[0]], pixels)
    with pytest.raises(errors.DegenerateGeometryError, match="singular"):
        camgeom.triangulate_points([cams[0], np.hstack([np.zeros((3, 3)), np.ones((3, 1))])], pixels)
    with pytest.raises(errors.InvalidArgumentError, match="pixels"):
        camgeom.triangulate_points(cams, [pixels[0], pixels[1][:3]])
    with pytest.raises(errors.InvalidArgumentError, match="pixels"):
        camgeom.triangulate_points(cams, pixels[:1])
    with pytest.raises(errors.InvalidArgumentError, match=r"pixels\[1\]"):
        camgeom.triangulate_points(cams, [pixels[0], np.full((5, 2), np.nan)])
    with pytest.raises(errors.InvalidArgumentError, match="cameras"):
        camgeom.triangulate_points([np.eye(3), cams[1]], pixels)
    with pytest.raises(errors.InvalidArgumentError, match="min_parallax"):
        camgeom.triangulate_points(cams, pixels, min_parallax=-1.0)
    with pytest.raises(errors.InvalidArgumentError, match="points_world"):
        camgeom.refine_points(cams, pixels, X[:4])
    with pytest.raises(TypeError):
        camgeom.triangulate_points(cams, pixels, False)  # options are keyword-only


def test_cli_triangulate(tmp_path, rng, capsys):
    cams = rig(2)
    X = rng.uniform(-1, 1, size=(10, 3))
    pixels = [project(c, X) for c in cams]
    for i, c in enumerate(cams):
        np.savetxt(tmp_path / f"cam{i}.txt", c)
    table = np.hstack(pixels)
    (tmp_path / "px.csv").write_text("u1,v1,u2,v2\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in table) + "\n")
    out = tmp_path / "points.csv"
    rc = main(["triangulate", str(tmp_path / "cam0.txt"), str(tmp_path / "cam1.txt"), "--pixels", str(tmp_path / "px.csv"), "--out", str(out)])
    assert rc == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "x,y,z,reprojection_error_px,parallax_deg,in_front,valid"
    got = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    # Printed with 17 significant digits: the exact-data accuracy survives the file.
    np.testing.assert_allclose(got[:, :3], X, atol=1e-9, rtol=0)
    assert (got[:, 5:] == 1).all()
    assert "10 points, 10 valid" in capsys.readouterr().err
    # Errors are reported, not raised: a wrong column count, a malformed camera file.
    (tmp_path / "bad.csv").write_text("1,2,3\n")
    assert main(["triangulate", str(tmp_path / "cam0.txt"), str(tmp_path / "cam1.txt"), "--pixels", str(tmp_path / "bad.csv")]) == 2
    (tmp_path / "badcam.txt").write_text("1 2 3\n")
    assert main(["triangulate", str(tmp_path / "badcam.txt"), str(tmp_path / "cam1.txt"), "--pixels", str(tmp_path / "px.csv")]) == 2
    err = capsys.readouterr().err
    assert "expected 4 columns" in err and "3 lines of 4 numbers" in err


def test_triangulate_cli_reads_camera_files_and_undistorts(tmp_path):
    # Two camgeom JSON cameras with strong distortion: the CLI must undistort the observed pixels
    # and recover the world points as exactly as triangulation of exact data does.
    import camgeom
    from camgeom.camera_io import CameraFile, write_camera
    from camgeom.cli import main

    rng = np.random.default_rng(3)
    K = camgeom.Intrinsics(900.0, 905.0, 320.0, 240.0)
    cams = [
        camgeom.PinholeCamera(K, distortion=[-0.3, 0.1, 0.001, -0.002, 0.0], cam_from_world=camgeom.Rigid3.look_at(eye, [0, 0, 0], [0, -1, 0]))
        for eye in ([-1.0, 0.0, -6.0], [1.2, 0.3, -6.0])
    ]
    world = rng.uniform(-1, 1, (25, 3))
    paths, pixels = [], []
    for i, cam in enumerate(cams):
        p = tmp_path / f"cam{i}.json"
        write_camera(p, CameraFile(cam))
        paths.append(str(p))
        px, ok = cam.project(world)
        assert ok.all()
        pixels.append(px)
    csv = tmp_path / "pixels.csv"
    csv.write_text("u1,v1,u2,v2\n" + "".join(",".join(f"{v:.17g}" for v in (*a, *b)) + "\n" for a, b in zip(*pixels)))
    out = tmp_path / "points.csv"
    assert main(["triangulate", *paths, "--pixels", str(csv), "--out", str(out)]) == 0
    got = np.loadtxt(out, delimiter=",", skiprows=1)
    # Newton undistortion is exact to ~1e-12 px, so the points come back to ~1e-9 world units.
    np.testing.assert_allclose(got[:, :3], world, atol=1e-8)
    assert got[:, 6].all()
