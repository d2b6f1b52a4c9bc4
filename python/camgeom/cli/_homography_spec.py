"""Homographies named on the command line: files, inverses, products, alignment entries.

A SPEC is one or more factors joined by ``@`` and multiplied in that order, as matrices are
(``A@B`` maps by B first, then A). A factor is

- ``identity``;
- a plain-text 3x3 matrix file (the Oxford graf ``H1to3p`` files: x_dst ~ H x_src, pixels);
- ``FILE.csv``: correspondences (columns x_src,y_src,x_dst,y_dst) from which H is estimated
  robustly (RANSAC);
- ``ALIGNMENT.json#IMAGE``: image IMAGE's ``ref_from_image`` in an alignment written by
  ``camgeom mosaic --save-alignment`` (IMAGE a file name, its stem, or a 0-based index);

followed by ``^-1`` for its inverse. graf's H1toNp map img1 to imgN; img2 on img3's plane is
``H1to3p@H1to2p^-1``.
"""

from __future__ import annotations

import os
import sys

import numpy as np

from .._files import read_matrix3
from ..errors import InvalidArgumentError

INVERSE = "^-1"


def parse_homography(spec: str, *, threshold: float = 3.0, what: str = "homography") -> np.ndarray:
    """The 3x3 matrix a SPEC names (see the module documentation). ``threshold``: the RANSAC
    inlier threshold (pixels) for correspondence files; ``what`` names the argument in errors."""
    if not spec:
        raise InvalidArgumentError(f"{what}: expected a homography, got an empty string")
    h = np.eye(3)
    for factor in spec.split("@"):
        h = h @ _factor(factor, threshold, what)
    return h


def _factor(text: str, threshold: float, what: str) -> np.ndarray:
    invert = text.endswith(INVERSE)
    name = text[: -len(INVERSE)] if invert else text
    m = _matrix(name, threshold, what)
    if invert:
        if not np.isfinite(np.linalg.cond(m)) or np.linalg.cond(m) > 1e14:
            raise InvalidArgumentError(f"{what}: {name} is singular and has no inverse")
        m = np.linalg.inv(m)
    return m


def _matrix(name: str, threshold: float, what: str) -> np.ndarray:
    if name == "identity":
        return np.eye(3)
    path = name.split("#", 1)[0] if name.split("#", 1)[0].lower().endswith(".json") else name
    if not os.path.isfile(path):
        raise InvalidArgumentError(f"{what}: {name}: neither 'identity' nor a file")
    if "#" in name and name.split("#", 1)[0].lower().endswith(".json"):
        from ..stitch import load_alignment

        path, image = name.split("#", 1)
        return load_alignment(path).homography(image)
    if name.lower().endswith(".csv"):
        from .. import find_homography
        from .homography import read_pairs

        src, dst = read_pairs(name)
        fit = find_homography(src, dst, method="ransac", threshold=threshold, seed=0)
        print(f"{name}: {fit.num_inliers}/{len(src)} inliers, RMS {fit.rms_error:.3f} px", file=sys.stderr)
        return fit.dst_from_src
    h = read_matrix3(name)
    if not np.isfinite(h).all():
        raise InvalidArgumentError(f"{what}: {name}: expected finite entries")
    return h
