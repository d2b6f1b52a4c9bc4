"""camgeom: camera geometry with a Rust core.

Conventions: transforms are named ``b_from_a`` (``cam_from_world`` maps world points into the
camera frame, P_cam = R P_world + T); camera frame X right, Y down, Z forward; pixel (0, 0) is the
centre of the top-left pixel; points are float64 arrays of shape (N, 2) or (N, 3).
"""

from . import _camgeom
from ._camgeom import *  # noqa: F401,F403  (the native API, listed in _camgeom.pyi)
from .errors import *  # noqa: F401,F403

__version__ = _camgeom.__version__
