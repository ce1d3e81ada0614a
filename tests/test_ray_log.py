"""The event log of one ray (core/ray_log.py, :func:`core.intersect.trace_logged`).

The pixel inspector replays the tracer itself: :func:`core.intersect.trace_one` with a log,
not a walk of its own. So the logged ray's result must be :func:`core.intersect.trace`'s for
the same ray, bit for bit — checked on the samples' primary rays and on grazing rays built to
retry (tangent to the torus, along the cycloid's folds) — and the log must account for every
counter the tracer keeps: the nodes it tested, the Newton steps and failures, the sub-parts a
retry enclosed, the parts left unsettled. A full log stops writing and says so, and changes no
answer.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from paratrace.core import ray_log
from paratrace.core.camera import primary_rays
from paratrace.core.config import TraceOptions
from paratrace.core.intersect import (
    FAILURES,
    ITERATIONS,
    NODES,
    RETRIES,
    UNSETTLED,
    trace,
    trace_logged,
)
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene, load_surface
from paratrace.core.tree import build_tree

from tests.test_hard_cases import torus_rays_inside_the_tangent

#: Rows written after a short log, filled with SENTINEL: none may change.
GUARD = 4
SENTINEL = -7.0


def _sample_rays(name, w=24, h=18):
    """The tree, kernels, options and primary rays (in the surface's frame) of a sample."""
    prep = prepare(load_scene(name))
    o, d = primary_rays(prep.camera, w, h)
    o_s, d_s = prep.scene.surfaces[0].transform.to_surface(
        np.broadcast_to(np.reshape(o, (1, 3)), (w * h, 3)), d.reshape(-1, 3))
    return (prep.trees[0], prep.kernels[0], prep.trace_options, np.ascontiguousarray(o_s),
            np.ascontiguousarray(d_s))


def _grazing_rays():
    """Rays tangent to the torus, 1e-6 and 1e-9 inside and outside the tangent line, and
    rays along and across the cycloid's folds (tests/test_hard_cases.py)."""
    torus = load_surface("torus")
    rays = []
    for offset in (1e-6, -1e-6, 1e-9, -1e-9):
        _, o, d = torus_rays_inside_the_tangent(offset)
        rays.append((o, d))
    cycloid = load_surface("cycloid")
    o = np.array([[-1.0, y, h] for y in (3.3, 7.1) for h in (1e-3, 1e-9, 0.0, -1e-9, -1e-3)])
    d = np.tile([1.0, 0.0, 0.0], (len(o), 1))
    fold = np.array([math.pi / 2 + 2 * math.pi, 5.0, 0.0])
    tilted = np.array([[1, 0.3, 0], [1, 0, 1e-4], [1, 0, -1e-4], [0.2, 1, 0], [1, 0, -0.05]])
    tilted = tilted / np.linalg.norm(tilted, axis=1)[:, None]
    return [(torus, np.concatenate([r[0] for r in rays]), np.concatenate([r[1] for r in rays])),
            (cycloid, np.concatenate([o, fold - 3 * tilted]), np.concatenate([d, tilted]))]


def _runs(walk):
    """Every Newton run of the walk: the leaves' and their retries' sub-parts'."""
    for leaf in walk["leaves"]:
        if leaf["path"]:
            yield leaf
        for part in leaf["retry"]:
            if part["path"]:
                yield part


def _assert_logged_is_traced(tree, kernels, options, o, d):
    """Each ray logged: its hits and counts are trace()'s, bit for bit, and its log accounts
    for them. Returns the walks."""
    ray_by_ray = replace(options, tiles=False)
    hits, counts = trace(tree, kernels, o, d, options=ray_by_ray)
    walks = []
    for r in range(len(d)):
        w = trace_logged(tree, kernels, o[r], d[r], options=options)
        assert np.array_equal(w["hits"], hits[r], equal_nan=True), (r, w["hits"], hits[r])
        assert np.array_equal(w["counts"], counts[r]), (r, w["counts"], counts[r])
        assert w["dropped"] == 0
        # the log is the trace: every counter the tracer keeps, from the events
        runs = list(_runs(w))
        enclosed = [p for leaf in w["leaves"] for p in leaf["retry"] if p["box"] is not None]
        assert sum(run["steps"] for run in runs) == counts[r, ITERATIONS]
        assert sum(not run["converged"] for run in runs) == counts[r, FAILURES]
        nonempty = sum(p["verdict"] != "empty" for p in enclosed)
        assert len(w["visited"]) + nonempty == counts[r, NODES]
        if w["search"] is None:            # the certified search adds its boxes to RETRIES
            assert len(enclosed) == counts[r, RETRIES]
            assert len(w["unsettled"]) == counts[r, UNSETTLED]
        assert set(w["entered"]) <= set(w["visited"])
        assert all(leaf["proof"] in ray_log.PROOFS.values() for leaf in w["leaves"])
        if w["search"] != "nearer":        # the hit is the last best hit the tracer logged
            assert w["best"] == w["hit"]
        walks.append(w)
    return walks


@pytest.mark.parametrize("name", ["torus", "cycloid", "raindrop", "klein", "whitney"])
def test_the_logged_ray_is_the_traced_ray_bit_for_bit(name):
    tree, kernels, options, o, d = _sample_rays(name)
    walks = _assert_logged_is_traced(tree, kernels, options, o, d)
    assert sum(w["hit"] is not None for w in walks) > 50
    proofs = {leaf["proof"] for w in walks for leaf in w["leaves"]}
    assert "regular" in proofs


def test_grazing_rays_are_traced_bit_for_bit_and_their_log_shows_the_retry():
    retried = 0
    for surface, o, d in _grazing_rays():
        walks = _assert_logged_is_traced(build_tree(surface), surface.kernels(),
                                         TraceOptions(), o, d)
        for w in walks:
            if w["counts"][RETRIES] == 0:
                continue
            retried += 1
            # the leaf that no proof settled is named, and its sub-parts are there
            split = [leaf for leaf in w["leaves"] if leaf["proof"] == "retry"]
            assert split and all(leaf["retry"] for leaf in split)
            verdicts = {p["verdict"] for leaf in split for p in leaf["retry"]}
            assert verdicts <= {*ray_log.VERDICTS.values(), "missed", "beyond"}
            assert any(p["box"] is not None for leaf in split for p in leaf["retry"])
    assert retried >= 10


def test_a_full_log_stops_writing_and_says_so():
    """A log of a few rows keeps them, writes nothing after them, counts the events it left
    out; the ray's result is the same as with a log that holds everything, or none."""
    tree, kernels, options, o, d = _sample_rays("torus", 8, 6)
    torus, to, td = _grazing_rays()[0]
    for tr, kern, origin, direction in ((tree, kernels, o[20], d[20]),
                                        (build_tree(torus), torus.kernels(), to[0], td[0])):
        whole = trace_logged(tr, kern, origin, direction, options=options)
        assert whole["dropped"] == 0 and len(whole["visited"]) > 3
        for rows in (1, 5):
            buffer = np.full((rows + GUARD, ray_log.FIELDS), SENTINEL)
            log = ray_log.Log(buffer[:rows], np.zeros(2, np.int64))
            cut = trace_logged(tr, kern, origin, direction, options=options, log=log)
            assert np.all(buffer[rows:] == SENTINEL)
            assert log.count[0] == rows and cut["dropped"] == log.count[1] > 0
            assert np.array_equal(cut["hits"], whole["hits"], equal_nan=True)
            assert np.array_equal(cut["counts"], whole["counts"])
            assert cut["visited"] == whole["visited"][:len(cut["visited"])]


def test_a_log_of_no_rows_is_off():
    tree, kernels, options, o, d = _sample_rays("sphere", 4, 3)
    log = ray_log.Log(np.zeros((0, ray_log.FIELDS)), np.zeros(2, np.int64))
    w = trace_logged(tree, kernels, o[5], d[5], options=options, log=log)
    assert w["visited"] == [] and w["leaves"] == [] and w["dropped"] == 0
    assert np.array_equal(log.count, [0, 0])
    assert w["hit"] == trace_logged(tree, kernels, o[5], d[5], options=options)["hit"]


def test_a_ray_that_is_not_three_numbers_is_refused():
    tree, kernels, options, o, d = _sample_rays("sphere", 4, 3)
    with pytest.raises(ValueError, match="3 numbers"):
        trace_logged(tree, kernels, o[0], d[:2].ravel())
