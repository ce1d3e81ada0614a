"""The traversal's fixed stack (core/intersect.py, :func:`trace_one`, Sect. 4).

A near-first walk of a tree built within ``TreeOptions.max_depth`` never fills
:data:`core.intersect.STACK`; for any other tree (or a smaller stack) a push onto the full
stack must write nothing beyond it and leave the node's part unsettled — counted, and within
the ray's hull of unsettled parts — never silently dropped: every hit it still reports is a
true root, and a ray it reports as settled has the nearest root.
"""

import math

import numpy as np
import pytest
from numba import types
from paratrace.core.camera import primary_rays
from paratrace.core.codegen import INTERVAL_FN, POINT_FN, njit_first_class
from paratrace.core.config import TraceOptions, TreeOptions
from paratrace.core.intersect import (
    _RECORDS_T,
    _SETTINGS_T,
    LOOSE,
    STACK,
    UNSETTLED,
    Ray,
    Scratch,
    Settings,
    SurfaceKernels,
    T,
    _scratch,
    trace,
    trace_one,
)
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene

#: Entries after the short stack, filled with SENTINEL: none may change.
GUARD = 8
SENTINEL = -7


@pytest.fixture(scope="module")
def torus():
    prep = prepare(load_scene("torus"), TreeOptions(tolerance=0.5))
    o, d = primary_rays(prep.camera, 24, 18)
    return (prep.trees[0], prep.kernels[0], np.ascontiguousarray(o, dtype=np.float64),
            np.ascontiguousarray(d.reshape(-1, 3)))


@njit_first_class(types.void(POINT_FN, INTERVAL_FN, types.float64[::1], _RECORDS_T,
                             types.float64[::1], types.float64[:, ::1], _SETTINGS_T,
                             types.int64, types.float64[:, ::1], types.boolean[::1]),
                  cache=True)
def _trace_with_stack(point, interval, p, tree, origin, directions, settings, room, out,
                      untouched):
    """:func:`trace_one` of each ray with a traversal stack of ``room`` entries, followed in
    memory by :data:`GUARD` entries of :data:`SENTINEL`; row r of ``out``: t, unsettled
    parts, then the hull of those parts; ``untouched[r]``: whether the guard kept its
    values."""
    kernels = SurfaceKernels(point, interval, p)
    full = _scratch(room + GUARD)
    short = Scratch(full.stack[:room], full.tstack[:room], full.sub, full.rec, full.trial,
                    full.best, full.counts, full.leaves, full.entry, full.shifted, full.d_lo,
                    full.d_hi, full.log)
    best = full.best
    for r in range(directions.shape[0]):
        full.stack[:] = SENTINEL
        full.tstack[:] = SENTINEL
        full.counts[:] = 0
        best[LOOSE], best[LOOSE + 1] = math.inf, -math.inf
        best[LOOSE + 2], best[LOOSE + 3] = math.inf, -math.inf
        ray = Ray(origin[0], origin[1], origin[2], directions[r, 0], directions[r, 1],
                  directions[r, 2], 0.0, math.inf)
        trace_one(kernels, tree, ray, settings, short)
        out[r, 0] = best[T]
        out[r, 1] = full.counts[UNSETTLED]
        for f in range(4):
            out[r, 2 + f] = best[LOOSE + f]
        untouched[r] = np.all(full.stack[room:] == SENTINEL) and \
            np.all(full.tstack[room:] == SENTINEL)


@pytest.mark.parametrize("room", [0, 1, 2, 3])
def test_a_full_traversal_stack_leaves_the_part_unsettled_and_writes_nothing_beyond(torus,
                                                                                    room):
    tree, kernels, o, d = torus
    options = TraceOptions()
    hits, counts = trace(tree, kernels, o[None], d)
    assert np.all(counts[:, UNSETTLED] == 0)           # the full stack settles every ray
    assert tree.depth + 1 > room and tree.depth + 1 <= STACK
    settings = Settings(False, options.max_iterations,
                        np.array([options.newton_tolerance, tree.scale]),
                        options.retry_depth, options.slab_pad, False)
    p = np.ascontiguousarray(tree.params if tree.params.size else np.zeros(1))
    out = np.empty((len(d), 6))
    untouched = np.zeros(len(d), bool)
    _trace_with_stack(kernels.point, kernels.interval, p, tree.records, o, d, settings, room,
                      out, untouched)
    assert np.all(untouched), np.flatnonzero(~untouched)
    root = tree.domain[0]
    slack = 1e-9 * tree.scale           # the depth error verify allows (one root found twice)
    unsettled = out[:, 1] > 0
    assert unsettled.any()
    t, hull, nearest = out[unsettled, 0], out[unsettled, 2:], hits[unsettled, 0]
    assert np.all((root[0] <= hull[:, 0]) & (hull[:, 0] <= hull[:, 1]) & (hull[:, 1] <= root[1]))
    assert np.all((root[2] <= hull[:, 2]) & (hull[:, 2] <= hull[:, 3]) & (hull[:, 3] <= root[3]))
    assert np.all(t >= nearest - slack)             # true roots: none nearer than the nearest
    t, nearest = out[~unsettled, 0], hits[~unsettled, 0]
    assert np.all(np.isclose(t, nearest, rtol=0.0, atol=slack))       # settled: the nearest
