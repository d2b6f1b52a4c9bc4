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

ImageArray = npt.NDArray[np.uint8] | npt.NDArray[np.uint16] | npt.NDArray[np.float32]
Interpolation = Literal["nearest", "bilinear", "bicubic"]
BorderMode = Literal["constant", "replicate", "reflect", "reflect101", "transparent"]

@overload
def warp_perspective(
    image: ImageArray,
    dst_from_src: ArrayLike,
    *,
    size: tuple[int, int] | None = None,
    interpolation: Interpolation = "bilinear",
    border: BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    auto_bounds: Literal[False] = False,
    threads: int = 0,
    dst: ImageArray | None = None,
) -> tuple[ImageArray, BoolArray]: ...
@overload
def warp_perspective(
    image: ImageArray,
    dst_from_src: ArrayLike,
    *,
    size: None = None,
    interpolation: Interpolation = "bilinear",
    border: BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    auto_bounds: Literal[True],
    threads: int = 0,
    dst: None = None,
) -> tuple[ImageArray, BoolArray, tuple[int, int]]: ...
def remap(
    image: ImageArray,
    map_x: ArrayLike,
    map_y: ArrayLike,
    *,
    interpolation: Interpolation = "bilinear",
    border: BorderMode = "constant",
    border_value: float | Sequence[float] = ...,
    threads: int = 0,
    dst: ImageArray | None = None,
) -> tuple[ImageArray, BoolArray]: ...

# -- mosaic --

from typing import Callable, final  # noqa: E402  (kept in this section)

@final
class MosaicResult:
    @property
    def image(self) -> ImageArray: ...
    @property
    def offset(self) -> tuple[int, int]: ...
    @property
    def gains(self) -> F64Array: ...
    @property
    def canvas_from_image(self) -> F64Array: ...

def mosaic(
    images: Sequence[ImageArray],
    homographies: Sequence[ArrayLike] | ArrayLike,
    *,
    blend: Literal["first", "last", "average", "feather", "multiband"] = "feather",
    levels: int = 5,
    gain_compensation: bool | Literal["image", "channel"] = False,
    gain_sigma_n: float = ...,
    gain_sigma_g: float = 0.1,
    interpolation: Interpolation = "bilinear",
    reference: int | None = None,
    use_alpha: bool = True,
    progress: Callable[[int, int], object] | None = None,
) -> MosaicResult: ...
def feather_weights(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float32]: ...

# --- models (chapter models, plane camera, vanishing points, triangulation, DLT, PnP) ---

# --- checkerboard ---

# --- calibration ---
