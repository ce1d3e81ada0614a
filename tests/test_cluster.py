"""``--cluster``: the same pictures and verdicts, bit for bit, from a Dask cluster (issue 12).

One LocalCluster of two worker processes serves the module (one numba thread each, the
kernels' cache shared with this process through ``PARATRACE_CACHE_DIR``); every command runs
through :func:`app.cli.main` twice, here and on the cluster, and the outputs are compared.
"""

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from distributed import Client, LocalCluster, WorkerPlugin
from paratrace.app.cli import main
from paratrace.app.cluster import SceneData
from paratrace.app.images import read_exr
from paratrace.core.render import prepare, render
from paratrace.core.scene import SAMPLE_DIR, load_scene

SIZE = "48x36"
TIMINGS = ("seconds", "rays_per_second")


@pytest.fixture(scope="module")
def cluster():
    """The scheduler's address and a client of a LocalCluster of two worker processes."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}) as lc, \
            Client(lc, set_as_default=False) as client:
        yield lc.scheduler_address, client


def _untimed(stats: dict) -> dict:
    return {k: v for k, v in stats.items() if not any(t in k for t in TIMINGS)}


def _render(tmp_path, name, extra, tag):
    exr, stats = tmp_path / f"{tag}.exr", tmp_path / f"{tag}.json"
    assert main(["render", name, "--size", SIZE, "-o", str(exr), "--stats", str(stats),
                 "--quiet", *extra]) == 0
    return read_exr(exr), json.loads(stats.read_text())


def _assert_same_render(here, there):
    (a, sa), (b, sb) = here, there
    assert list(a) == list(b)
    for channel in a:
        assert a[channel].tobytes() == b[channel].tobytes(), channel
    assert _untimed(sa) == _untimed(sb)


@pytest.mark.parametrize("name, extra", [("cycloid", []), ("goblet", ["--samples", "2"]),
                                         ("tori", [])])
def test_a_render_on_the_cluster_is_bit_identical(cluster, tmp_path, name, extra):
    address, _ = cluster
    here = _render(tmp_path, name, extra, "here")
    there = _render(tmp_path, name, [*extra, "--cluster", address], "there")
    _assert_same_render(here, there)
    assert there[1]["primary_rays"] == 48 * 36 * (2 if extra else 1)


@pytest.mark.parametrize("name", ["cycloid", "tori"])
def test_verify_on_the_cluster_counts_as_locally(cluster, capsys, name):
    address, _ = cluster
    results = []
    for extra in ([], ["--cluster", address]):
        main(["verify", name, "--size", "32x24", "--json", *extra])
        results.append(_untimed(json.loads(capsys.readouterr().out)))
    assert results[0] == results[1]
    assert results[0]["rays"] == 32 * 24


def test_paratrace_cluster_sets_the_default(cluster, tmp_path, monkeypatch):
    from paratrace.app import cluster as module

    address, _ = cluster
    here = _render(tmp_path, "sphere", [], "here")
    monkeypatch.setenv("PARATRACE_CLUSTER", address)
    calls = []
    original = module.Cluster.render
    monkeypatch.setattr(module.Cluster, "render",
                        lambda self, *a, **k: calls.append(self.address) or original(self, *a, **k))
    there = _render(tmp_path, "sphere", [], "there")
    assert calls == [address]
    _assert_same_render(here, there)


class _KillOnce(WorkerPlugin):
    """Kill the worker's process shortly after it starts a render task, once (a flag file)."""

    name = "paratrace-kill-once"

    def __init__(self, flag: str):
        self.flag = flag

    def setup(self, worker):
        self.worker = worker

    def transition(self, key, start, finish, **kwargs):
        name = key if isinstance(key, str) else str(key)
        if finish == "executing" and "render_task" in name and not os.path.exists(self.flag):
            with open(self.flag, "w") as f:
                f.write(str(os.getpid()))
            threading.Timer(0.05, os.kill, (os.getpid(), signal.SIGKILL)).start()


def test_a_worker_killed_while_its_band_runs_changes_nothing(cluster, tmp_path):
    address, client = cluster
    flag = tmp_path / "killed"
    extra = ["--samples", "4"]
    here = _render(tmp_path, "tori", extra, "here")
    client.register_plugin(_KillOnce(str(flag)))
    try:
        there = _render(tmp_path, "tori", [*extra, "--cluster", address], "there")
    finally:
        client.unregister_worker_plugin(_KillOnce.name)
    assert flag.exists()                          # a worker did die during the job
    _assert_same_render(here, there)
    client.wait_for_workers(2, timeout=60)        # the nanny brought it back


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys):
    out = tmp_path / "x.png"
    start = time.monotonic()
    rc = main(["render", "sphere", "--size", "8x6", "-o", str(out), "--cluster",
               "tcp://127.0.0.1:9"])
    took = time.monotonic() - start
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists() and list(tmp_path.iterdir()) == []
    assert len(err.splitlines()) == 1 and "tcp://127.0.0.1:9" in err, err
    assert took < 30, took                        # the connect timeout, not a hang


@pytest.mark.parametrize("address", ["local:0", "local:x", "local"])
def test_a_bad_local_cluster_is_one_line_and_exit_2(tmp_path, capsys, address):
    assert main(["render", "sphere", "-o", str(tmp_path / "x.png"), "--cluster",
                 address]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "local:N" in err


def test_animation_frames_on_the_cluster_are_bit_identical(cluster, tmp_path):
    address, _ = cluster
    frames = {}
    for tag, extra in (("here", []), ("there", ["--cluster", address])):
        folder = tmp_path / tag
        assert main(["animate", "torus", "-o", str(folder), "--frames", "3", "--orbit", "60",
                     "--param", "r=0.3:0.45", "--size", "24x18", "--frame-format", "exr",
                     "--quiet", *extra]) == 0
        frames[tag] = [read_exr(p) for p in sorted(folder.iterdir())]
    assert len(frames["here"]) == len(frames["there"]) == 3
    for a, b in zip(frames["here"], frames["there"], strict=True):
        for channel in a:
            assert a[channel].tobytes() == b[channel].tobytes(), channel


def test_tradeoff_on_the_cluster_judges_as_locally(cluster, tmp_path, monkeypatch):
    from paratrace.core import tradeoff

    address, _ = cluster
    monkeypatch.setattr(tradeoff, "SWEEP", {"max_iterations": [1, 10]})
    tables = []
    for tag, extra in (("here", []), ("there", ["--cluster", address])):
        csv = tmp_path / f"{tag}.csv"
        assert main(["tradeoff", "sphere", "--size", "16x12", "--time-size", "16x12",
                     "--meshes", "--povray", "0.01", "--csv", str(csv), *extra]) == 0
        tables.append([line.split(",") for line in csv.read_text().splitlines()])
    head = tables[0][0]
    keep = [k for k, h in enumerate(head) if "seconds" not in h and h != "pareto"]
    for a, b in zip(*tables, strict=True):
        assert [a[k] for k in keep] == [b[k] for k in keep]
    # the defaults and two settings, and POV-Ray's point (run on the client) where installed
    assert len(tables[0]) == 1 + 3 + (shutil.which("povray") is not None)


def _render_prepared(prep):
    return render(prep)


def test_a_prepared_scene_pickles_into_a_fresh_process(cluster):
    _, client = cluster
    scene = load_scene("tori")
    scene.render = type(scene.render)(24, 18)
    prep = prepare(scene)
    here = render(prep)
    there = client.submit(_render_prepared, pickle.loads(pickle.dumps(prep)),
                          pure=False).result()
    for channel, values in here.channels().items():
        assert values.tobytes() == there.channels()[channel].tobytes(), channel


def test_the_scene_travels_as_text_not_paths(tmp_path):
    folder = tmp_path / "scenes"
    folder.mkdir()
    shutil.copy(SAMPLE_DIR / "scenes" / "tori.toml", folder / "tori.toml")
    shutil.copy(SAMPLE_DIR / "torus.toml", tmp_path / "torus.toml")
    scene = load_scene(folder / "tori.toml")
    data = SceneData.of(scene)
    shutil.rmtree(tmp_path / "scenes")
    (tmp_path / "torus.toml").unlink()
    again = data.scene()                          # nothing left on disk to read
    assert [p.surface.name for p in again.surfaces] == [p.surface.name for p in scene.surfaces]
    assert [p.surface.x for p in again.surfaces] == [p.surface.x for p in scene.surfaces]
    assert again.lights == scene.lights and again.camera == scene.camera
    assert "/" not in repr(data.files)            # file names, never paths


def test_without_cluster_nothing_imports_dask(tmp_path):
    code = ("import sys; from paratrace.app.cli import main; "
            f"rc = main(['render', 'sphere', '--size', '8x6', '-o', {str(tmp_path / 'a.png')!r},"
            " '--quiet']); "
            "assert rc == 0, rc; "
            "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed'));"
            " assert not bad, bad")
    env = {k: v for k, v in os.environ.items() if k != "PARATRACE_CLUSTER"}
    subprocess.run([sys.executable, "-c", code], check=True, env=env, timeout=600)
    assert (tmp_path / "a.png").exists()


def test_the_cluster_sums_the_same_counters_as_a_band_by_band_render():
    """The seam: bands rendered separately and assembled in any order give the image."""
    from paratrace.core.render import Canvas, bands, render_rows, summary

    scene = load_scene("tori")
    scene.render = type(scene.render)(20, 70)
    prep = prepare(scene)
    whole = render(prep)
    canvas = Canvas(20, 70, 1)
    for start, stop in reversed(bands(70)):
        canvas.add(render_rows(prep, start, stop, 20, 70, 1))
    parts = canvas.image(summary(prep))
    for channel, values in whole.channels().items():
        assert np.array_equal(values, parts.channels()[channel], equal_nan=True), channel
    assert _untimed(whole.stats) == _untimed(parts.stats)


def _pretend_another_version(on: bool) -> None:
    """Run on a worker: its paratrace answers the probe as another version (or again as
    itself)."""
    import paratrace.app.cluster as cluster_module
    if on:
        cluster_module._real_probe = cluster_module.probe
        cluster_module.probe = lambda: ("0.0.0", "f" * 40)
    elif hasattr(cluster_module, "_real_probe"):
        cluster_module.probe = cluster_module._real_probe


@pytest.mark.parametrize("failure", ["version", "import"])
def test_workers_that_cannot_run_this_paratrace_are_one_line_and_exit_2(cluster, tmp_path,
                                                                        capsys, failure):
    """Workers with another paratrace (version or core fingerprint), or whose probe fails
    (a worker without paratrace cannot unpickle it): one line naming the fix, exit 2, no
    file written."""
    address, client = cluster
    if failure == "version":
        client.run(_pretend_another_version, True)
    else:
        client.run(_break_the_probe, True)
    try:
        out = tmp_path / "x.png"
        rc = main(["render", "sphere", "--size", "8x6", "-o", str(out), "--cluster",
                   address])
    finally:
        client.run(_pretend_another_version, False)
        client.run(_break_the_probe, False)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and list(tmp_path.iterdir()) == [], err
    assert len(err.splitlines()) == 1, err
    assert ("install the same" in err) and address in err, err


def _break_the_probe(on: bool) -> None:
    """Run on a worker: its probe raises ImportError, as a worker without paratrace's
    dependencies would (or works again)."""
    import paratrace.app.cluster as cluster_module
    if on:
        cluster_module._real_probe_i = cluster_module.probe

        def probe():
            raise ImportError("No module named 'numba'")
        cluster_module.probe = probe
    elif hasattr(cluster_module, "_real_probe_i"):
        cluster_module.probe = cluster_module._real_probe_i
