"""Camera files: camgeom's JSON, OpenCV's calibration YAML, COLMAP's cameras.txt.

Only parsing and formatting live here; every camera is built by (and validated in) the Rust core.
Pixel coordinates inside camgeom put (0, 0) at the centre of the top-left pixel. OpenCV does the
same; COLMAP puts (0.5, 0.5) there, so its principal point is shifted: c_camgeom = c_colmap - 0.5.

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
  physical image plane, and then "pixel_size_mm" (s_x, s_y) is required.

OpenCV's YAML and COLMAP's cameras.txt hold intrinsics only: writing a camera with a pose other
than the identity is refused unless ``drop_pose=True``.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Union

import numpy as np

from ._camgeom import Camera as ModelCamera
from ._camgeom import ChapterCamera, Distortion, Intrinsics, PinholeCamera
from ._files import read_text, write_text
from .errors import InvalidArgumentError

#: Camera files are small; a larger file (or a link to /dev/zero) is refused before it is read.
MAX_CAMERA_FILE_BYTES = 16 * 1024 * 1024

Camera = Union[ModelCamera, PinholeCamera, ChapterCamera]
FORMATS = ("json", "opencv-yaml", "colmap")


@dataclass(frozen=True)
class CameraFile:
    """A camera read from a file, with the image size if the file gives one."""

    camera: Camera
    image_size: tuple[int, int] | None = None


def _bad(arg: str, msg: str) -> InvalidArgumentError:
    return InvalidArgumentError(f"{arg}: {msg}")


def detect_format(path: str | Path) -> str:
    """The format of a camera file from its name: .json, .yaml/.yml, or .txt (COLMAP)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".json":
        return "json"
    if suffix in (".yaml", ".yml"):
        return "opencv-yaml"
    if suffix == ".txt":
        return "colmap"
    raise _bad("path", f"expected a .json, .yaml/.yml or .txt (COLMAP) camera file, got {str(path)!r}")


def read_camera(path: str | Path, *, format: str | None = None, camera_id: int | None = None) -> CameraFile:
    """Read a camera file of any supported format (from its extension unless ``format`` is given).
    For COLMAP files with several cameras, ``camera_id`` picks one (default: the first)."""
    fmt = format or detect_format(path)
    if fmt == "json":
        return read_json(path)
    if fmt == "opencv-yaml":
        return read_opencv_yaml(path)
    if fmt == "colmap":
        cams = read_colmap_cameras(path)
        if camera_id is None:
            return next(iter(cams.values()))
        if camera_id not in cams:
            raise _bad("camera_id", f"expected one of {sorted(cams)}, got {camera_id}")
        return cams[camera_id]
    raise _bad("format", f"expected one of {FORMATS}, got {fmt!r}")


def write_camera(path: str | Path, cam: CameraFile, *, format: str | None = None, drop_pose: bool = False) -> None:
    """Write a camera file of any supported format (from its extension unless ``format`` is given)."""
    fmt = format or detect_format(path)
    if fmt == "json":
        write_json(path, cam)
    elif fmt == "opencv-yaml":
        write_opencv_yaml(path, cam, drop_pose=drop_pose)
    elif fmt == "colmap":
        write_colmap_cameras(path, {1: cam}, drop_pose=drop_pose)
    else:
        raise _bad("format", f"expected one of {FORMATS}, got {fmt!r}")


# --- camgeom JSON ---


# OpenCV's coefficient list of the Brown-Conrady models: (number of them, their places)
_OPENCV_LAYOUT = {"SIMPLE_PINHOLE": (0, []), "PINHOLE": (0, []), "SIMPLE_RADIAL": (4, [0]), "RADIAL": (4, [0, 1]),
                  "OPENCV": (4, [0, 1, 2, 3]), "OPENCV5": (5, list(range(5))), "FULL_OPENCV": (8, list(range(8))),
                  "OPENCV12": (12, list(range(12))), "OPENCV14": (14, list(range(14)))}


def opencv_expressible(c) -> bool:
    """Can cv2.calibrateCamera's K and distortion vector express this camera?"""
    return not isinstance(c, ModelCamera) or c.model in _OPENCV_LAYOUT


def _pinhole_of(c: ModelCamera) -> PinholeCamera:
    """The PinholeCamera (K and OpenCV's coefficients) of a Brown-Conrady model's camera."""
    if c.model not in _OPENCV_LAYOUT:
        raise _bad("camera", f"the {c.model} model has no OpenCV camera matrix + distortion form")
    n, places = _OPENCV_LAYOUT[c.model]
    names = ModelCamera.param_names(c.model)
    coeffs = list(c.params[len(names) - len(places):])
    d = [0.0] * n
    for i, v in zip(places, coeffs):
        d[i] = float(v)
    dist = Distortion.brown_conrady(d) if n else Distortion.none()
    return PinholeCamera(Intrinsics.from_matrix(c.K), distortion=dist, R=c.R, T=c.T)


def camera_to_dict(cam: CameraFile) -> dict:
    """The JSON object (schema above) of a camera."""
    c = cam.camera
    if isinstance(c, ModelCamera):
        return {"format": "camgeom-camera", "version": 1, "convention": "standard",
                "image_size": list(cam.image_size) if cam.image_size else None,
                "model": c.model, "params": c.params.tolist(), "skew": float(c.K[0, 1]),
                "cam_from_world": {"R": c.R.tolist(), "T": c.T.tolist()}}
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
        d["distortion"] = ({"model": "none", "coefficients": []} if radial is None
                           else {"model": "chapter_radial", "coefficients": list(radial)})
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
    """A camera from its JSON object (schema above); malformed objects raise InvalidArgumentError."""
    if _get(d, "format", "camera") != "camgeom-camera" or d.get("version") != 1:
        raise _bad("format", f"expected format 'camgeom-camera' version 1, got {d.get('format')!r} {d.get('version')!r}")
    if "model" in d:
        pose = _get(d, "cam_from_world", "camera")
        size = d.get("image_size")
        cam_m = ModelCamera(str(d["model"]), list(_get(d, "params", "camera")), R=_get(pose, "R", "cam_from_world"),
                            T=_get(pose, "T", "cam_from_world"), skew=float(d.get("skew", 0.0)))
        return CameraFile(cam_m, _image_size(size) if size is not None else None)
    k = _get(d, "intrinsics", "camera")
    try:
        intr = Intrinsics(float(_get(k, "fx", "intrinsics")), float(_get(k, "fy", "intrinsics")),
                          float(_get(k, "cx", "intrinsics")), float(_get(k, "cy", "intrinsics")),
                          skew=float(k.get("skew", 0.0)))
    except (TypeError, ValueError) as e:
        if isinstance(e, InvalidArgumentError):
            raise
        raise _bad("intrinsics", f"expected numbers, got {k!r}") from None
    dist = _get(d, "distortion", "camera")
    model, coeffs = _get(dist, "model", "distortion"), list(_get(dist, "coefficients", "distortion"))
    pose = _get(d, "cam_from_world", "camera")
    R, T = _get(pose, "R", "cam_from_world"), _get(pose, "T", "cam_from_world")
    size = d.get("image_size")
    image_size = _image_size(size) if size is not None else None
    convention = _get(d, "convention", "camera")
    if convention == "chapter":
        if model == "none":
            cam: Camera = ChapterCamera(intr, R=R, T=T)
        elif model == "chapter_radial":
            cam = ChapterCamera(intr, R=R, T=T, radial=coeffs, pixel_size_mm=d.get("pixel_size_mm"))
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
            distortion = Distortion.chapter_radial(float(coeffs[0]), float(coeffs[1]))
        else:
            raise _bad("distortion", f"expected 'none', 'brown_conrady' or 'chapter_radial', got {model!r}")
        cam = PinholeCamera(intr, distortion=distortion, R=R, T=T)
    else:
        raise _bad("convention", f"expected 'standard' or 'chapter', got {convention!r}")
    return CameraFile(cam, image_size)


def _image_size(size) -> tuple[int, int]:
    if (not isinstance(size, (list, tuple)) or len(size) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in size)):
        raise _bad("image_size", f"expected [width, height] as positive integers, got {size!r}")
    return (size[0], size[1])


def read_json(path: str | Path) -> CameraFile:
    """Read camgeom's JSON camera file."""
    try:
        d = json.loads(read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES))
    except json.JSONDecodeError as e:
        raise _bad("path", f"expected a JSON camera file, {path}: {e}") from None
    except RecursionError:
        raise _bad("path", f"{path}: nested too deeply to be a camera file") from None
    return camera_from_dict(d)


def write_json(path: str | Path, cam: CameraFile) -> None:
    """Write camgeom's JSON camera file (floats written with full round-trip precision)."""
    write_text(path, json.dumps(camera_to_dict(cam), indent=2) + "\n")


# --- OpenCV calibration YAML (cv2.FileStorage) ---


def _standard_intrinsic_only(cam: CameraFile, drop_pose: bool, fmt: str) -> PinholeCamera:
    c = cam.camera
    if isinstance(c, ChapterCamera):
        c = c.to_standard()
    if isinstance(c, ModelCamera):
        c = _pinhole_of(c)
    if not drop_pose and not (np.array_equal(c.R, np.eye(3)) and not c.T.any()):
        raise _bad("camera", f"{fmt} holds intrinsics only; pass drop_pose=True to write this posed camera without its pose")
    if c.distortion.model == "chapter_radial":
        raise _bad("distortion", f"expected no distortion or Brown-Conrady for {fmt}, got the chapter's radial model")
    return c


def _fmt(v: float) -> str:
    if v == 0:
        return "0."
    s = repr(float(v))
    return s if ("." in s or "e" in s or "n" in s) else s + "."


def write_opencv_yaml(path: str | Path, cam: CameraFile, *, drop_pose: bool = False) -> None:
    """Write OpenCV's calibration YAML: image_width, image_height (if known), camera_matrix and
    distortion_coefficients (n x 1), as cv2.FileStorage writes and reads them."""
    c = _standard_intrinsic_only(cam, drop_pose, "OpenCV YAML")
    lines = ["%YAML:1.0", "---"]
    if cam.image_size:
        lines += [f"image_width: {cam.image_size[0]}", f"image_height: {cam.image_size[1]}"]

    def matrix(name, values, rows, cols):
        lines.extend([f"{name}: !!opencv-matrix", f"   rows: {rows}", f"   cols: {cols}", "   dt: d",
                      "   data: [ " + ", ".join(_fmt(v) for v in values) + " ]"])

    matrix("camera_matrix", c.intrinsics.K.ravel(), 3, 3)
    coeffs = c.distortion.coefficients
    if len(coeffs):
        matrix("distortion_coefficients", coeffs, len(coeffs), 1)
    write_text(path, "\n".join(lines) + "\n")


_MATRIX_FIELD = re.compile(r"^\s+(rows|cols|dt|data)\s*:\s*(.*)$")


def _parse_opencv_yaml(text: str) -> dict:
    """The top-level scalars and !!opencv-matrix entries of a cv2.FileStorage YAML file."""
    out: dict = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        line = lines[i]
        i += 1
        if not line.strip() or line.startswith(("%", "---", "#")) or line.startswith((" ", "\t")):
            continue
        key, _, value = line.partition(":")
        value = value.strip()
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
            try:
                rows, cols = int(fields["rows"]), int(fields["cols"])
                data = [float(v) for v in fields["data"].strip().strip("[]").replace(",", " ").split()]
            except (KeyError, ValueError):
                raise _bad(key.strip(), f"expected an !!opencv-matrix with rows, cols and data, got {fields!r}") from None
            if len(data) != rows * cols:
                raise _bad(key.strip(), f"expected {rows} x {cols} values, got {len(data)}")
            out[key.strip()] = np.array(data).reshape(rows, cols)
        else:
            out[key.strip()] = value
    return out


def read_opencv_yaml(path: str | Path) -> CameraFile:
    """Read OpenCV's calibration YAML (camera_matrix, distortion_coefficients with 4, 5 or 8
    values or absent, image_width/image_height if present)."""
    d = _parse_opencv_yaml(read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES))
    if "camera_matrix" not in d:
        raise _bad("camera_matrix", f"expected a camera_matrix entry in {path}")
    intr = Intrinsics.from_matrix(d["camera_matrix"])
    coeffs = d.get("distortion_coefficients")
    distortion = Distortion.none() if coeffs is None else Distortion.brown_conrady(coeffs.ravel())
    size = None
    if "image_width" in d and "image_height" in d:
        try:
            size = _image_size([int(d["image_width"]), int(d["image_height"])])
        except ValueError:
            raise _bad("image_width", f"expected integers, got {d['image_width']!r}, {d['image_height']!r}") from None
    return CameraFile(PinholeCamera(intr, distortion=distortion), size)


# --- COLMAP cameras.txt ---

# model -> parameter names, in COLMAP's order
COLMAP_MODELS = {
    "SIMPLE_PINHOLE": ("f", "cx", "cy"),
    "PINHOLE": ("fx", "fy", "cx", "cy"),
    "SIMPLE_RADIAL": ("f", "cx", "cy", "k"),
    "RADIAL": ("f", "cx", "cy", "k1", "k2"),
    "OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"),
    "FULL_OPENCV": ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6"),
}


def _colmap_camera(model: str, width: int, height: int, params: list[float]) -> CameraFile:
    names = COLMAP_MODELS[model]
    p = dict(zip(names, params))
    fx, fy = (p["f"], p["f"]) if "f" in p else (p["fx"], p["fy"])
    # COLMAP's (0.5, 0.5) is the centre of the top-left pixel; camgeom's is (0, 0)
    intr = Intrinsics(fx, fy, p["cx"] - 0.5, p["cy"] - 0.5)
    if model in ("SIMPLE_PINHOLE", "PINHOLE"):
        dist = Distortion.none()
    elif model == "SIMPLE_RADIAL":
        dist = Distortion.brown_conrady([p["k"], 0.0, 0.0, 0.0])
    elif model == "RADIAL":
        dist = Distortion.brown_conrady([p["k1"], p["k2"], 0.0, 0.0])
    else:
        dist = Distortion.brown_conrady(params[4:])
    return CameraFile(PinholeCamera(intr, distortion=dist), _image_size([width, height]))


def read_colmap_cameras(path: str | Path) -> dict[int, CameraFile]:
    """Read COLMAP's cameras.txt: {camera_id: CameraFile}. Models SIMPLE_PINHOLE, PINHOLE,
    SIMPLE_RADIAL, RADIAL, OPENCV, FULL_OPENCV; principal points are shifted by -0.5 px."""
    cams: dict[int, CameraFile] = {}
    for n, line in enumerate(read_text(path, max_bytes=MAX_CAMERA_FILE_BYTES).splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        where = f"{path}:{n}"
        if len(parts) < 4:
            raise _bad("cameras.txt", f"expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[] at {where}, got {line!r}")
        model = parts[1]
        if model not in COLMAP_MODELS:
            raise _bad("cameras.txt", f"expected a model among {sorted(COLMAP_MODELS)} at {where}, got {model!r}")
        try:
            cid, width, height = int(parts[0]), int(parts[2]), int(parts[3])
            params = [float(v) for v in parts[4:]]
        except ValueError:
            raise _bad("cameras.txt", f"expected integers and numbers at {where}, got {line!r}") from None
        if len(params) != len(COLMAP_MODELS[model]):
            raise _bad("cameras.txt", f"expected {len(COLMAP_MODELS[model])} parameters for {model} at {where}, got {len(params)}")
        cams[cid] = _colmap_camera(model, width, height, params)
    if not cams:
        raise _bad("cameras.txt", f"expected at least one camera in {path}")
    return cams


def colmap_model(cam: PinholeCamera) -> tuple[str, list[float]]:
    """The simplest COLMAP model that represents ``cam`` exactly, with its parameters (principal
    point shifted by +0.5 px to COLMAP's convention)."""
    k = cam.intrinsics
    if k.skew != 0:
        raise _bad("intrinsics", f"expected zero skew for COLMAP, got {k.skew}")
    cx, cy = k.cx + 0.5, k.cy + 0.5
    c = list(cam.distortion.coefficients) + [0.0] * (8 - len(cam.distortion.coefficients))
    model = cam.distortion.model
    if model == "none":
        return "PINHOLE", [k.fx, k.fy, cx, cy]
    if model != "brown_conrady":
        raise _bad("distortion", "expected no distortion or Brown-Conrady for COLMAP, got the chapter's radial model")
    k1, k2, p1, p2, k3, k4, k5, k6 = c
    if k.fx == k.fy and p1 == p2 == k3 == k4 == k5 == k6 == 0:
        return ("SIMPLE_RADIAL", [k.fx, cx, cy, k1]) if k2 == 0 else ("RADIAL", [k.fx, cx, cy, k1, k2])
    if k3 == k4 == k5 == k6 == 0:
        return "OPENCV", [k.fx, k.fy, cx, cy, k1, k2, p1, p2]
    return "FULL_OPENCV", [k.fx, k.fy, cx, cy, *c]


def write_colmap_cameras(path: str | Path, cams: dict[int, CameraFile], *, drop_pose: bool = False) -> None:
    """Write COLMAP's cameras.txt; every camera needs its image size."""
    lines = ["# Camera list with one line of data per camera:",
             "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]",
             f"# Number of cameras: {len(cams)}"]
    for cid, cam in cams.items():
        c = _standard_intrinsic_only(cam, drop_pose, "COLMAP's cameras.txt")
        if cam.image_size is None:
            raise _bad("image_size", f"expected the image size of camera {cid}: COLMAP requires it")
        model, params = colmap_model(c)
        lines.append(" ".join([str(cid), model, str(cam.image_size[0]), str(cam.image_size[1])]
                              + [repr(float(v)) for v in params]))
    write_text(path, "\n".join(lines) + "\n")

