"""The README's main job: the shipped planar scene mapped between its two views, end to end."""

import json

import camgeom
import numpy as np
from camgeom import demo
from camgeom.cli import main as cli_main
from camgeom.imageio import read_image


def test_shipped_scene_is_what_make_scene_makes(tmp_path):
    # The correspondences and the true homography are pure geometry (no font rendering), so a
    # regenerated scene must match the shipped files to the printed precision.
    demo.make_scene(tmp_path)
    shipped = np.loadtxt(demo.SCENE_DIR / "pairs.csv", delimiter=",", skiprows=1)
    again = np.loadtxt(tmp_path / "pairs.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(again, shipped, atol=1e-4)  # written with 4 decimals
    np.testing.assert_allclose(
        np.loadtxt(tmp_path / "H_view2_from_view1.txt"),
        np.loadtxt(demo.SCENE_DIR / "H_view2_from_view1.txt"),
        rtol=1e-12,
    )


def test_true_homography_is_the_plane_induced_one():
    # Chapter Eq. 28 per camera gives view2_from_view1; the cameras' own projections of plane points
    # must agree with it to rounding.
    cams = demo._cameras()
    H = np.loadtxt(demo.SCENE_DIR / "H_view2_from_view1.txt")
    rng = np.random.default_rng(1)
    world = np.column_stack([rng.uniform(-300, 300, 50), rng.uniform(-200, 200, 50), np.zeros(50)])
    p1, _ = cams[0].project(world)
    p2, _ = cams[1].project(world)
    mapped, ok = camgeom.apply_homography(H, p1)
    assert ok.all()
    np.testing.assert_allclose(mapped, p2, atol=1e-9)  # float64 rounding over pixel magnitudes


def test_demo_recovers_the_homography_and_writes_the_mosaic(tmp_path):
    code = cli_main(["demo", "--out", str(tmp_path)])
    assert code == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    meta = json.loads((demo.SCENE_DIR / "scene.json").read_text())
    true_inliers = meta["pairs"] - meta["outliers"]
    # Outliers drawn uniformly may land within the 2 px threshold by chance: allow a few extra.
    assert true_inliers - 5 <= s["inliers"] <= true_inliers + 10
    # 300 inliers with 0.3 px noise: the fitted H transfers pixels within a tenth of a pixel on
    # average of the truth (the least-squares optimum on the true inliers is at ~0.04 px).
    assert s["transfer_error_vs_truth_px"]["mean"] < 0.1
    assert s["transfer_error_vs_truth_px"]["max"] < 0.5
    mos = read_image(tmp_path / "mosaic.png")
    assert mos.ndim == 3 and mos.shape[2] == 4
    view = read_image(demo.SCENE_DIR / "view2.png")
    # The mosaic is larger than either view and its alpha covers more than one view's area.
    assert mos.shape[0] * mos.shape[1] > view.shape[0] * view.shape[1]
    assert (mos[..., 3] > 0).sum() > view.shape[0] * view.shape[1]
    assert (tmp_path / "overview.png").exists() and (tmp_path / "view1_in_view2.png").exists()
