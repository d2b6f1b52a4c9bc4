"""Seams: a moving object in an overlap is taken whole from one image, never cut or ghosted."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest

ndimage = pytest.importorskip("scipy.ndimage")


def translation(tx, ty):
    return np.array([[1.0, 0, tx], [0, 1.0, ty], [0, 0, 1.0]])


def scene(seed=0):
    """Two views of a textured wall, offset by 100 px (exact, so the overlap agrees to the last
    bit), the second with a bright patterned object that straddles the middle of the overlap."""
    rng = np.random.default_rng(seed)
    wall = ndimage.gaussian_filter(rng.random((160, 300, 3)), (2, 2, 0)) * 400 - 80
    wall = np.clip(wall + 60 * np.sin(np.arange(300) / 7.0)[None, :, None], 0, 255).astype(np.uint8)
    a = wall[:, :200].copy()
    b = wall[:, 100:].copy()
    yy, xx = np.mgrid[0:40, 0:40]
    obj = np.stack([200 + 50 * np.sin(xx / 3.0), 230 + 20 * np.cos(yy / 4.0), 40 + 0 * xx], -1)
    b[60:100, 30:70] = obj.astype(np.uint8)  # canvas columns 130..170; the overlap is 100..200
    return a, b, wall


def object_sources(out, a, wall):
    """Over the object's canvas region (shrunk by a margin where blends may soften an edge that
    runs along it), which pixels come from view a (the wall) and which from view b (the object)."""
    region = out[64:96, 134:166, :3].astype(int)
    from_a = np.abs(region - wall[64:96, 134:166]).max(axis=2) <= 2
    b_obj = (
        np.stack(
            [
                200 + 50 * np.sin(np.arange(40) / 3.0)[None, :] + 0 * np.arange(40)[:, None],
                230 + 20 * np.cos(np.arange(40) / 4.0)[:, None] + 0 * np.arange(40)[None, :],
                40 + 0 * np.zeros((40, 40)),
            ],
            -1,
        )
        .astype(np.uint8)[4:36, 4:36]
        .astype(int)
    )
    from_b = np.abs(region - b_obj).max(axis=2) <= 2
    return from_a, from_b


@pytest.mark.parametrize("blend", ["feather", "multiband"])
def test_graph_cut_seams_take_the_object_whole(blend):
    a, b, wall = scene()
    hs = [np.eye(3), translation(100, 0)]
    out = camgeom.mosaic([a, b], hs, blend=blend, levels=3, seams="graphcut").image
    from_a, from_b = object_sources(out, a, wall)
    # Every pixel of the object's region comes whole from one view, and all from the same one.
    assert from_a.all() or from_b.all(), (from_a.mean(), from_b.mean())
    # Away from the object the overlap agrees, and the mosaic is the wall.
    np.testing.assert_allclose(out[:50, :, :3].astype(int), wall[:50].astype(int), atol=2)


def test_distance_seams_cut_the_object_and_no_seams_ghost_it():
    a, b, wall = scene()
    hs = [np.eye(3), translation(100, 0)]
    # The medial line of the overlap (column 150) runs through the object: half of it is kept.
    out = camgeom.mosaic([a, b], hs, blend="feather", seams="distance").image
    from_a, from_b = object_sources(out, a, wall)
    assert 0.2 < from_a.mean() < 0.8 and 0.2 < from_b.mean() < 0.8
    # Feathering without seams mixes both views: a ghost, taken from neither.
    out = camgeom.mosaic([a, b], hs, blend="feather", seams="none").image
    from_a, from_b = object_sources(out, a, wall)
    assert (~from_a & ~from_b).mean() > 0.5


def test_graph_cut_on_graf_keeps_every_blend_within_the_images_and_reports_progress():
    from conftest import shared
    from PIL import Image

    img1 = np.asarray(Image.open(shared("graf", "img1.png")).convert("RGB"))
    img3 = np.asarray(Image.open(shared("graf", "img3.png")).convert("RGB"))
    hs = [np.loadtxt(shared("graf", "H1to3p")), np.eye(3)]
    calls = []
    res = camgeom.mosaic([img1, img3], hs, blend="multiband", seams="graphcut", progress=lambda d, t, s: calls.append((s, d, t)))
    seams = [c for c in calls if c[0] == "seams"]
    assert seams == [("seams", 0, 1), ("seams", 1, 1)]  # one overlapping pair
    # The seam differs from the distance seam (it follows the content), and both mosaics
    # cover the same pixels.
    dist = camgeom.mosaic([img1, img3], hs, blend="multiband", seams="distance").image
    assert np.array_equal(res.image[..., 3], dist[..., 3])
    assert (np.abs(res.image.astype(int) - dist).max(axis=2) > 10).mean() > 0.01
