"""Slow, obviously correct references for the kernels (as stumpy's tests/naive.py).

Values come from mpmath at high precision, node by node over the expression graph;
derivatives from mpmath's numerical differentiation of that value — independent of
:mod:`core.autodiff`.  A point outside a function's real domain gives ``None``.
"""

from __future__ import annotations

import mpmath

PREC = 160


class Undefined(Exception):
    """The formula has no real value at this point."""


def _pow(a, b):
    if a < 0:
        raise Undefined
    if a == 0:
        if b > 0:
            return mpmath.mpf(0)
        raise Undefined
    return mpmath.power(a, b)


def _pown(a, n):
    if a == 0 and n < 0:
        raise Undefined
    return a ** n


def _dom(pred, f):
    def g(*x):
        if not pred(*x):
            raise Undefined
        return f(*x)
    return g


_OPS = {
    "neg": lambda a: -a, "add": lambda a, b: a + b, "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b, "div": _dom(lambda a, b: b != 0, lambda a, b: a / b),
    "pow": _pow,
    "sqrt": _dom(lambda a: a >= 0, mpmath.sqrt), "exp": mpmath.exp,
    "log": _dom(lambda a: a > 0, mpmath.log), "sin": mpmath.sin, "cos": mpmath.cos,
    "tan": _dom(lambda a: mpmath.cos(a) != 0, mpmath.tan),
    "asin": _dom(lambda a: -1 <= a <= 1, mpmath.asin),
    "acos": _dom(lambda a: -1 <= a <= 1, mpmath.acos), "atan": mpmath.atan,
    "sinh": mpmath.sinh, "cosh": mpmath.cosh, "tanh": mpmath.tanh, "abs": abs,
    "atan2": _dom(lambda y, x: x != 0 or y != 0, mpmath.atan2),
    "min": min, "max": max,
}


def value(graph, node: int, u, v, params=()):
    """Exact-ish value of ``node`` at ``(u, v)`` (mpmath numbers), or raise Undefined."""
    with mpmath.workprec(PREC):
        memo: dict[int, object] = {}
        for i in graph.reachable([node]):
            n = graph.nodes[i]
            a = [memo[j] for j in n.args]
            if n.op == "const":
                # the exact constant lies in [lo, hi]; use the midpoint of the enclosure
                r = (mpmath.mpf(n.lo) + mpmath.mpf(n.hi)) / 2
            elif n.op == "u":
                r = mpmath.mpf(u)
            elif n.op == "v":
                r = mpmath.mpf(v)
            elif n.op == "param":
                r = mpmath.mpf(params[n.attr])
            elif n.op == "pown":
                r = _pown(a[0], n.attr)
            else:
                r = _OPS[n.op](*a)
            memo[i] = r
        return memo[node]


def derivatives(graph, node: int, u, v, params=()):
    """``(f, f_u, f_v)`` at ``(u, v)`` with mpmath; raise Undefined off the domain."""
    with mpmath.workprec(PREC):
        f = value(graph, node, u, v, params)

        def fu(t):
            return value(graph, node, t, v, params)

        def fv(t):
            return value(graph, node, u, t, params)

        h = mpmath.mpf(2) ** -40
        du = mpmath.diff(fu, mpmath.mpf(u), h=h)
        dv = mpmath.diff(fv, mpmath.mpf(v), h=h)
        return f, du, dv
