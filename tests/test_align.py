"""align_images(): graf img1..img4 from correspondences, unrelated images left out, boundary."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom.errors import InvalidArgumentError, NoConsensusError
from conftest import shared


def apply(H, p):
    q = np.column_stack([p, np.ones(len(p))]) @ H.T
    return q[:, :2] / q[:, 2:]


def graf_truth():
    """img1_from_imgk... as the files give them: imgk_from_img1 (H1tokp), k = 1..4."""
    hs = [np.eye(3)] + [np.loadtxt(shared("graf", f"H1to{k}p")) for k in (2, 3, 4)]
    return hs


def gt_correspondences(k_from_1, size, n=400, sigma=0.5, outliers=0.25, seed=0):
    """For every pair of images, pixels of image i that land in image j under the truth, with
    Gaussian noise in both and a share of random outliers."""
    rng = np.random.default_rng(seed)
    w, h = size
    out = []
    for i in range(len(k_from_1)):
        for j in range(i + 1, len(k_from_1)):
            j_from_i = k_from_1[j] @ np.linalg.inv(k_from_1[i])
            p = rng.uniform([0, 0], [w, h], size=(4 * n, 2))
            q = apply(j_from_i, p)
            keep = (q[:, 0] >= 0) & (q[:, 1] >= 0) & (q[:, 0] < w) & (q[:, 1] < h)
            p, q = p[keep][:n], q[keep][:n]
            if len(p) < 30:
                continue
            p = p + rng.normal(0, sigma, p.shape)
            q = q + rng.normal(0, sigma, q.shape)
            bad = rng.random(len(p)) < outliers
            q[bad] = rng.uniform([0, 0], [w, h], size=(bad.sum(), 2))
            out.append((i, j, p, q))
    return out


def test_graf_images_land_within_1_5_px_of_their_true_place():
    k_from_1 = graf_truth()
    size = (800, 640)
    matches = gt_correspondences(k_from_1, size)
    res = camgeom.align_images([size] * 4, matches)
    assert res.left_out == [] and res.aligned.all()
    r = res.reference
    # The truth on the reference's plane: ref_from_k = ref_from_1 @ 1_from_k.
    ys, xs = np.mgrid[0 : size[1] : 16, 0 : size[0] : 16]
    grid = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
    worst = 0.0
    for k in range(4):
        true_ref_from_k = k_from_1[r] @ np.linalg.inv(k_from_1[k])
        t = apply(true_ref_from_k, grid)
        e = apply(res.ref_from_image[k], grid)
        # Judged where image k overlaps the reference (where the evidence is).
        inside = (t[:, 0] >= 0) & (t[:, 1] >= 0) & (t[:, 0] < size[0]) & (t[:, 1] < size[1])
        assert inside.sum() > 50
        worst = max(worst, np.hypot(*(t - e)[inside].T).max())
    print(f"graf: worst {worst:.3f} px, rms {res.rms:.3f} (initial {res.initial_rms:.3f}), reference {r}")
    assert worst < 1.5, worst
    np.testing.assert_allclose(res.ref_from_image[r], np.eye(3), atol=1e-12)
    assert res.rms < 1.0 and res.rms <= res.initial_rms


def test_an_unrelated_image_is_left_out_and_named_by_its_index():
    k_from_1 = graf_truth()
    size = (800, 640)
    matches = gt_correspondences(k_from_1[:3], size, seed=2)
    rng = np.random.default_rng(5)
    # Image 3 is unrelated: its matches with 0 and 2 are random.
    for other in (0, 2):
        matches.append((other, 3, rng.uniform(0, 600, (150, 2)), rng.uniform(0, 600, (150, 2))))
    res = camgeom.align_images([size] * 4, matches)
    assert res.left_out == [(3, "no verified pair", [])]
    assert list(res.aligned) == [True, True, True, False]
    assert np.isnan(res.ref_from_image[3]).all()
    verified = {(p[0], p[1]): p[4] for p in res.pairs}
    assert not verified[(0, 3)] and not verified[(2, 3)] and verified[(0, 1)]
    assert repr(res).startswith("AlignmentResult(3/4 images aligned")


def test_bad_inputs_are_refused():
    p = np.zeros((5, 2))
    with pytest.raises(InvalidArgumentError, match="sizes"):
        camgeom.align_images([(0, 5), (5, 5)], [(0, 1, p, p)])
    with pytest.raises(InvalidArgumentError, match="matches"):
        camgeom.align_images([(5, 5), (5, 5)], [(0, 2, p, p)])
    with pytest.raises(InvalidArgumentError, match=r"matches\[0\] points_j"):
        camgeom.align_images([(5, 5), (5, 5)], [(0, 1, p, np.zeros((5, 3)))])
    with pytest.raises(InvalidArgumentError, match=r"matches\[0\]"):
        camgeom.align_images([(5, 5), (5, 5)], [(0, 1, p)])
    with pytest.raises(InvalidArgumentError, match="motion"):
        camgeom.align_images([(5, 5), (5, 5)], [(0, 1, p, p)], motion="affine")
    with pytest.raises(InvalidArgumentError, match="seed"):
        camgeom.align_images([(5, 5), (5, 5)], [(0, 1, p, p)], seed=-1)
    with pytest.raises(NoConsensusError):
        camgeom.align_images([(5, 5), (5, 5)], [(0, 1, p, p)])


class _Features:
    """What screen_pairs reads of camgeom.Features: keypoints (response in column 4) and
    descriptors."""

    def __init__(self, descriptors, response):
        self.descriptors = descriptors
        self.keypoints = np.column_stack([np.zeros((len(response), 4)), response])


def test_screening_keeps_the_pairs_that_share_features_and_drops_the_others():
    from camgeom.stitch import SCREEN_FEATURES, candidate_pairs, screen_pairs

    # A sweep of 9 images: each shares 60 features (copied with a little noise) with the next,
    # the rest are random 128-byte descriptors, which pass the ratio test against each other only
    # by rare chance.
    rng = np.random.default_rng(3)
    n, m = 9, 300
    desc = [rng.integers(0, 256, (m, 128)) for _ in range(n)]
    for k in range(n - 1):
        desc[k + 1][:60] = np.clip(desc[k][-60:] + rng.integers(-3, 4, (60, 128)), 0, 255)
    # The strongest features are the shared ones on one side and random ones besides: the screen
    # must find the overlap among the strongest only.
    resp = [rng.random(m) for _ in range(n)]
    for k in range(n):
        resp[k][:60] += 1.0
        resp[k][-60:] += 1.0
    feats = [_Features(d.astype(np.uint8), r) for d, r in zip(desc, resp)]
    assert 2 * 60 < SCREEN_FEATURES < m
    kept = screen_pairs(feats, candidate_pairs(n))
    assert kept == [(k, k + 1) for k in range(n - 1)]
    # The pairs asked about, and only them, in their order.
    assert screen_pairs(feats, [(3, 4), (0, 5), (1, 2)]) == [(3, 4), (1, 2)]
