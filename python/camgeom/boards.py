"""Board views from image files: detect the board in each, say why where it is not found.

Boards (``pattern``): ``"checkerboard"`` (inner corners, :func:`camgeom.find_checkerboard`),
``"circles"`` (a symmetric circle grid) and ``"acircles"`` (an asymmetric one; both by
:func:`camgeom.find_circle_grid`, in ``cv2.findCirclesGrid``'s order), and ``"charuco"`` (OpenCV's
ChArUco board of (cols, rows) *squares*, :func:`camgeom.detect_charuco`: any part of the board is a
view, each corner known by its id). The board frame: point k of a (cols, rows) pattern (row-major) is
the board point (X, Y, Z) = ((k % cols) * square, (k // cols) * square, 0) for checkerboards and
symmetric grids, ((2 (k % cols) + (k // cols) % 2) * square, (k // cols) * square, 0) for asymmetric
grids (OpenCV's object points), and for ChArUco corner id k (OpenCV's ``getChessboardCorners``)
((k % (cols - 1) + 1) * square, (k // (cols - 1) + 1) * square, 0), in the unit of ``square`` (the
square size, or the circle spacing). Pixels: (0, 0) is the centre of the top-left pixel.

A checkerboard with OpenCV's marker (``marker_origin``; ``cv2.findChessboardCornersSB`` with
``CALIB_CB_MARKER``, the "radon checkerboard" of OpenCV's ``gen_pattern.py -m``: three dots in an L near
the board's centre) is found in part, as a ChArUco board: ``pattern_size`` is the whole board's inner
corners in the marker's frame (:func:`camgeom.find_marked_checkerboard`, OpenCV's order) and
``marker_origin`` the (column, row) among them of the marker's origin corner. For ``gen_pattern.py -c C
-r R -m x y x y-1 x+1 y`` (its documented layout: the L's dark corner square (x, y) with arms above and
to the right) that is ``pattern_size = (C - 1, R - 1)``, ``marker_origin = (x - 1, R - 2 - y)``.

Images are read by camgeom's own codecs (:func:`camgeom.imageio.read_image`), which refuse files
declaring more than ``max_pixels`` pixels before decoding them.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import _camgeom
from ._files import PathLike, write_text
from .errors import CamgeomError, InvalidArgumentError

__all__ = ["BoardViews", "PATTERNS", "board_points", "detect_boards", "find_board", "draw_board", "write_corners_csv", "print_progress"]

#: Columns of the corners CSV (Bouguet's toolbox export; ``camgeom calibrate --corners`` reads it).
CSV_COLUMNS = ("image", "index", "x_px", "y_px", "X_mm", "Y_mm", "Z_mm")


@dataclass
class BoardViews:
    """What detection gave: the views found (names, board points, corners) and the reasons of the rest."""

    names: list[str] = field(default_factory=list)
    object_points: list[np.ndarray] = field(default_factory=list)  # (N, 3) board points per view
    image_points: list[np.ndarray] = field(default_factory=list)  # (N, 2) pixels per view
    ids: list[np.ndarray] = field(default_factory=list)  # (N,) board point index per view (a ChArUco view's corner ids)
    failures: dict[str, str] = field(default_factory=dict)  # image name -> reason
    image_size: tuple[int, int] | None = None  # (width, height) shared by the views found


#: The boards :func:`detect_boards` finds.
PATTERNS = ("checkerboard", "circles", "acircles", "charuco")

#: The ArUco dictionary of ChArUco boards unless one is given (OpenCV's tutorials' board).
DEFAULT_DICTIONARY = "DICT_4X4_50"

#: Fewest corners of a ChArUco view used for calibration, spanning two rows and two columns (a view's
#: homography needs four points off one line; a few more keep it from resting on one marker pair).
MIN_CHARUCO_CORNERS = 6


def _check_pattern(pattern: str) -> None:
    if pattern not in PATTERNS:
        raise InvalidArgumentError(f"pattern: expected one of {', '.join(PATTERNS)}, got {pattern!r}")


def board_points(pattern_size: tuple[int, int], square: float, pattern: str = "checkerboard") -> np.ndarray:
    """(cols * rows, 3) board points of the pattern's points, row-major, Z = 0 (see the module); for
    ``"charuco"`` ((cols - 1) * (rows - 1), 3), the point of corner id k in row k."""
    _check_pattern(pattern)
    if not square > 0 or not np.isfinite(square):
        raise InvalidArgumentError(f"square: expected a positive square size, got {square}")
    cols, rows = pattern_size
    if pattern == "charuco":
        cols, rows = cols - 1, rows - 1
    k = np.arange(cols * rows)
    if pattern == "charuco":
        k_col, k_row = k % cols + 1, k // cols + 1
        return np.column_stack([k_col * square, k_row * square, np.zeros(len(k))]).astype(float)
    col, row = k % cols, k // cols
    x = 2 * col + row % 2 if pattern == "acircles" else col
    return np.column_stack([x * square, row * square, np.zeros(len(k))]).astype(float)


def find_board(
    image: np.ndarray,
    pattern_size: tuple[int, int],
    pattern: str = "checkerboard",
    *,
    marker_ratio: float | None = None,
    dictionary: str = DEFAULT_DICTIONARY,
    legacy: bool = False,
    marker_origin: tuple[int, int] | None = None,
) -> tuple[np.ndarray | None, str | None]:
    """(points, None) if the ``pattern`` board is in the (H, W) uint8 ``image``, else (None, reason).

    ``"charuco"``: ``pattern_size`` is the board's (cols, rows) squares, ``marker_ratio`` its
    markers' side over the square's, ``dictionary`` their ArUco dictionary, ``legacy`` the layout
    OpenCV drew before 4.6 for boards with an even number of rows (``setLegacyPattern(True)``);
    ``points`` has one row per
    corner id (as :func:`board_points`), NaN for the corners not seen, and the view is refused
    (reason given) with fewer than ``MIN_CHARUCO_CORNERS`` corners or all of them on one line of the
    board.

    ``"checkerboard"`` with ``marker_origin``: a board with OpenCV's marker (see the module); ``points``
    has one row per inner corner of the board, NaN for those not seen, and the view is refused when
    the grid found does not fit the board around its origin.
    """
    _check_pattern(pattern)
    if marker_origin is not None:
        if pattern != "checkerboard":
            raise InvalidArgumentError(f"marker_origin: only a checkerboard carries OpenCV's marker, not {pattern!r}")
        return _find_marked(image, pattern_size, marker_origin)
    if pattern == "charuco":
        if marker_ratio is None:
            raise InvalidArgumentError("marker_ratio: a ChArUco board needs its markers' side over its squares' side")
        ids, corners, marker_ids, _ = _camgeom.detect_charuco(image, pattern_size, marker_ratio, dictionary, legacy=legacy)
        inner = pattern_size[0] - 1
        if len(ids) < MIN_CHARUCO_CORNERS or len(np.unique(ids % inner)) < 2 or len(np.unique(ids // inner)) < 2:
            return (
                None,
                f"only {len(ids)} ChArUco corners (from {len(marker_ids)} of the board's markers); at least {MIN_CHARUCO_CORNERS} off one line are needed",
            )
        points = np.full((inner * (pattern_size[1] - 1), 2), np.nan)
        points[ids] = corners
        return points, None
    if pattern == "checkerboard":
        r = _camgeom.find_checkerboard(image, pattern_size)
        return (r.corners, None) if r.found else (None, r.reason or "board not found")
    g = _camgeom.find_circle_grid(image, pattern_size, asymmetric=pattern == "acircles")
    return (g.centres, None) if g.found else (None, g.reason or "grid not found")


def _find_marked(image: np.ndarray, pattern_size: tuple[int, int], marker_origin: tuple[int, int]) -> tuple[np.ndarray | None, str | None]:
    cols, rows = pattern_size
    oc, orow = marker_origin
    if not (0 <= oc < cols and 0 <= orow < rows):
        raise InvalidArgumentError(f"marker_origin: expected a (column, row) inside the board's {cols} x {rows} inner corners, got {marker_origin}")
    r = _camgeom.find_marked_checkerboard(image)
    if not r.found:
        return None, r.reason or "board not found"
    (gc, gr), (c0, r0) = r.pattern_size, r.origin
    # Grid corner (c, r) is board corner (c - c0 + oc, r - r0 + orow).
    dc, dr = oc - c0, orow - r0
    if dc < 0 or dr < 0 or dc + gc > cols or dr + gr > rows:
        return None, (
            f"the grid found ({gc} x {gr} inner corners, the marker's origin at its corner ({c0}, {r0})) runs past "
            f"the {cols} x {rows} board with the origin at ({oc}, {orow})"
        )
    points = np.full((cols * rows, 2), np.nan)
    grid = np.asarray(r.corners).reshape(gr, gc, 2)
    points.reshape(rows, cols, 2)[dr : dr + gr, dc : dc + gc] = grid
    return points, None


def to_gray_u8(image: np.ndarray) -> np.ndarray:
    """An (H, W) uint8 image from what :func:`read_image` returns: colour by the ITU-R 601 luma
    weights (as Pillow's "L"; an alpha channel is ignored), 16-bit and float images stretched
    from their lowest to their highest value (12-bit sensors store 0..4095 in 16 bits)."""
    a = np.asarray(image)
    eight_bit = a.dtype == np.uint8
    if a.ndim == 3:
        if a.shape[2] >= 3:
            a = a[..., 0] * 0.299 + a[..., 1] * 0.587 + a[..., 2] * 0.114
        else:
            a = a[..., 0]
    if eight_bit:
        return np.ascontiguousarray(np.clip(np.round(a), 0, 255).astype(np.uint8))
    a = a.astype(np.float64)
    finite = np.isfinite(a)
    if not finite.any():
        return np.zeros(a.shape, np.uint8)
    lo, hi = float(a[finite].min()), float(a[finite].max())
    out = np.round(255 * (np.where(finite, a, lo) - lo) / max(hi - lo, 1e-12))
    return out.astype(np.uint8)


def _read_gray(path: Path, max_pixels: int | None) -> np.ndarray:
    from .imageio import read_image

    return to_gray_u8(read_image(path, max_pixels=max_pixels))


@dataclass
class _Outcome:
    name: str
    size: tuple[int, int] | None = None
    corners: np.ndarray | None = None
    reason: str | None = None


def _detect_one(
    path: Path, pattern_size: tuple[int, int], pattern: str, max_pixels: int | None, overlay_dir: Path | None, board_options: dict | None = None
) -> _Outcome:
    out = _Outcome(path.name)
    try:
        img = _read_gray(path, max_pixels)
    except (CamgeomError, OSError) as e:
        out.reason = f"cannot read the image: {e}"
        return out
    out.size = (img.shape[1], img.shape[0])
    out.corners, out.reason = find_board(img, pattern_size, pattern, **(board_options or {}))
    if overlay_dir is not None:
        from ._files import save_picture

        grid = (pattern_size[0] - 1, pattern_size[1] - 1) if pattern == "charuco" else pattern_size
        save_picture(draw_board(img, grid, out.corners, out.reason), overlay_dir / f"{path.stem}.png")
    return out


def detect_boards(
    paths: Sequence[str | Path],
    pattern_size: tuple[int, int],
    square: float,
    *,
    progress: Callable[[int, int, str, str | None], object] | None = None,
    max_pixels: int | None = None,
    threads: int | None = None,
    overlay_dir: PathLike | None = None,
    pattern: str = "checkerboard",
    marker: float | None = None,
    dictionary: str = DEFAULT_DICTIONARY,
    legacy: bool = False,
    marker_origin: tuple[int, int] | None = None,
) -> BoardViews:
    """Detect a ``pattern`` board of (cols, rows) points (a checkerboard's inner corners, or a
    circle grid's circles; a ChArUco board's squares; see the module) in each image file, several
    images at once (``threads``, default one per CPU; the detector runs without the GIL). ``square``
    is the square size or circle spacing; a ChArUco board's ``marker`` side (in the unit of
    ``square``) and ``dictionary`` are needed too (``legacy``: see :func:`find_board`). A ChArUco view holds the corners seen, their ids
    in ``ids``; so does a checkerboard with OpenCV's marker (``marker_origin``, see the module).

    An unreadable file (or one declaring more than ``max_pixels`` pixels, default
    ``DEFAULT_MAX_IMAGE_PIXELS``), an image of another size than the first view found, or a board
    not found is recorded in ``failures`` with its reason and the others go on. Views keep the
    order of ``paths``. ``progress(done, total, name, reason_or_None)`` is called after each image,
    in that order. With ``overlay_dir``, a picture of each image with its corners drawn (or the
    reason it was not used) is written there as ``<file stem>.png``.
    """
    if threads is not None and (not isinstance(threads, int) or threads < 1):
        raise InvalidArgumentError(f"threads: expected a positive integer, got {threads!r}")
    _check_pattern(pattern)
    board_options: dict = {}
    if pattern == "charuco":
        if marker is None or not (0 < marker < square):
            raise InvalidArgumentError(f"marker: expected the ChArUco markers' side, between 0 and the square size {square}, got {marker}")
        board_options = {"marker_ratio": marker / square, "dictionary": dictionary, "legacy": legacy}
    if marker_origin is not None:
        if pattern != "checkerboard":
            raise InvalidArgumentError(f"marker_origin: only a checkerboard carries OpenCV's marker, not {pattern!r}")
        board_options = {"marker_origin": marker_origin}
    obj = board_points(pattern_size, square, pattern)
    overlays = None if overlay_dir is None else Path(overlay_dir)
    if overlays is not None:
        overlays.mkdir(parents=True, exist_ok=True)
    files = [Path(p) for p in paths]
    workers = min(threads or os.cpu_count() or 1, max(len(files), 1))
    out = BoardViews()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        outcomes = pool.map(lambda p: _detect_one(p, pattern_size, pattern, max_pixels, overlays, board_options), files)
        for i, o in enumerate(outcomes):
            reason = add_view(out, o.name, o.size, o.corners, o.reason, obj)
            if progress is not None:
                progress(i + 1, len(files), o.name, reason)
    return out


def add_view(views: BoardViews, name: str, size: tuple[int, int] | None, corners: np.ndarray | None, reason: str | None, obj: np.ndarray) -> str | None:
    """Add one image's detection to ``views`` (in the order the images are given): its corners
    (pixels; NaN rows, a partial ChArUco view's unseen corners, are left out) with their board
    points from ``obj`` and their ids (rows of ``obj``), or, when the board was not found
    (``reason``) or the image's (width, height) ``size`` differs from the views kept before, its
    reason to ``views.failures``. Returns the reason, None when kept."""
    if reason is None and views.image_size is not None and size != views.image_size:
        assert size is not None
        reason = f"image is {size[0]}x{size[1]}, the other views are {views.image_size[0]}x{views.image_size[1]}"
    if reason is None and corners is not None:
        seen = np.flatnonzero(np.isfinite(corners[:, 0]))
        views.names.append(name)
        views.object_points.append(obj[seen])
        views.image_points.append(corners[seen])
        views.ids.append(seen)
        views.image_size = size
        return None
    views.failures[name] = reason = reason or "board not found"
    return reason


def _row_colours(rows: int) -> list[tuple[int, int, int]]:
    # cv2.drawChessboardCorners' palette, cycled: one colour per row of the board.
    palette = [(255, 0, 0), (255, 128, 0), (200, 200, 0), (0, 255, 0), (0, 200, 200), (0, 0, 255), (255, 0, 255)]
    return [palette[j % len(palette)] for j in range(rows)]


def draw_board(image: np.ndarray, pattern_size: tuple[int, int], corners: np.ndarray | None, reason: str | None = None):
    """A Pillow RGB picture of ``image`` with the board drawn as ``cv2.drawChessboardCorners`` does:
    a ring at each corner and a line through them in order, one colour per row, corner 0 marked
    (corners given as NaN, a ChArUco view's unseen ones, are left out); without corners, the reason
    written at the top."""
    from PIL import Image, ImageDraw

    pic = Image.fromarray(np.ascontiguousarray(image)).convert("RGB")
    d = ImageDraw.Draw(pic)
    if corners is None:
        d.rectangle((0, 0, pic.width, 14), fill=(0, 0, 0))
        d.text((4, 2), f"not found: {reason or 'board not found'}", fill=(255, 80, 80))
        return pic
    cols, rows = pattern_size
    c = np.asarray(corners, dtype=float).reshape(rows, cols, 2)
    steps = np.linalg.norm(np.diff(c, axis=1), axis=2)
    r = max(2.0, 0.15 * float(np.nanmedian(steps))) if np.isfinite(steps).any() else 4.0
    prev = None
    for j, colour in enumerate(_row_colours(rows)):
        for i in range(cols):
            x, y = c[j, i]
            if not np.isfinite(x):
                prev = None
                continue
            if prev is not None:
                d.line((prev[0], prev[1], x, y), fill=colour, width=1)
            d.ellipse((x - r, y - r, x + r, y + r), outline=colour, width=1)
            prev = (x, y)
    first = c.reshape(-1, 2)[np.isfinite(c.reshape(-1, 2)[:, 0])]
    if len(first):
        x, y = first[0]
        d.ellipse((x - 2 * r, y - 2 * r, x + 2 * r, y + 2 * r), outline=(255, 255, 255), width=2)
    return pic


def write_corners_csv(path: PathLike, views: BoardViews) -> None:
    """The corners of every view found, one row per corner, with the columns of ``CSV_COLUMNS``
    (board points in the square's unit; the index is the board point's, a ChArUco corner's id),
    written atomically: the file ``camgeom calibrate --corners`` reads."""
    lines = [",".join(CSV_COLUMNS)]
    for v, (name, obj, img) in enumerate(zip(views.names, views.object_points, views.image_points)):
        if "," in name or '"' in name:
            name = '"' + name.replace('"', '""') + '"'
        index = views.ids[v] if v < len(views.ids) else range(len(img))
        for k, p, q in zip(index, img, obj):
            lines.append(f"{name},{k},{p[0]:.6f},{p[1]:.6f},{q[0]:.9g},{q[1]:.9g},{q[2]:.9g}")
    write_text(path, "\n".join(lines) + "\n")


def print_progress(done: int, total: int, name: str, reason: str | None) -> None:
    """A progress bar on stderr, with one line per image where the board was not found."""
    if reason is not None:
        sys.stderr.write(f"\r{name}: not used: {reason}\n")
    bar = "#" * int(30 * done / max(total, 1))
    sys.stderr.write(f"\rdetecting [{bar:<30}] {done}/{total} {name:<24}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
