"""Jobs over collections of image files, as Dask graphs: one task per file, a report per file
(undistortion, SIFT features; matching adds a task and a report per candidate pair).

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
import tempfile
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
def _local_progress(progress: Callable[[int, int], None] | None, total: int, names: tuple[str, ...] = ()) -> Iterator[None]:
    """Count the tasks of Dask's local schedulers that give a file's result, or (with ``names``)
    the tasks of the functions so named."""
    if progress is None:
        yield
        return
    from dask.callbacks import Callback

    state = {"done": 0}

    def counted(key: Any, result: Any) -> bool:
        if not names:
            return isinstance(result, FileResult)
        name = key[0] if isinstance(key, tuple) else key
        return str(name).startswith(names)

    class _Count(Callback):
        def _posttask(self, key, result, dsk, state_, worker_id):  # noqa: D401  (Dask's hook)
            if counted(key, result) and state["done"] < total:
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


def board_one(path: str, pattern_size: tuple[int, int], pattern: str = "checkerboard", max_pixels: int | None = None) -> tuple[tuple[int, int], Any]:
    """The ``pattern`` board's (cols, rows) points found in one image file (``boards.find_board``
    on its gray image): the image's (width, height) and the (N, 2) points, pixels ((0, 0) the
    centre of the top-left pixel). Raises with the reason where the file cannot be read or the
    board is not found."""
    from .boards import _detect_one
    from .errors import CamgeomError

    o = _detect_one(Path(path), (int(pattern_size[0]), int(pattern_size[1])), pattern, max_pixels, None)
    if o.reason is not None or o.corners is None or o.size is None:
        raise CamgeomError(o.reason or "board not found")
    return o.size, o.corners


def detect_collection(
    paths: Sequence[str | os.PathLike[str]],
    pattern_size: tuple[int, int],
    square: float,
    *,
    pattern: str = "checkerboard",
    max_pixels: int | None = None,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> tuple[Any, BatchReport]:
    """Detect the board in every file as one Dask graph (``board_one`` per file, on threads, a
    LocalCluster or a cluster as :func:`map_files`): the ``boards.BoardViews`` of the files
    where it was found (board points in the unit of ``square``, as ``boards.detect_boards``
    gives them) and the per-file report. A file that cannot be read, has no board or is of
    another size than the views kept before it is reported with its reason; the run goes on."""
    from .boards import BoardViews, add_view, board_points

    obj = board_points(pattern_size, square, pattern)
    rep = map_files(
        board_one, paths, tuple(pattern_size), pattern, max_pixels, client=client, scheduler=scheduler, workers=workers, threads=threads, progress=progress
    )
    views = BoardViews()
    for r in rep.results:
        size, corners = r.value if r.ok else (None, None)
        reason = add_view(views, Path(r.path).name, size, corners, r.error, obj)
        if reason is not None and r.ok:
            r.ok, r.value, r.error = False, None, reason
    return views, rep


# ---------------------------------------------------------------------------------------------
# Features and matches across a collection
# ---------------------------------------------------------------------------------------------


@dataclass
class FileFeatures:
    """One file's SIFT features as plain arrays (what a worker sends back; ``camgeom.Features``
    stays in the process that made it).

    ``keypoints``: (N, 5) float64 x, y (pixels, (0, 0) = centre of the top-left pixel), scale,
    angle, response; ``descriptors``: (N, 128) uint8; ``size``: the image's (width, height).
    """

    keypoints: Any
    descriptors: Any
    size: tuple[int, int]

    @property
    def points(self) -> Any:
        return self.keypoints[:, :2]

    def __len__(self) -> int:
        return len(self.keypoints)


def features_one(path: str, options: dict[str, Any] | None = None, out_dir: str | None = None, max_pixels: int | None = None) -> FileFeatures:
    """The SIFT features of one image file (``camgeom.detect_features`` with ``options``); with
    ``out_dir``, also written there as ``<file name>.features.npz`` (keypoints, descriptors,
    size), atomically."""
    import numpy as np

    from . import detect_features
    from .imageio import read_image

    image = read_image(path, max_pixels=max_pixels) if max_pixels else read_image(path)
    f = detect_features(image, **(options or {}))
    out = FileFeatures(np.asarray(f.keypoints), np.asarray(f.descriptors), (image.shape[1], image.shape[0]))
    if out_dir is not None:
        target = Path(out_dir) / (Path(path).name + ".features.npz")
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", dir=target.parent)
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, keypoints=out.keypoints, descriptors=out.descriptors, size=np.asarray(out.size))
            os.replace(tmp, target)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
    return out


def features_to_folder(path: str, options: dict[str, Any] | None, out_dir: str, max_pixels: int | None = None) -> int:
    """``features_one`` writing to ``out_dir``, returning only the number of features (the
    features stay in the file, not in the report)."""
    return len(features_one(path, options, out_dir, max_pixels))


@dataclass
class PairResult:
    """What matching images ``a`` and ``b`` (indices into the files, a < b) gave.

    ``matches``: descriptor matches (nearest neighbour, ratio test); with verification,
    ``homography`` is the robust fit of ``b_from_a`` and ``inliers`` its inlier count;
    ``points_a``/``points_b`` (M, 2) are the pairs kept (the inliers when verified, every match
    otherwise), pixels. ``ok`` is False, with ``error`` saying why, when a file failed, when there
    are too few matches or when the fit failed.
    """

    a: int
    b: int
    ok: bool
    matches: int = 0
    inliers: int = 0
    points_a: Any = None
    points_b: Any = None
    homography: Any = None
    error: str | None = None
    seconds: float = 0.0


def match_one(
    fa: FileFeatures, fb: FileFeatures, ratio: float | None, verify: bool, threshold: float | None, seed: int | None, min_matches: int
) -> dict[str, Any]:
    """Match two images' features (``camgeom.match_features``) and, with ``verify``, fit
    ``b_from_a`` robustly (``camgeom.find_homography``, RANSAC); raises with the reason when the
    pair gives fewer than ``min_matches`` matches (or inliers)."""
    from . import find_homography, match_features

    m = match_features(fa.descriptors, fb.descriptors, ratio=ratio)
    idx = m.indices
    pa, pb = fa.points[idx[:, 0]], fb.points[idx[:, 1]]
    if len(m) < min_matches:
        raise InvalidArgumentError(f"only {len(m)} matches, at least {min_matches} needed")
    out: dict[str, Any] = {"matches": len(m), "inliers": 0, "points_a": pa, "points_b": pb, "homography": None}
    if verify:
        fit = find_homography(pa, pb, method="ransac", threshold=threshold, seed=seed)
        keep = fit.inliers
        if int(keep.sum()) < min_matches:
            raise InvalidArgumentError(f"{len(m)} matches but only {int(keep.sum())} homography inliers, at least {min_matches} needed")
        out.update(inliers=int(keep.sum()), points_a=pa[keep], points_b=pb[keep], homography=fit.dst_from_src)
    return out


def _guarded_pair(a: int, b: int, ra: FileResult, rb: FileResult, kwargs: dict[str, Any]) -> PairResult:
    """Match one pair; a failed file or a failed match becomes the pair's reason, not the run's end."""
    for r in (ra, rb):
        if not r.ok:
            return PairResult(a, b, False, error=f"{Path(r.path).name} has no features ({r.error})")
    t0 = time.perf_counter()
    try:
        found = match_one(ra.value, rb.value, **kwargs)
    except (MemoryError, KeyboardInterrupt, SystemExit):
        raise
    except Exception as e:  # noqa: BLE001  (a pair's failure, whatever its type, is reported)
        return PairResult(a, b, False, error=" ".join(str(e).split()) or type(e).__name__, seconds=time.perf_counter() - t0)
    return PairResult(a, b, True, seconds=time.perf_counter() - t0, **found)


def _counted(r: FileResult) -> FileResult:
    """A file's result as the report keeps it: the number of features, not the features (which
    stay on the workers until the pairs that need them are matched)."""
    if r.ok:
        return FileResult(r.path, True, value=len(r.value), seconds=r.seconds)
    return r


@dataclass
class MatchReport:
    """Features per file and matches per pair across a collection.

    ``files``: per file, its number of features or why it failed; ``pairs``: every candidate
    pair's :class:`PairResult`, in the order of the pairs asked.
    """

    files: BatchReport
    pairs: list[PairResult]
    seconds: float = 0.0

    @property
    def failures(self) -> dict[str, str]:
        """File or pair ('a.png - b.png') -> reason, for everything that failed."""
        names = [r.path for r in self.files.results]
        out = dict(self.files.failures)
        for p in self.pairs:
            if not p.ok:
                out[f"{Path(names[p.a]).name} - {Path(names[p.b]).name}"] = p.error or "failed"
        return out

    def matches(self) -> list[tuple[int, int, Any, Any]]:
        """(a, b, points_a, points_b) for every matched pair: what ``camgeom.align_images`` and
        ``stitch.match_pairs`` take and give."""
        return [(p.a, p.b, p.points_a, p.points_b) for p in self.pairs if p.ok]

    def summary(self) -> str:
        n, ok = len(self.pairs), sum(p.ok for p in self.pairs)
        return f"{self.files.summary().replace(' done in', ' with features in')}; {ok} of {n} pairs matched in {self.seconds:.2f} s"

    def csv(self) -> str:
        """The matched pairs as the CSV ``camgeom mosaic --matches`` reads
        (image_a,image_b,x_a,y_a,x_b,y_b, images by file name)."""
        names = [Path(r.path).name for r in self.files.results]
        if len(set(names)) < len(names):
            names = [r.path for r in self.files.results]
        rows = ["image_a,image_b,x_a,y_a,x_b,y_b"]
        for a, b, pa, pb in self.matches():
            rows += [f"{names[a]},{names[b]},{xa:.6f},{ya:.6f},{xb:.6f},{yb:.6f}" for (xa, ya), (xb, yb) in zip(pa.tolist(), pb.tolist())]
        return "\n".join(rows) + "\n"

    def markdown(self, title: str = "Match report") -> str:
        """The report as Markdown: a line per file, a line per pair."""
        names = [Path(r.path).name for r in self.files.results]
        lines = [self.files.markdown(title).rstrip("\n").replace("| file | outcome | seconds |", "| file | features / outcome | seconds |")]
        lines[0] = lines[0].replace(self.files.summary(), self.summary())
        lines += ["", "| pair | matches | inliers | outcome |", "|---|---|---|---|"]
        for p in self.pairs:
            outcome = "ok" if p.ok else f"failed: {p.error}"
            lines.append(f"| {names[p.a]} - {names[p.b]} | {p.matches} | {p.inliers} | {outcome.replace('|', '/')} |")
        return "\n".join(lines) + "\n"


def match_collection(
    paths: Sequence[str | os.PathLike[str]],
    *,
    pairs: Sequence[tuple[int, int]] | None = None,
    window: int | None = None,
    features: dict[str, Any] | None = None,
    ratio: float | None = None,
    verify: bool = True,
    threshold: float | None = None,
    seed: int | None = None,
    min_matches: int | None = None,
    features_dir: str | os.PathLike[str] | None = None,
    max_pixels: int | None = None,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    threads: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> MatchReport:
    """SIFT features in every file and matches between candidate pairs, as one Dask graph: a task
    per file (``features_one``: ``camgeom.detect_features`` with the options ``features``), a task
    per pair (``match_one``: ``camgeom.match_features`` with ``ratio``, then with ``verify`` the
    homography ``b_from_a`` by RANSAC with ``threshold`` and ``seed``). Runs on threads, a
    LocalCluster or a cluster as :func:`map_files` does.

    ``pairs``: the pairs to match; by default ``stitch.candidate_pairs(len(paths), window)``
    (every pair up to 20 files, each with the next ``window`` along the file order beyond).
    A file that fails is reported and its pairs are reported as not matched; a pair with fewer
    than ``min_matches`` (default ``stitch.MIN_PAIR_MATCHES``) matches or inliers is reported as
    not matched; the run goes on. ``progress(done, total)`` counts files and pairs.
    With ``features_dir``, each file's features are also written there (``features_one``).
    """
    _require_dask()
    import dask

    from .stitch import MIN_PAIR_MATCHES, candidate_pairs

    files = [os.fspath(p) for p in paths]
    n = len(files)
    if n < 2:
        raise InvalidArgumentError(f"paths: expected at least 2 images to match, got {n}")
    todo = candidate_pairs(n, window) if pairs is None else [(int(i), int(j)) for i, j in pairs]
    for i, j in todo:
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise InvalidArgumentError(f"pairs: expected pairs of distinct image indices below {n}, got ({i}, {j})")
    todo = [(min(i, j), max(i, j)) for i, j in todo]
    least = MIN_PAIR_MATCHES if min_matches is None else min_matches
    if not isinstance(least, int) or isinstance(least, bool) or least < 4:
        raise InvalidArgumentError(f"min_matches: expected at least 4 (a homography's points), got {least!r}")
    out_dir = None if features_dir is None else os.fspath(features_dir)
    if out_dir is not None and not Path(out_dir).is_dir():
        raise InvalidArgumentError(f"features_dir: {out_dir}: expected an existing folder")
    kw = {"ratio": ratio, "verify": bool(verify), "threshold": threshold, "seed": seed, "min_matches": least}
    feats = [dask.delayed(_guarded, pure=True)(features_one, p, (dict(features or {}), out_dir, max_pixels), {}) for p in files]
    tasks = [dask.delayed(_counted, pure=True)(f) for f in feats] + [dask.delayed(_guarded_pair, pure=True)(a, b, feats[a], feats[b], kw) for a, b in todo]
    t0 = time.perf_counter()
    with dask_client(client, scheduler, workers) as c:
        if c is None:
            with _local_progress(progress, len(tasks), names=("_counted", "_guarded_pair")):
                done = list(dask.compute(*tasks, scheduler="threads", num_workers=threads))
        else:
            from distributed import as_completed

            futures = c.compute(tasks)
            # a file or pair given twice is one task (pure keys): its result goes to both places
            by_key: dict[Any, Any] = {}
            for k, fut in enumerate(as_completed(futures), 1):
                by_key[fut.key] = fut.result()
                if progress is not None:
                    progress(k, len(tasks))
            done = [by_key[f.key] for f in futures]
    seconds = time.perf_counter() - t0
    return MatchReport(BatchReport(done[:n], seconds), done[n:], seconds)
