"""The renderer at the Python boundary: exactness against the plane-induced homography and the
cameras' own projections, mesh files, the CLI, bad input."""

from __future__ import annotations

import subprocess
import sys

import camgeom as cg
import numpy as np
import pytest
from camgeom.rendering import checkerboard_photo, load_mesh, plane_views, render, render_sequence

# Float32 colour, depth and triangle ids, for the tests that read them (the default is 8-bit
# colour alone).
FULL = {"outputs": ("color", "depth", "triangle_id"), "color_dtype": "float32"}


def _pose(eye, target=(80.0, 60.0, 0.0)):
    return cg.Rigid3.look_at(eye, target, [0.0, -1.0, 0.0])


def _texture(rng, h=120, w=160):
    # Smooth-ish colour noise: neighbouring texels differ, so a shift of a fraction of a texel
    # would show, but bilinear rounding stays within one level.
    base = rng.integers(0, 256, size=(h // 4 + 2, w // 4 + 2, 3)).astype(np.float64)
    import cv2

    return np.clip(cv2.resize(base, (w, h), interpolation=cv2.INTER_CUBIC) + rng.normal(0, 8, (h, w, 3)), 0, 255).astype(np.uint8)


def test_textured_plane_equals_the_plane_induced_homography_warp(rng):
    tex = _texture(rng)
    h, w = tex.shape[:2]
    plane = cg.Mesh.textured_plane(tex, (float(w), float(h)))
    cam = cg.PinholeCamera(cg.Intrinsics(900.0, 880.0, 319.5, 239.5, skew=0.7), cam_from_world=_pose([40.0, 20.0, -230.0]))
    out = render(plane, cam, (640, 480), shading="flat", **FULL)
    # Texel coordinates (x, y) sit on plane point (x + 0.5, y + 0.5) (one world unit per texel).
    plane_from_tex = np.array([[1.0, 0, 0.5], [0, 1.0, 0.5], [0, 0, 1.0]])
    H = cg.image_from_plane(cam, [0.0, 0.0, 1.0], 0.0) @ plane_from_tex
    warped, wmask = cg.warp_perspective(tex, H, size=(640, 480), border="replicate")
    both = (out.color[..., 3] == 1.0) & wmask
    assert both.sum() > 0.3 * both.size
    diff = out.image[both].astype(np.float64) - warped[both]
    rms = np.sqrt(np.mean(diff**2))
    # 1 LSB: both blend bilinearly in float32 from exact float64 points; they differ only in how
    # the point is computed (barycentrics of the ray vs the homography) and in rounding order.
    assert rms <= 1.0, rms
    assert np.abs(diff).max() <= 2
    # Depth: camera Z where the pixel's ray meets the plane.
    ys, xs = np.nonzero(both)
    rays, ok = cam.rays(np.c_[xs, ys].astype(np.float64))
    n = cam.R[:, 2]  # the world plane Z = 0 in the camera frame: n . X = n . T
    z = (n @ cam.T) / (rays @ n)
    rel = np.abs(out.depth[ys, xs] - z) / z
    # 1e-5 relative: float32 depth (6e-8) with room for the ray's rounding.
    assert ok.all() and rel.max() < 1e-5, rel.max()


def _cameras():
    K = cg.Intrinsics(700.0, 690.0, 319.5, 239.5)
    pose = _pose([30.0, -20.0, -260.0])
    wp = cg.WeakPerspectiveCamera(K.K, pose.R, pose.T, 262.0)
    return {
        "pinhole": cg.PinholeCamera(K, cam_from_world=pose),
        "brown_conrady": cg.PinholeCamera(K, distortion=[-0.3, 0.1, 0.001, -0.002, 0.01], cam_from_world=pose),
        "chapter": cg.ChapterCamera(K, R=np.diag([-1.0, -1.0, 1.0]) @ pose.R, T=np.diag([-1.0, -1.0, 1.0]) @ pose.T),
        "weak_perspective": wp,
        "affine": cg.AffineCamera.from_matrix(wp.matrix()),
        "orthographic": cg.OrthographicCamera(2.6, 2.5, 319.5, 239.5, pose.R, pose.T),
    }


@pytest.mark.parametrize("name", list(_cameras()))
def test_vertices_drawn_as_points_land_where_project_puts_them(name):
    cam = _cameras()[name]
    g = np.stack(np.meshgrid(np.linspace(5, 155, 9), np.linspace(5, 115, 7)), -1).reshape(-1, 2)
    pts = np.c_[g, 10 * np.sin(g[:, 0] / 17.0)]
    px, ok = cam.project(pts)
    # Keep points alone in their window, inside the image.
    d = np.linalg.norm(px[:, None] - px[None], axis=2) + np.eye(len(px)) * 1e9
    keep = ok & (d.min(axis=1) > 8) & (px[:, 0] > 4) & (px[:, 1] > 4) & (px[:, 0] < 635) & (px[:, 1] < 475)
    assert keep.sum() >= 20
    out = render(cg.PointSet(pts, size=2.0), cam, (640, 480), shading="flat", **FULL)
    a = out.color[..., 3].astype(np.float64)
    for q in px[keep]:
        cx, cy = int(round(q[0])), int(round(q[1]))
        win = a[cy - 3 : cy + 4, cx - 3 : cx + 4]
        oy, ox = np.mgrid[-3:4, -3:4]
        c = np.array([(win * ox).sum(), (win * oy).sum()]) / win.sum() + [cx, cy]
        # 1e-6 px: the splat's exact area coverage has its centroid at the projected point; what
        # is left is float32 coverage (relative 6e-8) over a 2-pixel spread.
        assert np.abs(c - q).max() < 1e-6, (name, c, q)


def test_lines_and_points_are_hidden_behind_surfaces():
    cam = _cameras()["pinhole"]
    wall = cg.Mesh.box([80.0, 60.0, 0.0], [200.0, 200.0, 2.0])
    behind = cg.PointSet([[80.0, 60.0, 50.0]], size=6.0, color=(1.0, 0.0, 0.0))
    front = cg.LineSet([[0.0, 60.0, -5.0], [160.0, 60.0, -5.0]], [[0, 1]], color=(0.0, 1.0, 0.0), width=3.0)
    out = render([wall, behind, front], cam, (640, 480), shading="flat", **FULL)
    p, _ = cam.project(np.array([[80.0, 60.0, 50.0], [80.0, 60.0, -5.0]]))
    hidden = out.color[int(round(p[0, 1])), int(round(p[0, 0]))]
    shown = out.color[int(round(p[1, 1])), int(round(p[1, 0]))]
    assert hidden[0] < 0.9 and shown[1] == pytest.approx(1.0) and shown[0] < 0.1


def test_mesh_files_load_with_their_textures(tmp_path, rng):
    from camgeom.imageio import write_image

    tex = _texture(rng, 32, 32)
    write_image(tmp_path / "tex.png", tex)
    (tmp_path / "quad.mtl").write_text("newmtl m\nKd 1 1 1\nmap_Kd tex.png\n")
    (tmp_path / "quad.obj").write_text(
        "mtllib quad.mtl\nv 0 0 0\nv 32 0 0\nv 32 32 0\nv 0 32 0\nvt 0 1\nvt 1 1\nvt 1 0\nvt 0 0\nusemtl m\nf 1/1 3/3 2/2\nf 1/1 4/4 3/3\n"
    )
    (meshes,) = [load_mesh(tmp_path / "quad.obj")]
    assert len(meshes) == 1 and meshes[0].has_texture and len(meshes[0]) == 2
    cam = cg.PinholeCamera(cg.Intrinsics(100.0, 100.0, -0.5, -0.5), T=[0.0, 0.0, 100.0])
    out = render(meshes, cam, (32, 32), shading="flat")
    # One pixel per texel, on the texel centres (v = 1 at the top row of the image).
    assert np.abs(out.image.astype(int) - tex).max() <= 1
    with pytest.raises(cg.InvalidArgumentError, match="path"):
        load_mesh(tmp_path / "missing.ply")


def test_sequences_reuse_one_renderer_and_orbits_circle_the_target():
    poses = cg.orbit([0.0, 0.0, 0.0], [0.0, 0.0, -5.0], [0.0, -1.0, 0.0], 5.0, 4)
    # Counter-clockwise seen from up = -Y: from -Z towards +X.
    assert poses[1].inverse().T == pytest.approx([5.0, 0.0, 0.0])
    cam = cg.PinholeCamera(cg.Intrinsics(200.0, 200.0, 63.5, 47.5))
    outs = render_sequence(cg.Mesh.box([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]), cam, (128, 96), poses)
    # The box seen from the four sides: widths 1, 3, 1, 3 -> two silhouettes, alternating.
    areas = [int(o.mask.sum()) for o in outs]
    assert areas[0] == pytest.approx(areas[2], rel=0.02) and areas[1] == pytest.approx(areas[3], rel=0.02)
    assert areas[1] > 2 * areas[0]
    zs = cg.zoom_sweep(cam, [1.0, 2.0])
    assert zs[1].intrinsics.fx == 400.0
    dz = cg.dolly_zoom(cg.PinholeCamera(cam.intrinsics, cam_from_world=poses[0]), [0.0, 0.0, 0.0], [1.0, 2.0])
    assert dz[1].T[2] == pytest.approx(10.0)


def test_checkerboard_photo_corners_are_found_where_given():
    import cv2

    cam = _cameras()["brown_conrady"]
    R = cg.matrix_from_rvec([0.25, -0.2, 0.05])
    img, corners, visible = checkerboard_photo(cam, (640, 480), (10, 7), 12.0, R=R, T=[30.0, 40.0, 0.0], supersample=7)
    assert visible.all()
    found, cv = cv2.findChessboardCorners(img, (9, 6))
    assert found
    cv = cv2.cornerSubPix(img, cv, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 50, 1e-4)).reshape(-1, 2)
    # OpenCV may list the corners from either end.
    err = min((cv - corners, cv[::-1] - corners), key=lambda e: np.abs(e).max())
    # No bias (0.02 px per axis on average over 54 corners), and 0.15 px at worst: what is left is
    # the aliasing of 7 x 7 box-filtered supersampling on 8 bits (it halves from 3 x 3 to 7 x 7,
    # with no change in the mean), not the geometry.
    assert np.abs(err.mean(axis=0)).max() < 0.02 and np.abs(err).max() < 0.15, err


def test_plane_views_come_with_their_homographies(rng):
    tex = _texture(rng)
    K = cg.Intrinsics(900.0, 900.0, 319.5, 239.5)
    cams = [cg.PinholeCamera(K, cam_from_world=_pose(e)) for e in ([40.0, 20.0, -230.0], [120.0, 30.0, -220.0])]
    images, masks, homs = plane_views(tex, (160.0, 120.0), cams, (640, 480))
    H01 = homs[1] @ np.linalg.inv(homs[0])
    warped, wmask = cg.warp_perspective(images[0], H01, size=(640, 480))
    both = wmask & masks[1] & masks[0][None].any()
    # Away from the plane's outline, view 1 is view 0 warped by H01 (up to resampling twice).
    inner = cv2_erode(both)
    assert np.sqrt(np.mean((warped[inner].astype(float) - images[1][inner]) ** 2)) < 12


def cv2_erode(mask):
    import cv2

    return cv2.erode(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)


def test_bad_input_is_a_typed_error():
    cam = _cameras()["pinhole"]
    with pytest.raises(cg.InvalidArgumentError, match="triangles"):
        cg.Mesh([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]])
    with pytest.raises(cg.InvalidArgumentError, match="supersample"):
        cg.Renderer(cam, (64, 48), supersample=2)
    with pytest.raises(cg.InvalidArgumentError, match="camera"):
        cg.Renderer(np.eye(3), (64, 48))
    with pytest.raises(cg.InvalidArgumentError, match="scene"):
        cg.Renderer(cam, (64, 48)).render([1, 2])
    with pytest.raises(cg.InvalidArgumentError, match="shading"):
        cg.Renderer(cam, (64, 48), shading="phong")
    with pytest.raises(cg.InvalidArgumentError, match="texture"):
        cg.Mesh.textured_plane(np.zeros((4, 4), np.float32), (1.0, 1.0))
    with pytest.raises(cg.InvalidArgumentError, match="outputs"):
        cg.Renderer(cam, (64, 48), outputs=("color", "uv"))
    # One name is not a sequence of names (a string would otherwise be its characters).
    for bad in ("color", 3, ["color", 1]):
        with pytest.raises(cg.InvalidArgumentError, match="^outputs: expected a sequence of names"):
            cg.Renderer(cam, (64, 48), outputs=bad)
    with pytest.raises(cg.InvalidArgumentError, match="color_dtype"):
        cg.Renderer(cam, (64, 48), color_dtype="float16")
    with pytest.raises(cg.InvalidArgumentError, match="outputs"):
        render(cg.Mesh.box([0.0, 0, 0], [1.0, 1, 1]), cam, (64, 48), outputs=("depth",)).image


def test_outputs_left_out_are_none_and_8_bit_colour_is_the_float_colour_rounded(rng):
    # A textured plane (the warp path, with minified and border pixels shaded one by one) and a
    # lit sphere with a point in front (the general path): each output asked for alone, and
    # 8-bit colour, against the default rendering.
    tex = _texture(rng)
    plane = cg.Mesh.textured_plane(tex, (160.0, 120.0))
    plane_cam = cg.PinholeCamera(cg.Intrinsics(500.0, 500.0, 159.5, 119.5), cam_from_world=_pose([-40.0, 260.0, -90.0]))
    sphere_cam = cg.PinholeCamera(cg.Intrinsics(300.0, 300.0, 159.5, 119.5), cam_from_world=_pose([0.3, -0.4, -3.0], (0.0, 0.0, 0.0)))
    dot = cg.PointSet([[0.0, 0.0, -1.1]], size=4.0)
    cases = [("plane", plane, plane_cam, {"shading": "flat"}), ("sphere", [cg.Mesh.sphere([0.0, 0, 0], 1.0), dot], sphere_cam, {})]
    for name, scene, cam, opts in cases:
        full = render(scene, cam, (320, 240), normals=True, **FULL, **opts)
        assert full.color.dtype == np.float32 and full.mask.sum() > 0.2 * full.mask.size, name
        for field in ("color", "depth", "triangle_id", "normals"):
            one = render(scene, cam, (320, 240), outputs=(field,), color_dtype="float32", **opts)
            for other in ("color", "depth", "triangle_id", "normals"):
                assert (getattr(one, other) is None) == (other != field), (name, field, other)
            np.testing.assert_array_equal(getattr(one, field), getattr(full, field), err_msg=f"{name} {field}")
        u8 = render(scene, cam, (320, 240), outputs=FULL["outputs"], color_dtype="uint8", **opts)
        assert u8.color.dtype == np.uint8 and u8.color.shape == (240, 320, 4)
        np.testing.assert_array_equal(u8.color, full.rgba, err_msg=name)
        np.testing.assert_array_equal(u8.image, full.image, err_msg=name)
        np.testing.assert_array_equal(u8.mask, full.mask, err_msg=name)
        np.testing.assert_array_equal(u8.depth, full.depth, err_msg=name)


def test_the_default_output_is_8_bit_colour_alone():
    out = render(cg.Mesh.box([80.0, 60.0, 0.0], [100.0, 80.0, 2.0]), _cameras()["pinhole"], (640, 480))
    assert out.color.dtype == np.uint8 and out.color.shape == (480, 640, 4)
    assert out.depth is None and out.triangle_id is None and out.normals is None
    assert 0 < out.mask.sum() < out.mask.size


def _cli(*args):
    code = "import sys; from camgeom.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, "render", *map(str, args)], capture_output=True, text=True)


def _write_box_ply(path):
    m = cg.Mesh.box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    v, t = m.vertices, m.triangles
    head = f"ply\nformat ascii 1.0\nelement vertex {len(v)}\nproperty double x\nproperty double y\nproperty double z\nelement face {len(t)}\nproperty list uchar int vertex_indices\nend_header\n"
    path.write_text(head + "".join(f"{a} {b} {c}\n" for a, b, c in v) + "".join(f"3 {a} {b} {c}\n" for a, b, c in t))


def test_cli_renders_views_orbits_and_the_chapter_cameras(tmp_path):
    _write_box_ply(tmp_path / "box.ply")
    r = _cli(tmp_path / "box.ply", "-o", tmp_path / "one.png", "--size", "64x48", "--depth", tmp_path / "d.tif")
    assert r.returncode == 0, r.stderr
    from camgeom.imageio import read_image

    img = read_image(tmp_path / "one.png")
    assert img.shape == (48, 64, 3) and img.max() > 0
    assert np.isfinite(read_image(tmp_path / "d.tif")).any()
    r = _cli(tmp_path / "box.ply", "-o", tmp_path / "orb.png", "--size", "32x24", "--orbit", "3", "--quiet")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "orb_0002.png").exists() and (tmp_path / "orb.gif").exists()
    r = _cli(tmp_path / "box.ply", "-o", tmp_path / "m.png", "--size", "32x24", "--models", "perspective,weak-perspective,affine,orthographic", "--quiet")
    assert r.returncode == 0, r.stderr
    assert "weak perspective: relative depth range" in r.stdout
    r = _cli(tmp_path / "box.ply", "-o", tmp_path / "z.png", "--size", "32x24", "--dolly-zoom", "1,2", "--quiet")
    assert r.returncode == 0 and (tmp_path / "z_0001.png").exists()
    r = _cli(tmp_path / "none.obj", "-o", tmp_path / "x.png")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_recycled_render_outputs_are_never_shared():
    # The 8-bit colour, depth and ids go back to a pool when numpy frees them and are reused by
    # the next rendering of their size: a live result must never be written again, a reused
    # buffer must be written whole, and its array is the caller's to write.
    mesh = cg.Mesh.sphere([0.0, 0.0, 0.0], 1.0, rings=24, segments=30)
    cam = cg.PinholeCamera(cg.Intrinsics(500.0, 500.0, 319.5, 239.5), cam_from_world=cg.Rigid3.look_at([0.3, -0.4, -3.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0]))
    near = cg.Rigid3.look_at([0.2, 0.1, -2.0], [0.0, 0.0, 0.0], [0.0, -1.0, 0.0])
    r = cg.Renderer(cam, (640, 480), outputs=("color", "depth", "triangle_id"))
    first = r.render(mesh)[:3]
    keep = [a.copy() for a in first]
    other = [a.copy() for a in r.render(mesh, cam_from_world=near)[:3]]
    again = r.render(mesh)[:3]
    for a, k in zip(first, keep):
        np.testing.assert_array_equal(a, k)  # not overwritten while alive
    for a, k in zip(again, keep):
        np.testing.assert_array_equal(a, k)
    assert not np.array_equal(other[2], keep[2])  # the two poses differ: not a vacuous check
    del first, again
    for pose, want in [(near, other), (None, keep), (near, other)]:
        out = r.render(mesh, cam_from_world=pose)[:3]
        for a, k in zip(out, want):
            np.testing.assert_array_equal(a, k)
            assert a.flags.writeable and a.flags.c_contiguous
            a[...] = 0  # the user's to write; the next rendering does not see it
        del out
