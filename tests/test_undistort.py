"""Image undistortion: the ideal view (keep all pixels / only valid ones), its maps against
OpenCV's initUndistortRectifyMap, straight lines on real data, the CLI and the boundary."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom import errors
from conftest import shared

# Bouguet's published calibration of his example images (pixel (0, 0) at the centre of the top-left
# pixel, as camgeom), kc in OpenCV's order (k1, k2, p1, p2, k3).
FC = (657.46290, 657.94673)
CC = (303.13665, 242.56935)
KC = [-0.25403, 0.12143, -0.00021, 0.00002, 0.0]
W, H = 640, 480


def bouguet_camera(kc=KC):
    return camgeom.PinholeCamera(camgeom.Intrinsics(FC[0], FC[1], CC[0], CC[1]), distortion=kc)


PINCUSHION = [0.2, 0.05, 0.001, -0.001]


def border(w, h, per_pixel=4):
    """Pixel centres along the border of a w x h image."""
    xs = np.linspace(0, w - 1, (w - 1) * per_pixel + 1)
    ys = np.linspace(0, h - 1, (h - 1) * per_pixel + 1)
    return np.concatenate([np.c_[xs, np.zeros_like(xs)], np.c_[xs, np.full_like(xs, h - 1)], np.c_[np.zeros_like(ys), ys], np.c_[np.full_like(ys, w - 1), ys]])


def to_view(cam, new_k, pixels):
    """Where source pixels land in the undistorted view (Newton undistortion, then K')."""
    ideal, ok = cam.distortion.ideal_from_distorted(cam.intrinsics.normalized_from_pixel(pixels))
    assert ok.all()
    return new_k.pixel_from_normalized(ideal)


@pytest.mark.parametrize("keep", ["all", "valid"])
def test_maps_agree_with_opencv(keep):
    cv2 = pytest.importorskip("cv2")
    cam = bouguet_camera()
    mx, my, new_k = camgeom.undistortion_maps(cam, (W, H), keep=keep)
    assert mx.shape == my.shape == (H, W) and mx.dtype == np.float64
    K = cam.intrinsics.K
    cx, cy = cv2.initUndistortRectifyMap(K, np.array(KC), None, new_k.K, (W, H), cv2.CV_32FC1)
    # Bouguet's lens does not fold (d(r radial)/dr > 0 for all r), so every entry is finite.
    assert np.isfinite(mx).all() and np.isfinite(my).all()
    # OpenCV evaluates the same closed-form model in double and stores float32: rounding of
    # values up to ~1000 px in float32 is 6e-5 px; 1e-4 px leaves room for its other roundings.
    np.testing.assert_allclose(mx, cx, atol=1e-4, rtol=0)
    np.testing.assert_allclose(my, cy, atol=1e-4, rtol=0)


@pytest.mark.parametrize("kc", [KC, PINCUSHION])
def test_keep_valid_has_a_source_for_every_pixel(kc):
    cam = bouguet_camera(kc)
    img = np.random.default_rng(1).integers(0, 255, (H, W, 3), dtype=np.uint8)
    out, mask, new_k = camgeom.undistort_image(img, cam, keep="valid")
    assert out.shape == img.shape and out.dtype == np.uint8 and mask.shape == (H, W)
    assert mask.all()
    mx, my, _ = camgeom.undistortion_maps(cam, (W, H), new_intrinsics=new_k)
    # every source point is inside the pixel-centre rectangle; 1e-3 px: the border is handled as
    # a polygon through samples 1/4 px apart (within 1e-4 px of the curve), plus rounding
    assert mx.min() > -1e-3 and mx.max() < W - 1 + 1e-3 and my.min() > -1e-3 and my.max() < H - 1 + 1e-3
    # maximal: the view 1 % wider (about the same output centre) reaches outside the source
    wider = camgeom.Intrinsics(new_k.fx / 1.01, new_k.fy / 1.01, (new_k.cx - 319.5) / 1.01 + 319.5, (new_k.cy - 239.5) / 1.01 + 239.5)
    _, wmask, _ = camgeom.undistort_image(img, cam, new_intrinsics=wider)
    assert not wmask.all()


@pytest.mark.parametrize("kc", [KC, PINCUSHION])
def test_keep_all_contains_every_source_pixel(kc):
    cam = bouguet_camera(kc)
    size = (800, 560)
    _, _, new_k = camgeom.undistortion_maps(cam, (W, H), keep="all", size=size)
    q = to_view(cam, new_k, border(W, H, per_pixel=8))
    # 1e-6 px: rounding; the choice is tight on at least one axis
    assert q[:, 0].min() > -1e-6 and q[:, 0].max() < size[0] - 1 + 1e-6
    assert q[:, 1].min() > -1e-6 and q[:, 1].max() < size[1] - 1 + 1e-6
    span = np.ptp(q, axis=0)
    assert max(span[0] / (size[0] - 1), span[1] / (size[1] - 1)) > 1 - 1e-6
    # the image of the source's interior is all valid: every source pixel centre is kept
    img = np.full((H, W), 200, np.uint8)
    out, mask, k2 = camgeom.undistort_image(img, cam, keep="all", size=size)
    assert k2 == new_k
    inner = np.round(to_view(cam, new_k, border(W, H, per_pixel=1) * 0.9 + [0.05 * (W - 1), 0.05 * (H - 1)])).astype(int)
    assert mask[inner[:, 1], inner[:, 0]].all()
    if kc is KC:
        assert not mask.all()  # barrel: the corners of the view have no source


def straightness(corners, rows, cols):
    """RMS distance (px) of checkerboard corners to the best line through each row and column."""
    g = corners.reshape(rows, cols, 2)
    res = []
    for line in [*g, *g.transpose(1, 0, 2)]:
        c = line - line.mean(axis=0)
        res.append(np.linalg.svd(c, compute_uv=False)[1] ** 2 / len(line))
    return float(np.sqrt(np.mean(res)))


def test_undistorted_real_image_has_straight_lines():
    from camgeom.imageio import read_image

    img = read_image(shared("bouguet_calib_example", "Image1.tif"))
    cam = bouguet_camera()
    found = camgeom.find_checkerboard(img, (12, 13))
    assert found
    out, mask, new_k = camgeom.undistort_image(img, cam, keep="valid")
    assert mask.all()
    after = camgeom.find_checkerboard(out, (12, 13))
    assert after
    before_rms = straightness(found.corners, 13, 12)
    after_rms = straightness(after.corners, 13, 12)
    # The floor: the detected corners themselves undistorted (Newton) into the same view are
    # as straight as the detector's noise and the published model allow.
    ideal, ok = cam.distortion.ideal_from_distorted(cam.intrinsics.normalized_from_pixel(found.corners))
    floor_rms = straightness(new_k.pixel_from_normalized(ideal), 13, 12)
    # Measured on Image1: 0.323 px before (Bouguet's barrel lens bends the board's lines),
    # 0.094 px after, floor 0.093 px (OpenCV's cv2.undistort into the same K: 0.094 px). 0.01 px
    # above the floor is the resampling's share (interpolated image, corners re-detected); a
    # factor 3 below the original fails if the view or the maps were off by a fraction of the lens.
    assert before_rms > 0.25
    assert after_rms < floor_rms + 0.01 and after_rms < before_rms / 3


def test_chapter_radial_lens_undistorts_by_eq4():
    d = camgeom.Distortion.chapter_radial(0.15, 0.02)
    cam = camgeom.PinholeCamera(camgeom.Intrinsics(600.0, 600.0, 320.0, 240.0), distortion=d)
    mx, my, new_k = camgeom.undistortion_maps(cam, (W, H), keep="valid")
    ys, xs = np.mgrid[0:H:37, 0:W:41]
    src = np.c_[mx[ys, xs].ravel(), my[ys, xs].ravel()]
    ideal, ok = d.ideal_from_distorted(cam.intrinsics.normalized_from_pixel(src))  # Eq. 4, closed form
    assert ok.all()
    want = new_k.normalized_from_pixel(np.c_[xs.ravel(), ys.ravel()].astype(float))
    # Newton inversion of Eq. 4 to rounding level on normalised values < 1
    np.testing.assert_allclose(ideal, want, atol=1e-12, rtol=0)


def test_no_distortion_is_the_identity():
    cam = camgeom.PinholeCamera(camgeom.Intrinsics(500.0, 500.0, 319.5, 239.5))
    img = np.random.default_rng(2).random((H, W), dtype=np.float32)
    before = img.copy()
    out, mask, new_k = camgeom.undistort_image(img, cam, keep="valid", interpolation="nearest")
    np.testing.assert_array_equal(img, before)  # inputs are never modified
    # no lens, same size: K' = K, and the maps are the pixel grid up to the view search's
    # rounding (1e-6 px), so nearest-neighbour sampling returns the image itself
    np.testing.assert_allclose(new_k.K, cam.intrinsics.K, atol=1e-6)
    np.testing.assert_array_equal(out, img)
    assert mask.all()


def test_bad_arguments():
    cam = bouguet_camera()
    img = np.zeros((H, W), np.uint8)
    with pytest.raises(errors.InvalidArgumentError, match="keep"):
        camgeom.undistort_image(img, cam, keep="some")
    with pytest.raises(errors.InvalidArgumentError, match="size"):
        camgeom.undistort_image(img, cam, size=(0, 10))
    with pytest.raises(errors.InvalidArgumentError, match="interpolation"):
        camgeom.undistort_image(img, cam, interpolation="lanczos")
    with pytest.raises(errors.InvalidArgumentError, match="image"):
        camgeom.undistort_image(np.zeros((4, 4, 7), np.uint8), cam)
    with pytest.raises(errors.InvalidArgumentError, match="image_size"):
        camgeom.undistortion_maps(cam, (0, 480))
    with pytest.raises(errors.InvalidArgumentError, match="image_size"):
        camgeom.undistortion_maps(cam, (1, 480))
    with pytest.raises(errors.InvalidArgumentError, match="keep"):
        camgeom.undistortion_maps(cam, (W, H), keep="valid", new_intrinsics=cam.intrinsics)
    with pytest.raises(TypeError):
        camgeom.undistortion_maps(cam, (W, H), "valid")  # options are keyword-only
    # a lens that folds over inside the image: no undistorted view of the whole image exists
    folding = camgeom.PinholeCamera(camgeom.Intrinsics(200.0, 200.0, 320.0, 240.0), distortion=[-0.3, 0.0, 0.0, 0.0])
    with pytest.raises(errors.DegenerateGeometryError, match="folds over"):
        camgeom.undistortion_maps(folding, (W, H))


def test_cli_end_to_end(tmp_path, capsys):
    from camgeom.camera_io import CameraFile, write_camera
    from camgeom.cli import main
    from camgeom.imageio import read_image, write_image

    cam = bouguet_camera()
    write_camera(tmp_path / "camera.json", CameraFile(cam, image_size=(W, H)))
    img = np.random.default_rng(3).integers(0, 255, (H, W), dtype=np.uint8)
    write_image(tmp_path / "a.png", img)
    write_image(tmp_path / "b.png", img[::-1].copy())
    out_dir = tmp_path / "out"
    rc = main(["undistort", "--camera", str(tmp_path / "camera.json"), str(tmp_path / "a.png"), str(tmp_path / "b.png"), "-o", str(out_dir), "--keep", "valid"])
    assert rc == 0
    text = capsys.readouterr().out
    want, _, new_k = camgeom.undistort_image(img, cam, keep="valid")
    np.testing.assert_array_equal(read_image(out_dir / "a.png"), want)
    assert read_image(out_dir / "b.png").shape == (H, W)
    assert "new K (keep=valid)" in text and f"{new_k.fx:.6f}"[:6] in text
    # an image of another size than the camera file's is refused
    write_image(tmp_path / "small.png", img[:100, :100].copy())
    rc = main(["undistort", "--camera", str(tmp_path / "camera.json"), str(tmp_path / "small.png"), "-o", str(out_dir)])
    assert rc == 2 and "calibrated for 640 x 480" in capsys.readouterr().err


def test_pinhole_camera_matrix_interface():
    plain = camgeom.PinholeCamera(camgeom.Intrinsics(FC[0], FC[1], CC[0], CC[1]), rvec=[0.1, 0.2, -0.1], T=[0.1, 0.0, 2.0])
    assert plain.kind == "pinhole"
    np.testing.assert_array_equal(plain.matrix(), plain.projection_matrix)
    assert list(plain.parameters()) == ["fx", "fy", "cx", "cy", "skew", "rx", "ry", "rz", "tx", "ty", "tz"]
    with pytest.raises(errors.InvalidArgumentError, match="brown_conrady lens is not a matrix camera"):
        bouguet_camera().matrix()


@pytest.mark.parametrize("kc", [KC, PINCUSHION])
def test_float32_maps_are_the_float64_maps_rounded(kc):
    cv2 = pytest.importorskip("cv2")
    cam = bouguet_camera(kc)
    ax, ay, new_k = camgeom.undistortion_maps(cam, (W, H), keep="all")
    bx, by, k32 = camgeom.undistortion_maps(cam, (W, H), keep="all", dtype="float32")
    assert bx.dtype == by.dtype == np.float32 and bx.shape == (H, W) and k32.K.tolist() == new_k.K.tolist()
    # round to nearest: within half a float32 ulp of the float64 value (2^-24 relative), NaN alike
    for a, b in ((ax, bx), (ay, by)):
        assert (np.isnan(a) == np.isnan(b)).all()
        fin = np.isfinite(a)
        assert (np.abs(b[fin].astype(np.float64) - a[fin]) <= np.abs(a[fin]) * 2.0**-24).all()
    # and OpenCV's float32 maps of the same lens: its own float32 rounding plus ours, 1e-4 px at ~1000 px
    cx, cy = cv2.initUndistortRectifyMap(cam.intrinsics.K, np.array(kc), None, new_k.K, (W, H), cv2.CV_32FC1)
    fin = np.isfinite(bx)
    np.testing.assert_allclose(bx[fin], cx[fin], atol=1e-4, rtol=0)
    np.testing.assert_allclose(by[fin], cy[fin], atol=1e-4, rtol=0)
    with pytest.raises(errors.InvalidArgumentError, match="dtype"):
        camgeom.undistortion_maps(cam, (W, H), dtype="float16")


@pytest.mark.parametrize("kc", [KC, PINCUSHION, [-0.3, 0.08, 0.002, -0.001, 0.0]])
def test_keep_valid_border_maps_inside_the_source_exactly(kc):
    cam = bouguet_camera(kc)
    for size in ((W, H), (500, 500), (900, 300)):
        mx, my, new_k = camgeom.undistortion_maps(cam, (W, H), keep="valid", size=size)
        edge = np.zeros(mx.shape, bool)
        edge[[0, -1], :] = edge[:, [0, -1]] = True
        # the view is sized on its own border pixel centres: no tolerance there (corners included)
        assert mx[edge].min() >= 0 and mx[edge].max() <= W - 1 and my[edge].min() >= 0 and my[edge].max() <= H - 1
        # inside pixels follow from the border (1e-9 px: rounding of a 1000 px map value)
        assert mx.min() > -1e-9 and mx.max() < W - 1 + 1e-9 and my.min() > -1e-9 and my.max() < H - 1 + 1e-9
        # and it touches the source's border: some border pixel is within 1e-6 px of an edge
        gap = np.minimum.reduce([mx[edge], W - 1 - mx[edge], my[edge], H - 1 - my[edge]])
        assert gap.min() < 1e-6


def test_undistort_image_equals_remap_of_the_maps():
    # the image is undistorted with its source points computed on the fly: the same points as the maps
    img = np.random.default_rng(3).integers(0, 255, (H, W, 3), dtype=np.uint8)
    fish = camgeom.Camera("OPENCV_FISHEYE", [320.0, 319.0, 319.5, 239.5, -0.013, -0.0034, 0.0021, -0.0005])
    for cam, kw in ((bouguet_camera(), {"keep": "all"}), (bouguet_camera(PINCUSHION), {"keep": "valid"}), (fish, {"view": "lonlat", "fov": 150.0})):
        for interpolation in ("bilinear", "bicubic"):
            out, mask, view = camgeom.undistort_image(img, cam, interpolation=interpolation, size=(700, 420), **kw)
            mx, my, _ = camgeom.undistortion_maps(cam, (W, H), size=(700, 420), **kw)
            want, wmask = camgeom.remap(img, mx, my, interpolation=interpolation)
            np.testing.assert_array_equal(out, want)
            np.testing.assert_array_equal(mask, wmask)


def test_undistortion_view_is_the_view_of_the_maps():
    fish = camgeom.Camera("OPENCV_FISHEYE", [320.0, 319.0, 319.5, 239.5, -0.013, -0.0034, 0.0021, -0.0005])
    for cam in (bouguet_camera(), bouguet_camera(PINCUSHION), fish):
        for keep in ("all", "valid"):
            view = camgeom.undistortion_view(cam, (W, H), keep=keep, size=(500, 400))
            *_, want = camgeom.undistortion_maps(cam, (W, H), keep=keep, size=(500, 400))
            got = view.K if isinstance(view, camgeom.Intrinsics) else view.params
            np.testing.assert_array_equal(got, want.K if isinstance(want, camgeom.Intrinsics) else want.params)
    with pytest.raises(errors.InvalidArgumentError, match="keep"):
        camgeom.undistortion_view(bouguet_camera(), (W, H), keep="most")
