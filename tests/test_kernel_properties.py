"""Property tests of the generated kernels (Sect. 3.3): the intervals enclose mpmath's values.

Hypothesis writes random formulas in the surface language (``u``, ``v``, a parameter ``a``,
numbers such as ``0.1`` and ``pi``, ``+ - * / **`` with integer and real exponents, unary
minus and every function of :data:`core.expr.FUNCTIONS`; at most four levels deep), puts three
of them into x, y and z of one surface, compiles its kernels once and draws several boxes
U x V and parameter values for it, with endpoints that are two times in three special (0,
+-1, multiples of pi/2 rounded both ways, degenerate boxes, boxes straddling 0 or a domain
edge).  At corners, edge midpoints, the centre and random points of each box:

* the value enclosure of :meth:`core.codegen.Kernels.enclose` holds the value of
  :func:`tests.naive.value` (mpmath, node by node, 160 bits) wherever mpmath finds the formula
  defined, whether or not the domain ``flag`` is set — the set-based semantics promise this
  (:mod:`core.codegen`); a box without the flag has no undefined sampled point;
* the derivative enclosures hold the numerical derivative of the same mpmath values wherever
  the chain rule of :mod:`core.autodiff` applies (:func:`_regular`): every node of the formula
  is defined and differentiable in a neighbourhood of the point.  At a kink (``abs`` at 0,
  ``min``/``max`` at a tie), the edge of a domain (``sqrt``, ``pow`` at 0, ``asin``/``acos``
  at +-1) and on the cut of ``atan2`` the derivative does not exist and nothing is claimed;
  such points, and points within ``2**-30`` of them where a finite difference would straddle
  the kink, are skipped for the derivatives only;
* the point kernel (:meth:`core.codegen.Kernels.evaluate`) agrees with the enclosures (where
  its results are finite; its derivatives only at the regular points).  It rounds to nearest
  and computes ``x**n`` by repeated multiplication, so it is no enclosure and may fall a few
  ulps outside a tight interval (``pow(u, 10)`` at ``u = -2 pi``); it must lie in the box's
  enclosure widened by :data:`POINT_SLACK` widths of the enclosure of the single point
  ``[u, u] x [v, v]`` (its own rounding, propagated) and 8 ulps.

The reference derivative is not exact.  It is the central difference ``D(h2)`` at step
``h2 = 2**-56`` (:data:`STEP_FINE`); :func:`tests.naive.derivatives` gives ``D(h1)`` at
``h1 = 2**-40``.  The truncation error of a central difference falls as ``h**2`` and its
rounding error (160-bit values) grows as ``1/h``, so ``|D(h1) - D(h2)|`` is about the larger
of the truncation error of ``D(h1)`` (``2**32`` times that of ``D(h2)``) and the rounding
error of ``D(h2)`` (``2**16`` times that of ``D(h1)``): it bounds both errors of ``D(h2)``.
The check is therefore: ``D(h2)`` lies in the enclosure widened by
``err = 2 |D(h1) - D(h2)| + 2**-80 |f| + 2**-100 |D(h2)|``, the last two terms covering the
rounding of exactly computed cases.  Values, by contrast, are compared exactly.  Points are
never within ``1e-30`` of 0 unless 0 (``u + 2**-40`` must be exact at 160 bits), and points
where some node overflows in doubles are left out (mpmath would take forever on
``exp(exp(tan(u)))`` near a pole).

Compiling a surface's kernels costs 0.1 to 2 seconds, so there are few examples
(``PARATRACE_KERNEL_EXAMPLES``, default 40), each checked on several boxes and parameter values
(:data:`BOXES`) and about ten points per box.  A failure shrinks slowly (every step compiles).
"""

from __future__ import annotations

import math
import os

import mpmath
import numpy as np
import pytest
from hypothesis import HealthCheck, given, reject, settings
from hypothesis import strategies as st
from paratrace.core.expr import FormulaError
from paratrace.core.ops import point_value
from paratrace.core.scene import Surface

from tests import naive

#: Surfaces (compiled kernels) per run.
EXAMPLES = int(os.environ.get("PARATRACE_KERNEL_EXAMPLES", "40"))
#: Boxes (each with its own parameter value) per surface.
BOXES = 4
#: Nesting depth of the random formulas.
DEPTH = 4
#: Step of the reference derivative (:func:`tests.naive.derivatives` uses ``2**-40``).
STEP_FINE = mpmath.mpf(2) ** -56
#: Distance to a kink (relative to the arguments) below which derivatives are not checked.
KINK = 2.0**-30
#: Widths of the point's own enclosure by which the point kernel may stray.
POINT_SLACK = 4.0

KERNEL_PROPERTY = settings(max_examples=EXAMPLES, deadline=None, print_blob=True,
                           suppress_health_check=[HealthCheck.too_slow,
                                                  HealthCheck.data_too_large,
                                                  HealthCheck.filter_too_much])


# Random formulas
_NUMBERS = ("0", "1", "2", "3", "0.5", "0.1", "2.5", "1e-3", "pi", "10")
_VARIABLES = st.sampled_from(("u", "v", "a"))
_LEAVES = st.one_of(_VARIABLES, _VARIABLES, st.sampled_from(_NUMBERS))
_FUNCTIONS = ("sqrt", "exp", "log", "sin", "cos", "tan", "asin", "acos", "atan", "sinh",
              "cosh", "tanh", "abs")
_CALLS = ("atan2", "pow", "min", "max")
_EXPONENTS = ("2", "3", "4", "0", "-1", "-2", "-3", "0.5", "1.5", "2.5", "-0.5", "1/3")


@st.composite
def formulas(draw, depth: int = DEPTH) -> str:
    """Formula text nested at most ``depth`` levels; a leaf two times in seven below the top
    (there never), a variable two times in three.  Shrinks toward leaves."""
    if depth == 0:
        return draw(_LEAVES)
    kind = draw(st.integers(2 if depth == DEPTH else 0, 6))
    if kind in (0, 1):
        return draw(_LEAVES)
    sub = formulas(depth - 1)
    if kind == 2:
        return f"{draw(st.sampled_from(_FUNCTIONS))}({draw(sub)})"
    if kind == 3:
        return f"-({draw(sub)})"
    if kind == 4:
        return f"({draw(sub)}) {draw(st.sampled_from('+-*/'))} ({draw(sub)})"
    if kind == 5:
        return f"{draw(st.sampled_from(_CALLS))}({draw(sub)}, {draw(sub)})"
    return f"({draw(sub)}) ** ({draw(st.sampled_from(_EXPONENTS))})"


# Boxes and points
def _bracket(k: int) -> tuple[float, float]:
    """The doubles just below and above ``k pi/2``."""
    with mpmath.workprec(200):
        x = k * mpmath.pi / 2
        d = float(x)
        below = d if mpmath.mpf(d) <= x else math.nextafter(d, -math.inf)
        above = d if mpmath.mpf(d) >= x else math.nextafter(d, math.inf)
    return below, above


_ONE_DOWN, _ONE_UP = math.nextafter(1.0, 0.0), math.nextafter(1.0, 2.0)
SPECIALS = sorted({
    0.0, 0.1, 1e-6, 10.0, *(s * x for x in (0.5, 1.0, 2.0, 3.0, _ONE_DOWN, _ONE_UP, 1e-3)
                            for s in (1.0, -1.0)),
    *(b for k in range(-4, 5) for b in _bracket(k)),
})


def _not_tiny(x: float) -> float:
    """0 for ``|x| < 1e-30``: at 160 bits, ``x +- 2**-40`` would lose such an ``x`` (the
    difference quotient would be taken at 0)."""
    return 0.0 if abs(x) < 1e-30 else x


@st.composite
def endpoints(draw) -> float:
    """Two times in three a special value, else a random double of [-4, 4]."""
    if draw(st.integers(0, 2)) < 2:
        return draw(st.sampled_from(SPECIALS))
    return _not_tiny(draw(st.floats(-4.0, 4.0)))


@st.composite
def boxes(draw) -> tuple[float, float]:
    """A parameter interval, degenerate one time in six."""
    a = draw(endpoints())
    b = a if draw(st.integers(0, 5)) == 0 else draw(endpoints())
    return min(a, b) + 0.0, max(a, b) + 0.0


@st.composite
def box_points(draw, bu, bv) -> list[tuple[float, float]]:
    """Corners, edge midpoints and the centre of ``bu x bv``, and two random points."""
    us = [bu[0], 0.5 * (bu[0] + bu[1]), bu[1]]
    vs = [bv[0], 0.5 * (bv[0] + bv[1]), bv[1]]
    pts = {(u, v) for u in us for v in vs}
    for _ in range(2):
        pts.add((_not_tiny(draw(st.floats(*bu))), _not_tiny(draw(st.floats(*bv)))))
    return sorted(pts)


# The reference
def _overflows(graph, node, u, v, params) -> bool:
    """Whether some node of the formula overflows in doubles at ``(u, v)``.

    mpmath has no overflow: ``exp(exp(tan(u)))`` near a pole would take it forever.  Such
    points are left out (the enclosure of an overflowing value is unbounded anyway).
    """
    vals = {}
    for i in graph.reachable([node]):
        n = graph.nodes[i]
        if n.op == "const":
            x = n.value
        elif n.op in ("u", "v"):
            x = u if n.op == "u" else v
        elif n.op == "param":
            x = params[n.attr]
        else:
            x = point_value(n.op, [vals[j] for j in n.args], n.attr)
        if math.isinf(x):
            return True
        vals[i] = x
    return False


def _regular(graph, node, u, v, params) -> bool:
    """Whether the chain rule holds at ``(u, v)``: no node is at (or within :data:`KINK` of)
    a point where it is not differentiable."""
    for i in graph.reachable([node]):
        n = graph.nodes[i]
        if n.op not in ("abs", "min", "max", "sqrt", "pow", "asin", "acos", "atan2"):
            continue
        a = [naive.value(graph, j, u, v, params) for j in n.args]
        if n.op in ("abs", "sqrt") and abs(a[0]) <= KINK:
            return False
        if n.op in ("min", "max") and abs(a[0] - a[1]) <= KINK * (1 + abs(a[0]) + abs(a[1])):
            return False
        if n.op == "pow" and a[0] <= KINK:
            return False
        if n.op in ("asin", "acos") and 1 - abs(a[0]) <= KINK:
            return False
        if n.op == "atan2" and a[1] <= KINK and abs(a[0]) <= KINK * (1 + abs(a[1])):
            return False   # on (or next to) the cut y = 0, x <= 0, or the origin
    return True


def _fine_derivatives(graph, node, u, v, params):
    """Central differences of :func:`tests.naive.value` at the step :data:`STEP_FINE`."""
    with mpmath.workprec(naive.PREC):
        du = mpmath.diff(lambda t: naive.value(graph, node, t, v, params), mpmath.mpf(u),
                         h=STEP_FINE)
        dv = mpmath.diff(lambda t: naive.value(graph, node, u, t, params), mpmath.mpf(v),
                         h=STEP_FINE)
    return du, dv


def _within(lo: float, hi: float, ref, err=0) -> bool:
    """``lo - err <= ref <= hi + err`` in exact arithmetic (False for an empty interval)."""
    with mpmath.workprec(naive.PREC):
        return bool(lo - err <= ref <= hi + err)


def _agrees(enc, at_point, p: float) -> bool:
    """Whether the point kernel's ``p`` lies in ``enc`` widened by the rounding of the point
    (``at_point`` is the enclosure over the degenerate box at the point)."""
    w = at_point[1] - at_point[0]
    slack = POINT_SLACK * w + 8 * math.ulp(p) if math.isfinite(w) else 0.0
    return bool(enc[0] - slack <= p <= enc[1] + slack)


# The property
@pytest.fixture(scope="module", autouse=True)
def _private_kernel_cache(tmp_path_factory):
    """Random kernels go to a temporary cache, not the user's."""
    mp = pytest.MonkeyPatch()
    mp.setenv("PARATRACE_CACHE_DIR", str(tmp_path_factory.mktemp("kernels")))
    yield
    mp.undo()


def _check_box(s, xyz, texts, bu, bv, a, pts):
    """All checks of one box; returns how many (point, component) pairs were checked."""
    params = [a]
    value, du, dv, flag = s.enclose(bu, bv, params)
    pu = np.array([p[0] for p in pts])
    pv = np.array([p[1] for p in pts])
    ps, psu, psv = s.evaluate(pu, pv, params)
    where = f"box u={bu}, v={bv}, a={a!r}"
    checked = 0
    for k, (u, v) in enumerate(pts):
        p_value, p_du, p_dv, _ = s.enclose((u, u), (v, v), params)
        for c, node in enumerate(xyz):
            label = f"{'xyz'[c]} = {texts[c]} at (u, v) = ({u!r}, {v!r}), {where}"
            if _overflows(s.graph, node, u, v, params):
                continue
            try:
                f = naive.value(s.graph, node, u, v, params)
            except naive.Undefined:
                assert flag, f"{label}: undefined point but the domain flag is not set"
                continue
            checked += 1
            # The value: exact containment, flag or not
            assert _within(*value[c], f), (
                f"{label}: value {mpmath.nstr(f, 20)} not in {tuple(value[c])}")
            if math.isfinite(ps[k, c]):
                assert _agrees(value[c], p_value[c], ps[k, c]), (
                    f"{label}: point kernel {ps[k, c]!r} not in {tuple(value[c])}")
            # The derivatives, where they exist
            if not _regular(s.graph, node, u, v, params):
                continue
            try:
                _, du1, dv1 = naive.derivatives(s.graph, node, u, v, params)
                du2, dv2 = _fine_derivatives(s.graph, node, u, v, params)
            except naive.Undefined:
                continue                     # a neighbour is outside the domain
            for var, enc, at_point, d1, d2, point in (
                    ("u", du[c], p_du[c], du1, du2, psu[k, c]),
                    ("v", dv[c], p_dv[c], dv1, dv2, psv[k, c])):
                with mpmath.workprec(naive.PREC):
                    err = 2 * abs(d1 - d2) + abs(f) * 2.0**-80 + abs(d2) * 2.0**-100
                assert _within(*enc, d2, err), (
                    f"{label}: d/d{var} = {mpmath.nstr(d2, 20)} +- "
                    f"{mpmath.nstr(err, 3)} not in {tuple(enc)}")
                if math.isfinite(point):
                    assert _agrees(enc, at_point, point), (
                        f"{label}: point kernel d/d{var} {point!r} not in {tuple(enc)}")
    return checked


@KERNEL_PROPERTY
@given(texts=st.tuples(formulas(), formulas(), formulas()), data=st.data())
def test_interval_kernel_encloses_mpmath_values_and_derivatives(texts, data):
    try:
        s = Surface.from_formulas(*texts, params={"a": 1.0})
    except FormulaError:
        reject()                             # a constant part without a value: log(0)
    xyz = [s.outputs[0], s.outputs[3], s.outputs[6]]
    for k in range(BOXES):
        bu = data.draw(boxes(), label=f"u box {k}")
        bv = data.draw(boxes(), label=f"v box {k}")
        a = data.draw(endpoints(), label=f"a {k}")
        pts = data.draw(box_points(bu, bv), label=f"points {k}")
        _check_box(s, xyz, texts, bu, bv, a, pts)


def test_formula_strategy_reaches_every_function_and_operator():
    """The generator can write every function of the language (a guard for edits)."""
    from paratrace.core.expr import FUNCTIONS

    assert set(FUNCTIONS) <= set(_FUNCTIONS) | set(_CALLS)


@pytest.mark.parametrize(("texts", "bu", "bv", "pts"), [
    # the point kernel raised ZeroDivisionError for x ** -2 at 0 (numba's integer power)
    (("u", "u", "(v) ** (-1)"), (-1.0, -1.0), (0.0, 0.0), [(-1.0, 0.0)]),
    # the rule n f^(n-1) f' made the derivative of f^0 empty where f = 0
    (("(v) ** (0)", "(min(3, v)) ** (0)", "u"), (1e-3, 1e-3), (0.0, 0.0), [(1e-3, 0.0)]),
    # the point kernel gave atan2(-0.0, x < 0) = -pi, outside the enclosure [0, pi]
    (("atan2(-(a), u)", "u", "v"), (-1.5, 1.5), (-1.0, 0.0), [(-1.5, -1.0), (-1.0, 0.0)]),
    # differentiating pow(0, u) folded log(0) and raised while building the surface
    (("pow(0, u)", "v", "(-1) ** u"), (0.5, 1.0), (0.0, 1.0), [(0.5, 0.0), (0.7, 0.5)]),
])
def test_formulas_found_by_the_property(texts, bu, bv, pts):
    s = Surface.from_formulas(*texts, params={"a": 1.0})
    xyz = [s.outputs[0], s.outputs[3], s.outputs[6]]
    assert _check_box(s, xyz, texts, bu, bv, 0.0, pts) > 0
