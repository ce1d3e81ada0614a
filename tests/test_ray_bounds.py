"""The tracer's cheap rigorous bounds (core/ray_bounds.py) against exact rational arithmetic.

Floating-point results widened once by an a-priori error bound must still enclose the exact
value: checked with Fractions on adversarial inputs (cancellation against a far origin, huge
and tiny magnitudes, subnormals, zero-width intervals), and rays built to defeat the tests
(rays through a point of the enclosure, singular matrices inside the Jacobian).
"""

from __future__ import annotations

import math
from fractions import Fraction as Q

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from paratrace.core.ray_bounds import offset_bounds, ray_entry, regular

# magnitudes from subnormal to huge, signs both, exact zeros, with cancellation likely
_EXP = st.sampled_from([-1074, -1022, -300, -40, -8, -1, 0, 1, 3, 20, 150])
FLOATS = st.one_of(
    st.just(0.0),
    st.builds(lambda m, e: math.ldexp(m, e), st.floats(-1.0, 1.0, allow_nan=False), _EXP),
    st.floats(-10.0, 10.0, allow_nan=False),
)
SMALL = st.floats(-4.0, 4.0, allow_nan=False, allow_infinity=False)


def _interval(a, b):
    return (a, b) if a <= b else (b, a)


@st.composite
def interval_vectors(draw, elements=FLOATS):
    out = []
    for _ in range(3):
        out += _interval(draw(elements), draw(elements))
    return np.array(out)


def _exact_dot(m, a):
    lo = hi = Q(0)
    for i in range(3):
        p, q = Q(m[i]) * Q(a[2 * i]), Q(m[i]) * Q(a[2 * i + 1])
        lo += min(p, q)
        hi += max(p, q)
    return lo, hi


def _exact_mul(a_lo, a_hi, b_lo, b_hi):
    ps = [a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi]
    return min(ps), max(ps)


def _exact_offset(m, centre, su, sv, u0, v0, a, c, o):
    c_lo, c_hi = _exact_dot(m, centre)
    x = _exact_mul(Q(a[0]) - Q(u0), Q(a[1]) - Q(u0), *_exact_dot(m, su))
    y = _exact_mul(Q(c[0]) - Q(v0), Q(c[1]) - Q(v0), *_exact_dot(m, sv))
    mo = sum(Q(m[i]) * Q(o[i]) for i in range(3))
    return c_lo + x[0] + y[0] - mo, c_hi + x[1] + y[1] - mo


@settings(max_examples=400, deadline=None)
@given(st.tuples(FLOATS, FLOATS, FLOATS), interval_vectors(), interval_vectors(),
       interval_vectors(), SMALL, SMALL, SMALL, SMALL, st.tuples(FLOATS, FLOATS, FLOATS))
def test_offset_bounds_enclose_the_exact_mean_value_form(m, centre, su, sv, u0, v0, w1, w2, o):
    a = _interval(u0 - abs(w1), u0 + abs(w2))
    c = _interval(v0 - abs(w2), v0 + abs(w1))
    lo, hi = offset_bounds(*m, centre, su, sv, u0, v0, *a, *c, *o)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return                            # overflow: bounds that exclude nothing
    e_lo, e_hi = _exact_offset(m, centre, su, sv, u0, v0, a, c, o)
    assert Q(lo) <= e_lo and e_hi <= Q(hi)


def test_offset_bounds_with_cancellation_against_a_far_origin():
    # the part sits at 1e8 and has width 1e-8: the float sum cancels almost everything
    centre = np.array([1e8, 1e8 + 2e-8, -3.0, -3.0, 1e-300, 2e-300])
    su = np.array([1.0, 1.0 + 2 ** -40, 0.0, 0.0, -1e-20, 1e-20])
    sv = np.zeros(6)
    o = (1e8 + 1e-8, -2.0, 0.0)
    m = (1.0, 1e-16, 3.0)
    lo, hi = offset_bounds(*m, centre, su, sv, 0.5, 0.5, 0.25, 0.75, 0.5, 0.5, *o)
    e_lo, e_hi = _exact_offset(m, centre, su, sv, 0.5, 0.5, (0.25, 0.75), (0.5, 0.5), o)
    assert Q(lo) <= e_lo and e_hi <= Q(hi)
    assert (hi - lo) - float(e_hi - e_lo) < 1e-5   # widened by ~1e-13 of the magnitudes


@settings(max_examples=300, deadline=None)
@given(st.tuples(SMALL, SMALL, SMALL), st.tuples(SMALL, SMALL, SMALL),
       st.floats(0.0, 100.0), st.floats(1e-300, 1.0), interval_vectors(SMALL),
       interval_vectors(SMALL), st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_a_ray_through_a_point_of_the_enclosure_is_never_excluded(o, d, t, rad, su, sv, wu,
                                                                  wv):
    """The ray passes exactly through o + t·d, which lies in S0 (the part's centre value), so
    the part's enclosure holds a point of the ray at t: ray_entry must not exclude it, and
    its lower bound must not exceed t."""
    if not any(d):
        return
    x = [Q(o[i]) + Q(t) * Q(d[i]) for i in range(3)]
    centre = []
    for xi in x:
        f = float(xi)
        lo, hi = math.nextafter(f - rad, -math.inf), math.nextafter(f + rad, math.inf)
        assert Q(lo) <= xi <= Q(hi)
        centre += [lo, hi]
    centre = np.array(centre)
    frame = np.array([[1.0, 0.0, 0.0], [0.3, 0.9, -0.1], [0.0, 0.0, 1.0]])
    t_lo = ray_entry(centre, su, sv, 0.5, 0.5, 0.5 - wu, 0.5 + wu, 0.5 - wv, 0.5 + wv,
                     *o, *d, 0.0, math.nextafter(t, math.inf), frame)
    assert t_lo <= t


def test_a_ray_that_misses_far_away_is_excluded():
    centre = np.array([-0.1, 0.1, -0.1, 0.1, -0.1, 0.1])
    su = np.array([0.9, 1.1, -0.1, 0.1, -0.1, 0.1])
    sv = np.array([-0.1, 0.1, 0.9, 1.1, -0.1, 0.1])
    frame = np.eye(3)
    assert ray_entry(centre, su, sv, 0.0, 0.0, -0.1, 0.1, -0.1, 0.1, 5.0, 5.0, -5.0,
                     0.0, 0.0, 1.0, 0.0, math.inf, frame) == math.inf
    # and the same part straight ahead is met, from t = 5 - 0.4 at the earliest
    t = ray_entry(centre, su, sv, 0.0, 0.0, -0.1, 0.1, -0.1, 0.1, 0.0, 0.0, -5.0,
                  0.0, 0.0, 1.0, 0.0, math.inf, frame)
    assert 4.5 < t <= 4.9


def _exact_det(m, su, sv, d):
    a0, a1, a2 = abs(d[0]), abs(d[1]), abs(d[2])
    if a0 >= a1 and a0 >= a2:
        p, q = (-d[1], d[0], 0.0), (-d[2], 0.0, d[0])
    elif a1 >= a2:
        p, q = (d[1], -d[0], 0.0), (0.0, -d[2], d[1])
    else:
        p, q = (d[2], 0.0, -d[0]), (0.0, d[2], -d[1])

    def dot(a, b):
        return sum(Q(a[i]) * Q(b[i]) for i in range(3))
    return dot(p, su) * dot(q, sv) - dot(p, sv) * dot(q, su)


@settings(max_examples=300, deadline=None)
@given(interval_vectors(SMALL), interval_vectors(SMALL), st.tuples(SMALL, SMALL, SMALL),
       st.randoms(use_true_random=False))
def test_regular_means_one_sign_of_the_determinant(su, sv, d, rnd):
    if not any(d) or not regular(su, sv, *d):
        return
    signs = set()
    for _ in range(40):
        pu = [su[2 * i] + rnd.random() * (su[2 * i + 1] - su[2 * i]) for i in range(3)]
        pv = [sv[2 * i] + rnd.random() * (sv[2 * i + 1] - sv[2 * i]) for i in range(3)]
        if rnd.random() < 0.5:            # vertices, where the determinant is extreme
            pu = [su[2 * i + rnd.randint(0, 1)] for i in range(3)]
            pv = [sv[2 * i + rnd.randint(0, 1)] for i in range(3)]
        det = _exact_det(None, pu, pv, d)
        assert det != 0
        signs.add(det > 0)
    assert len(signs) == 1


@settings(max_examples=200, deadline=None)
@given(st.tuples(SMALL, SMALL, SMALL), st.tuples(SMALL, SMALL, SMALL),
       st.tuples(SMALL, SMALL, SMALL), st.floats(0.0, 1e-3))
def test_regular_is_false_when_a_singular_jacobian_is_inside(d, a, b, rad):
    """S_u and S_v both hold the vector a (parallel tangents: the determinant is exactly 0 at
    that matrix), and S_v also holds b: never 'regular'."""
    if not any(d):
        return
    su, sv = [], []
    for i in range(3):
        su += [math.nextafter(a[i] - rad, -math.inf), math.nextafter(a[i] + rad, math.inf)]
        lo, hi = min(a[i], b[i]), max(a[i], b[i])
        sv += [math.nextafter(lo - rad, -math.inf), math.nextafter(hi + rad, math.inf)]
    assert not regular(np.array(su), np.array(sv), *d)
