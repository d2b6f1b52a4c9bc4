"""A calibration report with pictures, drawn with Pillow (no plotting library needed).

``write_report(calibration, object_points_per_view, image_points_per_view, outdir)`` writes:

- ``residuals.png``: every corner's residual (observed - predicted), one colour per view;
- ``per_view_rms.png``: RMS error per view, outlier views in red, the median as a line;
- ``coverage.png``: where on the sensor the corners fell (outlier corners ringed);
- ``distortion.png``: the distortion field, arrows from ideal to distorted pixels on a grid;
- ``poses.png``: the boards in the camera frame, in a simple oblique 3-D view;
- ``camera.json`` (camgeom's camera format) and, for models OpenCV has, ``camera.yaml`` (OpenCV
  FileStorage YAML);
- ``report.md``: the parameters with their uncertainties and the per-view errors, linking the
  pictures.

Pixels: (0, 0) is the centre of the top-left pixel.
"""

from __future__ import annotations

import colorsys
import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from . import _camgeom
from ._files import save_picture, write_text
from .errors import InvalidArgumentError

__all__ = ["write_report", "camera_dict", "camera_file"]

WHITE, BLACK, GREY, RED = (255, 255, 255), (0, 0, 0), (170, 170, 170), (220, 30, 30)


def _colours(n: int) -> list[tuple[int, int, int]]:
    out = []
    for i in range(n):
        r, g, b = colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.75, 0.85)
        out.append((int(r * 255), int(g * 255), int(b * 255)))
    return out


def _font() -> ImageFont.ImageFont | ImageFont.FreeTypeFont:
    return ImageFont.load_default()


def _nice_step(span: float) -> float:
    raw = span / 5.0
    mag = 10 ** math.floor(math.log10(raw)) if raw > 0 else 1.0
    for m in (1, 2, 5, 10):
        if m * mag >= raw:
            return m * mag
    return 10 * mag


class _Axes:
    """A rectangle of the picture mapped to data coordinates, with ticks and labels."""

    def __init__(self, draw: ImageDraw.ImageDraw, box: tuple[int, int, int, int], xlim: tuple[float, float], ylim: tuple[float, float], y_down: bool = False):
        self.d, self.box, self.xlim, self.ylim, self.y_down = draw, box, xlim, ylim, y_down

    def px(self, x: float, y: float) -> tuple[float, float]:
        x0, y0, x1, y1 = self.box
        fx = (x - self.xlim[0]) / (self.xlim[1] - self.xlim[0])
        fy = (y - self.ylim[0]) / (self.ylim[1] - self.ylim[0])
        return x0 + fx * (x1 - x0), (y0 + fy * (y1 - y0)) if self.y_down else (y1 - fy * (y1 - y0))

    def frame(self, xlabel: str, ylabel: str, title: str, xticks: bool = True) -> None:
        d, f = self.d, _font()
        x0, y0, x1, y1 = self.box
        d.rectangle(self.box, outline=BLACK)
        for lim, horizontal in ((self.xlim, True), (self.ylim, False))[0 if xticks else 1 :]:
            step = _nice_step(lim[1] - lim[0])
            v = math.ceil(lim[0] / step) * step
            while v <= lim[1] + 1e-12:
                label = f"{v:g}"
                if horizontal:
                    x, _ = self.px(v, self.ylim[0])
                    d.line([(x, y1), (x, y1 + 4)], fill=BLACK)
                    d.text((x - 3 * len(label), y1 + 6), label, fill=BLACK, font=f)
                else:
                    _, y = self.px(self.xlim[0], v)
                    d.line([(x0 - 4, y), (x0, y)], fill=BLACK)
                    d.text((x0 - 8 - 6 * len(label), y - 5), label, fill=BLACK, font=f)
                v += step
        d.text(((x0 + x1) / 2 - 3 * len(xlabel), y1 + 22), xlabel, fill=BLACK, font=f)
        d.text((4, y0 - 16), ylabel, fill=BLACK, font=f)
        d.text(((x0 + x1) / 2 - 3 * len(title), 6), title, fill=BLACK, font=f)


def _residuals_png(cal, path: Path) -> None:
    res = cal.residuals
    lim = max(float(np.nanmax(np.abs(np.concatenate(res)))) * 1.05, 1e-6)
    img = Image.new("RGB", (620, 600), WHITE)
    d = ImageDraw.Draw(img)
    ax = _Axes(d, (70, 40, 590, 560), (-lim, lim), (-lim, lim), y_down=True)
    cx, cy = ax.px(0, 0)
    d.line([(70, cy), (590, cy)], fill=GREY)
    d.line([(cx, 40), (cx, 560)], fill=GREY)
    for colour, r in zip(_colours(len(res)), res):
        for x, y in r:
            u, v = ax.px(x, y)
            d.ellipse([u - 2, v - 2, u + 2, v + 2], fill=colour)
    # The corner-outlier threshold as a circle.
    t = cal.corner_threshold
    u0, v0 = ax.px(-t, -t)
    u1, v1 = ax.px(t, t)
    d.ellipse([u0, v0, u1, v1], outline=RED)
    ax.frame("x residual (px)", "y residual (px, down)", f"residuals per view (rms {cal.rms:.4f} px; red: outlier threshold)")
    save_picture(img, path)


def _per_view_png(cal, path: Path) -> None:
    rms = np.asarray(cal.per_view_rms)
    n = len(rms)
    top = float(rms.max()) * 1.15 or 1.0
    img = Image.new("RGB", (max(400, 40 * n + 120), 420), WHITE)
    d = ImageDraw.Draw(img)
    x1 = img.width - 30
    ax = _Axes(d, (70, 40, x1, 370), (0, n), (0, top))
    for i, (r, out) in enumerate(zip(rms, cal.view_outliers)):
        a = ax.px(i + 0.15, 0)
        b = ax.px(i + 0.85, r)
        d.rectangle([a[0], b[1], b[0], a[1]], fill=RED if out else (60, 110, 200))
        d.text((a[0], a[1] + 4), str(i + 1), fill=BLACK, font=_font())
    med = float(np.median(rms))
    _, y = ax.px(0, med)
    d.line([(70, y), (x1, y)], fill=GREY, width=1)
    d.rectangle(ax.box, outline=BLACK)
    ax.frame("view", "rms (px)", f"RMS error per view (grey: median {med:.4f} px; red: outlier views)", xticks=False)
    save_picture(img, path)


def _coverage_png(cal, image_points, path: Path) -> None:
    w, h = cal.image_size
    scale = min(800 / w, 600 / h)
    img = Image.new("RGB", (int(w * scale) + 100, int(h * scale) + 80), WHITE)
    d = ImageDraw.Draw(img)
    ax = _Axes(d, (70, 40, 70 + int(w * scale), 40 + int(h * scale)), (-0.5, w - 0.5), (-0.5, h - 0.5), y_down=True)
    for colour, pts, out in zip(_colours(len(image_points)), image_points, cal.corner_outliers):
        for (x, y), o in zip(np.asarray(pts), out):
            u, v = ax.px(x, y)
            d.ellipse([u - 1.5, v - 1.5, u + 1.5, v + 1.5], fill=colour)
            if o:
                d.ellipse([u - 6, v - 6, u + 6, v + 6], outline=RED, width=2)
    ax.frame("x (px)", "y (px)", "corners on the sensor (one colour per view; red rings: outlier corners)")
    save_picture(img, path)


def _distortion_png(cal, path: Path) -> None:
    K = np.asarray(cal.K)
    w, h = cal.image_size
    gu, gv = np.meshgrid(np.linspace(0, w - 1, 21), np.linspace(0, h - 1, 16))
    # the ideal (pinhole, same pixel map) pixel's ray, through the calibrated camera's own lens
    y = (gv - K[1, 2]) / K[1, 1]
    x = (gu - K[0, 2] - K[0, 1] * y) / K[0, 0]
    rays = np.stack([x.ravel(), y.ravel(), np.ones(x.size)], axis=1)
    lensed, ok = cal.camera.pixel_from_cam(rays)
    lensed[~ok] = np.stack([gu.ravel(), gv.ravel()], axis=1)[~ok]
    du, dv = lensed[:, 0].reshape(gu.shape), lensed[:, 1].reshape(gu.shape)
    disp = np.hypot(du - gu, dv - gv)
    scale = min(800 / w, 600 / h)
    img = Image.new("RGB", (int(w * scale) + 100, int(h * scale) + 80), WHITE)
    d = ImageDraw.Draw(img)
    ax = _Axes(d, (70, 40, 70 + int(w * scale), 40 + int(h * scale)), (-0.5, w - 0.5), (-0.5, h - 0.5), y_down=True)
    cell = (w - 1) / 20
    gain = 0.9 * cell / max(float(disp.max()), 1e-12)
    for u0, v0, u1, v1 in zip(gu.ravel(), gv.ravel(), du.ravel(), dv.ravel()):
        a = ax.px(u0, v0)
        b = ax.px(u0 + gain * (u1 - u0), v0 + gain * (v1 - v0))
        d.line([a, b], fill=(40, 90, 180), width=1)
        ang = math.atan2(b[1] - a[1], b[0] - a[0])
        head = min(5.0, 0.4 * math.hypot(b[0] - a[0], b[1] - a[1]))
        for s in (0.45, -0.45):
            d.line([b, (b[0] - head * math.cos(ang + s), b[1] - head * math.sin(ang + s))], fill=(40, 90, 180))
    u, v = ax.px(K[0, 2], K[1, 2])
    d.line([(u - 8, v), (u + 8, v)], fill=RED, width=2)
    d.line([(u, v - 8), (u, v + 8)], fill=RED, width=2)
    ax.frame("x (px)", "y (px)", f"distortion: ideal -> distorted, arrows x{gain:.2g} (max {disp.max():.1f} px; red: principal point)")
    save_picture(img, path)


def _poses_png(cal, object_points, path: Path) -> None:
    # Oblique view of the camera frame (X right, Y down, Z forward) from above and to the side.
    az, el = math.radians(-35), math.radians(25)
    ca, sa, ce, se = math.cos(az), math.sin(az), math.cos(el), math.sin(el)

    def view(p):
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        # Rotate about the camera's Y (down) axis, then tilt; screen x right, screen y down.
        x1, z1 = ca * x + sa * z, -sa * x + ca * z
        y1 = ce * y - se * z1
        return np.stack([x1, y1], axis=-1)

    boards = []
    for obj, R, tv in zip(object_points, cal.rotations, cal.tvecs):
        obj = np.asarray(obj, float)
        lo, hi = obj[:, :2].min(axis=0), obj[:, :2].max(axis=0)
        corners = np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])
        boards.append(corners @ R.T + np.asarray(tv))
    depth = max(float(np.max([b[:, 2].max() for b in boards])), 1e-9)
    f = 0.15 * depth
    frustum = np.array([[0, 0, 0], [-f, -0.75 * f, f], [f, -0.75 * f, f], [f, 0.75 * f, f], [-f, 0.75 * f, f]])
    pts = np.concatenate([view(b) for b in boards] + [view(frustum)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(max(hi - lo)) * 1.1
    mid = (lo + hi) / 2
    img = Image.new("RGB", (700, 640), WHITE)
    d = ImageDraw.Draw(img)
    ax = _Axes(d, (50, 40, 650, 610), (mid[0] - span / 2, mid[0] + span / 2), (mid[1] - span / 2, mid[1] + span / 2), y_down=True)
    fr = view(frustum)
    for i in (1, 2, 3, 4):
        d.line([ax.px(*fr[0]), ax.px(*fr[i])], fill=BLACK, width=2)
        d.line([ax.px(*fr[i]), ax.px(*fr[1 + i % 4])], fill=BLACK, width=2)
    for k, (colour, b) in enumerate(zip(_colours(len(boards)), boards)):
        q = view(b)
        d.polygon([ax.px(*p) for p in q], outline=colour, width=2)
        c = ax.px(*q.mean(axis=0))
        d.text(c, str(k + 1), fill=colour, font=_font())
    d.text((60, 14), f"boards in the camera frame (black: camera, Z forward; depth up to {depth:.0f} board units)", fill=BLACK, font=_font())
    save_picture(img, path)


def camera_file(cal):
    """The calibrated camera (pose the identity) with its image size."""
    from .camera_io import CameraFile

    return CameraFile(cal.camera, tuple(cal.image_size))


def camera_dict(cal) -> dict:
    """The calibrated camera in camgeom's JSON camera format (camera_io's schema), with a
    "calibration" block: RMS error, the standard deviation of each parameter, what was fixed."""
    from .camera_io import camera_to_dict

    d = camera_to_dict(camera_file(cal))
    d["calibration"] = {
        "rms_px": cal.rms,
        "std": dict(cal.std),
        "fixed": list(cal.fixed),
        "views": len(cal.per_view_rms),
    }
    return d


def _markdown(cal, files: dict[str, Path], view_names: Sequence[str] | None = None, failures: dict[str, str] | None = None) -> str:
    names = list(view_names) if view_names is not None else [str(i + 1) for i in range(len(cal.per_view_rms))]
    values = dict(zip(cal.camera.parameters(), cal.camera.parameters().values()))
    values["skew"] = float(np.asarray(cal.K)[0, 1])
    lines = [
        "# Calibration report",
        "",
        f"model {cal.model}; {len(cal.per_view_rms)} views, image {cal.image_size[0]} x {cal.image_size[1]} px, "
        f"{cal.iterations} Levenberg-Marquardt iterations.",
        "",
        f"- RMS error: {cal.rms:.5f} px; pixel error (std x, y): [{cal.pixel_error_std[0]:.5f}, {cal.pixel_error_std[1]:.5f}] px; sigma {cal.sigma:.5f} px",
        f"- outlier views: {', '.join(names[i] for i in np.flatnonzero(cal.view_outliers)) or 'none'}; outlier corners: "
        f"{int(sum(np.count_nonzero(o) for o in cal.corner_outliers))} (threshold {cal.corner_threshold:.3f} px)",
        *(
            [
                f"- **not determined by these views:** {', '.join(cal.undetermined)} (their values trade off against each other; "
                "the camera still projects the views' field, but hold some of them, `--fix`, for meaningful values)",
            ]
            if cal.undetermined
            else []
        ),
        "",
        "| parameter | value | +- 3 std | |",
        "|---|---|---|---|",
    ]
    for name in cal.parameter_names:
        note = "fixed" if name in cal.fixed else ""
        lines.append(f"| {name} | {values[name]:.6g} | {3 * cal.std[name]:.3g} | {note} |")
    lines += ["", "| view | rms (px) | outlier |", "|---|---|---|"]
    for name, r, o in zip(names, cal.per_view_rms, cal.view_outliers):
        lines.append(f"| {_cell(name)} | {r:.5f} | {'yes' if o else ''} |")
    lines.append("")
    if failures:
        lines += [f"## Images not used ({len(failures)})", "", "| image | reason |", "|---|---|"]
        lines += [f"| {_cell(name)} | {_cell(reason)} |" for name, reason in failures.items()]
        lines.append("")
    for key in ("residuals", "per_view_rms", "coverage", "distortion", "poses"):
        lines.append(f"![{key}]({files[key].name})")
    lines.append("")
    return "\n".join(lines)


def _cell(text: str) -> str:
    """Text for one cell of a Markdown table (a file name may hold a "|")."""
    return text.replace("|", "\\|").replace("\n", " ")


def write_report(
    cal: _camgeom.PlanarCalibration,
    object_points_per_view: Sequence,
    image_points_per_view: Sequence,
    outdir: str | Path,
    *,
    view_names: Sequence[str] | None = None,
    failures: dict[str, str] | None = None,
) -> dict[str, Path]:
    """Write the pictures, camera files and report.md of a planar calibration into ``outdir``
    (created if needed). Returns the paths written, by key. ``view_names`` (one per view, e.g. the
    image files) name the views in report.md (default 1..N); ``failures`` (image name -> reason)
    lists there the images that gave no view."""
    if view_names is not None and len(view_names) != len(cal.per_view_rms):
        raise InvalidArgumentError(f"view_names: expected {len(cal.per_view_rms)} names (one per view), got {len(view_names)}")
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = {k: out / f"{k}.png" for k in ("residuals", "per_view_rms", "coverage", "distortion", "poses")}
    _residuals_png(cal, files["residuals"])
    _per_view_png(cal, files["per_view_rms"])
    _coverage_png(cal, image_points_per_view, files["coverage"])
    _distortion_png(cal, files["distortion"])
    _poses_png(cal, object_points_per_view, files["poses"])
    files["camera_json"] = out / "camera.json"
    write_text(files["camera_json"], json.dumps(camera_dict(cal), indent=2, default=float) + "\n")
    from .camera_io import opencv_expressible, write_opencv_yaml

    if opencv_expressible(cal.camera):
        files["camera_yaml"] = out / "camera.yaml"
        write_opencv_yaml(files["camera_yaml"], camera_file(cal))
    files["report"] = out / "report.md"
    write_text(files["report"], _markdown(cal, files, view_names, failures))
    return files
