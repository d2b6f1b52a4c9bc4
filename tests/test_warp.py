"""warp_perspective and remap: boundary, exactness against float64 references, OpenCV, graf."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom.errors import DegenerateGeometryError, InvalidArgumentError
from conftest import shared

cv2 = pytest.importorskip("cv2")

# Mild rotation, scale and perspective: a generic homography for a ~64x48 image.
H = np.array([[0.9, 0.12, 3.3], [-0.08, 1.05, 1.7], [0.0011, -0.0007, 1.0]])


def random_image(rng, h, w, c, dtype):
    shape = (h, w) if c == 0 else (h, w, c)
    if dtype == np.float32:
        return rng.random(shape, dtype=np.float32)
    return rng.integers(0, np.iinfo(dtype).max + 1, size=shape, dtype=dtype)


def source_points(Hm, w, h):
    """Source coordinates (float64, exact) of every destination pixel of a w x h output."""
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    p = np.linalg.inv(Hm) @ np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    return (p[0] / p[2]).reshape(h, w), (p[1] / p[2]).reshape(h, w)


def bilinear_reference(img, sx, sy):
    """Bilinear in float64 with the edge replicated; img (H, W, C)."""
    hh, ww = img.shape[:2]
    x0, y0 = np.floor(sx), np.floor(sy)
    fx, fy = (sx - x0)[..., None], (sy - y0)[..., None]
    i0, j0 = x0.astype(int), y0.astype(int)
    f = img.astype(np.float64)

    def at(i, j):
        return f[np.clip(j, 0, hh - 1), np.clip(i, 0, ww - 1)]

    top = (1 - fx) * at(i0, j0) + fx * at(i0 + 1, j0)
    bot = (1 - fx) * at(i0, j0 + 1) + fx * at(i0 + 1, j0 + 1)
    return (1 - fy) * top + fy * bot


def footprint(sx, sy, w, h):
    return (sx >= -0.5) & (sx < w - 0.5) & (sy >= -0.5) & (sy < h - 0.5)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
@pytest.mark.parametrize("c", [0, 1, 2, 3, 4])
def test_shapes_dtypes_and_mask(rng, dtype, c):
    img = random_image(rng, 48, 64, c, dtype)
    before = img.copy()
    out, mask = camgeom.warp_perspective(img, H, size=(70, 50))
    assert out.dtype == dtype and out.shape == ((50, 70) if c == 0 else (50, 70, c))
    assert mask.dtype == np.bool_ and mask.shape == (50, 70)
    np.testing.assert_array_equal(img, before)
    sx, sy = source_points(H, 70, 50)
    inside = footprint(sx, sy, 64, 48)
    # Away from the footprint's edge (1e-9 px) the float64 reference decides without ambiguity.
    edge = np.minimum.reduce([np.abs(sx + 0.5), np.abs(sx - 63.5), np.abs(sy + 0.5), np.abs(sy - 47.5)]) < 1e-9
    np.testing.assert_array_equal(mask[~edge], inside[~edge])
    assert 0 < mask.sum() < mask.size


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_bilinear_within_half_lsb_of_float64(rng, dtype):
    img = random_image(rng, 48, 64, 3, dtype)
    out, mask = camgeom.warp_perspective(img, H, size=(70, 50), border="replicate")
    sx, sy = source_points(H, 70, 50)
    ref = bilinear_reference(img, sx, sy)
    err = np.abs(out.astype(np.float64) - ref)[mask]
    # Correct rounding gives at most 0.5 LSB; f32 blending adds < 1e-3 LSB even at 65535 ... 1 ulp of
    # f32 at 65535 is 0.004, so allow 0.5 + 0.01.
    assert err.max() <= 0.5 + 0.01
    assert mask.sum() > 2000


def test_float32_bilinear_matches_float64(rng):
    img = random_image(rng, 48, 64, 0, np.float32)
    out, mask = camgeom.warp_perspective(img, H, size=(70, 50), border="replicate")
    sx, sy = source_points(H, 70, 50)
    ref = bilinear_reference(img[..., None], sx, sy)[..., 0]
    # Values in [0, 1) blended in f32: a few ulps (1e-7) after the f64 -> f32 weight rounding.
    assert np.abs(out - ref).max() < 1e-6


def test_nearest_is_exact(rng):
    img = random_image(rng, 48, 64, 3, np.uint8)
    out, mask = camgeom.warp_perspective(img, H, size=(70, 50), interpolation="nearest")
    sx, sy = source_points(H, 70, 50)
    ix, iy = np.floor(sx + 0.5).astype(int), np.floor(sy + 0.5).astype(int)
    np.testing.assert_array_equal(out[mask], img[iy[mask], ix[mask]])
    np.testing.assert_array_equal(out[~mask], 0)


def test_bicubic_is_keys_catmull_rom(rng):
    img = random_image(rng, 48, 64, 0, np.float32)
    out, mask = camgeom.warp_perspective(img, H, size=(70, 50), interpolation="bicubic", border="replicate")
    sx, sy = source_points(H, 70, 50)

    def keys(s):
        s = np.abs(s)
        a = -0.5
        return np.where(s < 1, ((a + 2) * s - (a + 3)) * s * s + 1, np.where(s < 2, ((a * s - 5 * a) * s + 8 * a) * s - 4 * a, 0))

    x0, y0 = np.floor(sx).astype(int), np.floor(sy).astype(int)
    ref = np.zeros_like(sx)
    for j in range(-1, 3):
        for i in range(-1, 3):
            wgt = keys(sx - (x0 + i)) * keys(sy - (y0 + j))
            ref += wgt * img[np.clip(y0 + j, 0, 47), np.clip(x0 + i, 0, 63)]
    # f32 accumulation of 16 terms of size <= 1.2: 1e-6.
    assert np.abs(out - ref)[mask].max() < 2e-6


def smooth_image(h, w):
    """A smooth RGB pattern: gradients at most ~6 LSB per pixel, for comparing with OpenCV."""
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    chans = [127.5 + 120 * np.sin(xs / 23.0 + k) * np.cos(ys / 31.0 - k) for k in range(3)]
    return np.stack(chans, axis=-1).round().astype(np.uint8), 120 * (1 / 23.0 + 1 / 31.0)


@pytest.mark.parametrize("inverse_flag", [False, True])
def test_agrees_with_opencv_within_its_quantisation(inverse_flag):
    img, grad = smooth_image(240, 320)
    Hm = np.array([[0.85, 0.1, 20.0], [-0.07, 0.95, 12.0], [2e-4, -1e-4, 1.0]])
    if inverse_flag:
        ref = cv2.warpPerspective(img, np.linalg.inv(Hm), (330, 250), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)
    else:
        ref = cv2.warpPerspective(img, Hm, (330, 250), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    out, mask = camgeom.warp_perspective(img, Hm, size=(330, 250), border="replicate")
    diff = np.abs(out.astype(int) - ref.astype(int))
    # OpenCV rounds the source point to 1/32 px (error <= 1/64 px per axis, so <= grad/32 LSB for
    # a gradient of at most `grad` LSB/px in each direction), blends with 1/1024 fixed-point
    # weights (< 0.25 LSB) and rounds; camgeom rounds correctly (0.5 LSB): their difference is
    # bounded by grad/32 + 0.25 + 0.5 + 0.5.
    tol = grad / 32 + 1.25
    assert diff.max() <= np.floor(tol), (diff.max(), tol)
    # Most pixels agree exactly or within one LSB: the quantisation is small but not nothing.
    assert np.mean(diff <= 1) > 0.99
    assert mask.mean() > 0.5


def test_matches_opencv_with_constant_border_inside_the_source():
    img, _ = smooth_image(120, 160)
    Hm = np.array([[1.1, 0.05, -10.0], [0.02, 1.05, -5.0], [1e-4, 2e-4, 1.0]])
    ref = cv2.warpPerspective(img, Hm, (160, 120), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=(9, 9, 9))
    out, mask = camgeom.warp_perspective(img, Hm, size=(160, 120), interpolation="nearest", border_value=9)
    # Nearest: OpenCV rounds the same exact point (its 1/32 quantisation is not used for nearest),
    # so only points within rounding error of a pixel boundary may differ.
    assert np.mean(np.all(out == ref, axis=-1)) > 0.999


def test_graf_img1_warped_by_H1to3p_lines_up_with_img3():
    from camgeom.imageio import read_image

    img1 = read_image(shared("graf", "img1.png"))
    img3 = read_image(shared("graf", "img3.png"))
    Hm = np.loadtxt(shared("graf", "H1to3p"))
    h, w = img3.shape[:2]
    warped, mask = camgeom.warp_perspective(img1, Hm, size=(w, h))

    def ncc(a, b, m):
        a = a[m].astype(np.float64).ravel()
        b = b[m].astype(np.float64).ravel()
        a, b = a - a.mean(), b - b.mean()
        return float(a @ b / np.sqrt((a @ a) * (b @ b)))

    aligned = ncc(warped, img3, mask)
    unwarped = ncc(img1, img3, np.ones((h, w), bool))
    # Measured 0.876 vs 0.078: the ground-truth homography aligns the wall.
    assert aligned > 0.8 and unwarped < 0.4, (aligned, unwarped)
    # Pixels mapped from outside img1 are invalid; those whose bilinear taps are all outside
    # (source point beyond the centres' rectangle by 1 px) are the border value, black.
    sx, sy = source_points(Hm, w, h)
    inside = footprint(sx, sy, img1.shape[1], img1.shape[0])
    assert np.mean(mask == inside) > 0.9999
    reach = (sx > -1) & (sx < img1.shape[1]) & (sy > -1) & (sy < img1.shape[0])
    assert not warped[~reach].any()
    assert warped[~mask].any()  # the half-pixel rim outside the footprint blends with black


def test_auto_bounds_contain_every_warped_corner(rng):
    img = random_image(rng, 48, 64, 3, np.uint8)
    for Hm in [H, np.array([[1, 0, -12.25], [0, 1, 40.5], [0, 0, 1.0]]), np.array([[0.5, -0.6, 3.0], [0.7, 0.4, -9.0], [1e-3, 2e-3, 1.0]])]:
        out, mask, (x0, y0) = camgeom.warp_perspective(img, Hm, auto_bounds=True)
        hh, ww = mask.shape
        corners = np.array([[-0.5, -0.5, 1], [63.5, -0.5, 1], [63.5, 47.5, 1], [-0.5, 47.5, 1]]) @ Hm.T
        cx, cy = corners[:, 0] / corners[:, 2] - x0, corners[:, 1] / corners[:, 2] - y0
        # The corners are the ends of half-open footprints: inside or on the canvas's far edges.
        assert np.all((cx >= -0.5) & (cx <= ww - 0.5) & (cy >= -0.5) & (cy <= hh - 0.5))
        # Same as warping with the offset composed into the homography.
        T = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1.0]])
        again, mask2 = camgeom.warp_perspective(img, T @ Hm, size=(ww, hh))
        np.testing.assert_array_equal(mask, mask2)
        assert np.abs(again.astype(int) - out.astype(int)).max() <= 1  # T @ Hm rounds differently
    # A pure translation by a non-integer offset keeps every source pixel.
    _, mask, off = camgeom.warp_perspective(img, np.array([[1, 0, -12.25], [0, 1, 40.5], [0, 0, 1.0]]), auto_bounds=True)
    assert off == (-13, 40) and mask.sum() == 48 * 64
    out, mask, off = camgeom.warp_perspective(img, np.eye(3), auto_bounds=True)
    assert off == (0, 0) and mask.shape == (48, 64) and mask.all()
    np.testing.assert_array_equal(out, img)


def test_horizon_pixels_are_invalid():
    img = np.full((8, 16), 200, np.uint8)
    Hm = np.array([[1, 0, 0], [0, 1, 0], [1 / 20, 0, 1.0]])
    for border in ["constant", "replicate", "reflect"]:
        out, mask = camgeom.warp_perspective(img, Hm, size=(40, 8), border=border, border_value=7)
        assert not mask[:, 20:].any()
        assert (out[:, 21:] == (7 if border == "constant" else 0)).all()
    with pytest.raises(DegenerateGeometryError):
        camgeom.warp_perspective(img, np.array([[1, 0, 0], [0, 1, 0], [-1 / 8, 0, 1.0]]), auto_bounds=True)


def test_borders(rng):
    img = random_image(rng, 6, 5, 0, np.uint8)
    shift = np.array([[1, 0, 3.0], [0, 1, 2.0], [0, 0, 1]])  # dst = src + (3, 2)
    cases = {"replicate": cv2.BORDER_REPLICATE, "reflect": cv2.BORDER_REFLECT, "reflect101": cv2.BORDER_REFLECT_101}
    for name, flag in cases.items():
        out, mask = camgeom.warp_perspective(img, shift, size=(12, 12), interpolation="nearest", border=name)
        ref = cv2.copyMakeBorder(img, 2, 4, 3, 4, flag)
        np.testing.assert_array_equal(out, ref, err_msg=name)
    dst = np.full((12, 12), 99, np.uint8)
    out, mask = camgeom.warp_perspective(img, shift, interpolation="nearest", border="transparent", dst=dst)
    assert (dst == 99).all()
    np.testing.assert_array_equal(out[2:8, 3:8], img)
    assert (out[~mask] == 99).all() and mask.sum() == 30


def test_threads_and_layouts_give_the_same_result(rng):
    img = random_image(rng, 60, 80, 3, np.uint8)
    ref, m = camgeom.warp_perspective(img, H, threads=1)
    for threads in [0, 2, 3]:
        out, m2 = camgeom.warp_perspective(img, H, threads=threads)
        np.testing.assert_array_equal(out, ref)
    big = random_image(rng, 90, 200, 3, np.uint8)
    for view in [big[10:70, 30:110], big[::-1][30:90, :80], np.asfortranarray(big[:60, :80]), big[:60, :160:2]]:
        a, _ = camgeom.warp_perspective(view, H)
        b, _ = camgeom.warp_perspective(np.ascontiguousarray(view), H)
        np.testing.assert_array_equal(a, b)
    gray = random_image(rng, 60, 80, 1, np.uint16)
    a, _ = camgeom.warp_perspective(gray, H)
    b, _ = camgeom.warp_perspective(gray[:, :, 0], H)
    np.testing.assert_array_equal(a[:, :, 0], b)


def test_recycled_output_buffers_are_never_shared(rng):
    # Outputs of 256 kB and more go back to a pool when numpy frees them and are reused by the
    # next warp of about their size: a live result must never be written again, a reused buffer
    # must be written whole (it holds the previous result), and its array must own its data.
    a, b = random_image(rng, 300, 500, 3, np.uint8), random_image(rng, 300, 500, 3, np.uint8)
    ref_a, mask_a = camgeom.warp_perspective(a, H, size=(700, 400), threads=1)
    ref_b, mask_b = camgeom.warp_perspective(b, H, size=(700, 400), threads=1)
    keep_a, keep_b = ref_a.copy(), ref_b.copy()
    out, mask = camgeom.warp_perspective(a, H, size=(700, 400), threads=1)
    np.testing.assert_array_equal(ref_a, keep_a)  # not overwritten while alive
    np.testing.assert_array_equal(out, keep_a)
    del ref_a, ref_b, out, mask
    for img, want in [(b, keep_b), (a, keep_a), (b, keep_b)]:
        out, mask = camgeom.warp_perspective(img, H, size=(700, 400), threads=1)
        np.testing.assert_array_equal(out, want)
        np.testing.assert_array_equal(mask, mask_b)
        assert out.flags.writeable and out.flags.c_contiguous and mask.dtype == bool
        out[:] = 0  # the user's to write; the next warp does not see it
        del out, mask


def test_remap_is_the_same_engine(rng):
    img = random_image(rng, 48, 64, 3, np.uint8)
    sx, sy = source_points(H, 70, 50)
    out, mask = camgeom.remap(img, sx, sy, border="replicate")
    ref = bilinear_reference(img, sx, sy)
    assert np.abs(out - ref).max() <= 0.5 + 1e-3  # correct rounding of the float64 value
    np.testing.assert_array_equal(mask, footprint(sx, sy, 64, 48))
    cvref = cv2.remap(img, sx.astype(np.float32), sy.astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # OpenCV quantises to 1/32 px; on random pixels (gradient up to 255 LSB/px) that is up to
    # 255/32 ~ 8 LSB, plus rounding.
    assert np.abs(out.astype(int) - cvref).max() <= 9
    sx[0, 0] = np.nan
    out, mask = camgeom.remap(img, sx, sy, border_value=(1, 2, 3))
    assert not mask[0, 0] and tuple(out[0, 0]) == (1, 2, 3)
    ys, xs = np.mgrid[0:48, 0:64]
    same, mask = camgeom.remap(img, xs, ys)
    np.testing.assert_array_equal(same, img)
    assert mask.all()


@pytest.mark.parametrize(
    "kwargs, arg",
    [
        (dict(image=np.zeros((4, 4), np.float64)), "image"),
        (dict(image=np.zeros((4, 4, 5), np.uint8)), "image"),
        (dict(image=np.zeros((4,), np.uint8)), "image"),
        (dict(image=np.zeros((0, 4), np.uint8)), "image"),
        (dict(dst_from_src=np.eye(2)), "dst_from_src"),
        (dict(dst_from_src=np.full((3, 3), np.nan)), "dst_from_src"),
        (dict(interpolation="linear"), "interpolation"),
        (dict(border="wrap"), "border"),
        (dict(border_value=(1, 2)), "border_value"),
        (dict(border_value=300), "border_value"),
        (dict(size=(0, 4)), "size"),
        (dict(size=(-3, 4)), "size"),
        (dict(threads=-1), "threads"),
        (dict(dst=np.zeros((4, 4), np.uint16)), "dst"),
        (dict(dst=np.zeros((4, 4, 3), np.uint8)), "dst"),
        (dict(auto_bounds=True, size=(4, 4)), "size"),
    ],
)
def test_bad_inputs_name_the_argument(kwargs, arg):
    call = dict(image=np.zeros((4, 4), np.uint8), dst_from_src=np.eye(3))
    call.update(kwargs)
    image, Hm = call.pop("image"), call.pop("dst_from_src")
    with pytest.raises(InvalidArgumentError, match=arg):
        camgeom.warp_perspective(image, Hm, **call)


def test_singular_homography_is_degenerate():
    with pytest.raises(DegenerateGeometryError):
        camgeom.warp_perspective(np.zeros((4, 4), np.uint8), np.array([[1, 2, 3], [2, 4, 6], [0, 0, 1.0]]))


def test_remap_bad_inputs():
    img = np.zeros((4, 4), np.uint8)
    with pytest.raises(InvalidArgumentError, match="map_y"):
        camgeom.remap(img, np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(InvalidArgumentError, match="map_x"):
        camgeom.remap(img, np.zeros(3), np.zeros(3))
    with pytest.raises(InvalidArgumentError, match="dst"):
        camgeom.remap(img, np.zeros((3, 3)), np.zeros((3, 3)), dst=np.zeros((4, 4), np.uint8))
