"""Intrinsics, PinholeCamera and ChapterCamera: boundary, cross-checks against OpenCV and mrcal."""

import json
import math

import camgeom
import cv2
import numpy as np
import pytest
from camgeom import ChapterCamera, Distortion, Intrinsics, InvalidArgumentError, PinholeCamera
from conftest import shared

COEFFS = {
    5: [-0.25, 0.12, -0.0011, 0.0007, -0.03],
    8: [-0.25, 0.12, -0.0011, 0.0007, -0.03, 0.05, 0.01, -0.002],
}


def scene(rng, n=2000):
    """World points in front of a camera at the origin looking along +Z, within about +-40 degrees."""
    xy = rng.uniform(-0.8, 0.8, (n, 2))
    z = rng.uniform(1.0, 20.0, n)
    return np.column_stack([xy * z[:, None], z])


# --- Intrinsics ---


def test_physical_parameters_give_eq19():
    k = Intrinsics.from_physical(8.0, 0.01, 0.02, 320.0, 240.0)
    assert (k.fx, k.fy, k.cx, k.cy, k.skew) == (800.0, 400.0, 320.0, 240.0, 0.0)
    np.testing.assert_array_equal(k.K, [[800, 0, 320], [0, 400, 240], [0, 0, 1]])


def test_chapter_m_int_is_eq23():
    k = Intrinsics(800.0, 700.0, 320.0, 240.0)
    np.testing.assert_array_equal(k.chapter_m_int, [[-800, 0, 320], [0, -700, 240], [0, 0, 1]])
    np.testing.assert_array_equal(k.chapter_m_int, k.K @ np.diag([-1.0, -1.0, 1.0]))
    # K K^-1 = I up to rounding of a few products of magnitude ~1e3 * 1e-3
    np.testing.assert_allclose(k.K @ k.K_inv, np.eye(3), atol=1e-15)


def test_from_matrix_round_trips_and_refuses_singular():
    k = Intrinsics(800.0, 700.0, 320.0, 240.0, skew=1.5)
    assert Intrinsics.from_matrix(k.K) == k
    for bad in (
        [[800, 0, 320], [0, 0, 240], [0, 0, 1]],
        [[800, 0, 320], [0, 700, 240], [0, 0, 2]],
        [[-800, 0, 320], [0, 700, 240], [0, 0, 1]],
        [[800, 0, 320], [1, 700, 240], [0, 0, 1]],
    ):
        with pytest.raises(InvalidArgumentError, match="^K: "):
            Intrinsics.from_matrix(np.array(bad, float))
    with pytest.raises(InvalidArgumentError, match="^K: "):
        Intrinsics.from_matrix(np.eye(2))


def test_field_of_view():
    # principal point at the image centre: the textbook 2 atan(W / 2f)
    k = Intrinsics(500.0, 400.0, 319.5, 239.5)
    h, v = k.field_of_view(640, 480)
    assert h == pytest.approx(2 * math.atan(320 / 500), abs=1e-15)
    assert v == pytest.approx(2 * math.atan(240 / 400), abs=1e-15)
    with pytest.raises(InvalidArgumentError, match="image_size"):
        k.field_of_view(0, 480)


@pytest.mark.parametrize("args, name", [((math.nan, 1, 0, 0), "fx"), ((1, math.inf, 0, 0), "fy"), ((1, 1, math.nan, 0), "cx"), ((0.0, 1, 0, 0), "fx")])
def test_bad_intrinsics_are_refused(args, name):
    with pytest.raises(InvalidArgumentError, match=f"^{name}: "):
        Intrinsics(*args)


def test_pixel_normalized_round_trip(rng):
    k = Intrinsics(800.0, 700.0, 320.0, 240.0, skew=2.0)
    p = rng.uniform(-1, 1, (100, 2))
    # two affine maps with coefficients ~1e3: rounding ~1e-13 in normalised units
    np.testing.assert_allclose(k.normalized_from_pixel(k.pixel_from_normalized(p)), p, atol=1e-13)
    # nothing to leave out here, so a NaN or an overflowing row is an error naming the argument
    with pytest.raises(InvalidArgumentError, match="^points: expected finite coordinates, row 1"):
        k.pixel_from_normalized([[0.0, 0.0], [math.nan, 0.0]])
    with pytest.raises(InvalidArgumentError, match="^points: .*row 0 .*float range"):
        k.pixel_from_normalized([[1e306, 0.0]])
    with pytest.raises(InvalidArgumentError, match="^pixels: expected finite coordinates, row 0"):
        k.normalized_from_pixel([[math.inf, 0.0]])


def test_repr():
    k = Intrinsics(800.0, 700.0, 320.0, 240.0)
    assert repr(k) == "Intrinsics(fx=800.0, fy=700.0, cx=320.0, cy=240.0, skew=0.0)"
    cam = PinholeCamera(k, distortion=[0.1, 0.0, 0.0, 0.0])
    assert repr(cam).startswith("PinholeCamera(Intrinsics(fx=800.0") and "brown_conrady" in repr(cam)


# --- PinholeCamera against OpenCV ---


@pytest.mark.parametrize("n", [4, 5, 8])
def test_projection_matches_cv2_project_points(rng, n):
    coeffs = COEFFS[5][:4] if n == 4 else COEFFS[n]
    k = Intrinsics(1200.0, 1180.0, 640.5, 360.25, skew=0.0)
    rvec = np.array([0.1, -0.2, 0.05])
    tvec = np.array([0.3, -0.1, 0.5])
    cam = PinholeCamera(k, distortion=Distortion.brown_conrady(coeffs), rvec=rvec, tvec=tvec)
    world = scene(rng) - tvec  # keep the points in front after the small rotation
    world[:, 2] += 1.0
    px, ok = cam.project(world)
    ref, _ = cv2.projectPoints(world, rvec, tvec, k.K, np.array(coeffs))
    # the scene reaches past these lenses' fold (r ~ 1.43-1.49, where r (radial factor) stops
    # increasing): there OpenCV's pixels are wrong and camgeom flags the points instead
    pc = world @ camgeom.matrix_from_rvec(rvec).T + tvec
    r = np.hypot(pc[:, 0], pc[:, 1]) / pc[:, 2]
    assert ok[r < 1.4].all() and not ok[r > 1.5].any() and ok.sum() > 1500
    # both evaluate the same closed-form polynomial in float64 on pixel values ~1e3:
    # differences are rounding (~1e-12 px); the must-hold bound is 1e-8 px
    assert np.abs(px[ok] - ref.reshape(-1, 2)[ok]).max() < 1e-8


def test_mrcal_reference_projections():
    ref = json.loads(shared("mrcal_projection_reference", "projections.json").read_text())
    pts = np.array(ref["points_camera"], float)
    for case in ref["cases"]:
        expected = np.array(case["expected_px"])
        if case["model"] == "pinhole":
            got = []
            for p, (fx, fy, cx, cy) in zip(pts, case["intrinsics_per_point"]):
                cam = PinholeCamera(Intrinsics(fx, fy, cx, cy))
                got.append(cam.project_camera_points(p[None])[0][0])
            got = np.array(got)
        else:
            fx, fy, cx, cy, *dist = case["params"]
            cam = PinholeCamera(Intrinsics(fx, fy, cx, cy), distortion=dist)
            got, ok = cam.project_camera_points(pts)
            assert ok.all()
        # the references are printed to 8-11 significant digits; OpenCV matches them to 5e-9 px
        assert np.abs(got - expected).max() < 1e-6, case["model"]


def test_points_at_or_behind_the_camera_are_nan_and_flagged():
    cam = PinholeCamera(Intrinsics(500.0, 500.0, 320.0, 240.0), distortion=COEFFS[5])
    pts = np.array([[0.0, 0.0, 1.0], [1.0, 1.0, 0.0], [0.5, 0.2, -3.0], [0.1, 0.1, 1e-300], [0.1, 0.1, 1e-6], [0.1, 0.1, 0.2]])
    px, ok = cam.project(pts)
    # 1e-300 and 1e-6: far past this lens's fold (r ~ 1.49), flagged rather than returned as an
    # overflowing or wrapped-round polynomial
    assert ok.tolist() == [True, False, False, False, False, True]
    assert np.isnan(px[1:5]).all() and np.isfinite(px[[0, 5]]).all()


def test_rays_reproject_to_their_pixels(rng):
    cam = PinholeCamera(Intrinsics(900.0, 880.0, 640.0, 360.0), distortion=COEFFS[8], rvec=[0.3, -0.1, 0.2], T=[0.5, 0.2, 3.0])
    pixels = rng.uniform([0, 0], [1280, 720], (500, 2))
    for frame in ("camera", "world"):
        rays, ok = cam.rays(pixels, frame=frame)
        assert ok.all()
        depth = rng.uniform(0.5, 50.0, (500, 1))
        if frame == "camera":
            np.testing.assert_array_equal(rays[:, 2], 1.0)
            back, ok2 = cam.project_camera_points(rays * depth)
        else:
            back, ok2 = cam.project(cam.center + rays * depth)
        assert ok2.all()
        # undistortion to full precision, then a round trip through pose and K: ~1e-10 px
        assert np.abs(back - pixels).max() < 1e-8
    with pytest.raises(InvalidArgumentError, match="^frame: "):
        cam.rays(pixels, frame="image")


def test_camera_frame_rays_match_cv2_undistort_points_with_tight_criteria(rng):
    k = Intrinsics(900.0, 880.0, 640.0, 360.0)
    cam = PinholeCamera(k, distortion=COEFFS[5])
    pixels = rng.uniform([100, 100], [1180, 620], (200, 2))
    rays, ok = cam.rays(pixels)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 300, 1e-15)
    ref = cv2.undistortPoints(pixels.reshape(-1, 1, 2), k.K, np.array(COEFFS[5]), criteria=crit).reshape(-1, 2)
    # OpenCV's fixed-point iteration with a tight criterion converges to the same root
    assert ok.all() and np.abs(rays[:, :2] - ref).max() < 1e-11


def test_pose_arguments():
    k = Intrinsics(500.0, 500.0, 320.0, 240.0)
    R = cv2.Rodrigues(np.array([0.1, 0.2, 0.3]))[0]
    a = PinholeCamera(k, R=R, T=[1, 2, 3])
    b = PinholeCamera(k, rvec=[0.1, 0.2, 0.3], tvec=[1, 2, 3])
    # cv2.Rodrigues and camgeom's rvec conversion agree to rounding
    np.testing.assert_allclose(a.R, b.R, atol=1e-15)
    np.testing.assert_allclose(b.rvec, [0.1, 0.2, 0.3], atol=1e-15)
    np.testing.assert_allclose(a.center, -R.T @ np.array([1, 2, 3.0]), atol=1e-14)
    np.testing.assert_allclose(a.projection_matrix, k.K @ np.column_stack([R, [1, 2, 3]]), atol=1e-12)
    pose = camgeom.Rigid3(R, [1, 2, 3])
    c = PinholeCamera(k, cam_from_world=pose)
    np.testing.assert_array_equal(c.R, a.R)
    np.testing.assert_array_equal(c.cam_from_world.T, [1, 2, 3])
    np.testing.assert_array_equal(ChapterCamera(k, cam_from_world=pose).cam_from_world.R, R)
    with pytest.raises(InvalidArgumentError, match="^cam_from_world: "):
        PinholeCamera(k, cam_from_world=pose, T=[0, 0, 1])
    with pytest.raises(InvalidArgumentError, match="^cam_from_world: "):
        PinholeCamera(k, cam_from_world="not a pose")
    with pytest.raises(InvalidArgumentError, match="^R: "):
        PinholeCamera(k, R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(InvalidArgumentError, match="^R: "):
        PinholeCamera(k, R=2 * np.eye(3))
    with pytest.raises(InvalidArgumentError, match="^rvec: "):
        PinholeCamera(k, R=np.eye(3), rvec=[0, 0, 0])
    with pytest.raises(InvalidArgumentError, match="^T: "):
        PinholeCamera(k, T=[0, math.nan, 0])
    with pytest.raises(InvalidArgumentError, match="^T: "):
        PinholeCamera(k, T=[0, 0])


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((4, 2)), r"points_world: expected an array of shape \(N, 3\), got shape \(4, 2\)"),
        (np.zeros(3), r"points_world: expected an array of shape \(N, 3\), got shape \(3,\)"),
        (np.array([["a", "b", "c"]]), "points_world: expected an array of real numbers"),
        (np.zeros((2, 3), complex), "points_world: expected an array of real numbers, got dtype complex128"),
    ],
)
def test_bad_points_are_refused(bad, match):
    cam = PinholeCamera(Intrinsics(500.0, 500.0, 320.0, 240.0))
    with pytest.raises(InvalidArgumentError, match=match):
        cam.project(bad)


def test_a_non_finite_row_is_nan_and_invalid_and_its_neighbours_are_kept():
    cam = PinholeCamera(Intrinsics(500.0, 500.0, 320.0, 240.0))
    px, ok = cam.project(np.array([[0.0, math.nan, 1.0], [0.0, 0.0, 2.0], [0.0, 0.0, math.inf]]))
    assert ok.tolist() == [False, True, False]
    assert np.isnan(px[[0, 2]]).all() and px[1].tolist() == [320.0, 240.0]


def test_inputs_are_not_modified_and_any_layout_works(rng):
    cam = PinholeCamera(Intrinsics(500.0, 500.0, 320.0, 240.0), distortion=COEFFS[5], rvec=[0.1, 0, 0])
    pts = scene(rng, 100)
    before = pts.copy()
    px, _ = cam.project(pts)
    np.testing.assert_array_equal(pts, before)
    # a Fortran-ordered copy, an integer array and a list give the same answer
    np.testing.assert_array_equal(cam.project(np.asfortranarray(pts))[0], px)
    ints = np.array([[1, 2, 10], [0, 0, 5]])
    np.testing.assert_array_equal(cam.project(ints)[0], cam.project(ints.astype(float))[0])
    np.testing.assert_array_equal(cam.project(pts.tolist())[0], px)
    pixels = px.copy()
    cam.rays(px)
    np.testing.assert_array_equal(px, pixels)


def test_empty_input():
    cam = PinholeCamera(Intrinsics(500.0, 500.0, 320.0, 240.0))
    px, ok = cam.project(np.zeros((0, 3)))
    assert px.shape == (0, 2) and ok.shape == (0,) and px.dtype == np.float64 and ok.dtype == np.bool_


# --- the chapter's camera ---


def chapter_pose(rng):
    R = cv2.Rodrigues(rng.uniform(-1, 1, 3))[0]
    return R, np.array([0.2, -0.1, 8.0])


@pytest.mark.parametrize("radial", [None, (-2e-3, 4e-6)])
def test_chapter_camera_equals_its_standard_equivalent(rng, radial):
    R, T = chapter_pose(rng)
    ch = ChapterCamera.from_physical(8.0, (0.01, 0.012), (640.0, 360.0), R=R, T=T, radial=radial)
    st = ch.to_standard()
    D = np.diag([-1.0, -1.0, 1.0])
    np.testing.assert_array_equal(st.R, D @ R)
    np.testing.assert_array_equal(st.T, D @ T)
    world = rng.uniform(-3, 3, (3000, 3))
    a, oka = ch.project(world)
    b, okb = st.project(world)
    np.testing.assert_array_equal(oka, okb)
    assert oka.mean() > 0.9
    # the same arithmetic up to sign flips and a mm <-> normalised rescaling: rounding only
    assert np.abs(a[oka] - b[okb]).max() < 1e-9
    back = st.to_chapter(pixel_size_mm=(0.01, 0.012))
    np.testing.assert_allclose(back.R, R, atol=0)
    if radial is None:
        assert back.radial is None
    else:
        np.testing.assert_allclose(back.radial, radial, rtol=1e-14)


def test_chapter_camera_is_m_int_m_ext(rng):
    R, T = chapter_pose(rng)
    k = Intrinsics(800.0, 760.0, 320.0, 240.0)
    ch = ChapterCamera(k, R=R, T=T)
    np.testing.assert_array_equal(ch.M_int, k.chapter_m_int)
    np.testing.assert_array_equal(ch.M_ext, np.column_stack([R, T]))
    np.testing.assert_allclose(ch.projection_matrix, ch.M_int @ ch.M_ext, rtol=1e-15)
    world = rng.uniform(-2, 2, (200, 3))
    px, ok = ch.project(world)
    h = np.column_stack([world, np.ones(200)]) @ ch.projection_matrix.T
    # dehomogenising M P_w by hand: rounding ~1e-13 px
    assert np.abs(px[ok] - (h[:, :2] / h[:, 2:])[ok]).max() < 1e-9


def test_chapter_physical_image_axes_are_flipped():
    # a point with X > 0, Y > 0 in the chapter's frame lands up and left of the image centre:
    # x = -(x_im - o_x) s_x (Eq. 3)
    ch = ChapterCamera(Intrinsics(800.0, 800.0, 320.0, 240.0), T=[0.0, 0.0, 0.0])
    px, _ = ch.project(np.array([[1.0, 1.0, 10.0]]))
    np.testing.assert_allclose(px, [[240.0, 160.0]], atol=1e-12)


def test_chapter_conversion_refusals():
    k = Intrinsics(800.0, 700.0, 320.0, 240.0)
    with pytest.raises(InvalidArgumentError, match="^distortion: "):
        PinholeCamera(k, distortion=COEFFS[5]).to_chapter()
    with pytest.raises(InvalidArgumentError, match="^pixel_size_mm: "):
        PinholeCamera(k, distortion=Distortion.chapter_radial(-0.1, 0.0)).to_chapter()
    with pytest.raises(InvalidArgumentError, match="^pixel_size_mm: "):
        ChapterCamera(k, radial=(-1e-3, 0.0), pixel_size_mm=(0.01, 0.01))  # fx sx != fy sy
    with pytest.raises(InvalidArgumentError, match="^pixel_size_mm: "):
        ChapterCamera(k, radial=(-1e-3, 0.0))
    with pytest.raises(InvalidArgumentError, match="^radial: "):
        ChapterCamera(k, radial=(math.nan, 0.0), pixel_size_mm=(0.01, 0.01 * 800 / 700))
    with pytest.raises(InvalidArgumentError, match="^f_mm: "):
        ChapterCamera.from_physical(-8.0, (0.01, 0.01), (0, 0))


def test_chapter_camera_from_physical_keeps_f_and_pixel_size_without_a_lens():
    ch = ChapterCamera.from_physical(8.0, [0.005, 0.0052], [320.0, 240.0])
    assert ch.radial is None and ch.pixel_size_mm == (0.005, 0.0052)
    # f = (f / s_x) s_x: one rounding each way
    assert ch.focal_length_mm == pytest.approx(8.0, rel=1e-15)
    assert "pixel_size_mm=(0.005, 0.0052)" in repr(ch)
    with pytest.raises(InvalidArgumentError, match="^pixel_size_mm: "):
        ChapterCamera(ch.intrinsics, pixel_size_mm=(0.005, 0.006))


def test_package_exports():
    for name in ("Intrinsics", "Distortion", "PinholeCamera", "ChapterCamera"):
        assert getattr(camgeom, name).__doc__
