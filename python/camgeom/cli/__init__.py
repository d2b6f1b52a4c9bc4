"""The ``camgeom`` command. Each area adds its subcommands in a module of this package."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from ..errors import CamgeomError

# Each module here exposes register(subparsers); a subcommand sets func(args) -> int.
_AREAS = ["demo", "camera", "match", "homography", "warp", "mosaic", "undistort", "calibrate", "dlt", "triangulate", "render", "batch"]  # type: list[str]


def _version() -> str:
    from .._camgeom import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = argparse.ArgumentParser(prog="camgeom", description="Camera geometry toolkit.")
    parser.add_argument("--version", action="version", version=f"camgeom {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for area in _AREAS:
        importlib.import_module(f"{__name__}.{area}").register(sub)
    return parser


def _one_line(e: BaseException) -> str:
    """An exception as the one line a CLI user reads."""
    if isinstance(e, MemoryError):
        return "out of memory (an input or a size is larger than this machine can hold)"
    if isinstance(e, RecursionError):
        return "an input file is nested too deeply to be read"
    if isinstance(e, OSError) and not isinstance(e, CamgeomError) and e.filename is not None:
        return f"{e.filename}: {e.strerror or e}"
    text = " ".join(str(e).split()) or type(e).__name__
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line. Every failure is one line on stderr and exit code 2 (argparse's own
    code for bad usage); no traceback reaches the user, unless CAMGEOM_DEBUG is set."""
    import os
    import warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        with warnings.catch_warnings():
            # A library's warning (numpy's, Pillow's) would print its source path: make it an
            # error of this command instead, reported on one line below.
            warnings.simplefilter("error")
            return func(args)
    except KeyboardInterrupt:
        print(f"camgeom {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001  (the CLI's one boundary: every error becomes one line)
        if os.environ.get("CAMGEOM_DEBUG"):
            raise
        expected = isinstance(e, (CamgeomError, OSError, ValueError, MemoryError, RecursionError))
        line = _one_line(e)
        if not expected:
            line = f"{line} ({type(e).__name__}; an internal error: CAMGEOM_DEBUG=1 shows where)"
        print(f"camgeom {args.command}: error: {line}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
