"""The enclosure of one surface part: corner boxes, the wreath, the parallelepiped (Sect. 2).

For a part U×V with centre (u0, v0), the mean value theorem in two variables (Eq. 2.7 of Barth,
Lieger and Schindler 1994) gives, for every (u, v) of the part,

    s(u, v) ∈ S0 + (u - u0) S_u + (v - v0) S_v,

with S0 ⊇ s(u0, v0) and S_u, S_v the interval derivatives (Eq. 2.2). The wreath (Figs. 2–4)
makes it tighter: walk along the u-line first, where only S_u over U×{v0} matters, then across
with S_v over U×V — or along the v-line first — and intersect both:

    s(u, v) - S0 ∈ (u - u0) S_u(U×{v0}) + (v - v0) S_v(U×V)
                 ∩ (v - v0) S_v({u0}×V) + (u - u0) S_u(U×V).

Every convex volume around the four corner boxes (Eq. 2.8) encloses the part. The one used here
is the intersection of three slabs ``{x : m·x ∈ [lo, hi]}`` whose normals m are the normal
``n = s_u × s_v`` at the centre (the thickness, which shrinks quadratically with the part) and
the normals ``s_u × n``, ``s_v × n`` of the side faces (Fig. 5). For any exact direction m the
bound ``m·S0 + (U - u0)(m·S_u) + (V - v0)(m·S_v)`` follows from Eq. (2.7) applied to the scalar
function m·s, so the slabs are rigorous whatever m is: m is only chosen well, never trusted.
Each slab is also cut by ``m·(X, Y, Z)``, the plain interval value, which is valid on its own
and tighter on large parts. All of it is outward-rounded interval arithmetic
(:mod:`core.interval`).

Where a formula is undefined somewhere in the part or an interval is unbounded, the mean value
form is not proven: the slabs then come from ``(X, Y, Z)`` alone, which encloses every defined
value. Where the normal vanishes at the centre (poles, cusps, pinch points) the directions fall
back to an orthonormal frame around whatever tangent there is, or to the axes.

The naive alternative the paper argues against, ``enclosure = "box"`` (the kinds are
:class:`core.config.Enclosure`), is the axis-aligned box
``X × Y × Z``: the same slabs with the axes as normals and no mean value form.

A part is described by a *record*, a float64 row of :data:`RECORD` numbers filled by
:func:`part_record` (four interval-kernel calls and one point-kernel call). Everything else here
reads records; the tree (:mod:`core.tree`) keeps one per node while it builds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numba import types

from .codegen import (
    D_U,
    D_V,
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
from .config import Enclosure
from .interval import iadd, ihull, iintersect, imul, isub
from .rounding import MAX
from .vectors import dot_at, midpoint

# -- the part record ---------------------------------------------------------------------
#: Offsets into a record. Each interval vector is 6 numbers: x_lo, x_hi, y_lo, y_hi, z_lo, z_hi.
S0 = 0          # enclosure of s(u0, v0)
SU_LINE = 6     # S_u over U×{v0} (the u-line of the wreath)
SV_LINE = 12    # S_v over {u0}×V (the v-line)
SU = 18         # S_u over U×V
SV = 24         # S_v over U×V
BOX = 30        # (X, Y, Z) over U×V, the interval value
DU = 36         # U - u0 as an interval (lo, hi), outward-rounded
DV = 38         # V - v0
TU = 40         # s_u(u0, v0), point kernel (3 numbers)
TV = 43         # s_v(u0, v0)
P0 = 46         # s(u0, v0), point kernel (3 numbers)
FLAGS = 49      # bit set of the FLAG_* below
RECORD = 50

#: The part holds a point where a formula is undefined or discontinuous (Eq. 2.7 not proven).
FLAG_UNDEFINED = 1
#: Some interval of the record is unbounded.
FLAG_UNBOUNDED = 2
#: No point of the part is defined, or every value of a coordinate lies beyond the doubles
#: (``exp(exp(u))`` for u > 6.56, ``u*v`` far from the axes of a domain of ±1e300): it holds
#: no surface that can be traced (README, "What you can rely on").
FLAG_EMPTY = 4
#: The normal at the centre vanishes: the directions are a fallback frame.
FLAG_DEGENERATE = 8

_F8 = types.float64
#: A coordinate whose lower bound is at least this (upper bound at most minus it) lies
#: beyond the doubles: :data:`FLAG_EMPTY`.
_BEYOND = MAX * (1.0 - 2.0**-40)
_ROW = types.float64[::1]
_JIT = {"cache": True, "error_model": "numpy"}


@numba.njit(types.float64(_ROW, types.boolean), **_JIT)
def _flags(rec, undefined):
    flags = FLAG_UNDEFINED if undefined else 0
    for k in range(BOX, BOX + 6, 2):
        # empty, or beyond the doubles: the bound an overflow gives, MAX rounded outward by
        # a few ulps (no part of a surface that can be traced lies within 2^-40 of MAX)
        if not (rec[k] <= rec[k + 1] and rec[k] < _BEYOND and rec[k + 1] > -_BEYOND):
            flags |= FLAG_EMPTY
            break
    for k in range(S0, DU):
        if math.isinf(rec[k]):
            flags |= FLAG_UNBOUNDED
            break
    return float(flags)


@njit_first_class(types.void(POINT_FN, INTERVAL_FN, _F8, _F8, _F8, _F8, _ROW, _ROW, types.boolean),
            **_JIT)
def _record(point, interval, u_lo, u_hi, v_lo, v_hi, p, rec, wreath):
    u0 = midpoint(u_lo, u_hi)
    v0 = midpoint(v_lo, v_hi)
    r0 = interval(u0, u0, v0, v0, p)
    rf = interval(u_lo, u_hi, v_lo, v_hi, p)
    # the lines of the wreath, or the whole part's derivatives in their place
    ru = interval(u_lo, u_hi, v0, v0, p) if wreath else rf
    rv = interval(u0, u0, v_lo, v_hi, p) if wreath else rf
    for j in range(3):                # interval results hold x, x_u, x_v, y, ... as bound pairs
        b = INTERVAL_STRIDE * j
        v, du, dv = b + LO_VALUE, b + LO_D_U, b + LO_D_V
        rec[S0 + 2 * j], rec[S0 + 2 * j + 1] = r0[v], r0[v + 1]
        rec[SU_LINE + 2 * j], rec[SU_LINE + 2 * j + 1] = ru[du], ru[du + 1]
        rec[SV_LINE + 2 * j], rec[SV_LINE + 2 * j + 1] = rv[dv], rv[dv + 1]
        rec[BOX + 2 * j], rec[BOX + 2 * j + 1] = rf[v], rf[v + 1]
        rec[SU + 2 * j], rec[SU + 2 * j + 1] = rf[du], rf[du + 1]
        rec[SV + 2 * j], rec[SV + 2 * j + 1] = rf[dv], rf[dv + 1]
    rec[DU], rec[DU + 1] = isub(u_lo, u_hi, u0, u0)
    rec[DV], rec[DV + 1] = isub(v_lo, v_hi, v0, v0)
    q = point(u0, v0, p)
    for j in range(3):
        rec[P0 + j] = q[POINT_STRIDE * j + VALUE]
        rec[TU + j] = q[POINT_STRIDE * j + D_U]
        rec[TV + j] = q[POINT_STRIDE * j + D_V]
    rec[FLAGS] = _flags(rec, rf[INTERVAL_FLAG] != 0.0 or r0[INTERVAL_FLAG] != 0.0)


@njit_first_class(types.void(POINT_FN, INTERVAL_FN, _F8, _F8, _F8, _F8, _ROW, _ROW), **_JIT)
def part_record(point, interval, u_lo, u_hi, v_lo, v_hi, p, rec):
    """Fill ``rec`` (length :data:`RECORD`) with the data of the part [u_lo,u_hi]×[v_lo,v_hi].

    Parameters
    ----------
    point, interval : compiled kernels of a surface (:mod:`core.codegen`)
    p : parameter values
    rec : output row
    """
    _record(point, interval, u_lo, u_hi, v_lo, v_hi, p, rec, True)


@njit_first_class(types.void(POINT_FN, INTERVAL_FN, _F8, _F8, _F8, _F8, _ROW, _ROW), **_JIT)
def part_record_plain(point, interval, u_lo, u_hi, v_lo, v_hi, p, rec):
    """:func:`part_record` without the wreath: two interval-kernel calls instead of four.

    The u- and v-line derivative intervals are those of the whole part (valid, looser); for
    the tracer's per-ray retries, where speed matters more than the last tightness.
    """
    _record(point, interval, u_lo, u_hi, v_lo, v_hi, p, rec, False)


@numba.njit(types.UniTuple(_F8, 2)(_F8, _F8, _F8, _ROW, types.boolean), **_JIT)
def extent(m0, m1, m2, rec, mean_value):
    """Rigorous bounds of m·s(u, v) over the part of ``rec``, for the direction m.

    With ``mean_value`` (the parallelepiped), Eq. (2.7) along both lines of the wreath,
    intersected with m·(X, Y, Z); else (the box) m·(X, Y, Z) alone. The mean value form is
    skipped where it is not proven (:data:`FLAG_UNDEFINED`). Empty parts give ``(nan, nan)``.

    Examples
    --------
    The part [0, 1]×[0, 1] of the plane z = 0 has the slab [0, 0] along the z-axis.
    """
    flags = int(rec[FLAGS])
    lo, hi = dot_at(m0, m1, m2, rec, BOX)
    if flags & FLAG_EMPTY:
        return math.nan, math.nan
    if not mean_value or flags & FLAG_UNDEFINED:
        return lo, hi
    c_lo, c_hi = dot_at(m0, m1, m2, rec, S0)
    # along the u-line first, then across (Fig. 4)
    a_lo, a_hi = dot_at(m0, m1, m2, rec, SU_LINE)
    a_lo, a_hi = imul(rec[DU], rec[DU + 1], a_lo, a_hi)
    b_lo, b_hi = dot_at(m0, m1, m2, rec, SV)
    b_lo, b_hi = imul(rec[DV], rec[DV + 1], b_lo, b_hi)
    a_lo, a_hi = iadd(a_lo, a_hi, b_lo, b_hi)
    w1_lo, w1_hi = iadd(c_lo, c_hi, a_lo, a_hi)
    # along the v-line first
    a_lo, a_hi = dot_at(m0, m1, m2, rec, SV_LINE)
    a_lo, a_hi = imul(rec[DV], rec[DV + 1], a_lo, a_hi)
    b_lo, b_hi = dot_at(m0, m1, m2, rec, SU)
    b_lo, b_hi = imul(rec[DU], rec[DU + 1], b_lo, b_hi)
    a_lo, a_hi = iadd(a_lo, a_hi, b_lo, b_hi)
    w2_lo, w2_hi = iadd(c_lo, c_hi, a_lo, a_hi)
    # all three are valid; a NaN (0·inf cannot occur: the library follows IEEE 1788) would
    # only come from an empty S0, which FLAG_UNDEFINED excludes
    w1_lo, w1_hi = iintersect(w1_lo, w1_hi, w2_lo, w2_hi)
    if not w1_lo <= w1_hi:            # disjoint only through a broken input: stay safe
        return lo, hi
    r_lo, r_hi = iintersect(w1_lo, w1_hi, lo, hi)
    if not r_lo <= r_hi:
        return lo, hi
    return r_lo, r_hi


@numba.njit(types.UniTuple(_F8, 3)(_F8, _F8, _F8), **_JIT)
def _unit(a, b, c):
    n = math.sqrt(a * a + b * b + c * c)
    if not n > 0.0 or not math.isfinite(n):
        return 0.0, 0.0, 0.0
    return a / n, b / n, c / n


@numba.njit(types.UniTuple(_F8, 3)(_F8, _F8, _F8, _F8, _F8, _F8), **_JIT)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


#: Smallest |det| of the three unit slab normals before the frame is made orthonormal: below it
#: (tangents within about 6 degrees of each other) the parallelepiped would be needlessly long.
MIN_FRAME_DET = 0.1


@numba.njit(types.int64(_ROW, types.boolean, types.float64[:, ::1]), **_JIT)
def directions(rec, oriented, m):
    """The three slab normals of the part (rows of ``m``); returns :data:`FLAG_DEGENERATE` or 0.

    ``oriented``: the parallelepiped of Fig. 5 — the normal n = s_u × s_v at the centre and the
    side-face normals s_u × n, s_v × n; else the axes (the box). Where n vanishes or the
    tangents are nearly parallel, an orthonormal frame around n or the longer tangent; where
    there is no tangent either (or it is not finite), the axes.
    """
    for i in range(3):
        for j in range(3):
            m[i, j] = 1.0 if i == j else 0.0
    if not oriented:
        return 0
    su0, su1, su2 = rec[TU], rec[TU + 1], rec[TU + 2]
    sv0, sv1, sv2 = rec[TV], rec[TV + 1], rec[TV + 2]
    n0, n1, n2 = _unit(*_cross(su0, su1, su2, sv0, sv1, sv2))
    if n0 == 0.0 and n1 == 0.0 and n2 == 0.0:
        # no normal at the centre: try the midpoints of the derivative intervals
        su0, su1, su2 = (0.5 * (rec[SU] + rec[SU + 1]), 0.5 * (rec[SU + 2] + rec[SU + 3]),
                         0.5 * (rec[SU + 4] + rec[SU + 5]))
        sv0, sv1, sv2 = (0.5 * (rec[SV] + rec[SV + 1]), 0.5 * (rec[SV + 2] + rec[SV + 3]),
                         0.5 * (rec[SV + 4] + rec[SV + 5]))
        n0, n1, n2 = _unit(*_cross(su0, su1, su2, sv0, sv1, sv2))
    a0, a1, a2 = _unit(*_cross(su0, su1, su2, n0, n1, n2))
    b0, b1, b2 = _unit(*_cross(sv0, sv1, sv2, n0, n1, n2))
    det = n0 * (a1 * b2 - a2 * b1) - n1 * (a0 * b2 - a2 * b0) + n2 * (a0 * b1 - a1 * b0)
    if abs(det) >= MIN_FRAME_DET:
        m[0, 0], m[0, 1], m[0, 2] = n0, n1, n2
        m[1, 0], m[1, 1], m[1, 2] = a0, a1, a2
        m[2, 0], m[2, 1], m[2, 2] = b0, b1, b2
        return 0
    # degenerate: an orthonormal frame (any frame is valid, Sect. 2)
    lu = su0 * su0 + su1 * su1 + su2 * su2
    lv = sv0 * sv0 + sv1 * sv1 + sv2 * sv2
    t0, t1, t2 = _unit(su0, su1, su2) if lu >= lv else _unit(sv0, sv1, sv2)
    if n0 == 0.0 and n1 == 0.0 and n2 == 0.0:
        if t0 == 0.0 and t1 == 0.0 and t2 == 0.0:
            return FLAG_DEGENERATE            # the axes
        # a normal: any unit vector perpendicular to t
        k = 0 if abs(t0) <= abs(t1) and abs(t0) <= abs(t2) else (1 if abs(t1) <= abs(t2) else 2)
        e0, e1, e2 = (1.0 if k == 0 else 0.0), (1.0 if k == 1 else 0.0), (1.0 if k == 2 else 0.0)
        n0, n1, n2 = _unit(*_cross(t0, t1, t2, e0, e1, e2))
    elif t0 == 0.0 and t1 == 0.0 and t2 == 0.0:
        return FLAG_DEGENERATE
    else:   # make t perpendicular to n
        d = t0 * n0 + t1 * n1 + t2 * n2
        t0, t1, t2 = _unit(t0 - d * n0, t1 - d * n1, t2 - d * n2)
        if t0 == 0.0 and t1 == 0.0 and t2 == 0.0:
            return FLAG_DEGENERATE
    c0, c1, c2 = _cross(n0, n1, n2, t0, t1, t2)
    m[0, 0], m[0, 1], m[0, 2] = n0, n1, n2
    m[1, 0], m[1, 1], m[1, 2] = t0, t1, t2
    m[2, 0], m[2, 1], m[2, 2] = c0, c1, c2
    return FLAG_DEGENERATE


@numba.njit(types.void(_ROW, types.float64[:, ::1], types.boolean, types.float64[:, ::1]), **_JIT)
def slabs(rec, m, mean_value, out):
    """The slab bounds ``out[k] = (lo, hi)`` of the part along the rows ``m[k]``."""
    for k in range(3):
        out[k, 0], out[k, 1] = extent(m[k, 0], m[k, 1], m[k, 2], rec, mean_value)


@numba.njit(inline="always", **_JIT)
def _corner_sums(rec, hu, hv, k):
    """The sums of squares of :func:`corner_ratio` for the terms scaled by ``k``: the two
    walks' corner growths, the growths halving in u or v would shrink, and the
    parallelogram's sides."""
    c1 = 0.0
    c2 = 0.0
    gu = 0.0
    gv = 0.0
    for j in range(3):
        w0 = rec[S0 + 2 * j + 1] - rec[S0 + 2 * j]
        wul = rec[SU_LINE + 2 * j + 1] - rec[SU_LINE + 2 * j]
        wvl = rec[SV_LINE + 2 * j + 1] - rec[SV_LINE + 2 * j]
        wu = rec[SU + 2 * j + 1] - rec[SU + 2 * j]
        wv = rec[SV + 2 * j + 1] - rec[SV + 2 * j]
        a = k * (w0 + hu * wul + hv * wv)
        b = k * (w0 + hv * wvl + hu * wu)
        c1 += a * a
        c2 += b * b
        gu += (k * (hu * wu)) ** 2
        gv += (k * (hv * wv)) ** 2
    lu = (k * hu) ** 2 * (rec[TU] ** 2 + rec[TU + 1] ** 2 + rec[TU + 2] ** 2)
    lv = (k * hv) ** 2 * (rec[TV] ** 2 + rec[TV + 1] ** 2 + rec[TV + 2] ** 2)
    return c1, c2, gu, gv, lu, lv

@numba.njit(types.UniTuple(_F8, 4)(_ROW), **_JIT)
def corner_ratio(rec):
    """``(ratio, corner, growth_u, growth_v)``: corner-box size against part size (Sect. 4).

    The corner boxes of Eq. (2.8) exceed the parallelogram by ``w(S0) + h_u w(S_u) + h_v
    w(S_v)`` per axis (the tighter of the two walks of the wreath); ``ratio`` is the diagonal
    of that (``corner``) against the parallelogram's diagonal
    ``2 sqrt(|h_u s_u|^2 + |h_v s_v|^2)``.
    ``growth_u``/``growth_v`` are the shares ``h_u |w(S_u)|`` and ``h_v |w(S_v)|`` that halving
    in u or in v would shrink. Unbounded intervals give ``inf``; an empty part ``0``.
    """
    flags = int(rec[FLAGS])
    if flags & FLAG_EMPTY:
        return 0.0, 0.0, 0.0, 0.0
    hu = max(-rec[DU], rec[DU + 1])
    hv = max(-rec[DV], rec[DV + 1])
    c1, c2, gu, gv, lu, lv = _corner_sums(rec, hu, hv, 1.0)
    m = 1.0
    if not (c1 < math.inf and c2 < math.inf and lu + lv < math.inf):
        # the squares overflow on a part 1e297 wide (a domain of ±1e300, x = 1e300 u):
        # the same sums scaled by the largest term, which the ratio does not depend on
        m = 0.0
        for j in range(3):
            w0 = rec[S0 + 2 * j + 1] - rec[S0 + 2 * j]
            m = max(m, w0 + hu * (rec[SU_LINE + 2 * j + 1] - rec[SU_LINE + 2 * j])
                    + hv * (rec[SV + 2 * j + 1] - rec[SV + 2 * j]),
                    w0 + hv * (rec[SV_LINE + 2 * j + 1] - rec[SV_LINE + 2 * j])
                    + hu * (rec[SU + 2 * j + 1] - rec[SU + 2 * j]),
                    hu * abs(rec[TU + j]), hv * abs(rec[TV + j]))
        if 0.0 < m < math.inf:
            c1, c2, gu, gv, lu, lv = _corner_sums(rec, hu, hv, 1.0 / m)
        else:
            m = 1.0
    corner = m * math.sqrt(min(c1, c2))
    if not corner == corner:
        corner = math.inf
    size = 2.0 * m * math.sqrt(lu + lv)
    gu, gv = m * math.sqrt(gu), m * math.sqrt(gv)
    if flags & (FLAG_UNDEFINED | FLAG_UNBOUNDED) or not math.isfinite(corner):
        return math.inf, math.inf, gu, gv
    if not size > 0.0:
        return (math.inf if corner > 0.0 else 0.0), corner, gu, gv
    return corner / size, corner, gu, gv


@numba.njit(types.void(_ROW, types.float64[:, :, ::1]), **_JIT)
def corner_boxes(rec, out):
    """The four corner boxes of Eq. (2.8), ``out[c] = (3, 2)`` bounds for the corners
    (u_lo, v_lo), (u_hi, v_lo), (u_lo, v_hi), (u_hi, v_hi), each the intersection of the two
    walks of the wreath."""
    for c in range(4):
        du = rec[DU] if c % 2 == 0 else rec[DU + 1]
        dv = rec[DV] if c < 2 else rec[DV + 1]
        for j in range(3):
            s_lo, s_hi = rec[S0 + 2 * j], rec[S0 + 2 * j + 1]
            a_lo, a_hi = imul(du, du, rec[SU_LINE + 2 * j], rec[SU_LINE + 2 * j + 1])
            b_lo, b_hi = imul(dv, dv, rec[SV + 2 * j], rec[SV + 2 * j + 1])
            a_lo, a_hi = iadd(a_lo, a_hi, b_lo, b_hi)
            w1 = iadd(s_lo, s_hi, a_lo, a_hi)
            a_lo, a_hi = imul(dv, dv, rec[SV_LINE + 2 * j], rec[SV_LINE + 2 * j + 1])
            b_lo, b_hi = imul(du, du, rec[SU + 2 * j], rec[SU + 2 * j + 1])
            a_lo, a_hi = iadd(a_lo, a_hi, b_lo, b_hi)
            w2 = iadd(s_lo, s_hi, a_lo, a_hi)
            lo, hi = iintersect(w1[0], w1[1], w2[0], w2[1])
            if not lo <= hi:
                lo, hi = ihull(w1[0], w1[1], w2[0], w2[1])
            out[c, j, 0], out[c, j, 1] = lo, hi


# -- Python side -------------------------------------------------------------------------

def parallelepiped_frame(m: np.ndarray, bounds: np.ndarray):
    """``(origin, edges)`` of the slab intersection ``{x : bounds[k,0] <= m[k]·x <= bounds[k,1]}``.

    Its points are ``origin + a e1 + b e2 + c e3`` with a, b, c in [0, 1] and ``edges[k] = e_k``
    (docs/formats.rst, the export format). One part (``m`` (3, 3), ``bounds`` (3, 2)) or on
    stacks of them (leading axes). Computed in floating point: for drawing and volumes, not for
    rigorous tests (those use the slabs). Unbounded or empty slabs give non-finite numbers.
    """
    m = np.asarray(m, dtype=np.float64)
    bounds = np.asarray(bounds, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        inv = np.linalg.inv(m)                              # columns: the edge directions
        origin = np.einsum("...ij,...j->...i", inv, bounds[..., 0])
        width = bounds[..., 1] - bounds[..., 0]
        edges = np.swapaxes(inv, -1, -2) * width[..., :, None]
    return origin, edges


def parallelepiped_volume(m: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """Volume of the slab intersection: the product of the slab widths over |det m|."""
    width = np.asarray(bounds)[..., 1] - np.asarray(bounds)[..., 0]
    with np.errstate(invalid="ignore", over="ignore"):    # an unbounded part: inf
        vol = np.prod(width, axis=-1) / np.abs(np.linalg.det(m))
    return np.where(np.all(width >= 0, axis=-1), vol, 0.0)


@dataclass
class PartEnclosure:
    """Everything Sect. 2 computes for one part, for inspection and teaching.

    Attributes
    ----------
    u, v : (lo, hi) parameter intervals of the part
    record : ndarray (:data:`RECORD`,) the raw record (:func:`part_record`)
    directions : ndarray (3, 3) slab normals (rows)
    slabs : ndarray (3, 2) slab bounds
    box : ndarray (3, 2) the interval box X × Y × Z
    corners : ndarray (4, 3, 2) the corner boxes (Eq. 2.8)
    ratio : float corner-box size against part size (the subdivision criterion)
    flags : int FLAG_* bits
    """

    u: tuple[float, float]
    v: tuple[float, float]
    record: np.ndarray
    directions: np.ndarray
    slabs: np.ndarray
    box: np.ndarray
    corners: np.ndarray
    ratio: float
    flags: int

    @property
    def volume(self) -> float:
        """Volume of the enclosure (parallelepiped or box, as built)."""
        return float(parallelepiped_volume(self.directions, self.slabs))

    @property
    def box_volume(self) -> float:
        """Volume of the axis-aligned interval box."""
        return float(parallelepiped_volume(np.eye(3), self.box))

    @property
    def thickness(self) -> float:
        """Width of the first slab: along the normal for the parallelepiped (shrinks
        quadratically with the part), along x for the box."""
        return float(self.slabs[0, 1] - self.slabs[0, 0])

    def frame(self):
        """``(origin, edges)`` of the enclosure (:func:`parallelepiped_frame`)."""
        return parallelepiped_frame(self.directions, self.slabs)


def enclose_part(kernels, u, v, params=(), enclosure: str = Enclosure.PARALLELEPIPED
                 ) -> PartEnclosure:
    """The enclosure of the part ``u × v`` of a surface (Sect. 2).

    Parameters
    ----------
    kernels : core.codegen.Kernels
        The surface's compiled kernels (``Surface.kernels()``).
    u, v : (lo, hi)
        The part's parameter intervals.
    params : parameter values in kernel order.
    enclosure : the name of an :class:`core.config.Enclosure` (``"parallelepiped"``,
        ``"box"``).

    Examples
    --------
    >>> from paratrace.core.scene import load_surface
    >>> s = load_surface("sphere")
    >>> e = enclose_part(s.kernels(), (0.5, 0.6), (1.0, 1.1), s.param_values)
    >>> e.volume < e.box_volume
    True
    """
    kind = Enclosure.of(enclosure)
    u = (float(u[0]), float(u[1]))
    v = (float(v[0]), float(v[1]))
    if not (u[0] <= u[1] and v[0] <= v[1]):
        raise ValueError(f"empty part u={u}, v={v}")
    p = np.ascontiguousarray(np.asarray(params, dtype=np.float64).ravel())
    if p.size == 0:
        p = np.zeros(1)
    rec = np.empty(RECORD)
    part_record(kernels.point, kernels.interval, u[0], u[1], v[0], v[1], p, rec)
    oriented = kind.oriented
    m = np.empty((3, 3))
    degenerate = directions(rec, oriented, m)
    b = np.empty((3, 2))
    slabs(rec, m, oriented, b)
    corners = np.empty((4, 3, 2))
    corner_boxes(rec, corners)
    ratio = corner_ratio(rec)[0]
    return PartEnclosure(u, v, rec, m, b, rec[BOX:BOX + 6].reshape(3, 2).copy(), corners,
                         float(ratio), int(rec[FLAGS]) | int(degenerate))
