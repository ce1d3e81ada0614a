"""Tightness of core.interval on the ITF1788 vectors: a table per op.

Usage: ``python benchmarks/itf1788_tightness.py [DIR]``. DIR defaults to the full set in
``../shared/testdata/itf1788`` beside the repository, else the bundled ``tests/data/itf1788``.

Columns: vectors, containment failures, median and maximum width excess in ulps (per vector the
larger of the two bounds' excess, over the contained results with finite excess), how many
results were unbounded where the expected bound is finite, and how many were non-empty where
the expected result is empty. The checks are the ones of ``tests/test_interval_itf1788.py``.
"""

import math
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))   # for the helpers in tests/

from tests.test_interval_itf1788 import (  # noqa: E402
    DATA,
    OPS,
    SHARED,
    check,
    evaluate,
    interval,
    load,
)


def op_row(folder, op):
    """``(n, fails, median, max, unbounded, nonempty)`` for one op."""
    vectors = load(folder, op)
    fails = unbounded = nonempty = 0
    excess = []
    for t in vectors:
        contained, note = check(evaluate(op, t["args"]), interval(t["expected"]))
        if not contained:
            fails += 1
        elif note == "non-empty for empty":
            nonempty += 1
        elif math.isinf(max(note)):
            unbounded += 1
        else:
            excess.append(max(note))
    med = statistics.median(excess) if excess else 0
    return len(vectors), fails, med, (max(excess) if excess else 0), unbounded, nonempty


def main(argv):
    folder = Path(argv[1]) if len(argv) > 1 else (SHARED if SHARED.is_dir() else DATA)
    print(f"ITF1788 tightness of core.interval, vectors from {folder}")
    head = ("op", "n", "fails", "median ulp", "max ulp", "unbounded", "non-empty for empty")
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    total = [0, 0, 0, 0]
    for op in OPS:
        n, fails, med, mx, unb, ne = op_row(folder, op)
        if n == 0:
            continue
        print(f"| {op} | {n} | {fails} | {med:g} | {mx} | {unb} | {ne} |")
        for i, v in enumerate((n, fails, unb, ne)):
            total[i] += v
    print(f"| **total** | {total[0]} | {total[1]} | | | {total[2]} | {total[3]} |")
    return 1 if total[1] else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
