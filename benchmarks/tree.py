"""Benchmark of the tree of parts (Sects. 2 and 4): build time, parts per second, memory.

Usage: ``python benchmarks/tree.py [--surfaces cycloid raindrop goblet] [--repeat 5]``.

For each surface at the default options: the warm build time (best of ``--repeat``, kernels
and the tree builder already compiled), split into subdivision and reduction (the build with
``reduce = False`` in the same run is the baseline), parts and leaves per second, bytes per
part; then parts, leaves and depth as the tolerance halves. The paper built the goblet's 512
parts and the cycloid's 3437 "in a few seconds" on a VAXstation 3100.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

from paratrace.core.config import TreeOptions
from paratrace.core.scene import load_surface
from paratrace.core.tree import build_tree


def best_build(surface, options, repeat):
    """(best seconds, tree) over ``repeat`` builds."""
    best, tree = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        tree = build_tree(surface, options)
        best = min(best, time.perf_counter() - t0)
    return best, tree


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--surfaces", nargs="+", default=["cycloid", "raindrop", "goblet", "boy"])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--halvings", type=int, default=4)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    build_tree(load_surface("sphere"))          # compiles (or loads) the builder once
    print(f"tree builder compile/load: {time.perf_counter() - t0:.2f} s (first call)")
    d = TreeOptions()
    print(f"\nwarm build at the default options (tolerance {d.tolerance}), best of "
          f"{args.repeat}")
    print(f"{'surface':10s} {'parts':>7s} {'leaves':>7s} {'depth':>5s} {'build s':>8s} "
          f"{'no-reduce s':>11s} {'reduce/all':>10s} {'parts/s':>9s} {'B/part':>7s}")
    for name in args.surfaces:
        s = load_surface(name)
        s.kernels()
        build_tree(s)
        full, tree = best_build(s, d, args.repeat)
        plain, _ = best_build(s, replace(d, reduce=False), args.repeat)
        print(f"{name:10s} {tree.parts:7d} {tree.leaves:7d} {tree.depth:5d} {full:8.4f} "
              f"{plain:11.4f} {(full - plain) / full:10.2f} {tree.parts / full:9.0f} "
              f"{tree.nbytes / tree.parts:7.0f}")
    print("\ngrowth as the tolerance halves (warm, best of 3)")
    print(f"{'surface':10s} {'tolerance':>9s} {'parts':>8s} {'leaves':>8s} {'depth':>5s} "
          f"{'build s':>8s} {'leaves x':>8s}")
    for name in args.surfaces:
        s = load_surface(name)
        prev = None
        for k in range(args.halvings + 1):
            tol = d.tolerance / 2 ** k
            sec, tree = best_build(s, replace(d, tolerance=tol), 3)
            grow = f"{tree.leaves / prev:8.2f}" if prev else f"{'':8s}"
            print(f"{name:10s} {tol:9.4f} {tree.parts:8d} {tree.leaves:8d} {tree.depth:5d} "
                  f"{sec:8.4f} {grow}")
            prev = tree.leaves
    return 0


if __name__ == "__main__":
    sys.exit(main())
