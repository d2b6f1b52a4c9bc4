"""Tiled mosaics on Dask: graf img1-img4 made chunk by chunk equals the in-memory mosaic for every
blend (chunks cutting every overlap), from arrays and from files, on threads, on a scheduler with
two workers started as separate processes, and written to Zarr and TIFF."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil

import camgeom
import numpy as np
import pytest
from camgeom.cli import main
from conftest import shared

pytest.importorskip("dask")
pytest.importorskip("distributed")
zarr = pytest.importorskip("zarr")
PIL = pytest.importorskip("PIL.Image")

from camgeom.tiled import tiled_mosaic  # noqa: E402
from test_batch import _start_cluster, _stop  # noqa: E402


def graf():
    """img1-img4 and each one's ref_from_image on img1's plane (H1toNp maps img1 to imgN)."""
    paths = [str(shared("graf", f"img{k}.png")) for k in (1, 2, 3, 4)]
    hs = [np.eye(3)] + [np.linalg.inv(np.loadtxt(shared("graf", f"H1to{k}p"))) for k in (2, 3, 4)]
    return paths, hs


CASES = [
    dict(blend="first"),
    dict(blend="last"),
    dict(blend="average"),
    dict(blend="feather"),
    dict(blend="feather", seams="distance", gain_compensation=True),
    dict(blend="multiband"),
    dict(blend="multiband", seams="graphcut", gain_compensation="channel"),
]


@pytest.mark.parametrize("opts", CASES, ids=lambda o: "-".join(str(v) for v in o.values()))
def test_tiled_graf_equals_the_in_memory_mosaic(opts):
    paths, hs = graf()
    images = [camgeom.read_image(p) for p in paths]
    whole = camgeom.mosaic(images, hs, **opts)
    # 300 px chunks: every overlap of graf's four views is cut by chunk borders, and the chunks
    # are no multiple of the tiles (256, 1024), so tiles are cut too.
    tm = tiled_mosaic(paths, hs, chunk=300, **opts)
    assert tm.offset == whole.offset
    np.testing.assert_array_equal(tm.gains, whole.gains)
    got = tm.compute()
    assert got.shape == whole.image.shape and got.dtype == whole.image.dtype
    # The chunks run the in-memory tile code on the same plan: the same bits (the task asks 1 LSB).
    diff = np.abs(got.astype(int) - whole.image.astype(int))
    assert diff.max() == 0, (opts, diff.max())
    # Chunks read only the images that reach them, and some chunk needs fewer than all four.
    assert min(len(s) for s in tm.sources) < 4


def test_zarr_and_tiff_outputs_hold_the_canvas(tmp_path):
    tifffile = pytest.importorskip("tifffile")
    paths, hs = graf()
    images = [camgeom.read_image(p) for p in paths]
    whole = camgeom.mosaic(images, hs, blend="multiband").image
    tm = tiled_mosaic(images, hs, chunk=512, blend="multiband")
    levels = tm.write(tmp_path / "m.zarr")
    z = zarr.open_group(str(tmp_path / "m.zarr"), mode="r")
    np.testing.assert_array_equal(z["0"][...], whole)
    assert levels == len(z.attrs["multiscales"][0]["datasets"]) >= 2
    tm.write(tmp_path / "m.tif")
    with tifffile.TiffFile(tmp_path / "m.tif") as t:
        np.testing.assert_array_equal(t.pages[0].asarray(), whole)


def kill_worker_once(block, marker, block_info=None):
    """A task after chunk (1, 1) of the canvas whose first run kills its worker process (as a
    crash or an OOM kill would): the marker file, made atomically, makes it happen exactly once."""
    if block_info[0]["chunk-location"][:2] == (1, 1):
        try:
            fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return block
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os._exit(1)
    return block


def test_a_scheduler_and_two_workers_give_the_same_canvas_even_when_one_dies(tmp_path):
    from distributed import Client

    paths, hs = graf()
    tm = tiled_mosaic(paths, hs, chunk=400, blend="multiband", seams="graphcut", gain_compensation=True)
    local = tm.compute()
    # the run a worker dies in: feather chunks are cheap, the test stays short
    plain = tiled_mosaic(paths, hs, chunk=400, blend="feather")
    local_levels = plain.write(tmp_path / "local.zarr")
    sched_file, procs = _start_cluster(tmp_path)
    marker = tmp_path / "killed"
    try:
        address = json.loads(sched_file.read_text())["address"]
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
            np.testing.assert_array_equal(tm.compute(client=c), local)
            # One worker dies while the canvas is written (its chunks, done or not, are lost with
            # it); the scheduler has the other recompute them. Workers run without a nanny, so the
            # dead one stays dead and the rest of the run happens on the survivor.
            dying = dataclasses.replace(plain, array=plain.array.map_blocks(kill_worker_once, str(marker), dtype=plain.array.dtype))
            levels = dying.write(tmp_path / "remote.zarr", client=c)
            assert marker.exists() and len(c.scheduler_info()["workers"]) == 1
    finally:
        _stop(procs)
        shutil.rmtree(tmp_path / "dask-scratch-space", ignore_errors=True)
    assert levels == local_levels
    got, want = zarr.open_group(str(tmp_path / "remote.zarr"), mode="r"), zarr.open_group(str(tmp_path / "local.zarr"), mode="r")
    for k in range(levels):
        np.testing.assert_array_equal(got[str(k)][...], want[str(k)][...])


def test_cli_writes_a_zarr_canvas_equal_to_the_png(tmp_path, capsys):
    paths, _ = graf()
    hspecs = ["identity"] + [f"{shared('graf', f'H1to{k}p')}^-1" for k in (2, 3, 4)]
    args = ["mosaic", *paths, "--homographies", *hspecs, "--blend", "multiband", "--gain"]
    assert main([*args, "-o", str(tmp_path / "m.png"), "--quiet"]) == 0
    assert main([*args, "--out", str(tmp_path / "m.zarr"), "--chunk", "256"]) == 0
    captured = capsys.readouterr()
    assert "chunks" in captured.err and "pyramid levels" in captured.out
    z = zarr.open_group(str(tmp_path / "m.zarr"), mode="r")
    with PIL.open(tmp_path / "m.png") as im:
        np.testing.assert_array_equal(z["0"][...], np.asarray(im))
    # A cluster option without a tiled output is refused in one line.
    assert main([*args, "-o", str(tmp_path / "x.png"), "--workers", "2"]) == 2
    assert "tiled canvas" in capsys.readouterr().err


def test_bad_tiled_inputs_are_refused():
    paths, hs = graf()
    with pytest.raises(camgeom.InvalidArgumentError, match="chunk"):
        tiled_mosaic(paths, hs, chunk=3)
    with pytest.raises(camgeom.InvalidArgumentError, match="unknown mosaic option"):
        tiled_mosaic(paths, hs, blends="feather")
    plan = camgeom.mosaic_plan([camgeom.read_image(p) for p in paths[:2]], hs[:2])
    with pytest.raises(camgeom.InvalidArgumentError, match="needs image"):
        plan.render([camgeom.read_image(paths[0])], [0], (0, 0, plan.size[0], plan.size[1]))
    with pytest.raises(camgeom.InvalidArgumentError, match="solved from the images"):
        camgeom.mosaic_plan_from_sizes([(800, 640)] * 2, 3, "uint8", hs[:2], gain_compensation=True)


@pytest.fixture(scope="module")
def graf_tiffs(tmp_path_factory):
    """graf img1-img4 as TIFFs: tiled (64 px tiles) and, for img2, in strips of 16 rows."""
    tifffile = pytest.importorskip("tifffile")
    folder = tmp_path_factory.mktemp("tiffs")
    paths, hs = graf()
    out = []
    for k, p in enumerate(paths):
        target = folder / f"img{k + 1}.tif"
        layout = dict(rowsperstrip=16) if k == 1 else dict(tile=(64, 64))
        tifffile.imwrite(target, camgeom.read_image(p), photometric="rgb", compression="zlib", **layout)
        out.append(str(target))
    return out, hs


@pytest.mark.parametrize(
    "opts",
    [
        dict(blend="feather", seams="distance"),
        dict(blend="multiband", levels=3, tile_size=256),
        dict(blend="feather", seams="graphcut", gain_compensation="channel"),
    ],
    ids=lambda o: "-".join(str(v) for v in o.values()),
)
def test_tiff_sources_read_only_their_windows_and_give_the_same_bits(graf_tiffs, opts):
    paths, hs = graf_tiffs
    images = [camgeom.read_image(p) for p in paths]
    whole = camgeom.mosaic(images, hs, **opts)
    tm = tiled_mosaic(paths, hs, chunk=300, **opts)
    np.testing.assert_array_equal(tm.compute(), whole.image)
    # A chunk samples a part of each image: its windows are read, not the files (the multi-band
    # halo of 8 x 2^levels px reaches across graf's 800 x 640 at the default levels).
    from camgeom.tiled import read_source, source_windows

    w, h = tm.plan.size
    area = (0, 0, min(300, w), min(300, h))
    need = tm.plan.sources(area)
    windows = source_windows(tm.plan, area, need, [(800, 640)] * 4, opts)
    if opts.get("levels") or opts["blend"] != "multiband":
        assert all(win is not None and (win[2] - win[0]) * (win[3] - win[1]) < 800 * 640 / 2 for win in windows)
    for i, win in zip(need, windows):
        if win is None:
            continue
        got = read_source(paths[i], win, (800, 640), 3, "uint8", None)
        x0, y0, x1, y1 = win
        # the window holds the file's pixels; nothing outside it was read (zeros)
        np.testing.assert_array_equal(got[y0:y1, x0:x1], images[i][y0:y1, x0:x1])
        outside = got.copy()
        outside[y0:y1, x0:x1] = 0
        assert not outside.any()


def test_windows_fall_back_to_the_whole_image_where_they_must(graf_tiffs, tmp_path):
    from camgeom.tiled import read_source, source_windows

    paths, hs = graf_tiffs
    plan = camgeom.mosaic_plan_from_sizes([(800, 640)] * 4, 3, "uint8", hs)
    # a window on a PNG: decoded whole
    png = graf()[0][0]
    np.testing.assert_array_equal(read_source(png, (0, 0, 10, 10), (800, 640), 3, "uint8", None), camgeom.read_image(png))
    # a TIFF laid out otherwise than planned (gray, not RGB): read whole by read_image
    gray = tmp_path / "gray.tif"
    pytest.importorskip("tifffile").imwrite(gray, np.full((640, 800), 7, np.uint8))
    assert read_source(str(gray), (0, 0, 10, 10), (800, 640), 3, "uint8", None).shape == (640, 800)
    # an image over the pixel limit is refused as read_image refuses it, window or not
    with pytest.raises(camgeom.InvalidArgumentError, match="pixels"):
        read_source(paths[0], (0, 0, 10, 10), (800, 640), 3, "uint8", 1000)
    # an alpha channel makes footprints from the whole image: no windows
    rgba = camgeom.mosaic_plan_from_sizes([(800, 640)] * 4, 4, "uint8", hs)
    assert source_windows(rgba, (0, 0, 100, 100), [0], [(800, 640)] * 4, {}) == [None]
    # a region reaching behind an image's horizon (w <= 0 in image_from_canvas) has no bounded
    # window: the whole image
    from types import SimpleNamespace

    image_from_canvas = np.array([[1.0, 0, 0], [0, 1, 0], [-0.01, 0, 1]])
    fake = SimpleNamespace(channels=3, tile_size=64, canvas_from_image=[np.linalg.inv(image_from_canvas)])
    assert source_windows(fake, (0, 0, 64, 64), [0], [(800, 640)], {}) != [None]
    assert source_windows(fake, (64, 0, 128, 64), [0], [(800, 640)], {}) == [None]
    assert source_windows(plan, (0, 0, 64, 64), [0], [(800, 640)] * 4, {})[0] is not None


@pytest.mark.parametrize(
    "layout",
    [
        dict(tile=(64, 48), compression="zlib"),
        dict(tile=(32, 32)),
        dict(rowsperstrip=7, compression="zlib"),
        dict(rowsperstrip=1000),
        dict(rowsperstrip=5, gray=True),
        dict(tile=(16, 16), wide=True),
    ],
    ids=["tiles-zlib", "tiles", "strips-zlib", "one-strip", "gray-strips", "tiles-16bit"],
)
def test_a_tiff_window_holds_the_files_pixels_for_every_layout(tmp_path, rng, layout):
    tifffile = pytest.importorskip("tifffile")
    from camgeom.tiled import _tiff_window

    layout = dict(layout)
    gray, wide = layout.pop("gray", False), layout.pop("wide", False)
    dtype = np.uint16 if wide else np.uint8
    shape = (101, 133) if gray else (101, 133, 3)  # sides that no tile or strip divides
    img = rng.integers(0, 4000 if wide else 256, shape).astype(dtype)
    path = tmp_path / "img.tif"
    tifffile.imwrite(path, img, photometric="minisblack" if gray else "rgb", **layout)
    np.testing.assert_array_equal(camgeom.read_image(path), img)
    channels = 1 if gray else 3
    # windows inside, across tile edges, on the last partial tiles, a single pixel, the whole image
    for win in [(0, 0, 133, 101), (5, 3, 70, 50), (63, 47, 65, 49), (100, 90, 133, 101), (132, 100, 133, 101), (17, 0, 18, 101)]:
        got = _tiff_window(str(path), win, (133, 101), channels, np.dtype(dtype).name)
        x0, y0, x1, y1 = win
        assert got is not None
        np.testing.assert_array_equal(got, img[y0:y1, x0:x1])


def test_a_canvas_beyond_the_in_memory_limit_is_planned_and_made_chunk_by_chunk():
    # one 100 x 80 image magnified 250 times: a 25000 x 20000 canvas (0.5 GP), beyond the
    # 2^28 pixels mosaic() holds in memory, which a tiled plan takes
    h = np.diag([250.0, 250.0, 1.0])
    with pytest.raises(camgeom.InvalidArgumentError, match="at most 268435456 pixels"):
        camgeom.mosaic_plan_from_sizes([(100, 80)], 3, "uint8", [h])
    big = camgeom.mosaic_plan_from_sizes([(100, 80)], 3, "uint8", [h], max_canvas_pixels=1 << 30)
    assert big.size[0] * big.size[1] > 1 << 28
    for bad in (0, -1):
        with pytest.raises(camgeom.InvalidArgumentError, match="max_canvas_pixels"):
            camgeom.mosaic_plan_from_sizes([(100, 80)], 3, "uint8", [h], max_canvas_pixels=bad)
    img = np.full((80, 100, 3), 7, np.uint8)
    tm = tiled_mosaic([img], [h], chunk=2048)
    assert tm.plan.size == big.size
    corner = np.asarray(tm.array[:64, :64].compute())
    # inside the image's footprint every pixel is the image's constant colour, opaque
    assert (corner[..., :3] == 7).all() and (corner[..., 3] == 255).all()


def test_whole_decodes_are_kept_per_process_within_their_bound(tmp_path, monkeypatch):
    from camgeom import tiled

    png = tmp_path / "a.png"
    img = np.arange(40 * 30 * 3, dtype=np.uint8).reshape(30, 40, 3)
    camgeom.write_image(png, img)
    first = tiled.read_source(str(png), None, (40, 30), 3, "uint8", None)
    again = tiled.read_source(str(png), (0, 0, 5, 5), (40, 30), 3, "uint8", None)
    np.testing.assert_array_equal(first, img)
    assert again is first and not first.flags.writeable  # decoded once, and shared read-only
    # the file rewritten (another size): decoded anew
    camgeom.write_image(png, img[:20])
    np.testing.assert_array_equal(tiled.read_source(str(png), None, (40, 20), 3, "uint8", None), img[:20])
    # an image larger than the bound is not kept, and keeping one evicts the oldest
    monkeypatch.setattr(tiled, "DECODED_CACHE_BYTES", img.nbytes)
    monkeypatch.setattr(tiled, "_decoded", type(tiled._decoded)())
    big = tmp_path / "big.png"
    camgeom.write_image(big, np.zeros((31, 40, 3), np.uint8))
    assert tiled.read_source(str(big), None, (40, 31), 3, "uint8", None) is not tiled.read_source(str(big), None, (40, 31), 3, "uint8", None)
    small = [tmp_path / f"s{k}.png" for k in range(2)]
    for k, p in enumerate(small):
        camgeom.write_image(p, img[:15] + k)
    a0 = tiled.read_source(str(small[0]), None, (40, 15), 3, "uint8", None)
    a1 = tiled.read_source(str(small[1]), None, (40, 15), 3, "uint8", None)
    assert tiled.read_source(str(small[1]), None, (40, 15), 3, "uint8", None) is a1
    assert tiled.read_source(str(small[0]), None, (40, 15), 3, "uint8", None) is a0  # both fit
    camgeom.write_image(big.with_name("c.png"), img[:16])
    tiled.read_source(str(big.with_name("c.png")), None, (40, 16), 3, "uint8", None)
    assert tiled.read_source(str(small[1]), None, (40, 15), 3, "uint8", None) is not a1  # evicted, least recent
