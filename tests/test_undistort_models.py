"""Undistortion for every camera model: the maps of any camera to a pinhole, lon-lat or
cylindrical view, resampled by the warp engine, checked by a round trip through a fisheye."""

from __future__ import annotations

import camgeom as cg
import numpy as np
import pytest

FISH = cg.Camera("OPENCV_FISHEYE", [160.0, 159.0, 159.5, 119.5, -0.013, -0.0034, 0.0021, -0.0005])


def test_maps_send_each_view_pixel_to_the_source_pixel_of_its_ray():
    for view, fov in (("pinhole", 120.0), ("lonlat", 200.0), ("cylindrical", 180.0)):
        mx, my, target = cg.undistortion_maps(FISH, (320, 240), view=view, fov=fov, size=(200, 150))
        assert mx.shape == (150, 200) and target.model == {"pinhole": "PINHOLE", "lonlat": "LONLAT", "cylindrical": "CYLINDRICAL"}[view]
        ys, xs = np.mgrid[0:150:7, 0:200:9]
        px = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
        rays, ok = target.ray_from_pixel(px)
        want, wok = FISH.pixel_from_cam(rays[ok])
        got = np.column_stack([mx[ys.ravel()[ok], xs.ravel()[ok]], my[ys.ravel()[ok], xs.ravel()[ok]]])
        # the same computation in the core, batch against batch
        np.testing.assert_allclose(got[wok], want[wok], atol=1e-9)
        assert wok.mean() > 0.5


def test_fisheye_round_trip_through_a_pinhole_view():
    # a smooth pinhole image, rendered into the fisheye, then undistorted back: bilinear twice
    pin = cg.Camera("PINHOLE", [100.0, 100.0, 159.5, 119.5])
    yy, xx = np.mgrid[0:240, 0:320]
    image = (0.5 + 0.4 * np.sin(xx / 9.0) * np.cos(yy / 11.0)).astype(np.float32)
    fish_img, fish_mask, _ = cg.undistort_image(image, pin, target=FISH)
    back, mask, _ = cg.undistort_image(np.where(fish_mask, fish_img, 0).astype(np.float32), FISH, target=pin)
    inner = mask & (xx > 40) & (xx < 280) & (yy > 30) & (yy < 210)
    # two bilinear resamplings of a pattern with a ~60 px period: a few 1e-3 of its range
    assert inner.sum() > 20000 and np.abs(back[inner] - image[inner]).max() < 0.02


def test_every_model_has_a_view():
    for model in cg.Camera.models():
        names = cg.Camera.param_names(model)
        if names[0] == "w":
            cam = cg.Camera(model, [640.0, 320.0])
        else:
            co = {"EUCM": [0.6, 1.1], "UCM": [0.6], "DOUBLE_SPHERE": [-0.2, 0.59], "FOV": [0.9]}.get(
                model, [0.0] * (len(names) - (3 if names[0] == "f" else 4))
            )
            cam = cg.Camera(model, ([200.0] if names[0] == "f" else [200.0, 200.0]) + [159.5, 119.5] + co)
        mx, my, target = cg.undistortion_maps(cam, (320, 240), view="lonlat", fov=90.0, size=(64, 48))
        assert np.isfinite(mx).mean() > 0.9, model


def test_bad_view_arguments_are_named():
    with pytest.raises(cg.InvalidArgumentError, match="view"):
        cg.undistortion_maps(FISH, (320, 240), view="fisheye")
    with pytest.raises(cg.InvalidArgumentError, match="fov"):
        cg.undistortion_maps(FISH, (320, 240), fov=-3.0)
    # a 180-degree fisheye's whole image has no pinhole view
    with pytest.raises(cg.DegenerateGeometryError):
        cg.undistortion_maps(cg.Camera("FISHEYE", [100.0, 100.0, 159.5, 119.5]), (320, 240), keep="all")
