"""Tiled mosaics on Dask: graf img1-img4 made chunk by chunk equals the in-memory mosaic for every
blend (chunks cutting every overlap), from arrays and from files, on threads, on a scheduler with
two workers started as separate processes, and written to Zarr and TIFF."""

from __future__ import annotations

import json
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


def test_a_scheduler_and_two_workers_give_the_same_canvas(tmp_path):
    from distributed import Client

    paths, hs = graf()
    opts = dict(blend="multiband", seams="graphcut", gain_compensation=True)
    local = tiled_mosaic(paths, hs, chunk=400, **opts).compute()
    sched_file, procs = _start_cluster(tmp_path)
    try:
        address = json.loads(sched_file.read_text())["address"]
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        remote = tiled_mosaic(paths, hs, chunk=400, **opts).compute(scheduler=address)
    finally:
        _stop(procs)
        shutil.rmtree(tmp_path / "dask-scratch-space", ignore_errors=True)
    np.testing.assert_array_equal(remote, local)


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
