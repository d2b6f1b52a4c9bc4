"""Rigid3 (`b_from_a`, p_b = R p_a + T): construction, inverse (Eq. 15), composition, centre,
look-at, and agreement with OpenCV's rvec/tvec conventions.

Tolerances: each operation is a handful of products of unit-scale rotations with coordinates of
size <= ~100, so results agree with numpy to ~1e-13; 1e-12 leaves a margin and is still ~1e10 times
smaller than any convention error (transposed R, wrong sign of T).
"""

from __future__ import annotations

import camgeom
import cv2
import numpy as np
import pytest
from camgeom import InvalidArgumentError, Rigid3
from scipy.spatial.transform import Rotation

TOL = 1e-12  # see module docstring


@pytest.fixture
def pose(rng):
    R = Rotation.from_rotvec([0.3, -1.2, 0.7]).as_matrix()
    return Rigid3(R, [1.0, -2.0, 30.0]), R, np.array([1.0, -2.0, 30.0])


def test_properties_and_apply(pose, rng):
    p, R, T = pose
    np.testing.assert_array_equal(p.R, R)
    np.testing.assert_array_equal(p.T, T)
    pts = rng.uniform(-100, 100, (1000, 3))
    np.testing.assert_allclose(p.apply(pts), pts @ R.T + T, rtol=0, atol=TOL)
    np.testing.assert_allclose(p.matrix(), np.hstack([R, T[:, None]]), rtol=0, atol=0)
    # Properties are copies: changing them changes nothing.
    r = p.R
    r[0, 0] = 5.0
    np.testing.assert_array_equal(p.R, R)
    assert p.apply(np.zeros((0, 3))).shape == (0, 3)


def test_inverse_composition_and_centre(pose, rng):
    p, R, T = pose
    inv = p.inverse()
    np.testing.assert_allclose(inv.R, R.T, atol=TOL)
    np.testing.assert_allclose(inv.T, -R.T @ T, atol=TOL)  # Eq. 15
    np.testing.assert_allclose(p.center, -R.T @ T, atol=TOL)
    np.testing.assert_allclose(p.apply(p.center[None]), [[0, 0, 0]], atol=TOL)
    q = Rigid3.from_rvec_tvec([0.1, 0.2, -0.3], [4.0, 5.0, 6.0])
    pts = rng.uniform(-10, 10, (50, 3))
    np.testing.assert_allclose((p @ q).apply(pts), p.apply(q.apply(pts)), atol=TOL)
    np.testing.assert_allclose(p.compose(q).matrix(), (p @ q).matrix(), atol=0)
    np.testing.assert_allclose((p @ inv).matrix(), Rigid3.identity().matrix(), atol=TOL)


def test_composition_matches_cv2_composeRT(pose):
    p, R, T = pose
    q = Rigid3.from_rvec_tvec([0.1, 0.2, -0.3], [4.0, 5.0, 6.0])
    # cv2.composeRT(rvec1, tvec1, rvec2, tvec2) applies 1 first, then 2: that is q then p.
    rv, tv = cv2.composeRT(q.rvec, q.T, p.rvec, p.T)[:2]
    np.testing.assert_allclose((p @ q).rvec, rv.ravel(), atol=TOL)
    np.testing.assert_allclose((p @ q).T, tv.ravel(), atol=TOL)


def test_from_rvec_tvec_matches_cv2_rodrigues():
    rv, tv = np.array([0.4, -0.1, 2.0]), np.array([0.5, 0.1, 3.0])
    p = Rigid3.from_rvec_tvec(rv, tv.reshape(3, 1))
    np.testing.assert_allclose(p.R, cv2.Rodrigues(rv)[0], atol=TOL)
    np.testing.assert_allclose(p.rvec, rv, atol=TOL)
    # The same pose projects like cv2.projectPoints with an identity K and no distortion.
    pts = np.array([[0.1, 0.2, 1.0], [-1.0, 0.5, 4.0]])
    ref = cv2.projectPoints(pts, rv, tv, np.eye(3), None)[0].reshape(-1, 2)
    cam = p.apply(pts)
    np.testing.assert_allclose(cam[:, :2] / cam[:, 2:], ref, atol=TOL)


def test_look_at():
    eye, target = np.array([-5.0, 0.0, 1.0]), np.array([3.0, 0.0, 1.0])
    p = Rigid3.look_at(eye, target, [0.0, 0.0, 3.0])  # world Z up, looking along +X
    camgeom.check_rotation(p.R)
    np.testing.assert_allclose(p.center, eye, atol=TOL)
    np.testing.assert_allclose(p.apply(target[None]), [[0, 0, 8]], atol=TOL)
    # Camera X right (world -Y when looking along +X with Z up), Y down (world -Z), Z forward (+X).
    np.testing.assert_allclose(p.R, [[0, -1, 0], [0, 0, -1], [1, 0, 0]], atol=TOL)
    # "up" need not be orthogonal to the view: a tilted camera keeps the world's up upwards.
    tilted = Rigid3.look_at([0.0, 0.0, 10.0], [5.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    above = tilted.apply(np.array([[5.0, 0.0, 1.0]]))[0]
    assert above[1] < 0  # above the target: above the image centre (negative camera Y)


def test_look_at_degenerate():
    with pytest.raises(InvalidArgumentError, match="^target: expected a point different from eye"):
        Rigid3.look_at([1, 2, 3], [1, 2, 3], [0, 0, 1])
    with pytest.raises(InvalidArgumentError, match="^up: expected a direction not parallel"):
        Rigid3.look_at([0, 0, 0], [0, 0, 5], [0, 0, -2])
    with pytest.raises(InvalidArgumentError, match="^eye: "):
        Rigid3.look_at([np.nan, 0, 0], [0, 0, 5], [0, 1, 0])


def test_bad_arguments():
    with pytest.raises(InvalidArgumentError, match=r"^R: expected a rotation matrix .*det R = -1"):
        Rigid3(np.diag([1.0, 1.0, -1.0]), [0, 0, 0])
    with pytest.raises(InvalidArgumentError, match=r"^R: expected an array of shape \(3, 3\)"):
        Rigid3(np.eye(4), [0, 0, 0])
    with pytest.raises(InvalidArgumentError, match="^T: expected 3 values"):
        Rigid3(np.eye(3), [0, 0])
    with pytest.raises(InvalidArgumentError, match="^T: expected finite"):
        Rigid3(np.eye(3), [0, np.inf, 0])
    p = Rigid3.identity()
    with pytest.raises(InvalidArgumentError, match=r"^points: expected an array of shape \(N, 3\)"):
        p.apply(np.zeros((4, 2)))
    with pytest.raises(InvalidArgumentError, match="^points: expected finite coordinates, row 1"):
        p.apply([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    with pytest.raises(TypeError):
        p @ 3  # noqa: B018 (the operator itself is under test)


def test_inputs_not_modified_and_repr(pose, rng):
    p, R, T = pose
    pts = rng.normal(size=(20, 3))
    copy = pts.copy()
    p.apply(pts)
    np.testing.assert_array_equal(pts, copy)
    Rc, Tc = R.copy(), T.copy()
    Rigid3(R, T)
    np.testing.assert_array_equal(R, Rc)
    np.testing.assert_array_equal(T, Tc)
    text = repr(Rigid3.from_rvec_tvec([0, 0, 0], [1, 2, 3]))
    assert text == "Rigid3(R=[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], T=[1.0, 2.0, 3.0])"
