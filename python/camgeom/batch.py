"""Jobs over collections of image files, as Dask graphs: one task per file, a report per file.

The same functions run three ways, with no scheduler of camgeom's own:

- by default on threads in this process (Dask's threaded scheduler; camgeom's Rust functions
  release the GIL, so threads run them in parallel);
- on a ``distributed.LocalCluster`` (``workers=N``), processes on this machine;
- on an existing cluster (``client=`` a ``distributed.Client``, or ``scheduler=`` its address,
  e.g. ``tcp://10.0.0.5:8786``). Workers need only ``pip install camgeom`` (and the optional
  ``dask`` extra): tasks are camgeom's own top-level functions with plain arguments.

A file that fails (unreadable, wrong size, board not found...) is recorded with its reason in
the :class:`BatchReport` and the run goes on. A worker that dies mid-run has its tasks retried by
Dask on another worker (``distributed``'s ``allowed-failures``); the tasks are pure functions of
their file (outputs written atomically), so a retry gives the same result.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

from .errors import InvalidArgumentError


@dataclass
class FileResult:
    """What one file's task gave: its value, or the reason it failed."""

    path: str
    ok: bool
    value: Any = None
    error: str | None = None
    seconds: float = 0.0


@dataclass
class BatchReport:
    """Every file's result, in the order the files were given."""

    results: list[FileResult] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def succeeded(self) -> list[FileResult]:
        return [r for r in self.results if r.ok]

    @property
    def failures(self) -> dict[str, str]:
        """File -> reason, for every file that failed."""
        return {r.path: r.error or "failed" for r in self.results if not r.ok}

    def summary(self) -> str:
        n, bad = len(self.results), len(self.failures)
        return f"{n - bad} of {n} files done in {self.seconds:.2f} s" + (f", {bad} failed" if bad else "")

    def markdown(self, title: str = "Batch report") -> str:
        """The report as Markdown: a line per file with its outcome."""
        lines = [f"# {title}", "", self.summary(), "", "| file | outcome | seconds |", "|---|---|---|"]
        for r in self.results:
            outcome = "ok" if r.ok else f"failed: {r.error}"
            lines.append(f"| {r.path} | {outcome.replace('|', '/')} | {r.seconds:.3f} |")
        return "\n".join(lines) + "\n"


def _guarded(func: Callable[..., Any], path: str, args: tuple, kwargs: dict) -> FileResult:
    """Run one file's task; an exception of the task becomes the file's reason, not the run's end.

    Exceptions that mean the worker itself is broken (out of memory, interrupted) are raised so
    that Dask retries the task elsewhere.
    """
    t0 = time.perf_counter()
    try:
        value = func(path, *args, **kwargs)
    except (MemoryError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as e:  # noqa: BLE001  (a file's failure, whatever its type, is reported)
        msg = " ".join(str(e).split()) or type(e).__name__
        return FileResult(str(path), False, error=msg, seconds=time.perf_counter() - t0)
    return FileResult(str(path), True, value=value, seconds=time.perf_counter() - t0)


def _require_dask():
    try:
        import dask  # noqa: F401
    except ImportError:
        raise InvalidArgumentError("dask is not installed: pip install 'camgeom[dask]' (dask, distributed, zarr)") from None


@contextlib.contextmanager
def dask_client(client: Any = None, scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """The distributed client to run on, or None for Dask's threads in this process.

    ``client``: an existing ``distributed.Client`` (used as is). ``scheduler``: the address of a
    running scheduler (a client is connected for the duration). ``workers``: start a
    ``LocalCluster`` of that many single-threaded worker processes for the duration.
    """
    given = sum(x is not None for x in (client, scheduler, workers))
    if given > 1:
        raise InvalidArgumentError("client, scheduler, workers: give at most one of them")
    if client is not None:
        yield client
        return
    if scheduler is None and workers is None:
        yield None
        return
    _require_dask()
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler, timeout="30s") as c:
            yield c
        return
    if not isinstance(workers, int) or isinstance(workers, bool) or workers < 1:
        raise InvalidArgumentError(f"workers: expected a positive number of worker processes, got {workers!r}")
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, Client(cluster) as c:
        yield c


def map_files(
    func: Callable[..., Any],
    paths: Sequence[str | os.PathLike[str]],
    *args: Any,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    **kwargs: Any,
) -> BatchReport:
    """``func(path, *args, **kwargs)`` for every file, as one Dask graph; see the module docs.

    ``func`` must be importable by the workers (a module-level function) when a cluster runs it.
    ``threads`` bounds the local thread pool (default: the number of cores). ``progress(done,
    total)`` is called as files finish.
    """
    _require_dask()
    import dask

    files = [os.fspath(p) for p in paths]
    t0 = time.perf_counter()
    results: list[FileResult | None] = [None] * len(files)
    with dask_client(client, scheduler, workers) as c:
        if c is None:
            tasks = [dask.delayed(_guarded, pure=True)(func, p, args, kwargs) for p in files]
            with _local_progress(progress, len(files)):
                done = dask.compute(*tasks, scheduler="threads", num_workers=threads)
            results = list(done)
        else:
            from distributed import as_completed

            futures = c.map(_guarded, [func] * len(files), files, [args] * len(files), [kwargs] * len(files), pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for n, fut in enumerate(as_completed(futures), 1):
                results[index[fut.key]] = fut.result()
                if progress is not None:
                    progress(n, len(files))
    return BatchReport([r for r in results if r is not None], time.perf_counter() - t0)


@contextlib.contextmanager
def _local_progress(progress: Callable[[int, int], None] | None, total: int) -> Iterator[None]:
    if progress is None:
        yield
        return
    from dask.callbacks import Callback

    state = {"done": 0}

    class _Count(Callback):
        def _posttask(self, key, result, dsk, state_, worker_id):  # noqa: D401  (Dask's hook)
            if isinstance(result, FileResult):
                state["done"] += 1
                progress(state["done"], total)

    with _Count():
        yield


def text_progress(label: str, stream=None) -> Callable[[int, int], None]:
    """A progress(done, total) callback drawing one updating line on stderr."""
    out = stream or sys.stderr

    def show(done: int, total: int) -> None:
        filled = 30 * done // max(total, 1)
        out.write(f"\r{label} [{'#' * filled}{'.' * (30 - filled)}] {done}/{total}")
        if done >= total:
            out.write("\n")
        out.flush()

    return show


# ---------------------------------------------------------------------------------------------
# The collection jobs
# ---------------------------------------------------------------------------------------------


def undistort_one(
    path: str, camera: dict, out_dir: str, new_intrinsics: list[list[float]], size: tuple[int, int] | None, interpolation: str, max_pixels: int | None = None
) -> str:
    """Undistort one image file into ``out_dir`` (same name) with the camera ``camera`` (a camera
    file's dict, as ``camera_io.camera_to_dict`` gives) onto the pinhole camera
    ``new_intrinsics``; returns the output path. Written atomically."""
    from . import Intrinsics, undistort_image
    from .camera_io import camera_from_dict
    from .imageio import read_image, write_image

    cf = camera_from_dict(camera)
    cam = cf.camera.to_standard() if hasattr(cf.camera, "to_standard") else cf.camera
    image = read_image(path, max_pixels=max_pixels) if max_pixels else read_image(path)
    h, w = image.shape[:2]
    if cf.image_size is not None and tuple(cf.image_size) != (w, h):
        raise InvalidArgumentError(f"image is {w} x {h} px, the camera was calibrated for {cf.image_size[0]} x {cf.image_size[1]} px")
    out, _, _ = undistort_image(image, cam, new_intrinsics=Intrinsics.from_matrix(new_intrinsics), size=size, interpolation=interpolation)
    target = Path(out_dir) / Path(path).name
    write_image(target, out)
    return str(target)
