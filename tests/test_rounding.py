"""The steps of :mod:`core.rounding` against exact arithmetic.

``down``/``up`` find the neighbouring double with three operations (Rump, Zimmermann, Boldo and
Melquiond 2009) instead of ``nextafter``; ``two_prod`` takes the product's error from one fused
multiply-add. Both are checked on every binade and against exact rationals, and the directed
operations built on them must give the exact result where it is a double and otherwise the
nearest double on the outward side (0 ulp of excess, as the module promises).
"""

import math
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paratrace.core import rounding as r

#: Mantissas of each binade that are hardest for the step: its ends and its middle.
MANTISSAS = (1.0, 1.0 + 2.0**-52, 1.5, 2.0 - 2.0**-51, 2.0 - 2.0**-52)
#: |x| where ``down``/``up`` may go one double beyond the neighbour (near the smallest normal).
NEAR_UNDERFLOW = (2.0**-1024, 2.0**-1019)


def binade_doubles():
    for e in range(-1074, 1024):
        for m in MANTISSAS:
            try:
                x = math.ldexp(m, e)
            except OverflowError:
                continue
            if x != 0.0 and math.isfinite(x):
                yield x
                yield -x


def test_down_and_up_bound_the_neighbours_and_are_them_outside_the_underflow_band():
    wider = 0
    for x in [*binade_doubles(), 0.0, -0.0, r.MAX, -r.MAX, r.TINY, -r.TINY]:
        lo, hi = r.down(x), r.up(x)
        pred, succ = math.nextafter(x, -math.inf), math.nextafter(x, math.inf)
        assert lo <= pred and hi >= succ, x.hex()
        if not NEAR_UNDERFLOW[0] <= abs(x) <= NEAR_UNDERFLOW[1]:
            assert (lo, hi) == (pred, succ), x.hex()
        else:
            # never more than one double beyond
            assert lo >= math.nextafter(pred, -math.inf) and hi <= math.nextafter(succ, math.inf)
            wider += (lo != pred) + (hi != succ)
    assert wider > 0          # the band is where the algorithm is known to be wider


def test_down_and_up_at_infinities_and_nan():
    assert r.down(math.inf) == r.MAX and r.up(-math.inf) == -r.MAX
    assert r.down(-math.inf) == -math.inf and r.up(math.inf) == math.inf
    assert math.isnan(r.down(math.nan)) and math.isnan(r.up(math.nan))
    assert r.up(r.MAX) == math.inf and r.down(-r.MAX) == -math.inf


def test_libm_widening_steps_at_least_as_far_as_nextafter():
    for x in (1.0, 0.7, -3.5, 2.0**-1022, 1e300, -1e-310):
        lo, hi = x, x
        for _ in range(r.ULPS_LIBM):
            lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        assert r.libm_down(x, r.ULPS_LIBM) <= lo and r.libm_up(x, r.ULPS_LIBM) >= hi


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=3000, deadline=None)
@given(a=finite, b=finite)
def test_two_prod_is_exact_where_it_says_so(a, b):
    p, e = r.two_prod(a, b)
    assert p == a * b
    if math.isfinite(p) and abs(p) >= 2.0**-960:
        assert Fraction(a) * Fraction(b) == Fraction(p) + Fraction(e)


def _outward(lo, hi, exact):
    """The bounds hold ``exact`` with no excess: the double itself, else its two neighbours."""
    assert Fraction(lo) <= exact <= Fraction(hi)
    if Fraction(lo) == exact:
        assert lo == hi
    else:
        assert math.nextafter(lo, math.inf) == hi


@settings(max_examples=3000, deadline=None)
@given(a=st.floats(min_value=-1e150, max_value=1e150, allow_nan=False),
       b=st.floats(min_value=-1e150, max_value=1e150, allow_nan=False))
def test_directed_add_mul_div_are_exact_or_one_double_outward(a, b):
    A, B = Fraction(a), Fraction(b)
    _outward(r.add_down(a, b), r.add_up(a, b), A + B)
    if abs(a * b) >= 2.0**-960 or a * b == 0.0:
        _outward(r.mul_down(a, b), r.mul_up(a, b), A * B)
    # the quotient's check multiplies it back: q b must stay clear of the underflow
    if b != 0.0 and abs(a) >= 2.0**-900 and 2.0**-900 <= abs(a / b) <= 2.0**900:
        _outward(r.div_down(a, b), r.div_up(a, b), A / B)


@settings(max_examples=2000, deadline=None)
@given(x=st.floats(min_value=2.0**-900, max_value=2.0**900))
def test_directed_sqrt_is_exact_or_one_double_outward(x):
    lo, hi = r.sqrt_down(x), r.sqrt_up(x)
    X = Fraction(x)
    assert Fraction(lo) ** 2 <= X <= Fraction(hi) ** 2
    if Fraction(lo) ** 2 != X:
        assert math.nextafter(lo, math.inf) == hi


@pytest.mark.parametrize("a, b", [(r.MAX, 2.0), (2.0**600, 2.0**500), (-r.MAX, 1.5),
                                  (1e-300, 1e-300), (3.0, r.TINY), (2.0**-1000, 2.0**-60)])
def test_directed_mul_at_the_ends_of_the_range_encloses(a, b):
    exact = Fraction(a) * Fraction(b)
    lo, hi = r.mul_down(a, b), r.mul_up(a, b)
    assert (lo == -math.inf or Fraction(lo) <= exact) and (hi == math.inf or exact <= Fraction(hi))
