"""Per-ray rigorous bounds in plain floating point, widened once (the tracer's cheap proofs).

The tree and the certified reference round every interval operation outward
(:mod:`core.rounding`): right where each bound is kept, but about 20–50 ns per multiplication.
The tracer's per-ray tests evaluate short, fixed expressions — the mean value form of Eq. (2.7)
along a direction m, ``m·S0 + (U − u0)(m·S_u) + (V − v0)(m·S_v) − m·o``, and the 2×2 Jacobian
of the ray's two plane equations — so they use the a-priori error bound of floating-point
sums of products instead (Higham, *Accuracy and Stability of Numerical Algorithms*, 2nd ed.,
Sect. 3.1): with unit roundoff u = 2⁻⁵³ and γ_k = k·u/(1 − k·u), an expression computed as a
sum of N terms, each a product of at most k floats, has an error of at most γ_{N+k} · T, where
T is the sum of the terms' magnitudes. Each bound below is the float result of the expression
(the lower bound choosing each product's smaller endpoint, the upper its larger: rounding is
monotone, so the choice is the exact one's up to the same error), widened by
``WIDEN · T + TINY`` — :data:`WIDEN` = 32u covers γ_{N+k} for every expression here (N + k ≤ 16)
with a margin for T itself being computed in floating point, and :data:`TINY` the absolute
error of subnormal results. Anything infinite or NaN gives bounds that exclude nothing: every
exclusion is a comparison that is true only for finite bounds.

``tests/test_ray_bounds.py`` checks the bounds against exact rational arithmetic on
adversarial inputs (cancellation, huge and tiny magnitudes, subnormals).
"""

from __future__ import annotations

import math

import numba

#: Nothing here allocates: compiled without numba's reference counting (``_nrt``), whose
#: atomic operations on every array argument would cost more than the bounds themselves.
_JIT = {"cache": True, "error_model": "numpy", "_nrt": False}

#: Unit roundoff of float64.
UNIT = 2.0 ** -53
#: Relative widening of every bound here: 32u ≥ γ_16 / (1 − γ_16) (see the module docstring).
WIDEN = 32.0 * UNIT
#: Absolute widening: the error of a few hundred subnormal operations.
TINY = 1e-300
#: Relative widening of a result of at most three roundings: a quotient (within u of its
#: exact value) and d·d (three positive terms: within γ_3 < 4u), in :func:`_own_frame`.
SHORT_WIDEN = 4.0 * UNIT


@numba.njit(inline="always", **_JIT)
def perpendiculars(d0, d1, d2):
    """Two directions p, q exactly perpendicular to d (p·d = q·d = 0 without rounding: built
    by negation and placement of d's components around its largest one)."""
    a0, a1, a2 = abs(d0), abs(d1), abs(d2)
    if a0 >= a1 and a0 >= a2:
        return -d1, d0, 0.0, -d2, 0.0, d0
    if a1 >= a2:
        return d1, -d0, 0.0, 0.0, -d2, d1
    return d2, 0.0, -d0, 0.0, d2, -d1


@numba.njit(inline="always", **_JIT)
def _lo_hi(m, a_lo, a_hi):
    """(smaller, larger, magnitude) of the products m·a_lo, m·a_hi."""
    p = m * a_lo
    q = m * a_hi
    if p <= q:
        return p, q, max(abs(p), abs(q))
    return q, p, max(abs(p), abs(q))


@numba.njit(inline="always", **_JIT)
def dot_terms(m0, m1, m2, x_lo, x_hi, y_lo, y_hi, z_lo, z_hi):
    """Float bounds (lo, hi) of m·A for the exact vector m and the interval vector
    A = [x_lo, x_hi] × [y_lo, y_hi] × [z_lo, z_hi], and the magnitude T of its terms —
    unwidened: the caller widens the whole expression once. The per-ray counterpart of the
    outward-rounded :func:`core.vectors.dot` (the terms of Eq. 2.7 along m)."""
    l0, h0, t0 = _lo_hi(m0, x_lo, x_hi)
    l1, h1, t1 = _lo_hi(m1, y_lo, y_hi)
    l2, h2, t2 = _lo_hi(m2, z_lo, z_hi)
    return l0 + l1 + l2, h0 + h1 + h2, t0 + t1 + t2


@numba.njit(inline="always", **_JIT)
def _scaled(d_lo, d_hi, x_lo, x_hi):
    """Float bounds and magnitude of the interval product [d_lo, d_hi]·[x_lo, x_hi]."""
    a = d_lo * x_lo
    b = d_lo * x_hi
    c = d_hi * x_lo
    e = d_hi * x_hi
    lo = min(min(a, b), min(c, e))
    hi = max(max(a, b), max(c, e))
    return lo, hi, max(max(abs(a), abs(b)), max(abs(c), abs(e)))


@numba.njit(inline="always", **_JIT)
def _offset(m0, m1, m2, c0, c1, c2, c3, c4, c5, su0, su1, su2, su3, su4, su5, sv0, sv1, sv2,
            sv3, sv4, sv5, u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2):
    """:func:`offset_bounds` with the interval vectors as scalars (bounds x_lo, x_hi, …)."""
    du_lo = a_lo - u0
    du_hi = a_hi - u0
    dv_lo = c_lo - v0
    dv_hi = c_hi - v0
    c_lo_, c_hi_, tc = dot_terms(m0, m1, m2, c0, c1, c2, c3, c4, c5)
    u_lo_, u_hi_, tu = dot_terms(m0, m1, m2, su0, su1, su2, su3, su4, su5)
    v_lo_, v_hi_, tv = dot_terms(m0, m1, m2, sv0, sv1, sv2, sv3, sv4, sv5)
    x_lo, x_hi, tx = _scaled(du_lo, du_hi, u_lo_, u_hi_)
    y_lo, y_hi, ty = _scaled(dv_lo, dv_hi, v_lo_, v_hi_)
    mo = m0 * o0 + m1 * o1 + m2 * o2
    to = abs(m0 * o0) + abs(m1 * o1) + abs(m2 * o2)
    # the magnitude of the three-factor terms: |U − u0|·(Σ|m_i S_u,i|), likewise for v
    du = max(abs(du_lo), abs(du_hi))
    dv = max(abs(dv_lo), abs(dv_hi))
    total = tc + max(tx, du * tu) + max(ty, dv * tv) + to
    e = WIDEN * total + TINY
    return c_lo_ + x_lo + y_lo - mo - e, c_hi_ + x_hi + y_hi - mo + e


@numba.njit(**_JIT)
def offset_bounds(m0, m1, m2, centre, su, sv, u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2):
    """Rigorous bounds of m·(s(u, v) − o) over the box [a_lo, a_hi]×[c_lo, c_hi] of a part
    with centre (u0, v0), S0 = ``centre`` ⊇ s(u0, v0) and S_u = ``su``, S_v = ``sv`` enclosing
    the derivatives over a part that holds the box: the mean value form of Eq. (2.7),
    ``m·S0 + (U − u0)(m·S_u) + (V − v0)(m·S_v) − m·o``, in floats widened once.

    Terms: 3 (m·S0) + 2·(3 products of three factors) + 3 (m·o), and the differences
    U − u0, V − v0, each one more rounding: N + k ≤ 16.
    """
    return _offset(m0, m1, m2, centre[0], centre[1], centre[2], centre[3], centre[4],
                   centre[5], su[0], su[1], su[2], su[3], su[4], su[5], sv[0], sv[1], sv[2],
                   sv[3], sv[4], sv[5], u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2)


@numba.njit(inline="always", **_JIT)
def _quotient(x_lo, x_hi, y_lo, y_hi):
    """Bounds of [x_lo, x_hi] / [y_lo, y_hi] for 0 < y_lo <= y_hi, widened by
    :data:`SHORT_WIDEN` (each quotient is within u of its exact value)."""
    lo = x_lo / (y_hi if x_lo >= 0.0 else y_lo)
    hi = x_hi / (y_lo if x_hi >= 0.0 else y_hi)
    return lo - SHORT_WIDEN * abs(lo) - TINY, hi + SHORT_WIDEN * abs(hi) + TINY


@numba.njit(**_JIT)
def _own_frame(c0, c1, c2, c3, c4, c5, su0, su1, su2, su3, su4, su5, sv0, sv1, sv2, sv3, sv4,
               sv5, u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2, d0, d1, d2, tmin, tmax):
    """The ray's own frame of :func:`ray_entry`: ``(t_lo, t_hi)`` within [tmin, tmax], or
    (inf, -inf) when the part's extent along p1 or p2 excludes 0."""
    p0, p1, p2, q0, q1, q2 = perpendiculars(d0, d1, d2)
    g_lo, g_hi = _offset(p0, p1, p2, c0, c1, c2, c3, c4, c5, su0, su1, su2, su3, su4, su5,
                         sv0, sv1, sv2, sv3, sv4, sv5, u0, v0, a_lo, a_hi, c_lo, c_hi,
                         o0, o1, o2)
    if g_lo > 0.0 or g_hi < 0.0:
        return math.inf, -math.inf
    h_lo, h_hi = _offset(q0, q1, q2, c0, c1, c2, c3, c4, c5, su0, su1, su2, su3, su4, su5,
                         sv0, sv1, sv2, sv3, sv4, sv5, u0, v0, a_lo, a_hi, c_lo, c_hi,
                         o0, o1, o2)
    if h_lo > 0.0 or h_hi < 0.0:
        return math.inf, -math.inf
    t_lo = tmin
    t_hi = tmax
    w_lo, w_hi = _offset(d0, d1, d2, c0, c1, c2, c3, c4, c5, su0, su1, su2, su3, su4, su5,
                         sv0, sv1, sv2, sv3, sv4, sv5, u0, v0, a_lo, a_hi, c_lo, c_hi,
                         o0, o1, o2)
    dd = d0 * d0 + d1 * d1 + d2 * d2          # within 3u of d·d (positive terms)
    if dd > 0.0 and math.isfinite(dd) and w_lo <= w_hi:
        x_lo, x_hi = _quotient(w_lo, w_hi, dd * (1.0 - SHORT_WIDEN), dd * (1.0 + SHORT_WIDEN))
        t_lo = max(t_lo, x_lo)
        t_hi = min(t_hi, x_hi)
    return t_lo, t_hi


@numba.njit(**_JIT)
def ray_entry(centre, su, sv, u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2, d0, d1, d2, tmin,
              tmax, frame):
    """A lower bound of the t at which the ray o + t d can meet the box
    [a_lo, a_hi]×[c_lo, c_hi] of a part (see :func:`offset_bounds` for the data), for t in
    [tmin, tmax); ``inf`` when it provably meets none of it.

    Two frames, each rigorous for any direction: the ray's own (the part's extents along two
    directions p1, p2 exactly perpendicular to d — built from d's components by exact
    negation and placement, so p·d = 0 holds exactly — must hold 0, and t = d·(s − o)/(d·d)
    must reach the range), then the slabs of the rows of ``frame`` (the part's
    parallelepiped directions, Sect. 2: the normal slab is thin), whose t-ranges are
    intersected with the first as in the tree's slab test.
    """
    t_lo, t_hi = _own_frame(centre[0], centre[1], centre[2], centre[3], centre[4], centre[5],
                            su[0], su[1], su[2], su[3], su[4], su[5], sv[0], sv[1], sv[2],
                            sv[3], sv[4], sv[5], u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2,
                            d0, d1, d2, tmin, tmax)
    if t_lo > t_hi:
        return math.inf
    for k in range(frame.shape[0]):
        m0, m1, m2 = frame[k, 0], frame[k, 1], frame[k, 2]
        lo, hi = offset_bounds(m0, m1, m2, centre, su, sv, u0, v0, a_lo, a_hi, c_lo, c_hi,
                               o0, o1, o2)
        md = m0 * d0 + m1 * d1 + m2 * d2
        e = WIDEN * (abs(m0 * d0) + abs(m1 * d1) + abs(m2 * d2)) + TINY
        if not (lo <= hi):
            continue                            # NaN bounds: nothing from this slab
        if md - e > 0.0:                        # t·(m·d) = m·(s − o) ∈ [lo, hi]
            x_lo, x_hi = _quotient(lo, hi, md - e, md + e)
        elif md + e < 0.0:
            x_lo, x_hi = _quotient(-hi, -lo, -md - e, -md + e)
        else:
            continue
        t_lo = max(t_lo, x_lo)
        t_hi = min(t_hi, x_hi)
    if t_hi < tmin or t_lo >= tmax or t_lo > t_hi:
        return math.inf
    return max(t_lo, tmin)


@numba.njit(**_JIT)
def leaf_entry(centre, su, sv, u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2, d0, d1, d2, tmin,
               tmax):
    """:func:`ray_entry` in the ray's own frame only, for a leaf of a tree (S0 = ``centre``,
    S_u = ``su``, S_v = ``sv``: its record's, :data:`core.tree.LEAF`): the caller has
    intersected [tmin, tmax) with the leaf's own slab range (the tree's slab test), which is
    what the frame slabs would add."""
    t_lo, t_hi = _own_frame(centre[0], centre[1], centre[2], centre[3], centre[4], centre[5],
                            su[0], su[1], su[2], su[3], su[4], su[5], sv[0], sv[1], sv[2],
                            sv[3], sv[4], sv[5], u0, v0, a_lo, a_hi, c_lo, c_hi, o0, o1, o2,
                            d0, d1, d2, tmin, tmax)
    if t_hi < tmin or t_lo >= tmax or t_lo > t_hi:
        return math.inf
    return max(t_lo, tmin)


@numba.njit(**_JIT)
def regular(su, sv, d0, d1, d2):
    """:func:`regular_bounds` for S_u = ``su[0:6]``, S_v = ``sv[0:6]``."""
    return regular_bounds(su[0], su[1], su[2], su[3], su[4], su[5], sv[0], sv[1], sv[2],
                          sv[3], sv[4], sv[5], d0, d1, d2)


@numba.njit(inline="always", **_JIT)
def _dot6(m0, m1, m2, x_lo, x_hi, y_lo, y_hi, z_lo, z_hi):
    """Widened bounds of m·A, A = [x]×[y]×[z] (3 terms of 2 factors)."""
    lo, hi, t = dot_terms(m0, m1, m2, x_lo, x_hi, y_lo, y_hi, z_lo, z_hi)
    e = WIDEN * t + TINY
    return lo - e, hi + e


@numba.njit(**_JIT)
def regular_bounds(ux_lo, ux_hi, uy_lo, uy_hi, uz_lo, uz_hi, vx_lo, vx_hi, vy_lo, vy_hi,
                   vz_lo, vz_hi, d0, d1, d2):
    """Whether every Jacobian [p_k·S_u, p_k·S_v] (k = 1, 2) of the ray's two plane equations
    over a part is regular, for the interval vectors S_u, S_v (bounds x_lo, x_hi, y_lo, …):
    then the ray meets the part at most once (mean value theorem row by row
    on the convex part). p1, p2 are exactly perpendicular to d as in :func:`ray_entry`.

    First the determinant's enclosure must exclude 0; failing that, the preconditioned test:
    with Y ≈ mid(J)⁻¹ (any float matrix), if every matrix of Y·J is strictly diagonally
    dominant, every J is regular (det(YJ) = det Y · det J ≠ 0) — much tighter where J's
    entries vary together across a part.
    """
    p0, p1, p2, q0, q1, q2 = perpendiculars(d0, d1, d2)
    # the four entries, each widened (3 terms of 2 factors: γ_5 ≤ WIDEN)
    j11_lo, j11_hi = _dot6(p0, p1, p2, ux_lo, ux_hi, uy_lo, uy_hi, uz_lo, uz_hi)
    j12_lo, j12_hi = _dot6(p0, p1, p2, vx_lo, vx_hi, vy_lo, vy_hi, vz_lo, vz_hi)
    j21_lo, j21_hi = _dot6(q0, q1, q2, ux_lo, ux_hi, uy_lo, uy_hi, uz_lo, uz_hi)
    j22_lo, j22_hi = _dot6(q0, q1, q2, vx_lo, vx_hi, vy_lo, vy_hi, vz_lo, vz_hi)
    if not (math.isfinite(j11_lo) and math.isfinite(j11_hi) and math.isfinite(j12_lo)
            and math.isfinite(j12_hi) and math.isfinite(j21_lo) and math.isfinite(j21_hi)
            and math.isfinite(j22_lo) and math.isfinite(j22_hi)):
        return False
    # det = j11 j22 − j12 j21 (2 terms of 2 factors)
    x_lo, x_hi, tx = _scaled(j11_lo, j11_hi, j22_lo, j22_hi)
    y_lo, y_hi, ty = _scaled(j12_lo, j12_hi, j21_lo, j21_hi)
    e = WIDEN * (tx + ty) + TINY
    if x_lo - y_hi - e > 0.0 or x_hi - y_lo + e < 0.0:
        return True
    # preconditioned: Y = mid(J)^-1 in floats (any Y is valid), M = Y J widened
    c11 = 0.5 * j11_lo + 0.5 * j11_hi
    c12 = 0.5 * j12_lo + 0.5 * j12_hi
    c21 = 0.5 * j21_lo + 0.5 * j21_hi
    c22 = 0.5 * j22_lo + 0.5 * j22_hi
    det = c11 * c22 - c12 * c21
    if not (det != 0.0 and math.isfinite(det)):
        return False
    y11, y12, y21, y22 = c22 / det, -c12 / det, -c21 / det, c11 / det
    if not (math.isfinite(y11) and math.isfinite(y12) and math.isfinite(y21)
            and math.isfinite(y22)):
        return False
    m11 = _row(y11, y12, j11_lo, j11_hi, j21_lo, j21_hi)
    m12 = _row(y11, y12, j12_lo, j12_hi, j22_lo, j22_hi)
    m21 = _row(y21, y22, j11_lo, j11_hi, j21_lo, j21_hi)
    m22 = _row(y21, y22, j12_lo, j12_hi, j22_lo, j22_hi)
    # mignitude of each diagonal entry against the magnitude of its row's other entry
    g1 = m11[0] if m11[0] > 0.0 else (-m11[1] if m11[1] < 0.0 else 0.0)
    g2 = m22[0] if m22[0] > 0.0 else (-m22[1] if m22[1] < 0.0 else 0.0)
    return g1 > max(abs(m12[0]), abs(m12[1])) and g2 > max(abs(m21[0]), abs(m21[1]))


@numba.njit(inline="always", **_JIT)
def _row(y1, y2, a_lo, a_hi, b_lo, b_hi):
    """Widened bounds of y1·[a] + y2·[b] (2 terms of 2 factors)."""
    l1, h1, t1 = _lo_hi(y1, a_lo, a_hi)
    l2, h2, t2 = _lo_hi(y2, b_lo, b_hi)
    e = WIDEN * (t1 + t2) + TINY
    return l1 + l2 - e, h1 + h2 + e
