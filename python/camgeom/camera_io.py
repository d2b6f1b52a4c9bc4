"""Camera files: camgeom's JSON, OpenCV's calibration files (cv2.FileStorage YAML and JSON),
COLMAP's cameras.txt and cameras.bin.

Only parsing and formatting live here; every camera is built by (and validated in) the Rust core,
and a conversion between models is exact or refused (``Camera.to_model``), never approximated.
Pixel coordinates inside camgeom put (0, 0) at the centre of the top-left pixel. OpenCV does the
same; COLMAP puts (0.5, 0.5) there, so its principal point is shifted: c_camgeom = c_colmap - 0.5
(:mod:`camgeom.conventions` converts pixels and cameras between the conventions).

What each format holds:

- camgeom JSON: every camera (every model of ``Camera.models()``, PinholeCamera, ChapterCamera),
  with its pose and image size.
- OpenCV YAML / JSON (cv2.FileStorage): ``camera_matrix`` (or ``K``), ``distortion_coefficients``
  (or ``D``) with 4, 5, 8, 12 or 14 Brown-Conrady values, or 4 Kannala-Brandt values of
  ``cv2.fisheye`` when ``distortion_model`` is ``fisheye`` (also read: ``equidistant``,
  ``kannala_brandt``); ``image_width``, ``image_height``. Read as a Camera of the OPENCV,
  OPENCV5, FULL_OPENCV, OPENCV12, OPENCV14, OPENCV_FISHEYE or PINHOLE model.
- mrcal ``.cameramodel``: the models mrcal and camgeom share (LENSMODEL_PINHOLE,
  LENSMODEL_OPENCV4/5/8/12, LENSMODEL_LONLAT, LATLON and STEREOGRAPHIC: PINHOLE, OPENCV, OPENCV5,
  FULL_OPENCV, OPENCV12, LONLAT, LATLON, STEREOGRAPHIC; mrcal's splined and CAHVOR models have no
  camgeom model and are refused), with the pose
  (``extrinsics`` = rt_fromref, mrcal's cam_from_world as a rotation vector and T) and the
  image size; pixels in camgeom's convention, as mrcal's.
- COLMAP cameras.txt / cameras.bin: several cameras, every COLMAP model with COLMAP's
  parameter names and order (``Camera.colmap_models()``), each with its image size. Read as
  Cameras of those models (principal points shifted to camgeom's convention).

OpenCV's files and COLMAP's hold intrinsics only: writing a camera with a pose other than the
identity is refused unless ``drop_pose=True``. Writing a camera to a format whose models cannot
express it (a double-sphere camera to COLMAP, a FULL_OPENCV camera with k3 to OPENCV) is an error
saying which parameter does not fit.

camgeom's JSON schema (version 1)::

    {
      "format": "camgeom-camera", "version": 1,
      "convention": "standard" | "chapter",
      "image_size": [width, height] | null,
      "intrinsics": {"fx": px, "fy": px, "cx": px, "cy": px, "skew": px},
      "distortion": {"model": "none" | "brown_conrady" | "chapter_radial",
                     "coefficients": [...]},
      "pixel_size_mm": [sx, sy] | null,
      "cam_from_world": {"R": [[3 x 3]], "T": [3]}
    }

- with "model" and "params" (and "skew") instead of "intrinsics" and "distortion": a Camera of
  that model (``camgeom.Camera.models()``), parameters in camgeom's pixel convention.
- "standard": a PinholeCamera (camera frame X right, Y down, Z forward; p_cam = R p_world + T).
  "brown_conrady" lists OpenCV's (k1, k2, p1, p2[, k3[, k4, k5, k6]]) in normalised coordinates;
  "chapter_radial" lists (k1, k2) of the chapter's Eq. 4 in normalised coordinates.
- "chapter": a ChapterCamera: fx, fy, cx, cy are the chapter's f_x, f_y, o_x, o_y; R, T are the
  chapter's; the distortion is "none" or "chapter_radial" with (k1, k2) in mm^-2, mm^-4 on the
  physical image plane, and then "pixel_size_mm" (s_x, s_y) is required (it is kept for an
  ideal lens too, which then still knows its focal length in mm).

Malformed files raise InvalidArgumentError naming the file and the line (text formats), the key
(JSON) or the byte (cameras.bin): duplicate keys or camera ids, booleans or null where a number
belongs, wrong lengths, unknown models.
"""

from __future__ import annotations

import ast
import json
import math
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from ._camgeom import Camera as ModelCamera
from ._camgeom import ChapterCamera, Distortion, Intrinsics, PinholeCamera, rvec_from_matrix
from ._files import read_bytes, read_text, write_bytes, write_text
from .errors import InvalidArgumentError

#: Camera files are small; a larger file (or a link to /dev/zero) is refused before it is read.
MAX_CAMERA_FILE_BYTES = 16 * 1024 * 1024

Camera = Union[ModelCamera, PinholeCamera, ChapterCamera]
FORMATS = ("json", "opencv-yaml", "opencv-json", "colmap", "colmap-bin", "mrcal")


@dataclass(frozen=True)
class CameraFile:
    """A camera read from a file, with the image size if the file gives one."""

    camera: Camera
    image_size: tuple[int, int] | None = None


def _bad(arg: str, msg: str) -> InvalidArgumentError:
    return InvalidArgumentError(f"{arg}: {msg}")


def _as_file(cam: CameraFile | Camera, arg: str = "cam") -> CameraFile:
    """A camera as the writers take it: a CameraFile, or a bare camera (no image size)."""
    if isinstance(cam, CameraFile):
        return cam
    if isinstance(cam, (ModelCamera, PinholeCamera, ChapterCamera)):
        return CameraFile(cam)
    raise _bad(arg, f"expected a camera (Camera, PinholeCamera, ChapterCamera) or a CameraFile, got {type(cam).__name__}")


def detect_format(path: str | Path) -> str:
    """The format of a camera file from its name: .json (camgeom's; OpenCV's JSON is recognised
    from its content when read), .yaml/.yml, .txt (COLMAP) or .bin (COLMAP)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in (".yaml", ".yml"):
        return "opencv-yaml"
    if suffix == ".txt":
        return "colmap"
    if suffix == ".bin":
        return "colmap-bin"
    if suffix == ".cameramodel":
        return "mrcal"
    raise _bad("path", f"expected a .json, .yaml/.yml, .txt or .bin (COLMAP) or .cameramodel (mrcal) camera file, got {str(path)!r}")


def read_camera(path: str | Path, *, format: str | None = None, camera_id: int | None = None) -> CameraFile:
    """Read a camera file of any supported format (from its extension unless ``format`` is given).
    For COLMAP files with several cameras, ``camera_id`` picks one (default: the first)."""
    fmt = format or detect_format(path)
    if fmt == "json":
        d = _load_json(path)
        return _opencv_camera(_opencv_json_entries(d, path), path) if _is_opencv_json(d) else _camera_from_dict_in(d, path)
    if fmt == "opencv-yaml":
        return read_opencv_yaml(path)
    if fmt == "opencv-json":
        return read_opencv_json(path)
    if fmt == "mrcal":
        return read_mrcal(path)
    if fmt in ("colmap", "colmap-bin"):
        cams = read_colmap_cameras(path) if fmt == "colmap" else read_colmap_cameras_bin(path)
        if camera_id is None:
            return next(iter(cams.values()))
        if camera_id not in cams:
            raise _bad("camera_id", f"expected one of {sorted(cams)}, got {camera_id}")
        return cams[camera_id]
    raise _bad("format", f"expected one of {FORMATS}, got {fmt!r}")


def write_camera(path: str | Path, cam: CameraFile | Camera, *, format: str | None = None, drop_pose: bool = False) -> None:
    """Write a camera file of any supported format (from its extension unless ``format`` is given);
    ``cam`` a CameraFile (camera and image size) or a bare camera."""
    cam = _as_file(cam)
    fmt = format or detect_format(path)
    if fmt == "json":
        write_json(path, cam)
    elif fmt == "opencv-yaml":
        write_opencv_yaml(path, cam, drop_pose=drop_pose)
    elif fmt == "opencv-json":
        write_opencv_json(path, cam, drop_pose=drop_pose)
    elif fmt == "colmap":
        write_colmap_cameras_text(path, {1: cam}, drop_pose=drop_pose)
    elif fmt == "colmap-bin":
        write_colmap_cameras_bin(path, {1: cam}, drop_pose=drop_pose)
    elif fmt == "mrcal":
        write_mrcal(path, cam)
    else:
        raise _bad("format", f"expected one of {FORMATS}, got {fmt!r}")


def as_model_camera(c: Camera) -> ModelCamera:
    """The Camera (of the one model list) of any camera: itself, a PinholeCamera's exact twin
    (``PinholeCamera.to_camera``), or a ChapterCamera's standard twin's."""
    if isinstance(c, ChapterCamera):
        c = c.to_standard()
    if isinstance(c, PinholeCamera):
        return c.to_camera()
    if isinstance(c, ModelCamera):
        return c
    raise _bad("camera", f"expected a Camera, PinholeCamera or ChapterCamera, got {type(c).__name__}")


def _simplest(c: ModelCamera, models: list[str], fmt: str) -> ModelCamera:
    """``c`` as the first of ``models`` (fewest parameters first) that expresses it exactly."""
    same_lens = None
    for m in sorted(models, key=lambda m: len(ModelCamera.param_names(m))):
        try:
            return c.to_model(m)
        except InvalidArgumentError as e:
            # the reason a model of the same lens gives (a coefficient it lacks) says what is
            # missing; "another lens" from the others says nothing
            if not str(e).startswith("model:"):
                same_lens = e
    why = f" ({same_lens})" if same_lens else f" (none has its lens, {c.lens})"
    raise _bad("camera", f"no model of {fmt} ({', '.join(models)}) expresses this {c.model} camera exactly{why}; camgeom JSON holds every model")


def _check_no_pose(c: ModelCamera, drop_pose: bool, fmt: str) -> None:
    if not drop_pose and not (np.array_equal(c.R, np.eye(3)) and not c.T.any()):
        raise _bad("camera", f"{fmt} holds intrinsics only; pass drop_pose=True to write this posed camera without its pose")


# --- strict values (JSON and friends: bool is not a number, null is not a value) ---


def _number(v, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _bad(where, f"expected a number, got {json.dumps(v) if v is None or isinstance(v, bool) else repr(v)}")
    x = float(v)
    if not math.isfinite(x):
        raise _bad(where, f"expected a finite number, got {v!r}")
    return x


def _numbers(v, where: str, n: int | None = None) -> list[float]:
    if not isinstance(v, (list, tuple)):
        raise _bad(where, f"expected a list of numbers, got {json.dumps(v) if v is None or isinstance(v, bool) else repr(v)}")
    if n is not None and len(v) != n:
        raise _bad(where, f"expected {n} numbers, got {len(v)}")
    return [_number(x, f"{where}[{i}]") for i, x in enumerate(v)]


def _matrix3(v, where: str) -> list[list[float]]:
    if not isinstance(v, (list, tuple)) or len(v) != 3:
        raise _bad(where, f"expected 3 rows of 3 numbers, got {v!r}")
    return [_numbers(r, f"{where}[{i}]", 3) for i, r in enumerate(v)]


def _no_duplicates(pairs: list) -> dict:
    d: dict = {}
    for k, v in pairs:
        if k in d:
            raise _bad(str(k), "the key appears twice in one object")
        d[k] = v
    return d


def _load_json(path: str | Path) -> dict:
    try:
        d = json.loads(read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES), object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as e:
        raise _bad(str(path), f"expected a JSON camera file: {e}") from None
    except RecursionError:
        raise _bad(str(path), "nested too deeply to be a camera file") from None
    except InvalidArgumentError as e:
        raise _bad(str(path), str(e)) from None
    if not isinstance(d, dict):
        raise _bad(str(path), f"expected a JSON object, got {type(d).__name__}")
    return d


# --- camgeom JSON ---


def opencv_expressible(c) -> bool:
    """Can OpenCV's camera matrix and distortion vector (or cv2.fisheye's) express this camera?"""
    try:
        _opencv_form(as_model_camera(c))
    except InvalidArgumentError:
        return False
    return True


def camera_to_dict(cam: CameraFile | Camera) -> dict:
    """The JSON object (schema above) of a camera."""
    cam = _as_file(cam)
    c = cam.camera
    if isinstance(c, ModelCamera):
        return {
            "format": "camgeom-camera",
            "version": 1,
            "convention": "standard",
            "image_size": list(cam.image_size) if cam.image_size else None,
            "model": c.model,
            "params": c.params.tolist(),
            "skew": float(c.K[0, 1]),
            "cam_from_world": {"R": c.R.tolist(), "T": c.T.tolist()},
        }
    k = c.intrinsics
    d: dict = {
        "format": "camgeom-camera",
        "version": 1,
        "convention": "chapter" if isinstance(c, ChapterCamera) else "standard",
        "image_size": list(cam.image_size) if cam.image_size else None,
        "intrinsics": {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "skew": k.skew},
    }
    if isinstance(c, ChapterCamera):
        radial = c.radial
        d["distortion"] = {"model": "none", "coefficients": []} if radial is None else {"model": "chapter_radial", "coefficients": list(radial)}
        d["pixel_size_mm"] = list(c.pixel_size_mm) if c.pixel_size_mm else None
    else:
        d["distortion"] = {"model": c.distortion.model, "coefficients": c.distortion.coefficients.tolist()}
        d["pixel_size_mm"] = None
    d["cam_from_world"] = {"R": c.R.tolist(), "T": c.T.tolist()}
    return d


def _get(obj: dict, key: str, where: str):
    if not isinstance(obj, dict) or key not in obj:
        raise _bad(where, f"expected a key {key!r}")
    return obj[key]


def camera_from_dict(d: dict) -> CameraFile:
    """A camera from its JSON object (schema above); malformed objects raise InvalidArgumentError
    naming the key."""
    if not isinstance(d, dict):
        raise _bad("camera", f"expected a JSON object, got {type(d).__name__}")
    if _get(d, "format", "camera") != "camgeom-camera" or d.get("version") != 1 or isinstance(d.get("version"), bool):
        raise _bad("format", f"expected format 'camgeom-camera' version 1, got {d.get('format')!r} {d.get('version')!r}")
    pose = _get(d, "cam_from_world", "camera")
    R = _matrix3(_get(pose, "R", "cam_from_world"), "R")
    T = _numbers(_get(pose, "T", "cam_from_world"), "T", 3)
    size = d.get("image_size")
    image_size = _image_size(size) if size is not None else None
    if "model" in d:
        model = d["model"]
        if not isinstance(model, str):
            raise _bad("model", f"expected a model name, got {model!r}")
        params = _numbers(_get(d, "params", "camera"), "params")
        skew = _number(d.get("skew", 0.0), "skew")
        return CameraFile(ModelCamera(model, params, R=R, T=T, skew=skew), image_size)
    k = _get(d, "intrinsics", "camera")
    intr = Intrinsics(*(_number(_get(k, n, "intrinsics"), n) for n in ("fx", "fy", "cx", "cy")), skew=_number(k.get("skew", 0.0), "skew"))
    dist = _get(d, "distortion", "camera")
    model = _get(dist, "model", "distortion")
    coeffs = _numbers(_get(dist, "coefficients", "distortion"), "coefficients")
    convention = _get(d, "convention", "camera")
    if convention == "chapter":
        if model == "none":
            cam: Camera = ChapterCamera(intr, R=R, T=T, pixel_size_mm=d.get("pixel_size_mm"))
        elif model == "chapter_radial":
            px = d.get("pixel_size_mm")
            cam = ChapterCamera(intr, R=R, T=T, radial=coeffs, pixel_size_mm=None if px is None else _numbers(px, "pixel_size_mm", 2))
        else:
            raise _bad("distortion", f"expected 'none' or 'chapter_radial' for the chapter's camera, got {model!r}")
    elif convention == "standard":
        if model == "none":
            distortion = Distortion.none()
        elif model == "brown_conrady":
            distortion = Distortion.brown_conrady(coeffs)
        elif model == "chapter_radial":
            if len(coeffs) != 2:
                raise _bad("distortion", f"expected 2 coefficients (k1, k2) for chapter_radial, got {len(coeffs)}")
            distortion = Distortion.chapter_radial(coeffs[0], coeffs[1])
        else:
            raise _bad("distortion", f"expected 'none', 'brown_conrady' or 'chapter_radial', got {model!r}")
        cam = PinholeCamera(intr, distortion=distortion, R=R, T=T)
    else:
        raise _bad("convention", f"expected 'standard' or 'chapter', got {convention!r}")
    return CameraFile(cam, image_size)


def _camera_from_dict_in(d: dict, path: str | Path) -> CameraFile:
    try:
        return camera_from_dict(d)
    except InvalidArgumentError as e:
        raise InvalidArgumentError(f"{path}: {e}") from None


def _image_size(size) -> tuple[int, int]:
    if not isinstance(size, (list, tuple)) or len(size) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size):
        raise _bad("image_size", f"expected [width, height] as positive integers, got {size!r}")
    return (size[0], size[1])


def read_json(path: str | Path) -> CameraFile:
    """Read camgeom's JSON camera file."""
    return _camera_from_dict_in(_load_json(path), path)


def write_json(path: str | Path, cam: CameraFile | Camera) -> None:
    """Write camgeom's JSON camera file (floats written with full round-trip precision)."""
    write_text(path, json.dumps(camera_to_dict(cam), indent=2) + "\n")


# --- OpenCV's calibration files (cv2.FileStorage YAML and JSON) ---

# the Brown-Conrady models by the length of OpenCV's distortion vector
_OPENCV_BY_LENGTH = {0: "PINHOLE", 4: "OPENCV", 5: "OPENCV5", 8: "FULL_OPENCV", 12: "OPENCV12", 14: "OPENCV14"}
_FISHEYE_NAMES = ("fisheye", "equidistant", "kannala_brandt", "opencv_fisheye")
_PINHOLE_NAMES = ("plumb_bob", "radtan", "rational_polynomial", "brown_conrady", "opencv", "pinhole", "none")


def _opencv_form(c: ModelCamera) -> tuple[np.ndarray, list[float], bool]:
    """(K, distortion vector, is cv2.fisheye) of a camera OpenCV can express, else an error."""
    if c.lens == "kannala_brandt":
        f = c.to_model("OPENCV_FISHEYE")
    elif c.model in _OPENCV_BY_LENGTH.values():
        f = c
    elif c.lens in ("pinhole", "brown_conrady"):
        f = _simplest(c, list(_OPENCV_BY_LENGTH.values()), "OpenCV")
    else:
        raise _bad(
            "camera",
            f"OpenCV's camera matrix and distortion coefficients cannot express the {c.model} model (its lens is {c.lens}); camgeom JSON holds every model",
        )
    fisheye = f.model == "OPENCV_FISHEYE"
    n = len(ModelCamera.param_names(f.model)) - 4
    return f.K, [float(v) for v in f.params[4 : 4 + n]], fisheye


def _fmt(v: float) -> str:
    if v == 0:
        return "0."
    s = repr(float(v))
    return s if ("." in s or "e" in s or "n" in s) else s + "."


def _opencv_entries(cam: CameraFile, drop_pose: bool, fmt: str) -> tuple[np.ndarray, list[float], bool]:
    c = as_model_camera(cam.camera)
    _check_no_pose(c, drop_pose, fmt)
    return _opencv_form(c)


def write_opencv_yaml(path: str | Path, cam: CameraFile | Camera, *, drop_pose: bool = False) -> None:
    """Write OpenCV's calibration YAML as cv2.FileStorage writes and reads it: image_width,
    image_height (if known), camera_matrix, distortion_coefficients (n x 1; absent for a pinhole)
    and, for cv2.fisheye's model, ``distortion_model: fisheye``."""
    cam = _as_file(cam)
    K, d, fisheye = _opencv_entries(cam, drop_pose, "OpenCV YAML")
    lines = ["%YAML:1.0", "---"]
    if cam.image_size:
        lines += [f"image_width: {cam.image_size[0]}", f"image_height: {cam.image_size[1]}"]
    if fisheye:
        lines.append("distortion_model: fisheye")

    def matrix(name, values, rows, cols):
        lines.extend(
            [f"{name}: !!opencv-matrix", f"   rows: {rows}", f"   cols: {cols}", "   dt: d", "   data: [ " + ", ".join(_fmt(v) for v in values) + " ]"]
        )

    matrix("camera_matrix", K.ravel(), 3, 3)
    if d:
        matrix("distortion_coefficients", d, len(d), 1)
    write_text(path, "\n".join(lines) + "\n")


def write_opencv_json(path: str | Path, cam: CameraFile | Camera, *, drop_pose: bool = False) -> None:
    """Write OpenCV's calibration file in cv2.FileStorage's JSON form (the entries of
    :func:`write_opencv_yaml`)."""
    cam = _as_file(cam)
    K, d, fisheye = _opencv_entries(cam, drop_pose, "OpenCV JSON")
    out: dict = {}
    if cam.image_size:
        out.update(image_width=cam.image_size[0], image_height=cam.image_size[1])
    if fisheye:
        out["distortion_model"] = "fisheye"

    def matrix(values, rows, cols):
        return {"type_id": "opencv-matrix", "rows": rows, "cols": cols, "dt": "d", "data": [float(v) for v in values]}

    out["camera_matrix"] = matrix(K.ravel(), 3, 3)
    if d:
        out["distortion_coefficients"] = matrix(d, len(d), 1)
    write_text(path, json.dumps(out, indent=4) + "\n")


_MATRIX_FIELD = re.compile(r"^\s+(rows|cols|dt|data)\s*:\s*(.*)$")


def _yaml_number(text: str, where: str) -> float:
    t = text.strip()
    # cv2.FileStorage writes .Nan / .Inf for non-finite values: refused like any non-number
    try:
        v = float(t)
    except ValueError:
        raise _bad(where, f"expected a number, got {t!r}") from None
    if not math.isfinite(v):
        raise _bad(where, f"expected a finite number, got {t!r}")
    return v


def _parse_opencv_yaml(text: str, path: str | Path) -> dict:
    """The top-level scalars (strings) and !!opencv-matrix entries ((value, line) pairs) of a
    cv2.FileStorage YAML file; errors name ``path:line``."""
    out: dict = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        i += 1
        n = i
        if not line.strip() or line.startswith(("%", "---", "#")) or line.startswith((" ", "\t")):
            continue
        key, colon, value = line.partition(":")
        key, value = key.strip(), value.strip()
        where = f"{path}:{n}"
        if not colon or not key:
            raise _bad(where, f"expected 'key: value', got {line!r}")
        if key in out:
            raise _bad(where, f"{key!r} appears twice (first at line {out[key][1]})")
        if value.startswith("!!opencv-matrix"):
            fields: dict = {}
            while i < len(lines) and _MATRIX_FIELD.match(lines[i]):
                name, val = _MATRIX_FIELD.match(lines[i]).groups()
                i += 1
                if name == "data":
                    while "]" not in val and i < len(lines):
                        val += " " + lines[i].strip()
                        i += 1
                fields[name] = val
            if not all(f in fields for f in ("rows", "cols", "data")):
                raise _bad(where, f"{key}: expected an !!opencv-matrix with rows, cols and data, got {sorted(fields)}")
            try:
                rows, cols = int(fields["rows"]), int(fields["cols"])
            except ValueError:
                raise _bad(where, f"{key}: expected integer rows and cols, got {fields['rows']!r}, {fields['cols']!r}") from None
            body = fields["data"].strip()
            if not (body.startswith("[") and body.endswith("]")):
                raise _bad(where, f"{key}: expected data: [ ... ], got {body!r}")
            cells = [c for c in body[1:-1].replace(",", " ").split()]
            data = [_yaml_number(c, f"{where}: {key}") for c in cells]
            out[key] = (_matrix_value(data, rows, cols, f"{where}: {key}"), n)
        else:
            out[key] = (value.strip("\"'"), n)
    return out


def _matrix_value(data: list[float], rows: int, cols: int, where: str) -> np.ndarray:
    if rows < 0 or cols < 0 or len(data) != rows * cols:
        raise _bad(where, f"expected {rows} x {cols} values, got {len(data)}")
    return np.array(data, dtype=np.float64).reshape(rows, cols)


def _is_opencv_json(d: dict) -> bool:
    return d.get("format") != "camgeom-camera" and any(isinstance(v, dict) and v.get("type_id") == "opencv-matrix" for v in d.values())


def _opencv_json_entries(d: dict, path: str | Path) -> dict:
    out: dict = {}
    for key, v in d.items():
        where = f"{path}: {key}"
        if isinstance(v, dict):
            if v.get("type_id") != "opencv-matrix":
                continue
            rows, cols = v.get("rows"), v.get("cols")
            if not all(isinstance(x, int) and not isinstance(x, bool) for x in (rows, cols)):
                raise _bad(where, f"expected integer rows and cols, got {rows!r}, {cols!r}")
            data = _numbers(v.get("data"), f"{where}: data")
            out[key] = (_matrix_value(data, rows, cols, where), key)
        elif isinstance(v, bool) or v is None:
            out[key] = (v, key)
        else:
            out[key] = (str(v) if not isinstance(v, str) else v, key)
    return out


def _opencv_camera(entries: dict, path: str | Path) -> CameraFile:
    """The camera of the entries of an OpenCV file ({key: (value, line or key)})."""

    def entry(*names):
        found = [n for n in names if n in entries]
        if len(found) > 1:
            raise _bad(f"{path}", f"both {found[0]!r} and {found[1]!r} are given; expected one")
        return (found[0], *entries[found[0]]) if found else (None, None, None)

    def where(key, pos):
        return f"{path}:{pos}: {key}" if isinstance(pos, int) else f"{path}: {key}"

    kname, K, kpos = entry("camera_matrix", "K", "cameraMatrix")
    if kname is None:
        raise _bad(str(path), "expected a camera_matrix (or K) entry")
    if not isinstance(K, np.ndarray) or K.shape != (3, 3):
        raise _bad(where(kname, kpos), f"expected a 3 x 3 matrix, got {getattr(K, 'shape', K)!r}")
    dname, D, dpos = entry("distortion_coefficients", "D", "dist_coeffs", "distCoeffs")
    if dname is not None and (not isinstance(D, np.ndarray) or min(D.shape, default=0) > 1):
        raise _bad(where(dname, dpos), f"expected an n x 1 or 1 x n matrix, got {getattr(D, 'shape', D)!r}")
    d = [] if D is None else D.ravel().tolist()
    mname, mval, mpos = entry("distortion_model")
    if mname is not None and not isinstance(mval, str):
        raise _bad(where(mname, mpos), f"expected a model name, got {json.dumps(mval)}")
    model_name = (mval or "").lower()
    if model_name in _FISHEYE_NAMES:
        if len(d) != 4:
            raise _bad(where(dname or "distortion_coefficients", dpos), f"expected 4 fisheye coefficients (k1, k2, k3, k4), got {len(d)}")
        model = "OPENCV_FISHEYE"
    elif model_name in _PINHOLE_NAMES or not model_name:
        if len(d) not in _OPENCV_BY_LENGTH:
            raise _bad(where(dname, dpos), f"expected 4, 5, 8, 12 or 14 distortion coefficients, got {len(d)}")
        model = _OPENCV_BY_LENGTH[len(d)]
    else:
        raise _bad(where(mname, mpos), f"expected a distortion model among {_FISHEYE_NAMES + _PINHOLE_NAMES}, got {mval!r}")
    try:
        intr = Intrinsics.from_matrix(K)
        cam = ModelCamera(model, [intr.fx, intr.fy, intr.cx, intr.cy, *d], skew=intr.skew)
    except InvalidArgumentError as e:
        raise _bad(where(kname, kpos), str(e)) from None
    size = None
    wname, w, wpos = entry("image_width")
    _, h, hpos = entry("image_height")
    if w is not None or h is not None:
        try:
            if isinstance(w, bool) or isinstance(h, bool):
                raise ValueError
            size = _image_size([int(w), int(h)])
        except (TypeError, ValueError):
            raise _bad(where("image_width", wpos), f"expected positive integers image_width and image_height, got {w!r}, {h!r}") from None
        except InvalidArgumentError as e:
            raise _bad(where("image_width", wpos), str(e)) from None
    return CameraFile(cam, size)


def read_opencv_yaml(path: str | Path) -> CameraFile:
    """Read OpenCV's calibration YAML (the entries of :func:`write_opencv_yaml`; ``K`` and ``D``
    are accepted for ``camera_matrix`` and ``distortion_coefficients``)."""
    return _opencv_camera(_parse_opencv_yaml(read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES), path), path)


def read_opencv_json(path: str | Path) -> CameraFile:
    """Read OpenCV's calibration file in cv2.FileStorage's JSON form."""
    d = _load_json(path)
    if not _is_opencv_json(d):
        raise _bad(str(path), "expected cv2.FileStorage JSON with an opencv-matrix camera_matrix")
    return _opencv_camera(_opencv_json_entries(d, path), path)


# --- COLMAP cameras.txt and cameras.bin ---


def colmap_models() -> list[str]:
    """COLMAP's models (names as in cameras.txt), in the order of their ids."""
    return ModelCamera.colmap_models()


def _shift_principal_point(model: str, params, d: float) -> list[float]:
    return [float(v) + d if n in ("cx", "cy") else float(v) for n, v in zip(ModelCamera.param_names(model), params)]


def camera_from_colmap(model: str, params) -> ModelCamera:
    """The Camera of a COLMAP model and its parameters as COLMAP writes them (COLMAP's order,
    principal point in COLMAP's convention: (0.5, 0.5) is the centre of the top-left pixel)."""
    if model not in colmap_models():
        raise _bad("model", f"expected a COLMAP model among {colmap_models()}, got {model!r}")
    names = ModelCamera.param_names(model)
    if len(params) != len(names):
        raise _bad("params", f"expected {len(names)} parameters ({', '.join(names)}) for {model}, got {len(params)}")
    return ModelCamera(model, _shift_principal_point(model, params, -0.5))


def colmap_params(camera: Camera) -> tuple[str, list[float]]:
    """(COLMAP model, parameters as COLMAP writes them) of a camera: its own model if COLMAP has
    it, else the COLMAP model with fewest parameters that expresses it exactly (an error if none);
    the principal point shifted by +0.5 px to COLMAP's convention. The pose is not included."""
    c = as_model_camera(camera)
    if c.K[0, 1] != 0:
        raise _bad("intrinsics", f"expected zero skew for COLMAP, got {c.K[0, 1]}")
    if c.model not in colmap_models() or isinstance(camera, (PinholeCamera, ChapterCamera)):
        c = _simplest(c, colmap_models(), "COLMAP")
    return c.model, _shift_principal_point(c.model, c.params, 0.5)


def colmap_model(cam: Camera) -> tuple[str, list[float]]:
    """Alias of :func:`colmap_params`."""
    return colmap_params(cam)


def _colmap_entries(cams: dict[int, CameraFile | Camera], drop_pose: bool, fmt: str) -> list[tuple[int, str, int, int, list[float]]]:
    if not cams:
        raise _bad("cameras", f"expected at least one camera to write to {fmt}")
    rows = []
    for cid, cam in cams.items():
        cam = _as_file(cam, f"cameras[{cid!r}]")
        if isinstance(cid, bool) or not isinstance(cid, int) or not 0 <= cid < 2**32:
            raise _bad("cameras", f"expected camera ids that are integers in [0, 2^32), got {cid!r}")
        _check_no_pose(as_model_camera(cam.camera), drop_pose, fmt)
        if cam.image_size is None:
            raise _bad("image_size", f"expected the image size of camera {cid}: COLMAP requires it")
        model, params = colmap_params(cam.camera)
        rows.append((cid, model, cam.image_size[0], cam.image_size[1], params))
    return rows


def _colmap_camera_file(model: str, width: int, height: int, params: list[float], where: str) -> CameraFile:
    try:
        size = _image_size([width, height])
        return CameraFile(camera_from_colmap(model, params), size)
    except InvalidArgumentError as e:
        raise _bad(where, str(e)) from None


def read_colmap_cameras(path: str | Path) -> dict[int, CameraFile]:
    """Read COLMAP's cameras.txt (or cameras.bin if ``path`` ends in .bin): {camera_id:
    CameraFile}, every COLMAP model, principal points shifted by -0.5 px to camgeom's convention."""
    if Path(path).suffix.lower() == ".bin":
        return read_colmap_cameras_bin(path)
    cams: dict[int, CameraFile] = {}
    first_line: dict[int, int] = {}
    models = colmap_models()
    for n, line in enumerate(read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES).splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        where = f"{path}:{n}"
        if len(parts) < 4:
            raise _bad(where, f"expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got {line!r}")
        model = parts[1]
        if model not in models:
            raise _bad(where, f"expected a model among {models}, got {model!r}")
        try:
            cid, width, height = int(parts[0]), int(parts[2]), int(parts[3])
        except ValueError:
            raise _bad(where, f"expected integers CAMERA_ID, WIDTH, HEIGHT, got {parts[0]!r} {parts[2]!r} {parts[3]!r}") from None
        params = [_yaml_number(v, where) for v in parts[4:]]
        names = ModelCamera.param_names(model)
        if len(params) != len(names):
            raise _bad(where, f"expected {len(names)} parameters ({', '.join(names)}) for {model}, got {len(params)}")
        if cid in cams:
            raise _bad(where, f"camera id {cid} appears twice (first at line {first_line[cid]})")
        cams[cid] = _colmap_camera_file(model, width, height, params, where)
        first_line[cid] = n
    if not cams:
        raise _bad(str(path), "expected at least one camera")
    return cams


def write_colmap_cameras(path: str | Path, cams: dict[int, CameraFile | Camera], *, drop_pose: bool = False) -> None:
    """Write COLMAP's cameras.txt (or cameras.bin if ``path`` ends in .bin); every camera needs
    its image size."""
    if Path(path).suffix.lower() == ".bin":
        write_colmap_cameras_bin(path, cams, drop_pose=drop_pose)
    else:
        write_colmap_cameras_text(path, cams, drop_pose=drop_pose)


def write_colmap_cameras_text(path: str | Path, cams: dict[int, CameraFile | Camera], *, drop_pose: bool = False) -> None:
    """Write COLMAP's cameras.txt whatever the file's name (see :func:`write_colmap_cameras`)."""
    rows = _colmap_entries(cams, drop_pose, "COLMAP's cameras.txt")
    lines = ["# Camera list with one line of data per camera:", "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]", f"# Number of cameras: {len(rows)}"]
    for cid, model, w, h, params in rows:
        lines.append(" ".join([str(cid), model, str(w), str(h)] + [repr(v) for v in params]))
    write_text(path, "\n".join(lines) + "\n")


# cameras.bin, little-endian: uint64 count, then per camera uint32 id, int32 model id, uint64 width,
# uint64 height and the model's float64 parameters
_BIN_HEAD = struct.Struct("<IiQQ")


def read_colmap_cameras_bin(path: str | Path) -> dict[int, CameraFile]:
    """Read COLMAP's cameras.bin: {camera_id: CameraFile} (as :func:`read_colmap_cameras`)."""
    data = read_bytes(path, max_bytes=MAX_CAMERA_FILE_BYTES)
    if len(data) < 8:
        raise _bad(f"{path}@0", f"expected a uint64 camera count, the file has {len(data)} bytes")
    (count,) = struct.unpack_from("<Q", data, 0)
    # every camera takes at least its header and 2 parameters: check before reading any
    if count == 0 or count > (len(data) - 8) // (_BIN_HEAD.size + 16):
        raise _bad(f"{path}@0", f"expected a camera count between 1 and what {len(data)} bytes hold, got {count}")
    models = colmap_models()
    cams: dict[int, CameraFile] = {}
    pos = 8
    for k in range(count):
        where = f"{path}@{pos}"
        if pos + _BIN_HEAD.size > len(data):
            raise _bad(where, f"truncated: camera {k + 1} of {count} is missing")
        cid, model_id, width, height = _BIN_HEAD.unpack_from(data, pos)
        if not 0 <= model_id < len(models):
            raise _bad(where, f"expected a COLMAP model id 0..{len(models) - 1}, got {model_id}")
        model = models[model_id]
        n = len(ModelCamera.param_names(model))
        end = pos + _BIN_HEAD.size + 8 * n
        if end > len(data):
            raise _bad(where, f"truncated: camera {cid} ({model}) needs {n} parameters")
        if cid in cams:
            raise _bad(where, f"camera id {cid} appears twice")
        params = list(struct.unpack_from(f"<{n}d", data, pos + _BIN_HEAD.size))
        bad = [i for i, v in enumerate(params) if not math.isfinite(v)]
        if bad:
            raise _bad(where, f"{ModelCamera.param_names(model)[bad[0]]}: expected a finite number, got {params[bad[0]]}")
        if width >= 2**31 or height >= 2**31:
            raise _bad(where, f"expected an image size below 2^31, got {width} x {height}")
        cams[cid] = _colmap_camera_file(model, width, height, params, where)
        pos = end
    if pos != len(data):
        raise _bad(f"{path}@{pos}", f"expected the end of the file after {count} cameras, {len(data) - pos} bytes remain")
    return cams


def write_colmap_cameras_bin(path: str | Path, cams: dict[int, CameraFile | Camera], *, drop_pose: bool = False) -> None:
    """Write COLMAP's cameras.bin; every camera needs its image size."""
    rows = _colmap_entries(cams, drop_pose, "COLMAP's cameras.bin")
    models = colmap_models()
    out = [struct.pack("<Q", len(rows))]
    for cid, model, w, h, params in rows:
        out.append(_BIN_HEAD.pack(cid, models.index(model), w, h) + struct.pack(f"<{len(params)}d", *params))
    write_bytes(path, b"".join(out))


# --- mrcal .cameramodel ---

# mrcal's lens models that are camgeom models (same coefficients, same order)
_MRCAL_MODELS = {
    "LENSMODEL_PINHOLE": "PINHOLE",
    "LENSMODEL_OPENCV4": "OPENCV",
    "LENSMODEL_OPENCV5": "OPENCV5",
    "LENSMODEL_OPENCV8": "FULL_OPENCV",
    "LENSMODEL_OPENCV12": "OPENCV12",
    "LENSMODEL_LONLAT": "LONLAT",
    "LENSMODEL_LATLON": "LATLON",
    "LENSMODEL_STEREOGRAPHIC": "STEREOGRAPHIC",
}


def read_mrcal(path: str | Path) -> CameraFile:
    """Read mrcal's ``.cameramodel`` (a Python dict literal: lensmodel, intrinsics, extrinsics
    rt_fromref, imagersize); other keys (valid_intrinsics_region, optimization_inputs) are
    ignored."""
    text = read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES)
    try:
        d = ast.literal_eval(text)
    except (ValueError, SyntaxError, MemoryError, RecursionError) as e:
        line = getattr(e, "lineno", None)
        raise _bad(f"{path}:{line}" if line else str(path), f"expected mrcal's .cameramodel (a dict literal): {e}") from None
    if not isinstance(d, dict):
        raise _bad(str(path), f"expected a dict, got {type(d).__name__}")
    where = lambda key: f"{path}: {key}"  # noqa: E731
    lens = d.get("lensmodel")
    if lens not in _MRCAL_MODELS:
        raise _bad(where("lensmodel"), f"expected one of the models camgeom shares with mrcal {sorted(_MRCAL_MODELS)}, got {lens!r}")
    model = _MRCAL_MODELS[lens]
    try:
        intr = _numbers(d.get("intrinsics"), "intrinsics", len(ModelCamera.param_names(model)))
        rt = _numbers(d.get("extrinsics", [0.0] * 6), "extrinsics", 6)
        size = _image_size(d.get("imagersize"))
        cam = ModelCamera(model, intr, rvec=rt[:3], T=rt[3:])
    except InvalidArgumentError as e:
        raise _bad(str(path), str(e)) from None
    return CameraFile(cam, size)


def write_mrcal(path: str | Path, cam: CameraFile | Camera) -> None:
    """Write mrcal's ``.cameramodel`` of a camera whose model mrcal has (after an exact
    conversion: a SIMPLE_RADIAL camera is LENSMODEL_OPENCV4 with k2 = p1 = p2 = 0); mrcal needs
    the image size."""
    cam = _as_file(cam)
    c = as_model_camera(cam.camera)
    if c.K[0, 1] != 0:
        raise _bad("intrinsics", f"expected zero skew for mrcal, got {c.K[0, 1]}")
    if cam.image_size is None:
        raise _bad("image_size", "expected the image size: mrcal's imagersize is required")
    by_model = {m: name for name, m in _MRCAL_MODELS.items()}
    if c.model not in by_model:
        c = _simplest(c, list(by_model), "mrcal")
    rvec = rvec_from_matrix(c.R).tolist()
    lines = [
        "{",
        f"    'lensmodel':  '{by_model[c.model]}',",
        "",
        "    # intrinsics are fx,fy,cx,cy,distortion0,distortion1,....",
        "    'intrinsics': [ " + ", ".join(repr(float(v)) for v in c.params) + ",],",
        "",
        "    # extrinsics are rt_fromref",
        "    'extrinsics': [ " + ", ".join(repr(float(v)) for v in [*rvec, *c.T]) + ",],",
        "",
        f"    'imagersize': [ {cam.image_size[0]}, {cam.image_size[1]} ]",
        "}",
    ]
    write_text(path, "\n".join(lines) + "\n")
