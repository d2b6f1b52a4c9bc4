"""Pixel conventions: where each tool puts the centre of the top-left pixel.

camgeom, OpenCV, Bouguet's toolbox and mrcal put it at (0, 0); COLMAP at (0.5, 0.5) (pixel
corners on the integers); MATLAB at (1, 1) (one-based). A pixel p in convention ``src`` is
p + (o_dst - o_src) in convention ``dst``, and a camera's principal point moves by the same
amount; every other parameter (focal lengths, lens coefficients, pose) is the same in all of them.
"""

from __future__ import annotations

from typing import Union

import numpy as np
from numpy.typing import ArrayLike

from ._camgeom import Camera, ChapterCamera, Intrinsics, PinholeCamera
from .errors import InvalidArgumentError

#: The pixel coordinates of the centre of the top-left pixel, by convention name.
PIXEL_CONVENTIONS = {"camgeom": 0.0, "opencv": 0.0, "mrcal": 0.0, "bouguet": 0.0, "colmap": 0.5, "matlab": 1.0}

AnyCamera = Union[Camera, PinholeCamera, ChapterCamera]


def pixel_offset(src: str, dst: str) -> float:
    """What to add to a pixel coordinate in convention ``src`` to get it in convention ``dst``."""
    for arg, name in (("src", src), ("dst", dst)):
        if name not in PIXEL_CONVENTIONS:
            raise InvalidArgumentError(f"{arg}: expected a pixel convention among {sorted(PIXEL_CONVENTIONS)}, got {name!r}")
    return PIXEL_CONVENTIONS[dst] - PIXEL_CONVENTIONS[src]


def convert_pixels(pixels: ArrayLike, src: str, dst: str) -> np.ndarray:
    """Pixels (N, 2) given in convention ``src`` (e.g. "colmap"), in convention ``dst`` (e.g.
    "camgeom"): a new float64 array; the input is not modified, NaN stays NaN."""
    d = pixel_offset(src, dst)
    try:
        p = np.array(pixels, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidArgumentError("pixels: expected an (N, 2) array of numbers") from None
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidArgumentError(f"pixels: expected an (N, 2) array, got shape {p.shape}")
    p += d
    return p


def convert_camera(camera: AnyCamera, src: str, dst: str) -> AnyCamera:
    """The camera whose pixels are ``camera``'s pixels taken from convention ``src`` to ``dst``:
    the principal point moves by :func:`pixel_offset`, nothing else changes. A Camera of the
    EQUIRECTANGULAR model (whose pixel map its image size fixes) comes back as its LONLAT twin
    when the offset is not zero."""
    d = pixel_offset(src, dst)
    if isinstance(camera, Camera):
        return camera if d == 0 else camera.with_pixel_offset(d, d)
    if isinstance(camera, (PinholeCamera, ChapterCamera)):
        k = camera.intrinsics
        shifted = Intrinsics(k.fx, k.fy, k.cx + d, k.cy + d, skew=k.skew)
        if isinstance(camera, PinholeCamera):
            return PinholeCamera(shifted, distortion=camera.distortion, R=camera.R, T=camera.T)
        return ChapterCamera(shifted, R=camera.R, T=camera.T, radial=camera.radial, pixel_size_mm=camera.pixel_size_mm)
    raise InvalidArgumentError(f"camera: expected a Camera, PinholeCamera or ChapterCamera, got {type(camera).__name__}")
