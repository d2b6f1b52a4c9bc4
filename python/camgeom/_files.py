"""Text files in and out, with the guarantees the rest of camgeom relies on.

- Reading: a size cap before anything is read (a camera file that links to /dev/zero is refused,
  not read until memory runs out), UTF-8 decoding with the file named in the error, and
  ``FileAccessError`` (an ``OSError``) for a file that cannot be opened, or
  ``InvalidArgumentError`` for one whose content is not what was expected.
- Numeric tables: parsed here, not by numpy, so that an error names the file, the line and what
  was expected, in camgeom's words.
- Writing: atomic. The text goes to a temporary file in the same folder, which is flushed, synced
  and renamed over the target: a failure (full disk, interrupted run) leaves the previous file.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path
from typing import Iterator, Sequence, Union

import numpy as np

from .errors import FileAccessError, InvalidArgumentError

PathLike = Union[str, "os.PathLike[str]"]

#: Text files camgeom reads (camera files, homographies, point lists) are refused above this size.
MAX_TEXT_BYTES = 256 * 1024 * 1024


def _access_error(path: PathLike, e: OSError) -> FileAccessError:
    reason = e.strerror or str(e)
    return FileAccessError(f"{os.fspath(path)}: {reason}")


def read_text(path: PathLike, *, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """The file's text (UTF-8), refusing files larger than ``max_bytes`` before reading them."""
    p = Path(path)
    try:
        if p.is_dir():
            raise FileAccessError(f"{p}: is a directory, expected a file")
        with open(p, "rb") as f:
            data = f.read(max_bytes + 1)
    except FileAccessError:
        raise
    except OSError as e:
        raise _access_error(p, e) from None
    if len(data) > max_bytes:
        raise InvalidArgumentError(f"{p}: larger than {max_bytes} bytes, not a text file camgeom reads")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise InvalidArgumentError(f"{p}: not UTF-8 text (byte {e.start}): is it a binary file?") from None


def _rows(text: str, delimiter: str | None) -> Iterator[tuple[int, list[str]]]:
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        yield n, (s.split(delimiter) if delimiter else s.split())


def read_table(
    path: PathLike,
    columns: int | None = None,
    *,
    delimiter: str | None = None,
    header: Sequence[str] | None = None,
    what: str = "numbers",
    max_bytes: int = MAX_TEXT_BYTES,
) -> np.ndarray:
    """A table of finite float64 numbers, one row per non-blank, non-comment line.

    ``delimiter`` None splits on whitespace (and commas, if the line has any). ``columns`` fixes
    the row length; otherwise the first row sets it. With ``header``, the first row must name
    exactly those columns (case-insensitive) and is skipped; a first row that is all numbers is
    data. ``what`` describes a row in error messages ("x_src,y_src,x_dst,y_dst pairs").
    """
    p = Path(path)
    text = read_text(p, max_bytes=max_bytes)
    rows: list[list[float]] = []
    width = columns
    first = True
    for n, cells in _rows(text, delimiter):
        if delimiter is None and any("," in c for c in cells):
            cells = [c for part in cells for c in part.split(",") if c]
        cells = [c.strip() for c in cells]
        if first and header is not None:
            first = False
            if [c.lower() for c in cells] == [h.lower() for h in header]:
                continue
            if not _all_numbers(cells):
                raise InvalidArgumentError(f"{p}, line {n}: expected the header {','.join(header)}, got {','.join(cells)!r}")
        first = False
        if width is None:
            width = len(cells)
        if len(cells) != width:
            raise InvalidArgumentError(f"{p}, line {n}: expected {width} values on the line ({what}), got {len(cells)}")
        vals = []
        for c in cells:
            try:
                v = float(c)
            except ValueError:
                raise InvalidArgumentError(f"{p}, line {n}: expected a number, got {c!r}") from None
            if not math.isfinite(v):
                raise InvalidArgumentError(f"{p}, line {n}: expected a finite number, got {c!r}")
            vals.append(v)
        rows.append(vals)
    if not rows:
        raise InvalidArgumentError(f"{p}: no data (expected lines of {what})")
    return np.array(rows, dtype=np.float64)


def _all_numbers(cells: Sequence[str]) -> bool:
    try:
        for c in cells:
            float(c)
    except ValueError:
        return False
    return True


def read_matrix3(path: PathLike, what: str = "homography") -> np.ndarray:
    """A 3x3 matrix written as three rows of three numbers (numpy.savetxt's layout); ``what``
    names it in errors."""
    m = read_table(path, 3, what=f"a 3x3 {what} matrix: 3 lines of 3 numbers")
    if m.shape != (3, 3):
        raise InvalidArgumentError(f"{os.fspath(path)}: expected a 3x3 {what} matrix (3 lines of 3 numbers), got {m.shape[0]} lines")
    return m


def write_text(path: PathLike, text: str) -> None:
    """Write ``text`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    write_bytes(path, text.encode("utf-8"))


def write_bytes(path: PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temporary file in the same folder, then rename)."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        if p.is_dir():
            raise FileAccessError(f"{p}: is a directory, expected a file name")
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=folder)
    except FileAccessError:
        raise
    except OSError as e:
        raise _access_error(p, e) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, p)
    except OSError as e:
        _remove_quietly(tmp)
        raise _access_error(p, e) from None
    except BaseException:
        _remove_quietly(tmp)
        raise


def _remove_quietly(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass


def format_matrix(m: np.ndarray) -> str:
    """Rows of numbers at full float64 precision (round-trips exactly), as numpy.savetxt writes."""
    return "".join(" ".join(f"{v:.17g}" for v in row) + "\n" for row in np.atleast_2d(m))


def check_output_folder(path: PathLike) -> None:
    """Refuse, before any work, an output whose folder does not exist or which is a folder."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise FileAccessError(f"{p}: the folder {folder} does not exist")
    if p.is_dir():
        raise FileAccessError(f"{p}: is a directory, expected a file name")


def read_csv_columns(path: PathLike, names: Sequence[str], *, what: str | None = None) -> np.ndarray:
    """The columns ``names`` (in that order) of a CSV whose first line is a header naming them
    (in any order; other columns are ignored), as finite float64 numbers, one row per line."""
    import csv
    import io

    p = Path(path)
    text = read_text(p)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InvalidArgumentError(f"{p}: empty file, expected a header with columns {','.join(names)}") from None
    except csv.Error as e:
        raise InvalidArgumentError(f"{p}, line 1: {e}") from None
    missing = [c for c in names if c not in header]
    if missing:
        raise InvalidArgumentError(f"{p}, line 1: expected a header with columns {', '.join(names)}; missing {', '.join(missing)}")
    cols = [header.index(c) for c in names]
    rows: list[list[float]] = []
    try:
        for cells in reader:
            n = reader.line_num
            if not cells or all(not c.strip() for c in cells):
                continue
            if len(cells) != len(header):
                raise InvalidArgumentError(f"{p}, line {n}: expected {len(header)} comma-separated values (as the header), got {len(cells)}")
            row = []
            for c in cols:
                cell = cells[c].strip()
                try:
                    v = float(cell)
                except ValueError:
                    raise InvalidArgumentError(f"{p}, line {n}: expected a number in column {header[c]}, got {cell!r}") from None
                if not math.isfinite(v):
                    raise InvalidArgumentError(f"{p}, line {n}: expected a finite number in column {header[c]}, got {cell!r}")
                row.append(v)
            rows.append(row)
    except csv.Error as e:
        raise InvalidArgumentError(f"{p}, line {reader.line_num}: {e}") from None
    if not rows:
        raise InvalidArgumentError(f"{p}: no data after the header (expected rows of {what or ','.join(names)})")
    return np.array(rows, dtype=np.float64)


def save_picture(img, path: PathLike) -> None:
    """Save a Pillow image atomically (encoded in memory, then written as :func:`write_bytes`);
    the format follows the extension."""
    import io

    buf = io.BytesIO()
    fmt = {".jpg": "JPEG", ".jpeg": "JPEG", ".png": "PNG", ".gif": "GIF", ".tif": "TIFF", ".tiff": "TIFF"}.get(Path(path).suffix.lower())
    if fmt is None:
        raise InvalidArgumentError(f"{os.fspath(path)}: expected a picture file name ending in .png, .jpg, .gif or .tif")
    img.save(buf, format=fmt)
    write_bytes(path, buf.getvalue())
