"""The ITF1788 vectors (IEEE 1788 test suite): every result must contain the expected interval.

The Apache-2.0/permissive vectors are bundled in ``tests/data/itf1788``; the full set (with the
LGPL ones) is read from ``shared/testdata/itf1788`` beside the repository when it exists. The
check is the one of that folder's README ("What a test should check"): containment is
mandatory, tightness is only reported (``benchmarks/itf1788_tightness.py``).
"""

import json
import math
import struct
from pathlib import Path

import pytest
from paratrace.core import interval as iv

DATA = Path(__file__).resolve().parent / "data" / "itf1788"
SHARED = Path(__file__).resolve().parents[2] / "shared" / "testdata" / "itf1788"

# IEEE 1788 name -> the interval function (arguments in upstream order)
OPS = {
    "pos": iv.ipos, "neg": iv.ineg, "add": iv.iadd, "sub": iv.isub, "mul": iv.imul,
    "div": iv.idiv, "recip": iv.irecip, "sqr": iv.isqr, "sqrt": iv.isqrt, "pown": iv.ipown,
    "pow": iv.ipow, "exp": iv.iexp, "log": iv.ilog, "sin": iv.isin, "cos": iv.icos,
    "tan": iv.itan, "asin": iv.iasin, "acos": iv.iacos, "atan": iv.iatan, "atan2": iv.iatan2,
    "sinh": iv.isinh, "cosh": iv.icosh, "tanh": iv.itanh, "abs": iv.iabs, "min": iv.imin,
    "max": iv.imax, "intersection": iv.iintersect, "convexHull": iv.ihull,
}


def bound(s):
    """A bound of the vectors: ``float.hex`` text or ``"inf"``/``"-inf"``."""
    return float.fromhex(s)


def interval(v):
    """``None`` for ``"empty"``, else ``(lo, hi)``."""
    return None if v == "empty" else (bound(v[0]), bound(v[1]))


def ordinal(x):
    """Monotone integer code of a double (+0 and -0 both 0)."""
    i = struct.unpack("<q", struct.pack("<d", x))[0]
    return i if i >= 0 else -(i & 0x7FFFFFFFFFFFFFFF)


def check(res, exp):
    """``(contained, (ulp_lo, ulp_hi) | note)`` for a result and the expected interval.

    ``None`` is empty. The excess is ``math.inf`` for an infinite bound where a finite one was
    expected ("unbounded"); the note ``"non-empty for empty"`` marks a conservative result.
    """
    if exp is None:
        return True, ((0, 0) if res is None else "non-empty for empty")
    if res is None or math.isnan(res[0]) or math.isnan(res[1]):
        return False, None
    if not (res[0] <= exp[0] and exp[1] <= res[1]):
        return False, None

    def excess(r, e, lower):
        if r == e:
            return 0
        if math.isinf(r):
            return math.inf
        return ordinal(e) - ordinal(r) if lower else ordinal(r) - ordinal(e)

    return True, (excess(res[0], exp[0], True), excess(res[1], exp[1], False))


def load(folder, op):
    """The vectors of one op in ``folder`` (a list of dicts; empty if the file is missing)."""
    path = Path(folder) / f"{op}.jsonl"
    if not path.exists():
        return []
    with path.open() as f:
        return [json.loads(line) for line in f if line.strip()]


def evaluate(op, args):
    """Run ``op`` on the vector's ``args``: ``None`` for an empty result, else ``(lo, hi)``."""
    flat = []
    for a in args:
        if isinstance(a, int):
            flat.append(a)                   # pown's exponent
        else:
            a = interval(a)
            flat.extend((math.nan, math.nan) if a is None else a)
    lo, hi = OPS[op](*flat)
    if math.isnan(lo) and math.isnan(hi):
        return None
    return lo, hi


def containment_failures(folder, op):
    """``(n, failures)``: how many vectors and a readable line per vector not contained."""
    vectors = load(folder, op)
    failures = []
    for t in vectors:
        res = evaluate(op, t["args"])
        contained, _ = check(res, interval(t["expected"]))
        if not contained:
            failures.append(f"{t['source']}: {op}{tuple(t['args'])} = {res}, "
                            f"expected {t['expected']}")
    return len(vectors), failures


# The bundled (Apache-2.0 and permissive) vectors always; the full set, LGPL files included,
# where ../shared is beside the checkout (benchmarks/itf1788_tightness.py reports on it too).
_CASES = ([pytest.param(DATA, op, id=f"bundled-{op}") for op in OPS]
          + ([pytest.param(SHARED, op, id=f"full-{op}") for op in OPS] if SHARED.is_dir()
             else []))


@pytest.mark.parametrize(("folder", "op"), _CASES)
def test_result_contains_expected_enclosure(folder, op):
    n, failures = containment_failures(folder, op)
    assert n > 0, f"no {op} vectors in {folder}"
    assert not failures, (f"{len(failures)} of {n} {op} results do not contain the expected "
                          "interval:\n" + "\n".join(failures[:40]))
