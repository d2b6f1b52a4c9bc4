"""DLT calibration from image-world pairs: exactness, maximum-likelihood accuracy, honest std."""

from __future__ import annotations

import camgeom
import cv2
import numpy as np
import pytest
from scipy.optimize import least_squares

K_TRUE = np.array([[820.0, 0.0, 315.0], [0.0, 800.0, 245.0], [0.0, 0.0, 1.0]])
RVEC_TRUE = np.array([0.25, -0.35, 0.1])
T_TRUE = np.array([0.2, -0.1, 6.0])
CHAPTER_NAMES = ["f_x", "f_y", "o_x", "o_y", "alpha", "beta", "gamma", "T_x", "T_y", "T_z"]


def scene(n=60, noise=0.0, seed=0, dist=None):
    rng = np.random.default_rng(seed)
    world = rng.uniform(-1.0, 1.0, (n, 3)) * [1.5, 1.0, 1.0]
    px, _ = cv2.projectPoints(world, RVEC_TRUE, T_TRUE, K_TRUE, dist)
    return world, px[:, 0] + noise * rng.standard_normal((n, 2))


def chapter_truth():
    R = cv2.Rodrigues(RVEC_TRUE)[0]
    D = np.diag([-1.0, -1.0, 1.0])
    Rc = D @ R
    beta = np.arctan2(-Rc[0, 2], np.hypot(Rc[0, 0], Rc[0, 1]))
    gamma = np.arctan2(-Rc[0, 1], Rc[0, 0])
    alpha = np.arctan2(-Rc[1, 2], Rc[2, 2])
    Tc = D @ T_TRUE
    return np.array([K_TRUE[0, 0], K_TRUE[1, 1], K_TRUE[0, 2], K_TRUE[1, 2], alpha, beta, gamma, *Tc])


def test_exact_pairs_recover_k_r_t():
    world, px = scene()
    c = camgeom.calibrate_dlt(world, px)
    # The issue asks 1e-8 on exact data; rounding through the SVD and LM leaves ~1e-11.
    np.testing.assert_allclose(c.K, K_TRUE, atol=1e-8)
    np.testing.assert_allclose(c.R, cv2.Rodrigues(RVEC_TRUE)[0], atol=1e-8)
    np.testing.assert_allclose(c.T, T_TRUE, atol=1e-8)
    assert c.rms < 1e-8
    # The linear estimate alone is exact too: M is the true P up to scale.
    P = K_TRUE @ np.c_[cv2.Rodrigues(RVEC_TRUE)[0], T_TRUE]
    M = camgeom.dlt_projection_matrix(world, px)
    np.testing.assert_allclose(M / M[2, 3], P / P[2, 3], rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(M[2, :3]) == pytest.approx(1.0, abs=1e-12)
    # The chapter's parameters, with the chapter's angle formulas (Question 1) written out here.
    np.testing.assert_allclose([c.chapter[k] for k in CHAPTER_NAMES], chapter_truth(), atol=1e-8)


def test_noisy_pairs_are_as_good_as_maximum_likelihood_and_std_is_honest():
    est, ml, stds = [], [], []
    for seed in range(20):
        world, px = scene(noise=0.5, seed=seed)
        c = camgeom.calibrate_dlt(world, px)
        est.append([c.chapter[k] for k in CHAPTER_NAMES])
        stds.append([c.chapter_std[k] for k in CHAPTER_NAMES])

        # Maximum likelihood: the same model fitted by scipy, started at the truth.
        def residual(x):
            K = np.array([[x[0], 0, x[2]], [0, x[1], x[3]], [0, 0, 1]])
            p, _ = cv2.projectPoints(world, x[4:7], x[7:10], K, None)
            return (p[:, 0] - px).ravel()

        x0 = np.r_[K_TRUE[0, 0], K_TRUE[1, 1], K_TRUE[0, 2], K_TRUE[1, 2], RVEC_TRUE, T_TRUE]
        sol = least_squares(residual, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
        ml.append(sol.x[0])
        # Same minimum: the focal lengths agree far below their std (~1.5 px here).
        assert abs(c.chapter["f_x"] - sol.x[0]) < 1e-4
    est, stds = np.array(est), np.array(stds)
    truth = chapter_truth()
    err_ours = np.sqrt(np.mean((est[:, 0] - truth[0]) ** 2))
    err_ml = np.sqrt(np.mean((np.array(ml) - truth[0]) ** 2))
    assert err_ours <= err_ml * (1 + 1e-6)
    # Spread over 20 seeds vs the mean returned std: for a correct std the ratio lies in
    # [0.62, 1.38] with probability 99.9% (chi-square, 19 dof); checked for all ten parameters.
    spread = est.std(axis=0, ddof=1)
    ratio = spread / stds.mean(axis=0)
    assert np.all((ratio > 0.62) & (ratio < 1.38)), dict(zip(CHAPTER_NAMES, ratio.round(2)))
    # And the estimates are unbiased within their spread.
    assert np.all(np.abs(est.mean(axis=0) - truth) < 4 * spread / np.sqrt(20))


def test_refinement_with_distortion():
    dist = np.array([-0.15, 0.04, 0.0005, -0.0003, 0.0])
    world, px = scene(n=120, dist=dist)
    c = camgeom.calibrate_dlt(world, px, distortion=4)
    # Exact data: the optimum is the truth (LM from the distortion-free DLT start).
    np.testing.assert_allclose(c.dist, dist, atol=1e-8)
    np.testing.assert_allclose(c.K, K_TRUE, atol=1e-6)
    assert c.std["k3"] == 0.0 and c.std["k1"] >= 0.0
    plain = camgeom.calibrate_dlt(world, px)
    assert plain.rms > 0.1 and np.all(plain.dist == 0.0)


def test_degenerate_and_bad_input():
    world, px = scene()
    flat = world.copy()
    flat[:, 2] = 0.3 * flat[:, 0] - 0.2 * flat[:, 1] + 1.0
    with pytest.raises(camgeom.DegenerateGeometryError, match="coplanar"):
        camgeom.calibrate_dlt(flat, px)
    with pytest.raises(camgeom.DegenerateGeometryError, match="coplanar"):
        camgeom.dlt_projection_matrix(flat, px)
    with pytest.raises(camgeom.NotEnoughPointsError, match="6"):
        camgeom.calibrate_dlt(world[:5], px[:5])
    with pytest.raises(camgeom.InvalidArgumentError, match="distortion"):
        camgeom.calibrate_dlt(world, px, distortion=3)
    with pytest.raises(camgeom.InvalidArgumentError, match="image_points"):
        camgeom.calibrate_dlt(world, px[:-1])
    bad = px.copy()
    bad[3, 1] = np.inf
    with pytest.raises(camgeom.InvalidArgumentError, match="image_points"):
        camgeom.calibrate_dlt(world, bad)
    with pytest.raises(camgeom.InvalidArgumentError, match="world_points"):
        camgeom.calibrate_dlt(world[:, :2], px)
    before = world.copy(), px.copy()
    camgeom.calibrate_dlt(world, px)
    np.testing.assert_array_equal(world, before[0])
    np.testing.assert_array_equal(px, before[1])
