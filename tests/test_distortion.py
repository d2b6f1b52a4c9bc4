"""Distortion models: directions, Newton undistortion to full precision, OpenCV cross-checks."""

import math

import cv2
import numpy as np
import pytest
from camgeom import Distortion, Intrinsics, InvalidArgumentError, PinholeCamera


def image_grid(width, height):
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    return np.column_stack([u.ravel(), v.ravel()])


def test_brown_conrady_matches_cv2_on_normalised_points(rng):
    coeffs = [-0.25, 0.12, -0.0011, 0.0007, -0.03, 0.05, 0.01, -0.002]
    d = Distortion.brown_conrady(coeffs)
    assert d.model == "brown_conrady" and d.closed_form_direction == "ideal_to_distorted"
    p = rng.uniform(-0.7, 0.7, (1000, 2))
    got, ok = d.distorted_from_ideal(p)
    ref, _ = cv2.projectPoints(np.column_stack([p, np.ones(len(p))]), np.zeros(3), np.zeros(3), np.eye(3), np.array(coeffs))
    # the same polynomial evaluated in float64 at values ~1: rounding ~1e-16
    assert ok.all() and np.abs(got - ref.reshape(-1, 2)).max() < 1e-14


def test_chapter_radial_is_eq4_distorted_to_corrected(rng):
    k1, k2 = -0.3, 0.1
    d = Distortion.chapter_radial(k1, k2)
    assert d.model == "chapter_radial" and d.closed_form_direction == "distorted_to_ideal"
    np.testing.assert_array_equal(d.coefficients, [k1, k2])
    xd = rng.uniform(-0.6, 0.6, (500, 2))
    r2 = (xd**2).sum(1, keepdims=True)
    corrected, ok = d.ideal_from_distorted(xd)
    # Eq. 4 written out in numpy: the same few products, rounding only
    np.testing.assert_allclose(corrected, xd * (1 + k1 * r2 + k2 * r2**2), rtol=0, atol=1e-15)
    back, ok2 = d.distorted_from_ideal(corrected)
    # Newton inversion of Eq. 4 converges to rounding level
    assert ok.all() and ok2.all() and np.abs(back - xd).max() < 1e-14


@pytest.mark.parametrize("coeffs", [[-0.3, 0.1, 0, 0], [-0.3, 0.1, 0.001, -0.002, 0.02], [-0.25, 0.12, -0.0011, 0.0007, -0.03, 0.05, 0.01, -0.002]])
def test_undistortion_round_trip(rng, coeffs):
    d = Distortion.brown_conrady(coeffs)
    p = rng.uniform(-0.6, 0.6, (5000, 2))
    dist, _ = d.distorted_from_ideal(p)
    back, ok = d.ideal_from_distorted(dist)
    # Newton to rounding level: errors are a few ulps of values ~1
    assert ok.all() and np.abs(back - p).max() < 1e-14


STRONG = dict(f=1000.0, size=(1280, 720), coeffs=np.array([-0.3, 0.1, 0.0, 0.0]))


def strong_camera():
    f, (w, h) = STRONG["f"], STRONG["size"]
    k = Intrinsics(f, f, (w - 1) / 2, (h - 1) / 2)
    return k, PinholeCamera(k, distortion=STRONG["coeffs"])


def test_strong_barrel_ideal_grid_is_recovered_to_1e9_px():
    """The must-hold case: k1 = -0.3, k2 = 0.1, f = 1000, a 1280x720 grid of ideal pixels."""
    k, cam = strong_camera()
    ideal_px = image_grid(*STRONG["size"])
    ideal_n = k.normalized_from_pixel(ideal_px)
    # distorted observations of the ideal grid, computed by OpenCV (an independent forward model)
    observed = cv2.projectPoints(np.column_stack([ideal_n, np.ones(len(ideal_n))]), np.zeros(3), np.zeros(3), k.K, STRONG["coeffs"])[0].reshape(-1, 2)
    rays, ok = cam.rays(observed)
    err = np.abs(k.pixel_from_normalized(rays[:, :2]) - ideal_px).max()
    assert ok.all()
    # the must-hold bound; Newton reaches ~1e-12 px (rounding of pixel values ~1e3)
    assert err <= 1e-9, err


def test_strong_barrel_every_image_pixel_undistorts_exactly_and_opencv_default_does_not():
    """Every pixel of the 1280x720 distorted image as an observation."""
    k, cam = strong_camera()
    observed = image_grid(*STRONG["size"])
    rays, ok = cam.rays(observed)
    assert ok.all()
    # certify the answer with OpenCV's forward model: distorting it back must give the pixel
    back = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), k.K, STRONG["coeffs"])[0].reshape(-1, 2)
    residual = np.abs(back - observed).max()
    # the distortion's Jacobian is >= ~0.6 here, so the error in ideal pixels is <= ~2x this
    assert residual <= 5e-10, residual
    cv_n = cv2.undistortPoints(observed.reshape(-1, 1, 2), k.K, STRONG["coeffs"]).reshape(-1, 2)
    cv_err = np.linalg.norm(k.pixel_from_normalized(cv_n) - k.pixel_from_normalized(rays[:, :2]), axis=1)
    # OpenCV's default (5 fixed-point iterations, no convergence check) misses by up to
    # ~0.24 px in the corners here (measured; 1e-12 px is camgeom's own residual)
    assert cv_err.max() > 0.1, cv_err.max()


def test_points_without_a_preimage_are_nan_and_flagged():
    # r (1 - 0.3 r^2) is at most 2 / (3 sqrt(0.9)) ~ 0.703: a distorted radius of 0.8 was not
    # imaged by this lens, and Newton must say so rather than return the nearest stationary point
    d = Distortion.brown_conrady([-0.3, 0.0, 0.0, 0.0])
    out, ok = d.ideal_from_distorted(np.array([[0.8, 0.0], [0.0, 0.9], [0.3, 0.2]]))
    assert ok.tolist() == [False, False, True]
    assert np.isnan(out[:2]).all() and np.isfinite(out[2]).all()
    # an ideal radius of 1.5 lies beyond the fold (r = 1/sqrt(0.9)), where the polynomial wraps
    # round onto the distorted point of r ~ 0.533: the forward map flags it, and that distorted
    # point inverts to the root inside the fold
    far, fok = d.distorted_from_ideal(np.array([[1.5, 0.0]]))
    assert not fok[0] and np.isnan(far).all()
    wrapped = np.array([[1.5 * (1 - 0.3 * 1.5**2), 0.0]])
    back, ok = d.ideal_from_distorted(wrapped)
    assert ok[0] and 0 < back[0, 0] < 1 / math.sqrt(0.9)
    np.testing.assert_allclose(d.distorted_from_ideal(back)[0], wrapped, atol=1e-15)


def test_none_is_the_identity(rng):
    d = Distortion.none()
    p = rng.uniform(-1, 1, (10, 2))
    np.testing.assert_array_equal(d.distorted_from_ideal(p)[0], p)
    np.testing.assert_array_equal(d.ideal_from_distorted(p)[0], p)
    assert d.coefficients.shape == (0,) and repr(d) == "Distortion.none()"


@pytest.mark.parametrize(
    "bad, match",
    [
        ([0.1, 0.2, 0.3], "coefficients: expected a vector of 4 or 5 or 8 or 12 or 14 values, got shape"),
        ([0.1] * 6, "coefficients: expected a vector of 4 or 5 or 8 or 12 or 14 values"),
        ([0.1, math.nan, 0, 0], "coefficients: expected finite values"),
        ([[0.1, 0.2], [0.0, 0.0]], "coefficients: expected a vector"),
        (["a", "b", "c", "d"], "coefficients: expected an array of real numbers"),
    ],
)
def test_bad_coefficients_are_refused(bad, match):
    with pytest.raises(InvalidArgumentError, match=match):
        Distortion.brown_conrady(bad)


def test_bad_parameters_and_points_are_refused():
    with pytest.raises(InvalidArgumentError, match="^k1: "):
        Distortion.chapter_radial(math.inf, 0.0)
    d = Distortion.brown_conrady([-0.3, 0.1, 0, 0])
    with pytest.raises(InvalidArgumentError, match=r"points: expected an array of shape \(N, 2\)"):
        d.ideal_from_distorted(np.zeros((3, 3)))
    out, ok = d.distorted_from_ideal(np.array([[0.0, 0.0], [math.nan, 0.0]]))
    assert ok.tolist() == [True, False] and np.isnan(out[1]).all()
    with pytest.raises(InvalidArgumentError, match="^distortion: "):
        PinholeCamera(Intrinsics(1.0, 1.0, 0.0, 0.0), distortion=[0.1, 0.2])


def test_inputs_are_not_modified(rng):
    d = Distortion.brown_conrady([-0.3, 0.1, 0.001, 0.002, 0.01])
    p = rng.uniform(-0.5, 0.5, (100, 2))
    c = np.array([-0.3, 0.1, 0.001, 0.002, 0.01])
    before, cbefore = p.copy(), c.copy()
    d.ideal_from_distorted(p)
    d.distorted_from_ideal(p)
    Distortion.brown_conrady(c)
    np.testing.assert_array_equal(p, before)
    np.testing.assert_array_equal(c, cbefore)


def test_equality_and_repr():
    a = Distortion.brown_conrady([-0.3, 0.1, 0.0, 0.0, 0.01])
    assert a == Distortion.brown_conrady(np.array([-0.3, 0.1, 0.0, 0.0, 0.01]))
    assert a != Distortion.brown_conrady([-0.3, 0.1, 0.0, 0.0])
    assert hash(a) == hash(Distortion.brown_conrady([-0.3, 0.1, 0.0, 0.0, 0.01]))
    assert repr(a) == "Distortion.brown_conrady([-0.3, 0.1, 0.0, 0.0, 0.01])"
    assert repr(Distortion.chapter_radial(-0.1, 0.02)) == "Distortion.chapter_radial(k1=-0.1, k2=0.02)"
