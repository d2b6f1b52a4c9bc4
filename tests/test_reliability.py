"""Regression tests for bad input that used to read out of bounds, panic, abort, hang or give a
silently wrong answer. Each case runs in this process: a crash would fail the whole run."""

from __future__ import annotations

import camgeom as cg
import numpy as np
import pytest
from camgeom.errors import CamgeomError, InvalidArgumentError


def _image(h: int, w: int, c: int) -> np.ndarray:
    return (np.arange(h * w * c) % 251).astype(np.uint8).reshape(h, w, c)


@pytest.mark.parametrize("view", [lambda a: a[:1, ::-1], lambda a: a[:1, :, ::-1], lambda a: a[:1, ::2], lambda a: a[:, ::-1], lambda a: a[::-1, :, ::-2]])
def test_strided_images_are_read_as_their_values(view):
    a = view(_image(5, 9, 3))
    for u in [view(_image(5, 9, 3)), np.ascontiguousarray(a)]:
        out, mask = cg.warp_perspective(u, np.eye(3), size=(a.shape[1], a.shape[0]))
        assert mask.all()
        np.testing.assert_array_equal(out, a)


def test_unaligned_arrays_are_copied_not_misread():
    pts = np.array([[1.5, -2.0], [3.25, 4.0], [0.0, 1e3]])
    buf = bytearray(pts.nbytes + 1)
    unaligned = np.frombuffer(buf, np.float64, count=pts.size, offset=1).reshape(3, 2)
    assert not unaligned.flags.aligned
    unaligned[...] = pts
    H = np.array([[1.1, 0.1, 3.0], [0.0, 0.9, -1.0], [1e-4, 0.0, 1.0]])
    np.testing.assert_array_equal(cg.apply_homography(H, unaligned)[0], cg.apply_homography(H, pts)[0])
    img = _image(4, 6, 1)[..., 0].astype(np.uint16)
    raw = bytearray(img.nbytes + 1)
    u16 = np.frombuffer(raw, np.uint16, count=img.size, offset=1).reshape(img.shape)
    u16[...] = img
    np.testing.assert_array_equal(cg.warp_perspective(u16, np.eye(3), size=(6, 4))[0], img)


def test_big_endian_arrays_are_their_values():
    img = (np.arange(12, dtype=np.uint16) * 5000).reshape(3, 4)
    np.testing.assert_array_equal(cg.warp_perspective(img.astype(">u2"), np.eye(3), size=(4, 3))[0], img)
    f = np.linspace(0, 1, 12, dtype=np.float32).reshape(3, 4)
    np.testing.assert_array_equal(cg.warp_perspective(f.astype(">f4"), np.eye(3), size=(4, 3))[0], f)


@pytest.mark.parametrize("size", [(1 << 20, 1 << 20), (100000, 100000)])
def test_outputs_beyond_memory_are_refused_before_allocating(size):
    img = _image(10, 10, 3)
    cam = cg.PinholeCamera(cg.Intrinsics(500, 500, 5, 5), distortion=[-0.1, 0, 0, 0])
    for call in [
        lambda: cg.warp_perspective(img, np.eye(3), size=size),
        lambda: cg.undistortion_maps(cam, (10, 10), size=size),
        lambda: cg.undistort_image(img, cam, size=size),
    ]:
        with pytest.raises(InvalidArgumentError, match=r"size: .* needs [0-9.]+ [GTP]B, more than"):
            call()


def test_overflowing_pixels_are_refused_not_spun_on():
    P1 = np.hstack([np.eye(3), np.zeros((3, 1))])
    P2 = np.hstack([np.eye(3), [[-1.0], [0.0], [0.0]]])
    px = np.array([[1e308, 0.0]])
    with pytest.raises(InvalidArgumentError, match="pixels"):
        cg.triangulate_points([P1, P2], [px, np.array([[0.0, 0.0]])])


def test_nearest_rotation_of_huge_entries():
    R = cg.matrix_from_rvec([0.3, -0.2, 0.5])
    for scale in [1e155, 1e300, 1e-300]:
        got = cg.nearest_rotation(R * scale)
        assert np.isfinite(got).all()
        # the scaled SVD loses nothing: a rotation scaled back is itself to rounding
        np.testing.assert_allclose(got, R, atol=1e-14)


@pytest.mark.parametrize("kind", ["equal", "collinear"])
def test_dlt_refuses_image_points_that_do_not_determine_a_camera(rng, kind):
    world = rng.uniform(-1, 1, (12, 3)) + [0, 0, 5]
    pixels = np.full((12, 2), 100.0) if kind == "equal" else np.c_[np.linspace(0, 500, 12), np.linspace(10, 300, 12)]
    with pytest.raises(CamgeomError):
        cg.dlt_projection_matrix(world, pixels)


def test_chapter_parameters_keep_the_skew_of_the_matrix():
    K = np.array([[900.0, 3.5, 320.0], [0.0, 880.0, 240.0], [0.0, 0.0, 1.0]])
    R = cg.matrix_from_rvec([0.1, 0.2, -0.3])
    M = cg.projection_matrix(K, R, [0.5, -1.0, 7.0]) * -2.5
    ten = cg.chapter_parameters_from_projection_matrix(M)
    assert ten.skew == pytest.approx(3.5, rel=1e-12)
    # P = scale * M_int M_ext: rounding of a QR on entries of ~1e3
    np.testing.assert_allclose(ten.scale * ten.projection_matrix(), M, rtol=0, atol=1e-9 * np.abs(M).max())
    again = cg.ChapterParameters(ten.fx, ten.fy, ten.ox, ten.oy, ten.alpha, ten.beta, ten.gamma, ten.tx, ten.ty, ten.tz, skew=ten.skew)
    np.testing.assert_array_equal(again.m_int(), ten.m_int())


def test_decomposition_near_the_float_limit_is_finite():
    K = np.array([[900.0, 0.0, 320.0], [0.0, 880.0, 240.0], [0.0, 0.0, 1.0]])
    M = cg.projection_matrix(K, np.eye(3), [0.5, -1.0, 7.0])
    for s in [1e305 / np.abs(M).max(), 1e-300]:
        K2, R2, T2, scale = cg.decompose_projection_matrix(M * s)
        assert np.isfinite(K2).all() and np.isfinite(T2).all() and np.isfinite(scale)
        np.testing.assert_allclose(K2, K, rtol=1e-12)
        assert scale == pytest.approx(s, rel=1e-12)


def test_plane_homography_refuses_a_zero_second_camera():
    P = np.hstack([np.diag([800.0, 800.0, 1.0]), [[0.0], [0.0], [5.0]]])
    for bad in [np.zeros((3, 4)), np.outer([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 1.0])]:
        with pytest.raises(CamgeomError, match="camera2"):
            cg.homography_from_plane(P, bad, [0.0, 0.0, 1.0], 0.0)
        with pytest.raises(CamgeomError, match="camera1"):
            cg.homography_from_plane(bad, P, [0.0, 0.0, 1.0], 0.0)


def test_sampling_budgets_are_bounded():
    # a fit that never finds a consensus never shrinks its budget: 1e18 samples would never return
    rng = np.random.default_rng(0)
    world, px = rng.uniform(-1, 1, (20, 3)) + [0, 0, 5], rng.uniform(0, 640, (20, 2))
    cam = cg.Camera("PINHOLE", [500.0, 500.0, 320.0, 240.0])
    with pytest.raises(cg.InvalidArgumentError, match="^max_trials: expected 1 to 10000000"):
        cg.solve_pnp_ransac(world, px, cam, max_trials=10**18)
    with pytest.raises(cg.InvalidArgumentError, match="^max_iterations: expected 1 to 10000000"):
        cg.find_homography(px, px[::-1], method="ransac", max_iterations=10**18)


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda v: cg.find_homography(np.random.rand(8, 2), np.random.rand(8, 2), method="ransac", seed=v), "seed"),
        (lambda v: cg.find_homography(np.random.rand(8, 2), np.random.rand(8, 2), method="ransac", max_iterations=v), "max_iterations"),
        (lambda v: cg.Mesh.sphere([0.0, 0.0, 0.0], 1.0, rings=v), "rings"),
    ],
)
@pytest.mark.parametrize("value", [-1, -(2**70), 2**70])
def test_integer_arguments_out_of_range_name_the_argument(call, name, value):
    # pyo3 would raise OverflowError without a name; the boundary type raises this instead
    with pytest.raises(cg.InvalidArgumentError, match=f"^{name}: expected"):
        call(value)


def test_cameras_whose_matrix_would_overflow_are_refused():
    K = np.diag([1e300, 1e300, 1.0])
    with pytest.raises(cg.InvalidArgumentError, match="^T: "):
        cg.ProjectiveCamera.from_intrinsics_pose(K, np.eye(3), [1e300, 0.0, 1.0])
    with pytest.raises(cg.InvalidArgumentError, match="^T: "):
        cg.OrthographicCamera(1e300, 1e300, 0.0, 0.0, R=np.eye(3), T=[1e300, 0.0, 0.0])
    assert np.isfinite(cg.ProjectiveCamera.from_intrinsics_pose(K, np.eye(3), [0.0, 0.0, 1.0]).matrix()).all()
