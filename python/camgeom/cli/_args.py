"""Argument types shared by the subcommands."""

from __future__ import annotations

import argparse
import math
from typing import Callable


def pair(what: str = "size", minimum: int = 1) -> Callable[[str], tuple[int, int]]:
    """An argparse type for 'AxB' with integers of at least ``minimum`` (an image size WxH, a board COLSxROWS)."""

    def parse(text: str) -> tuple[int, int]:
        try:
            a, b = (int(v) for v in text.lower().split("x"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} as AxB (e.g. 640x480), got {text!r}") from None
        if a < minimum or b < minimum:
            raise argparse.ArgumentTypeError(
                f"expected {what} of integers >= {minimum}, got {text!r}" if minimum != 1 else f"expected positive {what}, got {text!r}"
            )
        return a, b

    return parse


def integer(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type for an integer in [lo, hi] (a seed, an iteration count, an index)."""

    def parse(text: str) -> int:
        try:
            v = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer from {lo} to {hi}, got {text}")
        return v

    return parse


def real(lo: float = -math.inf, hi: float = math.inf, *, open_lo: bool = False, open_hi: bool = False) -> Callable[[str], float]:
    """An argparse type for a finite number in [lo, hi] (bounds open where asked)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        below = v <= lo if open_lo else v < lo
        above = v >= hi if open_hi else v > hi
        if not math.isfinite(v) or below or above:
            left = "(" if open_lo else "["
            right = ")" if open_hi else "]"
            raise argparse.ArgumentTypeError(f"expected a finite number in {left}{lo:g}, {hi:g}{right}, got {text}")
        return v

    return parse


#: Seeds are 64-bit unsigned integers in the core.
SEED = integer(0, 2**64 - 1)
#: Iteration limits: at least one; a billion is beyond any useful run.
ITERATIONS = integer(1, 10**9)
#: Worker threads: 0 = all cores.
THREADS = integer(0, 1024)
#: A positive finite number (a threshold, a square size, a focal length).
POSITIVE = real(0.0, open_lo=True)


def add_max_image_pixels(p: argparse.ArgumentParser) -> None:
    """The option that raises the decompression-bomb limit of every image the command reads."""
    from .._camgeom import DEFAULT_MAX_IMAGE_PIXELS

    p.add_argument(
        "--max-image-pixels",
        type=integer(1, 2**62),
        default=DEFAULT_MAX_IMAGE_PIXELS,
        metavar="N",
        help=f"refuse images of more pixels than this (default {DEFAULT_MAX_IMAGE_PIXELS}); protects against decompression bombs",
    )
