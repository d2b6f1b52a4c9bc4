"""Stitching N photographs: correspondences in, an alignment out (to a file others read back), and
a picture of the match graph.

The steps (``camgeom mosaic`` runs them in turn):

1. correspondences between pairs of images: ``match_pairs(images)`` from the images alone (SIFT
   features, nearest-neighbour matching with the ratio test), or ``read_matches(path, names)``
   from a CSV;
2. ``camgeom.align_images``: verification, match graph, reference, bundle adjustment;
3. ``save_alignment`` / ``load_alignment``: the homographies (or rotations and focal length)
   with the images' names, as JSON;
4. ``camgeom.mosaic`` or ``camgeom.mosaic_rotations``; ``draw_match_graph`` for the picture.

Conventions as everywhere in camgeom: pixels with (0, 0) the centre of the top-left pixel,
``ref_from_image`` maps image pixels to reference pixels (x_ref ~ H x), ``cam_from_world``
rotations with the world frame the reference camera's.
"""

from __future__ import annotations

import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import numpy.typing as npt

from ._files import read_text, save_picture, write_text
from .errors import InvalidArgumentError

__all__ = [
    "Alignment",
    "candidate_pairs",
    "screen_pairs",
    "match_pairs",
    "read_matches",
    "save_alignment",
    "load_alignment",
    "alignment_from_result",
    "describe_left_out",
    "draw_match_graph",
]

FORMAT = "camgeom.alignment"
MATCH_COLUMNS = ("image_a", "image_b", "x_a", "y_a", "x_b", "y_b")

Match = tuple[int, int, npt.NDArray[np.float64], npt.NDArray[np.float64]]


#: Sets up to this many images are matched pair by pair; larger ones along their file order.
ALL_PAIRS_UP_TO = 20
#: Along the file order, each image is matched with this many that follow it.
ORDER_WINDOW = 4
#: A pair with fewer matches cannot give a homography (4 points) with any check left over.
MIN_PAIR_MATCHES = 8
#: With more candidate pairs than this many per image, the pairs are screened first (see
#: ``screen_pairs``).
SCREEN_ABOVE = 2
#: Screening matches each image's this many strongest features with the other images'.
SCREEN_FEATURES = 200
#: A pair passes the screen with at least this many matches of its strongest features (pairs
#: found verified on the test scenes had 8 or more; pairs that do not overlap reach up to
#: about 30 by chance on 200 features, hence also ``SCREEN_PARTNERS``)...
SCREEN_MATCHES = 6
#: ... and when it is among the this many best-scoring pairs of one of its two images: a
#: sweep or a turn overlaps with a few neighbours on each side, and the pairs matched in full
#: grow as the images, not as their square.
SCREEN_PARTNERS = 6


def candidate_pairs(n: int, window: int | None = None) -> list[tuple[int, int]]:
    """The pairs of images worth matching: all of them for small sets (``n`` up to
    ``ALL_PAIRS_UP_TO``), otherwise each image with the ``window`` (default ``ORDER_WINDOW``)
    images after it in file order (a sweep of an aerial survey, a turn of a panorama: neighbours
    in time overlap), the last with the first (a closed turn)."""
    if window is None:
        if n <= ALL_PAIRS_UP_TO:
            return [(i, j) for i in range(n) for j in range(i + 1, n)]
        window = ORDER_WINDOW
    if window < 1:
        raise InvalidArgumentError(f"window: expected at least 1 image, got {window}")
    pairs = {(i, j) for i in range(n) for j in range(i + 1, min(n, i + window + 1))}
    if n > 2:
        pairs.add((0, n - 1))
    return sorted(pairs)


def screen_pairs(features: Sequence[Any], pairs: Sequence[tuple[int, int]], *, ratio: float | None = None, threads: int | None = None) -> list[tuple[int, int]]:
    """The pairs among ``pairs`` worth matching in full, a cheap global look at each: its images'
    ``SCREEN_FEATURES`` strongest features (by SIFT response) are matched
    (``camgeom.match_features``, ratio test, about (SCREEN_FEATURES / features)^2 of a full
    match's work), and a pair is kept when it has at least ``SCREEN_MATCHES`` such matches and
    is among the ``SCREEN_PARTNERS`` best-scoring pairs of one of its images. In input order."""
    from . import match_features

    strongest = []
    for f in features:
        order = np.argsort(-f.keypoints[:, 4], kind="stable")[:SCREEN_FEATURES]
        strongest.append(np.ascontiguousarray(f.descriptors[order]))
    score = {}
    for i, j in pairs:
        enough = len(strongest[i]) >= 2 and len(strongest[j]) >= 2
        score[(i, j)] = len(match_features(strongest[i], strongest[j], ratio=ratio, threads=threads)) if enough else 0
    best: set[tuple[int, int]] = set()
    for v in {k for p in pairs for k in p}:
        mine = sorted((p for p in pairs if v in p), key=lambda p: -score[p])
        best.update(mine[:SCREEN_PARTNERS])
    return [p for p in pairs if score[p] >= SCREEN_MATCHES and p in best]


def match_pairs(
    images: Sequence[npt.ArrayLike],
    *,
    pairs: Sequence[tuple[int, int]] | None = None,
    window: int | None = None,
    max_features: int | None = None,
    upsample: bool | None = None,
    screen: bool | None = None,
    ratio: float | None = None,
    threads: int | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> list[Match]:
    """Correspondences between pairs of images from the images alone: SIFT features in each
    (``camgeom.detect_features``; ``upsample=False`` leaves out SIFT's upsampled octave: a
    third of the keypoints, detected about 3x and matched about 5x faster, at some cost in
    accuracy: graf img1-img4 land within 1.57 px instead of 1.43), then each candidate pair's descriptors matched
    (``camgeom.match_features``: nearest neighbour with the ratio test). The matches are not
    verified here: ``camgeom.align_images`` fits and checks each pair's homography.

    ``pairs``: the pairs (i, j) to match; by default ``candidate_pairs(len(images), window)``.
    ``screen``: screen the pairs first (``screen_pairs``); by default when there are more than
    ``SCREEN_ABOVE`` candidate pairs per image. ``progress(done, total, stage)`` is called after
    each image ('features') and each pair ('match'). Returns (i, j, points_i, points_j) for every
    pair with at least ``MIN_PAIR_MATCHES`` matches, i < j, points in pixels ((0, 0) = centre of
    the top-left pixel).
    """
    from . import detect_features, match_features

    n = len(images)
    if n < 2:
        raise InvalidArgumentError(f"images: expected at least 2 images to match, got {n}")
    todo = candidate_pairs(n, window) if pairs is None else [(int(i), int(j)) for i, j in pairs]
    for i, j in todo:
        if not (0 <= i < n and 0 <= j < n) or i == j:
            raise InvalidArgumentError(f"pairs: expected pairs of distinct image indices below {n}, got ({i}, {j})")
    features = []
    for k, im in enumerate(images):
        features.append(detect_features(im, max_features=max_features, upsample=upsample, threads=threads))
        if progress:
            progress(k + 1, n, "features")
    if screen is None:
        screen = len(todo) > SCREEN_ABOVE * n
    if screen:
        todo = screen_pairs(features, todo, ratio=ratio, threads=threads)
    out: list[Match] = []
    for done, (i, j) in enumerate(todo, 1):
        a, b = (i, j) if i < j else (j, i)
        m = match_features(features[a], features[b], ratio=ratio, threads=threads)
        if len(m) >= MIN_PAIR_MATCHES:
            idx = m.indices
            out.append((a, b, features[a].points[idx[:, 0]], features[b].points[idx[:, 1]]))
        if progress:
            progress(done, len(todo), "match")
    return out


def read_matches(path: str | os.PathLike[str], names: Sequence[str]) -> list[Match]:
    """Correspondences from a CSV with the header ``image_a,image_b,x_a,y_a,x_b,y_b`` (any column
    order, other columns ignored): one row per matched pixel pair, images named as in ``names``
    (file names, or their stems) or by 0-based index. Returns one (i, j, points_i, points_j) per
    pair of images, i < j, in order of first appearance."""
    keys: dict[str, int] = {}
    for k, n in enumerate(names):
        for key in {n, Path(n).name, Path(n).stem}:
            keys.setdefault(key, k)

    def index(token: str, row: int) -> int:
        t = token.strip()
        if t in keys:
            return keys[t]
        if t.isdigit() and int(t) < len(names):
            return int(t)
        raise InvalidArgumentError(f"matches: {path}: row {row}: {t!r} is none of the images ({', '.join(Path(n).name for n in names)})")

    pairs: dict[tuple[int, int], tuple[list[list[float]], list[list[float]]]] = {}
    with io.StringIO(read_text(path), newline="") as f:
        header = [h.strip() for h in f.readline().strip().split(",")]
        missing = [c for c in MATCH_COLUMNS if c not in header]
        if missing:
            raise InvalidArgumentError(f"matches: {path}: expected a header with columns {','.join(MATCH_COLUMNS)}; missing {', '.join(missing)}")
        cols = [header.index(c) for c in MATCH_COLUMNS]
        for row, line in enumerate(f, start=2):
            if not line.strip():
                continue
            cells = line.rstrip("\n").split(",")
            if len(cells) < len(header):
                raise InvalidArgumentError(f"matches: {path}: row {row}: expected {len(header)} columns, got {len(cells)}")
            a, b = index(cells[cols[0]], row), index(cells[cols[1]], row)
            if a == b:
                raise InvalidArgumentError(f"matches: {path}: row {row}: an image matched with itself")
            try:
                xa, ya, xb, yb = (float(cells[c]) for c in cols[2:])
            except ValueError:
                raise InvalidArgumentError(f"matches: {path}: row {row}: expected numbers for the coordinates") from None
            if not all(math.isfinite(v) for v in (xa, ya, xb, yb)):
                raise InvalidArgumentError(f"matches: {path}: row {row}: expected finite coordinates")
            if a > b:
                a, b, xa, ya, xb, yb = b, a, xb, yb, xa, ya
            pa, pb = pairs.setdefault((a, b), ([], []))
            pa.append([xa, ya])
            pb.append([xb, yb])
    return [(a, b, np.asarray(pa, np.float64), np.asarray(pb, np.float64)) for (a, b), (pa, pb) in pairs.items()]


@dataclass
class Alignment:
    """An alignment with the images' names: what ``save_alignment`` writes.

    ``ref_from_image[k]`` is None for images left out; ``cam_from_world``, ``intrinsics`` and
    ``focal`` are set for a rotating camera ('rotation' motion) only.
    """

    motion: str
    names: list[str]
    sizes: list[tuple[int, int]]
    reference: int
    ref_from_image: list[npt.NDArray[np.float64] | None]
    cam_from_world: list[npt.NDArray[np.float64] | None] = field(default_factory=list)
    intrinsics: list[npt.NDArray[np.float64] | None] = field(default_factory=list)
    focal: float | None = None
    left_out: list[tuple[int, str, list[int]]] = field(default_factory=list)
    rms: float | None = None

    def index(self, name: str) -> int:
        """The image named ``name`` (a file name, its stem, or a 0-based index)."""
        for k, n in enumerate(self.names):
            if name in (n, Path(n).name, Path(n).stem):
                return k
        if name.isdigit() and int(name) < len(self.names):
            return int(name)
        raise InvalidArgumentError(f"alignment: no image {name!r} (images: {', '.join(self.names)})")

    def homography(self, name: str) -> npt.NDArray[np.float64]:
        """``ref_from_image`` of the image named ``name``."""
        k = self.index(name)
        h = self.ref_from_image[k]
        if h is None:
            raise InvalidArgumentError(f"alignment: image {self.names[k]} was left out of the alignment ({self.reason(k)})")
        return h

    def reason(self, k: int) -> str:
        for i, why, _ in self.left_out:
            if i == k:
                return why
        return "aligned"


def alignment_from_result(res: Any, names: Sequence[str], sizes: Sequence[tuple[int, int]]) -> Alignment:
    """An ``Alignment`` from ``camgeom.align_images``'s result and the images' names and sizes."""
    aligned = list(res.aligned)
    hs = [np.array(res.ref_from_image[k]) if aligned[k] else None for k in range(len(names))]
    a = Alignment(
        motion=res.motion,
        names=list(names),
        sizes=[tuple(s) for s in sizes],  # type: ignore[misc]
        reference=res.reference,
        ref_from_image=hs,
        left_out=[(k, why, list(group)) for k, why, group in res.left_out],
        rms=float(res.rms),
    )
    if res.motion == "rotation":
        a.focal = float(res.focal)
        a.cam_from_world = [np.array(res.rotations[k]) if aligned[k] else None for k in range(len(names))]
        a.intrinsics = [np.array([[a.focal, 0, (w - 1) / 2], [0, a.focal, (h - 1) / 2], [0, 0, 1.0]]) if aligned[k] else None for k, (w, h) in enumerate(sizes)]
    return a


def _matrix(m: npt.NDArray[np.float64] | None) -> list[list[float]] | None:
    return None if m is None else [[float(v) for v in row] for row in m]


def save_alignment(path: str | os.PathLike[str], a: Alignment) -> None:
    """Write the alignment as JSON (atomically): per image its name, size and ``ref_from_image``
    (null if left out), with a rotating camera also ``cam_from_world`` and ``K``; the reference's
    name; the images left out with the reason."""
    doc = {
        "format": FORMAT,
        "version": 1,
        "motion": a.motion,
        "reference": a.names[a.reference],
        "focal": a.focal,
        "rms_px": a.rms,
        "images": [
            {
                "name": n,
                "width": int(s[0]),
                "height": int(s[1]),
                "ref_from_image": _matrix(a.ref_from_image[k]),
                **({"cam_from_world": _matrix(a.cam_from_world[k]), "K": _matrix(a.intrinsics[k])} if a.motion == "rotation" else {}),
            }
            for k, (n, s) in enumerate(zip(a.names, a.sizes))
        ],
        "left_out": [{"name": a.names[k], "reason": why, "group": [a.names[g] for g in group]} for k, why, group in a.left_out],
    }

    write_text(path, json.dumps(doc, indent=1) + "\n")


def load_alignment(path: str | os.PathLike[str]) -> Alignment:
    """Read a file written by ``save_alignment``."""
    try:
        doc = json.loads(read_text(path))
    except json.JSONDecodeError as e:
        raise InvalidArgumentError(f"alignment: {path}: not JSON ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise InvalidArgumentError(f"alignment: {path}: expected a camgeom alignment file (format {FORMAT!r})")
    try:
        images = doc["images"]
        names = [im["name"] for im in images]

        def mat(v: Any) -> npt.NDArray[np.float64] | None:
            if v is None:
                return None
            m = np.asarray(v, np.float64)
            if m.shape != (3, 3) or not np.isfinite(m).all():
                raise InvalidArgumentError(f"alignment: {path}: expected finite 3x3 matrices, got {v!r}")
            return m

        a = Alignment(
            motion=doc["motion"],
            names=names,
            sizes=[(int(im["width"]), int(im["height"])) for im in images],
            reference=names.index(doc["reference"]),
            ref_from_image=[mat(im["ref_from_image"]) for im in images],
            focal=doc.get("focal"),
            rms=doc.get("rms_px"),
            left_out=[(names.index(lo["name"]), lo["reason"], [names.index(g) for g in lo.get("group", [])]) for lo in doc.get("left_out", [])],
        )
        if a.motion == "rotation":
            a.cam_from_world = [mat(im.get("cam_from_world")) for im in images]
            a.intrinsics = [mat(im.get("K")) for im in images]
    except (KeyError, ValueError, TypeError) as e:
        raise InvalidArgumentError(f"alignment: {path}: malformed ({e})") from None
    return a


def describe_left_out(a: Alignment) -> list[str]:
    """One line per image left out, naming it and saying why."""
    lines = []
    for k, why, group in a.left_out:
        name = a.names[k]
        if why == "no verified pair":
            lines.append(f"left out: {name}: no pair with it was verified (it matches no other image)")
        else:
            others = ", ".join(a.names[g] for g in group if g != k)
            lines.append(f"left out: {name}: it matches only {others}, a group apart from the reference {a.names[a.reference]}'s")
    return lines


def _outline(a: Alignment, k: int) -> npt.NDArray[np.float64] | None:
    """Image k's border where it lands: on the reference's plane (pixels), or for a rotating
    camera at its longitudes and latitudes (degrees)."""
    h = a.ref_from_image[k]
    if h is None:
        return None
    w, ht = a.sizes[k]
    t = np.linspace(0, 1, 9)[:-1]
    border = (
        np.concatenate(
            [
                np.column_stack([t * w, 0 * t]),
                np.column_stack([w + 0 * t, t * ht]),
                np.column_stack([(1 - t) * w, ht + 0 * t]),
                np.column_stack([0 * t, (1 - t) * ht]),
            ]
        )
        - 0.5
    )
    ones = np.column_stack([border, np.ones(len(border))])
    if a.motion == "rotation" and a.cam_from_world and a.cam_from_world[k] is not None and a.intrinsics[k] is not None:
        rays = ones @ np.linalg.inv(a.intrinsics[k]).T @ a.cam_from_world[k]
        lon = np.unwrap(np.arctan2(rays[:, 0], rays[:, 2]))
        lat = np.arctan2(rays[:, 1], np.hypot(rays[:, 0], rays[:, 2]))
        return np.degrees(np.column_stack([lon, lat]))
    q = ones @ h.T
    return q[:, :2] / q[:, 2:]


def draw_match_graph(path: str | os.PathLike[str], a: Alignment, pairs: Sequence[tuple[int, int, int, int, bool, float | None]], size: int = 560) -> None:
    """A picture of the alignment (written atomically). Left: where each aligned image lands
    (its outline on the reference's plane, or at its longitudes and latitudes for a rotating
    camera; the reference in blue). Right: the match graph, every image on a circle, each pair
    with correspondences a line (green and labelled with its inliers where verified, thicker with
    more; grey where not), the reference in blue, images left out in red, with the reason below."""
    from PIL import Image, ImageDraw, ImageFont

    font = ImageFont.load_default(size=13)
    n = len(a.names)
    label = [Path(nm).name for nm in a.names]
    notes = describe_left_out(a)
    im = Image.new("RGB", (2 * size + 160, size + 60 + 18 * len(notes)), "white")
    d = ImageDraw.Draw(im)
    blue, red, grey, green = (40, 90, 220), (200, 30, 30), (170, 170, 170), (30, 150, 60)
    palette = [(228, 26, 28), (55, 126, 184), (77, 175, 74), (152, 78, 163), (255, 127, 0), (166, 86, 40), (247, 129, 191), (120, 120, 120)]
    # Left panel: the footprints.
    outlines = {k: o for k in range(n) if (o := _outline(a, k)) is not None}
    d.text((20, 8), "where the images land" + (" (longitude, latitude)" if a.motion == "rotation" else " (reference plane)"), fill=(0, 0, 0), font=font)
    if outlines:
        pts = np.concatenate(list(outlines.values()))
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        scale = (size - 40) / max(float((hi - lo).max()), 1e-9)
        for k, o in outlines.items():
            xy = [(float((p[0] - lo[0]) * scale + 30), float((p[1] - lo[1]) * scale + 40)) for p in o]
            colour = blue if k == a.reference else palette[k % len(palette)]
            d.line(xy + [xy[0]], fill=colour, width=3 if k == a.reference else 2)
            d.text(xy[0], label[k], fill=colour, font=font)
    # Right panel: the graph.
    cx, cy, r = size + 60 + size / 2, 40 + size / 2, size / 2 - 70
    d.text((size + 60, 8), f"match graph: {sum(p[4] for p in pairs)} of {len(pairs)} pairs verified", fill=(0, 0, 0), font=font)
    node = [(cx + r * np.cos(2 * np.pi * k / n - np.pi / 2), cy + r * np.sin(2 * np.pi * k / n - np.pi / 2)) for k in range(n)]
    most = max([p[3] for p in pairs if p[4]] or [1])
    for i, j, _, inliers, verified, _ in pairs:
        if verified:
            d.line([node[i], node[j]], fill=green, width=max(1, round(6 * inliers / most)))
            d.text(((node[i][0] + node[j][0]) / 2, (node[i][1] + node[j][1]) / 2), str(inliers), fill=green, font=font)
        else:
            d.line([node[i], node[j]], fill=grey, width=1)
    out = {k for k, _, _ in a.left_out}
    for k in range(n):
        colour = blue if k == a.reference else red if k in out else (40, 40, 40)
        x, y = node[k]
        d.ellipse([x - 6, y - 6, x + 6, y + 6], fill=colour)
        ang = 2 * np.pi * k / n - np.pi / 2
        tx, ty = x + 14 * np.cos(ang), y + 14 * np.sin(ang)
        text = label[k] + (" (reference)" if k == a.reference else "")
        width = d.textlength(text, font=font)
        d.text((tx - width * (1 - np.cos(ang)) / 2, ty - 7 + 7 * np.sin(ang)), text, fill=colour, font=font)
    for row, line in enumerate(notes):
        d.text((20, size + 50 + 18 * row), line, fill=red, font=font)
    save_picture(im, path)
