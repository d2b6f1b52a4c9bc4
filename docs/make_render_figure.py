"""Make docs/images/render_lenses.png and render_dolly_zoom.png: one scene through a pinhole and a
Brown-Conrady camera (straight edges come out curved, exactly), and the dolly zoom.

    .venv/bin/python docs/make_render_figure.py
"""

from pathlib import Path

import numpy as np

import camgeom as cg
from camgeom.imageio import write_image
from camgeom.rendering import render

OUT = Path(__file__).resolve().parent / "images"


def scene():
    board = cg.Mesh.checkerboard((12, 9), 0.25, margin=0.25, R=cg.matrix_from_rvec([1.45, 0.0, 0.0]), T=[-1.6, 0.9, -0.4])
    axes = cg.LineSet([[0, 0, 0], [1, 0, 0], [0, 0, 0], [0, -1, 0], [0, 0, 0], [0, 0, 1]], [[0, 1], [2, 3], [4, 5]],
                      colors=[[1, 0, 0], [0, 1, 0], [0, 0, 1]], width=3.0)
    ball = cg.Mesh.sphere([0.9, 0.3, 0.9], 0.55)
    box = cg.Mesh.box([-0.6, 0.5, 1.2], [0.7, 0.8, 0.7])
    frame = cg.LineSet([[-3, -1.5, 2], [3, -1.5, 2], [3, 1.2, 2], [-3, 1.2, 2]], [[0, 1], [1, 2], [2, 3], [3, 0]], color=(1, 0.8, 0.1), width=2.0)
    return [board, ball, box, axes, frame]


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    pose = cg.Rigid3.look_at([1.2, -1.6, -3.2], [0.2, 0.3, 0.8], [0, -1, 0])
    K = cg.Intrinsics(420.0, 420.0, 319.5, 239.5)
    views = []
    for dist in (None, [-0.32, 0.11, 0.0, 0.0, -0.015]):
        cam = cg.PinholeCamera(K, distortion=dist, cam_from_world=pose)
        views.append(render(scene(), cam, (640, 480), supersample=3, background=(0.12, 0.12, 0.14)).image)
    sep = np.full((480, 8, 3), 255, np.uint8)
    write_image(OUT / "render_lenses.png", np.concatenate([views[0], sep, views[1]], axis=1))
    cam = cg.PinholeCamera(cg.Intrinsics(300.0, 300.0, 199.5, 149.5), cam_from_world=pose)
    frames = [render(scene(), c, (400, 300), supersample=3, background=(0.12, 0.12, 0.14)).image
              for c in cg.dolly_zoom(cam, [0.9, 0.3, 0.9], [0.6, 1.0, 1.8])]
    sep = np.full((300, 6, 3), 255, np.uint8)
    write_image(OUT / "render_dolly_zoom.png", np.concatenate([frames[0], sep, frames[1], sep, frames[2]], axis=1))


if __name__ == "__main__":
    main()
