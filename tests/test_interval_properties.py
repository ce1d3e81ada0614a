"""Property tests of the interval operations (Sect. 3.1): each result encloses the exact value.

As pbrt's interval tests (``src/pbrt/util/math_test.cpp``), every endpoint is two times in three
a special value — 0, +-1, multiples of pi/2 rounded both ways, huge, tiny and subnormal numbers,
infinities, the thresholds where :mod:`core.rounding` changes method — and otherwise a random
double.  Points are then drawn inside the interval(s), endpoints and critical points included,
and the exact value of the function there, computed by mpmath from the exact doubles, must lie
in the result whenever the point is in the function's domain (IEEE 1788 set-based semantics).
The result must be empty exactly when no point of the arguments is in the domain.

The reference is decided, not just approximated (:func:`_encloses`): mpmath's value at 200 bits
carries a relative error far below ``2**-176``; a value that close to a bound is computed again
at 4000 bits, which separates the true value of an inexact result from any double (even
``sin(5e-324)`` or ``1e300 + 5e-324``), and an exact result is then exact.

``PARATRACE_PROPERTY_EXAMPLES`` sets the examples per operation (default 200; pbrt runs a
million trials, which ``PARATRACE_PROPERTY_EXAMPLES=100000`` approaches as a soak test).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import mpmath
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from paratrace.core import interval as iv
from paratrace.core.ops import INTERVAL
from paratrace.core.rounding import MAX, REDUCE_MAX, TINY

INF = math.inf
NAN = math.nan

#: Examples per operation.
EXAMPLES = int(os.environ.get("PARATRACE_PROPERTY_EXAMPLES", "200"))
PROPERTY = settings(max_examples=EXAMPLES, deadline=None, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

#: Precisions (bits) of the reference: a first one, and one that decides the close calls.
PRECISIONS = (200, 4000)
#: Bits of margin kept below each precision for mpmath's own error.
GUARD_BITS = 24


# Special endpoints
@functools.cache
def _bracket(k: int) -> tuple[float, float]:
    """The doubles just below and just above ``k pi/2`` (equal only for ``k = 0``)."""
    with mpmath.workprec(400):
        x = k * mpmath.pi / 2
        d = float(x)
        below = d if mpmath.mpf(d) <= x else math.nextafter(d, -INF)
        above = d if mpmath.mpf(d) >= x else math.nextafter(d, INF)
    return below, above


def _around(x: float) -> list[float]:
    """``x`` and its two neighbouring doubles."""
    return [math.nextafter(x, -INF), x, math.nextafter(x, INF)]


_K_REDUCE = int(REDUCE_MAX / (math.pi / 2))
_PIO2_K = [*range(-8, 9), 25, -25, 1001, -1001, 2**20 + 1, -(2**30) - 3, 2**40 + 7,
           _K_REDUCE, _K_REDUCE + 1, -_K_REDUCE]
_POSITIVE = [
    0.5, 1.0, 2.0, 3.0, 10.0, 0.1, math.e, 1.5,               # tan's cheap bound ends at 1.5
    MAX, 1e300, 1e-300, TINY, 1e-310, 2.2250738585072014e-308,  # huge, tiny, subnormal
    2.0**995, 2.0**-1000, 2.0**-960, math.sqrt(MAX),          # error-free transformation range
    2.0**-26, 709.782712893384, 745.1332191019412, 710.4758600739439,  # exp/cosh over-/underflow
    REDUCE_MAX, 2.0**53, 1e17,
]
SPECIALS: list[float] = sorted({
    0.0, -0.0, INF, -INF,
    *(s * y for x in _POSITIVE for y in _around(x) for s in (1.0, -1.0)),
    *(b for k in _PIO2_K for b in _bracket(k)),
})
_RANDOM = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                    st.floats(-10.0, 10.0))


@st.composite
def endpoints(draw) -> float:
    """A bound: two times in three a special value, else a random double."""
    if draw(st.integers(0, 2)) < 2:
        return draw(st.sampled_from(SPECIALS))
    return draw(_RANDOM)


@st.composite
def intervals(draw) -> tuple[float, float]:
    """A non-empty interval ``(lo, hi)``, degenerate one time in six; never ``[inf, inf]``."""
    a = draw(endpoints())
    b = a if draw(st.integers(0, 5)) == 0 else draw(endpoints())
    lo, hi = min(a, b), max(a, b)
    if lo == INF:
        lo = MAX
    if hi == -INF:
        hi = -MAX
    return lo, hi


# Points of an interval
def _trig_critical(lo: float, hi: float) -> list[float]:
    """The doubles around the ``k pi/2`` next to each endpoint (extrema and poles of sin, cos,
    tan), where the quadrant decision of :func:`core.interval_elementary._critical_range` is
    closest."""
    out = []
    for e in (lo, hi):
        if abs(e) <= 2.0**50:
            k0 = round(e / (math.pi / 2))
            for k in (k0 - 1, k0, k0 + 1):
                out.extend(_bracket(k))
    return out


def _no_critical(lo: float, hi: float) -> list[float]:
    return []


@st.composite
def points(draw, box: tuple[float, float], critical=_no_critical) -> list[float]:
    """Points of ``box``: its finite endpoints (``+-MAX`` for an infinite one), 0 and +-1,
    the ``critical`` points, a special value and a random double inside."""
    lo, hi = box
    flo, fhi = max(lo, -MAX), min(hi, MAX)
    pts = {flo, fhi}
    pts.update(x for x in (0.0, 1.0, -1.0, *critical(lo, hi)) if lo <= x <= hi)
    inside = [s for s in SPECIALS if flo <= s <= fhi]
    if inside:
        pts.add(draw(st.sampled_from(inside)))
    if flo < fhi:
        pts.add(draw(st.floats(flo, fhi)))
    return sorted(pts)


# The reference
def _encloses(lo: float, hi: float, f: Callable, args) -> tuple[bool, object]:
    """Whether ``[lo, hi]`` holds the exact ``f(*args)``; also the reference value.

    ``f`` is evaluated by mpmath on the exact doubles ``args``.  At each precision of
    :data:`PRECISIONS` the value is trusted to ``2**-(prec - GUARD_BITS)`` relative: farther
    from a bound than that decides; otherwise the next precision is tried, and the last one
    decides on its value alone (an exact result is exact there).
    """
    for prec in PRECISIONS:
        with mpmath.workprec(prec):
            y = f(*(mpmath.mpf(a) for a in args))
            tol = abs(y) * mpmath.ldexp(1, GUARD_BITS - prec)
            if y + tol < lo or y - tol > hi:
                return False, y
            if lo <= y - tol and y + tol <= hi:
                return True, y
    return bool(lo <= y <= hi), y


# The operations
def _total(*boxes) -> bool:
    return True


def _all_points(*pts) -> bool:
    return True


@dataclass(frozen=True)
class Op:
    """One interval operation and what it must enclose.

    ``exact`` is its real function on mpmath numbers; ``defined`` tells whether a point (of
    doubles) lies in the domain; ``meets_domain`` whether some point of the argument boxes
    does (the result is empty exactly when it does not).
    """

    name: str
    arity: int
    exact: Callable
    defined: Callable = _all_points
    meets_domain: Callable = _total
    critical: Callable = _no_critical

    def __str__(self) -> str:
        return self.name


def _nonzero(box) -> bool:
    return not (box[0] == 0.0 and box[1] == 0.0)


OPS = [
    Op("ipos", 1, lambda a: +a),
    Op("ineg", 1, lambda a: -a),
    Op("iadd", 2, lambda a, b: a + b),
    Op("isub", 2, lambda a, b: a - b),
    Op("imul", 2, lambda a, b: a * b),
    Op("idiv", 2, lambda a, b: a / b, lambda a, b: b != 0.0, lambda a, b: _nonzero(b)),
    Op("irecip", 1, lambda a: 1 / a, lambda a: a != 0.0, _nonzero),
    Op("isqr", 1, lambda a: a * a),
    Op("isqrt", 1, mpmath.sqrt, lambda a: a >= 0.0, lambda a: a[1] >= 0.0),
    Op("iexp", 1, mpmath.exp),
    Op("ilog", 1, mpmath.log, lambda a: a > 0.0, lambda a: a[1] > 0.0),
    Op("isin", 1, mpmath.sin, critical=_trig_critical),
    Op("icos", 1, mpmath.cos, critical=_trig_critical),
    Op("itan", 1, mpmath.tan, critical=_trig_critical),   # no double is a pole
    Op("iasin", 1, mpmath.asin, lambda a: -1.0 <= a <= 1.0,
       lambda a: a[1] >= -1.0 and a[0] <= 1.0),
    Op("iacos", 1, mpmath.acos, lambda a: -1.0 <= a <= 1.0,
       lambda a: a[1] >= -1.0 and a[0] <= 1.0),
    Op("iatan", 1, mpmath.atan),
    Op("iatan2", 2, mpmath.atan2, lambda y, x: y != 0.0 or x != 0.0,
       lambda y, x: _nonzero(y) or _nonzero(x)),
    Op("isinh", 1, mpmath.sinh),
    Op("icosh", 1, mpmath.cosh),
    Op("itanh", 1, mpmath.tanh),
    Op("iabs", 1, abs),
    Op("isign", 1, mpmath.sign),
    Op("imin", 2, min),
    Op("imax", 2, max),
    # IEEE 1788 pow: x > 0, or x = 0 and y > 0
    Op("ipow", 2, mpmath.power, lambda x, y: x > 0.0 or (x == 0.0 and y > 0.0),
       lambda x, y: x[1] > 0.0 or (x[1] == 0.0 and y[1] > 0.0)),
]

#: Exponents of pown, by kind.
POWN_EXPONENTS = {
    "zero": st.just(0),
    "positive-even": st.one_of(st.sampled_from([2, 4, 64, 1000, 2**30]),
                               st.integers(1, 20).map(lambda k: 2 * k)),
    "positive-odd": st.one_of(st.sampled_from([1, 3, 5, 63, 1001, 2**31 - 1]),
                              st.integers(0, 20).map(lambda k: 2 * k + 1)),
    "negative-even": st.one_of(st.sampled_from([-2, -4, -64, -1000, -(2**30)]),
                               st.integers(1, 20).map(lambda k: -2 * k)),
    "negative-odd": st.one_of(st.sampled_from([-1, -3, -5, -63, -1001, -(2**31) + 1]),
                              st.integers(0, 20).map(lambda k: -2 * k - 1)),
}


def _check(name, fn, boxes, pts, exact, defined, meets_domain):
    """Assert the result of ``fn`` on ``boxes`` encloses ``exact`` at every defined point."""
    flat = [b for box in boxes for b in box]
    lo, hi = fn(*flat)
    empty = bool(iv.is_empty(lo, hi))
    meets = meets_domain(*boxes)
    assert empty != meets, (f"{name}{tuple(boxes)} = {(lo, hi)}: expected "
                            f"{'a non-empty result' if meets else 'empty'}")
    grid = [()]
    for p in pts:
        grid = [g + (x,) for g in grid for x in p]
    for point in grid:
        if not defined(*point):
            continue
        ok, y = _encloses(lo, hi, exact, point)
        assert ok, (f"{name}{tuple(boxes)} = {(lo, hi)} misses {name[1:]}{point} = "
                    f"{mpmath.nstr(y, 30)}")


@pytest.mark.parametrize("op", OPS, ids=str)
@PROPERTY
@given(data=st.data())
def test_interval_result_encloses_exact_value_at_sampled_points(op, data):
    boxes = [data.draw(intervals(), label=f"box {k}") for k in range(op.arity)]
    pts = [data.draw(points(b, op.critical), label=f"points {k}") for k, b in enumerate(boxes)]
    _check(op.name, getattr(iv, op.name), boxes, pts, op.exact, op.defined, op.meets_domain)


@pytest.mark.parametrize("kind", list(POWN_EXPONENTS))
@PROPERTY
@given(data=st.data())
def test_pown_encloses_exact_power_at_sampled_points(kind, data):
    n = data.draw(POWN_EXPONENTS[kind], label="n")
    box = data.draw(intervals(), label="box")
    pts = data.draw(points(box), label="points")

    def fn(lo, hi):
        return iv.ipown(lo, hi, n)

    def exact(a):
        return a**n

    def defined(a):
        return n >= 0 or a != 0.0

    def meets_domain(a):
        return n >= 0 or _nonzero(a)

    _check(f"ipown_{n}", fn, [box], [pts], exact, defined, meets_domain)


@pytest.mark.parametrize("name", ["imin_d", "imax_d"])
@PROPERTY
@given(data=st.data())
def test_min_max_derivative_holds_the_derivative_of_the_selected_operand(name, data):
    """``min_d(a, b, da, db)`` holds ``da`` where some ``a < b`` (``a > b`` for max), ``db``
    where some ``b < a``, and both where ``a = b`` (the one-sided derivatives at a tie)."""
    a, b, da, db = (data.draw(intervals(), label=k) for k in ("a", "b", "da", "db"))
    shared = (max(a[0], b[0]), min(a[1], b[1]))          # where a tie is possible
    pa = data.draw(points(a), label="points a")
    pb = data.draw(points(b), label="points b")
    if shared[0] <= shared[1]:
        tie = data.draw(points(shared), label="tie")
        pa, pb = pa + tie, pb + tie
    lo, hi = getattr(iv, name)(*a, *b, *da, *db)
    wins_a = (lambda x, y: x < y) if name == "imin_d" else (lambda x, y: x > y)
    for x in pa:
        for y in pb:
            selected = [da, db] if x == y else [da] if wins_a(x, y) else [db]
            for d in selected:
                assert lo <= d[0] and d[1] <= hi, (
                    f"{name}{(a, b, da, db)} = {(lo, hi)} misses {d} at a = {x}, b = {y}")


# Set-based results at the domain edges (IEEE 1788), as the docstrings promise
PIO2 = _bracket(1)                   # math.pi / 2 < pi/2 < its successor
PI = _bracket(2)
EXACT, CONTAINS = True, False


@pytest.mark.parametrize(("name", "args", "want", "exact"), [
    ("isqrt", (-1.0, 4.0), (0.0, 2.0), EXACT),
    ("isqrt", (-INF, 0.0), (0.0, 0.0), EXACT),
    ("isqrt", (-2.0, -1.0), None, EXACT),
    ("ilog", (0.0, 1.0), (-INF, 0.0), EXACT),
    ("ilog", (-1.0, 0.0), None, EXACT),
    ("iasin", (-2.0, 2.0), (-PIO2[1], PIO2[1]), CONTAINS),
    ("iasin", (1.0, 2.0), PIO2, CONTAINS),
    ("iasin", (math.nextafter(1.0, INF), 2.0), None, EXACT),
    ("iacos", (0.5, 3.0), (0.0, 1.0471975511965979), CONTAINS),
    ("iacos", (-3.0, -1.0), PI, CONTAINS),
    ("idiv", (1.0, 2.0, 0.0, 1.0), (1.0, INF), EXACT),
    ("idiv", (1.0, 2.0, -1.0, 0.0), (-INF, -1.0), EXACT),
    ("idiv", (1.0, 2.0, 0.0, 0.0), None, EXACT),
    ("idiv", (0.0, 0.0, -1.0, 1.0), (0.0, 0.0), EXACT),
    ("idiv", (-1.0, 1.0, -1.0, 1.0), (-INF, INF), EXACT),
    ("irecip", (0.0, 0.0), None, EXACT),
    ("irecip", (0.0, 2.0), (0.5, INF), EXACT),
    ("imul", (0.0, 0.0, -INF, INF), (0.0, 0.0), EXACT),
    ("ipow", (0.0, 0.0, 1.0, 2.0), (0.0, 0.0), EXACT),
    ("ipow", (0.0, 0.0, -1.0, 0.0), None, EXACT),
    ("ipow", (-2.0, -1.0, 0.5, 0.5), None, EXACT),
    ("ipow", (-1.0, 4.0, 0.5, 0.5), (0.0, 2.0), EXACT),
    ("iatan2", (0.0, 0.0, 0.0, 0.0), None, EXACT),
    ("iatan2", (0.0, 0.0, -1.0, 0.0), PI, CONTAINS),
    ("iatan2", (-1.0, 1.0, -1.0, 0.0), (-PI[1], PI[1]), CONTAINS),
    ("isin", (0.0, INF), (-1.0, 1.0), EXACT),
    ("itan", (1.0, 2.0), (-INF, INF), EXACT),
])
def test_set_based_results_at_domain_edges(name, args, want, exact):
    res = getattr(iv, name)(*args)
    if want is None:
        assert iv.is_empty(*res), f"{name}{args} = {res}, expected empty"
    elif exact:
        assert res == want, f"{name}{args} = {res}, expected {want}"
    else:
        assert res[0] <= want[0] and want[1] <= res[1], f"{name}{args} = {res} misses {want}"


@pytest.mark.parametrize(("name", "args", "exact"), [
    # products within 2**-26 of overflow: Dekker's a_hi * b_hi overflowed, the rounding side
    # came out wrong and the bound missed the result by one ulp
    ("idiv", (1.7976931214684587e308, -281474976710656.06), lambda a, b: a / b),
    ("isqrt", (1.797693108074601e308,), mpmath.sqrt),
    ("imul", (1.6160295003232674e290, 1.1124135616613864e18), lambda a, b: a * b),
], ids=["div", "sqrt", "mul"])
def test_results_near_overflow_are_rounded_outward(name, args, exact):
    lo, hi = getattr(iv, name)(*(x for a in args for x in (a, a)))
    ok, y = _encloses(lo, hi, exact, args)
    assert ok, f"{name}{args} = {(lo, hi)} misses {mpmath.nstr(y, 30)}"


@pytest.mark.parametrize(("name", "n_args"), [
    (op.name, op.arity) for op in OPS] + [("imin_d", 4), ("imax_d", 4), ("ipown", 1)])
def test_empty_argument_gives_empty(name, n_args):
    fn = getattr(iv, name)
    extra = (3,) if name == "ipown" else ()
    for k in range(n_args):
        args = [(1.0, 2.0)] * n_args
        args[k] = iv.EMPTY
        assert iv.is_empty(*fn(*(b for a in args for b in a), *extra))


def test_empty_is_a_nan_pair():
    assert math.isnan(iv.EMPTY[0]) and math.isnan(iv.EMPTY[1])
    assert iv.is_empty(*iv.EMPTY) and iv.is_empty(2.0, 1.0) and not iv.is_empty(1.0, 1.0)
    assert iv.ihull(*iv.EMPTY, 1.0, 2.0) == (1.0, 2.0)
    assert iv.is_empty(*iv.iintersect(0.0, 1.0, 2.0, 3.0))


def test_every_interval_operation_of_the_formula_language_is_tested():
    tested = {op.name for op in OPS} | {"ipown", "imin_d", "imax_d"}
    assert set(INTERVAL.values()) <= tested
