"""The theorem is a test: every sampled point s(u, v) of a part lies in the part's enclosure.

Sect. 2 of Barth, Lieger and Schindler 1994 proves that the parallelepiped (and the axis box)
of a part encloses every point of the part; :mod:`core.enclosure` and :mod:`core.tree` build
those enclosures, and this file samples (u, v) densely in every node of the tree — leaves and
inner nodes, reduced and unreduced, both kinds — and checks membership.

The check is rigorous and has no float flakiness: for a sample point the interval kernel on the
degenerate box [u, u]×[v, v] gives an ulp-wide S ⊇ {s(u, v)}; for each slab normal m_k the
outward-rounded interval m_k·S then also contains the exact m_k·s(u, v), which the slab
[lo_k, hi_k] must contain too, so the two intervals must intersect. A point whose interval is
empty (the formula is undefined there) is skipped. As a second, simpler view, the point
kernel's float value must lie in the slab up to a small slack (sample surfaces only).

The points of a part are its corners, edge midpoints and centre, then random points whose
coordinates are, five times in nine, an endpoint, a few ulps inside an endpoint or a few ulps
around the midpoint (where the tree splits), and otherwise uniform — the adversarial places
near a part's boundary. :func:`check_enclosures` (one numba function taking any surface's
interval kernel, compiled once) is reused by ``benchmarks/enclosure_stress.py``.

Run with ``-s`` to see how many points were checked (:data:`TOTALS`).
"""

from __future__ import annotations

import functools
import math
import os
from collections import Counter
from dataclasses import dataclass

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st
from numba import types
from paratrace.core import enclosure as enc
from paratrace.core.codegen import INTERVAL_FN, POINT_FN
from paratrace.core.config import TreeOptions
from paratrace.core.enclosure import enclose_part
from paratrace.core.expr import FormulaError
from paratrace.core.interval import iadd, imul
from paratrace.core.rounding import down, up
from paratrace.core.scene import Surface, load_surface, sample_names
from paratrace.core.tree import LIMITS, build_tree

#: Points checked in this run (``sampled``: (node, u, v) drawn; ``defined``: those with a
#: non-empty value; ``checks``: point × enclosure memberships tested, each over 3 slabs).
TOTALS: Counter = Counter()

# counts[] written by the checker
SAMPLED, DEFINED, CHECKS, OUTSIDE, FLOAT_CHECKS, FLOAT_OUTSIDE = range(6)
#: first[] layout, for the rigorous failure (0..8) and the float one (9..17)
FIRST_FIELDS = ("set", "node", "u", "v", "slab", "slab_lo", "slab_hi", "m.S_lo", "m.S_hi")
NF = len(FIRST_FIELDS)

_F8 = types.float64


@numba.njit(_F8(_F8, _F8, types.int64, types.int64, _F8), cache=True, error_model="numpy")
def _pick(lo, hi, case, ulps, r):
    """One coordinate in [lo, hi]: an endpoint, ``ulps`` inside one, around the midpoint (the
    tree's split point) or uniform (``r`` in [0, 1))."""
    if case == 0:
        x = lo
    elif case == 1:
        x = hi
    elif case == 2:
        x = lo
        for _ in range(ulps):
            x = up(x)
    elif case == 3:
        x = hi
        for _ in range(ulps):
            x = down(x)
    elif case == 4:
        x = 0.5 * lo + 0.5 * hi
        for _ in range(ulps // 2):
            x = up(x) if ulps % 2 == 0 else down(x)
    else:
        x = (1.0 - r) * lo + r * hi
    return min(max(x, lo), hi)


@numba.njit(cache=True)
def _record(first, at, s, i, u, v, k, lo, hi, a, b):
    first[at], first[at + 1], first[at + 2], first[at + 3] = s, i, u, v
    first[at + 4], first[at + 5], first[at + 6], first[at + 7], first[at + 8] = k, lo, hi, a, b


_CHECK_SIG = types.void(
    INTERVAL_FN, POINT_FN, types.float64[::1], types.float64[:, ::1],
    types.float64[:, :, :, ::1], types.float64[:, :, :, ::1], types.int64, types.int64,
    types.float64, types.int64[::1], types.float64[::1])


@numba.njit(types.boolean(_F8, _F8), cache=True)
def _beyond(lo, hi):
    """Whether the value enclosed by ``[lo, hi]`` lies beyond the doubles, as the tree judges
    it (:data:`core.enclosure.FLAG_EMPTY`): such a point is no point of the surface."""
    return lo >= enc._BEYOND or hi <= -enc._BEYOND


@numba.njit(_CHECK_SIG, cache=True, error_model="numpy")
def _check_nodes(interval, point, p, domain, dirs, slabs, per_node, seed, slack, counts,
                 first):
    """Sample ``per_node`` points in every node of ``domain`` (N, 4) and test each against the
    K enclosures ``dirs[s, i]`` (3, 3) / ``slabs[s, i]`` (3, 2) of that node (s < K).

    ``counts`` (6,) accumulates SAMPLED, DEFINED, CHECKS, OUTSIDE, FLOAT_CHECKS,
    FLOAT_OUTSIDE; ``first`` (18,) receives the first rigorous and the first float failure.
    ``slack < 0`` turns the float check off.
    """
    np.random.seed(seed)
    n_sets = dirs.shape[0]
    for i in range(domain.shape[0]):
        u_lo, u_hi, v_lo, v_hi = domain[i, 0], domain[i, 1], domain[i, 2], domain[i, 3]
        for j in range(per_node):
            # Draw the point: the 3×3 grid of corners, edge midpoints and centre, then
            # adversarial and uniform points
            if j < 9:
                cu, cv = j % 3, j // 3
                u = u_lo if cu == 0 else (u_hi if cu == 2 else 0.5 * u_lo + 0.5 * u_hi)
                v = v_lo if cv == 0 else (v_hi if cv == 2 else 0.5 * v_lo + 0.5 * v_hi)
            else:
                u = _pick(u_lo, u_hi, np.random.randint(0, 9), np.random.randint(1, 9),
                          np.random.random())
                v = _pick(v_lo, v_hi, np.random.randint(0, 9), np.random.randint(1, 9),
                          np.random.random())
            counts[SAMPLED] += 1
            # Rigorous: S ⊇ s(u, v) from the interval kernel on [u, u]×[v, v]
            r = interval(u, u, v, v, p)
            if not (r[0] <= r[1] and r[6] <= r[7] and r[12] <= r[13]):
                continue                               # undefined here
            if _beyond(r[0], r[1]) or _beyond(r[6], r[7]) or _beyond(r[12], r[13]):
                continue                # beyond the doubles: no surface (enc.FLAG_EMPTY)
            counts[DEFINED] += 1
            q = point(u, v, p)
            finite = math.isfinite(q[0]) and math.isfinite(q[3]) and math.isfinite(q[6])
            for s in range(n_sets):
                counts[CHECKS] += 1
                for k in range(3):
                    m0, m1, m2 = dirs[s, i, k, 0], dirs[s, i, k, 1], dirs[s, i, k, 2]
                    lo, hi = slabs[s, i, k, 0], slabs[s, i, k, 1]
                    a, b = imul(m0, m0, r[0], r[1])
                    c, d = imul(m1, m1, r[6], r[7])
                    a, b = iadd(a, b, c, d)
                    c, d = imul(m2, m2, r[12], r[13])
                    a, b = iadd(a, b, c, d)
                    if not (a <= hi and b >= lo):
                        if counts[OUTSIDE] == 0:
                            _record(first, 0, s, i, u, v, k, lo, hi, a, b)
                        counts[OUTSIDE] += 1
                    # The simpler view: the float value, with a slack
                    if slack >= 0.0 and finite:
                        counts[FLOAT_CHECKS] += 1
                        x = m0 * q[0] + m1 * q[3] + m2 * q[6]
                        tol = slack + 1e-12 * abs(x)
                        if not (lo - tol <= x <= hi + tol):
                            if counts[FLOAT_OUTSIDE] == 0:
                                _record(first, NF, s, i, u, v, k, lo, hi, x, x)
                            counts[FLOAT_OUTSIDE] += 1


@dataclass
class Check:
    """The outcome of :func:`check_enclosures`."""

    counts: np.ndarray
    first: np.ndarray
    labels: list[str]
    domain: np.ndarray
    flags: np.ndarray | None

    @property
    def checks(self) -> int:
        return int(self.counts[CHECKS])

    @property
    def outside(self) -> int:
        return int(self.counts[OUTSIDE])

    @property
    def float_outside(self) -> int:
        return int(self.counts[FLOAT_OUTSIDE])

    def describe(self, float_view: bool = False) -> str:
        """The first failure, with everything needed to reproduce it."""
        f = self.first[NF:] if float_view else self.first[:NF]
        if not np.isfinite(f[0]):
            return "no failure"
        s, i, k = int(f[0]), int(f[1]), int(f[4])
        flags = "" if self.flags is None else f", node flags {int(self.flags[i])}"
        return (f"{self.outside if not float_view else self.float_outside} outside; first: "
                f"{self.labels[s]}, node {i} domain {self.domain[i].tolist()}{flags}, "
                f"(u, v) = ({f[2]!r}, {f[3]!r}), slab {k} = [{f[5]!r}, {f[6]!r}], "
                f"m·s in [{f[7]!r}, {f[8]!r}]")


def check_enclosures(kernels, params, domain, dirs, slabs, per_node, *, labels=None, seed=0,
                     slack=-1.0, flags=None) -> Check:
    """Sample ``per_node`` points in every node and test them against its enclosures.

    Parameters
    ----------
    kernels : core.codegen.Kernels
    params : parameter values (kernel order)
    domain : (N, 4) node domains
    dirs, slabs : (K, N, 3, 3) and (K, N, 3, 2), or (N, 3, 3) and (N, 3, 2) for K = 1:
        K enclosures of the same nodes (e.g. both kinds, reduced and not)
    slack : absolute slack of the float view; negative turns it off
    """
    p = np.ascontiguousarray(np.asarray(params, dtype=np.float64).ravel())
    if p.size == 0:
        p = np.zeros(1)
    dirs = np.asarray(dirs, dtype=np.float64)
    slabs = np.asarray(slabs, dtype=np.float64)
    if dirs.ndim == 3:
        dirs, slabs = dirs[None], slabs[None]
    counts = np.zeros(6, np.int64)
    first = np.full(2 * NF, np.nan)
    _check_nodes(kernels.interval, kernels.point, p,
                 np.ascontiguousarray(domain, dtype=np.float64), np.ascontiguousarray(dirs),
                 np.ascontiguousarray(slabs), int(per_node), int(seed), float(slack), counts,
                 first)
    TOTALS["sampled"] += int(counts[SAMPLED])
    TOTALS["defined"] += int(counts[DEFINED])
    TOTALS["checks"] += int(counts[CHECKS])
    TOTALS["float_checks"] += int(counts[FLOAT_CHECKS])
    labels = labels or [f"set {s}" for s in range(dirs.shape[0])]
    return Check(counts, first, labels, np.asarray(domain), flags)


def check_trees(kernels, trees: dict, per_node, *, seed=0, slack=-1.0) -> Check:
    """:func:`check_enclosures` for several trees of one surface with the same subdivision
    (``trees``: label -> Tree), each point tested against every tree's node."""
    labels = list(trees)
    t0 = trees[labels[0]]
    for label in labels[1:]:
        assert np.array_equal(trees[label].domain, t0.domain), \
            f"{label}: the subdivision differs from {labels[0]}"
    dirs = np.stack([trees[k].directions for k in labels])
    slabs = np.stack([trees[k].slabs for k in labels])
    return check_enclosures(kernels, t0.params, t0.domain, dirs, slabs, per_node,
                            labels=labels, seed=seed, slack=slack, flags=t0.flags)


def assert_contained(check: Check, float_view: bool = False):
    assert check.outside == 0, check.describe()
    if float_view:
        assert check.float_outside == 0, check.describe(float_view=True)


def part_arrays(parts):
    """Domain, directions and slabs of :class:`core.enclosure.PartEnclosure` objects."""
    domain = np.array([[*e.u, *e.v] for e in parts])
    return domain, np.stack([e.directions for e in parts]), np.stack([e.slabs for e in parts])


def points_per_node(nodes: int, target: int = 300_000, lo: int = 16, hi: int = 4096) -> int:
    """Points per node so that a tree gets about ``target`` points (at least ``lo`` each)."""
    return int(np.clip(target // max(nodes, 1), lo, hi))


# -- the sample surfaces ------------------------------------------------------------------

KINDS = ("parallelepiped", "box")
CONFIGS = [(kind, red) for kind in KINDS for red in (True, False)]
SAMPLES = sample_names()
FULL_RUN = set()          # sample surfaces whose every node was checked in this run


@functools.cache
def _surface(name):
    s = load_surface(name)
    s.kernels()
    return s


@functools.cache
def _tree(name, kind, reduce, box_if_tighter=True):
    return build_tree(_surface(name), TreeOptions(enclosure=kind, reduce=reduce,
                                                  box_if_tighter=box_if_tighter))


def _label(kind, reduce):
    return f"{kind}{'' if reduce else ' unreduced'}"


@pytest.mark.parametrize("name", SAMPLES)
def test_enclosures_of_every_node_contain_every_sampled_point(name):
    trees = {_label(k, r): _tree(name, k, r) for k, r in CONFIGS}
    t = next(iter(trees.values()))
    per_node = points_per_node(t.parts)
    check = check_trees(_surface(name).kernels(), trees, per_node, seed=1,
                        slack=1e-9 * t.scale)
    assert check.counts[DEFINED] >= 0.9 * check.counts[SAMPLED]
    assert_contained(check, float_view=True)
    FULL_RUN.add(name)


def test_checker_finds_points_outside_a_slightly_shrunk_enclosure():
    # The sampling reaches the extremes: an axis box cut by 1% of its width misses points in
    # nearly every node; a leaf parallelepiped whose side slabs are cut to 70% of their width
    # (the mean value form leaves them about 85% full; its thickness only about 23% full)
    # misses points in nearly every leaf.
    saved = TOTALS.copy()
    s = _surface("sphere")
    box = _tree("sphere", "box", False)
    shrunk = box.slabs.copy()
    shrunk[:, :, 1] -= 0.01 * (shrunk[:, :, 1] - shrunk[:, :, 0])
    missed = [check_enclosures(s.kernels(), (), box.domain[i:i + 1], box.directions[i:i + 1],
                               shrunk[i:i + 1], 64).outside > 0
              for i in range(0, box.parts, 7)]
    assert np.mean(missed) > 0.9, np.mean(missed)
    pp = _tree("sphere", "parallelepiped", False)
    leaves = np.flatnonzero(pp.is_leaf())[::5]
    thin = pp.slabs[leaves].copy()
    mid, half = thin[:, 1:].mean(axis=2), 0.5 * (thin[:, 1:, 1] - thin[:, 1:, 0])
    thin[:, 1:, 0], thin[:, 1:, 1] = mid - 0.7 * half, mid + 0.7 * half
    missed = [check_enclosures(s.kernels(), (), pp.domain[i:i + 1], pp.directions[i:i + 1],
                               thin[j:j + 1], 64).outside > 0 for j, i in enumerate(leaves)]
    assert np.mean(missed) > 0.8, np.mean(missed)
    check = check_enclosures(s.kernels(), (), box.domain, box.directions, shrunk, 16)
    assert check.outside > 0 and "node" in check.describe()
    TOTALS.clear()
    TOTALS.update(saved)               # deliberate misses are not counted as checked points


@pytest.mark.parametrize("name", SAMPLES)
@pytest.mark.parametrize("kind", KINDS)
def test_reduction_never_widens_a_parent(name, kind):
    # the reduction alone (nodes keep their parallelepipeds: box_if_tighter off)
    reduced, plain = _tree(name, kind, True, False), _tree(name, kind, False)
    # the subdivision and the normals do not depend on the reduction
    assert np.array_equal(reduced.domain, plain.domain)
    assert np.array_equal(reduced.directions, plain.directions)
    lo_r, hi_r = reduced.slabs[..., 0], reduced.slabs[..., 1]
    lo_p, hi_p = plain.slabs[..., 0], plain.slabs[..., 1]
    empty = np.isnan(lo_p) | np.isnan(hi_p)
    inside = (lo_r >= lo_p) & (hi_r <= hi_p) & (lo_r <= hi_r)
    bad = np.argwhere(~inside & ~empty)
    assert len(bad) == 0, (
        f"{name} {kind}: {len(bad)} reduced slabs not inside the unreduced ones; first node "
        f"{bad[0][0]} slab {bad[0][1]}: reduced {reduced.slabs[tuple(bad[0])].tolist()} vs "
        f"{plain.slabs[tuple(bad[0])].tolist()}")
    # and the leaves are not reduced at all
    leaf = reduced.is_leaf()
    np.testing.assert_array_equal(reduced.slabs[leaf], plain.slabs[leaf])


@pytest.mark.parametrize("name", SAMPLES)
def test_a_node_keeps_its_box_only_where_it_is_tighter(name):
    """With ``box_if_tighter`` (the default) a node either keeps its reduced parallelepiped
    exactly or has the axes as its normals and no larger a volume."""
    chosen, kept = _tree(name, "parallelepiped", True), _tree(name, "parallelepiped", True, False)
    assert np.array_equal(chosen.domain, kept.domain)
    boxed = chosen.boxed()
    same = ~boxed
    np.testing.assert_array_equal(chosen.directions[same], kept.directions[same])
    np.testing.assert_array_equal(chosen.slabs[same], kept.slabs[same])
    v_box = enc.parallelepiped_volume(chosen.directions[boxed], chosen.slabs[boxed])
    v_ppd = enc.parallelepiped_volume(kept.directions[boxed], kept.slabs[boxed])
    finite = np.isfinite(v_ppd)
    assert (v_box[finite] <= v_ppd[finite]).all()


def test_reduction_tightens_inner_nodes_of_the_parallelepiped_tree():
    reduced, plain = _tree("torus", "parallelepiped", True), _tree("torus", "parallelepiped", False)
    inner = ~reduced.is_leaf()
    assert reduced.volumes["volume_parallelepiped"][inner].sum() \
        < plain.volumes["volume_parallelepiped"][inner].sum()


# -- random formulas and domains (Hypothesis) ---------------------------------------------

_LEAVES = st.sampled_from(["u", "v", "u", "v", "u", "v", "0", "1", "2", "0.5", "0.1", "3",
                           "pi", "1e-3", "1e3"])
_UNARY = st.sampled_from(["sin", "cos", "exp", "sqrt", "log", "atan", "tanh", "abs"])
_BINARY = st.sampled_from(["+", "-", "*", "/"])


def _formula(depth):
    if depth == 0:
        return _LEAVES
    sub = _formula(depth - 1)
    binary = st.builds(lambda a, op, b: f"({a} {op} {b})", sub, _BINARY, sub)
    return st.one_of(
        _LEAVES,
        st.builds(lambda f, a: f"{f}({a})", _UNARY, sub),
        binary,
        binary,
        st.builds(lambda a, n: f"({a})^{n}", sub, st.sampled_from([2, 3])),
    )


_CENTRES = st.one_of(st.sampled_from([0.0, 1.0, -1.0, 0.3, math.pi / 2, 1e6, -1e6, 1e-300]),
                     st.floats(-10, 10, allow_nan=False))
_WIDTHS = st.sampled_from([1e-12, 1e-6, 1e-3, 0.1, 0.5, 1.0, 3.0, 10.0, 1e6])


@st.composite
def _interval(draw):
    """Adversarial parameter intervals: tiny, huge, straddling 0, touching 0 from one side."""
    w = draw(_WIDTHS)
    shape = draw(st.sampled_from(["centred", "from0", "to0", "centred"]))
    if shape == "from0":
        lo, hi = 0.0, w
    elif shape == "to0":
        lo, hi = -w, 0.0
    else:
        c = draw(_CENTRES)
        lo, hi = c - w, c + w
    assume(lo < hi)
    return lo, hi


_FRACTIONS = st.one_of(st.sampled_from([0.0, 0.5, 1.0, 1e-9, 1 - 1e-9]),
                       st.floats(0, 1, allow_nan=False))


@st.composite
def _sub_box(draw):
    a, b = sorted((draw(_FRACTIONS), draw(_FRACTIONS)))
    c, d = sorted((draw(_FRACTIONS), draw(_FRACTIONS)))
    return a, b, c, d


def _scaled(lo, hi, a, b):
    x, y = (1 - a) * lo + a * hi, (1 - b) * lo + b * hi
    x, y = min(max(x, lo), hi), min(max(y, lo), hi)
    return min(x, y), max(x, y)


#: Examples of the random-formula test (each compiles a kernel, about 0.3 s);
#: ``PARATRACE_ENCLOSURE_EXAMPLES=500`` makes it a soak test.
EXAMPLES = int(os.environ.get("PARATRACE_ENCLOSURE_EXAMPLES", "20"))


@settings(max_examples=EXAMPLES, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(x=_formula(2), y=_formula(2), z=_formula(3), u=_interval(), v=_interval(),
       boxes=st.lists(_sub_box(), min_size=3, max_size=3))
@example(x="u", y="u", z="exp((1 / u))", u=(0.0, 1e-12), v=(0.0, 1e-12),
         boxes=[(0.0, 0.0, 0.0, 0.0)] * 3)        # every value beyond the doubles: empty
@example(x="u", y="u", z="exp(u)", u=(-1e6, 1e6), v=(0.0, 1e-12),
         boxes=[(0.0, 0.0, 0.0, 0.0)] * 3)        # beyond the doubles for u > 709.8
def test_random_formulas_enclosures_contain_every_sampled_point(x, y, z, u, v, boxes):
    try:
        surface = Surface.from_formulas(x, y, z, u=u, v=v)
    except FormulaError:                  # a constant part folds to no finite number
        assume(False)
    kernels = surface.kernels()
    trees = {}
    for kind, red in ((k, True) for k in KINDS):
        trees[_label(kind, red)] = build_tree(surface, TreeOptions(enclosure=kind,
                                                                   max_parts=2000))
    plain = build_tree(surface, TreeOptions(max_parts=2000, reduce=False))
    trees[_label("parallelepiped", False)] = plain
    TOTALS["formulas"] += 1
    TOTALS["formula_nodes"] += plain.parts
    note = f"x = {x!r}, y = {y!r}, z = {z!r}, u in {u!r}, v in {v!r}"
    check = check_trees(kernels, trees, 24, seed=2)
    assert check.outside == 0, f"{note}: {check.describe()}"
    # the reduction never widens (a node that kept its axis box has other normals)
    reduced = trees[_label("parallelepiped", True)]
    red = reduced.slabs
    ok = ((red[..., 0] >= plain.slabs[..., 0]) & (red[..., 1] <= plain.slabs[..., 1])) \
        | np.isnan(plain.slabs[..., 0]) | reduced.boxed()[:, None]
    assert ok.all(), f"{note}: reduced slab wider at node {np.argwhere(~ok)[0].tolist()}"
    # single parts over random sub-boxes
    parts = {kind: [] for kind in KINDS}
    for a, b, c, d in boxes:
        pu, pv = _scaled(*u, a, b), _scaled(*v, c, d)
        for kind in KINDS:
            parts[kind].append(enclose_part(kernels, pu, pv, surface.param_values, kind))
    domain, _, _ = part_arrays(parts["box"])
    dirs = np.stack([part_arrays(parts[k])[1] for k in KINDS])
    slabs = np.stack([part_arrays(parts[k])[2] for k in KINDS])
    check = check_enclosures(kernels, surface.param_values, domain, dirs, slabs, 2000,
                             labels=list(KINDS), seed=3)
    assert check.outside == 0, f"{note}: {check.describe()}"


# -- thinness: second order for the parallelepiped, first order for the box ----------------

@pytest.mark.parametrize("name, u0, v0", [("torus", 0.7, 1.1), ("sphere", 1.0, 1.2),
                                          ("cycloid", 2.5, 4.0)])
def test_parallelepiped_thickness_falls_quadratically_and_box_linearly(name, u0, v0):
    s = _surface(name)
    thick, box = [], []
    parts = []
    for h in (0.2, 0.1, 0.05, 0.025):
        e = enclose_part(s.kernels(), (u0 - h, u0 + h), (v0 - h, v0 + h), s.param_values)
        b = enclose_part(s.kernels(), (u0 - h, u0 + h), (v0 - h, v0 + h), s.param_values, "box")
        assert not e.flags & enc.FLAG_DEGENERATE
        thick.append(e.thickness)
        box.append(np.linalg.norm(b.slabs[:, 1] - b.slabs[:, 0]))
        parts += [e, b]
    thick, box = np.array(thick), np.array(box)
    assert np.all(thick[:-1] / thick[1:] > 3.0), thick[:-1] / thick[1:]
    assert np.all((box[:-1] / box[1:] > 1.6) & (box[:-1] / box[1:] < 2.6)), box[:-1] / box[1:]
    # the thin enclosures still hold the parts
    assert_contained(check_enclosures(s.kernels(), s.param_values, *part_arrays(parts), 4000))


# -- degenerate parts ---------------------------------------------------------------------

def test_whitney_pinch_point_root_is_degenerate_and_encloses_its_samples():
    s = _surface("whitney")
    tree = _tree("whitney", "parallelepiped", True)
    assert tree.domain[0].tolist() == [-1.0, 1.0, -1.0, 1.0]
    assert tree.flags[0] & enc.FLAG_DEGENERATE          # s_v = 0 at the centre (0, 0)
    root = enclose_part(s.kernels(), (-1, 1), (-1, 1))
    assert root.flags & enc.FLAG_DEGENERATE
    assert np.all(np.isfinite(root.slabs))
    # parts around the pinch point, from the whole domain down to 1e-12
    parts = [enclose_part(s.kernels(), (-h, h), (-h, h), (), kind)
             for h in 10.0 ** -np.arange(0, 13, 2) for kind in KINDS]
    parts += [enclose_part(s.kernels(), (0, h), (-h, 0), (), kind)
              for h in 10.0 ** -np.arange(0, 13, 3) for kind in KINDS]
    assert_contained(check_enclosures(s.kernels(), (), *part_arrays(parts), 20_000,
                                      slack=1e-12))
    assert_contained(check_trees(s.kernels(), {_label(k, r): _tree("whitney", k, r)
                                               for k, r in CONFIGS}, 20_000, slack=1e-12))


#: (surface, parts) near a pole, tip, cusp or spike: nested parts touching the bad edge.
_DEGENERATE = {
    "raindrop tip v = 0": ("raindrop", lambda h: ((0.3 - h, 0.3 + h), (0.0, h))),
    "raindrop tip, whole circle": ("raindrop", lambda h: ((-math.pi, math.pi), (0.0, h))),
    "sphere pole v = 0": ("sphere", lambda h: ((1.0 - h, 1.0 + h), (0.0, h))),
    "sphere pole v = pi": ("sphere", lambda h: ((2.0, 2.0 + h), (math.pi - h, math.pi))),
    "dini spike v = 0.05": ("dini", lambda h: ((1.0, 1.0 + h), (0.05, 0.05 + h))),
    "dini cuspidal edge v = pi/2": ("dini", lambda h: ((1.0, 1.0 + h),
                                                       (math.pi / 2 - h, math.pi / 2 + h))),
    "enneper centre u = 0": ("enneper", lambda h: ((0.0, h), (0.5, 0.5 + h))),
    "seashell apex u = 0": ("seashell", lambda h: ((0.0, h), (1.0, 1.0 + h))),
    "cycloid fold u = pi/2": ("cycloid", lambda h: ((math.pi / 2 - h, math.pi / 2 + h),
                                                    (4.0, 4.0 + h))),
    "steiner pinch point (0, 0, 1)": ("steiner", lambda h: ((-h, h), (math.pi / 4 - h,
                                                                      math.pi / 4 + h))),
}


@pytest.mark.parametrize("case", list(_DEGENERATE))
def test_poles_tips_and_spikes_enclosures_contain_their_samples(case):
    name, part = _DEGENERATE[case]
    s = _surface(name)
    parts = [enclose_part(s.kernels(), *part(h), s.param_values, kind)
             for h in (0.5, 0.1, 1e-2, 1e-4, 1e-8, 1e-12) for kind in KINDS]
    for e in parts:
        assert np.all(np.isfinite(e.slabs)), (case, e.u, e.v, e.slabs)
    assert_contained(check_enclosures(s.kernels(), s.param_values, *part_arrays(parts), 20_000,
                                      slack=1e-9))
    # and the tree's nodes along that edge get a denser sampling
    (u_lo, u_hi), (v_lo, v_hi) = part(1e-3)
    trees = {_label(k, r): _tree(name, k, r) for k, r in CONFIGS}
    d = trees[_label("parallelepiped", True)].domain
    near = np.flatnonzero((d[:, 0] <= u_hi) & (d[:, 1] >= u_lo) & (d[:, 2] <= v_hi)
                          & (d[:, 3] >= v_lo))
    dirs = np.stack([t.directions[near] for t in trees.values()])
    slabs = np.stack([t.slabs[near] for t in trees.values()])
    assert_contained(check_enclosures(s.kernels(), s.param_values, d[near], dirs, slabs, 2000,
                                      labels=list(trees)))


#: Formulas with a singularity inside or at the edge of the domain, and which parts contain
#: it (their enclosure must be unbounded: there is no bounded convex set around them).
_SINGULAR = {
    "1/u across u = 0": (("1/u", "v", "u*v"), (-1, 1), (-1, 1),
                         lambda d: (d[:, 0] <= 0) & (d[:, 1] >= 0)),
    "u/(u^2+v^2) at (0, 0)": (("u/(u^2+v^2)", "v/(u^2+v^2)", "u*v"), (-1, 1), (-1, 1),
                              lambda d: (d[:, 0] <= 0) & (d[:, 1] >= 0) & (d[:, 2] <= 0)
                              & (d[:, 3] >= 0)),
    "1/(u - 0.3), 0.3 not a double": (("1/(u - 0.3)", "v", "sin(u*v)"), (0, 1), (0, 1),
                                      lambda d: (d[:, 0] <= 0.3) & (d[:, 1] > 0.3)),
    "tan(u) across pi/2": (("u", "v", "tan(u)*v"), (0, 2), (0.5, 1),
                           lambda d: (d[:, 0] <= math.pi / 2) & (d[:, 1] > math.pi / 2)),
    "log(u) at u = 0": (("u", "v", "log(u) + v"), (0, 1), (0, 1),
                        lambda d: d[:, 0] <= 0),
    "sqrt and log at the edges": (("sqrt(u)", "sqrt(v)", "u*log(v)"), (0, 1), (0, 1), None),
    "1/(u*v) on a corner": (("u", "v", "1/(u*v)"), (0, 1), (0, 2),
                            lambda d: (d[:, 0] <= 0) | (d[:, 2] <= 0)),
}


@pytest.mark.parametrize("case", list(_SINGULAR))
def test_division_by_zero_gives_unbounded_enclosures_and_contains_defined_points(case):
    (x, y, z), u, v, singular = _SINGULAR[case]
    s = Surface.from_formulas(x, y, z, u=u, v=v)
    trees = {_label(k, r): build_tree(s, TreeOptions(enclosure=k, reduce=r, max_parts=3000))
             for k, r in CONFIGS}
    for label, t in trees.items():
        if any(t.limits.values()):
            assert t.limit_warnings(), label
            for lim, bit in LIMITS.items():
                assert np.count_nonzero(t.flags & bit) == t.limits[lim]
        if singular is not None:
            sing = singular(t.domain)
            bounded = np.all(np.isfinite(t.slabs), axis=(1, 2))
            assert sing.any()
            bad = np.flatnonzero(sing & bounded)
            assert len(bad) == 0, (f"{case} {label}: node {bad[0]} {t.domain[bad[0]].tolist()} "
                                   f"holds the singularity but has bounded slabs "
                                   f"{t.slabs[bad[0]].tolist()}")
            assert t.flags[sing].astype(bool).all()         # flagged undefined/unbounded
    assert_contained(check_trees(s.kernels(), trees, 64, seed=4))


# -- limits are reported --------------------------------------------------------------------

@pytest.mark.parametrize("limit, options", [("max_parts", {"max_parts": 50}),
                                            ("max_depth", {"max_depth": 3}),
                                            ("min_width", {"min_width": 0.9})])
def test_limits_are_reported(limit, options):
    s = _surface("cycloid")
    tree = build_tree(s, TreeOptions(**options))
    assert tree.limits[limit] > 0
    assert np.count_nonzero(tree.flags & LIMITS[limit]) == tree.limits[limit]
    warnings = tree.limit_warnings()
    assert warnings and any(limit in w for w in warnings)
    if limit == "max_parts":
        assert tree.parts <= 50
    if limit == "max_depth":
        assert tree.depth == 3
    # a stopped tree is coarse, not wrong
    assert_contained(check_enclosures(s.kernels(), (), tree.domain, tree.directions,
                                      tree.slabs, 2000, slack=1e-9 * tree.scale))


def test_no_limit_is_reported_on_a_default_tree():
    tree = _tree("torus", "parallelepiped", True)
    assert not any(tree.limits.values())
    assert tree.limit_warnings() == []


# -- the count -----------------------------------------------------------------------------

def test_points_checked_in_this_run():
    """Reports :data:`TOTALS` (visible with ``-s``); a full run checks over 10**6 points."""
    print(f"\nenclosure tests: {TOTALS['sampled']:,} points sampled, {TOTALS['defined']:,} "
          f"defined, {TOTALS['checks']:,} point-in-enclosure checks (3 slabs each), "
          f"{TOTALS['float_checks']:,} float slab checks")
    if FULL_RUN == set(SAMPLES):
        assert TOTALS["sampled"] >= 1_000_000
