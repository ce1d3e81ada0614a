"""Tiles of rays with one origin (core/intersect.py, ``TraceOptions.tiles``).

One walk of the tree with a tile's box of directions (``_tile_leaves``) replaces the
traversal of each of its rays. It must list every leaf that any ray of the tile enters, with
an entry bound no larger than that ray's own, and so change no answer: checked leaf by leaf
against each ray's own slab test on random tiles (narrow and wide cones, from near and far,
rays along the axes), and answer by answer against the ray-by-ray traversal on the samples,
where tiles straddle silhouettes, folds and self-intersections.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paratrace.core.camera import primary_rays
from paratrace.core.config import TraceOptions
from paratrace.core.intersect import (
    CHUNK,
    STACK,
    TILE_BUDGET,
    TILE_LEAVES,
    Ray,
    _enter,
    _tile,
    _tile_leaves,
    tiles_of,
    trace,
)
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene, load_surface
from paratrace.core.tree import build_tree

PAD = TraceOptions().slab_pad


@pytest.fixture(scope="module")
def trees():
    out = {}
    for name in ("torus", "cycloid", "klein"):
        s = load_surface(name)
        out[name] = build_tree(s)
    return out


def _tile_rays(seed, spread, distance, axis):
    """64 rays from one origin at ``distance`` from the origin toward the surface, their
    directions within ``spread`` (radians, about) of one another; ``axis``: along -z
    exactly, with some components exactly 0."""
    rng = np.random.default_rng(seed)
    if axis:
        o = np.array([0.0, 0.0, distance])
        centre = np.array([0.0, 0.0, -1.0])
    else:
        o = rng.normal(size=3)
        o *= distance / np.linalg.norm(o)
        centre = -o / np.linalg.norm(o) + rng.normal(scale=0.2, size=3)
    d = centre + rng.uniform(-spread, spread, size=(64, 3))
    if axis:
        d[::3, :2] = 0.0
    return o, np.ascontiguousarray(d)


def _entered_leaves(tree, o, d):
    """Each leaf node the ray's own slab test (``_enter``, its operations in numpy) enters
    for t >= 0, with its entry t."""
    leaf = np.flatnonzero(tree.children[:, 0] < 0)
    m, slab = tree.directions[leaf], tree.slabs[leaf]
    t0 = np.full(len(leaf), -math.inf)
    t1 = np.full(len(leaf), math.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(3):
            mo = m[:, k, 0] * o[0] + m[:, k, 1] * o[1] + m[:, k, 2] * o[2]
            md = m[:, k, 0] * d[0] + m[:, k, 1] * d[1] + m[:, k, 2] * d[2]
            lo, hi = slab[:, k, 0], slab[:, k, 1]
            e = PAD * (np.abs(mo) + np.abs(lo) + np.abs(hi)) + 1e-300
            lo, hi = lo - e, hi + e
            a, b = (lo - mo) / md, (hi - mo) / md
            a, b = np.minimum(a, b), np.maximum(a, b)
            parallel = md == 0.0
            out = parallel & ((mo < lo) | (mo > hi))
            a[parallel], b[parallel] = -math.inf, math.inf
            a[out], b[out] = math.inf, -math.inf
            t0, t1 = np.maximum(t0, a), np.minimum(t1, b)
    entered = (t0 <= t1) & (t1 >= 0.0)
    return dict(zip(leaf[entered].tolist(), t0[entered].tolist(), strict=True))


@settings(max_examples=40, deadline=None)
@given(name=st.sampled_from(["torus", "cycloid", "klein"]), seed=st.integers(0, 2**31),
       spread=st.sampled_from([1e-9, 1e-5, 1e-3, 0.02, 0.2]),
       distance=st.sampled_from([1.5, 4.0, 30.0, 1e4]), axis=st.booleans())
def test_a_tile_lists_every_leaf_its_rays_enter(trees, name, seed, spread, distance, axis):
    tree = trees[name]
    o, d = _tile_rays(seed, spread, distance, axis)
    origins = np.ascontiguousarray(np.broadcast_to(o, d.shape))
    tmin, tmax = np.zeros(64), np.full(64, math.inf)
    d_lo, d_hi = np.empty(3), np.empty(3)
    ok, lo_t, hi_t = _tile(origins, d, tmin, tmax, np.arange(64), 0, 64, d_lo, d_hi)
    assert ok
    size = len(tree.children)              # room for every leaf: no overflow here
    leaves, entry = np.empty(size, np.int64), np.empty(size)
    stack = np.empty(128, np.int64)
    n, _ = _tile_leaves(tree.nodes, *o, d_lo, d_hi, lo_t, hi_t, PAD, size, stack, leaves,
                        entry)
    assert n >= 0
    ray = Ray(*o, *d[0], 0.0, math.inf)
    assert _entered_leaves(tree, o, d[0]) == {
        i: t for i in _entered_leaves(tree, o, d[0]) for t in
        [_enter(tree.nodes, i, ray, PAD)[0]]}                        # numpy = _enter
    listed = dict(zip(leaves[:n].tolist(), entry[:n].tolist(), strict=True))
    assert np.all(np.diff(entry[:n]) >= 0)
    for ray in d:
        for leaf, t0 in _entered_leaves(tree, o, ray).items():
            assert leaf in listed, (leaf, ray)
            assert listed[leaf] <= max(t0, 0.0), (leaf, listed[leaf], t0)


def test_rays_of_different_origins_or_a_negative_tmin_are_no_tile():
    d = np.tile([0.0, 0.0, -1.0], (4, 1))
    o = np.zeros((4, 3))
    d_lo, d_hi = np.empty(3), np.empty(3)
    every = np.arange(4)
    assert _tile(o, d, np.zeros(4), np.full(4, math.inf), every, 0, 4, d_lo, d_hi)[0]
    o[2, 1] = 1e-300
    assert not _tile(o, d, np.zeros(4), np.full(4, math.inf), every, 0, 4, d_lo, d_hi)[0]
    assert _tile(o, d, np.zeros(4), np.full(4, math.inf), every, 0, 2, d_lo, d_hi)[0]
    assert not _tile(np.zeros((4, 3)), d, np.full(4, -1.0), np.full(4, math.inf), every, 0,
                     4, d_lo, d_hi)[0]
    d[1, 0] = math.nan
    assert not _tile(np.zeros((4, 3)), d, np.zeros(4), np.full(4, math.inf), every, 0, 4,
                     d_lo, d_hi)[0]


@pytest.mark.parametrize("name", ["torus", "cycloid", "klein", "goblet", "seashell",
                                  "raindrop", "steiner", "whitney"])
def test_tiles_change_no_answer(name):
    """The samples' primary rays with and without tiles: the same rays hit, at the same
    depth (1e-12 of the scene's size: a root found from another leaf first may differ in its
    last bits), with the same surface parameters; shadow-like rays (one origin per ray)
    traverse ray by ray and count the same nodes."""
    prep = prepare(load_scene(name))
    tree, kern = prep.trees[0], prep.kernels[0]
    o, d = primary_rays(prep.camera, 96, 72)
    d = d.reshape(-1, 3)
    a, ca = trace(tree, kern, o, d, options=replace(prep.trace_options, tiles=False))
    b, cb = trace(tree, kern, o, d, options=replace(prep.trace_options, tiles=True))
    ha, hb = np.isfinite(a[:, 0]), np.isfinite(b[:, 0])
    assert ha.sum() > 100
    assert np.array_equal(ha, hb)
    assert np.max(np.abs(a[ha, 0] - b[ha, 0])) <= 1e-12 * prep.size
    assert np.max(np.abs(a[ha, 1:3] - b[ha, 1:3])) <= 1e-6
    # one origin per ray: no tile, the same traversal
    starts = o + 1e-9 * np.arange(len(d))[:, None] * np.array([1.0, 0.0, 0.0])
    x, cx = trace(tree, kern, starts, d, options=replace(prep.trace_options, tiles=True))
    y, cy = trace(tree, kern, starts, d, options=replace(prep.trace_options, tiles=False))
    assert np.array_equal(cx, cy) and np.array_equal(x[:, 0], y[:, 0])


@settings(max_examples=30, deadline=None)
@given(n=st.integers(0, 3000), seed=st.integers(0, 2**31), spread=st.floats(1e-9, 3.0),
       bad=st.integers(0, 20))
def test_tiles_of_orders_every_ray_once_in_tiles_of_at_most_a_chunk(n, seed, spread, bad):
    rng = np.random.default_rng(seed)
    d = np.array([0.3, -0.2, 1.0]) + rng.uniform(-spread, spread, size=(n, 3))
    d[rng.integers(0, max(n, 1), size=min(bad, n))] = [math.nan, 0.0, -1.0][bad % 3]
    order, starts = tiles_of(np.zeros((n, 3)), np.ascontiguousarray(d))
    assert np.array_equal(np.sort(order), np.arange(n))
    assert starts[0] == 0 and starts[-1] == n
    assert np.all(np.diff(starts) >= 1 if n else True)
    assert np.all(np.diff(starts) <= CHUNK)


def test_a_tile_that_lists_no_leaf_writes_each_ray_a_settled_miss_and_shares_its_walk():
    """Primary rays of an image whose tiles partly miss the whole surface: a tile whose
    shared walk lists no leaf gives each of its rays t = inf, NaN in every other hit field,
    no Newton step, retry or unsettled part, and nodes that add up to the walk's own count;
    every miss of the image is one the ray-by-ray traversal also gives."""
    prep = prepare(load_scene("torus"))
    tree, kern = prep.trees[0], prep.kernels[0]
    o, d = primary_rays(prep.camera, 96, 72)
    d = d.reshape(-1, 3)
    origins = np.broadcast_to(o, d.shape).copy()
    hits, counts = trace(tree, kern, o, d)
    alone, _ = trace(tree, kern, o, d, options=replace(prep.trace_options, tiles=False))
    order, starts = tiles_of(origins, d)
    d_lo, d_hi = np.empty(3), np.empty(3)
    stack, leaves = np.empty(STACK, np.int64), np.empty(TILE_LEAVES, np.int64)
    entry = np.empty(TILE_LEAVES)
    lo, hi = np.zeros(len(d)), np.full(len(d), math.inf)
    empty = 0
    for k in range(len(starts) - 1):
        rows = order[starts[k]:starts[k + 1]]
        ok, t_lo, t_hi = _tile(origins, d, lo, hi, order, starts[k], starts[k + 1], d_lo, d_hi)
        n, walked = _tile_leaves(tree.records.nodes, *o, d_lo, d_hi, t_lo, t_hi, PAD,
                                 TILE_BUDGET * len(rows), stack, leaves, entry)
        if not (ok and n == 0):
            continue
        empty += 1
        assert np.all(hits[rows, 0] == math.inf) and np.all(np.isnan(hits[rows, 1:]))
        assert np.all(counts[rows][:, [0, 2, 3, 4]] == 0)
        assert np.all(counts[rows, 1] >= 1) and counts[rows, 1].sum() == walked + len(rows) - 1
    assert empty > 10
    assert np.array_equal(np.isinf(hits[:, 0]), np.isinf(alone[:, 0]))


def test_trace_takes_rays_in_any_layout_and_leaves_them_as_they_were():
    """Rays as C arrays (traced in place, not copied), as Fortran-ordered, read-only,
    float32 or strided arrays, as lists, and one origin for all: the same answers bit for
    bit, and the caller's arrays unchanged."""
    prep = prepare(load_scene("torus"))
    tree, kern = prep.trees[0], prep.kernels[0]
    o, d = primary_rays(prep.camera, 24, 18)
    d = d.reshape(-1, 3)
    origins = np.broadcast_to(o, d.shape).copy()
    hits, counts = trace(tree, kern, origins, d)
    assert np.isfinite(hits[:, 0]).sum() > 50
    kept = origins.copy(), d.copy()
    frozen = d.copy()
    frozen.flags.writeable = False
    wide = np.zeros((len(d), 6))
    wide[:, ::2] = d
    for oo, dd in [(origins, d), (o, d), (o[None], d), (np.asfortranarray(origins), d),
                   (origins, frozen), (origins, wide[:, ::2]), (o.tolist(), d.tolist())]:
        h, c = trace(tree, kern, oo, dd)
        assert np.array_equal(h, hits, equal_nan=True) and np.array_equal(c, counts)
    assert np.array_equal(origins, kept[0]) and np.array_equal(d, kept[1])
    f32 = d.astype(np.float32)
    h, _ = trace(tree, kern, o, f32)
    again, _ = trace(tree, kern, o, f32.astype(np.float64))
    assert np.array_equal(h, again, equal_nan=True)
