"""Surfaces singular along whole lines or edges of the domain (issue 10, point 6): their trees
stay small, every node's enclosure is at least as tight as its axis box, and the pictures
verify against the certified reference. The surfaces are in ``tests/data/hard/`` (and
``benchmarks/hard.py`` times them against the torus)."""

from pathlib import Path

import numpy as np
import pytest
from paratrace.core import enclosure as enc
from paratrace.core.intersect import UNSETTLED, trace
from paratrace.core.render import prepare
from paratrace.core.scene import load_scene, load_surface
from paratrace.core.tree import LIMIT_SINGULAR, build_tree
from paratrace.core.verify import primary, verify

HARD = Path(__file__).parent / "data" / "hard"


def _widths(m, bounds):
    """(number of unbounded widths, product of the bounded ones over |det m|) per node."""
    w = bounds[..., 1] - bounds[..., 0]
    finite = np.isfinite(w)
    with np.errstate(all="ignore"):
        vol = np.prod(np.where(finite, w, 1.0), axis=-1) / np.abs(np.linalg.det(m))
    return np.count_nonzero(~finite, axis=-1), vol


@pytest.mark.parametrize("name", ["torus", "cycloid", "seashell", str(HARD / "pole.toml"),
                                  str(HARD / "superellipsoid.toml")])
def test_no_node_is_looser_than_its_interval_box(name):
    """The traversal's enclosure of a node (slabs or, where tighter, its axis box) is never
    looser than the part's interval box X × Y × Z: fewer unbounded widths, or as many and
    no larger a volume."""
    t = build_tree(load_surface(name))
    box = np.empty((t.parts, 3, 2))
    for k, (lo, hi) in enumerate(_interval_boxes(t, load_surface(name))):
        box[k] = np.stack([lo, hi], axis=1)
    n_node, v_node = _widths(t.directions, t.slabs)
    n_box, v_box = _widths(np.broadcast_to(np.eye(3), (t.parts, 3, 3)), box)
    empty = (t.flags & enc.FLAG_EMPTY) != 0
    ok = empty | (n_node < n_box) | ((n_node == n_box) & (v_node <= v_box * (1 + 1e-9)))
    assert ok.all(), np.flatnonzero(~ok)[:10]


def _interval_boxes(tree, surface):
    """The interval box of every part of the tree, enclosed afresh."""
    k = surface.kernels()
    p = tree.params if tree.params.size else np.zeros(1)
    for u_lo, u_hi, v_lo, v_hi in tree.domain:
        r = k.interval(u_lo, u_hi, v_lo, v_hi, p)
        yield np.array([r[0], r[6], r[12]]), np.array([r[1], r[7], r[13]])


def test_a_pole_inside_the_domain_stays_one_strip():
    """z = 0.1/u: the parts around u = 0 are halved across the pole only, so the tree has
    hundreds of parts, not the 10^5 of halving both ways down to ``singular_width``."""
    t = build_tree(load_surface(str(HARD / "pole.toml")))
    leaf = t.children[:, 0] < 0
    singular = leaf & ((t.flags & LIMIT_SINGULAR) != 0)
    assert 0 < singular.sum() <= 4
    assert t.parts < 2000, t.parts
    assert (t.domain[singular, 3] - t.domain[singular, 2] == 2.0).all()   # all of v


@pytest.mark.parametrize("name, smooth", [("superellipsoid", "cycloid"), ("kuen", "klein")])
def test_singular_lines_do_not_multiply_parts(name, smooth):
    """No part stops at ``max_depth`` or ``max_parts``: beside a singular line that falls
    between two floats the halving stops at ``singular_width`` (``SINGULAR_RATIO``); the
    tree has about as many parts as a smooth sample of like detail (it had 1.9x and
    1.4x as many before)."""
    t = build_tree(load_surface(str(HARD / f"{name}.toml")))
    assert t.limits["max_depth"] == 0 and t.limits["max_parts"] == 0, t.limits
    assert t.parts < 1.25 * build_tree(load_surface(smooth)).parts


@pytest.mark.parametrize("name, size", [("superellipsoid", (40, 30)), ("kuen", (24, 18)),
                                        ("pole", (40, 30))])
def test_hard_surfaces_verify(name, size):
    """0 missed, 0 false, 0 wrong depth against the certified reference (without the
    certified search of unsettled parts the superellipsoid misses 2 rays here)."""
    prep = prepare(load_scene(str(HARD / f"{name}.toml")))
    r = verify(prep, *size)
    assert r["missed"] == 0 and r["false_hits"] == 0 and r["wrong_depth"] == 0, r


def test_rays_left_unsettled_are_settled_by_the_certified_search():
    """On the superellipsoid the tracer's retries give up beside the singular lines; the
    certified search of those parts then finds hits that the retries alone miss (rays that
    the reference certifies as hits), and what it cannot decide stays counted."""
    import paratrace.core.intersect as intersect

    prep = prepare(load_scene(str(HARD / "superellipsoid.toml")))
    o, d = primary(prep, 64, 48)
    d = np.ascontiguousarray(d.reshape(-1, 3))
    tree, kernels = prep.trees[0], prep.kernels[0]
    settled, counts = trace(tree, kernels, o, d, options=prep.trace_options)
    saved = intersect._settle
    intersect._settle = lambda *args: None
    try:
        alone, alone_counts = trace(tree, kernels, o, d, options=prep.trace_options)
    finally:
        intersect._settle = saved
    gained = np.isfinite(settled[:, 0]) & ~np.isfinite(alone[:, 0])
    assert gained.any()
    assert (alone_counts[gained, UNSETTLED] > 0).all()          # only unsettled rays change
    same = alone_counts[:, UNSETTLED] == 0
    assert np.array_equal(settled[same, 0], alone[same, 0])
    assert (counts[:, UNSETTLED] <= alone_counts[:, UNSETTLED]).all()
