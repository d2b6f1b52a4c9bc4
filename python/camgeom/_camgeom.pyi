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

# --- models (chapter models, plane camera, vanishing points, triangulation, DLT, PnP) ---

# --- checkerboard ---

from typing import final

@final
class CheckerboardResult:
    """Outcome of find_checkerboard for one image; bool(result) is result.found."""

    @property
    def found(self) -> bool: ...
    @property
    def corners(self) -> F64Array | None: ...
    @property
    def reason(self) -> str | None: ...
    @property
    def pattern_size(self) -> tuple[int, int]: ...
    @property
    def candidates(self) -> int: ...
    def __bool__(self) -> bool: ...

def find_checkerboard(
    image: ArrayLike,
    pattern_size: tuple[int, int],
    *,
    sigma: float = 1.5,
    min_contrast: float = 5.0,
    refine_half_window: int | None = None,
    max_seeds: int = 60,
) -> CheckerboardResult: ...

# --- calibration ---
