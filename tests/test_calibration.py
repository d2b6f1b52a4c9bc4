"""Planar calibration: Bouguet's published example, OpenCV cross-checks, options, the boundary."""

from __future__ import annotations

import re

import camgeom
import cv2
import numpy as np
import pytest
from conftest import shared

BOUGUET = ("bouguet_calib_example", "reference")


def bouguet_corners():
    d = np.loadtxt(shared(*BOUGUET, "corners_Calib_Results_images1-20.csv"), delimiter=",", skiprows=1)
    views = [d[d[:, 0] == i] for i in range(1, 21)]
    return [v[:, 4:7].copy() for v in views], [v[:, 2:4].copy() for v in views]


def bouguet_poses():
    text = shared(*BOUGUET, "Calib_Results.m").read_text()

    def vec(name):
        m = re.search(rf"^{name}\s*=\s*\[([^\]]*)\]", text, re.M)
        return np.array([float(x) for x in m.group(1).replace(";", " ").split()])

    return np.array([vec(f"omc_{i}") for i in range(1, 21)]), np.array([vec(f"Tc_{i}") for i in range(1, 21)])


@pytest.fixture(scope="module")
def bouguet():
    obj, img = bouguet_corners()
    return obj, img, camgeom.calibrate_planar(obj, img, (640, 480))


def test_reproduces_bouguets_published_intrinsics(bouguet):
    _, _, c = bouguet
    K = c.K
    # The tolerances: fc and cc to 0.01 px, k1 to 1e-4.
    assert abs(K[0, 0] - 657.46290) < 0.01 and abs(K[1, 1] - 657.94673) < 0.01
    assert abs(K[0, 2] - 303.13665) < 0.01 and abs(K[1, 2] - 242.56935) < 0.01
    assert abs(c.dist[0] - -0.25403) < 1e-4
    # The other coefficients as published (kc), within a tenth of their published uncertainty.
    assert np.all(np.abs(c.dist[1:4] - [0.12143, -0.00021, 0.00002]) < [1e-3, 1.3e-5, 1.3e-5])
    assert c.dist[4] == 0.0 and K[0, 1] == 0.0
    # Bouguet's "pixel error" is the std of the x and y residuals, printed to 5 decimals.
    np.testing.assert_allclose(c.pixel_error_std, [0.11689, 0.11500], atol=1e-5)


def test_reproduces_bouguets_uncertainties(bouguet):
    _, _, c = bouguet
    # Published values are three standard deviations; the issue asks for agreement within 10%.
    # (Bouguet scales by std(residuals) over 2N values rather than SSE/(2N - p): a 1% difference.)
    published = {"fx": 0.3182, "fy": 0.3405, "cx": 0.6468, "cy": 0.5922, "k1": 0.002483, "k2": 0.009864, "p1": 0.0001338, "p2": 0.0001322}
    for name, value in published.items():
        assert abs(3 * c.std[name] - value) < 0.1 * value, (name, 3 * c.std[name], value)
    assert c.std["skew"] == 0.0 and c.std["k3"] == 0.0
    assert c.fixed == ["skew", "k3"]


def test_reproduces_bouguets_poses(bouguet):
    _, _, c = bouguet
    omc, tc = bouguet_poses()
    # Calib_Results.m prints poses to 7 significant digits (rounding up to 5e-7 relative); the
    # poses agree to that rounding (measured: 4.8e-7 rad, 5.0e-5 mm).
    np.testing.assert_allclose(c.rvecs, omc, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(c.tvecs, tc, rtol=1e-6, atol=1e-6)


def test_std_equals_opencvs():
    obj, img = bouguet_corners()
    c = camgeom.calibrate_planar(obj, img, (640, 480))
    r = cv2.calibrateCameraExtended(
        obj, img, (640, 480), None, None, flags=cv2.CALIB_FIX_K3, criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    )
    std_intrinsics, std_extrinsics = r[5].ravel(), r[6].ravel().reshape(-1, 6)
    # Same estimator (sigma^2 (J^T J)^-1, sigma^2 = SSE / (2N - p)) at the same optimum:
    # agreement to the optimum's precision (measured ratio 1 +- 4e-9).
    ours = [c.std[k] for k in ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")]
    np.testing.assert_allclose(ours, std_intrinsics[:8], rtol=1e-6)
    np.testing.assert_allclose(c.pose_std, std_extrinsics, rtol=1e-6)


def test_fit_quality_is_consistent(bouguet):
    obj, img, c = bouguet
    n = sum(len(v) for v in obj)
    sse = sum((r**2).sum() for r in c.residuals)
    assert c.rms == pytest.approx(np.sqrt(sse / n), rel=1e-12)
    p = 4 + 4 + 6 * len(obj)  # fx, fy, cx, cy, k1, k2, p1, p2 and 20 poses
    assert c.sigma == pytest.approx(np.sqrt(sse / (2 * n - p)), rel=1e-12)
    per_view = [np.sqrt((r**2).sum(axis=1).mean()) for r in c.residuals]
    np.testing.assert_allclose(c.per_view_rms, per_view, rtol=1e-12)
    # Residuals are observed - predicted under the returned camera, recomputed here by OpenCV.
    for v in (0, 7, 19):
        proj, _ = cv2.projectPoints(obj[v], c.rvecs[v], c.tvecs[v], c.K, c.dist)
        np.testing.assert_allclose(img[v] - proj[:, 0], c.residuals[v], atol=1e-9)
    assert c.pose_std.shape == (20, 6) and np.all(c.pose_std > 0)
    assert c.intrinsic_covariance.shape == (10, 10)
    np.testing.assert_allclose(np.sqrt(np.diag(c.intrinsic_covariance)), [c.std[k] for k in c.parameter_names], rtol=1e-12)
    # Bouguet's corners are clean: no view stands out at twice the median RMS.
    assert not c.view_outliers.any()


def cv2_calibrate(obj, img, flags, K0=None):
    return cv2.calibrateCamera(
        [o.astype(np.float64) for o in obj],
        [i.astype(np.float64) for i in img],
        (640, 480),
        K0,
        None,
        flags=flags,
        criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15),
    )


@pytest.mark.parametrize(
    "options, flags",
    [
        ({}, cv2.CALIB_FIX_K3),
        ({"fixed": []}, 0),
        ({"fixed": ["k3", "p1", "p2"]}, cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST),
        ({"fix_aspect_ratio": True}, cv2.CALIB_FIX_K3 | cv2.CALIB_FIX_ASPECT_RATIO),
        ({"fix_principal_point": True}, cv2.CALIB_FIX_K3 | cv2.CALIB_FIX_PRINCIPAL_POINT),
    ],
)
def test_agrees_with_opencv(options, flags):
    obj, img = bouguet_corners()
    c = camgeom.calibrate_planar(obj, img, (640, 480), **options)
    K0 = None
    if options.get("fix_aspect_ratio"):
        K0 = np.eye(3)  # OpenCV takes the held ratio fx / fy from the camera matrix given
    rms, K, dist, _, _ = cv2_calibrate(obj, img, flags, K0)
    # Both minimise the same cost; OpenCV stops within ~1e-4 px of the optimum of fc and cc.
    np.testing.assert_allclose(c.K, K, atol=2e-3)
    np.testing.assert_allclose(c.dist, dist.ravel()[:5], atol=1e-5)
    assert c.rms == pytest.approx(rms, rel=1e-6)


def test_free_skew_is_recovered():
    board = np.array([[i * 25.0, j * 25.0, 0.0] for i in range(8) for j in range(6)])
    K = np.array([[800.0, 2.5, 330], [0, 790, 245], [0, 0, 1]])
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
    obj, img = [], []
    for v in range(6):
        rvec = np.array([0.3 * np.cos(v), 0.3 * np.sin(v), 0.1 * v])
        xd, _ = cv2.projectPoints(board, rvec, np.array([-90.0, -60.0, 500.0 + 20 * v]), np.eye(3), dist)
        h = np.c_[xd[:, 0], np.ones(len(board))] @ K.T  # OpenCV's projectPoints ignores K[0, 1]
        obj.append(board)
        img.append(h[:, :2])
    c = camgeom.calibrate_planar(obj, img, (640, 480), fix_skew=False)
    # Exact data: the optimum is the truth, to the stopping rule's ~1e-7 px.
    np.testing.assert_allclose(c.K, K, atol=1e-5)
    assert 0 < c.std["skew"] < 1e-6 and "skew" not in c.fixed


def synthetic_views(noise=0.0, n_views=6, seed=0):
    rng = np.random.default_rng(seed)
    K = np.array([[800.0, 0, 330], [0, 790, 245], [0, 0, 1]])
    dist = np.array([-0.2, 0.05, 0.001, -0.0005, 0.0])
    board = np.array([[i * 25.0, j * 25.0, 0.0] for i in range(8) for j in range(6)])
    obj, img = [], []
    for v in range(n_views):
        rvec = np.array([0.3 * np.cos(v), 0.3 * np.sin(v), 0.1 * v])
        tvec = np.array([-90.0, -60.0, 500.0 + 20 * v])
        px, _ = cv2.projectPoints(board, rvec, tvec, K, dist)
        obj.append(board.copy())
        img.append(px[:, 0] + noise * rng.standard_normal(px[:, 0].shape))
    return obj, img, K, dist


def test_outlier_corner_is_flagged():
    obj, img, _, _ = synthetic_views(noise=0.1)
    img[3][10] += [4.0, -3.0]
    c = camgeom.calibrate_planar(obj, img, (640, 480))
    flagged = [(v, i) for v, o in enumerate(c.corner_outliers) for i in np.flatnonzero(o)]
    assert flagged == [(3, 10)]
    assert c.corner_threshold == pytest.approx(5 * 1.4826 * np.median(np.abs(np.concatenate(c.residuals))), rel=1e-9)


def test_outlier_view_is_flagged():
    obj, img, _, _ = synthetic_views(noise=0.1, n_views=8, seed=1)
    rng = np.random.default_rng(7)
    img[5] = img[5] + 0.6 * rng.standard_normal(img[5].shape)
    c = camgeom.calibrate_planar(obj, img, (640, 480))
    assert np.flatnonzero(c.view_outliers).tolist() == [5]


def test_progress_is_reported_and_its_exception_stops_the_calibration():
    obj, img, _, _ = synthetic_views(noise=0.1)
    seen = []
    camgeom.calibrate_planar(obj, img, (640, 480), progress=lambda i, rms: seen.append((i, rms)))
    assert seen and all(isinstance(i, int) for i, _ in seen)
    assert [r for _, r in seen] == sorted((r for _, r in seen), reverse=True)

    def stop(i, rms):
        raise KeyboardInterrupt("user stop")

    with pytest.raises(KeyboardInterrupt, match="user stop"):
        camgeom.calibrate_planar(obj, img, (640, 480), progress=stop)
    with pytest.raises(camgeom.InvalidArgumentError, match="progress"):
        camgeom.calibrate_planar(obj, img, (640, 480), progress=3)


def test_inputs_are_not_modified():
    obj, img, _, _ = synthetic_views()
    before = [o.copy() for o in obj], [i.copy() for i in img]
    camgeom.calibrate_planar(obj, img, (640, 480))
    for a, b in zip(obj + img, before[0] + before[1]):
        np.testing.assert_array_equal(a, b)


def test_bad_input_names_the_argument():
    obj, img, _, _ = synthetic_views()
    with pytest.raises(camgeom.InvalidArgumentError, match=r"image_points_per_view\[2\]"):
        camgeom.calibrate_planar(obj, img[:2] + [img[2][:, :1]] + img[3:], (640, 480))
    with pytest.raises(camgeom.InvalidArgumentError, match="image_points_per_view"):
        camgeom.calibrate_planar(obj, img[:-1], (640, 480))
    bad = [o.copy() for o in obj]
    bad[1][4, 0] = np.nan
    with pytest.raises(camgeom.InvalidArgumentError, match=r"object_points_per_view\[1\]"):
        camgeom.calibrate_planar(bad, img, (640, 480))
    bad = [o.copy() for o in obj]
    bad[0][:, 2] = 5.0
    with pytest.raises(camgeom.InvalidArgumentError, match="Z = 0"):
        camgeom.calibrate_planar(bad, img, (640, 480))
    with pytest.raises(camgeom.InvalidArgumentError, match="image_size"):
        camgeom.calibrate_planar(obj, img, (0, 480))
    with pytest.raises(camgeom.InvalidArgumentError, match="image_size"):
        camgeom.calibrate_planar(obj, img, (-640, 480))
    with pytest.raises(camgeom.InvalidArgumentError, match="object_points_per_view"):
        camgeom.calibrate_planar(5, img, (640, 480))
    with pytest.raises(ValueError):  # InvalidArgumentError is also a ValueError
        camgeom.calibrate_planar([], [], (640, 480))
    with pytest.raises(camgeom.NotEnoughPointsError):
        camgeom.calibrate_planar([o[:3] for o in obj], [i[:3] for i in img], (640, 480))
    # One view fixes two camera-matrix constraints: fx, fy, cx, cy need two views.
    with pytest.raises(camgeom.InvalidArgumentError, match="at least 2 views"):
        camgeom.calibrate_planar(obj[:1], img[:1], (640, 480))


def test_degenerate_views_raise():
    board = np.array([[i * 25.0, j * 25.0, 0.0] for i in range(8) for j in range(6)])
    K = np.array([[800.0, 0, 320], [0, 800, 240], [0, 0, 1]])
    # A board parallel to the sensor: its homography is affine and fixes no focal length.
    px, _ = cv2.projectPoints(board, np.zeros(3), np.array([-90.0, -60.0, 500.0]), K, None)
    with pytest.raises(camgeom.DegenerateGeometryError):
        camgeom.calibrate_planar([board], [px[:, 0]], (640, 480), fix_principal_point=True, fix_aspect_ratio=True)
    line = np.array([[i * 25.0, 0.0, 0.0] for i in range(8)])
    lpx, _ = cv2.projectPoints(line, np.array([0.2, 0.1, 0]), np.array([0, 0, 500.0]), K, None)
    with pytest.raises(camgeom.DegenerateGeometryError, match="collinear"):
        camgeom.calibrate_planar([line] * 3, [lpx[:, 0]] * 3, (640, 480))


def test_exact_synthetic_views_are_recovered():
    obj, img, K, dist = synthetic_views()
    c = camgeom.calibrate_planar(obj, img, (640, 480))
    # Exact data: the optimum is the truth; LM stops when the cost no longer falls (~1e-9 px).
    np.testing.assert_allclose(c.K, K, atol=1e-6)
    np.testing.assert_allclose(c.dist, dist, atol=1e-9)
    assert c.rms < 1e-7


def test_views_that_do_not_determine_a_model_name_its_parameters(bouguet):
    obj, img, good = bouguet
    assert good.undetermined == []
    # Bouguet's views span 40 degrees: the rational model's denominator (k4..k6) trades off
    # against its numerator there; the fit is returned, its undetermined parameters named.
    c = camgeom.calibrate_planar(obj, img, (640, 480), model="FULL_OPENCV")
    assert {"k1", "k4"} <= set(c.undetermined), c.undetermined
    # rms is what the views allow either way: the camera still fits them (0.12 px corners)
    assert c.rms < good.rms
    held = camgeom.calibrate_planar(obj, img, (640, 480), model="FULL_OPENCV", fixed=["k4", "k5", "k6"])
    assert held.undetermined == []


def test_map_projections_hold_the_principal_point_coordinate_a_turn_cannot_tell():
    obj, img = bouguet_corners()
    # a shift of cx in a lon-lat (or cylindrical) image is a turn of the camera about its Y axis,
    # of cy in a lat-lon one about X: held at the image centre without being asked
    for model, held, free in [("LONLAT", "cx", "cy"), ("CYLINDRICAL", "cx", "cy"), ("LATLON", "cy", "cx")]:
        c = camgeom.calibrate_planar(obj, img, (640, 480), model=model)
        assert held in c.fixed and free not in c.fixed, (model, c.fixed)
        assert c.camera.parameters()[held] == {"cx": 319.5, "cy": 239.5}[held]
        assert c.std[held] == 0.0 and c.std[free] < 5.0, (model, c.std)


def test_cli_warns_of_undetermined_parameters(tmp_path):
    from camgeom.cli import main

    obj, img = bouguet_corners()
    rows = ["image,index,x_px,y_px,X_mm,Y_mm,Z_mm"]
    for v, (o, p) in enumerate(zip(obj, img)):
        rows += [f"{v + 1},{i}," + ",".join(repr(float(x)) for x in (*p[i], *o[i])) for i in range(len(o))]
    csv = tmp_path / "corners.csv"
    csv.write_text("\n".join(rows) + "\n")
    out = tmp_path / "out"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = main(["calibrate", "--corners", str(csv), "--image-size", "640x480", "-o", str(out), "--model", "FULL_OPENCV", "-q"])
    assert rc == 0, err.getvalue()
    assert "do not tell apart" in err.getvalue() and "k4" in err.getvalue()
    assert "not determined by these views" in (out / "report.md").read_text()
