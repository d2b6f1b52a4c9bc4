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

from typing import final

@final
class HomographyFit:
    """The result of find_homography: dst_from_src, the inlier mask and diagnostics."""

    @property
    def dst_from_src(self) -> F64Array: ...
    @property
    def inliers(self) -> BoolArray: ...
    @property
    def num_inliers(self) -> int: ...
    @property
    def rms_error(self) -> float: ...
    @property
    def iterations(self) -> int: ...
    @property
    def local_optimizations(self) -> int: ...
    @property
    def threshold(self) -> float | None: ...
    @property
    def method(self) -> str: ...

def find_homography(
    src: ArrayLike,
    dst: ArrayLike,
    *,
    method: str = "lsq",
    threshold: float | None = None,
    confidence: float | None = None,
    max_iterations: int | None = None,
    seed: int | None = None,
) -> HomographyFit: ...
def homography_from_4_points(src: ArrayLike, dst: ArrayLike) -> F64Array: ...
def apply_homography(dst_from_src: ArrayLike, points: ArrayLike) -> tuple[F64Array, BoolArray]: ...

# --- warp and mosaic ---

# --- models (chapter models, plane camera, vanishing points, triangulation, DLT, PnP) ---

# --- checkerboard ---

# --- calibration ---
