"""Large-canvas files: Zarr v3 pyramids and tiled pyramidal TIFF, written chunk by chunk."""

from __future__ import annotations

import numpy as np
import pytest

da = pytest.importorskip("dask.array")
zarr = pytest.importorskip("zarr")
tifffile = pytest.importorskip("tifffile")

from camgeom.canvas_io import pyramid_levels, reduce2, write_canvas  # noqa: E402


def _canvas(rng, h, w, c):
    a = rng.integers(0, 256, (h, w, c), dtype=np.uint8)
    if c == 4:
        a[..., 3] = np.where(rng.random((h, w)) < 0.3, 0, 255)
    return a


def _pyramid(a, n, alpha):
    out = [a]
    for _ in range(n - 1):
        x = out[-1]
        pad = [(0, x.shape[0] % 2), (0, x.shape[1] % 2), (0, 0)]
        out.append(reduce2(np.pad(x, pad, mode="edge"), alpha))
    return out


@pytest.mark.parametrize("c", [3, 4])
def test_zarr_pyramid_holds_the_canvas_and_its_reductions(tmp_path, rng, c):
    a = _canvas(rng, 1100, 1537, c)
    n = write_canvas(da.from_array(a, chunks=300), tmp_path / "m.zarr", chunk=512)
    assert n == len(pyramid_levels(a.shape)) == 4
    g = zarr.open_group(str(tmp_path / "m.zarr"), mode="r")
    want = _pyramid(a, n, c == 4)
    for k in range(n):
        np.testing.assert_array_equal(g[str(k)][...], want[k])
    ms = g.attrs["multiscales"][0]
    assert [d["path"] for d in ms["datasets"]] == ["0", "1", "2", "3"]
    assert ms["datasets"][2]["coordinateTransformations"][0]["scale"] == [4.0, 4.0, 1.0]
    assert g["0"].chunks == (512, 512, c)


def test_tiff_pyramid_reads_back_with_tifffile(tmp_path, rng):
    a = _canvas(rng, 700, 1300, 3)
    n = write_canvas(a, tmp_path / "m.tif", chunk=512)
    with tifffile.TiffFile(tmp_path / "m.tif") as t:
        pages = t.pages
        assert len(pages) == n
        np.testing.assert_array_equal(pages[0].asarray(), a)
        assert pages[0].is_tiled and pages[0].tilewidth == 512 and pages[1].subfiletype == 1
        want = _pyramid(a, n, False)
        for k in range(1, n):
            np.testing.assert_array_equal(pages[k].asarray(), want[k])


def test_alpha_blocks_average_opaque_colour_only():
    block = np.array([[[200, 10, 10, 255], [0, 0, 0, 0]], [[100, 10, 10, 255], [0, 0, 0, 0]]], np.uint8)
    r = reduce2(block, True)
    assert r.tolist() == [[[150, 10, 10, 128]]]


def test_refusals(tmp_path):
    from camgeom.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError):
        write_canvas(np.zeros((4, 4, 3), np.float32), tmp_path / "a.zarr")
    with pytest.raises(InvalidArgumentError):
        write_canvas(np.zeros((4, 4, 3), np.uint8), tmp_path / "a.png")


def reduce2_float(block, has_alpha):
    """The 2 x 2 mean in float64, rounded to nearest (the definition; reduce2 works in integers)."""
    h, w = block.shape[0] // 2, block.shape[1] // 2
    b = block[: 2 * h, : 2 * w].astype(np.float64)
    q = b.reshape(h, 2, w, 2, *b.shape[2:])
    if not has_alpha:
        out = q.mean(axis=(1, 3))
    else:
        alpha = q[..., -1:]
        weight = alpha.sum(axis=(1, 3))
        colour = (q[..., :-1] * alpha).sum(axis=(1, 3)) / np.maximum(weight, 1e-12)
        out = np.concatenate([colour, weight / 4.0], axis=-1)
    return np.floor(out + 0.5).astype(block.dtype)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [0, 2, 3, 4])
def test_integer_reduction_equals_the_float_definition(rng, dtype, channels):
    top = np.iinfo(dtype).max
    shape = (64, 62) + ((channels,) if channels else ())
    block = rng.integers(0, top + 1, shape).astype(dtype)
    if channels in (2, 4):
        # transparent, opaque and partial pixels, and whole transparent blocks
        block[..., -1] = rng.choice([0, top, top // 3], shape[:2])
        block[:8, :8, -1] = 0
    got = reduce2(block, channels in (2, 4))
    np.testing.assert_array_equal(got, reduce2_float(block, channels in (2, 4)))


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
@pytest.mark.parametrize("channels", [2, 4])
def test_a_block_of_one_alpha_reduces_as_the_float_definition(rng, dtype, channels):
    # one alpha over the whole block takes the plain mean (and all zeros for alpha 0): the same
    # bits as the weighted definition, for full, partial and zero coverage
    top = np.iinfo(dtype).max
    block = rng.integers(0, top + 1, (64, 62, channels)).astype(dtype)
    for a in (top, top // 3, 1, 0):
        block[..., -1] = a
        np.testing.assert_array_equal(reduce2(block, True), reduce2_float(block, True))
