"""Collections of files as Dask graphs: the same results on threads in this process, on a
LocalCluster, and on a scheduler with two workers started as separate processes (as on a real
cluster); per-file failures reported without stopping the run; a worker killed mid-run retried."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from camgeom.batch import map_files  # noqa: E402
from camgeom.imageio import read_image, write_image  # noqa: E402


def checksum(path: str, scale: float) -> float:
    """A task: a number computed from the file (module level, so workers can import it)."""
    img = read_image(path)
    return float(np.asarray(img, dtype=np.float64).sum() * scale)


def die_once(path: str, marker_dir: str) -> str:
    """A task whose first run on the file kills its worker process (as a crash or an OOM kill)."""
    marker = Path(marker_dir) / (Path(path).name + ".died")
    if Path(path).name == "img2.png" and not marker.exists():
        marker.write_text(str(os.getpid()))
        os._exit(1)
    return Path(path).name


@pytest.fixture
def files(tmp_path, rng):
    paths = []
    for i in range(6):
        p = tmp_path / f"img{i}.png"
        write_image(p, rng.integers(0, 256, (20, 30, 3), dtype=np.uint8))
        paths.append(str(p))
    bad = tmp_path / "broken.png"
    bad.write_text("not an image")
    paths.insert(3, str(bad))
    return paths


def _values(report):
    return [(Path(r.path).name, r.ok, r.value) for r in report.results]


def test_threads_report_every_file_and_go_on_after_failures(files):
    seen = []
    rep = map_files(checksum, files, 0.5, progress=lambda d, t: seen.append((d, t)))
    assert [Path(r.path).name for r in rep.results] == [Path(p).name for p in files]
    assert list(rep.failures) == [files[3]] and "broken.png" in files[3]
    assert "not an image file camgeom reads" in rep.failures[files[3]]
    want = [checksum(p, 0.5) for p in files if "broken" not in p]
    assert [r.value for r in rep.succeeded] == want
    assert seen[-1] == (len(files), len(files))
    assert "6 of 7 files done" in rep.summary() and "1 failed" in rep.markdown()


def test_a_local_cluster_gives_the_same_results(files):
    local = map_files(checksum, files, 0.5)
    cluster = map_files(checksum, files, 0.5, workers=2)
    assert _values(cluster) == _values(local)


def _start_cluster(tmp_path):
    sched_file = tmp_path / "scheduler.json"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [
        subprocess.Popen(
            [*dask, "--host", "127.0.0.1", "--port", "0", "--scheduler-file", str(sched_file), "--no-dashboard"],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    for _ in range(200):
        if sched_file.exists() and sched_file.stat().st_size > 0:
            break
        time.sleep(0.05)
    worker = [sys.executable, "-m", "distributed.cli.dask_worker"]
    for _ in range(2):
        # no nanny: a killed worker stays dead, so the retry must happen on the other one
        procs.append(
            subprocess.Popen(
                [*worker, "--scheduler-file", str(sched_file), "--nthreads", "1", "--no-dashboard", "--no-nanny"],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
    return sched_file, procs


def _stop(procs):
    for p in procs[:0:-1]:
        p.kill()  # workers: nothing of theirs needs a graceful end
    for p in procs[:1]:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def test_scheduler_and_workers_as_separate_processes(files, tmp_path):
    import json

    from distributed import Client

    sched_file, procs = _start_cluster(tmp_path)
    try:
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        remote = map_files(checksum, files, 0.5, scheduler=address)
        assert _values(remote) == _values(map_files(checksum, files, 0.5))
        # a worker dies on one file: Dask retries the task and the output is complete
        markers = tmp_path / "markers"
        markers.mkdir()
        rep = map_files(die_once, [p for p in files if "broken" not in p], str(markers), scheduler=address)
        assert (markers / "img2.png.died").exists()
        assert [r.value for r in rep.results] == [f"img{i}.png" for i in range(6)] and not rep.failures
    finally:
        _stop(procs)
        shutil.rmtree(tmp_path / "dask-scratch-space", ignore_errors=True)
