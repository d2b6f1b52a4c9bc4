"""Planar mosaics as Dask arrays: canvases larger than memory, made on threads, on a
``distributed.LocalCluster`` or on a cluster, and written chunk by chunk to Zarr or tiled TIFF.

The plan is made once (``camgeom.mosaic_plan``: where each image lands, the gains solved from
subsampled overlaps, graph-cut seams found on a canvas of at most 0.1 MP); each chunk of the
canvas is then one task that rebuilds the plan from the images' sizes and what was solved
(``camgeom.mosaic_plan_from_sizes``, no pixels), reads only the images that chunk needs
(``MosaicPlan.sources``: those reaching what its tiles read, multi-band halo included), from
files when they are paths (of a TIFF only the window its tiles sample: ``source_windows``,
``read_source``; PNG and JPEG are decoded whole, once per process while they stay in a bounded
cache, ``DECODED_CACHE_BYTES``), and makes its pixels with the same Rust tile code as
``mosaic()``.
A chunk has the bits of the same pixels of the in-memory mosaic, whatever the chunk size; chunk
sides that are multiples of the plan's tile size make every tile once.

Memory per task: the chunk, its tiles' buffers and what it reads of the images (windows of
TIFFs, whole PNG/JPEG files), and per process the cache of decoded images, so the canvas may
exceed what ``mosaic()`` holds in memory (2^28 pixels) up to ``MAX_CANVAS_PIXELS``. Planning
reads every image only where the plan learns from pixels (gain compensation, graph-cut seams);
otherwise the sizes are read from the files' headers.

Runs on Dask's threads by default, or on a cluster: ``client=`` (a ``distributed.Client``),
``scheduler=`` (an address, ``tcp://host:8786``) or ``workers=N`` (a LocalCluster), as
``camgeom.batch`` does. Workers need camgeom installed and the image files at the same paths.
"""

from __future__ import annotations

import collections
import contextlib
import os
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Sequence, Union

import numpy as np
import numpy.typing as npt

from .errors import InvalidArgumentError

ImageSource = Union[str, "os.PathLike[str]", npt.NDArray[Any]]
Progress = Callable[[int, int, str], None]

#: The largest tiled canvas (pixels; 64 GP, 16384 chunks of 2048 px): bounded by the graph's
#: size, not by memory as ``mosaic()``'s canvas is, yet refusing a nearly degenerate homography.
MAX_CANVAS_PIXELS = 1 << 36

#: Options of ``mosaic()`` a tiled mosaic takes.
OPTIONS = ("blend", "levels", "seams", "gain_compensation", "gain_sigma_n", "gain_sigma_g", "interpolation", "reference", "use_alpha", "alpha", "tile_size")


def _header(path: str) -> tuple[tuple[int, int], int, str]:
    """(width, height), channels and dtype of an image file, from its header (Pillow)."""
    from PIL import Image

    modes = {
        "1": (1, "uint8"),
        "L": (1, "uint8"),
        "LA": (2, "uint8"),
        "RGB": (3, "uint8"),
        "RGBA": (4, "uint8"),
        "I;16": (1, "uint16"),
        "I;16B": (1, "uint16"),
        "I;16L": (1, "uint16"),
        "F": (1, "float32"),
        "CMYK": (3, "uint8"),
        "YCbCr": (3, "uint8"),
    }
    try:
        with Image.open(path) as im:
            mode = im.mode
            if mode == "P":
                found = (4 if "transparency" in im.info else 3, "uint8")
            else:
                found = modes.get(mode)  # type: ignore[assignment]
            size = im.size
    except OSError as e:
        raise InvalidArgumentError(f"images: {path}: cannot read the image header ({e})") from None
    if found is None:
        # Layouts the header does not tell plainly (16-bit colour, say): decode once.
        from .imageio import read_image

        a = read_image(path, max_pixels=None)
        return (a.shape[1], a.shape[0]), 1 if a.ndim == 2 else a.shape[2], a.dtype.name
    return size, found[0], found[1]


@dataclass
class _Recipe:
    """What a chunk's task needs to rebuild the plan: plain data (pickled to workers)."""

    sizes: list[tuple[int, int]]
    channels: int
    dtype: str
    homographies: list[list[list[float]]]
    options: dict[str, Any]
    gains: list[list[float]] | None = None
    seam_labels: tuple[int, npt.NDArray[np.uint32]] | None = None

    def plan(self) -> Any:
        from . import mosaic_plan_from_sizes

        return mosaic_plan_from_sizes(
            self.sizes,
            self.channels,
            self.dtype,
            self.homographies,
            **self.options,
            max_canvas_pixels=MAX_CANVAS_PIXELS,
            gains=self.gains,
            seam_labels=self.seam_labels,
        )


def render_chunk(
    recipe: _Recipe,
    indices: list[int],
    images: list[ImageSource],
    area: tuple[int, int, int, int],
    shape: tuple[int, ...],
    dtype: str,
    max_image_pixels: int | None,
    windows: list[Window | None] | None = None,
) -> npt.NDArray[Any]:
    """One chunk of the canvas (a module-level task, so that workers import it): images given
    as arrays or read from their paths, each only over its ``windows[k]`` where the file allows
    (``read_source``)."""
    if not indices:
        return np.zeros(shape, dtype)
    wins = windows if windows is not None else [None] * len(images)
    plan = recipe.plan()
    arrays = [
        im if isinstance(im, np.ndarray) else read_source(im, w, recipe.sizes[i], recipe.channels, dtype, max_image_pixels)
        for i, im, w in zip(indices, images, wins)
    ]
    return np.asarray(plan.render(arrays, indices, area))


#: (x0, y0, x1, y1): the source pixels x0 <= x < x1, y0 <= y < y1 of an image a chunk samples.
Window = tuple[int, int, int, int]

#: Source pixels a sample reaches beyond the point it maps to: bicubic's 4 x 4 support, and the
#: rounding of the window's corners.
SAMPLE_MARGIN = 4


def source_windows(
    plan: Any, area: tuple[int, int, int, int], indices: Sequence[int], sizes: Sequence[tuple[int, int]], options: dict[str, Any]
) -> list[Window | None]:
    """The part of each image ``indices[k]`` that making the canvas pixels ``area`` may sample
    (None: the whole image), conservatively.

    A chunk renders the plan's whole tiles that cross it; a multi-band tile samples beyond its
    tile by the reach of its pyramid (about 4 x 2^levels canvas pixels: taken twice over); an
    image's alpha footprint is read whole (its distances are measured over the image). The
    canvas region is mapped to the image by ``image_from_canvas``: the bounding box of its
    corners holds it while the region stays in front of the image (w > 0 at every corner: a
    homography maps a convex region not crossing the horizon line to the convex hull of its
    corners); otherwise the whole image.
    """
    if options.get("use_alpha") is not False and plan.channels in (2, 4):
        return [None] * len(indices)
    ts = plan.tile_size
    x0, y0 = area[0] // ts * ts, area[1] // ts * ts
    x1, y1 = -(-area[2] // ts) * ts, -(-area[3] // ts) * ts
    if options.get("blend") == "multiband":
        halo = 8 << int(options.get("levels") or 7)
        x0, y0, x1, y1 = x0 - halo, y0 - halo, x1 + halo, y1 + halo
    corners = np.array([[x0 - 0.5, y0 - 0.5, 1.0], [x1 - 0.5, y0 - 0.5, 1.0], [x0 - 0.5, y1 - 0.5, 1.0], [x1 - 0.5, y1 - 0.5, 1.0]])
    out: list[Window | None] = []
    cfi = np.asarray(plan.canvas_from_image)
    for i in indices:
        w, h = sizes[i]
        q = corners @ np.linalg.inv(cfi[i]).T
        if not np.all(q[:, 2] > 1e-12):
            out.append(None)
            continue
        xy = q[:, :2] / q[:, 2:]
        if not np.all(np.isfinite(xy)):
            out.append(None)
            continue
        lo = np.floor(xy.min(axis=0)) - SAMPLE_MARGIN
        hi = np.ceil(xy.max(axis=0)) + SAMPLE_MARGIN + 1
        wx0, wy0 = int(max(0, min(lo[0], w))), int(max(0, min(lo[1], h)))
        wx1, wy1 = int(max(wx0, min(hi[0], w))), int(max(wy0, min(hi[1], h)))
        out.append(None if (wx0, wy0, wx1, wy1) == (0, 0, w, h) else (wx0, wy0, wx1, wy1))
    return out


def _tiff_window(path: str, window: Window, size: tuple[int, int], channels: int, dtype: str, out: npt.NDArray[Any] | None = None) -> npt.NDArray[Any] | None:
    """The window of a TIFF's first page, decoding only the tiles or strips crossing it
    (tifffile's reader and codecs, without its Zarr store, whose per-call cost is most of a
    small window's read), or None where the file's layout is one ``read_image`` decodes
    differently (palette, planar samples, extra samples, another orientation...). Decoded into
    ``out`` (zeros of the window's (h, w, channels)) if given, else into a new array."""
    try:
        import tifffile
    except ImportError:
        return None
    x0, y0, x1, y1 = window
    try:
        with tifffile.TiffFile(path) as tf:
            page = tf.pages[0]
            plain = (
                isinstance(page, tifffile.TiffPage)
                and page.dtype == np.dtype(dtype)
                and page.photometric in (tifffile.PHOTOMETRIC.MINISBLACK, tifffile.PHOTOMETRIC.RGB)
                and page.samplesperpixel == channels
                and not page.extrasamples
                and (channels == 1 or page.planarconfig == tifffile.PLANARCONFIG.CONTIG)
                and (274 not in page.tags or page.tags[274].value == 1)  # Orientation: top-left
                and (page.imagewidth, page.imagelength) == tuple(size)
                and page.imagedepth == 1
                and len(tf.series) >= 1
                and tf.series[0].shape[:2] == (size[1], size[0])
            )
            if not plain:
                return None
            if page.is_tiled:
                th, tw = page.tilelength, page.tilewidth
                across = -(-page.imagewidth // tw)
                wanted = [r * across + c for r in range(y0 // th, -(-y1 // th)) for c in range(x0 // tw, -(-x1 // tw))]
            else:
                rows = min(page.rowsperstrip or page.imagelength, page.imagelength)
                wanted = list(range(y0 // rows, -(-y1 // rows)))
            if len(page.dataoffsets) != int(np.prod(page.chunked)) or (wanted and wanted[-1] >= len(page.dataoffsets)):
                return None
            block = out if out is not None else np.zeros((y1 - y0, x1 - x0, channels), np.dtype(dtype))
            decode = page.decode
            offsets = [page.dataoffsets[i] for i in wanted]
            counts = [page.databytecounts[i] for i in wanted]
            for data, index in tf.filehandle.read_segments(offsets, counts, indices=wanted, sort=True):
                segment, (_, _, sy, sx, _), _ = decode(data, index, _fullsize=page.is_tiled)
                if segment is None:
                    continue  # a missing tile reads as zeros, as the whole page's decode gives
                seg = segment.reshape(segment.shape[-3], segment.shape[-2], -1)
                ay0, ay1 = max(y0, sy), min(y1, sy + seg.shape[0], page.imagelength)
                ax0, ax1 = max(x0, sx), min(x1, sx + seg.shape[1], page.imagewidth)
                if ay0 < ay1 and ax0 < ax1:
                    block[ay0 - y0 : ay1 - y0, ax0 - x0 : ax1 - x0] = seg[ay0 - sy : ay1 - sy, ax0 - sx : ax1 - sx]
    except (OSError, ValueError, KeyError, TypeError, IndexError, NotImplementedError, tifffile.TiffFileError):
        return None
    return block if channels > 1 else block[..., 0]


#: Bytes of whole decoded images (PNG, JPEG, and any file read whole) a process keeps for the
#: chunks that follow: a 20 MP image reaches about six 2048 px chunks, each of which would
#: decode it again (measured on a loaded machine: 4-4.5 s for a textured 20 MP PNG, 7-8 s for
#: its JPEG, against about 1 s for a whole chunk). The least recently used go first; a larger
#: image is not kept.
DECODED_CACHE_BYTES = 256 << 20

_decoded: collections.OrderedDict[tuple[Any, ...], npt.NDArray[Any]] = collections.OrderedDict()
_decoded_lock = threading.Lock()


def _read_whole(path: str, max_pixels: int | None) -> npt.NDArray[Any]:
    """``read_image(path)``, from the process's cache of decoded images when the same file
    (path, size and modification time) was decoded before; read-only, as it is shared."""
    from .imageio import read_image

    try:
        st = os.stat(path)
    except OSError:
        return read_image(path, max_pixels=max_pixels)  # its error names the file
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns, st.st_ino, max_pixels)
    with _decoded_lock:
        hit = _decoded.get(key)
        if hit is not None:
            _decoded.move_to_end(key)
            return hit
    a = read_image(path, max_pixels=max_pixels)
    a.flags.writeable = False
    if a.nbytes <= DECODED_CACHE_BYTES:
        with _decoded_lock:
            _decoded[key] = a
            held = sum(v.nbytes for v in _decoded.values())
            while held > DECODED_CACHE_BYTES:
                held -= _decoded.popitem(last=False)[1].nbytes
    return a


def read_source(path: str, window: Window | None, size: tuple[int, int], channels: int, dtype: str, max_pixels: int | None) -> npt.NDArray[Any]:
    """An image file as a chunk needs it. With a ``window`` and a plainly laid out TIFF, only the
    window is read and decoded, straight into a zero-filled full-size array whose other pages
    are never touched (the render samples only inside the window): its memory and its cost are
    the window's. Any other file (PNG and JPEG must be decoded whole) is read whole by
    ``read_image``, once per process while it stays among the last ``DECODED_CACHE_BYTES`` of
    such images (then read-only)."""
    from .imageio import DEFAULT_MAX_IMAGE_PIXELS

    # An image over the decompression-bomb limit goes to read_image, which refuses it by name.
    small = size[0] * size[1] <= (max_pixels if max_pixels is not None else DEFAULT_MAX_IMAGE_PIXELS)
    if window is not None and small and path.lower().endswith((".tif", ".tiff")):
        w, h = size
        x0, y0, x1, y1 = window
        full = np.zeros((h, w, channels), dtype)
        if _tiff_window(path, window, size, channels, dtype, out=full[y0:y1, x0:x1]) is not None:
            return full if channels > 1 else full[..., 0]
    return _read_whole(path, max_pixels)


@dataclass
class TiledMosaic:
    """A planar mosaic as a Dask array.

    Attributes:
        array: the canvas, (H, W, C) (or (H, W) flattened gray), chunked ``chunk`` x ``chunk``;
            nothing is computed until it is asked for.
        offset: (x, y): canvas pixel (u, v) is reference pixel (u + x, v + y).
        gains: (N, K) gains applied to the images.
        plan: the ``MosaicPlan``.
        chunk: the chunk side, pixels.
    """

    array: Any
    offset: tuple[int, int]
    gains: npt.NDArray[np.float64]
    plan: Any
    chunk: int
    sources: list[list[int]] = field(default_factory=list, repr=False)

    def compute(self, *, client: Any = None, scheduler: str | None = None, workers: int | None = None, progress: Progress | None = None) -> npt.NDArray[Any]:
        """The whole canvas in memory (for canvases that fit). ``progress(done, total, 'chunks')``
        is called as chunks are made on threads (not on a cluster)."""
        from .batch import dask_client

        with dask_client(client, scheduler, workers) as c, _chunk_progress(progress if c is None else None, len(self.sources)):
            return np.asarray(self.array.compute(scheduler=c if c is not None else "threads"))

    def write(
        self,
        path: str | os.PathLike[str],
        *,
        client: Any = None,
        scheduler: str | None = None,
        workers: int | None = None,
        levels: int | None = None,
        progress: Progress | None = None,
    ) -> int:
        """Write the canvas to ``.zarr`` (Zarr v3 multiscale) or ``.tif`` (tiled pyramidal BigTIFF)
        chunk by chunk (``camgeom.canvas_io``); returns the number of pyramid levels.
        ``progress`` as in ``compute``."""
        from .batch import dask_client
        from .canvas_io import write_canvas

        with dask_client(client, scheduler, workers) as c, _chunk_progress(progress if c is None else None, len(self.sources)):
            kw = {"scheduler": c if c is not None else "threads"}
            return write_canvas(self.array, path, chunk=self.chunk, levels=levels, compute_kwargs=kw)


@contextlib.contextmanager
def _chunk_progress(progress: Progress | None, total: int) -> Iterator[None]:
    """Report chunks made by Dask's local schedulers (their tasks are named after render_chunk)."""
    if progress is None:
        yield
        return
    from dask.callbacks import Callback

    state = {"done": 0}

    class _Count(Callback):  # type: ignore[misc]
        def _posttask(self, key: Any, result: Any, dsk: Any, state_: Any, worker_id: Any) -> None:  # noqa: D401  (Dask's hook)
            name = key[0] if isinstance(key, tuple) else key
            if str(name).startswith("render_chunk") and state["done"] < total:
                state["done"] += 1
                progress(state["done"], total, "chunks")

    progress(0, total, "chunks")
    with _Count():
        yield


def _needs_pixels(options: dict[str, Any]) -> bool:
    return bool(options.get("gain_compensation")) or options.get("seams") == "graphcut"


def tiled_mosaic(
    images: Sequence[ImageSource],
    homographies: Sequence[npt.ArrayLike] | npt.ArrayLike,
    *,
    chunk: int = 2048,
    max_image_pixels: int | None = None,
    progress: Any = None,
    **options: Any,
) -> TiledMosaic:
    """The mosaic of ``images`` (arrays, or paths read where the chunks are made) mapped to the
    reference plane by ``homographies`` (``ref_from_image``), as ``mosaic()`` makes it, as a
    Dask array of ``chunk`` x ``chunk`` chunks; ``options`` are ``mosaic()``'s (blend, seams,
    gains...). ``progress`` (``progress(done, total, stage)``) reports the planning stages."""
    _require_dask()
    import dask
    import dask.array as da

    from . import mosaic_plan

    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise InvalidArgumentError(f"options: unknown mosaic option(s) {', '.join(unknown)}; expected some of {', '.join(OPTIONS)}")
    if not isinstance(chunk, int) or isinstance(chunk, bool) or not 16 <= chunk <= 1 << 16:
        raise InvalidArgumentError(f"chunk: expected a chunk side of 16 to 65536 pixels, got {chunk!r}")
    sources = [im if isinstance(im, np.ndarray) else os.fspath(im) for im in images]
    if not sources:
        raise InvalidArgumentError("images: expected at least one image")
    hs = [np.asarray(h, np.float64).tolist() for h in homographies]
    if _needs_pixels(options):
        from .imageio import read_image

        arrays = [s if isinstance(s, np.ndarray) else read_image(s, max_pixels=max_image_pixels) for s in sources]
        plan = mosaic_plan(arrays, hs, progress=progress, max_canvas_pixels=MAX_CANVAS_PIXELS, **options)
        sizes = [(a.shape[1], a.shape[0]) for a in arrays]
        channels, dtype = plan.channels, plan.dtype
        del arrays
    else:
        heads = [((s.shape[1], s.shape[0]), 1 if s.ndim == 2 else s.shape[2], s.dtype.name) if isinstance(s, np.ndarray) else _header(s) for s in sources]
        sizes = [h[0] for h in heads]
        channels, dtype = heads[0][1], heads[0][2]
        recipe0 = _Recipe(sizes, channels, dtype, hs, dict(options))
        plan = recipe0.plan()
    recipe = _Recipe(sizes, channels, dtype, hs, dict(options), plan.gains.tolist(), plan.seam_labels)
    w, h = plan.size
    colour = 1 if channels <= 2 else 3
    out_c = colour + (0 if options.get("alpha") is False else 1)
    tail: tuple[int, ...] = () if out_c == 1 else (out_c,)
    # The recipe and the in-memory images are graph nodes of their own, hashed once: as plain
    # arguments, Dask would walk and hash them again for every chunk (most of the graph's making).
    recipe_node = dask.delayed(recipe, pure=True)
    nodes = [dask.delayed(s, pure=True) if isinstance(s, np.ndarray) else s for s in sources]
    rows, all_sources = [], []
    for y0 in range(0, h, chunk):
        row = []
        for x0 in range(0, w, chunk):
            area = (x0, y0, min(x0 + chunk, w), min(y0 + chunk, h))
            shape = (area[3] - y0, area[2] - x0) + tail
            need = plan.sources(area)
            all_sources.append(need)
            windows = source_windows(plan, area, need, sizes, options)
            task = dask.delayed(render_chunk, pure=True)(recipe_node, need, [nodes[i] for i in need], area, shape, dtype, max_image_pixels, windows)
            row.append(da.from_delayed(task, shape=shape, dtype=dtype))
        rows.append(da.concatenate(row, axis=1))
    array = da.concatenate(rows, axis=0)
    return TiledMosaic(array=array, offset=plan.offset, gains=plan.gains, plan=plan, chunk=chunk, sources=all_sources)


def _require_dask() -> None:
    from .batch import _require_dask as need

    need()
