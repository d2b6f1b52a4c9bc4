"""Checkerboard views from image files: detect the board in each, say why where it is not found.

The board frame: corner k of a (cols, rows) pattern (row-major, as find_checkerboard orders it) is
the board point (X, Y, Z) = ((k % cols) * square, (k // cols) * square, 0), in the square's unit.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import _camgeom


@dataclass
class BoardViews:
    """What detection gave: the views found (names, board points, corners) and the reasons of the rest."""

    names: list[str] = field(default_factory=list)
    object_points: list[np.ndarray] = field(default_factory=list)  # (N, 3) board points per view
    image_points: list[np.ndarray] = field(default_factory=list)  # (N, 2) pixels per view
    failures: dict[str, str] = field(default_factory=dict)  # image name -> reason
    image_size: tuple[int, int] | None = None  # (width, height) shared by the views found


def board_points(pattern_size: tuple[int, int], square: float) -> np.ndarray:
    """(cols * rows, 3) board points of the inner corners, row-major, Z = 0."""
    cols, rows = pattern_size
    k = np.arange(cols * rows)
    return np.column_stack([(k % cols) * square, (k // cols) * square, np.zeros(len(k))]).astype(float)


def _gray(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        im.load()
        if im.mode in ("I;16", "I;16B", "I", "F"):
            a = np.asarray(im, dtype=np.float64)
            lo, hi = float(a.min()), float(a.max())
            return np.round(255 * (a - lo) / max(hi - lo, 1e-12)).astype(np.uint8)
        return np.asarray(im.convert("L"))


def detect_boards(
    paths: Sequence[str | Path],
    pattern_size: tuple[int, int],
    square: float,
    *,
    progress: Callable[[int, int, str, str | None], object] | None = None,
) -> BoardViews:
    """Detect a (cols, rows) inner-corner checkerboard in each image file.

    An unreadable file, an image of another size than the first view found, or a board not found
    is recorded in ``failures`` with its reason and the others go on. ``progress(done, total,
    name, reason_or_None)`` is called after each image.
    """
    if square <= 0 or not np.isfinite(square):
        raise _camgeom_error("square", f"expected a positive square size, got {square}")
    out = BoardViews()
    obj = board_points(pattern_size, square)
    for i, p in enumerate(paths):
        path = Path(p)
        reason: str | None = None
        try:
            img = _gray(path)
        except Exception as e:  # noqa: BLE001  (Pillow raises many types for corrupt files)
            reason = f"cannot read the image: {e}"
        else:
            size = (img.shape[1], img.shape[0])
            if out.image_size is not None and size != out.image_size:
                reason = f"image is {size[0]}x{size[1]}, the other views are {out.image_size[0]}x{out.image_size[1]}"
            else:
                r = _camgeom.find_checkerboard(img, pattern_size)
                if r.found and r.corners is not None:
                    out.names.append(path.name)
                    out.object_points.append(obj.copy())
                    out.image_points.append(r.corners)
                    out.image_size = size
                else:
                    reason = r.reason or "board not found"
        if reason is not None:
            out.failures[path.name] = reason
        if progress is not None:
            progress(i + 1, len(paths), path.name, reason)
    return out


def _camgeom_error(arg: str, expected: str) -> Exception:
    from .errors import InvalidArgumentError

    return InvalidArgumentError(f"{arg}: {expected}")


def print_progress(done: int, total: int, name: str, reason: str | None) -> None:
    """A progress bar on stderr, with one line per image where the board was not found."""
    if reason is not None:
        sys.stderr.write(f"\r{name}: not used: {reason}\n")
    bar = "#" * int(30 * done / max(total, 1))
    sys.stderr.write(f"\rdetecting [{bar:<30}] {done}/{total} {name:<24}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
