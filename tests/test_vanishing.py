"""Vanishing points and lines; focal length, principal point and rotation from three orthogonal ones."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom import errors
from test_models_support import K, P, project, rotation

K0 = K(700.0, 310.0, 250.0)
R0 = rotation([0.4, -0.6, 0.3])
T0 = np.array([0.1, 0.2, 8.0])
M0 = P(K0, R0, T0)


def line_through(a, b):
    """Homogeneous image line through two pixels (independent: numpy cross product)."""
    return np.cross(np.append(a, 1.0), np.append(b, 1.0))


def test_vanishing_points_are_where_projected_parallel_lines_meet(rng):
    dirs = rng.normal(size=(20, 3))
    v, mask = camgeom.vanishing_points(M0, dirs)
    assert mask.all()
    for d, vp in zip(dirs, v):
        # Two parallel world lines, each through two of its points, projected and intersected.
        lines = []
        for _ in range(2):
            p0 = rng.uniform(-1, 1, 3)
            x = project(M0, np.array([p0, p0 + 0.5 * d]))
            lines.append(line_through(x[0], x[1]))
        h = np.cross(lines[0], lines[1])
        # 1e-9 relative to the vanishing point's coordinates (which reach ~1e5 px for directions
        # nearly parallel to the image plane): intersecting two lines drawn through points 0.5
        # units apart amplifies rounding by the lever arm; 200 random directions stay below 3e-11.
        tol = 1e-9 * max(1.0, np.abs(vp).max())
        np.testing.assert_allclose(h[:2] / h[2], vp, atol=tol, rtol=0)


def test_vanishing_point_at_infinity_is_masked():
    d = np.array([R0[0], R0[1], R0[2]])  # camera X, Y (parallel to the image plane), Z axes
    v, mask = camgeom.vanishing_points(M0, d)
    assert mask.tolist() == [False, False, True]
    assert np.isnan(v[:2]).all()
    # The optical axis vanishes at the principal point.
    np.testing.assert_allclose(v[2], [310.0, 250.0], atol=1e-9)


def test_direction_round_trip(rng):
    dirs = rng.normal(size=(50, 3))
    dirs[:, :] *= np.sign(dirs @ R0[2])[:, None]  # pointing into the scene
    v, _ = camgeom.vanishing_points(M0, dirs)
    back = camgeom.directions_from_vanishing_points(M0, v)
    # 1e-12: unit directions through a 3x3 inverse of a well-conditioned K R.
    np.testing.assert_allclose(back, dirs / np.linalg.norm(dirs, axis=1, keepdims=True), atol=1e-12)
    # Same directions for the same camera at a negative scale.
    np.testing.assert_allclose(camgeom.directions_from_vanishing_points(-2 * M0, v), back, atol=1e-12)


def test_projected_line_and_interpretation_plane(rng):
    centre = -R0.T @ T0
    for _ in range(10):
        p, d = rng.uniform(-1, 1, 3), rng.normal(size=3)
        line = camgeom.project_line(M0, p, d)
        assert np.hypot(line[0], line[1]) == pytest.approx(1.0, abs=1e-15)
        # The image of every point of the world line is on the image line (distance in px).
        x = project(M0, p + np.outer(np.linspace(-2, 2, 9), d))
        np.testing.assert_allclose(np.hstack([x, np.ones((9, 1))]) @ line, 0, atol=1e-9)
        n, dd = camgeom.interpretation_plane(M0, line)
        assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-15)
        # The plane holds the camera centre and the world line (world units, ~8 from origin).
        for q in (centre, p, p + 3 * d):
            assert n @ q == pytest.approx(dd, abs=1e-9)


def test_vanishing_line_holds_vanishing_points_of_the_plane(rng):
    normal = np.array([0.2, 1.0, -0.3])
    horizon = camgeom.vanishing_line(M0, normal)
    in_plane = np.cross(normal, rng.normal(size=(10, 3)))
    v, mask = camgeom.vanishing_points(M0, in_plane)
    dist = np.hstack([v[mask], np.ones((mask.sum(), 1))]) @ horizon
    # 1e-9 relative to the vanishing points' distance from the principal point.
    np.testing.assert_allclose(dist, 0, atol=1e-9 * np.abs(v[mask]).max())


@pytest.mark.parametrize("seed", range(5))
def test_focal_length_principal_point_and_rotation_exact(seed):
    rng = np.random.default_rng(seed)
    f, cx, cy = rng.uniform(400, 1500), rng.uniform(200, 700), rng.uniform(150, 500)
    k = K(f, cx, cy)
    # A rotation with no world axis nearly parallel to the image plane (finite, well-placed VPs).
    R = rotation(rng.normal(size=3) * 0.3) @ rotation([0.6, 0.7, 0.0])
    M = P(k, R, [0.0, 0.0, 10.0])
    v, mask = camgeom.vanishing_points(M, np.eye(3))
    assert mask.all()
    f_est, cx_est, cy_est = camgeom.intrinsics_from_vanishing_points(v)
    # 1e-9 px: exact data; the orthocentre solve loses digits in proportion to how far the
    # vanishing points lie from the image (up to ~1e4 px here; measured errors <= 5e-13 px).
    assert f_est == pytest.approx(f, abs=1e-9)
    assert cx_est == pytest.approx(cx, abs=1e-9) and cy_est == pytest.approx(cy, abs=1e-9)
    R_est = camgeom.rotation_from_vanishing_points(k, v)
    # Equal to the truth up to the documented signs R diag(s1, s2, s1 s2).
    S = R_est.T @ R
    np.testing.assert_allclose(np.abs(S), np.eye(3), atol=1e-9)
    assert np.linalg.det(R_est) == pytest.approx(1.0, abs=1e-12)
    assert S[0, 0] * S[1, 1] * S[2, 2] == pytest.approx(1.0, abs=1e-9)
    # The X and Y axes are chosen pointing into the scene.
    assert R_est[2, 0] > 0 and R_est[2, 1] > 0


def test_degenerate_and_bad_arguments():
    centre = -R0.T @ T0
    with pytest.raises(errors.DegenerateGeometryError, match="camera centre"):
        camgeom.project_line(M0, centre + [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    with pytest.raises(errors.DegenerateGeometryError, match="camera centre"):
        camgeom.project_line(M0, centre + 2 * R0[2], R0[2])
    with pytest.raises(errors.DegenerateGeometryError, match="collinear"):
        camgeom.intrinsics_from_vanishing_points([[0, 0], [1, 1], [2, 2]])
    with pytest.raises(errors.DegenerateGeometryError, match="acute"):
        camgeom.intrinsics_from_vanishing_points([[0, 0], [100, 0], [50, 5]])
    with pytest.raises(errors.InvalidArgumentError, match="vanishing_points"):
        camgeom.intrinsics_from_vanishing_points([[0, 0], [100, 0]])
    with pytest.raises(errors.InvalidArgumentError, match="directions"):
        camgeom.vanishing_points(M0, [[0.0, 0.0, 0.0]])
    with pytest.raises(errors.InvalidArgumentError, match="line"):
        camgeom.interpretation_plane(M0, [0.0, 0.0, 1.0])
    with pytest.raises(errors.DegenerateGeometryError):
        camgeom.directions_from_vanishing_points(np.hstack([np.zeros((3, 3)), np.ones((3, 1))]), [[0.0, 0.0]])


def test_interpretation_plane_of_an_affine_camera(rng):
    """For an affine camera the plane holds the line and the projection direction."""
    cam = camgeom.OrthographicCamera(100.0, 100.0, 320.0, 240.0, R0, T0)
    p, d = rng.uniform(-1, 1, 3), rng.normal(size=3)
    x = cam.project(np.array([p, p + d]))[0]
    line = line_through(x[0], x[1])
    n, dd = camgeom.interpretation_plane(cam, line)
    for q in (p, p + 2 * d, p + 5 * R0[2]):  # R0[2]: the viewing direction in the world
        assert n @ q == pytest.approx(dd, abs=1e-9)
