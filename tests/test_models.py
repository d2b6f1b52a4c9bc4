"""The camera kinds behind one interface: weak perspective, orthographic, affine, projective, pinhole."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom import errors
from test_models_support import K, P, project, rotation

R0 = rotation([0.3, -0.5, 0.2])
T0 = np.array([0.2, -0.3, 20.0])
K0 = K(900.0, 330.0, 250.0, fy=880.0, skew=1.5)


def cloud(rng, n=30, spread=1.0):
    return rng.uniform(-spread, spread, size=(n, 3))


def make_kinds():
    wp = camgeom.WeakPerspectiveCamera(K0, R0, T0, 20.5)
    return {
        "projective": camgeom.ProjectiveCamera(P(K0, R0, T0)),
        "weak_perspective": wp,
        "orthographic": camgeom.OrthographicCamera(100.0, 110.0, 320.0, 240.0, R0, T0),
        "affine": camgeom.AffineCamera.from_matrix(wp.matrix()),
        "pinhole": camgeom.PinholeCamera(camgeom.Intrinsics.from_matrix(K0), R=R0, T=T0),
        "pinhole_lens": camgeom.PinholeCamera(camgeom.Intrinsics.from_matrix(K0), distortion=LENS, R=R0, T=T0),
    }


LENS = [-0.2, 0.05, 0.001, -0.002, 0.01]


@pytest.mark.parametrize("kind", ["projective", "weak_perspective", "orthographic", "affine", "pinhole", "pinhole_lens"])
def test_shared_interface(kind, rng):
    """The suite every camera kind passes: same method names, projection agrees with its matrix
    (or, for a camera with a lens, which has none, with OpenCV's projectPoints)."""
    cam = make_kinds()[kind]
    assert cam.kind == kind.removesuffix("_lens")
    if kind == "pinhole_lens":
        cv2 = pytest.importorskip("cv2")
        X = cloud(rng)
        px, mask = cam.project(X)
        # OpenCV's projectPoints ignores K's skew: distort with K = I, then apply K0
        dn = cv2.projectPoints(X, cv2.Rodrigues(R0)[0], T0, np.eye(3), np.array(LENS))[0].reshape(-1, 2)
        ref = dn @ K0[:2, :2].T + K0[:2, 2]
        # 1e-9 px: both evaluate the same closed-form polynomial in float64 on pixels ~1e3
        np.testing.assert_allclose(px, ref, atol=1e-9, rtol=0)
        assert mask.all()
        with pytest.raises(errors.InvalidArgumentError, match="not a matrix camera"):
            cam.matrix()
        params = cam.parameters()
        assert list(params)[-5:] == ["k1", "k2", "p1", "p2", "k3"] and list(params.values())[-5:] == LENS
        np.testing.assert_allclose([params[n] for n in ("rx", "ry", "rz")], cam.rvec, atol=0, rtol=0)
        return
    X = cloud(rng)
    X_before = X.copy()
    px, mask = cam.project(X)
    np.testing.assert_array_equal(X, X_before)  # inputs are never modified
    assert px.shape == (30, 2) and px.dtype == np.float64
    assert mask.shape == (30,) and mask.dtype == np.bool_ and mask.all()
    M = cam.matrix()
    assert M.shape == (3, 4)
    # 1e-9 px: float64 rounding of a 3x4 product on pixel values ~1e3.
    np.testing.assert_allclose(project(M, X), px, atol=1e-9, rtol=0)
    params = cam.parameters()
    assert isinstance(params, dict) and len(params) >= 8
    assert all(np.isfinite(v) for v in params.values())
    # Lists and integer arrays are accepted like float64 arrays.
    np.testing.assert_allclose(cam.project(X.tolist())[0], px, atol=0, rtol=0)
    with pytest.raises(errors.InvalidArgumentError, match="points_world"):
        cam.project(np.zeros((3, 2)))
    # a NaN row is NaN and invalid; points far enough to overflow are invalid too, never an inf
    # flagged valid
    q, ok = cam.project(np.array([[0.0, np.nan, 1.0], [1e300, -1e300, 1e300], [1e308, 1e308, 1e308]]))
    assert np.isnan(q[0]).all() and not ok[0]
    assert np.array_equal(ok[1:], np.isfinite(q[1:]).all(axis=1))
    with pytest.raises(errors.InvalidArgumentError, match="points_world"):
        cam.project(np.array([["a", "b", "c"]]))


def test_weak_perspective_is_eq25_written_out(rng):
    cam = camgeom.WeakPerspectiveCamera(K0, R0, T0, 20.5)
    X = cloud(rng)
    fx, skew, cx, fy, cy = K0[0, 0], K0[0, 1], K0[0, 2], K0[1, 1], K0[1, 2]
    zbar = 20.5
    Xc = X @ R0[0] + T0[0]
    Yc = X @ R0[1] + T0[1]
    # Eq. 25 in the standard frame: u = fx Xc / Z̄ + skew Yc / Z̄ + cx, v = fy Yc / Z̄ + cy.
    u = fx * Xc / zbar + skew * Yc / zbar + cx
    v = fy * Yc / zbar + cy
    px, _ = cam.project(X)
    # 1e-10 px: the same arithmetic in a different order, on values ~1e3.
    np.testing.assert_allclose(px, np.stack([u, v], axis=1), atol=1e-10, rtol=0)
    # The chapter's frame (image plane at Z = -f: M_int with -fx, -fy, pose diag(-1,-1,1) (R, T))
    # gives the same pixels.
    F = np.diag([-1.0, -1.0, 1.0])
    Mint = np.array([[-fx, -skew, cx], [0, -fy, cy], [0, 0, 1]])
    Rc, Tc = F @ R0, F @ T0
    M_wp_chapter = Mint @ np.vstack([np.hstack([Rc[:2], Tc[:2, None]]), [0, 0, 0, zbar]])
    np.testing.assert_allclose(project(M_wp_chapter, X), px, atol=1e-10, rtol=0)


def test_weak_perspective_from_points_uses_the_centroid_depth(rng):
    X = cloud(rng)
    cam = camgeom.WeakPerspectiveCamera.from_points(K0, R0, T0, X)
    assert cam.z_bar == pytest.approx((R0 @ X.mean(axis=0) + T0)[2], rel=1e-14)


def test_weak_perspective_diagnostic(rng):
    """Relative depth range and the largest pixel difference from perspective, computed directly."""
    for spread in [0.1, 1.0, 5.0]:
        X = cloud(rng, spread=spread)
        cam = camgeom.WeakPerspectiveCamera.from_points(K0, R0, T0, X)
        d = cam.diagnose(X)
        Z = X @ R0[2] + T0[2]
        assert d["relative_depth_range"] == pytest.approx((Z.max() - Z.min()) / cam.z_bar, rel=1e-12)
        diff = np.linalg.norm(cam.project(X)[0] - project(P(K0, R0, T0), X), axis=1).max()
        assert d["max_pixel_difference"] == pytest.approx(diff, rel=1e-9)
    near = cloud(rng, spread=0.1)
    far = cloud(rng, spread=5.0)
    cn = camgeom.WeakPerspectiveCamera.from_points(K0, R0, T0, near)
    cf = camgeom.WeakPerspectiveCamera.from_points(K0, R0, T0, far)
    assert cn.diagnose(near)["max_pixel_difference"] < cf.diagnose(far)["max_pixel_difference"]
    behind = np.array([-25.0 * R0[2]])  # Z_c = -25 + 20 < 0
    assert np.isinf(cn.diagnose(behind)["max_pixel_difference"])


def test_affine_estimation_exact_on_exact_data(rng):
    A = np.array([[120.0, 5.0, -30.0], [-4.0, 118.0, 20.0]])
    b = np.array([320.0, 240.0])
    truth = camgeom.AffineCamera(A, b)
    X = cloud(rng, n=4)
    px, _ = truth.project(X)
    est = camgeom.AffineCamera.estimate(X, px)
    # 1e-10: a 4-point solve on entries ~1e2, condition ~10, float64.
    np.testing.assert_allclose(est.A, A, atol=1e-10, rtol=0)
    np.testing.assert_allclose(est.b, b, atol=1e-10, rtol=0)


def test_affine_estimation_is_least_squares_on_noisy_data(rng):
    A = np.array([[120.0, 5.0, -30.0], [-4.0, 118.0, 20.0]])
    b = np.array([320.0, 240.0])
    X = cloud(rng, n=100)
    px = X @ A.T + b + rng.normal(0, 0.5, size=(100, 2))
    est = camgeom.AffineCamera.estimate(X, px)
    # Independent least squares: numpy's lstsq on the 100 x 4 design matrix [X, 1].
    D = np.hstack([X, np.ones((100, 1))])
    sol, *_ = np.linalg.lstsq(D, px, rcond=None)
    # 1e-9: two float64 least-squares solvers on a well-conditioned system.
    np.testing.assert_allclose(est.A, sol[:3].T, atol=1e-9, rtol=0)
    np.testing.assert_allclose(est.b, sol[3], atol=1e-9, rtol=0)
    # and any perturbation of the answer increases the sum of squared residuals
    res = ((est.project(X)[0] - px) ** 2).sum()
    for _ in range(10):
        other = camgeom.AffineCamera(est.A + rng.normal(0, 1e-3, (2, 3)), est.b + rng.normal(0, 1e-3, 2))
        assert ((other.project(X)[0] - px) ** 2).sum() > res


def test_affine_estimation_errors(rng):
    X = cloud(rng, n=3)
    with pytest.raises(errors.NotEnoughPointsError):
        camgeom.AffineCamera.estimate(X, np.zeros((3, 2)))
    flat = np.hstack([rng.uniform(size=(10, 2)), np.zeros((10, 1))])
    with pytest.raises(errors.DegenerateGeometryError, match="coplanar"):
        camgeom.AffineCamera.estimate(flat, np.zeros((10, 2)))
    with pytest.raises(errors.InvalidArgumentError, match="pixels"):
        camgeom.AffineCamera.estimate(cloud(rng, n=5), np.zeros((4, 2)))
    with pytest.raises(errors.InvalidArgumentError, match="matrix"):
        camgeom.AffineCamera.from_matrix(P(K0, R0, T0))


def test_weak_perspective_estimation(rng):
    X = cloud(rng, n=12)
    truth = camgeom.WeakPerspectiveCamera.from_points(K0, R0, T0, X)
    px, _ = truth.project(X)
    est = camgeom.WeakPerspectiveCamera.estimate(K0, X, px)
    # Exact data: 1e-9 on R (unitless), 1e-8 on t and z_bar (world units ~20).
    np.testing.assert_allclose(est.R, R0, atol=1e-9, rtol=0)
    np.testing.assert_allclose(est.T, T0, atol=1e-8, rtol=0)
    assert est.z_bar == pytest.approx(truth.z_bar, abs=1e-8)
    # Noisy data: the fit is a local minimum of the pixel residuals (checked against
    # perturbations of its own parameters), and close to the truth.
    noisy = px + rng.normal(0, 0.3, size=px.shape)
    fit = camgeom.WeakPerspectiveCamera.estimate(K0, X, noisy)
    res = ((fit.project(X)[0] - noisy) ** 2).sum()
    for _ in range(10):
        dR = rotation(rng.normal(0, 1e-4, 3))
        other = camgeom.WeakPerspectiveCamera(K0, dR @ fit.R, fit.T + rng.normal(0, 1e-4, 3), fit.z_bar * (1 + rng.normal(0, 1e-5)))
        assert ((other.project(X)[0] - noisy) ** 2).sum() > res
    # 0.3 px noise on 12 points with Z̄/f ~ 0.02 world units per pixel: rotation to ~1e-2.
    assert np.abs(fit.R - R0).max() < 2e-2
    with pytest.raises(errors.InvalidArgumentError, match="K"):
        camgeom.WeakPerspectiveCamera.estimate(np.eye(3) * 2, X, px)


def test_constructor_errors():
    with pytest.raises(errors.InvalidArgumentError, match="z_bar"):
        camgeom.WeakPerspectiveCamera(K0, R0, T0, -1.0)
    with pytest.raises(errors.InvalidArgumentError, match="R"):
        camgeom.WeakPerspectiveCamera(K0, R0 * 2, T0, 1.0)
    with pytest.raises(errors.InvalidArgumentError, match="t"):
        camgeom.OrthographicCamera(1, 1, 0, 0, R0, [0, 0, np.inf])
    with pytest.raises(errors.InvalidArgumentError, match="mx"):
        camgeom.OrthographicCamera(0, 1, 0, 0, R0, T0)
    with pytest.raises(errors.DegenerateGeometryError):
        camgeom.ProjectiveCamera(np.hstack([np.zeros((3, 3)), np.ones((3, 1))]))
    with pytest.raises(errors.InvalidArgumentError, match="matrix"):
        camgeom.ProjectiveCamera(np.eye(3))


def test_projective_camera_masks_points_behind(rng):
    cam = camgeom.ProjectiveCamera.from_intrinsics_pose(K0, R0, T0)
    flipped = camgeom.ProjectiveCamera(-2.0 * cam.matrix())
    X = np.array([[0.0, 0.0, 0.0], -30.0 * R0[2]])
    for c in (cam, flipped):
        px, mask = c.project(X)
        assert mask.tolist() == [True, False]
        assert np.isnan(px[1]).all()


def test_weak_perspective_estimation_matches_scipy_least_squares(rng):
    """Independent optimiser: scipy's least_squares on (rotation vector, tx, ty, z_bar), started
    at the truth; camgeom's fit reaches the same minimum of the pixel residuals."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    X = cloud(rng, n=20)
    truth = camgeom.WeakPerspectiveCamera.from_points(K0, R0, T0, X)
    noisy = truth.project(X)[0] + rng.normal(0, 0.5, size=(20, 2))

    def residuals(q):
        R = Rotation.from_rotvec(q[:3]).as_matrix()
        Xc = X @ R.T
        x = (Xc[:, 0] + q[3]) / q[5]
        y = (Xc[:, 1] + q[4]) / q[5]
        u = K0[0, 0] * x + K0[0, 1] * y + K0[0, 2]
        v = K0[1, 1] * y + K0[1, 2]
        return np.concatenate([u - noisy[:, 0], v - noisy[:, 1]])

    q0 = np.concatenate([Rotation.from_matrix(R0).as_rotvec(), T0[:2], [truth.z_bar]])
    ref = least_squares(residuals, q0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    fit = camgeom.WeakPerspectiveCamera.estimate(K0, X, noisy)
    ours = ((fit.project(X)[0] - noisy) ** 2).sum()
    # 1e-9 relative: both optimisers stop at the same minimum, to their stopping tolerances.
    assert ours <= (ref.fun**2).sum() * (1 + 1e-9)
    # The minimiser itself is flat along z_bar to ~1e-10 relative (measured <= 6e-10).
    np.testing.assert_allclose(fit.z_bar, ref.x[5], rtol=1e-8)
