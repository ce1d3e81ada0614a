"""The binary tree of parts: adaptive subdivision and bottom-up reduction (Sect. 4).

The surface's parameter rectangle is halved, in u or in v, while a part's corner boxes are not
small against it (:func:`core.enclosure.corner_ratio`, Sect. 4 of Barth, Lieger and Schindler
1994: "the red corner boxes of Fig. 3 must be small against the other dimensions of the part"),
or while an interval is unbounded or a formula undefined somewhere in the part. The direction
halved is the one whose derivative interval contributes more to the corner boxes. Every node,
inner or leaf, keeps its parameter domain and its enclosure (Sect. 2, :mod:`core.enclosure`);
every leaf keeps its linear approximation — the parallelogram ``s0 + a s_u + b s_v`` at its
centre, or at the nearest point where s is finite — for the start of Newton's iteration.

After the top-down build, the bottom-up reduction cuts each parent's slabs to the hull of its
parts' extents along the parent's own normals: "every surface part is enclosed by the union of
the enclosures of its halves" (Sect. 4). The extents come from the same rigorous mean value
bounds (Eq. 2.7) of the descendants, evaluated along the parent's directions, so a reduced slab
is still outward-rounded and never wider than before.

The tree is flat, in breadth-first order: a node's children come after it and next to each
other, which numba traverses with a fixed stack. What the traversal reads of a node — its slab
normals and bounds, its first child and its leaf row — is one record (:data:`NODE`, numpy's
structured dtype, 128 bytes: two cache lines), what a leaf's Newton start and proofs read one
record of the leaf (:data:`LEAF`), as pbrt flattens its tree into ``LinearBVHNode`` records;
numba reads their fields by name.
The limits of :class:`core.config.TreeOptions` end the subdivision where they must; each part
they stop is counted (:attr:`Tree.limits`), never silently dropped.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numba
import numpy as np
from numba import prange, types

from . import enclosure as enc
from .codegen import (
    INTERVAL_FLAG,
    INTERVAL_FN,
    INTERVAL_STRIDE,
    LO_D_U,
    LO_D_V,
    POINT_FN,
    njit_first_class,
)
from .config import NEWTON_MARGIN, Enclosure, TreeOptions
from .interval import iadd, ihull, iintersect, imul, isub
from .vectors import dot_box, midpoint, widened

#: Node flag bits above the record's FLAG_* bits (core.enclosure): the limit that stopped it.
LIMIT_DEPTH = 16
LIMIT_WIDTH = 32
LIMIT_PARTS = 64
LIMIT_SINGULAR = 128
#: A part narrower than ``singular_width`` (across its halving) whose corner boxes still
#: exceed its parallelogram (ratio above this) is singular: it is not halved further.
SINGULAR_RATIO = 1.0
LIMITS = {"max_depth": LIMIT_DEPTH, "min_width": LIMIT_WIDTH, "max_parts": LIMIT_PARTS,
          "singular_width": LIMIT_SINGULAR}

_JIT = {"cache": True, "error_model": "numpy"}


@numba.njit(cache=True)
def _grow(a, cap):
    b = np.empty((cap,) + a.shape[1:], a.dtype)
    b[:a.shape[0]] = a
    return b


@numba.njit(**_JIT)
def _box_diagonal(rec):
    s = 0.0
    for j in range(3):
        w = rec[enc.BOX + 2 * j + 1] - rec[enc.BOX + 2 * j]
        s += w * w
    return math.sqrt(s) if s == s else math.inf


@numba.njit(inline="always", cache=True, error_model="numpy", _nrt=False)
def newton_region(domain, i, margin):
    """``(u_lo, u_hi, v_lo, v_hi)``: where Newton's iteration runs for leaf ``i`` — its box
    widened by ``margin`` of its widths on every side, within the surface's domain
    (``domain[0]``, the root's). The tracer and the tree compute it with this one function,
    so both have the same bounds to the bit."""
    return widened(domain[i, 0], domain[i, 1], domain[i, 2], domain[i, 3], margin,
                   domain[0, 0], domain[0, 1], domain[0, 2], domain[0, 3])


@njit_first_class(types.void(INTERVAL_FN, types.float64[::1], types.float64[:, ::1],
                             types.int64[::1], types.float64, types.float64[:, ::1]),
                  parallel=True, **_JIT)
def _newton_tangents(interval, p, domain, leaves, margin, out):
    """``out[j]`` = S_u, S_v over the Newton region (:func:`newton_region`) of node
    ``leaves[j]`` (bounds x_lo, x_hi, ... of S_u, then of S_v; entire where a formula is
    undefined somewhere in the region)."""
    for j in prange(len(leaves)):
        e_lo, e_hi, f_lo, f_hi = newton_region(domain, leaves[j], margin)
        r = interval(e_lo, e_hi, f_lo, f_hi, p)
        for c in range(3):
            if r[INTERVAL_FLAG] != 0.0:
                out[j, 2 * c], out[j, 2 * c + 1] = -math.inf, math.inf
                out[j, 6 + 2 * c], out[j, 7 + 2 * c] = -math.inf, math.inf
            else:
                at = INTERVAL_STRIDE * c
                out[j, 2 * c], out[j, 2 * c + 1] = r[at + LO_D_U], r[at + LO_D_U + 1]
                out[j, 6 + 2 * c], out[j, 7 + 2 * c] = r[at + LO_D_V], r[at + LO_D_V + 1]


#: build_tree's ``progress`` callback while it runs (called from the numba level loop).
_progress: list = [None]


def _level_done(levels: int, parts: int) -> None:
    if _progress[0] is not None:
        _progress[0](levels, parts)


_SUBDIVIDE_SIG = types.Tuple((
    types.float64[:, ::1], types.float64[:, ::1], types.int32[::1], types.int16[::1],
    types.int32[:, ::1], types.uint8[::1]))(
    POINT_FN, INTERVAL_FN, types.float64[::1], types.float64[::1], types.float64,
    types.float64, types.int64, types.float64, types.float64, types.int64, types.float64,
    types.float64)


@numba.njit(parallel=True, **_JIT)
def _records(point, interval, p, domain, recs, crit, lo, hi):
    """Records (:func:`core.enclosure.part_record`) and criteria of nodes lo..hi-1, in
    parallel: ``crit[i] = (ratio, size, growth_u, growth_v)``."""
    for i in prange(lo, hi):
        rec = recs[i]
        enc.part_record(point, interval, domain[i, 0], domain[i, 1], domain[i, 2],
                        domain[i, 3], p, rec)
        ratio, corner, gu, gv = enc.corner_ratio(rec)
        crit[i, 0] = ratio
        crit[i, 1] = corner if math.isfinite(corner) else _box_diagonal(rec)
        crit[i, 2] = gu
        crit[i, 3] = gv


@numba.njit(_SUBDIVIDE_SIG, **_JIT)
def _subdivide(point, interval, p, root, tol, min_size, max_depth, min_wu, min_wv,
               max_parts, singular_width, max_corner):
    """Top-down build (Sect. 4), one level at a time: the parts of a level are enclosed in
    parallel, then halved in order (breadth first). Returns the trimmed arrays."""
    cap = 64
    domain = np.empty((cap, 4))
    recs = np.empty((cap, enc.RECORD))
    crit = np.empty((cap, 4))
    parent = np.empty(cap, np.int32)
    level = np.empty(cap, np.int16)
    children = np.full((cap, 2), -1, np.int32)
    flags = np.zeros(cap, np.uint8)
    domain[0, :] = root
    parent[0] = -1
    level[0] = 0
    root_wu = root[1] - root[0]
    root_wv = root[3] - root[2]
    n = 1
    first = 0
    while first < n:
        last = n
        _records(point, interval, p, domain, recs, crit, first, last)
        for i in range(first, last):
            f = int(recs[i, enc.FLAGS])
            flags[i] = f
            if f & enc.FLAG_EMPTY:
                continue
            ratio, size, gu, gv = crit[i, 0], crit[i, 1], crit[i, 2], crit[i, 3]
            if (ratio <= tol and size <= max_corner) or size <= min_size:
                continue
            u_lo, u_hi, v_lo, v_hi = domain[i, 0], domain[i, 1], domain[i, 2], domain[i, 3]
            # the direction: the larger growth of the corner boxes, else the wider side
            wu = (u_hi - u_lo) / root_wu if root_wu > 0 else 0.0
            wv = (v_hi - v_lo) / root_wv if root_wv > 0 else 0.0
            if ratio == math.inf:
                # unbounded: a singularity (or an undefined region) in the part. Where only
                # one tangent is unbounded the singular set runs along the other parameter
                # (a line u = c or v = c, or the domain's edge): halve across it only, so
                # that the part stays one long strip around the line
                inf_u = not math.isfinite(gu)
                inf_v = not math.isfinite(gv)
                if inf_u != inf_v:
                    split_u = inf_u
                    across = wu if inf_u else wv
                else:
                    split_u = wu >= wv
                    across = max(wu, wv)
                if across <= singular_width:
                    flags[i] |= LIMIT_SINGULAR      # a singularity: stays unbounded
                    continue
            else:
                if math.isfinite(gu) and math.isfinite(gv) and (gu > 0.0 or gv > 0.0):
                    split_u = gu >= gv
                else:
                    split_u = wu >= wv
                # bounded, yet not flattening: beside a singular line that falls between two
                # floats (|cos v|**0.3 at v = pi/2) the tangents are finite but huge, and
                # halving towards the line gains nothing down to the float spacing
                if ratio > SINGULAR_RATIO and (wu if split_u else wv) <= singular_width:
                    flags[i] |= LIMIT_SINGULAR
                    continue
            can_u = 0.5 * (u_hi - u_lo) >= min_wu and u_lo < midpoint(u_lo, u_hi) < u_hi
            can_v = 0.5 * (v_hi - v_lo) >= min_wv and v_lo < midpoint(v_lo, v_hi) < v_hi
            if split_u and not can_u:
                split_u = False
            elif not split_u and not can_v:
                split_u = True
            if (split_u and not can_u) or (not split_u and not can_v):
                flags[i] |= LIMIT_WIDTH
                continue
            if level[i] >= max_depth:
                flags[i] |= LIMIT_DEPTH
                continue
            if n + 2 > max_parts:
                flags[i] |= LIMIT_PARTS
                continue
            if n + 2 > cap:
                cap *= 2
                domain = _grow(domain, cap)
                recs = _grow(recs, cap)
                crit = _grow(crit, cap)
                parent = _grow(parent, cap)
                level = _grow(level, cap)
                children = _grow(children, cap)
                flags = _grow(flags, cap)
            for c in range(2):
                k = n + c
                domain[k, 0], domain[k, 1] = u_lo, u_hi
                domain[k, 2], domain[k, 3] = v_lo, v_hi
                parent[k] = i
                level[k] = level[i] + 1
                children[k, 0] = -1
                children[k, 1] = -1
                flags[k] = 0
            if split_u:
                mid = midpoint(u_lo, u_hi)
                domain[n, 1] = mid
                domain[n + 1, 0] = mid
            else:
                mid = midpoint(v_lo, v_hi)
                domain[n, 3] = mid
                domain[n + 1, 2] = mid
            children[i, 0] = n
            children[i, 1] = n + 1
            n += 2
        with numba.objmode():          # progress: one level done, n parts so far
            _level_done(int(level[first]) + 1, n)
        first = last
    return (domain[:n].copy(), recs[:n].copy(), parent[:n].copy(), level[:n].copy(),
            children[:n].copy(), flags[:n].copy())


@numba.njit(parallel=True, **_JIT)
def _enclose_nodes(recs, oriented, dirs, bounds):
    """Slab normals and unreduced slabs of every node (Sect. 2). Returns degenerate flags."""
    n = recs.shape[0]
    degenerate = np.zeros(n, np.uint8)
    for i in prange(n):
        degenerate[i] = enc.directions(recs[i], oriented, dirs[i])
        enc.slabs(recs[i], dirs[i], oriented, bounds[i])
    return degenerate


@numba.njit(**_JIT)
def _inverse_transpose(m, out):
    """``out = m^-T`` for a 3×3 matrix (cofactors); False if singular."""
    c00 = m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1]
    c01 = m[1, 2] * m[2, 0] - m[1, 0] * m[2, 2]
    c02 = m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]
    det = m[0, 0] * c00 + m[0, 1] * c01 + m[0, 2] * c02
    if not abs(det) > 0.0:
        return False
    out[0, 0], out[0, 1], out[0, 2] = c00 / det, c01 / det, c02 / det
    out[1, 0] = (m[0, 2] * m[2, 1] - m[0, 1] * m[2, 2]) / det
    out[1, 1] = (m[0, 0] * m[2, 2] - m[0, 2] * m[2, 0]) / det
    out[1, 2] = (m[0, 1] * m[2, 0] - m[0, 0] * m[2, 1]) / det
    out[2, 0] = (m[0, 1] * m[1, 2] - m[0, 2] * m[1, 1]) / det
    out[2, 1] = (m[0, 2] * m[1, 0] - m[0, 0] * m[1, 2]) / det
    out[2, 2] = (m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]) / det
    return True


@numba.njit(**_JIT)
def _slab_extent(d0, d1, d2, m, inv_t, ok, bounds, rec):
    """Rigorous bounds of d·x over the slab intersection ``{x : m[k]·x in bounds[k]}``.

    With alpha = m^-T d (floating point), d·x = sum alpha_k (m_k·x) + r·x for the residual
    r = d - m^T alpha, enclosed in interval arithmetic; x is bounded by the part's interval
    box B. The result is intersected with d·B, which is also the fallback. (The part's own
    mean value bounds along d would be a third bound: measured on the cycloid and Boy's
    surface it tightens the levels by 2-10 % and costs a quarter of the build, so it is left
    out.)
    """
    lo, hi = enc.extent(d0, d1, d2, rec, False)
    if not ok:
        return lo, hi
    a0 = inv_t[0, 0] * d0 + inv_t[0, 1] * d1 + inv_t[0, 2] * d2
    a1 = inv_t[1, 0] * d0 + inv_t[1, 1] * d1 + inv_t[1, 2] * d2
    a2 = inv_t[2, 0] * d0 + inv_t[2, 1] * d1 + inv_t[2, 2] * d2
    s_lo, s_hi = dot_box(a0, a1, a2, bounds)
    dj = (d0, d1, d2)
    for j in range(3):
        # r_j = d_j - sum_k m[k, j] alpha_k, enclosed
        r_lo, r_hi = dj[j], dj[j]
        t_lo, t_hi = imul(m[0, j], m[0, j], a0, a0)
        r_lo, r_hi = isub(r_lo, r_hi, t_lo, t_hi)
        t_lo, t_hi = imul(m[1, j], m[1, j], a1, a1)
        r_lo, r_hi = isub(r_lo, r_hi, t_lo, t_hi)
        t_lo, t_hi = imul(m[2, j], m[2, j], a2, a2)
        r_lo, r_hi = isub(r_lo, r_hi, t_lo, t_hi)
        t_lo, t_hi = imul(r_lo, r_hi, rec[enc.BOX + 2 * j], rec[enc.BOX + 2 * j + 1])
        s_lo, s_hi = iadd(s_lo, s_hi, t_lo, t_hi)
    if not s_lo <= s_hi:          # an empty slab: no surface in this part
        return s_lo, s_hi
    r_lo, r_hi = iintersect(lo, hi, s_lo, s_hi)
    if not r_lo <= r_hi:
        return s_lo, s_hi
    return r_lo, r_hi


@numba.njit(**_JIT)
def _axis_box(m, inv_t, ok, bounds, rec, out):
    """``out`` (3, 2): a rigorous axis box around the slab intersection of one part."""
    for j in range(3):
        out[j, 0], out[j, 1] = _slab_extent(1.0 if j == 0 else 0.0, 1.0 if j == 1 else 0.0,
                                            1.0 if j == 2 else 0.0, m, inv_t, ok, bounds, rec)


@numba.njit(parallel=True, **_JIT)
def _reduce(recs, children, level, dirs, bounds, box_if_tighter, out):
    """Bottom-up reduction (Sect. 4), rounded outward.

    Each parent's slabs are cut to the hull of its children's (already reduced) enclosures
    along the parent's normals. A child's extent along a direction d is bounded two ways, both
    rigorous, and the tighter is kept: its slabs projected on d (:func:`_slab_extent`), and
    d·B for B the hull of the axis boxes around its leaves' enclosures (refitted bottom-up
    like a bounding volume hierarchy) — the latter keeps the large upper parts tight, where
    projected parallelepipeds grow. The nodes of one level (contiguous, breadth first) are
    reduced in parallel, the deepest level first. With ``box_if_tighter``, every node then
    keeps the tighter of its reduced slabs and its axis box (:func:`_box_is_tighter`).
    """
    n = recs.shape[0]
    out[:, :, :] = bounds
    hull_box = np.empty((n, 3, 2))
    end = n
    while end > 0:
        start = end - 1
        while start > 0 and level[start - 1] == level[end - 1]:
            start -= 1
        for i in prange(start, end):
            _reduce_node(recs, children, dirs, out, hull_box, i)
        end = start
    if box_if_tighter:
        # after the whole reduction, so that every parent was cut by its children's
        # parallelepipeds and boxes both: the tighter of the two is the node's (and the
        # traversal's)
        for i in prange(n):
            if not (int(recs[i, enc.FLAGS]) & enc.FLAG_EMPTY) and \
                    _box_is_tighter(dirs[i], out[i], hull_box[i]):
                for j in range(3):
                    for k in range(3):
                        dirs[i, j, k] = 1.0 if j == k else 0.0
                    out[i, j, 0], out[i, j, 1] = hull_box[i, j, 0], hull_box[i, j, 1]


@numba.njit(**_JIT)
def _reduce_node(recs, children, dirs, out, hull_box, i):
    """Reduce node i from its children (see :func:`_reduce`) and set its axis box."""
    inv_t = np.empty((3, 3))
    empty = int(recs[i, enc.FLAGS]) & enc.FLAG_EMPTY
    if children[i, 0] >= 0 and not empty:
        for k in range(3):
            d0, d1, d2 = dirs[i, k, 0], dirs[i, k, 1], dirs[i, k, 2]
            h_lo, h_hi = math.nan, math.nan
            for c in range(2):
                j = children[i, c]
                if int(recs[j, enc.FLAGS]) & enc.FLAG_EMPTY:
                    continue
                ok = _inverse_transpose(dirs[j], inv_t)
                lo, hi = _slab_extent(d0, d1, d2, dirs[j], inv_t, ok, out[j], recs[j])
                b_lo, b_hi = dot_box(d0, d1, d2, hull_box[j])
                r_lo, r_hi = iintersect(lo, hi, b_lo, b_hi)
                if r_lo <= r_hi:
                    lo, hi = r_lo, r_hi
                h_lo, h_hi = ihull(h_lo, h_hi, lo, hi)
            lo, hi = iintersect(out[i, k, 0], out[i, k, 1], h_lo, h_hi)
            if lo <= hi:
                out[i, k, 0], out[i, k, 1] = lo, hi
    # the axis box around this part, for its parent
    ok = _inverse_transpose(dirs[i], inv_t)
    _axis_box(dirs[i], inv_t, ok, out[i], recs[i], hull_box[i])
    if children[i, 0] >= 0:
        c0, c1 = children[i, 0], children[i, 1]
        for j in range(3):
            h_lo, h_hi = ihull(hull_box[c0, j, 0], hull_box[c0, j, 1],
                               hull_box[c1, j, 0], hull_box[c1, j, 1])
            lo, hi = iintersect(hull_box[i, j, 0], hull_box[i, j, 1], h_lo, h_hi)
            if lo <= hi:
                hull_box[i, j, 0], hull_box[i, j, 1] = lo, hi


@numba.njit(**_JIT)
def _box_is_tighter(m, bounds, box):
    """Whether the axis box ``box`` encloses tighter than the slabs ``m``, ``bounds``: fewer
    unbounded widths, else a smaller volume (the slab widths' product over |det m|, with the
    unbounded widths left out of both products).

    Near a singular line (infinite derivatives, Sect. 3.3) a part's parallelepiped can be
    unbounded in every direction while its interval box is bounded in two: the box then keeps
    the rays that pass beside it out of the part.
    """
    if not (box[0, 0] <= box[0, 1] and box[1, 0] <= box[1, 1] and box[2, 0] <= box[2, 1]):
        return False
    det = abs(m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
              - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
              + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0]))
    n_slab = 0
    n_box = 0
    v_slab = 1.0 / det if det > 0.0 else math.inf
    v_box = 1.0
    for j in range(3):
        w = bounds[j, 1] - bounds[j, 0]
        if math.isfinite(w):
            v_slab *= w
        else:
            n_slab += 1
        w = box[j, 1] - box[j, 0]
        if math.isfinite(w):
            v_box *= w
        else:
            n_box += 1
    if n_box != n_slab:
        return n_box < n_slab
    return v_box < v_slab


#: A node's record: what the traversal reads of it together (:func:`core.intersect.trace_one`).
#: ``directions`` (3, 3): slab normals (rows), Sect. 2; ``slabs`` (3, 2): slab bounds;
#: ``child``: its first half (the second is ``child + 1``), -1 for a leaf; ``leaf``: its row
#: of the leaf records, -1 for an inner node.
NODE = np.dtype([("directions", np.float64, (3, 3)), ("slabs", np.float64, (3, 2)),
                 ("child", np.int32), ("leaf", np.int32)], align=True)
#: A leaf's record: what the tracer reads of a leaf it enters (:func:`core.intersect._leaf`).
#: The parallelogram ``s0 + a s_u + b s_v`` taken at ``anchor`` = (u_a, v_a), Newton's start
#: (Sect. 4); the interval vectors (bounds x_lo, x_hi, y_lo, y_hi, z_lo, z_hi)
#: ``tangent_u``, ``tangent_v`` ⊇ S_u, S_v over the leaf, ``centre`` ⊇ s at the leaf's centre
#: (the mean value form of Eq. 2.7), ``reach_u``, ``reach_v`` ⊇ S_u, S_v over its Newton region
#: (:func:`newton_region`). All float64, in this order: :class:`Tree`'s ``approx``,
#: ``tangents``, ``centre`` and ``reach`` are views of consecutive fields.
LEAF = np.dtype([("s0", np.float64, (3,)), ("s_u", np.float64, (3,)),
                 ("s_v", np.float64, (3,)), ("anchor", np.float64, (2,)),
                 ("tangent_u", np.float64, (6,)), ("tangent_v", np.float64, (6,)),
                 ("centre", np.float64, (6,)),
                 ("reach_u", np.float64, (6,)), ("reach_v", np.float64, (6,))], align=True)


class TreeRecords(NamedTuple):
    """What the tracer reads of a tree (:attr:`Tree.records`): the :data:`NODE` records, the
    :data:`LEAF` records and the parameter domains ``[u_lo, u_hi, v_lo, v_hi]`` of the nodes
    (the root's, ``domain[0]``, is the surface's)."""

    nodes: np.ndarray
    leaves: np.ndarray
    domain: np.ndarray


def _columns(records: np.ndarray, first: str, last: str) -> np.ndarray:
    """The float64 fields ``first`` .. ``last`` (consecutive) of every record as one
    ``(n, k)`` view of the records' memory."""
    fields = records.dtype.fields
    start = fields[first][1]
    stop = fields[last][1] + fields[last][0].itemsize
    floats = records.view(np.float64).reshape(len(records), records.dtype.itemsize // 8)
    return floats[:, start // 8:stop // 8]


def _canonical(a: np.ndarray, dtype: np.dtype, name: str) -> np.ndarray:
    """``a`` as an array of ``dtype`` itself (a file keeps a dtype's fields, not its
    alignment flag, which numba's types tell apart); ValueError for other fields."""
    if not (isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == dtype):
        raise ValueError(f"Tree.{name} must be a 1-d array of {dtype}")
    return np.ascontiguousarray(a).view(dtype)


#: Fractions of a leaf's widths: the grid of points searched for a finite Newton start where
#: the leaf's centre is no point of the surface (a formula undefined there) or overflows.
ANCHOR_FRACTIONS = (0.0, 0.25, 0.5, 0.75, 1.0)


def _anchor_where_not_finite(kernels, params, domain, empty, leaves) -> int:
    """Move the parallelogram of every leaf whose centre is not finite to a point where it is.

    ``leaves`` (:data:`LEAF` records) hold each leaf's s0, s_u, s_v and the point ``anchor``
    = (u_a, v_a) where they were taken, first its centre. Where s or a tangent is not finite
    there (``sqrt(u)`` at u < 0 in a leaf across the edge, ``u*v`` beyond 1.8e308 in a leaf
    1e297 wide of a domain of ±1e300) the leaf's parallelogram, the tracer's Newton start
    (Sect. 4), has no finite point: it is taken instead at the point of a grid of
    :data:`ANCHOR_FRACTIONS` over the leaf nearest to its centre where s and both tangents
    are finite. ``empty`` leaves (:data:`core.enclosure.FLAG_EMPTY`: undefined, or beyond the
    doubles) have no such point and are left as they are. Returns the number of leaves moved.
    """
    bad = ~(np.all(np.isfinite(leaves["s0"]), axis=1) & np.all(np.isfinite(leaves["s_u"]), axis=1)
            & np.all(np.isfinite(leaves["s_v"]), axis=1))
    idx = np.flatnonzero(bad & ~empty)
    if not idx.size:
        return 0
    f = np.asarray(ANCHOR_FRACTIONS)
    fu, fv = (a.ravel() for a in np.meshgrid(f, f))
    order = np.argsort(np.abs(fu - 0.5) + np.abs(fv - 0.5), kind="stable")
    fu, fv = fu[order], fv[order]
    d = domain[idx]
    # (1 - f) lo + f hi: no overflow on a domain of ±1.7e308
    u = (1.0 - fu) * d[:, 0:1] + fu * d[:, 1:2]
    v = (1.0 - fv) * d[:, 2:3] + fv * d[:, 3:4]
    with np.errstate(all="ignore"):
        s, su, sv = kernels.evaluate(u, v, params)
    ok = np.all(np.isfinite(s) & np.isfinite(su) & np.isfinite(sv), axis=2)
    has = ok.any(axis=1)
    j = np.argmax(ok, axis=1)[has]
    rows = np.flatnonzero(has)
    k = idx[has]
    leaves["s0"][k] = s[rows, j]
    leaves["s_u"][k] = su[rows, j]
    leaves["s_v"][k] = sv[rows, j]
    leaves["anchor"][k] = np.stack([u[rows, j], v[rows, j]], axis=1)
    return int(has.sum())


def surface_scale(kernels, u, v, params, n: int = 33) -> float:
    """The surface's size: the diagonal of the box of its finite part
    (:func:`core.camera.framing_box`: poles and overflow cut, computed without overflow) on
    an n×n grid of points. Used for :attr:`TreeOptions.min_size`; 1 if nothing is finite."""
    from .camera import diagonal, framing_box

    uu, vv = np.meshgrid(np.linspace(u[0], u[1], n), np.linspace(v[0], v[1], n))
    with np.errstate(all="ignore"):
        s, _, _ = kernels.evaluate(uu, vv, params)
    lo, hi = framing_box(s.reshape(-1, 3))
    d = diagonal(lo, hi)
    return d if 0.0 < d < math.inf else 1.0


@dataclass
class Tree:
    """The tree of parts of one surface (N nodes, L leaves), breadth first.

    Attributes
    ----------
    domain : (N, 4) float64  ``[u_lo, u_hi, v_lo, v_hi]`` of each part
    nodes : (N,) :data:`NODE`  each node's slabs and links, as the traversal reads them
    parent : (N,) int32  -1 for the root
    level : (N,) int16  depth, the root is 0
    flags : (N,) uint8  FLAG_* of :mod:`core.enclosure` and LIMIT_* of this module
    leaf_records : (L,) :data:`LEAF`  each leaf's parallelogram and interval data
    options : TreeOptions
    params : (P,) float64  the parameter values it was built for
    scale : float  the surface's size (:func:`surface_scale`)
    build_seconds : float
    limits : dict  parts stopped by each limit (``max_depth``, ``min_width``, ``max_parts``)
    volumes : dict  per-level sums (see :meth:`levels`)

    Views of the records, for every reader but the tracer:

    directions : (N, 3, 3) float64  slab normals (rows), Sect. 2
    slabs : (N, 3, 2) float64  slab bounds, reduced if ``options.reduce``
    children : (N, 2) int32  the two halves, -1 for a leaf (``children[i, 1] = children[i, 0]+1``;
        read-only, derived from the nodes' ``child``)
    leaf_index : (N,) int32  row of the leaf records (and of ``approx``) for a leaf, -1 for an
        inner node
    approx : (L, 11) float64  a leaf's parallelogram: s0, s_u, s_v at the point (u_a, v_a)
        of columns 9 and 10, its centre (or, where s is not finite there, the nearest point
        where it is: :func:`_anchor_where_not_finite`); the tracer's Newton start
    tangents : (L, 12) float64  a leaf's interval derivatives S_u, S_v over it (bounds
        x_lo, x_hi, y_lo, ... of S_u, then of S_v; entire where a formula is undefined):
        the tracer proves with them that a ray meets the leaf once
    centre : (L, 6) float64  a leaf's interval enclosure S0 of s at its centre (bounds
        x_lo, x_hi, ...; entire where a formula is undefined in the leaf): with ``tangents``
        the mean value form of Eq. (2.7) along any direction, which lets the tracer exclude a
        leaf in the ray's own frame without a kernel call
    reach : (L, 12) float64  a leaf's interval derivatives S_u, S_v over its Newton region
        (:func:`newton_region`, laid out as ``tangents``): the tracer proves with them that a
        root Newton found beside the leaf is the only one of the region, so none is in the leaf
    """

    domain: np.ndarray
    nodes: np.ndarray
    parent: np.ndarray
    level: np.ndarray
    flags: np.ndarray
    leaf_records: np.ndarray
    options: TreeOptions
    params: np.ndarray
    scale: float
    build_seconds: float
    limits: dict = field(default_factory=dict)
    volumes: dict = field(default_factory=dict)

    def __post_init__(self):
        self.nodes = _canonical(self.nodes, NODE, "nodes")
        self.leaf_records = _canonical(self.leaf_records, LEAF, "leaf_records")

    @property
    def records(self) -> TreeRecords:
        """The arrays the tracer reads (:class:`TreeRecords`)."""
        return TreeRecords(self.nodes, self.leaf_records, self.domain)

    @property
    def directions(self) -> np.ndarray:
        return self.nodes["directions"]

    @property
    def slabs(self) -> np.ndarray:
        return self.nodes["slabs"]

    @cached_property
    def children(self) -> np.ndarray:
        child = self.nodes["child"]
        out = np.stack([child, np.where(child >= 0, child + 1, -1).astype(np.int32)], axis=1)
        out.flags.writeable = False
        return out

    @property
    def leaf_index(self) -> np.ndarray:
        return self.nodes["leaf"]

    @property
    def approx(self) -> np.ndarray:
        return _columns(self.leaf_records, "s0", "anchor")

    @property
    def tangents(self) -> np.ndarray:
        return _columns(self.leaf_records, "tangent_u", "tangent_v")

    @property
    def centre(self) -> np.ndarray:
        return _columns(self.leaf_records, "centre", "centre")

    @property
    def reach(self) -> np.ndarray:
        return _columns(self.leaf_records, "reach_u", "reach_v")

    @property
    def parts(self) -> int:
        """Number of nodes (every node is a surface part)."""
        return len(self.level)

    @property
    def leaves(self) -> int:
        return len(self.leaf_records)

    @property
    def depth(self) -> int:
        return int(self.level.max()) if len(self.level) else 0

    @property
    def nbytes(self) -> int:
        """Bytes held by the tree's arrays (what traversal needs)."""
        return sum(a.nbytes for a in (self.domain, self.nodes, self.parent, self.level,
                                      self.flags, self.leaf_records))

    def is_leaf(self) -> np.ndarray:
        return self.children[:, 0] < 0

    def boxed(self) -> np.ndarray:
        """Nodes whose enclosure is their axis box (slab normals the axes): every node with
        ``enclosure="box"``, else those where the box was tighter (``box_if_tighter``)."""
        return np.all(self.directions == np.eye(3), axis=(1, 2))

    def levels(self) -> list[dict]:
        """Per tree level: ``level``, ``nodes``, ``volume_parallelepiped`` (the enclosures as
        built), ``volume_unreduced`` (before the reduction), ``volume_box`` (the axis-aligned
        interval boxes X×Y×Z of the same parts). Volumes are sums; ``inf`` if unbounded."""
        out = []
        for lv in range(self.depth + 1):
            sel = self.level == lv
            out.append({"level": lv, "nodes": int(sel.sum()),
                        **{k: float(v[sel].sum()) for k, v in self.volumes.items()}})
        return out

    def parallelograms(self) -> np.ndarray:
        """``(L, 4, 3)``: the corners of every leaf's parallelogram ``s0 + a s_u + b s_v``
        (``approx``, Fig. 7) over its domain, at the domain's corners (u_lo, v_lo),
        (u_hi, v_lo), (u_hi, v_hi), (u_lo, v_hi): ``a = ±h_u``, ``b = ±h_v`` around the
        centre, or the corners' offsets from the point where the parallelogram was taken.
        inf or NaN where it is not finite."""
        dom = self.domain[self.leaf_index >= 0]
        lf = self.leaf_records
        s0, s_u, s_v, at = lf["s0"], lf["s_u"], lf["s_v"], lf["anchor"]
        hu = 0.5 * (dom[:, 1] - dom[:, 0])
        hv = 0.5 * (dom[:, 3] - dom[:, 2])
        centred = (at[:, 0] == 0.5 * dom[:, 0] + 0.5 * dom[:, 1]) & \
            (at[:, 1] == 0.5 * dom[:, 2] + 0.5 * dom[:, 3])
        with np.errstate(all="ignore"):
            a = np.where(centred[:, None], np.stack([-hu, hu], axis=1), dom[:, 0:2] - at[:, 0:1])
            b = np.where(centred[:, None], np.stack([-hv, hv], axis=1), dom[:, 2:4] - at[:, 1:2])
            ia, ib = (0, 1, 1, 0), (0, 0, 1, 1)
            return np.stack([s0 + a[:, i, None] * s_u + b[:, j, None] * s_v
                             for i, j in zip(ia, ib, strict=True)], axis=1)

    def frames(self):
        """``(origin, edges)`` of every node's enclosure (the export format of docs/formats.rst)."""
        return enc.parallelepiped_frame(self.directions, self.slabs)

    def arrays(self) -> dict[str, np.ndarray]:
        """The arrays of ``inspect --export`` (docs/formats.rst), plus the slabs themselves."""
        origin, edges = self.frames()
        return {"level": self.level, "parent": self.parent, "children": self.children,
                "domain": self.domain, "origin": origin, "edges": edges,
                "directions": self.directions, "slabs": self.slabs, "flags": self.flags,
                "leaf_index": self.leaf_index, "approx": self.approx,
                "tangents": self.tangents, "centre": self.centre, "reach": self.reach}

    def limit_warnings(self) -> list[str]:
        """One readable line per limit that stopped the subdivision (empty if none)."""
        out = []
        for name, count in self.limits.items():
            if count:
                where = np.flatnonzero(self.flags & LIMITS[name])[0]
                d = self.domain[where]
                out.append(f"{count} part(s) not subdivided further: {name} = "
                           f"{getattr(self.options, name)} reached (first at u in "
                           f"[{d[0]:.6g}, {d[1]:.6g}], v in [{d[2]:.6g}, {d[3]:.6g}])")
        return out


def build_tree(surface, options: TreeOptions | None = None, params=None,
               progress=None) -> Tree:
    """Subdivide a surface into parts and enclose them (Sects. 2 and 4).

    Parameters
    ----------
    surface : core.scene.Surface
    options : TreeOptions, default ``TreeOptions()``
    params : parameter values (dict or sequence); default the surface's own.
    progress : callable ``(levels_done, parts_so_far)``, optional
        Called once per level of the top-down build (from the level loop).

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> t = build_tree(load_surface("sphere"))
    >>> t.leaves > 1 and not any(t.limits.values())
    True
    """
    options = options or TreeOptions()
    kernels = surface.kernels()
    p = np.ascontiguousarray(surface._values(params), dtype=np.float64)
    pk = p if p.size else np.zeros(1)
    start = time.perf_counter()
    root = np.array([surface.u[0], surface.u[1], surface.v[0], surface.v[1]], dtype=np.float64)
    scale = surface_scale(kernels, surface.u, surface.v, pk)
    _progress[0] = progress
    try:
        domain, recs, parent, level, children, flags = _subdivide(
            kernels.point, kernels.interval, pk, root, float(options.tolerance),
            float(options.min_size * scale), int(options.max_depth),
            float(options.min_width * (root[1] - root[0])),
            float(options.min_width * (root[3] - root[2])), int(options.max_parts),
            float(options.singular_width), float(options.max_corner * scale))
    finally:
        _progress[0] = None
    n = len(level)
    oriented = Enclosure(options.enclosure).oriented
    dirs = np.empty((n, 3, 3))
    unreduced = np.empty((n, 3, 2))
    flags |= _enclose_nodes(recs, oriented, dirs, unreduced)
    volume_unreduced = enc.parallelepiped_volume(dirs, unreduced)
    if options.reduce:
        # reduced bottom-up; a node whose axis box is tighter keeps the box (dirs = I)
        bounds = np.empty_like(unreduced)
        _reduce(recs, children, level, dirs, unreduced, bool(options.box_if_tighter), bounds)
    else:
        bounds = unreduced
    leaf = children[:, 0] < 0
    nodes = np.empty(n, NODE)
    nodes["directions"] = dirs
    nodes["slabs"] = bounds
    nodes["child"] = children[:, 0]
    nodes["leaf"] = -1
    nodes["leaf"][leaf] = np.arange(int(leaf.sum()), dtype=np.int32)
    leaves = np.empty(int(leaf.sum()), LEAF)
    dom = domain[leaf]
    leaves["s0"] = recs[leaf, enc.P0:enc.P0 + 3]
    leaves["s_u"] = recs[leaf, enc.TU:enc.TU + 3]
    leaves["s_v"] = recs[leaf, enc.TV:enc.TV + 3]
    leaves["anchor"] = np.stack([0.5 * dom[:, 0] + 0.5 * dom[:, 1],
                                 0.5 * dom[:, 2] + 0.5 * dom[:, 3]], axis=1)
    _anchor_where_not_finite(kernels, pk, dom, (flags[leaf] & enc.FLAG_EMPTY) != 0, leaves)
    leaves["tangent_u"] = recs[leaf, enc.SU:enc.SU + 6]
    leaves["tangent_v"] = recs[leaf, enc.SV:enc.SV + 6]
    leaves["centre"] = recs[leaf, enc.S0:enc.S0 + 6]
    undefined = (flags[leaf] & enc.FLAG_UNDEFINED) != 0
    for a in (_columns(leaves, "tangent_u", "tangent_v"), _columns(leaves, "centre", "centre")):
        a[undefined, 0::2] = -np.inf
        a[undefined, 1::2] = np.inf
    reach = np.empty((len(leaves), 12))
    _newton_tangents(kernels.interval, pk, domain, np.flatnonzero(leaf), NEWTON_MARGIN, reach)
    _columns(leaves, "reach_u", "reach_v")[:] = reach
    seconds = time.perf_counter() - start
    box = recs[:, enc.BOX:enc.BOX + 6].reshape(n, 3, 2)
    volumes = {"volume_parallelepiped": enc.parallelepiped_volume(dirs, bounds),
               "volume_unreduced": volume_unreduced,
               "volume_box": enc.parallelepiped_volume(np.broadcast_to(np.eye(3), (n, 3, 3)),
                                                       box)}
    limits = {name: int(np.count_nonzero(flags & bit)) for name, bit in LIMITS.items()}
    return Tree(domain, nodes, parent, level, flags, leaves, options, p, scale, seconds, limits,
                volumes)
