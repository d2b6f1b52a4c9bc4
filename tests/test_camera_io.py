"""Camera files: camgeom JSON, OpenCV YAML (against cv2.FileStorage), COLMAP cameras.txt."""

import json

import camgeom
import cv2
import numpy as np
import pytest
from camgeom import ChapterCamera, Distortion, Intrinsics, InvalidArgumentError, PinholeCamera, camera_io
from camgeom.camera_io import CameraFile

BOUGUET = Intrinsics(657.46290, 657.94673, 303.13665, 242.56935)
BOUGUET_KC = [-0.25403, 0.12143, -0.00021, 0.00002, 0.0]


def same_camera(a, b):
    assert type(a) is type(b)
    assert a.intrinsics == b.intrinsics
    np.testing.assert_array_equal(a.R, b.R)
    np.testing.assert_array_equal(a.T, b.T)
    if isinstance(a, PinholeCamera):
        assert a.distortion == b.distortion
    else:
        assert a.radial == b.radial and a.pixel_size_mm == b.pixel_size_mm


CAMERAS = [
    CameraFile(PinholeCamera(BOUGUET, distortion=BOUGUET_KC), (640, 480)),
    CameraFile(
        PinholeCamera(Intrinsics(1000.0, 990.0, 640.0, 360.0, skew=0.25), distortion=Distortion.chapter_radial(-0.2, 0.03), rvec=[0.1, 0.2, -0.3], T=[1, 2, 3])
    ),
    CameraFile(
        PinholeCamera(BOUGUET, distortion=[0.1, -0.2, 0.001, 0.002, 0.01, 0.02, 0.03, 0.04], R=cv2.Rodrigues(np.array([0.3, 0.0, 0.1]))[0]), (4000, 2200)
    ),
    CameraFile(ChapterCamera.from_physical(8.0, (0.01, 0.011), (320.0, 240.0), R=np.diag([1.0, -1, -1]), T=[0, 0, 5], radial=(-2e-3, 5e-6)), (640, 480)),
    CameraFile(ChapterCamera(BOUGUET, T=[0.5, 0, 2])),
    # an ideal lens from physical parameters keeps its pixel size (and so its focal length in mm)
    CameraFile(ChapterCamera.from_physical(8.0, (0.005, 0.0052), (320.0, 240.0), T=[0, 0, 5])),
]


@pytest.mark.parametrize("cam", CAMERAS)
def test_json_round_trip_is_exact(tmp_path, cam):
    path = tmp_path / "cam.json"
    camera_io.write_json(path, cam)
    back = camera_io.read_camera(path)
    same_camera(back.camera, cam.camera)
    assert back.image_size == cam.image_size
    d = json.loads(path.read_text())
    assert d["convention"] == ("chapter" if isinstance(cam.camera, ChapterCamera) else "standard")


def test_json_errors_name_the_field(tmp_path):
    good = camera_io.camera_to_dict(CAMERAS[0])
    for mutate, match in [
        (lambda d: d.pop("intrinsics"), "camera: expected a key 'intrinsics'"),
        (lambda d: d["intrinsics"].update(fx=float("nan")), "fx: expected a finite number"),
        (lambda d: d["intrinsics"].update(fx=True), "fx: expected a number, got true"),
        (lambda d: d.update(convention="mirror"), "convention: "),
        (lambda d: d["distortion"].update(coefficients=[0.1, 0.2]), "coefficients: "),
        (lambda d: d["cam_from_world"].update(R=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]), "R: "),
        (lambda d: d.update(image_size=[640, -1]), "image_size: "),
        (lambda d: d.update(format="something"), "format: "),
    ]:
        d = json.loads(json.dumps(good))
        mutate(d)
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(d))
        # the file, then the key
        with pytest.raises(InvalidArgumentError, match=f"^{path}: {match}"):
            camera_io.read_camera(path)


def test_opencv_yaml_written_by_cv2_is_read(tmp_path):
    path = str(tmp_path / "calib.yaml")
    K, dist = BOUGUET.K, np.array(BOUGUET_KC)
    for shape in [(5, 1), (1, 5)]:
        fs = cv2.FileStorage(path, cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", 640)
        fs.write("image_height", 480)
        fs.write("camera_matrix", K)
        fs.write("distortion_coefficients", dist.reshape(shape))
        fs.release()
        f = camera_io.read_camera(path)
        # cv2 writes 17 significant digits: values come back exactly, as OpenCV's 5-vector model
        assert f.camera.intrinsics == BOUGUET and f.image_size == (640, 480)
        assert f.camera.model == "OPENCV5"
        np.testing.assert_array_equal(f.camera.params[4:], dist)


@pytest.mark.parametrize("cam", [CAMERAS[0], CameraFile(PinholeCamera(BOUGUET), None), CameraFile(CAMERAS[2].camera, (4000, 2200))])
def test_opencv_yaml_written_by_camgeom_is_read_by_cv2(tmp_path, cam):
    path = tmp_path / "calib.yaml"
    camera_io.write_opencv_yaml(path, cam, drop_pose=True)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), cam.camera.intrinsics.K)
    coeffs = cam.camera.distortion.coefficients
    if len(coeffs):
        np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().ravel(), coeffs)
    else:
        assert fs.getNode("distortion_coefficients").empty()
    if cam.image_size:
        assert (int(fs.getNode("image_width").real()), int(fs.getNode("image_height").real())) == cam.image_size
    fs.release()
    back = camera_io.read_camera(path)
    assert back.camera.intrinsics == cam.camera.intrinsics
    # read as the Camera of OpenCV's model of that many coefficients, the PinholeCamera's twin
    assert back.camera == cam.camera.to_camera().with_pose()


def test_formats_without_pose_refuse_a_posed_camera(tmp_path):
    with pytest.raises(InvalidArgumentError, match="drop_pose"):
        camera_io.write_opencv_yaml(tmp_path / "c.yaml", CAMERAS[2])
    with pytest.raises(InvalidArgumentError, match="drop_pose"):
        camera_io.write_colmap_cameras(tmp_path / "cameras.txt", {1: CAMERAS[2]})
    with pytest.raises(InvalidArgumentError, match="cannot express the CHAPTER_RADIAL model"):
        camera_io.write_opencv_yaml(tmp_path / "c.yaml", CAMERAS[1], drop_pose=True)


COLMAP_TXT = """# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
# Number of cameras: 5
1 PINHOLE 640 480 657.4629 657.94673 303.63665 243.06935
2 SIMPLE_RADIAL 3072 2304 2559.81 1536.0 1152.0 -0.0204997
3 RADIAL 1600 1200 1400.5 800.0 600.0 -0.11 0.023
4 OPENCV 640 480 657.4629 657.94673 303.63665 243.06935 -0.25403 0.12143 -0.00021 2e-05
5 FULL_OPENCV 4000 2200 1761.181055 1761.250444 1966.206996 1088.018797 -0.01266096516 0.03590794372 -0.0002547045941 0.0005275929652 0.01968883397 0.01482863541 -0.0562239888 0.0500223357
"""


def test_colmap_round_trip_keeps_every_model_and_value(tmp_path):
    src = tmp_path / "cameras.txt"
    src.write_text(COLMAP_TXT)
    cams = camera_io.read_colmap_cameras(src)
    assert sorted(cams) == [1, 2, 3, 4, 5]
    # COLMAP's (0.5, 0.5) pixel centre becomes camgeom's (0, 0)
    assert cams[1].camera.intrinsics == BOUGUET
    assert cams[2].camera.model == "SIMPLE_RADIAL" and cams[2].camera.params.tolist() == [2559.81, 1535.5, 1151.5, -0.0204997]
    assert cams[3].camera.intrinsics.fx == cams[3].camera.intrinsics.fy == 1400.5
    assert cams[5].camera.model == "FULL_OPENCV" and len(cams[5].camera.params) == 12
    out = tmp_path / "out.txt"
    camera_io.write_colmap_cameras(out, cams)

    def data(t):
        return [line.split() for line in t.splitlines() if not line.startswith("#")]

    a, b = data(COLMAP_TXT), data(out.read_text())
    assert [r[:4] for r in a] == [r[:4] for r in b]
    # parameters survive up to the rounding of the -0.5 / +0.5 shift (1 ulp of values ~1e3)
    for ra, rb in zip(a, b):
        np.testing.assert_allclose(np.array(ra[4:], float), np.array(rb[4:], float), rtol=1e-15, atol=0)


def test_colmap_projection_matches_the_same_camera_in_opencv(tmp_path):
    """A COLMAP pixel is camgeom's + 0.5: check the shift with OpenCV's projection."""
    src = tmp_path / "cameras.txt"
    src.write_text(COLMAP_TXT)
    cam = camera_io.read_camera(src, camera_id=4).camera
    K = np.array([[657.4629, 0, 303.63665 - 0.5], [0, 657.94673, 243.06935 - 0.5], [0, 0, 1]])
    pts = np.array([[0.1, -0.2, 1.0], [0.3, 0.2, 2.0]])
    ref = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), K, np.array([-0.25403, 0.12143, -0.00021, 2e-05]))[0]
    # same closed-form model: rounding only
    assert np.abs(cam.project(pts)[0] - ref.reshape(-1, 2)).max() < 1e-10


def test_colmap_errors(tmp_path):
    path = tmp_path / "cameras.txt"
    for text, match in [
        ("1 THIN_PRISM 10 10 1 2 3 4 5 6 7 8 9 10 11 12\n", "expected a model"),
        ("1 PINHOLE 640 480 1 2 3\n", r"expected 4 parameters \(fx, fy, cx, cy\) for PINHOLE"),
        ("1 PINHOLE 640 480 a b c d\n", "expected a number"),
        ("# nothing\n", "expected at least one camera"),
    ]:
        path.write_text(text)
        with pytest.raises(InvalidArgumentError, match=match):
            camera_io.read_colmap_cameras(path)
    with pytest.raises(InvalidArgumentError, match="^camera_id: "):
        src = tmp_path / "c2.txt"
        src.write_text(COLMAP_TXT)
        camera_io.read_camera(src, camera_id=9)
    with pytest.raises(InvalidArgumentError, match="^image_size: "):
        camera_io.write_colmap_cameras(tmp_path / "o.txt", {1: CameraFile(PinholeCamera(BOUGUET))})
    with pytest.raises(InvalidArgumentError, match="^intrinsics: expected zero skew"):
        camera_io.write_colmap_cameras(tmp_path / "o.txt", {1: CameraFile(PinholeCamera(Intrinsics(1, 1, 0, 0, skew=1)), (4, 4))})


def test_unknown_extension_is_refused(tmp_path):
    with pytest.raises(InvalidArgumentError, match="^path: "):
        camera_io.read_camera(tmp_path / "camera.xml")


def test_writers_take_a_bare_camera_and_refuse_what_is_not_one(tmp_path):
    from camgeom import camera_io

    cam = camgeom.Camera("OPENCV_FISHEYE", [310, 308, 321.5, 237.5, -0.02, 0.004, -0.001, 0.0002])
    for name in ("c.json", "c.yaml"):
        camera_io.write_camera(tmp_path / name, cam)
        back = camera_io.as_model_camera(camera_io.read_camera(tmp_path / name).camera)
        # JSON and OpenCV's YAML hold the coefficients as the shortest round-tripping decimals
        np.testing.assert_array_equal(back.params, cam.params)
    with pytest.raises(camgeom.InvalidArgumentError, match="cam: expected a camera"):
        camera_io.write_camera(tmp_path / "x.json", "camera.json")
    # a lens no model of the format has is named as such, not as another model's mismatch
    with pytest.raises(camgeom.InvalidArgumentError, match="none has its lens, kannala_brandt"):
        camera_io.write_camera(tmp_path / "x.cameramodel", camera_io.CameraFile(cam, (640, 480)))
