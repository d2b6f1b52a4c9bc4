"""Scale-out on Dask (camgeom.tiled, camgeom.batch), small enough for run_all:

- tiled vs in-memory: the same planar mosaic (a grid of synthetic tiles read from tiled TIFFs,
  feather blend) made by ``camgeom.mosaic`` after reading every file, and by
  ``camgeom.tiled.tiled_mosaic(...).compute()`` on Dask's threads (each chunk reading its
  windows of the files). Canvas megapixels per second; the ratio is the price of tiling.
- 1 -> 2 workers: the tiled mosaic written to Zarr on a LocalCluster of 1 and of 2
  single-threaded worker processes (RAYON_NUM_THREADS=1 in the workers, so that one worker uses
  one core); parallel efficiency t1 / (2 t2), and the CPU-time efficiency cpu1 / cpu2 (the
  workers' CPU time summed: what splitting the job costs in work, which a machine without two
  free cores can measure). The cluster's start is not timed.
- a collection: undistorting N generated PNG files (1,000 by default) into a folder,
  ``camgeom.batch.map_files`` with ``undistort_one`` on Dask's threads vs the same
  ``undistort_one`` called in a loop in one process (the price or gain of the graph), and vs a
  plain loop of cv2.imread, cv2.undistort, cv2.imwrite (all decode and encode PNG: the codecs
  are part of the job).

    .venv/bin/python benchmarks/bench_scale.py [--tiles 3] [--files 1000] [--repeat 3] [--out FILE]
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


def cpu_seconds() -> float:
    """This process's CPU time (user + system, all threads), seconds."""
    import resource

    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def cluster_seconds(paths: list[str], hs: list[np.ndarray], workers: int, out: Path) -> tuple[float, float]:
    """Wall time of the timed write, and the CPU time its workers spent on it (summed)."""
    from camgeom.tiled import tiled_mosaic
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None) as cluster, Client(cluster) as c:
        tm = tiled_mosaic(paths, hs, chunk=1024, blend="feather")
        tm.write(out, client=c)  # warm-up: imports, first reads
        shutil.rmtree(out)
        cpu0 = sum(c.run(cpu_seconds).values())
        t0 = time.perf_counter()
        tm.write(out, client=c)
        seconds = time.perf_counter() - t0
        cpu = sum(c.run(cpu_seconds).values()) - cpu0
    shutil.rmtree(out)
    return seconds, cpu


def mosaic_rows(work: Path, n: int, repeat: int, cluster: bool) -> tuple[str, list[str]]:
    """The tiled mosaic against the in-memory one on threads, and (``cluster``) on 1 and 2 workers."""
    from camgeom.tiled import tiled_mosaic

    paths, hs = write_tiles(work, n), grid(n)

    def in_memory():
        return camgeom.mosaic([camgeom.read_image(p) for p in paths], hs, blend="feather").image

    def tiled():
        return tiled_mosaic(paths, hs, chunk=1024, blend="feather").compute()

    assert np.array_equal(in_memory(), tiled())
    t_mem, t_tiled = median_seconds_alternated(in_memory, tiled, repeat)
    w, h = tiled_mosaic(paths, hs, chunk=1024, blend="feather").plan.size
    mp = w * h / 1e6
    rows = [f"| tiled mosaic on threads vs in-memory mosaic (canvas MP/s) | {mp / t_tiled:.1f} | {mp / t_mem:.1f} | {t_tiled / t_mem:.2f}x the time |"]
    if cluster:
        os.environ["RAYON_NUM_THREADS"] = "1"  # inherited by the workers started below
        t1, cpu1 = cluster_seconds(paths, hs, 1, work / "c1.zarr")
        t2, cpu2 = cluster_seconds(paths, hs, 2, work / "c2.zarr")
        del os.environ["RAYON_NUM_THREADS"]
        rows.append(f"| tiled mosaic to Zarr, LocalCluster 2 workers vs 1 (s) | {t2:.2f} | {t1:.2f} | efficiency {t1 / (2 * t2):.2f} |")
        # the work the two workers did against the one's: 1.0 when splitting adds no work, the
        # efficiency two free cores would give unless something serialises the workers
        rows.append(f"| the same, workers' CPU time 2 workers vs 1 (s) | {cpu2:.2f} | {cpu1:.2f} | CPU-time efficiency {cpu1 / cpu2:.2f} |")
    return f"Canvas {w}x{h} ({mp:.1f} MP) from {n * n} tiles of {TW}x{TH} (tiled TIFFs), feather blend, 1024 px chunks", rows


def collection_rows(work: Path, files: int, repeat: int) -> tuple[str, list[str]]:
    """Undistorting a folder: map_files on threads vs the same task in a loop, and vs cv2."""
    from camgeom.batch import map_files, undistort_one
    from camgeom.camera_io import CameraFile, camera_to_dict

    # VGA-sized frames of a lens with barrel distortion
    cam = camgeom.PinholeCamera(camgeom.Intrinsics(600.0, 600.0, 319.5, 239.5), distortion=np.array([-0.25, 0.1, 0.0, 0.0, 0.0]))
    k, dist = cam.intrinsics.K, np.array([-0.25, 0.1, 0.0, 0.0, 0.0])
    src, out_a, out_b = work / "frames", work / "undist_camgeom", work / "undist_cv2"
    for d in (src, out_a, out_b):
        d.mkdir()
    frames = []
    base = texture(7, 640, 480)
    for i in range(files):
        p = src / f"frame{i:04d}.png"
        cv2.imwrite(str(p), np.roll(base, 3 * i, axis=1))
        frames.append(str(p))
    camera = camera_to_dict(CameraFile(cam, (640, 480)))

    def batch():
        rep = map_files(undistort_one, frames, camera, str(out_a), k.tolist(), None, "bilinear")
        assert not rep.failures, rep.failures

    def same_loop():
        for p in frames:
            undistort_one(p, camera, str(out_a), k.tolist(), None, "bilinear")

    def loop():
        for p in frames:
            cv2.imwrite(str(out_b / Path(p).name), cv2.undistort(cv2.imread(p), k, dist))

    t_batch, t_same = median_seconds_alternated(batch, same_loop, repeat)
    t_batch2, t_loop = median_seconds_alternated(batch, loop, repeat)
    return f"{files} PNG frames of 640x480 undistorted", [
        f"| undistort {files} files: map_files on threads vs the same undistort_one in a loop, one process (files/s) | {files / t_batch:.0f} | {files / t_same:.0f} | {t_batch / t_same:.2f}x the time |",
        f"| undistort {files} files: map_files on threads vs cv2 loop (files/s) | {files / t_batch2:.0f} | {files / t_loop:.0f} | {t_batch2 / t_loop:.2f}x the time |",
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiles", type=int, default=3, help="tiles per side of the mosaic")
    ap.add_argument("--files", type=int, default=1000, help="images in the collection")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--parts", nargs="+", choices=["mosaic", "cluster", "collection"], default=["mosaic", "cluster", "collection"])
    ap.add_argument("--out")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="camgeom-bench-scale-"))
    try:
        heads, rows = [], []
        if "mosaic" in args.parts or "cluster" in args.parts:
            head, found = mosaic_rows(work, args.tiles, args.repeat, "cluster" in args.parts)
            heads.append(head)
            rows += found
        if "collection" in args.parts:
            head, found = collection_rows(work, args.files, args.repeat)
            heads.append(head)
            rows += found
        lines = [
            "; ".join(heads) + f". {os.cpu_count()} logical cores, shared with other jobs: the worker scaling is bounded by what the machine gives.",
            "",
            "| job | camgeom | peer | ratio |",
            "|---|---|---|---|",
            *rows,
        ]
        emit("\n".join(lines), args.out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
