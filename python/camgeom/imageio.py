"""Read and write images as numpy arrays with Pillow (PNG, TIFF, JPEG, and what else Pillow reads).

Arrays are (H, W) for one channel and (H, W, C) otherwise, of dtype uint8, uint16 (16-bit
grayscale) or float32 (32-bit float TIFF, one channel): exactly what the warp functions take.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Union

import numpy as np
import numpy.typing as npt
from PIL import Image

from .errors import InvalidArgumentError

PathLike = Union[str, "os.PathLike[str]"]

__all__ = ["read_image", "write_image", "write_atomically"]


def write_atomically(path: PathLike, write: Callable[[str], object], suffix: str = "") -> None:
    """Call ``write(tmp)`` on a temporary file in ``path``'s folder (its name ending in ``suffix``,
    by default ``path``'s extension, so that writers that go by the extension still do), then
    rename it to ``path``: a reader never sees a half-written file, and a failed write leaves
    ``path`` as it was (the temporary file is removed)."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=suffix or p.suffix)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def read_image(path: PathLike) -> npt.NDArray[np.generic]:
    """Read an image file into a numpy array.

    8-bit images give uint8 arrays: (H, W) for grayscale, (H, W, 2) for grayscale + alpha,
    (H, W, 3) RGB, (H, W, 4) RGBA (palette images are expanded to RGB or RGBA). 16-bit
    grayscale gives uint16 (H, W); 32-bit float gives float32 (H, W). 32-bit integer images are
    read as uint16 when their values fit, and refused otherwise.
    """
    with Image.open(path) as im:
        im.load()
        mode = im.mode
        if mode == "1":
            im, mode = im.convert("L"), "L"
        elif mode == "P":
            target = "RGBA" if "transparency" in im.info else "RGB"
            im, mode = im.convert(target), target
        elif mode in ("CMYK", "YCbCr", "LAB", "HSV"):
            im, mode = im.convert("RGB"), "RGB"
        if mode in ("L", "LA", "RGB", "RGBA"):
            return np.asarray(im, dtype=np.uint8).copy()
        if mode.startswith("I;16"):
            return np.asarray(im).astype(np.uint16)
        if mode == "I":
            a = np.asarray(im)
            if a.size and (a.min() < 0 or a.max() > 65535):
                raise InvalidArgumentError(f"path: {path}: 32-bit integer values outside 0..65535")
            return a.astype(np.uint16)
        if mode == "F":
            return np.asarray(im, dtype=np.float32).copy()
        raise InvalidArgumentError(f"path: {path}: unsupported image mode {mode!r}")


def write_image(path: PathLike, image: npt.ArrayLike) -> None:
    """Write a numpy image (atomically: see ``write_atomically``); the format follows the file
    extension (.png, .tif/.tiff, .jpg...).

    uint8 (H, W), (H, W, 1..4) are written as L, LA, RGB, RGBA; uint16 only as one channel
    (Pillow writes 16-bit grayscale, not 16-bit colour); float32 only as one channel, to TIFF.
    JPEG takes uint8 with 1 or 3 channels. The input is not modified.
    """
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[:, :, 0]
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (2, 3, 4)):
        raise InvalidArgumentError(f"image: expected shape (H, W) or (H, W, C) with C in 1..4, got {a.shape}")
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if a.dtype == np.uint8:
        if ext in (".jpg", ".jpeg") and a.ndim == 3 and a.shape[2] != 3:
            raise InvalidArgumentError(f"image: JPEG stores 1 or 3 channels, got {a.shape[2]}")
        # Pillow infers L, LA, RGB, RGBA from the shape (its mode argument is deprecated).
        im = Image.fromarray(np.ascontiguousarray(a))
    elif a.dtype == np.uint16:
        if a.ndim != 2:
            raise InvalidArgumentError(f"image: 16-bit images can be written with one channel only, got {a.shape}")
        im = Image.fromarray(np.ascontiguousarray(a, dtype="<u2"))
    elif a.dtype == np.float32:
        if a.ndim != 2 or ext not in (".tif", ".tiff"):
            raise InvalidArgumentError("image: float32 images are written to TIFF with one channel only")
        im = Image.fromarray(np.ascontiguousarray(a))
    else:
        raise InvalidArgumentError(f"image: expected dtype uint8, uint16 or float32, got {a.dtype}")
    write_atomically(path, im.save)
