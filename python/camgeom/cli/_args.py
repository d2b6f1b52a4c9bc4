"""Argument types shared by the subcommands."""

from __future__ import annotations

import argparse
from typing import Callable


def pair(what: str = "size") -> Callable[[str], tuple[int, int]]:
    """An argparse type for 'AxB' with positive integers (an image size WxH, a board COLSxROWS)."""

    def parse(text: str) -> tuple[int, int]:
        try:
            a, b = (int(v) for v in text.lower().split("x"))
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} as AxB (e.g. 640x480), got {text!r}") from None
        if a <= 0 or b <= 0:
            raise argparse.ArgumentTypeError(f"expected positive {what}, got {text!r}")
        return a, b

    return parse
