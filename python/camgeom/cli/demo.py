"""``camgeom demo``: the main job on the scene that ships with camgeom (see camgeom.demo)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ._args import SEED


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="map a planar scene from one view into another and write the mosaic",
        description="Estimate the homography between the two shipped views of a poster from noisy "
        "correspondences with outliers, warp view 1 into view 2, blend both into a mosaic, and "
        "compare with the true homography.",
    )
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default out/demo)")
    p.add_argument("--scene", type=Path, default=None, help="scene folder (default: the scene shipped inside the package)")
    p.add_argument("--blend", default="multiband", choices=["first", "last", "average", "feather", "multiband"])
    p.add_argument("--seed", type=SEED, default=0, help="RANSAC seed")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from .. import demo

    scene = args.scene or demo.SCENE_DIR
    summary = demo.run(args.out, scene, blend=args.blend, seed=args.seed)
    pic = demo.overview(args.out, scene)
    e = summary["transfer_error_vs_truth_px"]
    print(
        f"homography from {summary['pairs']} pairs: {summary['inliers']} inliers, "
        f"RMS {summary['rms_error_px']:.3f} px; against the true homography: "
        f"mean {e['mean']:.3f} px, max {e['max']:.3f} px"
    )
    print(
        f"wrote {args.out}/view1_in_view2.png, {args.out}/mosaic.png "
        f"({summary['mosaic_size'][0]}x{summary['mosaic_size'][1]} RGBA), {pic}, {args.out}/summary.json"
    )
    print(json.dumps(summary["seconds"]))
    return 0
