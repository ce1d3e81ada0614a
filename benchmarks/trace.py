"""Benchmark of the tracer (Sect. 4): primary rays per second beside Embree on a tessellation.

Usage: ``python benchmarks/trace.py [--surfaces torus raindrop cycloid] [--size 1000x750]
[--mesh 512] [--tolerances 0.25 0.1 0.05] [--pov 200x150]``. Embree comes from the optional
``embreex`` package (``pip install ".[bench]"``); without it that column is left out. POV-Ray
3.7 (Debian package ``povray``), where installed, renders its ``parametric`` object with the
same formulas and pixel rays at the ``--pov`` size on one thread (it is far slower; the scene
is ``paratrace.app.povray``'s, as in ``paratrace tradeoff``), and its rays per second per
thread (from POV-Ray's trace time) are compared with paratrace's on one thread.

For each surface, with the camera of its sample file, all primary rays of the image are
intersected (no shading) with paratrace's tree on 1 and on 2 threads, and with Embree's BVH
over an N×N (u, v) grid of the same surface (2·N² triangles, built once, single-threaded
``rtcIntersect1M`` through embreex), in the same run. Reported: rays per second, the ratios
to Embree on 1 and 2 threads, Newton iterations per hit ray, nodes visited per ray and
failures; then where paratrace's time goes on one thread (:func:`where_the_time_goes`):
traversal with Newton, one-root proofs and retries (rays that retry, sub-parts per retried ray,
time per retried ray), shading of a render pass, and the rates of hit rays and of miss rays
traced apart.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace

import numba
import numpy as np
from paratrace.app import povray
from paratrace.core.camera import primary_rays
from paratrace.core.config import TraceOptions, TreeOptions
from paratrace.core.intersect import FAILURES, ITERATIONS, NODES, RETRIES, trace
from paratrace.core.render import prepare, render
from paratrace.core.scene import load_scene


def best_of(repeat, f, *args, **kw):
    """(best seconds, result) of ``f(*args, **kw)`` over ``repeat`` calls."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f(*args, **kw)
        best = min(best, time.perf_counter() - t0)
    return best, out


def embree_rays_per_second(surface, o, d, n_mesh, repeat):
    """(rays/s, hits, build seconds) of Embree on an n×n grid tessellation, or None."""
    try:
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh
    except ImportError:
        return None
    u = np.linspace(surface.u[0], surface.u[1], n_mesh + 1)
    v = np.linspace(surface.v[0], surface.v[1], n_mesh + 1)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    pts, _, _ = surface.evaluate(uu, vv)
    a, b = pts[:-1, :-1], pts[1:, :-1]
    c, e = pts[1:, 1:], pts[:-1, 1:]
    tri = np.concatenate([np.stack([a, b, c], axis=2).reshape(-1, 3, 3),
                          np.stack([a, c, e], axis=2).reshape(-1, 3, 3)]).astype(np.float32)
    t0 = time.perf_counter()
    scene = rtcs.EmbreeScene()
    TriangleMesh(scene, tri)
    oo = np.ascontiguousarray(np.broadcast_to(o, d.shape), dtype=np.float32)
    dd = np.ascontiguousarray(d, dtype=np.float32)
    scene.run(oo[:1], dd[:1])                     # the BVH is built on the first query
    build = time.perf_counter() - t0
    sec, res = best_of(repeat, scene.run, oo, dd, output=1)
    return len(d) / sec, int((res["geomID"] >= 0).sum()), build


def povray_rays_per_second(prep, w, h):
    """(rays/s on one thread, trace seconds, whole run seconds) of POV-Ray's parametric object
    at accuracy 0.001 (:mod:`paratrace.app.povray`: the same formulas and pixel rays), or
    None where povray is not installed or fails (one line on stderr)."""
    if not povray.available():
        return None
    try:
        got = povray.run(povray.scene_text(prep, w, h, 0.001), w, h)
    except povray.PovrayError as err:
        print(f"POV-Ray left out: {err}", file=sys.stderr)
        return None
    return w * h / max(got.trace_seconds, 1e-3), got.trace_seconds, got.wall_seconds


def _share(part, whole):
    return f"{100 * max(0.0, part) / whole:5.0f}%" if whole > 0 else "    -"


def where_the_time_goes(tree, kern, o, d, repeat, full_seconds, hits, counts):
    """One thread: the trace time split by runs that switch stages off, plus hit/miss rates.

    traversal + Newton = a run without the one-root proofs and retries; proofs + retries =
    the full run less that. (A run capped at one Newton step is no measure of the traversal
    alone: its rays fail and walk on through more leaves.) Retried rays, their sub-parts and
    the time per retried ray come from the same runs."""
    bare = replace(TraceOptions(), retry_depth=0)
    sec_bare, _ = best_of(repeat, trace, tree, kern, o[None], d, options=bare)
    hit = np.isfinite(hits[:, 0])
    retried = counts[:, RETRIES] > 0
    rates = []
    for sel in (hit, ~hit):
        if sel.any():
            sec, _ = best_of(repeat, trace, tree, kern, o[None], np.ascontiguousarray(d[sel]))
            rates.append(sel.sum() / sec)
        else:
            rates.append(float("nan"))
    n_retried = int(retried.sum())
    return {
        "traversal_newton": sec_bare, "proofs_retries": full_seconds - sec_bare,
        "retried_rays": n_retried,
        "subparts_per_retried": counts[retried, RETRIES].mean() if n_retried else 0.0,
        "us_per_retried": 1e6 * (full_seconds - sec_bare) / n_retried if n_retried else 0.0,
        "hit_rate": rates[0], "miss_rate": rates[1],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--surfaces", nargs="+", default=["torus", "raindrop", "cycloid"])
    ap.add_argument("--size", default="1000x750")
    ap.add_argument("--mesh", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--tolerances", type=float, nargs="+", default=[TreeOptions().tolerance])
    ap.add_argument("--pov", default="200x150", help="POV-Ray image size ('' to skip)")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    threads = numba.config.NUMBA_NUM_THREADS
    print(f"primary rays at {w}x{h}, best of {args.repeat}; numba threads available: "
          f"{threads}")
    head = (f"{'surface':9s} {'tol':>5s} {'leaves':>7s} {'build s':>7s} {'1 thr Mr/s':>10s} "
            f"{'2 thr Mr/s':>10s} {'Embree Mr/s':>11s} {'1thr/Emb':>8s} {'2thr/Emb':>8s} "
            f"{'it/hit':>6s} {'nodes/ray':>9s} {'fail/ray':>8s}")
    rows, split = [], []
    for name in args.surfaces:
        scene = load_scene(name)
        surface = scene.surfaces[0].surface
        for tol in args.tolerances:
            prep = prepare(scene, TreeOptions(tolerance=tol))
            tree, kern = prep.trees[0], prep.kernels[0]
            o, d = primary_rays(prep.camera, w, h)
            d = d.reshape(-1, 3)
            trace(tree, kern, o[None], d[:1000])          # compile/load once
            rates = []
            for nt in (1, min(2, threads)):
                numba.set_num_threads(nt)
                sec, (hits, counts) = best_of(args.repeat, trace, tree, kern, o[None], d)
                rates.append(len(d) / sec)
            numba.set_num_threads(1)
            parts = where_the_time_goes(tree, kern, o, d, args.repeat, len(d) / rates[0],
                                        hits, counts)
            # shading: a render pass of the scene at this size, less its tracing
            stats = render(prep, w, h).stats
            numba.set_num_threads(threads)
            hit = np.isfinite(hits[:, 0])
            it_hit = counts[hit, ITERATIONS].mean() if hit.any() else 0.0
            emb = embree_rays_per_second(surface, o, d, args.mesh, args.repeat)
            emb_rate = emb[0] if emb else float("nan")
            rows.append(f"{name:9s} {tol:5.3f} {tree.leaves:7d} {prep.build_seconds:7.3f} "
                        f"{rates[0] / 1e6:10.3f} {rates[-1] / 1e6:10.3f} {emb_rate / 1e6:11.3f} "
                        f"{rates[0] / emb_rate:8.3f} {rates[-1] / emb_rate:8.3f} {it_hit:6.2f} "
                        f"{counts[:, NODES].mean():9.1f} {counts[:, FAILURES].mean():8.4f}")
            full = len(d) / rates[0]
            shade = max(0.0, stats["render_seconds"] - stats["trace_seconds"])
            split.append(
                f"{name:9s} {_share(parts['traversal_newton'], full):>11s} "
                f"{_share(parts['proofs_retries'], full)} "
                f"{parts['retried_rays']:7d} {100 * parts['retried_rays'] / len(d):6.2f}% "
                f"{parts['subparts_per_retried']:8.1f} {parts['us_per_retried']:8.1f} "
                f"{_share(shade, stats['render_seconds'])} "
                f"{parts['hit_rate'] / 1e6:8.3f} {parts['miss_rate'] / 1e6:8.3f}")
            if emb:
                rows.append(f"{'':9s} Embree {args.mesh}x{args.mesh} grid: {emb[1]} hits "
                            f"(paratrace {int(hit.sum())}), BVH build {emb[2]:.3f} s")
            if args.pov and tol == args.tolerances[0]:
                pw, ph = (int(x) for x in args.pov.split("x"))
                pov = povray_rays_per_second(prep, pw, ph)
                if pov:
                    rows.append(f"{'':9s} POV-Ray 3.7 parametric at {pw}x{ph}, 1 thread: "
                                f"{pov[0]:.0f} rays/s ({pov[1]:.1f} s tracing, {pov[2]:.1f} s "
                                f"in all); paratrace 1 thread / POV-Ray = "
                                f"{rates[0] / pov[0]:.0f}x")
    print(head)
    print("\n".join(rows))
    print()
    print("where the time goes (1 thread; shares of the trace time, shading of a render pass):")
    print(f"{'surface':9s} {'trav+newton':>11s} {'proofs':>6s} {'retried':>7s} "
          f"{'rays':>7s} {'sub/ray':>8s} {'us/ray':>8s} {'shade':>6s} {'hit Mr/s':>8s} "
          f"{'miss Mr/s':>8s}")
    print("\n".join(split))
    print("trav+newton: a run without one-root proofs and retries; proofs: the proofs and "
          "retries beyond it; retried: rays that split a leaf, sub/ray: "
          "sub-parts enclosed per such ray, us/ray: proof+retry time per such ray")
    return 0


if __name__ == "__main__":
    sys.exit(main())
