"""Robust homography on real data: Oxford graf img1 -> img3 against its ground truth."""

import camgeom as cg
import numpy as np
import pytest
from conftest import shared

cv2 = pytest.importorskip("cv2")


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


@pytest.fixture(scope="module")
def graf_matches():
    img1 = cv2.imread(str(shared("graf", "img1.png")), cv2.IMREAD_GRAYSCALE)
    img3 = cv2.imread(str(shared("graf", "img3.png")), cv2.IMREAD_GRAYSCALE)
    h_true = np.loadtxt(shared("graf", "H1to3p"))
    sift = cv2.SIFT_create()
    k1, d1 = sift.detectAndCompute(img1, None)
    k3, d3 = sift.detectAndCompute(img3, None)
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(d1, d3, k=2)
    good = [a for a, b in knn if a.distance < 0.8 * b.distance]  # Lowe's ratio test
    src = np.array([k1[m.queryIdx].pt for m in good], dtype=np.float64)
    dst = np.array([k3[m.trainIdx].pt for m in good], dtype=np.float64)
    # Grid of img1 pixels that the ground truth maps inside img3 (where the answer is checkable).
    ys, xs = np.mgrid[0:640:10, 0:800:10]
    grid = np.c_[xs.ravel(), ys.ravel()].astype(np.float64)
    g3 = project(h_true, grid)
    grid = grid[(g3[:, 0] >= 0) & (g3[:, 0] <= 799) & (g3[:, 1] >= 0) & (g3[:, 1] <= 639)]
    return src, dst, h_true, grid


def gt_error(h, h_true, grid):
    """Mean transfer distance between h and the ground truth over the grid, in img3 pixels."""
    return np.linalg.norm(project(h, grid) - project(h_true, grid), axis=1).mean()


def test_graf_1_to_3_as_close_to_the_ground_truth_as_magsac(graf_matches):
    src, dst, h_true, grid = graf_matches
    # SIFT localises to ~0.5 px, so 1.5 px is a usual threshold. Both get the same matches and
    # threshold. On OpenCV's matches the sampling can still settle on the compromise with the
    # ledge below the wall that has the larger support (seed 2 of 0..5 here: 1.85 px, MAGSAC
    # 1.45); on camgeom's own matches every threshold from 1 to 5 px lands on the wall
    # (tests/test_features.py). Most seeds find the wall.
    threshold = 1.5
    cv2.setRNGSeed(0)
    h_magsac, _ = cv2.findHomography(src, dst, cv2.USAC_MAGSAC, threshold)
    e_magsac = gt_error(h_magsac, h_true, grid)
    errs = [gt_error(cg.find_homography(src, dst, method="ransac", threshold=threshold, seed=seed).dst_from_src, h_true, grid) for seed in range(5)]
    assert np.median(errs) <= e_magsac, (errs, e_magsac)
    # The ground truth itself is accurate to a few tenths of a pixel; 1 px means "found the wall".
    assert sum(e < 1.0 for e in errs) >= 4, errs
