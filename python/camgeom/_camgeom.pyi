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

from typing import Callable, Optional, Sequence, final

@final
class PlanarCalibration:
    """Result of calibrate_planar: camera, per-view poses, parameter std and fit quality."""

    @property
    def K(self) -> F64Array: ...
    @property
    def dist(self) -> F64Array: ...
    @property
    def rvecs(self) -> F64Array: ...
    @property
    def tvecs(self) -> F64Array: ...
    @property
    def rotations(self) -> F64Array: ...
    @property
    def std(self) -> dict[str, float]: ...
    @property
    def pose_std(self) -> F64Array: ...
    @property
    def intrinsic_covariance(self) -> F64Array: ...
    @property
    def parameter_names(self) -> list[str]: ...
    @property
    def fixed(self) -> list[str]: ...
    @property
    def rms(self) -> float: ...
    @property
    def per_view_rms(self) -> F64Array: ...
    @property
    def pixel_error_std(self) -> F64Array: ...
    @property
    def sigma(self) -> float: ...
    @property
    def residuals(self) -> list[F64Array]: ...
    @property
    def corner_outliers(self) -> list[BoolArray]: ...
    @property
    def corner_threshold(self) -> float: ...
    @property
    def view_outliers(self) -> BoolArray: ...
    @property
    def iterations(self) -> int: ...
    @property
    def image_size(self) -> tuple[int, int]: ...

def calibrate_planar(
    object_points_per_view: Sequence[ArrayLike],
    image_points_per_view: Sequence[ArrayLike],
    image_size: tuple[int, int],
    *,
    fix_aspect_ratio: bool = False,
    fix_principal_point: bool = False,
    fix_skew: bool = True,
    fix_k3: bool = True,
    fix_tangential: bool = False,
    max_iterations: int = 100,
    corner_outlier_sigmas: float = 5.0,
    view_outlier_ratio: float = 2.0,
    progress: Optional[Callable[[int, float], object]] = None,
) -> PlanarCalibration: ...

def dlt_projection_matrix(world_points: ArrayLike, image_points: ArrayLike) -> F64Array: ...

@final
class DltCalibration:
    """Result of calibrate_dlt: the chapter's ten parameters with their std, and the camera."""

    @property
    def M_dlt(self) -> F64Array: ...
    @property
    def K(self) -> F64Array: ...
    @property
    def dist(self) -> F64Array: ...
    @property
    def R(self) -> F64Array: ...
    @property
    def T(self) -> F64Array: ...
    @property
    def rvec(self) -> F64Array: ...
    @property
    def chapter(self) -> dict[str, float]: ...
    @property
    def chapter_std(self) -> dict[str, float]: ...
    @property
    def std(self) -> dict[str, float]: ...
    @property
    def pose_std(self) -> F64Array: ...
    @property
    def rms(self) -> float: ...
    @property
    def sigma(self) -> float: ...
    @property
    def residuals(self) -> F64Array: ...
    @property
    def iterations(self) -> int: ...

def calibrate_dlt(
    world_points: ArrayLike,
    image_points: ArrayLike,
    *,
    distortion: int = 0,
    max_iterations: int = 100,
) -> DltCalibration: ...

@final
class PnpResult:
    """Result of solve_pnp / solve_pnp_ransac: cam_from_world and the fit."""

    @property
    def rvec(self) -> F64Array: ...
    @property
    def tvec(self) -> F64Array: ...
    @property
    def R(self) -> F64Array: ...
    @property
    def pose_std(self) -> F64Array: ...
    @property
    def rms(self) -> float: ...
    @property
    def residuals(self) -> F64Array: ...
    @property
    def inliers(self) -> BoolArray: ...
    @property
    def trials(self) -> int: ...

def solve_pnp(
    world_points: ArrayLike,
    image_points: ArrayLike,
    K: ArrayLike,
    dist: ArrayLike | None = None,
    *,
    max_iterations: int = 100,
) -> PnpResult: ...
def solve_pnp_ransac(
    world_points: ArrayLike,
    image_points: ArrayLike,
    K: ArrayLike,
    dist: ArrayLike | None = None,
    *,
    threshold: float = 2.0,
    confidence: float = 0.999,
    max_trials: int = 10000,
    seed: int = 0,
    max_iterations: int = 100,
) -> PnpResult: ...
