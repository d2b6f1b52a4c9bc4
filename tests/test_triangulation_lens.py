"""Triangulation through cameras of any lens model (distortion, fisheye past 90 degrees): exact on
exact pixels, optimal under noise against OpenCV's fisheye undistortion + triangulatePoints, and
the CLI with camera files of every format."""

from __future__ import annotations

import camgeom as cg
import numpy as np
import pytest
from camgeom import camera_io
from camgeom.camera_io import CameraFile
from camgeom.cli import main
from test_camera_models import params

cv2 = pytest.importorskip("cv2")

# three cameras ~1 unit apart looking roughly along +Z at a cloud ~4 units away
POSES = [([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]), ([0.0, 0.25, 0.05], [-1.0, 0.1, 0.2]), ([0.1, -0.2, 0.0], [0.8, -0.2, 0.1])]


def rig(model: str, n: int = 3) -> list[cg.Camera]:
    return [cg.Camera(model, params(model), rvec=r, T=t) for r, t in POSES[:n]]


def cloud(rng, n: int) -> np.ndarray:
    return np.column_stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-0.9, 0.9, n), rng.uniform(3.0, 5.0, n)])


@pytest.mark.parametrize(
    "model", ["OPENCV", "FULL_OPENCV", "OPENCV_FISHEYE", "THIN_PRISM_FISHEYE", "FOV", "DIVISION", "EUCM", "DOUBLE_SPHERE", "OPENCV14", "EQUIRECTANGULAR"]
)
def test_exact_pixels_give_the_points_back(model, rng):
    cams = rig(model)
    X = cloud(rng, 300)
    pixels, ok = zip(*(c.project(X) for c in cams))
    seen = np.logical_and.reduce(ok)
    assert seen.sum() > 200
    px = [p[seen] for p in pixels]
    before = [p.copy() for p in px]
    t = cg.triangulate_points(cams, px)
    for p, b in zip(px, before):
        np.testing.assert_array_equal(p, b)  # inputs not modified
    assert t.valid.all() and t.in_front.all()
    # the lens inverses are exact to ~1e-12 px and the refinement lands on the zero-residual
    # point: 1e-8 of points 4 units away
    np.testing.assert_allclose(t.points_world, X[seen], atol=1e-8, rtol=0)
    assert t.reprojection_error.max() < 1e-7


def test_fisheye_points_past_90_degrees(rng):
    # two fisheye cameras side by side; points up to 110 degrees off their axes (behind the image
    # plane, where a 3x4 matrix or an undistort-to-normalised step cannot go)
    cams = [cg.Camera("OPENCV_FISHEYE", params("OPENCV_FISHEYE"), T=t) for t in ([0, 0, 0], [-0.5, 0, 0])]
    ang = rng.uniform(np.radians(60), np.radians(110), 100)
    az = rng.uniform(-np.pi, np.pi, 100)
    X = 3.0 * np.column_stack([np.sin(ang) * np.cos(az), np.sin(ang) * np.sin(az), np.cos(ang)]) + [0.25, 0, 0]
    pixels, ok = zip(*(c.project(X) for c in cams))
    seen = np.logical_and.reduce(ok)
    assert (X[seen, 2] < 0).sum() > 20  # many really behind the image plane
    t = cg.triangulate_points(cams, [p[seen] for p in pixels])
    good = t.valid
    # points near the baseline's line have no parallax and are rightly flagged
    assert good.sum() > 0.8 * seen.sum()
    np.testing.assert_allclose(t.points_world[good], X[seen][good], atol=1e-7, rtol=0)


def test_noisy_fisheye_pixels_beat_opencv_undistortion_and_triangulation(rng):
    """cv2.fisheye.undistortPoints + cv2.triangulatePoints minimise an algebraic error in the
    normalised plane; camgeom minimises the reprojection error in pixels through the lens: it
    must reach a lower (or equal) pixel error on every point, and no worse a 3D error."""
    cams = rig("OPENCV_FISHEYE", 2)
    X = cloud(rng, 400)
    pixels = [c.project(X)[0] + rng.normal(0, 0.5, (len(X), 2)) for c in cams]
    t = cg.triangulate_points(cams, pixels)
    assert t.valid.all()
    K = [c.K for c in cams]
    D = np.array(params("OPENCV_FISHEYE")[4:])
    norm = [cv2.fisheye.undistortPoints(p.reshape(-1, 1, 2), k, D).reshape(-1, 2) for p, k in zip(pixels, K)]
    P = [np.hstack([c.R, c.T[:, None]]) for c in cams]
    h = cv2.triangulatePoints(P[0], P[1], norm[0].T, norm[1].T)
    theirs = (h[:3] / h[3]).T

    def rms(Y):
        err = [np.sum((c.project(Y)[0] - p) ** 2, axis=1) for c, p in zip(cams, pixels)]
        return np.sqrt(np.mean(err, axis=0))

    ours_rms, their_rms = rms(t.points_world), rms(theirs)
    np.testing.assert_allclose(t.reprojection_error, ours_rms, rtol=1e-9)
    # a minimiser is no worse than any other point (1e-9 px: the LM's stopping rule)
    assert (ours_rms <= their_rms + 1e-9).all()
    e_ours = np.linalg.norm(t.points_world - X, axis=1).mean()
    e_theirs = np.linalg.norm(theirs - X, axis=1).mean()
    # with this wide baseline both land near the same point: measured within 0.2% of OpenCV's 3D
    # error over 5 seeds (either side), the pixel error 0.15% lower; 1% leaves room for the seed
    assert e_ours <= e_theirs * 1.01, (e_ours, e_theirs)


def test_pinhole_camera_with_distortion_and_bad_mixes(rng):
    pin = [cg.PinholeCamera(cg.Intrinsics(500.0, 490.0, 319.5, 239.5), distortion=[-0.2, 0.05, 0.001, -0.002], rvec=r, T=t) for r, t in POSES[:2]]
    X = cloud(rng, 50)
    px = [c.project(X)[0] for c in pin]
    t = cg.triangulate_points(pin, px)
    np.testing.assert_allclose(t.points_world, X, atol=1e-8, rtol=0)
    # a Camera beside a bare matrix: the matrix has no lens, refused with its index
    with pytest.raises(cg.InvalidArgumentError, match=r"^cameras\[1\]: expected a Camera or PinholeCamera"):
        cg.triangulate_points([rig("OPENCV", 1)[0], pin[1].projection_matrix], px)
    with pytest.raises(cg.DegenerateGeometryError, match="no baseline"):
        cg.triangulate_points([rig("OPENCV", 1)[0]] * 2, px)


def test_cli_triangulates_through_fisheye_camera_files(tmp_path, rng):
    cams = rig("OPENCV_FISHEYE", 2)
    X = cloud(rng, 40)
    px = [c.project(X)[0] for c in cams]
    files = []
    for i, c in enumerate(cams):
        f = tmp_path / f"cam{i}.json"
        camera_io.write_json(f, CameraFile(c, (640, 480)))
        files.append(str(f))
    csv = tmp_path / "px.csv"
    csv.write_text("u1,v1,u2,v2\n" + "\n".join(",".join(repr(v) for v in row) for row in np.hstack(px).tolist()) + "\n")
    out = tmp_path / "out.csv"
    assert main(["triangulate", *files, "--pixels", str(csv), "--out", str(out)]) == 0
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert (rows[:, 6] == 1).all()
    np.testing.assert_allclose(rows[:, :3], X, atol=1e-8, rtol=0)


def test_refine_points_through_the_lenses(rng):
    cams = rig("DOUBLE_SPHERE")
    X = cloud(rng, 100)
    pixels = [c.project(X)[0] for c in cams]
    start = X + rng.normal(0, 0.05, X.shape)
    t = cg.refine_points(cams, pixels, start)
    assert t.valid.all()
    # exact pixels: the zero-residual point, 1e-8 of the depth
    np.testing.assert_allclose(t.points_world, X, atol=1e-8, rtol=0)
    a = cg.refine_points(cams, pixels, start, refine=False)
    np.testing.assert_array_equal(a.points_world, start)
    assert (a.reprojection_error > t.reprojection_error).all()
