"""Ray–surface intersection: nearest-first traversal of the tree, Newton in the leaves (Sect. 4).

A ray ``o + t d`` descends the tree from the root, following only the nodes whose enclosure
(three slabs, :mod:`core.enclosure`) it enters, the nearer child first, and skipping nodes
that begin beyond the best hit so far. In a leaf it intersects the leaf's parallelogram
``s0 + a s_u + b s_v`` (the tangent-plane approximation at the centre) for the start
``(u0 + a, v0 + b, t)``, then iterates Newton–Raphson on

    F(u, v, t) = s(u, v) - o - t d,    J = [s_u, s_v, -d],

drawing (u, v) back into the leaf's domain after every step (``clamp_to_part``; the paper's
"drawing back all values to the parameter domain"). A hit counts only when the residual is
below :attr:`core.config.TraceOptions.newton_tolerance` relative to the surface's size, with t
in the ray's range.

Grazing rays are the trap (docs/method.rst): where the iteration fails in a leaf the ray's enclosure
test could not exclude, the leaf is split for this ray — its quarters enclosed afresh with the
interval kernel, down to ``retry_depth`` levels — and Newton restarts in every sub-part the ray
enters, before the ray moves on. The retries are counted.

Everything per ray is numba code without allocation: the traversal stack and the retry stack
are fixed-size arrays allocated once per chunk of rays (:data:`CHUNK`), and the rays of an
image run in parallel over chunks. The per-ray functions take a handful of small named tuples:
the surface's kernels (:class:`SurfaceKernels`), the tree's records
(:class:`core.tree.TreeRecords`), the ray (:class:`Ray`), the trace's settings
(:class:`Settings`) and the chunk's scratch arrays (:class:`Scratch`).
"""

from __future__ import annotations

import math
import threading
from typing import NamedTuple

import numba
import numpy as np
from numba import prange, types

from . import enclosure as enc
from . import ray_log as log_
from . import reference as ref
from .codegen import (
    INTERVAL_FLAG,
    INTERVAL_FN,
    INTERVAL_X,
    INTERVAL_Y,
    INTERVAL_Z,
    LO_D_U,
    LO_D_V,
    POINT_FN,
    njit_first_class,
)
from .config import NEWTON_MARGIN, ReferenceOptions
from .ray_bounds import TINY, leaf_entry, ray_entry, regular, regular_bounds
from .tree import LEAF, NODE, TreeRecords, newton_region
from .vectors import midpoint, quarter, widened

# the certified search of one ray (for _settle), its output row and heap row widths
_certified_ray = ref._trace_ray
_REF_FIELDS = ref._OUT
_REF_HEAP = ref._H

#: Rays per parallel work item (its stacks are allocated once).
CHUNK = 64
#: Traversal stack size: a near-first depth-first walk needs at most one entry per level
#: plus one (``TreeOptions.max_depth`` <= 60); a push onto a full stack leaves the node
#: unsettled (:func:`_push`).
STACK = 128
#: Retry stack size (sub-parts waiting), enough for ``retry_depth <= 8`` with 4-way splits.
RETRY_STACK = 64

#: Newton steps in a retried sub-part, as a multiple of ``max_iterations``: near a tangency
#: the root is double and the iteration converges only linearly.
RETRY_ITERATIONS = 3
#: Retry depth for sub-parts where a derivative is unbounded or a formula undefined (no
#: uniqueness proof can succeed there: splitting deeper only multiplies the work).
SINGULAR_RETRY_DEPTH = 2
#: Most sub-parts one retry encloses (a bound on the work of any single leaf visit).
RETRY_BUDGET = 64
#: How far (in leaf widths) Newton's iterate may leave its leaf before it is drawn back
#: (:data:`core.config.NEWTON_MARGIN`, which the tree's ``reach`` is computed for).
MARGIN = NEWTON_MARGIN

#: Rays of a tile whose shared origin lets one walk of the upper tree serve them all
#: (:func:`_tile_leaves`); the most leaves such a walk may collect before the tile's rays
#: traverse the tree one by one instead.
TILE_LEAVES = 256
#: Nodes a tile's walk may test per ray of the tile before its rays traverse one by one
#: (a ray alone tests about 2 per level).
TILE_BUDGET = 12
_UNIT = 2.0 ** -53

#: Result fields per ray (columns of the ``hits`` array).
T, U, V, NX, NY, NZ = 0, 1, 2, 3, 4, 5
HIT_FIELDS = 6
#: Scratch fields of a ray's ``best`` after its hit fields: the hull ``u_lo, u_hi, v_lo,
#: v_hi`` of the parts it left unsettled (:func:`_unsettle`), for :func:`_settle`.
LOOSE = HIT_FIELDS
BEST_FIELDS = HIT_FIELDS + 4
#: Counters per ray (columns of the ``counts`` array).
#: ``UNSETTLED`` counts the parts the ray left unsettled: retried sub-parts given up at
#: ``retry_depth``, :data:`SINGULAR_RETRY_DEPTH` or :data:`RETRY_BUDGET` (or, with
#: ``retry_depth = 0``, leaves whose nearest root is not proven), where a nearer root than
#: the ray's result is not ruled out.
ITERATIONS, NODES, RETRIES, FAILURES, UNSETTLED = 0, 1, 2, 3, 4
COUNT_FIELDS = 5

_JIT = {"cache": True, "error_model": "numpy"}
#: The per-ray functions allocate nothing: compiled without numba's reference counting
#: (``_nrt``), whose atomic increments and decrements on every array argument cost more
#: than a leaf's Newton iteration.
_HOT = {**_JIT, "_nrt": False}
#: The zero interval vector (S_u = S_v = 0 turns a mean value test into a box test).
_ZERO = np.zeros(6)
#: The axes, the frame of a box test.
_AXES = np.eye(3)


class SurfaceKernels(NamedTuple):
    """The surface as the tracer calls it: the point and interval kernels
    (:class:`core.codegen.Kernels`) and the parameter values ``p`` they take."""

    point: object
    interval: object
    p: np.ndarray


class Ray(NamedTuple):
    """One ray ``o + t d`` for t in ``[tmin, tmax)``."""

    o0: float
    o1: float
    o2: float
    d0: float
    d1: float
    d2: float
    tmin: float
    tmax: float


class Settings(NamedTuple):
    """:class:`core.config.TraceOptions` as the kernels read them, for one trace."""

    any_hit: bool               # the first hit in range, not the nearest (shadow rays)
    max_iter: int               # Newton steps in a leaf
    tol: np.ndarray             # (Newton tolerance, the surface's size): see _newton
    retry_depth: int
    pad: float                  # relative padding of the slabs (TraceOptions.slab_pad)
    tiles: bool                 # rays with one origin walk the tree once per tile


class Rays(NamedTuple):
    """The rays of one trace: ``origins``, ``directions`` (n, 3) and their ranges ``tmin``,
    ``tmax`` (n,)."""

    origins: np.ndarray
    directions: np.ndarray
    tmin: np.ndarray
    tmax: np.ndarray


class Results(NamedTuple):
    """Per ray: ``hits`` (n, :data:`HIT_FIELDS`), ``counts`` (n, :data:`COUNT_FIELDS`) and
    ``loose`` (n, 4), the hull of its unsettled parts (:func:`_settle`), written only for
    the rays that left some (``counts[:, UNSETTLED] > 0``): the others' rows are never
    read, and their pages never touched."""

    hits: np.ndarray
    counts: np.ndarray
    loose: np.ndarray


class Scratch(NamedTuple):
    """One chunk's work space (:func:`_scratch`): the traversal stack (node, t range), the
    retry stack, a part record, the current ray's trial and best hit and its counters, a
    tile's leaves with their entry bounds, shifted slabs and direction box, and the event
    log (:mod:`core.ray_log`; None, the image's rays: no event code compiled)."""

    stack: np.ndarray           # (STACK,) int64
    tstack: np.ndarray          # (STACK, 2)
    sub: np.ndarray             # (RETRY_STACK, 6)
    rec: np.ndarray             # (core.enclosure.RECORD,)
    trial: np.ndarray           # (HIT_FIELDS,)
    best: np.ndarray            # (BEST_FIELDS,)
    counts: np.ndarray          # (COUNT_FIELDS,) int64
    leaves: np.ndarray          # (TILE_LEAVES,) int64
    entry: np.ndarray           # (TILE_LEAVES,)
    shifted: np.ndarray         # (TILE_LEAVES, 15)
    d_lo: np.ndarray            # (3,)
    d_hi: np.ndarray            # (3,)
    log: object                 # None, or a core.ray_log.Log


@numba.njit(**_JIT)
def _scratch(stack_size):
    """A chunk's :class:`Scratch`, its traversal stack ``stack_size`` deep, without a log."""
    return _scratch_logging(stack_size, None)


@numba.njit(**_JIT)
def _scratch_logging(stack_size, log):
    """A :class:`Scratch` logging to ``log`` (a :class:`core.ray_log.Log`, or None)."""
    return Scratch(np.empty(stack_size, np.int64), np.empty((stack_size, 2)),
                   np.empty((RETRY_STACK, 6)), np.empty(enc.RECORD), np.empty(HIT_FIELDS),
                   np.empty(BEST_FIELDS), np.zeros(COUNT_FIELDS, np.int64),
                   np.empty(TILE_LEAVES, np.int64), np.empty(TILE_LEAVES),
                   np.empty((TILE_LEAVES, 15)), np.empty(3), np.empty(3), log)


@numba.njit(inline="always", **_HOT)
def _clip(lo, hi, md, t0, t1):
    """The ray's range (t0, t1) cut by one slab: m·(o + t d) − m·o = t·md within [lo, hi]
    (the padded slab's ends less m·o); t0 > t1 when it misses."""
    if md == 0.0:
        if lo > 0.0 or hi < 0.0:
            return math.inf, -math.inf
        return t0, t1
    a = lo / md
    b = hi / md
    if a > b:
        a, b = b, a
    if a > t0:
        t0 = a
    if b < t1:
        t1 = b
    return t0, t1


@numba.njit(inline="always", **_HOT)
def _enter(nodes, i, ray, pad):
    """``(t0, t1)``: the ray's parameter range inside node i's slabs (t0 > t1: missed)."""
    node = nodes[i]
    m = node.directions
    slab = node.slabs
    t0 = -math.inf
    t1 = math.inf
    for k in range(3):
        m0, m1, m2 = m[k, 0], m[k, 1], m[k, 2]
        lo = slab[k, 0]
        hi = slab[k, 1]
        if not lo <= hi:                 # an empty part
            return math.inf, -math.inf
        mo = m0 * ray.o0 + m1 * ray.o1 + m2 * ray.o2
        md = m0 * ray.d0 + m1 * ray.d1 + m2 * ray.d2
        e = pad * (abs(mo) + abs(lo) + abs(hi)) + TINY
        lo -= e
        hi += e
        t0, t1 = _clip(lo - mo, hi - mo, md, t0, t1)
        if t0 > t1:
            return t0, t1
    return t0, t1


@numba.njit(inline="always", **_HOT)
def _clamp(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


@numba.njit(**_HOT)
def _start(s0, s_u, s_v, u0, v0, ray):
    """Intersect the ray with the parallelogram s0 + a·s_u + b·s_v taken at (u0, v0):
    ``(u0 + a, v0 + b, t)``.

    Cramer's rule on [s_u, s_v, -d] (a, b, t) = o - s0; a ray parallel to the plane starts
    at (u0, v0), at the t nearest to s0.
    """
    d0, d1, d2 = ray.d0, ray.d1, ray.d2
    r0, r1, r2 = ray.o0 - s0[0], ray.o1 - s0[1], ray.o2 - s0[2]
    a0, a1, a2 = s_u[0], s_u[1], s_u[2]
    b0, b1, b2 = s_v[0], s_v[1], s_v[2]
    # det [a, b, -d] = -a·(b × d); with c = b × d and e = a × r:
    # a' = -r·c / det, b' = -d·e / det, t = -b·e / det
    c0, c1, c2 = b1 * d2 - b2 * d1, b2 * d0 - b0 * d2, b0 * d1 - b1 * d0
    det = -(a0 * c0 + a1 * c1 + a2 * c2)
    scale = (abs(a0) + abs(a1) + abs(a2)) * (abs(b0) + abs(b1) + abs(b2))
    if not abs(det) > START_PARALLEL * scale:
        return u0, v0, -(r0 * d0 + r1 * d1 + r2 * d2)
    e0, e1, e2 = a1 * r2 - a2 * r1, a2 * r0 - a0 * r2, a0 * r1 - a1 * r0
    da = -(r0 * c0 + r1 * c1 + r2 * c2) / det
    db = -(e0 * d0 + e1 * d1 + e2 * d2) / det
    dt = -(e0 * b0 + e1 * b1 + e2 * b2) / det
    if not (math.isfinite(da) and math.isfinite(db) and math.isfinite(dt)):
        return u0, v0, -(r0 * d0 + r1 * d1 + r2 * d2)
    return u0 + da, v0 + db, dt


#: Halvings of a Newton step that left the set where the formulas are defined.
BACKTRACKS = 30
#: A parallelogram whose plane the ray meets at |det [s_u, s_v, -d]| below this share of
#: |s_u|₁|s_v|₁ (d a unit-scale direction) is taken as parallel: Newton starts at its centre.
START_PARALLEL = 1e-14
#: A Newton matrix [s_u, s_v, -d] with |det| below this share of |s_u||s_v||d| is singular to
#: working precision (a pole, a ray in the tangent plane): the step is a damped least-squares
#: one with λ = DAMPING·trace(JᵀJ) instead.
STEP_SINGULAR = 1e-12
DAMPING = 1e-12
#: The rounding floor of the residual F = s − o − t d, in units of eps times the magnitudes
#: of its terms: a residual this small is all the doubles can resolve.
RESIDUAL_FLOOR = 8 * 2.220446049250313e-16


@numba.njit(inline="always", **_HOT)
def _finite9(q):
    """Whether s and both tangents are finite (the formulas defined, no overflow)."""
    ok = True
    for j in range(9):
        ok = ok and math.isfinite(q[j])
    return ok


@numba.njit(**_HOT)
def _newton(point, p, ray, u, v, t, u_lo, u_hi, v_lo, v_hi, max_iter, tol, out, patient,
            log):
    """Newton on F = s(u,v) - o - t d for the ray o + t d, clamped to the part
    [u_lo, u_hi]×[v_lo, v_hi], from (u, v, t). Returns (converged, steps);
    ``out`` gets (t, u, v, n) of the last evaluated point (n = s_u × s_v); each iterate
    and the end go to ``log`` (:mod:`core.ray_log`).

    Converged: ``max |F| <= tol[0] tol[1] + 8 eps (|s| + |o| + |t d|)`` with tol = (relative
    tolerance, size): relative to the surface's size, plus the rounding floor of F itself
    (a surface far from the origin cannot be resolved better), with F and s finite. The
    converged point is refined by the step its own evaluation gives (no further evaluation;
    near a tangency the residual divided by the grazing angle is the depth error, and this
    step squares it). Where the Jacobian is singular (s_u = 0 at a pole) the step is a
    damped least-squares one. It gives up early when the residual grows twice in a row, or,
    unless ``patient`` (the retries, near tangencies), when the iterate is drawn back to the
    border twice in a row.
    """
    o0, o1, o2, d0, d1, d2 = ray.o0, ray.o1, ray.o2, ray.d0, ray.d1, ray.d2
    u = _clamp(u, u_lo, u_hi)
    v = _clamp(v, v_lo, v_hi)
    steps = 0
    converged = False
    prev = math.inf
    worse = 0
    pinned = 0
    # the last point where s and its derivatives were finite (first: the part's centre)
    pu, pv, pt = midpoint(u_lo, u_hi), midpoint(v_lo, v_hi), t
    for it in range(max_iter + 1):
        q = point(u, v, p)
        # a step (or the start) outside the set where the formulas are defined: halve it
        # back toward the last defined point (a root near the edge of sqrt, asin, log)
        back = 0
        while not _finite9(q) and back < BACKTRACKS:
            u, v, t = 0.5 * pu + 0.5 * u, 0.5 * pv + 0.5 * v, 0.5 * pt + 0.5 * t
            q = point(u, v, p)
            back += 1
        pu, pv, pt = u, v, t
        f0 = q[0] - o0 - t * d0
        f1 = q[3] - o1 - t * d1
        f2 = q[6] - o2 - t * d2
        a0, a1, a2 = q[1], q[4], q[7]           # s_u
        b0, b1, b2 = q[2], q[5], q[8]           # s_v
        size = max(abs(q[0]), abs(q[3]), abs(q[6]))
        res = max(abs(f0), abs(f1), abs(f2))
        if not (math.isfinite(f0) and math.isfinite(f1) and math.isfinite(f2)):
            res = math.inf          # max() drops a NaN: an undefined point is no root
        log_.event(log, log_.ITERATE, -1, u, v, t, res)
        floor = RESIDUAL_FLOOR * (size + max(abs(o0), abs(o1), abs(o2))
                                            + abs(t) * max(abs(d0), abs(d1), abs(d2)))
        done = res <= tol[0] * tol[1] + floor and math.isfinite(res)
        if not done and (it == max_iter or not math.isfinite(res)):
            break
        if not done:
            # fail fast: the residual grew twice in a row, or the iterate was drawn back to
            # the part's border twice in a row (the root, if any, lies outside: another leaf
            # has it)
            worse = worse + 1 if res >= prev else 0
            prev = res
            if worse >= 2 or (pinned >= 2 and not patient):
                break
        ok, du, dv, dt = _step(a0, a1, a2, b0, b1, b2, d0, d1, d2, -f0, -f1, -f2)
        if done:
            if ok:                               # the free refinement
                un = _clamp(u + du, u_lo, u_hi)
                vn = _clamp(v + dv, v_lo, v_hi)
                if un == u + du and vn == v + dv:
                    u, v, t = un, vn, t + dt
            converged = True
            break
        if not ok:
            break
        un = u + du
        vn = v + dv
        u = _clamp(un, u_lo, u_hi)
        v = _clamp(vn, v_lo, v_hi)
        pinned = pinned + 1 if (u != un or v != vn) else 0
        t += dt
        steps += 1
    out[T], out[U], out[V] = t, u, v
    _put_normal(q, out, NX)
    log_.event5(log, log_.NEWTON_END, -1, 1.0 if converged else 0.0, steps, u, v, t)
    return converged, steps


@numba.njit(inline="always", **_HOT)
def _put_normal(q, out, at):
    """``out[at:at + 3] = s_u × s_v`` from the point kernel's ``q = point(u, v, p)``
    (x, x_u, x_v, y, y_u, y_v, z, z_u, z_v)."""
    out[at] = q[4] * q[8] - q[7] * q[5]
    out[at + 1] = q[7] * q[2] - q[1] * q[8]
    out[at + 2] = q[1] * q[5] - q[4] * q[2]


@numba.njit(**_HOT)
def _step(a0, a1, a2, b0, b1, b2, d0, d1, d2, r0, r1, r2):
    """``(ok, du, dv, dt)`` solving [s_u, s_v, -d] (du, dv, dt) = r (r = -F).

    Cramer's rule; where the matrix is singular to working precision (a vanishing tangent at
    a pole, a ray in the tangent plane) the damped least-squares step
    (JᵀJ + λI)⁻¹ Jᵀ r with λ = :data:`DAMPING` trace(JᵀJ) instead (:data:`STEP_SINGULAR`).
    """
    c0, c1, c2 = b1 * d2 - b2 * d1, b2 * d0 - b0 * d2, b0 * d1 - b1 * d0
    det = -(a0 * c0 + a1 * c1 + a2 * c2)
    na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    nd = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if abs(det) > STEP_SINGULAR * (na * nb * nd) and math.isfinite(det):
        e0, e1, e2 = a1 * r2 - a2 * r1, a2 * r0 - a0 * r2, a0 * r1 - a1 * r0
        du = -(r0 * c0 + r1 * c1 + r2 * c2) / det
        dv = -(e0 * d0 + e1 * d1 + e2 * d2) / det
        dt = -(e0 * b0 + e1 * b1 + e2 * b2) / det
    else:
        # normal equations of J = [a, b, -d], damped
        g00 = a0 * a0 + a1 * a1 + a2 * a2
        g11 = b0 * b0 + b1 * b1 + b2 * b2
        g22 = nd * nd
        g01 = a0 * b0 + a1 * b1 + a2 * b2
        g02 = -(a0 * d0 + a1 * d1 + a2 * d2)
        g12 = -(b0 * d0 + b1 * d1 + b2 * d2)
        lam = DAMPING * (g00 + g11 + g22) + TINY
        g00 += lam
        g11 += lam
        g22 += lam
        h0 = a0 * r0 + a1 * r1 + a2 * r2
        h1 = b0 * r0 + b1 * r1 + b2 * r2
        h2 = -(d0 * r0 + d1 * r1 + d2 * r2)
        m00 = g11 * g22 - g12 * g12
        m01 = g02 * g12 - g01 * g22
        m02 = g01 * g12 - g02 * g11
        det3 = g00 * m00 + g01 * m01 + g02 * m02
        if not (abs(det3) > 0.0 and math.isfinite(det3)):
            return False, 0.0, 0.0, 0.0
        m11 = g00 * g22 - g02 * g02
        m12 = g01 * g02 - g00 * g12
        m22 = g00 * g11 - g01 * g01
        du = (m00 * h0 + m01 * h1 + m02 * h2) / det3
        dv = (m01 * h0 + m11 * h1 + m12 * h2) / det3
        dt = (m02 * h0 + m12 * h1 + m22 * h2) / det3
    ok = math.isfinite(du) and math.isfinite(dv) and math.isfinite(dt)
    return ok, du, dv, dt


@numba.njit(**_HOT)
def _unique(interval, p, u_lo, u_hi, v_lo, v_hi, d0, d1, d2):
    """Whether the ray (direction d) meets the part [u_lo,u_hi]×[v_lo,v_hi] at most once.

    The ray meets s(u,v) where g = (p1·(s − o), p2·(s − o)) = 0, with p1, p2 exactly
    perpendicular to d. If every matrix of the interval Jacobian [p_k·S_u, p_k·S_v] over the
    part is regular (its determinant's enclosure excludes 0), then by the mean value theorem
    row by row g(a) = g(b) forces a = b on the convex part: one root at most. Interval
    arithmetic throughout; False where a formula is not proven differentiable on the part.
    """
    r = interval(u_lo, u_hi, v_lo, v_hi, p)
    if r[INTERVAL_FLAG] != 0.0:
        return False
    xu, yu, zu = INTERVAL_X + LO_D_U, INTERVAL_Y + LO_D_U, INTERVAL_Z + LO_D_U
    xv, yv, zv = INTERVAL_X + LO_D_V, INTERVAL_Y + LO_D_V, INTERVAL_Z + LO_D_V
    return regular_bounds(r[xu], r[xu + 1], r[yu], r[yu + 1], r[zu], r[zu + 1],
                          r[xv], r[xv + 1], r[yv], r[yv + 1], r[zv], r[zv + 1], d0, d1, d2)


@numba.njit(inline="always", **_HOT)
def _unsettle(scratch, why, a_lo, a_hi, c_lo, c_hi):
    """Count the part [a_lo,a_hi]×[c_lo,c_hi] of a ray as unsettled (a root nearer than the
    ray's result is not ruled out there) and add it to the ray's hull ``best[LOOSE:]``;
    ``why`` is a reason of :mod:`core.ray_log` (logged)."""
    counts, best = scratch.counts, scratch.best
    log_.event5(scratch.log, log_.UNSETTLED, -1, a_lo, a_hi, c_lo, c_hi, why)
    counts[UNSETTLED] += 1
    best[LOOSE] = min(best[LOOSE], a_lo)
    best[LOOSE + 1] = max(best[LOOSE + 1], a_hi)
    best[LOOSE + 2] = min(best[LOOSE + 2], c_lo)
    best[LOOSE + 3] = max(best[LOOSE + 3], c_hi)


@numba.njit(inline="always", **_HOT)
def _push_quarters(scratch, top, a_lo, a_hi, c_lo, c_hi, depth, centre, s_u, s_v, frame, u0,
                   v0, ray, tmax):
    """Push the quarters of [a_lo,a_hi]×[c_lo,c_hi] that the ray may meet before ``tmax``
    (:func:`core.ray_bounds.ray_entry` on the enclosure ``centre``, ``s_u``, ``s_v`` of a
    part around them, centred at (u0, v0)), the nearest last so that it is popped first;
    returns the new top. Rows of ``sub``: a_lo, a_hi, c_lo, c_hi, depth, lower bound of t.
    Nothing is pushed when the stack ``scratch.sub`` is full or the box cannot be halved:
    the box is then left unsettled (``counts[UNSETTLED]``)."""
    sub = scratch.sub
    am = midpoint(a_lo, a_hi)
    cm = midpoint(c_lo, c_hi)
    if top + 4 > sub.shape[0] or not (a_lo < am < a_hi and c_lo < cm < c_hi):
        _unsettle(scratch, log_.NO_SPLIT, a_lo, a_hi, c_lo, c_hi)
        return top
    start = top
    for q in range(4):
        q_lo, q_hi, r_lo, r_hi = quarter(a_lo, a_hi, c_lo, c_hi, am, cm, q)
        t = ray_entry(centre, s_u, s_v, u0, v0, q_lo, q_hi, r_lo, r_hi, ray.o0, ray.o1,
                      ray.o2, ray.d0, ray.d1, ray.d2, ray.tmin, tmax, frame)
        if t == math.inf:
            log_.event(scratch.log, log_.SUB_MISSED, -1, q_lo, q_hi, r_lo, r_hi)
            continue
        # insertion: keep rows start..top ordered by decreasing t
        j = top
        while j > start and sub[j - 1, 5] < t:
            for f in range(6):
                sub[j, f] = sub[j - 1, f]
            j -= 1
        sub[j, 0], sub[j, 1], sub[j, 2], sub[j, 3] = q_lo, q_hi, r_lo, r_hi
        sub[j, 4], sub[j, 5] = depth, t
        top += 1
    return top


@numba.njit(**_HOT)
def _retry(kernels, ray, best_t, u_lo, u_hi, v_lo, v_hi, centre, s_u, s_v, frame, root,
           settings, scratch):
    """Split a leaf [u_lo,u_hi]×[v_lo,v_hi] for one ray and restart Newton in every sub-part
    the ray may meet before ``best_t``, nearest first; a sub-part whose hit is not provably
    its only root (:func:`core.ray_bounds.regular`, :func:`_unique`) is split further, so
    that the nearest root is found. Sub-parts are first tested against the leaf's stored
    enclosure (``centre``, ``s_u``, ``s_v``; ``frame`` its slab normals; ``root`` the
    surface's domain) with :func:`core.ray_bounds.ray_entry`, no kernel call, then enclosed
    afresh (two interval-kernel calls).

    Returns the new best t (``scratch.best`` holds its hit fields) — unchanged when no
    sub-part yields a converged hit nearer than ``best_t``.
    """
    point, interval, p = kernels.point, kernels.interval, kernels.p
    o0, o1, o2, d0, d1, d2, tmin = ray.o0, ray.o1, ray.o2, ray.d0, ray.d1, ray.d2, ray.tmin
    sub, rec, trial, best, counts, log = (scratch.sub, scratch.rec, scratch.trial,
                                          scratch.best, scratch.counts, scratch.log)
    u0 = midpoint(u_lo, u_hi)
    v0 = midpoint(v_lo, v_hi)
    spent = counts[RETRIES]
    top = _push_quarters(scratch, 0, u_lo, u_hi, v_lo, v_hi, 1.0, centre, s_u, s_v, frame,
                         u0, v0, ray, best_t)
    while top > 0:
        top -= 1
        a_lo, a_hi, c_lo, c_hi, depth = (sub[top, 0], sub[top, 1], sub[top, 2], sub[top, 3],
                                         sub[top, 4])
        if sub[top, 5] >= best_t:
            log_.event5(log, log_.SUB_SKIPPED, -1, a_lo, a_hi, c_lo, c_hi, sub[top, 5])
            continue
        counts[RETRIES] += 1
        enc.part_record_plain(point, interval, a_lo, a_hi, c_lo, c_hi, p, rec)
        log_.event_part(log, log_.SUB, a_lo, a_hi, c_lo, c_hi, rec[enc.BOX:enc.BOX + 6])
        flags = int(rec[enc.FLAGS])
        if flags & enc.FLAG_EMPTY:
            log_.event(log, log_.VERDICT, -1, log_.EMPTY, depth, 0.0, 0.0)
            continue
        counts[NODES] += 1
        # the sub-part's enclosure (Sect. 2): S0, S_u, S_v, its interval box, and its
        # parallelogram s0 + a s_u + b s_v at its centre
        s0_i = rec[enc.S0:enc.S0 + 6]
        su_i = rec[enc.SU:enc.SU + 6]
        sv_i = rec[enc.SV:enc.SV + 6]
        box = rec[enc.BOX:enc.BOX + 6]
        s0 = rec[enc.P0:enc.P0 + 3]
        # the ray against the sub-part's own enclosure in the ray's frame: its mean value form,
        # then its interval box (tighter on large parts)
        a_c = midpoint(a_lo, a_hi)
        c_c = midpoint(c_lo, c_hi)
        if not (flags & enc.FLAG_UNDEFINED) and \
                ray_entry(s0_i, su_i, sv_i, a_c, c_c, a_lo, a_hi, c_lo, c_hi, o0, o1, o2, d0,
                          d1, d2, tmin, best_t, frame) == math.inf:
            log_.event(log, log_.VERDICT, -1, log_.MISSED_FORM, depth, 0.0, 0.0)
            continue
        if ray_entry(box, _ZERO, _ZERO, a_c, c_c, a_lo, a_hi, c_lo, c_hi, o0, o1, o2, d0, d1,
                     d2, tmin, best_t, _AXES) == math.inf:
            log_.event(log, log_.VERDICT, -1, log_.MISSED_BOX, depth, 0.0, 0.0)
            continue
        u, v, t = _start(s0, rec[enc.TU:enc.TU + 3], rec[enc.TV:enc.TV + 3], a_c, c_c, ray)
        # as in a leaf, Newton may leave the sub-part by MARGIN (within the surface's domain)
        e_lo, e_hi, f_lo, f_hi = widened(a_lo, a_hi, c_lo, c_hi, MARGIN, root[0], root[1],
                                         root[2], root[3])
        if not (e_lo <= u <= e_hi and f_lo <= v <= f_hi):
            # the parallelogram is met outside (a grazing ray): start at the centre, at the
            # ray's point nearest to it
            u, v = a_c, c_c
            t = ((s0[0] - o0) * d0 + (s0[1] - o1) * d1
                 + (s0[2] - o2) * d2) / (d0 * d0 + d1 * d1 + d2 * d2)
        log_.event(log, log_.NEWTON, -1, u, v, t, 0.0)
        ok, steps = _newton(point, p, ray, u, v, t, e_lo, e_hi, f_lo, f_hi,
                            RETRY_ITERATIONS * settings.max_iter, settings.tol, trial, True,
                            log)
        counts[ITERATIONS] += steps
        alone = False
        how = 0
        if ok:
            # the sub-part's only root? (from its record when the root is in it)
            if a_lo <= trial[U] <= a_hi and c_lo <= trial[V] <= c_hi:
                alone = not (flags & enc.FLAG_UNDEFINED) and regular(su_i, sv_i, d0, d1, d2)
                how = log_.ALONE_REGULAR
            else:
                alone = _unique(interval, p, e_lo, e_hi, f_lo, f_hi, d0, d1, d2)
                how = log_.ALONE_UNIQUE
            if tmin <= trial[T] < best_t:
                best_t = trial[T]
                for f in range(HIT_FIELDS):
                    best[f] = trial[f]
                log_.event(log, log_.BEST, -1, trial[T], trial[U], trial[V], 0.0)
                if settings.any_hit:
                    return best_t
        else:
            counts[FAILURES] += 1
        if alone:
            log_.event(log, log_.VERDICT, -1, how, depth, 0.0, 0.0)
            continue                      # nothing else here (a nearer root lies elsewhere)
        # split further, testing the quarters against this sub-part's own enclosure (its
        # mean value form, or its box where a formula is undefined in it); where a derivative
        # is unbounded no proof of uniqueness can succeed, so such sub-parts stop at
        # SINGULAR_RETRY_DEPTH, and every retry at RETRY_BUDGET sub-parts
        singular = flags & (enc.FLAG_UNDEFINED | enc.FLAG_UNBOUNDED)
        if not (depth < settings.retry_depth and counts[RETRIES] - spent < RETRY_BUDGET and
                (depth < SINGULAR_RETRY_DEPTH or not singular)):
            log_.event(log, log_.VERDICT, -1, log_.GIVEN_UP, depth, 0.0, 0.0)
            _unsettle(scratch, log_.LIMIT, a_lo, a_hi, c_lo, c_hi)   # given up: a nearer root
        elif flags & enc.FLAG_UNDEFINED:
            log_.event(log, log_.VERDICT, -1, log_.SPLIT, depth, 0.0, 0.0)
            top = _push_quarters(scratch, top, a_lo, a_hi, c_lo, c_hi, depth + 1.0, box, _ZERO,
                                 _ZERO, _AXES, a_c, c_c, ray, best_t)
        else:
            log_.event(log, log_.VERDICT, -1, log_.SPLIT, depth, 0.0, 0.0)
            top = _push_quarters(scratch, top, a_lo, a_hi, c_lo, c_hi, depth + 1.0, s0_i, su_i,
                                 sv_i, frame, a_c, c_c, ray, best_t)
    return best_t


@numba.njit(**_HOT)
def _leaf(kernels, tree, i, t_in, t_out, ray, best_t, settings, scratch):
    """Leaf node ``i`` for one ray whose nearest hit so far is at ``best_t``: Newton from the
    leaf's parallelogram, then the proof that no nearer root is left in the leaf, or a
    retry that searches it. ``(t_in, t_out)`` is the ray's range in the leaf's slabs
    (:func:`_enter`). Returns the new best t (``scratch.best`` holds its hit fields) —
    ``best_t`` itself when the leaf holds no nearer hit."""
    o0, o1, o2, d0, d1, d2, tmin = ray.o0, ray.o1, ray.o2, ray.d0, ray.d1, ray.d2, ray.tmin
    trial, best, counts, log = scratch.trial, scratch.best, scratch.counts, scratch.log
    node = tree.nodes[i]
    leaf = tree.leaves[node.leaf]
    domain = tree.domain
    u_lo, u_hi, v_lo, v_hi = domain[i, 0], domain[i, 1], domain[i, 2], domain[i, 3]
    # Newton may leave the leaf by MARGIN of its widths (within the surface's domain):
    # any converged root is a true hit, and every nearer root lies in a leaf that the
    # traversal still visits, so the nearest hit is found all the same.
    e_lo, e_hi, f_lo, f_hi = newton_region(domain, i, MARGIN)
    # the leaf in the ray's own frame within its own slabs' range, from what it stores (no
    # kernel call): a leaf that holds no point of the ray before the best hit needs no Newton.
    # Where the leaf's slabs are its parallelepiped's this almost never excludes more than
    # the slab test did (0.01 leaves per hit ray on the torus, for 1.3 entered) and is
    # skipped; where the node kept its axis box (directions = I) the leaf's parallelogram in
    # the ray's frame is the tighter test.
    u0 = midpoint(u_lo, u_hi)
    v0 = midpoint(v_lo, v_hi)
    lo_t = max(tmin, t_in)
    hi_t = t_out + 4.0 * _UNIT * abs(t_out) + TINY
    m = node.directions
    boxed = m[0, 0] == 1.0 and m[1, 1] == 1.0 and m[2, 2] == 1.0
    if boxed and leaf_entry(leaf.centre, leaf.tangent_u, leaf.tangent_v, u0, v0, u_lo, u_hi,
                            v_lo, v_hi, o0, o1, o2, d0, d1, d2, lo_t,
                            min(best_t, hi_t)) == math.inf:
        log_.event(log, log_.PROOF, i, log_.EXCLUDED, 0.0, 0.0, 0.0)
        return best_t
    u, v, t = _start(leaf.s0, leaf.s_u, leaf.s_v, leaf.anchor[0], leaf.anchor[1], ray)
    log_.event(log, log_.NEWTON, i, u, v, t, 0.0)
    ok, steps = _newton(kernels.point, kernels.p, ray, u, v, t, e_lo, e_hi, f_lo, f_hi,
                        settings.max_iter, settings.tol, trial, False, log)
    counts[ITERATIONS] += steps
    inside = False
    nearer = False
    if ok:
        inside = u_lo <= trial[U] <= u_hi and v_lo <= trial[V] <= v_hi
        if tmin <= trial[T] < best_t:
            best_t = trial[T]
            for f in range(HIT_FIELDS):
                best[f] = trial[f]
            log_.event(log, log_.BEST, i, trial[T], trial[U], trial[V], 0.0)
            nearer = True
            if settings.any_hit:
                return best_t
    else:
        counts[FAILURES] += 1
    # 1. the root found lies in the leaf and is its only one (stored S_u, S_v)
    alone = inside and regular(leaf.tangent_u, leaf.tangent_v, d0, d1, d2)
    if alone:
        log_.event(log, log_.PROOF, i, log_.REGULAR, 0.0, 0.0, 0.0)
        return best_t
    if settings.retry_depth == 0:         # no further proofs: an unproven leaf stays open
        log_.event(log, log_.PROOF, i, log_.UNPROVEN, 0.0, 0.0, 0.0)
        _unsettle(scratch, log_.NO_RETRY, u_lo, u_hi, v_lo, v_hi)
        return best_t
    # A nearer root in this leaf would be missed (a grazing ray can meet a leaf twice, or
    # Newton can fail beside a root): rule it out, cheapest proof first, else search the
    # leaf for it. Roots outside the leaf belong to leaves the traversal still visits.
    # 2. the leaf holds no point of the ray before the new best hit
    if nearer and leaf_entry(leaf.centre, leaf.tangent_u, leaf.tangent_v, u0, v0, u_lo, u_hi,
                             v_lo, v_hi, o0, o1, o2, d0, d1, d2, lo_t,
                             min(best_t, hi_t)) == math.inf:
        log_.event(log, log_.PROOF, i, log_.LEAF_ENTRY, 0.0, 0.0, 0.0)
        return best_t
    # 3. the root found lies beside the leaf and is the only one of the widened region (the
    # derivatives over it stored by the tree: no kernel call)
    if ok and not inside and regular(leaf.reach_u, leaf.reach_v, d0, d1, d2):
        log_.event(log, log_.PROOF, i, log_.REACH, 0.0, 0.0, 0.0)
        return best_t
    # 4. split the leaf for this ray
    log_.event(log, log_.PROOF, i, log_.RETRY, 0.0, 0.0, 0.0)
    return _retry(kernels, ray, best_t, u_lo, u_hi, v_lo, v_hi, leaf.centre, leaf.tangent_u,
                  leaf.tangent_v, m, domain[0], settings, scratch)


@numba.njit(inline="always", **_HOT)
def _push(scratch, room, top, i, t0, t1, domain):
    """Push node i with the ray's range (t0, t1) in it onto the traversal stack, which holds
    ``room`` entries; returns the new top. On a full stack nothing is written: the node's
    part is left unsettled (:func:`_unsettle`), to be settled afterwards."""
    if top >= room:
        _unsettle(scratch, log_.STACK_FULL, domain[i, 0], domain[i, 1], domain[i, 2],
                  domain[i, 3])
        return top
    scratch.stack[top] = i
    scratch.tstack[top, 0], scratch.tstack[top, 1] = t0, t1
    return top + 1


@numba.njit(**_HOT)
def trace_one(kernels, tree, ray, settings, scratch):
    """The nearest hit of one ray (``scratch.best``, t = inf for a miss); counters added to
    ``scratch.counts``. With ``settings.any_hit``, the first hit found in [tmin, tmax)
    (shadow rays). Nearest first (Sect. 4): the nearer child is popped first, and a node
    that begins beyond the best hit so far is skipped. Each node tested, entered or
    skipped goes to ``scratch.log`` (:mod:`core.ray_log`; so do the leaves' Newton runs,
    proofs and retries)."""
    nodes, domain = tree.nodes, tree.domain
    stack, tstack, best, counts = scratch.stack, scratch.tstack, scratch.best, scratch.counts
    log = scratch.log
    room = min(stack.shape[0], tstack.shape[0])
    tmin, pad = ray.tmin, settings.pad
    best[T] = math.inf
    best_t = ray.tmax
    t0, t1 = _enter(nodes, 0, ray, pad)
    counts[NODES] += 1
    enters = not (t0 > t1 or t1 < tmin or t0 > best_t)
    log_.event(log, log_.TESTED, 0, t0, t1, 1.0 if enters else 0.0, 0.0)
    if not enters:
        return False
    top = _push(scratch, room, 0, 0, t0, t1, domain)
    found = False
    while top > 0:
        top -= 1
        i = stack[top]
        if tstack[top, 0] > best_t:
            log_.event(log, log_.SKIPPED, i, tstack[top, 0], best_t, 0.0, 0.0)
            continue
        log_.event(log, log_.ENTERED, i, tstack[top, 0], tstack[top, 1], 0.0, 0.0)
        c = nodes[i].child
        if c >= 0:
            # both children's ranges; push the farther first so the nearer is popped next
            a0, a1 = _enter(nodes, c, ray, pad)
            b0, b1 = _enter(nodes, c + 1, ray, pad)
            counts[NODES] += 2
            hit_a = a0 <= a1 and a1 >= tmin and a0 <= best_t
            hit_b = b0 <= b1 and b1 >= tmin and b0 <= best_t
            log_.event(log, log_.TESTED, c, a0, a1, 1.0 if hit_a else 0.0, 0.0)
            log_.event(log, log_.TESTED, c + 1, b0, b1, 1.0 if hit_b else 0.0, 0.0)
            if hit_a and hit_b:
                if a0 <= b0:
                    top = _push(scratch, room, top, c + 1, b0, b1, domain)
                    top = _push(scratch, room, top, c, a0, a1, domain)
                else:
                    top = _push(scratch, room, top, c, a0, a1, domain)
                    top = _push(scratch, room, top, c + 1, b0, b1, domain)
            elif hit_a:
                top = _push(scratch, room, top, c, a0, a1, domain)
            elif hit_b:
                top = _push(scratch, room, top, c + 1, b0, b1, domain)
            continue
        new_t = _leaf(kernels, tree, i, tstack[top, 0], tstack[top, 1], ray, best_t, settings,
                      scratch)
        if new_t < best_t:
            best_t = new_t
            found = True
            if settings.any_hit:
                return True
    return found


@numba.njit(inline="always", **_HOT)
def _cone_enter(nodes, i, o0, o1, o2, d_lo, d_hi, tmin, tmax, pad):
    """``(t0, t1)``: bounds of the t at which any ray ``o + t d`` with d in the box
    ``[d_lo, d_hi]`` (and t in [tmin, tmax], tmin >= 0) can be inside node i's slabs;
    t0 > t1 when none can. For each slab, with M = m·d over the box (an interval) and the
    slab [lo, hi] padded as in :func:`_enter`, the t >= 0 with t·M meeting [lo − m·o,
    hi − m·o] are those with t·M_lo <= hi − m·o and t·M_hi >= lo − m·o; the slabs' ranges
    are intersected (a superset of what any one ray can meet, as each slab may take its own
    d). M and the slab are padded by ``pad`` + 8u relative to their terms (8u covers the
    rounding of m·o, m·d and the sums, whatever ``pad`` is), every quotient by 4u: the
    bounds hold in exact arithmetic.
    With ``tmin >= 0`` only."""
    node = nodes[i]
    m = node.directions
    slab = node.slabs
    t0 = tmin
    t1 = tmax
    for k in range(3):
        lo = slab[k, 0]
        hi = slab[k, 1]
        if not lo <= hi:                 # an empty part
            return math.inf, -math.inf
        m0, m1, m2 = m[k, 0], m[k, 1], m[k, 2]
        x0, y0 = m0 * d_lo[0], m0 * d_hi[0]
        x1, y1 = m1 * d_lo[1], m1 * d_hi[1]
        x2, y2 = m2 * d_lo[2], m2 * d_hi[2]
        w = (pad + 8.0 * _UNIT) * (max(abs(x0), abs(y0)) + max(abs(x1), abs(y1))
                                   + max(abs(x2), abs(y2))) + TINY
        m_lo = min(x0, y0) + min(x1, y1) + min(x2, y2) - w
        m_hi = max(x0, y0) + max(x1, y1) + max(x2, y2) + w
        mo = m0 * o0 + m1 * o1 + m2 * o2
        e = (pad * (abs(mo) + abs(lo) + abs(hi))
             + 8.0 * _UNIT * (abs(m0 * o0) + abs(m1 * o1) + abs(m2 * o2) + abs(lo) + abs(hi))
             + TINY)
        top = hi + e - mo                # t·M_lo <= top
        bot = lo - e - mo                # t·M_hi >= bot
        if m_lo > 0.0:
            q = top / m_lo
            t1 = min(t1, q + 4.0 * _UNIT * abs(q) + TINY)
        elif top < 0.0:
            if m_lo == 0.0:
                return math.inf, -math.inf
            q = top / m_lo
            t0 = max(t0, q - 4.0 * _UNIT * abs(q) - TINY)
        if m_hi < 0.0:
            q = bot / m_hi
            t1 = min(t1, q + 4.0 * _UNIT * abs(q) + TINY)
        elif bot > 0.0:
            if m_hi == 0.0:
                return math.inf, -math.inf
            q = bot / m_hi
            t0 = max(t0, q - 4.0 * _UNIT * abs(q) - TINY)
        if not t0 <= t1:
            return math.inf, -math.inf
    return t0, t1


@numba.njit(**_HOT)
def _tile_leaves(nodes, o0, o1, o2, d_lo, d_hi, tmin, tmax, pad, budget, stack, leaves,
                 entry):
    """The leaves that some ray of a tile (one origin, directions in the box
    ``[d_lo, d_hi]``) can enter, in ``leaves[:n]`` ordered by ``entry`` (a lower bound of
    the t at which any of the tile's rays enters each, :func:`_cone_enter`). Returns
    ``(n, nodes tested)``; n = -1 when more leaves than ``leaves`` holds or more than
    ``budget`` nodes were tested (a tile too wide to gain from one walk)."""
    t0, t1 = _cone_enter(nodes, 0, o0, o1, o2, d_lo, d_hi, tmin, tmax, pad)
    if not t0 <= t1:
        return 0, 1
    if nodes[0].child < 0:               # the root is the only part
        leaves[0] = 0
        entry[0] = t0
        return 1, 1
    stack[0] = 0
    top = 1
    n = 0
    tested = 1
    while top > 0:
        top -= 1
        i = stack[top]
        c = nodes[i].child
        if c >= 0:
            for child in range(c, c + 2):
                a0, a1 = _cone_enter(nodes, child, o0, o1, o2, d_lo, d_hi, tmin, tmax, pad)
                tested += 1
                if tested > budget:
                    return -1, tested
                if a0 <= a1:
                    if nodes[child].child >= 0:
                        if top >= stack.shape[0]:
                            return -1, tested
                        stack[top] = child
                        top += 1
                        continue
                    if n >= leaves.shape[0]:
                        return -1, tested
                    # insertion by entry (the walk is roughly near-first: short moves)
                    j = n
                    while j > 0 and entry[j - 1] > a0:
                        leaves[j] = leaves[j - 1]
                        entry[j] = entry[j - 1]
                        j -= 1
                    leaves[j] = child
                    entry[j] = a0
                    n += 1
    return n, tested


@numba.njit(**_HOT)
def _tile_slabs(nodes, leaves, n, o0, o1, o2, pad, shifted):
    """For the tile's leaves ``leaves[:n]``, what :func:`_enter` computes from the shared
    origin alone, once for the tile: per slab k the direction m and the padded slab's ends
    less m·o, ``shifted[j] = (m, lo − e − m·o, hi + e − m·o) × 3`` (the same operations in
    the same order, so :func:`_enter_shifted` gives :func:`_enter`'s very numbers)."""
    for j in range(n):
        node = nodes[leaves[j]]
        m = node.directions
        slab = node.slabs
        for k in range(3):
            m0, m1, m2 = m[k, 0], m[k, 1], m[k, 2]
            lo = slab[k, 0]
            hi = slab[k, 1]
            mo = m0 * o0 + m1 * o1 + m2 * o2
            e = pad * (abs(mo) + abs(lo) + abs(hi)) + TINY
            lo -= e
            hi += e
            shifted[j, 5 * k] = m0
            shifted[j, 5 * k + 1] = m1
            shifted[j, 5 * k + 2] = m2
            shifted[j, 5 * k + 3] = lo - mo
            shifted[j, 5 * k + 4] = hi - mo


@numba.njit(inline="always", **_HOT)
def _enter_shifted(shifted, j, d0, d1, d2):
    """:func:`_enter` of the tile's leaf j for a ray of the tile (:func:`_tile_slabs`)."""
    t0 = -math.inf
    t1 = math.inf
    for k in range(3):
        md = shifted[j, 5 * k] * d0 + shifted[j, 5 * k + 1] * d1 + shifted[j, 5 * k + 2] * d2
        t0, t1 = _clip(shifted[j, 5 * k + 3], shifted[j, 5 * k + 4], md, t0, t1)
        if t0 > t1:
            return t0, t1
    return t0, t1


@numba.njit(inline="always", **_HOT)
def trace_listed(kernels, tree, ray, settings, scratch, n):
    """:func:`trace_one` for a ray of a tile: instead of the tree, the tile's leaves
    ``scratch.leaves[:n]`` (:func:`_tile_leaves`, ordered by a lower bound
    ``scratch.entry`` of the t at which any ray of the tile enters them), each tested with
    the ray's own slab test (:func:`_enter_shifted`); the walk stops at the first leaf that
    begins beyond the best hit."""
    leaves, entry, shifted = scratch.leaves, scratch.entry, scratch.shifted
    counts = scratch.counts
    scratch.best[T] = math.inf
    best_t = ray.tmax
    found = False
    for j in range(n):
        if entry[j] > best_t:
            break
        t0, t1 = _enter_shifted(shifted, j, ray.d0, ray.d1, ray.d2)
        counts[NODES] += 1
        if not (t0 <= t1 and t1 >= ray.tmin and t0 <= best_t):
            continue
        new_t = _leaf(kernels, tree, leaves[j], t0, t1, ray, best_t, settings, scratch)
        if new_t < best_t:
            best_t = new_t
            found = True
            if settings.any_hit:
                return True
    return found


@numba.njit(**_HOT)
def _tile(origins, directions, tmin, tmax, order, r0, r1, d_lo, d_hi):
    """Whether rays ``order[r0:r1]`` form a tile (one origin, finite directions, tmin >= 0);
    their directions' box goes to ``d_lo``, ``d_hi``. Returns (tile?, smallest tmin, largest
    tmax)."""
    lo_t = math.inf
    hi_t = -math.inf
    first = order[r0]
    for j in range(3):
        d_lo[j] = math.inf
        d_hi[j] = -math.inf
    for q in range(r0, r1):
        r = order[q]
        for j in range(3):
            x = directions[r, j]
            if origins[r, j] != origins[first, j] or not math.isfinite(x):
                return False, 0.0, 0.0
            d_lo[j] = min(d_lo[j], x)
            d_hi[j] = max(d_hi[j], x)
        lo_t = min(lo_t, tmin[r])
        hi_t = max(hi_t, tmax[r])
    return lo_t >= 0.0, lo_t, hi_t


@numba.njit(**_JIT)
def tile_cells(directions, c0, c1, c2, e, f):
    """Rays grouped into tiles of nearby directions: their central projection
    ``(d·e / d·c, d·f / d·c)`` cut into a grid of cells of about :data:`CHUNK` rays, the
    rays of each cell (in their given order, at most CHUNK a tile) one tile. Returns
    ``(order, starts)``: tile k is ``order[starts[k]:starts[k + 1]]``; rays behind the
    centre c or with undefined directions come last, in tiles of their own. A counting
    sort: linear in the rays."""
    n = directions.shape[0]
    x = np.empty(n)
    y = np.empty(n)
    x_lo, x_hi, y_lo, y_hi = math.inf, -math.inf, math.inf, -math.inf
    for r in range(n):
        d0, d1, d2 = directions[r, 0], directions[r, 1], directions[r, 2]
        w = d0 * c0 + d1 * c1 + d2 * c2
        a = (d0 * e[0] + d1 * e[1] + d2 * e[2]) / w
        b = (d0 * f[0] + d1 * f[1] + d2 * f[2]) / w
        if w > 0.0 and math.isfinite(a) and math.isfinite(b):
            x[r], y[r] = a, b
            x_lo, x_hi = min(x_lo, a), max(x_hi, a)
            y_lo, y_hi = min(y_lo, b), max(y_hi, b)
        else:
            x[r] = math.nan
    wx = max(x_hi - x_lo, 1e-300)
    wy = max(y_hi - y_lo, 1e-300)
    cells = max(1.0, n / CHUNK)
    gx = max(1, min(4096, int(math.sqrt(cells * wx / wy) + 0.5))) if x_lo <= x_hi else 1
    gy = max(1, min(4096, int(cells / gx + 0.5)))
    cell = np.empty(n, np.int64)
    count = np.zeros(gx * gy + 2, np.int64)
    for r in range(n):
        if x[r] == x[r]:
            ix = min(gx - 1, int((x[r] - x_lo) / wx * gx))
            iy = min(gy - 1, int((y[r] - y_lo) / wy * gy))
            cell[r] = iy * gx + ix
        else:
            cell[r] = gx * gy
        count[cell[r] + 1] += 1
    for k in range(1, gx * gy + 2):
        count[k] += count[k - 1]
    order = np.empty(n, np.int64)
    fill = count.copy()
    tiles = 0
    for k in range(gx * gy + 1):
        tiles += (count[k + 1] - count[k] + CHUNK - 1) // CHUNK
    for r in range(n):
        order[fill[cell[r]]] = r
        fill[cell[r]] += 1
    starts = np.empty(tiles + 1, np.int64)
    t = 0
    for k in range(gx * gy + 1):
        for q in range(count[k], count[k + 1], CHUNK):
            starts[t] = q
            t += 1
    starts[t] = n
    return order, starts


#: The types of :class:`core.tree.TreeRecords`, :class:`Rays`, :class:`Settings` and
#: :class:`Results` as :func:`trace` passes them.
_RECORDS_T = numba.typeof(TreeRecords(np.empty(0, NODE), np.empty(0, LEAF), np.empty((0, 4))))
_RAYS_T = numba.typeof(Rays(np.empty((0, 3)), np.empty((0, 3)), np.empty(0), np.empty(0)))
_SETTINGS_T = numba.typeof(Settings(False, 0, np.empty(2), 0, 0.0, False))
_RESULTS_T = numba.typeof(Results(np.empty((0, HIT_FIELDS)),
                                  np.empty((0, COUNT_FIELDS), np.int64), np.empty((0, 4))))
_TRACE_SIG = types.void(POINT_FN, INTERVAL_FN, types.float64[::1], _RECORDS_T, _RAYS_T,
                        _SETTINGS_T, types.int64[::1], types.int64[::1], _RESULTS_T,
                        types.uint8[::1])


@numba.njit(**_HOT)
def _trace_tile(kernels, tree, rays, settings, order, r0, r1, results, scratch):
    """Rays ``order[r0:r1]``: one walk of the tree for them all where they form a tile
    (:func:`_tile`, :func:`_tile_leaves`), else each ray's own traversal; to ``results``
    their hits, counts and, for the rays that left parts unsettled, the hull of those parts.
    A tile whose walk found no leaf is all misses (:func:`_tile_misses`)."""
    origins, directions = rays.origins, rays.directions
    best, cnt = scratch.best, scratch.counts
    first = order[r0]
    o0, o1, o2 = origins[first, 0], origins[first, 1], origins[first, 2]
    listed = -1
    walked = 0
    if settings.tiles:
        ok, lo_t, hi_t = _tile(origins, directions, rays.tmin, rays.tmax, order, r0, r1,
                               scratch.d_lo, scratch.d_hi)
        if ok:
            listed, walked = _tile_leaves(tree.nodes, o0, o1, o2, scratch.d_lo, scratch.d_hi,
                                          lo_t, hi_t, settings.pad, TILE_BUDGET * (r1 - r0),
                                          scratch.stack, scratch.leaves, scratch.entry)
            _tile_slabs(tree.nodes, scratch.leaves, listed, o0, o1, o2, settings.pad,
                        scratch.shifted)
    if listed == 0:
        _tile_misses(order, r0, r1, walked, results)
        return
    for q in range(r0, r1):
        r = order[q]
        _begin_ray(scratch)
        ray = Ray(origins[r, 0], origins[r, 1], origins[r, 2], directions[r, 0],
                  directions[r, 1], directions[r, 2], rays.tmin[r], rays.tmax[r])
        if listed >= 0:
            cnt[NODES] = _shared_nodes(walked, r1 - r0, q - r0)
            trace_listed(kernels, tree, ray, settings, scratch, listed)
        else:
            trace_one(kernels, tree, ray, settings, scratch)
        results.hits[r, 0] = best[T]
        for f in range(1, HIT_FIELDS):
            results.hits[r, f] = best[f] if best[T] < math.inf else math.nan
        for f in range(COUNT_FIELDS):
            results.counts[r, f] = cnt[f]
        if cnt[UNSETTLED] > 0:
            for f in range(4):
                results.loose[r, f] = best[LOOSE + f]


@numba.njit(inline="always", **_HOT)
def _begin_ray(scratch):
    """A new ray in ``scratch``: its counters zero, the hull of its unsettled parts empty
    (``(inf, -inf, inf, -inf)``)."""
    cnt, best = scratch.counts, scratch.best
    for f in range(COUNT_FIELDS):
        cnt[f] = 0
    best[LOOSE], best[LOOSE + 1] = math.inf, -math.inf
    best[LOOSE + 2], best[LOOSE + 3] = math.inf, -math.inf


@numba.njit(inline="always", **_HOT)
def _shared_nodes(walked, m, k):
    """The nodes counted to ray k of a tile of m rays whose shared walk tested ``walked``:
    its root test for every ray, the rest shared out."""
    share = walked - 1
    return 1 + share // m + (1 if k < share % m else 0)


@numba.njit(**_HOT)
def _tile_misses(order, r0, r1, walked, results):
    """The results of tile ``order[r0:r1]`` whose shared walk found no leaf: every ray a
    miss, settled, with its share of the walk's nodes (what :func:`trace_listed` gives
    each of them, without a call per ray)."""
    hits, counts = results.hits, results.counts
    for q in range(r0, r1):
        r = order[q]
        hits[r, 0] = math.inf
        for f in range(1, HIT_FIELDS):
            hits[r, f] = math.nan
        for f in range(COUNT_FIELDS):
            counts[r, f] = 0
        counts[r, NODES] = _shared_nodes(walked, r1 - r0, q - r0)


#: Tiles per parallel work item (its scratch arrays are allocated once).
GROUP = 8


@njit_first_class(_TRACE_SIG, parallel=True, nogil=True, **_JIT)
def _trace(point, interval, p, tree, rays, settings, order, starts, results, abort):
    """All tiles ``order[starts[c]:starts[c + 1]]``, in parallel groups of :data:`GROUP`.
    Runs without the GIL; a nonzero ``abort[0]`` (set by :func:`_interruptible`) stops it
    at the next tile, leaving the rays not yet traced undefined."""
    kernels = SurfaceKernels(point, interval, p)
    n_tiles = starts.shape[0] - 1
    for g in prange((n_tiles + GROUP - 1) // GROUP):
        scratch = _scratch(STACK)
        for c in range(g * GROUP, min(n_tiles, (g + 1) * GROUP)):
            if abort[0] != 0:
                break
            _trace_tile(kernels, tree, rays, settings, order, starts[c], starts[c + 1],
                        results, scratch)


def tiles_of(origins, directions, tiles: bool = True):
    """``(order, starts)`` for :func:`_trace`: tiles of nearby directions
    (:func:`tile_cells`) where the rays share one origin and ``tiles`` is on, else runs of
    :data:`CHUNK` rays in their given order.

    Examples
    --------
    The rays of a 16 × 16 image, row by row, become four blocks of 8 × 8 pixels:

    >>> d = np.array([[x - 7.5, y - 7.5, 100.0] for y in range(16) for x in range(16)])
    >>> order, starts = tiles_of(np.zeros((256, 3)), d)
    >>> first = d[order[starts[0]:starts[1]]]
    >>> len(starts) - 1, len(first), np.ptp(first[:, 0]), np.ptp(first[:, 1])
    (4, 64, np.float64(7.0), np.float64(7.0))
    """
    n = len(directions)
    if tiles and n > CHUNK and np.all(origins[::max(1, n // 64)] == origins[0]):
        sample = directions[:: max(1, n // 1024)]
        with np.errstate(all="ignore"):
            c = np.sum(sample / np.linalg.norm(sample, axis=1)[:, None], axis=0)
            size = float(np.linalg.norm(c))
        if math.isfinite(size) and size > 0:
            c = c / size
            # the grid's first axis along the step from the first ray to the second (an
            # image's rows: its cells are then blocks of pixels), else any
            e = directions[1] - directions[0]
            e = e - (e @ c) * c
            if not (np.all(np.isfinite(e)) and np.linalg.norm(e) > 0):
                e = np.cross(c, np.eye(3)[np.argmin(np.abs(c))])
            e = e / np.linalg.norm(e)
            f = np.cross(c, e)
            return tile_cells(directions, float(c[0]), float(c[1]), float(c[2]), e, f)
    return np.arange(n, dtype=np.int64), np.append(np.arange(0, n, CHUNK), n).astype(np.int64)


def _ray_array(a, shape):
    """``a`` broadcast to ``shape`` as the kernel takes it (C-contiguous, writable, float64):
    ``a`` itself where it already is that, else a copy (the kernel only reads it)."""
    if a.shape == shape and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(np.broadcast_to(a, shape), order="C")


def trace(tree, kernels, origins, directions, tmin=0.0, tmax=math.inf, options=None,
          any_hit: bool = False):
    """Intersect rays with one surface's tree.

    Parameters
    ----------
    tree : core.tree.Tree
    kernels : core.codegen.Kernels of the same surface
    origins, directions : (n, 3) arrays (directions need not be unit; t is in their units)
    tmin, tmax : scalars or (n,) arrays, the ray's range
    options : core.config.TraceOptions
    any_hit : stop at the first hit in range (shadow rays)

    Returns
    -------
    hits : (n, 6) float64 — t (inf for a miss), u, v and the unnormalised normal s_u × s_v
        (NaN for a miss)
    counts : (n, 5) int64 — Newton iterations, nodes visited, retried sub-parts, failed
        Newton runs, unsettled parts (:data:`UNSETTLED`: 0 where the hit, or the miss, is
        proven nearest)

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> from paratrace.core.tree import build_tree
    >>> s = load_surface("sphere")
    >>> hits, counts = trace(build_tree(s), s.kernels(), [[0, -5, 0]], [[0, 1, 0]])
    >>> round(float(hits[0, 0]), 12)
    4.0
    """
    from .config import TraceOptions

    options = options or TraceOptions()
    o = np.atleast_2d(np.asarray(origins, dtype=np.float64))
    d = np.atleast_2d(np.asarray(directions, dtype=np.float64))
    shape = np.broadcast_shapes(o.shape, d.shape)
    o, d = _ray_array(o, shape), _ray_array(d, shape)
    n = len(d)
    lo = np.empty(n)
    lo[:] = tmin
    hi = np.empty(n)
    hi[:] = tmax
    hits = np.empty((n, HIT_FIELDS))
    counts = np.empty((n, COUNT_FIELDS), np.int64)
    p = _params(tree)
    # tiles of nearby directions where the rays share an origin (each tile checks that
    # its own rays do; a sample decides whether to group them)
    order, starts = tiles_of(o, d, options.tiles)
    loose = np.empty((n, 4))
    settings = _settings(tree, options, any_hit)
    _interruptible(_trace, n, kernels.point, kernels.interval, p, tree.records,
                   Rays(o, d, lo, hi), settings, order, starts, Results(hits, counts, loose))
    if options.retry_depth > 0 and not any_hit:
        _settle(kernels, p, o, d, lo, hi, hits, counts, loose)
    return hits, counts


#: The certified search's budget for a ray's unsettled parts (:func:`_settle`), in boxes.
SETTLE_BOXES = 500


def _settle(kernels, p, o, d, lo, hi, hits, counts, loose):
    """Settle the rays that the tracer left unsettled (``counts[:, UNSETTLED] > 0``) with
    the certified search of :mod:`core.reference`, confined to the hull of their unsettled
    parts (``loose``) and to t before the tracer's hit.

    Everywhere outside the hull the tracer proved that no root lies nearer than its hit,
    and every root the search finds is a root; so where the search decides, the ray's
    result is proven: a nearer certified root replaces the hit (its normal from the point
    kernel), and the ray counts as settled. Where it cannot decide (a tangency, a pole, its
    budget of :data:`SETTLE_BOXES` boxes), the ray keeps the tracer's result and stays
    counted as unsettled. The boxes the search examined are added to ``RETRIES``.
    """
    rows = np.flatnonzero(counts[:, UNSETTLED] > 0)
    if not len(rows):
        return
    t_star = hits[rows, T]
    finite = np.isfinite(t_star)
    # the tracer's own root must lie inside the searched range, not on its end
    top = np.where(finite, t_star + 1e-9 * np.abs(t_star), hi[rows])
    opts = ReferenceOptions(max_boxes=SETTLE_BOXES)
    out = np.empty((len(rows), _REF_FIELDS + 3))
    heap = int(min(opts.heap_size, 2 * opts.max_boxes + 2))
    # a certified search costs about as much as 64 traced rays: a thread from 64 rows on
    _interruptible(_settle_rays, len(rows) * 64, kernels.point, kernels.interval, p,
                   rows.astype(np.int64), o, d, np.ascontiguousarray(lo[rows]),
                   np.ascontiguousarray(np.maximum(top, lo[rows])), loose,
                   int(opts.max_boxes), float(opts.min_width), heap, float(opts.inflate),
                   int(opts.krawczyk_steps), float(opts.contraction),
                   int(min(len(rows), 8 * numba.get_num_threads())), out)
    status = out[:, ref.OUT_STATUS]
    counts[rows, RETRIES] += out[:, ref.OUT_BOXES].astype(np.int64)
    nearer = (status == ref.HIT) & (out[:, ref.OUT_T] < t_star)
    r = rows[nearer]
    hits[r, T] = out[nearer, ref.OUT_T]
    hits[r, U] = out[nearer, ref.OUT_U]
    hits[r, V] = out[nearer, ref.OUT_V]
    hits[r, NX:NZ + 1] = out[nearer, _REF_FIELDS:]
    counts[rows[status != ref.UNDECIDED], UNSETTLED] = 0


_SETTLE_SIG = types.void(
    POINT_FN, INTERVAL_FN, types.float64[::1], types.int64[::1], types.float64[:, ::1],
    types.float64[:, ::1], types.float64[::1], types.float64[::1], types.float64[:, ::1],
    types.int64, types.float64, types.int64, types.float64, types.int64, types.float64,
    types.int64, types.float64[:, ::1], types.uint8[::1])


@njit_first_class(_SETTLE_SIG, parallel=True, nogil=True, **_JIT)
def _settle_rays(point, interval, p, rows, origins, directions, tmin, tmax, loose, max_boxes,
                 min_width, heap_size, inflate, steps, contraction, chunks, out, abort):
    """The certified search (:func:`core.reference._trace_ray`) for rays ``rows``, each over
    its own hull ``loose[row]`` and range ``[tmin[j], tmax[j]]``; row j of ``out`` gets the
    search's fields, then the normal s_u × s_v at a root it proved."""
    n = rows.shape[0]
    for g in prange(chunks):
        heap = np.empty((heap_size, _REF_HEAP))
        dom = np.empty(4)
        for j in range(g, n, chunks):
            if abort[0] != 0:
                break
            r = rows[j]
            for f in range(4):
                dom[f] = loose[r, f]
            _certified_ray(point, interval, p, dom, origins[r], directions[r], tmin[j],
                           tmax[j], max_boxes, min_width, inflate, steps, contraction, heap,
                           out[j])
            if out[j, ref.OUT_STATUS] == ref.HIT:
                _put_normal(point(out[j, ref.OUT_U], out[j, ref.OUT_V], p), out[j],
                            _REF_FIELDS)


#: Fewer rays than this are traced in the calling thread (they take milliseconds).
INTERRUPTIBLE_RAYS = 4096


def _interruptible(kernel, n, *args):
    """``kernel(*args, abort)`` for a nogil kernel that takes an abort flag last.

    A long trace (a band of a hard surface can take minutes) runs in a worker thread while
    the calling main thread waits, so that it keeps taking signals: an exception raised there
    (Ctrl-C's KeyboardInterrupt, the command line's SIGTERM handler) sets the flag, the
    kernel stops at its next tile, and the exception goes on once it has — within a tile's
    time, not the band's. Short traces, and calls from other threads, run directly.
    """
    abort = np.zeros(1, np.uint8)
    if n < INTERRUPTIBLE_RAYS or threading.current_thread() is not threading.main_thread():
        kernel(*args, abort)
        return
    failed = []
    threads = numba.get_num_threads()      # numba's thread count is per calling thread

    def work():
        try:
            numba.set_num_threads(threads)
            kernel(*args, abort)
        except BaseException as err:   # re-raised in the calling thread
            failed.append(err)

    worker = threading.Thread(target=work, name="paratrace-trace", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.1)
    except BaseException:
        abort[0] = 1
        worker.join()
        raise
    if failed:
        raise failed[0]


def _settings(tree, options, any_hit: bool = False) -> Settings:
    """:class:`Settings` of a trace of ``tree`` with ``options`` (:func:`trace`,
    :func:`trace_logged`)."""
    return Settings(bool(any_hit), int(options.max_iterations),
                    np.array([options.newton_tolerance, tree.scale]), int(options.retry_depth),
                    float(options.slab_pad), bool(options.tiles))


def _params(tree) -> np.ndarray:
    """The tree's parameter values as the kernels take them (one unused value if none)."""
    p = tree.params if tree.params.size else np.zeros(1)
    return np.ascontiguousarray(p, dtype=np.float64)


_LOGGED_SIG = types.void(POINT_FN, INTERVAL_FN, types.float64[::1], _RECORDS_T,
                         types.float64[::1], types.float64[::1], types.float64, types.float64,
                         _SETTINGS_T, types.float64[:, ::1], types.int64[::1],
                         types.float64[::1], types.int64[::1])


def _trace_logged_ray(point, interval, p, tree, o, d, tmin, tmax, settings, rows, count, best,
                      counts):
    """:func:`trace_one` of the ray o + t d, t in [tmin, tmax), as :func:`_trace_tile`
    starts each ray, with the event log ``(rows, count)``; its ``best`` (hit fields, then
    the hull of its unsettled parts) and ``counts`` out."""
    scratch = _scratch_logging(STACK, log_.Log(rows, count))
    cnt, hit = scratch.counts, scratch.best
    _begin_ray(scratch)
    ray = Ray(o[0], o[1], o[2], d[0], d[1], d[2], tmin, tmax)
    trace_one(SurfaceKernels(point, interval, p), tree, ray, settings, scratch)
    for f in range(BEST_FIELDS):
        best[f] = hit[f]
    for f in range(COUNT_FIELDS):
        counts[f] = cnt[f]


#: :func:`_trace_logged_ray` compiled, on first use: a second specialisation of the whole
#: tracer (the logging one), which would double the cold compile of every first run if
#: it were compiled at import as :func:`_trace` is.
_logged_kernel: list = []


def _trace_logged(*args):
    if not _logged_kernel:
        _logged_kernel.append(njit_first_class(_LOGGED_SIG, **_JIT)(_trace_logged_ray))
    _logged_kernel[0](*args)


def trace_logged(tree, kernels, origin, direction, tmin=0.0, tmax=math.inf, options=None,
                 log=None):
    """One ray through the tracer itself (:func:`trace_one`, then :func:`_settle` as
    :func:`trace` does), with its event log: what the pixel inspector shows (Sect. 4).

    Parameters
    ----------
    tree, kernels, tmin, tmax, options : as :func:`trace`
    origin, direction : the ray, 3 numbers each
    log : a :class:`core.ray_log.Log` to write to (default: :data:`core.ray_log.ROWS` rows);
        a full log stops logging (``dropped`` counts what it left out), never the trace

    Returns
    -------
    dict
        The walk of :func:`core.ray_log.replay` (nodes tested, entered and skipped; each
        leaf's Newton iterates, the proof that settled it, its retry's sub-parts; the parts
        left unsettled), and ``hit`` (``(t, u, v)`` or None), ``hits`` (6,) and ``counts``
        (5,): the ray's row of :func:`trace`'s results, bit for bit; ``search``: None, or
        what the certified search of its unsettled parts (:func:`_settle`) decided —
        ``"nearer"`` (its root replaced the hit), ``"settled"`` or ``"undecided"``.

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> from paratrace.core.tree import build_tree
    >>> s = load_surface("sphere")
    >>> r = trace_logged(build_tree(s), s.kernels(), (0.1, -5, 0.2), (0, 1, 0))
    >>> round(r["hit"][0], 6), [leaf["proof"] for leaf in r["leaves"]], r["search"]
    (4.025321, ['regular'], None)
    """
    from .config import TraceOptions

    options = options or TraceOptions()
    o = np.array(origin, dtype=np.float64).ravel()
    d = np.array(direction, dtype=np.float64).ravel()
    if o.shape != (3,) or d.shape != (3,):
        raise ValueError(f"a ray needs an origin and a direction of 3 numbers each, got "
                         f"{o.size} and {d.size}")
    log = log if log is not None else log_.new_log(log_.ROWS)
    log.count[:] = 0
    p = _params(tree)
    best = np.empty(BEST_FIELDS)
    counts = np.empty((1, COUNT_FIELDS), np.int64)
    _trace_logged(kernels.point, kernels.interval, p, tree.records, o, d, float(tmin),
                  float(tmax), _settings(tree, options), log.rows, log.count, best, counts[0])
    hits = np.full((1, HIT_FIELDS), math.nan)
    hits[0, T] = best[T]
    if best[T] < math.inf:
        hits[0, 1:] = best[1:HIT_FIELDS]
    loose = np.ascontiguousarray(best[None, LOOSE:LOOSE + 4])
    search = None
    if options.retry_depth > 0 and counts[0, UNSETTLED] > 0:
        t = hits[0, T]
        _settle(kernels, p, o[None], d[None], np.array([float(tmin)]),
                np.array([float(tmax)]), hits, counts, loose)
        search = ("nearer" if hits[0, T] != t else
                  "settled" if counts[0, UNSETTLED] == 0 else "undecided")
    walk = log_.replay(log.rows[:log.count[0]], log.count[1])
    walk["hits"], walk["counts"], walk["search"] = hits[0], counts[0], search
    walk["hit"] = (float(hits[0, T]), float(hits[0, U]), float(hits[0, V])) \
        if hits[0, T] < math.inf else None
    return walk
