"""The outside reference on the trade-off's axes: Embree on N×N tessellations.

The surfaces are sampled on an N×N grid of (u, v), split into 2·N² triangles, and traced by
Embree (the optional ``embreex`` package, ``pip install ".[bench]"``) with the same primary
rays; the hits are judged against the certified reference like paratrace's
(:func:`core.verify.judge`). This is what a tessellating renderer gets: fast, and wrong by the
mesh's chordal error everywhere, by whole pixels at silhouettes.
"""

from __future__ import annotations

import time

import numpy as np

from ..core.tradeoff import Row
from ..core.verify import Fast, judge


def available() -> bool:
    """Whether embreex can be imported."""
    try:
        import embreex.mesh_construction  # noqa: F401
        import embreex.rtcore_scene  # noqa: F401
    except ImportError:
        return False
    return True


def triangles(placed, params, n: int) -> np.ndarray:
    """(2 n², 3, 3) float32 triangles of an n×n (u, v) grid of a placed surface."""
    s = placed.surface
    u = np.linspace(s.u[0], s.u[1], n + 1)
    v = np.linspace(s.v[0], s.v[1], n + 1)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    with np.errstate(all="ignore"):
        pts, _, _ = s.evaluate(uu, vv, params)
    pts = pts + np.asarray(placed.translate)
    a, b, c, d = pts[:-1, :-1], pts[1:, :-1], pts[1:, 1:], pts[:-1, 1:]
    tri = np.concatenate([np.stack([a, b, c], axis=2).reshape(-1, 3, 3),
                          np.stack([a, c, d], axis=2).reshape(-1, 3, 3)])
    tri = tri[np.all(np.isfinite(tri), axis=(1, 2))]
    return np.ascontiguousarray(tri, dtype=np.float32)


def embree_rows(prep, origin, dirs, ref, width: int, sizes=(16, 64, 256),
                timing_dirs=None) -> list[Row]:
    """One row per mesh size: build (tessellation and BVH) and trace times (on
    ``timing_dirs`` when given, the trade-off's picture size), errors on ``dirs``."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh

    o = np.ascontiguousarray(np.broadcast_to(origin, dirs.shape), dtype=np.float32)
    d = np.ascontiguousarray(dirs, dtype=np.float32)
    rows = []
    for n in sizes:
        t0 = time.perf_counter()
        scene = rtcs.EmbreeScene()
        for placed, tree in zip(prep.scene.surfaces, prep.trees, strict=True):
            TriangleMesh(scene, triangles(placed, tree.params, n))
        scene.run(o[:1], d[:1])                    # Embree builds its BVH on first use
        build = time.perf_counter() - t0
        res = scene.run(o, d, output=1)
        td = d if timing_dirs is None else np.ascontiguousarray(timing_dirs, dtype=np.float32)
        to = np.ascontiguousarray(np.broadcast_to(origin, td.shape), dtype=np.float32)
        t0 = time.perf_counter()
        scene.run(to, td)
        trace = time.perf_counter() - t0
        hit = res["geomID"] >= 0
        t = np.where(hit, res["tfar"].astype(np.float64), np.inf)
        normal = np.where(hit[:, None], res["Ng"].astype(np.float64), np.nan)
        fast = Fast(t, normal, np.where(hit, res["geomID"], -1), np.zeros((len(d), 4), int),
                    trace)
        j = judge(prep, fast, ref, width)
        rows.append(Row("embree", "mesh", f"{n}x{n}", 0.0, build, trace, j["missed"],
                        j["false_hits"], j["wrong_depth"], j["rays"], j["depth_error_max"],
                        j["normal_error_deg_max"], 0.0, 2 * n * n, j["error_mean"]))
    return rows
