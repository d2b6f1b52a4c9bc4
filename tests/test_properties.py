"""Property-based checks over the public API (hypothesis), with the oracles that found the
reliability defects:

- the same values in any memory layout (C or Fortran order, strided or reversed views, unaligned
  buffers, the other byte order, integer or float32 dtypes where the values are exact) give the
  same bits;
- an input array is never changed;
- a NaN (or infinite) row of a per-point function with a validity mask gives NaN and
  valid=False in that row, and the other rows the bits they have without it;
- sizes beyond the memory limit are refused with a typed error before anything is allocated.

Each function under test is one line of a registry below; CI runs this file with a bounded number
of examples per property (the "ci" profile).
"""

from __future__ import annotations

import os
from typing import Callable

import camgeom as cg
import numpy as np
import pytest
from camgeom.errors import InvalidArgumentError
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

settings.register_profile("ci", max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("CAMGEOM_HYPOTHESIS_PROFILE", "ci"))


# ---------------------------------------------------------------------------------------------
# Layouts of the same values
# ---------------------------------------------------------------------------------------------


def _unaligned(a: np.ndarray) -> np.ndarray:
    buf = bytearray(a.nbytes + 1)
    u = np.frombuffer(buf, a.dtype, count=a.size, offset=1).reshape(a.shape)
    u[...] = a
    return u


def layouts(a: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """The values of ``a`` in other memory layouts and exact dtypes."""
    out = [
        ("fortran", np.asfortranarray(a)),
        ("strided", np.repeat(a, 2, axis=0)[::2]),
        ("reversed", np.ascontiguousarray(a[::-1])[::-1]),
        ("unaligned", _unaligned(a)),
        ("byteswapped", a.astype(a.dtype.newbyteorder())),
    ]
    if a.dtype == np.float64 and np.all(a == np.round(a)) and np.abs(a).max(initial=0) < 2**31:
        out.append(("int32", a.astype(np.int32)))
    if a.dtype == np.float64 and np.all(a.astype(np.float32) == a):
        out.append(("float32", a.astype(np.float32)))
    if a.ndim >= 2:
        out.append(("column-strided", np.repeat(a, 2, axis=1)[:, ::2]))
    return out


def _same_bits(x, y, where: str) -> None:
    if isinstance(x, tuple):
        assert isinstance(y, tuple) and len(x) == len(y), where
        for i, (a, b) in enumerate(zip(x, y)):
            _same_bits(a, b, f"{where}[{i}]")
        return
    if hasattr(x, "dst_from_src"):  # a fit result: compare what it holds
        _same_bits(x.dst_from_src, y.dst_from_src, where + ".dst_from_src")
        _same_bits(x.inliers, y.inliers, where + ".inliers")
        return
    a, b = np.asarray(x), np.asarray(y)
    assert a.dtype == b.dtype and a.shape == b.shape, where
    assert a.tobytes() == b.tobytes(), where


# ---------------------------------------------------------------------------------------------
# The functions under test: name -> (call taking the array argument, strategy for the array)
# (any scaling of the values is in the strategy, so that a float32 layout is offered only when
# the values the function sees are exact in float32)
# ---------------------------------------------------------------------------------------------

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False, width=64)


def points(d: int, lo: int = 1, hi: int = 40):
    return (
        st.integers(lo, hi)
        .flatmap(lambda n: st.lists(st.lists(finite, min_size=d, max_size=d), min_size=n, max_size=n))
        .map(lambda rows: np.array(rows, dtype=np.float64))
    )


def in_front(a: np.ndarray) -> np.ndarray:
    b = a.copy()
    b[:, 2] = np.abs(b[:, 2]) + 1.0
    return b


H = np.array([[1.1, 0.05, 3.0], [-0.02, 0.95, -4.0], [1e-4, -2e-4, 1.0]])
K = cg.Intrinsics(800.0, 780.0, 320.0, 240.0)
PIN = cg.PinholeCamera(K, distortion=[-0.2, 0.05, 0.001, -0.001, 0.0], R=cg.matrix_from_rvec([0.1, -0.2, 0.05]), T=[0.1, 0.0, 2.0])
PROJ = cg.ProjectiveCamera(PIN.projection_matrix)
BC = cg.Distortion.brown_conrady([-0.2, 0.05, 0.001, -0.001])

POINT_FUNCTIONS: dict[str, tuple[Callable[[np.ndarray], object], st.SearchStrategy]] = {
    "apply_homography": (lambda p: cg.apply_homography(H, p), points(2)),
    "normalized_from_pixel": (lambda p: K.normalized_from_pixel(p), points(2)),
    "distorted_from_ideal": (BC.distorted_from_ideal, points(2).map(lambda p: p / 2e3)),
    "ideal_from_distorted": (BC.ideal_from_distorted, points(2).map(lambda p: p / 2e3)),
    "pinhole.project": (PIN.project, points(3).map(in_front)),
    "pinhole.rays": (PIN.rays, points(2).map(lambda p: p / 3.0 + 300.0)),
    "projective.project": (lambda p: PROJ.project(p), points(3)),
    "matrix_from_rvec": (cg.matrix_from_rvec, points(3).map(lambda p: p / 500.0)),
    "find_homography": (lambda p: cg.find_homography(p[:, :2], p[:, :2] @ H[:2, :2].T + p[:, 2:] * 1e-3, method="ransac", seed=3), points(4, lo=8)),
}


@pytest.mark.parametrize("name", sorted(POINT_FUNCTIONS))
def test_any_layout_gives_the_same_bits_and_inputs_do_not_change(name):
    call, strategy = POINT_FUNCTIONS[name]

    @given(strategy)
    def check(a: np.ndarray) -> None:
        try:
            want = call(a)
        except cg.CamgeomError as e:
            want = e
        for label, b in layouts(a):
            before = b.copy()
            try:
                got = call(b)
            except cg.CamgeomError as e:
                assert isinstance(want, Exception) and type(e) is type(want), f"{name} {label}: {e!r}"
            else:
                assert not isinstance(want, Exception), f"{name} {label}: raised {want!r} for the C layout only"
                _same_bits(want, got, f"{name} {label}")
            assert np.array_equal(b, before, equal_nan=True) and b.dtype == before.dtype, f"{name} changed its {label} input"

    check()


FISHEYE = cg.Camera("OPENCV_FISHEYE", [300.0, 310.0, 320.0, 240.0, 0.05, -0.01, 0.004, -0.001], R=cg.matrix_from_rvec([0.1, 0.2, -0.1]), T=[0.2, 0.1, 1.0])
FOV = cg.Camera("FOV", [300.0, 310.0, 320.0, 240.0, 0.9])
OPENCV = cg.Camera("OPENCV", [800.0, 780.0, 320.0, 240.0, -0.2, 0.05, 0.001, -0.001], R=PIN.R, T=PIN.T)

# per-point functions returning (values, valid): name -> (call, number of columns, scale of the values)
MASKED_FUNCTIONS: dict[str, tuple[Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], int, float]] = {
    "apply_homography": (lambda p: cg.apply_homography(H, p), 2, 1e3),
    "distorted_from_ideal": (BC.distorted_from_ideal, 2, 1.0),
    "ideal_from_distorted": (BC.ideal_from_distorted, 2, 1.0),
    "pinhole.project": (PIN.project, 3, 10.0),
    "pinhole.rays": (PIN.rays, 2, 1e3),
    "projective.project": (PROJ.project, 3, 10.0),
    "fisheye.project": (FISHEYE.project, 3, 10.0),
    "fisheye.pixel_from_cam": (FISHEYE.pixel_from_cam, 3, 10.0),
    "fisheye.ray_from_pixel": (FISHEYE.ray_from_pixel, 2, 1e3),
    "fov.ray_from_pixel": (FOV.ray_from_pixel, 2, 1e3),
    "backproject_to_plane": (lambda p: cg.backproject_to_plane(OPENCV, p, [0.0, 0.0, 1.0], -1.0), 2, 1e3),
    # (a zero direction is refused, so the directions are kept off zero)
    "vanishing_points": (lambda p: cg.vanishing_points(PROJ, p + [0.0, 0.0, 2.0]), 3, 1.0),
}


@pytest.mark.parametrize("name", sorted(MASKED_FUNCTIONS))
def test_a_non_finite_row_gives_nan_and_invalid_and_leaves_the_others(name):
    call, d, scale = MASKED_FUNCTIONS[name]

    @given(points(d, lo=1, hi=20), st.data())
    def check(a: np.ndarray, data: st.DataObject) -> None:
        a = a / 1e3 * scale
        i = data.draw(st.integers(0, len(a)), label="row")
        bad = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]), label="value")
        col = data.draw(st.integers(0, d - 1), label="column")
        row = np.zeros((1, d)) + a[:1] if len(a) else np.zeros((1, d))
        row[0, col] = bad
        b = np.concatenate([a[:i], row, a[i:]])
        want, want_ok = call(a)
        got, got_ok = call(b)
        assert np.isnan(got[i]).all() and not got_ok[i], f"{name}: row {i} = {row}"
        keep = np.arange(len(b)) != i
        assert np.array_equal(got_ok[keep], want_ok), name
        assert got[keep].tobytes() == np.asarray(want).tobytes(), name

    check()


images = st.tuples(st.integers(2, 23), st.integers(2, 17), st.sampled_from([1, 2, 3, 4]), st.sampled_from(["u1", "u2", "f4"]), st.integers(0, 2**32 - 1)).map(
    lambda t: _image(*t)
)


def _image(h: int, w: int, c: int, dtype: str, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if dtype == "f4":
        a = rng.random((h, w, c), dtype=np.float32)
    else:
        a = rng.integers(0, np.iinfo(dtype).max + 1, (h, w, c)).astype(dtype)
    return a[..., 0] if c == 1 and seed % 2 else a


def image_layouts(a: np.ndarray) -> list[tuple[str, np.ndarray]]:
    out = [
        ("fortran", np.asfortranarray(a)),
        ("row-strided", np.repeat(a, 2, axis=0)[::2]),
        ("column-strided", np.repeat(a, 2, axis=1)[:, ::2]),
        ("reversed", np.ascontiguousarray(a[::-1, ::-1])[::-1, ::-1]),
        ("unaligned", _unaligned(a)),
        ("byteswapped", a.astype(a.dtype.newbyteorder())),
    ]
    if a.ndim == 3:
        out.append(("channel-reversed", np.ascontiguousarray(a[..., ::-1])[..., ::-1]))
    return out


IMAGE_FUNCTIONS: dict[str, Callable[[np.ndarray], object]] = {
    "warp_perspective": lambda im: cg.warp_perspective(im, H, size=(29, 19)),
    "warp_perspective.transparent": lambda im: cg.warp_perspective(im, H, size=(29, 19), border="transparent", interpolation="bicubic"),
    "remap": lambda im: cg.remap(im, *np.meshgrid(np.linspace(-2, im.shape[1] + 1, 13), np.linspace(-1, im.shape[0], 7))),
    "undistort_image": lambda im: cg.undistort_image(
        im, cg.PinholeCamera(cg.Intrinsics(30.0, 30.0, im.shape[1] / 2, im.shape[0] / 2), distortion=[-0.2, 0.0, 0.0, 0.0])
    )[:2],
}


@pytest.mark.parametrize("name", sorted(IMAGE_FUNCTIONS))
def test_any_image_layout_gives_the_same_bits_and_images_do_not_change(name):
    call = IMAGE_FUNCTIONS[name]

    @given(images)
    def check(a: np.ndarray) -> None:
        want = call(a)
        for label, b in image_layouts(a):
            before = b.copy()
            _same_bits(want, call(b), f"{name} {label}")
            assert np.array_equal(b, before) and b.dtype == before.dtype, f"{name} changed its {label} input"

    check()


@given(st.integers(1 << 17, 1 << 40), st.integers(1 << 17, 1 << 40))
def test_sizes_beyond_memory_are_refused_before_allocating(w, h):
    img = np.zeros((4, 4, 3), np.uint8)
    # refused by the per-side bound (2^20) or by the memory check, either way before allocating
    with pytest.raises(InvalidArgumentError, match=r"^size: (.* needs .* more than|expected \(width, height\) with each in)"):
        cg.warp_perspective(img, np.eye(3), size=(w, h))
