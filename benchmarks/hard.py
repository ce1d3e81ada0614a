"""Benchmark of hard surfaces against the torus (issue 10, point 6): build and trace per ray.

Usage: ``python benchmarks/hard.py [--size 160x120] [--repeat 2] [SURFACE ...]``.

Surfaces whose derivatives are infinite or undefined along whole lines or edges of the
domain — the superellipsoid with exponents 0.3, Kuen's surface on v ∈ [0, π], the pole
``z = 0.1/u`` (``tests/data/hard/``) — against the torus, at the same image size with each
surface's automatic (or sample) camera. Per surface: the tree (parts, singular leaves), the
build and the trace of all primary rays (no shading) on the threads numba has, their sum per
ray and its ratio to the torus's, hit rays, rays the tracer left unsettled after the
certified search of their unsettled parts (``UNSETTLED``), and what the tracer did per ray.
Ratios are within one run (the machine is shared).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from paratrace.core.camera import primary_rays
from paratrace.core.intersect import NODES, RETRIES, UNSETTLED, trace
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene
from paratrace.core.tree import LIMIT_SINGULAR, build_tree

HARD = Path(__file__).resolve().parent.parent / "tests" / "data" / "hard"
DEFAULT = ["torus", str(HARD / "superellipsoid.toml"), str(HARD / "kuen.toml"),
           str(HARD / "pole.toml")]


def measure(name: str, width: int, height: int, repeat: int) -> dict:
    """Best-of-``repeat`` build and trace of one surface's primary rays."""
    prep = prepare(load_scene(name))
    surface, kernels = prep.scene.surfaces[0].surface, prep.kernels[0]
    o, d = primary_rays(prep.camera, width, height)
    d = np.ascontiguousarray(d.reshape(-1, 3))
    tree = prep.trees[0]
    trace(tree, kernels, o, d[:64], options=prep.trace_options)      # compiled, warm
    build = trace_s = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        tree = build_tree(surface, prep.tree_options)
        build = min(build, time.perf_counter() - start)
        start = time.perf_counter()
        hits, counts = trace(tree, kernels, o, d, options=prep.trace_options)
        trace_s = min(trace_s, time.perf_counter() - start)
    n = len(d)
    leaf = tree.children[:, 0] < 0
    return {"name": surface.name, "parts": tree.parts,
            "singular": int(np.count_nonzero(leaf & (tree.flags & LIMIT_SINGULAR != 0))),
            "build": build, "trace": trace_s, "per_ray": (build + trace_s) / n,
            "hits": int(np.isfinite(hits[:, 0]).sum()), "rays": n,
            "unsettled": int(np.count_nonzero(counts[:, UNSETTLED])),
            "nodes": float(counts[:, NODES].mean()), "retries": float(counts[:, RETRIES].mean())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("surfaces", nargs="*", default=DEFAULT)
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args(argv)
    width, height = (int(x) for x in a.size.split("x"))
    rows = [measure(s, width, height, a.repeat) for s in a.surfaces]
    base = rows[0]["per_ray"]
    print(f"{width}x{height} primary rays; ratio = (build + trace) per ray against "
          f"{rows[0]['name']}'s")
    print(f"{'surface':24s} {'parts':>8s} {'singular':>8s} {'build s':>8s} {'trace s':>8s} "
          f"{'us/ray':>8s} {'ratio':>7s} {'hits':>6s} {'unsettled':>9s} {'nodes/ray':>9s} "
          f"{'retries/ray':>11s}")
    for r in rows:
        print(f"{r['name'][:24]:24s} {r['parts']:8d} {r['singular']:8d} {r['build']:8.3f} "
              f"{r['trace']:8.3f} {r['per_ray'] * 1e6:8.1f} {r['per_ray'] / base:7.1f} "
              f"{r['hits']:6d} {r['unsettled']:9d} {r['nodes']:9.1f} {r['retries']:11.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
