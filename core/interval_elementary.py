"""Interval elementary functions: exp, log, pow, the trigonometric and hyperbolic functions.

Part of the interval arithmetic of Sect. 3.1 of Barth, Lieger and Schindler 1994: Eq. (3.4)
defines ``B(T) = {b(t) : t in T}`` for a basic function b, spanned by the values at the endpoints
when b is monotonic and by those and the extrema inside T when it is not (sin, cos); what is
computed is an enclosure of it, as in Eq. (3.5). The semantics are IEEE 1788 set-based: the
result encloses ``{f(x) : x in X, x in dom f}``; the
empty interval is ``(nan, nan)``. Every bound comes from a directed function of
:mod:`core.rounding` (libm widened, exact points exact); none is rounded here.

Use them through :mod:`core.interval`, which exports every name.
"""

import math

import numba
from numba import types

from .rounding import (
    INF,
    NAN,
    PI_HI,
    PI_LO,
    PIO2_HI,
    PIO2_LO,
    acos_down,
    acos_up,
    asin_down,
    asin_up,
    atan2_down,
    atan2_up,
    atan_down,
    atan_up,
    cos_down,
    cos_up,
    cosh_down,
    cosh_up,
    exp_down,
    exp_up,
    log_down,
    log_up,
    pow_down,
    pow_up,
    reduce_pio2,
    sin_down,
    sin_up,
    sinh_down,
    sinh_up,
    tan_down,
    tan_up,
    tanh_down,
    tanh_up,
)

__all__ = [
    "iexp", "ilog", "ipow", "isin", "icos", "itan", "iasin", "iacos", "iatan", "iatan2",
    "isinh", "icosh", "itanh",
]

F8 = types.float64
I8 = types.int64
_I = types.UniTuple(F8, 2)
_I_I = _I(F8, F8)
_I_II = _I(F8, F8, F8, F8)


def _jit(sig):
    return numba.njit(sig, cache=True, error_model="numpy")


# Exponential and logarithm (monotonic: Eq. (3.4))
@_jit(_I_I)
def iexp(a_lo, a_hi):
    """Enclosure of ``exp`` over ``[a_lo, a_hi]``.

    Examples
    --------
    >>> iexp(0.0, 0.0)
    (1.0, 1.0)
    """
    if not a_lo <= a_hi:
        return NAN, NAN
    return exp_down(a_lo), exp_up(a_hi)


@_jit(_I_I)
def ilog(a_lo, a_hi):
    """Enclosure of ``log`` over ``[a_lo, a_hi] ∩ (0, inf)``; ``log([0, 1]) = [-inf, 0]``."""
    if not a_lo <= a_hi or a_hi <= 0.0:
        return NAN, NAN
    lo = -INF if a_lo <= 0.0 else log_down(a_lo)
    return lo, log_up(a_hi)


# Power with a real exponent
@_jit(_I_II)
def ipow(a_lo, a_hi, b_lo, b_hi):
    """Enclosure of ``x**y`` (IEEE 1788 ``pow``): ``x > 0``, or ``x = 0`` and ``y > 0``.

    ``x**y`` is monotonic in each argument, so the range over the box is spanned by two
    corners, chosen by the position of ``x`` against 1 and the sign of ``y`` (Eq. (3.4) of
    Barth, Lieger and Schindler 1994, one variable at a time). At ``x = 0`` the corner values
    are the limits ``0**y = 0`` (y > 0), ``1`` (y = 0), ``inf`` (y < 0).

    Examples
    --------
    >>> ipow(2.0, 3.0, 2.0, 2.0)
    (4.0, 9.0)
    >>> ipow(0.0, 0.0, -1.0, -1.0)   # 0**-1 is undefined
    (nan, nan)
    """
    if not (a_lo <= a_hi and b_lo <= b_hi) or a_hi < 0.0:
        return NAN, NAN
    xl = a_lo if a_lo > 0.0 else 0.0
    xh = a_hi
    yl = b_lo
    yh = b_hi
    if xh == 0.0:
        if yh > 0.0:
            return 0.0, 0.0
        return NAN, NAN
    if xl >= 1.0:                                  # x^y increasing in y
        if yl >= 0.0:
            return pow_down(xl, yl), pow_up(xh, yh)
        if yh <= 0.0:
            return pow_down(xh, yl), pow_up(xl, yh)
        return pow_down(xh, yl), pow_up(xh, yh)
    if xh <= 1.0:                                  # x^y decreasing in y
        if yl >= 0.0:
            return pow_down(xl, yh), pow_up(xh, yl)
        if yh <= 0.0:
            return pow_down(xh, yh), pow_up(xl, yl)
        return pow_down(xl, yh), pow_up(xl, yl)
    if yl >= 0.0:                                  # xl < 1 < xh
        return pow_down(xl, yh), pow_up(xh, yh)
    if yh <= 0.0:
        return pow_down(xh, yl), pow_up(xl, yl)
    return (min(pow_down(xl, yh), pow_down(xh, yl)),
            max(pow_up(xl, yl), pow_up(xh, yh)))


# Trigonometric functions (non-monotonic: Eq. (3.4))
@numba.njit(types.Tuple((types.boolean, I8, I8))(F8, F8), cache=True, error_model="numpy")
def _critical_range(lo, hi):
    """``(ok, j_min, j_max)``: every ``j pi/2`` in ``[lo, hi]`` has ``j_min <= j <= j_max``.

    The range is exact unless an endpoint lies within rounding of ``k pi/2``: then that
    ``k`` is kept (the conservative side). ``ok`` is False when an endpoint is beyond
    ``REDUCE_MAX`` (or infinite), where the quadrant is unknown.
    """
    k, r_lo, r_hi = reduce_pio2(lo)
    if k != k:
        return False, 0, 0
    j_min = int(k) + 1 if r_lo > 0.0 else int(k)  # lo > k pi/2 surely
    k, r_lo, r_hi = reduce_pio2(hi)
    if k != k:
        return False, 0, 0
    j_max = int(k) - 1 if r_hi < 0.0 else int(k)  # hi < k pi/2 surely
    return True, j_min, j_max


@numba.njit(types.boolean(I8, I8, I8), cache=True, error_model="numpy")
def _has_residue(j_min, j_max, c):
    """Whether some ``j`` in ``[j_min, j_max]`` has ``j = c (mod 4)``."""
    if j_max < j_min:
        return False
    return j_min + (c - j_min) % 4 <= j_max


@_jit(_I_I)
def isin(a_lo, a_hi):
    """Enclosure of ``sin`` over ``[a_lo, a_hi]``.

    The extrema are ``sin = 1`` at ``j pi/2``, ``j = 1 (mod 4)`` and ``-1`` at ``j = 3 (mod 4)``;
    a bound is ``+-1`` when such a point may lie in the interval, else the hull of the endpoint
    values (Eqs. (3.4)-(3.5) of Barth, Lieger and Schindler 1994); where none can, ``sin`` is
    monotone on the interval and each end gives one bound. The test uses the enclosure
    of pi of :func:`core.rounding.reduce_pio2`; an undecidable case (an endpoint within rounding of
    ``j pi/2``, or beyond ``2**48``) includes the extremum.

    Examples
    --------
    >>> isin(0.0, 2.0)[1]
    1.0
    """
    if not a_lo <= a_hi:
        return NAN, NAN
    if a_lo == a_hi:
        if math.isinf(a_lo):
            return NAN, NAN
        return sin_down(a_lo), sin_up(a_lo)
    ok, j_min, j_max = _critical_range(a_lo, a_hi)
    if not ok:
        return -1.0, 1.0
    if j_min == j_max + 1:                # no extremum inside: monotone, one call per end
        if j_max % 4 == 0 or j_max % 4 == 3:          # rising from -pi/2 to pi/2
            return sin_down(a_lo), sin_up(a_hi)
        return sin_down(a_hi), sin_up(a_lo)
    lo = -1.0 if _has_residue(j_min, j_max, 3) else min(sin_down(a_lo), sin_down(a_hi))
    hi = 1.0 if _has_residue(j_min, j_max, 1) else max(sin_up(a_lo), sin_up(a_hi))
    return lo, hi


@_jit(_I_I)
def icos(a_lo, a_hi):
    """Enclosure of ``cos`` over ``[a_lo, a_hi]``: as :func:`isin`, extrema at ``j pi/2``.

    ``cos = 1`` at ``j = 0 (mod 4)``, ``-1`` at ``j = 2 (mod 4)``.

    Examples
    --------
    >>> icos(-1.0, 1.0)[1]
    1.0
    """
    if not a_lo <= a_hi:
        return NAN, NAN
    if a_lo == a_hi:
        if math.isinf(a_lo):
            return NAN, NAN
        return cos_down(a_lo), cos_up(a_lo)
    ok, j_min, j_max = _critical_range(a_lo, a_hi)
    if not ok:
        return -1.0, 1.0
    if j_min == j_max + 1:                # no extremum inside: monotone, one call per end
        if j_max % 4 == 2 or j_max % 4 == 3:          # rising from pi to 2 pi
            return cos_down(a_lo), cos_up(a_hi)
        return cos_down(a_hi), cos_up(a_lo)
    lo = -1.0 if _has_residue(j_min, j_max, 2) else min(cos_down(a_lo), cos_down(a_hi))
    hi = 1.0 if _has_residue(j_min, j_max, 0) else max(cos_up(a_lo), cos_up(a_hi))
    return lo, hi


@_jit(_I_I)
def itan(a_lo, a_hi):
    """Enclosure of ``tan`` over ``[a_lo, a_hi]``: entire when a pole ``j pi/2``, ``j`` odd, may
    lie in the interval, else the values at the endpoints (tan increases between poles).

    Examples
    --------
    >>> itan(1.0, 2.0)
    (-inf, inf)
    """
    if not a_lo <= a_hi:
        return NAN, NAN
    if a_lo == a_hi:
        if math.isinf(a_lo):
            return NAN, NAN
        return tan_down(a_lo), tan_up(a_lo)
    ok, j_min, j_max = _critical_range(a_lo, a_hi)
    if not ok or j_max > j_min or (j_max == j_min and j_min % 2 != 0):
        return -INF, INF
    return tan_down(a_lo), tan_up(a_hi)


# Inverse trigonometric functions (monotonic)
@_jit(_I_I)
def iasin(a_lo, a_hi):
    """Enclosure of ``asin`` over ``[a_lo, a_hi] ∩ [-1, 1]``."""
    if not a_lo <= a_hi or a_hi < -1.0 or a_lo > 1.0:
        return NAN, NAN
    return asin_down(max(a_lo, -1.0)), asin_up(min(a_hi, 1.0))


@_jit(_I_I)
def iacos(a_lo, a_hi):
    """Enclosure of ``acos`` over ``[a_lo, a_hi] ∩ [-1, 1]`` (decreasing)."""
    if not a_lo <= a_hi or a_hi < -1.0 or a_lo > 1.0:
        return NAN, NAN
    return acos_down(min(a_hi, 1.0)), acos_up(max(a_lo, -1.0))


@_jit(_I_I)
def iatan(a_lo, a_hi):
    """Enclosure of ``atan`` over ``[a_lo, a_hi]``."""
    if not a_lo <= a_hi:
        return NAN, NAN
    return atan_down(a_lo), atan_up(a_hi)


@_jit(_I_II)
def iatan2(y_lo, y_hi, x_lo, x_hi):
    """Enclosure of ``atan2(y, x)`` over the box minus the origin; values in ``[-pi, pi]``.

    ``y`` first, as IEEE 1788. The angle is monotonic along each edge of a box that neither
    contains the origin nor crosses the negative x-axis, so two corners bound it; a box that
    crosses the cut (y < 0 and y >= 0 at some x < 0) gives ``[-pi, pi]``; a box around the
    origin gives the angles of its axes.

    Examples
    --------
    >>> iatan2(1.0, 1.0, 0.0, 0.0) == iatan2(1.0, 2.0, 0.0, 0.0)
    True
    """
    if not (y_lo <= y_hi and x_lo <= x_hi):
        return NAN, NAN
    # Upper half-plane: min at the right-hand corner, max at the left-hand one
    if y_lo > 0.0:
        lo = atan2_down(y_lo, x_hi) if x_hi > 0.0 else atan2_down(y_hi, x_hi)
        hi = atan2_up(y_lo, x_lo) if x_lo < 0.0 else atan2_up(y_hi, x_lo)
        return lo, hi
    # Lower half-plane
    if y_hi < 0.0:
        lo = atan2_down(y_hi, x_lo) if x_lo < 0.0 else atan2_down(y_lo, x_lo)
        hi = atan2_up(y_hi, x_hi) if x_hi > 0.0 else atan2_up(y_lo, x_hi)
        return lo, hi
    # y_lo <= 0 <= y_hi: right of the origin
    if x_lo > 0.0:
        lo = atan2_down(y_lo, x_lo if y_lo < 0.0 else x_hi)
        hi = atan2_up(y_hi, x_lo if y_hi > 0.0 else x_hi)
        return lo, hi
    # Left of the origin, on the cut
    if x_hi < 0.0:
        if y_lo < 0.0:
            return -PI_HI, PI_HI
        return atan2_down(y_hi, x_hi), PI_HI
    # The origin is in the box: the angles of the axes it holds
    if y_lo == 0.0 and y_hi == 0.0 and x_lo == 0.0 and x_hi == 0.0:
        return NAN, NAN
    if x_lo < 0.0:
        if y_lo < 0.0:
            return -PI_HI, PI_HI
        if x_hi > 0.0:
            return 0.0, PI_HI
        return (PIO2_LO if y_hi > 0.0 else PI_LO), PI_HI
    if x_hi > 0.0:                                 # x_lo == 0
        return (-PIO2_HI if y_lo < 0.0 else 0.0), (PIO2_HI if y_hi > 0.0 else 0.0)
    return (-PIO2_HI if y_lo < 0.0 else PIO2_LO), (PIO2_HI if y_hi > 0.0 else -PIO2_LO)


# Hyperbolic functions
@_jit(_I_I)
def isinh(a_lo, a_hi):
    """Enclosure of ``sinh`` over ``[a_lo, a_hi]``."""
    if not a_lo <= a_hi:
        return NAN, NAN
    return sinh_down(a_lo), sinh_up(a_hi)


@_jit(_I_I)
def icosh(a_lo, a_hi):
    """Enclosure of ``cosh`` over ``[a_lo, a_hi]`` (minimum 1 at 0)."""
    if not a_lo <= a_hi:
        return NAN, NAN
    if a_lo >= 0.0:
        return cosh_down(a_lo), cosh_up(a_hi)
    if a_hi <= 0.0:
        return cosh_down(a_hi), cosh_up(a_lo)
    return 1.0, cosh_up(max(-a_lo, a_hi))


@_jit(_I_I)
def itanh(a_lo, a_hi):
    """Enclosure of ``tanh`` over ``[a_lo, a_hi]``."""
    if not a_lo <= a_hi:
        return NAN, NAN
    return tanh_down(a_lo), tanh_up(a_hi)
