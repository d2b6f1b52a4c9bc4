"""Rendering: meshes, point clouds and 3D lines drawn through any camgeom camera, exactly through
its lens model (see the Rust core's ``render`` module for how).

Conventions are camgeom's: world points in float64, ``cam_from_world`` poses (P_cam = R P_world +
T), pixel (0, 0) the centre of the top-left pixel. A rendering holds by default the colour alone,
8-bit RGBA (alpha the covered fraction of each pixel): an image is what most renderings are for,
and nothing else is computed unless asked for with ``outputs`` (depth: camera-frame Z, NaN where
empty; the triangle seen at each pixel centre, -1 where none; world-frame normals) and
``color_dtype="float32"`` (colour in [0, 1]).

    import camgeom as cg
    from camgeom.rendering import render, load_mesh
    cam = cg.PinholeCamera(cg.Intrinsics(800, 800, 319.5, 239.5), distortion=[-0.3, 0.1, 0, 0, 0],
                           cam_from_world=cg.Rigid3.look_at([0, -1, -4], [0, 0, 0], [0, -1, 0]))
    out = render(cg.Mesh.sphere([0, 0, 0], 1.0), cam, (640, 480), supersample=3)
    out.image      # (480, 640, 3) uint8
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence, Union

import numpy as np
import numpy.typing as npt

from ._camgeom import LineSet, Mesh, PointSet, Renderer, Rigid3, checkerboard_corners
from .errors import InvalidArgumentError

SceneItem = Union[Mesh, PointSet, LineSet]
SceneLike = Union[SceneItem, Sequence[SceneItem]]

__all__ = [
    "Rendering",
    "render",
    "render_sequence",
    "load_mesh",
    "write_frames",
    "write_animation",
    "checkerboard_photo",
    "plane_views",
]


@dataclass(frozen=True)
class Rendering:
    """One rendered image: ``color`` (H, W, 4) RGBA, uint8 (round(255 c) of the colour c in [0,
    1]; float32 c with ``color_dtype="float32"``), ``depth`` (H, W) float32 camera Z (NaN where
    empty), ``triangle_id`` (H, W) int32 (-1 where no triangle), ``normals`` (H, W, 3) float32
    world-frame unit normals; each None where the renderer's ``outputs`` leave it out (all but
    the colour by default)."""

    color: npt.NDArray[np.float32] | npt.NDArray[np.uint8] | None
    depth: npt.NDArray[np.float32] | None
    triangle_id: npt.NDArray[np.int32] | None
    normals: npt.NDArray[np.float32] | None

    def _color(self) -> npt.NDArray[np.float32] | npt.NDArray[np.uint8]:
        if self.color is None:
            raise InvalidArgumentError("outputs: this rendering has no colour (rendered without 'color' in outputs)")
        return self.color

    @property
    def image(self) -> npt.NDArray[np.uint8]:
        """The colour as 8-bit RGB, rounded to nearest."""
        return self.rgba[..., :3]

    @property
    def rgba(self) -> npt.NDArray[np.uint8]:
        """The colour as 8-bit RGBA (alpha = coverage)."""
        c = self._color()
        return c if c.dtype == np.uint8 else _to_u8(c)

    @property
    def mask(self) -> npt.NDArray[np.bool_]:
        """Where something is drawn (alpha > 0)."""
        return self._color()[..., 3] > 0


def _to_u8(a: npt.NDArray[np.floating[Any]]) -> npt.NDArray[np.uint8]:
    return np.clip(a * np.float32(255.0) + np.float32(0.5), 0, 255).astype(np.uint8)


def _wrap(out: tuple[Any, Any, Any, Any]) -> Rendering:
    return Rendering(*out)


def render(scene: SceneLike, camera: Any, size: tuple[int, int], *, cam_from_world: Rigid3 | None = None, **options: Any) -> Rendering:
    """Draw ``scene`` (a Mesh, PointSet, LineSet or a list of them) through ``camera`` (a
    PinholeCamera, ChapterCamera, WeakPerspectiveCamera, OrthographicCamera or AffineCamera) into
    a ``size`` = (width, height) image. ``options`` are those of ``Renderer``: shading ("flat" or
    "lambert"), ambient, light, cull_back_faces, supersample, background, near, normals, outputs
    (the buffers computed; default the colour alone), color_dtype ("uint8", the default, or
    "float32")."""
    return _wrap(Renderer(camera, size, **options).render(scene, cam_from_world=cam_from_world))


def render_sequence(scene: SceneLike, camera: Any, size: tuple[int, int], poses: Iterable[Rigid3], **options: Any) -> list[Rendering]:
    """Draw ``scene`` once per ``cam_from_world`` in ``poses`` (an orbit, a fly-through), reusing
    the camera's rays."""
    r = Renderer(camera, size, **options)
    return [_wrap(r.render(scene, cam_from_world=p)) for p in poses]


def load_mesh(path: str | os.PathLike[str]) -> list[Mesh]:
    """Read an OBJ (with its MTL materials and their diffuse textures) or a PLY file (ASCII or
    binary): one Mesh per OBJ object and material. Texture images are read with Pillow; a missing
    texture file is an error naming it."""
    from .imageio import read_image

    out = []
    for mesh, tex_path in Mesh.load_file(os.fspath(path)):
        if tex_path is not None:
            if not os.path.isfile(tex_path):
                raise InvalidArgumentError(f"path: {path}: texture {tex_path} not found")
            tex = read_image(tex_path)
            if tex.dtype != np.uint8:
                tex = np.clip(tex.astype(np.float64) / max(float(tex.max()), 1.0) * 255.0 + 0.5, 0, 255).astype(np.uint8)
            mesh = mesh.with_texture(tex)
        out.append(mesh)
    return out


def _atomic(path: Path, write: Any) -> None:
    """Write through a temporary file in the same folder, then rename over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_frames(stem: str | os.PathLike[str], frames: Sequence[npt.NDArray[np.uint8]]) -> list[Path]:
    """Write ``frames`` as ``<stem>_0000.png``, ``<stem>_0001.png``...; returns the paths."""
    from .imageio import write_image

    base = Path(stem)
    paths = []
    for i, f in enumerate(frames):
        p = base.with_name(f"{base.name}_{i:04d}.png")
        _atomic(p, lambda t, f=f: write_image(t, f))
        paths.append(p)
    return paths


def write_animation(path: str | os.PathLike[str], frames: Sequence[npt.NDArray[np.uint8]], *, fps: float = 12.0) -> Path:
    """An animated GIF (Pillow) or, for a .mp4 path, an MP4 (needs the ``imageio`` and
    ``imageio-ffmpeg`` packages; InvalidArgumentError naming them otherwise)."""
    p = Path(path)
    if not frames:
        raise InvalidArgumentError("frames: expected at least one frame")
    if not (0 < fps <= 240):
        raise InvalidArgumentError(f"fps: expected a rate in (0, 240], got {fps}")
    if p.suffix.lower() == ".gif":
        from PIL import Image

        ims = [Image.fromarray(np.ascontiguousarray(f)) for f in frames]

        def save(t: str) -> None:
            ims[0].save(t, format="GIF", save_all=True, append_images=ims[1:], duration=int(round(1000 / fps)), loop=0)

        _atomic(p, save)
        return p
    if p.suffix.lower() == ".mp4":
        try:
            import imageio.v2 as iio  # type: ignore[import-not-found]
            import imageio_ffmpeg  # type: ignore[import-not-found]  # noqa: F401
        except ImportError:
            raise InvalidArgumentError("path: writing MP4 needs the imageio and imageio-ffmpeg packages; write a .gif instead") from None

        def save_mp4(t: str) -> None:
            with iio.get_writer(t, format="FFMPEG", fps=fps, macro_block_size=1) as w:
                for f in frames:
                    w.append_data(np.ascontiguousarray(f))

        _atomic(p, save_mp4)
        return p
    raise InvalidArgumentError(f"path: expected a .gif or .mp4 animation file, got {str(path)!r}")


def checkerboard_photo(
    camera: Any,
    size: tuple[int, int],
    squares: tuple[int, int],
    square: float,
    *,
    R: npt.ArrayLike | None = None,
    T: npt.ArrayLike | None = None,
    margin: float | None = None,
    supersample: int = 3,
    background: float = 0.5,
) -> tuple[npt.NDArray[np.uint8], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """A synthetic photograph of a checkerboard through ``camera`` (any lens) with its known
    corners: returns (gray image (H, W) uint8, inner-corner pixels (N, 2), visible (N,)). The
    board has ``squares`` = (nx, ny) squares of side ``square`` (inner corners (nx - 1) x (ny - 1)
    at board points (i square, j square, 0), row by row), a white border ``margin`` wide (default
    one square), and lies on the plane Z = 0 of world_from_board = (R, T). A corner is visible
    where the camera projects it inside the image and the board there faces the camera."""
    m = square if margin is None else margin
    board = Mesh.checkerboard(squares, square, margin=m, R=R, T=T)
    # Float colour: the grey is the mean of the supersampled RGB, rounded once.
    out = render(
        board,
        camera,
        size,
        shading="flat",
        supersample=supersample,
        background=(background,) * 3,
        outputs=("color", "triangle_id"),
        color_dtype="float32",
    )
    corners = checkerboard_corners(squares, square, R=R, T=T)
    px, ok = camera.project(corners)
    w, h = size
    inside = ok & (px[:, 0] >= 0) & (px[:, 1] >= 0) & (px[:, 0] <= w - 1) & (px[:, 1] <= h - 1)
    ix = np.clip(np.round(px[:, 0]).astype(int), 0, w - 1)
    iy = np.clip(np.round(px[:, 1]).astype(int), 0, h - 1)
    visible = inside & (out.triangle_id[iy, ix] >= 0)
    gray = _to_u8(out._color()[..., :3].mean(axis=2))
    return gray, np.where(visible[:, None], px, np.nan), visible


def plane_views(
    texture: npt.NDArray[np.uint8],
    plane_size: tuple[float, float],
    cameras: Sequence[Any],
    size: tuple[int, int],
    *,
    supersample: int = 1,
) -> tuple[list[npt.NDArray[np.uint8]], list[npt.NDArray[np.bool_]], list[npt.NDArray[np.float64]]]:
    """Views of a textured plane with known homographies: the texture on plane Z = 0 over
    [0, w] x [0, h] (``plane_size``; texel (i, j) centred on ((i + 0.5) w / W, (j + 0.5) h / H)),
    seen by each of ``cameras`` (pinhole cameras without a lens, so that views are related by
    homographies). Returns (images, masks, image_from_texture homographies): pixel ~ H (x_tex,
    y_tex, 1) for texel coordinates ((0, 0) the centre of the top-left texel); the homography
    from view i to view j is H_j inv(H_i)."""
    from ._camgeom import image_from_plane

    plane = Mesh.textured_plane(texture, plane_size)
    th, tw = texture.shape[:2]
    # plane (a, b) = ((x + 0.5) w / W, (y + 0.5) h / H) for texel coordinates (x, y).
    plane_from_tex = np.array([[plane_size[0] / tw, 0, 0.5 * plane_size[0] / tw], [0, plane_size[1] / th, 0.5 * plane_size[1] / th], [0, 0, 1.0]])
    images, masks, homs = [], [], []
    for cam in cameras:
        out = render(plane, cam, size, shading="flat", supersample=supersample)
        images.append(out.image if texture.ndim == 3 and texture.shape[2] >= 3 else out.image[..., 0])
        masks.append(out.mask)
        H = image_from_plane(cam, [0.0, 0.0, 1.0], 0.0) @ plane_from_tex
        homs.append(H / H[2, 2])
    return images, masks, homs
