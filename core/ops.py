"""The operations of the formula language: one table, used by every back end.

Each graph operation (see :class:`core.expr.Node`) has

* a real (point) form, as numba source for the point kernels and as a Python function for
  constant folding;
* an interval form: the name of its outward-rounded function in :mod:`core.interval`
  (Eqs. (3.3)–(3.5) of Barth, Lieger and Schindler 1994);
* where the operation has a restricted or discontinuous domain, a *domain test* on the
  interval arguments.  The test is true when some point of the box lies outside the domain
  (or on a discontinuity): then the set-based result still encloses every value that is
  defined, but the mean value form of Eq. (2.7) is not proven for the part, and the tree
  builder must not trust its parallelepiped (IEEE 1788 would drop the ``dac`` decoration).
"""

from __future__ import annotations

import math

#: Interval function of each operation in :mod:`core.interval` (``pown`` takes the exponent).
INTERVAL = {
    "neg": "ineg", "add": "iadd", "sub": "isub", "mul": "imul", "div": "idiv",
    "pown": "ipown", "pow": "ipow", "sqrt": "isqrt", "exp": "iexp", "log": "ilog",
    "sin": "isin", "cos": "icos", "tan": "itan", "asin": "iasin", "acos": "iacos",
    "atan": "iatan", "sinh": "isinh", "cosh": "icosh", "tanh": "itanh", "abs": "iabs",
    "atan2": "iatan2", "min": "imin", "max": "imax",
    "sign": "isign", "min_d": "imin_d", "max_d": "imax_d",
}

#: Real form of each operation as numba source; ``{0}``, ``{1}``… are the operands.
#: ``atan2`` adds 0.0 to y: a real 0 has no sign, so ``atan2(-0.0, -1)`` is pi, as in the
#: interval form, not the -pi of IEEE 754.
POINT = {
    "neg": "-{0}", "add": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}",
    "div": "{0} / {1}",
    # IEEE 1788 pow, as the interval form: x > 0, or x = 0 and y > 0 (C's pow(-8, 1) = -8)
    "pow": "({0} ** {1} if {0} > 0.0 or ({0} == 0.0 and {1} > 0.0) else math.nan)",
    "abs": "abs({0})",
    "atan2": "math.atan2({0} + 0.0, {1})", "min": "min({0}, {1})", "max": "max({0}, {1})",
    "sign": "(1.0 if {0} > 0.0 else (-1.0 if {0} < 0.0 else 0.0))",
    "min_d": "({2} if {0} <= {1} else {3})", "max_d": "({2} if {0} >= {1} else {3})",
    **{f: f"math.{f}({{0}})" for f in ("sqrt", "exp", "log", "sin", "cos", "tan", "asin",
                                       "acos", "atan", "sinh", "cosh", "tanh")},
}

#: Domain tests on the interval operands ``{0l} {0h} {1l} {1h}`` and result ``{rl} {rh}``.
DOMAIN = {
    "div": "{1l} <= 0.0 <= {1h}",
    "sqrt": "{0l} < 0.0",
    "log": "{0l} <= 0.0",
    "asin": "{0l} < -1.0 or {0h} > 1.0",
    "acos": "{0l} < -1.0 or {0h} > 1.0",
    "pow": "{0l} < 0.0 or ({0l} == 0.0 and {1l} <= 0.0)",
    # tan's set-based result is unbounded exactly when the box holds a pole
    "tan": "{rl} == -math.inf or {rh} == math.inf",
    # atan2 is undefined at the origin and jumps across the negative x axis
    "atan2": "{0l} <= 0.0 <= {0h} and {1l} <= 0.0",
}
#: Domain test of ``pown`` with a negative exponent (a pole at 0).
DOMAIN_POWN_NEGATIVE = "{0l} <= 0.0 <= {0h}"

#: Operations that carry an integer attribute (the exponent of ``pown``).
WITH_ATTR = frozenset({"pown"})


def point_pown(text: str, n: int) -> str:
    """Numba source of ``text ** n`` for an integer ``n``, as products when short."""
    if n == 0:
        return "1.0"
    if n == 2:
        return f"{text} * {text}"
    if n == 3:
        return f"{text} * {text} * {text}"
    if n == -1:
        return f"1.0 / {text}"
    if n < 0:  # numba's x ** -k raises ZeroDivisionError at 0, even with error_model="numpy"
        return f"1.0 / {text} ** {-n}"
    return f"{text} ** {n}"


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def _pow(a: float, b: float) -> float:
    if not (a > 0.0 or (a == 0.0 and b > 0.0)):
        return math.nan                  # IEEE 1788 pow, as the interval and point forms
    return a ** b


_PY = {
    "neg": lambda a: -a, "add": lambda a, b: a + b, "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b, "div": lambda a, b: a / b, "pow": _pow, "abs": abs,
    "atan2": math.atan2, "min": min, "max": max, "sign": _sign,
    **{f: getattr(math, f) for f in ("sqrt", "exp", "log", "sin", "cos", "tan", "asin",
                                     "acos", "atan", "sinh", "cosh", "tanh")},
}


def point_value(op: str, args: list[float], attr: int = 0) -> float:
    """Real value of ``op`` on doubles, with IEEE results where Python would raise."""
    try:
        if op == "pown":
            return float(args[0] ** attr) if attr >= 0 else 1.0 / float(args[0] ** -attr)
        return float(_PY[op](*args))
    except ZeroDivisionError:
        num = args[0] if op == "div" else 1.0
        return math.nan if num == 0 else math.copysign(math.inf, num)
    except OverflowError:
        return math.inf
    except ValueError:
        return math.nan


def interval_value(op: str, args: list[tuple[float, float]], attr: int = 0):
    """Interval value ``(lo, hi)`` of ``op`` through :mod:`core.interval`."""
    from . import interval

    fn = getattr(interval, INTERVAL[op])
    flat = [b for a in args for b in a]
    return fn(*flat, attr) if op in WITH_ATTR else fn(*flat)
