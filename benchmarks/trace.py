"""Benchmark of the tracer (Sect. 4): rays per second beside Embree, and where the time goes.

Usage: ``python benchmarks/trace.py [--surfaces torus raindrop cycloid] [--size 1000x750]
[--mesh 512] [--tolerances 0.1] [--repeat 3] [--pov 200x150] [--no-split]``. Embree comes
from the optional ``embreex`` package (``pip install ".[bench]"``); without it that column is
left out. POV-Ray 3.7 (Debian package ``povray``), where installed, renders its
``parametric`` object with the same formulas and pixel rays at the ``--pov`` size on one
thread (it is far slower; the scene is ``paratrace.app.povray``'s, as in ``paratrace
tradeoff``), and its rays per second per thread (from POV-Ray's trace time) are compared with
paratrace's on one thread.

Throughput. For each surface, with the camera of its sample file, all primary rays of the
image are intersected (no shading) with paratrace's tree on 1 and on 2 threads (wall clock),
and with Embree's BVH over an N×N (u, v) grid of the same surface (2·N² triangles, built
once, single-threaded ``rtcIntersect1M`` through embreex), in the same run. Reported: rays
per second, the ratios to Embree on 1 and 2 threads, Newton iterations per hit ray, nodes
visited per ray and failures.

Where the time goes (issue 10, point 5; ``--no-split`` skips it). Nothing inside the kernels
is timed: the split comes from whole calls of :func:`paratrace.core.intersect.trace` that
differ in one thing, each timed in CPU seconds (``time.process_time``) on one thread, best of
``--repeat``, the runs interleaved round by round so that a change in the machine's load hits
them all alike.

- Ray classes: one full pass classifies every primary ray by its per-ray counts: *retried*
  (it split a leaf, ``RETRIES > 0``, or was left unsettled), else *hit* or *miss*
  (:func:`ray_classes`).
- In place: a class is traced with the image's other rays given ``tmax = 0`` (they end at
  their first node test). The image's tiles stay as they are (a tile's shared walk is the
  same as long as one of its rays is traced), so the class's rays do exactly the work they do
  in the whole image; the script checks that their hits and counts equal the whole image's,
  bit for bit, and prints any difference (traced apart instead, with tiles of their own, up
  to a quarter of the retried rays of a sample scene do other work, and a few percent of the
  hit rays end a last bit elsewhere: the order in which a ray meets its tile's leaves
  decides which Newton run converges first). A run with every ray so masked gives what a ray
  costs that does nothing (the call's setup, and per ray the kernel's calls and its results
  written: the *overhead* column); that share of the masked rays is taken off a class's
  time. A tile holding rays of two classes is walked in each class's run, so the classes'
  times need not add up to the whole image's (the sum is printed below the class table).
- Stages: runs that take a stage away (:class:`paratrace.core.config.TraceOptions`, read in
  ``core/intersect.py``): *no proofs* (``retry_depth=0``) keeps the traversal, the leaf
  Newton and the first one-root proof (the root lies in the leaf, and the leaf's stored S_u,
  S_v make the ray's Jacobian regular), and drops the further proofs, the retries and the
  certified search of unsettled rays; *start only* (also ``max_iterations=1``,
  ``newton_tolerance=0.5``) accepts each entered leaf's start point, from its parallelogram,
  at once. Differences of two runs over the same rays give the stages (:data:`CAPTION` says
  exactly what each column holds, and its caveats): they add up to the full trace, and with
  the shading of a render pass to 100%: a pass of :func:`paratrace.core.render.render`
  less its primary rays traced as it traces them (:func:`paratrace.core.render.nearest`,
  band by band), both in CPU seconds. (The pass's own ``render_seconds`` less its
  ``trace_seconds`` is wall clock: on a loaded machine it counts the time others run.)
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace

import numba
import numpy as np
from paratrace.app import povray
from paratrace.core.camera import primary_rays
from paratrace.core.config import TraceOptions, TreeOptions
from paratrace.core.intersect import FAILURES, ITERATIONS, NODES, RETRIES, UNSETTLED, T, trace
from paratrace.core.render import bands, nearest, prepare, render
from paratrace.core.scene import load_scene

#: The stage runs, each taking one more stage away (module docstring).
FULL = TraceOptions()
NO_PROOFS = replace(FULL, retry_depth=0)
START_ONLY = replace(NO_PROOFS, max_iterations=1, newton_tolerance=0.5)

#: The ray classes, disjoint (:func:`ray_classes`).
CLASSES = ("miss", "hit", "retried")

#: What each column of the time split measures, printed under it.
CAPTION = """\
CPU seconds on one thread, best of N; shares of trace + shade (they add up to 100%).
overhead: every ray given tmax = 0, so that it ends at its first node test: trace's setup
  (copies, tiles, result arrays) and, per ray, the kernel's calls and the writing of its results.
traversal: the 'start only' run (retry_depth=0, max_iterations=1, newton_tolerance=0.5) less
  overhead: the walk of the tree and of the tiles, each entered leaf's start point from its
  parallelogram (one evaluation and one solve) and first one-root proof (root in the leaf, the
  leaf's stored S_u, S_v). Every entered leaf yields a hit there, so a ray ends at the first leaf
  it enters: a miss that enters a leaf visits fewer nodes than in the full run (notes below).
newton: 'no proofs' (retry_depth=0) less 'start only': Newton's steps after the start, and the
  walk on past the leaves where it fails.
proofs: full less 'no proofs', on the rays that never retry (traced in place): the further
  one-root proofs (the leaf holds no point of the ray before the new hit; a root beside the
  leaf is the only one of the widened region).
retries: the same difference on the retried rays: the leaf split for the ray (its sub-parts
  enclosed afresh), the certified search of unsettled rays and these rays' proofs, less the
  walk on that 'no proofs' does instead where Newton failed.
left: full less 'no proofs' on the whole image, less proofs and retries: what the classes' runs,
  timed apart, do not add up to (noise; negative where a class's work, traced in place among
  masked rays, costs more than among the image's other rays).
shade: a render pass (core.render.render) less its primary rays traced alone as it traces
  them (core.render.nearest, band by band): the camera's rays, shading, normals, image
  assembly, and the secondary rays of a scene that has them.
retried: rays that split a leaf or were left unsettled; sub/ray: retried sub-parts and certified
  search boxes per such ray (RETRIES); us/ray: 'retries' per such ray.
hit, miss Mr/s: rays of the class (not retried) per second of the class traced in place (a tile
  holding rays of two classes is walked in each class's run)."""


def best_of(repeat, f, *args, **kw):
    """(best wall seconds, result) of ``f(*args, **kw)`` over ``repeat`` calls."""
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


def ray_classes(hits, counts):
    """The rays of each class of :data:`CLASSES`, as masks, from one full pass's results:
    retried (a leaf split for the ray, or a part left unsettled), else hit or miss."""
    retried = (counts[:, RETRIES] > 0) | (counts[:, UNSETTLED] > 0)
    hit = np.isfinite(hits[:, T])
    return {"miss": ~hit & ~retried, "hit": hit & ~retried, "retried": retried}


def timed_trace(tree, kern, o, d, options, mask=None, reference=None, differ=None):
    """A run of :func:`best_interleaved`: all primary rays traced with ``options``, CPU
    seconds. With ``mask``, only those rays are traced (the others get ``tmax = 0``), and
    the first run's results on them are compared with ``reference`` (the whole image's
    ``(hits, counts)`` with the same options); a difference is appended to ``differ``."""
    tmax = math.inf if mask is None else np.where(mask, math.inf, 0.0)
    checked = []

    def run():
        t0 = time.process_time()
        hits, counts = trace(tree, kern, o[None], d, 0.0, tmax, options)
        sec = time.process_time() - t0
        if mask is None:
            return sec, (hits, counts)
        if reference is not None and not checked:
            checked.append(True)
            bad = ~np.all((hits[mask] == reference[0][mask])
                          | (np.isnan(hits[mask]) & np.isnan(reference[0][mask])), axis=1)
            bad |= np.any(counts[mask] != reference[1][mask], axis=1)
            if bad.any():
                differ.append(f"{int(bad.sum())} of {int(mask.sum())} rays traced in place "
                              f"differ from the whole image's")
        return sec, None
    return run


def timed_render(prep, w, h):
    """A run of :func:`best_interleaved`: a render pass, CPU seconds."""
    def run():
        t0 = time.process_time()
        render(prep, w, h)
        return time.process_time() - t0, None
    return run


def timed_render_tracing(prep, w, h):
    """A run of :func:`best_interleaved`: the primary rays of a render pass traced as
    :func:`paratrace.core.render.render` traces them (:func:`paratrace.core.render.nearest`
    on each band of rows, :func:`paratrace.core.render.bands`), CPU seconds."""
    samples = prep.scene.render.samples
    origin, dirs = primary_rays(prep.camera, w, h, samples)

    def run():
        t0 = time.process_time()
        for first, stop in bands(h):
            d = dirs[first:stop].reshape(-1, 3)
            nearest(prep, np.broadcast_to(origin, d.shape).copy(), d)
        return time.process_time() - t0, None
    return run


def best_interleaved(runs, repeat):
    """Every round's seconds and the first result of each of ``runs`` (name: a call
    returning ``(seconds, result)``), all of them called once per round, ``repeat``
    rounds."""
    rounds = {name: [] for name in runs}
    first = {}
    for _ in range(repeat):
        for name, run in runs.items():
            sec, out = run()
            rounds[name].append(sec)
            first.setdefault(name, out)
    return rounds, first


def time_split(prep, o, d, w, h, hits, counts, repeat):
    """Where one thread's time goes (module docstring): a dict of seconds and counts.

    ``hits``, ``counts`` are a full pass's results for the rays ``o + t d``."""
    tree, kern = prep.trees[0], prep.kernels[0]
    classes = ray_classes(hits, counts)
    kept = ~classes["retried"]
    full = (hits, counts)
    no_proofs = trace(tree, kern, o[None], d, options=NO_PROOFS)     # the reference, untimed
    differ = []
    runs = {
        "full": timed_trace(tree, kern, o, d, FULL),
        "no proofs": timed_trace(tree, kern, o, d, NO_PROOFS),
        "start only": timed_trace(tree, kern, o, d, START_ONLY),
        "masked": timed_trace(tree, kern, o, d, FULL, np.zeros(len(d), bool)),
        "render": timed_render(prep, w, h),
        "render tracing": timed_render_tracing(prep, w, h),
    }
    in_place = {**{c: (FULL, classes[c], full) for c in CLASSES},
                "kept": (FULL, kept, full), "kept no proofs": (NO_PROOFS, kept, no_proofs),
                "retried no proofs": (NO_PROOFS, classes["retried"], no_proofs)}
    for name, (options, mask, ref) in in_place.items():
        if mask.any():
            runs[name] = timed_trace(tree, kern, o, d, options, mask, ref, differ)
    rounds, first = best_interleaved(runs, repeat)
    sec = {name: min(r) for name, r in rounds.items()}
    n = len(d)
    per_masked = sec["masked"] / n

    def alone(name):
        """Seconds of the in-place run ``name`` less its masked rays' share (0: no rays)."""
        if name not in sec:
            return 0.0
        return sec[name] - per_masked * (n - int(in_place[name][1].sum()))

    retried = classes["retried"]
    n_retried = int(retried.sum())
    proofs = sec.get("kept", 0.0) - sec.get("kept no proofs", 0.0)
    retries = sec.get("retried", 0.0) - sec.get("retried no proofs", 0.0)
    start_counts = first["start only"][1]
    ended_elsewhere = ~((no_proofs[0][:, T] == hits[:, T])
                        | (np.isinf(no_proofs[0][:, T]) & np.isinf(hits[:, T])))
    return {
        "full": sec["full"], "overhead": sec["masked"],
        "traversal": sec["start only"] - sec["masked"],
        "newton": sec["no proofs"] - sec["start only"],
        "proofs": proofs, "retries": retries,
        "left": sec["full"] - sec["no proofs"] - proofs - retries,
        "shade": sec["render"] - sec["render tracing"],
        "classes": {c: (classes[c], alone(c)) for c in CLASSES},
        "retried_rays": n_retried,
        "subparts_per_retried": counts[retried, RETRIES].mean() if n_retried else 0.0,
        "us_per_retried": 1e6 * retries / n_retried if n_retried else 0.0,
        "nodes": (counts[:, NODES].mean(), no_proofs[1][:, NODES].mean(),
                  start_counts[:, NODES].mean()),
        "start_steps": start_counts[:, ITERATIONS].mean(),
        "ended_elsewhere": int(ended_elsewhere.sum()),
        "counts": counts, "differ": differ, "seconds": sec,
        "spread": float(np.median(rounds["full"]) / sec["full"]),
    }


def _share(part, whole):
    return f"{100 * part / whole:5.1f}%" if whole > 0 else "     -"


def _rate(rays, seconds):
    return f"{rays / seconds / 1e6:8.3f}" if rays and seconds > 0 else f"{'-':>8s}"


SPLIT_HEAD = (f"{'surface':9s} {'tol':>5s} {'total s':>7s} {'overhd':>6s} {'trav':>6s} "
              f"{'newton':>6s} "
              f"{'proofs':>6s} {'retry':>6s} {'left':>6s} {'shade':>6s} {'retried':>7s} "
              f"{'rays':>6s} {'sub/ray':>7s} {'us/ray':>7s} {'hit Mr/s':>8s} {'miss Mr/s':>9s}")


def split_row(name, tol, s, n):
    """One row of the time split (:func:`time_split`'s ``s``) of ``n`` rays."""
    total = s["full"] + s["shade"]
    (hit, t_hit), (miss, t_miss) = s["classes"]["hit"], s["classes"]["miss"]
    return (f"{name:9s} {tol:5.3f} {total:7.3f} {_share(s['overhead'], total)} "
            f"{_share(s['traversal'], total)} "
            f"{_share(s['newton'], total)} {_share(s['proofs'], total)} "
            f"{_share(s['retries'], total)} {_share(s['left'], total)} "
            f"{_share(s['shade'], total)} {s['retried_rays']:7d} "
            f"{100 * s['retried_rays'] / n:5.2f}% {s['subparts_per_retried']:7.1f} "
            f"{s['us_per_retried']:7.1f} {_rate(int(hit.sum()), t_hit)} "
            f"{_rate(int(miss.sum()), t_miss):>9s}")


def split_notes(name, s):
    """The caveats of one row, measured: nodes per ray of the three stage runs, rays that
    end elsewhere without the proofs, any ray traced in place that differs, and how far the
    full trace's rounds spread."""
    full, bare, start = s["nodes"]
    notes = [f"{name}: nodes/ray full {full:.2f}, no proofs {bare:.2f}, start only "
             f"{start:.2f} ({start / full:.2f}x; {s['start_steps']:.3f} Newton steps/ray "
             f"left); {s['ended_elsewhere']} rays end elsewhere without proofs and retries; "
             f"the full trace's median round {s['spread']:.2f}x its best (the machine's load)"]
    notes += [f"{name}: {line}" for line in s["differ"]]
    return notes


CLASS_HEAD = (f"{'surface':9s} {'class':8s} {'rays':>7s} {'share':>6s} {'it/ray':>6s} "
              f"{'nodes':>6s} {'sub':>6s} {'fails':>6s} {'unset':>6s} {'us/ray':>7s} "
              f"{'Mr/s':>7s}")


def class_rows(name, s):
    """Per ray class: its rays, their mean counts from the full pass, and the time per ray
    of the class traced in place."""
    counts = s["counts"]
    rows = []
    for c in CLASSES:
        mask, sec = s["classes"][c]
        k = int(mask.sum())
        mean = counts[mask].mean(axis=0) if k else np.zeros(counts.shape[1])
        us = f"{1e6 * sec / k:7.2f}" if k else f"{'-':>7s}"
        rate = f"{k / sec / 1e6:7.3f}" if k and sec > 0 else f"{'-':>7s}"
        rows.append(f"{name:9s} {c:8s} {k:7d} {100 * k / len(mask):5.1f}% "
                    f"{mean[ITERATIONS]:6.2f} {mean[NODES]:6.1f} {mean[RETRIES]:6.1f} "
                    f"{mean[FAILURES]:6.3f} {mean[UNSETTLED]:6.3f} {us} {rate}")
    together = sum(sec for _, sec in s["classes"].values())
    rows.append(f"{name:9s} classes traced apart: {together:.3f} s, "
                f"{together / s['full']:.3f}x the whole image's {s['full']:.3f} s")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--surfaces", nargs="+", default=["torus", "raindrop", "cycloid"])
    ap.add_argument("--size", default="1000x750")
    ap.add_argument("--mesh", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    ap.add_argument("--tolerances", type=float, nargs="+", default=[TreeOptions().tolerance])
    ap.add_argument("--pov", default="200x150", help="POV-Ray image size ('' to skip)")
    ap.add_argument("--split", action=argparse.BooleanOptionalAction, default=True,
                    help="where the time goes, on one thread (the module's docstring)")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.split("x"))
    threads = numba.config.NUMBA_NUM_THREADS
    print(f"primary rays at {w}x{h}, best of {args.repeat}; numba threads available: "
          f"{threads}")
    head = (f"{'surface':9s} {'tol':>5s} {'leaves':>7s} {'build s':>7s} {'1 thr Mr/s':>10s} "
            f"{'2 thr Mr/s':>10s} {'Embree Mr/s':>11s} {'1thr/Emb':>8s} {'2thr/Emb':>8s} "
            f"{'it/hit':>6s} {'nodes/ray':>9s} {'fail/ray':>8s}")
    rows, split, notes, per_class = [], [], [], []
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
            if args.split:
                s = time_split(prep, o, d, w, h, hits, counts, args.repeat)
                split.append(split_row(name, tol, s, len(d)))
                notes += split_notes(name, s)
                per_class += class_rows(name, s)
            numba.set_num_threads(threads)
            hit = np.isfinite(hits[:, T])
            it_hit = counts[hit, ITERATIONS].mean() if hit.any() else 0.0
            emb = embree_rays_per_second(surface, o, d, args.mesh, args.repeat)
            emb_rate = emb[0] if emb else float("nan")
            rows.append(f"{name:9s} {tol:5.3f} {tree.leaves:7d} {prep.build_seconds:7.3f} "
                        f"{rates[0] / 1e6:10.3f} {rates[-1] / 1e6:10.3f} {emb_rate / 1e6:11.3f} "
                        f"{rates[0] / emb_rate:8.3f} {rates[-1] / emb_rate:8.3f} {it_hit:6.2f} "
                        f"{counts[:, NODES].mean():9.1f} {counts[:, FAILURES].mean():8.4f}")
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
    if args.split:
        print()
        print("where the time goes (issue 10, point 5):")
        print(SPLIT_HEAD)
        print("\n".join(split))
        print(CAPTION)
        print("\n".join(notes))
        print()
        print("ray classes (counts per ray from the full pass; time per ray traced in place):")
        print(CLASS_HEAD)
        print("\n".join(per_class))
    return 0


if __name__ == "__main__":
    sys.exit(main())
