"""Large canvases on disk, written chunk by chunk from a Dask array: Zarr v3 with a multiscale
pyramid, and tiled pyramidal (cloud-optimised) GeoTIFF with overviews.

Both hold the canvas (H, W) or (H, W, C) of uint8 or uint16 samples at full resolution and a
pyramid of reduced resolutions, each half the size of the one before (2 x 2 block means, rounded
to nearest; a transparent pixel of an RGBA/LA canvas does not darken its block: colour is averaged
over the opaque pixels only). Nothing holds the whole canvas in memory: the full resolution is
computed chunk by chunk, each reduced level is computed from the level before as stored.

- Zarr (``.zarr``): a v3 group; arrays ``"0"`` (full resolution), ``"1"``, ... chunked
  (chunk x chunk [x C]), Zstandard-compressed (level 1); the group's attributes hold
  OME-NGFF-style ``multiscales`` metadata (axes y, x[, c]; a scale per level), which napari,
  neuroglancer and zarr readers understand.
- TIFF (``.tif``, ``.tiff``): BigTIFF, tiled (512 x 512), deflate-compressed, the reduced
  levels as further pages marked reduced-resolution (NewSubfileType 1) after the full
  resolution: the layout GDAL and QGIS read as a cloud-optimised GeoTIFF's overviews.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .errors import InvalidArgumentError

#: The edge of a pyramid's smallest level: reduction stops once both sides are at most this.
SMALLEST_LEVEL = 256
TIFF_TILE = 512


def _as_dask(canvas: Any, chunk: int):
    import dask.array as da

    a = canvas if isinstance(canvas, da.Array) else da.from_array(np.asarray(canvas), chunks=chunk)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 2, 3, 4)):
        raise InvalidArgumentError(f"canvas: expected shape (H, W) or (H, W, C) with C in 1..4, got {a.shape}")
    if a.dtype not in (np.uint8, np.uint16):
        raise InvalidArgumentError(f"canvas: expected uint8 or uint16 samples, got {a.dtype}")
    spatial = (chunk, chunk) + ((a.shape[2],) if a.ndim == 3 else ())
    return a.rechunk(spatial)


def reduce2(block: np.ndarray, has_alpha: bool) -> np.ndarray:
    """A 2 x 2 block mean of an (H, W[, C]) array (H, W even), rounded to nearest; with alpha
    (last channel), colour is averaged over the opaque weight of each block.

    In integers (sums of four samples are exact in uint16 for uint8 samples, below 2^10, and in
    uint32 for uint16; sums of colour times alpha are below 2^19 for uint8 samples, 2^35 for
    uint16: exact in uint32 / uint64):
    the mean rounded to nearest is floor((s + 2) / 4), the alpha-weighted colour
    floor((2 num + den) / (2 den)). Where one alpha a holds over the whole block (a mosaic's
    coverage is full or 0: most chunks), the weighted colour floor((2 a s + 4 a) / (8 a)) is the
    plain mean, and a block of a = 0 is all zeros: both are taken without the products.
    """
    h, w = block.shape[0] // 2, block.shape[1] // 2
    b = block[: 2 * h, : 2 * w]
    if has_alpha:
        alpha = b[..., -1]
        a0 = alpha.flat[0] if alpha.size else 0
        if alpha.size and (alpha == a0).all():
            if a0 == 0:
                return np.zeros((h, w) + b.shape[2:], block.dtype)
            has_alpha = False
    narrow = np.uint16 if block.dtype == np.uint8 else np.uint32
    if not has_alpha:
        s = b[0::2, 0::2].astype(narrow)
        s += b[0::2, 1::2]
        s += b[1::2, 0::2]
        s += b[1::2, 1::2]
        s += 2
        s >>= 2
        return s.astype(block.dtype)
    wide = np.uint32 if block.dtype == np.uint8 else np.uint64
    q = [b[dy::2, dx::2].astype(wide) for dy in (0, 1) for dx in (0, 1)]
    den = q[0][..., -1:] + q[1][..., -1:] + q[2][..., -1:] + q[3][..., -1:]
    num = sum(x[..., :-1] * x[..., -1:] for x in q)
    colour = np.where(den > 0, (2 * num + den) // np.maximum(2 * den, 1), 0)
    return np.concatenate([colour, (den + 2) >> 2], axis=-1).astype(block.dtype)


def _levels(shape: tuple[int, ...], levels: int | None) -> int:
    if levels is not None:
        if not isinstance(levels, int) or isinstance(levels, bool) or not 1 <= levels <= 30:
            raise InvalidArgumentError(f"levels: expected 1 to 30 pyramid levels, got {levels!r}")
        return levels
    n, (h, w) = 1, shape[:2]
    while max(h, w) > SMALLEST_LEVEL:
        h, w, n = (h + 1) // 2, (w + 1) // 2, n + 1
    return n


def _reduce_dask(a, has_alpha: bool):
    """The next pyramid level of a Dask array (odd edges padded by replication first)."""
    import dask.array as da

    h, w = a.shape[:2]
    pad = [(0, h % 2), (0, w % 2)] + [(0, 0)] * (a.ndim - 2)
    if h % 2 or w % 2:
        a = da.pad(a, pad, mode="edge")
    # chunks of even size keep 2 x 2 blocks inside chunks
    even = tuple(max(2, c - c % 2) for c in a.chunksize[:2]) + a.chunksize[2:]
    a = a.rechunk(even)
    return a.map_blocks(reduce2, has_alpha, chunks=tuple(tuple(c // 2 for c in cs) for cs in a.chunks[:2]) + a.chunks[2:], dtype=a.dtype)


def _compressor() -> Any:
    """Zstandard at level 1: zarr's default codec at a faster level. Measured on 2048 px RGBA
    chunks of a textured canvas: the same size as the default level (75% of the raw bytes) in
    half the time, which was most of a tiled mosaic's time per chunk."""
    import zarr.codecs

    return zarr.codecs.ZstdCodec(level=1)


def write_zarr(canvas: Any, path: str | os.PathLike[str], *, chunk: int = 2048, levels: int | None = None, compute_kwargs: dict | None = None) -> int:
    """Write ``canvas`` (a Dask or numpy array) as a Zarr v3 multiscale group; returns the number
    of levels. ``compute_kwargs`` go to Dask's compute (a ``scheduler=``, say)."""
    import dask.array as da
    import zarr

    a = _as_dask(canvas, chunk)
    n = _levels(a.shape, levels)
    has_alpha = a.ndim == 3 and a.shape[2] in (2, 4)
    target = Path(path)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent if str(target.parent) else "."))
    try:
        root = zarr.open_group(str(tmp), mode="w", zarr_format=3)
        datasets = []
        level = a
        for k in range(n):
            arr = root.create_array(str(k), shape=level.shape, chunks=level.chunksize, dtype=level.dtype, fill_value=0, compressors=_compressor())
            da.store(level, arr, lock=False, **(compute_kwargs or {}))
            datasets.append({"path": str(k), "coordinateTransformations": [{"type": "scale", "scale": [2.0**k, 2.0**k] + ([1.0] if a.ndim == 3 else [])}]})
            if k + 1 < n:
                level = _reduce_dask(da.from_zarr(arr), has_alpha).rechunk(level.chunksize)
        axes = [{"name": "y", "type": "space"}, {"name": "x", "type": "space"}] + ([{"name": "c", "type": "channel"}] if a.ndim == 3 else [])
        root.attrs["multiscales"] = [{"version": "0.5", "name": target.stem, "axes": axes, "datasets": datasets}]
        if target.exists():
            shutil.rmtree(target) if target.is_dir() else target.unlink()
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return n


def _tiles(level, tile: int, compute_kwargs: dict) -> Iterator[np.ndarray]:
    """The level's tiles in TIFF order (row of tiles by row of tiles), computing one band of
    tile rows at a time."""
    h, w = level.shape[:2]
    for y0 in range(0, h, tile):
        band = np.asarray(level[y0 : y0 + tile].compute(**compute_kwargs))
        for x0 in range(0, w, tile):
            t = band[:, x0 : x0 + tile]
            if t.shape[0] < tile or t.shape[1] < tile:
                full = np.zeros((tile, tile) + t.shape[2:], t.dtype)
                full[: t.shape[0], : t.shape[1]] = t
                t = full
            yield t


def write_tiff(canvas: Any, path: str | os.PathLike[str], *, chunk: int = 2048, levels: int | None = None, compute_kwargs: dict | None = None) -> int:
    """Write ``canvas`` as a tiled, deflate-compressed pyramidal TIFF with overviews; returns
    the number of levels. The reduced levels are computed from a temporary Zarr pyramid, so the
    canvas is computed once."""
    import dask.array as da
    import tifffile
    import zarr

    target = Path(path)
    work = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent if str(target.parent) else "."))
    try:
        n = write_zarr(canvas, work / "pyramid.zarr", chunk=chunk, levels=levels, compute_kwargs=compute_kwargs)
        root = zarr.open_group(str(work / "pyramid.zarr"), mode="r")
        tmp_tif = work / target.name
        with tifffile.TiffWriter(tmp_tif, bigtiff=True) as tw:
            for k in range(n):
                level = da.from_zarr(root[str(k)])
                photometric = "rgb" if level.ndim == 3 and level.shape[2] >= 3 else "minisblack"
                extrasamples = ("unassalpha",) if level.ndim == 3 and level.shape[2] in (2, 4) else None
                tw.write(
                    _tiles(level, TIFF_TILE, compute_kwargs or {}),
                    shape=level.shape,
                    dtype=level.dtype,
                    tile=(TIFF_TILE, TIFF_TILE),
                    photometric=photometric,
                    extrasamples=extrasamples,
                    compression="zlib",
                    subfiletype=0 if k == 0 else 1,
                    metadata=None,
                )
        os.replace(tmp_tif, target)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return n


def write_canvas(canvas: Any, path: str | os.PathLike[str], **kwargs: Any) -> int:
    """Write a large canvas by its extension: ``.zarr`` (Zarr v3 pyramid) or ``.tif``/``.tiff``
    (tiled pyramidal TIFF); returns the number of levels."""
    ext = Path(path).suffix.lower()
    if ext == ".zarr":
        return write_zarr(canvas, path, **kwargs)
    if ext in (".tif", ".tiff"):
        return write_tiff(canvas, path, **kwargs)
    raise InvalidArgumentError(f"out: {os.fspath(path)}: expected a .zarr or .tif/.tiff canvas")


def pyramid_levels(shape: tuple[int, ...]) -> list[tuple[int, int]]:
    """(height, width) of every level of the pyramid of a canvas of ``shape``."""
    h, w = shape[:2]
    out = [(h, w)]
    for _ in range(_levels(shape, None) - 1):
        h, w = math.ceil(h / 2), math.ceil(w / 2)
        out.append((h, w))
    return out
