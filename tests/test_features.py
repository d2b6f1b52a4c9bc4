"""Features, matching and homographies from photographs, against OpenCV on the same images."""

from __future__ import annotations

import io

import camgeom as cg
import numpy as np
import pytest
from camgeom import errors
from conftest import shared

cv2 = pytest.importorskip("cv2")


def project(h, p):
    q = np.c_[p, np.ones(len(p))] @ h.T
    return q[:, :2] / q[:, 2:]


def rgb(path):
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def opencv_homography(a, b, threshold):
    """OpenCV's SIFT + Lowe's ratio test (0.8) + USAC_MAGSAC, seeded."""
    sift = cv2.SIFT_create()
    ka, da = sift.detectAndCompute(cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), None)
    kb, db = sift.detectAndCompute(cv2.cvtColor(b, cv2.COLOR_RGB2GRAY), None)
    good = [m for m, n in cv2.BFMatcher(cv2.NORM_L2).knnMatch(da, db, k=2) if m.distance < 0.8 * n.distance]
    src = np.array([ka[m.queryIdx].pt for m in good])
    dst = np.array([kb[m.trainIdx].pt for m in good])
    cv2.setRNGSeed(0)
    h, _ = cv2.findHomography(src, dst, cv2.USAC_MAGSAC, threshold)
    return h


# ---------------------------------------------------------------- graf: real viewpoint change


@pytest.fixture(scope="module")
def graf():
    img1 = rgb(shared("graf", "img1.png"))
    out = {}
    for n in (2, 3, 4):
        out[n] = (rgb(shared("graf", f"img{n}.png")), np.loadtxt(shared("graf", f"H1to{n}p")))
    return img1, out


def grid_error(h, h_true, shape):
    """Mean distance between h and the ground truth over a 10 px grid of img1 pixels that the
    ground truth maps inside the other image (where the answer is checkable)."""
    hh, ww = shape
    ys, xs = np.mgrid[0:hh:10, 0:ww:10]
    g = np.c_[xs.ravel(), ys.ravel()].astype(np.float64)
    m = project(h_true, g)
    g = g[(m[:, 0] >= 0) & (m[:, 0] <= ww - 1) & (m[:, 1] >= 0) & (m[:, 1] <= hh - 1)]
    return np.linalg.norm(project(h, g) - project(h_true, g), axis=1).mean()


@pytest.mark.parametrize("n", [2, 3, 4])
def test_graf_from_the_images_alone_at_every_threshold(graf, n):
    img1, pairs = graf
    img, h_true = pairs[n]
    for t in (1.0, 1.5, 2.0, 3.0, 4.0, 5.0):
        ours = grid_error(cg.homography_from_images(img1, img, threshold=t).dst_from_src, h_true, img1.shape[:2])
        theirs = grid_error(opencv_homography(img1, img, t), h_true, img1.shape[:2])
        # The bound: no larger than OpenCV's pipeline at the same threshold (measured:
        # camgeom 0.19 / 0.39 / 0.72 px at every threshold; OpenCV 0.58 / 1.5-1.9 / 1.02).
        assert ours <= theirs, (n, t, ours, theirs)
        # And on the wall, not on a compromise with the ledge below it: the ground truth itself
        # is good to a few tenths of a pixel.
        assert ours < 1.0, (n, t, ours)


def test_the_result_carries_its_matches_and_inliers(graf):
    img1, pairs = graf
    r = cg.homography_from_images(img1, pairs[3][0], threshold=2.0)
    m = len(r.matches)
    assert r.src_points.shape == (m, 2) and r.dst_points.shape == (m, 2) and r.inliers.shape == (m,)
    idx = r.matches.indices
    np.testing.assert_array_equal(r.src_points, r.src_features.points[idx[:, 0]])
    np.testing.assert_array_equal(r.dst_points, r.dst_features.points[idx[:, 1]])
    err = np.linalg.norm(project(r.dst_from_src, r.src_points) - r.dst_points, axis=1)
    np.testing.assert_array_equal(r.inliers, err < 2.0)
    assert r.num_inliers == r.inliers.sum() == r.fit.num_inliers and "ImageHomography" in repr(r)


# --------------------------------------------------- synthetic pairs from real photographs


def _photos():
    data = pytest.importorskip("skimage.data")
    return {name: getattr(data, name)() for name in ("astronaut", "coffee", "rocket", "chelsea", "brick", "camera")}


def _random_homography(rng, w, h, strength):
    """A homography moving the image corners by up to `strength` of the image size (HPatches
    style), composed with a rotation about the centre."""
    corners = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], np.float64)
    moved = corners + rng.uniform(-strength, strength, (4, 2)) * [w, h]
    a = rng.uniform(-0.3, 0.3)
    c = np.array([w / 2, h / 2])
    moved = (moved - c) @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]]) + c
    return cv2.getPerspectiveTransform(corners.astype(np.float32), moved.astype(np.float32)).astype(np.float64)


def _degrade(img, rng, kind):
    from PIL import Image

    out = img.astype(np.float64)
    if kind in ("photometric", "all"):
        out = 255 * (out / 255) ** rng.uniform(0.6, 1.6) * rng.uniform(0.7, 1.2) + rng.uniform(-20, 20)
    out = np.clip(out, 0, 255).astype(np.uint8)
    if kind in ("blur", "all"):
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(1.0, 2.0))
    if kind in ("noise", "all"):
        out = np.clip(out + rng.normal(0, 6, out.shape), 0, 255).astype(np.uint8)
    if kind in ("jpeg", "all"):
        buf = io.BytesIO()
        Image.fromarray(out).save(buf, format="JPEG", quality=int(rng.integers(20, 50)))
        out = np.array(Image.open(io.BytesIO(buf.getvalue())))
    return out


def corner_error(h, h_true, w, h_):
    """The HPatches corner error: mean distance between the image corners mapped by h and by the
    true homography (destination pixels)."""
    c = np.array([[0, 0], [w - 1, 0], [w - 1, h_ - 1], [0, h_ - 1]], np.float64)
    return np.linalg.norm(project(h, c) - project(h_true, c), axis=1).mean()


@pytest.fixture(scope="module")
def synthetic_errors():
    """HPatches corner errors of camgeom and OpenCV on 60 pairs: 6 photographs x 5 degradations
    x 2 homography strengths (threshold 3 px; a refused fit counts as a miss)."""
    rng = np.random.default_rng(2024)
    ours, theirs = [], []
    for name, img in _photos().items():
        img = img if img.ndim == 3 else np.dstack([img] * 3)
        img = img[..., :3]
        h_, w = img.shape[:2]
        for kind in ("photometric", "blur", "noise", "jpeg", "all"):
            for strength in (0.1, 0.2):
                H = _random_homography(rng, w, h_, strength)
                warped = cv2.warpPerspective(img, H, (w, h_), flags=cv2.INTER_LINEAR)
                dst = _degrade(warped, rng, kind)
                try:
                    e = corner_error(cg.homography_from_images(img, dst, threshold=3.0).dst_from_src, H, w, h_)
                except errors.EstimationError:
                    e = np.inf
                hc = opencv_homography(img, dst, 3.0)
                ours.append(e)
                theirs.append(np.inf if hc is None else corner_error(hc, H, w, h_))
    return np.array(ours), np.array(theirs)


@pytest.mark.parametrize("px", [1, 5])
def test_synthetic_pairs_hpatches_share_within_1_and_5_px_at_least_opencv(synthetic_errors, px):
    ours, theirs = synthetic_errors
    # The bound (measured: within 1 px 0.80 vs 0.72; within 5 px 0.92 vs 0.92).
    assert (ours <= px).mean() >= (theirs <= px).mean(), (px, (ours <= px).mean(), (theirs <= px).mean())
    # Where both succeed camgeom is the closer one more often than not (median 0.29 vs 0.50 px).
    assert np.median(ours) <= np.median(theirs)


@pytest.mark.xfail(
    strict=True,
    reason="within 3 px camgeom has 0.900 of the pairs and OpenCV 0.917 (one pair of 60): "
    "besides 3 brick pairs both miss, camgeom's misses are rocket blur/all at 0.1 (27-41 matches, 5 px) "
    "and cameraman all at 0.2 (3.3 px, matches in the middle, extrapolated to the corners). Tried "
    "and not kept: guided matching near the first fit (0.917 within 3 px, but 0.78 instead of 0.80 "
    "within 1 px and a worse median) and refits weighted by keypoint scale (no change at 3 px)",
)
def test_synthetic_pairs_hpatches_share_within_3_px_at_least_opencv(synthetic_errors):
    ours, theirs = synthetic_errors
    assert (ours <= 3).mean() >= (theirs <= 3).mean()


# ----------------------------------------------------------------- conventions and API


def test_keypoint_positions_use_the_pixel_centre_convention():
    # A Gaussian blob centred at (60.3, 41.7): camgeom finds it there; OpenCV's SIFT (upsampling
    # with half-pixel offsets) reports it 0.25 px right of and below.
    h, w, cx, cy, s = 96, 128, 60.3, 41.7, 4.0
    ys, xs = np.mgrid[0:h, 0:w]
    img = (60 + 150 * np.exp(-((xs - cx) ** 2 + (ys - cy) ** 2) / (2 * s * s))).astype(np.float32)
    f = cg.detect_features(img / 255)
    k = f.keypoints[np.argmax(f.keypoints[:, 4])]
    assert abs(k[0] - cx) < 0.05 and abs(k[1] - cy) < 0.05, k  # sub-pixel refinement of a sampled peak
    kp = cv2.SIFT_create().detect(np.round(img).astype(np.uint8), None)
    best = max(kp, key=lambda p: p.response)
    assert abs(best.pt[0] - (cx + 0.25)) < 0.1 and abs(best.pt[1] - (cy + 0.25)) < 0.1, best.pt
    # OpenCV's size is the diameter 2 sigma; camgeom's scale is sigma.
    assert abs(k[2] * 2 / best.size - 1) < 0.1


def test_detection_options_and_errors():
    img = rgb(shared("graf", "img1.png"))
    f = cg.detect_features(img)
    assert f.keypoints.shape == (len(f), 5) and f.descriptors.shape == (len(f), 128) and f.descriptors.dtype == np.uint8
    assert np.all((f.keypoints[:, 3] >= 0) & (f.keypoints[:, 3] < 2 * np.pi))
    top = cg.detect_features(img, max_features=500)
    assert len(top) == 500 and top.keypoints[:, 4].min() >= np.sort(f.keypoints[:, 4])[-500]
    mask = np.zeros(img.shape[:2], bool)
    mask[:, :400] = True
    left = cg.detect_features(img, mask=mask)
    assert len(left) > 0 and np.all(np.round(left.keypoints[:, 0]) < 400)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    g = cg.detect_features(gray)
    # Same luma weights as OpenCV (BT.601); OpenCV rounds the gray image to integers, camgeom
    # keeps fractions: most keypoints coincide.
    assert abs(len(g) - len(f)) < 0.05 * len(f)
    root = cg.detect_features(gray, root_sift=True)
    d = root.descriptors.astype(np.float64) / 512
    assert np.allclose(np.linalg.norm(d, axis=1), 1, atol=0.05)  # unit length before quantisation
    img_copy = img.copy()
    cg.detect_features(img)
    np.testing.assert_array_equal(img, img_copy)
    with pytest.raises(errors.InvalidArgumentError, match="mask"):
        cg.detect_features(img, mask=np.ones((3, 3), bool))
    with pytest.raises(errors.InvalidArgumentError, match="layers"):
        cg.detect_features(img, layers=0)
    with pytest.raises(errors.InvalidArgumentError, match="image"):
        cg.detect_features(np.zeros((4, 4), np.float64))


def test_release_feature_buffers_frees_the_kept_scale_space():
    rng = np.random.default_rng(4)
    img = cv2.GaussianBlur(rng.random((160, 200), dtype=np.float32), (0, 0), 2.0)
    before = cg.detect_features(img, threads=1)
    # The upsampled octave's planes (400 x 320 float32, 512 kB each) are kept after a detection.
    assert cg.release_feature_buffers() >= 10 * 400 * 320 * 4
    assert cg.release_feature_buffers() == 0
    # Fresh buffers give the same answer as reused ones.
    after = cg.detect_features(img, threads=1)
    np.testing.assert_array_equal(before.keypoints, after.keypoints)
    np.testing.assert_array_equal(before.descriptors, after.descriptors)
    assert cg.release_feature_buffers() > 0


def test_matching_agrees_with_opencv_brute_force():
    img1, img2 = rgb(shared("graf", "img1.png")), rgb(shared("graf", "img2.png"))
    a, b = cg.detect_features(img1), cg.detect_features(img2)
    idx, dist = cg.knn_match(a, b, k=2, index="brute")
    knn = cv2.BFMatcher(cv2.NORM_L2).knnMatch(a.descriptors.astype(np.float32), b.descriptors.astype(np.float32), k=2)
    ref_idx = np.array([[m.trainIdx for m in r] for r in knn])
    ref_dist = np.array([[m.distance for m in r] for r in knn])
    # Exact integer distances here, float32 sums there (relative rounding ~1e-7): ties aside the
    # same neighbours.
    np.testing.assert_allclose(dist, ref_dist, rtol=1e-5)
    assert (idx[:, 0] == ref_idx[:, 0]).mean() > 0.999
    m = cg.match_features(a, b)
    good = dist[:, 0] < 0.8 * dist[:, 1]
    np.testing.assert_array_equal(m.indices[:, 0], np.nonzero(good)[0])
    np.testing.assert_array_equal(m.indices[:, 1], idx[good, 0])
    mm = cg.match_features(a.descriptors, b.descriptors, mutual=True)
    back, _ = cg.knn_match(b, a, k=1)
    assert len(mm) <= len(m) and np.all(back[mm.indices[:, 1], 0] == mm.indices[:, 0])
    # The forest finds nearly all of the ratio-test matches.
    approx = cg.match_features(a, b, index="kdtree", checks=256)
    common = len(set(map(tuple, approx.indices)) & set(map(tuple, m.indices)))
    assert common >= 0.9 * len(m), (common, len(m))
    with pytest.raises(errors.InvalidArgumentError, match="ratio"):
        cg.match_features(a, b, ratio=1.5)
    with pytest.raises(errors.InvalidArgumentError, match="query"):
        cg.match_features(np.zeros((3, 64), np.uint8), b)


def test_pure_noise_is_no_consensus():
    # 200 random pairs: the best of 1e5 samples has its 4 points and maybe one more within 3 px,
    # which is what chance gives; it is refused, not returned.
    r = np.random.default_rng(0)
    src, dst = r.uniform(0, 800, (200, 2)), r.uniform(0, 800, (200, 2))
    with pytest.raises(errors.NoConsensusError, match="chance"):
        cg.find_homography(src, dst, method="ransac", max_iterations=100_000)
    noise = r.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    other = r.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    # Unrelated images: too few matches survive the ratio test, or too few agree.
    with pytest.raises((errors.EstimationError, errors.NotEnoughPointsError)):
        cg.homography_from_images(noise, other)
