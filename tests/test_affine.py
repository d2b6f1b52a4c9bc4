"""Robust affine and similarity fits against OpenCV's estimateAffine2D / estimateAffinePartial2D."""

from __future__ import annotations

import camgeom as cg
import numpy as np
import pytest
from camgeom import errors

cv2 = pytest.importorskip("cv2")


def apply(m, p):
    return p @ m[:2, :2].T + m[:2, 2]


def pairs(seed, model, n=1000, outliers=0.5, sigma=1.0):
    r = np.random.default_rng(seed)
    if model == "affine":
        m = np.array([[0.9, 0.2, 30.0], [-0.15, 1.1, 12.0], [0, 0, 1]])
    else:
        s, a = r.uniform(0.7, 1.4), r.uniform(-np.pi, np.pi)
        m = np.array([[s * np.cos(a), -s * np.sin(a), 300.0], [s * np.sin(a), s * np.cos(a), 200.0], [0, 0, 1]])
    src = r.uniform([0, 0], [800, 640], (n, 2))
    dst = apply(m, src) + r.normal(0, sigma, (n, 2))
    out = r.random(n) < outliers
    dst[out] = r.uniform([0, 0], [800, 640], (out.sum(), 2))
    return src, dst, m, ~out


@pytest.mark.parametrize("model", ["affine", "similarity"])
def test_as_accurate_as_opencv_over_seeds(model):
    ours, theirs = [], []
    for seed in range(8):
        src, dst, m, inl = pairs(seed, model)
        fit = cg.find_affine(src, dst, similarity=model == "similarity", threshold=3.0, seed=seed)
        a = fit.dst_from_src
        assert a.shape == (3, 3) and np.array_equal(a[2], [0, 0, 1])
        if model == "similarity":
            # Rotation and uniform scale only: [[p, -q], [q, p]].
            assert abs(a[0, 0] - a[1, 1]) < 1e-12 and abs(a[0, 1] + a[1, 0]) < 1e-12
        estimate = cv2.estimateAffinePartial2D if model == "similarity" else cv2.estimateAffine2D
        cv2.setRNGSeed(seed)
        c, _ = estimate(src, dst, method=cv2.RANSAC, ransacReprojThreshold=3.0)
        truth = apply(m, src[inl])
        ours.append(np.linalg.norm(apply(a, src[inl]) - truth, axis=1).mean())
        theirs.append(np.linalg.norm(apply(np.vstack([c, [0, 0, 1]]), src[inl]) - truth, axis=1).mean())
        # The inlier mask is what the threshold says of the returned model.
        np.testing.assert_array_equal(fit.inliers, np.linalg.norm(apply(a, src) - dst, axis=1) < 3.0)
    # OpenCV's RANSAC refits on its inliers by Levenberg-Marquardt; camgeom's MAGSAC++ with
    # local optimisation: at least as close to the truth over the seeds (measured: about half
    # OpenCV's error).
    assert np.mean(ours) <= np.mean(theirs), (ours, theirs)


def test_least_squares_is_exact_on_exact_data_and_errors_are_typed():
    src = np.array([[0.0, 0.0], [640.0, 10.0], [300.0, 480.0], [50.0, 400.0]])
    m = np.array([[0.9, 0.2, 30.0], [-0.15, 1.1, 12.0], [0, 0, 1]])
    fit = cg.find_affine(src, apply(m, src), method="lsq")
    np.testing.assert_allclose(fit.dst_from_src, m, atol=1e-9)  # closed form: rounding only
    assert fit.method == "lsq" and fit.inliers.all() and fit.threshold is None
    # cv2.estimateAffine2D on the same exact pairs agrees.
    c, _ = cv2.estimateAffine2D(src, apply(m, src))
    np.testing.assert_allclose(fit.dst_from_src[:2], c, atol=1e-6)
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(errors.DegenerateGeometryError):
        cg.find_affine(line, line, method="lsq")
    cg.find_affine(line, line, similarity=True, method="lsq")  # a line determines a similarity
    with pytest.raises(errors.NotEnoughPointsError):
        cg.find_affine(line[:2], line[:2])
    with pytest.raises(errors.InvalidArgumentError, match="method"):
        cg.find_affine(src, src, method="lsq", threshold=2.0)
    with pytest.raises(errors.InvalidArgumentError, match="method"):
        cg.find_affine(src, src, method="nope")
    with pytest.raises(errors.InvalidArgumentError, match="dst"):
        cg.find_affine(src, src[:3])
    r = np.random.default_rng(1)
    with pytest.raises(errors.NoConsensusError):
        cg.find_affine(r.uniform(0, 800, (200, 2)), r.uniform(0, 800, (200, 2)))
