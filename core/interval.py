"""Scalar interval arithmetic for the numba kernels (Sect. 3.1 of Barth, Lieger, Schindler 1994).

An interval is a pair of float bounds passed as separate arguments; every operation returns
a tuple ``(lo, hi)`` enclosing the set of Eqs. (3.1)-(3.2) (an enclosure as in Eq. (3.5)).
The semantics are IEEE 1788 set-based: the result encloses
``{f(x) : x in the arguments, x in the domain of f}``, so ``sqrt([-1, 4]) = [0, 2]``,
``log([0, 1]) = [-inf, 0]``, ``[1, 2] / [0, 1] = [1, inf]``, ``recip([0, 0])`` is empty and
``[0, 0] * entire = [0, 0]``. Division by an interval with 0 inside gives entire (a half-line
when 0 is an endpoint): unbounded results carry infinite bounds, which is what makes the
subdivision split the part (Sect. 4).

The empty interval is ``(nan, nan)`` (:data:`EMPTY`, :func:`is_empty`); every operation
returns it when an argument is empty (convex hull excepted). Bounds are rounded outward by
:mod:`core.rounding` only; nothing here rounds by hand. The elementary functions live in
:mod:`core.interval_elementary` and are exported from here.

All functions are compiled eagerly with numba (float64 bounds, int64 exponents), so they can
be called from generated kernels and from plain Python alike.

Examples
--------
>>> from paratrace.core.interval import iadd, imul, idiv
>>> iadd(1.0, 2.0, 3.0, 4.0)
(4.0, 6.0)
>>> imul(0.0, 0.0, -float("inf"), float("inf"))
(0.0, 0.0)
>>> idiv(1.0, 2.0, 0.0, 1.0)
(1.0, inf)
"""

import numba
from numba import types

from .interval_elementary import (
    iacos,
    iasin,
    iatan,
    iatan2,
    icos,
    icosh,
    iexp,
    ilog,
    ipow,
    isin,
    isinh,
    itan,
    itanh,
)
from .rounding import (
    INF,
    NAN,
    add_down,
    add_up,
    div_down,
    div_up,
    mul_down,
    mul_up,
    pown_down,
    pown_up,
    sqrt_down,
    sqrt_up,
    sub_down,
    sub_up,
)

__all__ = [
    "EMPTY", "ENTIRE", "is_empty",
    "ipos", "ineg", "iadd", "isub", "imul", "idiv", "irecip", "isqr", "ipown", "ipow",
    "isqrt", "iexp", "ilog", "isin", "icos", "itan", "iasin", "iacos", "iatan", "isinh",
    "icosh", "itanh", "iabs", "iatan2", "imin", "imax", "ihull", "iintersect", "isign",
    "imin_d", "imax_d",
]

EMPTY = (NAN, NAN)
ENTIRE = (-INF, INF)

F8 = types.float64
I8 = types.int64
_I = types.UniTuple(F8, 2)
_I_I = _I(F8, F8)
_I_II = _I(F8, F8, F8, F8)


def _jit(sig):
    return numba.njit(sig, cache=True, error_model="numpy")


@numba.njit(types.boolean(F8, F8), cache=True, error_model="numpy")
def is_empty(lo, hi):
    """Whether ``[lo, hi]`` is the empty interval (a NaN bound, or ``lo > hi``)."""
    return not lo <= hi


# Sign and the four rules (Eqs. (3.2)-(3.3))
@_jit(_I_I)
def ipos(a_lo, a_hi):
    """Identity (IEEE 1788 ``pos``)."""
    if not a_lo <= a_hi:
        return NAN, NAN
    return a_lo, a_hi


@_jit(_I_I)
def ineg(a_lo, a_hi):
    """``-[a_lo, a_hi] = [-a_hi, -a_lo]``."""
    if not a_lo <= a_hi:
        return NAN, NAN
    return -a_hi, -a_lo


@_jit(_I_II)
def iadd(a_lo, a_hi, b_lo, b_hi):
    """``[a_lo + b_lo, a_hi + b_hi]``, rounded outward (Eq. (3.3))."""
    if not (a_lo <= a_hi and b_lo <= b_hi):
        return NAN, NAN
    return add_down(a_lo, b_lo), add_up(a_hi, b_hi)


@_jit(_I_II)
def isub(a_lo, a_hi, b_lo, b_hi):
    """``[a_lo - b_hi, a_hi - b_lo]``, rounded outward (Eq. (3.3))."""
    if not (a_lo <= a_hi and b_lo <= b_hi):
        return NAN, NAN
    return sub_down(a_lo, b_hi), sub_up(a_hi, b_lo)


@_jit(_I_II)
def imul(a_lo, a_hi, b_lo, b_hi):
    """Product (Eq. (3.3)) by the nine sign cases, two products each; ``0 * inf = 0``.

    Examples
    --------
    >>> imul(-1.0, 2.0, -3.0, 4.0)
    (-6.0, 8.0)
    """
    if not (a_lo <= a_hi and b_lo <= b_hi):
        return NAN, NAN
    if (a_lo == 0.0 and a_hi == 0.0) or (b_lo == 0.0 and b_hi == 0.0):
        return 0.0, 0.0
    if a_lo >= 0.0:
        if b_lo >= 0.0:
            return mul_down(a_lo, b_lo), mul_up(a_hi, b_hi)
        if b_hi <= 0.0:
            return mul_down(a_hi, b_lo), mul_up(a_lo, b_hi)
        return mul_down(a_hi, b_lo), mul_up(a_hi, b_hi)
    if a_hi <= 0.0:
        if b_lo >= 0.0:
            return mul_down(a_lo, b_hi), mul_up(a_hi, b_lo)
        if b_hi <= 0.0:
            return mul_down(a_hi, b_hi), mul_up(a_lo, b_lo)
        return mul_down(a_lo, b_hi), mul_up(a_lo, b_lo)
    if b_lo >= 0.0:
        return mul_down(a_lo, b_hi), mul_up(a_hi, b_hi)
    if b_hi <= 0.0:
        return mul_down(a_hi, b_lo), mul_up(a_lo, b_lo)
    return (min(mul_down(a_lo, b_hi), mul_down(a_hi, b_lo)),
            max(mul_up(a_lo, b_lo), mul_up(a_hi, b_hi)))


@_jit(_I_II)
def idiv(a_lo, a_hi, b_lo, b_hi):
    """Quotient (Eq. (3.3)), extended IEEE 1788 set-based to a divisor holding 0.

    ``b = [0, 0]`` gives empty; 0 inside ``b`` gives entire; 0 as an endpoint of ``b`` gives a
    half-line (or entire when 0 is inside ``a``).

    Examples
    --------
    >>> idiv(1.0, 2.0, -1.0, 0.0)
    (-inf, -1.0)
    >>> idiv(-1.0, 1.0, 2.0, 4.0)
    (-0.5, 0.5)
    """
    if not (a_lo <= a_hi and b_lo <= b_hi) or (b_lo == 0.0 and b_hi == 0.0):
        return NAN, NAN
    if a_lo == 0.0 and a_hi == 0.0:
        return 0.0, 0.0
    # Divisor away from zero
    if b_lo > 0.0:
        if a_lo >= 0.0:
            return div_down(a_lo, b_hi), div_up(a_hi, b_lo)
        if a_hi <= 0.0:
            return div_down(a_lo, b_lo), div_up(a_hi, b_hi)
        return div_down(a_lo, b_lo), div_up(a_hi, b_lo)
    if b_hi < 0.0:
        if a_lo >= 0.0:
            return div_down(a_hi, b_hi), div_up(a_lo, b_lo)
        if a_hi <= 0.0:
            return div_down(a_hi, b_lo), div_up(a_lo, b_hi)
        return div_down(a_hi, b_hi), div_up(a_lo, b_hi)
    # Divisor [0, d]: y in (0, d]
    if b_lo == 0.0 and b_hi > 0.0:
        if a_hi < 0.0:
            return -INF, div_up(a_hi, b_hi)
        if a_lo > 0.0:
            return div_down(a_lo, b_hi), INF
        if a_hi == 0.0:
            return -INF, 0.0
        if a_lo == 0.0:
            return 0.0, INF
        return -INF, INF
    # Divisor [c, 0]: y in [c, 0)
    if b_hi == 0.0:
        if a_hi < 0.0:
            return div_down(a_hi, b_lo), INF
        if a_lo > 0.0:
            return -INF, div_up(a_lo, b_lo)
        if a_hi == 0.0:
            return 0.0, INF
        if a_lo == 0.0:
            return -INF, 0.0
    return -INF, INF


@_jit(_I_I)
def irecip(a_lo, a_hi):
    """``1 / [a_lo, a_hi]``; ``recip([0, 0])`` is empty, ``recip([0, 2]) = [0.5, inf]``."""
    if not a_lo <= a_hi or (a_lo == 0.0 and a_hi == 0.0):
        return NAN, NAN
    if a_lo > 0.0 or a_hi < 0.0:
        return div_down(1.0, a_hi), div_up(1.0, a_lo)
    if a_lo == 0.0:
        return div_down(1.0, a_hi), INF
    if a_hi == 0.0:
        return -INF, div_up(1.0, a_lo)
    return -INF, INF


# Powers
@_jit(_I_I)
def isqr(a_lo, a_hi):
    """``x**2`` as a power, not ``x * x``: ``sqr([-1, 2]) = [0, 4]``."""
    if not a_lo <= a_hi:
        return NAN, NAN
    if a_lo >= 0.0:
        return mul_down(a_lo, a_lo), mul_up(a_hi, a_hi)
    if a_hi <= 0.0:
        return mul_down(a_hi, a_hi), mul_up(a_lo, a_lo)
    return 0.0, max(mul_up(a_lo, a_lo), mul_up(a_hi, a_hi))


@_jit(_I(F8, F8, I8))
def ipown(a_lo, a_hi, n):
    """``x**n`` for an integer ``n`` (IEEE 1788 ``pown``): monotonic pieces of ``|x|**n``.

    ``pown(x, 0) = 1``; a negative ``n`` excludes ``x = 0``: ``pown([0, 0], -2)`` is empty and
    ``pown([-1, 1], -1)`` is entire.

    Examples
    --------
    >>> ipown(-2.0, 3.0, 2)
    (0.0, 9.0)
    >>> ipown(-2.0, -1.0, -1)
    (-1.0, -0.5)
    """
    if not a_lo <= a_hi:
        return NAN, NAN
    if n == 0:
        return 1.0, 1.0
    if n == 1:
        return a_lo, a_hi
    if n == 2:
        return isqr(a_lo, a_hi)
    odd = n % 2 != 0
    if n > 0:
        if odd:                                    # increasing
            lo = pown_down(a_lo, n) if a_lo >= 0.0 else -pown_up(-a_lo, n)
            hi = pown_up(a_hi, n) if a_hi >= 0.0 else -pown_down(-a_hi, n)
            return lo, hi
        if a_lo >= 0.0:                            # even: through |x|
            return pown_down(a_lo, n), pown_up(a_hi, n)
        if a_hi <= 0.0:
            return pown_down(-a_hi, n), pown_up(-a_lo, n)
        return 0.0, pown_up(max(-a_lo, a_hi), n)
    # n < 0: decreasing in |x|, pole at 0
    if a_lo == 0.0 and a_hi == 0.0:
        return NAN, NAN
    if a_lo >= 0.0:
        return pown_down(a_hi, n), pown_up(a_lo, n)
    if a_hi <= 0.0:
        if odd:
            return -pown_up(-a_hi, n), -pown_down(-a_lo, n)
        return pown_down(-a_lo, n), pown_up(-a_hi, n)
    if odd:
        return -INF, INF
    return pown_down(max(-a_lo, a_hi), n), INF


@_jit(_I_I)
def isqrt(a_lo, a_hi):
    """``sqrt`` over ``[a_lo, a_hi] ∩ [0, inf]``: ``sqrt([-1, 4]) = [0, 2]``."""
    if not a_lo <= a_hi or a_hi < 0.0:
        return NAN, NAN
    return sqrt_down(max(a_lo, 0.0)), sqrt_up(a_hi)


# Absolute value, sign, min and max
@_jit(_I_I)
def iabs(a_lo, a_hi):
    """``|x|``: ``abs([-2, 1]) = [0, 2]``."""
    if not a_lo <= a_hi:
        return NAN, NAN
    if a_lo >= 0.0:
        return a_lo, a_hi
    if a_hi <= 0.0:
        return -a_hi, -a_lo
    return 0.0, max(-a_lo, a_hi)


@_jit(_I_I)
def isign(a_lo, a_hi):
    """Enclosure of ``sign(x)`` in ``{-1, 0, 1}``: the derivative of ``abs`` (hull at 0).

    Examples
    --------
    >>> isign(-1.0, 0.0)
    (-1.0, 0.0)
    """
    if not a_lo <= a_hi:
        return NAN, NAN
    lo = 1.0 if a_lo > 0.0 else (0.0 if a_lo == 0.0 else -1.0)
    hi = 1.0 if a_hi > 0.0 else (0.0 if a_hi == 0.0 else -1.0)
    return lo, hi


@_jit(_I_II)
def imin(a_lo, a_hi, b_lo, b_hi):
    """``min(a, b)`` elementwise over the two intervals."""
    if not (a_lo <= a_hi and b_lo <= b_hi):
        return NAN, NAN
    return min(a_lo, b_lo), min(a_hi, b_hi)


@_jit(_I_II)
def imax(a_lo, a_hi, b_lo, b_hi):
    """``max(a, b)`` elementwise over the two intervals."""
    if not (a_lo <= a_hi and b_lo <= b_hi):
        return NAN, NAN
    return max(a_lo, b_lo), max(a_hi, b_hi)


@_jit(_I(F8, F8, F8, F8, F8, F8, F8, F8))
def imin_d(a_lo, a_hi, b_lo, b_hi, da_lo, da_hi, db_lo, db_hi):
    """Enclosure of the derivative of ``min(a, b)`` from ``da``, ``db`` (AD rule, Sect. 3.2).

    ``da`` if ``a`` is surely the smaller (``a_hi < b_lo``), ``db`` if surely the larger, else
    the hull of both: Clarke's generalized gradient, for which the mean value inclusion of the
    enclosures (Sect. 2) still holds.
    """
    if not (a_lo <= a_hi and b_lo <= b_hi and da_lo <= da_hi and db_lo <= db_hi):
        return NAN, NAN
    if a_hi < b_lo:
        return da_lo, da_hi
    if b_hi < a_lo:
        return db_lo, db_hi
    return min(da_lo, db_lo), max(da_hi, db_hi)


@_jit(_I(F8, F8, F8, F8, F8, F8, F8, F8))
def imax_d(a_lo, a_hi, b_lo, b_hi, da_lo, da_hi, db_lo, db_hi):
    """Enclosure of the derivative of ``max(a, b)``; see :func:`imin_d`."""
    if not (a_lo <= a_hi and b_lo <= b_hi and da_lo <= da_hi and db_lo <= db_hi):
        return NAN, NAN
    if a_lo > b_hi:
        return da_lo, da_hi
    if b_lo > a_hi:
        return db_lo, db_hi
    return min(da_lo, db_lo), max(da_hi, db_hi)


# Set operations
@_jit(_I_II)
def ihull(a_lo, a_hi, b_lo, b_hi):
    """Convex hull (IEEE 1788 ``convexHull``); the hull with the empty set is the other one."""
    if not a_lo <= a_hi:
        if not b_lo <= b_hi:
            return NAN, NAN
        return b_lo, b_hi
    if not b_lo <= b_hi:
        return a_lo, a_hi
    return min(a_lo, b_lo), max(a_hi, b_hi)


@_jit(_I_II)
def iintersect(a_lo, a_hi, b_lo, b_hi):
    """Intersection; empty when the intervals are disjoint."""
    if not (a_lo <= a_hi and b_lo <= b_hi):
        return NAN, NAN
    lo = max(a_lo, b_lo)
    hi = min(a_hi, b_hi)
    if lo > hi:
        return NAN, NAN
    return lo, hi

