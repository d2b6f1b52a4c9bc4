"""The ``camgeom`` command. Each area adds its subcommands in a module of this package."""

from __future__ import annotations

import argparse
import sys
from typing import Callable, Sequence

from ..errors import CamgeomError

# Each module here exposes register(subparsers); a subcommand sets func(args) -> int.
_AREAS = ["demo", "camera", "match", "homography", "warp", "mosaic", "undistort", "calibrate", "dlt", "triangulate"]  # type: list[str]


def build_parser() -> argparse.ArgumentParser:
    import importlib

    parser = argparse.ArgumentParser(prog="camgeom", description="Camera geometry toolkit.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for area in _AREAS:
        importlib.import_module(f"{__name__}.{area}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except (CamgeomError, OSError, ValueError) as e:
        print(f"camgeom {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
