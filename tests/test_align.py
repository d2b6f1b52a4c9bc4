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
