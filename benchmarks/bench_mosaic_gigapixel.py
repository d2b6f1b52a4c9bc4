"""A gigapixel planar mosaic on Dask: 64 synthetic 20-megapixel tiles (5472 x 3648, an 8 x 8 grid
overlapping by 10%, each with a slight perspective) with known homographies onto a canvas of
about 39400 x 26300 pixels (1.04 GP), made by camgeom.tiled on a LocalCluster of 2 worker
processes with a 2 GB memory limit each and written to Zarr.

The tiles are generated at the start (a procedural texture per tile, seeded, written as
uncompressed TIFF to a temporary folder next to the output, removed at the end; nothing is
stored in the repository) and read by the workers chunk by chunk. Reported: wall time,
throughput (canvas megapixels per second), peak resident memory per worker (VmHWM), and the
same job on 1 worker for the parallel efficiency. Long (tens of minutes) and needs ~4 GB of
temporary disk: it is not part of the test suite.

    .venv/bin/python benchmarks/bench_mosaic_gigapixel.py [--tiles 8] [--blend feather] [--out FILE]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import camgeom
import numpy as np
from _timing import emit
from camgeom.tiled import tiled_mosaic

W, H = 5472, 3648


def tile(seed: int) -> np.ndarray:
    """A textured RGB tile: sums of oriented sinusoids and seeded noise (features everywhere)."""
    rng = np.random.default_rng(seed)
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float32)
    out = np.empty((H, W, 3), np.uint8)
    for c in range(3):
        f = rng.uniform(0.005, 0.05, 2).astype(np.float32)
        v = 128 + 60 * np.sin(f[0] * xs + f[1] * ys + c) + 30 * np.cos(f[1] * xs - f[0] * ys)
        out[..., c] = np.clip(v + rng.normal(0, 8, (H, W)).astype(np.float32), 0, 255).astype(np.uint8)
    return out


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


def run(paths: list[str], hs: list[np.ndarray], workers: int, out: Path, blend: str) -> tuple[float, list[int], int]:
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, memory_limit="2GB", dashboard_address=None) as cluster, Client(cluster) as c:
        tm = tiled_mosaic(paths, hs, chunk=2048, blend=blend)
        t0 = time.perf_counter()
        tm.write(out, client=c)
        seconds = time.perf_counter() - t0
        peaks = list(c.run(peak_rss).values())
    w, h = tm.plan.size
    return seconds, peaks, w * h


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tiles", type=int, default=8, help="tiles per side (8: 64 tiles, 1 GP)")
    ap.add_argument("--blend", default="feather", choices=["feather", "multiband"])
    ap.add_argument("--out")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="camgeom-gigapixel-"))
    try:
        n = args.tiles
        paths = []
        for k in range(n * n):
            p = work / f"tile{k:03d}.tif"
            camgeom.write_image(p, tile(k))
            paths.append(str(p))
        hs = layout(n)
        t2, peaks2, pixels = run(paths, hs, 2, work / "canvas2.zarr", args.blend)
        shutil.rmtree(work / "canvas2.zarr")
        t1, peaks1, _ = run(paths, hs, 1, work / "canvas1.zarr", args.blend)
        mp = pixels / 1e6
        lines = [
            "### gigapixel mosaic on Dask (LocalCluster, 2 GB per worker)",
            "",
            "| canvas | tiles | blend | workers | seconds | MP/s | peak per worker (GB) | parallel efficiency |",
            "|---|---|---|---|---|---|---|---|",
            f"| {mp / 1e3:.2f} GP | {n * n} x 20 MP | {args.blend} | 1 | {t1:.0f} | {mp / t1:.1f} | {max(peaks1) / 1e9:.2f} | |",
            f"| {mp / 1e3:.2f} GP | {n * n} x 20 MP | {args.blend} | 2 | {t2:.0f} | {mp / t2:.1f} | {max(peaks2) / 1e9:.2f} | {t1 / (2 * t2):.2f} |",
        ]
        emit("\n".join(lines), args.out)
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
