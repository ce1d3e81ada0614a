"""Interval vectors and parameter boxes: the primitives the enclosures, the tree and the tracer
share (Sects. 2 and 4 of Barth, Lieger and Schindler 1994).

An *interval vector* I = X × Y × Z is six bounds ``(x_lo, x_hi, y_lo, y_hi, z_lo, z_hi)``: a
row of a part's record (:mod:`core.enclosure`), a leaf's stored S_u, S_v, or an axis box
``(3, 2)``. The enclosures of Sect. 2 project them on exact directions m: by the mean value
theorem (Eq. 2.7), m·s(u, v) ∈ m·S0 + (U − u0)(m·S_u) + (V − v0)(m·S_v) over a part, so each
slab bound is a sum of interval dot products m·I. :func:`dot` is that product, rounded
outward (:mod:`core.interval`); the tree's reduction (Sect. 4) projects slabs and boxes the
same way. (The tracer's per-ray tests bound the same product in plain floating point, widened
once for the whole expression: :func:`core.ray_bounds.dot_terms`, beside its error bound.)

A *parameter box* is ``[u_lo, u_hi] × [v_lo, v_hi]``: its centre (u0, v0) of Eq. (2.7)
(:func:`midpoint`), its quarters when the tracer splits a leaf for one ray (:func:`quarter`),
and the region Newton's iteration may roam around it (:func:`widened`, Sect. 4: the paper
draws the iterate back into the part; here into the part widened by a margin).

Everything is ``inline="always"``: numba copies it into the caller, so naming the operation
costs nothing, and every caller computes it with the same operations in the same order — the
same bits.
"""

from __future__ import annotations

import numba

from .interval import iadd, imul

_JIT = {"cache": True, "error_model": "numpy", "_nrt": False}


@numba.njit(inline="always", **_JIT)
def dot(m0, m1, m2, x_lo, x_hi, y_lo, y_hi, z_lo, z_hi):
    """Enclosure ``(lo, hi)`` of m·I for the exact vector m and the interval vector
    I = [x_lo, x_hi] × [y_lo, y_hi] × [z_lo, z_hi], rounded outward: (m0 X + m1 Y) + m2 Z.

    The terms m·S0, m·S_u, m·S_v of the mean value form along m (Eq. 2.7 of Barth, Lieger
    and Schindler 1994), and m·(X, Y, Z) of the plain interval values (Sect. 2).

    Examples
    --------
    >>> dot(1.0, -2.0, 0.5, 0.0, 1.0, 0.0, 1.0, -2.0, 2.0)
    (-3.0, 2.0)
    """
    lo, hi = imul(m0, m0, x_lo, x_hi)
    a, b = imul(m1, m1, y_lo, y_hi)
    lo, hi = iadd(lo, hi, a, b)
    a, b = imul(m2, m2, z_lo, z_hi)
    return iadd(lo, hi, a, b)


@numba.njit(inline="always", **_JIT)
def dot_at(m0, m1, m2, a, at):
    """:func:`dot` with I the six bounds ``a[at:at + 6]`` (a row of a part's record)."""
    return dot(m0, m1, m2, a[at], a[at + 1], a[at + 2], a[at + 3], a[at + 4], a[at + 5])


@numba.njit(inline="always", **_JIT)
def dot_box(m0, m1, m2, box):
    """:func:`dot` with I the axis box ``box`` (3, 2), or any three intervals as its rows
    (a node's slab bounds)."""
    return dot(m0, m1, m2, box[0, 0], box[0, 1], box[1, 0], box[1, 1], box[2, 0], box[2, 1])


@numba.njit(inline="always", **_JIT)
def midpoint(lo, hi):
    """The centre of [lo, hi] as a float: u0 of Eq. (2.7), where a part is halved (Sect. 4).
    Halves first, so that it never overflows; inside [lo, hi] for finite bounds.

    Examples
    --------
    >>> big = 2.0 ** 1023                       # (big + big) / 2 would overflow
    >>> midpoint(1.0, 2.0), midpoint(big, big) == big
    (1.5, True)
    """
    return 0.5 * lo + 0.5 * hi


@numba.njit(inline="always", **_JIT)
def quarter(a_lo, a_hi, c_lo, c_hi, am, cm, q):
    """``(u_lo, u_hi, v_lo, v_hi)`` of the quarter ``q`` (0..3) of the box
    [a_lo, a_hi] × [c_lo, c_hi] cut at (am, cm): q % 2 picks the lower or upper half in u,
    q // 2 in v.

    Examples
    --------
    >>> quarter(0.0, 2.0, 0.0, 4.0, 1.0, 2.0, 3)
    (1.0, 2.0, 2.0, 4.0)
    """
    u_lo = a_lo if q % 2 == 0 else am
    u_hi = am if q % 2 == 0 else a_hi
    v_lo = c_lo if q < 2 else cm
    v_hi = cm if q < 2 else c_hi
    return u_lo, u_hi, v_lo, v_hi


@numba.njit(inline="always", **_JIT)
def widened(u_lo, u_hi, v_lo, v_hi, margin, root_u_lo, root_u_hi, root_v_lo, root_v_hi):
    """``(u_lo, u_hi, v_lo, v_hi)``: the box [u_lo, u_hi] × [v_lo, v_hi] widened by ``margin``
    of its widths on every side, cut to the surface's domain (the ``root_*`` bounds): where
    Newton's iteration may go from a part (Sect. 4; :data:`core.config.NEWTON_MARGIN`).

    Examples
    --------
    >>> widened(0.0, 1.0, 0.5, 1.0, 0.5, 0.0, 4.0, 0.0, 4.0)
    (0.0, 1.5, 0.25, 1.25)
    """
    hu = margin * (u_hi - u_lo)
    hv = margin * (v_hi - v_lo)
    return (max(root_u_lo, u_lo - hu), min(root_u_hi, u_hi + hu),
            max(root_v_lo, v_lo - hv), min(root_v_hi, v_hi + hv))
