"""A gigapixel planar mosaic on Dask: 64 synthetic 20-megapixel tiles (5472 x 3648, an 8 x 8 grid
overlapping by 10%, each with a slight perspective) with known homographies onto a canvas of
about 39400 x 26300 pixels (1.04 GP), made by camgeom.tiled on a LocalCluster of 2 worker
processes with a 2 GB memory limit each and written to Zarr. The workers are single-threaded
(one Dask thread, RAYON_NUM_THREADS=1), so that one worker uses one core.

The tiles are generated at the start (four seeded textures, each tile one of them shifted by
its own offset, written as uncompressed TIFF to a temporary folder next to the output, removed at the end; nothing is
stored in the repository) and read by the workers chunk by chunk. Reported: wall time,
throughput (canvas megapixels per second), peak resident memory per worker (VmHWM), the
workers' CPU time (summed), the machine's load average over the run (sampled once a minute),
and the same job on 1 worker for the parallel efficiency by wall time and by CPU time
(``--workers 2`` alone skips it). Progress (tiles written, canvas chunks stored, elapsed time,
load) goes to stderr once a minute. Long (tens of
minutes to hours on a loaded machine) and needs ~4 GB of temporary disk (``--work DIR``): it is
not part of the test suite.

    .venv/bin/python benchmarks/bench_mosaic_gigapixel.py [--tiles 8] [--blend feather] [--workers 2 1] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

import camgeom
import numpy as np
from _timing import emit
from bench_scale import cpu_seconds, texture
from camgeom.tiled import tiled_mosaic

W, H = 5472, 3648


def tile(k: int, bases: list[np.ndarray]) -> np.ndarray:
    """Tile k: one of a few seeded textures (``bench_scale.texture``: detail at several scales),
    shifted by its own offset, so that no two neighbours hold the same pixels (cheap to make:
    a procedural texture per tile took half a minute a tile on the loaded machine)."""
    return np.roll(bases[k % len(bases)], (37 * k, 53 * k), axis=(0, 1))


def layout(n: int) -> list[np.ndarray]:
    """ref_from_image of an n x n grid, 10% overlaps, a slight perspective per tile."""
    rng = np.random.default_rng(1)
    hs = []
    for r in range(n):
        for c in range(n):
            h = np.array([[1, 0, c * 0.9 * W], [0, 1, r * 0.9 * H], [0, 0, 1.0]])
            h[2, :2] = rng.uniform(-2e-7, 2e-7, 2)
            hs.append(h)
    return hs


def peak_rss() -> int:
    """This process's peak resident memory, bytes (VmHWM)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return 0


def log(msg: str) -> None:
    sys.stderr.write(f"[{time.strftime('%H:%M:%S')}] {msg}\n")
    sys.stderr.flush()


def _watch(out: Path, total: int, t0: float, stop: threading.Event, loads: list[float]) -> None:
    """Log the full-resolution chunks stored so far (files of the Zarr array "0") and the load
    average once a minute (appended to ``loads``)."""
    while not stop.wait(60):
        stored = [p for p in out.parent.glob(f".{out.name}.*/0/c/**/*") if p.is_file()]
        loads.append(os.getloadavg()[0])
        log(f"{len(stored)} of {total} full-resolution chunks stored, {time.perf_counter() - t0:.0f} s, load {loads[-1]:.1f}")


def run(paths: list[str], hs: list[np.ndarray], workers: int, out: Path, blend: str) -> tuple[float, list[int], int, float, list[float]]:
    """Wall time, peak memory per worker, canvas pixels, the workers' CPU time, load samples."""
    from distributed import Client, LocalCluster

    os.environ["RAYON_NUM_THREADS"] = "1"  # inherited by the workers started below
    with LocalCluster(n_workers=workers, threads_per_worker=1, memory_limit="2GB", dashboard_address=None) as cluster, Client(cluster) as c:
        tm = tiled_mosaic(paths, hs, chunk=2048, blend=blend)
        log(f"{workers} worker(s): canvas {tm.plan.size[0]} x {tm.plan.size[1]}, {len(tm.sources)} chunks")
        stop = threading.Event()
        loads = [os.getloadavg()[0]]
        cpu0 = sum(c.run(cpu_seconds).values())
        t0 = time.perf_counter()
        watcher = threading.Thread(target=_watch, args=(out, len(tm.sources), t0, stop, loads), daemon=True)
        watcher.start()
        try:
            tm.write(out, client=c)
        finally:
            stop.set()
        seconds = time.perf_counter() - t0
        cpu = sum(c.run(cpu_seconds).values()) - cpu0
        loads.append(os.getloadavg()[0])
        peaks = list(c.run(peak_rss).values())
        log(f"{workers} worker(s): {seconds:.0f} s, CPU {cpu:.0f} s, peaks per worker {[f'{p / 1e9:.2f} GB' for p in peaks]}, load {loads}")
    del os.environ["RAYON_NUM_THREADS"]
    w, h = tm.plan.size
    return seconds, peaks, w * h, cpu, loads


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tiles", type=int, default=8, help="tiles per side (8: 64 tiles, 1 GP)")
    ap.add_argument("--blend", default="feather", choices=["feather", "multiband"])
    ap.add_argument("--workers", type=int, nargs="+", default=[2, 1], help="worker counts to run, in order (default 2 then 1)")
    ap.add_argument("--work", help="folder for the temporary tiles and canvas (default: the system's temporary folder)")
    ap.add_argument("--out")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="camgeom-gigapixel-", dir=args.work))
    try:
        n = args.tiles
        paths = []
        bases = [texture(seed, W, H) for seed in range(4)]
        for k in range(n * n):
            p = work / f"tile{k:03d}.tif"
            camgeom.write_image(p, tile(k, bases))
            paths.append(str(p))
            if (k + 1) % 8 == 0:
                log(f"{k + 1} of {n * n} tiles written")
        hs = layout(n)
        runs = {}
        for workers in args.workers:
            runs[workers] = run(paths, hs, workers, work / f"canvas{workers}.zarr", args.blend)
            shutil.rmtree(work / f"canvas{workers}.zarr")
        pixels = next(iter(runs.values()))[2]
        mp = pixels / 1e6
        lines = [
            "### gigapixel mosaic on Dask (LocalCluster, 2 GB per worker)",
            "",
            "| canvas | tiles | blend | workers | seconds | MP/s | workers' CPU s | peak per worker (GB) | load | efficiency (wall / CPU) |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for workers, (t, peaks, _, cpu, loads) in sorted(runs.items()):
            eff = f"{runs[1][0] / (workers * t):.2f} / {runs[1][3] / cpu:.2f}" if 1 in runs and workers > 1 else ""
            load = f"{min(loads):.1f}-{max(loads):.1f}"
            lines.append(
                f"| {mp / 1e3:.2f} GP | {n * n} x 20 MP | {args.blend} | {workers} | {t:.0f} | {mp / t:.2f} | {cpu:.0f} | {max(peaks) / 1e9:.2f} | {load} | {eff} |"
            )
        emit("\n".join(lines), args.out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
