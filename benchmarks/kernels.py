"""Benchmark of the generated kernels (issue: formula language and kernels).

Reports, in one run on this machine:

* cold compile time and cached load time of the cycloid's kernels (fresh processes with an
  empty and then a warm kernel cache), and the cold compile time of the largest sample
  (Boy's surface);
* point-kernel and interval-kernel throughput in millions of (u, v) per second on one core,
  beside a hand-written numba version of the same cycloid formulas, as ratios.  The
  generated kernels are timed both called directly (inlined, as a specialised caller
  would) and through a first-class function argument (as the compiled-once tree builder and
  tracer call them).

Run: ``python benchmarks/kernels.py [--n 2000000] [--repeat 5]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np
from paratrace.core import interval as iv
from paratrace.core.codegen import INTERVAL_FN, POINT_FN
from paratrace.core.scene import load_surface

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, time
t0 = time.perf_counter()
from paratrace.core.scene import load_surface
s = load_surface({name!r})
t1 = time.perf_counter()
k = s.kernels()
t2 = time.perf_counter()
print(json.dumps({{"import_and_parse": t1 - t0, "kernels": t2 - t1, "cached": k.cached,
                  "nodes": len(s.graph.nodes)}}))
"""


def compile_times(name: str, cache: str, numba_cache: str | None = None) -> dict:
    env = dict(os.environ, PARATRACE_CACHE_DIR=cache)
    if numba_cache:  # also recompile core/'s interval functions: a fresh installation
        env["NUMBA_CACHE_DIR"] = numba_cache
    r = subprocess.run([sys.executable, "-c", _CHILD.format(name=name)], cwd=ROOT, env=env,
                       capture_output=True, text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


# -- hand-written cycloid kernels -------------------------------------------------------

@numba.njit(error_model="numpy")
def hand_point(u, v, p):
    su, cu, sv, cv = math.sin(u), math.cos(u), math.sin(v), math.cos(v)
    a, b = 1.0 - su, 1.0 - sv
    return (u + cu, a, 0.0, v + cv, 0.0, b,
            -0.5 * a * b, 0.5 * cu * b, 0.5 * a * cv)


@numba.njit(error_model="numpy")
def hand_interval(ulo, uhi, vlo, vhi, p):
    sul, suh = iv.isin(ulo, uhi)
    cul, cuh = iv.icos(ulo, uhi)
    svl, svh = iv.isin(vlo, vhi)
    cvl, cvh = iv.icos(vlo, vhi)
    xl, xh = iv.iadd(ulo, uhi, cul, cuh)
    yl, yh = iv.iadd(vlo, vhi, cvl, cvh)
    al, ah = iv.isub(1.0, 1.0, sul, suh)
    bl, bh = iv.isub(1.0, 1.0, svl, svh)
    hal, hah = iv.imul(-0.5, -0.5, al, ah)
    zl, zh = iv.imul(hal, hah, bl, bh)
    t1l, t1h = iv.imul(0.5, 0.5, cul, cuh)
    zul, zuh = iv.imul(t1l, t1h, bl, bh)
    t2l, t2h = iv.imul(0.5, 0.5, cvl, cvh)
    zvl, zvh = iv.imul(al, ah, t2l, t2h)
    return (xl, xh, al, ah, 0.0, 0.0, yl, yh, 0.0, 0.0, bl, bh, zl, zh, zul, zuh, zvl, zvh,
            0.0)


def make_point_loop(fn):
    @numba.njit(error_model="numpy")
    def loop(u, v, p):
        s = 0.0
        for k in range(u.size):
            r = fn(u[k], v[k], p)
            s += r[0] + r[1] + r[2] + r[3] + r[4] + r[5] + r[6] + r[7] + r[8]
        return s
    return loop


def make_interval_loop(fn):
    @numba.njit(error_model="numpy")
    def loop(u, v, p):
        s = 0.0
        for k in range(u.size):
            r = fn(u[k], u[k] + 1e-3, v[k], v[k] + 1e-3, p)
            for j in range(18):
                s += r[j]
        return s
    return loop


@numba.njit(numba.float64(POINT_FN, numba.float64[::1], numba.float64[::1],
                          numba.float64[::1]), error_model="numpy")
def point_loop_fnarg(fn, u, v, p):
    s = 0.0
    for k in range(u.size):
        r = fn(u[k], v[k], p)
        s += r[0] + r[1] + r[2] + r[3] + r[4] + r[5] + r[6] + r[7] + r[8]
    return s


@numba.njit(numba.float64(INTERVAL_FN, numba.float64[::1], numba.float64[::1],
                          numba.float64[::1]), error_model="numpy")
def interval_loop_fnarg(fn, u, v, p):
    s = 0.0
    for k in range(u.size):
        r = fn(u[k], u[k] + 1e-3, v[k], v[k] + 1e-3, p)
        for j in range(18):
            s += r[j]
    return s


def best(f, repeat):
    f()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2_000_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as nbc:
        fresh = compile_times("cycloid", cache, nbc)
    with tempfile.TemporaryDirectory() as cache:
        cold = compile_times("cycloid", cache)
        warm = compile_times("cycloid", cache)
        boy = compile_times("boy", cache)
        boy_warm = compile_times("boy", cache)
    print("compile (fresh processes, kernel cache emptied first)")
    print(f"  cycloid  fresh install (interval functions compiled too) {fresh['kernels']:.2f} s")
    print(f"  cycloid  cold {cold['kernels']:.2f} s  cached {warm['kernels']:.3f} s "
          f"(cached={warm['cached']}; import+parse {warm['import_and_parse']:.2f} s)")
    print(f"  boy      cold {boy['kernels']:.2f} s  cached {boy_warm['kernels']:.3f} s "
          f"({boy['nodes']} graph nodes)")

    s = load_surface("cycloid")
    k = s.kernels()
    p = np.zeros(1)
    rng = np.random.default_rng(0)
    u = rng.uniform(0, 5 * math.pi, args.n)
    v = rng.uniform(0, 5 * math.pi, args.n)
    # same results first
    assert np.allclose(make_point_loop(hand_point)(u[:1000], v[:1000], p),
                       make_point_loop(k.point)(u[:1000], v[:1000], p))
    rows = []
    for label, hand, gen_direct, gen_arg in (
            ("point", make_point_loop(hand_point), make_point_loop(k.point),
             lambda: point_loop_fnarg(k.point, u, v, p)),
            ("interval", make_interval_loop(hand_interval), make_interval_loop(k.interval),
             lambda: interval_loop_fnarg(k.interval, u, v, p))):
        th = best(lambda hand=hand: hand(u, v, p), args.repeat)
        td = best(lambda g=gen_direct: g(u, v, p), args.repeat)
        ta = best(gen_arg, args.repeat)
        rows.append((label, th, td, ta))
    n = args.n / 1e6
    print(f"throughput, one core, {args.n} random (u,v) in [0,5pi]^2, best of {args.repeat}")
    print(f"  {'kernel':9s} {'hand M/s':>9s} {'gen M/s':>9s} {'gen/hand':>9s} "
          f"{'fn-arg M/s':>11s} {'fn-arg/hand':>12s}")
    for label, th, td, ta in rows:
        print(f"  {label:9s} {n / th:9.1f} {n / td:9.1f} {th / td:9.2f} {n / ta:11.1f} "
              f"{th / ta:12.2f}")
    print("(ratios > 1 mean the generated kernel is faster than the hand-written one)")


if __name__ == "__main__":
    main()
