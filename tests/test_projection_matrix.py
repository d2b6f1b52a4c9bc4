"""The projection matrix M = K [R | T] (Eq. 21-23), its decomposition at any non-zero scale, and
the chapter's ten parameters.

Tolerances: decomposition is a 3x3 Householder QR (backward stable), so K, R and T come back to
~1e-15 relative; the issue asks for 1e-9 (relative to the size of each quantity: focal lengths
~1e3 px, R entries ~1, T ~1-10), which these tests use.
"""

from __future__ import annotations

import camgeom
import cv2
import numpy as np
import pytest
from camgeom import ChapterParameters, DegenerateGeometryError, InvalidArgumentError
from scipy.spatial.transform import Rotation

K = np.array([[812.5, 1.5, 640.3], [0.0, 790.25, 355.7], [0.0, 0.0, 1.0]])
R = Rotation.from_rotvec([0.4, -1.1, 2.5]).as_matrix()
T = np.array([0.3, -0.2, 4.0])
D = np.diag([-1.0, -1.0, 1.0])


def assert_recovered(Kd, Rd, Td):
    np.testing.assert_allclose(Kd, K, rtol=0, atol=1e-9 * K[0, 0])
    np.testing.assert_allclose(Rd, R, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Td, T, rtol=0, atol=1e-9 * np.abs(T).max())


def test_projection_matrix_projects_like_opencv(rng):
    P = camgeom.projection_matrix(K, R, T)
    np.testing.assert_allclose(P, K @ np.hstack([R, T[:, None]]), rtol=0, atol=1e-12 * K[0, 0])
    # cv2.projectPoints ignores K[0, 1] (skew): compare on a zero-skew K.
    K0 = K.copy()
    K0[0, 1] = 0.0
    P0 = camgeom.projection_matrix(K0, R, T)
    pts = rng.uniform(-1, 1, (100, 3)) + [0, 0, 3]
    h = np.hstack([pts, np.ones((100, 1))]) @ P0.T
    ref = cv2.projectPoints(pts, cv2.Rodrigues(R)[0], T, K0, None)[0].reshape(-1, 2)
    # Pixels ~1e3: two evaluation orders differ by ~1e-12 px.
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], ref, rtol=0, atol=1e-9)


@pytest.mark.parametrize("scale", [1.0, 3.7, -2.0])
def test_decomposition_recovers_k_r_t(scale):
    P = scale * camgeom.projection_matrix(K, R, T)
    Kd, Rd, Td, s = camgeom.decompose_projection_matrix(P)
    assert_recovered(Kd, Rd, Td)
    assert s == pytest.approx(scale, rel=1e-12)
    assert Kd[2, 2] == 1.0 and np.all(np.diag(Kd) > 0)
    assert np.linalg.det(Rd) == pytest.approx(1.0, abs=1e-12)


def test_opencv_gets_the_negative_scale_wrong():
    """Documented comparison: cv2.decomposeProjectionMatrix on P scaled by -2."""
    P = -2.0 * camgeom.projection_matrix(K, R, T)
    Kcv, Rcv, Ccv = cv2.decomposeProjectionMatrix(P)[:3]
    Kcv = Kcv / Kcv[2, 2]
    # OpenCV (4.x, measured) returns negative focal lengths, and R' = diag(-1, -1, 1) R to match.
    assert Kcv[0, 0] < 0 and Kcv[1, 1] < 0
    assert np.abs(Kcv - K).max() > 1.0
    Kd, Rd, Td, _ = camgeom.decompose_projection_matrix(P)
    assert_recovered(Kd, Rd, Td)
    # Both agree on the camera centre, which does not depend on the scale's sign.
    centre = -R.T @ T
    np.testing.assert_allclose((Ccv[:3] / Ccv[3]).ravel(), centre, atol=1e-9)


def test_decomposition_of_random_cameras(rng):
    for _ in range(200):
        f = rng.uniform(50, 5000)
        Kr = np.array([[f, rng.uniform(-5, 5), rng.uniform(0, 2000)], [0, f * rng.uniform(0.5, 2), rng.uniform(0, 2000)], [0, 0, 1]])
        Rr = Rotation.random(random_state=rng.integers(1 << 30)).as_matrix()
        Tr = rng.uniform(-50, 50, 3)
        s = rng.choice([-1, 1]) * 10 ** rng.uniform(-3, 3)
        Kd, Rd, Td, sd = camgeom.decompose_projection_matrix(s * camgeom.projection_matrix(Kr, Rr, Tr))
        np.testing.assert_allclose(Kd, Kr, rtol=0, atol=1e-9 * f)
        np.testing.assert_allclose(Rd, Rr, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Td, Tr, rtol=0, atol=1e-9 * np.abs(Tr).max())
        assert sd == pytest.approx(s, rel=1e-9)


@pytest.mark.parametrize(
    "P",
    [
        np.array([[800.0, 0, 0, 320], [0, 800, 0, 240], [0, 0, 0, 1]]),  # affine: centre at infinity
        np.array([[1.0, 2, 3, 4], [2, 4, 6, 8], [0, 1, 0, 1]]),  # rank 2
        np.zeros((3, 4)),
    ],
)
def test_degenerate_matrices_are_refused(P):
    with pytest.raises(DegenerateGeometryError, match="left 3x3 block is singular"):
        camgeom.decompose_projection_matrix(P)
    with pytest.raises(DegenerateGeometryError):
        camgeom.chapter_parameters_from_projection_matrix(P)


def test_bad_arguments():
    with pytest.raises(InvalidArgumentError, match=r"^P: expected an array of shape \(3, 4\)"):
        camgeom.decompose_projection_matrix(np.eye(3))
    with pytest.raises(InvalidArgumentError, match="^P: expected finite"):
        camgeom.decompose_projection_matrix(np.full((3, 4), np.nan))
    with pytest.raises(InvalidArgumentError, match=r"^K: expected an upper-triangular K with last row \(0, 0, 1\)"):
        camgeom.projection_matrix(2 * K, R, T)
    with pytest.raises(InvalidArgumentError, match="^K: expected positive focal lengths"):
        camgeom.projection_matrix(np.diag([-1.0, 1.0, 1.0]), R, T)
    with pytest.raises(InvalidArgumentError, match="^R: expected a rotation matrix"):
        camgeom.projection_matrix(K, 2 * R, T)
    with pytest.raises(InvalidArgumentError, match="^fy: expected a positive focal length"):
        ChapterParameters(900, 0, 320, 240, 0, 0, 0, 0, 0, 5)


def test_inputs_not_modified():
    P = -2.0 * camgeom.projection_matrix(K, R, T)
    copy = P.copy()
    camgeom.decompose_projection_matrix(P)
    camgeom.chapter_parameters_from_projection_matrix(P)
    np.testing.assert_array_equal(P, copy)


# --- the chapter's ten parameters ---------------------------------------------------------------


def chapter_m(fx, fy, ox, oy, alpha, beta, gamma, t):
    """Eq. 21-23 written out independently of camgeom."""
    ca, sa, cb, sb, cg, sg = np.cos(alpha), np.sin(alpha), np.cos(beta), np.sin(beta), np.cos(gamma), np.sin(gamma)
    Rc = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]]) @ np.array([[cb, 0, -sb], [0, 1, 0], [sb, 0, cb]]) @ np.array([[cg, -sg, 0], [sg, cg, 0], [0, 0, 1]])
    m_int = np.array([[-fx, 0, ox], [0, -fy, oy], [0, 0, 1]])
    return m_int @ np.hstack([Rc, np.reshape(t, (3, 1))])


@pytest.mark.parametrize("scale", [1.0, 3.7, -2.0])
def test_chapter_parameters_round_trip(scale):
    c = ChapterParameters(900.0, 880.0, 320.0, 240.0, 0.2, -0.3, 2.9, 0.5, -1.0, 7.0)
    M = c.projection_matrix()
    np.testing.assert_allclose(M, chapter_m(900, 880, 320, 240, 0.2, -0.3, 2.9, [0.5, -1, 7]), rtol=0, atol=1e-12 * 900)
    np.testing.assert_allclose(c.m_int() @ c.m_ext(), M, atol=0)
    d = camgeom.chapter_parameters_from_projection_matrix(scale * M)
    got = [d.fx, d.fy, d.ox, d.oy, d.alpha, d.beta, d.gamma, d.tx, d.ty, d.tz]
    want = [900.0, 880.0, 320.0, 240.0, 0.2, -0.3, 2.9, 0.5, -1.0, 7.0]
    # 1e-9 relative to each value's magnitude (pixels ~1e3, angles and translations ~1).
    for g, w in zip(got, want):
        assert abs(g - w) <= 1e-9 * max(abs(w), 1.0), (g, w)
    assert abs(d.skew) < 1e-9 * 900
    assert d.scale == pytest.approx(scale, rel=1e-12)
    assert "ChapterParameters(fx=" in repr(d)


def test_chapter_camera_equals_the_standard_one(rng):
    """The chapter's camera is the standard one with R' = D R, T' = D T: same pixels."""
    a, b, g, t = 0.2, -0.3, 2.9, np.array([0.5, -1.0, 7.0])
    Mc = chapter_m(900, 880, 320, 240, a, b, g, t)
    Rc = camgeom.matrix_from_chapter_angles([a, b, g])
    Ks = np.array([[900.0, 0, 320], [0, 880, 240], [0, 0, 1]])
    Ms = camgeom.projection_matrix(Ks, D @ Rc, D @ t)
    pts = rng.uniform(-2, 2, (1000, 3))
    h = np.hstack([pts, np.ones((1000, 1))])
    pc, ps = h @ Mc.T, h @ Ms.T
    # Pixels ~1e3: the two products differ by rounding only (~1e-13 px); the bound is 1e-9.
    np.testing.assert_allclose(pc[:, :2] / pc[:, 2:], ps[:, :2] / ps[:, 2:], rtol=0, atol=1e-9)


def test_chapter_skew_is_reported_separately():
    Ks = K.copy()
    P = camgeom.projection_matrix(Ks, R, T)
    d = camgeom.chapter_parameters_from_projection_matrix(P)
    assert d.skew == pytest.approx(1.5, abs=1e-9 * K[0, 0])
    assert (d.fx, d.fy, d.ox, d.oy) == pytest.approx((812.5, 790.25, 640.3, 355.7), abs=1e-9 * K[0, 0])
    # With the skew put back (as -skew in the chapter's M_int), P is reproduced up to its scale.
    m_int = d.m_int()
    m_int[0, 1] = -d.skew
    np.testing.assert_allclose(d.scale * m_int @ d.m_ext(), P, rtol=0, atol=1e-9 * K[0, 0])
