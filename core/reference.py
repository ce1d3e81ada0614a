"""The certified reference intersection: interval branch-and-prune and the Krawczyk test.

Slow and independent of the enclosure tree, this is the judge that ``paratrace verify`` holds
the fast tracer (:mod:`core.intersect`, Sect. 4 of Barth, Lieger and Schindler 1994) against.
It follows the interval methods the paper cites as related work (Sect. 1: Toth 1985, Mitchell
1990): subdivide the parameter domain, discard every box that provably misses the ray, and
prove the remaining roots with an interval Newton operator.

The ray equations
-----------------
For the ray ``o + t d`` let k be the axis of the largest ``|d_k|`` and i, j the other two. A
surface point s lies on the ray if and only if

    g1 = d_k (s_i - o_i) - d_i (s_k - o_k) = 0,    g2 = d_k (s_j - o_j) - d_j (s_k - o_k) = 0,

and then ``t = (s_k - o_k) / d_k``. The two plane normals ``(d_k, 0, -d_i)`` and
``(0, d_k, -d_j)`` (in axes i, j, k) are perpendicular to d in exact arithmetic for the
double d as given — no rounded unit vector is trusted — and independent, because ``|d_k|``
is the largest component. ``t`` is the parameter of ``o + t d``: the distance when ``|d| = 1``.

Branch and prune
----------------
For a box U×V of parameters, the interval kernel (:mod:`core.codegen`) encloses s and both
derivatives. G1, G2 and T are enclosed by the plain interval values and, where the formulas are
defined on the whole box (``flag == 0``), also by the mean value form of Eq. (2.7),
``g(U, V) ⊆ g(c) + (U - u0) G_u + (V - v0) G_v`` with ``g(c)`` from the interval kernel at the
centre; both enclosures are intersected. A box is discarded when ``0 ∉ G1``, ``0 ∉ G2``, or T
misses ``[tmin, tmax]`` or starts at or beyond the nearest certified hit. Boxes wait in a
binary heap ordered by ``max(T.lo, tmin)`` (nearest first); a box that survives is halved in
the direction whose derivative contributes more to the enclosure width.

The Krawczyk test
-----------------
On a box X of parameters (the popped box inflated by :attr:`ReferenceOptions.inflate` of its
width on every side, so that a root on its edge lies inside X; cut to the domain or not
inflated where the formulas are undefined beyond it), with midpoint c, J(X) the interval
Jacobian of (g1, g2) and Y a float approximation of ``mid(J(X))⁻¹``,

    K(X) = c - Y g(c) + (I - Y J(X)) (X - c)

holds every root in X. If ``K(X) ∩ X = ∅`` X holds no root. If ``K(X) ⊂ int X`` then every
matrix of J(X) is regular and X holds exactly one root (Krawczyk 1969; Moore 1977; Rump 1983),
which then lies in ``K(X) ∩ X``; iterating ``X ← K(X) ∩ X`` shrinks that enclosure to a few
ulps, and its t is enclosed by the intersection of T over every iterate. Both tests need the
mean value inclusion, so they are only made where ``flag == 0``. A root proven in X counts only
if its final enclosure lies inside the (closed) parameter domain; one whose enclosure lies
outside is no root of the surface; one whose enclosure straddles the domain's edge is
unresolved (see ``REASON_BOUNDARY``).

The outcomes and what each guarantees
-------------------------------------
"An intersection" below is a parameter point (u, v) of the closed domain where all three
formulas are defined and ``s(u, v) = o + t d`` with ``t ∈ [tmin, tmax]``; all statements are
proven with outward-rounded interval arithmetic, under the contract of the interval kernel
(values enclose every defined value; derivatives satisfy the mean value inclusion where
``flag == 0``).

"Defined" is the convention of README ("What you can rely on") and of the interval kernels:
every operation of the formulas is defined at (u, v), with IEEE 1788's domains (``sqrt``
x ≥ 0, ``log`` x > 0, ``asin``/``acos`` |x| ≤ 1, ``pow`` x > 0 or x = 0 < y, no division by
0, no pole of ``tan``). The set D of such points keeps the edges where the formulas are
still defined (``sqrt(u)`` at u = 0) and nothing else: no limit is taken. A box where some
point is undefined still has values that enclose every defined value, so it is pruned only
when no defined point of it can meet the ray, and a root is only proven on a box where
every point is defined (``flag == 0``); a root within rounding of an edge of D is therefore
UNDECIDED (``REASON_BOUNDARY``, ``REASON_WIDTH``), never a HIT or a MISS by guesswork.
Values beyond the range of doubles (``exp(exp(u))``) are enclosed as ``[..., inf]``: sound,
but a root there cannot be proven.

``MISS`` (0)
    There is no intersection. ``t_lo = t_hi = inf``, ``u = v = nan``.
``HIT`` (1)
    The nearest intersection's t lies in ``[t_lo, t_hi]``: an intersection with
    ``t ∈ [t_lo, t_hi]`` exists (proven by Krawczyk) and none has ``t < t_lo``. ``(u, v)`` is
    the midpoint of the proven enclosure ``[u_lo, u_hi] × [v_lo, v_hi]`` of the root whose
    enclosure gave ``t_hi``. If two roots have t enclosures that overlap (a ray through a
    self-intersection curve, Klein bottle, Boy surface, Whitney umbrella), either may be the
    nearer one: the t bounds hold for the nearer, ``(u, v)`` belongs to one of them.
``UNDECIDED`` (2)
    Some part of the domain that might hold an intersection nearer than every proven one could
    not be resolved; ``reason`` says why. Still proven: no intersection has ``t < t_lo``, and
    if ``t_hi < inf`` an intersection with ``t <= t_hi`` exists. ``t``, ``u``, ``v`` are a best
    estimate (the nearest unresolved box's centre, else the proven root), not a guarantee.

Typical UNDECIDED cases: tangential and grazing rays (a double root, where J is singular),
rays through the parametrisation's poles, cusps and pinch points (sphere poles, the rain drop's
tip, the Whitney umbrella's pinch point: J singular, or a whole line of roots), roots exactly
on the domain's edge (on a seam such as the sphere's u = 0 both copies straddle the edge), and
formulas that divide by zero on a box that the bisection never splits at the pole.

Examples
--------
>>> from paratrace.core.scene import load_surface
>>> h = reference_intersect(load_surface("sphere"), (0.1, 0.2, 5.0), (0.0, 0.0, -1.0))
>>> h.status == HIT, abs(h.t - (5.0 - (1 - 0.05) ** 0.5)) < 1e-12, h.t_hi - h.t_lo < 1e-12
(True, True, True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np
from numba import types

from .codegen import (
    INTERVAL_FLAG,
    INTERVAL_FN,
    INTERVAL_STRIDE,
    LO_D_U,
    LO_D_V,
    LO_VALUE,
    POINT_FN,
    POINT_STRIDE,
    VALUE,
    njit_first_class,
)
from .config import ReferenceOptions
from .interval import iadd, idiv, imul, isub

__all__ = [
    "MISS", "HIT", "UNDECIDED", "STATUS_NAMES", "REASON_BUDGET", "REASON_WIDTH",
    "REASON_HEAP", "REASON_BOUNDARY", "REASON_RANGE", "REASON_INVALID", "ReferenceOptions",
    "ReferenceHit", "ReferenceTrace", "reference_intersect", "reference_trace",
    "reason_names",
]

#: Outcomes (the ``status`` array, int8).
MISS = 0
HIT = 1
UNDECIDED = 2
STATUS_NAMES = {MISS: "miss", HIT: "hit", UNDECIDED: "undecided"}

#: Why a ray is UNDECIDED: bits of ``reason``, for the unresolved box nearest the camera.
#: The box budget :attr:`ReferenceOptions.max_boxes` ran out.
REASON_BUDGET = 1
#: A box reached :attr:`ReferenceOptions.min_width` in u and v without being resolved.
REASON_WIDTH = 2
#: The work heap (:attr:`ReferenceOptions.heap_size`) was full; the box was not kept.
REASON_HEAP = 4
#: A proven root's enclosure straddles the domain's edge: on or off the surface, unknown.
REASON_BOUNDARY = 8
#: A proven root's t enclosure straddles tmin or tmax.
REASON_RANGE = 16
#: The ray itself is unusable (zero or non-finite direction, non-finite origin).
REASON_INVALID = 32
_REASONS = {REASON_BUDGET: "budget", REASON_WIDTH: "min_width", REASON_HEAP: "heap",
            REASON_BOUNDARY: "boundary", REASON_RANGE: "range", REASON_INVALID: "invalid"}


def reason_names(reason: int) -> list[str]:
    """The names of the bits set in a ``reason`` value.

    Examples
    --------
    >>> reason_names(REASON_BUDGET | REASON_BOUNDARY)
    ['budget', 'boundary']
    """
    return [name for bit, name in _REASONS.items() if int(reason) & bit]


# -- interval helpers ---------------------------------------------------------------------
_JIT = {"cache": True, "error_model": "numpy"}
_INF = math.inf
_NAN = math.nan

# Offsets in the enclosure scratch row ``e`` (pairs lo, hi)
_G1 = 0         # g1 over the box
_G2 = 2         # g2 over the box
_T = 4          # t over the box
_J11 = 6        # d g1 / du
_J12 = 8        # d g1 / dv
_J21 = 10       # d g2 / du
_J22 = 12       # d g2 / dv
_G1C = 14       # g1 at the centre
_G2C = 16       # g2 at the centre
_C = 18         # the centre (u0, v0), two doubles
_E = 20

# Columns of a heap row
_H_KEY = 0      # max(T.lo, tmin): the order
_H_BOX = 1      # u_lo, u_hi, v_lo, v_hi
_H_SPLIT = 5    # 1 halve u, 0 halve v, -1 cannot be halved
_H_TRY = 6      # 1 when the Krawczyk test is worth trying
_H = 7

# Columns of the output row
OUT_STATUS, OUT_TLO, OUT_THI, OUT_T, OUT_U, OUT_V, OUT_BOXES, OUT_REASON, OUT_ROOTS = range(9)
OUT_ULO, OUT_UHI, OUT_VLO, OUT_VHI = range(9, 13)
_OUT = 13

# Results of the Krawczyk test
_K_FAIL = 0     # nothing proven
_K_NONE = 1     # no root in X
_K_ROOT = 2     # exactly one root in X, enclosed in the returned box
_K_SAME = 3     # exactly one root in X, and it is the best one already known
_K_FLAG = 4     # the formulas are not proven defined on X: try a smaller box


@numba.njit(**_JIT)
def _lin(a, x_lo, x_hi, b, y_lo, y_hi):
    """``a X - b Y`` for exact doubles a, b."""
    p_lo, p_hi = imul(a, a, x_lo, x_hi)
    q_lo, q_hi = imul(b, b, y_lo, y_hi)
    return isub(p_lo, p_hi, q_lo, q_hi)


@numba.njit(**_JIT)
def _mean_value(c_lo, c_hi, du_lo, du_hi, gu_lo, gu_hi, dv_lo, dv_hi, gv_lo, gv_hi):
    """``C + (U - u0) G_u + (V - v0) G_v``, the mean value form of Eq. (2.7)."""
    a_lo, a_hi = imul(du_lo, du_hi, gu_lo, gu_hi)
    b_lo, b_hi = imul(dv_lo, dv_hi, gv_lo, gv_hi)
    lo, hi = iadd(c_lo, c_hi, a_lo, a_hi)
    return iadd(lo, hi, b_lo, b_hi)


@numba.njit(**_JIT)
def _meet(a_lo, a_hi, b_lo, b_hi):
    """``A ∩ B`` for two enclosures of one non-empty set; a NaN bound is ignored, and
    disjoint enclosures (a broken contract) fall back to A rather than prune anything."""
    lo = a_lo
    if b_lo > lo or not lo == lo:
        lo = b_lo
    hi = a_hi
    if b_hi < hi or not hi == hi:
        hi = b_hi
    if lo > hi:
        return a_lo, a_hi
    return lo, hi


@numba.njit(**_JIT)
def _store(e, at, lo, hi):
    """Write an interval, a NaN bound read as unbounded (never prunes, never sorts wrong)."""
    e[at] = lo if lo == lo else -_INF
    e[at + 1] = hi if hi == hi else _INF


@numba.njit(**_JIT)
def _mid(lo, hi):
    m = 0.5 * lo + 0.5 * hi
    return min(max(m, lo), hi)


@numba.njit(**_JIT)
def _mag(lo, hi):
    return max(abs(lo), abs(hi))


@numba.njit(**_JIT)
def _enclose(interval, p, u_lo, u_hi, v_lo, v_hi, ax, ray, e):
    """Enclose g1, g2, t and the Jacobian of (g1, g2) over the box into ``e``.

    Returns -1 when no point of the box is defined (it holds no surface), 0 when the mean
    value form is proven (``e`` also holds g at the centre), 1 when only the plain interval
    values are valid (a formula is undefined somewhere in the box).
    """
    bi, bj, bk = INTERVAL_STRIDE * ax[0], INTERVAL_STRIDE * ax[1], INTERVAL_STRIDE * ax[2]
    oi, oj, ok, di, dj, dk = ray[0], ray[1], ray[2], ray[3], ray[4], ray[5]
    r = interval(u_lo, u_hi, v_lo, v_hi, p)
    # the three coordinates' bounds in r: value at b + LO_VALUE, derivatives at b + LO_D_U,
    # b + LO_D_V (each lower bound, its upper right after)
    if not (r[bi + LO_VALUE] <= r[bi + LO_VALUE + 1] and r[bj + LO_VALUE] <= r[bj + LO_VALUE + 1]
            and r[bk + LO_VALUE] <= r[bk + LO_VALUE + 1]):
        return -1
    # Plain interval values of s - o, g1, g2 and the derivatives
    a_lo, a_hi = isub(r[bi + LO_VALUE], r[bi + LO_VALUE + 1], oi, oi)
    b_lo, b_hi = isub(r[bj + LO_VALUE], r[bj + LO_VALUE + 1], oj, oj)
    c_lo, c_hi = isub(r[bk + LO_VALUE], r[bk + LO_VALUE + 1], ok, ok)
    g1_lo, g1_hi = _lin(dk, a_lo, a_hi, di, c_lo, c_hi)
    g2_lo, g2_hi = _lin(dk, b_lo, b_hi, dj, c_lo, c_hi)
    j11_lo, j11_hi = _lin(dk, r[bi + LO_D_U], r[bi + LO_D_U + 1],
                          di, r[bk + LO_D_U], r[bk + LO_D_U + 1])
    j12_lo, j12_hi = _lin(dk, r[bi + LO_D_V], r[bi + LO_D_V + 1],
                          di, r[bk + LO_D_V], r[bk + LO_D_V + 1])
    j21_lo, j21_hi = _lin(dk, r[bj + LO_D_U], r[bj + LO_D_U + 1],
                          dj, r[bk + LO_D_U], r[bk + LO_D_U + 1])
    j22_lo, j22_hi = _lin(dk, r[bj + LO_D_V], r[bj + LO_D_V + 1],
                          dj, r[bk + LO_D_V], r[bk + LO_D_V + 1])
    u0 = _mid(u_lo, u_hi)
    v0 = _mid(v_lo, v_hi)
    status = 1
    if r[INTERVAL_FLAG] == 0.0:
        # Mean value form around the centre, intersected with the plain values (Eq. 2.7)
        q = interval(u0, u0, v0, v0, p)
        if q[INTERVAL_FLAG] == 0.0 and q[bi + LO_VALUE] <= q[bi + LO_VALUE + 1] \
                and q[bj + LO_VALUE] <= q[bj + LO_VALUE + 1] \
                and q[bk + LO_VALUE] <= q[bk + LO_VALUE + 1]:
            status = 0
            ac_lo, ac_hi = isub(q[bi + LO_VALUE], q[bi + LO_VALUE + 1], oi, oi)
            bc_lo, bc_hi = isub(q[bj + LO_VALUE], q[bj + LO_VALUE + 1], oj, oj)
            cc_lo, cc_hi = isub(q[bk + LO_VALUE], q[bk + LO_VALUE + 1], ok, ok)
            g1c_lo, g1c_hi = _lin(dk, ac_lo, ac_hi, di, cc_lo, cc_hi)
            g2c_lo, g2c_hi = _lin(dk, bc_lo, bc_hi, dj, cc_lo, cc_hi)
            du_lo, du_hi = isub(u_lo, u_hi, u0, u0)
            dv_lo, dv_hi = isub(v_lo, v_hi, v0, v0)
            m_lo, m_hi = _mean_value(g1c_lo, g1c_hi, du_lo, du_hi, j11_lo, j11_hi,
                                     dv_lo, dv_hi, j12_lo, j12_hi)
            g1_lo, g1_hi = _meet(g1_lo, g1_hi, m_lo, m_hi)
            m_lo, m_hi = _mean_value(g2c_lo, g2c_hi, du_lo, du_hi, j21_lo, j21_hi,
                                     dv_lo, dv_hi, j22_lo, j22_hi)
            g2_lo, g2_hi = _meet(g2_lo, g2_hi, m_lo, m_hi)
            m_lo, m_hi = _mean_value(cc_lo, cc_hi, du_lo, du_hi, r[bk + LO_D_U],
                                     r[bk + LO_D_U + 1], dv_lo, dv_hi, r[bk + LO_D_V],
                                     r[bk + LO_D_V + 1])
            c_lo, c_hi = _meet(c_lo, c_hi, m_lo, m_hi)
            _store(e, _G1C, g1c_lo, g1c_hi)
            _store(e, _G2C, g2c_lo, g2c_hi)
    t_lo, t_hi = idiv(c_lo, c_hi, dk, dk)
    _store(e, _G1, g1_lo, g1_hi)
    _store(e, _G2, g2_lo, g2_hi)
    _store(e, _T, t_lo, t_hi)
    _store(e, _J11, j11_lo, j11_hi)
    _store(e, _J12, j12_lo, j12_hi)
    _store(e, _J21, j21_lo, j21_hi)
    _store(e, _J22, j22_lo, j22_hi)
    e[_C] = u0
    e[_C + 1] = v0
    return status


@numba.njit(**_JIT)
def _approx_inverse(e):
    """A float approximation of ``mid(J)⁻¹`` (any matrix is valid for Krawczyk)."""
    m11 = _mid(e[_J11], e[_J11 + 1])
    m12 = _mid(e[_J12], e[_J12 + 1])
    m21 = _mid(e[_J21], e[_J21 + 1])
    m22 = _mid(e[_J22], e[_J22 + 1])
    det = m11 * m22 - m12 * m21
    ok = det != 0.0 and math.isfinite(det) and math.isfinite(m11 + m12 + m21 + m22)
    if not ok:
        return False, 0.0, 0.0, 0.0, 0.0
    y11, y12, y21, y22 = m22 / det, -m12 / det, -m21 / det, m11 / det
    ok = math.isfinite(y11 + y12 + y21 + y22)
    return ok, y11, y12, y21, y22


@numba.njit(**_JIT)
def _contraction(e):
    """Estimate of ``‖|I - Y J|‖∞ ≈ ‖|Y| rad J‖∞`` (a heuristic: when to try Krawczyk)."""
    ok, y11, y12, y21, y22 = _approx_inverse(e)
    if not ok:
        return _INF
    r1 = 0.5 * (e[_J11 + 1] - e[_J11]) + 0.5 * (e[_J12 + 1] - e[_J12])
    r2 = 0.5 * (e[_J21 + 1] - e[_J21]) + 0.5 * (e[_J22 + 1] - e[_J22])
    rho = max(abs(y11) * r1 + abs(y12) * r2, abs(y21) * r1 + abs(y22) * r2)
    return rho if rho == rho else _INF


@numba.njit(**_JIT)
def _krawczyk_row(c, yg_lo, yg_hi, y1, y2, e, diag_is_first, d0_lo, d0_hi, d1_lo, d1_hi):
    """Row of ``K(X) = c - Y g(c) + (I - Y J(X)) (X - c)`` for the Y row ``(y1, y2)``."""
    # (Y J)_{r,0} and (Y J)_{r,1}
    a_lo, a_hi = imul(y1, y1, e[_J11], e[_J11 + 1])
    b_lo, b_hi = imul(y2, y2, e[_J21], e[_J21 + 1])
    m0_lo, m0_hi = iadd(a_lo, a_hi, b_lo, b_hi)
    a_lo, a_hi = imul(y1, y1, e[_J12], e[_J12 + 1])
    b_lo, b_hi = imul(y2, y2, e[_J22], e[_J22 + 1])
    m1_lo, m1_hi = iadd(a_lo, a_hi, b_lo, b_hi)
    # I - Y J
    if diag_is_first:
        m0_lo, m0_hi = isub(1.0, 1.0, m0_lo, m0_hi)
        m1_lo, m1_hi = -m1_hi, -m1_lo
    else:
        m0_lo, m0_hi = -m0_hi, -m0_lo
        m1_lo, m1_hi = isub(1.0, 1.0, m1_lo, m1_hi)
    k_lo, k_hi = isub(c, c, yg_lo, yg_hi)
    a_lo, a_hi = imul(m0_lo, m0_hi, d0_lo, d0_hi)
    k_lo, k_hi = iadd(k_lo, k_hi, a_lo, a_hi)
    a_lo, a_hi = imul(m1_lo, m1_hi, d1_lo, d1_hi)
    return iadd(k_lo, k_hi, a_lo, a_hi)


@numba.njit(**_JIT)
def _krawczyk(interval, p, x, ax, ray, e, steps, t_stop, best):
    """The Krawczyk test on the box ``x`` (u_lo, u_hi, v_lo, v_hi), refined in place.

    Returns ``(code, t_lo, t_hi)``: one of the ``_K_*`` codes, and for ``_K_ROOT`` the
    enclosure of the root's t (``x`` then encloses the root). Refinement stops early when
    the root's t is at or beyond ``t_stop``; ``_K_SAME`` when the proven box holds the box
    ``best`` of a root already proven (uniqueness: the same root).
    """
    t_lo = -_INF
    t_hi = _INF
    proven = False
    for _ in range(steps + 1):
        st = _enclose(interval, p, x[0], x[1], x[2], x[3], ax, ray, e)
        if st != 0:
            if proven:
                break
            return (_K_NONE if st < 0 else _K_FLAG), t_lo, t_hi
        # Every root in X has its t in T(X): intersect over the iterates
        t_lo = max(t_lo, e[_T])
        t_hi = min(t_hi, e[_T + 1])
        if proven and t_lo >= t_stop:
            break
        ok, y11, y12, y21, y22 = _approx_inverse(e)
        if not ok:
            if proven:
                break
            return _K_FAIL, t_lo, t_hi
        c0, c1 = e[_C], e[_C + 1]
        # Y g(c)
        a_lo, a_hi = imul(y11, y11, e[_G1C], e[_G1C + 1])
        b_lo, b_hi = imul(y12, y12, e[_G2C], e[_G2C + 1])
        q0_lo, q0_hi = iadd(a_lo, a_hi, b_lo, b_hi)
        a_lo, a_hi = imul(y21, y21, e[_G1C], e[_G1C + 1])
        b_lo, b_hi = imul(y22, y22, e[_G2C], e[_G2C + 1])
        q1_lo, q1_hi = iadd(a_lo, a_hi, b_lo, b_hi)
        d0_lo, d0_hi = isub(x[0], x[1], c0, c0)
        d1_lo, d1_hi = isub(x[2], x[3], c1, c1)
        k0_lo, k0_hi = _krawczyk_row(c0, q0_lo, q0_hi, y11, y12, e, True,
                                     d0_lo, d0_hi, d1_lo, d1_hi)
        k1_lo, k1_hi = _krawczyk_row(c1, q1_lo, q1_hi, y21, y22, e, False,
                                     d0_lo, d0_hi, d1_lo, d1_hi)
        if not (k0_lo <= k0_hi and k1_lo <= k1_hi):
            if proven:
                break
            return _K_FAIL, t_lo, t_hi
        if not proven:
            if k0_hi < x[0] or k0_lo > x[1] or k1_hi < x[2] or k1_lo > x[3]:
                return _K_NONE, t_lo, t_hi
            if not (k0_lo > x[0] and k0_hi < x[1] and k1_lo > x[2] and k1_hi < x[3]):
                return _K_FAIL, t_lo, t_hi
            proven = True
            if best[0] >= x[0] and best[1] <= x[1] and best[2] >= x[2] and best[3] <= x[3]:
                return _K_SAME, t_lo, t_hi
        # X <- K(X) ∩ X (not empty: the root is in both), while it shrinks
        wu, wv = x[1] - x[0], x[3] - x[2]
        x[0] = max(x[0], k0_lo)
        x[1] = min(x[1], k0_hi)
        x[2] = max(x[2], k1_lo)
        x[3] = min(x[3], k1_hi)
        if not (x[1] - x[0] < wu or x[3] - x[2] < wv):
            break
    return _K_ROOT, t_lo, t_hi


# -- the work heap (nearest first) --------------------------------------------------------
@numba.njit(**_JIT)
def _heap_push(heap, n, row):
    k = n
    heap[k, :] = row
    while k > 0:
        parent = (k - 1) // 2
        if heap[parent, _H_KEY] <= heap[k, _H_KEY]:
            break
        for c in range(_H):
            heap[parent, c], heap[k, c] = heap[k, c], heap[parent, c]
        k = parent
    return n + 1


@numba.njit(**_JIT)
def _heap_pop(heap, n, row):
    row[:] = heap[0, :]
    n -= 1
    if n > 0:
        heap[0, :] = heap[n, :]
        k = 0
        while True:
            a = 2 * k + 1
            if a >= n:
                break
            b = a + 1
            m = b if b < n and heap[b, _H_KEY] < heap[a, _H_KEY] else a
            if heap[k, _H_KEY] <= heap[m, _H_KEY]:
                break
            for c in range(_H):
                heap[m, c], heap[k, c] = heap[k, c], heap[m, c]
            k = m
    return n


# -- one ray --------------------------------------------------------------------------
@numba.njit(**_JIT)
def _examine(interval, p, u_lo, u_hi, v_lo, v_hi, ax, ray, dom, e, tmin, tmax, best_hi,
             min_wu, min_wv, contraction, row):
    """Prune the box or fill its heap ``row``. Returns whether the box is kept."""
    st = _enclose(interval, p, u_lo, u_hi, v_lo, v_hi, ax, ray, e)
    if st < 0:
        return False
    # 0 ∉ G1, 0 ∉ G2: the box misses the ray's line
    if e[_G1] > 0.0 or e[_G1 + 1] < 0.0 or e[_G2] > 0.0 or e[_G2 + 1] < 0.0:
        return False
    # T misses [tmin, tmax] or starts behind the nearest proven hit
    t_lo, t_hi = e[_T], e[_T + 1]
    if t_hi < tmin or t_lo > tmax or t_lo >= best_hi:
        return False
    row[_H_KEY] = max(t_lo, tmin)
    row[_H_BOX], row[_H_BOX + 1], row[_H_BOX + 2], row[_H_BOX + 3] = u_lo, u_hi, v_lo, v_hi
    # Halve the direction that widens the enclosure more, else the relatively wider one
    wu, wv = u_hi - u_lo, v_hi - v_lo
    su = wu * (_mag(e[_J11], e[_J11 + 1]) + _mag(e[_J21], e[_J21 + 1]))
    sv = wv * (_mag(e[_J12], e[_J12 + 1]) + _mag(e[_J22], e[_J22 + 1]))
    if st == 0 and math.isfinite(su + sv) and su + sv > 0.0:
        split_u = su >= sv
    else:
        split_u = wu * (dom[3] - dom[2]) >= wv * (dom[1] - dom[0])
    um = _mid(u_lo, u_hi)
    vm = _mid(v_lo, v_hi)
    can_u = wu > min_wu and u_lo < um < u_hi
    can_v = wv > min_wv and v_lo < vm < v_hi
    if split_u and not can_u:
        split_u = False
    elif not split_u and not can_v:
        split_u = True
    if (split_u and can_u) or (not split_u and can_v):
        row[_H_SPLIT] = 1.0 if split_u else 0.0
    else:
        row[_H_SPLIT] = -1.0
    row[_H_TRY] = 1.0 if st == 0 and _contraction(e) < contraction else 0.0
    return True


@numba.njit(**_JIT)
def _trace_ray(point, interval, p, dom, o, d, tmin, tmax, max_boxes, min_width, inflate,
               steps, contraction, heap, out):
    """Branch and prune one ray; write its output row ``out`` (see ``OUT_*``)."""
    out[:] = _NAN
    out[OUT_BOXES] = 0.0
    out[OUT_ROOTS] = 0.0
    ok = True
    for c in range(3):
        ok = ok and math.isfinite(o[c]) and math.isfinite(d[c])
    k = 0
    for c in range(1, 3):
        if abs(d[c]) > abs(d[k]):
            k = c
    if not ok or d[k] == 0.0 or not tmin <= tmax or tmin != tmin:
        out[OUT_STATUS] = UNDECIDED
        out[OUT_TLO], out[OUT_THI], out[OUT_T] = -_INF, _INF, _INF
        out[OUT_REASON] = REASON_INVALID
        return
    ax = np.empty(3, np.int64)
    ax[0], ax[1], ax[2] = (k + 1) % 3, (k + 2) % 3, k
    ray = np.empty(6)
    for c in range(3):
        ray[c] = o[ax[c]]
        ray[3 + c] = d[ax[c]]
    e = np.empty(_E)
    row = np.empty(_H)
    x = np.empty(4)
    best = np.full(4, _NAN)
    cap = heap.shape[0]
    min_wu = min_width * (dom[1] - dom[0])
    min_wv = min_width * (dom[3] - dom[2])

    best_lo = _INF          # least lower t bound over proven roots
    best_hi = _INF          # least upper t bound over proven roots: an intersection exists
    und_lo = _INF           # least key of a box given up
    und_reason = 0
    und_u = _NAN
    und_v = _NAN
    roots = 0
    boxes = 0
    n = 0
    if _examine(interval, p, dom[0], dom[1], dom[2], dom[3], ax, ray, dom, e, tmin, tmax,
                best_hi, min_wu, min_wv, contraction, row):
        n = _heap_push(heap, n, row)
    while n > 0:
        key = heap[0, _H_KEY]
        if key >= best_hi:
            break
        if boxes >= max_boxes:
            # Everything still waiting starts at key or later
            if key < und_lo:
                und_lo, und_reason = key, REASON_BUDGET
                und_u = _mid(heap[0, _H_BOX], heap[0, _H_BOX + 1])
                und_v = _mid(heap[0, _H_BOX + 2], heap[0, _H_BOX + 3])
            elif key == und_lo:
                und_reason |= REASON_BUDGET
            break
        n = _heap_pop(heap, n, row)
        boxes += 1
        u_lo, u_hi = row[_H_BOX], row[_H_BOX + 1]
        v_lo, v_hi = row[_H_BOX + 2], row[_H_BOX + 3]

        # Try to resolve the box with the Krawczyk test on an inflated box around it
        if row[_H_TRY] != 0.0:
            code = _K_FAIL
            t_lo = -_INF
            t_hi = _INF
            for attempt in range(3):
                if attempt == 0:
                    hu = inflate * (u_hi - u_lo)
                    hv = inflate * (v_hi - v_lo)
                    x[0], x[1] = min(u_lo - hu, u_lo), max(u_hi + hu, u_hi)
                    x[2], x[3] = min(v_lo - hv, v_lo), max(v_hi + hv, v_hi)
                elif attempt == 1:
                    # Undefined beyond the domain: inflate inside it only
                    y0, y1 = max(x[0], dom[0]), min(x[1], dom[1])
                    y2, y3 = max(x[2], dom[2]), min(x[3], dom[3])
                    if y0 == x[0] and y1 == x[1] and y2 == x[2] and y3 == x[3]:
                        continue
                    x[0], x[1], x[2], x[3] = y0, y1, y2, y3
                else:
                    if x[0] == u_lo and x[1] == u_hi and x[2] == v_lo and x[3] == v_hi:
                        break
                    x[0], x[1], x[2], x[3] = u_lo, u_hi, v_lo, v_hi
                code, t_lo, t_hi = _krawczyk(interval, p, x, ax, ray, e, steps, best_hi,
                                             best)
                if code != _K_FLAG:
                    break
            if code == _K_NONE or code == _K_SAME:
                continue
            if code == _K_ROOT:
                roots += 1
                # The box holds at most this one root: resolved, whatever follows
                if t_lo >= best_hi or t_hi < tmin or t_lo > tmax:
                    continue
                outside = x[1] < dom[0] or x[0] > dom[1] or x[3] < dom[2] or x[2] > dom[3]
                if outside:
                    continue
                inside = x[0] >= dom[0] and x[1] <= dom[1] and x[2] >= dom[2] \
                    and x[3] <= dom[3]
                if inside and t_lo >= tmin and t_hi <= tmax:
                    best_lo = min(best_lo, t_lo)
                    if t_hi < best_hi:
                        best_hi = t_hi
                        best[0], best[1], best[2], best[3] = x[0], x[1], x[2], x[3]
                    continue
                # Proven, but on the domain's edge or on the edge of [tmin, tmax]
                reason = REASON_RANGE if inside else REASON_BOUNDARY
                kk = max(t_lo, tmin)
                if kk < und_lo:
                    und_lo, und_reason = kk, reason
                    und_u, und_v = _mid(x[0], x[1]), _mid(x[2], x[3])
                elif kk == und_lo:
                    und_reason |= reason
                continue

        # Halve the box; a box that cannot be halved is given up
        split = row[_H_SPLIT]
        if split < 0.0:
            if key < und_lo:
                und_lo, und_reason = key, REASON_WIDTH
                und_u, und_v = _mid(u_lo, u_hi), _mid(v_lo, v_hi)
            elif key == und_lo:
                und_reason |= REASON_WIDTH
            continue
        for half in range(2):
            a_lo, a_hi, b_lo, b_hi = u_lo, u_hi, v_lo, v_hi
            if split > 0.0:
                m = _mid(u_lo, u_hi)
                if half == 0:
                    a_hi = m
                else:
                    a_lo = m
            else:
                m = _mid(v_lo, v_hi)
                if half == 0:
                    b_hi = m
                else:
                    b_lo = m
            if not _examine(interval, p, a_lo, a_hi, b_lo, b_hi, ax, ray, dom, e, tmin,
                            tmax, best_hi, min_wu, min_wv, contraction, row):
                continue
            if n < cap:
                n = _heap_push(heap, n, row)
            else:
                kk = row[_H_KEY]
                if kk < und_lo:
                    und_lo, und_reason = kk, REASON_HEAP
                    und_u, und_v = _mid(a_lo, a_hi), _mid(b_lo, b_hi)
                elif kk == und_lo:
                    und_reason |= REASON_HEAP

    # The outcome
    out[OUT_BOXES] = boxes
    out[OUT_ROOTS] = roots
    out[OUT_REASON] = 0
    if best_hi < _INF and und_lo >= best_hi:
        status = HIT
    elif best_hi == _INF and und_lo == _INF:
        status = MISS
    else:
        status = UNDECIDED
        out[OUT_REASON] = und_reason
    out[OUT_STATUS] = status
    if status == MISS:
        out[OUT_TLO], out[OUT_THI], out[OUT_T] = _INF, _INF, _INF
        return
    out[OUT_TLO] = min(best_lo, und_lo)
    out[OUT_THI] = best_hi
    if status == UNDECIDED and und_lo < best_hi and und_u == und_u:
        # Estimate from the nearest box given up (clamped: a root may straddle the edge)
        und_u = min(max(und_u, dom[0]), dom[1])
        und_v = min(max(und_v, dom[2]), dom[3])
        q = point(und_u, und_v, p)
        out[OUT_U], out[OUT_V] = und_u, und_v
        t_est = (q[POINT_STRIDE * ax[2] + VALUE] - ray[2]) / ray[5]
        out[OUT_T] = t_est if math.isfinite(t_est) else out[OUT_TLO]
        return
    if best_hi < _INF:
        out[OUT_ULO], out[OUT_UHI], out[OUT_VLO], out[OUT_VHI] = best[0], best[1], best[2], \
            best[3]
        out[OUT_U], out[OUT_V] = _mid(best[0], best[1]), _mid(best[2], best[3])
        out[OUT_T] = _mid(best_lo, best_hi) if math.isfinite(best_lo) else best_hi
    else:
        out[OUT_T] = out[OUT_TLO]


_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]
_TRACE_SIG = types.void(POINT_FN, INTERVAL_FN, _A1, _A1, _A2, _A2, _A1, _A1, types.int64,
                        types.float64, types.int64, types.float64, types.int64, types.float64,
                        types.int64, _A2)


@njit_first_class(_TRACE_SIG, parallel=True, **_JIT)
def _trace(point, interval, p, dom, origins, dirs, tmin, tmax, max_boxes, min_width,
           heap_size, inflate, steps, contraction, chunks, out):
    """Every ray, in parallel: ``chunks`` strided groups of rays, one heap per group (so
    that the slow rays of a silhouette spread over the threads)."""
    n = origins.shape[0]
    for g in numba.prange(chunks):
        heap = np.empty((heap_size, _H))
        for r in range(g, n, chunks):
            _trace_ray(point, interval, p, dom, origins[r], dirs[r], tmin[r], tmax[r],
                       max_boxes, min_width, inflate, steps, contraction, heap, out[r])


# -- the Python API -----------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceHit:
    """The reference result for one ray; see the module docstring for what each outcome
    guarantees.

    Attributes
    ----------
    status : int
        :data:`MISS`, :data:`HIT` or :data:`UNDECIDED`.
    t_lo, t_hi : float
        Proven bounds of the nearest intersection's t (``inf`` on a miss; ``t_hi = inf`` when
        UNDECIDED without a proven root).
    t, u, v : float
        The hit (midpoints of its proven enclosures) or, when UNDECIDED, an estimate;
        ``t = inf``, ``u = v = nan`` on a miss.
    uv_box : tuple of 4 floats
        Proven enclosure ``(u_lo, u_hi, v_lo, v_hi)`` of the root behind ``t_hi`` (nan if
        none).
    boxes : int
        Boxes examined (the work).
    roots : int
        Roots proven by the Krawczyk test along the way (duplicates counted).
    reason : int
        ``REASON_*`` bits for an UNDECIDED ray (0 otherwise); :func:`reason_names`.
    """

    status: int
    t_lo: float
    t_hi: float
    t: float
    u: float
    v: float
    uv_box: tuple
    boxes: int
    roots: int
    reason: int

    @property
    def name(self) -> str:
        """``"miss"``, ``"hit"`` or ``"undecided"``."""
        return STATUS_NAMES[self.status]


class ReferenceTrace(NamedTuple):
    """The reference results for many rays, one entry per ray (see :class:`ReferenceHit`)."""

    status: np.ndarray      # (n,) int8: 0 miss, 1 hit, 2 undecided
    t_lo: np.ndarray        # (n,) float64
    t_hi: np.ndarray        # (n,) float64
    u: np.ndarray           # (n,) float64
    v: np.ndarray           # (n,) float64
    boxes: np.ndarray       # (n,) int64
    t: np.ndarray           # (n,) float64, the hit or an estimate
    reason: np.ndarray      # (n,) int16, REASON_* bits
    roots: np.ndarray       # (n,) int32
    uv_box: np.ndarray      # (n, 4) float64


def _surface_args(surface_or_kernels, params, domain):
    """Kernels, parameter array and domain from a Surface or from Kernels."""
    if hasattr(surface_or_kernels, "kernels") and hasattr(surface_or_kernels, "u"):
        surface = surface_or_kernels
        kernels = surface.kernels()
        if params is None or isinstance(params, dict):
            params = surface._values(params)
        if domain is None:
            domain = (*surface.u, *surface.v)
    else:
        kernels = surface_or_kernels
        if domain is None:
            raise ValueError("domain (u_lo, u_hi, v_lo, v_hi) is needed with bare kernels")
    p = np.ascontiguousarray(np.asarray(() if params is None else params,
                                        dtype=np.float64).ravel())
    if p.size == 0:
        p = np.zeros(1)
    dom = np.ascontiguousarray(np.asarray(domain, dtype=np.float64).ravel())
    if dom.size != 4 or not np.all(np.isfinite(dom)) or not (dom[0] < dom[1]
                                                              and dom[2] < dom[3]):
        raise ValueError(f"domain must be finite (u_lo, u_hi, v_lo, v_hi) with lo < hi, "
                         f"got {domain!r}")
    return kernels, p, dom


def reference_trace(kernels, params, domain, origins, dirs, tmin=0.0, tmax=math.inf,
                    options: ReferenceOptions | None = None) -> ReferenceTrace:
    """Certified nearest intersections of many rays with one surface.

    Parameters
    ----------
    kernels : core.codegen.Kernels or core.scene.Surface
        The surface's compiled kernels (a Surface gives its kernels, and its defaults for
        ``params`` and ``domain`` when those are None).
    params : array_like or None
        Parameter values, in the kernels' order.
    domain : (u_lo, u_hi, v_lo, v_hi)
        The closed parameter rectangle.
    origins, dirs : array_like, shape (n, 3) or (3,)
        Rays ``o + t d`` (``d`` need not be unit; t is then not a distance). Broadcast.
    tmin, tmax : float or array_like (n,)
        The range of t that counts.
    options : ReferenceOptions

    Returns
    -------
    ReferenceTrace
        Arrays per ray: ``status`` (int8: 0 miss, 1 hit, 2 undecided), ``t_lo``, ``t_hi``,
        ``u``, ``v``, ``boxes`` and more; see the module docstring for the guarantees.

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> s = load_surface("torus")
    >>> o = [[0.0, 0.0, 3.0], [0.0, -3.0, 0.2]]          # down the hole; at the tube
    >>> r = reference_trace(s, None, None, o, [[0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    >>> r.status.tolist(), round(float(r.t[1]), 12)     # 3 - (1 + sqrt(0.4**2 - 0.2**2))
    ([0, 1], 1.653589838486)
    """
    opts = options or ReferenceOptions()
    kernels, p, dom = _surface_args(kernels, params, domain)
    o = np.asarray(origins, dtype=np.float64)
    d = np.asarray(dirs, dtype=np.float64)
    if o.shape[-1:] != (3,) or d.shape[-1:] != (3,):
        raise ValueError(f"origins and dirs must have shape (n, 3), got {o.shape}, {d.shape}")
    o, d = np.broadcast_arrays(o.reshape(-1, 3), d.reshape(-1, 3))
    n = o.shape[0]
    o = np.array(o, order="C")
    d = np.array(d, order="C")
    if not (np.all(np.isfinite(o)) and np.all(np.isfinite(d))):
        raise ValueError("origins and dirs must be finite")
    if n and not np.all(np.max(np.abs(d), axis=1) > 0):
        raise ValueError("a direction is zero")
    lo = np.array(np.broadcast_to(np.asarray(tmin, np.float64), (n,)))
    hi = np.array(np.broadcast_to(np.asarray(tmax, np.float64), (n,)))
    if np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo > hi):
        raise ValueError("need tmin <= tmax (not NaN)")
    out = np.empty((n, _OUT))
    if n:
        heap = int(min(opts.heap_size, 2 * opts.max_boxes + 2))
        chunks = int(min(n, 8 * numba.get_num_threads()))
        _trace(kernels.point, kernels.interval, p, dom, o, d, lo, hi, int(opts.max_boxes),
               float(opts.min_width), heap, float(opts.inflate), int(opts.krawczyk_steps),
               float(opts.contraction), chunks, out)
    return ReferenceTrace(
        out[:, OUT_STATUS].astype(np.int8), out[:, OUT_TLO].copy(), out[:, OUT_THI].copy(),
        out[:, OUT_U].copy(), out[:, OUT_V].copy(), out[:, OUT_BOXES].astype(np.int64),
        out[:, OUT_T].copy(), out[:, OUT_REASON].astype(np.int16),
        out[:, OUT_ROOTS].astype(np.int32), out[:, OUT_ULO:OUT_VHI + 1].copy())


def reference_intersect(surface_or_kernels, o, d, tmin=0.0, tmax=math.inf, params=None,
                        domain=None, options: ReferenceOptions | None = None,
                        **option_fields) -> ReferenceHit:
    """Certified nearest intersection of the ray ``o + t d`` with a surface.

    Parameters
    ----------
    surface_or_kernels : core.scene.Surface or core.codegen.Kernels
        With bare kernels, ``domain`` is required.
    o, d : 3 floats
        The ray (``d`` need not be unit: t is the ray parameter).
    tmin, tmax : float
        The range of t that counts.
    params : dict, array_like or None
        Parameter values (a dict by name for a Surface; None: its defaults).
    domain : (u_lo, u_hi, v_lo, v_hi) or None
    options : ReferenceOptions, or its fields as keywords (``max_boxes=...``).

    Returns
    -------
    ReferenceHit

    Examples
    --------
    >>> from paratrace.core.scene import Surface
    >>> plane = Surface.from_formulas("u", "v", "0", u=(-1, 1), v=(-1, 1))
    >>> h = reference_intersect(plane, (0.5, 0.25, 2.0), (0.0, 0.0, -1.0))
    >>> h.name, h.t, h.u, h.v
    ('hit', 2.0, 0.5, 0.25)
    """
    if option_fields:
        if options is not None:
            raise TypeError("give options or option keywords, not both")
        options = ReferenceOptions(**option_fields)
    kernels, p, dom = _surface_args(surface_or_kernels, params, domain)
    r = reference_trace(kernels, p, dom, np.asarray(o, np.float64).reshape(1, 3),
                        np.asarray(d, np.float64).reshape(1, 3), tmin, tmax, options)
    return ReferenceHit(int(r.status[0]), float(r.t_lo[0]), float(r.t_hi[0]), float(r.t[0]),
                        float(r.u[0]), float(r.v[0]), tuple(float(b) for b in r.uv_box[0]),
                        int(r.boxes[0]), int(r.roots[0]), int(r.reason[0]))
