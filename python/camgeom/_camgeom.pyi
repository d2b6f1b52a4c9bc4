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

# --- calibration ---
