"""Homographies: exact 4-point fits, least squares, application, and the boundary."""

import camgeom as cg
import cv2
import numpy as np
import pytest
from camgeom import errors

H_TRUE = np.array([[0.9, 0.05, 30.0], [-0.08, 1.1, 12.0], [2e-4, -1e-4, 1.0]])


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


def random_quad(rng):
    return rng.uniform([0, 0], [800, 640], (4, 2))


def test_four_points_are_exact_to_1e_9_px(rng):
    worst_cg, worst_cv = 0.0, 0.0
    for _ in range(200):
        src = random_quad(rng)
        h = np.array([[1, 0.1, 5], [0.05, 0.9, -3], [1e-4, 2e-4, 1]]) + rng.normal(0, [[0.05, 0.05, 5], [0.05, 0.05, 5], [1e-4, 1e-4, 0]])
        dst = project(h, src)
        try:
            est = cg.homography_from_4_points(src, dst)
        except errors.DegenerateGeometryError:
            continue  # a random quadrilateral with a near-collinear triple
        worst_cg = max(worst_cg, np.abs(project(est, src) - dst).max())
        hc, _ = cv2.findHomography(src, dst, 0)
        worst_cv = max(worst_cv, np.abs(project(hc, src) - dst).max())
        assert est[2, 2] == 1.0
    # The claim (OpenCV's findHomography is ~1e-5 px off on the same exact data).
    assert worst_cg < 1e-9, worst_cg
    assert worst_cv > 100 * worst_cg, (worst_cv, worst_cg)


def test_find_homography_with_4_pairs_is_the_exact_one():
    src = np.array([[0.0, 0.0], [799.0, 0.0], [799.0, 639.0], [0.0, 639.0]])
    dst = project(H_TRUE, src)
    fit = cg.find_homography(src, dst)
    # Exact data, H[2,2] = 1 on both: entries agree to float64 rounding at their scale.
    np.testing.assert_allclose(fit.dst_from_src, H_TRUE, rtol=1e-9, atol=1e-12)
    assert fit.method == "lsq" and fit.num_inliers == 4 and fit.inliers.all()
    assert fit.threshold is None and fit.iterations == 0
    assert fit.rms_error < 1e-9


def test_least_squares_matches_opencv_on_noisy_inliers(rng):
    src = rng.uniform([0, 0], [800, 640], (300, 2))
    dst = project(H_TRUE, src) + rng.normal(0, 1.0, (300, 2))
    fit = cg.find_homography(src, dst)
    h_cv, _ = cv2.findHomography(src, dst, 0)
    grid = np.stack(np.meshgrid(np.linspace(0, 799, 20), np.linspace(0, 639, 16)), -1).reshape(-1, 2)
    err_cg = np.linalg.norm(project(fit.dst_from_src, grid) - project(H_TRUE, grid), axis=1).mean()
    err_cv = np.linalg.norm(project(h_cv, grid) - project(H_TRUE, grid), axis=1).mean()
    # Both are least-squares fits of 300 pairs with 1 px noise: ~0.2 px from the truth, and
    # within 10% of each other (camgeom's symmetric-transfer error vs OpenCV's one-sided one).
    assert err_cg < 0.4 and abs(err_cg - err_cv) < 0.1 * err_cv, (err_cg, err_cv)
    # rms_error is the forward transfer error over all pairs, computed independently here.
    rms = np.sqrt(np.mean(np.sum((project(fit.dst_from_src, src) - dst) ** 2, axis=1)))
    assert fit.rms_error == pytest.approx(rms, rel=1e-9)


def test_degenerate_inputs_raise_typed_errors():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    collinear = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]])
    repeated = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for f in (cg.homography_from_4_points, lambda s, d: cg.find_homography(s, d)):
        with pytest.raises(errors.DegenerateGeometryError, match="collinear"):
            f(collinear, sq)
        with pytest.raises(errors.DegenerateGeometryError, match="collinear"):
            f(sq, collinear)
        with pytest.raises(errors.DegenerateGeometryError):
            f(repeated, sq)
        with pytest.raises(errors.NotEnoughPointsError):
            f(sq[:3], sq[:3])
        nan = sq.copy()
        nan[1, 0] = np.nan
        with pytest.raises(errors.InvalidArgumentError, match="src"):
            f(nan, sq)
        inf = sq.copy()
        inf[2, 1] = np.inf
        with pytest.raises(errors.InvalidArgumentError, match="dst"):
            f(sq, inf)
    line = np.c_[np.arange(20.0), 2 * np.arange(20.0) + 1]
    other = np.c_[np.arange(20.0) ** 2, np.arange(20.0)]
    with pytest.raises(errors.DegenerateGeometryError):
        cg.find_homography(line, other)
    with pytest.raises(errors.DegenerateGeometryError):
        cg.find_homography(other, line)
    # Robustly, every sample of collinear points is refused: no model at all.
    with pytest.raises(errors.NoConsensusError, match="non-degenerate"):
        cg.find_homography(other, line, method="ransac")
    with pytest.raises(errors.NotEnoughPointsError):
        cg.find_homography(sq[:3], sq[:3], method="ransac")


def test_boundary_shapes_dtypes_and_options():
    sq = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    with pytest.raises(errors.InvalidArgumentError, match=r"src.*\(N, 2\)"):
        cg.find_homography(np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(errors.InvalidArgumentError, match="dst"):
        cg.find_homography(sq, sq[:3])
    with pytest.raises(errors.InvalidArgumentError, match="src"):
        cg.find_homography(np.array([["a", "b"]] * 4), sq)
    with pytest.raises(errors.InvalidArgumentError, match="exactly 4"):
        cg.homography_from_4_points(np.r_[sq, [[5.0, 7.0]]], np.r_[sq, [[5.0, 7.0]]])
    with pytest.raises(errors.InvalidArgumentError, match="method"):
        cg.find_homography(sq, sq, method="magic")
    with pytest.raises(errors.InvalidArgumentError, match="ransac"):
        cg.find_homography(sq, sq, threshold=2.0)
    for kw, name in [
        ({"threshold": -1.0}, "threshold"),
        ({"threshold": np.nan}, "threshold"),
        ({"confidence": 1.0}, "confidence"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"max_iterations": -5}, "max_iterations"),
        ({"seed": -1}, "seed"),
    ]:
        with pytest.raises(errors.InvalidArgumentError, match=name):
            cg.find_homography(sq, sq, method="ransac", **kw)
    with pytest.raises(TypeError):
        cg.find_homography(sq, sq, "ransac")  # options are keyword-only
    # Integer and float32 inputs are accepted and converted.
    h = cg.homography_from_4_points(sq.astype(np.int32), (2 * sq).astype(np.float32))
    np.testing.assert_allclose(h, np.diag([2.0, 2.0, 1.0]), atol=1e-12)


def test_inputs_are_not_modified(rng):
    src = rng.uniform(0, 500, (50, 2))
    dst = project(H_TRUE, src)
    src0, dst0 = src.copy(), dst.copy()
    cg.find_homography(src, dst)
    cg.find_homography(src, dst, method="ransac")
    cg.apply_homography(H_TRUE, src)
    np.testing.assert_array_equal(src, src0)
    np.testing.assert_array_equal(dst, dst0)


def test_apply_homography_matches_opencv_and_flags_infinity(rng):
    pts = rng.uniform(0, 800, (100, 2))
    mapped, valid = cg.apply_homography(H_TRUE, pts)
    ref = cv2.perspectiveTransform(pts[None], H_TRUE)[0]
    # Both evaluate the same rational function in float64.
    np.testing.assert_allclose(mapped, ref, rtol=1e-12, atol=1e-9)
    assert valid.all() and mapped.dtype == np.float64 and valid.dtype == bool
    h = np.array([[1.0, 0, 0], [0, 1, 0], [1, 0, -2]])  # the line x = 2 maps to infinity
    mapped, valid = cg.apply_homography(h, [[2.0, 5.0], [1.0, 1.0]])
    assert not valid[0] and np.isnan(mapped[0]).all()
    assert valid[1] and mapped[1].tolist() == [-1.0, -1.0]
    with pytest.raises(errors.InvalidArgumentError, match="dst_from_src"):
        cg.apply_homography(np.zeros((3, 3)), pts)
    with pytest.raises(errors.InvalidArgumentError, match="dst_from_src"):
        cg.apply_homography(np.eye(2), pts)
    with pytest.raises(errors.InvalidArgumentError, match="points"):
        cg.apply_homography(H_TRUE, [[0.0, 1.0, 2.0]])
    # a NaN or infinite row is NaN and invalid like a point mapped to infinity
    mapped, valid = cg.apply_homography(H_TRUE, [[np.nan, 0.0], [np.inf, 0.0], [1.0, 1.0]])
    assert valid.tolist() == [False, False, True] and np.isnan(mapped[:2]).all()
