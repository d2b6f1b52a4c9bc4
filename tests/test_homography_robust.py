"""Robust homography estimation: accuracy with 50% outliers, reproducibility, failure modes."""

import camgeom as cg
import cv2
import numpy as np
import pytest
from camgeom import errors

H_TRUE = np.array([[0.9, 0.05, 30.0], [-0.08, 1.1, 12.0], [2e-4, -1e-4, 1.0]])
W, H = 800, 640


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


def pairs(seed, n=2000, outliers=0.5, sigma=1.0):
    """n pairs over a W x H image: inliers with Gaussian noise (sigma px per coordinate) in the
    destination, outliers uniform over the destination image."""
    r = np.random.default_rng(seed)
    src = r.uniform([0, 0], [W, H], (n, 2))
    dst = project(H_TRUE, src) + r.normal(0, sigma, (n, 2))
    out = r.random(n) < outliers
    dst[out] = r.uniform([0, 0], [W, H], (out.sum(), 2))
    return src, dst, ~out


def mean_error(h, src, inl):
    """Mean distance between h and the true H over the true inliers' source points (px)."""
    return np.linalg.norm(project(h, src[inl]) - project(H_TRUE, src[inl]), axis=1).mean()


def test_2000_pairs_50_percent_outliers_reach_the_least_squares_accuracy():
    ours, lsq = [], []
    for seed in range(10):
        src, dst, inl = pairs(seed)
        fit = cg.find_homography(src, dst, method="ransac", threshold=3.0, seed=seed)
        ours.append(mean_error(fit.dst_from_src, src, inl))
        # Independent reference: OpenCV's least squares on the true inliers only.
        h_ls, _ = cv2.findHomography(src[inl], dst[inl], 0)
        lsq.append(mean_error(h_ls, src, inl))
        # A 3 px threshold at sigma = 1 keeps ~99% of the true inliers (chi-square, 2 dof), and
        # uniform outliers fall within 3 px of the model with probability ~3e-5 each.
        assert fit.inliers[inl].mean() > 0.97 and fit.inliers[~inl].mean() < 0.005
    # The bound (least squares on the true inliers: ~0.075 px in its set-up, 0.080 here).
    assert np.mean(ours) <= 0.085, (np.mean(ours), np.mean(lsq))
    # And within 3% of that optimum on this data (measured: 0.0803 vs 0.0803).
    assert np.mean(ours) <= 1.03 * np.mean(lsq), (np.mean(ours), np.mean(lsq))


def test_same_seed_same_answer_different_seed_same_model():
    src, dst, _ = pairs(11)
    a = cg.find_homography(src, dst, method="ransac", seed=5)
    b = cg.find_homography(src, dst, method="ransac", seed=5)
    np.testing.assert_array_equal(a.dst_from_src, b.dst_from_src)
    np.testing.assert_array_equal(a.inliers, b.inliers)
    assert (a.iterations, a.num_inliers, a.rms_error) == (b.iterations, b.num_inliers, b.rms_error)
    c = cg.find_homography(src, dst, method="ransac", seed=6)
    # Another seed draws other samples but converges to the same optimum (to ~1e-3 px).
    assert np.abs(project(c.dst_from_src, src) - project(a.dst_from_src, src)).max() < 1e-2


def test_diagnostics_are_consistent():
    src, dst, inl = pairs(3, n=500)
    fit = cg.find_homography(src, dst, method="ransac", threshold=2.5, confidence=0.99, max_iterations=500, seed=1)
    assert fit.method == "ransac" and fit.threshold == 2.5
    assert fit.num_inliers == fit.inliers.sum() and fit.inliers.shape == (500,)
    err = np.linalg.norm(project(fit.dst_from_src, src) - dst, axis=1)
    # The mask is exactly "forward transfer error below the threshold", and rms_error its RMS.
    np.testing.assert_array_equal(fit.inliers, err < 2.5)
    assert fit.rms_error == pytest.approx(np.sqrt(np.mean(err[fit.inliers] ** 2)), rel=1e-9)
    # 50% inliers, 99% confidence: ~72 samples; LO runs a few times.
    assert 1 <= fit.iterations <= 500 and fit.local_optimizations >= 1
    assert "HomographyFit" in repr(fit)


def test_max_iterations_bounds_the_work():
    src, dst, _ = pairs(4, n=300, outliers=0.3)
    # 70% inliers at 99.9% confidence would take ~25 samples: the cap stops it at 3. Seed 2 draws
    # an all-inlier sample among its first 3 (other seeds may not, and raise NoConsensusError).
    fit = cg.find_homography(src, dst, method="ransac", max_iterations=3, seed=2)
    assert fit.iterations == 3
    full = cg.find_homography(src, dst, method="ransac", seed=0)
    assert 3 < full.iterations < 100


def test_no_consensus_is_an_error_not_a_matrix():
    r = np.random.default_rng(0)
    src, dst = r.uniform(0, 800, (100, 2)), r.uniform(0, 800, (100, 2))
    with pytest.raises(errors.NoConsensusError):
        cg.find_homography(src, dst, method="ransac", threshold=0.01, max_iterations=300)
