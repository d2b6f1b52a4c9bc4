"""Type stubs of the native module. One section per area, in the order of crates/camgeom-py/src/lib.rs."""

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
F64Array = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

# --- geometry (rotations, poses) ---

# --- camera (intrinsics, distortion, pinhole and chapter cameras, projection matrix) ---

# --- homography ---

# --- warp and mosaic ---

from typing import Literal, Sequence, overload  # noqa: E402  (kept in this section)

_ImageArray = npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32]
_Interpolation = Literal["nearest", "bilinear", "bicubic"]
_BorderMode = Literal["constant", "replicate", "reflect", "reflect101", "transparent"]

@overload
def warp_perspective(
    image: _ImageArray,
    dst_from_src: ArrayLike,
    *,
    size: tuple[int, int] | None = None,
    interpolation: _Interpolation = "bilinear",
    border: _BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    auto_bounds: Literal[False] = False,
    threads: int = 0,
    dst: _ImageArray | None = None,
) -> tuple[_ImageArray, BoolArray]: ...
@overload
def warp_perspective(
    image: _ImageArray,
    dst_from_src: ArrayLike,
    *,
    size: None = None,
    interpolation: _Interpolation = "bilinear",
    border: _BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    auto_bounds: Literal[True],
    threads: int = 0,
    dst: None = None,
) -> tuple[_ImageArray, BoolArray, tuple[int, int]]: ...
@overload
def warp_perspective(
    image: _ImageArray,
    dst_from_src: ArrayLike,
    *,
    size: tuple[int, int] | None = None,
    interpolation: _Interpolation = "bilinear",
    border: _BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    auto_bounds: bool = False,
    threads: int = 0,
    dst: _ImageArray | None = None,
) -> tuple[_ImageArray, BoolArray] | tuple[_ImageArray, BoolArray, tuple[int, int]]: ...
def remap(
    image: _ImageArray,
    map_x: ArrayLike,
    map_y: ArrayLike,
    *,
    interpolation: _Interpolation = "bilinear",
    border: _BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    threads: int = 0,
    dst: _ImageArray | None = None,
) -> tuple[_ImageArray, BoolArray]: ...

# --- models (chapter models, plane camera, vanishing points, triangulation, DLT, PnP) ---

# --- checkerboard ---

# --- calibration ---
