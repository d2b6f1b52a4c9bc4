"""What every benchmark here shares: median wall times after a warm-up, and writing the table."""

from __future__ import annotations

import os
import statistics
import time
from typing import Callable


def median_seconds(fn: Callable[[], object], repeats: int) -> float:
    """Median of `repeats` timed runs of fn, after one untimed warm-up (page faults, thread pools)."""
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def median_seconds_alternated(fa: Callable[[], object], fb: Callable[[], object], repeat: int) -> tuple[float, float]:
    """Medians of `repeat` runs of fa and fb, alternated so both see the same machine load."""
    fa(), fb()
    ta: list[float] = []
    tb: list[float] = []
    for _ in range(repeat):
        for f, ts in ((fa, ta), (fb, tb)):
            t = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t)
    return statistics.median(ta), statistics.median(tb)


def emit(table: str, out: str | os.PathLike[str] | None) -> None:
    """Print the markdown table and, if asked, write it to `out` (what run_all.py collects)."""
    print(table)
    if out:
        with open(out, "w") as f:
            f.write(table + "\n")
