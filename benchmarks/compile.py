"""Benchmark of compile time against graph size (issue 11, point 10): what the limit
:data:`core.expr.MAX_COMPILE_OPERATIONS` is set from.

A surface ``x = u, y = v, z = sin(1*u+v) + ... + sin(n*u+v)`` (a balanced sum, as the
issue's 15 000-character formula) is generated for growing ``n``; for each, its operation
count after common subexpressions are merged (:func:`core.expr.check_compile_size`, the
number the limit is compared with) and the time a fresh process takes to generate and
compile its point and interval kernels into an empty kernel cache (core's own numba cache
warm, as on an installed machine). The table ends with the time per operation, so that the
growth beyond linear shows, and the largest ``n`` the default limit accepts.

Run: ``python benchmarks/compile.py [--terms 15 30 60 120] [--timeout 600]``. Sizes above
the limit are compiled with ``$PARATRACE_MAX_OPERATIONS`` raised for the child alone; a
child that runs past ``--timeout`` is stopped and reported as such.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from paratrace.core.cache import cache_root
from paratrace.core.expr import COMPILE_LIMIT_ENV, MAX_COMPILE_OPERATIONS, check_compile_size
from paratrace.core.scene import Surface

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, sys, time
from paratrace.core.scene import Surface
t0 = time.perf_counter()
k = Surface.from_formulas("u", "v", sys.argv[1], name="sines").kernels()
print(json.dumps({"seconds": time.perf_counter() - t0, "cached": k.cached}))
"""


def balanced(terms: list[str]) -> str:
    """``terms`` summed as a balanced tree of ``+`` (depth log2 of their number)."""
    if len(terms) == 1:
        return terms[0]
    h = len(terms) // 2
    return f"({balanced(terms[:h])} + {balanced(terms[h:])})"


def sines(n: int) -> str:
    """The issue's formula with ``n`` terms."""
    return balanced([f"sin({k}*u+v)" for k in range(1, n + 1)])


def operations(formula: str) -> int:
    """The operation count the limit is compared with (formulas and tangents, merged)."""
    s = Surface.from_formulas("u", "v", formula, name="sines")
    env = os.environ.pop(COMPILE_LIMIT_ENV, None)
    os.environ[COMPILE_LIMIT_ENV] = str(10 ** 9)
    try:
        return check_compile_size(s.graph, s.outputs, "sines")
    finally:
        os.environ.pop(COMPILE_LIMIT_ENV)
        if env is not None:
            os.environ[COMPILE_LIMIT_ENV] = env


def compile_seconds(formula: str, timeout: float) -> float | None:
    """Seconds a fresh process takes to compile the surface's kernels into an empty kernel
    cache (None past ``timeout``); core's own functions load from their usual, warm cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, PARATRACE_CACHE_DIR=cache, **{COMPILE_LIMIT_ENV: str(10 ** 9)})
        env.setdefault("NUMBA_CACHE_DIR", str(cache_root() / "numba"))
        try:
            r = subprocess.run([sys.executable, "-c", _CHILD, formula], cwd=ROOT, env=env,
                               capture_output=True, text=True, timeout=timeout, check=True)
        except subprocess.TimeoutExpired:
            return None
        out = json.loads(r.stdout.strip().splitlines()[-1])
        assert not out["cached"], "a fresh cache loaded the kernels instead of compiling"
        return out["seconds"]


def largest_accepted() -> int:
    """The most terms whose surface the default limit accepts (bisection on the count)."""
    lo, hi = 1, 2
    while operations(sines(hi)) <= MAX_COMPILE_OPERATIONS:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if operations(sines(mid)) <= MAX_COMPILE_OPERATIONS else (lo, mid)
    return lo


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--terms", type=int, nargs="+", default=[15, 30, 60, 120])
    ap.add_argument("--timeout", type=float, default=600.0,
                    help="seconds one compile may take before it is stopped")
    args = ap.parse_args(argv)
    print(f"compile time of generated kernels against graph size: sin(k*u+v), k = 1..terms, "
          f"summed; limit {MAX_COMPILE_OPERATIONS} operations = {largest_accepted()} terms")
    print(f"{'terms':>6} {'chars':>7} {'ops':>6} {'compile s':>10} {'ms/op':>7}  by default")
    for n in args.terms:
        f = sines(n)
        ops = operations(f)
        s = compile_seconds(f, args.timeout)
        seconds = f"{s:10.1f}" if s is not None else f"{'>' + str(int(args.timeout)):>10}"
        per = f"{1e3 * s / ops:7.1f}" if s is not None else f"{'':>7}"
        verdict = "accepted" if ops <= MAX_COMPILE_OPERATIONS else "refused"
        print(f"{n:6d} {len(f):7d} {ops:6d} {seconds} {per}  {verdict}", flush=True)


if __name__ == "__main__":
    main()
