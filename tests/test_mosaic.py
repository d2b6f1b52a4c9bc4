"""mosaic(): canvas = union of footprints (graf), the five blends, gain compensation, boundary."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom.errors import DegenerateGeometryError, InvalidArgumentError
from conftest import shared

PIL = pytest.importorskip("PIL.Image")
ndimage = pytest.importorskip("scipy.ndimage")

# A mild homography with perspective for a 40x30 image.
H = np.array([[1.1, 0.1, 12.3], [-0.05, 0.95, 7.7], [0.0008, -0.0005, 1.0]])
BLENDS = ["first", "last", "average", "feather", "multiband"]


def translation(tx, ty):
    return np.array([[1.0, 0, tx], [0, 1.0, ty], [0, 0, 1.0]])


def graf():
    img1 = np.asarray(PIL.open(shared("graf", "img1.png")).convert("RGB"))
    img3 = np.asarray(PIL.open(shared("graf", "img3.png")).convert("RGB"))
    h13 = np.loadtxt(shared("graf", "H1to3p"))
    return img1, img3, h13


def footprint_in_canvas(ref_from_image, w, h, offset, shape):
    """Independent footprint: pixel centres inside the warped image rectangle, by the signs of
    cross products with the four warped edges (the quadrilateral is convex: w > 0 on it).
    Returns (inside, distance of each centre to the nearest edge line, pixels)."""
    corners = np.array([[-0.5, -0.5, 1], [w - 0.5, -0.5, 1], [w - 0.5, h - 0.5, 1], [-0.5, h - 0.5, 1]]).T
    q = ref_from_image @ corners
    q = (q[:2] / q[2]).T
    ys, xs = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    px, py = xs + offset[0], ys + offset[1]
    signed = []
    for k in range(4):
        a, b = q[k], q[(k + 1) % 4]
        e = b - a
        signed.append((e[0] * (py - a[1]) - e[1] * (px - a[0])) / np.hypot(*e))
    signed = np.stack(signed)
    # The corner order keeps the interior on one side; take that side's sign.
    e0, e1 = q[1] - q[0], q[2] - q[1]
    orient = np.sign(e0[0] * e1[1] - e0[1] * e1[0])
    signed *= orient
    return (signed > 0).all(axis=0), np.abs(signed).min(axis=0)


def test_graf_mosaic_covers_exactly_the_union_of_the_footprints():
    img1, img3, h13 = graf()
    res = camgeom.mosaic([img1, img3], [h13, np.eye(3)])
    alpha = res.image[..., 3]
    assert res.image.shape[2] == 4 and res.image.dtype == np.uint8
    assert set(np.unique(alpha)) == {0, 255}
    h, w = img1.shape[:2]
    in1, d1 = footprint_in_canvas(h13, w, h, res.offset, alpha.shape)
    in3, d3 = footprint_in_canvas(np.eye(3), w, h, res.offset, alpha.shape)
    union = in1 | in3
    # Pixel centres within 1e-6 px of an edge are left out: the warp's footprint is half-open
    # ([-0.5, w - 0.5)), and the engine and numpy round the edge differently. For img3 (identity)
    # no centre is that close (edges at half-integers); for img1 a handful at most.
    near = ((d1 < 1e-6) & ~in3) | ((d3 < 1e-6) & ~in1)
    assert near.sum() < 10
    covered = alpha == 255
    assert np.array_equal(covered[~near], union[~near])
    # The canvas is the union's bounding box of pixel centres: every border row/column is used.
    assert covered[0].any() and covered[-1].any() and covered[:, 0].any() and covered[:, -1].any()
    # Transparent pixels are black.
    assert not res.image[~covered].any()
    # img3 is the reference: it lands unresampled at -offset.
    x, y = -res.offset[0], -res.offset[1]
    np.testing.assert_array_equal(res.canvas_from_image[1], translation(x, y))


def test_graf_first_and_last_in_the_overlap():
    img1, img3, h13 = graf()
    first = camgeom.mosaic([img1, img3], [h13, np.eye(3)], blend="first")
    last = camgeom.mosaic([img1, img3], [h13, np.eye(3)], blend="last")
    assert first.offset == last.offset
    x, y = -first.offset[0], -first.offset[1]
    h, w = img3.shape[:2]
    in1, _ = footprint_in_canvas(h13, img1.shape[1], img1.shape[0], first.offset, first.image.shape[:2])
    in3 = np.zeros_like(in1)
    in3[y : y + h, x : x + w] = True
    # The warp of img1 alone, as the engine does it (the mosaic warps in float32, rounds once).
    warped1, mask1 = camgeom.warp_perspective(img1.astype(np.float32), first.canvas_from_image[0], size=in1.shape[::-1], border="replicate")
    warped1 = np.clip(np.floor(warped1 + 0.5), 0, 255).astype(np.uint8)
    overlap = mask1 & in3
    assert overlap.sum() > 100_000
    # 'last' is img3 wherever img3 covers; 'first' is img1 in the overlap.
    np.testing.assert_array_equal(last.image[y : y + h, x : x + w, :3], img3)
    np.testing.assert_array_equal(first.image[overlap][:, :3], warped1[overlap])
    # Outside the overlap both are the one image there.
    only = (first.image[..., 3] == 255) & ~overlap
    np.testing.assert_array_equal(first.image[only], last.image[only])
    # And in the overlap they differ (two different photographs).
    assert np.abs(first.image[overlap].astype(int) - last.image[overlap]).mean() > 5


@pytest.mark.parametrize("blend", BLENDS)
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32])
def test_constant_images_give_the_constant(blend, dtype):
    value = {np.uint8: 77, np.uint16: 40000, np.float32: 0.37}[dtype]
    a = np.full((30, 40, 3), value, dtype=dtype)
    b = np.full((25, 45, 3), value, dtype=dtype)
    res = camgeom.mosaic([a, b], [np.eye(3), H], blend=blend, levels=3)
    covered = res.image[..., 3] > 0
    full = {np.uint8: 255, np.uint16: 65535, np.float32: 1.0}[dtype]
    assert res.image.dtype == dtype
    assert np.all(res.image[covered][:, 3] == full)
    # Integers exactly; float32 to a few ulps of the f32 weighted sums and pyramid bands.
    np.testing.assert_allclose(res.image[covered][:, :3], value, rtol=1e-5 if dtype == np.float32 else 0)
    assert not res.image[~covered].any() and covered.sum() > 1500 and (~covered).sum() > 0


def test_feather_weights_are_the_distance_to_the_outside():
    rng = np.random.default_rng(3)
    mask = ndimage.binary_opening(rng.random((60, 70)) > 0.3, iterations=2)
    d = camgeom.feather_weights(mask)
    # scipy's exact EDT, with the outside of the array counted as outside (one pixel of padding).
    ref = ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
    assert d.dtype == np.float32 and d.shape == mask.shape
    # float32 of a square root: relative 1e-7.
    np.testing.assert_allclose(d, ref, rtol=1e-6)
    assert np.all(d[~mask] == 0)
    # Weights fall to zero at the edge: edge pixels (an outside 4-neighbour) have weight 1.
    edge = mask & ~ndimage.binary_erosion(np.pad(mask, 1))[1:-1, 1:-1]
    assert np.all(d[edge] == 1.0)


def test_feather_blend_weights_each_image_by_its_distance_to_its_edge():
    # Two float images side by side, overlapping on canvas columns 30..49.
    a = np.full((20, 50), 0.0, dtype=np.float32)
    b = np.full((20, 50), 1.0, dtype=np.float32)
    res = camgeom.mosaic([a, b], [np.eye(3), translation(30, 0)], blend="feather")
    assert res.image.shape == (20, 80, 2)
    fa = np.zeros((20, 80), bool)
    fa[:, :50] = True
    fb = np.zeros((20, 80), bool)
    fb[:, 30:] = True
    wa, wb = camgeom.feather_weights(fa), camgeom.feather_weights(fb)
    expect = (wa * 0.0 + wb * 1.0) / (wa + wb)
    # Weighted mean in float32: a few ulps.
    np.testing.assert_allclose(res.image[..., 0], expect, atol=1e-6)
    # At image a's edge (column 49) its weight is 1 against b's up to 10: near b's value.
    assert res.image[10, 49, 0] > 0.9 and res.image[10, 30, 0] < 0.1


def test_multiband_reproduces_a_single_image():
    rng = np.random.default_rng(5)
    img = rng.integers(0, 256, size=(70, 90, 3), dtype=np.uint8)
    res = camgeom.mosaic([img], [np.eye(3)], blend="multiband", levels=4)
    np.testing.assert_array_equal(res.image[..., :3], img)


@pytest.mark.parametrize("levels", [3, 5])
def test_multiband_reproduces_the_input_where_only_one_image_covers(levels):
    img1, img3, h13 = graf()
    res = camgeom.mosaic([img1, img3], [h13, np.eye(3)], blend="multiband", levels=levels)
    x, y = -res.offset[0], -res.offset[1]
    h, w = img3.shape[:2]
    in1, _ = footprint_in_canvas(h13, img1.shape[1], img1.shape[0], res.offset, res.image.shape[:2])
    # A pixel is rebuilt from coarse pixels up to r = 2 (2^levels - 1) away, and img1's blurred
    # weight reaches r beyond its footprint: beyond 2r of it, only img3 has weight and the bands
    # telescope back to img3 (to float32 rounding, far below the 0.5 LSB that would change a
    # rounded value).
    r = 2 * (2**levels - 1)
    far = ndimage.distance_transform_edt(~in1) > 2 * r + 1
    region = far[y : y + h, x : x + w]
    assert region.sum() > 20_000
    np.testing.assert_array_equal(res.image[y : y + h, x : x + w, :3][region], img3[region])
    # Nearer the seam the bands mix: the output differs from img3 there (that is the blending).
    near = ~far[y : y + h, x : x + w] & ~in1[y : y + h, x : x + w]
    assert near.any()


def test_gain_compensation_recovers_a_known_gain():
    img3 = np.asarray(PIL.open(shared("graf", "img3.png")).convert("RGB")).astype(np.float32) / 255
    a = img3[:, :500]
    b = img3[:, 300:] * 0.7
    hs = [np.eye(3), translation(300, 0)]
    # With a weak prior (sigma_g = 100: prior weight 1e-4 against data weights ~ 2 m^2 / sigma_n^2
    # ~ 2e2) the ratio is the data's to ~1e-6; the overlap is an exact integer shift, so the
    # means differ by exactly the factor 0.7 up to float32 rounding of the samples (~1e-7).
    res = camgeom.mosaic([a, b], hs, gain_compensation=True, gain_sigma_g=100.0)
    ratio = res.gains[1, 0] / res.gains[0, 0]
    assert abs(ratio - 1 / 0.7) < 1e-5
    assert res.gains.shape == (2, 1)
    # Per channel with a different gain per channel.
    b2 = img3[:, 300:] * np.array([0.7, 0.9, 1.2], dtype=np.float32)
    res = camgeom.mosaic([a, b2], hs, gain_compensation="channel", gain_sigma_g=100.0)
    np.testing.assert_allclose(res.gains[1] / res.gains[0], 1 / np.array([0.7, 0.9, 1.2]), rtol=1e-5)
    # Brown & Lowe's defaults (sigma_n = 10/255, sigma_g = 0.1): the minimiser of their objective,
    # written out here for two images from the overlap means, to float64 round-off of the solve.
    res = camgeom.mosaic([a, b], hs, gain_compensation=True)
    m1, m2 = a[:, 300:].mean(dtype=np.float64), b[:, :200].mean(dtype=np.float64)
    n, p, q = 200 * a.shape[0], (255 / 10) ** 2, 1 / 0.1**2
    A = n * np.array([[2 * m1 * m1 * p + q, -2 * m1 * m2 * p], [-2 * m1 * m2 * p, 2 * m2 * m2 * p + q]])
    g = np.linalg.solve(A, n * np.array([q, q]))
    # The float32 sums of the two implementations differ at ~1e-7 relative.
    np.testing.assert_allclose(res.gains[:, 0], g, rtol=1e-5)
    # The prior pulls the ratio towards 1: ~1.2 instead of 1/0.7 = 1.43 (documented behaviour).
    assert 1.0 < g[1] / g[0] < 1 / 0.7


def test_alpha_of_the_input_restricts_its_footprint():
    img = np.zeros((20, 20, 4), np.uint8)
    img[..., :3] = 100
    img[:, :10, 3] = 255
    res = camgeom.mosaic([img], [np.eye(3)], interpolation="nearest")
    assert np.all(res.image[:, :10, 3] == 255) and np.all(res.image[:, 10:] == 0)
    res = camgeom.mosaic([img], [np.eye(3)], use_alpha=False)
    assert np.all(res.image[..., 3] == 255) and np.all(res.image[..., :3] == 100)
    gray = camgeom.mosaic([np.full((5, 6), 9, np.uint16)], [np.eye(3)])
    assert gray.image.shape == (5, 6, 2) and gray.image.dtype == np.uint16


def test_reference_option_and_offsets():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, size=(10, 12), dtype=np.uint8)
    res = camgeom.mosaic([img, img], [translation(100, 40), translation(95, 43)], reference=0, blend="first")
    assert res.offset == (-5, 0) and res.image.shape == (13, 17, 2)
    np.testing.assert_array_equal(res.image[:10, 5:, 0], img)
    res = camgeom.mosaic([img, img], [np.eye(3), translation(-3.0, -7.0)], blend="first")
    assert res.offset == (-3, -7)


def test_progress_is_reported_and_its_errors_raised():
    rng = np.random.default_rng(2)
    img = rng.integers(0, 256, size=(30, 40, 3), dtype=np.uint8)
    calls = []
    res = camgeom.mosaic([img, img], [np.eye(3), H], blend="multiband", gain_compensation=True, tile_size=16, progress=lambda d, t, s: calls.append((s, d, t)))
    # The gains (one step), then the canvas's 16-pixel tiles, made in batches (of 4 per thread),
    # each batch reported.
    h, w = res.image.shape[:2]
    tiles = -(-h // 16) * -(-w // 16)
    assert calls[:2] == [("gains", 0, 1), ("gains", 1, 1)]
    blend = [c for c in calls if c[0] == "blend"]
    assert blend[0] == ("blend", 0, tiles) and blend[-1] == ("blend", tiles, tiles)
    assert all(b[1] < a[1] for b, a in zip(blend, blend[1:]))
    assert len(calls) == 2 + len(blend)

    def boom(d, t, s):
        raise KeyError("stop")

    with pytest.raises(KeyError):
        camgeom.mosaic([img], [np.eye(3)], progress=boom)


def test_inputs_are_not_modified_and_bad_inputs_are_refused():
    rng = np.random.default_rng(4)
    img = rng.integers(0, 256, size=(30, 40, 3), dtype=np.uint8)
    hs = np.stack([np.eye(3), H])
    before, hs_before = img.copy(), hs.copy()
    camgeom.mosaic([img, img[::-1]], hs, blend="multiband", gain_compensation="channel")
    np.testing.assert_array_equal(img, before)
    np.testing.assert_array_equal(hs, hs_before)
    with pytest.raises(InvalidArgumentError, match="images"):
        camgeom.mosaic([img.astype(np.float64)], [np.eye(3)])
    with pytest.raises(InvalidArgumentError, match=r"images\[1\]"):
        camgeom.mosaic([img, img.astype(np.float32)], hs)
    with pytest.raises(InvalidArgumentError, match="homographies"):
        camgeom.mosaic([img], hs)
    with pytest.raises(InvalidArgumentError, match=r"homographies\[0\]"):
        camgeom.mosaic([img], [np.full((3, 3), np.nan)])
    with pytest.raises(InvalidArgumentError, match="images"):
        camgeom.mosaic([img, img[..., 0]], hs)
    with pytest.raises(InvalidArgumentError):
        camgeom.mosaic([], [])
    with pytest.raises(InvalidArgumentError, match="blend"):
        camgeom.mosaic([img], [np.eye(3)], blend="median")
    with pytest.raises(InvalidArgumentError, match="levels"):
        camgeom.mosaic([img], [np.eye(3)], blend="multiband", levels=9)
    with pytest.raises(InvalidArgumentError, match="gain_compensation"):
        camgeom.mosaic([img], [np.eye(3)], gain_compensation="all")
    with pytest.raises(InvalidArgumentError, match="gain_sigma_g"):
        camgeom.mosaic([img], [np.eye(3)], gain_compensation=True, gain_sigma_g=0.0)
    with pytest.raises(InvalidArgumentError, match="progress"):
        camgeom.mosaic([img], [np.eye(3)], progress=3)
    with pytest.raises(InvalidArgumentError, match="reference"):
        camgeom.mosaic([img], [np.eye(3)], reference=2)
    with pytest.raises(InvalidArgumentError, match="images"):
        camgeom.mosaic([np.full((4, 4), np.nan, np.float32)], [np.eye(3)])
    horizon = np.array([[1.0, 0, 0], [0, 1, 0], [0.05, 0, -1]])
    with pytest.raises(DegenerateGeometryError):
        camgeom.mosaic([img], [horizon])
    huge = np.diag([1e5, 1e5, 1.0])
    with pytest.raises(InvalidArgumentError, match="canvas"):
        camgeom.mosaic([img], [huge])
    with pytest.raises(InvalidArgumentError, match="mask"):
        camgeom.feather_weights(np.ones((3, 3, 3), bool))


@pytest.mark.parametrize("blend", ["feather", "multiband"])
def test_tiles_do_not_show_on_graf(blend):
    # The canvas is made tile by tile; a tile's warp composes its own offset into the homography,
    # so a source point is computed with different roundings in different tilings (~1e-13 px)
    # and a rounded output can move by one where the exact value is near a half. Beyond that,
    # every tile holds the pixels the whole canvas would: any two tilings agree to 1 LSB, almost
    # everywhere exactly.
    img1, img3, h13 = graf()
    hs = [h13, np.eye(3)]
    a = camgeom.mosaic([img1, img3], hs, blend=blend, tile_size=4096).image.astype(int)
    b = camgeom.mosaic([img1, img3], hs, blend=blend, tile_size=48).image.astype(int)
    assert a.shape == b.shape
    d = np.abs(a - b)
    assert d.max() <= 1
    assert (d > 0).mean() < 1e-3


def test_feather_with_perspective_is_the_distance_to_each_warped_edge():
    # float32 images (no rounding), img1 warped by H1to3p: the blend is the mean of the warped
    # images weighted by the distance of each canvas pixel to the nearest edge line of each
    # warped footprint, plus 1/2, computed here independently with numpy.
    img1, img3, h13 = graf()
    a, b = img1.astype(np.float32), img3.astype(np.float32)
    res = camgeom.mosaic([a, b], [h13, np.eye(3)], blend="feather")
    shape = res.image.shape[:2]
    acc = np.zeros(shape + (3,))
    wsum = np.zeros(shape)
    for img, m in zip([a, b], res.canvas_from_image):
        warped, mask = camgeom.warp_perspective(img, m, size=shape[::-1], border="replicate")
        ref_from_image = np.array([[1.0, 0, res.offset[0]], [0, 1, res.offset[1]], [0, 0, 1]]) @ m
        _, dist = footprint_in_canvas(ref_from_image, img.shape[1], img.shape[0], res.offset, shape)
        w = np.where(mask, dist + 0.5, 0.0)
        acc += w[..., None] * warped
        wsum += w
    covered = wsum > 0
    expect = acc[covered] / wsum[covered][:, None]
    got = res.image[..., :3][covered]
    # float32 weights and sums against float64 here, and the warps' source points rounded
    # differently in the tiles (1e-13 px): a few 1e-5 of the 0..255 range.
    np.testing.assert_allclose(got, expect, atol=2e-3)
    assert np.array_equal(res.image[..., 3] > 0, covered)


def test_flattened_output_and_seam_choices():
    img1, img3, h13 = graf()
    hs = [h13, np.eye(3)]
    with_alpha = camgeom.mosaic([img1, img3], hs, blend="multiband").image
    flat = camgeom.mosaic([img1, img3], hs, blend="multiband", alpha=False).image
    assert flat.shape == with_alpha.shape[:2] + (3,)
    np.testing.assert_array_equal(flat, with_alpha[..., :3])
    gray = camgeom.mosaic([img3[..., 0]], [np.eye(3)], alpha=False).image
    assert gray.shape == img3.shape[:2]
    # Seams change the multi-band result only near the overlap; 'none' blends the whole overlap.
    none = camgeom.mosaic([img1, img3], hs, blend="multiband", seams="none").image
    dist = camgeom.mosaic([img1, img3], hs, blend="multiband", seams="distance").image
    np.testing.assert_array_equal(dist, with_alpha)
    assert np.abs(none.astype(int) - dist).max() > 20
    with pytest.raises(InvalidArgumentError, match="seams"):
        camgeom.mosaic([img1], [np.eye(3)], seams="graph")
    with pytest.raises(InvalidArgumentError, match="tile_size"):
        camgeom.mosaic([img1], [np.eye(3)], tile_size=8)
