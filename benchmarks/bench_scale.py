"""Scale-out on Dask (camgeom.tiled, camgeom.batch), small enough for run_all:

- tiled vs in-memory: the same planar mosaic (a grid of synthetic tiles read from tiled TIFFs,
  feather blend) made by ``camgeom.mosaic`` after reading every file, and by
  ``camgeom.tiled.tiled_mosaic(...).compute()`` on Dask's threads (each chunk reading its
  windows of the files). Canvas megapixels per second; the ratio is the price of tiling.
- 1 -> 2 workers: the tiled mosaic written to Zarr on a LocalCluster of 1 and of 2
  single-threaded worker processes (RAYON_NUM_THREADS=1 in the workers, so that one worker uses
  one core); parallel efficiency t1 / (2 t2). The cluster's start is not timed.
- a collection: undistorting N generated PNG files into a folder, ``camgeom.batch.map_files``
  with ``undistort_one`` on threads vs a plain loop of cv2.imread, cv2.undistort, cv2.imwrite
  (both decode and encode PNG: the codecs are part of the job).

    .venv/bin/python benchmarks/bench_scale.py [--tiles 3] [--files 200] [--repeat 3] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import camgeom
import cv2
import numpy as np
from _timing import emit, median_seconds_alternated

TW, TH = 1600, 1200


def texture(seed: int, w: int = TW, h: int = TH) -> np.ndarray:
    """A seeded RGB texture with detail at several scales (cheap to make: upsampled noise)."""
    rng = np.random.default_rng(seed)
    out = np.zeros((h, w, 3), np.float32)
    for s, amp in ((32, 90.0), (8, 50.0), (1, 20.0)):
        small = rng.normal(0, amp, (-(-h // s), -(-w // s), 3)).astype(np.float32)
        out += np.repeat(np.repeat(small, s, axis=0), s, axis=1)[:h, :w]
    return np.clip(out + 128, 0, 255).astype(np.uint8)


def grid(n: int, w: int = TW, h: int = TH) -> list[np.ndarray]:
    """ref_from_image of an n x n grid overlapping by 10%, a slight perspective per tile."""
    rng = np.random.default_rng(1)
    hs = []
    for r in range(n):
        for c in range(n):
            m = np.array([[1, 0, c * 0.9 * w], [0, 1, r * 0.9 * h], [0, 0, 1.0]])
            m[2, :2] = rng.uniform(-1e-6, 1e-6, 2)
            hs.append(m)
    return hs


def write_tiles(folder: Path, n: int, w: int = TW, h: int = TH) -> list[str]:
    import tifffile

    paths = []
    for k in range(n * n):
        p = folder / f"tile{k:03d}.tif"
        tifffile.imwrite(p, texture(k, w, h), photometric="rgb", tile=(256, 256))
        paths.append(str(p))
    return paths


def cluster_seconds(paths: list[str], hs: list[np.ndarray], workers: int, out: Path) -> float:
    from camgeom.tiled import tiled_mosaic
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as c:
        tm = tiled_mosaic(paths, hs, chunk=1024, blend="feather")
        tm.write(out, client=c)  # warm-up: imports, first reads
        shutil.rmtree(out)
        t0 = time.perf_counter()
        tm.write(out, client=c)
        seconds = time.perf_counter() - t0
    shutil.rmtree(out)
    return seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiles", type=int, default=3, help="tiles per side of the mosaic")
    ap.add_argument("--files", type=int, default=200, help="images in the collection")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out")
    args = ap.parse_args()
    from camgeom.batch import map_files, undistort_one
    from camgeom.camera_io import CameraFile, camera_to_dict
    from camgeom.tiled import tiled_mosaic

    work = Path(tempfile.mkdtemp(prefix="camgeom-bench-scale-"))
    try:
        n = args.tiles
        paths, hs = write_tiles(work, n), grid(n)

        def in_memory():
            return camgeom.mosaic([camgeom.read_image(p) for p in paths], hs, blend="feather").image

        def tiled():
            return tiled_mosaic(paths, hs, chunk=1024, blend="feather").compute()

        assert np.array_equal(in_memory(), tiled())
        t_mem, t_tiled = median_seconds_alternated(in_memory, tiled, args.repeat)
        w, h = tiled_mosaic(paths, hs, chunk=1024, blend="feather").plan.size
        mp = w * h / 1e6

        os.environ["RAYON_NUM_THREADS"] = "1"  # inherited by the workers started below
        t1 = cluster_seconds(paths, hs, 1, work / "c1.zarr")
        t2 = cluster_seconds(paths, hs, 2, work / "c2.zarr")
        del os.environ["RAYON_NUM_THREADS"]

        # the collection: VGA-sized frames of a lens with barrel distortion
        cam = camgeom.PinholeCamera(camgeom.Intrinsics(600.0, 600.0, 319.5, 239.5), distortion=np.array([-0.25, 0.1, 0.0, 0.0, 0.0]))
        k, dist = cam.intrinsics.K, np.array([-0.25, 0.1, 0.0, 0.0, 0.0])
        src, out_a, out_b = work / "frames", work / "undist_camgeom", work / "undist_cv2"
        for d in (src, out_a, out_b):
            d.mkdir()
        frames = []
        base = texture(7, 640, 480)
        for i in range(args.files):
            p = src / f"frame{i:04d}.png"
            cv2.imwrite(str(p), np.roll(base, 3 * i, axis=1))
            frames.append(str(p))
        camera = camera_to_dict(CameraFile(cam, (640, 480)))

        def batch():
            rep = map_files(undistort_one, frames, camera, str(out_a), k.tolist(), None, "bilinear")
            assert not rep.failures, rep.failures

        def loop():
            for p in frames:
                cv2.imwrite(str(out_b / Path(p).name), cv2.undistort(cv2.imread(p), k, dist))

        t_batch, t_loop = median_seconds_alternated(batch, loop, args.repeat)
        lines = [
            f"Canvas {w}x{h} ({mp:.1f} MP) from {n * n} tiles of {TW}x{TH} (tiled TIFFs), feather blend, 1024 px chunks; "
            f"{args.files} PNG frames of 640x480 undistorted. {os.cpu_count()} logical cores, shared with other jobs: "
            "the worker scaling is bounded by what the machine gives.",
            "",
            "| job | camgeom | peer | ratio |",
            "|---|---|---|---|",
            f"| tiled mosaic on threads vs in-memory mosaic (canvas MP/s) | {mp / t_tiled:.1f} | {mp / t_mem:.1f} | {t_tiled / t_mem:.2f}x the time |",
            f"| tiled mosaic to Zarr, LocalCluster 2 workers vs 1 (s) | {t2:.2f} | {t1:.2f} | efficiency {t1 / (2 * t2):.2f} |",
            f"| undistort {args.files} files: map_files on threads vs cv2 loop (files/s) | {args.files / t_batch:.0f} | {args.files / t_loop:.0f} | {t_batch / t_loop:.2f}x the time |",
        ]
        emit("\n".join(lines), args.out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
