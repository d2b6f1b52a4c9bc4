"""Features and matches across a collection as one Dask graph: the same features, matches and
inliers as the in-process loop (camgeom.detect_features, match_features, find_homography; and
stitch.match_pairs), a corrupt file and the pairs it is in reported while the run goes on, a
LocalCluster giving the same, and the CLI writing a matches CSV that 'camgeom mosaic' reads."""

from __future__ import annotations

from pathlib import Path

import camgeom
import numpy as np
import pytest
from camgeom.cli import main
from camgeom.imageio import read_image, write_image
from conftest import shared

pytest.importorskip("distributed")

from camgeom.batch import match_collection  # noqa: E402
from camgeom.stitch import match_pairs, read_matches  # noqa: E402

#: Fewer features than SIFT finds in graf: the same code path, a faster test.
MAX_FEATURES = 800


@pytest.fixture(scope="module")
def collection(tmp_path_factory):
    """graf img1-img3 at half size (written as PNG), with a corrupt file between them."""
    folder = tmp_path_factory.mktemp("collection")
    paths = []
    for k in (1, 2, 3):
        img = read_image(shared("graf", f"img{k}.png"))
        p = folder / f"img{k}.png"
        write_image(p, np.ascontiguousarray(img[::2, ::2]))
        paths.append(str(p))
    bad = folder / "corrupt.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\x00" * 64)
    paths.insert(2, str(bad))
    return paths


def _loop(paths, verify):
    """The same job as a plain loop in this process."""
    feats = {}
    for k, p in enumerate(paths):
        try:
            feats[k] = camgeom.detect_features(read_image(p), max_features=MAX_FEATURES)
        except camgeom.CamgeomError:
            pass
    out = {}
    for a in feats:
        for b in feats:
            if a < b:
                m = camgeom.match_features(feats[a], feats[b])
                pa, pb = feats[a].points[m.indices[:, 0]], feats[b].points[m.indices[:, 1]]
                if verify:
                    fit = camgeom.find_homography(pa, pb, method="ransac")
                    pa, pb = pa[fit.inliers], pb[fit.inliers]
                out[(a, b)] = (pa, pb)
    return feats, out


@pytest.mark.parametrize("verify", [True, False])
def test_threads_give_the_loops_matches_and_report_the_corrupt_file(collection, verify):
    seen = []
    rep = match_collection(collection, features={"max_features": MAX_FEATURES}, verify=verify, progress=lambda d, t: seen.append((d, t)))
    feats, want = _loop(collection, verify)
    # every file in order; the corrupt one failed with its reason, the others give their counts
    assert [r.path for r in rep.files.results] == collection
    assert [r.value for r in rep.files.succeeded] == [len(f) for f in feats.values()]
    assert list(rep.files.failures) == [collection[2]]
    # all 6 pairs are reported: the 3 with the corrupt file as not matched, naming it
    assert [(p.a, p.b) for p in rep.pairs] == [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)]
    for p in rep.pairs:
        if 2 in (p.a, p.b):
            assert not p.ok and "corrupt.png has no features" in p.error
    got = {(a, b): (pa, pb) for a, b, pa, pb in rep.matches()}
    assert set(got) == set(want) == {(0, 1), (0, 3), (1, 3)}
    for key, (pa, pb) in want.items():
        # the same Rust functions on the same inputs (seeded RANSAC): the same points, exactly
        np.testing.assert_array_equal(got[key][0], pa)
        np.testing.assert_array_equal(got[key][1], pb)
    # each file's task and each pair's task counted once
    assert seen == [(k, 4 + 6) for k in range(1, 4 + 6 + 1)]
    assert "corrupt.png" in rep.markdown() and "3 of 6 pairs matched" in rep.summary()
    if not verify:
        # stitch.match_pairs on the images read in memory: the same correspondences
        good = [p for p in collection if "corrupt" not in p]
        images = [read_image(p) for p in good]
        ref = match_pairs(images, max_features=MAX_FEATURES)
        renumber = {0: 0, 1: 1, 2: 3}
        assert [(renumber[a], renumber[b]) for a, b, _, _ in ref] == sorted(got)
        for a, b, pa, pb in ref:
            np.testing.assert_array_equal(got[(renumber[a], renumber[b])][0], pa)


def test_a_pair_without_enough_matches_is_reported_not_raised(tmp_path, collection):
    blank = tmp_path / "blank.png"
    write_image(blank, np.full((200, 300), 128, np.uint8))
    rep = match_collection([collection[0], str(blank)], features={"max_features": MAX_FEATURES})
    assert rep.files.results[1].value == 0
    assert not rep.pairs[0].ok and "only 0 matches, at least 8 needed" in rep.pairs[0].error
    assert rep.matches() == []


def test_a_local_cluster_gives_the_same_matches(collection):
    local = match_collection(collection, features={"max_features": MAX_FEATURES})
    cluster = match_collection(collection, features={"max_features": MAX_FEATURES}, workers=2)
    assert [(r.path, r.ok, r.value) for r in cluster.files.results] == [(r.path, r.ok, r.value) for r in local.files.results]
    assert [(p.a, p.b, p.ok, p.matches, p.inliers) for p in cluster.pairs] == [(p.a, p.b, p.ok, p.matches, p.inliers) for p in local.pairs]
    for x, y in zip(cluster.matches(), local.matches()):
        np.testing.assert_array_equal(x[2], y[2])
        np.testing.assert_array_equal(x[3], y[3])


def test_bad_arguments_are_refused(collection):
    with pytest.raises(camgeom.InvalidArgumentError, match="at least 2 images"):
        match_collection(collection[:1])
    with pytest.raises(camgeom.InvalidArgumentError, match="pairs: expected pairs of distinct"):
        match_collection(collection, pairs=[(0, 0)])
    with pytest.raises(camgeom.InvalidArgumentError, match="min_matches"):
        match_collection(collection, min_matches=2)
    with pytest.raises(camgeom.InvalidArgumentError, match="at most one"):
        match_collection(collection, workers=2, scheduler="tcp://127.0.0.1:1")


def test_cli_matches_a_collection_into_a_csv_mosaic_reads(tmp_path, collection, capsys):
    out, report, feats = tmp_path / "m.csv", tmp_path / "report.md", tmp_path / "feats"
    argv = ["batch", "match", *collection, "-o", str(out), "--report", str(report), "--max-features", str(MAX_FEATURES), "--features-dir", str(feats)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "features and pairs [" in captured.err
    assert "failed: " + collection[2] in captured.out and "3 of 6 pairs matched" in captured.out
    rep = match_collection(collection, features={"max_features": MAX_FEATURES})
    back = read_matches(out, [Path(p).name for p in collection])
    assert [(a, b) for a, b, _, _ in back] == [(a, b) for a, b, _, _ in rep.matches()]
    for (_, _, pa, pb), (_, _, qa, qb) in zip(back, rep.matches()):
        # the CSV keeps 6 decimals
        np.testing.assert_allclose(pa, qa, atol=1e-6)
        np.testing.assert_allclose(pb, qb, atol=1e-6)
    assert "corrupt.png" in report.read_text()
    saved = np.load(feats / "img1.png.features.npz")
    assert saved["descriptors"].shape == (rep.files.results[0].value, 128) and list(saved["size"]) == [400, 320]
    # the CSV feeds the mosaic's alignment
    assert main(["mosaic", *[p for p in collection if "corrupt" not in p], "--matches", str(out), "-o", str(tmp_path / "m.png"), "--quiet"]) == 0


def test_cli_features_of_a_collection(tmp_path, collection, capsys):
    assert main(["batch", "features", *collection, "-o", str(tmp_path / "f"), "--quiet", "--max-features", "50"]) == 0
    out = capsys.readouterr().out
    assert "3 of 4 files done" in out and "failed: " + collection[2] in out
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == [f"img{k}.png.features.npz" for k in (1, 2, 3)]
    # bad input: one line, exit code 2
    assert main(["batch", "match", collection[0], "-o", str(tmp_path / "x.csv")]) == 2
    assert "expected at least 2 images" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["batch", "match", *collection, "-o", str(tmp_path / "x.csv"), "--workers", "0"])
