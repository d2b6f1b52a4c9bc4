"""Calibration of wide-angle models: synthetic fisheye boards against cv2.fisheye.calibrate (the
same optimum) and against the truth (within three of the returned standard deviations)."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest

cv2 = pytest.importorskip("cv2")

TRUE = [310.0, 308.0, 322.0, 238.0, -0.02, 0.004, -0.001, 0.0002]  # fx, fy, cx, cy, k1..k4
BOARD = np.array([[i * 30.0, j * 30.0, 0.0] for i in range(10) for j in range(7)])


def views(noise: float, seed: int, cam=None):
    """Board views of a fisheye camera reaching ~80 degrees off the axis, with Gaussian noise."""
    cam = cam or camgeom.Camera("OPENCV_FISHEYE", TRUE)
    rng = np.random.default_rng(seed)
    obj, img = [], []
    while len(obj) < 12:
        rvec = rng.uniform(-0.7, 0.7, 3)
        t = np.array([rng.uniform(-250, 50), rng.uniform(-200, 50), rng.uniform(150, 350)])
        pc = BOARD @ camgeom.matrix_from_rvec(rvec).T + t
        ang = np.degrees(np.arctan2(np.hypot(pc[:, 0], pc[:, 1]), pc[:, 2]))
        px, ok = cam.pixel_from_cam(pc)
        inside = ok.all() and (px >= 0).all() and (px[:, 0] < 640).all() and (px[:, 1] < 480).all()
        if not inside or ang.max() > 85:
            continue
        obj.append(BOARD.copy())
        img.append(px + noise * rng.standard_normal(px.shape))
    return obj, img


def cv2_fisheye(obj, img):
    flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    rms, K, D, _, _ = cv2.fisheye.calibrate(
        [o.reshape(-1, 1, 3) for o in obj], [i.reshape(-1, 1, 2) for i in img], (640, 480), None, None, flags=flags, criteria=crit
    )
    return rms, K, D.ravel()


def test_exact_views_give_the_truth():
    obj, img = views(0.0, 1)
    c = camgeom.calibrate_planar(obj, img, (640, 480), model="OPENCV_FISHEYE")
    # exact data: the optimum is the truth, to the stopping rule
    np.testing.assert_allclose(c.camera.params, TRUE, rtol=1e-7, atol=1e-9)
    assert c.rms < 1e-6


def test_same_optimum_as_opencv_and_truth_within_three_std():
    obj, img = views(0.3, 2)
    c = camgeom.calibrate_planar(obj, img, (640, 480), model="OPENCV_FISHEYE")
    rms, K, D = cv2_fisheye(obj, img)
    ours = c.camera.params
    theirs = [K[0, 0], K[1, 1], K[0, 2], K[1, 2], *D]
    # both minimise the same cost: the optimum agrees to well within its own uncertainty (a
    # hundredth of a standard deviation); OpenCV's rms is computed the same way
    std = np.array([c.std[n] for n in camgeom.Camera.param_names("OPENCV_FISHEYE")])
    assert np.all(np.abs(ours - theirs) < 0.01 * std), (ours - theirs) / std
    assert c.rms == pytest.approx(rms, rel=1e-6)
    # and the truth within three standard deviations of every intrinsic parameter
    assert np.all(np.abs(ours - TRUE) < 3 * std), (ours - TRUE) / std


@pytest.mark.parametrize("model", ["OPENCV_FISHEYE", "EUCM", "DOUBLE_SPHERE", "UCM", "FISHEYE", "RADIAL_FISHEYE"])
def test_wide_models_fit_a_fisheye_to_its_noise(model):
    # every wide model calibrates the same fisheye from the equidistant start; each fits it to
    # about the noise (0.2 px), the unified models less exactly (a different shape)
    obj, img = views(0.2, 3)
    c = camgeom.calibrate_planar(obj, img, (640, 480), model=model)
    assert c.rms < (0.35 if model in ("OPENCV_FISHEYE", "RADIAL_FISHEYE") else 1.0), c.rms
