"""Checkerboard detection on rendered boards with known corners, against cv2.findChessboardCornersSB.

The scenes (tests/board_scenes.py) are rendered by camgeom's renderer through pinhole, barrel and
fisheye lenses, tilted up to 60 degrees, then blurred, unevenly lit and noisy. camgeom must find
the board at least as often as OpenCV's sector-based detector, with a median corner error no
larger, and never return a wrong grid.
"""

from __future__ import annotations

import numpy as np
import pytest
from board_scenes import PATTERN, corner_errors, scene
from camgeom import find_checkerboard

cv2 = pytest.importorskip("cv2")

SEEDS = range(36)  # 12 scenes per lens


@pytest.fixture(scope="module")
def outcomes():
    rows = []
    for seed in SEEDS:
        s = scene(seed)
        r = find_checkerboard(s.image, PATTERN)
        ours = corner_errors(r.corners, s.corners) if r.found else None
        ok, theirs = cv2.findChessboardCornersSB(s.image, PATTERN)
        sb = corner_errors(theirs, s.corners) if ok else None
        rows.append((seed, s, r.found, ours, ok, sb))
    return rows


def test_never_a_wrong_grid(outcomes):
    wrong = [seed for seed, _, found, ours, *_ in outcomes if found and ours is None]
    assert not wrong, wrong


def test_found_at_least_as_often_as_findChessboardCornersSB(outcomes):
    ours = sum(o[3] is not None for o in outcomes)
    theirs = sum(o[5] is not None for o in outcomes)
    missed = [(o[0], o[1].lens, round(o[1].blur, 1), round(o[1].noise, 1)) for o in outcomes if o[3] is None]
    print(f"found: camgeom {ours}/{len(outcomes)}, findChessboardCornersSB {theirs}/{len(outcomes)}; camgeom missed {missed}")
    assert ours >= theirs, missed


def test_median_corner_error_no_larger_than_findChessboardCornersSB(outcomes):
    ours = np.concatenate([o[3] for o in outcomes if o[3] is not None])
    theirs = np.concatenate([o[5] for o in outcomes if o[5] is not None])
    both = [o for o in outcomes if o[3] is not None and o[5] is not None]
    ours_both = np.concatenate([o[3] for o in both])
    theirs_both = np.concatenate([o[5] for o in both])
    print(
        f"median corner error: camgeom {np.median(ours):.3f} px, SB {np.median(theirs):.3f} px; "
        f"on the {len(both)} scenes both found: {np.median(ours_both):.3f} vs {np.median(theirs_both):.3f} px"
    )
    assert np.median(ours) <= np.median(theirs)
    assert np.median(ours_both) <= np.median(theirs_both)


def test_no_grid_for_another_size_on_any_scene(outcomes):
    # The same scenes asked for boards a row or a column smaller or larger (either way round, as
    # a request may be): never a grid, and the board's true size named in nearly every refusal
    # (all 180 today; a board seen steeply and blurred may not be vouched for whole).
    named = total = 0
    for seed, s, *_ in outcomes:
        for size in [(8, 6), (9, 5), (10, 6), (9, 7), (5, 8)]:
            r = find_checkerboard(s.image, size)
            assert not r.found, (seed, size)
            total += 1
            named += "found 9 x 6" in r.reason or "found 6 x 9" in r.reason
    print(f"true size named in {named} of {total} refusals")
    assert named >= 0.9 * total, (named, total)
