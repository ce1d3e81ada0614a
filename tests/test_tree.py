"""The tree of parts as flat arrays (Sect. 4): structure, leaves, options, sizes.

That every node's enclosure contains its part is tested in ``tests/test_enclosure.py``; here
the bookkeeping: breadth-first order, halving, the leaves' parallelograms, what the limits and
options do, and the memory per part.
"""

import numpy as np
import pytest
from paratrace.core import enclosure as enc
from paratrace.core.config import NEWTON_MARGIN, TreeOptions
from paratrace.core.scene import Surface, load_surface, sample_names
from paratrace.core.tree import LIMIT_PARTS, build_tree


@pytest.fixture(scope="module")
def cycloid_tree():
    return build_tree(load_surface("cycloid"))


def test_children_follow_their_parent_in_pairs(cycloid_tree):
    t = cycloid_tree
    inner = np.flatnonzero(t.children[:, 0] >= 0)
    c0, c1 = t.children[inner, 0], t.children[inner, 1]
    assert np.all(c0 > inner) and np.all(c1 == c0 + 1)
    assert np.all(t.parent[c0] == inner) and np.all(t.parent[c1] == inner)
    assert np.all(t.level[c0] == t.level[inner] + 1)
    assert t.parent[0] == -1 and t.level[0] == 0
    # every node but the root is somebody's child, exactly once
    assert sorted(np.concatenate([c0, c1]).tolist()) == list(range(1, t.parts))


def test_children_halve_their_parent(cycloid_tree):
    t = cycloid_tree
    inner = np.flatnonzero(t.children[:, 0] >= 0)
    d, a, b = t.domain[inner], t.domain[t.children[inner, 0]], t.domain[t.children[inner, 1]]
    split_u = a[:, 1] < d[:, 1]
    # one direction halved at the midpoint, the other kept
    mid_u = 0.5 * d[:, 0] + 0.5 * d[:, 1]
    mid_v = 0.5 * d[:, 2] + 0.5 * d[:, 3]
    assert np.all(np.where(split_u, a[:, 1] == mid_u, a[:, 3] == mid_v))
    assert np.all(np.where(split_u, b[:, 0] == mid_u, b[:, 2] == mid_v))
    assert np.all(np.where(split_u, (a[:, 2:] == d[:, 2:]).all(1), (a[:, :2] == d[:, :2]).all(1)))
    assert np.all(a[:, 0] == d[:, 0]) and np.all(b[:, 1] == d[:, 1])
    assert np.all(a[:, 2] == d[:, 2]) and np.all(b[:, 3] == d[:, 3])


def test_leaves_tile_the_domain(cycloid_tree):
    t = cycloid_tree
    leaf = t.children[:, 0] < 0
    d = t.domain[leaf]
    area = np.sum((d[:, 1] - d[:, 0]) * (d[:, 3] - d[:, 2]))
    root = t.domain[0]
    assert area == pytest.approx((root[1] - root[0]) * (root[3] - root[2]), rel=1e-12)
    assert t.leaves == leaf.sum() == t.parts // 2 + 1


def test_leaf_keeps_the_parallelogram_at_its_centre(cycloid_tree):
    t = cycloid_tree
    s = load_surface("cycloid")
    leaf = np.flatnonzero(t.children[:, 0] < 0)
    assert np.all(t.leaf_index[leaf] == np.arange(len(leaf)))
    assert np.all(t.leaf_index[t.children[:, 0] >= 0] == -1)
    d = t.domain[leaf]
    u0, v0 = 0.5 * d[:, 0] + 0.5 * d[:, 1], 0.5 * d[:, 2] + 0.5 * d[:, 3]
    p, pu, pv = s.evaluate(u0, v0)
    np.testing.assert_array_equal(t.approx, np.concatenate([p, pu, pv, u0[:, None],
                                                            v0[:, None]], axis=1))


def test_reach_encloses_the_derivatives_over_the_newton_region(cycloid_tree):
    """``reach`` bounds s_u, s_v over the leaf widened by NEWTON_MARGIN of its widths within
    the domain (where the tracer's Newton runs): points of that region sampled on a grid
    that includes its corners, and beyond the leaf, lie inside (float evaluations, a relative
    slack of 1e-13 for their own rounding); it is wider than the leaf's own tangents."""
    t = cycloid_tree
    s = load_surface("cycloid")
    leaf = np.flatnonzero(t.children[:, 0] < 0)[::97]
    d = t.domain[leaf]
    root = t.domain[0]
    hu, hv = NEWTON_MARGIN * (d[:, 1] - d[:, 0]), NEWTON_MARGIN * (d[:, 3] - d[:, 2])
    e = np.stack([np.maximum(root[0], d[:, 0] - hu), np.minimum(root[1], d[:, 1] + hu),
                  np.maximum(root[2], d[:, 2] - hv), np.minimum(root[3], d[:, 3] + hv)], 1)
    reach = t.reach[t.leaf_index[leaf]].reshape(-1, 2, 3, 2)       # (leaf, u|v, xyz, lo|hi)
    for a in np.linspace(0.0, 1.0, 5):
        for b in np.linspace(0.0, 1.0, 5):
            _, su, sv = s.evaluate(e[:, 0] + a * (e[:, 1] - e[:, 0]),
                                   e[:, 2] + b * (e[:, 3] - e[:, 2]))
            for k, g in enumerate((su, sv)):
                lo, hi = reach[:, k, :, 0], reach[:, k, :, 1]
                slack = 1e-13 * (np.abs(lo) + np.abs(hi) + 1.0)
                assert np.all(lo - slack <= g) and np.all(g <= hi + slack)
    own = t.tangents[t.leaf_index[leaf]].reshape(-1, 2, 3, 2)
    assert np.all(reach[..., 0] <= own[..., 0]) and np.all(reach[..., 1] >= own[..., 1])
    assert np.mean(reach[..., 1] - reach[..., 0]) > np.mean(own[..., 1] - own[..., 0])


def test_leaves_meet_the_tolerance_or_are_negligible():
    s = load_surface("torus")
    t = build_tree(s, TreeOptions(tolerance=0.2))
    rec = np.empty(enc.RECORD)
    k = s.kernels()
    for i in np.flatnonzero(t.children[:, 0] < 0):
        d = t.domain[i]
        enc.part_record(k.point, k.interval, *d, s.param_values, rec)
        ratio, corner, _, _ = enc.corner_ratio(rec)
        assert ratio <= 0.2 or corner <= t.options.min_size * t.scale


def test_halving_the_tolerance_refines():
    s = load_surface("sphere")
    counts = [build_tree(s, TreeOptions(tolerance=tol)).leaves for tol in (0.4, 0.2, 0.1)]
    assert counts[0] < counts[1] < counts[2]


def test_a_part_of_a_plane_is_one_leaf_with_a_flat_enclosure():
    s = Surface.from_formulas("u + 2*v", "3*u - v", "0.5*u + 0.25*v", u=(-1, 1), v=(0, 2))
    t = build_tree(s)
    assert t.parts == 1
    assert t.slabs[0, 0, 1] - t.slabs[0, 0, 0] < 1e-14   # zero thickness along the normal


def test_max_parts_stops_and_is_reported():
    t = build_tree(load_surface("cycloid"), TreeOptions(max_parts=51))
    assert t.parts <= 51 and t.limits["max_parts"] > 0
    assert np.count_nonzero(t.flags & LIMIT_PARTS) == t.limits["max_parts"]
    assert any("max_parts = 51" in w for w in t.limit_warnings())


def test_default_options_hit_no_limit_on_the_samples():
    for name in sample_names():
        t = build_tree(load_surface(name))
        assert not any(t.limits.values()), (name, t.limit_warnings())


def test_bytes_per_part_stay_below_336():
    """256 bytes a part (issue 3's budget) plus the leaves' centre enclosures S0 (48 bytes a
    leaf, about 24 a part), which let the tracer exclude a leaf and prove a hit without a
    kernel call (2-3x the primary rays per second), and their ``reach`` (96 bytes a leaf,
    about 48 a part), which spares an interval-kernel call where Newton's root lies beside
    the leaf."""
    for name in ("cycloid", "raindrop", "boy"):
        t = build_tree(load_surface(name))
        assert t.nbytes / t.parts <= 336, name


def test_the_documented_arrays_are_views_of_the_records(cycloid_tree):
    """``directions``, ``slabs``, ``leaf_index``, ``approx``, ``tangents``, ``centre`` and
    ``reach`` read the node and leaf records (:data:`core.tree.NODE`, :data:`core.tree.LEAF`)
    field by field, in their documented column order; ``children`` follows ``child``."""
    t = cycloid_tree
    nodes, leaves = t.nodes, t.leaf_records
    pairs = [(t.directions, nodes["directions"]), (t.slabs, nodes["slabs"]),
             (t.leaf_index, nodes["leaf"]),
             (t.approx[:, 0:3], leaves["s0"]), (t.approx[:, 3:6], leaves["s_u"]),
             (t.approx[:, 6:9], leaves["s_v"]), (t.approx[:, 9:11], leaves["anchor"]),
             (t.tangents[:, 0:6], leaves["tangent_u"]), (t.tangents[:, 6:12], leaves["tangent_v"]),
             (t.centre, leaves["centre"]),
             (t.reach[:, 0:6], leaves["reach_u"]), (t.reach[:, 6:12], leaves["reach_v"])]
    for view, field in pairs:
        assert np.shares_memory(view, field)
        np.testing.assert_array_equal(view, field)
    assert t.approx.shape == (t.leaves, 11) and t.tangents.shape == (t.leaves, 12)
    assert t.centre.shape == (t.leaves, 6) and t.reach.shape == (t.leaves, 12)
    inner = nodes["child"] >= 0
    np.testing.assert_array_equal(t.children[:, 0], nodes["child"])
    np.testing.assert_array_equal(t.children[inner, 1], nodes["child"][inner] + 1)
    assert np.all(t.children[~inner] == -1)
    leaf = np.flatnonzero(~inner)
    np.testing.assert_array_equal(nodes["leaf"][leaf], np.arange(t.leaves))
    assert np.all(nodes["leaf"][inner] == -1)


def test_the_structure_does_not_depend_on_the_enclosure_kind():
    s = load_surface("goblet")
    a = build_tree(s, TreeOptions(enclosure="parallelepiped"))
    b = build_tree(s, TreeOptions(enclosure="box", reduce=False))
    np.testing.assert_array_equal(a.domain, b.domain)
    np.testing.assert_array_equal(b.directions, np.broadcast_to(np.eye(3), b.directions.shape))


def test_parameters_change_the_tree_without_recompiling():
    s = load_surface("torus")
    k = s.kernels()
    thin = build_tree(s, params={"r": 0.1})
    fat = build_tree(s, params={"r": 0.9})
    assert s.kernels() is k
    assert fat.volumes["volume_parallelepiped"][0] > thin.volumes["volume_parallelepiped"][0]
    assert thin.params.tolist() == [1.0, 0.1]


def test_the_build_is_deterministic():
    s = load_surface("raindrop")
    a, b = build_tree(s), build_tree(s)
    for name in ("domain", "directions", "slabs", "children", "flags", "approx"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_export_frames_are_the_slab_intersections(cycloid_tree):
    t = cycloid_tree
    origin, edges = t.frames()
    ok = np.all(np.isfinite(origin), axis=1)
    rng = np.random.default_rng(3)
    abc = rng.uniform(size=(ok.sum(), 3))
    x = origin[ok] + np.einsum("nk,nkj->nj", abc, edges[ok])
    proj = np.einsum("nkj,nj->nk", t.directions[ok], x)
    lo, hi = t.slabs[ok, :, 0], t.slabs[ok, :, 1]
    slack = 1e-9 * t.scale
    assert np.all(proj >= lo - slack) and np.all(proj <= hi + slack)


def test_parts_beyond_the_doubles_are_empty_and_not_subdivided():
    """exp(exp(u)) overflows for u > 6.56: a part whose values all lie beyond the doubles
    holds nothing that can be traced, so it is empty and not halved (the tree had 867 537
    parts before, halving the overflow down to singular_width)."""
    t = build_tree(Surface.from_formulas("u", "v", "exp(exp(u))", u=(0, 10), v=(-1, 1)))
    assert t.parts < 50_000 and not t.limits["max_parts"]
    leaf = t.children[:, 0] < 0
    beyond = leaf & (t.domain[:, 0] > 6.6)
    assert beyond.any() and np.all(t.flags[beyond] & enc.FLAG_EMPTY)


def test_a_leaf_whose_centre_is_not_finite_keeps_a_finite_newton_start():
    """sqrt(u - 0.3) on [-1, 1]: a leaf across u = 0.3 whose centre lies at u < 0.3 takes
    its parallelogram (the Newton start) at a point of the leaf where s is finite, and
    records that point; leaves with a finite centre keep it."""
    s = Surface.from_formulas("u", "v", "sqrt(u - 0.3)", u=(-1, 1), v=(-1, 1))
    t = build_tree(s)
    d = t.domain[t.children[:, 0] < 0]
    moved = (t.approx[:, 9] != 0.5 * d[:, 0] + 0.5 * d[:, 1]) | \
        (t.approx[:, 10] != 0.5 * d[:, 2] + 0.5 * d[:, 3])
    assert moved.any()
    a = t.approx[moved]
    assert np.all(np.isfinite(a)) and np.all(a[:, 9] >= 0.3)
    assert np.all((d[moved, 0] <= a[:, 9]) & (a[:, 9] <= d[moved, 1]))
    p, pu, pv = s.evaluate(a[:, 9], a[:, 10])
    np.testing.assert_array_equal(a[:, :9], np.concatenate([p, pu, pv], axis=1))
