"""Triangulation on real data: Bouguet's calibration example. Every published pose is
cam_from_board for the same board, so corners with the same board coordinates in two views are one
board point, known in mm. The toolbox chose each view's board axes from the user's clicks (view 5's
grid is 13 x 12 where view 1's is 12 x 13), so corners are matched by their board coordinates, not
by index: a grid point (X, Y, 0) of the board frame projects by each view's own pose, which is
all that triangulation with a static board and moving cameras needs."""

from __future__ import annotations

import camgeom
import cv2
import numpy as np
import pytest
from test_plane_bouguet import P_of, corners, published, undistort_pixels


@pytest.mark.parametrize("views", [(1, 2), (1, 5), (2, 5)])
def test_board_corners_from_two_views(views):
    K, kc, poses = published()
    cams = [P_of(K, poses[v]) for v in views]
    seen = []
    for v in views:
        px, board = corners(v)
        seen.append({(b[0], b[1]): p for p, b in zip(px, board)})
    common = sorted(set(seen[0]) & set(seen[1]))
    assert len(common) >= 140  # the 12 x 12 grid shared by 12 x 13 and 13 x 12 layouts
    board = np.array([[x, y, 0.0] for x, y in common])
    pixels = [undistort_pixels(np.array([s[c] for c in common]), K, kc) for s in seen]
    t = camgeom.triangulate_points(cams, pixels)
    assert t.valid.all()
    err = np.linalg.norm(t.points_world - board, axis=1)
    # ~0.12 px corner noise per view at ~500-850 mm (~0.15 mm laterally), amplified in depth by
    # a small angle between the views (17 degrees for views 1-2); measured 0.20-0.38 mm RMS.
    assert np.sqrt((err**2).mean()) < 1.0
    # The pixel noise left after fitting 3 coordinates to 4 measurements, below the published
    # 0.117 / 0.115 px per axis of the calibration (measured 0.05-0.06 px).
    assert t.reprojection_error.mean() < 0.15
    # No worse than OpenCV's linear triangulation followed by the same refinement (1e-9
    # relative: both end at the same reprojection-error minimum).
    h = cv2.triangulatePoints(cams[0], cams[1], pixels[0].T.copy(), pixels[1].T.copy())
    cv = camgeom.refine_points(cams, pixels, (h[:3] / h[3]).T)
    assert t.reprojection_error.mean() <= cv.reprojection_error.mean() * (1 + 1e-9)
    err_cv = np.linalg.norm(cv.points_world - board, axis=1)
    assert err.mean() <= err_cv.mean() * (1 + 1e-6)
