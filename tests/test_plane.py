"""The plane camera: Eq. 28, any plane n . P = d (n_z = 0 included), induced homography, back-projection."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom import errors
from test_models_support import K, P, look_at, project

# (normal, d) of the planes under test: the ground Z = 0, tilted planes, and planes with n_z = 0.
PLANES = {
    "ground": ([0.0, 0.0, 1.0], 0.0),
    "tilted": ([0.3, -0.4, 0.87], 1.5),
    "steep": ([0.9, 0.2, -0.35], -0.7),
    "wall_x": ([1.0, 0.0, 0.0], 2.0),
    "wall_y": ([0.0, -3.0, 0.0], 4.0),
    "wall_diag": ([1.0, 1.0, 0.0], 1.0),
}


def on_plane(rng, normal, d, n=40):
    """World points on the plane built from an independent basis (numpy QR), and their coords."""
    nvec = np.asarray(normal, float)
    nh = nvec / np.linalg.norm(nvec)
    q, _ = np.linalg.qr(np.column_stack([nh, rng.normal(size=3), rng.normal(size=3)]))
    u, v = q[:, 1], q[:, 2]
    ab = rng.uniform(-1.5, 1.5, size=(n, 2))
    return nh * d / np.linalg.norm(nvec) + ab[:, :1] * u + ab[:, 1:] * v


def cameras_seeing(normal, d):
    """Two cameras on the same side of the plane, 6 units away, looking at its closest point."""
    nvec = np.asarray(normal, float)
    nh = nvec / np.linalg.norm(nvec)
    centre = nh * d / np.linalg.norm(nvec)
    side = np.cross(nh, [0.3, 0.5, 0.8])
    side /= np.linalg.norm(side)
    R1, t1 = look_at(centre + 6 * nh + 1.0 * side, centre)
    R2, t2 = look_at(centre + 5 * nh - 2.5 * side + 0.5 * np.cross(nh, side), centre + 0.2 * side)
    return (K(800.0, 320.0, 240.0), R1, t1), (K(650.0, 300.0, 260.0, fy=655.0), R2, t2)


def test_ground_plane_is_eq28():
    (k, R, t), _ = cameras_seeing([0, 0, 1], 0.0)
    M = P(k, R, t)
    H = camgeom.image_from_plane(M, [0, 0, 1], 0.0)
    np.testing.assert_array_equal(H, M[:, [0, 1, 3]])
    origin, e1, e2 = camgeom.plane_basis([0, 0, 1], 0.0)
    np.testing.assert_array_equal(origin, [0, 0, 0])
    np.testing.assert_array_equal(e1, [1, 0, 0])
    np.testing.assert_array_equal(e2, [0, 1, 0])


@pytest.mark.parametrize("name", list(PLANES))
def test_documented_basis(name):
    normal, d = PLANES[name]
    origin, e1, e2 = camgeom.plane_basis(normal, d)
    n = np.asarray(normal, float)
    nh = n / np.linalg.norm(n)
    # 1e-15: unit vectors built by one normalisation and one cross product.
    assert abs(np.linalg.norm(e1) - 1) < 1e-15 and abs(np.linalg.norm(e2) - 1) < 1e-15
    assert abs(e1 @ nh) < 1e-15 and abs(e2 @ nh) < 1e-15
    np.testing.assert_allclose(np.cross(e1, e2), nh, atol=1e-15)
    assert n @ origin == pytest.approx(d, abs=1e-14)
    # The documented rule: e1 is world X projected on the plane (world Y if |n_x| > 0.9).
    axis = np.array([0.0, 1.0, 0.0]) if abs(nh[0]) > 0.9 else np.array([1.0, 0.0, 0.0])
    expected = axis - nh * (nh @ axis)
    np.testing.assert_allclose(e1, expected / np.linalg.norm(expected), atol=1e-15)
    ab = np.array([[0.5, -1.0], [2.0, 3.0]])
    np.testing.assert_allclose(camgeom.world_from_plane(normal, d, ab), origin + ab[:, :1] * e1 + ab[:, 1:] * e2, atol=1e-15)


@pytest.mark.parametrize("name", list(PLANES))
def test_induced_homography_maps_plane_points(name, rng):
    normal, d = PLANES[name]
    X = on_plane(rng, normal, d)
    c1, c2 = cameras_seeing(normal, d)
    P1, P2 = P(*c1), P(*c2)
    x1, x2 = project(P1, X), project(P2, X)
    x1_before = x1.copy()
    H = camgeom.homography_from_plane(P1, P2, normal, d)
    np.testing.assert_array_equal(x1, x1_before)
    assert H[2, 2] == pytest.approx(1.0, abs=1e-15)
    h = np.hstack([x1, np.ones((len(x1), 1))]) @ H.T
    # 1e-9 px: float64 rounding in a 3x3 inverse and products, pixels ~1e3.
    np.testing.assert_allclose(h[:, :2] / h[:, 2:], x2, atol=1e-9, rtol=0)
    # Camera objects are accepted where matrices are.
    H_obj = camgeom.homography_from_plane(camgeom.ProjectiveCamera(P1), camgeom.ProjectiveCamera(P2), normal, d)
    np.testing.assert_allclose(H_obj, H, atol=1e-12, rtol=0)


@pytest.mark.parametrize("name", list(PLANES))
def test_homography_matches_the_relative_pose_formula(name):
    """Independent formula: H = K2 (R - t n^T / d) K1^-1 with the plane in camera-1 coordinates."""
    normal, d = PLANES[name]
    (k1, R1, t1), (k2, R2, t2) = cameras_seeing(normal, d)
    R = R2 @ R1.T
    t = t2 - R @ t1
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    dw = d / np.linalg.norm(normal)
    n1 = R1 @ n  # plane in camera 1: n1 . P_c1 = d1
    d1 = dw + n1 @ t1
    H_ref = k2 @ (R + np.outer(t, n1) / d1) @ np.linalg.inv(k1)
    H_ref /= H_ref[2, 2]
    H = camgeom.homography_from_plane(P(k1, R1, t1), P(k2, R2, t2), normal, d)
    # 1e-9 relative: two float64 evaluations of the same 3x3 matrix.
    np.testing.assert_allclose(H, H_ref, rtol=1e-9, atol=1e-9 * np.abs(H_ref).max())


@pytest.mark.parametrize("name", list(PLANES))
def test_backprojection_recovers_plane_points(name, rng):
    normal, d = PLANES[name]
    X = on_plane(rng, normal, d)
    c1, _ = cameras_seeing(normal, d)
    M = P(*c1)
    pts, mask = camgeom.backproject_to_plane(M, project(M, X), normal, d)
    assert mask.all()
    # 1e-9 world units at ~6 units from the camera: float64 rounding.
    np.testing.assert_allclose(pts, X, atol=1e-9, rtol=0)
    # scaling the plane equation or the camera does not change the answer
    pts2, _ = camgeom.backproject_to_plane(-3.0 * M, project(M, X), 2.0 * np.asarray(normal), 2.0 * d)
    np.testing.assert_allclose(pts2, X, atol=1e-9, rtol=0)


def test_backprojection_flags_rays_missing_the_plane():
    # Camera at the origin looking along +Z, floor plane Y = 1 (Y is down): pixels below the
    # horizon (v > cy) hit the floor, pixels above it meet the plane behind the camera, and the
    # horizon's pixel is parallel to it.
    k = K(500.0, 100.0, 100.0)
    M = P(k, np.eye(3), [0.0, 0.0, 0.0])
    pixels = np.array([[100.0, 150.0], [100.0, 50.0], [100.0, 100.0]])
    pts, mask = camgeom.backproject_to_plane(M, pixels, [0.0, 1.0, 0.0], 1.0)
    assert mask.tolist() == [True, False, False]
    np.testing.assert_allclose(pts[0], [0.0, 1.0, 10.0], atol=1e-12)
    assert np.isnan(pts[1:]).all()


def test_degenerate_and_bad_arguments():
    k = K()
    M = P(k, np.eye(3), [0.0, 0.0, 0.0])
    # The camera centre (the origin) lies on the planes X = 0 and Y = 0: edge-on.
    with pytest.raises(errors.DegenerateGeometryError, match="edge-on"):
        camgeom.backproject_to_plane(M, [[0.0, 0.0]], [1.0, 0.0, 0.0], 0.0)
    with pytest.raises(errors.DegenerateGeometryError, match="edge-on"):
        camgeom.homography_from_plane(M, M, [0.0, 1.0, 0.0], 0.0)
    with pytest.raises(errors.InvalidArgumentError, match="normal"):
        camgeom.plane_basis([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(errors.InvalidArgumentError, match="normal"):
        camgeom.plane_basis([0.0, 0.0], 1.0)
    with pytest.raises(errors.InvalidArgumentError, match="camera"):
        camgeom.image_from_plane(np.eye(3), [0, 0, 1], 0.0)
    with pytest.raises(errors.InvalidArgumentError, match="pixels"):
        camgeom.backproject_to_plane(M, [[0.0, 0.0, 1.0]], [0, 0, 1], 1.0)
    # a NaN pixel is a point left out (NaN, invalid), not an error
    pts, ok = camgeom.backproject_to_plane(M, [[np.nan, 0.0]], [0, 0, 1], 1.0)
    assert np.isnan(pts).all() and not ok.any()
    with pytest.raises(errors.InvalidArgumentError, match="d"):
        camgeom.plane_basis([0.0, 0.0, 1.0], float("inf"))


def test_backprojection_with_affine_cameras(rng):
    """Affine cameras (orthographic, weak perspective) have a plane camera too; no 'behind'."""
    normal, d = PLANES["tilted"]
    X = on_plane(rng, normal, d)
    (k, R, t), _ = cameras_seeing(normal, d)
    for cam in (camgeom.OrthographicCamera(100.0, 100.0, 320.0, 240.0, R, t), camgeom.WeakPerspectiveCamera(k, R, t, 6.0)):
        px, _ = cam.project(X)
        pts, mask = camgeom.backproject_to_plane(cam, px, normal, d)
        assert mask.all()
        # 1e-9 world units: a 3x3 inverse on well-conditioned data.
        np.testing.assert_allclose(pts, X, atol=1e-9, rtol=0)


def test_backprojection_through_a_distorted_camera():
    import camgeom as cg

    cam = cg.Camera(
        "OPENCV5",
        [800.0, 790.0, 320.0, 240.0, -0.25, 0.1, 0.001, -0.002, 0.0],
        cam_from_world=cg.Rigid3.look_at([0.5, -0.4, -4.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0]),
    )
    rng = np.random.default_rng(0)
    world = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), np.zeros(200)])
    px, ok = cam.project(world)
    back, mask = cg.backproject_to_plane(cam, px, [0.0, 0.0, 1.0], 0.0)
    # the lens inverted by the core, then a ray-plane intersection: rounding on ~4 world units
    assert ok.all() and mask.all() and np.abs(back - world).max() < 1e-9


def test_backprojection_through_a_distorted_pinhole_camera():
    import camgeom as cg

    pose = cg.Rigid3.look_at([0.5, -0.4, -4.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0])
    dist = [-0.25, 0.1, 0.001, -0.002, 0.01]
    pin = cg.PinholeCamera(cg.Intrinsics(800.0, 790.0, 320.0, 240.0), distortion=dist, cam_from_world=pose)
    rng = np.random.default_rng(1)
    world = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), np.zeros(200)])
    px, ok = pin.project(world)
    back, mask = cg.backproject_to_plane(pin, px, [0.0, 0.0, 1.0], 0.0)
    # the lens inverted by the core's Newton, then a ray-plane intersection ~4 units away: rounding
    assert ok.all() and mask.all() and np.abs(back - world).max() < 1e-9
    # the same path as the Camera of the same lens (one implementation): identical answers
    cam = cg.Camera("OPENCV5", [800.0, 790.0, 320.0, 240.0, *dist], cam_from_world=pose)
    same, smask = cg.backproject_to_plane(cam, px, [0.0, 0.0, 1.0], 0.0)
    np.testing.assert_array_equal(back, same)
    np.testing.assert_array_equal(mask, smask)
