"""Peak memory per Dask worker of the tiled mosaic at two canvas sizes: the same job (a grid of
synthetic 1600 x 1200 tiles read from tiled TIFFs, feather blend, 2048 px chunks, written to
Zarr) on a LocalCluster of 2 single-threaded workers with a 2 GB memory limit each, at about
0.06 and 0.25 gigapixels. A chunk reads only the windows of the tiles it samples, so the peak per
worker should follow the chunk, not the canvas. Peak = each worker process's VmHWM (its
resident high-water mark, interpreter and Dask included). Tiles are generated into a temporary
folder (about 0.9 GB for the larger canvas) and removed; a few minutes: not part of run_all.

    .venv/bin/python benchmarks/bench_scale_memory.py [--sides 5 10] [--out FILE]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from _timing import emit
from bench_scale import TH, TW, grid, write_tiles


def peak_rss() -> int:
    """This process's peak resident memory, bytes (VmHWM)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    return 0


def run(paths: list[str], hs: list, out: Path) -> tuple[float, list[int], int]:
    from camgeom.tiled import tiled_mosaic
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, memory_limit="2GB", dashboard_address=None) as cluster, Client(cluster) as c:
        tm = tiled_mosaic(paths, hs, chunk=2048, blend="feather")
        t0 = time.perf_counter()
        tm.write(out, client=c)
        seconds = time.perf_counter() - t0
        peaks = list(c.run(peak_rss).values())
    w, h = tm.plan.size
    return seconds, peaks, w * h


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sides", type=int, nargs="+", default=[5, 10], help="tiles per side of each canvas")
    ap.add_argument("--out")
    args = ap.parse_args()
    rows = []
    for n in args.sides:
        work = Path(tempfile.mkdtemp(prefix="camgeom-bench-memory-"))
        try:
            paths = write_tiles(work, n)
            seconds, peaks, pixels = run(paths, grid(n), work / "canvas.zarr")
            rows.append(
                f"| {pixels / 1e9:.3f} GP | {n * n} x {TW}x{TH} | 2 | {seconds:.1f} | {pixels / 1e6 / seconds:.1f} | "
                + " / ".join(f"{p / 1e6:.0f}" for p in sorted(peaks))
                + " |"
            )
        finally:
            shutil.rmtree(work, ignore_errors=True)
    lines = [
        "### tiled mosaic: peak memory per worker vs canvas size (feather, 2048 px chunks, Zarr output)",
        "",
        "| canvas | tiles | workers | seconds | canvas MP/s | peak per worker (MB) |",
        "|---|---|---|---|---|---|",
        *rows,
    ]
    emit("\n".join(lines), args.out)


if __name__ == "__main__":
    main()
