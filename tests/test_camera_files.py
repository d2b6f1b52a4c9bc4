"""Camera files for every model: COLMAP's cameras.txt and cameras.bin against pycolmap's own
reader and writer, OpenCV's YAML and JSON against cv2.FileStorage and OpenCV's projections, the
pixel-convention converters, exact conversions between models, and malformed files."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import camgeom as cg
import numpy as np
import pytest
from camgeom import InvalidArgumentError, camera_io, conventions
from camgeom.camera_io import CameraFile
from camgeom.cli import main
from test_camera_models import COEFFS, directions, params

cv2 = pytest.importorskip("cv2")
pycolmap = pytest.importorskip("pycolmap")

COLMAP = cg.Camera.colmap_models()
SIZE = (640, 480)


def colmap_size(model: str) -> tuple[int, int]:
    return (2000, 1000) if model == "EQUIRECTANGULAR" else SIZE


def test_colmap_model_ids_are_colmaps():
    assert COLMAP == sorted(COLMAP, key=lambda m: int(pycolmap.CameraModelId.__members__[m].value))
    assert [int(pycolmap.CameraModelId.__members__[m].value) for m in COLMAP] == list(range(len(COLMAP)))


def pycolmap_reconstruction(tmp_path, models):
    """A reconstruction of one camera per model (ids 10, 11, ...), written by pycolmap as text and
    binary into tmp_path/"txt" and tmp_path/"bin"."""
    rec = pycolmap.Reconstruction()
    for i, m in enumerate(models):
        w, h = colmap_size(m)
        rec.add_camera(pycolmap.Camera(model=m, width=w, height=h, params=params(m, colmap=True), camera_id=10 + i))
    for kind in ("txt", "bin"):
        (tmp_path / kind).mkdir()
        (rec.write_text if kind == "txt" else rec.write_binary)(str(tmp_path / kind))
    return rec


@pytest.mark.parametrize("kind", ["txt", "bin"])
def test_colmap_files_written_by_pycolmap_are_read_exactly(tmp_path, kind):
    rec = pycolmap_reconstruction(tmp_path, COLMAP)
    cams = camera_io.read_camera(tmp_path / kind / f"cameras.{kind}", camera_id=10)  # the first
    assert cams.camera.model == COLMAP[0]
    read = (camera_io.read_colmap_cameras if kind == "txt" else camera_io.read_colmap_cameras_bin)(tmp_path / kind / f"cameras.{kind}")
    assert sorted(read) == [10 + i for i in range(len(COLMAP))]
    for i, m in enumerate(COLMAP):
        f = read[10 + i]
        assert f.camera.model == m and f.image_size == colmap_size(m)
        # COLMAP writes 17 significant digits and the -0.5 shift of a principal point of a few
        # hundred pixels is exact: camgeom's parameters are the ones it was given
        assert f.camera.params.tolist() == params(m)
        assert camera_io.colmap_params(f.camera) == (m, params(m, colmap=True))
        col = rec.cameras[10 + i]
        # the read camera, moved to COLMAP's pixel convention, projects as COLMAP's own camera
        # (the models themselves are checked over their whole field in test_camera_models)
        cam = conventions.convert_camera(f.camera, "camgeom", "colmap")
        pts = directions(min(f.camera.max_angle, np.radians(80.0)), 200, np.random.default_rng(i))
        # off the axis by more than ~1 degree: COLMAP's FOV takes a truncated series below
        # r^2 = 1e-4, a few 1e-9 px off (test_camera_models checks camgeom's exact value there)
        pts = pts[np.hypot(pts[:, 0], pts[:, 1]) > 0.02 * pts[:, 2]]
        ours, ok = cam.pixel_from_cam(pts)
        theirs = col.img_from_cam(pts)
        both = ok & np.all(np.isfinite(theirs), axis=1)
        assert both.sum() > 150
        # float64 rounding of the same formulas at pixel values up to ~1e3 (the bound of the issue)
        assert np.abs(ours[both] - theirs[both]).max() < 1e-9, m


@pytest.mark.parametrize("kind", ["txt", "bin"])
def test_colmap_files_written_by_camgeom_are_read_by_pycolmap(tmp_path, kind):
    cams = {10 + i: CameraFile(cg.Camera(m, params(m)), colmap_size(m)) for i, m in enumerate(COLMAP)}
    # pycolmap reads a whole model: give it empty images and points beside camgeom's cameras
    pycolmap.Reconstruction().write_text(str(tmp_path)) if kind == "txt" else pycolmap.Reconstruction().write_binary(str(tmp_path))
    camera_io.write_colmap_cameras(tmp_path / f"cameras.{kind}", cams)
    rec = pycolmap.Reconstruction()
    (rec.read_text if kind == "txt" else rec.read_binary)(str(tmp_path))
    assert sorted(rec.cameras) == sorted(cams)
    for cid, f in cams.items():
        col = rec.cameras[cid]
        assert col.model.name == f.camera.model
        assert (col.width, col.height) == f.image_size
        # repr() in cameras.txt and float64 in cameras.bin round-trip; +0.5 is exact here
        assert col.params.tolist() == params(f.camera.model, colmap=True)
    # and back: the same cameras, bit for bit
    back = camera_io.read_camera(tmp_path / f"cameras.{kind}", camera_id=12).camera
    assert back == cams[12].camera


def test_colmap_round_trip_is_exact_for_random_parameters(tmp_path, rng):
    """x - 0.5 + 0.5 == x for |x| >= 0.5 with float64 (0.5 is a multiple of x's ulp, and the
    difference keeps at most x's significant bits): principal points survive exactly."""
    cams = {}
    for i, m in enumerate(COLMAP):
        p = np.array(params(m))
        names = cg.Camera.param_names(m)
        for j, n in enumerate(names):
            if n in ("cx", "cy"):
                p[j] = rng.uniform(0.5, 5000.0)
            elif n in ("f", "fx", "fy"):
                p[j] = rng.uniform(100.0, 5000.0)
        cams[i + 1] = CameraFile(cg.Camera(m, p.tolist()), colmap_size(m))
    for name in ("cameras.txt", "cameras.bin"):
        camera_io.write_colmap_cameras(tmp_path / name, cams)
        back = (camera_io.read_colmap_cameras if name.endswith("txt") else camera_io.read_colmap_cameras_bin)(tmp_path / name)
        for cid, f in cams.items():
            assert back[cid].camera == f.camera and back[cid].image_size == f.image_size


def test_cameras_colmap_lacks_go_to_the_simplest_colmap_model_that_holds_them_or_are_refused(tmp_path):
    # OPENCV5 with k3 is FULL_OPENCV; OPENCV14 with zero prism and tilt is FULL_OPENCV; UCM is EUCM
    k3 = cg.Camera("OPENCV5", params("OPENCV5"))
    assert camera_io.colmap_params(k3)[0] == "FULL_OPENCV"
    c14 = cg.Camera("OPENCV14", [400, 390, 319.5, 239.5, -0.2, 0.05, 0.001, 0, 0.01, 0, 0, 0] + [0] * 6)
    assert camera_io.colmap_params(c14)[0] == "FULL_OPENCV"
    assert camera_io.colmap_params(cg.Camera("UCM", params("UCM")))[0] == "EUCM"
    # a PinholeCamera takes the simplest model: SIMPLE_RADIAL for one radial coefficient
    pin = cg.PinholeCamera(cg.Intrinsics(500.0, 500.0, 319.5, 239.5), distortion=[-0.1, 0, 0, 0])
    assert camera_io.colmap_params(pin) == ("SIMPLE_RADIAL", [500.0, 320.0, 240.0, -0.1])
    for model, match in [("DOUBLE_SPHERE", "no model of COLMAP"), ("OPENCV12", "s1"), ("CYLINDRICAL", "no model of COLMAP")]:
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.write_colmap_cameras(tmp_path / "cameras.txt", {1: CameraFile(cg.Camera(model, params(model)), SIZE)})
    assert not (tmp_path / "cameras.txt").exists()


def test_colmap_text_errors_name_file_and_line(tmp_path):
    path = tmp_path / "cameras.txt"
    good = "1 PINHOLE 640 480 500 500 320 240\n"
    for text, match in [
        (good + "1 SIMPLE_PINHOLE 640 480 500 320 240\n", r"cameras.txt:2: camera id 1 appears twice \(first at line 1\)"),
        ("# c\n1 PINHOLE 640 480 1 2 3\n", r"cameras.txt:2: expected 4 parameters \(fx, fy, cx, cy\) for PINHOLE, got 3"),
        ("1 OPENCV_FISHEYE 640 480 500 500 320 240 0 0 0\n", "cameras.txt:1: expected 8 parameters"),
        ("1 PINHOLE 640 480 a b c d\n", "cameras.txt:1: expected a number, got 'a'"),
        ("1 PINHOLE 640 480 500 nan 320 240\n", "cameras.txt:1: expected a finite number"),
        ("1.0 PINHOLE 640 480 500 500 320 240\n", "cameras.txt:1: expected integers"),
        ("1 PINHOLE 640 0 500 500 320 240\n", "cameras.txt:1: image_size: "),
        ("1 PINHOLE 640 480 -500 500 320 240\n", "cameras.txt:1: fx: "),
        ("1 DOUBLE_SPHERE 640 480 500 500 320 240 0 0.5\n", "cameras.txt:1: expected a model among"),
        ("1 EUCM 640 480 500 500 320 240 2.0 1.0\n", "cameras.txt:1: alpha: "),
        ("# nothing\n", "expected at least one camera"),
    ]:
        path.write_text(text)
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_colmap_cameras(path)


def test_colmap_binary_errors_name_file_and_byte(tmp_path):
    path = tmp_path / "cameras.bin"
    camera_io.write_colmap_cameras_bin(
        path, {3: CameraFile(cg.Camera("PINHOLE", params("PINHOLE")), SIZE), 4: CameraFile(cg.Camera("SIMPLE_RADIAL", params("SIMPLE_RADIAL")), SIZE)}
    )
    good = path.read_bytes()
    first = 8 + 24 + 4 * 8  # the second camera's header
    dup = bytearray(good)
    dup[first : first + 4] = struct.pack("<I", 3)
    bad_model = bytearray(good)
    bad_model[first + 4 : first + 8] = struct.pack("<i", 99)
    nan = bytearray(good)
    nan[8 + 24 : 8 + 32] = struct.pack("<d", float("nan"))
    for data, match in [
        (bytes(dup), rf"cameras.bin@{first}: camera id 3 appears twice"),
        (bytes(bad_model), rf"cameras.bin@{first}: expected a COLMAP model id 0..17, got 99"),
        (bytes(nan), "cameras.bin@8: fx: expected a finite number"),
        (good[:-4], rf"cameras.bin@{first}: truncated"),
        (good + b"\0", "1 bytes remain"),
        (struct.pack("<Q", 2**40) + good[8:], "cameras.bin@0: expected a camera count"),
        (struct.pack("<Q", 0), "cameras.bin@0: expected a camera count"),
        (b"\1\0", "cameras.bin@0: expected a uint64 camera count"),
    ]:
        path.write_bytes(data)
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_colmap_cameras_bin(path)


# --- OpenCV ---

OPENCV_MODELS = ["PINHOLE", "OPENCV", "OPENCV5", "FULL_OPENCV", "OPENCV12", "OPENCV14", "OPENCV_FISHEYE"]


def opencv_reference(cam, pts):
    """cv2's projection of camera-frame points with the camera's K and distortion vector."""
    K, d = cam.K, np.array(cam.params[4:], float)
    z = np.zeros(3)
    if cam.model == "OPENCV_FISHEYE":
        return cv2.fisheye.projectPoints(pts.reshape(-1, 1, 3), z, z, K, d)[0].reshape(-1, 2)
    return cv2.projectPoints(pts, z, z, K, d if len(d) else None)[0].reshape(-1, 2)


@pytest.mark.parametrize("ext", ["yaml", "json"])
@pytest.mark.parametrize("model", OPENCV_MODELS)
def test_opencv_files_round_trip_through_cv2_filestorage(tmp_path, model, ext):
    cam = cg.Camera(model, params(model), skew=0.0 if model == "OPENCV_FISHEYE" else 0.25)
    path = tmp_path / f"calib.{ext}"
    camera_io.write_camera(path, CameraFile(cam, SIZE), format=f"opencv-{ext}")
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), cam.K)
    d = fs.getNode("distortion_coefficients")
    if model == "PINHOLE":
        assert d.empty()
    else:
        np.testing.assert_array_equal(d.mat().ravel(), cam.params[4:])
    assert fs.getNode("distortion_model").string() == ("fisheye" if model == "OPENCV_FISHEYE" else "")
    assert (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())) == SIZE
    fs.release()
    back = camera_io.read_camera(path)
    assert back.camera == cam and back.image_size == SIZE
    # and a file cv2 writes itself (17 digits, its own layout, K / D names) reads the same
    path2 = str(tmp_path / f"cv2.{ext}")
    fs = cv2.FileStorage(path2, cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", SIZE[0])
    fs.write("image_height", SIZE[1])
    if model == "OPENCV_FISHEYE":
        fs.write("distortion_model", "fisheye")
    fs.write("K", cam.K)
    if model != "PINHOLE":
        fs.write("D", np.array(cam.params[4:]).reshape(1, -1))
    fs.release()
    assert camera_io.read_camera(path2).camera == cam
    # a camera read from such a file projects as OpenCV does with the file's K and D (without
    # skew: cv2.projectPoints ignores K[0, 1]; the lens code is checked over the whole field in
    # test_camera_models, rounding only here)
    plain = cg.Camera(model, params(model))
    camera_io.write_camera(path, CameraFile(plain), format=f"opencv-{ext}")
    read = camera_io.read_camera(path).camera
    pts = directions(np.radians(40.0), 300, np.random.default_rng(1))  # within the image
    ours, ok = read.pixel_from_cam(pts)
    assert ok.all()
    assert np.abs(ours - opencv_reference(plain, pts)).max() < 1e-9


def test_opencv_files_take_what_opencv_expresses_and_refuse_the_rest(tmp_path):
    # SIMPLE_RADIAL is OpenCV's 4-vector with k2 = p1 = p2 = 0; RADIAL_FISHEYE is cv2.fisheye's
    for model, expected in [("SIMPLE_RADIAL", "OPENCV"), ("RADIAL_FISHEYE", "OPENCV_FISHEYE"), ("SIMPLE_PINHOLE", "PINHOLE")]:
        path = tmp_path / f"{model}.yaml"
        src = cg.Camera(model, params(model))
        camera_io.write_opencv_yaml(path, CameraFile(src))
        back = camera_io.read_camera(path).camera
        assert back.model == expected and back == src.to_model(expected)
    for model, match in [("DOUBLE_SPHERE", "cannot express the DOUBLE_SPHERE model"), ("THIN_PRISM_FISHEYE", "cannot express"), ("FOV", "cannot express")]:
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.write_opencv_yaml(tmp_path / "x.yaml", CameraFile(cg.Camera(model, params(model))))
    assert not camera_io.opencv_expressible(cg.Camera("EUCM", params("EUCM")))
    assert camera_io.opencv_expressible(cg.Camera("SIMPLE_FISHEYE", params("SIMPLE_FISHEYE")))


def test_opencv_file_errors_name_file_and_line_or_key(tmp_path):
    head = "%YAML:1.0\n---\n"
    K = "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n"

    def D(n, name="distortion_coefficients"):
        return f"{name}: !!opencv-matrix\n   rows: {n}\n   cols: 1\n   dt: d\n   data: [ " + ", ".join(["0.01"] * n) + " ]\n"

    path = tmp_path / "c.yaml"
    for text, match in [
        (head + K + K, r"c.yaml:8: 'camera_matrix' appears twice \(first at line 3\)"),
        (head + K + D(6), r"c.yaml:8: distortion_coefficients: expected 4, 5, 8, 12 or 14 distortion coefficients, got 6"),
        (head + "distortion_model: fisheye\n" + K + D(5), "expected 4 fisheye coefficients"),
        (head + "distortion_model: mystery\n" + K + D(4), r"c.yaml:3: distortion_model: expected a distortion model"),
        (head + K.replace("500., 0., 320.", "500., 0., nan"), "c.yaml:3: camera_matrix: expected a finite number"),
        (head + K.replace("rows: 3", "rows: 2"), "c.yaml:3: camera_matrix: expected 2 x 3 values, got 9"),
        (head + K.replace("0., 0., 1. ]", "0., 0., 2. ]"), "c.yaml:3: camera_matrix: K: expected an upper-triangular K"),
        (head + K + D(4) + D(4, "D"), "both 'distortion_coefficients' and 'D' are given"),
        (head + "image_width: 640\n" + K, "c.yaml:3: image_width: expected positive integers"),
        (head + D(4), "expected a camera_matrix"),
    ]:
        path.write_text(text)
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_camera(path)
    # cv2.FileStorage JSON: booleans, null, wrong types are refused with the key
    jpath = tmp_path / "c.json"
    good = {"camera_matrix": {"type_id": "opencv-matrix", "rows": 3, "cols": 3, "dt": "d", "data": [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0]}}
    for mutate, match in [
        (lambda d: d["camera_matrix"]["data"].__setitem__(0, True), r"c.json: camera_matrix: data\[0\]: expected a number, got true"),
        (lambda d: d["camera_matrix"]["data"].__setitem__(2, None), r"data\[2\]: expected a number, got null"),
        (lambda d: d["camera_matrix"].update(rows=True), "expected integer rows and cols"),
        (lambda d: d.update(distortion_model=None), "distortion_model: expected a model name, got null"),
    ]:
        d = json.loads(json.dumps(good))
        mutate(d)
        jpath.write_text(json.dumps(d))
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_camera(jpath)
    jpath.write_text('{"camera_matrix": 1, "camera_matrix": 2}')
    with pytest.raises(InvalidArgumentError, match="c.json: camera_matrix: the key appears twice"):
        camera_io.read_camera(jpath)


def test_camgeom_json_refuses_booleans_null_and_wrong_lengths(tmp_path):
    good = camera_io.camera_to_dict(CameraFile(cg.Camera("OPENCV", params("OPENCV")), SIZE))
    path = tmp_path / "cam.json"
    for mutate, match in [
        (lambda d: d["params"].__setitem__(0, True), r"cam.json: params\[0\]: expected a number, got true"),
        (lambda d: d["params"].__setitem__(4, None), r"params\[4\]: expected a number, got null"),
        (lambda d: d["params"].pop(), "params: expected 8 parameters"),
        (lambda d: d["cam_from_world"].update(T=[0, 0]), "T: expected 3 numbers, got 2"),
        (lambda d: d["cam_from_world"]["R"][1].__setitem__(1, False), r"R\[1\]\[1\]: expected a number, got false"),
        (lambda d: d.update(skew=None), "skew: expected a number, got null"),
        (lambda d: d.update(model=3), "model: expected a model name"),
        (lambda d: d.update(version=True), "format: expected format"),
    ]:
        d = json.loads(json.dumps(good))
        mutate(d)
        path.write_text(json.dumps(d))
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_camera(path)
    path.write_text(json.dumps(good)[:-1] + ', "params": [1]}')
    with pytest.raises(InvalidArgumentError, match="cam.json: params: the key appears twice"):
        camera_io.read_camera(path)


# --- pixel conventions ---


def test_pixel_conventions_for_points_and_cameras(rng):
    px = rng.uniform(-10, 1000, (50, 2))
    before = px.copy()
    c = conventions.convert_pixels(px, "camgeom", "colmap")
    np.testing.assert_array_equal(px, before)  # the input is not modified
    np.testing.assert_array_equal(c, px + 0.5)
    np.testing.assert_array_equal(conventions.convert_pixels(px, "opencv", "matlab"), px + 1.0)
    np.testing.assert_array_equal(conventions.convert_pixels(conventions.convert_pixels(px, "colmap", "matlab"), "matlab", "colmap"), px)
    pts = directions(np.radians(60.0), 100, rng)
    for cam in [
        cg.Camera("OPENCV_FISHEYE", params("OPENCV_FISHEYE")),
        cg.PinholeCamera(cg.Intrinsics(500.0, 490.0, 319.5, 239.5), distortion=[-0.2, 0.05, 0.001, 0.0]),
        cg.Camera("EQUIRECTANGULAR", [2000.0, 1000.0]),
    ]:
        project = (lambda c: c.pixel_from_cam(pts)[0]) if isinstance(cam, cg.Camera) else (lambda c: c.project_camera_points(pts)[0])
        m = conventions.convert_camera(cam, "camgeom", "matlab")
        # c + 1 is exact for c of a few hundred px; the pixel then differs by one rounding
        np.testing.assert_allclose(project(m), project(cam) + 1.0, rtol=0, atol=1e-12)
        back = conventions.convert_camera(m, "matlab", "camgeom")
        np.testing.assert_allclose(project(back), project(cam), rtol=0, atol=1e-12)
    with pytest.raises(InvalidArgumentError, match="^src: expected a pixel convention"):
        conventions.convert_pixels(px, "pytorch", "colmap")
    with pytest.raises(InvalidArgumentError, match=r"^pixels: expected an \(N, 2\) array"):
        conventions.convert_pixels(np.zeros((3, 3)), "colmap", "camgeom")


# --- convert-camera: every format pair ---

FORMAT_FILES = {"json": "cam.json", "opencv-yaml": "cam.yaml", "opencv-json": "cv.json", "colmap": "cameras.txt", "colmap-bin": "cameras.bin"}


@pytest.mark.parametrize("model", ["OPENCV", "OPENCV_FISHEYE", "FULL_OPENCV"])
def test_convert_camera_between_every_pair_of_formats(tmp_path, model, capsys):
    cam = CameraFile(cg.Camera(model, params(model)), SIZE)
    for src_fmt, src_name in FORMAT_FILES.items():
        src = tmp_path / f"src-{src_name}"
        camera_io.write_camera(src, cam, format=src_fmt)
        for dst_fmt, dst_name in FORMAT_FILES.items():
            dst = tmp_path / f"{src_fmt}-to-{dst_name}"
            assert main(["convert-camera", str(src), str(dst), "--to", dst_fmt]) == 0
            back = camera_io.read_camera(dst, format=None if dst_fmt != "opencv-json" else "opencv-json")
            # every format holds these models exactly (COLMAP's shift of c by 0.5 is exact here)
            assert back.camera == cam.camera and back.image_size == SIZE, (src_fmt, dst_fmt)


def test_convert_camera_refuses_what_the_target_cannot_hold(tmp_path, capsys):
    src = tmp_path / "ds.json"
    camera_io.write_json(src, CameraFile(cg.Camera("DOUBLE_SPHERE", params("DOUBLE_SPHERE")), SIZE))
    for out in ("cameras.txt", "cameras.bin", "c.yaml"):
        assert main(["convert-camera", str(src), str(tmp_path / out)]) == 2
        err = capsys.readouterr().err
        assert "DOUBLE_SPHERE" in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / out).exists()
    # and what they hold goes through: COLMAP's binary to camgeom JSON, the model kept
    bin_path = tmp_path / "cameras.bin"
    camera_io.write_colmap_cameras_bin(bin_path, {5: CameraFile(cg.Camera("FOV", params("FOV")), SIZE)})
    assert main(["convert-camera", str(bin_path), str(tmp_path / "fov.json")]) == 0
    assert camera_io.read_camera(tmp_path / "fov.json").camera == cg.Camera("FOV", params("FOV"))
    assert COEFFS["FOV"]  # the table the parameters come from


def test_convert_camera_keeps_every_camera_of_a_colmap_file(tmp_path, capsys):
    cams = {
        3: CameraFile(cg.Camera("SIMPLE_RADIAL", params("SIMPLE_RADIAL")), SIZE),
        8: CameraFile(cg.Camera("OPENCV_FISHEYE", params("OPENCV_FISHEYE")), (1280, 960)),
    }
    src = tmp_path / "cameras.txt"
    camera_io.write_colmap_cameras(src, cams)
    assert main(["convert-camera", str(src), str(tmp_path / "cameras.bin")]) == 0
    back = camera_io.read_colmap_cameras(tmp_path / "cameras.bin")
    assert {k: (v.camera, v.image_size) for k, v in back.items()} == {k: (v.camera, v.image_size) for k, v in cams.items()}
    # one camera into a single-camera format: --camera-id picks it, without it the error says so
    assert main(["convert-camera", str(src), str(tmp_path / "one.yaml")]) == 2
    assert "holds cameras [3, 8]" in capsys.readouterr().err
    assert main(["convert-camera", str(src), str(tmp_path / "one.yaml"), "--camera-id", "8"]) == 0
    assert camera_io.read_camera(tmp_path / "one.yaml").camera == cams[8].camera
    assert main(["convert-camera", str(src), str(tmp_path / "one.yaml"), "--camera-id", "5"]) == 2
    # the text format asked for explicitly is text, whatever the name
    assert main(["convert-camera", str(src), str(tmp_path / "odd.bin"), "--to", "colmap"]) == 0
    assert (tmp_path / "odd.bin").read_text().startswith("# Camera list")


# --- mrcal ---


def test_mrcal_files_of_mrcals_test_suite(tmp_path):
    from conftest import shared

    f = camera_io.read_camera(shared("mrcal_projection_reference", "cam0.opencv8.cameramodel"))
    assert f.camera.model == "FULL_OPENCV" and f.image_size == (4000, 2200)
    # the same camera as the FULL_OPENCV line of COLMAP's cameras.txt in test_camera_io (its
    # principal point 0.5 px larger: COLMAP's convention; mrcal's is camgeom's)
    assert f.camera.params.tolist()[:4] == [1761.181055, 1761.250444, 1965.706996, 1087.518797]
    np.testing.assert_array_equal(f.camera.T, [1.0, 2.0, -3.0])
    np.testing.assert_allclose(f.camera.R, cv2.Rodrigues(np.array([2e-2, -3e-1, -1e-2]))[0], atol=1e-15)
    # written back and read again: parameters exact, the pose through the rotation vector to rounding
    out = tmp_path / "back.cameramodel"
    camera_io.write_camera(out, f)
    back = camera_io.read_camera(out)
    assert back.camera.params.tolist() == f.camera.params.tolist() and back.image_size == f.image_size
    np.testing.assert_allclose(back.camera.R, f.camera.R, atol=1e-15)
    np.testing.assert_array_equal(back.camera.T, f.camera.T)
    # every model mrcal shares, through convert-camera from camgeom JSON
    for model in ("PINHOLE", "OPENCV", "OPENCV5", "FULL_OPENCV", "OPENCV12", "SIMPLE_RADIAL"):
        src = tmp_path / f"{model}.json"
        camera_io.write_json(src, CameraFile(cg.Camera(model, params(model)), SIZE))
        assert main(["convert-camera", str(src), str(tmp_path / f"{model}.cameramodel")]) == 0
        got = camera_io.read_camera(tmp_path / f"{model}.cameramodel").camera
        expected = cg.Camera(model, params(model))
        assert got == (expected if model != "SIMPLE_RADIAL" else expected.to_model("OPENCV"))
    path = tmp_path / "bad.cameramodel"
    for text, match in [
        ("{'lensmodel': 'LENSMODEL_CAHVOR', 'intrinsics': [], 'imagersize': [4, 4]}", "lensmodel: expected one of"),
        ("{'lensmodel': 'LENSMODEL_OPENCV4', 'intrinsics': [1, 1, 0, 0, 0, 0, 0], 'imagersize': [4, 4]}", "intrinsics: expected 8 numbers, got 7"),
        ("{'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [1, 1, 0, True], 'imagersize': [4, 4]}", r"intrinsics\[3\]: expected a number, got true"),
        ("{'lensmodel': 'LENSMODEL_PINHOLE',\n 'intrinsics': [1, 1, 0, 0],, }", "bad.cameramodel:2: expected mrcal's"),
        ("{'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [1, 1, 0, 0]}", "image_size: "),
    ]:
        path.write_text(text)
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_camera(path)
    with pytest.raises(InvalidArgumentError, match="no model of mrcal"):
        camera_io.write_camera(path, CameraFile(cg.Camera("OPENCV_FISHEYE", params("OPENCV_FISHEYE")), SIZE))


MRCAL_WIDE = Path(__file__).parent / "data" / "mrcal_wide_models"


def test_mrcal_wide_models_against_mrcals_own_code(tmp_path):
    """LONLAT, LATLON and STEREOGRAPHIC read from files mrcal's own writer made, projecting and
    unprojecting as mrcal's own code does (scripts/mrcal_reference.py, run with Debian's
    python3-mrcal, wrote them)."""
    ref = json.loads((MRCAL_WIDE / "projections.json").read_text())
    p = np.array(ref["points"])
    for lens, r in ref["models"].items():
        name = lens[len("LENSMODEL_") :]
        f = camera_io.read_camera(MRCAL_WIDE / f"{name.lower()}.cameramodel")
        assert f.camera.model == name and f.image_size == tuple(ref["imagersize"])
        assert f.camera.params.tolist() == ref["intrinsics"]
        np.testing.assert_allclose(f.camera.R, cv2.Rodrigues(np.array([0.01, -0.2, 0.03]))[0], atol=1e-15)
        np.testing.assert_array_equal(f.camera.T, [0.5, -1.0, 2.0])
        q, ok = f.camera.pixel_from_cam(p)
        assert ok.all(), name
        # the same closed forms in float64: rounding of pixels up to ~1e4 from the centre (the
        # stereographic lens at 170 degrees), where mrcal's |P| + Z cancels two digits
        np.testing.assert_allclose(q, r["pixels"], rtol=1e-13, atol=1e-9, err_msg=name)
        v, ok = f.camera.ray_from_pixel(np.array(r["pixels"]))
        assert ok.all(), name
        # unit rays from both; 1e-12 is a few hundred ulps, the digits mrcal's cancellation leaves
        np.testing.assert_allclose(v, r["rays"], atol=1e-12, err_msg=name)
        out = tmp_path / f"{name}.cameramodel"
        camera_io.write_camera(out, f)
        back = camera_io.read_camera(out)
        assert back.camera.params.tolist() == f.camera.params.tolist() and back.camera.model == name
        assert f"'LENSMODEL_{name}'" in out.read_text()
    # EQUIRECTANGULAR is LONLAT with its pixel map fixed by the image size: written as mrcal's LONLAT
    eq = cg.Camera("EQUIRECTANGULAR", [2000.0, 1000.0])
    src = tmp_path / "eq.json"
    camera_io.write_json(src, CameraFile(eq, (2000, 1000)))
    assert main(["convert-camera", str(src), str(tmp_path / "eq.cameramodel")]) == 0
    got = camera_io.read_camera(tmp_path / "eq.cameramodel").camera
    assert got.model == "LONLAT"
    pts = directions(np.radians(170.0), 200, np.random.default_rng(3))
    np.testing.assert_allclose(got.pixel_from_cam(pts)[0], eq.pixel_from_cam(pts)[0], atol=1e-9)
