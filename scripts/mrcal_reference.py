"""Write tests/data/mrcal_wide_models/: projections by mrcal's own code of the lens models camgeom
shares with it beyond OpenCV's (LONLAT, LATLON, STEREOGRAPHIC), and one .cameramodel per model
written by mrcal's own writer. Run with a Python that has mrcal (Debian's python3-mrcal):

    /usr/bin/python3 scripts/mrcal_reference.py

The tests read the result; they do not need mrcal."""

from __future__ import annotations

import json
from pathlib import Path

import mrcal
import numpy as np

OUT = Path(__file__).resolve().parent.parent / "tests" / "data" / "mrcal_wide_models"
INTRINSICS = [410.5, 395.25, 640.3, 360.7]
SIZE = [1280, 720]


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(7)
    # directions over the whole sphere but a cap straight behind (where the stereographic
    # projection runs off to infinity), at random distances
    t = np.arccos(rng.uniform(np.cos(np.radians(170)), 1.0, 400))
    ph = rng.uniform(-np.pi, np.pi, 400)
    p = np.stack([np.sin(t) * np.cos(ph), np.sin(t) * np.sin(ph), np.cos(t)], 1) * rng.uniform(0.5, 4.0, (400, 1))
    ref = {"mrcal": mrcal.__file__, "intrinsics": INTRINSICS, "imagersize": SIZE, "points": p.tolist(), "models": {}}
    for lens in ("LENSMODEL_LONLAT", "LENSMODEL_LATLON", "LENSMODEL_STEREOGRAPHIC"):
        intr = np.array(INTRINSICS)
        q = mrcal.project(p, lens, intr)
        v = mrcal.unproject(q, lens, intr, normalize=True)
        ref["models"][lens] = {"pixels": q.tolist(), "rays": v.tolist()}
        rt = np.array([0.01, -0.2, 0.03, 0.5, -1.0, 2.0])
        m = mrcal.cameramodel(intrinsics=(lens, intr), extrinsics_rt_fromref=rt, imagersize=np.array(SIZE))
        m.write(str(OUT / f"{lens[len('LENSMODEL_') :].lower()}.cameramodel"))
    (OUT / "projections.json").write_text(json.dumps(ref, indent=1) + "\n")


if __name__ == "__main__":
    main()
