"""Every camera model of the one list against independent implementations: COLMAP's own code
(pycolmap) for its models, OpenCV's projectPoints and fisheye.projectPoints for OpenCV's; and
the round trip pixel -> ray -> pixel over each model's valid field of view."""

from __future__ import annotations

import camgeom as cg
import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

# coefficients of a real-looking lens of each model (COLMAP's order)
COEFFS = {
    "SIMPLE_PINHOLE": [],
    "PINHOLE": [],
    "SIMPLE_RADIAL": [-0.12],
    "RADIAL": [-0.25, 0.1],
    "OPENCV": [-0.254, 0.121, -0.00021, 0.00002],
    "OPENCV_FISHEYE": [-0.013, -0.0034, 0.0021, -0.0005],
    "FULL_OPENCV": [-0.28, 0.09, 0.001, -0.0007, -0.02, 0.1, 0.02, -0.01],
    "FOV": [0.9],
    "SIMPLE_RADIAL_FISHEYE": [0.02],
    "RADIAL_FISHEYE": [0.02, -0.003],
    "THIN_PRISM_FISHEYE": [0.05, -0.01, 0.001, -0.002, 0.001, 0.0, 0.0007, -0.0004],
    "RAD_TAN_THIN_PRISM_FISHEYE": [0.03, -0.01, 0.002, 0.0, 0.0, 0.0, 0.001, -0.0008, 0.0005, 0.0001, -0.0004, 0.0002],
    "SIMPLE_DIVISION": [-0.3],
    "DIVISION": [-0.3],
    "SIMPLE_FISHEYE": [],
    "FISHEYE": [],
    "EUCM": [0.6, 1.1],
    "EQUIRECTANGULAR": [],
    "OPENCV5": [-0.254, 0.121, -0.00021, 0.00002, -0.01],
    "OPENCV12": [-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002],
    "OPENCV14": [-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002, 0.02, -0.015],
    "UCM": [0.6],
    "DOUBLE_SPHERE": [-0.2, 0.59],
    "CHAPTER_RADIAL": [0.2, 0.02],
    "LONLAT": [],
    "CYLINDRICAL": [],
    "LATLON": [],
    "STEREOGRAPHIC": [],
}


def params(model: str, colmap: bool = False) -> list[float]:
    """camgeom's parameters (principal point in camgeom's convention, or COLMAP's with colmap=True)."""
    names = cg.Camera.param_names(model)
    c = 0.5 if colmap else 0.0
    if names[0] == "w":
        return [2000.0, 1000.0]
    if names[0] == "f":
        return [400.0, 319.5 + c, 239.5 + c, *COEFFS[model]]
    return [400.0, 390.0, 319.5 + c, 239.5 + c, *COEFFS[model]]


def directions(top: float, n: int, rng) -> np.ndarray:
    """n camera-frame points at angles up to `top` from the axis, at random distances."""
    t = rng.uniform(0, top, n)
    ph = rng.uniform(-np.pi, np.pi, n)
    d = np.stack([np.sin(t) * np.cos(ph), np.sin(t) * np.sin(ph), np.cos(t)], 1)
    return d * rng.uniform(0.5, 3.0, (n, 1))


def test_the_list_holds_every_model_of_the_issue():
    models = cg.Camera.models()
    assert len(models) == len(set(models)) == len(COEFFS)
    assert set(models) == set(COEFFS)


pycolmap = pytest.importorskip("pycolmap")
COLMAP_MODELS = [m for m in pycolmap.CameraModelId.__members__ if m != "INVALID"]


def test_every_colmap_model_is_in_the_list():
    assert set(COLMAP_MODELS) <= set(cg.Camera.models())
    for m in COLMAP_MODELS:
        col = pycolmap.Camera(model=m, width=640, height=480, params=params(m, colmap=True))
        assert [s.strip() for s in col.params_info.split(",")] == cg.Camera.param_names(m)
        assert cg.Camera(m, params(m)).model_id == int(pycolmap.CameraModelId.__members__[m].value)


@pytest.mark.parametrize("model", COLMAP_MODELS)
def test_projection_matches_colmap(model, rng):
    cam = cg.Camera(model, params(model))
    col = pycolmap.Camera(model=model, width=640, height=480, params=params(model, colmap=True))
    pts = directions(min(cam.max_angle, np.radians(179.0)), 20000, rng)
    ours, ok = cam.pixel_from_cam(pts)
    theirs = col.img_from_cam(pts)
    theirs_ok = np.all(np.isfinite(theirs), axis=1)
    # where COLMAP projects, camgeom does (camgeom goes further: fisheye and unified models beyond
    # 90 degrees, where COLMAP stops at the image plane)
    assert not np.any(theirs_ok & ~ok)
    # COLMAP's pixel centre is (0.5, 0.5); compare over the field both project, in front of the
    # camera (behind a k < 0 division lens COLMAP's Z + sqrt(...) cancels), pixels within 1e4 px
    # (a perspective lens near 90 degrees sends pixels to 1e9, where 1e-9 px is below rounding)
    both = ok & theirs_ok & (pts[:, 2] > 0) & (np.abs(ours).max(axis=1) < 1e4)
    assert both.sum() > 5000
    err = np.abs(ours + 0.5 - theirs).max(axis=1)
    if model == "FOV":
        # COLMAP evaluates FOV by a truncated series where r^2 < 1e-4 (a few 1e-9 px off the exact
        # value here); camgeom's exact factor is checked there against numpy's evaluation
        r = np.hypot(pts[:, 0], pts[:, 1]) / pts[:, 2]
        series = both & (r * r < 1e-4)
        both &= ~series
        w = COEFFS["FOV"][0]
        g = np.arctan(2 * r[series] * np.tan(w / 2)) / (w * r[series])
        exact = np.stack([400.0 * g * pts[series, 0] / pts[series, 2] + 319.5, 390.0 * g * pts[series, 1] / pts[series, 2] + 239.5], 1)
        assert np.abs(ours[series] - exact).max() < 1e-10
    # the issue's bound: 1e-9 px; measured 2e-12 at most (float64 rounding of the same formulas)
    assert err[both].max() < 1e-9


def test_colmap_projects_past_the_fold_and_camgeom_does_not():
    # k1 = -0.3: r (1 - 0.3 r^2) folds at r = 1.054; (2, 0, 1) lands on a wrong pixel in COLMAP
    cam = cg.Camera("SIMPLE_RADIAL", [500.0, 319.5, 239.5, -0.3])
    col = pycolmap.Camera(model="SIMPLE_RADIAL", width=640, height=480, params=[500.0, 320.0, 240.0, -0.3])
    px, ok = cam.pixel_from_cam([[2.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
    assert list(ok) == [False, True] and np.isnan(px[0]).all()
    assert np.isfinite(col.img_from_cam(np.array([[2.0, 0.0, 1.0]]))).all()


@pytest.mark.parametrize("model", sorted(COEFFS))
def test_unprojection_then_projection_round_trips(model, rng):
    cam = cg.Camera(model, params(model))
    top = min(cam.max_angle * 0.999, np.radians(179.5))
    px, ok = cam.pixel_from_cam(directions(top, 5000, rng))
    assert ok.all()
    grid = np.stack(np.meshgrid(np.linspace(-0.5, 639.5, 65), np.linspace(-0.5, 479.5, 49)), -1).reshape(-1, 2)
    pixels = np.concatenate([px, grid])
    rays, rok = cam.ray_from_pixel(pixels)
    assert rok[: len(px)].all()
    back, bok = cam.pixel_from_cam(rays[rok])
    assert bok.all()
    np.testing.assert_allclose(np.linalg.norm(rays[rok], axis=1), 1.0, atol=1e-15)
    err = np.abs(back - pixels[rok]).max(axis=1)
    # the issue's bound, 1e-10 px (COLMAP's own inverse is ~1e-8 px); far beyond any image (a
    # perspective lens near 90 degrees, pixels up to 1e15) a unit ray's rounding moves the pixel by
    # ~eps |px| (1 + |px| / f), a few units in the last place of the coordinate
    mag = np.abs(pixels[rok]).max(axis=1)
    tol = np.maximum(1e-10, 8 * np.finfo(float).eps * mag * (1 + mag / 390.0))
    assert np.all(err <= tol), err.max()


@pytest.mark.parametrize("model", COLMAP_MODELS)
def test_rays_match_colmap(model, rng):
    cam = cg.Camera(model, params(model))
    col = pycolmap.Camera(model=model, width=640, height=480, params=params(model, colmap=True))
    pts = directions(min(cam.max_angle * 0.9, np.radians(85.0)), 2000, rng)
    px, _ = cam.pixel_from_cam(pts)
    ours, ok = cam.ray_from_pixel(px)
    theirs = col.cam_from_img(px + 0.5)
    theirs = np.column_stack([theirs, np.ones(len(theirs))])
    theirs /= np.linalg.norm(theirs, axis=1, keepdims=True)
    # COLMAP's iterative inverse stops at a step of 1e-5 of a normalised unit: ~1e-8 rad
    assert ok.all() and np.abs(ours - theirs).max() < 1e-6


def test_opencv_projectpoints_8_12_14_coefficients(rng):
    K = np.array([[400.0, 0, 319.5], [0, 390.0, 239.5], [0, 0, 1]])
    pts = np.column_stack([rng.uniform(-0.6, 0.6, 3000), rng.uniform(-0.45, 0.45, 3000), np.ones(3000)]) * rng.uniform(1, 4, (3000, 1))
    for model in ("OPENCV", "OPENCV5", "FULL_OPENCV", "OPENCV12", "OPENCV14"):
        cam = cg.Camera(model, params(model))
        ours, ok = cam.pixel_from_cam(pts)
        theirs, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, np.array(COEFFS[model]))
        # float64 rounding of the same formulas (measured 2.3e-13 px)
        assert ok.all() and np.abs(ours - theirs.reshape(-1, 2)).max() < 1e-9, model


def test_opencv_fisheye_projectpoints_up_to_110_degrees(rng):
    D = np.array(COEFFS["OPENCV_FISHEYE"])
    K = np.array([[400.0, 0, 319.5], [0, 390.0, 239.5], [0, 0, 1]])
    cam = cg.Camera("OPENCV_FISHEYE", params("OPENCV_FISHEYE"))
    p = directions(np.radians(110.0), 20000, rng)
    ours, ok = cam.pixel_from_cam(p)
    theirs, _ = cv2.fisheye.projectPoints(p.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    theirs = theirs.reshape(-1, 2)
    assert ok.all()
    front = p[:, 2] > 0
    # in front of the image plane: the same formula (measured 2.3e-13 px)
    assert np.abs(ours[front] - theirs[front]).max() < 1e-9
    # beyond 90 degrees OpenCV goes through X/Z and lands where the point reflected through the
    # centre does; camgeom projects the ray itself (theta = atan2(r, Z) up to 180 degrees)
    mirrored, _ = cam.pixel_from_cam(-p[~front])
    assert (~front).sum() > 1000 and np.abs(mirrored - theirs[~front]).max() < 1e-9
    t = np.arctan2(np.hypot(p[~front, 0], p[~front, 1]), p[~front, 2])
    k1, k2, k3, k4 = D
    td = t * (1 + k1 * t**2 + k2 * t**4 + k3 * t**6 + k4 * t**8)
    r = np.hypot(p[~front, 0], p[~front, 1])
    want = np.column_stack([400.0 * td * p[~front, 0] / r + 319.5, 390.0 * td * p[~front, 1] / r + 239.5])
    assert np.abs(ours[~front] - want).max() < 1e-9


def test_bad_parameters_are_named():
    with pytest.raises(cg.InvalidArgumentError, match="params"):
        cg.Camera("PINHOLE", [400.0, 400.0, 320.0])
    with pytest.raises(cg.InvalidArgumentError, match="model"):
        cg.Camera("NOT_A_MODEL", [1.0])
    with pytest.raises(cg.InvalidArgumentError, match="alpha"):
        cg.Camera("EUCM", [400.0, 400.0, 320.0, 240.0, 1.5, 1.0])
    with pytest.raises(cg.InvalidArgumentError, match="points_cam"):
        cg.Camera("PINHOLE", params("PINHOLE")).pixel_from_cam([[0.0, 1.0]])
    # a NaN row is no error: NaN and invalid
    px, ok = cg.Camera("PINHOLE", params("PINHOLE")).pixel_from_cam([[np.nan, 0.0, 1.0]])
    assert np.isnan(px).all() and not ok.any()
