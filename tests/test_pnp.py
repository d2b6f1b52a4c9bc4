"""PnP: pose from a known camera (any model), plain and robust, against cv2.solvePnP."""

from __future__ import annotations

import camgeom
import cv2
import numpy as np
import pytest
from conftest import shared

K = np.array([[700.0, 0.0, 320.0], [0.0, 690.0, 240.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])
RVEC = np.array([0.3, -0.2, 0.15])
TVEC = np.array([-0.2, 0.1, 4.0])


def opencv_camera(K, dist):
    """The camera of OpenCV's K and (k1, k2, p1, p2, k3)."""
    return camgeom.Camera("OPENCV5", [K[0, 0], K[1, 1], K[0, 2], K[1, 2], *dist])


CAM = opencv_camera(K, DIST)


def scene(n=40, planar=False, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    world = rng.uniform(-1, 1, (n, 3))
    if planar:
        world[:, 2] = 0.3 * world[:, 0] - 0.2 * world[:, 1] + 1.0
    px, _ = cv2.projectPoints(world, RVEC, TVEC, K, DIST)
    return world, px[:, 0] + noise * rng.standard_normal((n, 2))


@pytest.mark.parametrize("planar", [False, True])
def test_exact_pose(planar):
    world, px = scene(planar=planar)
    r = camgeom.solve_pnp(world, px, CAM)
    # Exact data: LM lands on the true pose to rounding.
    np.testing.assert_allclose(r.rvec, RVEC, atol=1e-9)
    np.testing.assert_allclose(r.tvec, TVEC, atol=1e-9)
    np.testing.assert_allclose(r.R, cv2.Rodrigues(RVEC)[0], atol=1e-9)
    assert r.inliers.all() and r.trials == 0 and r.rms < 1e-9


@pytest.mark.parametrize("planar", [False, True])
def test_agrees_with_opencv_on_noisy_points(planar):
    world, px = scene(planar=planar, noise=0.5, seed=3)
    r = camgeom.solve_pnp(world, px, CAM)
    ok, rv, tv = cv2.solvePnP(world, px, K, DIST, flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok
    rv, tv = cv2.solvePnPRefineLM(world, px, K, DIST, rv, tv, criteria=(cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-15))
    # Both minimise the same reprojection error; OpenCV's LM stops ~1e-7 from the optimum.
    np.testing.assert_allclose(r.rvec, rv.ravel(), atol=1e-6)
    np.testing.assert_allclose(r.tvec, tv.ravel(), atol=1e-5)
    proj, _ = cv2.projectPoints(world, r.rvec, r.tvec, K, DIST)
    np.testing.assert_allclose(r.residuals, px - proj[:, 0], atol=1e-9)
    assert np.all(r.pose_std > 0)


def test_bouguet_poses_from_published_intrinsics():
    d = np.loadtxt(shared("bouguet_calib_example", "reference", "corners_Calib_Results_images1-20.csv"), delimiter=",", skiprows=1)
    Kb = np.array([[657.46290, 0, 303.13665], [0, 657.94673, 242.56935], [0, 0, 1]])
    kc = np.array([-0.25403, 0.12143, -0.00021, 0.00002, 0.0])
    v = d[d[:, 0] == 1]
    obj, img = np.ascontiguousarray(v[:, 4:7]), np.ascontiguousarray(v[:, 2:4])
    r = camgeom.solve_pnp(obj, img, opencv_camera(Kb, kc))
    ok, rv, tv = cv2.solvePnP(obj, img, Kb, kc)
    # Calib_Results.m: omc_1 = [1.654927, 1.651990, -0.6694056], Tc_1 = [-177.7722, -83.87717, 853.1470];
    # the intrinsics here are the published 5-digit values, so poses agree to ~1e-4 rad / 0.05 mm.
    np.testing.assert_allclose(r.rvec, [1.654927, 1.651990, -0.6694056], atol=2e-4)
    np.testing.assert_allclose(r.tvec, [-177.7722, -83.87717, 853.1470], atol=0.1)
    np.testing.assert_allclose(r.rvec, rv.ravel(), atol=1e-6)


@pytest.mark.parametrize("planar", [False, True])
def test_ransac_rejects_outliers(planar):
    world, px = scene(n=80, planar=planar, noise=0.3, seed=5)
    rng = np.random.default_rng(9)
    bad = rng.choice(80, 24, replace=False)
    px = px.copy()
    px[bad] += rng.uniform(20, 80, (24, 2)) * rng.choice([-1, 1], (24, 2))
    r = camgeom.solve_pnp_ransac(world, px, CAM, threshold=2.0, seed=1)
    truth = np.ones(80, bool)
    truth[bad] = False
    np.testing.assert_array_equal(r.inliers, truth)
    ok, rv, tv, inl = cv2.solvePnPRansac(world, px, K, DIST, reprojectionError=2.0, confidence=0.999)
    assert ok and sorted(inl.ravel()) == np.flatnonzero(truth).tolist()
    # The pose refined on the inliers equals a plain fit on the true inliers.
    clean = camgeom.solve_pnp(world[truth], px[truth], CAM)
    np.testing.assert_allclose(r.rvec, clean.rvec, atol=1e-10)
    np.testing.assert_allclose(r.tvec, clean.tvec, atol=1e-9)
    # Same seed, same answer.
    again = camgeom.solve_pnp_ransac(world, px, CAM, threshold=2.0, seed=1)
    assert again.trials == r.trials
    np.testing.assert_array_equal(again.rvec, r.rvec)


def test_no_consensus_and_bad_input():
    world, px = scene()
    rng = np.random.default_rng(0)
    with pytest.raises(camgeom.NoConsensusError):
        camgeom.solve_pnp_ransac(world, rng.uniform(0, 640, px.shape), CAM, threshold=0.01, max_trials=200)
    with pytest.raises(camgeom.NotEnoughPointsError, match="6"):
        camgeom.solve_pnp(world[:5], px[:5], CAM)
    flat, fpx = scene(planar=True)
    with pytest.raises(camgeom.NotEnoughPointsError, match="4"):
        camgeom.solve_pnp(flat[:3], fpx[:3], CAM)
    camgeom.solve_pnp(flat[:4], fpx[:4], CAM)  # four coplanar points suffice
    with pytest.raises(camgeom.InvalidArgumentError, match="camera: expected a Camera or a PinholeCamera, got ndarray"):
        camgeom.solve_pnp(world, px, np.eye(3) * 2)
    with pytest.raises(camgeom.InvalidArgumentError, match="image_points"):
        camgeom.solve_pnp(world, px[:-1], CAM)
    with pytest.raises(camgeom.InvalidArgumentError, match="threshold"):
        camgeom.solve_pnp_ransac(world, px, CAM, threshold=-1.0)
    before = world.copy(), px.copy()
    camgeom.solve_pnp_ransac(world, px, CAM)
    np.testing.assert_array_equal(world, before[0])
    np.testing.assert_array_equal(px, before[1])


def test_pnp_with_a_fisheye_camera_beyond_90_degrees():
    # a Kannala-Brandt lens seeing points up to ~100 degrees off its axis: the linear start uses
    # the rays in front of the image plane, the refinement every point
    cam = camgeom.Camera("OPENCV_FISHEYE", [300.0, 300.0, 320.0, 240.0, -0.01, 0.002, 0.0, 0.0])
    rng = np.random.default_rng(3)
    t = rng.uniform(0, np.radians(100), 60)
    ph = rng.uniform(-np.pi, np.pi, 60)
    pc = np.stack([np.sin(t) * np.cos(ph), np.sin(t) * np.sin(ph), np.cos(t)], 1) * rng.uniform(2, 5, (60, 1))
    pose = camgeom.Rigid3.from_rvec_tvec(RVEC, TVEC)
    world = pose.inverse().apply(pc)
    px, ok = cam.pixel_from_cam(pc)
    assert ok.all()
    r = camgeom.solve_pnp(world, px, cam)
    # exact data: the true pose to rounding
    np.testing.assert_allclose(r.R, pose.R, atol=1e-9)
    np.testing.assert_allclose(r.tvec, TVEC, atol=1e-9)


def test_a_pinhole_camera_is_its_camera():
    # OpenCV's spelling (K, distortion vector) is the OPENCV5 camera: the same pose, bit for bit
    world, px = scene(noise=0.3, seed=5)
    pin = camgeom.PinholeCamera(camgeom.Intrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2]), distortion=DIST)
    assert pin.to_camera() == CAM
    for solve in (camgeom.solve_pnp, camgeom.solve_pnp_ransac):
        a, b = solve(world, px, pin), solve(world, px, CAM)
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.tvec, b.tvec)
