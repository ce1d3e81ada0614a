"""Benchmark of ``--cluster`` (issue 12): render and verify on 1 and 2 local workers, and
what each task costs beside its work.

Usage: ``python benchmarks/cluster.py [--scene cycloid] [--size 1920x1080]
[--verify-size 160x120] [--workers 1 2]``. The numbers are wall seconds on this machine; run
it on an idle machine (the workers are processes, one numba thread each).

Reported, per number of local workers: the render of ``--size`` (tasks of one band of
:data:`core.render.BAND_ROWS` rows) and the verify of ``--verify-size`` (the certified
reference dominates), each once cold (the workers compile or load the kernels and build
their trees) and once warm (kept, :data:`app.cluster.KEEP`), beside the same work in this
process. Then the per-task overhead that the speed-up on a large cluster depends on: the
scheduler's round trip for an empty task, the size of the scene as sent
(:class:`app.cluster.SceneData`) and of one band's result, the kernels' load from the disk
cache in a fresh process, and the tree: built on the worker (tree cache off), loaded from the
tree cache, or pickled and sent from the client (the alternative to building it there).
"""

from __future__ import annotations

import argparse
import pickle
import statistics
import subprocess
import sys
import time
from dataclasses import replace

from distributed import Client, LocalCluster
from paratrace.app.cluster import Cluster, SceneData
from paratrace.core.config import TraceOptions, TreeOptions
from paratrace.core.render import bands, prepare, render, render_rows
from paratrace.core.scene import load_scene
from paratrace.core.tree import build_tree
from paratrace.core.verify import verify


def _size(text):
    w, h = text.lower().split("x")
    return int(w), int(h)


def timed(f, *args, **kw):
    t0 = time.perf_counter()
    out = f(*args, **kw)
    return time.perf_counter() - t0, out


def _noop():
    return None


def _fresh_kernel_load(scene_name: str) -> float:
    """Seconds to load the scene's kernels (and the tracer's) from the disk cache in a new
    Python process: what a fresh worker pays once."""
    code = ("import time; t0 = time.perf_counter(); "
            "from paratrace.core.scene import load_scene; "
            "from paratrace.core import intersect, reference; "
            f"[p.surface.kernels() for p in load_scene({scene_name!r}).surfaces]; "
            "print(time.perf_counter() - t0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="cycloid")
    ap.add_argument("--size", type=_size, default=(1920, 1080))
    ap.add_argument("--verify-size", type=_size, default=(160, 120))
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    width, height = args.size
    vw, vh = args.verify_size
    scene = load_scene(args.scene)
    scene.render = replace(scene.render, width=width, height=height, samples=1)
    tree_opts, trace_opts = TreeOptions(), TraceOptions()

    # this process: the baseline
    prep = prepare(scene)
    render(prep, 64, 48)                                   # compiled
    local_render, image = timed(render, prep)
    local_verify, _ = timed(verify, prep, vw, vh)
    print(f"{args.scene} {width}x{height}: {image.stats['rays']} rays; verify at {vw}x{vh}")
    print()
    print("| where | render cold s | render warm s | verify warm s | render speed-up |")
    print("|---|---|---|---|---|")
    print(f"| this process | | {local_render:.2f} | {local_verify:.2f} | 1.00 |")
    data = SceneData.of(scene)
    for n in args.workers:
        with Cluster(f"local:{n}") as cluster:
            cold, _ = timed(cluster.render, data, tree_opts, trace_opts)
            warm, (img, _) = timed(cluster.render, data, tree_opts, trace_opts)
            vdata = replace(data, camera=prep.camera)
            timed(cluster.rays, vdata, tree_opts, trace_opts, vw, vh)
            vwarm, _ = timed(cluster.rays, vdata, tree_opts, trace_opts, vw, vh)
        same = all(a.tobytes() == b.tobytes() for a, b in
                   zip(image.channels().values(), img.channels().values(), strict=True))
        print(f"| {n} local worker{'s' * (n > 1)} | {cold:.2f} | {warm:.2f} | {vwarm:.2f} | "
              f"{local_render / warm:.2f}{'' if same else ' (DIFFERENT IMAGE)'} |")

    # per-task overhead
    print()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as lc, Client(lc) as client:
        client.submit(_noop, pure=False).result()
        trips = [timed(lambda: client.submit(_noop, pure=False).result())[0]
                 for _ in range(30)]
        tree = prep.trees[0]
        blob = pickle.dumps(tree)
        send, _ = timed(lambda: client.scatter(tree, broadcast=True))
        unpickle, _ = timed(pickle.loads, blob)
    first, stop = bands(height)[len(bands(height)) // 2]
    band_s, band = timed(render_rows, prep, first, stop, width, height, 1)
    surface = scene.surfaces[0].surface
    build, _ = timed(build_tree, surface, tree_opts)
    from paratrace.core.tree_cache import cached_tree
    cached_tree(surface, tree_opts)
    load, _ = timed(cached_tree, surface, tree_opts)
    kernels = _fresh_kernel_load(args.scene)
    print("| per-task cost | value |")
    print("|---|---|")
    print(f"| scheduler round trip, empty task (median of 30) | "
          f"{1e3 * statistics.median(trips):.1f} ms |")
    print(f"| scene sent (SceneData, pickled) | {len(pickle.dumps(data)) / 1e3:.1f} kB |")
    print(f"| one band's result ({stop - first} rows, pickled) | "
          f"{len(pickle.dumps(band)) / 1e6:.2f} MB |")
    print(f"| one band's work ({stop - first}x{width} rays, one thread here) | "
          f"{band_s:.3f} s |")
    print(f"| kernels loaded from the disk cache, fresh process (once per worker) | "
          f"{kernels:.2f} s |")
    print(f"| tree built on the worker (once per worker and scene) | {build:.3f} s |")
    print(f"| tree loaded from the tree cache | {load:.3f} s |")
    print(f"| tree shipped instead: {len(blob) / 1e6:.1f} MB pickled, scatter to 1 worker + "
          f"unpickle | {send + unpickle:.3f} s |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
