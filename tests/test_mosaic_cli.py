"""``camgeom mosaic`` on graf: the written PNG is the mosaic() result, progress goes to stderr."""

from __future__ import annotations

import camgeom
import numpy as np
import pytest
from camgeom.cli import main
from camgeom.stitch import load_alignment
from conftest import shared

PIL = pytest.importorskip("PIL.Image")


def test_cli_mosaic_of_graf(tmp_path, capsys):
    img1, img3, h13 = shared("graf", "img1.png"), shared("graf", "img3.png"), shared("graf", "H1to3p")
    out = tmp_path / "mosaic.png"
    rc = main(["mosaic", str(img1), str(img3), "--homographies", str(h13), "identity", "-o", str(out), "--blend", "multiband", "--gain"])
    assert rc == 0
    captured = capsys.readouterr()
    # One bar per stage, each reaching its total: the gains (one step), the canvas's one tile.
    assert "mosaic gains" in captured.err and "1/1" in captured.err and "mosaic blend" in captured.err
    assert "offset" in captured.out and "gains:" in captured.out
    written = np.asarray(PIL.open(out))
    a = np.asarray(PIL.open(img1).convert("RGB"))
    b = np.asarray(PIL.open(img3).convert("RGB"))
    res = camgeom.mosaic([a, b], [np.loadtxt(h13), np.eye(3)], blend="multiband", gain_compensation=True)
    # PNG is lossless: the file holds exactly the mosaic.
    np.testing.assert_array_equal(written, res.image)
    assert f"offset ({res.offset[0]}, {res.offset[1]})" in captured.out


def test_cli_refuses_a_homography_count_mismatch(tmp_path, capsys):
    img1 = shared("graf", "img1.png")
    rc = main(["mosaic", str(img1), str(img1), "--homographies", "identity", "-o", str(tmp_path / "x.png")])
    assert rc == 2
    assert "homographies" in capsys.readouterr().err


def test_cli_quiet_first(tmp_path, capsys):
    img1, img3, h13 = shared("graf", "img1.png"), shared("graf", "img3.png"), shared("graf", "H1to3p")
    out = tmp_path / "first.png"
    assert main(["mosaic", str(img1), str(img3), "--homographies", str(h13), "identity", "-o", str(out), "--blend", "first", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    assert np.asarray(PIL.open(out)).shape[2] == 4


def test_mosaic_from_correspondences_equals_the_mosaic_from_their_homography(tmp_path):
    # The shipped demo scene: the homography estimated by the CLI from pairs.csv must give the
    # same mosaic as find_homography on the same pairs (same seed, same threshold).
    import camgeom
    import numpy as np
    from camgeom import demo
    from camgeom.cli import main
    from camgeom.cli.homography import read_pairs
    from camgeom.imageio import read_image

    scene = demo.SCENE_DIR
    out = tmp_path / "m.png"
    code = main(
        ["mosaic", str(scene / "view1.png"), str(scene / "view2.png"), "--homographies", str(scene / "pairs.csv"), "identity", "-o", str(out), "--quiet"]
    )
    assert code == 0
    src, dst = read_pairs(str(scene / "pairs.csv"))
    H = camgeom.find_homography(src, dst, method="ransac", threshold=3.0, seed=0).dst_from_src
    views = [read_image(scene / "view1.png"), read_image(scene / "view2.png")]
    expected = camgeom.mosaic(views, [H, np.eye(3)]).image
    np.testing.assert_array_equal(read_image(out), expected)


def graf_paths(n=4):
    return [str(shared("graf", f"img{k}.png")) for k in range(1, n + 1)]


def write_matches(path, names, matches):
    with open(path, "w") as f:
        f.write("image_a,image_b,x_a,y_a,x_b,y_b\n")
        for i, j, p, q in matches:
            for a, b in zip(p, q):
                f.write(f"{names[i]},{names[j]},{a[0]:.4f},{a[1]:.4f},{b[0]:.4f},{b[1]:.4f}\n")


def test_homographies_inverted_and_chained_on_the_command_line(tmp_path, capsys):
    # graf's H1toNp map img1 to imgN: on img3's plane, img2 is H1to3p @ inv(H1to2p).
    paths = graf_paths()
    h = {k: str(shared("graf", f"H1to{k}p")) for k in (2, 3, 4)}
    out = tmp_path / "m.png"
    specs = [h[3], f"{h[3]}@{h[2]}^-1", "identity", f"{h[3]}@{h[4]}^-1"]
    assert main(["mosaic", *paths, "--homographies", *specs, "-o", str(out), "--quiet"]) == 0
    H = {k: np.loadtxt(h[k]) for k in (2, 3, 4)}
    hs = [H[3], H[3] @ np.linalg.inv(H[2]), np.eye(3), H[3] @ np.linalg.inv(H[4])]
    images = [np.asarray(PIL.open(p).convert("RGB")) for p in paths]
    np.testing.assert_array_equal(np.asarray(PIL.open(out)), camgeom.mosaic(images, hs).image)
    # The same for warp: img3 back onto img1 is H1to3p^-1.
    w = tmp_path / "w.png"
    assert main(["warp", paths[2], "--homography", f"{h[3]}^-1", "-o", str(w)]) == 0
    expect, _ = camgeom.warp_perspective(images[2], np.linalg.inv(H[3]))
    np.testing.assert_array_equal(np.asarray(PIL.open(w)), expect)
    assert main(["warp", paths[2], "--homography", f"{h[3]}@identity^-1^-1", "-o", str(w)]) == 2
    assert "homography" in capsys.readouterr().err


def test_mosaic_from_matches_leaves_out_the_unrelated_image_and_writes_what_others_read(tmp_path, capsys):
    from test_align import graf_truth, gt_correspondences

    paths = graf_paths()
    rng = np.random.default_rng(0)
    stranger = tmp_path / "stranger.png"
    PIL.fromarray(rng.integers(0, 256, (640, 800, 3), dtype=np.uint8)).save(stranger)
    paths.append(str(stranger))
    names = [p.rsplit("/", 1)[-1] for p in paths]
    matches = gt_correspondences(graf_truth(), (800, 640), n=300, seed=4)
    for other in (0, 3):  # the stranger's matches are random
        matches.append((other, 4, rng.uniform(0, 640, (120, 2)), rng.uniform(0, 640, (120, 2))))
    csv = tmp_path / "matches.csv"
    write_matches(csv, names, matches)
    out, js, graph = tmp_path / "m.png", tmp_path / "align.json", tmp_path / "graph.png"
    rc = main(
        [
            "mosaic",
            *paths,
            "--matches",
            str(csv),
            "-o",
            str(out),
            "--save-alignment",
            str(js),
            "--graph",
            str(graph),
            "--blend",
            "multiband",
            "--seams",
            "graphcut",
        ]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "left out: stranger.png: no pair with it was verified" in cap.out
    assert "aligned 4 of 5 images" in cap.out
    # Every stage reports on stderr.
    for what in ("reading:", "correspondences:", "alignment:", "mosaic seams", "mosaic blend"):
        assert what in cap.err, what
    with PIL.open(graph) as g:
        assert g.size[0] > 300
    # The alignment file gives warp and mosaic the same homographies back.
    a = load_alignment(js)
    assert a.names == names and a.ref_from_image[4] is None and a.left_out == [(4, "no verified pair", [])]
    w = tmp_path / "w.png"
    assert main(["warp", paths[0], "--homography", f"{js}#img1.png", "--auto-bounds", "-o", str(w)]) == 0
    expect, _, _ = camgeom.warp_perspective(np.asarray(PIL.open(paths[0]).convert("RGB")), a.ref_from_image[0], auto_bounds=True)
    np.testing.assert_array_equal(np.asarray(PIL.open(w)), expect)
    again = tmp_path / "again.png"
    assert main(["mosaic", *paths[:4], "--homographies", str(js), "-o", str(again), "--blend", "multiband", "--seams", "graphcut", "--quiet"]) == 0
    np.testing.assert_array_equal(np.asarray(PIL.open(again)), np.asarray(PIL.open(out)))


def test_outputs_are_checked_before_the_work_and_jpeg_is_flattened(tmp_path, capsys):
    img1, img3, h13 = shared("graf", "img1.png"), shared("graf", "img3.png"), shared("graf", "H1to3p")
    args = ["mosaic", str(img1), str(img3), "--homographies", str(h13), "identity", "--quiet", "-o"]
    assert main(args + [str(tmp_path / "no" / "such" / "m.png")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(args + [str(tmp_path / "m.xyz")]) == 2
    assert "expected a file name ending in" in capsys.readouterr().err
    jpg = tmp_path / "m.jpg"
    assert main(args + [str(jpg)]) == 0
    j = np.asarray(PIL.open(jpg))
    png = tmp_path / "m.png"
    assert main(args + [str(png)]) == 0
    p = np.asarray(PIL.open(png))
    assert j.shape == p.shape[:2] + (3,)
    # JPEG is lossy: the flattened colours agree on average to a few levels.
    assert np.abs(j.astype(int) - p[..., :3]).mean() < 4
    # No temporary file is left behind.
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.jpg", "m.png"]


def graf_worst_error(a, names):
    """The largest distance, over a grid of each image's pixels, between where the alignment puts
    them on its reference's plane and where graf's ground truth (H1toNp: img1 to imgN) does,
    judged where the image overlaps the reference."""
    truth = {f"img{k}.png": np.eye(3) if k == 1 else np.loadtxt(shared("graf", f"H1to{k}p")) for k in range(1, 7)}
    ref = truth[a.names[a.reference]]
    ys, xs = np.mgrid[0:640:16, 0:800:16]
    grid = np.column_stack([xs.ravel(), ys.ravel(), np.ones(xs.size)])
    worst = 0.0
    for k, n in enumerate(names):
        t = grid @ (ref @ np.linalg.inv(truth[n])).T
        e = grid @ a.ref_from_image[k].T
        t, e = t[:, :2] / t[:, 2:], e[:, :2] / e[:, 2:]
        inside = (t[:, 0] >= 0) & (t[:, 1] >= 0) & (t[:, 0] < 800) & (t[:, 1] < 640)
        worst = max(worst, np.hypot(*(t - e)[inside].T).max())
    return worst


def test_graf_from_the_images_alone_lands_within_1_5_px_of_the_truth(tmp_path, capsys):
    names = [f"img{k}.png" for k in (1, 2, 3, 4)]
    out, js, graph = tmp_path / "m.png", tmp_path / "a.json", tmp_path / "g.png"
    rc = main(["mosaic", *(str(shared("graf", n)) for n in names), "-o", str(out), "--save-alignment", str(js), "--graph", str(graph)])
    assert rc == 0
    captured = capsys.readouterr()
    for stage in ("mosaic features", "mosaic match", "alignment:", "mosaic blend"):
        assert stage in captured.err
    assert "aligned 4 of 4 images" in captured.out
    a = load_alignment(js)
    worst = graf_worst_error(a, names)
    print(f"graf img1-img4 from the images alone: worst {worst:.3f} px on {a.names[a.reference]}'s plane")
    # The bound asked of a mosaic from photographs; it includes the error of graf's own ground
    # truth (itself a fit), and the wall's ledge, off the plane, which some matches fall on.
    assert worst < 1.5, worst
    with PIL.open(graph) as g:
        assert g.size[0] > 500
    m = np.asarray(PIL.open(out))
    assert m.shape[2] == 4 and m[..., 3].mean() > 100


def test_an_unrelated_photograph_is_left_out_and_named(tmp_path, capsys):
    skdata = pytest.importorskip("skimage.data")
    other = tmp_path / "astronaut.png"
    PIL.fromarray(skdata.astronaut()).save(other)
    paths = [shared("graf", "img1.png"), str(other), shared("graf", "img2.png"), shared("graf", "img3.png")]
    js = tmp_path / "a.json"
    assert main(["mosaic", *map(str, paths), "-o", str(tmp_path / "m.png"), "--save-alignment", str(js), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "left out: astronaut.png: no pair with it was verified" in out
    assert "aligned 3 of 4 images" in out
    a = load_alignment(js)
    assert a.ref_from_image[1] is None and all(a.ref_from_image[k] is not None for k in (0, 2, 3))
    assert [a.names[k] for k, _, _ in a.left_out] == ["astronaut.png"]


def test_a_turning_camera_makes_a_cylindrical_panorama_from_matches(tmp_path, capsys):
    from test_panorama import F, correspondences, render, turn

    rs = turn()
    names = [f"view{k}.png" for k in range(len(rs))]
    for n, r in zip(names, rs):
        PIL.fromarray(render(r)).save(tmp_path / n)
    csv = tmp_path / "m.csv"
    write_matches(csv, names, correspondences(rs))
    out, js = tmp_path / "pano.png", tmp_path / "a.json"
    paths = [str(tmp_path / n) for n in names]
    assert main(["mosaic", *paths, "--matches", str(csv), "--surface", "auto", "-o", str(out), "--save-alignment", str(js), "--quiet"]) == 0
    cap = capsys.readouterr().out
    assert "(rotation)" in cap and "on a cylinder" in cap and "a full turn" in cap
    a = load_alignment(js)
    assert a.motion == "rotation" and abs(a.focal - F) < 0.01 * F
    pano = np.asarray(PIL.open(out))
    assert pano.shape[1] == round(2 * np.pi * a.focal) and pano.shape[2] == 4
    # Read back as a sphere from the file alone.
    sph = tmp_path / "sphere.png"
    assert main(["mosaic", *paths, "--homographies", str(js), "--surface", "sphere", "-o", str(sph), "--quiet"]) == 0
    assert np.asarray(PIL.open(sph)).shape[1] == pano.shape[1]
    # A planar alignment has no rotations for a cylinder.
    assert main(["mosaic", *paths[:2], "--homographies", "identity", "identity", "--surface", "cylinder", "-o", str(sph), "--quiet"]) == 2
