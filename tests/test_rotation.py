"""Rotations: chapter angles, the 12 Euler orders, rotation vectors, quaternions, nearest rotation.

Cross-checked against scipy.spatial.transform.Rotation and cv2.Rodrigues (independent
implementations). Tolerances: conversions are a few dozen flops on unit-scale numbers, so they agree
to ~1e-15; 1e-12 leaves room for the different formulas used, and is still far below any error a
wrong convention (sign, order, transpose) would make (~1e-1).
"""

from __future__ import annotations

import warnings

import camgeom
import cv2
import numpy as np
import pytest
from camgeom import InvalidArgumentError
from scipy.spatial.transform import Rotation

TAIT_BRYAN = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"]
PROPER = ["xyx", "xzx", "yxy", "yzy", "zxz", "zyz"]
ORDERS = TAIT_BRYAN + PROPER
ALL_SEQS = ORDERS + [s.upper() for s in ORDERS]
TOL = 1e-12  # see module docstring


def wrapped(a):
    """Angle differences wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(a)))


def random_angles(rng, seq, n):
    a = rng.uniform(-np.pi, np.pi, (n, 3))
    if seq[0].lower() == seq[2].lower():
        a[:, 1] = rng.uniform(0.0, np.pi, n)
    else:
        a[:, 1] = rng.uniform(-np.pi / 2, np.pi / 2, n)
    return a


def chapter_matrix(alpha, beta, gamma):
    """The chapter's Eq. 16 written out with its own matrices (independent of camgeom)."""
    ca, sa, cb, sb, cg, sg = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    r_gamma = np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    r_beta = np.array([[cb, 0, -sb], [0, 1, 0], [sb, 0, cb]])
    r_alpha = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    return r_alpha @ r_beta @ r_gamma


# --- chapter angles -----------------------------------------------------------------------------


def test_chapter_matrix_is_the_product_of_eq16_not_the_printed_eq17():
    a, b, g = 0.4, -0.9, 2.2
    R = camgeom.matrix_from_chapter_angles([a, b, g])
    np.testing.assert_allclose(R, chapter_matrix(a, b, g), rtol=0, atol=TOL)
    assert R[2, 2] == pytest.approx(np.cos(a) * np.cos(b), abs=TOL)
    # The misprinted r33 = cos(alpha) cos(gamma) would be visibly different here.
    assert abs(R[2, 2] - np.cos(a) * np.cos(g)) > 0.1
    # The chapter's R is scipy's intrinsic XYZ with (alpha, -beta, gamma).
    np.testing.assert_allclose(R, Rotation.from_euler("XYZ", [a, -b, g]).as_matrix(), rtol=0, atol=TOL)


def test_chapter_angles_round_trip_over_the_whole_range():
    # A grid including the ends of each range, plus random interior points.
    grid = np.linspace(-np.pi, np.pi, 13)
    beta = np.linspace(-np.pi / 2, np.pi / 2, 13)[1:-1]
    angles = np.array(np.meshgrid(grid, beta, grid, indexing="ij")).reshape(3, -1).T
    angles = np.vstack([angles, np.random.default_rng(7).uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi], (5000, 3))])
    R = camgeom.matrix_from_chapter_angles(angles)
    assert R.shape == (len(angles), 3, 3)
    back = camgeom.chapter_angles_from_matrix(R)
    # Angles are determined to ~1e-16 / cos(beta): 1e-9 for cos(beta) >= 1e-6 (all of these).
    assert np.all(np.abs(wrapped(back - angles)) <= 1e-9)
    np.testing.assert_allclose(camgeom.matrix_from_chapter_angles(back), R, rtol=0, atol=TOL)


@pytest.mark.parametrize("beta", [np.pi / 2, -np.pi / 2, np.pi / 2 - 1e-9, -np.pi / 2 + 1e-13])
def test_chapter_angles_at_and_near_gimbal_lock(beta):
    R = camgeom.matrix_from_chapter_angles([0.8, beta, -0.5])
    a, b, g = camgeom.chapter_angles_from_matrix(R)
    assert abs(b) <= np.pi / 2
    np.testing.assert_allclose(camgeom.matrix_from_chapter_angles([a, b, g]), R, rtol=0, atol=TOL)
    if abs(np.cos(beta)) < 1e-14:  # camgeom's lock threshold (~100 eps)
        assert a == 0.0  # the documented choice at gimbal lock


# --- Euler orders -------------------------------------------------------------------------------


@pytest.mark.parametrize("seq", ALL_SEQS)
def test_euler_matches_scipy(seq, rng):
    angles = random_angles(rng, seq, 200)
    R = camgeom.matrix_from_euler(seq, angles)
    np.testing.assert_allclose(R, Rotation.from_euler(seq, angles).as_matrix(), rtol=0, atol=TOL)
    back = camgeom.euler_from_matrix(seq, R)
    np.testing.assert_allclose(back, Rotation.from_matrix(R).as_euler(seq), rtol=0, atol=1e-9)
    # Random angles stay away from gimbal lock (probability of |cos b| < 1e-6 is ~1e-6), where
    # angles are determined to ~1e-16 / distance to lock.
    assert np.all(np.abs(wrapped(back - angles)) <= 1e-9)
    one = camgeom.euler_from_matrix(seq, R[0])
    assert one.shape == (3,)
    np.testing.assert_array_equal(one, back[0])


@pytest.mark.parametrize("seq", ALL_SEQS)
def test_euler_gimbal_lock_matches_scipy(seq):
    proper = seq[0].lower() == seq[2].lower()
    for mid in [0.0, np.pi] if proper else [np.pi / 2, -np.pi / 2]:
        R = camgeom.matrix_from_euler(seq, [0.7, mid, -0.4])
        ang = camgeom.euler_from_matrix(seq, R)
        assert ang[2] == 0.0
        np.testing.assert_allclose(camgeom.matrix_from_euler(seq, ang), R, rtol=0, atol=TOL)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # scipy warns about gimbal lock
            ref = Rotation.from_matrix(R).as_euler(seq)
        np.testing.assert_allclose(wrapped(ang - ref), 0.0, atol=1e-9)


def test_lowercase_is_extrinsic_uppercase_intrinsic():
    a = [0.3, -0.2, 1.1]
    rx = Rotation.from_rotvec([a[0], 0, 0]).as_matrix()
    ry = Rotation.from_rotvec([0, a[1], 0]).as_matrix()
    rz = Rotation.from_rotvec([0, 0, a[2]]).as_matrix()
    np.testing.assert_allclose(camgeom.matrix_from_euler("xyz", a), rz @ ry @ rx, atol=TOL)
    np.testing.assert_allclose(camgeom.matrix_from_euler("XYZ", a), rx @ ry @ rz, atol=TOL)


@pytest.mark.parametrize("seq", ["xy", "xyzx", "xYz", "xxy", "abc", ""])
def test_bad_sequence_names_the_argument(seq):
    with pytest.raises(InvalidArgumentError, match="^seq: expected three axis letters"):
        camgeom.matrix_from_euler(seq, [0.0, 0.0, 0.0])


# --- rotation vectors ---------------------------------------------------------------------------


def test_rvec_matches_scipy_and_opencv(rng):
    axes = rng.normal(size=(500, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    # Angles from 0 to pi, with both ends and their neighbourhoods.
    t = np.concatenate([rng.uniform(0, np.pi, 490), [0.0, 1e-12, 1e-7, 1e-4, np.pi - 1e-4, np.pi - 1e-7, np.pi - 1e-10, np.pi, np.pi, np.pi]])
    rv = axes * t[:, None]
    R = camgeom.matrix_from_rvec(rv)
    np.testing.assert_allclose(R, Rotation.from_rotvec(rv).as_matrix(), rtol=0, atol=TOL)
    for i in range(0, 500, 37):
        np.testing.assert_allclose(R[i], cv2.Rodrigues(rv[i])[0], rtol=0, atol=TOL)
    back = camgeom.rvec_from_matrix(R)
    np.testing.assert_allclose(camgeom.matrix_from_rvec(back), R, rtol=0, atol=TOL)
    # Unique for angles below pi; conditioning ~1e-16 / (pi - angle) near pi.
    away = t < np.pi - 1e-4
    np.testing.assert_allclose(back[away], rv[away], rtol=0, atol=TOL)
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), t, rtol=0, atol=1e-9)


def test_rvec_at_exactly_pi_is_canonical():
    back = camgeom.rvec_from_matrix(np.diag([-1.0, -1.0, 1.0]))
    np.testing.assert_array_equal(back, [0.0, 0.0, np.pi])
    back = camgeom.rvec_from_matrix(np.diag([-1.0, 1.0, -1.0]))
    np.testing.assert_array_equal(back, [0.0, np.pi, 0.0])


# --- quaternions --------------------------------------------------------------------------------


def test_quaternions_match_scipy_q_and_minus_q(rng):
    q = rng.normal(size=(1000, 4)) * rng.uniform(0.01, 100.0, (1000, 1))  # not normalised
    R = camgeom.matrix_from_quat_xyzw(q)
    np.testing.assert_allclose(R, Rotation.from_quat(q).as_matrix(), rtol=0, atol=TOL)
    np.testing.assert_array_equal(camgeom.matrix_from_quat_xyzw(-q), R)
    back = camgeom.quat_xyzw_from_matrix(R)
    assert np.all(back[:, 3] >= 0)
    np.testing.assert_allclose(back, Rotation.from_matrix(R).as_quat(canonical=True), rtol=0, atol=TOL)
    unit = q / np.linalg.norm(q, axis=1, keepdims=True) * np.sign(q[:, 3:])
    np.testing.assert_allclose(back, unit, rtol=0, atol=TOL)


def test_quaternion_half_turn_sign_is_canonical():
    # w = 0: the first non-zero of x, y, z is positive (scipy's canonical form).
    q = camgeom.quat_xyzw_from_matrix(np.diag([-1.0, -1.0, 1.0]))
    np.testing.assert_array_equal(q, [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_allclose(q, Rotation.from_matrix(np.diag([-1.0, -1.0, 1.0])).as_quat(canonical=True), atol=0)


def test_zero_quaternion_is_refused():
    with pytest.raises(InvalidArgumentError, match="^quat: expected a non-zero quaternion"):
        camgeom.matrix_from_quat_xyzw([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(InvalidArgumentError, match=r"^quat\[1\]: expected a non-zero"):
        camgeom.matrix_from_quat_xyzw([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])


# --- nearest rotation ---------------------------------------------------------------------------


def test_nearest_rotation_is_the_closest(rng):
    R = Rotation.random(50, random_state=3).as_matrix()
    noisy = R + rng.normal(scale=1e-2, size=R.shape)
    fixed = camgeom.nearest_rotation(noisy)
    camgeom.check_rotation(fixed)
    # Independent: SVD with numpy, det fixed on the smallest singular direction.
    U, _, Vt = np.linalg.svd(noisy)
    D = np.ones((50, 3))
    D[:, 2] = np.sign(np.linalg.det(U @ Vt))
    np.testing.assert_allclose(fixed, (U * D[:, None, :]) @ Vt, rtol=0, atol=TOL)
    # And no nearby rotation is closer.
    dist = np.linalg.norm(fixed - noisy, axis=(1, 2))
    for eps in [1e-3, -1e-3]:
        bumped = fixed @ Rotation.from_rotvec([eps, 0.5 * eps, -eps]).as_matrix()
        assert np.all(np.linalg.norm(bumped - noisy, axis=(1, 2)) > dist)


def test_nearest_rotation_of_rank_one_is_degenerate():
    with pytest.raises(camgeom.DegenerateGeometryError, match="M"):
        camgeom.nearest_rotation(np.ones((3, 3)))


# --- the boundary -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "func", [camgeom.chapter_angles_from_matrix, camgeom.rvec_from_matrix, camgeom.quat_xyzw_from_matrix, lambda R: camgeom.euler_from_matrix("xyz", R)]
)
def test_non_rotation_is_refused_naming_the_argument(func):
    with pytest.raises(InvalidArgumentError, match=r"^R: expected a rotation matrix .* det R = -1"):
        func(np.diag([1.0, 1.0, -1.0]))
    stack = np.stack([np.eye(3), np.eye(3) * 1.1])
    with pytest.raises(InvalidArgumentError, match=r"^R\[1\]: expected a rotation matrix .*2\.100e-1"):
        func(stack)
    with pytest.raises(InvalidArgumentError, match="^R: expected an array of shape"):
        func(np.eye(4))
    with pytest.raises(InvalidArgumentError, match="^R: expected finite"):
        func(np.full((3, 3), np.nan))
    with pytest.raises(InvalidArgumentError, match="^R: expected an array of real numbers"):
        func(np.array([["a"] * 3] * 3))


def test_check_rotation():
    camgeom.check_rotation(np.round(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix(), 7))
    with pytest.raises(InvalidArgumentError, match="^cam_R: "):
        camgeom.check_rotation(np.eye(3) * 2, name="cam_R")


@pytest.mark.parametrize(
    "func,arg,good",
    [
        (camgeom.matrix_from_rvec, "rvec", [0.1, 0.2, 0.3]),
        (camgeom.matrix_from_chapter_angles, "angles", [0.1, 0.2, 0.3]),
        (camgeom.matrix_from_quat_xyzw, "quat", [0.1, 0.2, 0.3, 0.9]),
    ],
)
def test_vector_inputs(func, arg, good):
    n = len(good)
    with pytest.raises(InvalidArgumentError, match=f"^{arg}: expected an array of shape \\({n},\\) or \\(N, {n}\\)"):
        func(np.zeros(n + 1))
    with pytest.raises(InvalidArgumentError, match=f"^{arg}: expected finite"):
        func([np.inf] + good[1:])
    # int input is accepted and converted; a stack of zero rows gives an empty stack.
    assert func(np.ones(n, dtype=np.int32)).shape == (3, 3)
    assert func(np.zeros((0, n))).shape == (0, 3, 3)


def test_inputs_are_not_modified(rng):
    R = Rotation.random(10, random_state=1).as_matrix()
    R_copy = R.copy()
    rv = rng.normal(size=(10, 3))
    rv_copy = rv.copy()
    q = rng.normal(size=(10, 4))
    q_copy = q.copy()
    noisy = R + 1e-3
    noisy_copy = noisy.copy()
    for seq in ["xyz", "ZYZ"]:
        camgeom.euler_from_matrix(seq, R)
        camgeom.matrix_from_euler(seq, rv)
    camgeom.rvec_from_matrix(R)
    camgeom.quat_xyzw_from_matrix(R)
    camgeom.chapter_angles_from_matrix(R)
    camgeom.matrix_from_rvec(rv)
    camgeom.matrix_from_chapter_angles(rv)
    camgeom.matrix_from_quat_xyzw(q)
    camgeom.nearest_rotation(noisy)
    np.testing.assert_array_equal(R, R_copy)
    np.testing.assert_array_equal(rv, rv_copy)
    np.testing.assert_array_equal(q, q_copy)
    np.testing.assert_array_equal(noisy, noisy_copy)


def test_non_contiguous_and_float32_inputs():
    R = Rotation.random(4, random_state=2).as_matrix()
    view = np.asfortranarray(R)[::2]
    np.testing.assert_allclose(camgeom.rvec_from_matrix(view), Rotation.from_matrix(R[::2]).as_rotvec(), atol=TOL)
    rv32 = np.array([0.1, 0.2, 0.3], dtype=np.float32)
    np.testing.assert_allclose(camgeom.matrix_from_rvec(rv32), Rotation.from_rotvec(rv32.astype(np.float64)).as_matrix(), atol=TOL)
