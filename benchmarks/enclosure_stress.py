"""Stress test of the enclosures (Sect. 2): many more sampled points than the unit tests.

For every sample surface, both enclosure kinds, with and without the bottom-up reduction, it
builds the tree and samples ``--points-per-node`` points in every node (leaves and inner
nodes: corners, edge midpoints, the centre, points a few ulps inside the edges and around the
split point, uniform points), then checks each against all four enclosures of the node with the
rigorous interval test of ``tests/test_enclosure.py`` (the same numba checker): the
outward-rounded interval m_k·S(u, v) must meet every slab. The float view (point kernel, small
slack) is counted beside it.

Reports per surface: nodes, points sampled and defined, point-in-enclosure checks, points
outside (must be 0), seconds. Exit status 1 if any point is outside.

Run: ``python benchmarks/enclosure_stress.py [--points-per-node 128] [--surfaces torus klein]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))   # for the helpers in tests/

from paratrace.core.config import TreeOptions  # noqa: E402
from paratrace.core.scene import load_surface, sample_names  # noqa: E402
from paratrace.core.tree import build_tree  # noqa: E402

from tests.test_enclosure import (  # noqa: E402
    CHECKS,
    CONFIGS,
    DEFINED,
    FLOAT_CHECKS,
    SAMPLED,
    check_trees,
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points-per-node", type=int, default=128,
                    help="points sampled in every node (default 128)")
    ap.add_argument("--surfaces", nargs="*", default=None,
                    help="sample surfaces to test (default: all)")
    ap.add_argument("--tolerance", type=float, default=TreeOptions().tolerance,
                    help="subdivision tolerance of the trees (TreeOptions.tolerance)")
    ap.add_argument("--seed", type=int, default=12345)
    args = ap.parse_args(argv)
    names = args.surfaces or sample_names()
    unknown = set(names) - set(sample_names())
    if unknown:
        ap.error(f"unknown surface(s): {', '.join(sorted(unknown))}")

    print(f"{'surface':10s} {'nodes':>7s} {'sampled':>11s} {'defined':>11s} "
          f"{'checks':>11s} {'outside':>8s} {'float out':>9s} {'build s':>8s} {'check s':>8s}")
    total = {"sampled": 0, "defined": 0, "checks": 0, "float": 0, "outside": 0,
             "float_outside": 0}
    failures = []
    start = time.perf_counter()
    for name in names:
        surface = load_surface(name)
        surface.kernels()
        t0 = time.perf_counter()
        trees = {f"{kind}{'' if red else ' unreduced'}":
                 build_tree(surface, TreeOptions(tolerance=args.tolerance, enclosure=kind,
                                                 reduce=red))
                 for kind, red in CONFIGS}
        t1 = time.perf_counter()
        tree = next(iter(trees.values()))
        check = check_trees(surface.kernels(), trees, args.points_per_node, seed=args.seed,
                            slack=1e-9 * tree.scale)
        t2 = time.perf_counter()
        c = check.counts
        print(f"{name:10s} {tree.parts:7d} {c[SAMPLED]:11,d} {c[DEFINED]:11,d} "
              f"{c[CHECKS]:11,d} {check.outside:8d} {check.float_outside:9d} "
              f"{t1 - t0:8.2f} {t2 - t1:8.2f}", flush=True)
        total["sampled"] += int(c[SAMPLED])
        total["defined"] += int(c[DEFINED])
        total["checks"] += int(c[CHECKS])
        total["float"] += int(c[FLOAT_CHECKS])
        total["outside"] += check.outside
        total["float_outside"] += check.float_outside
        if check.outside:
            failures.append(f"{name}: {check.describe()}")
        if check.float_outside:
            failures.append(f"{name} (float view): {check.describe(float_view=True)}")
    seconds = time.perf_counter() - start
    print(f"total: {total['sampled']:,} points sampled ({total['defined']:,} defined), "
          f"{total['checks']:,} point-in-enclosure checks of 3 slabs, "
          f"{total['outside']} outside; float view: {total['float']:,} slab checks, "
          f"{total['float_outside']} outside; {seconds:.1f} s")
    for line in failures:
        print("FAIL", line)
    return 1 if total["outside"] else 0


if __name__ == "__main__":
    sys.exit(main())
