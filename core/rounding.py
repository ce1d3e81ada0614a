"""Directed rounding: the only module that steps to a neighbouring double.

Every bound that the interval arithmetic (``core/interval.py``) computes passes through a
function of this module, as IntervalArithmetic.jl routes everything through ``_fround`` and
pbrt through ``AddRoundDown``/``AddRoundUp``. Nothing else in paratrace steps a bound outward.

Elementary arithmetic (+ - * / sqrt) is rounded to nearest by IEEE 754 and then corrected with
an error-free transformation (TwoSum; TwoProduct by a fused multiply-add for *, / and sqrt):
when the rounded result is exact it is returned unchanged, otherwise it is moved one double
outward only on the side where the exact result lies (:func:`down`, :func:`up`: the
neighbouring double, found with three operations instead of libm's ``nextafter``). The excess
is therefore 0 ulp. Where the transformation is not exact (products below 2**-960, near the
underflow) the functions fall back to one plain step outward (1 ulp).

Conventions of the bounds, as IEEE 1788 wants them:

* ``0 * (+-inf) = 0``: an infinite bound is not a real number, so [0, 0] * entire = [0, 0].
* An overflow of finite operands has a lower bound of ``MAX`` (the largest double) and an upper
  bound of ``inf`` (mirrored for negative results); an infinite operand gives an exact infinity.
* ``down(-inf) = -inf`` and ``up(inf) = inf``; ``down(inf) = MAX`` is right for the lower bound
  of an overflowed result.

The libm widening rule
----------------------
A value ``y = f(x)`` from the C library is not correctly rounded. If its error is below ``E``
ulps, then ``2 E`` steps of one double outward contain the exact value (the factor 2 covers a
result that lies just below a power of two, where the doubles are twice as dense). The measured
errors (glibc on x86-64, random arguments; the ITF1788 README) are

=========================================================  ==========  =========
function                                                   max error   widening
=========================================================  ==========  =========
exp, log, sin, cos, tan, asin, acos, atan, atan2, pow      < 1 ulp     2 steps
sinh (1.4 ulp), cosh, tanh (2.0 ulp; numpy's tanh 1.04)    < 2 ulp     4 steps
=========================================================  ==========  =========

(``ULPS_LIBM`` and ``ULPS_HYPERBOLIC``.) Exact points are returned exactly (``exp(0) = 1``,
``log(1) = 0``, ``sin(0) = 0``, ``cos(0) = 1``, ``acos(1) = 0``, ...), and cheap inequalities
tighten the rest: ``|sin x| <= |x|``, ``|asin x| >= |x|``, ``|tanh x| <= |x|``, ``exp x >= 1``
for ``x >= 0``, ``log x <= x - 1`` and so on. Every result is clamped into the function's real
range (``sin`` into [-1, 1], ``exp`` into [0, inf], ``atan`` into [-pi/2, pi/2] ...), since the
widening may step outside it.

pi is not a double: ``PI_LO = math.pi < pi < PI_HI = nextafter(math.pi, inf)``. The reduction
``x - k pi/2`` of the trigonometric functions (:func:`reduce_pio2`) uses the two-double
``pi/2 = PIO2_H + [PIO2_T_LO, PIO2_T_HI]`` (about 107 correct bits).

All functions are numba-compiled, ``error_model="numpy"`` (so that ``1/0`` is ``inf`` and never
raises), never with ``fastmath`` (it would break the error-free transformations).

Examples
--------
>>> from paratrace.core.rounding import add_down, add_up
>>> add_down(0.1, 0.2) < add_up(0.1, 0.2)
True
>>> add_down(1.0, 2.0) == add_up(1.0, 2.0) == 3.0
True
"""

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = [
    "MAX", "TINY", "INF", "NAN", "PI_LO", "PI_HI", "PIO2_LO", "PIO2_HI", "PIO2_H",
    "PIO2_T_LO", "PIO2_T_HI", "REDUCE_MAX", "ULPS_LIBM", "ULPS_HYPERBOLIC",
    "down", "up", "libm_down", "libm_up", "two_sum", "two_prod", "fma",
    "add_down", "add_up", "sub_down", "sub_up", "mul_down", "mul_up", "div_down", "div_up",
    "sqrt_down", "sqrt_up", "reduce_pio2",
    "exp_down", "exp_up", "log_down", "log_up", "sin_down", "sin_up", "cos_down", "cos_up",
    "tan_down", "tan_up", "asin_down", "asin_up", "acos_down", "acos_up", "atan_down",
    "atan_up", "atan2_down", "atan2_up", "sinh_down", "sinh_up", "cosh_down", "cosh_up",
    "tanh_down", "tanh_up", "pown_down", "pown_up", "pow_down", "pow_up",
]

F8 = types.float64
I8 = types.int64
_F_F = F8(F8)
_F_FF = F8(F8, F8)
_F_FI = F8(F8, I8)
_FF_FF = types.UniTuple(F8, 2)(F8, F8)


def _jit(sig):
    return numba.njit(sig, cache=True, error_model="numpy")


# Constants
INF = math.inf
NAN = math.nan
MAX = float(np.finfo(np.float64).max)
TINY = 5e-324                            # smallest positive subnormal
PI_LO = math.pi                          # math.pi < pi
PI_HI = float(np.nextafter(math.pi, INF))
PIO2_LO = math.pi / 2.0                  # exact halving: still below pi/2
PIO2_HI = float(np.nextafter(PIO2_LO, INF))
PIO2_H = PIO2_LO                         # pi/2 = PIO2_H + T, T in [PIO2_T_LO, PIO2_T_HI]
PIO2_T_LO = float.fromhex("0x1.1a62633145c06p-54")
PIO2_T_HI = float.fromhex("0x1.1a62633145c07p-54")
TWO_OVER_PI = 2.0 / math.pi              # any approximation: only picks the nearest k
REDUCE_MAX = 2.0**48                     # |x| up to which reduce_pio2 is accurate
ULPS_LIBM = 2
ULPS_HYPERBOLIC = 4

_EFT_PROD = 2.0**-960                    # products above this have a representable error
_ONE_DOWN = float(np.nextafter(1.0, -INF))
_ONE_UP = float(np.nextafter(1.0, INF))


# One step, and the libm widening rule
_PHI = 2.0**-53 + 2.0**-105              # u (1 + 2u), u = 2**-53 the unit roundoff


@_jit(_F_F)
def down(x):
    """A double at or below the neighbour of ``x`` toward -inf, without a libm call.

    ``x - (phi |x| + eta)`` in rounding to nearest, with ``phi = u (1 + 2u)`` and ``eta`` the
    smallest subnormal, is at most the predecessor of ``x`` for every double (Rump,
    Zimmermann, Boldo and Melquiond, "Computing predecessor and successor in rounding to
    nearest", BIT 49, 2009), and is the predecessor itself except for ``|x|`` within a few
    binades of the smallest normal 2**-1022, where it is one double further. Three operations,
    where ``np.nextafter`` is a call into libm as costly as a ``sin``; ``tests/test_rounding.py``
    checks it against ``nextafter`` on every binade. ``-inf`` and NaN stay, and
    ``down(inf) = MAX``.
    """
    y = x - (_PHI * abs(x) + TINY)
    if y != y:                           # inf - inf: x = +inf (or NaN)
        return MAX if x == INF else x
    return y


@_jit(_F_F)
def up(x):
    """A double at or above the neighbour of ``x`` toward +inf (:func:`down` mirrored):
    ``inf`` and NaN stay, ``up(-inf) = -MAX``."""
    y = x + (_PHI * abs(x) + TINY)
    if y != y:
        return -MAX if x == -INF else x
    return y


@_jit(_F_FI)
def libm_down(y, ulps):
    """Lower bound of a libm result ``y`` whose error is below ``ulps / 2`` ulps."""
    for _ in range(ulps):
        y = down(y)
    return y


@_jit(_F_FI)
def libm_up(y, ulps):
    """Upper bound of a libm result ``y`` whose error is below ``ulps / 2`` ulps."""
    for _ in range(ulps):
        y = up(y)
    return y


# Error-free transformations
@_jit(_FF_FF)
def two_sum(a, b):
    """Knuth's TwoSum: ``(s, e)`` with ``s = fl(a + b)`` and ``a + b = s + e`` exactly."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    return s, e


@intrinsic
def fma(typingctx, a, b, c):
    """``a b + c`` rounded once: LLVM's ``llvm.fma.f64``, one instruction where the CPU has
    FMA (numba compiles for the host) and libm's correctly rounded ``fma`` where it has not."""
    sig = F8(F8, F8, F8)

    def codegen(context, builder, signature, args):
        f8 = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [f8], ir.FunctionType(f8, [f8] * 3))
        return builder.call(fn, args)

    return sig, codegen


@_jit(_FF_FF)
def two_prod(a, b):
    """TwoProduct by one fused multiply-add: ``(p, e)``, ``p = fl(a b)``, ``a b = p + e``.

    Exact when the error is a double, that is when ``|p| >= 2**-960`` (:func:`_eft_ok`): the
    error is a multiple of ulp(a) ulp(b) of at most 53 bits, so only underflow can round it.
    """
    p = a * b
    return p, fma(a, b, -p)


@numba.njit(types.boolean(F8), cache=True, error_model="numpy")
def _eft_ok(p):
    """Whether :func:`two_prod` giving ``p = fl(a b)`` is exact: ``p`` finite and not within
    2**62 of the underflow."""
    return _EFT_PROD <= abs(p) <= MAX


# Addition and subtraction
@_jit(_F_FF)
def add_down(a, b):
    """Lower bound of ``a + b`` (exact result returned unchanged)."""
    s, e = two_sum(a, b)
    if math.isinf(s):
        if math.isinf(a) or math.isinf(b) or s < 0.0:
            return s
        return MAX                       # positive overflow of finite operands
    if e >= 0.0:
        return s
    return down(s)                       # e < 0, or NaN from an extreme intermediate


@_jit(_F_FF)
def add_up(a, b):
    """Upper bound of ``a + b`` (exact result returned unchanged)."""
    s, e = two_sum(a, b)
    if math.isinf(s):
        if math.isinf(a) or math.isinf(b) or s > 0.0:
            return s
        return -MAX
    if e <= 0.0:
        return s
    return up(s)


@_jit(_F_FF)
def sub_down(a, b):
    """Lower bound of ``a - b``."""
    return add_down(a, -b)


@_jit(_F_FF)
def sub_up(a, b):
    """Upper bound of ``a - b``."""
    return add_up(a, -b)


# Multiplication
@numba.njit(types.int64(F8, F8), cache=True, error_model="numpy")
def _mul_side(a, b):
    """Where the exact ``a b`` lies against ``fl(a b)``: 0 exact, 1 above, -1 below, 2 unknown."""
    p, e = two_prod(a, b)
    if not _eft_ok(p):
        return 2
    if e > 0.0:
        return 1
    if e < 0.0:
        return -1
    return 0


@_jit(_F_FF)
def mul_down(a, b):
    """Lower bound of ``a b``; ``0 * inf = 0``."""
    if a == 0.0 or b == 0.0:
        return 0.0
    p = a * b
    if math.isinf(p):
        if math.isinf(a) or math.isinf(b) or p < 0.0:
            return p
        return MAX
    if p == 0.0:                         # underflow of a non-zero product
        return 0.0 if (a > 0.0) == (b > 0.0) else -TINY
    side = _mul_side(a, b)
    if side == 0 or side == 1:
        return p
    return down(p)


@_jit(_F_FF)
def mul_up(a, b):
    """Upper bound of ``a b``; ``0 * inf = 0``."""
    if a == 0.0 or b == 0.0:
        return 0.0
    p = a * b
    if math.isinf(p):
        if math.isinf(a) or math.isinf(b) or p > 0.0:
            return p
        return -MAX
    if p == 0.0:
        return TINY if (a > 0.0) == (b > 0.0) else 0.0
    side = _mul_side(a, b)
    if side == 0 or side == -1:
        return p
    return up(p)


# Division
@numba.njit(types.int64(F8, F8, F8), cache=True, error_model="numpy")
def _div_side(a, b, q):
    """Where the exact ``a / b`` lies against ``q = fl(a / b)``: 0, 1, -1, or 2 (unknown)."""
    p, e = two_prod(q, b)
    if not _eft_ok(p):
        return 2
    r = (a - p) - e                      # sign of the exact remainder a - q b
    if r == 0.0:
        return 0
    return 1 if (r > 0.0) == (b > 0.0) else -1


@_jit(_F_FF)
def div_down(a, b):
    """Lower bound of ``a / b`` (``b != 0``; an infinite operand gives the exact limit)."""
    q = a / b
    if math.isinf(a) or math.isinf(b) or a == 0.0 or q != q:
        return q
    if math.isinf(q):
        return q if q < 0.0 else MAX
    if q == 0.0:
        return 0.0 if (a > 0.0) == (b > 0.0) else -TINY
    side = _div_side(a, b, q)
    if side == 0 or side == 1:
        return q
    return down(q)


@_jit(_F_FF)
def div_up(a, b):
    """Upper bound of ``a / b`` (``b != 0``; an infinite operand gives the exact limit)."""
    q = a / b
    if math.isinf(a) or math.isinf(b) or a == 0.0 or q != q:
        return q
    if math.isinf(q):
        return q if q > 0.0 else -MAX
    if q == 0.0:
        return TINY if (a > 0.0) == (b > 0.0) else 0.0
    side = _div_side(a, b, q)
    if side == 0 or side == -1:
        return q
    return up(q)


# Square root
@numba.njit(types.int64(F8, F8), cache=True, error_model="numpy")
def _sqrt_side(x, s):
    p, e = two_prod(s, s)
    if not _eft_ok(p):
        return 2
    r = (x - p) - e
    if r == 0.0:
        return 0
    return 1 if r > 0.0 else -1


@_jit(_F_F)
def sqrt_down(x):
    """Lower bound of ``sqrt(x)`` for ``x >= 0``."""
    s = math.sqrt(x)
    if x == 0.0 or math.isinf(x) or s != s:
        return s
    side = _sqrt_side(x, s)
    if side == 0 or side == 1:
        return s
    return down(s)


@_jit(_F_F)
def sqrt_up(x):
    """Upper bound of ``sqrt(x)`` for ``x >= 0``."""
    s = math.sqrt(x)
    if x == 0.0 or math.isinf(x) or s != s:
        return s
    side = _sqrt_side(x, s)
    if side == 0 or side == -1:
        return s
    return up(s)


# Reduction modulo pi/2 (for the extrema of sin, cos and tan)
@numba.njit(types.Tuple((F8, F8, F8))(F8), cache=True, error_model="numpy")
def reduce_pio2(x):
    """``(k, r_lo, r_hi)`` with ``x - k pi/2`` in ``[r_lo, r_hi]``, ``k`` the nearest integer.

    ``k`` is an integer-valued float with ``|x - k pi/2| <= pi/4 + tiny``. The enclosure is
    accurate to about ``|k| 2**-106 + ulp(r)`` for finite ``|x| <= REDUCE_MAX``; beyond that
    the result is ``(nan, -inf, inf)`` (unknown).
    """
    if not abs(x) <= REDUCE_MAX:
        return NAN, -INF, INF
    k = np.floor(x * TWO_OVER_PI + 0.5)
    if k == 0.0:
        return 0.0, x, x
    # k pi/2 = p + e + k T exactly, T the tail of pi/2 beyond PIO2_H
    p, e = two_prod(k, PIO2_H)
    d_lo = sub_down(x, p)                # exact (Sterbenz) in all but the extreme case
    d_hi = sub_up(x, p)
    if k > 0.0:
        kt_lo = mul_down(k, PIO2_T_LO)
        kt_hi = mul_up(k, PIO2_T_HI)
    else:
        kt_lo = mul_down(k, PIO2_T_HI)
        kt_hi = mul_up(k, PIO2_T_LO)
    r_lo = sub_down(sub_down(d_lo, e), kt_hi)
    r_hi = sub_up(sub_up(d_hi, e), kt_lo)
    return k, r_lo, r_hi


# Directed elementary functions (libm widened, exact points, real ranges)
@_jit(_F_F)
def exp_down(x):
    """Lower bound of ``exp(x)``."""
    if x == 0.0:
        return 1.0
    if x == -INF:
        return 0.0
    y = libm_down(math.exp(x), ULPS_LIBM)
    if x > 0.0:
        return max(y, 1.0)
    return max(y, 0.0, add_down(1.0, x))  # exp(x) >= 1 + x


@_jit(_F_F)
def exp_up(x):
    """Upper bound of ``exp(x)``."""
    if x == 0.0:
        return 1.0
    if x == -INF:
        return 0.0
    if x == INF:
        return INF
    y = libm_up(math.exp(x), ULPS_LIBM)
    if x < 0.0:
        return min(y, 1.0)
    return y


@_jit(_F_F)
def log_down(x):
    """Lower bound of ``log(x)`` for ``x >= 0`` (``log(0) = -inf``)."""
    if x == 1.0:
        return 0.0
    if x == 0.0:
        return -INF
    if x == INF:
        return MAX
    y = libm_down(math.log(x), ULPS_LIBM)
    y = max(y, sub_down(1.0, div_up(1.0, x)))   # log(x) >= 1 - 1/x
    if x > 1.0:
        return max(y, 0.0)
    return y


@_jit(_F_F)
def log_up(x):
    """Upper bound of ``log(x)`` for ``x >= 0``."""
    if x == 1.0:
        return 0.0
    if x == 0.0:
        return -INF
    if x == INF:
        return INF
    y = libm_up(math.log(x), ULPS_LIBM)
    y = min(y, sub_up(x, 1.0))                   # log(x) <= x - 1
    if x < 1.0:
        return min(y, 0.0)
    return y


@_jit(_F_F)
def sin_down(x):
    """Lower bound of ``sin(x)`` (finite ``x``)."""
    if x == 0.0:
        return 0.0
    y = max(libm_down(math.sin(x), ULPS_LIBM), -1.0)
    if x < 0.0:
        return max(y, x)                          # sin(x) >= x for x <= 0
    return y


@_jit(_F_F)
def sin_up(x):
    """Upper bound of ``sin(x)`` (finite ``x``)."""
    if x == 0.0:
        return 0.0
    y = min(libm_up(math.sin(x), ULPS_LIBM), 1.0)
    if x > 0.0:
        return min(y, x)                          # sin(x) <= x for x >= 0
    return y


@_jit(_F_F)
def cos_down(x):
    """Lower bound of ``cos(x)`` (finite ``x``)."""
    if abs(x) < 2.0**-26:                         # cos(x) > 1 - 2**-53
        return 1.0 if x == 0.0 else _ONE_DOWN
    return max(libm_down(math.cos(x), ULPS_LIBM), -1.0)


@_jit(_F_F)
def cos_up(x):
    """Upper bound of ``cos(x)`` (finite ``x``)."""
    if x == 0.0:
        return 1.0
    return min(libm_up(math.cos(x), ULPS_LIBM), 1.0)


@_jit(_F_F)
def tan_down(x):
    """Lower bound of ``tan(x)`` (finite ``x``, not a pole)."""
    if x == 0.0:
        return 0.0
    y = libm_down(math.tan(x), ULPS_LIBM)
    if 0.0 < x < 1.5:
        return max(y, x)                          # tan(x) >= x on [0, pi/2)
    return y


@_jit(_F_F)
def tan_up(x):
    """Upper bound of ``tan(x)`` (finite ``x``, not a pole)."""
    if x == 0.0:
        return 0.0
    y = libm_up(math.tan(x), ULPS_LIBM)
    if -1.5 < x < 0.0:
        return min(y, x)
    return y


@_jit(_F_F)
def asin_down(x):
    """Lower bound of ``asin(x)`` for ``x`` in [-1, 1]."""
    if x == 0.0:
        return 0.0
    if x == 1.0:
        return PIO2_LO
    if x == -1.0:
        return -PIO2_HI
    y = max(libm_down(math.asin(x), ULPS_LIBM), -PIO2_HI)
    if x > 0.0:
        return max(y, x)                          # asin(x) >= x for x >= 0
    return y


@_jit(_F_F)
def asin_up(x):
    """Upper bound of ``asin(x)`` for ``x`` in [-1, 1]."""
    if x == 0.0:
        return 0.0
    if x == 1.0:
        return PIO2_HI
    if x == -1.0:
        return -PIO2_LO
    y = min(libm_up(math.asin(x), ULPS_LIBM), PIO2_HI)
    if x < 0.0:
        return min(y, x)
    return y


@_jit(_F_F)
def acos_down(x):
    """Lower bound of ``acos(x)`` for ``x`` in [-1, 1]."""
    if x == 1.0:
        return 0.0
    if x == 0.0:
        return PIO2_LO
    if x == -1.0:
        return PI_LO
    return max(libm_down(math.acos(x), ULPS_LIBM), 0.0)


@_jit(_F_F)
def acos_up(x):
    """Upper bound of ``acos(x)`` for ``x`` in [-1, 1]."""
    if x == 1.0:
        return 0.0
    if x == 0.0:
        return PIO2_HI
    if x == -1.0:
        return PI_HI
    return min(libm_up(math.acos(x), ULPS_LIBM), PI_HI)


@_jit(_F_F)
def atan_down(x):
    """Lower bound of ``atan(x)`` (``atan(-inf) = -pi/2``)."""
    if x == 0.0:
        return 0.0
    if x == INF:
        return PIO2_LO
    y = max(libm_down(math.atan(x), ULPS_LIBM), -PIO2_HI)
    if x < 0.0:
        return max(y, x)                          # atan(x) >= x for x <= 0
    return y


@_jit(_F_F)
def atan_up(x):
    """Upper bound of ``atan(x)``."""
    if x == 0.0:
        return 0.0
    if x == -INF:
        return -PIO2_LO
    y = min(libm_up(math.atan(x), ULPS_LIBM), PIO2_HI)
    if x > 0.0:
        return min(y, x)
    return y


@_jit(_FF_FF)
def _atan2_exact(y, x):
    """``(kind, sign)`` of an exactly known ``atan2(y, x)``: kind 1 is 0, 2 is +-pi/2, 3 is +-pi.

    Kind 0: not special. ``y = -0`` counts as 0 (a bound is a real number), so ``atan2(0, x)``
    is pi for ``x < 0``. Limits: ``atan2(y, -inf) = +-pi``, ``atan2(+-inf, x) = +-pi/2``.
    """
    if y == 0.0:
        return (1.0, 1.0) if x > 0.0 else (3.0, 1.0)
    sgn = 1.0 if y > 0.0 else -1.0
    if x == -INF:
        return 3.0, sgn
    if x == 0.0 or (math.isinf(y) and not math.isinf(x)):
        return 2.0, sgn
    return 0.0, sgn


@_jit(_F_FF)
def atan2_down(y, x):
    """Lower bound of ``atan2(y, x)`` for ``(y, x) != (0, 0)``."""
    kind, sgn = _atan2_exact(y, x)
    if kind == 1.0:
        return 0.0
    if kind == 2.0:
        return PIO2_LO if sgn > 0.0 else -PIO2_HI
    if kind == 3.0:
        return PI_LO if sgn > 0.0 else -PI_HI
    t = max(libm_down(math.atan2(y, x), ULPS_LIBM), -PI_HI)
    if y > 0.0:
        t = max(t, 0.0)
    if x > 0.0:
        t = max(t, -PIO2_HI)
    return t


@_jit(_F_FF)
def atan2_up(y, x):
    """Upper bound of ``atan2(y, x)`` for ``(y, x) != (0, 0)``."""
    kind, sgn = _atan2_exact(y, x)
    if kind == 1.0:
        return 0.0
    if kind == 2.0:
        return PIO2_HI if sgn > 0.0 else -PIO2_LO
    if kind == 3.0:
        return PI_HI if sgn > 0.0 else -PI_LO
    t = min(libm_up(math.atan2(y, x), ULPS_LIBM), PI_HI)
    if y < 0.0:
        t = min(t, 0.0)
    if x > 0.0:
        t = min(t, PIO2_HI)
    return t


@_jit(_F_F)
def sinh_down(x):
    """Lower bound of ``sinh(x)``."""
    if x == 0.0 or math.isinf(x):
        return x
    y = libm_down(math.sinh(x), ULPS_HYPERBOLIC)
    if x > 0.0:
        return max(y, x)                          # sinh(x) >= x for x >= 0
    return y


@_jit(_F_F)
def sinh_up(x):
    """Upper bound of ``sinh(x)``."""
    if x == 0.0 or math.isinf(x):
        return x
    y = libm_up(math.sinh(x), ULPS_HYPERBOLIC)
    if x < 0.0:
        return min(y, x)
    return y


@_jit(_F_F)
def cosh_down(x):
    """Lower bound of ``cosh(x)``."""
    if math.isinf(x):
        return INF
    return max(libm_down(math.cosh(x), ULPS_HYPERBOLIC), 1.0)


@_jit(_F_F)
def cosh_up(x):
    """Upper bound of ``cosh(x)``."""
    if x == 0.0:
        return 1.0
    if abs(x) < 2.0**-26:                         # cosh(x) < 1 + 2**-52
        return _ONE_UP
    return libm_up(math.cosh(x), ULPS_HYPERBOLIC)


@_jit(_F_F)
def tanh_down(x):
    """Lower bound of ``tanh(x)``."""
    if x == 0.0:
        return 0.0
    if x == -INF:
        return -1.0
    y = max(libm_down(math.tanh(x), ULPS_HYPERBOLIC), -1.0)
    if x < 0.0:
        return max(y, x)                          # tanh(x) >= x for x <= 0
    return y


@_jit(_F_F)
def tanh_up(x):
    """Upper bound of ``tanh(x)``."""
    if x == 0.0:
        return 0.0
    if x == INF:
        return 1.0
    y = min(libm_up(math.tanh(x), ULPS_HYPERBOLIC), 1.0)
    if x > 0.0:
        return min(y, x)
    return y


# Powers
@_jit(_F_FI)
def _sqpow_down(x, m):
    """Lower bound of ``x**m`` for ``x >= 0``, ``m >= 0``, by binary powering."""
    r = 1.0
    b = x
    while m > 0:
        if m & 1:
            r = mul_down(r, b)
        m >>= 1
        if m > 0:
            b = mul_down(b, b)
    return r


@_jit(_F_FI)
def _sqpow_up(x, m):
    """Upper bound of ``x**m`` for ``x >= 0``, ``m >= 0``, by binary powering."""
    r = 1.0
    b = x
    while m > 0:
        if m & 1:
            r = mul_up(r, b)
        m >>= 1
        if m > 0:
            b = mul_up(b, b)
    return r


@_jit(_F_FI)
def pown_down(x, n):
    """Lower bound of ``x**n`` for ``x >= 0`` and an integer ``n`` (``0**-1 = inf``).

    The better of binary powering with directed products (exact whenever the power is) and
    libm ``pow`` widened by ``ULPS_LIBM``.
    """
    if n == 0 or x == 1.0:
        return 1.0
    if n > 0:
        y = _sqpow_down(x, n)
    else:
        if x == 0.0:
            return INF
        y = div_down(1.0, mul_up(_sqpow_up(x, -(n + 1)), x))
    if abs(n) <= 2**53 and not math.isinf(x):
        y = max(y, libm_down(math.pow(x, float(n)), ULPS_LIBM))
    return max(y, 0.0)


@_jit(_F_FI)
def pown_up(x, n):
    """Upper bound of ``x**n`` for ``x >= 0`` and an integer ``n`` (``0**-1 = inf``)."""
    if n == 0 or x == 1.0:
        return 1.0
    if n > 0:
        y = _sqpow_up(x, n)
    else:
        if x == 0.0:
            return INF
        y = div_up(1.0, mul_down(_sqpow_down(x, -(n + 1)), x))
    if abs(n) <= 2**53 and not math.isinf(x) and not math.isinf(y):
        y = min(y, libm_up(math.pow(x, float(n)), ULPS_LIBM))
    return y


@_jit(_F_FF)
def pow_down(x, y):
    """Lower bound of ``x**y`` for ``x >= 0``, with the limits ``0**0 = inf**0 = 1``."""
    if y == 0.0 or x == 1.0:
        return 1.0
    if x == 0.0 or math.isinf(x):
        return 0.0 if (y > 0.0) == (x == 0.0) else INF   # exact limits
    if math.isinf(y):
        return math.pow(x, y)                     # 0 or inf, exact
    if y == 0.5:
        return sqrt_down(x)
    if y == np.floor(y) and abs(y) <= 2.0**53:
        return pown_down(x, int(y))
    p = max(libm_down(math.pow(x, y), ULPS_LIBM), 0.0)
    if (x > 1.0) == (y > 0.0):
        return max(p, 1.0)                        # x**y >= 1
    return p


@_jit(_F_FF)
def pow_up(x, y):
    """Upper bound of ``x**y`` for ``x >= 0``, with the limits ``0**0 = inf**0 = 1``."""
    if y == 0.0 or x == 1.0:
        return 1.0
    if x == 0.0 or math.isinf(x):
        return 0.0 if (y > 0.0) == (x == 0.0) else INF
    if math.isinf(y):
        return math.pow(x, y)
    if y == 0.5:
        return sqrt_up(x)
    if y == np.floor(y) and abs(y) <= 2.0**53:
        return pown_up(x, int(y))
    p = libm_up(math.pow(x, y), ULPS_LIBM)
    if (x > 1.0) != (y > 0.0):
        return min(p, 1.0)                        # x**y <= 1
    return p
